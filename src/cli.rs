//! The `grainflow` command line.

use crate::{plot, registry, run_scene, scenarios, suites};
use grainflow_runtime::scheduler::RunOptions;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

const USAGE: &str = "\
grainflow — coupled granular-media solvers on one runtime

USAGE:
  grainflow run [SCENE] [--out FILE.h5] [--trace FILE.json] [--trace-level LEVEL] [--set PATH=VALUE]...
                [--resume CKPT.h5] [--stop-at SECONDS] [--checkpoint FILE] [--threads N] [--log FILTER] [--quiet]
  grainflow check SCENE [--set PATH=VALUE]...
  grainflow list
  grainflow validate [SUITE...] [--quick] [--json FILE]
  grainflow sweep SCENE --param PATH --values A,B,C [--check NAME] [--set PATH=VALUE]... [--out PREFIX]
  grainflow bench [SUITE...] [--quick] [--threads N]

SCENE is a YAML file or the name of an embedded scene (default: rocket_plume_coarse).
";

/// Paints pictures from a run's output file: `(run file, directory, times) -> written files`.
type Painter = fn(&std::path::Path, &std::path::Path, &[f64]) -> Result<Vec<PathBuf>, String>;

/// The painters a scene's `output.pictures.painter` may name.
fn painter(name: &str) -> Result<Painter, String> {
    match name {
        #[cfg(feature = "sph")]
        "plume" => Ok(suites::gas::plume_pictures),
        other => Err(format!(
            "output.pictures.painter: unknown painter `{other}`; this build knows: {}",
            if cfg!(feature = "sph") {
                "plume (sand and gas side views)"
            } else {
                "none (build with the sph feature for `plume`)"
            }
        )),
    }
}

struct Args {
    pos: Vec<String>,
    sets: Vec<String>,
    flags: Vec<(String, Option<String>)>,
}

const VALUED: &[&str] = &[
    "--out",
    "--trace",
    "--trace-level",
    "--set",
    "--resume",
    "--stop-at",
    "--checkpoint",
    "--threads",
    "--log",
    "--json",
    "--param",
    "--values",
    "--check",
];
const SWITCHES: &[&str] = &["--quick", "--quiet", "--help", "-h"];

fn parse(args: &[String]) -> Result<Args, String> {
    let mut a = Args {
        pos: Vec::new(),
        sets: Vec::new(),
        flags: Vec::new(),
    };
    let mut i = 0;
    while i < args.len() {
        let s = &args[i];
        if let Some((k, v)) = s
            .split_once('=')
            .filter(|(k, _)| k.starts_with("--") && VALUED.contains(k))
        {
            if k == "--set" {
                a.sets.push(v.to_string());
            } else {
                a.flags.push((k.to_string(), Some(v.to_string())));
            }
        } else if VALUED.contains(&s.as_str()) {
            let v = args
                .get(i + 1)
                .ok_or_else(|| format!("{s} needs a value"))?
                .clone();
            if s == "--set" {
                a.sets.push(v);
            } else {
                a.flags.push((s.clone(), Some(v)));
            }
            i += 1;
        } else if SWITCHES.contains(&s.as_str()) {
            a.flags.push((s.clone(), None));
        } else if s.starts_with("--") {
            return Err(format!("unknown option `{s}`\n\n{USAGE}"));
        } else {
            a.pos.push(s.clone());
        }
        i += 1;
    }
    Ok(a)
}

impl Args {
    fn get(&self, k: &str) -> Option<&str> {
        self.flags
            .iter()
            .rev()
            .find(|(f, _)| f == k)
            .and_then(|(_, v)| v.as_deref())
    }
    fn has(&self, k: &str) -> bool {
        self.flags.iter().any(|(f, _)| f == k)
    }
    fn num(&self, k: &str) -> Result<Option<f64>, String> {
        self.get(k)
            .map(|v| {
                v.parse::<f64>()
                    .map_err(|_| format!("{k} expects a number, got `{v}`"))
            })
            .transpose()
    }
}

fn set_threads(a: &Args) -> Result<(), String> {
    if let Some(t) = a.get("--threads") {
        let n: usize = t
            .parse()
            .map_err(|_| format!("--threads expects a positive integer, got `{t}`"))?;
        if n == 0 {
            return Err("--threads must be at least 1".into());
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// Installs a SIGINT handler (tokio's signal support on a small background runtime): the first
/// Ctrl-C asks the scheduler to stop after the current window; a second one exits at once.
fn interrupt_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    let _ =
        std::thread::Builder::new()
            .name("signals".into())
            .spawn(move || {
                let Ok(rt) = tokio::runtime::Builder::new_current_thread()
                    .enable_all()
                    .build()
                else {
                    return;
                };
                rt.block_on(async move {
            loop {
                if tokio::signal::ctrl_c().await.is_err() {
                    return;
                }
                if f.swap(true, Ordering::SeqCst) {
                    eprintln!("\nsecond interrupt: exiting now");
                    std::process::exit(130);
                }
                eprintln!("\ninterrupt: stopping after the current window (Ctrl-C again to abort)");
            }
        });
            });
    flag
}

/// Entry point; returns the process exit code.
pub fn main() -> i32 {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match real_main(&args) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            2
        }
    }
}

fn real_main(argv: &[String]) -> Result<i32, String> {
    let Some(cmd) = argv.first() else {
        print!("{USAGE}");
        return Ok(2);
    };
    let a = parse(&argv[1..])?;
    if a.has("--help") || a.has("-h") || cmd == "help" || cmd == "--help" || cmd == "-h" {
        print!("{USAGE}");
        return Ok(0);
    }
    match cmd.as_str() {
        "run" => cmd_run(&a),
        "check" => cmd_check(&a),
        "list" => cmd_list(),
        "validate" => cmd_validate(&a),
        "sweep" => cmd_sweep(&a),
        "bench" => cmd_bench(&a),
        other => Err(format!("unknown command `{other}`\n\n{USAGE}")),
    }
}

fn cmd_run(a: &Args) -> Result<i32, String> {
    let _guard = grainflow_runtime::trace::init(
        a.get("--log").unwrap_or("info"),
        a.get("--trace").map(std::path::Path::new),
        a.get("--trace-level").unwrap_or("info"),
    );
    set_threads(a)?;
    let resume = a.get("--resume").map(PathBuf::from);
    let (scene, base) = match &resume {
        Some(ck) => {
            let c = grainflow_runtime::output::Checkpoint::read(ck).map_err(|e| e.to_string())?;
            let scene = grainflow_runtime::config::scene::Scene::from_yaml(
                &c.scene_text,
                &c.scene_source,
                &c.overrides,
            )
            .map_err(|e| e.to_string())?;
            let base = PathBuf::from(&c.scene_source)
                .parent()
                .map(|p| p.to_path_buf())
                .unwrap_or_default();
            (scene, base)
        }
        None => scenarios::load(a.pos.first().map(|s| s.as_str()), &a.sets)?,
    };
    let out = match (a.get("--out"), &resume) {
        (Some(o), _) => PathBuf::from(o),
        (None, Some(ck)) => grainflow_runtime::output::Checkpoint::read(ck)
            .ok()
            .and_then(|c| c.output.map(PathBuf::from))
            .unwrap_or_else(|| PathBuf::from(format!("{}.h5", scene.name))),
        (None, None) => PathBuf::from(format!("{}.h5", scene.name)),
    };
    let flag = interrupt_flag();
    let opts = RunOptions {
        out: Some(out.clone()),
        resume: resume.clone(),
        checkpoint: a.get("--checkpoint").map(PathBuf::from).or(resume),
        stop_at: a.num("--stop-at")?,
        interrupt: Some(flag.clone()),
        progress: !a.has("--quiet"),
    };
    // Checked before the run, so a bad painter never costs a run.
    let pictures = match &scene.output.pictures {
        Some(p) => Some((
            painter(&p.painter)?,
            p.times
                .iter()
                .copied()
                .filter(|&t| t <= scene.schedule.end_time)
                .collect::<Vec<f64>>(),
        )),
        None => None,
    };
    tracing::info!(scene = %scene.name, out = %out.display(), "running");
    let summary = run_scene(scene, &registry(), &base, &opts).map_err(|e| e.to_string())?;
    println!("{}", summary.table());
    match &pictures {
        Some((paint, times)) if !summary.stopped_early && !times.is_empty() => {
            let dir = PathBuf::from(format!("{}_pictures", out.with_extension("").display()));
            let files = paint(&out, &dir, times)?;
            println!(
                "pictures: {}",
                files
                    .iter()
                    .map(|f| f.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        _ => {}
    }
    if let Some(ck) = &summary.checkpoint {
        println!(
            "checkpoint: {} (continue with `grainflow run --resume {}`)",
            ck.display(),
            ck.display()
        );
    }
    println!(
        "output: {} (+ {})",
        out.display(),
        out.with_extension("xmf").display()
    );
    let mut fail = false;
    for c in &summary.checks {
        println!("{c}");
        fail |= !c.pass;
    }
    if summary.stopped_early && flag.load(Ordering::SeqCst) {
        return Ok(130);
    }
    Ok(if fail { 1 } else { 0 })
}

fn cmd_check(a: &Args) -> Result<i32, String> {
    let Some(path) = a.pos.first() else {
        return Err("check needs a scene file".into());
    };
    let (scene, base) = scenarios::load(Some(path), &a.sets)?;
    let sim = grainflow_runtime::scheduler::Simulation::build(scene, &registry(), &base)
        .map_err(|e| e.to_string())?;
    println!(
        "ok: actors {}; output fields {}",
        sim.actor_names().join(", "),
        sim.output_fields().join(", ")
    );
    Ok(0)
}

fn cmd_list() -> Result<i32, String> {
    let reg = registry();
    let show_ports = |p: &grainflow_runtime::Ports| {
        for x in &p.produces {
            println!(
                "    produces {:<18} {:<26} [{}] {}",
                x.name,
                x.kind.name(),
                x.unit,
                x.doc
            );
        }
        for x in &p.consumes {
            let opt = if x.required { "" } else { " (optional)" };
            println!(
                "    consumes {:<18} {:<26} [{}] {}{opt}",
                x.name,
                x.kind.name(),
                x.unit,
                x.doc
            );
        }
    };
    let show_params = |ps: &[grainflow_runtime::ParamDoc]| {
        for p in ps {
            println!(
                "    param    {:<18} {:<12} default {:<10} {}",
                p.name,
                format!("[{}]", p.unit),
                p.default,
                p.doc
            );
        }
    };
    println!("actors:");
    for e in reg.actors() {
        println!("  {} — {}", e.kind, e.doc);
        show_ports(&(e.ports)());
        show_params(e.params);
    }
    println!("couplers:");
    for e in reg.couplers() {
        println!("  {} — {}", e.kind, e.doc);
        show_ports(&(e.ports)());
        show_params(e.params);
    }
    println!(
        "embedded scenes: {}",
        scenarios::SCENES
            .iter()
            .map(|s| s.0)
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(0)
}

fn cmd_validate(a: &Args) -> Result<i32, String> {
    let _guard = grainflow_runtime::trace::init(a.get("--log").unwrap_or("warn"), None, "info");
    let names: Vec<String> = if a.pos.is_empty() {
        suites::suite_names()
            .iter()
            .map(|s| s.to_string())
            .collect()
    } else {
        a.pos.clone()
    };
    let mut all = Vec::new();
    let mut fail = false;
    for n in &names {
        for c in suites::validate(n, a.has("--quick"))? {
            println!("{c}");
            fail |= !c.pass;
            all.push(c);
        }
    }
    let passed = all.iter().filter(|c| c.pass).count();
    println!("validate: {passed} passed, {} failed", all.len() - passed);
    if let Some(j) = a.get("--json") {
        std::fs::write(
            j,
            serde_json::to_string_pretty(&all).map_err(|e| e.to_string())?,
        )
        .map_err(|e| format!("{j}: {e}"))?;
    }
    Ok(if fail { 1 } else { 0 })
}

fn cmd_bench(a: &Args) -> Result<i32, String> {
    set_threads(a)?;
    let names: Vec<String> = if a.pos.is_empty() {
        vec!["runtime".into()]
    } else {
        a.pos.clone()
    };
    for n in &names {
        for b in suites::bench(n, a.has("--quick"))? {
            println!("{b}");
        }
    }
    Ok(0)
}

fn cmd_sweep(a: &Args) -> Result<i32, String> {
    let _guard = grainflow_runtime::trace::init(a.get("--log").unwrap_or("warn"), None, "info");
    let Some(scene_arg) = a.pos.first() else {
        return Err("sweep needs a scene".into());
    };
    let param = a
        .get("--param")
        .ok_or("sweep needs --param PATH (e.g. schedule.max_window)")?;
    let values: Vec<String> = a
        .get("--values")
        .ok_or("sweep needs --values A,B,C")?
        .split(',')
        .map(|s| s.trim().to_string())
        .collect();
    let prefix = a
        .get("--out")
        .map(|s| s.to_string())
        .unwrap_or_else(|| format!("sweep_{}", param.replace(['.', '[', ']'], "_")));
    let mut rows = Vec::new();
    let mut csv = String::from("value,wall_s,error,windows,substeps");
    let mut names_done = false;
    for v in &values {
        let mut sets = a.sets.clone();
        sets.push(format!("{param}={v}"));
        let (scene, base) = scenarios::load(Some(scene_arg), &sets)?;
        if scene.checks.is_empty() {
            return Err(
                "sweep measures error through the scene's `checks`; this scene has none".into(),
            );
        }
        if !names_done {
            for c in &scene.checks {
                csv.push_str(&format!(",{}", c.name));
            }
            csv.push('\n');
            names_done = true;
        }
        let t0 = Instant::now();
        let s = run_scene(scene, &registry(), &base, &RunOptions::default())
            .map_err(|e| e.to_string())?;
        let wall = t0.elapsed().as_secs_f64();
        let err = match a.get("--check") {
            Some(n) => s
                .checks
                .iter()
                .find(|c| c.name == n)
                .map(|c| c.error)
                .ok_or_else(|| format!("the scene has no check `{n}`"))?,
            None => s.checks.iter().map(|c| c.error).fold(0.0, f64::max),
        };
        let subs: u64 = s.actors.iter().map(|x| x.substeps).sum();
        csv.push_str(&format!("{v},{wall:.6},{err:.6e},{},{subs}", s.windows));
        for c in &s.checks {
            csv.push_str(&format!(",{:.6e}", c.error));
        }
        csv.push('\n');
        println!(
            "sweep {param}={v} wall_s={wall:.4} error={err:.4e} windows={} substeps={subs}",
            s.windows
        );
        rows.push((v.parse::<f64>().unwrap_or(f64::NAN), wall, err));
    }
    for w in rows.windows(2) {
        let order = (w[0].2 / w[1].2).ln() / (w[0].0 / w[1].0).ln();
        println!(
            "observed order between {param}={} and {}: {order:.3}",
            w[0].0, w[1].0
        );
    }
    std::fs::write(format!("{prefix}.csv"), &csv).map_err(|e| e.to_string())?;
    let svg = plot::loglog_svg(
        &format!("{scene_arg}: error against run time over {param}"),
        "wall time (s)",
        a.get("--check").unwrap_or("max check error"),
        &[plot::Series {
            label: param.to_string(),
            points: rows.iter().map(|r| (r.1, r.2)).collect(),
        }],
    );
    std::fs::write(format!("{prefix}.svg"), svg).map_err(|e| e.to_string())?;
    println!("wrote {prefix}.csv and {prefix}.svg");
    Ok(0)
}
