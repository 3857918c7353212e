//! Per-pair kernel values for one step: `W_ab` and `F_ab` (with `∇_a W_ab = (x_a − x_b) F_ab`,
//! see [`crate::kernel`]) for every entry of a [`NeighborList`], computed once and reused by the
//! density, velocity-gradient and momentum sums. The separation is recomputed from the
//! positions where a gradient is needed ([`PairKernel::grad`]): 16 bytes per pair streamed
//! instead of 32, which is what these memory-bound sums pay for. Entries beyond the support `2h` (the list's skin) hold exact zeros and are skipped by
//! the sums, so they never change a result.

use crate::kernel::CubicSpline;
use crate::neighbors::{DomainBox, NeighborList};
use rayon::prelude::*;

/// `W` and `F` aligned with `list.indices`.
#[derive(Clone, Debug, Default)]
pub struct PairKernel {
    pub w: Vec<f64>,
    pub f: Vec<f64>,
}

impl PairKernel {
    /// Fills the arrays for the current positions (parallel over entries, no reduction).
    pub fn compute(
        &mut self,
        list: &NeighborList,
        x: &[[f64; 3]],
        bx: &DomainBox,
        k: &CubicSpline,
    ) {
        let m = list.pairs();
        self.w.resize(m, 0.0);
        self.f.resize(m, 0.0);
        let support2 = k.support() * k.support();
        self.w
            .par_iter_mut()
            .zip(self.f.par_iter_mut())
            .enumerate()
            .with_min_len(4096)
            .for_each(|(e, (w, g))| {
                let i = list.owner[e] as usize;
                let j = list.indices[e] as usize;
                let d = bx.separation(&x[i], &x[j]);
                let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                if r2 < support2 {
                    let (wv, f) = k.w_f(r2);
                    *w = wv;
                    *g = f;
                } else {
                    *w = 0.0;
                    *g = 0.0;
                }
            });
    }

    /// Whether entry `e` lies inside the support. Read from `F` (`F ≠ 0` exactly where `W ≠ 0`
    /// for the cubic spline: both vanish only from `q = 2` on), so that the gradient sums, which
    /// read `F` anyway, never stream the `W` array: 8 bytes per pair less in each (bit-identical
    /// results, measured with the `step_ab` example's checksum).
    #[inline]
    pub fn inside(&self, e: usize) -> bool {
        self.f[e] != 0.0
    }

    /// `∇_a W_ab` of entry `e` (pair `a`, `b`), from the positions.
    #[inline]
    pub fn grad(&self, e: usize, xa: &[f64; 3], xb: &[f64; 3], bx: &DomainBox) -> [f64; 3] {
        let d = bx.separation(xa, xb);
        let f = self.f[e];
        [d[0] * f, d[1] * f, d[2] * f]
    }
}
