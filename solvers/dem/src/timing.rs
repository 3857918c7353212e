//! Wall time of the DEM step's regions and of each block in them, for issue 3's two-thread
//! analysis: with the cargo feature `block-timing` the step stamps its regions (drift, list
//! rebuild, pair pass, particle pass, the whole step) and the team items inside them, and
//! [`report`] prints the mean per step and per block. Without the feature every call is empty
//! and the step's code is what it is without it.
//!
//! `cargo run --release -p grainflow-dem --features block-timing --example dem_profile`
//! (`N`, `THREADS`, `STEPS` as the example documents) prints the table after its rate line.
//! Why per block: a speed-up short of two can come from blocks of unequal cost (one thread
//! waits) or from every block running slower when both threads run (shared caches, memory, a
//! busy host); only the per-block times tell the two apart.

/// A step region.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Region {
    /// Opening half kick and drift.
    Drift = 0,
    /// Cell lists and pair list, when the skin is used up.
    Rebuild = 1,
    /// Contacts, their records and the pair sums ([`crate::Dem`]'s pair pass).
    Pair = 2,
    /// Spills, walls, damping and the closing half kick.
    Particle = 3,
    /// The whole step.
    Step = 4,
}

/// The regions in report order.
pub const REGIONS: [Region; 5] = [
    Region::Drift,
    Region::Rebuild,
    Region::Pair,
    Region::Particle,
    Region::Step,
];

/// Blocks tracked per region (later ones are folded into the last).
pub const MAX_BLOCKS: usize = 32;

/// A start time (empty without the feature).
#[derive(Clone, Copy)]
pub struct Stamp(#[cfg(feature = "block-timing")] std::time::Instant);

/// Now.
#[inline(always)]
pub fn start() -> Stamp {
    Stamp(
        #[cfg(feature = "block-timing")]
        std::time::Instant::now(),
    )
}

#[cfg(feature = "block-timing")]
mod store {
    use super::{MAX_BLOCKS, REGIONS};
    use std::sync::atomic::AtomicU64;

    /// Per region: nanoseconds and calls of the region, then of each block.
    pub static NS: [[AtomicU64; MAX_BLOCKS + 1]; REGIONS.len()] =
        [const { [const { AtomicU64::new(0) }; MAX_BLOCKS + 1] }; REGIONS.len()];
    pub static CALLS: [[AtomicU64; MAX_BLOCKS + 1]; REGIONS.len()] =
        [const { [const { AtomicU64::new(0) }; MAX_BLOCKS + 1] }; REGIONS.len()];
}

#[cfg(feature = "block-timing")]
fn add(r: Region, slot: usize, s: Stamp) {
    use std::sync::atomic::Ordering::Relaxed;
    let ns = s.0.elapsed().as_nanos() as u64;
    store::NS[r as usize][slot].fetch_add(ns, Relaxed);
    store::CALLS[r as usize][slot].fetch_add(1, Relaxed);
}

/// Adds the time since `s` to region `r`.
#[inline(always)]
pub fn region(r: Region, s: Stamp) {
    #[cfg(feature = "block-timing")]
    add(r, 0, s);
    #[cfg(not(feature = "block-timing"))]
    let _ = (r, s);
}

/// Adds the time since `s` to block `b` of region `r`.
#[inline(always)]
pub fn block(r: Region, b: usize, s: Stamp) {
    #[cfg(feature = "block-timing")]
    add(r, 1 + b.min(MAX_BLOCKS - 1), s);
    #[cfg(not(feature = "block-timing"))]
    let _ = (r, b, s);
}

/// Clears every total.
pub fn reset() {
    #[cfg(feature = "block-timing")]
    for r in 0..REGIONS.len() {
        for k in 0..=MAX_BLOCKS {
            store::NS[r][k].store(0, std::sync::atomic::Ordering::Relaxed);
            store::CALLS[r][k].store(0, std::sync::atomic::Ordering::Relaxed);
        }
    }
}

/// Mean wall time per call of each region and of each of its blocks (µs), one line per region;
/// empty without the feature.
pub fn report() -> String {
    #[cfg(feature = "block-timing")]
    {
        use std::fmt::Write;
        use std::sync::atomic::Ordering::Relaxed;
        let mut out = String::new();
        let mean = |r: usize, k: usize| {
            let c = store::CALLS[r][k].load(Relaxed);
            (c > 0).then(|| store::NS[r][k].load(Relaxed) as f64 / c as f64 / 1e3)
        };
        for (ri, r) in REGIONS.iter().enumerate() {
            let Some(m) = mean(ri, 0) else { continue };
            let _ = write!(out, "{r:?}: {m:.1} us per call");
            let blocks: Vec<String> = (1..=MAX_BLOCKS)
                .filter_map(|k| mean(ri, k).map(|b| format!("{}: {b:.1}", k - 1)))
                .collect();
            if !blocks.is_empty() {
                let _ = write!(out, "; blocks {}", blocks.join(", "));
            }
            out.push('\n');
        }
        out
    }
    #[cfg(not(feature = "block-timing"))]
    String::new()
}

#[cfg(all(test, feature = "block-timing"))]
mod tests {
    use super::*;

    #[test]
    fn report_holds_the_stamped_times() {
        reset();
        let s = start();
        std::thread::sleep(std::time::Duration::from_millis(2));
        block(Region::Pair, 1, s);
        region(Region::Pair, s);
        let r = report();
        let line = r
            .lines()
            .find(|l| l.starts_with("Pair"))
            .expect("a Pair line");
        let us: f64 = line.split_whitespace().nth(1).unwrap().parse().unwrap();
        assert!(us >= 2000.0, "{line}");
        assert!(line.contains("blocks"), "{line}");
    }
}
