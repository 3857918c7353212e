//! Sparse assembly of the GEM operators, built column by column directly in CSC form (no dense
//! matrix and no triplet list of the whole matrix is ever formed).
//!
//! # Unknowns
//!
//! Per contact `c` the unknowns are its local components, column `c·d + k`:
//! `f_n` (k = 0, along the normal `n`), `f_t` (k = 1, along the tangent `t`) and, in 3D, `f_s`
//! (k = 2, along `s = n × t`). The force **on body `b` from body `a`** is
//! `F = f_n n + f_t t (+ f_s s)`; body `a` receives `−F` (action–reaction, the `±K^i` column
//! pattern of eqs. 2.5, 2.8, 3.7, 3.14). Walls carry no rows.
//!
//! # Branch vectors
//!
//! The thesis writes eqs. 2.4/2.7 with `x^α` from "a conveniently chosen origin" and puts `K^i`
//! and `−K^i` in the two particles' rows with the *same* `x^i`, which is exact for the stress only
//! when each particle is in force balance. We decide: by default ([`BranchOrigin::ParticleCentre`])
//! `x` is the vector from each particle's own centre of mass to the contact point, so the two ends
//! of a contact use different `x`, the rows are origin-independent and well conditioned, and the
//! `m x^cm ⊗ a^cm` and `m x^cm × a^cm` terms of eqs. 3.9 and 3.16 vanish identically.
//! [`BranchOrigin::Global`] reproduces eqs. 3.8–3.9 and 3.15–3.16 literally (global origin, with
//! those right-hand-side terms); both give the same forces on consistent data.
//!
//! # Row layout per particle `p` (row block `p·r`, `r = d(d+1)/2`)
//!
//! * `K_m` (eqs. 2.5, 3.7–3.9): 2D `[F_x, F_y, M_z]`; 3D `[F_x, F_y, F_z, M_x, M_y, M_z]`, with
//!   right-hand side `b_m = [m (a − g); L̇ (+ m x^cm × (a − g) for a global origin)]`. The static
//!   `K_eq f = 0` of eq. 2.5 is the case `a = g = L̇ = 0`.
//! * `K_s` (eqs. 2.8, 3.14–3.16): 2D `[11, 22, 12]`, 3D `[11, 22, 33, 23, 13, 12]`, diagonal rows
//!   `Σ x_i F_i`, shear rows `Σ (x_i F_j + x_j F_i)`, right-hand side `b_s = Ω σ̄_ii` and
//!   `Ω (σ̄_ij + σ̄_ji)` (the `2 Ω σ̄_12` of eq. 2.8), plus `m x^cm_i a_j`-terms of eq. 3.16 for a
//!   global origin.
//!
//! # Constraints `B` (eqs. 2.9–2.12, 3.17, 3.19)
//!
//! 2D, per contact, rows `[μ f_n − f_t ≥ 0, μ f_n + f_t ≥ 0]`: eq. 3.17's form
//! `(μ e ± t) · f ≥ 0`, which is eq. 2.12 multiplied by `μ > 0` and stays valid for `μ = 0`
//! (frictionless: `f_t = 0`); the row `f_n ≥ 0` (eq. 2.9) is implied for `μ > 0` and added only
//! for `μ = 0`. Normal-only (ch. 2.3.1, Coulomb abandoned): `[f_n ≥ 0]`.
//! 3D: the cone `(μ f_n, f_t, f_s) ∈ SOC` (eq. 3.19e), which implies `f_n ≥ 0` (eq. 3.19b) for
//! `μ > 0`; a linear row `f_n ≥ 0` is added for `μ = 0`.

use crate::input::{cross, sub, Dim, Validated, LOCAL_WALL_BASE};
use clarabel::algebra::CscMatrix;
use grainflow_runtime::Body;
use serde::{Deserialize, Serialize};

/// Where branch vectors start (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BranchOrigin {
    #[default]
    ParticleCentre,
    Global,
}

/// Contact constraints: Coulomb friction (eqs. 2.9–2.12 / 3.17 / 3.19) or normal-only (ch. 2.3.1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Friction {
    /// `|f_t| ≤ μ f_n` with `μ = particle` between particles and `μ = wall` at walls.
    Coulomb { particle: f64, wall: f64 },
    /// Only `f_n ≥ 0`.
    NormalOnly,
}

impl Friction {
    /// Friction coefficient of each contact, or `None` for normal-only. A "wall" numbered from
    /// [`LOCAL_WALL_BASE`] on stands for a particle outside a local region
    /// ([`crate::Measurement::local`]): its contact is a particle–particle contact and takes
    /// `particle`, not `wall`.
    pub fn per_contact(&self, v: &Validated) -> Option<Vec<f64>> {
        let real_wall = |b: Body| matches!(b, Body::Wall(w) if w < LOCAL_WALL_BASE);
        match *self {
            Friction::NormalOnly => None,
            Friction::Coulomb { particle, wall } => Some(
                v.m.contacts
                    .iter()
                    .map(|c| {
                        if real_wall(c.a) || real_wall(c.b) {
                            wall
                        } else {
                            particle
                        }
                    })
                    .collect(),
            ),
        }
    }
}

/// Column-by-column CSC builder: entries of the current column may come in any order, they are
/// sorted when the column is closed.
pub(crate) struct CscBuild {
    m: usize,
    colptr: Vec<usize>,
    rowval: Vec<usize>,
    nzval: Vec<f64>,
    col: Vec<(usize, f64)>,
}

impl CscBuild {
    pub(crate) fn new(m: usize, ncols: usize, nnz: usize) -> Self {
        let mut colptr = Vec::with_capacity(ncols + 1);
        colptr.push(0);
        CscBuild {
            m,
            colptr,
            rowval: Vec::with_capacity(nnz),
            nzval: Vec::with_capacity(nnz),
            col: Vec::with_capacity(16),
        }
    }

    #[inline]
    pub(crate) fn push(&mut self, row: usize, val: f64) {
        self.col.push((row, val));
    }

    /// Entries closed so far.
    pub(crate) fn nnz(&self) -> usize {
        self.rowval.len()
    }

    pub(crate) fn end_col(&mut self) {
        self.col.sort_unstable_by_key(|e| e.0);
        for &(r, v) in &self.col {
            self.rowval.push(r);
            self.nzval.push(v);
        }
        self.col.clear();
        self.colptr.push(self.rowval.len());
    }

    pub(crate) fn finish(self) -> CscMatrix<f64> {
        let n = self.colptr.len() - 1;
        CscMatrix::new(self.m, n, self.colptr, self.rowval, self.nzval)
    }
}

/// `y = A x` for a CSC matrix.
pub fn spmv(a: &CscMatrix<f64>, x: &[f64]) -> Vec<f64> {
    let mut y = vec![0.0; a.m];
    for (j, xj) in x.iter().enumerate().take(a.n) {
        for p in a.colptr[j]..a.colptr[j + 1] {
            y[a.rowval[p]] += a.nzval[p] * xj;
        }
    }
    y
}

/// The assembled operators of one measurement.
#[derive(Clone, Debug)]
pub struct Operators {
    pub dim: Dim,
    /// `K_s` (= `K_st` of eq. 2.8), `r N_p × d N_c`.
    pub ks: CscMatrix<f64>,
    /// `b_s` (= `b_st`), eqs. 2.8 / 3.16.
    pub bs: Vec<f64>,
    /// `K_m` (= `K_eq` of eq. 2.5), `r N_p × d N_c`.
    pub km: CscMatrix<f64>,
    /// `b_m`, eq. 3.9 (zero for static data).
    pub bm: Vec<f64>,
    /// Linear rows of `B` (`B f ≥ 0`).
    pub b_lin: CscMatrix<f64>,
    /// 3D Coulomb cones: rows `3c..3c+3` hold `(μ f_n, f_t, f_s)` of contact `c` (eq. 3.19e).
    pub b_soc: Option<CscMatrix<f64>>,
}

fn stress_rows(dim: Dim, x: &[f64; 3], u: &[f64; 3], out: &mut [f64; 6]) {
    match dim {
        Dim::Two => {
            out[0] = x[0] * u[0];
            out[1] = x[1] * u[1];
            out[2] = x[0] * u[1] + x[1] * u[0];
        }
        Dim::Three => {
            out[0] = x[0] * u[0];
            out[1] = x[1] * u[1];
            out[2] = x[2] * u[2];
            out[3] = x[1] * u[2] + x[2] * u[1];
            out[4] = x[0] * u[2] + x[2] * u[0];
            out[5] = x[0] * u[1] + x[1] * u[0];
        }
    }
}

fn momentum_rows(dim: Dim, x: &[f64; 3], u: &[f64; 3], out: &mut [f64; 6]) {
    match dim {
        Dim::Two => {
            out[0] = u[0];
            out[1] = u[1];
            out[2] = x[0] * u[1] - x[1] * u[0];
        }
        Dim::Three => {
            let m = cross(x, u);
            out[..3].copy_from_slice(u);
            out[3..].copy_from_slice(&m);
        }
    }
}

/// Symmetric-tensor components in row order, with the thesis' doubling of shear rows.
fn sym_components(dim: Dim, t: &[f64; 9], out: &mut [f64; 6]) {
    let g = |i: usize, j: usize| t[3 * i + j];
    match dim {
        Dim::Two => {
            out[0] = g(0, 0);
            out[1] = g(1, 1);
            out[2] = g(0, 1) + g(1, 0);
        }
        Dim::Three => {
            out[0] = g(0, 0);
            out[1] = g(1, 1);
            out[2] = g(2, 2);
            out[3] = g(1, 2) + g(2, 1);
            out[4] = g(0, 2) + g(2, 0);
            out[5] = g(0, 1) + g(1, 0);
        }
    }
}

impl Operators {
    /// Assembles `K_s, b_s, K_m, b_m` and `B` for a validated measurement. `mu` is the friction
    /// coefficient per contact, `None` for the normal-only constraint.
    pub fn assemble(v: &Validated, origin: BranchOrigin, mu: Option<&[f64]>) -> Operators {
        let m = v.m;
        let dim = m.dim;
        let d = dim.d();
        let r = dim.rows_per_particle();
        let np = m.particles.len();
        let nc = m.contacts.len();
        let ncol = nc * d;
        let nnz = 2 * r * ncol;
        let mut ks = CscBuild::new(r * np, ncol, nnz);
        let mut km = CscBuild::new(r * np, ncol, nnz);
        let mut sbuf = [0.0; 6];
        let mut mbuf = [0.0; 6];
        for c in 0..nc {
            let pt = &m.contacts[c].point;
            let ends = [(v.ia[c], -1.0), (v.ib[c], 1.0)];
            for k in 0..d {
                let u = &v.dirs[c][k];
                for &(p, sign) in &ends {
                    let Some(p) = p else { continue };
                    let x = match origin {
                        BranchOrigin::ParticleCentre => sub(pt, &m.particles[p].centre),
                        BranchOrigin::Global => *pt,
                    };
                    stress_rows(dim, &x, u, &mut sbuf);
                    momentum_rows(dim, &x, u, &mut mbuf);
                    for i in 0..r {
                        ks.push(p * r + i, sign * sbuf[i]);
                        km.push(p * r + i, sign * mbuf[i]);
                    }
                }
                ks.end_col();
                km.end_col();
            }
        }
        let mut bs = vec![0.0; r * np];
        let mut bm = vec![0.0; r * np];
        for (p, pm) in m.particles.iter().enumerate() {
            let a = sub(&pm.acceleration, &m.gravity);
            let mut s = [0.0; 6];
            sym_components(dim, &pm.stress, &mut s);
            for i in 0..r {
                bs[p * r + i] = pm.volume * s[i];
            }
            let mut mom = [0.0; 6];
            for i in 0..d {
                mom[i] = pm.mass * a[i];
            }
            let mut l = pm.angular_momentum_rate;
            if origin == BranchOrigin::Global {
                let xa = cross(&pm.centre, &a);
                for i in 0..3 {
                    l[i] += pm.mass * xa[i];
                }
                // m x^cm ⊗ a (eq. 3.16), symmetrised with the same row convention.
                let mut xa_t = [0.0; 9];
                for i in 0..3 {
                    for j in 0..3 {
                        xa_t[3 * i + j] = pm.mass * pm.centre[i] * a[j];
                    }
                }
                let mut extra = [0.0; 6];
                sym_components(dim, &xa_t, &mut extra);
                for i in 0..r {
                    bs[p * r + i] += extra[i];
                }
            }
            match dim {
                Dim::Two => mom[2] = l[2],
                Dim::Three => mom[3..].copy_from_slice(&l),
            }
            bm[p * r..p * r + r].copy_from_slice(&mom[..r]);
        }
        let (b_lin, b_soc) = assemble_b(dim, nc, mu);
        Operators {
            dim,
            ks: ks.finish(),
            bs,
            km: km.finish(),
            bm,
            b_lin,
            b_soc,
        }
    }

    /// `‖K_s f − b_s‖₂` and `‖K_m f − b_m‖₂`.
    pub fn residuals(&self, f: &[f64]) -> (f64, f64) {
        let norm_diff = |a: &CscMatrix<f64>, b: &[f64]| {
            spmv(a, f)
                .iter()
                .zip(b)
                .map(|(x, y)| (x - y) * (x - y))
                .sum::<f64>()
                .sqrt()
        };
        (norm_diff(&self.ks, &self.bs), norm_diff(&self.km, &self.bm))
    }

    /// The most negative value of the linear constraint rows `B f` and of the cone margins
    /// `μ f_n − ‖(f_t, f_s)‖` (0 when all hold).
    pub fn constraint_violation(&self, f: &[f64]) -> f64 {
        let mut worst = spmv(&self.b_lin, f).into_iter().fold(0.0f64, f64::min);
        if let Some(soc) = &self.b_soc {
            let s = spmv(soc, f);
            for g in s.chunks(3) {
                worst = worst.min(g[0] - (g[1] * g[1] + g[2] * g[2]).sqrt());
            }
        }
        worst
    }
}

/// `B` of eqs. 2.12 / 3.17 (2D) and the linear part plus cone rows of eq. 3.19 (3D).
///
/// With `μ > 0` the cohesionless row `f_n ≥ 0` (eqs. 2.9, 3.19b) is implied — by the sum of the
/// two Coulomb rows in 2D, by the cone in 3D — and is omitted (fewer rows, same feasible set);
/// with `μ = 0` it is kept, since the Coulomb rows then only force `f_t = 0`.
fn assemble_b(dim: Dim, nc: usize, mu: Option<&[f64]>) -> (CscMatrix<f64>, Option<CscMatrix<f64>>) {
    let d = dim.d();
    match (dim, mu) {
        (_, None) => {
            let mut b = CscBuild::new(nc, nc * d, nc);
            for c in 0..nc {
                b.push(c, 1.0);
                b.end_col();
                for _ in 1..d {
                    b.end_col();
                }
            }
            (b.finish(), None)
        }
        (Dim::Two, Some(mu)) => {
            let rows: usize = mu.iter().map(|&m| if m > 0.0 { 2 } else { 3 }).sum();
            let mut b = CscBuild::new(rows, 2 * nc, 5 * nc);
            let mut r = 0;
            for &mu in mu {
                if mu > 0.0 {
                    b.push(r, mu);
                    b.push(r + 1, mu);
                    b.end_col();
                    b.push(r, -1.0);
                    b.push(r + 1, 1.0);
                    b.end_col();
                    r += 2;
                } else {
                    b.push(r, 1.0);
                    b.end_col();
                    b.push(r + 1, -1.0);
                    b.push(r + 2, 1.0);
                    b.end_col();
                    r += 3;
                }
            }
            (b.finish(), None)
        }
        (Dim::Three, Some(mu)) => {
            let rows = mu.iter().filter(|&&m| m <= 0.0).count();
            let mut b = CscBuild::new(rows, 3 * nc, rows);
            let mut s = CscBuild::new(3 * nc, 3 * nc, 3 * nc);
            let mut r = 0;
            for (c, &mu) in mu.iter().enumerate() {
                if mu <= 0.0 {
                    b.push(r, 1.0);
                    r += 1;
                }
                b.end_col();
                b.end_col();
                b.end_col();
                s.push(3 * c, mu);
                s.end_col();
                s.push(3 * c + 1, 1.0);
                s.end_col();
                s.push(3 * c + 2, 1.0);
                s.end_col();
            }
            (b.finish(), Some(s.finish()))
        }
    }
}

/// Upper triangle of `AᵀA` (including the full diagonal, structurally, even where it is zero),
/// sparse: each column `j` accumulates `A[r, j] · A[r, i]` over the rows `r` of column `j` and
/// the columns `i ≤ j` of those rows (a row-wise copy of `A` gives the latter).
pub fn ata_upper(a: &CscMatrix<f64>) -> CscMatrix<f64> {
    let (m, n) = (a.m, a.n);
    // CSR copy of A.
    let mut rowptr = vec![0usize; m + 1];
    for &r in &a.rowval {
        rowptr[r + 1] += 1;
    }
    for r in 0..m {
        rowptr[r + 1] += rowptr[r];
    }
    let mut next = rowptr.clone();
    let mut colidx = vec![0usize; a.rowval.len()];
    let mut vals = vec![0.0; a.rowval.len()];
    for j in 0..n {
        for p in a.colptr[j]..a.colptr[j + 1] {
            let r = a.rowval[p];
            colidx[next[r]] = j;
            vals[next[r]] = a.nzval[p];
            next[r] += 1;
        }
    }
    let mut acc = vec![0.0; n];
    let mut mark = vec![usize::MAX; n];
    let mut pattern: Vec<usize> = Vec::with_capacity(64);
    let mut out = CscBuild::new(n, n, 16 * n);
    for j in 0..n {
        pattern.clear();
        mark[j] = j;
        acc[j] = 0.0;
        pattern.push(j);
        for p in a.colptr[j]..a.colptr[j + 1] {
            let (r, v) = (a.rowval[p], a.nzval[p]);
            for q in rowptr[r]..rowptr[r + 1] {
                let i = colidx[q];
                if i > j {
                    break; // CSR columns are increasing
                }
                if mark[i] != j {
                    mark[i] = j;
                    acc[i] = 0.0;
                    pattern.push(i);
                }
                acc[i] += v * vals[q];
            }
        }
        for &i in &pattern {
            out.push(i, acc[i]);
        }
        out.end_col();
    }
    out.finish()
}
