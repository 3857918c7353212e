//! Two-body drag relaxation integrated in closed form: the stiff part of the gas–grain coupling.
//!
//! Per unit mixture volume a gas of density `ρ_g` (velocity `v`) and its granular partner of bulk
//! density `ρ_s` (velocity `u`) exchange momentum at the rate `K (v − u)`, and the gas also feels a
//! non-drag acceleration `a` (pressure, viscosity, gravity, external forces), frozen over the step:
//!
//! `ρ_g dv/dt = ρ_g a − K (v − u)`, `ρ_s du/dt = K (v − u)`.
//!
//! With `λ = K (1/ρ_g + 1/ρ_s)`, the centre-of-mass velocity `V = (ρ_g v + ρ_s u)/(ρ_g + ρ_s)`
//! gains `ρ_g a τ/(ρ_g + ρ_s)` and the slip `w = v − u` solves `dw/dt = a − λ w`:
//!
//! `w(τ) = w₀ e^{−λτ} + a (1 − e^{−λτ})/λ`.
//!
//! This is exact for any `λ τ` (no step limit from the stopping time `1/λ`), keeps the terminal
//! slip `a/λ` (Darcy's law in a packed bed) exactly, and reduces to `v + a τ` at `K = 0`. Used as
//! the two half kicks of velocity Verlet it gives the kick–drift–kick scheme of the gas actor.

/// The result of one relaxation step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Relaxed {
    /// Gas velocity after the step.
    pub v: [f64; 3],
    /// Partner velocity after the step.
    pub u: [f64; 3],
    /// Drag velocity change of the gas, `v(τ) − v(0) − a τ` (per unit gas mass: times `m` it is
    /// the drag impulse on the gas; the partner received the opposite).
    pub dv_drag: [f64; 3],
}

/// Advances gas velocity `v` and partner velocity `u` over `tau` with drag coefficient `k`
/// (kg m⁻³ s⁻¹), densities `rho_g`, `rho_s` (kg/m³) and gas acceleration `a`. A partner of zero
/// density or `k = 0` means no drag.
#[inline]
pub fn relax(
    v: [f64; 3],
    u: [f64; 3],
    a: [f64; 3],
    k: f64,
    rho_g: f64,
    rho_s: f64,
    tau: f64,
) -> Relaxed {
    if !(k > 0.0 && rho_s > 0.0 && rho_g > 0.0) {
        let vn = [v[0] + a[0] * tau, v[1] + a[1] * tau, v[2] + a[2] * tau];
        return Relaxed {
            v: vn,
            u,
            dv_drag: [0.0; 3],
        };
    }
    let lambda = k * (1.0 / rho_g + 1.0 / rho_s);
    let fg = rho_g / (rho_g + rho_s);
    let fs = 1.0 - fg;
    // e = exp(−λτ); (1 − e)/λ from expm1 keeps precision for small λτ.
    let one_minus_e = -(-lambda * tau).exp_m1();
    let e = 1.0 - one_minus_e;
    let g = one_minus_e / lambda;
    let mut out = Relaxed {
        v: [0.0; 3],
        u: [0.0; 3],
        dv_drag: [0.0; 3],
    };
    for c in 0..3 {
        let com = fg * v[c] + fs * u[c] + fg * a[c] * tau;
        let w = (v[c] - u[c]) * e + a[c] * g;
        out.v[c] = com + fs * w;
        out.u[c] = com - fg * w;
        out.dv_drag[c] = out.v[c] - v[c] - a[c] * tau;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Slip decays as exp(−t/t_s), t_s = ρ_g ρ_s/(K(ρ_g + ρ_s)), the COM keeps its velocity, and
    /// the result does not depend on how the interval is split (exact composition), for λτ from
    /// 1e-3 to 1e3.
    #[test]
    fn dustybox_closed_form_and_composition() {
        let (rg, rs, k) = (1.0, 1.5, 4.0);
        let ts = rg * rs / (k * (rg + rs));
        for &t in &[1e-3 * ts, ts, 1e3 * ts] {
            let r = relax([1.0, 0.0, 0.0], [0.0; 3], [0.0; 3], k, rg, rs, t);
            let slip = r.v[0] - r.u[0];
            assert!((slip - (-t / ts).exp()).abs() < 1e-14, "{slip}");
            let com = (rg * r.v[0] + rs * r.u[0]) / (rg + rs);
            assert!((com - rg / (rg + rs)).abs() < 1e-15);
            // Ten sub-steps give the same answer.
            let (mut v, mut u) = ([1.0, 0.0, 0.0], [0.0; 3]);
            for _ in 0..10 {
                let s = relax(v, u, [0.0; 3], k, rg, rs, t / 10.0);
                v = s.v;
                u = s.u;
            }
            assert!((v[0] - r.v[0]).abs() < 1e-14 && (u[0] - r.u[0]).abs() < 1e-14);
        }
    }

    /// Under a constant acceleration the slip tends to the terminal a/λ (Darcy) in one huge step,
    /// and the total momentum gains exactly ρ_g a τ.
    #[test]
    fn terminal_slip_and_momentum() {
        let (rg, rs, k, a) = (0.015, 1600.0, 8000.0, 50.0);
        let tau = 1.0;
        let r = relax([0.0; 3], [0.0; 3], [0.0, 0.0, a], k, rg, rs, tau);
        let lambda = k * (1.0 / rg + 1.0 / rs);
        assert!(((r.v[2] - r.u[2]) / (a / lambda) - 1.0).abs() < 1e-12);
        let p = rg * r.v[2] + rs * r.u[2];
        assert!((p / (rg * a * tau) - 1.0).abs() < 1e-12, "{p}");
        // No drag: free acceleration.
        let f = relax([1.0; 3], [0.0; 3], [2.0; 3], 0.0, rg, rs, 0.5);
        assert_eq!(f.v, [2.0; 3]);
        assert_eq!(f.dv_drag, [0.0; 3]);
    }
}
