//! Couplers between grainflow actors. Each coupler is its own module and knows field types,
//! never a solver's internals.

pub mod crater;
pub mod drag;
pub mod drag_law;
pub mod measure;
pub mod spring;

use grainflow_runtime::Registry;

/// Registers every coupler of this crate.
pub fn register(reg: &mut Registry) {
    spring::register(reg);
    measure::register(reg);
    drag::register(reg);
    crater::register(reg);
}
