//! Granular column collapse (ch. 5.4.3, Table 5.3; issue 4, checks 4 and 5).
//!
//! The column of [`crate::bench::column_collapse`] (grit, Δx = 1 cm, β on) released at t = 0
//! (decision: no containing wall, see `scenarios/sph_column_collapse.yaml`); runout `L` is the
//! largest x of an interior particle, height `H` the highest interior particle (ch. 5.4.3).

use crate::bench::column_collapse;
use crate::params::SphGranularParams;
use crate::SphGranular;
use grainflow_runtime::{CheckLine, ErrorKind, Time};
use std::time::Instant;

/// Outcome of one collapse run.
#[derive(Clone, Copy, Debug)]
pub struct Collapse {
    /// Runout L (m): largest x of an interior particle plus Δx/2.
    pub runout: f64,
    /// Final height H (m): highest interior particle plus Δx/2.
    pub height: f64,
    pub ke_density: f64,
    pub steps: u64,
    pub wall_s: f64,
}

/// Runs `p` to `t_end` s in 0.01 s windows.
pub fn run_collapse(p: SphGranularParams, t_end: f64) -> Result<Collapse, String> {
    let t0 = Instant::now();
    let half = 0.5 * p.dx;
    let mut a = SphGranular::new(p).map_err(|e| e.to_string())?;
    let windows = (t_end / 0.01).round() as usize;
    for w in 1..=windows {
        a.run_to(Time::from_secs(0.01 * w as f64))
            .map_err(|e| e.to_string())?;
    }
    Ok(Collapse {
        runout: a.max_coordinate(0, 1.0) + half,
        height: a.max_coordinate(2, 1.0) + half,
        ke_density: a.ke_density(),
        steps: a.steps(),
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// Check 5, stiffness: the grit column of aspect ratio 2 (9 × 8 × 18 particles) with κ = 1e5,
/// 1e6, 1e7 Pa runs stably with the negotiated step (eq. 5.28 corrected) and its runout and
/// height at `t_end` differ from κ = 1e5 by less than 5 %.
pub fn stiffness_checks(t_end: f64) -> Vec<CheckLine> {
    let mut out = Vec::new();
    let mut base: Option<Collapse> = None;
    for kappa in [1e5, 1e6, 1e7] {
        let mut p = column_collapse(9, 8, 18, 6);
        p.kappa = kappa;
        let tag = format!("sph_collapse_kappa{kappa:.0e}");
        match run_collapse(p, t_end) {
            Ok(c) => {
                tracing::info!(
                    "{tag}: L {:.4} m, H {:.4} m, KE density {:.3e} J/m³, {} steps, {:.0} s",
                    c.runout,
                    c.height,
                    c.ke_density,
                    c.steps,
                    c.wall_s
                );
                match base {
                    None => base = Some(c),
                    Some(b) => {
                        out.push(CheckLine::new(
                            &format!("{tag}_runout"),
                            c.runout,
                            b.runout,
                            0.05,
                            ErrorKind::Relative,
                            c.wall_s,
                        ));
                        out.push(CheckLine::new(
                            &format!("{tag}_height"),
                            c.height,
                            b.height,
                            0.05,
                            ErrorKind::Relative,
                            c.wall_s,
                        ));
                    }
                }
            }
            Err(e) => {
                tracing::error!("{tag}: {e}");
                out.push(CheckLine::new(
                    &format!("{tag}_stable"),
                    f64::NAN,
                    0.0,
                    0.0,
                    ErrorKind::Absolute,
                    0.0,
                ));
            }
        }
    }
    out
}

/// Eq. (5.32) fitted by least squares in log space: `(λ, α)` of `y = λ a^α`.
pub fn power_law(a: &[f64], y: &[f64]) -> Option<(f64, f64)> {
    let la: Vec<f64> = a.iter().map(|x| x.ln()).collect();
    let ly: Vec<f64> = y.iter().map(|x| x.ln()).collect();
    crate::diagnostics::fit_line(&la, &ly).map(|f| (f.intercept.exp(), f.slope))
}

/// Check 4: grit columns (L0 = 9 cm, 8 cm periodic width) of aspect ratios 2, 3, 4, 6 (> 1.7),
/// each run `t_end` s; eq. (5.32) fitted: with β, α1 in [0.5, 0.75] and α2 in [0.8, 1.1]
/// (Balmforth & Kerswell 2005: α1 ≈ 0.6, α2 = 0.9 ± 0.1; thesis Table 5.4); without β reported.
/// The deposits are taken at `t_end`, not at rest (the regularised law creeps, see
/// [`crate::validation::run_incline_creep`]). Glass (Table 5.3, Δx = 0.5 cm) is not run.
pub fn scaling_checks(t_end: f64) -> Vec<CheckLine> {
    let l0 = 0.09;
    let mut out = Vec::new();
    for dilation in [true, false] {
        let (mut av, mut hr, mut lr, mut wall) = (Vec::new(), Vec::new(), Vec::new(), 0.0);
        for a in [2usize, 3, 4, 6] {
            // Box long enough for (L − L0)/L0 ≈ 2 a^0.72 (Table 5.4, β = 0) plus margin.
            let mut p = column_collapse(9, 8, 9 * a, 3 + 2 * a);
            p.dilation = dilation;
            match run_collapse(p, t_end) {
                Ok(c) => {
                    let h0 = 0.09 * a as f64;
                    tracing::info!(
                        "grit a = {a}, β {dilation}: L {:.4} m, H {:.4} m",
                        c.runout,
                        c.height
                    );
                    av.push(a as f64);
                    hr.push(h0 / c.height);
                    lr.push((c.runout - l0) / l0);
                    wall += c.wall_s;
                }
                Err(e) => tracing::error!("grit a = {a}: {e}"),
            }
        }
        let tag = if dilation { "beta" } else { "nobeta" };
        let (a1, a2) = match (power_law(&av, &hr), power_law(&av, &lr)) {
            (Some(h), Some(l)) if av.len() == 4 => {
                tracing::info!(
                    "grit β {dilation}: λ1 {:.3} α1 {:.3}, λ2 {:.3} α2 {:.3}",
                    h.0,
                    h.1,
                    l.0,
                    l.1
                );
                (h.1, l.1)
            }
            _ => (f64::NAN, f64::NAN),
        };
        if dilation {
            out.push(CheckLine::new(
                &format!("sph_collapse_grit_{tag}_alpha1"),
                a1,
                0.625,
                0.125,
                ErrorKind::Absolute,
                wall,
            ));
            out.push(CheckLine::new(
                &format!("sph_collapse_grit_{tag}_alpha2"),
                a2,
                0.95,
                0.15,
                ErrorKind::Absolute,
                wall,
            ));
        } else {
            tracing::info!("sph_collapse_grit_{tag}: α1 {a1:.3}, α2 {a2:.3} (reported)");
        }
    }
    out
}

/// Table 5.6 (ch. 5.4.4): glass beads, a column 20 cm (x) × 14 cm (z) × 10 cm (y) behind a gate
/// at x = 20 cm on a plane inclined at `theta_deg` (gravity tilted from t = 0), settled for
/// [`INCLINE_SETTLE`] s, then the gate is lifted at 2 m/s; periodic across (y) or between
/// sidewalls; β on or off; with the [`crate::validation::elastic_model`] so it comes to rest.
/// Floor 1.2 m long.
pub fn incline_params(theta_deg: f64, sidewalls: bool, beta: bool) -> SphGranularParams {
    let mut p = SphGranularParams::new(0.01, [1.2, 0.1, 0.3], [0.2, 0.1, 0.14]);
    p.periodic = [false, !sidewalls, false];
    p.walls = Some(if sidewalls {
        vec![
            "x_lo".into(),
            "x_hi".into(),
            "y_lo".into(),
            "y_hi".into(),
            "z_lo".into(),
        ]
    } else {
        vec!["x_lo".into(), "x_hi".into(), "z_lo".into()]
    });
    p.rho0 = 1550.0;
    p.mu_l = 0.435;
    p.basal_friction = Some(0.435);
    p.dilation = beta;
    let th = theta_deg.to_radians();
    p.gravity = [9.81 * th.sin(), 0.0, -9.81 * th.cos()];
    p.gates = vec![crate::params::Gate {
        face: "x_hi".into(),
        position: 0.2,
        remove_time: None,
        velocity: Some([0.0, 0.0, 2.0]),
        start: INCLINE_SETTLE,
    }];
    crate::validation::elastic_model(&mut p);
    p
}

/// Settling time before the gate is lifted in [`incline_params`] (s).
pub const INCLINE_SETTLE: f64 = 0.5;

/// Outcome of [`run_incline`]: surface profiles `h(x)` (2 cm bins, top of the highest particle
/// in each) at the requested times after the lift, the runout (largest x plus Δx/2) at the end.
#[derive(Clone, Debug)]
pub struct InclineCollapse {
    pub profiles: Vec<(f64, Vec<(f64, f64)>)>,
    pub runout: f64,
    pub t_end: f64,
    pub ke_density: f64,
    pub wall_s: f64,
}

/// Runs [`incline_params`] until rest (after the last of `times`) or `t_max` after the lift.
pub fn run_incline(
    theta_deg: f64,
    sidewalls: bool,
    beta: bool,
    times: &[f64],
    t_max: f64,
) -> Result<InclineCollapse, String> {
    let t0 = Instant::now();
    let p = incline_params(theta_deg, sidewalls, beta);
    let (rest, half) = (p.rest_ke_density, 0.5 * p.dx);
    let mut a = SphGranular::new(p).map_err(|e| e.to_string())?;
    let mut profiles = Vec::new();
    let mut next = 0;
    let windows = ((INCLINE_SETTLE + t_max) / 0.01).round() as usize;
    let mut t_end = t_max;
    for w in 1..=windows {
        let t = 0.01 * w as f64;
        a.run_to(Time::from_secs(t)).map_err(|e| e.to_string())?;
        let after = t - INCLINE_SETTLE;
        if next < times.len() && after >= times[next] - 1e-9 {
            let n = a.n_interior();
            let prof =
                crate::diagnostics::surface_profile(&a.positions()[..n], 0, 2, 0.0, 1.2, 60, half);
            profiles.push((times[next], prof));
            next += 1;
        }
        if next == times.len() && after > 0.1 && a.ke_density() < rest {
            t_end = after;
            break;
        }
    }
    Ok(InclineCollapse {
        profiles,
        runout: a.max_coordinate(0, 1.0) + half,
        t_end,
        ke_density: a.ke_density(),
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn power_law_fit_recovers_an_exact_law() {
        let a = [2.0, 3.0, 4.0, 6.0];
        let y: Vec<f64> = a.iter().map(|x: &f64| 1.3 * x.powf(0.6)).collect();
        let (l, al) = super::power_law(&a, &y).unwrap();
        assert!(
            (l - 1.3).abs() < 1e-12 && (al - 0.6).abs() < 1e-12,
            "{l} {al}"
        );
    }
}

#[cfg(test)]
mod slow {
    #[test]
    #[ignore = "check 5 (stiffness), three collapse runs of 1 s (2,600 particles); did not finish in 48 min of wall time on this loaded machine (load 16-19 on 2 cores), no result yet"]
    fn stiffness_does_not_change_the_deposit() {
        let lines = super::stiffness_checks(1.0);
        for c in &lines {
            eprintln!("{c}");
        }
        assert!(lines.iter().all(|c| c.pass));
    }

    #[test]
    #[ignore = "check 4 (scaling), eight collapse runs of 1.5 s, aspect ratios up to 6; not run in the session that wrote it (estimated an hour or more here)"]
    fn collapse_scaling_matches_balmforth_kerswell() {
        let lines = super::scaling_checks(1.5);
        for c in &lines {
            eprintln!("{c}");
        }
        assert!(lines.iter().all(|c| c.pass));
    }

    #[test]
    #[ignore = "check 7, one case (SPH_THETA, SPH_SIDEWALLS=1, SPH_BETA=0): profiles at 0.1, 0.2, 0.4 s after the lift and the runout at rest"]
    fn explore_incline() {
        let theta: f64 = std::env::var("SPH_THETA")
            .ok()
            .and_then(|t| t.parse().ok())
            .unwrap_or(10.0);
        let side = std::env::var("SPH_SIDEWALLS").is_ok_and(|s| s == "1");
        let beta = std::env::var("SPH_BETA").map_or(true, |b| b != "0");
        let r = super::run_incline(theta, side, beta, &[0.1, 0.2, 0.4], 2.5).expect("run");
        for (t, prof) in &r.profiles {
            let row: Vec<String> = prof.iter().map(|(x, h)| format!("{x:.2}:{h:.3}")).collect();
            eprintln!(
                "theta {theta} side {side} beta {beta} t {t}: {}",
                row.join(" ")
            );
        }
        eprintln!(
            "theta {theta} side {side} beta {beta}: runout {:.4} m at t = {:.2} s after the lift, KE density {:.2e}, {:.0} s wall",
            r.runout, r.t_end, r.ke_density, r.wall_s
        );
    }

    #[test]
    #[ignore = "diagnostic"]
    fn explore_collapse() {
        let kappa: f64 = std::env::var("SPH_KAPPA")
            .ok()
            .and_then(|t| t.parse().ok())
            .unwrap_or(1e5);
        let t: f64 = std::env::var("SPH_T")
            .ok()
            .and_then(|t| t.parse().ok())
            .unwrap_or(1.0);
        let mut p = crate::bench::column_collapse(9, 8, 18, 6);
        p.kappa = kappa;
        for k in 1..=((t / 0.25).round() as usize) {
            let c = super::run_collapse(p.clone(), 0.25 * k as f64);
            eprintln!("kappa {kappa:e} t {} {c:?}", 0.25 * k as f64);
        }
    }
}
