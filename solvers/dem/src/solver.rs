//! The DEM core: particle state (struct of arrays), walls, contacts and the velocity-Verlet step.
//!
//! One step of size `dt` (translational and rotational velocity Verlet, kick-drift-kick):
//!
//! 1. `v += (dt/2) F/m`, `ω += (dt/2) T/I`; `x += dt v`; walls move with their velocity;
//! 2. if some particle moved more than half the Verlet skin, wrap periodic coordinates, rebuild the
//!    half neighbour list ([`crate::cells`]) and carry the tangential history of surviving pairs;
//! 3. forces: a pass over pairs in particle blocks, each block owning the pairs of its rows and
//!    summing their forces and torques into its grains (the shares for grains of later blocks
//!    handed over in pair order), then a pass over particles adding those shares, walls and
//!    optional background damping (`Dem::pair_pass`) — no atomics, every sum in an order
//!    fixed by the list, so bit-identical for any thread count;
//! 4. `v += (dt/2) F/m`, `ω += (dt/2) T/I`; servo walls update their velocity.
//!
//! Velocity-dependent forces (dashpots) use the half-step velocity, as in LAMMPS.
//!
//! 2D particles are disks per unit thickness (thesis ch. 3.2.2): mass `ρ π r²` (kg/m), moment of
//! inertia `m r² / 2`, forces per unit thickness (N/m). 3D spheres: `m = (4/3) ρ π r³`,
//! `I = (2/5) m r²`.

use crate::cells::{build_half_list, cell_order, Domain, PairList, Skin};
use crate::geom::{add, axpy, comp, cross_rf, cross_wr, dot, scale, sub};
use crate::model::{
    hertz::Hertz, linear::Linear, rotate_history, tangential, tangential_slide, tangential_trial,
    with_law, ContactLaw, Model, PairCoef,
};
use crate::timing::{self, Region};
use grainflow_runtime::par::nan_max;
use grainflow_runtime::team;
use serde::{Deserialize, Serialize};

/// Particles per chunk of the drift pass before the first pair list ([`Dem::drift_blocks`]).
const PCHUNK: usize = 1024;

/// About how many particles per block of the pair and particle passes ([`Dem::pair_pass`]) for
/// `n` particles: an eighth of them rounded up to a multiple of 1,024, within 1,024–4,096; the
/// blocks then split the pairs evenly ([`Dem::index_pairs`]). A function of `n` and the list
/// alone, so that every sum is thread-count independent. Why: a block should span a few cell
/// planes of the sorted particles, or most pairs reach past it (the bench's 32,000 spheres,
/// 1,333 per plane: 51 % of the pairs spill with 1,024 per block, 14 % with 4,096; 4,000
/// spheres with 1,024: 14 %), and its grains' totals (48 bytes each) should stay in the
/// 512 KiB L2 while its pairs stream by; eight blocks or more keep two threads busy.
fn block_len(n: usize) -> usize {
    n.div_ceil(8).next_multiple_of(1024).clamp(1024, 4096)
}

/// `v` cut at `bounds` (scaled by `per`: the slots per particle), one slice per block.
fn split_blocks<'a, T>(mut v: &'a mut [T], bounds: &[usize], per: usize) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(bounds.len().saturating_sub(1));
    for w in bounds.windows(2) {
        let (a, b) = std::mem::take(&mut v).split_at_mut((w[1] - w[0]) * per);
        out.push(a);
        v = b;
    }
    out
}

/// Material of a particle. `damp` is the model's damping parameter (ζ for `linear`, γ_n for
/// `hertz`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// kg/m³
    pub density: f64,
    pub kn: f64,
    pub kt: f64,
    pub damp: f64,
    pub mu: f64,
}

/// How a wall moves along its inward normal.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum WallMotion {
    Fixed,
    /// Prescribed normal velocity (m/s, positive into the particles).
    Velocity(f64),
    /// Servo: the wall velocity along its inward normal relaxes towards `v* = gain (σ A - P)`,
    /// where `P` is the normal force the particles exert on it and `A` its current area (3D) or
    /// length (2D): `v ← v + β (v* - v)` each step with `β = SERVO_RELAX`. The relaxation keeps
    /// the loop stable when `P` contains contact dashpot forces proportional to the wall speed
    /// (an unfiltered update oscillates step to step once `gain Σ c_n > 1`).
    Servo {
        stress: f64,
        gain: f64,
    },
}

/// A flat, axis-aligned wall `x_axis = pos`; particles lie on the side its inward normal points to
/// (`+e_axis` for a lower wall, `-e_axis` for an upper one).
#[derive(Clone, Debug, PartialEq)]
pub struct Wall<const D: usize> {
    pub axis: usize,
    pub upper: bool,
    pub pos: f64,
    pub motion: WallMotion,
    /// Current normal velocity (m/s, positive into the particles).
    pub vn: f64,
    /// In-plane (tangential) velocity of a sliding wall, m/s; its `axis` component is ignored.
    pub vt: [f64; D],
    /// Particle-wall friction coefficient (0: frictionless).
    pub mu: f64,
    /// A cylindrical wall instead of a plane: radius (m) and a point of its axis (the axis runs
    /// along `axis`; the point's `axis` component is ignored). Particles lie inside. It is
    /// fixed (`motion`, `vn`, `vt` are not used) and treated like a plane tangent at the contact
    /// (its concave curvature is not in the contact law; the GEM oedometer's cylinder is 30
    /// particle radii across, so the Hertz radius changes by ~3 %, a stated approximation).
    pub cylinder: Option<(f64, [f64; D])>,
    /// Material of the wall: a contact with a particle of material `a` takes the pair
    /// coefficients of (`material`, `a`) by [`mix`]; `None`: those of (`a`, `a`), a wall of the
    /// particle's own material.
    pub material: Option<u16>,
    /// Force the particles exert on the wall at the last force evaluation (N; N/m in 2D).
    pub force: [f64; D],
}

impl<const D: usize> Wall<D> {
    /// Inward normal of a plane wall.
    pub fn normal(&self) -> [f64; D] {
        let mut n = [0.0; D];
        n[self.axis] = if self.upper { -1.0 } else { 1.0 };
        n
    }

    /// Distance from `x` to the wall along the inward normal at the nearest wall point, and that
    /// normal.
    #[inline(always)]
    pub fn gap_normal(&self, x: &[f64; D]) -> (f64, [f64; D]) {
        match &self.cylinder {
            None => {
                let h = if self.upper {
                    self.pos - x[self.axis]
                } else {
                    x[self.axis] - self.pos
                };
                (h, self.normal())
            }
            Some((radius, c)) => {
                let mut rho = sub(x, c);
                rho[self.axis] = 0.0;
                let dist = dot(&rho, &rho).sqrt();
                let mut n = [0.0; D];
                if dist > 0.0 {
                    n = scale(&rho, -1.0 / dist);
                } else {
                    n[(self.axis + 1) % D] = 1.0;
                }
                (radius - dist, n)
            }
        }
    }
}

/// Relaxation factor of the servo-wall velocity per step (see [`WallMotion::Servo`]).
pub const SERVO_RELAX: f64 = 0.05;

/// One servo update (walls and driven groups): the velocity along the inward normal relaxes
/// towards `gain (σ A - P)`, `P` the normal force the particles push with.
pub fn servo_velocity(v: f64, gain: f64, target_force: f64, push: f64) -> f64 {
    v + SERVO_RELAX * (gain * (target_force - push) - v)
}

/// A servo on a driven group: its velocity along `axis` is controlled so that the particles push
/// it with `stress` times the cross-section of the (periodic) box normal to `axis`. `upper`:
/// the free particles lie below it (inward normal `-e_axis`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriveServo {
    pub axis: usize,
    pub upper: bool,
    /// Pa (3D), N/m (2D).
    pub stress: f64,
    /// m/(N·s)
    pub gain: f64,
    /// `Some(M)`: a Newtonian piston instead of the velocity servo — the group moves along `axis`
    /// as a rigid body of mass `M` (kg) under the particles' push `P` and the constant load
    /// `σ A`, `M du/dt = σ A - P` (`u` along the inward normal; `gain` unused). The load is
    /// conservative, so in a steady state its work and the piston's kinetic energy average to
    /// nothing and the mean push is exactly `σ A`. The velocity servo `u ∝ σ A - P` instead does
    /// net work `∝ gain var(P)` on the particles and lags behind a dilating flow.
    pub mass: Option<f64>,
}

/// A group of particles with prescribed translational velocity and zero spin ("frozen"
/// particles): the rough walls of the simple-shear cell (ch. 4.3.1) and an intruder held before
/// its release (ch. 3.4). Contact forces on them are computed as for any particle (with their own
/// masses in the dashpots) but not integrated; their sum is [`Drive::force`].
#[derive(Clone, Debug, PartialEq)]
pub struct Drive<const D: usize> {
    /// Prescribed velocity while driven (m/s); a servo sets its `axis` component.
    pub velocity: [f64; D],
    pub servo: Option<DriveServo>,
    /// Release: from this time on (s) the particles are free, starting with this velocity.
    pub release: Option<(f64, [f64; D])>,
    /// A one-particle group (an intruder) released with this impact speed (m/s): at the release
    /// it is moved along gravity to the height from which free fall brings it to the first
    /// particle on its path at that speed, `h = (v² - u0²) / (2 g)` with `u0` its release
    /// velocity along gravity (ch. 3.4: "accelerates to an impact velocity of approximately
    /// 2.4 m/s"). A settled bed's surface is not known before the run (it depends on round-off
    /// through the chaotic settling), so the height is fixed then.
    pub impact_speed: Option<f64>,
    pub released: bool,
    /// Contact force the other particles exert on the group at the last evaluation (gravity and
    /// background damping excluded).
    pub force: [f64; D],
}

impl<const D: usize> Drive<D> {
    /// A group moving with a constant velocity.
    pub fn moving(velocity: [f64; D]) -> Drive<D> {
        Drive {
            velocity,
            servo: None,
            release: None,
            impact_speed: None,
            released: false,
            force: [0.0; D],
        }
    }

    /// The prescribed velocity, `None` once released.
    pub fn active_velocity(&self) -> Option<[f64; D]> {
        (!self.released).then_some(self.velocity)
    }
}

/// What a failed step reports; the actor turns it into `ActorError::Unstable`.
pub type StepError = String;

/// One pair's contact outputs, written by the pair pass for the diagnostics (stress, per-contact
/// records, budgets, resultants); the step itself no longer reads them (session 15: the pair
/// pass sums into the grains, `Dem::pair_pass`).
///
/// One 64-byte record per pair, written past the caches (non-temporal stores). Session 14, when the
/// particle pass still gathered each record twice: one cache line per gather where three
/// arrays (force, `n × F_t`, half overlap) took three gave +4–8 % at 4,000 spheres; writing each
/// pair's share of its `j` into a second array in `j`'s order cost −10 % at 4,000 spheres and
/// −25 % at 32,000 (a scattered 64-byte store reads its line first).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct PairOut<const D: usize> {
    /// Force on `i` (`-f` on `j`).
    pub f: [f64; D],
    /// `n × F_t`: the torque on a body of the pair is `-(r - δ/2) n × F_t`.
    pub c: [f64; 3],
    /// Half overlap `δ/2` (0 when not touching). The contact
    /// point is the overlap midpoint, `r - δ/2` from each centre; that is the lever arm of the
    /// tangential force and of the rotational contact velocity, so the torques balance about the
    /// reported contact point (what eq. 2.5's moment rows assume) and a pair conserves angular
    /// momentum exactly. (LAMMPS `gran/hertz/history` uses the full radius; the difference is
    /// O(δ/r) and made GEM's noiseless inference from DEM records miss by ~1e-4.)
    pub h: f64,
}

impl<const D: usize> PairOut<D> {
    /// A pair not in contact.
    pub const ZERO: PairOut<D> = PairOut {
        f: [0.0; D],
        c: [0.0; 3],
        h: 0.0,
    };
}

/// The share of a pair's force and torque for its grain `j` when `j` lies in a later block of
/// the pair pass than `i` ([`Dem::pair_pass`]): `-f` and `-t` are added to `j`'s totals.
#[derive(Clone, Copy, Debug)]
struct Spill<const D: usize> {
    j: u32,
    f: [f64; D],
    /// `(r_j - δ/2) n × F_t`.
    t: [f64; 3],
}

/// The solver state. Fields are public for validation and diagnostics; change them only through
/// the methods while a run is going on.
#[derive(Clone)]
pub struct Dem<const D: usize> {
    pub id: Vec<u64>,
    pub x: Vec<[f64; D]>,
    pub v: Vec<[f64; D]>,
    pub w: Vec<[f64; 3]>,
    pub f: Vec<[f64; D]>,
    pub tq: Vec<[f64; 3]>,
    pub r: Vec<f64>,
    pub m: Vec<f64>,
    pub inv_m: Vec<f64>,
    pub inv_i: Vec<f64>,
    pub mat: Vec<u16>,
    /// Driven group of each particle: 0 free, `k` driven by `drives[k - 1]`.
    pub group: Vec<u8>,
    pub drives: Vec<Drive<D>>,
    /// Id of the intruder (ch. 3.4), if the configuration has one.
    pub intruder: Option<u64>,
    /// Simulated time (s), the sum of the steps taken.
    pub time: f64,

    pub model: Model,
    /// Clamp the total normal force at zero ([`crate::model::LimitDamping`]); off by default.
    pub limit_damping: bool,
    pub materials: Vec<Material>,
    coef: Vec<PairCoef>,
    pub walls: Vec<Wall<D>>,
    wall_coef: Vec<PairCoef>,
    /// Tangential history of particle-wall contacts, index `i * walls + w` (one slot per
    /// particle when there are no walls).
    pub wall_hist: Vec<[f64; D]>,
    /// Force on particle `i` from wall `w` at the last evaluation, index `i * walls + w`.
    pub wall_f: Vec<[f64; D]>,

    pub domain: Domain<D>,
    pub gravity: [f64; D],
    /// Background viscous damping rate (1/s): `F -= c m v`, `T -= c I ω`. A numerical device for
    /// quasi-static relaxation, 0 by default.
    pub global_damping: f64,
    /// Verlet skin (m).
    pub skin: f64,
    /// Overlap limit as a fraction of the smaller radius; beyond it a step is unstable.
    pub max_overlap: f64,
    /// Step as a fraction of the contact duration of the stiffest pair.
    pub dt_fraction: f64,
    /// Hertz: overlap (fraction of radius) at which the stiffness for the stable step is taken,
    /// unless a larger overlap is present.
    pub hertz_ref_overlap: f64,
    /// Reorder particles cell by cell at every neighbour-list rebuild (memory locality). Array
    /// indices then change over a run; `id` keeps each particle's identity.
    pub sort_particles: bool,

    pub pairs: PairList,
    /// Tangential history per pair of `pairs`.
    pub hist: Vec<[f64; D]>,
    /// Contact outputs of each pair at the last evaluation ([`PairOut`]; zero when not touching),
    /// written by the steps run with [`Dem::write_records`] on; [`Dem::records_current`] says
    /// whether they belong to the last force evaluation.
    pub out: Vec<PairOut<D>>,
    /// Whether the pair pass writes the contact records `out` (default true). The step itself
    /// never reads them (the forces are summed into the grains as the contacts are evaluated),
    /// only diagnostics do, so a caller that samples them at chosen steps (the actors: the last
    /// sub-step of a window) turns this off for the others, as LAMMPS computes per-contact
    /// output only when a compute asks. Saves 64 streamed bytes per list pair and step:
    /// +4 % at 4,000 spheres on one thread (session 16, `dem_profile`).
    pub write_records: bool,
    /// Whether `out` was written by the last force evaluation.
    records_current: bool,
    /// Image code ([`Domain::image_code`]) of each pair's separation `x_i - x_j`, fixed between
    /// neighbour-list builds: positions are wrapped only by [`Dem::rebuild`], and a pair's
    /// minimum image cannot change while its grains move less than the skin (a pair it could
    /// change for is farther apart than the list's range either way, since a periodic box is
    /// at least twice the range). Saves the pair pass the comparisons of `min_image`.
    images: Vec<u8>,
    /// `[m_eff, R_eff]` of each pair, `1 / (1/m_i + 1/m_j)` and `r_i r_j / (r_i + r_j)`, set with
    /// the list (masses and radii change only with it: sorting, restore), so that the pair pass
    /// does not divide for them every step.
    pair_const: Vec<[f64; 2]>,
    /// The first particle of each block and one past the last ([`Dem::index_pairs`]), and the
    /// first pair of each block's rows and one past the last.
    block_first: Vec<usize>,
    block_start: Vec<usize>,
    /// `spill[s][t]`: the shares block `s`'s pairs hand to block `t > s` at the last evaluation.
    spill: Vec<Vec<Vec<Spill<D>>>>,
    skin_state: Skin<D>,
    /// Largest overlap (m) at the last force evaluation.
    pub max_delta: f64,
    pub steps: u64,
    pub rebuilds: u64,
}

/// Read-only particle arrays, shared by the passes.
struct View<'a, const D: usize> {
    x: &'a [[f64; D]],
    v: &'a [[f64; D]],
    w: &'a [[f64; 3]],
    r: &'a [f64],
    mat: &'a [u16],
}

/// One particle of an initial configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct ParticleInit<const D: usize> {
    pub x: [f64; D],
    pub v: [f64; D],
    pub w: [f64; 3],
    pub r: f64,
    pub mat: u16,
}

/// Everything needed to build a solver (already validated by the config layer).
#[derive(Clone, Debug)]
pub struct Setup<const D: usize> {
    pub model: Model,
    /// See [`Dem::limit_damping`].
    pub limit_damping: bool,
    pub materials: Vec<Material>,
    pub particles: Vec<ParticleInit<D>>,
    pub walls: Vec<Wall<D>>,
    pub domain: Domain<D>,
    pub gravity: [f64; D],
    pub global_damping: f64,
    /// Skin as a fraction of the largest diameter.
    pub skin_fraction: f64,
    pub max_overlap: f64,
    pub dt_fraction: f64,
    pub hertz_ref_overlap: f64,
    /// See [`Dem::sort_particles`].
    pub sort_particles: bool,
    /// Driven group per particle (empty: all free); see [`Dem::group`].
    pub group: Vec<u8>,
    pub drives: Vec<Drive<D>>,
    /// Id (index in `particles`) of the intruder.
    pub intruder: Option<u64>,
}

impl<const D: usize> Setup<D> {
    pub fn new(model: Model, materials: Vec<Material>, domain: Domain<D>) -> Setup<D> {
        Setup {
            model,
            limit_damping: false,
            materials,
            particles: Vec::new(),
            walls: Vec::new(),
            domain,
            gravity: [0.0; D],
            global_damping: 0.0,
            skin_fraction: 0.1,
            max_overlap: 0.1,
            dt_fraction: 0.05,
            hertz_ref_overlap: 0.01,
            sort_particles: false,
            group: Vec::new(),
            drives: Vec::new(),
            intruder: None,
        }
    }
}

/// Mixing rule for two materials (identity for equal materials): stiffnesses by the harmonic
/// mean, damping and friction by the arithmetic mean.
///
/// The harmonic mean is the series rule of contact elasticity: a material's `kn` is the stiffness
/// of a contact with its own kind, `k_aa = c E_a / (2 (1 - ν_a²))` with `c = 4/3` (Hertz) or `π/4`
/// (2D linear, [`crate::config`]), and the contact modulus of unlike grains,
/// `1/E* = (1 - ν_a²)/E_a + (1 - ν_b²)/E_b`, gives `k_ab = c E* = 2 k_aa k_bb / (k_aa + k_bb)`.
/// A rigid body (steel on rubber) thus meets a soft grain with twice the soft pair's stiffness.
pub fn mix(a: &Material, b: &Material) -> PairCoef {
    let h = |x: f64, y: f64| {
        if x + y > 0.0 {
            2.0 * x * y / (x + y)
        } else {
            0.0
        }
    };
    PairCoef {
        kn: h(a.kn, b.kn),
        kt: h(a.kt, b.kt),
        damp: 0.5 * (a.damp + b.damp),
        mu: 0.5 * (a.mu + b.mu),
    }
}

/// Pair coefficients of a wall with each material (index `wall * materials + a`).
fn wall_coefficients<const D: usize>(walls: &[Wall<D>], mats: &[Material]) -> Vec<PairCoef> {
    let mut out = Vec::with_capacity(walls.len() * mats.len());
    for wl in walls {
        for a in mats {
            let other = wl.material.and_then(|k| mats.get(k as usize)).unwrap_or(a);
            out.push(PairCoef {
                mu: wl.mu,
                ..mix(other, a)
            });
        }
    }
    out
}

/// Mass and inverse moment of inertia of a disk per unit thickness (D = 2) or a sphere (D = 3).
pub fn mass_and_inv_inertia<const D: usize>(density: f64, r: f64) -> (f64, f64) {
    let pi = std::f64::consts::PI;
    if D == 2 {
        let m = density * pi * r * r;
        (m, 1.0 / (0.5 * m * r * r))
    } else {
        let m = density * 4.0 / 3.0 * pi * r * r * r;
        (m, 1.0 / (0.4 * m * r * r))
    }
}

impl<const D: usize> Dem<D> {
    /// Builds the solver and evaluates the initial forces.
    pub fn new(s: Setup<D>) -> Result<Dem<D>, StepError> {
        let n = s.particles.len();
        let nm = s.materials.len();
        let mut coef = Vec::with_capacity(nm * nm);
        for a in &s.materials {
            for b in &s.materials {
                coef.push(mix(a, b));
            }
        }
        let wall_coef = wall_coefficients(&s.walls, &s.materials);
        let mut d = Dem {
            id: (0..n as u64).collect(),
            x: s.particles.iter().map(|p| p.x).collect(),
            v: s.particles.iter().map(|p| p.v).collect(),
            w: s.particles
                .iter()
                .map(|p| if D == 2 { [0.0, 0.0, p.w[2]] } else { p.w })
                .collect(),
            f: vec![[0.0; D]; n],
            tq: vec![[0.0; 3]; n],
            r: s.particles.iter().map(|p| p.r).collect(),
            m: Vec::with_capacity(n),
            inv_m: Vec::with_capacity(n),
            inv_i: Vec::with_capacity(n),
            mat: s.particles.iter().map(|p| p.mat).collect(),
            group: if s.group.is_empty() {
                vec![0; n]
            } else {
                s.group.clone()
            },
            drives: s.drives.clone(),
            intruder: s.intruder,
            time: 0.0,
            model: s.model,
            limit_damping: s.limit_damping,
            materials: s.materials.clone(),
            coef,
            // at least one slot per particle so the chunked passes zip evenly without walls
            wall_hist: vec![[0.0; D]; n * s.walls.len().max(1)],
            wall_f: vec![[0.0; D]; n * s.walls.len().max(1)],
            walls: s.walls,
            wall_coef,
            domain: s.domain,
            gravity: s.gravity,
            global_damping: s.global_damping,
            skin: 0.0,
            max_overlap: s.max_overlap,
            dt_fraction: s.dt_fraction,
            hertz_ref_overlap: s.hertz_ref_overlap,
            sort_particles: s.sort_particles,
            pairs: PairList::default(),
            hist: Vec::new(),
            out: Vec::new(),
            write_records: true,
            records_current: true,
            images: Vec::new(),
            pair_const: Vec::new(),
            block_first: vec![0, n],
            block_start: vec![0, 0],
            spill: Vec::new(),
            skin_state: Skin::default(),
            max_delta: 0.0,
            steps: 0,
            rebuilds: 0,
        };
        if d.group.len() != n
            || d.group.iter().any(|&g| g as usize > d.drives.len())
            || d.drives.len() > u8::MAX as usize
        {
            return Err("driven-group index out of range".into());
        }
        for p in &s.particles {
            let mat = s
                .materials
                .get(p.mat as usize)
                .ok_or_else(|| format!("material index {} out of range", p.mat))?;
            let (m, ii) = mass_and_inv_inertia::<D>(mat.density, p.r);
            d.m.push(m);
            d.inv_m.push(1.0 / m);
            d.inv_i.push(ii);
        }
        let rmax = d.r.iter().cloned().fold(0.0, f64::max);
        d.skin = s.skin_fraction * 2.0 * rmax;
        d.apply_releases(0.0);
        d.rebuild()?;
        d.compute_forces(0.0)?;
        Ok(d)
    }

    /// Recomputes the pair coefficient tables after `materials` or a wall's `mu` changed.
    pub fn refresh_coefficients(&mut self) {
        self.coef.clear();
        for a in &self.materials {
            for b in &self.materials {
                self.coef.push(mix(a, b));
            }
        }
        self.wall_coef = wall_coefficients(&self.walls, &self.materials);
    }

    /// Approximate heap bytes held per particle (particle arrays, pair arrays; the spilled
    /// shares, about a seventh of the pairs, not counted).
    pub fn bytes_per_particle(&self) -> f64 {
        use std::mem::size_of;
        let n = self.len().max(1) as f64;
        let per_particle = 4 * size_of::<[f64; D]>() // x, v, f, x_ref
            + 2 * size_of::<[f64; 3]>() // w, tq
            + 4 * size_of::<f64>() // r, m, inv_m, inv_i
            + size_of::<u16>() + size_of::<u64>() // mat, id
            + 2 * self.walls.len().max(1) * size_of::<[f64; D]>(); // wall_hist, wall_f
        let per_pair = 2 * size_of::<u32>() // i, j
            + size_of::<[f64; D]>() + size_of::<PairOut<D>>() // hist, out
            + size_of::<u8>() + size_of::<[f64; 2]>(); // images, pair_const
        (per_particle as f64 * n + per_pair as f64 * self.pairs.len() as f64) / n
    }

    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Rebuilds the neighbour list, keeping the tangential history of pairs present in both lists.
    pub fn rebuild(&mut self) -> Result<(), StepError> {
        let dom = self.domain;
        for x in self.x.iter_mut() {
            dom.wrap(x);
        }
        let rmax = self.r.iter().cloned().fold(0.0, f64::max);
        let skin = self.skin;
        let range = 2.0 * rmax + skin;
        if self.sort_particles && self.x.len() > 1 {
            let order = cell_order(&dom, &self.x, range).map_err(|e| e.to_string())?;
            self.permute(&order);
        }
        let r = &self.r;
        let new = if self.x.len() < 2 {
            PairList::default()
        } else {
            build_half_list(&dom, &self.x, range, |i, j, d| {
                let c = r[i] + r[j] + skin;
                dot(d, d) < c * c
            })
            .map_err(|e| e.to_string())?
        };
        // Carry history: both lists are sorted by (i, j).
        let mut hist = vec![[0.0; D]; new.len()];
        let (mut a, mut b) = (0usize, 0usize);
        let old = &self.pairs;
        while a < old.len() && b < new.len() {
            let ka = ((old.i[a] as u64) << 32) | old.j[a] as u64;
            let kb = ((new.i[b] as u64) << 32) | new.j[b] as u64;
            match ka.cmp(&kb) {
                std::cmp::Ordering::Less => a += 1,
                std::cmp::Ordering::Greater => b += 1,
                std::cmp::Ordering::Equal => {
                    hist[b] = self.hist[a];
                    a += 1;
                    b += 1;
                }
            }
        }
        self.pairs = new;
        self.hist = hist;
        self.out = vec![PairOut::ZERO; self.pairs.len()];
        self.index_pairs();
        self.skin_state.record(&self.x);
        self.rebuilds += 1;
        Ok(())
    }

    /// Reorders particles: new index `k` holds old particle `order[k]`. Pair histories are
    /// renumbered (a pair whose order flips negates its `Δs`, which is `i`'s displacement
    /// relative to `j`) and re-sorted, so the next rebuild carries them as usual.
    fn permute(&mut self, order: &[u32]) {
        fn apply<T: Copy>(v: &mut Vec<T>, order: &[u32]) {
            let old = std::mem::take(v);
            *v = order.iter().map(|&o| old[o as usize]).collect();
        }
        let n = self.x.len();
        if order.len() != n {
            return;
        }
        apply(&mut self.id, order);
        apply(&mut self.x, order);
        apply(&mut self.v, order);
        apply(&mut self.w, order);
        apply(&mut self.f, order);
        apply(&mut self.tq, order);
        apply(&mut self.r, order);
        apply(&mut self.m, order);
        apply(&mut self.inv_m, order);
        apply(&mut self.inv_i, order);
        apply(&mut self.mat, order);
        apply(&mut self.group, order);
        let slots = self.walls.len().max(1);
        for v in [&mut self.wall_hist, &mut self.wall_f] {
            let old = std::mem::take(v);
            *v = order
                .iter()
                .flat_map(|&o| {
                    old[o as usize * slots..(o as usize + 1) * slots]
                        .iter()
                        .copied()
                })
                .collect();
        }
        let mut inv = vec![0u32; n];
        for (k, &o) in order.iter().enumerate() {
            inv[o as usize] = k as u32;
        }
        let mut pairs: Vec<(u64, [f64; D])> = self
            .pairs
            .i
            .iter()
            .zip(&self.pairs.j)
            .zip(&self.hist)
            .map(|((&i, &j), h)| {
                let (a, b) = (inv[i as usize], inv[j as usize]);
                if a < b {
                    (((a as u64) << 32) | b as u64, *h)
                } else {
                    (((b as u64) << 32) | a as u64, scale(h, -1.0))
                }
            })
            .collect();
        pairs.sort_unstable_by_key(|p| p.0);
        self.pairs.i = pairs.iter().map(|p| (p.0 >> 32) as u32).collect();
        self.pairs.j = pairs.iter().map(|p| p.0 as u32).collect();
        self.hist = pairs.into_iter().map(|p| p.1).collect();
    }

    /// What the pair and particle passes need of a new list: each pair's image code and
    /// `[m_eff, R_eff]`, the block size and where each block's rows begin, and a spill bucket
    /// per pair of blocks.
    fn index_pairs(&mut self) {
        let dom = self.domain;
        self.images = (self.pairs.i.iter().zip(&self.pairs.j))
            .map(|(&i, &j)| dom.image_code(&sub(&self.x[i as usize], &self.x[j as usize])))
            .collect();
        let (r, inv_m) = (&self.r, &self.inv_m);
        self.pair_const = (self.pairs.i.iter().zip(&self.pairs.j))
            .map(|(&i, &j)| {
                let (i, j) = (i as usize, j as usize);
                [1.0 / (inv_m[i] + inv_m[j]), r[i] * r[j] / (r[i] + r[j])]
            })
            .collect();
        // `n / block_len(n)` blocks (at least one), cut where the pairs split evenly: the first
        // rows carry the periodic wrap-around pairs too (a quarter more than the last rows at
        // 4,000 spheres in four blocks), which cut evenly by particles kept one of two threads
        // waiting.
        let n = self.x.len();
        let nb = n.div_ceil(block_len(n)).max(1);
        let pi = &self.pairs.i;
        let np = pi.len();
        let mut first: Vec<usize> = (0..=nb)
            .map(|b| match b {
                0 => 0,
                _ if b == nb => n,
                _ if np == 0 => b * n / nb,
                _ => pi[b * np / nb] as usize,
            })
            .collect();
        for b in 1..=nb {
            first[b] = first[b].max(first[b - 1]);
        }
        self.block_start = first
            .iter()
            .map(|&f| pi.partition_point(|&i| (i as usize) < f))
            .collect();
        self.block_first = first;
        self.spill.resize_with(nb, Vec::new);
        for row in self.spill.iter_mut() {
            row.resize_with(nb, Vec::new);
        }
    }

    /// Evaluates all forces and torques at the current positions and (half-step) velocities.
    /// `dt` is the step the tangential histories advance by (0 at initialisation).
    pub fn compute_forces(&mut self, dt: f64) -> Result<(), StepError> {
        self.forces_and_kick(dt, 0.0)
    }

    /// [`Dem::compute_forces`] followed by the closing half kick `v += h F/m`, `ω += h T/I`.
    fn forces_and_kick(&mut self, dt: f64, h: f64) -> Result<(), StepError> {
        let stamp = timing::start();
        let ratio = with_law!(self.model, self.limit_damping, |law| self
            .pair_pass(law, dt));
        timing::region(Region::Pair, stamp);
        let stamp = timing::start();
        let driven = self.driven_velocities();
        let wall_sum = with_law!(self.model, self.limit_damping, |law| self
            .particle_pass(law, dt, h, &driven));
        timing::region(Region::Particle, stamp);
        let (wratio, wall_forces, bad) = wall_sum;
        for (wl, fw) in self.walls.iter_mut().zip(wall_forces) {
            wl.force = fw;
        }
        self.update_drive_forces();
        let ratio = ratio.max(wratio);
        if bad.is_some() || ratio.is_nan() {
            let i = bad.unwrap_or(0);
            return Err(non_finite(i, self.steps));
        }
        if ratio > self.max_overlap {
            return Err(format!(
                "overlap of {:.4} radii exceeds the limit of {} (step {}); reduce the step or raise `max_overlap`",
                ratio, self.max_overlap, self.steps
            ));
        }
        Ok(())
    }

    /// Pair pass over the particle blocks ([`Dem::index_pairs`]; a block owns the pairs of its
    /// rows, the list being sorted by `i`): evaluates the contacts, writes their records and sums
    /// each pair's force and torque into its grains' totals, `self.f` and `self.tq`, which it
    /// starts at `m g` and zero. A pair whose `j` lies in a later block (`j > i` always) hands
    /// `j`'s share to that block as a [`Spill`], which the particle pass adds. Every sum runs in
    /// an order fixed by the list and the blocks, never by the thread count; with one block (up
    /// to 1,024 particles) it is the order of the session-14 gather (gravity, then the pairs in
    /// list order), so small systems give the same bits as before.
    ///
    /// Why (issue 3, session 15): the particle pass used to read every pair's record twice, half
    /// of the reads scattered (121 bytes per pair in all, against LAMMPS's about 32); summing in
    /// the pair pass drops those reads and the incidence lists (755 bytes per particle instead of
    /// 797). Measured on the 2-vCPU Zen 1 kind, the bench's packing, one thread, eight
    /// interleaved rounds: +4–5 % at 32,000 spheres (geometric mean of adjacent-run ratios), level
    /// at 4,000 (the records stay in cache there). Returns the largest overlap / smaller radius
    /// (NaN if any was NaN).
    fn pair_pass<L: ContactLaw>(&mut self, law: L, dt: f64) -> f64 {
        let view = View {
            x: &self.x,
            v: &self.v,
            w: &self.w,
            r: &self.r,
            mat: &self.mat,
        };
        let coef = &self.coef;
        let nm = self.materials.len();
        let pi = &self.pairs.i;
        let pj = &self.pairs.j;
        let (images, table) = (&self.images, &self.domain.image_table());
        let pair_const = &self.pair_const;
        let (m, g) = (&self.m, self.gravity);
        let rec = self.write_records;
        let (starts, first) = (&self.block_start, &self.block_first);
        let hs = split_blocks(&mut self.hist, starts, 1);
        let os = split_blocks(&mut self.out, starts, 1);
        let items: Vec<_> = split_blocks(&mut self.f, first, 1)
            .into_iter()
            .zip(split_blocks(&mut self.tq, first, 1))
            .zip(hs.into_iter().zip(os))
            .zip(self.spill.iter_mut())
            .collect();
        // one scratch batch per thread rather than per block (it is 20 kB to zero)
        let (ratio, dmax) = team::map_init(
            items,
            || Batch::<D>::new(coef, nm),
            |b, blk, (((fs, ts), (hs, os)), spill)| {
                let stamp = timing::start();
                let (base, pbase) = (first[blk], starts[blk]);
                for (k, (f, t)) in fs.iter_mut().zip(ts.iter_mut()).enumerate() {
                    *f = scale(&g, m[base + k]);
                    *t = [0.0; 3];
                }
                for s in spill.iter_mut() {
                    s.clear();
                }
                let mut worst = 0.0f64;
                let mut dmax = 0.0f64;
                let mut nan = false;
                for s0 in (0..hs.len()).step_by(BATCH) {
                    let s1 = (s0 + BATCH).min(hs.len());
                    let (bi, bj) = (&pi[pbase + s0..pbase + s1], &pj[pbase + s0..pbase + s1]);
                    let (q, d, bad, nc) = pair_batch(
                        law,
                        &view,
                        coef,
                        nm,
                        bi,
                        bj,
                        &images[pbase + s0..pbase + s1],
                        table,
                        &pair_const[pbase + s0..pbase + s1],
                        dt,
                        &mut hs[s0..s1],
                        &mut os[s0..s1],
                        rec,
                        b,
                    );
                    // the contacts' shares, in pair order, added where they belong
                    for (c, &k) in b.at[..nc].iter().enumerate() {
                        let (i, j) = (bi[k] as usize, bj[k] as usize);
                        let (f, cr) = (get(&b.fo, c), get(&b.co, c));
                        let (li, lj) = (b.li[c], b.lj[c]);
                        let a = i - base;
                        fs[a] = add(&fs[a], &f);
                        for e in 0..3 {
                            ts[a][e] -= li * cr[e];
                        }
                        if j - base < fs.len() {
                            let a = j - base;
                            fs[a] = sub(&fs[a], &f);
                            for c in 0..3 {
                                ts[a][c] -= lj * cr[c];
                            }
                        } else {
                            let to = first.partition_point(|&f| f <= j) - 1;
                            spill[to].push(Spill {
                                j: j as u32,
                                f,
                                t: [lj * cr[0], lj * cr[1], lj * cr[2]],
                            });
                        }
                    }
                    nan |= bad;
                    worst = worst.max(q);
                    dmax = dmax.max(d);
                }
                store_fence();
                timing::block(Region::Pair, blk, stamp);
                (if nan { f64::NAN } else { worst }, dmax)
            },
        )
        .into_iter()
        .fold((0.0f64, 0.0f64), |a, b| (nan_max(a.0, b.0), a.1.max(b.1)));
        self.max_delta = dmax;
        self.records_current = rec;
        ratio
    }

    /// Whether the contact records `out` belong to the last force evaluation (false after a
    /// step run with [`Dem::write_records`] off; true after [`Dem::set_state`], which restores
    /// the records a snapshot holds).
    pub fn records_current(&self) -> bool {
        self.records_current
    }

    /// Particle pass: adds the pair shares spilled from earlier blocks ([`Dem::pair_pass`]),
    /// walls and damping to the totals, checks them and kicks. Returns the largest
    /// wall overlap ratio, the force on each wall, and the first particle with a non-finite value.
    #[allow(clippy::type_complexity)]
    fn particle_pass<L: ContactLaw>(
        &mut self,
        law: L,
        dt: f64,
        h: f64,
        driven: &[Option<[f64; D]>],
    ) -> (f64, Vec<[f64; D]>, Option<usize>) {
        let group = &self.group;
        let nw = self.walls.len();
        let nm = self.materials.len();
        let walls = &self.walls;
        let wall_coef = &self.wall_coef;
        let (x, r, m, inv_m, inv_i, mat) = (
            &self.x,
            &self.r,
            &self.m,
            &self.inv_m,
            &self.inv_i,
            &self.mat,
        );
        let (spill, first) = (&self.spill, &self.block_first);
        let slots = nw.max(1);
        let c = self.global_damping;
        let items: Vec<_> = split_blocks(&mut self.f, first, 1)
            .into_iter()
            .zip(split_blocks(&mut self.tq, first, 1))
            .zip(split_blocks(&mut self.wall_hist, first, slots))
            .zip(split_blocks(&mut self.wall_f, first, slots))
            .zip(split_blocks(&mut self.v, first, 1))
            .zip(split_blocks(&mut self.w, first, 1))
            .collect();
        let partials: Vec<(f64, f64, Vec<[f64; D]>, Option<usize>)> =
            team::map(items, |ch, (((((fs, ts), whs), wfs), vs), ws)| {
                let stamp = timing::start();
                let base = first[ch];
                let mut wsum = vec![[0.0; D]; nw];
                let mut worst = 0.0f64;
                let mut dmax = 0.0f64;
                let mut bad = None;
                // the shares of this block's grains from pairs of earlier blocks, in block order
                for row in &spill[..ch] {
                    for sp in &row[ch] {
                        let k = sp.j as usize - base;
                        fs[k] = sub(&fs[k], &sp.f);
                        for a in 0..3 {
                            ts[k][a] -= sp.t[a];
                        }
                    }
                }
                for k in 0..fs.len() {
                    let i = base + k;
                    let mut f = fs[k];
                    let mut t = ts[k];
                    for (wi, wl) in walls.iter().enumerate() {
                        let cf = &wall_coef[wi * nm + mat[i] as usize];
                        let (fw, tw, q) = wall_kernel(
                            law,
                            wl,
                            cf,
                            &x[i],
                            &vs[k],
                            &ws[k],
                            r[i],
                            m[i],
                            dt,
                            &mut whs[k * nw + wi],
                        );
                        wfs[k * nw + wi] = fw;
                        f = add(&f, &fw);
                        for a in 0..3 {
                            t[a] += tw[a];
                        }
                        wsum[wi] = sub(&wsum[wi], &fw);
                        worst = worst.max(q);
                        dmax = dmax.max(q * r[i]);
                    }
                    if c > 0.0 {
                        f = axpy(&f, -c * m[i], &vs[k]);
                        let ii = 1.0 / inv_i[i];
                        for a in 0..3 {
                            t[a] -= c * ii * ws[k][a];
                        }
                    }
                    if bad.is_none()
                        && (f.iter().any(|a| !a.is_finite())
                            || t.iter().any(|a| !a.is_finite())
                            || x[i].iter().any(|a| !a.is_finite()))
                    {
                        bad = Some(i);
                    }
                    if D == 2 {
                        t = [0.0, 0.0, t[2]];
                    }
                    fs[k] = f;
                    ts[k] = t;
                    // closing half kick of velocity Verlet, fused into this pass
                    if h != 0.0 && driven[group[i] as usize].is_none() {
                        vs[k] = axpy(&vs[k], h * inv_m[i], &f);
                        for a in 0..3 {
                            ws[k][a] += h * inv_i[i] * t[a];
                        }
                    }
                }
                timing::block(Region::Particle, ch, stamp);
                (worst, dmax, wsum, bad)
            });
        let mut worst = 0.0f64;
        let mut total = vec![[0.0; D]; nw];
        let mut bad = None;
        for (q, dm, ws, b) in partials {
            worst = nan_max(worst, q);
            self.max_delta = self.max_delta.max(dm);
            for (t, s) in total.iter_mut().zip(&ws) {
                *t = add(t, s);
            }
            if bad.is_none() {
                bad = b;
            }
        }
        (worst, total, bad)
    }

    /// [`Dem::step`] writing the contact records or not (`record`), [`Dem::write_records`] left
    /// as it was: how the actors step a window, recording at its last sub-step only.
    pub fn step_recording(&mut self, dt: f64, record: bool) -> Result<(), StepError> {
        let keep = std::mem::replace(&mut self.write_records, record);
        let r = self.step(dt);
        self.write_records = keep;
        r
    }

    /// Advances one velocity-Verlet step of `dt` seconds.
    pub fn step(&mut self, dt: f64) -> Result<(), StepError> {
        let step_stamp = timing::start();
        self.apply_releases(0.5 * dt);
        let h = 0.5 * dt;
        let dom = self.domain;
        let driven = self.driven_velocities();
        let (inv_m, inv_i, f, tq) = (&self.inv_m, &self.inv_i, &self.f, &self.tq);
        let (group, driven) = (&self.group, &driven);
        let x_ref = &self.skin_state.x_ref;
        let track = x_ref.len() == self.x.len();
        // opening half kick and drift, with the largest squared displacement since the last
        // neighbour-list build (NaN-propagating)
        let bounds = self.drift_blocks();
        let items: Vec<_> = split_blocks(&mut self.x, &bounds, 1)
            .into_iter()
            .zip(split_blocks(&mut self.v, &bounds, 1))
            .zip(split_blocks(&mut self.w, &bounds, 1))
            .collect();
        let moved2 = team::map(items, |ch, ((xs, vs), ws)| {
            let stamp = timing::start();
            let base = bounds[ch];
            let mut worst = 0.0f64;
            for k in 0..xs.len() {
                let i = base + k;
                if let Some(vd) = driven[group[i] as usize] {
                    vs[k] = vd;
                    ws[k] = [0.0; 3];
                } else {
                    vs[k] = axpy(&vs[k], h * inv_m[i], &f[i]);
                    for a in 0..3 {
                        ws[k][a] += h * inv_i[i] * tq[i][a];
                    }
                }
                xs[k] = axpy(&xs[k], dt, &vs[k]);
                if track {
                    let mut d = sub(&xs[k], &x_ref[i]);
                    dom.min_image(&mut d);
                    let d2 = dot(&d, &d);
                    worst = nan_max(worst, d2);
                }
            }
            timing::block(Region::Drift, ch, stamp);
            worst
        })
        .into_iter()
        .fold(0.0, nan_max);
        for wl in self.walls.iter_mut() {
            let sgn = if wl.upper { -1.0 } else { 1.0 };
            wl.pos += sgn * wl.vn * dt;
        }
        if moved2.is_nan() {
            let i = (0..self.len())
                .find(|&i| self.x[i].iter().chain(&self.v[i]).any(|a| !a.is_finite()))
                .unwrap_or(0);
            return Err(non_finite(i, self.steps));
        }
        let half_skin = 0.5 * self.skin;
        timing::region(Region::Drift, step_stamp);
        if !track || moved2 > half_skin * half_skin {
            let stamp = timing::start();
            self.rebuild()?;
            timing::region(Region::Rebuild, stamp);
        }
        self.forces_and_kick(dt, h)?;
        self.update_servos(dt);
        self.steps += 1;
        self.time += dt;
        timing::region(Region::Step, step_stamp);
        Ok(())
    }

    /// Where the drift's blocks begin (and the last ends): the pair blocks' rows
    /// ([`Dem::index_pairs`]) while they cover the particles, so that each thread kicks and moves
    /// the grains whose forces it summed and will sum again (on two threads of the bench's 4,000
    /// spheres, 1,024-particle chunks handed about 200 grains per step from one core's cache to
    /// the other's and back); [`PCHUNK`]-particle chunks before the first list. Either way a
    /// function of the list alone, and the drift's one reduction, a maximum, does not depend on
    /// the cut.
    fn drift_blocks(&self) -> Vec<usize> {
        let n = self.x.len();
        if self.block_first.len() >= 2 && self.block_first.last() == Some(&n) {
            return self.block_first.clone();
        }
        (0..n).step_by(PCHUNK).chain(std::iter::once(n)).collect()
    }

    /// Prescribed velocity per group index (`[0]`, the free particles, is `None`).
    fn driven_velocities(&self) -> Vec<Option<[f64; D]>> {
        std::iter::once(None)
            .chain(self.drives.iter().map(|d| d.active_velocity()))
            .collect()
    }

    /// Releases the groups whose release time has come (within `slack` seconds, half a step, so
    /// that a release on a step boundary is not missed by round-off in the summed time): their
    /// particles become free with the release velocity.
    fn apply_releases(&mut self, slack: f64) {
        for k in 0..self.drives.len() {
            let Some((t, v)) = self.drives[k].release else {
                continue;
            };
            if self.drives[k].released || self.time + slack < t {
                continue;
            }
            self.drives[k].released = true;
            let mut members = Vec::new();
            for i in 0..self.len() {
                if self.group[i] as usize == k + 1 {
                    self.v[i] = v;
                    self.w[i] = [0.0; 3];
                    members.push(i);
                }
            }
            if let (Some(speed), [i]) = (self.drives[k].impact_speed, members.as_slice()) {
                self.place_for_impact(*i, speed);
            }
        }
    }

    /// Moves particle `i` along gravity so that free fall from its velocity brings it to the
    /// first particle on its path at `speed` (see [`Drive::impact_speed`]). No particle on the
    /// path, no gravity, or a release already faster than `speed`: unchanged.
    fn place_for_impact(&mut self, i: usize, speed: f64) {
        let g = crate::geom::norm(&self.gravity);
        if g == 0.0 {
            return;
        }
        let gh = scale(&self.gravity, 1.0 / g);
        let u0 = dot(&self.v[i], &gh);
        let h = (speed * speed - u0 * u0) / (2.0 * g);
        if h < 0.0 {
            return;
        }
        let mut first = f64::INFINITY;
        for j in 0..self.len() {
            if j == i {
                continue;
            }
            let p = self.separation(j, i);
            let a = dot(&p, &gh);
            let b2 = dot(&p, &p) - a * a;
            let c = self.r[i] + self.r[j];
            if a > 0.0 && b2 < c * c {
                first = first.min(a - (c * c - b2).sqrt());
            }
        }
        if first.is_finite() {
            self.x[i] = axpy(&self.x[i], first - h, &gh);
        }
    }

    /// Sums the contact force on each driven group (serial, in index order).
    fn update_drive_forces(&mut self) {
        if self.drives.is_empty() {
            return;
        }
        let mut sum = vec![[0.0; D]; self.drives.len()];
        for i in 0..self.len() {
            let g = self.group[i] as usize;
            if g == 0 {
                continue;
            }
            sum[g - 1] = add(&sum[g - 1], &self.contact_force(i));
        }
        for (d, f) in self.drives.iter_mut().zip(sum) {
            d.force = f;
        }
    }

    /// Contact force on particle `i` at the last evaluation (gravity and background damping
    /// removed from the total force).
    pub fn contact_force(&self, i: usize) -> [f64; D] {
        let fc = axpy(&self.f[i], -self.m[i], &self.gravity);
        axpy(&fc, self.global_damping * self.m[i], &self.v[i])
    }

    /// Centre-of-mass acceleration of particle `i`: `F/m`, zero while it is driven.
    pub fn acceleration(&self, i: usize) -> [f64; D] {
        if self.is_driven(i) {
            [0.0; D]
        } else {
            scale(&self.f[i], self.inv_m[i])
        }
    }

    /// Whether particle `i` moves with a prescribed velocity now.
    pub fn is_driven(&self, i: usize) -> bool {
        let g = self.group[i] as usize;
        g > 0 && !self.drives[g - 1].released
    }

    /// Array index of the particle with id `id` (O(N): indices change when particles are sorted).
    pub fn index_of(&self, id: u64) -> Option<usize> {
        self.id.iter().position(|&k| k == id)
    }

    /// Area (3D) or length (2D) of a wall: the product of the domain's extents along the other
    /// axes, taken between walls where an axis has two.
    ///
    /// Inside a cylindrical wall whose axis is the wall's normal (the oedometer cell of ch. 6.2.1)
    /// the area is the cylinder's cross-section `π r²`, not the bounding box's.
    pub fn wall_area(&self, wi: usize) -> f64 {
        let axis = self.walls[wi].axis;
        if let Some((r, _)) = self.walls[wi].cylinder {
            // The cylinder's own lateral surface.
            return 2.0 * std::f64::consts::PI * r * self.extent(axis);
        }
        if let Some(r) = self.cylinder_radius(axis) {
            return std::f64::consts::PI * r * r;
        }
        (0..D)
            .filter(|&k| k != axis)
            .map(|k| self.extent(k))
            .product()
    }

    /// Radius of a cylindrical wall around `axis`, if there is one.
    fn cylinder_radius(&self, axis: usize) -> Option<f64> {
        self.walls
            .iter()
            .filter(|w| w.axis == axis)
            .find_map(|w| w.cylinder.map(|(r, _)| r))
    }

    /// Extent of the domain along axis `k`: between the lower and upper walls on that axis if
    /// both exist, else the box length.
    pub fn extent(&self, k: usize) -> f64 {
        let plane = |w: &&Wall<D>| w.cylinder.is_none() && w.axis == k;
        let lo = self.walls.iter().filter(plane).find(|w| !w.upper);
        let hi = self.walls.iter().filter(plane).find(|w| w.upper);
        match (lo, hi) {
            (Some(a), Some(b)) => b.pos - a.pos,
            (Some(a), None) => self.domain.hi[k] - a.pos,
            (None, Some(b)) => b.pos - self.domain.lo[k],
            (None, None) => self.domain.length(k),
        }
    }

    /// Volume (3D) or area (2D) of the domain.
    /// Inside a cylindrical wall: its cross-section times the extent along its axis.
    pub fn volume(&self) -> f64 {
        if let Some((axis, r)) = (0..D).find_map(|k| self.cylinder_radius(k).map(|r| (k, r))) {
            return std::f64::consts::PI * r * r * self.extent(axis);
        }
        (0..D).map(|k| self.extent(k)).product()
    }

    /// Servo and piston velocities after the force evaluation that ends a step of `dt` (the
    /// piston: a kick by `dt`, so its velocity lives at half steps like the particles' drift).
    fn update_servos(&mut self, dt: f64) {
        for wi in 0..self.walls.len() {
            if let WallMotion::Servo { stress, gain } = self.walls[wi].motion {
                let area = self.wall_area(wi);
                let wl = &self.walls[wi];
                // normal force the particles push the wall with (outward: -n)
                let p = -dot(&wl.force, &wl.normal());
                self.walls[wi].vn = servo_velocity(wl.vn, gain, stress * area, p);
            }
        }
        for k in 0..self.drives.len() {
            let Some(sv) = self.drives[k].servo else {
                continue;
            };
            if self.drives[k].released {
                continue;
            }
            let area: f64 = (0..D)
                .filter(|&a| a != sv.axis)
                .map(|a| self.domain.length(a))
                .product();
            let sgn = if sv.upper { -1.0 } else { 1.0 };
            let dr = &mut self.drives[k];
            // the particles push along -n: P = -F·n; velocity along n
            let p = -sgn * dr.force[sv.axis];
            let u = sgn * dr.velocity[sv.axis];
            let vn = match sv.mass {
                Some(m) => u + dt * (sv.stress * area - p) / m,
                None => servo_velocity(u, sv.gain, sv.stress * area, p),
            };
            dr.velocity[sv.axis] = sgn * vn;
        }
    }

    /// Stable step: `dt_fraction` times the contact duration `π / ω` of the stiffest pair, where
    /// `ω` is the larger of the normal frequency `sqrt(k_n'/m_eff)` and the tangential one
    /// `sqrt(k_t' (1 + m r²/I) / m_eff)` (rotation makes the tangential spring effectively
    /// stiffer). For Hertz, `k'` is the linearised stiffness at the larger of `hertz_ref_overlap`
    /// radii and the largest overlap present. Pairs are bounded by the smallest masses and
    /// largest radii of each material (a material's pair with itself only where it has two
    /// particles); walls count as infinitely massive.
    pub fn stable_step(&self) -> f64 {
        let nm = self.materials.len();
        let mut mmin = vec![f64::INFINITY; nm];
        let mut rmax = vec![0.0f64; nm];
        let mut count = vec![0usize; nm];
        for i in 0..self.len() {
            let a = self.mat[i] as usize;
            mmin[a] = mmin[a].min(self.m[i]);
            rmax[a] = rmax[a].max(self.r[i]);
            count[a] += 1;
        }
        let rot = if D == 2 { 3.0 } else { 3.5 };
        let law_stiff = |c: &PairCoef, delta: f64, reff: f64| match self.model {
            Model::Linear => Linear.stiffness(c, delta, reff),
            Model::Hertz => Hertz.stiffness(c, delta, reff),
        };
        let mut omega = 0.0f64;
        for a in 0..nm {
            if !mmin[a].is_finite() {
                continue;
            }
            let delta = (self.hertz_ref_overlap * rmax[a]).max(self.max_delta);
            let mut consider = |c: &PairCoef, meff: f64, reff: f64| {
                let (kn, kt) = law_stiff(c, delta, reff);
                omega = omega.max((kn / meff).sqrt()).max((kt * rot / meff).sqrt());
            };
            for b in 0..nm {
                // a material with one particle (an intruder) has no pair with itself
                if !mmin[b].is_finite() || (a == b && count[a] < 2) {
                    continue;
                }
                let meff = mmin[a] * mmin[b] / (mmin[a] + mmin[b]);
                let reff = rmax[a] * rmax[b] / (rmax[a] + rmax[b]);
                consider(&self.coef[a * nm + b], meff, reff);
            }
            for wi in 0..self.walls.len() {
                consider(&self.wall_coef[wi * nm + a], mmin[a], rmax[a]);
            }
        }
        if omega > 0.0 {
            self.dt_fraction * std::f64::consts::PI / omega
        } else {
            f64::INFINITY
        }
    }

    /// Translational plus rotational kinetic energy (J; J/m in 2D), deterministic.
    pub fn kinetic_energy(&self) -> f64 {
        self.kinetic_energy_where(|_| true)
    }

    /// Kinetic energy of the particles not driven now (see [`Drive`]).
    pub fn free_kinetic_energy(&self) -> f64 {
        self.kinetic_energy_where(|i| !self.is_driven(i))
    }

    fn kinetic_energy_where(&self, keep: impl Fn(usize) -> bool + Sync) -> f64 {
        grainflow_runtime::par::sum(self.len(), |i| {
            if !keep(i) {
                return 0.0;
            }
            let w2 = if D == 2 {
                self.w[i][2] * self.w[i][2]
            } else {
                self.w[i][0] * self.w[i][0]
                    + self.w[i][1] * self.w[i][1]
                    + self.w[i][2] * self.w[i][2]
            };
            0.5 * self.m[i] * dot(&self.v[i], &self.v[i]) + 0.5 * w2 / self.inv_i[i]
        })
    }

    /// Number of touching particle pairs and particle-wall contacts.
    pub fn contact_counts(&self) -> (usize, usize) {
        let pp = self.pairs_in_contact().count();
        let pw = self
            .wall_f
            .iter()
            .filter(|f| f.iter().any(|a| *a != 0.0))
            .count();
        (pp, pw)
    }

    /// Indices of pairs whose particles overlap now.
    pub fn pairs_in_contact(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.pairs.len()).filter(move |&p| {
            let (i, j) = (self.pairs.i[p] as usize, self.pairs.j[p] as usize);
            let d = self.separation(i, j);
            let rs = self.r[i] + self.r[j];
            dot(&d, &d) < rs * rs
        })
    }

    /// `x_i - x_j`, minimum image.
    pub fn separation(&self, i: usize, j: usize) -> [f64; D] {
        let mut d = sub(&self.x[i], &self.x[j]);
        self.domain.min_image(&mut d);
        d
    }

    /// Contact part of the stress tensor by eq. (4.7), `σ_ab = (1/V) Σ_c l_a f_b`, with `l` the
    /// branch vector from `j` to `i` and `f` the force on `i` (compression positive); a wall
    /// contact's branch runs from the contact point on the wall plane to the particle centre.
    /// Row-major 3x3.
    pub fn stress(&self) -> [f64; 9] {
        let mut s = [0.0; 9];
        for p in 0..self.pairs.len() {
            let f = &self.out[p].f;
            if f.iter().all(|a| *a == 0.0) {
                continue;
            }
            let l = self.separation(self.pairs.i[p] as usize, self.pairs.j[p] as usize);
            for a in 0..D {
                for b in 0..D {
                    s[a * 3 + b] += l[a] * f[b];
                }
            }
        }
        let nw = self.walls.len();
        for i in 0..self.len() {
            for (wi, wl) in self.walls.iter().enumerate() {
                let f = &self.wall_f[i * nw + wi];
                if f.iter().all(|a| *a == 0.0) {
                    continue;
                }
                let (h, n) = wl.gap_normal(&self.x[i]);
                let l = scale(&n, h);
                for a in 0..D {
                    for b in 0..D {
                        s[a * 3 + b] += l[a] * f[b];
                    }
                }
            }
        }
        let v = self.volume();
        for c in s.iter_mut() {
            *c /= v;
        }
        s
    }

    /// Average stress of each particle by eq. (2.7), `σ̄^p = (1/Ω_p) Σ_α sym(f^α ⊗ x^α)`, with
    /// `f^α` the force on the particle at contact `α` and `x^α` the contact point relative to the
    /// centroid (mid-overlap between particles, on the wall plane for walls); `Ω_p` the particle's volume (3D) or area (2D). Cauchy sign
    /// convention (tension positive), row-major 3x3. For every pair the two contributions sum to
    /// `-sym(l ⊗ f)`, so `Σ_p Ω_p σ̄^p = -V sym(σ)` with `σ` of [`Dem::stress`] (eq. 4.7).
    pub fn particle_stress(&self) -> Vec<[f64; 9]> {
        let n = self.len();
        let mut acc = vec![[0.0; 9]; n];
        let mut add_sym = |i: usize, f: &[f64; D], lever: &[f64; D]| {
            for a in 0..D {
                for b in 0..D {
                    acc[i][a * 3 + b] += 0.5 * (f[a] * lever[b] + f[b] * lever[a]);
                }
            }
        };
        for p in 0..self.pairs.len() {
            let f = self.out[p].f;
            if f.iter().all(|a| *a == 0.0) {
                continue;
            }
            let (i, j) = (self.pairs.i[p] as usize, self.pairs.j[p] as usize);
            let d = self.separation(i, j);
            let dist = dot(&d, &d).sqrt();
            let nrm = scale(&d, 1.0 / dist);
            let delta = self.r[i] + self.r[j] - dist;
            add_sym(i, &f, &scale(&nrm, -(self.r[i] - 0.5 * delta)));
            add_sym(j, &scale(&f, -1.0), &scale(&nrm, self.r[j] - 0.5 * delta));
        }
        let nw = self.walls.len();
        for i in 0..n {
            for (wi, wl) in self.walls.iter().enumerate() {
                let f = self.wall_f[i * nw + wi];
                if f.iter().all(|a| *a == 0.0) {
                    continue;
                }
                // wall contacts act at the wall plane (as in eq. 4.7's branch vector)
                let (h, n) = wl.gap_normal(&self.x[i]);
                add_sym(i, &f, &scale(&n, -h));
            }
        }
        let pi = std::f64::consts::PI;
        for (i, s) in acc.iter_mut().enumerate() {
            let r = self.r[i];
            let omega = if D == 2 {
                pi * r * r
            } else {
                4.0 / 3.0 * pi * r * r * r
            };
            for c in s.iter_mut() {
                *c /= omega;
            }
        }
        acc
    }

    /// Distance from a point to a wall along its inward normal.
    pub fn wall_gap(&self, wl: &Wall<D>, x: &[f64; D]) -> f64 {
        wl.gap_normal(x).0
    }

    /// Solid fraction: particle volume (area in 2D) over the domain volume.
    pub fn solid_fraction(&self) -> f64 {
        let pi = std::f64::consts::PI;
        let vp: f64 = self
            .r
            .iter()
            .map(|r| {
                if D == 2 {
                    pi * r * r
                } else {
                    4.0 / 3.0 * pi * r * r * r
                }
            })
            .sum();
        vp / self.volume()
    }
}

/// The instability message for a non-finite value at particle `i`.
fn non_finite(i: usize, step: u64) -> StepError {
    format!("non-finite force or position at particle {i} (step {step})")
}

/// Writes a pair record past the caches (x86_64: non-temporal stores): the records are read only
/// by diagnostics, and a plain store would first read each line in.
#[inline(always)]
fn stream_store<const D: usize>(dst: &mut PairOut<D>, v: &PairOut<D>) {
    #[cfg(target_arch = "x86_64")]
    {
        const {
            assert!(
                std::mem::size_of::<PairOut<3>>() == 64 && std::mem::size_of::<PairOut<2>>() == 64
            )
        };
        let mut a = [0.0f64; 8];
        a[..D].copy_from_slice(&v.f);
        a[D..D + 3].copy_from_slice(&v.c);
        a[D + 3] = v.h;
        // SAFETY: `PairOut` is `repr(C, align(64))`, 64 bytes of f64 fields (`f`, `c`, `h`,
        // then padding), so `dst` is 64 aligned bytes we may write whole.
        unsafe {
            use std::arch::x86_64::{_mm_loadu_pd, _mm_stream_pd};
            let p = dst as *mut PairOut<D> as *mut f64;
            for q in 0..4 {
                _mm_stream_pd(p.add(2 * q), _mm_loadu_pd(a.as_ptr().add(2 * q)));
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        *dst = *v;
    }
}

/// Orders the [`stream_store`]s before what follows (the pass's join publishes them).
#[inline(always)]
fn store_fence() {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a fence has no operands.
    unsafe {
        std::arch::x86_64::_mm_sfence();
    }
}

/// Pairs per batch of the pair pass.
const BATCH: usize = 64;

/// Scratch of one batch of the pair pass: the contacts found among its pairs, compacted, with the
/// intermediate values of their kernel, component by component (so that the compiler can run two
/// contacts per vector instruction).
struct Batch<const D: usize> {
    /// Index in the batch of each contact, of each non-touching pair, of each sliding contact
    /// (an index into the contacts).
    at: [usize; BATCH],
    at_free: [usize; BATCH],
    at_slide: [usize; BATCH],
    /// Separation `x_i - x_j` (minimum image), then the unit normal `n`.
    n: [[f64; BATCH]; D],
    dist2: [f64; BATCH],
    rs: [f64; BATCH],
    delta: [f64; BATCH],
    /// Relative velocity of the surfaces at the contact point, `m_eff`, `R_eff`, the smaller
    /// radius, the overlap ratio `δ / min(r_i, r_j)`, and the pair's coefficients (per contact
    /// with more than one material; with one, set for every slot when the batch is made).
    vrel: [[f64; BATCH]; D],
    /// Lever arms `r - δ/2` of the contact point from each centre.
    li: [f64; BATCH],
    lj: [f64; BATCH],
    meff: [f64; BATCH],
    reff: [f64; BATCH],
    rmin: [f64; BATCH],
    q: [f64; BATCH],
    kn: [f64; BATCH],
    kt: [f64; BATCH],
    damp: [f64; BATCH],
    mu: [f64; BATCH],
    /// The stored history, then the trial history `Δs'`.
    s: [[f64; BATCH]; D],
    /// The rotated history (kept for a sliding contact with `k_t^eff = 0`).
    s0: [[f64; BATCH]; D],
    /// Trial tangential force `F_t'`, normal force, `k_t^eff`, Coulomb limit `μ |F_n|`.
    ft: [[f64; BATCH]; D],
    fnm: [f64; BATCH],
    kte: [f64; BATCH],
    lim: [f64; BATCH],
    /// The contact's outputs: force on `i` and `n × F_t` ([`PairOut`]).
    fo: [[f64; BATCH]; D],
    co: [[f64; BATCH]; 3],
}

impl<const D: usize> Batch<D> {
    /// A zeroed batch; with one material (`nm == 1`) its coefficients fill every slot.
    fn new(coef: &[PairCoef], nm: usize) -> Batch<D> {
        let z = [0.0; BATCH];
        let one = |f: fn(&PairCoef) -> f64| match coef.first() {
            Some(c) if nm == 1 => [f(c); BATCH],
            _ => z,
        };
        Batch {
            at: [0; BATCH],
            at_free: [0; BATCH],
            at_slide: [0; BATCH],
            n: [z; D],
            dist2: z,
            rs: z,
            delta: z,
            vrel: [z; D],
            li: z,
            lj: z,
            meff: z,
            reff: z,
            rmin: z,
            q: z,
            kn: one(|c| c.kn),
            kt: one(|c| c.kt),
            damp: one(|c| c.damp),
            mu: one(|c| c.mu),
            s: [z; D],
            s0: [z; D],
            ft: [z; D],
            fnm: z,
            kte: z,
            lim: z,
            fo: [z; D],
            co: [z; 3],
        }
    }
}

/// Component `c` of the `D`-vector stored across `a`.
#[inline(always)]
fn get<const D: usize>(a: &[[f64; BATCH]; D], c: usize) -> [f64; D] {
    let mut v = [0.0; D];
    for k in 0..D {
        v[k] = a[k][c];
    }
    v
}

#[inline(always)]
fn put<const D: usize>(a: &mut [[f64; BATCH]; D], c: usize, v: &[f64; D]) {
    for k in 0..D {
        a[k][c] = v[k];
    }
}

/// The pair kernel over one batch of up to [`BATCH`] pairs, in stages: a contact's kernel is one
/// dependent chain of square roots and divisions, too long for the processor to overlap two
/// contacts taken one after the other, while a stage over all the batch's contacts is a loop of
/// independent iterations (and its arithmetic, laid out component by component, vectorises):
/// 1. separations and squared distances of every pair, the touching ones compacted
///    (branch-free); non-touching pairs get zero force and history;
/// 2. distance, unit normal and overlap of the contacts;
/// 3. the particle data of the contacts gathered: relative surface velocity, radii, masses,
///    coefficients, stored history;
/// 4. the contact law; 5. the history rotated and the trial tangential force ([`tangential`]'s
///    steps 1–2);
/// 6. outputs as if sticking, the sliding contacts listed; 7. the sliding contacts capped.
///
/// Each contact sees the operations of [`tangential`] and of a one-pair kernel in the same order,
/// so the results do not depend on the batching. Returns the largest overlap / smaller radius,
/// the largest overlap, whether a ratio was NaN, and the number of contacts (listed in
/// `b.at`, in pair order).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn pair_batch<L: ContactLaw, const D: usize>(
    law: L,
    p: &View<'_, D>,
    coef: &[PairCoef],
    nm: usize,
    pi: &[u32],
    pj: &[u32],
    images: &[u8],
    table: &[[f64; D]; 32],
    pair_const: &[[f64; 2]],
    dt: f64,
    hs: &mut [[f64; D]],
    os: &mut [PairOut<D>],
    rec: bool,
    b: &mut Batch<D>,
) -> (f64, f64, bool, usize) {
    let (mut nc, mut nf) = (0, 0);
    for k in 0..hs.len() {
        let (i, j) = (pi[k] as usize, pj[k] as usize);
        let mut d = sub(&p.x[i], &p.x[j]);
        let shift = &table[images[k] as usize & 31];
        for a in 0..D {
            d[a] -= shift[a];
        }
        let dist2 = dot(&d, &d);
        let rs = p.r[i] + p.r[j];
        // a NaN distance counts as touching, so its NaN overlap reaches the instability check
        let apart = dist2 >= rs * rs;
        let touch = !apart;
        b.at[nc] = k;
        put(&mut b.n, nc, &d);
        b.dist2[nc] = dist2;
        b.rs[nc] = rs;
        b.at_free[nf] = k;
        nc += touch as usize;
        nf += !touch as usize;
    }
    for &k in &b.at_free[..nf] {
        hs[k] = [0.0; D];
    }
    if rec {
        for &k in &b.at_free[..nf] {
            stream_store(&mut os[k], &PairOut::ZERO);
        }
    }
    for c in 0..nc {
        let dist = b.dist2[c].sqrt();
        let inv = 1.0 / dist;
        for k in 0..D {
            b.n[k][c] *= inv;
        }
        b.delta[c] = b.rs[c] - dist;
    }
    // one material (the common case): the batch holds its coefficients in every slot already
    // ([`Batch::new`]), so the law's stage reads the same arrays either way, with no branch
    let uniform = nm == 1;
    for c in 0..nc {
        let k = b.at[c];
        let (i, j) = (pi[k] as usize, pj[k] as usize);
        let n = get(&b.n, c);
        let delta = b.delta[c];
        let (ri, rj) = (p.r[i], p.r[j]);
        // Surface velocities at the contact point, `r - δ/2` from each centre.
        let (li, lj) = (ri - 0.5 * delta, rj - 0.5 * delta);
        let mut wsum = [0.0; 3];
        for a in 0..3 {
            wsum[a] = li * p.w[i][a] + lj * p.w[j][a];
        }
        put(
            &mut b.vrel,
            c,
            &sub(&sub(&p.v[i], &p.v[j]), &cross_wr(&wsum, &n)),
        );
        (b.li[c], b.lj[c]) = (li, lj);
        b.meff[c] = pair_const[k][0];
        b.reff[c] = pair_const[k][1];
        b.rmin[c] = ri.min(rj);
        if !uniform {
            let cf = &coef[p.mat[i] as usize * nm + p.mat[j] as usize];
            b.kn[c] = cf.kn;
            b.kt[c] = cf.kt;
            b.damp[c] = cf.damp;
            b.mu[c] = cf.mu;
        }
        put(&mut b.s, c, &hs[k]);
    }
    for c in 0..nc {
        let n = get(&b.n, c);
        let delta = b.delta[c];
        let vrel = get(&b.vrel, c);
        let vn = dot(&vrel, &n);
        let vt = axpy(&vrel, -vn, &n);
        let (meff, reff) = (b.meff[c], b.reff[c]);
        let cf = PairCoef {
            kn: b.kn[c],
            kt: b.kt[c],
            damp: b.damp[c],
            mu: b.mu[c],
        };
        let (fnm, kt) = law.normal_and_kt(&cf, delta, vn, meff, reff);
        put(&mut b.ft, c, &vt);
        b.fnm[c] = fnm;
        b.kte[c] = kt;
        b.lim[c] = cf.mu * fnm.abs();
        b.q[c] = delta / b.rmin[c];
    }
    for c in 0..nc {
        let s0 = rotate_history(&get(&b.s, c), &get(&b.n, c));
        let (trial, ft) = tangential_trial(&s0, &get(&b.ft, c), dt, b.kte[c]);
        put(&mut b.s0, c, &s0);
        put(&mut b.s, c, &trial);
        put(&mut b.ft, c, &ft);
    }
    let (mut worst, mut dmax, mut nan) = (0.0f64, 0.0f64, false);
    let mut ns = 0;
    for c in 0..nc {
        let k = b.at[c];
        let n = get(&b.n, c);
        let ft = get(&b.ft, c);
        let delta = b.delta[c];
        hs[k] = get(&b.s, c);
        put(&mut b.fo, c, &axpy(&ft, b.fnm[c], &n));
        put(&mut b.co, c, &cross_rf(&n, &ft));
        b.at_slide[ns] = c;
        // as in `tangential`: sticking unless `|F_t'| <= μ |F_n|` fails (NaN slides)
        let sticks = dot(&ft, &ft) <= b.lim[c] * b.lim[c];
        ns += !sticks as usize;
        let q = b.q[c];
        nan |= q.is_nan();
        worst = worst.max(q);
        dmax = dmax.max(delta);
    }
    for &c in &b.at_slide[..ns] {
        let k = b.at[c];
        let n = get(&b.n, c);
        let (ft, h) = tangential_slide(&get(&b.ft, c), b.lim[c], b.kte[c], &get(&b.s0, c));
        hs[k] = h;
        put(&mut b.fo, c, &axpy(&ft, b.fnm[c], &n));
        put(&mut b.co, c, &cross_rf(&n, &ft));
    }
    if rec {
        for c in 0..nc {
            let o = PairOut {
                f: get(&b.fo, c),
                c: get(&b.co, c),
                h: 0.5 * b.delta[c],
            };
            stream_store(&mut os[b.at[c]], &o);
        }
    }
    (worst, dmax, nan, nc)
}

/// Particle-wall contact: the wall acts as a body of infinite mass and radius (`m_eff = m_i`,
/// `R_eff = r_i`). Returns the force and torque on the particle and the overlap ratio.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn wall_kernel<L: ContactLaw, const D: usize>(
    law: L,
    wl: &Wall<D>,
    c: &PairCoef,
    x: &[f64; D],
    v: &[f64; D],
    w: &[f64; 3],
    r: f64,
    m: f64,
    dt: f64,
    hist: &mut [f64; D],
) -> ([f64; D], [f64; 3], f64) {
    let (h, n) = wl.gap_normal(x);
    let delta = r - h;
    if delta.is_nan() || delta <= 0.0 {
        *hist = [0.0; D];
        return ([0.0; D], [0.0; 3], if h.is_nan() { f64::NAN } else { 0.0 });
    }
    let vwall = if wl.cylinder.is_some() {
        [0.0; D]
    } else {
        let mut vt = wl.vt;
        vt[wl.axis] = 0.0;
        axpy(&vt, wl.vn, &n)
    };
    // The contact point lies on the wall plane, `h = r - δ` from the centre: the lever arm.
    let vrel = sub(
        &sub(v, &vwall),
        &cross_wr(&[h * w[0], h * w[1], h * w[2]], &n),
    );
    let vn = dot(&vrel, &n);
    let vt = axpy(&vrel, -vn, &n);
    let (fnm, kt) = law.normal_and_kt(c, delta, vn, m, r);
    let t = if c.mu > 0.0 {
        tangential(hist, &n, &vt, dt, kt, c.mu, fnm.abs()).ft
    } else {
        [0.0; D]
    };
    let f = axpy(&t, fnm, &n);
    let cn = cross_rf(&n, &t);
    (f, [-h * cn[0], -h * cn[1], -h * cn[2]], delta / r)
}

/// Snapshot of the mutable state (materials and walls' configuration come from the
/// configuration). Per-particle constants are included because particle sorting reorders them.
/// Vectors are flattened so the layout is independent of `D`.
#[derive(Serialize, Deserialize)]
pub struct DemState {
    pub id: Vec<u64>,
    pub r: Vec<f64>,
    pub m: Vec<f64>,
    pub inv_m: Vec<f64>,
    pub inv_i: Vec<f64>,
    pub mat: Vec<u16>,
    pub x: Vec<f64>,
    pub v: Vec<f64>,
    pub w: Vec<f64>,
    pub f: Vec<f64>,
    pub tq: Vec<f64>,
    pub pi: Vec<u32>,
    pub pj: Vec<u32>,
    pub hist: Vec<f64>,
    pub fpair: Vec<f64>,
    pub cpair: Vec<f64>,
    pub hpair: Vec<f64>,
    pub wall_hist: Vec<f64>,
    pub wall_f: Vec<f64>,
    pub walls: Vec<(f64, f64, Vec<f64>)>,
    pub group: Vec<u8>,
    /// Per drive: velocity, released, force.
    pub drives: Vec<(Vec<f64>, bool, Vec<f64>)>,
    pub time: f64,
    pub x_ref: Vec<f64>,
    pub max_delta: f64,
    pub steps: u64,
    pub rebuilds: u64,
}

fn flat<const K: usize>(v: &[[f64; K]]) -> Vec<f64> {
    v.iter().flatten().copied().collect()
}

fn unflat<const K: usize>(v: &[f64], n: usize, what: &str) -> Result<Vec<[f64; K]>, String> {
    if v.len() != n * K {
        return Err(format!(
            "snapshot `{what}` has {} numbers, expected {}",
            v.len(),
            n * K
        ));
    }
    Ok(v.chunks_exact(K)
        .map(|c| {
            let mut a = [0.0; K];
            a.copy_from_slice(c);
            a
        })
        .collect())
}

impl<const D: usize> Dem<D> {
    pub fn state(&self) -> DemState {
        DemState {
            id: self.id.clone(),
            r: self.r.clone(),
            m: self.m.clone(),
            inv_m: self.inv_m.clone(),
            inv_i: self.inv_i.clone(),
            mat: self.mat.clone(),
            x: flat(&self.x),
            v: flat(&self.v),
            w: flat(&self.w),
            f: flat(&self.f),
            tq: flat(&self.tq),
            pi: self.pairs.i.clone(),
            pj: self.pairs.j.clone(),
            hist: flat(&self.hist),
            fpair: self.out.iter().flat_map(|o| o.f).collect(),
            cpair: self.out.iter().flat_map(|o| o.c).collect(),
            hpair: self.out.iter().map(|o| o.h).collect(),
            wall_hist: flat(&self.wall_hist),
            wall_f: flat(&self.wall_f),
            walls: self
                .walls
                .iter()
                .map(|w| (w.pos, w.vn, w.force.to_vec()))
                .collect(),
            group: self.group.clone(),
            drives: self
                .drives
                .iter()
                .map(|d| (d.velocity.to_vec(), d.released, d.force.to_vec()))
                .collect(),
            time: self.time,
            x_ref: flat(&self.skin_state.x_ref),
            max_delta: self.max_delta,
            steps: self.steps,
            rebuilds: self.rebuilds,
        }
    }

    pub fn set_state(&mut self, s: DemState) -> Result<(), String> {
        let n = self.len();
        let np = s.pi.len();
        let nw = self.walls.len();
        if s.pj.len() != np || s.walls.len() != nw || s.drives.len() != self.drives.len() {
            return Err("snapshot does not match this configuration".into());
        }
        if s.pi.iter().chain(&s.pj).any(|&k| k as usize >= n) {
            return Err("snapshot pair index out of range".into());
        }
        for (what, len) in [
            ("id", s.id.len()),
            ("r", s.r.len()),
            ("m", s.m.len()),
            ("inv_m", s.inv_m.len()),
            ("inv_i", s.inv_i.len()),
            ("mat", s.mat.len()),
            ("group", s.group.len()),
        ] {
            if len != n {
                return Err(format!("snapshot `{what}` has {len} entries, expected {n}"));
            }
        }
        if s.mat.iter().any(|&k| k as usize >= self.materials.len()) {
            return Err("snapshot material index out of range".into());
        }
        if s.group.iter().any(|&g| g as usize > self.drives.len()) {
            return Err("snapshot driven-group index out of range".into());
        }
        for (d, (v, rel, f)) in self.drives.iter_mut().zip(&s.drives) {
            d.velocity = crate::geom::from_slice(v).ok_or("snapshot drive velocity size")?;
            d.force = crate::geom::from_slice(f).ok_or("snapshot drive force size")?;
            d.released = *rel;
        }
        self.group = s.group;
        self.time = s.time;
        self.id = s.id;
        self.r = s.r;
        self.m = s.m;
        self.inv_m = s.inv_m;
        self.inv_i = s.inv_i;
        self.mat = s.mat;
        self.x = unflat(&s.x, n, "x")?;
        self.v = unflat(&s.v, n, "v")?;
        self.w = unflat(&s.w, n, "w")?;
        self.f = unflat(&s.f, n, "f")?;
        self.tq = unflat(&s.tq, n, "tq")?;
        self.hist = unflat(&s.hist, np, "hist")?;
        let fpair: Vec<[f64; D]> = unflat(&s.fpair, np, "fpair")?;
        let cpair: Vec<[f64; 3]> = unflat(&s.cpair, np, "cpair")?;
        if s.hpair.len() != np {
            return Err(format!(
                "snapshot: hpair has {} entries for {np} pairs",
                s.hpair.len()
            ));
        }
        self.out = fpair
            .into_iter()
            .zip(cpair)
            .zip(s.hpair)
            .map(|((f, c), h)| PairOut { f, c, h })
            .collect();
        self.records_current = true;
        self.wall_hist = unflat(&s.wall_hist, n * nw.max(1), "wall_hist")?;
        self.wall_f = unflat(&s.wall_f, n * nw.max(1), "wall_f")?;
        self.skin_state.x_ref = unflat(&s.x_ref, n, "x_ref")?;
        self.pairs = PairList { i: s.pi, j: s.pj };
        for (wl, (pos, vn, force)) in self.walls.iter_mut().zip(s.walls) {
            wl.pos = pos;
            wl.vn = vn;
            wl.force = crate::geom::from_slice(&force).ok_or("snapshot wall force size")?;
        }
        self.max_delta = s.max_delta;
        self.steps = s.steps;
        self.rebuilds = s.rebuilds;
        self.index_pairs();
        Ok(())
    }

    /// Net contact force and torque residual of every particle (all forces but gravity and
    /// background damping), for equilibrium checks: the pair records summed in pair order, then
    /// the walls.
    pub fn contact_resultants(&self) -> Vec<([f64; D], [f64; 3])> {
        let mut res = vec![([0.0; D], [0.0; 3]); self.len()];
        for (p, o) in self.out.iter().enumerate() {
            let (i, j) = (self.pairs.i[p] as usize, self.pairs.j[p] as usize);
            res[i].0 = add(&res[i].0, &o.f);
            res[j].0 = sub(&res[j].0, &o.f);
            for k in [i, j] {
                let lever = self.r[k] - o.h;
                for a in 0..3 {
                    res[k].1[a] -= lever * o.c[a];
                }
            }
        }
        let nw = self.walls.len();
        for (i, (f, t)) in res.iter_mut().enumerate() {
            for (wi, wl) in self.walls.iter().enumerate() {
                let fw = self.wall_f[i * nw + wi];
                *f = add(f, &fw);
                let (lever, n) = wl.gap_normal(&self.x[i]);
                let ft = axpy(&fw, -dot(&fw, &n), &n);
                let cn = cross_rf(&n, &ft);
                // Lever: the distance to the wall, where the contact point lies.
                for a in 0..3 {
                    t[a] -= lever * cn[a];
                }
            }
        }
        res
    }

    /// Sum of the tangential force magnitudes over particle pairs at the last evaluation.
    pub fn tangential_force_sum(&self) -> f64 {
        (0..self.pairs.len())
            .map(|p| {
                let f = &self.out[p].f;
                if f.iter().all(|a| *a == 0.0) {
                    return 0.0;
                }
                let d = self.separation(self.pairs.i[p] as usize, self.pairs.j[p] as usize);
                let n = scale(&d, 1.0 / dot(&d, &d).sqrt());
                let ft = axpy(f, -dot(f, &n), &n);
                dot(&ft, &ft).sqrt()
            })
            .sum()
    }

    /// Magnitudes of all non-zero contact forces (pairs and walls).
    pub fn contact_force_magnitudes(&self) -> Vec<f64> {
        self.out
            .iter()
            .map(|o| &o.f)
            .chain(self.wall_f.iter())
            .map(|f| dot(f, f).sqrt())
            .filter(|m| *m > 0.0)
            .collect()
    }

    /// z component helper for 2D angular quantities.
    pub fn spin_z(&self, i: usize) -> f64 {
        self.w[i][2]
    }

    /// Component `k` of particle `i`'s position (zero beyond the dimension).
    pub fn coord(&self, i: usize, k: usize) -> f64 {
        comp(&self.x[i], k)
    }

    /// Dissipation rates and stored energy of the touching particle pairs `(i, j)` for which
    /// `keep(i, j)` holds, at the current positions and velocities (ch. 4.3.3):
    ///
    /// - `Γ_n = -F_n^v v_n` per contact, the viscous normal force (the law's normal force at the
    ///   current `v_n` minus that at `v_n = 0`) times the normal relative velocity, `≥ 0`;
    /// - `Γ_s = |F_t| |v_t|` per sliding contact (`|F_t| = μ |F_n|` at the last evaluation),
    ///   `v_t` the tangential velocity of the contact points (levers `r - δ/2`);
    /// - elastic energy: the normal spring's ([`ContactLaw::normal_energy`]) plus the tangential
    ///   spring's `|F_t|² / (2 k_t^eff)`.
    ///
    /// The velocities are those the last force evaluation used: the half-step velocities of the
    /// last step of size `dt`, `v - (dt/2) F/m` (`dt = 0`: the current ones).
    pub fn contact_budget(&self, dt: f64, keep: impl Fn(usize, usize) -> bool) -> ContactBudget {
        with_law!(self.model, self.limit_damping, |law| self
            .budget_with(law, dt, keep))
    }

    fn budget_with<L: ContactLaw>(
        &self,
        law: L,
        dt: f64,
        keep: impl Fn(usize, usize) -> bool,
    ) -> ContactBudget {
        let nm = self.materials.len();
        let mut b = ContactBudget::default();
        let h = 0.5 * dt;
        let vel = |i: usize| -> ([f64; D], [f64; 3]) {
            if h == 0.0 || self.is_driven(i) {
                return (self.v[i], self.w[i]);
            }
            let mut w = self.w[i];
            for a in 0..3 {
                w[a] -= h * self.inv_i[i] * self.tq[i][a];
            }
            (axpy(&self.v[i], -h * self.inv_m[i], &self.f[i]), w)
        };
        for p in 0..self.pairs.len() {
            let (i, j) = (self.pairs.i[p] as usize, self.pairs.j[p] as usize);
            let d = self.separation(i, j);
            let dist = dot(&d, &d).sqrt();
            let delta = self.r[i] + self.r[j] - dist;
            if delta <= 0.0 || !keep(i, j) {
                continue;
            }
            let n = scale(&d, 1.0 / dist);
            let (li, lj) = (self.r[i] - 0.5 * delta, self.r[j] - 0.5 * delta);
            let ((vi, wi), (vj, wj)) = (vel(i), vel(j));
            let mut ws = [0.0; 3];
            for a in 0..3 {
                ws[a] = li * wi[a] + lj * wj[a];
            }
            let vrel = sub(&sub(&vi, &vj), &cross_wr(&ws, &n));
            let vn = dot(&vrel, &n);
            let vt = axpy(&vrel, -vn, &n);
            let [meff, reff] = self.pair_const[p];
            let c = &self.coef[self.mat[i] as usize * nm + self.mat[j] as usize];
            let (f_all, kt) = law.normal_and_kt(c, delta, vn, meff, reff);
            let (f_el, _) = law.normal_and_kt(c, delta, 0.0, meff, reff);
            let f = &self.out[p].f;
            let fnm = dot(f, &n);
            let ftv = axpy(f, -fnm, &n);
            let ft = crate::geom::norm(&ftv);
            b.contacts += 1;
            b.gamma_n += -(f_all - f_el) * vn;
            if c.mu > 0.0 && ft >= c.mu * fnm.abs() * (1.0 - 1e-9) && ft > 0.0 {
                b.sliding += 1;
                b.gamma_s += -dot(&ftv, &vt);
                b.gamma_s_abs += ft * crate::geom::norm(&vt);
            }
            b.elastic += law.normal_energy(c, delta, reff);
            if kt > 0.0 {
                let ut = 0.5 * ft * ft / kt;
                b.elastic += ut;
                // dU_t/dt at fixed Δs: U_t (d ln k_t/dδ) dδ/dt with dδ/dt = -v_n
                let (_, kt2) = law.normal_and_kt(c, delta * (1.0 + 1e-6), 0.0, meff, reff);
                b.spring_power += ut * ((kt2 / kt).ln() / (delta * 1e-6)) * (-vn);
            }
        }
        b
    }
}

/// Result of [`Dem::contact_budget`]: sums over the selected contacts.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactBudget {
    pub contacts: usize,
    pub sliding: usize,
    /// Σ Γ_n (W; W/m in 2D).
    pub gamma_n: f64,
    /// Σ Γ_s over sliding contacts.
    pub gamma_s: f64,
    /// `Σ |F_t| |v_t|` over sliding contacts, the thesis' eq. 4.8 expression for `Γ_s`; at
    /// least [`ContactBudget::gamma_s`], equal when `F_t` is antiparallel to `v_t`.
    pub gamma_s_abs: f64,
    /// Stored elastic energy (J).
    pub elastic: f64,
    /// Power that enters the tangential springs through the overlap dependence of their
    /// stiffness (Hertz: `k_t ∝ sqrt(δ)`), `U_t (d ln k_t/dδ) dδ/dt`, not through work: the
    /// energy a spring holds when its contact opens is lost. Zero for the linear law.
    pub spring_power: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::random_packing;
    use crate::geom::norm;

    /// A frictional Hertz pile settling on a frictional wall, sticking contacts included.
    fn pile(periodic: bool) -> Dem<3> {
        let lo = [0.0; 3];
        let hi = [0.012, 0.04, 0.012]; // loose enough for random sequential addition
        let per = [periodic, false, periodic];
        let mat = Material {
            density: 2500.0,
            kn: 1e8,
            kt: 0.5e8,
            damp: 1e7,
            mu: 0.5,
        };
        let mut s = Setup::new(
            Model::Hertz,
            vec![mat],
            Domain {
                lo,
                hi,
                periodic: per,
            },
        );
        s.particles = random_packing(300, 0.8e-3, 1.2e-3, lo, hi, per, 11, 0, 0.1).unwrap();
        let wall = |axis: usize, upper: bool, pos: f64| Wall {
            axis,
            upper,
            pos,
            motion: WallMotion::Fixed,
            vn: 0.0,
            vt: [0.0; 3],
            mu: 0.5,
            cylinder: None,
            material: None,
            force: [0.0; 3],
        };
        s.walls = vec![wall(1, false, 0.0)];
        if !periodic {
            // a box instead of periodic sides
            for axis in [0, 2] {
                s.walls.push(wall(axis, false, 0.0));
                s.walls.push(wall(axis, true, hi[axis]));
            }
        }
        // strong gravity: a dense, mostly sticking pile within a few thousand steps
        s.gravity = [0.0, -100.0, 0.0];
        Dem::new(s).unwrap()
    }

    /// A non-finite velocity is reported by the step that meets it, naming the particle.
    #[test]
    fn non_finite_state_is_an_instability() {
        let mut d = pile(true);
        let dt = d.stable_step();
        let k = d.len() / 2;
        d.v[k] = [f64::NAN, 0.0, 0.0];
        let e = d.step(dt).unwrap_err();
        assert!(
            e.contains("non-finite") && e.contains(&format!("particle {k}")),
            "{e}"
        );
    }

    fn run(d: &mut Dem<3>, steps: usize, rebuild_every_step: bool) {
        let dt = d.stable_step();
        for _ in 0..steps {
            if rebuild_every_step {
                d.rebuild().unwrap();
            }
            d.step(dt).unwrap();
        }
    }

    fn bits(d: &Dem<3>) -> Vec<u64> {
        d.x.iter()
            .chain(d.v.iter())
            .flatten()
            .chain(d.w.iter().flatten())
            .map(|a| a.to_bits())
            .collect()
    }

    /// `f` on a pool of `t` threads.
    fn on_threads<T: Send>(t: usize, f: impl FnOnce() -> T + Send) -> T {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .unwrap()
            .install(f)
    }

    /// 2,744 overlapping, moving, spinning spheres on a jittered lattice in a periodic box (three
    /// particle blocks of the pair pass, many contacts from the first step).
    fn jittered_lattice() -> Dem<3> {
        let (n, r) = (14usize, 0.5e-3);
        let a = 0.98 * 2.0 * r;
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut rnd = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mat = Material {
            density: 2500.0,
            kn: 1e8,
            kt: 0.5e8,
            damp: 1e6,
            mu: 0.3,
        };
        let l = n as f64 * a;
        let dom = Domain {
            lo: [0.0; 3],
            hi: [l; 3],
            periodic: [true; 3],
        };
        let mut s = Setup::new(Model::Hertz, vec![mat], dom);
        for k in 0..n * n * n {
            let c = [k % n, (k / n) % n, k / (n * n)];
            s.particles.push(ParticleInit {
                x: std::array::from_fn(|q| (c[q] as f64 + 0.5 + 0.02 * rnd()) * a),
                v: std::array::from_fn(|_| 0.1 * rnd()),
                w: std::array::from_fn(|_| 100.0 * rnd()),
                r: r * (1.0 + 0.02 * rnd()),
                mat: 0,
            });
        }
        s.gravity = [0.0, -9.81, 0.0];
        Dem::new(s).unwrap()
    }

    /// Steps run with the contact records off (as the actors run all but the last sub-step of a
    /// window) change nothing else, and the step that writes them writes what a run writing them
    /// every step holds: the same state, history and records to the bit.
    #[test]
    fn records_off_between_samples_change_nothing() {
        let (mut a, mut b) = (jittered_lattice(), jittered_lattice());
        let dt = a.stable_step();
        for k in 0..400 {
            a.step(dt).unwrap();
            b.write_records = k % 100 == 99;
            b.step(dt).unwrap();
            assert_eq!(b.records_current(), k % 100 == 99);
            if b.records_current() {
                assert_eq!(bits(&a), bits(&b), "state at step {k}");
                let rec = |d: &Dem<3>| {
                    let o = d
                        .out
                        .iter()
                        .flat_map(|o| o.f.iter().chain(&o.c).chain([&o.h]));
                    let h = d.hist.iter().flatten();
                    o.chain(h).map(|v| v.to_bits()).collect::<Vec<_>>()
                };
                assert_eq!(rec(&a), rec(&b), "records and history at step {k}");
            }
        }
        // the lattice is in contact, so the comparison compared forces
        let (contacts, _) = a.contact_counts();
        assert!(
            contacts > a.len(),
            "{contacts} contacts for {} grains",
            a.len()
        );
        assert!(a.out.iter().any(|o| o.f.iter().any(|v| *v != 0.0)));
    }

    #[test]
    fn bit_identical_for_one_and_two_threads() {
        let go = |t: usize| {
            on_threads(t, || {
                let mut d = pile(true);
                run(&mut d, 20000, false);
                assert!(d.contact_counts().0 > 300);
                (bits(&d), d.kinetic_energy().to_bits())
            })
        };
        assert_eq!(go(1), go(2));
    }

    /// A periodic jittered lattice of 2,744 overlapping spheres (three blocks of the pair pass,
    /// so that pairs spill into later blocks), moving and spinning at random: after 300 steps the
    /// blocked sums give the same bits on one and two threads, every grain's total equals its
    /// records summed in list order ([`Dem::contact_resultants`]) to round-off, and the contact
    /// forces sum to zero (momentum) to round-off; a spill added twice or lost would miss by a
    /// whole contact force.
    #[test]
    fn blocked_pair_sums_match_the_records_and_conserve_momentum() {
        let go = |t: usize| {
            on_threads(t, || {
                let mut d = jittered_lattice();
                run(&mut d, 300, false);
                d
            })
        };
        let (d1, d2) = (go(1), go(2));
        assert_eq!(bits(&d1), bits(&d2));
        let d = d1;
        assert_eq!(d.block_first.len(), 4, "three blocks");
        let spilled: usize = d.spill.iter().flatten().map(Vec::len).sum();
        let (contacts, _) = d.contact_counts();
        assert!(
            spilled > 100 && 2 * contacts > 5 * d.len(),
            "{spilled} spilled, {contacts} contacting pairs"
        );
        let res = d.contact_resultants();
        let scale_f = res.iter().map(|(f, _)| norm(f)).sum::<f64>() / d.len() as f64;
        let scale_t = res.iter().map(|(_, t)| norm(t)).sum::<f64>() / d.len() as f64;
        let mut total = [0.0; 3];
        for (i, (f, t)) in res.iter().enumerate() {
            let fc = d.contact_force(i);
            assert!(
                norm(&sub(&fc, f)) <= 1e-12 * scale_f,
                "force of {i}: {fc:?} vs {f:?}"
            );
            assert!(norm(&sub(&d.tq[i], t)) <= 1e-12 * scale_t, "torque of {i}");
            total = add(&total, &fc);
        }
        assert!(
            norm(&total) <= 1e-12 * scale_f * d.len() as f64,
            "net {total:?}"
        );
    }

    #[test]
    fn tangential_history_survives_neighbour_list_rebuilds() {
        // Rebuilding every step changes the list (different skin margins), never the physics:
        // non-touching pairs contribute exact zeros, and touching pairs carry their history.
        let mut a = pile(false);
        let mut b = pile(false);
        run(&mut a, 20000, false);
        run(&mut b, 20000, true);
        assert!(a.rebuilds < b.rebuilds);
        let sticking = a
            .hist
            .iter()
            .filter(|h| h.iter().any(|c| *c != 0.0))
            .count();
        assert!(sticking > 50, "only {sticking} contacts with history");
        assert_eq!(bits(&a), bits(&b));
    }

    #[test]
    fn sorting_particles_keeps_the_physics() {
        let mut a = pile(false);
        run(&mut a, 20000, false);
        let mut b = a.clone();
        b.sort_particles = true;
        b.rebuild().unwrap();
        assert!(
            b.id.iter().zip(0u64..).any(|(&i, k)| i != k),
            "order unchanged"
        );
        // histories moved with their pairs (and flipped sign where the pair order flipped)
        // (re-evaluated with dt = 0 on both: a sliding contact's stored Δs is frozen, so the
        // forces of the last step are not a function of the stored state alone)
        let mut a0 = a.clone();
        a0.compute_forces(0.0).unwrap();
        let mut b0 = b.clone();
        b0.compute_forces(0.0).unwrap();
        let (fa, fb) = (a0.tangential_force_sum(), b0.tangential_force_sum());
        assert!(fa > 0.0);
        assert!((fa - fb).abs() <= 1e-12 * fa, "{fa} {fb}");
        run(&mut a, 200, false);
        run(&mut b, 200, false);
        // same trajectories up to summation-order rounding
        let mut by_id = vec![[0.0; 3]; b.len()];
        for (k, &i) in b.id.iter().enumerate() {
            by_id[i as usize] = b.x[k];
        }
        let worst =
            a.x.iter()
                .zip(&by_id)
                .map(|(p, q)| crate::geom::norm(&sub(p, q)))
                .fold(0.0, f64::max);
        assert!(worst < 1e-12, "positions differ by {worst} m");
    }

    #[test]
    fn particle_stresses_sum_to_the_sample_stress() {
        // Σ_p Ω_p σ̄^p (eq. 2.7) = -V sym(σ) (eq. 4.7), pair by pair and wall by wall
        let mut d = pile(false);
        run(&mut d, 20000, false);
        let ps = d.particle_stress();
        let pi = std::f64::consts::PI;
        let mut sum = [0.0; 9];
        for (i, s) in ps.iter().enumerate() {
            let om = 4.0 / 3.0 * pi * d.r[i].powi(3);
            for c in 0..9 {
                sum[c] += om * s[c];
            }
        }
        let sig = d.stress();
        let v = d.volume();
        let scale_ = sig.iter().map(|a| a.abs()).fold(0.0, f64::max) * v;
        assert!(scale_ > 0.0);
        for a in 0..3 {
            for b in 0..3 {
                let sym = 0.5 * (sig[a * 3 + b] + sig[b * 3 + a]) * v;
                assert!(
                    (sum[a * 3 + b] + sym).abs() <= 1e-9 * scale_,
                    "{a}{b}: {} vs {}",
                    sum[a * 3 + b],
                    -sym
                );
            }
        }
    }

    #[test]
    fn disk_and_sphere_mass_and_inertia() {
        let pi = std::f64::consts::PI;
        let (m2, ii2) = mass_and_inv_inertia::<2>(1000.0, 0.5);
        assert!((m2 - 1000.0 * pi * 0.25).abs() < 1e-12);
        assert!((1.0 / ii2 - 0.5 * m2 * 0.25).abs() < 1e-12);
        let (m3, ii3) = mass_and_inv_inertia::<3>(1000.0, 0.5);
        assert!((m3 - 1000.0 * 4.0 / 3.0 * pi * 0.125).abs() < 1e-12);
        assert!((1.0 / ii3 - 0.4 * m3 * 0.25).abs() < 1e-12);
    }
}
