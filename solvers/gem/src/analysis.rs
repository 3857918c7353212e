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
    use crate::noise::Rng;

    /// Half the magnitudes uniform on (0, 1), half `1 + Exp(β = 2)` (mean 1, so the tail starts
    /// at the mean): the MLE recovers β within 4 standard errors (`β/√n`, n = 40,000 tail
    /// samples) and the strong fraction is 1/2 within 0.02.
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
