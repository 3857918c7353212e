//! Validation checks of the granular solver (`grainflow validate sph`).
//!
//! Hydrostatics and rest (issue 4, checks 1 and 6): a layer of 10 × 10 × 10 particles
//! (Δx = 1 cm, ρ0 = 1550 kg/m³, κ = 1e5 Pa, μ = 0.5, β off), periodic in x and y, on three
//! boundary layers, settles under gravity from the lattice, once with the thesis's model
//! (`viscous`, 0.3 s) on boundary particles whose pressure is extrapolated from the interior
//! (`boundary_pressure: extrapolated`, Adami et al. 2012, see [`BoundaryPressure`]) and once
//! with the [`elastic_model`] (elastic sub-yield stress, artificial viscosity α = 1; 1 s) on the
//! thesis's boundary (ρ0 = 0.97 ρ0: with the extrapolated boundary this layer is not at rest at
//! 1 s, KE density 3.0e-4 J/m³, measured). Then:
//!
//! - `sph_hydrostatic_pressure` (thesis model): the largest relative error, over the layers
//!   below the first (free-surface) layer, of the layer-mean pressure against `ρ g z`. The
//!   reference of layer `k` (from the top) is the weight per unit area above its centre,
//!   `m g N_layer (k − ½)/A`. The pressure is the SPH field at the particles, i.e. the
//!   Shepard-normalised interpolant (5.15) of the particle pressures
//!   ([`SphGranular::smoothed_pressure`]); the raw particle values carry an odd-even layer mode
//!   that the symmetric gradient (5.20) cannot see on a lattice. Tol 2 %.
//!   `sph_hydrostatic_vertical_stress_elastic`: the same for the vertical normal stress
//!   `p − τ_zz` of the elastic model (its pressure is the mean stress, not the vertical one).
//!   `sph_hydrostatic_pressure_continuity[_lattice_gradient]`: the thesis's model with
//!   `density: continuity` on the extrapolated boundary ([`continuity_model`]; `_lattice_gradient`
//!   with `kernel_gradient: lattice`, in the quick suite; the other in the full suite), read at
//!   the particles (see "Check 1 with the continuity density" below).
//! - `sph_hydrostatic_min_height[_elastic]`: the lowest interior particle stays above the wall
//!   plane.
//! - `sph_hydrostatic_rest_ke_density[_elastic]`: kinetic energy density at the end of settling
//!   below the rest criterion 1e-5 J/m³ of ch. 5.4.1.
//! - `sph_static_layer_creep_{T}s[_elastic]`: the largest displacement of an interior particle
//!   over a further `T` of simulated time after settling, against 0.1 Δx (check 6 for a flat
//!   pile; quick: elastic 0.5 s; full: both models 2 s).
//!
//! ## Decision: how a pile rests (checks 2 and 6)
//!
//! Measured on the settled layer (`explore_settling`, `explore_hydrostatic_creep`):
//!
//! | model | settled lattice | creep over 2 s after settling |
//! |---|---|---|
//! | thesis (viscous, D_min = 1) | a 2nd-layer mode grows at 58 s⁻¹ from ~0.45 s | 1.45 Δx |
//! | + Monaghan artificial stress ε = 0.1 (Monaghan 2000, the thesis's ref. 138, applied to the compressive p) | unstable from 0.45 s, as without | — |
//! | elastic sub-yield, no artificial viscosity | lattice breaks up while settling (KE density 0.9 J/m³ at 1 s) | — |
//! | elastic + α = 0.5 | settles (7e-7 J/m³ at 1 s) | 0.81 Δx (a mode grows) |
//! | elastic + α = 1 | settles (7.2e-7 J/m³ at 1 s) | **0.014 Δx** (0.5 s: 2.4e-5 Δx) |
//! | thesis + α = 1 | settles (3.0e-6 J/m³ at 0.3 s) | **0.0046 Δx** (15 min of wall time) |
//!
//! The cubic lattice under a positive pressure is not a stable SPH equilibrium with the cubic
//! spline at h = 1.2 Δx (the gas actor found the same, `gas/`): the 2nd-layer mode is one the
//! central differences of eq. (5.21) do not see, so the rate-dependent friction cannot resist
//! it; a pairwise dissipation (Monaghan's artificial viscosity, which sees `v_ab · r_ab` of each
//! pair) can: α = 1 alone keeps the thesis's flat layer at rest. A slope below its friction
//! angle still creeps with the thesis's regularised law (at `D_min τ/(μp)`, see
//! [`run_incline_creep`]), so the angle of repose (check 2) needs a sub-yield stress as well.
//! The rest checks therefore run the [`elastic_model`]: the thesis's eq. (5.4) yield stress
//! above yield, an elastic deviatoric stress below it (see [`crate::sub_yield`], which also
//! removes the viscous step, so its 2 s window takes 2 min here, not 15), and α = 1. The thesis's
//! model stays the actor's default and is still checked where it can be (and with α = 1 in the
//! full suite).
//!
//! ## Check 1 with the extrapolated boundary pressure, measured
//!
//! `SPH_EXTRAP=1 SPH_T=0.3 cargo test --release -p grainflow-sph --lib explore_settling --
//! --ignored --nocapture` (25 s under load), thesis model, layer means against `ρ g z`
//! (layers 1 to 10 from the top):
//!
//! | layer | 2 | 3 | 4 | 5 | 6 | 7 | 8 | 9 | 10 |
//! |---|---|---|---|---|---|---|---|---|---|
//! | raw p | +14.9 % | +7.0 % | −4.7 % | +7.3 % | −1.6 % | +4.3 % | +0.5 % | +2.8 % | +1.7 % |
//! | smoothed p | −9.9 % | +5.7 % | −0.0 % | +3.1 % | +1.4 % | +2.3 % | +1.8 % | +2.0 % | −1.0 % |
//! | thesis boundary, smoothed | −10 % | | | | | | | | −22.5 % |
//!
//! The extrapolated boundary removes the bottom layer's artefact (−22.5 % → −1.0 %) and the
//! odd-even pattern is now driven from the free surface: the top layer's Shepard density is
//! 4.3 % below ρ0, so it carries no pressure (eq. 5.5 has no tension) and sags to 7.8 mm above
//! the second layer, whose pressure must then carry it alone (+15 % raw). Two causes remain,
//! neither of the boundary: (i) that free-surface layer (layers 2 and 3 outside 2 %); (ii) the
//! lattice quadrature of the kernel gradient, `Σ_b V_b (z_b − z_a) ∂W/∂z_a = 0.981` instead of 1
//! at h = 1.2 Δx, so the symmetric eq. (5.20) balances gravity with a pressure gradient 1.9 %
//! steeper than `ρ g` (the deep layers' +1.4 to +2.3 %). Check 1 therefore still fails
//! (measured 9.9e-2, layer 2), with every layer from the 4th down within 3.1 %.
//!
//! ## Check 1 with the continuity density (Monaghan 1994), measured
//!
//! `SPH_EXTRAP=1 SPH_CONTINUITY=1 [SPH_GRADLAT=1] SPH_T=0.3 cargo test --release -p
//! grainflow-sph --lib explore_settling -- --ignored --nocapture` (21 s, loaded), the thesis's
//! model with `density: continuity` ([`crate::density`]) on the extrapolated boundary. The layer
//! settles by 0.2 s (KE density 1e-17 J/m³ at 0.3 s) with no odd-even pattern: the free-surface
//! layer keeps its compressed density (ρ = 1550.85, p = 82 Pa ≈ 1.08 ρ g Δx/2), so it carries
//! its own weight. Layer means against `ρ g z` (layers 1 to 10 from the top):
//!
//! | kernel gradient | | 2 | 3 | 4 | 5 | 6 | 7 | 8 | 9 | 10 |
//! |---|---|---|---|---|---|---|---|---|---|---|
//! | thesis | raw p | +3.0 % | +1.4 % | +2.5 % | +1.6 % | +2.4 % | +1.6 % | +2.4 % | +1.6 % | +2.3 % |
//! | thesis | smoothed | +3.1 % | +1.9 % | +2.1 % | +1.9 % | +2.1 % | +1.9 % | +2.0 % | +1.8 % | −0.8 % |
//! | `lattice` | raw p | +0.8 % | −0.4 % | +0.5 % | −0.2 % | +0.4 % | −0.2 % | +0.3 % | −0.2 % | +0.3 % |
//! | `lattice` | smoothed | +1.1 % | −0.0 % | +0.2 % | +0.0 % | +0.1 % | +0.0 % | +0.1 % | −0.1 % | −2.7 % |
//!
//! What remains with the kernel's own gradient is the lattice quadrature (the uniform +1.9 %);
//! `kernel_gradient: lattice` ([`crate::density::KernelGradient`]) removes it. The check line
//! `sph_hydrostatic_pressure_continuity_lattice_gradient` (quick suite) passes at 0.81 %;
//! `…_continuity` (thesis gradient, full suite) fails at 3.0 %.
//!
//! Decision, the read-out: the continuity layers are checked on the particle pressure `p_a`
//! (eq. 5.5 of the particle's density: the SPH solution at the particle's position), the
//! Shepard-density layers on the smoothed interpolant as before. The smoothing was introduced to
//! filter the odd-even layer mode of the Shepard runs (raw ±15 %), which the continuity runs do
//! not have; and the interpolant over interior neighbours is one-sided next to the wall, where
//! for a linear field it returns the value at the neighbourhood's centroid, above the particle:
//! the bottom layer's −2.7 % (and −0.8 % with the thesis gradient, on top of +2.3 %) is that
//! read-out's bias, not the field's. The reference is unchanged: the weight per unit area above
//! the layer's centre, `m g N_layer (k − ½)/A`, i.e. depth measured in layers of the column's
//! mass (the mass-equivalent depth), independent of where the particles sit.
//!
//! ## Before: the thesis's boundary (check 1), measured
//!
//! With the thesis's boundary neither model meets 2 %: the layer values alternate from layer to layer (below). The
//! elastic model's settled layer (α = 1) has raw vertical stresses +15 %, +4 %, −2 %, +8 %,
//! −5 %, +13 %, −12 %, +24 %, −26 % about ρ g z (layers 2 to 10), so the odd-even mode is not a
//! property of the viscous law; with the boundary at `boundary_rho0_factor = 1` the pattern
//! shrinks to ±6 % but the elastic layer then does not settle (KE density rising to 7e-3 J/m³ at
//! 1 s). The likely cure is a boundary whose pressure is extrapolated from the interior
//! (Adami et al. 2012) instead of the thesis's reduced boundary ρ0 — not tried.
//!
//! The thesis-model runs use the default `D_min = 1 s⁻¹`. At rest the deviatoric stress `(μp + c) D/‖D‖_reg`
//! vanishes whatever `D_min`, so the settled pressures do not depend on it (measured: layer
//! pressures with D_min = 1 and 5 s⁻¹ agree within 0.5 %), but the settling does: with 5 s⁻¹ the
//! kinetic energy density is still 2e-4 J/m³ at 0.3 s, with 1 s⁻¹ it is 3e-13 J/m³.
//!
//! Why checks 1 and 6 fail with the thesis's model (measured, see the ignored tests and
//! `explore`):
//!
//! - Odd-even modes. Eq. (5.21) and eq. (5.20) are central differences on a lattice: an
//!   alternating (layer-by-layer) velocity, displacement or pressure is in the null space of
//!   both to first order. The settled layer's equilibrium therefore carries an odd-even gap and
//!   pressure pattern, driven from the boundary interface: the gaps alternate 10.95/9.57 mm,
//!   raw layer pressures ±15 % to ±40 % about ρ g z, and even the smoothed pressure keeps ±5-7 %
//!   (worst layers: 2nd from the top −10 %, bottom −22.5 %). A damped settle (velocities
//!   decayed at 300 s⁻¹) reaches the same state to four digits: it is the discrete equilibrium,
//!   not a left-over transient. With `boundary_rho0_factor = 1` the bottom layer's artifact (the
//!   thesis's "pressure drop in the bottom-most layer", ch. 5.4.1) goes from −22.5 % to +5 % but
//!   the 2nd layer stays at −10 %; a 30-layer column does not settle at all (the cubic lattice
//!   buckles at the bottom, layers interleave by 0.4 s).
//! - The settled cubic lattice is not a stable equilibrium: from round-off, a mode with vertical
//!   motion in the 2nd layer (under the stress-free free-surface layer, p = 0 because its
//!   summation density is 4 % below ρ0) grows at 58 s⁻¹ with D_min = 1 s⁻¹ and at the same rate
//!   with D_min = 5 s⁻¹ (the friction law cannot resist a mode eq. 5.21 does not see); with
//!   D_min = 0.2 s⁻¹ the layer never settles (‖D‖ noise above D_min gets the full μp in a random
//!   direction); Monaghan artificial viscosity α = 0.5 only slows the growth to 24 s⁻¹ (tried,
//!   not kept). A jittered lattice (0.1 Δx) never settles either (|v| ≈ 0.1 m/s at 1 s).
//! - The regularisation makes a sloped pile creep: see [`run_incline_creep`], which checks the
//!   creep rate `D_min tanθ/μ` the regularised law predicts. With the rest criterion
//!   1e-5 J/m³ (|v| ≈ 1e-4 m/s) a 20 cm pile near its angle of repose would need D_min ≲ 1e-3
//!   s⁻¹, i.e. a viscous step (eq. 5.28 corrected) near 1e-8 s.

use crate::granular::SphGranular;
use crate::params::{BoundaryPressure, SphGranularParams};
use grainflow_runtime::{CheckLine, ErrorKind, Time};
use std::time::Instant;

/// Parameters of the hydrostatic layer: `n³` particles, Δx = 1 cm, periodic in x and y.
pub fn hydrostatic_params(n: usize, nz: usize) -> SphGranularParams {
    let dx = 0.01;
    let l = n as f64 * dx;
    let hz = nz as f64 * dx;
    let mut p = SphGranularParams::new(dx, [l, l, 2.0 * hz], [l, l, hz]);
    p.periodic = [true, true, false];
    p.mu_l = 0.5;
    p.dilation = false;
    p
}

/// Result of a hydrostatic settling run.
#[derive(Clone, Debug)]
pub struct Hydrostatic {
    /// Layer-mean smoothed pressure, top (`k = 1`) first (Pa).
    pub layer_pressure: Vec<f64>,
    /// Layer-mean raw particle pressure (Pa).
    pub layer_raw_pressure: Vec<f64>,
    /// Layer-mean smoothed vertical normal stress `p − τ_zz` (Pa; the pressure with `viscous`).
    pub layer_vertical_stress: Vec<f64>,
    /// Reference `ρ g z` at each layer's centre (Pa).
    pub layer_reference: Vec<f64>,
    /// Smallest distance of an interior particle above the bottom wall plane (m).
    pub min_height: f64,
    /// Kinetic energy density at the end of settling (J/m³).
    pub ke_density: f64,
    /// Largest interior displacement during the creep window (m).
    pub creep: f64,
    pub dx: f64,
    pub steps: u64,
    pub settle_wall_s: f64,
    pub creep_wall_s: f64,
}

/// Settles an `n³` layer for `settle` seconds, measures, then runs `creep_time` more seconds.
pub fn run_hydrostatic(
    n: usize,
    settle: f64,
    creep_time: f64,
    tweak: impl Fn(&mut SphGranularParams),
) -> Result<Hydrostatic, String> {
    let t0 = Instant::now();
    let mut p = hydrostatic_params(n, n);
    tweak(&mut p);
    let g = -p.gravity[2];
    let dx = p.dx;
    let wall_plane = p.box_lo[2];
    let mut a = SphGranular::new(p).map_err(|e| e.to_string())?;
    let windows = 50;
    for w in 1..=windows {
        a.run_to(Time::from_secs(settle * w as f64 / windows as f64))
            .map_err(|e| e.to_string())?;
    }
    let per_layer = n * n;
    let area = (n as f64 * dx).powi(2);
    let m = a.mass();
    let smooth = a.smoothed_pressure();
    let vertical = a.smoothed_vertical_stress();
    let (mut layer_pressure, mut layer_raw_pressure, mut layer_reference) =
        (Vec::new(), Vec::new(), Vec::new());
    let mut layer_vertical_stress = Vec::new();
    for k in 1..=n {
        // Interior ids are z-major from the bottom: layer k from the top is block layer n − k.
        let ids = (n - k) * per_layer..(n - k + 1) * per_layer;
        let mean = |f: &dyn Fn(usize) -> f64| ids.clone().map(f).sum::<f64>() / per_layer as f64;
        layer_pressure.push(mean(&|i| smooth[i]));
        layer_raw_pressure.push(mean(&|i| a.pressures()[i]));
        layer_vertical_stress.push(mean(&|i| vertical[i]));
        layer_reference.push(m * g * per_layer as f64 * (k as f64 - 0.5) / area);
    }
    let n_int = a.n_interior();
    let min_height = a.positions()[..n_int]
        .iter()
        .map(|x| x[2] - wall_plane)
        .fold(f64::INFINITY, f64::min);
    let ke_density = a.kinetic_energy() / (area * n as f64 * dx);
    let settle_wall_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let x0 = a.positions()[..n_int].to_vec();
    let t_settled = a.time();
    if creep_time > 0.0 {
        a.run_to(t_settled + Time::from_secs(creep_time))
            .map_err(|e| e.to_string())?;
    }
    let l = n as f64 * dx;
    let creep = x0
        .iter()
        .zip(&a.positions()[..n_int])
        .map(|(p, q)| {
            let mut d2 = 0.0;
            for k in 0..3 {
                let mut d = q[k] - p[k];
                if k < 2 {
                    d -= l * (d / l).round();
                }
                d2 += d * d;
            }
            d2.sqrt()
        })
        .fold(0.0, f64::max);
    Ok(Hydrostatic {
        layer_pressure,
        layer_raw_pressure,
        layer_vertical_stress,
        layer_reference,
        min_height,
        ke_density,
        creep,
        dx,
        steps: a.steps(),
        settle_wall_s,
        creep_wall_s: t1.elapsed().as_secs_f64(),
    })
}

/// Settling and creep times (s) of the hydrostatic checks: the thesis's (viscous) model settles
/// 0.3 s (quick: no creep window, full: 2 s); the [`elastic_model`] settles 1 s (its
/// undamped elastic waves decay by the artificial viscosity only: KE density 7e-6 J/m³ at
/// 0.8 s, 7e-7 at 1 s) and creeps 0.5 s (quick) or 2 s (full).
pub fn hydrostatic_times(quick: bool, elastic: bool) -> (f64, f64) {
    match (elastic, quick) {
        (false, true) => (0.3, 0.0),
        (false, false) => (0.3, 2.0),
        (true, true) => (1.0, 0.5),
        (true, false) => (1.0, 2.0),
    }
}

/// The models of the hydrostatic layer: the thesis's; the thesis's with artificial viscosity
/// α = [`RESTING_ALPHA`] (full suite only: its viscous step makes the 2 s window take 15 min
/// here); the [`elastic_model`]; the thesis's with `density: continuity` (Monaghan 1994, the
/// thesis's ref. 124, see [`crate::density`]) on the extrapolated boundary, with the kernel's own
/// gradient (full suite) and with `kernel_gradient: lattice`.
#[derive(Clone, Copy, Debug, PartialEq)]
enum LayerModel {
    Thesis,
    ThesisViscosity,
    Elastic,
    Continuity,
    ContinuityLattice,
}

/// The continuity-density layer of check 1: the thesis's model with `density: continuity`, the
/// extrapolated boundary and, with `lattice`, `kernel_gradient: lattice`.
pub fn continuity_model(p: &mut SphGranularParams, lattice: bool) {
    p.density = crate::params::DensityModel::Continuity;
    p.boundary_pressure = BoundaryPressure::Extrapolated;
    if lattice {
        p.kernel_gradient = crate::params::KernelGradient::Lattice;
    }
}

/// Largest relative deviation from `reference` over the layers below the first (the
/// free-surface layer).
fn worst_below_first(values: &[f64], reference: &[f64]) -> f64 {
    values
        .iter()
        .zip(reference)
        .skip(1)
        .map(|(p, r)| ((p - r) / r).abs())
        .fold(0.0, f64::max)
}

/// The check lines of the hydrostatic layer (checks 1 and 6): with the thesis's model
/// (`viscous`) the pressure against `ρ g z`; with the [`elastic_model`] the vertical normal stress
/// `p − τ_zz` (the pressure is not `ρ g z` in an elastic layer at rest: the horizontal stress
/// differs from the vertical one, see [`crate::sub_yield`]; the vertical stress is `ρ g z` by
/// equilibrium alone). Both with the boundary, rest and creep lines.
pub fn hydrostatic_checks(quick: bool) -> Vec<CheckLine> {
    let mut out = Vec::new();
    let models: &[LayerModel] = if quick {
        &[
            LayerModel::Thesis,
            LayerModel::Elastic,
            LayerModel::ContinuityLattice,
        ]
    } else {
        &[
            LayerModel::Thesis,
            LayerModel::ThesisViscosity,
            LayerModel::Elastic,
            LayerModel::Continuity,
            LayerModel::ContinuityLattice,
        ]
    };
    for &model in models {
        let elastic = model == LayerModel::Elastic;
        let (settle, creep) = hydrostatic_times(quick, elastic);
        let sfx = match model {
            LayerModel::Thesis => "",
            LayerModel::ThesisViscosity => "_artificial_viscosity",
            LayerModel::Elastic => "_elastic",
            LayerModel::Continuity => "_continuity",
            LayerModel::ContinuityLattice => "_continuity_lattice_gradient",
        };
        let continuity = matches!(
            model,
            LayerModel::Continuity | LayerModel::ContinuityLattice
        );
        let tweak = |p: &mut SphGranularParams| match model {
            LayerModel::Thesis => p.boundary_pressure = BoundaryPressure::Extrapolated,
            LayerModel::ThesisViscosity => p.artificial_viscosity = RESTING_ALPHA,
            LayerModel::Elastic => elastic_model(p),
            LayerModel::Continuity => continuity_model(p, false),
            LayerModel::ContinuityLattice => continuity_model(p, true),
        };
        match run_hydrostatic(10, settle, creep, tweak) {
            Ok(h) => {
                let w = h.settle_wall_s;
                let pct = |v: &[f64]| {
                    v.iter()
                        .zip(&h.layer_reference)
                        .map(|(p, r)| format!("{:+.2}", 100.0 * (p / r - 1.0)))
                        .collect::<Vec<_>>()
                        .join(" ")
                };
                tracing::info!(
                    "sph_hydrostatic{sfx}: layers from the top, raw p against ρgz (%): {}; smoothed: {}",
                    pct(&h.layer_raw_pressure),
                    pct(&h.layer_pressure)
                );
                // Decision (module docs): the continuity layers are read at the particles, the
                // Shepard-density ones through the smoothed interpolant.
                let (name, values) = if elastic {
                    ("sph_hydrostatic_vertical_stress", &h.layer_vertical_stress)
                } else if continuity {
                    ("sph_hydrostatic_pressure", &h.layer_raw_pressure)
                } else {
                    ("sph_hydrostatic_pressure", &h.layer_pressure)
                };
                let name = format!("{name}{sfx}");
                let worst = worst_below_first(values, &h.layer_reference);
                out.push(CheckLine::new(
                    &name,
                    worst,
                    0.0,
                    0.02,
                    ErrorKind::Absolute,
                    w,
                ));
                out.push(CheckLine::new(
                    &format!("sph_hydrostatic_min_height{sfx}"),
                    h.min_height,
                    0.0,
                    0.0,
                    ErrorKind::AtLeast,
                    w,
                ));
                out.push(CheckLine::new(
                    &format!("sph_hydrostatic_rest_ke_density{sfx}"),
                    h.ke_density,
                    1e-5,
                    0.0,
                    ErrorKind::AtMost,
                    w,
                ));
                if creep > 0.0 {
                    out.push(CheckLine::new(
                        &format!("sph_static_layer_creep_{creep}s{sfx}"),
                        h.creep,
                        0.1 * h.dx,
                        0.0,
                        ErrorKind::AtMost,
                        h.creep_wall_s,
                    ));
                }
            }
            Err(e) => {
                tracing::error!("hydrostatic run{sfx} failed: {e}");
                out.push(CheckLine::new(
                    &format!("sph_hydrostatic_min_height{sfx}"),
                    f64::NAN,
                    0.0,
                    0.0,
                    ErrorKind::AtLeast,
                    0.0,
                ));
            }
        }
    }
    out
}

/// Result of [`run_incline_creep`].
#[derive(Clone, Copy, Debug)]
pub struct Creep {
    /// Mean ‖D‖ over the layers with a full kernel support (1/s): the model's shear rate.
    pub strain_rate: f64,
    /// Least-squares slope of the layer-mean `v_x` against height over the same layers (1/s).
    pub velocity_slope: f64,
    /// The prediction `D_min tanθ/μ` (1/s).
    pub predicted: f64,
    pub wall_s: f64,
}

/// Sub-yield creep, the effect of the ‖D‖ → 0 regularisation on a pile that should be static
/// (issue 4): a layer of `8 × 8 × nz` particles (Δx = 1 cm, periodic in x and y, β off, rate
/// independent μ = tan 30°) on a plane inclined at `theta` below the friction angle, gravity
/// tilted from t = 0. A rigid-plastic pile would not move. Below `D_min` the regularised law is a
/// Newtonian fluid of viscosity `η = μp/D_min` (see [`crate::hurley2015_friction`]); with
/// `τ = ρ g sinθ (H − z)` and `p = ρ g cosθ (H − z)` its steady shear rate is uniform,
/// `γ̇ = D_min tanθ/μ` (below `D_min` for θ below the friction angle, so self-consistent).
///
/// Measured over the layers with a full kernel support (the 3rd from the floor to the 3rd from
/// the top): the mean ‖D‖, and the slope of the layer-mean velocity. The latter carries the
/// lattice's odd-even velocity mode in z (the layer velocities zigzag by ±30 % about the linear
/// profile and the zigzag oscillates in time; eq. 5.21, a central difference, does not see it,
/// so the friction law does not damp it), hence it is reported, not checked.
pub fn run_incline_creep(
    theta_deg: f64,
    d_min: f64,
    nz: usize,
    t_end: f64,
) -> Result<Creep, String> {
    let t0 = Instant::now();
    let dx = 0.01;
    let (nx, l, hz) = (8usize, 0.08, nz as f64 * dx);
    let mut p = SphGranularParams::new(dx, [l, l, 2.0 * hz], [l, l, hz]);
    p.periodic = [true, true, false];
    p.walls = Some(vec!["z_lo".into()]);
    p.mu_l = 30f64.to_radians().tan();
    p.dilation = false;
    p.strain_rate_floor = d_min;
    let th = theta_deg.to_radians();
    p.gravity = [9.81 * th.sin(), 0.0, -9.81 * th.cos()];
    let predicted = d_min * th.tan() / p.mu_l;
    let mut a = SphGranular::new(p).map_err(|e| e.to_string())?;
    a.run_to(Time::from_secs(t_end))
        .map_err(|e| e.to_string())?;
    let per = nx * nx;
    let (mut z, mut v, mut d) = (Vec::new(), Vec::new(), 0.0);
    for k in 2..nz - 2 {
        let ids = k * per..(k + 1) * per;
        let mean = |f: &dyn Fn(usize) -> f64| ids.clone().map(f).sum::<f64>() / per as f64;
        z.push(mean(&|i| a.positions()[i][2]));
        v.push(mean(&|i| a.velocities()[i][0]));
        d += mean(&|i| a.kinematics()[i].dnorm);
    }
    let fit = crate::diagnostics::fit_line(&z, &v).ok_or("no layers to fit")?;
    Ok(Creep {
        strain_rate: d / z.len() as f64,
        velocity_slope: fit.slope,
        predicted,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// Check lines of the sub-yield creep at θ = 15°, D_min = 1 and 2 s⁻¹ (t = 0.2 s, about six
/// viscous times `ρ H² D_min/(μ p)`). Measured: 0.4575 against 0.4641 s⁻¹ (−1.4 %) and 0.9167
/// against 0.9282 s⁻¹ (−1.2 %); 17 s and 8 s of wall time.
pub fn creep_checks() -> Vec<CheckLine> {
    let mut out = Vec::new();
    for d_min in [1.0, 2.0] {
        let name = format!("sph_sub_yield_creep_rate_dmin{d_min}");
        match run_incline_creep(15.0, d_min, 10, 0.2) {
            Ok(c) => {
                tracing::info!(
                    "{name}: mean |D| {:.4} 1/s, velocity slope {:.4} 1/s, predicted {:.4} 1/s",
                    c.strain_rate,
                    c.velocity_slope,
                    c.predicted
                );
                out.push(CheckLine::new(
                    &name,
                    c.strain_rate,
                    c.predicted,
                    0.05,
                    ErrorKind::Relative,
                    c.wall_s,
                ));
            }
            Err(e) => {
                tracing::error!("{name}: {e}");
                out.push(CheckLine::new(
                    &name,
                    f64::NAN,
                    0.0,
                    0.05,
                    ErrorKind::Relative,
                    0.0,
                ));
            }
        }
    }
    out
}

/// Result of [`run_tilted_layer`].
#[derive(Clone, Debug)]
pub struct TiltedLayer {
    /// `(t, KE density)` every 0.01 s after the tilt (s, J/m³).
    pub ke_density: Vec<(f64, f64)>,
    /// Mean down-slope (x) displacement of the interior particles over the last half of the
    /// window after the tilt (m).
    pub late_slip: f64,
    /// Mean down-slope displacement over the whole window after the tilt (m).
    pub slip: f64,
    pub dx: f64,
    pub wall_s: f64,
}

/// The tilted-layer stop test (check 2's rest criterion on the simplest pile): a layer of
/// `8 × 8 × 8` particles (Δx = 1 cm, periodic in x and y, floor only, β off, rate-independent
/// μ = tan φ with φ = 30°, basal friction the same) settles under vertical gravity for `settle`
/// s, then gravity tilts by `theta_deg` about y (the infinite slope). For θ < φ the
/// rigid-plastic solution is rest: the stress ratio τ/p = tan θ is below μ at every depth, so a
/// model with a yield stress must stop (kinetic energy density below the rest criterion
/// 1e-5 J/m³) and slip no further; above φ it must flow. `tweak` picks the model.
pub fn run_tilted_layer(
    theta_deg: f64,
    settle: f64,
    after: f64,
    tweak: impl Fn(&mut SphGranularParams),
) -> Result<TiltedLayer, String> {
    let t0 = Instant::now();
    let mut p = hydrostatic_params(8, 8);
    p.mu_l = 30f64.to_radians().tan();
    p.basal_friction = Some(p.mu_l);
    let th = theta_deg.to_radians();
    p.tilt = Some(crate::params::Tilt {
        time: settle,
        gravity: [9.81 * th.sin(), 0.0, -9.81 * th.cos()],
    });
    tweak(&mut p);
    let (dx, rho0) = (p.dx, p.rho0);
    let mut a = SphGranular::new(p).map_err(|e| e.to_string())?;
    a.run_to(Time::from_secs(settle))
        .map_err(|e| e.to_string())?;
    let n = a.n_interior();
    let volume = n as f64 * a.mass() / rho0;
    // Periodic in x: the slip accumulates each 0.01 s window's minimum-image displacement
    // (exact below 4 m/s, half the 8 cm period per window).
    let period = 8.0 * dx;
    let window_slip = |a: &SphGranular, prev: &mut Vec<[f64; 3]>| {
        let s: f64 = a.positions()[..n]
            .iter()
            .zip(prev.iter())
            .map(|(q, p)| {
                let d = q[0] - p[0];
                d - period * (d / period).round()
            })
            .sum();
        prev.copy_from_slice(&a.positions()[..n]);
        s / n as f64
    };
    let mut prev = a.positions()[..n].to_vec();
    let windows = (after / 0.01).round() as usize;
    let (mut ke, mut slip, mut late_slip) = (Vec::new(), 0.0, 0.0);
    for w in 1..=windows {
        let t = settle + 0.01 * w as f64;
        a.run_to(Time::from_secs(t)).map_err(|e| e.to_string())?;
        ke.push((t, a.kinetic_energy() / volume));
        let d = window_slip(&a, &mut prev);
        slip += d;
        if w > windows / 2 {
            late_slip += d;
        }
    }
    Ok(TiltedLayer {
        ke_density: ke,
        late_slip,
        slip,
        dx,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// Angle of repose (issue 4, check 2, small): a slab 30 cm wide (x), 8 cm periodic (y), filled
/// 20 cm high, drains through a 5 cm orifice at the right end of the floor; at rest the
/// surface between the left wall and the orifice is fitted over the middle 75 % (ch. 5.4.1).
/// Table 5.1 material (ρ0 = 1550, κ = 1e5, μ_b = μ_l, rate independent) at Δx = 1 cm.
pub fn repose_params(phi_deg: f64, dilation: bool) -> SphGranularParams {
    repose_slab(phi_deg, dilation, 0.01, [30, 8, 20], 5)
}

/// The quick slab of check 2: the same 30 × 20 cm slab at Δx = 2 cm, 12 cm (6 Δx, the least a
/// periodic axis takes) deep, with a 6 cm (3 Δx) orifice: 900 particles and twice the step.
pub fn quick_repose_params(phi_deg: f64, dilation: bool) -> SphGranularParams {
    repose_slab(phi_deg, dilation, 0.02, [15, 6, 10], 3)
}

/// A slab of `n` Δx (x, periodic y, z) with an orifice `orifice` Δx wide at the right end of
/// the floor.
fn repose_slab(
    phi_deg: f64,
    dilation: bool,
    dx: f64,
    n: [usize; 3],
    orifice: usize,
) -> SphGranularParams {
    let [w, d, h] = n.map(|k| k as f64 * dx);
    let mut p = SphGranularParams::new(dx, [w, d, 1.5 * h], [w, d, h]);
    p.periodic = [false, true, false];
    p.mu_l = phi_deg.to_radians().tan();
    p.basal_friction = Some(p.mu_l);
    p.dilation = dilation;
    p.orifice = Some(crate::params::Orifice {
        face: "z_lo".into(),
        lo: [w - orifice as f64 * dx, 0.0, 0.0],
        hi: [w, d, 0.0],
    });
    p
}

/// The outcome of [`run_repose`].
#[derive(Clone, Debug)]
pub struct Repose {
    /// Fitted surface angle (degrees).
    pub angle: f64,
    /// Kinetic energy density of the pile at the end (J/m³, see [`run_repose`]).
    pub ke_density: f64,
    /// Kinetic energy density of all interior particles at the end, the draining ones included
    /// (J/m³; reported).
    pub ke_density_all: f64,
    /// Simulated time at the end (s): the first 0.01 s window end after 0.2 s at which the
    /// rest criterion holds, or `t_max`.
    pub t_end: f64,
    /// Interior particles removed through the orifice by the end.
    pub drained: u64,
    /// `(t, pile KE density)` every 0.25 s (s, J/m³).
    pub ke_series: Vec<(f64, f64)>,
    pub wall_s: f64,
}

/// Runs a slab with an orifice in the floor in 0.01 s windows until the pile is at rest or
/// `t_max`; then fits the surface angle between the left wall (x = 0) and the orifice's left
/// edge.
///
/// ## Decision: what "at rest" means while the orifice still drains
///
/// Ch. 5.4.1 ends a run when the kinetic energy density falls below 1e-5 J/m³. With an
/// orifice the last grains keep trickling out of the opening long after the pile has stopped
/// (measured: 1.47 J/m³ at 4 s over all particles, each falling particle adds ~0.2 J/m³ in the
/// quick slab), so the criterion is applied to the *pile*: the interior particles left of the
/// orifice's left edge and above the floor plane, i.e. the material whose surface is fitted.
/// Particles above the opening or below the floor are draining, not part of the pile, and leave
/// the domain `boundary_layers + 1` spacings below it. The rest criterion holds when the pile's
/// kinetic energy density is below `rest_ke_density` at every 0.01 s window end over
/// [`crate::diagnostics::REST_HOLD`] = 0.1 s ([`crate::diagnostics::RestWindow`]), checked from
/// 0.2 s on.
pub fn run_repose(p: SphGranularParams, t_max: f64) -> Result<Repose, String> {
    let t0 = Instant::now();
    let (rest, rho0, floor, dx) = (p.rest_ke_density, p.rho0, p.box_lo[2], p.dx);
    let x_orifice = p.orifice.as_ref().map_or(p.box_hi[0], |o| o.lo[0]);
    let mut a = SphGranular::new(p).map_err(|e| e.to_string())?;
    let pile_ke = |a: &SphGranular| {
        let n = a.n_interior();
        crate::diagnostics::ke_density_where(
            &a.positions()[..n],
            &a.velocities()[..n],
            a.mass(),
            rho0,
            |x| x[0] < x_orifice && x[2] > floor,
        )
    };
    let windows = (t_max / 0.01).ceil() as usize;
    let mut t_end = t_max;
    let mut ke_series = Vec::new();
    let mut rest_window = crate::diagnostics::RestWindow::default();
    for w in 1..=windows {
        let t = t_max * w as f64 / windows as f64;
        a.run_to(Time::from_secs(t)).map_err(|e| e.to_string())?;
        if w % 25 == 0 {
            ke_series.push((t, pile_ke(&a)));
        }
        if t >= 0.2 && rest_window.at_rest(t, pile_ke(&a), rest) {
            t_end = t;
            break;
        }
    }
    let n = a.n_interior();
    let (angle, _) = crate::diagnostics::repose_angle(
        &a.positions()[..n],
        0,
        2,
        0.0,
        x_orifice,
        2.0 * dx,
        0.5 * dx,
    )
    .ok_or("no surface to fit")?;
    Ok(Repose {
        angle,
        ke_density: pile_ke(&a),
        ke_density_all: a.ke_density(),
        t_end,
        drained: a.removed(),
        ke_series,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// The model the rest checks (2, 6) run: the elastic sub-yield option with Monaghan artificial
/// viscosity α = [`RESTING_ALPHA`] (see [`crate::sub_yield`]; measured on the settled layer:
/// with α = 0 the lattice breaks up while settling, with α = 0.5 a mode grows within the 2 s
/// window, 0.81 Δx; with α = 1 the layer creeps 0.014 Δx).
pub fn elastic_model(p: &mut SphGranularParams) {
    p.sub_yield = crate::params::SubYield::Elastic;
    p.artificial_viscosity = RESTING_ALPHA;
}

/// The rest model on the continuity density: the [`elastic_model`] with `density: continuity`,
/// the extrapolated boundary and `kernel_gradient: lattice` ([`continuity_model`]) and the δ-SPH
/// density diffusion term of Antuono et al. (2010), δ = 0.1 (see [`crate::density`]).
pub fn diffusive_model(p: &mut SphGranularParams) {
    elastic_model(p);
    continuity_model(p, true);
    p.density_diffusion = 0.1;
    p.density_diffusion_form = crate::params::DiffusionForm::Antuono;
}

/// The model of the repose checks (check 2): the [`elastic_model`] on the continuity density
/// ([`continuity_model`] with `kernel_gradient: lattice`) with the friction pressure floor,
/// `surface_pressure: layer_weight` ([`crate::surface_pressure`]): the loose surface layer that
/// eq. (5.5) leaves at p = 0 carries the friction of its own weight, so the piles come to rest
/// (see [`repose_checks`] for what each model measured). Since session 19 the walls' basal
/// friction caps the stress at the wall by `basal_cap: interface`
/// ([`crate::sub_yield::BasalCap::Interface`]): with the norm cap of the wall pairs the
/// collapsed columns never came to rest (their bottom layer slid under μ_b); with it they do.
pub fn layer_weight_model(p: &mut SphGranularParams) {
    elastic_model(p);
    continuity_model(p, true);
    p.surface_pressure = crate::params::SurfacePressure::LayerWeight;
    p.basal_cap = crate::sub_yield::BasalCap::Interface;
    p.artificial_viscosity_sound = crate::params::ViscositySound::State;
}

/// The model of check 5 (stiffness and resolution, Fig. 5.7) since session 22: the
/// [`layer_weight_model`] with the artificial viscosity taken off the shear of flowing material
/// (`artificial_viscosity_switch: balsara_yielding`, [`crate::params::ViscositySwitch`]). The
/// plain Monaghan term is a shear viscosity of order α c h that halves with Δx, so each spacing
/// of the resolution study ran a less viscous material (see `collapse::resolution_checks`).
/// Checks 2 and 4 keep the [`layer_weight_model`]. Check 2's quick slab in this model (session
/// 23; `RAYON_NUM_THREADS=1 SPH_CONTINUITY=1 SPH_EXTRAP=1 SPH_GRADLAT=1 SPH_LAYERW=1
/// SPH_TRACTION=interface SPH_AV_SOUND=state SPH_AV_SWITCH=balsara_yielding SPH_QUICK=1 SPH_PHI=30
/// SPH_BETA=1|0 SPH_T=6 cargo test --release -p grainflow-sph --lib
/// validation::repose::explore_repose -- --exact --ignored --nocapture`, 61-67 s each): with β
/// 29.92° but **not at rest** at 6 s (pile KE density 1.5e-3 J/m³, an avalanche at 3.5 s),
/// without β 30.87° (above φ) and not at rest (5.4e-4 J/m³), where the layer_weight_model's
/// piles rest (29.41° / 29.75°, 7.0e-6 / 6.4e-6 J/m³): the pile's slowly avalanching surface
/// flows at `‖D‖ ≥ D_min` and loses the damping that brought it to rest.
pub fn switched_layer_weight_model(p: &mut SphGranularParams) {
    layer_weight_model(p);
    p.artificial_viscosity_switch = crate::params::ViscositySwitch::BalsaraYielding;
}

/// The longest a repose run goes before it is judged (s); it ends earlier at rest.
pub const REPOSE_T_MAX: f64 = 6.0;

/// The free-surface options of the diagnostic (`explore_*`) tests, from the environment:
/// `SPH_EXTRAP` (`boundary_pressure: extrapolated`), `SPH_CONTINUITY` (`density: continuity`),
/// `SPH_GRADLAT` (`kernel_gradient: lattice`), `SPH_DIFF` (δ), `SPH_ANTUONO`, `SPH_TRACTION`
/// (`basal_cap: traction`; `SPH_TRACTION=interface|norm`: `basal_cap: interface|norm`),
/// `SPH_LAYERW=1|0` (`surface_pressure: layer_weight | thesis`), `SPH_AV_SOUND=state|jammed`
/// (`artificial_viscosity_sound`), `SPH_FLOOR_LEN=ℓ` (`surface_pressure_length`, m).
#[cfg(test)]
pub(crate) fn env_free_surface_options(p: &mut SphGranularParams) {
    if std::env::var("SPH_EXTRAP").is_ok() {
        p.boundary_pressure = BoundaryPressure::Extrapolated;
    }
    if let Ok(v) = std::env::var("SPH_TRACTION") {
        p.basal_cap = match v.as_str() {
            "interface" => crate::sub_yield::BasalCap::Interface,
            "norm" => crate::sub_yield::BasalCap::Norm,
            _ => crate::sub_yield::BasalCap::Traction,
        };
    }
    if std::env::var("SPH_CONTINUITY").is_ok() {
        p.density = crate::params::DensityModel::Continuity;
    }
    if let Ok(v) = std::env::var("SPH_AV_SOUND") {
        p.artificial_viscosity_sound = if v == "jammed" {
            crate::params::ViscositySound::Jammed
        } else {
            crate::params::ViscositySound::State
        };
    }

    match std::env::var("SPH_AV_SWITCH").as_deref() {
        Ok("balsara") => p.artificial_viscosity_switch = crate::params::ViscositySwitch::Balsara,
        Ok("balsara_yielding") => {
            p.artificial_viscosity_switch = crate::params::ViscositySwitch::BalsaraYielding
        }
        Ok("none") => p.artificial_viscosity_switch = crate::params::ViscositySwitch::None,
        _ => {}
    }
    if let Ok(l) = std::env::var("SPH_FLOOR_LEN") {
        p.surface_pressure_length = Some(l.parse().expect("SPH_FLOOR_LEN: ℓ in m"));
    }
    if std::env::var("SPH_GRADLAT").is_ok() {
        p.kernel_gradient = crate::params::KernelGradient::Lattice;
    }
    if std::env::var("SPH_GRADCORR").is_ok() {
        p.kernel_gradient = crate::params::KernelGradient::Corrected;
    }
    if let Ok(d) = std::env::var("SPH_DIFF") {
        p.density_diffusion = d.parse().expect("SPH_DIFF: δ");
    }
    if std::env::var("SPH_ANTUONO").is_ok() {
        p.density_diffusion_form = crate::params::DiffusionForm::Antuono;
    }
    if let Ok(v) = std::env::var("SPH_LAYERW") {
        p.surface_pressure = if v == "0" {
            crate::params::SurfacePressure::Thesis
        } else {
            crate::params::SurfacePressure::LayerWeight
        };
    }
}

/// α of the artificial viscosity of [`elastic_model`].
pub const RESTING_ALPHA: f64 = 1.0;

/// Measured (`SPH_PHI=30 SPH_BETA=1|0 [SPH_QUICK=1] cargo test --release -p grainflow-sph --lib
/// validation::repose::explore_repose -- --exact --ignored --nocapture`, elastic model, under
/// load), angle and the pile's KE density (see [`run_repose`]) at 4 s:
///
/// | slab | φ = 30°, β | φ = 30°, no β |
/// |---|---|---|
/// | 30 × 20 cm, Δx = 1 cm (before the pile criterion) | 29.46°, all 1.47 J/m³, 1228 s | 28.88°, all 2.3e-3 J/m³, 1239 s |
/// | 20 × 12 cm, Δx = 1 cm | 28.06°, pile 1.23e-2 J/m³ (all 1.39e-2), 327 s | — |
/// | quick: 30 × 20 cm, Δx = 2 cm | 25.44°, pile 1.76e-2 J/m³, 64 s | 26.20°, pile 1.57e-2 J/m³, 65 s |
/// | quick, `boundary_pressure: extrapolated` (`SPH_EXTRAP=1`) | 25.92°, pile 0.29 J/m³, 77 s | — |
///
/// The sweep on the 30 × 20 cm slab (Δx = 1 cm, at 4 s, none at rest by the pile criterion;
/// two to four runs in parallel, heavily loaded, 945-1212 s each), angle (pile KE density):
///
/// | φ | with β (\|θ − φ\| ≤ 2°) | without β (φ − 5° ≤ θ ≤ φ) |
/// |---|---|---|
/// | 20° | 20.62° (0.20 J/m³) pass | 18.98° (0.28 J/m³) pass |
/// | 25° | 25.20° (2.7e-2 J/m³) pass | 23.37° (0.11 J/m³) pass |
/// | 30° | 29.46° (old criterion, all 1.47 J/m³) pass | 28.88° (all 2.3e-3 J/m³) pass |
/// | 35° | **31.23°** (0.47 J/m³) fail by 1.8° | 31.63° (2.1e-2 J/m³) pass |
///
/// None reaches the rest criterion, and not because of the draining grains: in the 20 × 12 cm
/// slab 72 % of the pile's kinetic energy at 2 s (80-90 % at 0.5-1.5 s; 99.5 % in the 2 cm slab at
/// 1 s) is carried by particles with p = 0, the free-surface layer, whose Shepard density is
/// below ρ0: eq. (5.4)'s yield stress μp + c is zero there, so that layer slides down the lower
/// slope into the orifice at 0.1-0.2 m/s (`explore_repose_motion`). It is the same layer that
/// breaks check 1. The coarse quick slab's angle is 4° low with β (resolution: its surface layer
/// is 2 cm thick).
///
/// With `density: continuity` (Monaghan 1994, which keeps a surface particle at its compressed
/// density, see [`crate::density`]) the piles still do not rest. Measured (`SPH_CONTINUITY=1
/// SPH_EXTRAP=1 SPH_GRADLAT=1 … explore_repose`, elastic model, loaded), angle (pile KE density):
///
/// | slab | φ = 30°, β | φ = 30°, no β |
/// |---|---|---|
/// | 30 × 20 cm, Δx = 1 cm, 4 s | 29.23° (0.114 J/m³; still draining, all 1.67 J/m³), 449 s | 28.73° (0.100 J/m³), 222 s |
/// | the same, φ = 35° | **35.52°** (8.8e-4 J/m³; drained 2696, none draining), 458 s (Shepard: 31.23°, 0.47 J/m³) | 33.31° (9.4e-4 J/m³), 199 s |
/// | the same, φ = 25° | 25.29° (9.3e-2 J/m³; still draining), 217 s | — |
/// | the same, φ = 20° | 19.52° (0.23 J/m³; still draining), 226 s | — |
/// | quick, 4 s | 25.79° (3.6e-5 J/m³), 46 s | 24.72° (1.9e-3 J/m³), 55 s |
/// | quick, 8 s | 25.27° (1.5e-3 J/m³), 120 s | — |
/// | quick, continuity + extrapolated only (thesis gradient), 4 s | 25.60° (3.7e-5 J/m³), 68 s | — |
/// | quick, continuity only (thesis boundary and gradient), 4 s | 27.04° (4.3e-2 J/m³), 37 s | — |
///
/// In the quick pile at 0.5-4 s, 63-94 % of the pile's kinetic energy is still in p = 0
/// particles (`SPH_CONTINUITY=1 … explore_repose_motion`): a surface particle that dilated while
/// flowing keeps its density below ρ0 under the continuity equation (the jamming law of eq. 5.5
/// carries no tension, so it has p = 0 and no yield stress until it is recompressed by its
/// dilation), and it keeps sliding along the surface. So the zero-pressure layer is not only the
/// summation density's deficit; it is also the model's loose (unjammed) state. The repose checks
/// keep the Shepard density.
///
/// With the density diffusion term on the continuity density (`density_diffusion: 0.1`, see
/// [`crate::density`]; `SPH_DIFF=0.1 [SPH_ANTUONO=1] SPH_CONTINUITY=1 SPH_EXTRAP=1 SPH_GRADLAT=1
/// … explore_repose`, loaded), quick slab, φ = 30°:
///
/// | form | with β | without β |
/// |---|---|---|
/// | `fourtakas` | 26.68° (pile 0.23 J/m³ at 4 s, draining: the pile liquefies), 51 s | — |
/// | `antuono` | 26.47° at 8 s, not at rest (1.0e-3 J/m³), 120 s | — |
/// | `antuono`, the 1 cm slab, 6 s | 28.20° (pass), not at rest (0.088 J/m³, draining in avalanches: 0.030 at 3.5 s, 0.78 at 3.75 s), 593 s | — |
/// | `antuono`, renormalisation threshold det M ≥ 1e-2 (before the change to 0.1) | 28.56° at 4 s (0.11 J/m³); at rest at 5.21 s (9.7e-6 J/m³) at 26.58°, 52 s | 25.19° at 8 s, not at rest (6e-4 J/m³; avalanches at 3–4 s and 5–5.75 s), 128 s |
///
/// With the friction pressure floor (`surface_pressure: layer_weight`, see
/// [`crate::surface_pressure`]; `SPH_LAYERW=1 … explore_repose`, elastic model, rest over 0.1 s
/// ([`crate::diagnostics::RestWindow`]), 2026-12-21, loaded), φ = 30°, angle (pile KE density,
/// end time):
///
/// | slab, model | with β | without β |
/// |---|---|---|
/// | quick, Shepard density (`SPH_LAYERW=1 SPH_QUICK=1 SPH_T=4`) | 25.43° (3.5e-3 J/m³ at 4 s, not at rest; avalanches: 0.22 at 3.5 s; 80 % of the KE in p = 0 particles, the fastest at the orifice lip), 74 s | 29.37° (6.5e-6 J/m³ at 4 s, decaying: 9.0e-5 at 3.5 s, 2.5e-5 at 3.75 s), 60 s |
/// | quick, [`layer_weight_model`] (`SPH_CONTINUITY=1 SPH_EXTRAP=1 SPH_GRADLAT=1 SPH_LAYERW=1 SPH_QUICK=1 SPH_T=6`) | 27.39° (fails by 0.61°), **at rest** at 2.98 s (4.9e-6 J/m³), 46 s | 24.45° (below φ − 5° by 0.55°), **at rest** at 5.96 s (8.7e-6 J/m³), 57 s |
/// | quick, [`layer_weight_model`] with `basal_cap: interface` (session 19, `SPH_TRACTION=interface` added) | **29.28°** (pass), not at rest: 8.6e-5 J/m³ at 6 s (plateau 7–10e-5 from 4 s; 72 dilated p = 0 surface particles hold 62–72 % of it), 47 s | **29.00°** (pass), **at rest** at 4.45 s (7.8e-6 J/m³), 33 s |
/// | quick, [`layer_weight_model`] with `artificial_viscosity_sound: state` (session 20, the model's; test `quick_repose_angle_at_rest_matches_phi`) | **29.41°** (pass), **at rest** (7.0e-6 J/m³), 37 s | **29.75°** (pass), **at rest** (6.4e-6 J/m³), 26 s |
/// | 30 × 21 cm at 1.5 cm (20 × 6 × 14 Δx, 6 cm orifice), [`layer_weight_model`] (`SPH_SLAB=0.015,20,6,14,4 SPH_T=6`, session 13: would a finer quick slab pass?) | 26.86° (fails by 1.14°), **not at rest** at 6 s (8.5e-4 J/m³; avalanches at 2.75–4 s, 2.9 J/m³ at 4 s), 201 s | 25.43° (passes), not at rest (1.3e-3 J/m³; avalanches at 3.25–4 s), 198 s: no, so the quick slab stays at 2 cm |
/// | 30 × 20 cm at 1 cm, [`layer_weight_model`] (`SPH_T=6`, no `SPH_QUICK`) | **29.90°** (pass), not at rest: drained (2976, nothing draining), pile KE 1.2e-4 J/m³ at 3.5 s rising to 2.1e-3 at 5.25 s and 1.5e-3 at 6 s (without the floor 0.114 J/m³ at 4 s, still draining), 806 s | **27.55°** (pass; 28.73° without the floor), not at rest: an avalanche at 4.5–5 s (6.9e-2 J/m³), 2.1e-4 J/m³ at 6 s, 781 s |
///
/// Check lines of the angle of repose (check 2) at the friction angles `phis`, with β
/// (`|θ − φ| ≤ 2°`) and without (`φ − 5° ≤ θ ≤ φ`), each run to rest (at most
/// [`REPOSE_T_MAX`]), with the [`layer_weight_model`]; plus the pile's kinetic energy density at
/// the end (see [`run_repose`]) against the rest criterion. `quick`: the 2 cm slab of
/// [`quick_repose_params`].
pub fn repose_checks(phis: &[f64], with_beta: &[bool], quick: bool) -> Vec<CheckLine> {
    let mut out = Vec::new();
    for &phi in phis {
        for &beta in with_beta {
            let tag = format!(
                "phi{phi}_{}{}",
                if beta { "beta" } else { "nobeta" },
                if quick { "_quick" } else { "" }
            );
            let mut p = if quick {
                quick_repose_params(phi, beta)
            } else {
                repose_params(phi, beta)
            };
            layer_weight_model(&mut p);
            match run_repose(p, REPOSE_T_MAX) {
                Ok(r) => {
                    tracing::info!(
                        "sph_repose {tag}: θ = {:.2}° at t = {:.2} s, pile KE density {:.2e} (all {:.2e}), {} drained, {:.0} s",
                        r.angle,
                        r.t_end,
                        r.ke_density,
                        r.ke_density_all,
                        r.drained,
                        r.wall_s
                    );
                    if beta {
                        out.push(CheckLine::new(
                            &format!("sph_repose_angle_{tag}"),
                            r.angle,
                            phi,
                            2.0,
                            ErrorKind::Absolute,
                            r.wall_s,
                        ));
                    } else {
                        out.push(CheckLine::new(
                            &format!("sph_repose_angle_{tag}_at_most_phi"),
                            r.angle,
                            phi,
                            0.0,
                            ErrorKind::AtMost,
                            r.wall_s,
                        ));
                        out.push(CheckLine::new(
                            &format!("sph_repose_angle_{tag}_at_least_phi_minus_5"),
                            r.angle,
                            phi - 5.0,
                            0.0,
                            ErrorKind::AtLeast,
                            r.wall_s,
                        ));
                    }
                    out.push(CheckLine::new(
                        &format!("sph_repose_rest_ke_density_{tag}"),
                        r.ke_density,
                        1e-5,
                        0.0,
                        ErrorKind::AtMost,
                        r.wall_s,
                    ));
                }
                Err(e) => {
                    tracing::error!("repose run {tag} failed: {e}");
                    out.push(CheckLine::new(
                        &format!("sph_repose_angle_{tag}"),
                        f64::NAN,
                        phi,
                        2.0,
                        ErrorKind::Absolute,
                        0.0,
                    ));
                }
            }
        }
    }
    out
}

/// All validation checks; `quick` fits the test budget (hydrostatics, the sub-yield creep and
/// the angle of repose at φ = 30° on the 2 cm slab, with and without β: 46 s and 57 s under
/// load); the full suite adds the 2 s creep checks, the inclined plane (check 3, twelve runs of
/// 6-8 min each on one core here, see [`crate::inclined_plane::checks`]), the stiffness, resolution and scaling collapses (checks 5 and 4)
/// and the angle of repose at φ = 20, 25, 30, 35° with and without β (about 13-20 min each here).
pub fn validation(quick: bool) -> Vec<CheckLine> {
    let mut out = hydrostatic_checks(quick);
    out.extend(creep_checks());
    if quick {
        out.extend(repose_checks(&[30.0], &[true, false], true));
    } else {
        out.extend(crate::inclined_plane::checks());
        // Check 5 at 8 s, in the layer-weight model, on the Table 5.5 column: no run has
        // reached the rest criterion in 6 s (see `stiffness` below).
        out.extend(crate::collapse::stiffness_checks(8.0));
        out.extend(crate::collapse::resolution_checks(
            &crate::collapse::RESOLUTION_SPACINGS,
            crate::collapse::RESOLUTION_T_MAX,
        ));
        out.extend(crate::collapse::scaling_checks(
            crate::collapse::SCALING_T_MAX,
        ));
        out.extend(repose_checks(
            &[20.0, 25.0, 30.0, 35.0],
            &[true, false],
            false,
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::OnceLock;

    fn quick() -> &'static [CheckLine] {
        static LINES: OnceLock<Vec<CheckLine>> = OnceLock::new();
        LINES.get_or_init(|| {
            let l = hydrostatic_checks(true);
            for c in &l {
                eprintln!("{c}");
            }
            l
        })
    }

    fn line(name: &str) -> &'static CheckLine {
        quick()
            .iter()
            .find(|c| c.name == name)
            .unwrap_or_else(|| panic!("no check {name}"))
    }

    #[test]
    #[ignore = "fails (the free-surface layer carries no pressure and the kernel gradient's lattice moment is 0.981, see the module docs): thesis model on the extrapolated boundary (Adami 2012), worst smoothed layer −9.9 % (second layer), +5.7 % (third), layers 4-10 within 3.1 % (bottom −1.0 %, was −22.5 % on the thesis's boundary); measured 9.937e-2 (52 s under load). With density: continuity it passes (continuity_density_hydrostatic_pressure_matches_rho_g_z, 0.81 %)"]
    fn hydrostatic_pressure_matches_rho_g_z() {
        let c = line("sph_hydrostatic_pressure");
        assert!(c.pass, "{c}");
    }

    #[test]
    #[ignore = "fails (the same odd-even layer mode, see the module docs): with the elastic sub-yield model and α = 1 the settled layer's smoothed vertical stress deviates from ρgz by up to 15.9 % (measured 1.587e-1)"]
    fn elastic_vertical_stress_matches_rho_g_z() {
        let c = line("sph_hydrostatic_vertical_stress_elastic");
        assert!(c.pass, "{c}");
    }

    #[test]
    fn continuity_density_hydrostatic_pressure_matches_rho_g_z() {
        // Check 1 with `density: continuity`, the extrapolated boundary and the lattice-normalised
        // kernel gradient: every layer below the first within 2 % of ρ g z (measured: see the
        // module docs).
        let c = line("sph_hydrostatic_pressure_continuity_lattice_gradient");
        assert!(c.pass, "{c}");
    }

    #[test]
    fn no_interior_particle_crosses_the_boundary() {
        for name in [
            "sph_hydrostatic_min_height",
            "sph_hydrostatic_min_height_elastic",
            "sph_hydrostatic_min_height_continuity_lattice_gradient",
        ] {
            let c = line(name);
            assert!(c.pass, "{c}");
        }
    }

    #[test]
    fn settled_layer_reaches_the_rest_criterion() {
        for name in [
            "sph_hydrostatic_rest_ke_density",
            "sph_hydrostatic_rest_ke_density_elastic",
            "sph_hydrostatic_rest_ke_density_continuity_lattice_gradient",
        ] {
            let c = line(name);
            assert!(c.pass, "{c}");
        }
    }

    #[test]
    fn elastic_settled_layer_does_not_creep() {
        // Check 6, quick: 0.5 s after settling (the full 2 s in `validate sph`).
        let c = line("sph_static_layer_creep_0.5s_elastic");
        assert!(c.pass, "{c}");
    }

    /// The full hydrostatic suite (three models, 2 s windows), run once.
    fn full() -> &'static [CheckLine] {
        static LINES: OnceLock<Vec<CheckLine>> = OnceLock::new();
        LINES.get_or_init(|| {
            let l = hydrostatic_checks(false);
            for c in &l {
                eprintln!("{c}");
            }
            l
        })
    }

    fn full_line(name: &str) -> &'static CheckLine {
        full()
            .iter()
            .find(|c| c.name == name)
            .unwrap_or_else(|| panic!("no check {name}"))
    }

    #[test]
    #[ignore = "fails and is slow (the full hydrostatic suite, ~20 min here under load): the settled cubic lattice is unstable, a mode in the 2nd layer under the stress-free surface layer grows from round-off at 58 1/s whatever D_min (1 or 5 1/s), the layer moves from ~0.45 s; measured max displacement over 2 s after settling 1.451e-2 m = 1.45 Δx (reference 0.1 Δx)"]
    fn settled_layer_does_not_creep_for_2_s() {
        let c = full_line("sph_static_layer_creep_2s");
        assert!(c.pass, "{c}");
    }

    #[test]
    #[ignore = "slow (the full hydrostatic suite, ~20 min here under load, this model's 2 s window 15 min): the thesis's model with artificial viscosity α = 1; measured 4.604e-5 m = 0.0046 Δx (reference 0.1 Δx)"]
    fn thesis_layer_with_artificial_viscosity_does_not_creep_for_2_s() {
        let c = full_line("sph_static_layer_creep_2s_artificial_viscosity");
        assert!(c.pass, "{c}");
    }

    #[test]
    #[ignore = "fails and is slow (284 s here under load): the thesis's model with density: continuity, the extrapolated boundary and kernel_gradient: lattice settles (KE density 1.2e-17 J/m³ at 0.3 s) but then creeps 1.11e-2 m = 1.11 Δx over 2 s (reference 0.1 Δx; Shepard density 1.45 Δx): the lattice mode grows although the free-surface layer now carries its weight, so that layer is not its (only) cause"]
    fn continuity_layer_does_not_creep_for_2_s() {
        // Check 6 for the thesis's model with `density: continuity` (no artificial viscosity): the
        // same line the full suite computes, run alone.
        diffusion_layer_creep(None);
    }

    #[test]
    #[ignore = "fails and is slow (276 s here under load): density: continuity with the density diffusion term (δ = 0.1, form fourtakas, measured with the m_b/ρ_b volumes before the change to m_b/ρ0, which cannot matter at ρ ≈ ρ0), extrapolated boundary, kernel_gradient: lattice, no artificial viscosity: settles (KE density 1.45e-7 J/m³ at 0.3 s) then creeps 1.224e-2 m = 1.22 Δx over 2 s (reference 0.1 Δx; 1.11 Δx without the term): the lattice mode is not a density mode"]
    fn continuity_diffusion_layer_does_not_creep_for_2_s() {
        diffusion_layer_creep(Some(crate::params::DiffusionForm::Fourtakas));
    }

    #[test]
    #[ignore = "fails and is slow (578 s here, heavily loaded): as the fourtakas line with density_diffusion_form: antuono (δ = 0.1): settles (KE density 2.35e-8 J/m³ at 0.3 s) then creeps 1.171e-2 m = 1.17 Δx over 2 s (reference 0.1 Δx; 1.11 Δx without the term)"]
    fn continuity_antuono_diffusion_layer_does_not_creep_for_2_s() {
        diffusion_layer_creep(Some(crate::params::DiffusionForm::Antuono));
    }

    /// Check 6 for the thesis's model with `density: continuity`, no artificial viscosity, and
    /// the density diffusion term (δ = 0.1, see `crate::density::diffusion_rate`) of `form`
    /// (`None`: without it).
    fn diffusion_layer_creep(form: Option<crate::params::DiffusionForm>) {
        let h = run_hydrostatic(10, 0.3, 2.0, |p| {
            continuity_model(p, true);
            if let Some(form) = form {
                p.density_diffusion = 0.1;
                p.density_diffusion_form = form;
            }
        })
        .unwrap();
        eprintln!(
            "creep {:.3e} m = {:.4} dx, KE density at settling {:.2e}, {:.0} + {:.0} s",
            h.creep,
            h.creep / h.dx,
            h.ke_density,
            h.settle_wall_s,
            h.creep_wall_s
        );
        assert!(h.creep <= 0.1 * h.dx, "creep {:.3e} m", h.creep);
    }

    #[test]
    #[ignore = "slow (the full hydrostatic suite, ~20 min here under load, this model 2.5 min): the elastic model over the full 2 s; measured 1.375e-4 m = 0.014 Δx (reference 0.1 Δx)"]
    fn elastic_layer_does_not_creep_for_2_s() {
        let c = full_line("sph_static_layer_creep_2s_elastic");
        assert!(c.pass, "{c}");
    }
}

#[cfg(test)]
mod diffusion_breach {
    use crate::SphGranular;
    use grainflow_runtime::Time;

    /// Runs the quick repose slab (φ = 30°, β, elastic model, free-surface options from the
    /// environment) in 0.01 s windows until it fails and prints the particles with the largest
    /// acceleration and density every 0.5 s and after the failing step.
    #[test]
    #[ignore = "diagnostic: SPH_DIFF, SPH_ANTUONO, SPH_T"]
    fn explore_diffusion_breach() {
        let mut p = super::quick_repose_params(30.0, true);
        super::elastic_model(&mut p);
        crate::validation::env_free_surface_options(&mut p);
        let rho0 = p.rho0;
        let mut a = SphGranular::new(p).unwrap();
        let t_end: f64 = crate::env_or("SPH_T", 4.0);
        let show = |a: &SphGranular, tag: &str| {
            let n = a.n_interior();
            let am = |i: usize| {
                a.accelerations()[i]
                    .iter()
                    .map(|c| c * c)
                    .sum::<f64>()
                    .sqrt()
            };
            let i = (0..n).max_by(|&i, &j| am(i).total_cmp(&am(j))).unwrap();
            let j = (0..n)
                .max_by(|&i, &j| a.densities()[i].total_cmp(&a.densities()[j]))
                .unwrap();
            for (what, k) in [("max |a|", i), ("max rho", j)] {
                eprintln!(
                    "{tag} {what}: id {} x {:?} |a| {:.3e} rho/rho0 {:.5} p {:.1} v {:?}",
                    a.ids()[k],
                    a.positions()[k],
                    am(k),
                    a.densities()[k] / rho0,
                    a.pressures()[k],
                    a.velocities()[k]
                );
            }
        };
        for w in 1..=(t_end / 0.01).round() as usize {
            if let Err(e) = a.run_to(Time::from_secs(0.01 * w as f64)) {
                eprintln!("t {:.2}: {e}", 0.01 * w as f64);
                show(&a, "after");
                return;
            }
            if w % 50 == 0 {
                show(&a, &format!("t {:.2}", 0.01 * w as f64));
            }
        }
        eprintln!("no breach up to {t_end} s");
    }
}

#[cfg(test)]
mod tilted_layer {
    /// The rest model on the continuity density with the δ-SPH term ([`super::diffusive_model`])
    /// on the tilted layer: at θ = 20° (below φ = 30°) the layer stops, its
    /// mean slip over the last 0.5 s of 1 s below 0.01 Δx (rigid-plastic: zero; the elastic
    /// layer's shear is ρ g sinθ H/G ≈ 0.6 %, 0.05 Δx at the top, taken up in the first 0.1 s);
    /// at θ = 40° it flows, every depth accelerating at `g (sinθ − μ cosθ)` = 1.97 m/s² when
    /// the basal and internal friction are the same (τ/p = tanθ above μ at every depth), so the
    /// mean slip over 1 s is `½ a t²` = 0.983 m, checked within 5 %. Measured (loaded): 20°
    /// −0.0041 Δx over the last 0.5 s; 40° 0.960 m (−2.3 %), 31 + 42 s. Without the diffusion
    /// term the layer also stops at 20° (−0.0043 Δx) but slides 0.858 m at 40° (−12.8 %: the
    /// continuity densities of a shearing lattice grow a noise whose pressure peaks add friction;
    /// the term smooths it).
    #[test]
    fn tilted_layer_stops_below_phi_and_slides_above() {
        let model = super::diffusive_model;
        let r = super::run_tilted_layer(20.0, 1.0, 1.0, model).unwrap();
        let late = r.late_slip / r.dx;
        eprintln!(
            "20°: slip {:.4} dx, last 0.5 s {late:.5} dx, KE density at the end {:.2e} J/m³, {:.0} s",
            r.slip / r.dx,
            r.ke_density.last().unwrap().1,
            r.wall_s
        );
        assert!(late.abs() < 0.01, "20°: slip over the last 0.5 s {late} dx");
        let r = super::run_tilted_layer(40.0, 1.0, 1.0, model).unwrap();
        let th = 40f64.to_radians();
        let analytic = 0.5 * 9.81 * (th.sin() - 30f64.to_radians().tan() * th.cos());
        eprintln!(
            "40°: slip {:.4} m against ½ a t² = {analytic:.4} m, {:.0} s",
            r.slip, r.wall_s
        );
        assert!(
            (r.slip / analytic - 1.0).abs() < 0.05,
            "40°: slip {} m against {analytic} m",
            r.slip
        );
    }

    /// The basal friction alone (session 18): the same layer with μ_b = 0.335 (Table 5.5's grit
    /// basal value, 18.5°) under μ = tan 30°, in the layer_weight_model, tilted to 15°: the
    /// traction on the floor is tan 15° = 0.268 of the normal stress, inside the basal Coulomb
    /// cone, so the layer must stop (rigid-plastic: no slip). With `basal_cap: traction` it does
    /// (measured: slip 0.045 Δx over 1 s, −0.0007 Δx over the last 0.5 s, 31 s); with the norm
    /// cap it creeps at 0.54 Δx per second (0.24 Δx over the last 0.5 s; KE density 3–5e-2
    /// J/m³): the settled layer's deviator (‖τ‖ ≈ 0.5 p from σ_xx ≈ K0 σ_zz) is cut to μ_b p for
    /// the floor's pairs only. At 25° (above μ_b) both slide, 0.24 m (traction) and 0.28 m
    /// (norm) over 1 s against a rigid block's ½ g (sinθ − μ_b cosθ) t² = 0.584 m; with the
    /// artificial viscosity off (`SPH_AV=0`, traction) 0.654 m (+12 %): the sliding base's
    /// extra resistance is the wall pairs' artificial viscosity (not checked).
    ///
    /// Session 19, `basal_cap: interface` (the model's since then; `SPH_TRACTION=interface`):
    /// slip 0.044 Δx over 1 s, −0.0010 Δx over the last 0.5 s (28 s); at 25° 0.325 m.
    #[test]
    fn tilted_layer_stops_inside_the_basal_friction_cone() {
        let model = |p: &mut crate::params::SphGranularParams| {
            super::layer_weight_model(p);
            p.basal_friction = Some(0.335);
        };
        let r = super::run_tilted_layer(15.0, 1.0, 1.0, model).unwrap();
        let late = r.late_slip / r.dx;
        eprintln!(
            "15°, μ_b 0.335: slip {:.4} dx, last 0.5 s {late:.5} dx, {:.0} s",
            r.slip / r.dx,
            r.wall_s
        );
        assert!(late.abs() < 0.01, "15°: slip over the last 0.5 s {late} dx");
    }

    /// The tilted-layer stop test ([`super::run_tilted_layer`]) from the environment:
    /// `SPH_TH` (θ, degrees), `SPH_SETTLE`, `SPH_T` (after the tilt), `SPH_ELASTIC=1` (the
    /// elastic sub-yield model with α = 1), `SPH_AV`, `SPH_MUB` (μ_b, the basal friction; the
    /// bulk μ = tan 30° by default), and the free-surface options
    /// ([`crate::validation::env_free_surface_options`], `SPH_DIFF` for δ).
    #[test]
    #[ignore = "diagnostic: SPH_TH, SPH_SETTLE, SPH_T, SPH_ELASTIC, SPH_AV, SPH_MUB, SPH_CONTINUITY, SPH_EXTRAP, SPH_GRADLAT, SPH_DIFF"]
    fn explore_tilted_layer() {
        let th: f64 = crate::env_or("SPH_TH", 20.0);
        let settle: f64 = crate::env_or("SPH_SETTLE", 1.0);
        let after: f64 = crate::env_or("SPH_T", 1.0);
        let r = super::run_tilted_layer(th, settle, after, |p| {
            if std::env::var("SPH_ELASTIC").is_ok() {
                super::elastic_model(p);
            }
            if let Ok(a) = std::env::var("SPH_AV") {
                p.artificial_viscosity = a.parse().unwrap();
            }
            if let Ok(m) = std::env::var("SPH_MUB") {
                p.basal_friction = Some(m.parse().expect("SPH_MUB: μ_b"));
            }
            crate::validation::env_free_surface_options(p);
        })
        .unwrap();
        for (t, k) in r.ke_density.iter().step_by(10) {
            eprintln!("t {t:.2} KE density {k:.3e}");
        }
        eprintln!(
            "slip {:.3e} m = {:.3} dx, last half {:.3e} m = {:.4} dx, {:.1} s",
            r.slip,
            r.slip / r.dx,
            r.late_slip,
            r.late_slip / r.dx,
            r.wall_s
        );
    }
}

#[cfg(test)]
mod creep {
    #[test]
    fn sub_yield_creep_matches_the_regularised_rate() {
        // The regularisation's effect on a pile that should be static: a layer on a 15° plane
        // (friction angle 30°) creeps at γ̇ = D_min tanθ/μ, proportional to D_min. Tolerance 5 %:
        // the lattice quadrature of eq. (5.21) (M_xx = 0.981, see the granular tests) and the
        // layer pressures' deviation from ρ g cosθ (H − z) (odd-even mode, see the module docs).
        for c in super::creep_checks() {
            eprintln!("{c}");
            assert!(c.pass, "{c}");
        }
    }
}

#[cfg(test)]
mod repose {
    /// Check 2 quick at φ = 30° with and without β, in the [`super::layer_weight_model`]
    /// (session 20, `artificial_viscosity_sound: state`): with β 29.41°, at rest (7.0e-6 J/m³),
    /// 37 s; without β 29.75°, at rest (6.4e-6 J/m³), 26 s (one thread, beside two other jobs).
    /// Session 19, with the jammed sound speed in the viscosity: with β 29.28° but not at rest
    /// (8.6e-5 J/m³ at 6 s: 72 dilated p = 0 surface particles sinking at 2 mm/s against the
    /// viscosity of a jammed material); without β 29.00° at rest. Sessions 7–18, the norm cap:
    /// 27.39° and 24.45°, both about 0.6° outside the tolerances.
    #[test]
    fn quick_repose_angle_at_rest_matches_phi() {
        let lines = super::repose_checks(&[30.0], &[true, false], true);
        for c in &lines {
            eprintln!("{c}");
        }
        assert!(lines.iter().all(|c| c.pass));
    }

    #[test]
    #[ignore = "diagnostic: SPH_PHI, SPH_BETA=0/1"]
    fn explore_repose() {
        let phi: f64 = crate::env_or("SPH_PHI", 30.0);
        let beta = std::env::var("SPH_BETA").map_or(true, |b| b != "0");
        let quick = std::env::var("SPH_QUICK").is_ok();
        // `SPH_SLAB=dx,nx,ny,nz,orifice`: another slab (Δx in m, sizes in Δx)
        let slab: Option<Vec<f64>> = std::env::var("SPH_SLAB").ok().map(|s| {
            s.split(',')
                .map(|v| v.parse().expect("SPH_SLAB: dx,nx,ny,nz,orifice"))
                .collect()
        });
        let mut p = if let Some(s) = slab {
            let n = |k: usize| s[k] as usize;
            super::repose_slab(phi, beta, s[0], [n(1), n(2), n(3)], n(4))
        } else if quick {
            super::quick_repose_params(phi, beta)
        } else {
            super::repose_params(phi, beta)
        };
        super::elastic_model(&mut p);
        crate::validation::env_free_surface_options(&mut p);
        let t_max = crate::env_or("SPH_T", 4.0);
        eprintln!("{:?}", super::run_repose(p, t_max));
    }
}

#[cfg(test)]
mod repose_motion {
    use crate::SphGranular;
    use grainflow_runtime::Time;

    /// The moving pile particles (|v| > 1 mm/s, left of the orifice `xo`, above the floor):
    /// their ρ/ρ0 distribution, and the force their neighbours exert per unit mass, `a − g`
    /// (a particle with p = 0 has no stress of its own, so all of `a − g` comes through its
    /// neighbours' stresses in the symmetric pair sum of eq. 5.20): its component against the
    /// motion and the ratio of that to the rest of it (an effective friction coefficient).
    fn dilation_report(a: &SphGranular, xo: f64) {
        let n = a.n_interior();
        let (x, v, r, acc) = (
            a.positions(),
            a.velocities(),
            a.densities(),
            a.accelerations(),
        );
        let rho0 = a.params().rho0;
        let g = a.gravity();
        let mut bins = [0usize; 5];
        let (mut drive, mut resist, mut ratio, mut k) = (0.0, 0.0, 0.0, 0usize);
        for i in 0..n {
            let s = (v[i][0] * v[i][0] + v[i][1] * v[i][1] + v[i][2] * v[i][2]).sqrt();
            if x[i][0] >= xo || x[i][2] <= 0.0 || s < 1e-3 {
                continue;
            }
            let q = r[i] / rho0;
            let bin = [0.98, 0.99, 0.999, 1.0]
                .iter()
                .position(|&e| q < e)
                .unwrap_or(4);
            bins[bin] += 1;
            let e = v[i].map(|c| c / s);
            let f: Vec<f64> = (0..3).map(|c| acc[i][c] - g[c]).collect();
            let ft: f64 = (0..3).map(|c| f[c] * e[c]).sum();
            let fnorm: f64 = (0..3)
                .map(|c| (f[c] - ft * e[c]).powi(2))
                .sum::<f64>()
                .sqrt();
            drive += (0..3).map(|c| g[c] * e[c]).sum::<f64>();
            resist -= ft;
            if fnorm > 0.0 {
                ratio += -ft / fnorm;
                k += 1;
            }
        }
        let m: usize = bins.iter().sum();
        eprintln!(
            "  moving {m}: rho/rho0 <0.98 {} | 0.98-0.99 {} | 0.99-0.999 {} | 0.999-1 {} | >=1 {}; \
             mean g.e {:.3}, neighbour force against motion {:.3} m/s2, its ratio to the normal part {:.3}",
            bins[0],
            bins[1],
            bins[2],
            bins[3],
            bins[4],
            drive / m.max(1) as f64,
            resist / m.max(1) as f64,
            ratio / k.max(1) as f64
        );
    }

    /// Where the quick slab's pile (the 1 cm slab of check 2 with `SPH_FULL=1`) moves at
    /// `SPH_T`: kinetic energy split between particles with p = 0 and p > 0 (left of the
    /// orifice, above the floor), and the fastest particles.
    #[test]
    #[ignore = "diagnostic: SPH_T, SPH_PHI, SPH_FULL"]
    fn explore_repose_motion() {
        let env = |k: &str, d: f64| crate::env_or(k, d);
        let phi = env("SPH_PHI", 30.0);
        let mut p = if std::env::var("SPH_FULL").is_ok() {
            super::repose_params(phi, true)
        } else {
            super::quick_repose_params(phi, true)
        };
        super::elastic_model(&mut p);
        crate::validation::env_free_surface_options(&mut p);
        let xo = p.orifice.as_ref().unwrap().lo[0];
        let mut a = SphGranular::new(p).unwrap();
        let t_end = env("SPH_T", 2.0);
        let mut dilated_since = std::collections::HashMap::new();
        for w in 1..=(t_end / 0.5).round() as usize {
            a.run_to(Time::from_secs(0.5 * w as f64)).unwrap();
            let n = a.n_interior();
            let (x, v, pr) = (a.positions(), a.velocities(), a.pressures());
            let (mut k0, mut k1, mut n0, mut n1) = (0.0, 0.0, 0, 0);
            let mut fast: Vec<(f64, usize)> = Vec::new();
            for i in 0..n {
                if x[i][0] >= xo || x[i][2] <= 0.0 {
                    continue;
                }
                let v2 = v[i][0] * v[i][0] + v[i][1] * v[i][1] + v[i][2] * v[i][2];
                if pr[i] > 0.0 {
                    k1 += v2;
                    n1 += 1;
                } else {
                    k0 += v2;
                    n0 += 1;
                }
                fast.push((v2.sqrt(), i));
            }
            fast.sort_by(|a, b| b.0.total_cmp(&a.0));
            dilation_report(&a, xo);
            // How long the pile's particles have been below ρ0 without a break (sampled every
            // 0.5 s).
            let t = 0.5 * w as f64;
            let rho0 = a.params().rho0;
            let mut durations = [0usize; 4];
            for i in 0..n {
                let id = a.ids()[i];
                if a.densities()[i] < rho0 && x[i][0] < xo && x[i][2] > 0.0 {
                    let since = *dilated_since.entry(id).or_insert(t);
                    let k = (((t - since) / 0.5).round() as usize).min(3);
                    durations[k] += 1;
                } else {
                    dilated_since.remove(&id);
                }
            }
            eprintln!(
                "  below rho0 in the pile: newly {}, since 0.5 s {}, since 1 s {}, since >= 1.5 s {}",
                durations[0], durations[1], durations[2], durations[3]
            );
            eprintln!(
                "t {:.1}: pile p=0: {n0} particles, {:.1} % of KE; p>0: {n1}, {:.1} %",
                0.5 * w as f64,
                100.0 * k0 / (k0 + k1),
                100.0 * k1 / (k0 + k1)
            );
            for &(s, i) in fast.iter().take(6) {
                eprintln!(
                    "  |v| {s:.3e} x {:.3} z {:.3} p {:.1} v {:?}",
                    x[i][0], x[i][2], pr[i], v[i]
                );
            }
        }
    }
}

#[cfg(test)]
mod repose_resume {
    use crate::SphGranular;
    use grainflow_runtime::{Actor, Time};

    /// Check 2's 1 cm slab (the [`super::layer_weight_model`] with β, φ = `SPH_PHI`), resumed
    /// from a snapshot so that variants of the late, settled pile can be compared without the
    /// 10 s of avalanching: without the file `SPH_SNAP` it runs to `SPH_T0` and writes the
    /// snapshot there; with it, it restores the snapshot into the model with the environment's
    /// options ([`super::env_free_surface_options`], `SPH_AV`: α) and runs `SPH_DT` more,
    /// printing the pile's KE density (and the share of the two layers above the floor) every
    /// 0.1 s, with its share by 5 cm of x and by layer, and over the first 0.05 s the velocity
    /// of the fastest particle in the two layers above the floor every 0.5 ms. Session 30
    /// (`docs/VALIDATION_LOG.md`, sph 2): on the 10 s snapshot the pile still avalanches along
    /// its whole free surface into the orifice (pile KE 1.5e-3 to 2.8e-2 J/m³ over 10–14.3 s,
    /// surges again at 16.8–23 s between lulls of 1.2–2e-4), with `basal_cap: traction` as well,
    /// and with α = 2 at a third of that for longer.
    #[test]
    #[ignore = "diagnostic: SPH_SNAP, SPH_T0, SPH_DT, SPH_PHI, SPH_AV"]
    fn explore_repose_resume() {
        let env = |k: &str, d: f64| crate::env_or(k, d);
        let mut p = super::repose_params(env("SPH_PHI", 30.0), true);
        super::layer_weight_model(&mut p);
        crate::validation::env_free_surface_options(&mut p);
        if let Ok(a) = std::env::var("SPH_AV") {
            p.artificial_viscosity = a.parse().expect("SPH_AV: α");
        }
        let (rho0, dx, floor) = (p.rho0, p.dx, p.box_lo[2]);
        let xo = p.orifice.as_ref().unwrap().lo[0];
        let path = std::env::var("SPH_SNAP").unwrap_or("/tmp/repose_snap.bin".into());
        let mut a = SphGranular::new(p).unwrap();
        let t0 = std::time::Instant::now();
        let Ok(bytes) = std::fs::read(&path) else {
            a.run_to(Time::from_secs(env("SPH_T0", 10.0))).unwrap();
            std::fs::write(&path, a.snapshot().unwrap()).unwrap();
            eprintln!("wrote {path} ({:.0} s)", t0.elapsed().as_secs_f64());
            return;
        };
        a.restore(&bytes).unwrap();
        let start = a.time().secs();
        let in_pile = |x: &[f64; 3]| x[0] < xo && x[2] > floor;
        let speed2 = |v: &[f64; 3]| v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        // the pile's KE share by 5 cm in x (columns) and by height (rows: layers 1, 2, 3-5,
        // 6-10, above)
        let ke_map = |a: &SphGranular| {
            let n = a.n_interior();
            let mut grid = [[0.0f64; 6]; 5];
            for (x, v) in a.positions()[..n].iter().zip(&a.velocities()[..n]) {
                if in_pile(x) {
                    let row = match ((x[2] - floor) / dx) as usize {
                        0 => 0,
                        1 => 1,
                        2..=4 => 2,
                        5..=9 => 3,
                        _ => 4,
                    };
                    grid[row][((x[0] / 0.05) as usize).min(5)] += speed2(v);
                }
            }
            let all: f64 = grid.iter().flatten().sum();
            grid.map(|row| row.map(|c| c / all))
        };
        // the fastest particle of the two layers above the floor
        let probe = {
            let n = a.n_interior();
            let (x, v) = (&a.positions()[..n], &a.velocities()[..n]);
            (0..n)
                .filter(|&i| in_pile(&x[i]) && x[i][2] < floor + 2.0 * dx)
                .max_by(|&i, &j| speed2(&v[i]).total_cmp(&speed2(&v[j])))
                .expect("no particle above the floor")
        };
        let id = a.ids()[probe];
        for k in 1..=100 {
            a.run_to(Time::from_secs(start + 5e-4 * k as f64)).unwrap();
            let i = a.ids().iter().position(|&j| j == id).unwrap();
            let (x, v) = (a.positions()[i], a.velocities()[i]);
            eprintln!(
                "probe t {:.4} x {:.4} z {:.4} v {:+.3e} {:+.3e} {:+.3e}",
                5e-4 * k as f64,
                x[0],
                x[2],
                v[0],
                v[1],
                v[2]
            );
        }
        let windows = (env("SPH_DT", 2.0) / 0.1).round() as usize;
        for w in 1..=windows {
            a.run_to(Time::from_secs(start + 0.1 * w as f64)).unwrap();
            let n = a.n_interior();
            let ke = crate::diagnostics::ke_density_where(
                &a.positions()[..n],
                &a.velocities()[..n],
                a.mass(),
                rho0,
                in_pile,
            );
            let grid = ke_map(&a);
            let base: f64 = grid[..2].iter().flatten().sum();
            eprintln!(
                "t {:.2}: pile KE {ke:.3e} J/m3, {:.1} % in the two layers above the floor ({:.0} s)",
                start + 0.1 * w as f64,
                100.0 * base,
                t0.elapsed().as_secs_f64()
            );
            for (row, name) in grid.iter().zip(["L1", "L2", "L3-5", "L6-10", "L11+"]) {
                let cells: Vec<String> = row.iter().map(|c| format!("{:5.1}", 100.0 * c)).collect();
                eprintln!("   {name:>6} {}", cells.join(" "));
            }
        }
    }
}

#[cfg(test)]
mod explore {
    use super::*;
    #[test]
    #[ignore = "diagnostic"]
    fn explore_creep() {
        let th: f64 = crate::env_or("SPH_TH", 15.0);
        let d: f64 = crate::env_or("SPH_FLOOR", 1.0);
        for t in [0.2, 0.3, 0.4] {
            let r = run_incline_creep(th, d, 10, t);
            eprintln!("t {t} {r:?}");
        }
    }
    #[test]
    #[ignore = "diagnostic"]
    fn explore_hydrostatic_creep() {
        let env = |k: &str| std::env::var(k).ok().and_then(|t| t.parse::<f64>().ok());
        let settle = env("SPH_SETTLE").unwrap_or(0.3);
        let creep = env("SPH_CREEP").unwrap_or(2.0);
        let h = run_hydrostatic(10, settle, creep, |p| {
            if let Some(v) = env("SPH_AV") {
                p.artificial_viscosity = v;
            }
            if std::env::var("SPH_ELASTIC").is_ok() {
                p.sub_yield = crate::params::SubYield::Elastic;
            }
            env_free_surface_options(p);
        })
        .unwrap();
        eprintln!(
            "creep {:.3e} m = {:.4} dx, KE density at settling {:.2e}",
            h.creep,
            h.creep / h.dx,
            h.ke_density
        );
        eprintln!("{h:?}");
    }
    #[test]
    #[ignore = "diagnostic"]
    fn explore_settling() {
        let nz: usize = crate::env_or("SPH_NZ", 10);
        let mut p = hydrostatic_params(10, nz);
        if let Ok(f) = std::env::var("SPH_FLOOR") {
            p.strain_rate_floor = f.parse().unwrap();
        }
        if let Ok(f) = std::env::var("SPH_CFL") {
            p.cfl = f.parse().unwrap();
        }
        if let Ok(f) = std::env::var("SPH_JITTER") {
            p.jitter = f.parse().unwrap();
        }
        if let Ok(f) = std::env::var("SPH_MU") {
            p.mu_l = f.parse().unwrap();
        }
        if let Ok(f) = std::env::var("SPH_BF") {
            p.boundary_rho0_factor = f.parse().unwrap();
        }
        if let Ok(f) = std::env::var("SPH_AV") {
            p.artificial_viscosity = f.parse().unwrap();
        }
        if std::env::var("SPH_ELASTIC").is_ok() {
            p.sub_yield = crate::params::SubYield::Elastic;
        }
        crate::validation::env_free_surface_options(&mut p);
        let mut a = SphGranular::new(p).unwrap();
        let tend: f64 = crate::env_or("SPH_T", 1.0);
        for w in 1..=400 {
            if 0.025 * w as f64 > tend + 1e-9 {
                let h = a.smoothed_pressure();
                for k in 1..=nz {
                    let ids = (nz - k) * 100..(nz + 1 - k) * 100;
                    let raw = ids.clone().map(|i| a.pressures()[i]).sum::<f64>() / 100.0;
                    let sm = ids.clone().map(|i| h[i]).sum::<f64>() / 100.0;
                    let r = a.mass() * 9.81 * 100.0 * (k as f64 - 0.5) / 0.01;
                    let zm = ids.clone().map(|i| a.positions()[i][2]).sum::<f64>() / 100.0;
                    let zs = ids
                        .clone()
                        .map(|i| (a.positions()[i][2] - zm).powi(2))
                        .sum::<f64>()
                        .sqrt();
                    let pr = ids.clone().map(|i| a.pressures()[i]).fold(0.0, f64::max)
                        - ids.clone().map(|i| a.pressures()[i]).fold(1e9, f64::min);
                    let rho = ids.clone().map(|i| a.densities()[i]).sum::<f64>() / 100.0;
                    let vh = ids
                        .clone()
                        .map(|i| a.velocities()[i][0].hypot(a.velocities()[i][1]))
                        .fold(0.0, f64::max);
                    let vz = ids
                        .clone()
                        .map(|i| a.velocities()[i][2].abs())
                        .fold(0.0, f64::max);
                    let szz = ids
                        .clone()
                        .map(|i| a.pressures()[i] - a.deviatoric_stress()[i][2])
                        .sum::<f64>()
                        / 100.0;
                    eprintln!(
                        "layer {k} vh {vh:.2e} vz {vz:.2e} -szz {szz:.1} ({:+.3})",
                        szz / r - 1.0
                    );
                    eprintln!(
                        "layer {k} raw {raw:.1} ({:+.3}) smooth {sm:.1} ({:+.3}) z {zm:.6} zstd {zs:.2e} prange {pr:.2e} rho {rho:.3}",
                        raw / r - 1.0,
                        sm / r - 1.0
                    );
                }
                break;
            }
            let n = a.run_to(Time::from_secs(0.025 * w as f64)).unwrap();
            let vmax = a.velocities()[..100 * nz]
                .iter()
                .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
                .fold(0.0, f64::max);
            let dmax = a.kinematics()[..100 * nz]
                .iter()
                .map(|k| k.dnorm)
                .fold(0.0, f64::max);
            eprintln!(
                "t {:.3} steps {n} dt {:.3e} ke {:.3e} vmax {vmax:.3e} dmax {dmax:.3e}",
                0.025 * w as f64,
                a.stable_dt(),
                a.ke_density()
            );
        }
    }
}

#[cfg(test)]
mod stiffness {
    use crate::collapse::{gated_column, parametric_column, Material};
    use crate::SphGranular;
    use grainflow_runtime::Time;

    /// Check 5's column (grit, a = 2, β, elastic model) at `SPH_KAPPA`, run to `SPH_T` s (or
    /// rest), printing runout, height and KE density every 0.25 s.
    ///
    /// Measured under load (2026-12-13): κ = 1e5 to 8 s (990 s): L 0.2977 / 0.3188 / 0.3189 m
    /// at 3 / 6 / 8 s (constant from 5.25 s), H 0.1094 / 0.1035 / 0.1013 m, KE density
    /// 5–7e-2 J/m³ throughout (never at rest); κ = 1e6 to 3.5 s (1222 s): L 0.3450 m at 1 s,
    /// 0.3495 m at 3.5 s (+9.6 % on κ = 1e5's converged runout), H 0.1055 m (+4.1 %), KE
    /// density 5.4e-3 J/m³. Check 5's < 5 % fails on the runout; κ = 1e7 not run.
    ///
    /// With `SPH_CONTINUITY=1 SPH_EXTRAP=1 SPH_GRADLAT=1` (2026-12-14, loaded), to 2 s: κ = 1e5
    /// L 0.2905 m, H 0.1083 m, KE 6.4e-2 J/m³ (180 s; Shepard at 2 s: 0.2907 / 0.1102 m);
    /// κ = 1e6 L 0.3885 m (+33.7 %; Shepard at 2 s +18.7 %), H 0.1114 m, KE 9.7e-3 J/m³ (419 s).
    /// `SPH_FRONT=1` prints the front: at 1 s the 99th-percentile x is 0.2743 against 0.3585 m
    /// (+30.7 %, so not one outlier), and all of the front 1 % has p = 0.
    ///
    /// With the δ-SPH term added (`SPH_ANTUONO=1 SPH_DIFF=0.1`, loaded), at 2 s: κ = 1e5 L 0.2929
    /// m, H 0.1117 m (157 s); κ = 1e6 L 0.3605 m (+23.1 %), H 0.1056 m (−5.5 %) (594 s).
    ///
    /// With the friction pressure floor instead (`SPH_CONTINUITY=1 SPH_EXTRAP=1 SPH_GRADLAT=1
    /// SPH_LAYERW=1 SPH_FRONT=1 SPH_T=2`, i.e. [`super::layer_weight_model`], 2026-12-21,
    /// loaded), at 2 s: κ = 1e5 L 0.2534 m, H 0.1079 m, KE 8.4e-2 J/m³ (359 s); κ = 1e6 L 0.2557
    /// m (**+0.9 %**), H 0.1116 m (+3.4 %), KE 1.1e-2 J/m³ (555 s); the 99th-percentile x 0.2451
    /// against 0.2453 m. Neither at rest (κ = 1e5's front still advances 6 mm/s at 1-2 s); the
    /// front 1 % still has p = 0 but now carries the friction of its own weight.
    ///
    /// Session 18: `SPH_DX=Δx` runs check 5's Table 5.5 column instead (figures in
    /// `collapse::stiffness_checks` and `collapse::resolution_checks`); `SPH_FRONT=1` now also
    /// prints where the kinetic energy is (a = 2, κ = 1e5, 1 s: 11 % in p = 0 particles, half of
    /// it in 40 particles of the bottom layer moving up at 8 cm/s); `SPH_TRACK=1` follows the
    /// fastest particle for 20 ms at the end (a bottom-layer particle rising at 11 → 9 cm/s while
    /// compressed from 1.0178 to 1.0197 ρ0); `SPH_MUB=none` puts the bulk law at the walls, and
    /// then both columns come to rest (a = 2, κ = 1e5: 4.8e-6 J/m³ at 2.25 s, L 0.2322 m, H
    /// 0.1140 m): the creep is the basal layer sliding under μ_b.
    #[test]
    ///
    /// Session 19: `SPH_AV`, `SPH_NU`, `SPH_CFL` (artificial viscosity, Poisson ratio, step
    /// factor), `SPH_BETA=0` (β off), `SPH_EVERY` (print interval, s), `SPH_PROFILE=1` (the surface h(x) at the end);
    /// `SPH_FRONT=1` also prints the continuous deposit's front
    /// ([`crate::diagnostics::deposit_front`]). Figures in `collapse::stiffness_checks`.
    #[ignore = "diagnostic: SPH_KAPPA, SPH_DX, SPH_MUB, SPH_TRACK, SPH_T, SPH_CONTINUITY, SPH_EXTRAP, SPH_GRADLAT, SPH_DIFF, SPH_ANTUONO, SPH_FRONT, SPH_AV, SPH_NU, SPH_CFL, SPH_BETA, SPH_EVERY, SPH_PROFILE, SPH_FLOOR_LEN"]
    fn explore_stiffness_to_rest() {
        let env = |k: &str, d: f64| crate::env_or(k, d);
        let (kappa, t_max) = (env("SPH_KAPPA", 1e5), env("SPH_T", 6.0));
        // `SPH_DX=Δx` (m): the Table 5.5 column of checks 5 (`parametric_column`, 6 Δx wide)
        // instead of the a = 2 grit column
        let mut p = match std::env::var("SPH_DX") {
            Ok(dx) => parametric_column(dx.parse().expect("SPH_DX: Δx in m"), kappa, true, 6),
            Err(_) => gated_column(Material::Grit, 2.0, true, 6),
        };
        p.kappa = kappa;
        // `SPH_MUB=μ_b|none`: another basal friction, or none (the bulk law at the walls)
        if let Ok(m) = std::env::var("SPH_MUB") {
            p.basal_friction = m.parse().ok();
        }
        crate::validation::env_free_surface_options(&mut p);
        // `SPH_AV=α`, `SPH_NU=ν`: the artificial viscosity and the Poisson ratio of the
        // elastic model (its shear modulus)
        p.artificial_viscosity = env("SPH_AV", p.artificial_viscosity);
        p.poisson_ratio = env("SPH_NU", p.poisson_ratio);
        p.cfl = env("SPH_CFL", p.cfl);
        if std::env::var("SPH_BETA").is_ok_and(|b| b == "0") {
            p.dilation = false;
        }
        // `SPH_EVERY=s`: the print interval (0.25 s by default)
        let every = env("SPH_EVERY", 0.25);
        let (half, rest) = (0.5 * p.dx, p.rest_ke_density);
        let t0 = std::time::Instant::now();
        let mut a = SphGranular::new(p).unwrap();
        let mut rest_window = crate::diagnostics::RestWindow::default();
        for w in 1..=(t_max / every).round() as usize {
            let t = every * w as f64;
            a.run_to(Time::from_secs(t)).unwrap();
            eprintln!(
                "kappa {kappa:.0e} t {t:.2} L {:.4} H {:.4} ke {:.3e} steps {} wall {:.0}",
                a.max_coordinate(0, 1.0) + half,
                a.max_coordinate(2, 1.0) + half,
                a.ke_density(),
                a.steps(),
                t0.elapsed().as_secs_f64()
            );
            if std::env::var("SPH_FRONT").is_ok() {
                // The front: the 99th and 99.9th percentile of x, and how many of the
                // particles beyond the 99th carry no pressure.
                let n = a.n_interior();
                let mut xs: Vec<(f64, f64)> = (0..n)
                    .map(|i| (a.positions()[i][0], a.pressures()[i]))
                    .collect();
                xs.sort_by(|a, b| a.0.total_cmp(&b.0));
                let q = |f: f64| xs[((n - 1) as f64 * f) as usize].0 + half;
                let front = &xs[(0.99 * n as f64) as usize..];
                let zero = front.iter().filter(|e| e.1 == 0.0).count();
                let support = 2.0 * crate::kernel::H_OVER_DX * a.params().dx;
                let (dep, detached) =
                    crate::diagnostics::deposit_front(&a.positions()[..n], 0, support)
                        .unwrap_or((f64::NAN, 0));
                eprintln!(
                    "  x99 {:.4} x99.9 {:.4}; beyond x99: {} particles, {zero} with p = 0; deposit front {:.4}, {detached} detached",
                    q(0.99),
                    q(0.999),
                    front.len(),
                    dep + half
                );
                // Where the kinetic energy is: the share in p = 0 particles, and the
                // particles that carry half of it (position, speed, ρ/ρ0, p).
                let (v, pr, rho) = (a.velocities(), a.pressures(), a.densities());
                let rho0 = a.params().rho0;
                let e: Vec<f64> = (0..n)
                    .map(|i| v[i].iter().map(|c| c * c).sum::<f64>())
                    .collect();
                let total: f64 = e.iter().sum();
                let free: f64 = (0..n).filter(|&i| pr[i] == 0.0).map(|i| e[i]).sum();
                let mut by: Vec<usize> = (0..n).collect();
                by.sort_by(|&i, &j| e[j].total_cmp(&e[i]));
                let (mut acc, mut k) = (0.0, 0);
                while k < n && acc < 0.5 * total {
                    acc += e[by[k]];
                    k += 1;
                }
                eprintln!(
                    "  KE in p = 0 particles {:.2}; half of it in {k} particles, e.g.",
                    free / total
                );
                // the mean of `f` over the particles `sel` (0 when empty)
                let avg = |sel: &[usize], f: &dyn Fn(usize) -> f64| {
                    sel.iter().map(|&i| f(i)).sum::<f64>() / sel.len().max(1) as f64
                };
                let pick =
                    |keep: &dyn Fn(usize) -> bool| (0..n).filter(|&i| keep(i)).collect::<Vec<_>>();
                // β of eq. (5.8): its mean, and its mean where the flow is slow (‖D‖ < 1 s⁻¹,
                // below the regularisation floor) and fast
                let kin = &a.kinematics()[..n];
                let beta = |i: usize| kin[i].beta;
                let (slow, fast) = (
                    pick(&|i| kin[i].dnorm < 1.0),
                    pick(&|i| kin[i].dnorm >= 1.0),
                );
                eprintln!(
                    "  beta mean {:.4}; |D| < 1: {:.4} ({}); |D| >= 1: {:.4} ({})",
                    avg(&pick(&|_| true), &beta),
                    avg(&slow, &beta),
                    slow.len(),
                    avg(&fast, &beta),
                    fast.len()
                );
                // The moving particles (speed > 5 cm/s): their pressure against the weight
                // of their stack (`diagnostics::overburden`), by height above the floor
                let dx = a.params().dx;
                let over = crate::diagnostics::overburden(
                    &a.positions()[..n],
                    a.gravity(),
                    rho0,
                    dx,
                    2.0 * crate::kernel::H_OVER_DX * dx,
                );
                for layer in 0..4 {
                    let (z0, z1) = (layer as f64 * dx, (layer + 1) as f64 * dx);
                    let sel = pick(&|i| {
                        let z = a.positions()[i][2];
                        e[i] > 0.05 * 0.05 && z >= z0 && z < z1
                    });
                    eprintln!(
                        "  moving, layer {layer}: {} particles, {} with p = 0, mean p {:.1} Pa, mean overburden {:.1} Pa, mean rho/rho0 {:.4}",
                        sel.len(),
                        sel.iter().filter(|&&i| pr[i] == 0.0).count(),
                        avg(&sel, &|i| pr[i]),
                        avg(&sel, &|i| over[i]),
                        avg(&sel, &|i| rho[i] / rho0)
                    );
                }
                // Particles with a full kernel support (raw sum ≥ 0.97 ρ0, the bulk): how
                // many carry no pressure, and their mean ρ/ρ0 and raw sum/ρ0
                let ks = a.kernel_sums();
                let bulk = pick(&|i| ks[i] >= 0.97 * rho0);
                let free_bulk = pick(&|i| ks[i] >= 0.97 * rho0 && pr[i] == 0.0);
                eprintln!(
                    "  bulk (raw sum >= 0.97 rho0) {}: {} with p = 0, their rho/rho0 {:.4}, raw sum/rho0 {:.4}",
                    bulk.len(),
                    free_bulk.len(),
                    avg(&free_bulk, &|i| rho[i] / rho0),
                    avg(&free_bulk, &|i| ks[i] / rho0)
                );
                for &i in by.iter().take(3) {
                    let x = a.positions()[i];
                    eprintln!(
                        "    x {:.3} {:.3} {:.3} v {:.2e} {:.2e} {:.2e} rho/rho0 {:.4} p {:.1} kernel sum/rho0 {:.4}",
                        x[0],
                        x[1],
                        x[2],
                        v[i][0],
                        v[i][1],
                        v[i][2],
                        rho[i] / rho0,
                        pr[i],
                        a.kernel_sums()[i] / rho0
                    );
                }
            }
            if t > 0.4 && rest_window.at_rest(t, a.ke_density(), rest) {
                break;
            }
        }
        // `SPH_PROFILE=1`: the deposit's surface h(x) in 1 cm bins at the end
        if std::env::var("SPH_PROFILE").is_ok() {
            let n = a.n_interior();
            let prof =
                crate::diagnostics::surface_profile(&a.positions()[..n], 0, 2, 0.0, 0.5, 50, half);
            let s: Vec<String> = prof.iter().map(|(x, h)| format!("{x:.3}:{h:.4}")).collect();
            eprintln!("profile {}", s.join(" "));
        }
        // `SPH_TRACK=1`: then the fastest particle every 0.5 ms for 20 ms (z, v, ρ/ρ0, p, a)
        if std::env::var("SPH_TRACK").is_ok() {
            let n = a.n_interior();
            let sp = |a: &SphGranular, i: usize| {
                a.velocities()[i].iter().map(|c| c * c).sum::<f64>().sqrt()
            };
            let i = (0..n)
                .max_by(|&i, &j| sp(&a, i).total_cmp(&sp(&a, j)))
                .unwrap_or(0);
            let t0 = a.time().secs();
            for k in 1..=40 {
                a.run_to(Time::from_secs(t0 + 5e-4 * k as f64)).unwrap();
                let (x, v, acc) = (a.positions()[i], a.velocities()[i], a.accelerations()[i]);
                eprintln!(
                    "track {i} t {:.4} x {:.4} {:.4} {:.4} v {:+.3e} {:+.3e} {:+.3e} rho/rho0 {:.4} p {:.1} a_z {:+.2e} dt {:.2e}",
                    t0 + 5e-4 * k as f64,
                    x[0], x[1], x[2], v[0], v[1], v[2],
                    a.densities()[i] / a.params().rho0,
                    a.pressures()[i],
                    acc[2],
                    a.stable_dt()
                );
            }
        }
    }
}
