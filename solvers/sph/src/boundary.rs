//! Fixed boundary particles (ch. 5.3.5): layers of SPH particles on the lattice of the interior,
//! outside the faces of a box, and the artificial velocity of eqs. (5.23)-(5.24) that an interior
//! particle assigns to a boundary neighbour in its velocity gradient.
//!
//! Geometry is a set of planar walls (faces of an axis-aligned box). Each boundary particle belongs
//! to the wall it lies deepest behind; its depth `d_b` is its distance behind that wall's plane,
//! and an interior particle's `d_a` is its distance in front of the same plane (Fig. 5.1b).

use crate::eos::JammingEos;
use crate::neighbors::{DomainBox, NeighborList};
use crate::pairs::{PairKernel, PAR_ROWS};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// β_max of eq. (5.24) (ch. 5.3.5, "consistent with past work").
pub const BETA_MAX_DEFAULT: f64 = 1.5;

/// One face of an axis-aligned box.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Wall {
    /// Axis of the normal (0 = x, 1 = y, 2 = z).
    pub axis: usize,
    /// `true` for the upper face (`x_axis = hi`, interior below it).
    pub upper: bool,
    /// Plane coordinate (m).
    pub plane: f64,
    /// Imposed wall velocity `v_w` (m/s).
    pub velocity: [f64; 3],
}

impl Wall {
    /// Distance of `x` in front of the plane (positive on the interior side).
    #[inline]
    pub fn inward_distance(&self, x: &[f64; 3]) -> f64 {
        if self.upper {
            self.plane - x[self.axis]
        } else {
            x[self.axis] - self.plane
        }
    }

    /// Face name (`x_lo`, `z_hi`, ...).
    pub fn face_name(&self) -> String {
        format!(
            "{}_{}",
            ["x", "y", "z"][self.axis],
            if self.upper { "hi" } else { "lo" }
        )
    }
}

/// Parses a face name `x_lo`, `x_hi`, `y_lo`, `y_hi`, `z_lo`, `z_hi` into `(axis, upper)`.
pub fn parse_face(s: &str) -> Option<(usize, bool)> {
    let (a, side) = s.split_once('_')?;
    let axis = match a {
        "x" => 0,
        "y" => 1,
        "z" => 2,
        _ => return None,
    };
    let upper = match side {
        "lo" => false,
        "hi" => true,
        _ => return None,
    };
    Some((axis, upper))
}

/// Eq. (5.24): `β = min(β_max, 1 + d_b/d_a)`. An interior particle on or behind the plane
/// (`d_a ≤ 0`) gets `β_max` (the limit of `d_a → 0⁺`).
#[inline]
pub fn artificial_beta(d_a: f64, d_b: f64, beta_max: f64) -> f64 {
    if d_a > 0.0 {
        (1.0 + d_b / d_a).min(beta_max)
    } else {
        beta_max
    }
}

/// Eq. (5.23): `v_b = (1 − β) v_a + β v_w`.
#[inline]
pub fn artificial_velocity(v_a: [f64; 3], v_w: [f64; 3], beta: f64) -> [f64; 3] {
    [
        (1.0 - beta) * v_a[0] + beta * v_w[0],
        (1.0 - beta) * v_a[1] + beta * v_w[1],
        (1.0 - beta) * v_a[2] + beta * v_w[2],
    ]
}

/// How a boundary particle gets its pressure and density (`boundary_pressure`).
///
/// The default is the thesis's prescription (ch. 5.3.5): the project keeps every departure from
/// the thesis selectable and off in the actor, on in the scenes that need it. `extrapolated`
/// removes the thesis boundary's pressure drop in the bottom-most layer (ch. 5.4.1): in the
/// settled layer of check 1 the bottom layer goes from −22.5 % to −1.0 % of `ρ g z` (measured,
/// see [`crate::validation`]), and no interior particle crosses the wall there.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum BoundaryPressure {
    /// Ch. 5.3.5: summation density (eqs. 5.17-5.18) and eq. (5.5) with the boundary's own ρ0,
    /// `boundary_rho0_factor` (about 3 %) below the interior's, which pushes interior particles
    /// away from the wall.
    #[default]
    Thesis,
    /// Adami, Hu & Adams (2012, J. Comput. Phys. 231, eq. 27): the pressure of a boundary
    /// particle `w` is extrapolated from its interior neighbours `f`,
    /// `p_w = (Σ_f p_f W_wf + (g − a_w)·Σ_f ρ_f (x_w − x_f) W_wf) / Σ_f W_wf`, clamped at 0
    /// (the jamming law carries no tension), and its density is eq. (5.5) inverted at the
    /// interior's ρ0 ([`JammingEos::density`]); `boundary_rho0_factor` is then not used. The
    /// walls here move at constant velocities, so `a_w = 0` (a motion's start is an impulse
    /// the extrapolation does not see).
    Extrapolated,
}

/// [`BoundaryPressure::Extrapolated`] for every boundary particle `w ≥ n_int` with
/// `active[w]` (those that are neighbours of interior particles; the others keep their
/// summation values, which nothing uses in a momentum sum): overwrites `p[w]` and `rho[w]` from
/// the interior values `p[..n_int]`, `rho[..n_int]`. A boundary particle without interior
/// neighbours gets `p = 0`, `ρ = ρ0`.
#[allow(clippy::too_many_arguments)]
pub fn extrapolate_pressure(
    list: &NeighborList,
    pk: &PairKernel,
    x: &[[f64; 3]],
    bx: &DomainBox,
    n_int: usize,
    gravity: [f64; 3],
    active: &[bool],
    eos: &JammingEos,
    rho0: f64,
    p: &mut [f64],
    rho: &mut [f64],
) {
    let (p_int, p_bnd) = p.split_at_mut(n_int);
    let (rho_int, rho_bnd) = rho.split_at_mut(n_int);
    let (p_int, rho_int) = (&*p_int, &*rho_int);
    p_bnd
        .par_iter_mut()
        .zip(rho_bnd.par_iter_mut())
        .enumerate()
        .with_min_len(256)
        .with_max_len(PAR_ROWS)
        .for_each(|(i, (pw, rw))| {
            let w = n_int + i;
            if !active[w] {
                return;
            }
            let (mut sw, mut sp) = (0.0, 0.0);
            for e in list.range(w) {
                let f = list.indices[e] as usize;
                let k = pk.w[e];
                if f >= n_int || k == 0.0 {
                    continue;
                }
                let d = bx.separation(&x[w], &x[f]);
                let gd = gravity[0] * d[0] + gravity[1] * d[1] + gravity[2] * d[2];
                sw += k;
                sp += (p_int[f] + rho_int[f] * gd) * k;
            }
            *pw = if sw > 0.0 { (sp / sw).max(0.0) } else { 0.0 };
            *rw = eos.density(*pw, rho0);
        });
}

/// Boundary particles: positions, owning wall and depth behind it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BoundaryLattice {
    pub positions: Vec<[f64; 3]>,
    pub wall: Vec<u16>,
    pub depth: Vec<f64>,
}

/// `layers` lattice layers of spacing `dx` behind each wall of the box `[lo, hi]`, with lattice
/// sites at `lo + (i + ½) dx` (the box must be a whole number `n[k]` of spacings along each axis).
/// Along walled axes the layers extend past the box so that edges and corners are filled.
pub fn lattice(
    lo: [f64; 3],
    n: [usize; 3],
    dx: f64,
    layers: usize,
    walls: &[Wall],
) -> BoundaryLattice {
    let mut range = [(0i64, 0i64); 3];
    for k in 0..3 {
        let below = walls.iter().any(|w| w.axis == k && !w.upper);
        let above = walls.iter().any(|w| w.axis == k && w.upper);
        range[k] = (
            if below { -(layers as i64) } else { 0 },
            n[k] as i64 + if above { layers as i64 } else { 0 },
        );
    }
    let mut out = BoundaryLattice::default();
    for k in range[2].0..range[2].1 {
        for j in range[1].0..range[1].1 {
            for i in range[0].0..range[0].1 {
                let idx = [i, j, k];
                let inside = (0..3).all(|a| idx[a] >= 0 && idx[a] < n[a] as i64);
                if inside {
                    continue;
                }
                let x = [
                    lo[0] + (i as f64 + 0.5) * dx,
                    lo[1] + (j as f64 + 0.5) * dx,
                    lo[2] + (k as f64 + 0.5) * dx,
                ];
                let mut best: Option<(usize, f64)> = None;
                for (wi, w) in walls.iter().enumerate() {
                    let depth = -w.inward_distance(&x);
                    if depth > 0.0 && best.is_none_or(|(_, d)| depth > d) {
                        best = Some((wi, depth));
                    }
                }
                if let Some((wi, d)) = best {
                    out.positions.push(x);
                    out.wall.push(wi as u16);
                    out.depth.push(d);
                }
            }
        }
    }
    out
}

/// The particles of an internal gate (see [`crate::params::Gate`]): `layers` lattice layers on
/// the material-free side of the plane `plane` normal to `axis` (behind it as the box face
/// `(axis, upper)` would be), spanning the box's `n` cells from `lo` on the other two axes; all
/// owned by wall `wall`.
#[allow(clippy::too_many_arguments)]
pub fn gate_lattice(
    lo: [f64; 3],
    n: [usize; 3],
    dx: f64,
    layers: usize,
    axis: usize,
    upper: bool,
    plane: f64,
    wall: u16,
) -> BoundaryLattice {
    let (a1, a2) = ((axis + 1) % 3, (axis + 2) % 3);
    let mut out = BoundaryLattice::default();
    for l in 0..layers {
        let depth = (l as f64 + 0.5) * dx;
        for j in 0..n[a2] {
            for i in 0..n[a1] {
                let mut x = [0.0; 3];
                x[axis] = if upper { plane + depth } else { plane - depth };
                x[a1] = lo[a1] + (i as f64 + 0.5) * dx;
                x[a2] = lo[a2] + (j as f64 + 0.5) * dx;
                out.positions.push(x);
                out.wall.push(wall);
                out.depth.push(depth);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn beta_limits() {
        // Mirror position (d_b = d_a): β = 2 capped at 1.5; far interior particle: β → 1.
        assert_eq!(artificial_beta(0.005, 0.005, 1.5), 1.5);
        assert!((artificial_beta(0.1, 0.005, 1.5) - 1.05).abs() < 1e-15);
        assert_eq!(artificial_beta(-0.001, 0.005, 1.5), 1.5);
        // β = 1 gives the wall velocity exactly; β = 2 would mirror v_a about v_w.
        let v = artificial_velocity([1.0, -2.0, 0.5], [0.1, 0.0, 0.0], 1.0);
        assert_eq!(v, [0.1, 0.0, 0.0]);
    }

    #[test]
    fn box_bottom_layers_and_corners() {
        let walls = [
            Wall {
                axis: 2,
                upper: false,
                plane: 0.0,
                velocity: [0.0; 3],
            },
            Wall {
                axis: 0,
                upper: false,
                plane: 0.0,
                velocity: [0.0; 3],
            },
        ];
        let b = lattice([0.0; 3], [4, 3, 5], 0.1, 2, &walls);
        // Bottom: (4 + 2) × 3 × 2 sites; left wall above the bottom: 2 × 3 × 5.
        assert_eq!(b.positions.len(), 6 * 3 * 2 + 2 * 3 * 5);
        for (x, (&w, &d)) in b.positions.iter().zip(b.wall.iter().zip(&b.depth)) {
            assert!(d > 0.0 && d < 0.2 + 1e-12);
            assert!((-walls[w as usize].inward_distance(x) - d).abs() < 1e-15);
        }
    }
}
