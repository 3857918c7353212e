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
        let mut p = column_collapse(9, 8, 18);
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

#[cfg(test)]
mod slow {
    #[test]
    #[ignore = "check 5 (stiffness), three collapse runs of 1 s; minutes each"]
    fn stiffness_does_not_change_the_deposit() {
        let lines = super::stiffness_checks(1.0);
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
        let mut p = crate::bench::column_collapse(9, 8, 18);
        p.kappa = kappa;
        for k in 1..=((t / 0.25).round() as usize) {
            let c = super::run_collapse(p.clone(), 0.25 * k as f64);
            eprintln!("kappa {kappa:e} t {} {c:?}", 0.25 * k as f64);
        }
    }
}
