//! `drag`: the two-phase coupling of a gas in the pores of a granular phase (thesis ch. 6.2.2),
//! between an SPH gas actor and any actor that publishes grains as particles with masses.
//!
//! At every exchange (time `tₙ`), with the cubic spline `W` of smoothing length `h_c`:
//!
//! 1. **Grains → gas.** At each gas particle `g`: bulk density `ρ_b = Σ_s m_s W_gs`, porosity
//!    `ε = 1 − ρ_b/ρ_grain` (clamped to `[0.05, 1]`), normalised weights `w_gs = m_s W_gs / ρ_b`,
//!    the partner density (each grain's mass shared among the gas particles in its support with
//!    weights `V_g W_sg / Σ_g V_g W_sg`, over the gas particle's volume `V_g = m_g/ρ_g`),
//!    partner velocity `u_g = Σ_s w_gs (v_s + P_s/m_s)` where `P_s` is the drag impulse still in
//!    flight to grain `s` (below), and the drag coefficient `K = K(ε, ρ_g/ε, |v_g − u_g|)` of
//!    [`crate::drag_law`]; also `∇ε = −Σ_s m_s ∇_g W_gs / ρ_grain` (zero where ε is clamped),
//!    published as `porosity_gradient` for a gas that moves its particles' porosity through the
//!    frozen granular field over the window (the `sph_gas` input of that name; see there why
//!    and what it changed). The gas actor integrates the two-body relaxation against this partner in
//!    closed form inside its sub-steps and publishes the drag impulse `J_g` it received over the
//!    window.
//! 2. **Gas → grains, drag.** At `tₙ₊₁` the reaction `−J_g` is spread on the grains with the
//!    weights `w_gs` of `tₙ` (kept by id), added to the in-flight impulse `P_s`, and handed to the
//!    grains as the force `F_s = P_s/Δt_last` over the next window (`Δt_last` the window just
//!    ended). At the following exchange the delivered part `F_s Δt` (the actual window) is taken
//!    off `P_s`; what is left stays in flight. Hence gas + grains + in-flight momentum is
//!    conserved to round-off at every exchange (the weights sum to one), whatever the windows.
//!    The grains see the gas drag one window late; the gas sees the grains' velocity including the
//!    in-flight impulse, so the two-body relaxation is exact across windows (DUSTYBOX).
//! 3. **Pore pressure.** The grains get `F_s = −(m_s/ρ_grain) ∇p(x_s)` (i.e. `−(1 − ε)∇p` per
//!    unit volume; the high-pressure bulb of Fig. 6.2 lifts the bed), with `∇p` the
//!    kernel-corrected SPH gradient `L_s Σ_g V_g (p_g − p_s) ∇W_sg`, `L_s` the inverse of
//!    `Σ_g V_g (x_g − x_s) ⊗ ∇W_sg` (exact for linear fields, also near walls; plain gradient
//!    where that matrix is ill conditioned), `p_s` the Shepard mean. The gas-side counterpart
//!    is the opposite force, spread on the gas particles with the normalised weights
//!    `V_g W_sg / Σ_g V_g W_sg`, so the gas feels `−ε∇p` per unit volume (the two-fluid "model A")
//!    and both sides receive equal and opposite impulses over the same window.
//!
//! With Darcy drag `K = μ_g ε²/k` a fixed bed carries the steady flow `∇p = −μ_g q/k`. Gas leaving
//! through an outflow face within a window carries that window's drag impulse with it (its
//! reaction is not handed to the grains); it only matters if grains reach an outflow face.

// Index loops over the three components of small vectors read like the equations.
#![allow(clippy::needless_range_loop)]

use crate::drag_law::{DragLaw, Permeability};
use grainflow_numerics::kernel::{CubicSpline, H_OVER_DX};
use grainflow_numerics::neighbors::{CellList, DomainBox};
use grainflow_runtime::actor::{decode_state, encode_state};
use grainflow_runtime::{
    ActorError, BuildCtx, ConfigError, Coupler, CouplerEntry, Field, FieldData, FieldKind, Inputs,
    ParamDoc, ParticleSet, PortSpec, Ports, Registry, Seg, Time,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// A grain's normalised gas weights `(gas index, V_g W_sg / Σ V W)` and its pore-pressure force.
type GrainShare = (Vec<(u32, f64)>, [f64; 3]);

/// A gas particle's grains `(grain index, m_s W_gs)` and `∇ρ_b = Σ_s m_s ∇_g W_gs`.
type GasRow = (Vec<(u32, f64)>, [f64; 3]);

/// Smallest porosity handed to the gas.
pub const MIN_POROSITY: f64 = 0.05;

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DragParams {
    /// Grain material density ρ_grain (kg/m³).
    #[serde(default = "d_grain")]
    pub grain_density: f64,
    /// μ_g (Pa s).
    #[serde(default = "d_mu")]
    pub gas_viscosity: f64,
    /// Grain diameter (m).
    #[serde(default = "d_d")]
    pub grain_diameter: f64,
    /// Permeability (m²), or the string `kozeny_carman`.
    #[serde(default = "d_k")]
    pub permeability: PermeabilityParam,
    #[serde(default = "d_switch")]
    pub switch_porosity: f64,
    #[serde(default = "d_blend")]
    pub blend_width: f64,
    /// Coupling smoothing length (m); default max(1.2 · 2 r_grain, 1.3 · 2 r_gas).
    #[serde(default)]
    pub smoothing_length: Option<f64>,
    /// Domain for minimum images on periodic axes.
    #[serde(default)]
    pub box_lo: [f64; 3],
    #[serde(default)]
    pub box_hi: Option<[f64; 3]>,
    #[serde(default)]
    pub periodic: [bool; 3],
    /// Mass of every grain particle (kg) when the grain actor publishes no masses.
    #[serde(default)]
    pub grain_particle_mass: Option<f64>,
    /// Whether to apply the pore-pressure force (and its gas-side counterpart).
    #[serde(default = "d_true")]
    pub pore_pressure: bool,
    /// Upper bound on the coupling window (s).
    #[serde(default)]
    pub max_window: Option<f64>,
    /// A fixed K (kg m⁻³ s⁻¹) wherever grains are present, in place of the drag laws
    /// (verification: DUSTYBOX).
    #[serde(default)]
    pub constant_coefficient: Option<f64>,
}

/// `permeability: 2e-10` or `permeability: kozeny_carman`.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum PermeabilityParam {
    Value(f64),
    Named(PermeabilityName),
}

#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PermeabilityName {
    KozenyCarman,
}

fn d_grain() -> f64 {
    2500.0
}
fn d_mu() -> f64 {
    1e-5
}
fn d_d() -> f64 {
    2e-4
}
fn d_k() -> PermeabilityParam {
    PermeabilityParam::Value(2e-10)
}
fn d_switch() -> f64 {
    0.38
}
fn d_blend() -> f64 {
    0.02
}
fn d_true() -> bool {
    true
}

#[rustfmt::skip]
pub const PARAMS: &[ParamDoc] = &[
    ParamDoc { name: "grain_density", unit: "kg/m^3", default: "2500", doc: "ρ_grain: ε = 1 − ρ_bulk/ρ_grain (2500: sand at ρ0 = 1600 has ε = 0.36, Darcy)" },
    ParamDoc { name: "gas_viscosity", unit: "Pa s", default: "1e-5", doc: "μ_g of the drag laws" },
    ParamDoc { name: "grain_diameter", unit: "m", default: "2e-4", doc: "d, dusty-gas law and Kozeny–Carman" },
    ParamDoc { name: "permeability", unit: "m^2", default: "2e-10", doc: "Darcy permeability k, or kozeny_carman" },
    ParamDoc { name: "switch_porosity", unit: "1", default: "0.38", doc: "Darcy below, dusty gas above" },
    ParamDoc { name: "blend_width", unit: "1", default: "0.02", doc: "C¹ smoothstep blend over ε_s ± w/2 (0: a jump)" },
    ParamDoc { name: "smoothing_length", unit: "m", default: "max(2.4 r_grain, 2.6 r_gas)", doc: "h of the coupling kernel" },
    ParamDoc { name: "box_lo", unit: "m", default: "[0, 0, 0]", doc: "domain lower corner (for periodic axes)" },
    ParamDoc { name: "box_hi", unit: "m", default: "required with periodic axes", doc: "domain upper corner" },
    ParamDoc { name: "periodic", unit: "", default: "[false, false, false]", doc: "periodic axes (minimum image)" },
    ParamDoc { name: "grain_particle_mass", unit: "kg", default: "none", doc: "grain particle mass when port grain_mass is unbound" },
    ParamDoc { name: "pore_pressure", unit: "", default: "true", doc: "apply −(1−ε)∇p on the grains and its counterpart on the gas" },
    ParamDoc { name: "max_window", unit: "s", default: "none", doc: "upper bound on the coupling window" },
    ParamDoc { name: "constant_coefficient", unit: "kg/(m^3 s)", default: "none", doc: "fixed K where grains are present, instead of the laws (verification)" },
];

/// Weights of one exchange, for spreading the next impulses: rows by gas particle, entries by
/// grain index, with the ids of both sets of that exchange (the next one maps its particles onto
/// them by id when the sets changed).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
struct Weights {
    gas_ids: Vec<u64>,
    grain_ids: Vec<u64>,
    /// `offsets[g]..offsets[g + 1]` index `grain`, `w`.
    offsets: Vec<usize>,
    grain: Vec<u32>,
    w: Vec<f64>,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
struct State {
    last: Option<Time>,
    weights: Weights,
    /// Drag impulse in flight to each grain (by its index in `weights.grain_ids`) and the force
    /// handed out for it.
    inflight: Vec<(u32, [f64; 3], [f64; 3])>,
}

pub struct Drag {
    p: DragParams,
    law: DragLaw,
    s: State,
}

fn ports() -> Ports {
    let sc = |n: &str, u: &str, d: &str| PortSpec::new(n, FieldKind::ScalarOnParticles, u, d);
    let vc = |n: &str, u: &str, d: &str| PortSpec::new(n, FieldKind::VectorOnParticles, u, d);
    let v = |n: &str, u: &str, d: &str| PortSpec::new(n, FieldKind::Vector, u, d);
    Ports {
        consumes: vec![
            PortSpec::new(
                "gas_particles",
                FieldKind::Particles,
                "m",
                "gas particles (ids, positions, velocities)",
            ),
            sc("gas_density", "kg/m^3", "gas mass per mixture volume"),
            sc("gas_pressure", "Pa", "gas pressure"),
            sc("gas_mass", "kg", "gas particle masses"),
            vc(
                "gas_drag_impulse",
                "N s",
                "drag impulse on each gas particle over the window",
            ),
            PortSpec::new(
                "grains",
                FieldKind::Particles,
                "m",
                "grain particles (ids, positions, velocities)",
            ),
            sc("grain_mass", "kg", "grain particle masses").optional(),
        ],
        produces: vec![
            sc("drag_coefficient", "kg/(m^3 s)", "K at each gas particle"),
            vc(
                "partner_velocity",
                "m/s",
                "grain velocity at each gas particle (in-flight impulse included)",
            ),
            sc(
                "partner_density",
                "kg/m^3",
                "grain bulk density at each gas particle",
            ),
            sc("porosity", "1", "ε at each gas particle"),
            vc(
                "porosity_gradient",
                "1/m",
                "∇ε = −∇ρ_b/ρ_grain at each gas particle (zero where ε is clamped)",
            ),
            vc(
                "gas_force",
                "N",
                "counterpart of the pore-pressure force, on each gas particle",
            ),
            vc(
                "grain_force",
                "N",
                "drag reaction plus pore-pressure force on each grain",
            ),
            vc(
                "grain_pressure_force",
                "N",
                "the pore-pressure part −(m/ρ_grain)∇p",
            ),
            v(
                "inflight_momentum",
                "kg m/s",
                "drag impulse not yet delivered to the grains",
            ),
            PortSpec::new(
                "min_porosity",
                FieldKind::Scalar,
                "1",
                "smallest ε at a gas particle",
            ),
            PortSpec::new(
                "max_drag_coefficient",
                FieldKind::Scalar,
                "kg/(m^3 s)",
                "largest K",
            ),
        ],
    }
}

pub(crate) fn particles<'a>(inputs: &'a Inputs, port: &str) -> Result<&'a ParticleSet, ActorError> {
    match inputs.get(port).map(|f| &f.data) {
        Some(FieldData::Particles(p)) => Ok(p),
        Some(_) => Err(ActorError::Fatal(format!(
            "input `{port}` is not particles"
        ))),
        None => Err(ActorError::Fatal(format!("input `{port}` missing"))),
    }
}

pub(crate) fn scalars<'a>(
    inputs: &'a Inputs,
    port: &str,
    n: usize,
) -> Result<Option<&'a [f64]>, ActorError> {
    match inputs.get(port).map(|f| &f.data) {
        Some(FieldData::ScalarOnParticles(v)) if v.len() == n => Ok(Some(v)),
        Some(FieldData::ScalarOnParticles(v)) => Err(ActorError::Fatal(format!(
            "input `{port}` has {} values for {n} particles",
            v.len()
        ))),
        Some(_) => Err(ActorError::Fatal(format!(
            "input `{port}` has the wrong kind"
        ))),
        None => Ok(None),
    }
}

fn vectors<'a>(
    inputs: &'a Inputs,
    port: &str,
    n: usize,
) -> Result<Option<&'a [[f64; 3]]>, ActorError> {
    match inputs.get(port).map(|f| &f.data) {
        Some(FieldData::VectorOnParticles(v)) if v.len() == n => Ok(Some(v)),
        Some(FieldData::VectorOnParticles(v)) => Err(ActorError::Fatal(format!(
            "input `{port}` has {} values for {n} particles",
            v.len()
        ))),
        Some(_) => Err(ActorError::Fatal(format!(
            "input `{port}` has the wrong kind"
        ))),
        None => Ok(None),
    }
}

/// Inverse of a 3×3 matrix, `None` when its determinant is below `tol` times the product of its
/// diagonal magnitudes (ill conditioned).
fn inverse3(m: &[[f64; 3]; 3], tol: f64) -> Option<[[f64; 3]; 3]> {
    let c = |i: usize, j: usize| {
        let (i1, i2) = ((i + 1) % 3, (i + 2) % 3);
        let (j1, j2) = ((j + 1) % 3, (j + 2) % 3);
        m[i1][j1] * m[i2][j2] - m[i1][j2] * m[i2][j1]
    };
    let det = m[0][0] * c(0, 0) + m[0][1] * c(0, 1) + m[0][2] * c(0, 2);
    let scale = (m[0][0] * m[1][1] * m[2][2]).abs();
    if !(det.is_finite() && scale > 0.0 && det.abs() > tol * scale) {
        return None;
    }
    let mut inv = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            inv[i][j] = c(j, i) / det;
        }
    }
    Some(inv)
}

impl Drag {
    fn domain(&self, a: &ParticleSet, b: &ParticleSet, radius: f64) -> DomainBox {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for x in a.positions.iter().chain(&b.positions) {
            for k in 0..3 {
                lo[k] = lo[k].min(x[k]);
                hi[k] = hi[k].max(x[k]);
            }
        }
        for k in 0..3 {
            if self.p.periodic[k] {
                lo[k] = self.p.box_lo[k];
                hi[k] = self.p.box_hi.map_or(lo[k] + 1.0, |h| h[k]);
            } else if !(lo[k].is_finite() && hi[k] > lo[k]) {
                lo[k] = if lo[k].is_finite() { lo[k] } else { 0.0 };
                hi[k] = lo[k] + radius;
            } else {
                hi[k] += 1e-9 * (hi[k] - lo[k]).max(radius);
            }
        }
        DomainBox {
            lo,
            hi,
            periodic: self.p.periodic,
        }
    }
}

impl Coupler for Drag {
    fn ports(&self) -> Ports {
        ports()
    }

    fn max_window(&self) -> f64 {
        self.p.max_window.unwrap_or(f64::INFINITY)
    }

    fn couple(&mut self, inputs: &Inputs, now: Time) -> Result<Vec<(String, Field)>, ActorError> {
        let gas = particles(inputs, "gas_particles")?;
        let grains = particles(inputs, "grains")?;
        let (ng, ns) = (gas.positions.len(), grains.positions.len());
        let rho_g = scalars(inputs, "gas_density", ng)?
            .ok_or_else(|| ActorError::Fatal("input `gas_density` missing".into()))?;
        let p_g = scalars(inputs, "gas_pressure", ng)?
            .ok_or_else(|| ActorError::Fatal("input `gas_pressure` missing".into()))?;
        let m_g = scalars(inputs, "gas_mass", ng)?
            .ok_or_else(|| ActorError::Fatal("input `gas_mass` missing".into()))?;
        let impulse = vectors(inputs, "gas_drag_impulse", ng)?;
        let m_s: Vec<f64> = match scalars(inputs, "grain_mass", ns)? {
            Some(m) => m.to_vec(),
            None => match self.p.grain_particle_mass {
                Some(m) => vec![m; ns],
                None => {
                    return Err(ActorError::Fatal(
                        "drag: bind input `grain_mass` or set params.grain_particle_mass".into(),
                    ))
                }
            },
        };
        if gas.velocities.len() != ng || grains.velocities.len() != ns {
            return Err(ActorError::Fatal(
                "drag: gas and grain particles must carry velocities".into(),
            ));
        }
        let rmax = |p: &ParticleSet| p.radii.iter().copied().fold(0.0, f64::max);
        let h = self.p.smoothing_length.unwrap_or_else(|| {
            (H_OVER_DX * 2.0 * rmax(grains))
                .max(1.3 * 2.0 * rmax(gas))
                .max(1e-12)
        });
        let kernel = CubicSpline::new(h);
        let support = kernel.support();
        let bx = self.domain(gas, grains, support);
        // Index of each grain of the stored exchange in the current set (by id).
        let wt = &self.s.weights;
        let old_grain: Vec<Option<usize>> = if wt.grain_ids == grains.ids {
            (0..ns).map(Some).collect()
        } else {
            let map: HashMap<u64, usize> = grains
                .ids
                .iter()
                .enumerate()
                .map(|(i, &id)| (id, i))
                .collect();
            wt.grain_ids.iter().map(|id| map.get(id).copied()).collect()
        };

        // 2. Drag reaction of the window just ended, and delivery bookkeeping.
        let dt_last = self.s.last.map(|t| (now - t).secs()).unwrap_or(0.0);
        let mut inflight: Vec<[f64; 3]> = vec![[0.0; 3]; ns];
        for &(k, pend, force) in &self.s.inflight {
            if let Some(i) = old_grain.get(k as usize).copied().flatten() {
                for c in 0..3 {
                    inflight[i][c] += pend[c] - force[c] * dt_last;
                }
            }
        }
        if let (Some(j), true) = (impulse, dt_last > 0.0) {
            let gas_now: Vec<Option<usize>> = if wt.gas_ids == gas.ids {
                (0..ng).map(Some).collect()
            } else {
                let map: HashMap<u64, usize> =
                    gas.ids.iter().enumerate().map(|(i, &id)| (id, i)).collect();
                wt.gas_ids.iter().map(|id| map.get(id).copied()).collect()
            };
            for (k, g) in gas_now.iter().enumerate() {
                let Some(g) = *g else { continue };
                let jg = j[g];
                for e in wt.offsets[k]..wt.offsets[k + 1] {
                    if let Some(s) = old_grain[wt.grain[e] as usize] {
                        for c in 0..3 {
                            inflight[s][c] -= jg[c] * wt.w[e];
                        }
                    }
                }
            }
        }

        // 1. Grains → gas.
        let mut cells = CellList::new(bx, support).map_err(|e| {
            ActorError::Fatal(format!(
                "drag: neighbour search: {e} (check box_hi, periodic)"
            ))
        })?;
        cells.bin(&grains.positions);
        // Per gas particle: the grains in its support with `m_s W_gs`, and `∇ρ_b = Σ m_s ∇_g W_gs`.
        let rows: Vec<GasRow> = (0..ng)
            .into_par_iter()
            .with_min_len(256)
            .map(|g| {
                let xg = &gas.positions[g];
                let mut row = Vec::new();
                cells.for_each_candidate(xg, |s| {
                    let d = bx.separation(xg, &grains.positions[s as usize]);
                    let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                    if r2 < support * support {
                        let (w, f) = kernel.w_f(r2);
                        if w > 0.0 {
                            row.push((s, m_s[s as usize] * w, d.map(|c| m_s[s as usize] * c * f)));
                        }
                    }
                });
                row.sort_unstable_by_key(|e| e.0);
                let mut grad = [0.0; 3];
                for e in &row {
                    for c in 0..3 {
                        grad[c] += e.2[c];
                    }
                }
                (row.into_iter().map(|e| (e.0, e.1)).collect(), grad)
            })
            .collect();
        let mut weights = Weights {
            gas_ids: gas.ids.clone(),
            grain_ids: grains.ids.clone(),
            offsets: Vec::with_capacity(ng + 1),
            grain: Vec::new(),
            w: Vec::new(),
        };
        weights.offsets.push(0);
        let (mut kk, mut uu, mut rb, mut eps) = (
            vec![0.0; ng],
            vec![[0.0; 3]; ng],
            vec![0.0; ng],
            vec![1.0; ng],
        );
        let mut eps_grad = vec![[0.0; 3]; ng];
        for (g, (row, grad_rho)) in rows.iter().enumerate() {
            let rho_b: f64 = row.iter().map(|e| e.1).sum();
            if rho_b > 0.0 {
                let mut u = [0.0; 3];
                for &(s, mw) in row {
                    let si = s as usize;
                    let w = mw / rho_b;
                    for c in 0..3 {
                        u[c] += w * (grains.velocities[si][c] + inflight[si][c] / m_s[si]);
                    }
                    weights.grain.push(s);
                    weights.w.push(w);
                }
                let raw = 1.0 - rho_b / self.p.grain_density;
                let e = raw.clamp(MIN_POROSITY, 1.0);
                if e == raw {
                    eps_grad[g] = grad_rho.map(|c| -c / self.p.grain_density);
                }
                let vg = gas.velocities[g];
                let dv = ((vg[0] - u[0]).powi(2) + (vg[1] - u[1]).powi(2) + (vg[2] - u[2]).powi(2))
                    .sqrt();
                kk[g] = match self.p.constant_coefficient {
                    Some(k) => k,
                    None => self.law.coefficient(e, rho_g[g] / e, dv),
                };
                uu[g] = u;
                rb[g] = rho_b;
                eps[g] = e;
            }
            weights.offsets.push(weights.grain.len());
        }

        // 3. Grains → gas mass shares (the partner density) and the pore pressure on the grains,
        //    its counterpart on the gas.
        let mut f_pp = vec![[0.0; 3]; ns];
        let mut f_gas = vec![[0.0; 3]; ng];
        let mut partner_mass = vec![0.0; ng];
        if ng > 0 {
            let mut gcells = CellList::new(bx, support)
                .map_err(|e| ActorError::Fatal(format!("drag: neighbour search: {e}")))?;
            gcells.bin(&gas.positions);
            let pore = self.p.pore_pressure;
            let rho_grain = self.p.grain_density;
            let per_grain: Vec<GrainShare> = (0..ns)
                .into_par_iter()
                .with_min_len(128)
                .map(|s| {
                    let xs = &grains.positions[s];
                    let mut nb: Vec<(u32, f64, [f64; 3])> = Vec::new();
                    gcells.for_each_candidate(xs, |g| {
                        let d = bx.separation(xs, &gas.positions[g as usize]);
                        let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                        if r2 < support * support {
                            let w = kernel.w(r2.sqrt());
                            if w > 0.0 {
                                nb.push((g, w, d));
                            }
                        }
                    });
                    if nb.is_empty() {
                        return (Vec::new(), [0.0; 3]);
                    }
                    nb.sort_unstable_by_key(|e| e.0);
                    let (mut sw, mut sp) = (0.0, 0.0);
                    for &(g, w, _) in &nb {
                        let vol = m_g[g as usize] / rho_g[g as usize];
                        sw += vol * w;
                        sp += vol * w * p_g[g as usize];
                    }
                    // Normalised gas weights V_g W_sg / Σ V W.
                    let shares: Vec<(u32, f64)> = nb
                        .iter()
                        .map(|&(g, w, _)| (g, m_g[g as usize] / rho_g[g as usize] * w / sw))
                        .collect();
                    if !pore {
                        return (shares, [0.0; 3]);
                    }
                    let ps = sp / sw;
                    let mut grad = [0.0; 3];
                    let mut mm = [[0.0; 3]; 3];
                    for &(g, _, d) in &nb {
                        let gi = g as usize;
                        let vol = m_g[gi] / rho_g[gi];
                        let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                        // ∇_s W(x_s − x_g) = d F, d = x_s − x_g.
                        let f = kernel.f(r);
                        for a in 0..3 {
                            grad[a] += vol * (p_g[gi] - ps) * d[a] * f;
                            for b in 0..3 {
                                mm[a][b] += vol * (-d[a]) * d[b] * f;
                            }
                        }
                    }
                    let grad = match inverse3(&mm, 1e-3) {
                        Some(l) => {
                            [0, 1, 2].map(|a| (0..3).map(|b| l[a][b] * grad[b]).sum::<f64>())
                        }
                        None => grad,
                    };
                    let vgrain = m_s[s] / rho_grain;
                    (shares, grad.map(|c| -vgrain * c))
                })
                .collect();
            // Scatter in grain order (deterministic).
            for (s, (shares, f)) in per_grain.iter().enumerate() {
                f_pp[s] = *f;
                for &(g, share) in shares {
                    let gi = g as usize;
                    partner_mass[gi] += m_s[s] * share;
                    for c in 0..3 {
                        f_gas[gi][c] -= f[c] * share;
                    }
                }
            }
        }
        // The partner density of each gas particle is its share of the grains' mass over its
        // volume, so that Σ_g V_g ρ_partner = Σ_s m_s exactly: the two-body relaxation in the gas
        // moves as much grain mass as the grains have (on a lattice the interpolated bulk density
        // differs from mass per volume by the kernel quadrature, 1e-4, which would otherwise
        // show as a 1e-3 DUSTYBOX error over 5 t_s).
        for g in 0..ng {
            rb[g] = if kk[g] > 0.0 {
                partner_mass[g] * rho_g[g] / m_g[g]
            } else {
                0.0
            };
        }

        // Forces on the grains: in-flight drag spread over a window like the last one.
        let mut f_s = f_pp.clone();
        let mut new_inflight = Vec::with_capacity(ns);
        let mut total_inflight = [0.0; 3];
        for s in 0..ns {
            let fd = if dt_last > 0.0 {
                inflight[s].map(|c| c / dt_last)
            } else {
                [0.0; 3]
            };
            for c in 0..3 {
                f_s[s][c] += fd[c];
                total_inflight[c] += inflight[s][c];
            }
            if inflight[s] != [0.0; 3] {
                new_inflight.push((s as u32, inflight[s], fd));
            }
        }
        self.s = State {
            last: Some(now),
            weights,
            inflight: new_inflight,
        };
        let min_eps = eps.iter().copied().fold(1.0, f64::min);
        let max_k = kk.iter().copied().fold(0.0, f64::max);
        let vf = |u: &str, v: Vec<[f64; 3]>| Field::new(u, FieldData::VectorOnParticles(v));
        let sf = |u: &str, v: Vec<f64>| Field::new(u, FieldData::ScalarOnParticles(v));
        Ok(vec![
            ("drag_coefficient".into(), sf("kg/(m^3 s)", kk)),
            ("partner_velocity".into(), vf("m/s", uu)),
            ("partner_density".into(), sf("kg/m^3", rb)),
            ("porosity".into(), sf("1", eps)),
            ("porosity_gradient".into(), vf("1/m", eps_grad)),
            ("gas_force".into(), vf("N", f_gas)),
            ("grain_force".into(), vf("N", f_s)),
            ("grain_pressure_force".into(), vf("N", f_pp)),
            (
                "inflight_momentum".into(),
                Field::new("kg m/s", FieldData::Vector(total_inflight.to_vec())),
            ),
            ("min_porosity".into(), Field::scalar("1", min_eps)),
            (
                "max_drag_coefficient".into(),
                Field::scalar("kg/(m^3 s)", max_k),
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
    let p: DragParams = ctx.parse()?;
    ctx.positive("grain_density", p.grain_density, "kg/m^3")?;
    let permeability = match p.permeability {
        PermeabilityParam::Value(k) => {
            ctx.positive("permeability", k, "m^2")?;
            Permeability::Constant(k)
        }
        PermeabilityParam::Named(PermeabilityName::KozenyCarman) => Permeability::KozenyCarman,
    };
    let law = DragLaw {
        gas_viscosity: p.gas_viscosity,
        grain_diameter: p.grain_diameter,
        permeability,
        switch_porosity: p.switch_porosity,
        blend_width: p.blend_width,
    };
    law.validate().map_err(|(f, m)| ctx.error(f, m))?;
    if let Some(h) = p.smoothing_length {
        ctx.positive("smoothing_length", h, "m")?;
    }
    if let Some(m) = p.grain_particle_mass {
        ctx.positive("grain_particle_mass", m, "kg")?;
    }
    if let Some(k) = p.constant_coefficient {
        ctx.non_negative("constant_coefficient", k, "kg/(m^3 s)")?;
    }
    if let Some(w) = p.max_window {
        ctx.positive("max_window", w, "s")?;
    }
    if p.periodic.iter().any(|&b| b) {
        let Some(hi) = p.box_hi else {
            return Err(ctx.error(
                "box_hi",
                "periodic axes need the domain: set box_hi (and box_lo) to the gas actor's box",
            ));
        };
        for k in 0..3 {
            let len = hi[k] - p.box_lo[k];
            if p.periodic[k] && (len.is_nan() || len <= 0.0) {
                return Err(ctx.error_at(
                    &[Seg::K("box_hi"), Seg::I(k)],
                    "must exceed box_lo on a periodic axis",
                ));
            }
        }
    }
    Ok(Box::new(Drag {
        p,
        law,
        s: State::default(),
    }))
}

pub fn register(reg: &mut Registry) {
    reg.register_coupler(CouplerEntry {
        kind: "drag",
        doc: "gas–grain two-phase coupling: porosity, Darcy / dusty-gas drag (blended at the switch), impulse-conserving reaction, pore-pressure force (ch. 6.2.2)",
        params: PARAMS,
        ports,
        build,
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    /// The published `porosity_gradient` is the derivative of the published `porosity`: against
    /// central differences (step 1e-6 m) at gas points inside and at the edge of a jittered
    /// grain block, to 1e-6 of the gradient's scale.
    #[test]
    fn porosity_gradient_is_the_derivative_of_the_porosity() {
        let p = DragParams {
            grain_density: 2500.0,
            gas_viscosity: d_mu(),
            grain_diameter: d_d(),
            permeability: d_k(),
            switch_porosity: d_switch(),
            blend_width: d_blend(),
            smoothing_length: Some(0.01),
            box_lo: [0.0; 3],
            box_hi: None,
            periodic: [false; 3],
            grain_particle_mass: Some(2e-4),
            pore_pressure: false,
            max_window: None,
            constant_coefficient: None,
        };
        let law = DragLaw {
            gas_viscosity: p.gas_viscosity,
            grain_diameter: p.grain_diameter,
            permeability: Permeability::Constant(2e-10),
            switch_porosity: p.switch_porosity,
            blend_width: p.blend_width,
        };
        let mut seed = 5u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let mut grains = Vec::new();
        for i in 0..8 {
            for j in 0..8 {
                for k in 0..6 {
                    let c = [i as f64, j as f64, k as f64].map(|c| 0.005 * c);
                    grains.push([
                        c[0] + 1e-3 * rnd(),
                        c[1] + 1e-3 * rnd(),
                        c[2] + 1e-3 * rnd(),
                    ]);
                }
            }
        }
        let points = [
            [0.017, 0.021, 0.012],
            [0.02, 0.018, 0.03],
            [0.041, 0.02, 0.013],
        ];
        let particles = |x: Vec<[f64; 3]>| {
            let n = x.len();
            Arc::new(Field::new(
                "m",
                FieldData::Particles(ParticleSet {
                    dim: 3,
                    ids: (0..n as u64).collect(),
                    positions: x,
                    radii: vec![0.0025; n],
                    velocities: vec![[0.0; 3]; n],
                }),
            ))
        };
        let run = |gas: Vec<[f64; 3]>| -> (Vec<f64>, Vec<[f64; 3]>) {
            let n = gas.len();
            let mut inp = Inputs::default();
            inp.set("gas_particles", particles(gas));
            inp.set("grains", particles(grains.clone()));
            let s = |v: f64| Arc::new(Field::new("1", FieldData::ScalarOnParticles(vec![v; n])));
            inp.set("gas_density", s(1.0));
            inp.set("gas_pressure", s(600.0));
            inp.set("gas_mass", s(1e-7));
            let mut d = Drag {
                p: p.clone(),
                law,
                s: State::default(),
            };
            let out = d.couple(&inp, Time::ZERO).unwrap();
            let get = |name: &str| out.iter().find(|(k, _)| k == name).unwrap().1.data.clone();
            match (get("porosity"), get("porosity_gradient")) {
                (FieldData::ScalarOnParticles(e), FieldData::VectorOnParticles(g)) => (e, g),
                _ => panic!("unexpected field kinds"),
            }
        };
        let (eps, grad) = run(points.to_vec());
        let scale = grad.iter().flatten().fold(0.0f64, |m, g| m.max(g.abs()));
        assert!(
            scale > 1.0,
            "the points must see a porosity gradient ({scale} 1/m)"
        );
        assert!(eps.iter().all(|&e| e < 1.0), "{eps:?}");
        let h = 1e-6;
        for k in 0..3 {
            let shifted = |s: f64| {
                points
                    .iter()
                    .map(|x| {
                        let mut y = *x;
                        y[k] += s;
                        y
                    })
                    .collect::<Vec<_>>()
            };
            let (ep, _) = run(shifted(h));
            let (em, _) = run(shifted(-h));
            for g in 0..points.len() {
                let fd = (ep[g] - em[g]) / (2.0 * h);
                assert!(
                    (fd - grad[g][k]).abs() < 1e-6 * scale,
                    "point {g}, axis {k}: {fd} against {}",
                    grad[g][k]
                );
            }
        }
    }
}
