//! Seeded random numbers and the measurement-noise model of eq. 2.16.

use crate::input::{Dim, Measurement};

/// The workspace's one seeded generator (`grainflow_runtime::rng`).
pub use grainflow_runtime::rng::Rng;

/// Eq. 2.16: every element of `b_st` becomes `b (1 + bias + N(0, sigma))` (the thesis uses
/// `bias = 0.15`, `sigma = 0.1`). Applied to the measured stresses: each independent component
/// `σ̄_ij` (`i ≤ j`; `σ̄_ji` gets the same factor) of each particle draws its own deviate, which
/// is eq. 2.16 on `b_st = [Ω σ̄_11, Ω σ̄_22, 2 Ω σ̄_12, …]` for the centre-origin `b_s` of this crate.
/// Particles and components are visited in order, so a seed fixes the noise.
pub fn apply_stress_noise(m: &mut Measurement, bias: f64, sigma: f64, seed: u64) {
    let mut rng = Rng::new(seed, 0);
    let dim = match m.dim {
        Dim::Two => 2,
        Dim::Three => 3,
    };
    let mut t: Vec<[f64; 9]> = m.particles.iter().map(|p| p.stress).collect();
    grainflow_runtime::rng::eq_2_16_noise(&mut t, dim, bias, sigma, &mut rng);
    for (p, s) in m.particles.iter_mut().zip(t) {
        p.stress = s;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The generator's moments over 200,000 draws: mean within 0.01 of 0 (5 standard errors is
    /// 0.011), variance within 0.02 of 1.
    #[test]
    fn normal_moments() {
        let mut r = Rng::new(7, 0);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| r.normal()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.02, "var {var}");
    }
}
