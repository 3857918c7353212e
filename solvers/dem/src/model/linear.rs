//! Linear spring-dashpot normal force with a linear tangential spring and Coulomb slider
//! (the contact law of the ch. 2.4 oedometer, `k_n = k_t = 67.5 kN/mm`).
//!
//! Normal force on `i` along `n_ij` (positive repulsive, conventions in [`crate::model`]):
//!
//! `F_n = k_n δ - c_n v_n`,  `c_n = 2 ζ sqrt(k_n m_eff)`,  `m_eff = m_i m_j / (m_i + m_j)`,
//!
//! a damped linear oscillator in `δ` whose coefficient of restitution is
//! `e = exp(-π ζ / sqrt(1 - ζ²))` (ζ may be given through `e`: `ζ = -ln e / sqrt(π² + ln² e)`).
//!
//! Tangential: `F_t = -k_t Δs`, `|F_t| <= μ_p |F_n|`, `Δs` frozen while sliding
//! ([`crate::model::tangential`]). In 2D all stiffnesses and forces are per unit thickness.

use super::{ContactLaw, PairCoef};

#[derive(Clone, Copy, Debug, Default)]
pub struct Linear;

impl ContactLaw for Linear {
    #[inline(always)]
    fn normal_and_kt(
        &self,
        c: &PairCoef,
        delta: f64,
        vn: f64,
        meff: f64,
        _reff: f64,
    ) -> (f64, f64) {
        let cn = 2.0 * c.damp * (c.kn * meff).sqrt();
        (c.kn * delta - cn * vn, c.kt)
    }

    /// `k_n δ² / 2`.
    fn normal_energy(&self, c: &PairCoef, delta: f64, _reff: f64) -> f64 {
        0.5 * c.kn * delta * delta
    }

    fn stiffness(&self, c: &PairCoef, _delta: f64, _reff: f64) -> (f64, f64) {
        (c.kn, c.kt)
    }
}

/// Damping ratio ζ giving restitution `e` in (0, 1]: `ζ = -ln e / sqrt(π² + ln² e)`.
pub fn damping_ratio_for_restitution(e: f64) -> f64 {
    let l = e.ln();
    -l / (std::f64::consts::PI * std::f64::consts::PI + l * l).sqrt()
}

/// Restitution of the linear model: `e = exp(-π ζ / sqrt(1 - ζ²))` for `ζ < 1`, zero otherwise.
pub fn restitution(zeta: f64) -> f64 {
    if zeta >= 1.0 {
        0.0
    } else {
        (-std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt()).exp()
    }
}
