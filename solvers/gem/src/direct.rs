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
//! One sparse LDLᵀ (clarabel's QDLDL, quasi-definite with a static regularisation `δ`, removed by
//! GMRES on the unregularised system preconditioned by the factorisation) replaces the ~10
//! factorisations of the interior-point method. The
//! result is accepted only if the KKT residual is at round-off level and the forces satisfy
//! `B f ≥ 0` and the cones to the interior-point feasibility tolerance; then it *is* the optimum of
//! the constrained problem (a minimiser of a relaxation that is feasible for the original).
//! Otherwise, for linear constraints (2D, or normal-only), a primal active-set iteration adds
//! the violated rows of `B` as equalities and drops rows with negative multipliers, re-solving
//! the enlarged KKT system, for a few rounds. All rows of `B` sit in the KKT structure from the
//! start (an inactive row has zero entries and a −1 diagonal, so its multiplier is 0), so an
//! active-set change, like a new `λ`, is a numeric refactorisation on the one symbolic
//! factorisation (AMD ordering, elimination tree) of the session; its result is accepted
//! only when the KKT conditions hold (primal feasibility to the interior-point tolerance and
//! non-negative multipliers). In a `λ` sweep the rounds start from the previous `λ`'s active
//! rows, add the violated rows most violated first (halving them when the enlarged system does
//! not solve) and, after a round without progress, change only the worst half (see
//! `Session::active_set`). Failing that, the interior-point method runs as usual.

use crate::krylov::sym_upper_mv;
use clarabel::algebra::CscMatrix;
use clarabel::qdldl::{QDLDLFactorisation, QDLDLSettingsBuilder};

/// Static regularisation of the dimensionless KKT matrix (entries of order 1). Decision: 1e-12
/// (was 1e-10): the Krylov correction needs fewer steps on the nearly singular large-`λ` systems
/// (10,000-particle Tikhonov sweep: ~20 % less CPU), and every known-answer test still passes.
const DELTA: f64 = 1e-12;

pub(crate) struct DirectKkt {
    fact: QDLDLFactorisation<f64>,
    /// Number of equality rows (`K̂_m` and any inequality rows).
    nm: usize,
    /// Unregularised upper triangle, for residuals.
    kkt: CscMatrix<f64>,
    /// Positions of the diagonal of `H` in `kkt.nzval`.
    hdiag: Vec<usize>,
    nnz_h: usize,
    rhs: Vec<f64>,
    nf: usize,
    /// Inequality rows `G f ≥ 0` kept in the KKT structure (after the `K̂_m` rows), each either
    /// active (its entries, an equality `G_r f = 0`) or inactive (zero entries, diagonal −1, so
    /// its multiplier is 0): an active-set change is a numeric refactorisation on one symbolic
    /// factorisation.
    g: Option<GRows>,
    /// Values changed since the last factorisation.
    dirty: bool,
    /// The previous solve (iterative refinement, 20 steps at most: here GMRES(1), which is
    /// refinement with a residual-minimising step length), for the bench's old/new comparison.
    pub(crate) refinement_only: bool,
}

struct GRows {
    /// Equality rows before the first `G` row.
    first: usize,
    /// Per `G` row: positions of its entries in `kkt.nzval` and their values.
    entries: Vec<Vec<(usize, f64)>>,
    /// Per `G` row: position of its diagonal in `kkt.nzval`.
    diag: Vec<usize>,
    active: Vec<bool>,
}

/// Euclidean norm.
pub(crate) fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

impl DirectKkt {
    /// Non-zeros of the `L` factor (the fill-in of the session's ordering).
    pub(crate) fn nnz_l(&self) -> usize {
        self.fact.nnzL()
    }

    /// Non-zeros of the (upper-triangle) KKT matrix.
    pub(crate) fn nnz_kkt(&self) -> usize {
        self.kkt.nzval.len()
    }

    /// Number of equality rows before the inequality rows (`K̂_m`).
    pub(crate) fn n_eq(&self) -> usize {
        self.g.as_ref().map_or(self.nm, |g| g.first)
    }

    /// The KKT system of [`DirectKkt::new`] with the rows of `g` (`G f ≥ 0`) in its structure,
    /// all inactive ([`DirectKkt::activate`] chooses the active ones).
    pub(crate) fn with_inequalities(
        h: &CscMatrix<f64>,
        km: &CscMatrix<f64>,
        g: &CscMatrix<f64>,
        q: &[f64],
        bm: &[f64],
    ) -> Option<DirectKkt> {
        let nf = h.n;
        let (nm, ng) = (km.m, g.m);
        let mut e = crate::assembly::CscBuild::new(nm + ng, nf, km.nzval.len() + g.nzval.len());
        for j in 0..nf {
            for p in km.colptr[j]..km.colptr[j + 1] {
                e.push(km.rowval[p], km.nzval[p]);
            }
            for p in g.colptr[j]..g.colptr[j + 1] {
                e.push(nm + g.rowval[p], g.nzval[p]);
            }
            e.end_col();
        }
        let mut rhs = bm.to_vec();
        rhs.extend(std::iter::repeat_n(0.0, ng));
        let mut d = DirectKkt::build(h, &e.finish(), q, &rhs, true)?;
        let cp = &d.kkt.colptr;
        let mut entries = Vec::with_capacity(ng);
        let mut diag = Vec::with_capacity(ng);
        for k in 0..ng {
            let (a, b) = (cp[nf + nm + k], cp[nf + nm + k + 1] - 1);
            entries.push((a..b).map(|p| (p, d.kkt.nzval[p])).collect());
            diag.push(b);
        }
        d.g = Some(GRows {
            first: nm,
            entries,
            diag,
            active: vec![true; ng],
        });
        d.activate(&[]);
        d.refactor().then_some(d)
    }

    /// Makes exactly the rows `rows` of `G` active (equalities); the factorisation is redone on
    /// the next solve.
    pub(crate) fn activate(&mut self, rows: &[usize]) {
        let Some(g) = &mut self.g else { return };
        let mut want = vec![false; g.active.len()];
        for &r in rows {
            if let Some(w) = want.get_mut(r) {
                *w = true;
            }
        }
        let mut idx = Vec::new();
        let mut vals = Vec::new();
        for (r, &on) in want.iter().enumerate() {
            if on == g.active[r] {
                continue;
            }
            g.active[r] = on;
            for &(p, v) in &g.entries[r] {
                let v = if on { v } else { 0.0 };
                self.kkt.nzval[p] = v;
                idx.push(p);
                vals.push(v);
            }
            let p = g.diag[r];
            self.kkt.nzval[p] = if on { 0.0 } else { -1.0 };
            idx.push(p);
            vals.push(if on { -DELTA } else { -1.0 });
        }
        if !idx.is_empty() {
            self.fact.update_values(&idx, &vals);
            self.dirty = true;
        }
    }

    fn refactor(&mut self) -> bool {
        self.dirty = false;
        self.fact.refactor().is_ok()
    }

    /// Replaces the linear term `q` (same length as at construction).
    pub(crate) fn update_q(&mut self, q: &[f64]) -> bool {
        if q.len() != self.nf {
            return false;
        }
        for (r, x) in self.rhs.iter_mut().zip(q) {
            *r = -x;
        }
        true
    }

    /// Solves with iterative refinement; returns `f̂` if the relative KKT residual reaches `1e-12`.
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
        DirectKkt::build(h, km, q, bm, false)
    }

    /// [`DirectKkt::new`]; with `symbolic_only` the numeric factorisation is left to the first
    /// refactorisation (values are about to change).
    fn build(
        h: &CscMatrix<f64>,
        km: &CscMatrix<f64>,
        q: &[f64],
        bm: &[f64],
        symbolic_only: bool,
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
        let settings = QDLDLSettingsBuilder::default()
            .Dsigns(signs)
            .logical(symbolic_only)
            .build()
            .ok()?;
        let fact = QDLDLFactorisation::new(&reg, Some(settings)).ok()?;
        let mut rhs: Vec<f64> = q.iter().map(|x| -x).collect();
        rhs.extend_from_slice(bm);
        Some(DirectKkt {
            fact,
            nm,
            kkt,
            hdiag,
            nnz_h,
            rhs,
            nf,
            g: None,
            dirty: false,
            refinement_only: false,
        })
    }

    /// Replaces the values of `H` (same pattern as at construction) and refactors.
    pub(crate) fn update_h(&mut self, hvals: &[f64]) -> bool {
        if hvals.len() != self.nnz_h {
            return false;
        }
        self.kkt.nzval[..self.nnz_h].copy_from_slice(hvals);
        let mut vals = hvals.to_vec();
        for &p in &self.hdiag {
            vals[p] += DELTA;
        }
        let idx: Vec<usize> = (0..self.nnz_h).collect();
        self.fact.update_values(&idx, &vals);
        self.dirty = true;
        true
    }

    /// Solves; returns `[f̂, y]` if the relative KKT residual (of the unregularised system)
    /// reaches `1e-12` (round-off stalls near 1e-13 on these problems).
    ///
    /// The regularised factorisation is used as a right preconditioner of restarted GMRES on the
    /// unregularised system (plain iterative refinement is GMRES(1)). Decision: with many rows of
    /// `B` active (large Tikhonov `λ`) the KKT matrix is nearly singular — on the 10,000-particle
    /// bench packing its smallest pivots were of the order of a `δ = 1e-10` regularisation, and
    /// refinement then converged at a rate of ~0.7 per step (60 steps to 1e-12), while GMRES needs
    /// one step per such outlying eigenvalue of the preconditioned matrix.
    pub(crate) fn solve_full(&mut self) -> Option<Vec<f64>> {
        if self.dirty && !self.refactor() {
            return None;
        }
        let bnorm = norm(&self.rhs).max(f64::MIN_POSITIVE);
        let mut x = self.rhs.clone();
        self.fact.solve(&mut x);
        let b = self.rhs.clone();
        let (restart, max_steps) = if self.refinement_only {
            (1, 20)
        } else {
            (30, 90)
        };
        gmres(
            &self.kkt,
            &mut self.fact,
            &b,
            &mut x,
            1e-12 * bnorm,
            restart,
            max_steps,
        )
        .then_some(x)
    }
}

/// Restarted GMRES on `K x = b` (the unregularised KKT matrix), right-preconditioned by the
/// factorisation, from `x`, restarted every `restart` steps, `max_steps` in all; `true` when
/// `‖b − K x‖ ≤ tol`.
fn gmres(
    kkt: &CscMatrix<f64>,
    fact: &mut QDLDLFactorisation<f64>,
    b: &[f64],
    x: &mut [f64],
    tol: f64,
    restart: usize,
    max_steps: usize,
) -> bool {
    // Give up early on a system that is not converging: every `CHECK` steps the residual must
    // have dropped tenfold (a converging solve here takes 2–30 steps in all).
    const CHECK: usize = 10;
    let n = b.len();
    let residual = |x: &[f64], kx: &mut Vec<f64>| -> Vec<f64> {
        sym_upper_mv(kkt, x, kx);
        b.iter().zip(kx.iter()).map(|(b, k)| b - k).collect()
    };
    let mut kx = vec![0.0; n];
    let mut steps = 0;
    let mut checkpoint = f64::INFINITY;
    loop {
        let r = residual(x, &mut kx);
        let beta = norm(&r);
        if !beta.is_finite() {
            return false;
        }
        if beta <= tol {
            return true;
        }
        if steps >= max_steps {
            return false;
        }
        // Arnoldi on K M⁻¹ with modified Gram–Schmidt; Givens rotations on the Hessenberg.
        let mut v: Vec<Vec<f64>> = vec![r.iter().map(|x| x / beta).collect()];
        let mut z: Vec<Vec<f64>> = Vec::new();
        let mut h: Vec<Vec<f64>> = Vec::new();
        let (mut cs, mut sn): (Vec<f64>, Vec<f64>) = (Vec::new(), Vec::new());
        let mut g = vec![beta];
        let mut k = 0;
        while k < restart && steps < max_steps {
            let mut zk = v[k].clone();
            fact.solve(&mut zk);
            let mut w = vec![0.0; n];
            sym_upper_mv(kkt, &zk, &mut w);
            z.push(zk);
            let mut hk = vec![0.0; k + 2];
            for (i, vi) in v.iter().enumerate() {
                let d: f64 = w.iter().zip(vi).map(|(a, b)| a * b).sum();
                hk[i] = d;
                w.iter_mut().zip(vi).for_each(|(a, b)| *a -= d * b);
            }
            let wn = norm(&w);
            hk[k + 1] = wn;
            for i in 0..k {
                let t = cs[i] * hk[i] + sn[i] * hk[i + 1];
                hk[i + 1] = -sn[i] * hk[i] + cs[i] * hk[i + 1];
                hk[i] = t;
            }
            let den = hk[k].hypot(hk[k + 1]);
            if !(den.is_finite() && den > 0.0) {
                return false;
            }
            cs.push(hk[k] / den);
            sn.push(hk[k + 1] / den);
            hk[k] = den;
            hk[k + 1] = 0.0;
            g.push(-sn[k] * g[k]);
            g[k] *= cs[k];
            h.push(hk);
            k += 1;
            steps += 1;
            if restart > 1 && steps % CHECK == 0 {
                if g[k].abs() > 0.1 * checkpoint {
                    return false;
                }
                checkpoint = g[k].abs();
            }
            if g[k].abs() <= 0.5 * tol || wn == 0.0 {
                break;
            }
            v.push(w.iter().map(|x| x / wn).collect());
        }
        // Back substitution for the Krylov coefficients, then x += Σ y_i z_i.
        let mut y = vec![0.0; k];
        for i in (0..k).rev() {
            let mut acc = g[i];
            for j in i + 1..k {
                acc -= h[j][i] * y[j];
            }
            y[i] = acc / h[i][i];
        }
        for (yi, zi) in y.iter().zip(&z) {
            x.iter_mut().zip(zi).for_each(|(a, b)| *a += yi * b);
        }
    }
}
