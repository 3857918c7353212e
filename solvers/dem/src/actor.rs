//! The `dem` actor: the [`Dem`] solver behind the runtime's [`Actor`] trait, and its registration.

use crate::config::{setup, DemParams};
use crate::geom::{dot, pad3, scale, sub};
use crate::solver::{Dem, DemState};
use grainflow_runtime::actor::{decode_state, encode_state};
use grainflow_runtime::Seg::K;
use grainflow_runtime::{
    Actor, ActorEntry, ActorError, AdvanceReport, Body, BuildCtx, ConfigError, ContactSet, Field,
    FieldData, FieldKind, ParamDoc, ParticleSet, PortSpec, Ports, Registry, SubSteps, Time, Window,
};

/// A DEM solver as an actor.
pub struct DemActor<const D: usize> {
    pub dem: Dem<D>,
}

/// Port names and kinds (units for 3D; in 2D forces are per unit thickness); the `intruder_*`
/// ports exist when the configuration has an intruder.
pub fn ports_for(dim: usize, intruder: bool) -> Ports {
    let (n, j, kg) = if dim == 2 {
        ("N/m", "J/m", "kg/m")
    } else {
        ("N", "J", "kg")
    };
    let mut produces = vec![
        PortSpec::new(
            "particles",
            FieldKind::Particles,
            "m",
            "positions, radii, ids, velocities",
        ),
        PortSpec::new(
            "kinetic_energy",
            FieldKind::Scalar,
            j,
            "translational + rotational kinetic energy",
        ),
        PortSpec::new(
            "wall_force",
            FieldKind::Vector,
            n,
            "force the particles exert on each wall, [Fx, Fy, Fz] per wall in wall order",
        ),
        PortSpec::new(
            "coordination",
            FieldKind::Scalar,
            "1",
            "coordination number Z = 2 N_c / N (particle-particle contacts)",
        ),
        PortSpec::new(
            "stress",
            FieldKind::Vector,
            "Pa",
            "contact stress tensor by eq. (4.7), row-major 3x3, compression positive",
        ),
        PortSpec::new(
            "solid_fraction",
            FieldKind::Scalar,
            "1",
            "particle volume (2D: area) over domain volume",
        ),
        PortSpec::new(
            "contacts",
            FieldKind::Contacts,
            n,
            "contact records: bodies, point, normal a->b, tangent, force on b",
        ),
        PortSpec::new(
            "effective_friction",
            FieldKind::Scalar,
            "1",
            "sigma_yx / sigma_yy of the eq. (4.7) stress",
        ),
        PortSpec::new(
            "particle_stress",
            FieldKind::TensorOnParticles,
            "Pa",
            "average stress of each particle by eq. (2.7), row-major 3x3, tension positive",
        ),
        PortSpec::new(
            "particle_mass",
            FieldKind::ScalarOnParticles,
            kg,
            "mass of each particle (2D: per unit thickness), in `particles` order",
        ),
        PortSpec::new(
            "particle_acceleration",
            FieldKind::VectorOnParticles,
            "m/s^2",
            "centre-of-mass acceleration F/m of each particle (zero while driven)",
        ),
    ];
    if intruder {
        produces.extend([
            PortSpec::new(
                "intruder_id",
                FieldKind::Scalar,
                "1",
                "particle id of the intruder in `particles`, `contacts`, `particle_mass`",
            ),
            PortSpec::new(
                "intruder_position",
                FieldKind::Vector,
                "m",
                "intruder centre [x, y, z]",
            ),
            PortSpec::new(
                "intruder_velocity",
                FieldKind::Vector,
                "m/s",
                "intruder velocity [vx, vy, vz]",
            ),
            PortSpec::new(
                "intruder_force",
                FieldKind::Vector,
                n,
                "total contact force on the intruder [Fx, Fy, Fz] (gravity excluded)",
            ),
        ]);
    }
    Ports {
        produces,
        consumes: Vec::new(),
    }
}

fn default_ports() -> Ports {
    ports_for(3, true)
}

/// A unit vector perpendicular to `n` (for the tangent of a contact without tangential force).
fn perpendicular<const D: usize>(n: &[f64; D]) -> [f64; 3] {
    let n3 = pad3(n);
    if D == 2 {
        return [-n3[1], n3[0], 0.0];
    }
    let a = if n3[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let c = [
        n3[1] * a[2] - n3[2] * a[1],
        n3[2] * a[0] - n3[0] * a[2],
        n3[0] * a[1] - n3[1] * a[0],
    ];
    let l = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
    [c[0] / l, c[1] / l, c[2] / l]
}

/// Unit tangent of a contact, orthogonal to `n` to round-off: along the tangential force where it is
/// resolvable, otherwise any perpendicular. In 2D it is the perpendicular of `n` signed by the
/// tangential force (a tangent taken from a tiny tangential force by subtraction would carry
/// cancellation error: n·t ~ 1e-6 was seen, which GEM rightly rejects).
fn tangent_of<const D: usize>(n: &[f64; D], f: &[f64; D]) -> [f64; 3] {
    let ft = sub(f, &scale(n, dot(f, n)));
    let perp = perpendicular(n);
    if D == 2 {
        let s = ft[0] * perp[0] + ft[1] * perp[1];
        return if s < 0.0 {
            [-perp[0], -perp[1], 0.0]
        } else {
            perp
        };
    }
    let l = dot(&ft, &ft).sqrt();
    if l > 1e-8 * dot(f, f).sqrt() {
        // Second Gram-Schmidt pass against n, then normalise.
        let t = scale(&ft, 1.0 / l);
        let t = sub(&t, &scale(n, dot(&t, n)));
        pad3(&scale(&t, 1.0 / dot(&t, &t).sqrt()))
    } else {
        perp
    }
}

impl<const D: usize> DemActor<D> {
    /// Contact records (particle pairs in contact, then particle-wall contacts).
    pub fn contact_set(&self) -> ContactSet {
        let d = &self.dem;
        let mut c = ContactSet {
            dim: D as u8,
            ..ContactSet::default()
        };
        for p in d.pairs_in_contact() {
            let (i, j) = (d.pairs.i[p] as usize, d.pairs.j[p] as usize);
            let s = d.separation(j, i); // x_j - x_i
            let dist = dot(&s, &s).sqrt();
            let n = scale(&s, 1.0 / dist); // from i to j
            let delta = d.r[i] + d.r[j] - dist;
            let point = crate::geom::axpy(&d.x[i], d.r[i] - 0.5 * delta, &n);
            let f_on_j = scale(&d.out[p].f, -1.0);
            c.a.push(Body::Particle(d.id[i]));
            c.b.push(Body::Particle(d.id[j]));
            c.points.push(pad3(&point));
            c.normals.push(pad3(&n));
            c.tangents.push(tangent_of(&n, &f_on_j));
            c.forces.push(pad3(&f_on_j));
        }
        let nw = d.walls.len();
        for i in 0..d.len() {
            for (wi, wl) in d.walls.iter().enumerate() {
                let f = d.wall_f[i * nw + wi];
                if f.iter().all(|a| *a == 0.0) {
                    continue;
                }
                // on the wall
                let (h, n) = wl.gap_normal(&d.x[i]);
                let point = crate::geom::axpy(&d.x[i], -h, &n);
                c.a.push(Body::Wall(wi as u32));
                c.b.push(Body::Particle(d.id[i]));
                c.points.push(pad3(&point));
                c.normals.push(pad3(&n));
                c.tangents.push(tangent_of(&n, &f));
                c.forces.push(pad3(&f));
            }
        }
        c
    }

    /// Coordination number `Z = 2 N_c / N` over particle-particle contacts.
    pub fn coordination(&self) -> f64 {
        let (pp, _) = self.dem.contact_counts();
        2.0 * pp as f64 / self.dem.len().max(1) as f64
    }
}

impl<const D: usize> Actor for DemActor<D> {
    fn ports(&self) -> Ports {
        ports_for(D, self.dem.intruder.is_some())
    }

    fn stable_step(&self) -> f64 {
        self.dem.stable_step()
    }

    fn advance(&mut self, window: &Window<'_>) -> Result<AdvanceReport, ActorError> {
        let dt = self.dem.stable_step();
        let sub = SubSteps::new(window.start, window.end, dt).map_err(ActorError::Unstable)?;
        // the scheduler's clock is exact (ticks); the solver's summed one is re-anchored to it
        self.dem.time = window.start.secs();
        // the contact records are read at the window's end only (ports, couplers, snapshots)
        let last = sub.count().saturating_sub(1) as usize;
        for (k, (_, h)) in sub.iter().enumerate() {
            self.dem
                .step_recording(h, k == last)
                .map_err(ActorError::Unstable)?;
        }
        Ok(AdvanceReport {
            substeps: sub.count(),
        })
    }

    fn publish(&mut self, port: &str, _now: Time) -> Result<Field, ActorError> {
        let units = self.ports();
        let unit = units
            .produced(port)
            .map(|p| p.unit.clone())
            .ok_or_else(|| ActorError::Fatal(format!("dem has no port `{port}`")))?;
        let d = &self.dem;
        let data = match port {
            "particles" => FieldData::Particles(ParticleSet {
                dim: D as u8,
                ids: d.id.clone(),
                positions: d.x.iter().map(pad3).collect(),
                radii: d.r.clone(),
                velocities: d.v.iter().map(pad3).collect(),
            }),
            "kinetic_energy" => FieldData::Scalar(d.kinetic_energy()),
            "wall_force" => {
                FieldData::Vector(d.walls.iter().flat_map(|w| pad3(&w.force)).collect())
            }
            "coordination" => FieldData::Scalar(self.coordination()),
            "stress" => FieldData::Vector(d.stress().to_vec()),
            "solid_fraction" => FieldData::Scalar(d.solid_fraction()),
            "effective_friction" => {
                let s = d.stress();
                FieldData::Scalar(if s[4] != 0.0 { s[3] / s[4] } else { 0.0 })
            }
            "contacts" => FieldData::Contacts(self.contact_set()),
            "particle_stress" => FieldData::TensorOnParticles(d.particle_stress()),
            "particle_mass" => FieldData::ScalarOnParticles(d.m.clone()),
            "particle_acceleration" => FieldData::VectorOnParticles(
                (0..d.len()).map(|i| pad3(&d.acceleration(i))).collect(),
            ),
            "intruder_id" | "intruder_position" | "intruder_velocity" | "intruder_force" => {
                let i = d
                    .intruder
                    .and_then(|id| d.index_of(id))
                    .ok_or_else(|| ActorError::Fatal("dem: no intruder".into()))?;
                match port {
                    "intruder_id" => FieldData::Scalar(d.id[i] as f64),
                    "intruder_position" => FieldData::Vector(pad3(&d.x[i]).to_vec()),
                    "intruder_velocity" => FieldData::Vector(pad3(&d.v[i]).to_vec()),
                    _ => FieldData::Vector(pad3(&d.contact_force(i)).to_vec()),
                }
            }
            _ => return Err(ActorError::Fatal(format!("dem has no port `{port}`"))),
        };
        Ok(Field::new(&unit, data))
    }

    fn snapshot(&self) -> Result<Vec<u8>, ActorError> {
        encode_state(&self.dem.state())
    }

    fn restore(&mut self, snapshot: &[u8]) -> Result<(), ActorError> {
        let s: DemState = decode_state(snapshot)?;
        self.dem.set_state(s).map_err(ActorError::Fatal)
    }
}

/// The documented parameters of kind `dem`.
pub static PARAMS: &[ParamDoc] = &[
    ParamDoc { name: "dimension", unit: "1", default: "3", doc: "2: disks per unit thickness (forces in N/m), 3: spheres" },
    ParamDoc { name: "model", unit: "", default: "hertz", doc: "contact model: `linear` (spring-dashpot + Coulomb slider, ch. 2.4) or `hertz` (ch. 4.3.1)" },
    ParamDoc { name: "limit_damping", unit: "", default: "false", doc: "clamp the total normal force (elastic + viscous) at >= 0, as LAMMPS' limit_damping: a damped contact never pulls as it separates (restitution rises; off = the thesis' law)" },
    ParamDoc { name: "material", unit: "", default: "required", doc: "one material for all particles: {density, kn, kt, damping_ratio | restitution (linear), gamma_n (hertz), mu}" },
    ParamDoc { name: "materials", unit: "", default: "none", doc: "list of materials (instead of `material`), indexed by particles' `materials`" },
    ParamDoc { name: "material.density", unit: "kg/m^3", default: "required", doc: "grain density (2D mass is rho*pi*r^2 per unit thickness)" },
    ParamDoc { name: "material.kn", unit: "N/m (linear) | Pa (hertz)", default: "required", doc: "normal stiffness; hertz: force per area, F = R* kn delta^{3/2}; unlike materials mix by the harmonic mean (series springs)" },
    ParamDoc { name: "material.youngs_modulus", unit: "Pa", default: "none", doc: "with poisson_ratio, instead of kn: kn = (4/3) E* (hertz, 3D) or (pi/4) E* (linear, 2D), E* = E / (2 (1 - nu^2))" },
    ParamDoc { name: "material.poisson_ratio", unit: "1", default: "none", doc: "Poisson ratio nu in [-1, 0.5], with youngs_modulus" },
    ParamDoc { name: "material.kt", unit: "N/m | Pa", default: "kn (linear), kn/2 (hertz)", doc: "tangential stiffness" },
    ParamDoc { name: "material.damping_ratio", unit: "1", default: "0", doc: "linear: normal damping ratio zeta in [0,1)" },
    ParamDoc { name: "material.restitution", unit: "1", default: "none", doc: "linear: restitution e in (0,1], sets zeta = -ln e / sqrt(pi^2 + ln^2 e)" },
    ParamDoc { name: "material.gamma_n", unit: "1/(m s)", default: "0", doc: "hertz: viscous coefficient gamma_n" },
    ParamDoc { name: "material.mu", unit: "1", default: "0", doc: "particle-particle friction coefficient mu_p" },
    ParamDoc { name: "particles", unit: "", default: "required", doc: "`explicit: {positions, radii, velocities?, angular_velocities?, materials?}` or `random: {count, radius_min, radius_max, sizes?: uniform | bidisperse, lo?, hi?, seed?, material?, speed?, compress_to?: {stress (Pa), wall (index into walls), tolerance? (0.005), damping? (1/s), max_steps? (2e6)}}` (seeded loose packing, optionally compressed to a wall stress before the start)" },
    ParamDoc { name: "domain", unit: "m", default: "required", doc: "box {lo, hi, periodic?: [bool per axis]}" },
    ParamDoc { name: "walls", unit: "", default: "[]", doc: "flat walls [{axis: x|y|z, side: lower|upper, position? (m), mu?, motion?: fixed | {velocity: m/s} | {servo: {stress: Pa, gain?: m/(N s)}}, tangential_velocity? (m/s), material? (index; default the particle's)} | {axis, cylinder: {centre (m), radius (m)}, mu?, material?} (fixed, 3D, particles inside)]" },
    ParamDoc { name: "intruder", unit: "", default: "none", doc: "rigid intruder (ch. 3.4), appended as the last particle: {radius (m), position (m), material: {...}, velocity? (m/s at release), release_time? (s, held fixed before), impact_speed? (m/s: placed at release to hit the first grain below at this speed)}" },
    ParamDoc { name: "gravity", unit: "m/s^2", default: "0", doc: "gravity vector, one component per dimension" },
    ParamDoc { name: "global_damping", unit: "1/s", default: "0", doc: "background viscous damping F -= c m v (quasi-static relaxation only)" },
    ParamDoc { name: "skin", unit: "diameters", default: "0.1", doc: "Verlet skin as a fraction of the largest diameter" },
    ParamDoc { name: "max_overlap", unit: "radii", default: "0.1", doc: "overlap beyond this fraction of the smaller radius is an instability" },
    ParamDoc { name: "dt_fraction", unit: "1", default: "0.05", doc: "step = fraction x contact duration of the stiffest pair" },
    ParamDoc { name: "sort_particles", unit: "", default: "true", doc: "reorder particles cell by cell at neighbour-list rebuilds for memory locality (outputs carry ids)" },
    ParamDoc { name: "hertz_ref_overlap", unit: "radii", default: "0.01", doc: "hertz: overlap at which the stable-step stiffness is linearised (or the largest present)" },
];

fn build(ctx: &BuildCtx<'_>) -> Result<Box<dyn Actor>, ConfigError> {
    let p: DemParams = ctx.parse()?;
    match p.dimension {
        2 => Ok(Box::new(build_dim::<2>(ctx, &p)?)),
        3 => Ok(Box::new(build_dim::<3>(ctx, &p)?)),
        d => Err(ctx.error(
            "dimension",
            format!("must be 2 (disks) or 3 (spheres); got {d}"),
        )),
    }
}

/// Builds a `D`-dimensional DEM actor from parsed params.
pub fn build_dim<const D: usize>(
    ctx: &BuildCtx<'_>,
    p: &DemParams,
) -> Result<DemActor<D>, ConfigError> {
    let s = setup::<D>(ctx, p)?;
    let compression = crate::config::compression(ctx, p, &s)?;
    let mut dem = Dem::new(s).map_err(|m| {
        ctx.error(
            "particles",
            format!("initial state is not valid: {m}; separate overlapping particles or raise `max_overlap`"),
        )
    })?;
    if let Some(c) = compression {
        crate::packing::compress_with_wall(&mut dem, &c)
            .map_err(|m| ctx.error_at(&[K("particles"), K("random"), K("compress_to")], m))?;
    }
    Ok(DemActor { dem })
}

/// Registers kinds `dem` and `dem_shear` ([`crate::shear_actor`]).
pub fn register(reg: &mut Registry) {
    reg.register_actor(ActorEntry {
        kind: "dem",
        doc: "discrete element method: 2D disks / 3D spheres, linear or Hertz contacts with tangential history, flat and servo walls, periodic axes (Hurley 2015 ch. 2.4, 4.3.1)",
        params: PARAMS,
        ports: default_ports,
        build,
    });
    crate::shear_actor::register(reg);
}

#[cfg(test)]
mod tests {
    use super::*;
    use grainflow_runtime::{Inputs, Node};

    const PILE: &str = r#"
dimension: 3
model: hertz
material: {density: 2500, kn: 1.0e8, gamma_n: 1.0e7, mu: 0.3}
particles:
  random: {count: 120, radius_min: 0.8e-3, radius_max: 1.2e-3, seed: 3, speed: 0.05}
domain: {lo: [0, 0, 0], hi: [0.01, 0.02, 0.01], periodic: [true, false, true]}
walls:
  - {axis: "y", side: lower, mu: 0.3}
  - {axis: 1, side: upper, motion: {velocity: 0.01}}
gravity: [0, -9.81, 0]
"#;

    fn build_yaml(text: &str) -> Result<Box<dyn Actor>, ConfigError> {
        let node = Node::parse(text, "test.yaml")?;
        let mut reg = Registry::new();
        register(&mut reg);
        let e = reg.actor("dem").ok_or_else(|| ConfigError {
            loc: None,
            path: String::new(),
            msg: "not registered".into(),
        })?;
        (e.build)(&test_ctx(&node))
    }

    fn test_ctx(node: &Node) -> BuildCtx<'_> {
        BuildCtx {
            name: "dem",
            params: node,
            path: "actors[0].params".into(),
            seed: 1,
            base_dir: ".".into(),
        }
    }

    fn window(a: f64, b: f64, inputs: &Inputs) -> Window<'_> {
        Window {
            start: Time::from_secs(a),
            end: Time::from_secs(b),
            inputs,
        }
    }

    #[test]
    fn builds_from_yaml_and_publishes_every_port() {
        let mut a = build_yaml(PILE).unwrap();
        let inputs = Inputs::default();
        let dt = a.stable_step();
        assert!(dt.is_finite() && dt > 0.0);
        let rep = a.advance(&window(0.0, 2e-3, &inputs)).unwrap();
        assert!(rep.substeps >= 1);
        for p in a.ports().produces {
            let f = a.publish(&p.name, Time::from_secs(2e-3)).unwrap();
            assert_eq!(f.kind(), p.kind, "{}", p.name);
            assert!(!f.data.has_non_finite(), "{}", p.name);
        }
        let Ok(Field {
            data: FieldData::Vector(s),
            ..
        }) = a.publish("stress", Time::ZERO)
        else {
            panic!("stress is a vector")
        };
        assert_eq!(s.len(), 9);
        assert!(a.publish("nope", Time::ZERO).is_err());
    }

    #[test]
    fn snapshot_restore_is_bit_identical() {
        let mut a = build_yaml(PILE).unwrap();
        let inputs = Inputs::default();
        // let contacts (and tangential history) form first
        a.advance(&window(0.0, 0.02, &inputs)).unwrap();
        let snap = a.snapshot().unwrap();
        a.advance(&window(0.02, 0.03, &inputs)).unwrap();
        let first = a.snapshot().unwrap();
        a.restore(&snap).unwrap();
        a.advance(&window(0.02, 0.03, &inputs)).unwrap();
        let second = a.snapshot().unwrap();
        assert_eq!(first, second);
        // and the state did change over the window
        assert_ne!(snap, first);
    }

    #[test]
    fn bad_parameters_are_located_config_errors() {
        let cases: &[(&str, &str, &str)] = &[
            ("dimension: 3\n", "dimension: 4\n", "dimension"),
            ("kn: 1.0e8", "kn: -1.0", "material.kn"),
            ("gamma_n: 1.0e7", "restitution: 0.5", "material.restitution"),
            (
                "{axis: \"y\", side: lower, mu: 0.3}",
                "{axis: x, side: lower}",
                "walls[0].axis",
            ),
            (
                "{axis: \"y\", side: lower, mu: 0.3}",
                "{axis: true, side: lower}",
                "is not an axis",
            ),
            (
                "{axis: \"y\", side: lower, mu: 0.3}",
                "{axis: 1, side: left}",
                "walls[0].side",
            ),
            ("count: 120", "count: 100000", "particles.random.count"),
            ("gravity: [0, -9.81, 0]", "gravity: [0, -9.81]", "gravity"),
            ("seed: 3", "seed: 3, colour: red", "colour"),
            (
                "hi: [0.01, 0.02, 0.01]",
                "hi: [0.003, 0.02, 0.01]",
                "domain.periodic",
            ),
            ("model: hertz", "model: hooke", "model"),
            (
                "model: hertz",
                "model: hertz\nlimit_damping: 1",
                "limit_damping",
            ),
            (
                "speed: 0.05",
                "speed: 0.05, compress_to: {stress: 1.0e3, wall: 5}",
                "particles.random.compress_to.wall",
            ),
            (
                "speed: 0.05",
                "speed: 0.05, compress_to: {stress: -1.0, wall: 1}",
                "particles.random.compress_to.stress",
            ),
            (
                "speed: 0.05",
                "speed: 0.05, compress_to: {stress: 1.0e3, wall: 1, tolerance: 0.7}",
                "particles.random.compress_to.tolerance",
            ),
            (
                "speed: 0.05",
                "speed: 0.05, compress_to: {stress: 1.0e3, wall: 1, max_steps: 10}",
                "particles.random.compress_to.max_steps",
            ),
            (
                "speed: 0.05",
                "speed: 0.05, compress_to: {stress: 1.0e3, wall: 1, damping: -2.0}",
                "particles.random.compress_to.damping",
            ),
            (
                "speed: 0.05",
                "speed: 0.05, compress_to: {stress: 1.0e3}",
                "wall",
            ),
        ];
        for (from, to, field) in cases {
            let text = PILE.replacen(from, to, 1);
            assert_ne!(text, PILE, "{from}");
            let e = build_yaml(&text)
                .err()
                .unwrap_or_else(|| panic!("{to} accepted"));
            let s = e.to_string();
            assert!(s.contains(field), "{to}: {s}");
            assert!(e.loc.is_some_and(|l| l.line > 0), "{to}: not located: {s}");
        }
    }

    /// `limit_damping: true` in YAML reaches the solver, and with it no contact pulls: the
    /// settling pile's pair normal forces are all >= 0 at every step (and some are < 0
    /// without it).
    #[test]
    fn limit_damping_from_yaml_keeps_normal_forces_repulsive() {
        let most_attractive = |text: &str| {
            let node = Node::parse(text, "test.yaml").unwrap();
            let ctx = test_ctx(&node);
            let p: DemParams = ctx.parse().unwrap();
            let mut a = build_dim::<3>(&ctx, &p).unwrap();
            let d = &mut a.dem;
            let dt = d.stable_step();
            let mut worst = 0.0f64;
            for _ in 0..4000 {
                d.step(dt).unwrap();
                for q in 0..d.pairs.len() {
                    let l = d.separation(d.pairs.i[q] as usize, d.pairs.j[q] as usize);
                    worst = worst.min(crate::geom::dot(&d.out[q].f, &l));
                }
            }
            (p.limit_damping, d.limit_damping, worst)
        };
        let on = PILE.replacen("model: hertz", "model: hertz\nlimit_damping: true", 1);
        assert_eq!(most_attractive(&on), (true, true, 0.0));
        let (asked, set, worst) = most_attractive(PILE);
        assert!(!asked && !set && worst < 0.0, "{worst}");
    }

    #[test]
    fn overlap_beyond_limit_is_an_instability() {
        // two spheres thrown together far too fast for the step: the overlap limit trips
        let text = r#"
dimension: 3
model: linear
material: {density: 2500, kn: 10.0}
particles:
  explicit:
    positions: [[0, 0, 0], [2.1e-3, 0, 0]]
    radii: [1.0e-3, 1.0e-3]
    velocities: [[5, 0, 0], [-5, 0, 0]]
domain: {lo: [-1, -1, -1], hi: [1, 1, 1]}
"#;
        let mut a = build_yaml(text).unwrap();
        let inputs = Inputs::default();
        let r = a.advance(&window(0.0, 1e-3, &inputs));
        assert!(matches!(r, Err(ActorError::Unstable(_))), "{r:?}");
    }

    /// The ch. 2.4 oedometer's 58 disks (`scenarios/dem_oedometer_2d.yaml`'s params) as a seeded
    /// random loose packing compressed to 30 kPa by the top wall (`compress_to`): the same seed
    /// gives the same packing bit for bit (positions, velocities, radii, wall position), and the
    /// top wall carries 30 kPa x 0.04 m within the requested tolerance (0.005; measured
    /// -3.4e-3). About 10 s per build (some 2e5 steps of 58 disks).
    #[test]
    fn compress_to_is_reproducible_and_reaches_the_stress() {
        let text = |seed: u64| {
            format!(
                r#"
dimension: 2
model: linear
material: {{ density: 2650, kn: 67.5e6, kt: 67.5e6, damping_ratio: 0.3, mu: 0.5 }}
particles:
  random:
    count: 58
    radius_min: 2.5e-3
    radius_max: 4.0e-3
    seed: {seed}
    compress_to: {{ stress: 30.0e3, wall: 3, tolerance: 0.005, damping: 200.0 }}
domain: {{ lo: [0, 0], hi: [0.04, 0.16] }}
walls:
  - {{ axis: "x", side: lower }}
  - {{ axis: "x", side: upper }}
  - {{ axis: "y", side: lower }}
  - {{ axis: "y", side: upper, motion: {{ servo: {{ stress: 30.0e3 }} }} }}
"#
            )
        };
        let build = |seed: u64| {
            let t = text(seed);
            let node = Node::parse(&t, "test.yaml").unwrap();
            let ctx = test_ctx(&node);
            let p: DemParams = ctx.parse().unwrap();
            build_dim::<2>(&ctx, &p).unwrap().dem
        };
        let (a, b) = (build(2015), build(2015));
        let bits = |d: &Dem<2>| -> Vec<u64> {
            d.x.iter()
                .flatten()
                .chain(d.v.iter().flatten())
                .chain(d.r.iter())
                .map(|v| v.to_bits())
                .collect()
        };
        assert_eq!(bits(&a), bits(&b));
        assert_eq!(a.walls[3].pos.to_bits(), b.walls[3].pos.to_bits());
        {
            let w = &a.walls[3];
            let push = -dot(&w.force, &w.normal());
            let rel = push / (30.0e3 * 0.04) - 1.0;
            println!(
                "top wall {push:.2} N/m, relative error {rel:.2e}, at y = {:.4} m",
                w.pos
            );
            assert!(rel.abs() < 0.005, "{rel}");
            assert!(w.pos < 0.16, "the wall moved in");
        }
    }
}
