//! The registry maps a scene's `kind:` to a constructor. Solver crates register their actors and
//! couplers; tests register their own under the same ports. The runtime knows no solver by name.

use crate::actor::{Actor, Coupler, Ports};
use crate::config::node::{ConfigError, Node};
use serde::de::DeserializeOwned;
use std::path::PathBuf;

/// One documented parameter, for `grainflow list` and the README schema.
#[derive(Clone, Copy, Debug)]
pub struct ParamDoc {
    pub name: &'static str,
    /// SI unit, `"1"` for dimensionless, `""` for non-numeric.
    pub unit: &'static str,
    /// Default as text, `"required"` when there is none.
    pub default: &'static str,
    pub doc: &'static str,
}

/// What a constructor gets: its instance name, its `params:` sub-tree and the scene's seed.
pub struct BuildCtx<'a> {
    pub name: &'a str,
    pub params: &'a Node,
    /// YAML path of `params` (e.g. `actors[1].params`), for messages.
    pub path: String,
    pub seed: u64,
    /// Directory of the scene file, for relative paths in params.
    pub base_dir: PathBuf,
}

impl BuildCtx<'_> {
    /// Deserialises the typed params (use `#[serde(deny_unknown_fields)]`). An absent `params:`
    /// reads as an empty mapping, so all-default configs need not write it.
    pub fn parse<T: DeserializeOwned>(&self) -> Result<T, ConfigError> {
        if self.params.is_null() {
            let empty = Node {
                loc: self.params.loc.clone(),
                value: crate::config::node::Value::Map(Vec::new()),
            };
            return empty.deserialize(&self.path);
        }
        self.params.deserialize(&self.path)
    }

    /// An error about one parameter, located at its YAML key (or at `params` if it is defaulted).
    pub fn error(&self, field: &str, msg: impl Into<String>) -> ConfigError {
        // A value set by `--set` is located at the override, not at the file's key.
        let key = self.params.key_loc(field).cloned();
        let value = self.params.get(field).map(|n| n.loc.clone());
        let loc = match (key, value) {
            (Some(k), Some(v)) if v.source != k.source => v,
            (Some(k), _) => k,
            (None, _) => self.params.loc.clone(),
        };
        ConfigError {
            loc: Some(loc),
            path: format!("{}.{field}", self.path),
            msg: msg.into(),
        }
    }

    /// Checks `value > 0` and finite; the message names the field, its unit and the fix.
    pub fn positive(&self, field: &str, value: f64, unit: &str) -> Result<(), ConfigError> {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(self.error(
                field,
                format!("must be a positive number of {unit}; got {value}"),
            ))
        }
    }

    /// Checks `value >= 0` and finite.
    pub fn non_negative(&self, field: &str, value: f64, unit: &str) -> Result<(), ConfigError> {
        if value.is_finite() && value >= 0.0 {
            Ok(())
        } else {
            Err(self.error(
                field,
                format!("must be zero or a positive number of {unit}; got {value}"),
            ))
        }
    }

    /// Checks `lo <= value <= hi`.
    pub fn in_range(
        &self,
        field: &str,
        value: f64,
        lo: f64,
        hi: f64,
        unit: &str,
    ) -> Result<(), ConfigError> {
        if value.is_finite() && value >= lo && value <= hi {
            Ok(())
        } else {
            Err(self.error(
                field,
                format!("must lie in [{lo}, {hi}] {unit}; got {value}"),
            ))
        }
    }
}

pub type ActorCtor = fn(&BuildCtx<'_>) -> Result<Box<dyn Actor>, ConfigError>;
pub type CouplerCtor = fn(&BuildCtx<'_>) -> Result<Box<dyn Coupler>, ConfigError>;

/// A registered actor kind.
#[derive(Clone)]
pub struct ActorEntry {
    pub kind: &'static str,
    pub doc: &'static str,
    pub params: &'static [ParamDoc],
    /// The ports with default parameters (for `grainflow list`; the built actor's own `ports()`
    /// is what wiring checks).
    pub ports: fn() -> Ports,
    pub build: ActorCtor,
}

/// A registered coupler kind.
#[derive(Clone)]
pub struct CouplerEntry {
    pub kind: &'static str,
    pub doc: &'static str,
    pub params: &'static [ParamDoc],
    pub ports: fn() -> Ports,
    pub build: CouplerCtor,
}

#[derive(Clone, Default)]
pub struct Registry {
    actors: Vec<ActorEntry>,
    couplers: Vec<CouplerEntry>,
}

impl Registry {
    pub fn new() -> Registry {
        Registry::default()
    }

    /// Registers an actor kind; a later registration of the same kind replaces the earlier one
    /// (that is how a test swaps a solver for its own under the same ports).
    pub fn register_actor(&mut self, e: ActorEntry) {
        self.actors.retain(|a| a.kind != e.kind);
        self.actors.push(e);
    }

    pub fn register_coupler(&mut self, e: CouplerEntry) {
        self.couplers.retain(|a| a.kind != e.kind);
        self.couplers.push(e);
    }

    pub fn actor(&self, kind: &str) -> Option<&ActorEntry> {
        self.actors.iter().find(|a| a.kind == kind)
    }

    pub fn coupler(&self, kind: &str) -> Option<&CouplerEntry> {
        self.couplers.iter().find(|a| a.kind == kind)
    }

    pub fn actors(&self) -> &[ActorEntry] {
        &self.actors
    }

    pub fn couplers(&self) -> &[CouplerEntry] {
        &self.couplers
    }
}
