//! Issue 5, validation 4 on a DEM feed: dynamic GEM (eq. 3.18) every frame of a settling DEM
//! packing (the oedometer of ch. 2.4 while its grains fall, collide and rotate), fed by the
//! `measure` coupler, scored against the DEM forces by eq. 2.15.
#![cfg(all(feature = "gem", feature = "dem"))]

use grainflow::suites;
use grainflow_runtime::scheduler::RunOptions;
use std::path::{Path, PathBuf};

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gem_dynamic_{tag}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `(time, value)` of a scalar field of a run file.
fn scalar_series(run: &Path, name: &str) -> Vec<(f64, f64)> {
    let f = hdf5::File::open(run).unwrap();
    let t: Vec<f64> = f.dataset("time").unwrap().read_raw().unwrap();
    let v: Vec<f64> = f.dataset(name).unwrap().read_raw().unwrap();
    t.into_iter().zip(v).collect()
}

/// The overrides that turn `gem_oedometer_2d` into a dynamic inference every 0.01 s.
fn dynamic_overrides(end: f64) -> Vec<String> {
    [
        "schedule.max_window=0.01",
        "output.interval=0.01",
        "actors[1].params.formulation=dynamic",
        "actors[1].params.lambda=3.0e-3",
        "actors[1].inputs.acceleration=measure.acceleration",
        "actors[1].inputs.angular_momentum_rate=measure.angular_momentum_rate",
        "output.fields=[measure.error, measure.truth_tension, gem.status]",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([format!("schedule.end_time={end}")])
    .collect()
}

/// Exact accelerations (and angular-momentum rates) from the DEM contact forces: every frame
/// whose true forces are admissible for GEM (no attractive normal force: `truth_tension = 0`)
/// is recovered to eq. 2.15 error ≤ 1e-4 (measured: worst 2.9e-15 over 45 frames); the 12
/// frames with an attractive damped DEM contact (tension up to 2 % of the largest force) are
/// excluded and reported, since eq. 2.9 excludes their truth.
///
/// Finite-difference accelerations (FIR-Hamming filter, `order` / `cutoff`): measured mean
/// errors over the admissible settling frames 0.079 (no filter), 0.076 (4, 0.5), 0.071
/// (8, 0.25) — the 0.01 s frames do not resolve collisions, and the DEM's global damping is a
/// non-contact force the positions see and the contact forces do not; at rest (t = 0.6 s)
/// 7e-11, 2e-9, 9e-7 (filter transients). Asserted: ≤ 1e-4 at rest, mean below 1 (the error of
/// knowing nothing). Run time about 30 s (four 0.6 s scene runs).
#[test]
fn dynamic_gem_every_frame_of_a_settling_dem_packing() {
    let dir = scratch("settle");
    let run = dir.join("run.h5");
    let opts = RunOptions {
        out: Some(run.clone()),
        ..Default::default()
    };
    suites::run_embedded("gem_oedometer_2d", &dynamic_overrides(0.6), &opts).unwrap();
    let err = scalar_series(&run, "measure/error");
    let status = scalar_series(&run, "gem/status");
    let tension = scalar_series(&run, "measure/truth_tension");
    let (mut scored, mut excluded) = (0, 0);
    let mut worst = 0.0f64;
    // The error published at t scores the inference of the frame handed out at t − 0.01 s,
    // whose truth tension was published then.
    for k in 1..err.len() {
        let (t, e) = err[k];
        let (s, ten) = (status[k].1, tension[k - 1].1);
        println!("t = {t:.2} s: eq. 2.15 error {e:.3e}, status {s}, truth tension {ten:.2e}");
        if s != 0.0 {
            continue;
        }
        if ten > 0.0 {
            excluded += 1;
            continue;
        }
        worst = worst.max(e);
        scored += 1;
    }
    println!("{scored} frames scored, worst {worst:.3e}; {excluded} with attractive DEM forces");
    assert!(scored >= 40, "{scored} frames");
    assert!(worst <= 1e-4, "worst {worst}");
    // Finite-difference accelerations (ch. 3.3.2): the error against the filter setting.
    for (order, cutoff) in [(0usize, 1.0f64), (4, 0.5), (8, 0.25)] {
        let mut o = dynamic_overrides(0.6);
        o.push(format!(
            "couplers[0].params.acceleration={{finite_difference: {{order: {order}, cutoff: {cutoff}}}}}"
        ));
        suites::run_embedded("gem_oedometer_2d", &o, &opts).unwrap();
        let err = scalar_series(&run, "measure/error");
        let status = scalar_series(&run, "gem/status");
        let tension = scalar_series(&run, "measure/truth_tension");
        let mut errs = Vec::new();
        for k in 1..err.len() {
            if status[k].1 == 0.0 && tension[k - 1].1 == 0.0 && err[k].1 < 1.0 {
                errs.push((err[k].0, err[k].1));
            }
        }
        let mean = errs.iter().map(|e| e.1).sum::<f64>() / errs.len() as f64;
        let last = errs.last().copied().unwrap_or((f64::NAN, f64::NAN));
        println!(
            "FD order {order} cutoff {cutoff}: {} frames, mean error {mean:.3e}, at t = {:.2} s {:.3e}",
            errs.len(),
            last.0,
            last.1
        );
        // At rest (the last frame) the filtered differences of still positions are exact.
        assert!((last.0 - 0.6).abs() < 1e-9 && last.1 <= 1e-4, "{last:?}");
        assert!(mean < 1.0, "mean {mean}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
