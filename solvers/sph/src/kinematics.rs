//! Velocity gradient, eq. (5.21), and the strain-rate tensor of eq. (5.2) with the thesis's
//! factor-of-two convention `D = L + Lᵀ`, `‖D‖ = (½ D:D)^½`. For simple shear `v_x = γ̇ z`,
//! `‖D‖ = γ̇`.

/// A symmetric 3×3 tensor stored as `[xx, yy, zz, xy, xz, yz]`.
pub type Sym = [f64; 6];

/// A full 3×3 tensor, row-major: `l[i][j] = ∂v_i/∂x_j`.
pub type Mat = [[f64; 3]; 3];

/// Adds one pair term of eq. (5.21), `V_b (v_b − v_a) ⊗ ∇_a W_ab`, to `l`.
#[inline]
pub fn add_gradient_term(l: &mut Mat, vol_b: f64, dv: [f64; 3], grad: [f64; 3]) {
    for i in 0..3 {
        let s = vol_b * dv[i];
        for j in 0..3 {
            l[i][j] += s * grad[j];
        }
    }
}

/// Eq. (5.2): `D = L + Lᵀ`.
#[inline]
pub fn strain_rate(l: &Mat) -> Sym {
    [
        2.0 * l[0][0],
        2.0 * l[1][1],
        2.0 * l[2][2],
        l[0][1] + l[1][0],
        l[0][2] + l[2][0],
        l[1][2] + l[2][1],
    ]
}

/// `‖D‖ = (½ D:D)^½`.
#[inline]
pub fn norm(d: &Sym) -> f64 {
    let dd =
        d[0] * d[0] + d[1] * d[1] + d[2] * d[2] + 2.0 * (d[3] * d[3] + d[4] * d[4] + d[5] * d[5]);
    (0.5 * dd).sqrt()
}

#[inline]
pub fn trace(d: &Sym) -> f64 {
    d[0] + d[1] + d[2]
}

/// The Balsara (1995) factor `|∇·v| / (|∇·v| + |∇×v| + floor)` of a velocity gradient
/// `l[i][j] = ∂v_i/∂x_j` (eq. 5.21): 1 in pure compression or expansion, 0 in a rigid rotation or
/// a simple shear (whose vorticity equals its shear rate), with `floor` (1/s; Balsara's `1e-4
/// c/h`) keeping it finite at rest, where it is 0. NaN in `l` gives NaN.
#[inline]
pub fn balsara_factor(l: &Mat, floor: f64) -> f64 {
    let div = (l[0][0] + l[1][1] + l[2][2]).abs();
    let w = [l[2][1] - l[1][2], l[0][2] - l[2][0], l[1][0] - l[0][1]];
    let curl = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
    let den = div + curl + floor;
    if den == 0.0 {
        0.0
    } else {
        div / den
    }
}

/// `M⁻¹` of a 3×3 matrix by its adjugate, `None` where `|det M| ≤ det_min` (an ill-conditioned
/// moment matrix: a particle with a one-sided or sparse neighbourhood).
#[inline]
pub fn inverse(m: &Mat, det_min: f64) -> Option<Mat> {
    let c = |i: usize, j: usize| {
        let (i1, i2, j1, j2) = ((i + 1) % 3, (i + 2) % 3, (j + 1) % 3, (j + 2) % 3);
        m[i1][j1] * m[i2][j2] - m[i1][j2] * m[i2][j1]
    };
    let det = m[0][0] * c(0, 0) + m[0][1] * c(0, 1) + m[0][2] * c(0, 2);
    (det.abs() > det_min).then(|| {
        let mut inv = [[0.0; 3]; 3];
        for (i, row) in inv.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                // the cofactor of (j, i), over det
                *v = c(j, i) / det;
            }
        }
        inv
    })
}

/// `M v`.
#[inline]
pub fn mat_vec(m: &Mat, v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2])
}

/// `S · v`.
#[inline]
pub fn sym_dot(s: &Sym, v: [f64; 3]) -> [f64; 3] {
    [
        s[0] * v[0] + s[3] * v[1] + s[4] * v[2],
        s[3] * v[0] + s[1] * v[1] + s[5] * v[2],
        s[4] * v[0] + s[5] * v[1] + s[2] * v[2],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_times_the_matrix_is_the_identity_and_a_singular_matrix_has_none() {
        let m = [[2.0, 0.3, -0.1], [0.1, 1.5, 0.2], [-0.4, 0.05, 0.9]];
        let inv = inverse(&m, 1e-12).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let e: f64 = (0..3).map(|k| m[i][k] * inv[k][j]).sum();
                assert!((e - f64::from(i == j)).abs() < 1e-14, "{i}{j}: {e}");
            }
        }
        let v = mat_vec(&inv, mat_vec(&m, [0.3, -1.0, 2.0]));
        assert!((v[0] - 0.3).abs() + (v[1] + 1.0).abs() + (v[2] - 2.0).abs() < 1e-14);
        assert!(inverse(&[[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 1.0, 1.0]], 1e-12).is_none());
    }

    #[test]
    fn simple_shear_norm_equals_shear_rate() {
        let g = 3.5;
        let mut l = [[0.0; 3]; 3];
        l[0][2] = g; // v_x = γ̇ z
        let d = strain_rate(&l);
        assert_eq!(d, [0.0, 0.0, 0.0, 0.0, g, 0.0]);
        assert!((norm(&d) - g).abs() < 1e-15);
    }

    #[test]
    fn balsara_factor_is_one_in_compression_and_zero_in_shear() {
        let e = -0.7;
        let squeeze = [[e, 0.0, 0.0], [0.0, e, 0.0], [0.0, 0.0, e]];
        assert_eq!(balsara_factor(&squeeze, 0.0), 1.0);
        // with the floor: 2.1 / (2.1 + 0.1)
        assert!((balsara_factor(&squeeze, 0.1) - 2.1 / 2.2).abs() < 1e-15);
        let mut shear = [[0.0; 3]; 3];
        shear[0][2] = 3.5; // v_x = γ̇ z: |∇×v| = γ̇, ∇·v = 0
        assert_eq!(balsara_factor(&shear, 1e-3), 0.0);
        // shear plus a compression of the same rate: |∇·v| / (|∇·v| + γ̇)
        let mut both = shear;
        both[2][2] = -3.5;
        assert!((balsara_factor(&both, 0.0) - 0.5).abs() < 1e-15);
        assert_eq!(balsara_factor(&[[0.0; 3]; 3], 0.0), 0.0);
        let mut bad = shear;
        bad[1][1] = f64::NAN;
        assert!(balsara_factor(&bad, 0.0).is_nan());
    }

    #[test]
    fn isotropic_expansion() {
        // v = ε x: L = ε I, D = 2ε I, ‖D‖ = (½ · 12 ε²)^½ = √6 ε, tr D = 6ε.
        let e = 0.2;
        let l = [[e, 0.0, 0.0], [0.0, e, 0.0], [0.0, 0.0, e]];
        let d = strain_rate(&l);
        assert!((norm(&d) - 6f64.sqrt() * e).abs() < 1e-15);
        assert!((trace(&d) - 6.0 * e).abs() < 1e-15);
    }
}
