//! Bad numeric parameters on every embedded scene: each documented numeric parameter of each
//! actor and coupler kind (present in the scene's YAML or not), and `schedule.end_time`,
//! `schedule.max_window` and `output.interval`, set to −1, 0, NaN, ∞ and 1e30 in turn, and the
//! scene built. The brief's standard for bad input: one clear message naming the field, never a
//! panic, never a silent NaN. Checked here: a build never panics; NaN and ∞ are always refused;
//! every refusal names the field. (A build that accepts a negative, zero or huge value is not an
//! error by itself: zero is a valid setting of many options.) The fast build-time part of
//! `scripts/fuzz_scenes.py`, which also runs the scenes.

use grainflow::registry;
use grainflow::scenarios::SCENES;
use grainflow_runtime::config::scene::Scene;
use grainflow_runtime::registry::Registry;
use grainflow_runtime::scheduler::Simulation;
use std::path::Path;

/// Scenes whose build alone is slow (packing generation) and that add no parameter kind the
/// others lack, skipped to keep the test short.
const SLOW: &[&str] = &["rocket_plume", "dem_simple_shear_3d"];

/// Negative, zero, non-finite and huge.
const VALUES: [&str; 5] = ["-1", "0", ".nan", ".inf", "1e30"];

fn try_build(reg: &Registry, text: &str, name: &str, set: &str) -> Result<(), String> {
    let scene = Scene::from_yaml(text, &format!("scenarios/{name}.yaml"), &[set.to_string()])
        .map_err(|e| e.to_string())?;
    Simulation::build(scene, reg, Path::new("."))
        .map(|_| ())
        .map_err(|e| e.to_string())
}

#[test]
fn bad_numbers_are_refused_by_name_and_never_panic() {
    let reg = registry();
    let mut problems = Vec::new();
    let mut tried = 0usize;
    for (name, text) in SCENES {
        if SLOW.contains(name) {
            continue;
        }
        let scene = Scene::from_yaml(text, name, &[]).unwrap();
        let mut sets: Vec<(String, &str)> = Vec::new();
        for key in [
            "schedule.end_time",
            "schedule.max_window",
            "output.interval",
        ] {
            for value in VALUES {
                sets.push((format!("{key}={value}"), key.rsplit('.').next().unwrap()));
            }
        }
        let parts = scene
            .actors
            .iter()
            .map(|c| (c, reg.actor(&c.kind).map(|e| e.params)))
            .chain(
                scene
                    .couplers
                    .iter()
                    .map(|c| (c, reg.coupler(&c.kind).map(|e| e.params))),
            );
        for (c, docs) in parts {
            for p in docs.unwrap_or(&[]) {
                // numeric scalars only (a unit, a numeric default or none)
                let numeric = !p.unit.is_empty()
                    && (p.default.parse::<f64>().is_ok()
                        || p.default == "required"
                        || p.default == "none");
                if !numeric {
                    continue;
                }
                // the field's own name (`material.kn` is named as `kn` in a message about the
                // material's choice of parameters)
                let field = p.name.rsplit('.').next().unwrap();
                for value in VALUES {
                    sets.push((format!("{}.params.{}={value}", c.path, p.name), field));
                }
            }
        }
        for (set, field) in sets {
            tried += 1;
            let non_finite = set.ends_with("=.nan") || set.ends_with("=.inf");
            match std::panic::catch_unwind(|| try_build(&reg, text, name, &set)) {
                Err(_) => problems.push(format!("{name}: {set}: PANIC")),
                Ok(Ok(())) if non_finite => {
                    problems.push(format!("{name}: {set}: a non-finite value accepted"))
                }
                Ok(Err(e)) if !e.contains(field) => {
                    problems.push(format!("{name}: {set}: message without the name: {e}"))
                }
                _ => {}
            }
        }
    }
    for p in &problems {
        eprintln!("{p}");
    }
    eprintln!("{tried} builds, {} problems", problems.len());
    assert!(problems.is_empty());
}
