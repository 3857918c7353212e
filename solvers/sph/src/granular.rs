//! The `sph_granular` actor: a dilative viscoplastic granular continuum (Hurley 2015 ch. 5)
//! integrated with the velocity-Verlet procedure of Algorithm 1.
//!
//! Particles `0..n_interior` are interior (they move); `n_interior..n` are fixed boundary
//! particles (ch. 5.3.5) whose density, pressure and stress are computed like the interior's.
//!
//! One step (Algorithm 1):
//! 2. `x^{n+1} = x^n + Δt v^{n+1/2}`, `v^{n+1/2} = v^n + ½ Δt a^n` (eqs. 5.25, 5.27);
//! 3. (a) ρ by eqs. (5.17)-(5.18); (b) p by eq. (5.5) (boundary particles with their reduced ρ0);
//!    (c) L by eq. (5.21) from `v^{n+1/2}`, boundary neighbours at the artificial velocity of
//!    eqs. (5.23)-(5.24), `D = L + Lᵀ`; (d) μ by eqs. (5.7)-(5.8); (e) σ by eq. (5.3);
//!    (f) `a^{n+1}` by eq. (5.20); (g) `v^{n+1} = v^{n+1/2} + ½ Δt a^{n+1}` (eq. 5.26).
//!
//! Eq. (5.20) as printed, `a = ρ_a Σ_b (σ_a/ρ_a² + σ_b/ρ_b²) ∇W + b`, lacks the neighbour mass
//! and carries a spurious `ρ_a` (it is eq. 5.16's `∇p` form, not an acceleration); we use the
//! standard symmetric form `a_a = Σ_b m_b (σ_a/ρ_a² + σ_b/ρ_b²) · ∇_a W_ab + b`, which conserves
//! momentum pairwise. For an interior–boundary pair both stresses use `μ_b + β` in place of
//! eq. (5.7)'s rate part when `basal_friction` is set.
//!
//! ## Options beyond the thesis (off by default)
//!
//! - `sub_yield: elastic` ([`crate::sub_yield`]): below the yield stress of eq. (5.4) the
//!   deviatoric stress is elastic (Jaumann rate, `G` from `K` of eq. 5.6 and ν), so piles rest
//!   and the viscous step disappears; the stress factors of the momentum sum are `τ/ρ²` in
//!   place of `(μp + c) D/(‖D‖_reg ρ²)`.
//! - `artificial_viscosity: α`: Monaghan's (1992) `Π_ab` added to `p_a/ρ_a² + p_b/ρ_b²` in
//!   eq. (5.20) for approaching pairs, with the jammed sound speeds and `v^{n+1/2}` (boundary
//!   neighbours at the wall velocity); the sound condition of the step becomes
//!   `cfl h/(c (1 + 0.6 α) + |v|)`. It damps the pairwise (odd-even) motions eq. (5.21) does not
//!   see; see [`crate::validation`] for what it is needed for.
//! - `gates`: internal walls that vanish or move (ch. 5.4.3, 5.4.4).
//! - `density: continuity` ([`crate::density`]): the interior density integrated in step 3(a)
//!   from the continuity equation of Monaghan (1994, the thesis's ref. 124) in place of
//!   eq. (5.18); `kernel_gradient: lattice` ([`crate::density::KernelGradient`]): every kernel
//!   gradient divided by its cubic-lattice moment (0.981).
//! - `surface_pressure: layer_weight` ([`crate::surface_pressure`]): the pressure in the yield
//!   stress of eqs. (5.3)/(5.4) (not in eq. 5.20) floored at `ρ0 |g| Δx/2` for connected
//!   interior particles, so the free-surface layer carries the friction of its own weight.
//!
//! ## Coupling ports
//!
//! - input `force` (optional, `vector_on_particles`, N): an external force `F_a` per interior
//!   particle, one entry per entry of the `particles` field published at the window start, in
//!   its order. It is added to eq. (5.20) as `F_a/m_a` next to gravity and held constant over
//!   the window (zero when the port is unbound or nothing was published); the `a^n` of the
//!   window's first half kick includes it, so a constant force gives `½ F/m t²` exactly. A
//!   particle that leaves through the orifice within the window takes its entry with it. A
//!   wrong length or a non-finite entry is a fatal error naming the port.
//! - outputs `particles` (ids, positions, radii Δx/2, velocities), `mass` (kg) and `volume`
//!   (`m/ρ`, m³) per interior particle, in the same order, for drag couplers.

use crate::boundary::{artificial_beta, artificial_velocity, lattice, Wall};
use crate::density;
use crate::eos::{JammingEos, GAMMA_GRANULAR};
use crate::hurley2015_friction::{shear_coefficient, viscous_step, FrictionLaw};
use crate::kernel::{CubicSpline, Kernel, H_OVER_DX};
use crate::kinematics::{
    add_gradient_term, balsara_factor, inverse, mat_vec, strain_rate, sym_dot, Mat, Sym,
};
use crate::neighbors::{CellList, DomainBox, NeighborList};
use crate::pairs::{PairKernel, PAR_ROWS};
use crate::params::{
    validate, BoundaryPressure, DensityModel, KernelGradient, ParamError, SphGranularParams,
    SubYield, ViscositySound, ViscositySwitch,
};
use crate::sub_yield::{cap, cap_traction, elastic_update, shear_modulus, stress_norm, BasalCap};
use crate::surface_pressure::FrictionPressure;
use grainflow_runtime::{
    actor::{decode_state, encode_state},
    adaptive_substep,
    par::nan_min,
    ActorError, AdvanceReport, Field, FieldData, FieldKind, ParticleSet, PortSpec, Ports, SubSteps,
    Time, Window,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub use crate::stability::CFL_BREACH_FACTOR;

/// Verlet-list skin as a fraction of Δx: lists are rebuilt when a particle has moved half of it.
pub const SKIN_OVER_DX: f64 = 0.25;

const NO_WALL: u16 = u16::MAX;
const IDENTITY: Mat = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
/// `|det M_a|` below which `kernel_gradient: corrected` keeps the kernel's own gradient.
const CORRECTION_DET_MIN: f64 = 0.1;

/// Per-particle fields of the last force evaluation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Kin {
    /// D = L + Lᵀ (1/s)
    pub d: Sym,
    /// ‖D‖ (1/s), unregularised
    pub dnorm: f64,
    /// μ of eq. (5.7) (boundary particles: the basal value)
    pub mu: f64,
    /// β of eq. (5.8)
    pub beta: f64,
    /// The relaxed dilation ratio `r̄` of option `dilation_strain` (its state; the instantaneous
    /// `½ tr D/‖D‖_reg` without it), [`FrictionLaw::state_relaxed`].
    pub dilation_ratio: f64,
}

/// Per-particle stress factors for the momentum sum: `σ/ρ² = −(p/ρ²) I + sd`. Kept small: it is
/// what the momentum sum loads per neighbour.
#[derive(Clone, Copy, Debug, Default)]
struct Coef {
    pr: f64,
    sd: Sym,
}

/// The dynamic state: everything a snapshot holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct State {
    t: Time,
    steps: u64,
    x: Vec<[f64; 3]>,
    v: Vec<[f64; 3]>,
    a: Vec<[f64; 3]>,
    rho: Vec<f64>,
    p: Vec<f64>,
    kin: Vec<Kin>,
    dt_stable: f64,
    /// Interior particles are `0..n_int`, boundary particles `n_int..`.
    n_int: usize,
    /// Particle ids (interior from 0 in lattice order, boundary after them), kept on removal.
    ids: Vec<u64>,
    /// Owning wall of each boundary particle (`NO_WALL` for interior particles).
    wall_of: Vec<u16>,
    /// Depth `d_b` behind its wall of each boundary particle (m).
    depth: Vec<f64>,
    /// Walls (planes move with the normal component of their velocity).
    walls: Vec<Wall>,
    /// Which walls have been removed (`remove_walls`).
    wall_removed: Vec<bool>,
    /// Current gravity (changes at the `tilt` time).
    gravity: [f64; 3],
    /// Interior particles removed because they left the domain (orifice).
    removed: u64,
    /// External force on each interior particle (N) from the `force` input, held constant over
    /// the current window; empty when the input is absent (zero force).
    force: Vec<[f64; 3]>,
    /// Deviatoric stress τ of the elastic sub-yield model (Pa), all zero with `viscous`.
    tau: Vec<Sym>,
    /// The step the last force evaluation advanced τ by (s).
    dt_eval: f64,
}

/// The SPH granular actor.
pub struct SphGranular {
    prm: SphGranularParams,
    n_int: usize,
    dx: f64,
    h: f64,
    kernel: CubicSpline,
    w0: f64,
    eos: JammingEos,
    friction: FrictionLaw,
    m: Vec<f64>,
    rho0: Vec<f64>,
    bx: DomainBox,
    cells: CellList,
    list: NeighborList,
    list_valid: bool,
    x_build: Vec<[f64; 3]>,
    skin: f64,
    pk: PairKernel,
    rho_t: Vec<f64>,
    vh: Vec<[f64; 3]>,
    coef: Vec<Coef>,
    /// `sd` with the basal friction (interior particles facing boundary neighbours).
    sdb: Vec<Sym>,
    /// The Balsara factor of each particle (`artificial_viscosity_switch: balsara`).
    av_switch: Vec<f64>,
    /// `L_a = M_a⁻¹` per particle (`kernel_gradient: corrected`; the identity otherwise).
    lcorr: Vec<Mat>,
    /// `m/ρ` per particle.
    vol: Vec<f64>,
    rebuilds: u64,
    /// Particles whose stress is used (interior and boundary neighbours of interior particles).
    needs_stress: Vec<bool>,
    /// Particles whose filtered density is used.
    needs_density: Vec<bool>,
    /// Particles whose neighbour row the list holds ([`rows_read`]); the others are boundary
    /// particles no step reads, held at their reference density.
    listed: Vec<bool>,
    /// Every particle gets a row (the list before session 17), for the test that the rows
    /// left out change nothing.
    all_rows: bool,
    /// `(wall, velocity, start)` of moving walls.
    motions: Vec<(usize, [f64; 3], f64)>,
    /// `(wall, time)` of vanishing walls.
    removals: Vec<(usize, f64)>,
    /// The wall with the orifice.
    orifice: Option<usize>,
    /// Factor of every kernel gradient ([`crate::density::KernelGradient`]).
    grad_scale: f64,
    /// Reorder the particles every this many steps ([`SphGranular::set_sort_every`]; 0: never).
    sort_every: u64,
    s: State,
}

/// ρ0 of each particle: interior `rho0`, boundary `rho0 · factor` (ch. 5.3.5; factor 1 with
/// `boundary_pressure: extrapolated`).
fn reference_densities(wall_of: &[u16], prm: &SphGranularParams) -> Vec<f64> {
    let (rho0, factor) = match prm.boundary_pressure {
        BoundaryPressure::Thesis => (prm.rho0, prm.boundary_rho0_factor),
        BoundaryPressure::Extrapolated => (prm.rho0, 1.0),
    };
    wall_of
        .iter()
        .map(|&w| if w == NO_WALL { rho0 } else { rho0 * factor })
        .collect()
}

/// The sound speed a particle brings to the artificial viscosity ([`ViscositySound`]).
#[inline]
fn viscosity_sound_speed(eos: &JammingEos, sound: ViscositySound, rho: f64, rho0: f64) -> f64 {
    match sound {
        ViscositySound::Jammed => eos.jammed_sound_speed(rho, rho0),
        ViscositySound::State => eos.sound_speed(rho, rho0),
    }
}

/// The Monaghan (1992) artificial viscosity `Π_ab` for pair separation `r = x_a − x_b` and
/// relative velocity `v = v_a − v_b`: `−α c̄ μ_ab/ρ̄` with `μ_ab = h v·r/(r² + 0.01 h²)` on
/// approaching pairs (`v·r < 0`), zero otherwise. It enters eq. (5.20) next to
/// `p_a/ρ_a² + p_b/ρ_b²`.
#[inline]
fn monaghan_viscosity(alpha: f64, h: f64, r: [f64; 3], v: [f64; 3], c: f64, rho: f64) -> f64 {
    let vr = v[0] * r[0] + v[1] * r[1] + v[2] * r[2];
    if vr >= 0.0 {
        return 0.0;
    }
    let r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    -alpha * c * h * vr / ((r2 + 0.01 * h * h) * rho)
}

/// Keeps the entries of `v` whose flag is set.
fn retain_by<T>(v: &mut Vec<T>, keep: &[bool]) {
    let mut i = 0;
    v.retain(|_| {
        let k = keep.get(i).copied().unwrap_or(true);
        i += 1;
        k
    });
}

/// Which particles need a neighbour row, for the positions `cells` holds: the interior
/// particles `0..n_int` (set 0), the boundary particles within `radius` of one (set 1: their
/// stress can enter an interior particle's momentum, [`SphGranular::mark_active`]), those within
/// `radius` of set 1 (set 2: their filtered density enters set 1's velocity gradient) and those
/// within `radius` of set 2 (set 3: their raw sum ρ̃ enters set 2's Shepard filter, eq. 5.18).
/// With `radius` the list's support plus skin this holds until the next rebuild: two
/// particles each moving less than half the skin close by less than the skin.
///
/// Why (issue 4, session 17): the rows of boundary particles far from the material were most
/// of a scene's work: the collapse down an incline with sidewalls has 2,800 interior particles
/// and 27,000 boundary particles, most of them on walls the material never reaches, and the
/// list, the pair kernels and the marking ran over all of them every step.
///
/// Returns the flags and the list of those rows: each hop's rows are built once (the hops'
/// lists merged, [`NeighborList::merge`]), so a scene whose boundary is all near the material
/// pays little more than the full list: measured on the rocket plume's sand (its substrate
/// under the whole bed), 14.99 s before the change, 17.23 s with a fifth, full build of the
/// chosen rows, 16.41 and 14.87 s in two runs with the merge (within the host's noise).
fn rows_read(cells: &CellList, radius: f64, n_int: usize) -> (Vec<bool>, NeighborList) {
    let n = cells.binned();
    let mut keep: Vec<bool> = (0..n).map(|a| a < n_int).collect();
    let mut fresh = keep.clone();
    let mut hops = Vec::with_capacity(4);
    for hop in 0..4 {
        let list = NeighborList::build_rows(cells, radius, &fresh);
        let mut next = vec![false; n];
        if hop < 3 {
            let found: Vec<u32> = (0..n)
                .into_par_iter()
                .with_min_len(1024)
                .filter(|&a| fresh[a])
                .flat_map_iter(|a| list.row(a).iter().copied())
                .filter(|&b| !keep[b as usize])
                .collect();
            for b in found {
                let b = b as usize;
                keep[b] = true;
                next[b] = true;
            }
        }
        hops.push((std::mem::replace(&mut fresh, next), list));
    }
    let parts: Vec<(&[bool], &NeighborList)> =
        hops.iter().map(|(r, l)| (r.as_slice(), l)).collect();
    let list = NeighborList::merge(&parts);
    (keep, list)
}

impl SphGranular {
    /// Builds the particle lattice, the boundary layers and the initial accelerations.
    pub fn new(prm: SphGranularParams) -> Result<SphGranular, ParamError> {
        let lay = validate(&prm)?;
        let dx = prm.dx;
        let h = H_OVER_DX * dx;
        let kernel = CubicSpline::new(h);
        let mass = prm.rho0 / kernel.lattice_sum(dx);
        let walls: Vec<Wall> = lay
            .walls
            .iter()
            .map(|&(axis, upper)| Wall {
                axis,
                upper,
                plane: if upper {
                    prm.box_hi[axis]
                } else {
                    prm.box_lo[axis]
                },
                velocity: [0.0; 3],
            })
            .collect();
        // Interior block, z-major then y then x (ids in this order).
        let mut x = Vec::new();
        let c = lay.block_cells;
        for k in 0..c[2] {
            for j in 0..c[1] {
                for i in 0..c[0] {
                    x.push([
                        lay.block_lo[0] + (i as f64 + 0.5) * dx,
                        lay.block_lo[1] + (j as f64 + 0.5) * dx,
                        lay.block_lo[2] + (k as f64 + 0.5) * dx,
                    ]);
                }
            }
        }
        if prm.jitter > 0.0 {
            // SplitMix64: deterministic, platform independent.
            let mut state = prm.seed;
            let mut next = || {
                state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
                let mut z = state;
                z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
                z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
                ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
            };
            for p in x.iter_mut() {
                for c in p.iter_mut() {
                    *c += (next() - 0.5) * prm.jitter * dx;
                }
            }
        }
        let n_int = x.len();
        let mut bl = lattice(prm.box_lo, lay.box_cells, dx, prm.boundary_layers, &walls);
        let mut walls = walls;
        for &(axis, upper, plane) in &lay.gates {
            let g = crate::boundary::gate_lattice(
                prm.box_lo,
                lay.box_cells,
                dx,
                prm.boundary_layers,
                axis,
                upper,
                plane,
                walls.len() as u16,
            );
            bl.positions.extend_from_slice(&g.positions);
            bl.wall.extend_from_slice(&g.wall);
            bl.depth.extend_from_slice(&g.depth);
            walls.push(Wall {
                axis,
                upper,
                plane,
                velocity: [0.0; 3],
            });
        }
        if let Some((ow, lo, hi)) = lay.orifice {
            // Leave out the opening's sites of the orifice wall.
            let axis = walls[ow].axis;
            let keep: Vec<bool> = (0..bl.positions.len())
                .map(|i| {
                    let x = bl.positions[i];
                    !(bl.wall[i] as usize == ow
                        && (0..3).all(|k| k == axis || (x[k] >= lo[k] && x[k] <= hi[k])))
                })
                .collect();
            retain_by(&mut bl.positions, &keep);
            retain_by(&mut bl.wall, &keep);
            retain_by(&mut bl.depth, &keep);
        }
        x.extend_from_slice(&bl.positions);
        let n = x.len();
        let mut wall_of = vec![NO_WALL; n_int];
        wall_of.extend_from_slice(&bl.wall);
        let mut depth = vec![0.0; n_int];
        depth.extend_from_slice(&bl.depth);
        let rho0 = reference_densities(&wall_of, &prm);
        // Search domain: the box plus the boundary layers; periodic axes exactly the period.
        let mut lo = prm.box_lo;
        let mut hi = prm.box_hi;
        for w in &walls {
            let ext = (prm.boundary_layers as f64 + 0.5) * dx;
            if w.upper {
                hi[w.axis] += ext;
            } else {
                lo[w.axis] -= ext;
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
        let mu_h = prm.mu_h.unwrap_or(prm.mu_l);
        let friction = FrictionLaw {
            mu_l: prm.mu_l,
            mu_h,
            d_star: prm.d_star,
            dilation: prm.dilation,
            dilation_strain: prm.dilation_strain,
            strain_rate_floor: prm.strain_rate_floor,
        };
        let s = State {
            t: Time::ZERO,
            steps: 0,
            x: x.clone(),
            v: vec![[0.0; 3]; n],
            a: vec![[0.0; 3]; n],
            rho: vec![prm.rho0; n],
            p: vec![0.0; n],
            kin: vec![Kin::default(); n],
            dt_stable: 0.0,
            n_int,
            ids: (0..n as u64).collect(),
            wall_of,
            depth,
            wall_removed: vec![false; walls.len()],
            walls,
            gravity: prm.gravity,
            removed: 0,
            force: Vec::new(),
            tau: vec![[0.0; 6]; n],
            dt_eval: 0.0,
        };
        let mut me = SphGranular {
            n_int,
            dx,
            h,
            kernel,
            w0: kernel.w(0.0),
            eos: JammingEos {
                kappa: prm.kappa,
                gamma: GAMMA_GRANULAR,
            },
            friction,
            m: vec![mass; n],
            rho0,
            bx,
            cells,
            list: NeighborList::default(),
            list_valid: false,
            x_build: Vec::new(),
            skin,
            pk: PairKernel::default(),
            rho_t: vec![0.0; n],
            vh: vec![[0.0; 3]; n],
            coef: vec![Coef::default(); n],
            sdb: vec![[0.0; 6]; n],
            av_switch: vec![0.0; n],
            lcorr: vec![IDENTITY; n],
            vol: vec![0.0; n],
            rebuilds: 0,
            needs_stress: Vec::new(),
            needs_density: Vec::new(),
            listed: Vec::new(),
            all_rows: false,
            motions: lay.motions.clone(),
            removals: lay.removals.clone(),
            orifice: lay.orifice.map(|o| o.0),
            grad_scale: prm.kernel_gradient.scale(&kernel, dx),
            sort_every: 0,
            prm,
            s,
        };
        me.vh.copy_from_slice(&me.s.v);
        me.refresh_neighbors();
        me.evaluate();
        me.s.dt_stable = me.compute_stable_dt();
        if !me.s.dt_stable.is_finite() {
            return Err(ParamError {
                field: "dx",
                msg: "the initial state has no finite stable step (check kappa, rho0, gravity)"
                    .into(),
            });
        }
        Ok(me)
    }

    pub fn params(&self) -> &SphGranularParams {
        &self.prm
    }
    pub fn n_interior(&self) -> usize {
        self.n_int
    }
    pub fn n_total(&self) -> usize {
        self.s.x.len()
    }
    pub fn mass(&self) -> f64 {
        self.m[0]
    }
    pub fn time(&self) -> Time {
        self.s.t
    }
    pub fn steps(&self) -> u64 {
        self.s.steps
    }
    pub fn rebuilds(&self) -> u64 {
        self.rebuilds
    }
    /// The stable id of each particle, in the current array order (interior ids `0..` in
    /// lattice order, boundary ids after them; they do not change when particles are sorted or
    /// removed).
    pub fn ids(&self) -> &[u64] {
        &self.s.ids
    }
    pub fn positions(&self) -> &[[f64; 3]] {
        &self.s.x
    }
    pub fn velocities(&self) -> &[[f64; 3]] {
        &self.s.v
    }
    pub fn pressures(&self) -> &[f64] {
        &self.s.p
    }
    pub fn densities(&self) -> &[f64] {
        &self.s.rho
    }
    /// The raw kernel sum of eq. (5.17) per particle (kg/m³) at the last evaluation, before
    /// the Shepard filter: the density the particles' arrangement gives.
    pub fn kernel_sums(&self) -> &[f64] {
        &self.rho_t
    }
    /// Accelerations of step 3(f) (interior rows; boundary rows are zero).
    #[doc(hidden)]
    pub fn accelerations(&self) -> &[[f64; 3]] {
        &self.s.a
    }
    pub fn kinematics(&self) -> &[Kin] {
        &self.s.kin
    }
    /// Deviatoric stress τ per particle of the elastic sub-yield model (Pa; zero with
    /// `viscous`, whose stress is `(μp + c) D/‖D‖_reg`).
    pub fn deviatoric_stress(&self) -> &[Sym] {
        &self.s.tau
    }
    pub fn walls(&self) -> &[Wall] {
        &self.s.walls
    }
    /// The kernel gradient's first moment at particle `a`, `M_kj = Σ_b V_b (x_b − x_a)_k
    /// ∂_j W_ab` over its current neighbour list, times the `kernel_gradient` scale: the
    /// identity where eq. (5.21) is exact for a linear field. A diagnostic of the arrangement
    /// (symmetric for a radial kernel; off-diagonal terms where the arrangement is sheared).
    pub fn gradient_moment(&self, a: usize) -> Mat {
        let mut mm = [[0.0; 3]; 3];
        for (b, fab) in self.pk.row(&self.list, a) {
            // ∇_a W_ab = (x_a − x_b) F_ab, so (x_b − x_a) = −∇_a W_ab / F_ab
            let g = PairKernel::grad_of(fab, &self.s.x[a], &self.s.x[b], &self.bx);
            add_gradient_term(&mut mm, -self.vol[b] * self.grad_scale / fab, g, g);
        }
        mm
    }
    pub fn is_boundary(&self, i: usize) -> bool {
        i >= self.n_int
    }
    /// Mean number of neighbours within the support 2h, per particle with a neighbour row
    /// ([`rows_read`]: the boundary particles without one are not counted).
    pub fn mean_neighbors(&self) -> f64 {
        let inside = self.pk.w.iter().filter(|&&w| w != 0.0).count();
        let rows = match self.listed.iter().filter(|&&l| l).count() {
            0 => self.n_total(),
            k => k,
        };
        inside as f64 / rows.max(1) as f64
    }

    /// Sets the external force on the interior particles (N, one entry per interior particle in
    /// the order of the `particles` port; `None` for zero), applied in eq. (5.20) as `F_a/m_a`
    /// next to gravity and held until the next call (the `force` input port sets it at every
    /// window start). The acceleration `a^n` that the next half kick uses is updated by the
    /// change, so the force acts over exactly the steps after the call (as with `tilt`).
    pub fn set_external_force(&mut self, force: Option<&[[f64; 3]]>) -> Result<(), ActorError> {
        let n = self.n_int;
        if let Some(f) = force {
            if f.len() != n {
                return Err(ActorError::Fatal(format!(
                    "sph_granular input `force`: {} entries, but there are {n} interior particles (one force per entry of the `particles` field, in its order)",
                    f.len()
                )));
            }
            if let Some(i) = f.iter().position(|v| !v.iter().all(|c| c.is_finite())) {
                return Err(ActorError::Fatal(format!(
                    "sph_granular input `force`: entry {i} (particle id {}) is not finite: {:?}",
                    self.s.ids[i], f[i]
                )));
            }
        }
        let inv_m = 1.0 / self.mass();
        let old = std::mem::take(&mut self.s.force);
        let new = force.map(|f| f.to_vec()).unwrap_or_default();
        for i in 0..n {
            let fo = old.get(i).copied().unwrap_or([0.0; 3]);
            let fnew = new.get(i).copied().unwrap_or([0.0; 3]);
            for k in 0..3 {
                self.s.a[i][k] += (fnew[k] - fo[k]) * inv_m;
            }
        }
        self.s.force = new;
        Ok(())
    }

    /// Mean velocity of the interior particles (m/s); zero when none is left.
    pub fn bulk_velocity(&self) -> [f64; 3] {
        let n = self.n_int;
        let v = &self.s.v;
        [0, 1, 2].map(|k| grainflow_runtime::par::sum(n, |i| v[i][k]) / n.max(1) as f64)
    }

    /// Kinetic energy of the interior particles (J), deterministic reduction.
    pub fn kinetic_energy(&self) -> f64 {
        let (v, m) = (&self.s.v, &self.m);
        grainflow_runtime::par::sum(self.n_int, |i| {
            0.5 * m[i] * (v[i][0] * v[i][0] + v[i][1] * v[i][1] + v[i][2] * v[i][2])
        })
    }

    /// The stable step of the current state (eq. 5.28 with its viscous condition corrected).
    pub fn stable_dt(&self) -> f64 {
        self.s.dt_stable
    }

    fn refresh_neighbors(&mut self) {
        let _s = tracing::trace_span!("sph_neighbors").entered();
        self.cells.bin(&self.s.x);
        let radius = self.kernel.support() + self.skin;
        (self.listed, self.list) = if self.all_rows {
            (
                vec![true; self.s.x.len()],
                NeighborList::build(&self.cells, radius),
            )
        } else {
            rows_read(&self.cells, radius, self.n_int)
        };
        self.x_build.clear();
        self.x_build.extend_from_slice(&self.s.x);
        self.list_valid = true;
        self.rebuilds += 1;
    }

    /// Reorders the particles for memory locality every `steps` steps (0, the default: never),
    /// at the start of the step's neighbour refresh; see [`SphGranular::sort_particles`]. The
    /// trigger is the step count, which snapshots hold, so a restored run sorts at the same
    /// steps and replays bit for bit.
    pub fn set_sort_every(&mut self, steps: u64) {
        self.sort_every = steps;
    }

    /// Sorts the interior particles `0..n_int` and, separately, the boundary particles cell by
    /// cell in the neighbour grid's order ([`CellList::cell_order`]), permuting every
    /// per-particle array consistently (state, τ, external force, wall ids and depths, ids,
    /// reference densities), then rebuilds the list. The split between interior and boundary
    /// is kept. Array indices change; `ids` (the `particles` port) keep each particle's
    /// identity, and every per-particle port is published in the same (current) order.
    /// Results change at round-off only: the sums of eqs. (5.17)-(5.21) run over the rows in
    /// index order, which the permutation changes.
    pub fn sort_particles(&mut self) {
        let _s = tracing::trace_span!("sph_sort").entered();
        let (n, n_int) = (self.n_total(), self.n_int);
        let mut order = self.cells.cell_order(&self.s.x, 0..n_int);
        let boundary = self.cells.cell_order(&self.s.x, n_int..n);
        order.extend(boundary.iter().map(|&k| k + n_int as u32));
        self.permute(&order);
        self.refresh_neighbors();
        // Outside a step the per-pair kernel values must follow the new list (as in `restore`);
        // inside one, the evaluation that follows recomputes them.
        self.pk
            .compute(&self.list, &self.s.x, &self.bx, &self.kernel);
    }

    /// Scrambles the interior particles' order (a SplitMix64 shuffle of `0..n_int`) and
    /// rebuilds the list: the memory order of a thoroughly mixed flow, to measure what
    /// [`SphGranular::sort_particles`] recovers (`step_ab`). Results change at round-off only.
    #[doc(hidden)]
    pub fn scramble_particles(&mut self, seed: u64) {
        let (n, n_int) = (self.n_total(), self.n_int);
        let mut order: Vec<u32> = (0..n as u32).collect();
        let mut state = seed;
        for i in (1..n_int).rev() {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            order.swap(i, ((z ^ (z >> 31)) % (i as u64 + 1)) as usize);
        }
        self.permute(&order);
        self.refresh_neighbors();
        self.pk
            .compute(&self.list, &self.s.x, &self.bx, &self.kernel);
    }

    /// Applies `order` (new index `k` holds old particle `order[k]`) to every per-particle
    /// array. Caches recomputed by each evaluation (`rho_t`, `coef`, `sdb`, `vol`) are permuted
    /// too, so that the state between steps stays consistent.
    fn permute(&mut self, order: &[u32]) {
        fn apply<T: Copy + Send + Sync>(v: &mut Vec<T>, order: &[u32]) {
            if v.len() == order.len() {
                let old = std::mem::take(v);
                *v = order.par_iter().map(|&o| old[o as usize]).collect();
            }
        }
        let s = &mut self.s;
        apply(&mut s.x, order);
        apply(&mut s.v, order);
        apply(&mut s.a, order);
        apply(&mut s.rho, order);
        apply(&mut s.p, order);
        apply(&mut s.kin, order);
        apply(&mut s.ids, order);
        apply(&mut s.wall_of, order);
        apply(&mut s.depth, order);
        apply(&mut s.tau, order);
        apply(&mut s.force, &order[..s.n_int]);
        apply(&mut self.m, order);
        apply(&mut self.rho0, order);
        apply(&mut self.vh, order);
        apply(&mut self.rho_t, order);
        apply(&mut self.coef, order);
        apply(&mut self.sdb, order);
        apply(&mut self.vol, order);
        apply(&mut self.needs_stress, order);
        apply(&mut self.needs_density, order);
    }

    /// Rebuilds the list when some particle has moved more than half the skin since the last
    /// build (then no pair inside the support can be missing).
    fn maybe_refresh(&mut self) {
        if self.sort_every > 0 && self.s.steps > 0 && self.s.steps % self.sort_every == 0 {
            self.sort_particles();
            return;
        }
        // All particles: boundary particles of moving walls move too.
        let keep = self.list_valid
            && !crate::stability::skin_exceeded(&self.bx, &self.s.x, &self.x_build, self.skin);
        if !keep {
            self.refresh_neighbors();
        }
    }

    /// Steps 3(a)-(f) of Algorithm 1 at the current positions with the velocity field `vh`,
    /// then the stable step.
    fn evaluate(&mut self) {
        let _s = tracing::trace_span!("sph_evaluate").entered();
        // (a) density, eqs. (5.17)-(5.18); the pair kernel values in the same pass
        self.pk.compute_with_density(
            &self.list,
            &self.s.x,
            &self.bx,
            &self.kernel,
            &self.m,
            self.w0,
            &mut self.rho_t,
        );
        // a boundary particle without a row: at rest at its reference density (pressure 0)
        for (a, _) in self.listed.iter().enumerate().filter(|(_, &l)| !l) {
            self.rho_t[a] = self.rho0[a];
        }
        self.mark_active();
        if self.prm.density == DensityModel::Continuity {
            let diffusion = (self.prm.density_diffusion > 0.0).then(|| density::Diffusion {
                form: self.prm.density_diffusion_form,
                delta: self.prm.density_diffusion,
                h: self.h,
                c0: self.eos.jammed_sound_speed(self.prm.rho0, self.prm.rho0),
                rho0: self.prm.rho0,
                gravity: self.s.gravity,
            });
            density::continuity_update(
                &self.list,
                &self.pk,
                &self.s.x,
                &self.bx,
                &self.vh,
                &self.m,
                &self.rho_t,
                self.w0,
                Some(&self.needs_density),
                self.grad_scale,
                self.s.dt_eval,
                self.n_int,
                diffusion.as_ref(),
                &mut self.s.rho,
            );
        } else {
            density::shepard(
                &self.list,
                &self.pk,
                &self.m,
                &self.rho_t,
                self.w0,
                Some(&self.needs_density),
                &mut self.s.rho,
            );
        }
        // (b) pressure, eq. (5.5)
        let eos = self.eos;
        self.s
            .p
            .par_iter_mut()
            .zip(self.s.rho.par_iter().zip(self.rho0.par_iter()))
            .with_min_len(4096)
            .for_each(|(p, (&r, &r0))| *p = eos.pressure(r, r0));
        if self.prm.boundary_pressure == BoundaryPressure::Extrapolated {
            crate::boundary::extrapolate_pressure(
                &self.list,
                &self.pk,
                &self.s.x,
                &self.bx,
                self.n_int,
                self.s.gravity,
                &self.needs_stress,
                &eos,
                self.prm.rho0,
                &mut self.s.p,
                &mut self.s.rho,
            );
        }
        self.vol
            .par_iter_mut()
            .zip(self.m.par_iter().zip(self.s.rho.par_iter()))
            .with_min_len(4096)
            .for_each(|(v, (m, r))| *v = m / r);
        // (c)-(e) velocity gradient, strain rate, friction, stress factors
        {
            let n_int = self.n_int;
            let (list, pk) = (&self.list, &self.pk);
            let (x, vh, vol, rho, p) = (&self.s.x, &self.vh, &self.vol, &self.s.rho, &self.s.p);
            let (walls, wall_of, depth) = (&self.s.walls, &self.s.wall_of, &self.s.depth);
            let (fp, rho_t) = (self.friction_pressure(), &self.rho_t);
            let beta_max = self.prm.beta_max;
            let grad_scale = self.grad_scale;
            let corrected = self.prm.kernel_gradient == KernelGradient::Corrected;
            let friction = self.friction;
            let cohesion = self.prm.cohesion;
            let basal = self.prm.basal_friction;
            let needs_stress = &self.needs_stress;
            let bx = self.bx;
            let traction = self.prm.basal_cap != BasalCap::Norm;
            // no basal_friction: the walls take the bulk law and need no cap of their own
            let interface =
                self.prm.basal_cap == BasalCap::Interface && self.prm.basal_friction.is_some();
            // the interface layer: interior particles within Δx of a wall's plane
            let dx_int = self.prm.dx;
            let (elastic, nu, dt, eos, rho0) = (
                self.prm.sub_yield == SubYield::Elastic,
                self.prm.poisson_ratio,
                self.s.dt_eval,
                self.eos,
                &self.rho0,
            );
            // the Balsara factor's floor `1e-4 c/h` (Balsara 1995's constant)
            let switch = (self.prm.artificial_viscosity > 0.0
                && self.prm.artificial_viscosity_switch != ViscositySwitch::None)
                .then_some((self.prm.artificial_viscosity_sound, 1e-4 / self.h));
            // `balsara_yielding`: the factor only where the stress is on the yield surface and
            // the material flows, ‖D‖ ≥ D_min (`strain_rate_floor`)
            let at_yield_only =
                self.prm.artificial_viscosity_switch == ViscositySwitch::BalsaraYielding;
            let d_min = self.prm.strain_rate_floor;
            self.s
                .kin
                .par_iter_mut()
                .zip(
                    self.coef
                        .par_iter_mut()
                        .zip(self.sdb.par_iter_mut().zip(self.s.tau.par_iter_mut())),
                )
                .zip(self.av_switch.par_iter_mut().zip(self.lcorr.par_iter_mut()))
                .enumerate()
                .with_min_len(256)
                .with_max_len(PAR_ROWS)
                .for_each(|(a, ((kin, (coef, (sdb_a, tau_a))), (sw_a, lc_a)))| {
                    let interior = a < n_int;
                    if !interior && !needs_stress[a] {
                        // Not a neighbour of any interior particle: its stress is never used.
                        *sw_a = 0.0;
                        *lc_a = IDENTITY;
                        *kin = Kin::default();
                        *coef = Coef {
                            pr: 0.0,
                            sd: [0.0; 6],
                        };
                        *sdb_a = [0.0; 6];
                        *tau_a = [0.0; 6];
                        return;
                    }
                    let va = vh[a];
                    let mut l = [[0.0; 3]; 3];
                    // `kernel_gradient: corrected`: M_a = Σ_b V_b (x_b − x_a) ⊗ ∇_a W_ab
                    let mut mm = [[0.0; 3]; 3];
                    let mut wall_axes = 0u8;
                    for (b, fab) in pk.row(list, a) {
                        let vol = vol[b];
                        let vb = if interior && b >= n_int {
                            let w = &walls[wall_of[b] as usize];
                            let d = w.inward_distance(&x[a]);
                            if d < dx_int {
                                wall_axes |= 1 << w.axis;
                            }
                            let beta = artificial_beta(d, depth[b], beta_max);
                            artificial_velocity(va, w.velocity, beta)
                        } else {
                            vh[b]
                        };
                        let gw = PairKernel::grad_of(fab, &x[a], &x[b], &bx);
                        add_gradient_term(
                            &mut l,
                            vol,
                            [vb[0] - va[0], vb[1] - va[1], vb[2] - va[2]],
                            gw,
                        );
                        if corrected {
                            // (x_b − x_a) = −∇_a W_ab / F_ab
                            add_gradient_term(&mut mm, -vol / fab, gw, gw);
                        }
                    }
                    if corrected {
                        // L_a = M_a⁻¹; eq. (5.21) corrected: l M_a⁻¹ (l = G M_a for a linear
                        // field of gradient G)
                        *lc_a = inverse(&mm, CORRECTION_DET_MIN).unwrap_or(IDENTITY);
                        let raw = l;
                        for (i, row) in l.iter_mut().enumerate() {
                            for (j, c) in row.iter_mut().enumerate() {
                                *c = (0..3).map(|k| raw[i][k] * lc_a[k][j]).sum();
                            }
                        }
                    }
                    l.iter_mut().flatten().for_each(|c| *c *= grad_scale);
                    let balsara = switch.map(|(sound, per_h)| {
                        let c = viscosity_sound_speed(&eos, sound, rho[a], rho0[a]);
                        balsara_factor(&l, per_h * c)
                    });
                    // whether the stress is on the yield surface (the viscous model: always)
                    let mut yielding = true;
                    let d = strain_rate(&l);
                    let (fs, dilation_ratio) =
                        friction.state_relaxed(&d, Some((kin.dilation_ratio, dt)));
                    let mu_bulk = fs.mu_rate + fs.beta;
                    let mu_basal = basal.map_or(mu_bulk, |mb| mb + fs.beta);
                    let inv_r2 = 1.0 / (rho[a] * rho[a]);
                    // The pressure in the yield stress (`surface_pressure`); p itself below.
                    let pf = if interior {
                        fp.of(p[a], rho_t[a])
                    } else {
                        p[a]
                    };
                    let (sd_bulk, sdb) = if elastic {
                        // See `crate::sub_yield`: τ advanced over the step, returned to the
                        // eq. (5.4) yield surface.
                        let g = shear_modulus(eos.bulk_modulus(rho[a].max(rho0[a]), rho0[a]), nu);
                        let trial = elastic_update(tau_a, &l, g, dt);
                        let limit = mu_bulk * pf + cohesion;
                        if at_yield_only && balsara.is_some() {
                            yielding = stress_norm(&trial) >= limit;
                        }
                        let mut t = cap(&trial, limit);
                        if interface && interior {
                            for k in (0..3).filter(|k| wall_axes & (1 << k) != 0) {
                                t = cap_traction(&t, k, mu_basal, pf, cohesion);
                            }
                        }
                        *tau_a = t;
                        let tb = if !traction {
                            cap(&t, mu_basal * pf + cohesion)
                        } else if interior {
                            // capped per wall in (f), where each pair's wall is known
                            t
                        } else {
                            let k = walls[wall_of[a] as usize].axis;
                            cap_traction(&t, k, mu_basal, pf, cohesion)
                        };
                        (t.map(|v| v * inv_r2), tb.map(|v| v * inv_r2))
                    } else {
                        let s_bulk =
                            shear_coefficient(mu_bulk, pf, cohesion, fs.dnorm_reg) * inv_r2;
                        let s_basal =
                            shear_coefficient(mu_basal, pf, cohesion, fs.dnorm_reg) * inv_r2;
                        (d.map(|v| v * s_bulk), d.map(|v| v * s_basal))
                    };
                    if let Some(f) = balsara {
                        let flowing = yielding && fs.dnorm >= d_min;
                        *sw_a = if flowing || !at_yield_only { f } else { 1.0 };
                    }
                    *coef = Coef {
                        pr: p[a] * inv_r2,
                        sd: if interior { sd_bulk } else { sdb },
                    };
                    *sdb_a = sdb;
                    *kin = Kin {
                        d,
                        dnorm: fs.dnorm,
                        mu: if interior { mu_bulk } else { mu_basal },
                        beta: fs.beta,
                        dilation_ratio,
                    };
                });
        }
        // (f) acceleration, eq. (5.20) in its standard symmetric form
        {
            let n_int = self.n_int;
            let (list, pk, m, coef, sdb) = (&self.list, &self.pk, &self.m, &self.coef, &self.sdb);
            let (x, bx, vh, rho, rho0) = (&self.s.x, self.bx, &self.vh, &self.s.rho, &self.rho0);
            let (alpha, eos, h) = (self.prm.artificial_viscosity, self.eos, self.h);
            let av_sound = self.prm.artificial_viscosity_sound;
            let switch = (self.prm.artificial_viscosity_switch != ViscositySwitch::None)
                .then_some(&self.av_switch);
            let (g, grad_scale) = (self.s.gravity, self.grad_scale);
            let lcorr =
                (self.prm.kernel_gradient == KernelGradient::Corrected).then_some(&self.lcorr);
            let (force, inv_m) = (&self.s.force, 1.0 / self.m.first().copied().unwrap_or(1.0));
            // `basal_cap: traction | interface` (elastic sub-yield): each wall pair's stress is
            // the particle's, its shear traction on that wall capped (`sdb` holds it uncapped)
            let traction =
                self.prm.basal_cap != BasalCap::Norm && self.prm.sub_yield == SubYield::Elastic;
            let (walls, wall_of, kin, p) = (&self.s.walls, &self.s.wall_of, &self.s.kin, &self.s.p);
            let (fp, rho_t, basal) = (
                self.friction_pressure(),
                &self.rho_t,
                self.prm.basal_friction,
            );
            let cohesion = self.prm.cohesion;
            self.s.a[..n_int]
                .par_iter_mut()
                .enumerate()
                .with_min_len(256)
                .with_max_len(PAR_ROWS)
                .for_each(|(a, acc)| {
                    let ca = &coef[a];
                    let blim = traction.then(|| {
                        let inv_r2 = 1.0 / (rho[a] * rho[a]);
                        let mu = basal.map_or(kin[a].mu, |mb| mb + kin[a].beta);
                        (mu, fp.of(p[a], rho_t[a]) * inv_r2, cohesion * inv_r2)
                    });
                    let mut capped: Sym;
                    let c_of = |i: usize| viscosity_sound_speed(&eos, av_sound, rho[i], rho0[i]);
                    let c_a = if alpha > 0.0 { c_of(a) } else { 0.0 };
                    let mut f = [0.0; 3];
                    for (b, fab) in pk.row(list, a) {
                        let cb = &coef[b];
                        let sa = match (b >= n_int, blim) {
                            (true, Some((mu, pf, c))) => {
                                let k = walls[wall_of[b] as usize].axis;
                                capped = cap_traction(&sdb[a], k, mu, pf, c);
                                &capped
                            }
                            (true, None) => &sdb[a],
                            _ => &ca.sd,
                        };
                        let gw = PairKernel::grad_of(fab, &x[a], &x[b], &bx);
                        let (t, mut pp) = match lcorr {
                            // Σ_b m_b (σ_a/ρ_a² L_a + σ_b/ρ_b² L_b) ∇_a W_ab, the pressure
                            // parts folded into `t`
                            Some(lc) => {
                                let (ga, gb) = (mat_vec(&lc[a], gw), mat_vec(&lc[b], gw));
                                let (ta, tb) = (sym_dot(sa, ga), sym_dot(&cb.sd, gb));
                                (
                                    [0, 1, 2]
                                        .map(|k| ta[k] + tb[k] - ca.pr * ga[k] - cb.pr * gb[k]),
                                    0.0,
                                )
                            }
                            None => {
                                let s: Sym = [
                                    sa[0] + cb.sd[0],
                                    sa[1] + cb.sd[1],
                                    sa[2] + cb.sd[2],
                                    sa[3] + cb.sd[3],
                                    sa[4] + cb.sd[4],
                                    sa[5] + cb.sd[5],
                                ];
                                (sym_dot(&s, gw), ca.pr + cb.pr)
                            }
                        };
                        if alpha > 0.0 {
                            let alpha = match switch {
                                Some(sw) => alpha * 0.5 * (sw[a] + sw[b]),
                                None => alpha,
                            };
                            pp += monaghan_viscosity(
                                alpha,
                                h,
                                bx.separation(&x[a], &x[b]),
                                [
                                    vh[a][0] - vh[b][0],
                                    vh[a][1] - vh[b][1],
                                    vh[a][2] - vh[b][2],
                                ],
                                0.5 * (c_a + c_of(b)),
                                0.5 * (rho[a] + rho[b]),
                            );
                        }
                        let mb = m[b];
                        f[0] += mb * (t[0] - pp * gw[0]);
                        f[1] += mb * (t[1] - pp * gw[1]);
                        f[2] += mb * (t[2] - pp * gw[2]);
                    }
                    let fe = force.get(a).copied().unwrap_or([0.0; 3]);
                    *acc = [
                        grad_scale * f[0] + g[0] + fe[0] * inv_m,
                        grad_scale * f[1] + g[1] + fe[1] * inv_m,
                        grad_scale * f[2] + g[2] + fe[2] * inv_m,
                    ];
                });
        }
    }

    /// Marks the boundary particles whose stress enters an interior particle's momentum sum
    /// (a neighbour within 2h of an interior particle) and those whose filtered density enters
    /// theirs or an interior particle's velocity gradient (neighbours of those, too). The others,
    /// deep in a wall or on walls far from the material, need only ρ̃; skipping them is exact.
    fn mark_active(&mut self) {
        let n = self.n_total();
        let n_int = self.n_int;
        let (list, pk) = (&self.list, &self.pk);
        self.needs_stress.resize(n, false);
        self.needs_stress
            .par_iter_mut()
            .enumerate()
            .with_min_len(1024)
            .with_max_len(PAR_ROWS)
            .for_each(|(a, f)| {
                *f = a < n_int
                    || list
                        .range(a)
                        .any(|e| pk.w[e] != 0.0 && (list.indices[e] as usize) < n_int);
            });
        let stress = &self.needs_stress;
        self.needs_density.resize(n, false);
        self.needs_density
            .par_iter_mut()
            .enumerate()
            .with_min_len(1024)
            .with_max_len(PAR_ROWS)
            .for_each(|(a, f)| {
                *f = stress[a]
                    || list
                        .range(a)
                        .any(|e| pk.w[e] != 0.0 && stress[list.indices[e] as usize]);
            });
    }

    /// Eq. (5.28), per particle, minimum over particles; NaN if any state value is not finite.
    ///
    /// - sound: `cfl · h/(c_a + |v_a|)`, `c_a` the jammed sound speed (eq. 5.6); `|v_a|` added to
    ///   the thesis's `h/c_a` so that fast ballistic particles are also bounded;
    /// - force: `cfl · (h/|a_a|)^½` (the printed `h/|f_a|` is not a time; this is the standard
    ///   form of the references it cites);
    /// - viscous: `(cfl/2) · ρ_a h² ‖D‖_reg/(μ_a p_a + c)` (`0.125 · cfl/0.25`` (see [`crate::hurley2015_friction`]);
    ///   with the default cfl = 0.25 the three factors are the thesis's 0.25, 0.25, 0.125.
    ///
    /// With `sub_yield: elastic` there is no viscous condition and `c_a` is the P-wave speed
    /// `c (1 + 4G/(3K))^½`; with artificial viscosity `c_a` is multiplied by `1 + 0.6 α`
    /// (Monaghan's condition with its β term left out: no quadratic viscosity here).
    fn compute_stable_dt(&self) -> f64 {
        let cfl = self.prm.cfl;
        let h = self.h;
        let n_int = self.n_int;
        let (x, v, a, rho, p, kin, rho0) = (
            &self.s.x,
            &self.s.v,
            &self.s.a,
            &self.s.rho,
            &self.s.p,
            &self.s.kin,
            &self.rho0,
        );
        let (eos, friction, cohesion) = (self.eos, self.friction, self.prm.cohesion);
        let (fp, rho_t) = (self.friction_pressure(), &self.rho_t);
        let (needs_stress, needs_density) = (&self.needs_stress, &self.needs_density);
        let elastic = self.prm.sub_yield == SubYield::Elastic;
        // Elastic: the P-wave speed (K + 4G/3)^½/ρ^½ = c (1 + 4G/(3K))^½; artificial viscosity:
        // Monaghan's c (1 + 0.6 α).
        let c_factor = if elastic {
            (1.0 + 4.0 * shear_modulus(1.0, self.prm.poisson_ratio) / 3.0).sqrt()
        } else {
            1.0
        } * (1.0 + 0.6 * self.prm.artificial_viscosity);
        // Density diffusion (`density_diffusion`, an explicit diffusion of coefficient
        // δ h c0): the viscous-type bound 0.125 h²/(δ h c0) (as Monaghan's for viscosity); it binds
        // only above δ = 0.5 with cfl = 0.25.
        let dt_diffusion = if self.prm.density_diffusion > 0.0 {
            0.125 * h
                / (self.prm.density_diffusion
                    * eos.jammed_sound_speed(self.prm.rho0, self.prm.rho0))
        } else {
            f64::INFINITY
        };
        (0..self.n_total())
            .into_par_iter()
            .with_min_len(4096)
            .map(|i| {
                let finite = x[i].iter().chain(&v[i]).chain(&a[i]).all(|c| c.is_finite())
                    && rho[i].is_finite()
                    && p[i].is_finite()
                    && kin[i].dnorm.is_finite();
                if !finite {
                    return f64::NAN;
                }
                // Only the particles whose state an interior particle reads bound the step:
                // a boundary particle deep in a wall or far from the material interacts with
                // nothing that moves (and has no neighbour row, [`rows_read`]).
                if i >= n_int && !needs_density.get(i).copied().unwrap_or(true) {
                    return f64::INFINITY;
                }
                let vm = (v[i][0] * v[i][0] + v[i][1] * v[i][1] + v[i][2] * v[i][2]).sqrt();
                let c = c_factor * eos.jammed_sound_speed(rho[i], rho0[i]);
                let mut dt = (cfl * h / (c + vm)).min(dt_diffusion);
                if i < n_int {
                    let am = (a[i][0] * a[i][0] + a[i][1] * a[i][1] + a[i][2] * a[i][2]).sqrt();
                    if am > 0.0 {
                        dt = dt.min(cfl * (h / am).sqrt());
                    }
                }
                // The viscous condition concerns the stresses that enter an interior particle's
                // momentum: boundary particles deeper in a wall (no interior neighbour) carry
                // none and do not bound the step.
                // The elastic sub-yield model has no viscosity.
                if elastic || !needs_stress.get(i).copied().unwrap_or(true) {
                    return dt;
                }
                let dreg = kin[i].dnorm.max(friction.strain_rate_floor);
                let mu = kin[i].mu.max(friction.rate_part(dreg) + kin[i].beta);
                let pf = if i < n_int {
                    fp.of(p[i], rho_t[i])
                } else {
                    p[i]
                };
                dt.min(cfl / 0.25 * viscous_step(rho[i], h, dreg, mu, pf, cohesion))
            })
            .reduce(|| f64::INFINITY, nan_min)
    }

    /// The pressure in the yield stress at the current gravity (`surface_pressure`, see
    /// [`crate::surface_pressure`]).
    fn friction_pressure(&self) -> FrictionPressure {
        FrictionPressure::new(
            self.prm.surface_pressure,
            self.prm.rho0,
            self.s.gravity,
            self.prm.surface_pressure_length.unwrap_or(self.dx),
        )
    }

    /// One velocity-Verlet step of Algorithm 1.
    pub fn step(&mut self, dt: f64) -> Result<(), ActorError> {
        self.apply_events(self.s.t.secs());
        let n_int = self.n_int;
        let bx = self.bx;
        // 2. x^{n+1}, v^{n+1/2}
        self.s.x[..n_int]
            .par_iter_mut()
            .zip(self.vh[..n_int].par_iter_mut())
            .zip(
                self.s.v[..n_int]
                    .par_iter()
                    .zip(self.s.a[..n_int].par_iter()),
            )
            .with_min_len(4096)
            .for_each(|((x, vh), (v, a))| {
                for k in 0..3 {
                    vh[k] = v[k] + 0.5 * dt * a[k];
                    x[k] += dt * vh[k];
                }
                bx.wrap(x);
            });
        self.move_walls(self.s.t.secs(), dt);
        self.remove_escaped();
        let n_int = self.n_int;
        self.maybe_refresh();
        // 3. (a)-(f)
        self.s.dt_eval = dt;
        self.evaluate();
        // 3. (g) v^{n+1}
        self.s.v[..n_int]
            .par_iter_mut()
            .zip(
                self.vh[..n_int]
                    .par_iter()
                    .zip(self.s.a[..n_int].par_iter()),
            )
            .with_min_len(4096)
            .for_each(|(v, (vh, a))| {
                for k in 0..3 {
                    v[k] = vh[k] + 0.5 * dt * a[k];
                }
            });
        self.s.steps += 1;
        let dt_new = self.compute_stable_dt();
        self.s.dt_stable = dt_new;
        crate::stability::check_step(dt, dt_new, self.s.steps, "particle")
    }

    /// Time-triggered changes at the start of a step at time `t`: wall velocities, vanishing
    /// walls, tilt.
    fn apply_events(&mut self, t: f64) {
        for &(w, v, start) in &self.motions {
            self.s.walls[w].velocity = if t >= start { v } else { [0.0; 3] };
        }
        if let Some(tilt) = &self.prm.tilt {
            if t >= tilt.time && self.s.gravity != tilt.gravity {
                // a^n was evaluated with the old gravity; the step starting now must use the
                // new one in its half kick, so that v(t) integrates the step function exactly.
                let g0 = self.s.gravity;
                let g1 = tilt.gravity;
                for a in &mut self.s.a[..self.n_int] {
                    for k in 0..3 {
                        a[k] += g1[k] - g0[k];
                    }
                }
                self.s.gravity = g1;
            }
        }
        let due: Vec<usize> = self
            .removals
            .iter()
            .filter(|&&(w, time)| t >= time && !self.s.wall_removed[w])
            .map(|&(w, _)| w)
            .collect();
        if !due.is_empty() {
            for &w in &due {
                self.s.wall_removed[w] = true;
            }
            let keep: Vec<bool> = self
                .s
                .wall_of
                .iter()
                .map(|&w| w == NO_WALL || !due.contains(&(w as usize)))
                .collect();
            self.compact(&keep);
        }
    }

    /// Moves the boundary particles of moving walls over the step `[t, t + Δt]` by `v_w` times
    /// the part of the step after the motion's start (so a start inside a step is exact), and
    /// the wall plane by its normal component; their velocity is `v_w`.
    fn move_walls(&mut self, t: f64, dt: f64) {
        if self.motions.is_empty() {
            return;
        }
        let n_int = self.n_int;
        let mut disp = vec![[0.0; 3]; self.s.walls.len()];
        for &(w, v, start) in &self.motions {
            let dur = (t + dt - t.max(start)).clamp(0.0, dt);
            disp[w] = v.map(|c| c * dur);
            self.s.walls[w].plane += disp[w][self.s.walls[w].axis];
        }
        let walls = &self.s.walls;
        for i in n_int..self.s.x.len() {
            let w = self.s.wall_of[i] as usize;
            let d = disp[w];
            if d != [0.0; 3] || self.s.v[i] != [0.0; 3] || walls[w].velocity != [0.0; 3] {
                for k in 0..3 {
                    self.s.x[i][k] += d[k];
                }
                self.s.v[i] = walls[w].velocity;
                self.vh[i] = walls[w].velocity;
            }
        }
    }

    /// Removes interior particles that left through the orifice: more than
    /// `boundary_layers + 1` spacings behind its wall's plane.
    fn remove_escaped(&mut self) {
        let Some(ow) = self.orifice else { return };
        let w = self.s.walls[ow];
        let lim = -((self.prm.boundary_layers as f64 + 1.0) * self.dx);
        let n_int = self.n_int;
        let keep: Vec<bool> = (0..self.s.x.len())
            .map(|i| i >= n_int || w.inward_distance(&self.s.x[i]) > lim)
            .collect();
        let gone = keep.iter().filter(|k| !**k).count();
        if gone > 0 {
            self.s.removed += gone as u64;
            self.compact(&keep);
        }
    }

    /// Deletes particles (interior or boundary) whose flag is false, keeping the order of the
    /// rest; the neighbour list is rebuilt.
    fn compact(&mut self, keep: &[bool]) {
        let n_int_new = keep[..self.n_int].iter().filter(|k| **k).count();
        let s = &mut self.s;
        retain_by(&mut s.x, keep);
        retain_by(&mut s.v, keep);
        retain_by(&mut s.a, keep);
        retain_by(&mut s.rho, keep);
        retain_by(&mut s.p, keep);
        retain_by(&mut s.kin, keep);
        retain_by(&mut s.ids, keep);
        retain_by(&mut s.wall_of, keep);
        retain_by(&mut s.depth, keep);
        retain_by(&mut s.tau, keep);
        retain_by(&mut self.vh, keep);
        if !s.force.is_empty() {
            retain_by(&mut s.force, &keep[..s.n_int]);
        }
        s.n_int = n_int_new;
        self.n_int = n_int_new;
        self.sync_sizes();
        self.refresh_neighbors();
    }

    /// Per-particle caches sized and filled from the state (after removal or restore).
    fn sync_sizes(&mut self) {
        let n = self.s.x.len();
        let mass = self
            .m
            .first()
            .copied()
            .unwrap_or(self.prm.rho0 / self.kernel.lattice_sum(self.dx));
        self.m = vec![mass; n];
        self.rho0 = reference_densities(&self.s.wall_of, &self.prm);
        self.rho_t.resize(n, 0.0);
        self.vh.resize(n, [0.0; 3]);
        self.coef.resize(n, Coef::default());
        self.sdb.resize(n, [0.0; 6]);
        self.av_switch.resize(n, 0.0);
        self.lcorr.resize(n, IDENTITY);
        self.vol.resize(n, 0.0);
    }

    /// Kinetic energy per loosest-packing volume of the interior, `KE / (N m/ρ0)` (J/m³), the
    /// quantity of the rest criterion (ch. 5.4.1).
    pub fn ke_density(&self) -> f64 {
        if self.n_int == 0 {
            return 0.0;
        }
        self.kinetic_energy() / (self.n_int as f64 * self.mass() / self.prm.rho0)
    }

    /// Largest `sign · x[axis]` of an interior particle, times `sign`; 0 when none is left (a
    /// published field must stay finite).
    pub fn max_coordinate(&self, axis: usize, sign: f64) -> f64 {
        let m = self.s.x[..self.n_int]
            .iter()
            .map(|x| sign * x[axis])
            .fold(f64::NAN, f64::max);
        if m.is_finite() {
            m * sign
        } else {
            0.0
        }
    }

    /// The current gravity (after any tilt, m/s²).
    pub fn gravity(&self) -> [f64; 3] {
        self.s.gravity
    }

    /// The vertical axis and its upward sign, from the initial gravity (z up when it is zero).
    pub fn vertical(&self) -> (usize, f64) {
        let g = self.prm.gravity;
        let axis = (0..3)
            .max_by(|&a, &b| g[a].abs().total_cmp(&g[b].abs()))
            .unwrap_or(2);
        if g[axis] == 0.0 {
            (2, 1.0)
        } else {
            (axis, -g[axis].signum())
        }
    }

    /// Heap bytes held by the actor's per-particle and per-pair arrays.
    pub fn memory_bytes(&self) -> usize {
        use std::mem::size_of;
        let s = &self.s;
        let v3 = size_of::<[f64; 3]>();
        (s.x.capacity()
            + s.v.capacity()
            + s.a.capacity()
            + self.vh.capacity()
            + self.x_build.capacity())
            * v3
            + (s.rho.capacity()
                + s.p.capacity()
                + s.depth.capacity()
                + self.m.capacity()
                + self.rho0.capacity()
                + self.rho_t.capacity()
                + self.av_switch.capacity()
                + self.vol.capacity())
                * 8
            + self.lcorr.capacity() * size_of::<Mat>()
            + s.kin.capacity() * size_of::<Kin>()
            + s.tau.capacity() * size_of::<Sym>()
            + self.coef.capacity() * size_of::<Coef>()
            + self.sdb.capacity() * size_of::<Sym>()
            + s.ids.capacity() * 8
            + s.wall_of.capacity() * 2
            + self.list.indices.capacity() * 4
            + self.list.owner.capacity() * 4
            + self.list.offsets.capacity() * size_of::<usize>()
            + self.pk.w.capacity() * 8
            + self.pk.f.capacity() * 8
    }

    /// Interior particles removed through the orifice so far.
    pub fn removed(&self) -> u64 {
        self.s.removed
    }

    /// Advances from the current time to `t_end` (what `Actor::advance` does for a window).
    ///
    /// Sub-steps adapt ([`adaptive_substep`]): each is the stable step of the current state in whole ticks, the last two
    /// share the remainder equally so none is tiny, and the last lands exactly on `t_end`. The
    /// viscous condition follows ‖D‖, which can fall by orders of magnitude within a window as a
    /// flow comes to rest, so a step fixed at the window start (as [`SubSteps`] gives) would
    /// breach it. The sequence is a function of the state alone: a restored window replays bit
    /// for bit.
    pub fn run_to(&mut self, t_end: Time) -> Result<u64, ActorError> {
        // The same validation as `SubSteps` (positive, finite step; bounded count).
        SubSteps::new(self.s.t, t_end, self.s.dt_stable).map_err(ActorError::Unstable)?;
        let mut n = 0u64;
        while self.s.t < t_end {
            let h = adaptive_substep(self.s.t, t_end, self.s.dt_stable)
                .map_err(ActorError::Unstable)?;
            self.step(h.secs())?;
            self.s.t = self.s.t + h;
            n += 1;
            if n > 1_000_000_000 {
                return Err(ActorError::Unstable(
                    "more than 1e9 sub-steps in one window".into(),
                ));
            }
        }
        Ok(n)
    }

    /// The SPH interpolant (eq. 5.15, Shepard-normalised) of the interior pressure at each
    /// interior particle, over interior neighbours: `Σ_b V_b p_b W_ab / Σ_b V_b W_ab`. On a lattice
    /// the collocated pressure has an odd-even mode that the symmetric gradient of eq. (5.20) does
    /// not see; the kernel average removes part of it and is the pressure field the SPH solution
    /// represents.
    pub fn smoothed_pressure(&self) -> Vec<f64> {
        self.smoothed(&self.s.p)
    }

    /// The vertical normal stress `−σ_zz = p − τ_zz` per interior particle, smoothed as
    /// [`Self::smoothed_pressure`] (with `viscous` the deviatoric part of eq. 5.3 vanishes at
    /// rest, so it is the pressure there).
    pub fn smoothed_vertical_stress(&self) -> Vec<f64> {
        let (axis, _) = self.vertical();
        let f: Vec<f64> = (0..self.n_int)
            .map(|i| self.s.p[i] - self.s.tau[i][axis])
            .collect();
        self.smoothed(&f)
    }

    /// The Shepard-normalised interpolant (eq. 5.15) of an interior field `f` at each interior
    /// particle, over interior neighbours.
    fn smoothed(&self, f: &[f64]) -> Vec<f64> {
        let (list, pk, m, rho) = (&self.list, &self.pk, &self.m, &self.s.rho);
        let n_int = self.n_int;
        let w0 = self.w0;
        (0..n_int)
            .into_par_iter()
            .with_min_len(1024)
            .map(|a| {
                let va = m[a] / rho[a] * w0;
                let (mut num, mut den) = (va * f[a], va);
                for e in list.range(a) {
                    let b = list.indices[e] as usize;
                    if b < n_int && pk.w[e] != 0.0 {
                        let vw = m[b] / rho[b] * pk.w[e];
                        num += vw * f[b];
                        den += vw;
                    }
                }
                num / den
            })
            .collect()
    }

    fn interior_scalar(&self, f: impl Fn(usize) -> f64 + Sync + Send) -> Vec<f64> {
        (0..self.n_int)
            .into_par_iter()
            .with_min_len(4096)
            .map(f)
            .collect()
    }

    pub(crate) fn ports_spec() -> Ports {
        let sc = |n: &str, u: &str, d: &str| PortSpec::new(n, FieldKind::ScalarOnParticles, u, d);
        Ports {
            produces: vec![
                PortSpec::new(
                    "particles",
                    FieldKind::Particles,
                    "m",
                    "interior particles: ids, positions, radii Δx/2, velocities",
                ),
                PortSpec::new(
                    "boundary_particles",
                    FieldKind::Particles,
                    "m",
                    "fixed boundary particles",
                ),
                sc(
                    "density",
                    "kg/m^3",
                    "ρ, Shepard-filtered summation density (eq. 5.18)",
                ),
                sc("pressure", "Pa", "p of eq. 5.5"),
                sc(
                    "strain_rate_norm",
                    "1/s",
                    "‖D‖ = (½ D:D)^½, D = L + Lᵀ (eq. 5.2)",
                ),
                sc("friction", "1", "μ of eq. 5.7"),
                sc("dilation", "1", "β of eq. 5.8, clamped to [0, 0.5] (its ratio relaxed over `dilation_strain` when set)"),
                PortSpec::new(
                    "velocity",
                    FieldKind::VectorOnParticles,
                    "m/s",
                    "interior particle velocities",
                ),
                sc("mass", "kg", "particle mass m (uniform, ρ0 over the lattice kernel sum)"),
                sc(
                    "volume",
                    "m^3",
                    "particle volume m/ρ (the SPH quadrature weight)",
                ),
                PortSpec::new(
                    "kinetic_energy",
                    FieldKind::Scalar,
                    "J",
                    "½ Σ m |v|² over interior particles",
                ),
                PortSpec::new(
                    "bulk_velocity",
                    FieldKind::Vector,
                    "m/s",
                    "mean velocity of the interior particles [x, y, z] (ch. 5.4.2's bulk velocity)",
                ),
                PortSpec::new(
                    "ke_density",
                    FieldKind::Scalar,
                    "J/m^3",
                    "kinetic energy per loosest-packing volume of the interior",
                ),
                PortSpec::new(
                    "at_rest",
                    FieldKind::Scalar,
                    "1",
                    "1 when ke_density is below rest_ke_density, else 0",
                ),
                PortSpec::new(
                    "removed",
                    FieldKind::Scalar,
                    "1",
                    "interior particles that left through the orifice",
                ),
                PortSpec::new(
                    "max_x",
                    FieldKind::Scalar,
                    "m",
                    "largest x of an interior particle (runout L)",
                ),
                PortSpec::new(
                    "max_height",
                    FieldKind::Scalar,
                    "m",
                    "highest interior particle against the initial gravity (final height H)",
                ),
            ],
            consumes: vec![PortSpec::new(
                "force",
                FieldKind::VectorOnParticles,
                "N",
                "external force per interior particle, in the order of `particles` at the window start, held over the window (absent: zero)",
            )
            .optional()],
        }
    }

    fn particle_set(&self, range: std::ops::Range<usize>, velocities: bool) -> ParticleSet {
        ParticleSet {
            dim: 3,
            ids: self.s.ids[range.clone()].to_vec(),
            positions: self.s.x[range.clone()].to_vec(),
            radii: vec![0.5 * self.dx; range.len()],
            velocities: if velocities {
                self.s.v[range].to_vec()
            } else {
                Vec::new()
            },
        }
    }
}

impl grainflow_runtime::Actor for SphGranular {
    fn ports(&self) -> Ports {
        Self::ports_spec()
    }

    fn stable_step(&self) -> f64 {
        self.s.dt_stable
    }

    fn advance(&mut self, w: &Window<'_>) -> Result<AdvanceReport, ActorError> {
        let _s = tracing::debug_span!("sph_granular_advance").entered();
        let force = match w.inputs.get("force").map(|f| &f.data) {
            None => None,
            Some(FieldData::VectorOnParticles(v)) => Some(&v[..]),
            Some(other) => {
                return Err(ActorError::Fatal(format!(
                    "sph_granular input `force` must be vector_on_particles (N), got {}",
                    other.kind().name()
                )))
            }
        };
        self.set_external_force(force)?;
        let substeps = self.run_to(w.end)?;
        Ok(AdvanceReport { substeps })
    }

    fn publish(&mut self, port: &str, _now: Time) -> Result<Field, ActorError> {
        let n = self.n_int;
        Ok(match port {
            "particles" => Field::new("m", FieldData::Particles(self.particle_set(0..n, true))),
            "boundary_particles" => Field::new(
                "m",
                FieldData::Particles(self.particle_set(n..self.n_total(), false)),
            ),
            "density" => Field::new(
                "kg/m^3",
                FieldData::ScalarOnParticles(self.s.rho[..n].to_vec()),
            ),
            "pressure" => Field::new("Pa", FieldData::ScalarOnParticles(self.s.p[..n].to_vec())),
            "strain_rate_norm" => Field::new(
                "1/s",
                FieldData::ScalarOnParticles(self.interior_scalar(|i| self.s.kin[i].dnorm)),
            ),
            "friction" => Field::new(
                "1",
                FieldData::ScalarOnParticles(self.interior_scalar(|i| self.s.kin[i].mu)),
            ),
            "dilation" => Field::new(
                "1",
                FieldData::ScalarOnParticles(self.interior_scalar(|i| self.s.kin[i].beta)),
            ),
            "mass" => Field::new("kg", FieldData::ScalarOnParticles(self.m[..n].to_vec())),
            "volume" => Field::new(
                "m^3",
                FieldData::ScalarOnParticles(self.interior_scalar(|i| self.m[i] / self.s.rho[i])),
            ),
            "velocity" => Field::new("m/s", FieldData::VectorOnParticles(self.s.v[..n].to_vec())),
            "kinetic_energy" => Field::scalar("J", self.kinetic_energy()),
            "bulk_velocity" => Field::new("m/s", FieldData::Vector(self.bulk_velocity().to_vec())),
            "ke_density" => Field::scalar("J/m^3", self.ke_density()),
            "at_rest" => Field::scalar(
                "1",
                if self.ke_density() < self.prm.rest_ke_density {
                    1.0
                } else {
                    0.0
                },
            ),
            "removed" => Field::scalar("1", self.s.removed as f64),
            "max_x" => Field::scalar("m", self.max_coordinate(0, 1.0)),
            "max_height" => {
                let (axis, sign) = self.vertical();
                Field::scalar("m", self.max_coordinate(axis, sign))
            }
            other => {
                return Err(ActorError::Fatal(format!(
                    "sph_granular has no port `{other}`"
                )))
            }
        })
    }

    fn snapshot(&self) -> Result<Vec<u8>, ActorError> {
        encode_state(&self.s)
    }

    fn restore(&mut self, b: &[u8]) -> Result<(), ActorError> {
        let s: State = decode_state(b)?;
        let n = s.x.len();
        let lens = [s.v.len(), s.a.len(), s.rho.len(), s.p.len(), s.kin.len()];
        let lens2 = [s.ids.len(), s.wall_of.len(), s.depth.len(), s.tau.len()];
        if lens.iter().chain(&lens2).any(|&l| l != n)
            || s.n_int > n
            || !(s.force.is_empty() || s.force.len() == s.n_int)
            || s.walls.len() != self.s.walls.len()
            || s.wall_of[s.n_int..]
                .iter()
                .any(|&w| w as usize >= s.walls.len())
        {
            return Err(ActorError::Fatal(
                "snapshot is inconsistent with this actor".into(),
            ));
        }
        // Boundary half-step velocities are the wall velocities.
        self.vh.resize(n, [0.0; 3]);
        for i in s.n_int..n {
            self.vh[i] = s.v[i];
        }
        self.n_int = s.n_int;
        self.s = s;
        self.sync_sizes();
        // The list is rebuilt from the restored positions; rows are sorted, so sums are
        // independent of when the list was built.
        self.list_valid = false;
        self.refresh_neighbors();
        self.pk
            .compute(&self.list, &self.s.x, &self.bx, &self.kernel);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use grainflow_runtime::{Actor, Inputs};

    /// The layer-weight floor is `ρ0 |g| ℓ/2` with `ℓ` = Δx unless `surface_pressure_length`
    /// fixes it.
    #[test]
    fn floor_length_is_dx_unless_set() {
        let mut p = small();
        p.surface_pressure = crate::params::SurfacePressure::LayerWeight;
        let g = 9.81;
        let a = SphGranular::new(p.clone()).unwrap();
        let want = 0.5 * p.rho0 * g * 0.01;
        assert!((a.friction_pressure().floor() - want).abs() <= 1e-12 * want);
        p.surface_pressure_length = Some(0.025);
        let a = SphGranular::new(p.clone()).unwrap();
        let want = 0.5 * p.rho0 * g * 0.025;
        assert!((a.friction_pressure().floor() - want).abs() <= 1e-12 * want);
    }

    /// A small periodic-in-x,y layer: 8 × 8 × 4 particles on 3 boundary layers.
    fn small() -> SphGranularParams {
        let mut p = SphGranularParams::new(0.01, [0.08, 0.08, 0.08], [0.08, 0.08, 0.04]);
        p.periodic = [true, true, false];
        p.strain_rate_floor = 5.0;
        p
    }

    fn advance(a: &mut SphGranular, t0: f64, t1: f64) -> Result<AdvanceReport, ActorError> {
        let inputs = Inputs::default();
        a.advance(&Window {
            start: Time::from_secs(t0),
            end: Time::from_secs(t1),
            inputs: &inputs,
        })
    }

    #[test]
    fn lattice_density_is_rho0_and_pressure_zero_in_the_bulk() {
        // Fully periodic lattice (no walls, no gravity): every particle has ρ = ρ0 to round-off
        // (the mass is calibrated on the infinite lattice sum), so p = 0 and a = 0.
        let mut p = SphGranularParams::new(0.01, [0.08, 0.08, 0.08], [0.08, 0.08, 0.08]);
        p.periodic = [true; 3];
        p.gravity = [0.0; 3];
        let a = SphGranular::new(p).unwrap();
        assert_eq!(a.n_total(), 512);
        for i in 0..a.n_total() {
            assert!(
                (a.densities()[i] / 1550.0 - 1.0).abs() < 1e-12,
                "{}",
                a.densities()[i]
            );
            assert!(a.pressures()[i] < 1e-6);
        }
        let amax = a.s.a.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(amax < 1e-9, "{amax}");
    }

    #[test]
    fn balsara_switch_takes_the_artificial_viscosity_off_a_shear_wave() {
        // A shear wave v_x = U sin(2π z/L) on the fully periodic lattice with no gravity: ρ = ρ0
        // and p = 0, so the granular stress (μ p, eq. 5.3) is zero and the artificial viscosity
        // is the only force. Without the switch it damps the wave as a shear viscosity ν would,
        // KE ∝ exp(−2 ν k² t); the wave is divergence-free, so Balsara's factor is 0 and the
        // wave keeps its energy.
        let (u, len, t_end) = (0.01, 0.08, 0.02);
        let run = |switch: ViscositySwitch| {
            let mut p = SphGranularParams::new(0.01, [len; 3], [len; 3]);
            p.periodic = [true; 3];
            p.gravity = [0.0; 3];
            p.artificial_viscosity = 1.0;
            p.artificial_viscosity_switch = switch;
            let mut a = SphGranular::new(p).unwrap();
            let k = 2.0 * std::f64::consts::PI / len;
            for i in 0..a.n_total() {
                a.s.v[i] = [u * (k * a.s.x[i][2]).sin(), 0.0, 0.0];
            }
            let e0 = a.kinetic_energy();
            a.run_to(Time::from_secs(t_end)).unwrap();
            a.kinetic_energy() / e0
        };
        let (plain, balsara) = (run(ViscositySwitch::None), run(ViscositySwitch::Balsara));
        // Measured: plain 0.298 (ν = 0.0049 m²/s, 0.42 of the continuum estimate α c h / 10 at
        // 8 particles per wavelength), Balsara 0.99969 (the rest is the lattice's pressure as
        // the layers slide). With Balsara the energy is kept to 1e-3; without, Π removes more
        // than half of it.
        assert!(balsara >= 0.999, "balsara {balsara}");
        assert!(plain <= 0.5, "plain {plain}");
    }

    #[test]
    fn shepard_filter_reduces_free_surface_deficiency() {
        // A free-standing block (no walls, no gravity): the raw sum (5.17) at a face particle
        // lacks the kernel mass outside; the filtered density (5.18) must be much closer to ρ0.
        let mut p = SphGranularParams::new(0.01, [0.1, 0.1, 0.1], [0.1, 0.1, 0.1]);
        p.walls = Some(vec![]);
        p.gravity = [0.0; 3];
        let a = SphGranular::new(p).unwrap();
        // Centre of the top face: ids z-major; layer 9, (5, 5).
        let top = 9 * 100 + 5 * 10 + 5;
        let raw = a.rho_t[top] / 1550.0;
        let filtered = a.densities()[top] / 1550.0;
        let centre = a.densities()[5 * 100 + 5 * 10 + 5] / 1550.0;
        assert!((centre - 1.0).abs() < 1e-12, "centre {centre}");
        // Measured at the centre of a flat face: raw 0.791 ρ0, filtered 0.837 ρ0. Eq. (5.18)
        // divides by Σ (m/ρ̃_b) W with the deficient ρ̃_b of the surface neighbours themselves, so it
        // recovers only part of the deficiency (22 % here); the test asserts it moves toward ρ0.
        assert!(raw < 1.0 && filtered > raw, "raw {raw} filtered {filtered}");
    }

    /// A periodic block with its particles displaced by up to ±0.25 Δx (a fixed pseudo-random
    /// pattern), `v = G x` with G's diagonal zero so that the field is periodic-free in the
    /// sums' separations: with `kernel_gradient: corrected` eq. (5.21) gives G at every
    /// particle to round-off (measured 4e-16 1/s), where the kernel's own gradient is off by the
    /// arrangement's moment (0.24 1/s on entries of up to 2 1/s); and the stress term of eq. (5.20)
    /// with an arbitrary stress per particle keeps `Σ m_a a_a = 0` to round-off (pairwise
    /// antisymmetry).
    #[test]
    fn corrected_kernel_gradient_is_exact_for_a_linear_field_and_conserves_momentum() {
        let run = |kg: KernelGradient| {
            let mut p = SphGranularParams::new(0.01, [0.08, 0.08, 0.08], [0.08, 0.08, 0.08]);
            p.walls = Some(vec![]);
            p.periodic = [true, true, true];
            p.gravity = [0.0; 3];
            p.kernel_gradient = kg;
            p.sub_yield = SubYield::Elastic;
            // cohesion keeps the random elastic stresses below the yield stress
            p.cohesion = 1e3;
            let mut a = SphGranular::new(p).unwrap();
            let mut r = 0x9e37_79b9_7f4a_7c15u64;
            let mut uni = || {
                r ^= r << 13;
                r ^= r >> 7;
                r ^= r << 17;
                (r >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            };
            for x in a.s.x.iter_mut() {
                for c in x.iter_mut() {
                    *c += 0.5 * 0.01 * uni();
                }
            }
            // a simple shear in each plane: periodic differences reach no image across a face
            // for the rows tested (the centre particles)
            let g = [[0.0, -1.2, 0.5], [0.7, 0.0, -0.4], [2.0, 0.3, 0.0]];
            for i in 0..a.n_total() {
                let x = a.s.x[i];
                a.vh[i] = [0, 1, 2].map(|r| g[r][0] * x[0] + g[r][1] * x[1] + g[r][2] * x[2]);
                a.s.tau[i] = [0, 1, 2, 3, 4, 5].map(|_| 100.0 * uni());
            }
            a.refresh_neighbors();
            a.evaluate();
            // the centre 2 × 2 × 2 particles: their support lies inside the box
            let mut worst: f64 = 0.0;
            for (i, x) in a.s.x.iter().enumerate() {
                if x.iter().all(|&c| (c - 0.04).abs() < 0.012) {
                    let want = strain_rate(&g);
                    let d = a.s.kin[i].d;
                    for k in 0..6 {
                        worst = worst.max((d[k] - want[k]).abs() / 2.0);
                    }
                }
            }
            let mom: [f64; 3] =
                [0, 1, 2].map(|k| (0..a.n_int).map(|i| a.m[i] * a.s.a[i][k]).sum::<f64>());
            let scale: f64 = (0..a.n_int)
                .map(|i| a.m[i] * a.s.a[i].iter().map(|v| v.abs()).sum::<f64>())
                .sum();
            (
                worst,
                mom.iter().map(|v| v.abs()).fold(0.0, f64::max) / scale,
            )
        };
        let (plain, plain_mom) = run(KernelGradient::Thesis);
        let (corr, corr_mom) = run(KernelGradient::Corrected);
        eprintln!("D error: plain {plain:.3e}, corrected {corr:.3e}; momentum {plain_mom:.1e} {corr_mom:.1e}");
        assert!(corr < 1e-9, "corrected: worst D error {corr}");
        assert!(plain > 1e-2, "the jitter must matter: plain {plain}");
        assert!(corr_mom < 1e-12, "corrected: Σ m a / Σ m |a| = {corr_mom}");
        assert!(plain_mom < 1e-12, "plain: {plain_mom}");
    }

    #[test]
    fn velocity_gradient_of_a_linear_field() {
        // Interior particle of a periodic-free block with v = G x (set as vh): eq. (5.21) on the
        // lattice reproduces G to the lattice quadrature error of the kernel's first moment.
        let mut p = SphGranularParams::new(0.01, [0.1, 0.1, 0.1], [0.1, 0.1, 0.1]);
        p.walls = Some(vec![]);
        p.gravity = [0.0; 3];
        let mut a = SphGranular::new(p).unwrap();
        let g = [[0.3, -1.2, 0.5], [0.7, 0.1, -0.4], [2.0, 0.0, -0.9]];
        for i in 0..a.n_total() {
            let x = a.s.x[i];
            a.vh[i] = [0, 1, 2].map(|r| g[r][0] * x[0] + g[r][1] * x[1] + g[r][2] * x[2]);
        }
        a.evaluate();
        let c = 5 * 100 + 5 * 10 + 5;
        let d = a.s.kin[c].d;
        // Independent first moment M_kj = Σ_b V_b (x_b − x_c)_k ∂_j W_cb over the lattice
        // neighbours; eq. (5.21) must give L = G M exactly (round-off).
        let mut mm = [[0.0; 3]; 3];
        let xc = a.s.x[c];
        for b in 0..a.n_total() {
            let dxb = [0, 1, 2].map(|k| xc[k] - a.s.x[b][k]);
            let gw = a.kernel.grad(dxb);
            let vol = a.m[b] / a.s.rho[b];
            for k in 0..3 {
                for j in 0..3 {
                    mm[k][j] -= vol * dxb[k] * gw[j];
                }
            }
        }
        let mut l = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                l[i][j] = (0..3).map(|k| g[i][k] * mm[k][j]).sum();
            }
        }
        let expect = strain_rate(&l);
        for k in 0..6 {
            assert!(
                (d[k] - expect[k]).abs() < 1e-12 * 5.0,
                "component {k}: {} vs {}",
                d[k],
                expect[k]
            );
        }
        // M is I up to the lattice quadrature of the cubic spline at h = 1.2 Δx (measured
        // M_xx = 0.981): within 2.5 %, off-diagonal zero by symmetry.
        for k in 0..3 {
            assert!((mm[k][k] - 1.0).abs() < 0.025, "M_{k}{k} = {}", mm[k][k]);
            for j in 0..3 {
                if j != k {
                    assert!(mm[k][j].abs() < 1e-10, "M_{k}{j} = {}", mm[k][j]);
                }
            }
        }
    }

    /// Also with β's relaxed ratio (`dilation_strain`), whose state the snapshot carries.
    #[test]
    fn snapshot_restore_is_bit_identical() {
        for strain in [None, Some(1.0)] {
            let mut p = small();
            p.dilation_strain = strain;
            let mut a = SphGranular::new(p).unwrap();
            advance(&mut a, 0.0, 0.01).unwrap();
            let snap = a.snapshot().unwrap();
            advance(&mut a, 0.01, 0.03).unwrap();
            let ratios = |a: &SphGranular| -> Vec<u64> {
                a.s.kin.iter().map(|k| k.dilation_ratio.to_bits()).collect()
            };
            let first = (a.s.x.clone(), a.s.v.clone(), a.s.p.clone(), ratios(&a));
            // Perturb, then restore and re-run.
            advance(&mut a, 0.03, 0.035).unwrap();
            a.restore(&snap).unwrap();
            advance(&mut a, 0.01, 0.03).unwrap();
            let bits = |v: &[[f64; 3]]| v.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&first.0), bits(&a.s.x));
            assert_eq!(bits(&first.1), bits(&a.s.v));
            assert_eq!(
                first.2.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                a.s.p.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
            );
            assert_eq!(first.3, ratios(&a));
            assert!(a.kinetic_energy() > 0.0, "the run must move");
            assert!(
                strain.is_none() || a.s.kin.iter().any(|k| k.dilation_ratio != 0.0),
                "the relaxed ratio must be in play"
            );
        }
    }

    #[test]
    fn results_do_not_depend_on_thread_count() {
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| {
                    let mut a = SphGranular::new(small()).unwrap();
                    advance(&mut a, 0.0, 0.01).unwrap();
                    (a.s.x.clone(), a.kinetic_energy())
                })
        };
        let (x1, k1) = run(1);
        let (x2, k2) = run(2);
        assert_eq!(k1.to_bits(), k2.to_bits());
        assert!(x1
            .iter()
            .flatten()
            .zip(x2.iter().flatten())
            .all(|(a, b)| a.to_bits() == b.to_bits()));
    }

    #[test]
    fn nan_and_cfl_breach_are_instabilities() {
        let mut a = SphGranular::new(small()).unwrap();
        a.s.v[3][0] = f64::NAN;
        assert!(matches!(a.step(1e-5), Err(ActorError::Unstable(_))));
        let mut b = SphGranular::new(small()).unwrap();
        let dt = b.stable_dt();
        assert!(matches!(b.step(10.0 * dt), Err(ActorError::Unstable(m)) if m.contains("CFL")));
        // A step at the stable step is accepted.
        let mut c = SphGranular::new(small()).unwrap();
        let dt = c.stable_dt();
        c.step(dt).unwrap();
    }

    #[test]
    fn free_fall_matches_gravity() {
        // Without walls the block falls freely: the centre of mass accelerates at g (internal
        // forces cancel pairwise in eq. 5.20), to round-off.
        let mut p = SphGranularParams::new(0.01, [0.08, 0.08, 0.08], [0.08, 0.08, 0.04]);
        p.periodic = [true, true, false];
        p.walls = Some(vec![]);
        let mut a = SphGranular::new(p).unwrap();
        let t = 0.02;
        a.run_to(Time::from_secs(t)).unwrap();
        let n = a.n_interior();
        let vz = a.velocities()[..n].iter().map(|v| v[2]).sum::<f64>() / n as f64;
        assert!((vz - (-9.81 * t)).abs() < 1e-9 * 9.81 * t, "{vz}");
    }

    /// Advances over `[t0, t1]` with the `force` input bound to `force`.
    fn advance_forced(
        a: &mut SphGranular,
        t0: f64,
        t1: f64,
        force: Vec<[f64; 3]>,
    ) -> Result<AdvanceReport, ActorError> {
        let mut inputs = Inputs::default();
        inputs.set(
            "force",
            std::sync::Arc::new(Field::new("N", FieldData::VectorOnParticles(force))),
        );
        a.advance(&Window {
            start: Time::from_secs(t0),
            end: Time::from_secs(t1),
            inputs: &inputs,
        })
    }

    /// A free block (no walls) of 8 × 8 × 4 particles, periodic in x and y.
    fn free_block() -> SphGranular {
        let mut p = SphGranularParams::new(0.01, [0.08, 0.08, 0.08], [0.08, 0.08, 0.04]);
        p.periodic = [true, true, false];
        p.walls = Some(vec![]);
        SphGranular::new(p).unwrap()
    }

    #[test]
    fn force_input_equal_to_minus_weight_cancels_gravity() {
        // F = −m g on every particle: the block feels no net body force, and its lattice state
        // (ρ ≤ ρ0 everywhere, so p = 0, D = 0) has no internal force: it stays where it is, to
        // round-off, over 10 windows.
        let mut a = free_block();
        let n = a.n_interior();
        let x0 = a.positions()[..n].to_vec();
        let f = a.publish("mass", Time::ZERO).unwrap();
        let FieldData::ScalarOnParticles(m) = f.data else {
            panic!("mass is scalar_on_particles")
        };
        assert_eq!(m.len(), n);
        let force: Vec<[f64; 3]> = m.iter().map(|&m| [0.0, 0.0, 9.81 * m]).collect();
        for w in 0..10 {
            advance_forced(
                &mut a,
                w as f64 * 0.005,
                (w + 1) as f64 * 0.005,
                force.clone(),
            )
            .unwrap();
        }
        let vmax = a.velocities()[..n]
            .iter()
            .flatten()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let dmax = x0
            .iter()
            .zip(&a.positions()[..n])
            .flat_map(|(p, q)| (0..3).map(move |k| (p[k] - q[k]).abs()))
            .fold(0.0f64, f64::max);
        assert!(vmax < 1e-12 && dmax < 1e-12, "vmax {vmax} dmax {dmax}");
    }

    #[test]
    fn force_input_gives_free_motion_f_over_m_t2_over_2() {
        // Without walls the centre of mass moves under gravity plus the external force alone
        // (internal forces cancel pairwise): x̄(t) − x̄(0) = ½ (g + F/m) t², v̄ = (g + F/m) t, to
        // round-off. The force is switched on at t1 = 0.01 s (a window start) and off again at
        // t2 = 0.02 s: between them it must act exactly.
        let mut a = free_block();
        let n = a.n_interior();
        let m = a.mass();
        let mean = |a: &SphGranular, k: usize, pos: bool| {
            let v = if pos { a.positions() } else { a.velocities() };
            v[..n].iter().map(|x| x[k]).sum::<f64>() / n as f64
        };
        let x0 = mean(&a, 0, true);
        let fx = 2.0 * m; // F/m = 2 m/s²
        advance(&mut a, 0.0, 0.01).unwrap();
        assert_eq!(mean(&a, 0, false), 0.0);
        // Two windows with the force (a new window start in between re-reads it).
        advance_forced(&mut a, 0.01, 0.015, vec![[fx, 0.0, 0.0]; n]).unwrap();
        advance_forced(&mut a, 0.015, 0.02, vec![[fx, 0.0, 0.0]; n]).unwrap();
        let dt = 0.01;
        let (vx, xx) = (mean(&a, 0, false), mean(&a, 0, true) - x0);
        assert!((vx - 2.0 * dt).abs() < 1e-12, "vx {vx}");
        // x is wrapped on the periodic axis: the displacement 1e-4 m is far below the period.
        assert!((xx - 0.5 * 2.0 * dt * dt).abs() < 1e-12, "x {xx}");
        // Absent again: the velocity stays.
        advance(&mut a, 0.02, 0.03).unwrap();
        assert!((mean(&a, 0, false) - 2.0 * dt).abs() < 1e-12);
        assert!((mean(&a, 2, false) + 9.81 * 0.03).abs() < 1e-9 * 9.81 * 0.03);
    }

    #[test]
    fn force_input_of_the_wrong_length_is_a_clear_error() {
        let mut a = free_block();
        let n = a.n_interior();
        let e = advance_forced(&mut a, 0.0, 0.001, vec![[0.0; 3]; n - 1]).unwrap_err();
        assert!(
            matches!(&e, ActorError::Fatal(m) if m.contains("force") && m.contains(&n.to_string())),
            "{e}"
        );
        let mut bad = vec![[0.0; 3]; n];
        bad[7][1] = f64::NAN;
        let e = advance_forced(&mut a, 0.0, 0.001, bad).unwrap_err();
        assert!(
            matches!(&e, ActorError::Fatal(m) if m.contains("entry 7")),
            "{e}"
        );
    }

    #[test]
    fn bad_params_are_located_errors() {
        let mut p = small();
        p.dx = -1.0;
        assert_eq!(SphGranular::new(p).err().map(|e| e.field), Some("dx"));
        let mut p = small();
        p.box_hi = [0.085, 0.08, 0.08];
        assert_eq!(SphGranular::new(p).err().map(|e| e.field), Some("box_hi"));
        let mut p = small();
        p.walls = Some(vec!["x_lo".into()]);
        assert_eq!(SphGranular::new(p).err().map(|e| e.field), Some("walls"));
        let mut p = small();
        p.walls = Some(vec!["top".into()]);
        assert_eq!(SphGranular::new(p).err().map(|e| e.field), Some("walls"));
        let mut p = small();
        p.block_hi = [0.09, 0.08, 0.04];
        assert_eq!(SphGranular::new(p).err().map(|e| e.field), Some("block_hi"));
        let mut p = small();
        p.kappa = f64::NAN;
        assert_eq!(SphGranular::new(p).err().map(|e| e.field), Some("kappa"));
        let mut p = small();
        // A period of 5 dx is below twice the search radius (2 × 2.65 dx); 6 dx is enough.
        p.box_hi = [0.05, 0.08, 0.08];
        p.block_hi = [0.05, 0.08, 0.04];
        assert_eq!(SphGranular::new(p).err().map(|e| e.field), Some("periodic"));
        let mut p = small();
        p.box_hi = [0.06, 0.08, 0.08];
        p.block_hi = [0.06, 0.08, 0.04];
        assert!(SphGranular::new(p).is_ok());
        let mut p = small();
        p.dx = 1e-5;
        assert_eq!(SphGranular::new(p).err().map(|e| e.field), Some("dx"));
    }

    #[test]
    fn tilt_changes_gravity_at_its_time() {
        // Free fall (no walls): the mean velocity is g1 t1 + g2 (t − t1) exactly (momentum
        // conservation of eq. 5.20); the tilt lands on a step boundary at t1.
        let mut p = SphGranularParams::new(0.01, [0.08, 0.08, 0.08], [0.08, 0.08, 0.04]);
        p.periodic = [true, true, false];
        p.walls = Some(vec![]);
        p.tilt = Some(crate::params::Tilt {
            time: 0.01,
            gravity: [3.0, 0.0, -9.0],
        });
        let mut a = SphGranular::new(p).unwrap();
        a.run_to(Time::from_secs(0.01)).unwrap();
        a.run_to(Time::from_secs(0.02)).unwrap();
        let n = a.n_interior();
        let mean = |k: usize| a.velocities()[..n].iter().map(|v| v[k]).sum::<f64>() / n as f64;
        assert!((mean(0) - 3.0 * 0.01).abs() < 1e-9, "{}", mean(0));
        assert!(
            (mean(2) - (-9.81 * 0.01 - 9.0 * 0.01)).abs() < 1e-9,
            "{}",
            mean(2)
        );
    }

    #[test]
    fn moving_wall_particles_follow_the_prescribed_velocity() {
        let mut p = small();
        p.wall_motion = vec![crate::params::WallMotion {
            face: "z_lo".into(),
            velocity: [0.5, 0.0, 0.0],
            start: 0.0,
        }];
        let mut a = SphGranular::new(p).unwrap();
        let n = a.n_interior();
        let x0 = a.positions()[n..].to_vec();
        let t = 0.01;
        a.run_to(Time::from_secs(t)).unwrap();
        // x = x0 + v t, with periodic wrapping in x (period 0.08 m); to 1e-12 m.
        for (p0, p1) in x0.iter().zip(&a.positions()[n..]) {
            let mut d = p1[0] - p0[0] - 0.5 * t;
            d -= 0.08 * (d / 0.08).round();
            assert!(d.abs() < 1e-12 && p1[2] == p0[2], "{p0:?} -> {p1:?}");
        }
        // The sliding floor drags the layer along +x.
        let vx = a.velocities()[..n].iter().map(|v| v[0]).sum::<f64>() / n as f64;
        assert!(vx > 0.0, "{vx}");
    }

    #[test]
    fn vanishing_wall_and_orifice_remove_particles_and_conserve_count() {
        // A column in a box with a side wall removed at t = 0 and an orifice in the floor.
        let mut p = SphGranularParams::new(0.01, [0.12, 0.08, 0.12], [0.06, 0.08, 0.06]);
        p.periodic = [false, true, false];
        p.remove_walls = vec![crate::params::WallRemoval {
            face: "x_hi".into(),
            time: 0.0,
        }];
        p.orifice = Some(crate::params::Orifice {
            face: "z_lo".into(),
            lo: [0.0, 0.0, 0.0],
            hi: [0.03, 0.08, 0.0],
        });
        p.strain_rate_floor = 5.0;
        let mut a = SphGranular::new(p).unwrap();
        let n0 = a.n_interior();
        let nb0 = a.n_total() - n0;
        let xhi = a
            .walls()
            .iter()
            .position(|w| w.axis == 0 && w.upper)
            .unwrap() as u16;
        // Its sites: 3 layers × 8 (y) × 12 (z) in front of the floor plus its share of the corner.
        let owned = a.s.wall_of.iter().filter(|&&w| w == xhi).count();
        assert!(owned >= 3 * 8 * 12, "{owned}");
        a.run_to(Time::from_secs(1e-4)).unwrap();
        let nb1 = a.n_total() - a.n_interior();
        assert_eq!(nb0 - nb1, owned);
        assert!(!a.s.wall_of.contains(&xhi));
        let snap = a.snapshot().unwrap();
        a.run_to(Time::from_secs(0.12)).unwrap();
        assert!(a.removed() > 0, "nothing left through the orifice");
        assert_eq!(a.n_interior() as u64 + a.removed(), n0 as u64);
        let (x1, r1) = (a.positions().to_vec(), a.removed());
        // Bit-identical replay across the removals.
        a.restore(&snap).unwrap();
        a.run_to(Time::from_secs(0.12)).unwrap();
        assert_eq!(r1, a.removed());
        assert!(x1
            .iter()
            .flatten()
            .zip(a.positions().iter().flatten())
            .all(|(p, q)| p.to_bits() == q.to_bits()));
    }

    /// A 4 × 8 × 6 column (Δx = 1 cm) in a 12 × 8 × 10 box, periodic in y, held by a gate.
    fn gated(gate: crate::params::Gate) -> SphGranular {
        let mut p = SphGranularParams::new(0.01, [0.12, 0.08, 0.1], [0.04, 0.08, 0.06]);
        p.periodic = [false, true, false];
        p.gates = vec![gate];
        p.strain_rate_floor = 5.0;
        SphGranular::new(p).unwrap()
    }

    #[test]
    fn gate_holds_the_column_then_vanishes() {
        let mut a = gated(crate::params::Gate {
            face: "x_hi".into(),
            position: 0.04,
            remove_time: Some(0.05),
            velocity: None,
            start: 0.0,
        });
        let n = a.n_interior();
        let nb0 = a.n_total() - n;
        // The gate: 3 layers × 8 (y) × 10 (z) sites at x = 0.045, 0.055, 0.065.
        let gate = a.walls().len() - 1;
        let owned = a.s.wall_of.iter().filter(|&&w| w as usize == gate).count();
        assert_eq!(owned, 3 * 8 * 10);
        a.run_to(Time::from_secs(0.05)).unwrap();
        // Held: no interior particle centre reaches the gate plane (the first gate layer is
        // Δx/2 behind it).
        assert!(
            a.max_coordinate(0, 1.0) < 0.04,
            "{}",
            a.max_coordinate(0, 1.0)
        );
        a.run_to(Time::from_secs(0.15)).unwrap();
        assert_eq!(a.n_total() - a.n_interior(), nb0 - owned);
        // Gone: a particle centre passes the first gate site (x = 0.045), which no interior
        // particle could while the gate stood (measured 0.049 at 0.15 s).
        assert!(
            a.max_coordinate(0, 1.0) > 0.045,
            "{}",
            a.max_coordinate(0, 1.0)
        );
        assert_eq!(a.n_interior(), n);
    }

    /// [`gated`] with its gate lifted at 2 m/s from t = 0.02 s.
    fn lifted_gate() -> SphGranular {
        gated(crate::params::Gate {
            face: "x_hi".into(),
            position: 0.04,
            remove_time: None,
            velocity: Some([0.0, 0.0, 2.0]),
            start: 0.02,
        })
    }

    #[test]
    fn lifted_gate_moves_at_its_velocity() {
        let mut a = lifted_gate();
        let gate = (a.walls().len() - 1) as u16;
        let ids: Vec<usize> = (0..a.n_total())
            .filter(|&i| a.s.wall_of[i] == gate)
            .collect();
        let z0: Vec<f64> = ids.iter().map(|&i| a.positions()[i][2]).collect();
        a.run_to(Time::from_secs(0.05)).unwrap();
        // z = z0 + 2 m/s (t − 0.02 s), to round-off; the gate plane (normal x) stays.
        for (&i, z) in ids.iter().zip(&z0) {
            assert!((a.positions()[i][2] - z - 2.0 * 0.03).abs() < 1e-12);
        }
        assert_eq!(a.walls()[gate as usize].plane, 0.04);
        // The lifted gate opens the bottom: material passes under it, beyond the first gate
        // site x = 0.045 (measured 0.055 at 0.15 s).
        a.run_to(Time::from_secs(0.15)).unwrap();
        assert!(
            a.max_coordinate(0, 1.0) > 0.045,
            "{}",
            a.max_coordinate(0, 1.0)
        );
    }

    #[test]
    fn rows_left_out_change_nothing() {
        // A column in a box three times its length, a gate lifted at 2 m/s: the far floor, the
        // far wall and the lifted gate have no rows, which must not change a bit of the
        // interior's state (the rows the steps read are those of the full list) while the
        // material moves across the floor and the list is rebuilt.
        let run = |all_rows: bool| {
            let mut a = lifted_gate();
            a.all_rows = all_rows;
            a.run_to(Time::from_secs(0.12)).unwrap();
            let n = a.n_interior();
            let bits = |v: &[[f64; 3]]| v.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
            let p: Vec<u64> = a.s.p[..n].iter().map(|x| x.to_bits()).collect();
            let unlisted = a.listed.iter().filter(|&&l| !l).count();
            (
                bits(&a.s.x[..n]),
                bits(&a.s.v[..n]),
                p,
                a.rebuilds(),
                unlisted,
            )
        };
        let (full, part) = (run(true), run(false));
        assert_eq!(full.4, 0);
        assert!(part.4 > 100, "rows left out: {}", part.4);
        assert!(full.3 > 2, "the list must be rebuilt: {}", full.3);
        assert_eq!(
            (&full.0, &full.1, &full.2, full.3),
            (&part.0, &part.1, &part.2, part.3)
        );
    }

    #[test]
    fn bad_gates_are_located_errors() {
        let mk = |position: f64| {
            let mut p = SphGranularParams::new(0.01, [0.12, 0.08, 0.1], [0.04, 0.08, 0.06]);
            p.periodic = [false, true, false];
            p.gates = vec![crate::params::Gate {
                face: "x_hi".into(),
                position,
                remove_time: None,
                velocity: None,
                start: 0.0,
            }];
            SphGranular::new(p).err().map(|e| (e.field, e.msg))
        };
        let e = mk(0.13).unwrap();
        assert!(e.0 == "gates" && e.1.contains("inside the box"), "{e:?}");
        let e = mk(0.03).unwrap();
        assert!(
            e.0 == "gates" && e.1.contains("cuts the particle block"),
            "{e:?}"
        );
        let e = mk(0.0455).unwrap();
        assert!(e.0 == "gates" && e.1.contains("whole number"), "{e:?}");
        assert!(mk(0.05).is_none());
    }

    #[test]
    fn elastic_sub_yield_block_on_a_floor_is_stable_and_restores() {
        // The elastic option runs, restores bit for bit and carries a traceless τ within the
        // yield stress μp (eq. 5.4) at every particle.
        let mut p = small();
        p.sub_yield = SubYield::Elastic;
        p.artificial_viscosity = 1.0;
        let mut a = SphGranular::new(p).unwrap();
        advance(&mut a, 0.0, 0.01).unwrap();
        let snap = a.snapshot().unwrap();
        advance(&mut a, 0.01, 0.05).unwrap();
        let x1 = a.s.x.clone();
        a.restore(&snap).unwrap();
        advance(&mut a, 0.01, 0.05).unwrap();
        assert!(x1
            .iter()
            .flatten()
            .zip(a.s.x.iter().flatten())
            .all(|(p, q)| p.to_bits() == q.to_bits()));
        let mut loaded = 0;
        for i in 0..a.n_interior() {
            let t = a.deviatoric_stress()[i];
            assert!((t[0] + t[1] + t[2]).abs() < 1e-9 * (1.0 + crate::kinematics::norm(&t)));
            let y = a.kinematics()[i].mu * a.pressures()[i];
            assert!(crate::kinematics::norm(&t) <= y * (1.0 + 1e-12), "{i}");
            loaded += usize::from(crate::kinematics::norm(&t) > 0.0);
        }
        assert!(loaded > 0, "no particle carries a shear stress");
    }

    #[test]
    fn publish_gives_every_port_with_interior_lengths() {
        let mut a = SphGranular::new(small()).unwrap();
        let n = a.n_interior();
        for port in SphGranular::ports_spec().produces {
            let f = a.publish(&port.name, Time::ZERO).unwrap();
            assert_eq!(f.kind(), port.kind, "{}", port.name);
            assert_eq!(f.unit, port.unit, "{}", port.name);
            match &f.data {
                FieldData::ScalarOnParticles(v) => assert_eq!(v.len(), n),
                FieldData::VectorOnParticles(v) => assert_eq!(v.len(), n),
                FieldData::Particles(s) if port.name == "particles" => assert_eq!(s.ids.len(), n),
                _ => {}
            }
        }
        assert!(a.publish("nope", Time::ZERO).is_err());
        // Lattice of 8 × 8 × 4 at Δx = 1 cm from the origin: top centre z = 0.035, max x = 0.075.
        let sc =
            |a: &mut SphGranular, p: &str| a.publish(p, Time::ZERO).unwrap().as_scalar().unwrap();
        assert!((sc(&mut a, "max_height") - 0.035).abs() < 1e-12);
        assert!((sc(&mut a, "max_x") - 0.075).abs() < 1e-12);
        assert_eq!(sc(&mut a, "at_rest"), 1.0);
        advance(&mut a, 0.0, 0.005).unwrap();
        // Settling from the lattice under gravity: far from the rest criterion.
        assert_eq!(sc(&mut a, "at_rest"), 0.0);
        assert!(sc(&mut a, "ke_density") > 1e-3);
    }

    /// Sorting particles by cell (and the scrambled order it repairs) changes results at
    /// round-off only: a small column collapse, scrambled and sorted every 7 steps, against
    /// the unsorted run over 40 steps of the same Δt, compared particle by particle through the
    /// ids. A snapshot taken between sorts replays bit for bit (the trigger is the step count).
    #[test]
    fn sorting_changes_results_at_round_off_only_and_replays() {
        let p = crate::bench::column_collapse(10, 6, 10, 3);
        let mut a = SphGranular::new(p.clone()).unwrap();
        let mut b = SphGranular::new(p).unwrap();
        b.scramble_particles(3);
        assert_ne!(b.ids()[..a.n_int], a.ids()[..a.n_int], "scrambled");
        b.set_sort_every(7);
        let dt = a.stable_dt();
        let mut snap = Vec::new();
        for k in 0..40 {
            if k == 17 {
                snap = b.snapshot().unwrap();
            }
            a.step(dt).unwrap();
            b.step(dt).unwrap();
        }
        // Particle by particle through the ids (a is unsorted: index = id).
        let (mut dx, mut dv, mut vmax) = (0.0f64, 0.0f64, 0.0f64);
        for (i, &id) in b.ids().iter().enumerate() {
            let j = id as usize;
            for k in 0..3 {
                dx = dx.max((b.positions()[i][k] - a.positions()[j][k]).abs());
                dv = dv.max((b.velocities()[i][k] - a.velocities()[j][k]).abs());
                vmax = vmax.max(a.velocities()[j][k].abs());
            }
        }
        eprintln!("max |Δx| {dx:.3e} m, max |Δv| {dv:.3e} m/s (max |v| {vmax:.3e})");
        assert!(vmax > 1e-3, "the column must be moving: {vmax}");
        // Round-off: 1e-12 of Δx in position, 1e-9 of the largest speed.
        assert!(dx < 1e-14, "positions differ by {dx}");
        assert!(dv < 1e-9 * vmax, "velocities differ by {dv}");
        let rel = (b.kinetic_energy() / a.kinetic_energy() - 1.0).abs();
        assert!(rel < 1e-9, "kinetic energy differs by {rel}");
        // Replay from the snapshot at step 17 (sorts at 21, 28, 35).
        let mut c = SphGranular::new(crate::bench::column_collapse(10, 6, 10, 3)).unwrap();
        c.set_sort_every(7);
        c.restore(&snap).unwrap();
        for _ in 17..40 {
            c.step(dt).unwrap();
        }
        assert_eq!(c.ids(), b.ids());
        let bits = |s: &SphGranular| {
            s.positions()
                .iter()
                .chain(s.velocities())
                .flatten()
                .map(|v| v.to_bits())
                .collect::<Vec<_>>()
        };
        assert!(bits(&c) == bits(&b), "restored run replays bit for bit");
    }
}
