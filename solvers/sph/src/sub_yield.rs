//! The elastic sub-yield option (`sub_yield: elastic`), a departure from the thesis's
//! rigid-viscoplastic law made selectable next to it.
//!
//! ## Why (a decision)
//!
//! Eq. (5.3) gives every moving particle the full yield stress `(μp + c) D/‖D‖`; below yield
//! the stress is indeterminate. The thesis's law must be regularised at `‖D‖ → 0`
//! ([`crate::hurley2015_friction`]: a Newtonian fluid of viscosity `(μp + c)/D_min` below
//! `D_min`), so a slope below its friction angle creeps at `D_min τ/(μp + c)` and never reaches
//! the rest criterion of ch. 5.4.1, and the viscous step `ρ h² D_min/(μp + c)` is what limits a
//! resting bed. With an elastic deviatoric stress below yield a pile can carry its shear stress
//! without moving, and there is no viscosity, hence no viscous step (the step is the sound
//! condition with the P-wave speed). Above yield the stress magnitude is the thesis's eq. (5.4)
//! `‖τ‖ = μp + c` with μ of eq. (5.7) (β of eq. 5.8 included), so flowing material follows the
//! same yield criterion (its direction follows the elastic trial stress rather than `D`: the
//! classical elastic–perfectly-plastic return, as in Bui et al. 2008 for SPH soils).
//!
//! ## The model
//!
//! - Deviatoric stress `τ` per particle, rate form with the Jaumann (co-rotational) rate:
//!   `τ̇ = G D' + W τ − τ W`, `W = ½(L − Lᵀ)`, `D' = D − ⅓ tr(D) I` (the thesis's `D = L + Lᵀ`,
//!   twice the strain rate, so `G D'` is the usual `2G ε̇'`), integrated over each step with the
//!   velocity gradient of Algorithm 1 step 3(c), which is evaluated at `v^{n+1/2}`, the mean
//!   velocity over the step.
//! - Shear modulus `G = 3K(1 − 2ν)/(2(1 + ν))` with `K` the bulk modulus of eq. (5.6) at the
//!   jammed density `max(ρ, ρ0)` and ν = `poisson_ratio` (default 0.3, a choice for sand).
//! - Return to the yield surface after each update: `τ ← τ min(1, (μp + c)/‖τ‖)`, with the
//!   thesis's norm `‖τ‖ = (½ τ:τ)^½` of eq. (5.4). With `p = 0` and `c = 0` (loose material) the
//!   stress is zero, as in eq. (5.3).
//! - The pressure stays eq. (5.5)'s `p`: `σ = −p I + τ`. Unlike eq. (5.3), whose `D` carries a
//!   trace (a bulk viscosity `(μp + c)/‖D‖`), `τ` is traceless; volumetric motion is damped only
//!   by the artificial viscosity if it is on.
//! - Interior–boundary pairs with `basal_friction` use `τ` capped at `μ_b p + c` instead
//!   (`basal_cap: norm`, the default), or the shear traction on the wall's plane capped at
//!   `μ_b σ_n + c` (`traction`), or that and the stored `τ` of the particles next to the wall
//!   capped the same way (`interface`, the validation model's; see [`BasalCap`]).

use crate::kinematics::{Mat, Sym};

/// `G = 3K(1 − 2ν)/(2(1 + ν))`.
#[inline]
pub fn shear_modulus(bulk: f64, nu: f64) -> f64 {
    1.5 * bulk * (1.0 - 2.0 * nu) / (1.0 + nu)
}

/// `‖τ‖ = (½ τ:τ)^½` (eq. 5.4's norm; also [`crate::kinematics::norm`]).
#[inline]
pub fn stress_norm(t: &Sym) -> f64 {
    crate::kinematics::norm(t)
}

/// One Jaumann-rate elastic update `τ + Δt (G D' + W τ − τ W)` from the velocity gradient `l`.
// Inlined into the strain-rate loop of `granular.rs`: called out of line, `&l` makes the
// compiler keep that loop's nine velocity-gradient sums in memory (the whole step −15 %,
// measured against 7fb0f9b).
#[inline(always)]
pub fn elastic_update(tau: &Sym, l: &Mat, g: f64, dt: f64) -> Sym {
    let d = crate::kinematics::strain_rate(l);
    let tr3 = (d[0] + d[1] + d[2]) / 3.0;
    // W = ½(L − Lᵀ): w01, w02, w12.
    let w01 = 0.5 * (l[0][1] - l[1][0]);
    let w02 = 0.5 * (l[0][2] - l[2][0]);
    let w12 = 0.5 * (l[1][2] - l[2][1]);
    let w = [[0.0, w01, w02], [-w01, 0.0, w12], [-w02, -w12, 0.0]];
    let t = [
        [tau[0], tau[3], tau[4]],
        [tau[3], tau[1], tau[5]],
        [tau[4], tau[5], tau[2]],
    ];
    // (W τ − τ W)_ij = Σ_k W_ik τ_kj − τ_ik W_kj (symmetric since W is skew).
    let rot =
        |i: usize, j: usize| -> f64 { (0..3).map(|k| w[i][k] * t[k][j] - t[i][k] * w[k][j]).sum() };
    [
        tau[0] + dt * (g * (d[0] - tr3) + rot(0, 0)),
        tau[1] + dt * (g * (d[1] - tr3) + rot(1, 1)),
        tau[2] + dt * (g * (d[2] - tr3) + rot(2, 2)),
        tau[3] + dt * (g * d[3] + rot(0, 1)),
        tau[4] + dt * (g * d[4] + rot(0, 2)),
        tau[5] + dt * (g * d[5] + rot(1, 2)),
    ]
}

/// The Coulomb cap of a wall's basal friction on the elastic stress `tau` (option `basal_cap:
/// traction`): the shear traction of `tau` on the wall plane of normal axis `k`, `(τ_kj)_{j≠k}`,
/// scaled down to `μ_b σ_n + c`, with `σ_n = p − τ_kk` the compressive normal stress on the
/// plane (zero if tensile); the other four components unchanged. So a stress whose traction on
/// the wall lies inside the Coulomb cone reaches the wall's pairs as it is, whatever its normal
/// deviator; [`cap`] with `μ_b p` instead scales the whole deviator, and in a settled layer
/// (σ_xx ≈ K0 σ_zz, ‖τ‖ ≈ 0.5 p) it cuts the wall pairs' stress below the particle's own for
/// any μ_b under ‖τ‖/p, leaving the bottom layer an unbalanced force (see `validation`,
/// `explore_tilted_layer`).
#[inline]
pub fn cap_traction(tau: &Sym, k: usize, mu: f64, p: f64, c: f64) -> Sym {
    // Sym = [xx, yy, zz, xy, xz, yz]: the shear components of row k
    let (i, j) = match k {
        0 => (3, 4),
        1 => (3, 5),
        _ => (4, 5),
    };
    let s = (tau[i] * tau[i] + tau[j] * tau[j]).sqrt();
    // c ≥ 0 (validated), so lim ≥ 0 and s > lim means s > 0
    let lim = mu * (p - tau[k]).max(0.0) + c;
    let mut t = *tau;
    if s > lim {
        t[i] *= lim / s;
        t[j] *= lim / s;
    }
    t
}

/// How the basal friction `μ_b` caps the elastic stress an interior particle shows a wall's
/// boundary particles (and a boundary particle's own stress).
#[derive(Clone, Copy, Debug, Default, serde::Deserialize, serde::Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum BasalCap {
    /// [`cap`] at `μ_b p + c`: the whole deviator scaled, as the bulk's cap at `μ p + c`.
    #[default]
    Norm,
    /// [`cap_traction`]: the shear traction on the wall plane within `μ_b σ_n + c`.
    Traction,
    /// As `Traction`, and the stored stress of the interface layer, the interior particles
    /// within Δx of a wall's plane that have that wall's particles among their neighbours,
    /// capped the same way on that plane, when `basal_friction` is set: traction continuity at
    /// the wall, the material on it carries no more shear on the wall's plane than the wall
    /// can take.
    ///
    /// Why (session 19): with `Traction` a collapsed column still crept. The wall particles'
    /// artificial velocity (eqs. 5.23-5.24) mirrors a no-slip wall, so a bottom layer that
    /// slides has a large velocity gradient and its own elastic shear stress climbs to the
    /// bulk's `μ p`. In the symmetric momentum sum a particle's own stress acts through
    /// `Σ_b m_b ∇W_ab`, which for a wall neighbour points down and for the neighbours above
    /// points up: with the wall pairs capped at `μ_b σ_n` and the others not, the particle's
    /// own stress leaves it a net forward shear force `(μ − μ_b) p · Σ_above m_b ∂W/∂z`, in the
    /// direction it slides, and it keeps sliding. Capping the stored stress removes that
    /// imbalance; the layer above then carries the difference, as the continuum does.
    /// Only the first layer: capping every particle with a wall neighbour (the second layer
    /// too, whose wall pairs sit near the kernel's edge) leaves a gated a = 2 grit column
    /// jittering at 1e-4–4e-4 J/m³ at 2–3 s (bottom particles at 2–3 mm/s); the first layer
    /// alone brings it to rest (4e-6 J/m³ at 2.5 s).
    Interface,
}

/// `τ min(1, yield/‖τ‖)`; zero when `yield ≤ 0`.
#[inline]
pub fn cap(tau: &Sym, yield_stress: f64) -> Sym {
    if yield_stress <= 0.0 {
        return [0.0; 6];
    }
    let n = stress_norm(tau);
    if n > yield_stress {
        let s = yield_stress / n;
        tau.map(|x| x * s)
    } else {
        *tau
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn traction_cap_scales_the_wall_shear_only_and_keeps_a_stress_inside_the_cone() {
        // A K0 state with a shear on the floor (k = 2): σ_n = p − τ_zz = 1000 − (−200) = 1200,
        // traction (τ_xz, τ_yz) = (300, 400), |t| = 500.
        let tau = [100.0, 100.0, -200.0, 50.0, 300.0, 400.0];
        // μ_b = 0.5: limit 600 > 500, unchanged (the norm cap at μ_b p = 500 would scale it)
        assert_eq!(cap_traction(&tau, 2, 0.5, 1000.0, 0.0), tau);
        assert!(stress_norm(&tau) > 500.0 && cap(&tau, 500.0) != tau);
        // μ_b = 0.25: limit 300, the traction scaled by 0.6, the rest as it was
        let t = cap_traction(&tau, 2, 0.25, 1000.0, 0.0);
        let want = [100.0, 100.0, -200.0, 50.0, 180.0, 240.0];
        for (a, b) in t.iter().zip(&want) {
            assert!((a - b).abs() < 1e-12, "{t:?}");
        }
        // on a wall of normal x the traction is (τ_xy, τ_xz) = (50, 300), σ_n = 1000 − 100
        let t = cap_traction(&tau, 0, 0.1, 1000.0, 0.0);
        let f = 90.0 / (50f64 * 50.0 + 300.0 * 300.0).sqrt();
        assert!((t[3] - 50.0 * f).abs() < 1e-12 && (t[4] - 300.0 * f).abs() < 1e-12);
        assert_eq!((t[0], t[1], t[2], t[5]), (100.0, 100.0, -200.0, 400.0));
        // a tensile normal stress leaves only the cohesion
        let t = cap_traction(&[0.0, 0.0, 2000.0, 0.0, 10.0, 0.0], 2, 0.5, 1000.0, 4.0);
        assert!((t[4] - 4.0).abs() < 1e-12);
    }

    #[test]
    fn simple_shear_loads_elastically_then_yields_at_mu_p() {
        // v_x = γ̇ z: D_xz = γ̇, so τ_xz grows at G γ̇ (the thesis's D is 2ε̇: 2G ε̇_xz), the
        // normal components stay zero to first order; capped at ‖τ‖ = |τ_xz| = μp.
        let (g, gd, dt) = (1e6, 2.0, 1e-6);
        let mut l = [[0.0; 3]; 3];
        l[0][2] = gd;
        let mut tau = [0.0; 6];
        for _ in 0..100 {
            tau = cap(&elastic_update(&tau, &l, g, dt), 1e9);
        }
        assert!(
            (tau[4] - g * gd * 100.0 * dt).abs() < 1e-6 * tau[4],
            "{tau:?}"
        );
        // Jaumann rotation: W_xz = γ̇/2 turns τ_xz into normal stresses at second order.
        assert!(tau[0].abs() < 1e-3 * tau[4] && (tau[0] + tau[2]).abs() < 1e-12 * tau[4]);
        let y = 50.0;
        let t2 = cap(&tau, y);
        assert!((stress_norm(&t2) - y).abs() < 1e-12 * y);
        assert_eq!(cap(&tau, 0.0), [0.0; 6]);
        // ν = 0.5 is incompressible: G = 0; ν = 0 gives G = 1.5 K.
        assert_eq!(shear_modulus(2.0, 0.5), 0.0);
        assert!((shear_modulus(2.0, 0.0) - 3.0).abs() < 1e-15);
    }

    #[test]
    fn rigid_rotation_rotates_the_stress_without_changing_its_norm() {
        // L skew (rigid rotation about y at ω): D = 0, τ only rotates, its components at 2ω.
        // Forward Euler of that rotation grows the norm by (1 + (2ωΔt)²)^½ per step exactly.
        let w = 1.0;
        let mut l = [[0.0; 3]; 3];
        l[0][2] = w;
        l[2][0] = -w;
        let mut tau = [100.0, 0.0, -100.0, 0.0, 0.0, 0.0];
        let n0 = stress_norm(&tau);
        for _ in 0..1000 {
            tau = elastic_update(&tau, &l, 1e6, 1e-3);
        }
        let grow = (1.0 + 4e-6f64).powf(500.0);
        assert!((stress_norm(&tau) / n0 - grow).abs() < 1e-12, "{tau:?}");
        // Turned by 1 rad: τ_xx = 100 cos 2θ.
        assert!((tau[0] - 100.0 * 2f64.cos()).abs() < 1.0, "{tau:?}");
    }
}
