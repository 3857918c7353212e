//! # grainflow-gem
//!
//! The granular element method (GEM): inference of inter-particle contact forces from measured
//! fabric (contact points, normals, tangents), average particle stresses and centre-of-mass
//! kinematics, after Hurley (2016), ch. 2 (static GEM, eqs. 2.1–2.17) and ch. 3 (dynamic GEM,
//! eqs. 3.1–3.19).
//!
//! Pipeline (one instant):
//! 1. [`Measurement::validate`] — typed input, checked (missing particles, non-unit normals,
//!    NaNs, …) into [`InputError`]s, never a panic;
//! 2. [`Operators::assemble`] — sparse `K_s`, `K_m`, `B` built column by column in CSC form
//!    (eqs. 2.5, 2.8, 2.12, 3.7–3.9, 3.14–3.17, 3.19);
//! 3. [`Session`] / [`infer`] — the inverse problem of [`Formulation`] (eqs. 2.13, 2.14, 3.18,
//!    3.19) as a clarabel conic program, with the outcome as a [`Status`]. For the squared forms
//!    the equality-constrained KKT system is tried first ([`direct`]: one sparse LDLᵀ, then a few
//!    KKT-verified active-set rounds); clarabel's interior-point method runs when that does not
//!    certify the optimum ([`Method`] says which path answered);
//! 4. [`select_lambda_boundary`] (eq. 2.17) and [`pareto_front`] (eq. 3.18) for `λ`;
//! 5. [`analysis`] — macro stress (eq. 2.1), force statistics (ch. 6.2.1) and the forces
//!    around a tracked particle (Figs. 3.9, 3.10).
//!
//! Around it: [`actor`] (the `gem` actor and its registry entry), [`h5`] and [`csv`] (the
//! documented file schema, HDF5 and CSV, with located errors; the actor reads either with its
//! `file` parameter, the `measure` coupler writes DEM frames to it with `export`),
//! [`scenes`] (known-answer packings), [`noise`] (the eq. 2.16 noise model), [`validation`](mod@validation)
//! (`grainflow validate gem` check lines) and [`bench`](mod@bench) (`grainflow bench gem` lines).

// Index loops over small fixed-size components (x_i u_j, rows of a 3x3 tensor) read closer to the
// equations than iterator chains.
#![allow(clippy::needless_range_loop)]

pub mod actor;

/// The measurement data model, file schema and force analyses (crate `grainflow-measurement`,
/// shared with the `measure` coupler), under the paths this crate has always used.
pub use grainflow_measurement::{analysis, csv, h5, input};
pub mod assembly;
pub mod bench;
pub mod direct;
pub mod formulation;
pub(crate) mod krylov;
pub mod noise;
pub(crate) mod normal;
pub(crate) mod ordering;
pub mod scenes;
pub mod sweep;
pub mod validation;

pub use actor::{entry as actor_entry, GemActor, GemParams};
pub use assembly::{spmv, BranchOrigin, Friction, Operators};
pub use bench::{bench, bench_3d};
pub use formulation::{
    infer, relative_error, Formulation, GemError, IllPosedReason, Inference, Method, NormForm,
    Options, Session, SolverSettings, Status,
};
pub use grainflow_measurement::measurement_from_fields;
pub use input::{
    BoundaryForce, ContactMeasurement, Dim, InputError, Item, Measurement, ParticleMeasurement,
    Validated, LOCAL_WALL_BASE,
};
pub use sweep::{
    boundary_mismatch, knee_index, log_space, pareto_front, select_lambda_boundary, LambdaPoint,
    LambdaSelection, ParetoFront, ParetoPoint,
};
pub use validation::validation;
