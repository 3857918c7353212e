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

/// A segment of a parameter path: a mapping key or a list index.
#[derive(Clone, Copy, Debug)]
pub enum Seg<'a> {
    K(&'a str),
    I(usize),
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

    /// An error about a nested parameter, e.g. `walls[0].axis` as `&[K("walls"), I(0), K("axis")]`,
    /// located at the deepest node of the path that exists (its key for a mapping entry, the value
    /// itself when it was set by `--set`), with the full YAML path in the message.
    pub fn error_at(&self, path: &[Seg<'_>], msg: impl Into<String>) -> ConfigError {
        use crate::config::node::Value;
        let mut node: &Node = self.params;
        let mut loc = node.loc.clone();
        let mut text = self.path.clone();
        let mut found = true;
        for s in path {
            match s {
                Seg::K(k) => {
                    text.push('.');
                    text.push_str(k);
                    if found {
                        if let Some(l) = node.key_loc(k) {
                            loc = l.clone();
                        }
                        match node.get(k) {
                            Some(n) => node = n,
                            None => found = false,
                        }
                    }
                }
                Seg::I(i) => {
                    text.push_str(&format!("[{i}]"));
                    if found {
                        match &node.value {
                            Value::Seq(v) if *i < v.len() => {
                                node = &v[*i];
                                loc = node.loc.clone();
                            }
                            _ => found = false,
                        }
                    }
                }
            }
        }
        // A value set by `--set` is located at the override, not at the file's key.
        if found && node.loc.source != loc.source {
            loc = node.loc.clone();
        }
        ConfigError {
            loc: Some(loc),
            path: text,
            msg: msg.into(),
        }
    }

    /// An error about one parameter, located at its YAML key (or at `params` if it is defaulted).
    pub fn error(&self, field: &str, msg: impl Into<String>) -> ConfigError {
        self.error_at(&[Seg::K(field)], msg)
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
