//! Parameters of the `sph_gas` actor (SI units), their documentation and validation.
//!
//! Defaults describe the Martian near-surface atmosphere of the plume scene (ch. 6.2.2): CO₂
//! (M = 44.01 g/mol, γ = 1.29) at 600 Pa and 210 K, so ρ = p M / (R T) = 0.01512 kg/m³ and the
//! isothermal sound speed `(R T / M)^½ = 199.4 m/s`; viscosity 10 µPa·s (thesis value).

use crate::boundary::parse_face;
use crate::params::{whole_cells, ParamError};
use grainflow_runtime::ParamDoc;
use serde::{Deserialize, Serialize};

/// Universal gas constant (J mol⁻¹ K⁻¹).
pub const GAS_CONSTANT: f64 = 8.314_462_618;

/// Equation of state / energy model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum EnergyModel {
    /// `p = ρ R T / M` at the fixed temperature `temperature` (no energy equation).
    #[default]
    Isothermal,
    /// `p = (γ − 1) ρ u` with the SPH energy equation `du/dt = (p/ρ²) Σ m_b v_ab·∇W_ab`.
    Adiabatic,
}

/// Monaghan artificial viscosity `Π_ab = (−α c̄ μ_ab + β μ_ab²)/ρ̄` on approaching pairs (off by
/// default: the physical Morris viscosity is the model; this is an option for strong shocks).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ArtificialViscosity {
    pub alpha: f64,
    #[serde(default)]
    pub beta: f64,
}

/// A block of the initial gas lattice whose particles carry `porosity` times the ambient mass, so
/// that the gas in the pores of a bed starts at the ambient (intrinsic) pressure.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PorousRegion {
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    pub porosity: f64,
}

/// How the gas in a `porous` fill block is represented.
///
/// Decision (issue 6, session 6): `light` (the default, sessions 1–5) puts the pores' gas on the
/// ambient lattice with particles of ε m₀. `sparse` is the standard two-fluid SPH formulation
/// (Robinson, Cleary & Monaghan 2014 SPH-DEM; Laibe & Price 2012): every gas particle carries the
/// same mass m₀, the summation gives the superficial density `Σ m W = ε ρ_g`, so the pores' gas
/// is 1/ε sparser and moves at the pore velocity, and the particle number flux is continuous
/// across a bed's surface (with light particles it cannot be: the free gas piles up on the bed,
/// see `scenarios/gas_darcy.yaml`). The block's particles lie on a lattice of number density
/// exactly `ε/Δx³` (see `sparse_block` in the actor). The particles are about `1.41 Δx` apart at ε = 0.36,
/// so the smoothing length must be large enough for the bed (`smoothing_length_factor` ≈ 1.7).
/// A sparse block must not border a buffer (outlet or inlet, which lie on the ambient lattice).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PorousFill {
    #[default]
    Light,
    Sparse,
}

/// How fluid gas particles get their density (`density`).
///
/// Decision (issue 6, session 7, under test): `summation` (the default, sessions 1–7) sums
/// `ρ_a = Σ_b m_b W_ab` every step. `continuity` integrates `dρ_a/dt = Σ_b m_b (v_a − v_b)·∇_a W_ab`
/// (Monaghan 1994) after each drift, with the velocities that moved the particles and the kernel
/// gradients at the new positions, so that a particle's pressure follows its own volume history
/// rather than its neighbours' arrangement. Why: in `gas_fluidisation` and `gas_darcy` the
/// probes' pressure drop is 0.77–0.80 of the force the grains receive while the momentum budget
/// closes on the pair forces (session 7), and the gap grows with the absolute pressure, which
/// points at arrangement errors of the summation density times `c²`. Initial state: at the
/// first window (once the coupler has handed in ε) every fluid particle starts at
/// `ρ_a = ε_a ρ_amb` with ε_a the porosity of the equation of state (the exact bulk density:
/// `ε ρ_amb` in a bed's pores, `ρ_amb` in the open), i.e. at the ambient pressure; an inlet
/// particle that joins the fluid keeps its buffer density (the jet's, or the extrapolated one),
/// an outlet particle carried back keeps the ambient one. No density diffusion.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum GasDensity {
    #[default]
    Summation,
    Continuity,
}

/// Reference pressure subtracted in the pair pressure force (`pressure_offset`).
///
/// The momentum equation uses `(p_a − p_ref)/ρ_a² + (p_b − p_ref)/ρ_b²`; every pair term stays
/// antisymmetric, so momentum is conserved exactly for any `p_ref`, and in the continuum a
/// uniform `p_ref` exerts no force. In SPH its product with the arrangement-dependent kernel-sum
/// errors does. `ambient` (the default since session 1: `p_ref` = `pressure`) keeps the ambient
/// lattice an exact rest state; `none` (`p_ref = 0`, the full pressure) exists to measure how
/// much the background pressure's coupling to those errors moves the result (issue 6,
/// session 7). The energy equation always uses the full pressure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PressureOffset {
    #[default]
    Ambient,
    None,
}

/// Discretisation of the pressure force (`pressure_gradient`).
///
/// `symmetric` (the default): the pairwise antisymmetric `−Σ_b m_b (p̂_a/ρ_a² + p̂_b/ρ_b²) ∇_a W_ab`
/// (momentum conserved to round-off). `corrected`: the kernel-corrected difference form
/// `−(1/ρ_a) L_a Σ_b V_b (p_b − p_a) ∇_a W_ab`, `V_b = m_b/ρ_b`, `L_a` the inverse of
/// `Σ_b V_b ∇_a W_ab ⊗ (x_b − x_a)` (plain sum where its determinant is below 0.1): exact for a
/// linear pressure on any arrangement, independent of any reference pressure, but not pairwise
/// antisymmetric, so momentum is conserved only to the discretisation error. Use it with
/// `shifting` (the difference form alone lets the arrangement drift: unsteady flow).
///
/// Why (issue 6, session 8): in `gas_fluidisation` the symmetric form inside the bed's pores
/// (sparse equal-mass particles, h/s ≈ 1.13) transmits about 1.28× the pressure difference its
/// particles read (probes 0.77 of the bed force): with `corrected` only where ε ≥ 0.99 (the free
/// gas) the ratio stays 0.75–0.78, with `corrected` only inside the bed it is 0.99 on average,
/// so the error is the symmetric form's on the bed's flowing arrangement, not the probes'. But
/// the difference form alone is unsteady there (10 ms means of the bed force 20–186 Pa); with
/// `shifting: 0.05` it is steady and the probes read 0.93–1.02 of the bed force per 10 ms, and
/// the fluidisation check, which since session 10 reads the drop at lift-off (the session-8
/// plateau, 95.5 Pa, was the accelerating bed's), passes with them: 80.8 Pa against the 80.2 Pa
/// weight (1.007; default scheme 0.841). But `gas_darcy` fails (slope 1784 against 2003 Pa/m,
/// the bed carrying 0.88 of the inlet's flux; against the bed's own flux +1.2 %): its probes
/// show a standing −52 Pa dip mid-bed (4.5 cm) between +6.5 and +55 Pa at 3.5 and 5.5 cm, and
/// the drop collapses at 0.20 s (session 10, `darcy_momentum_budget`). So both options
/// stay off by default and in every scene (measured on the loaded machine, 3.5–6 min each:
/// `fluidisation_threshold`, `darcy_pressure_gradient` and `fluidisation_momentum_budget` with
/// `GRAINFLOW_GAS_OVERRIDES="actors[0].params.pressure_gradient=corrected;actors[0].params.shifting=0.05"`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PressureGradient {
    #[default]
    Symmetric,
    Corrected,
}

/// Smoothing kernel of the gas (`kernel`): the cubic spline of eq. (5.14) (default) or the
/// Wendland C² function ([`crate::kernel::WendlandC2`]), both on the support `2h`, `h` set by
/// `smoothing_length_factor`.
///
/// Why an option (issue 6, session 9): the probes' pressure difference in `gas_fluidisation` was
/// 0.77 of the bed force and shrank with a larger `h` (0.79–0.84 at 2.0 Δx); the cubic spline
/// pairs particles at large `h`, the Wendland kernel does not (DualSPHysics' default kernel).
/// Measured (`fluidisation_momentum_budget`, 10 ms means of probes over bed force while lifted,
/// loaded machine): Wendland at 1.7 Δx 0.80–0.82, at 2.0 Δx 0.80–0.84, no better than the cubic
/// spline at 2.0 Δx. The kernel was not the cause: most of the gap was the frozen porosity
/// (see the drag coupler's `porosity_gradient`). No scene uses it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum GasKernel {
    #[default]
    CubicSpline,
    WendlandC2,
}

/// A downward (−z) jet: particles are injected through the rectangle `width × depth` centred at
/// `center` in the plane `z = height`, at `velocity`, `density` and `temperature`.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Nozzle {
    /// Centre `[x, y]` of the exit (m), default the box centre.
    #[serde(default)]
    pub center: Option<[f64; 2]>,
    /// Exit extent along x (m).
    #[serde(default = "d_width")]
    pub width: f64,
    /// Exit extent along y (m), default the box's y length (a slot across a periodic y).
    #[serde(default)]
    pub depth: Option<f64>,
    /// z of the exit plane (m), default the top of the box.
    #[serde(default)]
    pub height: Option<f64>,
    /// Jet speed, downward (m/s).
    #[serde(default = "d_jet")]
    pub velocity: f64,
    /// Jet density (kg/m³), default the ambient density.
    #[serde(default)]
    pub density: Option<f64>,
    /// Jet temperature (K), default the ambient temperature.
    #[serde(default)]
    pub temperature: Option<f64>,
    /// Time the jet starts (s).
    #[serde(default)]
    pub start: f64,
    /// Ramp time (s): the jet speed rises linearly from 0 at `start` to `velocity` at
    /// `start + ramp` (0: a step). A slowly ramped flux is how a fluidisation experiment finds
    /// its threshold: the bed lifts while the drop climbs through its weight, not after a step
    /// that overshoots it.
    #[serde(default)]
    pub ramp: f64,
    /// Pressure of the inlet buffer in the momentum equation (see [`BufferPressure`]).
    #[serde(default)]
    pub buffer_pressure: BufferPressure,
}

/// What pressure the inlet buffer particles carry. Either way the buffer moves at the jet
/// velocity and carries the jet density in its particle masses, so the injected mass flux is
/// `ρ_j v` exactly; the choice only sets the pressure the fluid next to the buffer feels.
///
/// Decision (issue 6): `prescribed` (the default) holds the jet's own state, `p(ρ_j, T_j)`: a
/// free jet exhausting into the ambient at its exit pressure (the plume). `extrapolated` gives
/// each buffer particle the Shepard mean of its fluid neighbours' pressure (a zero-gradient
/// pressure condition, the usual one for a subsonic velocity inlet): a fan pushing gas into a
/// duct whose pressure builds up behind the inlet (Darcy and fluidisation checks). With the
/// prescribed pressure there, the buffer sits below the pressure the bed needs, the fluid next
/// to it is sucked against the buffer and only 77 % of `ρ_j v` reached the bed (measured:
/// superficial mass flux 0.0078 of 0.01 kg m⁻² s⁻¹ in `gas_darcy`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum BufferPressure {
    #[default]
    Prescribed,
    Extrapolated,
}

#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SphGasParams {
    /// Lattice spacing (m); h = 1.2 dx.
    pub dx: f64,
    #[serde(default)]
    pub box_lo: [f64; 3],
    /// Upper corner (m); a whole number of dx from `box_lo` on every axis.
    pub box_hi: [f64; 3],
    #[serde(default)]
    pub periodic: [bool; 3],
    /// Faces with fixed wall particles; default every non-periodic face not in `outflow`.
    #[serde(default)]
    pub walls: Option<Vec<String>>,
    /// Faces through which gas leaves (held at the ambient pressure).
    #[serde(default)]
    pub outflow: Vec<String>,
    #[serde(default = "d_layers")]
    pub boundary_layers: usize,
    /// Ambient pressure (Pa) of the initial fill.
    #[serde(default = "d_p")]
    pub pressure: f64,
    /// Ambient temperature (K).
    #[serde(default = "d_t")]
    pub temperature: f64,
    /// Molar mass (kg/mol).
    #[serde(default = "d_m")]
    pub molar_mass: f64,
    /// Ratio of specific heats (adiabatic model).
    #[serde(default = "d_gamma")]
    pub gamma: f64,
    #[serde(default)]
    pub energy: EnergyModel,
    /// Dynamic viscosity μ_g (Pa s).
    #[serde(default = "d_mu")]
    pub viscosity: f64,
    #[serde(default)]
    pub artificial_viscosity: Option<ArtificialViscosity>,
    #[serde(default)]
    pub gravity: [f64; 3],
    #[serde(default = "d_cfl")]
    pub cfl: f64,
    /// Initial velocity of the fill (m/s).
    #[serde(default)]
    pub velocity: [f64; 3],
    #[serde(default)]
    pub porous: Vec<PorousRegion>,
    /// Particles of the `porous` blocks: lighter on the lattice, or of equal mass and sparser.
    #[serde(default)]
    pub porous_fill: PorousFill,
    /// Smoothing length over `dx` (default [`crate::gas::actor::GAS_H_OVER_DX`]).
    #[serde(default)]
    pub smoothing_length_factor: Option<f64>,
    /// Smoothing kernel: cubic spline (default) or Wendland C².
    #[serde(default)]
    pub kernel: GasKernel,
    /// Carry each particle's input porosity along its path through a window with the input
    /// `porosity_gradient` (first order), instead of holding the window-start value (the
    /// default; see the module doc of [`super::actor`] for why and what it changes).
    #[serde(default)]
    pub porosity_advection: bool,
    /// The gas applies the pore pressure itself. Decision (issue 6, session 6): with `true` the gas keeps `ε_a` of its own SPH pressure
    /// force and hands the rest, `(1 − ε_a) m_a a_p`, to the grains inside the published drag
    /// impulse (the drag coupler's `pore_pressure` must then be `false`). Model A as before
    /// (gas `−ε∇p`, grains `−(1 − ε)∇p`), but with one gradient: the coupler's default computes
    /// the grains' share from its own, kernel-corrected gradient at the grains and hands the
    /// gas the opposite, so the gas's net force `−∇p_SPH + (1 − ε)∇p_coupler` amplifies any
    /// difference between the two gradients by 1/ε (2.8 at ε = 0.36), and near a bed's surface
    /// the grains' gradient (fitted across the pressure's change of slope there) lands on the gas
    /// inside the bed. Measured in `gas_darcy` (sparse fill): the local slope was 1.12–1.24 ×
    /// μ q_bed/k with the coupler's split, depending on the coupling kernel. Pairwise the SPH
    /// pressure force is antisymmetric, so gas + grains momentum stays conserved to round-off;
    /// the grains receive their share one window late, as the drag reaction.
    #[serde(default)]
    pub pore_pressure: bool,
    /// Density of fluid particles: summation (default) or the continuity equation.
    #[serde(default)]
    pub density: GasDensity,
    /// Reference pressure of the pair pressure force: the ambient (default) or none.
    #[serde(default)]
    pub pressure_offset: PressureOffset,
    /// Pressure force: symmetric (default) or the kernel-corrected difference form.
    #[serde(default)]
    pub pressure_gradient: PressureGradient,
    /// Particle shifting coefficient `A` (0: off, the default): after every step each fluid
    /// particle moves by `δr = −A h² ∇C_a`, `∇C_a = Σ_b V_b ∇_a W_ab` (the gradient of the
    /// particle concentration, zero on a uniform arrangement; Lind et al. 2012's Fickian
    /// shifting), capped at 0.05 Δx per step; velocities and masses are kept, so momentum is
    /// unchanged, and the summation density follows the new positions. In [0, 0.5].
    #[serde(default)]
    pub shifting: f64,
    #[serde(default)]
    pub nozzle: Option<Nozzle>,
    /// Points where the port `probe_pressure` samples the pressure (m).
    #[serde(default)]
    pub probes: Vec<[f64; 3]>,
    /// `true`: the port `probe_pressure` gives each probe's pressure averaged over the last
    /// window (trapezoidal over the sub-steps, from the window start after its re-evaluation
    /// with the new porosity) instead of its value at the window end. What a transducer of
    /// bandwidth well below the gas's acoustic frequencies reads, and the same time base as
    /// the impulse the grains receive (the coupler hands them the window-mean force). Costs
    /// one Shepard sum per probe and sub-step (O(N) each).
    #[serde(default)]
    pub probe_window_mean: bool,
    /// Heights `z` (m) of the horizontal planes across which the port `plane_stress` measures
    /// the momentum flux of the pair pressure force (a diagnostic).
    #[serde(default)]
    pub stress_planes: Vec<f64>,
}

fn d_width() -> f64 {
    0.05
}
fn d_jet() -> f64 {
    100.0
}
fn d_layers() -> usize {
    3
}
fn d_p() -> f64 {
    600.0
}
fn d_t() -> f64 {
    210.0
}
fn d_m() -> f64 {
    0.04401
}
fn d_gamma() -> f64 {
    1.29
}
fn d_mu() -> f64 {
    1e-5
}
fn d_cfl() -> f64 {
    0.25
}

impl SphGasParams {
    /// All defaults in a box `[0, box_hi]`.
    pub fn new(dx: f64, box_hi: [f64; 3]) -> SphGasParams {
        SphGasParams {
            dx,
            box_lo: [0.0; 3],
            box_hi,
            periodic: [false; 3],
            walls: None,
            outflow: Vec::new(),
            boundary_layers: d_layers(),
            pressure: d_p(),
            temperature: d_t(),
            molar_mass: d_m(),
            gamma: d_gamma(),
            energy: EnergyModel::Isothermal,
            viscosity: d_mu(),
            artificial_viscosity: None,
            gravity: [0.0; 3],
            cfl: d_cfl(),
            velocity: [0.0; 3],
            porous: Vec::new(),
            porous_fill: PorousFill::Light,
            smoothing_length_factor: None,
            kernel: GasKernel::CubicSpline,
            porosity_advection: false,
            pore_pressure: false,
            density: GasDensity::Summation,
            pressure_offset: PressureOffset::Ambient,
            pressure_gradient: PressureGradient::Symmetric,
            shifting: 0.0,
            nozzle: None,
            probes: Vec::new(),
            probe_window_mean: false,
            stress_planes: Vec::new(),
        }
    }

    /// Smoothing length over the lattice spacing.
    pub fn h_over_dx(&self) -> f64 {
        self.smoothing_length_factor
            .unwrap_or(super::actor::GAS_H_OVER_DX)
    }

    /// Ambient density `p M / (R T)` (kg/m³).
    pub fn ambient_density(&self) -> f64 {
        self.pressure * self.molar_mass / (GAS_CONSTANT * self.temperature)
    }
}

#[rustfmt::skip]
pub const PARAMS: &[ParamDoc] = &[
    ParamDoc { name: "dx", unit: "m", default: "required", doc: "lattice spacing of the initial fill; h = 1.2 dx" },
    ParamDoc { name: "box_lo", unit: "m", default: "[0, 0, 0]", doc: "lower corner of the gas domain" },
    ParamDoc { name: "box_hi", unit: "m", default: "required", doc: "upper corner; whole number of dx per axis" },
    ParamDoc { name: "periodic", unit: "", default: "[false, false, false]", doc: "periodic axes" },
    ParamDoc { name: "walls", unit: "", default: "non-periodic faces not in outflow", doc: "faces with fixed wall particles (x_lo ... z_hi), Adami pressure, no slip" },
    ParamDoc { name: "outflow", unit: "", default: "[]", doc: "faces through which gas leaves (buffer held at the ambient pressure)" },
    ParamDoc { name: "boundary_layers", unit: "1", default: "3", doc: "particle layers of walls and buffers" },
    ParamDoc { name: "pressure", unit: "Pa", default: "600", doc: "ambient pressure (Mars)" },
    ParamDoc { name: "temperature", unit: "K", default: "210", doc: "ambient temperature (Mars)" },
    ParamDoc { name: "molar_mass", unit: "kg/mol", default: "0.04401", doc: "CO2" },
    ParamDoc { name: "gamma", unit: "1", default: "1.29", doc: "ratio of specific heats (adiabatic model)" },
    ParamDoc { name: "energy", unit: "", default: "isothermal", doc: "isothermal | adiabatic (SPH energy equation)" },
    ParamDoc { name: "viscosity", unit: "Pa s", default: "1e-5", doc: "μ_g, Morris laminar viscosity" },
    ParamDoc { name: "artificial_viscosity", unit: "", default: "none", doc: "{alpha, beta}: Monaghan artificial viscosity (option)" },
    ParamDoc { name: "gravity", unit: "m/s^2", default: "[0, 0, 0]", doc: "body force on the gas" },
    ParamDoc { name: "cfl", unit: "1", default: "0.25", doc: "Δt = min(cfl h/(c+|v|), cfl (h/|a|)^½, 0.125 ρh²/μ)" },
    ParamDoc { name: "velocity", unit: "m/s", default: "[0, 0, 0]", doc: "initial velocity of the fill" },
    ParamDoc { name: "porous", unit: "", default: "[]", doc: "[{lo, hi, porosity}]: fill blocks at porosity × the ambient mass (gas in a bed's pores)" },
    ParamDoc { name: "porous_fill", unit: "", default: "light", doc: "light: porous blocks on the lattice with particles of ε m0 | sparse: particles of m0, 1/ε sparser (number flux continuous across a bed's surface; needs smoothing_length_factor ≈ 1.7)" },
    ParamDoc { name: "smoothing_length_factor", unit: "1", default: "1.3", doc: "h / dx, in [1.2, 2.0]" },
    ParamDoc { name: "kernel", unit: "", default: "cubic_spline", doc: "smoothing kernel on the support 2h: cubic_spline (eq. 5.14) | wendland_c2 (no pairing at large h)" },
    ParamDoc { name: "porosity_advection", unit: "", default: "false", doc: "true: ε_a(t) = ε_a(t0) + (x_a − x_a(t0))·∇ε (input porosity_gradient) inside a window; false: ε frozen at the window start" },
    ParamDoc { name: "pore_pressure", unit: "", default: "false", doc: "true: the gas keeps ε of its own pressure force and hands (1−ε) to the grains in the drag impulse (set the drag coupler's pore_pressure: false)" },
    ParamDoc { name: "density", unit: "", default: "summation", doc: "summation: ρ = Σ m W | continuity: dρ/dt = Σ m_b v_ab·∇W, started at ε ρ_amb (the ambient pressure) at the first window" },
    ParamDoc { name: "pressure_gradient", unit: "", default: "symmetric", doc: "pressure force: symmetric (pairwise antisymmetric, momentum to round-off) | corrected (kernel-corrected difference form, exact for linear p, momentum to the discretisation error; use with shifting)" },
    ParamDoc { name: "shifting", unit: "1", default: "0", doc: "particle shifting A: each step δr = −A h² ∇C (capped at 0.05 dx), in [0, 0.5]; 0 is off" },
    ParamDoc { name: "pressure_offset", unit: "", default: "ambient", doc: "p_ref in the pair pressure force (p_a − p_ref)/ρ_a² + (p_b − p_ref)/ρ_b²: ambient (the `pressure`) | none (0, the full pressure)" },
    ParamDoc { name: "nozzle", unit: "", default: "none", doc: "{center [x,y], width 0.05, depth (y length), height (box top), velocity 100, density (ambient), temperature (ambient), start 0, ramp 0 (s: linear rise of the speed from start), buffer_pressure prescribed | extrapolated}: downward jet" },
    ParamDoc { name: "probes", unit: "m", default: "[]", doc: "points sampled by port probe_pressure" },
    ParamDoc { name: "probe_window_mean", unit: "", default: "false", doc: "probe_pressure as each probe's mean over the last window (trapezoidal over the sub-steps) instead of its window-end value" },
    ParamDoc { name: "stress_planes", unit: "m", default: "[]", doc: "heights z of the planes of port plane_stress (pair pressure force's momentum flux per area)" },
];

/// The validated geometry.
#[derive(Clone, Debug, PartialEq)]
pub struct GasLayout {
    pub cells: [usize; 3],
    /// `(axis, upper)` of walls.
    pub walls: Vec<(usize, bool)>,
    /// `(axis, upper)` of outflow faces.
    pub outflow: Vec<(usize, bool)>,
}

fn err(field: &'static str, msg: impl Into<String>) -> ParamError {
    ParamError {
        field,
        msg: msg.into(),
    }
}

fn pos(field: &'static str, v: f64, unit: &str) -> Result<(), ParamError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(err(
            field,
            format!("must be a positive number of {unit}; got {v}"),
        ))
    }
}

fn faces(field: &'static str, list: &[String]) -> Result<Vec<(usize, bool)>, ParamError> {
    list.iter()
        .map(|s| {
            parse_face(s).ok_or_else(|| {
                err(
                    field,
                    format!("unknown face `{s}`; use x_lo, x_hi, y_lo, y_hi, z_lo or z_hi"),
                )
            })
        })
        .collect()
}

/// Checks every parameter; returns the geometry.
pub fn validate(p: &SphGasParams) -> Result<GasLayout, ParamError> {
    pos("dx", p.dx, "m")?;
    let mut cells = [0; 3];
    for k in 0..3 {
        cells[k] = whole_cells(p.box_hi[k] - p.box_lo[k], p.dx).ok_or_else(|| {
            err(
                "box_hi",
                format!(
                    "box length on axis {k} is {} m: must be a positive whole number of dx = {} m",
                    p.box_hi[k] - p.box_lo[k],
                    p.dx
                ),
            )
        })?;
    }
    let total = cells.iter().product::<usize>();
    if total > 5_000_000 {
        return Err(err(
            "dx",
            format!("{total} gas particles; enlarge dx (at most 5e6)"),
        ));
    }
    pos("pressure", p.pressure, "Pa")?;
    pos("temperature", p.temperature, "K")?;
    pos("molar_mass", p.molar_mass, "kg/mol")?;
    if !(p.gamma.is_finite() && p.gamma > 1.0) {
        return Err(err("gamma", format!("must exceed 1; got {}", p.gamma)));
    }
    if !(p.viscosity.is_finite() && p.viscosity >= 0.0) {
        return Err(err(
            "viscosity",
            format!("must be zero or positive (Pa s); got {}", p.viscosity),
        ));
    }
    if let Some(av) = p.artificial_viscosity {
        if !(av.alpha.is_finite() && av.alpha >= 0.0 && av.beta.is_finite() && av.beta >= 0.0) {
            return Err(err(
                "artificial_viscosity",
                "alpha and beta must be zero or positive",
            ));
        }
    }
    if !(p.cfl.is_finite() && p.cfl > 0.0 && p.cfl <= 1.0) {
        return Err(err("cfl", format!("must lie in (0, 1]; got {}", p.cfl)));
    }
    if !(p.shifting.is_finite() && (0.0..=0.5).contains(&p.shifting)) {
        return Err(err(
            "shifting",
            format!(
                "must lie in [0, 0.5] (0 is off; 0.05 is typical); got {}",
                p.shifting
            ),
        ));
    }
    let hf = p.h_over_dx();
    if !(hf.is_finite() && (1.2..=2.0).contains(&hf)) {
        return Err(err(
            "smoothing_length_factor",
            format!("must lie in [1.2, 2.0] (h / dx); got {hf}"),
        ));
    }
    // The fluid particle nearest a face (dx/2 inside) reaches 2h − dx/2 behind it.
    if p.boundary_layers < 2 || (p.boundary_layers as f64) < 2.0 * hf - 0.5 {
        return Err(err(
            "boundary_layers",
            format!(
                "{} layers do not cover the kernel support 2h = {:.2} dx; use at least {}",
                p.boundary_layers,
                2.0 * hf,
                ((2.0 * hf - 0.5).ceil() as usize).max(2)
            ),
        ));
    }
    if !p.gravity.iter().chain(&p.velocity).all(|x| x.is_finite()) {
        return Err(err("gravity", "gravity and velocity must be finite"));
    }
    let outflow = faces("outflow", &p.outflow)?;
    let walls = match &p.walls {
        Some(w) => faces("walls", w)?,
        None => (0..3)
            .filter(|&k| !p.periodic[k])
            .flat_map(|k| [(k, false), (k, true)])
            .filter(|f| !outflow.contains(f))
            .collect(),
    };
    for &(k, u) in walls.iter().chain(&outflow) {
        if p.periodic[k] {
            return Err(err(
                if outflow.contains(&(k, u)) {
                    "outflow"
                } else {
                    "walls"
                },
                format!("axis {k} is periodic: it has no faces"),
            ));
        }
    }
    if walls.iter().any(|f| outflow.contains(f)) {
        return Err(err(
            "outflow",
            "a face cannot be both a wall and an outflow",
        ));
    }
    for r in &p.porous {
        if !(r.porosity > 0.0 && r.porosity <= 1.0) {
            return Err(err(
                "porous",
                format!("porosity must lie in (0, 1]; got {}", r.porosity),
            ));
        }
    }
    if let Some(n) = &p.nozzle {
        pos("nozzle", n.width, "m (width)")?;
        pos("nozzle", n.velocity, "m/s (velocity)")?;
        if !(n.ramp.is_finite() && n.ramp >= 0.0) {
            return Err(err(
                "nozzle",
                format!("ramp {} s must be a finite time ≥ 0 (0: a step)", n.ramp),
            ));
        }
        if let Some(d) = n.density {
            pos("nozzle", d, "kg/m^3 (density)")?;
        }
        if let Some(t) = n.temperature {
            pos("nozzle", t, "K (temperature)")?;
        }
        if let Some(d) = n.depth {
            pos("nozzle", d, "m (depth)")?;
        }
        let z = n.height.unwrap_or(p.box_hi[2]);
        if !(z > p.box_lo[2] && z <= p.box_hi[2]) {
            return Err(err(
                "nozzle",
                format!(
                    "height {z} m must lie in ({}, {}] m",
                    p.box_lo[2], p.box_hi[2]
                ),
            ));
        }
        if walls.contains(&(2, true)) && n.height.is_none_or(|h| h >= p.box_hi[2]) {
            return Err(err(
                "nozzle",
                "the nozzle exits through the top face, which is a wall; add z_hi to `outflow` or set nozzle.height below the top",
            ));
        }
    }
    if p.porous_fill == PorousFill::Sparse {
        let exit_z = p.nozzle.as_ref().map(|n| n.height.unwrap_or(p.box_hi[2]));
        for r in &p.porous {
            let at_outflow = outflow.iter().any(|&(a, up)| {
                if up {
                    r.hi[a] >= p.box_hi[a]
                } else {
                    r.lo[a] <= p.box_lo[a]
                }
            });
            let at_inlet = exit_z.is_some_and(|z| r.lo[2] < z && r.hi[2] >= z);
            if at_outflow || at_inlet {
                return Err(err(
                    "porous_fill",
                    "`sparse` blocks must not border an outflow face or the nozzle's exit plane (the buffers lie on the ambient lattice); leave free gas between them or use `light`",
                ));
            }
        }
    }
    for x in &p.probes {
        if !x.iter().all(|c| c.is_finite()) {
            return Err(err("probes", "probe points must be finite"));
        }
    }
    Ok(GasLayout {
        cells,
        walls,
        outflow,
    })
}
