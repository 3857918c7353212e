//! Profiling harness: the bench's sheared 4k (or `N=32000`) Hertz packing, `STEPS` timed steps on
//! `THREADS` threads (for `perf record -D`), printing the preparation time, the rate of the best
//! block of `STEPS / CHUNKS` steps (`CHUNKS` = 5 by default) and of all of them, and a hash of
//! the final state (equal hashes: the same results to the bit). With `--features block-timing`
//! it also prints the mean wall time of each step region and of each block in it.
use grainflow_dem::bench::{dense_packing, force_shear, frictional, replicate, AMP};
use std::time::Instant;

fn main() {
    let env = |k: &str, d: usize| {
        std::env::var(k)
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(d)
    };
    let (n, steps, threads) = (env("N", 4000), env("STEPS", 4000), env("THREADS", 1));
    // timed in `CHUNKS` blocks of `STEPS / CHUNKS` steps; the best block's rate is the least
    // disturbed by other work on a shared machine
    let chunks = env("CHUNKS", 5).max(1);
    let t0 = Instant::now();
    let base = dense_packing(4000, 42, 6.0).expect("packing");
    let mut d = if n > 4000 {
        replicate(&base, 2).expect("replicate")
    } else {
        base
    };
    let dt = frictional(&mut d);
    let drive = |d: &mut grainflow_dem::Dem<3>| {
        let k = d.steps;
        force_shear(d, AMP, dt, k)
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        for _ in 0..steps / 4 {
            drive(&mut d);
            d.step(dt).unwrap();
        }
    });
    eprintln!("prep {:.2} s", t0.elapsed().as_secs_f64());
    // the contact records off while timed, as the actor runs a window (`RECORDS=1`: every step)
    d.write_records = env("RECORDS", 0) == 1;
    grainflow_dem::timing::reset();
    let t0 = Instant::now();
    let mut best = f64::INFINITY;
    pool.install(|| {
        for _ in 0..chunks {
            let t = Instant::now();
            for _ in 0..steps / chunks {
                drive(&mut d);
                d.step(dt).unwrap();
            }
            best = best.min(t.elapsed().as_secs_f64() / (steps / chunks) as f64);
        }
    });
    let w = t0.elapsed().as_secs_f64();
    // per-region and per-block means of the timed steps (feature `block-timing`; else empty)
    eprint!("{}", grainflow_dem::timing::report());
    eprintln!("best block: rate={:.3e}", d.len() as f64 / best);
    let mut hash = 0xcbf2_9ce4_8422_2325u64;
    for v in d.x.iter().chain(&d.v).flatten().chain(d.w.iter().flatten()) {
        hash = (hash ^ v.to_bits()).wrapping_mul(0x100_0000_01b3);
    }
    eprintln!(
        "state hash {hash:016x} pairs {} contacts {}",
        d.pairs.len(),
        d.contact_counts().0
    );
    eprintln!(
        "n={} steps={steps} threads={threads} wall_s={w:.3} rate={:.3e} per_step={:.3e}",
        d.len(),
        (d.len() * steps) as f64 / w,
        w / steps as f64
    );
}
