//! Density: the summation density with the Shepard filter, eqs. (5.17)-(5.18) (sums include the
//! particle itself, `W(0)`, as the summation interpolant (5.15) does), or the continuity
//! equation of Monaghan (1994), and the lattice quadrature of the kernel gradient.
//!
//! ## `density: shepard | continuity`
//!
//! The thesis (ch. 5.3.2) computes ρ by eq. (5.18), and says after eq. (5.19) that it also ran
//! "the more common and efficient free surface density formulation proposed by \[124\]" with
//! similar results in many cases. Ref. \[124\] is Monaghan (1994, J. Comput. Phys. 110, "Simulating
//! free surface flows with SPH"): the density is integrated from the continuity equation,
//! `dρ_a/dt = Σ_b m_b (v_a − v_b)·∇_a W_ab`, instead of summed. The default stays eq. (5.18),
//! the thesis's choice. Its drawback is the free surface: a particle there lacks the kernel mass
//! outside, the filter restores only part of it (4.3 % below ρ0 on the settled layer, measured),
//! so eq. (5.5) gives it p = 0 and it carries no friction (`μp = 0`); a summation density cannot
//! tell a compressed surface particle from a loose one. With `continuity` a particle keeps the
//! density it was compressed to wherever it is, and ρ starts at ρ0 on the lattice (the mass
//! is chosen so that a full lattice sums to ρ0, ch. 5.4.1).
//!
//! Decisions (see [`continuity_update`]): in Algorithm 1 the density is advanced in step 3(a),
//! after the drift `x^{n+1} = x^n + Δt v^{n+1/2}`, by `ρ^{n+1} = ρ^n + Δt (dρ/dt)(x^{n+1},
//! v^{n+1/2})`: the same velocity that moved the particles, with the kernel gradients of the
//! new positions (the ones every other sum of the step uses; first order in the positions'
//! change over a step, as the eq. (5.21) velocity gradient of step 3(c) is). Boundary
//! neighbours enter at their own (wall) velocity, so a fixed wall compresses the particles that
//! approach it. Boundary particles keep the thesis's eq. (5.18) density (with their reduced ρ0,
//! or the extrapolated values of [`crate::boundary::BoundaryPressure::Extrapolated`], which
//! overwrite it): they do not move, and a wall's density is what the penetration barrier of
//! ch. 5.3.5 is built on. No periodic Shepard re-initialisation: it would bring back the
//! free-surface deficit that this option removes.
//!
//! ## `density_diffusion` (δ) and `density_diffusion_form`
//!
//! Under the continuity equation a particle that dilated while flowing keeps ρ < ρ0 after it
//! lands (measured on the quick repose slab, φ = 30°, β, at 2.5–4 s: 48 pile particles below
//! 0.98 ρ0 for 1.5 s and more, p = 0, carrying 46–80 % of the pile's kinetic energy), so eq.
//! (5.5) gives it no pressure and eq. (5.4) no yield stress. The density diffusion term of
//! weakly compressible SPH ([`diffusion_rate`]) lets such a particle recover the density of its
//! neighbours. Two forms:
//! - `fourtakas`: Molteni & Colagrossi's Laplacian less its hydrostatic part. Its steady state
//!   with the free surface's truncated sums is a fluid's level hydrostatic state, which a pile's
//!   slope (pressure growing with the depth below a sloping surface) is not: measured, it makes
//!   the quick pile liquefy and drain (26.68°, pile KE 0.23 J/m³ at 4 s; without the term
//!   25.79°, 3.6e-5);
//! - `antuono`: the δ-SPH term proper, with the renormalised density gradients subtracted, zero
//!   for every linear field (so for the slope's pressure field) and of fourth order in the bulk:
//!   it acts on density spikes such as a lone dilated particle. Measured on the quick slab with
//!   δ = 0.1: 26.47° and a pile KE of 1.0e-3 J/m³ at 8 s (not at rest; without the term 25.27°,
//!   1.5e-3); with the renormalisation threshold at 1e-2 instead of 0.1 the pile reached the
//!   rest criterion at 5.21 s at 26.58°, so rest is not a robust outcome of the term. On the
//!   tilted layer it brings the sliding layer's mean slip to within 2.3 % of `½ a t²` (12.8 %
//!   without; `validation::tilted_layer`).
//!
//! The default is off (δ = 0), the thesis's model.

use crate::kernel::{CubicSpline, Kernel};
use crate::neighbors::{DomainBox, NeighborList};
use crate::pairs::{PairKernel, PAR_ROWS};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// How interior particles get their density (module docs).
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum DensityModel {
    /// Eq. (5.18), the thesis's choice.
    #[default]
    Shepard,
    /// The continuity equation of Monaghan (1994), the thesis's ref. \[124\].
    Continuity,
}

/// Normalisation of the kernel gradient in the gradient sums (eqs. 5.20, 5.21 and the continuity
/// equation).
///
/// On the simple cubic lattice the cubic spline at h = 1.2 Δx has the gradient moment
/// `−Σ_b V_b (z_b − z_a)² F_ab = 0.981` instead of 1 ([`lattice_gradient_moment`]), so a linear
/// field's gradient reads 1.9 % low and the symmetric eq. (5.20) balances gravity with a
/// pressure gradient 1.9 % steeper than `ρ g`. `lattice` divides every kernel gradient by that
/// moment: the first-order correction of Bonet & Lok (1999, Comput. Methods Appl. Mech. Eng.
/// 180), `∇̃W = M_a⁻¹ ∇W` with `M_a = Σ_b V_b (x_b − x_a) ⊗ ∇_a W_ab`, evaluated once on the
/// reference lattice (where `M_a` is the scalar 0.981 times −I) and held constant. A constant
/// factor keeps the pair forces antisymmetric, so momentum stays conserved pairwise, which
/// one particle's matrix applied to the whole pair term does not (`corrected` applies each
/// particle's own matrix to its own stress, which does); it is exact for linear fields on the
/// lattice's full-support particles and leaves near-surface rows as uncorrected as before.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum KernelGradient {
    /// The kernel's own gradient (the thesis).
    #[default]
    Thesis,
    /// Divided by [`lattice_gradient_moment`].
    Lattice,
    /// Bonet & Lok (1999) per particle: `∇̃_a W_ab = L_a ∇_a W_ab` with `L_a = M_a⁻¹`, `M_a =
    /// Σ_b V_b (x_b − x_a) ⊗ ∇_a W_ab` over the particle's current neighbours (the kernel's own
    /// gradient where `|det M_a| ≤ 0.1`), in the velocity gradient (eq. 5.21, then exact for a
    /// linear field on any arrangement) and in the stress term of eq. (5.20) as `Σ_b m_b
    /// (σ_a/ρ_a² L_a + σ_b/ρ_b² L_b) ∇_a W_ab`, which stays antisymmetric in `a ↔ b`, so
    /// momentum is conserved pairwise. The artificial viscosity and the continuity equation
    /// keep the kernel's own gradient. Why (session 23): a sheared arrangement's moment has an
    /// off-diagonal `M_xz`, which couples the normal stress's depth gradient into the
    /// shear-direction force (see [`crate::inclined_plane`]).
    Corrected,
}

impl KernelGradient {
    /// The factor every kernel gradient is multiplied by.
    pub fn scale(self, k: &CubicSpline, dx: f64) -> f64 {
        match self {
            KernelGradient::Thesis => 1.0,
            KernelGradient::Lattice => 1.0 / lattice_gradient_moment(k, dx),
            KernelGradient::Corrected => 1.0,
        }
    }
}

/// `−Σ_b V_b z_b² F(|x_b|)` over an infinite simple cubic lattice of spacing `dx` with
/// `V_b = 1/Σ_b W` (the particle volume at which the lattice sums to ρ0): the `zz` entry of the
/// gradient moment `−Σ_b V_b x_b ⊗ ∇W(x_b)`, 1 for an exact quadrature (0.981 at h = 1.2 Δx).
pub fn lattice_gradient_moment(k: &CubicSpline, dx: f64) -> f64 {
    let n = (k.support() / dx).ceil() as i64 + 1;
    let mut s = 0.0;
    for i in -n..=n {
        for j in -n..=n {
            for l in -n..=n {
                let z = l as f64 * dx;
                let r = (((i * i + j * j + l * l) as f64) * dx * dx).sqrt();
                s += z * z * k.f(r);
            }
        }
    }
    -s / k.lattice_sum(dx)
}

/// Eq. (5.17): `ρ̃_a = Σ_b m_b W_ab`.
pub fn summation(list: &NeighborList, pk: &PairKernel, m: &[f64], w0: f64, out: &mut [f64]) {
    out.par_iter_mut()
        .enumerate()
        .with_min_len(512)
        .with_max_len(PAR_ROWS)
        .for_each(|(a, o)| {
            let mut s = m[a] * w0;
            for e in list.range(a) {
                let w = pk.w[e];
                if w != 0.0 {
                    s += m[list.indices[e] as usize] * w;
                }
            }
            *o = s;
        });
}

/// Eq. (5.18): `ρ_a = Σ_b m_b W_ab / Σ_b (m_b/ρ̃_b) W_ab`, the Shepard-filtered density that
/// restores the partition of unity (5.19) near free surfaces and boundaries.
///
/// Rows with `need[a] == false` are not computed: they get `ρ̃_a` (callers pass a mask of the
/// particles whose filtered density is used; `None` computes all).
pub fn shepard(
    list: &NeighborList,
    pk: &PairKernel,
    m: &[f64],
    rho_tilde: &[f64],
    w0: f64,
    need: Option<&[bool]>,
    out: &mut [f64],
) {
    shepard_rows(list, pk, m, rho_tilde, w0, need, 0, out);
}

/// [`shepard`] for the rows `first..first + out.len()` (`out[i]` is row `first + i`).
#[allow(clippy::too_many_arguments)]
fn shepard_rows(
    list: &NeighborList,
    pk: &PairKernel,
    m: &[f64],
    rho_tilde: &[f64],
    w0: f64,
    need: Option<&[bool]>,
    first: usize,
    out: &mut [f64],
) {
    // V_b = m_b/ρ̃_b once per particle, not once per pair.
    let vol: Vec<f64> = m
        .par_iter()
        .zip(rho_tilde.par_iter())
        .with_min_len(4096)
        .map(|(m, r)| m / r)
        .collect();
    out.par_iter_mut()
        .enumerate()
        .with_min_len(512)
        .with_max_len(PAR_ROWS)
        .for_each(|(i, o)| {
            let a = first + i;
            if need.is_some_and(|n| !n[a]) {
                *o = rho_tilde[a];
                return;
            }
            let mut num = m[a] * w0;
            let mut den = vol[a] * w0;
            // every entry, without a branch on the support: outside it `W = 0` adds +0 to
            // the positive sums, which changes no bit
            let r = list.range(a);
            for (&b, &w) in list.indices[r.clone()].iter().zip(&pk.w[r]) {
                let b = b as usize;
                num += m[b] * w;
                den += vol[b] * w;
            }
            *o = num / den;
        });
}

/// `dρ_a/dt = Σ_b m_b (v_a − v_b)·∇_a W_ab` (Monaghan 1994) for the rows `0..out.len()`, every
/// gradient multiplied by `grad_scale` ([`KernelGradient::scale`]).
#[allow(clippy::too_many_arguments)]
pub fn continuity_rate(
    list: &NeighborList,
    pk: &PairKernel,
    x: &[[f64; 3]],
    bx: &DomainBox,
    v: &[[f64; 3]],
    m: &[f64],
    grad_scale: f64,
    out: &mut [f64],
) {
    out.par_iter_mut()
        .enumerate()
        .with_min_len(512)
        .with_max_len(PAR_ROWS)
        .for_each(|(a, o)| {
            let (xa, va) = (&x[a], v[a]);
            let mut s = 0.0;
            for (b, f) in pk.row(list, a) {
                let g = PairKernel::grad_of(f, xa, &x[b], bx);
                let vb = v[b];
                s += m[b]
                    * ((va[0] - vb[0]) * g[0] + (va[1] - vb[1]) * g[1] + (va[2] - vb[2]) * g[2]);
            }
            *o = grad_scale * s;
        });
}

/// Step 3(a) of Algorithm 1 with `density: continuity` (module docs): the interior densities
/// `rho[..n_int]` advance by `dt · dρ/dt` ([`continuity_rate`] with the velocities `v`, at the
/// current positions, plus the density diffusion term of [`diffusion_rate`] when `diffusion` is
/// given; it reads the densities `rho` before the update), the boundary rows `n_int..` get eq.
/// (5.18) ([`shepard`] with its `need` mask).
#[allow(clippy::too_many_arguments)]
pub fn continuity_update(
    list: &NeighborList,
    pk: &PairKernel,
    x: &[[f64; 3]],
    bx: &DomainBox,
    v: &[[f64; 3]],
    m: &[f64],
    rho_tilde: &[f64],
    w0: f64,
    need: Option<&[bool]>,
    grad_scale: f64,
    dt: f64,
    n_int: usize,
    diffusion: Option<&Diffusion>,
    rho: &mut [f64],
) {
    let mut rate = vec![0.0; n_int];
    continuity_rate(list, pk, x, bx, v, m, grad_scale, &mut rate);
    if let Some(d) = diffusion {
        diffusion_rate(list, pk, x, bx, m, rho, n_int, grad_scale, d, &mut rate);
    }
    let (int, bnd) = rho.split_at_mut(n_int);
    int.par_iter_mut()
        .zip(rate.par_iter())
        .with_min_len(4096)
        .for_each(|(r, d)| *r += dt * d);
    shepard_rows(list, pk, m, rho_tilde, w0, need, n_int, bnd);
}

/// Which density diffusion term (`density_diffusion_form`, see [`diffusion_rate`]).
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum DiffusionForm {
    /// Molteni & Colagrossi (2009) with the hydrostatic part subtracted (Fourtakas et al.
    /// 2019), DualSPHysics's default.
    #[default]
    Fourtakas,
    /// Antuono et al. (2010): the renormalised density gradients subtracted, so that the term
    /// vanishes for every linear density field, free-surface rows included.
    Antuono,
}

/// The density diffusion ("δ-SPH") term added to the continuity equation (module docs,
/// `density_diffusion`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Diffusion {
    /// Which form.
    pub form: DiffusionForm,
    /// δ (dimensionless; 0.1 is the usual value, DualSPHysics's default).
    pub delta: f64,
    /// The smoothing length h (m).
    pub h: f64,
    /// The reference sound speed c0 (m/s): the jammed sound speed at ρ0, `(γκ/ρ0)^½`.
    pub c0: f64,
    /// The reference density ρ0 of the hydrostatic part (kg/m³).
    pub rho0: f64,
    /// Gravity (m/s²), the body force whose hydrostatic density gradient is subtracted.
    pub gravity: [f64; 3],
}

/// Adds the density diffusion term of Molteni & Colagrossi (2009, Comput. Phys. Commun. 180,
/// "A simple procedure to improve the pressure evaluation in hydrodynamic context using the
/// SPH") with the hydrostatic part subtracted as Fourtakas et al. (2019, Comput. Fluids 190,
/// "Local uniform stencil (LUST) boundary condition for arbitrary 3-D boundaries in parallel
/// smoothed particle hydrodynamics (SPH) models") do, the DualSPHysics default, to the interior
/// rows of `out`:
///
/// `D_a = 2 δ h c0 Σ_b V_b [(ρ_b − ρ_a) − ρ^H_ba] (−F_ab)`, with `V_b = m_b/ρ0`, `F_ab` the
/// kernel gradient factor (`∇_a W_ab = F_ab (x_a − x_b)`, times `grad_scale`) and
/// `ρ^H_ba = ρ0 g·(x_b − x_a)/c0²`.
///
/// With `form: antuono` (Antuono et al. 2010, Comput. Phys. Commun. 181, "Free-surface flows
/// solved by means of SPH schemes with numerical diffusive terms", the δ-SPH scheme) there is no
/// hydrostatic part; instead each pair's term has `(⟨∇ρ⟩_a + ⟨∇ρ⟩_b)·∇_a W_ab` subtracted
/// ([`renormalised_gradient`]), which cancels the first term pair by pair for any linear field.
/// Without it the truncated sum at a free surface reads a linear field's gradient as a
/// Laplacian (the inconsistency that paper removes), so the Fourtakas form relaxes a pile whose
/// pressure grows with the depth below a sloping surface towards a fluid's level hydrostatic
/// state (measured in `validation.rs`).
///
/// `2 Σ_b V_b (ρ_b − ρ_a)(−F_ab)` is the standard SPH Laplacian of ρ (Brookshaw 1985's form),
/// so `D_a = δ h c0 ∇²(ρ − ρ^H)`: it vanishes for a uniform field and for the hydrostatic
/// profile, and relaxes a dilated particle towards the density its neighbours imply at its
/// depth, over about `Δx²/(δ h c0)` (8 ms for Δx = 1 cm, κ = 1e5, ρ0 = 1550).
///
/// Decisions:
/// - the volume is the reference one, `m_b/ρ0`, not the papers' `m_b/ρ_b`: in a weakly
///   compressible fluid the two agree to a fraction of a percent, but granular particles
///   separate (a stream through the orifice reaches ρ = 0.56 ρ0), and with `m_b/ρ_b` the
///   explicit term's coefficient grows as 1/ρ_b there: measured, the quick repose slab with
///   δ = 0.1 drove a falling particle's density negative (−0.0085 ρ0 at 2.66 s, then a CFL
///   breach); with `m_b/ρ0` the coefficient is bounded by its value on the full lattice, and the
///   pair terms stay antisymmetric (`Σ_a m_a D_a = 0`);
/// - `ρ^H_ba` is the first order of Fourtakas et al.'s `ρ0[(1 + ρ0 g z_ab/C_B)^{1/γ} − 1]`
///   (`C_B = ρ0 c0²/γ`): it is antisymmetric in the pair, so with `m_a D_a` summed over all
///   particles every pair cancels and `Σ_a m_a dρ_a/dt` is unchanged by the term; the
///   difference is `O((ρ0 g 2h/κ)²) ≈ 1e-5` of ρ0 over a kernel support here;
/// - only interior–interior pairs: boundary particles' densities are the wall's (reduced ρ0 or
///   extrapolated, [`crate::boundary`]) and would pull the layer next to a wall away from its
///   own density, as Fourtakas et al. also restrict the term to fluid pairs;
/// - the term changes densities only, so the pairwise antisymmetric momentum equation (5.20)
///   and momentum conservation are untouched.
#[allow(clippy::too_many_arguments)]
pub fn diffusion_rate(
    list: &NeighborList,
    pk: &PairKernel,
    x: &[[f64; 3]],
    bx: &DomainBox,
    m: &[f64],
    rho: &[f64],
    n_int: usize,
    grad_scale: f64,
    d: &Diffusion,
    out: &mut [f64],
) {
    let k = d.delta * d.h * d.c0 * grad_scale;
    let antuono = d.form == DiffusionForm::Antuono;
    let gh = if antuono {
        [0.0; 3]
    } else {
        d.gravity.map(|g| d.rho0 * g / (d.c0 * d.c0))
    };
    let inv_rho0 = 1.0 / d.rho0;
    let grad = if antuono {
        renormalised_gradient(list, pk, x, bx, m, rho, d.rho0, n_int)
    } else {
        Vec::new()
    };
    out[..n_int]
        .par_iter_mut()
        .enumerate()
        .with_min_len(512)
        .with_max_len(PAR_ROWS)
        .for_each(|(a, o)| {
            let ra = rho[a];
            let mut s = 0.0;
            for (b, f) in pk.row(list, a) {
                if b >= n_int {
                    continue;
                }
                // r = x_a − x_b, so g·(x_b − x_a) = −g·r and ∇_a W_ab = F r.
                let r = bx.separation(&x[a], &x[b]);
                let rho_h = -(gh[0] * r[0] + gh[1] * r[1] + gh[2] * r[2]);
                let mut t = -2.0 * ((rho[b] - ra) - rho_h) * f;
                if antuono {
                    let (ga, gb) = (grad[a], grad[b]);
                    t -= f
                        * ((ga[0] + gb[0]) * r[0]
                            + (ga[1] + gb[1]) * r[1]
                            + (ga[2] + gb[2]) * r[2]);
                }
                s += m[b] * inv_rho0 * t;
            }
            *o += k * s;
        });
}

/// The renormalised density gradient of Antuono et al. (2010) on the interior rows,
/// `⟨∇ρ⟩_a = M_a⁻¹ Σ_b V_b (ρ_b − ρ_a) ∇_a W_ab` with `M_a = Σ_b V_b (x_b − x_a) ⊗ ∇_a W_ab`
/// (symmetric for a radial kernel; `V_b = m_b/ρ0` as in [`diffusion_rate`]), over interior
/// neighbours: exact for a linear field wherever `M_a` is invertible. Decision: where
/// `det M_a < 0.1` the gradient is set to zero, which leaves Molteni & Colagrossi's term for
/// that row. `det M = 1` on a full lattice and about 1/8 for a particle on a plane free surface
/// (half its support), so the renormalisation covers the bulk and plane surfaces; edges,
/// corners and sparse particles (a falling stream) fall back. Measured: with the threshold at
/// 1e-2 the 1 cm repose slab (φ = 30°, β, δ = 0.1) ended in a CFL breach after 466 s of wall
/// time, while a near-singular `M_a` amplifies the correction term by `1/det`.
#[allow(clippy::too_many_arguments)]
fn renormalised_gradient(
    list: &NeighborList,
    pk: &PairKernel,
    x: &[[f64; 3]],
    bx: &DomainBox,
    m: &[f64],
    rho: &[f64],
    rho0: f64,
    n_int: usize,
) -> Vec<[f64; 3]> {
    let inv_rho0 = 1.0 / rho0;
    (0..n_int)
        .into_par_iter()
        .with_min_len(512)
        .with_max_len(PAR_ROWS)
        .map(|a| {
            let mut mm = [[0.0; 3]; 3];
            let mut s = [0.0; 3];
            for (b, f) in pk.row(list, a) {
                if b >= n_int {
                    continue;
                }
                let r = bx.separation(&x[a], &x[b]);
                let v = m[b] * inv_rho0;
                let dr = rho[b] - rho[a];
                for i in 0..3 {
                    // (x_b − x_a)_i (∇_a W)_j V = −r_i F r_j V.
                    for j in 0..3 {
                        mm[i][j] -= v * f * r[i] * r[j];
                    }
                    s[i] += v * dr * f * r[i];
                }
            }
            solve_sym3(&mm, s, 0.1).unwrap_or([0.0; 3])
        })
        .collect()
}

/// `M g = s` for a symmetric 3×3 `M` by Cramer's rule; `None` when `det M < min_det`.
fn solve_sym3(mm: &[[f64; 3]; 3], s: [f64; 3], min_det: f64) -> Option<[f64; 3]> {
    let c = |i: usize, j: usize| {
        let (i1, i2, j1, j2) = ((i + 1) % 3, (i + 2) % 3, (j + 1) % 3, (j + 2) % 3);
        mm[i1][j1] * mm[i2][j2] - mm[i1][j2] * mm[i2][j1]
    };
    let det = mm[0][0] * c(0, 0) + mm[0][1] * c(0, 1) + mm[0][2] * c(0, 2);
    if det.is_nan() || det < min_det {
        return None;
    }
    // The inverse is the transposed cofactor matrix over det (M symmetric: cofactors too).
    Some([0, 1, 2].map(|i| (c(0, i) * s[0] + c(1, i) * s[1] + c(2, i) * s[2]) / det))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbors::CellList;

    /// A 12³ lattice (Δx = 1 cm, ρ0 = 1550, the actor's mass `ρ0/Σ W`), not periodic, its list and
    /// kernel values, and the indices of the particles with a full kernel support (3 spacings
    /// or more from every face).
    /// Positions, masses, list, kernel values, box, kernel, full-support rows.
    type Lattice = (
        Vec<[f64; 3]>,
        Vec<f64>,
        NeighborList,
        PairKernel,
        DomainBox,
        CubicSpline,
        Vec<usize>,
    );

    fn lattice() -> Lattice {
        let (n, dx) = (12usize, 0.01);
        let k = CubicSpline::new(1.2 * dx);
        let bx = DomainBox {
            lo: [0.0; 3],
            hi: [n as f64 * dx; 3],
            periodic: [false; 3],
        };
        let (mut x, mut inner) = (Vec::new(), Vec::new());
        for i in 0..n {
            for j in 0..n {
                for l in 0..n {
                    if [i, j, l].iter().all(|&c| (3..n - 3).contains(&c)) {
                        inner.push(x.len());
                    }
                    x.push([
                        (i as f64 + 0.5) * dx,
                        (j as f64 + 0.5) * dx,
                        (l as f64 + 0.5) * dx,
                    ]);
                }
            }
        }
        let m = vec![1550.0 / k.lattice_sum(dx); x.len()];
        let mut cells = CellList::new(bx, k.support()).unwrap();
        cells.bin(&x);
        let list = NeighborList::build(&cells, k.support());
        let mut pk = PairKernel::default();
        pk.compute(&list, &x, &bx, &k);
        (x, m, list, pk, bx, k, inner)
    }

    /// Uniform compression `v = −ε (x − x_c)`: `dρ/dt = −ρ ∇·v = 3 ε ρ0` exactly. With the
    /// kernel's own gradient the lattice quadrature gives `3 ε ρ0 M` (M the lattice moment,
    /// 0.981); with `kernel_gradient: lattice` the analytic rate to round-off (1e-12). A uniform
    /// flow `v = U` gives `dρ/dt = 0` (Galilean invariance) on every particle, surface included.
    #[test]
    fn continuity_rate_of_uniform_compression_and_uniform_flow() {
        let (x, m, list, pk, bx, k, inner) = lattice();
        let (eps, xc) = (2.0, 0.06);
        let v: Vec<[f64; 3]> = x.iter().map(|p| p.map(|c| -eps * (c - xc))).collect();
        let moment = lattice_gradient_moment(&k, 0.01);
        assert!((moment - 0.981).abs() < 5e-4, "lattice moment {moment}");
        let exact = 3.0 * eps * 1550.0;
        for (kg, want) in [
            (KernelGradient::Thesis, exact * moment),
            (KernelGradient::Lattice, exact),
        ] {
            let mut rate = vec![0.0; x.len()];
            continuity_rate(&list, &pk, &x, &bx, &v, &m, kg.scale(&k, 0.01), &mut rate);
            for &a in &inner {
                assert!(
                    (rate[a] / want - 1.0).abs() < 1e-12,
                    "{kg:?}: particle {a} rate {} against {want}",
                    rate[a]
                );
            }
        }
        let u = vec![[0.3, -0.2, 0.7]; x.len()];
        let mut rate = vec![1.0; x.len()];
        continuity_rate(&list, &pk, &x, &bx, &u, &m, 1.0, &mut rate);
        assert!(rate.iter().all(|r| r.abs() < 1e-9 * exact), "uniform flow");
    }

    /// The density diffusion term ([`diffusion_rate`]) on the lattice: zero for a uniform field
    /// and for the hydrostatic profile `ρ0 (1 + g·x/c0²)` on every row (surface rows included:
    /// each pair's bracket vanishes), `δ h c0 ∇²ρ = δ h c0 · 2A` for `ρ = ρ0 + A (z − z_c)²` on
    /// the full-support rows with `kernel_gradient: lattice` (the lattice moment divided out, the
    /// volumes the reference ones: exact to round-off, 1e-9), and `Σ_a m_a D_a = 0` for an
    /// arbitrary field (pairwise antisymmetry, to round-off).
    #[test]
    fn diffusion_vanishes_on_uniform_and_hydrostatic_fields_and_is_a_laplacian() {
        let (x, m, list, pk, bx, k, inner) = lattice();
        let n = x.len();
        let scale = KernelGradient::Lattice.scale(&k, 0.01);
        let d = Diffusion {
            form: DiffusionForm::Fourtakas,
            delta: 0.1,
            h: 0.012,
            c0: 9.84,
            rho0: 1550.0,
            gravity: [1.5, 0.0, -9.81],
        };
        let rate = |rho: &[f64], d: &Diffusion| {
            let mut out = vec![0.0; n];
            diffusion_rate(&list, &pk, &x, &bx, &m, rho, n, scale, d, &mut out);
            out
        };
        // Scale of one pair's term for a 1 % density difference.
        let unit = 2.0 * d.delta * d.h * d.c0 * 15.5 / (0.01 * 0.01);
        let flat = Diffusion {
            gravity: [0.0; 3],
            ..d
        };
        assert!(rate(&vec![1600.0; n], &flat).iter().all(|r| *r == 0.0));
        let hydro: Vec<f64> = x
            .iter()
            .map(|p| {
                let gx: f64 = (0..3).map(|c| d.gravity[c] * p[c]).sum();
                d.rho0 * (1.0 + gx / (d.c0 * d.c0))
            })
            .collect();
        let r = rate(&hydro, &d);
        assert!(
            r.iter().all(|r| r.abs() < 1e-9 * unit),
            "hydrostatic: {:e}",
            r.iter().fold(0.0f64, |a, b| a.max(b.abs()))
        );
        let (zc, a2) = (0.06, 1550.0 * 1e-4 / (0.06 * 0.06));
        let quad: Vec<f64> = x
            .iter()
            .map(|p| 1550.0 + a2 * (p[2] - zc) * (p[2] - zc))
            .collect();
        let r = rate(&quad, &flat);
        let want = d.delta * d.h * d.c0 * 2.0 * a2;
        for &i in &inner {
            assert!(
                (r[i] / want - 1.0).abs() < 1e-9,
                "row {i}: {} against {want}",
                r[i]
            );
        }
        let wavy: Vec<f64> = x
            .iter()
            .map(|p| 1550.0 * (1.0 + 0.01 * (37.0 * p[0] + 11.0 * p[1] * p[2]).sin()))
            .collect();
        let r = rate(&wavy, &d);
        let total: f64 = (0..n).map(|i| m[i] * r[i]).sum();
        let size: f64 = (0..n).map(|i| (m[i] * r[i]).abs()).sum();
        assert!(total.abs() < 1e-12 * size, "Σ m D = {total:e} of {size:e}");
    }

    /// The Antuono et al. (2010) form ([`DiffusionForm::Antuono`]): zero for a linear field on
    /// the bulk and plane-face rows (where the Fourtakas form without gravity is not: its
    /// truncated sum reads the gradient as a Laplacian there), zero at leading order
    /// for a quadratic field on the full-support rows (the term is of fourth order there; its
    /// value below 1e-3 of the Laplacian form's `2 δ h c0 A`), and it restores a single
    /// particle 2 % below its uniform neighbours at least half as fast as the Laplacian form.
    #[test]
    fn antuono_diffusion_vanishes_on_linear_fields_and_restores_a_spike() {
        let (x, m, list, pk, bx, k, inner) = lattice();
        let n = x.len();
        let scale = KernelGradient::Lattice.scale(&k, 0.01);
        let d = Diffusion {
            form: DiffusionForm::Antuono,
            delta: 0.1,
            h: 0.012,
            c0: 9.84,
            rho0: 1550.0,
            gravity: [0.0, 0.0, -9.81],
        };
        let fourtakas = Diffusion {
            form: DiffusionForm::Fourtakas,
            gravity: [0.0; 3],
            ..d
        };
        let rate = |rho: &[f64], d: &Diffusion| {
            let mut out = vec![0.0; n];
            diffusion_rate(&list, &pk, &x, &bx, &m, rho, n, scale, d, &mut out);
            out
        };
        let unit = 2.0 * d.delta * d.h * d.c0 * 15.5 / (0.01 * 0.01);
        let linear: Vec<f64> = x
            .iter()
            .map(|p| 1550.0 + 300.0 * p[0] - 200.0 * p[1] + 500.0 * p[2])
            .collect();
        let worst = |r: &[f64]| r.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        // Rows whose neighbours all have det M ≥ 0.1 (at most one face within two kernel
        // supports, 4.8 Δx): the bulk and the plane faces. Edge and corner rows fall back to the
        // Laplacian form, and so their neighbours' pair terms do not cancel.
        let near = |c: f64| c < 0.048 || 0.12 - c < 0.048;
        let face_or_inner: Vec<usize> = (0..n)
            .filter(|&i| x[i].iter().filter(|&&c| near(c)).count() <= 1)
            .collect();
        let ra = rate(&linear, &d);
        let worst_rows = face_or_inner
            .iter()
            .fold(0.0f64, |a, &i| a.max(ra[i].abs()));
        assert!(
            worst_rows < 1e-9 * unit,
            "antuono, linear: {worst_rows:e} on {} rows",
            face_or_inner.len()
        );
        let rf = rate(&linear, &fourtakas);
        assert!(
            worst(&rf) > 1e-2 * unit,
            "fourtakas, linear: {:e}",
            worst(&rf)
        );
        let (zc, a2) = (0.06, 1550.0 * 1e-4 / (0.06 * 0.06));
        let quad: Vec<f64> = x
            .iter()
            .map(|p| 1550.0 + a2 * (p[2] - zc) * (p[2] - zc))
            .collect();
        let rq = rate(&quad, &d);
        let laplacian = d.delta * d.h * d.c0 * 2.0 * a2;
        for &i in &inner {
            assert!(rq[i].abs() < 1e-3 * laplacian, "row {i}: {}", rq[i]);
        }
        let mut spike = vec![1550.0; n];
        let a = inner[inner.len() / 2];
        spike[a] = 0.98 * 1550.0;
        let (sa, sf) = (rate(&spike, &d)[a], rate(&spike, &fourtakas)[a]);
        assert!(
            sf > 0.0 && sa > 0.5 * sf,
            "spike: antuono {sa}, fourtakas {sf}"
        );
    }

    /// [`continuity_update`] advances the interior rows by `Δt dρ/dt` and gives the other rows
    /// the Shepard density of [`shepard`].
    #[test]
    fn continuity_update_advances_interior_and_filters_the_rest() {
        let (x, m, list, pk, bx, k, _) = lattice();
        let v: Vec<[f64; 3]> = x.iter().map(|p| [-p[0], 0.5 * p[1], 0.0]).collect();
        let w0 = k.w(0.0);
        let mut rt = vec![0.0; x.len()];
        summation(&list, &pk, &m, w0, &mut rt);
        let mut sh = vec![0.0; x.len()];
        shepard(&list, &pk, &m, &rt, w0, None, &mut sh);
        let mut rate = vec![0.0; x.len()];
        continuity_rate(&list, &pk, &x, &bx, &v, &m, 1.0, &mut rate);
        let n_int = x.len() / 2;
        let mut rho = vec![1600.0; x.len()];
        let dt = 1e-3;
        continuity_update(
            &list, &pk, &x, &bx, &v, &m, &rt, w0, None, 1.0, dt, n_int, None, &mut rho,
        );
        for a in 0..x.len() {
            let want = if a < n_int {
                1600.0 + dt * rate[a]
            } else {
                sh[a]
            };
            assert_eq!(rho[a].to_bits(), want.to_bits(), "row {a}");
        }
    }

    /// The continuity density is state: a snapshot restores it and the run repeats bit for bit;
    /// a layer falling onto its floor compresses (ρ > ρ0 at its bottom) and every interior density
    /// stays finite.
    #[test]
    fn continuity_density_is_restored_by_a_snapshot() {
        use crate::{SphGranular, SphGranularParams};
        use grainflow_runtime::{Actor, Time};
        let mut p = SphGranularParams::new(0.01, [0.08, 0.08, 0.08], [0.08, 0.08, 0.04]);
        p.periodic = [true, true, false];
        p.strain_rate_floor = 5.0;
        p.density = DensityModel::Continuity;
        let mut a = SphGranular::new(p).unwrap();
        let n = a.n_interior();
        assert!(
            a.densities()[..n].iter().all(|&r| r == 1550.0),
            "ρ starts at ρ0"
        );
        a.run_to(Time::from_secs(0.01)).unwrap();
        let snap = a.snapshot().unwrap();
        a.run_to(Time::from_secs(0.03)).unwrap();
        let bits = |a: &SphGranular| {
            let r: Vec<u64> = a.densities().iter().map(|x| x.to_bits()).collect();
            let x: Vec<u64> = a
                .positions()
                .iter()
                .flatten()
                .map(|x| x.to_bits())
                .collect();
            (r, x)
        };
        let first = bits(&a);
        let rho_max = a.densities()[..n].iter().cloned().fold(0.0, f64::max);
        assert!(
            rho_max > 1550.0 && rho_max.is_finite(),
            "compressed: {rho_max}"
        );
        a.restore(&snap).unwrap();
        a.run_to(Time::from_secs(0.03)).unwrap();
        assert_eq!(first, bits(&a));
    }
}
