use super::actor::{SphGas, FLUID};
use super::params::{ArtificialViscosity, EnergyModel, Nozzle, SphGasParams, GAS_CONSTANT};
use grainflow_runtime::{Actor, Field, FieldData, Inputs, Time, Window};
use std::sync::Arc;

/// A gas with ρ = 1 kg/m³ and an isothermal sound speed of 50 m/s (M = 1 kg/mol, T = 300 K).
fn slow_gas(dx: f64, hi: [f64; 3]) -> SphGasParams {
    let mut p = SphGasParams::new(dx, hi);
    p.molar_mass = 1.0;
    p.temperature = 300.0;
    p.pressure = GAS_CONSTANT * 300.0;
    p
}

fn advance(a: &mut SphGas, t0: f64, t1: f64, inputs: &Inputs) -> u64 {
    a.advance(&Window {
        start: Time::from_secs(t0),
        end: Time::from_secs(t1),
        inputs,
    })
    .unwrap()
    .substeps
}

fn max_speed(a: &SphGas) -> f64 {
    a.velocities()
        .iter()
        .zip(a.kinds())
        .filter(|(_, &k)| k == FLUID)
        .map(|(v, _)| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
        .fold(0.0, f64::max)
}

/// A uniform gas at rest, periodic in x and y between fixed walls in z (isothermal and
/// adiabatic): after 200 steps no particle moves faster than 1e-9 of the sound speed and the
/// pressure stays the ambient one to 1e-9.
#[test]
fn uniform_gas_at_rest_stays_at_rest() {
    for energy in [EnergyModel::Isothermal, EnergyModel::Adiabatic] {
        let mut p = slow_gas(0.01, [0.09, 0.09, 0.08]);
        p.periodic = [true, true, false];
        p.energy = energy;
        let mut a = SphGas::new(p).unwrap();
        let dt = a.stable_dt();
        advance(&mut a, 0.0, 200.0 * dt, &Inputs::default());
        let c = 50.0;
        assert!(max_speed(&a) < 1e-9 * c, "{energy:?}: {}", max_speed(&a));
        let pmax = a
            .pressures()
            .iter()
            .zip(a.kinds())
            .filter(|(_, &k)| k == FLUID)
            .map(|(p, _)| (p / (GAS_CONSTANT * 300.0) - 1.0).abs())
            .fold(0.0, f64::max);
        assert!(pmax < 1e-9, "{energy:?}: {pmax}");
    }
}

/// Shear decay: v_x = V sin(2π z/L) in a fully periodic box decays as exp(−ν k² t) (the
/// closed-form solution of the Navier–Stokes equations for this mode), ν = μ/ρ. Measured at
/// Δx = L/20, h = 1.3 Δx: amplitude ratio 0.97 % above the closed form after e^{-0.79}; tol 2 %.
#[test]
fn shear_wave_decays_at_the_viscous_rate() {
    let l = 0.1;
    let mut p = slow_gas(0.005, [l, 0.045, l]);
    p.periodic = [true; 3];
    p.viscosity = 0.01;
    let mut a = SphGas::new(p).unwrap();
    let k = 2.0 * std::f64::consts::PI / l;
    let v0 = 0.1;
    let mode = |a: &SphGas| {
        let (mut num, mut den) = (0.0, 0.0);
        for (i, x) in a.positions().iter().enumerate() {
            if a.kinds()[i] == FLUID {
                let s = (k * x[2]).sin();
                num += a.velocities()[i][0] * s;
                den += s * s;
            }
        }
        num / den
    };
    for (i, x) in a.positions().to_vec().iter().enumerate() {
        a.velocities_mut()[i] = [v0 * (k * x[2]).sin(), 0.0, 0.0];
    }
    let rho = a.ambient_density();
    let t = 0.02;
    advance(&mut a, 0.0, t, &Inputs::default());
    let expected = (-0.01 / rho * k * k * t).exp();
    let ratio = mode(&a) / v0;
    let err = (ratio / expected - 1.0).abs();
    eprintln!("shear decay: ratio {ratio} vs {expected}: error {err}");
    assert!(err < 0.02, "ratio {ratio} vs {expected}: {err}");
}

/// Total momentum of a fully periodic box with random velocities (and artificial viscosity) is
/// conserved to round-off: every pair force is antisymmetric.
#[test]
fn periodic_box_conserves_momentum() {
    let mut p = slow_gas(0.01, [0.09, 0.09, 0.09]);
    p.periodic = [true; 3];
    p.viscosity = 0.01;
    p.artificial_viscosity = Some(ArtificialViscosity {
        alpha: 1.0,
        beta: 2.0,
    });
    let mut a = SphGas::new(p).unwrap();
    let mut seed = 3u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    };
    for v in a.velocities_mut() {
        *v = [5.0 * rnd(), 5.0 * rnd(), 5.0 * rnd()];
    }
    let p0 = a.momentum();
    let scale: f64 = a
        .velocities()
        .iter()
        .zip(a.masses())
        .map(|(v, m)| m * (v[0].abs() + v[1].abs() + v[2].abs()))
        .sum();
    advance(&mut a, 0.0, 1e-3, &Inputs::default());
    let p1 = a.momentum();
    for c in 0..3 {
        assert!(
            (p1[c] - p0[c]).abs() < 1e-13 * scale,
            "component {c}: {} -> {} (scale {scale})",
            p0[c],
            p1[c]
        );
    }
    assert!(max_speed(&a) > 0.5, "the test must move the gas");
}

fn scalar_field(v: Vec<f64>) -> Arc<Field> {
    Arc::new(Field::new("1", FieldData::ScalarOnParticles(v)))
}
fn vector_field(v: Vec<[f64; 3]>) -> Arc<Field> {
    Arc::new(Field::new("1", FieldData::VectorOnParticles(v)))
}

/// DUSTYBOX inside the gas actor with a frozen partner: a uniform periodic gas with slip Δv₀ to
/// its partner (ρ_s = ρ_g) relaxes as Δv₀ exp(−t/t_s) whatever the ratio of t_s to the step
/// (here 100× below and 10× above it); the gas velocity matches the closed form to 1e-10 and the
/// published drag impulse equals the gas momentum change.
#[test]
fn dustybox_in_the_actor_is_exact_for_any_stopping_time() {
    for ratio in [0.01, 10.0] {
        let mut p = slow_gas(0.01, [0.09, 0.09, 0.09]);
        p.periodic = [true; 3];
        p.velocity = [1.0, 0.0, 0.0];
        let mut a = SphGas::new(p).unwrap();
        let dt = a.stable_dt();
        let rho_g = a.ambient_density();
        let rho_s = rho_g;
        let ts = ratio * dt;
        let k = rho_g * rho_s / (ts * (rho_g + rho_s));
        let n = a.n_fluid();
        let mut inputs = Inputs::default();
        inputs.set("drag_coefficient", scalar_field(vec![k; n]));
        inputs.set("partner_density", scalar_field(vec![rho_s; n]));
        inputs.set("partner_velocity", vector_field(vec![[0.0; 3]; n]));
        let t = 20.0 * dt.max(ts);
        let m0 = a.momentum()[0];
        advance(&mut a, 0.0, t, &inputs);
        let v = a.velocities()[0][0];
        // v = V + ρ_s/(ρ_g+ρ_s) Δv₀ e^{−t/t_s}, V = ρ_g/(ρ_g+ρ_s) · 1.
        let expected = 0.5 + 0.5 * (-t / ts).exp();
        assert!(
            (v - expected).abs() < 1e-10,
            "t_s/dt = {ratio}: {v} vs {expected}"
        );
        let imp = match a.publish("drag_impulse", a.time()).unwrap().data {
            FieldData::VectorOnParticles(j) => j.iter().map(|j| j[0]).sum::<f64>(),
            _ => unreachable!(),
        };
        let dp = a.momentum()[0] - m0;
        assert!((imp - dp).abs() < 1e-12 * m0.abs(), "{imp} vs {dp}");
    }
}

/// A centred nozzle of `width` at the top at `velocity`, every other setting at its default.
fn nozzle(width: f64, velocity: f64) -> Nozzle {
    Nozzle {
        buffer_pressure: Default::default(),
        center: None,
        width,
        depth: None,
        height: None,
        velocity,
        density: None,
        temperature: None,
        start: 0.0,
        ramp: 0.0,
    }
}

/// Snapshot and restore continue bit for bit (jet, outflow, walls).
#[test]
fn restore_continues_bit_for_bit() {
    let mut p = slow_gas(0.01, [0.09, 0.09, 0.08]);
    p.periodic = [true, true, false];
    p.outflow = vec!["z_hi".into()];
    p.nozzle = Some(nozzle(0.03, 20.0));
    let mut a = SphGas::new(p.clone()).unwrap();
    let dt = a.stable_dt();
    let none = Inputs::default();
    advance(&mut a, 0.0, 20.0 * dt, &none);
    let snap = a.snapshot().unwrap();
    advance(&mut a, 20.0 * dt, 60.0 * dt, &none);
    let x1 = a.positions().to_vec();
    let mut b = SphGas::new(p).unwrap();
    b.restore(&snap).unwrap();
    advance(&mut b, 20.0 * dt, 60.0 * dt, &none);
    assert_eq!(x1, b.positions());
    assert_eq!(a.velocities(), b.velocities());
}

/// The nozzle injects ρ_j v A per unit time: the injected mass after t matches ρ_j v w d t to
/// within one layer of particles (w d dx ρ_j).
#[test]
fn nozzle_injects_the_prescribed_mass_flux() {
    let mut p = slow_gas(0.01, [0.1, 0.09, 0.1]);
    p.periodic = [true, true, false];
    p.outflow = vec!["z_hi".into()];
    let (w, v) = (0.04, 10.0);
    p.nozzle = Some(Nozzle {
        density: Some(2.0),
        ..nozzle(w, v)
    });
    let mut a = SphGas::new(p).unwrap();
    let t = 0.01;
    advance(&mut a, 0.0, t, &Inputs::default());
    let (_, m_in) = a.mass_flux();
    // The inlet lattice has the ambient lattice's particle masses scaled by ρ_j/ρ_amb.
    let rho_j = 2.0;
    let expected = rho_j * v * w * 0.09 * t;
    let layer = rho_j * w * 0.09 * 0.01;
    assert!(
        (m_in - expected).abs() <= layer * 1.0001,
        "{m_in} vs {expected} (layer {layer})"
    );
    assert!(m_in > 0.5 * expected);
}

/// A ramped nozzle (`ramp` R) injects `ρ_j w d ∫v dt` = `ρ_j w d v (t − R/2)` after the ramp:
/// at t = 2R the injected mass matches that to within one layer of particles, and it falls
/// short of the step's `ρ_j w d v t` by the ramp's `ρ_j w d v R/2` (here 2.5 layers). A negative
/// ramp is refused by name.
#[test]
fn ramped_nozzle_injects_the_integral_of_its_speed() {
    let mut p = slow_gas(0.01, [0.1, 0.09, 0.1]);
    p.periodic = [true, true, false];
    p.outflow = vec!["z_hi".into()];
    let (w, v, ramp) = (0.04, 10.0, 0.005);
    p.nozzle = Some(Nozzle {
        ramp,
        ..nozzle(w, v)
    });
    let mut a = SphGas::new(p.clone()).unwrap();
    let t = 2.0 * ramp;
    advance(&mut a, 0.0, t, &Inputs::default());
    let (_, m_in) = a.mass_flux();
    let rho_j = p.ambient_density();
    let expected = rho_j * v * w * 0.09 * (t - 0.5 * ramp);
    let layer = rho_j * w * 0.09 * 0.01;
    assert!(
        (m_in - expected).abs() <= layer * 1.0001,
        "{m_in} vs {expected} (layer {layer})"
    );
    p.nozzle = Some(Nozzle {
        ramp: -1.0,
        ..nozzle(w, v)
    });
    let e = SphGas::new(p).err().unwrap();
    assert_eq!(e.field, "nozzle");
    assert!(e.to_string().contains("ramp"), "{e}");
}

/// Bad parameters name their field.
#[test]
fn bad_parameters_are_named() {
    let mut p = SphGasParams::new(0.01, [0.055, 0.05, 0.05]);
    assert_eq!(SphGas::new(p.clone()).err().unwrap().field, "box_hi");
    p.box_hi = [0.05; 3];
    p.outflow = vec!["top".into()];
    assert_eq!(SphGas::new(p.clone()).err().unwrap().field, "outflow");
    p.outflow = vec![];
    p.viscosity = -1.0;
    assert_eq!(SphGas::new(p.clone()).err().unwrap().field, "viscosity");
    p.viscosity = 1e-5;
    p.nozzle = Some(nozzle(0.01, 10.0));
    // The top is a wall by default: the nozzle cannot exit through it.
    assert_eq!(SphGas::new(p).err().unwrap().field, "nozzle");
}

/// Where the time goes on a jet into a box (run by hand: `cargo test --release -p grainflow-sph
/// gas_profile -- --ignored --nocapture`).
#[test]
#[ignore = "timing report, no assertion on time"]
fn gas_profile() {
    let mut p = SphGasParams::new(0.005, [0.2, 0.045, 0.15]);
    p.periodic = [true, true, false];
    p.walls = Some(vec!["z_lo".into()]);
    p.outflow = vec!["z_hi".into()];
    p.nozzle = Some(nozzle(0.04, 100.0));
    let mut a = SphGas::new(p).unwrap();
    let t0 = std::time::Instant::now();
    let n = advance(&mut a, 0.0, 5e-4, &Inputs::default());
    let w = t0.elapsed().as_secs_f64();
    let [nb, ev] = a.wall_split();
    eprintln!(
        "{} particles, {n} steps, {} rebuilds: wall {w:.2} s, neighbours {nb:.2} s, evaluate {ev:.2} s",
        a.positions().len(),
        a.rebuilds()
    );
}

/// Open channel (inlet → outlet, no bed): gas enters over the whole top at v = 0.2 m/s with the
/// ambient density (prescribed inlet state) and leaves through the outlet buffer at the bottom.
/// After a start-up of 0.03 s, over 0.15 s (six lattice layers leave): the time-averaged outlet
/// mass flux — the least-squares slope of the cumulative mass out, sampled every 1 ms
/// (particles cross in whole lattice layers, so both counts are staircases) — matches the
/// inlet's (the slope of the cumulative mass in) to within 1 %, and the pressure 1.5 Δx inside
/// the outlet face, averaged over the same samples, is the prescribed ambient one to within
/// 2e-4 (0.5 Pa of 2494 Pa: 2 % of the Darcy scene's pressure drop). Measured: ratio 1
/// (in and out step together), 2494.53 Pa (7.7e-5). The old fixed outlet lattice released gas
/// in bursts here (measured at 0.5 m/s: 2.1× the inflow over the first 0.1 s, 60 % of the gas
/// gone by 0.09 s, then nothing out for 0.08 s).
///
/// Limitation, measured: the layered flow does not stay laminar indefinitely. Pressure
/// fluctuations at the inlet and outlet conversions (one lattice layer every Δx/v) grow, and
/// the lattice breaks up — at 0.2 m/s after about 0.24 s (ratio 1.022 over 0.05–0.3 s, p within
/// 4e-5), at 0.5 m/s after about 0.11 s (ratio 1.47 over 0.05–0.2 s, voids open in the
/// channel). The cubic-spline lattice instability under pressure deviations
/// ([`super::actor::GAS_H_OVER_DX`]) is the likely driver; not solved here.
#[test]
fn outlet_lets_the_inflow_out_at_the_prescribed_pressure() {
    let dx = 0.005;
    let mut p = slow_gas(dx, [0.03, 0.03, 0.09]);
    p.periodic = [true, true, false];
    p.walls = Some(vec![]);
    p.outflow = vec!["z_lo".into()];
    let v = 0.2;
    p.velocity = [0.0, 0.0, -v];
    p.nozzle = Some(nozzle(0.03, v));
    let p_amb = p.pressure;
    let mut a = SphGas::new(p).unwrap();
    let none = Inputs::default();
    let w = 1e-3;
    let (t_on, t_end) = (0.03, 0.18);
    let mut t = 0.0;
    let (mut ts, mut outs, mut ins, mut ps) = (vec![], vec![], vec![], vec![]);
    while t < t_end - 1e-12 {
        advance(&mut a, t, t + w, &none);
        t += w;
        if t > t_on - 1e-12 {
            let (o, i) = a.mass_flux();
            ts.push(t);
            outs.push(o);
            ins.push(i);
            ps.push(a.pressure_at(&[0.015, 0.015, 1.5 * dx]));
        }
    }
    let slope = |y: &[f64]| crate::diagnostics::fit_line(&ts, y).unwrap().slope;
    let (q_out, q_in) = (slope(&outs), slope(&ins));
    let p_out = ps.iter().sum::<f64>() / ps.len() as f64;
    println!(
        "outlet flux {q_out:e} kg/s, inlet {q_in:e} kg/s (ρ v A = {:e}), ratio {}; p {p_out} Pa (ambient {p_amb})",
        v * 0.03 * 0.03,
        q_out / q_in
    );
    assert!((q_out / q_in - 1.0).abs() < 0.01, "out {q_out} in {q_in}");
    assert!(
        (p_out / p_amb - 1.0).abs() < 2e-4,
        "p_out {p_out} vs {p_amb}"
    );
}

/// The probe mass flux (`probe_mass_flux`, [`SphGas::mass_flux_at`]) is the superficial one:
/// mass per unit mixture area and time, `ρ v` with `ρ` the gas mass per mixture volume (the
/// summation density) and `v` the particles' (interstitial) velocity. A uniform gas moving at
/// `v` in a periodic box reads `ρ_amb v`; the same gas in the pores of a bed of porosity 0.36
/// filling the box (particles of mass 0.36 m₀, density 0.36 ρ_amb) reads `0.36 ρ_amb v`, i.e.
/// `ρ_intrinsic q` with the superficial velocity `q = ε v`. Exact on the lattice (a Shepard mean
/// of a uniform field), at lattice sites and between them; tol 1e-12.
#[test]
fn probe_mass_flux_is_the_superficial_flux() {
    let v = [0.3, -0.2, 0.05];
    let probes = vec![
        [0.0225, 0.0225, 0.0225],
        [0.011, 0.0307, 0.0413],
        [0.0, 0.044, 0.02],
    ];
    for eps in [1.0, 0.36] {
        let mut p = slow_gas(0.005, [0.045, 0.045, 0.045]);
        p.periodic = [true; 3];
        p.velocity = v;
        p.probes = probes.clone();
        if eps < 1.0 {
            p.porous = vec![super::params::PorousRegion {
                lo: [0.0; 3],
                hi: [0.045; 3],
                porosity: eps,
            }];
        }
        let mut a = SphGas::new(p).unwrap();
        let rho_amb = a.ambient_density();
        let f = a.publish("probe_mass_flux", Time::ZERO).unwrap();
        let FieldData::Vector(f) = f.data else {
            panic!("probe_mass_flux is a vector")
        };
        for (k, x) in probes.iter().enumerate() {
            for c in 0..3 {
                let want = eps * rho_amb * v[c];
                assert!(
                    (f[3 * k + c] - want).abs() < 1e-12 * rho_amb,
                    "ε = {eps}, probe {x:?}, component {c}: {} vs {want}",
                    f[3 * k + c]
                );
            }
        }
    }
}

/// Buffers in a bed: a porous fill (ε = 0.36) filling the column from the nozzle's exit plane
/// down to an outflow face. The inlet and outlet buffer particles carry ε times the open-gas
/// mass, and the initial gas is at the ambient pressure everywhere to 1e-9, also next to the
/// buffers (before the fix of the inlet's reference mass the top layer read 367 Pa low).
#[test]
fn buffers_in_a_bed_hold_the_pores_gas() {
    let eps = 0.36;
    let mut p = slow_gas(0.005, [0.03, 0.03, 0.04]);
    p.periodic = [true, true, false];
    p.walls = Some(Vec::new());
    p.outflow = vec!["z_lo".into()];
    p.porous = vec![super::params::PorousRegion {
        lo: [0.0; 3],
        hi: [0.03, 0.03, 0.04],
        porosity: eps,
    }];
    let mut nz = nozzle(0.03, 0.01);
    nz.depth = Some(0.03);
    nz.density = Some(1.0);
    nz.buffer_pressure = super::params::BufferPressure::Extrapolated;
    p.nozzle = Some(nz);
    let a = SphGas::new(p).unwrap();
    let fluid_m = a
        .masses()
        .iter()
        .zip(a.kinds())
        .find(|(_, &k)| k == FLUID)
        .map(|(m, _)| *m)
        .unwrap();
    for (i, &k) in a.kinds().iter().enumerate() {
        if k != FLUID {
            assert!(
                (a.masses()[i] / fluid_m - 1.0).abs() < 1e-12,
                "kind {k}: mass {} vs the pores' {fluid_m}",
                a.masses()[i]
            );
        }
    }
    let p_amb = GAS_CONSTANT * 300.0;
    let worst = a
        .pressures()
        .iter()
        .zip(a.kinds())
        .filter(|(_, &k)| k == FLUID)
        .map(|(p, _)| (p / p_amb - 1.0).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "{worst:e}");
}

/// `porous_fill: sparse`: a bed (ε = 0.36) filling a periodic box carries the pores' gas in
/// particles of the open gas's mass, 1/ε sparser: every particle has the same mass, their
/// number is ε times the ambient lattice's to within one layer's rounding (2.5 %: 8 layers of
/// 6.17 mm in 5 cm), and the summation density is ε ρ_amb at every particle away from the
/// block's faces to the cubic spline's quadrature on that lattice (0.14 % at h = 1.7 Δx).
#[test]
fn sparse_fill_carries_the_pores_gas_in_equal_masses() {
    let eps = 0.36;
    let mut p = slow_gas(0.005, [0.045, 0.045, 0.05]);
    p.periodic = [true; 3];
    p.porous_fill = super::params::PorousFill::Sparse;
    p.smoothing_length_factor = Some(1.7);
    p.porous = vec![super::params::PorousRegion {
        lo: [0.0; 3],
        hi: [0.045, 0.045, 0.05],
        porosity: eps,
    }];
    let a = SphGas::new(p).unwrap();
    let m0 = a.masses()[0];
    assert!(a.masses().iter().all(|&m| (m / m0 - 1.0).abs() < 1e-15));
    let n_amb = 9.0 * 9.0 * 10.0;
    let n = a.n_fluid() as f64;
    assert!((n / (eps * n_amb) - 1.0).abs() < 0.025, "{n} particles");
    let rho_amb = a.ambient_density();
    // The layers are centred in the block, so across the periodic z face their gap is wider
    // by the rounding; away from it (beyond 2h) the density is the exact one.
    let worst = a
        .densities()
        .iter()
        .zip(a.positions())
        .filter(|(_, x)| (0.02..0.03).contains(&x[2]))
        .map(|(r, _)| (r / (eps * rho_amb) - 1.0).abs())
        .fold(0.0, f64::max);
    assert!(worst < 5e-3, "summation density off by {worst:e}");
}

/// `porous_fill: sparse` next to a buffer is refused with a message naming the field.
#[test]
fn sparse_fill_next_to_a_buffer_is_refused() {
    let mut p = slow_gas(0.005, [0.03, 0.03, 0.04]);
    p.periodic = [true, true, false];
    p.walls = Some(Vec::new());
    p.outflow = vec!["z_lo".into()];
    p.porous_fill = super::params::PorousFill::Sparse;
    p.smoothing_length_factor = Some(1.7);
    p.porous = vec![super::params::PorousRegion {
        lo: [0.0; 3],
        hi: [0.03, 0.03, 0.02],
        porosity: 0.36,
    }];
    let e = SphGas::new(p).err().expect("refused");
    assert_eq!(e.field, "porous_fill", "{}", e.msg);
}

/// `density: continuity` integrates `dρ/dt = Σ m_b v_ab·∇W`, the time derivative of the
/// summation density for fixed masses, so from the same state (a periodic box with a
/// compressive wave `v_z = V sin(2π z/L)`, V = 1 m/s = 0.02 c, which changes the density by
/// up to 1.9e-2 in 0.3 ms) the two densities must agree to the step's first-order time error.
/// Reference: the summation run; tolerance 1 % of the largest change. Measured: 3.9e-5 of ρ,
/// 0.2 % of the change.
#[test]
fn continuity_density_follows_the_summation_density() {
    let l = 0.05;
    let run = |density| {
        let mut p = slow_gas(0.005, [0.045, 0.045, l]);
        p.periodic = [true; 3];
        p.density = density;
        let mut a = SphGas::new(p).unwrap();
        let k = 2.0 * std::f64::consts::PI / l;
        for (i, x) in a.positions().to_vec().iter().enumerate() {
            a.velocities_mut()[i] = [0.0, 0.0, (k * x[2]).sin()];
        }
        advance(&mut a, 0.0, 3e-4, &Inputs::default());
        a
    };
    let s = run(super::params::GasDensity::Summation);
    let c = run(super::params::GasDensity::Continuity);
    let rho = s.ambient_density();
    let (mut change, mut diff) = (0.0f64, 0.0f64);
    for i in 0..s.densities().len() {
        if s.kinds()[i] == FLUID {
            change = change.max((s.densities()[i] / rho - 1.0).abs());
            diff = diff.max(((c.densities()[i] - s.densities()[i]) / rho).abs());
        }
    }
    eprintln!(
        "continuity vs summation: largest change {change:.3e}, largest difference {diff:.3e}"
    );
    assert!(change > 1e-3, "the wave must compress the gas: {change}");
    assert!(
        diff < 0.01 * change,
        "continuity departs from summation by {diff} of ρ (change {change})"
    );
}

/// The diagnostic ports agree with each other to round-off: on a disturbed gas between walls
/// (random velocities, 1 ms of flow, so the pressure is far from uniform) the difference of the
/// `plane_stress` at two planes equals the `pressure_force` summed over the fluid particles
/// between them, the pair forces' antisymmetry (issue 6: the column budget's `dp_pairs` and
/// `dp_particles`); and the Wendland C² kernel runs the same case conserving momentum.
#[test]
fn plane_stress_difference_is_the_pressure_force_between_the_planes() {
    use super::params::GasKernel;
    for kernel in [GasKernel::CubicSpline, GasKernel::WendlandC2] {
        let mut p = slow_gas(0.01, [0.09, 0.09, 0.12]);
        p.periodic = [true, true, false];
        p.kernel = kernel;
        p.smoothing_length_factor = Some(1.5);
        p.stress_planes = vec![0.035, 0.085];
        let mut a = SphGas::new(p).unwrap();
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let kinds = a.kinds().to_vec();
        for (v, &k) in a.velocities_mut().iter_mut().zip(&kinds) {
            if k == FLUID {
                *v = [5.0 * rnd(), 5.0 * rnd(), 5.0 * rnd()];
            }
        }
        advance(&mut a, 0.0, 1e-3, &Inputs::default());
        let vec_of = |a: &mut SphGas, port: &str| match a.publish(port, Time::ZERO).unwrap().data {
            FieldData::Vector(v) => v,
            FieldData::VectorOnParticles(v) => v.iter().map(|c| c[2]).collect(),
            _ => panic!("{port}: unexpected kind"),
        };
        let t = vec_of(&mut a, "plane_stress");
        let fz = vec_of(&mut a, "pressure_force");
        let z: Vec<f64> = a
            .positions()
            .iter()
            .zip(a.kinds())
            .filter(|(_, &k)| k == FLUID)
            .map(|(x, _)| x[2])
            .collect();
        let area = 0.09 * 0.09;
        let between: f64 = z
            .iter()
            .zip(&fz)
            .filter(|(&z, _)| z > 0.035 && z <= 0.085)
            .map(|(_, f)| f)
            .sum::<f64>()
            / area;
        let scale: f64 = fz.iter().map(|f| f.abs()).sum::<f64>() / area;
        assert!(
            scale > 1.0,
            "{kernel:?}: the pressure must be disturbed ({scale} Pa)"
        );
        assert!(
            ((t[0] - t[1]) - between).abs() < 1e-10 * scale,
            "{kernel:?}: planes {} - {} = {} Pa against {between} Pa between them",
            t[0],
            t[1],
            t[0] - t[1]
        );
    }
}

/// `porosity_advection`: a periodic gas translating at 1 m/s through a frozen porosity field
/// (input ε = 0.5 with ∇ε = 2 /m along the motion) ends a 5 ms window at ε = 0.51 (moved 5 mm),
/// so its pressure is 0.5/0.51 of the window start's to 1e-9 (the window starts re-read ε = 0.5
/// at the particles' new positions); without the option ε stays 0.5 and so does the pressure.
#[test]
fn porosity_advection_carries_the_porosity_along_the_path() {
    for advect in [false, true] {
        let mut p = slow_gas(0.01, [0.09, 0.09, 0.09]);
        p.periodic = [true; 3];
        p.porosity_advection = advect;
        let mut a = SphGas::new(p).unwrap();
        for v in a.velocities_mut() {
            *v = [0.0, 0.0, 1.0];
        }
        let n = a.kinds().iter().filter(|&&k| k == FLUID).count();
        let mut inputs = Inputs::default();
        inputs.set("porosity", scalar_field(vec![0.5; n]));
        inputs.set("porosity_gradient", vector_field(vec![[0.0, 0.0, 2.0]; n]));
        advance(&mut a, 0.0, 1e-6, &inputs);
        let p0 = a.pressures()[0];
        advance(&mut a, 1e-6, 5e-3 + 1e-6, &inputs);
        // p0 is read after the first 1 µs window, 1 µm along: ε = 0.500002 with the option.
        let expect = if advect { 0.500002 / 0.51 } else { 1.0 };
        for (&pr, &k) in a.pressures().iter().zip(a.kinds()) {
            if k == FLUID {
                assert!(
                    (pr / p0 - expect).abs() < 1e-9,
                    "advection {advect}: {} against {expect}",
                    pr / p0
                );
            }
        }
    }
}

/// The gas of `p` in a periodic box `l` long in x with the velocity `U sin kx` of a standing
/// sound wave (k = 2π/l; zero pressure perturbation).
fn standing_wave(mut p: SphGasParams, l: f64, u: f64) -> SphGas {
    p.periodic = [true; 3];
    let mut a = SphGas::new(p).unwrap();
    let k = 2.0 * std::f64::consts::PI / l;
    let x: Vec<f64> = a.positions().iter().map(|x| x[0]).collect();
    for (v, x) in a.velocities_mut().iter_mut().zip(x) {
        *v = [u * (k * x).sin(), 0.0, 0.0];
    }
    a
}

/// `probe_window_mean`: a standing sound wave started from a velocity `U sin kx` (zero pressure
/// perturbation) in a periodic box; at `x = 0` the linear solution is
/// `p − p₀ = −ρ₀ c U sin ωt`. Over the first quarter period the probe's window mean is `2/π` of
/// its window-end value (analytic; the trapezoid over the sub-steps within 3 %), and the
/// window-end value is the wave's amplitude within 20 % (SPH's sound speed and the kernel's
/// smoothing of the wave).
#[test]
fn probe_window_mean_is_the_time_mean_over_the_window() {
    let (l, u) = (0.09, 0.5);
    let mut ends = Vec::new();
    for mean in [false, true] {
        let mut p = slow_gas(0.005, [l, 0.03, 0.03]);
        p.probes = vec![[0.0, 0.015, 0.015]];
        p.probe_window_mean = mean;
        let mut a = standing_wave(p, l, u);
        let (p0, rho0) = (a.pressure_at(&[0.0, 0.015, 0.015]), a.ambient_density());
        let c = (p0 / rho0).sqrt();
        let quarter = 0.25 * l / c;
        advance(&mut a, 0.0, quarter, &Inputs::default());
        let f = a
            .publish("probe_pressure", Time::from_secs(quarter))
            .unwrap();
        let FieldData::Vector(f) = f.data else {
            panic!("probe_pressure is a vector")
        };
        ends.push((f[0] - p0, rho0 * c * u));
    }
    let ((end, amp), (mean, _)) = (ends[0], ends[1]);
    assert!(
        (end / -amp - 1.0).abs() < 0.2,
        "end {end} Pa, amplitude {amp} Pa"
    );
    let ratio = mean / end;
    assert!(
        (ratio - 2.0 / std::f64::consts::PI).abs() < 0.03,
        "mean {mean} Pa over end {end} Pa: {ratio}"
    );
}

/// The adiabatic model's energy equation against the isothermal one: a standing sound wave
/// `v_x = U sin(kx)` in a periodic box, U = 0.5 m/s (1 % of the sound speed), λ = 0.18 m = 36 Δx.
/// Its velocity mode `A(t) = Σ v_x sin(kx)/Σ sin²(kx)` falls through zero at a quarter period,
/// which gives the sound speed `c = λ/(4 t₀)`: isothermal `(p/ρ)^½` = 49.94 m/s, adiabatic
/// `(γ p/ρ)^½` = 56.72 m/s at γ = 1.29. Measured: both 1.16 % slow (the kernel's smoothing
/// of density and gradient at kh = 0.23; 3.5 % at 18 Δx), so each is checked within 1.5 % and
/// their ratio against `γ^½` within 1e-3 (measured 1.13578 against 1.13578).
///
/// Energy: with the default `pressure_offset: ambient` the momentum equation uses `p − p_amb`
/// and the energy equation the full `p`, so the scheme conserves `KE + U + p_amb V` with
/// `V = Σ m/ρ` the particles' volume, not `KE + U`: over the quarter period `KE + U` rises by
/// 0.216 of the wave's initial kinetic energy while `p_amb ΔV` is −0.208 of it, and their sum
/// closes to 0.0075 (the time integration's error; `pressure_offset: none`, which conserves
/// `KE + U` itself, closes to 0.0068 but sounds 8.6 % fast: the full background pressure on
/// the lattice's kernel-sum errors). Checked: `|Δ(KE + U + p_amb V)| < 0.02 KE₀` for both
/// offsets' own conserved sums.
#[test]
fn sound_travels_at_the_isothermal_or_the_adiabatic_speed() {
    use super::params::PressureOffset;
    let (l, u) = (0.18, 0.5);
    let gamma = slow_gas(0.005, [l, 0.03, 0.03]).gamma;
    let k = 2.0 * std::f64::consts::PI / l;
    let mut speeds = Vec::new();
    for (energy, off) in [
        (EnergyModel::Isothermal, PressureOffset::Ambient),
        (EnergyModel::Adiabatic, PressureOffset::Ambient),
        (EnergyModel::Adiabatic, PressureOffset::None),
    ] {
        let mut p = slow_gas(0.005, [l, 0.03, 0.03]);
        p.energy = energy;
        p.pressure_offset = off;
        p.probes = vec![[0.0, 0.015, 0.015]];
        let mut a = standing_wave(p, l, u);
        let mode = |a: &SphGas| {
            let (mut num, mut den) = (0.0, 0.0);
            for ((p, v), &kd) in a.positions().iter().zip(a.velocities()).zip(a.kinds()) {
                if kd == FLUID {
                    let s = (k * p[0]).sin();
                    num += v[0] * s;
                    den += s * s;
                }
            }
            num / den
        };
        let vol = |a: &SphGas| -> f64 {
            a.masses()
                .iter()
                .zip(a.densities())
                .zip(a.kinds())
                .filter(|(_, &k)| k == FLUID)
                .map(|((m, r), _)| m / r)
                .sum()
        };
        let rho0 = a.ambient_density();
        let p0 = a.pressure_at(&[0.0, 0.015, 0.015]);
        let c = match energy {
            EnergyModel::Isothermal => (p0 / rho0).sqrt(),
            EnergyModel::Adiabatic => (gamma * p0 / rho0).sqrt(),
        };
        let p_ref = match off {
            PressureOffset::Ambient => p0,
            PressureOffset::None => 0.0,
        };
        let ke0 = a.kinetic_energy();
        let total = |a: &SphGas| a.kinetic_energy() + a.internal_energy() + p_ref * vol(a);
        let e0 = total(&a);
        // Sample the mode every 1/400 of a period until it changes sign.
        let period = l / c;
        let dt = period / 400.0;
        let (mut t, mut m_prev) = (0.0, mode(&a));
        let t_zero = loop {
            advance(&mut a, t, t + dt, &Inputs::default());
            let m = mode(&a);
            if m <= 0.0 {
                break t + dt * m_prev / (m_prev - m);
            }
            (t, m_prev) = (t + dt, m);
            assert!(
                t < period,
                "{energy:?}: the mode did not reach zero in a period"
            );
        };
        let measured = l / (4.0 * t_zero);
        if off == PressureOffset::Ambient {
            assert!(
                (measured / c - 1.0).abs() < 0.015,
                "{energy:?}: sound speed {measured} m/s against {c} m/s"
            );
            speeds.push(measured);
        }
        if energy == EnergyModel::Adiabatic {
            let drift = total(&a) - e0;
            assert!(
                drift.abs() < 0.02 * ke0,
                "{off:?}: KE + U + p_ref V changed by {drift:e} J, {} of the wave's {ke0:e} J",
                drift / ke0
            );
        }
    }
    let ratio = speeds[1] / speeds[0];
    assert!(
        (ratio / gamma.sqrt() - 1.0).abs() < 1e-3,
        "adiabatic over isothermal speed {ratio} against γ^½ = {}",
        gamma.sqrt()
    );
}
