//! A/B timing of the granular step: `step_ab <nx> <ny> <nz> <steps> <threads> [sort_every]`
//! (`sort_every` > 0: particles sorted after construction and every that many steps). Prints the
//! particle-steps per second (wall and CPU) and a checksum of the state after the steps
//! (bit-identical results give the same checksum).
use grainflow_sph::bench::{column_collapse, process_cpu_seconds};
use grainflow_sph::granular::SphGranular;
use std::time::Instant;

fn main() {
    let a: Vec<usize> = std::env::args()
        .skip(1)
        .map(|s| s.parse().expect("integer arguments"))
        .collect();
    let (nx, ny, nz, steps, threads) = (a[0], a[1], a[2], a[3], a[4]);
    let sort_every = a.get(5).copied().unwrap_or(0) as u64;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    pool.install(|| {
        let mut s = SphGranular::new(column_collapse(nx, ny, nz, 3)).expect("params");
        if std::env::var("SCRAMBLE").is_ok() {
            s.scramble_particles(7);
        }
        if sort_every > 0 {
            s.set_sort_every(sort_every);
            s.sort_particles();
        }
        let dt = s.stable_dt();
        s.step(dt).expect("step");
        let c0 = process_cpu_seconds().unwrap_or(0.0);
        let t0 = Instant::now();
        for _ in 0..steps {
            s.step(dt).expect("step");
        }
        let wall = t0.elapsed().as_secs_f64();
        let cpu = process_cpu_seconds().unwrap_or(0.0) - c0;
        let n = (s.n_total() * steps) as f64;
        let mut h = 0u64;
        // In id order, so that a sorted run can be compared with an unsorted one.
        let mut by_id: Vec<usize> = (0..s.n_total()).collect();
        by_id.sort_by_key(|&i| s.ids()[i]);
        for &i in &by_id {
            for c in s.positions()[i].iter().chain(&s.velocities()[i]) {
                h = h.rotate_left(5) ^ c.to_bits();
            }
        }
        println!(
            "n={} threads={threads} wall_rate={:.4e} cpu_rate={:.4e} checksum={h:016x}",
            s.n_total(),
            n / wall,
            n / cpu
        );
    });
}
