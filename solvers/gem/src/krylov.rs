//! Preconditioned conjugate gradients on a symmetric positive definite matrix stored as its upper
//! triangle (CSC), with an incomplete-Cholesky IC(0) preconditioner: the iterative inner solve of
//! [`crate::normal`] for large packings, where a direct factorisation of a 3D contact graph costs
//! O(N²) whatever the ordering.
//!
//! Stopping rule. With `M = P^{-1/2} A P^{-1/2}` (`P = L Lᵀ` the preconditioner), the error
//! `e = x − x*` of an iterate satisfies, in the energy norm,
//!
//! ```text
//! ‖e‖_A / ‖x*‖_A ≤ √κ(M) · √(rᵀP⁻¹r) / √(bᵀP⁻¹b)
//! ```
//!
//! (`‖e‖²_A = r̃ᵀM⁻¹r̃ ≤ ‖r̃‖²/λ_min(M)`, `‖x*‖²_A = b̃ᵀM⁻¹b̃ ≥ ‖b̃‖²/λ_max(M)`, `r̃ = P^{-1/2} r`),
//! and `rᵀP⁻¹r = rᵀz` is at hand in PCG. `κ(M)` is estimated by the extreme eigenvalues of the
//! Lanczos tridiagonal matrix built from the CG coefficients (Ritz values, which converge to the
//! extreme eigenvalues first; the estimate is a lower bound, so it is multiplied by
//! [`KAPPA_SAFETY`]). PCG stops when the bound is below the requested tolerance.

use clarabel::algebra::CscMatrix;

/// Factor on the Lanczos estimate of `κ(M)` in the stopping rule (the Ritz estimate is a lower
/// bound of the true condition number).
const KAPPA_SAFETY: f64 = 10.0;

/// A Lanczos estimate of `κ(M)` at or above this stops PCG as not converged: the matrix is
/// numerically singular at the level of the rank test's pivot threshold
/// (`1 / crate::normal::RANK_PIVOT_TOL`).
const KAPPA_MAX: f64 = 1.0 / crate::normal::RANK_PIVOT_TOL;

/// `y = A x` for a symmetric `A` stored as its upper triangle (CSC).
pub(crate) fn sym_upper_mv(a: &CscMatrix<f64>, x: &[f64], y: &mut [f64]) {
    y.iter_mut().for_each(|v| *v = 0.0);
    for j in 0..a.n {
        let xj = x[j];
        let mut yj = 0.0;
        for p in a.colptr[j]..a.colptr[j + 1] {
            let i = a.rowval[p];
            let v = a.nzval[p];
            y[i] += v * xj;
            if i != j {
                yj += v * x[i];
            }
        }
        y[j] += yj;
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Incomplete Cholesky factor `L` (zero fill: the pattern of the lower triangle of `A`), rows
/// stored in CSR (column indices ascending, the diagonal last in each row). Decision: the
/// factor is computed in f64 and stored as f32 values with u32 column indices (8 instead of 16
/// bytes per non-zero: PCG is memory-bound, and the two triangular solves read the factor
/// twice per step). `P = L Lᵀ` with the rounded `L` is still symmetric positive definite and
/// applied exactly (f64 arithmetic), so only the iteration count, not the accuracy of the
/// converged solution, depends on the rounding.
pub(crate) struct Ic0 {
    rowptr: Vec<usize>,
    colidx: Vec<u32>,
    val: Vec<f32>,
    /// The diagonal shift `α` of `A + α diag(A)` that made the factorisation succeed.
    #[cfg_attr(not(test), allow(dead_code))]
    pub(crate) shift: f64,
}

impl Ic0 {
    /// IC(0) of `A` (upper triangle, CSC = lower triangle by rows); a non-positive pivot retries
    /// with the shifted matrix `A + α diag(A)`, `α = 1e-3, 1e-2, 1e-1, 1` (Manteuffel's shift).
    /// `None` when a diagonal entry is not positive or every shift fails.
    pub(crate) fn new(a: &CscMatrix<f64>) -> Option<Ic0> {
        let n = a.n;
        u32::try_from(n).ok()?;
        let mut rowptr = Vec::with_capacity(n + 1);
        rowptr.push(0);
        let mut colidx = Vec::with_capacity(a.rowval.len());
        let mut base = Vec::with_capacity(a.rowval.len());
        let mut entries: Vec<(usize, f64)> = Vec::new();
        for j in 0..n {
            entries.clear();
            entries.extend((a.colptr[j]..a.colptr[j + 1]).map(|p| (a.rowval[p], a.nzval[p])));
            entries.sort_unstable_by_key(|e| e.0);
            if entries.last().map(|e| e.0) != Some(j) || entries.last()?.1 <= 0.0 {
                return None; // missing or non-positive diagonal
            }
            for &(i, v) in &entries {
                colidx.push(i);
                base.push(v);
            }
            rowptr.push(colidx.len());
        }
        let mut w = vec![0.0; n];
        for shift in [0.0, 1e-3, 1e-2, 1e-1, 1.0] {
            let mut val = base.clone();
            let mut ok = true;
            'rows: for i in 0..n {
                let (lo, hi) = (rowptr[i], rowptr[i + 1]);
                for p in lo..hi - 1 {
                    let k = colidx[p];
                    let mut s = val[p];
                    for q in rowptr[k]..rowptr[k + 1] - 1 {
                        s -= val[q] * w[colidx[q]];
                    }
                    let lik = s / val[rowptr[k + 1] - 1];
                    val[p] = lik;
                    w[k] = lik;
                }
                let mut d = val[hi - 1] * (1.0 + shift);
                for p in lo..hi - 1 {
                    d -= val[p] * val[p];
                    w[colidx[p]] = 0.0;
                }
                if !(d > 0.0 && d.is_finite()) {
                    ok = false;
                    break 'rows;
                }
                val[hi - 1] = d.sqrt();
            }
            if ok {
                return Some(Ic0 {
                    colidx: colidx.iter().map(|&c| c as u32).collect(),
                    val: val.iter().map(|&v| v as f32).collect(),
                    rowptr,
                    shift,
                });
            }
            w.iter_mut().for_each(|x| *x = 0.0);
        }
        None
    }

    /// `z = (L Lᵀ)⁻¹ r`.
    pub(crate) fn apply(&self, r: &[f64], z: &mut [f64]) {
        let n = r.len();
        // L y = r (rows ascending), y stored in z.
        for i in 0..n {
            let (lo, hi) = (self.rowptr[i], self.rowptr[i + 1]);
            let mut s = r[i];
            for p in lo..hi - 1 {
                s -= f64::from(self.val[p]) * z[self.colidx[p] as usize];
            }
            z[i] = s / f64::from(self.val[hi - 1]);
        }
        // Lᵀ z = y (rows descending, scattering row i's off-diagonal entries).
        for i in (0..n).rev() {
            let (lo, hi) = (self.rowptr[i], self.rowptr[i + 1]);
            let zi = z[i] / f64::from(self.val[hi - 1]);
            z[i] = zi;
            for p in lo..hi - 1 {
                z[self.colidx[p] as usize] -= f64::from(self.val[p]) * zi;
            }
        }
    }
}

impl Ic0 {
    /// `z_k = (L Lᵀ)⁻¹ r_k` for two vectors in one pass over the factor per triangle.
    pub(crate) fn apply2(&self, r: [&[f64]; 2], z: [&mut [f64]; 2]) {
        let [z0, z1] = z;
        let n = r[0].len();
        for i in 0..n {
            let (lo, hi) = (self.rowptr[i], self.rowptr[i + 1]);
            let (mut s0, mut s1) = (r[0][i], r[1][i]);
            for p in lo..hi - 1 {
                let (v, c) = (f64::from(self.val[p]), self.colidx[p] as usize);
                s0 -= v * z0[c];
                s1 -= v * z1[c];
            }
            let d = f64::from(self.val[hi - 1]);
            z0[i] = s0 / d;
            z1[i] = s1 / d;
        }
        for i in (0..n).rev() {
            let (lo, hi) = (self.rowptr[i], self.rowptr[i + 1]);
            let d = f64::from(self.val[hi - 1]);
            let (zi0, zi1) = (z0[i] / d, z1[i] / d);
            z0[i] = zi0;
            z1[i] = zi1;
            for p in lo..hi - 1 {
                let (v, c) = (f64::from(self.val[p]), self.colidx[p] as usize);
                z0[c] -= v * zi0;
                z1[c] -= v * zi1;
            }
        }
    }
}

/// Outcome of [`pcg`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct PcgOutcome {
    pub(crate) steps: usize,
    pub(crate) converged: bool,
    /// Lanczos estimate of `κ(M)` (without the safety factor).
    pub(crate) kappa: f64,
}

/// Extreme eigenvalues of the symmetric tridiagonal matrix (`diag`, `off`) by Sturm-sequence
/// bisection.
fn tridiag_extremes(diag: &[f64], off: &[f64]) -> (f64, f64) {
    let k = diag.len();
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for i in 0..k {
        let r = off.get(i).map_or(0.0, |x| x.abs()) + if i > 0 { off[i - 1].abs() } else { 0.0 };
        lo = lo.min(diag[i] - r);
        hi = hi.max(diag[i] + r);
    }
    // Number of eigenvalues below x.
    let count = |x: f64| {
        let mut c = 0;
        let mut q = 1.0f64;
        for i in 0..k {
            let o2 = if i > 0 { off[i - 1] * off[i - 1] } else { 0.0 };
            q = diag[i] - x - if i > 0 { o2 / q } else { 0.0 };
            if q == 0.0 {
                q = f64::MIN_POSITIVE;
            }
            if q < 0.0 {
                c += 1;
            }
        }
        c
    };
    let bisect = |idx: usize| {
        let (mut a, mut b) = (lo, hi);
        for _ in 0..100 {
            let m = 0.5 * (a + b);
            if count(m) > idx {
                b = m;
            } else {
                a = m;
            }
            if b - a <= 1e-14 * b.abs().max(a.abs()) {
                break;
            }
        }
        0.5 * (a + b)
    };
    (bisect(0), bisect(k - 1))
}

/// PCG on `A x = b` (`A` the upper triangle of an SPD matrix) from `x` (in/out), until the
/// energy-norm bound of the module doc is at most `tol`, or `max_steps` steps, or the Lanczos
/// estimate of `κ(M)` reaches [`KAPPA_MAX`] (numerically singular: not converged).
pub(crate) fn pcg(
    a: &CscMatrix<f64>,
    pre: &Ic0,
    b: &[f64],
    x: &mut [f64],
    tol: f64,
    max_steps: usize,
) -> PcgOutcome {
    let mut cg = Cg::start(a, pre, b, x, tol);
    while cg.active(max_steps) {
        sym_upper_mv(a, &cg.p, &mut cg.ap);
        if cg.update(x) {
            pre.apply(&cg.r, &mut cg.z);
            cg.finish_step();
        }
    }
    cg.outcome()
}

/// Two independent PCG solves ([`pcg`] each, same matrix and preconditioner) run in lockstep,
/// so that each step reads `A` and the factor once for both right-hand sides (PCG is
/// memory-bound); once one has stopped, the other goes on alone.
pub(crate) fn pcg_pair(
    a: &CscMatrix<f64>,
    pre: &Ic0,
    b: [&[f64]; 2],
    x: [&mut [f64]; 2],
    tol: [f64; 2],
    max_steps: usize,
) -> [PcgOutcome; 2] {
    let [x0, x1] = x;
    let mut c0 = Cg::start(a, pre, b[0], x0, tol[0]);
    let mut c1 = Cg::start(a, pre, b[1], x1, tol[1]);
    loop {
        match (c0.active(max_steps), c1.active(max_steps)) {
            (false, false) => break,
            (true, true) => {
                sym_upper_mv2(a, [&c0.p, &c1.p], [&mut c0.ap, &mut c1.ap]);
                let (u0, u1) = (c0.update(x0), c1.update(x1));
                match (u0, u1) {
                    (true, true) => pre.apply2([&c0.r, &c1.r], [&mut c0.z, &mut c1.z]),
                    (true, false) => pre.apply(&c0.r, &mut c0.z),
                    (false, true) => pre.apply(&c1.r, &mut c1.z),
                    (false, false) => {}
                }
                if u0 {
                    c0.finish_step();
                }
                if u1 {
                    c1.finish_step();
                }
            }
            (true, false) => {
                sym_upper_mv(a, &c0.p, &mut c0.ap);
                if c0.update(x0) {
                    pre.apply(&c0.r, &mut c0.z);
                    c0.finish_step();
                }
            }
            (false, true) => {
                sym_upper_mv(a, &c1.p, &mut c1.ap);
                if c1.update(x1) {
                    pre.apply(&c1.r, &mut c1.z);
                    c1.finish_step();
                }
            }
        }
    }
    [c0.outcome(), c1.outcome()]
}

/// `y_k = A x_k` for two vectors in one pass over `A` (see [`sym_upper_mv`]).
fn sym_upper_mv2(a: &CscMatrix<f64>, x: [&[f64]; 2], y: [&mut [f64]; 2]) {
    let [y0, y1] = y;
    y0.iter_mut().for_each(|v| *v = 0.0);
    y1.iter_mut().for_each(|v| *v = 0.0);
    for j in 0..a.n {
        let (xj0, xj1) = (x[0][j], x[1][j]);
        let (mut s0, mut s1) = (0.0, 0.0);
        for p in a.colptr[j]..a.colptr[j + 1] {
            let i = a.rowval[p];
            let v = a.nzval[p];
            y0[i] += v * xj0;
            y1[i] += v * xj1;
            if i != j {
                s0 += v * x[0][i];
                s1 += v * x[1][i];
            }
        }
        y0[j] += s0;
        y1[j] += s1;
    }
}

/// The state of one PCG iteration (see [`pcg`]).
struct Cg {
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    ap: Vec<f64>,
    rz: f64,
    /// `bᵀP⁻¹b`.
    bb: f64,
    tol: f64,
    /// The Lanczos tridiagonal matrix from the CG coefficients.
    diag: Vec<f64>,
    off: Vec<f64>,
    alpha: f64,
    alpha_prev: f64,
    beta_prev: f64,
    kappa: f64,
    next_estimate: usize,
    steps: usize,
    /// `Some(converged)` once stopped.
    done: Option<bool>,
}

impl Cg {
    fn start(a: &CscMatrix<f64>, pre: &Ic0, b: &[f64], x: &[f64], tol: f64) -> Cg {
        let n = b.len();
        let mut r = vec![0.0; n];
        sym_upper_mv(a, x, &mut r);
        r.iter_mut().zip(b).for_each(|(ri, bi)| *ri = bi - *ri);
        let mut z = vec![0.0; n];
        pre.apply(b, &mut z);
        let bb = dot(b, &z).max(f64::MIN_POSITIVE);
        pre.apply(&r, &mut z);
        let rz = dot(&r, &z);
        Cg {
            p: z.clone(),
            r,
            z,
            ap: vec![0.0; n],
            rz,
            bb,
            tol,
            diag: Vec::new(),
            off: Vec::new(),
            alpha: 0.0,
            alpha_prev: 0.0,
            beta_prev: 0.0,
            kappa: 1.0,
            next_estimate: 0,
            steps: 0,
            done: None,
        }
    }

    /// Applies the stopping rule; `true` while another step is to be taken.
    fn active(&mut self, max_steps: usize) -> bool {
        if self.done.is_some() {
            return false;
        }
        if self.rz <= 0.0 || !self.rz.is_finite() {
            self.done = Some(self.rz == 0.0);
            return false;
        }
        let rel = (self.rz / self.bb).sqrt();
        if rel * (KAPPA_SAFETY * self.kappa).sqrt() <= self.tol {
            // Refresh the estimate before accepting (it only grows with the Krylov space).
            if !self.diag.is_empty() {
                self.kappa = self.kappa.max(kappa_of(&self.diag, &self.off));
            }
            if rel * (KAPPA_SAFETY * self.kappa).sqrt() <= self.tol {
                self.done = Some(true);
                return false;
            }
        }
        if self.steps >= max_steps {
            self.done = Some(false);
            return false;
        }
        true
    }

    /// With `ap = A p`: the step length and the updates of `x` and `r`; `false` (stopped,
    /// not converged) on a breakdown.
    fn update(&mut self, x: &mut [f64]) -> bool {
        let pap = dot(&self.p, &self.ap);
        if !(pap > 0.0 && pap.is_finite()) {
            self.done = Some(false);
            return false;
        }
        let alpha = self.rz / pap;
        x.iter_mut()
            .zip(&self.p)
            .for_each(|(xi, pi)| *xi += alpha * pi);
        self.r
            .iter_mut()
            .zip(&self.ap)
            .for_each(|(ri, api)| *ri -= alpha * api);
        self.alpha = alpha;
        true
    }

    /// With `z = P⁻¹ r`: the new direction, the Lanczos coefficients and the `κ` estimate.
    fn finish_step(&mut self) {
        let rz_new = dot(&self.r, &self.z);
        let beta = rz_new / self.rz;
        let alpha = self.alpha;
        let prev = if self.steps > 0 {
            self.beta_prev / self.alpha_prev
        } else {
            0.0
        };
        self.diag.push(1.0 / alpha + prev);
        self.off.push(beta.max(0.0).sqrt() / alpha);
        self.alpha_prev = alpha;
        self.beta_prev = beta;
        self.rz = rz_new;
        self.p
            .iter_mut()
            .zip(&self.z)
            .for_each(|(pi, zi)| *pi = zi + beta * *pi);
        self.steps += 1;
        if self.steps >= self.next_estimate {
            self.kappa = self.kappa.max(kappa_of(&self.diag, &self.off));
            self.next_estimate = self.steps + self.steps / 4 + 4;
            if self.kappa >= KAPPA_MAX {
                self.done = Some(false);
            }
        }
    }

    fn outcome(&self) -> PcgOutcome {
        PcgOutcome {
            steps: self.steps,
            converged: self.done == Some(true),
            kappa: self.kappa,
        }
    }
}

fn kappa_of(diag: &[f64], off: &[f64]) -> f64 {
    let (lo, hi) = tridiag_extremes(diag, &off[..diag.len() - 1]);
    if lo > 0.0 {
        hi / lo
    } else {
        f64::INFINITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The upper triangle of tridiag(−1, `diag(j)`, −1) of size `n`, in CSC.
    fn tridiagonal(n: usize, diag: impl Fn(usize) -> f64) -> CscMatrix<f64> {
        let mut colptr = vec![0];
        let (mut rowval, mut nzval) = (vec![], vec![]);
        for j in 0..n {
            if j > 0 {
                rowval.push(j - 1);
                nzval.push(-1.0);
            }
            rowval.push(j);
            nzval.push(diag(j));
            colptr.push(rowval.len());
        }
        CscMatrix::new(n, n, colptr, rowval, nzval)
    }

    /// The 1D Laplacian tridiag(−1, 2, −1) of size n: IC(0) is exact (no fill), so PCG converges
    /// in one step, two with the factor's f32 storage (one step corrects its rounding); the eigenvalues `2 − 2cos(kπ/(n+1))` are known, and the Lanczos estimate of
    /// an unpreconditioned run must approach `κ = λ_max/λ_min` within 1 %.
    #[test]
    fn laplacian_ic0_is_exact_and_lanczos_finds_kappa() {
        let n = 50;
        let a = tridiagonal(n, |_| 2.0);
        let pre = Ic0::new(&a).unwrap();
        assert_eq!(pre.shift, 0.0);
        let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut x = vec![0.0; n];
        let out = pcg(&a, &pre, &b, &mut x, 1e-12, 10);
        assert!(out.converged && out.steps <= 2, "{out:?}");
        let mut ax = vec![0.0; n];
        sym_upper_mv(&a, &x, &mut ax);
        let res: f64 = ax.iter().zip(&b).map(|(p, q)| (p - q).powi(2)).sum::<f64>();
        assert!(res.sqrt() <= 1e-12 * dot(&b, &b).sqrt());
        // Identity preconditioner: the diagonal-only IC(0) of 2 I.
        let id = CscMatrix::new(n, n, (0..=n).collect(), (0..n).collect(), vec![1.0; n]);
        let ident = Ic0::new(&id).unwrap();
        let mut x = vec![0.0; n];
        let out = pcg(&a, &ident, &b, &mut x, 1e-13, 500);
        let t = std::f64::consts::PI / (n as f64 + 1.0);
        let exact = (2.0 - 2.0 * (n as f64 * t).cos()) / (2.0 - 2.0 * t.cos());
        assert!(out.converged, "{out:?}");
        assert!(
            (out.kappa / exact - 1.0).abs() <= 1e-2,
            "kappa {} vs {exact}",
            out.kappa
        );
    }

    /// [`pcg_pair`] takes the same steps as two [`pcg`] calls, with bitwise the same iterates
    /// (the fused kernels keep each vector's order of operations), including after one of the
    /// two has stopped (different tolerances).
    #[test]
    fn pair_equals_two_single_solves() {
        let n = 40;
        let a = tridiagonal(n, |j| 2.0 + 0.01 * j as f64);
        let id = CscMatrix::new(n, n, (0..=n).collect(), (0..n).collect(), vec![1.0; n]);
        let pre = Ic0::new(&id).unwrap();
        let b0: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let b1: Vec<f64> = (0..n).map(|i| (i as f64 * 0.11).cos()).collect();
        let tol = [1e-4, 1e-12];
        let (mut s0, mut s1) = (vec![0.0; n], vec![0.0; n]);
        let o0 = pcg(&a, &pre, &b0, &mut s0, tol[0], 500);
        let o1 = pcg(&a, &pre, &b1, &mut s1, tol[1], 500);
        let (mut p0, mut p1) = (vec![0.0; n], vec![0.0; n]);
        let [q0, q1] = pcg_pair(&a, &pre, [&b0, &b1], [&mut p0, &mut p1], tol, 500);
        assert!(o0.steps < o1.steps, "{o0:?} {o1:?}");
        assert_eq!((q0.steps, q1.steps), (o0.steps, o1.steps));
        assert_eq!((s0, s1), (p0, p1));
    }
}
