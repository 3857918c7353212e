//! Known-answer problems: packings whose contact forces are known exactly, with the "measured"
//! average stresses generated from the true forces by eq. 2.7 (and the accelerations, for dynamic
//! cases, from the true resultants by eqs. 3.3 and 3.6), as in ch. 2.4.1 of the thesis.

use crate::assembly::Friction;
use crate::input::{
    cross, sub, BoundaryForce, ContactMeasurement, Dim, Measurement, ParticleMeasurement,
};
use crate::noise::Rng;
use grainflow_runtime::Body;

/// A measurement with its true forces (local components, the layout of [`crate::assembly`]).
#[derive(Clone, Debug)]
pub struct Case {
    pub measurement: Measurement,
    pub truth: Vec<f64>,
    /// A friction model under which the truth is admissible.
    pub friction: Friction,
}

struct Builder {
    dim: Dim,
    particles: Vec<ParticleMeasurement>,
    contacts: Vec<ContactMeasurement>,
    /// Force on `b` from `a`, global frame.
    forces: Vec<[f64; 3]>,
    gravity: [f64; 3],
}

impl Builder {
    fn new(dim: Dim) -> Builder {
        Builder {
            dim,
            particles: vec![],
            contacts: vec![],
            forces: vec![],
            gravity: [0.0; 3],
        }
    }

    fn particle(&mut self, centre: [f64; 3], volume: f64, mass: f64) -> u64 {
        let id = self.particles.len() as u64;
        self.particles.push(ParticleMeasurement {
            id,
            centre,
            volume,
            stress: [0.0; 9],
            mass,
            acceleration: [0.0; 3],
            angular_momentum_rate: [0.0; 3],
        });
        id
    }

    fn contact(&mut self, a: Body, b: Body, point: [f64; 3], n: [f64; 3], force: [f64; 3]) {
        let t = match self.dim {
            Dim::Two => [-n[1], n[0], 0.0],
            Dim::Three => {
                // The coordinate axis least aligned with n, made orthogonal.
                let k = (0..3)
                    .min_by(|&i, &j| n[i].abs().total_cmp(&n[j].abs()))
                    .unwrap_or(0);
                let mut e = [0.0; 3];
                e[k] = 1.0;
                let s = cross(&n, &e);
                let l = s.iter().map(|x| x * x).sum::<f64>().sqrt();
                let s = [s[0] / l, s[1] / l, s[2] / l];
                cross(&s, &n)
            }
        };
        self.contacts.push(ContactMeasurement {
            a,
            b,
            point,
            normal: n,
            tangent: t,
        });
        self.forces.push(force);
    }

    /// Eq. 2.7 stresses, eq. 3.3 accelerations and eq. 3.6 angular-momentum rates from the true
    /// forces; the local components of the truth; the listed walls' total forces.
    fn finish(mut self, known_walls: &[(u32, [bool; 3])], friction: Friction) -> Case {
        let np = self.particles.len();
        let mut sum_f = vec![[0.0f64; 3]; np];
        let mut sum_m = vec![[0.0f64; 3]; np];
        let mut sum_s = vec![[0.0f64; 9]; np];
        let mut walls: Vec<(u32, [f64; 3])> = known_walls.iter().map(|w| (w.0, [0.0; 3])).collect();
        for (ct, f) in self.contacts.iter().zip(&self.forces) {
            for (body, sign) in [(ct.a, -1.0), (ct.b, 1.0)] {
                let g = [sign * f[0], sign * f[1], sign * f[2]];
                match body {
                    Body::Particle(id) => {
                        let p = id as usize;
                        let x = sub(&ct.point, &self.particles[p].centre);
                        let m = cross(&x, &g);
                        for i in 0..3 {
                            sum_f[p][i] += g[i];
                            sum_m[p][i] += m[i];
                            for j in 0..3 {
                                sum_s[p][3 * i + j] += 0.5 * (g[i] * x[j] + g[j] * x[i]);
                            }
                        }
                    }
                    Body::Wall(w) => {
                        for (ww, tot) in walls.iter_mut() {
                            if *ww == w {
                                for i in 0..3 {
                                    tot[i] += g[i];
                                }
                            }
                        }
                    }
                }
            }
        }
        for (p, pm) in self.particles.iter_mut().enumerate() {
            for i in 0..3 {
                pm.acceleration[i] = sum_f[p][i] / pm.mass + self.gravity[i];
            }
            pm.angular_momentum_rate = sum_m[p];
            for k in 0..9 {
                pm.stress[k] = sum_s[p][k] / pm.volume;
            }
            if self.dim == Dim::Two {
                pm.acceleration[2] = 0.0;
                pm.angular_momentum_rate[0] = 0.0;
                pm.angular_momentum_rate[1] = 0.0;
            }
        }
        let d = self.dim.d();
        let mut truth = Vec::with_capacity(d * self.contacts.len());
        for (ct, f) in self.contacts.iter().zip(&self.forces) {
            let s = cross(&ct.normal, &ct.tangent);
            let dirs = [ct.normal, ct.tangent, s];
            for u in dirs.iter().take(d) {
                truth.push(crate::input::dot(u, f));
            }
        }
        let boundary_forces = walls
            .into_iter()
            .zip(known_walls)
            .map(|((wall, force), (_, known))| BoundaryForce {
                wall,
                force,
                known: *known,
            })
            .collect();
        Case {
            measurement: Measurement {
                dim: self.dim,
                particles: self.particles,
                contacts: self.contacts,
                boundary_forces,
                gravity: self.gravity,
            },
            truth,
            friction,
        }
    }
}

/// A single disk of radius `r` squeezed between a bottom wall (0) and a top wall (1) by a load
/// `p` (N per unit thickness). Known answer: both normal forces `p`, no tangential force.
pub fn disk_between_walls(r: f64, p: f64) -> Case {
    let mut b = Builder::new(Dim::Two);
    let id = b.particle([0.0, 0.0, 0.0], std::f64::consts::PI * r * r, 1.0);
    let up = [0.0, 1.0, 0.0];
    b.contact(
        Body::Wall(0),
        Body::Particle(id),
        [0.0, -r, 0.0],
        up,
        [0.0, p, 0.0],
    );
    b.contact(
        Body::Particle(id),
        Body::Wall(1),
        [0.0, r, 0.0],
        up,
        [0.0, p, 0.0],
    );
    b.finish(
        &[(1, [false, true, false])],
        Friction::Coulomb {
            particle: 0.5,
            wall: 0.5,
        },
    )
}

/// Loads on a regular lattice: the normal force carried by each straight line of contacts, and a
/// symmetric tangential force `shear[d][e]` (`d ≠ e`) across every contact of direction `d`.
pub struct LatticeLoads<'a> {
    /// Normal force of the line of `d`-contacts through lattice cell `cell` (the cell's `d`
    /// coordinate is irrelevant).
    pub line: &'a dyn Fn(usize, [usize; 3]) -> f64,
    pub shear: [[f64; 3]; 3],
}

/// A regular square (2D, `n = [nx, ny, 1]`) or simple-cubic (3D) lattice of disks/spheres of
/// radius `r` in contact, inside walls (2D: bottom 0, top 1, left 2, right 3; 3D: x− 0, x+ 1,
/// y− 2, y+ 3, z− 4, z+ 5). Across every contact of direction `d` the force on the `+d` body is
/// `P_line e_d + Σ_e shear[d][e] e_e`. With a constant normal force per line and a symmetric
/// uniform shear every particle is in force and moment equilibrium, so this is an exact static
/// solution (for uniform loads, the discrete form of a uniform stress: `σ = −P/(2r)` in 2D).
/// Particles have density `rho`. The walls in `known_walls` get their boundary force recorded.
pub fn lattice(
    dim: Dim,
    n: [usize; 3],
    r: f64,
    rho: f64,
    loads: &LatticeLoads,
    known_walls: &[(u32, [bool; 3])],
    friction: Friction,
) -> Case {
    let d = dim.d();
    let n = match dim {
        Dim::Two => [n[0], n[1], 1],
        Dim::Three => n,
    };
    let vol = match dim {
        Dim::Two => std::f64::consts::PI * r * r,
        Dim::Three => 4.0 / 3.0 * std::f64::consts::PI * r * r * r,
    };
    let mut b = Builder::new(dim);
    let idx = |c: [usize; 3]| ((c[2] * n[1] + c[1]) * n[0] + c[0]) as u64;
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                let mut x = [r * (2 * i + 1) as f64, r * (2 * j + 1) as f64, 0.0];
                if dim == Dim::Three {
                    x[2] = r * (2 * k + 1) as f64;
                }
                b.particle(x, vol, rho * vol);
            }
        }
    }
    let centres: Vec<[f64; 3]> = b.particles.iter().map(|p| p.centre).collect();
    for dir in 0..d {
        let mut e = [0.0; 3];
        e[dir] = 1.0;
        let (lo, hi) = (2 * dir as u32, 2 * dir as u32 + 1);
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    let c = [i, j, k];
                    let mut f = [0.0; 3];
                    f[dir] = (loads.line)(dir, c);
                    for (o, fo) in f.iter_mut().enumerate().take(d) {
                        if o != dir {
                            *fo = loads.shear[dir][o];
                        }
                    }
                    let me = Body::Particle(idx(c));
                    let x = centres[idx(c) as usize];
                    let mut xp = x;
                    xp[dir] += r;
                    if c[dir] == 0 {
                        let mut xm = x;
                        xm[dir] -= r;
                        b.contact(Body::Wall(lo), me, xm, e, f);
                    }
                    if c[dir] + 1 == n[dir] {
                        b.contact(me, Body::Wall(hi), xp, e, f);
                    } else {
                        let mut cn = c;
                        cn[dir] += 1;
                        b.contact(me, Body::Particle(idx(cn)), xp, e, f);
                    }
                }
            }
        }
    }
    b.finish(known_walls, friction)
}

/// `y = Aᵀ x` for a CSC matrix.
fn spmv_t(a: &clarabel::algebra::CscMatrix<f64>, x: &[f64]) -> Vec<f64> {
    (0..a.n)
        .map(|j| {
            (a.colptr[j]..a.colptr[j + 1])
                .map(|p| a.nzval[p] * x[a.rowval[p]])
                .sum()
        })
        .collect()
}

/// A disordered packing with the connectivity of a square (2D) or simple-cubic (3D) lattice inside
/// walls (numbered as in [`lattice`]): centres jittered by up to `jitter · r` per axis, particle
/// radii `r (1 ± 0.2)`, contact points on the line of centres at the radius ratio, normals along
/// the line of centres (disk/sphere-like contacts). Regular lattices have self-stressed force
/// patterns in `N(K_s) ∩ N(K_m)` (e.g. a checkerboard of tangential loops in the square
/// lattice), so their forces are not unique (ch. 2.3.1); the jitter removes those symmetries.
///
/// The true forces are `f0` (normal `scale (1 + 0.3 u)`, tangential `0.1 scale u`, `u` uniform in
/// `[−1, 1]`) projected onto static equilibrium `K_m f = 0` (least-change projection
/// `f = f0 − K_mᵀ (K_m K_mᵀ)⁻¹ K_m f0`, by conjugate gradients to 1e-15). Returns `None` if a
/// projected normal force is not positive. The friction of the case is
/// `max(0.5, 1.25 max |f_t| / f_n)` so the truth is strictly admissible. Walls in `known_walls`
/// get their boundary force recorded.
pub fn disordered_static(
    dim: Dim,
    n: [usize; 3],
    r: f64,
    jitter: f64,
    scale: f64,
    seed: u64,
    known_walls: &[(u32, [bool; 3])],
) -> Option<Case> {
    let mut b = disordered_geometry(dim, n, r, 1000.0, jitter, seed);
    let mut rng = Rng::new(seed ^ 0xABCD, 0);
    let d = dim.d();
    let nc = b.contacts.len();
    let mut f0 = vec![0.0; d * nc];
    for c in 0..nc {
        f0[d * c] = scale * (1.0 + 0.3 * rng.range(-1.0, 1.0));
        for k in 1..d {
            f0[d * c + k] = 0.1 * scale * rng.range(-1.0, 1.0);
        }
    }
    let m = Measurement {
        dim,
        particles: b.particles.clone(),
        contacts: b.contacts.clone(),
        boundary_forces: vec![],
        gravity: [0.0; 3],
    };
    let v = m.validate().ok()?;
    let ops = crate::assembly::Operators::assemble(&v, crate::BranchOrigin::ParticleCentre, None);
    let km = &ops.km;
    // CG on (K_m K_mᵀ) y = K_m f0.
    let apply = |x: &[f64]| crate::assembly::spmv(km, &spmv_t(km, x));
    let rhs = crate::assembly::spmv(km, &f0);
    let mut y = vec![0.0; rhs.len()];
    let mut res = rhs.clone();
    let mut p = res.clone();
    let dotv = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let r0 = dotv(&rhs, &rhs).sqrt();
    let mut rr = dotv(&res, &res);
    for _ in 0..10 * rhs.len() + 100 {
        if rr.sqrt() <= 1e-15 * r0 {
            break;
        }
        let ap = apply(&p);
        let alpha = rr / dotv(&p, &ap);
        for i in 0..y.len() {
            y[i] += alpha * p[i];
            res[i] -= alpha * ap[i];
        }
        let rr_new = dotv(&res, &res);
        let beta = rr_new / rr;
        rr = rr_new;
        for i in 0..p.len() {
            p[i] = res[i] + beta * p[i];
        }
    }
    let corr = spmv_t(km, &y);
    let f: Vec<f64> = f0.iter().zip(&corr).map(|(a, c)| a - c).collect();
    let mut mu_needed = 0.0f64;
    for c in 0..nc {
        let fn_ = f[d * c];
        if fn_ <= 0.0 {
            return None;
        }
        let ft = (1..d).map(|k| f[d * c + k].powi(2)).sum::<f64>().sqrt();
        mu_needed = mu_needed.max(ft / fn_);
    }
    let mu = (1.25 * mu_needed).max(0.5);
    for c in 0..nc {
        let dirs = v.dirs[c];
        b.forces[c] = std::array::from_fn(|i| (0..d).map(|k| f[d * c + k] * dirs[k][i]).sum());
    }
    Some(b.finish(
        known_walls,
        Friction::Coulomb {
            particle: mu,
            wall: mu,
        },
    ))
}

/// The geometry of [`disordered_static`], all forces zero.
fn disordered_geometry(
    dim: Dim,
    n: [usize; 3],
    r: f64,
    rho: f64,
    jitter: f64,
    seed: u64,
) -> Builder {
    let d = dim.d();
    let n = match dim {
        Dim::Two => [n[0], n[1], 1],
        Dim::Three => n,
    };
    let mut rng = Rng::new(seed, 0);
    let mut b = Builder::new(dim);
    let idx = |c: [usize; 3]| (c[2] * n[1] + c[1]) * n[0] + c[0];
    let mut radii = vec![];
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                let mut x = [r * (2 * i + 1) as f64, r * (2 * j + 1) as f64, 0.0];
                if dim == Dim::Three {
                    x[2] = r * (2 * k + 1) as f64;
                }
                for xi in x.iter_mut().take(d) {
                    *xi += jitter * r * rng.range(-1.0, 1.0);
                }
                let rp = r * rng.range(0.8, 1.2);
                let vol = match dim {
                    Dim::Two => std::f64::consts::PI * rp * rp,
                    Dim::Three => 4.0 / 3.0 * std::f64::consts::PI * rp * rp * rp,
                };
                b.particle(x, vol, rho * vol);
                radii.push(rp);
            }
        }
    }
    for dir in 0..d {
        let mut e = [0.0; 3];
        e[dir] = 1.0;
        let (lo, hi) = (2 * dir as u32, 2 * dir as u32 + 1);
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    let c = [i, j, k];
                    let p = idx(c);
                    let x = b.particles[p].centre;
                    let me = Body::Particle(p as u64);
                    if c[dir] == 0 {
                        let mut xm = x;
                        xm[dir] -= radii[p];
                        b.contact(Body::Wall(lo), me, xm, e, [0.0; 3]);
                    }
                    if c[dir] + 1 == n[dir] {
                        let mut xp = x;
                        xp[dir] += radii[p];
                        b.contact(me, Body::Wall(hi), xp, e, [0.0; 3]);
                    } else {
                        let mut cn = c;
                        cn[dir] += 1;
                        let q = idx(cn);
                        let y = b.particles[q].centre;
                        let dv = sub(&y, &x);
                        let l = crate::input::dot(&dv, &dv).sqrt();
                        let nrm = [dv[0] / l, dv[1] / l, dv[2] / l];
                        let t = radii[p] / (radii[p] + radii[q]);
                        let pt = std::array::from_fn(|i| x[i] + t * dv[i]);
                        b.contact(me, Body::Particle(q as u64), pt, nrm, [0.0; 3]);
                    }
                }
            }
        }
    }
    b
}

/// The disordered packing of [`disordered_static`] (jitter 0.3) with independent random forces on every contact (normal in
/// `[0.5, 1.5] · scale`, tangential inside `0.8 μ` of the Coulomb cone), so particles accelerate
/// and spin; accelerations and angular-momentum rates follow from eqs. 3.3 and 3.6. A known
/// answer for the dynamic equations (eqs. 3.7–3.18) with exact kinematics.
pub fn random_lattice(
    dim: Dim,
    n: [usize; 3],
    r: f64,
    rho: f64,
    scale: f64,
    mu: f64,
    seed: u64,
) -> Case {
    let friction = Friction::Coulomb {
        particle: mu,
        wall: mu,
    };
    let mut b = disordered_geometry(dim, n, r, rho, 0.3, seed);
    let mut rng = Rng::new(seed ^ 0x5EED, 0);
    for c in 0..b.contacts.len() {
        let ct = &b.contacts[c];
        let fnrm = scale * rng.range(0.5, 1.5);
        let s = cross(&ct.normal, &ct.tangent);
        let (q1, q2) = match dim {
            Dim::Two => (0.8 * mu * fnrm * rng.range(-1.0, 1.0), 0.0),
            Dim::Three => {
                let rad = 0.8 * mu * fnrm * rng.uniform().sqrt();
                let th = 2.0 * std::f64::consts::PI * rng.uniform();
                (rad * th.cos(), rad * th.sin())
            }
        };
        b.forces[c] = std::array::from_fn(|i| fnrm * ct.normal[i] + q1 * ct.tangent[i] + q2 * s[i]);
    }
    b.finish(&[], friction)
}

/// A square block (half-size `h`, 2D) resting on a horizontal wall on its two bottom corners under
/// a gravity tilted by `theta` (an incline of angle `theta`). Exact forces: the tangential load
/// `m g sin θ` is shared equally by the two corners, the normal ones follow from moment balance,
/// `N₁,₂ = (m g cos θ ± m g sin θ)/2`. Feasible with Coulomb friction iff `μ ≥ tan θ` (the split
/// of friction between the corners is free); the truth itself needs
/// `μ ≥ tan θ / (1 − tan θ)`.
pub fn block_on_incline(h: f64, mass: f64, theta: f64, g: f64) -> Case {
    let mut b = Builder::new(Dim::Two);
    b.gravity = [-g * theta.sin(), -g * theta.cos(), 0.0];
    let id = b.particle([0.0, h, 0.0], 4.0 * h * h, mass);
    let (t, nrm) = (mass * g * theta.sin(), mass * g * theta.cos());
    let up = [0.0, 1.0, 0.0];
    let n1 = 0.5 * (nrm + t);
    let n2 = 0.5 * (nrm - t);
    b.contact(
        Body::Wall(0),
        Body::Particle(id),
        [-h, 0.0, 0.0],
        up,
        [0.5 * t, n1, 0.0],
    );
    b.contact(
        Body::Wall(0),
        Body::Particle(id),
        [h, 0.0, 0.0],
        up,
        [0.5 * t, n2, 0.0],
    );
    let mut case = b.finish(
        &[],
        Friction::Coulomb {
            particle: 1.0,
            wall: 1.0,
        },
    );
    // The block is at rest: the computed accelerations are round-off; make them exact zeros.
    for p in &mut case.measurement.particles {
        p.acceleration = [0.0; 3];
        p.angular_momentum_rate = [0.0; 3];
    }
    case
}

/// The local sub-problem (ch. 2.4.3) of a case on the particles `ids`, with its part of the truth
/// ([`Measurement::local`]). `None` if an id is missing.
pub fn local(case: &Case, ids: &[u64]) -> Option<Case> {
    let (m, map) = case.measurement.local(ids).ok()?;
    let d = m.dim.d();
    let truth = map
        .iter()
        .flat_map(|&c| case.truth[d * c..d * c + d].iter().copied())
        .collect();
    Some(Case {
        measurement: m,
        truth,
        friction: case.friction,
    })
}
