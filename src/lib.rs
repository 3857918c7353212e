//! # grainflow
//!
//! The CLI and the scenario registry: which solver crates are compiled in (cargo features), the
//! embedded scenes, the validation suites and the benchmarks.

pub mod cli;
pub mod plot;
pub mod scenarios;
pub mod suites;

use grainflow_runtime::scheduler::{RunError, RunOptions, RunSummary, Simulation};
use grainflow_runtime::{config::scene::Scene, Registry};
use std::path::Path;

/// The registry of every actor and coupler compiled into this binary.
pub fn registry() -> Registry {
    let mut r = Registry::new();
    #[cfg(feature = "oscillator")]
    grainflow_oscillator::register(&mut r);
    #[cfg(feature = "dem")]
    grainflow_dem::register(&mut r);
    #[cfg(feature = "gem")]
    r.register_actor(grainflow_gem::actor_entry());
    #[cfg(feature = "sph")]
    grainflow_sph::register(&mut r);
    grainflow_couplers::register(&mut r);
    r
}

/// Builds and runs a scene with the given registry.
pub fn run_scene(
    scene: Scene,
    registry: &Registry,
    base_dir: &Path,
    opts: &RunOptions,
) -> Result<RunSummary, RunError> {
    let sim = Simulation::build(scene, registry, base_dir)?;
    sim.run(opts)
}
