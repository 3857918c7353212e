//! Cylindrical walls: the contact force against the Hertz law, and a settled column of 77
//! spheres in a 1.5 mm cylinder (the GEM oedometer of ch. 6.2.1) whose floor carries its weight.

use grainflow_dem::actor::{build_dim, DemActor};
use grainflow_dem::config::DemParams;
use grainflow_runtime::{BuildCtx, Node};

fn build(text: &str) -> DemActor<3> {
    let node = Node::parse(text, "test.yaml").unwrap();
    let ctx = BuildCtx {
        name: "dem",
        params: &node,
        path: "actors[0].params".into(),
        seed: 5,
        base_dir: ".".into(),
    };
    let p: DemParams = ctx.parse().unwrap();
    build_dim::<3>(&ctx, &p).unwrap()
}

/// A sphere pressed into the cylinder by δ: `F = R* k_n δ^{3/2}` (`R* = sqrt(r)`, the wall taken
/// as a tangent plane), along the inward normal at the contact, to round-off.
#[test]
fn cylinder_contact_force_is_hertz_along_the_inward_normal() {
    let (rc, r, delta): (f64, f64, f64) = (0.75e-3, 0.1e-3, 2e-6);
    let dist = rc - r + delta;
    // direction (3, 4)/5 in the x-y plane from the axis through (0.1, -0.2) mm
    let (cx, cy) = (0.1e-3, -0.2e-3);
    let (x, y) = (cx + 0.6 * dist, cy + 0.8 * dist);
    let text = format!(
        r#"
dimension: 3
model: hertz
material: {{density: 2500, kn: 1.0e9, mu: 0.3}}
particles:
  explicit: {{positions: [[{x}, {y}, 0.0]], radii: [{r}]}}
domain: {{lo: [-1.0e-3, -1.0e-3, -1.0e-3], hi: [1.0e-3, 1.0e-3, 1.0e-3], periodic: [false, false, true]}}
walls:
  - {{axis: z, cylinder: {{centre: [{cx}, {cy}, 0], radius: {rc}}}}}
"#
    );
    let a = build(&text);
    let f = a.dem.walls[0].force;
    let expect = r.sqrt() * 1.0e9 * delta.powf(1.5);
    // the particle pushes the wall outward, along (0.6, 0.8)
    let err = ((f[0] - 0.6 * expect).powi(2) + (f[1] - 0.8 * expect).powi(2) + f[2].powi(2)).sqrt();
    println!("force {f:?}, expected {expect:.6e} along (0.6, 0.8)");
    assert!(err < 1e-12 * expect, "{err}");
}

/// 77 spheres settle under gravity in a 1.5 mm x 1.5 mm frictionless cylinder on a frictional
/// floor: the floor carries the weight within 0.5 % (time-averaged), no sphere leaves the
/// cylinder, and the cylinder's net force is horizontal.
#[test]
fn column_in_a_cylinder_settles_onto_its_floor() {
    let text = r#"
dimension: 3
model: linear
material: {density: 2500, kn: 200.0, damping_ratio: 0.3, mu: 0.5}
particles:
  random: {count: 77, radius_min: 0.12e-3, radius_max: 0.16e-3, lo: [-0.53e-3, 0, -0.53e-3], hi: [0.53e-3, 4.0e-3, 0.53e-3], seed: 3}
domain: {lo: [-0.8e-3, 0, -0.8e-3], hi: [0.8e-3, 5.0e-3, 0.8e-3]}
walls:
  - {axis: y, cylinder: {centre: [0, 0, 0], radius: 0.75e-3}}
  - {axis: y, side: lower, mu: 0.5}
gravity: [0, -9.81, 0]
global_damping: 40.0
"#;
    let mut a = build(text);
    let d = &mut a.dem;
    let weight: f64 = d.m.iter().sum::<f64>() * 9.81;
    let dt = d.stable_step();
    let steps = (0.6 / dt) as usize;
    for _ in 0..steps {
        d.step(dt).unwrap();
    }
    let mut f_floor = 0.0;
    let n_avg = steps / 4;
    for _ in 0..n_avg {
        d.step(dt).unwrap();
        f_floor += d.walls[1].force[1].abs();
    }
    f_floor /= n_avg as f64;
    let outside = (0..d.len())
        .filter(|&i| (d.x[i][0].powi(2) + d.x[i][2].powi(2)).sqrt() + d.r[i] > 0.75e-3 * 1.01)
        .count();
    let fc = d.walls[0].force;
    println!("floor {f_floor:.6e} N vs weight {weight:.6e} N; cylinder force {fc:?}");
    assert_eq!(outside, 0);
    let on_cylinder = (0..d.len())
        .filter(|&i| d.wall_f[i * 2].iter().any(|c| *c != 0.0))
        .count();
    assert!(
        on_cylinder >= 10,
        "{on_cylinder} spheres touch the cylinder"
    );
    assert!(
        (f_floor / weight - 1.0).abs() < 0.005,
        "{}",
        f_floor / weight
    );
    assert!(
        fc[1].abs() < 1e-9 * weight,
        "frictionless cylinder: {}",
        fc[1]
    );
}
