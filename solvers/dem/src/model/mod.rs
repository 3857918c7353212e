//! Contact models, one small module each, chosen by name (`model: linear | hertz`).
//!
//! Every model is a `Copy` kernel struct implementing [`ContactLaw`]: pure functions of the
//! contact's overlap and relative velocity, monomorphised into the force loop (one `match` per
//! step on [`Model`], no virtual call per contact).
//!
//! Conventions shared by all models (thesis ch. 4.3.1):
//! - `n = n_ij` is the unit vector from the centre of `j` to the centre of `i`; for a wall contact
//!   `j` is the wall and `n` its normal pointing into the particles;
//! - the overlap is `δ = r_i + r_j - |x_i - x_j| > 0` while in contact;
//! - `v_n = (v_i - v_j + ω-terms) · n` is the normal relative velocity (negative while approaching);
//! - the normal force on `i` is `F_n n` with `F_n > 0` repulsive; by default it is not clamped
//!   at zero, so damping can make it slightly attractive just before separation (as in the
//!   thesis' law); `limit_damping: true` clamps it ([`LimitDamping`]);
//! - `Δs` is the accumulated tangential displacement (history), kept in the tangent plane; the
//!   tangential force on `i` is `F_t = -k_t^eff Δs`, capped at `μ |F_n|` with `Δs` frozen while
//!   sliding (see [`tangential`]).

pub mod hertz;
pub mod linear;

use crate::geom::{axpy, dot, norm, scale, sub};
use serde::{Deserialize, Serialize};

/// Coefficients of one pair of materials (or a material and a wall).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairCoef {
    /// Normal stiffness: N/m (linear; N/m² per unit thickness in 2D) or Pa (Hertz).
    pub kn: f64,
    /// Tangential stiffness, same unit as `kn`.
    pub kt: f64,
    /// Damping: ratio ζ (linear, dimensionless) or γ_n (Hertz, 1/(m·s)).
    pub damp: f64,
    /// Coulomb friction coefficient μ_p.
    pub mu: f64,
}

/// A contact law: normal force and tangential stiffness of one contact.
pub trait ContactLaw: Copy + Send + Sync {
    /// Normal force `F_n` (positive repulsive) and effective tangential stiffness `k_t^eff`
    /// (so that `F_t^m = -k_t^eff Δs`), for overlap `delta > 0`, normal relative velocity `vn`,
    /// effective mass `meff` and effective radius `reff = r_i r_j / (r_i + r_j)`.
    fn normal_and_kt(&self, c: &PairCoef, delta: f64, vn: f64, meff: f64, reff: f64) -> (f64, f64);

    /// Linearised normal and tangential stiffness at overlap `delta` (for the stable step).
    fn stiffness(&self, c: &PairCoef, delta: f64, reff: f64) -> (f64, f64);

    /// Elastic energy of the normal spring at overlap `delta`, `∫_0^δ F_n^m dδ` (J; J/m in 2D).
    fn normal_energy(&self, c: &PairCoef, delta: f64, reff: f64) -> f64;
}

/// LAMMPS' `limit_damping` keyword for any law: the total normal force (elastic + viscous) is
/// clamped at `F_n >= 0`, so a damped contact never pulls its grains together as they separate
/// (thesis ch. 4.3.1 and ch. 2.4 write the unclamped sum; GEM's inference assumes `f_n >= 0`).
/// The Coulomb limit `μ |F_n|` then uses the clamped force; stiffness and elastic energy are the
/// wrapped law's. Off by default ([`with_law`]), so the thesis' law is unchanged.
///
/// Decision: the clamp is `if F_n < 0 { 0 }`, not `F_n.max(0)`, so a NaN force stays NaN and the
/// step reports the instability instead of hiding it.
#[derive(Clone, Copy, Debug, Default)]
pub struct LimitDamping<L>(pub L);

impl<L: ContactLaw> ContactLaw for LimitDamping<L> {
    #[inline(always)]
    fn normal_and_kt(&self, c: &PairCoef, delta: f64, vn: f64, meff: f64, reff: f64) -> (f64, f64) {
        let (f, kt) = self.0.normal_and_kt(c, delta, vn, meff, reff);
        (if f < 0.0 { 0.0 } else { f }, kt)
    }

    fn stiffness(&self, c: &PairCoef, delta: f64, reff: f64) -> (f64, f64) {
        self.0.stiffness(c, delta, reff)
    }

    fn normal_energy(&self, c: &PairCoef, delta: f64, reff: f64) -> f64 {
        self.0.normal_energy(c, delta, reff)
    }
}

/// Evaluates `$body` with `$law` bound to the kernel of `$model` (a [`Model`]), wrapped in
/// [`LimitDamping`] when `$limit` is true: one `match` per pass, each arm monomorphised.
macro_rules! with_law {
    ($model:expr, $limit:expr, |$law:ident| $body:expr) => {
        match ($model, $limit) {
            ($crate::model::Model::Linear, false) => {
                let $law = $crate::model::linear::Linear;
                $body
            }
            ($crate::model::Model::Linear, true) => {
                let $law = $crate::model::LimitDamping($crate::model::linear::Linear);
                $body
            }
            ($crate::model::Model::Hertz, false) => {
                let $law = $crate::model::hertz::Hertz;
                $body
            }
            ($crate::model::Model::Hertz, true) => {
                let $law = $crate::model::LimitDamping($crate::model::hertz::Hertz);
                $body
            }
        }
    };
}
pub(crate) use with_law;

/// The contact model selected by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Model {
    Linear,
    Hertz,
}

impl Model {
    pub fn name(self) -> &'static str {
        match self {
            Model::Linear => "linear",
            Model::Hertz => "hertz",
        }
    }
}

/// Result of the tangential update of one contact.
pub struct Tangential<const D: usize> {
    /// Tangential force on `i`.
    pub ft: [f64; D],
    /// Whether the Coulomb slider is active.
    pub sliding: bool,
}

/// Tangential spring with a Coulomb slider (ch. 4.3.1), shared by all models.
///
/// 1. The stored history `Δs` is projected onto the current tangent plane and rescaled to keep its
///    length (the contact frame rotates with the pair).
/// 2. Trial: `Δs' = Δs + v_t dt`, `F_t' = -k_t^eff Δs'`.
/// 3. If `|F_t'| <= μ |F_n|` the contact sticks: `Δs ← Δs'`, `F_t = F_t'`. Otherwise it slides:
///    `F_t = μ |F_n| F_t' / |F_t'|` and `Δs ← -F_t / k_t^eff`, the displacement at the Coulomb
///    limit.
///
/// Decision on "Δs is frozen when grains are sliding" (ch. 4.3.1): the history does not grow
/// while sliding, and it is held *at* the limit (as LAMMPS' `gran/hertz/history` rescales its
/// shear history). Keeping the older, smaller-or-larger `Δs` instead leaves a spring stretched
/// beyond the limit once `|F_n|` falls; when the slip then reverses the capped force still
/// points along the motion and friction does positive work (measured in the simple-shear cell:
/// a negative sliding dissipation and an energy balance off by 24 %). With the limit value,
/// `|F_t|² / (2 k_t^eff)` is the spring's energy in every state.
#[inline(always)]
pub fn tangential<const D: usize>(
    hist: &mut [f64; D],
    n: &[f64; D],
    vt: &[f64; D],
    dt: f64,
    kt_eff: f64,
    mu: f64,
    fn_abs: f64,
) -> Tangential<D> {
    let s = rotate_history(hist, n);
    let (trial, ft_trial) = tangential_trial(&s, vt, dt, kt_eff);
    let lim = mu * fn_abs;
    if dot(&ft_trial, &ft_trial) <= lim * lim {
        *hist = trial;
        Tangential {
            ft: ft_trial,
            sliding: false,
        }
    } else {
        let (ft, h) = tangential_slide(&ft_trial, lim, kt_eff, &s);
        *hist = h;
        Tangential { ft, sliding: true }
    }
}

/// Step 1 of [`tangential`]: the history `Δs` projected onto the tangent plane of `n` and
/// rescaled to its old length (a zero history stays zero; one normal to the plane becomes zero).
/// Branch-free: the DEM pair pass runs it over a batch of contacts as one vectorised loop.
#[inline(always)]
pub fn rotate_history<const D: usize>(hist: &[f64; D], n: &[f64; D]) -> [f64; D] {
    let old2 = dot(hist, hist);
    let p = sub(hist, &scale(n, dot(hist, n)));
    let p2 = dot(&p, &p);
    let fac = (old2 / p2).sqrt();
    let (keep, pos) = (old2 > 0.0, p2 > 0.0);
    let mut s = [0.0; D];
    for k in 0..D {
        let r = if pos { p[k] * fac } else { 0.0 };
        s[k] = if keep { r } else { hist[k] };
    }
    s
}

/// Step 2 of [`tangential`] from the rotated history `s`: the trial displacement and force
/// `(Δs', F_t')`. The contact sticks when `|F_t'|² <= (μ |F_n|)²`.
#[inline(always)]
pub fn tangential_trial<const D: usize>(
    s: &[f64; D],
    vt: &[f64; D],
    dt: f64,
    kt_eff: f64,
) -> ([f64; D], [f64; D]) {
    let trial = axpy(s, dt, vt);
    (trial, scale(&trial, -kt_eff))
}

/// Step 3 of [`tangential`] for a sliding contact: the force capped at `lim = μ |F_n|` and the
/// history at the Coulomb limit (the rotated history `s` kept when `k_t^eff = 0`).
#[inline(always)]
pub fn tangential_slide<const D: usize>(
    ft_trial: &[f64; D],
    lim: f64,
    kt_eff: f64,
    s: &[f64; D],
) -> ([f64; D], [f64; D]) {
    let f = norm(ft_trial);
    let ft = scale(ft_trial, lim / f);
    let h = if kt_eff > 0.0 {
        scale(&ft, -1.0 / kt_eff)
    } else {
        *s
    };
    (ft, h)
}
