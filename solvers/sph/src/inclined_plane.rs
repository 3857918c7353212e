//! Infinite inclined-plane flow (ch. 5.4.2, Table 5.2; issue 4, check 3).
//!
//! A layer 10 cm long (x, periodic), 15 cm deep (z) on five boundary layers, settles under
//! gravity for `settle` s, then gravity is rotated by θ about y (`tilt`). The thesis's 5 cm
//! periodic width becomes 8 cm here: a periodic axis must be longer than twice the kernel support
//! plus skin (5.3 Δx, so 6 cm would now do; the 8 cm of the first runs is kept so their figures
//! stay comparable); the flow is uniform across it, so the width only sets the particle count.
//! Table 5.2: ρ0 = 1550 kg/m³, μ_l = 0.268, μ_h = 0.577, D* = 20 s⁻¹, c = 0, μ_b = μ (the
//! rate law, `basal_friction` unset), κ = 1e5 Pa, Δx = 1 cm.
//!
//! Diagnostics (ch. 5.4.2): the bulk velocity `v̄_x(t)` (mean over interior particles) every
//! 0.01 s, the bulk acceleration by a backward difference over 0.01 s, fitted from its maximum on
//! with eq. (5.31), `ā = a + (b − a)/(c/t + 1)` (`b`, the late-time acceleration, ≈ 0 for a
//! steady state); the velocity profile in 1 cm height bins from the floor; the Bagnold fit of
//! eq. (5.30), `v_x = v_s + A (h^{3/2} − (h − y)^{3/2})` (the offset `v_s` is the slip; `A`
//! absorbs eq. 5.30's `√(gd)/d^{3/2}`), with its R²; the slip velocity, the mean `v_x` of the
//! bottom-most interior layer.

use crate::diagnostics::{fit_line, velocity_profile};
use crate::granular::SphGranular;
use crate::params::{SphGranularParams, Tilt};
use grainflow_runtime::{CheckLine, ErrorKind, Time};
use std::time::Instant;

/// Table 5.2 parameters at inclination `theta_deg`, layer depth `depth` (m; the thesis's
/// 0.15), tilt at `settle` s.
pub fn incline_params(
    theta_deg: f64,
    dilation: bool,
    settle: f64,
    depth: f64,
) -> SphGranularParams {
    let mut p = SphGranularParams::new(0.01, [0.1, 0.08, 2.0 * depth], [0.1, 0.08, depth]);
    p.periodic = [true, true, false];
    p.walls = Some(vec!["z_lo".into()]);
    p.boundary_layers = 5;
    p.mu_l = 0.268;
    p.mu_h = Some(0.577);
    p.d_star = 20.0;
    p.dilation = dilation;
    let th = theta_deg.to_radians();
    p.tilt = Some(Tilt {
        time: settle,
        gravity: [9.81 * th.sin(), 0.0, -9.81 * th.cos()],
    });
    p
}

/// Eq. (5.31) fitted to `(t, ā)`: for each `c` on a logarithmic grid the model is linear in
/// `(a, b)` (`ā = a (1 − s) + b s`, `s = t/(c + t)`); the least-squares best over the grid.
/// Returns `(a, b, c)`.
pub fn fit_bulk_acceleration(t: &[f64], acc: &[f64]) -> Option<(f64, f64, f64)> {
    let mut best: Option<(f64, (f64, f64, f64))> = None;
    for k in 0..=120 {
        let c = 1e-3 * 10f64.powf(k as f64 / 30.0); // 1e-3 .. 1e1 s
        let (mut s11, mut s12, mut s22, mut r1, mut r2) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (&ti, &ai) in t.iter().zip(acc) {
            let s = ti / (c + ti);
            let (u, w) = (1.0 - s, s);
            s11 += u * u;
            s12 += u * w;
            s22 += w * w;
            r1 += u * ai;
            r2 += w * ai;
        }
        let det = s11 * s22 - s12 * s12;
        if det.abs() < 1e-300 {
            continue;
        }
        let a = (r1 * s22 - r2 * s12) / det;
        let b = (s11 * r2 - s12 * r1) / det;
        let sse: f64 = t
            .iter()
            .zip(acc)
            .map(|(&ti, &ai)| {
                let s = ti / (c + ti);
                (a + (b - a) * s - ai).powi(2)
            })
            .sum();
        if best.is_none_or(|(e, _)| sse < e) {
            best = Some((sse, (a, b, c)));
        }
    }
    best.map(|(_, p)| p)
}

/// Result of one inclined-plane run.
#[derive(Clone, Debug)]
pub struct Incline {
    pub theta_deg: f64,
    pub dilation: bool,
    /// `(t − t_tilt, v̄_x)` every 0.01 s after the tilt.
    pub bulk_velocity: Vec<(f64, f64)>,
    /// Eq. (5.31) parameters `(a, b, c)` fitted from the maximum acceleration on.
    pub fit: Option<(f64, f64, f64)>,
    /// `(height above the floor, mean v_x, count)` in 1 cm bins at the end.
    pub profile: Vec<(f64, f64, usize)>,
    /// Eq. (5.30): `(v_s, A, R²)` over the bins.
    pub bagnold: Option<(f64, f64, f64)>,
    /// The same fit over the bins whose centres lie in the bulk band of the other bulk figures
    /// (more than 2 Δx above the floor and below the surface): the thesis judges the Bagnold
    /// profile "within the bulk of the flow" (ch. 5.4.2), the slip layer and the free surface
    /// departing from it. Check 3's R² line since session 25 where the band holds at least
    /// [`MIN_BULK_BINS`] bins (see [`checks`]).
    pub bagnold_bulk: Option<(f64, f64, f64)>,
    /// The number of bins in [`Incline::bagnold_bulk`]'s fit.
    pub bulk_bin_count: usize,
    /// Mean `v_x` of the bottom-most interior bin (m/s).
    pub slip: f64,
    /// Mean ‖D‖ of the interior particles between 2 Δx above the floor and 2 Δx below the
    /// surface (1/s), the bulk shear rate.
    pub bulk_shear_rate: f64,
    /// Over the same bulk particles, ratios of sums: `[Σ s_xz / Σ (−σ_zz), Σ ‖s‖ / Σ p,
    /// Σ p / Σ (−σ_zz), −Σ ρ u′_x u′_z / Σ (−σ_zz)]` with `σ = −p I + s` and `u′` a particle's
    /// velocity less its 1 cm bin's mean — the shear-to-normal stress ratio, the mobilised
    /// friction `τ/p` of eq. (5.4) (μ(‖D‖) of eq. 5.7 on the yield surface), the mean-to-normal
    /// pressure ratio (1 in the thesis's rigid-plastic simple shear) and the particles'
    /// velocity fluctuations' shear flux (a kinetic, Reynolds-type stress) over the normal
    /// stress. In a steady uniform layer momentum balance makes the first plus the last tanθ.
    pub bulk_stress_ratios: [f64; 4],
    /// Mean over the same particles of the kernel gradient's first moment
    /// ([`SphGranular::gradient_moment`]), `[M_xx, M_yy, M_zz, M_xz]` (the identity on a full
    /// lattice, up to the kernel's lattice moment).
    pub bulk_gradient_moment: [f64; 4],
    /// `(height of the 1 cm bin's centre, mean s_xz, mean −σ_zz, count)` per bin at the end (Pa):
    /// against `ρ g (h − z) (sinθ, cosθ)` in a steady uniform layer.
    pub stress_profile: Vec<(f64, f64, f64, usize)>,
    /// 1 cm bins at the end: height of the bin centre (m), the interior particles' mean β and
    /// mean ‖D‖ (1/s).
    pub dilation_profile: Vec<(f64, f64, f64)>,
    pub wall_s: f64,
}

/// Settling time before the tilt (s).
pub const INCLINE_SETTLE: f64 = 0.2;

/// Fewest bins in the bulk band for check 3's R² to be read over the bulk (the 15 cm layer has
/// 11; the quick check's 5 cm layer has 1, so it is judged over all its bins).
pub const MIN_BULK_BINS: usize = 5;

/// Runs one inclined plane of depth `depth` (the thesis's rigid-viscoplastic model): settle
/// [`INCLINE_SETTLE`], tilt, flow for `t_flow` s.
pub fn run_incline(
    theta_deg: f64,
    dilation: bool,
    depth: f64,
    t_flow: f64,
) -> Result<Incline, String> {
    run_incline_with(
        incline_params(theta_deg, dilation, INCLINE_SETTLE, depth),
        t_flow,
    )
}

/// Runs the inclined plane `p` (from [`incline_params`], possibly modified: the sub-yield
/// model) for `t_flow` s after its tilt.
pub fn run_incline_with(p: SphGranularParams, t_flow: f64) -> Result<Incline, String> {
    let t0 = Instant::now();
    let dilation = p.dilation;
    let (settle, theta_deg) = p.tilt.as_ref().map_or((INCLINE_SETTLE, 0.0), |t| {
        (t.time, t.gravity[0].atan2(-t.gravity[2]).to_degrees())
    });
    let mut a = SphGranular::new(p).map_err(|e| e.to_string())?;
    a.run_to(Time::from_secs(settle))
        .map_err(|e| e.to_string())?;
    let n_out = (t_flow / 0.01).round() as usize;
    let mut bulk = vec![(0.0, a.bulk_velocity()[0])];
    for k in 1..=n_out {
        a.run_to(Time::from_secs(settle + 0.01 * k as f64))
            .map_err(|e| format!("θ = {theta_deg}°: {e}"))?;
        bulk.push((0.01 * k as f64, a.bulk_velocity()[0]));
    }
    let acc: Vec<(f64, f64)> = bulk
        .windows(2)
        .map(|w| (w[1].0, (w[1].1 - w[0].1) / (w[1].0 - w[0].0)))
        .collect();
    let imax = acc
        .iter()
        .enumerate()
        .max_by(|x, y| x.1 .1.total_cmp(&y.1 .1))
        .map_or(0, |(i, _)| i);
    let (ts, avals): (Vec<f64>, Vec<f64>) = acc[imax..].iter().copied().unzip();
    let fit = fit_bulk_acceleration(&ts, &avals);
    let n = a.n_interior();
    let profile = velocity_profile(&a.positions()[..n], &a.velocities()[..n], 2, 0, 0.0, 0.01);
    let h = a.max_coordinate(2, 1.0) + 0.005;
    let bagnold = bagnold_fit(&profile, h);
    // the bulk: more than 2 Δx above the floor and below the surface
    let in_bulk = |z: f64| z > 0.02 && z < h - 0.02;
    let bulk_bins: Vec<(f64, f64, usize)> =
        profile.iter().copied().filter(|b| in_bulk(b.0)).collect();
    let bagnold_bulk = bagnold_fit(&bulk_bins, h);
    let bulk_bin_count = bulk_bins.len();
    let slip = profile.first().map_or(f64::NAN, |b| b.1);
    // 1 cm bins' mean (v_x, v_z) for the velocity fluctuations, and their stress
    let mut bins: Vec<(f64, f64, usize)> = Vec::new();
    // per bin: s_xz, −σ_zz, β, ‖D‖ summed
    let mut sbins: Vec<[f64; 4]> = Vec::new();
    for i in 0..n {
        let k = (a.positions()[i][2] / 0.01).max(0.0) as usize;
        if bins.len() <= k {
            bins.resize(k + 1, (0.0, 0.0, 0));
            sbins.resize(k + 1, [0.0; 4]);
        }
        let v = a.velocities()[i];
        bins[k] = (bins[k].0 + v[0], bins[k].1 + v[2], bins[k].2 + 1);
        let (st, kin) = (&a.deviatoric_stress()[i], &a.kinematics()[i]);
        let add = [st[4], a.pressures()[i] - st[2], kin.beta, kin.dnorm];
        sbins[k].iter_mut().zip(add).for_each(|(s, x)| *s += x);
    }
    let (mut stress_profile, mut dilation_profile) = (Vec::new(), Vec::new());
    for (k, (b, s)) in bins
        .iter()
        .zip(&sbins)
        .enumerate()
        .filter(|(_, (b, _))| b.2 > 0)
    {
        let (z, c) = ((k as f64 + 0.5) * 0.01, b.2 as f64);
        stress_profile.push((z, s[0] / c, s[1] / c, b.2));
        dilation_profile.push((z, s[2] / c, s[3] / c));
    }
    let (mut sd, mut cnt) = (0.0, 0usize);
    let (mut sxz, mut szz, mut tau, mut pp, mut kin) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut gm = [0.0; 4];
    for i in 0..n {
        let z = a.positions()[i][2];
        if in_bulk(z) {
            let bk = bins[(z / 0.01) as usize];
            let v = a.velocities()[i];
            let m = bk.2 as f64;
            kin -= a.densities()[i] * (v[0] - bk.0 / m) * (v[2] - bk.1 / m);
            let mm = a.gradient_moment(i);
            for (acc, c) in gm.iter_mut().zip([mm[0][0], mm[1][1], mm[2][2], mm[0][2]]) {
                *acc += c;
            }
            sd += a.kinematics()[i].dnorm;
            cnt += 1;
            let s = &a.deviatoric_stress()[i];
            let p = a.pressures()[i];
            sxz += s[4];
            szz += p - s[2];
            tau += crate::kinematics::norm(s);
            pp += p;
        }
    }
    let bulk_shear_rate = sd / cnt.max(1) as f64;
    let bulk_stress_ratios = [sxz / szz, tau / pp, pp / szz, kin / szz];
    let bulk_gradient_moment = gm.map(|g| g / cnt.max(1) as f64);
    Ok(Incline {
        theta_deg,
        dilation,
        bulk_velocity: bulk,
        fit,
        profile,
        bagnold,
        bagnold_bulk,
        bulk_bin_count,
        slip,
        bulk_shear_rate,
        bulk_stress_ratios,
        bulk_gradient_moment,
        stress_profile,
        dilation_profile,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// The steady bulk shear rate of the rate law (β off): with `τ/p = tanθ` through the depth,
/// eq. (5.7) gives `‖D‖ = D* (tanθ − μ_l)/(μ_h − tanθ)`; `None` where there is none
/// (`tanθ ≤ μ_l`: no flow; `tanθ ≥ μ_h`: no steady state).
pub fn steady_shear_rate(theta_deg: f64, mu_l: f64, mu_h: f64, d_star: f64) -> Option<f64> {
    let t = theta_deg.to_radians().tan();
    (t > mu_l && t < mu_h).then(|| d_star * (t - mu_l) / (mu_h - t))
}

/// Eq. (5.30) with a slip offset, `v = v_s + A (h^{3/2} − (h − y)^{3/2})`, linear least squares in
/// `(v_s, A)`; `(v_s, A, R²)`.
pub fn bagnold_fit(profile: &[(f64, f64, usize)], h: f64) -> Option<(f64, f64, f64)> {
    let (x, y): (Vec<f64>, Vec<f64>) = profile
        .iter()
        .map(|&(z, v, _)| (h.powf(1.5) - (h - z).max(0.0).powf(1.5), v))
        .unzip();
    fit_line(&x, &y).map(|f| (f.intercept, f.slope, f.r2))
}

/// The quick inclined plane (check 3 `--quick`): a 5 cm layer on a 6 × 6 cm periodic patch
/// (a periodic axis needs more than 5.3 Δx), the thesis's Table 5.2 material without β, with
/// the [`crate::validation::elastic_model`] (elastic below the yield stress of eq. 5.4, α = 1):
/// with the rigid-viscoplastic model the viscous step makes 1 s of flow cost about 2.5 min
/// here, with the elastic model the sound step sets it.
pub fn quick_incline_params(theta_deg: f64) -> SphGranularParams {
    let mut p = incline_params(theta_deg, false, INCLINE_SETTLE, QUICK_DEPTH);
    p.box_hi = [0.06, 0.06, 2.0 * QUICK_DEPTH];
    p.block_hi = [0.06, 0.06, QUICK_DEPTH];
    crate::validation::elastic_model(&mut p);
    p
}

/// Depth of the quick layer (m).
pub const QUICK_DEPTH: f64 = 0.05;

/// Flow time after the tilt of the quick check (s).
pub const QUICK_FLOW_TIME: f64 = 1.0;

/// Flow time after the tilt of the full check (s). The approach to the steady state is slow
/// (thesis model, 21° without β, 15 cm, session 4: after 4 s of flow still rising by 0.05 m/s
/// per 0.5 s, b = 0.041 m/s² against the 0.035 bound, 27 min of wall time).
///
/// Measured in [`full_incline_params`] (session 22, 8 s, one thread, four to five jobs on the
/// two cores; `RAYON_NUM_THREADS=1 SPH_ELASTIC=1 SPH_AV_SWITCH=balsara_yielding SPH_TH=θ SPH_T=8
/// [SPH_BETA=1] cargo test --release -p grainflow-sph --lib
/// inclined_plane::explore::explore_incline -- --exact --ignored --nocapture`), without β:
/// 15° final bulk speed 0.012 of its peak (stops; 650 s); 21° b = −0.021 m/s², Bagnold R²
/// 0.980, slip 0.235 m/s, bulk ‖D‖ 11.07 against the rate law's 12.00 1/s (−7.7 %: fails its
/// 5 % line; the profile is linear, slope 11.0 1/s; α = 0 gives 11.21 at 6 s, so most of the
/// gap is not the viscosity; 916 s); 33° (the switch's first form, yield test only)
/// b = 0.715 m/s² (1016 s); 27° not steady at 8 s, b = 0.063 m/s² against the 0.045 bound,
/// Bagnold R² 0.994, bulk ‖D‖ 35.0 against the rate law's 71.6 1/s (975 s); 18° b = 0.014
/// m/s² (bound 0.030), R² 0.978, bulk ‖D‖ 4.29 against 4.52 1/s (−5.1 %; 669 s). The six runs
/// with β not run.
///
/// Session 23, the model with `kernel_gradient: corrected` (one run: `RAYON_NUM_THREADS=1
/// SPH_FULL=1 SPH_TH=θ SPH_T=8 [SPH_BETA=1] cargo test --release -p grainflow-sph --lib
/// inclined_plane::explore::explore_incline -- --exact --ignored --nocapture`; two to four jobs
/// on the two cores), without β: 18° b = 0.018 m/s², last-second acceleration 0.0002, R² 0.976,
/// ‖D‖ 4.67 against 4.52 1/s (**+3.4 %**), stress ratio 0.3252 against tanθ 0.3249 (567 s);
/// 21° b = −0.026, last second 0.008, R² 0.978, ‖D‖ 12.11 against 12.00 (**+0.9 %**), ratio
/// 0.3829 against 0.3839 (644 s); 24° at 8 s b = −0.014 but the last second 0.057 m/s² (bound
/// 0.040: still accelerating), ‖D‖ 24.1 against 26.9 (−10.3 %), ratio 0.4359 against 0.4452
/// (674 s; without the correction 21.5 and 0.4274) — hence [`full_flow_time`]; 15° stops, final
/// bulk speed 0.010 of its peak (677 s). With β: 15° stops, 0.011 (995 s); 18° b = −0.015, last
/// second −0.0005, R² 0.983, ‖D‖ 0.67 1/s (768 s); 21° b = −0.014, last second −0.001, R²
/// 0.976, slip 0.054 m/s, ‖D‖ 1.87 1/s (β's dilation friction holds both at a seventh to a
/// tenth of the β-free rate; 498 s); 33° b = 0.787 m/s² (≥ 0.060; 1068 s). 33° without β:
/// b = 0.800 m/s² (1284 s).
pub const FULL_FLOW_TIME: f64 = 8.0;

/// Flow time of the full check at `theta_deg` (s): [`FULL_FLOW_TIME`], but 20 s at 24° and
/// 40 s at 27°, whose layers are still accelerating at 8 s (27° without β at 20 s too). Measured (session 23, the
/// [`full_incline_params`] model, 8 s): at 24° the bulk speed still rose 0.057 m/s² over the
/// last second (the 1 % bound is 0.040), its increments per 0.5 s falling by a factor 0.87, a
/// relaxation time of about 3.6 s; at 27° (session 22's model) 0.17 m/s², about 4.7 s. At 24°
/// over 20 s (2671 s beside one to three other jobs): ‖D‖ 26.61 against the rate law's 26.90
/// 1/s (**−1.1 %**), stress ratio 0.4411 against 0.4452, end acceleration about 0.004 m/s²
/// (bulk speed 2.242 → 2.251 m/s over the last 2 s), R² 0.984, but the eq. (5.31) fit's
/// b = −0.0416 m/s² against the 0.0399 bound (**fails by 0.002**): the fit's `t/(c + t)`
/// tail is algebraic, and over a long slow approach it extrapolates below the acceleration the
/// layer has.
///
/// Session 24 (the Zen 5 kind, three to four jobs on the two cores; the explore command with
/// `SPH_T=20`): 24° without β again b = −0.0416, end acceleration −0.0015, R² 0.984, ‖D‖ 26.60
/// (2154 s); the fit on the spans to 5 / 10 / 15 / 20 s gives b = 0.016 / −0.037 / −0.048 /
/// −0.046 with c ≈ 0.5 s — the early, large accelerations dominate the squares, so a longer
/// run does not bring b to zero. 24° with β: b = −0.0026, end −0.00001, R² **0.916** (the bulk
/// bins' 0.964; a faster top layer), 1752 s. 27° with β: b = **0.0458** (bound 0.0445), end
/// 0.0020, R² **0.808** (a slow bulk under a faster upper 6 cm), 2086 s. 27° without β: b =
/// 0.0015, end acceleration **0.056** (still accelerating, the surface at 8.3 m/s), R² 0.994,
/// ‖D‖ 54.0 against 71.6 1/s (**−24.5 %**), 2677 s: 27° needs a longer run, and with β a
/// profile the thesis's Fig. 5.3d does not show.
///
/// Session 26 (the Zen 5 kind, the two runs side by side on the two cores; the explore command
/// with `SPH_T=40`): **27° runs 40 s** since. Without β: b = −0.028 (bound 0.0445), end
/// acceleration 0.014 m/s² (bulk speed 5.44 / 5.57 / 5.59 m/s at 30 / 39 / 40 s), R² 0.995
/// (bulk bins 0.998): steady by the check's lines; bulk ‖D‖ 58.4 against the rate law's 71.6
/// 1/s (**−18.4 %**, still failing the 5 % line), 3820 s. Why the rate misses while the stress
/// balances: the bulk's frictional ratio s_xz/(−σ_zz) is 0.4959 and the particles' velocity
/// fluctuations carry the rest of tanθ = 0.5095 (−ρu′_x u′_z/(−σ_zz) = 0.0144, sum 0.5103);
/// near μ_h the law's slope turns that 2.8 % of the shear stress into about 20 % of ‖D‖: eq.
/// (5.7) at the bins' τ/p = 0.5017 gives 62.1 1/s and at 0.4959 gives 56.2, around the
/// measured 58.4, so the material follows its law at the stress it carries. With β: b = 0.013,
/// end −0.0013 (steady, bulk speed 1.965 m/s), R² **0.804** (bulk bins 0.811: fails; the lower
/// 9 cm shear at about 6 1/s above a 1.29 m/s slip, the upper 5 cm at about 28 1/s, the inverse
/// of Bagnold's profile), 2666 s.
pub fn full_flow_time(theta_deg: f64) -> f64 {
    if (25.5..30.0).contains(&theta_deg) {
        40.0
    } else if (23.0..25.5).contains(&theta_deg) {
        20.0
    } else {
        FULL_FLOW_TIME
    }
}

/// The model of check 3 in full: the Table 5.2 layer of [`incline_params`], 15 cm deep, in the
/// elastic sub-yield model of the quick check ([`crate::validation::elastic_model`], α = 1),
/// the artificial viscosity taken off the shear of the yielding (flowing) material by the
/// Balsara switch ([`crate::params::ViscositySwitch::BalsaraYielding`]).
///
/// Why (session 22): in the thesis's rigid-viscoplastic model 0.5 s of flow takes 108 s here
/// (the viscous step of eq. 5.28), 8 s about 29 min, twelve runs near 6 h: the full check had
/// never been run. The elastic model's step is the sound step (1 s of flow in 46 s). Without
/// the switch its artificial viscosity carries part of the shear stress: at 21° without β,
/// 6 s of flow, the bulk shear rate is 7.58 1/s against the rate law's steady 12.0 (with the
/// switch 10.81, with α = 0 11.21; `SPH_ELASTIC=1 [SPH_AV_SWITCH=balsara] [SPH_AV=0] SPH_TH=21
/// SPH_T=6 cargo test --release -p grainflow-sph --lib inclined_plane::explore::explore_incline
/// -- --exact --ignored --nocapture`, 286 / 331 / 180 s).
///
/// Since session 23 with `kernel_gradient: corrected` ([`crate::density::KernelGradient`]):
/// with the switch alone the shear rates stayed 5-20 % below the rate law's (18° −5.1 %, 21°
/// −7.7 %, 24° −20 %) because the particles' stress ratio `s_xz / (−σ_zz)` settled 1-4 %
/// below tanθ (0.4274 against 0.4452 at 24°, uniformly through the depth; the fluctuations'
/// kinetic stress is 1e-4 of the normal stress, not it). The flowing arrangement is sheared:
/// its kernel-gradient moment has `M_xz` ≈ −0.0065 (`M_zz` 0.991), which feeds the normal
/// stress's depth gradient into the downslope force, `(tanθ + M_xz/M_zz)/(1 + tanθ
/// M_xz/M_zz)` = 0.378 at 21° of the measured 0.375. With each particle's `M⁻¹` the 21° layer
/// flows at 12.11 1/s (+0.9 %) with the ratio 0.3829 against 0.3839.
///
/// Since session 27, with β, the dilation ratio relaxed over [`INCLINE_DILATION_STRAIN`]
/// (`dilation_strain`, [`crate::hurley2015_friction::FrictionLaw::dilation_strain`]); see there.
pub fn full_incline_params(theta_deg: f64, dilation: bool) -> SphGranularParams {
    let mut p = incline_params(theta_deg, dilation, INCLINE_SETTLE, FULL_DEPTH);
    crate::validation::elastic_model(&mut p);
    p.artificial_viscosity_switch = crate::params::ViscositySwitch::BalsaraYielding;
    p.kernel_gradient = crate::params::KernelGradient::Corrected;
    if dilation {
        p.dilation_strain = Some(INCLINE_DILATION_STRAIN);
    }
    p
}

/// The shear strain over which check 3's full model relaxes β's dilation ratio (option
/// `dilation_strain`): 1.
///
/// Why (session 27, a decision): with eq. (5.8)'s instantaneous β the 27° layer with β flowed
/// in the inverse of Bagnold's profile (R² 0.81 over the bulk bins, 20 and 40 s; see
/// [`full_flow_time`]): the clamp keeps the positive half of the fluctuations of tr D, and where
/// the layer shears slowly the same noise is a larger β, more friction and a slower shear — the
/// lower 9 cm sheared at about 6 1/s under a 28 1/s upper layer, i.e. β ≈ 0.17 below and 0.06
/// above by eq. (5.7). Ch. 5.3.4 names this artefact and proposes giving β its own
/// source-decay evolution over strain. Measured at 27° with β, 20 s (`RAYON_NUM_THREADS=1
/// SPH_FULL=1 SPH_TH=27 SPH_T=20 SPH_BETA=1 SPH_BETA_STRAIN=ε cargo test --release -p
/// grainflow-sph --lib inclined_plane::explore::explore_incline -- --exact --ignored
/// --nocapture`, the two side by side, about 1720 s each): ε = 0.1: bulk-bin R² **0.996**
/// (all bins 0.990), mean β 0.015 at the floor to 0.07 at the surface, bulk ‖D‖ 37.7 1/s, but
/// b = −0.047 (bound 0.0445: fails by 0.003), end acceleration 0.018 m/s²; ε = 1: R² **0.997**
/// (0.990), β 0.013–0.053, bulk ‖D‖ 43.2 1/s, b = −0.036, end acceleration 0.026 m/s² (the
/// bulk speed 4.10 / 4.17 / 4.24 m/s at 16 / 18 / 20 s: still gaining). Both remove the
/// inverse profile; 1, a unit of shear strain — the scale over which a sheared packing's
/// dilatancy evolves — is kept, a choice between two tried values reported as such. β stays
/// positive on average (about 0.025 in the bulk), a mean dilation rate these runs do not
/// explain further.
///
/// The six angles with β in this model ([`full_flow_time`] of flow, the explore command with
/// `SPH_BETA_STRAIN=1.0`, two jobs on the two cores, 06:46–07:51 UTC): 15° stops (final bulk
/// speed 0.003 of its peak, 334 s); 18° b = 0.017 (bound 0.030), end acceleration 0.0004,
/// bulk-bin R² 0.984, ‖D‖ 4.27 1/s (396 s); 21° b = −0.033 (bound 0.035), end 0.0054, R²
/// 0.989, ‖D‖ 11.0 (532 s); **24° (20 s) b = −0.049 against the 0.040 bound: fails**, end
/// acceleration 0.0028, R² 0.993, ‖D‖ 22.6 (1500 s); 27° (40 s) b = −0.040 (bound 0.0445),
/// end −0.0025 (bulk speed 4.414 / 4.416 m/s at 35 / 40 s), R² 0.997, ‖D‖ 45.2 (3665 s); 33°
/// b = 0.683 (≥ 0.060; 645 s). β's mean is 0.004–0.01 at 21°, 0.01–0.02 at 24°, 0.01–0.04
/// at 27°, so the layers shear at 84–95 % of the β-free rate law's ‖D‖ up to 24° (the
/// instantaneous β held 21° at a tenth of it). The 24° miss is the fit, not the layer: the
/// bulk speed follows `v∞ − Δv e^{−t/τ}` with τ = 2.7 s and a residual slope of 0.002 m/s²
/// (least squares from 2 s on, rms 2.5 mm/s), while eq. (5.31)'s algebraic tail, led by the
/// early accelerations, puts b below zero (−0.026 / −0.061 / −0.050 over the first 5 / 10 /
/// 20 s): the same miss as 24° without β (−0.042).
pub const INCLINE_DILATION_STRAIN: f64 = 1.0;

/// Depth of the full check's layer (m), the thesis's.
pub const FULL_DEPTH: f64 = 0.15;

/// The check lines of check 3 (full): θ = 15, 18, 21, 24, 27, 33° with and without β on
/// [`full_incline_params`], [`full_flow_time`] of flow each.
///
/// - 15°: `tanθ = μ_l`, incipient flow (the thesis: it stops): the elastic model holds the
///   layer, so the bulk speed falls below a tenth of its peak after the tilt (as `--quick`).
/// - 18-27°: steady state: the late acceleration `b` of eq. (5.31) within 1 % of `g sinθ` of
///   zero, and so the bulk velocity's mean acceleration over the last second (`_end_acceleration`,
///   the last quarter of a run shorter than 4 s; since session
///   23: the fit from the acceleration's maximum on is led by the early transient, and read
///   b = −0.014 m/s² at 24° where the layer still gained 0.057 m/s² over its last second); the
///   Bagnold fit (5.30) R² ≥ 0.95 over the bulk bins (`_bagnold_r2_bulk`: centres more than
///   2 Δx above the floor and below the surface, [`Incline::bagnold_bulk`]); without β the bulk
///   shear rate within 5 % of the rate law's steady value [`steady_shear_rate`].
///
///   Decision (session 25): the issue asks that the "bulk velocity profile" fit eq. (5.30), and
///   the thesis (ch. 5.4.2, after eq. 5.30) says the fit is excellent "within the bulk of the
///   flow" and expected to fail at the boundary (slip) and at the free surface (a nonzero shear
///   rate there that Bagnold's form lacks). Until session 24 the line read the fit over all
///   bins, a stricter test than either text; the bulk band is the one the other bulk figures
///   use (fixed in session 24, before the runs that read it). Both R²s are logged.
/// - 33°: `tanθ > μ_h`, it keeps accelerating: without β the friction never exceeds μ_h, so
///   `b ≥ g (sinθ − μ_h cosθ)` = 0.596 m/s² is a bound; the check asks `b` at least a tenth of
///   it for both (β can add up to 0.5 to μ).
pub fn checks() -> Vec<CheckLine> {
    let mut out = Vec::new();
    for theta in [15.0f64, 18.0, 21.0, 24.0, 27.0, 33.0] {
        for dilation in [false, true] {
            let tag = format!(
                "sph_incline_{theta:.0}deg_{}",
                if dilation { "beta" } else { "nobeta" }
            );
            let r = run_incline_with(full_incline_params(theta, dilation), full_flow_time(theta));
            out.extend(run_lines(&tag, theta, r, !dilation));
        }
    }
    out
}

/// Check 3 `--quick` ([`quick_incline_params`], [`QUICK_FLOW_TIME`] of flow): 15° stops (the
/// elastic model holds a layer below the yield stress, so the bulk speed falls below a tenth of
/// its peak after the tilt), 21° reaches a steady state whose profile fits eq. (5.30), 33° keeps
/// accelerating; the criteria of [`checks`] otherwise. Measured under load: 11-13 s a run.
pub fn quick_checks() -> Vec<CheckLine> {
    let mut out = Vec::new();
    for theta in [15.0f64, 21.0, 33.0] {
        let tag = format!("sph_incline_quick_{theta:.0}deg");
        let r = run_incline_with(quick_incline_params(theta), QUICK_FLOW_TIME);
        out.extend(run_lines(&tag, theta, r, false));
    }
    out
}

/// Check 3's end acceleration: [`late_window_acceleration`] over the last second of the run, or
/// its last quarter when it is shorter (the quick check's 1 s).
pub fn end_acceleration(bulk: &[(f64, f64)]) -> f64 {
    late_window_acceleration(bulk, end_window(bulk))
}

/// The window of [`end_acceleration`] (s).
fn end_window(bulk: &[(f64, f64)]) -> f64 {
    (0.25 * bulk.last().map_or(0.0, |v| v.0)).min(1.0)
}

/// The mean acceleration of the bulk velocity `(t, v̄_x)` over its last `window` seconds (m/s²):
/// `(v̄(t_end) − v̄(t_end − window)) / window`, from the nearest sample; NaN with fewer samples.
pub fn late_window_acceleration(bulk: &[(f64, f64)], window: f64) -> f64 {
    let Some(&(t1, v1)) = bulk.last() else {
        return f64::NAN;
    };
    match bulk.iter().rev().find(|s| s.0 <= t1 - window + 1e-9) {
        Some(&(t0, v0)) => (v1 - v0) / (t1 - t0),
        None => f64::NAN,
    }
}

/// The check lines of one run at `theta` (see [`checks`]): at 15° the stop (the final bulk speed
/// at most a tenth of its peak after the tilt); at 33° the late acceleration; between, the late
/// acceleration, the Bagnold R² and, with `rate_law`, the bulk shear rate against
/// [`steady_shear_rate`]. The slip velocity is logged.
fn run_lines(tag: &str, theta: f64, r: Result<Incline, String>, rate_law: bool) -> Vec<CheckLine> {
    let r = match r {
        Ok(r) => r,
        Err(e) => {
            tracing::error!("{tag}: {e}");
            return vec![CheckLine::new(
                tag,
                f64::NAN,
                0.0,
                0.0,
                ErrorKind::Absolute,
                0.0,
            )];
        }
    };
    let w = r.wall_s;
    let b = r.fit.map_or(f64::NAN, |f| f.1);
    let gs = 9.81 * theta.to_radians().sin();
    tracing::info!(
        "{tag}: bulk velocity {:.4} m/s, fit (a, b, c) = {:?}, Bagnold (v_s, A, R²) = {:?} (bulk bins {:?}), slip {:.4} m/s, bulk ‖D‖ {:.3} 1/s, bulk s_xz/(−σ_zz), τ/p, p/(−σ_zz), −ρu′_x u′_z/(−σ_zz) = {:.4?}, gradient moment M_xx, M_yy, M_zz, M_xz {:.4?}, {w:.0} s",
        r.bulk_velocity.last().map_or(f64::NAN, |v| v.1),
        r.fit,
        r.bagnold,
        r.bagnold_bulk,
        r.slip,
        r.bulk_shear_rate,
        r.bulk_stress_ratios,
        r.bulk_gradient_moment
    );
    let mut out = Vec::new();
    if theta == 15.0 {
        let peak = r
            .bulk_velocity
            .iter()
            .map(|v| v.1.abs())
            .fold(0.0, f64::max);
        let last = r.bulk_velocity.last().map_or(f64::NAN, |v| v.1.abs());
        out.push(CheckLine::new(
            &format!("{tag}_final_over_peak_speed"),
            last / peak,
            0.1,
            0.0,
            ErrorKind::AtMost,
            w,
        ));
    } else if theta == 33.0 {
        let bound = 9.81 * (theta.to_radians().sin() - 0.577 * theta.to_radians().cos());
        out.push(CheckLine::new(
            &format!("{tag}_late_acceleration"),
            b,
            0.1 * bound,
            0.0,
            ErrorKind::AtLeast,
            w,
        ));
    } else {
        out.push(CheckLine::new(
            &format!("{tag}_late_acceleration"),
            b,
            0.0,
            0.01 * gs,
            ErrorKind::Absolute,
            w,
        ));
        out.push(CheckLine::new(
            &format!("{tag}_end_acceleration"),
            end_acceleration(&r.bulk_velocity),
            0.0,
            0.01 * gs,
            ErrorKind::Absolute,
            w,
        ));
        // the bulk bins' fit where the layer has a bulk, else all bins (the quick layer)
        let (r2_name, r2) = match r.bagnold_bulk {
            Some(f) if r.bulk_bin_count >= MIN_BULK_BINS => (format!("{tag}_bagnold_r2_bulk"), f.2),
            _ => (
                format!("{tag}_bagnold_r2"),
                r.bagnold.map_or(f64::NAN, |f| f.2),
            ),
        };
        out.push(CheckLine::new(
            &r2_name,
            r2,
            0.95,
            0.0,
            ErrorKind::AtLeast,
            w,
        ));
        if rate_law {
            if let Some(d) = steady_shear_rate(theta, 0.268, 0.577, 20.0) {
                out.push(CheckLine::new(
                    &format!("{tag}_steady_shear_rate"),
                    r.bulk_shear_rate,
                    d,
                    0.05,
                    ErrorKind::Relative,
                    w,
                ));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bulk_acceleration_fit_recovers_eq_5_31() {
        let (a, b, c) = (3.0, 0.2, 0.05);
        let t: Vec<f64> = (1..=100).map(|k| 0.01 * k as f64).collect();
        let y: Vec<f64> = t.iter().map(|&t| a + (b - a) / (c / t + 1.0)).collect();
        let (fa, fb, fc) = fit_bulk_acceleration(&t, &y).unwrap();
        // c lies on the fit's grid (10^(k/30) spacing includes 0.05 to 0.4 %): a, b to 1 %.
        assert!((fa - a).abs() < 0.03 && (fb - b).abs() < 0.01, "{fa} {fb}");
        assert!((fc / c - 1.0).abs() < 0.04, "{fc}");
    }

    #[test]
    fn end_acceleration_of_a_uniformly_accelerating_layer() {
        // v = 0.3 t² sampled every 0.01 s to 8 s: (v(8) − v(7)) / 1 = 0.3 · 15 = 4.5 m/s²
        let bulk: Vec<(f64, f64)> = (0..=800)
            .map(|k| {
                let t = 0.01 * k as f64;
                (t, 0.3 * t * t)
            })
            .collect();
        assert!((late_window_acceleration(&bulk, 1.0) - 4.5).abs() < 1e-9);
        assert!(late_window_acceleration(&bulk[..50], 1.0).is_nan());
    }

    #[test]
    fn bagnold_fit_of_an_exact_profile() {
        let h: f64 = 0.15;
        let p: Vec<(f64, f64, usize)> = (0..15)
            .map(|k| {
                let y = 0.005 + 0.01 * k as f64;
                (y, 0.1 + 20.0 * (h.powf(1.5) - (h - y).powf(1.5)), 1)
            })
            .collect();
        let (vs, a, r2) = bagnold_fit(&p, h).unwrap();
        assert!((vs - 0.1).abs() < 1e-12 && (a - 20.0).abs() < 1e-9 && r2 > 1.0 - 1e-12);
    }
    /// Check 3 `--quick`: 3 runs of 11-27 s each here under load (72 s in all beside another
    /// job). Measured: 15° final bulk speed 0.046 of its peak after the tilt (≤ 0.1); 21°
    /// b = −0.0037 m/s² (|b| ≤ 0.035), the bulk velocity's mean acceleration over the last
    /// 0.25 s 0.022 m/s² (≤ 0.035; session 23), Bagnold R² 0.979 (≥ 0.95), slip 0.109 m/s, bulk ‖D‖
    /// 5.4 1/s (the rate law's steady 12.0 1/s is not a check of this model: α = 1 dissipates
    /// and the elastic stress need not be aligned with D); 33° b = 0.50 m/s² (≥ 0.060; below
    /// the β-free bound 0.596 itself, the artificial viscosity dissipates).
    #[test]
    fn quick_inclined_plane() {
        let lines = quick_checks();
        for c in &lines {
            eprintln!("{c}");
        }
        assert_eq!(lines.len(), 5);
        for c in &lines {
            assert!(c.pass, "{c}");
        }
    }
}

#[cfg(test)]
mod slow {
    use super::*;

    #[test]
    #[ignore = "slow (~5 min on a loaded core): a 5 cm layer at 21° without β, 2 s of flow; measured b = −0.030 m/s² (|b| ≤ 0.035), Bagnold R² 0.913 over its 5 bins, bulk shear rate 10.3 against the steady 12.0 1/s (still approaching: relaxation time ~0.7 s)"]
    fn thin_layer_at_21_degrees_reaches_a_steady_state() {
        let r = run_incline(21.0, false, 0.05, 2.0).unwrap();
        let b = r.fit.unwrap().1;
        let gs = 9.81 * 21f64.to_radians().sin();
        eprintln!("b {b} bagnold {:?} shear {}", r.bagnold, r.bulk_shear_rate);
        assert!(b.abs() <= 0.01 * gs, "late acceleration {b} m/s²");
    }

    #[test]
    #[ignore = "check 3 in full: 12 runs on a 15 cm layer (full_incline_params), 8 s of flow each, 20 s at 24° and 40 s at 27° (full_flow_time), about 8-11 min per 8 s on one core here (about 3 h in all); figures in FULL_FLOW_TIME's doc"]
    fn inclined_plane_full() {
        let lines = checks();
        for c in &lines {
            eprintln!("{c}");
        }
        assert!(lines.iter().all(|c| c.pass));
    }
}

#[cfg(test)]
mod explore {
    #[test]
    #[ignore = "diagnostic"]
    fn explore_incline() {
        let th: f64 = crate::env_or("SPH_TH", 21.0);
        let beta = std::env::var("SPH_BETA").is_ok();
        let tf: f64 = crate::env_or("SPH_T", 1.0);
        let depth: f64 = crate::env_or("SPH_H", 0.15);
        let mut p = if std::env::var("SPH_QUICK").is_ok() {
            super::quick_incline_params(th)
        } else if std::env::var("SPH_FULL").is_ok() {
            super::full_incline_params(th, beta)
        } else {
            super::incline_params(th, beta, super::INCLINE_SETTLE, depth)
        };
        if std::env::var("SPH_ELASTIC").is_ok() {
            crate::validation::elastic_model(&mut p);
        }
        crate::validation::env_free_surface_options(&mut p);
        p.artificial_viscosity = crate::env_or("SPH_AV", p.artificial_viscosity);
        if let Ok(e) = std::env::var("SPH_BETA_STRAIN") {
            p.dilation_strain = Some(e.parse().expect("SPH_BETA_STRAIN: a shear strain"));
        }
        let r = super::run_incline_with(p, tf).unwrap();
        for (t, v) in r.bulk_velocity.iter().step_by(10) {
            eprintln!("t {t:.2} v {v:.4}");
        }
        for p in &r.profile {
            eprintln!("z {:.3} v {:.4} n {}", p.0, p.1, p.2);
        }
        let h = r.profile.last().map_or(0.0, |p| p.0 + 0.005);
        let (st, ct) = (th.to_radians().sin(), th.to_radians().cos());
        for &(z, sxz, szz, n) in &r.stress_profile {
            let w = 1550.0 * 9.81 * (h - z);
            eprintln!(
                "z {z:.3} s_xz {sxz:.1} (ρg(h−z) sinθ {:.1}) −σ_zz {szz:.1} ({:.1}) ratio {:.4} n {n}",
                w * st,
                w * ct,
                sxz / szz
            );
        }
        for &(z, beta, dn) in &r.dilation_profile {
            eprintln!("z {z:.3} beta {beta:.4} |D| {dn:.2}");
        }
        eprintln!(
            "end acceleration {:.5} (last {:.2} s)",
            super::end_acceleration(&r.bulk_velocity),
            super::end_window(&r.bulk_velocity)
        );
        eprintln!(
            "fit {:?} bagnold {:?} (bulk bins {:?}) slip {} shear {} (steady {:?}) stress ratios s_xz/(-σ_zz), τ/p, p/(-σ_zz), -ρu'_x u'_z/(-σ_zz) {:?} (tanθ {}) gradient moment M_xx, M_yy, M_zz, M_xz {:?} wall {}",
            r.fit,
            r.bagnold,
            r.bagnold_bulk,
            r.slip,
            r.bulk_shear_rate,
            super::steady_shear_rate(th, 0.268, 0.577, 20.0),
            r.bulk_stress_ratios,
            th.to_radians().tan(),
            r.bulk_gradient_moment,
            r.wall_s
        );
    }
}
