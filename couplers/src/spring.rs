//! A linear spring between two scalar degrees of freedom (a tether between two bodies):
//! `F_a = -k_c (x_a - x_b - L)`, `F_b = -F_a`.
//!
//! With `extrapolate: true` (default) it also hands out the force rate `dF_a/dt = -k_c (v_a - v_b)`,
//! so each side integrates a force linear in time over the window: the coupling error is then
//! second order in the window, first order without it.

use grainflow_runtime::{
    ActorError, BuildCtx, ConfigError, Coupler, CouplerEntry, Field, FieldKind, Inputs, ParamDoc,
    PortSpec, Ports, Registry, Time,
};
use serde::Deserialize;

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpringParams {
    /// N/m
    pub stiffness: f64,
    /// m
    #[serde(default)]
    pub rest_length: f64,
    #[serde(default = "yes")]
    pub extrapolate: bool,
}

fn yes() -> bool {
    true
}

pub const PARAMS: &[ParamDoc] = &[
    ParamDoc {
        name: "stiffness",
        unit: "N/m",
        default: "required",
        doc: "coupling stiffness k_c",
    },
    ParamDoc {
        name: "rest_length",
        unit: "m",
        default: "0",
        doc: "rest length L",
    },
    ParamDoc {
        name: "extrapolate",
        unit: "",
        default: "true",
        doc: "also give the force rate (second-order coupling)",
    },
];

pub struct Spring {
    p: SpringParams,
}

fn ports() -> Ports {
    Ports {
        consumes: vec![
            PortSpec::new("a_position", FieldKind::Scalar, "m", "position of side a"),
            PortSpec::new("a_velocity", FieldKind::Scalar, "m/s", "velocity of side a"),
            PortSpec::new("b_position", FieldKind::Scalar, "m", "position of side b"),
            PortSpec::new("b_velocity", FieldKind::Scalar, "m/s", "velocity of side b"),
        ],
        produces: vec![
            PortSpec::new("force_on_a", FieldKind::Scalar, "N", "spring force on a"),
            PortSpec::new(
                "force_rate_on_a",
                FieldKind::Scalar,
                "N/s",
                "its rate (0 without extrapolation)",
            ),
            PortSpec::new("force_on_b", FieldKind::Scalar, "N", "spring force on b"),
            PortSpec::new("force_rate_on_b", FieldKind::Scalar, "N/s", "its rate"),
            PortSpec::new(
                "energy",
                FieldKind::Scalar,
                "J",
                "spring energy ½ k_c (x_a - x_b - L)²",
            ),
        ],
    }
}

impl Coupler for Spring {
    fn ports(&self) -> Ports {
        ports()
    }

    fn couple(&mut self, inputs: &Inputs, _now: Time) -> Result<Vec<(String, Field)>, ActorError> {
        let get = |p: &str| {
            inputs
                .scalar(p)
                .ok_or_else(|| ActorError::Fatal(format!("input `{p}` missing")))
        };
        let stretch = get("a_position")? - get("b_position")? - self.p.rest_length;
        let fa = -self.p.stiffness * stretch;
        let ra = if self.p.extrapolate {
            -self.p.stiffness * (get("a_velocity")? - get("b_velocity")?)
        } else {
            0.0
        };
        Ok(vec![
            ("force_on_a".into(), Field::scalar("N", fa)),
            ("force_rate_on_a".into(), Field::scalar("N/s", ra)),
            ("force_on_b".into(), Field::scalar("N", -fa)),
            ("force_rate_on_b".into(), Field::scalar("N/s", -ra)),
            (
                "energy".into(),
                Field::scalar("J", 0.5 * self.p.stiffness * stretch * stretch),
            ),
        ])
    }
}

fn build(ctx: &BuildCtx<'_>) -> Result<Box<dyn Coupler>, ConfigError> {
    let p: SpringParams = ctx.parse()?;
    ctx.positive("stiffness", p.stiffness, "N/m")?;
    if !p.rest_length.is_finite() {
        return Err(ctx.error("rest_length", "must be finite"));
    }
    Ok(Box::new(Spring { p }))
}

pub fn register(reg: &mut Registry) {
    reg.register_coupler(CouplerEntry {
        kind: "spring",
        doc: "linear spring between two scalar degrees of freedom, optional force-rate extrapolation",
        params: PARAMS,
        ports,
        build,
    });
}
