//! # grainflow-measurement
//!
//! What an experiment (or a DEM run standing in for one) measures of a granular assembly at one
//! instant, in the form the granular element method consumes (Hurley 2015 ch. 2-3): contact
//! geometry, per-particle volume, average stress (eq. 2.7), mass, centre-of-mass acceleration,
//! boundary forces. It lives in its own crate because two rooms need it: the `gem` solver reads
//! it, and the `measure` coupler writes it from DEM records — a coupler knows field types and
//! this data model, never a solver's internals.
//!
//! - [`input`]: the data model ([`Measurement`]), its validation into located [`InputError`]s,
//!   and [`measurement_from_fields`] (runtime fields → measurement);
//! - [`h5`] and [`csv`]: the documented file schema, with errors naming file, dataset and row;
//! - [`analysis`]: macro stress (eq. 2.1), force statistics (ch. 6.2.1) and the forces around a
//!   tracked particle (Figs. 3.9, 3.10).

// Index loops over small fixed-size components read closer to the equations.
#![allow(clippy::needless_range_loop)]

pub mod analysis;
pub mod csv;
pub mod h5;
pub mod input;

pub use input::{
    measurement_from_fields, BoundaryForce, ContactMeasurement, Dim, InputError, Item, Measurement,
    ParticleMeasurement, Validated, LOCAL_WALL_BASE,
};
