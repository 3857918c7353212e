//! The rate- and dilation-dependent friction law of Hurley (2015) ch. 5.2 and the viscoplastic
//! stress it enters:
//!
//! - eq. (5.7): `μ = μ_l + (μ_h − μ_l)/(D*/‖D‖ + 1) + β`;
//! - eq. (5.8): `β = ½ tr(D)/‖D‖`, clamped to `[0, 0.5]` as in every example of ch. 5.4
//!   (switchable off, then `β = 0`; option `dilation_strain`: the ratio relaxed over a shear
//!   strain along each particle's path before the clamp, [`FrictionLaw::dilation_strain`]);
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
    /// `ε_β` (option `dilation_strain`; none: eq. 5.8 as printed). With a value, β is the
    /// clamp of a dilation ratio `r̄` carried by each particle and relaxed towards the
    /// instantaneous `r = ½ tr D/‖D‖_reg` over the shear strain `ε_β`:
    /// `dr̄/dt = (r − r̄) ‖D‖_reg / ε_β`, advanced over a step `Δt` exactly for frozen `r`,
    /// `r̄ ← r + (r̄ − r) exp(−‖D‖_reg Δt / ε_β)`, then `β = clamp(r̄, 0, 0.5)`.
    ///
    /// Why (a decision, issue 4): ch. 5.3.4 warns that β computed from the SPH field of D picks
    /// up its temporal and spatial fluctuations, and that averaged over a steady flow it is not
    /// zero — the clamp keeps the positive half of a zero-mean noise, so where ‖D‖ is small the
    /// same noise in tr D adds more friction and slows the flow further. It proposes giving β
    /// its own source-decay evolution over strain; this is the simplest such law whose source
    /// is eq. (5.8)'s ratio itself, so a sustained dilation gives eq. (5.8)'s β after a strain
    /// of a few `ε_β`, and fluctuations faster than that average out before the clamp.
    #[serde(default)]
    pub dilation_strain: Option<f64>,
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
    /// Evaluates ‖D‖, β and the rate part of μ for a strain-rate tensor (eq. 5.8's
    /// instantaneous β, whatever [`FrictionLaw::dilation_strain`] says).
    #[inline]
    pub fn state(&self, d: &Sym) -> FrictionState {
        self.state_relaxed(d, None).0
    }

    /// [`FrictionLaw::state`] with β from the relaxed dilation ratio of
    /// [`FrictionLaw::dilation_strain`] when it is set and a previous ratio and step `(r̄, Δt)`
    /// are given. Returns the state and the new ratio `r̄` (the instantaneous ratio when there
    /// is nothing to relax; 0 without dilation).
    #[inline]
    pub fn state_relaxed(&self, d: &Sym, prev: Option<(f64, f64)>) -> (FrictionState, f64) {
        let dnorm = norm(d);
        let dnorm_reg = dnorm.max(self.strain_rate_floor);
        let ratio = if self.dilation {
            let r = 0.5 * trace(d) / dnorm_reg;
            match (self.dilation_strain, prev) {
                (Some(eps), Some((rbar, dt))) => r + (rbar - r) * (-dnorm_reg * dt / eps).exp(),
                _ => r,
            }
        } else {
            0.0
        };
        let state = FrictionState {
            dnorm,
            dnorm_reg,
            beta: ratio.clamp(0.0, BETA_CLAMP),
            mu_rate: self.rate_part(dnorm_reg),
        };
        (state, ratio)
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
            dilation_strain: None,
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

    /// The relaxed ratio (option `dilation_strain`): under a steady D it approaches eq. (5.8)'s
    /// ratio as `1 − exp(−γ/ε_β)` over the shear strain γ = ‖D‖ t (to round-off, whatever the
    /// step), and a dilation that flips sign every step averages out before the clamp.
    #[test]
    fn relaxed_dilation_follows_the_strain() {
        let f = FrictionLaw {
            dilation_strain: Some(0.1),
            ..law(true)
        };
        let d = [0.1, 0.0, 0.0, 0.0, 2.0, 0.0];
        let (target, dnorm) = (0.5 * 0.1 / norm(&d), norm(&d));
        for steps in [10usize, 1000] {
            let dt = 0.05 / steps as f64;
            let mut r = 0.0;
            let mut beta = 0.0;
            for _ in 0..steps {
                let (st, next) = f.state_relaxed(&d, Some((r, dt)));
                (r, beta) = (next, st.beta);
            }
            let expect = target * (1.0 - (-dnorm * 0.05 / 0.1).exp());
            assert!(
                (r - expect).abs() < 1e-14 && beta == r,
                "{steps}: {r} vs {expect}"
            );
        }
        // ±tr D alternating every step: the instantaneous β is 0 or ½ tr D/‖D‖ (mean half of
        // it); the relaxed ratio stays within one step's increment of zero.
        let (mut r, mut mean_inst, mut max_rel) = (0.0f64, 0.0, 0.0f64);
        let n = 2000;
        for k in 0..n {
            let e = if k % 2 == 0 { 0.5 } else { -0.5 };
            let dk = [e, 0.0, 0.0, 0.0, 2.0, 0.0];
            mean_inst += f.state(&dk).beta / n as f64;
            let (st, next) = f.state_relaxed(&dk, Some((r, 1e-4)));
            r = next;
            max_rel = max_rel.max(st.beta);
        }
        assert!(mean_inst > 0.05, "{mean_inst}");
        assert!(max_rel < 1e-3, "{max_rel}");
        // Without the option, or without a previous ratio, it is eq. (5.8).
        assert_eq!(
            law(true).state_relaxed(&d, Some((0.3, 1.0))).0.beta,
            f.state(&d).beta
        );
        assert_eq!(f.state_relaxed(&d, None).0.beta, f.state(&d).beta);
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
