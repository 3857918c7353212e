//! The scene schema: what a YAML scene holds, read into typed configs with located errors.
//!
//! ```yaml
//! name: coupled_oscillators          # used for the default output file name
//! description: free text
//! seed: 1                            # integer, handed to every actor (default 0)
//! schedule:
//!   end_time: 1.0                    # s, > 0
//!   max_window: 1.0e-3               # s, > 0, upper bound of a coupling window (default: end_time)
//!   min_window: 1.0e-12              # s, retries never shrink a window below this
//!   max_retries: 8                   # rollbacks allowed for one window
//!   window: slowest                  # slowest | fastest | fixed (see WindowPolicy)
//!   breakpoints: [0.25]              # s, times every run lands on exactly
//!   checkpoint_interval: 0.5         # s, optional periodic checkpoints
//!   rollback: true                   # snapshot every window so an instability can be retried
//!   stop_when: { field: sand.ke_density, at_most: 1.0e-5 }   # optional early end (rest)
//! output:
//!   interval: 0.01                   # s, frame interval (default: only the start and end)
//!   fields: [stiff.position]         # actor.port list; default: every port every actor produces
//!   pictures: { painter: plume, times: [0.0, 0.025] }  # optional PNGs the CLI paints after the run
//! actors:
//!   - name: stiff                    # unique, letters, digits and `_`
//!     kind: oscillator               # a registered kind (`grainflow list`)
//!     params: { ... }                # the kind's typed parameters
//!     inputs: { force: spring.force_on_a }   # consumed port -> producer.port (else matched by name)
//! couplers: [ ... same form ... ]
//! checks:
//!   - name: final_position
//!     field: stiff.position          # a scalar port, or `port[k]`: component k of a vector port
//!     at: 1.0                        # s; default: the end of the run
//!     reference: 0.123
//!     tol: 1.0e-3
//!     error: absolute                # absolute | relative | at_most | at_least
//! ```

use super::node::{ConfigError, Loc, Node, Value};
use crate::report::ErrorKind;
use crate::time::Time;
use serde::Deserialize;

/// The most coupling windows `schedule.max_window` may ask for over `end_time`.
pub const MAX_WINDOWS: f64 = 1e10;
/// The most output frames `output.interval` may ask for over `end_time`.
pub const MAX_FRAMES: f64 = 1e7;
/// The most checkpoints `schedule.checkpoint_interval` may ask for over `end_time`.
pub const MAX_CHECKPOINTS: f64 = 1e5;

/// How the scheduler picks a coupling window from the actors' stable steps.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum WindowPolicy {
    /// The largest stable step of any coupled actor: the slowest actor takes one step per window
    /// and the others sub-cycle inside it (bounded by `max_window`). Actors that exchange nothing
    /// do not bound the window.
    #[default]
    Slowest,
    /// The smallest stable step of any coupled actor: lock step, no sub-cycling.
    Fastest,
    /// `max_window` only; stable steps just set each actor's sub-steps.
    Fixed,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Schedule {
    pub end_time: f64,
    #[serde(default)]
    pub max_window: Option<f64>,
    #[serde(default = "default_min_window")]
    pub min_window: f64,
    #[serde(default = "default_retries")]
    pub max_retries: u32,
    #[serde(default)]
    pub window: WindowPolicy,
    #[serde(default)]
    pub breakpoints: Vec<f64>,
    #[serde(default)]
    pub checkpoint_interval: Option<f64>,
    #[serde(default = "default_true")]
    pub rollback: bool,
    /// End the run early once a scalar port satisfies a condition (a rest criterion).
    #[serde(default)]
    pub stop_when: Option<StopWhen>,
}

/// `schedule.stop_when: { field: sand.ke_density, at_most: 1.0e-5 }`: checked after every window;
/// when it holds the run ends there as if that were `end_time` (last frame written, end checks
/// evaluated).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StopWhen {
    pub field: String,
    #[serde(default)]
    pub at_least: Option<f64>,
    #[serde(default)]
    pub at_most: Option<f64>,
}

fn default_min_window() -> f64 {
    1e-12
}
fn default_retries() -> u32 {
    8
}
fn default_true() -> bool {
    true
}

#[derive(Clone, Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    #[serde(default)]
    pub interval: Option<f64>,
    #[serde(default)]
    pub fields: Option<Vec<String>>,
    /// Pictures painted from the output file after the run, by a painter the front end knows
    /// (the runtime knows none by name).
    #[serde(default)]
    pub pictures: Option<PicturesSpec>,
}

/// `output.pictures`: which painter, and at which simulated times (the nearest frame is used;
/// times after the run's end, e.g. under a shortened `end_time`, are skipped).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PicturesSpec {
    pub painter: String,
    pub times: Vec<f64>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckSpec {
    pub name: String,
    pub field: String,
    #[serde(default)]
    pub at: Option<f64>,
    pub reference: f64,
    pub tol: f64,
    #[serde(default)]
    pub error: ErrorKind,
}

/// An actor or coupler as the scene names it.
#[derive(Clone, Debug)]
pub struct ComponentSpec {
    pub name: String,
    pub kind: String,
    /// The `params:` sub-tree (null when absent).
    pub params: Node,
    /// Explicit bindings: consumed port, source `component.port`, and where it was written.
    pub inputs: Vec<(String, String, Loc)>,
    /// The whole entry, for locating errors about it.
    pub node: Node,
    /// YAML path of the entry, e.g. `actors[1]`.
    pub path: String,
}

/// A whole scene, validated for shape and ranges (wiring is checked when it is built).
#[derive(Clone, Debug)]
pub struct Scene {
    pub name: String,
    pub description: String,
    pub seed: u64,
    pub schedule: Schedule,
    pub output: OutputSpec,
    pub actors: Vec<ComponentSpec>,
    pub couplers: Vec<ComponentSpec>,
    pub checks: Vec<CheckSpec>,
    /// The source text as read, and the overrides applied on top of it, in order.
    pub text: String,
    pub overrides: Vec<String>,
    pub root: Node,
    pub source: String,
}

const TOP_KEYS: &[&str] = &[
    "name",
    "description",
    "seed",
    "schedule",
    "output",
    "actors",
    "couplers",
    "checks",
];
const COMPONENT_KEYS: &[&str] = &["name", "kind", "params", "inputs"];

fn expected(keys: &[&str]) -> String {
    keys.iter()
        .map(|k| format!("`{k}`"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn valid_ident(s: &str) -> bool {
    !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
}

impl Scene {
    /// Reads a scene from YAML text, applying `--set` overrides, and checks shapes and ranges.
    pub fn from_yaml(text: &str, source: &str, overrides: &[String]) -> Result<Scene, ConfigError> {
        let mut root = Node::parse(text, source)?;
        if root.is_null() {
            return Err(ConfigError {
                loc: Some(root.loc.clone()),
                path: String::new(),
                msg: "the scene is empty; it needs at least `schedule` and `actors`".into(),
            });
        }
        for o in overrides {
            root.set_path(o)?;
        }
        let Value::Map(top) = &root.value else {
            return Err(ConfigError::at(
                &root,
                "",
                format!("a scene is a mapping with keys {}", expected(TOP_KEYS)),
            ));
        };
        for (k, loc, _) in top {
            if !TOP_KEYS.contains(&k.as_str()) {
                return Err(ConfigError {
                    loc: Some(loc.clone()),
                    path: k.clone(),
                    msg: format!("unknown key `{k}`, expected one of {}", expected(TOP_KEYS)),
                });
            }
        }
        let opt = |k: &str| root.get(k).filter(|n| !n.is_null());
        let name: String = match opt("name") {
            Some(n) => n.deserialize("name")?,
            None => std::path::Path::new(source)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "scene".into()),
        };
        let description: String = opt("description")
            .map(|n| n.deserialize("description"))
            .transpose()?
            .unwrap_or_default();
        let seed: u64 = opt("seed")
            .map(|n| n.deserialize("seed"))
            .transpose()?
            .unwrap_or(0);
        let sched_node = opt("schedule").ok_or_else(|| {
            ConfigError::at(
                &root,
                "schedule",
                "missing `schedule`: add `schedule: { end_time: <seconds> }`",
            )
        })?;
        let schedule: Schedule = sched_node.deserialize("schedule")?;
        let output: OutputSpec = opt("output")
            .map(|n| n.deserialize("output"))
            .transpose()?
            .unwrap_or_default();
        let checks: Vec<CheckSpec> = opt("checks")
            .map(|n| n.deserialize("checks"))
            .transpose()?
            .unwrap_or_default();
        let actors = match opt("actors") {
            Some(n) => components(n, "actors")?,
            None => Vec::new(),
        };
        if actors.is_empty() {
            let at = opt("actors").unwrap_or(&root);
            return Err(ConfigError::at(
                at,
                "actors",
                "a scene needs at least one actor: `actors: [{ name: ..., kind: ... }]` (kinds: `grainflow list`)",
            ));
        }
        let couplers = match opt("couplers") {
            Some(n) => components(n, "couplers")?,
            None => Vec::new(),
        };
        let scene = Scene {
            name,
            description,
            seed,
            schedule,
            output,
            actors,
            couplers,
            checks,
            text: text.to_string(),
            overrides: overrides.to_vec(),
            root,
            source: source.to_string(),
        };
        scene.check_ranges()?;
        Ok(scene)
    }

    fn field_err(&self, path: &str, msg: String) -> ConfigError {
        // Locate `a.b` (a key under a top-level mapping) in the tree.
        let mut node = &self.root;
        let mut loc = node.loc.clone();
        for seg in path.split('.') {
            let key = seg.split('[').next().unwrap_or(seg);
            if let Some(l) = node.key_loc(key) {
                loc = l.clone();
            }
            match node.get(key) {
                Some(n) => node = n,
                None => break,
            }
        }
        ConfigError {
            loc: Some(loc),
            path: path.to_string(),
            msg,
        }
    }

    fn check_ranges(&self) -> Result<(), ConfigError> {
        let s = &self.schedule;
        let maxs = Time::max_secs();
        if !(s.end_time.is_finite() && s.end_time > 0.0 && s.end_time < maxs) {
            return Err(self.field_err(
                "schedule.end_time",
                format!(
                    "must be a positive number of seconds below {maxs:.0}; got {}",
                    s.end_time
                ),
            ));
        }
        if Time::from_secs(s.end_time) == Time::ZERO {
            return Err(self.field_err(
                "schedule.end_time",
                format!("{} s is shorter than one tick (1 fs)", s.end_time),
            ));
        }
        // Counts a run cannot get through: windows, frames, checkpoints (a value of 1e-30 s
        // passed the positivity checks and then ran for ever).
        let too_many = |field: &str, every: f64, limit: f64, what: &str| {
            let n = s.end_time / every;
            (n > limit || Time::from_secs(every) == Time::ZERO).then(|| {
                self.field_err(
                    field,
                    format!(
                        "{every:?} s over the {} s of end_time makes about {n:.1e} {what} (at most {limit:.0e}, and at least one 1 fs tick each): make it longer",
                        s.end_time
                    ),
                )
            })
        };
        if let Some(w) = s.max_window {
            if !(w.is_finite() && w > 0.0) {
                return Err(self.field_err(
                    "schedule.max_window",
                    format!("must be a positive number of seconds; got {w}"),
                ));
            }
            if let Some(e) = too_many("schedule.max_window", w, MAX_WINDOWS, "windows") {
                return Err(e);
            }
        }
        if !(s.min_window.is_finite() && s.min_window > 0.0) {
            return Err(self.field_err(
                "schedule.min_window",
                format!("must be a positive number of seconds; got {}", s.min_window),
            ));
        }
        for b in &s.breakpoints {
            if !(b.is_finite() && *b > 0.0 && *b <= s.end_time) {
                return Err(self.field_err(
                    "schedule.breakpoints",
                    format!("breakpoint {b} s is not inside (0, end_time]"),
                ));
            }
        }
        if let Some(c) = s.checkpoint_interval {
            if !(c.is_finite() && c > 0.0) {
                return Err(self.field_err(
                    "schedule.checkpoint_interval",
                    format!("must be a positive number of seconds; got {c}"),
                ));
            }
            if let Some(e) = too_many(
                "schedule.checkpoint_interval",
                c,
                MAX_CHECKPOINTS,
                "checkpoints",
            ) {
                return Err(e);
            }
        }
        if let Some(i) = self.output.interval {
            if !(i.is_finite() && i > 0.0) {
                return Err(self.field_err(
                    "output.interval",
                    format!("must be a positive number of seconds; got {i}"),
                ));
            }
            if let Some(e) = too_many("output.interval", i, MAX_FRAMES, "output frames") {
                return Err(e);
            }
        }
        if let Some(p) = &self.output.pictures {
            for (i, &t) in p.times.iter().enumerate() {
                if !(t.is_finite() && t >= 0.0) {
                    return Err(self.field_err(
                        &format!("output.pictures.times[{i}]"),
                        format!("must be a time ≥ 0 s (times after end_time are skipped); got {t}"),
                    ));
                }
            }
        }
        for (i, c) in self.checks.iter().enumerate() {
            if !(c.tol.is_finite() && c.tol >= 0.0) {
                return Err(self.field_err(
                    &format!("checks[{i}].tol"),
                    format!("must be zero or positive; got {}", c.tol),
                ));
            }
            if let Some(at) = c.at {
                if !(at.is_finite() && at >= 0.0 && at <= s.end_time) {
                    return Err(self.field_err(
                        &format!("checks[{i}].at"),
                        format!("{at} s is not inside [0, end_time]"),
                    ));
                }
            }
        }
        let mut seen: Vec<&str> = Vec::new();
        for c in self.actors.iter().chain(&self.couplers) {
            if seen.contains(&c.name.as_str()) {
                return Err(ConfigError::at(
                    c.node.get("name").unwrap_or(&c.node),
                    &format!("{}.name", c.path),
                    format!(
                        "the name `{}` is used twice; actor and coupler names must be unique",
                        c.name
                    ),
                ));
            }
            seen.push(&c.name);
        }
        Ok(())
    }

    /// The scene text with overrides, for output attributes and checkpoints.
    pub fn effective_text(&self) -> String {
        let mut t = self.text.clone();
        for o in &self.overrides {
            t.push_str(&format!("\n# --set {o}"));
        }
        t
    }
}

fn components(node: &Node, what: &str) -> Result<Vec<ComponentSpec>, ConfigError> {
    let Value::Seq(items) = &node.value else {
        return Err(ConfigError::at(
            node,
            what,
            format!("`{what}` is a list of `- name: ..., kind: ...` entries"),
        ));
    };
    let mut out = Vec::new();
    for (i, it) in items.iter().enumerate() {
        let path = format!("{what}[{i}]");
        let Value::Map(m) = &it.value else {
            return Err(ConfigError::at(
                it,
                &path,
                format!("expected a mapping with keys {}", expected(COMPONENT_KEYS)),
            ));
        };
        for (k, loc, _) in m {
            if !COMPONENT_KEYS.contains(&k.as_str()) {
                return Err(ConfigError {
                    loc: Some(loc.clone()),
                    path: format!("{path}.{k}"),
                    msg: format!(
                        "unknown key `{k}`, expected one of {} (solver parameters go under `params:`)",
                        expected(COMPONENT_KEYS)
                    ),
                });
            }
        }
        let req = |k: &str| -> Result<String, ConfigError> {
            match it.get(k) {
                Some(n) => n.deserialize(&format!("{path}.{k}")),
                None => Err(ConfigError::at(it, &path, format!("missing `{k}`"))),
            }
        };
        let name = req("name")?;
        if !valid_ident(&name) {
            return Err(ConfigError::at(
                it.get("name").unwrap_or(it),
                &format!("{path}.name"),
                format!("`{name}` is not a valid name: use letters, digits and `_`"),
            ));
        }
        let kind = req("kind")?;
        let params = it.get("params").cloned().unwrap_or(Node {
            loc: it.loc.clone(),
            value: Value::Null,
        });
        let mut inputs = Vec::new();
        if let Some(inp) = it.get("inputs").filter(|n| !n.is_null()) {
            let Value::Map(im) = &inp.value else {
                return Err(ConfigError::at(
                    inp,
                    &format!("{path}.inputs"),
                    "expected a mapping `port: component.port`",
                ));
            };
            for (port, loc, src) in im {
                let s: String = src.deserialize(&format!("{path}.inputs.{port}"))?;
                if s.split_once('.').is_none() {
                    return Err(ConfigError::at(
                        src,
                        &format!("{path}.inputs.{port}"),
                        format!("`{s}` is not `component.port`"),
                    ));
                }
                inputs.push((port.clone(), s, loc.clone()));
            }
        }
        out.push(ComponentSpec {
            name,
            kind,
            params,
            inputs,
            node: it.clone(),
            path,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const OK: &str = "schedule:\n  end_time: 1.0\nactors:\n  - name: a\n    kind: osc\n";

    #[test]
    fn minimal_scene_reads() {
        let s = Scene::from_yaml(OK, "x.yaml", &[]).unwrap();
        assert_eq!(s.name, "x");
        assert_eq!(s.actors[0].kind, "osc");
        assert_eq!(s.schedule.max_retries, 8);
    }

    #[test]
    fn unknown_top_key() {
        let e = Scene::from_yaml(&format!("{OK}actorz: []\n"), "x.yaml", &[]).unwrap_err();
        assert_eq!(e.loc.as_ref().unwrap().line, 6, "{e}");
        assert!(e.msg.contains("unknown key `actorz`"), "{e}");
    }

    #[test]
    fn zero_end_time() {
        let e = Scene::from_yaml(OK, "x.yaml", &["schedule.end_time=0".into()]).unwrap_err();
        assert_eq!(e.path, "schedule.end_time", "{e}");
        assert!(e.msg.contains("positive"), "{e}");
    }

    #[test]
    fn missing_actors() {
        let e = Scene::from_yaml("schedule:\n  end_time: 1.0\n", "x.yaml", &[]).unwrap_err();
        assert!(e.msg.contains("at least one actor"), "{e}");
    }

    #[test]
    fn duplicate_names() {
        let t = format!("{OK}  - name: a\n    kind: osc\n");
        let e = Scene::from_yaml(&t, "x.yaml", &[]).unwrap_err();
        assert!(e.msg.contains("used twice"), "{e}");
        assert_eq!(e.loc.unwrap().line, 6);
    }
}
