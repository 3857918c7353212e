//! Bad numeric parameters on every embedded scene: each documented numeric parameter of each
//! actor and coupler set to a negative number, zero and NaN in turn. The brief's standard for bad
//! input: one clear message naming the field, never a panic, never a silent NaN. Checked here: a
//! build never panics; a NaN is always refused, naming the parameter; a refused negative or
//! zero names the parameter too. (A build that accepts a negative or zero value is not an error
//! by itself: zero is a valid setting of many options.)

use grainflow::registry;
use grainflow::scenarios::SCENES;
use grainflow_runtime::config::scene::Scene;
use grainflow_runtime::scheduler::Simulation;
use std::path::Path;

/// Scenes whose build alone is slow (packing generation) and that add no parameter kind the
/// others lack, skipped to keep the test short.
const SLOW: &[&str] = &["rocket_plume", "dem_simple_shear_3d"];

/// Negative, zero, non-finite and huge.
const VALUES: [&str; 5] = ["-1", "0", ".nan", ".inf", "1e30"];

fn try_build(text: &str, name: &str, set: &str) -> Result<(), String> {
    let scene = Scene::from_yaml(text, &format!("scenarios/{name}.yaml"), &[set.to_string()])
        .map_err(|e| e.to_string())?;
    Simulation::build(scene, &registry(), Path::new("."))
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
                for value in VALUES {
                    // the field's own name (`material.kn` is named as `kn` in a message about
                    // the material's choice of parameters)
                    let field = p.name.rsplit('.').next().unwrap();
                    sets.push((format!("{}.params.{}={value}", c.path, p.name), field));
                }
            }
        }
        for (set, field) in sets {
            tried += 1;
            let non_finite = set.ends_with("=.nan") || set.ends_with("=.inf");
            match std::panic::catch_unwind(|| try_build(text, name, &set)) {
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
