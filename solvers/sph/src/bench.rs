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

/// CPU time of this process (all threads), from `/proc/self/task/*/schedstat` (Linux; `None`
/// elsewhere). On a shared machine the rate per CPU second is the figure that does not depend
/// on the other load.
pub fn process_cpu_seconds() -> Option<f64> {
    let mut ns = 0u128;
    for t in std::fs::read_dir("/proc/self/task").ok()? {
        let path = t.ok()?.path().join("schedstat");
        let s = std::fs::read_to_string(path).ok()?;
        ns += s.split_whitespace().next()?.parse::<u128>().ok()?;
    }
    Some(ns as f64 * 1e-9)
}

/// A granular column collapse (Table 5.3 grit: ρ0 = 1404 kg/m³, μ = 0.74, μ_b = 0.335, β on,
/// Δx = 1 cm): a column of `nx × ny × nz` particles against the left wall of a box
/// `box_lengths` column lengths long, periodic across (y), released at t = 0 (no gate: the
/// state at the gate's removal).
pub fn column_collapse(nx: usize, ny: usize, nz: usize, box_lengths: usize) -> SphGranularParams {
    let dx = 0.01;
    let (l, w, h) = (nx as f64 * dx, ny as f64 * dx, nz as f64 * dx);
    let mut p = SphGranularParams::new(dx, [box_lengths as f64 * l, w, 1.5 * h], [l, w, h]);
    p.periodic = [false, true, false];
    p.rho0 = 1404.0;
    p.mu_l = 0.74;
    p.basal_friction = Some(0.335);
    p.dilation = true;
    p
}

/// One bench line: `steps` steps of `params` on a pool of `threads` threads.
fn bench_case(
    name: &str,
    params: SphGranularParams,
    steps: usize,
    threads: usize,
) -> Option<BenchLine> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .ok()?;
    pool.install(|| {
        let mut a = match SphGranular::new(params) {
            Ok(a) => a,
            Err(e) => {
                tracing::error!("bench setup failed: {e}");
                return None;
            }
        };
        let dt = a.stable_dt();
        // Warm-up: one step (allocations, first list).
        a.step(dt).ok()?;
        let r0 = a.rebuilds();
        let c0 = process_cpu_seconds();
        let t0 = Instant::now();
        for _ in 0..steps {
            if a.step(dt).is_err() {
                break;
            }
        }
        let wall = t0.elapsed().as_secs_f64();
        let cpu = c0.and_then(|c0| process_cpu_seconds().map(|c1| c1 - c0));
        let per_cpu =
            |n: usize| cpu.map_or("n/a".into(), |c| format!("{:.4e}", (n * steps) as f64 / c));
        Some(BenchLine {
            name: name.into(),
            n: a.n_total() as u64,
            steps: steps as u64,
            threads,
            wall_s: wall,
            extra: vec![
                ("interior".into(), a.n_interior().to_string()),
                (
                    "mean_neighbours".into(),
                    format!("{:.1}", a.mean_neighbors()),
                ),
                ("list_rebuilds".into(), (a.rebuilds() - r0).to_string()),
                (
                    "bytes_per_particle".into(),
                    format!("{:.0}", a.memory_bytes() as f64 / a.n_total() as f64),
                ),
                (
                    "cpu_s".into(),
                    cpu.map_or("n/a".into(), |c| format!("{c:.3}")),
                ),
                ("rate_per_cpu_s".into(), per_cpu(a.n_total())),
                ("interior_rate_per_cpu_s".into(), per_cpu(a.n_interior())),
            ],
        })
    })
}

/// `bench sph`: the granular column collapse at about 20,000 and 100,000 interior particles
/// (50 × 20 × 20 and 100 × 25 × 40), on 1 and 2 threads; particle-steps/s over all (interior +
/// boundary) particles, mean neighbours within 2h, memory per particle. `quick`: a 1,000
/// particle settling block, 20 steps, on the current pool.
///
/// Measured 2026-12-13 on this 2-core machine under a load average of 16 (wall rates are not
/// meaningful then; the rate per CPU second is): 20k (32,960 with boundary), 50 neighbours,
/// 2,046 B/particle: 7.93e5 particle-steps per CPU second on 1 thread, 7.84e5 on 2 (so the two
/// threads lose 1 % to parallel overhead); 100k (131,950), 52 neighbours, 2,144 B/particle:
/// 6.97e5 and 6.93e5. Against PySPH's 1.4e5 per thread (dam_break_3d) that is 5.0-5.7× per
/// thread; the 2-thread speed-up on an idle machine was not measurable in this session.
///
/// Session 4 (loaded, per CPU second, `step_ab` example, 100k): 6.64e5 at the start, 9.40e5
/// on 1 and on 2 threads after the regression fix (`elastic_update` inlined), the support test
/// on F, the fused W/F/density pass and the zipped row walk, all bit-identical.
///
/// Session 5 (loaded, load average 5-7, 1 thread, per CPU second, `step_ab`, 100k, 3 alternating
/// runs each): the 30 timed steps do no list rebuild, and every phase of the step is parallel
/// (CPU seconds over 30 steps: W/F/ρ̃ pass 1.34, momentum 1.09, gradient 0.92, Shepard 0.59,
/// active marks 0.14, stable step 0.11, kicks and the rebuild test 0.05; no serial section
/// measurable), so Amdahl does not explain the 2-thread loss. The lattice's id order is already
/// the neighbour grid's cell order (sorting by cell is the identity: same checksum). Sorting
/// recovers a mixed order (a random order 3.1e5, sorted 9.0e5, the lattice 9.3e5); a Morton
/// order is slower (5.8e5), x-tiles no better (9.0-9.2e5). A list rebuild with a sort costs
/// about 1.6 steps (0.23 s). Rows partitioned inside | outside the support (so the gradient
/// sums skip the 26 % of entries in the skin) were bit-identical but 3 % slower per CPU second
/// (9.13e5 against 9.42e5) and were not kept. No hardware counters in this VM (`perf stat`
/// reports cache events as not supported).
///
/// Session 13, on a slower machine kind (2-vCPU AMD EPYC Zen 1 at 2.0 GHz under KVM, where the
/// same code ran 3× slower than above but PySPH only 1.33× slower: `bash
/// ../shared/anchors/pysph/run.sh` gave 1.05e5 on one thread and 1.88e5 on two, speed-up
/// 1.80), all bit-identical (same `step_ab` checksums): (1) the two-thread loss was load
/// imbalance, not memory: per-phase timers showed the velocity-gradient pass scaling 1.61 while
/// the others scaled 1.8-1.9 — rayon halves an indexed range and splits further only on steals,
/// and that pass's rows are heavy for the interior and nearly free for the boundary particles at
/// the end; capping jobs at [`crate::pairs::PAR_ROWS`] rows made it 1.96. (2) The W/F pass in
/// stages per row (squared distances; the kernel branch-free over them, which vectorises; the
/// density sum) and the Shepard sum without a support branch: +18 % on one thread at 100k
/// (`perf` had the kernel's branches and division at 27 % of the step). `bench sph` then (two
/// runs): 20k 4.19e5 / 4.36e5 on one thread, 7.31e5 / 8.29e5 on two (1.75 / 1.90); 100k
/// 3.67e5 / 3.79e5 and 7.27e5 / 7.29e5 (**1.98 / 1.93**); before, in the same session, 100k
/// 2.92e5 / 3.18e5 and 4.86e5 / 5.50e5 (1.66 / 1.73). Against PySPH measured beside it: 3.5-3.6×
/// per thread at 100k, 4.0-4.2× at 20k. A branch-free minimum image was slower in both forms
/// tried (medians of 5 interleaved 20k `step_ab` runs: selects on the periodic axes only 3.90e5
/// against 4.11e5 with the branches; in another round a select of L, −L or 0 on every axis
/// 3.00e5 against 4.15e5): its branches
/// are predictable on a sorted lattice. Not kept.
pub fn bench(quick: bool) -> Vec<BenchLine> {
    if quick {
        let threads = grainflow_runtime::par::threads();
        return bench_case("sph_settling_block", settling_block(10), 20, threads)
            .into_iter()
            .collect();
    }
    let mut out = Vec::new();
    for (name, (nx, ny, nz), steps) in [
        ("sph_column_collapse_20k", (50, 20, 20), 100),
        ("sph_column_collapse_100k", (100, 25, 40), 30),
    ] {
        for threads in [1, 2] {
            out.extend(bench_case(
                name,
                column_collapse(nx, ny, nz, 3),
                steps,
                threads,
            ));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quick_bench_reports_a_positive_rate() {
        let lines = bench(true);
        assert_eq!(lines.len(), 1);
        let b = &lines[0];
        eprintln!("{b}");
        assert!(b.rate().is_finite() && b.rate() > 0.0, "{b}");
        // Mean neighbours within 2h = 2.4 Δx on a cubic lattice: 56 in the bulk (the 7-shell
        // count of lattice points with 0 < r < 2.4), fewer at the surfaces.
        let nb: f64 = b
            .extra
            .iter()
            .find(|(k, _)| k == "mean_neighbours")
            .and_then(|(_, v)| v.parse().ok())
            .unwrap_or(f64::NAN);
        assert!(nb > 20.0 && nb <= 56.0, "{nb}");
    }
}

#[cfg(test)]
mod full {
    #[test]
    #[ignore = "benchmark (column collapse at 20,000 and 100,000 particles, 1 and 2 threads; a few minutes); run with --ignored --nocapture"]
    fn full_bench() {
        for b in super::bench(false) {
            eprintln!("{b}");
        }
    }
}
