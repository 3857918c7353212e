//! Outputs derived from inferred forces: the macroscopic stress of eq. 2.1 and the force
//! statistics of ch. 6.2.1 (strong/weak network split, exponential tail above the mean).

use crate::input::{sub, Validated};
use serde::Serialize;

/// Eq. 2.1, `⟨σ⟩ = (1/Ω) Σ_α sym(f^α ⊗ d^α)`, row-major.
///
/// Sign decision: with this crate's `f` = force on `b` from `a` and the branch vector
/// `d = x_b − x_a` between the centres, a compressive contact has `f · d > 0`, so the sum is
/// taken with a minus sign, `⟨σ⟩ = −(1/Ω) Σ sym(f ⊗ d)`, which makes compression negative as in
/// eq. 2.2 (the thesis' `f` is the force on the particle at the origin of `d`). Particle–wall
/// contacts have no branch vector; the thesis leaves them out (below eq. 2.2) — that is
/// `include_walls = false`. With `include_walls = true` a wall contact contributes
/// `sym(F ⊗ (x_c − x_p))` with `F` the force on its particle `p` and `x_c` the contact point;
/// then `Ω ⟨σ⟩ = Σ_p Ω_p σ̄_p` exactly (the sum of eq. 2.7 over the particles).
pub fn macro_stress(v: &Validated, f: &[f64], omega: f64, include_walls: bool) -> [f64; 9] {
    let m = v.m;
    let mut s = [0.0; 9];
    let mut add = |g: &[f64; 3], d: &[f64; 3], sign: f64| {
        for i in 0..3 {
            for j in 0..3 {
                s[3 * i + j] += sign * 0.5 * (g[i] * d[j] + g[j] * d[i]);
            }
        }
    };
    for (c, ct) in m.contacts.iter().enumerate() {
        let g = v.global_force(f, c);
        match (v.ia[c], v.ib[c]) {
            (Some(a), Some(b)) => {
                let d = sub(&m.particles[b].centre, &m.particles[a].centre);
                add(&g, &d, -1.0);
            }
            (None, Some(b)) if include_walls => {
                add(&g, &sub(&ct.point, &m.particles[b].centre), 1.0);
            }
            (Some(a), None) if include_walls => {
                add(&g, &sub(&ct.point, &m.particles[a].centre), -1.0);
            }
            _ => {}
        }
    }
    s.map(|x| x / omega)
}

/// Force statistics of ch. 6.2.1 over contact-force magnitudes `|F|`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ForceStats {
    pub contacts: usize,
    pub mean: f64,
    /// Fraction of contacts in the strong network (`|F| > mean`, Radjai et al.'s split; the
    /// thesis reports 40 % strong / 60 % weak).
    pub strong_fraction: f64,
    /// Maximum-likelihood decay rate `β` of `P(|F|/⟨F⟩) ∝ exp(−β |F|/⟨F⟩)` above the mean:
    /// `β = 1 / mean(|F|/⟨F⟩ − 1 | |F| > ⟨F⟩)` (an exponential shifted to start at 1).
    pub tail_beta: f64,
}

/// [`ForceStats`] of the magnitudes in `forces` (NaN fields when empty or all zero).
pub fn force_stats(magnitudes: &[f64]) -> ForceStats {
    let n = magnitudes.len();
    let mean = magnitudes.iter().sum::<f64>() / n as f64;
    let strong: Vec<f64> = magnitudes.iter().copied().filter(|&x| x > mean).collect();
    let excess = strong.iter().map(|x| x / mean - 1.0).sum::<f64>() / strong.len() as f64;
    ForceStats {
        contacts: n,
        mean,
        strong_fraction: strong.len() as f64 / n as f64,
        tail_beta: 1.0 / excess,
    }
}

/// Magnitudes `|F|` of all contact forces (local components `f`).
pub fn magnitudes(v: &Validated, f: &[f64]) -> Vec<f64> {
    (0..v.m.contacts.len())
        .map(|c| {
            let g = v.global_force(f, c);
            (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use grainflow_runtime::rng::Rng;

    /// Half the magnitudes uniform on (0, 1), half `1 + Exp(β = 2)` (mean 1, so the tail starts
    /// at the mean): the MLE recovers β within 4 standard errors (`β/√n`, n = 40,000 tail
    /// samples) and the strong fraction is 1/2 within 0.02.
    /// Two contacts on the tracked particle 5 (one as `b`, one as `a`) and one elsewhere: the
    /// total force on 5 is `f₁ − f₂`; each contact's |F| lands in the bin of its distance, and
    /// the profile keeps the running maximum over frames.
    #[test]
    fn track_total_force_and_profile() {
        use grainflow_runtime::Body;
        let t = Track {
            particle: 5,
            bins: 4,
            max_distance: 4.0,
        };
        let mut st = TrackState::default();
        let bodies = [
            (Body::Wall(0), Body::Particle(5)),
            (Body::Particle(5), Body::Particle(6)),
            (Body::Particle(6), Body::Particle(7)),
        ];
        let points = [[0.5, 0.0, 0.0], [0.0, 1.5, 0.0], [3.5, 0.0, 0.0]];
        let f1 = [[0.0, 3.0, 0.0], [4.0, 0.0, 0.0], [0.0, 0.0, 12.0]];
        t.update(&mut st, &bodies, &points, &f1, Some([0.0; 3]));
        assert_eq!(st.force, [-4.0, 3.0, 0.0]);
        assert_eq!(st.max_profile, vec![3.0, 4.0, 0.0, 12.0]);
        let f2 = [[0.0, 1.0, 0.0], [9.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
        t.update(&mut st, &bodies, &points, &f2, Some([0.0; 3]));
        assert_eq!(st.force, [-9.0, 1.0, 0.0]);
        assert_eq!(st.max_profile, vec![3.0, 9.0, 0.0, 12.0]);
        t.update(&mut st, &bodies, &points, &f2, None);
        assert_eq!(st.force, [0.0; 3]);
    }

    #[test]
    fn exponential_tail_rate() {
        let mut r = Rng::new(3, 0);
        let beta = 2.0;
        // A distribution whose mean we control: half uniform on (0, 1), half 1 + Exp(β).
        let n = 80_000;
        let mut x: Vec<f64> = (0..n / 2).map(|_| r.uniform()).collect();
        x.extend((0..n / 2).map(|_| 1.0 - (1.0 - r.uniform()).ln() / beta));
        // Rescale so that the mean is exactly 1: then "above the mean" is the tail part.
        let mean = x.iter().sum::<f64>() / n as f64;
        // Mean = 0.25 + 0.5 (1 + 1/β) = 1.0 for β = 2.
        assert!((mean - 1.0).abs() < 0.01, "mean {mean}");
        let s = force_stats(&x);
        let se = beta / ((n / 2) as f64).sqrt();
        println!("beta {} strong {}", s.tail_beta, s.strong_fraction);
        assert!((s.tail_beta - beta).abs() < 4.0 * se, "{}", s.tail_beta);
        assert!((s.strong_fraction - 0.5).abs() < 0.02);
    }
}

/// Forces around one tracked particle (the intruder of ch. 3.4): its total contact force
/// (Fig. 3.9) and the running maximum of contact-force magnitudes binned by distance from its
/// centre (Fig. 3.10).
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Track {
    /// Id of the tracked particle.
    pub particle: u64,
    /// Number of distance bins of the profile.
    #[serde(default = "default_bins")]
    pub bins: usize,
    /// Outer edge of the last bin (m): bin `k` holds distances in
    /// `[k, k + 1) · max_distance / bins` from the tracked centre to the contact point.
    pub max_distance: f64,
}

fn default_bins() -> usize {
    20
}

/// The state of a [`Track`]: the last total force and the running maxima.
#[derive(Clone, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct TrackState {
    /// Total contact force on the tracked particle at the last frame (N; 2D: N/m).
    pub force: [f64; 3],
    /// Running maximum of `|F|` per distance bin over all frames so far (0 for an empty bin).
    pub max_profile: Vec<f64>,
}

impl Track {
    /// Adds a frame: contact bodies `a`, `b`, points and global forces on `b` from `a`, and the
    /// tracked particle's centre (`None` if it is not in the frame: the total force is then 0).
    pub fn update(
        &self,
        state: &mut TrackState,
        bodies: &[(grainflow_runtime::Body, grainflow_runtime::Body)],
        points: &[[f64; 3]],
        forces: &[[f64; 3]],
        centre: Option<[f64; 3]>,
    ) {
        use grainflow_runtime::Body;
        state.max_profile.resize(self.bins, 0.0);
        state.force = [0.0; 3];
        let Some(x0) = centre else { return };
        let me = Body::Particle(self.particle);
        for ((&(a, b), p), f) in bodies.iter().zip(points).zip(forces) {
            let sign = if b == me {
                1.0
            } else if a == me {
                -1.0
            } else {
                0.0
            };
            for k in 0..3 {
                state.force[k] += sign * f[k];
            }
            let r = sub(p, &x0);
            let dist = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
            let bin = (dist / self.max_distance * self.bins as f64) as usize;
            if bin < self.bins {
                let mag = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
                state.max_profile[bin] = state.max_profile[bin].max(mag);
            }
        }
    }

    /// Checks the parameters; `Err` names the field.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        if self.bins == 0 {
            return Err(("bins", "needs at least one bin".into()));
        }
        if !(self.max_distance.is_finite() && self.max_distance > 0.0) {
            return Err((
                "max_distance",
                format!("must be a positive length (m); got {}", self.max_distance),
            ));
        }
        Ok(())
    }
}
