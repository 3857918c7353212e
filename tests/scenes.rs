//! Whole-scene tests of the runtime on the oscillator actors (closed-form references).

use grainflow::{registry, run_scene, scenarios, suites};
use grainflow_oscillator::analytic::two_mass;
use grainflow_runtime::actor::{Actor, ActorError, AdvanceReport, Ports, Window};
use grainflow_runtime::config::scene::Scene;
use grainflow_runtime::scheduler::{RunOptions, Simulation};
use grainflow_runtime::{ActorEntry, Field, Time};
use std::path::Path;

fn opts_out(p: &Path) -> RunOptions {
    RunOptions {
        out: Some(p.to_path_buf()),
        ..Default::default()
    }
}

/// The literal references in the embedded scenes equal the closed forms they cite.
#[test]
fn scene_references_are_the_closed_form() {
    let s = two_mass([1.0, 1.0], [1e4, 1.0], 1.0, [0.0, 1.0], [0.0, 0.0], 2.0);
    let (scene, _) = scenarios::load(Some("coupled_oscillators"), &[]).unwrap();
    let r = |n: &str| scene.checks.iter().find(|c| c.name == n).unwrap().reference;
    assert!((r("soft_position_at_end") - s[1]).abs() < 1e-14);
    assert!((r("stiff_position_at_end") - s[0]).abs() < 1e-17);
    // Damped oscillator: m = 1, k = 4, c = 0.4, x0 = 1.
    let (w, z) = (2.0f64, 0.1f64);
    let wd = w * (1.0 - z * z).sqrt();
    let x = (-z * w).exp() * (wd.cos() + z * w / wd * wd.sin());
    let (scene, _) = scenarios::load(Some("single_oscillator"), &[]).unwrap();
    assert!((scene.checks[0].reference - x).abs() < 1e-15);
}

#[test]
fn embedded_scenes_pass_their_checks() {
    let mut checked = 0;
    for (name, text) in scenarios::SCENES {
        if !text.contains("\nchecks:") {
            continue;
        }
        checked += 1;
        // The default main job (75 ms of the coupled plume, minutes) runs its first 5 ms here:
        // its checks (conservation, pressure under the jet) hold at any end time.
        let short = if name.starts_with("rocket_plume") {
            vec!["schedule.end_time=0.005".to_string()]
        } else {
            Vec::new()
        };
        let s = suites::run_embedded(name, &short, &RunOptions::default()).unwrap();
        assert!(!s.checks.is_empty(), "{name} has checks");
        for c in &s.checks {
            assert!(c.pass, "{name}: {c}");
        }
    }
    assert!(checked >= 2, "scenes with checks: {checked}");
}

/// The coupling converges at second order with the force-rate extrapolation, first without.
#[test]
fn coupling_converges_at_the_expected_order() {
    for (extrap, expected) in [(true, 2.0), (false, 1.0)] {
        let e: Vec<f64> = [0.025, 0.0125, 0.00625]
            .iter()
            .map(|w| suites::coupled_error(*w, extrap).unwrap().0)
            .collect();
        for k in 0..2 {
            let order = (e[k] / e[k + 1]).log2();
            assert!(
                (order - expected).abs() < 0.2,
                "extrapolate={extrap}: order {order} from {e:?}"
            );
        }
    }
}

/// The runtime suite passes in quick mode (sub-cycling, rollback, determinism, resume).
#[test]
fn runtime_suite_passes() {
    for c in suites::validate("runtime", true).unwrap() {
        assert!(c.pass, "{c}");
    }
}

/// A single-actor scene builds that actor only and writes only the fields it asks for.
#[test]
fn single_actor_scene_builds_only_what_it_names() {
    let dir = suites::scratch_dir("single");
    let out = dir.join("single.h5");
    let (scene, base) = scenarios::load(Some("single_oscillator"), &[]).unwrap();
    let sim = Simulation::build(scene, &registry(), &base).unwrap();
    assert_eq!(sim.actor_names(), vec!["osc".to_string()]);
    assert_eq!(sim.output_fields(), vec!["osc.position".to_string()]);
    let s = sim.run(&opts_out(&out)).unwrap();
    assert_eq!(s.actors.len(), 1);
    let f = hdf5::File::open(&out).unwrap();
    let mut top = f.member_names().unwrap();
    top.sort();
    assert_eq!(top, vec!["osc", "step", "time", "timing"]);
    assert_eq!(
        f.group("osc").unwrap().member_names().unwrap(),
        vec!["position"]
    );
    let t: Vec<f64> = f.dataset("time").unwrap().read_raw().unwrap();
    assert_eq!(t.len(), 11, "frames at 0, 0.1, ..., 1.0 s");
    assert!((t[10] - 1.0).abs() < 1e-15);
    let _ = std::fs::remove_dir_all(&dir);
}

/// An analytic stand-in registered under the same kind and ports replaces the solver.
struct ExactOscillator {
    omega: f64,
    x0: f64,
    t: f64,
}

impl Actor for ExactOscillator {
    fn ports(&self) -> Ports {
        let mut reg = grainflow_runtime::Registry::new();
        grainflow_oscillator::register(&mut reg);
        (reg.actor("oscillator").unwrap().ports)()
    }
    fn stable_step(&self) -> f64 {
        f64::INFINITY
    }
    fn advance(&mut self, w: &Window<'_>) -> Result<AdvanceReport, ActorError> {
        self.t = w.end.secs();
        Ok(AdvanceReport { substeps: 1 })
    }
    fn publish(&mut self, port: &str, _now: Time) -> Result<Field, ActorError> {
        let x = self.x0 * (self.omega * self.t).cos();
        let v = -self.x0 * self.omega * (self.omega * self.t).sin();
        Ok(match port {
            "position" => Field::scalar("m", x),
            "velocity" => Field::scalar("m/s", v),
            "energy" => Field::scalar("J", 0.0),
            _ => Field::scalar("1", 0.0),
        })
    }
    fn snapshot(&self) -> Result<Vec<u8>, ActorError> {
        grainflow_runtime::actor::encode_state(&self.t)
    }
    fn restore(&mut self, s: &[u8]) -> Result<(), ActorError> {
        self.t = grainflow_runtime::actor::decode_state(s)?;
        Ok(())
    }
}

#[test]
fn an_actor_can_be_swapped_through_the_registry() {
    #[derive(serde::Deserialize)]
    #[allow(dead_code)]
    struct P {
        mass: f64,
        stiffness: f64,
        #[serde(default)]
        damping: f64,
        #[serde(default)]
        x0: f64,
        #[serde(default)]
        v0: f64,
        #[serde(default)]
        step_factor: f64,
    }
    let mut reg = registry();
    let original_ports = (reg.actor("oscillator").unwrap().ports)();
    reg.register_actor(ActorEntry {
        kind: "oscillator",
        doc: "exact undamped solution (test stand-in)",
        params: &[],
        ports: || Ports::default(),
        build: |ctx| {
            let p: P = ctx.parse()?;
            Ok(Box::new(ExactOscillator {
                omega: (p.stiffness / p.mass).sqrt(),
                x0: p.x0,
                t: 0.0,
            }))
        },
    });
    let (scene, base) = scenarios::load(
        Some("single_oscillator"),
        &["actors[0].params.damping=0".into()],
    )
    .unwrap();
    let s = run_scene(scene, &reg, &base, &RunOptions::default()).unwrap();
    assert_eq!(
        s.actors[0].substeps, s.windows,
        "the stand-in takes one step per window"
    );
    // The scene's check (damped reference) now fails by exactly the damping's effect: the stand-in
    // answered with cos(2 t) at t = 1 s.
    let c = &s.checks[0];
    assert!((c.measured - (2.0f64).cos()).abs() < 1e-15, "{c}");
    assert_eq!(
        ExactOscillator {
            omega: 1.0,
            x0: 0.0,
            t: 0.0
        }
        .ports(),
        original_ports
    );
}

fn build_err(yaml: &str) -> String {
    let scene = match Scene::from_yaml(yaml, "bad.yaml", &[]) {
        Ok(s) => s,
        Err(e) => return e.to_string(),
    };
    match Simulation::build(scene, &registry(), Path::new(".")) {
        Ok(_) => panic!("scene should not build"),
        Err(e) => e.to_string(),
    }
}

const HEAD: &str = "schedule: { end_time: 1.0 }\nactors:\n  - name: a\n    kind: oscillator\n    params: { mass: 1.0, stiffness: 1.0 }\n";

#[test]
fn wiring_errors_name_actor_field_and_line() {
    let e = build_err(&format!("{HEAD}    inputs: {{ force: ghost.force }}\n"));
    assert!(e.starts_with("bad.yaml:6:"), "{e}");
    assert!(e.contains("no actor or coupler named `ghost`"), "{e}");

    let e = build_err(&format!("{HEAD}  - name: b\n    kind: oscillator\n    params: {{ mass: 1.0, stiffness: 1.0 }}\n    inputs: {{ force: a.position }}\n"));
    assert!(
        e.contains("unit mismatch: `force` expects N, but `a.position` is in m"),
        "{e}"
    );
    assert!(e.starts_with("bad.yaml:9:"), "{e}");

    let e = build_err(&format!("{HEAD}    inputs: {{ forse: a.position }}\n"));
    assert!(e.contains("has no input `forse`"), "{e}");

    let e = build_err(&format!("{HEAD}  - name: b\n    kind: oscilator\n"));
    assert!(e.contains("unknown actor kind `oscilator`"), "{e}");
    assert!(e.starts_with("bad.yaml:7:"), "{e}");

    let e = build_err(&format!(
        "{HEAD}couplers:\n  - name: s\n    kind: spring\n    params: {{ stiffness: 1.0 }}\n"
    ));
    assert!(
        e.contains("consumes `a_position`") && e.contains("nothing in the scene produces it"),
        "{e}"
    );

    // Two producers of `force` (a test coupler kind registered here): ambiguous.
    let mut reg = registry();
    reg.register_coupler(grainflow_runtime::CouplerEntry {
        kind: "constant_force",
        doc: "test: a constant force",
        params: &[],
        ports: constant_force_ports,
        build: |_| Ok(Box::new(ConstantForce)),
    });
    let yaml = format!("{HEAD}couplers:\n  - {{ name: f1, kind: constant_force }}\n  - {{ name: f2, kind: constant_force }}\n");
    let scene = Scene::from_yaml(&yaml, "bad.yaml", &[]).unwrap();
    let e = Simulation::build(scene, &reg, Path::new("."))
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("consumes `force` and 2 components produce it (`f1`, `f2`)"),
        "{e}"
    );
    assert!(e.starts_with("bad.yaml:3:5:"), "{e}");

    let e = build_err(&format!("{HEAD}output: {{ fields: [a.pos] }}\n"));
    assert!(e.contains("`a.pos` is not a port"), "{e}");
}

#[test]
fn parameter_errors_are_located() {
    let e = build_err("schedule: { end_time: 1.0 }\nactors:\n  - name: a\n    kind: oscillator\n    params: { mass: -2.0, stiffness: 1.0 }\n");
    assert!(
        e.starts_with(
            "bad.yaml:5:15: `actors[0].params.mass`: must be a positive number of kg; got -2"
        ),
        "{e}"
    );
    let e = build_err("schedule: { end_time: 1.0 }\nactors:\n  - name: a\n    kind: oscillator\n    params: { mass: heavy, stiffness: 1.0 }\n");
    assert!(
        e.contains("5:21") && e.contains("expected a number, found a string"),
        "{e}"
    );
    let e = build_err("schedule: { end_time: 1.0 }\nactors:\n  - name: a\n    kind: oscillator\n    params: { mass: 1, stifness: 1.0 }\n");
    assert!(e.contains("unknown field `stifness`"), "{e}");
}

struct ConstantForce;

fn constant_force_ports() -> Ports {
    Ports {
        produces: vec![grainflow_runtime::PortSpec::new(
            "force",
            grainflow_runtime::FieldKind::Scalar,
            "N",
            "a constant force",
        )],
        consumes: vec![],
    }
}

impl grainflow_runtime::Coupler for ConstantForce {
    fn ports(&self) -> Ports {
        constant_force_ports()
    }
    fn couple(
        &mut self,
        _i: &grainflow_runtime::Inputs,
        _t: Time,
    ) -> Result<Vec<(String, Field)>, ActorError> {
        Ok(vec![("force".into(), Field::scalar("N", 1.0))])
    }
}

/// A ring of particles turning at a constant rate: a particle-producing test actor.
struct Ring {
    n: usize,
    omega: f64,
    t: f64,
}

fn ring_ports() -> Ports {
    use grainflow_runtime::{FieldKind, PortSpec};
    Ports {
        produces: vec![
            PortSpec::new("particles", FieldKind::Particles, "m", "the ring"),
            PortSpec::new(
                "angle",
                FieldKind::ScalarOnParticles,
                "rad",
                "polar angle of each particle",
            ),
        ],
        consumes: vec![],
    }
}

impl Actor for Ring {
    fn ports(&self) -> Ports {
        ring_ports()
    }
    fn stable_step(&self) -> f64 {
        f64::INFINITY
    }
    fn advance(&mut self, w: &Window<'_>) -> Result<AdvanceReport, ActorError> {
        self.t = w.end.secs();
        Ok(AdvanceReport { substeps: 1 })
    }
    fn publish(&mut self, port: &str, _now: Time) -> Result<Field, ActorError> {
        let ang: Vec<f64> = (0..self.n)
            .map(|i| i as f64 * std::f64::consts::TAU / self.n as f64 + self.omega * self.t)
            .collect();
        Ok(match port {
            "particles" => Field::new(
                "m",
                grainflow_runtime::FieldData::Particles(grainflow_runtime::ParticleSet {
                    dim: 2,
                    ids: (0..self.n as u64).collect(),
                    positions: ang.iter().map(|a| [a.cos(), a.sin(), 0.0]).collect(),
                    radii: vec![0.1; self.n],
                    velocities: ang
                        .iter()
                        .map(|a| [-self.omega * a.sin(), self.omega * a.cos(), 0.0])
                        .collect(),
                }),
            ),
            _ => Field::new("rad", grainflow_runtime::FieldData::ScalarOnParticles(ang)),
        })
    }
    fn snapshot(&self) -> Result<Vec<u8>, ActorError> {
        grainflow_runtime::actor::encode_state(&self.t)
    }
    fn restore(&mut self, s: &[u8]) -> Result<(), ActorError> {
        self.t = grainflow_runtime::actor::decode_state(s)?;
        Ok(())
    }
}

/// Particle output: the HDF5 columns hold the right numbers and every XDMF hyperslab points at an
/// existing dataset within its bounds, frame by frame.
#[test]
fn particle_output_and_xdmf_are_consistent() {
    let mut reg = registry();
    reg.register_actor(ActorEntry {
        kind: "ring",
        doc: "test ring",
        params: &[],
        ports: ring_ports,
        build: |_| {
            Ok(Box::new(Ring {
                n: 7,
                omega: 2.0,
                t: 0.0,
            }))
        },
    });
    let dir = suites::scratch_dir("xdmf");
    let out = dir.join("ring.h5");
    let scene = Scene::from_yaml(
        "schedule: { end_time: 0.3, max_window: 0.1 }\noutput: { interval: 0.1 }\nactors:\n  - { name: ring, kind: ring }\n",
        "ring.yaml",
        &[],
    )
    .unwrap();
    run_scene(scene, &reg, Path::new("."), &opts_out(&out)).unwrap();
    let f = hdf5::File::open(&out).unwrap();
    let count: Vec<i64> = f
        .dataset("ring/particles/count")
        .unwrap()
        .read_raw()
        .unwrap();
    let offset: Vec<i64> = f
        .dataset("ring/particles/offset")
        .unwrap()
        .read_raw()
        .unwrap();
    assert_eq!(count, vec![7; 4]);
    assert_eq!(offset, vec![0, 7, 14, 21]);
    let pos = f
        .dataset("ring/particles/position")
        .unwrap()
        .read_raw::<f64>()
        .unwrap();
    // Frame 3 (t = 0.3 s), particle 2: angle 2·τ/7 + 0.6.
    let a = 2.0 * std::f64::consts::TAU / 7.0 + 2.0 * 0.3;
    assert!(
        (pos[(21 + 2) * 3] - a.cos()).abs() < 1e-12
            && (pos[(21 + 2) * 3 + 1] - a.sin()).abs() < 1e-12
    );
    assert!(
        f.dataset("ring/particles/position")
            .unwrap()
            .attr("unit")
            .is_err(),
        "units live on the group"
    );
    assert_eq!(
        grainflow_runtime::output::read_str_attr(&f.group("ring/particles").unwrap(), "unit")
            .unwrap(),
        "m"
    );
    let xmf = std::fs::read_to_string(out.with_extension("xmf")).unwrap();
    assert_eq!(xmf.matches("<Grid Name=\"ring_").count(), 4);
    assert_eq!(xmf.matches("<Attribute Name=\"angle\"").count(), 4);
    // Every HDF reference: the dataset exists and the hyperslab lies inside it.
    let mut checked = 0;
    for block in xmf.split("<DataItem ItemType=\"HyperSlab\"").skip(1) {
        let sel = block
            .split("Format=\"XML\">")
            .nth(1)
            .unwrap()
            .split('<')
            .next()
            .unwrap();
        let nums: Vec<usize> = sel.split_whitespace().map(|x| x.parse().unwrap()).collect();
        let path = block
            .split("ring.h5:/")
            .nth(1)
            .unwrap()
            .split('<')
            .next()
            .unwrap();
        let ds = f.dataset(path).unwrap();
        let rows = ds.shape()[0];
        let k = nums.len() / 3;
        let (start, cnt) = (nums[0], nums[2 * k]);
        assert!(start + cnt <= rows, "{path}: {start}+{cnt} > {rows}");
        assert_eq!(cnt, 7);
        checked += 1;
    }
    assert_eq!(
        checked,
        4 * 4,
        "position, radius, velocity, angle per frame"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `schedule.stop_when` ends a run at the first window where the condition holds. The damped
/// oscillator (m = 1, k = 4, c = 0.4, x0 = 1) has E0 = 2 J; the closed form gives the first time
/// E(t) ≤ 0.02 J, and the run must stop at the first window end (windows of 0.05 s) after it,
/// instead of at 30 s, with its last frame there.
#[test]
fn stop_when_ends_the_run_at_the_condition() {
    let (w, z) = (2.0f64, 0.1f64);
    let wd = w * (1.0 - z * z).sqrt();
    let energy = |t: f64| {
        let e = (-z * w * t).exp();
        let x = e * ((wd * t).cos() + z * w / wd * (wd * t).sin());
        let v = -e * (w * w / wd) * (wd * t).sin();
        0.5 * v * v + 2.0 * x * x
    };
    let crossing = (0..3_000_000)
        .map(|k| k as f64 * 1e-5)
        .find(|t| energy(*t) <= 0.02)
        .unwrap();
    let expected_stop = (crossing / 0.05).ceil() * 0.05;
    let sets = [
        "schedule.end_time=30".to_string(),
        "output.fields=[osc.position, osc.energy]".into(),
        "schedule.stop_when={field: osc.energy, at_most: 0.02}".into(),
        "checks=[]".into(),
    ];
    let dir = suites::scratch_dir("stop");
    let out = dir.join("stop.h5");
    let s = suites::run_embedded("single_oscillator", &sets, &opts_out(&out)).unwrap();
    assert!(!s.stopped_early, "a converged run is a finished run");
    // The integrator's energy error (1e-6 relative) may shift the crossing by at most one window.
    assert!(
        (s.end_time - expected_stop).abs() <= 0.05 + 1e-9,
        "stopped at {}, closed form {expected_stop} (crossing {crossing})",
        s.end_time
    );
    let f = hdf5::File::open(&out).unwrap();
    let t: Vec<f64> = f.dataset("time").unwrap().read_raw().unwrap();
    let e: Vec<f64> = f.dataset("osc/energy").unwrap().read_raw().unwrap();
    assert_eq!(
        *t.last().unwrap(),
        s.end_time,
        "the last frame is at the stop"
    );
    assert!(
        *e.last().unwrap() <= 0.02 && e[e.len() - 2] > 0.02,
        "{:?}",
        &e[e.len() - 2..]
    );
    let _ = std::fs::remove_dir_all(&dir);
    // A stop condition on a port that is not scalar is a located error.
    let e = suites::run_embedded(
        "dem_settle_3d",
        &["schedule.stop_when={field: grains.particles, at_most: 1}".into()],
        &RunOptions::default(),
    )
    .unwrap_err();
    assert!(
        e.contains("schedule.stop_when.field") && e.contains("not a scalar port"),
        "{e}"
    );
}
