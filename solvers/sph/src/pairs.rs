//! Per-pair kernel values for one step: `W_ab` and `F_ab` (with `∇_a W_ab = (x_a − x_b) F_ab`,
//! see [`crate::kernel`]) for every entry of a [`NeighborList`], computed once and reused by the
//! density, velocity-gradient and momentum sums. The separation is recomputed from the
//! positions where a gradient is needed ([`PairKernel::grad`]): 16 bytes per pair streamed
//! instead of 32, which is what these memory-bound sums pay for. Entries beyond the support `2h` (the list's skin) hold exact zeros and are skipped by
//! the sums, so they never change a result.

use crate::kernel::Kernel;
use crate::neighbors::{DomainBox, NeighborList};
use rayon::prelude::*;

/// The most rows one rayon job takes in the per-particle pair sums. Rayon splits an indexed
/// range in halves and splits further only when a thread steals, which left one thread idle for
/// a sixth of the velocity-gradient pass on two threads (interior rows are heavy, the rows of
/// boundary particles far from the material nearly free, and they sit at the end): at 100k
/// particles that pass scaled 1.61 from one to two threads and 1.96 with jobs of at most 1,024
/// rows (`step_ab 100 25 40 20 1|2`, session 13). The results do not depend on it.
pub const PAR_ROWS: usize = 1024;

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
        k: &impl Kernel,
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

    /// [`PairKernel::compute`] and, in the same pass over each row, the summation density of
    /// eq. (5.17), `ρ̃_a = m_a W(0) + Σ_b m_b W_ab`, summed in the row's order exactly as
    /// [`crate::density::summation`] does (bit-identical). One stream over the list instead of
    /// two, and no `owner` array read (parallel over blocks of rows).
    #[allow(clippy::too_many_arguments)]
    pub fn compute_with_density(
        &mut self,
        list: &NeighborList,
        x: &[[f64; 3]],
        bx: &DomainBox,
        k: &impl Kernel,
        m: &[f64],
        w0: f64,
        rho_tilde: &mut [f64],
    ) {
        const ROWS: usize = 256;
        let m_pairs = list.pairs();
        self.w.resize(m_pairs, 0.0);
        self.f.resize(m_pairs, 0.0);
        let support2 = k.support() * k.support();
        let n = rho_tilde.len();
        let mut blocks = Vec::with_capacity(n / ROWS + 1);
        let (mut w, mut f, mut rho) = (&mut self.w[..], &mut self.f[..], &mut rho_tilde[..]);
        let mut r0 = 0;
        while r0 < n {
            let r1 = (r0 + ROWS).min(n);
            let len = list.offsets[r1] - list.offsets[r0];
            let (wb, wr) = std::mem::take(&mut w).split_at_mut(len);
            let (fb, fr) = std::mem::take(&mut f).split_at_mut(len);
            let (rb, rr) = std::mem::take(&mut rho).split_at_mut(r1 - r0);
            (w, f, rho) = (wr, fr, rr);
            blocks.push((r0, wb, fb, rb));
            r0 = r1;
        }
        blocks
            .into_par_iter()
            .with_max_len(PAR_ROWS / ROWS)
            .for_each(|(r0, w, f, rho)| {
                let base = list.offsets[r0];
                let mut r2s = Vec::new();
                for (i, out) in rho.iter_mut().enumerate() {
                    let a = r0 + i;
                    let rg = list.range(a);
                    let idx = &list.indices[rg.clone()];
                    // in stages over the row: squared distances (gathers), then the kernel on all
                    // of them (selects only, so the loop vectorises), then the density sum
                    r2s.clear();
                    r2s.extend(idx.iter().map(|&j| {
                        let d = bx.separation(&x[a], &x[j as usize]);
                        d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
                    }));
                    let (wr, fr) = (
                        &mut w[rg.start - base..rg.end - base],
                        &mut f[rg.start - base..rg.end - base],
                    );
                    for ((wv, fv), &r2) in wr.iter_mut().zip(fr.iter_mut()).zip(&r2s) {
                        let (wk, fk) = k.w_f(r2);
                        let inside = r2 < support2;
                        *wv = if inside { wk } else { 0.0 };
                        *fv = if inside { fk } else { 0.0 };
                    }
                    // `m_j · 0` adds +0 to a positive sum: the outside entries change no bit
                    let mut s = m[a] * w0;
                    for (&j, &wv) in idx.iter().zip(wr.iter()) {
                        s += m[j as usize] * wv;
                    }
                    *out = s;
                }
            });
    }

    /// The entries of row `a` inside the support as `(b, F_ab)`, in the row's order (slices
    /// zipped: no bounds check per entry). The support is read from `F` (`F ≠ 0` exactly where
    /// `W ≠ 0` for the cubic spline and the Wendland C² kernel: both vanish only from `q = 2` on), so that the gradient
    /// sums, which need `F` anyway, never stream the `W` array.
    #[inline]
    pub fn row<'a>(
        &'a self,
        list: &'a NeighborList,
        a: usize,
    ) -> impl Iterator<Item = (usize, f64)> + 'a {
        let r = list.range(a);
        list.indices[r.clone()]
            .iter()
            .zip(&self.f[r])
            .filter(|(_, &f)| f != 0.0)
            .map(|(&b, &f)| (b as usize, f))
    }

    /// `∇_a W_ab = (x_a − x_b) F_ab` from `F_ab` and the positions.
    #[inline]
    pub fn grad_of(f: f64, xa: &[f64; 3], xb: &[f64; 3], bx: &DomainBox) -> [f64; 3] {
        let d = bx.separation(xa, xb);
        [d[0] * f, d[1] * f, d[2] * f]
    }

    /// `∇_a W_ab` of entry `e` (pair `a`, `b`), from the positions.
    #[inline]
    pub fn grad(&self, e: usize, xa: &[f64; 3], xb: &[f64; 3], bx: &DomainBox) -> [f64; 3] {
        Self::grad_of(self.f[e], xa, xb, bx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::CubicSpline;
    use crate::neighbors::CellList;

    /// The fused pass gives bit for bit the arrays of `compute` and the density of
    /// `density::summation` (a jittered lattice, periodic in x, list with a skin so that some
    /// entries lie beyond the support).
    #[test]
    fn fused_density_pass_is_bit_identical() {
        let bx = DomainBox {
            lo: [0.0; 3],
            hi: [0.1, 0.08, 0.06],
            periodic: [true, false, false],
        };
        let dx = 0.01;
        let k = CubicSpline::new(1.2 * dx);
        let mut s = 11u64;
        let mut jitter = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.3 * dx
        };
        let mut x = Vec::new();
        for i in 0..10 {
            for j in 0..8 {
                for l in 0..6 {
                    let mut p = [
                        (i as f64 + 0.5) * dx + jitter(),
                        (j as f64 + 0.5) * dx + jitter(),
                        (l as f64 + 0.5) * dx + jitter(),
                    ];
                    bx.wrap(&mut p);
                    x.push(p);
                }
            }
        }
        let m: Vec<f64> = (0..x.len()).map(|i| 1.0 + 0.01 * (i % 7) as f64).collect();
        let radius = k.support() + 0.3 * dx;
        let mut cells = CellList::new(bx, radius).unwrap();
        cells.bin(&x);
        let list = NeighborList::build(&cells, radius);
        let w0 = k.w(0.0);
        let mut a = PairKernel::default();
        a.compute(&list, &x, &bx, &k);
        let mut rho_a = vec![0.0; x.len()];
        crate::density::summation(&list, &a, &m, w0, &mut rho_a);
        let mut b = PairKernel::default();
        let mut rho_b = vec![0.0; x.len()];
        b.compute_with_density(&list, &x, &bx, &k, &m, w0, &mut rho_b);
        assert!(a.w.contains(&0.0), "some entries beyond the support");
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.w), bits(&b.w));
        assert_eq!(bits(&a.f), bits(&b.f));
        assert_eq!(bits(&rho_a), bits(&rho_b));
        // F vanishes exactly where W does (what `row` relies on).
        assert!(a
            .w
            .iter()
            .zip(&a.f)
            .all(|(w, f)| (*w == 0.0) == (*f == 0.0)));
    }
}
