//! The rate- and dilation-dependent friction law of Hurley (2015) ch. 5.2 and the viscoplastic
//! stress it enters:
//!
//! - eq. (5.7): `μ = μ_l + (μ_h − μ_l)/(D*/‖D‖ + 1) + β`;
//! - eq. (5.8): `β = ½ tr(D)/‖D‖`, clamped to `[0, 0.5]` as in every example of ch. 5.4
//!   (switchable off, then `β = 0`);
//! - eq. (5.3): `σ = −p I + (μ p + c) D/‖D‖`, with cohesion `c`.
//!
//! ## Regularisation of ‖D‖ → 0 (a decision)
//!
//! Eq. (5.3) is singular at `‖D‖ = 0` (a yield stress). Everywhere `‖D‖` appears in a
//! denominator (eqs. 5.3, 5.7, 5.8) it is replaced by `‖D‖_reg = max(‖D‖, D_min)`. Below `D_min`
//! the material is a Newtonian fluid of effective viscosity `η = (μp + c)/D_min` (with the
//! thesis's `D = L + Lᵀ`, `τ = η D`); above it the law is unchanged. `D_min` is the parameter
//! `strain_rate_floor` (default 1 s⁻¹, see [`DEFAULT_STRAIN_RATE_FLOOR`]).
//!
//! Its effect on a pile that should be static: at rest the deviatoric stress vanishes, so a
//! shear stress `τ < μp + c` is carried only by creep at `‖D‖ = D_min τ/(μp + c)`; a layer on a
//! plane inclined below its friction angle creeps at `D_min tanθ/μ` (checked in
//! [`crate::validation::run_incline_creep`]: −1.4 % at D_min = 1 s⁻¹, −1.2 % at 2 s⁻¹). A flat
//! pile (τ = 0) is unaffected.
//!
//! ## Viscous step condition (a correction of eq. 5.28)
//!
//! The third condition of eq. (5.28), `Δt ≤ 0.125 h² ρ/(μp + c)`, has units of s², so it cannot
//! be right as printed. The viscous condition it refers to (Morris et al. 1997) is
//! `Δt ≤ 0.125 h²/ν` with the kinematic viscosity `ν = η/ρ`; with the effective viscosity of
//! eq. (5.3), `η = (μp + c)/‖D‖_reg`, it reads
//!
//! `Δt ≤ 0.125 ρ h² ‖D‖_reg / (μp + c)`,
//!
//! which equals the printed expression, numerically in SI units, when `‖D‖_reg = 1 s⁻¹`: the
//! default `D_min = 1 s⁻¹` therefore reproduces the thesis's step at rest, and flowing regions
//! (`‖D‖ > D_min`) get a longer step. A smaller `D_min` means less creep of a pile below yield
//! (creep rate `≈ D_min τ/(μp + c)`) and a proportionally shorter step.
//!
//! Both costs (creep below yield, the viscous step of a resting bed) are removed by the
//! selectable elastic sub-yield model of [`crate::sub_yield`] (`sub_yield: elastic`), which keeps
//! this law's yield stress `μp + c` and drops the regularised viscosity.

use crate::kinematics::{norm, trace, Sym};
use serde::{Deserialize, Serialize};

/// Upper clamp of β (ch. 5.2.3: `0 ≤ β ≤ 0.5`).
pub const BETA_CLAMP: f64 = 0.5;

/// Default `D_min` of the regularisation, 1 s⁻¹ (see the module docs).
pub const DEFAULT_STRAIN_RATE_FLOOR: f64 = 1.0;

/// Coefficient of the viscous step condition (Morris et al. 1997; eq. 5.28's 0.125).
pub const VISCOUS_STEP_COEFF: f64 = 0.125;

/// Parameters of eqs. (5.7)-(5.8) and the regularisation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrictionLaw {
    /// μ_l, friction at low strain rates.
    pub mu_l: f64,
    /// μ_h, asymptotic friction at high strain rates.
    pub mu_h: f64,
    /// D* (s⁻¹), the strain-rate scale.
    pub d_star: f64,
    /// Whether β of eq. (5.8) is included.
    pub dilation: bool,
    /// D_min (s⁻¹) of the regularisation.
    pub strain_rate_floor: f64,
}

/// What the friction law gives one particle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrictionState {
    /// ‖D‖ (unregularised), s⁻¹.
    pub dnorm: f64,
    /// ‖D‖_reg = max(‖D‖, D_min).
    pub dnorm_reg: f64,
    /// β of eq. (5.8), clamped (0 when dilation is off).
    pub beta: f64,
    /// The rate-dependent part of eq. (5.7) (its first two terms).
    pub mu_rate: f64,
}

impl FrictionLaw {
    /// Evaluates ‖D‖, β and the rate part of μ for a strain-rate tensor.
    #[inline]
    pub fn state(&self, d: &Sym) -> FrictionState {
        let dnorm = norm(d);
        let dnorm_reg = dnorm.max(self.strain_rate_floor);
        let beta = if self.dilation {
            (0.5 * trace(d) / dnorm_reg).clamp(0.0, BETA_CLAMP)
        } else {
            0.0
        };
        FrictionState {
            dnorm,
            dnorm_reg,
            beta,
            mu_rate: self.rate_part(dnorm_reg),
        }
    }

    /// First two terms of eq. (5.7).
    #[inline]
    pub fn rate_part(&self, dnorm_reg: f64) -> f64 {
        if self.mu_h == self.mu_l {
            self.mu_l
        } else {
            self.mu_l + (self.mu_h - self.mu_l) / (self.d_star / dnorm_reg + 1.0)
        }
    }
}

/// The scalar `s` of eq. (5.3) written as `σ = −p I + s D`, `s = (μp + c)/‖D‖_reg`.
#[inline]
pub fn shear_coefficient(mu: f64, p: f64, cohesion: f64, dnorm_reg: f64) -> f64 {
    (mu * p + cohesion) / dnorm_reg
}

/// The corrected viscous step condition (see the module docs), `∞` when `μp + c = 0`.
#[inline]
pub fn viscous_step(rho: f64, h: f64, dnorm_reg: f64, mu: f64, p: f64, cohesion: f64) -> f64 {
    let y = mu * p + cohesion;
    if y > 0.0 {
        VISCOUS_STEP_COEFF * rho * h * h * dnorm_reg / y
    } else {
        f64::INFINITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn law(dilation: bool) -> FrictionLaw {
        FrictionLaw {
            mu_l: 0.268,
            mu_h: 0.577,
            d_star: 20.0,
            dilation,
            strain_rate_floor: 1e-3,
        }
    }

    #[test]
    fn rate_dependence_of_eq_5_7() {
        let f = law(false);
        // Simple shear at ‖D‖ = D*: μ = (μ_l + μ_h)/2 exactly.
        let s = f.state(&[0.0, 0.0, 0.0, 0.0, 20.0, 0.0]);
        assert!((s.dnorm - 20.0).abs() < 1e-14);
        assert!((s.mu_rate - 0.5 * (0.268 + 0.577)).abs() < 1e-15);
        // Limits: ‖D‖ ≪ D* → μ_l, ‖D‖ ≫ D* → μ_h (to first order in the ratio).
        assert!((f.rate_part(1e-6) - 0.268).abs() < 0.309 * 1e-6 / 20.0 * 1.01);
        assert!((f.rate_part(2e7) - 0.577).abs() < 0.309 * 20.0 / 2e7 * 1.01);
    }

    #[test]
    fn dilation_is_clamped() {
        let f = law(true);
        // Isotropic expansion: β = ½ · 6ε/(√6 ε) = √6/2 ≈ 1.22 → clamped to 0.5.
        let e = 0.3;
        assert_eq!(
            f.state(&[2.0 * e, 2.0 * e, 2.0 * e, 0.0, 0.0, 0.0]).beta,
            0.5
        );
        // Compaction: β < 0 → 0.
        assert_eq!(f.state(&[-0.2, 0.0, 0.0, 0.0, 0.0, 0.0]).beta, 0.0);
        // Shear plus a small dilation: β = ½ tr D/‖D‖.
        let d = [0.1, 0.0, 0.0, 0.0, 2.0, 0.0];
        let s = f.state(&d);
        let expect = 0.5 * 0.1 / (0.5 * (0.01 + 8.0f64)).sqrt();
        assert!((s.beta - expect).abs() < 1e-15);
        assert_eq!(law(false).state(&d).beta, 0.0);
    }

    #[test]
    fn yield_stress_magnitude_is_mu_p_plus_c() {
        // Eq. (5.4): ‖τ‖ = μp + c when ‖D‖ ≥ D_min.
        let d = [0.3, -0.1, 0.0, 0.7, -0.2, 0.4];
        let f = law(false);
        let st = f.state(&d);
        let s = shear_coefficient(0.5, 2000.0, 100.0, st.dnorm_reg);
        let tau = d.map(|x| s * x);
        assert!((norm(&tau) - (0.5 * 2000.0 + 100.0)).abs() < 1e-9);
        // Viscous step: dimensionally ρ h² ‖D‖/(μp + c) in seconds.
        let dt = viscous_step(1550.0, 0.012, 1.0, 0.5, 1500.0, 0.0);
        assert!((dt - 0.125 * 1550.0 * 0.012 * 0.012 / 750.0).abs() < 1e-18);
    }
}
