//! # grainflow-runtime
//!
//! The house every grainflow solver lives in: typed field messages ([`field`]), the actor and
//! coupler traits ([`actor`]), the registry of kinds ([`registry`]), scenes read from YAML with
//! located errors ([`config`]), the scheduler that negotiates coupling windows, sub-cycles actors on
//! their own threads and rolls back unstable windows ([`scheduler`]), HDF5 + XDMF output and
//! checkpoints ([`output`]), tracing ([`trace`]) and check/bench report lines ([`report`]).

pub mod actor;
pub mod config;
pub mod field;
pub mod output;
pub mod par;
pub mod registry;
pub mod report;
pub mod rng;
pub mod scheduler;
pub mod team;
pub mod time;
pub mod trace;

pub use actor::{Actor, ActorError, AdvanceReport, Coupler, Inputs, PortSpec, Ports, Window};
pub use config::node::{ConfigError, Node};
pub use field::{Body, ContactSet, Field, FieldData, FieldKind, ParticleSet, SharedField};
pub use registry::{ActorEntry, BuildCtx, CouplerEntry, ParamDoc, Registry, Seg};
pub use report::{BenchLine, CheckLine, ErrorKind};
pub use time::{adaptive_substep, SubSteps, Time};
