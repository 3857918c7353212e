//! `crater`: erosion diagnostics of a granular bed (rocket plume, thesis ch. 6.2.2, Fig. 6.2),
//! and the plume scene's conservation diagnostics (sand mass, gas mass balance).

use crate::drag::{particles, scalars};
use grainflow_runtime::actor::{decode_state, encode_state};
use grainflow_runtime::{
    ActorError, BuildCtx, ConfigError, Coupler, CouplerEntry, Field, FieldData, FieldKind, Inputs,
    ParamDoc, PortSpec, Ports, Registry, Time,
};
use serde::Deserialize;

/// `crater`: erosion diagnostics of a granular bed from its particles (rocket plume, Fig. 6.2).
///
/// The bed is cut into `bins` columns along x. In each, the fill height is
/// `base + M_col/(ρ_fill A_col)`, `M_col` the mass of the column's grains below
/// `surface + cutoff` (grains above that height are airborne ejecta, not bed). Crater depth is
/// `surface − min fill height`; crater width the x extent of the contiguous run of columns, around
/// the deepest one, whose fill is below `surface − depth_threshold`; eroded mass the mass above
/// `surface + cutoff`. With a lattice bed the fill height of an undisturbed column is the initial
/// surface exactly (its mass is ρ_fill times its volume).
///
/// Conservation diagnostics, relative to the values at the first exchange (kept in the
/// snapshot, so rollback and resume keep them): `sand_mass_change` = |M − M₀| / M₀ of the
/// grains; with the optional gas inputs bound, `gas_mass_residual` =
/// |(M_g − M_g0) − (M_in − M_out)| / (M_g0 + M_in + M_out), the gas mass not accounted for by the
/// nozzle and the outlets (0 when unbound), relative to all the gas mass the running sums have
/// handled (their round-off grows with the throughput, not with the mass held).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CraterParams {
    /// Initial bed surface height z (m).
    pub surface: f64,
    /// Substrate height z (m).
    #[serde(default)]
    pub base: f64,
    /// Bed extent along x (m).
    pub x_lo: f64,
    pub x_hi: f64,
    /// Bed extent along y (m), for the column areas.
    pub y_len: f64,
    #[serde(default = "d_bins")]
    pub bins: usize,
    /// Bulk density of the undisturbed bed (kg/m³), for fill heights.
    #[serde(default = "d_fill")]
    pub fill_density: f64,
    /// Height above the initial surface beyond which grains count as eroded (m).
    #[serde(default = "d_cutoff")]
    pub cutoff: f64,
    /// Fill deficit that counts as crater for the width (m).
    #[serde(default = "d_thresh")]
    pub depth_threshold: f64,
    #[serde(default)]
    pub grain_particle_mass: Option<f64>,
}

fn d_bins() -> usize {
    50
}
fn d_fill() -> f64 {
    1600.0
}
fn d_cutoff() -> f64 {
    0.02
}
fn d_thresh() -> f64 {
    0.005
}

#[rustfmt::skip]
pub const CRATER_PARAMS: &[ParamDoc] = &[
    ParamDoc { name: "surface", unit: "m", default: "required", doc: "initial bed surface height" },
    ParamDoc { name: "base", unit: "m", default: "0", doc: "substrate height" },
    ParamDoc { name: "x_lo", unit: "m", default: "required", doc: "bed extent along x" },
    ParamDoc { name: "x_hi", unit: "m", default: "required", doc: "bed extent along x" },
    ParamDoc { name: "y_len", unit: "m", default: "required", doc: "bed extent along y" },
    ParamDoc { name: "bins", unit: "1", default: "50", doc: "columns along x" },
    ParamDoc { name: "fill_density", unit: "kg/m^3", default: "1600", doc: "bulk density of the undisturbed bed" },
    ParamDoc { name: "cutoff", unit: "m", default: "0.02", doc: "grains higher than surface + cutoff are eroded" },
    ParamDoc { name: "depth_threshold", unit: "m", default: "0.005", doc: "fill deficit counted in the crater width" },
    ParamDoc { name: "grain_particle_mass", unit: "kg", default: "none", doc: "grain mass when grain_mass is unbound" },
];

pub struct Crater {
    p: CraterParams,
    /// `[sand mass, gas mass − (in − out)]` at the first exchange.
    initial: Option<[f64; 2]>,
}

/// A bound scalar input, or `None` when unbound.
fn scalar_input(inputs: &Inputs, port: &str) -> Result<Option<f64>, ActorError> {
    match inputs.get(port).map(|f| &f.data) {
        Some(FieldData::Scalar(v)) => Ok(Some(*v)),
        Some(_) => Err(ActorError::Fatal(format!(
            "crater: input `{port}` is not a scalar"
        ))),
        None => Ok(None),
    }
}

fn crater_ports() -> Ports {
    let s = |n: &str, u: &str, d: &str| PortSpec::new(n, FieldKind::Scalar, u, d);
    Ports {
        consumes: vec![
            PortSpec::new("grains", FieldKind::Particles, "m", "grain particles"),
            PortSpec::new(
                "grain_mass",
                FieldKind::ScalarOnParticles,
                "kg",
                "grain particle masses",
            )
            .optional(),
            s("gas_total_mass", "kg", "mass of the gas particles").optional(),
            s("gas_mass_in", "kg", "gas mass injected so far").optional(),
            s("gas_mass_out", "kg", "gas mass removed so far").optional(),
        ],
        produces: vec![
            s(
                "crater_depth",
                "m",
                "initial surface minus the lowest column fill",
            ),
            s("crater_width", "m", "x extent of the crater"),
            s("eroded_mass", "kg", "mass above surface + cutoff"),
            PortSpec::new(
                "fill_profile",
                FieldKind::Vector,
                "m",
                "fill height of each column",
            ),
            s("sand_mass_change", "1", "|M − M0| / M0 of the grains"),
            s(
                "gas_mass_residual",
                "1",
                "|(M_g − M_g0) − (M_in − M_out)| / (M_g0 + M_in + M_out) (0 without gas inputs)",
            ),
        ],
    }
}

impl Coupler for Crater {
    fn ports(&self) -> Ports {
        crater_ports()
    }

    fn couple(&mut self, inputs: &Inputs, _now: Time) -> Result<Vec<(String, Field)>, ActorError> {
        let g = particles(inputs, "grains")?;
        let n = g.positions.len();
        let m: Vec<f64> = match scalars(inputs, "grain_mass", n)? {
            Some(m) => m.to_vec(),
            None => vec![
                self.p.grain_particle_mass.ok_or_else(|| {
                    ActorError::Fatal(
                        "crater: bind input `grain_mass` or set params.grain_particle_mass".into(),
                    )
                })?;
                n
            ],
        };
        let total: f64 = m.iter().sum();
        let gas =
            match (
                scalar_input(inputs, "gas_total_mass")?,
                scalar_input(inputs, "gas_mass_in")?,
                scalar_input(inputs, "gas_mass_out")?,
            ) {
                (Some(held), Some(i), Some(o)) => Some((held - (i - o), i + o)),
                (None, None, None) => None,
                _ => return Err(ActorError::Fatal(
                    "crater: bind all three of gas_total_mass, gas_mass_in, gas_mass_out, or none"
                        .into(),
                )),
            };
        let m0 = *self
            .initial
            .get_or_insert([total, gas.map_or(0.0, |g| g.0)]);
        let sand_change = if m0[0] > 0.0 {
            (total - m0[0]).abs() / m0[0]
        } else {
            0.0
        };
        let gas_residual = match gas {
            Some((g, through)) if m0[1] > 0.0 => (g - m0[1]).abs() / (m0[1] + through),
            _ => 0.0,
        };
        let p = &self.p;
        let bw = (p.x_hi - p.x_lo) / p.bins as f64;
        let top = p.surface + p.cutoff;
        let mut col = vec![0.0; p.bins];
        let mut eroded = 0.0;
        for (x, mi) in g.positions.iter().zip(&m) {
            if x[2] > top {
                eroded += mi;
                continue;
            }
            let b = ((x[0] - p.x_lo) / bw).floor();
            if b >= 0.0 && (b as usize) < p.bins {
                col[b as usize] += mi;
            }
        }
        let fill: Vec<f64> = col
            .iter()
            .map(|c| p.base + c / (p.fill_density * bw * p.y_len))
            .collect();
        let (imin, fmin) =
            fill.iter().enumerate().fold(
                (0, f64::INFINITY),
                |a, (i, &f)| if f < a.1 { (i, f) } else { a },
            );
        let depth = (p.surface - fmin).max(0.0);
        let deep = |i: usize| fill[i] < p.surface - p.depth_threshold;
        let width = if deep(imin) {
            let (mut lo, mut hi) = (imin, imin);
            while lo > 0 && deep(lo - 1) {
                lo -= 1;
            }
            while hi + 1 < p.bins && deep(hi + 1) {
                hi += 1;
            }
            (hi - lo + 1) as f64 * bw
        } else {
            0.0
        };
        Ok(vec![
            ("crater_depth".into(), Field::scalar("m", depth)),
            ("crater_width".into(), Field::scalar("m", width)),
            ("eroded_mass".into(), Field::scalar("kg", eroded)),
            (
                "fill_profile".into(),
                Field::new("m", FieldData::Vector(fill)),
            ),
            ("sand_mass_change".into(), Field::scalar("1", sand_change)),
            ("gas_mass_residual".into(), Field::scalar("1", gas_residual)),
        ])
    }

    fn snapshot(&self) -> Result<Vec<u8>, ActorError> {
        encode_state(&self.initial)
    }

    fn restore(&mut self, snapshot: &[u8]) -> Result<(), ActorError> {
        self.initial = decode_state(snapshot)?;
        Ok(())
    }
}

fn build_crater(ctx: &BuildCtx<'_>) -> Result<Box<dyn Coupler>, ConfigError> {
    let p: CraterParams = ctx.parse()?;
    if !(p.surface.is_finite() && p.base.is_finite() && p.surface > p.base) {
        return Err(ctx.error("surface", "must be finite and above `base`"));
    }
    if !(p.x_lo.is_finite() && p.x_hi.is_finite() && p.x_hi > p.x_lo) {
        return Err(ctx.error("x_hi", "must be finite and above `x_lo`"));
    }
    ctx.positive("y_len", p.y_len, "m")?;
    ctx.positive("fill_density", p.fill_density, "kg/m^3")?;
    ctx.non_negative("cutoff", p.cutoff, "m")?;
    ctx.non_negative("depth_threshold", p.depth_threshold, "m")?;
    if p.bins == 0 || p.bins > 100_000 {
        return Err(ctx.error("bins", "must lie in [1, 100000]"));
    }
    Ok(Box::new(Crater { p, initial: None }))
}

/// Registers `crater`.
pub fn register(reg: &mut Registry) {
    reg.register_coupler(CouplerEntry {
        kind: "crater",
        doc: "erosion diagnostics of a granular bed: crater depth and width from column fill heights, eroded mass; sand mass and gas mass-balance residuals",
        params: CRATER_PARAMS,
        ports: crater_ports,
        build: build_crater,
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use grainflow_runtime::field::ParticleSet;
    use std::sync::Arc;

    /// A bed 0.1 m deep on [0, 0.4] × [0, 0.1]: 4 columns of 10 × 10 × 10 grains at 1 cm,
    /// each grain of the fill's mass per cell (1600 kg/m³ × 1e-6 m³).
    fn bed() -> (Vec<[f64; 3]>, f64) {
        let mut x = Vec::new();
        for i in 0..40 {
            for j in 0..10 {
                for k in 0..10 {
                    x.push([
                        0.005 + 0.01 * i as f64,
                        0.005 + 0.01 * j as f64,
                        0.005 + 0.01 * k as f64,
                    ]);
                }
            }
        }
        (x, 1600.0 * 1e-6)
    }

    fn crater() -> Crater {
        Crater {
            p: CraterParams {
                surface: 0.1,
                base: 0.0,
                x_lo: 0.0,
                x_hi: 0.4,
                y_len: 0.1,
                bins: 4,
                fill_density: 1600.0,
                cutoff: 0.02,
                depth_threshold: 0.005,
                grain_particle_mass: None,
            },
            initial: None,
        }
    }

    fn inputs(x: &[[f64; 3]], m: f64, gas: Option<[f64; 3]>) -> Inputs {
        let mut inp = Inputs::default();
        let set = ParticleSet {
            dim: 3,
            ids: (0..x.len() as u64).collect(),
            positions: x.to_vec(),
            radii: vec![0.005; x.len()],
            velocities: vec![[0.0; 3]; x.len()],
        };
        inp.set(
            "grains",
            Arc::new(Field::new("m", FieldData::Particles(set))),
        );
        inp.set(
            "grain_mass",
            Arc::new(Field::new(
                "kg",
                FieldData::ScalarOnParticles(vec![m; x.len()]),
            )),
        );
        if let Some([held, i, o]) = gas {
            inp.set("gas_total_mass", Arc::new(Field::scalar("kg", held)));
            inp.set("gas_mass_in", Arc::new(Field::scalar("kg", i)));
            inp.set("gas_mass_out", Arc::new(Field::scalar("kg", o)));
        }
        inp
    }

    fn value(out: &[(String, Field)], name: &str) -> f64 {
        out.iter()
            .find(|(n, _)| n == name)
            .and_then(|(_, f)| f.as_scalar())
            .unwrap_or(f64::NAN)
    }

    /// An untouched bed has no crater; lifting the top 3 layers of one 10 cm column above
    /// surface + cutoff leaves a crater 3 cm deep and one column wide, and the lifted mass is
    /// the eroded mass; the sand mass is unchanged throughout.
    #[test]
    fn crater_depth_width_and_eroded_mass_of_a_lifted_column() {
        let (mut x, m) = bed();
        let mut c = crater();
        let out = c.couple(&inputs(&x, m, None), Time::ZERO).unwrap();
        assert!(value(&out, "crater_depth") < 1e-12);
        assert_eq!(value(&out, "crater_width"), 0.0);
        assert_eq!(value(&out, "eroded_mass"), 0.0);
        let mut lifted = 0;
        for p in x.iter_mut() {
            if p[0] > 0.2 && p[0] < 0.3 && p[2] > 0.07 {
                p[2] += 0.2;
                lifted += 1;
            }
        }
        assert_eq!(lifted, 300);
        let out = c.couple(&inputs(&x, m, None), Time::ZERO).unwrap();
        assert!((value(&out, "crater_depth") - 0.03).abs() < 1e-12);
        assert!((value(&out, "crater_width") - 0.1).abs() < 1e-12);
        // 300 summed masses: round-off, not physics, sets the tolerance.
        let eroded = value(&out, "eroded_mass");
        assert!((eroded - 300.0 * m).abs() < 1e-12 * 300.0 * m, "{eroded}");
        assert!(value(&out, "sand_mass_change") < 1e-15);
    }

    /// The gas residual is |(M − M0) − (in − out)| / (M0 + in + out): zero for a balanced
    /// account, and a 1 g discrepancy on 10 + 3 + 1 kg handled reads 1e-3 / 14.
    #[test]
    fn gas_mass_residual_is_relative_to_the_mass_handled() {
        let (x, m) = bed();
        let mut c = crater();
        let r = |c: &mut Crater, g: [f64; 3]| {
            let out = c.couple(&inputs(&x, m, Some(g)), Time::ZERO).unwrap();
            value(&out, "gas_mass_residual")
        };
        assert_eq!(r(&mut c, [10.0, 0.0, 0.0]), 0.0);
        assert!(r(&mut c, [12.0, 3.0, 1.0]) < 1e-15);
        let off = r(&mut c, [12.001, 3.0, 1.0]);
        assert!((off - 1e-3 / 14.0).abs() < 1e-12, "{off}");
    }
}
