//! `measure`: turns a contact-resolving actor's records (DEM) into the measurement a force-inference
//! actor (GEM) consumes, the way an experiment would see it, and keeps the truth to score the
//! inference (thesis ch. 2.4, 3.3).
//!
//! From the contact set and the particles it derives, per particle,
//! - the average stress by eq. 2.7, `σ̄_p = (1/Ω_p) Σ_α sym(f^α ⊗ x^α)`, with `f^α` the force *on*
//!   the particle and `x^α` the contact point relative to its centre (compression negative, as
//!   in eq. 2.1); Ω_p is the particle's area per unit thickness in 2D (ch. 3.2.2) or its volume;
//! - the mass `ρ Ω_p` (per unit thickness in 2D);
//! - the centre-of-mass acceleration, exact: `(Σ_α f^α + m g) / m` from the same forces, or, as
//!   in the experiments of ch. 3.3.2, by twice differentiating the centre positions with a
//!   low-pass filter ([`FdFilter`]; the measurement is then handed out a few frames late);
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
    FieldKind, Inputs, ParamDoc, ParticleSet, PortSpec, Ports, Registry, Seg, Time,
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
    /// How the centre-of-mass accelerations are measured.
    #[serde(default)]
    pub acceleration: AccelerationSource,
    /// Also write every handed-out measurement to files in GEM's documented schema.
    #[serde(default)]
    pub export: Option<Export>,
    /// Track one particle in the truth (the intruder, ch. 3.4): `truth_tracked_force` and
    /// `truth_max_force_profile`, the DEM counterparts of the `gem` actor's `track` outputs.
    #[serde(default)]
    pub track: Option<grainflow_measurement::analysis::Track>,
}

/// `export: {dir: frames, format: hdf5}`: every measurement handed out is written as
/// `dir/frame_NNNNNN.h5` ([`grainflow_measurement::h5`], with the true forces in `/contacts/force` and
/// the frame time) or, for `format: csv`, as `dir/frame_NNNNNN/{particles,contacts}.csv`
/// ([`grainflow_measurement::csv`]); `NNNNNN` counts the handed-out frames from 0. `dir` is relative
/// to the scene file. Boundary forces are not part of a DEM frame's measurement and are not
/// written.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Export {
    pub dir: std::path::PathBuf,
    #[serde(default)]
    pub format: ExportFormat,
}

/// File format of [`Export`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExportFormat {
    #[default]
    Hdf5,
    Csv,
}

/// Where the measured accelerations come from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum AccelerationSource {
    /// `(Σ_α f^α + m g) / m` from the true contact forces of the frame.
    #[default]
    Exact,
    /// Twice differentiated centre positions with a low-pass filter, as in the experiments of
    /// ch. 3.3.2 (see [`FdFilter`]).
    FiniteDifference(FdFilter),
}

/// The finite-difference accelerations of ch. 3.3.2: a linear-phase FIR low-pass filter with a
/// Hamming window (Matlab's `fir1(order, cutoff)`, the filter the thesis names) applied to the
/// centroid series, the central second difference `(x_{k+1} − 2 x_k + x_{k−1}) / Δt²`, and the
/// same filter applied to the acceleration series. Taps
/// `h_k = w_k sin(π c (k − M)) / (π (k − M))` (`h_M = c`), `w_k = 0.54 − 0.46 cos(2π k / order)`,
/// `k = 0..order`, `M = order / 2`, scaled to unit DC gain; `order = 0` is no filter.
///
/// Decision: the thesis filters offline (the whole movie is known). Here the filter is applied
/// centred (zero phase) on the frames already seen, so the coupler hands out each measurement
/// `order + 1` frames late — its contacts, stresses, truth and the acceleration centred on it all
/// belong to the same earlier frame — and hands out nothing during the first `order + 1` frames.
/// Frames must be equally spaced in time (`schedule.window: fixed`). The combined response to
/// `x = sin(ω t)` is `−(4/Δt²) sin²(ωΔt/2) H(ω)² sin(ω t)` with `H(ω) = Σ h_k cos(ω (k − M) Δt)`.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FdFilter {
    /// Filter order (even, number of taps − 1; 0: no filter).
    #[serde(default)]
    pub order: usize,
    /// Normalised cutoff frequency, a fraction of the Nyquist frequency `1 / (2 Δt)`, in (0, 1].
    #[serde(default = "default_cutoff")]
    pub cutoff: f64,
    /// Standard deviation (m) of a Gaussian error added to every centre coordinate before the
    /// differences (an experiment's centroid error; seeded). Only the differentiated positions
    /// get it; the handed-out centres stay exact. Default 0.
    #[serde(default)]
    pub position_noise: f64,
}

fn default_cutoff() -> f64 {
    1.0
}

impl FdFilter {
    /// The FIR taps `h` (length `order + 1`, unit sum).
    pub fn taps(&self) -> Vec<f64> {
        let n = self.order;
        if n == 0 {
            return vec![1.0];
        }
        let m = (n / 2) as f64;
        let pi = std::f64::consts::PI;
        let mut h: Vec<f64> = (0..=n)
            .map(|k| {
                let x = k as f64 - m;
                let sinc = if x == 0.0 {
                    self.cutoff
                } else {
                    (pi * self.cutoff * x).sin() / (pi * x)
                };
                let w = 0.54 - 0.46 * (2.0 * pi * k as f64 / n as f64).cos();
                sinc * w
            })
            .collect();
        let sum: f64 = h.iter().sum();
        h.iter_mut().for_each(|x| *x /= sum);
        h
    }

    /// Frames between a frame and the hand-out of its measurement: `order + 1`.
    pub fn delay(&self) -> usize {
        self.order + 1
    }

    /// The combined kernel `g = h * [1, −2, 1] * h` (length `2 order + 3`, centred on the delayed
    /// frame): the acceleration of that frame is `Σ_k g_k x_k / Δt²` over the last `2 order + 3`
    /// frames, oldest first.
    pub fn kernel(&self) -> Vec<f64> {
        let h = self.taps();
        let conv = |a: &[f64], b: &[f64]| {
            let mut out = vec![0.0; a.len() + b.len() - 1];
            for (i, x) in a.iter().enumerate() {
                for (j, y) in b.iter().enumerate() {
                    out[i + j] += x * y;
                }
            }
            out
        };
        conv(&conv(&h, &[1.0, -2.0, 1.0]), &h)
    }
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
    ParamDoc {
        name: "track",
        unit: "",
        default: "none",
        doc: "{particle: id, bins: 20, max_distance: m}: true total force on that particle and running max |F| by distance (as gem's track)",
    },
    ParamDoc {
        name: "export",
        unit: "",
        default: "none",
        doc: "{dir: frames, format: hdf5 | csv}: write every handed-out measurement in GEM's file schema",
    },
    ParamDoc {
        name: "acceleration",
        unit: "",
        default: "exact",
        doc: "exact, or {finite_difference: {order: 2k, cutoff: (0, 1], position_noise: m}}: FIR-Hamming filtered second differences of positions (ch. 3.3.2), measurement handed out order+1 frames late",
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
                "mass",
                FieldKind::ScalarOnParticles,
                "",
                "particle masses: kg, or kg/m per unit thickness in 2D; instead of density × volume",
            )
            .optional(),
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
                "centre-of-mass accelerations: exact, or filtered finite differences of positions",
            ),
            PortSpec::new(
                "angular_momentum_rate",
                FieldKind::VectorOnParticles,
                "N m",
                "Σ x × f about each centre (exact; zero with finite differences): the eq. 3.6 term",
            ),
            PortSpec::new(
                "truth_tracked_force",
                FieldKind::Vector,
                "N",
                "true total contact force on the `track` particle (empty without track)",
            ),
            PortSpec::new(
                "truth_max_force_profile",
                FieldKind::Vector,
                "N",
                "running max of true |F| per distance bin from the `track` particle",
            ),
            PortSpec::new(
                "truth_tension",
                FieldKind::Scalar,
                "1",
                "largest attractive true normal force of the frame handed out, over the largest |f| (0 when every contact is cohesionless, as GEM assumes)",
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
    /// Measurements handed out so far (numbers the exported files).
    handed_out: u64,
    track: grainflow_measurement::analysis::TrackState,
    /// Finite-difference accelerations: the last frames seen (oldest first), at most
    /// `2 order + 3`.
    frames: Vec<Frame>,
}

/// One measured frame, kept until its finite-difference acceleration can be formed.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
struct Frame {
    time: f64,
    particles: ParticleSet,
    contacts: ContactSet,
    volume: Vec<f64>,
    mass: Vec<f64>,
    stress: Vec<[f64; 9]>,
    /// The centres the finite differences use (with `position_noise`).
    fd_positions: Vec<[f64; 3]>,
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
    /// `Σ_α x^α × f^α` about the centre (N·m; z only in 2D): the rate of change of angular
    /// momentum (`I α` of a rigid grain) that balances the contact moments, the integral term
    /// of eq. 3.6 the thesis neglects.
    pub angular_momentum_rate: Vec<[f64; 3]>,
}

/// Eq. 2.7 stresses, masses and exact accelerations of every particle of `p` from the contacts `c`.
pub fn derive(
    p: &ParticleSet,
    c: &ContactSet,
    density: f64,
    masses: Option<&[f64]>,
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
    let mut torque = vec![[0.0f64; 3]; n];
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
        let m = [
            x[1] * f[2] - x[2] * f[1],
            x[2] * f[0] - x[0] * f[2],
            x[0] * f[1] - x[1] * f[0],
        ];
        for a in 0..3 {
            torque[i][a] += m[a];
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
    let mass: Vec<f64> = match masses {
        Some(m) if m.len() == n => {
            if let Some(k) = m.iter().position(|x| !(x.is_finite() && *x > 0.0)) {
                return Err(format!(
                    "input `mass`: particle {} has mass {} (must be positive)",
                    p.ids[k], m[k]
                ));
            }
            m.to_vec()
        }
        Some(m) => {
            return Err(format!(
                "input `mass` has {} entries for {n} particles",
                m.len()
            ))
        }
        None => volume.iter().map(|v| density * v).collect(),
    };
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
        angular_momentum_rate: torque,
    })
}

/// `max(0, −min_α f^α · n^α) / max_α |f^α|`: how attractive the most attractive true contact
/// force is. A damped DEM contact law that is not clamped at zero (ours, and the thesis' ch. 4.3.1
/// law) is briefly attractive just before separation; GEM's `f_n ≥ 0` (eq. 2.9) then excludes
/// the truth and the inference cannot recover it exactly, so scores of such frames are not
/// noiseless-accuracy references.
pub fn truth_tension(c: &ContactSet) -> f64 {
    let mut fmax = 0.0f64;
    let mut tension = 0.0f64;
    for (f, n) in c.forces.iter().zip(&c.normals) {
        fmax = fmax.max((f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt());
        tension = tension.max(-(f[0] * n[0] + f[1] * n[1] + f[2] * n[2]));
    }
    if fmax > 0.0 {
        tension / fmax
    } else {
        0.0
    }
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

/// Accelerations of the particles of the centre frame of `frames` (equally spaced, oldest
/// first, as many as `kernel` has taps) by the kernel of [`FdFilter::kernel`].
fn fd_accelerations(frames: &[Frame], kernel: &[f64]) -> Result<Vec<[f64; 3]>, String> {
    let n = frames.len();
    let dt = (frames[n - 1].time - frames[0].time) / (n - 1) as f64;
    for w in frames.windows(2) {
        let step = w[1].time - w[0].time;
        if dt.is_nan() || dt <= 0.0 || (step - dt).abs() > 1e-9 * dt {
            return Err(format!(
                "acceleration: finite_difference needs equally spaced frames; got steps {step} s and {dt} s on average (set `schedule.window: fixed`)"
            ));
        }
    }
    let centre = &frames[n / 2].particles;
    let index: Vec<HashMap<u64, usize>> = frames
        .iter()
        .map(|f| {
            f.particles
                .ids
                .iter()
                .enumerate()
                .map(|(i, id)| (*id, i))
                .collect()
        })
        .collect();
    centre
        .ids
        .iter()
        .map(|id| {
            let mut a = [0.0; 3];
            for ((f, ix), g) in frames.iter().zip(&index).zip(kernel) {
                let &i = ix.get(id).ok_or_else(|| {
                    format!(
                        "acceleration: finite_difference: particle {id} is missing from the frame at t = {} s",
                        f.time
                    )
                })?;
                for (ak, xk) in a.iter_mut().zip(&f.fd_positions[i]) {
                    *ak += g * xk;
                }
            }
            Ok(a.map(|x| x / (dt * dt)))
        })
        .collect()
}

impl Measure {
    /// Writes the frame about to be handed out (see [`Export`]).
    fn export(
        &self,
        ex: &Export,
        frame: &Frame,
        acc: &[[f64; 3]],
        lrate: &[[f64; 3]],
    ) -> Result<(), String> {
        let mut m = grainflow_measurement::measurement_from_fields(
            &frame.contacts,
            &frame.particles,
            &frame.volume,
            &frame.stress,
            Some(&frame.mass),
            Some(acc),
        )
        .map_err(|e| e.to_string())?;
        m.gravity = self.p.gravity;
        for (p, l) in m.particles.iter_mut().zip(lrate) {
            p.angular_momentum_rate = *l;
        }
        let name = format!("frame_{:06}", self.s.handed_out);
        match ex.format {
            ExportFormat::Hdf5 => {
                let f = grainflow_measurement::h5::Frame {
                    measurement: m,
                    truth: Some(frame.contacts.forces.clone()),
                    time: Some(frame.time),
                };
                grainflow_measurement::h5::write_h5(&f, &ex.dir.join(format!("{name}.h5")))
                    .map_err(|e| e.to_string())
            }
            ExportFormat::Csv => {
                let d = ex.dir.join(name);
                std::fs::create_dir_all(&d).map_err(|e| format!("{}: {e}", d.display()))?;
                grainflow_measurement::csv::write_csv(
                    &m,
                    &d.join("particles.csv"),
                    &d.join("contacts.csv"),
                    None,
                )
                .map_err(|e| format!("{}: {e}", d.display()))
            }
        }
    }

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

    fn couple(&mut self, inputs: &Inputs, now: Time) -> Result<Vec<(String, Field)>, ActorError> {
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
        let masses = match inputs.get("mass").map(|f| &f.data) {
            Some(FieldData::ScalarOnParticles(m)) => Some(m.as_slice()),
            _ => None,
        };
        let mut d =
            derive(p, c, self.p.density, masses, self.p.gravity).map_err(ActorError::Fatal)?;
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
        let mut fd_positions = Vec::new();
        if let AccelerationSource::FiniteDifference(f) = self.p.acceleration {
            fd_positions = p.positions.clone();
            if f.position_noise > 0.0 {
                let mut rng = Rng::new(self.seed, 0x6364_6670 ^ self.s.rng_draws);
                self.s.rng_draws += 1;
                let d = usize::from(p.dim).min(3);
                for x in &mut fd_positions {
                    for xk in x.iter_mut().take(d) {
                        *xk += f.position_noise * rng.normal();
                    }
                }
            }
        }
        let frame = Frame {
            time: now.secs(),
            particles: p.clone(),
            contacts: c.clone(),
            volume: d.volume,
            mass: d.mass,
            stress: d.stress,
            fd_positions,
        };
        let error = (
            "error".to_string(),
            Field::scalar("1", self.s.error.unwrap_or(1.0)),
        );
        let (frame, acceleration, lrate) = match self.p.acceleration {
            AccelerationSource::Exact => (frame, d.acceleration, d.angular_momentum_rate),
            AccelerationSource::FiniteDifference(filter) => {
                let frames = &mut self.s.frames;
                if frames.last().is_some_and(|f| f.time == frame.time) {
                    frames.pop(); // the same instant again (a retried window): replace it
                }
                frames.push(frame);
                let kernel = filter.kernel();
                if frames.len() > kernel.len() {
                    frames.remove(0);
                }
                if frames.len() < kernel.len() {
                    // Not enough history yet: no measurement, only the scalars.
                    let bins = self.p.track.as_ref().map_or(0, |t| t.bins);
                    let tracked = if self.p.track.is_some() { 3 } else { 0 };
                    let unit = if p.dim == 2 { "N/m" } else { "N" };
                    return Ok(vec![
                        error,
                        ("truth_tension".into(), Field::scalar("1", 0.0)),
                        (
                            "truth_tracked_force".into(),
                            Field::new(unit, FieldData::Vector(vec![0.0; tracked])),
                        ),
                        (
                            "truth_max_force_profile".into(),
                            Field::new(unit, FieldData::Vector(vec![0.0; bins])),
                        ),
                    ]);
                }
                let acc = fd_accelerations(frames, &kernel).map_err(ActorError::Fatal)?;
                // Centre positions carry no orientation: the angular-momentum rate is not
                // measured and is zero, as the thesis neglects it (ch. 3.3.3).
                let zeros = vec![[0.0; 3]; acc.len()];
                (frames[filter.delay()].clone(), acc, zeros)
            }
        };
        let (p, c) = (&frame.particles, &frame.contacts);
        if let Some(ex) = &self.p.export {
            self.export(ex, &frame, &acceleration, &lrate)
                .map_err(|e| ActorError::Fatal(format!("measure: export: {e}")))?;
        }
        self.s.handed_out += 1;
        if let Some(t) = &self.p.track {
            let bodies: Vec<_> = c.a.iter().copied().zip(c.b.iter().copied()).collect();
            let centre = p
                .ids
                .iter()
                .position(|id| *id == t.particle)
                .map(|i| p.positions[i]);
            t.update(&mut self.s.track, &bodies, &c.points, &c.forces, centre);
        }
        let tracked = if self.p.track.is_some() {
            self.s.track.force.to_vec()
        } else {
            Vec::new()
        };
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
                Field::new(vol_unit, FieldData::ScalarOnParticles(frame.volume)),
            ),
            (
                "stress".into(),
                Field::new("Pa", FieldData::TensorOnParticles(frame.stress)),
            ),
            (
                "mass".into(),
                Field::new(mass_unit, FieldData::ScalarOnParticles(frame.mass)),
            ),
            (
                "acceleration".into(),
                Field::new("m/s^2", FieldData::VectorOnParticles(acceleration)),
            ),
            ("truth_tension".into(), Field::scalar("1", truth_tension(c))),
            (
                "truth_tracked_force".into(),
                Field::new(unit_force, FieldData::Vector(tracked)),
            ),
            (
                "truth_max_force_profile".into(),
                Field::new(
                    unit_force,
                    FieldData::Vector(self.s.track.max_profile.clone()),
                ),
            ),
            (
                "angular_momentum_rate".into(),
                Field::new(
                    if p.dim == 2 { "N" } else { "N m" },
                    FieldData::VectorOnParticles(lrate),
                ),
            ),
            error,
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
    if let AccelerationSource::FiniteDifference(f) = p.acceleration {
        let err = |key: &'static str, msg: String| {
            Err(ctx.error_at(
                &[
                    Seg::K("acceleration"),
                    Seg::K("finite_difference"),
                    Seg::K(key),
                ],
                msg,
            ))
        };
        if f.order % 2 != 0 {
            return err(
                "order",
                format!(
                    "the filter order must be even (a linear-phase FIR with a centre tap); got {}",
                    f.order
                ),
            );
        }
        if !(f.position_noise.is_finite() && f.position_noise >= 0.0) {
            return err(
                "position_noise",
                format!("a standard deviation in m, ≥ 0; got {}", f.position_noise),
            );
        }
        if !(f.cutoff > 0.0 && f.cutoff <= 1.0) {
            return err(
                "cutoff",
                format!(
                    "the cutoff is a fraction of the Nyquist frequency in (0, 1]; got {}",
                    f.cutoff
                ),
            );
        }
    }
    if let Some(t) = &p.track {
        t.check()
            .map_err(|(f, m)| ctx.error_at(&[Seg::K("track"), Seg::K(f)], m))?;
    }
    let mut p = p;
    if let Some(ex) = &mut p.export {
        ex.dir = ctx.base_dir.join(&ex.dir);
        std::fs::create_dir_all(&ex.dir).map_err(|e| {
            ctx.error_at(
                &[Seg::K("export"), Seg::K("dir")],
                format!("cannot create {}: {e}", ex.dir.display()),
            )
        })?;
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
        let d = derive(&p, &c, 2500.0, None, [0.0, -9.81, 0.0]).unwrap();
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
        let d = derive(&p, &c, 1000.0, None, [0.0; 3]).unwrap();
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
        let e = derive(&p, &c, 1.0, None, [0.0; 3]).err().unwrap();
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
                acceleration: AccelerationSource::Exact,
                export: None,
                track: None,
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
                acceleration: AccelerationSource::Exact,
                export: None,
                track: None,
            },
            seed: 0,
            s: State {
                rng_draws: 0,
                truth: truth.clone(),
                truth_bodies: vec![(0, 1), (1, 2), (-1, 2)],
                error: None,
                handed_out: 0,
                track: Default::default(),
                frames: Vec::new(),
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

#[cfg(test)]
mod fd_tests {
    use super::*;

    fn coupler(order: usize, cutoff: f64) -> Measure {
        Measure {
            p: MeasureParams {
                density: 1000.0,
                gravity: [0.0; 3],
                noise: None,
                acceleration: AccelerationSource::FiniteDifference(FdFilter {
                    order,
                    cutoff,
                    position_noise: 0.0,
                }),
                export: None,
                track: None,
            },
            seed: 0,
            s: State::default(),
        }
    }

    /// Feeds one particle (no contacts) on the trajectory `x(t)` sampled every `dt`; returns the
    /// handed-out (time of the measured frame, x acceleration) pairs.
    fn run(m: &mut Measure, dt: f64, frames: usize, x: &dyn Fn(f64) -> f64) -> Vec<(f64, f64)> {
        let mut out = Vec::new();
        let mut times = Vec::new();
        for k in 0..frames {
            let t = k as f64 * dt;
            times.push(t);
            let p = ParticleSet {
                dim: 2,
                ids: vec![4],
                positions: vec![[x(t), 0.5, 0.0]],
                radii: vec![0.01],
                velocities: vec![],
            };
            let c = ContactSet {
                dim: 2,
                ..ContactSet::default()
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
            let fields = m.couple(&inp, Time::from_secs(t)).unwrap();
            if let Some((_, f)) = fields.iter().find(|(n, _)| n == "acceleration") {
                let FieldData::VectorOnParticles(a) = &f.data else {
                    panic!("acceleration kind")
                };
                let delay = match m.p.acceleration {
                    AccelerationSource::FiniteDifference(f) => f.delay(),
                    AccelerationSource::Exact => 0,
                };
                out.push((times[k - delay], a[0][0]));
            } else {
                assert_eq!(fields.len(), 4, "only the scalars during the warm-up");
            }
        }
        out
    }

    /// Filter taps: the closed form `h = w · sinc / Σ` evaluated by hand for order 2, cutoff 0.5
    /// (Hamming `w = [0.08, 1, 0.08]`, `sinc = [1/π, 0.5, 1/π]`); unit DC gain and symmetry for
    /// order 16.
    #[test]
    fn taps_are_fir1_hamming() {
        let h = FdFilter {
            order: 2,
            cutoff: 0.5,
            position_noise: 0.0,
        }
        .taps();
        let pi = std::f64::consts::PI;
        let raw = [0.08 / pi, 0.5, 0.08 / pi];
        let sum: f64 = raw.iter().sum();
        for (a, b) in h.iter().zip(raw) {
            assert!((a - b / sum).abs() < 1e-15, "{a} vs {}", b / sum);
        }
        let h = FdFilter {
            order: 16,
            cutoff: 0.2,
            position_noise: 0.0,
        }
        .taps();
        assert!((h.iter().sum::<f64>() - 1.0).abs() < 1e-14);
        for k in 0..h.len() {
            assert!((h[k] - h[h.len() - 1 - k]).abs() < 1e-16);
        }
    }

    /// A uniformly accelerated particle, `x = x0 + v t + a t²/2`: the second difference is exact
    /// for quadratics and a symmetric unit-gain filter only adds a constant to a quadratic, so
    /// every setting returns `a` to round-off (1e-9 relative), `order + 1` frames late.
    #[test]
    fn quadratic_trajectory_is_exact() {
        let (x0, v, acc) = (0.1, 0.3, -9.81);
        let dt = 1e-3;
        for (order, cutoff) in [(0, 1.0), (4, 0.5), (16, 0.1)] {
            let mut m = coupler(order, cutoff);
            let got = run(&mut m, dt, 60, &|t| x0 + v * t + 0.5 * acc * t * t);
            assert_eq!(
                got.len(),
                60 - 2 * order - 2,
                "warm-up of 2·order + 2 frames"
            );
            for (_, a) in got {
                assert!((a - acc).abs() <= 1e-9 * acc.abs(), "order {order}: {a}");
            }
        }
    }

    /// A harmonic trajectory `x = A sin(ω t)`: the handed-out acceleration of the frame at `t`
    /// is the closed-form response `−A (4/Δt²) sin²(ωΔt/2) H(ω)² sin(ω t)` (1e-9 relative to
    /// `Aω²`), which tends to the true `−Aω² sin(ω t)` as `ωΔt → 0` below the cutoff: at 50 samples
    /// per period and cutoff 0.2 the error against the truth is under 2 %, while a component at
    /// 2.5 samples per period (above the cutoff) is attenuated more than 100 times.
    #[test]
    fn harmonic_trajectory_matches_the_transfer_function() {
        let amp = 2e-3;
        let dt = 1e-3;
        let filter = FdFilter {
            order: 20,
            cutoff: 0.2,
            position_noise: 0.0,
        };
        let h = filter.taps();
        let mid = filter.order as f64 / 2.0;
        let gain = |w: f64| {
            h.iter()
                .enumerate()
                .map(|(k, hk)| hk * (w * (k as f64 - mid) * dt).cos())
                .sum::<f64>()
        };
        let response = |w: f64| 4.0 / (dt * dt) * (w * dt / 2.0).sin().powi(2) * gain(w).powi(2);
        let pi = std::f64::consts::PI;
        for samples_per_period in [50.0, 2.5] {
            let w = 2.0 * pi / (samples_per_period * dt);
            let mut m = coupler(filter.order, filter.cutoff);
            let got = run(&mut m, dt, 120, &|t| amp * (w * t).sin());
            assert!(!got.is_empty());
            let scale = amp * w * w;
            let mut worst_truth = 0.0f64;
            for (t, a) in &got {
                let expect = -amp * response(w) * (w * t).sin();
                assert!((a - expect).abs() <= 1e-9 * scale, "{a} vs {expect}");
                worst_truth = worst_truth.max((a + scale * (w * t).sin()).abs() / scale);
            }
            println!(
                "{samples_per_period} samples/period: {} values, error vs truth {worst_truth:.3e}, gain {:.3e}",
                got.len(),
                response(w) / (w * w)
            );
            if samples_per_period == 50.0 {
                assert!(worst_truth < 0.02, "error vs truth {worst_truth}");
            } else {
                assert!(
                    response(w) / (w * w) < 1e-2,
                    "stop-band {}",
                    response(w) / (w * w)
                );
            }
        }
    }

    /// Centroid noise `σ` on a particle at rest: the finite-difference accelerations have the
    /// standard deviation `σ ‖g‖₂ / Δt²` of the combined kernel `g` (within 10 % over 2,000
    /// frames), and the low-pass filter lowers it (order 8, cutoff 0.25 against no filter).
    #[test]
    fn position_noise_propagates_through_the_kernel() {
        let (sigma, dt) = (1e-6, 1e-3);
        let mut sds = Vec::new();
        for (order, cutoff) in [(0usize, 1.0f64), (8, 0.25)] {
            let filter = FdFilter {
                order,
                cutoff,
                position_noise: sigma,
            };
            let mut m = coupler(order, cutoff);
            m.p.acceleration = AccelerationSource::FiniteDifference(filter);
            let got = run(&mut m, dt, 2000, &|_| 0.25);
            let a: Vec<f64> = got.iter().map(|g| g.1).collect();
            let mean = a.iter().sum::<f64>() / a.len() as f64;
            let sd = (a.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / a.len() as f64).sqrt();
            let g2: f64 = filter.kernel().iter().map(|g| g * g).sum();
            let expect = sigma * g2.sqrt() / (dt * dt);
            println!("order {order}: sd {sd:.4} m/s², expected {expect:.4}");
            assert!((sd / expect - 1.0).abs() < 0.1, "{sd} vs {expect}");
            sds.push(sd);
        }
        assert!(sds[1] < 0.2 * sds[0], "{sds:?}");
    }

    /// Unequal frame spacing is an error naming the setting.
    #[test]
    fn unequal_spacing_is_an_error() {
        let mut m = coupler(0, 1.0);
        let mut last = Ok(vec![]);
        for t in [0.0, 1e-3, 3e-3] {
            let p = ParticleSet {
                dim: 2,
                ids: vec![1],
                positions: vec![[t, 0.0, 0.0]],
                radii: vec![0.01],
                velocities: vec![],
            };
            let mut inp = Inputs::default();
            inp.set(
                "contacts",
                std::sync::Arc::new(Field::new(
                    "N/m",
                    FieldData::Contacts(ContactSet {
                        dim: 2,
                        ..ContactSet::default()
                    }),
                )),
            );
            inp.set(
                "particles",
                std::sync::Arc::new(Field::new("m", FieldData::Particles(p))),
            );
            last = m.couple(&inp, Time::from_secs(t));
        }
        let e = last.expect_err("an error").to_string();
        assert!(e.contains("window: fixed"), "{e}");
    }
}
