//! Issue 5: the `gem_impact_2d` scene (thesis ch. 3.4) — dynamic GEM (eq. 3.18) every 0.5 ms
//! frame of the DEM intruder impact, fed by the `measure` coupler with exact accelerations —
//! and validation 4 on it, with the Fig. 3.9 (intruder vertical force against time) and
//! Fig. 3.10 (maximum contact force against distance from the intruder) outputs, inferred
//! against DEM. The check lines are those of `grainflow validate gem` (`suites::gem_impact_checks`).
#![cfg(all(feature = "gem", feature = "dem"))]

use grainflow::suites;
use std::path::Path;
use std::time::Instant;

/// Measured (loaded machine, 2026-12-13, DEM with `limit_damping`): all 200 frames from 1.1 s
/// solved and scored, none excluded (no attractive DEM contact), worst eq. 2.15 error 1.7e-12,
/// intruder force 2.4e-14 of its peak, profile within 6.6e-13 in every bin (with the direct
/// path's δ = 1e-10: 5.4e-15, 7.1e-16, 1.4e-15). Finite-difference
/// accelerations, mean eq. 2.15 error over the 200 frames: exact centres 0.040 (no filter), 0.067
/// (order 4, cutoff 0.5), 0.076 (8, 0.25) — on noiseless centres the filter only adds lag, which
/// the impact frames now counted feel; with a 10 µm centroid error 0.26 (no filter), 0.087 (8,
/// 0.25), 0.076 (16, 0.1). Run time of all seven runs: 31–46 s (loaded). Writes
/// `solvers/gem/docs/gem_impact_fig3_9.svg` and `gem_impact_fig3_10.svg`.
#[test]
#[ignore = "about 1 minute (37-46 s measured, loaded machine): seven 1.2 s runs of a 400-disk DEM with 200 dynamic GEM inferences each"]
fn gem_follows_the_dem_intruder_impact() {
    // GEM_IMPACT_RUN=run.h5 checks an existing run of the scene instead of running it; the
    // Fig. 3.9 / 3.10 SVGs go to GEM_IMPACT_OUT (default solvers/gem/docs).
    let out = std::env::var("GEM_IMPACT_OUT").unwrap_or_else(|_| "solvers/gem/docs".into());
    let lines = match std::env::var("GEM_IMPACT_RUN") {
        Ok(p) => suites::gem_impact_plots(Path::new(&p), Path::new(&out))
            .and_then(|_| suites::gem_impact_checks(Path::new(&p), Instant::now())),
        Err(_) => suites::gem_impact_validation_plots(Some(Path::new(&out))),
    }
    .unwrap();
    for l in &lines {
        println!("{l}");
    }
    for l in &lines {
        assert!(l.pass, "{l}");
    }
}
