//! Cost of one parallel region on two threads, rayon against [`grainflow_runtime::team`]:
//! `fork_join [work_iters] [imbalance]` runs regions of two items, one `work_iters` long and the
//! other `imbalance` times that, three in a row as a DEM step does, and prints the mean region
//! time and its excess over the longer item. With an idle gap past rayon's spin (about 20 µs on
//! the 2-vCPU Zen 5 kind) its sleeping worker's wake-up shows as 20–30 µs of excess.
use grainflow_runtime::team;
use rayon::prelude::*;
use std::time::Instant;

#[inline(never)]
fn work(n: u64) -> u64 {
    let mut s = 0u64;
    for i in 0..n {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(i);
    }
    std::hint::black_box(s)
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let n: u64 = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(100_000);
    let imb: f64 = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(4.0);
    let reps = 4000;
    let t = Instant::now();
    for _ in 0..200 {
        work(n);
    }
    let w = t.elapsed().as_secs_f64() / 200.0;
    let n2 = (n as f64 * imb) as u64;
    println!(
        "items {:.1} us and {:.1} us, {} regions",
        w * 1e6,
        w * imb * 1e6,
        3 * reps
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let long = w * imb.max(1.0);
    for round in 0..3 {
        let t = Instant::now();
        pool.install(|| {
            for _ in 0..3 * reps {
                (0..2u64).into_par_iter().for_each(|k| {
                    work(if k == 0 { n } else { n2 });
                });
            }
        });
        let r = t.elapsed().as_secs_f64() / (3 * reps) as f64;
        let t = Instant::now();
        pool.install(|| {
            for _ in 0..3 * reps {
                team::map(vec![n, n2], |_, m| work(m));
            }
        });
        let s = t.elapsed().as_secs_f64() / (3 * reps) as f64;
        println!(
            "round {round}: rayon {:.1} us per region ({:+.1} over the longer item), team {:.1} us ({:+.1})",
            r * 1e6,
            (r - long) * 1e6,
            s * 1e6,
            (s - long) * 1e6
        );
    }
}
