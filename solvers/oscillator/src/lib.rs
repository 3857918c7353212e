//! Harmonic-oscillator actors with analytic solutions, registered like any solver, to prove the
//! runtime on real numerics: a stiff and a soft oscillator coupled through a spring coupler have a
//! closed-form solution ([`analytic::two_mass`]) against which sub-cycling, rollback and the
//! convergence order of the coupling can be measured.

pub mod analytic;

use grainflow_runtime::{
    actor::{decode_state, encode_state},
    ActorEntry, ActorError, AdvanceReport, BuildCtx, ConfigError, Field, FieldKind, ParamDoc,
    PortSpec, Ports, Registry, SubSteps, Time, Window,
};
use serde::{Deserialize, Serialize};

/// Fault injection for testing the scheduler's rollback: a window that starts in `[from, to)` and
/// is longer than `above_window` is reported unstable. Off unless written in the scene.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct InjectInstability {
    pub from: f64,
    pub to: f64,
    pub above_window: f64,
}

/// Parameters of an oscillator `m x'' = -k x - c x' + F(t)` (SI units).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OscillatorParams {
    /// kg
    pub mass: f64,
    /// N/m
    pub stiffness: f64,
    /// N s/m
    #[serde(default)]
    pub damping: f64,
    /// m
    #[serde(default)]
    pub x0: f64,
    /// m/s
    #[serde(default)]
    pub v0: f64,
    /// Sub-step as a fraction of the natural period 2π/ω.
    #[serde(default = "default_step_factor")]
    pub step_factor: f64,
    /// |x| above this (m) is reported as an instability.
    #[serde(default = "default_max_amplitude")]
    pub max_amplitude: f64,
    #[serde(default)]
    pub inject_instability: Option<InjectInstability>,
}

fn default_step_factor() -> f64 {
    0.01
}
fn default_max_amplitude() -> f64 {
    1e6
}

pub const PARAMS: &[ParamDoc] = &[
    ParamDoc { name: "mass", unit: "kg", default: "required", doc: "mass m" },
    ParamDoc { name: "stiffness", unit: "N/m", default: "required", doc: "spring constant k" },
    ParamDoc { name: "damping", unit: "N s/m", default: "0", doc: "viscous damping c" },
    ParamDoc { name: "x0", unit: "m", default: "0", doc: "initial displacement" },
    ParamDoc { name: "v0", unit: "m/s", default: "0", doc: "initial velocity" },
    ParamDoc { name: "step_factor", unit: "1", default: "0.01", doc: "sub-step as a fraction of the period 2π/ω (≤ 0.3 for velocity Verlet)" },
    ParamDoc { name: "max_amplitude", unit: "m", default: "1e6", doc: "|x| beyond this is reported unstable" },
    ParamDoc { name: "inject_instability", unit: "", default: "off", doc: "{from, to, above_window}: report windows longer than above_window starting in [from, to) unstable (tests rollback)" },
];

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
struct State {
    x: f64,
    v: f64,
    t: Time,
    steps: u64,
}

/// The oscillator actor: velocity Verlet with a step of `step_factor · 2π/ω`, sub-cycling inside
/// each window. External force input `force` (N) plus an optional rate `force_rate` (N/s): over a
/// window starting at t0 the applied force is `force + force_rate · (t - t0)`, so a coupler that
/// supplies the rate makes the coupling second order in the window.
pub struct Oscillator {
    p: OscillatorParams,
    s: State,
}

impl Oscillator {
    pub fn new(p: OscillatorParams) -> Oscillator {
        let s = State {
            x: p.x0,
            v: p.v0,
            t: Time::ZERO,
            steps: 0,
        };
        Oscillator { p, s }
    }

    fn omega(&self) -> f64 {
        (self.p.stiffness / self.p.mass).sqrt()
    }

    fn accel(&self, x: f64, v: f64, f_ext: f64) -> f64 {
        (-self.p.stiffness * x - self.p.damping * v + f_ext) / self.p.mass
    }

    fn ports_spec() -> Ports {
        Ports {
            produces: vec![
                PortSpec::new("position", FieldKind::Scalar, "m", "displacement x"),
                PortSpec::new("velocity", FieldKind::Scalar, "m/s", "velocity x'"),
                PortSpec::new(
                    "energy",
                    FieldKind::Scalar,
                    "J",
                    "kinetic + spring energy ½mv² + ½kx²",
                ),
                PortSpec::new(
                    "substeps",
                    FieldKind::Scalar,
                    "1",
                    "sub-steps taken since the start",
                ),
            ],
            consumes: vec![
                PortSpec::new(
                    "force",
                    FieldKind::Scalar,
                    "N",
                    "external force at the window start",
                )
                .optional(),
                PortSpec::new(
                    "force_rate",
                    FieldKind::Scalar,
                    "N/s",
                    "its rate of change over the window",
                )
                .optional(),
            ],
        }
    }
}

impl grainflow_runtime::Actor for Oscillator {
    fn ports(&self) -> Ports {
        Self::ports_spec()
    }

    fn stable_step(&self) -> f64 {
        self.p.step_factor * 2.0 * std::f64::consts::PI / self.omega()
    }

    fn advance(&mut self, w: &Window<'_>) -> Result<AdvanceReport, ActorError> {
        if let Some(inj) = &self.p.inject_instability {
            let t0 = w.start.secs();
            if t0 >= inj.from && t0 < inj.to && (w.end - w.start).secs() > inj.above_window {
                return Err(ActorError::Unstable(format!(
                    "injected: window of {:.3e} s exceeds {:.3e} s",
                    (w.end - w.start).secs(),
                    inj.above_window
                )));
            }
        }
        let f0 = w.inputs.scalar("force").unwrap_or(0.0);
        let fr = w.inputs.scalar("force_rate").unwrap_or(0.0);
        let t0 = w.start.secs();
        let subs =
            SubSteps::new(w.start, w.end, self.stable_step()).map_err(ActorError::Unstable)?;
        let (mut x, mut v) = (self.s.x, self.s.v);
        for (ts, dt) in subs.iter() {
            let _s = tracing::trace_span!("substep").entered();
            // Velocity Verlet (kick-drift-kick). The damping force is linear in v, so the closing
            // kick is solved for v(t+dt) exactly (trapezoidal in the damping term): second order.
            let a0 = self.accel(x, v, f0 + fr * (ts - t0));
            let vh = v + 0.5 * dt * a0;
            x += dt * vh;
            let a1_no_damping = self.accel(x, 0.0, f0 + fr * (ts + dt - t0));
            v = (vh + 0.5 * dt * a1_no_damping) / (1.0 + 0.5 * dt * self.p.damping / self.p.mass);
        }
        if !(x.is_finite() && v.is_finite()) || x.abs() > self.p.max_amplitude {
            return Err(ActorError::Unstable(format!(
                "|x| = {:.3e} m exceeds max_amplitude {:.3e} m",
                x.abs(),
                self.p.max_amplitude
            )));
        }
        self.s.x = x;
        self.s.v = v;
        self.s.t = w.end;
        self.s.steps += subs.count();
        Ok(AdvanceReport {
            substeps: subs.count(),
        })
    }

    fn publish(&mut self, port: &str, _now: Time) -> Result<Field, ActorError> {
        let s = &self.s;
        Ok(match port {
            "position" => Field::scalar("m", s.x),
            "velocity" => Field::scalar("m/s", s.v),
            "energy" => Field::scalar(
                "J",
                0.5 * self.p.mass * s.v * s.v + 0.5 * self.p.stiffness * s.x * s.x,
            ),
            "substeps" => Field::scalar("1", s.steps as f64),
            other => return Err(ActorError::Fatal(format!("no port `{other}`"))),
        })
    }

    fn snapshot(&self) -> Result<Vec<u8>, ActorError> {
        encode_state(&self.s)
    }

    fn restore(&mut self, b: &[u8]) -> Result<(), ActorError> {
        self.s = decode_state(b)?;
        Ok(())
    }
}

fn build(ctx: &BuildCtx<'_>) -> Result<Box<dyn grainflow_runtime::Actor>, ConfigError> {
    let p: OscillatorParams = ctx.parse()?;
    ctx.positive("mass", p.mass, "kg")?;
    ctx.positive("stiffness", p.stiffness, "N/m")?;
    ctx.non_negative("damping", p.damping, "N s/m")?;
    ctx.in_range(
        "step_factor",
        p.step_factor,
        1e-9,
        0.3,
        "(fraction of the period; velocity Verlet is unstable above 1/π)",
    )?;
    ctx.positive("max_amplitude", p.max_amplitude, "m")?;
    if !(p.x0.is_finite() && p.v0.is_finite()) {
        return Err(ctx.error("x0", "initial state must be finite"));
    }
    Ok(Box::new(Oscillator::new(p)))
}

/// Registers kind `oscillator`.
pub fn register(reg: &mut Registry) {
    reg.register_actor(ActorEntry {
        kind: "oscillator",
        doc: "mass-spring-damper m x'' = -k x - c x' + F(t), velocity Verlet, analytic reference solutions",
        params: PARAMS,
        ports: Oscillator::ports_spec,
        build,
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use grainflow_runtime::{Actor, Inputs};

    fn run(o: &mut Oscillator, t1: f64) {
        let inputs = Inputs::default();
        let w = Window {
            start: Time::ZERO,
            end: Time::from_secs(t1),
            inputs: &inputs,
        };
        o.advance(&w).unwrap();
    }

    #[test]
    fn free_oscillation_matches_cosine_at_second_order() {
        let mut errs = Vec::new();
        for f in [0.02, 0.01] {
            let mut o = Oscillator::new(OscillatorParams {
                mass: 2.0,
                stiffness: 8.0,
                damping: 0.0,
                x0: 0.1,
                v0: 0.0,
                step_factor: f,
                max_amplitude: 1e6,
                inject_instability: None,
            });
            run(&mut o, 3.0);
            errs.push((o.s.x - 0.1 * (2.0f64 * 3.0).cos()).abs());
        }
        let order = (errs[0] / errs[1]).log2();
        assert!((order - 2.0).abs() < 0.1, "order {order}, errors {errs:?}");
    }

    #[test]
    fn damped_oscillation_is_second_order() {
        // m = 1, k = 4, c = 0.4: x = e^{-ζωt}(cos ω_d t + ζω/ω_d sin ω_d t), ζ = 0.1, ω = 2.
        let (w, z) = (2.0f64, 0.1f64);
        let wd = w * (1.0 - z * z).sqrt();
        let t = 3.0;
        let exact = (-z * w * t).exp() * ((wd * t).cos() + z * w / wd * (wd * t).sin());
        let mut errs = Vec::new();
        for f in [0.01, 0.005] {
            let mut o = Oscillator::new(OscillatorParams {
                mass: 1.0,
                stiffness: 4.0,
                damping: 0.4,
                x0: 1.0,
                v0: 0.0,
                step_factor: f,
                max_amplitude: 1e6,
                inject_instability: None,
            });
            run(&mut o, t);
            errs.push((o.s.x - exact).abs());
        }
        let order = (errs[0] / errs[1]).log2();
        assert!((order - 2.0).abs() < 0.1, "order {order}, errors {errs:?}");
    }

    #[test]
    fn snapshot_restore_is_bit_identical() {
        let p = OscillatorParams {
            mass: 1.0,
            stiffness: 1.0,
            damping: 0.1,
            x0: 1.0,
            v0: 0.0,
            step_factor: 0.01,
            max_amplitude: 1e6,
            inject_instability: None,
        };
        let mut o = Oscillator::new(p);
        let snap = o.snapshot().unwrap();
        run(&mut o, 1.0);
        let a = (o.s.x, o.s.v);
        o.restore(&snap).unwrap();
        run(&mut o, 1.0);
        assert_eq!(a.0.to_bits(), o.s.x.to_bits());
        assert_eq!(a.1.to_bits(), o.s.v.to_bits());
    }
}
