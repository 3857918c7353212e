//! Per-pair kernel values for one step: `W_ab` and `∇_a W_ab` for every entry of a
//! [`NeighborList`], computed once and reused by the density, velocity-gradient and momentum
//! sums. Entries beyond the support `2h` (the list's skin) hold exact zeros and are skipped by
//! the sums, so they never change a result.

use crate::kernel::CubicSpline;
use crate::neighbors::{DomainBox, NeighborList};
use rayon::prelude::*;

/// `W` and `∇W` aligned with `list.indices`.
#[derive(Clone, Debug, Default)]
pub struct PairKernel {
    pub w: Vec<f64>,
    pub grad: Vec<[f64; 3]>,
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
        self.grad.resize(m, [0.0; 3]);
        let support2 = k.support() * k.support();
        self.w
            .par_iter_mut()
            .zip(self.grad.par_iter_mut())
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
                    *g = [d[0] * f, d[1] * f, d[2] * f];
                } else {
                    *w = 0.0;
                    *g = [0.0; 3];
                }
            });
    }
}
