//! # grainflow-sph
//!
//! Smoothed particle hydrodynamics for grainflow.
//!
//! The SPH core, free of granular specifics and meant to be shared with the SPH gas actor:
//! [`kernel`] (cubic spline, eq. 5.14), [`neighbors`] (cell lists, periodic axes), [`pairs`]
//! (per-step kernel values per neighbour pair), [`density`] (summation density with the Shepard
//! filter, eqs. 5.17-5.18), [`eos`] (eqs. 5.5-5.6), [`kinematics`] (velocity gradient eq. 5.21,
//! strain rate eq. 5.2), [`diagnostics`] (surface profiles, angle of repose, velocity profiles)
//! [`boundary`] (boundary particle layers, artificial velocity eqs. 5.23-5.24) and [`stability`]
//! (the NaN / CFL-breach check after each sub-step). The gas actor is in [`gas`].
//!
//! The granular model (Hurley 2015 ch. 5): [`hurley2015_friction`] (eqs. 5.3, 5.7, 5.8 and the
//! corrected viscous step), [`granular`] (the `sph_granular` actor, Algorithm 1), [`params`],
//! [`validation`] and [`bench`].

// Index loops over the three components of small vectors and tensors read like the equations.
#![allow(clippy::needless_range_loop)]

pub mod bench;
pub mod boundary;
pub mod collapse;
pub mod density;
pub mod diagnostics;
pub mod eos;
pub mod gas;
pub mod granular;
pub mod hurley2015_friction;
pub mod inclined_plane;
pub mod kinematics;
pub mod pairs;
pub mod params;
pub mod stability;
pub mod sub_yield;
pub mod surface_pressure;
pub mod validation;

/// The shared kernel and neighbour search (crate `grainflow-numerics`), re-exported under the
/// paths the SPH modules use.
pub use grainflow_numerics::{kernel, neighbors};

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
    gas::register(reg);
}

/// The diagnostic tests' settings from the environment: `key` parsed as `T`, or `default` when
/// it is unset or does not parse.
#[cfg(test)]
pub(crate) fn env_or<T: std::str::FromStr>(key: &str, default: T) -> T {
    std::env::var(key)
        .ok()
        .and_then(|t| t.parse().ok())
        .unwrap_or(default)
}

#[cfg(test)]
mod tests {
    use super::*;
    use grainflow_runtime::Node;

    fn build_yaml(text: &str) -> Result<Box<dyn grainflow_runtime::Actor>, ConfigError> {
        let node = Node::parse(text, "scene.yaml")?;
        let mut reg = Registry::new();
        register(&mut reg);
        let entry = reg.actor("sph_granular").expect("registered");
        let ctx = BuildCtx {
            name: "granular",
            params: &node,
            path: "actors[0].params".into(),
            seed: 0,
            base_dir: std::path::PathBuf::from("."),
        };
        (entry.build)(&ctx)
    }

    #[test]
    fn builds_from_yaml_and_reports_located_errors() {
        let ok = build_yaml(
            "dx: 0.01\nbox_hi: [0.08, 0.08, 0.08]\nblock_hi: [0.08, 0.08, 0.04]\nperiodic: [true, true, false]\n",
        );
        let a = ok.expect("valid params build");
        assert!(a.stable_step() > 0.0 && a.stable_step().is_finite());
        assert_eq!(
            a.ports().produces.len(),
            SphGranular::ports_spec().produces.len()
        );
        // A bad value: located at its key (line 2), path and message name the field.
        let e = build_yaml("dx: 0.01\nbox_hi: [0.085, 0.08, 0.08]\nblock_hi: [0.08, 0.08, 0.04]\n")
            .err()
            .expect("error");
        assert_eq!(e.path, "actors[0].params.box_hi");
        assert_eq!(e.loc.as_ref().map(|l| l.line), Some(2), "{e}");
        // An unknown key is rejected (deny_unknown_fields), with a location.
        let e = build_yaml(
            "dx: 0.01\nbox_hi: [0.08, 0.08, 0.08]\nblock_hi: [0.08, 0.08, 0.04]\nmu: 0.3\n",
        )
        .err()
        .expect("error");
        assert!(e.to_string().contains("mu"), "{e}");
        assert!(e.loc.is_some(), "{e}");
        // Every documented parameter exists in the struct (an all-defaults round trip names them).
        for p in PARAMS {
            let yaml = format!(
                "dx: 0.01\nbox_hi: [0.08, 0.08, 0.08]\nblock_hi: [0.08, 0.08, 0.04]\n{}: null\n",
                p.name
            );
            if let Err(e) = build_yaml(&yaml) {
                assert!(!e.to_string().contains("unknown field"), "{}: {e}", p.name);
            }
        }
    }
}
