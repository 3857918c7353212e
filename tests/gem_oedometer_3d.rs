//! Issue 5, validation 1 in 3D: the `gem_oedometer_3d` scene (thesis ch. 6.2.1) — 77 Hertz
//! quartz spheres in a 1.5 mm by 1.5 mm frictionless cylinder loaded to 70 N by a servo top wall,
//! brought to rest by contact and global damping, then the `measure` coupler and static GEM with
//! friction cones (eq. 3.19). Its checks: the noiseless eq. 2.15 error at most 1e-6 and the
//! top-wall reaction equal to the applied 70 N within 0.5 %.
#![cfg(all(feature = "gem", feature = "dem"))]

use grainflow::suites;
use grainflow_runtime::scheduler::RunOptions;

/// Measured (2-core shared machine): eq. 2.15 error 7.8e-16 (2.0e-10 before the 3D static solve
/// moved to the normal-matrix factorisation of `solvers/gem/src/normal.rs`), reaction
/// 70.000000 N (relative 1.3e-9), 229 contacts (162 particle-particle, 67 wall), about 5 s for the run.
#[test]
fn gem_infers_the_3d_oedometer_forces() {
    let s = suites::run_embedded("gem_oedometer_3d", &[], &RunOptions::default()).unwrap();
    println!("wall {:.2} s", s.wall_s);
    for c in &s.checks {
        println!("{c}");
    }
    let names: Vec<&str> = s.checks.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(
        names,
        ["inference_error_at_equilibrium", "top_wall_reaction"],
        "the scene's checks"
    );
    for c in &s.checks {
        assert!(c.pass, "{c}");
    }
}
