//! The gas-grain coupling checks of `grainflow validate gas` (issue 6) as tests. The quick ones
//! (DUSTYBOX, momentum) run by default, a few seconds; Darcy, fluidisation and the extreme cases
//! take minutes and are ignored (run with `--ignored`).

use grainflow::suites::gas;

/// DUSTYBOX: slip against Δv₀ exp(−t/t_s), COM constant, to 1e-3 (measured 1e-14), with t_s 100×
/// below and 10× above the window.
#[test]
fn dustybox_matches_the_closed_form_for_stiff_and_soft_drag() {
    for (k, end) in [(2.0e5, 2.5e-3), (200.0, 1.25e-2)] {
        let d = gas::dustybox(k, end).unwrap();
        assert!(d.slip_error < 1e-3 && d.com_error < 1e-3, "K = {k}: {d:?}");
        assert!(
            (k > 1e4 && d.ts_over_window < 0.02) || (k < 1e3 && d.ts_over_window > 9.0),
            "{d:?}"
        );
    }
}

/// Closed periodic box: gas + grains + in-flight momentum conserved to 1e-12 per window while
/// the grains take a finite share of it.
#[test]
fn closed_box_conserves_total_momentum() {
    let (drift, took) = gas::momentum_drift(5e-3, &[]).unwrap();
    assert!(drift < 1e-12, "drift {drift}");
    assert!(took > 1e-3, "the grains must take momentum: {took}");
}

/// The same box with the pores' gas as equal-mass particles (`porous_fill: sparse`, h = 1.7 Δx)
/// and the pore pressure applied by the gas (`pore_pressure: true`, the coupler's off): the
/// grains' share `(1 − ε) m a_p` travels in the drag impulse, so gas + grains + in-flight
/// momentum is still conserved to 1e-12 per window.
#[test]
fn closed_box_conserves_momentum_with_the_gas_side_pore_pressure() {
    let (drift, took) = gas::momentum_drift(
        5e-3,
        &[
            "actors[0].params.porous=[{lo: [0, 0, 0], hi: [0.09, 0.09, 0.04], porosity: 0.36}]",
            "actors[0].params.porous_fill=sparse",
            "actors[0].params.smoothing_length_factor=1.7",
            "actors[0].params.pore_pressure=true",
            "couplers[0].params.pore_pressure=false",
        ],
    )
    .unwrap();
    assert!(drift < 1e-12, "drift {drift}");
    assert!(took > 1e-3, "the grains must take momentum: {took}");
}

/// The pore pressure applied twice (the gas's `pore_pressure: true` with the coupler's default
/// `pore_pressure: true`) stops the run with an error naming both fields.
#[test]
fn pore_pressure_twice_is_refused() {
    let e = gas::momentum_drift(
        5e-3,
        &[
            "actors[0].params.porous=[{lo: [0, 0, 0], hi: [0.09, 0.09, 0.04], porosity: 0.36}]",
            "actors[0].params.pore_pressure=true",
        ],
    )
    .expect_err("refused");
    assert!(
        e.contains("params.pore_pressure") && e.contains("pore_pressure: false"),
        "{e}"
    );
}

/// The gas's `density`, `pressure_offset`, `pressure_gradient` and `shifting` options refuse
/// unknown or out-of-range values with an error naming the field and the accepted values.
#[test]
fn unknown_density_and_pressure_offset_are_refused() {
    for (o, bad, good) in [
        ("actors[0].params.density=shepard", "density", "continuity"),
        (
            "actors[0].params.pressure_gradient=consistent",
            "pressure_gradient",
            "corrected",
        ),
        ("actors[0].params.shifting=0.9", "shifting", "[0, 0.5]"),
        (
            "actors[0].params.pressure_offset=zero",
            "pressure_offset",
            "ambient",
        ),
    ] {
        let e = gas::momentum_drift(5e-3, &[o]).expect_err("refused");
        assert!(e.contains(bad) && e.contains(good), "{o}: {e}");
    }
}

/// Darcy without an inlet: the periodic column driven by a body force on the gas
/// (`gas_darcy_periodic`) carries the superficial velocity `q = k ρ_i g_b/μ` within 2 % at every
/// frame from 5 ms to 20 ms. Measured: +0.79 % (q = 1.0079e-2 m/s against 1.0000e-2); the excess
/// is the fixed bed's in-flight drag impulse, which the coupler counts in the partner velocity
/// (about 1e-4 m/s) as if the grains could take it.
#[test]
fn periodic_column_carries_the_darcy_velocity() {
    let d = gas::darcy_periodic(0.02, &[]).unwrap();
    println!("{d:?}");
    assert!(d.worst < 0.02, "{d:?}");
}

/// The same column with the pores' gas as equal-mass particles (`porous_fill: sparse`,
/// h = 1.7 Δx, 8 layers of 6.17 mm in a 5 cm column so that the periodic axis holds whole
/// layers to 1 %) and the pore pressure applied by the gas: the drag side of the sparse
/// formulation, q = k ρ_i g_b/μ within 2 % at every frame from 5 ms to 20 ms.
#[test]
fn periodic_column_with_sparse_pores_gas_carries_the_darcy_velocity() {
    let d = gas::darcy_periodic(
        0.02,
        &[
            "actors[0].params.box_hi=[0.045, 0.045, 0.05]",
            "actors[0].params.porous=[{lo: [0, 0, 0], hi: [0.045, 0.045, 0.05], porosity: 0.36}]",
            "actors[0].params.porous_fill=sparse",
            "actors[0].params.smoothing_length_factor=1.7",
            "actors[0].params.pore_pressure=true",
            "actors[1].params.hi=[0.045, 0.045, 0.05]",
            "actors[1].params.box_hi=[0.045, 0.045, 0.05]",
            "couplers[0].params.box_hi=[0.045, 0.045, 0.05]",
            "couplers[0].params.pore_pressure=false",
            "couplers[0].params.smoothing_length=0.01",
        ],
    )
    .unwrap();
    println!("{d:?}");
    assert!(d.worst < 0.02, "{d:?}");
}

/// Darcy: pressure gradient in a fixed bed against μ q / k within 2 %, averaged over every
/// window from 0.1 s to 0.3 s, q from the inlet's mass flux `ρ_j v_in` over the pores' mean
/// intrinsic density (the stronger statement: the bed's own measured flux would accept a bed
/// that does not receive the inlet's), μ_g, k, ρ_j, v_in and c² read from the scene.
/// Session 6: the pores' gas as equal-mass particles (`porous_fill: sparse`, h = 1.7 Δx), the
/// pore pressure applied by the gas (`pore_pressure: true`), and the inlet at 0.04 m/s: 1973.3
/// Pa/m against 1970.8 (+0.13 %). At the scene's former 0.01 m/s the same model gives 498.9
/// against 498.2 over 0.1–0.2 s but 481.9 over 0.1–0.3 s (−3.3 %): there the inlet moves 0.4 Δx
/// in 0.2 s and the bed's gas under one spacing, a sub-spacing creep whose 25 Pa drop the
/// acoustic noise and the rearrangement at the bed's faces disturb; at 0.04 m/s two inlet
/// layers join the fluid by 0.3 s. (Session 5, light particles at 0.01 m/s: 420 against 498.)
/// The drag side of the sparse formulation alone: `periodic_column_with_sparse_pores_gas_...`,
/// +0.78 %. The flux diagnostics (the band's momentum density and the probes' flux, 0.92 of the
/// inlet's here) read low on the sparse lattice by about the same 8 % at both speeds, so they
/// are reported, not used. Session 7: the exact flux from particle crossings
/// (`darcy_momentum_budget`) is 0.93 / 0.83 / 1.18 / 1.08 / 1.09 of the inlet's at 1, 2, 4.5,
/// 7, 8 cm over 0.1–0.3 s: the free gas carries the inlet's flux.
#[test]
#[ignore = "run time about 1.5 min under load; passes: 1973.3 Pa/m (mean 0.1-0.3 s) vs Darcy 1970.8 (+0.13 %)"]
fn darcy_pressure_gradient() {
    let _log = log_from_env();
    let d = gas::darcy(0.3, &extra_overrides()).unwrap();
    println!("{d:?}");
    assert!((d.slope / d.darcy - 1.0).abs() < 0.02, "{d:?}");
}

/// Fluidisation: the pressure drop across the bed when it lifts off (the line through the drop
/// of the last 10 resting frames, read at the lift-off time; `gas::fluidisation`) against the
/// bed weight per area within 5 %; the grains' force at lift-off against the same weight within
/// 5 % (the bed's side of the balance); while it rests, the drop stays below the weight (within
/// the same 5 %: the packed phase); and the bed stays lifted for 20 frames or more. The weight
/// `(1 − ε)(ρ_grain − ρ_g) g H` from the grains' mass, ρ_grain of the coupler, ρ_g the gas's
/// ambient density and g the grains' gravity, all read from the scene. Passes since session 31,
/// when the scene became a 14 cm column with its probes more than a kernel from every face,
/// the gas's artificial viscosity (α = 1, β = 0) and 0.5 ms windows (see the scene's header):
/// drop at lift-off 80.7 Pa (1.007), the grains' force there 79.1 Pa (0.987), 53 frames
/// lifted; the 10 cm column before it read 0.90 of the weight with the same damping and window.
/// In the default suite since session 31 (about 3 min: 174 s with one other job beside it).
/// The history below is the 10 cm column's.
/// Session 10: the inlet ramps from 0 to 0.08 m/s over 0.1 s and the check reads the drop at
/// lift-off instead of its mean after it (a rigid bed pushed past the threshold keeps
/// accelerating, `M a/A` 20–33 Pa, so that mean is not the weight; see `gas::fluidisation`).
/// Measured: lift-off 0.0705 s, drop 67.4 Pa against 80.2 (0.841), the grains' force 79.7 Pa
/// (0.994); with `GRAINFLOW_GAS_OVERRIDES="actors[0].params.pressure_gradient=corrected;actors[0].params.shifting=0.05"`
/// 80.8 Pa (1.007), force 78.3 Pa, but `darcy_pressure_gradient` fails with those options.
/// Earlier (step inlet at 0.08 m/s, mean drop after lift-off): session 6 64.0 Pa (−20 %);
/// session 7 (`fluidisation_momentum_budget`): the column between the probes balances its
/// momentum to 0.3 Pa, the grains get 82.3 Pa while the probes read 63.2 Pa, so the gap is in
/// the particles' pressure at the probes, not in the flow (see README, gas 3); session 9: the
/// window-mean pair force is 17–20 % above its window-end value (the porosity is frozen at the
/// window start), which 0.2 ms windows or `porosity_advection` remove, but at lift-off they
/// read 0.71 and 1.00 (noisy: 0.84–1.10 over 5–20 frames) of the weight.
#[test]
fn fluidisation_threshold() {
    let _log = log_from_env();
    let f = gas::fluidisation(gas::FLUIDISATION_END, &extra_overrides()).unwrap();
    println!("{f:?}");
    assert!((f.lift_off_force / f.weight - 1.0).abs() < 0.05, "{f:?}");
    assert!((f.lift_off_dp / f.weight - 1.0).abs() < 0.05, "{f:?}");
    assert!(f.resting_max_dp < 1.05 * f.weight, "{f:?}");
    assert!(f.frames_lifted >= 20, "lifted too briefly: {f:?}");
}

/// A gas-filled bed at rest under ambient pressure holds it: every probe (in the bed, across
/// its surface, in the free gas above) within BED_REST_TOL of 600 Pa at every window from t = 0.
#[test]
fn bed_at_rest_holds_the_ambient_pressure() {
    let (worst, first) = gas::bed_rest(0.02).unwrap();
    assert!(first < 1e-9, "t = 0 frame: {first:e}");
    assert!(
        worst < gas::BED_REST_TOL,
        "worst deviation {worst:e} of ambient"
    );
}

/// Near the switch porosity the drag coefficient follows its inputs smoothly: gas entering a
/// bed crosses ε = 0.38 in its surface; with the default blend (0.37–0.39) no window-to-window
/// change of ln K at a particle in the band exceeds what the law's smooth dependence explains
/// — the slip and density part `Δ_s` at the old ε (from the particle's recorded slip
/// `|v_g − u|` and intrinsic density) plus `L |Δε|` — by more than SWITCH_MAX_EXCESS; with the
/// plain jump the same run exceeds it tenfold (the measure detects a jump). Session 6
/// (`gas_darcy` with the sparse pores' gas, 108 crossings): blend −1.5e-3, jump 0.90; the
/// session-5 measure without the slip part, |Δ ln K| − L|Δε|, reads 2.0e-2 (fails 1e-2) and
/// the slip part alone reaches 2.7e-2: the slip dependence of the dusty law
/// (Schiller–Naumann) was what it counted, confirmed per particle (the recorded inputs
/// reproduce the coupler's K exactly, `max_law_mismatch` 0). The same holds in the session-5
/// configuration (`drag_at_the_switch_with_light_pore_particles`).
#[test]
#[ignore = "run time about 45 s under load; passes: blend -1.5e-3 (limit 1e-2), jump 0.90"]
fn drag_at_the_switch_porosity_does_not_chatter() {
    let blend = gas::switch_chatter(0.02, gas::SWITCH_END, &[]).unwrap();
    let jump = gas::switch_chatter(0.0, gas::SWITCH_END, &[]).unwrap();
    println!("blend {blend:?}\njump {jump:?}");
    assert!(
        blend.crossings > 0 && jump.crossings > 0,
        "{blend:?} {jump:?}"
    );
    assert!(blend.max_excess < gas::SWITCH_MAX_EXCESS, "{blend:?}");
    assert!(jump.max_excess > 10.0 * gas::SWITCH_MAX_EXCESS, "{jump:?}");
}

/// The session-5 configuration of the same scene (light pores' particles on the ambient lattice,
/// h = 1.3 Δx, the coupler's pore pressure and its default kernel), where the ε-only measure
/// failed (6.3e-2 as |ΔK|/K; 3.3e-2 as |Δ ln K|, 252 crossings): the slip part reaches 0.17
/// there (slip changes up to 0.26 m/s per window), and with it taken out the blend passes,
/// −3.6e-2.
#[test]
#[ignore = "run time about 25 s; passes: -3.6e-2 (the eps-only measure 3.3e-2)"]
fn drag_at_the_switch_with_light_pore_particles() {
    let light = [
        "actors[0].params.porous_fill=light",
        "actors[0].params.smoothing_length_factor=1.3",
        "actors[0].params.pore_pressure=false",
        "couplers[0].params.pore_pressure=true",
        "couplers[0].params.smoothing_length=null",
    ];
    let blend = gas::switch_chatter(0.02, gas::SWITCH_END, &light).unwrap();
    println!("blend {blend:?}");
    assert!(blend.crossings > 0, "{blend:?}");
    assert!(blend.max_excess < gas::SWITCH_MAX_EXCESS, "{blend:?}");
}

/// The extreme cases run or stop with an instability diagnostic; none fails otherwise.
/// Session 7: all four (k = 1e-12, jet 300 m/s, bare substrate, switch porosity) ran to 3 ms.
#[test]
#[ignore = "about 7 min under load; passes: all four ran to 3 ms"]
fn extreme_cases_never_fail_silently() {
    for (name, r, wall) in gas::extremes(3e-3) {
        println!("{name}: {r:?} ({wall:.0} s)");
        if let Err(e) = &r {
            assert!(!e.starts_with("FAILED"), "{name}: {e}");
        }
    }
}

/// The plume scene runs under the scheduler (a few windows here) and its pictures show the bed:
/// in the sand side view the pixel row at mid-bed height is painted and the row near the top of
/// the domain (gas only) is white.
#[test]
fn plume_runs_and_pictures_show_the_bed() {
    let dir = std::env::temp_dir().join(format!("grainflow-plume-{}", std::process::id()));
    let out = dir.join("plume.h5");
    let s = gas::run_text(
        gas::PLUME_COARSE,
        "rocket_plume_coarse",
        &["schedule.end_time=2.0e-5".into()],
        Some(&out),
    )
    .unwrap();
    assert!(s.windows >= 1);
    let files = gas::plume_pictures(&out, &dir, &[0.0]).unwrap();
    let sand = std::fs::read(&files[0]).unwrap();
    assert_eq!(&sand[1..4], b"PNG");
    // Decode our own stored-deflate PNG: 500 × 360 RGB, rows of 1 + 1500 bytes after the zlib
    // header and the 5-byte stored-block headers.
    let idat = sand.windows(4).position(|w| w == b"IDAT").unwrap() + 4;
    let mut raw = Vec::new();
    let mut i = idat + 2;
    loop {
        let last = sand[i] & 1 == 1;
        let n = u16::from_le_bytes([sand[i + 1], sand[i + 2]]) as usize;
        raw.extend_from_slice(&sand[i + 5..i + 5 + n]);
        i += 5 + n;
        if last {
            break;
        }
    }
    let row = |z: f64| {
        let j = ((1.0 - z / 0.36) * 360.0) as usize;
        &raw[j * 1501 + 1..(j + 1) * 1501]
    };
    assert!(
        row(0.12).iter().any(|&b| b != 255),
        "mid-bed row is painted"
    );
    assert!(row(0.33).iter().all(|&b| b == 255), "gas-only row is white");
}

/// Diagnostic (session 7), not a check: the gas momentum budget between the fluidisation
/// scene's probes and the exact mass flux through planes (particle crossings), every frame and
/// averaged over 10 ms blocks. Prints only. About 2.5 min under load (session 7: the two budgets
/// 284 s together). Extra overrides (`;`-separated) from `GRAINFLOW_GAS_OVERRIDES`. Session 9
/// columns: `dp_pairs` (the pair pressure force's momentum flux across the probe planes, top
/// minus bottom, at the frames), `dp_particles` (the same force summed over the column's
/// particles: equal to it) and `dp_impulse` (its window mean, from the impulse over the last
/// window: equal to `f_bed` where the gas column is steady).
#[test]
#[ignore = "diagnostic, prints the budget; about 2.5 min under load"]
fn fluidisation_momentum_budget() {
    // Planes: below the bed (2 cm, the lower probe), the bed's lower face, its middle, its
    // upper face, above it (12 cm, the upper probe).
    let planes = [0.02, 0.04, 0.065, 0.09, 0.12];
    let rows = gas::momentum_budget(
        gas::FLUIDISATION,
        "gas_fluidisation",
        gas::FLUIDISATION_END,
        &extra_overrides(),
        (0, 1),
        &planes,
    )
    .unwrap();
    print_budget(&rows, &planes);
}

/// Diagnostic (session 7): the same budget in the Darcy scene between its free-gas probes
/// (1 cm and 8 cm). About 2.5 min under load.
#[test]
#[ignore = "diagnostic, prints the budget; about 2.5 min under load"]
fn darcy_momentum_budget() {
    let planes = [0.01, 0.02, 0.045, 0.07, 0.08];
    let rows = gas::momentum_budget(
        gas::DARCY,
        "gas_darcy",
        0.3,
        &extra_overrides(),
        (4, 3),
        &planes,
    )
    .unwrap();
    print_budget(&rows, &planes);
}

/// With `RUST_LOG` set (e.g. `RUST_LOG=info`), the runs' logs on stderr: the fluidisation check
/// prints its frames (time, drop, grains' force, lift) at info level.
fn log_from_env() -> Option<grainflow_runtime::trace::TraceGuard> {
    std::env::var_os("RUST_LOG").map(|_| grainflow_runtime::trace::init("warn", None, "info"))
}

/// Extra scene overrides for the diagnostics and the Darcy and fluidisation checks (to measure an
/// option on them), `;`-separated in `GRAINFLOW_GAS_OVERRIDES`; empty by default.
fn extra_overrides() -> Vec<&'static str> {
    let s = std::env::var("GRAINFLOW_GAS_OVERRIDES").unwrap_or_default();
    let s: &'static str = Box::leak(s.into_boxed_str());
    s.split(';').filter(|o| !o.trim().is_empty()).collect()
}

fn print_budget(rows: &[gas::BudgetFrame], planes: &[f64]) {
    println!("planes {planes:?}");
    println!("t  dp_probe  f_bed  dP/dt  j_in  gas_weight  dp_budget | flux/inlet");
    for r in rows {
        println!(
            "{:.3} {:8.2} {:8.2} {:8.2} {:8.3} {:8.3} {:8.2} | {:?}",
            r.t,
            r.dp_probe,
            r.f_bed,
            r.dpdt,
            r.j_in,
            r.weight_gas,
            r.dp_budget,
            r.flux
                .iter()
                .map(|f| (f * 100.0).round() / 100.0)
                .collect::<Vec<_>>()
        );
    }
    let end = rows.last().map_or(0.0, |r| r.t);
    let mut t0 = 0.0;
    while t0 < end - 1e-9 {
        let m = gas::budget_means(rows, t0 + 1e-9, t0 + 0.01 + 1e-9);
        println!(
            "mean {:.3}-{:.3}: dp_probe {:.2} f_bed {:.2} dP/dt {:.2} j_in {:.3} gas_weight {:.3} dp_budget {:.2} dp_pairs {:.2} dp_particles {:.2} dp_impulse {:.2} | flux {:?}",
            t0,
            t0 + 0.01,
            m.dp_probe,
            m.f_bed,
            m.dpdt,
            m.j_in,
            m.weight_gas,
            m.dp_budget,
            m.dp_pairs,
            m.dp_particles,
            m.dp_impulse,
            m.flux.iter().map(|f| (f * 1000.0).round() / 1000.0).collect::<Vec<_>>()
        );
        t0 += 0.01;
    }
}

/// Diagnostic (session 7): time-averaged z profiles (2.5 mm bins) of the Darcy scene over
/// 0.1–0.3 s and of the fluidisation scene over 0.04–0.12 s (one of them with
/// `GRAINFLOW_GAS_PROFILE_SCENE`): particle count, bulk density,
/// pressure, intrinsic density, porosity, and the force per area the grains receive from each
/// bin. Prints only. About 5 min under load (session 7: 298 s for both).
#[test]
#[ignore = "diagnostic, prints profiles; about 5 min under load"]
fn gas_profiles() {
    for (text, name, end, span) in [
        (gas::DARCY, "gas_darcy", 0.3, (0.1, 0.3)),
        (gas::FLUIDISATION, "gas_fluidisation", 0.12, (0.04, 0.12)),
    ] {
        // `GRAINFLOW_GAS_PROFILE_SCENE` picks one of the two scenes by name.
        if std::env::var("GRAINFLOW_GAS_PROFILE_SCENE").is_ok_and(|s| s != name) {
            continue;
        }
        let bins = gas::gas_profile(text, name, end, &extra_overrides(), span, 0.0025).unwrap();
        println!("{name} {span:?}\n z(mm) count bulk_rho p intrinsic eps grain_force cumulative pair_stress");
        let mut cum = 0.0;
        for b in &bins {
            cum += b.grain_force;
            println!(
                "{:6.2} {:6.1} {:7.4} {:9.2} {:7.4} {:6.3} {:8.3} {:8.3} {:8.2}",
                b.z * 1e3,
                b.count,
                b.bulk_density,
                b.pressure,
                b.intrinsic,
                b.porosity,
                b.grain_force,
                cum,
                b.stress
            );
        }
    }
}
