//! The Hertzian contact law of thesis ch. 4.3.1 (LAMMPS `gran/hertz/history` form).
//!
//! With `R* = sqrt(R_i R_j / (R_i + R_j))` (the thesis' definition: the square root of the effective
//! radius), overlap `δ`, `m_eff = m_i m_j / (m_i + m_j)` and the conventions of [`crate::model`]:
//!
//! - mechanical normal force  `F_n^m = R* k_n δ^{3/2}`,
//! - viscous normal force     `F_n^v = -sqrt(δ) R* m_eff γ_n v_n` (opposes the normal relative
//!   velocity `v_n`, negative while approaching), `F_n = F_n^m + F_n^v`,
//! - tangential force         `F_t^m = -sqrt(δ) R* k_t Δs`, `F_t = F_t^m` capped at `μ_p |F_n|`,
//!   `Δs` frozen while sliding ([`crate::model::tangential`]).
//!
//! `k_n`, `k_t` are in force per area (Pa), independent of grain size; `k_t = k_n / 2` by default;
//! `γ_n` is in 1/(m·s) and sets a velocity-dependent restitution (Fig. 4.3b).

use super::{ContactLaw, PairCoef};

#[derive(Clone, Copy, Debug, Default)]
pub struct Hertz;

impl ContactLaw for Hertz {
    #[inline(always)]
    fn normal_and_kt(&self, c: &PairCoef, delta: f64, vn: f64, meff: f64, reff: f64) -> (f64, f64) {
        // sqrt(δ) R* = sqrt(δ R_eff)
        let s = (delta * reff).sqrt();
        (s * (c.kn * delta - meff * c.damp * vn), s * c.kt)
    }

    /// `∫ R* k_n δ^{3/2} dδ = (2/5) R* k_n δ^{5/2}`.
    fn normal_energy(&self, c: &PairCoef, delta: f64, reff: f64) -> f64 {
        0.4 * reff.sqrt() * c.kn * delta * delta * delta.sqrt()
    }

    /// `dF_n^m/dδ = (3/2) R* k_n sqrt(δ)`, tangential `sqrt(δ) R* k_t`.
    fn stiffness(&self, c: &PairCoef, delta: f64, reff: f64) -> (f64, f64) {
        let s = (delta * reff).sqrt();
        (1.5 * c.kn * s, c.kt * s)
    }
}

/// Duration of an undamped Hertz collision `m_eff δ'' = -R* k_n δ^{3/2}` at impact speed `v`:
/// `t_c = 2 I δ_max / v` with `δ_max = (5 m_eff v² / (4 R* k_n))^{2/5}` and
/// `I = ∫_0^1 (1 - x^{5/2})^{-1/2} dx = (2/5) B(2/5, 1/2)`.
pub fn contact_duration(kn: f64, meff: f64, reff: f64, v: f64) -> f64 {
    let k = reff.sqrt() * kn;
    let dmax = (5.0 * meff * v * v / (4.0 * k)).powf(0.4);
    2.0 * beta_integral() * dmax / v
}

/// `(2/5) B(2/5, 1/2) = (2/5) Γ(2/5) Γ(1/2) / Γ(9/10)`.
pub fn beta_integral() -> f64 {
    0.4 * (ln_gamma(0.4) + ln_gamma(0.5) - ln_gamma(0.9)).exp()
}

/// Lanczos approximation (g = 7, 9 terms) of `ln Γ(x)` for `x > 0`; relative error ~1e-15.
pub fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // reflection
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = G[0];
    let t = x + 7.5;
    for (k, g) in G.iter().enumerate().skip(1) {
        a += g / (x + k as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

#[cfg(test)]
mod tests {
    #[test]
    fn gamma_values() {
        // Γ(1/2) = sqrt(π), Γ(5) = 24
        assert!((super::ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-13);
        assert!((super::ln_gamma(5.0) - 24f64.ln()).abs() < 1e-13);
        // (2/5) B(2/5, 1/2) by a midpoint rule on x = 1 - u², which removes the singularity:
        // ∫_0^1 (1-x^{5/2})^{-1/2} dx = ∫_0^1 2u (1-(1-u²)^{5/2})^{-1/2} du
        let n = 200_000;
        let mut s = 0.0;
        for k in 0..n {
            let u = (k as f64 + 0.5) / n as f64;
            let x: f64 = 1.0 - u * u;
            s += 2.0 * u / (1.0 - x.powf(2.5)).sqrt();
        }
        s /= n as f64;
        assert!((s - super::beta_integral()).abs() < 1e-6, "{s}");
    }
}
