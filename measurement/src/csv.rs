//! A documented CSV schema for measurements a user brings from an experiment (or exports from a
//! DEM frame with the `measure` coupler's `export` option), read with errors located at the file
//! and line (parse errors and inconsistencies such as a contact naming a missing particle, a
//! non-unit normal or a NaN). The HDF5 form of the same schema is [`crate::h5`]; a `gem` actor
//! reads either with its `file` parameter. Numbers are written with Rust's shortest
//! round-trip formatting, so export → import is exact.
//!
//! # Schema (SI units; header line required, columns in this order; `#` lines are comments)
//!
//! `particles.csv`: `id,x,y,z,volume,mass,ax,ay,az,s11,s12,s13,s21,s22,s23,s31,s32,s33`
//! — id (non-negative integer), centre of mass (m), volume (m³; 2D: face area, m² per unit
//! thickness), mass (kg; 2D: per unit thickness), centre-of-mass acceleration (m/s²), average
//! stress σ̄ row-major (Pa, compression negative); optionally followed by `lx,ly,lz`, the rate
//! of change of angular momentum about the centre (N·m, the eq. 3.6 term; zero when absent).
//!
//! When the experiment measures strain (X-ray diffraction, ch. 6) the particle file may instead
//! have the header `id,x,y,z,volume,mass,ax,ay,az,e11,e12,e13,e21,e22,e23,e31,e32,e33,
//! youngs_modulus,poisson_ratio` (optionally followed by `lx,ly,lz`): the average small strain
//! ε̄ row-major and the grain's isotropic elastic constants (Pa, 1) per row, turned into σ̄ by
//! [`crate::input::hooke_stress`] (3D Hooke; 2D plane stress), as the HDF5 schema's
//! `/particles/strain` with its root attributes. Constants out of range are errors at their line.
//!
//! `contacts.csv`: `a,b,px,py,pz,nx,ny,nz,tx,ty,tz` — bodies as integer codes (a particle id
//! `≥ 0`, wall `w` as `−(w + 1)`, the runtime's `Body::code`), contact point (m), unit normal
//! from `a` to `b`, unit tangent.
//!
//! `boundary.csv` (optional): `wall,fx,fy,fz,known_x,known_y,known_z` — total force on the wall
//! from the particles (N), and 0/1 flags for the known components (eq. 2.17).

use crate::input::{
    BoundaryForce, ContactMeasurement, Dim, Item, Measurement, ParticleMeasurement,
};
use grainflow_runtime::Body;
use std::fmt::Write as _;
use std::path::Path;

pub const PARTICLES_HEADER: &str =
    "id,x,y,z,volume,mass,ax,ay,az,s11,s12,s13,s21,s22,s23,s31,s32,s33";
/// [`PARTICLES_HEADER`] with the angular-momentum rate (N·m; 2D: z only) as three more columns;
/// written by [`write_csv`], and either header is read.
pub const PARTICLES_HEADER_L: &str =
    "id,x,y,z,volume,mass,ax,ay,az,s11,s12,s13,s21,s22,s23,s31,s32,s33,lx,ly,lz";
/// The strain form of [`PARTICLES_HEADER`]: strain instead of stress, with the elastic constants.
pub const PARTICLES_HEADER_STRAIN: &str = "id,x,y,z,volume,mass,ax,ay,az,e11,e12,e13,e21,e22,e23,e31,e32,e33,youngs_modulus,poisson_ratio";
/// [`PARTICLES_HEADER_STRAIN`] with the angular-momentum rate columns.
pub const PARTICLES_HEADER_STRAIN_L: &str = "id,x,y,z,volume,mass,ax,ay,az,e11,e12,e13,e21,e22,e23,e31,e32,e33,youngs_modulus,poisson_ratio,lx,ly,lz";
pub const CONTACTS_HEADER: &str = "a,b,px,py,pz,nx,ny,nz,tx,ty,tz";
pub const BOUNDARY_HEADER: &str = "wall,fx,fy,fz,known_x,known_y,known_z";

/// A CSV problem, located.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{path}:{line}: {msg}")]
pub struct CsvError {
    pub path: String,
    pub line: usize,
    pub msg: String,
}

fn body_of(code: i64) -> Result<Body, String> {
    if code >= 0 {
        Ok(Body::Particle(code as u64))
    } else {
        u32::try_from(-(code + 1))
            .map(Body::Wall)
            .map_err(|_| format!("wall code {code} out of range"))
    }
}

/// Rows of a CSV file after its header, which must be one of `headers`: the index of the
/// header found and `(line number, fields)` per row.
type Rows = (usize, Vec<(usize, Vec<String>)>);

fn rows(path: &Path, headers: &[&str]) -> Result<Rows, CsvError> {
    let p = path.display().to_string();
    let err = |line: usize, msg: String| CsvError {
        path: p.clone(),
        line,
        msg,
    };
    let text = std::fs::read_to_string(path).map_err(|e| err(0, format!("cannot read: {e}")))?;
    let mut out = Vec::new();
    let mut seen_header = false;
    let mut which = 0;
    let mut header = headers[0];
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        if !seen_header {
            let got: String = line.split(',').map(str::trim).collect::<Vec<_>>().join(",");
            let Some(k) = headers.iter().position(|h| *h == got) else {
                return Err(err(
                    i + 1,
                    format!(
                        "header must be `{}`, found `{line}`",
                        headers.join("` or `")
                    ),
                ));
            };
            (which, header) = (k, headers[k]);
            seen_header = true;
            continue;
        }
        let fields: Vec<String> = line.split(',').map(|s| s.trim().to_string()).collect();
        let ncols = header.split(',').count();
        if fields.len() != ncols {
            return Err(err(
                i + 1,
                format!("{} columns, expected {ncols} ({header})", fields.len()),
            ));
        }
        out.push((i + 1, fields));
    }
    if !seen_header {
        return Err(err(
            0,
            format!("empty file: expected the header `{header}`"),
        ));
    }
    Ok((which, out))
}

fn num(path: &Path, line: usize, col: &str, s: &str) -> Result<f64, CsvError> {
    s.parse::<f64>().map_err(|_| CsvError {
        path: path.display().to_string(),
        line,
        msg: format!("column `{col}`: `{s}` is not a number"),
    })
}

fn int(path: &Path, line: usize, col: &str, s: &str) -> Result<i64, CsvError> {
    s.parse::<i64>().map_err(|_| CsvError {
        path: path.display().to_string(),
        line,
        msg: format!("column `{col}`: `{s}` is not an integer"),
    })
}

/// Reads a measurement from the schema's files and checks it ([`Measurement::validate`]): an
/// inconsistency (a contact naming a missing particle, a non-unit normal, a NaN, …) is reported
/// at the file and line of the offending row.
pub fn read_csv(
    dim: Dim,
    particles: &Path,
    contacts: &Path,
    boundary: Option<&Path>,
) -> Result<Measurement, CsvError> {
    let (m, lines) = parse_csv(dim, particles, contacts, boundary)?;
    if let Err((e, at)) = m.validate_located() {
        let (path, line) = match at {
            Some(Item::Particle(k)) => (particles, lines.0[k]),
            Some(Item::Contact(c)) => (contacts, lines.1[c]),
            Some(Item::Boundary(i)) => (boundary.unwrap_or(contacts), lines.2[i]),
            None => (contacts, 0),
        };
        return Err(CsvError {
            path: path.display().to_string(),
            line,
            msg: e.to_string(),
        });
    }
    Ok(m)
}

/// Line numbers of the particle, contact and boundary rows.
type Lines = (Vec<usize>, Vec<usize>, Vec<usize>);

fn parse_csv(
    dim: Dim,
    particles: &Path,
    contacts: &Path,
    boundary: Option<&Path>,
) -> Result<(Measurement, Lines), CsvError> {
    let mut lines: Lines = (Vec::new(), Vec::new(), Vec::new());
    let headers = [
        PARTICLES_HEADER,
        PARTICLES_HEADER_L,
        PARTICLES_HEADER_STRAIN,
        PARTICLES_HEADER_STRAIN_L,
    ];
    let mut ps = Vec::new();
    let (which, prows) = rows(particles, &headers)?;
    let pcols: Vec<&str> = headers[which].split(',').collect();
    let strain = which >= 2;
    let with_l = which % 2 == 1;
    for (line, f) in prows {
        let id = int(particles, line, "id", &f[0])?;
        let id = u64::try_from(id).map_err(|_| CsvError {
            path: particles.display().to_string(),
            line,
            msg: format!("id {id} must be non-negative"),
        })?;
        let mut v = [0.0; 22];
        for k in 0..f.len() - 1 {
            v[k] = num(particles, line, pcols[k + 1], &f[k + 1])?;
        }
        let mut stress = [0.0; 9];
        stress.copy_from_slice(&v[8..17]);
        let l0 = if strain {
            let (e, nu) = (v[17], v[18]);
            crate::input::check_elastic_constants(e, nu).map_err(|msg| CsvError {
                path: particles.display().to_string(),
                line,
                msg,
            })?;
            stress = crate::input::hooke_stress(dim, e, nu, &stress);
            19
        } else {
            17
        };
        lines.0.push(line);
        ps.push(ParticleMeasurement {
            id,
            centre: [v[0], v[1], v[2]],
            volume: v[3],
            mass: v[4],
            acceleration: [v[5], v[6], v[7]],
            stress,
            angular_momentum_rate: if with_l {
                [v[l0], v[l0 + 1], v[l0 + 2]]
            } else {
                [0.0; 3]
            },
        });
    }
    let ccols: Vec<&str> = CONTACTS_HEADER.split(',').collect();
    let mut cs = Vec::new();
    for (line, f) in rows(contacts, &[CONTACTS_HEADER])?.1 {
        let located = |msg: String| CsvError {
            path: contacts.display().to_string(),
            line,
            msg,
        };
        let a = body_of(int(contacts, line, "a", &f[0])?).map_err(located)?;
        let b = body_of(int(contacts, line, "b", &f[1])?).map_err(located)?;
        let mut v = [0.0; 9];
        for k in 0..9 {
            v[k] = num(contacts, line, ccols[k + 2], &f[k + 2])?;
        }
        lines.1.push(line);
        cs.push(ContactMeasurement {
            a,
            b,
            point: [v[0], v[1], v[2]],
            normal: [v[3], v[4], v[5]],
            tangent: [v[6], v[7], v[8]],
        });
    }
    let mut bfs = Vec::new();
    if let Some(bp) = boundary {
        let bcols: Vec<&str> = BOUNDARY_HEADER.split(',').collect();
        for (line, f) in rows(bp, &[BOUNDARY_HEADER])?.1 {
            let w = int(bp, line, "wall", &f[0])?;
            let wall = u32::try_from(w).map_err(|_| CsvError {
                path: bp.display().to_string(),
                line,
                msg: format!("wall {w} must be a non-negative index"),
            })?;
            let mut v = [0.0; 6];
            for k in 0..6 {
                v[k] = num(bp, line, bcols[k + 1], &f[k + 1])?;
            }
            lines.2.push(line);
            bfs.push(BoundaryForce {
                wall,
                force: [v[0], v[1], v[2]],
                known: [v[3] != 0.0, v[4] != 0.0, v[5] != 0.0],
            });
        }
    }
    Ok((
        Measurement {
            dim,
            particles: ps,
            contacts: cs,
            boundary_forces: bfs,
            gravity: [0.0; 3],
        },
        lines,
    ))
}

/// Writes a measurement in the schema (boundary file only when it has boundary forces), with the
/// angular-momentum columns ([`PARTICLES_HEADER_L`]). Gravity is not part of the CSV schema.
pub fn write_csv(
    m: &Measurement,
    particles: &Path,
    contacts: &Path,
    boundary: Option<&Path>,
) -> std::io::Result<()> {
    let mut s = String::new();
    let _ = writeln!(s, "{PARTICLES_HEADER_L}");
    for p in &m.particles {
        let _ = write!(
            s,
            "{},{},{},{},{},{}",
            p.id, p.centre[0], p.centre[1], p.centre[2], p.volume, p.mass
        );
        for x in p
            .acceleration
            .iter()
            .chain(p.stress.iter())
            .chain(p.angular_momentum_rate.iter())
        {
            let _ = write!(s, ",{x}");
        }
        s.push('\n');
    }
    std::fs::write(particles, s)?;
    let mut s = String::new();
    let _ = writeln!(s, "{CONTACTS_HEADER}");
    for c in &m.contacts {
        let _ = write!(s, "{},{}", c.a.code(), c.b.code());
        for x in c.point.iter().chain(&c.normal).chain(&c.tangent) {
            let _ = write!(s, ",{x}");
        }
        s.push('\n');
    }
    std::fs::write(contacts, s)?;
    if let Some(bp) = boundary {
        let mut s = String::new();
        let _ = writeln!(s, "{BOUNDARY_HEADER}");
        for b in &m.boundary_forces {
            let k = |x: bool| u8::from(x);
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{}",
                b.wall,
                b.force[0],
                b.force[1],
                b.force[2],
                k(b.known[0]),
                k(b.known[1]),
                k(b.known[2])
            );
        }
        std::fs::write(bp, s)?;
    }
    Ok(())
}
