//! Cell-list neighbour search, O(N), with periodic axes. Self-contained and free of SPH specifics so
//! it can later be merged with the DEM cell list into one shared module.
//!
//! - [`DomainBox`]: an axis-aligned box, some axes periodic (minimum image, wrapping).
//! - [`CellList`]: particles binned by a counting sort into cells no smaller than the search
//!   radius; on non-periodic axes particles outside the box fall into the edge cells, so nothing is
//!   ever lost, only searched more slowly.
//! - [`NeighborList`]: a compressed (CSR) Verlet list of all `j ≠ i` within a radius, each row
//!   sorted by index. Sorted rows make every sum over neighbours independent of when the list was
//!   built, which keeps results bit-identical across restores and thread counts.

use rayon::prelude::*;

/// Why a search structure could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NeighborError {
    #[error("search radius must be positive and finite; got {0}")]
    BadRadius(f64),
    #[error("box axis {axis} has non-positive or non-finite length {len}")]
    BadBox { axis: usize, len: f64 },
    #[error("periodic axis {axis} of length {len} holds fewer than 3 cells of the search radius {radius}; make the period at least 3 × {radius}")]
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

/// Particles binned into cells of at least the search radius.
#[derive(Clone, Debug)]
pub struct CellList {
    bx: DomainBox,
    radius: f64,
    n: [usize; 3],
    inv_cell: [f64; 3],
    /// `start[c]..start[c + 1]` indexes `items` for cell `c`.
    start: Vec<u32>,
    items: Vec<u32>,
}

impl CellList {
    /// A grid over `bx` whose cells are at least `radius` wide.
    pub fn new(bx: DomainBox, radius: f64) -> Result<CellList, NeighborError> {
        if !(radius.is_finite() && radius > 0.0) {
            return Err(NeighborError::BadRadius(radius));
        }
        let mut n = [1usize; 3];
        let mut inv_cell = [0.0; 3];
        for k in 0..3 {
            let len = bx.len(k);
            if !(len.is_finite() && len > 0.0) {
                return Err(NeighborError::BadBox { axis: k, len });
            }
            let nk = (len / radius).floor().max(1.0);
            if bx.periodic[k] && nk < 3.0 {
                return Err(NeighborError::PeriodTooShort {
                    axis: k,
                    len,
                    radius,
                });
            }
            if nk > 1e6 {
                return Err(NeighborError::TooManyCells(nk as u128));
            }
            n[k] = nk as usize;
            inv_cell[k] = nk / len;
        }
        let total = n[0] as u128 * n[1] as u128 * n[2] as u128;
        if total > 50_000_000 {
            return Err(NeighborError::TooManyCells(total));
        }
        Ok(CellList {
            bx,
            radius,
            n,
            inv_cell,
            start: vec![0; total as usize + 1],
            items: Vec::new(),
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
    }

    /// Calls `f(j)` for every binned particle in the 27 cells around `x` (candidates; the caller
    /// tests the distance).
    #[inline]
    pub fn for_each_candidate(&self, x: &[f64; 3], mut f: impl FnMut(u32)) {
        let c = self.coord(x);
        let range = |k: usize| -> ([usize; 3], usize) {
            let n = self.n[k];
            if self.bx.periodic[k] {
                ([(c[k] + n - 1) % n, c[k], (c[k] + 1) % n], 3)
            } else {
                let lo = c[k].saturating_sub(1);
                let hi = (c[k] + 1).min(n - 1);
                let mut r = [lo, lo, lo];
                let mut m = 0;
                for v in lo..=hi {
                    r[m] = v;
                    m += 1;
                }
                (r, m)
            }
        };
        let (rx, nx) = range(0);
        let (ry, ny) = range(1);
        let (rz, nz) = range(2);
        for &cz in &rz[..nz] {
            for &cy in &ry[..ny] {
                for &cx in &rx[..nx] {
                    let ci = self.index([cx, cy, cz]);
                    for &j in &self.items[self.start[ci] as usize..self.start[ci + 1] as usize] {
                        f(j);
                    }
                }
            }
        }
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
    /// Builds the list from a binned cell list whose cell width is at least `radius`.
    pub fn build(cells: &CellList, positions: &[[f64; 3]], radius: f64) -> NeighborList {
        let n = positions.len();
        let r2 = radius * radius;
        let bx = *cells.domain();
        let parts: Vec<(Vec<u32>, Vec<u32>)> = (0..n.div_ceil(ROWS_PER_TASK))
            .into_par_iter()
            .map(|t| {
                let rows = t * ROWS_PER_TASK..((t + 1) * ROWS_PER_TASK).min(n);
                let mut idx = Vec::with_capacity(rows.len() * 64);
                let mut cnt = Vec::with_capacity(rows.len());
                for i in rows {
                    let s = idx.len();
                    let xi = &positions[i];
                    cells.for_each_candidate(xi, |j| {
                        if j as usize != i {
                            let d = bx.separation(xi, &positions[j as usize]);
                            if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < r2 {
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
        let total: usize = parts.iter().map(|p| p.0.len()).sum();
        let mut offsets = Vec::with_capacity(n + 1);
        let mut indices = Vec::with_capacity(total);
        let mut owner = Vec::with_capacity(total);
        offsets.push(0);
        let mut i = 0u32;
        for (idx, cnt) in parts {
            indices.extend_from_slice(&idx);
            for c in cnt {
                owner.extend(std::iter::repeat_n(i, c as usize));
                offsets.push(offsets[offsets.len() - 1] + c as usize);
                i += 1;
            }
        }
        NeighborList {
            offsets,
            indices,
            owner,
            radius,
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

    #[test]
    fn matches_brute_force_with_periodic_axes() {
        let bx = DomainBox {
            lo: [0.0, -1.0, 0.0],
            hi: [1.0, 1.0, 0.5],
            periodic: [true, false, true],
        };
        let mut s = 7u64;
        // A few particles outside the non-periodic range, to exercise the edge cells.
        let pos: Vec<[f64; 3]> = (0..1500)
            .map(|_| {
                let mut x = [rng(&mut s), -1.2 + 2.4 * rng(&mut s), 0.5 * rng(&mut s)];
                bx.wrap(&mut x);
                x
            })
            .collect();
        let radius = 0.13;
        let mut cells = CellList::new(bx, radius).unwrap();
        cells.bin(&pos);
        let list = NeighborList::build(&cells, &pos, radius);
        let mut brute_pairs = 0usize;
        for i in 0..pos.len() {
            let brute: Vec<u32> = (0..pos.len() as u32)
                .filter(|&j| {
                    let d = bx.separation(&pos[i], &pos[j as usize]);
                    j as usize != i && d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < radius * radius
                })
                .collect();
            brute_pairs += brute.len();
            assert_eq!(list.row(i), &brute[..], "row {i}");
        }
        assert_eq!(list.pairs(), brute_pairs);
        assert!(
            brute_pairs > 1000,
            "the test must exercise pairs: {brute_pairs}"
        );
    }

    #[test]
    fn short_period_is_an_error() {
        let bx = DomainBox {
            lo: [0.0; 3],
            hi: [0.25, 1.0, 1.0],
            periodic: [true, false, false],
        };
        assert!(matches!(
            CellList::new(bx, 0.1),
            Err(NeighborError::PeriodTooShort { axis: 0, .. })
        ));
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
