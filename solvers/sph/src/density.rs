//! Summation density with the Shepard filter, eqs. (5.17)-(5.18). Sums include the particle
//! itself (`W(0)`), as the summation interpolant (5.15) does.

use crate::neighbors::NeighborList;
use crate::pairs::PairKernel;
use rayon::prelude::*;

/// Eq. (5.17): `ρ̃_a = Σ_b m_b W_ab`.
pub fn summation(list: &NeighborList, pk: &PairKernel, m: &[f64], w0: f64, out: &mut [f64]) {
    out.par_iter_mut()
        .enumerate()
        .with_min_len(512)
        .for_each(|(a, o)| {
            let mut s = m[a] * w0;
            for e in list.range(a) {
                let w = pk.w[e];
                if w != 0.0 {
                    s += m[list.indices[e] as usize] * w;
                }
            }
            *o = s;
        });
}

/// Eq. (5.18): `ρ_a = Σ_b m_b W_ab / Σ_b (m_b/ρ̃_b) W_ab`, the Shepard-filtered density that
/// restores the partition of unity (5.19) near free surfaces and boundaries.
///
/// Rows with `need[a] == false` are not computed: they get `ρ̃_a` (callers pass a mask of the
/// particles whose filtered density is used; `None` computes all).
pub fn shepard(
    list: &NeighborList,
    pk: &PairKernel,
    m: &[f64],
    rho_tilde: &[f64],
    w0: f64,
    need: Option<&[bool]>,
    out: &mut [f64],
) {
    // V_b = m_b/ρ̃_b once per particle, not once per pair.
    let vol: Vec<f64> = m
        .par_iter()
        .zip(rho_tilde.par_iter())
        .with_min_len(4096)
        .map(|(m, r)| m / r)
        .collect();
    out.par_iter_mut()
        .enumerate()
        .with_min_len(512)
        .for_each(|(a, o)| {
            if need.is_some_and(|n| !n[a]) {
                *o = rho_tilde[a];
                return;
            }
            let mut num = m[a] * w0;
            let mut den = vol[a] * w0;
            for e in list.range(a) {
                let w = pk.w[e];
                if w != 0.0 {
                    let b = list.indices[e] as usize;
                    num += m[b] * w;
                    den += vol[b] * w;
                }
            }
            *o = num / den;
        });
}
