//! `grainflow bench dem`: dense 3D Hertz packings with tangential history, slowly sheared.
//!
//! Preparation (not timed): seeded random loose packing of bidisperse spheres (radii
//! `(1 ± 0.2) d̃ / 2`, half each) in a fully periodic cube, affine compression with frictionless
//! contacts and background damping until the coordination number reaches about six, relaxation;
//! the 32,000-sphere packing is the 4,000 one replicated 2 × 2 × 2. Timed: `μ_p = 0.3`, Hertz
//! with history (`k_t = k_n / 2`), Verlet skin 0.1 d, driven by a Kolmogorov body force
//! `a_x = A sin(2π y / L)` (a velocity update between steps, O(N)). The jammed frictional
//! packing only creeps under it, so the list is rebuilt rarely (`steps_per_rebuild`); the
//! `_rebuild20` lines force a rebuild (with particle sort) every 20 steps to bound the cost of a
//! faster shear flow, such as the LAMMPS reference's simple shear.
//!
//! Each line reports particle-steps per second, the contacts per particle, the pairs per
//! particle in the half list, steps per neighbour-list rebuild and heap bytes per particle.
//! On more than one thread, one [`capacity`] line per size puts the speed-up beside what the
//! host gave two independent one-thread copies in the same minute.
//!
//! Session 14 (the 2-vCPU Zen 1 kind, LAMMPS `gran/hertz/history` alternating with it): one core
//! 4k 5.08–5.42e6 against 4.11–4.79e6 (1.06–1.32×), 32k 3.01–3.95e6 against 2.98–3.60e6
//! (0.87–1.11×), from 0.82–0.98× in session 12. What moved it, all bit-identical (the
//! `dem_profile` hash `6871da1324a4e1af` for 4k × 1,000 steps before and after): one 64-byte
//! record per pair ([`crate::solver::PairOut`]), the minimum image's shift stored per pair at
//! the list build ([`crate::cells::Domain::image_code`]), `m_eff` and `R_eff` stored per pair,
//! the coefficients of a one-material batch set once, and, from 65,536 pairs on, a prefetch of
//! the particle pass's scattered records. Per particle our 32k runs at 0.55–0.6 of our 4k where
//! LAMMPS's runs at 0.75–0.85: per pair we keep 121 bytes (list, history, record, incidence,
//! image, constants) and read the record twice a step, LAMMPS about 32 (neighbour index,
//! history) with the forces summed into the particles directly.
//!
//! Session 15 (same kind, 22:50–22:56 UTC, LAMMPS alternating with `bench dem --threads 1`, five
//! rounds): the pair pass now sums into particle blocks that own their rows' pairs (shares for
//! later blocks spilled in pair order, blocks cut where the pairs split evenly; see
//! `Dem::pair_pass`), writes the records past the caches, and the incidence lists are gone:
//! 755 bytes per particle. One core: 4k 4.12–5.47e6 against 4.11–4.64e6 (0.95–1.33×, median
//! 1.14×), 32k 3.60–4.95e6 against 3.62–4.07e6 (0.99–1.32×, median 1.11×); two threads back to
//! back 4k 1.80 / 1.46, 32k 2.08 / 2.09. Not the 1.5× per core: at 4,000 spheres the pair
//! kernel itself (about 80 cycles per list pair, spread over its stages with no single hot spot
//! in `perf annotate`) is what is left. Tried and not kept: packing what the pair pass gathers
//! (x, r, v, ω) into one 80-byte record per particle at the start of each pass, 0.985× at 32k
//! (six interleaved rounds, the packing included).
//!
//! Session 16 (same kind, LAMMPS alternating with `bench dem --threads 1`, four rounds, 00:49–00:53
//! UTC): built for the host CPU (`.cargo/config.toml`), contact records written at the last
//! timed step only (as the actors write them at a window's end, [`crate::solver::Dem::write_records`]),
//! and the forcing kicked every [`FORCE_EVERY`] steps. One core: 4k 6.44–7.16e6 against
//! 4.24–4.97e6 (1.42–1.52×, median 1.455×), 32k 5.60–6.31e6 against 3.90–4.44e6 (1.28–1.61×,
//! median 1.37×; an earlier set 1.58–1.76×, median 1.66×); above 1.5× the reference
//! figures (3.9e6 / 3.5e6) in every round. Two threads back to back, one undisturbed round: 4k
//! 1.95, 32k 1.83.
//!
//! Session 25 (the 2-vCPU Zen 5 kind, a noisy host): the step's three parallel regions (drift,
//! pair pass, particle pass) and this bench's forcing run on [`grainflow_runtime::team`], whose
//! workers spin between regions and start with their own share of the blocks, instead of rayon,
//! whose idle worker sleeps after about 20 µs and costs 20–30 µs to wake (measured with a
//! two-thread microbenchmark on this kind). Bit-identical (`dem_profile` hash
//! `6995b4a85596f6be`). `dem_profile` 4k, six interleaved rounds (rayon build against team
//! build): two-thread speed-up median 1.15 → 1.63 (best against best 1.60 → 1.84); 32k, three
//! rounds, 2.08 → 2.02 (the rayon build's 1.27–3.45 spread down to 1.98–2.06). Side by side with
//! LAMMPS (`scripts/dem_side_by_side.sh`, two sets of six rounds) the 4k speed-up's median was
//! 1.99 in one set and 1.16 in the other (LAMMPS 1.68 / 1.94), so on this host the team removes
//! the wake-ups but not the whole loss; `scripts/two_thread_capacity.sh dem` separates the host's
//! share (two one-thread copies side by side) from the code's.

use crate::cells::Domain;
use crate::config::random_packing;
use crate::model::Model;
use crate::solver::{Dem, Material, ParticleInit, Setup};
use grainflow_runtime::{team, BenchLine};
use std::time::Instant;

/// Process CPU time (user + system, s) from `/proc/self/stat`, `None` where unavailable. Lets a
/// reader correct wall-clock rates on a shared, loaded machine.
fn process_cpu_s() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/stat").ok()?;
    // fields after the parenthesised command name; utime and stime are fields 14 and 15
    let rest = s.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ut: f64 = f.get(11)?.parse().ok()?;
    let st: f64 = f.get(12)?.parse().ok()?;
    // USER_HZ is 100 on Linux
    Some((ut + st) / 100.0)
}

const DIAM: f64 = 1e-3;
/// Amplitude of the bench's forcing (m/s²).
pub const AMP: f64 = 200.0;

fn material(mu: f64) -> Material {
    Material {
        density: 2500.0,
        kn: 1e8,
        kt: 0.5e8,
        damp: 1e8,
        mu,
    }
}

/// A dense frictionless packing of `n` spheres (periodic cube), coordination ≈ `z_target`.
pub fn dense_packing(n: usize, seed: u64, z_target: f64) -> Result<Dem<3>, String> {
    let r_big = 0.6 * DIAM;
    let vol = n as f64 * 4.0 / 3.0 * std::f64::consts::PI * r_big.powi(3) / 0.28;
    let l = vol.cbrt();
    let lo = [0.0; 3];
    let hi = [l; 3];
    let per = [true; 3];
    let mut parts = random_packing(n, r_big, r_big, lo, hi, per, seed, 0, 0.0)?;
    for (k, p) in parts.iter_mut().enumerate() {
        if k % 2 == 1 {
            p.r = 0.4 * DIAM;
        }
    }
    let mut s = Setup::new(
        Model::Hertz,
        vec![material(0.0)],
        Domain {
            lo,
            hi,
            periodic: per,
        },
    );
    s.particles = parts;
    s.global_damping = 0.0;
    s.sort_particles = true;
    let mut d = Dem::new(s)?;
    let dt = d.stable_step();
    // affine compression: strain per step, slowing down as contacts build up
    let mut z = 0.0;
    let mut it = 0;
    while z < z_target {
        let eps = if z < 1.0 { 1e-4 } else { 1e-5 };
        for _ in 0..100 {
            compress(&mut d, 1.0 - eps);
            d.global_damping = 100.0;
            d.step(dt)?;
        }
        z = 2.0 * d.contact_counts().0 as f64 / n as f64;
        it += 1;
        if it > 5000 {
            return Err(format!("compression stalled at Z = {z}"));
        }
    }
    for _ in 0..500 {
        d.step(dt)?;
    }
    d.global_damping = 0.0;
    Ok(d)
}

fn compress(d: &mut Dem<3>, s: f64) {
    let lo = d.domain.lo;
    for x in d.x.iter_mut() {
        for k in 0..3 {
            x[k] = lo[k] + (x[k] - lo[k]) * s;
        }
    }
    for k in 0..3 {
        d.domain.hi[k] = lo[k] + (d.domain.hi[k] - lo[k]) * s;
    }
}

/// Replicates a periodic packing `m × m × m` times.
pub fn replicate(d: &Dem<3>, m: usize) -> Result<Dem<3>, String> {
    let l = [d.domain.length(0), d.domain.length(1), d.domain.length(2)];
    let mut parts = Vec::with_capacity(d.len() * m * m * m);
    for a in 0..m {
        for b in 0..m {
            for c in 0..m {
                for i in 0..d.len() {
                    let mut x = d.x[i];
                    d.domain.wrap(&mut x);
                    parts.push(ParticleInit {
                        x: [
                            x[0] + a as f64 * l[0],
                            x[1] + b as f64 * l[1],
                            x[2] + c as f64 * l[2],
                        ],
                        v: d.v[i],
                        w: d.w[i],
                        r: d.r[i],
                        mat: d.mat[i],
                    });
                }
            }
        }
    }
    let lo = d.domain.lo;
    let hi = [
        lo[0] + m as f64 * l[0],
        lo[1] + m as f64 * l[1],
        lo[2] + m as f64 * l[2],
    ];
    let mut s = Setup::new(
        Model::Hertz,
        d.materials.clone(),
        Domain {
            lo,
            hi,
            periodic: [true; 3],
        },
    );
    s.particles = parts;
    s.sort_particles = true;
    Dem::new(s)
}

/// Steps between two kicks of the Kolmogorov forcing ([`force_shear`]).
pub const FORCE_EVERY: u64 = 10;

/// Kolmogorov forcing before step `k`: every [`FORCE_EVERY`] steps the impulse of that many,
/// `v_x += A sin(2π y / L) FORCE_EVERY dt`, in parallel on the solver's team ([`team::map`]). Why not
/// every step (session 16): at one kick per step it took 8.7 % of a one-thread 4k bench step
/// (`perf`), harness time that LAMMPS's `fix deform` reference does not spend; the packing only
/// creeps, so the mean forcing is what keeps it sheared.
pub fn force_shear(d: &mut Dem<3>, amp: f64, dt: f64, k: u64) {
    if k % FORCE_EVERY != 0 {
        return;
    }
    let dt = FORCE_EVERY as f64 * dt;
    let inv_ly = 1.0 / d.domain.length(1);
    let y0 = d.domain.lo[1];
    let items: Vec<_> = d.x.chunks(1024).zip(d.v.chunks_mut(1024)).collect();
    team::map(items, |_, (xs, vs)| {
        for (x, v) in xs.iter().zip(vs.iter_mut()) {
            v[0] += amp * sin_2pi((x[1] - y0) * inv_ly) * dt;
        }
    });
}

/// The odd Taylor coefficients of `sin`, `(-1)^k / (2k+1)!` for `k = 0..9`.
const SIN_TAYLOR: [f64; 10] = {
    let mut c = [1.0f64; 10];
    let mut k = 1;
    while k < 10 {
        c[k] = -c[k - 1] / ((2 * k) as f64 * (2 * k + 1) as f64);
        k += 1;
    }
    c
};

/// `sin(2π u)` to about 1e-13 absolute, inline: the libm call per particle took 5 % of a
/// one-thread bench step, time that belongs to the harness, not the solver. The argument is
/// reduced to `θ ∈ [-π/2, π/2]` by periodicity and `sin(π - θ) = sin θ`, then the Taylor series
/// to `θ¹⁹` (remainder below `(π/2)²¹/21! ≈ 3e-16`).
fn sin_2pi(u: f64) -> f64 {
    use std::f64::consts::PI;
    let u = u - u.round(); // [-1/2, 1/2]
    let mut t = 2.0 * PI * u; // [-π, π]
    if t > 0.5 * PI {
        t = PI - t;
    } else if t < -0.5 * PI {
        t = -PI - t;
    }
    let t2 = t * t;
    let mut acc = 0.0;
    for c in SIN_TAYLOR.iter().rev() {
        acc = acc * t2 + c;
    }
    acc * t
}

/// Switches the prepared packing to the timed material (`μ_p = 0.3`); returns the step.
pub fn frictional(d: &mut Dem<3>) -> f64 {
    d.materials = vec![material(0.3)];
    d.refresh_coefficients();
    d.stable_step()
}

/// Times `steps` steps; `rebuild_every` forces a neighbour-list rebuild (with particle sort)
/// at that interval, bounding the cost of faster shear flows whose skin is crossed sooner.
fn timed(
    name: &str,
    mut d: Dem<3>,
    steps: u64,
    threads: usize,
    rebuild_every: Option<u64>,
) -> Result<BenchLine, String> {
    let dt = frictional(&mut d);
    // forcing amplitude (m/s²): strong enough for a neighbour-list rebuild every few tens of
    // steps, weak enough to keep about six contacts per particle
    let amp = AMP;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| e.to_string())?;
    // warm-up: reach the sheared state
    pool.install(|| -> Result<(), String> {
        for k in 0..steps / 4 {
            force_shear(&mut d, amp, dt, k);
            d.step(dt)?;
        }
        Ok(())
    })?;
    let r0 = d.rebuilds;
    let c0 = process_cpu_s();
    let t0 = Instant::now();
    pool.install(|| -> Result<(), String> {
        for k in 0..steps {
            if rebuild_every.is_some_and(|e| k % e == 0) {
                d.rebuild()?;
            }
            force_shear(&mut d, amp, dt, k);
            // as the actor runs a window: the contact records written at its last step only
            d.step_recording(dt, k + 1 == steps)?;
        }
        Ok(())
    })?;
    let wall = t0.elapsed().as_secs_f64();
    let cpu = match (c0, process_cpu_s()) {
        (Some(a), Some(b)) => format!("{:.2}", b - a),
        _ => "n/a".into(),
    };
    let n = d.len();
    let z = 2.0 * d.contact_counts().0 as f64 / n as f64;
    let rebuilds = (d.rebuilds - r0).max(1);
    Ok(BenchLine {
        name: name.to_string(),
        n: n as u64,
        steps,
        threads,
        wall_s: wall,
        extra: vec![
            ("contacts_per_particle".into(), format!("{z:.2}")),
            (
                "pairs_per_particle".into(),
                format!("{:.2}", d.pairs.len() as f64 / n as f64),
            ),
            (
                "steps_per_rebuild".into(),
                format!("{:.1}", steps as f64 / rebuilds as f64),
            ),
            ("cpu_s".into(), cpu),
            (
                "bytes_per_particle".into(),
                format!("{:.0}", d.bytes_per_particle()),
            ),
        ],
    })
}

/// What `threads` cores give this host now, against what the step gets on them (issue 3's
/// two-thread goal, measured in one process): the case on one thread alone, then `threads`
/// one-thread copies side by side (no shared data, no synchronisation: their summed rate over
/// the lone one is the host's `capacity`, `threads` on free cores), then on `threads` threads,
/// then alone again (the lone rate is the better of the two).
/// The line's rate is the last run's; `speedup` is its rate over the lone one's and
/// `of_capacity` the speed-up over the capacity: near 1 the rest of the loss is the host's (a
/// busy neighbour on the other vCPU, shared cache and memory), well below 1 it is the code's.
/// `lockstep` is `threads` times the slowest copy's rate over the lone one's: what a step gets
/// whose threads each keep a fixed share and meet at every region's end, when the host slows
/// one core more than the other; the team's stealing can beat it only with blocks to spare.
/// Why in the bench: on the 2-vCPU kinds the same binary's two-thread speed-up swings from 1.1
/// to 2.0 within minutes, and with `dem_profile`'s per-block times (feature `block-timing`) one
/// thread's blocks ran up to 1.7× slower than the other's in a two-thread step while two
/// independent one-thread copies, pinned to the two vCPUs, showed the same lopsided slowdown
/// (session 26); a speed-up is read against the capacity of the same minute.
pub fn capacity(name: &str, d: &Dem<3>, steps: u64, threads: usize) -> Result<BenchLine, String> {
    let solo = timed(name, d.clone(), steps, 1, None)?.rate();
    let copies: Vec<Result<BenchLine, String>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|_| s.spawn(|| timed(name, d.clone(), steps, 1, None)))
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err("a bench copy panicked".into()))
            })
            .collect()
    });
    let (mut summed, mut slowest) = (0.0, f64::INFINITY);
    for c in copies {
        let r = c?.rate();
        summed += r;
        slowest = slowest.min(r);
    }
    let mut line = timed(name, d.clone(), steps, threads, None)?;
    // the lone run again: the better of the two brackets the others (a lone run that a
    // neighbour slowed would inflate every ratio)
    let solo = solo.max(timed(name, d.clone(), steps, 1, None)?.rate());
    let (cap, speedup) = (summed / solo, line.rate() / solo);
    let lockstep = threads as f64 * slowest / solo;
    line.name = format!("{name}_capacity");
    line.extra = vec![
        ("solo_rate".into(), format!("{solo:.4e}")),
        ("copies_rate".into(), format!("{summed:.4e}")),
        ("capacity".into(), format!("{cap:.2}")),
        ("lockstep".into(), format!("{lockstep:.2}")),
        ("speedup".into(), format!("{speedup:.2}")),
        ("of_capacity".into(), format!("{:.2}", speedup / cap)),
    ];
    Ok(line)
}

/// Benchmarks on `threads` threads: 4,000 and 32,000 spheres, and on more than one thread the
/// [`capacity`] lines of both. `quick` takes fewer steps.
/// A case that fails to prepare or goes unstable is skipped with an error in the trace.
pub fn bench(threads: usize, quick: bool) -> Vec<BenchLine> {
    let threads = threads.max(1);
    let steps = if quick { 400 } else { 2000 };
    let mut out = Vec::new();
    let base = match dense_packing(4000, 42, 6.0) {
        Ok(d) => d,
        Err(e) => {
            tracing::error!("dem bench: preparing the packing failed: {e}");
            return out;
        }
    };
    let big = match replicate(&base, 2) {
        Ok(d) => Some(d),
        Err(e) => {
            tracing::error!("dem bench 32k: {e}");
            None
        }
    };
    let cases = [
        ("dem_hertz_dense_4k", Some(&base), steps, None),
        ("dem_hertz_dense_4k_rebuild20", Some(&base), steps, Some(20)),
        ("dem_hertz_dense_32k", big.as_ref(), steps / 2, None),
        (
            "dem_hertz_dense_32k_rebuild20",
            big.as_ref(),
            steps / 2,
            Some(20),
        ),
    ];
    for &(name, d, k, every) in &cases {
        let Some(d) = d else { continue };
        match timed(name, d.clone(), k, threads, every) {
            Ok(l) => out.push(l),
            Err(e) => tracing::error!("dem bench {name}: {e}"),
        }
    }
    if threads > 1 {
        // the plain cases (no forced rebuilds)
        for &(name, d, k, _) in cases.iter().filter(|c| c.3.is_none()) {
            let Some(d) = d else { continue };
            match capacity(name, d, k, threads) {
                Ok(l) => out.push(l),
                Err(e) => tracing::error!("dem bench {name}_capacity: {e}"),
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    /// The capacity line's figures are the ratios they name: the lockstep bound (the slowest
    /// copy, times the threads) never above the capacity (the copies' sum), both positive and
    /// finite, the speed-up the line's rate over the lone rate.
    #[test]
    fn capacity_ratios_are_consistent() {
        let d = super::dense_packing(400, 7, 6.0).expect("a small packing");
        let l = super::capacity("t", &d, 40, 2).expect("the capacity runs");
        let get = |k: &str| -> f64 {
            l.extra
                .iter()
                .find(|(n, _)| n == k)
                .unwrap_or_else(|| panic!("{k} in {l}"))
                .1
                .parse()
                .unwrap()
        };
        let (cap, lock, solo) = (get("capacity"), get("lockstep"), get("solo_rate"));
        // the figures are printed to two decimals: 0.011 covers the rounding of two of them
        assert!(lock.is_finite() && lock > 0.0 && lock <= cap + 0.011, "{l}");
        assert!((get("copies_rate") / solo - cap).abs() <= 0.01, "{l}");
        assert!((l.rate() / solo - get("speedup")).abs() <= 0.01, "{l}");
        assert!(
            (get("speedup") / cap - get("of_capacity")).abs() <= 0.02,
            "{l}"
        );
    }

    /// The inline `sin(2π u)` of the forcing against libm.
    #[test]
    fn sin_2pi_matches_libm() {
        let mut worst = 0.0f64;
        for k in -2000..=2000 {
            let u = k as f64 * 1.37e-3;
            let e = (super::sin_2pi(u) - (2.0 * std::f64::consts::PI * u).sin()).abs();
            worst = worst.max(e);
        }
        assert!(worst < 1e-13, "largest error {worst:e}");
    }

    /// Cost of one neighbour-list rebuild (with particle sort) in units of one step, on the
    /// sheared 4k packing, one thread (a ratio, so it holds on a loaded machine).
    #[test]
    #[ignore = "benchmark: run with --ignored --nocapture"]
    fn rebuild_cost_in_steps() {
        let mut d = super::dense_packing(4000, 42, 6.0).unwrap();
        d.materials = vec![super::material(0.3)];
        d.refresh_coefficients();
        let dt = d.stable_step();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        pool.install(|| {
            for k in 0..200 {
                super::force_shear(&mut d, super::AMP, dt, k);
                d.step(dt).unwrap();
            }
            let k = 200;
            let t0 = std::time::Instant::now();
            for _ in 0..k {
                d.step(dt).unwrap();
            }
            let step = t0.elapsed().as_secs_f64() / k as f64;
            let t0 = std::time::Instant::now();
            for _ in 0..k {
                d.rebuild().unwrap();
            }
            let rebuild = t0.elapsed().as_secs_f64() / k as f64;
            let t0 = std::time::Instant::now();
            for s in 0..k {
                super::force_shear(&mut d, 0.0, dt, s);
            }
            println!(
                "  the bench's forcing: {:.3} steps",
                t0.elapsed().as_secs_f64() / k as f64 / step
            );
            // its parts: the cell order and the pair search, as `Dem::rebuild` calls them
            let rmax = d.r.iter().cloned().fold(0.0, f64::max);
            let range = 2.0 * rmax + d.skin;
            let t0 = std::time::Instant::now();
            for _ in 0..k {
                std::hint::black_box(crate::cells::cell_order(&d.domain, &d.x, range).unwrap());
            }
            let order = t0.elapsed().as_secs_f64() / k as f64;
            let search = |stencil: usize| {
                let t0 = std::time::Instant::now();
                for _ in 0..k {
                    let r = &d.r;
                    let skin = d.skin;
                    std::hint::black_box(
                        crate::cells::half_list_with_stencil(&d.domain, &d.x, range, stencil, |i, j, dd| {
                            let c = r[i] + r[j] + skin;
                            crate::geom::dot(dd, dd) < c * c
                        })
                        .unwrap(),
                    );
                }
                t0.elapsed().as_secs_f64() / k as f64
            };
            let (s2, s1) = (search(2), search(1));
            println!(
                "  pair search: stencil 2 (125 half cells) {:.2} steps, stencil 1 (27 cells) {:.2} steps: {:.2}x",
                s2 / step,
                s1 / step,
                s2 / s1
            );
            let search = if crate::cells::STENCIL == 1 { s1 } else { s2 };
            println!("  of which cell order {:.2} steps, pair search {:.2} steps", order / step, search / step);
            println!(
                "step {:.3e} s, rebuild {:.3e} s = {:.2} steps (n {}, pairs {})",
                step,
                rebuild,
                rebuild / step,
                d.len(),
                d.pairs.len()
            );
        });
        // the step (with the forcing, as the bench times it) on two threads
        let per_step = |threads: usize, d: &mut crate::solver::Dem<3>| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let t0 = std::time::Instant::now();
                for k in 0..200 {
                    super::force_shear(d, super::AMP, dt, k);
                    d.step(dt).unwrap();
                }
                t0.elapsed().as_secs_f64() / 200.0
            })
        };
        let (t1, t2) = (per_step(1, &mut d), per_step(2, &mut d));
        println!(
            "step with forcing: 1 thread {t1:.3e} s, 2 threads {t2:.3e} s: speed-up {:.2}",
            t1 / t2
        );
    }

    #[test]
    #[ignore = "benchmark: run with --ignored --nocapture (DEM_BENCH_FULL=1 for the full sizes)"]
    fn bench_lines() {
        let quick = std::env::var("DEM_BENCH_FULL").is_err();
        for t in [1, 2] {
            for l in super::bench(t, quick) {
                println!("{l}");
            }
        }
    }
}
