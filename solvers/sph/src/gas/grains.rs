//! `grain_lattice`: a kinematic granular phase for verifying the gas–grain coupling without a
//! constitutive model — a simple cubic lattice of grain particles that
//!
//! - `free`: move independently under the input force and gravity, integrated exactly for a force
//!   constant over the window (`v += (F/m + g) Δt`, `x += v Δt + ½ (F/m + g) Δt²`), so momentum
//!   takes the impulse `F Δt` to round-off (DUSTYBOX, momentum checks);
//! - `fixed`: never move (a packed bed held in place; Darcy check);
//! - `rigid_on_floor`: move together along z as one block resting on a floor at its initial
//!   position, on the side gravity points to (lifts when the net force against gravity exceeds
//!   the weight; fluidisation check).
//!
//! The particle mass is `ρ_bulk / Σ_lattice W(1.3 Δx)`, so that the drag coupler's default
//! interpolation of the bulk density on the lattice is `ρ_bulk` exactly: its default smoothing
//! length is `max(1.2 · 2 r_grain, 1.3 · 2 r_gas)`, which is the gas's `h = 1.3 Δx`
//! ([`super::actor::GAS_H_OVER_DX`]) whenever gas and grains share Δx, as in every gas scene.
//! (Normalised for 1.2 Δx, as before, the coupler read ε = 0.3623 for a 0.36 bed and the pores'
//! gas, filled at 0.36, sat 0.6 % below the ambient pressure.)

use super::actor::GAS_H_OVER_DX;
use crate::kernel::{CubicSpline, Kernel};
use crate::neighbors::DomainBox;
use crate::params::ParamError;
use grainflow_runtime::{
    actor::{decode_state, encode_state},
    ActorEntry, ActorError, AdvanceReport, BuildCtx, ConfigError, Field, FieldData, FieldKind,
    ParamDoc, ParticleSet, PortSpec, Ports, Registry, Time, Window,
};
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Motion {
    #[default]
    Free,
    Fixed,
    RigidOnFloor,
}

#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GrainLatticeParams {
    pub dx: f64,
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    pub bulk_density: f64,
    #[serde(default)]
    pub velocity: [f64; 3],
    #[serde(default)]
    pub motion: Motion,
    #[serde(default)]
    pub gravity: [f64; 3],
    /// Domain for wrapping on periodic axes.
    #[serde(default)]
    pub box_lo: [f64; 3],
    #[serde(default)]
    pub box_hi: Option<[f64; 3]>,
    #[serde(default)]
    pub periodic: [bool; 3],
    /// The stable step it reports (s); the motion is exact, so this only shapes windows.
    #[serde(default = "d_step")]
    pub step: f64,
}

fn d_step() -> f64 {
    f64::INFINITY
}

#[rustfmt::skip]
pub const PARAMS: &[ParamDoc] = &[
    ParamDoc { name: "dx", unit: "m", default: "required", doc: "lattice spacing" },
    ParamDoc { name: "lo", unit: "m", default: "required", doc: "lower corner of the block (sites at lo + (i + ½) dx)" },
    ParamDoc { name: "hi", unit: "m", default: "required", doc: "upper corner of the block" },
    ParamDoc { name: "bulk_density", unit: "kg/m^3", default: "required", doc: "ρ_bulk of the block" },
    ParamDoc { name: "velocity", unit: "m/s", default: "[0, 0, 0]", doc: "initial velocity" },
    ParamDoc { name: "motion", unit: "", default: "free", doc: "free | fixed | rigid_on_floor" },
    ParamDoc { name: "gravity", unit: "m/s^2", default: "[0, 0, 0]", doc: "gravity" },
    ParamDoc { name: "box_lo", unit: "m", default: "[0, 0, 0]", doc: "domain lower corner (periodic wrap)" },
    ParamDoc { name: "box_hi", unit: "m", default: "none", doc: "domain upper corner (periodic wrap)" },
    ParamDoc { name: "periodic", unit: "", default: "[false, false, false]", doc: "periodic axes" },
    ParamDoc { name: "step", unit: "s", default: "inf", doc: "stable step reported to the scheduler" },
];

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct State {
    t: Time,
    x: Vec<[f64; 3]>,
    v: Vec<[f64; 3]>,
    /// Rigid block: vertical offset from the floor position (m).
    lift: f64,
    /// Sum of the input force over the last window (N).
    force: [f64; 3],
}

pub struct GrainLattice {
    p: GrainLatticeParams,
    m: f64,
    x0: Vec<[f64; 3]>,
    bx: Option<DomainBox>,
    s: State,
}

impl GrainLattice {
    pub fn new(p: GrainLatticeParams) -> Result<GrainLattice, ParamError> {
        let err = |f: &'static str, m: String| ParamError { field: f, msg: m };
        if !(p.dx.is_finite() && p.dx > 0.0) {
            return Err(err("dx", format!("must be positive; got {}", p.dx)));
        }
        if !(p.bulk_density.is_finite() && p.bulk_density > 0.0) {
            return Err(err(
                "bulk_density",
                format!("must be positive; got {}", p.bulk_density),
            ));
        }
        if p.step.is_nan() || p.step <= 0.0 {
            return Err(err("step", format!("must be positive; got {}", p.step)));
        }
        let mut n = [0usize; 3];
        for k in 0..3 {
            let c = ((p.hi[k] - p.lo[k]) / p.dx).round();
            if !(0.0..1e6).contains(&c) {
                return Err(err(
                    "hi",
                    format!("the block must span zero or more whole dx on axis {k}"),
                ));
            }
            n[k] = c as usize;
        }
        let mut x = Vec::new();
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    x.push([
                        p.lo[0] + (i as f64 + 0.5) * p.dx,
                        p.lo[1] + (j as f64 + 0.5) * p.dx,
                        p.lo[2] + (k as f64 + 0.5) * p.dx,
                    ]);
                }
            }
        }
        let bx = match (p.periodic.iter().any(|&b| b), p.box_hi) {
            (false, _) => None,
            (true, Some(hi)) => Some(DomainBox {
                lo: p.box_lo,
                hi,
                periodic: p.periodic,
            }),
            (true, None) => {
                return Err(err(
                    "box_hi",
                    "periodic axes need the domain's box_hi".into(),
                ))
            }
        };
        let kernel = CubicSpline::new(GAS_H_OVER_DX * p.dx);
        let m = p.bulk_density / kernel.lattice_sum(p.dx);
        let v = vec![
            if p.motion == Motion::Free {
                p.velocity
            } else {
                [0.0; 3]
            };
            x.len()
        ];
        Ok(GrainLattice {
            m,
            x0: x.clone(),
            bx,
            s: State {
                t: Time::ZERO,
                x,
                v,
                lift: 0.0,
                force: [0.0; 3],
            },
            p,
        })
    }

    pub fn mass(&self) -> f64 {
        self.m
    }

    fn momentum(&self) -> [f64; 3] {
        let mut p = [0.0; 3];
        for v in &self.s.v {
            for c in 0..3 {
                p[c] += self.m * v[c];
            }
        }
        p
    }

    fn ports_spec() -> Ports {
        Ports {
            produces: vec![
                PortSpec::new(
                    "particles",
                    FieldKind::Particles,
                    "m",
                    "grains: ids, positions, radii dx/2, velocities",
                ),
                PortSpec::new("mass", FieldKind::ScalarOnParticles, "kg", "grain masses"),
                PortSpec::new("momentum", FieldKind::Vector, "kg m/s", "total momentum"),
                PortSpec::new("total_mass", FieldKind::Scalar, "kg", "total mass"),
                PortSpec::new(
                    "total_force",
                    FieldKind::Vector,
                    "N",
                    "sum of the input force",
                ),
                PortSpec::new(
                    "lift",
                    FieldKind::Scalar,
                    "m",
                    "rigid block: height above its floor",
                ),
            ],
            consumes: vec![PortSpec::new(
                "force",
                FieldKind::VectorOnParticles,
                "N",
                "force on each grain",
            )
            .optional()],
        }
    }
}

impl grainflow_runtime::Actor for GrainLattice {
    fn ports(&self) -> Ports {
        Self::ports_spec()
    }

    fn stable_step(&self) -> f64 {
        self.p.step
    }

    fn advance(&mut self, w: &Window<'_>) -> Result<AdvanceReport, ActorError> {
        let n = self.s.x.len();
        let dt = (w.end - w.start).secs();
        let f: Vec<[f64; 3]> = match w.inputs.get("force").map(|f| &f.data) {
            Some(FieldData::VectorOnParticles(v)) if v.len() == n => v.clone(),
            Some(FieldData::VectorOnParticles(v)) => {
                return Err(ActorError::Fatal(format!(
                    "input `force` has {} values for {n} grains",
                    v.len()
                )))
            }
            Some(_) => return Err(ActorError::Fatal("input `force` has the wrong kind".into())),
            None => vec![[0.0; 3]; n],
        };
        self.s.t = w.end;
        if n == 0 {
            self.s.force = [0.0; 3];
            return Ok(AdvanceReport { substeps: 1 });
        }
        let mut total = [0.0; 3];
        for fi in &f {
            for c in 0..3 {
                total[c] += fi[c];
            }
        }
        self.s.force = total;
        let g = self.p.gravity;
        match self.p.motion {
            Motion::Fixed => {}
            Motion::Free => {
                for i in 0..n {
                    for c in 0..3 {
                        let a = f[i][c] / self.m + g[c];
                        self.s.x[i][c] += self.s.v[i][c] * dt + 0.5 * a * dt * dt;
                        self.s.v[i][c] += a * dt;
                    }
                    if let Some(bx) = &self.bx {
                        bx.wrap(&mut self.s.x[i]);
                    }
                }
            }
            Motion::RigidOnFloor => {
                // The floor is on the side gravity points to (below for g_z ≤ 0); `lift` is the
                // displacement away from it.
                let dir = if g[2] > 0.0 { -1.0 } else { 1.0 };
                let a = dir * (total[2] / (self.m * n as f64) + g[2]);
                let v0 = dir * self.s.v.first().map_or(0.0, |v| v[2]);
                let mut lift = self.s.lift + v0 * dt + 0.5 * a * dt * dt;
                let mut v = v0 + a * dt;
                if lift <= 0.0 {
                    lift = 0.0;
                    v = v.max(0.0);
                }
                self.s.lift = lift;
                for i in 0..n {
                    self.s.x[i] = [self.x0[i][0], self.x0[i][1], self.x0[i][2] + dir * lift];
                    self.s.v[i] = [0.0, 0.0, dir * v];
                }
            }
        }
        self.s.t = w.end;
        Ok(AdvanceReport { substeps: 1 })
    }

    fn publish(&mut self, port: &str, _now: Time) -> Result<Field, ActorError> {
        let n = self.s.x.len();
        Ok(match port {
            "particles" => Field::new(
                "m",
                FieldData::Particles(ParticleSet {
                    dim: 3,
                    ids: (0..n as u64).collect(),
                    positions: self.s.x.clone(),
                    radii: vec![0.5 * self.p.dx; n],
                    velocities: self.s.v.clone(),
                }),
            ),
            "mass" => Field::new("kg", FieldData::ScalarOnParticles(vec![self.m; n])),
            "momentum" => Field::new("kg m/s", FieldData::Vector(self.momentum().to_vec())),
            "total_force" => Field::new("N", FieldData::Vector(self.s.force.to_vec())),
            "lift" => Field::scalar("m", self.s.lift),
            "total_mass" => Field::scalar("kg", self.m * self.s.x.len() as f64),
            other => {
                return Err(ActorError::Fatal(format!(
                    "grain_lattice has no port `{other}`"
                )))
            }
        })
    }

    fn snapshot(&self) -> Result<Vec<u8>, ActorError> {
        encode_state(&self.s)
    }

    fn restore(&mut self, b: &[u8]) -> Result<(), ActorError> {
        let s: State = decode_state(b)?;
        if s.x.len() != self.x0.len() || s.v.len() != self.x0.len() {
            return Err(ActorError::Fatal(
                "snapshot is inconsistent with this actor".into(),
            ));
        }
        self.s = s;
        Ok(())
    }
}

fn build(ctx: &BuildCtx<'_>) -> Result<Box<dyn grainflow_runtime::Actor>, ConfigError> {
    let p: GrainLatticeParams = ctx.parse()?;
    GrainLattice::new(p)
        .map(|a| Box::new(a) as Box<dyn grainflow_runtime::Actor>)
        .map_err(|e| ctx.error(e.field, e.msg))
}

/// Registers kind `grain_lattice`.
pub fn register(reg: &mut Registry) {
    reg.register_actor(ActorEntry {
        kind: "grain_lattice",
        doc: "kinematic grain lattice (free, fixed or a rigid block on a floor) for verifying gas-grain coupling",
        params: PARAMS,
        ports: GrainLattice::ports_spec,
        build,
    });
}
