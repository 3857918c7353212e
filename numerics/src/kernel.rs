//! The cubic spline kernel of eq. (5.14), normalised for three dimensions (Monaghan & Lattanzio
//! 1985): `W(r, h) = 1/(π h³) · {1 − 3/2 q² + 3/4 q³ (q < 1); 1/4 (2 − q)³ (1 ≤ q < 2); 0}`,
//! `q = r/h`, compact support `2h`.
//!
//! Gradients are returned in the factored form used below eq. (5.16): `∇_a W(r_ab, h) =
//! (x_a − x_b) F(r_ab)` with `F = (1/r) dW/dr`, a scalar symmetric in `a` and `b`, so
//! `∇_a W_ab = −∇_b W_ba` holds exactly. `F` is finite at `r → 0` (`−3/(π h⁵)`).

use std::f64::consts::PI;

/// Ratio of the smoothing length to the lattice spacing of the loosest packing (ch. 5.3.1).
pub const H_OVER_DX: f64 = 1.2;

/// The 3D cubic spline with a constant smoothing length `h`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CubicSpline {
    h: f64,
    inv_h: f64,
    /// `1/(π h³)`
    norm_w: f64,
    /// `1/(π h⁵)`
    norm_f: f64,
}

impl CubicSpline {
    /// `h` must be positive and finite (checked by the callers' parameter validation).
    pub fn new(h: f64) -> CubicSpline {
        CubicSpline {
            h,
            inv_h: 1.0 / h,
            norm_w: 1.0 / (PI * h * h * h),
            norm_f: 1.0 / (PI * h * h * h * h * h),
        }
    }

    pub fn h(&self) -> f64 {
        self.h
    }

    /// Radius of the compact support, `2h`.
    pub fn support(&self) -> f64 {
        2.0 * self.h
    }

    /// `W(r, h)`, eq. (5.14).
    #[inline]
    pub fn w(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        if q < 1.0 {
            self.norm_w * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
        } else if q < 2.0 {
            let t = 2.0 - q;
            self.norm_w * 0.25 * t * t * t
        } else {
            0.0
        }
    }

    /// `F(r) = (1/r) dW/dr` (non-positive), so that `∇_a W = (x_a − x_b) F`.
    #[inline]
    pub fn f(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        if q < 1.0 {
            self.norm_f * (-3.0 + 2.25 * q)
        } else if q < 2.0 {
            let t = 2.0 - q;
            -self.norm_f * 0.75 * t * t / q
        } else {
            0.0
        }
    }

    /// `W` and `F` together from the squared distance (one square root).
    #[inline]
    pub fn w_f(&self, r2: f64) -> (f64, f64) {
        let r = r2.sqrt();
        (self.w(r), self.f(r))
    }

    /// `∇_a W(x_a − x_b)`.
    #[inline]
    pub fn grad(&self, dx: [f64; 3]) -> [f64; 3] {
        let r = (dx[0] * dx[0] + dx[1] * dx[1] + dx[2] * dx[2]).sqrt();
        let f = self.f(r);
        [dx[0] * f, dx[1] * f, dx[2] * f]
    }

    /// `Σ_b W(|x_b|)` over an infinite simple cubic lattice of spacing `dx` (self included). The
    /// particle mass that makes the summation density of the lattice equal `ρ0` is `ρ0 / sum`
    /// (ch. 5.4.1: "the SPH particle mass is chosen to produce the loosest packing density ρ0").
    pub fn lattice_sum(&self, dx: f64) -> f64 {
        let n = (self.support() / dx).ceil() as i64 + 1;
        let mut s = 0.0;
        for i in -n..=n {
            for j in -n..=n {
                for k in -n..=n {
                    let r2 = ((i * i + j * j + k * k) as f64) * dx * dx;
                    s += self.w(r2.sqrt());
                }
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Composite Simpson rule of `4π r² W(r)` over each smooth piece [0, h] and [h, 2h].
    fn radial_integral(k: &CubicSpline, g: impl Fn(f64) -> f64) -> f64 {
        let simpson = |a: f64, b: f64, n: usize| {
            let hh = (b - a) / n as f64;
            let mut s = g(a) + g(b);
            for i in 1..n {
                let x = a + i as f64 * hh;
                s += if i % 2 == 1 { 4.0 } else { 2.0 } * g(x);
            }
            s * hh / 3.0
        };
        simpson(0.0, k.h(), 2000) + simpson(k.h(), 2.0 * k.h(), 2000)
    }

    #[test]
    fn normalisation_integral_is_one() {
        for h in [0.012, 1.0, 3.7] {
            let k = CubicSpline::new(h);
            let total = radial_integral(&k, |r| 4.0 * PI * r * r * k.w(r));
            assert!((total - 1.0).abs() < 1e-10, "h = {h}: ∫W dV = {total}");
        }
    }

    #[test]
    fn gradient_is_antisymmetric_and_matches_dw_dr() {
        let k = CubicSpline::new(0.012);
        let pts = [
            [0.003, -0.001, 0.0042],
            [0.011, 0.007, -0.009],
            [0.0, 0.0, 0.0199],
        ];
        for d in pts {
            let g_ab = k.grad(d);
            let g_ba = k.grad([-d[0], -d[1], -d[2]]);
            for c in 0..3 {
                assert!((g_ab[c] + g_ba[c]).abs() <= 1e-10 * g_ab[c].abs().max(1e-300));
            }
            // F r = dW/dr against a central difference of W (second order, step 1e-7 h).
            let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            let e = 1e-7 * k.h();
            let fd = (k.w(r + e) - k.w(r - e)) / (2.0 * e);
            let an = k.f(r) * r;
            assert!((fd - an).abs() <= 1e-6 * an.abs(), "r = {r}: {fd} vs {an}");
        }
    }

    #[test]
    fn first_moment_of_gradient_is_identity() {
        // ∫ (−x_i ∂_j W) dV = δ_ij, i.e. ∫ −F r² dV / 3 = 1 (the consistency behind eq. 5.21).
        let k = CubicSpline::new(0.5);
        let m = radial_integral(&k, |r| -4.0 * PI * r * r * k.f(r) * r * r / 3.0);
        assert!((m - 1.0).abs() < 1e-10, "{m}");
    }

    #[test]
    fn support_is_two_h_and_continuous() {
        let k = CubicSpline::new(1.0);
        assert_eq!(k.w(2.0), 0.0);
        assert_eq!(k.f(2.0), 0.0);
        assert!((k.w(1.0 - 1e-12) - k.w(1.0 + 1e-12)).abs() < 1e-10);
        assert!((k.f(1.0 - 1e-12) - k.f(1.0 + 1e-12)).abs() < 1e-10);
    }
}
