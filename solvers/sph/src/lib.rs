//! # grainflow-sph
//!
//! Smoothed particle hydrodynamics for grainflow.
//!
//! The SPH core, free of granular specifics and meant to be shared with the SPH gas actor:
//! [`kernel`] (cubic spline, eq. 5.14), [`neighbors`] (cell lists, periodic axes), [`pairs`]
//! (per-step kernel values per neighbour pair), [`density`] (summation density with the Shepard
//! filter, eqs. 5.17-5.18), [`eos`] (eqs. 5.5-5.6), [`kinematics`] (velocity gradient eq. 5.21,
//! strain rate eq. 5.2) and [`boundary`] (boundary particle layers, artificial velocity eqs.
//! 5.23-5.24).
//!
//! The granular model (Hurley 2015 ch. 5): [`hurley2015_friction`] (eqs. 5.3, 5.7, 5.8 and the
//! corrected viscous step), [`granular`] (the `sph_granular` actor, Algorithm 1), [`params`],
//! [`validation`] and [`bench`].

// Index loops over the three components of small vectors and tensors read like the equations.
#![allow(clippy::needless_range_loop)]

pub mod bench;
pub mod boundary;
pub mod density;
pub mod eos;
pub mod granular;
pub mod hurley2015_friction;
pub mod kernel;
pub mod kinematics;
pub mod neighbors;
pub mod pairs;
pub mod params;
pub mod validation;

pub use bench::bench;
pub use granular::SphGranular;
pub use params::{SphGranularParams, PARAMS};
pub use validation::validation;

use grainflow_runtime::{ActorEntry, BuildCtx, ConfigError, Registry};

fn build(ctx: &BuildCtx<'_>) -> Result<Box<dyn grainflow_runtime::Actor>, ConfigError> {
    let p: SphGranularParams = ctx.parse()?;
    match SphGranular::new(p) {
        Ok(a) => Ok(Box::new(a)),
        Err(e) => Err(ctx.error(e.field, e.msg)),
    }
}

/// Registers kind `sph_granular`.
pub fn register(reg: &mut Registry) {
    reg.register_actor(ActorEntry {
        kind: "sph_granular",
        doc: "SPH dilative viscoplastic granular continuum (Hurley 2015 ch. 5): cubic spline, Shepard density, μ(‖D‖, β) friction, boundary particles, velocity Verlet",
        params: PARAMS,
        ports: SphGranular::ports_spec,
        build,
    });
}
