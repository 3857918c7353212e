//! Packing generation (issue 3): a seeded random loose packing
//! ([`crate::config::random_packing`], [`crate::config::random_packing_bidisperse`]) compressed
//! to a target stress by a servo wall under background damping ([`compress_with_wall`]), and
//! the damped relaxation loop it shares with the shear cell's compression
//! ([`crate::shear::compress`]).
//!
//! Equilibrium criterion (decision; the thesis only says the packing is "compressed"): every
//! [`CHECK_EVERY`] steps, the wall's normal force is within the relative `tolerance` of
//! `stress × area`, the wall speed is below `1e-3 sqrt(σ/ρ)` (the confinement velocity) and the
//! free particles' kinetic energy (with rotation) is below `1e-5 σ V`; it must hold at
//! [`CHECKS_IN_A_ROW`] consecutive checks. The background damping `c m v` (rate `0.05
//! sqrt(σ/ρ)/d`, `d` the mean diameter, unless given) is removed at the end, so the scene starts
//! from the compressed state with its own damping. Deterministic: same seed, same packing, bit
//! for bit.

use crate::solver::{Dem, WallMotion};

/// Steps between equilibrium checks.
pub const CHECK_EVERY: usize = 500;
/// Consecutive checks that must pass.
pub const CHECKS_IN_A_ROW: usize = 4;

/// Damped relaxation: steps at the stable step with background damping rate `damping` (1/s,
/// restored afterwards), checking `done` every [`CHECK_EVERY`] steps, until it holds
/// [`CHECKS_IN_A_ROW`] times in a row. Returns the steps taken, or `Err(steps)` after
/// `max_steps` (an instability is reported as its message).
pub fn settle<const D: usize>(
    dem: &mut Dem<D>,
    damping: f64,
    max_steps: usize,
    mut done: impl FnMut(&Dem<D>) -> bool,
) -> Result<usize, Result<usize, String>> {
    let c0 = dem.global_damping;
    dem.global_damping = damping;
    let mut steps = 0;
    let mut ok = 0;
    let out = loop {
        if steps >= max_steps {
            break Err(Ok(steps));
        }
        let dt = dem.stable_step();
        if let Err(e) = (0..CHECK_EVERY).try_for_each(|_| dem.step(dt)) {
            break Err(Err(e));
        }
        steps += CHECK_EVERY;
        ok = if done(dem) { ok + 1 } else { 0 };
        if ok >= CHECKS_IN_A_ROW {
            break Ok(steps);
        }
    };
    dem.global_damping = c0;
    out
}

/// What a compression asks for (`particles.random.compress_to` in YAML).
#[derive(Clone, Debug, PartialEq)]
pub struct Compression {
    /// Index of the flat wall that compresses (`walls[i]`).
    pub wall: usize,
    /// Target normal stress on it (Pa; N/m per unit length in 2D is `stress × length`).
    pub stress: f64,
    /// Relative tolerance on the wall force.
    pub tolerance: f64,
    /// Servo gain while compressing (m/(N s)).
    pub gain: f64,
    /// Background damping rate while compressing (1/s).
    pub damping: f64,
    pub max_steps: usize,
    /// Grain density (kg/m³), for the confinement velocity `sqrt(σ/ρ)`.
    pub density: f64,
}

/// Default background damping rate `0.05 sqrt(σ/ρ) / d` (module doc).
pub fn default_damping(stress: f64, density: f64, mean_diameter: f64) -> f64 {
    0.05 * (stress / density).sqrt() / mean_diameter
}

/// Result of [`compress_with_wall`].
#[derive(Clone, Debug, PartialEq)]
pub struct Compressed {
    pub steps: usize,
    /// Wall force over `stress × area` at the end.
    pub force_ratio: f64,
}

/// Compresses to `c.stress` with wall `c.wall` as a servo (its own motion is restored at the
/// end, at rest) until the equilibrium criterion of the module doc holds.
pub fn compress_with_wall<const D: usize>(
    dem: &mut Dem<D>,
    c: &Compression,
) -> Result<Compressed, String> {
    let motion = dem.walls[c.wall].motion;
    dem.walls[c.wall].motion = WallMotion::Servo {
        stress: c.stress,
        gain: c.gain,
    };
    let vp = (c.stress / c.density).sqrt();
    let target = |d: &Dem<D>| c.stress * d.wall_area(c.wall);
    let ratio = |d: &Dem<D>| {
        let w = &d.walls[c.wall];
        -crate::geom::dot(&w.force, &w.normal()) / target(d)
    };
    let r = settle(dem, c.damping, c.max_steps, |d| {
        (ratio(d) - 1.0).abs() < c.tolerance
            && d.walls[c.wall].vn.abs() < 1e-3 * vp
            && d.free_kinetic_energy() < 1e-5 * c.stress * d.volume()
    });
    dem.walls[c.wall].motion = motion;
    dem.walls[c.wall].vn = 0.0;
    match r {
        Ok(steps) => Ok(Compressed {
            steps,
            force_ratio: ratio(dem),
        }),
        Err(Ok(steps)) => Err(format!(
            "not in equilibrium after {steps} steps: wall force / (stress x area) = {:.4}, wall speed {:.3e} m/s, kinetic energy / (stress x volume) = {:.3e}; raise `max_steps` or `tolerance`",
            ratio(dem),
            dem.walls[c.wall].vn,
            dem.free_kinetic_energy() / (c.stress * dem.volume())
        )),
        Err(Err(e)) => Err(format!("unstable while compressing: {e}")),
    }
}
