//! Issue 5: the `gem_impact_2d` scene (thesis ch. 3.4) — dynamic GEM (eq. 3.18) every 0.5 ms
//! frame of the DEM intruder impact, fed by the `measure` coupler with exact accelerations —
//! and validation 4 on it, with the Fig. 3.9 (intruder vertical force against time) and
//! Fig. 3.10 (maximum contact force against distance from the intruder) outputs, inferred
//! against DEM. The check lines are those of `grainflow validate gem` (`suites::gem_impact_checks`).
#![cfg(all(feature = "gem", feature = "dem"))]

use grainflow::suites;
use std::path::Path;
use std::time::Instant;

/// Measured (idle machine): 60 of 200 frames admissible, worst eq. 2.15 error 1.8e-15, intruder
/// force 7.7e-17 of its 23.6 kN/m peak, profile within 2.3e-4 in every bin; 140 frames with
/// attractive damped DEM contacts excluded. Finite-difference accelerations, mean eq. 2.15 error
/// over the admissible frames: exact centres 3.2e-3 (no filter), 6.1e-3 (order 4, cutoff 0.5),
/// 7.8e-3 (8, 0.25) — on noiseless centres the filter only adds bias; with a 10 µm centroid
/// error 0.37 (no filter), 0.024 (8, 0.25), 0.0098 (16, 0.1). Run time of all seven runs: 110 s.
#[test]
#[ignore = "about 2 minutes (110 s measured): seven 1.2 s runs of a 400-disk DEM with 200 dynamic GEM inferences each"]
fn gem_follows_the_dem_intruder_impact() {
    // GEM_IMPACT_RUN=run.h5 checks an existing run of the scene instead of running it.
    let lines = match std::env::var("GEM_IMPACT_RUN") {
        Ok(p) => suites::gem_impact_checks(Path::new(&p), Instant::now()),
        Err(_) => suites::gem_impact_validation(),
    }
    .unwrap();
    for l in &lines {
        println!("{l}");
    }
    for l in &lines {
        assert!(l.pass, "{l}");
    }
}
