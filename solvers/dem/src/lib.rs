//! # grainflow-dem
//!
//! Discrete element method actor: 2D disks (per unit thickness, thesis ch. 3.2.2) and 3D spheres,
//! generic over the dimension, with the contact laws of ch. 2.4 (linear) and ch. 4.3.1 (Hertz).
//!
//! - [`solver`]: state (struct of arrays), velocity Verlet, walls, stress by eq. (4.7);
//! - [`model`]: contact laws, one module each, chosen by name;
//! - [`cells`]: generic cell lists with a Verlet skin (no DEM specifics);
//! - [`config`]: YAML params with located errors, the random packing generator;
//! - [`packing`]: compression of a packing to a target stress (`particles.random.compress_to`);
//! - [`shear`]: the simple-shear cell of ch. 4.3.1 and the friction-law diagnostics (eqs. 4.6-4.11);
//! - [`shear_results`]: validation 6 on the full-size cell, point by point into a results file;
//! - [`shear_actor`]: the `dem_shear` actor (the shear cell in a scene);
//! - [`actor`]: the runtime [`grainflow_runtime::Actor`] and [`register`];
//! - [`timing`]: per-region and per-block wall times of the step (feature `block-timing`);
//! - [`validation`]: the check lines of `grainflow validate dem`; [`bench`]: `grainflow bench dem`.

// Index loops over small fixed dimensions read closer to the equations than iterator chains.
#![allow(clippy::needless_range_loop)]

pub mod actor;
pub mod bench;
pub mod cells;
pub mod config;
pub mod geom;
pub mod model;
pub mod packing;
pub mod shear;
pub mod shear_actor;
pub mod shear_results;
pub mod solver;
pub mod timing;
pub mod validation;

pub use actor::{register, DemActor};
pub use bench::bench;
pub use solver::{Dem, Material, Setup, Wall, WallMotion};
pub use validation::validation;
