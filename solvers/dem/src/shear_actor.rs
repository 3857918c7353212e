//! The `dem_shear` actor: the simple-shear cell of ch. 4.3.1 ([`crate::shear`]) as a runtime
//! actor, with the friction-law diagnostics as time series and running averages.
//!
//! At build the cell is generated (seeded), compressed to the confining pressure and set to the
//! wall speed of `inertial_number`. Every window end it samples [`shear::sample`]; once the
//! shear strain exceeds `transient_strain` the samples enter the averages.

use crate::actor::{ports_for, DemActor};
use crate::shear::{self, Averages, Sample, ShearSpec};
use grainflow_runtime::actor::{decode_state, encode_state};
use grainflow_runtime::{
    Actor, ActorEntry, ActorError, AdvanceReport, BuildCtx, ConfigError, Field, FieldData,
    FieldKind, ParamDoc, PortSpec, Ports, Registry, SubSteps, Time, Window,
};
use serde::Deserialize;

/// `params:` of a `dem_shear` actor (SI units).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShearParams {
    #[serde(default = "d_free")]
    pub free: usize,
    #[serde(default = "d_width")]
    pub width: f64,
    #[serde(default = "d_diameter")]
    pub diameter: f64,
    #[serde(default = "d_density")]
    pub density: f64,
    #[serde(default = "d_pressure")]
    pub pressure: f64,
    #[serde(default = "d_ratio")]
    pub stiffness_ratio: f64,
    #[serde(default = "d_mu")]
    pub mu: f64,
    #[serde(default = "d_e")]
    pub restitution: f64,
    pub inertial_number: f64,
    #[serde(default = "d_transient")]
    pub transient_strain: f64,
    #[serde(default = "d_dtf")]
    pub dt_fraction: f64,
    #[serde(default)]
    pub seed: Option<u64>,
}

fn d_free() -> usize {
    ShearSpec::quick().free
}
fn d_width() -> f64 {
    ShearSpec::quick().width
}
fn d_diameter() -> f64 {
    ShearSpec::default().d
}
fn d_density() -> f64 {
    ShearSpec::default().density
}
fn d_pressure() -> f64 {
    ShearSpec::default().pressure
}
fn d_ratio() -> f64 {
    ShearSpec::default().stiffness_ratio
}
fn d_mu() -> f64 {
    ShearSpec::default().mu
}
fn d_e() -> f64 {
    ShearSpec::default().restitution
}
fn d_transient() -> f64 {
    0.5
}
fn d_dtf() -> f64 {
    ShearSpec::default().dt_fraction
}

/// Components of the `shear`, `shear_mean` and `shear_std` vectors, in order.
pub const COMPONENTS: [&str; 11] = [
    "I",
    "mu_eq4.7",
    "mu_eq4.6",
    "mu_n",
    "mu_s",
    "phi",
    "Z",
    "Gamma_n/Gamma~",
    "Gamma_s/Gamma~ (sliding contacts)",
    "sigma_yy",
    "sliding_fraction",
];

pub struct ShearActor {
    pub inner: DemActor<3>,
    pub spec: ShearSpec,
    pub transient: f64,
    pub strain: f64,
    pub samples: Vec<Sample>,
    pub last: Sample,
}

/// The ports shared with `dem`, then the shear diagnostics.
fn ports() -> Ports {
    let keep = [
        "particles",
        "contacts",
        "kinetic_energy",
        "coordination",
        "particle_stress",
        "particle_mass",
        "particle_acceleration",
    ];
    let mut produces: Vec<PortSpec> = ports_for(3, false)
        .produces
        .into_iter()
        .filter(|p| keep.contains(&p.name.as_str()))
        .collect();
    let comps = COMPONENTS.join(", ");
    produces.extend([
        PortSpec::new(
            "shear",
            FieldKind::Vector,
            "",
            &format!("instantaneous diagnostics [{comps}] (SI)"),
        ),
        PortSpec::new(
            "shear_mean",
            FieldKind::Vector,
            "",
            "time averages after the transient strain, same order (mu_eq4.6 from the product of means)",
        ),
        PortSpec::new("shear_std", FieldKind::Vector, "", "sample standard deviations, same order"),
        PortSpec::new("strain", FieldKind::Scalar, "1", "shear strain since the start of shearing"),
        PortSpec::new(
            "mu_law_over_mu_stress",
            FieldKind::Scalar,
            "1",
            "averaged mu by eq. 4.6 over mu by eq. 4.7 (1: the energy balance holds)",
        ),
        PortSpec::new(
            "wall_force",
            FieldKind::Vector,
            "N",
            "contact force on the bottom and top rough walls, [Fx, Fy, Fz] each",
        ),
    ]);
    Ports {
        produces,
        consumes: Vec::new(),
    }
}

fn sample_vec(s: &Sample) -> Vec<f64> {
    let k = s.z * s.phi / s.inertial / s.gamma_tilde;
    vec![
        s.inertial,
        s.sigma_yx / s.sigma_yy,
        k * (s.gamma_n + s.gamma_s_all - s.spring_power),
        k * s.gamma_n,
        k * s.gamma_s_all,
        s.phi,
        s.z,
        s.gamma_n / s.gamma_tilde,
        s.gamma_s_sliding / s.gamma_tilde,
        s.sigma_yy,
        s.sliding_fraction,
    ]
}

impl ShearActor {
    fn averages(&self) -> Option<Averages> {
        (self.samples.len() >= 2)
            .then(|| Averages::from_samples(&self.samples, 0.0, self.spec.density))
    }
}

impl Actor for ShearActor {
    fn ports(&self) -> Ports {
        ports()
    }

    fn stable_step(&self) -> f64 {
        self.inner.dem.stable_step()
    }

    fn advance(&mut self, window: &Window<'_>) -> Result<AdvanceReport, ActorError> {
        let d = &mut self.inner.dem;
        let dt = d.stable_step();
        let sub = SubSteps::new(window.start, window.end, dt).map_err(ActorError::Unstable)?;
        d.time = window.start.secs();
        let mut last = dt;
        // the contact records are read at the window's end only (`shear::sample`, ports)
        let end = sub.count().saturating_sub(1) as usize;
        for (k, (_, h)) in sub.iter().enumerate() {
            d.step_recording(h, k == end)
                .map_err(ActorError::Unstable)?;
            let rate = (d.drives[shear::BOTTOM].velocity[0] - d.drives[shear::TOP].velocity[0])
                / shear::gap(d);
            self.strain += h * rate;
            last = h;
        }
        self.last = shear::sample(d, &self.spec, last);
        if self.strain >= self.transient {
            self.samples.push(self.last);
        }
        Ok(AdvanceReport {
            substeps: sub.count(),
        })
    }

    fn publish(&mut self, port: &str, now: Time) -> Result<Field, ActorError> {
        let data = match port {
            "shear" => FieldData::Vector(sample_vec(&self.last)),
            "shear_mean" | "shear_std" | "mu_law_over_mu_stress" => {
                let a = self.averages().unwrap_or_default();
                let m = |v: (f64, f64)| if port == "shear_std" { v.1 } else { v.0 };
                let (law, n, s) = if port == "shear_std" {
                    (0.0, 0.0, 0.0)
                } else {
                    (a.mu_law, a.mu_n, a.mu_s)
                };
                if port == "mu_law_over_mu_stress" {
                    FieldData::Scalar(if a.mu_stress.0 != 0.0 {
                        a.mu_law / a.mu_stress.0
                    } else {
                        0.0
                    })
                } else {
                    FieldData::Vector(vec![
                        m(a.inertial),
                        m(a.mu_stress),
                        law,
                        n,
                        s,
                        m(a.phi),
                        m(a.z),
                        m(a.gamma_n_over_tilde),
                        m(a.gamma_s_over_tilde),
                        m(a.sigma_yy),
                        if port == "shear_std" {
                            0.0
                        } else {
                            a.sliding_fraction
                        },
                    ])
                }
            }
            "strain" => FieldData::Scalar(self.strain),
            "wall_force" => FieldData::Vector(
                self.inner
                    .dem
                    .drives
                    .iter()
                    .flat_map(|d| d.force.to_vec())
                    .collect(),
            ),
            _ => return self.inner.publish(port, now),
        };
        let unit = ports()
            .produced(port)
            .map(|p| p.unit.clone())
            .unwrap_or_default();
        Ok(Field::new(&unit, data))
    }

    fn snapshot(&self) -> Result<Vec<u8>, ActorError> {
        let inner = self.inner.snapshot()?;
        let samples: Vec<[f64; 18]> = self.samples.iter().chain([&self.last]).map(pack).collect();
        encode_state(&(inner, self.strain, samples))
    }

    fn restore(&mut self, snapshot: &[u8]) -> Result<(), ActorError> {
        let (inner, strain, mut samples): (Vec<u8>, f64, Vec<[f64; 18]>) = decode_state(snapshot)?;
        self.inner.restore(&inner)?;
        self.strain = strain;
        let last = samples
            .pop()
            .ok_or_else(|| ActorError::Fatal("empty shear snapshot".into()))?;
        self.last = unpack(&last);
        self.samples = samples.iter().map(unpack).collect();
        Ok(())
    }
}

fn pack(s: &Sample) -> [f64; 18] {
    [
        s.sigma_yy,
        s.sigma_yx,
        s.contact_yy,
        s.contact_yx,
        s.gamma_dot,
        s.d,
        s.inertial,
        s.z,
        s.phi,
        s.gamma_n,
        s.gamma_s_all,
        s.gamma_s_sliding,
        s.gamma_tilde,
        s.sliding_fraction,
        s.spring_power,
        s.gamma_s_abs_sliding,
        s.energy,
        s.gap,
    ]
}

fn unpack(a: &[f64; 18]) -> Sample {
    Sample {
        sigma_yy: a[0],
        sigma_yx: a[1],
        contact_yy: a[2],
        contact_yx: a[3],
        gamma_dot: a[4],
        d: a[5],
        inertial: a[6],
        z: a[7],
        phi: a[8],
        gamma_n: a[9],
        gamma_s_all: a[10],
        gamma_s_sliding: a[11],
        gamma_tilde: a[12],
        sliding_fraction: a[13],
        spring_power: a[14],
        gamma_s_abs_sliding: a[15],
        energy: a[16],
        gap: a[17],
    }
}

pub static PARAMS: &[ParamDoc] = &[
    ParamDoc {
        name: "free",
        unit: "1",
        default: "300",
        doc: "number of free spheres (thesis: ~10,000 with width 22)",
    },
    ParamDoc {
        name: "width",
        unit: "diameters",
        default: "4",
        doc: "box width L/d along x and z (periodic); H ~ free / (0.59 width^2) * 0.59 d",
    },
    ParamDoc {
        name: "diameter",
        unit: "m",
        default: "1e-3",
        doc: "mean diameter d; diameters (1 +- 0.2) d",
    },
    ParamDoc {
        name: "density",
        unit: "kg/m^3",
        default: "2500",
        doc: "grain density",
    },
    ParamDoc {
        name: "pressure",
        unit: "Pa",
        default: "1e3",
        doc: "confining pressure P (the top rough wall: a servo while compressing, a piston of its grains' mass under P A while shearing)",
    },
    ParamDoc {
        name: "stiffness_ratio",
        unit: "1",
        default: "1e4",
        doc: "(k_n/P)^(2/3) (thesis: >= 1e4)",
    },
    ParamDoc {
        name: "mu",
        unit: "1",
        default: "0.3",
        doc: "inter-particle friction mu_p",
    },
    ParamDoc {
        name: "restitution",
        unit: "1",
        default: "0.5",
        doc: "restitution of two d spheres at sqrt(P/rho), sets gamma_n",
    },
    ParamDoc {
        name: "inertial_number",
        unit: "1",
        default: "required",
        doc: "I = gamma_dot d / sqrt(P/rho), sets the wall speed",
    },
    ParamDoc {
        name: "transient_strain",
        unit: "1",
        default: "0.5",
        doc: "strain before samples enter the averages",
    },
    ParamDoc {
        name: "dt_fraction",
        unit: "1",
        default: "0.05",
        doc: "step = fraction x contact duration",
    },
    ParamDoc {
        name: "seed",
        unit: "1",
        default: "scene seed",
        doc: "packing seed",
    },
];

fn build(ctx: &BuildCtx<'_>) -> Result<Box<dyn Actor>, ConfigError> {
    let p: ShearParams = ctx.parse()?;
    let pos = |k: &'static str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(ctx.error(k, format!("must be a positive number; got {v}")))
        }
    };
    for (k, v) in [
        ("diameter", p.diameter),
        ("density", p.density),
        ("pressure", p.pressure),
        ("stiffness_ratio", p.stiffness_ratio),
        ("inertial_number", p.inertial_number),
        ("dt_fraction", p.dt_fraction),
    ] {
        pos(k, v)?;
    }
    if !(p.width >= 3.0 && p.width.is_finite()) {
        return Err(ctx.error("width", format!("must be at least 3 diameters (twice the neighbour range fits the periodic box); got {}", p.width)));
    }
    if !(p.restitution > 0.0 && p.restitution < 1.0) {
        return Err(ctx.error(
            "restitution",
            format!("must lie in (0, 1); got {}", p.restitution),
        ));
    }
    if !(p.mu.is_finite() && p.mu >= 0.0) {
        return Err(ctx.error("mu", format!("must be zero or positive; got {}", p.mu)));
    }
    if !(p.transient_strain.is_finite() && p.transient_strain >= 0.0) {
        return Err(ctx.error("transient_strain", "must be zero or positive"));
    }
    if p.free < 10 {
        return Err(ctx.error("free", "must be at least 10 spheres"));
    }
    // The jammed cell's height in diameters: `free` spheres of mean volume 0.586 d³ (radii
    // (1 ± 0.2) d/2, equal numbers) at a solid fraction of about 0.59 over width² d².
    let height = p.free as f64 * 0.586 / (0.59 * p.width * p.width);
    if height < 3.0 {
        return Err(ctx.error(
            "width",
            format!(
                "{} spheres over a {:?} d wide box make a cell about {height:.2} diameters tall; it needs at least 3 between the rough walls (the thesis's h/d >= 20): narrow the box or raise `free` (free >= 3 width^2)",
                p.free, p.width
            ),
        ));
    }
    let spec = ShearSpec {
        free: p.free,
        width: p.width,
        d: p.diameter,
        density: p.density,
        pressure: p.pressure,
        stiffness_ratio: p.stiffness_ratio,
        mu: p.mu,
        restitution: p.restitution,
        seed: p.seed.unwrap_or(ctx.seed),
        dt_fraction: p.dt_fraction.min(0.3),
        ..ShearSpec::default()
    };
    let mut dem = shear::build(&spec)
        .map_err(|m| ctx.error("free", format!("cannot build the cell: {m}")))?;
    shear::compress(&mut dem, &spec, 5_000_000).map_err(|m| ctx.error("pressure", m))?;
    shear::set_inertial_number(&mut dem, &spec, p.inertial_number);
    let last = shear::sample(&dem, &spec, 0.0);
    Ok(Box::new(ShearActor {
        inner: DemActor { dem },
        spec,
        transient: p.transient_strain,
        strain: 0.0,
        samples: Vec::new(),
        last,
    }))
}

/// Registers kind `dem_shear`.
pub fn register(reg: &mut Registry) {
    reg.register_actor(ActorEntry {
        kind: "dem_shear",
        doc: "simple-shear cell of Hurley 2015 ch. 4.3.1: Hertz spheres between rough walls (top: servo, then piston at P), friction-law diagnostics (eqs. 4.6-4.9)",
        params: PARAMS,
        ports,
        build,
    });
}
