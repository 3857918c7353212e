//! Issue 5: the `gem_impact_2d` scene (thesis ch. 3.4) — dynamic GEM (eq. 3.18) every 0.5 ms
//! frame of the DEM intruder impact, fed by the `measure` coupler with exact accelerations —
//! and validation 4 on it. Also the Fig. 3.9 (intruder vertical force against time) and
//! Fig. 3.10 (maximum contact force against distance from the intruder) outputs, inferred
//! against DEM.
#![cfg(all(feature = "gem", feature = "dem"))]

use grainflow::suites;
use grainflow_runtime::scheduler::RunOptions;
use std::path::Path;

/// `(time, values)` of a scalar or vector field of a run file.
fn series(run: &Path, name: &str) -> Vec<(f64, Vec<f64>)> {
    let f = hdf5::File::open(run).unwrap();
    let t: Vec<f64> = f.dataset("time").unwrap().read_raw().unwrap();
    let ds = f.dataset(name).unwrap();
    let v: Vec<f64> = ds.read_raw().unwrap();
    let w = if t.is_empty() { 0 } else { v.len() / t.len() };
    t.into_iter()
        .enumerate()
        .map(|(k, t)| (t, v[k * w..(k + 1) * w].to_vec()))
        .collect()
}

/// Validation 4 (exact accelerations, noiseless): every frame whose DEM forces GEM can
/// represent (no attractive damped contact, `truth_tension = 0`) is inferred to eq. 2.15 error
/// ≤ 1e-4, and so is the intruder's total vertical force (relative to its peak); the DEM's own
/// intruder force equals the sum of its contact records (1e-9). Fig. 3.10: the inferred running
/// maximum of |F| per distance bin equals the DEM's where the maximum occurred in an admissible
/// frame (reported: every bin, relative difference).
#[test]
#[ignore = "about 2 minutes: 1.2 s of a 400-disk DEM with 200 dynamic GEM inferences"]
fn gem_follows_the_dem_intruder_impact() {
    let dir = std::env::temp_dir().join(format!("gem_impact_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let run = dir.join("run.h5");
    let opts = RunOptions {
        out: Some(run.clone()),
        ..Default::default()
    };
    let s = suites::run_embedded("gem_impact_2d", &[], &opts).unwrap();
    assert!(s.checks.iter().all(|c| c.pass));
    check_run(&run);
    let _ = std::fs::remove_dir_all(&dir);
}

fn check_run(run: &Path) {
    let err = series(run, "measure/error");
    let tension = series(run, "measure/truth_tension");
    let status = series(run, "gem/status");
    let inferred = series(run, "gem/tracked_force");
    let truth = series(run, "measure/truth_tracked_force");
    let dem = series(run, "bed/intruder_force");
    let peak = dem.iter().map(|(_, f)| f[1].abs()).fold(0.0, f64::max);
    // The DEM's intruder force is the sum of its contact records (the coupler's truth).
    let mut worst_sum = 0.0f64;
    for ((_, a), (_, b)) in truth.iter().zip(&dem) {
        if a.len() == 3 {
            worst_sum = worst_sum.max((a[1] - b[1]).abs() / peak);
        }
    }
    println!(
        "intruder peak vertical force {peak:.1} N/m; DEM total vs contact sum {worst_sum:.2e}"
    );
    assert!(worst_sum <= 1e-9);
    let (mut scored, mut excluded) = (0, 0);
    let (mut worst, mut worst_force) = (0.0f64, 0.0f64);
    for k in 1..err.len() {
        let (t, e) = (err[k].0, err[k].1[0]);
        if status[k].1[0] != 0.0 {
            continue;
        }
        if tension[k - 1].1[0] > 0.0 {
            excluded += 1;
            continue;
        }
        scored += 1;
        worst = worst.max(e);
        let df = (inferred[k].1[1] - truth[k - 1].1[1]).abs() / peak;
        worst_force = worst_force.max(df);
        if k % 20 == 0 {
            println!(
                "t = {t:.4} s: eq. 2.15 {e:.2e}; intruder F_y inferred {:.2} DEM {:.2} N/m",
                inferred[k].1[1],
                truth[k - 1].1[1]
            );
        }
    }
    println!(
        "{scored} admissible frames: worst eq. 2.15 {worst:.2e}, worst intruder force {worst_force:.2e} of the peak; {excluded} frames with attractive DEM contacts"
    );
    assert!(scored >= 50, "{scored}");
    assert!(worst <= 1e-4, "{worst}");
    assert!(worst_force <= 1e-4, "{worst_force}");
    let prof = series(run, "gem/max_force_profile");
    let tprof = series(run, "measure/truth_max_force_profile");
    let (gi, ti) = (&prof.last().unwrap().1, &tprof[tprof.len() - 2].1);
    for (b, (g, t)) in gi.iter().zip(ti).enumerate() {
        let d = if *t > 0.0 { (g - t).abs() / t } else { g.abs() };
        println!(
            "bin {b:2} ({:.2}-{:.2} m): max |F| inferred {g:9.2}, DEM {t:9.2} N/m, rel. diff {d:.1e}",
            b as f64 * 0.02,
            (b + 1) as f64 * 0.02
        );
    }
}
