//! The `sph_gas` actor: weakly viscous ideal-gas SPH with fixed walls, a pressure outlet, a jet
//! inlet and the stiff gas–grain drag integrated in closed form inside its sub-steps.
//!
//! Particles carry a kind: fluid (integrated), wall (fixed, Adami et al. 2012 pressure
//! `p_w = (Σ_f p_f W_wf + g·Σ_f ρ_f (x_w − x_f) W_wf)/Σ_f W_wf` with intrinsic ρ_f, density
//! from the inverse equation of state times the Shepard-mean porosity of its fluid neighbours,
//! no-slip velocity `−Σ_f v_f W_wf/Σ_f W_wf` in the viscous term), outlet buffer (below) and
//! inlet buffer (layers above the nozzle exit moving at the jet velocity with the jet density
//! and temperature; a buffer particle that crosses the exit plane becomes fluid and a new one
//! enters at the top).
//!
//! Outlet (open pressure boundary, in the manner of the buffer layers of Tafuni et al. 2018 /
//! Vacondio's open boundaries): `boundary_layers` layers of buffer particles behind each outflow
//! face, starting on the lattice at the ambient state. A buffer particle carries the prescribed
//! (ambient) pressure and density and *moves* with a velocity extrapolated from the interior:
//! every evaluation it takes the kernel-weighted mean of its fluid and buffer neighbours'
//! velocities (itself excluded, so the fluid's velocity propagates through the layers within a
//! few steps: a zero normal gradient), with the outward normal component clamped at ≥ 0. A fluid
//! particle that crosses the face becomes a buffer particle (its mass is counted as having left,
//! `mass_out`); a buffer particle more than `boundary_layers · Δx` behind the face is deleted.
//! Why (issue 6): the previous outlet was a fixed lattice at the ambient state from which fluid
//! was removed only once it crossed the face. Fluid approaching it compressed against the fixed
//! particles (the summation density counts them), was pushed back, and left in bursts — nothing
//! for 0.1 s, then 2.6× the inflow in the Darcy scene, where only 77 % of the inlet flux crossed
//! the bed. A buffer that moves with the fluid keeps the particle spacing across the face
//! continuous, so the gas leaves at the rate it arrives, at the prescribed pressure. Backflow
//! (inward normal velocity) is not supported: the clamp makes the buffer a fixed ambient lattice
//! then, as before (no new buffer particles are created at its outer edge).
//!
//! Buffers in a bed: where an outflow face or the nozzle's exit plane borders a `porous` fill,
//! the buffer holds the pores' gas — its particles carry the fill's porosity ε times the mass
//! and the density of the open-gas buffer (gas per mixture volume, as the fluid there), the
//! jet's `velocity` is then the interstitial speed (superficial mass flux `ε ρ_j v`), and the
//! buffers count as gas, not solid, in the porosity of the equation of state (see
//! [`SphGas::evaluate`]). A bed filling the column from inlet to outlet then starts exactly at the
//! ambient pressure and has no porosity interface for the through-flow to cross (session 5:
//! fixed-mass particles cannot carry a steady flow across one, see `scenarios/gas_darcy.yaml`).
//! Measured (session 5, `scenarios/gas_darcy_bed.yaml`: a 5 cm bed filling the column,
//! `q` = 0.01 m/s): the bed's flux is the inlet's to 0–1.3 % from 0.05 s to 0.12 s, but the
//! slope is 4–11 % above Darcy and the flow breaks up after 0.13 s, so no check uses it yet
//! (see that scene's header).
//!
//! Per step, on fluid particles:
//! - density by summation `ρ_a = Σ_b m_b W_ab` (self included; walls count with mass
//!   `ρ_w V₀`), the gas density per mixture volume; the equation of state uses the intrinsic
//!   density `ρ_a/ε_a` with the porosity `ε_a` handed in by the drag coupler (1 without grains):
//!   isothermal `p = (ρ/ε) R T/M`, adiabatic `p = (γ − 1)(ρ/ε) u`;
//! - acceleration `a_a = −Σ_b m_b (p̂_a/ρ_a² + p̂_b/ρ_b² + Π_ab) ∇_a W_ab + Σ_b m_b (μ_a + μ_b)
//!   r_ab² F_ab v_ab/(ρ_a ρ_b (r_ab² + 0.01 h²)) + g + F_ext/m_a` (symmetric pressure form; Morris
//!   et al. 1997 laminar viscosity, `x_ab·∇_a W_ab = r² F`; `Π_ab` Monaghan's artificial
//!   viscosity, off by default); every pair term is antisymmetric, so momentum is conserved to
//!   round-off in a periodic box. `p̂ = p − p_amb`: the ambient pressure is subtracted (its
//!   gradient is zero, and every pair term stays antisymmetric) so that the ambient lattice is an
//!   exact rest state and the lattice instability of SPH under pressure is driven by the
//!   deviation only (see [`GAS_H_OVER_DX`]);
//! - options (off by default; [`super::params::PressureGradient`], `shifting`): the pressure
//!   part by the kernel-corrected difference form `−(1/ρ_a) L_a Σ_b V_b (p_b − p_a) ∇_a W_ab`
//!   (exact for linear p, not pairwise antisymmetric), and particle shifting after each step;
//! - adiabatic energy `du_a/dt = (p_a/ρ_a²) Σ_b m_b v_ab·∇_a W_ab + ½ Σ_b m_b Π_ab v_ab·∇_a W_ab`
//!   (the Morris viscous heating is neglected: at μ_g = 10 µPa·s it is below 1e-4 of the pdV work
//!   in the scenes here). With the ambient offset in the momentum equation and the full pressure
//!   here, the conserved total is `KE + U + p_amb Σ m/ρ`, not `KE + U` (the particles' volume
//!   `Σ m/ρ` of a summation density moves at second order in a wave's amplitude; the unit test
//!   `sound_travels_at_the_isothermal_or_the_adiabatic_speed` closes it to 0.0075 of a sound
//!   wave's energy, where `KE + U` alone moves by 0.216 of it).
//!
//! Time integration: kick–drift–kick velocity Verlet whose two half kicks are the closed-form
//! two-body relaxation of [`super::relax`] against each particle's granular partner (drag
//! coefficient K, partner velocity and bulk density frozen at the window start, the partner's
//! velocity evolving with the reaction inside the window). The step is therefore set by CFL and
//! the viscous limit only, `Δt = min(cfl h/(c + |v| + 1.2(α c + β|v|)), cfl (h/|a|)^½,
//! 0.125 ρ h²/μ)`, never by the drag stopping time. The drag impulse `m (Δv − a τ)` of every
//! half kick is summed over the window and published (`drag_impulse`); the drag coupler hands the
//! opposite to the grains.
//!
//! The porosity of the equation of state is frozen at the window start unless
//! `porosity_advection: true` and the input `porosity_gradient` (the drag coupler's `∇ε`,
//! matched by name) is there: then each particle carries
//! `ε_a(t) = ε_a(t₀) + (x_a(t) − x_a(t₀))·∇ε_a(t₀)` through the window, the granular field
//! being frozen but the particle moving through it. Why (issue 6, session 9): with ε frozen,
//! a particle that moves into a bed keeps the porosity of where the window found it, so at
//! every window start its equation-of-state pressure jumps by `p δε/ε` (δε = v Δt ∇ε; about
//! 0.8 % of p at a face of `gas_fluidisation`, 20 Pa). The diagnostic ports showed it: the
//! window-mean pair pressure force on the gas between the probes (`pressure_impulse`, 89–98 Pa
//! over 0.11–0.15 s) exceeds its value at the window ends (`pressure_force`, 75–80 Pa) by
//! 17–20 %, while the grains receive the window mean (`grains.total_force` 90–96 Pa); the
//! probes sample the ends. Windows of 0.2 ms instead of 1 ms remove the gap (`dp_pairs` =
//! `f_bed` within 0.5 Pa over 0.11–0.15 s, probes 0.90–0.94 of the bed force) and move the fluidisation plateau
//! from 64.0 to 89.1 Pa against the 80.2 Pa weight; `porosity_advection: true` at 1 ms gives
//! 89.5 Pa. But `gas_darcy` then fails (slope 1780 against 1975 Pa/m with the advection, the bed
//! carrying 0.81 of the inlet's flux; 1688 and 0.76 with 0.2 ms windows, 1707 and 0.76 with
//! both), so it is off by default: the Darcy
//! pass partly rested on this lag.
//!
//! Probes (`probe_window_mean`, issue 6, session 27): the port `probe_pressure` samples the
//! window end by default; with the option it is each probe's mean over the window (trapezoidal
//! over the sub-steps, from the window start after its re-evaluation), the same time base as
//! the window-mean force the grains receive. Measured (one thread, `RAYON_NUM_THREADS=1
//! GRAINFLOW_GAS_OVERRIDES="actors[0].params.probe_window_mean=true"` on the ignored tests of
//! `tests/gas_validation.rs`): `fluidisation_threshold` reads 75.2 Pa at lift-off against the
//! 80.2 Pa weight (**0.937**; 67.4 Pa, 0.841, at the window ends; the dynamics unchanged, the
//! grains' force 79.7 Pa either way), 31 s; with `porosity_advection: true` as well 72.4 Pa
//! (0.903, the grains' force at lift-off 76.2 Pa); over 0.06–0.07 s of
//! `fluidisation_momentum_budget` the window-mean drop is 65.5 Pa while the window-mean pair
//! force on the gas between the probe planes is 72.7 Pa and the grains get 70.5 Pa, so about
//! 10 % of the remaining gap is the particles' pressure against the stress their pairs
//! transmit. `darcy_pressure_gradient` with it: slope **2163** against Darcy's 1971 Pa/m
//! (+9.7 %; 1973.3 at the window ends), the bed carrying 0.918 of the inlet's flux (Darcy with
//! the bed's own flux: 1808 Pa/m): inside the bed the window-mean pressure gradient is about
//! 10 % above its window-end value, the transients the frozen porosity starts at each window,
//! so gas 2's pass at the window ends is partly a sampling coincidence. Off by default: the
//! checks read the window ends, as before.
//!
//! Diagnostic ports (issue 6): `plane_stress` (the pair pressure force's momentum flux across
//! the `stress_planes`), `pressure_force` (each particle's pair pressure force at the last
//! evaluation) and `pressure_impulse` (its impulse over the window); by the pairs' antisymmetry
//! the difference of two planes' stresses is the `pressure_force` of the particles between them
//! (unit test `plane_stress_difference_is_the_pressure_force_between_the_planes`).

use super::params::{
    validate, BufferPressure, EnergyModel, GasDensity, GasKernel, PorousFill, PressureGradient,
    PressureOffset, SphGasParams, GAS_CONSTANT,
};
use super::relax::relax;
use crate::boundary::{lattice, Wall};
use crate::kernel::{AnyKernel, CubicSpline, Kernel, WendlandC2};
use crate::neighbors::{CellList, DomainBox, NeighborList};
use crate::pairs::PairKernel;
use crate::params::ParamError;
use grainflow_runtime::{
    actor::{decode_state, encode_state},
    adaptive_substep,
    par::nan_min,
    ActorError, AdvanceReport, Field, FieldData, FieldKind, Inputs, ParticleSet, PortSpec, Ports,
    SubSteps, Time, Window,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Particle kinds.
pub const FLUID: u8 = 0;
pub const WALL: u8 = 1;
pub const OUTLET: u8 = 2;
pub const INLET: u8 = 3;

pub use crate::stability::CFL_BREACH_FACTOR;

/// Neighbour-list skin as a fraction of dx.
///
/// Measured (issue 6, session 29, `rocket_plume_coarse`'s first 3 ms on one thread, the gas
/// actor's debug event): the list is rebuilt at nearly every sub-step because the gas leaving
/// the nozzle at 10× the ambient density expands to about 330 m/s (`|v_x|` 170–220, `v_z` −180
/// to −255 m/s just below the exit), which at the CFL step moves it 0.2–0.39 Δx per sub-step.
/// A larger skin (the 0.1 m y period caps it here; tried with that check relaxed, 0.6 / 0.8 /
/// 1.2 Δx) cut the rebuilds from about 24 to 15–18 / 12–17 / 11–15 per window, half of the
/// rest forced by the inlet's and outlet's set changes, but the evaluation over the longer
/// lists cost more than the search saved (search + evaluation 0.51 s per window at 0.39 Δx,
/// 0.50–0.65 at 0.6, 0.52–0.67 at 0.8, 0.63–0.75 at 1.2; `plume_ab 0.005` 13.0 / 13.1 s against
/// 14.5 / 18.0 s at 0.8 Δx, the same bits). So 0.39 it stays.
pub const SKIN_OVER_DX: f64 = 0.39;

/// Smoothing length over lattice spacing for the gas. A simple cubic lattice of an SPH gas under
/// pressure is linearly unstable with the cubic spline at the granular actor's h = 1.2 Δx
/// (Morris 1996; measured here: a periodic lattice at rest grows round-off at 2100 s⁻¹ with
/// c = 50 m/s, Δx = 1 cm, to |v| ≈ 0.13 c); at 1.3 Δx the growth is 550 s⁻¹. Together with the
/// background-pressure form of the momentum equation (below) the ambient lattice is exactly at
/// rest and the remaining drive is the pressure deviation only.
pub const GAS_H_OVER_DX: f64 = 1.3;

/// Smallest porosity the equation of state accepts (a gas particle inside a fully packed region).
pub const MIN_POROSITY: f64 = 0.05;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct State {
    t: Time,
    steps: u64,
    x: Vec<[f64; 3]>,
    v: Vec<[f64; 3]>,
    /// Non-drag acceleration without the external force (m/s²).
    a: Vec<[f64; 3]>,
    /// The grains' share `(1 − ε) a_p` of the SPH pressure acceleration `a_p` with
    /// `pore_pressure: true` (handed to the grains with the drag impulse; zero otherwise).
    #[serde(default)]
    a_pore: Vec<[f64; 3]>,
    rho: Vec<f64>,
    p: Vec<f64>,
    /// Specific internal energy (J/kg; adiabatic model).
    e: Vec<f64>,
    de: Vec<f64>,
    m: Vec<f64>,
    kind: Vec<u8>,
    ids: Vec<u64>,
    next_id: u64,
    /// Drag impulse on each particle over the last window (N s).
    impulse: Vec<[f64; 3]>,
    /// Impulse of the full pair pressure force on each particle over the last window (N s; the
    /// port `pressure_impulse`, a diagnostic: before the `pore_pressure` split).
    #[serde(default)]
    p_impulse: Vec<[f64; 3]>,
    /// Each probe's pressure averaged over the last window (`probe_window_mean`; empty
    /// otherwise or before the first window).
    #[serde(default)]
    probe_mean: Vec<f64>,
    dt_stable: f64,
    /// Fluid particles that left through outflow faces (became outlet buffer particles).
    removed: u64,
    /// Fluid particles injected by the nozzle.
    injected: u64,
    /// Mass that left through outflow faces (kg) and entered through the nozzle.
    mass_out: f64,
    mass_in: f64,
    /// `density: continuity`: the fluid densities have been started at `ε ρ_amb`.
    #[serde(default)]
    density_started: bool,
}

/// Per-particle coupling inputs of the current window.
#[derive(Clone, Debug, Default)]
struct Coupling {
    k: Vec<f64>,
    partner_u: Vec<[f64; 3]>,
    partner_rho: Vec<f64>,
    eps: Vec<f64>,
    /// `∇ε` at the window start (input `porosity_gradient`; zero without it) and the positions
    /// it was taken at: the porosity follows each particle through the frozen granular field,
    /// `ε_a(t) = ε_a(t₀) + (x_a(t) − x_a(t₀))·∇ε_a(t₀)` (see [`SphGas::evaluate`]).
    eps_grad: Vec<[f64; 3]>,
    x0: Vec<[f64; 3]>,
    force: Vec<[f64; 3]>,
}

impl Coupling {
    fn resize(&mut self, n: usize) {
        self.k.resize(n, 0.0);
        self.partner_u.resize(n, [0.0; 3]);
        self.partner_rho.resize(n, 0.0);
        self.eps.resize(n, 1.0);
        self.eps_grad.resize(n, [0.0; 3]);
        self.x0.resize(n, [0.0; 3]);
        self.force.resize(n, [0.0; 3]);
    }
    fn clear(&mut self, n: usize) {
        self.k.clear();
        self.partner_u.clear();
        self.partner_rho.clear();
        self.eps.clear();
        self.eps_grad.clear();
        self.x0.clear();
        self.force.clear();
        self.resize(n);
    }
}

/// Nozzle geometry resolved from the parameters.
#[derive(Clone, Copy, Debug)]
struct Jet {
    exit_z: f64,
    lo: [f64; 2],
    hi: [f64; 2],
    velocity: f64,
    rho: f64,
    e: f64,
    p: f64,
    mass: f64,
    start: f64,
    /// Ramp time (s) of the speed from 0 to `velocity` after `start` (0: a step).
    ramp: f64,
    /// Buffer depth (m): `layers` spacings.
    depth: f64,
    /// Buffer pressure from the fluid next to it (zero gradient) instead of the jet's own.
    extrapolated: bool,
    /// Porosity of the `porous` fill just inside the exit plane (1 in the open): the buffer
    /// feeds the pores there, so its particles carry `porosity` times the jet's mass and
    /// density (gas mass per mixture volume), and `velocity` is the interstitial speed.
    porosity: f64,
}

impl Jet {
    /// The buffer's (downward) speed at time `t`: 0 before `start`, then a linear rise over
    /// `ramp` to `velocity`.
    fn speed_at(&self, t: f64) -> f64 {
        if t < self.start {
            0.0
        } else if self.ramp > 0.0 {
            self.velocity * ((t - self.start) / self.ramp).min(1.0)
        } else {
            self.velocity
        }
    }
}

/// The SPH gas actor.
pub struct SphGas {
    prm: SphGasParams,
    dx: f64,
    h: f64,
    kernel: AnyKernel,
    w0: f64,
    m0: f64,
    rho_amb: f64,
    p_amb: f64,
    e_amb: f64,
    /// Isothermal sound speed squared `R T/M` (J/kg).
    c2_iso: f64,
    bx: DomainBox,
    cells: CellList,
    list: NeighborList,
    list_valid: bool,
    x_build: Vec<[f64; 3]>,
    skin: f64,
    pk: PairKernel,
    /// Outflow faces: (axis, upper, plane).
    outflow: Vec<(usize, bool, f64)>,
    jet: Option<Jet>,
    cp: Coupling,
    /// Porosity of the equation of state, `1 − (1 − ε)/θ` with ε the input porosity and θ the
    /// fluid coverage of the particle's kernel (see [`SphGas::evaluate`]); 1 for non-fluid.
    eps_eos: Vec<f64>,
    /// The full pair pressure force `m_a fp_a` of every particle at the last evaluation (before
    /// the `pore_pressure` split; zero for non-fluid), for the port `pressure_force`.
    pressure_force: Vec<[f64; 3]>,
    /// Velocity used for each neighbour in the viscous term (walls: no slip; outlets: Shepard).
    vvis: Vec<[f64; 3]>,
    rebuilds: u64,
    /// Wall seconds in neighbour search and in evaluation (density, boundaries, forces).
    wall: [f64; 2],
    /// `density: continuity`: the step of the pending density update (set by [`SphGas::step`]
    /// after the drift, consumed by the next evaluation; 0 at a window start).
    cont_dt: f64,
    /// `density: continuity`: the first window's inputs have been read (see
    /// [`SphGas::continuity_density`]).
    cont_start: bool,
    s: State,
}

fn eos_pressure(model: EnergyModel, c2: f64, gamma: f64, rho_intr: f64, e: f64) -> f64 {
    match model {
        EnergyModel::Isothermal => c2 * rho_intr,
        EnergyModel::Adiabatic => (gamma - 1.0) * rho_intr * e,
    }
}

/// Porosity of the `porous` fill block holding `x` (1 outside every block).
fn fill_porosity(prm: &SphGasParams, x: &[f64; 3]) -> f64 {
    prm.porous
        .iter()
        .find(|r| (0..3).all(|a| x[a] >= r.lo[a] && x[a] < r.hi[a]))
        .map_or(1.0, |r| r.porosity)
}

/// Sites of a `porous_fill: sparse` block (see [`PorousFill`]): `n_x × n_y` columns tiling the
/// block's x–y extent at the spacing nearest to `Δx ε^(−1/3)` (so that a block spanning a
/// periodic axis stays periodic), and layers in z at the spacing `Δx³/(ε s_x s_y)` that gives
/// the number density `ε/Δx³` exactly, as many as fit the block's height (rounded), centred in
/// it. Decision: the interior density is exact and the block's faces move by at most half a
/// layer (under h); rounding the total count instead put the fluidisation bed's pores 7 % below
/// the ambient mass (216 sites for 233), whose inflow dominated the first 50 ms.
fn sparse_block(prm: &SphGasParams, r: &super::params::PorousRegion) -> Vec<[f64; 3]> {
    let lo = [0, 1, 2].map(|a| r.lo[a].max(prm.box_lo[a]));
    let hi = [0, 1, 2].map(|a| r.hi[a].min(prm.box_hi[a]));
    let len = [0, 1, 2].map(|a| (hi[a] - lo[a]).max(0.0));
    let s = prm.dx * r.porosity.powf(-1.0 / 3.0);
    let nx = ((len[0] / s).round() as usize).max(1);
    let ny = ((len[1] / s).round() as usize).max(1);
    let (sx, sy) = (len[0] / nx as f64, len[1] / ny as f64);
    let sz = prm.dx.powi(3) / (r.porosity * sx * sy);
    let nz = ((len[2] / sz).round() as usize).max(1);
    let z0 = lo[2] + 0.5 * (len[2] - nz as f64 * sz);
    let mut out = Vec::with_capacity(nx * ny * nz);
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                out.push([
                    lo[0] + (i as f64 + 0.5) * sx,
                    lo[1] + (j as f64 + 0.5) * sy,
                    z0 + (k as f64 + 0.5) * sz,
                ]);
            }
        }
    }
    out
}

/// The point of the box nearest to `x` among the lattice sites' extent (a boundary particle's
/// interior neighbour, for the porosity of the fill next to it).
fn inside_point(prm: &SphGasParams, x: &[f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|a| x[a].clamp(prm.box_lo[a] + 0.5 * prm.dx, prm.box_hi[a] - 0.5 * prm.dx))
}

/// Whether `x` lies more than `by` behind the outflow face `(axis, upper, plane)`.
fn beyond(&(a, up, plane): &(usize, bool, f64), x: &[f64; 3], by: f64) -> bool {
    if up {
        x[a] >= plane + by
    } else {
        x[a] < plane - by
    }
}

fn retain_by<T>(v: &mut Vec<T>, keep: &[bool]) {
    let mut i = 0;
    v.retain(|_| {
        let k = keep[i];
        i += 1;
        k
    });
}

impl SphGas {
    pub fn new(prm: SphGasParams) -> Result<SphGas, ParamError> {
        let lay = validate(&prm)?;
        let dx = prm.dx;
        let h = prm.h_over_dx() * dx;
        let kernel = match prm.kernel {
            GasKernel::CubicSpline => AnyKernel::CubicSpline(CubicSpline::new(h)),
            GasKernel::WendlandC2 => AnyKernel::WendlandC2(WendlandC2::new(h)),
        };
        let rho_amb = prm.ambient_density();
        let m0 = rho_amb / kernel.lattice_sum(dx);
        let c2_iso = GAS_CONSTANT * prm.temperature / prm.molar_mass;
        let e_of_t = |t: f64| GAS_CONSTANT * t / (prm.molar_mass * (prm.gamma - 1.0));
        let e_amb = e_of_t(prm.temperature);
        let layers = prm.boundary_layers;
        let jet = prm.nozzle.as_ref().map(|n| {
            let c = n.center.unwrap_or([
                0.5 * (prm.box_lo[0] + prm.box_hi[0]),
                0.5 * (prm.box_lo[1] + prm.box_hi[1]),
            ]);
            let depth_y = n.depth.unwrap_or(prm.box_hi[1] - prm.box_lo[1]);
            let rho = n.density.unwrap_or(rho_amb);
            let t = n.temperature.unwrap_or(prm.temperature);
            let e = e_of_t(t);
            let exit_z = n.height.unwrap_or(prm.box_hi[2]);
            let porosity = fill_porosity(&prm, &[c[0], c[1], exit_z - 0.5 * dx]);
            let p = match prm.energy {
                EnergyModel::Isothermal => rho * GAS_CONSTANT * t / prm.molar_mass,
                EnergyModel::Adiabatic => (prm.gamma - 1.0) * rho * e,
            };
            Jet {
                exit_z,
                lo: [c[0] - 0.5 * n.width, c[1] - 0.5 * depth_y],
                hi: [c[0] + 0.5 * n.width, c[1] + 0.5 * depth_y],
                velocity: n.velocity,
                rho,
                e,
                p,
                mass: m0 * rho / rho_amb * porosity,
                start: n.start,
                ramp: n.ramp,
                depth: layers as f64 * dx,
                extrapolated: n.buffer_pressure == BufferPressure::Extrapolated,
                porosity,
            }
        });
        let in_jet_xy = |x: &[f64; 3], j: &Jet| {
            x[0] >= j.lo[0] && x[0] < j.hi[0] && x[1] >= j.lo[1] && x[1] < j.hi[1]
        };
        let (mut x, mut kind, mut m) = (Vec::new(), Vec::new(), Vec::new());
        let c = lay.cells;
        let sparse = prm.porous_fill == PorousFill::Sparse;
        for k in 0..c[2] {
            for j in 0..c[1] {
                for i in 0..c[0] {
                    let p = [
                        prm.box_lo[0] + (i as f64 + 0.5) * dx,
                        prm.box_lo[1] + (j as f64 + 0.5) * dx,
                        prm.box_lo[2] + (k as f64 + 0.5) * dx,
                    ];
                    if let Some(jt) = &jet {
                        if in_jet_xy(&p, jt) && p[2] >= jt.exit_z && p[2] < jt.exit_z + jt.depth {
                            continue;
                        }
                    }
                    let eps = fill_porosity(&prm, &p);
                    if sparse && eps < 1.0 {
                        continue;
                    }
                    x.push(p);
                    kind.push(FLUID);
                    m.push(m0 * eps);
                }
            }
        }
        if sparse {
            for r in &prm.porous {
                for p in sparse_block(&prm, r) {
                    x.push(p);
                    kind.push(FLUID);
                    m.push(m0);
                }
            }
        }
        // Walls and outlets: lattice layers behind their faces (corners to the deepest face).
        let mut faces: Vec<Wall> = Vec::new();
        let mut face_kind = Vec::new();
        let sides = lay.walls.iter().map(|s| (s, WALL));
        for (&(axis, upper), k) in sides.chain(lay.outflow.iter().map(|s| (s, OUTLET))) {
            faces.push(Wall {
                axis,
                upper,
                plane: if upper {
                    prm.box_hi[axis]
                } else {
                    prm.box_lo[axis]
                },
                velocity: [0.0; 3],
            });
            face_kind.push(k);
        }
        let bl = lattice(prm.box_lo, c, dx, layers, &faces);
        for (i, p) in bl.positions.iter().enumerate() {
            if let Some(jt) = &jet {
                if in_jet_xy(p, jt) && p[2] >= jt.exit_z - 1e-12 {
                    continue;
                }
            }
            x.push(*p);
            let k = face_kind[bl.wall[i] as usize];
            kind.push(k);
            // A wall or an outlet under (or beside) a porous fill carries the fill's porosity
            // (for a wall the evaluation rescales it later, `m = m0 ρ_w/ρ_amb` times the fluid's
            // porosity): the pores' gas next to it starts at the ambient intrinsic density, and
            // an outlet under a bed holds the pores' gas, not full-density gas (which raised the
            // pores' summation density and blocked the outflow).
            m.push(m0 * fill_porosity(&prm, &inside_point(&prm, p)));
        }
        // Inlet buffer layers above the exit plane, on the lattice's x-y sites.
        if let Some(jt) = &jet {
            for k in 0..layers {
                for j in 0..c[1] {
                    for i in 0..c[0] {
                        let p = [
                            prm.box_lo[0] + (i as f64 + 0.5) * dx,
                            prm.box_lo[1] + (j as f64 + 0.5) * dx,
                            jt.exit_z + (k as f64 + 0.5) * dx,
                        ];
                        if in_jet_xy(&p, jt) {
                            x.push(p);
                            kind.push(INLET);
                            m.push(jt.mass);
                        }
                    }
                }
            }
        }
        let n = x.len();
        let mut lo = prm.box_lo;
        let mut hi = prm.box_hi;
        let ext = (layers as f64 + 1.0) * dx;
        for k in 0..3 {
            if !prm.periodic[k] {
                lo[k] -= ext;
                hi[k] += ext;
            }
        }
        let bx = DomainBox {
            lo,
            hi,
            periodic: prm.periodic,
        };
        let skin = SKIN_OVER_DX * dx;
        let cells = CellList::new(bx, kernel.support() + skin).map_err(|e| ParamError {
            field: "dx",
            msg: format!("neighbour search: {e}"),
        })?;
        let outflow = lay
            .outflow
            .iter()
            .map(|&(a, u)| (a, u, if u { prm.box_hi[a] } else { prm.box_lo[a] }))
            .collect();
        let v0 = prm.velocity;
        let v: Vec<[f64; 3]> = kind
            .iter()
            .map(|&k| if k == FLUID { v0 } else { [0.0; 3] })
            .collect();
        let e: Vec<f64> = kind
            .iter()
            .map(|&k| {
                if k == INLET {
                    jet.map_or(e_amb, |j| j.e)
                } else {
                    e_amb
                }
            })
            .collect();
        let s = State {
            t: Time::ZERO,
            steps: 0,
            x,
            v,
            a: vec![[0.0; 3]; n],
            a_pore: vec![[0.0; 3]; n],
            // The ambient density; outlet buffers carry it per mixture volume of the fill next
            // to them (superficial, as their masses), the initial inlet buffer that of the pores
            // it feeds until it converts (fluid and walls are evaluated before the first step).
            rho: m
                .iter()
                .zip(&kind)
                .map(|(mi, &k)| match (k, &jet) {
                    (INLET, Some(j)) => rho_amb * j.porosity,
                    (OUTLET, _) => rho_amb * mi / m0,
                    _ => rho_amb,
                })
                .collect(),
            p: vec![prm.pressure; n],
            e,
            de: vec![0.0; n],
            m,
            kind,
            ids: (0..n as u64).collect(),
            next_id: n as u64,
            impulse: vec![[0.0; 3]; n],
            p_impulse: vec![[0.0; 3]; n],
            probe_mean: Vec::new(),
            dt_stable: 0.0,
            removed: 0,
            injected: 0,
            mass_out: 0.0,
            mass_in: 0.0,
            density_started: false,
        };
        let mut me = SphGas {
            dx,
            h,
            kernel,
            w0: kernel.w(0.0),
            m0,
            rho_amb,
            p_amb: prm.pressure,
            e_amb,
            c2_iso,
            bx,
            cells,
            list: NeighborList::default(),
            list_valid: false,
            x_build: Vec::new(),
            skin,
            pk: PairKernel::default(),
            outflow,
            jet,
            cp: Coupling::default(),
            eps_eos: Vec::new(),
            pressure_force: Vec::new(),
            vvis: vec![[0.0; 3]; n],
            rebuilds: 0,
            wall: [0.0; 2],
            cont_dt: 0.0,
            cont_start: false,
            prm,
            s,
        };
        me.cp.clear(n);
        me.refresh_neighbors();
        // Porous fill regions start at the porosity their own density sum implies (the coupler
        // replaces it from the grains at the first exchange): `ε_a = Σ_b m_b W_ab / Σ_b m_b° W_ab`
        // with `m_b°` the mass particle b would carry without grains. Then `ρ_a/ε_a` is the
        // ambient density on the initial lattice, also across the fill's edge, so the gas starts
        // at the ambient pressure everywhere (the per-particle fill fraction `m/m0`, used before,
        // put the gas just inside a bed's surface at 1.14 × ambient: 686 Pa for 600 Pa in the
        // plume scene).
        me.pk.compute(&me.list, &me.s.x, &me.bx, &me.kernel);
        // (The inlet buffer's mass without grains: the jet's, before its porosity.)
        let jet_mass = me.jet.map_or(me.m0, |j| j.mass / j.porosity);
        let m_ref = |b: usize| {
            if me.s.kind[b] == INLET {
                jet_mass
            } else {
                me.m0
            }
        };
        for a in 0..n {
            if me.s.kind[a] != FLUID {
                continue;
            }
            let (mut num, mut den) = (me.s.m[a] * me.w0, m_ref(a) * me.w0);
            // Fluid share of the kernel (lattice volumes): stored as the coupler would hand it
            // in, truncated where the fluid stops (see the porosity of the equation of state in
            // `evaluate`).
            let (mut wf, mut wa) = (me.w0, me.w0);
            for en in me.list.range(a) {
                let b = me.list.indices[en] as usize;
                let w = me.pk.w[en];
                num += me.s.m[b] * w;
                den += m_ref(b) * w;
                wa += w;
                let gas = match me.s.kind[b] {
                    FLUID => true,
                    WALL => false,
                    _ => fill_porosity(&me.prm, &inside_point(&me.prm, &me.s.x[b])) < 1.0,
                };
                if gas {
                    wf += w;
                }
            }
            // Sparse fill: every particle carries its ambient mass, the sum is ε ρ_amb.
            let eps = if me.prm.porous_fill == PorousFill::Sparse {
                num / me.rho_amb
            } else {
                num / den
            };
            me.cp.eps[a] = (1.0 - (1.0 - eps) * wf / wa).clamp(MIN_POROSITY, 1.0);
        }
        me.evaluate();
        me.s.dt_stable = me.compute_stable_dt();
        if !(me.s.dt_stable.is_finite() && me.s.dt_stable > 0.0) {
            return Err(ParamError {
                field: "dx",
                msg: "the initial gas state has no finite stable step".into(),
            });
        }
        Ok(me)
    }

    pub fn params(&self) -> &SphGasParams {
        &self.prm
    }
    pub fn time(&self) -> Time {
        self.s.t
    }
    pub fn steps(&self) -> u64 {
        self.s.steps
    }
    pub fn positions(&self) -> &[[f64; 3]] {
        &self.s.x
    }
    pub fn velocities(&self) -> &[[f64; 3]] {
        &self.s.v
    }
    pub fn velocities_mut(&mut self) -> &mut [[f64; 3]] {
        &mut self.s.v
    }
    pub fn densities(&self) -> &[f64] {
        &self.s.rho
    }
    pub fn pressures(&self) -> &[f64] {
        &self.s.p
    }
    pub fn masses(&self) -> &[f64] {
        &self.s.m
    }
    pub fn kinds(&self) -> &[u8] {
        &self.s.kind
    }
    pub fn stable_dt(&self) -> f64 {
        self.s.dt_stable
    }
    pub fn smoothing_length(&self) -> f64 {
        self.h
    }
    pub fn ambient_density(&self) -> f64 {
        self.rho_amb
    }
    pub fn rebuilds(&self) -> u64 {
        self.rebuilds
    }
    /// Number of fluid particles.
    pub fn n_fluid(&self) -> usize {
        self.s.kind.iter().filter(|&&k| k == FLUID).count()
    }
    /// Mass that left through outflow faces and entered through the nozzle so far (kg).
    pub fn mass_flux(&self) -> (f64, f64) {
        (self.s.mass_out, self.s.mass_in)
    }
    /// Sound speed squared of particle `i` with respect to the gas density per mixture volume.
    /// Sound speed of the ambient gas (m/s).
    fn sound_amb(&self) -> f64 {
        match self.prm.energy {
            EnergyModel::Isothermal => self.c2_iso.sqrt(),
            EnergyModel::Adiabatic => (self.prm.gamma * self.p_amb / self.rho_amb).sqrt(),
        }
    }

    fn sound2(&self, i: usize) -> f64 {
        match self.prm.energy {
            EnergyModel::Isothermal => {
                let eps = self.eps_eos.get(i).or(self.cp.eps.get(i));
                self.c2_iso / eps.copied().unwrap_or(1.0)
            }
            EnergyModel::Adiabatic => self.prm.gamma * self.s.p[i] / self.s.rho[i],
        }
    }

    /// Total momentum of the fluid particles (kg m/s), deterministic.
    pub fn momentum(&self) -> [f64; 3] {
        let (m, v, k) = (&self.s.m, &self.s.v, &self.s.kind);
        let n = m.len();
        [0, 1, 2].map(|c| {
            grainflow_runtime::par::sum(n, |i| if k[i] == FLUID { m[i] * v[i][c] } else { 0.0 })
        })
    }

    /// Internal energy `Σ m_a u_a` of the fluid particles (J; the adiabatic model's `u`).
    pub fn internal_energy(&self) -> f64 {
        let (m, e, k) = (&self.s.m, &self.s.e, &self.s.kind);
        grainflow_runtime::par::sum(m.len(), |i| if k[i] == FLUID { m[i] * e[i] } else { 0.0 })
    }

    pub fn kinetic_energy(&self) -> f64 {
        let (m, v, k) = (&self.s.m, &self.s.v, &self.s.kind);
        grainflow_runtime::par::sum(m.len(), |i| {
            if k[i] == FLUID {
                0.5 * m[i] * (v[i][0] * v[i][0] + v[i][1] * v[i][1] + v[i][2] * v[i][2])
            } else {
                0.0
            }
        })
    }

    /// Wall seconds spent in neighbour search and in evaluation so far.
    pub fn wall_split(&self) -> [f64; 2] {
        self.wall
    }

    fn refresh_neighbors(&mut self) {
        let _s = tracing::trace_span!("gas_neighbors").entered();
        let t0 = std::time::Instant::now();
        self.cells.bin(&self.s.x);
        self.list = NeighborList::build(&self.cells, self.kernel.support() + self.skin);
        self.x_build.clear();
        self.x_build.extend_from_slice(&self.s.x);
        self.list_valid = true;
        self.rebuilds += 1;
        self.wall[0] += t0.elapsed().as_secs_f64();
    }

    fn maybe_refresh(&mut self) {
        let keep = self.list_valid
            && self.x_build.len() == self.s.x.len()
            && !crate::stability::skin_exceeded(&self.bx, &self.s.x, &self.x_build, self.skin);
        if !keep {
            self.refresh_neighbors();
        }
    }

    /// Density, pressure, boundary states and the non-drag acceleration at the current state.
    fn evaluate(&mut self) {
        let _s = tracing::trace_span!("gas_evaluate").entered();
        let t0 = std::time::Instant::now();
        self.pk
            .compute(&self.list, &self.s.x, &self.bx, &self.kernel);
        let n = self.s.x.len();
        let (model, c2, gamma) = (self.prm.energy, self.c2_iso, self.prm.gamma);
        // Porosity of the equation of state. The input ε (the grains' volume fraction
        // interpolated at the particle by the coupler, which sees only the published fluid and
        // the grains) is truncated where the fluid's kernel reaches past a wall, an outlet or an
        // inlet, while the density sum includes those particles (walls at the pores' porosity).
        // Decision (issue 6): the solid fraction is divided by the gas coverage
        // `θ_a = Σ_gas V_b W_ab / Σ_all V_b W_ab` (self included, `V = m/ρ` of the last
        // evaluation; gas is the fluid and the inlet and outlet buffers that border a porous
        // fill, which carry the pores' gas), `ε_eos = 1 − (1 − ε)/θ`. In the open θ = 1 exactly,
        // so nothing changes there; at a bed's substrate the uncorrected ε was about 0.6 for a
        // 0.36 bed and the pores' gas read 0.67 × ambient. A bed that reaches an open boundary
        // must continue through the buffer (its grains past the face by the buffer depth plus
        // 2h), so that the coupler's ε is not truncated there either. Buffers in the open still
        // count as solid, as before session 5: counting them as gas changed the switch-porosity
        // scene (its inlet is 2 cm above the bed) from a passing −3.5e-3 to 0.10.
        self.eps_eos = {
            let (list, pk, m, kind, rho, w0) = (
                &self.list,
                &self.pk,
                &self.s.m,
                &self.s.kind,
                &self.s.rho,
                self.w0,
            );
            let (eps, eps_grad, x0, bx) = (&self.cp.eps, &self.cp.eps_grad, &self.cp.x0, &self.bx);
            let prm = &self.prm;
            let x = &self.s.x;
            // Gas for the coverage: fluid, and buffers holding the pores' gas of a bed.
            let gas: Vec<bool> = (0..n)
                .into_par_iter()
                .with_min_len(4096)
                .map(|b| match kind[b] {
                    FLUID => true,
                    INLET | OUTLET => fill_porosity(prm, &inside_point(prm, &x[b])) < 1.0,
                    _ => false,
                })
                .collect();
            (0..n)
                .into_par_iter()
                .with_min_len(512)
                .map(|a| {
                    if kind[a] != FLUID {
                        return 1.0;
                    }
                    let va = m[a] / rho[a] * w0;
                    let (mut sf, mut sa) = (va, va);
                    for en in list.range(a) {
                        let w = pk.w[en];
                        if w == 0.0 {
                            continue;
                        }
                        let b = list.indices[en] as usize;
                        let vb = m[b] / rho[b] * w;
                        sa += vb;
                        if gas[b] {
                            sf += vb;
                        }
                    }
                    let theta = if sa > 0.0 { sf / sa } else { 1.0 };
                    // The input porosity moved with the particle since the window start.
                    let mut e = eps[a];
                    if let (Some(g), Some(p0)) = (eps_grad.get(a), x0.get(a)) {
                        if *g != [0.0; 3] {
                            let d = bx.separation(&x[a], p0);
                            e = (e + d[0] * g[0] + d[1] * g[1] + d[2] * g[2])
                                .clamp(MIN_POROSITY, 1.0);
                        }
                    }
                    (1.0 - (1.0 - e) / theta).clamp(MIN_POROSITY, 1.0)
                })
                .collect()
        };
        // Density of fluid particles; inlets and outlets keep their prescribed state.
        if self.prm.density == GasDensity::Continuity {
            self.continuity_density();
        } else {
            self.summation_density();
        }
        {
            let (model, e, eps) = (self.prm.energy, &self.s.e, &self.eps_eos);
            let kind = &self.s.kind;
            self.s
                .p
                .par_iter_mut()
                .zip(self.s.rho.par_iter())
                .enumerate()
                .with_min_len(4096)
                .for_each(|(a, (p, &r))| {
                    if kind[a] == FLUID {
                        *p = eos_pressure(model, c2, gamma, r / eps[a].max(MIN_POROSITY), e[a]);
                    }
                });
        }
        // Walls (Adami) and outlets (ambient pressure, Shepard velocity); viscous velocities.
        {
            let (list, pk, kind, x, v, rho, p, e) = (
                &self.list,
                &self.pk,
                &self.s.kind,
                &self.s.x,
                &self.s.v,
                &self.s.rho,
                &self.s.p,
                &self.s.e,
            );
            let (g, bx, p_amb, rho_amb, e_amb) = (
                self.prm.gravity,
                self.bx,
                self.p_amb,
                self.rho_amb,
                self.e_amb,
            );
            let eps = &self.eps_eos;
            let prm = &self.prm;
            let jet = self.jet;
            let inlet_extrapolated = jet.is_some_and(|j| j.extrapolated);
            let outflow = &self.outflow;
            // Outlet buffer velocity (see the module doc): kernel-weighted mean of the fluid's
            // outgoing characteristic velocity `v_f + n (p_f − p_amb)/(ρ c)` and the buffer
            // neighbours' velocities (self excluded).
            let z_amb = self.rho_amb * self.sound_amb();
            let outlet_velocity = |b: usize| {
                let Some(&(a, up, _)) = outflow.iter().find(|f| beyond(f, &x[b], 0.0)) else {
                    return v[b];
                };
                let sign = if up { 1.0 } else { -1.0 };
                let (mut sw, mut sv) = (0.0, [0.0; 3]);
                for en in list.range(b) {
                    let w = pk.w[en];
                    let f = list.indices[en] as usize;
                    if w == 0.0 || !(kind[f] == FLUID || kind[f] == OUTLET) {
                        continue;
                    }
                    sw += w;
                    let mut vf = v[f];
                    if kind[f] == FLUID {
                        vf[a] += sign * (p[f] - p_amb) / z_amb;
                    }
                    for c in 0..3 {
                        sv[c] += vf[c] * w;
                    }
                }
                if sw == 0.0 {
                    return v[b];
                }
                sv.map(|c| c / sw)
            };
            // (superficial density, pressure, viscous velocity, energy, mean fluid porosity)
            let states: Vec<(f64, f64, [f64; 3], f64, f64)> = (0..n)
                .into_par_iter()
                .with_min_len(512)
                .map(|b| {
                    let k = kind[b];
                    if k == FLUID || (k == INLET && !inlet_extrapolated) {
                        return (rho[b], p[b], v[b], e[b], 1.0);
                    }
                    let (mut sw, mut sp, mut sg, mut sv, mut se, mut sh) =
                        (0.0, 0.0, 0.0, [0.0; 3], 0.0, 0.0);
                    for en in list.range(b) {
                        let w = pk.w[en];
                        let f = list.indices[en] as usize;
                        if w == 0.0 || kind[f] != FLUID {
                            continue;
                        }
                        let d = bx.separation(&x[b], &x[f]);
                        sw += w;
                        sp += p[f] * w;
                        sg += rho[f] / eps[f] * (g[0] * d[0] + g[1] * d[1] + g[2] * d[2]) * w;
                        se += e[f] * w;
                        sh += eps[f] * w;
                        for c in 0..3 {
                            sv[c] += v[f][c] * w;
                        }
                    }
                    if k == INLET {
                        // Zero-gradient pressure (`buffer_pressure: extrapolated`): the Shepard
                        // mean of the fluid next to it, the jet's own state where there is none;
                        // density from the equation of state (no grains in the buffer).
                        let Some(j) = jet else {
                            return (rho[b], p[b], v[b], e[b], 1.0);
                        };
                        if sw == 0.0 {
                            return (j.porosity * j.rho, j.p, v[b], j.e, j.porosity);
                        }
                        let pb = sp / sw;
                        let rb = match model {
                            EnergyModel::Isothermal => pb / c2,
                            EnergyModel::Adiabatic => pb / ((gamma - 1.0) * j.e),
                        };
                        return (j.porosity * rb, pb, v[b], j.e, j.porosity);
                    }
                    if k == OUTLET {
                        // The ambient gas in the pores of the fill next to it (superficial).
                        let eb = fill_porosity(prm, &inside_point(prm, &x[b]));
                        return (eb * rho_amb, p_amb, outlet_velocity(b), e_amb, eb);
                    }
                    if sw == 0.0 {
                        return (rho_amb, p_amb, [0.0; 3], e_amb, 1.0);
                    }
                    let vs = sv.map(|c| c / sw);
                    let eb = sh / sw;
                    let pw = (sp + sg) / sw;
                    let ew = se / sw;
                    let rw = match model {
                        EnergyModel::Isothermal => pw / c2,
                        EnergyModel::Adiabatic => pw / ((gamma - 1.0) * ew),
                    };
                    (eb * rw.max(1e-6 * rho_amb), pw, vs.map(|c| -c), ew, eb)
                })
                .collect();
            for (b, (r, pr, vv, ee, _)) in states.into_iter().enumerate() {
                self.vvis[b] = vv;
                if self.s.kind[b] == OUTLET {
                    self.s.v[b] = vv;
                }
                if self.s.kind[b] == INLET {
                    self.s.rho[b] = r;
                    self.s.p[b] = pr;
                }
                if self.s.kind[b] == WALL || self.s.kind[b] == OUTLET {
                    self.s.rho[b] = r;
                    self.s.p[b] = pr;
                    self.s.e[b] = ee;
                    // Next evaluation's density sum sees a wall as gas at its own (superficial)
                    // density: under a bed it carries the pores' porosity, so the bed's gas does
                    // not see a full-density wall. Outlets keep the ambient state (scaling them
                    // too was tried: it made the Darcy check's pressures noisier, ±15 Pa).
                    if self.s.kind[b] == WALL {
                        self.s.m[b] = self.m0 * r / self.rho_amb;
                    }
                }
            }
        }

        // Accelerations and energy rates of fluid particles.
        {
            let (list, pk, kind, x, m, rho, p, vvis) = (
                &self.list,
                &self.pk,
                &self.s.kind,
                &self.s.x,
                &self.s.m,
                &self.s.rho,
                &self.s.p,
                &self.vvis,
            );
            let mu = self.prm.viscosity;
            let av = self.prm.artificial_viscosity;
            let (h, bx, g) = (self.h, self.bx, self.prm.gravity);
            let eta2 = 0.01 * h * h;
            let p_ref = match self.prm.pressure_offset {
                PressureOffset::Ambient => self.p_amb,
                PressureOffset::None => 0.0,
            };
            let sound: Vec<f64> = (0..n)
                .into_par_iter()
                .with_min_len(4096)
                .map(|i| self.sound2(i).max(0.0).sqrt())
                .collect();
            let adiabatic = model == EnergyModel::Adiabatic;
            let corrected = self.prm.pressure_gradient == PressureGradient::Corrected;
            let (pore, eps) = (self.prm.pore_pressure, &self.eps_eos);
            self.s.a_pore.resize(n, [0.0; 3]);
            self.pressure_force.resize(n, [0.0; 3]);
            self.s
                .a
                .par_iter_mut()
                .zip(self.s.de.par_iter_mut())
                .zip(self.s.a_pore.par_iter_mut())
                .zip(self.pressure_force.par_iter_mut())
                .enumerate()
                .with_min_len(256)
                .for_each(|(a, (((acc, de), ap), pf))| {
                    *ap = [0.0; 3];
                    *pf = [0.0; 3];
                    if kind[a] != FLUID {
                        *acc = [0.0; 3];
                        *de = 0.0;
                        return;
                    }
                    let pa = (p[a] - p_ref) / (rho[a] * rho[a]);
                    let va = vvis[a];
                    // Pressure part, and viscous (physical and artificial) part.
                    let (mut fp, mut f) = ([0.0; 3], [0.0; 3]);
                    let (mut work, mut heat) = (0.0, 0.0);
                    // `pressure_gradient: corrected`: Σ_b V_b (p_b − p_a) ∇_a W_ab and its
                    // moment matrix Σ_b V_b ∇_a W_ab ⊗ (x_b − x_a).
                    let (mut graw, mut mm) = ([0.0; 3], [[0.0; 3]; 3]);
                    for en in list.range(a) {
                        if pk.w[en] == 0.0 {
                            continue;
                        }
                        let b = list.indices[en] as usize;
                        let d = bx.separation(&x[a], &x[b]);
                        let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                        let fab = pk.f[en];
                        let gw = [d[0] * fab, d[1] * fab, d[2] * fab];
                        let vb = vvis[b];
                        let vab = [va[0] - vb[0], va[1] - vb[1], va[2] - vb[2]];
                        let vdotx = vab[0] * d[0] + vab[1] * d[1] + vab[2] * d[2];
                        let mut pi = 0.0;
                        if let Some(av) = av {
                            if vdotx < 0.0 {
                                let muab = h * vdotx / (r2 + eta2);
                                let cbar = 0.5 * (sound[a] + sound[b]);
                                let rbar = 0.5 * (rho[a] + rho[b]);
                                pi = (-av.alpha * cbar * muab + av.beta * muab * muab) / rbar;
                            }
                        }
                        let visc = m[b] * 2.0 * mu * r2 * fab / (rho[a] * rho[b] * (r2 + eta2));
                        if corrected {
                            let vbol = m[b] / rho[b];
                            for i in 0..3 {
                                graw[i] += vbol * (p[b] - p[a]) * gw[i];
                                for j in 0..3 {
                                    mm[i][j] -= vbol * gw[i] * d[j];
                                }
                            }
                        } else {
                            let pp = pa + (p[b] - p_ref) / (rho[b] * rho[b]);
                            for c in 0..3 {
                                fp[c] -= m[b] * pp * gw[c];
                            }
                        }
                        for c in 0..3 {
                            f[c] += -m[b] * pi * gw[c] + visc * vab[c];
                        }
                        if adiabatic {
                            // pdV work with the full pressure (the background cancels in momentum only).
                            let vg = vab[0] * gw[0] + vab[1] * gw[1] + vab[2] * gw[2];
                            work += m[b] * vg;
                            heat += 0.5 * m[b] * pi * vg;
                        }
                    }
                    if corrected {
                        fp = corrected_gradient(&mm, &graw).map(|c| -c / rho[a]);
                    }
                    // Model A with `pore_pressure`: the gas keeps ε of its own pressure force.
                    let keep = if pore { eps[a] } else { 1.0 };
                    for c in 0..3 {
                        acc[c] = keep * fp[c] + f[c] + g[c];
                        ap[c] = (1.0 - keep) * fp[c];
                        pf[c] = m[a] * fp[c];
                    }
                    *de = if adiabatic {
                        p[a] / (rho[a] * rho[a]) * work + heat
                    } else {
                        0.0
                    };
                });
        }
        self.wall[1] += t0.elapsed().as_secs_f64();
    }

    /// `density: continuity` (see [`GasDensity`]): advances the fluid densities by
    /// `Δt Σ_b m_b (v_a − v_b)·∇_a W_ab` with the pending step [`SphGas::cont_dt`] (the
    /// velocities that moved the particles, the kernel gradients at the new positions; walls,
    /// outlet and inlet buffers enter at their own velocities), or starts them at `ε_a ρ_amb` at
    /// the first evaluation with the coupler's porosity. The pressure follows in `evaluate`.
    fn continuity_density(&mut self) {
        let kind = &self.s.kind;
        if !self.s.density_started {
            if !self.cont_start {
                // Before the first window's inputs (the constructor's evaluation): the
                // summation density, consistent with the constructor's porosity.
                self.summation_density();
                return;
            }
            let (eps, rho_amb) = (&self.eps_eos, self.rho_amb);
            self.s
                .rho
                .par_iter_mut()
                .enumerate()
                .with_min_len(4096)
                .for_each(|(a, r)| {
                    if kind[a] == FLUID {
                        *r = eps[a] * rho_amb;
                    }
                });
            self.s.density_started = true;
            return;
        }
        let dt = self.cont_dt;
        if dt == 0.0 {
            return;
        }
        let (list, pk, x, v, m, bx) = (
            &self.list, &self.pk, &self.s.x, &self.s.v, &self.s.m, &self.bx,
        );
        let rate: Vec<f64> = (0..x.len())
            .into_par_iter()
            .with_min_len(512)
            .map(|a| {
                if kind[a] != FLUID {
                    return 0.0;
                }
                let mut s = 0.0;
                for en in list.range(a) {
                    if pk.w[en] == 0.0 {
                        continue;
                    }
                    let b = list.indices[en] as usize;
                    let d = bx.separation(&x[a], &x[b]);
                    let vab = [v[a][0] - v[b][0], v[a][1] - v[b][1], v[a][2] - v[b][2]];
                    s += m[b] * pk.f[en] * (vab[0] * d[0] + vab[1] * d[1] + vab[2] * d[2]);
                }
                s
            })
            .collect();
        for (r, d) in self.s.rho.iter_mut().zip(rate) {
            *r += dt * d;
        }
    }

    /// Summation density `ρ_a = Σ_b m_b W_ab` (self included) of the fluid particles.
    fn summation_density(&mut self) {
        let (list, pk, m, kind, w0) = (&self.list, &self.pk, &self.s.m, &self.s.kind, self.w0);
        self.s
            .rho
            .par_iter_mut()
            .enumerate()
            .with_min_len(512)
            .for_each(|(a, rho)| {
                if kind[a] != FLUID {
                    return;
                }
                let s = kernel_sum(list, pk, m, w0, a);
                *rho = s;
            });
    }

    fn compute_stable_dt(&self) -> f64 {
        let (cfl, h) = (self.prm.cfl, self.h);
        let mu = self.prm.viscosity;
        let (alpha, beta) = self
            .prm
            .artificial_viscosity
            .map_or((0.0, 0.0), |a| (a.alpha, a.beta));
        let s = &self.s;
        (0..s.x.len())
            .into_par_iter()
            .with_min_len(4096)
            .map(|i| {
                if s.kind[i] != FLUID {
                    return f64::INFINITY;
                }
                let ok = s.x[i]
                    .iter()
                    .chain(&s.v[i])
                    .chain(&s.a[i])
                    .all(|c| c.is_finite())
                    && s.rho[i].is_finite()
                    && s.p[i].is_finite()
                    && s.rho[i] > 0.0
                    && s.p[i] >= 0.0;
                if !ok {
                    return f64::NAN;
                }
                let c = self.sound2(i).max(0.0).sqrt();
                let vm = (s.v[i][0].powi(2) + s.v[i][1].powi(2) + s.v[i][2].powi(2)).sqrt();
                let mut dt = cfl * h / (c + vm + 1.2 * (alpha * c + beta * vm));
                let am = (s.a[i][0].powi(2) + s.a[i][1].powi(2) + s.a[i][2].powi(2)).sqrt();
                if am > 0.0 {
                    dt = dt.min(cfl * (h / am).sqrt());
                }
                if mu > 0.0 {
                    dt = dt.min(0.125 * s.rho[i] * h * h / mu);
                }
                dt
            })
            .reduce(|| f64::INFINITY, nan_min)
    }

    /// Half kick of every fluid particle: closed-form relaxation against its partner under the
    /// acceleration `a + F/m` over `tau`; drag impulses summed.
    fn half_kick(&mut self, tau: f64) {
        let s = &mut self.s;
        let cp = &mut self.cp;
        let pf = &self.pressure_force;
        let adiabatic = self.prm.energy == EnergyModel::Adiabatic;
        s.p_impulse.resize(s.x.len(), [0.0; 3]);
        s.v.par_iter_mut()
            .zip(cp.partner_u.par_iter_mut())
            .zip(s.impulse.par_iter_mut())
            .zip(s.p_impulse.par_iter_mut())
            .zip(s.e.par_iter_mut())
            .enumerate()
            .with_min_len(1024)
            .for_each(|(i, ((((v, u), imp), pimp), e))| {
                if s.kind[i] != FLUID {
                    return;
                }
                let f_p = pf.get(i).copied().unwrap_or([0.0; 3]);
                for c in 0..3 {
                    pimp[c] += f_p[c] * tau;
                }
                let m = s.m[i];
                let f = cp.force[i];
                let a = [
                    s.a[i][0] + f[0] / m,
                    s.a[i][1] + f[1] / m,
                    s.a[i][2] + f[2] / m,
                ];
                let r = relax(*v, *u, a, cp.k[i], s.rho[i], cp.partner_rho[i], tau);
                *v = r.v;
                *u = r.u;
                // The pore-pressure exchange (`pore_pressure: true`): the gas gave the grains
                // `m (1 − ε) a_p τ`, i.e. received its opposite from them.
                let ap = s.a_pore[i];
                for c in 0..3 {
                    imp[c] += m * (r.dv_drag[c] - ap[c] * tau);
                }
                if adiabatic {
                    *e += tau * s.de[i];
                }
            });
    }

    /// One kick–drift–kick step.
    pub fn step(&mut self, dt: f64) -> Result<(), ActorError> {
        let t0 = self.s.t.secs();
        self.half_kick(0.5 * dt);
        // Drift: fluid with v, inlet buffer with the jet velocity once the jet has started.
        let jet_v = self.jet.map_or(0.0, |j| -j.speed_at(t0 + 0.5 * dt));
        let bx = self.bx;
        {
            let s = &mut self.s;
            s.x.par_iter_mut()
                .zip(s.v.par_iter_mut())
                .zip(s.kind.par_iter())
                .with_min_len(4096)
                .for_each(|((x, v), &k)| {
                    if k == FLUID || k == OUTLET {
                        for c in 0..3 {
                            x[c] += dt * v[c];
                        }
                        bx.wrap(x);
                    } else if k == INLET {
                        *v = [0.0, 0.0, jet_v];
                        x[2] += dt * jet_v;
                    }
                });
        }
        let changed = self.inflow_outflow();
        if changed {
            self.list_valid = false;
        }
        self.maybe_refresh();
        self.cont_dt = dt;
        self.evaluate();
        self.cont_dt = 0.0;
        self.half_kick(0.5 * dt);
        self.shift_particles();
        self.s.steps += 1;
        let dt_new = self.compute_stable_dt();
        self.s.dt_stable = dt_new;
        crate::stability::check_step(dt, dt_new, self.s.steps, "gas")
    }

    /// `shifting` (see [`SphGasParams::shifting`]): every fluid particle moves by `−A h² ∇C_a`,
    /// `∇C_a = Σ_b V_b ∇_a W_ab` with the kernel values of the last evaluation (the positions the
    /// step ended at), capped at 0.05 Δx; the neighbour list's displacement check sees the shift.
    fn shift_particles(&mut self) {
        let a_coef = self.prm.shifting;
        if a_coef == 0.0 {
            return;
        }
        let (list, pk, x, m, rho, kind, bx) = (
            &self.list,
            &self.pk,
            &self.s.x,
            &self.s.m,
            &self.s.rho,
            &self.s.kind,
            &self.bx,
        );
        let d2 = a_coef * self.h * self.h;
        let cap = 0.05 * self.dx;
        let shift: Vec<[f64; 3]> = (0..x.len())
            .into_par_iter()
            .with_min_len(512)
            .map(|a| {
                if kind[a] != FLUID {
                    return [0.0; 3];
                }
                let mut g = [0.0; 3];
                for en in list.range(a) {
                    if pk.w[en] == 0.0 {
                        continue;
                    }
                    let b = list.indices[en] as usize;
                    let d = bx.separation(&x[a], &x[b]);
                    let vb = m[b] / rho[b] * pk.f[en];
                    for c in 0..3 {
                        g[c] += vb * d[c];
                    }
                }
                let mut dr = g.map(|gc| -d2 * gc);
                let n = (dr[0] * dr[0] + dr[1] * dr[1] + dr[2] * dr[2]).sqrt();
                if n > cap {
                    dr = dr.map(|c| c * cap / n);
                }
                dr
            })
            .collect();
        for (xa, dr) in self.s.x.iter_mut().zip(shift) {
            for c in 0..3 {
                xa[c] += dr[c];
            }
            self.bx.wrap(xa);
        }
    }

    /// Inlet buffer particles below the exit become fluid (a new buffer particle enters `depth`
    /// above); fluid past an outflow face joins the outlet buffer, and buffer particles past its
    /// outer face are deleted. Returns whether the set changed.
    fn inflow_outflow(&mut self) -> bool {
        let mut changed = false;
        if let Some(j) = self.jet {
            let n = self.s.x.len();
            for i in 0..n {
                if self.s.kind[i] == INLET && self.s.x[i][2] < j.exit_z {
                    self.s.kind[i] = FLUID;
                    let v = j.speed_at(self.s.t.secs());
                    self.s.v[i] = [0.0, 0.0, -v];
                    if j.porosity < 1.0 {
                        self.inherit_coupling(i);
                    }
                    self.s.injected += 1;
                    self.s.mass_in += self.s.m[i];
                    let mut xn = self.s.x[i];
                    xn[2] += j.depth;
                    let rho = j.porosity * j.rho;
                    self.push_particle(xn, INLET, j.mass, rho, j.p, j.e, [0.0, 0.0, -v]);
                    changed = true;
                }
            }
        }
        if !self.outflow.is_empty() {
            // Fluid past a face joins the outlet buffer (its mass has left the domain); buffer
            // particles past the buffer's outer face are deleted.
            let depth = self.prm.boundary_layers as f64 * self.dx;
            // A buffer particle carried back across the face (backflow) is fluid again.
            for i in 0..self.s.x.len() {
                let out = self.outflow.iter().any(|f| beyond(f, &self.s.x[i], 0.0));
                if self.s.kind[i] == FLUID && out {
                    self.s.kind[i] = OUTLET;
                    self.s.rho[i] = self.rho_amb
                        * fill_porosity(&self.prm, &inside_point(&self.prm, &self.s.x[i]));
                    self.s.p[i] = self.p_amb;
                    self.s.e[i] = self.e_amb;
                    self.s.mass_out += self.s.m[i];
                    self.s.removed += 1;
                } else if self.s.kind[i] == OUTLET && !out {
                    self.s.kind[i] = FLUID;
                    self.s.mass_out -= self.s.m[i];
                    self.s.removed -= 1;
                }
            }
            let (kind, x) = (&self.s.kind, &self.s.x);
            let keep: Vec<bool> = (0..x.len())
                .map(|i| kind[i] != OUTLET || !self.outflow.iter().any(|f| beyond(f, &x[i], depth)))
                .collect();
            if keep.iter().any(|k| !*k) {
                self.compact(&keep);
                changed = true;
            }
        }
        changed
    }

    /// A buffer particle that joins the fluid in the pores of a bed mid-window takes the
    /// coupling inputs (drag coefficient, partner velocity and density, porosity, external
    /// force) of its nearest fluid neighbour until the next exchange hands it its own. Without
    /// them it would feel no drag and the equation of state would read ε = 1 for up to a window:
    /// in `gas_darcy_bed` the pressure force alone accelerates it at about 1400 m/s², and its
    /// pressure drops by (1 − ε) of the ambient (session 5: the top of the bed broke down at the
    /// first conversion). In the open (no grains) the inputs are zero anyway.
    fn inherit_coupling(&mut self, i: usize) {
        let mut best: Option<(f64, usize)> = None;
        for en in self.list.range(i) {
            let b = self.list.indices[en] as usize;
            if self.s.kind[b] != FLUID {
                continue;
            }
            let d = self.bx.separation(&self.s.x[i], &self.s.x[b]);
            let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            if best.is_none_or(|(r, _)| r2 < r) {
                best = Some((r2, b));
            }
        }
        if let Some((_, b)) = best {
            let cp = &mut self.cp;
            cp.k[i] = cp.k[b];
            cp.partner_u[i] = cp.partner_u[b];
            cp.partner_rho[i] = cp.partner_rho[b];
            cp.eps[i] = cp.eps[b];
            cp.force[i] = cp.force[b];
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn push_particle(
        &mut self,
        x: [f64; 3],
        kind: u8,
        m: f64,
        rho: f64,
        p: f64,
        e: f64,
        v: [f64; 3],
    ) {
        let s = &mut self.s;
        s.x.push(x);
        s.v.push(v);
        s.a.push([0.0; 3]);
        s.a_pore.push([0.0; 3]);
        s.rho.push(rho);
        s.p.push(p);
        s.e.push(e);
        s.de.push(0.0);
        s.m.push(m);
        s.kind.push(kind);
        s.ids.push(s.next_id);
        s.next_id += 1;
        s.impulse.push([0.0; 3]);
        s.p_impulse.push([0.0; 3]);
        self.vvis.push(v);
        let n = s.x.len();
        self.cp.resize(n);
    }

    fn compact(&mut self, keep: &[bool]) {
        let s = &mut self.s;
        retain_by(&mut s.x, keep);
        retain_by(&mut s.v, keep);
        retain_by(&mut s.a, keep);
        retain_by(&mut s.a_pore, keep);
        retain_by(&mut s.rho, keep);
        retain_by(&mut s.p, keep);
        retain_by(&mut s.e, keep);
        retain_by(&mut s.de, keep);
        retain_by(&mut s.m, keep);
        retain_by(&mut s.kind, keep);
        retain_by(&mut s.ids, keep);
        retain_by(&mut s.impulse, keep);
        retain_by(&mut s.p_impulse, keep);
        retain_by(&mut self.vvis, keep);
        let cp = &mut self.cp;
        retain_by(&mut cp.k, keep);
        retain_by(&mut cp.partner_u, keep);
        retain_by(&mut cp.partner_rho, keep);
        retain_by(&mut cp.eps, keep);
        retain_by(&mut cp.eps_grad, keep);
        retain_by(&mut cp.x0, keep);
        retain_by(&mut cp.force, keep);
    }

    /// Indices of the fluid particles, in array order (the order of every per-particle port).
    fn fluid_indices(&self) -> Vec<usize> {
        (0..self.s.x.len())
            .filter(|&i| self.s.kind[i] == FLUID)
            .collect()
    }

    /// Reads the coupling inputs of a window (per fluid particle, in published order).
    fn read_inputs(&mut self, inputs: &Inputs) -> Result<(), ActorError> {
        let n = self.s.x.len();
        let fl = self.fluid_indices();
        let prev_eps = std::mem::take(&mut self.cp.eps);
        self.cp.clear(n);
        // Porosity persists when no coupler provides it (initial porous fill).
        if prev_eps.len() == n {
            self.cp.eps = prev_eps;
        }
        let scalar = |port: &str| -> Result<Option<Vec<f64>>, ActorError> {
            match inputs.get(port).map(|f| &f.data) {
                None => Ok(None),
                Some(FieldData::ScalarOnParticles(v)) if v.len() == fl.len() => Ok(Some(v.clone())),
                Some(FieldData::ScalarOnParticles(v)) => Err(ActorError::Fatal(format!(
                    "input `{port}` has {} values for {} gas particles",
                    v.len(),
                    fl.len()
                ))),
                Some(_) => Err(ActorError::Fatal(format!(
                    "input `{port}` has the wrong kind"
                ))),
            }
        };
        let vector = |port: &str| -> Result<Option<Vec<[f64; 3]>>, ActorError> {
            match inputs.get(port).map(|f| &f.data) {
                None => Ok(None),
                Some(FieldData::VectorOnParticles(v)) if v.len() == fl.len() => Ok(Some(v.clone())),
                Some(FieldData::VectorOnParticles(v)) => Err(ActorError::Fatal(format!(
                    "input `{port}` has {} values for {} gas particles",
                    v.len(),
                    fl.len()
                ))),
                Some(_) => Err(ActorError::Fatal(format!(
                    "input `{port}` has the wrong kind"
                ))),
            }
        };
        if let Some(k) = scalar("drag_coefficient")? {
            for (j, &i) in fl.iter().enumerate() {
                self.cp.k[i] = k[j];
            }
        }
        if let Some(r) = scalar("partner_density")? {
            for (j, &i) in fl.iter().enumerate() {
                self.cp.partner_rho[i] = r[j];
            }
        }
        if let Some(e) = scalar("porosity")? {
            for (j, &i) in fl.iter().enumerate() {
                self.cp.eps[i] = e[j].clamp(MIN_POROSITY, 1.0);
            }
        }
        if let Some(u) = vector("partner_velocity")? {
            for (j, &i) in fl.iter().enumerate() {
                self.cp.partner_u[i] = u[j];
            }
        }
        if let Some(g) = vector("porosity_gradient")?.filter(|_| self.prm.porosity_advection) {
            for (j, &i) in fl.iter().enumerate() {
                self.cp.eps_grad[i] = g[j];
            }
            self.cp.x0.clone_from(&self.s.x);
        }
        if let Some(f) = vector("force")? {
            // The coupler's counterpart of its own pore-pressure force; with the gas's
            // `pore_pressure` the pore pressure would be applied twice.
            if self.prm.pore_pressure && f.iter().any(|c| c.iter().any(|&x| x != 0.0)) {
                return Err(ActorError::Fatal(
                    "gas: params.pore_pressure is true but the input `force` (the coupler's pore-pressure counterpart) is not zero; set the drag coupler's `pore_pressure: false`".into(),
                ));
            }
            for (j, &i) in fl.iter().enumerate() {
                self.cp.force[i] = f[j];
            }
        }
        Ok(())
    }

    /// Crosses `[t, end]` with adaptive sub-steps: each is the stable step of the current state
    /// in whole ticks, the last two share the remainder so none is tiny, and the last lands on
    /// `end` (the same rule as the granular actor's; a function of the state alone, so a restored
    /// window replays bit for bit). The jet front changes the stable step within a window.
    pub fn run_to(&mut self, end: Time, inputs: &Inputs) -> Result<u64, ActorError> {
        self.read_inputs(inputs)?;
        // A new porosity changes the pressure: re-evaluate at the window start.
        self.cont_start = true;
        self.evaluate();
        self.s.dt_stable = self.compute_stable_dt();
        self.s.impulse.iter_mut().for_each(|j| *j = [0.0; 3]);
        self.s.p_impulse.clear();
        self.s.p_impulse.resize(self.s.x.len(), [0.0; 3]);
        SubSteps::new(self.s.t, end, self.s.dt_stable).map_err(ActorError::Unstable)?;
        let mean = self.prm.probe_window_mean;
        let mut last = if mean {
            self.probe_pressures()
        } else {
            Vec::new()
        };
        let mut sum = vec![0.0; last.len()];
        let t0 = self.s.t;
        let mut n = 0u64;
        while self.s.t < end {
            let h = adaptive_substep(self.s.t, end, self.s.dt_stable)
                .map_err(|e| ActorError::Unstable(format!("gas: {e}")))?;
            self.step(h.secs())?;
            self.s.t = self.s.t + h;
            if mean {
                let now = self.probe_pressures();
                for ((s, a), b) in sum.iter_mut().zip(&last).zip(&now) {
                    *s += 0.5 * (a + b) * h.secs();
                }
                last = now;
            }
            n += 1;
            if n > 100_000_000 {
                return Err(ActorError::Unstable(
                    "more than 1e8 gas sub-steps in one window".into(),
                ));
            }
        }
        if mean {
            let span = (self.s.t - t0).secs();
            self.s.probe_mean = if span > 0.0 {
                sum.iter().map(|s| s / span).collect()
            } else {
                last
            };
        }
        Ok(n)
    }

    /// Shepard interpolation `Σ_f V_f q_f W / Σ_f V_f W` of a fluid quantity `q` (three
    /// components) at a point; zero where no fluid is within 2h.
    fn shepard_at(&self, x: &[f64; 3], q: impl Fn(usize) -> [f64; 3]) -> [f64; 3] {
        let s = &self.s;
        let (mut num, mut den) = ([0.0; 3], 0.0);
        for i in 0..s.x.len() {
            if s.kind[i] != FLUID {
                continue;
            }
            let d = self.bx.separation(x, &s.x[i]);
            let w = self
                .kernel
                .w((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt());
            if w > 0.0 {
                let vol = s.m[i] / s.rho[i];
                let qi = q(i);
                for c in 0..3 {
                    num[c] += vol * qi[c] * w;
                }
                den += vol * w;
            }
        }
        if den > 0.0 {
            num.map(|n| n / den)
        } else {
            [0.0; 3]
        }
    }

    /// Shepard-interpolated fluid pressure at a point (Pa); 0 where no fluid is within 2h.
    pub fn pressure_at(&self, x: &[f64; 3]) -> f64 {
        self.shepard_at(x, |i| [self.s.p[i]; 3])[0]
    }

    /// [`SphGas::pressure_at`] at each of the `probes`.
    fn probe_pressures(&self) -> Vec<f64> {
        self.prm
            .probes
            .iter()
            .map(|x| self.pressure_at(x))
            .collect()
    }

    /// Shepard-interpolated gas mass flux per mixture area `ρ v` at a point (kg m⁻² s⁻¹, the
    /// superficial density times the velocity); zero where no fluid is within 2h.
    pub fn mass_flux_at(&self, x: &[f64; 3]) -> [f64; 3] {
        let s = &self.s;
        self.shepard_at(x, |i| s.v[i].map(|c| c * s.rho[i]))
    }

    /// Port `plane_stress`: per plane `z = z_k` of `stress_planes`, the z-momentum that the
    /// symmetric pair pressure force `F_ab = −m_a m_b (p̂_a/ρ_a² + p̂_b/ρ_b²) ∇_a W_ab` carries
    /// across it per unit area of the box (Pa, compressive positive): the sum of `F_ab,z` over
    /// the pairs with the fluid particle `a` above the plane and any `b` below, minus the same
    /// for fluid `a` below and a wall or buffer particle `b` above (fluid–fluid pairs counted
    /// once). By the pair forces' antisymmetry the difference between two planes is the force
    /// the pairs put on the gas between them; against the particles' pressure at the planes it
    /// shows where the equation-of-state pressure and the transmitted stress part (issue 6).
    /// A diagnostic: the force the scheme applies with `pressure_gradient: symmetric` (the
    /// default); a fresh neighbour list, O(pairs) per plane.
    pub fn plane_stress(&self) -> Vec<f64> {
        let s = &self.s;
        // The list of the current positions (the actor's cells were binned at its last build).
        let mut cells = self.cells.clone();
        cells.bin(&s.x);
        let list = NeighborList::build(&cells, self.kernel.support());
        let area =
            (self.prm.box_hi[0] - self.prm.box_lo[0]) * (self.prm.box_hi[1] - self.prm.box_lo[1]);
        let p_ref = match self.prm.pressure_offset {
            PressureOffset::Ambient => self.p_amb,
            PressureOffset::None => 0.0,
        };
        let pr = |i: usize| (s.p[i] - p_ref) / (s.rho[i] * s.rho[i]);
        self.prm
            .stress_planes
            .iter()
            .map(|&z0| {
                let mut t = 0.0;
                for a in 0..s.x.len() {
                    if s.kind[a] != FLUID {
                        continue;
                    }
                    let above = s.x[a][2] > z0;
                    for en in list.range(a) {
                        let b = list.indices[en] as usize;
                        let d = self.bx.separation(&s.x[a], &s.x[b]);
                        if (s.x[a][2] - d[2] > z0) == above || (!above && s.kind[b] == FLUID) {
                            continue;
                        }
                        let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                        let fz = -s.m[a] * s.m[b] * (pr(a) + pr(b)) * d[2] * self.kernel.f(r);
                        t += if above { fz } else { -fz };
                    }
                }
                t / area
            })
            .collect()
    }

    pub(crate) fn ports_spec() -> Ports {
        let sc = |n: &str, u: &str, d: &str| PortSpec::new(n, FieldKind::ScalarOnParticles, u, d);
        let vc = |n: &str, u: &str, d: &str| PortSpec::new(n, FieldKind::VectorOnParticles, u, d);
        let s = |n: &str, u: &str, d: &str| PortSpec::new(n, FieldKind::Scalar, u, d);
        Ports {
            produces: vec![
                PortSpec::new(
                    "particles",
                    FieldKind::Particles,
                    "m",
                    "fluid gas particles: ids, positions, radii dx/2, velocities",
                ),
                sc(
                    "density",
                    "kg/m^3",
                    "gas mass per mixture volume (summation)",
                ),
                sc("pressure", "Pa", "p of the equation of state at ρ/ε"),
                sc("mass", "kg", "particle masses"),
                sc("temperature", "K", "temperature"),
                vc("velocity", "m/s", "fluid velocities"),
                vc(
                    "drag_impulse",
                    "N s",
                    "drag impulse on each fluid particle over the last window",
                ),
                PortSpec::new(
                    "probe_pressure",
                    FieldKind::Vector,
                    "Pa",
                    "pressure at the `probes` points (0 where no gas is within 2h): at the window end, or its mean over the window with `probe_window_mean`",
                ),
                vc(
                    "pressure_impulse",
                    "N s",
                    "impulse of the pair pressure force on each fluid particle over the last window (before the pore_pressure split)",
                ),
                vc(
                    "pressure_force",
                    "N",
                    "pair pressure force m_a fp_a on each fluid particle at the last evaluation (before the pore_pressure split)",
                ),
                PortSpec::new(
                    "plane_stress",
                    FieldKind::Vector,
                    "Pa",
                    "momentum flux of the pair pressure force across the `stress_planes` per area",
                ),
                PortSpec::new(
                    "probe_mass_flux",
                    FieldKind::Vector,
                    "kg/(m^2 s)",
                    "gas mass flux ρv per mixture area at the `probes` points (x, y, z of each)",
                ),
                PortSpec::new(
                    "momentum",
                    FieldKind::Vector,
                    "kg m/s",
                    "total fluid momentum",
                ),
                s("kinetic_energy", "J", "½ Σ m |v|² of the fluid"),
                s("count", "1", "number of fluid particles"),
                s("total_mass", "kg", "mass of the fluid particles"),
                s("mass_out", "kg", "mass that left through outflow faces"),
                s("mass_in", "kg", "mass injected by the nozzle"),
            ],
            consumes: vec![
                sc(
                    "drag_coefficient",
                    "kg/(m^3 s)",
                    "K of each fluid particle against its granular partner",
                )
                .optional(),
                vc(
                    "partner_velocity",
                    "m/s",
                    "granular velocity at each fluid particle",
                )
                .optional(),
                sc(
                    "partner_density",
                    "kg/m^3",
                    "granular bulk density at each fluid particle",
                )
                .optional(),
                sc("porosity", "1", "ε at each fluid particle").optional(),
                vc(
                    "porosity_gradient",
                    "1/m",
                    "∇ε at each fluid particle: ε follows the particle through the window",
                )
                .optional(),
                vc("force", "N", "external force on each fluid particle").optional(),
            ],
        }
    }

    fn fluid_scalar(&self, f: impl Fn(usize) -> f64) -> Vec<f64> {
        self.fluid_indices().into_iter().map(f).collect()
    }
    fn fluid_vector(&self, f: impl Fn(usize) -> [f64; 3]) -> Vec<[f64; 3]> {
        self.fluid_indices().into_iter().map(f).collect()
    }
}

impl grainflow_runtime::Actor for SphGas {
    fn ports(&self) -> Ports {
        Self::ports_spec()
    }

    fn stable_step(&self) -> f64 {
        self.s.dt_stable
    }

    fn advance(&mut self, w: &Window<'_>) -> Result<AdvanceReport, ActorError> {
        let _s = tracing::debug_span!("sph_gas_advance").entered();
        let (r0, w0) = (self.rebuilds, self.wall);
        let substeps = self.run_to(w.end, w.inputs)?;
        // Where a window's time goes (`--log grainflow_sph=debug`): in the coarse plume 0.7–1.0
        // neighbour rebuilds per sub-step, nearly all from the skin check (a CFL step moves a
        // fast particle up to cfl·h, and the box's 0.1 m period caps the skin at 0.39 Δx), the
        // search about 40 % of the gas actor's time (session 28).
        tracing::debug!(
            substeps,
            rebuilds = self.rebuilds - r0,
            search_s = self.wall[0] - w0[0],
            evaluate_s = self.wall[1] - w0[1],
            "gas window"
        );
        Ok(AdvanceReport { substeps })
    }

    fn publish(&mut self, port: &str, _now: Time) -> Result<Field, ActorError> {
        let s = &self.s;
        Ok(match port {
            "particles" => {
                let fl = self.fluid_indices();
                Field::new(
                    "m",
                    FieldData::Particles(ParticleSet {
                        dim: 3,
                        ids: fl.iter().map(|&i| s.ids[i]).collect(),
                        positions: fl.iter().map(|&i| s.x[i]).collect(),
                        radii: vec![0.5 * self.dx; fl.len()],
                        velocities: fl.iter().map(|&i| s.v[i]).collect(),
                    }),
                )
            }
            "density" => Field::new(
                "kg/m^3",
                FieldData::ScalarOnParticles(self.fluid_scalar(|i| s.rho[i])),
            ),
            "pressure" => Field::new(
                "Pa",
                FieldData::ScalarOnParticles(self.fluid_scalar(|i| s.p[i])),
            ),
            "mass" => Field::new(
                "kg",
                FieldData::ScalarOnParticles(self.fluid_scalar(|i| s.m[i])),
            ),
            "temperature" => {
                let (model, t, mm, g) = (
                    self.prm.energy,
                    self.prm.temperature,
                    self.prm.molar_mass,
                    self.prm.gamma,
                );
                Field::new(
                    "K",
                    FieldData::ScalarOnParticles(self.fluid_scalar(|i| match model {
                        EnergyModel::Isothermal => t,
                        EnergyModel::Adiabatic => (g - 1.0) * s.e[i] * mm / GAS_CONSTANT,
                    })),
                )
            }
            "velocity" => Field::new(
                "m/s",
                FieldData::VectorOnParticles(self.fluid_vector(|i| s.v[i])),
            ),
            "drag_impulse" => Field::new(
                "N s",
                FieldData::VectorOnParticles(self.fluid_vector(|i| s.impulse[i])),
            ),
            "probe_pressure" => Field::new(
                "Pa",
                FieldData::Vector(
                    if self.prm.probe_window_mean && s.probe_mean.len() == self.prm.probes.len() {
                        s.probe_mean.clone()
                    } else {
                        self.probe_pressures()
                    },
                ),
            ),
            "plane_stress" => Field::new("Pa", FieldData::Vector(self.plane_stress())),
            "pressure_impulse" => Field::new(
                "N s",
                FieldData::VectorOnParticles(
                    self.fluid_vector(|i| s.p_impulse.get(i).copied().unwrap_or([0.0; 3])),
                ),
            ),
            "pressure_force" => Field::new(
                "N",
                FieldData::VectorOnParticles(
                    self.fluid_vector(|i| self.pressure_force.get(i).copied().unwrap_or([0.0; 3])),
                ),
            ),
            "probe_mass_flux" => Field::new(
                "kg/(m^2 s)",
                FieldData::Vector(
                    self.prm
                        .probes
                        .iter()
                        .flat_map(|x| self.mass_flux_at(x))
                        .collect(),
                ),
            ),
            "momentum" => Field::new("kg m/s", FieldData::Vector(self.momentum().to_vec())),
            "kinetic_energy" => Field::scalar("J", self.kinetic_energy()),
            "count" => Field::scalar("1", self.n_fluid() as f64),
            "total_mass" => Field::scalar("kg", self.fluid_scalar(|i| s.m[i]).iter().sum()),
            "mass_out" => Field::scalar("kg", s.mass_out),
            "mass_in" => Field::scalar("kg", s.mass_in),
            other => return Err(ActorError::Fatal(format!("sph_gas has no port `{other}`"))),
        })
    }

    fn snapshot(&self) -> Result<Vec<u8>, ActorError> {
        encode_state(&(&self.s, &self.cp.eps))
    }

    fn restore(&mut self, b: &[u8]) -> Result<(), ActorError> {
        let (s, eps): (State, Vec<f64>) = decode_state(b)?;
        let n = s.x.len();
        let lens = [
            s.v.len(),
            s.a.len(),
            s.rho.len(),
            s.p.len(),
            s.e.len(),
            s.de.len(),
            s.m.len(),
            s.kind.len(),
            s.ids.len(),
            s.impulse.len(),
            eps.len(),
        ];
        if lens.iter().any(|&l| l != n) {
            return Err(ActorError::Fatal(
                "snapshot is inconsistent with this actor".into(),
            ));
        }
        self.s = s;
        self.cp.clear(n);
        self.cp.eps = eps;
        self.vvis = self.s.v.clone();
        self.refresh_neighbors();
        self.pk
            .compute(&self.list, &self.s.x, &self.bx, &self.kernel);
        Ok(())
    }
}

/// The kernel-corrected gradient `g` with `M g = s` (`M = Σ_b V_b ∇_a W_ab ⊗ (x_b − x_a)`,
/// `s = Σ_b V_b (p_b − p_a) ∇_a W_ab`; `pressure_gradient: corrected`), by `M⁻¹ s`; the
/// plain sum `s` where `|det M|` is below 0.1 (a particle with a one-sided or sparse
/// neighbourhood, where `M` is ill conditioned; 1 on a full lattice).
fn corrected_gradient(m: &[[f64; 3]; 3], s: &[f64; 3]) -> [f64; 3] {
    crate::kinematics::inverse(m, 0.1).map_or(*s, |inv| crate::kinematics::mat_vec(&inv, *s))
}

/// `Σ_b m_b W_ab` over row `a`, self included (`m_a W(0)`): the summation density of one
/// particle, from the pair kernel values of the current list.
#[inline]
fn kernel_sum(list: &NeighborList, pk: &PairKernel, m: &[f64], w0: f64, a: usize) -> f64 {
    let mut s = m[a] * w0;
    for en in list.range(a) {
        let w = pk.w[en];
        if w != 0.0 {
            s += m[list.indices[en] as usize] * w;
        }
    }
    s
}

#[cfg(test)]
mod corrected_gradient_tests {
    use super::corrected_gradient;
    use crate::kernel::CubicSpline;

    /// `pressure_gradient: corrected` recovers the gradient of a linear field exactly on a
    /// disordered arrangement (a jittered lattice, ±0.3 Δx) and of the sparse bed's anisotropic
    /// lattice, where the plain sum is off by the arrangement's moment: to 1e-10 relative.
    #[test]
    fn corrected_gradient_is_exact_for_a_linear_field() {
        let dx = 5e-3;
        let k = CubicSpline::new(1.7 * dx);
        let grad = [120.0, -35.0, 800.0];
        let p = |x: &[f64; 3]| 2494.0 + grad[0] * x[0] + grad[1] * x[1] + grad[2] * x[2];
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for (s, jitter) in [([dx; 3], 0.6), ([7.5e-3, 7.5e-3, 6.17e-3], 0.0)] {
            let xa = [0.0; 3];
            let (mut sum, mut m) = ([0.0; 3], [[0.0; 3]; 3]);
            let mut plain_err: f64 = 0.0;
            for i in -4i32..=4 {
                for j in -4i32..=4 {
                    for l in -4i32..=4 {
                        if i == 0 && j == 0 && l == 0 {
                            continue;
                        }
                        let xb = [
                            (i as f64 + jitter * rnd()) * s[0],
                            (j as f64 + jitter * rnd()) * s[1],
                            (l as f64 + jitter * rnd()) * s[2],
                        ];
                        let d = [xa[0] - xb[0], xa[1] - xb[1], xa[2] - xb[2]];
                        let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                        let f = k.f(r);
                        let vb = s[0] * s[1] * s[2];
                        let gw = [d[0] * f, d[1] * f, d[2] * f];
                        for a in 0..3 {
                            sum[a] += vb * (p(&xb) - p(&xa)) * gw[a];
                            for b in 0..3 {
                                m[a][b] -= vb * gw[a] * d[b];
                            }
                        }
                    }
                }
            }
            let g = corrected_gradient(&m, &sum);
            for a in 0..3 {
                assert!(
                    (g[a] - grad[a]).abs() <= 1e-10 * 800.0,
                    "{s:?}: {g:?} against {grad:?}"
                );
                plain_err = plain_err.max((sum[a] - grad[a]).abs() / 800.0);
            }
            assert!(
                plain_err > 1e-4,
                "the arrangement should matter: {plain_err}"
            );
        }
    }
}
