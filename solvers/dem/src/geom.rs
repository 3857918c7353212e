//! Small fixed-size vector helpers, generic over the dimension `D` (2 or 3).
//!
//! Rotations are always carried as 3-vectors: in 2D only the `z` component of an angular velocity
//! or torque is non-zero, so `ω × r` and `r × F` below treat a `D = 2` vector as lying in the
//! `xy` plane.

/// Component `k` of `a`, zero beyond the dimension (lets 2D code read a "z" component).
#[inline(always)]
pub fn comp<const D: usize>(a: &[f64; D], k: usize) -> f64 {
    if k < D {
        a[k]
    } else {
        0.0
    }
}

#[inline(always)]
pub fn dot<const D: usize>(a: &[f64; D], b: &[f64; D]) -> f64 {
    let mut s = 0.0;
    for k in 0..D {
        s += a[k] * b[k];
    }
    s
}

#[inline(always)]
pub fn sub<const D: usize>(a: &[f64; D], b: &[f64; D]) -> [f64; D] {
    let mut c = [0.0; D];
    for k in 0..D {
        c[k] = a[k] - b[k];
    }
    c
}

#[inline(always)]
pub fn add<const D: usize>(a: &[f64; D], b: &[f64; D]) -> [f64; D] {
    let mut c = [0.0; D];
    for k in 0..D {
        c[k] = a[k] + b[k];
    }
    c
}

#[inline(always)]
pub fn scale<const D: usize>(a: &[f64; D], s: f64) -> [f64; D] {
    let mut c = [0.0; D];
    for k in 0..D {
        c[k] = a[k] * s;
    }
    c
}

/// `a + s b`
#[inline(always)]
pub fn axpy<const D: usize>(a: &[f64; D], s: f64, b: &[f64; D]) -> [f64; D] {
    let mut c = [0.0; D];
    for k in 0..D {
        c[k] = a[k] + s * b[k];
    }
    c
}

#[inline(always)]
pub fn norm<const D: usize>(a: &[f64; D]) -> f64 {
    dot(a, a).sqrt()
}

/// `w × r` for an angular velocity `w` (3-vector) and a lever `r` in `D` dimensions.
#[inline(always)]
pub fn cross_wr<const D: usize>(w: &[f64; 3], r: &[f64; D]) -> [f64; D] {
    let mut c = [0.0; D];
    let (rx, ry, rz) = (comp(r, 0), comp(r, 1), comp(r, 2));
    let full = [
        w[1] * rz - w[2] * ry,
        w[2] * rx - w[0] * rz,
        w[0] * ry - w[1] * rx,
    ];
    c.copy_from_slice(&full[..D]);
    c
}

/// `r × f` as a 3-vector (in 2D only the `z` component is non-zero).
#[inline(always)]
pub fn cross_rf<const D: usize>(r: &[f64; D], f: &[f64; D]) -> [f64; 3] {
    let (rx, ry, rz) = (comp(r, 0), comp(r, 1), comp(r, 2));
    let (fx, fy, fz) = (comp(f, 0), comp(f, 1), comp(f, 2));
    [ry * fz - rz * fy, rz * fx - rx * fz, rx * fy - ry * fx]
}

/// Pads a `D`-vector to three components (2D sets keep `z = 0`).
#[inline]
pub fn pad3<const D: usize>(a: &[f64; D]) -> [f64; 3] {
    [comp(a, 0), comp(a, 1), comp(a, 2)]
}

/// Reads a `D`-vector from a slice of length `D`; `None` on a length mismatch.
pub fn from_slice<const D: usize>(s: &[f64]) -> Option<[f64; D]> {
    if s.len() != D {
        return None;
    }
    let mut c = [0.0; D];
    c.copy_from_slice(s);
    Some(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cross_products_in_2d_and_3d() {
        // ω = z, r = x  →  ω × r = y
        assert_eq!(cross_wr(&[0.0, 0.0, 1.0], &[1.0, 0.0]), [0.0, 1.0]);
        assert_eq!(
            cross_wr(&[0.0, 0.0, 1.0], &[1.0, 0.0, 0.0]),
            [0.0, 1.0, 0.0]
        );
        assert_eq!(cross_rf(&[1.0, 0.0], &[0.0, 2.0]), [0.0, 0.0, 2.0]);
        assert_eq!(
            cross_rf(&[0.0, 1.0, 0.0], &[0.0, 0.0, 3.0]),
            [3.0, 0.0, 0.0]
        );
    }
}
