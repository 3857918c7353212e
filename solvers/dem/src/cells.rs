//! Cell lists with a Verlet skin: O(N) half neighbour lists in `D` dimensions, periodic in any
//! subset of axes.
//!
//! Standalone on purpose (no DEM specifics): it is meant to move to a shared crate for SPH.
//!
//! - [`Domain`] holds the box and its periodic axes, wraps positions and applies the minimum
//!   image convention.
//! - [`build_half_list`] bins points into cells no smaller than the interaction range and returns
//!   every pair `i < j` that the caller's `accept` predicate keeps, sorted by `(i, j)`. The result
//!   is deterministic and independent of the thread count (chunks of `i` are built in parallel
//!   and concatenated in order).
//! - [`Skin`] decides when a list built with range `cutoff + skin` must be rebuilt: when any point
//!   moved more than `skin / 2` since the build (then no pair can have come closer than `cutoff`
//!   unseen).
//!
//! Along a non-periodic axis the grid spans the points' bounding box, so points may leave the box;
//! along a periodic axis the grid spans the box and needs `L >= 2 * range` (minimum image).

use rayon::prelude::*;

/// An axis-aligned box, periodic along the axes where `periodic[k]` is set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Domain<const D: usize> {
    pub lo: [f64; D],
    pub hi: [f64; D],
    pub periodic: [bool; D],
}

impl<const D: usize> Domain<D> {
    pub fn length(&self, k: usize) -> f64 {
        self.hi[k] - self.lo[k]
    }

    /// Minimum image of a separation vector along the periodic axes, for separations of points
    /// that lie within half a box length of the box (as wrapped points plus drift since the
    /// last wrap do): one shift per axis, no rounding call. Branch-free (the shift is `±l` or
    /// `0`, so the result is the same as subtracting or adding `l` where needed): which pairs
    /// straddle a periodic boundary is data, and a mispredicted branch per such pair cost the
    /// DEM pair pass about a tenth of its time.
    #[inline(always)]
    pub fn min_image(&self, d: &mut [f64; D]) {
        for k in 0..D {
            if self.periodic[k] {
                let l = self.hi[k] - self.lo[k];
                let h = 0.5 * l;
                let up = (d[k] > h) as i32 as f64;
                let down = (d[k] < -h) as i32 as f64;
                d[k] -= (up - down) * l;
            }
        }
    }

    /// Which shift [`Domain::min_image`] applies to `d`, as a code: per axis `m_k ∈ {-1, 0, 1}`
    /// (`d_k` becomes `d_k - m_k L_k`), packed as `Σ (m_k + 1) 3^k` (below 27).
    pub fn image_code(&self, d: &[f64; D]) -> u8 {
        let mut code = 0u8;
        for k in (0..D).rev() {
            let mut m = 1u8;
            if self.periodic[k] {
                let h = 0.5 * self.length(k);
                m = 1 + (d[k] > h) as u8 - (d[k] < -h) as u8;
            }
            code = 3 * code + m;
        }
        code
    }

    /// The shifts of every image code: `d[k] -= table[code][k]` is [`Domain::min_image`] to the
    /// bit for a separation whose code is `code` (the shift is `±L_k` or `0` either way). Sized
    /// 32 so that `code & 31` indexes it without a bounds check.
    pub fn image_table(&self) -> [[f64; D]; 32] {
        let mut t = [[0.0; D]; 32];
        for (code, row) in t.iter_mut().enumerate().take(3usize.pow(D as u32)) {
            let mut c = code;
            for (k, v) in row.iter_mut().enumerate() {
                let m = (c % 3) as f64 - 1.0;
                c /= 3;
                *v = if self.periodic[k] {
                    m * self.length(k)
                } else {
                    0.0
                };
            }
        }
        t
    }

    /// Minimum image for any separation (rounds; slower).
    pub fn min_image_any(&self, d: &mut [f64; D]) {
        for k in 0..D {
            if self.periodic[k] {
                let l = self.hi[k] - self.lo[k];
                d[k] -= l * (d[k] / l).round();
            }
        }
    }

    /// Wraps a position into the box along the periodic axes.
    #[inline]
    pub fn wrap(&self, x: &mut [f64; D]) {
        for k in 0..D {
            if self.periodic[k] {
                let l = self.hi[k] - self.lo[k];
                let mut y = x[k] - self.lo[k];
                // one shift covers points within a box length of the box (the common case)
                if y < 0.0 {
                    y += l;
                } else if y >= l {
                    y -= l;
                }
                if !(0.0..l).contains(&y) {
                    y -= l * (y / l).floor();
                }
                // `floor` can leave y == l by rounding; fold it back.
                if y >= l {
                    y -= l;
                }
                x[k] = self.lo[k] + y;
            }
        }
    }
}

/// Why a list could not be built.
#[derive(Clone, Debug, PartialEq)]
pub enum CellError {
    /// A periodic axis is shorter than twice the interaction range.
    BoxTooSmall {
        axis: usize,
        length: f64,
        range: f64,
    },
    /// A coordinate is NaN or infinite.
    NonFinite { index: usize },
    /// The range is not positive and finite.
    BadRange(f64),
}

impl std::fmt::Display for CellError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CellError::BoxTooSmall {
                axis,
                length,
                range,
            } => write!(
                f,
                "periodic axis {axis} has length {length:.6e} m, less than twice the neighbour range {range:.6e} m"
            ),
            CellError::NonFinite { index } => write!(f, "point {index} has a non-finite coordinate"),
            CellError::BadRange(r) => write!(f, "neighbour range {r} is not positive and finite"),
        }
    }
}

/// Largest number of cells per axis (bounds memory for sparse, spread-out point sets).
const MAX_CELLS_PER_AXIS: usize = 1 << 10;

/// The pair search's cells are `range / STENCIL` wide and its stencil spans `STENCIL` cells each
/// way. Measured on the dense 4k bench packing (one thread, same process, loaded machine:
/// `bench::tests::rebuild_cost_in_steps`): 27 range-size cells search 1.86-1.97x faster than 125
/// half-size ones (`STENCIL = 2`, the first choice: 7.9-9.4 vs 4.0-5.0 steps' time per search). Those
/// hold 42 % less volume, so fewer distance tests, but with ~0.3 points per cell the per-cell
/// work (125 neighbour cells per point) dominated.
pub(crate) const STENCIL: usize = 1;

/// [`cell_order`] sorts by cells `range / ORDER_SUBDIV` wide: finer than the search's, so that
/// points close in space are close in memory.
const ORDER_SUBDIV: usize = 2;

/// Points per chunk of `i` in the parallel build (fixed, so the output is thread independent).
const BUILD_CHUNK: usize = 2048;

struct Grid<const D: usize> {
    origin: [f64; D],
    inv_w: [f64; D],
    n: [usize; D],
    /// CSR: points of cell `c` are `order[start[c]..start[c+1]]`, in increasing index.
    start: Vec<u32>,
    order: Vec<u32>,
    cell_of: Vec<u32>,
}

impl<const D: usize> Grid<D> {
    #[inline(always)]
    fn coords(&self, x: &[f64; D]) -> [usize; D] {
        let mut c = [0usize; D];
        for k in 0..D {
            // truncation is floor for t >= 0; negative (and NaN) t map to cell 0
            let t = (x[k] - self.origin[k]) * self.inv_w[k];
            let t = if t > 0.0 { t } else { 0.0 };
            c[k] = (t as usize).min(self.n[k] - 1);
        }
        c
    }

    #[inline(always)]
    fn linear(&self, c: &[usize; D]) -> usize {
        let mut l = 0;
        for k in (0..D).rev() {
            l = l * self.n[k] + c[k];
        }
        l
    }
}

/// Half neighbour list: every accepted pair `i < j` once, sorted by `(i, j)`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PairList {
    pub i: Vec<u32>,
    pub j: Vec<u32>,
}

impl PairList {
    pub fn len(&self) -> usize {
        self.i.len()
    }
    pub fn is_empty(&self) -> bool {
        self.i.is_empty()
    }
}

/// Builds the half list of pairs within `range` (the grid's cell size lower bound; the caller's
/// `accept(i, j, d)` sees the minimum-image separation `d = x_j - x_i` and decides, e.g. by a
/// per-pair cutoff no larger than `range`).
pub fn build_half_list<const D: usize>(
    domain: &Domain<D>,
    x: &[[f64; D]],
    range: f64,
    accept: impl Fn(usize, usize, &[f64; D]) -> bool + Sync,
) -> Result<PairList, CellError> {
    half_list_with_stencil(domain, x, range, STENCIL, accept)
}

/// [`build_half_list`] with cells `range / stencil` wide and a stencil of `stencil` cells each
/// way (the same pairs for any `stencil >= 1`; exposed for the benchmark).
pub(crate) fn half_list_with_stencil<const D: usize>(
    domain: &Domain<D>,
    x: &[[f64; D]],
    range: f64,
    stencil: usize,
    accept: impl Fn(usize, usize, &[f64; D]) -> bool + Sync,
) -> Result<PairList, CellError> {
    if !(range.is_finite() && range > 0.0) {
        return Err(CellError::BadRange(range));
    }
    let n = x.len();
    if n == 0 {
        return Ok(PairList::default());
    }
    // wrapped copies: separations of wrapped points need only one shift per periodic axis
    let x = wrapped(domain, x)?;
    let x = &x[..];
    let grid = make_grid(domain, x, range, range / stencil as f64)?;

    // Stencil: offsets in [-stencil, stencil]^D whose cells can hold a point within `range` (the gap between
    // the cells is below `range`). Duplicates arise only on periodic axes with fewer than `2 stencil + 1`
    // cells; they are removed per cell then.
    let mut offsets: Vec<[i64; D]> = Vec::new();
    let side = 2 * stencil + 1;
    let nst = side.pow(D as u32);
    for s in 0..nst {
        let mut o = [0i64; D];
        let mut t = s;
        for ok in o.iter_mut() {
            *ok = (t % side) as i64 - stencil as i64;
            t /= side;
        }
        let mut gap2 = 0.0;
        for k in 0..D {
            let g = (o[k].abs() - 1).max(0) as f64 / grid.inv_w[k];
            gap2 += g * g;
        }
        if gap2 < range * range {
            offsets.push(o);
        }
    }
    let dedupe = (0..D).any(|k| domain.periodic[k] && grid.n[k] < side);

    let chunks: Vec<(Vec<u32>, Vec<u32>)> = (0..n.div_ceil(BUILD_CHUNK))
        .into_par_iter()
        .map(|ch| {
            let mut oi = Vec::new();
            let mut oj = Vec::new();
            let mut cells: Vec<usize> = Vec::with_capacity(nst);
            let mut row: Vec<u32> = Vec::new();
            let mut last_cell = usize::MAX;
            for i in ch * BUILD_CHUNK..((ch + 1) * BUILD_CHUNK).min(n) {
                let ci = grid.coords(&x[i]);
                let li = grid.linear(&ci);
                // consecutive points in one cell (the common case for cell-sorted points)
                // share the neighbour-cell list
                if li != last_cell {
                    last_cell = li;
                    cells.clear();
                }
                'st: for o in offsets
                    .iter()
                    .take(if cells.is_empty() { offsets.len() } else { 0 })
                {
                    let mut cc = [0usize; D];
                    for k in 0..D {
                        let m = grid.n[k] as i64;
                        let mut v = ci[k] as i64 + o[k];
                        if domain.periodic[k] {
                            while v < 0 {
                                v += m;
                            }
                            while v >= m {
                                v -= m;
                            }
                        } else if v < 0 || v >= m {
                            continue 'st;
                        }
                        cc[k] = v as usize;
                    }
                    let l = grid.linear(&cc);
                    if !dedupe || !cells.contains(&l) {
                        cells.push(l);
                    }
                }
                row.clear();
                for &c in &cells {
                    let members = &grid.order[grid.start[c] as usize..grid.start[c + 1] as usize];
                    // members increase: skip the ones not above i at once
                    let first = members.partition_point(|&j| j as usize <= i);
                    for &j in &members[first..] {
                        let j = j as usize;
                        let mut d = [0.0; D];
                        for k in 0..D {
                            d[k] = x[j][k] - x[i][k];
                        }
                        domain.min_image(&mut d);
                        if accept(i, j, &d) {
                            row.push(j as u32);
                        }
                    }
                }
                row.sort_unstable();
                for &j in &row {
                    oi.push(i as u32);
                    oj.push(j);
                }
            }
            (oi, oj)
        })
        .collect();
    let total_pairs: usize = chunks.iter().map(|c| c.0.len()).sum();
    let mut out = PairList {
        i: Vec::with_capacity(total_pairs),
        j: Vec::with_capacity(total_pairs),
    };
    for (ci, cj) in chunks {
        out.i.extend_from_slice(&ci);
        out.j.extend_from_slice(&cj);
    }
    Ok(out)
}

/// Bins wrapped, finite points into cells no smaller than `cell` (CSR, stable within a cell);
/// periodic axes must be at least `2 range` long.
fn make_grid<const D: usize>(
    domain: &Domain<D>,
    x: &[[f64; D]],
    range: f64,
    cell: f64,
) -> Result<Grid<D>, CellError> {
    let n = x.len();
    let mut origin = [0.0; D];
    let mut inv_w = [0.0; D];
    let mut ncell = [1usize; D];
    for k in 0..D {
        let (lo, len) = if domain.periodic[k] {
            let l = domain.length(k);
            if l < 2.0 * range {
                return Err(CellError::BoxTooSmall {
                    axis: k,
                    length: l,
                    range,
                });
            }
            (domain.lo[k], l)
        } else {
            let mut lo = f64::INFINITY;
            let mut hi = f64::NEG_INFINITY;
            for p in x {
                lo = lo.min(p[k]);
                hi = hi.max(p[k]);
            }
            (lo, (hi - lo).max(cell))
        };
        let m = ((len / cell).floor() as usize).clamp(1, MAX_CELLS_PER_AXIS);
        origin[k] = lo;
        ncell[k] = m;
        inv_w[k] = m as f64 / len;
    }
    let total: usize = ncell.iter().product();
    let mut grid = Grid {
        origin,
        inv_w,
        n: ncell,
        start: vec![0; total + 1],
        order: vec![0; n],
        cell_of: vec![0; n],
    };
    // Counting sort into cells (stable: increasing index within a cell).
    for (i, p) in x.iter().enumerate() {
        let c = grid.linear(&grid.coords(p)) as u32;
        grid.cell_of[i] = c;
        grid.start[c as usize + 1] += 1;
    }
    for c in 0..total {
        grid.start[c + 1] += grid.start[c];
    }
    let mut fill = grid.start.clone();
    for i in 0..n {
        let c = grid.cell_of[i] as usize;
        grid.order[fill[c] as usize] = i as u32;
        fill[c] += 1;
    }

    Ok(grid)
}

/// Wraps and validates points (see [`build_half_list`]).
fn wrapped<const D: usize>(domain: &Domain<D>, x: &[[f64; D]]) -> Result<Vec<[f64; D]>, CellError> {
    for (i, p) in x.iter().enumerate() {
        if p.iter().any(|c| !c.is_finite()) {
            return Err(CellError::NonFinite { index: i });
        }
    }
    Ok(x.iter()
        .map(|p| {
            let mut q = *p;
            domain.wrap(&mut q);
            q
        })
        .collect())
}

/// A cache-friendly order of the points: cell by cell (the cells [`build_half_list`] uses for
/// this `range`, last axis slowest), increasing index within a cell. `order[new] = old`.
pub fn cell_order<const D: usize>(
    domain: &Domain<D>,
    x: &[[f64; D]],
    range: f64,
) -> Result<Vec<u32>, CellError> {
    if !(range.is_finite() && range > 0.0) {
        return Err(CellError::BadRange(range));
    }
    if x.is_empty() {
        return Ok(Vec::new());
    }
    let x = wrapped(domain, x)?;
    Ok(make_grid(domain, &x, range, range / ORDER_SUBDIV as f64)?.order)
}

/// Verlet-skin bookkeeping: the positions at the last build.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Skin<const D: usize> {
    pub x_ref: Vec<[f64; D]>,
}

impl<const D: usize> Skin<D> {
    pub fn record(&mut self, x: &[[f64; D]]) {
        self.x_ref.clear();
        self.x_ref.extend_from_slice(x);
    }

    /// Whether some point moved more than `skin / 2` (minimum image) since [`Skin::record`].
    pub fn needs_rebuild(&self, domain: &Domain<D>, x: &[[f64; D]], skin: f64) -> bool {
        if self.x_ref.len() != x.len() {
            return true;
        }
        let lim2 = 0.25 * skin * skin;
        x.par_iter().zip(self.x_ref.par_iter()).any(|(a, b)| {
            let mut d = [0.0; D];
            for k in 0..D {
                d[k] = a[k] - b[k];
            }
            domain.min_image(&mut d);
            let mut s = 0.0;
            for v in d {
                s += v * v;
            }
            // NaN compares false: a NaN point forces a rebuild, which reports it.
            s > lim2 || s.is_nan()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// The image code's table shift is `min_image` to the bit, on every mix of periodic axes,
    /// for separations across, near and beyond half a box (and ±0), in 2D and 3D.
    #[test]
    fn image_table_shift_is_min_image_to_the_bit() {
        fn run<const D: usize>(periodic: [bool; D]) {
            let dom = Domain {
                lo: [-0.3; D],
                hi: [0.7; D],
                periodic,
            };
            let table = dom.image_table();
            let mut rng = Lcg(7);
            let mut seps: Vec<[f64; D]> = (0..2000)
                .map(|_| {
                    let mut d = [0.0; D];
                    for v in d.iter_mut() {
                        *v = 1.6 * rng.next() - 0.8;
                    }
                    d
                })
                .collect();
            seps.push([0.5; D]);
            seps.push([-0.5; D]);
            seps.push([f64::from_bits(0.5f64.to_bits() + 1); D]);
            seps.push([-0.0; D]);
            for d in seps {
                let mut want = d;
                dom.min_image(&mut want);
                let code = dom.image_code(&d) as usize;
                assert!(code < 3usize.pow(D as u32));
                let mut got = d;
                for k in 0..D {
                    got[k] -= table[code][k];
                }
                for k in 0..D {
                    assert_eq!(got[k].to_bits(), want[k].to_bits(), "{d:?} {periodic:?}");
                }
            }
        }
        run([true, true, true]);
        run([true, false, true]);
        run([false, false, false]);
        run([false, true]);
        run([true, true]);
    }

    fn brute<const D: usize>(dom: &Domain<D>, x: &[[f64; D]], r: f64) -> Vec<(u32, u32)> {
        let mut v = Vec::new();
        for i in 0..x.len() {
            for j in i + 1..x.len() {
                let mut d = [0.0; D];
                for k in 0..D {
                    d[k] = x[j][k] - x[i][k];
                }
                dom.min_image_any(&mut d);
                if d.iter().map(|a| a * a).sum::<f64>() < r * r {
                    v.push((i as u32, j as u32));
                }
            }
        }
        v
    }

    fn check<const D: usize>(periodic: [bool; D], n: usize, r: f64, seed: u64) {
        let dom = Domain {
            lo: [0.0; D],
            hi: [1.0; D],
            periodic,
        };
        let mut g = Lcg(seed);
        let x: Vec<[f64; D]> = (0..n)
            .map(|_| {
                let mut p = [0.0; D];
                for c in p.iter_mut() {
                    // some points outside the box along non-periodic axes
                    *c = 1.2 * g.next() - 0.1;
                }
                p
            })
            .collect();
        let want = brute(&dom, &x, r);
        // the default stencil and the finer ones give the same list
        for stencil in [STENCIL, 2, 3] {
            let l = half_list_with_stencil(&dom, &x, r, stencil, |_, _, d| {
                d.iter().map(|a| a * a).sum::<f64>() < r * r
            })
            .unwrap();
            let got: Vec<(u32, u32)> = l.i.iter().zip(&l.j).map(|(&a, &b)| (a, b)).collect();
            assert_eq!(got, want, "periodic={periodic:?}, stencil {stencil}");
        }
    }

    #[test]
    fn matches_brute_force_in_2d_and_3d_with_any_periodicity() {
        check::<2>([false, false], 400, 0.07, 1);
        check::<2>([true, false], 400, 0.07, 2);
        check::<2>([true, true], 400, 0.3, 3); // 3 cells per axis
        check::<2>([true, true], 400, 0.45, 4); // 2 cells per axis: stencil deduplicated
        check::<3>([false, false, false], 600, 0.12, 5);
        check::<3>([true, false, true], 600, 0.12, 6);
        check::<3>([true, true, true], 600, 0.4, 7);
    }

    #[test]
    fn too_small_periodic_box_is_an_error() {
        let dom = Domain {
            lo: [0.0; 2],
            hi: [1.0; 2],
            periodic: [true, false],
        };
        let x = vec![[0.5, 0.5]; 3];
        assert!(matches!(
            build_half_list(&dom, &x, 0.6, |_, _, _| true),
            Err(CellError::BoxTooSmall { axis: 0, .. })
        ));
    }

    #[test]
    fn skin_triggers_rebuild_past_half_skin() {
        let dom = Domain {
            lo: [0.0; 2],
            hi: [1.0; 2],
            periodic: [true, true],
        };
        let mut s = Skin::default();
        s.record(&[[0.99, 0.5]]);
        // wrapped across the periodic boundary: moved 0.02, not 0.98
        assert!(!s.needs_rebuild(&dom, &[[0.01, 0.5]], 0.05));
        assert!(s.needs_rebuild(&dom, &[[0.03, 0.5]], 0.05));
    }
}
