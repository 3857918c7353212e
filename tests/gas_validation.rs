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
    let (drift, took) = gas::momentum_drift(5e-3).unwrap();
    assert!(drift < 1e-12, "drift {drift}");
    assert!(took > 1e-3, "the grains must take momentum: {took}");
}

/// Darcy: pressure gradient in a fixed bed against μ q / k within 2 %. Does not pass yet: the
/// profile inside the bed is linear and quasi-steady from 0.1 s on, but its slope is
/// 346–412 Pa/m (−18 to −31 %, fluctuating as lattice layers enter at the inlet and leave at the
/// outlet) against 499 Pa/m; 384 Pa/m at 0.2 s.
#[test]
#[ignore = "about 2 min; fails: measured 384 Pa/m vs Darcy 499 Pa/m at 0.2 s"]
fn darcy_pressure_gradient() {
    let (m, r) = gas::darcy(0.2).unwrap();
    assert!(
        (m / r - 1.0).abs() < 0.02,
        "measured {m} Pa/m, Darcy {r} Pa/m"
    );
}

/// Fluidisation: pressure drop at lift-off against the bed weight per area within 5 %.
/// Fragile: measured +1.4 % (64.9 Pa) with an earlier build whose partner-mass sum rounded
/// differently (`m_s · (V_g W / Σ V W)` against `(m_s V_g W)/Σ V W`), −21 % (50.2 Pa) now,
/// bit-identical with neighbour-list skins 0.2 Δx and 0.39 Δx: the lift-off frame is sensitive to
/// round-off, i.e. set by a pressure transient of the noisy SPH gas, not by the steady drop. Open.
#[test]
#[ignore = "about 6 min under load; fails now: Δp 50.2 Pa vs weight 64.0 Pa (64.9 Pa with an earlier rounding)"]
fn fluidisation_threshold() {
    let (m, r) = gas::fluidisation(0.12).unwrap();
    assert!((m / r - 1.0).abs() < 0.05, "Δp {m} Pa vs weight {r} Pa");
}

/// The extreme cases run or stop with an instability diagnostic; none fails otherwise.
#[test]
#[ignore = "about 4 min"]
fn extreme_cases_never_fail_silently() {
    for (name, r, _) in gas::extremes(3e-3) {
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
