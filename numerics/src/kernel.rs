//! The cubic spline kernel of eq. (5.14), normalised for three dimensions (Monaghan & Lattanzio
//! 1985): `W(r, h) = 1/(π h³) · {1 − 3/2 q² + 3/4 q³ (q < 1); 1/4 (2 − q)³ (1 ≤ q < 2); 0}`,
//! `q = r/h`, compact support `2h`.
//!
//! Gradients are returned in the factored form used below eq. (5.16): `∇_a W(r_ab, h) =
//! (x_a − x_b) F(r_ab)` with `F = (1/r) dW/dr`, a scalar symmetric in `a` and `b`, so
//! `∇_a W_ab = −∇_b W_ba` holds exactly. `F` is finite at `r → 0` (`−3/(π h⁵)`).
//!
//! [`WendlandC2`] is the alternative an actor may select (the SPH gas's `kernel` option): the
//! C² Wendland function in three dimensions (Wendland 1995; Dehnen & Aly 2012), written on the
//! same support `2h`. [`Kernel`] is what the pair sums need from either, and [`AnyKernel`] the
//! choice made at run time.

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

    /// `W` and `F` together from the squared distance (one square root), the same values as
    /// [`CubicSpline::w`] and [`CubicSpline::f`] to the bit (0 for `q ≥ 2` and for NaN).
    /// Branch-free: both pieces are evaluated and the one `q` falls in is selected, since which
    /// piece a neighbour falls in is data, and a loop over a row's entries then vectorises
    /// (`perf` on a Zen 1 core had the branchy form, its square root and division at 27 % of
    /// the SPH granular step; see `grainflow_sph::bench`).
    #[inline]
    pub fn w_f(&self, r2: f64) -> (f64, f64) {
        let q = r2.sqrt() * self.inv_h;
        let t = 2.0 - q;
        let w_in = self.norm_w * (1.0 - 1.5 * q * q + 0.75 * q * q * q);
        let w_out = self.norm_w * 0.25 * t * t * t;
        let f_in = self.norm_f * (-3.0 + 2.25 * q);
        let f_out = -self.norm_f * 0.75 * t * t / q;
        let (inner, inside) = (q < 1.0, q < 2.0);
        let w = if inner { w_in } else { w_out };
        let f = if inner { f_in } else { f_out };
        (if inside { w } else { 0.0 }, if inside { f } else { 0.0 })
    }

    /// `∇_a W(x_a − x_b)`.
    #[inline]
    pub fn grad(&self, dx: [f64; 3]) -> [f64; 3] {
        let r = (dx[0] * dx[0] + dx[1] * dx[1] + dx[2] * dx[2]).sqrt();
        let f = self.f(r);
        [dx[0] * f, dx[1] * f, dx[2] * f]
    }
}

/// What the SPH sums need from a smoothing kernel with compact support: `W(r)`, the factored
/// gradient `F(r) = (1/r) dW/dr` (so that `∇_a W = (x_a − x_b) F`, symmetric in `a` and `b`),
/// and the support radius.
pub trait Kernel: Sync {
    /// The smoothing length.
    fn h(&self) -> f64;
    /// Radius of the compact support.
    fn support(&self) -> f64;
    /// `W(r, h)`.
    fn w(&self, r: f64) -> f64;
    /// `F(r) = (1/r) dW/dr` (non-positive).
    fn f(&self, r: f64) -> f64;
    /// `W` and `F` together from the squared distance (one square root).
    #[inline]
    fn w_f(&self, r2: f64) -> (f64, f64) {
        let r = r2.sqrt();
        (self.w(r), self.f(r))
    }
    /// `Σ_b W(|x_b|)` over an infinite simple cubic lattice of spacing `dx` (self included). The
    /// particle mass that makes the summation density of the lattice equal `ρ0` is `ρ0 / sum`
    /// (ch. 5.4.1: "the SPH particle mass is chosen to produce the loosest packing density ρ0").
    fn lattice_sum(&self, dx: f64) -> f64 {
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

impl Kernel for CubicSpline {
    fn h(&self) -> f64 {
        CubicSpline::h(self)
    }
    fn support(&self) -> f64 {
        CubicSpline::support(self)
    }
    #[inline]
    fn w(&self, r: f64) -> f64 {
        CubicSpline::w(self, r)
    }
    #[inline]
    fn f(&self, r: f64) -> f64 {
        CubicSpline::f(self, r)
    }
    #[inline]
    fn w_f(&self, r2: f64) -> (f64, f64) {
        CubicSpline::w_f(self, r2)
    }
}

/// The 3D Wendland C² kernel on the support `2h`: `W(r, h) = 21/(16π h³) · (1 − q/2)⁴ (1 + 2q)`
/// for `q = r/h < 2`, 0 beyond; `F = (1/r) dW/dr = −105/(16π h⁵) · (1 − q/2)³`, finite at
/// `r = 0`. Its Fourier transform is positive, so it has no pairing instability at any
/// neighbour number (Dehnen & Aly 2012): the reason to take it over the cubic spline at large `h`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WendlandC2 {
    h: f64,
    inv_h: f64,
    /// `21/(16π h³)`
    norm_w: f64,
    /// `105/(16π h⁵)`
    norm_f: f64,
}

impl WendlandC2 {
    /// `h` must be positive and finite (checked by the callers' parameter validation).
    pub fn new(h: f64) -> WendlandC2 {
        WendlandC2 {
            h,
            inv_h: 1.0 / h,
            norm_w: 21.0 / (16.0 * PI * h * h * h),
            norm_f: 105.0 / (16.0 * PI * h * h * h * h * h),
        }
    }
}

impl Kernel for WendlandC2 {
    fn h(&self) -> f64 {
        self.h
    }
    fn support(&self) -> f64 {
        2.0 * self.h
    }
    #[inline]
    fn w(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        if q < 2.0 {
            let t = 1.0 - 0.5 * q;
            let t2 = t * t;
            self.norm_w * t2 * t2 * (1.0 + 2.0 * q)
        } else {
            0.0
        }
    }
    #[inline]
    fn f(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        if q < 2.0 {
            let t = 1.0 - 0.5 * q;
            -self.norm_f * t * t * t
        } else {
            0.0
        }
    }
}

/// A kernel chosen at run time (an actor's parameter), dispatched per call.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AnyKernel {
    CubicSpline(CubicSpline),
    WendlandC2(WendlandC2),
}

impl Kernel for AnyKernel {
    fn h(&self) -> f64 {
        match self {
            AnyKernel::CubicSpline(k) => CubicSpline::h(k),
            AnyKernel::WendlandC2(k) => k.h,
        }
    }
    fn support(&self) -> f64 {
        2.0 * self.h()
    }
    #[inline]
    fn w(&self, r: f64) -> f64 {
        match self {
            AnyKernel::CubicSpline(k) => CubicSpline::w(k, r),
            AnyKernel::WendlandC2(k) => Kernel::w(k, r),
        }
    }
    #[inline]
    fn f(&self, r: f64) -> f64 {
        match self {
            AnyKernel::CubicSpline(k) => CubicSpline::f(k, r),
            AnyKernel::WendlandC2(k) => Kernel::f(k, r),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Composite Simpson rule of `4π r² W(r)` over each smooth piece [0, h] and [h, 2h].
    fn radial_integral(k: &impl Kernel, g: impl Fn(f64) -> f64) -> f64 {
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

    /// The branch-free `w_f` is the branchy `w`, `f` to the bit on both pieces, at the piece
    /// boundaries q = 1 and 2 (and the floats beside them), beyond the support and for NaN.
    #[test]
    fn w_f_is_w_and_f_to_the_bit() {
        let k = CubicSpline::new(0.012);
        let mut rs: Vec<f64> = (0..=2600).map(|i| i as f64 * 1e-5).collect();
        for q in [1.0f64, 2.0] {
            let r = q * k.h();
            rs.extend([
                r,
                f64::from_bits(r.to_bits() - 1),
                f64::from_bits(r.to_bits() + 1),
            ]);
        }
        for r in rs {
            let (w, f) = k.w_f(r * r);
            let rr = (r * r).sqrt();
            assert_eq!(w.to_bits(), k.w(rr).to_bits(), "W at r = {r:e}");
            assert_eq!(f.to_bits(), k.f(rr).to_bits(), "F at r = {r:e}");
        }
        assert_eq!(k.w_f(f64::NAN), (0.0, 0.0));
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

    /// The Wendland C² kernel: unit integral, unit first moment of the gradient, `F r` equal to
    /// a central difference of `W`, zero at the support's edge.
    #[test]
    fn wendland_c2_is_normalised_and_consistent() {
        for h in [0.012, 1.0, 3.7] {
            let k = WendlandC2::new(h);
            let total = radial_integral(&k, |r| 4.0 * PI * r * r * k.w(r));
            assert!((total - 1.0).abs() < 1e-10, "h = {h}: ∫W dV = {total}");
            let m = radial_integral(&k, |r| -4.0 * PI * r * r * k.f(r) * r * r / 3.0);
            assert!((m - 1.0).abs() < 1e-10, "h = {h}: first moment {m}");
            for q in [0.05, 0.7, 1.0, 1.6, 1.99] {
                let (r, e) = (q * h, 1e-7 * h);
                let fd = (k.w(r + e) - k.w(r - e)) / (2.0 * e);
                let an = k.f(r) * r;
                assert!((fd - an).abs() <= 1e-6 * an.abs(), "q = {q}: {fd} vs {an}");
            }
            // At the support's edge (up to the rounding of q = r/h) and beyond.
            assert!(k.w(2.0 * h) <= 1e-12 * k.w(0.0));
            assert!(k.f(2.0 * h).abs() <= 1e-12 * k.f(0.0).abs());
            assert_eq!((k.w(2.0001 * h), k.f(2.0001 * h)), (0.0, 0.0));
        }
        // The run-time choice dispatches to the same values.
        let w = WendlandC2::new(0.5);
        assert_eq!(w.w_f(0.3), AnyKernel::WendlandC2(w).w_f(0.3));
        let c = CubicSpline::new(0.5);
        assert_eq!(c.w_f(0.3), AnyKernel::CubicSpline(c).w_f(0.3));
        assert_eq!(
            c.lattice_sum(0.4),
            AnyKernel::CubicSpline(c).lattice_sum(0.4)
        );
        assert_eq!(Kernel::support(&AnyKernel::WendlandC2(w)), 1.0);
    }
}
