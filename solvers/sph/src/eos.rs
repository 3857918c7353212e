//! The jamming equation of state, eq. (5.5), and its bulk modulus, eq. (5.6).
//!
//! `p = κ((ρ/ρ0)^γ − 1)` for `ρ ≥ ρ0`, `0` below (no tension); `K = ρ dp/dρ = γ κ (ρ/ρ0)^γ` for
//! `ρ ≥ ρ0`, which is eq. (5.6) for the thesis's `γ = 3/2` (jamming transition).

use serde::{Deserialize, Serialize};

/// The exponent of the granular equation of state (ch. 5.2.2).
pub const GAMMA_GRANULAR: f64 = 1.5;

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct JammingEos {
    /// κ (Pa)
    pub kappa: f64,
    /// γ (1)
    pub gamma: f64,
}

impl JammingEos {
    /// Eq. (5.5).
    #[inline]
    pub fn pressure(&self, rho: f64, rho0: f64) -> f64 {
        if rho >= rho0 {
            let r = rho / rho0;
            self.kappa * (self.pow(r) - 1.0)
        } else {
            0.0
        }
    }

    /// Eq. (5.6), `K = ρ dp/dρ`.
    #[inline]
    pub fn bulk_modulus(&self, rho: f64, rho0: f64) -> f64 {
        if rho >= rho0 {
            self.gamma * self.kappa * self.pow(rho / rho0)
        } else {
            0.0
        }
    }

    /// Eq. (5.5) inverted on its jammed branch: the density `ρ0 (1 + p/κ)^{1/γ}` that carries
    /// the pressure `p ≥ 0` (`ρ0` for `p ≤ 0`).
    #[inline]
    pub fn density(&self, p: f64, rho0: f64) -> f64 {
        if p > 0.0 {
            rho0 * (1.0 + p / self.kappa).powf(1.0 / self.gamma)
        } else {
            rho0
        }
    }

    /// Bulk sound speed `c = (K/ρ)^½` of the jammed state, evaluated at `max(ρ, ρ0)`: a particle
    /// below ρ0 carries no pressure but can jam within one step, so its step is bounded by the
    /// sound speed it will have on contact (a decision; eq. 5.28 leaves `c_a` undefined there).
    #[inline]
    pub fn jammed_sound_speed(&self, rho: f64, rho0: f64) -> f64 {
        let r = rho.max(rho0);
        (self.bulk_modulus(r, rho0) / r).sqrt()
    }

    /// Sound speed `c = (K/ρ)^½` at the particle's own density: zero below ρ0 (eq. 5.6).
    #[inline]
    pub fn sound_speed(&self, rho: f64, rho0: f64) -> f64 {
        if rho < rho0 {
            0.0
        } else {
            self.jammed_sound_speed(rho, rho0)
        }
    }

    #[inline]
    fn pow(&self, r: f64) -> f64 {
        if self.gamma == 1.5 {
            r * r.sqrt()
        } else {
            r.powf(self.gamma)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pressure_and_bulk_modulus() {
        let eos = JammingEos {
            kappa: 1e5,
            gamma: GAMMA_GRANULAR,
        };
        let rho0 = 1550.0;
        assert_eq!(eos.pressure(rho0, rho0), 0.0);
        assert_eq!(eos.pressure(0.9 * rho0, rho0), 0.0);
        // K = ρ dp/dρ against a central difference (eq. 5.6), relative 1e-7.
        let rho = 1.02 * rho0;
        let e = 1e-4;
        let k_fd = rho * (eos.pressure(rho + e, rho0) - eos.pressure(rho - e, rho0)) / (2.0 * e);
        let k = eos.bulk_modulus(rho, rho0);
        assert!((k_fd - k).abs() < 1e-7 * k, "{k_fd} vs {k}");
        // Eq. (5.6) literally: 3/2 κ (ρ/ρ0)^{3/2}.
        assert!((k - 1.5 * 1e5 * 1.02f64.powf(1.5)).abs() < 1e-9 * k);
        // The inverse: density(pressure(ρ)) = ρ on the jammed branch, ρ0 at p = 0.
        let p = eos.pressure(rho, rho0);
        assert!((eos.density(p, rho0) - rho).abs() < 1e-12 * rho);
        assert_eq!(eos.density(0.0, rho0), rho0);
    }
}
