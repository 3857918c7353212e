//! The `gem` actor on a known-answer frame: built from YAML params through its registry entry,
//! fed runtime fields, publishing forces that match the truth.

use grainflow_gem::*;
use grainflow_runtime::{
    BuildCtx, ContactSet, Field, FieldData, Inputs, Node, ParticleSet, Time, Window,
};
use std::sync::Arc;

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
    let params = Node::parse(&yaml, "test.yaml").unwrap();
    let ctx = BuildCtx {
        name: "gem",
        params: &params,
        path: "actors[0].params".into(),
        seed: 0,
        base_dir: ".".into(),
    };
    let mut actor = (actor_entry().build)(&ctx).map_err(|e| e.msg).unwrap();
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
    let params = Node::parse("mu_particle: -1\n", "test.yaml").unwrap();
    let ctx = BuildCtx {
        name: "gem",
        params: &params,
        path: "actors[0].params".into(),
        seed: 0,
        base_dir: ".".into(),
    };
    let err = (actor_entry().build)(&ctx)
        .err()
        .expect("negative μ is rejected");
    assert!(err.path.ends_with("mu_particle"), "{}", err.path);
    let params = Node::parse("formulaton: static\n", "test.yaml").unwrap();
    let ctx = BuildCtx {
        params: &params,
        ..ctx
    };
    assert!(
        (actor_entry().build)(&ctx).is_err(),
        "unknown field is rejected"
    );
}
