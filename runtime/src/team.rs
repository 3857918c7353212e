//! A spinning thread team for the short parallel regions of a solver's step.
//!
//! Why (issue 3, session 25): a DEM step at 4,000 spheres is three parallel regions of about
//! 60 µs each on two threads. Rayon's idle workers spin briefly and then sleep; measured on the
//! 2-vCPU Zen 5 kind (`cargo run --release -p grainflow-runtime --example fork_join`, two
//! threads, three regions in a row), a region whose two halves differ by more than about 20 µs
//! cost 20–30 µs more than its longer half, the wake-up of the sleeping thread, where a team
//! whose workers spin between regions cost 0–3 µs. MPI codes such as LAMMPS busy-poll in the same place, and
//! OpenMP runtimes spin for a while (`GOMP_SPINCOUNT`, `KMP_BLOCKTIME`) before they block.
//!
//! A [`Team`] of `t` threads is the calling thread and `t − 1` workers that live as long as the
//! process. [`Team::run`] publishes a closure; every worker that arrives while the call is still
//! open runs it too, and the caller returns once it has run it and every worker that joined has
//! finished. A worker that arrives late (preempted, asleep) is not waited for: the work is
//! claimed item by item ([`map_init`]), so whoever is there does it, though each thread starts
//! with its own share so that a block's data stays in one core's cache from pass to pass. Between calls a worker spins
//! for [`spin_window`] (the `GRAINFLOW_SPIN_US` environment variable, 500 µs by default), then
//! sleeps on a condition variable until the next call.
//!
//! Results never depend on which thread ran which item: [`map_init`] returns the results in
//! item order, and callers that sum do it over items fixed by the data (blocks), not by threads.
//! A call made while the team is busy (another solver on another thread, or a nested call from
//! inside an item) runs on the calling thread alone, with the same results.

use std::cell::UnsafeCell;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Condvar, Mutex, OnceLock, TryLockError};
use std::time::{Duration, Instant};

/// `state`: bits 0–31 count the workers inside the current call, bit 32 says the call is
/// closed (no one may join), the bits above are the call's generation.
const INSIDE: u64 = (1 << 32) - 1;
const CLOSED: u64 = 1 << 32;
const GEN: u64 = 1 << 33;

/// The generation bits of a `state` word.
fn generation(s: u64) -> u64 {
    s & !(INSIDE | CLOSED)
}

type Job = *const (dyn Fn(usize) + Sync + 'static);

struct Shared {
    state: AtomicU64,
    /// The current call's closure, written before its generation is published.
    job: UnsafeCell<Option<Job>>,
    panicked: AtomicBool,
    sleepers: AtomicUsize,
    lock: Mutex<()>,
    wake: Condvar,
    spin: Duration,
}

// SAFETY: `job` is written only by the caller holding `Team::busy`, before the Release store
// that opens a generation, and read only by workers after the Acquire CAS that joins it; the
// caller does not return (so the closure stays alive) until every worker that joined has left.
unsafe impl Sync for Shared {}

/// A team of threads (see the module documentation).
pub struct Team {
    threads: usize,
    shared: &'static Shared,
    busy: Mutex<()>,
}

/// How long an idle worker spins before it sleeps: `GRAINFLOW_SPIN_US` microseconds, 500 by
/// default (0: sleep at once, as a plain thread pool does).
pub fn spin_window() -> Duration {
    static W: OnceLock<Duration> = OnceLock::new();
    *W.get_or_init(|| {
        let us = std::env::var("GRAINFLOW_SPIN_US")
            .ok()
            .and_then(|s| s.trim().parse::<u64>().ok())
            .unwrap_or(500);
        Duration::from_micros(us)
    })
}

impl Team {
    /// A team of `threads` threads, the caller being one of them; its workers live as long as
    /// the process.
    fn new(threads: usize) -> Team {
        let shared: &'static Shared = Box::leak(Box::new(Shared {
            state: AtomicU64::new(CLOSED),
            job: UnsafeCell::new(None),
            panicked: AtomicBool::new(false),
            sleepers: AtomicUsize::new(0),
            lock: Mutex::new(()),
            wake: Condvar::new(),
            spin: spin_window(),
        }));
        for k in 1..threads {
            std::thread::Builder::new()
                .name(format!("grainflow-team-{k}"))
                .spawn(move || worker(shared, k))
                .expect("spawning a team thread");
        }
        Team {
            threads,
            shared,
            busy: Mutex::new(()),
        }
    }

    /// The team with as many threads as the current rayon pool (created on first use and kept),
    /// so that `ThreadPool::install` and `RAYON_NUM_THREADS` set both.
    pub fn current() -> &'static Team {
        static TEAMS: Mutex<Vec<&'static Team>> = Mutex::new(Vec::new());
        // the last team this thread used, so that a step's calls skip the global lock
        thread_local!(static LAST: std::cell::Cell<Option<&'static Team>> = const { std::cell::Cell::new(None) });
        let t = rayon::current_num_threads().max(1);
        if let Some(team) = LAST.get().filter(|team| team.threads == t) {
            return team;
        }
        let mut teams = TEAMS.lock().unwrap_or_else(|e| e.into_inner());
        let team = match teams.iter().find(|team| team.threads == t) {
            Some(team) => *team,
            None => {
                let team: &'static Team = Box::leak(Box::new(Team::new(t)));
                teams.push(team);
                team
            }
        };
        LAST.set(Some(team));
        team
    }

    /// Number of threads, the caller included.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Runs `job` on the calling thread and on every worker that joins before the caller has
    /// finished its own run; returns when all who joined are done. On one thread, or while the
    /// team is busy with another call, only the caller runs it. A panic in a worker's run is
    /// re-raised here.
    pub fn run(&self, job: &(dyn Fn(usize) + Sync)) {
        if self.threads == 1 {
            return job(0);
        }
        let guard = match self.busy.try_lock() {
            Ok(g) => g,
            // a panic on the caller's thread left it poisoned; the team itself is sound
            Err(TryLockError::Poisoned(e)) => e.into_inner(),
            Err(TryLockError::WouldBlock) => return job(0),
        };
        let sh = self.shared;
        sh.panicked.store(false, Ordering::Relaxed);
        // SAFETY: the lifetime is erased only for as long as this call, which waits (in `Close`,
        // also when `job` panics on this thread) until no worker is inside.
        let ptr: Job = unsafe { std::mem::transmute::<&(dyn Fn(usize) + Sync), Job>(job) };
        unsafe { *sh.job.get() = Some(ptr) };
        let gen = generation(sh.state.load(Ordering::Relaxed)) + GEN;
        sh.state.store(gen, Ordering::SeqCst);
        if sh.sleepers.load(Ordering::SeqCst) > 0 {
            let _l = sh.lock.lock().unwrap_or_else(|e| e.into_inner());
            sh.wake.notify_all();
        }
        struct Close(&'static Shared);
        impl Drop for Close {
            fn drop(&mut self) {
                self.0.state.fetch_or(CLOSED, Ordering::AcqRel);
                while self.0.state.load(Ordering::Acquire) & INSIDE != 0 {
                    std::hint::spin_loop();
                }
                unsafe { *self.0.job.get() = None };
            }
        }
        let close = Close(sh);
        job(0);
        drop(close);
        drop(guard);
        if sh.panicked.swap(false, Ordering::AcqRel) {
            panic!("a grainflow team thread panicked while running a parallel region");
        }
    }
}

fn worker(sh: &'static Shared, id: usize) {
    let mut seen = generation(sh.state.load(Ordering::Acquire));
    loop {
        // wait for a new generation: spin, then sleep
        let start = Instant::now();
        let mut spins = 0u32;
        let s = loop {
            let s = sh.state.load(Ordering::Acquire);
            if generation(s) != seen {
                break s;
            }
            spins = spins.wrapping_add(1);
            if spins % 256 == 0 && start.elapsed() >= sh.spin {
                sh.sleepers.fetch_add(1, Ordering::SeqCst);
                let mut l = sh.lock.lock().unwrap_or_else(|e| e.into_inner());
                while generation(sh.state.load(Ordering::SeqCst)) == seen {
                    l = sh.wake.wait(l).unwrap_or_else(|e| e.into_inner());
                }
                drop(l);
                sh.sleepers.fetch_sub(1, Ordering::SeqCst);
            }
            std::hint::spin_loop();
        };
        seen = generation(s);
        if s & CLOSED != 0 {
            continue;
        }
        // join the open call, unless it closed or moved on meanwhile
        if sh
            .state
            .compare_exchange(s, s + 1, Ordering::AcqRel, Ordering::Acquire)
            .is_err()
        {
            continue;
        }
        // SAFETY: joined while open, so the caller waits for this worker before the closure dies
        if let Some(job) = unsafe { *sh.job.get() } {
            let f = unsafe { &*job };
            if catch_unwind(AssertUnwindSafe(|| f(id))).is_err() {
                sh.panicked.store(true, Ordering::Release);
            }
        }
        sh.state.fetch_sub(1, Ordering::AcqRel);
    }
}

/// The order in which thread `p` of `t` tries the items `0..n`: its own share
/// `[p n / t, (p + 1) n / t)` ascending, then the other threads' shares, each from its end, so that
/// a thread that arrives late loses its last items first.
///
/// Why own shares (session 25): with items claimed first come, first served, which thread ran a
/// block changed from pass to pass and step to step, so the block's particles and pairs could
/// move between the two cores' caches. Measured at 4k on the Zen 5 kind: two-thread speed-up
/// median 1.45 over seven rounds first come, 1.63 over six with own shares; the host's noise is
/// larger than that difference.
fn claim_order(p: usize, t: usize, n: usize) -> impl Iterator<Item = usize> {
    let share = move |q: usize| (q * n / t)..((q + 1) * n / t);
    share(p).chain((1..t).flat_map(move |d| share((p + d) % t).rev()))
}

/// `f(state, k, item)` for every item, on the [`Team::current`] team: each thread runs its own
/// share of the items and then takes what is left of the others' ([`claim_order`]); `init` makes
/// one state per thread that takes part.
/// Returns the results in item order, so they do not depend on the thread count.
pub fn map_init<I, R, S>(
    items: Vec<I>,
    init: impl Fn() -> S + Sync,
    f: impl Fn(&mut S, usize, I) -> R + Sync,
) -> Vec<R>
where
    I: Send,
    R: Send,
{
    let n = items.len();
    let team = Team::current();
    if n <= 1 || team.threads() == 1 {
        let mut s = init();
        return items
            .into_iter()
            .enumerate()
            .map(|(k, it)| f(&mut s, k, it))
            .collect();
    }
    let ins: Vec<Mutex<Option<I>>> = items.into_iter().map(|i| Mutex::new(Some(i))).collect();
    let outs: Vec<Mutex<Option<R>>> = (0..n).map(|_| Mutex::new(None)).collect();
    let claimed: Vec<AtomicBool> = (0..n).map(|_| AtomicBool::new(false)).collect();
    let t = team.threads();
    team.run(&|p| {
        let mut s = None;
        for k in claim_order(p, t, n) {
            if claimed[k].swap(true, Ordering::AcqRel) {
                continue;
            }
            let it = ins[k]
                .lock()
                .unwrap()
                .take()
                .expect("an item is claimed once");
            let st = s.get_or_insert_with(&init);
            let r = f(st, k, it);
            *outs[k].lock().unwrap() = Some(r);
        }
    });
    outs.into_iter()
        .map(|o| o.into_inner().unwrap().expect("every item ran"))
        .collect()
}

/// [`map_init`] without a per-thread state.
pub fn map<I, R>(items: Vec<I>, f: impl Fn(usize, I) -> R + Sync) -> Vec<R>
where
    I: Send,
    R: Send,
{
    map_init(items, || (), |_, k, it| f(k, it))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pool(t: usize) -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .unwrap()
    }

    /// Every item runs once, results come back in item order, and mutable borrows handed in as
    /// items are written through, on one and on two threads.
    #[test]
    fn map_runs_every_item_once_in_order() {
        for t in [1, 2, 3] {
            let mut data = vec![0u64; 10_000];
            let chunks: Vec<&mut [u64]> = data.chunks_mut(97).collect();
            let m = chunks.len();
            let sums = pool(t).install(|| {
                map(chunks, |k, c| {
                    for (i, x) in c.iter_mut().enumerate() {
                        *x = (k * 97 + i) as u64;
                    }
                    c.iter().sum::<u64>()
                })
            });
            assert_eq!(sums.len(), m);
            assert!(data.iter().enumerate().all(|(i, &x)| x == i as u64));
            let expect: Vec<u64> = data.chunks(97).map(|c| c.iter().sum()).collect();
            assert_eq!(sums, expect, "threads {t}");
        }
    }

    /// Many short calls in a row (the DEM's pattern), with sleeps between some so that the
    /// workers go through their spin window and the condition variable.
    #[test]
    fn many_calls_with_idle_gaps() {
        pool(2).install(|| {
            for r in 0..2_000usize {
                let v: Vec<usize> = (0..8).collect();
                let out = map(v, |k, x| k + x + r);
                assert_eq!(out, (0..8).map(|k| 2 * k + r).collect::<Vec<_>>());
                if r % 500 == 0 {
                    std::thread::sleep(Duration::from_millis(2));
                }
            }
        });
    }

    /// A nested call, and calls from two threads at once, fall back to the calling thread.
    #[test]
    fn nested_and_concurrent_calls() {
        let p = pool(2);
        std::thread::scope(|s| {
            for _ in 0..2 {
                s.spawn(|| {
                    p.install(|| {
                        for _ in 0..200 {
                            let out = map((0..4).collect::<Vec<u32>>(), |_, x| {
                                map((0..3).collect::<Vec<u32>>(), |_, y| x * y)
                                    .iter()
                                    .sum::<u32>()
                            });
                            assert_eq!(out, vec![0, 3, 6, 9]);
                        }
                    })
                });
            }
        });
    }

    /// A panic in an item reaches the caller, and the team works afterwards.
    #[test]
    fn a_panic_reaches_the_caller() {
        let p = pool(2);
        let r = std::panic::catch_unwind(AssertUnwindSafe(|| {
            p.install(|| {
                map((0..64).collect::<Vec<u32>>(), |_, x| {
                    if x == 40 {
                        panic!("item 40");
                    }
                    std::thread::sleep(Duration::from_micros(50));
                    x
                })
            })
        }));
        assert!(r.is_err());
        let out = p.install(|| map((0..4).collect::<Vec<u32>>(), |_, x| x + 1));
        assert_eq!(out, vec![1, 2, 3, 4]);
    }
}
