//! The simple-shear cell of thesis ch. 4.3.1 and its friction-law diagnostics (eqs. 4.6-4.11).
//!
//! Set-up: bidisperse spheres, diameters `(1 ± 0.2) d̃` with equal probability (a radius drawn
//! once per grain, `bidisperse_cell_has_equal_numbers`; until session 6 the generator drew one per
//! placement try and gave 72 % small grains; decision: the
//! thesis writes "grain radii are (1 ± 0.2) d̃"; we read `d̃` as the mean *diameter*, so that it
//! is the grain size the inertial number is built on), Hertz contacts with history (`k_t = k_n/2`,
//! `μ_p = 0.3`), `(k_n/σ_yy)^{2/3} = 10⁴`, periodic in `x` and `z`, between two rough walls made
//! of frozen spheres (diameter `d̃` on a square lattice of pitch `≥ d̃`, centres jittered by up to
//! `0.3 d̃` in `y`). The bottom wall moves with `+V/2` along `x`, the top one with `-V/2` and is
//! servo-controlled in `y` to the confining pressure `P` ([`crate::solver::Drive`]). The free
//! grains start as a seeded loose packing, are compressed by the top wall without shear
//! ([`compress`]) and then sheared with the top wall as a Newtonian piston of its own grains'
//! mass under the constant load `P A` (decision: the thesis only says the boundaries "are moved
//! in the y direction to maintain a constant confining pressure"; the velocity servo we used
//! first held 681 Pa of 1000 at I = 0.5, kept creeping and did work on the grains that eq. 4.2's
//! balance does not contain), at the wall speed that sets the inertial number
//! `I = γ̇ d / sqrt(P/ρ)` ([`set_inertial_number`]), `γ̇ = V / H` with `H` the distance between
//! the walls' centre planes.
//!
//! Diagnostics per sample ([`sample`]), over the free grains and every contact that involves one:
//! - stress by eq. 4.7 (contact part) over `V = L_x L_z H`, plus the kinetic part
//!   `(1/V) Σ m δv δv` ([`kinetic_stress`]); `μ = σ_yx / σ_yy`. Decision: the energy balance
//!   behind eq. 4.6 holds for the total stress (the walls' work is done against it), and at
//!   `I ≥ 0.2` the kinetic part changed μ by 20 % in our cell, so `μ` (eq. 4.7), `I` and `Γ̃`
//!   use the total and the contact-only μ is reported beside it;
//! - `Z = 2 N_c / N_p`, `φ = V_s / V`, `d` from `N_p (4/3) π d³ / 8 = V_s` (ch. 4.2 (2));
//! - `Γ̃ = π d² σ_yy^{3/2} / (3 sqrt ρ)`; `Γ_n`, `Γ_s` by [`Dem::contact_budget`];
//! - eq. 4.6 `μ = (Z φ / I) ⟨Γ_c⟩ / Γ̃` and eq. 4.9 `μ_n`, `μ_s`.
//!
//! What enters eq. 4.6, from its derivation (eqs. 4.1-4.5), each a decision:
//! - `N_c` counts every contact that involves a free grain, wall-grain contacts included, and
//!   `N_p` the free grains only: with `Z = 2 N_c / N_p` and `φ = N_p π d³ / (6 V)`, eq. 4.6 is
//!   algebraically `μ = Σ_c Γ_c / (σ_yy γ̇ V)` (eq. 4.4), and the walls' work is dissipated at
//!   the wall-grain contacts too. `γ̇ V = V_wall L_x L_z` whatever `H` is, so the choice of `H`
//!   cancels between `φ`, `I` and `V` except inside `σ_yy` (eq. 4.7's `V`).
//! - `σ_yy` is the cell's stress by eq. 4.7 (plus the kinetic part), not the piston's load (the
//!   thesis' `I` is written with "the confining pressure P", its `Γ̃` with `σ_yy`; the two are
//!   equal in a steady state, see below): the
//!   energy balance 4.2 is in terms of the stress the walls' work is done against, and `I` and
//!   `Γ̃` are the thesis' functions of `σ_yy`. `d` is the volume-equivalent mean diameter of
//!   the free grains (ch. 4.2 (2); `d̃` only sets the wall speed).
//! - `⟨Γ_c⟩` is the *net* dissipation rate at contacts, `Γ_n + Γ_s − P_k`. The Hertz history
//!   law's tangential stiffness `sqrt(δ) R* k_t` grows with the overlap while `Δs` is held, so
//!   a loaded spring gains energy `P_k = U_t (d ln k_t / dδ) dδ/dt` that no force does work for
//!   ([`crate::solver::ContactBudget::spring_power`]); measured at I = 0.05 it is 1 % of the
//!   walls' work and always positive on average, so eq. 4.6 with `Γ_n + Γ_s` alone sits above
//!   eq. 4.7 by that much. The thesis' eq. 4.8 omits this term (its contact law is the same);
//!   we report `μ_k = Z φ ⟨P_k⟩ / (I Γ̃)` beside `μ_n` and `μ_s` and `μ = μ_n + μ_s − μ_k`.
//! - `Γ_n` is the viscous part `−F_n^v · v_n` only: the thesis writes `⟨F_n · v_n⟩`, whose
//!   elastic part is the rate of change of stored energy, zero on a steady time average.
//! - The window's energy drift `μ_drift` ([`Averages::mu_drift`]) closes the balance of a
//!   window that is not exactly steady: `μ(4.7) = μ(4.6) + μ_drift`.
//!
//! The cell's σ_yy and the walls' traction ([`virial_yy`], the `probe_stress_profile`
//! diagnostic). Without gravity the free grains' `y` virial is exact:
//! `⟨Σ_c l_y f_y + Σ m v_y²⟩ = ⟨Σ_w y_w F_w,y⟩`, the wall grains' force moment, which is the
//! walls' mean force times the distance `H_eff` of their load-weighted planes; in steady shear
//! eq. 4.7 plus the kinetic part is uniform across the cell and equals the walls' traction
//! times `H_eff / H`. Measured at I = 0.5 over 10 + 120 strain: σ_yy = 990.9 Pa (contact
//! 970.7: 894.2 between free grains, 75.3 at the walls; kinetic 20.2), the bottom wall
//! 998.4 Pa, the piston 994.6 Pa; the identity closes to 0.14 %; the walls' load-weighted planes
//! lie 0.17 d̃ (top) and 0.03 d̃ (bottom) inside their centre planes (`H_eff / H = 0.990`);
//! in 10 bins across the cell the total is 964-996 Pa, uniform within 1 % away from the two
//! wall bins. So no term is missing and the definition stands (thesis ch. 4.3.1: `σ_ij =
//! (1/V) Σ l_i f_j`, "V is volume"; decision: `V = L_x L_z H` with `H` between the wall grains'
//! centre planes, about 1 % above `H_eff` in our cells). What made 1101 Pa against the piston's
//! 1000 was the window: the bed oscillates vertically between the fixed bottom wall and the
//! piston with period `T ≈ 13 d̃/sqrt(P/ρ)` (autocorrelation of σ_yy over 0.5-strain blocks,
//! peaks at 5.8 and 11.5 strain at I = 0.5), the bottom wall's traction swings by ±35 %
//! (block std 353 Pa against the light piston's 138), and a step in the wall speed excites it
//! (±50 % over the first periods). The old 6 + 10 strain at I = 0.5 were 1.2 periods of that
//! ringing. The thesis' `I` and `Γ̃` are functions of `σ_yy` (eq. 4.5), so the bias entered `I`
//! (−5 %) and `Γ̃` (+15 %), but not the check: `μ(4.6)/μ(4.7) = N_c⟨Γ_c⟩/(σ_yx γ̇ V)` does not
//! contain `σ_yy`. Remedy: windows of 10 periods after a ring-down of 4 ([`SweepPlan::reduced_cell`]),
//! and validation 6 checks the cell's σ_yy against the mean of the two walls' tractions.
//! Measured with those windows (`probe_sweep`, from the compression, loaded, 302 s): I = 0.2
//! (10 + 26 strain) σ_yy 1002.3 Pa, walls 997.4 (piston) / 1001.2, cell over their mean
//! 1.0030, μ(4.6)/μ(4.7) 0.983 ± 0.004; I = 0.5 (25 + 65) σ_yy 992.5 Pa, walls 980.6 / 1016.9,
//! 0.9937, ratio 0.990 ± 0.005, and the bias is gone from what depends on σ_yy: μ(4.7)
//! 0.544 ± 0.001 (0.527 with the old window), ⟨Γ_s⟩/Γ̃ 0.519 (0.437), ⟨Γ_n⟩/Γ̃ 0.313 (0.278).
//!
//! Decision on eq. 4.8/4.9: the thesis averages `Γ_s` "only over sliding contacts", but eqs.
//! 4.3-4.6 need `N_c ⟨Γ_c⟩`, the total dissipation rate. We report `⟨Γ_s⟩` over sliding
//! contacts (its Fig. 4.7c quantity) and build `μ_s` (and `μ` by eq. 4.6) from the total
//! sliding dissipation over all `N_c` contacts, so that `μ_n + μ_s` is the energy balance 4.2.
//! The thesis writes `Γ_s = |F_t| |v_t|`; the power the slider dissipates is `−F_t · v_t`, the
//! same only when the capped force is antiparallel to the slip (the held history need not be).
//! The energy balance uses `−F_t · v_t`; the exponent of Fig. 4.7c is checked on eq. 4.8's
//! `⟨|F_t| |v_t|⟩` over sliding contacts, and the other two averages are reported beside it.
//! A contact slides when `|F_t| ≥ μ_p |F_n| (1 − 1e-9)` (the slider caps `|F_t|` at exactly
//! `μ_p |F_n|`, so the tolerance only absorbs the round-off of recomputing `F_n` from the
//! pair force).
//!
//! Time averages ([`Averages`]): samples at a fixed step interval after a transient strain;
//! means and sample standard deviations; `μ` by eq. 4.7 is `mean σ_yx / mean σ_yy` as in the
//! thesis, and eq. 4.6 uses the product of the means (the thesis' "averages of products can be
//! written as products of averages"). Steady-state criterion: the means of `μ` (eq. 4.7) over
//! the two halves of the window differ by less than 3 combined standard errors, and by less
//! than 5 % of the mean ([`Averages::steady`]); the standard errors come from the spread of 10
//! block means (thousands of samples per window are correlated; the thesis takes ~5×10⁴).

use crate::cells::Domain;
use crate::config::random_packing_bidisperse;
use crate::model::Model;
use crate::solver::{Dem, Drive, DriveServo, Material, ParticleInit, Setup};
use grainflow_runtime::rng::Rng;

/// Parameters of a shear cell.
#[derive(Clone, Debug, PartialEq)]
pub struct ShearSpec {
    /// Number of free spheres.
    pub free: usize,
    /// Box width `L/d̃` along `x` and `z` (periodic).
    pub width: f64,
    /// Mean diameter `d̃` (m).
    pub d: f64,
    /// Grain density (kg/m³).
    pub density: f64,
    /// Confining pressure `P` (Pa).
    pub pressure: f64,
    /// `(k_n / P)^{2/3}` (thesis: `≥ 10⁴`).
    pub stiffness_ratio: f64,
    /// Inter-particle friction `μ_p`.
    pub mu: f64,
    /// Restitution of a head-on collision of two `d̃` spheres at `sqrt(P/ρ)`, which sets `γ_n`
    /// (the thesis' Fig. 4.3b curve is not given numerically).
    pub restitution: f64,
    pub seed: u64,
    pub dt_fraction: f64,
    /// Mass of the top wall as a piston while shearing, in units of its own grains' mass
    /// ([`crate::solver::DriveServo::mass`]); 0: the velocity servo throughout.
    pub wall_mass: f64,
}

impl Default for ShearSpec {
    /// About 730 free spheres in a 6 d̃ square box: `H ≈ 20 d̃` at `φ = 0.59`.
    fn default() -> Self {
        ShearSpec {
            free: 730,
            width: 6.0,
            d: 1e-3,
            density: 2500.0,
            pressure: 1e3,
            stiffness_ratio: 1e4,
            mu: 0.3,
            restitution: 0.5,
            seed: 43,
            dt_fraction: 0.05,
            wall_mass: 1.0,
        }
    }
}

impl ShearSpec {
    /// A small cell for tests: 300 free spheres in a 4 d̃ box (`H ≈ 14.6 d̃` compressed).
    pub fn quick() -> ShearSpec {
        ShearSpec {
            free: 300,
            width: 4.0,
            ..ShearSpec::default()
        }
    }
}

/// Drive indices of the rough walls.
pub const BOTTOM: usize = 0;
pub const TOP: usize = 1;

impl ShearSpec {
    pub fn kn(&self) -> f64 {
        self.pressure * self.stiffness_ratio.powf(1.5)
    }

    /// Confinement velocity `sqrt(P/ρ)`.
    pub fn vp(&self) -> f64 {
        (self.pressure / self.density).sqrt()
    }

    /// `γ_n` giving [`ShearSpec::restitution`], by bisection on the independent RK4 integration
    /// of the two-body Hertz ODE ([`crate::validation::hertz_restitution_rk4`]).
    pub fn gamma_n(&self) -> f64 {
        let (m, _) = crate::solver::mass_and_inv_inertia::<3>(self.density, 0.5 * self.d);
        let e = |g: f64| {
            crate::validation::hertz_restitution_rk4(
                self.kn(),
                g,
                0.5 * m,
                0.25 * self.d,
                self.vp(),
                20_000,
                false,
            )
        };
        // e falls monotonically with γ_n; bracket then bisect in log space
        let (mut lo, mut hi) = (1.0f64, 10.0f64);
        while e(hi) > self.restitution && hi < 1e30 {
            lo = hi;
            hi *= 10.0;
        }
        for _ in 0..60 {
            let mid = (lo * hi).sqrt();
            if e(mid) > self.restitution {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        (lo * hi).sqrt()
    }
}

/// Builds the cell: walls, a loose packing of free spheres between them, top wall servo at `P`.
pub fn build(spec: &ShearSpec) -> Result<Dem<3>, String> {
    let d = spec.d;
    let l = spec.width * d;
    if spec.width < 3.0 {
        return Err(format!(
            "shear cell width {} d is below 3 d (the periodic box must hold twice the neighbour range)",
            spec.width
        ));
    }
    let nx = spec.width.floor() as usize;
    let pitch = l / nx as f64;
    let mut rng = Rng::new(spec.seed, 7);
    let mut parts = Vec::new();
    let mut group = Vec::new();
    let mut wall_layer = |y0: f64, g: u8, parts: &mut Vec<ParticleInit<3>>, group: &mut Vec<u8>| {
        for ix in 0..nx {
            for iz in 0..nx {
                parts.push(ParticleInit {
                    x: [
                        (ix as f64 + 0.5) * pitch,
                        y0 + 0.3 * d * rng.uniform(),
                        (iz as f64 + 0.5) * pitch,
                    ],
                    v: [0.0; 3],
                    w: [0.0; 3],
                    r: 0.5 * d,
                    mat: 0,
                });
                group.push(g);
            }
        }
    };
    wall_layer(0.0, 1, &mut parts, &mut group);
    // loose packing at solid fraction 0.33 above the bottom wall
    let mean_vol = std::f64::consts::PI / 6.0 * d * d * d * 0.5 * (0.8f64.powi(3) + 1.2f64.powi(3));
    let height = spec.free as f64 * mean_vol / (0.33 * l * l);
    let y_lo = 0.3 * d + 0.5 * d;
    let y_hi = y_lo + height + 1.2 * d;
    let free = random_packing_bidisperse(
        spec.free,
        0.4 * d,
        0.6 * d,
        [0.0, y_lo, 0.0],
        [l, y_hi, l],
        [true, false, true],
        spec.seed,
        0,
        0.0,
    )?;
    group.extend(std::iter::repeat_n(0u8, free.len()));
    parts.extend(free);
    wall_layer(y_hi + 0.5 * d, 2, &mut parts, &mut group);
    let kn = spec.kn();
    let mat = Material {
        density: spec.density,
        kn,
        kt: 0.5 * kn,
        damp: spec.gamma_n(),
        mu: spec.mu,
    };
    let dom = Domain {
        lo: [0.0, -2.0 * d, 0.0],
        hi: [l, y_hi + 3.0 * d, l],
        periodic: [true, false, true],
    };
    let mut s = Setup::new(Model::Hertz, vec![mat], dom);
    s.particles = parts;
    s.group = group;
    // Servo gain: an unloaded wall approaches at sqrt(P/ρ) (the confinement velocity).
    let area = l * l;
    let gain = spec.vp() / (spec.pressure * area);
    s.drives = vec![
        Drive::moving([0.0; 3]),
        Drive {
            servo: Some(DriveServo {
                axis: 1,
                upper: true,
                stress: spec.pressure,
                gain,
                mass: None,
            }),
            ..Drive::moving([0.0; 3])
        },
    ];
    s.dt_fraction = spec.dt_fraction;
    s.hertz_ref_overlap = 1e-3;
    s.sort_particles = true;
    let mut dem = Dem::new(s)?;
    let top: f64 = (0..dem.len())
        .filter(|&i| dem.group[i] as usize == TOP + 1)
        .map(|i| dem.m[i])
        .sum();
    if let Some(sv) = dem.drives[TOP].servo.as_mut() {
        sv.mass = (spec.wall_mass > 0.0).then_some(spec.wall_mass * top);
    }
    Ok(dem)
}

/// Mean centre height of a wall's particles.
fn wall_height(dem: &Dem<3>, g: usize) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for i in 0..dem.len() {
        if dem.group[i] as usize == g + 1 {
            s += dem.x[i][1];
            n += 1;
        }
    }
    s / n.max(1) as f64
}

/// Distance `H` between the walls' centre planes.
pub fn gap(dem: &Dem<3>) -> f64 {
    wall_height(dem, TOP) - wall_height(dem, BOTTOM)
}

/// Sets the wall speeds `±V/2` along `x` for inertial number `i`: `V = I H sqrt(P/ρ) / d̃`.
pub fn set_inertial_number(dem: &mut Dem<3>, spec: &ShearSpec, i: f64) {
    let v = i * gap(dem) * spec.vp() / spec.d;
    dem.drives[BOTTOM].velocity[0] = 0.5 * v;
    dem.drives[TOP].velocity[0] = -0.5 * v;
}

/// Compresses the cell to `P` without shear, with background damping at 5 % of the confinement rate
/// `sqrt(P/ρ)/d̃` (removed at the end; [`crate::packing::settle`], the loop the YAML option
/// `particles.random.compress_to` uses): steps until the top-wall force is within 1 % of `P A`,
/// its speed below `1e-3 sqrt(P/ρ)` and the free grains' kinetic energy below `1e-5 P V`, for
/// four consecutive checks (every 500 steps). Returns the steps taken.
///
/// The top wall is the velocity servo while compressing (it brings a loose packing to `P`
/// without overshoot) and the piston of [`ShearSpec::wall_mass`] again at the end, at rest.
pub fn compress(dem: &mut Dem<3>, spec: &ShearSpec, max_steps: usize) -> Result<usize, String> {
    let piston = dem.drives[TOP].servo.as_mut().and_then(|s| s.mass.take());
    let area = dem.domain.length(0) * dem.domain.length(2);
    let damping = crate::packing::default_damping(spec.pressure, spec.density, spec.d);
    let r = crate::packing::settle(dem, damping, max_steps, |dem| {
        (dem.drives[TOP].force[1] / (spec.pressure * area) - 1.0).abs() < 0.01
            && dem.drives[TOP].velocity[1].abs() < 1e-3 * spec.vp()
            && dem.free_kinetic_energy() < 1e-5 * spec.pressure * area * gap(dem)
    });
    let out = match r {
        Ok(steps) => Ok(steps),
        Err(Err(e)) => Err(e),
        Err(Ok(_)) => Err(format!(
            "compression did not reach equilibrium in {max_steps} steps: wall force / P A = {:.4}, wall speed {:.3e} m/s, kinetic energy / P V = {:.3e}",
            dem.drives[TOP].force[1] / (spec.pressure * area),
            dem.drives[TOP].velocity[1],
            dem.free_kinetic_energy() / (spec.pressure * area * gap(dem))
        )),
    };
    if let Some(sv) = dem.drives[TOP].servo.as_mut() {
        sv.mass = piston;
    }
    dem.drives[TOP].velocity[1] = 0.0;
    out
}

/// Kinetic part of the stress, `(1/V) Σ m δv_y δv_{y,x}` over the free grains, `δv` the velocity
/// relative to the mass-weighted mean of the grain's layer (layers of height `d̃` from the
/// bottom wall's centre plane). Returns `(σ_yy, σ_yx)`.
pub fn kinetic_stress(dem: &Dem<3>, free: &[bool], d: f64, vol: f64) -> (f64, f64) {
    let y0 = wall_height(dem, BOTTOM);
    let nb = ((gap(dem) / d).ceil() as usize).max(1);
    let bin = |y: f64| (((y - y0) / d).floor().max(0.0) as usize).min(nb - 1);
    let mut acc = vec![[0.0f64; 3]; nb];
    for i in (0..dem.len()).filter(|&i| free[i]) {
        let a = &mut acc[bin(dem.x[i][1])];
        a[0] += dem.m[i];
        a[1] += dem.m[i] * dem.v[i][0];
        a[2] += dem.m[i] * dem.v[i][1];
    }
    let (mut yy, mut yx) = (0.0, 0.0);
    for i in (0..dem.len()).filter(|&i| free[i]) {
        let a = &acc[bin(dem.x[i][1])];
        let (ux, uy) = (a[1] / a[0], a[2] / a[0]);
        let (dx, dy) = (dem.v[i][0] - ux, dem.v[i][1] - uy);
        yy += dem.m[i] * dy * dy;
        yx += dem.m[i] * dy * dx;
    }
    (yy / vol, yx / vol)
}

/// The `yy` virial of the free grains at one instant, term by term (diagnostic of the
/// cell's stress against the walls' traction; see [`Sample::sigma_yy`]).
///
/// For the free grains `Σ_i y_i F_i,y = C_ff + C_fw − Σ_w y_w F_w,y`, with `C` the eq. 4.7 sums
/// `Σ l_y f_y` over free-free and free-wall contacts and `F_w` the force on wall grain `w`; its
/// time average is `−⟨Σ m v_y²⟩` (`Σ m y v_y` is bounded). So in a steady state
/// `⟨C_ff + C_fw + Σ m v_y²⟩ = ⟨Σ_w y_w F_w,y⟩`, which is `F H_eff` with `F` the mean wall force
/// and `H_eff` the load-weighted distance of the walls' grains.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VirialYy {
    /// `Σ l_y f_y` over free-free contacts.
    pub contact_ff: f64,
    /// `Σ l_y f_y` over contacts of a free grain with the bottom, top wall.
    pub contact_fw: [f64; 2],
    /// `Σ_w y_w F_w,y` over the bottom, top wall's grains (`F_w` the force on the wall grain).
    pub wall_moment: [f64; 2],
    /// Total `y` force on the bottom, top wall.
    pub wall_force: [f64; 2],
    /// `Σ_i y_i F_i,y` over the free grains.
    pub free_moment: f64,
    /// `Σ m v_y²` over the free grains (full velocity).
    pub kinetic: f64,
    /// Per bin of height `H / bins` between the walls' centre planes: the contact part of
    /// `σ_yy V_bin` (each contact's `l_y f_y` split over the bins by the length of its branch
    /// segment inside each), and `Σ m δv_y²` of the grains whose centres lie in the bin, `δv`
    /// relative to the bin's mass-weighted mean.
    pub bins_contact: Vec<f64>,
    pub bins_kinetic: Vec<f64>,
    /// The contact part of branch segments outside the walls' centre planes.
    pub contact_outside: f64,
}

/// Measures [`VirialYy`] at the current state with `bins` bins.
pub fn virial_yy(dem: &Dem<3>, bins: usize) -> VirialYy {
    let (yb, yt) = (wall_height(dem, BOTTOM), wall_height(dem, TOP));
    let hb = (yt - yb) / bins as f64;
    let wall_of = |i: usize| match dem.group[i] as usize {
        g if g == BOTTOM + 1 => Some(0),
        g if g == TOP + 1 => Some(1),
        _ => None,
    };
    let mut v = VirialYy {
        bins_contact: vec![0.0; bins],
        bins_kinetic: vec![0.0; bins],
        ..VirialYy::default()
    };
    for p in 0..dem.pairs.len() {
        let (i, j) = (dem.pairs.i[p] as usize, dem.pairs.j[p] as usize);
        let f = dem.out[p].f;
        let (wi, wj) = (wall_of(i), wall_of(j));
        if (wi.is_some() && wj.is_some()) || f.iter().all(|a| *a == 0.0) {
            continue;
        }
        let l = dem.separation(i, j);
        let c = l[1] * f[1];
        match wi.or(wj) {
            Some(w) => v.contact_fw[w] += c,
            None => v.contact_ff += c,
        }
        // the branch from x_j to x_j + l; split c by the length inside each bin
        let (y0, y1) = (dem.x[j][1], dem.x[j][1] + l[1]);
        let (lo, hi) = (y0.min(y1), y0.max(y1));
        if hi - lo <= 0.0 {
            let k = ((lo - yb) / hb).floor();
            if k >= 0.0 && (k as usize) < bins {
                v.bins_contact[k as usize] += c;
            } else {
                v.contact_outside += c;
            }
            continue;
        }
        let mut inside = 0.0;
        for (k, b) in v.bins_contact.iter_mut().enumerate() {
            let (a, z) = (yb + k as f64 * hb, yb + (k + 1) as f64 * hb);
            let frac = (hi.min(z) - lo.max(a)).max(0.0) / (hi - lo);
            *b += c * frac;
            inside += frac;
        }
        v.contact_outside += c * (1.0 - inside);
    }
    let mut acc = vec![[0.0f64; 2]; bins];
    let bin = |y: f64| (((y - yb) / hb).floor().max(0.0) as usize).min(bins - 1);
    for i in 0..dem.len() {
        let fc = dem.contact_force(i);
        match wall_of(i) {
            Some(w) => {
                v.wall_moment[w] += dem.x[i][1] * fc[1];
                v.wall_force[w] += fc[1];
            }
            None => {
                v.free_moment += dem.x[i][1] * fc[1];
                v.kinetic += dem.m[i] * dem.v[i][1] * dem.v[i][1];
                let a = &mut acc[bin(dem.x[i][1])];
                a[0] += dem.m[i];
                a[1] += dem.m[i] * dem.v[i][1];
            }
        }
    }
    for i in (0..dem.len()).filter(|&i| wall_of(i).is_none()) {
        let k = bin(dem.x[i][1]);
        let dv = dem.v[i][1] - acc[k][1] / acc[k][0];
        v.bins_kinetic[k] += dem.m[i] * dv * dv;
    }
    v
}

/// One diagnostics sample (SI units).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample {
    /// Stress by eq. 4.7 plus the kinetic part ([`kinetic_stress`]).
    pub sigma_yy: f64,
    pub sigma_yx: f64,
    /// Contact part alone (eq. 4.7 as written).
    pub contact_yy: f64,
    pub contact_yx: f64,
    /// Shear rate `V / H` (1/s).
    pub gamma_dot: f64,
    /// Volume-equivalent diameter of ch. 4.2 (2).
    pub d: f64,
    pub inertial: f64,
    pub z: f64,
    pub phi: f64,
    /// `⟨Γ_n⟩` over all contacts (W).
    pub gamma_n: f64,
    /// Total sliding dissipation over all contacts, `Σ Γ_s / N_c` (W).
    pub gamma_s_all: f64,
    /// `⟨Γ_s⟩ = ⟨−F_t · v_t⟩` over sliding contacts only (W).
    pub gamma_s_sliding: f64,
    /// `⟨|F_t| |v_t|⟩` over sliding contacts only (W): eq. 4.8's expression for `Γ_s`.
    pub gamma_s_abs_sliding: f64,
    /// `Γ̃ = π d² σ_yy^{3/2} / (3 sqrt ρ)` (W).
    pub gamma_tilde: f64,
    pub sliding_fraction: f64,
    /// The tangential springs' stiffening power over all contacts, `Σ P_k / N_c` (W;
    /// [`crate::solver::ContactBudget::spring_power`]): energy the Hertz history law creates
    /// without work, subtracted from the dissipation in eq. 4.6 (module doc).
    pub spring_power: f64,
    /// Kinetic energy of the free grains (with rotation) plus the contacts' elastic energy (J).
    pub energy: f64,
    /// `H` (m).
    pub gap: f64,
}

/// Samples the diagnostics at the current state.
pub fn sample(dem: &Dem<3>, spec: &ShearSpec, dt: f64) -> Sample {
    let free: Vec<bool> = (0..dem.len()).map(|i| !dem.is_driven(i)).collect();
    let keep = |i: usize, j: usize| free[i] || free[j];
    let h = gap(dem);
    let vol = dem.domain.length(0) * dem.domain.length(2) * h;
    // eq. 4.7 over the contacts that involve a free grain
    let (mut syy, mut syx) = (0.0, 0.0);
    for p in 0..dem.pairs.len() {
        let (i, j) = (dem.pairs.i[p] as usize, dem.pairs.j[p] as usize);
        let f = dem.out[p].f;
        if !keep(i, j) || f.iter().all(|a| *a == 0.0) {
            continue;
        }
        let l = dem.separation(i, j);
        syy += l[1] * f[1];
        syx += l[1] * f[0];
    }
    syy /= vol;
    syx /= vol;
    let (kyy, kyx) = kinetic_stress(dem, &free, spec.d, vol);
    let b = dem.contact_budget(dt, keep);
    let np = free.iter().filter(|f| **f).count();
    let vs: f64 = (0..dem.len())
        .filter(|&i| free[i])
        .map(|i| 4.0 / 3.0 * std::f64::consts::PI * dem.r[i].powi(3))
        .sum();
    let d = (6.0 * vs / (std::f64::consts::PI * np as f64)).cbrt();
    let v_rel = dem.drives[BOTTOM].velocity[0] - dem.drives[TOP].velocity[0];
    let gamma_dot = v_rel / h;
    let nc = b.contacts.max(1) as f64;
    let p = (syy + kyy).max(0.0);
    Sample {
        sigma_yy: syy + kyy,
        sigma_yx: syx + kyx,
        contact_yy: syy,
        contact_yx: syx,
        gamma_dot,
        d,
        inertial: gamma_dot * d / (p / spec.density).sqrt(),
        z: 2.0 * b.contacts as f64 / np as f64,
        phi: vs / vol,
        gamma_n: b.gamma_n / nc,
        gamma_s_all: b.gamma_s / nc,
        gamma_s_sliding: if b.sliding > 0 {
            b.gamma_s / b.sliding as f64
        } else {
            0.0
        },
        gamma_s_abs_sliding: if b.sliding > 0 {
            b.gamma_s_abs / b.sliding as f64
        } else {
            0.0
        },
        gamma_tilde: std::f64::consts::PI * d * d * p.powf(1.5) / (3.0 * spec.density.sqrt()),
        sliding_fraction: b.sliding as f64 / nc,
        spring_power: b.spring_power / nc,
        energy: dem.free_kinetic_energy() + b.elastic,
        gap: h,
    }
}

/// Mean and sample standard deviation.
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0).max(1.0);
    (m, var.sqrt())
}

/// Time averages over a steady window.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Averages {
    pub samples: usize,
    /// Shear strain of the averaging window.
    pub strain: f64,
    /// (mean, std) of each quantity.
    pub inertial: (f64, f64),
    pub z: (f64, f64),
    pub phi: (f64, f64),
    pub sigma_yy: (f64, f64),
    /// μ by eq. 4.7 with the kinetic part: mean σ_yx / mean σ_yy; std of the instantaneous ratio.
    pub mu_stress: (f64, f64),
    /// μ by eq. 4.7's contact part alone.
    pub mu_contact: f64,
    /// μ by eq. 4.6 (products of means) and its parts by eq. 4.9.
    pub mu_law: f64,
    /// The energy balance without the thesis' decorrelation assumption:
    /// `φ̄ mean(Z ⟨Γ_c⟩) / (Ī Γ̃)`, i.e. eq. 4.6 with the mean of the
    /// product `Z ⟨Γ_c⟩` in place of the product of the means.
    pub mu_energy: f64,
    pub mu_n: f64,
    pub mu_s: f64,
    /// `Z φ ⟨P_k⟩ / (I Γ̃)`: the springs' stiffening power in units of eq. 4.6, subtracted from
    /// `μ_n + μ_s` in [`Averages::mu_law`] (module doc).
    pub mu_spring: f64,
    /// The window's energy drift in units of eq. 4.6: `(ΔKE + ΔU + P A ΔH) / (σ̄_yy V γ)` over
    /// the strain `γ` between the centres of the window's first and last blocks, from those
    /// blocks' means (kinetic energy with rotation, contacts' elastic energy, the piston's work
    /// against the load; set by [`run`], 0 from [`Averages::from_samples`]). The
    /// walls' shear work then splits as `μ(4.7) = μ(4.6) + μ_drift` up to sampling noise.
    pub mu_drift: f64,
    /// The top wall's traction at the sample instants (set by [`run`]): mean normal force over
    /// `L_x L_z` (Pa; the piston's load is `P`) and the ratio of the mean shear to the mean
    /// normal force. The walls' work is `V_wall` times the mean shear force, so eq. 4.6 balances
    /// `μ_wall σ_wall / σ_yy`; eq. 4.7's `μ` differs from it by the kinetic stress's and the
    /// rough walls' (jittered centres) share of the virial.
    pub wall_sigma_yy: f64,
    pub mu_wall: f64,
    /// The bottom wall's mean normal traction at the sample instants (Pa, set by [`run`]). The
    /// bottom wall is fixed in `y`, so it sees the bed's slow vertical oscillation that the
    /// piston's inertia filters out (module doc, "The cell's σ_yy and the walls' traction").
    pub bottom_sigma_yy: f64,
    /// Standard errors of the window's `μ` (eq. 4.7) and `φ`: the spread of their [`BLOCKS`]
    /// block values over `sqrt(BLOCKS)` (a compacting window's trend counts in the spread).
    pub mu_se: f64,
    pub phi_se: f64,
    /// Standard error of `μ(4.6)/μ(4.7)`: the spread of the ratio over [`BLOCKS`] blocks of the
    /// window, over `sqrt(BLOCKS)`.
    pub gap_se: f64,
    pub gamma_n_over_tilde: (f64, f64),
    /// `⟨Γ_s⟩/Γ̃` averaged over sliding contacts only (eq. 4.8's definition, Fig. 4.7c).
    pub gamma_s_over_tilde: (f64, f64),
    /// `⟨Γ_s⟩/Γ̃` averaged over all contacts (the quantity eq. 4.9's `μ_s` is built on).
    pub gamma_s_all_over_tilde: (f64, f64),
    /// `⟨|F_t| |v_t|⟩/Γ̃` over sliding contacts: eq. 4.8's definition of `⟨Γ_s⟩` word for word,
    /// the quantity of Fig. 4.7c and its exponent 1.87.
    pub gamma_s_abs_over_tilde: (f64, f64),
    pub sliding_fraction: f64,
    /// Means of μ (eq. 4.7) over the first and second halves of the window.
    pub halves: (f64, f64),
    /// Standard error of a half's mean, from the spread of [`BLOCKS`] block means.
    pub half_se: f64,
}

/// Blocks of the steady-state criterion ([`Averages::steady`]).
pub const BLOCKS: usize = 10;

impl Averages {
    /// The steady-state criterion (module doc).
    pub fn steady(&self) -> bool {
        let d = (self.halves.0 - self.halves.1).abs();
        d < 3.0 * std::f64::consts::SQRT_2 * self.half_se && d < 0.05 * self.mu_stress.0.abs()
    }

    pub fn from_samples(s: &[Sample], strain: f64, rho: f64) -> Averages {
        let col = |f: &dyn Fn(&Sample) -> f64| s.iter().map(f).collect::<Vec<f64>>();
        let syy = mean_std(&col(&|x| x.sigma_yy));
        let ratio = col(&|x| x.sigma_yx / x.sigma_yy);
        let z = mean_std(&col(&|x| x.z));
        let phi = mean_std(&col(&|x| x.phi));
        let inertial = mean_std(&col(&|x| x.inertial));
        let law = FrictionLaw::of(s, rho);
        // halves and their standard error from block means: successive samples are correlated
        let nb = BLOCKS.min(s.len()).max(1);
        let block = |b: usize| &s[b * s.len() / nb..(b + 1) * s.len() / nb];
        let blocks: Vec<f64> = (0..nb)
            .map(|b| mean_std(&ratio[b * s.len() / nb..(b + 1) * s.len() / nb]).0)
            .collect();
        let block_mu: Vec<f64> = (0..nb)
            .map(|b| FrictionLaw::of(block(b), rho).mu_stress)
            .collect();
        let block_phi: Vec<f64> = (0..nb)
            .map(|b| mean_std(&block(b).iter().map(|x| x.phi).collect::<Vec<_>>()).0)
            .collect();
        let se = |v: &[f64]| mean_std(v).1 / (nb as f64).sqrt();
        let gaps: Vec<f64> = (0..nb)
            .map(|b| {
                let l = FrictionLaw::of(block(b), rho);
                l.mu_law() / l.mu_stress
            })
            .collect();
        let hb = nb / 2;
        let hm = |v: &[f64]| mean_std(v).0;
        let ratio_std = mean_std(&ratio).1;
        Averages {
            samples: s.len(),
            strain,
            inertial,
            z,
            phi,
            sigma_yy: syy,
            mu_stress: (law.mu_stress, ratio_std),
            mu_contact: mean_std(&col(&|x| x.contact_yx)).0 / mean_std(&col(&|x| x.contact_yy)).0,
            mu_law: law.mu_law(),
            mu_energy: law.k
                * mean_std(&col(&|x| {
                    x.z * (x.gamma_n + x.gamma_s_all - x.spring_power)
                }))
                .0
                / z.0,
            mu_n: law.mu_n,
            mu_s: law.mu_s,
            mu_spring: law.mu_spring,
            mu_drift: 0.0,
            wall_sigma_yy: 0.0,
            mu_wall: 0.0,
            bottom_sigma_yy: 0.0,
            mu_se: se(&block_mu),
            phi_se: se(&block_phi),
            gap_se: se(&gaps),
            gamma_n_over_tilde: mean_std(&col(&|x| x.gamma_n / x.gamma_tilde)),
            gamma_s_over_tilde: mean_std(&col(&|x| x.gamma_s_sliding / x.gamma_tilde)),
            gamma_s_all_over_tilde: mean_std(&col(&|x| x.gamma_s_all / x.gamma_tilde)),
            gamma_s_abs_over_tilde: mean_std(&col(&|x| x.gamma_s_abs_sliding / x.gamma_tilde)),
            sliding_fraction: mean_std(&col(&|x| x.sliding_fraction)).0,
            halves: (hm(&blocks[..hb.max(1)]), hm(&blocks[hb..])),
            half_se: mean_std(&blocks).1 / (hb.max(1) as f64).sqrt(),
        }
    }
}

/// μ by eq. 4.7 and the terms of eq. 4.6 from a run of samples, with the thesis' products of
/// means: `μ_x = k ⟨Γ_x⟩` with `k = Z̄ φ̄ / (Ī Γ̃(σ̄_yy))`, `Ī = γ̇̄ d̄ / sqrt(σ̄_yy / ρ)`.
struct FrictionLaw {
    mu_stress: f64,
    k: f64,
    mu_n: f64,
    mu_s: f64,
    mu_spring: f64,
}

impl FrictionLaw {
    fn of(s: &[Sample], rho: f64) -> FrictionLaw {
        let m = |f: &dyn Fn(&Sample) -> f64| s.iter().map(f).sum::<f64>() / s.len().max(1) as f64;
        let syy = m(&|x| x.sigma_yy);
        let i_bar = m(&|x| x.gamma_dot) * m(&|x| x.d) / (syy / rho).sqrt();
        let d = m(&|x| x.d);
        let gt = std::f64::consts::PI * d * d * syy.powf(1.5) / (3.0 * rho.sqrt());
        let k = m(&|x| x.z) * m(&|x| x.phi) / i_bar / gt;
        FrictionLaw {
            mu_stress: m(&|x| x.sigma_yx) / syy,
            k,
            mu_n: k * m(&|x| x.gamma_n),
            mu_s: k * m(&|x| x.gamma_s_all),
            mu_spring: k * m(&|x| x.spring_power),
        }
    }

    /// Eq. 4.6 with the net contact dissipation `Γ_n + Γ_s - P_k` (module doc).
    fn mu_law(&self) -> f64 {
        self.mu_n + self.mu_s - self.mu_spring
    }
}

/// Shears at inertial number `i`: a transient of `transient` strain, then `samples` samples over
/// `window` strain. The wall speed is set once from the current gap.
pub fn run(
    dem: &mut Dem<3>,
    spec: &ShearSpec,
    i: f64,
    transient: f64,
    window: f64,
    samples: usize,
) -> Result<Averages, String> {
    shear_at(dem, spec, i, transient)?;
    average(dem, spec, window, samples)
}

/// Sets the wall speed for inertial number `i` from the current gap and shears for `strain`, no
/// sampling: a [`run`] without its window (a point's transient, and the plan's pre-shear).
pub fn shear_at(dem: &mut Dem<3>, spec: &ShearSpec, i: f64, strain: f64) -> Result<(), String> {
    set_inertial_number(dem, spec, i);
    shear_transient(dem, strain)
}

/// The shear rate the walls impose, `(v_bottom − v_top)/H`.
fn strain_rate(dem: &Dem<3>) -> f64 {
    (dem.drives[BOTTOM].velocity[0] - dem.drives[TOP].velocity[0]) / gap(dem)
}

/// Shears at the walls' current speed for `transient` strain (in blocks of 100 steps), no
/// sampling (the second half of [`shear_at`]). The state after it can be saved
/// ([`Dem::state`]) and the point finished later with [`average`] (the wall speed is part of the
/// state), bit for bit as one [`run`].
pub fn shear_transient(dem: &mut Dem<3>, transient: f64) -> Result<(), String> {
    let mut strain = 0.0;
    while strain < transient {
        let dt = dem.stable_step();
        for _ in 0..100 {
            dem.step(dt)?;
        }
        strain += 100.0 * dt * strain_rate(dem);
    }
    Ok(())
}

/// Shears at the walls' current speed for `window` strain, taking `samples` evenly spaced samples,
/// and averages them: the second part of [`run`].
pub fn average(
    dem: &mut Dem<3>,
    spec: &ShearSpec,
    window: f64,
    samples: usize,
) -> Result<Averages, String> {
    let per = window / samples as f64;
    let mut out = Vec::with_capacity(samples);
    let mut done = 0.0;
    let mut wall = [0.0f64; 3];
    for _ in 0..samples {
        let mut s = 0.0;
        let mut dt = 0.0;
        while s < per {
            dt = dem.stable_step();
            dem.step(dt)?;
            s += dt * strain_rate(dem);
        }
        done += s;
        out.push(sample(dem, spec, dt));
        wall[0] += dem.drives[TOP].force[0];
        wall[1] += dem.drives[TOP].force[1];
        wall[2] -= dem.drives[BOTTOM].force[1];
    }
    let mut a = Averages::from_samples(&out, done, spec.density);
    let area = dem.domain.length(0) * dem.domain.length(2);
    a.wall_sigma_yy = wall[1] / (samples.max(1) as f64 * area);
    a.mu_wall = (wall[0] / wall[1]).abs();
    a.bottom_sigma_yy = wall[2] / (samples.max(1) as f64 * area);
    // drift between the first and the last block's means (single snapshots carry the
    // kinetic energy's fluctuation: at I = 0.5 the mean flow alone holds ~2 σ V)
    let nb = BLOCKS.min(out.len()).max(1);
    let k = (out.len() / nb).max(1);
    let m =
        |v: &[Sample], f: &dyn Fn(&Sample) -> f64| v.iter().map(f).sum::<f64>() / v.len() as f64;
    let (first, last) = (&out[..k], &out[out.len() - k..]);
    let de = m(last, &|x| x.energy) - m(first, &|x| x.energy);
    let dh = m(last, &|x| x.gap) - m(first, &|x| x.gap);
    let h = m(&out, &|x| x.gap);
    a.mu_drift = (de + spec.pressure * area * dh)
        / (a.sigma_yy.0 * area * h * done * (1.0 - k as f64 / out.len() as f64));
    Ok(a)
}

/// Power the driven walls deliver to the grains, `-Σ_driven F_i · v_i` (their spin is zero).
pub fn wall_power(d: &Dem<3>) -> f64 {
    (0..d.len())
        .filter(|&i| d.is_driven(i))
        .map(|i| -crate::geom::dot(&d.contact_force(i), &d.v[i]))
        .sum()
}

/// Energy balance over `steps` steps of the current flow: `(W, ΔKE, ΔU, ∫Γ_n, ∫Γ_s, ∫P_k)` with
/// `W` the walls' work, `KE` the free grains' kinetic energy, `U` the contacts' elastic energy
/// and `P_k` the tangential springs' stiffening power ([`crate::solver::ContactBudget`]); rates
/// by the trapezoid rule, evaluated every step. Conservation: `W + ∫P_k = ΔKE + ΔU + ∫Γ`.
pub fn energy_balance(d: &mut Dem<3>, steps: usize) -> Result<[f64; 6], String> {
    let dt = d.stable_step();
    let budget = |d: &Dem<3>| {
        let free: Vec<bool> = (0..d.len()).map(|i| !d.is_driven(i)).collect();
        d.contact_budget(dt, |i, j| free[i] || free[j])
    };
    let b0 = budget(d);
    let ke0 = d.free_kinetic_energy();
    let mut prev = (wall_power(d), b0.gamma_n, b0.gamma_s, b0.spring_power);
    let mut acc = [0.0; 4];
    for _ in 0..steps {
        d.step(dt)?;
        let b = budget(d);
        let now = (wall_power(d), b.gamma_n, b.gamma_s, b.spring_power);
        acc[0] += 0.5 * dt * (prev.0 + now.0);
        acc[1] += 0.5 * dt * (prev.1 + now.1);
        acc[2] += 0.5 * dt * (prev.2 + now.2);
        acc[3] += 0.5 * dt * (prev.3 + now.3);
        prev = now;
    }
    let b1 = budget(d);
    Ok([
        acc[0],
        d.free_kinetic_energy() - ke0,
        b1.elastic - b0.elastic,
        acc[1],
        acc[2],
        acc[3],
    ])
}

/// One inertial number of a sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct ShearPoint {
    /// Imposed inertial number (from the wall speed and the initial gap).
    pub target: f64,
    pub avg: Averages,
    /// Wall-clock seconds of this point.
    pub wall_s: f64,
}

/// A sweep plan: the cell and, per imposed inertial number, the transient and window strains.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepPlan {
    pub spec: ShearSpec,
    pub points: Vec<(f64, f64, f64)>,
    pub samples: usize,
    /// Shear at `(I, strain)` after the compression and before the first point (none: the
    /// first point starts from the isotropically compressed packing).
    pub preshear: Option<(f64, f64)>,
}

impl SweepPlan {
    /// Validation 6 on the reduced cell: nine inertial numbers from 1e-3 to 0.5 in a cell of 600
    /// free spheres in a `5 d̃` box (`H = 18.6 d̃` after the compression; a sixteenth of the thesis' ~10,000
    /// spheres, which [`SweepPlan::full_size`] runs in pieces). Run from low to high `I`, each
    /// from the previous state.
    ///
    /// Strains (transient + averaged): 0.2 + 0.4 at 1e-3, 0.3 + 0.8 at 2e-3, 0.3 + 1 at 5e-3,
    /// 0.5 + 1.5 at 0.01, then `50 I + 130 I` from 0.02 up (1 + 2.6, 2.5 + 6.5, 5 + 13, 10 + 26,
    /// 25 + 65 at 0.02, 0.05, 0.1, 0.2, 0.5); 4000 samples each. The rule at high `I`: the bed
    /// has a slow vertical oscillation between the fixed bottom wall and the piston, period
    /// `T ≈ 13 d̃ / sqrt(P/ρ)` (`≈ 13 I` strain), excited by each change of the wall speed; the
    /// transient lets it ring down for about 4 periods and the window averages over 10 (module
    /// doc, "The cell's σ_yy and the walls' traction"; with 6 + 10 strain at 0.5, 1.2 periods,
    /// the window read σ_yy = 1101 Pa against the piston's 1000). The cost is about the same
    /// simulated time, `180 d̃ / sqrt(P/ρ)`, at every `I ≥ 0.02`. Measured for those five
    /// (`probe_sweep` from the compression, loaded, 611 s in all): μ(4.6)/μ(4.7) 0.983-1.006,
    /// the cell's σ_yy over the walls' mean traction 0.994-1.003.
    ///
    /// Before the first point the cell is sheared for 1 strain at I = 2e-3 (`preshear`).
    /// Started from the isotropic compression, the window at 1e-3 was still compacting
    /// (`μ_drift = −0.015`, μ(4.6)/μ(4.7) = 1.044); pre-sheared at 1e-2 (φ = 0.575, looser than
    /// the quasi-static 0.579) it compacted more (`μ_drift = −0.032`, 1.061 ± 0.056; 1822 s,
    /// loaded). Pre-shearing at 2e-3 starts 1e-3 from a packing near its own φ: measured
    /// (`probe_sweep`, `PROBE_PRESHEAR=2e-3:1 PROBE_POINTS=1e-3:0.2:0.4`, 370 s) φ = 0.5788 ±
    /// 0.0003, `μ_drift = +0.009`, μ(4.6)/μ(4.7) = 0.998 ± 0.042, σ_yy over the walls 0.996.
    pub fn reduced_cell() -> SweepPlan {
        let mut points = vec![
            (1e-3, 0.2, 0.4),
            (2e-3, 0.3, 0.8),
            (5e-3, 0.3, 1.0),
            (0.01, 0.5, 1.5),
        ];
        points.extend([0.02, 0.05, 0.1, 0.2, 0.5].map(|i| (i, 50.0 * i, 130.0 * i)));
        SweepPlan {
            spec: ShearSpec {
                free: 600,
                width: 5.0,
                ..ShearSpec::default()
            },
            points,
            samples: 4000,
            preshear: Some((2e-3, 1.0)),
        }
    }

    /// Validation 6 on the full-size cell of ch. 4.3.1: 10,000 free spheres in a `19 d̃ × 19 d̃`
    /// periodic box (722 wall spheres), `H = 27.86 d̃` after the compression (session 7, with
    /// the generator that draws one radius per grain, so that half the grains are large; the
    /// box was chosen in session 6 with the size-biased generator, 72 % small grains, which gave
    /// 20.85 d̃ in this box and 17.2 d̃ in a 21 d̃ box), so `h/d̃ ≥ 20` at every `I` (the thesis:
    /// "approximately 10,000 bidisperse spheres", `h/d̃ ≥ 20`; decision: keep the thesis' number
    /// of grains in this box; the bed is taller than it needs to be, not too short). The same nine
    /// inertial numbers, strains, samples and pre-shear as [`SweepPlan::reduced_cell`]
    /// (`H = 18.6 d̃` compressed): the bed's vertical ringing that sets the windows from 0.02 up
    /// has a period set by `H`, about the same. Run point by point, each from the compressed
    /// packing ([`crate::shear_results`]), so that the sweep can be finished across sessions;
    /// about 16 times the reduced cell's work per point.
    ///
    /// One change to the strains: at 0.02 the transient is 2 strain, not 1, because the point
    /// starts from the isotropic packing (as `probe_sweep`'s 0.02 did, which matched the
    /// sequential sweep).
    pub fn full_size() -> SweepPlan {
        let mut reduced = SweepPlan::reduced_cell();
        for p in reduced.points.iter_mut().filter(|p| p.0 == 0.02) {
            p.1 = 2.0;
        }
        SweepPlan {
            spec: ShearSpec {
                free: 10_000,
                width: 19.0,
                ..reduced.spec
            },
            ..reduced
        }
    }

    /// `--quick`: the 300-sphere cell at two inertial numbers (at 0.2, 3 + 4 strain: with 0.5 + 1
    /// the piston had not settled from the compression and μ(4.6)/μ(4.7) was 1.075).
    /// At 0.05, 0.5 + 3 strain (session 14): over a 1-strain window the ratio was at its
    /// sampling noise: a change of round-off only (the pair forces summed in another grouping)
    /// moved it from 0.974 to 0.928 against the 5 % tolerance; over 3 strain the same two codes
    /// give 0.987 and 0.985.
    pub fn quick() -> SweepPlan {
        SweepPlan {
            spec: ShearSpec::quick(),
            points: vec![(0.2, 3.0, 4.0), (0.05, 0.5, 3.0)],
            samples: 1000,
            preshear: None,
        }
    }
}

/// Runs a sweep: builds and compresses the cell once, then shears at each point in order.
pub fn sweep(plan: &SweepPlan) -> Result<Vec<ShearPoint>, String> {
    let mut d = build(&plan.spec)?;
    compress(&mut d, &plan.spec, 2_000_000)?;
    if let Some((i, strain)) = plan.preshear {
        shear_at(&mut d, &plan.spec, i, strain)?;
    }
    let mut out = Vec::new();
    for &(i, transient, window) in &plan.points {
        let t0 = std::time::Instant::now();
        let avg = run(&mut d, &plan.spec, i, transient, window, plan.samples)?;
        let wall_s = t0.elapsed().as_secs_f64();
        tracing::info!(
            "simple shear I = {i}: mu(4.7) = {:.4}, mu(4.6) = {:.4}, phi = {:.4}, Z = {:.3} ({wall_s:.0} s)",
            avg.mu_stress.0,
            avg.mu_law,
            avg.phi.0,
            avg.z.0
        );
        out.push(ShearPoint {
            target: i,
            avg,
            wall_s,
        });
    }
    Ok(out)
}

/// Least-squares line `y = a + b x`; returns `(a, b, rms residual)`.
pub fn fit_line(x: &[f64], y: &[f64]) -> (f64, f64, f64) {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    let b = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    let a = my - b * mx;
    let rms = (x
        .iter()
        .zip(y)
        .map(|(p, q)| (q - a - b * p).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    (a, b, rms)
}

/// Fit of eq. 4.10, `Z = Z_1 + Z_2 / (b + I)`: linear in `(Z_1, Z_2)` for fixed `b`, `b` by a
/// scan over 1e-4..10 (log-spaced, 400 values). Returns `(Z_1, Z_2, b, rms)`.
pub fn fit_eq_4_10(i: &[f64], z: &[f64]) -> (f64, f64, f64, f64) {
    let mut best = (0.0, 0.0, 0.0, f64::INFINITY);
    for k in 0..400 {
        let b = 10f64.powf(-4.0 + 5.0 * k as f64 / 399.0);
        let x: Vec<f64> = i.iter().map(|v| 1.0 / (b + v)).collect();
        let (z1, z2, rms) = fit_line(&x, z);
        if rms < best.3 {
            best = (z1, z2, b, rms);
        }
    }
    best
}

/// Power-law exponent of `y ∝ x^p` by a line fit in log-log space (positive values only), with
/// its standard error `rms sqrt(n / (n - 2)) / sqrt(Σ (ln x - mean)²)` (0 with fewer than three
/// points). Returns `(p, standard error)`.
pub fn power_exponent(x: &[f64], y: &[f64]) -> (f64, f64) {
    let (lx, ly): (Vec<f64>, Vec<f64>) = x
        .iter()
        .zip(y)
        .filter(|(a, b)| **a > 0.0 && **b > 0.0)
        .map(|(a, b)| (a.ln(), b.ln()))
        .unzip();
    let (_, p, rms) = fit_line(&lx, &ly);
    let n = lx.len() as f64;
    let m = lx.iter().sum::<f64>() / n;
    let sxx: f64 = lx.iter().map(|a| (a - m) * (a - m)).sum();
    let se = if lx.len() > 2 && sxx > 0.0 {
        rms * (n / (n - 2.0)).sqrt() / sxx.sqrt()
    } else {
        0.0
    };
    (p, se)
}

/// Power-law exponent of `y ≈ a x^p` by least squares in `y` itself (not in `ln y`, as
/// [`power_exponent`]): `a` in closed form for each `p`, `p` by golden-section search on
/// 0..5. Such a fit is dominated by the largest `y` (the highest `I`); it is the fit a power
/// law drawn on linear `y` axes (the thesis' Fig. 4.7c, whose log-log inset is Fig. 4.8) would
/// get from a generic curve fitter, reported beside the log-log fit because the thesis does not
/// state its method (a diagnostic, never the checked value).
pub fn power_exponent_linear(x: &[f64], y: &[f64]) -> f64 {
    let resid = |p: f64| {
        let xp: Vec<f64> = x.iter().map(|v| v.powf(p)).collect();
        let a = xp.iter().zip(y).map(|(u, v)| u * v).sum::<f64>()
            / xp.iter().map(|u| u * u).sum::<f64>().max(1e-300);
        xp.iter()
            .zip(y)
            .map(|(u, v)| (v - a * u).powi(2))
            .sum::<f64>()
    };
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut lo, mut hi) = (0.0f64, 5.0f64);
    for _ in 0..100 {
        let (c, d) = (hi - g * (hi - lo), lo + g * (hi - lo));
        if resid(c) < resid(d) {
            hi = d;
        } else {
            lo = c;
        }
    }
    0.5 * (lo + hi)
}

/// The sweep's table, one row per inertial number: `I` ± its standard deviation, `μ` (eq. 4.7),
/// `φ` and the ratio `μ(4.6)/μ(4.7)` ± their block standard errors ([`Averages::mu_se`],
/// [`Averages::phi_se`], [`Averages::gap_se`]), `Z` ± its standard deviation.
pub fn table(points: &[ShearPoint]) -> String {
    let mut t = String::from(
        "I_target  I            mu(4.7)        mu(4.6)  ratio          mu_c    mu_n    mu_s    mu_k    mu_dr    phi            Z            Gn/G~      Gs|.|/G~   Gs/G~(sl)  Gs/G~(all) sliding  s_wall  s_bot   mu_wall steady strain  wall_s\n",
    );
    for p in points {
        let a = &p.avg;
        t += &format!(
            "{:<9.0e} {:.3e}±{:.0e} {:.4}±{:.4} {:.4}   {:.4}±{:.4}  {:.4}  {:.4}  {:.4}  {:.4}  {:+.4}  {:.4}±{:.5} {:.3}±{:.2} {:.3e}  {:.3e}  {:.3e}  {:.3e}  {:.3}    {:.1}  {:.1}  {:.4}  {:<6} {:.2}   {:.0}\n",
            p.target,
            a.inertial.0,
            a.inertial.1,
            a.mu_stress.0,
            a.mu_se,
            a.mu_law,
            a.mu_law / a.mu_stress.0,
            a.gap_se,
            a.mu_contact,
            a.mu_n,
            a.mu_s,
            a.mu_spring,
            a.mu_drift,
            a.phi.0,
            a.phi_se,
            a.z.0,
            a.z.1,
            a.gamma_n_over_tilde.0,
            a.gamma_s_abs_over_tilde.0,
            a.gamma_s_over_tilde.0,
            a.gamma_s_all_over_tilde.0,
            a.sliding_fraction,
            a.wall_sigma_yy,
            a.bottom_sigma_yy,
            a.mu_wall,
            a.steady(),
            a.strain,
            p.wall_s
        );
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Both power-law fits recover an exact power law's exponent (1e-9), and a noisy one's
    /// within the noise (the log-log fit's standard error is then nonzero).
    #[test]
    fn power_fits_recover_the_exponent() {
        let x = [1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.3];
        let y: Vec<f64> = x.iter().map(|v: &f64| 2.5 * v.powf(1.87)).collect();
        let (p, se) = power_exponent(&x, &y);
        assert!((p - 1.87).abs() < 1e-9 && se < 1e-9, "{p} {se}");
        assert!((power_exponent_linear(&x, &y) - 1.87).abs() < 1e-9);
        let noisy: Vec<f64> = y
            .iter()
            .enumerate()
            .map(|(k, v)| v * (1.0 + 0.05 * if k % 2 == 0 { 1.0 } else { -1.0 }))
            .collect();
        let (p, se) = power_exponent(&x, &noisy);
        assert!((p - 1.87).abs() < 3.0 * se && se > 0.0, "{p} ± {se}");
    }

    /// The cell's restitution law: `γ_n` gives `e = 0.5` at the calibration speed
    /// `sqrt(P/ρ)` (1e-6), and `e` falls with the impact speed (the viscous term
    /// `sqrt(δ) v_n` grows relative to the elastic one). The thesis' DS1 curve (Fig. 4.3b,
    /// against `v_c sqrt(ρ/k_n)`; our calibration point is `sqrt(P/k_n) = 1e-3` there) is not
    /// given numerically, so the printed values are what our cell has instead.
    #[test]
    fn restitution_calibration() {
        let spec = ShearSpec::default();
        let g = spec.gamma_n();
        let (m, _) = crate::solver::mass_and_inv_inertia::<3>(spec.density, 0.5 * spec.d);
        let e = |v: f64| {
            crate::validation::hertz_restitution_rk4(
                spec.kn(),
                g,
                0.5 * m,
                0.25 * spec.d,
                v,
                20_000,
                false,
            )
        };
        assert!((e(spec.vp()) - 0.5).abs() < 1e-6, "{}", e(spec.vp()));
        let speeds = [1e-3, 1e-2, 0.1, 0.3, 1.0, 3.0];
        let es: Vec<f64> = speeds.iter().map(|k| e(k * spec.vp())).collect();
        println!("e at v/sqrt(P/rho) = {speeds:?}: {es:?}");
        assert!(es.windows(2).all(|w| w[1] < w[0]), "{es:?}");
    }

    /// The cell's size distribution: "diameters `(1 ± 0.2) d̃` with equal probability" (module
    /// doc) means half the free grains small, within 3 binomial standard deviations. Until
    /// session 6 [`crate::config::random_packing_bidisperse`] drew a radius per placement *try*,
    /// so large grains, rejected more often at the loose packing's φ = 0.33, were
    /// under-represented (72 % small; mean grain volume 0.445 d̃³ against 0.586 d̃³).
    #[test]
    fn bidisperse_cell_has_equal_numbers() {
        let spec = SweepPlan::reduced_cell().spec;
        let d = build(&spec).unwrap();
        let free: Vec<usize> = (0..d.len()).filter(|&i| !d.is_driven(i)).collect();
        let small = free.iter().filter(|&&i| d.r[i] < 0.5 * spec.d).count() as f64;
        let n = free.len() as f64;
        let frac = small / n;
        println!("small grains: {small} of {n} ({frac:.3})");
        assert!((frac - 0.5).abs() < 3.0 * (0.25 / n).sqrt(), "{frac}");
    }

    /// Energy conservation in the sheared cell (I = 0.05, 20,000 steps, strain 0.4): the walls'
    /// work equals the change of kinetic and elastic energy plus the dissipation `∫(Γ_n + Γ_s)`
    /// minus the springs' stiffening power. Tolerance 1 % of the work (measured: 0.26 %). The
    /// Hertz history law has one non-work channel that is not measured, the Coulomb-limit
    /// rescaling of a sliding contact's spring when its normal force changes, and the rates are
    /// sampled once per step; both stay well inside the tolerance.
    #[test]
    fn shear_cell_energy_balance() {
        let spec = ShearSpec::quick();
        let mut d = build(&spec).unwrap();
        compress(&mut d, &spec, 400_000).unwrap();
        // the compressed packing carries P A within the compression's 1 %
        let area = d.domain.length(0) * d.domain.length(2);
        let rel = d.drives[TOP].force[1] / (spec.pressure * area) - 1.0;
        assert!(rel.abs() < 0.01, "{rel}");
        set_inertial_number(&mut d, &spec, 0.05);
        let dt = d.stable_step();
        for _ in 0..20_000 {
            d.step(dt).unwrap();
        }
        let [w, dke, du, gn, gs, pk] = energy_balance(&mut d, 20_000).unwrap();
        let res = (w + pk - dke - du - gn - gs) / w;
        println!("W {w:.4e} J, dKE {dke:.3e}, dU {du:.3e}, Γn {gn:.4e}, Γs {gs:.4e}, Pk {pk:.3e}: residual {res:.3e}");
        assert!(w > 0.0 && gn > 0.0 && gs > 0.0);
        assert!(res.abs() < 0.01, "{res}");
    }

    /// Diagnostic of validation 6 at chosen inertial numbers (`PROBE_I=0.5,0.2`, optional
    /// `PROBE_TRANSIENT`, `PROBE_WINDOW`, `PROBE_SAMPLES`, `PROBE_WALL_MASS`; full cell, about 1-3 min): the averages,
    /// then over 4000 further steps the walls' shear and normal work, the dissipation (net of
    /// the springs' stiffening power), ΔKE, the top wall's mean push and speed and the gap.
    /// Measured with the piston at I = 0.5 (6 + 8 strain): μ(4.7) 0.466, μ(4.6) 0.492, σ_yy 1101
    /// Pa; at I = 0.2 (after it, 6 + 8): 0.468, 0.473, σ_yy 1005 Pa. Piston mass at I = 0.5
    /// (`PROBE_WALL_MASS`, units of the wall's grains): 0.2 → μ(4.6)/μ(4.7) 1.092, σ_yy 1141 Pa;
    /// 1 → 1.057, 1101 Pa; 10 → 0.848, 1298 Pa (the heavy piston breathes: 416 Pa push over the
    /// last 4000 steps).
    #[test]
    #[ignore = "diagnostic, 1-3 min; measured values in the doc comment"]
    fn probe_wall_power() {
        let i_list: Vec<f64> = std::env::var("PROBE_I")
            .unwrap_or("0.5".into())
            .split(',')
            .map(|x| x.parse().unwrap())
            .collect();
        let mut plan = SweepPlan::reduced_cell();
        if let Ok(m) = std::env::var("PROBE_WALL_MASS") {
            plan.spec.wall_mass = m.parse().unwrap();
        }
        let mut d = build(&plan.spec).unwrap();
        let t0 = std::time::Instant::now();
        compress(&mut d, &plan.spec, 2_000_000).unwrap();
        let s0 = sample(&d, &plan.spec, 0.0);
        println!(
            "compress {:.1} s: gap/d {:.3}, phi {:.4}, sigma_yy {:.1}, free {}",
            t0.elapsed().as_secs_f64(),
            gap(&d) / plan.spec.d,
            s0.phi,
            s0.sigma_yy,
            (0..d.len()).filter(|&k| !d.is_driven(k)).count()
        );
        let area = d.domain.length(0) * d.domain.length(2);
        for i in i_list {
            let env = |k: &str, v: f64| std::env::var(k).map_or(v, |x| x.parse().unwrap());
            let a = run(
                &mut d,
                &plan.spec,
                i,
                env("PROBE_TRANSIENT", 3.0),
                env("PROBE_WINDOW", 2.0),
                env("PROBE_SAMPLES", 4000.0) as usize,
            )
            .unwrap();
            let h0 = gap(&d);
            let (mut px, mut py, mut f, mut u, mut gam, mut t) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
            let ke0 = d.free_kinetic_energy();
            let n = 4000;
            for _ in 0..n {
                let dt = d.stable_step();
                d.step(dt).unwrap();
                for k in (0..d.len()).filter(|&k| d.is_driven(k)) {
                    let fc = d.contact_force(k);
                    px += -fc[0] * d.v[k][0] * dt;
                    py += -fc[1] * d.v[k][1] * dt;
                }
                f += d.drives[TOP].force[1] * dt;
                u += d.drives[TOP].velocity[1] * dt;
                // indices change at the rebuilds (particle sort): `free` is taken afresh
                let free: Vec<bool> = (0..d.len()).map(|k| !d.is_driven(k)).collect();
                let b = d.contact_budget(dt, |p, q| free[p] || free[q]);
                gam += (b.gamma_n + b.gamma_s - b.spring_power) * dt;
                t += dt;
            }
            println!(
                "I {i}: phi {:.4} sigma_yy {:.1} I {:.3e}",
                a.phi.0, a.sigma_yy.0, a.inertial.0
            );
            println!(
                "I {i}: mu47 {:.4} mu46 {:.4}; over {t:.3e} s: gap {h0:.4e} -> {:.4e}, P_top {:.1} Pa, u_top {:.3e} m/s, W_x {px:.4e} W_y {py:.4e} diss {gam:.4e} dKE {:.3e} -> (W - diss)/W {:.3e}",
                a.mu_stress.0,
                a.mu_law,
                gap(&d),
                f / t / area,
                u / t,
                d.free_kinetic_energy() - ke0,
                (px + py - gam) / px
            );
            let free: Vec<bool> = (0..d.len()).map(|k| !d.is_driven(k)).collect();
            let (yb, yt) = (wall_height(&d, BOTTOM), wall_height(&d, TOP));
            let out: Vec<(f64, f64)> = (0..d.len())
                .filter(|&k| free[k] && (d.x[k][1] > yt || d.x[k][1] < yb))
                .map(|k| ((d.x[k][1] - yb) / plan.spec.d, d.v[k][1]))
                .collect();
            let vmax = (0..d.len())
                .filter(|&k| free[k])
                .map(|k| crate::geom::norm(&d.v[k]))
                .fold(0.0, f64::max);
            println!(
                "  outside the walls: {} {:?}; vmax {vmax:.3} m/s; gap/d {:.2}",
                out.len(),
                &out[..out.len().min(5)],
                (yt - yb) / plan.spec.d
            );
        }
    }

    /// Diagnostic of the cell's σ_yy against the walls' traction (`PROBE_I`, default 0.5;
    /// `PROBE_TRANSIENT`, `PROBE_WINDOW` strains, `PROBE_SAMPLES`, `PROBE_BINS`): the full cell
    /// is compressed, sheared for the transient, then [`virial_yy`] is averaged over the window
    /// and printed term by term with the profile across the cell.
    #[test]
    #[ignore = "diagnostic, about 1-2 min; findings in the module doc"]
    fn probe_stress_profile() {
        let env = |k: &str, v: f64| std::env::var(k).map_or(v, |x| x.parse().unwrap());
        let plan = SweepPlan::reduced_cell();
        let spec = &plan.spec;
        let mut d = build(spec).unwrap();
        compress(&mut d, spec, 2_000_000).unwrap();
        let i = env("PROBE_I", 0.5);
        let bins = env("PROBE_BINS", 10.0) as usize;
        let a = run(&mut d, spec, i, env("PROBE_TRANSIENT", 3.0), 0.0, 1).unwrap();
        let _ = a;
        let window = env("PROBE_WINDOW", 4.0);
        let n = env("PROBE_SAMPLES", 2000.0) as usize;
        let rate = |d: &Dem<3>| (d.drives[BOTTOM].velocity[0] - d.drives[TOP].velocity[0]) / gap(d);
        let area = d.domain.length(0) * d.domain.length(2);
        let mut sum = VirialYy {
            bins_contact: vec![0.0; bins],
            bins_kinetic: vec![0.0; bins],
            ..VirialYy::default()
        };
        let (mut h, mut syy, mut kyy, mut syy_c) = (0.0, 0.0, 0.0, 0.0);
        let blocks = env("PROBE_BLOCKS", 20.0) as usize;
        let mut blk = [0.0f64; 6];
        let t_start = d.time;
        for step in 0..n {
            let mut s = 0.0;
            let mut dt = 0.0;
            while s < window / n as f64 {
                dt = d.stable_step();
                d.step(dt).unwrap();
                s += dt * rate(&d);
            }
            let v = virial_yy(&d, bins);
            let smp = sample(&d, spec, dt);
            syy += smp.sigma_yy;
            syy_c += smp.contact_yy;
            kyy += smp.sigma_yy - smp.contact_yy;
            h += gap(&d);
            let (mut mass, mut my, mut mv) = (0.0, 0.0, 0.0);
            for k in (0..d.len()).filter(|&k| !d.is_driven(k)) {
                mass += d.m[k];
                my += d.m[k] * d.x[k][1];
                mv += d.m[k] * d.v[k][1];
            }
            let yb = wall_height(&d, BOTTOM);
            for (b, x) in blk.iter_mut().zip([
                -v.wall_force[0] / area,
                v.wall_force[1] / area,
                smp.sigma_yy,
                (my / mass - yb) / gap(&d),
                mv / mass,
                gap(&d) / spec.d,
            ]) {
                *b += x;
            }
            if (step + 1) % (n / blocks).max(1) == 0 {
                let k = (n / blocks).max(1) as f64;
                println!(
                    "t {:.4} s: F_bot/A {:.1} F_top/A {:.1} sigma_yy {:.1} com/H {:.4} v_com {:+.4} H/d {:.3}",
                    d.time - t_start,
                    blk[0] / k,
                    blk[1] / k,
                    blk[2] / k,
                    blk[3] / k,
                    blk[4] / k,
                    blk[5] / k
                );
                blk = [0.0; 6];
            }
            sum.contact_ff += v.contact_ff;
            sum.free_moment += v.free_moment;
            sum.kinetic += v.kinetic;
            sum.contact_outside += v.contact_outside;
            for w in 0..2 {
                sum.contact_fw[w] += v.contact_fw[w];
                sum.wall_moment[w] += v.wall_moment[w];
                sum.wall_force[w] += v.wall_force[w];
            }
            for k in 0..bins {
                sum.bins_contact[k] += v.bins_contact[k];
                sum.bins_kinetic[k] += v.bins_kinetic[k];
            }
        }
        let nf = n as f64;
        let h = h / nf;
        let vol = area * h;
        let m = |x: f64| x / nf / vol;
        println!(
            "I {i}: H/d {:.3}, sample(): sigma_yy {:.1} Pa (contact {:.1}, kinetic {:.1})",
            h / spec.d,
            syy / nf,
            syy_c / nf,
            kyy / nf
        );
        println!(
            "virial/V (Pa): C_ff {:.1}, C_fw bottom {:.1} top {:.1}, Σ m v_y² {:.1}, outside the planes {:.1}",
            m(sum.contact_ff), m(sum.contact_fw[0]), m(sum.contact_fw[1]), m(sum.kinetic), m(sum.contact_outside)
        );
        let (fb, ft) = (sum.wall_force[0] / nf, sum.wall_force[1] / nf);
        println!(
            "wall force / A: bottom {:.1} top {:.1} Pa; H_eff = (M_top + M_bot)/F: top at {:.4} d, bottom at {:.4} d from their mean planes",
            fb / area, ft / area,
            (sum.wall_moment[1] / sum.wall_force[1] - (wall_height(&d, TOP))) / spec.d,
            (sum.wall_moment[0] / sum.wall_force[0] - (wall_height(&d, BOTTOM))) / spec.d,
        );
        println!(
            "identity: Σ y F (free) {:.4e} vs -Σ m v_y² {:.4e}; C + K {:.4e} vs Σ_w y_w F_w {:.4e}",
            sum.free_moment / nf,
            -sum.kinetic / nf,
            (sum.contact_ff + sum.contact_fw[0] + sum.contact_fw[1] + sum.kinetic) / nf,
            (sum.wall_moment[0] + sum.wall_moment[1]) / nf
        );
        let vb = vol / bins as f64;
        for k in 0..bins {
            let (c, kk) = (sum.bins_contact[k] / nf / vb, sum.bins_kinetic[k] / nf / vb);
            println!(
                "bin {k}: contact {c:.1} kinetic {kk:.1} total {:.1}",
                c + kk
            );
        }
    }

    /// A part of validation 6's sweep (`PROBE_POINTS=I:transient:window,...`, default the full
    /// plan's 0.2 and 0.5 points; `PROBE_PRESHEAR=I:strain`, default none): the full cell
    /// compressed, then the points in
    /// order, printed as [`table`] with the cell's σ_yy over the mean of the two walls'
    /// tractions. Measured in the module doc ("The cell's σ_yy and the walls' traction").
    #[test]
    #[ignore = "diagnostic, about 2 min of CPU for the default points"]
    fn probe_sweep() {
        let mut plan = SweepPlan::reduced_cell();
        plan.preshear = std::env::var("PROBE_PRESHEAR").ok().map(|p| {
            let v: Vec<f64> = p.split(':').map(|x| x.parse().unwrap()).collect();
            (v[0], v[1])
        });
        plan.points = std::env::var("PROBE_POINTS")
            .unwrap_or("0.2:10:26,0.5:25:65".into())
            .split(',')
            .map(|p| {
                let v: Vec<f64> = p.split(':').map(|x| x.parse().unwrap()).collect();
                (v[0], v[1], v[2])
            })
            .collect();
        let pts = sweep(&plan).unwrap();
        println!("{}", table(&pts));
        for p in &pts {
            let a = &p.avg;
            println!(
                "I {:.0e}: sigma_yy {:.1} ± {:.1} (std) Pa, walls: top {:.1} bottom {:.1}, cell / mean {:.4}",
                p.target,
                a.sigma_yy.0,
                a.sigma_yy.1,
                a.wall_sigma_yy,
                a.bottom_sigma_yy,
                a.sigma_yy.0 / (0.5 * (a.wall_sigma_yy + a.bottom_sigma_yy))
            );
        }
    }

    /// μ by the friction law (eq. 4.6) against μ by the stress (eq. 4.7) in the quick cell at
    /// I = 0.05, within 5 % (validation 6 holds the full-size cell to 3 %).
    #[test]
    fn friction_law_matches_stress_in_a_quick_cell() {
        let spec = ShearSpec::quick();
        let mut d = build(&spec).unwrap();
        compress(&mut d, &spec, 400_000).unwrap();
        let a = run(&mut d, &spec, 0.05, 0.5, 1.0, 50).unwrap();
        println!("{a:?}");
        let (m7, m6) = (a.mu_stress.0, a.mu_law);
        assert!(m7 > 0.1 && m7 < 1.0, "{m7}");
        assert!((m6 - m7).abs() < 0.05 * m7, "eq. 4.6 {m6} vs eq. 4.7 {m7}");
        assert!((a.mu_n + a.mu_s - a.mu_spring - m6).abs() < 1e-12 * m6);
        assert!((a.inertial.0 - 0.05).abs() < 0.2 * 0.05, "{:?}", a.inertial);
    }
}
