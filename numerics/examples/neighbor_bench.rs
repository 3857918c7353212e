//! Neighbour-search bench: the coarse rocket-plume gas lattice (dx = 1/90 m, box 0.5 × 0.1 ×
//! 0.356 m, periodic x and y, h = 1.3 dx, skin 0.39 dx, positions jittered by 0.2 dx) binned
//! and listed with 1 to 6 cells per search radius, in one process. Prints candidates visited
//! per particle, neighbours per particle, and the wall time of one bin + list build (best of
//! `reps`), and checks that every subdivision gives the identical list.
//!
//! `cargo run --release -p grainflow-numerics --example neighbor_bench [dx_inverse] [reps]`

use grainflow_numerics::neighbors::{CellList, DomainBox, NeighborList};
use std::time::Instant;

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
            list = NeighborList::build(&cells, &pos, radius);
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
}
