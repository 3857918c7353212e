//! The `gem` actor on a known-answer frame: built from YAML params through its registry entry,
//! fed runtime fields, publishing forces that match the truth.

use grainflow_gem::*;
use grainflow_runtime::{
    BuildCtx, ContactSet, Field, FieldData, Inputs, Node, ParticleSet, Time, Window,
};
use std::sync::Arc;

/// Builds a `gem` actor from its YAML parameters, as a scene's `actors[0].params`.
fn build(yaml: &str) -> Result<Box<dyn grainflow_runtime::Actor>, grainflow_runtime::ConfigError> {
    let params = Node::parse(yaml, "test.yaml").unwrap();
    let ctx = BuildCtx {
        name: "gem",
        params: &params,
        path: "actors[0].params".into(),
        seed: 0,
        base_dir: ".".into(),
    };
    (actor_entry().build)(&ctx)
}

fn inputs_of(case: &scenes::Case) -> Inputs {
    let m = &case.measurement;
    let dim = if m.dim == Dim::Two { 2 } else { 3 };
    let mut inp = Inputs::default();
    let contacts = ContactSet {
        dim,
        a: m.contacts.iter().map(|c| c.a).collect(),
        b: m.contacts.iter().map(|c| c.b).collect(),
        points: m.contacts.iter().map(|c| c.point).collect(),
        normals: m.contacts.iter().map(|c| c.normal).collect(),
        tangents: m.contacts.iter().map(|c| c.tangent).collect(),
        forces: vec![[0.0; 3]; m.contacts.len()],
    };
    let particles = ParticleSet {
        dim,
        ids: m.particles.iter().map(|p| p.id).collect(),
        positions: m.particles.iter().map(|p| p.centre).collect(),
        radii: vec![0.0; m.particles.len()],
        velocities: vec![[0.0; 3]; m.particles.len()],
    };
    let put = |inp: &mut Inputs, port: &str, unit: &str, d: FieldData| {
        inp.set(port, Arc::new(Field::new(unit, d)))
    };
    put(&mut inp, "contacts", "m", FieldData::Contacts(contacts));
    put(&mut inp, "particles", "m", FieldData::Particles(particles));
    put(
        &mut inp,
        "volume",
        "m^3",
        FieldData::ScalarOnParticles(m.particles.iter().map(|p| p.volume).collect()),
    );
    put(
        &mut inp,
        "stress",
        "Pa",
        FieldData::TensorOnParticles(m.particles.iter().map(|p| p.stress).collect()),
    );
    put(
        &mut inp,
        "mass",
        "kg",
        FieldData::ScalarOnParticles(m.particles.iter().map(|p| p.mass).collect()),
    );
    put(
        &mut inp,
        "acceleration",
        "m/s^2",
        FieldData::VectorOnParticles(m.particles.iter().map(|p| p.acceleration).collect()),
    );
    inp
}

/// Static GEM through the actor on the disordered 2D packing: the published forces (global
/// frame) match the truth to eq. 2.15 error ≤ 1e-6; a snapshot restores them exactly.
#[test]
fn actor_infers_a_frame() {
    let case = scenes::disordered_static(Dim::Two, [6, 5, 1], 2e-3, 0.3, 100.0, 4, &[]).unwrap();
    let yaml = format!(
        "formulation: static\nmu_particle: {mu}\nmu_wall: {mu}\nsolver:\n  tol_feas: 1.0e-9\n  max_iter: 100\n",
        mu = match case.friction {
            Friction::Coulomb { particle, .. } => particle,
            Friction::NormalOnly => 0.0,
        }
    );
    let mut actor = build(&yaml).map_err(|e| e.msg).unwrap();
    let inputs = inputs_of(&case);
    let w = Window {
        start: Time::from_secs(0.0),
        end: Time::from_secs(1e-3),
        inputs: &inputs,
    };
    actor.advance(&w).unwrap();
    assert_eq!(
        actor.publish("status", w.end).unwrap().as_scalar(),
        Some(0.0)
    );
    let FieldData::Contacts(out) = actor.publish("forces", w.end).unwrap().data else {
        panic!("forces is a contact set");
    };
    let m = &case.measurement;
    let v = m.validate().unwrap();
    let truth: Vec<f64> = (0..m.contacts.len())
        .flat_map(|c| v.global_force(&case.truth, c))
        .collect();
    let got: Vec<f64> = out.forces.iter().flatten().copied().collect();
    let e = relative_error(&got, &truth);
    println!("actor eq2.15 error {e:.3e}");
    assert!(e <= 1e-6);
    let snap = actor.snapshot().unwrap();
    let mut other = GemActor::new(GemParams::default());
    grainflow_runtime::Actor::restore(&mut other, &snap).unwrap();
    let FieldData::Contacts(again) = grainflow_runtime::Actor::publish(&mut other, "forces", w.end)
        .unwrap()
        .data
    else {
        panic!("forces is a contact set");
    };
    assert_eq!(again.forces, out.forces);
}

#[test]
fn actor_rejects_bad_params() {
    let err = build("mu_particle: -1\n")
        .err()
        .expect("negative μ is rejected");
    assert!(err.path.ends_with("mu_particle"), "{}", err.path);
    assert!(
        build("formulaton: static\n").is_err(),
        "unknown field is rejected"
    );
}

/// The derived outputs on a noiseless known-answer frame with a known top-wall force:
/// residuals of each block at round-off (stress ≤ 1e-6 ‖b_s‖, momentum ≤ 1e-6 of the force
/// scale, `B f ≥ −1e-8 max|f|`, eq. 2.17 mismatch ≤ 1e-6 of the wall force); the eq. 2.1 macro
/// stress with walls included equals `Σ_p Ω_p σ̄_p / Ω` (the sum of eq. 2.7, an identity) to
/// 1e-6; the ch. 6.2.1 statistics equal those of the true forces to 1e-6.
#[test]
fn actor_publishes_residuals_macro_stress_and_statistics() {
    let top = [(3u32, [false, true, false])];
    let case = scenes::disordered_static(Dim::Two, [8, 6, 1], 2e-3, 0.3, 100.0, 2, &top).unwrap();
    let mu = match case.friction {
        Friction::Coulomb { particle, .. } => particle,
        Friction::NormalOnly => 0.0,
    };
    let omega = 1.5e-4;
    let yaml = format!(
        "formulation: static\nmu_particle: {mu}\nmu_wall: {mu}\nknown_walls: [3]\nmacro_volume: {omega}\nmacro_include_walls: true\n"
    );
    let mut actor = build(&yaml).map_err(|e| e.msg).unwrap();
    let mut inputs = inputs_of(&case);
    let bf = &case.measurement.boundary_forces[0];
    inputs.set(
        "boundary_forces",
        Arc::new(Field::new("N", FieldData::Vector(bf.force.to_vec()))),
    );
    let w = Window {
        start: Time::from_secs(0.0),
        end: Time::from_secs(1e-3),
        inputs: &inputs,
    };
    actor.advance(&w).unwrap();
    let scalar = |a: &mut Box<dyn grainflow_runtime::Actor>, p: &str| {
        a.publish(p, w.end).unwrap().as_scalar().unwrap()
    };
    assert_eq!(scalar(&mut actor, "status"), 0.0);
    let m = &case.measurement;
    let v = m.validate().unwrap();
    let ops = Operators::assemble(&v, BranchOrigin::ParticleCentre, None);
    let bs = ops.bs.iter().map(|x| x * x).sum::<f64>().sqrt();
    let fmax = case.truth.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let (sr, mr) = (
        scalar(&mut actor, "stress_residual"),
        scalar(&mut actor, "momentum_residual"),
    );
    let (cv, bm) = (
        scalar(&mut actor, "constraint_violation"),
        scalar(&mut actor, "boundary_mismatch"),
    );
    println!("residuals: stress {sr:.2e} (|b_s| {bs:.2e}), momentum {mr:.2e}, B {cv:.2e}, eq2.17 {bm:.2e}");
    assert!(sr <= 1e-6 * bs);
    assert!(mr <= 1e-6 * fmax);
    assert!(cv >= -1e-8 * fmax);
    assert!(bm <= 1e-6 * bf.force[1].abs());
    let FieldData::Vector(sig) = actor.publish("macro_stress", w.end).unwrap().data else {
        panic!("macro_stress is a vector");
    };
    let mut expect = [0.0; 9];
    for p in &m.particles {
        for (e, s) in expect.iter_mut().zip(&p.stress) {
            *e += p.volume * s / omega;
        }
    }
    let smax = expect.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    for k in 0..9 {
        assert!(
            (sig[k] - expect[k]).abs() <= 1e-6 * smax,
            "{k}: {} vs {}",
            sig[k],
            expect[k]
        );
    }
    println!("macro stress {:.4e} {:.4e} {:.4e}", sig[0], sig[4], sig[1]);
    let stats = analysis::force_stats(&analysis::magnitudes(&v, &case.truth));
    for (port, want) in [
        ("force_mean", stats.mean),
        ("strong_fraction", stats.strong_fraction),
        ("tail_beta", stats.tail_beta),
    ] {
        let got = scalar(&mut actor, port);
        println!("{port}: {got:.6} (truth {want:.6})");
        assert!((got - want).abs() <= 1e-6 * want.abs(), "{port}");
    }
}
