//! Deterministic data-parallel helpers on the one shared rayon pool.
//!
//! Reductions sum fixed-size chunks and combine the partial sums in chunk order, so the result is
//! bit-identical whatever the number of threads.

use rayon::prelude::*;

/// Chunk length for deterministic reductions (independent of the thread count).
pub const CHUNK: usize = 1024;

/// Sum of `f(i)` for `i in 0..n`, bit-identical for any thread count.
pub fn sum(n: usize, f: impl Fn(usize) -> f64 + Sync) -> f64 {
    let partial: Vec<f64> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut s = 0.0;
            for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                s += f(i);
            }
            s
        })
        .collect();
    partial.iter().sum()
}

/// The larger of `a` and `b`, NaN if either is: a max-reduction that keeps a NaN (`f64::max`
/// drops it, which would let a non-finite overlap, displacement or step pass a check once a finite
/// value followed it).
#[inline(always)]
pub fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// The smaller of `a` and `b`, NaN if either is (see [`nan_max`]).
#[inline(always)]
pub fn nan_min(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.min(b)
    }
}

/// Number of threads in the shared pool.
pub fn threads() -> usize {
    rayon::current_num_threads()
}

#[cfg(test)]
mod tests {
    #[test]
    fn nan_max_and_min_keep_a_nan() {
        use super::{nan_max, nan_min};
        assert!(nan_max(f64::NAN, 1.0).is_nan() && nan_max(1.0, f64::NAN).is_nan());
        assert!(nan_min(f64::NAN, 1.0).is_nan() && nan_min(1.0, f64::NAN).is_nan());
        assert_eq!((nan_max(1.0, 2.0), nan_min(1.0, 2.0)), (2.0, 1.0));
    }

    #[test]
    fn sum_is_thread_count_independent() {
        let f = |i: usize| 1.0 / (1.0 + i as f64);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| super::sum(100_000, f));
        let two = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap()
            .install(|| super::sum(100_000, f));
        assert_eq!(one.to_bits(), two.to_bits());
    }
}
