//! Validation 6 on the full-size cell, run in pieces across sessions: a results file with one
//! row per finished inertial number ([`SweepPlan::full_size`]), the per-point runner that
//! appends to it ([`run_points`]) and the reader that gives the points back ([`read`]).
//!
//! Each point is run on its own from the same start, so that any subset can run in any order
//! and a later session finishes the sweep: the compressed packing (built and compressed once
//! per process, deterministic from the seed), and, for a point below
//! [`PRESHEAR_BELOW_I`], the plan's pre-shear first. Decision: the reduced cell's sweep runs
//! from low to high `I`, each point from the previous state, but a sequential chain cannot be
//! split across sessions without carrying a 10,000-sphere state between them; from I = 0.02 up
//! the transient (`50 I` strain, ≥ 1) re-shears the packing (φ within 0.006 of the compressed
//! one at 0.02 in the reduced cell), and below it the pre-shear at 2e-3 (1 strain) brings the
//! packing near its quasi-static φ (the reduced cell's measurement, [`SweepPlan::reduced_cell`]).
//!
//! Each stage's state is saved as it completes (`target/dem_shear_states/`, [`state_dir`]): the
//! compressed packing, the pre-sheared packing and each point's state after its transient, so a
//! run stopped at any time (a session's end) loses at most the stage it was in, and a later run
//! resumes bit for bit.
//!
//! File format: `#` comment lines, then a header line of column names, then rows of
//! whitespace-separated values; every number is written by Rust's shortest round-trip format,
//! so [`read`] gives back the [`Averages`] that [`run_points`] measured bit for bit. The columns
//! after the averages record how each row was made: wall seconds, threads, commit, the free
//! grains and `H/d̃` after the compression.

use crate::shear::{self, Averages, ShearPoint, SweepPlan};
use std::path::Path;

/// Points below this inertial number start from the pre-sheared packing (module doc).
pub const PRESHEAR_BELOW_I: f64 = 0.02;

type Get = fn(&Averages) -> f64;
type Set = fn(&mut Averages, f64);

/// The serialised fields of [`Averages`]: column name, getter, setter.
const FIELDS: &[(&str, Get, Set)] = &[
    (
        "samples",
        |a| a.samples as f64,
        |a, v| a.samples = v as usize,
    ),
    ("strain", |a| a.strain, |a, v| a.strain = v),
    ("I", |a| a.inertial.0, |a, v| a.inertial.0 = v),
    ("I_std", |a| a.inertial.1, |a, v| a.inertial.1 = v),
    ("Z", |a| a.z.0, |a, v| a.z.0 = v),
    ("Z_std", |a| a.z.1, |a, v| a.z.1 = v),
    ("phi", |a| a.phi.0, |a, v| a.phi.0 = v),
    ("phi_std", |a| a.phi.1, |a, v| a.phi.1 = v),
    ("sigma_yy", |a| a.sigma_yy.0, |a, v| a.sigma_yy.0 = v),
    ("sigma_yy_std", |a| a.sigma_yy.1, |a, v| a.sigma_yy.1 = v),
    ("mu_4.7", |a| a.mu_stress.0, |a, v| a.mu_stress.0 = v),
    ("mu_4.7_std", |a| a.mu_stress.1, |a, v| a.mu_stress.1 = v),
    ("mu_contact", |a| a.mu_contact, |a, v| a.mu_contact = v),
    ("mu_4.6", |a| a.mu_law, |a, v| a.mu_law = v),
    ("mu_energy", |a| a.mu_energy, |a, v| a.mu_energy = v),
    ("mu_n", |a| a.mu_n, |a, v| a.mu_n = v),
    ("mu_s", |a| a.mu_s, |a, v| a.mu_s = v),
    ("mu_k", |a| a.mu_spring, |a, v| a.mu_spring = v),
    ("mu_drift", |a| a.mu_drift, |a, v| a.mu_drift = v),
    ("s_wall", |a| a.wall_sigma_yy, |a, v| a.wall_sigma_yy = v),
    ("mu_wall", |a| a.mu_wall, |a, v| a.mu_wall = v),
    ("s_bot", |a| a.bottom_sigma_yy, |a, v| a.bottom_sigma_yy = v),
    ("mu_se", |a| a.mu_se, |a, v| a.mu_se = v),
    ("phi_se", |a| a.phi_se, |a, v| a.phi_se = v),
    ("ratio_se", |a| a.gap_se, |a, v| a.gap_se = v),
    (
        "Gn/G~",
        |a| a.gamma_n_over_tilde.0,
        |a, v| a.gamma_n_over_tilde.0 = v,
    ),
    (
        "Gn/G~_std",
        |a| a.gamma_n_over_tilde.1,
        |a, v| a.gamma_n_over_tilde.1 = v,
    ),
    (
        "Gs/G~(sl)",
        |a| a.gamma_s_over_tilde.0,
        |a, v| a.gamma_s_over_tilde.0 = v,
    ),
    (
        "Gs/G~(sl)_std",
        |a| a.gamma_s_over_tilde.1,
        |a, v| a.gamma_s_over_tilde.1 = v,
    ),
    (
        "Gs/G~(all)",
        |a| a.gamma_s_all_over_tilde.0,
        |a, v| a.gamma_s_all_over_tilde.0 = v,
    ),
    (
        "Gs/G~(all)_std",
        |a| a.gamma_s_all_over_tilde.1,
        |a, v| a.gamma_s_all_over_tilde.1 = v,
    ),
    (
        "Gs|.|/G~",
        |a| a.gamma_s_abs_over_tilde.0,
        |a, v| a.gamma_s_abs_over_tilde.0 = v,
    ),
    (
        "Gs|.|/G~_std",
        |a| a.gamma_s_abs_over_tilde.1,
        |a, v| a.gamma_s_abs_over_tilde.1 = v,
    ),
    (
        "sliding",
        |a| a.sliding_fraction,
        |a, v| a.sliding_fraction = v,
    ),
    ("half_1", |a| a.halves.0, |a, v| a.halves.0 = v),
    ("half_2", |a| a.halves.1, |a, v| a.halves.1 = v),
    ("half_se", |a| a.half_se, |a, v| a.half_se = v),
];

/// How a row was made (the columns after the averages).
#[derive(Clone, Debug, PartialEq)]
pub struct RowInfo {
    /// Wall seconds of the point alone (the compression and pre-shear are shared).
    pub wall_s: f64,
    pub threads: usize,
    /// `git` commit the binary was built from (`unknown` outside a checkout).
    pub commit: String,
    /// Free grains and `H/d̃` after the compression.
    pub free: usize,
    pub h_over_d: f64,
}

/// One row of the results file.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub point: ShearPoint,
    pub info: RowInfo,
}

/// The header line: `I_target`, the [`FIELDS`], then the [`RowInfo`] columns.
pub fn header() -> String {
    let mut h = vec!["I_target"];
    h.extend(FIELDS.iter().map(|f| f.0));
    h.extend(["wall_s", "threads", "commit", "free", "H/d"]);
    h.join(" ")
}

/// The preamble of a new results file (comment lines) and its header.
pub fn preamble(plan: &SweepPlan) -> String {
    let s = &plan.spec;
    format!(
        "# validation 6 on the full-size simple-shear cell (grainflow_dem::shear_results): {} free spheres, {} d x {} d periodic box, seed {}, restitution {} at sqrt(P/rho), {} samples per point.\n# One row per inertial number, appended as each finishes; read back by `shear_results::read`.\n{}\n",
        s.free,
        s.width,
        s.width,
        s.seed,
        s.restitution,
        plan.samples,
        header()
    )
}

/// Formats one row (numbers in the shortest round-trip form).
pub fn format_row(r: &Row) -> String {
    let a = &r.point.avg;
    let mut v = vec![format!("{:e}", r.point.target)];
    v.extend(FIELDS.iter().map(|f| format!("{:e}", (f.1)(a))));
    v.push(format!("{:e}", r.info.wall_s));
    v.push(r.info.threads.to_string());
    v.push(r.info.commit.clone());
    v.push(r.info.free.to_string());
    v.push(format!("{:e}", r.info.h_over_d));
    v.join(" ")
}

/// Parses a results file's text: the rows in file order. Errors name the line.
pub fn parse(text: &str) -> Result<Vec<Row>, String> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'));
    let Some((hl, h)) = lines.next() else {
        return Ok(Vec::new());
    };
    if h.trim() != header() {
        return Err(format!(
            "line {}: the header does not match this version's columns (expected `{}`)",
            hl + 1,
            header()
        ));
    }
    let mut rows = Vec::new();
    for (k, l) in lines {
        let c: Vec<&str> = l.split_whitespace().collect();
        let n = FIELDS.len();
        if c.len() != n + 6 {
            return Err(format!(
                "line {}: {} columns, expected {}",
                k + 1,
                c.len(),
                n + 6
            ));
        }
        let num = |s: &str| {
            s.parse::<f64>()
                .map_err(|e| format!("line {}: `{s}` is not a number: {e}", k + 1))
        };
        let mut avg = Averages::default();
        for (f, s) in FIELDS.iter().zip(&c[1..=n]) {
            (f.2)(&mut avg, num(s)?);
        }
        let int = |s: &str| {
            s.parse::<usize>()
                .map_err(|e| format!("line {}: `{s}` is not a count: {e}", k + 1))
        };
        let wall_s = num(c[n + 1])?;
        rows.push(Row {
            point: ShearPoint {
                target: num(c[0])?,
                avg,
                wall_s,
            },
            info: RowInfo {
                wall_s,
                threads: int(c[n + 2])?,
                commit: c[n + 3].to_string(),
                free: int(c[n + 4])?,
                h_over_d: num(c[n + 5])?,
            },
        });
    }
    Ok(rows)
}

/// Reads the results file (none yet: no rows).
pub fn read(path: &Path) -> Result<Vec<Row>, String> {
    match std::fs::read_to_string(path) {
        Ok(t) => parse(&t).map_err(|e| format!("{}: {e}", path.display())),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Vec::new()),
        Err(e) => Err(format!("{}: {e}", path.display())),
    }
}

/// Appends a row, writing the preamble first if the file is new.
pub fn append(path: &Path, plan: &SweepPlan, row: &Row) -> Result<(), String> {
    use std::io::Write;
    let new = !path.exists();
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let mut text = if new { preamble(plan) } else { String::new() };
    text += &format_row(row);
    text.push('\n');
    f.write_all(text.as_bytes())
        .map_err(|e| format!("{}: {e}", path.display()))
}

/// The plan's inertial numbers that have no row yet, highest first.
pub fn missing(plan: &SweepPlan, rows: &[Row]) -> Vec<f64> {
    let mut m: Vec<f64> = plan
        .points
        .iter()
        .map(|p| p.0)
        .filter(|&i| !rows.iter().any(|r| same_target(r.point.target, i)))
        .collect();
    m.sort_by(|a, b| b.total_cmp(a));
    m
}

/// Targets are written and parsed exactly; the tolerance only absorbs a hand-edited file.
pub fn same_target(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * b.abs()
}

/// Where [`run_points`] keeps the states it can resume from: `DEM_SHEAR_STATE_DIR`, default
/// `target/dem_shear_states` in the workspace (not tracked; delete it, or set
/// `DEM_SHEAR_FRESH=1`, to start over).
pub fn state_dir() -> std::path::PathBuf {
    std::env::var("DEM_SHEAR_STATE_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|_| {
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/dem_shear_states")
        })
}

/// Version of the saved states' layout and of what they mean; bump it when a change to the
/// solver or the plan makes a saved packing no longer the one this code would produce.
const STATE_VERSION: u32 = 1;

/// The saved states of one plan, keyed by an FNV-1a hash of the plan's cell, pre-shear and
/// [`STATE_VERSION`], so that a state is only ever resumed by the plan that made it.
///
/// Why (issue 3, session 8): the four points below 0.02 and their shared pre-shear cost about
/// 2,100 strain/I units of simulated time, about 3 hours on this machine's two cores, longer than
/// a session; saved states let a session stop anywhere between stages and the next one go on
/// from there. Stages: the compressed packing, the pre-sheared packing, and each point's state
/// after its transient (with the transient's wall seconds, counted into the row's `wall_s`).
/// A resumed point is bit for bit the point run in one go: the state is the solver's complete
/// snapshot (validation 7 checks that resuming from it reproduces a run exactly) and the wall
/// speed, set once per point from the gap, is part of it.
struct StateCache {
    dir: std::path::PathBuf,
    key: String,
    fresh: bool,
}

impl StateCache {
    fn new(plan: &SweepPlan, dir: &Path) -> StateCache {
        let text = format!("{STATE_VERSION} {:?} {:?}", plan.spec, plan.preshear);
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in text.bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
        StateCache {
            dir: dir.to_path_buf(),
            key: format!("{h:016x}"),
            fresh: std::env::var("DEM_SHEAR_FRESH").is_ok_and(|v| v == "1"),
        }
    }

    fn path(&self, stage: &str) -> std::path::PathBuf {
        self.dir.join(format!("{}_{stage}.bin", self.key))
    }

    /// The saved state of `stage` (and the wall seconds stored with it) restored into `dem`, or
    /// `None` if there is none (or it cannot be read: it is then recomputed, with a warning).
    fn load(&self, stage: &str, dem: &mut crate::solver::Dem<3>) -> Option<f64> {
        if self.fresh {
            return None;
        }
        let path = self.path(stage);
        let bytes = std::fs::read(&path).ok()?;
        let restored =
            grainflow_runtime::actor::decode_state::<(crate::solver::DemState, f64)>(&bytes)
                .map_err(|e| e.to_string())
                .and_then(|(s, w)| dem.set_state(s).map(|_| w));
        match restored {
            Ok(w) => {
                eprintln!("resumed `{stage}` from {}", path.display());
                Some(w)
            }
            Err(e) => {
                eprintln!(
                    "warning: {} cannot be resumed ({e}); recomputing `{stage}`",
                    path.display()
                );
                None
            }
        }
    }

    /// Saves `dem` as `stage` (written to a temporary file, then renamed, so that a run stopped
    /// while writing leaves no half state).
    fn save(&self, stage: &str, dem: &crate::solver::Dem<3>, wall_s: f64) -> Result<(), String> {
        let bytes = grainflow_runtime::actor::encode_state(&(dem.state(), wall_s))
            .map_err(|e| e.to_string())?;
        let path = self.path(stage);
        let tmp = path.with_extension("tmp");
        let err = |e: std::io::Error| format!("{}: {e}", path.display());
        std::fs::create_dir_all(&self.dir).map_err(err)?;
        std::fs::write(&tmp, bytes).map_err(err)?;
        std::fs::rename(&tmp, &path).map_err(err)
    }

    fn remove(&self, stage: &str) {
        let _ = std::fs::remove_file(self.path(stage));
    }
}

/// Runs the plan's points `targets` (each must be one of the plan's inertial numbers), each from
/// the shared start (module doc), calling `done` with each row as it lands. `commit` and
/// `threads` are recorded in the rows. Each stage's state is saved as it completes and resumed
/// by a later call ([`StateCache`]); a point's saved transient is removed once its row is done.
pub fn run_points(
    plan: &SweepPlan,
    targets: &[f64],
    commit: &str,
    done: impl FnMut(&Row) -> Result<(), String>,
) -> Result<Vec<Row>, String> {
    run_points_in(plan, targets, commit, &state_dir(), done)
}

/// [`run_points`] with the saved states in `dir`.
pub fn run_points_in(
    plan: &SweepPlan,
    targets: &[f64],
    commit: &str,
    dir: &Path,
    mut done: impl FnMut(&Row) -> Result<(), String>,
) -> Result<Vec<Row>, String> {
    let mut chosen = Vec::new();
    for &t in targets {
        match plan.points.iter().find(|p| same_target(p.0, t)) {
            Some(p) => chosen.push(*p),
            None => {
                return Err(format!(
                    "DEM_SHEAR_POINTS: {t} is not one of the plan's inertial numbers {:?}; give a comma-separated subset of them",
                    plan.points.iter().map(|p| p.0).collect::<Vec<_>>()
                ))
            }
        }
    }
    if chosen.is_empty() {
        return Ok(Vec::new());
    }
    let cache = StateCache::new(plan, dir);
    let t0 = std::time::Instant::now();
    let mut start = shear::build(&plan.spec)?;
    if cache.load("compressed", &mut start).is_none() {
        let steps = shear::compress(&mut start, &plan.spec, 4_000_000)?;
        let secs = t0.elapsed().as_secs_f64();
        let msg = format!(
            "shear cell: {} spheres compressed in {steps} steps, {secs:.0} s ({:.3e} particle-steps/s)",
            start.len(),
            steps as f64 * start.len() as f64 / secs
        );
        tracing::info!("{msg}");
        eprintln!("{msg}");
        cache.save("compressed", &start, secs)?;
    }
    let free = (0..start.len()).filter(|&k| !start.is_driven(k)).count();
    let h_over_d = shear::gap(&start) / plan.spec.d;
    eprintln!("shear cell: {free} free spheres, H/d = {h_over_d:.2}");
    let mut presheared = None;
    let mut rows = Vec::new();
    for (i, transient, window) in chosen {
        let stage = format!("transient_I{i:e}");
        let mut d = start.clone();
        let transient_s = match cache.load(&stage, &mut d) {
            Some(secs) => secs,
            None => {
                if let Some((pi, strain)) = plan.preshear.filter(|_| i < PRESHEAR_BELOW_I) {
                    if presheared.is_none() {
                        let mut p = start.clone();
                        if cache.load("presheared", &mut p).is_none() {
                            let t = std::time::Instant::now();
                            shear::shear_at(&mut p, &plan.spec, pi, strain)?;
                            let secs = t.elapsed().as_secs_f64();
                            eprintln!("pre-shear {strain} strain at I = {pi}: {secs:.0} s");
                            cache.save("presheared", &p, secs)?;
                        }
                        presheared = Some(p);
                    }
                    d = presheared.clone().unwrap();
                }
                let t = std::time::Instant::now();
                shear::shear_at(&mut d, &plan.spec, i, transient)?;
                let secs = t.elapsed().as_secs_f64();
                eprintln!("I = {i}: transient {transient} strain, {secs:.0} s");
                cache.save(&stage, &d, secs)?;
                secs
            }
        };
        let t = std::time::Instant::now();
        let avg = shear::average(&mut d, &plan.spec, window, plan.samples)?;
        let wall_s = transient_s + t.elapsed().as_secs_f64();
        let row = Row {
            point: ShearPoint {
                target: i,
                avg,
                wall_s,
            },
            info: RowInfo {
                wall_s,
                threads: rayon::current_num_threads(),
                commit: commit.to_string(),
                free,
                h_over_d,
            },
        };
        done(&row)?;
        cache.remove(&stage);
        rows.push(row);
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sweep stopped after a point's transient (here: `done` fails before the row is kept) and
    /// started again resumes from the saved states and gives the row of an uninterrupted run in a
    /// fresh directory, bit for bit; the resumed point's transient state is then removed, the
    /// shared compressed and pre-sheared states are kept. The quick cell (300 spheres), a
    /// pre-shear and a point below [`PRESHEAR_BELOW_I`], short strains.
    #[test]
    fn a_stopped_sweep_resumes_bit_for_bit() {
        let plan = SweepPlan {
            spec: shear::ShearSpec::quick(),
            points: vec![(0.01, 0.004, 0.004)],
            samples: 8,
            preshear: Some((0.02, 0.004)),
        };
        let base = std::env::temp_dir().join(format!("gf_dem_states_{}", std::process::id()));
        let (a, b) = (base.join("a"), base.join("b"));
        let _ = std::fs::remove_dir_all(&base);
        let once = run_points_in(&plan, &[0.01], "t", &a, |_| Ok(())).unwrap();
        let stopped = run_points_in(&plan, &[0.01], "t", &b, |_| Err("stopped".into()));
        assert_eq!(stopped.unwrap_err(), "stopped");
        let cache = StateCache::new(&plan, &b);
        for stage in ["compressed", "presheared", "transient_I1e-2"] {
            assert!(cache.path(stage).exists(), "{stage} was not saved");
        }
        let resumed = run_points_in(&plan, &[0.01], "t", &b, |_| Ok(())).unwrap();
        assert_eq!(once[0].point.avg, resumed[0].point.avg);
        assert!(!cache.path("transient_I1e-2").exists());
        assert!(cache.path("presheared").exists());
        std::fs::remove_dir_all(&base).unwrap();
    }

    /// A row written and parsed back is the same row, bit for bit (the file is the sweep's
    /// only record between sessions).
    #[test]
    fn rows_round_trip_exactly() {
        let mut avg = Averages::default();
        for (k, f) in FIELDS.iter().enumerate() {
            // values with full mantissas, and an integer for `samples`
            let v = if k == 0 {
                4000.0
            } else {
                (k as f64 + 0.1).sqrt() * std::f64::consts::PI * 10f64.powi(k as i32 % 7 - 3)
            };
            (f.2)(&mut avg, v);
        }
        let row = Row {
            point: ShearPoint {
                target: 5e-3,
                avg,
                wall_s: 1234.567891,
            },
            info: RowInfo {
                wall_s: 1234.567891,
                threads: 1,
                commit: "abc1234".into(),
                free: 10_000,
                h_over_d: 21.123456789,
            },
        };
        let plan = SweepPlan::full_size();
        let text = preamble(&plan) + &format_row(&row) + "\n";
        let back = parse(&text).unwrap();
        assert_eq!(back, vec![row.clone()]);
        // every field was set (a getter/setter pair that missed its field would not round-trip)
        for f in FIELDS {
            assert_eq!((f.1)(&back[0].point.avg), (f.1)(&row.point.avg), "{}", f.0);
        }
        assert_eq!(missing(&plan, &back).len(), plan.points.len() - 1);
        assert!(!missing(&plan, &back).iter().any(|&i| same_target(i, 5e-3)));
    }

    /// The full-size plan is what validation 6 asks for: at least eight inertial numbers
    /// spanning 1e-3 to 0.5, about 10,000 free spheres, the reduced cell's windows.
    #[test]
    fn full_size_plan_spans_the_inertial_regime() {
        let plan = SweepPlan::full_size();
        let reduced = SweepPlan::reduced_cell();
        let i: Vec<f64> = plan.points.iter().map(|p| p.0).collect();
        assert!(i.len() >= 8);
        assert_eq!(i.iter().copied().fold(f64::INFINITY, f64::min), 1e-3);
        assert_eq!(i.iter().copied().fold(0.0, f64::max), 0.5);
        assert_eq!(plan.spec.free, 10_000);
        assert_eq!(
            (plan.samples, plan.preshear),
            (reduced.samples, reduced.preshear)
        );
        for (a, b) in plan.points.iter().zip(&reduced.points) {
            let transient = if a.0 == 0.02 { 2.0 } else { b.1 };
            assert_eq!(*a, (b.0, transient, b.2));
        }
    }

    /// A bad file gives an error naming the line, not a panic.
    #[test]
    fn bad_rows_name_their_line() {
        let plan = SweepPlan::full_size();
        let e = parse(&(preamble(&plan) + "0.5 1 2\n")).unwrap_err();
        assert!(e.contains("line 4") && e.contains("columns"), "{e}");
        let e = parse("I_target mu\n").unwrap_err();
        assert!(e.contains("line 1") && e.contains("header"), "{e}");
        let e = run_points(&plan, &[0.3], "x", |_| Ok(())).unwrap_err();
        assert!(e.contains("DEM_SHEAR_POINTS") && e.contains("0.3"), "{e}");
    }
}
