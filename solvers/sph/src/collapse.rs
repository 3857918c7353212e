//! Granular column collapse (ch. 5.4.3, Tables 5.3 and 5.5; issue 4, checks 4 and 5).
//!
//! A column of Table 5.3 grit or glass ([`gated_column`], check 4) or the Table 5.5 grit column
//! of the parametric studies ([`parametric_column`], check 5) settles behind a gate that is deleted
//! at [`COLLAPSE_SETTLE`] (ch. 5.4.3), with the [`crate::validation::elastic_model`] so that the
//! deposit comes to rest; runout `L` is the largest x of an interior particle, height `H` the
//! highest interior particle (ch. 5.4.3), both plus Δx/2, taken at rest (or at `t_max`).

use crate::params::SphGranularParams;
use crate::SphGranular;
use grainflow_runtime::{CheckLine, ErrorKind, Time};
use std::time::Instant;

/// Outcome of one collapse run.
#[derive(Clone, Copy, Debug)]
pub struct Collapse {
    /// Runout L (m): largest x of an interior particle plus Δx/2.
    pub runout: f64,
    /// Final height H (m): highest interior particle plus Δx/2.
    pub height: f64,
    /// The front of the continuous deposit (m): [`crate::diagnostics::deposit_front`] with the
    /// kernel support 2h as the gap, plus Δx/2; equal to `runout` unless particles were thrown
    /// ahead of the deposit.
    pub front: f64,
    /// Interior particles beyond `front` (detached from the deposit).
    pub detached: usize,
    pub ke_density: f64,
    pub steps: u64,
    pub wall_s: f64,
}

/// Table 5.3 materials.
///
/// Unit slip in the thesis: ch. 5.4.3.1 gives the spacings as "Δx = 0.01 cm" (grit) and
/// "0.005 cm" (glass), and Table 5.5's "Δx (cm)" column reads 0.01; they are metres. Decision:
/// 1 cm and 0.5 cm, which the particle counts of ch. 5.4.3.2 confirm (4,680 particles at
/// Δx = 0.01 m are the 20 × 13 × 18 cm column at 1 cm).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Material {
    /// ρ0 = 1404 kg/m³, μ = 0.74, μ_b = 0.335, Δx = 1 cm, L0 = 9 cm.
    Grit,
    /// ρ0 = 1450 kg/m³, μ = 0.456, μ_b = 0.263, Δx = 0.5 cm, L0 = 2.5 cm (the thesis's 2.5 cm
    /// is 5 Δx).
    Glass,
}

impl Material {
    /// `(ρ0, μ, μ_b, Δx, L0 in Δx)`.
    fn table(self) -> (f64, f64, f64, f64, usize) {
        match self {
            Material::Grit => (1404.0, 0.74, 0.335, 0.01, 9),
            Material::Glass => (1450.0, 0.456, 0.263, 0.005, 5),
        }
    }

    /// L0 (m).
    pub fn l0(self) -> f64 {
        let t = self.table();
        t.3 * t.4 as f64
    }
}

/// Settling time behind the gate before it is deleted (s).
pub const COLLAPSE_SETTLE: f64 = 0.3;

/// A column of `material` with aspect ratio `a = H0/L0` (H0 a whole number of Δx), 8 Δx wide
/// and periodic across, against the left wall of a floor `box_lengths` L0 long, held by a gate
/// at x = L0 deleted at [`COLLAPSE_SETTLE`]; β on or off; the elastic model.
pub fn gated_column(
    material: Material,
    a: f64,
    beta: bool,
    box_lengths: usize,
) -> SphGranularParams {
    let (rho0, mu, mu_b, dx, nl) = material.table();
    let nz = (a * nl as f64).round() as usize;
    column(dx, [nl, 8, nz], box_lengths * nl, (rho0, mu, mu_b), beta)
}

/// The column of the parametric studies of ch. 5.4.3.2 (Table 5.5, Fig. 5.7): grit (ρ0 = 1404
/// kg/m³, μ_l = μ_h = 0.74, μ_b = 0.335, c = 0, rate independent), L0 = 20 cm, H0 = 13 cm
/// (a = 0.65), at spacing `dx` (the thesis's 1, 0.5 and 0.25 cm: 4,680, 37,440 and 299,250
/// particles over its 18 cm width), bulk modulus `kappa`, β on or off, periodic across with
/// `width` Δx (decision: the thesis's 18 cm is 18 Δx at 1 cm; a periodic axis gives the same
/// quasi-two-dimensional collapse at any width above the 5.3 Δx it needs, so the checks take 6 Δx
/// at every spacing, 3 to 12 times fewer particles), on a floor 3 L0 long, held by a gate at L0
/// deleted at [`COLLAPSE_SETTLE`]; the elastic model.
pub fn parametric_column(dx: f64, kappa: f64, beta: bool, width: usize) -> SphGranularParams {
    let cells = |l: f64| (l / dx).round() as usize;
    let (nl, nz) = (cells(0.2), cells(0.13));
    let mut p = column(dx, [nl, width, nz], 3 * nl, (1404.0, 0.74, 0.335), beta);
    p.kappa = kappa;
    p
}

/// A gated column of `n` = (L0, width, H0) Δx against the left wall of a floor `floor` Δx long,
/// periodic across (y), of material `(ρ0, μ, μ_b)`; the gate at L0 is deleted at
/// [`COLLAPSE_SETTLE`]; β on or off; the elastic model.
fn column(
    dx: f64,
    n: [usize; 3],
    floor: usize,
    (rho0, mu, mu_b): (f64, f64, f64),
    beta: bool,
) -> SphGranularParams {
    let [l0, w, h0] = n.map(|k| k as f64 * dx);
    let mut p = SphGranularParams::new(
        dx,
        [floor as f64 * dx, w, (1.5 * h0 / dx).ceil() * dx],
        [l0, w, h0],
    );
    p.periodic = [false, true, false];
    p.rho0 = rho0;
    p.mu_l = mu;
    p.basal_friction = Some(mu_b);
    p.dilation = beta;
    p.gates = vec![crate::params::Gate {
        face: "x_hi".into(),
        position: l0,
        remove_time: Some(COLLAPSE_SETTLE),
        velocity: None,
        start: 0.0,
    }];
    crate::validation::elastic_model(&mut p);
    p
}

/// Runs `p` in 0.01 s windows until it is at rest after [`COLLAPSE_SETTLE`] + 0.1 s (kinetic
/// energy density below `rest_ke_density` over [`crate::diagnostics::REST_HOLD`], see
/// [`crate::diagnostics::RestWindow`]) or `t_max`.
pub fn run_collapse(p: SphGranularParams, t_max: f64) -> Result<Collapse, String> {
    let t0 = Instant::now();
    let half = 0.5 * p.dx;
    let rest = p.rest_ke_density;
    let mut a = SphGranular::new(p).map_err(|e| e.to_string())?;
    let windows = (t_max / 0.01).round() as usize;
    let mut rest_window = crate::diagnostics::RestWindow::default();
    for w in 1..=windows {
        let t = 0.01 * w as f64;
        a.run_to(Time::from_secs(t)).map_err(|e| e.to_string())?;
        if t > COLLAPSE_SETTLE + 0.1 && rest_window.at_rest(t, a.ke_density(), rest) {
            break;
        }
    }
    let support = 2.0 * crate::kernel::H_OVER_DX * a.params().dx;
    let (front, detached) =
        crate::diagnostics::deposit_front(&a.positions()[..a.n_interior()], 0, support)
            .unwrap_or((f64::NAN, 0));
    Ok(Collapse {
        runout: a.max_coordinate(0, 1.0) + half,
        height: a.max_coordinate(2, 1.0) + half,
        front: front + half,
        detached,
        ke_density: a.ke_density(),
        steps: a.steps(),
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// Check 5, stiffness (Fig. 5.7a): the [`parametric_column`] of Table 5.5 at Δx = 1 cm with
/// κ = 1e5, 1e6, 1e7 Pa (β on, the [`crate::validation::layer_weight_model`]) runs stably with
/// the negotiated step (eq. 5.28 corrected) and its runout and height at rest (or `t_max`)
/// differ from κ = 1e5's by less than 5 %.
///
/// Decision (session 18): the thesis's study of Fig. 5.7 uses this column (L0 = 20 cm, H0 =
/// 13 cm); until session 17 the check ran Table 5.3's a = 2 grit column ([`gated_column`]),
/// whose thin, fast front is made of p = 0 particles (no yield stress under eq. 5.4) and goes
/// farther the stiffer the grains: in the layer_weight_model κ = 1e6 +0.9 % and κ = 1e7
/// +18.9 % on κ = 1e5's runout at 2 s, none at rest (`validation::stiffness`, where that column
/// stays as a diagnostic). Without the friction pressure floor of [`crate::surface_pressure`]
/// the a = 2 front depended on κ even more (+33.7 % from κ = 1e5 to 1e6 at 2 s on the
/// continuity density, +18.7 % on the Shepard density).
///
/// Measured (session 18, `SPH_DX=0.01 SPH_KAPPA=… SPH_CONTINUITY=1 SPH_EXTRAP=1 SPH_GRADLAT=1
/// SPH_LAYERW=1 … explore_stiffness_to_rest`, one thread each, two to three jobs on the two
/// cores): at 2 s κ = 1e5 L 0.3115 m, H 0.1267 m (14,143 steps, 143 s); κ = 1e6 L 0.3054 m
/// (−2.0 %), H 0.1282 m (+1.2 %) (44,393 steps, 517 s); κ = 1e7 L **0.3407 m (+9.4 %)**, H
/// 0.1294 m (+2.1 %) (140,204 steps, 1542 s; its runout fixed from 1.5 s on). At 6 s κ = 1e5
/// L 0.3359, H 0.1203 m; κ = 1e6 L 0.3265 m (−2.8 %), H 0.1258 m (+4.6 %). None at rest
/// (KE density 2e-3 to 0.11 J/m³): the deposits creep, κ = 1e5 at 4–6 mm/s at the front and
/// −1.6 mm/s at the top, so a reading at 8 s compares creep rates. **Why they creep**: half of
/// the kinetic energy is in 30–50 particles of the bottom layer moving at 5–11 cm/s (z 3–5 mm,
/// compressed to 1.008–1.019 ρ0), i.e. the basal layer slides under the μ_b = 0.335 cap of the
/// interior-boundary pairs: with the bulk law at the walls instead (`SPH_MUB=none`, a
/// diagnostic, not Table 5.5) the column is at rest at 2.0 s (KE density 2.1e-6 J/m³, L 0.2889
/// m, H 0.1293 m), κ = 1e6 nearly (2.0e-4 J/m³ at 2 s, L 0.3085 m, +6.8 %, H +0.5 %), and the a
/// = 2 column at 2.25 s (4.8e-6 J/m³). The runout's κ dependence is the thin front's, not the
/// creep's.
///
/// Session 19, with `basal_cap: interface` in the layer_weight_model (the layer on the wall
/// capped too, see [`crate::sub_yield::BasalCap::Interface`]; `SPH_TRACTION=interface
/// SPH_FRONT=1 SPH_PROFILE=1` added to the command above, three jobs on the two cores): the
/// creep is gone and the figures are deposits. κ = 1e5 **at rest** (9.4e-6 J/m³ at 2 s), L
/// 0.2852 m, H 0.1294 m (14,092 steps, 131 s); κ = 1e6 L **0.3141 m (+10.1 %)**, H 0.1299 m
/// (+0.4 %), 2.2e-4 J/m³ at 2 s (44,384 steps, 412 s); κ = 1e7 L **0.3387 m (+18.8 %)**, of which
/// a row of 6 particles thrown ahead (0.54 ρ0, p = 0): the deposit front
/// ([`crate::diagnostics::deposit_front`]) **0.3111 m (+9.1 %)**, H 0.1300 m (+0.5 %), 2.1e-3
/// J/m³ at 2 s (140,202 steps, 1232 s). The heights pass, the runouts fail; the surface profiles
/// h(x) in 1 cm bins differ from κ = 1e5's by 6.1 % and 7.0 % of its area (largest |Δh| 2.5 and
/// 2.3 cm). Tried on κ = 1e5 (to 1.5 s) with the session's first form of the cap (every
/// particle with a wall neighbour; L 0.2863 m, κ = 1e6 0.3141 m): step factor 0.1 L 0.2905 m, α = 0.5 0.2878 m, ν = 0.2
/// 0.2825 m, β off 0.3004 m (κ = 1e6 β off 0.3089 m, +2.8 %); β counted only below ρ0 0.2912 m
/// (κ = 1e6 0.3223 m), so the gap is not β's elastic part (see ARCHITECTURE, session 19).
///
/// Session 20, **why the stiffer column runs farther** (the same command, `SPH_FRONT=1` now
/// also prints β, and the moving particles' pressure layer by layer against the weight of
/// their stack, [`crate::diagnostics::overburden`]): the flowing base dilates. At 0.5 s the
/// moving particles (> 5 cm/s) of the four bottom layers at κ = 1e5 are half at p = 0, mean
/// p 417–543 Pa against an overburden of 589–930 Pa, ρ 0.961–1.000 ρ0; at κ = 1e6 (0.5–0.62
/// s) every one is at p = 0, ρ 0.83–0.94 ρ0, under 245–977 Pa of overburden, so the flowing
/// base has only the layer-weight floor's friction and the flow lasts longer (KE density at
/// 0.62 s 0.99 against 6.9 J/m³). The dilation is in the arrangement, not a drift of the
/// continuity density (bulk particles at p = 0: ρ 0.9869 ρ0, raw kernel sum 0.9868 ρ0): the
/// sheared lattice must open to pass, and a stiffer penalty opens it where a soft one
/// compresses. β adds to it: at 0.5 s the flowing particles' mean β is 0.106 (κ = 1e5) and
/// 0.189 (κ = 1e6). Without β (`SPH_BETA=0`) κ = 1e5 rests at 2 s (3.5e-6 J/m³), L 0.3016 m,
/// H 0.1294 m; κ = 1e6 L 0.3174 m (**+5.2 %**), H 0.1299 m (+0.4 %), 1.0e-4 J/m³; their 99th
/// percentiles of x differ by 1.2 % (0.2935 against 0.2970 m): the rest is a toe one particle
/// thick. With β the 99th percentiles differ by 6.4 % (0.2839 against 0.3021 m). Tried, not
/// kept: β as the volumetric strain over the last ε* = 0.1 of shear strain, counted only below
/// ρ0 (`dε_v/dγ` averaged, the direction of the thesis's eq. 5.22): the slow particles' mean
/// β fell from 0.029 to 0.003 at 0.5 s, and κ = 1e5 L 0.2933 m, κ = 1e6 0.3139 m (+7.0 %; 99th
/// percentiles +5.2 %). Tried, not kept: the friction pressure `max(p, λ ρ0 |g| depth)` for connected
/// particles (the stack's weight): with λ = 1 neither column collapses (the vertical face
/// stands: at a free face ‖τ‖ = 0.577 σ_v < μ σ_v), with λ = 0.6 κ = 1e5 gives L 0.2998 m
/// but the κ = 1e6 column stands (L 0.2032 m at 1 s): the lithostatic weight is not the
/// mean stress at a face.
///
/// **The fix (session 20): the artificial viscosity takes a loose particle's own sound speed,
/// zero** (`artificial_viscosity_sound: state`, [`crate::params::ViscositySound`], the
/// layer_weight_model's since this session; `SPH_AV_SOUND=state` on the command above). The
/// Monaghan term had used the jammed sound speed for every particle, so a dilated particle met
/// a viscosity `α c h ρ` with `c ∝ κ^½` whenever it closed on a neighbour: the stiffer the
/// grains, the longer the dilated base stayed open at p = 0. With the state's sound speed the
/// base recompacts: κ = 1e5 at rest at 2 s (1.2e-6 J/m³), L 0.2873 m, H 0.1294 m (14,095
/// steps, 119 s); κ = 1e6 L 0.2922 m from 0.75 s on (**+1.7 %**), H 0.1299 m (+0.4 %),
/// 3.7e-5 J/m³ at 2 s (44,384 steps, 463 s); κ = 1e7 L 0.2958 m (**+3.0 %**; its deposit
/// front, nothing thrown ahead), H 0.1300 m (+0.5 %), 2.3e-5 J/m³ at 2 s (140,195 steps, 1164
/// s; two to three jobs on the two cores). All within the 5 %: check 5's stiffness part passes
/// (not at the 1e-5 J/m³ rest criterion at 2 s for κ ≥ 1e6, but the runouts fixed from 0.75 s
/// and 1.25 s on).
///
/// Session 22, [`crate::validation::switched_layer_weight_model`] (the command above with
/// `SPH_AV_SWITCH=balsara_yielding`; four to five jobs on the two cores): κ = 1e5 L 0.3008 m,
/// H 0.1294 m, 9.7e-6 J/m³ at 2 s (296 s); κ = 1e6 L **0.2983 m (−0.8 %)** from 0.75 s on,
/// H 0.1299 m (+0.4 %), 4.0e-5 J/m³ at 2 s (44,385 steps, 843 s); κ = 1e7 L **0.2896 m
/// (−3.7 %)** at 1 s (fixed from 0.75 s), H 0.1300 m (+0.5 %), 1.4e-5 J/m³ (70,119 steps,
/// 1662 s to 1.5 s; stopped there). Within the 5 %.
pub fn stiffness_checks(t_max: f64) -> Vec<CheckLine> {
    let runs = [1e5, 1e6, 1e7].map(|kappa| {
        let mut p = parametric_column(0.01, kappa, true, 6);
        crate::validation::switched_layer_weight_model(&mut p);
        (format!("sph_collapse_kappa{kappa:.0e}"), p)
    });
    deposit_checks(&runs, 0, t_max)
}

/// Check 5's spacings (m), coarsest first: the thesis's three (Fig. 5.7c). Since session 21
/// the 0.25 cm column (24,960 particles, about 1.5 h here alone) is in the check, and the 5 %
/// is judged against it.
pub const RESOLUTION_SPACINGS: [f64; 3] = [0.01, 0.005, 0.0025];

/// The longest check 5's resolution runs go (s): the measured runouts are fixed from 0.75–1 s.
pub const RESOLUTION_T_MAX: f64 = 2.0;

/// Check 5, resolution (Fig. 5.7c): the [`parametric_column`] at each spacing of `dxs` (m,
/// coarsest first; κ = 1e5, β on, the layer_weight_model with the floor's length
/// `surface_pressure_length` held at the coarsest spacing), each to rest or `t_max`: runout,
/// height and run time of each (logged: the error-against-run-time table of this solver), and
/// the check that each coarser deposit lies within 5 % of the finest one (decision: the thesis
/// finds the 1 cm deposit "nearly identical" to the 0.25 cm one and gives no number; 5 % is the
/// stiffness criterion's).
///
/// Decision (session 21): a resolution study refines one model, so the layer-weight floor
/// `ρ0 |g| ℓ/2` ([`crate::surface_pressure`]) keeps one length ℓ at every spacing. With ℓ = Δx
/// (the default) the floor is the surface layer's own weight and vanishes under refinement, so
/// each spacing runs a weaker model of the dilated (p = 0) flowing particles, and the runout
/// grows without converging: L 0.2873 / 0.3087 / 0.3394 m at Δx = 1 / 0.5 / 0.25 cm (the
/// 0.25 cm run stopped at 0.75 s, nothing faster than 5 cm/s, KE 4.5e-3 J/m³; its 99th
/// percentile of x 0.2966 against 0.2788 m at 1 cm, so the body of the deposit moves too, not
/// only a toe). Holding ℓ at 1 cm halves that growth but does not remove it (figures below).
///
/// Measured (session 18, κ = 1e5, to 2 s, not at rest; `SPH_DX=0.01|0.005 … explore_stiffness_to_rest`,
/// one thread, loaded), the error-against-run-time table: Δx = 1 cm, 1,560 particles, 14,143
/// steps, 143 s: L 0.3115 m, H 0.1267 m; Δx = 0.5 cm, 6,240 particles, 28,326 steps, 1211 s:
/// L 0.3349 m, H 0.1277 m. The 1 cm runout is **7.0 % short** of the 0.5 cm one (fails the 5 %),
/// its height 0.8 % low; at 0.75 s already 0.2904 against 0.3310 m (the finer front runs out
/// farther while flowing). Δx = 0.25 cm (24,960 particles, four times the 1 cm steps) not run:
/// about 8 times the 0.5 cm run.
///
/// Session 19, `basal_cap: interface` (the model's; `SPH_TRACTION=interface SPH_FRONT=1
/// SPH_PROFILE=1` added, three jobs on the two cores), to 2 s: Δx = 1 cm at rest, L 0.2852 m,
/// H 0.1294 m (14,092 steps, 131 s); Δx = 0.5 cm L 0.3097 m (its deposit front, no particle
/// detached), H 0.1292 m, 4.0e-4 J/m³ (28,203 steps, 727 s; runout fixed from 1 s). The 1 cm
/// runout is **7.9 % short** (fails), its height +0.2 %; the surface profiles differ by 4.6 %
/// of the 0.5 cm deposit's area (largest |Δh| 2.2 cm).
///
/// Session 20, `artificial_viscosity_sound: state` (the model's; `SPH_AV_SOUND=state`), to 2 s:
/// Δx = 1 cm at rest, L 0.2873 m, H 0.1294 m (14,095 steps, 119 s); Δx = 0.5 cm L 0.3087 m, H
/// 0.1292 m, 3.9e-4 J/m³ (28,208 steps, 898 s; runout fixed from 1 s). The 1 cm runout is
/// **6.9 % short** (still fails), its height +0.2 %.
///
/// Session 21 (the same command and columns; two or three jobs on the two cores): half of the
/// growth is the floor's length. Held at 1 cm (`surface_pressure_length: 0.01`;
/// `SPH_FLOOR_LEN=0.01`), Δx = 0.5 cm gives L **0.2926 m** (28,196 steps, 776 s; 4.7e-4 J/m³
/// at 2 s), H 0.1293 m, and Δx = 0.25 cm **0.3093 m** at 0.75 and 0.875 s (5.1e-4 J/m³,
/// 24,773 steps, 2560 s; stopped there), H 0.1292 m: against the 0.25 cm column the 1 cm runout is **−7.1 %**, the 0.5 cm
/// one **−5.4 %** (both fail the 5 %), the heights within 0.2 %. Not the
/// cause (each 1 cm / 0.5 cm, ℓ = Δx): the artificial viscosity's α (α = 0.5: 0.2990 /
/// 0.3044 m, −1.8 %, but the 1 cm column then does not settle, 4.7e-5 J/m³ at 2 s; α = 0.25 at
/// 1 cm 0.2985 m), its relative velocity less the pair's linear reconstruction (Christensen
/// 1990; 0.2841 / 0.3112 m at 1.5 s, −8.7 %; not kept), the basal friction on the normal
/// stress at the wall face instead of at the first particle's centre (p + ρ0 g_n d; 0.2930 /
/// 0.3150 m, −7.0 %; not kept). Single runs move by ±2.5 % under such changes at one spacing.
///
/// **Session 22: the artificial viscosity was the rest of it.** The Monaghan term is a shear
/// viscosity of order α c h (see [`crate::params::ViscositySwitch`]), so it too weakens with
/// Δx. Taken off the shear of flowing material by the Balsara switch, the runout no longer
/// grows under refinement; check 5 now runs [`crate::validation::switched_layer_weight_model`].
/// Same command with `SPH_AV_SWITCH=…` (ℓ = 1 cm; four to five jobs on the two cores):
///
/// | switch | Δx = 1 cm | 0.5 cm | 0.25 cm |
/// |---|---|---|---|
/// | none (session 21) | 0.2873 / 0.1294 | 0.2926 / 0.1293 | 0.3093 / 0.1292 |
/// | `balsara` (everywhere) | 0.3002 / 0.1291, not at rest (7.5e-3 J/m³ at 2 s, an elastic mode of the deposit grows) | 0.2994 / 0.1289 at 1.25 s | — |
/// | yield test only (the first form) | 0.3048 / 0.1295, at rest at 1.75 s, 170 s | 0.3084 / 0.1292, 999 s | **0.3108** / 0.1291 at 0.75 s (1.1e-3 J/m³, 21,287 steps, 2913 s; stopped) |
/// | `balsara_yielding` (yield and ‖D‖ ≥ D_min) | **0.3008** / 0.1294, 9.7e-6 J/m³ at 2 s, 296 s | **0.2954** / 0.1292 from 0.75 s (5.0e-5 J/m³ at 1 s, 780 s) | **0.3117** / 0.1291 from 0.75 s to 1 s (4.5e-3 J/m³ at 1 s, 28,326 steps, 4202 s beside 1–3 other jobs; session 23) |
///
/// (L / H in m.) The first form passes at all three spacings (1 cm −1.9 %, 0.5 cm −0.8 %
/// against 0.25 cm); the committed rule does not: against its 0.25 cm column the 1 cm runout
/// is −3.5 % (passes) and the 0.5 cm one **−5.2 %** (fails the 5 % by 0.2 %), not monotonic in
/// Δx (1 cm above 0.5 cm). The rate test `‖D‖ ≥ D_min` depends on the spacing (a finer
/// front has steeper gradients, so more of it counts as flowing); that is the next thing to
/// look at. Heights within 0.3 % throughout.
pub fn resolution_checks(dxs: &[f64], t_max: f64) -> Vec<CheckLine> {
    let runs: Vec<(String, SphGranularParams)> = dxs
        .iter()
        .map(|&dx| {
            let mut p = parametric_column(dx, 1e5, true, 6);
            crate::validation::switched_layer_weight_model(&mut p);
            // one model refined: the floor's length held at the coarsest spacing
            p.surface_pressure_length = dxs.first().copied();
            (format!("sph_collapse_dx{}mm", (dx * 1e4).round() / 10.0), p)
        })
        .collect();
    deposit_checks(&runs, dxs.len().saturating_sub(1), t_max)
}

/// Runs each named column to rest (or `t_max`) and checks the runout and height of every run
/// but `reference` against that run's, 5 % relative (lines `<name>_runout`, `<name>_height`,
/// each with its run's wall time); a run that fails (an instability, a NaN) gives a NaN
/// `<name>_stable` line, and with a failed reference every other run's lines are NaN too.
fn deposit_checks(
    runs: &[(String, SphGranularParams)],
    reference: usize,
    t_max: f64,
) -> Vec<CheckLine> {
    let done: Vec<Result<Collapse, String>> = runs
        .iter()
        .map(|(tag, p)| {
            let r = run_collapse(p.clone(), t_max);
            match &r {
                Ok(c) => tracing::info!(
                    "{tag}: L {:.4} m (deposit front {:.4} m, {} detached), H {:.4} m, KE density {:.3e} J/m³, {} steps, {:.0} s",
                    c.runout,
                    c.front,
                    c.detached,
                    c.height,
                    c.ke_density,
                    c.steps,
                    c.wall_s
                ),
                Err(e) => tracing::error!("{tag}: {e}"),
            }
            r
        })
        .collect();
    let base = done.get(reference).and_then(|r| r.as_ref().ok());
    let mut out = Vec::new();
    for (k, ((tag, _), r)) in runs.iter().zip(&done).enumerate() {
        let c = match r {
            Ok(c) => c,
            Err(_) => {
                out.push(CheckLine::new(
                    &format!("{tag}_stable"),
                    f64::NAN,
                    0.0,
                    0.0,
                    ErrorKind::Absolute,
                    0.0,
                ));
                continue;
            }
        };
        if k == reference {
            continue;
        }
        let (l, f, h) = base.map_or((f64::NAN, f64::NAN, f64::NAN), |b| {
            (b.runout, b.front, b.height)
        });
        for (what, value, want) in [
            ("runout", c.runout, l),
            ("front", c.front, f),
            ("height", c.height, h),
        ] {
            out.push(CheckLine::new(
                &format!("{tag}_{what}"),
                value,
                want,
                0.05,
                ErrorKind::Relative,
                c.wall_s,
            ));
        }
    }
    out
}

/// Eq. (5.32) fitted by least squares in log space: `(λ, α)` of `y = λ a^α`.
pub fn power_law(a: &[f64], y: &[f64]) -> Option<(f64, f64)> {
    let la: Vec<f64> = a.iter().map(|x| x.ln()).collect();
    let ly: Vec<f64> = y.iter().map(|x| x.ln()).collect();
    crate::diagnostics::fit_line(&la, &ly).map(|f| (f.intercept.exp(), f.slope))
}

/// The material model of a collapse series ([`run_series`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CollapseModel {
    /// [`gated_column`]'s [`crate::validation::elastic_model`] (Shepard density).
    Elastic,
    /// [`crate::validation::layer_weight_model`] on top (continuity density, extrapolated
    /// boundary, lattice gradient, the friction pressure floor), as checks 2 and 5.
    LayerWeight,
}

impl CollapseModel {
    /// Applies the model to a [`gated_column`].
    pub fn apply(self, p: &mut SphGranularParams) {
        if self == CollapseModel::LayerWeight {
            crate::validation::layer_weight_model(p);
        }
    }
}

/// One eq. (5.32) series: the gated columns ([`gated_column`]) of the aspect ratios `ratios`
/// in `model`, each run to rest (at most `t_max` s), with the periodic width (y) set to
/// `width` Δx when given; `report` sees each run's outcome. Failed runs are left out of the
/// series.
pub fn run_series(
    material: Material,
    beta: bool,
    model: CollapseModel,
    t_max: f64,
    ratios: &[usize],
    width: Option<usize>,
    mut report: impl FnMut(usize, &Result<Collapse, String>),
) -> Series {
    let l0 = material.l0();
    let mut s = Series::default();
    for &a in ratios {
        // Floor long enough for (L − L0)/L0 ≈ 2 a^0.72 (Table 5.4, β = 0) plus margin.
        let mut p = gated_column(material, a as f64, beta, 3 + 2 * a);
        model.apply(&mut p);
        if let Some(w) = width {
            let w = p.box_lo[1] + w as f64 * p.dx;
            p.box_hi[1] = w;
            p.block_hi[1] = w;
        }
        let h0 = p.block_hi[2];
        let r = run_collapse(p, t_max);
        report(a, &r);
        if let Ok(c) = r {
            s.a.push(h0 / l0);
            s.h_ratio.push(h0 / c.height);
            s.l_ratio.push((c.runout - l0) / l0);
            s.wall_s += c.wall_s;
        }
    }
    s
}

/// The measured points of one eq. (5.32) series ([`run_series`]).
#[derive(Debug, Clone, Default)]
pub struct Series {
    /// Aspect ratios a = H0/L0.
    pub a: Vec<f64>,
    /// H0/H.
    pub h_ratio: Vec<f64>,
    /// (L − L0)/L0.
    pub l_ratio: Vec<f64>,
    /// Wall time of the runs (s).
    pub wall_s: f64,
}

impl Series {
    /// Eq. (5.32) fits `((λ1, α1), (λ2, α2))` of `H0/H = λ1 a^α1` and `(L − L0)/L0 = λ2 a^α2`.
    pub fn fit(&self) -> Option<((f64, f64), (f64, f64))> {
        Some((
            power_law(&self.a, &self.h_ratio)?,
            power_law(&self.a, &self.l_ratio)?,
        ))
    }
}

/// The aspect ratios of check 4's series (all above the thesis's fit threshold 1.7).
///
/// Decision (session 21): seven, a = 2 to 8, where sessions 4–20 ran four (2, 3, 4, 6) to save
/// time; the thesis fits 19 columns of grit and 13 of glass. With four points the shortest
/// column carries the fit: glass with β in the layer_weight_model (session 20, to 3 s) gave α2
/// = 1.127 over 2, 3, 4, 6, 1.065 over 2 to 8, and 0.934 over 3 to 8.
pub const SCALING_RATIOS: [usize; 7] = [2, 3, 4, 5, 6, 7, 8];

/// The periodic width of check 4's columns (Δx): as check 5's ([`parametric_column`]), a
/// periodic axis gives the same quasi-two-dimensional collapse at any width above the 5.3 Δx it
/// needs.
pub const SCALING_WIDTH: usize = 6;

/// The longest check 4's runs go (s): the measured deposits are fixed well before (at 3 s the
/// runs not yet at rest hold 6e-5 to 1.7e-3 J/m³).
pub const SCALING_T_MAX: f64 = 3.0;

/// Check 4: gated columns of Table 5.3 grit and glass ([`gated_column`], [`SCALING_WIDTH`] Δx
/// wide) of the aspect ratios [`SCALING_RATIOS`], each run to rest (at most `t_max` s) in the
/// [`crate::validation::layer_weight_model`] of checks 2 and 5; eq. (5.32) fitted: with β, α1
/// in [0.5, 0.75] and α2 in [0.8, 1.1] for both materials (Balmforth & Kerswell 2005: α1 ≈ 0.6,
/// α2 = 0.9 ± 0.1; thesis Table 5.4); without β reported.
///
/// History: sessions 4–19 ran [`CollapseModel::Elastic`] (Shepard density) over a = 2, 3, 4, 6,
/// 8 Δx wide: with β grit α1 0.572, α2 0.978, glass α1 0.484, α2 1.130 (to 1.5 s, not at rest);
/// the layer_weight_model then failed α1 (0.467 grit, 0.494 glass, session 7; 0.469 glass,
/// session 19). Session 20's `artificial_viscosity_sound: state` brought it to grit α1 0.572,
/// α2 1.008, glass α1 0.580, α2 1.127 (a = 2, 3, 4, 6, width 6 Δx, to 3 s), and session 21
/// moved the check to this model over seven ratios (figures in the ignored test
/// `collapse_scaling_matches_balmforth_kerswell`).
pub fn scaling_checks(t_max: f64) -> Vec<CheckLine> {
    let mut out = Vec::new();
    for material in [Material::Grit, Material::Glass] {
        let name = format!("{material:?}").to_lowercase();
        for dilation in [true, false] {
            let series = run_series(
                material,
                dilation,
                CollapseModel::LayerWeight,
                t_max,
                &SCALING_RATIOS,
                Some(SCALING_WIDTH),
                |a, r| {
                    match r {
                Ok(c) => tracing::info!(
                    "{name} a = {a}, β {dilation}: L {:.4} m, H {:.4} m, KE density {:.2e}, {:.0} s",
                    c.runout,
                    c.height,
                    c.ke_density,
                    c.wall_s
                ),
                Err(e) => tracing::error!("{name} a = {a}: {e}"),
            }
                },
            );
            let wall = series.wall_s;
            let tag = if dilation { "beta" } else { "nobeta" };
            let (a1, a2) = match series.fit() {
                Some((h, l)) if series.a.len() == SCALING_RATIOS.len() => {
                    tracing::info!(
                        "{name} β {dilation}: λ1 {:.3} α1 {:.3}, λ2 {:.3} α2 {:.3}",
                        h.0,
                        h.1,
                        l.0,
                        l.1
                    );
                    (h.1, l.1)
                }
                _ => (f64::NAN, f64::NAN),
            };
            if dilation {
                out.push(CheckLine::new(
                    &format!("sph_collapse_{name}_{tag}_alpha1"),
                    a1,
                    0.625,
                    0.125,
                    ErrorKind::Absolute,
                    wall,
                ));
                out.push(CheckLine::new(
                    &format!("sph_collapse_{name}_{tag}_alpha2"),
                    a2,
                    0.95,
                    0.15,
                    ErrorKind::Absolute,
                    wall,
                ));
            } else {
                tracing::info!("sph_collapse_{name}_{tag}: α1 {a1:.3}, α2 {a2:.3} (reported)");
            }
        }
    }
    out
}

/// Table 5.6 (ch. 5.4.4): glass beads, a column 20 cm (x) × 14 cm (z) × 10 cm (y) behind a gate
/// at x = 20 cm on a plane inclined at `theta_deg` (gravity tilted from t = 0), settled for
/// [`INCLINE_SETTLE`] s, then the gate is lifted at 2 m/s; periodic across (y) or between
/// sidewalls; β on or off; with the [`crate::validation::elastic_model`] so it comes to rest.
/// Floor 1.2 m long.
pub fn incline_params(theta_deg: f64, sidewalls: bool, beta: bool) -> SphGranularParams {
    let mut p = SphGranularParams::new(0.01, [1.2, 0.1, 0.3], [0.2, 0.1, 0.14]);
    p.periodic = [false, !sidewalls, false];
    p.walls = Some(if sidewalls {
        vec![
            "x_lo".into(),
            "x_hi".into(),
            "y_lo".into(),
            "y_hi".into(),
            "z_lo".into(),
        ]
    } else {
        vec!["x_lo".into(), "x_hi".into(), "z_lo".into()]
    });
    p.rho0 = 1550.0;
    p.mu_l = 0.435;
    p.basal_friction = Some(0.435);
    p.dilation = beta;
    let th = theta_deg.to_radians();
    p.gravity = [9.81 * th.sin(), 0.0, -9.81 * th.cos()];
    p.gates = vec![crate::params::Gate {
        face: "x_hi".into(),
        position: 0.2,
        remove_time: None,
        velocity: Some([0.0, 0.0, 2.0]),
        start: INCLINE_SETTLE,
    }];
    crate::validation::elastic_model(&mut p);
    p
}

/// Settling time before the gate is lifted in [`incline_params`] (s).
pub const INCLINE_SETTLE: f64 = 0.5;

/// Outcome of [`run_incline`]: surface profiles `h(x)` (2 cm bins, top of the highest particle
/// in each) at the requested times after the lift and at the end (the deposit), the runout
/// (largest x plus Δx/2) and the height `H` (largest z plus Δx/2, normal to the plane: the box is
/// not tilted, gravity is) at the end.
#[derive(Clone, Debug)]
pub struct InclineCollapse {
    pub profiles: Vec<(f64, Vec<(f64, f64)>)>,
    /// `h(x)` at `t_end` (the deposit when at rest).
    pub deposit: Vec<(f64, f64)>,
    pub runout: f64,
    pub height: f64,
    pub t_end: f64,
    pub ke_density: f64,
    pub wall_s: f64,
}

/// Runs [`incline_params`] until rest (after the last of `times`) or `t_max` after the lift.
///
/// Measured (`explore_incline`, θ = 10°, no sidewalls, β, under load, 1194 s): the front at
/// x ≈ 0.21, 0.27, 0.45 m at 0.1, 0.2, 0.4 s after the lift (2 cm bins), the top of the column
/// 0.133, 0.128, 0.111 m at the back wall, material dragged up to 0.165 m beside the rising gate
/// at 0.1 s; runout 0.578 m at 2.5 s, not yet at rest (KE density 7.3e-4 J/m³).
///
/// Session 5, no sidewalls, β, 2.5 s after the lift, one thread each, loaded (the data, table and
/// plot: `solvers/sph/docs/check7/`): runout L / height H = 0.380 / 0.135 m at θ = 0° (521 s),
/// 0.578 / 0.099 m at 10° (700 s; the same runout as above), 1.135 / 0.071 m at 16° (699 s),
/// 1.201 / 0.036 m at 22° (890 s: the material reaches the far wall of the 1.2 m floor and
/// piles against it). None is at rest by the 1e-5 J/m³ criterion (KE density 7e-4 to 2e-2
/// J/m³). Without β: 0.389 / 0.134 m at 0° (258 s), 0.579 / 0.091 m at 10° (394 s), 1.193 /
/// 0.065 m at 16° (320 s): β lowers the runout (2 %, 0.05 %, 5 %) and keeps the deposit higher
/// (H +1 %, +9 %, +8 %). With
/// sidewalls the box gains two wall lattices along the whole floor; θ = 22° with sidewalls had
/// not finished after 12 min and was stopped.
pub fn run_incline(
    theta_deg: f64,
    sidewalls: bool,
    beta: bool,
    times: &[f64],
    t_max: f64,
) -> Result<InclineCollapse, String> {
    let t0 = Instant::now();
    let p = incline_params(theta_deg, sidewalls, beta);
    let (rest, half) = (p.rest_ke_density, 0.5 * p.dx);
    let mut a = SphGranular::new(p).map_err(|e| e.to_string())?;
    let mut profiles = Vec::new();
    let mut next = 0;
    let windows = ((INCLINE_SETTLE + t_max) / 0.01).round() as usize;
    let mut t_end = t_max;
    let mut rest_window = crate::diagnostics::RestWindow::default();
    let profile = |a: &SphGranular| {
        let n = a.n_interior();
        crate::diagnostics::surface_profile(&a.positions()[..n], 0, 2, 0.0, 1.2, 60, half)
    };
    for w in 1..=windows {
        let t = 0.01 * w as f64;
        a.run_to(Time::from_secs(t)).map_err(|e| e.to_string())?;
        let after = t - INCLINE_SETTLE;
        if next < times.len() && after >= times[next] - 1e-9 {
            profiles.push((times[next], profile(&a)));
            next += 1;
        }
        if next == times.len() && after > 0.1 && rest_window.at_rest(t, a.ke_density(), rest) {
            t_end = after;
            break;
        }
    }
    Ok(InclineCollapse {
        profiles,
        deposit: profile(&a),
        runout: a.max_coordinate(0, 1.0) + half,
        height: a.max_coordinate(2, 1.0) + half,
        t_end,
        ke_density: a.ke_density(),
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gated_columns_of_both_materials_build_with_the_table_geometry() {
        // Table 5.3: L0 = 9 cm (grit, Δx = 1 cm) and 2.5 cm (glass, 0.5 cm); H0 = a L0; the
        // gate at L0 holds 3 layers × 8 × (box height) sites.
        for (m, l0, dx) in [
            (Material::Grit, 0.09, 0.01),
            (Material::Glass, 0.025, 0.005),
        ] {
            for a in [2usize, 3, 4, 6] {
                let p = gated_column(m, a as f64, true, 3 + 2 * a);
                let lay = crate::params::validate(&p).unwrap_or_else(|e| panic!("{m:?} {a}: {e}"));
                assert!((p.block_hi[0] - l0).abs() < 1e-12 && (p.dx - dx).abs() < 1e-15);
                assert!((p.block_hi[2] - a as f64 * l0).abs() < 1e-9, "{m:?} {a}");
                assert_eq!(lay.gates, vec![(0, true, l0)]);
                assert_eq!(lay.removals.len(), 1);
            }
        }
    }

    #[test]
    fn parametric_column_has_the_table_5_5_geometry_at_every_spacing() {
        // Ch. 5.4.3.2: L0 = 20 cm, H0 = 13 cm; Table 5.5 grit; at Δx = 1 cm the thesis's 18 cm
        // width holds 20 × 18 × 13 = 4,680 particles; 6 Δx wide here.
        for (dx, nl, nz) in [(0.01, 20, 13), (0.005, 40, 26), (0.0025, 80, 52)] {
            let p = parametric_column(dx, 1e6, false, 6);
            let lay = crate::params::validate(&p).unwrap_or_else(|e| panic!("{dx}: {e}"));
            assert!((p.block_hi[0] - 0.2).abs() < 1e-12 && (p.block_hi[2] - 0.13).abs() < 1e-12);
            assert!((p.block_hi[1] - 6.0 * dx).abs() < 1e-12 && (p.box_hi[0] - 0.6).abs() < 1e-12);
            assert_eq!(
                (p.rho0, p.mu_l, p.basal_friction),
                (1404.0, 0.74, Some(0.335))
            );
            assert_eq!((p.kappa, p.dilation), (1e6, false));
            assert_eq!(lay.gates, vec![(0, true, 0.2)]);
            if dx > 0.004 {
                let a = SphGranular::new(p).unwrap();
                assert_eq!(a.n_interior(), nl * 6 * nz, "{dx}");
            }
        }
    }

    #[test]
    fn collapse_model_layer_weight_is_the_validation_model() {
        // CollapseModel::LayerWeight is validation::layer_weight_model on a gated column (no
        // settings of its own); Elastic leaves gated_column's elastic model as it is.
        let base = gated_column(Material::Glass, 2.0, true, 7);
        let mut e = base.clone();
        CollapseModel::Elastic.apply(&mut e);
        assert_eq!(e, base);
        let mut lw = base.clone();
        CollapseModel::LayerWeight.apply(&mut lw);
        let mut want = base.clone();
        crate::validation::layer_weight_model(&mut want);
        assert_eq!(lw, want);
        assert_ne!(lw, base);
        assert_eq!(
            lw.surface_pressure,
            crate::params::SurfacePressure::LayerWeight
        );
    }

    /// The rest criterion of ch. 5.4.1 on a collapse with basal friction below the bulk's: the
    /// Table 5.5 column at Δx = 2 cm (390 particles, μ = 0.74 over μ_b = 0.335) in the
    /// layer_weight_model, and in check 5's model with the viscosity switch, must come to rest
    /// (KE density below 1e-5 J/m³ for 0.1 s) within 4 s.
    /// Measured (session 19): at rest, 8.1e-6 J/m³ after 13,032 steps (about 3.7 s), L 0.2665
    /// m, H 0.1393 m, 31–60 s; with `traction` (wall pairs only; `SPH_DX=0.02
    /// SPH_TRACTION=traction SPH_T=3 … explore_stiffness_to_rest`) 6.7e-2 J/m³ at 3 s, the
    /// bottom layer still sliding, L 0.284 m and growing. Session 22 (this test, beside two other
    /// jobs): the layer_weight_model at rest after 5,187 steps (4.1e-6 J/m³), L 0.2640 m, H
    /// 0.1393 m, 31 s; with `balsara_yielding` after 5,295 steps (2.9e-6 J/m³), L 0.2800 m, H
    /// 0.1389 m, 34 s.
    #[test]
    fn coarse_column_with_a_weaker_base_comes_to_rest() {
        type Model = fn(&mut SphGranularParams);
        let models: [(&str, Model); 2] = [
            ("layer_weight_model", crate::validation::layer_weight_model),
            (
                "switched_layer_weight_model",
                crate::validation::switched_layer_weight_model,
            ),
        ];
        for (name, model) in models {
            let mut p = parametric_column(0.02, 1e5, true, 6);
            model(&mut p);
            let rest = p.rest_ke_density;
            let c = run_collapse(p, 4.0).unwrap();
            eprintln!(
                "{name}, Δx 2 cm: L {:.4} m, H {:.4} m, KE density {:.2e} J/m³, {} steps, {:.0} s",
                c.runout, c.height, c.ke_density, c.steps, c.wall_s
            );
            assert!(
                c.ke_density < rest,
                "{name}: KE density {} J/m³ at the end",
                c.ke_density
            );
        }
    }

    #[test]
    fn power_law_fit_recovers_an_exact_law() {
        let a = [2.0, 3.0, 4.0, 6.0];
        let y: Vec<f64> = a.iter().map(|x: &f64| 1.3 * x.powf(0.6)).collect();
        let (l, al) = super::power_law(&a, &y).unwrap();
        assert!(
            (l - 1.3).abs() < 1e-12 && (al - 0.6).abs() < 1e-12,
            "{l} {al}"
        );
    }
}

#[cfg(test)]
mod slow {
    #[test]
    #[ignore = "check 5 (stiffness), the Table 5.5 column (1,560 particles) at κ = 1e5, 1e6, 1e7 to rest or 3 s, in the switched_layer_weight_model: long (κ = 1e7 about 20 min per 2 s here); measured (session 22, explore_stiffness_to_rest with SPH_DX=0.01 SPH_CONTINUITY=1 SPH_EXTRAP=1 SPH_GRADLAT=1 SPH_LAYERW=1 SPH_TRACTION=interface SPH_AV_SOUND=state SPH_AV_SWITCH=balsara_yielding, loaded): κ = 1e5 L 0.3008 m (2 s); κ = 1e6 L −0.8 %, H +0.4 % (2 s); κ = 1e7 L −3.7 %, H +0.5 % (to 1.5 s); see stiffness_checks"]
    fn stiffness_does_not_change_the_deposit() {
        let lines = super::stiffness_checks(3.0);
        for c in &lines {
            eprintln!("{c}");
        }
        assert!(lines.iter().all(|c| c.pass));
    }

    #[test]
    #[ignore = "check 5 (resolution), the Table 5.5 column at Δx = 1, 0.5 and 0.25 cm to rest or 2 s, the floor's length held at 1 cm, the switched_layer_weight_model (the 0.25 cm run about 1 h here alone): not run as such; measured (session 22, explore_stiffness_to_rest with SPH_DX=0.01|0.005 SPH_FLOOR_LEN=0.01 SPH_AV_SWITCH=balsara_yielding, loaded): 0.3008 / 0.2954 / 0.3117 m at 1 / 0.5 / 0.25 cm (−3.5 %, −5.2 %: fails by 0.2 %; session 23, 4202 s for 0.25 cm to 1 s); the switch's first form (yield test only) 0.3048 / 0.3084 / 0.3108 m (−1.9 %, −0.8 %); without the switch 0.2873 / 0.2926 / 0.3093 m (fail; see resolution_checks)"]
    fn resolution_does_not_change_the_deposit() {
        let lines = super::resolution_checks(&super::RESOLUTION_SPACINGS, super::RESOLUTION_T_MAX);
        for c in &lines {
            eprintln!("{c}");
        }
        assert!(lines.iter().all(|c| c.pass));
    }

    #[test]
    #[ignore = "check 4 (scaling), 28 gated collapse runs to rest or 3 s (grit and glass, a = 2 to 8, β on/off, width 6 Δx, the layer_weight_model), not run as such (about 2.5 h here); measured with the collapse_scaling example (SPH_MODEL=layer_weight, width 6 Δx, to 3 s, one thread per job, two to three jobs; a = 2, 3, 4, 6 in session 20, 5, 7, 8 in session 21, the same physics): with β grit α1 0.555, α2 0.936 (pass, 2136 s), glass α1 0.549, α2 1.065 (pass, 1477 s); over a = 2, 3, 4, 6 only glass α2 was 1.127; without β (reported, session 21) grit α1 0.505, α2 0.928 (1475 s), glass α1 0.583, α2 1.076 (1036 s). History in scaling_checks"]
    fn collapse_scaling_matches_balmforth_kerswell() {
        let lines = super::scaling_checks(super::SCALING_T_MAX);
        for c in &lines {
            eprintln!("{c}");
        }
        assert!(lines.iter().all(|c| c.pass));
    }

    #[test]
    #[ignore = "check 7, one case (SPH_THETA, SPH_SIDEWALLS=1, SPH_BETA=0, SPH_OUT=file): profiles at 0.1, 0.2, 0.4 s after the lift, runout and H at rest or 2.5 s; 9-15 min per case without sidewalls (one thread, loaded), see run_incline"]
    fn explore_incline() {
        let theta: f64 = crate::env_or("SPH_THETA", 10.0);
        let side = std::env::var("SPH_SIDEWALLS").is_ok_and(|s| s == "1");
        let beta = std::env::var("SPH_BETA").map_or(true, |b| b != "0");
        let t_max: f64 = crate::env_or("SPH_T", 2.5);
        let r = super::run_incline(theta, side, beta, &[0.1, 0.2, 0.4], t_max).expect("run");
        for (t, prof) in &r.profiles {
            let row: Vec<String> = prof.iter().map(|(x, h)| format!("{x:.2}:{h:.3}")).collect();
            eprintln!(
                "theta {theta} side {side} beta {beta} t {t}: {}",
                row.join(" ")
            );
        }
        eprintln!(
            "theta {theta} side {side} beta {beta}: runout {:.4} m, H {:.4} m at t = {:.2} s after the lift, KE density {:e} (exact), {:.0} s wall",
            r.runout, r.height, r.t_end, r.ke_density, r.wall_s
        );
        // SPH_OUT=path: append one line per case (the input of the check-7 table and plot):
        // `theta sidewalls beta runout H t_end ke_density wall_s | x:h ...` (the deposit), then
        // ` | @t x:h ...` for each profile time after the lift.
        if let Ok(path) = std::env::var("SPH_OUT") {
            use std::io::Write;
            let pts = |p: &[(f64, f64)]| {
                let v: Vec<String> = p.iter().map(|(x, h)| format!("{x:.3}:{h:.4}")).collect();
                v.join(" ")
            };
            let times: String = r
                .profiles
                .iter()
                .map(|(t, prof)| format!(" | @{t} {}", pts(prof)))
                .collect();
            let line = format!(
                "{theta} {} {} {:.4} {:.4} {:.2} {:.3e} {:.0} | {}{times}\n",
                u8::from(side),
                u8::from(beta),
                r.runout,
                r.height,
                r.t_end,
                r.ke_density,
                r.wall_s,
                pts(&r.deposit)
            );
            let mut f = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(&path)
                .expect("SPH_OUT file");
            f.write_all(line.as_bytes()).expect("write SPH_OUT");
        }
    }

    #[test]
    #[ignore = "diagnostic"]
    fn explore_collapse() {
        let kappa: f64 = crate::env_or("SPH_KAPPA", 1e5);
        let t: f64 = crate::env_or("SPH_T", 1.0);
        let mut p = super::gated_column(super::Material::Grit, 2.0, true, 6);
        p.kappa = kappa;
        let c = super::run_collapse(p, t);
        eprintln!("kappa {kappa:e} t_max {t} {c:?}");
    }
}
