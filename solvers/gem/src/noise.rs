//! Seeded random numbers and the measurement-noise model of eq. 2.16.

use crate::input::{Dim, Measurement};

/// SplitMix64 (Steele, Lea & Flood 2014): small, fast, good enough for synthetic noise.
#[derive(Clone, Debug)]
pub struct Rng {
    state: u64,
    spare: Option<f64>,
}

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng {
            state: seed ^ 0x9E37_79B9_7F4A_7C15,
            spare: None,
        }
    }

    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)` (53 random bits).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal deviate (Box–Muller, both values used).
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        let rad = (-2.0 * u1.ln()).sqrt();
        let th = 2.0 * std::f64::consts::PI * u2;
        self.spare = Some(rad * th.sin());
        rad * th.cos()
    }
}

/// Eq. 2.16: every element of `b_st` becomes `b (1 + bias + N(0, sigma))` (the thesis uses
/// `bias = 0.15`, `sigma = 0.1`). Applied to the measured stresses: each independent component
/// `σ̄_ij` (`i ≤ j`; `σ̄_ji` gets the same factor) of each particle draws its own deviate, which
/// is eq. 2.16 on `b_st = [Ω σ̄_11, Ω σ̄_22, 2 Ω σ̄_12, …]` for the centre-origin `b_s` of this crate.
/// Particles and components are visited in order, so a seed fixes the noise.
pub fn apply_stress_noise(m: &mut Measurement, bias: f64, sigma: f64, seed: u64) {
    let mut rng = Rng::new(seed);
    let pairs: &[(usize, usize)] = match m.dim {
        Dim::Two => &[(0, 0), (1, 1), (0, 1)],
        Dim::Three => &[(0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1)],
    };
    for p in &mut m.particles {
        for &(i, j) in pairs {
            let factor = 1.0 + bias + sigma * rng.normal();
            p.stress[3 * i + j] *= factor;
            if i != j {
                p.stress[3 * j + i] *= factor;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The generator's moments over 200,000 draws: mean within 0.01 of 0 (5 standard errors is
    /// 0.011), variance within 0.02 of 1.
    #[test]
    fn normal_moments() {
        let mut r = Rng::new(7);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| r.normal()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.02, "var {var}");
    }
}
