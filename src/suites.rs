//! Validation suites (`grainflow validate`) and benchmarks (`grainflow bench`).
//!
//! The `runtime` suite proves the scheduler on the coupled-oscillator scenes, whose closed-form
//! solution is known: sub-cycling, the coupling's convergence order, rollback equivalence,
//! determinism and bit-for-bit resume.

use crate::{registry, run_scene, scenarios};
use grainflow_runtime::actor::{Actor, ActorError, AdvanceReport, PortSpec, Ports, Window};
use grainflow_runtime::scheduler::{RunOptions, RunSummary};
use grainflow_runtime::{
    ActorEntry, BenchLine, CheckLine, ErrorKind, Field, FieldKind, Registry, Time,
};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Suites compiled into this binary.
pub fn suite_names() -> Vec<&'static str> {
    let mut v = vec!["runtime"];
    if cfg!(feature = "dem") {
        v.push("dem");
    }
    if cfg!(feature = "gem") {
        v.push("gem");
    }
    if cfg!(feature = "sph") {
        v.push("sph");
        v.push("gas");
    }
    v
}

/// Runs one validation suite.
pub fn validate(suite: &str, quick: bool) -> Result<Vec<CheckLine>, String> {
    match suite {
        "runtime" => runtime_suite(quick),
        #[cfg(feature = "dem")]
        "dem" => {
            let mut v = grainflow_dem::validation(quick);
            // Check 7: determinism and bit-for-bit resume of a frictional packing (90 contacts
            // with tangential history at the checkpoint, still settling), through the runtime's
            // checkpoint files.
            v.extend(repeat_and_resume(
                "dem.oedometer_2d",
                "dem_oedometer_2d",
                0.5,
            )?);
            Ok(v)
        }
        #[cfg(feature = "gem")]
        "gem" => {
            let mut v = grainflow_gem::validation(quick);
            #[cfg(feature = "dem")]
            if !quick {
                v.extend(gem_impact_validation()?);
            }
            Ok(v)
        }
        #[cfg(feature = "sph")]
        "sph" => {
            let mut v = grainflow_sph::validation(quick);
            if quick {
                // Check 3 --quick (the full sweep is in the full suite).
                v.extend(grainflow_sph::inclined_plane::quick_checks());
            }
            Ok(v)
        }
        #[cfg(feature = "sph")]
        "gas" => gas::suite(quick),
        other => Err(format!(
            "no validation suite `{other}`; suites: {}",
            suite_names().join(", ")
        )),
    }
}

/// Runs one benchmark suite.
pub fn bench(suite: &str, quick: bool) -> Result<Vec<BenchLine>, String> {
    match suite {
        "runtime" => Ok(runtime_bench(quick)),
        #[cfg(feature = "dem")]
        "dem" => Ok(grainflow_dem::bench(rayon_threads(), quick)),
        #[cfg(feature = "gem")]
        "gem" => {
            // The sizes: 2D 58 (an 8 × 8 grid, 64), 1,000, 10,000, 50,000; 3D 77 (80),
            // 1,000, 10,000 (the forced interior-point comparison is skipped above 3,000
            // spheres, see `grainflow_gem::bench_3d`).
            let (d2, d3): (&[usize], &[usize]) = if quick {
                (&[1_000], &[77])
            } else {
                (&[58, 1_000, 10_000, 50_000], &[77, 1_000, 10_000])
            };
            let mut v = grainflow_gem::bench(d2);
            v.extend(grainflow_gem::bench_3d(d3));
            Ok(v)
        }
        #[cfg(feature = "sph")]
        "sph" => Ok(grainflow_sph::bench(quick)),
        #[cfg(feature = "sph")]
        "gas" => gas::bench(quick),
        other => Err(format!(
            "no benchmark suite `{other}`; suites: {}",
            suite_names().join(", ")
        )),
    }
}

/// `(time, values)` of a scalar or vector field of a run file.
#[cfg(all(feature = "gem", feature = "dem"))]
fn run_series(run: &Path, name: &str) -> Result<Vec<(f64, Vec<f64>)>, String> {
    let e = |x: hdf5::Error| format!("{}: {name}: {x}", run.display());
    let f = hdf5::File::open(run).map_err(e)?;
    let t: Vec<f64> = f.dataset("time").and_then(|d| d.read_raw()).map_err(e)?;
    let v: Vec<f64> = f.dataset(name).and_then(|d| d.read_raw()).map_err(e)?;
    let w = if t.is_empty() { 0 } else { v.len() / t.len() };
    Ok(t.into_iter()
        .enumerate()
        .map(|(k, t)| (t, v[k * w..(k + 1) * w].to_vec()))
        .collect())
}

/// Issue 5 validation 4 on `gem_impact_2d` (dynamic GEM every 0.5 ms frame of the DEM intruder
/// impact, exact accelerations, noiseless); see [`gem_impact_checks`].
#[cfg(all(feature = "gem", feature = "dem"))]
pub fn gem_impact_validation() -> Result<Vec<CheckLine>, String> {
    gem_impact_validation_plots(None)
}

/// [`gem_impact_validation`]; with `plots`, the Fig. 3.9 and 3.10 SVGs of the exact-acceleration
/// run are written there ([`gem_impact_plots`]).
#[cfg(all(feature = "gem", feature = "dem"))]
pub fn gem_impact_validation_plots(plots: Option<&Path>) -> Result<Vec<CheckLine>, String> {
    let t0 = Instant::now();
    let dir = scratch_dir("gem-impact");
    let run = dir.join("gem_impact_2d.h5");
    run_embedded("gem_impact_2d", &[], &to_file(&run))?;
    let mut lines = gem_impact_checks(&run, t0)?;
    if let Some(p) = plots {
        gem_impact_plots(&run, p)?;
    }
    // Finite-difference accelerations (ch. 3.3.2): the mean eq. 2.15 error over the solved
    // frames against the filter setting, exact centres and with a 10 µm centroid error, reported
    // against the error of knowing nothing.
    for (order, cutoff, noise) in [
        (0usize, 1.0f64, 0.0f64),
        (4, 0.5, 0.0),
        (8, 0.25, 0.0),
        (0, 1.0, 1e-5),
        (8, 0.25, 1e-5),
        (16, 0.1, 1e-5),
    ] {
        let t0 = Instant::now();
        let fd = format!(
            "couplers[0].params.acceleration={{finite_difference: {{order: {order}, cutoff: {cutoff}, position_noise: {noise}}}}}"
        );
        run_embedded("gem_impact_2d", &[fd], &to_file(&run))?;
        let err = run_series(&run, "measure/error")?;
        let status = run_series(&run, "gem/status")?;
        let errs: Vec<f64> = (1..err.len())
            .filter(|&k| status[k].1[0] == 0.0)
            .map(|k| err[k].1[0])
            .collect();
        let mean = errs.iter().sum::<f64>() / errs.len() as f64;
        lines.push(line(
            &format!("gem_impact_fd_order{order}_cutoff{cutoff}_noise{noise}_mean_error"),
            mean,
            1.0,
            0.0,
            ErrorKind::AtMost,
            t0,
        ));
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(lines)
}

/// The check lines of a `gem_impact_2d` run file. The DEM runs with `limit_damping` (the damped
/// normal force clamped at ≥ 0), so the forces GEM is handed are cohesionless at every frame
/// (`measure.truth_tension = 0`, checked); every frame from GEM's first inference on (200 frames
/// of 0.5 ms from 1.1 s) must be solved, and at every frame the
/// eq. 2.15 error and the intruder's vertical force (relative to its peak, the Fig. 3.9 curve)
/// must be ≤ 1e-4 — no frame is excluded. The Fig. 3.10 profile (running max |F| per 2 cm bin
/// from the intruder) of the inferred forces matches the DEM's to 1e-3 relative in every bin.
/// The DEM's intruder force equals the sum of its contact records (1e-9 of the peak).
#[cfg(all(feature = "gem", feature = "dem"))]
pub fn gem_impact_checks(run: &Path, t0: Instant) -> Result<Vec<CheckLine>, String> {
    let err = run_series(run, "measure/error")?;
    let tension = run_series(run, "measure/truth_tension")?;
    let status = run_series(run, "gem/status")?;
    let inferred = run_series(run, "gem/tracked_force")?;
    let truth = run_series(run, "measure/truth_tracked_force")?;
    let dem = run_series(run, "bed/intruder_force")?;
    let prof = run_series(run, "gem/max_force_profile")?;
    let tprof = run_series(run, "measure/truth_max_force_profile")?;
    let peak = dem.iter().map(|(_, f)| f[1].abs()).fold(0.0, f64::max);
    let mut worst_sum = 0.0f64;
    for ((_, a), (_, b)) in truth.iter().zip(&dem) {
        if a.len() == 3 {
            worst_sum = worst_sum.max((a[1] - b[1]).abs() / peak);
        }
    }
    // GEM's outputs at frame k are the inference of the measurement handed out at frame k − 1;
    // GEM starts at its `start` time (1.1 s): the frames from its first solved one on count.
    let first = (1..err.len())
        .find(|&k| status[k].1[0] == 0.0)
        .unwrap_or(err.len());
    let frames = err.len() - first;
    let (mut unsolved, mut attractive) = (0usize, 0usize);
    let (mut worst, mut worst_force, mut worst_frame) = (0.0f64, 0.0f64, 0.0f64);
    for k in first..err.len() {
        if status[k].1[0] != 0.0 {
            unsolved += 1;
            continue;
        }
        attractive += usize::from(tension[k - 1].1[0] > 0.0);
        let e = err[k].1[0];
        if e > worst {
            worst = e;
            worst_frame = err[k].0;
        }
        worst_force = worst_force.max((inferred[k].1[1] - truth[k - 1].1[1]).abs() / peak);
    }
    let (g, t) = match (prof.last(), tprof.len().checked_sub(2).map(|k| &tprof[k])) {
        (Some(g), Some(t)) => (&g.1, &t.1),
        _ => return Err("gem_impact_2d: no profile frames".into()),
    };
    let prof_diff = g
        .iter()
        .zip(t)
        .filter(|(_, t)| **t > 0.0)
        .map(|(g, t)| (g - t).abs() / t)
        .fold(0.0f64, f64::max);
    tracing::info!(
        "gem_impact_2d: {frames} frames, {unsolved} not solved, {attractive} with attractive DEM contacts; worst eq. 2.15 {worst:.2e} at t = {worst_frame:.4} s; intruder peak {peak:.1} N/m"
    );
    Ok(vec![
        line(
            "gem_impact_frames",
            frames as f64,
            200.0,
            0.0,
            ErrorKind::AtLeast,
            t0,
        ),
        line(
            "gem_impact_unsolved_frames",
            unsolved as f64,
            0.0,
            0.0,
            ErrorKind::AtMost,
            t0,
        ),
        line(
            "gem_impact_frames_with_attractive_dem_contacts",
            attractive as f64,
            0.0,
            0.0,
            ErrorKind::AtMost,
            t0,
        ),
        line(
            "gem_impact_worst_error_every_frame",
            worst,
            1e-4,
            0.0,
            ErrorKind::AtMost,
            t0,
        ),
        line(
            "gem_impact_intruder_force_fig3_9",
            worst_force,
            1e-4,
            0.0,
            ErrorKind::AtMost,
            t0,
        ),
        line(
            "gem_impact_max_force_profile_fig3_10",
            prof_diff,
            1e-3,
            0.0,
            ErrorKind::AtMost,
            t0,
        ),
        line(
            "gem_impact_dem_intruder_force_is_contact_sum",
            worst_sum,
            1e-9,
            0.0,
            ErrorKind::AtMost,
            t0,
        ),
    ])
}

/// The thesis' impact figures from a `gem_impact_2d` run file, as SVGs in `dir` (`crate::plot`):
/// `gem_impact_fig3_9.svg`, the intruder's vertical force against time since GEM's start
/// (1.1 s), inferred (eq. 3.18) and DEM, on linear axes like Fig. 3.9;
/// `gem_impact_fig3_10.svg`, the maximum contact force so far against distance from the intruder
/// centre (2 cm bins, bin centres), inferred and DEM, on log-log axes, like Fig. 3.10.
#[cfg(all(feature = "gem", feature = "dem"))]
pub fn gem_impact_plots(run: &Path, dir: &Path) -> Result<(), String> {
    use crate::plot::{linear_svg, loglog_svg, Series};
    let status = run_series(run, "gem/status")?;
    let inferred = run_series(run, "gem/tracked_force")?;
    let truth = run_series(run, "measure/truth_tracked_force")?;
    let prof = run_series(run, "gem/max_force_profile")?;
    let tprof = run_series(run, "measure/truth_max_force_profile")?;
    let t_start = 1.1;
    // Frame k's inference is of the measurement handed out at frame k − 1 (its time).
    let (mut gem, mut dem) = (Vec::new(), Vec::new());
    for k in 1..status.len() {
        if status[k].1[0] == 0.0 && inferred[k].1.len() == 3 && truth[k - 1].1.len() == 3 {
            let t = truth[k - 1].0 - t_start;
            gem.push((t, inferred[k].1[1]));
            dem.push((t, truth[k - 1].1[1]));
        }
    }
    let fig9 = linear_svg(
        "gem_impact_2d: intruder vertical force (Fig. 3.9)",
        "time since 1.1 s (s)",
        "force on the intruder, vertical (N/m)",
        &[
            Series {
                label: "DEM".into(),
                points: dem,
            },
            Series {
                label: "GEM, eq. 3.18".into(),
                points: gem,
            },
        ],
    );
    let bins = |v: &[f64]| -> Vec<(f64, f64)> {
        v.iter()
            .enumerate()
            .map(|(i, f)| (0.02 * (i as f64 + 0.5), *f))
            .collect()
    };
    let (g, t) = match (prof.last(), tprof.len().checked_sub(2).map(|k| &tprof[k])) {
        (Some(g), Some(t)) => (&g.1, &t.1),
        _ => return Err("gem_impact_2d: no profile frames".into()),
    };
    let fig10 = loglog_svg(
        "gem_impact_2d: maximum contact force vs distance (Fig. 3.10)",
        "distance from the intruder centre (m)",
        "maximum contact force so far (N/m)",
        &[
            Series {
                label: "DEM".into(),
                points: bins(t),
            },
            Series {
                label: "GEM, eq. 3.18".into(),
                points: bins(g),
            },
        ],
    );
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    for (name, svg) in [
        ("gem_impact_fig3_9.svg", fig9),
        ("gem_impact_fig3_10.svg", fig10),
    ] {
        let p = dir.join(name);
        std::fs::write(&p, svg).map_err(|e| format!("{}: {e}", p.display()))?;
    }
    Ok(())
}

/// Runs an embedded scene with overrides; no output file unless `out` is given.
pub fn run_embedded(
    name: &str,
    overrides: &[String],
    opts: &RunOptions,
) -> Result<RunSummary, String> {
    let (scene, base) = scenarios::load(Some(name), overrides)?;
    run_scene(scene, &registry(), &base, opts).map_err(|e| e.to_string())
}

/// A scratch directory for validation files.
pub fn scratch_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grainflow-{tag}-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&d);
    d
}

/// Largest check error of a run (its checks compare against the closed form).
fn max_check_error(s: &RunSummary) -> f64 {
    s.checks.iter().map(|c| c.error).fold(0.0, f64::max)
}

/// Coupled-oscillator error of the soft oscillator's final position against the closed form, at a
/// fixed window `w` (s), and the run's wall time. (The stiff one's error is set by its own
/// sub-step, 3e-6 m, not by the window.)
pub fn coupled_error(w: f64, extrapolate: bool) -> Result<(f64, f64), String> {
    let o = vec![
        format!("schedule.max_window={w}"),
        "schedule.window=fixed".into(),
        format!("couplers[0].params.extrapolate={extrapolate}"),
    ];
    let t0 = Instant::now();
    let s = run_embedded("coupled_oscillators", &o, &RunOptions::default())?;
    let e = s
        .checks
        .iter()
        .find(|c| c.name == "soft_position_at_end")
        .map(|c| c.error)
        .ok_or("no soft check")?;
    Ok((e, t0.elapsed().as_secs_f64()))
}

/// Every dataset of two run files outside `/timing` compared bit for bit; returns the number of
/// datasets compared, or the first difference.
pub fn compare_runs(a: &Path, b: &Path) -> Result<usize, String> {
    fn walk(ga: &hdf5::Group, gb: &hdf5::Group, path: &str, n: &mut usize) -> Result<(), String> {
        let mut names = ga.member_names().map_err(|e| e.to_string())?;
        names.sort();
        let mut nb = gb.member_names().map_err(|e| e.to_string())?;
        nb.sort();
        let strip = |v: &Vec<String>| {
            v.iter()
                .filter(|x| x.as_str() != "timing")
                .cloned()
                .collect::<Vec<_>>()
        };
        if strip(&names) != strip(&nb) {
            return Err(format!("{path}: members differ: {names:?} vs {nb:?}"));
        }
        for m in strip(&names) {
            let p = format!("{path}/{m}");
            if let (Ok(da), Ok(db)) = (ga.dataset(&m), gb.dataset(&m)) {
                if da.shape() != db.shape() {
                    return Err(format!("{p}: shapes {:?} vs {:?}", da.shape(), db.shape()));
                }
                let same = match da.dtype().map_err(|e| e.to_string())?.size() {
                    8 => {
                        let x: Vec<u64> = da.read_raw().map_err(|e| format!("{p}: {e}"))?;
                        let y: Vec<u64> = db.read_raw().map_err(|e| format!("{p}: {e}"))?;
                        x == y
                    }
                    _ => {
                        let x: Vec<u8> = da.read_raw().map_err(|e| format!("{p}: {e}"))?;
                        let y: Vec<u8> = db.read_raw().map_err(|e| format!("{p}: {e}"))?;
                        x == y
                    }
                };
                if !same {
                    return Err(format!("{p}: values differ"));
                }
                *n += 1;
            } else {
                let sa = ga.group(&m).map_err(|e| format!("{p}: {e}"))?;
                let sb = gb.group(&m).map_err(|e| format!("{p}: {e}"))?;
                walk(&sa, &sb, &p, n)?;
            }
        }
        Ok(())
    }
    let fa = hdf5::File::open(a).map_err(|e| format!("{}: {e}", a.display()))?;
    let fb = hdf5::File::open(b).map_err(|e| format!("{}: {e}", b.display()))?;
    let mut n = 0;
    walk(&fa, &fb, "", &mut n)?;
    Ok(n)
}

fn line(
    name: &str,
    measured: f64,
    reference: f64,
    tol: f64,
    kind: ErrorKind,
    t0: Instant,
) -> CheckLine {
    CheckLine::new(
        name,
        measured,
        reference,
        tol,
        kind,
        t0.elapsed().as_secs_f64(),
    )
}

/// 0 when two run files are bit-identical outside `/timing`, 1 otherwise (the difference logged).
fn differs(a: &Path, b: &Path) -> f64 {
    match compare_runs(a, b) {
        Ok(_) => 0.0,
        Err(e) => {
            tracing::warn!("{} and {} differ: {e}", a.display(), b.display());
            1.0
        }
    }
}

/// A check that must come out exactly zero (a count of differences).
fn exact(name: &str, measured: f64, t0: Instant) -> CheckLine {
    line(name, measured, 0.0, 0.0, ErrorKind::Absolute, t0)
}

fn to_file(p: &Path) -> RunOptions {
    RunOptions {
        out: Some(p.to_path_buf()),
        ..Default::default()
    }
}

fn runtime_suite(quick: bool) -> Result<Vec<CheckLine>, String> {
    let mut out = Vec::new();
    // 1. Sub-cycling: with windows of 0.05 s (the output interval; the soft actor's stable step is
    //    0.063 s) the stiff actor takes ceil(0.05 / (0.01·2π/100)) = 80 sub-steps per window and
    //    the soft one a single step: stable steps two orders of magnitude apart.
    let t0 = Instant::now();
    let s = run_embedded(
        "coupled_oscillators",
        &["schedule.max_window=1.0".into()],
        &RunOptions::default(),
    )?;
    let per_window = |name: &str| {
        s.actors
            .iter()
            .find(|a| a.name == name)
            .map(|a| a.substeps as f64 / a.windows as f64)
            .unwrap_or(f64::NAN)
    };
    let dt = |omega: f64| 0.01 * 2.0 * std::f64::consts::PI / omega;
    let w = 0.05;
    out.push(line(
        "runtime.subcycling_stiff_substeps_per_window",
        per_window("stiff"),
        (w / dt(100.0)).ceil(),
        0.0,
        ErrorKind::Absolute,
        t0,
    ));
    out.push(line(
        "runtime.subcycling_soft_substeps_per_window",
        per_window("soft"),
        (w / dt(1.0)).ceil(),
        0.0,
        ErrorKind::Absolute,
        t0,
    ));

    // 2. Convergence order of the coupling, with and without the force-rate extrapolation.
    // Windows that divide the output interval (0.05 s), so every window has the same length.
    let ws: &[f64] = if quick {
        &[0.025, 0.0125]
    } else {
        &[0.05, 0.025, 0.0125, 0.00625]
    };
    for (extrap, expected) in [(true, 2.0), (false, 1.0)] {
        let t0 = Instant::now();
        let errs: Vec<f64> = ws
            .iter()
            .map(|w| coupled_error(*w, extrap).map(|e| e.0))
            .collect::<Result<_, _>>()?;
        let n = errs.len();
        let order = (errs[n - 2] / errs[n - 1]).log2();
        let tag = if extrap {
            "linear_extrapolation"
        } else {
            "constant_force"
        };
        out.push(line(
            &format!("runtime.coupling_order_{tag}"),
            order,
            expected,
            0.2,
            ErrorKind::Absolute,
            t0,
        ));
    }

    // 3. The default scene meets its closed-form checks.
    let t0 = Instant::now();
    let s = run_embedded("coupled_oscillators", &[], &RunOptions::default())?;
    out.push(line(
        "runtime.coupled_error_vs_closed_form",
        max_check_error(&s),
        0.0,
        1e-3,
        ErrorKind::AtMost,
        t0,
    ));

    // 4. Rollback: an injected instability at t = 0.5 s is retried at half the window; the result is
    //    bit-identical to a run that lands on t = 0.505 s from the start.
    let t0 = Instant::now();
    let dir = scratch_dir("validate");
    let (a, b) = (dir.join("rollback.h5"), dir.join("breakpoint.h5"));
    let inj = "actors[1].params.inject_instability={from: 0.5, to: 0.501, above_window: 0.006}";
    let land = "schedule.breakpoints=[0.505]".to_string();
    let sa = run_embedded("coupled_oscillators", &[inj.into()], &to_file(&a))?;
    run_embedded(
        "coupled_oscillators",
        std::slice::from_ref(&land),
        &to_file(&b),
    )?;
    out.push(line(
        "runtime.rollback_windows_rejected",
        sa.rejected as f64,
        1.0,
        0.0,
        ErrorKind::Absolute,
        t0,
    ));
    out.push(exact(
        "runtime.rollback_equals_smaller_window",
        differs(&a, &b),
        t0,
    ));

    let _ = std::fs::remove_dir_all(&dir);

    // 5-6. Determinism and resume (stopped at t = 1 s).
    out.extend(repeat_and_resume("runtime", "coupled_oscillators", 1.0)?);
    Ok(out)
}

/// Determinism and resume of an embedded scene, through the runtime's output and checkpoint
/// files: `<prefix>.repeat_run_identical` (two runs give identical output files) and
/// `<prefix>.resume_matches_uninterrupted` (a run stopped at `stop_at` s with a checkpoint, then
/// resumed from it, writes the same file as an uninterrupted run; 1 if it did not stop early).
/// `stop_at` must be a window edge of the uninterrupted run (an output time), as where Ctrl-C
/// stops: a stop inside a window adds an edge there, which changes the sub-steps of that window
/// and so the trajectory (measured: `dem_oedometer_2d` stopped at 0.45 s differs from 0.5 s on).
fn repeat_and_resume(prefix: &str, scene: &str, stop_at: f64) -> Result<Vec<CheckLine>, String> {
    let dir = scratch_dir(&format!("repeat-{scene}"));
    let (full, again, part, ck) = (
        dir.join("full.h5"),
        dir.join("again.h5"),
        dir.join("part.h5"),
        dir.join("part.ckpt.h5"),
    );
    let t0 = Instant::now();
    run_embedded(scene, &[], &to_file(&full))?;
    run_embedded(scene, &[], &to_file(&again))?;
    let repeat = exact(
        &format!("{prefix}.repeat_run_identical"),
        differs(&full, &again),
        t0,
    );
    let t0 = Instant::now();
    let stop = RunOptions {
        stop_at: Some(stop_at),
        checkpoint: Some(ck.clone()),
        ..to_file(&part)
    };
    let stopped = run_embedded(scene, &[], &stop)?.stopped_early;
    run_embedded(
        scene,
        &[],
        &RunOptions {
            resume: Some(ck),
            ..to_file(&part)
        },
    )?;
    let d = if stopped { differs(&full, &part) } else { 1.0 };
    let resume = exact(&format!("{prefix}.resume_matches_uninterrupted"), d, t0);
    let _ = std::fs::remove_dir_all(&dir);
    Ok(vec![repeat, resume])
}

/// An actor that does nothing but take one sub-step per window: measures the scheduler's cost.
struct Null;

impl Actor for Null {
    fn ports(&self) -> Ports {
        null_ports()
    }
    fn stable_step(&self) -> f64 {
        f64::INFINITY
    }
    fn advance(&mut self, _w: &Window<'_>) -> Result<AdvanceReport, ActorError> {
        Ok(AdvanceReport { substeps: 1 })
    }
    fn publish(&mut self, _port: &str, now: Time) -> Result<Field, ActorError> {
        Ok(Field::scalar("s", now.secs()))
    }
    fn snapshot(&self) -> Result<Vec<u8>, ActorError> {
        Ok(Vec::new())
    }
    fn restore(&mut self, _s: &[u8]) -> Result<(), ActorError> {
        Ok(())
    }
}

fn null_ports() -> Ports {
    Ports {
        produces: vec![PortSpec::new("clock", FieldKind::Scalar, "s", "the time")],
        consumes: vec![],
    }
}

/// Registers the benchmark's `null` actor (a test registering its own kind).
pub fn register_null(reg: &mut Registry) {
    reg.register_actor(ActorEntry {
        kind: "noop",
        doc: "does nothing; measures scheduler overhead",
        params: &[],
        ports: null_ports,
        build: |_ctx| Ok(Box::new(Null)),
    });
}

fn runtime_bench(quick: bool) -> Vec<BenchLine> {
    let mut reg = registry();
    register_null(&mut reg);
    let windows: u64 = if quick { 2_000 } else { 20_000 };
    let mut out = Vec::new();
    for n in [1usize, 2, 4] {
        for rollback in [false, true] {
            let end = windows as f64 * 1e-3;
            let mut yaml = format!(
                "name: bench\nschedule: {{ end_time: {end}, max_window: 1.0e-3, window: fixed, rollback: {rollback} }}\noutput: {{ fields: [] }}\nactors:\n"
            );
            for i in 0..n {
                yaml.push_str(&format!("  - {{ name: a{i}, kind: noop }}\n"));
            }
            let scene =
                match grainflow_runtime::config::scene::Scene::from_yaml(&yaml, "bench", &[]) {
                    Ok(s) => s,
                    Err(e) => {
                        eprintln!("bench scene: {e}");
                        continue;
                    }
                };
            let t0 = Instant::now();
            let r = run_scene(scene, &reg, Path::new("."), &RunOptions::default());
            let wall = t0.elapsed().as_secs_f64();
            if let Err(e) = r {
                eprintln!("bench run: {e}");
                continue;
            }
            out.push(BenchLine {
                name: format!(
                    "runtime.window_overhead_{n}actors{}",
                    if rollback { "_rollback" } else { "" }
                ),
                n: n as u64,
                steps: windows,
                threads: rayon_threads(),
                wall_s: wall,
                extra: vec![(
                    "us_per_window".into(),
                    format!("{:.2}", 1e6 * wall / windows as f64),
                )],
            });
        }
    }
    out
}

fn rayon_threads() -> usize {
    grainflow_runtime::par::threads()
}

/// `grainflow validate gas` / `bench gas`: the SPH gas actor and the gas–grain `drag` coupler
/// (issue 6), on the scenes `scenarios/gas_*.yaml` run by the scheduler and read back from their
/// output files.
///
/// 1. DUSTYBOX (`gas_dustybox`): slip `v̄_g − v̄_s` against `Δv₀ exp(−t/t_s)` and the centre-of-mass
///    velocity, every window, for `t_s` 100× below and 10× above the window (the gas takes 4
///    sub-steps per window). The grains' momentum counts the drag impulse still in flight
///    (handed to them over the next window); the slip of the grains' own velocity, one window
///    late, is reported as `*_lagged` (information, not a check).
/// 2. Darcy (`gas_darcy`): pressure gradient fitted to three probes inside a fixed bed (flow
///    downward, so `dp/dz > 0`), averaged over every window from 0.1 s to 0.3 s, against
///    `μ_g q/k`, `q = ρ_j v_in/ρ_gas` (the inlet's mass flux over the pores' mean intrinsic
///    density; μ_g, k, ρ_j, v_in, c² from the scene), tol 2 %.
/// 3. Fluidisation (`gas_fluidisation`): the pressure drop across the bed (probes above and
///    below it, each more than a kernel from every face) when the bed lifts off its floor, and
///    the grains' force there ([`gas::fluidisation`]), against `(1 − ε)(ρ_grain − ρ_g) g H`
///    from the grains' mass, tol 5 %; the same drop from window-mean probes is a third line.
/// 4. Momentum (`gas_momentum`): gas + grains + in-flight momentum, largest change between
///    consecutive exchanges relative to the initial momentum, ≤ 1e-12.
/// 5. Extremes (`gas_jet_bed` with overrides): k = 1e-12 m², jet 300 m/s, bare substrate, grains
///    at the switch porosity: each run ends normally or with an instability diagnostic, and
///    publishes only finite numbers (the scheduler rejects a NaN as an instability).
/// 6. Bed at rest (`gas_bed_rest`): a gas-filled bed on a substrate under ambient pressure holds
///    it at every probe (inside, at the surface, above) to 1e-3 of the ambient, from t = 0.
/// 7. Switch porosity (`gas_darcy` at ε = 0.38): the drag coefficient's largest change between
///    windows at gas particles in the blend band beyond its smooth dependence on slip, density
///    and ε, against a hundredth (the jump is about 1 in ln K).
#[cfg(feature = "sph")]
pub mod gas {
    use super::{line, scratch_dir, to_file};
    use crate::{registry, run_scene};
    use grainflow_couplers::drag::{DragParams, PermeabilityParam};
    use grainflow_runtime::config::scene::Scene;
    use grainflow_runtime::scheduler::RunSummary;
    use grainflow_runtime::{BenchLine, CheckLine, ErrorKind};
    use grainflow_sph::gas::params::GAS_CONSTANT;
    use grainflow_sph::gas::SphGasParams;
    use std::path::{Path, PathBuf};
    use std::time::Instant;

    pub const DUSTYBOX: &str = include_str!("../scenarios/gas_dustybox.yaml");
    pub const DARCY: &str = include_str!("../scenarios/gas_darcy.yaml");
    pub const FLUIDISATION: &str = include_str!("../scenarios/gas_fluidisation.yaml");
    pub const MOMENTUM: &str = include_str!("../scenarios/gas_momentum.yaml");
    pub const JET_BED: &str = include_str!("../scenarios/gas_jet_bed.yaml");

    /// The parameters of a scene's gas actor (kind `sph_gas`) and drag coupler (kind `drag`),
    /// with overrides: the checks compute their references from these.
    /// Index of the scene's `sph_gas` actor in its `actors` list (for an override path).
    fn gas_actor_index(text: &str, name: &str) -> Result<usize, String> {
        Scene::from_yaml(text, &format!("scenarios/{name}.yaml"), &[])
            .map_err(|e| e.to_string())?
            .actors
            .iter()
            .position(|a| a.kind == "sph_gas")
            .ok_or(format!("{name}: no sph_gas actor"))
    }

    pub fn scene_params(
        text: &str,
        name: &str,
        overrides: &[String],
    ) -> Result<(SphGasParams, DragParams), String> {
        let scene = Scene::from_yaml(text, &format!("scenarios/{name}.yaml"), overrides)
            .map_err(|e| e.to_string())?;
        let gas = scene
            .actors
            .iter()
            .find(|a| a.kind == "sph_gas")
            .ok_or(format!("{name}: no sph_gas actor"))?;
        let drag = scene
            .couplers
            .iter()
            .find(|c| c.kind == "drag")
            .ok_or(format!("{name}: no drag coupler"))?;
        let g: SphGasParams = gas
            .params
            .deserialize(&gas.path)
            .map_err(|e| e.to_string())?;
        let d: DragParams = drag
            .params
            .deserialize(&drag.path)
            .map_err(|e| e.to_string())?;
        Ok((g, d))
    }

    /// A fixed permeability (m²) of the drag coupler, or an error naming the scene.
    fn permeability(d: &DragParams, name: &str) -> Result<f64, String> {
        match d.permeability {
            PermeabilityParam::Value(k) => Ok(k),
            PermeabilityParam::Named(_) => {
                Err(format!("{name}: the check needs a fixed permeability"))
            }
        }
    }

    /// Runs a scene text with overrides, writing `out` when given.
    pub fn run_text(
        text: &str,
        name: &str,
        overrides: &[String],
        out: Option<&Path>,
    ) -> Result<RunSummary, String> {
        let scene = Scene::from_yaml(text, &format!("scenarios/{name}.yaml"), overrides)
            .map_err(|e| e.to_string())?;
        let opts = out.map(to_file).unwrap_or_default();
        run_scene(scene, &registry(), Path::new("."), &opts).map_err(|e| e.to_string())
    }

    /// A dataset of a run file as rows (frames) of `cols` numbers.
    pub fn read_rows(path: &Path, name: &str) -> Result<Vec<Vec<f64>>, String> {
        let f = hdf5::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let ds = f.dataset(name).map_err(|e| format!("{name}: {e}"))?;
        let shape = ds.shape();
        let data: Vec<f64> = ds.read_raw().map_err(|e| format!("{name}: {e}"))?;
        let cols = if shape.len() > 1 { shape[1] } else { 1 };
        Ok(data.chunks(cols.max(1)).map(|c| c.to_vec()).collect())
    }

    /// One gas particle of a frame: position, velocity, mass.
    pub type GasParticle = ([f64; 3], [f64; 3], f64);

    /// Per-frame gas particle data of a run file (`gas.particles` and `gas.mass` written).
    pub struct GasFrames {
        pub t: Vec<f64>,
        /// Per frame: (position, velocity, mass) of every fluid particle.
        pub parts: Vec<Vec<GasParticle>>,
    }

    /// Reads the gas particles and masses of every frame of `path`.
    pub fn gas_frames(path: &Path) -> Result<GasFrames, String> {
        let t = read_rows(path, "time")?.into_iter().map(|r| r[0]).collect();
        let off = read_rows(path, "gas/particles/offset")?;
        let cnt = read_rows(path, "gas/particles/count")?;
        let x = read_rows(path, "gas/particles/position")?;
        let v = read_rows(path, "gas/particles/velocity")?;
        let m = read_rows(path, "gas/mass/value")?;
        let moff = read_rows(path, "gas/mass/offset")?;
        let parts = (0..off.len())
            .map(|f| {
                let (o, n, mo) = (off[f][0] as usize, cnt[f][0] as usize, moff[f][0] as usize);
                (0..n)
                    .map(|j| {
                        let (a, b) = (&x[o + j], &v[o + j]);
                        ([a[0], a[1], a[2]], [b[0], b[1], b[2]], m[mo + j][0])
                    })
                    .collect()
            })
            .collect();
        Ok(GasFrames { t, parts })
    }

    fn out_file(tag: &str) -> PathBuf {
        scratch_dir("gas").join(format!("{tag}.h5"))
    }

    /// The override list of a check's run: `schedule.end_time = end`, then `overrides`.
    fn end_and(end: f64, overrides: &[&str]) -> Vec<String> {
        std::iter::once(format!("schedule.end_time={end}"))
            .chain(overrides.iter().map(|s| s.to_string()))
            .collect()
    }

    /// An output file for a run of scene `tag` with `overrides` (one per distinct list, so that
    /// runs with different overrides may go in parallel, as the tests do).
    fn out_file_for(tag: &str, overrides: &[&str]) -> PathBuf {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        overrides.hash(&mut h);
        out_file(&format!("{tag}_{:016x}", h.finish()))
    }

    /// DUSTYBOX result: largest slip error over the frames relative to Δv₀, largest change of the
    /// centre-of-mass velocity, the same slip error with the grains' own (lagged) velocity, and
    /// t_s / window.
    #[derive(Clone, Copy, Debug)]
    pub struct Dustybox {
        pub slip_error: f64,
        pub com_error: f64,
        pub lagged_error: f64,
        pub ts_over_window: f64,
    }

    /// Runs DUSTYBOX with drag coefficient `k` for `end` seconds.
    pub fn dustybox(k: f64, end: f64) -> Result<Dustybox, String> {
        let out = out_file(&format!("dustybox_{k}"));
        let o = vec![
            format!("couplers[0].params.constant_coefficient={k}"),
            format!("schedule.end_time={end}"),
        ];
        let s = run_text(DUSTYBOX, "gas_dustybox", &o, Some(&out))?;
        let window = 2.5e-4;
        let t = read_rows(&out, "time")?;
        let pg = read_rows(&out, "gas/momentum")?;
        let ps = read_rows(&out, "grains/momentum")?;
        let pf = read_rows(&out, "drag/inflight_momentum")?;
        let mg = read_rows(&out, "gas/total_mass")?;
        let ms = read_rows(&out, "grains/total_mass")?;
        let (m_g, m_s) = (mg[0][0], ms[0][0]);
        // The phase densities of the discrete system: the gas's summation density (1 kg/m³ on the
        // lattice) and the grains' mass over the gas particles' volume V = Σ m_g/ρ_g = M_g/ρ_g
        // (the volume the gas SPH discretises; the box volume differs from it by the kernel's
        // lattice quadrature).
        let rho_g = 1.0;
        let rho_s = m_s * rho_g / m_g;
        tracing::info!("dustybox: M_s/M_g = {:.9}", m_s / m_g);
        let ts = rho_g * rho_s / (k * (rho_g + rho_s));
        let dv0 = pg[0][0] / m_g - ps[0][0] / m_s;
        let com0 = (pg[0][0] + ps[0][0]) / (m_g + m_s);
        let (mut slip_e, mut com_e, mut lag_e) = (0.0f64, 0.0f64, 0.0f64);
        for i in 0..t.len() {
            let exact = dv0 * (-t[i][0] / ts).exp();
            let slip = pg[i][0] / m_g - (ps[i][0] + pf[i][0]) / m_s;
            let lagged = pg[i][0] / m_g - ps[i][0] / m_s;
            slip_e = slip_e.max((slip - exact).abs() / dv0.abs());
            lag_e = lag_e.max((lagged - exact).abs() / dv0.abs());
            let com = (pg[i][0] + ps[i][0] + pf[i][0]) / (m_g + m_s);
            com_e = com_e.max((com - com0).abs() / com0.abs());
        }
        if s.windows == 0 {
            return Err("no windows".into());
        }
        Ok(Dustybox {
            slip_error: slip_e,
            com_error: com_e,
            lagged_error: lag_e,
            ts_over_window: ts / window,
        })
    }

    /// Largest change of total momentum (gas + grains + in flight) between consecutive exchanges,
    /// relative to the initial total momentum.
    pub fn momentum_drift(end: f64, overrides: &[&str]) -> Result<(f64, f64), String> {
        let out = out_file_for("momentum", overrides);
        let ov = end_and(end, overrides);
        let s = run_text(MOMENTUM, "gas_momentum", &ov, Some(&out))?;
        let pg = read_rows(&out, "gas/momentum")?;
        let ps = read_rows(&out, "grains/momentum")?;
        let pf = read_rows(&out, "drag/inflight_momentum")?;
        let total = |i: usize| [0, 1, 2].map(|c| pg[i][c] + ps[i][c] + pf[i][c]);
        let p0 = total(0);
        let norm = (p0[0] * p0[0] + p0[1] * p0[1] + p0[2] * p0[2]).sqrt();
        let mut worst = 0.0f64;
        for i in 1..pg.len() {
            let (a, b) = (total(i - 1), total(i));
            let d = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2) + (b[2] - a[2]).powi(2)).sqrt();
            worst = worst.max(d / norm);
        }
        // How much momentum the grains took: the check must exercise the coupling.
        let grains = (ps[ps.len() - 1][0].powi(2)
            + ps[ps.len() - 1][1].powi(2)
            + ps[ps.len() - 1][2].powi(2))
        .sqrt()
            / norm;
        let _ = s;
        Ok((worst, grains))
    }

    pub const DARCY_PERIODIC: &str = include_str!("../scenarios/gas_darcy_periodic.yaml");

    /// Mean of a per-particle scalar field of every frame.
    fn frame_means(path: &Path, name: &str) -> Result<Vec<f64>, String> {
        let v = read_rows(path, &format!("{name}/value"))?;
        let o = read_rows(path, &format!("{name}/offset"))?;
        let c = read_rows(path, &format!("{name}/count"))?;
        Ok((0..o.len())
            .map(|f| {
                let (a, n) = (o[f][0] as usize, c[f][0] as usize);
                (a..a + n).map(|i| v[i][0]).sum::<f64>() / n.max(1) as f64
            })
            .collect())
    }

    /// The periodic Darcy column (`gas_darcy_periodic`): the measured superficial velocity
    /// `q = ε v̄` and the reference `k ρ_i g_b / μ` of the frame with the largest relative
    /// deviation from 5 ms on, and that deviation.
    #[derive(Clone, Copy, Debug)]
    pub struct DarcyPeriodic {
        pub q: f64,
        pub reference: f64,
        pub worst: f64,
    }

    /// Start of the compared frames of the periodic column (s): many drag stopping times.
    pub const DARCY_PERIODIC_FROM: f64 = 5e-3;

    /// Runs the periodic Darcy column for `end` seconds (see the scene's header).
    pub fn darcy_periodic(end: f64, overrides: &[&str]) -> Result<DarcyPeriodic, String> {
        let out = out_file_for("darcy_periodic", overrides);
        let ov = end_and(end, overrides);
        run_text(DARCY_PERIODIC, "gas_darcy_periodic", &ov, Some(&out))?;
        let t = read_rows(&out, "time")?;
        let p = read_rows(&out, "gas/momentum")?;
        let m = read_rows(&out, "gas/total_mass")?;
        let pr = frame_means(&out, "gas/pressure")?;
        let eps = frame_means(&out, "drag/porosity")?;
        // From the scene: the gas's body force g_b (along −z), k and μ of the coupler,
        // c² = R T/M.
        let (gp, dp) = scene_params(DARCY_PERIODIC, "gas_darcy_periodic", &ov)?;
        let (g, k, mu) = (
            -gp.gravity[2],
            permeability(&dp, "gas_darcy_periodic")?,
            dp.gas_viscosity,
        );
        let c2 = GAS_CONSTANT * gp.temperature / gp.molar_mass;
        let mut r = DarcyPeriodic {
            q: f64::NAN,
            reference: f64::NAN,
            worst: -1.0,
        };
        for f in 0..t.len() {
            if t[f][0] < DARCY_PERIODIC_FROM - 1e-12 {
                continue;
            }
            let q = -eps[f] * p[f][2] / m[f][0];
            let reference = k * (pr[f] / c2) * g / mu;
            let dev = (q / reference - 1.0).abs();
            tracing::info!(
                "darcy periodic: t = {:.3} s, q = {q:.6e} m/s, k rho_i g/mu = {reference:.6e}, eps = {:.5}",
                t[f][0],
                eps[f]
            );
            if dev > r.worst {
                r = DarcyPeriodic {
                    q,
                    reference,
                    worst: dev,
                };
            }
        }
        if r.worst < 0.0 {
            return Err(format!(
                "darcy periodic: no frame after {DARCY_PERIODIC_FROM} s"
            ));
        }
        Ok(r)
    }

    /// Start of the steady part of the Darcy run (s): the pressure field's relaxation time is
    /// about 0.025 s (the upper free gas's compliance times the bed's resistance).
    pub const DARCY_STEADY_FROM: f64 = 0.1;

    /// Darcy: (−dp/dz fitted to the three probes inside the bed and averaged over every window
    /// from `DARCY_STEADY_FROM` to `end`, μ q / k).
    ///
    /// Decision (issue 6): the time average, not one frame. Sampled every window, the slope in
    /// the bed swings by ±100 Pa/m around its mean within a few ms (the SPH gas's acoustic
    /// noise drives the Darcy flow directly, v = k ∇p/(μ ε) with no inertia), so one frame —
    /// the old reading at 0.2 s — is one sample of that noise.
    pub fn darcy(end: f64, overrides: &[&str]) -> Result<Darcy, String> {
        let out = out_file_for("darcy", overrides);
        let ov = end_and(end, overrides);
        run_text(DARCY, "gas_darcy", &ov, Some(&out))?;
        let pr = read_rows(&out, "gas/probe_pressure")?;
        let t = read_rows(&out, "time")?;
        let (gp, dp) = scene_params(DARCY, "gas_darcy", &ov)?;
        if gp.probes.len() < 5 {
            return Err(
                "gas_darcy: needs 3 probes in the bed, then one below and one above".into(),
            );
        }
        let z = [0, 1, 2].map(|i| gp.probes[i][2]);
        let zm = z.iter().sum::<f64>() / 3.0;
        let szz = z.iter().map(|z| (z - zm).powi(2)).sum::<f64>();
        let (mut slope, mut pmean, mut n) = (0.0, 0.0, 0.0);
        for (t, p) in t.iter().zip(&pr) {
            let p = &p[..3];
            let pm = p.iter().sum::<f64>() / 3.0;
            let s = z
                .iter()
                .zip(p)
                .map(|(z, p)| (z - zm) * (p - pm))
                .sum::<f64>()
                / szz;
            tracing::info!(
                "darcy: t = {:.3} s, probes {p:?} Pa, slope {s:.1} Pa/m",
                t[0]
            );
            if t[0] >= DARCY_STEADY_FROM - 1e-12 {
                slope += s;
                pmean += pm;
                n += 1.0;
            }
        }
        if n < 10.0 {
            return Err(format!(
                "darcy: only {n} frames after {DARCY_STEADY_FROM} s; run longer"
            ));
        }
        let (slope, pm) = (slope / n, pmean / n);
        // From the scene: μ_g and k of the coupler, the inlet's mass flux ρ_j v_in (ρ_j the
        // ambient density unless given), c² = R T/M; q = ρ_j v_in / ρ_i with the pores' mean
        // intrinsic density ρ_i = p̄/c² at the probes.
        let nz = gp.nozzle.as_ref().ok_or("gas_darcy: no nozzle")?;
        let (mu, k) = (dp.gas_viscosity, permeability(&dp, "gas_darcy")?);
        let inlet = nz.density.unwrap_or(gp.ambient_density()) * nz.velocity;
        let c2 = GAS_CONSTANT * gp.temperature / gp.molar_mass;
        let rho_i = pm / c2;
        let q = inlet / rho_i;
        // The gas mass flux −F_z at the probes (Shepard means of ρv), averaged over the
        // steady frames: inside the bed (mean of the three), in the free gas below and above it.
        let fl = read_rows(&out, "gas/probe_mass_flux")?;
        let steady: Vec<usize> = (0..t.len())
            .filter(|&i| t[i][0] >= DARCY_STEADY_FROM - 1e-12)
            .collect();
        let mean_flux = |cols: &[usize]| {
            steady
                .iter()
                .map(|&i| -cols.iter().map(|&c| fl[i][c]).sum::<f64>() / cols.len() as f64)
                .sum::<f64>()
                / steady.len() as f64
        };
        let flux = [mean_flux(&[11]), mean_flux(&[2, 5, 8]), mean_flux(&[14])].map(|f| f / inlet);
        // The bed's own superficial mass flux, exact for particle data: the momentum density
        // `Σ m v_z / (A Δz)` of the gas in the band between the outer probes (no interpolation;
        // in a steady 1D flow it is the flux through every plane), averaged over the steady
        // frames; and the mass budget `M(t) − M(0) − in + out` over every frame.
        let fr = gas_frames(&out)?;
        let area = (gp.box_hi[0] - gp.box_lo[0]) * (gp.box_hi[1] - gp.box_lo[1]);
        let (z0, z1) = (0.03, 0.06);
        let band = |f: usize| {
            -fr.parts[f]
                .iter()
                .filter(|p| p.0[2] >= z0 && p.0[2] < z1)
                .map(|p| p.2 * p.1[2])
                .sum::<f64>()
                / (area * (z1 - z0))
        };
        let bed_flux = steady.iter().map(|&i| band(i)).sum::<f64>() / steady.len() as f64;
        let (mi, mo) = (
            read_rows(&out, "gas/mass_in")?,
            read_rows(&out, "gas/mass_out")?,
        );
        let mass = |f: usize| fr.parts[f].iter().map(|p| p.2).sum::<f64>();
        // Per frame (with `RUST_LOG`): the bed's flux and the gas mass in and out so far, per
        // area, to tell a filling column from a steady one.
        for (f, t) in fr.t.iter().enumerate() {
            tracing::info!(
                "darcy: t = {t:.3} s, bed flux over the inlet's {:.4}, in {:.6e} kg/m², out {:.6e} kg/m², gas {:.6e} kg/m²",
                band(f) / inlet,
                mi[f][0] / area,
                mo[f][0] / area,
                mass(f) / area
            );
        }
        let budget = (0..fr.t.len())
            .map(|f| (mass(f) - mass(0) - mi[f][0] + mo[f][0]).abs() / mass(0))
            .fold(0.0, f64::max);
        // The flow is downward (−z): Darcy's law gives dp/dz = +μ q/k.
        Ok(Darcy {
            slope,
            darcy: mu * q / k,
            flux_over_inlet: flux,
            bed_flux_over_inlet: bed_flux / inlet,
            darcy_bed: mu * (bed_flux / rho_i) / k,
            mass_budget: budget,
        })
    }

    /// Darcy result: the measured slope (Pa/m, mean over the steady frames), Darcy's `μ q/k`
    /// with `q` from the inlet's mass flux `ρ_j v_in` (decision: the reference; the
    /// bed's own flux is reported beside it), and the probes' gas mass flux over the inlet's,
    /// averaged over the same frames, in the free gas below the bed, inside it, and above it;
    /// the bed's own superficial mass flux over the inlet's (the momentum density of the gas in
    /// the bed between the outer probes, same frames) and Darcy's `μ q/k` with it; the largest
    /// mass-budget residual `|M(t) − M(0) − in + out| / M(0)` over the frames.
    #[derive(Clone, Copy, Debug)]
    pub struct Darcy {
        pub slope: f64,
        pub darcy: f64,
        pub flux_over_inlet: [f64; 3],
        pub bed_flux_over_inlet: f64,
        pub darcy_bed: f64,
        pub mass_budget: f64,
    }

    /// Simulated time of the fluidisation check (s).
    pub const FLUIDISATION_END: f64 = 0.15;

    /// Fluidisation result: the pressure drop across the bed (probe above minus probe below,
    /// Pa) when it lifts off ([`fluidisation`]) and the same fit of the force the grains receive
    /// (per area, against gravity), the mean drop over the lifted frames (reported: not a
    /// reference while the bed accelerates), the largest drop while the bed still rested on its
    /// floor, the lift-off time (s), the number of frames after it, and the bed's weight per
    /// area `(1 − ε)(ρ_grain − ρ_g) g H`.
    #[derive(Clone, Copy, Debug)]
    pub struct Fluidisation {
        pub lift_off_dp: f64,
        pub lift_off_force: f64,
        pub plateau_dp: f64,
        pub resting_max_dp: f64,
        pub lift_off: f64,
        pub frames_lifted: usize,
        /// Frames after lift-off at which the bed was back on its floor (lift exactly zero).
        pub frames_down_after_lift_off: usize,
        pub weight: f64,
    }

    /// Resting frames before lift-off that [`fluidisation`] fits the drop over.
    pub const LIFT_OFF_FIT_FRAMES: usize = 10;

    /// Fluidisation (decision, issue 6, session 10): the bed lifts off at the first frame whose
    /// lift is above zero (the `rigid_on_floor` lattice holds it at exactly zero while the floor
    /// carries it); frames back on the floor after it are counted, not skipped. Why the first
    /// (session 28; sessions 10–27 took the first frame after which the lift stays above zero):
    /// a later lift-off is a bounce, not the threshold. With `smoothing_length_factor: 2.0` the
    /// bed lifts at 0.0725 s on a force of 80.7 Pa, falls back at 0.081–0.089 s when a pressure
    /// transient at the inlet (the drop down to 25 Pa) takes the force away, and leaves the floor
    /// again at 0.0905 s under a force of 92.6 Pa, where the old reading gave a drop of 79.4 Pa —
    /// a pass of the drop against the 80.2 Pa weight that was the ramp's, not the threshold's.
    /// The drop it lifts at is the least-squares line through the
    /// drop of the last `LIFT_OFF_FIT_FRAMES` resting frames, read at the lift-off time (midway
    /// between the last resting and the first lifted frame): a single frame carries the SPH
    /// gas's acoustic noise (±10–20 Pa on 80). The same line through the grains' force is
    /// reported: at lift-off the bed is not yet accelerating, so it must equal the weight, which
    /// checks the bed's side of the balance. Why not the mean drop after lift-off (the check
    /// before session 10): a rigid bed on a gas column relaxes to the drop of its weight only
    /// in the time `ρ_bulk k/μ_g` = 32 ms here, and a flux ramped past the threshold keeps it
    /// accelerating (`M a/A` of 20–33 Pa measured), so that mean is not the weight. While the bed
    /// rests, the largest frame drop is reported.
    pub fn fluidisation(end: f64, overrides: &[&str]) -> Result<Fluidisation, String> {
        let out = out_file_for("fluidisation", overrides);
        let ov = end_and(end, overrides);
        run_text(FLUIDISATION, "gas_fluidisation", &ov, Some(&out))?;
        let (gp, drag) = scene_params(FLUIDISATION, "gas_fluidisation", &ov)?;
        let pr = read_rows(&out, "gas/probe_pressure")?;
        let lift = read_rows(&out, "grains/lift")?;
        let force = read_rows(&out, "grains/total_force")?;
        let t = read_rows(&out, "time")?;
        let n = lift.len();
        let first = (0..n).find(|&i| lift[i][0] > 0.0).unwrap_or(n);
        let dp = |i: usize| pr[i][0] - pr[i][1];
        if first == n {
            let worst = (0..n).map(dp).fold(f64::NEG_INFINITY, f64::max);
            let last = dp(n - 1);
            return Err(format!(
                "the bed never left its floor: largest drop {worst:.1} Pa, {last:.1} Pa at the end"
            ));
        }
        if first < LIFT_OFF_FIT_FRAMES {
            return Err(format!(
                "the bed lifted off at frame {first}, before {LIFT_OFF_FIT_FRAMES} resting frames: ramp the inlet (nozzle.ramp) so that the drop climbs through the weight"
            ));
        }
        let lifted: Vec<usize> = (first..n).filter(|&i| lift[i][0] > 0.0).collect();
        let plateau = lifted.iter().map(|&i| dp(i)).sum::<f64>() / lifted.len() as f64;
        let resting = (0..n)
            .filter(|&i| lift[i][0] == 0.0)
            .map(dp)
            .fold(f64::NEG_INFINITY, f64::max);
        for i in 0..n {
            tracing::info!(
                "fluidisation: t = {:.4} s, dp = {:.3} Pa, force = [{:.3}, {:.3}, {:.3}] N, lift = {:.3e} m",
                t[i][0],
                dp(i),
                force[i][0],
                force[i][1],
                force[i][2],
                lift[i][0]
            );
        }
        // The weight per area from the grains' actual mass M (the scene's lattice carries
        // 1600 kg/m³ to the kernel's quadrature): (1 − ε)(ρ_grain − ρ_g) g H with
        // (1 − ε) ρ_grain H = M/A; ρ_g = 1 kg/m³, g = 1 m/s², A = 0.045² m².
        let m = read_rows(&out, "grains/total_mass")?[0][0];
        // ρ_grain of the coupler, ρ_g the gas's ambient (intrinsic) density, g the grains'
        // gravity, A the gas box's cross-section.
        let scene = Scene::from_yaml(FLUIDISATION, "scenarios/gas_fluidisation.yaml", &ov)
            .map_err(|e| e.to_string())?;
        let grains = scene
            .actors
            .iter()
            .find(|a| a.kind == "grain_lattice")
            .ok_or("gas_fluidisation: no grain_lattice actor")?;
        let gv: [f64; 3] = grains
            .params
            .get("gravity")
            .ok_or("gas_fluidisation: the grains need a gravity")?
            .deserialize(&format!("{}.params.gravity", grains.path))
            .map_err(|e| e.to_string())?;
        let g = (gv[0] * gv[0] + gv[1] * gv[1] + gv[2] * gv[2]).sqrt();
        let (rho_grain, rho_g) = (drag.grain_density, gp.ambient_density());
        let area = (gp.box_hi[0] - gp.box_lo[0]) * (gp.box_hi[1] - gp.box_lo[1]);
        // Lift-off: the line through the last resting frames, read midway to the first lifted.
        let fit = first - LIFT_OFF_FIT_FRAMES..first;
        let ts: Vec<f64> = fit.clone().map(|i| t[i][0]).collect();
        let t_off = 0.5 * (t[first - 1][0] + t[first][0]);
        let at_lift_off = |y: Vec<f64>| {
            grainflow_sph::diagnostics::fit_line(&ts, &y)
                .map(|l| l.slope * t_off + l.intercept)
                .ok_or_else(|| "fluidisation: the lift-off frames share one time".to_string())
        };
        let lift_off_dp = at_lift_off(fit.clone().map(dp).collect())?;
        // The grains' force per area against gravity.
        let up = |i: usize| -(0..3).map(|c| force[i][c] * gv[c]).sum::<f64>() / (g * area);
        let lift_off_force = at_lift_off(fit.map(up).collect())?;
        Ok(Fluidisation {
            lift_off_dp,
            lift_off_force,
            plateau_dp: plateau,
            resting_max_dp: resting,
            lift_off: t_off,
            frames_lifted: lifted.len(),
            frames_down_after_lift_off: n - first - lifted.len(),
            weight: m / area * (1.0 - rho_g / rho_grain) * g,
        })
    }

    /// One frame interval of [`momentum_budget`] (per cross-section area, z components, Pa for
    /// forces; the flow is along −z).
    #[derive(Clone, Debug)]
    pub struct BudgetFrame {
        /// End of the interval (s).
        pub t: f64,
        /// Probe pressure difference `p(top probe) − p(bottom probe)`, mean of the two frames.
        pub dp_probe: f64,
        /// The grains' force over the window (the coupler's `grain_force`, summed), −z positive.
        pub f_bed: f64,
        /// `dP/dt` of the gas between the probe planes, −z positive.
        pub dpdt: f64,
        /// Net −z momentum carried into the column by particles crossing its planes, per time.
        pub j_in: f64,
        /// Gravity on the gas in the column, −z positive.
        pub weight_gas: f64,
        /// The pressure difference the column's momentum balance implies:
        /// `f_bed + dpdt − j_in − weight_gas` (the force the gas outside the planes exerts).
        pub dp_budget: f64,
        /// The force per area the pair pressure forces put on the column's gas, measured at its
        /// two planes (the gas port `plane_stress` at the probes' heights, top minus bottom,
        /// mean of the frame's two ends): independent of `dp_budget`, equal to it where the
        /// scheme conserves momentum and no other gas force acts.
        pub dp_pairs: f64,
        /// The same force summed over the column's particles from the gas port
        /// `pressure_force` (−z positive, mean of the frame's two ends).
        pub dp_particles: f64,
        /// The window's impulse of that force on the column's particles over the window length
        /// (the gas port `pressure_impulse`; −z positive): the window-mean of `dp_particles`.
        pub dp_impulse: f64,
        /// Exact mass flux (−z) through each plane of `planes`, from the particles that crossed it
        /// between the frames (matched by id), over the inlet's `ρ_j v_in`.
        pub flux: Vec<f64>,
    }

    /// Gas momentum budget between two probe planes and exact plane fluxes (issue 6, the
    /// diagnostic of session 7). Runs scene `text` with `gas.particles`, `gas.mass`,
    /// `gas.probe_pressure`, `grains.total_force` written every window; for the column of gas
    /// between the probes `top` and `bottom` (their z) it balances, over every frame interval,
    /// `Δp_budget A = F_bed + dP/dt − J_in − M g`: the force the gas outside must exert if the
    /// grains' force, the column's momentum change, the momentum carried across its planes and
    /// its weight are what the particles say. Crossings: a particle (by id) on the other side of a
    /// plane than in the previous frame carried its mass (and the mean of its two momenta) across;
    /// exact for the mass whatever the spacing, since no particle crosses a plane twice in a 1 ms
    /// frame at these speeds (0.3 mm per frame at most against 5–7 mm spacings).
    pub fn momentum_budget(
        text: &str,
        name: &str,
        end: f64,
        overrides: &[&str],
        (top, bottom): (usize, usize),
        planes: &[f64],
    ) -> Result<Vec<BudgetFrame>, String> {
        let fields = "output.fields=[gas.probe_pressure, gas.particles, gas.mass, gas.mass_in, gas.mass_out, grains.total_force, grains.lift, gas.plane_stress, gas.pressure_force, gas.pressure_impulse]";
        let mut ov: Vec<&str> = overrides.to_vec();
        ov.push(fields);
        let (gp, _) = scene_params(text, name, &end_and(end, &ov))?;
        let planes_ov = format!(
            "actors[{}].params.stress_planes=[{:e}, {:e}]",
            gas_actor_index(text, name)?,
            gp.probes[top][2],
            gp.probes[bottom][2]
        );
        ov.push(&planes_ov);
        let out = out_file_for(&format!("budget_{name}"), &ov);
        let ov = end_and(end, &ov);
        run_text(text, name, &ov, Some(&out))?;
        let nz = gp.nozzle.as_ref().ok_or(format!("{name}: no nozzle"))?;
        let inlet = nz.density.unwrap_or(gp.ambient_density()) * nz.velocity;
        let area = (gp.box_hi[0] - gp.box_lo[0]) * (gp.box_hi[1] - gp.box_lo[1]);
        let (zt, zb) = (gp.probes[top][2], gp.probes[bottom][2]);
        let g = gp.gravity[2];
        let pr = read_rows(&out, "gas/probe_pressure")?;
        let force = read_rows(&out, "grains/total_force")?;
        let stress = read_rows(&out, "gas/plane_stress")?;
        let pforce = read_rows(&out, "gas/pressure_force/value")?;
        let pf_off = read_rows(&out, "gas/pressure_force/offset")?;
        let pimp = read_rows(&out, "gas/pressure_impulse/value")?;
        let pi_off = read_rows(&out, "gas/pressure_impulse/offset")?;
        let fr = gas_frames(&out)?;
        let off = read_rows(&out, "gas/particles/offset")?;
        let cnt = read_rows(&out, "gas/particles/count")?;
        let ids = read_rows(&out, "gas/particles/id")?;
        let id_of = |f: usize| -> Vec<u64> {
            let (o, n) = (off[f][0] as usize, cnt[f][0] as usize);
            (0..n).map(|j| ids[o + j][0] as u64).collect()
        };
        let inside = |z: f64| z >= zb && z < zt;
        let column = |f: usize| -> (f64, f64) {
            fr.parts[f]
                .iter()
                .filter(|p| inside(p.0[2]))
                .fold((0.0, 0.0), |(m, pz), p| (m + p.2, pz + p.2 * p.1[2]))
        };
        // −z component of a per-particle vector field summed over the column's particles, per area.
        let column_sum = |vals: &[Vec<f64>], offs: &[Vec<f64>], f: usize| -> f64 {
            let o = offs[f][0] as usize;
            -fr.parts[f]
                .iter()
                .enumerate()
                .filter(|(_, p)| inside(p.0[2]))
                .map(|(j, _)| vals[o + j][2])
                .sum::<f64>()
                / area
        };
        let mut rows = Vec::new();
        let mut prev: std::collections::HashMap<u64, usize> = id_of(0)
            .into_iter()
            .enumerate()
            .map(|(j, id)| (id, j))
            .collect();
        for f in 1..fr.t.len() {
            let dt = fr.t[f] - fr.t[f - 1];
            let ids_f = id_of(f);
            let (mut flux, mut j_in) = (vec![0.0; planes.len()], 0.0);
            for (j, id) in ids_f.iter().enumerate() {
                let Some(&k) = prev.get(id) else { continue };
                let (a, b) = (&fr.parts[f - 1][k], &fr.parts[f][j]);
                let (z0, z1) = (a.0[2], b.0[2]);
                for (q, &zp) in planes.iter().enumerate() {
                    if z0 >= zp && z1 < zp {
                        flux[q] += b.2;
                    } else if z0 < zp && z1 >= zp {
                        flux[q] -= b.2;
                    }
                }
                // −z momentum carried in (entering) or out (leaving) of the column.
                let pz = -0.5 * (a.2 * a.1[2] + b.2 * b.1[2]);
                match (inside(z0), inside(z1)) {
                    (false, true) => j_in += pz,
                    (true, false) => j_in -= pz,
                    _ => {}
                }
            }
            let (m1, p1) = column(f);
            let (_, p0) = column(f - 1);
            let dpdt = -(p1 - p0) / dt / area;
            let j_in = j_in / dt / area;
            let f_bed = -force[f][2] / area;
            let weight_gas = -m1 * g / area;
            rows.push(BudgetFrame {
                t: fr.t[f],
                dp_probe: 0.5
                    * ((pr[f][top] - pr[f][bottom]) + (pr[f - 1][top] - pr[f - 1][bottom])),
                f_bed,
                dpdt,
                j_in,
                weight_gas,
                dp_budget: f_bed + dpdt - j_in - weight_gas,
                dp_pairs: 0.5
                    * ((stress[f][0] - stress[f][1]) + (stress[f - 1][0] - stress[f - 1][1])),
                dp_particles: 0.5
                    * (column_sum(&pforce, &pf_off, f) + column_sum(&pforce, &pf_off, f - 1)),
                dp_impulse: column_sum(&pimp, &pi_off, f) / dt,
                flux: flux.iter().map(|m| m / dt / area / inlet).collect(),
            });
            prev = ids_f
                .into_iter()
                .enumerate()
                .map(|(j, id)| (id, j))
                .collect();
        }
        Ok(rows)
    }

    /// Means of the [`momentum_budget`] rows with `t` in `[t0, t1]`:
    /// (dp_probe, f_bed, dpdt, j_in, weight_gas, dp_budget, fluxes).
    pub fn budget_means(rows: &[BudgetFrame], t0: f64, t1: f64) -> BudgetFrame {
        let sel: Vec<&BudgetFrame> = rows.iter().filter(|r| r.t >= t0 && r.t <= t1).collect();
        let n = sel.len().max(1) as f64;
        let mean = |f: &dyn Fn(&BudgetFrame) -> f64| sel.iter().map(|r| f(r)).sum::<f64>() / n;
        let nf = sel.first().map_or(0, |r| r.flux.len());
        BudgetFrame {
            t: t1,
            dp_probe: mean(&|r| r.dp_probe),
            f_bed: mean(&|r| r.f_bed),
            dpdt: mean(&|r| r.dpdt),
            j_in: mean(&|r| r.j_in),
            weight_gas: mean(&|r| r.weight_gas),
            dp_budget: mean(&|r| r.dp_budget),
            dp_pairs: mean(&|r| r.dp_pairs),
            dp_particles: mean(&|r| r.dp_particles),
            dp_impulse: mean(&|r| r.dp_impulse),
            flux: (0..nf).map(|q| mean(&|r| r.flux[q])).collect(),
        }
    }

    /// One z bin of [`gas_profile`], averaged over the frames in its time span.
    #[derive(Clone, Debug)]
    pub struct ProfileBin {
        /// Bin centre (m).
        pub z: f64,
        /// Fluid particles in the bin (mean per frame).
        pub count: f64,
        /// Gas mass per mixture volume in the bin `Σ m / (A Δz)` (kg/m³).
        pub bulk_density: f64,
        /// Mean particle pressure (Pa) and summation density over the coupler's porosity.
        pub pressure: f64,
        pub intrinsic: f64,
        /// Mean porosity the coupler hands the particles.
        pub porosity: f64,
        /// Force per area the grains receive from the gas in the bin, −z positive (Pa): minus the
        /// particles' drag impulse (drag and pore-pressure share) over the window.
        pub grain_force: f64,
        /// The pair pressure force's momentum flux across the plane at the bin centre (Pa;
        /// the gas port `plane_stress`), relative to the ambient pressure as the pair force is.
        pub stress: f64,
    }

    /// Time-averaged z profile of the gas (issue 6 diagnostic, session 7): per bin of height
    /// `dz` from the box bottom, over the frames with `t` in `[t0, t1]`.
    pub fn gas_profile(
        text: &str,
        name: &str,
        end: f64,
        overrides: &[&str],
        (t0, t1): (f64, f64),
        dz: f64,
    ) -> Result<Vec<ProfileBin>, String> {
        let fields = "output.fields=[gas.particles, gas.mass, gas.pressure, gas.density, gas.drag_impulse, drag.porosity, gas.plane_stress]";
        let mut ov: Vec<&str> = overrides.to_vec();
        ov.push(fields);
        // Stress planes at the bin centres (the gas actor's index in the scene).
        let (gp, _) = scene_params(text, name, &end_and(end, &ov))?;
        let nb = ((gp.box_hi[2] - gp.box_lo[2]) / dz).ceil() as usize;
        let centre = |b: usize| gp.box_lo[2] + (b as f64 + 0.5) * dz;
        let planes = format!(
            "actors[{}].params.stress_planes=[{}]",
            gas_actor_index(text, name)?,
            (0..nb)
                .map(|b| format!("{:e}", centre(b)))
                .collect::<Vec<_>>()
                .join(", ")
        );
        ov.push(&planes);
        let out = out_file_for(&format!("profile_{name}"), &ov);
        let ov = end_and(end, &ov);
        run_text(text, name, &ov, Some(&out))?;
        let area = (gp.box_hi[0] - gp.box_lo[0]) * (gp.box_hi[1] - gp.box_lo[1]);
        let fr = gas_frames(&out)?;
        type Rows = Vec<Vec<f64>>;
        let col = |ds: &str| -> Result<(Rows, Rows), String> {
            Ok((
                read_rows(&out, &format!("{ds}/value"))?,
                read_rows(&out, &format!("{ds}/offset"))?,
            ))
        };
        let (p, po) = col("gas/pressure")?;
        let (rho, ro) = col("gas/density")?;
        let (imp, io) = col("gas/drag_impulse")?;
        let (eps, eo) = col("drag/porosity")?;
        let stress = read_rows(&out, "gas/plane_stress")?;
        let mut acc = vec![[0.0f64; 7]; nb];
        let mut frames = 0.0;
        for f in 1..fr.t.len() {
            if fr.t[f] < t0 - 1e-12 || fr.t[f] > t1 + 1e-12 {
                continue;
            }
            frames += 1.0;
            let dt = fr.t[f] - fr.t[f - 1];
            let (pof, rof, iof, eof) = (
                po[f][0] as usize,
                ro[f][0] as usize,
                io[f][0] as usize,
                eo[f][0] as usize,
            );
            for (j, q) in fr.parts[f].iter().enumerate() {
                let b = (((q.0[2] - gp.box_lo[2]) / dz).floor().max(0.0) as usize).min(nb - 1);
                let e = eps[eof + j][0];
                let a = &mut acc[b];
                a[0] += 1.0;
                a[1] += q.2;
                a[2] += p[pof + j][0];
                a[3] += rho[rof + j][0] / e;
                a[4] += e;
                a[5] += imp[iof + j][2] / dt;
            }
            for (a, t) in acc.iter_mut().zip(&stress[f]) {
                a[6] += t;
            }
        }
        Ok(acc
            .iter()
            .enumerate()
            .map(|(b, a)| {
                let n = a[0].max(1.0);
                ProfileBin {
                    z: centre(b),
                    count: a[0] / frames,
                    bulk_density: a[1] / frames / (area * dz),
                    pressure: a[2] / n,
                    intrinsic: a[3] / n,
                    porosity: a[4] / n,
                    grain_force: a[5] / frames / area,
                    stress: a[6] / frames,
                }
            })
            .collect())
    }

    /// Drag-coefficient time series at the switch porosity: the result of [`switch_chatter`].
    #[derive(Clone, Copy, Debug)]
    pub struct SwitchSeries {
        /// Largest `|K_{n+1} − K_n| / K_n` between consecutive windows at gas particles whose
        /// porosity lies in the blend band `ε_s ± 0.01` at both windows.
        pub max_rel_change: f64,
        /// The chatter measure: the largest change of `ln K` not explained by the smooth
        /// dependence of the law on the slip, the density and the porosity,
        /// `|Δ ln K − Δ_s| − L |Δε|`, with `Δ_s = ln K(ε_n, ρ_{n+1}, s_{n+1}) − ln K(ε_n, ρ_n,
        /// s_n)` (the run's law at the old porosity, the new slip `s = |v_g − u|` and
        /// intrinsic density) and `L` the blended default law's largest `|∂ ln K/∂ε|` in the
        /// band. With the blend it is at most 0 by the mean-value theorem wherever K follows
        /// the law; a jump across the switch exceeds it by the jump (a factor 2.6: ln 2.6 ≈ 1).
        pub max_excess: f64,
        /// The session-5 measure, `|Δ ln K| − L |Δε|` (slip changes counted as chatter).
        pub max_excess_eps_only: f64,
        /// Largest `|Δ_s|`, the slip and density part of a change.
        pub max_slip_part: f64,
        /// Largest `|ln(K(ε, ρ, s)/K)|` of the recorded K against the law at the recorded
        /// inputs (whether the recorded slip is the one the coupler used).
        pub max_law_mismatch: f64,
        /// Largest `|ε_{n+1} − ε_n|` and `|s_{n+1} − s_n|` (m/s) of those pairs.
        pub max_eps_change: f64,
        pub max_slip_change: f64,
        /// Pairs counted, and pairs where ε crossed the switch value.
        pub pairs: usize,
        pub crossings: usize,
    }

    /// Gas flowing at 0.1 m/s into the fixed bed of `gas_darcy` (ε = 0.36), so that the gas
    /// particles entering it pass through the smoothed porosity of its surface, across the
    /// switch 0.38 and its blend band, within the run; the drag coefficient of every gas
    /// particle in the band is followed by id from window to window, with the drag law's blend
    /// width `blend` (0: the plain jump).
    ///
    /// The measure (decision, issue 6): chatter is K changing more than the porosity's own
    /// change allows. With the blend, K is a Lipschitz function of ε (constant `L`, from the
    /// law at the scene's parameters), so `|ΔK|/K ≤ L |Δε|` up to the dusty law's slip
    /// dependence; with the jump, a crossing changes K by the laws' ratio (2.6×) however small
    /// Δε is.
    pub fn switch_chatter(
        blend: f64,
        end: f64,
        overrides: &[&str],
    ) -> Result<SwitchSeries, String> {
        use grainflow_couplers::drag_law::DragLaw;
        let out = out_file_for(&format!("switch_{blend}"), overrides);
        let mut ov = vec![
            format!("schedule.end_time={end}"),
            "actors[0].params.nozzle.velocity=0.1".into(),
            format!("couplers[0].params.blend_width={blend}"),
            "output.fields=[gas.particles, gas.density, drag.drag_coefficient, drag.porosity, drag.partner_velocity]".into(),
        ];
        ov.extend(overrides.iter().map(|s| s.to_string()));
        run_text(DARCY, "gas_darcy", &ov, Some(&out))?;
        let (es, band) = (0.38, 0.01);
        // The law of the run (its blend) for the slip and density part, and L of the blended
        // default law (the scene's parameters) in both runs: the jump has no finite constant,
        // which is the point. L is the largest |∂ ln K/∂ε| over the band and over slips up to
        // 3 m/s (the dusty branch's ε dependence changes a little with Re).
        let smooth = DragLaw::default();
        let run_law = DragLaw {
            blend_width: blend,
            ..smooth
        };
        let lip = (0..=200)
            .map(|i| es - band + 2.0 * band * i as f64 / 200.0)
            .flat_map(|e| [0.0, 0.03, 0.1, 0.3, 1.0, 3.0].map(|s| (e, s)))
            .map(|(e, s)| {
                let lnk = |e: f64| smooth.coefficient(e, 1.0 / e, s).ln();
                ((lnk(e + 1e-6) - lnk(e - 1e-6)) / 2e-6).abs()
            })
            .fold(0.0, f64::max);
        let ids = read_rows(&out, "gas/particles/id")?;
        let off = read_rows(&out, "gas/particles/offset")?;
        let cnt = read_rows(&out, "gas/particles/count")?;
        let vel = read_rows(&out, "gas/particles/velocity")?;
        type Rows = Vec<Vec<f64>>;
        let per = |name: &str| -> Result<(Rows, Rows), String> {
            Ok((
                read_rows(&out, &format!("{name}/value"))?,
                read_rows(&out, &format!("{name}/offset"))?,
            ))
        };
        let (k, koff) = per("drag/drag_coefficient")?;
        let (e, eoff) = per("drag/porosity")?;
        let (rg, roff) = per("gas/density")?;
        let (u, uoff) = per("drag/partner_velocity")?;
        // Per particle of a frame: (K, ε, intrinsic density ρ_g/ε, slip |v_g − u|), as the
        // coupler evaluated the law at that exchange.
        let frame = |f: usize| -> std::collections::HashMap<u64, [f64; 4]> {
            let (o, n) = (off[f][0] as usize, cnt[f][0] as usize);
            let (ko, eo) = (koff[f][0] as usize, eoff[f][0] as usize);
            let (ro, uo) = (roff[f][0] as usize, uoff[f][0] as usize);
            (0..n)
                .map(|j| {
                    let (v, w) = (&vel[o + j], &u[uo + j]);
                    let slip =
                        ((v[0] - w[0]).powi(2) + (v[1] - w[1]).powi(2) + (v[2] - w[2]).powi(2))
                            .sqrt();
                    let eps = e[eo + j][0];
                    (
                        ids[o + j][0] as u64,
                        [k[ko + j][0], eps, rg[ro + j][0] / eps, slip],
                    )
                })
                .collect()
        };
        let mut r = SwitchSeries {
            max_rel_change: 0.0,
            max_excess: f64::NEG_INFINITY,
            max_excess_eps_only: f64::NEG_INFINITY,
            max_slip_part: 0.0,
            max_law_mismatch: 0.0,
            max_eps_change: 0.0,
            max_slip_change: 0.0,
            pairs: 0,
            crossings: 0,
        };
        let mut prev = frame(1);
        for f in 2..off.len() {
            let cur = frame(f);
            for (id, &[k1, e1, r1, s1]) in &cur {
                let Some(&[k0, e0, r0, s0]) = prev.get(id) else {
                    continue;
                };
                if (e0 - es).abs() > band || (e1 - es).abs() > band || k0 <= 0.0 {
                    continue;
                }
                let dlnk = (k1 / k0).ln();
                // The part of the change the slip and the density explain at fixed ε.
                let slip_part =
                    (run_law.coefficient(e0, r1, s1) / run_law.coefficient(e0, r0, s0)).ln();
                let de = (e1 - e0).abs();
                r.max_rel_change = r.max_rel_change.max((k1 - k0).abs() / k0);
                r.max_excess_eps_only = r.max_excess_eps_only.max(dlnk.abs() - lip * de);
                r.max_excess = r.max_excess.max((dlnk - slip_part).abs() - lip * de);
                r.max_slip_part = r.max_slip_part.max(slip_part.abs());
                r.max_law_mismatch = r
                    .max_law_mismatch
                    .max((run_law.coefficient(e1, r1, s1) / k1).ln().abs());
                r.max_eps_change = r.max_eps_change.max(de);
                r.max_slip_change = r.max_slip_change.max((s1 - s0).abs());
                r.pairs += 1;
                if (e0 - es) * (e1 - es) < 0.0 {
                    r.crossings += 1;
                }
            }
            prev = cur;
        }
        if r.pairs == 0 {
            return Err("switch: no gas particle stayed in the band".into());
        }
        tracing::info!("switch: L = {lip:.1} per unit porosity");
        Ok(r)
    }

    pub const BED_REST: &str = include_str!("../scenarios/gas_bed_rest.yaml");

    /// Tolerance of the bed at rest: 1e-3 of the ambient pressure (0.6 Pa; the hydrostatic
    /// difference across the box would be 0.05 Pa under Mars gravity, and gravity is off).
    pub const BED_REST_TOL: f64 = 1e-3;

    /// Simulated time of the switch-porosity series (s): 50 windows.
    pub const SWITCH_END: f64 = 0.05;

    /// Largest change of a window's `ln K` beyond the law's smooth dependence on the slip, the
    /// density and ε (see [`SwitchSeries::max_excess`]) that still counts as smooth: 1 %.
    pub const SWITCH_MAX_EXCESS: f64 = 0.01;

    /// A gas-filled bed at rest (`gas_bed_rest`): the largest deviation of any probe pressure
    /// (inside the bed, across its surface, above it) from the ambient 600 Pa over every window
    /// from t = 0, relative to the ambient, and that of the window-0 frame alone.
    pub fn bed_rest(end: f64) -> Result<(f64, f64), String> {
        let out = out_file("bed_rest");
        run_text(
            BED_REST,
            "gas_bed_rest",
            &[format!("schedule.end_time={end}")],
            Some(&out),
        )?;
        let pr = read_rows(&out, "gas/probe_pressure")?;
        let t = read_rows(&out, "time")?;
        let p_amb = 600.0;
        let dev = |row: &[f64]| {
            row.iter()
                .map(|p| (p - p_amb).abs() / p_amb)
                .fold(0.0, f64::max)
        };
        for (t, p) in t.iter().zip(&pr) {
            tracing::info!("bed at rest: t = {:.4} s, probes {p:?} Pa", t[0]);
        }
        let worst = pr.iter().map(|r| dev(r)).fold(0.0, f64::max);
        Ok((worst, dev(&pr[0])))
    }

    /// The extreme cases: name and whether the run ended cleanly (`Ok`) or with an instability
    /// diagnostic (`Err` holding it). Any other error (a panic, a NaN that got through) is a
    /// failure.
    pub fn extremes(end: f64) -> Vec<(&'static str, Result<String, String>, f64)> {
        let cases: [(&str, &[&str]); 4] = [
            ("k_1e-12", &["couplers[0].params.permeability=1.0e-12"]),
            ("jet_300", &["actors[0].params.nozzle.velocity=300.0"]),
            (
                "bare_substrate",
                &["actors[1].params.hi=[0.2, 0.045, 0.0]", "actors[0].params.porous=[]"],
            ),
            (
                "switch_porosity",
                &[
                    "actors[1].params.bulk_density=1550.0",
                    "actors[0].params.porous=[{lo: [0, 0, 0], hi: [0.2, 0.045, 0.06], porosity: 0.38}]",
                ],
            ),
        ];
        cases
            .iter()
            .map(|(name, o)| {
                let mut ov: Vec<String> = o.iter().map(|s| s.to_string()).collect();
                ov.push(format!("schedule.end_time={end}"));
                let t0 = Instant::now();
                let r = match run_text(JET_BED, "gas_jet_bed", &ov, None) {
                    Ok(s) => Ok(format!(
                        "ran to {:.3e} s in {} windows",
                        s.end_time, s.windows
                    )),
                    Err(e) if e.contains("unstable") => Err(e),
                    Err(e) => Err(format!("FAILED: {e}")),
                };
                (*name, r, t0.elapsed().as_secs_f64())
            })
            .collect()
    }

    pub fn suite(quick: bool) -> Result<Vec<CheckLine>, String> {
        let mut v = Vec::new();
        for (tag, k, end) in [("stiff", 2.0e5, 2.5e-3), ("soft", 200.0, 1.25e-2)] {
            let t0 = Instant::now();
            let d = dustybox(k, end)?;
            tracing::info!("dustybox {tag}: t_s/window = {:.3e}", d.ts_over_window);
            v.push(line(
                &format!("gas_dustybox_{tag}_slip"),
                d.slip_error,
                0.0,
                1e-3,
                ErrorKind::AtMost,
                t0,
            ));
            v.push(line(
                &format!("gas_dustybox_{tag}_com"),
                d.com_error,
                0.0,
                1e-3,
                ErrorKind::AtMost,
                t0,
            ));
            tracing::info!(
                "dustybox {tag}: slip error of the grains' own (lagged) velocity {:.3e}",
                d.lagged_error
            );
        }
        let t0 = Instant::now();
        let (worst, first) = bed_rest(0.02)?;
        tracing::info!("bed at rest: t = 0 deviation {first:.3e} of ambient");
        v.push(line(
            "gas_bed_rest_pressure",
            worst,
            0.0,
            BED_REST_TOL,
            ErrorKind::AtMost,
            t0,
        ));
        let t0 = Instant::now();
        let (drift, took) = momentum_drift(5e-3, &[])?;
        tracing::info!("momentum box: grains took {took:.3e} of the initial momentum");
        v.push(line(
            "gas_momentum_per_window",
            drift,
            0.0,
            1e-12,
            ErrorKind::AtMost,
            t0,
        ));
        let t0 = Instant::now();
        let dp = darcy_periodic(0.02, &[])?;
        tracing::info!("darcy periodic: {dp:?}");
        v.push(line(
            "gas_darcy_periodic_velocity",
            dp.q,
            dp.reference,
            0.02,
            ErrorKind::Relative,
            t0,
        ));
        if !quick {
            let t0 = Instant::now();
            let d = darcy(0.3, &[])?;
            tracing::info!(
                "darcy: {d:?}; Darcy with the bed's own flux (momentum density between the probes) {:.1} Pa/m, slope / that {:.4}",
                d.darcy_bed,
                d.slope / d.darcy_bed
            );
            v.push(line(
                "gas_darcy_pressure_gradient",
                d.slope,
                d.darcy,
                0.02,
                ErrorKind::Relative,
                t0,
            ));
            let t0 = Instant::now();
            let f = fluidisation(FLUIDISATION_END, &[])?;
            tracing::info!("fluidisation: {f:?}");
            v.push(line(
                "gas_fluidisation_lift_off_dp",
                f.lift_off_dp,
                f.weight,
                0.05,
                ErrorKind::Relative,
                t0,
            ));
            v.push(line(
                "gas_fluidisation_lift_off_grain_force",
                f.lift_off_force,
                f.weight,
                0.05,
                ErrorKind::Relative,
                t0,
            ));
            // The same drop read from window-mean probes (`probe_window_mean`, session 27).
            let t0 = Instant::now();
            let fm = fluidisation(
                FLUIDISATION_END,
                &["actors[0].params.probe_window_mean=true"],
            )?;
            tracing::info!("fluidisation, window-mean probes: {fm:?}");
            v.push(line(
                "gas_fluidisation_lift_off_dp_window_mean",
                fm.lift_off_dp,
                fm.weight,
                0.05,
                ErrorKind::Relative,
                t0,
            ));
            let t0 = Instant::now();
            let blend = switch_chatter(0.02, SWITCH_END, &[])?;
            let jump = switch_chatter(0.0, SWITCH_END, &[])?;
            tracing::info!("switch porosity: blend {blend:?}, jump {jump:?}");
            v.push(line(
                "gas_switch_max_excess_blend",
                blend.max_excess,
                0.0,
                SWITCH_MAX_EXCESS,
                ErrorKind::AtMost,
                t0,
            ));
            for (name, r, wall) in extremes(3e-3) {
                match &r {
                    Ok(m) => tracing::info!("extreme {name}: {m}"),
                    Err(e) => tracing::info!("extreme {name}: {e}"),
                }
                let failed = matches!(&r, Err(e) if e.starts_with("FAILED"));
                v.push(CheckLine::new(
                    &format!("gas_extreme_{name}"),
                    if failed { 1.0 } else { 0.0 },
                    0.0,
                    0.0,
                    ErrorKind::AtMost,
                    wall,
                ));
            }
        }
        Ok(v)
    }

    pub const PLUME_COARSE: &str = include_str!("../scenarios/rocket_plume_coarse.yaml");

    /// `bench gas`: the coupled plume scene (`rocket_plume_coarse`) over a short span (2 ms
    /// quick, 10 ms full: 10 / 50 windows): windows/s, gas and sand particle-steps/s (initial
    /// fluid and interior counts of the scene's lattices: 30 × 6 × 21 gas at 1/60 m,
    /// 40 × 8 × 20 sand at 1/80 m), the couplers' share of the wall time (drag + crater, inside
    /// the exchange), the exchange's share (publishing + coupling), gas and sand sub-steps per
    /// window, simulated milliseconds per wall second. Wall time includes building the scene.
    /// Thread count from `--threads`.
    pub fn bench(quick: bool) -> Result<Vec<BenchLine>, String> {
        let end = if quick { 2e-3 } else { 1e-2 };
        let t0 = Instant::now();
        let s = run_text(
            PLUME_COARSE,
            "rocket_plume_coarse",
            &[format!("schedule.end_time={end}")],
            None,
        )?;
        let wall = t0.elapsed().as_secs_f64();
        let steps = |n: &str| {
            s.actors
                .iter()
                .find(|a| a.name == n)
                .map_or(0, |a| a.substeps)
        };
        let per_window = |n: &str| steps(n) as f64 / s.windows.max(1) as f64;
        let coupler_wall: f64 = s.couplers.iter().map(|c| c.wall_s).sum();
        let extra = vec![
            (
                "windows_per_s".into(),
                format!("{:.2}", s.windows as f64 / wall),
            ),
            // Windows now span many steps: simulated time per wall second compares across
            // window policies.
            (
                "simulated_ms_per_s".into(),
                format!("{:.4}", 1e3 * end / wall),
            ),
            (
                "coupler_share".into(),
                format!("{:.3}", coupler_wall / wall),
            ),
            (
                "exchange_share".into(),
                format!("{:.3}", s.exchange_wall_s / wall),
            ),
            (
                "gas_substeps_per_window".into(),
                format!("{:.2}", per_window("gas")),
            ),
            (
                "sand_substeps_per_window".into(),
                format!("{:.2}", per_window("sand")),
            ),
        ];
        let threads = rayon::current_num_threads();
        Ok(vec![
            BenchLine {
                name: "plume_gas".into(),
                n: 30 * 6 * 21,
                steps: steps("gas"),
                threads,
                wall_s: wall,
                extra: extra.clone(),
            },
            BenchLine {
                name: "plume_sand".into(),
                n: 40 * 8 * 20,
                steps: steps("sand"),
                threads,
                wall_s: wall,
                extra,
            },
        ])
    }

    /// CRC-32 (ISO 3309, as PNG uses) of `data`.
    pub fn crc32(data: &[u8]) -> u32 {
        let mut c = 0xFFFF_FFFFu32;
        for &b in data {
            c ^= b as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xEDB8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }

    /// A PNG (8-bit RGB) of `w × h` pixels, rows top first. No PNG crate is available offline here,
    /// so this writes the format directly: zlib with stored (uncompressed) deflate blocks.
    pub fn png_rgb(w: u32, h: u32, rgb: &[u8]) -> Vec<u8> {
        let mut raw = Vec::with_capacity((3 * w as usize + 1) * h as usize);
        for row in rgb.chunks(3 * w as usize) {
            raw.push(0); // filter: none
            raw.extend_from_slice(row);
        }
        let mut z = vec![0x78, 0x01];
        let blocks: Vec<&[u8]> = raw.chunks(65_535).collect();
        for (i, b) in blocks.iter().enumerate() {
            z.push(u8::from(i + 1 == blocks.len()));
            let n = b.len() as u16;
            z.extend_from_slice(&n.to_le_bytes());
            z.extend_from_slice(&(!n).to_le_bytes());
            z.extend_from_slice(b);
        }
        let (mut a, mut bsum) = (1u32, 0u32);
        for &x in &raw {
            a = (a + x as u32) % 65_521;
            bsum = (bsum + a) % 65_521;
        }
        z.extend_from_slice(&((bsum << 16) | a).to_be_bytes());
        let mut out = vec![0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];
        let mut chunk = |kind: &[u8; 4], data: &[u8]| {
            out.extend_from_slice(&(data.len() as u32).to_be_bytes());
            let mut c = kind.to_vec();
            c.extend_from_slice(data);
            out.extend_from_slice(&c);
            out.extend_from_slice(&crc32(&c).to_be_bytes());
        };
        let mut ihdr = Vec::new();
        ihdr.extend_from_slice(&w.to_be_bytes());
        ihdr.extend_from_slice(&h.to_be_bytes());
        ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
        chunk(b"IHDR", &ihdr);
        chunk(b"IDAT", &z);
        chunk(b"IEND", &[]);
        out
    }

    /// The plume's time series from a run file as CSV rows: time, crater depth and width,
    /// eroded mass, gas pressure at each probe (the first is under the impingement zone),
    /// one row per frame.
    pub fn plume_series(run: &Path) -> Result<String, String> {
        let t = read_rows(run, "time")?;
        let col = |name: &str| -> Result<Vec<Vec<f64>>, String> { read_rows(run, name) };
        let (d, w, e, p) = (
            col("crater/crater_depth")?,
            col("crater/crater_width")?,
            col("crater/eroded_mass")?,
            col("gas/probe_pressure")?,
        );
        let np = p.first().map_or(0, |r| r.len());
        let mut s = String::from("time_s,crater_depth_m,crater_width_m,eroded_mass_kg");
        for k in 0..np {
            s.push_str(&format!(",probe{k}_pressure_pa"));
        }
        s.push('\n');
        for (i, ti) in t.iter().enumerate() {
            let v = |c: &[Vec<f64>]| {
                c.get(i)
                    .and_then(|r| r.first())
                    .copied()
                    .unwrap_or(f64::NAN)
            };
            s.push_str(&format!(
                "{:.4},{:.6e},{:.6e},{:.6e}",
                ti[0],
                v(&d),
                v(&w),
                v(&e)
            ));
            for k in 0..np {
                let pk = p.get(i).and_then(|r| r.get(k)).copied().unwrap_or(f64::NAN);
                s.push_str(&format!(",{pk:.6e}"));
            }
            s.push('\n');
        }
        Ok(s)
    }

    /// Side views (x–z, all y) of a plume run at the frames nearest `times`, like Fig. 6.2: the sand
    /// coloured by its height change from the initial surface region (tan, darker where it moved),
    /// the gas by pressure (blue at or below ambient, red at the highest). Writes
    /// `sand_<t>.png` and `gas_<t>.png` into `dir`; plus `series.csv`
    /// ([`plume_series`]) when the run has the crater fields; returns the paths.
    pub fn plume_pictures(run: &Path, dir: &Path, times: &[f64]) -> Result<Vec<PathBuf>, String> {
        let f = hdf5::File::open(run).map_err(|e| format!("{}: {e}", run.display()))?;
        let t = read_rows(run, "time")?;
        let read_i = |name: &str| -> Result<Vec<i64>, String> {
            f.dataset(name)
                .and_then(|d| d.read_raw::<i64>())
                .map_err(|e| format!("{name}: {e}"))
        };
        let read_f = |name: &str| -> Result<Vec<f64>, String> {
            f.dataset(name)
                .and_then(|d| d.read_raw::<f64>())
                .map_err(|e| format!("{name}: {e}"))
        };
        let (so, sc, sx, sv) = (
            read_i("sand/particles/offset")?,
            read_i("sand/particles/count")?,
            read_f("sand/particles/position")?,
            read_f("sand/particles/velocity")?,
        );
        let (go, gc, gx) = (
            read_i("gas/particles/offset")?,
            read_i("gas/particles/count")?,
            read_f("gas/particles/position")?,
        );
        let (po, pv) = (
            read_i("gas/pressure/offset")?,
            read_f("gas/pressure/value")?,
        );
        let (w, h, lx, lz) = (500u32, 360u32, 0.5, 0.36);
        // Dots one particle spacing (two radii) wide.
        let dot = |name: &str| -> Result<u32, String> {
            let r = read_f(name)?.first().copied().unwrap_or(0.005);
            Ok(((2.0 * r / lx * w as f64).ceil() as u32).max(1))
        };
        let (ds, dg) = (dot("sand/particles/radius")?, dot("gas/particles/radius")?);
        let px = |x: f64, z: f64| -> Option<(u32, u32)> {
            let i = (x / lx * w as f64).floor();
            let j = ((1.0 - z / lz) * h as f64).floor();
            (i >= 0.0 && j >= 0.0 && i < w as f64 && j < h as f64).then_some((i as u32, j as u32))
        };
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let mut out = Vec::new();
        for &tt in times {
            let k = (0..t.len())
                .min_by(|&a, &b| (t[a][0] - tt).abs().total_cmp(&(t[b][0] - tt).abs()))
                .ok_or("empty run")?;
            let paint = |img: &mut Vec<u8>, x: f64, z: f64, c: [u8; 3], d: u32| {
                if let Some((i, j)) = px(x, z) {
                    let (i, j) = (i.saturating_sub(d / 2), j.saturating_sub(d / 2));
                    for dj in 0..d {
                        for di in 0..d {
                            let (ii, jj) = (i + di, j + dj);
                            if ii < w && jj < h {
                                let o = 3 * (jj * w + ii) as usize;
                                img[o..o + 3].copy_from_slice(&c);
                            }
                        }
                    }
                }
            };
            let mut sand = vec![255u8; 3 * (w * h) as usize];
            for i in so[k] as usize..(so[k] + sc[k]) as usize {
                let v = (sv[3 * i].powi(2) + sv[3 * i + 1].powi(2) + sv[3 * i + 2].powi(2)).sqrt();
                let s = (v / 1.0).min(1.0);
                let c = [
                    (200.0 - 120.0 * s) as u8,
                    (170.0 - 120.0 * s) as u8,
                    (110.0 - 80.0 * s) as u8,
                ];
                paint(&mut sand, sx[3 * i], sx[3 * i + 2], c, ds);
            }
            let mut gas = vec![255u8; 3 * (w * h) as usize];
            let n = gc[k] as usize;
            let p = &pv[po[k] as usize..po[k] as usize + n];
            let (pmin, pmax) = p.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, &x| {
                (a.0.min(x), a.1.max(x))
            });
            for (i, pi) in p.iter().enumerate() {
                let gi = go[k] as usize + i;
                let s = ((pi - pmin) / (pmax - pmin).max(1e-12)).clamp(0.0, 1.0);
                let c = [(255.0 * s) as u8, 60, (255.0 * (1.0 - s)) as u8];
                paint(&mut gas, gx[3 * gi], gx[3 * gi + 2], c, dg);
            }
            for (tag, img) in [("sand", sand), ("gas", gas)] {
                let path = dir.join(format!("{tag}_{:.0}ms.png", 1e3 * t[k][0]));
                std::fs::write(&path, png_rgb(w, h, &img))
                    .map_err(|e| format!("{}: {e}", path.display()))?;
                out.push(path);
            }
        }
        if f.dataset("crater/crater_depth").is_ok() {
            let path = dir.join("series.csv");
            std::fs::write(&path, plume_series(run)?)
                .map_err(|e| format!("{}: {e}", path.display()))?;
            out.push(path);
        }
        Ok(out)
    }

    #[cfg(test)]
    mod png_tests {
        use super::*;

        /// CRC-32 of "123456789" is 0xCBF43926 (the standard check value); the IEND chunk's CRC is
        /// the constant AE 42 60 82 of every PNG; the zlib Adler-32 of a 2 × 1 black image is that
        /// of its bytes [0, 0, 0, 0, 0, 0, 0] = 0x00070001.
        #[test]
        fn png_structure_and_checksums() {
            assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
            let png = png_rgb(2, 1, &[0; 6]);
            assert_eq!(&png[..8], &[0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A]);
            assert_eq!(&png[png.len() - 4..], &[0xAE, 0x42, 0x60, 0x82]);
            assert_eq!(&png[16..24], &[0, 0, 0, 2, 0, 0, 0, 1]);
            let idat = png.windows(4).position(|w| w == b"IDAT").unwrap();
            let len = u32::from_be_bytes(png[idat - 4..idat].try_into().unwrap()) as usize;
            let adler = &png[idat + 4 + len - 4..idat + 4 + len];
            assert_eq!(adler, &[0x00, 0x07, 0x00, 0x01]);
        }
    }
}
