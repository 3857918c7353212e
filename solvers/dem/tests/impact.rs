//! The `dem_impact_2d` scene (ch. 3.4), run on the solver step by step: the intruder's free fall
//! against the closed form, the impact speed of the scene design (2.4 m/s), the impulse balance
//! over the impact, and the intruder in the contact records (Newton's third law).

use grainflow_dem::actor::{build_dim, DemActor};
use grainflow_dem::config::DemParams;
use grainflow_runtime::config::scene::Scene;
use grainflow_runtime::{Actor, Body, BuildCtx, Field, FieldData, Time};

const SCENE: &str = include_str!("../../../scenarios/dem_impact_2d.yaml");
const G: f64 = 9.81;

fn bed() -> DemActor<2> {
    let scene = Scene::from_yaml(SCENE, "scenarios/dem_impact_2d.yaml", &[]).unwrap();
    let a = &scene.actors[0];
    let ctx = BuildCtx {
        name: &a.name,
        params: &a.params,
        path: a.path.clone(),
        seed: scene.seed,
        base_dir: ".".into(),
    };
    let p: DemParams = ctx.parse().unwrap();
    build_dim::<2>(&ctx, &p).unwrap()
}

/// One run through the impact, checking as it goes.
#[test]
fn intruder_free_fall_impact_speed_and_impulse_balance() {
    let mut a = bed();
    let d = &mut a.dem;
    let dt = d.stable_step();
    let id = d.intruder.expect("the scene has an intruder");
    assert_eq!(id, 400);
    let i0 = d.index_of(id).unwrap();
    let (y_held, m) = (d.x[i0][1], d.m[i0]);
    // steel disk of 20 cm per unit thickness
    assert!((m - 7850.0 * std::f64::consts::PI * 0.01).abs() < 1e-9 * m);
    // held in place until the release
    loop {
        d.step(dt).unwrap();
        if d.drives[0].released {
            break;
        }
        let i = d.index_of(id).unwrap();
        assert_eq!(d.x[i][1], y_held);
        assert_eq!(d.acceleration(i), [0.0; 2]);
    }
    let t_r = d.time - dt;
    assert!((t_r - 0.9).abs() < dt, "released at {t_r}");
    // placed at the release for a 2.4 m/s impact; one Verlet step from rest fell g dt²/2
    let y0 = d.x[d.index_of(id).unwrap()][1] + 0.5 * G * dt * dt;
    println!("released at t = {t_r:.6} s from y = {y0:.5} m");
    // free fall: velocity Verlet is exact for a constant force, so the closed form holds to
    // round-off until the first contact
    let mut worst_y = 0.0f64;
    let mut worst_v = 0.0f64;
    let v_impact = loop {
        let i = d.index_of(id).unwrap();
        let (f_before, v_before) = (d.contact_force(i), d.v[i][1]);
        d.step(dt).unwrap();
        let i = d.index_of(id).unwrap();
        if d.contact_force(i)[1] != 0.0 {
            assert_eq!(f_before, [0.0; 2]);
            break v_before;
        }
        let t = d.time - t_r;
        worst_y = worst_y.max((d.x[i][1] - (y0 - 0.5 * G * t * t)).abs());
        worst_v = worst_v.max((d.v[i][1] + G * t).abs() / (G * t));
        assert!(d.time < 1.3, "no impact");
    };
    println!(
        "free fall: max |y - closed form| = {worst_y:.3e} m, max rel. velocity error {worst_v:.3e}"
    );
    assert!(worst_y < 1e-9, "{worst_y}");
    assert!(worst_v < 1e-9, "{worst_v}");
    // ch. 3.4.1: impact at about 2.4 m/s (the scene's drop height 0.2936 m = 2.4²/(2g))
    println!("impact speed {:.4} m/s at t = {:.4} s", -v_impact, d.time);
    assert!((-v_impact - 2.4).abs() < 0.01 * 2.4, "{v_impact}");
    // impulse balance over the impact: m Δv = ∫ (F_contact + m g) dt (trapezoid, which velocity
    // Verlet integrates exactly), and Newton's third law against the contact records
    let i = d.index_of(id).unwrap();
    let v_start = d.v[i][1];
    let mut f_prev = d.contact_force(i)[1];
    let mut impulse = 0.0;
    let mut f_peak = 0.0f64;
    let t_start = d.time;
    let mut worst_third = 0.0f64;
    for k in 0..2000 {
        d.step(dt).unwrap();
        let i = d.index_of(id).unwrap();
        let f = d.contact_force(i)[1];
        impulse += 0.5 * dt * (f_prev + f) - m * G * dt;
        f_prev = f;
        f_peak = f_peak.max(f);
        if k % 100 == 0 {
            // sum of the recorded contact forces on the intruder
            let rec = DemActor { dem: d.clone() }.contact_set();
            let mut s = [0.0; 3];
            let mut n = 0;
            for k in 0..rec.a.len() {
                let sign = match (rec.a[k], rec.b[k]) {
                    (_, Body::Particle(p)) if p == id => 1.0,
                    (Body::Particle(p), _) if p == id => -1.0,
                    _ => continue,
                };
                n += 1;
                for (sc, fc) in s.iter_mut().zip(&rec.forces[k]) {
                    *sc += sign * fc;
                }
            }
            let fc = d.contact_force(i);
            let err = ((s[0] - fc[0]).powi(2) + (s[1] - fc[1]).powi(2)).sqrt();
            let scale = (fc[0] * fc[0] + fc[1] * fc[1]).sqrt().max(1.0);
            assert!(n > 0 || scale == 1.0);
            worst_third = worst_third.max(err / scale);
        }
    }
    let i = d.index_of(id).unwrap();
    let dp = m * (d.v[i][1] - v_start);
    println!(
        "impact {:.4}-{:.4} s: m dv = {dp:.6e}, impulse = {impulse:.6e} N s/m, peak force {f_peak:.4e} N/m; records vs force {worst_third:.2e}",
        t_start, d.time
    );
    assert!(f_peak > 2.0 * m * G, "no real impact: peak {f_peak}");
    assert!((dp - impulse).abs() < 1e-9 * dp.abs(), "{dp} {impulse}");
    assert!(worst_third < 1e-12, "{worst_third}");
    // every port publishes finite data; the intruder is identified and carries its own mass
    for p in a.ports().produces {
        let f = a.publish(&p.name, Time::ZERO).unwrap();
        assert_eq!(f.kind(), p.kind, "{}", p.name);
        assert!(!f.data.has_non_finite(), "{}", p.name);
    }
    let Ok(Field {
        data: FieldData::Scalar(pid),
        ..
    }) = a.publish("intruder_id", Time::ZERO)
    else {
        panic!("intruder_id is a scalar")
    };
    assert_eq!(pid, 400.0);
    let Ok(Field {
        data: FieldData::ScalarOnParticles(mass),
        ..
    }) = a.publish("particle_mass", Time::ZERO)
    else {
        panic!("particle_mass is per particle")
    };
    let i = a.dem.index_of(id).unwrap();
    assert_eq!(mass[i], m);
}

/// Bad intruder and material input: one located error naming the field.
#[test]
fn bad_intruder_and_modulus_input_is_a_located_error() {
    let cases: &[(&str, &str, &str)] = &[
        (
            "position: [0.405, 0.79]",
            "position: [0.405, 0.3]",
            "intruder.position",
        ),
        (
            "position: [0.405, 0.79]",
            "position: [0.405]",
            "intruder.position",
        ),
        (
            "impact_speed: 2.4",
            "impact_speed: -1",
            "intruder.impact_speed",
        ),
        (
            "sizes: bidisperse",
            "sizes: trimodal",
            "particles.random.sizes",
        ),
        (
            "youngs_modulus: 12.0e6, poisson_ratio: 0.5,",
            "youngs_modulus: 12.0e6,",
            "material.poisson_ratio",
        ),
        (
            "youngs_modulus: 12.0e6, poisson_ratio: 0.5,",
            "youngs_modulus: 12.0e6, poisson_ratio: 0.7,",
            "material.poisson_ratio",
        ),
        (
            "youngs_modulus: 12.0e6, poisson_ratio: 0.5,",
            "kn: 1.0e6, youngs_modulus: 12.0e6, poisson_ratio: 0.5,",
            "material.youngs_modulus",
        ),
        (
            "mu: 0.6, material: 0 }",
            "mu: 0.6, material: 3 }",
            "walls[0].material",
        ),
        ("dimension: 2", "dimension: 3", "not `linear` in 3D"),
    ];
    for (from, to, field) in cases {
        let text = SCENE.replacen(from, to, 1);
        assert_ne!(text, SCENE, "{from}");
        let scene = Scene::from_yaml(&text, "scenarios/dem_impact_2d.yaml", &[]).unwrap();
        let a = &scene.actors[0];
        let ctx = BuildCtx {
            name: &a.name,
            params: &a.params,
            path: a.path.clone(),
            seed: scene.seed,
            base_dir: ".".into(),
        };
        let e = match ctx.parse::<DemParams>() {
            Err(e) => e,
            Ok(p) => {
                let r = if p.dimension == 2 {
                    build_dim::<2>(&ctx, &p).map(|_| ())
                } else {
                    build_dim::<3>(&ctx, &p).map(|_| ())
                };
                r.err().unwrap_or_else(|| panic!("{to} accepted"))
            }
        };
        let s = e.to_string();
        assert!(s.contains(field), "{to}: {s}");
        assert!(e.loc.is_some_and(|l| l.line > 0), "{to}: not located: {s}");
    }
}
