//! The equality-constrained fast path: when the inequality constraints `B f ≥ 0` are inactive at
//! the optimum (the usual case: ch. 2.3.1 notes that eq. 2.13c "does not influence the solution
//! … except when significant noise is present"), the optimum of eqs. 2.13/2.14 is the solution of
//! the KKT system of the equality-constrained QP
//!
//! ```text
//! [ H    K_mᵀ ] [f]   [ −q  ]        H = K̂_sᵀK̂_s (+ λ̂² I),  q = −K̂_sᵀ b̂_s
//! [ K_m  0    ] [y] = [ b_m ]
//! ```
//!
//! One sparse LDLᵀ (clarabel's QDLDL, quasi-definite with a static regularisation `δ` removed by
//! iterative refinement) replaces the ~10 factorisations of the interior-point method. The
//! result is accepted only if the KKT residual is at round-off level and the forces satisfy
//! `B f ≥ 0` and the cones to the interior-point feasibility tolerance; then it *is* the optimum of
//! the constrained problem (a minimiser of a relaxation that is feasible for the original).
//! Otherwise, for linear constraints (2D, or normal-only), a primal active-set iteration adds
//! the violated rows of `B` as equalities and drops rows with negative multipliers, re-solving
//! the enlarged KKT system, for a few rounds; its result is accepted
//! only when the KKT conditions hold (primal feasibility to the interior-point tolerance and
//! non-negative multipliers). Failing that, the interior-point method runs as usual.

use clarabel::algebra::CscMatrix;
use clarabel::qdldl::{QDLDLFactorisation, QDLDLSettingsBuilder};

/// Static regularisation of the dimensionless KKT matrix (entries of order 1).
const DELTA: f64 = 1e-10;

pub(crate) struct DirectKkt {
    fact: QDLDLFactorisation<f64>,
    /// The problem data, kept to build active-set variants ([`DirectKkt::with_rows`]).
    h: CscMatrix<f64>,
    km: CscMatrix<f64>,
    q: Vec<f64>,
    bm: Vec<f64>,
    /// Unregularised upper triangle, for residuals.
    kkt: CscMatrix<f64>,
    /// Positions of the diagonal of `H` in `kkt.nzval`.
    hdiag: Vec<usize>,
    nnz_h: usize,
    rhs: Vec<f64>,
    nf: usize,
}

fn sym_upper_mv(a: &CscMatrix<f64>, x: &[f64], y: &mut [f64]) {
    y.iter_mut().for_each(|v| *v = 0.0);
    for j in 0..a.n {
        for p in a.colptr[j]..a.colptr[j + 1] {
            let i = a.rowval[p];
            let v = a.nzval[p];
            y[i] += v * x[j];
            if i != j {
                y[j] += v * x[i];
            }
        }
    }
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

impl DirectKkt {
    /// Number of equality rows (`K̂_m` plus any active rows).
    pub(crate) fn n_eq(&self) -> usize {
        self.km.m
    }

    /// Replaces the linear term `q` (same length as at construction).
    pub(crate) fn update_q(&mut self, q: &[f64]) -> bool {
        if q.len() != self.nf {
            return false;
        }
        self.q.copy_from_slice(q);
        for (r, x) in self.rhs.iter_mut().zip(q) {
            *r = -x;
        }
        true
    }

    /// Solves with iterative refinement; returns `f̂` if the relative KKT residual reaches `1e-13`.
    pub(crate) fn solve(&mut self) -> Option<Vec<f64>> {
        let mut x = self.solve_full()?;
        x.truncate(self.nf);
        Some(x)
    }

    /// `h`: upper triangle of `H` (`nf × nf`, full diagonal stored); `km`: `K̂_m` (`nm × nf`).
    pub(crate) fn new(
        h: &CscMatrix<f64>,
        km: &CscMatrix<f64>,
        q: &[f64],
        bm: &[f64],
    ) -> Option<DirectKkt> {
        let nf = h.n;
        let nm = km.m;
        let n = nf + nm;
        // Row-wise copy of K̂_m = columns of the upper-right block K̂_mᵀ.
        let mut rowcnt = vec![0usize; nm + 1];
        for &r in &km.rowval {
            rowcnt[r + 1] += 1;
        }
        for r in 0..nm {
            rowcnt[r + 1] += rowcnt[r];
        }
        let nnz_h = h.nzval.len();
        let nnz = nnz_h + km.nzval.len() + nm;
        let mut colptr = Vec::with_capacity(n + 1);
        let mut rowval = Vec::with_capacity(nnz);
        let mut nzval = Vec::with_capacity(nnz);
        colptr.extend_from_slice(&h.colptr);
        rowval.extend_from_slice(&h.rowval);
        nzval.extend_from_slice(&h.nzval);
        let mut hdiag = Vec::with_capacity(nf);
        for j in 0..nf {
            let last = h.colptr[j + 1].checked_sub(1)?;
            if h.colptr[j + 1] == h.colptr[j] || h.rowval[last] != j {
                return None;
            }
            hdiag.push(last);
        }
        let mut tmp_row = vec![0usize; km.nzval.len()];
        let mut tmp_val = vec![0.0; km.nzval.len()];
        let mut next = rowcnt.clone();
        for j in 0..nf {
            for p in km.colptr[j]..km.colptr[j + 1] {
                let r = km.rowval[p];
                tmp_row[next[r]] = j;
                tmp_val[next[r]] = km.nzval[p];
                next[r] += 1;
            }
        }
        for i in 0..nm {
            rowval.extend_from_slice(&tmp_row[rowcnt[i]..rowcnt[i + 1]]);
            nzval.extend_from_slice(&tmp_val[rowcnt[i]..rowcnt[i + 1]]);
            rowval.push(nf + i);
            nzval.push(0.0);
            colptr.push(rowval.len());
        }
        let kkt = CscMatrix::new(n, n, colptr, rowval, nzval);
        let mut reg = kkt.clone();
        for &p in &hdiag {
            reg.nzval[p] += DELTA;
        }
        for i in 0..nm {
            let p = reg.colptr[nf + i + 1] - 1;
            reg.nzval[p] -= DELTA;
        }
        let mut signs = vec![1i8; nf];
        signs.extend(std::iter::repeat_n(-1i8, nm));
        let settings = QDLDLSettingsBuilder::default().Dsigns(signs).build().ok()?;
        let fact = QDLDLFactorisation::new(&reg, Some(settings)).ok()?;
        let mut rhs: Vec<f64> = q.iter().map(|x| -x).collect();
        rhs.extend_from_slice(bm);
        Some(DirectKkt {
            fact,
            h: h.clone(),
            km: km.clone(),
            q: q.to_vec(),
            bm: bm.to_vec(),
            kkt,
            hdiag,
            nnz_h,
            rhs,
            nf,
        })
    }

    /// Replaces the values of `H` (same pattern as at construction) and refactors.
    pub(crate) fn update_h(&mut self, hvals: &[f64]) -> bool {
        if hvals.len() != self.nnz_h {
            return false;
        }
        self.kkt.nzval[..self.nnz_h].copy_from_slice(hvals);
        self.h.nzval.copy_from_slice(hvals);
        let mut vals = hvals.to_vec();
        for &p in &self.hdiag {
            vals[p] += DELTA;
        }
        let idx: Vec<usize> = (0..self.nnz_h).collect();
        self.fact.update_values(&idx, &vals);
        self.fact.refactor().is_ok()
    }

    /// The same problem with the rows `rows` of `g` (`G f ≥ 0`) added as equalities `G_W f = 0`
    /// (an active set). Its solution's trailing entries are `−z_W`, minus the multipliers of the
    /// active rows (optimality needs `z_W ≥ 0`).
    pub(crate) fn with_rows(&self, g: &CscMatrix<f64>, rows: &[usize]) -> Option<DirectKkt> {
        let nm = self.km.m;
        let mut pos = vec![usize::MAX; g.m];
        for (k, &r) in rows.iter().enumerate() {
            pos[r] = nm + k;
        }
        let nf = self.km.n;
        let mut b = crate::assembly::CscBuild::new(
            nm + rows.len(),
            nf,
            self.km.nzval.len() + 2 * rows.len(),
        );
        for j in 0..nf {
            for p in self.km.colptr[j]..self.km.colptr[j + 1] {
                b.push(self.km.rowval[p], self.km.nzval[p]);
            }
            for p in g.colptr[j]..g.colptr[j + 1] {
                if pos[g.rowval[p]] != usize::MAX {
                    b.push(pos[g.rowval[p]], g.nzval[p]);
                }
            }
            b.end_col();
        }
        let mut rhs = self.bm.clone();
        rhs.extend(std::iter::repeat_n(0.0, rows.len()));
        DirectKkt::new(&self.h, &b.finish(), &self.q, &rhs)
    }

    /// Solves with iterative refinement; returns `[f̂, y]` if the relative KKT residual reaches
    /// `1e-13`.
    pub(crate) fn solve_full(&mut self) -> Option<Vec<f64>> {
        let n = self.rhs.len();
        let bnorm = norm(&self.rhs);
        let mut x = self.rhs.clone();
        self.fact.solve(&mut x);
        let mut kx = vec![0.0; n];
        for _ in 0..20 {
            sym_upper_mv(&self.kkt, &x, &mut kx);
            let mut r: Vec<f64> = self.rhs.iter().zip(&kx).map(|(b, k)| b - k).collect();
            let rn = norm(&r);
            if !rn.is_finite() {
                return None;
            }
            if rn <= 1e-13 * bnorm.max(f64::MIN_POSITIVE) {
                return Some(x);
            }
            self.fact.solve(&mut r);
            for (xi, di) in x.iter_mut().zip(&r) {
                *xi += di;
            }
        }
        None
    }
}
