//! Parameters of the `sph_granular` actor (SI units), their documentation and validation.

pub use crate::boundary::BoundaryPressure;
use crate::boundary::{parse_face, BETA_MAX_DEFAULT};
pub use crate::density::{DensityModel, DiffusionForm, KernelGradient};
use crate::hurley2015_friction::DEFAULT_STRAIN_RATE_FLOOR;
pub use crate::surface_pressure::SurfacePressure;
use grainflow_runtime::ParamDoc;
use serde::{Deserialize, Serialize};

/// The sound speed `c_a` of a particle in the artificial viscosity's pair mean `c̄`.
///
/// `jammed` (the default) takes eq. (5.6)'s at `max(ρ, ρ0)`, as the time step does: a loose
/// particle is damped as if it were jammed. `state` takes eq. (5.6)'s at the particle's own
/// density, zero below ρ0 (a loose particle carries no pressure and has no sound speed), so a
/// pair of loose particles closes without viscous resistance and a loose one meeting a jammed
/// one feels half of it.
///
/// Why (session 20): with `jammed`, a dilated flowing particle (p = 0) is held apart from its
/// neighbours by a viscosity of `α c h ρ`, with `c ∝ κ^½`, so the stiffer the grains the slower
/// the dilated base of a collapse closes up again; it slides at p = 0 on the layer-weight
/// floor's friction alone. On the Table 5.5 column at κ = 1e6 every moving particle of the four
/// bottom layers stayed at p = 0, 0.83–0.94 ρ0, for 0.25 s and the runout came out 10 % longer
/// than at κ = 1e5; with `state` the base recompacts and the runouts at κ = 1e6 and 1e7 lie within
/// 1.7 % and 3.0 % of κ = 1e5's (`collapse::stiffness_checks`).
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ViscositySound {
    /// Eq. (5.6) at `max(ρ, ρ0)`.
    #[default]
    Jammed,
    /// Eq. (5.6) at `ρ`: zero below ρ0.
    State,
}

/// A limiter on the artificial viscosity (`artificial_viscosity_switch`).
///
/// `balsara` (Balsara 1995, as in Monaghan's and Price's codes): each pair's Π is scaled by
/// `(f_a + f_b)/2`, `f = |∇·v| / (|∇·v| + |∇×v| + 1e-4 c/h)`, with `∇·v` and `∇×v` from the
/// particle's velocity gradient of eq. (5.21). The Monaghan term acts on every approaching pair,
/// so in a shear flow it adds a shear viscosity of about `α c h / 10` that the rate law of eq.
/// (5.7) does not have and that vanishes only as `h → 0`; the switch keeps it on compression
/// (impacts, sound and elastic compression waves) and takes it off shear.
///
/// Why (session 22): on the inclined plane at 21° (Table 5.2, elastic sub-yield model, α = 1)
/// the layer flowed at a bulk shear rate of 4.8 1/s against the rate law's steady 12.0 1/s:
/// the artificial viscosity carried about a sixth of the shear stress, a share that falls with
/// Δx (ch. 5's resolution study, Fig. 5.7c, refines it away).
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ViscositySwitch {
    /// Π as Monaghan (1992) wrote it, on every approaching pair.
    #[default]
    None,
    /// Π scaled by the pair's mean Balsara factor.
    Balsara,
    /// As `balsara`, but a particle's factor is 1 unless it flows: its stress on the yield
    /// surface (the elastic sub-yield model; the viscous one is always there) and its
    /// `‖D‖ ≥ strain_rate_floor` (D_min, the rate below which the thesis's law is regularised).
    /// The artificial viscosity is taken off the shear of flowing material only and keeps
    /// damping the elastic waves of a resting or creeping one.
    ///
    /// Why the rate (session 22): with the yield test alone, the Table 5.2 layer at 15°
    /// (`tanθ` = μ_l, at yield everywhere) lost its damping and crept at about 1 cm/s for 8 s
    /// (bulk ‖D‖ 0.02 1/s; final bulk speed 0.27 of its peak), where the full Π stops it (0.015).
    BalsaraYielding,
}

/// A wall that moves with a prescribed velocity from `start` on (e.g. a gate lifted at 2 m/s).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WallMotion {
    /// Face name of the wall (one of `walls`).
    pub face: String,
    /// Velocity (m/s).
    pub velocity: [f64; 3],
    /// Time the motion starts (s).
    #[serde(default)]
    pub start: f64,
}

/// A wall whose boundary particles are deleted at `time` (e.g. the containing wall at t = 0).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WallRemoval {
    pub face: String,
    /// Time of removal (s).
    #[serde(default)]
    pub time: f64,
}

/// An opening in one wall: its boundary sites inside `[lo, hi]` (the coordinates along the
/// wall's normal are ignored) are left out, and interior particles that get more than
/// `boundary_layers + 1` spacings behind the wall's plane leave the domain (they are removed).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Orifice {
    pub face: String,
    pub lo: [f64; 3],
    pub hi: [f64; 3],
}

/// An internal gate (ch. 5.3.5, ch. 5.4.3): a wall of `boundary_layers` layers of boundary
/// particles inside the box, a plane normal to one axis at `position`, spanning the box on the
/// other axes. `face` says which side it holds the material on, as the box face it stands in
/// for: `x_hi` holds material at `x < position` (its particles lie at `x > position`), `x_lo`
/// at `x > position`. It stays, vanishes at `remove_time`, or moves with `velocity` from `start`
/// (a gate lifted at 2 m/s: `velocity: [0, 0, 2]`).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Gate {
    pub face: String,
    /// Plane coordinate (m), a whole number of Δx from `box_lo`.
    pub position: f64,
    /// Time its particles are deleted (s); none: never.
    #[serde(default)]
    pub remove_time: Option<f64>,
    /// Velocity (m/s) from `start` on; none: fixed.
    #[serde(default)]
    pub velocity: Option<[f64; 3]>,
    /// Time the motion starts (s).
    #[serde(default)]
    pub start: f64,
}

/// Gravity replaced by `gravity` at `time` (an instantaneous tilt, ch. 5.4.2).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Tilt {
    /// Time of the tilt (s).
    pub time: f64,
    /// Gravity after it (m/s²).
    pub gravity: [f64; 3],
}

/// What carries a shear stress below the yield surface (see [`crate::sub_yield`]).
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum SubYield {
    /// The thesis's rigid-viscoplastic law, eq. (5.3), regularised below `strain_rate_floor`
    /// (a Newtonian fluid of viscosity (μp + c)/D_min there).
    #[default]
    Viscous,
    /// Elastic below the eq. (5.3)/(5.7) yield stress: a rate-form (Jaumann) deviatoric stress
    /// with the shear modulus `G` tied to the bulk modulus (eq. 5.6) by `poisson_ratio`, capped
    /// at `μp + c`.
    Elastic,
}

/// A block of particles on a cubic lattice of spacing `dx` inside a box with boundary layers.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SphGranularParams {
    /// Lattice spacing Δx of the loosest packing (m); h = 1.2 Δx.
    pub dx: f64,
    /// Lower corner of the container (m).
    #[serde(default)]
    pub box_lo: [f64; 3],
    /// Upper corner of the container (m); a whole number of Δx from `box_lo` on every axis.
    pub box_hi: [f64; 3],
    /// Lower corner of the particle block (m), default `box_lo`.
    #[serde(default)]
    pub block_lo: Option<[f64; 3]>,
    /// Upper corner of the particle block (m).
    pub block_hi: [f64; 3],
    /// Periodic axes `[x, y, z]` (period = box length).
    #[serde(default)]
    pub periodic: [bool; 3],
    /// Faces with boundary layers (`x_lo`, ..., `z_hi`); default every non-periodic face except
    /// the top one (the face gravity points away from).
    #[serde(default)]
    pub walls: Option<Vec<String>>,
    /// Boundary particle layers behind each wall.
    #[serde(default = "d_layers")]
    pub boundary_layers: usize,
    /// ρ0, loosest packing ("jamming") density (kg/m³).
    #[serde(default = "d_rho0")]
    pub rho0: f64,
    /// κ of eq. (5.5) (Pa); bulk modulus at ρ0 is 1.5 κ (eq. 5.6).
    #[serde(default = "d_kappa")]
    pub kappa: f64,
    /// μ_l of eq. (5.7).
    #[serde(default = "d_mu")]
    pub mu_l: f64,
    /// μ_h of eq. (5.7), default μ_l (rate independent).
    #[serde(default)]
    pub mu_h: Option<f64>,
    /// D* of eq. (5.7) (1/s).
    #[serde(default = "d_dstar")]
    pub d_star: f64,
    /// Include β of eq. (5.8), clamped to [0, 0.5].
    #[serde(default = "d_true")]
    pub dilation: bool,
    /// `ε_β`: with a value, β is taken from the dilation ratio `½ tr D/‖D‖_reg` relaxed along
    /// each particle's path over the shear strain `ε_β` (a source-decay law of the kind ch. 5.3.4
    /// proposes), then clamped; none (the default): the instantaneous eq. (5.8). See
    /// [`crate::hurley2015_friction::FrictionLaw::dilation_strain`].
    #[serde(default)]
    pub dilation_strain: Option<f64>,
    /// Cohesion c of eq. (5.3) (Pa).
    #[serde(default)]
    pub cohesion: f64,
    /// Basal friction μ_b for interior–boundary pairs; default: the bulk rate law (Table 5.2).
    #[serde(default)]
    pub basal_friction: Option<f64>,
    /// Boundary ρ0 as a fraction of ρ0 (ch. 5.3.5: about 3 % below); `boundary_pressure:
    /// thesis` only.
    #[serde(default = "d_bfac")]
    pub boundary_rho0_factor: f64,
    /// How boundary particles get their pressure (see [`BoundaryPressure`]).
    #[serde(default)]
    pub boundary_pressure: BoundaryPressure,
    /// Interior density: eq. (5.18) (`shepard`) or the continuity equation (see
    /// [`DensityModel`]).
    #[serde(default)]
    pub density: DensityModel,
    /// Kernel gradient normalisation (see [`KernelGradient`]).
    #[serde(default)]
    pub kernel_gradient: KernelGradient,
    /// δ of the density diffusion term added to the continuity equation (Molteni & Colagrossi
    /// 2009 with the hydrostatic part subtracted as Fourtakas et al. 2019, see
    /// [`crate::density::diffusion_rate`]); 0: off. `density: continuity` only.
    #[serde(default)]
    pub density_diffusion: f64,
    /// Which density diffusion term (see [`DiffusionForm`]).
    #[serde(default)]
    pub density_diffusion_form: DiffusionForm,
    /// The pressure in the yield stress of eqs. (5.3)/(5.4): the thesis's `p`, or floored at the
    /// weight of half a layer for connected particles (see [`SurfacePressure`]).
    #[serde(default)]
    pub surface_pressure: SurfacePressure,
    /// The length `ℓ` of the layer-weight floor `ρ0 |g| ℓ/2` (m); `None`: Δx (see
    /// [`crate::surface_pressure`], "Under refinement").
    #[serde(default)]
    pub surface_pressure_length: Option<f64>,
    /// β_max of eq. (5.24).
    #[serde(default = "d_betamax")]
    pub beta_max: f64,
    /// Gravity (m/s²).
    #[serde(default = "d_gravity")]
    pub gravity: [f64; 3],
    /// Step safety factor: Δt = min(cfl h/(c+|v|), cfl (h/|a|)^½, (cfl/2) ρh²‖D‖_reg/(μp+c)).
    #[serde(default = "d_cfl")]
    pub cfl: f64,
    /// D_min of the ‖D‖ regularisation (1/s).
    #[serde(default = "d_floor")]
    pub strain_rate_floor: f64,
    /// Sub-yield treatment (`viscous`: the thesis's regularised law; `elastic`).
    #[serde(default)]
    pub sub_yield: SubYield,
    /// Poisson ratio ν tying the shear modulus to the bulk modulus in the `elastic` sub-yield
    /// model: `G = 3K(1 − 2ν)/(2(1 + ν))`.
    #[serde(default = "d_poisson")]
    pub poisson_ratio: f64,
    /// How `basal_friction` caps the `elastic` sub-yield stress at the walls (`norm`: the
    /// deviator's norm at `μ_b p + c`; `traction`: the shear traction on the wall plane at
    /// `μ_b σ_n + c`, see [`crate::sub_yield::cap_traction`]; `interface`: `traction`, and
    /// the stored stress of the layer on a wall capped the same way, see
    /// [`crate::sub_yield::BasalCap::Interface`]).
    #[serde(default)]
    pub basal_cap: crate::sub_yield::BasalCap,
    /// α of the Monaghan artificial viscosity (0: off, the thesis's model).
    #[serde(default)]
    pub artificial_viscosity: f64,
    /// The sound speed in the artificial viscosity ([`ViscositySound`]).
    #[serde(default)]
    pub artificial_viscosity_sound: ViscositySound,
    /// The limiter on the artificial viscosity ([`ViscositySwitch`]).
    #[serde(default)]
    pub artificial_viscosity_switch: ViscositySwitch,
    /// Moving walls.
    #[serde(default)]
    pub wall_motion: Vec<WallMotion>,
    /// Walls deleted at a time.
    #[serde(default)]
    pub remove_walls: Vec<WallRemoval>,
    /// Internal gates.
    #[serde(default)]
    pub gates: Vec<Gate>,
    /// An opening through which particles leave.
    #[serde(default)]
    pub orifice: Option<Orifice>,
    /// A change of gravity at a time.
    #[serde(default)]
    pub tilt: Option<Tilt>,
    /// Rest criterion: kinetic energy per loosest-packing volume below this (J/m³).
    #[serde(default = "d_rest")]
    pub rest_ke_density: f64,
    /// Random displacement of the initial interior lattice, as a fraction of Δx per axis
    /// (uniform in ±jitter/2; deterministic from `seed`).
    #[serde(default)]
    pub jitter: f64,
    /// Seed of the jitter.
    #[serde(default)]
    pub seed: u64,
}

fn d_poisson() -> f64 {
    0.3
}

fn d_rest() -> f64 {
    1e-5
}

fn d_layers() -> usize {
    3
}
fn d_rho0() -> f64 {
    1550.0
}
fn d_kappa() -> f64 {
    1e5
}
fn d_mu() -> f64 {
    0.577
}
fn d_dstar() -> f64 {
    20.0
}
fn d_true() -> bool {
    true
}
fn d_bfac() -> f64 {
    0.97
}
fn d_betamax() -> f64 {
    BETA_MAX_DEFAULT
}
fn d_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}
fn d_cfl() -> f64 {
    0.25
}
fn d_floor() -> f64 {
    DEFAULT_STRAIN_RATE_FLOOR
}

impl SphGranularParams {
    /// Minimal parameters: a box, a block, Δx; everything else default.
    pub fn new(dx: f64, box_hi: [f64; 3], block_hi: [f64; 3]) -> SphGranularParams {
        SphGranularParams {
            dx,
            box_lo: [0.0; 3],
            box_hi,
            block_lo: None,
            block_hi,
            periodic: [false; 3],
            walls: None,
            boundary_layers: d_layers(),
            rho0: d_rho0(),
            kappa: d_kappa(),
            mu_l: d_mu(),
            mu_h: None,
            d_star: d_dstar(),
            dilation: true,
            dilation_strain: None,
            cohesion: 0.0,
            basal_friction: None,
            boundary_rho0_factor: d_bfac(),
            boundary_pressure: BoundaryPressure::Thesis,
            density: DensityModel::Shepard,
            kernel_gradient: KernelGradient::Thesis,
            density_diffusion: 0.0,
            density_diffusion_form: DiffusionForm::Fourtakas,
            surface_pressure: SurfacePressure::Thesis,
            surface_pressure_length: None,
            beta_max: d_betamax(),
            gravity: d_gravity(),
            cfl: d_cfl(),
            strain_rate_floor: d_floor(),
            sub_yield: SubYield::Viscous,
            poisson_ratio: d_poisson(),
            basal_cap: Default::default(),
            artificial_viscosity: 0.0,
            artificial_viscosity_sound: ViscositySound::Jammed,
            artificial_viscosity_switch: ViscositySwitch::None,
            wall_motion: Vec::new(),
            remove_walls: Vec::new(),
            gates: Vec::new(),
            orifice: None,
            tilt: None,
            rest_ke_density: d_rest(),
            jitter: 0.0,
            seed: 0,
        }
    }
}

pub const PARAMS: &[ParamDoc] = &[
    ParamDoc { name: "dx", unit: "m", default: "required", doc: "lattice spacing Δx of the loosest packing; h = 1.2 Δx" },
    ParamDoc { name: "box_lo", unit: "m", default: "[0, 0, 0]", doc: "lower corner of the container" },
    ParamDoc { name: "box_hi", unit: "m", default: "required", doc: "upper corner of the container (a whole number of Δx from box_lo on each axis)" },
    ParamDoc { name: "block_lo", unit: "m", default: "box_lo", doc: "lower corner of the particle block" },
    ParamDoc { name: "block_hi", unit: "m", default: "required", doc: "upper corner of the particle block (inside the box, a whole number of Δx)" },
    ParamDoc { name: "periodic", unit: "", default: "[false, false, false]", doc: "periodic axes [x, y, z] (period = box length, at least 6 Δx: longer than twice the kernel support plus skin)" },
    ParamDoc { name: "walls", unit: "", default: "non-periodic faces except the top", doc: "faces with boundary layers: x_lo, x_hi, y_lo, y_hi, z_lo, z_hi" },
    ParamDoc { name: "boundary_layers", unit: "1", default: "3", doc: "layers of fixed boundary particles behind each wall (≥ 2 for a full kernel support)" },
    ParamDoc { name: "rho0", unit: "kg/m^3", default: "1550", doc: "ρ0, loosest packing density (eq. 5.5)" },
    ParamDoc { name: "kappa", unit: "Pa", default: "1e5", doc: "κ of eq. 5.5; bulk modulus 1.5 κ (ρ/ρ0)^1.5 (eq. 5.6)" },
    ParamDoc { name: "mu_l", unit: "1", default: "0.577", doc: "μ_l, low-rate friction (eq. 5.7)" },
    ParamDoc { name: "mu_h", unit: "1", default: "mu_l", doc: "μ_h, high-rate friction (eq. 5.7)" },
    ParamDoc { name: "d_star", unit: "1/s", default: "20", doc: "D*, strain-rate scale of eq. 5.7 (irrelevant when μ_h = μ_l)" },
    ParamDoc { name: "dilation", unit: "", default: "true", doc: "include β = ½ tr D/‖D‖ clamped to [0, 0.5] (eq. 5.8)" },
    ParamDoc { name: "dilation_strain", unit: "1", default: "none", doc: "ε_β: β from the dilation ratio relaxed over this shear strain along each particle's path, then clamped (ch. 5.3.4's evolution law); none: the instantaneous eq. 5.8" },
    ParamDoc { name: "cohesion", unit: "Pa", default: "0", doc: "cohesion c of eq. 5.3" },
    ParamDoc { name: "basal_friction", unit: "1", default: "bulk law", doc: "μ_b in place of the rate part of eq. 5.7 for interior–boundary pairs" },
    ParamDoc { name: "boundary_rho0_factor", unit: "1", default: "0.97", doc: "boundary particles' ρ0 over ρ0 (ch. 5.3.5, prevents penetration)" },
    ParamDoc { name: "boundary_pressure", unit: "", default: "thesis", doc: "boundary particles' pressure: thesis (summation density with the reduced ρ0, ch. 5.3.5) or extrapolated (from the interior neighbours with gravity, Adami et al. 2012; density from eq. 5.5 inverted)" },
    ParamDoc { name: "density", unit: "", default: "shepard", doc: "interior density: shepard (summation with the Shepard filter, eq. 5.18, the thesis) or continuity (dρ/dt = Σ m_b v_ab·∇W, Monaghan 1994, the thesis's ref. 124: free-surface particles keep their compressed density)" },
    ParamDoc { name: "kernel_gradient", unit: "", default: "thesis", doc: "kernel gradient in eqs. 5.20, 5.21 and continuity: thesis, lattice (divided by its cubic-lattice moment 0.981 at h = 1.2 Δx: Bonet & Lok 1999's correction on the reference lattice) or corrected (Bonet & Lok per particle, L_a = M_a⁻¹ from the current neighbours, in eqs. 5.20's stress term and 5.21; continuity and the artificial viscosity keep the kernel's own)" },
    ParamDoc { name: "density_diffusion", unit: "1", default: "0", doc: "δ of the density diffusion term of the continuity equation, δ h c0 ∇²(ρ − ρ_hydrostatic) (Molteni & Colagrossi 2009; hydrostatic part subtracted as Fourtakas et al. 2019, DualSPHysics's default δ = 0.1): a dilated particle recovers the density its neighbours imply; 0 = off; density: continuity only" },
    ParamDoc { name: "density_diffusion_form", unit: "", default: "fourtakas", doc: "the density diffusion term: fourtakas (Molteni & Colagrossi 2009 less its hydrostatic part, Fourtakas et al. 2019) or antuono (Antuono et al. 2010's δ-SPH: renormalised density gradients subtracted, zero for any linear density field, free surface included)" },
    ParamDoc { name: "surface_pressure", unit: "", default: "thesis", doc: "pressure in the yield stress μp + c of eqs. 5.3/5.4 (not in the momentum equation): thesis (eq. 5.5's p), or layer_weight (max(p, ρ0 |g| Δx/2) for interior particles with a raw kernel sum ≥ 0.45 ρ0: the free-surface layer, which the SPH density leaves at p = 0, carries the friction of its own weight; beyond the thesis)" },
    ParamDoc { name: "surface_pressure_length", unit: "m", default: "dx", doc: "the length ℓ of the layer_weight floor ρ0 |g| ℓ/2: dx (the surface layer's own weight; the floor vanishes under refinement), or a fixed length, which makes the floor part of the model so that a resolution study refines one model" },
    ParamDoc { name: "beta_max", unit: "1", default: "1.5", doc: "β_max of the artificial boundary velocity (eq. 5.24)" },
    ParamDoc { name: "gravity", unit: "m/s^2", default: "[0, 0, -9.81]", doc: "body force b of eq. 5.20" },
    ParamDoc { name: "cfl", unit: "1", default: "0.25", doc: "step factor: Δt = min(cfl h/(c+|v|), cfl (h/|a|)^½, (cfl/2) ρh²‖D‖_reg/(μp+c)) (eq. 5.28, corrected)" },
    ParamDoc { name: "sub_yield", unit: "", default: "viscous", doc: "below yield: viscous (the thesis's regularised eq. 5.3) or elastic (Jaumann-rate deviatoric stress, G from K and poisson_ratio, capped at μp + c)" },
    ParamDoc { name: "poisson_ratio", unit: "1", default: "0.3", doc: "ν of the elastic sub-yield model: G = 3K(1 − 2ν)/(2(1 + ν)), K of eq. 5.6" },
    ParamDoc { name: "basal_cap", unit: "", default: "norm", doc: "how basal_friction caps the elastic sub-yield stress at walls: norm (the deviator's norm at μ_b p + c), traction (the shear traction on the wall plane at μ_b σ_n + c, in the wall pairs) or interface (traction, and the stored stress of the layer on the wall, within Δx of its plane, capped the same way)" },
    ParamDoc { name: "artificial_viscosity", unit: "1", default: "0", doc: "α of the Monaghan (1992) artificial viscosity, pairwise on approaching pairs; 0 = the thesis's model" },
    ParamDoc { name: "artificial_viscosity_sound", unit: "", default: "jammed", doc: "sound speed of each particle in the artificial viscosity: jammed (eq. 5.6 at max(ρ, ρ0): loose particles damped as if jammed) or state (eq. 5.6 at ρ: zero below ρ0, so loose particles close up without viscous resistance)" },
    ParamDoc { name: "artificial_viscosity_switch", unit: "", default: "none", doc: "limiter on the artificial viscosity: none (Monaghan 1992, every approaching pair) balsara (each pair scaled by the mean of its particles' |∇·v| / (|∇·v| + |∇×v| + 1e-4 c/h): on compression, off shear) or balsara_yielding (the same factor where the stress is on the yield surface and ‖D‖ ≥ strain_rate_floor, 1 elsewhere: off the shear of flowing material only)" },
    ParamDoc { name: "wall_motion", unit: "", default: "[]", doc: "list of {face, velocity [m/s], start [s]}: walls moving with a prescribed velocity (a gate lifted at 2 m/s)" },
    ParamDoc { name: "remove_walls", unit: "", default: "[]", doc: "list of {face, time [s]}: walls whose particles vanish at a time (0: at the start)" },
    ParamDoc { name: "gates", unit: "", default: "[]", doc: "list of {face, position [m], remove_time [s], velocity [m/s], start [s]}: internal walls of boundary particles (face x_hi holds material at x < position); vanish at remove_time or move (lifted gate: velocity [0, 0, 2])" },
    ParamDoc { name: "orifice", unit: "", default: "none", doc: "{face, lo [m], hi [m]}: opening in a wall; particles that pass (boundary_layers + 1) Δx behind it are removed" },
    ParamDoc { name: "tilt", unit: "", default: "none", doc: "{time [s], gravity [m/s^2]}: gravity replaced at a time (tilt)" },
    ParamDoc { name: "rest_ke_density", unit: "J/m^3", default: "1e-5", doc: "rest criterion on kinetic energy per volume (port at_rest)" },
    ParamDoc { name: "jitter", unit: "1", default: "0", doc: "initial interior lattice displaced uniformly in ±jitter/2 Δx per axis" },
    ParamDoc { name: "seed", unit: "1", default: "0", doc: "seed of the jitter" },
    ParamDoc { name: "strain_rate_floor", unit: "1/s", default: "1", doc: "D_min: ‖D‖ → max(‖D‖, D_min) in eqs. 5.3, 5.7, 5.8 and the viscous step" },
];

/// A parameter error: the field and the message (mapped to a located `ConfigError` by the build
/// function).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{field}: {msg}")]
pub struct ParamError {
    pub field: &'static str,
    pub msg: String,
}

fn err(field: &'static str, msg: impl Into<String>) -> ParamError {
    ParamError {
        field,
        msg: msg.into(),
    }
}

fn positive(field: &'static str, v: f64, unit: &str) -> Result<(), ParamError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(err(
            field,
            format!("must be a positive number of {unit}; got {v}"),
        ))
    }
}

fn in_range(field: &'static str, v: f64, lo: f64, hi: f64, unit: &str) -> Result<(), ParamError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(err(
            field,
            format!("must lie in [{lo}, {hi}] {unit}; got {v}"),
        ))
    }
}

/// Whole number of spacings in `len`, if it is one (to 1e-6 of a spacing).
pub(crate) fn whole_cells(len: f64, dx: f64) -> Option<usize> {
    let n = (len / dx).round();
    if (1.0..1e7).contains(&n) && (len / dx - n).abs() < 1e-6 {
        Some(n as usize)
    } else {
        None
    }
}

/// Largest number of particles (interior plus boundary) one actor accepts.
pub const MAX_PARTICLES: usize = 20_000_000;

/// The validated geometry derived from the parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    pub box_cells: [usize; 3],
    pub block_lo: [f64; 3],
    pub block_cells: [usize; 3],
    /// `(axis, upper)` of each wall.
    pub walls: Vec<(usize, bool)>,
    /// `(wall, velocity, start)`.
    pub motions: Vec<(usize, [f64; 3], f64)>,
    /// `(wall, time)`.
    pub removals: Vec<(usize, f64)>,
    /// `(wall, lo, hi)`.
    pub orifice: Option<(usize, [f64; 3], [f64; 3])>,
    /// `(axis, upper, plane)` of each gate; gate `g` is wall `walls.len() + g`.
    pub gates: Vec<(usize, bool, f64)>,
}

/// Checks every parameter; returns the geometry.
pub fn validate(p: &SphGranularParams) -> Result<Layout, ParamError> {
    positive("dx", p.dx, "m")?;
    for k in 0..3 {
        if !(p.box_lo[k].is_finite() && p.box_hi[k].is_finite()) {
            return Err(err("box_hi", "box corners must be finite"));
        }
    }
    let mut box_cells = [0usize; 3];
    for k in 0..3 {
        box_cells[k] = whole_cells(p.box_hi[k] - p.box_lo[k], p.dx).ok_or_else(|| {
            err(
                "box_hi",
                format!(
                    "box length on axis {k} is {} m: must be a positive whole number of dx = {} m",
                    p.box_hi[k] - p.box_lo[k],
                    p.dx
                ),
            )
        })?;
        // Minimum image needs the neighbour search radius (kernel support 2h plus the Verlet
        // skin) below half the period: 2 (2.4 + 0.25) dx = 5.3 dx, so at least 6 dx.
        let min_period = 2.0 * (2.0 * crate::kernel::H_OVER_DX + crate::granular::SKIN_OVER_DX);
        if p.periodic[k] && box_cells[k] as f64 <= min_period {
            return Err(err(
                "periodic",
                format!("periodic axis {k} spans {} dx: it must be longer than {min_period:.2} dx (twice the kernel support plus skin); lengthen the box or refine dx", box_cells[k]),
            ));
        }
    }
    let block_lo = p.block_lo.unwrap_or(p.box_lo);
    let mut block_cells = [0usize; 3];
    let tol = 1e-9 * p.dx;
    for k in 0..3 {
        if !(block_lo[k].is_finite() && p.block_hi[k].is_finite()) {
            return Err(err("block_hi", "block corners must be finite"));
        }
        block_cells[k] = whole_cells(p.block_hi[k] - block_lo[k], p.dx).ok_or_else(|| {
            err(
                "block_hi",
                format!(
                    "block length on axis {k} is {} m: must be a positive whole number of dx = {} m",
                    p.block_hi[k] - block_lo[k],
                    p.dx
                ),
            )
        })?;
        if block_lo[k] < p.box_lo[k] - tol || p.block_hi[k] > p.box_hi[k] + tol {
            return Err(err(
                "block_hi",
                format!("the block must lie inside the box on axis {k}"),
            ));
        }
    }
    let walls: Vec<(usize, bool)> = match &p.walls {
        Some(list) => {
            let mut w = Vec::new();
            for s in list {
                let f = parse_face(s).ok_or_else(|| {
                    err(
                        "walls",
                        format!(
                            "unknown face `{s}`; expected x_lo, x_hi, y_lo, y_hi, z_lo or z_hi"
                        ),
                    )
                })?;
                if p.periodic[f.0] {
                    return Err(err("walls", format!("face `{s}` is on a periodic axis")));
                }
                if !w.contains(&f) {
                    w.push(f);
                }
            }
            w
        }
        None => {
            // The "top" face: the side gravity points away from, on its dominant axis.
            let g = p.gravity;
            let ax = (0..3)
                .max_by(|&a, &b| g[a].abs().total_cmp(&g[b].abs()))
                .unwrap_or(2);
            let top = if g[ax] != 0.0 {
                Some((ax, g[ax] < 0.0))
            } else {
                None
            };
            let mut w = Vec::new();
            for k in 0..3 {
                for upper in [false, true] {
                    if !p.periodic[k] && top != Some((k, upper)) {
                        w.push((k, upper));
                    }
                }
            }
            w
        }
    };
    if !walls.is_empty() && !(1..=10).contains(&p.boundary_layers) {
        return Err(err(
            "boundary_layers",
            format!("must lie in [1, 10]; got {}", p.boundary_layers),
        ));
    }
    positive("rho0", p.rho0, "kg/m^3")?;
    positive("kappa", p.kappa, "Pa")?;
    in_range("mu_l", p.mu_l, 0.0, 10.0, "(friction coefficient)")?;
    if let Some(mu_h) = p.mu_h {
        in_range("mu_h", mu_h, 0.0, 10.0, "(friction coefficient)")?;
    }
    positive("d_star", p.d_star, "1/s")?;
    if !(p.cohesion.is_finite() && p.cohesion >= 0.0) {
        return Err(err(
            "cohesion",
            format!(
                "must be zero or a positive number of Pa; got {}",
                p.cohesion
            ),
        ));
    }
    if let Some(mb) = p.basal_friction {
        in_range("basal_friction", mb, 0.0, 10.0, "(friction coefficient)")?;
    }
    in_range(
        "boundary_rho0_factor",
        p.boundary_rho0_factor,
        0.5,
        1.0,
        "(fraction of rho0)",
    )?;
    in_range("beta_max", p.beta_max, 1.0, 10.0, "(eq. 5.24)")?;
    if let Some(e) = p.dilation_strain {
        in_range(
            "dilation_strain",
            e,
            1e-4,
            10.0,
            "(the shear strain β relaxes over)",
        )?;
    }
    in_range(
        "density_diffusion",
        p.density_diffusion,
        0.0,
        1.0,
        "(δ of the density diffusion term; 0.1 is the usual value)",
    )?;
    if p.density_diffusion > 0.0 && p.density != DensityModel::Continuity {
        return Err(err(
            "density_diffusion",
            "acts on the continuity equation only: set `density: continuity` or `density_diffusion: 0`",
        ));
    }
    if !p.gravity.iter().all(|g| g.is_finite()) {
        return Err(err("gravity", "must be finite"));
    }
    in_range("cfl", p.cfl, 1e-6, 1.0, "(step factor)")?;
    positive("strain_rate_floor", p.strain_rate_floor, "1/s")?;
    if let Some(l) = p.surface_pressure_length {
        positive("surface_pressure_length", l, "m")?;
    }
    in_range(
        "poisson_ratio",
        p.poisson_ratio,
        0.0,
        0.49,
        "(G = 3K(1 − 2ν)/(2(1 + ν)) must be positive)",
    )?;
    in_range(
        "artificial_viscosity",
        p.artificial_viscosity,
        0.0,
        10.0,
        "(Monaghan α)",
    )?;
    let n_int: u128 = block_cells.iter().map(|&c| c as u128).product();
    let mut enlarged: u128 = 1;
    for k in 0..3 {
        let extra = walls.iter().filter(|w| w.0 == k).count() * p.boundary_layers;
        enlarged *= (box_cells[k] + extra) as u128;
    }
    let n_b = enlarged - box_cells.iter().map(|&c| c as u128).product::<u128>();
    if n_int + n_b > MAX_PARTICLES as u128 {
        return Err(err(
            "dx",
            format!("{} interior and {} boundary particles exceed the limit of {MAX_PARTICLES}; enlarge dx", n_int, n_b),
        ));
    }
    let wall_index = |field: &'static str, face: &str| -> Result<usize, ParamError> {
        let f = parse_face(face).ok_or_else(|| err(field, format!("unknown face `{face}`")))?;
        walls
            .iter()
            .position(|&w| w == f)
            .ok_or_else(|| err(field, format!("face `{face}` has no wall (see `walls`)")))
    };
    let mut motions = Vec::new();
    for m in &p.wall_motion {
        let w = wall_index("wall_motion", &m.face)?;
        if !(m.velocity.iter().all(|v| v.is_finite()) && m.start.is_finite() && m.start >= 0.0) {
            return Err(err(
                "wall_motion",
                "velocity and start must be finite, start ≥ 0",
            ));
        }
        motions.push((w, m.velocity, m.start));
    }
    let mut removals = Vec::new();
    for r in &p.remove_walls {
        let w = wall_index("remove_walls", &r.face)?;
        if !(r.time.is_finite() && r.time >= 0.0) {
            return Err(err("remove_walls", "time must be finite and ≥ 0"));
        }
        removals.push((w, r.time));
    }
    let orifice = match &p.orifice {
        Some(o) => {
            let w = wall_index("orifice", &o.face)?;
            if !(0..3).all(|k| o.lo[k].is_finite() && o.hi[k].is_finite() && o.lo[k] <= o.hi[k]) {
                return Err(err("orifice", "lo and hi must be finite with lo ≤ hi"));
            }
            Some((w, o.lo, o.hi))
        }
        None => None,
    };
    if let Some(t) = &p.tilt {
        if !(t.time.is_finite() && t.time >= 0.0 && t.gravity.iter().all(|g| g.is_finite())) {
            return Err(err("tilt", "time must be finite and ≥ 0, gravity finite"));
        }
    }
    let mut gates = Vec::new();
    for (g, gate) in p.gates.iter().enumerate() {
        let (axis, upper) = parse_face(&gate.face).ok_or_else(|| {
            err(
                "gates",
                format!(
                    "gate {g}: unknown face `{}`; expected x_lo, x_hi, y_lo, y_hi, z_lo or z_hi",
                    gate.face
                ),
            )
        })?;
        let off = gate.position - p.box_lo[axis];
        let inside = whole_cells(off, p.dx).is_some_and(|c| c < box_cells[axis]);
        if !inside {
            return Err(err(
                "gates",
                format!("gate {g}: position {} m must lie inside the box on axis {axis}, a whole number of dx = {} m from box_lo", gate.position, p.dx),
            ));
        }
        let material_ok = if upper {
            p.block_hi[axis] <= gate.position + tol
        } else {
            block_lo[axis] >= gate.position - tol
        };
        if !material_ok {
            return Err(err(
                "gates",
                format!("gate {g} ({}) at {} m cuts the particle block: the block must lie on its material side", gate.face, gate.position),
            ));
        }
        let idx = walls.len() + g;
        if let Some(t) = gate.remove_time {
            if !(t.is_finite() && t >= 0.0) {
                return Err(err(
                    "gates",
                    format!("gate {g}: remove_time must be finite and ≥ 0"),
                ));
            }
            removals.push((idx, t));
        }
        if let Some(v) = gate.velocity {
            if !(v.iter().all(|c| c.is_finite()) && gate.start.is_finite() && gate.start >= 0.0) {
                return Err(err(
                    "gates",
                    format!("gate {g}: velocity and start must be finite, start ≥ 0"),
                ));
            }
            motions.push((idx, v, gate.start));
        }
        gates.push((axis, upper, gate.position));
    }
    positive("rest_ke_density", p.rest_ke_density, "J/m^3")?;
    in_range("jitter", p.jitter, 0.0, 0.5, "(fraction of dx)")?;
    Ok(Layout {
        box_cells,
        block_lo,
        block_cells,
        walls,
        motions,
        removals,
        orifice,
        gates,
    })
}

#[cfg(test)]
mod scene_files {
    use super::*;
    use grainflow_runtime::config::node::{Node, Value};

    /// The `params` of the first actor of a shipped scene.
    fn scene_params(text: &str, name: &str) -> SphGranularParams {
        let root = Node::parse(text, name).unwrap();
        let Some(Value::Seq(actors)) = root.get("actors").map(|n| &n.value) else {
            panic!("{name}: no actors list")
        };
        actors[0]
            .get("params")
            .unwrap()
            .deserialize("actors[0].params")
            .unwrap()
    }

    /// A misspelt `density` or `kernel_gradient` is one error that names the field and the
    /// accepted values.
    #[test]
    fn bad_density_and_kernel_gradient_name_the_field_and_the_choices() {
        for (field, choices) in [
            ("density", &["shepard", "continuity"][..]),
            ("kernel_gradient", &["thesis", "lattice", "corrected"]),
            ("density_diffusion_form", &["fourtakas", "antuono"]),
        ] {
            let text = format!(
                "dx: 0.01\nbox_hi: [0.08, 0.08, 0.08]\nblock_hi: [0.08, 0.08, 0.04]\n{field}: summed\n"
            );
            let node = Node::parse(&text, "scene.yaml").unwrap();
            let e = node
                .deserialize::<SphGranularParams>("params")
                .expect_err("a bad value must be an error")
                .to_string();
            assert!(e.contains(field), "{e}");
            for c in choices {
                assert!(e.contains(c), "{e}");
            }
        }
    }

    /// `density_diffusion` outside [0, 1], or on the Shepard density, is an error naming the
    /// field and the fix.
    #[test]
    fn bad_density_diffusion_names_the_field_and_the_fix() {
        let mut p = SphGranularParams::new(0.01, [0.08, 0.08, 0.08], [0.08, 0.08, 0.04]);
        p.density_diffusion = 0.1;
        let e = validate(&p).expect_err("shepard").to_string();
        assert!(
            e.contains("density_diffusion") && e.contains("density: continuity"),
            "{e}"
        );
        p.density = DensityModel::Continuity;
        assert!(validate(&p).is_ok());
        for bad in [-0.1, 2.0, f64::NAN] {
            p.density_diffusion = bad;
            let e = validate(&p).expect_err("out of range").to_string();
            assert!(e.contains("density_diffusion"), "{e}");
        }
    }

    #[test]
    fn bad_surface_pressure_length_names_the_field() {
        let mut p = SphGranularParams::new(0.01, [0.08, 0.08, 0.08], [0.08, 0.08, 0.04]);
        for bad in [0.0, -0.01, f64::NAN, f64::INFINITY] {
            p.surface_pressure_length = Some(bad);
            let e = validate(&p).expect_err("a non-positive length").to_string();
            assert!(e.contains("surface_pressure_length"), "{e}");
        }
        p.surface_pressure_length = Some(0.01);
        assert!(validate(&p).is_ok());
    }

    #[test]
    fn shipped_scenes_build_with_the_table_geometry() {
        // Interior particle counts: the block's lattice, (block / Δx) per axis.
        for (name, text, n_expected, theta) in [
            (
                "sph_angle_of_repose",
                include_str!("../../../scenarios/sph_angle_of_repose.yaml"),
                60 * 8 * 50,
                None,
            ),
            (
                "sph_inclined_plane",
                include_str!("../../../scenarios/sph_inclined_plane.yaml"),
                10 * 8 * 15,
                Some(21.0f64),
            ),
            (
                "sph_column_collapse",
                include_str!("../../../scenarios/sph_column_collapse.yaml"),
                9 * 10 * 18,
                None,
            ),
            (
                "sph_column_collapse_glass",
                include_str!("../../../scenarios/sph_column_collapse_glass.yaml"),
                5 * 10 * 20,
                None,
            ),
            (
                "sph_collapse_incline",
                include_str!("../../../scenarios/sph_collapse_incline.yaml"),
                20 * 10 * 14,
                None,
            ),
        ] {
            let p = scene_params(text, name);
            let lay = validate(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
            let n: usize = lay.block_cells.iter().product();
            assert_eq!(n, n_expected, "{name}");
            if name == "sph_collapse_incline" {
                // θ = 10°: gravity 9.81 m/s² rotated, to the 5 digits written.
                let th = 10f64.to_radians();
                assert!((p.gravity[0] - 9.81 * th.sin()).abs() < 1e-4, "{name}");
                assert!((p.gravity[2] + 9.81 * th.cos()).abs() < 1e-4, "{name}");
                assert_eq!(lay.gates.len(), 1, "{name}");
            }
            if let (Some(th), Some(t)) = (theta, &p.tilt) {
                // The tilted gravity is 9.81 m/s² rotated by θ, to the 5 digits written.
                let th = th.to_radians();
                assert!((t.gravity[0] - 9.81 * th.sin()).abs() < 1e-4, "{name}");
                assert!((t.gravity[2] + 9.81 * th.cos()).abs() < 1e-4, "{name}");
            }
        }
    }
}
