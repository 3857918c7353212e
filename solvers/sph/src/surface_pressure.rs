//! The friction pressure floor (`surface_pressure: layer_weight`), an option beyond the thesis
//! (default `thesis`: off).
//!
//! ## The problem
//!
//! Eq. (5.4)'s yield stress is `μp + c` with `p` of eq. (5.5), which is zero for every `ρ ≤ ρ0`
//! (the jamming law carries no tension). At a free surface the SPH density of the first particle
//! layer is below ρ0 for two numerical reasons: the summation density of eq. (5.18) lacks the
//! kernel mass outside the material (the Shepard filter leaves the settled layer's surface
//! 4.3 % below ρ0, see [`crate::density`]), and under `density: continuity` a particle that
//! dilated while flowing keeps `ρ < ρ0` after it lands. Either way the surface layer gets
//! `p = 0`, no yield stress, and with `c = 0` it slides frictionlessly: measured, 63–99 % of the
//! kinetic energy of the repose piles is in such particles, and every particle of the front 1 %
//! of the collapsing column has `p = 0` ([`crate::validation::repose_checks`],
//! [`crate::collapse`]).
//!
//! ## The continuum value (derivation)
//!
//! In the continuum the pressure under a free surface inclined at θ grows from zero as
//! `p(z) = ρ0 |g| cosθ z` with the depth `z` normal to the surface. A particle of the first
//! layer stands for the material within `Δx/2` of its centre; the pressure at its centre is that
//! of the material above it, `ρ0 |g| cosθ Δx/2` (the weight per area of the half layer above the
//! centre), and the mean over its own layer is the same. The discretisation reports zero. The
//! floor puts back the continuum value, taken at θ = 0 (so it needs no surface normal):
//!
//! `p_f = max(p, p_floor)`, `p_floor = ρ0 |g| Δx/2`,
//!
//! for the friction part only: `p_f` replaces `p` in the yield stress `μp + c` of eqs. (5.3),
//! (5.4) (and the elastic model's cap, [`crate::sub_yield`]) and in the viscous step condition
//! that follows from it; the pressure of eq. (5.5) in the momentum equation (5.20) is unchanged,
//! so a layer's hydrostatic pressure (check 1) is unchanged. On a slope θ the floor is
//! `1/cosθ` above the continuum value (+15 % at 30°). Deeper particles have `p > p_floor`, where
//! the floor does nothing.
//!
//! What it does and does not change: on an infinite slope the shear stress at depth `z` is
//! `ρ0 |g| z sinθ cosθ`, the strength `μ max(ρ0 |g| z cos²θ, p_floor)`; the floor only raises
//! the strength of the top half layer, so the slope still fails at `tanθ = μ` below it (the
//! angle of repose is set by the bulk), while the surface layer, which eq. (5.4) as discretised
//! makes frictionless, gets the friction of its own weight. In the language of cohesion it is a
//! cohesion `μ p_floor` confined to particles that would otherwise carry none, with length scale
//! `μ p_floor/(ρ0 |g|) = μ Δx/2`, which vanishes under refinement. It is zero without gravity.
//!
//! ## Under refinement (session 21)
//!
//! With `ℓ = Δx` the floor is a different model at each spacing: the friction of the dilated
//! (`p = 0`) particles of a flow, which the floor alone supplies, halves with Δx. On check 5's
//! Table 5.5 column the runout then grows under refinement without converging, 0.2873 /
//! 0.3087 / 0.3394 m at Δx = 1 / 0.5 / 0.25 cm (the last at 0.75 s, stopped;
//! [`crate::collapse::resolution_checks`]).
//! `surface_pressure_length: ℓ` fixes the length in metres, so the floor is part of the
//! model, `ρ0 |g| ℓ/2` at every spacing (at `ℓ ≠ Δx` no longer the surface layer's own weight:
//! a material strength of the loose particles, the cohesion-like `μ ρ0 |g| ℓ/2`). With ℓ = 1 cm
//! the runouts are 0.2873 / 0.2926 / 0.3093 m: half the growth, not all of it; something else
//! in the model still depends on Δx. Decision: the default stays `ℓ = Δx` (the continuum value
//! of the derivation above; checks 2 and 4 run it), and check 5's resolution study holds ℓ at
//! its coarsest spacing, so that it refines one model.
//!
//! ## "Connected" particles
//!
//! A particle that flies free must stay frictionless (eq. 5.3 has no stress without neighbours
//! anyway, but a few grains thrown off a flow should not get the weight of a layer). The floor
//! applies to interior particles whose raw kernel sum (eq. 5.17, boundary particles included)
//! is at least [`CONNECTED_KERNEL_SUM`] ρ0. Lattice values at h = 1.2 Δx (computed): full
//! support 1.000, a flat face 0.792, an edge 0.625, a cube corner 0.491, a one-particle sheet
//! 0.583, a particle sitting alone on a flat face 0.393, a line 0.332, a lone particle 0.184.
//! The threshold 0.45 admits the surface layer (faces, edges, corners; a sheet on a floor) and
//! not single particles, strings or a lone particle rolling on a surface. Boundary particles
//! keep the thesis's pressure.
//!
//! ## Measured (2026-12-21, loaded; commands in `README.md` and the docs cited)
//!
//! - Check 2, quick slab, φ = 30°: on the Shepard density the floor alone does not bring the
//!   pile with β to rest (25.43°, 3.5e-3 J/m³ at 4 s, the fastest particles at the orifice lip);
//!   on the continuity density ([`crate::validation::layer_weight_model`]) both piles reach rest,
//!   with β at 27.39° in 2.98 s, without β at 24.45° in 5.96 s (both about 0.6° outside the
//!   tolerances; the slab's surface layer is 2 cm thick). The 1 cm slab with β: 29.90°, drained,
//!   pile KE 1.2e-4 J/m³ at 3.5 s but rising again to 1.5–2e-3 J/m³ (not at rest by 6 s);
//!   without the floor 0.114 J/m³ at 4 s; without β 27.55°, 2.1e-4 J/m³ at 6 s after an
//!   avalanche at 4.5–5 s ([`crate::validation::repose_checks`]).
//! - Check 5: the column's runout from κ = 1e5 to 1e6 at 2 s changes by +0.9 % (+33.7 % without
//!   the floor), the height by +3.4 % ([`crate::collapse::stiffness_checks`]).
//! - Check 1: the settled layer's pressure table is unchanged (the floor is not in eq. 5.5);
//!   check 6 in the same model: creep over 0.5 s 5.1e-7 m (6.0e-7 m without).

use serde::{Deserialize, Serialize};

/// The pressure in the yield stress (see the module docs).
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum SurfacePressure {
    /// Eq. (5.5)'s `p` in eqs. (5.3)/(5.4): zero at a free surface below ρ0.
    #[default]
    Thesis,
    /// `max(p, ρ0 |g| ℓ/2)` for connected interior particles (ℓ = Δx unless
    /// `surface_pressure_length` sets it).
    LayerWeight,
}

/// Least raw kernel sum (eq. 5.17) over ρ0 of a particle the floor applies to.
pub const CONNECTED_KERNEL_SUM: f64 = 0.45;

/// The friction pressure of one evaluation: the floor and the connection threshold.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrictionPressure {
    /// `p_floor` (Pa); 0 when off.
    floor: f64,
    /// `CONNECTED_KERNEL_SUM ρ0` (kg/m³).
    connected: f64,
}

impl FrictionPressure {
    /// The floor `ρ0 |g| ℓ/2` for `layer_weight` (`length` = ℓ: Δx or
    /// `surface_pressure_length`), none for `thesis`.
    pub fn new(
        mode: SurfacePressure,
        rho0: f64,
        gravity: [f64; 3],
        length: f64,
    ) -> FrictionPressure {
        let g =
            (gravity[0] * gravity[0] + gravity[1] * gravity[1] + gravity[2] * gravity[2]).sqrt();
        FrictionPressure {
            floor: match mode {
                SurfacePressure::Thesis => 0.0,
                SurfacePressure::LayerWeight => 0.5 * rho0 * g * length,
            },
            connected: CONNECTED_KERNEL_SUM * rho0,
        }
    }

    /// `p_floor` (Pa), 0 when off.
    pub fn floor(&self) -> f64 {
        self.floor
    }

    /// The pressure in the yield stress of an interior particle with pressure `p` (eq. 5.5)
    /// and raw kernel sum `kernel_sum` (eq. 5.17).
    #[inline]
    pub fn of(&self, p: f64, kernel_sum: f64) -> f64 {
        if kernel_sum >= self.connected {
            p.max(self.floor)
        } else {
            p
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_is_the_half_layer_weight_for_connected_particles_only() {
        let g = [0.0, 0.0, -9.81];
        let f = FrictionPressure::new(SurfacePressure::LayerWeight, 1550.0, g, 0.02);
        let floor = 0.5 * 1550.0 * 9.81 * 0.02;
        assert!((f.floor() - floor).abs() < 1e-12);
        // A flat-face particle (kernel sum 0.792 ρ0) with p = 0 gets the floor; deeper particles
        // keep their larger p; a lone particle (0.184 ρ0) stays frictionless.
        assert_eq!(f.of(0.0, 0.792 * 1550.0), floor);
        assert_eq!(f.of(1000.0, 1550.0), 1000.0);
        assert_eq!(f.of(0.0, 0.184 * 1550.0), 0.0);
        // Off, or without gravity: the thesis's p.
        let off = FrictionPressure::new(SurfacePressure::Thesis, 1550.0, g, 0.02);
        assert_eq!(off.of(0.0, 1550.0), 0.0);
        let free = FrictionPressure::new(SurfacePressure::LayerWeight, 1550.0, [0.0; 3], 0.02);
        assert_eq!(free.of(0.0, 1550.0), 0.0);
    }
}
