//! Throughput of the granular solver: a block settling under its own weight.

use crate::granular::SphGranular;
use crate::params::SphGranularParams;
use grainflow_runtime::BenchLine;
use std::time::Instant;

/// A cube of `n³` interior particles (Δx = 1 cm) in a box with walls on five faces.
pub fn settling_block(n: usize) -> SphGranularParams {
    let dx = 0.01;
    let l = n as f64 * dx;
    let mut p = SphGranularParams::new(dx, [l, l, 2.0 * l], [l, l, l]);
    p.mu_l = 0.5;
    p.dilation = true;
    p
}

/// `bench sph_settling_block`: about 20,000 interior particles (27³ = 19,683; 1,000 when
/// `quick`), particle-steps/s over all (interior + boundary) particles, mean neighbours within 2h,
/// on the current rayon pool.
pub fn bench(quick: bool) -> Vec<BenchLine> {
    let (n, steps) = if quick { (10, 20) } else { (27, 200) };
    let mut out = Vec::new();
    let mut a = match SphGranular::new(settling_block(n)) {
        Ok(a) => a,
        Err(e) => {
            tracing::error!("bench setup failed: {e}");
            return out;
        }
    };
    let dt = a.stable_dt();
    // Warm-up: one step (allocations, first list).
    if a.step(dt).is_err() {
        return out;
    }
    let r0 = a.rebuilds();
    let t0 = Instant::now();
    for _ in 0..steps {
        if a.step(dt).is_err() {
            break;
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    let bytes_per_particle = 0; // not measured yet
    let _ = bytes_per_particle;
    out.push(BenchLine {
        name: "sph_settling_block".into(),
        n: a.n_total() as u64,
        steps: steps as u64,
        threads: grainflow_runtime::par::threads(),
        wall_s: wall,
        extra: vec![
            ("interior".into(), a.n_interior().to_string()),
            (
                "mean_neighbours".into(),
                format!("{:.1}", a.mean_neighbors()),
            ),
            ("list_rebuilds".into(), (a.rebuilds() - r0).to_string()),
        ],
    });
    out
}
