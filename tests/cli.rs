//! The `grainflow` binary as a user meets it: bad input, kill -9, Ctrl-C and resume, traces.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_grainflow"))
}

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grainflow-cli-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn check(yaml: &str) -> (Output, String) {
    let d = scratch(&format!("bad{}", yaml.len()));
    let p = d.join("bad.yaml");
    std::fs::write(&p, yaml).unwrap();
    let o = bin().arg("check").arg(&p).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    let _ = std::fs::remove_dir_all(&d);
    (o, err)
}

/// `grainflow check SCENE --set SET`: the exit code and stderr.
fn check_set(scene: &str, set: &str) -> (Option<i32>, String) {
    let o = bin().args(["check", scene, "--set", set]).output().unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

const GOOD: &str = "schedule:\n  end_time: 1.0\nactors:\n  - name: a\n    kind: oscillator\n    params:\n      mass: 1.0\n      stiffness: 4.0\n";

fn assert_bad(yaml: &str, line: u32, needle: &str) {
    let (o, err) = check(yaml);
    assert_eq!(
        o.status.code(),
        Some(2),
        "exit code for:\n{yaml}\nstderr: {err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.contains(needle), "expected `{needle}` in: {err}");
    assert!(
        err.contains(&format!("bad.yaml:{line}:")),
        "expected line {line} in: {err}"
    );
    assert_eq!(err.lines().count(), 1, "one clear message: {err}");
}

#[test]
fn good_scene_checks() {
    let (o, err) = check(GOOD);
    assert!(o.status.success(), "{err}");
}

#[test]
fn unknown_key() {
    assert_bad(
        &GOOD.replace("actors:", "actorz: []\nactors:"),
        3,
        "unknown key `actorz`, expected one of",
    );
}

#[test]
fn negative_mass() {
    assert_bad(
        &GOOD.replace("mass: 1.0", "mass: -1.0"),
        7,
        "`actors[0].params.mass`: must be a positive number of kg; got -1",
    );
}

#[test]
fn missing_actor() {
    assert_bad(
        &format!("{GOOD}    inputs: {{ force: ghost.force }}\n"),
        9,
        "no actor or coupler named `ghost`",
    );
    assert_bad(
        "schedule:\n  end_time: 1.0\nactors: []\n",
        3,
        "a scene needs at least one actor",
    );
}

#[test]
fn zero_end_time() {
    assert_bad(
        &GOOD.replace("end_time: 1.0", "end_time: 0"),
        2,
        "`schedule.end_time`: must be a positive number of seconds",
    );
}

#[test]
fn wrong_type() {
    assert_bad(
        &GOOD.replace("stiffness: 4.0", "stiffness: [4.0]"),
        8,
        "expected a number, found a list",
    );
    assert_bad(
        &GOOD.replace("end_time: 1.0", "end_time: soon"),
        2,
        "expected a number, found a string",
    );
}

#[test]
fn yaml_syntax_error() {
    // The parser notices the unclosed list on the next line.
    assert_bad(&GOOD.replace("mass: 1.0", "mass: [1.0"), 8, "bad.yaml");
}

/// A shear cell too wide for its spheres is refused by name at once (session 28: `width=1e30`
/// passed the parameter check and the build then tried to lay ⌊width⌋² wall spheres).
#[cfg(feature = "dem")]
#[test]
fn a_shear_cell_too_wide_for_its_spheres_is_refused() {
    let (code, err) = check_set("dem_simple_shear_3d", "actors[0].params.width=1e30");
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("actors[0].params.width") && err.contains("free >= 3 width^2"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "one clear message: {err}");
}

/// Settings that pass the positivity checks but that no run gets through — a window, an output
/// interval of 1e-30 s, an oscillator whose stable step is 6e-17 s — stop at once with one
/// message naming the field or the actor (session 28: they ran for ever).
#[test]
fn settings_no_run_gets_through_are_refused_by_name() {
    for (set, needle) in [
        (
            "schedule.max_window=1e-30",
            "`schedule.max_window`: 1e-30 s over the 2 s of end_time makes about 2.0e30 windows",
        ),
        (
            "output.interval=1e-12",
            "`output.interval`: 1e-12 s over the 2 s of end_time makes about 2.0e12 output frames",
        ),
    ] {
        let (code, err) = check_set("coupled_oscillators", set);
        assert_eq!(code, Some(2), "{set}: {err}");
        assert!(err.contains(needle), "{set}: {err}");
        assert_eq!(err.lines().count(), 1, "one clear message: {err}");
    }
    let d = scratch("tiny_step");
    let o = bin()
        .args([
            "run",
            "coupled_oscillators",
            "--quiet",
            "--log",
            "error",
            "--set",
            "actors[1].params.mass=1e-30",
            "--out",
        ])
        .arg(d.join("t.h5"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && !err.contains("panicked"), "{err}");
    assert!(
        err.contains("actor `soft` failed at t = 0.000000000e0 s: its stable step is 6.283e-17 s")
            && err.contains("3.2e16 sub-steps"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn set_overrides_are_checked_too() {
    let (code, err) = check_set("single_oscillator", "actors[0].params.stiffness=-3");
    assert_eq!(code, Some(2));
    assert!(
        err.contains("--set actors[0].params.stiffness=-3")
            && err.contains("must be a positive number of N/m"),
        "{err}"
    );
}

fn h5_frames(p: &Path) -> (Vec<f64>, Vec<f64>) {
    let f = hdf5::File::open(p).unwrap();
    let t: Vec<f64> = f.dataset("time").unwrap().read_raw().unwrap();
    let x: Vec<f64> = f.dataset("osc/position").unwrap().read_raw().unwrap();
    (t, x)
}

/// kill -9 mid-run leaves every completed frame readable.
#[test]
fn sigkill_leaves_a_readable_file() {
    let d = scratch("kill");
    let out = d.join("killed.h5");
    // ~10 ms of compute per frame, far longer than the run: it is killed mid-way.
    let mut child = bin()
        .args([
            "run",
            "single_oscillator",
            "--quiet",
            "--log",
            "warn",
            "--set",
            "schedule.end_time=1000",
            "--set",
            "output.interval=0.01",
        ])
        .args(["--set", "actors[0].params.step_factor=1e-9", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(3) {
        std::thread::sleep(Duration::from_millis(100));
    }
    child.kill().unwrap(); // SIGKILL
    let status = child.wait().unwrap();
    assert!(!status.success(), "the run was killed, not finished");
    let (t, x) = h5_frames(&out);
    assert!(t.len() >= 3, "frames written before the kill: {}", t.len());
    assert!(
        x.len() >= t.len(),
        "every frame in /time has its field value"
    );
    for (k, tk) in t.iter().enumerate() {
        assert!((tk - 0.01 * k as f64).abs() < 1e-12, "frame {k} at {tk}");
        assert!(x[k].is_finite() && x[k].abs() <= 1.0);
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// Ctrl-C stops after the current window with a checkpoint; resuming matches an uninterrupted run.
#[test]
fn sigint_checkpoint_and_resume_match_an_uninterrupted_run() {
    let d = scratch("int");
    let (full, part) = (d.join("full.h5"), d.join("part.h5"));
    let sets = [
        "--set",
        "schedule.end_time=50",
        "--set",
        "actors[0].params.step_factor=1e-5",
    ];
    let o = bin()
        .args(["run", "coupled_oscillators", "--quiet", "--log", "warn"])
        .args(sets)
        .arg("--out")
        .arg(&full)
        .output()
        .unwrap();
    assert!(
        o.status.code().is_some(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let child = bin()
        .args(["run", "coupled_oscillators", "--quiet", "--log", "warn"])
        .args(sets)
        .arg("--out")
        .arg(&part)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(700));
    let st = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let o = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        o.status.code(),
        Some(130),
        "stopped by the interrupt: {stdout} {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let ck = part.with_extension("ckpt.h5");
    assert!(ck.exists(), "checkpoint written: {stdout}");
    // The interrupted file is closed and readable.
    let f = hdf5::File::open(&part).unwrap();
    let frames = f.dataset("time").unwrap().shape()[0];
    assert!(frames > 1 && frames < 1001, "frames {frames}");
    drop(f);
    let o = bin()
        .args(["run", "--quiet", "--log", "warn", "--resume"])
        .arg(&ck)
        .output()
        .unwrap();
    assert!(
        o.status.code() == Some(1) || o.status.success(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let cmp = grainflow::suites::compare_runs(&full, &part);
    assert!(cmp.is_ok(), "{cmp:?}");
    assert!(cmp.unwrap() >= 8, "datasets compared");
    let _ = std::fs::remove_dir_all(&d);
}

/// `--trace` writes a Chrome trace whose spans show exactly the scene's actors.
#[test]
fn trace_shows_the_actors_of_the_scene() {
    let d = scratch("trace");
    let tr = d.join("t.json");
    let o = bin()
        .args([
            "run",
            "single_oscillator",
            "--quiet",
            "--log",
            "warn",
            "--trace",
        ])
        .arg(&tr)
        .arg("--out")
        .arg(d.join("o.h5"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&tr).unwrap()).unwrap();
    let ev = v.as_array().unwrap();
    let windows = ev
        .iter()
        .filter(|e| e["name"] == "window" && e["ph"] == "B")
        .count();
    let mut actors: Vec<String> = ev
        .iter()
        .filter(|e| e["name"] == "advance")
        .filter_map(|e| e["args"]["actor"].as_str().map(String::from))
        .collect();
    actors.dedup();
    assert_eq!(actors, vec!["osc".to_string()]);
    assert_eq!(
        windows, 20,
        "1 s in windows of 0.05 s: an uncoupled actor sub-cycles up to max_window"
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("osc ") && stdout.contains("share"),
        "summary table: {stdout}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// `sweep` writes error against run time as CSV and SVG, one row per value.
#[test]
fn sweep_writes_csv_and_svg() {
    let d = scratch("sweep");
    let prefix = d.join("s");
    let o = bin()
        .args([
            "sweep",
            "coupled_oscillators",
            "--param",
            "schedule.max_window",
            "--values",
            "0.02,0.01",
            "--set",
            "schedule.window=fixed",
            "--out",
        ])
        .arg(&prefix)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(prefix.with_extension("csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows.len(), 3, "{csv}");
    assert!(rows[0].starts_with("value,wall_s,error"));
    let err = |r: &str| r.split(',').nth(2).unwrap().parse::<f64>().unwrap();
    // Second-order coupling: halving the window divides the error by about four.
    let ratio = err(rows[1]) / err(rows[2]);
    assert!((ratio.log2() - 2.0).abs() < 0.3, "ratio {ratio}");
    let svg = std::fs::read_to_string(prefix.with_extension("svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("<polyline"));
    let _ = std::fs::remove_dir_all(&d);
}

/// An instability that persists through every retry stops the run with one message naming the
/// actor, the time and the reason — and a non-zero exit, not a panic.
#[test]
fn persistent_instability_stops_with_a_diagnostic() {
    let d = scratch("unstable");
    let o = bin()
        .args([
            "run",
            "coupled_oscillators",
            "--quiet",
            "--log",
            "error",
            "--set",
        ])
        .arg("actors[1].params.inject_instability={from: 0.5, to: 0.6, above_window: 1.0e-9}")
        .arg("--out")
        .arg(d.join("u.h5"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        err.contains("actor `soft` is unstable at t = 5.000000000e-1 s after 8 retries"),
        "{err}"
    );
    assert!(err.contains("injected: window of"), "{err}");
    // Frames before the failure are in the file.
    let f = hdf5::File::open(d.join("u.h5")).unwrap();
    assert_eq!(
        f.dataset("time").unwrap().shape()[0],
        11,
        "frames at 0, 0.05, ..., 0.5 s"
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// The same DEM scene on one and on two threads writes bit-identical physics datasets.
#[cfg(feature = "dem")]
#[test]
fn dem_output_is_independent_of_the_thread_count() {
    let d = scratch("threads");
    let run = |threads: &str, out: &Path| {
        let o = bin()
            .args([
                "run",
                "dem_settle_3d",
                "--quiet",
                "--log",
                "warn",
                "--threads",
                threads,
                "--set",
                "schedule.end_time=0.02",
                "--out",
            ])
            .arg(out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let (a, b) = (d.join("t1.h5"), d.join("t2.h5"));
    run("1", &a);
    run("2", &b);
    let n = grainflow::suites::compare_runs(&a, &b).unwrap();
    assert!(n >= 10, "datasets compared: {n}");
    let _ = std::fs::remove_dir_all(&d);
}

/// A negative density in a DEM scene: one located message naming the field.
#[cfg(feature = "dem")]
#[test]
fn negative_density() {
    let (code, err) = check_set("dem_settle_3d", "actors[0].params.material.density=-2500");
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("density") && err.contains("--set actors[0].params.material.density=-2500"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}
