//! `grainflow validate dem`: known-answer cases run directly on the solver, each returning
//! [`CheckLine`]s against an analytic result, an independent integration or a conservation law.
//!
//! 1. `hertz_head_on`: undamped Hertz collision — duration against Hertz theory
//!    ([`crate::model::hertz::contact_duration`]) within 1 %, kinetic energy before/after within
//!    1e-6 relative.
//! 2. `linear_restitution`: `e = exp(-π ζ / sqrt(1 - ζ²))` within 0.5 %; `hertz_restitution`: the
//!    damped Hertz restitution against an RK4 integration of the two-body contact ODE
//!    ([`hertz_restitution_rk4`], written separately from the solver) within 1 % for impact speeds
//!    0.1-10 m/s (Fig. 4.3b). `limit_damping`: the same collisions with the normal force clamped
//!    at zero against the clamped references, `F_n >= 0` in every step, and the restitution's
//!    gain over the unclamped run.
//! 3. `oblique`: sliding impact of two spheres (and disks); rebound tangential and angular
//!    velocities against the rigid-body gross-sliding Coulomb limit within 1 %.
//! 4. `pile`: a settled pile under gravity (3D and 2D): bottom-wall force = total weight within
//!    0.5 %.
//! 5. `oedometer_2d`: ch. 2.4 — 58 disks, servo top wall at 30 kPa, frictionless walls: top and
//!    bottom reactions = σ × width within 0.5 %, force and moment residuals < 1e-6 of the mean
//!    contact force; the sample stress by eq. (4.7) and the area-weighted mean particle stress by
//!    eq. (2.7) equal the applied 30 kPa within 0.5 %.
//!
//! 6. `simple_shear`: the ch. 4.3.1 cell at nine inertial numbers, μ by eqs. 4.6 and 4.7, μ(I),
//!    φ(I), the fits of eqs. 4.10 and 4.11 and the dissipation exponents ([`simple_shear`]).
//!
//! Collisions are resolved with a fixed number of steps per contact duration (stated in each
//! case); the piles and the oedometer use the solver's own stable step.

use crate::cells::Domain;
use crate::config::random_packing;
use crate::model::{hertz, linear, Model};
use crate::shear;
use crate::solver::{Dem, Material, ParticleInit, Setup, Wall, WallMotion};
use grainflow_runtime::{CheckLine, ErrorKind};
use std::time::Instant;

/// All DEM validation check lines. `quick` shrinks the slowest cases (fewer impact speeds and
/// particles); tolerances are the same.
pub fn validation(quick: bool) -> Vec<CheckLine> {
    let mut out = Vec::new();
    out.extend(hertz_head_on());
    out.extend(linear_restitution());
    out.extend(hertz_restitution(quick));
    out.extend(limit_damping());
    out.extend(oblique::<3>());
    out.extend(oblique::<2>());
    out.extend(pile::<3>(quick));
    out.extend(pile::<2>(quick));
    out.extend(oedometer_2d());
    out.extend(simple_shear(quick).0);
    if !quick {
        out.extend(simple_shear_full_size(&full_size_results_path()).0);
    }
    out
}

/// Smallest inertial number of the Γ exponent fits. Decision: the thesis fits its power laws
/// "throughout the inertial flow regime" and shows both rates bending to the quasi-static
/// `∝ I` near `I = 1e-3` (Fig. 4.8); fitting from 1e-3 mixes that transition in (our first sweep:
/// 2.00 and 0.99 over 1e-3..0.5), so the fit starts a decade above it.
///
/// The Γ_s exponent against the thesis' 1.87 (re-read for issue 3): Γ̃ is eq. 4.5's
/// `π d² σ_yy^{3/2} / (3 sqrt ρ_g)` with `d` from ch. 4.2 (2) and `σ_yy` the cell's stress,
/// and ⟨Γ_s⟩ is eq. 4.8's `⟨|F_t| |v_t|⟩` "averaged only over sliding contacts"; ours are the
/// same. The thesis gives no fit range beyond "throughout the inertial flow regime" (Fig. 4.7c;
/// its inertial regime is 1e-3..1, and Fig. 4.8 has both rates bending to `∝ I` near 1e-3).
/// At equal ranges (sweep B, 2026-12-13) our exponent is 1.01 ± 0.06 over all nine I
/// (9.6e-4..0.47), 1.31 ± 0.08 over the five with I ≥ 1e-2 (0.020..0.47, the checked fit),
/// 1.44 ± 0.06 over 0.049..0.47, 1.52 ± 0.01 over 0.099..0.47: no range gives 1.87 (Γ_n
/// over the same ranges: 2.01, 2.26, 2.39, 2.44 against 2.4). With the five points from 0.02
/// up re-measured with the longer windows of [`shear::SweepPlan::reduced_cell`] (`probe_sweep`):
/// 1.34 ± 0.10, 1.51 ± 0.08, 1.63 ± 0.07 (Γ_n 2.28, 2.46, 2.52). The energy balance ties the two: `⟨Γ_s⟩_sliding / Γ̃ = μ_s I / (Z φ f_sl)` with
/// `f_sl` the sliding fraction; fitted over I ≥ 1e-2 (sweep B), our μ_s goes as `I^-0.04`,
/// `Z φ / I` as `I^-1.43 ± 0.06` (`I^-1.59` over 0.099..0.47, `I^-1.72` with the re-measured
/// points; the thesis: `I^-2` above 0.1, Fig. 4.7d) and `f_sl` as `I^0.15` (0.50 → 0.80),
/// which leaves 1.24 for Γ_s; so the Γ_s gap is the same as a slower fall of our `Z(I)` at
/// high `I` (Z = 1.0 at 0.47), a property of the cell (600 spheres in a 5 d̃ box against the
/// thesis' ~10,000; our e = 0.5 at sqrt(P/ρ) against its e(v) of Fig. 4.3b, not given
/// numerically), not of the definition. The check stays against 1.87 and fails.
///
/// Re-read for issue 3, session 6 (sweep C of the reduced cell, `docs/simple_shear.txt`; the
/// report of `tests/dem_simple_shear.rs` prints each number): the thesis states neither the fit
/// range nor the method, and Fig. 4.7c's main panel has linear `y` (its log-log inset is Fig.
/// 4.8), so a least-squares power fit in `y` ([`shear::power_exponent_linear`], dominated by
/// the highest I) is as plausible a reading as a log-log line: it gives Γ_s 1.67-1.68 and Γ_n 2.52 at
/// every lower bound, and the local slope between our two highest I (0.20 → 0.47) is 1.70 and
/// 2.52; no range and no method reaches 1.87. The energy balance's split
/// ([`gamma_s_balance`], over I ≥ 1e-2): `p(μ_s) = −0.02`, `p(Zφ/I) = −1.48 ± 0.08`,
/// `p(f_sl) = +0.14`, `p(|F_t||v_t| / (−F_t·v_t)) = +0.01`, sum 1.33 against the direct 1.36.
/// With the thesis' own `Zφ/I ∝ I^-2` (Fig. 4.7d) in place of ours and our other three terms,
/// the sum is 2 − 0.02 − 0.14 + 0.01 = 1.85, the thesis' 1.87: the gap is the slope of
/// `Zφ/I`, i.e. how fast `Z` falls (our local slopes of `Zφ/I` run from −1.0 at 1e-3 to −1.81
/// only between 0.2 and 0.47; eq. 4.10's fit has `b = 0.13`, so `Z` stays near its
/// quasi-static value up to I ≈ 0.1), not the sliding fraction (−0.14) or the definition
/// (+0.01). What sets `Z(I)` is not settled: the cell size (the full-size rows,
/// `docs/simple_shear_10k.txt`, compare it), the restitution law (ours is e = 0.84, 0.64, 0.50
/// at 1e-3, 0.1, 1 `sqrt(P/ρ)`, `shear::tests::restitution_calibration`; collisions run at
/// about `I sqrt(P/ρ)`, so e ≈ 0.6-0.8 in the inertial range; the thesis' DS1 curve is not given
/// numerically), and the number fraction of large grains (28 % in our cells, the generator's
/// bias, `shear::tests::bidisperse_cell_has_equal_numbers`; the thesis does not state it).
/// The first two full-size rows (I = 0.42, 0.18; 10,000 spheres) put the cell size aside at
/// high I: μ, Z, φ within 2.5 % of the reduced cell at the same I, and the local slopes between
/// them Γ_s 1.73, Γ_n 2.63, Zφ/I −1.84 against the reduced cell's 1.70, 2.52, −1.81.
pub const EXPONENT_FIT_MIN_I: f64 = 1e-2;

/// Power-law exponents (each with its standard error, [`shear::power_exponent`]) of, in order,
/// `⟨Γ_n⟩/Γ̃`; `⟨Γ_s⟩/Γ̃` as eq. 4.8 defines it, `⟨|F_t| |v_t|⟩` over sliding contacts (the
/// thesis' 1.87, the one checked); `⟨−F_t · v_t⟩` over sliding contacts (the dissipation);
/// and `⟨−F_t · v_t⟩` over all contacts. Fitted over `I ≥` [`EXPONENT_FIT_MIN_I`]: the power
/// laws of Fig. 4.7c hold "throughout the inertial flow regime", and near 1e-3 both rates bend
/// to the quasi-static `∝ I` (Fig. 4.8), so the fit starts above that transition.
pub fn gamma_exponents(points: &[shear::ShearPoint]) -> [(f64, f64); 4] {
    gamma_exponents_over(points, EXPONENT_FIT_MIN_I, f64::INFINITY)
}

/// [`gamma_exponents`] fitted over `lo ≤ I ≤ hi` (the report compares fit ranges).
pub fn gamma_exponents_over(points: &[shear::ShearPoint], lo: f64, hi: f64) -> [(f64, f64); 4] {
    let pts: Vec<&shear::ShearPoint> = points
        .iter()
        .filter(|p| (lo..=hi).contains(&p.avg.inertial.0))
        .collect();
    let i: Vec<f64> = pts.iter().map(|p| p.avg.inertial.0).collect();
    let fit = |f: &dyn Fn(&shear::Averages) -> f64| {
        let y: Vec<f64> = pts.iter().map(|p| f(&p.avg)).collect();
        shear::power_exponent(&i, &y)
    };
    [
        fit(&|a| a.gamma_n_over_tilde.0),
        fit(&|a| a.gamma_s_abs_over_tilde.0),
        fit(&|a| a.gamma_s_over_tilde.0),
        fit(&|a| a.gamma_s_all_over_tilde.0),
    ]
}

/// The energy balance's split of the Γ_s exponent, fitted over `lo ≤ I ≤ hi` (log-log, each
/// with its standard error): eq. 4.9 with the total sliding dissipation gives
/// `⟨Γ_s⟩_sliding / Γ̃ = μ_s I / (Z φ f_sl)` (`f_sl` the sliding fraction), and eq. 4.8's
/// `|F_t| |v_t|` differs from `−F_t · v_t` by a factor `r`, so
/// `p(Γ_s) = p(μ_s) − p(Zφ/I) − p(f_sl) + p(r)` up to the product-of-means approximation.
/// Returns, in order, the exponents of `μ_s`, `Zφ/I`, `f_sl`, `r`.
pub fn gamma_s_balance(points: &[shear::ShearPoint], lo: f64, hi: f64) -> [(f64, f64); 4] {
    let pts: Vec<&shear::Averages> = points
        .iter()
        .map(|p| &p.avg)
        .filter(|a| (lo..=hi).contains(&a.inertial.0))
        .collect();
    let i: Vec<f64> = pts.iter().map(|a| a.inertial.0).collect();
    let fit = |f: &dyn Fn(&shear::Averages) -> f64| {
        shear::power_exponent(&i, &pts.iter().map(|a| f(a)).collect::<Vec<_>>())
    };
    [
        fit(&|a| a.mu_s),
        fit(&|a| a.z.0 * a.phi.0 / a.inertial.0),
        fit(&|a| a.sliding_fraction),
        fit(&|a| a.gamma_s_abs_over_tilde.0 / a.gamma_s_over_tilde.0),
    ]
}

/// Tolerance of the cell's σ_yy (eq. 4.7 plus the kinetic part) against the mean normal
/// traction of the two walls: the `y` virial makes them equal in a steady state up to
/// `H_eff / H` (the walls' load-weighted planes lie inside their centre planes; 0.990 measured
/// at I = 0.5) and the window's sampling error (0.6 % over 120 strain at I = 0.5); module doc of
/// [`crate::shear`].
pub const SIGMA_WALL_TOL: f64 = 0.02;

/// Monotonicity of a noisy sequence judged against its standard errors: an increment
/// `y_{k+1} − y_k` counts as a decrease (increase) only beyond [`MONOTONE_SE`] times
/// `σ_diff = sqrt(se_k² + se_{k+1}²)`.
///
/// Decision, a loosening of the "μ(I) rises monotonically; φ falls with I", stated here,
/// in the test doc and in the README: at low `I` the window means scatter by more than their
/// steps (our first sweeps: μ dipped by 0.025 at 1e-2, within one standard deviation of the
/// samples), so a check of raw increments against 0 tests the noise, not the trend. The check
/// instead fails on a decrease of μ (increase of φ) that is significant at 2 σ_diff, with the
/// block standard errors of [`shear::Averages::mu_se`] and [`shear::Averages::phi_se`].
pub const MONOTONE_SE: f64 = 2.0;

/// For a sequence `y` with standard errors `se`, ordered by `I`: `[min, max]` over `k` of
/// `(y_{k+1} − y_k) / sqrt(se_k² + se_{k+1}²)` (see [`MONOTONE_SE`]).
pub fn monotonicity(y: &[f64], se: &[f64]) -> [f64; 2] {
    let z: Vec<f64> = (1..y.len())
        .map(|k| (y[k] - y[k - 1]) / (se[k] * se[k] + se[k - 1] * se[k - 1]).sqrt().max(1e-300))
        .collect();
    [
        z.iter().copied().fold(f64::INFINITY, f64::min),
        z.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    ]
}

/// Case 6: the simple-shear cell of ch. 4.3.1 ([`crate::shear`]), [`shear::SweepPlan::reduced_cell`]
/// (or `quick`). Per inertial number: μ by eq. 4.6 over μ by eq. 4.7 within 3 % (quick: 5 %,
/// the 300-sphere cell). Full sweep only: per inertial number the cell's σ_yy against the mean
/// traction of the two walls within [`SIGMA_WALL_TOL`] (the quick windows are shorter than the
/// bed's vertical oscillation needs); μ(I) rising and φ(I) falling, judged against the
/// increments' standard errors ([`MONOTONE_SE`], a stated loosening); the quasi-static φ (lowest
/// I) against the thesis' 0.59 within 3 %, the fits of eqs. 4.10 and 4.11 (rms residual ≤ 5 % of
/// the mean Z, ≤ 1 % of the mean φ), and the power-law exponents of ⟨Γ_n⟩/Γ̃ and ⟨Γ_s⟩/Γ̃
/// against the thesis' 2.4 and 1.87 within 15 %, fitted over `I ≥` [`EXPONENT_FIT_MIN_I`].
/// Returns the lines and the sweep (for the table and plot).
pub fn simple_shear(quick: bool) -> (Vec<CheckLine>, Vec<shear::ShearPoint>) {
    let t0 = Instant::now();
    let plan = if quick {
        shear::SweepPlan::quick()
    } else {
        shear::SweepPlan::reduced_cell()
    };
    let tag = if quick {
        "simple_shear_quick"
    } else {
        "simple_shear"
    };
    let tol = if quick { 0.05 } else { 0.03 };
    let points = match shear::sweep(&plan) {
        Ok(p) => p,
        Err(why) => {
            let name = format!("dem.{tag}.run");
            return (
                vec![fail(&name, 1.0, tol, ErrorKind::Relative, t0, &why)],
                Vec::new(),
            );
        }
    };
    let w = t0.elapsed().as_secs_f64();
    let mut out: Vec<CheckLine> = points
        .iter()
        .flat_map(|p| point_lines(tag, p, quick, tol))
        .collect();
    if !quick {
        out.extend(sweep_lines(tag, &points, w));
    }
    (out, points)
}

/// The full-size sweep's results file, committed with the crate
/// (`solvers/dem/docs/simple_shear_10k.txt`; [`crate::shear_results`]).
pub fn full_size_results_path() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/simple_shear_10k.txt")
}

/// Smallest `h/d̃` of the full-size cell after the compression (thesis ch. 4.3.1: `h/d̃ ≥ 20`).
pub const MIN_H_OVER_D: f64 = 20.0;

/// Validation 6 on the full-size cell ([`shear::SweepPlan::full_size`]) from its results file
/// `path`, run in pieces across sessions ([`crate::shear_results`]): per finished inertial
/// number the lines of the reduced cell's sweep plus `h/d̃ ≥` [`MIN_H_OVER_D`] after the
/// compression; `points_present`, the number of the plan's nine inertial numbers with a row
/// (fails until all are there, naming the missing ones); and, once all are there, the
/// sweep-wide lines. Runs nothing: [`finish_full_size`] runs the missing points.
pub fn simple_shear_full_size(path: &std::path::Path) -> (Vec<CheckLine>, Vec<shear::ShearPoint>) {
    let tag = "simple_shear_10k";
    let plan = shear::SweepPlan::full_size();
    let rows = match crate::shear_results::read(path) {
        Ok(r) => r,
        Err(why) => {
            let name = format!("dem.{tag}.results_file");
            let t0 = Instant::now();
            return (
                vec![fail(&name, 1.0, 0.0, ErrorKind::Relative, t0, &why)],
                Vec::new(),
            );
        }
    };
    let missing = crate::shear_results::missing(&plan, &rows);
    let twice = rows.iter().enumerate().find(|(k, r)| {
        rows[..*k]
            .iter()
            .any(|q| crate::shear_results::same_target(q.point.target, r.point.target))
    });
    if let Some((_, r)) = twice {
        let why = format!(
            "{}: two rows for I = {}; keep one",
            path.display(),
            r.point.target
        );
        let name = format!("dem.{tag}.results_file");
        return (
            vec![fail(
                &name,
                1.0,
                0.0,
                ErrorKind::Relative,
                Instant::now(),
                &why,
            )],
            Vec::new(),
        );
    }
    let w: f64 = rows.iter().map(|r| r.info.wall_s).sum();
    let mut out = Vec::new();
    for r in &rows {
        out.extend(point_lines(tag, &r.point, false, 0.03));
        out.push(CheckLine::new(
            &format!("dem.{tag}.I={:.0e}.h_over_d", r.point.target),
            r.info.h_over_d,
            MIN_H_OVER_D,
            0.0,
            ErrorKind::AtLeast,
            r.info.wall_s,
        ));
    }
    let present = plan.points.len() - missing.len();
    if !missing.is_empty() {
        tracing::warn!(
            "dem.{tag}: {} of {} inertial numbers have no row in {} yet: {missing:?} (run them with `DEM_SHEAR_POINTS=... cargo test --release -p grainflow-dem v6_full_size_run -- --ignored --nocapture`)",
            missing.len(),
            plan.points.len(),
            path.display()
        );
    }
    out.push(CheckLine::new(
        &format!("dem.{tag}.points_present"),
        present as f64,
        plan.points.len() as f64,
        0.0,
        ErrorKind::AtLeast,
        w,
    ));
    let points: Vec<shear::ShearPoint> = rows.into_iter().map(|r| r.point).collect();
    if missing.is_empty() {
        out.extend(sweep_lines(tag, &points, w));
    }
    (out, points)
}

/// Runs the full-size plan's inertial numbers `targets` (default: every one without a row,
/// highest first), appending each row to `path` as it lands, then evaluates
/// [`simple_shear_full_size`] on the file. `commit` is recorded in the rows.
pub fn finish_full_size(
    path: &std::path::Path,
    targets: Option<Vec<f64>>,
    commit: &str,
) -> Result<(Vec<CheckLine>, Vec<shear::ShearPoint>), String> {
    let plan = shear::SweepPlan::full_size();
    let rows = crate::shear_results::read(path)?;
    let missing = crate::shear_results::missing(&plan, &rows);
    let targets: Vec<f64> = match targets {
        None => missing,
        Some(t) => t
            .into_iter()
            .filter(|&i| {
                let new = !rows
                    .iter()
                    .any(|r| crate::shear_results::same_target(r.point.target, i));
                if !new {
                    eprintln!(
                        "I = {i} already has a row in {} (delete it to run it again)",
                        path.display()
                    );
                }
                new
            })
            .collect(),
    };
    crate::shear_results::run_points(&plan, &targets, commit, |row| {
        eprintln!(
            "full-size I = {:.0e}: mu(4.7) {:.4}, mu(4.6)/mu(4.7) {:.4}, phi {:.4}, Z {:.3}, {:.0} s",
            row.point.target,
            row.point.avg.mu_stress.0,
            row.point.avg.mu_law / row.point.avg.mu_stress.0,
            row.point.avg.phi.0,
            row.point.avg.z.0,
            row.info.wall_s
        );
        crate::shear_results::append(path, &plan, row)
    })?;
    let left = crate::shear_results::missing(&plan, &crate::shear_results::read(path)?);
    if !left.is_empty() {
        eprintln!("full-size: no row yet for I = {left:?}");
    }
    Ok(simple_shear_full_size(path))
}

/// [`finish_full_size`] configured from the environment, for the ignored tests that run the
/// sweep in pieces: `DEM_SHEAR_POINTS` (comma-separated inertial numbers of the plan; empty: run
/// nothing, only check the file; unset: every missing one, highest first), `DEM_SHEAR_10K_FILE`
/// (default [`full_size_results_path`]); the commit from `git rev-parse --short HEAD`.
pub fn finish_full_size_from_env() -> Result<(Vec<CheckLine>, Vec<shear::ShearPoint>), String> {
    let path = std::env::var("DEM_SHEAR_10K_FILE")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|_| full_size_results_path());
    let targets = match std::env::var("DEM_SHEAR_POINTS") {
        Ok(v) => Some(
            v.split(',')
                .filter(|x| !x.trim().is_empty())
                .map(|x| {
                    x.trim().parse::<f64>().map_err(|e| {
                        format!("DEM_SHEAR_POINTS: `{x}` is not a number ({e}); give e.g. 0.5,0.2")
                    })
                })
                .collect::<Result<Vec<f64>, String>>()?,
        ),
        Err(_) => None,
    };
    let commit = std::process::Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .output()
        .ok()
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".into());
    finish_full_size(&path, targets, &commit)
}

/// Validation 6's lines of one inertial number: μ(4.6)/μ(4.7) within `tol`, and (not `quick`)
/// the cell's σ_yy against the walls' mean traction within [`SIGMA_WALL_TOL`].
fn point_lines(tag: &str, p: &shear::ShearPoint, quick: bool, tol: f64) -> Vec<CheckLine> {
    let mut out = vec![CheckLine::new(
        &format!("dem.{tag}.I={:.0e}.mu_eq4.6_over_mu_eq4.7", p.target),
        p.avg.mu_law / p.avg.mu_stress.0,
        1.0,
        tol,
        ErrorKind::Relative,
        p.wall_s,
    )];
    if !quick {
        let walls = 0.5 * (p.avg.wall_sigma_yy + p.avg.bottom_sigma_yy);
        out.push(CheckLine::new(
            &format!("dem.{tag}.I={:.0e}.sigma_yy_over_wall_traction", p.target),
            p.avg.sigma_yy.0 / walls,
            1.0,
            SIGMA_WALL_TOL,
            ErrorKind::Relative,
            p.wall_s,
        ));
    }
    out
}

/// Validation 6's lines over the whole sweep (monotonicity, φ_qs, the fits of eqs. 4.10 and
/// 4.11, the Γ exponents), `w` the sweep's wall seconds.
fn sweep_lines(tag: &str, points: &[shear::ShearPoint], w: f64) -> Vec<CheckLine> {
    let mut out = Vec::new();
    // ascending I
    let mut pts: Vec<&shear::ShearPoint> = points.iter().collect();
    pts.sort_by(|a, b| a.avg.inertial.0.total_cmp(&b.avg.inertial.0));
    let i: Vec<f64> = pts.iter().map(|p| p.avg.inertial.0).collect();
    let mu: Vec<f64> = pts.iter().map(|p| p.avg.mu_stress.0).collect();
    let phi: Vec<f64> = pts.iter().map(|p| p.avg.phi.0).collect();
    let z: Vec<f64> = pts.iter().map(|p| p.avg.z.0).collect();
    let mu_se: Vec<f64> = pts.iter().map(|p| p.avg.mu_se).collect();
    let phi_se: Vec<f64> = pts.iter().map(|p| p.avg.phi_se).collect();
    let [min_dmu, _] = monotonicity(&mu, &mu_se);
    let [_, max_dphi] = monotonicity(&phi, &phi_se);
    let (phi_max, m, phi_rms) = shear::fit_line(&i, &phi);
    let (z1, z2, b, z_rms) = shear::fit_eq_4_10(&i, &z);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    tracing::info!(
        "eq. 4.10: Z = {z1:.3} + {z2:.4}/({b:.4} + I), rms {z_rms:.3}; eq. 4.11: phi = {phi_max:.4} - {:.4} I, rms {phi_rms:.4}",
        -m
    );
    let line = |n: &str, v: f64, r: f64, t: f64, k: ErrorKind| {
        CheckLine::new(&format!("dem.{tag}.{n}"), v, r, t, k, w)
    };
    out.push(line(
        "mu_smallest_increment_with_I_over_its_se",
        min_dmu,
        -MONOTONE_SE,
        0.0,
        ErrorKind::AtLeast,
    ));
    out.push(line(
        "phi_largest_increment_with_I_over_its_se",
        max_dphi,
        MONOTONE_SE,
        0.0,
        ErrorKind::AtMost,
    ));
    out.push(line(
        "phi_quasi_static",
        phi[0],
        0.59,
        0.03,
        ErrorKind::Relative,
    ));
    out.push(line(
        "fit_eq4.10_rms_over_mean_Z",
        z_rms / mean(&z),
        0.05,
        0.0,
        ErrorKind::AtMost,
    ));
    out.push(line(
        "fit_eq4.11_rms_over_mean_phi",
        phi_rms / mean(&phi),
        0.01,
        0.0,
        ErrorKind::AtMost,
    ));
    out.push(line(
        "fit_eq4.11_phi_max",
        phi_max,
        0.59,
        0.03,
        ErrorKind::Relative,
    ));
    let [(pn, _), (ps, _), _, _] = gamma_exponents(points);
    out.push(line("exponent_Gamma_n", pn, 2.4, 0.15, ErrorKind::Relative));
    out.push(line(
        "exponent_Gamma_s",
        ps,
        1.87,
        0.15,
        ErrorKind::Relative,
    ));
    out
}

const R: f64 = 1e-3;
const RHO: f64 = 2500.0;

/// Two equal particles on the x axis, gap `gap`, approaching with relative normal speed `vn`
/// and relative tangential (y) speed `vt`; symmetric velocities.
/// `y_offset` is the initial `y_1 - y_2`.
fn pair_setup<const D: usize>(
    model: Model,
    mat: Material,
    vn: f64,
    vt: f64,
    gap: f64,
    y_offset: f64,
) -> Setup<D> {
    let dom = Domain {
        lo: [-1.0; D],
        hi: [1.0; D],
        periodic: [false; D],
    };
    let mut s = Setup::new(model, vec![mat], dom);
    let mut x1 = [0.0; D];
    let mut x2 = [0.0; D];
    // centre distance 2R + gap at the start
    let dx = ((2.0 * R + gap).powi(2) - y_offset * y_offset).sqrt();
    x1[0] = -0.5 * dx;
    x2[0] = 0.5 * dx;
    x1[1] = 0.5 * y_offset;
    x2[1] = -0.5 * y_offset;
    let mut v1 = [0.0; D];
    let mut v2 = [0.0; D];
    v1[0] = 0.5 * vn;
    v2[0] = -0.5 * vn;
    v1[1] = 0.5 * vt;
    v2[1] = -0.5 * vt;
    s.particles = vec![
        ParticleInit {
            x: x1,
            v: v1,
            w: [0.0; 3],
            r: R,
            mat: 0,
        },
        ParticleInit {
            x: x2,
            v: v2,
            w: [0.0; 3],
            r: R,
            mat: 0,
        },
    ];
    s
}

fn overlap<const D: usize>(d: &Dem<D>) -> f64 {
    let s = d.separation(0, 1);
    d.r[0] + d.r[1] - crate::geom::dot(&s, &s).sqrt()
}

/// Result of a resolved two-body collision.
struct Collision<const D: usize> {
    duration: f64,
    before: Dem<D>,
    after: Dem<D>,
    /// Smallest and largest normal force of the pair over the steps (positive repulsive).
    fn_range: (f64, f64),
}

/// Normal force of the pair (0, 1) at the last evaluation, positive repulsive (0 apart).
fn pair_normal_force<const D: usize>(d: &Dem<D>) -> f64 {
    (0..d.pairs.len())
        .map(|p| {
            let (i, j) = (d.pairs.i[p] as usize, d.pairs.j[p] as usize);
            let l = d.separation(i, j);
            crate::geom::dot(&d.out[p].f, &l) / crate::geom::dot(&l, &l).sqrt()
        })
        .sum()
}

/// Steps `dt` until the pair has touched and separated (or `max_steps`); contact start and end
/// are located by linear interpolation of the overlap between steps.
fn collide<const D: usize>(s: Setup<D>, dt: f64, max_steps: usize) -> Result<Collision<D>, String> {
    let mut d = Dem::new(s)?;
    let before = d.clone();
    let mut t = 0.0;
    let mut prev = overlap(&d);
    let mut t_in = None;
    let mut t_out = None;
    let mut fn_range = (f64::INFINITY, f64::NEG_INFINITY);
    for _ in 0..max_steps {
        d.step(dt)?;
        t += dt;
        let f = pair_normal_force(&d);
        fn_range = (fn_range.0.min(f), fn_range.1.max(f));
        let o = overlap(&d);
        if t_in.is_none() && prev <= 0.0 && o > 0.0 {
            t_in = Some(t - dt + dt * (-prev) / (o - prev));
        }
        if t_in.is_some() && prev > 0.0 && o <= 0.0 {
            t_out = Some(t - dt + dt * prev / (prev - o));
            break;
        }
        prev = o;
    }
    match (t_in, t_out) {
        (Some(a), Some(b)) => {
            // a few more steps so the pair is clearly apart
            for _ in 0..3 {
                d.step(dt)?;
            }
            Ok(Collision {
                duration: b - a,
                before,
                after: d,
                fn_range,
            })
        }
        _ => Err("the particles did not complete a collision".into()),
    }
}

fn fail(
    name: &str,
    reference: f64,
    tol: f64,
    kind: ErrorKind,
    t0: Instant,
    why: &str,
) -> CheckLine {
    tracing::error!("{name}: {why}");
    #[cfg(test)]
    eprintln!("{name}: {why}");
    CheckLine::new(
        name,
        f64::NAN,
        reference,
        tol,
        kind,
        t0.elapsed().as_secs_f64(),
    )
}

/// Case 1: undamped head-on Hertz collision, 2000 steps per contact duration.
pub fn hertz_head_on() -> Vec<CheckLine> {
    let t0 = Instant::now();
    let mat = Material {
        density: RHO,
        kn: 1e9,
        kt: 0.5e9,
        damp: 0.0,
        mu: 0.3,
    };
    let v0 = 1.0;
    let (m, _) = crate::solver::mass_and_inv_inertia::<3>(RHO, R);
    let tc = hertz::contact_duration(mat.kn, 0.5 * m, 0.5 * R, v0);
    let gap = 0.05 * R;
    let dt = tc / 2000.0;
    let steps = (gap / v0 / dt) as usize + 4000;
    let s = pair_setup::<3>(Model::Hertz, mat, v0, 0.0, gap, 0.0);
    match collide(s, dt, steps) {
        Ok(c) => {
            let e0 = c.before.kinetic_energy();
            let e1 = c.after.kinetic_energy();
            let w = t0.elapsed().as_secs_f64();
            vec![
                CheckLine::new(
                    "dem.hertz_head_on.duration",
                    c.duration,
                    tc,
                    0.01,
                    ErrorKind::Relative,
                    w,
                ),
                CheckLine::new(
                    "dem.hertz_head_on.energy",
                    e1,
                    e0,
                    1e-6,
                    ErrorKind::Relative,
                    w,
                ),
            ]
        }
        Err(why) => vec![
            fail(
                "dem.hertz_head_on.duration",
                tc,
                0.01,
                ErrorKind::Relative,
                t0,
                &why,
            ),
            fail(
                "dem.hertz_head_on.energy",
                1.0,
                1e-6,
                ErrorKind::Relative,
                t0,
                &why,
            ),
        ],
    }
}

/// Relative normal rebound velocity over the approach velocity.
fn restitution_of<const D: usize>(c: &Collision<D>) -> f64 {
    let before = c.before.v[1][0] - c.before.v[0][0];
    let after = c.after.v[1][0] - c.after.v[0][0];
    -after / before
}

/// The frictionless linear pair material of the restitution cases (`k_n = k_t = 1e4` N/m,
/// damping ratio `zeta`).
fn linear_material(zeta: f64) -> Material {
    Material {
        density: RHO,
        kn: 1e4,
        kt: 1e4,
        damp: zeta,
        mu: 0.0,
    }
}

/// The frictionless Hertz pair material of the restitution cases ([`HERTZ_KN`], [`HERTZ_GAMMA_N`]).
fn hertz_material() -> Material {
    Material {
        density: RHO,
        kn: HERTZ_KN,
        kt: 0.5 * HERTZ_KN,
        damp: HERTZ_GAMMA_N,
        mu: 0.0,
    }
}

/// Case 2a: linear spring-dashpot restitution for ζ = 0.05, 0.2, 0.5, 1000 steps per contact.
pub fn linear_restitution() -> Vec<CheckLine> {
    let mut out = Vec::new();
    for zeta in [0.05, 0.2, 0.5] {
        let t0 = Instant::now();
        let mat = linear_material(zeta);
        let (m, _) = crate::solver::mass_and_inv_inertia::<3>(RHO, R);
        let tc = std::f64::consts::PI / (mat.kn / (0.5 * m) * (1.0 - zeta * zeta)).sqrt();
        let dt = tc / 1000.0;
        let gap = 0.02 * R;
        let v0 = 0.1;
        let s = pair_setup::<3>(Model::Linear, mat, v0, 0.0, gap, 0.0);
        let name = format!("dem.linear_restitution.zeta_{zeta}");
        let e_ref = linear::restitution(zeta);
        match collide(s, dt, (gap / v0 / dt) as usize + 3000) {
            Ok(c) => out.push(CheckLine::new(
                &name,
                restitution_of(&c),
                e_ref,
                0.005,
                ErrorKind::Relative,
                t0.elapsed().as_secs_f64(),
            )),
            Err(why) => out.push(fail(&name, e_ref, 0.005, ErrorKind::Relative, t0, &why)),
        }
    }
    out
}

/// Independent reference: RK4 integration of the two-body Hertz contact ODE
/// `m_eff δ'' = -sqrt(R_eff δ) (k_n δ + m_eff γ_n δ')` from `δ = 0, δ' = v0` until `δ` returns to
/// zero, with `steps` steps per undamped contact duration; returns `e = -δ'_end / v0`. The last
/// step is cut by bisection on its length so the exit lands on `δ = 0`.
///
/// `limit_damping`: the contact force `sqrt(R_eff δ) (k_n δ + m_eff γ_n δ')` is clamped at zero
/// (LAMMPS' `limit_damping`, [`crate::model::LimitDamping`]).
pub fn hertz_restitution_rk4(
    kn: f64,
    gamma_n: f64,
    meff: f64,
    reff: f64,
    v0: f64,
    steps: usize,
    limit_damping: bool,
) -> f64 {
    let acc = |d: f64, u: f64| {
        if d <= 0.0 {
            return 0.0;
        }
        let f = (reff * d).sqrt() * (kn * d + meff * gamma_n * u);
        if limit_damping && f < 0.0 {
            0.0
        } else {
            -f / meff
        }
    };
    let rk4 = |d: f64, u: f64, h: f64| {
        let (k1d, k1u) = (u, acc(d, u));
        let (k2d, k2u) = (u + 0.5 * h * k1u, acc(d + 0.5 * h * k1d, u + 0.5 * h * k1u));
        let (k3d, k3u) = (u + 0.5 * h * k2u, acc(d + 0.5 * h * k2d, u + 0.5 * h * k2u));
        let (k4d, k4u) = (u + h * k3u, acc(d + h * k3d, u + h * k3u));
        (
            d + h / 6.0 * (k1d + 2.0 * k2d + 2.0 * k3d + k4d),
            u + h / 6.0 * (k1u + 2.0 * k2u + 2.0 * k3u + k4u),
        )
    };
    let h = hertz::contact_duration(kn, meff, reff, v0) / steps as f64;
    let (mut d, mut u) = (0.0, v0);
    for _ in 0..10 * steps {
        let (d1, u1) = rk4(d, u, h);
        if d1 <= 0.0 && u1 < 0.0 {
            // bisect the step length for the exit time
            let (mut a, mut b) = (0.0, h);
            for _ in 0..60 {
                let c = 0.5 * (a + b);
                if rk4(d, u, c).0 > 0.0 {
                    a = c;
                } else {
                    b = c;
                }
            }
            return -rk4(d, u, b).1 / v0;
        }
        d = d1;
        u = u1;
    }
    f64::NAN
}

/// γ_n of the Hertz restitution cases (1/(m·s)): e ≈ 0.81 at 0.1 m/s falling to ≈ 0.59 at
/// 10 m/s (1 mm grains of 2500 kg/m³, k_n = 1 GPa).
pub const HERTZ_GAMMA_N: f64 = 5.0e8;
/// k_n of the Hertz restitution cases (Pa).
pub const HERTZ_KN: f64 = 1e9;

/// Case 2b: damped Hertz restitution vs RK4 over impact speeds 0.1-10 m/s, 1000 DEM steps per
/// contact duration.
pub fn hertz_restitution(quick: bool) -> Vec<CheckLine> {
    let speeds: &[f64] = if quick {
        &[0.1, 1.0, 10.0]
    } else {
        &[0.1, 0.3, 1.0, 3.0, 10.0]
    };
    let mut out = Vec::new();
    for &v0 in speeds {
        let t0 = Instant::now();
        let mat = hertz_material();
        let (m, _) = crate::solver::mass_and_inv_inertia::<3>(RHO, R);
        let tc = hertz::contact_duration(mat.kn, 0.5 * m, 0.5 * R, v0);
        let e_ref = hertz_restitution_rk4(mat.kn, mat.damp, 0.5 * m, 0.5 * R, v0, 100_000, false);
        let dt = tc / 1000.0;
        let gap = 0.01 * R;
        let s = pair_setup::<3>(Model::Hertz, mat, v0, 0.0, gap, 0.0);
        let name = format!("dem.hertz_restitution.v_{v0}");
        match collide(s, dt, (gap / v0 / dt) as usize + 5000) {
            Ok(c) => out.push(CheckLine::new(
                &name,
                restitution_of(&c),
                e_ref,
                0.01,
                ErrorKind::Relative,
                t0.elapsed().as_secs_f64(),
            )),
            Err(why) => out.push(fail(&name, e_ref, 0.01, ErrorKind::Relative, t0, &why)),
        }
    }
    out
}

/// Restitution of the linear spring-dashpot (ζ < 1) with `limit_damping`: the pair flies apart
/// when the total force `k δ + c δ'` first reaches zero, at `ω_d t* = π - θ` with
/// `θ = atan2(2ζ sqrt(1-ζ²), 1 - 2ζ²)` (`ω_0 = sqrt(k/m_eff)`, `ω_d = ω_0 sqrt(1-ζ²)`), with the
/// velocity it has then: `e = exp(-ζ ω_0 t*) (ζ sin(ω_d t*) / sqrt(1-ζ²) - cos(ω_d t*))`
/// (from `δ = (v_0/ω_d) exp(-ζ ω_0 t) sin(ω_d t)`; Schwager & Pöschel, Phys. Rev. E 2007).
/// ζ = 0 gives 1, and the unclamped `exp(-π ζ / sqrt(1-ζ²))` is the same expression at
/// `ω_d t* = π`.
pub fn linear_restitution_limited(zeta: f64) -> f64 {
    let s = (1.0 - zeta * zeta).sqrt();
    let theta = (2.0 * zeta * s).atan2(1.0 - 2.0 * zeta * zeta);
    let wt = std::f64::consts::PI - theta;
    (-zeta / s * wt).exp() * (zeta / s * wt.sin() - wt.cos())
}

/// Case 2c: `limit_damping` ([`crate::model::LimitDamping`]) on the head-on collisions of case 2.
/// Per case three lines: the restitution against the clamped reference (linear ζ = 0.2, 0.5:
/// [`linear_restitution_limited`], 0.5 %; Hertz at 0.1, 1, 10 m/s: the RK4 integration with the
/// clamped force, 1 %); the smallest normal force over the largest in any step, at least 0
/// (never pulls); and the restitution over that of the same collision with the option off,
/// against the references' ratio (same tolerance) — the clamp's gain in restitution.
pub fn limit_damping() -> Vec<CheckLine> {
    let (m, _) = crate::solver::mass_and_inv_inertia::<3>(RHO, R);
    let mut cases = Vec::new();
    for zeta in [0.2, 0.5] {
        let mat = linear_material(zeta);
        let tc = std::f64::consts::PI / (mat.kn / (0.5 * m) * (1.0 - zeta * zeta)).sqrt();
        let refs = (linear_restitution_limited(zeta), linear::restitution(zeta));
        let name = format!("dem.limit_damping.linear.zeta_{zeta}");
        cases.push((name, Model::Linear, mat, 0.1, tc / 1000.0, 0.005, refs));
    }
    for v0 in [0.1, 1.0, 10.0] {
        let mat = hertz_material();
        let tc = hertz::contact_duration(mat.kn, 0.5 * m, 0.5 * R, v0);
        let rk4 =
            |limit| hertz_restitution_rk4(mat.kn, mat.damp, 0.5 * m, 0.5 * R, v0, 100_000, limit);
        let name = format!("dem.limit_damping.hertz.v_{v0}");
        cases.push((
            name,
            Model::Hertz,
            mat,
            v0,
            tc / 1000.0,
            0.01,
            (rk4(true), rk4(false)),
        ));
    }
    let mut out = Vec::new();
    for (name, model, mat, v0, dt, tol, (e_on, e_off)) in cases {
        let t0 = Instant::now();
        let gap = 0.01 * R;
        let run = |limit: bool| {
            let mut s = pair_setup::<3>(model, mat, v0, 0.0, gap, 0.0);
            s.limit_damping = limit;
            collide(s, dt, (gap / v0 / dt) as usize + 5000)
        };
        match (run(true), run(false)) {
            (Ok(on), Ok(off)) => {
                let w = t0.elapsed().as_secs_f64();
                let (e1, e0) = (restitution_of(&on), restitution_of(&off));
                out.push(CheckLine::new(
                    &format!("{name}.restitution"),
                    e1,
                    e_on,
                    tol,
                    ErrorKind::Relative,
                    w,
                ));
                out.push(CheckLine::new(
                    &format!("{name}.min_over_max_normal_force"),
                    on.fn_range.0 / on.fn_range.1,
                    0.0,
                    0.0,
                    ErrorKind::AtLeast,
                    w,
                ));
                out.push(CheckLine::new(
                    &format!("{name}.restitution_over_off"),
                    e1 / e0,
                    e_on / e_off,
                    tol,
                    ErrorKind::Relative,
                    w,
                ));
            }
            (Err(why), _) | (_, Err(why)) => {
                for (k, r, kind) in [
                    ("restitution", e_on, ErrorKind::Relative),
                    ("min_over_max_normal_force", 0.0, ErrorKind::AtLeast),
                    ("restitution_over_off", e_on / e_off, ErrorKind::Relative),
                ] {
                    out.push(fail(&format!("{name}.{k}"), r, tol, kind, t0, &why));
                }
            }
        }
    }
    out
}

/// Case 3: oblique sliding impact (Hertz, μ = 0.3, relative normal 1 m/s, tangential 5 m/s, so
/// the contact slides throughout). Rigid-body Coulomb limit with the measured restitution `e`:
/// normal impulse `J = m_eff (1 + e) v_n`, each body's tangential speed changes by `μ J / m` and
/// its spin by `μ J r / I` (`I = 2/5 m r²` spheres, `1/2 m r²` disks). The rigid-body limit
/// assumes a fixed normal, so the grains are stiff (k_n = 10 GPa, contact ~10 µs) and offset in `y`
/// so that their line of centres is along `x` at mid-contact; the normal turns by ±0.6° during
/// the contact. 4000 steps per contact duration.
pub fn oblique<const D: usize>() -> Vec<CheckLine> {
    let t0 = Instant::now();
    let mu = 0.3;
    let kn = 1e10;
    let mat = Material {
        density: RHO,
        kn,
        kt: 0.5 * kn,
        damp: HERTZ_GAMMA_N,
        mu,
    };
    let (vn, vt) = (1.0, 5.0);
    let (m, inv_i) = crate::solver::mass_and_inv_inertia::<D>(RHO, R);
    // disks per unit thickness are heavier: scale k_n with the mass for the same contact time
    let mat = Material {
        kn: kn * m / crate::solver::mass_and_inv_inertia::<3>(RHO, R).0,
        kt: 0.5 * kn * m / crate::solver::mass_and_inv_inertia::<3>(RHO, R).0,
        ..mat
    };
    let tc = hertz::contact_duration(mat.kn, 0.5 * m, 0.5 * R, vn);
    let dt = tc / 4000.0;
    let gap = 1e-3 * R;
    // y_1 - y_2 grows at vt: zero at mid-contact
    let y0 = -vt * (gap / vn + 0.5 * tc);
    let s = pair_setup::<D>(Model::Hertz, mat, vn, vt, gap, y0);
    let tag = if D == 2 { "disks" } else { "spheres" };
    let n1 = format!("dem.oblique_{tag}.tangential_velocity");
    let n2 = format!("dem.oblique_{tag}.angular_velocity");
    match collide(s, dt, (gap / vn / dt) as usize + 12000) {
        Ok(c) => {
            let e = restitution_of(&c);
            let j = 0.5 * m * (1.0 + e) * vn;
            let vt_ref = 0.5 * vt - mu * j / m;
            // friction on particle 1 points -y at its +x contact point: spin about -z
            let w_ref = -mu * j * R * inv_i;
            let w = t0.elapsed().as_secs_f64();
            vec![
                CheckLine::new(&n1, c.after.v[0][1], vt_ref, 0.01, ErrorKind::Relative, w),
                CheckLine::new(&n2, c.after.w[0][2], w_ref, 0.01, ErrorKind::Relative, w),
            ]
        }
        Err(why) => vec![
            fail(&n1, 0.0, 0.01, ErrorKind::Relative, t0, &why),
            fail(&n2, 0.0, 0.01, ErrorKind::Relative, t0, &why),
        ],
    }
}

fn wall<const D: usize>(axis: usize, upper: bool, pos: f64, motion: WallMotion) -> Wall<D> {
    Wall {
        axis,
        upper,
        pos,
        motion,
        vn: 0.0,
        vt: [0.0; D],
        mu: 0.0,
        cylinder: None,
        material: None,
        force: [0.0; D],
    }
}

/// Case 4: a pile settled under gravity on a bottom wall, periodic sideways (linear model,
/// ζ = 0.3, μ = 0.5, background damping 40/s, which exerts no force at rest). Bottom-wall force
/// vs total weight, time-averaged over the end of the run.
pub fn pile<const D: usize>(quick: bool) -> Vec<CheckLine> {
    let t0 = Instant::now();
    let name = format!("dem.pile_{D}d.mean_bottom_force_over_weight");
    let run = || -> Result<(f64, f64), String> {
        let n = match (D, quick) {
            (3, false) => 400,
            (3, true) => 200,
            (_, false) => 300,
            (_, true) => 150,
        };
        let width = 12.0 * R;
        // a loose start: solid fraction 0.1-0.2 in 3D, about 0.45 in 2D
        let height = if D == 3 {
            60.0 * R
        } else {
            0.59 * n as f64 * R
        };
        let mut lo = [0.0; D];
        let mut hi = [width; D];
        let mut periodic = [true; D];
        lo[1] = 0.0;
        hi[1] = height;
        periodic[1] = false;
        let mat = Material {
            density: RHO,
            kn: if D == 3 { 1e3 } else { 1e6 },
            kt: if D == 3 { 1e3 } else { 1e6 },
            damp: 0.3,
            mu: 0.5,
        };
        let dom = Domain { lo, hi, periodic };
        let mut s = Setup::new(Model::Linear, vec![mat], dom);
        s.particles = random_packing(n, 0.8 * R, 1.2 * R, lo, hi, periodic, 7, 0, 0.0)?;
        let mut w = wall::<D>(1, false, 0.0, WallMotion::Fixed);
        w.mu = 0.5;
        s.walls = vec![w];
        let mut g = [0.0; D];
        g[1] = -9.81;
        s.gravity = g;
        s.global_damping = 40.0;
        let mut d = Dem::new(s)?;
        let weight: f64 = d.m.iter().sum::<f64>() * 9.81;
        let dt = d.stable_step();
        // fall at the terminal speed g/c ≈ 0.25 m/s (with margin), then relax
        let settle = 0.4 + 1.5 * height / (9.81 / 40.0);
        let steps = (settle / dt) as usize;
        for _ in 0..steps {
            d.step(dt)?;
        }
        // Then the wall force averaged over a further quarter of the settling time: the settled
        // pile keeps small elastic (mostly tangential, undamped by the contact law) oscillations
        // that make the instantaneous force swing by ~1 %; the time average equals the weight up
        // to the change of the pile's momentum over the window. The background damping stays on;
        // it exerts no mean force at rest.
        let avg = steps / 4;
        let mut fsum = 0.0;
        for _ in 0..avg {
            d.step(dt)?;
            fsum += d.walls[0].force[1].abs();
        }
        Ok((fsum / avg as f64, weight))
    };
    match run() {
        Ok((f, wgt)) => vec![CheckLine::new(
            &name,
            f / wgt,
            1.0,
            0.005,
            ErrorKind::Relative,
            t0.elapsed().as_secs_f64(),
        )],
        Err(why) => vec![fail(&name, 1.0, 0.005, ErrorKind::Relative, t0, &why)],
    }
}

/// Case 5: the 2D oedometer of ch. 2.4: 58 disks, radii uniform in [2.5, 4] mm, μ = 0.5 between
/// particles, frictionless walls, no gravity, `k_n = k_t = 67.5 kN/mm` (per unit thickness),
/// 30 kPa on a servo top wall, run to equilibrium. Contact damping ζ = 0.3 and background
/// damping are added to reach equilibrium (the thesis does not state its damping).
pub fn oedometer_2d() -> Vec<CheckLine> {
    let t0 = Instant::now();
    let names: [&str; 6] = [
        "dem.oedometer_2d.top_reaction_over_stress_width",
        "dem.oedometer_2d.bottom_reaction_over_stress_width",
        "dem.oedometer_2d.max_force_residual_over_mean_force",
        "dem.oedometer_2d.max_moment_residual_over_mean_force_radius",
        "dem.oedometer_2d.stress_yy_eq4.7_over_applied",
        "dem.oedometer_2d.mean_particle_stress_yy_eq2.7_over_applied",
    ];
    let run = || -> Result<[f64; 6], String> {
        let (res, d) = oedometer_state()?;
        // stress averages over the wall-bounded sample against the applied 30 kPa
        let sigma = d.stress();
        let v = d.volume();
        let ps = d.particle_stress();
        let mut sum_yy = 0.0;
        for (i, s) in ps.iter().enumerate() {
            sum_yy += std::f64::consts::PI * d.r[i] * d.r[i] * s[4];
        }
        Ok([
            res[0],
            res[1],
            res[2],
            res[3],
            sigma[4] / OEDOMETER_STRESS,
            -sum_yy / v / OEDOMETER_STRESS,
        ])
    };
    let w = |t0: Instant| t0.elapsed().as_secs_f64();
    match run() {
        Ok(r) => vec![
            CheckLine::new(names[0], r[0], 1.0, 0.005, ErrorKind::Relative, w(t0)),
            CheckLine::new(names[1], r[1], 1.0, 0.005, ErrorKind::Relative, w(t0)),
            CheckLine::new(names[2], r[2], 1e-6, 0.0, ErrorKind::AtMost, w(t0)),
            CheckLine::new(names[3], r[3], 1e-6, 0.0, ErrorKind::AtMost, w(t0)),
            CheckLine::new(names[4], r[4], 1.0, 0.005, ErrorKind::Relative, w(t0)),
            CheckLine::new(names[5], r[5], 1.0, 0.005, ErrorKind::Relative, w(t0)),
        ],
        Err(why) => vec![
            fail(names[0], 1.0, 0.005, ErrorKind::Relative, t0, &why),
            fail(names[1], 1.0, 0.005, ErrorKind::Relative, t0, &why),
            fail(names[2], 1e-6, 0.0, ErrorKind::AtMost, t0, &why),
            fail(names[3], 1e-6, 0.0, ErrorKind::AtMost, t0, &why),
            fail(names[4], 1.0, 0.005, ErrorKind::Relative, t0, &why),
            fail(names[5], 1.0, 0.005, ErrorKind::Relative, t0, &why),
        ],
    }
}

/// Applied stress of the ch. 2.4 oedometer (Pa).
pub const OEDOMETER_STRESS: f64 = 30e3;

/// Runs the oedometer to equilibrium; returns `[top/σw, bottom/σw, max |ΣF|/⟨|f|⟩,
/// max |ΣM|/(⟨|f|⟩ ⟨r⟩)]` and the final solver (for the GEM issue's fixtures).
pub fn oedometer_state() -> Result<([f64; 4], Dem<2>), String> {
    let width = 0.04;
    let height = 0.16;
    let stress = OEDOMETER_STRESS;
    let lo = [0.0, 0.0];
    let hi = [width, height];
    let mat = Material {
        density: 2650.0,
        kn: 67.5e6,
        kt: 67.5e6,
        damp: 0.3,
        mu: 0.5,
    };
    let dom = Domain {
        lo,
        hi,
        periodic: [false, false],
    };
    let mut s = Setup::new(Model::Linear, vec![mat], dom);
    s.particles = random_packing(58, 2.5e-3, 4e-3, lo, hi, [false, false], 2015, 0, 0.0)?;
    s.walls = vec![
        wall(0, false, 0.0, WallMotion::Fixed),
        wall(0, true, width, WallMotion::Fixed),
        wall(1, false, 0.0, WallMotion::Fixed),
        wall(1, true, height, WallMotion::Servo { stress, gain: 0.0 }),
    ];
    let gain = crate::config::default_gain::<2>(Model::Linear, &s.materials, &s.particles);
    s.walls[3].motion = WallMotion::Servo { stress, gain };
    s.global_damping = 200.0;
    let mut d = Dem::new(s)?;
    let dt = d.stable_step();
    let target = stress * width;
    let eval = |d: &Dem<2>| {
        let fm = d.contact_force_magnitudes();
        let mean = fm.iter().sum::<f64>() / fm.len().max(1) as f64;
        let rmean = d.r.iter().sum::<f64>() / d.len() as f64;
        let mut fres = 0.0f64;
        let mut mres = 0.0f64;
        for (f, t) in d.contact_resultants() {
            fres = fres.max(crate::geom::norm(&f));
            mres = mres.max(t[2].abs());
        }
        [
            d.walls[3].force[1].abs() / target,
            d.walls[2].force[1].abs() / target,
            fres / mean,
            mres / (mean * rmean),
        ]
    };
    let max_steps = (2.0 / dt) as usize;
    let mut k = 0;
    loop {
        for _ in 0..1000 {
            d.step(dt)?;
        }
        k += 1000;
        let r = eval(&d);
        if (r[2] < 1e-7 && r[3] < 1e-7 && (r[0] - 1.0).abs() < 1e-4) || k >= max_steps {
            return Ok((r, d));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`monotonicity`] on a hand-computed sequence: increments +0.02 and −0.01 with
    /// `σ_diff = 0.01 √2` give `[−0.01, +0.02] / (0.01 √2)`; a step within 2 σ_diff passes the
    /// check of [`MONOTONE_SE`], one beyond it fails.
    #[test]
    fn monotonicity_is_the_increment_over_its_standard_error() {
        let [lo, hi] = monotonicity(&[0.30, 0.32, 0.31], &[0.01; 3]);
        let s = 0.01 * std::f64::consts::SQRT_2;
        assert!(
            (lo + 0.01 / s).abs() < 1e-12 && (hi - 0.02 / s).abs() < 1e-12,
            "{lo} {hi}"
        );
        assert!(lo >= -MONOTONE_SE);
        let [lo, _] = monotonicity(&[0.30, 0.26], &[0.01; 2]);
        assert!(lo < -MONOTONE_SE, "{lo}");
    }

    fn assert_pass(lines: &[CheckLine]) {
        for l in lines {
            println!("{l}");
        }
        for l in lines {
            assert!(l.pass, "{l}");
        }
        assert!(!lines.is_empty());
    }

    #[test]
    fn v1_hertz_head_on() {
        assert_pass(&hertz_head_on());
    }

    #[test]
    fn v2_linear_restitution() {
        assert_pass(&linear_restitution());
    }

    #[test]
    fn v2_hertz_restitution() {
        assert_pass(&hertz_restitution(true));
    }

    #[test]
    fn v3_oblique_spheres() {
        assert_pass(&oblique::<3>());
    }

    #[test]
    fn v3_oblique_disks() {
        assert_pass(&oblique::<2>());
    }

    #[test]
    fn v4_pile_3d() {
        assert_pass(&pile::<3>(true));
    }

    #[test]
    fn v4_pile_2d() {
        assert_pass(&pile::<2>(true));
    }

    #[test]
    fn v5_oedometer_2d() {
        assert_pass(&oedometer_2d());
    }

    /// The full-size lines from a results file with one row: that point's lines, `h/d̃`
    /// against 20, and `points_present` failing at 1 of 9 (no sweep-wide line yet); a missing
    /// file is no rows, a file with two rows for one I or a corrupt one one failed line.
    #[test]
    fn v6_full_size_from_a_partial_file() {
        let dir = std::env::temp_dir().join(format!("dem_v6_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("rows.txt");
        let _ = std::fs::remove_file(&path);
        let (lines, pts) = simple_shear_full_size(&path);
        assert!(
            pts.is_empty() && lines.len() == 1 && !lines[0].pass,
            "{lines:?}"
        );
        let avg = shear::Averages {
            mu_stress: (0.5, 0.01),
            mu_law: 0.51,
            sigma_yy: (1000.0, 10.0),
            wall_sigma_yy: 1001.0,
            bottom_sigma_yy: 999.0,
            ..Default::default()
        };
        let row = crate::shear_results::Row {
            point: shear::ShearPoint {
                target: 0.5,
                avg,
                wall_s: 10.0,
            },
            info: crate::shear_results::RowInfo {
                wall_s: 10.0,
                threads: 1,
                commit: "abc".into(),
                free: 10_000,
                h_over_d: 19.5,
            },
        };
        crate::shear_results::append(&path, &shear::SweepPlan::full_size(), &row).unwrap();
        let (lines, pts) = simple_shear_full_size(&path);
        let get = |n: &str| lines.iter().find(|l| l.name.ends_with(n)).unwrap();
        assert_eq!(pts.len(), 1);
        assert_eq!(lines.len(), 4, "{lines:?}");
        assert!(get("I=5e-1.mu_eq4.6_over_mu_eq4.7").pass);
        assert!((get("I=5e-1.mu_eq4.6_over_mu_eq4.7").measured - 1.02).abs() < 1e-12);
        assert!(get("I=5e-1.sigma_yy_over_wall_traction").pass);
        assert!(!get("I=5e-1.h_over_d").pass);
        let present = get("points_present");
        assert!(!present.pass && present.measured == 1.0 && present.reference == 9.0);
        crate::shear_results::append(&path, &shear::SweepPlan::full_size(), &row).unwrap();
        let (lines, _) = simple_shear_full_size(&path);
        assert!(lines.len() == 1 && !lines[0].pass && lines[0].name.ends_with("results_file"));
        std::fs::write(&path, "I_target x\n").unwrap();
        let (lines, _) = simple_shear_full_size(&path);
        assert!(lines.len() == 1 && !lines[0].pass && lines[0].name.ends_with("results_file"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Validation 6 on the full-size cell, in pieces ([`finish_full_size_from_env`]): runs the
    /// inertial numbers of `DEM_SHEAR_POINTS` (default every one without a row, highest first),
    /// appending each to [`full_size_results_path`], then checks the file. Fails while points are missing. With `RAYON_NUM_THREADS=1`, per point 10-40 min
    /// (I >= 0.02) to over an hour (I < 0.02) on the loaded shared machine; the rows' `wall_s`.
    #[test]
    #[ignore = "validation 6 full-size, hours in all: run in pieces (see the doc comment); per-point run times in solvers/dem/docs/simple_shear_10k.txt"]
    fn v6_full_size_run() {
        let (lines, _) = finish_full_size_from_env().unwrap();
        assert_pass(&lines);
    }

    #[test]
    fn v6_simple_shear_quick() {
        assert_pass(&simple_shear(true).0);
    }

    #[test]
    #[ignore = "the full (non-quick) suite: ~1 min plus the simple-shear sweep (see tests/dem_simple_shear.rs for its run time); run with --ignored --nocapture"]
    fn full_validation() {
        assert_pass(&validation(false));
    }

    /// FNV-1a over the bits of every position, velocity, spin and pair force of a damped
    /// head-on collision, step by step (the regression fingerprint of the contact law).
    fn trajectory_fingerprint(model: Model) -> u64 {
        let (m, _) = crate::solver::mass_and_inv_inertia::<3>(RHO, R);
        let (mat, dt, v0) = match model {
            Model::Linear => {
                let mat = linear_material(0.2);
                let tc = std::f64::consts::PI / (mat.kn / (0.5 * m) * (1.0 - 0.04)).sqrt();
                (mat, tc / 1000.0, 0.1)
            }
            Model::Hertz => {
                let mat = hertz_material();
                (
                    mat,
                    hertz::contact_duration(mat.kn, 0.5 * m, 0.5 * R, 1.0) / 1000.0,
                    1.0,
                )
            }
        };
        let gap = 0.01 * R;
        let mut d = Dem::new(pair_setup::<3>(model, mat, v0, 0.0, gap, 0.0)).unwrap();
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut eat = |x: f64| {
            h ^= x.to_bits();
            h = h.wrapping_mul(0x0100_0000_01b3);
        };
        for _ in 0..((gap / v0 / dt) as usize + 1500) {
            d.step(dt).unwrap();
            for i in 0..2 {
                d.x[i]
                    .iter()
                    .chain(&d.v[i])
                    .chain(&d.w[i])
                    .for_each(|&x| eat(x));
            }
            d.out.iter().flat_map(|o| o.f).for_each(&mut eat);
        }
        h
    }

    #[test]
    fn v2_limit_damping() {
        let lines = limit_damping();
        assert_pass(&lines);
        // the unclamped runs do pull (so the lines above test something)
        let (m, _) = crate::solver::mass_and_inv_inertia::<3>(RHO, R);
        let mat = linear_material(0.5);
        let tc = std::f64::consts::PI / (mat.kn / (0.5 * m) * 0.75).sqrt();
        let off = collide(
            pair_setup::<3>(Model::Linear, mat, 0.1, 0.0, 0.01 * R, 0.0),
            tc / 1000.0,
            6000,
        )
        .unwrap();
        println!("off: normal force range {:?}", off.fn_range);
        assert!(off.fn_range.0 < -0.1 * off.fn_range.1, "{:?}", off.fn_range);
    }

    /// With `limit_damping` off (the default) the trajectories are bit-identical to those before
    /// the option existed: fingerprints recorded at commit 7fb0f9b (`trajectory_fingerprint`).
    #[test]
    fn limit_damping_off_is_bit_identical_to_before() {
        assert_eq!(trajectory_fingerprint(Model::Linear), 0xb13a_cd79_f38a_0cad);
        assert_eq!(trajectory_fingerprint(Model::Hertz), 0xac7f_87d8_0381_d58c);
    }

    #[test]
    fn rk4_reference_converges() {
        // the reference itself: halving the step changes e by far less than the 1 % tolerance
        let (m, _) = crate::solver::mass_and_inv_inertia::<3>(RHO, R);
        let a = hertz_restitution_rk4(
            HERTZ_KN,
            HERTZ_GAMMA_N,
            0.5 * m,
            0.5 * R,
            1.0,
            50_000,
            false,
        );
        let b = hertz_restitution_rk4(
            HERTZ_KN,
            HERTZ_GAMMA_N,
            0.5 * m,
            0.5 * R,
            1.0,
            100_000,
            false,
        );
        assert!((a - b).abs() < 1e-6 * b, "{a} {b}");
        // undamped: e = 1
        let e = hertz_restitution_rk4(HERTZ_KN, 0.0, 0.5 * m, 0.5 * R, 1.0, 100_000, false);
        assert!((e - 1.0).abs() < 1e-8, "{e}");
    }
}
