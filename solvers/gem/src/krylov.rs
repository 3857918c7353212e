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
/// stored in CSR (column indices ascending, the diagonal last in each row).
pub(crate) struct Ic0 {
    rowptr: Vec<usize>,
    colidx: Vec<usize>,
    val: Vec<f64>,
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
                    rowptr,
                    colidx,
                    val,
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
                s -= self.val[p] * z[self.colidx[p]];
            }
            z[i] = s / self.val[hi - 1];
        }
        // Lᵀ z = y (rows descending, scattering row i's off-diagonal entries).
        for i in (0..n).rev() {
            let (lo, hi) = (self.rowptr[i], self.rowptr[i + 1]);
            let zi = z[i] / self.val[hi - 1];
            z[i] = zi;
            for p in lo..hi - 1 {
                z[self.colidx[p]] -= self.val[p] * zi;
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
    let n = b.len();
    let mut r = vec![0.0; n];
    sym_upper_mv(a, x, &mut r);
    r.iter_mut().zip(b).for_each(|(ri, bi)| *ri = bi - *ri);
    let mut z = vec![0.0; n];
    pre.apply(b, &mut z);
    let bb = dot(b, &z).max(f64::MIN_POSITIVE);
    pre.apply(&r, &mut z);
    let mut rz = dot(&r, &z);
    let mut p = z.clone();
    let mut ap = vec![0.0; n];
    let (mut diag, mut off) = (Vec::new(), Vec::new());
    let (mut alpha_prev, mut beta_prev) = (0.0f64, 0.0f64);
    let mut kappa = 1.0;
    let mut next_estimate = 0;
    let mut steps = 0;
    let mut converged = false;
    loop {
        if rz <= 0.0 || !rz.is_finite() {
            converged = rz == 0.0;
            break;
        }
        let rel = (rz / bb).sqrt();
        if rel * (KAPPA_SAFETY * kappa).sqrt() <= tol {
            // Refresh the estimate before accepting (it only grows with the Krylov space).
            if !diag.is_empty() {
                kappa = kappa.max(kappa_of(&diag, &off));
            }
            if rel * (KAPPA_SAFETY * kappa).sqrt() <= tol {
                converged = true;
                break;
            }
        }
        if steps >= max_steps {
            break;
        }
        sym_upper_mv(a, &p, &mut ap);
        let pap = dot(&p, &ap);
        if !(pap > 0.0 && pap.is_finite()) {
            break;
        }
        let alpha = rz / pap;
        x.iter_mut().zip(&p).for_each(|(xi, pi)| *xi += alpha * pi);
        r.iter_mut()
            .zip(&ap)
            .for_each(|(ri, api)| *ri -= alpha * api);
        pre.apply(&r, &mut z);
        let rz_new = dot(&r, &z);
        let beta = rz_new / rz;
        // Lanczos tridiagonal from the CG coefficients.
        diag.push(
            1.0 / alpha
                + if steps > 0 {
                    beta_prev / alpha_prev
                } else {
                    0.0
                },
        );
        off.push(beta.max(0.0).sqrt() / alpha);
        alpha_prev = alpha;
        beta_prev = beta;
        rz = rz_new;
        p.iter_mut()
            .zip(&z)
            .for_each(|(pi, zi)| *pi = zi + beta * *pi);
        steps += 1;
        if steps >= next_estimate {
            kappa = kappa.max(kappa_of(&diag, &off));
            next_estimate = steps + steps / 4 + 4;
            if kappa >= KAPPA_MAX {
                break;
            }
        }
    }
    PcgOutcome {
        steps,
        converged,
        kappa,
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

    /// The 1D Laplacian tridiag(−1, 2, −1) of size n: IC(0) is exact (no fill), so PCG converges
    /// in one step; the eigenvalues `2 − 2cos(kπ/(n+1))` are known, and the Lanczos estimate of
    /// an unpreconditioned run must approach `κ = λ_max/λ_min` within 1 %.
    #[test]
    fn laplacian_ic0_is_exact_and_lanczos_finds_kappa() {
        let n = 50;
        let mut colptr = vec![0];
        let (mut rowval, mut nzval) = (vec![], vec![]);
        for j in 0..n {
            if j > 0 {
                rowval.push(j - 1);
                nzval.push(-1.0);
            }
            rowval.push(j);
            nzval.push(2.0);
            colptr.push(rowval.len());
        }
        let a = CscMatrix::new(n, n, colptr, rowval, nzval);
        let pre = Ic0::new(&a).unwrap();
        assert_eq!(pre.shift, 0.0);
        let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut x = vec![0.0; n];
        let out = pcg(&a, &pre, &b, &mut x, 1e-12, 10);
        assert!(out.converged && out.steps <= 1, "{out:?}");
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
}
