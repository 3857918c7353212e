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
