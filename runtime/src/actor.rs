//! The actor and coupler traits: what a solver must provide to run on the scheduler.

use crate::field::{FieldKind, SharedField};
use crate::time::Time;

/// One named, typed port of an actor or coupler.
#[derive(Clone, Debug, PartialEq)]
pub struct PortSpec {
    pub name: String,
    pub kind: FieldKind,
    /// SI unit of the field (`"m"`, `"N"`, `"1"`).
    pub unit: String,
    /// For consumed ports: whether the scene must bind it. Unbound optional inputs read as absent.
    pub required: bool,
    /// One line for `grainflow list`.
    pub doc: String,
}

impl PortSpec {
    pub fn new(name: &str, kind: FieldKind, unit: &str, doc: &str) -> PortSpec {
        PortSpec {
            name: name.into(),
            kind,
            unit: unit.into(),
            required: true,
            doc: doc.into(),
        }
    }

    pub fn optional(mut self) -> PortSpec {
        self.required = false;
        self
    }
}

/// The ports an actor or coupler declares.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Ports {
    pub produces: Vec<PortSpec>,
    pub consumes: Vec<PortSpec>,
}

impl Ports {
    pub fn produced(&self, name: &str) -> Option<&PortSpec> {
        self.produces.iter().find(|p| p.name == name)
    }
    pub fn consumed(&self, name: &str) -> Option<&PortSpec> {
        self.consumes.iter().find(|p| p.name == name)
    }
}

/// Why an actor could not advance.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ActorError {
    /// The step was unstable (NaN, CFL or overlap limit broken): the scheduler rolls back and
    /// retries the window with a smaller size.
    #[error("unstable: {0}")]
    Unstable(String),
    /// Anything else: the run stops with this message.
    #[error("{0}")]
    Fatal(String),
}

/// What an actor reports after advancing over a window.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AdvanceReport {
    /// Sub-steps taken inside the window.
    pub substeps: u64,
}

/// The window an actor is asked to cross, and its inputs (fields bound to its consumed ports,
/// as published at the window's start).
pub struct Window<'a> {
    pub start: Time,
    pub end: Time,
    pub inputs: &'a Inputs,
}

/// The fields bound to an actor's consumed ports, as of the start of the current window.
#[derive(Default, Clone)]
pub struct Inputs {
    fields: Vec<(String, SharedField)>,
}

impl Inputs {
    pub fn set(&mut self, port: &str, f: SharedField) {
        match self.fields.iter_mut().find(|(p, _)| p == port) {
            Some(slot) => slot.1 = f,
            None => self.fields.push((port.to_string(), f)),
        }
    }
    pub fn get(&self, port: &str) -> Option<&SharedField> {
        self.fields.iter().find(|(p, _)| p == port).map(|(_, f)| f)
    }
    /// Every bound input, in binding order.
    pub fn entries(&self) -> impl Iterator<Item = (&str, &SharedField)> {
        self.fields.iter().map(|(p, f)| (p.as_str(), f))
    }
    /// Value of a scalar input, `None` if the port is unbound or not yet published.
    pub fn scalar(&self, port: &str) -> Option<f64> {
        self.get(port).and_then(|f| f.as_scalar())
    }
}

/// A solver that owns its state and advances it in time. Object safe: the scheduler holds
/// `Box<dyn Actor>` and drives each on its own thread.
///
/// Contract:
/// - `stable_step` is the largest step the actor can take now (s); `f64::INFINITY` for none.
/// - `advance` crosses `[window.start, window.end]` with its own sub-steps (see
///   [`crate::time::SubSteps`]), reading inputs from `window.inputs`; it must be deterministic given
///   its state and inputs. It returns `Unstable` when it detects an unstable step; the scheduler then
///   restores the window-start snapshot and retries.
/// - `publish` computes only the produced port it is asked for (the scheduler asks only for
///   ports that a consumer, the output or a check needs).
/// - `snapshot` / `restore` cover the whole state needed to continue bit for bit.
pub trait Actor: Send {
    fn ports(&self) -> Ports;
    fn stable_step(&self) -> f64;
    fn advance(&mut self, window: &Window<'_>) -> Result<AdvanceReport, ActorError>;
    fn publish(&mut self, port: &str, now: Time) -> Result<crate::field::Field, ActorError>;
    fn snapshot(&self) -> Result<Vec<u8>, ActorError>;
    fn restore(&mut self, snapshot: &[u8]) -> Result<(), ActorError>;
}

/// A coupler: runs between windows, reads published fields and produces fields that actors consume.
pub trait Coupler: Send {
    fn ports(&self) -> Ports;
    /// An upper bound on the coupling window the coupler tolerates (s); `f64::INFINITY` for none.
    fn max_window(&self) -> f64 {
        f64::INFINITY
    }
    /// Produces every produced port from the consumed ones, at time `now`.
    fn couple(
        &mut self,
        inputs: &Inputs,
        now: Time,
    ) -> Result<Vec<(String, crate::field::Field)>, ActorError>;
    /// Couplers with state (filters, histories) snapshot it; stateless ones keep the default.
    fn snapshot(&self) -> Result<Vec<u8>, ActorError> {
        Ok(Vec::new())
    }
    fn restore(&mut self, _snapshot: &[u8]) -> Result<(), ActorError> {
        Ok(())
    }
}

/// Serialises actor state for snapshots with postcard (exact for `f64`: bit patterns are kept).
pub fn encode_state<T: serde::Serialize>(state: &T) -> Result<Vec<u8>, ActorError> {
    postcard::to_stdvec(state).map_err(|e| ActorError::Fatal(format!("snapshot failed: {e}")))
}

/// Inverse of [`encode_state`].
pub fn decode_state<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T, ActorError> {
    postcard::from_bytes(bytes).map_err(|e| ActorError::Fatal(format!("restore failed: {e}")))
}
