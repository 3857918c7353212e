//! Interphase drag laws for gas flowing through a granular phase (thesis ch. 6.2.2).
//!
//! Every law returns the momentum-exchange coefficient `K` (kg m⁻³ s⁻¹): per unit mixture volume the
//! gas feels `-K (v_g - v_s)` and the grains `+K (v_g - v_s)`. Below the switch porosity the packed
//! bed follows Darcy's law, above it the grains are a dusty gas of separate particles.
//!
//! - Darcy (packed bed): `K = μ_g ε² / k`, so that in a bed at rest the pressure gradient balancing
//!   the drag is `∇p = -μ_g q / k` with the superficial velocity `q = ε v_g` (Darcy's law).
//! - Kozeny–Carman permeability (option): `k = d² ε³ / (180 (1 - ε)²)`.
//! - Dusty gas (dilute grains, Laibe & Price 2012 style, one grain size): the drag of `n = (1-ε) /
//!   (π d³ / 6)` spheres per unit volume, each `3 π μ_g d f(Re) |Δv|`, with the Schiller–Naumann
//!   correction `f(Re) = 1 + 0.15 Re^0.687` (Re ≤ 1000; `f = 0.44 Re / 24` above) and
//!   `Re = ε ρ_g |Δv| d / μ_g`: `K = 18 μ_g (1 - ε) f(Re) / d²`. In the Stokes limit the grains'
//!   stopping time is `ρ_grain d² / (18 μ_g)`.
//! - The switch: at `ε = ε_s` (0.38 by default) the laws generally disagree (by a factor of about 2.6 at
//!   the defaults here: k = 2e-10 m², d = 200 µm, μ_g = 10 µPa s), so a particle whose porosity hovers at the switch would see its drag
//!   jump back and forth. The default blends them with a C¹ smoothstep over `ε_s ± w/2`
//!   (`w = 0.02`), which makes `K(ε)` continuous with a bounded slope: no chatter. `w = 0` gives
//!   the plain jump (Darcy for `ε < ε_s`).

use serde::Deserialize;

/// How the packed-bed permeability is set.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Permeability {
    /// A fixed permeability (m²), 2e-10 m² in the thesis's plume case.
    Constant(f64),
    /// Kozeny–Carman from the grain diameter.
    KozenyCarman,
}

/// Parameters of the drag model.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DragLaw {
    /// Gas dynamic viscosity μ_g (Pa s).
    pub gas_viscosity: f64,
    /// Grain diameter d (m), for Kozeny–Carman and the dusty-gas law.
    pub grain_diameter: f64,
    pub permeability: Permeability,
    /// Switch porosity ε_s.
    pub switch_porosity: f64,
    /// Blend width w in porosity (0: a jump).
    pub blend_width: f64,
}

impl Default for DragLaw {
    fn default() -> Self {
        DragLaw {
            gas_viscosity: 1e-5,
            grain_diameter: 2e-4,
            permeability: Permeability::Constant(2e-10),
            switch_porosity: 0.38,
            blend_width: 0.02,
        }
    }
}

/// Kozeny–Carman permeability `d² ε³ / (180 (1 - ε)²)` (m²).
pub fn kozeny_carman(d: f64, eps: f64) -> f64 {
    let s = (1.0 - eps).max(1e-12);
    d * d * eps.powi(3) / (180.0 * s * s)
}

/// Schiller–Naumann drag correction `f(Re) = C_D Re / 24`.
pub fn schiller_naumann(re: f64) -> f64 {
    if re <= 1000.0 {
        1.0 + 0.15 * re.powf(0.687)
    } else {
        0.44 * re / 24.0
    }
}

impl DragLaw {
    /// Darcy coefficient `μ_g ε² / k`.
    pub fn darcy(&self, eps: f64) -> f64 {
        let k = match self.permeability {
            Permeability::Constant(k) => k,
            Permeability::KozenyCarman => kozeny_carman(self.grain_diameter, eps),
        };
        self.gas_viscosity * eps * eps / k
    }

    /// Dusty-gas coefficient `18 μ_g (1 - ε) f(Re) / d²` at gas density `rho_g` and slip `dv` (m/s).
    pub fn dusty(&self, eps: f64, rho_g: f64, dv: f64) -> f64 {
        let d = self.grain_diameter;
        let re = eps * rho_g * dv.abs() * d / self.gas_viscosity;
        18.0 * self.gas_viscosity * (1.0 - eps).max(0.0) * schiller_naumann(re) / (d * d)
    }

    /// Weight of the Darcy law at porosity `eps`: 1 below the blend band, 0 above, smoothstep inside.
    pub fn darcy_weight(&self, eps: f64) -> f64 {
        let w = self.blend_width;
        if w <= 0.0 {
            return if eps < self.switch_porosity { 1.0 } else { 0.0 };
        }
        let s = ((self.switch_porosity + 0.5 * w - eps) / w).clamp(0.0, 1.0);
        s * s * (3.0 - 2.0 * s)
    }

    /// The momentum-exchange coefficient K (kg m⁻³ s⁻¹); zero where there are no grains (ε ≥ 1).
    pub fn coefficient(&self, eps: f64, rho_g: f64, dv: f64) -> f64 {
        if eps >= 1.0 {
            return 0.0;
        }
        let eps = eps.max(1e-6);
        let a = self.darcy_weight(eps);
        let mut k = 0.0;
        if a > 0.0 {
            k += a * self.darcy(eps);
        }
        if a < 1.0 {
            k += (1.0 - a) * self.dusty(eps, rho_g, dv);
        }
        k
    }

    /// Checks the parameters; the message names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        let pos = |name: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err((name, format!("must be positive; got {v}")))
            }
        };
        pos("gas_viscosity", self.gas_viscosity)?;
        pos("grain_diameter", self.grain_diameter)?;
        if let Permeability::Constant(k) = self.permeability {
            pos("permeability", k)?;
        }
        if !(self.switch_porosity > 0.0 && self.switch_porosity < 1.0) {
            return Err((
                "switch_porosity",
                format!("must lie in (0, 1); got {}", self.switch_porosity),
            ));
        }
        if !(self.blend_width >= 0.0
            && self.blend_width < 2.0 * self.switch_porosity.min(1.0 - self.switch_porosity))
        {
            return Err((
                "blend_width",
                format!(
                    "must lie in [0, 2 min(ε_s, 1 - ε_s)); got {}",
                    self.blend_width
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Darcy's law: a bed at rest with superficial velocity q balances ∇p = -μ q / k.
    #[test]
    fn darcy_recovers_darcys_law() {
        let law = DragLaw::default();
        let (eps, q) = (0.35, 0.02);
        let vg = q / eps;
        // Gas momentum balance per mixture volume: -ε ∇p = K v_g.
        let grad_p = -law.darcy(eps) * vg / eps;
        let expected = -1e-5 * q / 2e-10;
        assert!(
            (grad_p / expected - 1.0).abs() < 1e-14,
            "{grad_p} vs {expected}"
        );
    }

    /// The dusty-gas law tends to Stokes drag on each grain as Re → 0.
    #[test]
    fn dusty_gas_stokes_limit() {
        let law = DragLaw::default();
        let (eps, d, mu): (f64, f64, f64) = (0.99, 2e-4, 1e-5);
        let k = law.dusty(eps, 1e-9, 1e-9);
        let n = (1.0 - eps) / (std::f64::consts::PI * d.powi(3) / 6.0);
        let stokes = n * 3.0 * std::f64::consts::PI * mu * d;
        assert!((k / stokes - 1.0).abs() < 1e-6, "{k} vs {stokes}");
    }

    /// Kozeny–Carman: a known value (d = 1 mm, ε = 0.4: k = 1e-6·0.064/(180·0.36) = 9.877e-10 m²).
    #[test]
    fn kozeny_carman_value() {
        let k = kozeny_carman(1e-3, 0.4);
        assert!((k - 1e-6 * 0.064 / (180.0 * 0.36)).abs() < 1e-24);
    }

    /// With the blend, K(ε) is continuous across the switch and its slope bounded; with w = 0 it
    /// jumps by the ratio of the two laws.
    #[test]
    fn blend_is_continuous_jump_is_not() {
        let law = DragLaw::default();
        let es = law.switch_porosity;
        let (rho, dv) = (0.015, 1.0);
        let n = 2000;
        let mut max_step: f64 = 0.0;
        let mut prev = law.coefficient(es - 0.02, rho, dv);
        for i in 1..=n {
            let e = es - 0.02 + 0.04 * i as f64 / n as f64;
            let k = law.coefficient(e, rho, dv);
            max_step = max_step.max((k - prev).abs() / prev.max(k));
            prev = k;
        }
        // Relative change per 2e-5 of porosity stays small (smooth): well under 1 %.
        assert!(max_step < 1e-2, "largest relative step {max_step}");
        let jump = DragLaw {
            blend_width: 0.0,
            ..law
        };
        let below = jump.coefficient(es - 1e-9, rho, dv);
        let above = jump.coefficient(es + 1e-9, rho, dv);
        let ratio = below / above;
        let expected = jump.darcy(es) / jump.dusty(es, rho, dv);
        assert!(
            (ratio / expected - 1.0).abs() < 1e-6 && ratio > 2.0,
            "ratio {ratio}"
        );
        assert_eq!(law.coefficient(1.0, rho, dv), 0.0);
    }

    #[test]
    fn bad_parameters_are_named() {
        let l = DragLaw {
            switch_porosity: 1.2,
            ..DragLaw::default()
        };
        assert_eq!(l.validate().unwrap_err().0, "switch_porosity");
        let l = DragLaw {
            permeability: Permeability::Constant(-1.0),
            ..DragLaw::default()
        };
        assert_eq!(l.validate().unwrap_err().0, "permeability");
    }
}

#[cfg(test)]
mod switch_tests {
    use super::*;

    /// How the laws meet at ε_s = 0.38 (defaults: k = 2e-10 m², d = 200 µm, μ_g = 10 µPa·s, Mars
    /// gas ρ_g = 0.0151 kg/m³ at 1 m/s slip): Darcy gives 7220 kg m⁻³ s⁻¹, the dusty gas 2.9e3,
    /// a ratio of 2.5. A grain whose porosity jitters by ±0.002 about the switch (its neighbours
    /// rearranging) sees K jump by that ratio with the plain switch (swing measured 148 %), and
    /// change smoothly with the blend: 27 % over the 0.004 of porosity, i.e. at most 1.5 × the
    /// mean log-slope of the 0.02-wide smoothstep; tol 35 %.
    #[test]
    fn no_chatter_at_the_switch() {
        let law = DragLaw::default();
        let (rho, dv) = (0.0151, 1.0);
        let es = law.switch_porosity;
        let ratio = law.darcy(es) / law.dusty(es, rho, dv);
        assert!(
            (2.3..2.7).contains(&ratio),
            "Darcy/dusty at the switch: {ratio}"
        );
        let jump = DragLaw {
            blend_width: 0.0,
            ..law
        };
        let swing = |l: &DragLaw| {
            let a = l.coefficient(es - 0.002, rho, dv);
            let b = l.coefficient(es + 0.002, rho, dv);
            a.max(b) / a.min(b) - 1.0
        };
        let (blend, plain) = (swing(&law), swing(&jump));
        eprintln!("swing: blend {blend}, plain {plain}");
        assert!(blend < 0.35, "blended swing {blend}");
        assert!(plain > 1.3, "plain switch swing {plain}");
    }
}
