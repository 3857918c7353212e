//! `measure`: turns a contact-resolving actor's records (DEM) into the measurement a force-inference
//! actor (GEM) consumes, the way an experiment would see it, and keeps the truth to score the
//! inference (thesis ch. 2.4, 3.3).
//!
//! From the contact set and the particles it derives, per particle,
//! - the average stress by eq. 2.7, `σ̄_p = (1/Ω_p) Σ_α sym(f^α ⊗ x^α)`, with `f^α` the force *on*
//!   the particle and `x^α` the contact point relative to its centre (compression negative, as
//!   in eq. 2.1); Ω_p is the particle's area per unit thickness in 2D (ch. 3.2.2) or its volume;
//! - the mass `ρ Ω_p` (per unit thickness in 2D);
//! - the centre-of-mass acceleration, exact: `(Σ_α f^α + m g) / m` from the same forces;
//!
//! and passes the contact geometry (points, normals, tangents) with the forces **removed**, so the
//! inference cannot see them. With `noise` set, every independent stress component is perturbed
//! as eq. 2.16, `b ← b + (bias + N(0, sigma)) b` (thesis: bias 0.15, sigma 0.1), keeping the
//! tensors symmetric (`grainflow_runtime::rng::eq_2_16_noise`), from the scene seed.
//!
//! The inference of a window is scored when it arrives: GEM publishes, at the end of the window,
//! the forces it inferred from the measurement handed out at the window's start, so the coupler
//! keeps that frame's true forces and reports the relative error of eq. 2.15,
//! `‖f_inferred − f_true‖ / ‖f_true‖`, over all contact-force components.

use grainflow_runtime::actor::{decode_state, encode_state};
use grainflow_runtime::rng::Rng;
use grainflow_runtime::{
    ActorError, Body, BuildCtx, ConfigError, ContactSet, Coupler, CouplerEntry, Field, FieldData,
    FieldKind, Inputs, ParamDoc, ParticleSet, PortSpec, Ports, Registry, Time,
};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// The eq. 2.16 noise model.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Noise {
    #[serde(default = "default_bias")]
    pub bias: f64,
    #[serde(default = "default_sigma")]
    pub sigma: f64,
}

fn default_bias() -> f64 {
    0.15
}
fn default_sigma() -> f64 {
    0.1
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeasureParams {
    /// Grain density (kg/m³), for the masses.
    pub density: f64,
    /// Gravity (m/s²), for the exact accelerations.
    #[serde(default)]
    pub gravity: [f64; 3],
    #[serde(default)]
    pub noise: Option<Noise>,
}

pub const PARAMS: &[ParamDoc] = &[
    ParamDoc {
        name: "density",
        unit: "kg/m^3",
        default: "required",
        doc: "grain density ρ for masses ρ Ω_p",
    },
    ParamDoc {
        name: "gravity",
        unit: "m/s^2",
        default: "[0, 0, 0]",
        doc: "gravity, for accelerations (Σf + m g)/m",
    },
    ParamDoc {
        name: "noise",
        unit: "",
        default: "none",
        doc: "{bias: 0.15, sigma: 0.1}: eq. 2.16 noise on the stresses",
    },
];

fn ports() -> Ports {
    Ports {
        consumes: vec![
            PortSpec::new(
                "contacts",
                FieldKind::Contacts,
                "",
                "true contact records (forces on b from a)",
            ),
            PortSpec::new(
                "particles",
                FieldKind::Particles,
                "m",
                "particle centres, radii, ids",
            ),
            PortSpec::new(
                "inferred",
                FieldKind::Contacts,
                "",
                "inferred forces, same contacts as the last measurement",
            )
            .optional(),
        ],
        produces: vec![
            PortSpec::new(
                "contacts",
                FieldKind::Contacts,
                "",
                "contact geometry, forces removed",
            ),
            PortSpec::new(
                "particles",
                FieldKind::Particles,
                "m",
                "the particles, as measured",
            ),
            PortSpec::new(
                "volume",
                FieldKind::ScalarOnParticles,
                "",
                "Ω_p: m² per unit thickness (2D) or m³",
            ),
            PortSpec::new(
                "stress",
                FieldKind::TensorOnParticles,
                "Pa",
                "average stress eq. 2.7, compression negative, noise eq. 2.16",
            ),
            PortSpec::new(
                "mass",
                FieldKind::ScalarOnParticles,
                "",
                "ρ Ω_p: kg per unit thickness (2D) or kg",
            ),
            PortSpec::new(
                "acceleration",
                FieldKind::VectorOnParticles,
                "m/s^2",
                "exact centre-of-mass accelerations",
            ),
            PortSpec::new(
                "error",
                FieldKind::Scalar,
                "1",
                "eq. 2.15 relative error of the last inference (1, the error of knowing nothing, until one arrives)",
            ),
        ],
    }
}

#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
struct State {
    rng_draws: u64,
    /// True forces of the last measurement handed out, per contact, and each contact's bodies
    /// (`Body::code` of a and b), so a local inference (a subset of the contacts) can be scored.
    truth: Vec<[f64; 3]>,
    truth_bodies: Vec<(i64, i64)>,
    error: Option<f64>,
}

pub struct Measure {
    p: MeasureParams,
    seed: u64,
    s: State,
}

/// Per-particle measurement derived from contact records (eq. 2.7 and Newton's second law).
pub struct Derived {
    pub volume: Vec<f64>,
    pub mass: Vec<f64>,
    pub stress: Vec<[f64; 9]>,
    pub acceleration: Vec<[f64; 3]>,
}

/// Eq. 2.7 stresses, masses and exact accelerations of every particle of `p` from the contacts `c`.
pub fn derive(
    p: &ParticleSet,
    c: &ContactSet,
    density: f64,
    gravity: [f64; 3],
) -> Result<Derived, String> {
    let n = p.ids.len();
    let index: HashMap<u64, usize> = p.ids.iter().enumerate().map(|(i, id)| (*id, i)).collect();
    let volume: Vec<f64> = p
        .radii
        .iter()
        .map(|r| {
            if p.dim == 2 {
                std::f64::consts::PI * r * r
            } else {
                4.0 / 3.0 * std::f64::consts::PI * r * r * r
            }
        })
        .collect();
    let mut moment = vec![[0.0f64; 9]; n];
    let mut force = vec![[0.0f64; 3]; n];
    let mut add = |body: Body, f: [f64; 3], point: [f64; 3]| -> Result<(), String> {
        let Body::Particle(id) = body else {
            return Ok(());
        };
        let &i = index.get(&id).ok_or_else(|| {
            format!("a contact names particle {id}, which is not in the particle set")
        })?;
        let x = [
            point[0] - p.positions[i][0],
            point[1] - p.positions[i][1],
            point[2] - p.positions[i][2],
        ];
        for a in 0..3 {
            force[i][a] += f[a];
            for b in 0..3 {
                moment[i][3 * a + b] += 0.5 * (f[a] * x[b] + f[b] * x[a]);
            }
        }
        Ok(())
    };
    for k in 0..c.a.len() {
        let f = c
            .forces
            .get(k)
            .copied()
            .ok_or("contact set has fewer forces than contacts")?;
        add(c.b[k], f, c.points[k])?;
        add(c.a[k], [-f[0], -f[1], -f[2]], c.points[k])?;
    }
    let mass: Vec<f64> = volume.iter().map(|v| density * v).collect();
    let stress = moment
        .iter()
        .zip(&volume)
        .map(|(m, v)| m.map(|x| x / v))
        .collect();
    let acceleration = force
        .iter()
        .zip(&mass)
        .map(|(f, m)| {
            [
                f[0] / m + gravity[0],
                f[1] / m + gravity[1],
                f[2] / m + gravity[2],
            ]
        })
        .collect();
    Ok(Derived {
        volume,
        mass,
        stress,
        acceleration,
    })
}

/// Eq. 2.15: `‖f − f_true‖ / ‖f_true‖` over all components.
pub fn relative_error(f: &[[f64; 3]], truth: &[[f64; 3]]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for (a, b) in f.iter().zip(truth) {
        for k in 0..3 {
            num += (a[k] - b[k]).powi(2);
            den += b[k] * b[k];
        }
    }
    (num / den).sqrt()
}

impl Measure {
    /// The true forces of the contacts of an inference, matched by their bodies; `None` when the
    /// inference is empty or names a contact the last measurement did not have.
    fn matching_truth(&self, inf: &ContactSet) -> Option<Vec<[f64; 3]>> {
        if inf.forces.is_empty() || self.s.truth.is_empty() {
            return None;
        }
        let index: HashMap<(i64, i64), usize> = self
            .s
            .truth_bodies
            .iter()
            .enumerate()
            .map(|(k, ab)| (*ab, k))
            .collect();
        inf.a
            .iter()
            .zip(&inf.b)
            .map(|(a, b)| index.get(&(a.code(), b.code())).map(|&k| self.s.truth[k]))
            .collect()
    }
}

impl Coupler for Measure {
    fn ports(&self) -> Ports {
        ports()
    }

    fn couple(&mut self, inputs: &Inputs, _now: Time) -> Result<Vec<(String, Field)>, ActorError> {
        let get = |port: &str| {
            inputs
                .get(port)
                .ok_or_else(|| ActorError::Fatal(format!("input `{port}` is missing")))
        };
        let (FieldData::Contacts(c), FieldData::Particles(p)) =
            (&get("contacts")?.data, &get("particles")?.data)
        else {
            return Err(ActorError::Fatal(
                "inputs `contacts` / `particles` have the wrong kind".into(),
            ));
        };
        // Score the inference of the previous measurement, if one arrived.
        if let Some(FieldData::Contacts(inf)) = inputs.get("inferred").map(|f| &f.data) {
            if let Some(truth) = self.matching_truth(inf) {
                self.s.error = Some(relative_error(&inf.forces, &truth));
            }
        }
        let mut d = derive(p, c, self.p.density, self.p.gravity).map_err(ActorError::Fatal)?;
        if let Some(noise) = self.p.noise {
            // A fresh stream per measurement, so a rollback or resume redraws the same numbers.
            let mut rng = Rng::new(self.seed, 0x6D65_6173 ^ self.s.rng_draws);
            grainflow_runtime::rng::eq_2_16_noise(
                &mut d.stress,
                p.dim,
                noise.bias,
                noise.sigma,
                &mut rng,
            );
            self.s.rng_draws += 1;
        }
        self.s.truth = c.forces.clone();
        self.s.truth_bodies =
            c.a.iter()
                .zip(&c.b)
                .map(|(a, b)| (a.code(), b.code()))
                .collect();
        let unit_force = if p.dim == 2 { "N/m" } else { "N" };
        let mut geometry = c.clone();
        geometry.forces = vec![[0.0; 3]; c.forces.len()];
        let (vol_unit, mass_unit) = if p.dim == 2 {
            ("m^2", "kg/m")
        } else {
            ("m^3", "kg")
        };
        Ok(vec![
            (
                "contacts".into(),
                Field::new(unit_force, FieldData::Contacts(geometry)),
            ),
            (
                "particles".into(),
                Field::new("m", FieldData::Particles(p.clone())),
            ),
            (
                "volume".into(),
                Field::new(vol_unit, FieldData::ScalarOnParticles(d.volume)),
            ),
            (
                "stress".into(),
                Field::new("Pa", FieldData::TensorOnParticles(d.stress)),
            ),
            (
                "mass".into(),
                Field::new(mass_unit, FieldData::ScalarOnParticles(d.mass)),
            ),
            (
                "acceleration".into(),
                Field::new("m/s^2", FieldData::VectorOnParticles(d.acceleration)),
            ),
            (
                "error".into(),
                Field::scalar("1", self.s.error.unwrap_or(1.0)),
            ),
        ])
    }

    fn snapshot(&self) -> Result<Vec<u8>, ActorError> {
        encode_state(&self.s)
    }

    fn restore(&mut self, b: &[u8]) -> Result<(), ActorError> {
        self.s = decode_state(b)?;
        Ok(())
    }
}

fn build(ctx: &BuildCtx<'_>) -> Result<Box<dyn Coupler>, ConfigError> {
    let p: MeasureParams = ctx.parse()?;
    ctx.positive("density", p.density, "kg/m^3")?;
    if p.gravity.iter().any(|g| !g.is_finite()) {
        return Err(ctx.error("gravity", "must be three finite numbers (m/s^2)"));
    }
    if let Some(n) = p.noise {
        if !(n.bias.is_finite() && n.sigma.is_finite() && n.sigma >= 0.0) {
            return Err(ctx.error(
                "noise",
                format!(
                    "bias must be finite and sigma ≥ 0; got {} and {}",
                    n.bias, n.sigma
                ),
            ));
        }
    }
    Ok(Box::new(Measure {
        p,
        seed: ctx.seed,
        s: State::default(),
    }))
}

pub fn register(reg: &mut Registry) {
    reg.register_coupler(CouplerEntry {
        kind: "measure",
        doc: "contact records -> force-inference input: eq. 2.7 stresses, masses, accelerations, eq. 2.16 noise; scores eq. 2.15",
        params: PARAMS,
        ports,
        build,
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A disk of radius r squeezed between two walls by F along y: eq. 2.7 gives
    /// `σ̄_yy = (1/πr²) Σ f_y x_y = -2 F r / (π r²)` (compression negative).
    #[test]
    fn eq_2_7_single_disk_between_walls() {
        let r = 0.01;
        let f = 100.0;
        let p = ParticleSet {
            dim: 2,
            ids: vec![7],
            positions: vec![[0.0, 0.0, 0.0]],
            radii: vec![r],
            velocities: vec![],
        };
        // Bottom wall pushes up at (0, -r), top wall pushes down at (0, r); force on b (the disk).
        let c = ContactSet {
            dim: 2,
            a: vec![Body::Wall(0), Body::Wall(1)],
            b: vec![Body::Particle(7), Body::Particle(7)],
            points: vec![[0.0, -r, 0.0], [0.0, r, 0.0]],
            normals: vec![[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]],
            tangents: vec![[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
            forces: vec![[0.0, f, 0.0], [0.0, -f, 0.0]],
        };
        let d = derive(&p, &c, 2500.0, [0.0, -9.81, 0.0]).unwrap();
        let area = std::f64::consts::PI * r * r;
        let expected = -2.0 * f * r / area;
        assert!(
            (d.stress[0][4] - expected).abs() < 1e-12 * expected.abs(),
            "{} vs {expected}",
            d.stress[0][4]
        );
        assert_eq!(d.stress[0][0], 0.0);
        assert!((d.mass[0] - 2500.0 * area).abs() < 1e-15);
        // Balanced contact forces: only gravity accelerates it.
        assert!((d.acceleration[0][1] + 9.81).abs() < 1e-12);
    }

    /// The trace of eq. 2.7 summed over a closed assembly equals Σ f·d over contacts (eq. 2.1).
    #[test]
    fn stress_sum_matches_branch_vector_form() {
        let p = ParticleSet {
            dim: 3,
            ids: vec![1, 2],
            positions: vec![[0.0, 0.0, 0.0], [0.03, 0.04, 0.0]],
            radii: vec![0.025, 0.025],
            velocities: vec![],
        };
        let f = [3.0, 4.0, 0.0]; // on 2 from 1, along the branch: repulsive
        let c = ContactSet {
            dim: 3,
            a: vec![Body::Particle(1)],
            b: vec![Body::Particle(2)],
            points: vec![[0.015, 0.02, 0.0]],
            normals: vec![[0.6, 0.8, 0.0]],
            tangents: vec![[-0.8, 0.6, 0.0]],
            forces: vec![f],
        };
        let d = derive(&p, &c, 1000.0, [0.0; 3]).unwrap();
        let total: f64 = d
            .stress
            .iter()
            .zip(&d.volume)
            .map(|(s, v)| (s[0] + s[4] + s[8]) * v)
            .sum();
        // Σ_p Ω_p tr σ̄_p = Σ_p Σ_α f·x: on 1 the force is -f with lever (point - x1), on 2 it is f
        // with lever (point - x2), so the total is -f·(x2 - x1) = -(3·0.03 + 4·0.04) = -0.25 (eq. 2.1).
        assert!((total + 0.25).abs() < 1e-14, "{total}");
        assert!((relative_error(&[[3.0, 4.0, 0.0]], &[f])).abs() < 1e-15);
        assert!((relative_error(&[[3.3, 4.4, 0.0]], &[f]) - 0.1).abs() < 1e-14);
    }

    #[test]
    fn missing_particle_is_an_error() {
        let p = ParticleSet {
            dim: 2,
            ids: vec![1],
            positions: vec![[0.0; 3]],
            radii: vec![1.0],
            velocities: vec![],
        };
        let c = ContactSet {
            dim: 2,
            a: vec![Body::Particle(1)],
            b: vec![Body::Particle(9)],
            points: vec![[0.0; 3]],
            normals: vec![[1.0, 0.0, 0.0]],
            tangents: vec![[0.0, 1.0, 0.0]],
            forces: vec![[1.0, 0.0, 0.0]],
        };
        let e = derive(&p, &c, 1.0, [0.0; 3]).err().unwrap();
        assert!(e.contains("particle 9"), "{e}");
    }

    /// The eq. 2.16 noise has the stated mean bias and spread.
    #[test]
    fn noise_statistics() {
        let mut m = Measure {
            p: MeasureParams {
                density: 1.0,
                gravity: [0.0; 3],
                noise: Some(Noise {
                    bias: 0.15,
                    sigma: 0.1,
                }),
            },
            seed: 3,
            s: State::default(),
        };
        let n = 2000;
        let p = ParticleSet {
            dim: 2,
            ids: (0..n).collect(),
            positions: (0..n).map(|i| [i as f64 * 3.0, 0.0, 0.0]).collect(),
            radii: vec![1.0; n as usize],
            velocities: vec![],
        };
        // One contact per particle with a wall: each particle's σ_xx is known before noise.
        let c = ContactSet {
            dim: 2,
            a: (0..n).map(|_| Body::Wall(0)).collect(),
            b: (0..n).map(Body::Particle).collect(),
            points: (0..n).map(|i| [i as f64 * 3.0 - 1.0, 0.0, 0.0]).collect(),
            normals: vec![[1.0, 0.0, 0.0]; n as usize],
            tangents: vec![[0.0, 1.0, 0.0]; n as usize],
            forces: vec![[1.0, 0.0, 0.0]; n as usize],
        };
        let mut inp = Inputs::default();
        inp.set(
            "contacts",
            std::sync::Arc::new(Field::new("N/m", FieldData::Contacts(c))),
        );
        inp.set(
            "particles",
            std::sync::Arc::new(Field::new("m", FieldData::Particles(p))),
        );
        let out = m.couple(&inp, Time::ZERO).unwrap();
        let FieldData::TensorOnParticles(s) =
            &out.iter().find(|(k, _)| k == "stress").unwrap().1.data
        else {
            panic!()
        };
        let clean = -1.0 / std::f64::consts::PI;
        let ratios: Vec<f64> = s.iter().map(|t| t[0] / clean - 1.0).collect();
        let mean = ratios.iter().sum::<f64>() / n as f64;
        let sd = (ratios.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
        // Standard error of the mean: 0.1/sqrt(2000) = 2.2e-3.
        assert!((mean - 0.15).abs() < 0.01, "mean {mean}");
        assert!((sd - 0.1).abs() < 0.01, "sd {sd}");
        // Forces are hidden from the consumer.
        let FieldData::Contacts(g) = &out[0].1.data else {
            panic!()
        };
        assert!(g.forces.iter().all(|f| *f == [0.0; 3]));
    }
}

#[cfg(test)]
mod subset_tests {
    use super::*;

    /// An inference over a subset of the contacts (a local inference) is scored against the
    /// truth of exactly those contacts, matched by their bodies.
    #[test]
    fn subset_inference_is_matched_by_bodies() {
        let truth = vec![[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 3.0]];
        let m = Measure {
            p: MeasureParams {
                density: 1.0,
                gravity: [0.0; 3],
                noise: None,
            },
            seed: 0,
            s: State {
                rng_draws: 0,
                truth: truth.clone(),
                truth_bodies: vec![(0, 1), (1, 2), (-1, 2)],
                error: None,
            },
        };
        let inf = ContactSet {
            dim: 3,
            a: vec![Body::Wall(0), Body::Particle(0)],
            b: vec![Body::Particle(2), Body::Particle(1)],
            points: vec![[0.0; 3]; 2],
            normals: vec![[1.0, 0.0, 0.0]; 2],
            tangents: vec![[0.0, 1.0, 0.0]; 2],
            forces: vec![[0.0, 0.0, 3.3], [1.0, 0.0, 0.0]],
        };
        let t = m.matching_truth(&inf).unwrap();
        assert_eq!(t, vec![truth[2], truth[0]]);
        // ‖(0.3)‖ / ‖(3, 1)‖
        let e = relative_error(&inf.forces, &t);
        assert!((e - 0.3 / 10f64.sqrt()).abs() < 1e-15);
        let stranger = ContactSet {
            a: vec![Body::Particle(5)],
            b: vec![Body::Particle(6)],
            forces: vec![[1.0; 3]],
            ..inf
        };
        assert!(m.matching_truth(&stranger).is_none());
    }
}
