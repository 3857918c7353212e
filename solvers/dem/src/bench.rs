//! `grainflow bench dem`.

use grainflow_runtime::BenchLine;

/// Benchmarks (not yet implemented: returns no lines).
pub fn bench(_threads: usize, _quick: bool) -> Vec<BenchLine> {
    Vec::new()
}
