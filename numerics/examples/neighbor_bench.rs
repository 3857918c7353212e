//! Neighbour-search bench: the coarse rocket-plume gas lattice (dx = 1/90 m, box 0.5 × 0.1 ×
//! 0.356 m, periodic x and y, h = 1.3 dx, skin 0.39 dx, positions jittered by 0.2 dx) binned
//! and listed with 1 to 6 cells per search radius, in one process. Prints candidates visited
//! per particle, neighbours per particle, and the wall time of one bin + list build (best of
//! `reps`), and checks that every subdivision gives the identical list.
//!
//! Then an A/B at the default subdivision: [`NeighborList::build`] (candidate runs tested in
//! memory order against a per-run periodic image, rows assembled in parallel) against the build
//! it replaced in session 11 (per-pair minimum image on positions read by index, serial
//! assembly), kept here as the baseline, alternating in one process; `SHUFFLE=1` scrambles the
//! memory order first.
//!
//! `cargo run --release -p grainflow-numerics --example neighbor_bench [dx_inverse] [reps]`

use grainflow_numerics::neighbors::{CellList, DomainBox, NeighborList, DEFAULT_SUBDIVISION};
use rayon::prelude::*;
use std::time::Instant;

/// The session-10 build; returns its entry count (indices + owner + offsets).
fn old_build(cells: &CellList, positions: &[[f64; 3]], radius: f64) -> usize {
    let n = positions.len();
    let r2 = radius * radius;
    let bx = *cells.domain();
    let parts: Vec<(Vec<u32>, Vec<u32>)> = (0..n.div_ceil(512))
        .into_par_iter()
        .map(|t| {
            let rows = t * 512..((t + 1) * 512).min(n);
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
    indices.len() + owner.len() + offsets.len()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let inv: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(90.0);
    let reps: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(5);
    let dx = 1.0 / inv;
    let hi = [0.5, 0.1, (0.356 / dx).round() * dx];
    let bx = DomainBox {
        lo: [0.0; 3],
        hi,
        periodic: [true, true, false],
    };
    let n: [usize; 3] = std::array::from_fn(|k| (hi[k] / dx).round() as usize);
    let mut seed = 11u64;
    let mut rnd = || {
        seed = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = seed;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut pos = Vec::with_capacity(n[0] * n[1] * n[2]);
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                let mut x = [
                    (i as f64 + 0.5 + 0.2 * rnd()) * dx,
                    (j as f64 + 0.5 + 0.2 * rnd()) * dx,
                    (k as f64 + 0.5 + 0.2 * rnd()) * dx,
                ];
                bx.wrap(&mut x);
                pos.push(x);
            }
        }
    }
    if std::env::var_os("SHUFFLE").is_some() {
        for i in (1..pos.len()).rev() {
            let j = ((rnd() + 0.5) * (i as f64 + 1.0)) as usize;
            pos.swap(i, j.min(i));
        }
    }
    let radius = (2.0 * 1.3 + 0.39) * dx;
    println!(
        "neighbor_bench: {} particles, dx = 1/{inv} m, radius {:.4} m, {} threads, best of {reps}",
        pos.len(),
        radius,
        rayon::current_num_threads()
    );
    let mut reference: Option<NeighborList> = None;
    let mut t1 = 0.0;
    for sub in 1..=6 {
        let mut cells = CellList::with_subdivision(bx, radius, sub).unwrap();
        let mut best = f64::INFINITY;
        let mut list = NeighborList::default();
        for _ in 0..reps {
            let t0 = Instant::now();
            cells.bin(&pos);
            list = NeighborList::build(&cells, radius);
            best = best.min(t0.elapsed().as_secs_f64());
        }
        let cand: usize = pos.iter().map(|x| cells.candidates(x)).sum();
        let np = pos.len() as f64;
        if sub == 1 {
            t1 = best;
        }
        println!(
            "bench neighbors sub={sub}: candidates/particle {:.1}, neighbours/particle {:.1}, build {:.3} ms, speed-up vs sub=1 {:.2}",
            cand as f64 / np,
            list.pairs() as f64 / np,
            best * 1e3,
            t1 / best
        );
        match &reference {
            None => reference = Some(list),
            Some(r) => assert!(
                r.offsets == list.offsets && r.indices == list.indices,
                "subdivision {sub} changed the list"
            ),
        }
    }
    let mut cells = CellList::with_subdivision(bx, radius, DEFAULT_SUBDIVISION).unwrap();
    cells.bin(&pos);
    let (mut ta, mut tb) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..reps {
        let t0 = Instant::now();
        let old = old_build(&cells, &pos, radius);
        ta = ta.min(t0.elapsed().as_secs_f64());
        let t0 = Instant::now();
        let l = NeighborList::build(&cells, radius);
        tb = tb.min(t0.elapsed().as_secs_f64());
        assert_eq!(
            old,
            2 * l.pairs() + l.offsets.len(),
            "the two builds differ"
        );
    }
    println!(
        "bench neighbor_ab n={} threads={} old_ms={:.2} new_ms={:.2} ratio={:.3}",
        pos.len(),
        rayon::current_num_threads(),
        ta * 1e3,
        tb * 1e3,
        ta / tb
    );
}
