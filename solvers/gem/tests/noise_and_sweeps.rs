//! Eq. 2.16 noise with eq. 2.17 λ selection, the literal eq. 2.14a collapse, and the eq. 3.18
//! Pareto front on noisy data.

use grainflow_gem::noise::apply_stress_noise;
use grainflow_gem::scenes;
use grainflow_gem::*;

const TOP: [(u32, [bool; 3]); 1] = [(3, [false, true, false])];

fn noisy_case(seed: u64) -> (scenes::Case, Measurement) {
    // Wall 3 is the y+ wall of the 2D packing; its vertical force is the eq. 2.17 load cell.
    let case = scenes::disordered_static(Dim::Two, [10, 8, 1], 2e-3, 0.3, 100.0, 100 + seed, &TOP)
        .expect("admissible truth");
    let mut noisy = case.measurement.clone();
    apply_stress_noise(&mut noisy, 0.15, 0.1, seed);
    (case, noisy)
}

/// Issue 5 validation 2: over 10 seeds eq. 2.14 with λ from eq. 2.17 is at least 2× lower than
/// eq. 2.13 (thesis: 0.154 → 0.053); every inferred force satisfies B f ≥ −1e-8 max|f|. Eq. 2.13
/// cannot remove the 15 % bias (its constraints are homogeneous, so `f` scales with `b_s`): its
/// mean error must be at least 0.15. Measured on this 80-particle packing: eq. 2.13 0.217 ± 0.021,
/// eq. 2.14 0.085 ± 0.006 (the thesis' 58-particle packing gave 0.154 and 0.053).
#[test]
fn tikhonov_with_boundary_lambda_beats_static_under_noise() {
    let (mut es, mut et) = (vec![], vec![]);
    for seed in 0..10 {
        let (case, noisy) = noisy_case(seed);
        let st = infer(&noisy, &Options::new(Formulation::Static, case.friction)).unwrap();
        assert_eq!(st.status, Status::Solved);
        let opts = Options::new(
            Formulation::Tikhonov {
                lambda: 1e-4,
                form: NormForm::Squared,
            },
            case.friction,
        );
        let sel = select_lambda_boundary(&noisy, &opts, 1e-5, 1e-2, 16, 12).unwrap();
        assert_eq!(sel.inference.status, Status::Solved);
        for inf in [&st, &sel.inference] {
            let fmax = inf.forces.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            assert!(
                inf.constraint_violation >= -1e-8 * fmax,
                "{}",
                inf.constraint_violation
            );
        }
        let (e1, e2) = (
            relative_error(&st.forces, &case.truth),
            relative_error(&sel.inference.forces, &case.truth),
        );
        println!(
            "seed {seed}: static {e1:.4}  tikhonov {e2:.4}  λ {:.3e}",
            sel.lambda
        );
        es.push(e1);
        et.push(e2);
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let sd = |v: &[f64]| {
        let m = mean(v);
        (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
    };
    println!(
        "static {:.4} ± {:.4}, tikhonov {:.4} ± {:.4}",
        mean(&es),
        sd(&es),
        mean(&et),
        sd(&et)
    );
    assert!(mean(&es) >= 0.15, "static mean {}", mean(&es));
    assert!(mean(&et) <= 0.5 * mean(&es), "tikhonov mean {}", mean(&et));
}

fn ks_t_b_over_b(m: &Measurement, friction: Friction) -> f64 {
    let s = Session::new(m, &Options::new(Formulation::Static, friction)).unwrap();
    let ops = s.operators();
    let k = &ops.ks;
    let ktb: f64 = (0..k.n)
        .map(|j| {
            (k.colptr[j]..k.colptr[j + 1])
                .map(|p| k.nzval[p] * ops.bs[k.rowval[p]])
                .sum::<f64>()
                .powi(2)
        })
        .sum::<f64>()
        .sqrt();
    ktb / ops.bs.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Eq. 2.14a as printed (plain norms) collapses to f = 0 once λ² exceeds ‖K_sᵀb_s‖/‖b_s‖; the
/// squared default with a vanishing λ reproduces eq. 2.13 (noiseless: eq. 2.15 error ≤ 1e-6).
#[test]
fn literal_tikhonov_collapses_squared_does_not() {
    let case = scenes::disordered_static(Dim::Two, [8, 6, 1], 2e-3, 0.3, 100.0, 1, &[])
        .expect("admissible truth");
    let m = &case.measurement;
    let thr = ks_t_b_over_b(m, case.friction);
    let tnorm = case.truth.iter().map(|x| x * x).sum::<f64>().sqrt();
    let run = |lambda: f64, form: NormForm| {
        let inf = infer(
            m,
            &Options::new(Formulation::Tikhonov { lambda, form }, case.friction),
        )
        .unwrap();
        // At the collapse the optimum sits on the apex of both norm cones, where clarabel may
        // stop at reduced accuracy (`Inaccurate`); the forces are still checked below.
        assert!(inf.status.is_solved(), "{:?}", inf.status);
        println!(
            "  {form:?} λ={lambda:.3e}: {:?}, {} iterations",
            inf.status, inf.iterations
        );
        inf
    };
    let above = run((2.0 * thr).sqrt(), NormForm::Plain);
    let fnorm = above.forces.iter().map(|x| x * x).sum::<f64>().sqrt();
    println!(
        "threshold λ² = {thr:.3e}; plain above: ‖f‖/‖f_true‖ = {:.3e}",
        fnorm / tnorm
    );
    assert!(fnorm <= 1e-6 * tnorm);
    let tiny = run(1e-9, NormForm::Squared);
    let e = relative_error(&tiny.forces, &case.truth);
    println!("squared λ=1e-9: eq2.15 error {e:.3e}");
    assert!(e <= 1e-6);
}

/// Eq. 3.18 on noisy stresses (eq. 2.16, exact accelerations): along the sweep the stress
/// residual must not decrease and the momentum residual must not increase with λ (Pareto
/// optimality; slack 1e-6 relative), and the knee must be an interior point of the front.
#[test]
fn pareto_front_is_monotone_with_interior_knee() {
    let case = scenes::random_lattice(Dim::Two, [8, 6, 1], 2e-3, 1000.0, 100.0, 0.5, 5);
    let mut noisy = case.measurement.clone();
    apply_stress_noise(&mut noisy, 0.0, 0.1, 9);
    let opts = Options::new(
        Formulation::Dynamic {
            lambda: 1.0,
            form: NormForm::Squared,
        },
        case.friction,
    );
    let front = pareto_front(&noisy, &opts, 1e-4, 1e2, 20).unwrap();
    for p in &front.points {
        assert!(p.status.is_solved(), "{:?}", p.status);
        println!(
            "λ {:.3e}  ‖r_s‖ {:.4e}  ‖r_m‖ {:.4e}",
            p.lambda, p.stress_residual, p.momentum_residual
        );
    }
    for w in front.points.windows(2) {
        assert!(w[1].stress_residual >= w[0].stress_residual * (1.0 - 1e-6));
        assert!(w[1].momentum_residual <= w[0].momentum_residual * (1.0 + 1e-6) + 1e-12);
    }
    let k = front.knee.unwrap();
    let knee = front.knee_inference.unwrap();
    println!(
        "knee {k} λ {:.3e}: eq2.15 error {:.4}",
        front.points[k].lambda,
        relative_error(&knee.forces, &case.truth)
    );
    assert!(k > 0 && k + 1 < front.points.len());
}

/// The direct and active-set paths agree with the interior-point method: eq. 3.18 (squared) on
/// noisy stresses at two λ, Tikhonov (unique optimum) with strong shrinkage, and eq. 2.13 on
/// noisy stresses; relative difference of the forces ≤ 1e-6.
#[test]
fn active_set_matches_interior_point() {
    let case = scenes::random_lattice(Dim::Two, [12, 10, 1], 2e-3, 1000.0, 100.0, 0.5, 1);
    let (_, noisy) = noisy_case(3);
    let noisy_friction = noisy_case(3).0.friction;
    let mut noisy_dyn = case.measurement.clone();
    apply_stress_noise(&mut noisy_dyn, 0.0, 0.1, 2);
    let dynamic = |lambda: f64| Formulation::Dynamic {
        lambda,
        form: NormForm::Squared,
    };
    let problems = [
        (&noisy_dyn, case.friction, dynamic(1e-3)),
        (&noisy_dyn, case.friction, dynamic(1.0)),
        (
            &case.measurement,
            case.friction,
            Formulation::Tikhonov {
                lambda: 2e-3,
                form: NormForm::Squared,
            },
        ),
        (
            &case.measurement,
            case.friction,
            Formulation::Tikhonov {
                lambda: 3e-3,
                form: NormForm::Squared,
            },
        ),
        (&noisy, noisy_friction, Formulation::Static),
    ];
    let mut saw_active = false;
    for (m, friction, form) in problems {
        let fast = infer(m, &Options::new(form, friction)).unwrap();
        let mut o = Options::new(form, friction);
        o.settings.direct_first = false;
        let ipm = infer(m, &o).unwrap();
        assert!(fast.status.is_solved() && ipm.status.is_solved());
        let d = relative_error(&fast.forces, &ipm.forces);
        println!(
            "{form:?}: {:?} vs interior point: relative difference {d:.3e}",
            fast.method
        );
        saw_active |= fast.method == Method::ActiveSet;
        assert!(d <= 1e-6);
    }
    assert!(
        saw_active,
        "at least one problem exercises the active-set path"
    );
}

/// A 20-value Tikhonov sweep on one session (the bench's λ range, where the largest values make
/// thousands of rows of `B` active on the big packings): each value answered by the direct or
/// active-set path (warm-started from the previous λ) agrees with the interior-point method at
/// tight tolerances (1e-13; measured differences ≤ 3e-10, while the default 1e-10 interior point
/// itself is 2.5e-6 off at λ = 2.3e-3) to 1e-6 and satisfies `B f ≥ −1e-8 max|f|`; the active-set
/// path answers some of them.
#[test]
fn tikhonov_sweep_active_set_matches_interior_point() {
    let case = scenes::random_lattice(Dim::Two, [24, 24, 1], 2e-3, 1000.0, 100.0, 0.5, 1);
    let form = |lambda: f64| Formulation::Tikhonov {
        lambda,
        form: NormForm::Squared,
    };
    let mut s = Session::new(&case.measurement, &Options::new(form(1e-5), case.friction)).unwrap();
    let mut active = 0;
    for lam in log_space(1e-5, 1e-2, 20) {
        s.set_lambda(lam).unwrap();
        let fast = s.solve();
        assert!(fast.status.is_solved(), "λ = {lam}: {:?}", fast.status);
        let fmax = fast.forces.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        assert!(fast.constraint_violation >= -1e-8 * fmax);
        if fast.method == Method::InteriorPoint {
            continue;
        }
        active += usize::from(fast.method == Method::ActiveSet);
        let mut o = Options::new(form(lam), case.friction);
        o.settings.direct_first = false;
        o.settings.tol_gap_abs = 1e-13;
        o.settings.tol_gap_rel = 1e-13;
        o.settings.tol_feas = 1e-13;
        let ipm = infer(&case.measurement, &o).unwrap();
        let d = relative_error(&fast.forces, &ipm.forces);
        println!(
            "λ {lam:.2e}: {:?}, relative difference {d:.2e}",
            fast.method
        );
        assert!(d <= 1e-6, "λ = {lam}: {d}");
    }
    assert!(active >= 3, "{active} values by the active-set path");
}
