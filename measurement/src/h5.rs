//! The HDF5 form of the measurement schema (the CSV form is [`crate::csv`]): one file per
//! instant, the same quantities and conventions ([`crate::input`]), read with errors that name
//! the file, the dataset and the row.
//!
//! # Schema (SI units)
//!
//! ```text
//! /                                attrs: schema = "grainflow-gem-measurement" (string),
//!                                         version = 1, dim = 2 | 3 (integers);
//!                                         optional: time (s), gravity [3] (m/s²)
//! /particles/id          [N]      integer, ≥ 0, unique
//! /particles/centre      [N, 3]   centre of mass (m)
//! /particles/volume      [N]      volume (m³; 2D: face area, m² per unit thickness)
//! /particles/stress      [N, 9]   average Cauchy stress σ̄, row-major (Pa, compression negative)
//!                                 — or, instead, when the experiment measures strain:
//! /particles/strain      [N, 9]   average small strain ε̄, row-major, with the root attributes
//!                                 youngs_modulus (Pa, > 0) and poisson_ratio (in (−1, 0.5));
//!                                 σ̄ follows by isotropic elasticity ([`crate::input::hooke_stress`]:
//!                                 3D Hooke, 2D plane stress)
//! /particles/mass        [N]      optional (default 0): kg (2D: per unit thickness)
//! /particles/acceleration [N, 3]  optional (default 0): centre-of-mass acceleration (m/s²)
//! /particles/angular_momentum_rate [N, 3]  optional (default 0): N·m
//! /contacts/a, /contacts/b [M]    integer body codes: particle id ≥ 0, wall w as −(w + 1)
//! /contacts/point        [M, 3]   contact point (m)
//! /contacts/normal       [M, 3]   unit normal from a to b
//! /contacts/tangent      [M, 3]   unit tangent, orthogonal to the normal
//! /contacts/force        [M, 3]   optional: the true force on b from a (synthetic data, for
//!                                 scoring only; never read by the inference)
//! /boundary/wall         [K]      optional group: wall index (≥ 0)
//! /boundary/force        [K, 3]   total force on the wall from the particles (N)
//! /boundary/known        [K, 3]   0/1: which components are known (eq. 2.17)
//! ```
//!
//! 2D files keep `z = 0` and 3-component vectors, so one reader serves both.

use crate::input::{
    hooke_stress, BoundaryForce, ContactMeasurement, Dim, Item, Measurement, ParticleMeasurement,
};
use grainflow_runtime::Body;
use hdf5::types::VarLenUnicode;
use std::path::Path;

/// Value of the root `schema` attribute.
pub const SCHEMA: &str = "grainflow-gem-measurement";
/// Value of the root `version` attribute.
pub const VERSION: i64 = 1;

/// An HDF5 schema problem: the file, where in it (a dataset and row, or the root), what.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{path}: {at}: {msg}")]
pub struct H5Error {
    pub path: String,
    pub at: String,
    pub msg: String,
}

fn err(path: &Path, at: impl Into<String>, msg: impl Into<String>) -> H5Error {
    H5Error {
        path: path.display().to_string(),
        at: at.into(),
        msg: msg.into(),
    }
}

/// A measurement with, optionally, the true contact forces and the time of the frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub measurement: Measurement,
    /// Force on `b` from `a` per contact (global frame), when the file has `/contacts/force`.
    pub truth: Option<Vec<[f64; 3]>>,
    pub time: Option<f64>,
}

fn flat3(v: &[[f64; 3]]) -> Vec<f64> {
    v.iter().flatten().copied().collect()
}

fn write_1d<T: hdf5::H5Type>(g: &hdf5::Group, name: &str, v: &[T]) -> hdf5::Result<()> {
    g.new_dataset::<T>()
        .shape(v.len())
        .create(name)?
        .write_raw(v)
}

fn write_2d(g: &hdf5::Group, name: &str, cols: usize, v: &[f64]) -> hdf5::Result<()> {
    g.new_dataset::<f64>()
        .shape((v.len() / cols, cols))
        .create(name)?
        .write_raw(v)
}

/// Writes a frame in the schema (boundary group only when there are boundary forces).
pub fn write_h5(frame: &Frame, path: &Path) -> Result<(), H5Error> {
    let m = &frame.measurement;
    let r = (|| -> hdf5::Result<()> {
        let f = hdf5::File::create(path)?;
        let schema: VarLenUnicode = SCHEMA.parse().map_err(|e| format!("{e:?}"))?;
        f.new_attr::<VarLenUnicode>()
            .create("schema")?
            .write_scalar(&schema)?;
        f.new_attr::<i64>()
            .create("version")?
            .write_scalar(&VERSION)?;
        f.new_attr::<i64>()
            .create("dim")?
            .write_scalar(&(m.dim.d() as i64))?;
        if let Some(t) = frame.time {
            f.new_attr::<f64>().create("time")?.write_scalar(&t)?;
        }
        f.new_attr::<f64>()
            .shape(3)
            .create("gravity")?
            .write_raw(&m.gravity)?;
        let g = f.create_group("particles")?;
        let ps = &m.particles;
        write_1d(
            &g,
            "id",
            &ps.iter().map(|p| p.id as i64).collect::<Vec<_>>(),
        )?;
        write_2d(
            &g,
            "centre",
            3,
            &flat3(&ps.iter().map(|p| p.centre).collect::<Vec<_>>()),
        )?;
        write_1d(
            &g,
            "volume",
            &ps.iter().map(|p| p.volume).collect::<Vec<_>>(),
        )?;
        let st: Vec<f64> = ps.iter().flat_map(|p| p.stress).collect();
        write_2d(&g, "stress", 9, &st)?;
        write_1d(&g, "mass", &ps.iter().map(|p| p.mass).collect::<Vec<_>>())?;
        write_2d(
            &g,
            "acceleration",
            3,
            &flat3(&ps.iter().map(|p| p.acceleration).collect::<Vec<_>>()),
        )?;
        write_2d(
            &g,
            "angular_momentum_rate",
            3,
            &flat3(
                &ps.iter()
                    .map(|p| p.angular_momentum_rate)
                    .collect::<Vec<_>>(),
            ),
        )?;
        let g = f.create_group("contacts")?;
        let cs = &m.contacts;
        write_1d(&g, "a", &cs.iter().map(|c| c.a.code()).collect::<Vec<_>>())?;
        write_1d(&g, "b", &cs.iter().map(|c| c.b.code()).collect::<Vec<_>>())?;
        write_2d(
            &g,
            "point",
            3,
            &flat3(&cs.iter().map(|c| c.point).collect::<Vec<_>>()),
        )?;
        write_2d(
            &g,
            "normal",
            3,
            &flat3(&cs.iter().map(|c| c.normal).collect::<Vec<_>>()),
        )?;
        write_2d(
            &g,
            "tangent",
            3,
            &flat3(&cs.iter().map(|c| c.tangent).collect::<Vec<_>>()),
        )?;
        if let Some(t) = &frame.truth {
            write_2d(&g, "force", 3, &flat3(t))?;
        }
        if !m.boundary_forces.is_empty() {
            let g = f.create_group("boundary")?;
            let bs = &m.boundary_forces;
            write_1d(
                &g,
                "wall",
                &bs.iter().map(|b| b.wall as i64).collect::<Vec<_>>(),
            )?;
            write_2d(
                &g,
                "force",
                3,
                &flat3(&bs.iter().map(|b| b.force).collect::<Vec<_>>()),
            )?;
            let k: Vec<i64> = bs.iter().flat_map(|b| b.known.map(i64::from)).collect();
            g.new_dataset::<i64>()
                .shape((bs.len(), 3))
                .create("known")?
                .write_raw(&k)?;
        }
        f.flush()
    })();
    r.map_err(|e| err(path, "/", format!("cannot write: {e}")))
}

struct Reader<'a> {
    path: &'a Path,
    file: hdf5::File,
}

impl Reader<'_> {
    /// A dataset of `rows × cols` numbers (`cols = 0`: one-dimensional), or `None` if absent
    /// and optional.
    fn read<T: hdf5::H5Type + Copy>(
        &self,
        name: &str,
        rows: Option<usize>,
        cols: usize,
        required: bool,
    ) -> Result<Option<Vec<T>>, H5Error> {
        let Ok(ds) = self.file.dataset(name) else {
            if required {
                return Err(err(self.path, name, "required dataset is missing"));
            }
            return Ok(None);
        };
        let shape = ds.shape();
        let want_rank = if cols == 0 { 1 } else { 2 };
        let ok = shape.len() == want_rank
            && (cols == 0 || shape[1] == cols)
            && rows.is_none_or(|r| shape[0] == r);
        if !ok {
            let expect = match (rows, cols) {
                (Some(r), 0) => format!("[{r}]"),
                (Some(r), c) => format!("[{r}, {c}]"),
                (None, 0) => "[N]".to_string(),
                (None, c) => format!("[N, {c}]"),
            };
            return Err(err(
                self.path,
                name,
                format!("shape {shape:?}, expected {expect}"),
            ));
        }
        ds.read_raw::<T>().map(Some).map_err(|e| {
            err(
                self.path,
                name,
                format!("cannot read as {}: {e}", std::any::type_name::<T>()),
            )
        })
    }

    fn vec3(&self, name: &str, n: usize, required: bool) -> Result<Option<Vec<[f64; 3]>>, H5Error> {
        Ok(self
            .read::<f64>(name, Some(n), 3, required)?
            .map(|v| v.chunks(3).map(|c| [c[0], c[1], c[2]]).collect()))
    }
}

fn file_attr_f64(file: &hdf5::File, name: &str) -> Option<f64> {
    file.attr(name).and_then(|a| a.read_scalar::<f64>()).ok()
}

fn body_of(path: &Path, at: &str, code: i64) -> Result<Body, H5Error> {
    if code >= 0 {
        Ok(Body::Particle(code as u64))
    } else {
        u32::try_from(-(code + 1))
            .map(Body::Wall)
            .map_err(|_| err(path, at, format!("wall code {code} out of range")))
    }
}

/// Reads a frame and checks it ([`Measurement::validate`]): an inconsistency is reported with
/// the dataset group and row of the offending entry (`/contacts[3]: contact 3: normal has
/// length 1.2 …`).
pub fn read_h5(path: &Path) -> Result<Frame, H5Error> {
    let file = hdf5::File::open(path).map_err(|e| err(path, "/", format!("cannot open: {e}")))?;
    let schema: String = file
        .attr("schema")
        .and_then(|a| a.read_scalar::<VarLenUnicode>())
        .map(|v| v.as_str().to_string())
        .map_err(|_| {
            err(
                path,
                "/",
                format!("no `schema` attribute: not a {SCHEMA} file"),
            )
        })?;
    if schema != SCHEMA {
        return Err(err(
            path,
            "/",
            format!("schema `{schema}`, expected `{SCHEMA}`"),
        ));
    }
    let int_attr = |name: &str| -> Result<i64, H5Error> {
        file.attr(name)
            .and_then(|a| a.read_scalar::<i64>())
            .map_err(|_| err(path, "/", format!("missing integer attribute `{name}`")))
    };
    let version = int_attr("version")?;
    if version != VERSION {
        return Err(err(
            path,
            "/",
            format!("version {version}; this reader knows {VERSION}"),
        ));
    }
    let dim = match int_attr("dim")? {
        2 => Dim::Two,
        3 => Dim::Three,
        d => return Err(err(path, "/", format!("dim = {d}, must be 2 or 3"))),
    };
    let time = file_attr_f64(&file, "time");
    let gravity = match file.attr("gravity") {
        Ok(a) => {
            let g: Vec<f64> = a
                .read_raw()
                .map_err(|e| err(path, "/", format!("attribute `gravity`: {e}")))?;
            <[f64; 3]>::try_from(g.as_slice())
                .map_err(|_| err(path, "/", "attribute `gravity` must have 3 numbers"))?
        }
        Err(_) => [0.0; 3],
    };
    let r = Reader { path, file };
    let ids = r
        .read::<i64>("particles/id", None, 0, true)?
        .unwrap_or_default();
    let np = ids.len();
    let centre = r.vec3("particles/centre", np, true)?.unwrap_or_default();
    let volume = r
        .read::<f64>("particles/volume", Some(np), 0, true)?
        .unwrap_or_default();
    let stress = match r.read::<f64>("particles/stress", Some(np), 9, false)? {
        Some(s) => s,
        None => {
            let Some(strain) = r.read::<f64>("particles/strain", Some(np), 9, false)? else {
                return Err(err(
                    path,
                    "particles/stress",
                    "required dataset is missing (give the stress, or `particles/strain` with the root attributes `youngs_modulus` and `poisson_ratio`)",
                ));
            };
            let elastic = |name: &str| -> Result<f64, H5Error> {
                file_attr_f64(&r.file, name).ok_or_else(|| {
                    err(
                        path,
                        "/",
                        format!("`particles/strain` needs the root attribute `{name}`"),
                    )
                })
            };
            let (e, nu) = (elastic("youngs_modulus")?, elastic("poisson_ratio")?);
            crate::input::check_elastic_constants(e, nu).map_err(|m| err(path, "/", m))?;
            strain
                .chunks(9)
                .flat_map(|c| {
                    let mut t = [0.0; 9];
                    t.copy_from_slice(c);
                    hooke_stress(dim, e, nu, &t)
                })
                .collect()
        }
    };
    let mass = r.read::<f64>("particles/mass", Some(np), 0, false)?;
    let acc = r.vec3("particles/acceleration", np, false)?;
    let lrate = r.vec3("particles/angular_momentum_rate", np, false)?;
    let mut particles = Vec::with_capacity(np);
    for k in 0..np {
        let id = u64::try_from(ids[k]).map_err(|_| {
            err(
                path,
                format!("particles/id[{k}]"),
                "ids must be non-negative",
            )
        })?;
        let mut s = [0.0; 9];
        s.copy_from_slice(&stress[9 * k..9 * k + 9]);
        particles.push(ParticleMeasurement {
            id,
            centre: centre[k],
            volume: volume[k],
            stress: s,
            mass: mass.as_ref().map_or(0.0, |m| m[k]),
            acceleration: acc.as_ref().map_or([0.0; 3], |a| a[k]),
            angular_momentum_rate: lrate.as_ref().map_or([0.0; 3], |a| a[k]),
        });
    }
    let a = r
        .read::<i64>("contacts/a", None, 0, true)?
        .unwrap_or_default();
    let nc = a.len();
    let b = r
        .read::<i64>("contacts/b", Some(nc), 0, true)?
        .unwrap_or_default();
    let point = r.vec3("contacts/point", nc, true)?.unwrap_or_default();
    let normal = r.vec3("contacts/normal", nc, true)?.unwrap_or_default();
    let tangent = r.vec3("contacts/tangent", nc, true)?.unwrap_or_default();
    let truth = r.vec3("contacts/force", nc, false)?;
    let mut contacts = Vec::with_capacity(nc);
    for c in 0..nc {
        contacts.push(ContactMeasurement {
            a: body_of(path, &format!("contacts/a[{c}]"), a[c])?,
            b: body_of(path, &format!("contacts/b[{c}]"), b[c])?,
            point: point[c],
            normal: normal[c],
            tangent: tangent[c],
        });
    }
    let mut boundary_forces = Vec::new();
    if r.file.group("boundary").is_ok() {
        let w = r
            .read::<i64>("boundary/wall", None, 0, true)?
            .unwrap_or_default();
        let nb = w.len();
        let force = r.vec3("boundary/force", nb, true)?.unwrap_or_default();
        let known = r
            .read::<i64>("boundary/known", Some(nb), 3, true)?
            .unwrap_or_default();
        for i in 0..nb {
            let wall = u32::try_from(w[i]).map_err(|_| {
                err(
                    path,
                    format!("boundary/wall[{i}]"),
                    "wall indices must be ≥ 0",
                )
            })?;
            boundary_forces.push(BoundaryForce {
                wall,
                force: force[i],
                known: [
                    known[3 * i] != 0,
                    known[3 * i + 1] != 0,
                    known[3 * i + 2] != 0,
                ],
            });
        }
    }
    let measurement = Measurement {
        dim,
        particles,
        contacts,
        boundary_forces,
        gravity,
    };
    if let Err((e, at)) = measurement.validate_located() {
        let at = match at {
            Some(Item::Particle(k)) => format!("/particles[{k}]"),
            Some(Item::Contact(c)) => format!("/contacts[{c}]"),
            Some(Item::Boundary(i)) => format!("/boundary[{i}]"),
            None => "/".to_string(),
        };
        return Err(err(path, at, e.to_string()));
    }
    Ok(Frame {
        measurement,
        truth,
        time,
    })
}
