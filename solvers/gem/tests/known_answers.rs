//! Known-answer problems (ch. 2.4.1 style): "measured" stresses generated from the true forces by
//! eq. 2.7, inference checked with the relative error of eq. 2.15.

use grainflow_gem::scenes::{self, LatticeLoads};
use grainflow_gem::*;
use grainflow_runtime::Body;

/// Noiseless inference must recover the forces to eq. 2.15 error ≤ 1e-6 (issue 5, validation 1).
const NOISELESS_TOL: f64 = 1e-6;

fn solve(case: &scenes::Case, form: Formulation) -> Inference {
    let opts = Options::new(form, case.friction);
    let inf = infer(&case.measurement, &opts).expect("valid input");
    assert_eq!(inf.status, Status::Solved, "{:?}", inf.status);
    inf
}

fn err(case: &scenes::Case, inf: &Inference) -> f64 {
    let e = relative_error(&inf.forces, &case.truth);
    println!(
        "  eq2.15 error {e:.3e}  iters {}  solve {:.4}s",
        inf.iterations, inf.solve_s
    );
    e
}

const COULOMB: Friction = Friction::Coulomb {
    particle: 0.5,
    wall: 0.5,
};

fn uniform_2d(nx: usize, ny: usize, px: f64, py: f64, shear: f64) -> scenes::Case {
    let line = move |d: usize, _: [usize; 3]| if d == 0 { px } else { py };
    let mut s = [[0.0; 3]; 3];
    s[0][1] = shear;
    s[1][0] = shear;
    let loads = LatticeLoads {
        line: &line,
        shear: s,
    };
    scenes::lattice(
        Dim::Two,
        [nx, ny, 1],
        2e-3,
        1000.0,
        &loads,
        &[(1, [false, true, false])],
        COULOMB,
    )
}

#[test]
fn disk_between_walls_static() {
    let case = scenes::disk_between_walls(3e-3, 250.0);
    let inf = solve(&case, Formulation::Static);
    assert!(err(&case, &inf) <= NOISELESS_TOL);
    // The top wall carries the load: force on wall 1 is +250 N in y (within 1e-6 relative).
    let m = &case.measurement;
    let s = Session::new(m, &Options::new(Formulation::Static, case.friction)).unwrap();
    let fw = s.validated().wall_force(&inf.forces, 1);
    assert!((fw[1] - 250.0).abs() <= 250.0 * 1e-6, "{fw:?}");
}

/// Rank of a dense matrix by Gaussian elimination with full pivoting (pivots below `tol` of the
/// largest entry end it): an independent reference for the sparse rank test.
#[allow(clippy::needless_range_loop)]
fn dense_rank(mut a: Vec<Vec<f64>>, tol: f64) -> usize {
    let (m, n) = (a.len(), a[0].len());
    let amax = a.iter().flatten().fold(0.0f64, |x, y| x.max(y.abs()));
    let mut rank = 0;
    for k in 0..m.min(n) {
        let (mut pi, mut pj, mut best) = (k, k, 0.0);
        for i in k..m {
            for j in k..n {
                if a[i][j].abs() > best {
                    (pi, pj, best) = (i, j, a[i][j].abs());
                }
            }
        }
        if best <= tol * amax {
            break;
        }
        a.swap(k, pi);
        for row in a.iter_mut() {
            row.swap(k, pj);
        }
        for i in k + 1..m {
            let f = a[i][k] / a[k][k];
            for j in k..n {
                a[i][j] -= f * a[k][j];
            }
        }
        rank += 1;
    }
    rank
}

#[allow(clippy::needless_range_loop)]
fn dense(mat: &clarabel::algebra::CscMatrix<f64>, scale: f64, out: &mut Vec<Vec<f64>>) {
    let base = out.len();
    out.extend((0..mat.m).map(|_| vec![0.0; mat.n]));
    for j in 0..mat.n {
        for p in mat.colptr[j]..mat.colptr[j + 1] {
            out[base + mat.rowval[p]][j] = mat.nzval[p] * scale;
        }
    }
}

#[test]
fn regular_square_lattice_is_not_unique_but_fits() {
    // σ_xx ≠ σ_yy plus shear. A regular square lattice has self-stress patterns in
    // N(K_s) ∩ N(K_m) (ch. 2.3.1), so eq. 2.13 has many minimisers. The rank test reports it
    // ill-posed with the rank of [K_s; K_m] (checked against a dense elimination); without the
    // test, the solver's minimiser must fit the data (relative stress residual ≤ 1e-6,
    // equilibrium ≤ 1e-6 of the force scale) and be admissible, though it need not be the truth.
    let case = uniform_2d(6, 5, 120.0, 200.0, 30.0);
    let opts = Options::new(Formulation::Static, case.friction);
    let inf = infer(&case.measurement, &opts).unwrap();
    let s = Session::new(&case.measurement, &opts).unwrap();
    let ops = s.operators();
    let mut a = Vec::new();
    dense(&ops.ks, 1.0 / 2e-3, &mut a);
    dense(&ops.km, 1.0, &mut a);
    let rank = dense_rank(a, 1e-10);
    println!(
        "  dense rank {rank} of {} columns; {:?}",
        ops.ks.n, inf.status
    );
    assert!(rank < ops.ks.n);
    assert_eq!(
        inf.status,
        Status::IllPosed {
            reason: IllPosedReason::TooFewIndependentRows {
                rows: rank,
                unknowns: ops.ks.n
            }
        }
    );
    assert!(inf.status.to_string().contains("too few independent rows"));
    let mut no_rank = opts.clone();
    no_rank.settings.rank_check = false;
    let inf = infer(&case.measurement, &no_rank).unwrap();
    assert_eq!(inf.status, Status::Solved);
    let bs = &ops.bs;
    let bnorm = bs.iter().map(|x| x * x).sum::<f64>().sqrt();
    println!(
        "  stress residual {:.3e} (‖b_s‖ {bnorm:.3e}), momentum {:.3e}, eq2.15 vs truth {:.3e}",
        inf.stress_residual,
        inf.momentum_residual,
        relative_error(&inf.forces, &case.truth)
    );
    assert!(inf.stress_residual <= 1e-6 * bnorm);
    assert!(inf.momentum_residual <= 1e-6 * 200.0);
    assert!(inf.constraint_violation >= -1e-8 * 200.0);
}

/// The disordered packings of the other tests have full rank: the sparse test agrees with the
/// dense elimination (2D 8×6 and 3D 4×4×3).
#[test]
fn disordered_packings_have_full_rank() {
    for (dim, n) in [(Dim::Two, [8, 6, 1]), (Dim::Three, [4, 4, 3])] {
        let case = scenes::disordered_static(dim, n, 2e-3, 0.3, 100.0, 1, &[]).unwrap();
        let opts = Options::new(Formulation::Static, case.friction);
        let s = Session::new(&case.measurement, &opts).unwrap();
        let ops = s.operators();
        let mut a = Vec::new();
        dense(&ops.ks, 1.0 / 2e-3, &mut a);
        dense(&ops.km, 1.0, &mut a);
        assert_eq!(dense_rank(a, 1e-10), ops.ks.n, "{dim:?}");
        assert_eq!(solve(&case, Formulation::Static).status, Status::Solved);
    }
}

#[test]
fn disordered_2d_static_coulomb_and_normal_only() {
    let case = scenes::disordered_static(Dim::Two, [8, 6, 1], 2e-3, 0.3, 100.0, 1, &[])
        .expect("admissible truth");
    let inf = solve(&case, Formulation::Static);
    assert!(err(&case, &inf) <= NOISELESS_TOL);
    assert!(inf.constraint_violation >= -1e-8 * 200.0);
    // Normal-only variant (ch. 2.3.1): same answer on noiseless data.
    let opts = Options::new(Formulation::Static, Friction::NormalOnly);
    let inf = infer(&case.measurement, &opts).unwrap();
    assert_eq!(inf.status, Status::Solved);
    assert!(err(&case, &inf) <= NOISELESS_TOL);
}

#[test]
fn disordered_3d_static_friction_cones() {
    let case = scenes::disordered_static(Dim::Three, [4, 4, 3], 1e-3, 0.3, 100.0, 2, &[])
        .expect("admissible truth");
    let inf = solve(&case, Formulation::Static);
    assert!(err(&case, &inf) <= NOISELESS_TOL);
    assert!(inf.constraint_violation >= -1e-8 * 200.0);
}

#[test]
fn global_origin_matches_centre_origin() {
    // Eqs. 3.8–3.9 / 3.15–3.16 literally (global origin) on dynamic data: same forces.
    let case = scenes::random_lattice(Dim::Two, [4, 3, 1], 2e-3, 1000.0, 100.0, 0.5, 11);
    let mut opts = Options::new(Formulation::Static, case.friction);
    opts.origin = BranchOrigin::Global;
    let inf = infer(&case.measurement, &opts).unwrap();
    assert_eq!(inf.status, Status::Solved);
    assert!(err(&case, &inf) <= NOISELESS_TOL);
}

#[test]
fn block_on_incline_feasible_and_mu_too_small() {
    // tan θ = 0.3: the truth needs μ ≥ 0.3/0.7 = 0.43; any split needs μ ≥ 0.3.
    let theta = 0.3f64.atan();
    let case = scenes::block_on_incline(5e-3, 0.2, theta, 9.81);
    let ok = Friction::Coulomb {
        particle: 0.5,
        wall: 0.5,
    };
    let inf = infer(&case.measurement, &Options::new(Formulation::Static, ok)).unwrap();
    assert_eq!(inf.status, Status::Solved);
    assert!(err(&case, &inf) <= NOISELESS_TOL);
    let small = Friction::Coulomb {
        particle: 0.2,
        wall: 0.2,
    };
    let inf = infer(&case.measurement, &Options::new(Formulation::Static, small)).unwrap();
    assert_eq!(
        inf.status,
        Status::IllPosed {
            reason: IllPosedReason::MuTooSmall
        }
    );
}

#[test]
fn too_few_rows_and_singular_geometry() {
    // One disk with four wall contacts: 8 unknowns, 6 rows.
    let mut case = scenes::disk_between_walls(3e-3, 100.0);
    let m = &mut case.measurement;
    let extra = |a: u32, p: [f64; 3], n: [f64; 3]| ContactMeasurement {
        a: Body::Wall(a),
        b: Body::Particle(0),
        point: p,
        normal: n,
        tangent: [-n[1], n[0], 0.0],
    };
    m.contacts
        .push(extra(2, [-3e-3, 0.0, 0.0], [1.0, 0.0, 0.0]));
    m.contacts
        .push(extra(3, [3e-3, 0.0, 0.0], [-1.0, 0.0, 0.0]));
    let inf = infer(m, &Options::new(Formulation::Static, COULOMB)).unwrap();
    assert_eq!(
        inf.status,
        Status::IllPosed {
            reason: IllPosedReason::TooFewIndependentRows {
                rows: 6,
                unknowns: 8
            }
        }
    );
    // A contact point at the particle centre.
    let mut case = scenes::disk_between_walls(3e-3, 100.0);
    case.measurement.contacts[0].point = [0.0, 0.0, 0.0];
    let inf = infer(
        &case.measurement,
        &Options::new(Formulation::Static, COULOMB),
    )
    .unwrap();
    assert_eq!(
        inf.status,
        Status::IllPosed {
            reason: IllPosedReason::SingularGeometry { contact: 0 }
        }
    );
}

#[test]
fn input_errors_are_reported() {
    let base = scenes::disk_between_walls(3e-3, 100.0).measurement;
    let opts = Options::new(Formulation::Static, COULOMB);
    let mut m = base.clone();
    m.contacts[1].a = Body::Particle(42);
    assert_eq!(
        infer(&m, &opts).unwrap_err(),
        GemError::Input(InputError::MissingParticle { contact: 1, id: 42 })
    );
    let mut m = base.clone();
    m.contacts[0].normal = [0.0, 1.1, 0.0];
    assert!(matches!(
        infer(&m, &opts).unwrap_err(),
        GemError::Input(InputError::NonUnitNormal { contact: 0, .. })
    ));
    let mut m = base.clone();
    m.particles[0].stress[4] = f64::NAN;
    assert!(matches!(
        infer(&m, &opts).unwrap_err(),
        GemError::Input(InputError::NonFinite { .. })
    ));
    let mut m = base.clone();
    m.contacts[0].tangent = [0.0, 1.0, 0.0];
    assert!(matches!(
        infer(&m, &opts).unwrap_err(),
        GemError::Input(InputError::TangentNotOrthogonal { contact: 0, .. })
    ));
    let mut m = base.clone();
    m.contacts[0].b = Body::Wall(5);
    assert_eq!(
        infer(&m, &opts).unwrap_err(),
        GemError::Input(InputError::WallWallContact { contact: 0 })
    );
    let mut m = base.clone();
    m.particles[0].stress[0] = 1e300;
    m.particles[0].volume = 1e300;
    assert!(matches!(
        infer(&m, &opts).unwrap_err(),
        GemError::Input(InputError::NonFinite { .. })
    ));
    let mut bad = opts.clone();
    bad.settings.tol_feas = -1.0;
    assert!(matches!(
        infer(&base, &bad).unwrap_err(),
        GemError::Settings(_)
    ));
    let bad = Options::new(
        Formulation::Tikhonov {
            lambda: f64::NAN,
            form: NormForm::Squared,
        },
        COULOMB,
    );
    assert!(matches!(
        infer(&base, &bad).unwrap_err(),
        GemError::Settings(_)
    ));
}

#[test]
fn dynamic_random_forces_2d_and_3d() {
    // Exact accelerations, noiseless: eq. 2.13 with the eq. 3.9 right-hand side as equality, and
    // eq. 3.18 at the knee of a 12-point sweep, both squared and plain norms.
    for (dim, n) in [(Dim::Two, [5, 4, 1]), (Dim::Three, [4, 4, 3])] {
        let case = scenes::random_lattice(dim, n, 2e-3, 1000.0, 100.0, 0.5, 3);
        println!("{dim:?} static+b_m");
        let inf = solve(&case, Formulation::Static);
        assert!(err(&case, &inf) <= NOISELESS_TOL);
        for form in [NormForm::Squared, NormForm::Plain] {
            let opts = Options::new(Formulation::Dynamic { lambda: 1.0, form }, case.friction);
            let front = pareto_front(&case.measurement, &opts, 1e-2, 1e2, 12).unwrap();
            let knee = front.knee_inference.expect("a solved point");
            println!(
                "{dim:?} dynamic {form:?} knee λ={}",
                front.points[front.knee.unwrap()].lambda
            );
            assert!(err(&case, &knee) <= NOISELESS_TOL);
        }
    }
}

#[test]
fn local_inference_on_six_particles() {
    // Ch. 2.4.3: the six particles' own fabric and stresses only; contacts to outside particles
    // act like walls. Noiseless: eq. 2.15 error ≤ 1e-6 on the local contacts.
    let case = scenes::disordered_static(Dim::Two, [8, 6, 1], 2e-3, 0.3, 100.0, 1, &[])
        .expect("admissible truth");
    let local = scenes::local(&case, &[20, 21, 22, 28, 29, 30]).expect("ids exist");
    assert_eq!(local.measurement.particles.len(), 6);
    println!("local: {} contacts", local.measurement.contacts.len());
    let inf = solve(&local, Formulation::Static);
    assert!(err(&local, &inf) <= NOISELESS_TOL);
}

/// Contacts of a local region with particles outside it are particle–particle contacts: they
/// take `mu_particle`, not `mu_wall`, although the outside particle enters like a wall. With
/// frictionless real walls (`wall: 0`) and the truth's tangential forces at the region's boundary,
/// taking `mu_wall` there would force `f_t = 0` and the eq. 2.15 error would be of order 0.1.
#[test]
fn local_boundary_contacts_take_particle_friction() {
    let case = scenes::disordered_static(Dim::Two, [8, 6, 1], 2e-3, 0.3, 100.0, 1, &[])
        .expect("admissible truth");
    let mut local = scenes::local(&case, &[20, 21, 22, 28, 29, 30]).expect("ids exist");
    let Friction::Coulomb { particle, .. } = case.friction else {
        panic!("the case is frictional")
    };
    local.friction = Friction::Coulomb {
        particle,
        wall: 0.0,
    };
    // The region touches no real wall; its boundary contacts carry tangential force.
    let m = &local.measurement;
    assert!(m.contacts.iter().all(|c| ![c.a, c.b]
        .iter()
        .any(|b| matches!(b, Body::Wall(w) if *w < LOCAL_WALL_BASE))));
    let ft_max = (0..m.contacts.len())
        .map(|c| local.truth[2 * c + 1].abs())
        .fold(0.0, f64::max);
    assert!(ft_max > 1.0, "tangential truth {ft_max}");
    let inf = solve(&local, Formulation::Static);
    assert!(err(&local, &inf) <= NOISELESS_TOL);
}

#[test]
fn validation_lines_pass() {
    for l in validation(true) {
        println!("{l}");
        assert!(l.pass, "{l}");
    }
}

/// Eq. 2.1 on a regular lattice with uniform loads (H = 120 N, V = 200 N, shear G = 30 N,
/// r = 2 mm, 6 × 5 particles) without wall contacts, as the thesis computes it:
/// `⟨σ_11⟩ = −H (n_x − 1)/(2 r n_x)`, `⟨σ_22⟩ = −V (n_y − 1)/(2 r n_y)`,
/// `⟨σ_12⟩ = −G [(n_x − 1) n_y + n_x (n_y − 1)] r / Ω` (relative 1e-12); with wall contacts
/// `Ω ⟨σ⟩ = Σ_p Ω_p σ̄_p` exactly (relative 1e-12) on the disordered packing.
#[test]
fn macro_stress_eq_2_1() {
    use grainflow_gem::analysis::macro_stress;
    let (nx, ny, r, h, v, g) = (6usize, 5usize, 2e-3, 120.0, 200.0, 30.0);
    let case = uniform_2d(nx, ny, h, v, g);
    let m = &case.measurement;
    let val = m.validate().unwrap();
    let omega = 4.0 * r * r * (nx * ny) as f64;
    let s = macro_stress(&val, &case.truth, omega, false);
    let (fx, fy) = (nx as f64, ny as f64);
    let want = [
        -h * (fx - 1.0) / (2.0 * r * fx),
        -v * (fy - 1.0) / (2.0 * r * fy),
        -g * ((fx - 1.0) * fy + fx * (fy - 1.0)) * r / omega,
    ];
    // The lattice's shear force on b is +G along the other axis (see scenes::lattice); the
    // tangential part of f ⊗ d gives −r G per contact.
    for (got, want) in [s[0], s[4], s[1]].into_iter().zip(want) {
        println!("  ⟨σ⟩ {got:.6e} vs {want:.6e}");
        assert!((got - want).abs() <= 1e-12 * want.abs());
    }
    let case = scenes::disordered_static(Dim::Two, [8, 6, 1], 2e-3, 0.3, 100.0, 1, &[]).unwrap();
    let m = &case.measurement;
    let val = m.validate().unwrap();
    let s = macro_stress(&val, &case.truth, 1.0, true);
    let mut sum = [0.0; 9];
    for p in &m.particles {
        for (acc, x) in sum.iter_mut().zip(p.stress) {
            *acc += p.volume * x;
        }
    }
    for k in [0, 1, 3, 4] {
        assert!(
            (s[k] - sum[k]).abs() <= 1e-12 * sum[0].abs().max(sum[4].abs()),
            "{k}: {} {}",
            s[k],
            sum[k]
        );
    }
}

/// Regular lattices under uniaxial / biaxial / triaxial stress with frictionless contacts
/// (μ = 0): the contact forces are analytic (every line of contacts carries `P = −σ_dd (2r)^{d−1}`,
/// no tangential force), and the frictionless constraints remove the self-stress patterns that
/// make the frictional regular lattice non-unique, so noiseless eq. 2.13 recovers them
/// (eq. 2.15 error ≤ 1e-6).
#[test]
fn frictionless_regular_lattices_recover_analytic_forces() {
    let frictionless = Friction::Coulomb {
        particle: 0.0,
        wall: 0.0,
    };
    let r = 2e-3;
    for (name, dim, n, sig) in [
        ("2d uniaxial", Dim::Two, [6, 5, 1], [0.0f64, -50e3, 0.0]),
        ("2d biaxial", Dim::Two, [6, 5, 1], [-30e3, -50e3, 0.0]),
        ("3d triaxial", Dim::Three, [4, 4, 3], [-20e3, -30e3, -50e3]),
    ] {
        let area = if dim == Dim::Two {
            2.0 * r
        } else {
            4.0 * r * r
        };
        // Uniaxial: a vanishing lateral load keeps every contact in the network (f_n ≥ 0).
        let line = move |d: usize, _: [usize; 3]| (-sig[d] * area).max(1e-9);
        let loads = LatticeLoads {
            line: &line,
            shear: [[0.0; 3]; 3],
        };
        let case = scenes::lattice(dim, n, r, 1000.0, &loads, &[], frictionless);
        let inf = infer(
            &case.measurement,
            &Options::new(Formulation::Static, frictionless),
        )
        .unwrap();
        println!("{name}: {:?} {:?}", inf.status, inf.method);
        assert_eq!(inf.status, Status::Solved);
        assert!(err(&case, &inf) <= NOISELESS_TOL);
    }
}

/// No panics on user input: 300 random corruptions of a valid measurement (NaN/∞/huge values,
/// zero or flipped normals, unknown bodies, removed particles, degenerate geometry) each end in
/// an `Err` or a status; the count of each outcome is printed, and at least one of each kind
/// must occur so the corruptions reach both validation and the solver.
#[test]
fn random_corruptions_never_panic() {
    use grainflow_gem::noise::Rng;
    let base = scenes::disordered_static(Dim::Two, [5, 4, 1], 2e-3, 0.3, 100.0, 7, &[])
        .unwrap()
        .measurement;
    let mut rng = Rng::new(99, 0);
    let (mut errs, mut statuses) = (0, 0);
    for _ in 0..300 {
        let mut m = base.clone();
        let nc = m.contacts.len();
        let np = m.particles.len();
        let c = (rng.next_u64() as usize) % nc;
        let p = (rng.next_u64() as usize) % np;
        let bad = [f64::NAN, f64::INFINITY, 1e300, 0.0, -1.0][(rng.next_u64() % 5) as usize];
        match rng.next_u64() % 9 {
            0 => m.contacts[c].normal = [0.0, 0.0, 0.0],
            1 => m.contacts[c].normal = m.contacts[c].normal.map(|x| -x),
            2 => m.contacts[c].a = Body::Particle(1_000_000),
            3 => m.contacts[c].point = m.particles[p].centre,
            4 => m.particles[p].stress[(rng.next_u64() % 9) as usize] = bad,
            5 => m.particles[p].volume = bad,
            6 => m.particles[p].centre[0] = bad,
            7 => {
                m.particles.remove(p);
            }
            _ => m.contacts[c].tangent = [bad, 0.0, 0.0],
        }
        match infer(&m, &Options::new(Formulation::Static, COULOMB)) {
            Err(_) => errs += 1,
            Ok(_) => statuses += 1,
        }
    }
    println!("errors {errs}, statuses {statuses}");
    assert!(errs > 0 && statuses > 0);
}
