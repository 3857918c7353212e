//! `λ` selection: the boundary-force criterion of eq. 2.17 for Tikhonov (eq. 2.14) and the Pareto
//! front of the dynamic multi-objective problem (eq. 3.18), both reusing one clarabel solver
//! across `λ` values ([`Session::set_lambda`]).

use crate::formulation::{Formulation, GemError, Inference, Options, Session, Status};
use crate::input::{Measurement, Validated};
use serde::Serialize;

/// `n` values log-spaced over `[lo, hi]` (both included).
pub fn log_space(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    match n {
        0 => vec![],
        1 => vec![lo],
        _ => {
            let (a, b) = (lo.ln(), hi.ln());
            (0..n)
                .map(|i| (a + (b - a) * i as f64 / (n - 1) as f64).exp())
                .collect()
        }
    }
}

fn check_range(lo: f64, hi: f64, n: usize) -> Result<(), GemError> {
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi > lo && n >= 2) {
        return Err(GemError::Settings(format!(
            "λ range [{lo}, {hi}] with {n} points: need 0 < lo < hi and n ≥ 2"
        )));
    }
    Ok(())
}

/// One evaluated point of the eq. 2.17 curve.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LambdaPoint {
    pub lambda: f64,
    /// The eq. 2.17 "total difference" (see [`boundary_mismatch`]); NaN when not solved.
    pub mismatch: f64,
    pub status: Status,
}

/// The chosen `λ`, its inference and the whole scanned-and-refined curve (sorted by `λ`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LambdaSelection {
    pub lambda: f64,
    pub inference: Inference,
    pub curve: Vec<LambdaPoint>,
}

/// Eq. 2.17 generalised: `sqrt(Σ_walls Σ_known components (F_known − F(f))²)`, with `F(f)` the
/// total force the inferred contact forces put on the wall. For the thesis' single known vertical
/// top-wall force this is `|1170 + Σ f_2|` (there `f_2` is the force on the particles, hence `+`).
pub fn boundary_mismatch(v: &Validated, f: &[f64]) -> f64 {
    let mut sum = 0.0;
    for bf in &v.m.boundary_forces {
        let calc = v.wall_force(f, bf.wall);
        for k in 0..3 {
            if bf.known[k] {
                sum += (bf.force[k] - calc[k]).powi(2);
            }
        }
    }
    sum.sqrt()
}

/// Eq. 2.17 `λ` selection for the Tikhonov problem `opts.formulation` (its norm form is kept):
/// scan `n_scan` log-spaced values over `[lo, hi]`, then refine around the best scanned value by
/// `n_refine` golden-section steps in `log λ` between its two neighbours. The mismatch is not
/// convex in `λ` (ch. 2.4.2), hence scan first; the refinement finds a local minimum inside the
/// best bracket.
pub fn select_lambda_boundary(
    m: &Measurement,
    opts: &Options,
    lo: f64,
    hi: f64,
    n_scan: usize,
    n_refine: usize,
) -> Result<LambdaSelection, GemError> {
    check_range(lo, hi, n_scan)?;
    let form = match opts.formulation {
        Formulation::Tikhonov { form, .. } => form,
        _ => {
            return Err(GemError::Settings(
                "eq. 2.17 λ selection needs the Tikhonov formulation".into(),
            ))
        }
    };
    if !m.boundary_forces.iter().any(|b| b.known.iter().any(|k| *k)) {
        return Err(GemError::Settings(
            "eq. 2.17 λ selection needs at least one known boundary-force component".into(),
        ));
    }
    let mut o = opts.clone();
    o.formulation = Formulation::Tikhonov { lambda: lo, form };
    let mut s = Session::new(m, &o)?;
    let mut curve: Vec<(LambdaPoint, Inference)> = Vec::new();
    let eval = |s: &mut Session, lam: f64| -> Result<(LambdaPoint, Inference), GemError> {
        s.set_lambda(lam)?;
        let inf = s.solve();
        let mismatch = if inf.status.is_solved() {
            boundary_mismatch(s.validated(), &inf.forces)
        } else {
            f64::NAN
        };
        Ok((
            LambdaPoint {
                lambda: lam,
                mismatch,
                status: inf.status.clone(),
            },
            inf,
        ))
    };
    let grid = log_space(lo, hi, n_scan);
    for &lam in &grid {
        curve.push(eval(&mut s, lam)?);
    }
    let best = |c: &[(LambdaPoint, Inference)]| {
        c.iter()
            .enumerate()
            .filter(|(_, p)| p.0.mismatch.is_finite())
            .min_by(|a, b| a.1 .0.mismatch.total_cmp(&b.1 .0.mismatch))
            .map(|(i, _)| i)
    };
    if let Some(ib) = best(&curve) {
        let (mut a, mut b) = (
            grid[ib.saturating_sub(1)].ln(),
            grid[(ib + 1).min(grid.len() - 1)].ln(),
        );
        let gr = 0.5 * (5f64.sqrt() - 1.0);
        let mut c = b - gr * (b - a);
        let mut d = a + gr * (b - a);
        let mut fc = eval(&mut s, c.exp())?;
        let mut fd = eval(&mut s, d.exp())?;
        for _ in 0..n_refine {
            let key = |p: &(LambdaPoint, Inference)| {
                if p.0.mismatch.is_finite() {
                    p.0.mismatch
                } else {
                    f64::INFINITY
                }
            };
            if key(&fc) < key(&fd) {
                b = d;
                d = c;
                curve.push(fd);
                fd = fc;
                c = b - gr * (b - a);
                fc = eval(&mut s, c.exp())?;
            } else {
                a = c;
                c = d;
                curve.push(fc);
                fc = fd;
                d = a + gr * (b - a);
                fd = eval(&mut s, d.exp())?;
            }
        }
        curve.push(fc);
        curve.push(fd);
    }
    curve.sort_by(|a, b| a.0.lambda.total_cmp(&b.0.lambda));
    match best(&curve) {
        Some(i) => {
            let lambda = curve[i].0.lambda;
            let inference = curve[i].1.clone();
            Ok(LambdaSelection {
                lambda,
                inference,
                curve: curve.into_iter().map(|c| c.0).collect(),
            })
        }
        None => {
            // Nothing solved: report the first point's status.
            let inference = curve[0].1.clone();
            Ok(LambdaSelection {
                lambda: f64::NAN,
                inference,
                curve: curve.into_iter().map(|c| c.0).collect(),
            })
        }
    }
}

/// One point of the eq. 3.18 trade-off curve.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ParetoPoint {
    pub lambda: f64,
    pub stress_residual: f64,
    pub momentum_residual: f64,
    pub status: Status,
}

/// The sampled Pareto front (in increasing `λ`) and its knee.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ParetoFront {
    pub points: Vec<ParetoPoint>,
    /// Index of the knee in `points` (`None` if no point solved).
    pub knee: Option<usize>,
    /// The inference at the knee.
    pub knee_inference: Option<Inference>,
}

/// The knee criterion: with each residual normalised to `[0, 1]` by its minimum and maximum over
/// the solved points, the knee is the point nearest the utopia point `(0, 0)` (Euclidean). This is
/// the "steep knee" of ch. 3.2.3, the point where neither objective makes an unfavourably large
/// sacrifice. A residual that is at the noiseless-accuracy level at every point (at most `1e-6`
/// of its data norm `data_norms = (‖b_s‖, ‖b_m‖)`) does not discriminate and contributes 0; if neither does
/// (a degenerate front: noiseless, consistent data fit exactly at every λ) the knee is the middle
/// point of the sweep, which keeps λ away from the ill-conditioned ends.
pub fn knee_index(points: &[ParetoPoint], data_norms: (f64, f64)) -> Option<usize> {
    let ok: Vec<usize> = (0..points.len())
        .filter(|&i| points[i].status.is_solved())
        .collect();
    if ok.is_empty() {
        return None;
    }
    let range = |g: &dyn Fn(&ParetoPoint) -> f64| {
        let lo = ok
            .iter()
            .map(|&i| g(&points[i]))
            .fold(f64::INFINITY, f64::min);
        let hi = ok.iter().map(|&i| g(&points[i])).fold(0.0f64, f64::max);
        (lo, hi)
    };
    let (slo, shi) = range(&|p| p.stress_residual);
    let (mlo, mhi) = range(&|p| p.momentum_residual);
    let s_flat = shi <= 1e-6 * data_norms.0 || shi - slo <= 1e-12 * shi;
    let m_flat = mhi <= 1e-6 * data_norms.1 || mhi - mlo <= 1e-12 * mhi;
    if s_flat && m_flat {
        return Some(ok[ok.len() / 2]);
    }
    let norm = |x: f64, lo: f64, hi: f64, flat: bool| if flat { 0.0 } else { (x - lo) / (hi - lo) };
    ok.into_iter().min_by(|&a, &b| {
        let key = |i: usize| {
            let p = &points[i];
            let s = norm(p.stress_residual, slo, shi, s_flat);
            let m = norm(p.momentum_residual, mlo, mhi, m_flat);
            s * s + m * m
        };
        key(a).total_cmp(&key(b))
    })
}

/// Sweeps `λ` of the dynamic problem `opts.formulation` (eq. 3.18, its norm form kept) over `n`
/// log-spaced values in `[lo, hi]` and returns the front and its knee ([`knee_index`]).
pub fn pareto_front(
    m: &Measurement,
    opts: &Options,
    lo: f64,
    hi: f64,
    n: usize,
) -> Result<ParetoFront, GemError> {
    check_range(lo, hi, n)?;
    let form = match opts.formulation {
        Formulation::Dynamic { form, .. } => form,
        _ => {
            return Err(GemError::Settings(
                "the Pareto sweep needs the dynamic formulation (eq. 3.18)".into(),
            ))
        }
    };
    let mut o = opts.clone();
    o.formulation = Formulation::Dynamic { lambda: lo, form };
    let mut s = Session::new(m, &o)?;
    let mut points = Vec::with_capacity(n);
    let mut infs = Vec::with_capacity(n);
    for lam in log_space(lo, hi, n) {
        s.set_lambda(lam)?;
        let inf = s.solve();
        points.push(ParetoPoint {
            lambda: lam,
            stress_residual: inf.stress_residual,
            momentum_residual: inf.momentum_residual,
            status: inf.status.clone(),
        });
        infs.push(inf);
    }
    let l2 = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let norms = (l2(&s.operators().bs), l2(&s.operators().bm));
    let knee = knee_index(&points, norms);
    let knee_inference = knee.map(|k| infs.swap_remove(k));
    Ok(ParetoFront {
        points,
        knee,
        knee_inference,
    })
}
