//! Typed field messages exchanged between actors and couplers, with units in their metadata.

use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The type of a field, as declared on a port. Wiring checks that producer and consumer agree.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum FieldKind {
    /// One number (a wall force, a kinetic energy, a position of a single body).
    Scalar,
    /// A fixed-size vector of numbers (a resultant force `[Fx, Fy, Fz]`, a stress tensor).
    Vector,
    /// Positions, radii, ids and (optionally) velocities of a set of particles.
    Particles,
    /// One number per particle.
    ScalarOnParticles,
    /// A 3-vector per particle (2D actors set the third component to zero).
    VectorOnParticles,
    /// A 3x3 tensor per particle, row-major.
    TensorOnParticles,
    /// Contact records: the two bodies, contact point, normal, tangent and force.
    Contacts,
}

impl FieldKind {
    pub fn name(self) -> &'static str {
        match self {
            FieldKind::Scalar => "scalar",
            FieldKind::Vector => "vector",
            FieldKind::Particles => "particles",
            FieldKind::ScalarOnParticles => "scalar field on particles",
            FieldKind::VectorOnParticles => "vector field on particles",
            FieldKind::TensorOnParticles => "tensor field on particles",
            FieldKind::Contacts => "contact set",
        }
    }
}

/// A set of particles. `dim` is 2 or 3; 2D sets keep `z = 0`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct ParticleSet {
    pub dim: u8,
    pub ids: Vec<u64>,
    pub positions: Vec<[f64; 3]>,
    pub radii: Vec<f64>,
    pub velocities: Vec<[f64; 3]>,
}

/// One body of a contact: a particle id or a boundary (wall) index.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Body {
    Particle(u64),
    Wall(u32),
}

impl Body {
    /// Encoding used in output files: particle ids as themselves, walls as `-(index + 1)`.
    pub fn code(self) -> i64 {
        match self {
            Body::Particle(i) => i as i64,
            Body::Wall(w) => -(w as i64) - 1,
        }
    }
}

/// Contact records; every vector has one entry per contact.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct ContactSet {
    pub dim: u8,
    pub a: Vec<Body>,
    pub b: Vec<Body>,
    pub points: Vec<[f64; 3]>,
    /// Unit normals pointing from `a` to `b`.
    pub normals: Vec<[f64; 3]>,
    pub tangents: Vec<[f64; 3]>,
    /// Force on `b` from `a`.
    pub forces: Vec<[f64; 3]>,
}

/// The payload of a field message.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum FieldData {
    Scalar(f64),
    Vector(Vec<f64>),
    Particles(ParticleSet),
    ScalarOnParticles(Vec<f64>),
    VectorOnParticles(Vec<[f64; 3]>),
    TensorOnParticles(Vec<[f64; 9]>),
    Contacts(ContactSet),
}

impl FieldData {
    pub fn kind(&self) -> FieldKind {
        match self {
            FieldData::Scalar(_) => FieldKind::Scalar,
            FieldData::Vector(_) => FieldKind::Vector,
            FieldData::Particles(_) => FieldKind::Particles,
            FieldData::ScalarOnParticles(_) => FieldKind::ScalarOnParticles,
            FieldData::VectorOnParticles(_) => FieldKind::VectorOnParticles,
            FieldData::TensorOnParticles(_) => FieldKind::TensorOnParticles,
            FieldData::Contacts(_) => FieldKind::Contacts,
        }
    }

    /// Whether any number in the payload is NaN or infinite.
    pub fn has_non_finite(&self) -> bool {
        let bad3 = |v: &[[f64; 3]]| v.iter().flatten().any(|x| !x.is_finite());
        match self {
            FieldData::Scalar(x) => !x.is_finite(),
            FieldData::Vector(v) | FieldData::ScalarOnParticles(v) => {
                v.iter().any(|x| !x.is_finite())
            }
            FieldData::Particles(p) => {
                bad3(&p.positions) || bad3(&p.velocities) || p.radii.iter().any(|x| !x.is_finite())
            }
            FieldData::VectorOnParticles(v) => bad3(v),
            FieldData::TensorOnParticles(v) => v.iter().flatten().any(|x| !x.is_finite()),
            FieldData::Contacts(c) => bad3(&c.points) || bad3(&c.normals) || bad3(&c.forces),
        }
    }
}

/// A field message: payload plus its SI unit (e.g. `"m"`, `"N"`, `"Pa"`, `"1"` for dimensionless).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Field {
    pub unit: String,
    pub data: FieldData,
}

impl Field {
    pub fn new(unit: &str, data: FieldData) -> Field {
        Field {
            unit: unit.to_string(),
            data,
        }
    }

    pub fn scalar(unit: &str, x: f64) -> Field {
        Field::new(unit, FieldData::Scalar(x))
    }

    pub fn kind(&self) -> FieldKind {
        self.data.kind()
    }

    /// The value of a scalar field, or `None` for other kinds.
    pub fn as_scalar(&self) -> Option<f64> {
        match self.data {
            FieldData::Scalar(x) => Some(x),
            _ => None,
        }
    }
}

/// Fields are shared between the producer, the consumers and the writer without copying.
pub type SharedField = Arc<Field>;
