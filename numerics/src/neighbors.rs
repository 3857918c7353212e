//! Cell-list neighbour search, O(N), with periodic axes. Self-contained and free of SPH specifics so
//! it can later be merged with the DEM cell list into one shared module.
//!
//! - [`DomainBox`]: an axis-aligned box, some axes periodic (minimum image, wrapping).
//! - [`CellList`]: particles binned by a counting sort into cells of a fraction of the search
//!   radius, searched through a precomputed stencil; on non-periodic axes particles outside the box fall into the edge cells, so nothing is
//!   ever lost, only searched more slowly.
//! - [`NeighborList`]: a compressed (CSR) Verlet list of all `j ≠ i` within a radius, each row
//!   sorted by index; [`NeighborList::build_rows`] builds only the rows a caller reads. Sorted rows make every sum over neighbours independent of when the list was
//!   built, which keeps results bit-identical across restores and thread counts.

use rayon::prelude::*;

/// Why a search structure could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NeighborError {
    #[error("search radius must be positive and finite; got {0}")]
    BadRadius(f64),
    #[error("box axis {axis} has non-positive or non-finite length {len}")]
    BadBox { axis: usize, len: f64 },
    #[error("periodic axis {axis} of length {len} is not longer than twice the search radius {radius} (minimum image needs radius < period / 2); make the period longer than {} or the spacing finer", 2.0 * radius)]
    PeriodTooShort { axis: usize, len: f64, radius: f64 },
    #[error("the cell grid would need {0} cells; enlarge the search radius or shrink the box")]
    TooManyCells(u128),
}

/// An axis-aligned box with optionally periodic axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DomainBox {
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    pub periodic: [bool; 3],
}

impl DomainBox {
    pub fn len(&self, k: usize) -> f64 {
        self.hi[k] - self.lo[k]
    }

    /// Minimum-image separation on periodic axes. Exact for `|d| < 1.5 L` (any two wrapped
    /// positions); larger separations are reduced with a rounding division.
    #[inline]
    pub fn min_image(&self, mut d: [f64; 3]) -> [f64; 3] {
        for (k, dk) in d.iter_mut().enumerate() {
            if self.periodic[k] {
                let l = self.hi[k] - self.lo[k];
                if *dk > 0.5 * l {
                    *dk -= l;
                } else if *dk < -0.5 * l {
                    *dk += l;
                }
                if dk.abs() > 0.5 * l {
                    *dk -= l * (*dk / l).round();
                }
            }
        }
        d
    }

    /// `x_a − x_b` with the minimum image.
    #[inline]
    pub fn separation(&self, a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
        self.min_image([a[0] - b[0], a[1] - b[1], a[2] - b[2]])
    }

    /// Maps a position into `[lo, hi)` on periodic axes.
    #[inline]
    pub fn wrap(&self, x: &mut [f64; 3]) {
        for (k, xk) in x.iter_mut().enumerate() {
            if self.periodic[k] && (*xk < self.lo[k] || *xk >= self.hi[k]) {
                let l = self.hi[k] - self.lo[k];
                let mut y = self.lo[k] + (*xk - self.lo[k]).rem_euclid(l);
                if y >= self.hi[k] {
                    y = self.lo[k];
                }
                *xk = y;
            }
        }
    }
}

/// Cells per search radius along each axis by default ([`CellList::new`]). Measured on the
/// coarse rocket-plume gas lattice (12 960 particles at 1/90 m, 101.6 neighbours each; `cargo run
/// --release -p grainflow-numerics --example neighbor_bench`, loaded machine): candidates per
/// particle 734 (1, the 27-cell search), 410 (2), 295 (3), 251 (4), 226 (5), 202 (6); build time
/// 1.55-1.66× faster at 3 than at 1, no better at 4-6 (more rows; noisy under load). With the
/// session-11 build (runs in memory order), at 1/100 m on two threads: 53.7, 45.8, **34.4**,
/// 51.8, 50.1, 81.5 ms for 1-6. 3 it is.
pub const DEFAULT_SUBDIVISION: usize = 3;

/// Particles binned into cells of at least `radius / subdivision`, searched through a
/// precomputed stencil of the cells that can hold a particle within `radius`.
///
/// Decisions:
/// - The stencil is stored as rows along x: for each `(oy, oz)` offset the largest `|ox|` whose
///   cell can still be within the radius (the gap between two cells `o` apart is
///   `max(0, |o| − 1)` cell widths). Cells along x are contiguous in the counting sort, so one
///   row is one slice of `items` (two where a periodic x wraps): empty cells cost nothing.
/// - Periodic axes only need the radius below half the period (minimum image is then unique); a
///   period shorter than the stencil is covered once by the centred window of its cells, so no
///   candidate is visited twice. A period of `2 × radius` or less is an error.
#[derive(Clone, Debug)]
pub struct CellList {
    bx: DomainBox,
    radius: f64,
    n: [usize; 3],
    inv_cell: [f64; 3],
    /// `(oy, oz, max |ox|)` of the stencil.
    rows: Vec<(i32, i32, i32)>,
    /// `start[c]..start[c + 1]` indexes `items` for cell `c`.
    start: Vec<u32>,
    items: Vec<u32>,
    /// The binned positions in `items` order, wrapped into the box on periodic axes: a run of
    /// cells is one contiguous slice of them, read in memory order by [`CellList::for_each_run`].
    xs: Vec<[f64; 3]>,
    /// `slot[i]`: where particle `i` sits in `items` (the inverse of the binning order).
    slot: Vec<u32>,
    /// Per axis, the largest `|o|` whose implied periodic image is the minimum image for every
    /// pair within the radius (`i64::MAX` on a closed axis; see [`CellList::for_each_run`]).
    exact_reach: [i64; 3],
}

/// The offsets `o` of an axis with `n` cells and stencil half-width `m`: `-m..=m`, or on a
/// periodic axis shorter than the stencil the centred window of its `n` cells.
fn axis_offsets(n: usize, m: usize, periodic: bool) -> std::ops::RangeInclusive<i32> {
    let (n, m) = (n as i32, m as i32);
    if periodic && 2 * m + 1 > n {
        let lo = -((n - 1) / 2);
        lo..=lo + n - 1
    } else {
        -m..=m
    }
}

impl CellList {
    /// A grid over `bx` with [`DEFAULT_SUBDIVISION`] cells per search radius.
    pub fn new(bx: DomainBox, radius: f64) -> Result<CellList, NeighborError> {
        CellList::with_subdivision(bx, radius, DEFAULT_SUBDIVISION)
    }

    /// A grid over `bx` whose cells are at least `radius / subdivision` wide (`subdivision = 1`
    /// is the classic 27-cell search).
    pub fn with_subdivision(
        bx: DomainBox,
        radius: f64,
        subdivision: usize,
    ) -> Result<CellList, NeighborError> {
        if !(radius.is_finite() && radius > 0.0) {
            return Err(NeighborError::BadRadius(radius));
        }
        let sub = subdivision.max(1);
        let mut n = [1usize; 3];
        let mut inv_cell = [0.0; 3];
        let mut width = [0.0; 3];
        for k in 0..3 {
            let len = bx.len(k);
            if !(len.is_finite() && len > 0.0) {
                return Err(NeighborError::BadBox { axis: k, len });
            }
            if bx.periodic[k] && 2.0 * radius >= len {
                return Err(NeighborError::PeriodTooShort {
                    axis: k,
                    len,
                    radius,
                });
            }
            let nk = (len * sub as f64 / radius).floor().max(1.0);
            if nk > 1e6 {
                return Err(NeighborError::TooManyCells(nk as u128));
            }
            n[k] = nk as usize;
            inv_cell[k] = nk / len;
            width[k] = len / nk;
        }
        let total = n[0] as u128 * n[1] as u128 * n[2] as u128;
        if total > 50_000_000 {
            return Err(NeighborError::TooManyCells(total));
        }
        // Half-width of the stencil per axis: cells of width w ≥ radius/sub reach ⌈radius/w⌉.
        let m: [usize; 3] = std::array::from_fn(|k| ((radius / width[k]).ceil() as usize).max(1));
        let gap = |o: i32, k: usize| (o.unsigned_abs() as f64 - 1.0).max(0.0) * width[k];
        let mut rows = Vec::new();
        for oz in axis_offsets(n[2], m[2], bx.periodic[2]) {
            for oy in axis_offsets(n[1], m[1], bx.periodic[1]) {
                let rem = radius * radius - gap(oy, 1).powi(2) - gap(oz, 2).powi(2);
                if rem < 0.0 {
                    continue;
                }
                // |ox| − 1 ≤ sqrt(rem)/w, never beyond the stencil half-width.
                let mx = ((rem.sqrt() / width[0]).floor() as i32 + 1).min(m[0] as i32);
                rows.push((oy, oz, mx));
            }
        }
        // A pair within the radius has |d| < r under the minimum image; the image a stencil
        // offset o implies is within (|o| + 1) w of the query. Any other image is at least
        // L − r away, so the implied image is the minimum one when (|o| + 1) w ≤ L − r.
        let exact_reach: [i64; 3] = std::array::from_fn(|k| {
            if bx.periodic[k] {
                ((bx.len(k) - radius) / width[k]).floor() as i64 - 1
            } else {
                i64::MAX
            }
        });
        Ok(CellList {
            bx,
            radius,
            n,
            inv_cell,
            rows,
            start: vec![0; total as usize + 1],
            items: Vec::new(),
            xs: Vec::new(),
            slot: Vec::new(),
            exact_reach,
        })
    }

    pub fn domain(&self) -> &DomainBox {
        &self.bx
    }

    pub fn radius(&self) -> f64 {
        self.radius
    }

    #[inline]
    fn coord(&self, x: &[f64; 3]) -> [usize; 3] {
        let mut c = [0usize; 3];
        for k in 0..3 {
            let t = ((x[k] - self.bx.lo[k]) * self.inv_cell[k]).floor();
            let nk = self.n[k] as f64;
            let t = if self.bx.periodic[k] {
                t.rem_euclid(nk)
            } else {
                t.clamp(0.0, nk - 1.0)
            };
            // NaN positions land in cell 0; callers detect NaN themselves.
            c[k] = if t.is_finite() {
                (t as usize).min(self.n[k] - 1)
            } else {
                0
            };
        }
        c
    }

    #[inline]
    fn index(&self, c: [usize; 3]) -> usize {
        (c[2] * self.n[1] + c[1]) * self.n[0] + c[0]
    }

    /// Bins the particles (counting sort; within a cell, particles keep index order).
    pub fn bin(&mut self, positions: &[[f64; 3]]) {
        let cells: Vec<u32> = positions
            .par_iter()
            .with_min_len(4096)
            .map(|x| self.index(self.coord(x)) as u32)
            .collect();
        self.start.iter_mut().for_each(|s| *s = 0);
        for &c in &cells {
            self.start[c as usize + 1] += 1;
        }
        for c in 0..self.start.len() - 1 {
            self.start[c + 1] += self.start[c];
        }
        let mut fill = self.start.clone();
        self.items.resize(positions.len(), 0);
        for (i, &c) in cells.iter().enumerate() {
            self.items[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
        let bx = self.bx;
        self.xs.clear();
        self.items
            .par_iter()
            .with_min_len(4096)
            .map(|&i| {
                let mut x = positions[i as usize];
                bx.wrap(&mut x);
                x
            })
            .collect_into_vec(&mut self.xs);
        self.slot.resize(positions.len(), 0);
        for (k, &i) in self.items.iter().enumerate() {
            self.slot[i as usize] = k as u32;
        }
    }

    /// Number of particles binned by the last [`CellList::bin`].
    pub fn binned(&self) -> usize {
        self.items.len()
    }

    /// Position of binned particle `i` as binned (wrapped into the box on periodic axes).
    #[inline]
    pub fn binned_position(&self, i: usize) -> [f64; 3] {
        self.xs[self.slot[i] as usize]
    }

    /// Cell coordinate `c + o` on axis `k`, wrapped on a periodic axis, `None` off a closed
    /// one; with it the image shift of that cell's particles (`−L`, `0` or `+L`: where the
    /// offset crossed the period, the candidates' implied image is one period away).
    #[inline]
    fn shift(&self, c: usize, o: i32, k: usize) -> Option<(usize, f64)> {
        let n = self.n[k] as i64;
        let v = c as i64 + o as i64;
        if (0..n).contains(&v) {
            Some((v as usize, 0.0))
        } else if self.bx.periodic[k] {
            Some((
                v.rem_euclid(n) as usize,
                v.div_euclid(n) as f64 * self.bx.len(k),
            ))
        } else {
            None
        }
    }

    /// Calls `f(ids, xs, origin, exact)` for each run of stencil cells around `x` that is
    /// contiguous in memory: the binned particles' indices, their positions (wrapped, same
    /// order), the point `origin` such that `xs[k] − origin` is candidate k's separation from
    /// `x` under the periodic image the run's cell offsets imply, and whether that image is the
    /// minimum image for every candidate within the radius (where `exact` is false, apply
    /// [`DomainBox::min_image`] to the separation: that happens only on a periodic axis shorter
    /// than about two radii plus two cells, for its farthest offsets). Each candidate is visited
    /// once; every particle within the search radius of `x` is among them.
    ///
    /// Decision: the image is resolved per run, not per pair, so the distance test of a
    /// candidate is three subtractions on positions read in memory order ([`NeighborList::build`]
    /// states the measured gain).
    #[inline]
    pub fn for_each_run(
        &self,
        x: &[f64; 3],
        mut f: impl FnMut(&[u32], &[[f64; 3]], [f64; 3], bool),
    ) {
        let mut xw = *x;
        self.bx.wrap(&mut xw);
        let c = self.coord(&xw);
        let nx = self.n[0] as i64;
        let lx = self.bx.len(0);
        let cx = c[0] as i64;
        // Cells `x0..=x1` of row `(cy, cz)` (in the grid, no wrap inside), their particles'
        // implied image shifted by `s`, and whether that image is exact.
        let mut run = |x0: usize, x1: usize, cy: usize, cz: usize, s: [f64; 3], exact: bool| {
            let a = self.start[self.index([x0, cy, cz])] as usize;
            let b = self.start[self.index([x1, cy, cz]) + 1] as usize;
            if a < b {
                f(
                    &self.items[a..b],
                    &self.xs[a..b],
                    [xw[0] - s[0], xw[1] - s[1], xw[2] - s[2]],
                    exact,
                );
            }
        };
        let reach = self.exact_reach;
        for &(oy, oz, mx) in &self.rows {
            let (Some((cy, sy)), Some((cz, sz))) =
                (self.shift(c[1], oy, 1), self.shift(c[2], oz, 2))
            else {
                continue;
            };
            let yz = i64::from(oy.unsigned_abs()) <= reach[1]
                && i64::from(oz.unsigned_abs()) <= reach[2];
            let (mut lo, mut hi) = (cx - mx as i64, cx + mx as i64);
            if !self.bx.periodic[0] {
                run(
                    lo.max(0) as usize,
                    hi.min(nx - 1) as usize,
                    cy,
                    cz,
                    [0.0, sy, sz],
                    yz,
                );
                continue;
            }
            if hi - lo + 1 > nx {
                // A period shorter than the stencil: its nx cells once, centred on the cell.
                lo = cx - (nx - 1) / 2;
                hi = lo + nx - 1;
            }
            let ex = |a: i64, b: i64| yz && (a - cx).abs().max((b - cx).abs()) <= reach[0];
            // The window crosses at most one end of the period.
            if lo < 0 {
                run(
                    (lo + nx) as usize,
                    nx as usize - 1,
                    cy,
                    cz,
                    [-lx, sy, sz],
                    ex(lo, -1),
                );
                run(0, hi as usize, cy, cz, [0.0, sy, sz], ex(0, hi));
            } else if hi >= nx {
                run(
                    lo as usize,
                    nx as usize - 1,
                    cy,
                    cz,
                    [0.0, sy, sz],
                    ex(lo, nx - 1),
                );
                run(0, (hi - nx) as usize, cy, cz, [lx, sy, sz], ex(nx, hi));
            } else {
                run(lo as usize, hi as usize, cy, cz, [0.0, sy, sz], ex(lo, hi));
            }
        }
    }

    /// Calls `f(j)` for every binned particle in the stencil cells around `x` (candidates, each
    /// once; the caller tests the distance). Every particle within the search radius of `x` is
    /// among them.
    #[inline]
    pub fn for_each_candidate(&self, x: &[f64; 3], mut f: impl FnMut(u32)) {
        self.for_each_run(x, |ids, _, _, _| ids.iter().for_each(|&j| f(j)));
    }

    /// A memory order of `positions[range]` that keeps neighbours close: cell by cell in the
    /// grid's row-major cell order (x fastest, z slowest; cells of `radius / subdivision`),
    /// by index within a cell. `order[k]` is the index within `range` of the particle that
    /// goes to place `range.start + k`. Deterministic, and the identity on a lattice built
    /// x fastest (as the SPH blocks are).
    ///
    /// Measured on the 100k SPH column collapse (131,950 particles, 1 thread, `step_ab`, per
    /// CPU second): a random order 3.1e5 particle-steps/s, this order 9.0e5 (the lattice's
    /// 9.3e5); a Morton (Z-order) key 5.8e5 and x-tiles of 8 or 24 cells 9.0-9.2e5, so the
    /// contiguous x-runs of this order matter more than a compact block in 3D.
    pub fn cell_order(&self, positions: &[[f64; 3]], range: std::ops::Range<usize>) -> Vec<u32> {
        let keys: Vec<u32> = positions[range]
            .par_iter()
            .with_min_len(4096)
            .map(|x| self.index(self.coord(x)) as u32)
            .collect();
        // Counting sort by cell: stable, so ties keep their index order.
        let mut start = vec![0u32; self.start.len()];
        for &c in &keys {
            start[c as usize + 1] += 1;
        }
        for c in 0..start.len() - 1 {
            start[c + 1] += start[c];
        }
        let mut order = vec![0u32; keys.len()];
        for (k, &c) in keys.iter().enumerate() {
            order[start[c as usize] as usize] = k as u32;
            start[c as usize] += 1;
        }
        order
    }

    /// Volume of the stencil (m³): the cells searched around a particle away from closed faces.
    pub fn stencil_volume(&self) -> f64 {
        let cell: f64 = self.inv_cell.iter().map(|v| 1.0 / v).product();
        let mut k = 0usize;
        for &(_, _, mx) in &self.rows {
            k += (2 * mx as usize + 1).min(if self.bx.periodic[0] {
                self.n[0]
            } else {
                usize::MAX
            });
        }
        k as f64 * cell
    }

    /// Number of candidates [`CellList::for_each_candidate`] visits around `x` (for benches).
    pub fn candidates(&self, x: &[f64; 3]) -> usize {
        let mut k = 0;
        self.for_each_candidate(x, |_| k += 1);
        k
    }
}

/// A CSR neighbour list: row `i` holds every `j ≠ i` with `|x_i − x_j| < radius` at build time,
/// in increasing `j`.
#[derive(Clone, Debug, Default)]
pub struct NeighborList {
    /// `offsets[i]..offsets[i + 1]` indexes `indices` (and `owner`).
    pub offsets: Vec<usize>,
    pub indices: Vec<u32>,
    /// The row of each entry (`owner[e] = i`), for loops over entries.
    pub owner: Vec<u32>,
    pub radius: f64,
}

const ROWS_PER_TASK: usize = 512;

impl NeighborList {
    /// Builds the list of the positions `cells` last binned ([`CellList::bin`]; bin the
    /// current positions first), with `radius` at most the cell list's search radius.
    ///
    /// Each candidate run ([`CellList::for_each_run`]) is tested in memory order against the
    /// query point shifted by the run's periodic image; the minimum image is applied per pair
    /// only where the cell list says the implied image may not be it. The rows are assembled
    /// in parallel (offsets by a prefix sum, then each task's entries copied into place).
    ///
    /// Measured against the per-pair minimum-image build it replaced, in one process (the
    /// `neighbor_ab` line of `cargo run --release -p grainflow-numerics --example
    /// neighbor_bench [1/dx] [reps]`, best of 9; the plume's gas lattice, 102 neighbours and
    /// 297 candidates per particle; session 11): at 1/100 m (18,000 particles) 90.2 → 61.4 ms
    /// on one thread (1.47×), 50.6 → 32.0 ms on two (1.58×); in a shuffled memory order 1.42×;
    /// at 1/60 m (3,780 particles; the y period is two radii plus a cell, so the farthest
    /// offsets keep the per-pair minimum image) 1.34×. The default `rocket_plume`'s first 2 ms:
    /// 57.1 / 51.4 s → 46.5 / 43.7 s wall (two runs each, alternating, two threads),
    /// bit-identical output.
    pub fn build(cells: &CellList, radius: f64) -> NeighborList {
        NeighborList::build_masked(cells, radius, None)
    }

    /// [`NeighborList::build`] with the rows of the particles `i` where `rows[i]` is false left
    /// empty (their `j` still appear in the other rows): for particles whose own sums no step
    /// reads, such as boundary particles deep in a wall or far from the material. The rows
    /// built are those [`NeighborList::build`] gives, entry for entry.
    pub fn build_rows(cells: &CellList, radius: f64, rows: &[bool]) -> NeighborList {
        NeighborList::build_masked(cells, radius, Some(rows))
    }

    fn build_masked(cells: &CellList, radius: f64, rows: Option<&[bool]>) -> NeighborList {
        let n = cells.binned();
        let r2 = radius * radius;
        let bx = *cells.domain();
        let mask = rows;
        if let Some(m) = mask {
            assert_eq!(m.len(), n, "one row flag per binned particle");
        }
        let parts: Vec<(Vec<u32>, Vec<u32>)> = (0..n.div_ceil(ROWS_PER_TASK))
            .into_par_iter()
            .map(|t| {
                let range = t * ROWS_PER_TASK..((t + 1) * ROWS_PER_TASK).min(n);
                let mut idx = Vec::with_capacity(range.len() * 64);
                let mut cnt = Vec::with_capacity(range.len());
                for i in range {
                    if mask.is_some_and(|m| !m[i]) {
                        cnt.push(0);
                        continue;
                    }
                    let s = idx.len();
                    cells.for_each_run(&cells.binned_position(i), |ids, xs, o, exact| {
                        for (&j, p) in ids.iter().zip(xs) {
                            let mut d = [p[0] - o[0], p[1] - o[1], p[2] - o[2]];
                            if !exact {
                                d = bx.min_image(d);
                            }
                            if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < r2 && j as usize != i {
                                idx.push(j);
                            }
                        }
                    });
                    idx[s..].sort_unstable();
                    cnt.push((idx.len() - s) as u32);
                }
                (idx, cnt)
            })
            .collect();
        let mut offsets = Vec::with_capacity(n + 1);
        offsets.push(0usize);
        for (_, cnt) in &parts {
            for &c in cnt {
                offsets.push(offsets[offsets.len() - 1] + c as usize);
            }
        }
        let total = offsets[n];
        let mut indices = vec![0u32; total];
        let mut owner = vec![0u32; total];
        // Each task's rows are one contiguous range of entries: split the outputs accordingly.
        let mut jobs = Vec::with_capacity(parts.len());
        let (mut ri, mut ro) = (&mut indices[..], &mut owner[..]);
        for (t, (idx, _)) in parts.iter().enumerate() {
            let (a, b) = std::mem::take(&mut ri).split_at_mut(idx.len());
            let (c, d) = std::mem::take(&mut ro).split_at_mut(idx.len());
            (ri, ro) = (b, d);
            jobs.push((t * ROWS_PER_TASK, a, c, idx));
        }
        jobs.into_par_iter().for_each(|(r0, dst, own, idx)| {
            dst.copy_from_slice(idx);
            let base = offsets[r0];
            for i in r0..(r0 + ROWS_PER_TASK).min(n) {
                own[offsets[i] - base..offsets[i + 1] - base].fill(i as u32);
            }
        });
        NeighborList {
            offsets,
            indices,
            owner,
            radius,
        }
    }

    /// One list from lists built with [`NeighborList::build_rows`] on disjoint row sets: row `i`
    /// is taken from the part `(rows, list)` with `rows[i]` set, empty where none has it. All
    /// parts must have the same length; the radius is the first part's.
    pub fn merge(parts: &[(&[bool], &NeighborList)]) -> NeighborList {
        let n = parts.first().map_or(0, |p| p.1.len());
        let source: Vec<Option<&NeighborList>> = (0..n)
            .map(|i| parts.iter().find(|p| p.0[i]).map(|p| p.1))
            .collect();
        let mut offsets = Vec::with_capacity(n + 1);
        offsets.push(0usize);
        for (i, src) in source.iter().enumerate() {
            let len = src.map_or(0, |l| l.row(i).len());
            offsets.push(offsets[i] + len);
        }
        let total = offsets[n];
        let mut indices = vec![0u32; total];
        let mut owner = vec![0u32; total];
        // rows in tasks of ROWS_PER_TASK, each task one contiguous range of entries
        let mut jobs = Vec::with_capacity(n.div_ceil(ROWS_PER_TASK));
        let (mut ri, mut ro) = (&mut indices[..], &mut owner[..]);
        for r0 in (0..n).step_by(ROWS_PER_TASK) {
            let r1 = (r0 + ROWS_PER_TASK).min(n);
            let len = offsets[r1] - offsets[r0];
            let (a, b) = std::mem::take(&mut ri).split_at_mut(len);
            let (c, d) = std::mem::take(&mut ro).split_at_mut(len);
            (ri, ro) = (b, d);
            jobs.push((r0, r1, a, c));
        }
        jobs.into_par_iter().for_each(|(r0, r1, dst, own)| {
            let base = offsets[r0];
            for i in r0..r1 {
                if let Some(l) = source[i] {
                    let (a, b) = (offsets[i] - base, offsets[i + 1] - base);
                    dst[a..b].copy_from_slice(l.row(i));
                    own[a..b].fill(i as u32);
                }
            }
        });
        NeighborList {
            offsets,
            indices,
            owner,
            radius: parts.first().map_or(0.0, |p| p.1.radius),
        }
    }

    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Row `i`: its neighbours.
    #[inline]
    pub fn row(&self, i: usize) -> &[u32] {
        &self.indices[self.offsets[i]..self.offsets[i + 1]]
    }

    /// Entry range of row `i`, to index per-pair arrays aligned with `indices`.
    #[inline]
    pub fn range(&self, i: usize) -> std::ops::Range<usize> {
        self.offsets[i]..self.offsets[i + 1]
    }

    pub fn pairs(&self) -> usize {
        self.indices.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small deterministic pseudo-random generator (SplitMix64) for test positions.
    fn rng(seed: &mut u64) -> f64 {
        *seed = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = *seed;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Checks every row of the list built with `sub` cells per radius against a brute-force
    /// search under the minimum image; returns the number of pairs.
    fn check_against_brute_force(
        bx: DomainBox,
        pos: &[[f64; 3]],
        radius: f64,
        sub: usize,
    ) -> usize {
        let mut cells = CellList::with_subdivision(bx, radius, sub).unwrap();
        cells.bin(pos);
        let list = NeighborList::build(&cells, radius);
        let mut brute_pairs = 0usize;
        for i in 0..pos.len() {
            let brute: Vec<u32> = (0..pos.len() as u32)
                .filter(|&j| {
                    let d = bx.separation(&pos[i], &pos[j as usize]);
                    j as usize != i && d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < radius * radius
                })
                .collect();
            brute_pairs += brute.len();
            assert_eq!(list.row(i), &brute[..], "row {i}, subdivision {sub}");
        }
        assert_eq!(list.pairs(), brute_pairs);
        brute_pairs
    }

    fn random_positions(bx: &DomainBox, count: usize, seed: u64) -> Vec<[f64; 3]> {
        let mut s = seed;
        // A few particles outside the non-periodic ranges, to exercise the edge cells.
        (0..count)
            .map(|_| {
                let mut x = [0.0; 3];
                for k in 0..3 {
                    let (lo, l) = (bx.lo[k], bx.len(k));
                    x[k] = lo - 0.1 * l + 1.2 * l * rng(&mut s);
                }
                bx.wrap(&mut x);
                x
            })
            .collect()
    }

    #[test]
    fn matches_brute_force_with_periodic_axes() {
        let bx = DomainBox {
            lo: [0.0, -1.0, 0.0],
            hi: [1.0, 1.0, 0.5],
            periodic: [true, false, true],
        };
        let pos = random_positions(&bx, 1500, 7);
        for sub in 1..=4 {
            let pairs = check_against_brute_force(bx, &pos, 0.13, sub);
            assert!(pairs > 1000, "the test must exercise pairs: {pairs}");
        }
    }

    /// Periods between 2 and 3 search radii (the old 27-cell search refused them): the stencil
    /// covers each cell of a short period once, and minimum image gives every pair exactly once.
    #[test]
    fn short_periods_match_brute_force() {
        let bx = DomainBox {
            lo: [0.0; 3],
            hi: [0.25, 0.11, 0.4],
            periodic: [true, true, false],
        };
        let pos = random_positions(&bx, 900, 3);
        for sub in 1..=4 {
            let pairs = check_against_brute_force(bx, &pos, 0.05, sub);
            assert!(pairs > 1000, "the test must exercise pairs: {pairs}");
        }
    }

    /// Positions a little outside a periodic box (not wrapped by the caller) are searched under
    /// the minimum image like wrapped ones: the cell list wraps its copy and the query.
    #[test]
    fn unwrapped_positions_match_brute_force() {
        let bx = DomainBox {
            lo: [0.0; 3],
            hi: [0.3, 0.12, 0.4],
            periodic: [true, true, false],
        };
        let mut s = 9u64;
        let pos: Vec<[f64; 3]> = (0..1200)
            .map(|_| {
                std::array::from_fn(|k| bx.lo[k] - 0.05 * bx.len(k) + 1.1 * bx.len(k) * rng(&mut s))
            })
            .collect();
        for sub in 1..=4 {
            let pairs = check_against_brute_force(bx, &pos, 0.05, sub);
            assert!(pairs > 1000, "the test must exercise pairs: {pairs}");
        }
    }

    /// The subdivided stencil visits fewer candidates than the 27-cell search and still finds
    /// every neighbour (the lists above are equal to brute force).
    #[test]
    fn build_rows_gives_the_full_rows_of_the_chosen_particles_only_and_merges() {
        let bx = DomainBox {
            lo: [0.0; 3],
            hi: [0.5, 0.4, 0.3],
            periodic: [true, false, false],
        };
        let pos = random_positions(&bx, 1200, 11);
        let mut cells = CellList::new(bx, 0.06).unwrap();
        cells.bin(&pos);
        let full = NeighborList::build(&cells, 0.06);
        let rows: Vec<bool> = (0..pos.len()).map(|i| i % 3 == 0 || i > 1000).collect();
        let part = NeighborList::build_rows(&cells, 0.06, &rows);
        assert_eq!(part.len(), full.len());
        for (i, &keep) in rows.iter().enumerate() {
            let want: &[u32] = if keep { full.row(i) } else { &[] };
            assert_eq!(part.row(i), want, "row {i}");
        }
        // the two halves of the rows merged give the rows of their union
        let (odd, even): (Vec<bool>, Vec<bool>) = (0..pos.len())
            .map(|i| (rows[i] && i % 2 == 1, rows[i] && i % 2 == 0))
            .unzip();
        let (lo, le) = (
            NeighborList::build_rows(&cells, 0.06, &odd),
            NeighborList::build_rows(&cells, 0.06, &even),
        );
        let merged = NeighborList::merge(&[(&odd, &lo), (&even, &le)]);
        assert_eq!(merged.offsets, part.offsets);
        assert_eq!(merged.indices, part.indices);
        assert_eq!(merged.owner, part.owner);
        let kept: usize = (0..pos.len())
            .filter(|&i| rows[i])
            .map(|i| full.row(i).len())
            .sum();
        assert_eq!((part.pairs(), part.owner.len()), (kept, kept));
        assert!(
            kept > 1000 && kept < full.pairs(),
            "{kept} of {}",
            full.pairs()
        );
    }

    #[test]
    fn subdivision_cuts_candidates() {
        let bx = DomainBox {
            lo: [0.0; 3],
            hi: [1.0; 3],
            periodic: [true, true, true],
        };
        let pos = random_positions(&bx, 4000, 5);
        let count = |sub: usize| -> (usize, f64) {
            let mut cells = CellList::with_subdivision(bx, 0.1, sub).unwrap();
            cells.bin(&pos);
            (
                pos.iter().map(|x| cells.candidates(x)).sum(),
                cells.stencil_volume(),
            )
        };
        let ((c1, v1), (c3, v3)) = (count(1), count(3));
        // Uniform positions in a fully periodic box: candidates scale with the stencil volume
        // (27 cells of r against about 311 of r/3); sampling noise, so 5 % either way.
        let expected = v1 / v3;
        assert!(expected > 2.0, "stencil volumes {v1} / {v3}");
        let ratio = c1 as f64 / c3 as f64;
        assert!(
            (ratio / expected - 1.0).abs() < 0.05,
            "{c1} / {c3} = {ratio}, expected {expected}"
        );
    }

    /// The cell order is a stable permutation sorted by cell (row-major), and the identity on
    /// a lattice built x fastest.
    #[test]
    fn cell_order_sorts_by_cell_and_is_stable() {
        let bx = DomainBox {
            lo: [0.0; 3],
            hi: [0.8, 0.8, 0.8],
            periodic: [false, true, false],
        };
        let cells = CellList::new(bx, 0.3).unwrap();
        let mut lat = Vec::new();
        for k in 0..8 {
            for j in 0..8 {
                for i in 0..8 {
                    lat.push([
                        0.1 * i as f64 + 0.05,
                        0.1 * j as f64 + 0.05,
                        0.1 * k as f64 + 0.05,
                    ]);
                }
            }
        }
        assert_eq!(
            cells.cell_order(&lat, 0..512),
            (0..512).collect::<Vec<u32>>()
        );
        // Random points after 5 skipped ones: a permutation, cells non-decreasing, indices
        // increasing within a cell.
        let pos = random_positions(&bx, 700, 9);
        let order = cells.cell_order(&pos, 5..700);
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..695).collect::<Vec<u32>>());
        let cell = |o: u32| cells.index(cells.coord(&pos[5 + o as usize]));
        for w in order.windows(2) {
            let (a, b) = (cell(w[0]), cell(w[1]));
            assert!(a < b || (a == b && w[0] < w[1]), "{w:?}: cells {a} {b}");
        }
    }

    #[test]
    fn short_period_is_an_error() {
        let bx = DomainBox {
            lo: [0.0; 3],
            hi: [0.2, 1.0, 1.0],
            periodic: [true, false, false],
        };
        assert!(matches!(
            CellList::new(bx, 0.1),
            Err(NeighborError::PeriodTooShort { axis: 0, .. })
        ));
        assert!(CellList::new(bx, 0.099).is_ok());
        assert!(matches!(
            CellList::new(bx, f64::NAN),
            Err(NeighborError::BadRadius(_))
        ));
    }

    #[test]
    fn wrap_and_min_image() {
        let bx = DomainBox {
            lo: [0.0; 3],
            hi: [1.0; 3],
            periodic: [true, true, false],
        };
        let mut x = [-0.25, 2.5, -3.0];
        bx.wrap(&mut x);
        assert_eq!(x, [0.75, 0.5, -3.0]);
        let d = bx.separation(&[0.95, 0.05, 0.5], &[0.05, 0.95, 0.1]);
        assert!(
            (d[0] + 0.1).abs() < 1e-12 && (d[1] - 0.1).abs() < 1e-12 && (d[2] - 0.4).abs() < 1e-12
        );
    }
}
