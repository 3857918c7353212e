//! Closed-form solutions used as references.

/// Two masses on springs to ground, joined by a coupling spring:
/// `m1 x1'' = -k1 x1 - kc (x1 - x2)`, `m2 x2'' = -k2 x2 - kc (x2 - x1)`.
/// Solved by normal modes of the mass-normalised stiffness `M^{-1/2} K M^{-1/2}` (a symmetric 2x2
/// matrix, diagonalised in closed form). Returns `(x1, x2, v1, v2)` at time `t`.
pub fn two_mass(m: [f64; 2], k: [f64; 2], kc: f64, x0: [f64; 2], v0: [f64; 2], t: f64) -> [f64; 4] {
    let (s1, s2) = (m[0].sqrt(), m[1].sqrt());
    // Symmetric matrix [[a, b], [b, d]].
    let a = (k[0] + kc) / m[0];
    let d = (k[1] + kc) / m[1];
    let b = -kc / (s1 * s2);
    let mean = 0.5 * (a + d);
    let r = (0.25 * (a - d) * (a - d) + b * b).sqrt();
    let lam = [mean - r, mean + r];
    // Orthonormal eigenvectors.
    let theta = 0.5 * (2.0 * b).atan2(a - d);
    let (c, s) = (theta.cos(), theta.sin());
    // Columns: e_plus = (c, s) for mean + r, e_minus = (-s, c) for mean - r.
    let vecs = [[-s, c], [c, s]];
    // Mass-weighted coordinates q = M^{1/2} x.
    let q0 = [s1 * x0[0], s2 * x0[1]];
    let qd0 = [s1 * v0[0], s2 * v0[1]];
    let mut q = [0.0; 2];
    let mut qd = [0.0; 2];
    for i in 0..2 {
        let w = lam[i].sqrt();
        let e = vecs[i];
        let a0 = e[0] * q0[0] + e[1] * q0[1];
        let b0 = e[0] * qd0[0] + e[1] * qd0[1];
        let amp = a0 * (w * t).cos() + b0 / w * (w * t).sin();
        let rate = -a0 * w * (w * t).sin() + b0 * (w * t).cos();
        for j in 0..2 {
            q[j] += e[j] * amp;
            qd[j] += e[j] * rate;
        }
    }
    [q[0] / s1, q[1] / s2, qd[0] / s1, qd[1] / s2]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The closed form satisfies the equations of motion (checked by a central difference) and
    /// the initial conditions.
    #[test]
    fn satisfies_the_ode() {
        let (m, k, kc) = ([1.0, 3.0], [1e4, 2.0], 0.7);
        let (x0, v0) = ([0.01, 1.0], [0.5, -0.2]);
        let s = two_mass(m, k, kc, x0, v0, 0.0);
        assert!((s[0] - x0[0]).abs() < 1e-14 && (s[1] - x0[1]).abs() < 1e-14);
        assert!((s[2] - v0[0]).abs() < 1e-12 && (s[3] - v0[1]).abs() < 1e-12);
        let (t, h) = (0.37, 1e-5);
        let p = two_mass(m, k, kc, x0, v0, t + h);
        let c = two_mass(m, k, kc, x0, v0, t);
        let q = two_mass(m, k, kc, x0, v0, t - h);
        for i in 0..2 {
            let acc = (p[i] - 2.0 * c[i] + q[i]) / (h * h);
            let j = 1 - i;
            let rhs = (-k[i] * c[i] - kc * (c[i] - c[j])) / m[i];
            assert!(
                (acc - rhs).abs() < 1e-4 * rhs.abs().max(1.0),
                "mass {i}: {acc} vs {rhs}"
            );
        }
        // Energy is conserved.
        let e = |s: [f64; 4]| {
            0.5 * m[0] * s[2] * s[2]
                + 0.5 * m[1] * s[3] * s[3]
                + 0.5 * k[0] * s[0] * s[0]
                + 0.5 * k[1] * s[1] * s[1]
                + 0.5 * kc * (s[0] - s[1]).powi(2)
        };
        assert!((e(c) - e(s)).abs() < 1e-10 * e(s));
    }
}
