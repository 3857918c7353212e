//! The measurement a GEM inference consumes, and its validation.
//!
//! Everything GEM needs from an experiment (or a synthetic one from DEM) at one instant: the fabric
//! (contact points, normals, tangents), per-particle geometry and average stress, centre-of-mass
//! kinematics, and any boundary forces measured by load cells (Hurley 2016, ch. 2.2.4 and 3.2).
//!
//! # Conventions
//!
//! * Contacts follow the runtime's `ContactSet`: bodies `a` and `b`, the unit normal points from `a`
//!   to `b`, and the unknown force is the force **on `b` from `a`**. Body `a` receives the opposite
//!   force. A cohesionless (repulsive) contact therefore has a non-negative normal component
//!   `f_n = f · n ≥ 0` (this is eq. 2.9, `-e · f ≥ 0`, with `e = -n` the outward normal of `b`).
//! * 2D problems live in the x-y plane; every z component must be zero. Following ch. 3.2.2, a 2D
//!   grain is described per unit thickness: `volume` is the face area, `mass` is the mass per unit
//!   thickness, and inferred forces are forces per unit thickness.
//! * Stresses are Cauchy stresses, compression negative (as in eq. 2.2), row-major 3x3.

use grainflow_runtime::{Body, ContactSet, ParticleSet};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// Tolerance on `|n| = 1`, `|t| = 1` and `n · t = 0`.
pub const UNIT_TOL: f64 = 1e-6;

/// Spatial dimension of a measurement.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Dim {
    Two,
    Three,
}

impl Dim {
    /// Number of spatial components (`d`).
    pub fn d(self) -> usize {
        match self {
            Dim::Two => 2,
            Dim::Three => 3,
        }
    }

    /// Rows per particle in `K_m` (force + moment balance) and in `K_s` (independent stress
    /// components): `d (d + 1) / 2`, as stated below eq. 2.5.
    pub fn rows_per_particle(self) -> usize {
        match self {
            Dim::Two => 3,
            Dim::Three => 6,
        }
    }
}

/// One particle as measured.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParticleMeasurement {
    pub id: u64,
    /// Centre of mass (m).
    pub centre: [f64; 3],
    /// Volume (3D, m³) or face area (2D, m² per unit thickness), `Ω_p` of eq. 2.7 / `V_p` of eq. 3.13.
    pub volume: f64,
    /// Volume-averaged Cauchy stress `σ̄_p` (eq. 2.6), row-major, Pa. Only its symmetric part is used.
    pub stress: [f64; 9],
    /// Mass (kg; kg per unit thickness in 2D). May be zero for a purely static measurement.
    pub mass: f64,
    /// Centre-of-mass acceleration `a_p^cm` (m/s², eq. 3.3).
    pub acceleration: [f64; 3],
    /// Rate of change of angular momentum about the centre of mass (N·m; z only in 2D). This is the
    /// integral term of eq. 3.6 (`∫ ρ x̃ × ã dv`, `I α` for a rigid grain) that the thesis omits;
    /// zero reproduces the thesis exactly.
    #[serde(default)]
    pub angular_momentum_rate: [f64; 3],
}

/// One contact as measured.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContactMeasurement {
    pub a: Body,
    pub b: Body,
    /// Contact point (m).
    pub point: [f64; 3],
    /// Unit normal from `a` to `b`.
    pub normal: [f64; 3],
    /// Unit tangent, orthogonal to the normal. In 3D the second tangent is `s = n × t` (eq. 3.19).
    pub tangent: [f64; 3],
}

/// A measured (load-cell) boundary force: the total force **on wall `wall` from the particles**,
/// of which only the components flagged in `known` are used (eq. 2.17 uses the vertical one).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoundaryForce {
    pub wall: u32,
    pub force: [f64; 3],
    pub known: [bool; 3],
}

/// A full measurement at one instant.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Measurement {
    pub dim: Dim,
    pub particles: Vec<ParticleMeasurement>,
    pub contacts: Vec<ContactMeasurement>,
    #[serde(default)]
    pub boundary_forces: Vec<BoundaryForce>,
    /// Uniform body-force acceleration (gravity), m/s². Momentum balance reads
    /// `Σ f = m (a − g)` (eq. 3.3 with a body force); the thesis examples have `g = 0`.
    #[serde(default)]
    pub gravity: [f64; 3],
}

/// Inconsistent input, found before any matrix is built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InputError {
    #[error("inconsistent fields: {what}")]
    BadField { what: String },
    #[error("the measurement has no contacts")]
    NoContacts,
    #[error("particle id {id} appears twice (entries {first} and {second})")]
    DuplicateParticle {
        id: u64,
        first: usize,
        second: usize,
    },
    #[error("contact {contact} names particle {id}, which is not in the measurement")]
    MissingParticle { contact: usize, id: u64 },
    #[error("contact {contact} joins a body to itself ({body:?})")]
    SelfContact { contact: usize, body: Body },
    #[error("contact {contact} joins two walls; it carries no particle equation")]
    WallWallContact { contact: usize },
    #[error("contact {contact}: normal has length {norm} (must be 1 within {tol})", tol = UNIT_TOL)]
    NonUnitNormal { contact: usize, norm: f64 },
    #[error("contact {contact}: tangent has length {norm} (must be 1 within {tol})", tol = UNIT_TOL)]
    NonUnitTangent { contact: usize, norm: f64 },
    #[error("contact {contact}: tangent is not orthogonal to the normal (n·t = {dot})")]
    TangentNotOrthogonal { contact: usize, dot: f64 },
    #[error("{what} is not finite")]
    NonFinite { what: String },
    #[error("{what} has a z component {value} in a 2D measurement")]
    OutOfPlane { what: String, value: f64 },
    #[error("particle {id}: volume/area {value} must be positive")]
    NonPositiveVolume { id: u64, value: f64 },
    #[error("particle {id}: mass {value} must be non-negative")]
    NegativeMass { id: u64, value: f64 },
    #[error("contact {contact}: wall index {wall} is reserved for local inference (≥ 2^31)")]
    ReservedWall { contact: usize, wall: u32 },
    #[error("boundary force on wall {wall}: no contact touches that wall")]
    UnknownWall { wall: u32 },
}

/// An entry of a measurement, by position: `particles[k]`, `contacts[c]`, `boundary_forces[i]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Item {
    Particle(usize),
    Contact(usize),
    Boundary(usize),
}

/// A measurement that passed validation, with the particle index of each contact end.
#[derive(Clone, Debug)]
pub struct Validated<'a> {
    pub m: &'a Measurement,
    /// Particle index (into `m.particles`) of body `a` of each contact, `None` for a wall.
    pub ia: Vec<Option<usize>>,
    /// Particle index of body `b` of each contact, `None` for a wall.
    pub ib: Vec<Option<usize>>,
    /// Local directions per contact: `[n, t, s]` (`s = n × t`, unused in 2D).
    pub dirs: Vec<[[f64; 3]; 3]>,
}

fn finite3(v: &[f64; 3], what: impl Fn() -> String) -> Result<(), InputError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(InputError::NonFinite { what: what() })
    }
}

fn planar(dim: Dim, v: &[f64; 3], what: impl Fn() -> String) -> Result<(), InputError> {
    if dim == Dim::Two && v[2].abs() > UNIT_TOL {
        Err(InputError::OutOfPlane {
            what: what(),
            value: v[2],
        })
    } else {
        Ok(())
    }
}

/// `a · b` of 3-vectors.
pub fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// `a × b` of 3-vectors.
pub fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `a − b` of 3-vectors.
pub fn sub(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

impl Measurement {
    /// Number of unknowns per contact: a normal and `d − 1` tangential components.
    pub fn unknowns_per_contact(&self) -> usize {
        self.dim.d()
    }

    /// Total number of unknown force components.
    pub fn n_unknowns(&self) -> usize {
        self.contacts.len() * self.dim.d()
    }

    /// Checks the measurement; never panics. See [`InputError`] for what is rejected.
    pub fn validate(&self) -> Result<Validated<'_>, InputError> {
        self.validate_at(&mut None)
    }

    /// [`Measurement::validate`], also telling which entry an error is about (for file readers
    /// that point at a row).
    pub fn validate_located(&self) -> Result<Validated<'_>, (InputError, Option<Item>)> {
        let mut at = None;
        self.validate_at(&mut at).map_err(|e| (e, at))
    }

    fn validate_at(&self, at: &mut Option<Item>) -> Result<Validated<'_>, InputError> {
        if self.contacts.is_empty() {
            return Err(InputError::NoContacts);
        }
        let dim = self.dim;
        finite3(&self.gravity, || "gravity".into())?;
        planar(dim, &self.gravity, || "gravity".into())?;
        let mut index: HashMap<u64, usize> = HashMap::with_capacity(self.particles.len());
        for (k, p) in self.particles.iter().enumerate() {
            *at = Some(Item::Particle(k));
            if let Some(first) = index.insert(p.id, k) {
                return Err(InputError::DuplicateParticle {
                    id: p.id,
                    first,
                    second: k,
                });
            }
            let id = p.id;
            finite3(&p.centre, || format!("particle {id} centre"))?;
            finite3(&p.acceleration, || format!("particle {id} acceleration"))?;
            finite3(&p.angular_momentum_rate, || {
                format!("particle {id} angular momentum rate")
            })?;
            if !p.stress.iter().all(|x| x.is_finite()) {
                return Err(InputError::NonFinite {
                    what: format!("particle {id} stress"),
                });
            }
            if !p.volume.is_finite() {
                return Err(InputError::NonFinite {
                    what: format!("particle {id} volume"),
                });
            }
            if !p.mass.is_finite() {
                return Err(InputError::NonFinite {
                    what: format!("particle {id} mass"),
                });
            }
            if p.volume <= 0.0 {
                return Err(InputError::NonPositiveVolume {
                    id,
                    value: p.volume,
                });
            }
            if p.mass < 0.0 {
                return Err(InputError::NegativeMass { id, value: p.mass });
            }
            planar(dim, &p.centre, || format!("particle {id} centre"))?;
            planar(dim, &p.acceleration, || {
                format!("particle {id} acceleration")
            })?;
        }
        let nc = self.contacts.len();
        let mut ia = Vec::with_capacity(nc);
        let mut ib = Vec::with_capacity(nc);
        let mut dirs = Vec::with_capacity(nc);
        let mut walls_seen = std::collections::HashSet::new();
        for (c, ct) in self.contacts.iter().enumerate() {
            *at = Some(Item::Contact(c));
            finite3(&ct.point, || format!("contact {c} point"))?;
            finite3(&ct.normal, || format!("contact {c} normal"))?;
            finite3(&ct.tangent, || format!("contact {c} tangent"))?;
            planar(dim, &ct.point, || format!("contact {c} point"))?;
            planar(dim, &ct.normal, || format!("contact {c} normal"))?;
            planar(dim, &ct.tangent, || format!("contact {c} tangent"))?;
            if ct.a == ct.b {
                return Err(InputError::SelfContact {
                    contact: c,
                    body: ct.a,
                });
            }
            let lookup = |body: Body| -> Result<Option<usize>, InputError> {
                match body {
                    Body::Wall(_) => Ok(None),
                    Body::Particle(id) => index
                        .get(&id)
                        .copied()
                        .map(Some)
                        .ok_or(InputError::MissingParticle { contact: c, id }),
                }
            };
            let (pa, pb) = (lookup(ct.a)?, lookup(ct.b)?);
            if pa.is_none() && pb.is_none() {
                return Err(InputError::WallWallContact { contact: c });
            }
            for body in [ct.a, ct.b] {
                if let Body::Wall(w) = body {
                    walls_seen.insert(w);
                }
            }
            let nn = dot(&ct.normal, &ct.normal).sqrt();
            if (nn - 1.0).abs() > UNIT_TOL {
                return Err(InputError::NonUnitNormal {
                    contact: c,
                    norm: nn,
                });
            }
            let tn = dot(&ct.tangent, &ct.tangent).sqrt();
            if (tn - 1.0).abs() > UNIT_TOL {
                return Err(InputError::NonUnitTangent {
                    contact: c,
                    norm: tn,
                });
            }
            let nt = dot(&ct.normal, &ct.tangent);
            if nt.abs() > UNIT_TOL {
                return Err(InputError::TangentNotOrthogonal {
                    contact: c,
                    dot: nt,
                });
            }
            ia.push(pa);
            ib.push(pb);
            dirs.push([ct.normal, ct.tangent, cross(&ct.normal, &ct.tangent)]);
        }
        for (i, bf) in self.boundary_forces.iter().enumerate() {
            *at = Some(Item::Boundary(i));
            finite3(&bf.force, || format!("boundary force on wall {}", bf.wall))?;
            if !walls_seen.contains(&bf.wall) {
                return Err(InputError::UnknownWall { wall: bf.wall });
            }
        }
        *at = None;
        Ok(Validated {
            m: self,
            ia,
            ib,
            dirs,
        })
    }
}

/// Walls numbered from here on stand for particles outside a local region ([`Measurement::local`]).
pub const LOCAL_WALL_BASE: u32 = 1 << 31;

impl Measurement {
    /// Local inference (ch. 2.4.3): the particles `ids` with every contact touching them. A contact
    /// with a particle outside the region keeps its unknown force, but the outside particle has no
    /// equations, exactly like a wall: it becomes `Body::Wall(LOCAL_WALL_BASE + k)` (`k` numbers
    /// the outside particles in order of appearance); `grainflow_gem::Friction::per_contact` still gives
    /// such a contact the particle friction coefficient. Returns the local measurement and, for each
    /// of its contacts, the index of the contact in `self`. Boundary forces on walls that no longer
    /// appear are dropped.
    pub fn local(&self, ids: &[u64]) -> Result<(Measurement, Vec<usize>), InputError> {
        let inside: std::collections::HashSet<u64> = ids.iter().copied().collect();
        for &id in ids {
            if !self.particles.iter().any(|p| p.id == id) {
                return Err(InputError::MissingParticle {
                    contact: usize::MAX,
                    id,
                });
            }
        }
        let mut outside: HashMap<u64, u32> = HashMap::new();
        let mut contacts = Vec::new();
        let mut map = Vec::new();
        for (c, ct) in self.contacts.iter().enumerate() {
            let is_in = |b: Body| matches!(b, Body::Particle(id) if inside.contains(&id));
            if !is_in(ct.a) && !is_in(ct.b) {
                continue;
            }
            let mut ct = ct.clone();
            for body in [&mut ct.a, &mut ct.b] {
                match *body {
                    Body::Particle(id) if !inside.contains(&id) => {
                        let k = u32::try_from(outside.len()).unwrap_or(u32::MAX);
                        let w = *outside.entry(id).or_insert(k);
                        let Some(wall) = LOCAL_WALL_BASE.checked_add(w) else {
                            return Err(InputError::BadField {
                                what: "more than 2^31 outside particles in a local region".into(),
                            });
                        };
                        *body = Body::Wall(wall);
                    }
                    Body::Wall(w) if w >= LOCAL_WALL_BASE => {
                        return Err(InputError::ReservedWall {
                            contact: c,
                            wall: w,
                        })
                    }
                    _ => {}
                }
            }
            contacts.push(ct);
            map.push(c);
        }
        let particles = self
            .particles
            .iter()
            .filter(|p| inside.contains(&p.id))
            .cloned()
            .collect();
        let touched = |w: u32| {
            contacts
                .iter()
                .any(|c| c.a == Body::Wall(w) || c.b == Body::Wall(w))
        };
        let boundary_forces = self
            .boundary_forces
            .iter()
            .filter(|b| touched(b.wall))
            .cloned()
            .collect();
        Ok((
            Measurement {
                dim: self.dim,
                particles,
                contacts,
                boundary_forces,
                gravity: self.gravity,
            },
            map,
        ))
    }
}

impl Validated<'_> {
    /// Global force on `b` from `a` of contact `c`, given the local components `f` of all contacts.
    pub fn global_force(&self, f: &[f64], c: usize) -> [f64; 3] {
        let d = self.m.dim.d();
        let mut out = [0.0; 3];
        for k in 0..d {
            let fk = f[c * d + k];
            for (o, u) in out.iter_mut().zip(self.dirs[c][k].iter()) {
                *o += fk * u;
            }
        }
        out
    }

    /// Total force on wall `w` from the particles (the quantity of eq. 2.17).
    pub fn wall_force(&self, f: &[f64], w: u32) -> [f64; 3] {
        let mut out = [0.0; 3];
        for (c, ct) in self.m.contacts.iter().enumerate() {
            let sign = if ct.b == Body::Wall(w) {
                1.0
            } else if ct.a == Body::Wall(w) {
                -1.0
            } else {
                continue;
            };
            let g = self.global_force(f, c);
            for k in 0..3 {
                out[k] += sign * g[k];
            }
        }
        out
    }
}

/// Checks the isotropic elastic constants of [`hooke_stress`]: `E > 0` (Pa, finite) and
/// `−1 < ν < 0.5`; the message names the constant and its range.
pub fn check_elastic_constants(youngs_modulus: f64, poisson_ratio: f64) -> Result<(), String> {
    if !(youngs_modulus.is_finite() && youngs_modulus > 0.0) {
        return Err(format!(
            "youngs_modulus = {youngs_modulus} must be a positive number of Pa"
        ));
    }
    if !(poisson_ratio > -1.0 && poisson_ratio < 0.5) {
        return Err(format!(
            "poisson_ratio = {poisson_ratio} must lie in (-1, 0.5)"
        ));
    }
    Ok(())
}

/// Average stress from a measured average strain by isotropic linear elasticity, for grains whose
/// strain is what the experiment measures (3D X-ray diffraction, ch. 6; the file schema's
/// `/particles/strain` with `youngs_modulus` and `poisson_ratio`). `strain` is the symmetric small
/// strain tensor, row-major.
///
/// - 3D: `σ = λ tr(ε) I + 2G ε`, `λ = Eν / ((1 + ν)(1 − 2ν))`, `G = E / (2(1 + ν))`.
/// - 2D (disks per unit thickness): plane stress in the x–y plane, `σ_αβ = E/(1 − ν²) [(1 − ν)
///   ε_αβ + ν ε_γγ δ_αβ]`, out-of-plane components zero. Decision: thin photoelastic disks are
///   free to expand out of plane, so plane stress, not plane strain.
pub fn hooke_stress(
    dim: Dim,
    youngs_modulus: f64,
    poisson_ratio: f64,
    strain: &[f64; 9],
) -> [f64; 9] {
    let (e, nu) = (youngs_modulus, poisson_ratio);
    let mut s = [0.0; 9];
    match dim {
        Dim::Three => {
            let lambda = e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
            let g = e / (2.0 * (1.0 + nu));
            let tr = strain[0] + strain[4] + strain[8];
            for i in 0..3 {
                for j in 0..3 {
                    s[3 * i + j] =
                        2.0 * g * strain[3 * i + j] + if i == j { lambda * tr } else { 0.0 };
                }
            }
        }
        Dim::Two => {
            let c = e / (1.0 - nu * nu);
            let tr = strain[0] + strain[4];
            for i in 0..2 {
                for j in 0..2 {
                    s[3 * i + j] =
                        c * ((1.0 - nu) * strain[3 * i + j] + if i == j { nu * tr } else { 0.0 });
                }
            }
        }
    }
    s
}

/// Builds a [`Measurement`] from runtime fields. `mass` and `acceleration` default to zero.
/// Per-particle arrays must have one entry per particle of `particles`.
pub fn measurement_from_fields(
    contacts: &ContactSet,
    particles: &ParticleSet,
    volume: &[f64],
    stress: &[[f64; 9]],
    mass: Option<&[f64]>,
    acceleration: Option<&[[f64; 3]]>,
) -> Result<Measurement, InputError> {
    let dim = match contacts.dim {
        2 => Dim::Two,
        3 => Dim::Three,
        d => {
            return Err(InputError::BadField {
                what: format!("contact set has dim {d} (must be 2 or 3)"),
            })
        }
    };
    let np = particles.ids.len();
    let check = |what: &str, n: usize| {
        if n == np {
            Ok(())
        } else {
            Err(InputError::BadField {
                what: format!("{what} has {n} entries for {np} particles"),
            })
        }
    };
    check("particle positions", particles.positions.len())?;
    check("volume", volume.len())?;
    check("stress", stress.len())?;
    if let Some(m) = mass {
        check("mass", m.len())?;
    }
    if let Some(a) = acceleration {
        check("acceleration", a.len())?;
    }
    let nc = contacts.a.len();
    for (what, n) in [
        ("contact b", contacts.b.len()),
        ("contact points", contacts.points.len()),
        ("contact normals", contacts.normals.len()),
        ("contact tangents", contacts.tangents.len()),
    ] {
        if n != nc {
            return Err(InputError::BadField {
                what: format!("{what} has {n} entries for {nc} contacts"),
            });
        }
    }
    let particles = (0..np)
        .map(|i| ParticleMeasurement {
            id: particles.ids[i],
            centre: particles.positions[i],
            volume: volume[i],
            stress: stress[i],
            mass: mass.map_or(0.0, |m| m[i]),
            acceleration: acceleration.map_or([0.0; 3], |a| a[i]),
            angular_momentum_rate: [0.0; 3],
        })
        .collect();
    let contacts = (0..nc)
        .map(|c| ContactMeasurement {
            a: contacts.a[c],
            b: contacts.b[c],
            point: contacts.points[c],
            normal: contacts.normals[c],
            tangent: contacts.tangents[c],
        })
        .collect();
    Ok(Measurement {
        dim,
        particles,
        contacts,
        boundary_forces: Vec::new(),
        gravity: [0.0; 3],
    })
}

#[cfg(test)]
mod hooke_tests {
    use super::*;

    /// Uniaxial stress `s` along x: the strain `(s/E, −ν s/E, −ν s/E)` (3D) or `(s/E, −ν s/E)`
    /// (2D plane stress) gives back exactly `σ_xx = s` and zero elsewhere (to 1e-12 of s).
    #[test]
    fn uniaxial_stress_round_trips() {
        let (e, nu, s) = (2e9, 0.3, -5e6);
        for (dim, eps) in [
            (
                Dim::Three,
                [
                    s / e,
                    0.0,
                    0.0,
                    0.0,
                    -nu * s / e,
                    0.0,
                    0.0,
                    0.0,
                    -nu * s / e,
                ],
            ),
            (
                Dim::Two,
                [s / e, 0.0, 0.0, 0.0, -nu * s / e, 0.0, 0.0, 0.0, 0.0],
            ),
        ] {
            let sig = hooke_stress(dim, e, nu, &eps);
            assert!((sig[0] - s).abs() <= 1e-12 * s.abs(), "{dim:?}: {sig:?}");
            for k in 1..9 {
                assert!(sig[k].abs() <= 1e-12 * s.abs(), "{dim:?}: {sig:?}");
            }
        }
    }
}
