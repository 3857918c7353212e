//! # grainflow-numerics
//!
//! Numerics that more than one crate needs, kept once (DESIGN: "shared numerics live where two
//! crates need them, once"): [`neighbors`] (cell lists and Verlet lists over an axis-aligned box
//! with periodic axes) and [`kernel`] (the cubic spline of eq. 5.14). The SPH actors (granular and
//! gas) and the gas–granular drag coupler use both. Nothing here knows a solver or a field type.

// Index loops over the three components of small vectors read like the equations.
#![allow(clippy::needless_range_loop)]

pub mod kernel;
pub mod neighbors;
