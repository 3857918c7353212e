//! Diagnostics of granular runs (issue 4): free-surface profiles and the angle of repose by a
//! least-squares fit over the middle 75 % between the left wall and the orifice (ch. 5.4.1),
//! velocity profiles in height bins (ch. 5.4.2), runout and final height (ch. 5.4.3). Pure
//! functions of particle data, independent of the actor.

/// Least-squares line `y = slope x + intercept`, with the coefficient of determination R².
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineFit {
    pub slope: f64,
    pub intercept: f64,
    pub r2: f64,
}

/// Fits a line; `None` with fewer than two distinct abscissae.
pub fn fit_line(x: &[f64], y: &[f64]) -> Option<LineFit> {
    let n = x.len().min(y.len());
    if n < 2 {
        return None;
    }
    let mx = x[..n].iter().sum::<f64>() / n as f64;
    let my = y[..n].iter().sum::<f64>() / n as f64;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let (dx, dy) = (x[i] - mx, y[i] - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    if sxx <= 0.0 {
        return None;
    }
    let slope = sxy / sxx;
    let r2 = if syy > 0.0 {
        sxy * sxy / (sxx * syy)
    } else {
        1.0
    };
    Some(LineFit {
        slope,
        intercept: my - slope * mx,
        r2,
    })
}

/// Free-surface profile `h(x)`: in each of `bins` equal bins of `[x_lo, x_hi)` along `axis`, the
/// largest coordinate along `up` of a particle plus `half_dx` (the particle's top). Empty bins
/// are left out. Returns `(bin centre, height)` pairs.
pub fn surface_profile(
    positions: &[[f64; 3]],
    axis: usize,
    up: usize,
    x_lo: f64,
    x_hi: f64,
    bins: usize,
    half_dx: f64,
) -> Vec<(f64, f64)> {
    if bins == 0 || x_hi.partial_cmp(&x_lo) != Some(std::cmp::Ordering::Greater) {
        return Vec::new();
    }
    let w = (x_hi - x_lo) / bins as f64;
    let mut top = vec![f64::NEG_INFINITY; bins];
    for p in positions {
        let t = (p[axis] - x_lo) / w;
        if t >= 0.0 && t < bins as f64 {
            let b = t as usize;
            top[b] = top[b].max(p[up] + half_dx);
        }
    }
    top.iter()
        .enumerate()
        .filter(|(_, h)| h.is_finite())
        .map(|(b, &h)| (x_lo + (b as f64 + 0.5) * w, h))
        .collect()
}

/// Kinetic energy per loosest-packing volume (J/m³), `Σ ½ m v² / (N m/ρ0)`, of the particles
/// (equal masses `m`) whose position satisfies `inside`; 0 when none does. With every particle
/// inside it is the rest criterion's quantity (ch. 5.4.1, [`crate::SphGranular::ke_density`]).
pub fn ke_density_where(
    x: &[[f64; 3]],
    v: &[[f64; 3]],
    m: f64,
    rho0: f64,
    inside: impl Fn(&[f64; 3]) -> bool,
) -> f64 {
    let (mut n, mut v2) = (0usize, 0.0);
    for (x, v) in x.iter().zip(v) {
        if inside(x) {
            n += 1;
            v2 += v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        }
    }
    if n == 0 {
        return 0.0;
    }
    0.5 * m * v2 / (n as f64 * m / rho0)
}

/// How long the rest criterion must hold before a run is at rest (s): [`RestWindow`].
pub const REST_HOLD: f64 = 0.1;

/// The rest criterion of ch. 5.4.1 held over a window.
///
/// ## Decision: rest over a window, not one sample
///
/// Ch. 5.4.1 ends a run when the kinetic energy density falls below 1e-5 J/m³. One sample
/// below it can be the turning point of an elastic mode (measured on the quick repose pile:
/// 5e-6 J/m³ then 7e-5 J/m³ again one window later), where the kinetic energy passes through
/// zero twice a period. The criterion is held to apply at every sample (0.01 s windows in the
/// checks) over [`REST_HOLD`] = 0.1 s: longer than the period of the slowest elastic mode of
/// the piles and deposits here (a P wave over four heights of 20 cm at the jammed sound speed
/// ≈ 10 m/s of κ = 1e5: 0.08 s), so a mode passing through zero is not taken for rest.
#[derive(Clone, Copy, Debug, Default)]
pub struct RestWindow {
    since: Option<f64>,
}

impl RestWindow {
    /// Feeds the sample `ke` (J/m³) at time `t` (s); true when it and every sample since
    /// `t − REST_HOLD` were below `threshold`.
    pub fn at_rest(&mut self, t: f64, ke: f64, threshold: f64) -> bool {
        if ke < threshold {
            let since = *self.since.get_or_insert(t);
            t - since >= REST_HOLD - 1e-9
        } else {
            self.since = None;
            false
        }
    }
}

/// Angle of repose (degrees) of a pile between a wall at `x_wall` and an orifice edge at
/// `x_orifice`: the least-squares slope of the surface profile over the middle 75 % of that
/// interval (ch. 5.4.1), as `atan |slope|`.
pub fn repose_angle(
    positions: &[[f64; 3]],
    axis: usize,
    up: usize,
    x_wall: f64,
    x_orifice: f64,
    bin: f64,
    half_dx: f64,
) -> Option<(f64, LineFit)> {
    let (a, b) = if x_wall < x_orifice {
        (x_wall, x_orifice)
    } else {
        (x_orifice, x_wall)
    };
    let l = b - a;
    let (lo, hi) = (a + 0.125 * l, b - 0.125 * l);
    let bins = ((hi - lo) / bin).round().max(2.0) as usize;
    let prof = surface_profile(positions, axis, up, lo, hi, bins, half_dx);
    let xs: Vec<f64> = prof.iter().map(|p| p.0).collect();
    let hs: Vec<f64> = prof.iter().map(|p| p.1).collect();
    let fit = fit_line(&xs, &hs)?;
    Some((fit.slope.abs().atan().to_degrees(), fit))
}

/// Mean velocity component `comp` in height bins of width `bin` above `base` along `up`:
/// `(bin centre height, mean, count)` for non-empty bins, lowest first.
pub fn velocity_profile(
    positions: &[[f64; 3]],
    velocities: &[[f64; 3]],
    up: usize,
    comp: usize,
    base: f64,
    bin: f64,
) -> Vec<(f64, f64, usize)> {
    let mut sums: Vec<(f64, usize)> = Vec::new();
    for (p, v) in positions.iter().zip(velocities) {
        let t = (p[up] - base) / bin;
        if (0.0..1e6).contains(&t) {
            let b = t as usize;
            if sums.len() <= b {
                sums.resize(b + 1, (0.0, 0));
            }
            sums[b].0 += v[comp];
            sums[b].1 += 1;
        }
    }
    sums.iter()
        .enumerate()
        .filter(|(_, s)| s.1 > 0)
        .map(|(b, s)| (base + (b as f64 + 0.5) * bin, s.0 / s.1 as f64, s.1))
        .collect()
}

/// Runout `L` (largest coordinate along `axis`) and height `H` (largest along `up`) of a set of
/// particles (ch. 5.4.3); `None` when empty.
pub fn runout_and_height(positions: &[[f64; 3]], axis: usize, up: usize) -> Option<(f64, f64)> {
    if positions.is_empty() {
        return None;
    }
    let l = positions
        .iter()
        .map(|p| p[axis])
        .fold(f64::NEG_INFINITY, f64::max);
    let h = positions
        .iter()
        .map(|p| p[up])
        .fold(f64::NEG_INFINITY, f64::max);
    Some((l, h))
}

/// The front of the continuous deposit along `axis`: walking the particles' coordinates
/// along `axis` upward from the smallest, the last one before the first gap wider than `gap`
/// (no particle in between), and the number of particles beyond that gap (detached from the
/// deposit). With `gap` = the kernel support 2h, nothing beyond the front interacts with the
/// deposit: a particle thrown ahead of it is counted, not taken for its runout. `None` when
/// empty.
pub fn deposit_front(positions: &[[f64; 3]], axis: usize, gap: f64) -> Option<(f64, usize)> {
    let mut xs: Vec<f64> = positions.iter().map(|p| p[axis]).collect();
    xs.sort_by(f64::total_cmp);
    let first = *xs.first()?;
    let cut = xs
        .windows(2)
        .position(|w| w[1] - w[0] > gap)
        .map_or(xs.len(), |i| i + 1);
    Some((xs.get(cut - 1).copied().unwrap_or(first), xs.len() - cut))
}

/// The weight per area of the stack above each particle of `x` (its lithostatic pressure, to
/// compare with the equation of state's, see `collapse::stiffness_checks`):
/// `ρ0 |g_v| (z_top − z + Δx/2)` per particle, with `z` the height along the axis gravity acts
/// most along (`g_v` its component there) and `z_top` the top of the particle's stack: the
/// particles in the same Δx × Δx column across the other two axes, followed upward from the
/// particle while the next one is within `gap` (a wider gap ends the stack, so a particle
/// flying above a deposit adds nothing to it). The depth counts the half layer above the top
/// particle's centre, so a top particle gets the layer-weight floor's `ρ0 |g_v| Δx/2`
/// ([`crate::surface_pressure`]).
pub fn overburden(x: &[[f64; 3]], gravity: [f64; 3], rho0: f64, dx: f64, gap: f64) -> Vec<f64> {
    use rayon::prelude::*;
    let axis = (0..3)
        .max_by(|&a, &b| gravity[a].abs().total_cmp(&gravity[b].abs()))
        .unwrap_or(2);
    let (up, g_v) = (-gravity[axis].signum(), gravity[axis]);
    let (i, j) = match axis {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    };
    let bin = |c: f64| (c / dx).floor() as i64;
    // (column, height, index), highest first within a column
    let mut order: Vec<(i64, i64, f64, u32)> = x
        .par_iter()
        .enumerate()
        .map(|(k, p)| (bin(p[i]), bin(p[j]), up * p[axis], k as u32))
        .collect();
    order.par_sort_unstable_by(|a, b| (a.0, a.1).cmp(&(b.0, b.1)).then(b.2.total_cmp(&a.2)));
    let mut out = vec![0.0; x.len()];
    let w = rho0 * g_v.abs();
    let (mut col, mut top, mut prev) = ((i64::MIN, i64::MIN), 0.0, f64::INFINITY);
    for &(bi, bj, z, k) in &order {
        if (bi, bj) != col || prev - z > gap {
            col = (bi, bj);
            top = z;
        }
        prev = z;
        out[k as usize] = w * (top - z + 0.5 * dx);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deposit_front_stops_at_the_first_gap_wider_than_the_support() {
        // a packed row at 1 cm spacing to x = 0.095, one particle 2 cm ahead (within a 2.4 cm
        // support: still the deposit), then two 5 cm beyond it (detached)
        let mut p: Vec<[f64; 3]> = (0..10)
            .map(|i| [0.005 + 0.01 * i as f64, 0.0, 0.0])
            .collect();
        p.push([0.115, 0.0, 0.0]);
        p.push([0.165, 0.0, 0.0]);
        p.push([0.17, 0.0, 0.0]);
        let (front, detached) = deposit_front(&p, 0, 0.024).unwrap();
        assert!(
            (front - 0.115).abs() < 1e-15 && detached == 2,
            "{front} {detached}"
        );
        // no gap: the largest coordinate, as runout_and_height
        let (front, detached) = deposit_front(&p, 0, 0.06).unwrap();
        assert_eq!((front, detached), (0.17, 0));
        assert!(deposit_front(&[], 0, 0.01).is_none());
    }

    /// A lattice pile of spacing `dx` whose columns stop at the surface `h(x) = h0 − x tan θ`.
    fn pile(theta_deg: f64, dx: f64) -> Vec<[f64; 3]> {
        let t = theta_deg.to_radians().tan();
        let mut v = Vec::new();
        for i in 0..60 {
            let x = (i as f64 + 0.5) * dx;
            let h = 0.5 - x * t;
            let mut k = 0;
            while (k as f64 + 1.0) * dx <= h {
                v.push([x, 0.0, (k as f64 + 0.5) * dx]);
                k += 1;
            }
        }
        v
    }

    #[test]
    fn repose_angle_of_a_lattice_pile() {
        // Surface quantised to Δx = 1 cm: the fitted angle is within 1° of the slope's.
        for theta in [20.0, 25.0, 30.0, 35.0] {
            let p = pile(theta, 0.01);
            let (angle, fit) = repose_angle(&p, 0, 2, 0.0, 0.6, 0.02, 0.005).unwrap();
            assert!((angle - theta).abs() < 1.0, "θ = {theta}: fitted {angle}");
            assert!(fit.r2 > 0.99, "{fit:?}");
        }
    }

    #[test]
    fn rest_holds_only_over_the_window() {
        // A turning point (one sample below) is not rest; 0.1 s of samples below is.
        let mut r = RestWindow::default();
        let ke = [1e-4, 5e-6, 7e-5, 5e-6, 4e-6, 3e-6];
        let t = [0.0, 0.01, 0.02, 0.03, 0.08, 0.13];
        let out: Vec<bool> = t
            .iter()
            .zip(ke)
            .map(|(&t, k)| r.at_rest(t, k, 1e-5))
            .collect();
        assert_eq!(out, [false, false, false, false, false, true]);
    }

    #[test]
    fn line_fit_is_exact_on_a_line_and_velocity_bins_average() {
        let x = [0.0, 1.0, 2.0, 3.0];
        let y = x.map(|x| 2.5 * x - 1.0);
        let f = fit_line(&x, &y).unwrap();
        assert!((f.slope - 2.5).abs() < 1e-14 && (f.intercept + 1.0).abs() < 1e-14);
        assert!((f.r2 - 1.0).abs() < 1e-14);
        assert!(fit_line(&[1.0, 1.0], &[0.0, 2.0]).is_none());
        let pos = [[0.0, 0.0, 0.005], [0.0, 0.0, 0.006], [0.0, 0.0, 0.015]];
        let vel = [[1.0, 0.0, 0.0], [3.0, 0.0, 0.0], [5.0, 0.0, 0.0]];
        let prof = velocity_profile(&pos, &vel, 2, 0, 0.0, 0.01);
        assert_eq!(prof.len(), 2);
        assert!((prof[0].1 - 2.0).abs() < 1e-15 && prof[0].2 == 2);
        assert!((prof[1].0 - 0.015).abs() < 1e-15 && (prof[1].1 - 5.0).abs() < 1e-15);
        assert_eq!(runout_and_height(&pos, 0, 2), Some((0.0, 0.015)));
    }

    #[test]
    fn overburden_is_the_weight_of_the_connected_stack_above() {
        // Two columns (Δx = 0.01): one a stack of 4 particles 1 cm apart (z = 0.005 … 0.035)
        // with a particle flying 10 cm above it; the other a single particle. Gravity −z.
        let dx = 0.01;
        let mut x: Vec<[f64; 3]> = (0..4)
            .map(|k| [0.005, 0.005, 0.005 + dx * k as f64])
            .collect();
        x.push([0.004, 0.006, 0.135]);
        x.push([0.015, 0.005, 0.005]);
        let out = overburden(&x, [0.0, 0.0, -9.81], 1500.0, dx, 0.024);
        let w = 1500.0 * 9.81;
        let want = [
            3.5 * dx * w,
            2.5 * dx * w,
            1.5 * dx * w,
            0.5 * dx * w,
            0.5 * dx * w,
            0.5 * dx * w,
        ];
        for (k, (o, e)) in out.iter().zip(&want).enumerate() {
            assert!((o - e).abs() < 1e-9 * e, "particle {k}: {o} against {e}");
        }
        // gravity along +x with "up" = −x: the same stack laid along x
        let y: Vec<[f64; 3]> = x.iter().map(|p| [-p[2], p[1], p[0]]).collect();
        let out = overburden(&y, [9.81, 0.0, 0.0], 1500.0, dx, 0.024);
        for (k, (o, e)) in out.iter().zip(&want).enumerate() {
            assert!(
                (o - e).abs() < 1e-9 * e,
                "x-axis, particle {k}: {o} against {e}"
            );
        }
    }
}
