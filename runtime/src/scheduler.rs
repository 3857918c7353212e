//! The scheduler: builds a scene's actors and couplers, checks the wiring, and runs coupling
//! windows with time-step negotiation, sub-cycling, exchange, rollback and output.
//!
//! One window, in order:
//! 1. every actor reports its stable step; couplers report their window limit;
//! 2. the window is chosen by the scene's [`WindowPolicy`] (bounded by `max_window`), then clipped to
//!    land exactly on the next output, breakpoint, check, checkpoint or end time;
//! 3. actor and coupler states are snapshotted (if `rollback`), every actor advances over the window
//!    concurrently on its own thread, publishes the ports someone needs, and the couplers run in the
//!    scene's order;
//! 4. if any of that reports an instability (or publishes a non-finite number) every state is
//!    restored and the window is retried at half the size, at most `max_retries` times and never
//!    below `min_window`; then the run stops with a diagnostic naming the actor, time and reason;
//! 5. otherwise inputs are delivered, frames and checkpoints written when due.
//!
//! Determinism: actors advance independently from the same inputs, results are gathered in scene
//! order, and couplers run in scene order, so thread timing never changes a number.

use crate::actor::{Actor, ActorError, AdvanceReport, Coupler, Inputs, Ports, Window};
use crate::config::node::{ConfigError, Loc, Node};
use crate::config::scene::{ComponentSpec, Scene, WindowPolicy};
use crate::field::{Field, FieldData, FieldKind, SharedField};
use crate::output::{Checkpoint, OutField, OutputError, RunFile};
use crate::registry::{BuildCtx, Registry};
use crate::report::CheckLine;
use crate::time::{Time, TICKS_PER_SECOND};
use crossbeam_channel::{bounded, Receiver, Sender};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tracing::{debug, info, info_span, warn};

/// The most sub-steps an actor's stable step may need to reach the end of the run: 1e12 steps
/// of the cheapest actor here (a single oscillator, about 10 ns a step) are hours; of a
/// particle solver, years.
pub const MAX_SUBSTEPS: f64 = 1e12;

/// Why a run stopped before its end.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("{actor} is unstable at t = {time:.9e} s after {retries} retries (last window {window:.3e} s): {reason}. Fix: lower its step factor or `schedule.max_window`, or check its parameters")]
    Unstable {
        actor: String,
        time: f64,
        reason: String,
        retries: u32,
        window: f64,
    },
    #[error("{actor} failed at t = {time:.9e} s: {msg}")]
    Actor {
        actor: String,
        time: f64,
        msg: String,
    },
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// Options of one run (the scene says what to compute; these say where to put it).
#[derive(Clone, Default)]
pub struct RunOptions {
    /// The HDF5 run file (with an `.xmf` beside it); `None` writes no file.
    pub out: Option<PathBuf>,
    /// Continue from this checkpoint (written by an interrupted or periodic checkpoint).
    pub resume: Option<PathBuf>,
    /// Where checkpoints go; default `<out stem>.ckpt.h5` (or `<scene>.ckpt.h5`).
    pub checkpoint: Option<PathBuf>,
    /// Stop cleanly at this simulated time, as if interrupted (writes a checkpoint).
    pub stop_at: Option<f64>,
    /// Set by a signal handler: stop after the current window, write a checkpoint, close the file.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// Print a progress line to stderr on runs longer than a few seconds.
    pub progress: bool,
}

/// Per-actor figures for the end-of-run summary.
#[derive(Clone, Debug, Default)]
pub struct ActorStats {
    pub name: String,
    pub windows: u64,
    pub substeps: u64,
    pub wall_s: f64,
}

/// What a finished (or cleanly stopped) run reports.
#[derive(Clone, Debug, Default)]
pub struct RunSummary {
    pub end_time: f64,
    pub windows: u64,
    pub rejected: u64,
    pub frames: u64,
    pub actors: Vec<ActorStats>,
    /// Per coupler: `windows` counts its runs, `wall_s` its own time (part of the exchange).
    pub couplers: Vec<ActorStats>,
    pub exchange_wall_s: f64,
    pub output_wall_s: f64,
    pub wall_s: f64,
    pub checks: Vec<CheckLine>,
    /// Set when the run stopped before the end (interrupt or `stop_at`); the checkpoint path.
    pub checkpoint: Option<PathBuf>,
    pub stopped_early: bool,
    pub out: Option<PathBuf>,
}

impl RunSummary {
    /// The end-of-run table: per actor windows, sub-steps, sub-steps per window (the
    /// sub-cycling), wall time and share of the run; then each coupler (runs, wall time, inside
    /// the exchange), the exchange (publishing + coupling) and the output. Actors advance
    /// concurrently, so their shares may add up to more than 100 %.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{:<16} {:>10} {:>12} {:>13} {:>10} {:>7}\n",
            "component", "windows", "sub-steps", "steps/window", "wall_s", "share"
        );
        let total = self.wall_s.max(1e-12);
        for a in &self.actors {
            s.push_str(&format!(
                "{:<16} {:>10} {:>12} {:>13.2} {:>10.3} {:>6.1}%\n",
                a.name,
                a.windows,
                a.substeps,
                a.substeps as f64 / a.windows.max(1) as f64,
                a.wall_s,
                100.0 * a.wall_s / total
            ));
        }
        let row = |s: &mut String, name: &str, runs: String, wall: f64| {
            s.push_str(&format!(
                "{:<16} {:>10} {:>12} {:>13} {:>10.3} {:>6.1}%\n",
                name,
                runs,
                "",
                "",
                wall,
                100.0 * wall / total
            ));
        };
        for c in &self.couplers {
            row(
                &mut s,
                &format!("{} (coupler)", c.name),
                c.windows.to_string(),
                c.wall_s,
            );
        }
        row(&mut s, "(exchange)", String::new(), self.exchange_wall_s);
        row(&mut s, "(output)", String::new(), self.output_wall_s);
        s.push_str(&format!(
            "simulated {:.6e} s in {} windows ({} rejected), {} frames, wall {:.3} s\n",
            self.end_time, self.windows, self.rejected, self.frames, self.wall_s
        ));
        s
    }
}

// ---------------------------------------------------------------------------------------------
// Actor threads.

enum Cmd {
    StableStep,
    Advance {
        start: Time,
        end: Time,
        span: tracing::Span,
    },
    Publish {
        ports: Arc<Vec<String>>,
        now: Time,
    },
    SetInputs(Vec<(String, SharedField)>),
    Snapshot,
    Restore(Arc<Vec<u8>>),
    GetInputs,
}

enum Reply {
    Step(f64),
    Advanced(Result<AdvanceReport, ActorError>, Duration),
    Published(Result<Vec<Field>, ActorError>),
    Snapshot(Result<Vec<u8>, ActorError>),
    Done(Result<(), ActorError>),
    Inputs(Vec<(String, Field)>),
}

struct ActorThread {
    tx: Option<Sender<Cmd>>,
    rx: Receiver<Reply>,
    join: Option<std::thread::JoinHandle<()>>,
}

fn panic_msg(p: Box<dyn std::any::Any + Send>) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".into()
    }
}

fn guarded<T>(f: impl FnOnce() -> Result<T, ActorError>) -> Result<T, ActorError> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f))
        .unwrap_or_else(|p| Err(ActorError::Fatal(format!("panicked: {}", panic_msg(p)))))
}

impl ActorThread {
    fn spawn(name: String, mut actor: Box<dyn Actor>) -> ActorThread {
        let (tx, crx) = bounded::<Cmd>(1);
        let (ctx, rx) = bounded::<Reply>(1);
        let join = std::thread::Builder::new()
            .name(format!("actor-{name}"))
            .spawn(move || {
                let mut inputs = Inputs::default();
                while let Ok(cmd) = crx.recv() {
                    let reply = match cmd {
                        Cmd::StableStep => {
                            Reply::Step(guarded(|| Ok(actor.stable_step())).unwrap_or(f64::NAN))
                        }
                        Cmd::Advance { start, end, span } => {
                            let _g = info_span!(parent: &span, "advance", actor = %name).entered();
                            let t0 = Instant::now();
                            let r = guarded(|| {
                                actor.advance(&Window {
                                    start,
                                    end,
                                    inputs: &inputs,
                                })
                            });
                            Reply::Advanced(r, t0.elapsed())
                        }
                        Cmd::Publish { ports, now } => Reply::Published(guarded(|| {
                            ports
                                .iter()
                                .map(|p| actor.publish(p, now))
                                .collect::<Result<Vec<_>, _>>()
                        })),
                        Cmd::SetInputs(list) => {
                            for (p, f) in list {
                                inputs.set(&p, f);
                            }
                            Reply::Done(Ok(()))
                        }
                        Cmd::Snapshot => Reply::Snapshot(guarded(|| actor.snapshot())),
                        Cmd::Restore(s) => Reply::Done(guarded(|| actor.restore(&s))),
                        Cmd::GetInputs => Reply::Inputs(
                            inputs
                                .entries()
                                .map(|(p, f)| (p.to_string(), (**f).clone()))
                                .collect(),
                        ),
                    };
                    if ctx.send(reply).is_err() {
                        break;
                    }
                }
            })
            .expect("spawning an actor thread");
        ActorThread {
            tx: Some(tx),
            rx,
            join: Some(join),
        }
    }

    fn send(&self, c: Cmd) {
        if let Some(tx) = &self.tx {
            let _ = tx.send(c);
        }
    }

    fn recv(&self) -> Reply {
        self.rx.recv().unwrap_or(Reply::Done(Err(ActorError::Fatal(
            "actor thread ended".into(),
        ))))
    }
}

impl Drop for ActorThread {
    fn drop(&mut self) {
        self.tx = None;
        if let Some(j) = self.join.take() {
            let _ = j.join();
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Building and wiring.

/// A consumed port bound to its producer.
#[derive(Clone, Debug)]
struct Binding {
    port: String,
    /// `component.port` of the producer.
    source: String,
}

struct ActorSlot {
    name: String,
    ports: Ports,
    bindings: Vec<Binding>,
    /// Produced ports someone needs (a consumer, the output, a check), in declaration order.
    wanted: Arc<Vec<String>>,
    /// The subset of `wanted` that some consumer is bound to: published every window. The rest
    /// (output and check fields) is published only when a frame or a check is due.
    exchanged: Arc<Vec<String>>,
    /// Whether the actor exchanges anything with another component. Only coupled actors' stable
    /// steps bound the window: an uncoupled actor sub-cycles up to the next output time.
    coupled: bool,
    thread: ActorThread,
    stats: ActorStats,
}

struct CouplerSlot {
    name: String,
    ports: Ports,
    bindings: Vec<Binding>,
    coupler: Box<dyn Coupler>,
    inputs: Inputs,
    /// Runs and wall time, for the summary.
    stats: ActorStats,
}

/// A scene built and wired, ready to run.
pub struct Simulation {
    scene: Scene,
    actors: Vec<ActorSlot>,
    couplers: Vec<CouplerSlot>,
    out_fields: Vec<OutField>,
    /// Wall time spent publishing and coupling inside window attempts (s).
    exchange_wall: f64,
    /// Latest published value of every wanted field, `component.port` -> field.
    published: BTreeMap<String, SharedField>,
}

fn loc_err(loc: &Loc, path: &str, msg: String) -> ConfigError {
    ConfigError {
        loc: Some(loc.clone()),
        path: path.to_string(),
        msg,
    }
}

fn port_list(ps: &[crate::actor::PortSpec]) -> String {
    if ps.is_empty() {
        return "none".into();
    }
    ps.iter()
        .map(|p| format!("`{}` ({})", p.name, p.kind.name()))
        .collect::<Vec<_>>()
        .join(", ")
}

impl Simulation {
    /// The names of the actors, in scene order.
    pub fn actor_names(&self) -> Vec<String> {
        self.actors.iter().map(|a| a.name.clone()).collect()
    }

    /// The fields written to the run file, as `component.port`.
    pub fn output_fields(&self) -> Vec<String> {
        self.out_fields.iter().map(|f| f.key()).collect()
    }

    /// Builds every actor and coupler the scene names (and nothing else) and checks the wiring.
    pub fn build(
        scene: Scene,
        registry: &Registry,
        base_dir: &Path,
    ) -> Result<Simulation, ConfigError> {
        let _span = info_span!("build", scene = %scene.name).entered();
        let mut built_actors: Vec<(String, Box<dyn Actor>, Ports)> = Vec::new();
        let mut built_couplers: Vec<(String, Box<dyn Coupler>, Ports)> = Vec::new();
        let kind_err = |c: &ComponentSpec, what: &str, known: Vec<&str>| {
            ConfigError::at(
                c.node.get("kind").unwrap_or(&c.node),
                &format!("{}.kind", c.path),
                format!(
                    "unknown {what} kind `{}`; registered {what} kinds: {}",
                    c.kind,
                    known.join(", ")
                ),
            )
        };
        for c in &scene.actors {
            let Some(e) = registry.actor(&c.kind) else {
                if registry.coupler(&c.kind).is_some() {
                    return Err(ConfigError::at(
                        &c.node,
                        &c.path,
                        format!("`{}` is a coupler kind: list it under `couplers:`", c.kind),
                    ));
                }
                return Err(kind_err(
                    c,
                    "actor",
                    registry.actors().iter().map(|a| a.kind).collect(),
                ));
            };
            let ctx = ctx_for(c, &scene, base_dir);
            let a = (e.build)(&ctx)?;
            let p = a.ports();
            built_actors.push((c.name.clone(), a, p));
        }
        for c in &scene.couplers {
            let Some(e) = registry.coupler(&c.kind) else {
                if registry.actor(&c.kind).is_some() {
                    return Err(ConfigError::at(
                        &c.node,
                        &c.path,
                        format!("`{}` is an actor kind: list it under `actors:`", c.kind),
                    ));
                }
                return Err(kind_err(
                    c,
                    "coupler",
                    registry.couplers().iter().map(|a| a.kind).collect(),
                ));
            };
            let ctx = ctx_for(c, &scene, base_dir);
            let k = (e.build)(&ctx)?;
            let p = k.ports();
            built_couplers.push((c.name.clone(), k, p));
        }

        // Producers: (component, ports, coupler index or None).
        let producers: Vec<(&str, &Ports, Option<usize>)> = built_actors
            .iter()
            .map(|(n, _, p)| (n.as_str(), p, None))
            .chain(
                built_couplers
                    .iter()
                    .enumerate()
                    .map(|(i, (n, _, p))| (n.as_str(), p, Some(i))),
            )
            .collect();
        let specs: Vec<&ComponentSpec> = scene.actors.iter().chain(&scene.couplers).collect();
        let mut all_bindings: Vec<Vec<Binding>> = Vec::new();
        for (ci, spec) in specs.iter().enumerate() {
            let (_, ports, my_coupler) = producers[ci];
            let mut bindings = Vec::new();
            for (port, _, loc) in &spec.inputs {
                if ports.consumed(port).is_none() {
                    return Err(loc_err(
                        loc,
                        &format!("{}.inputs.{port}", spec.path),
                        format!(
                            "`{}` ({}) has no input `{port}`; its inputs are: {}",
                            spec.name,
                            spec.kind,
                            port_list(&ports.consumes)
                        ),
                    ));
                }
            }
            for want in &ports.consumes {
                let explicit = spec.inputs.iter().find(|(p, _, _)| *p == want.name);
                let path = format!("{}.inputs.{}", spec.path, want.name);
                let source = match explicit {
                    Some((_, src, loc)) => {
                        let (cn, cp) = src.split_once('.').unwrap_or((src, ""));
                        let Some((pname, pports, pcoupler)) =
                            producers.iter().find(|(n, _, _)| *n == cn)
                        else {
                            return Err(loc_err(
                                loc,
                                &path,
                                format!("no actor or coupler named `{cn}` in this scene"),
                            ));
                        };
                        let Some(pp) = pports.produced(cp) else {
                            return Err(loc_err(
                                loc,
                                &path,
                                format!(
                                    "`{pname}` does not produce `{cp}`; it produces: {}",
                                    port_list(&pports.produces)
                                ),
                            ));
                        };
                        check_types(want, pp, &format!("{cn}.{cp}"))
                            .map_err(|m| loc_err(loc, &path, m))?;
                        order_ok(my_coupler, *pcoupler, &spec.name, cn)
                            .map_err(|m| loc_err(loc, &path, m))?;
                        if *pname == spec.name {
                            return Err(loc_err(
                                loc,
                                &path,
                                "a component cannot consume its own output".into(),
                            ));
                        }
                        Some(src.clone())
                    }
                    None => {
                        let cands: Vec<_> = producers
                            .iter()
                            .filter(|(n, p, _)| *n != spec.name && p.produced(&want.name).is_some())
                            .collect();
                        match cands.as_slice() {
                            [] if want.required => {
                                return Err(ConfigError::at(
                                    &spec.node,
                                    &spec.path,
                                    format!(
                                        "`{}` consumes `{}` ({}, {}) but nothing in the scene produces it; add a producer or bind it with `inputs: {{ {}: <component>.<port> }}`",
                                        spec.name, want.name, want.kind.name(), want.unit, want.name
                                    ),
                                ))
                            }
                            [] => None,
                            [(pn, pp, pc)] => {
                                let pp = pp.produced(&want.name).expect("filtered on it");
                                let src = format!("{pn}.{}", want.name);
                                check_types(want, pp, &src).map_err(|m| ConfigError::at(&spec.node, &path, m))?;
                                order_ok(my_coupler, *pc, &spec.name, pn).map_err(|m| ConfigError::at(&spec.node, &path, m))?;
                                Some(src)
                            }
                            many => {
                                return Err(ConfigError::at(
                                    &spec.node,
                                    &spec.path,
                                    format!(
                                        "`{}` consumes `{}` and {} components produce it ({}); choose one with `inputs: {{ {}: <component>.{} }}`",
                                        spec.name,
                                        want.name,
                                        many.len(),
                                        many.iter().map(|(n, _, _)| format!("`{n}`")).collect::<Vec<_>>().join(", "),
                                        want.name,
                                        want.name
                                    ),
                                ))
                            }
                        }
                    }
                };
                if let Some(source) = source {
                    bindings.push(Binding {
                        port: want.name.clone(),
                        source,
                    });
                }
            }
            all_bindings.push(bindings);
        }

        // Output fields and checks.
        let find_port = |key: &str| -> Option<(String, &crate::actor::PortSpec)> {
            let (c, p) = key.split_once('.')?;
            producers
                .iter()
                .find(|(n, _, _)| *n == c)
                .and_then(|(n, ps, _)| ps.produced(p).map(|pp| (n.to_string(), pp)))
        };
        let out_node = scene.root.get("output").and_then(|o| o.get("fields"));
        let out_keys: Vec<String> = match &scene.output.fields {
            Some(list) => list.clone(),
            None => built_actors
                .iter()
                .flat_map(|(n, _, p)| p.produces.iter().map(move |pp| format!("{n}.{}", pp.name)))
                .collect(),
        };
        let mut out_fields = Vec::new();
        for (i, key) in out_keys.iter().enumerate() {
            let Some((comp, pp)) = find_port(key) else {
                let node = out_node.and_then(|n| match &n.value {
                    crate::config::node::Value::Seq(s) => s.get(i),
                    _ => None,
                });
                let fallback = Node {
                    loc: scene.root.loc.clone(),
                    value: crate::config::node::Value::Null,
                };
                return Err(ConfigError::at(
                    node.unwrap_or(&fallback),
                    &format!("output.fields[{i}]"),
                    format!("`{key}` is not a port produced by any actor or coupler (write `component.port`; `grainflow list` shows ports)"),
                ));
            };
            out_fields.push(OutField {
                component: comp,
                port: pp.name.clone(),
                kind: pp.kind,
                unit: pp.unit.clone(),
            });
        }
        let checks_node = scene.root.get("checks");
        for (i, c) in scene.checks.iter().enumerate() {
            let at = checks_node
                .and_then(|n| match &n.value {
                    crate::config::node::Value::Seq(s) => s.get(i),
                    _ => None,
                })
                .cloned()
                .unwrap_or_else(|| scene.root.clone());
            let (key, comp) = split_component(&c.field);
            match (find_port(key), comp) {
                (Some((_, pp)), None) if pp.kind == FieldKind::Scalar => {}
                (Some((_, pp)), Some(_)) if pp.kind == FieldKind::Vector => {}
                (Some((_, pp)), _) => {
                    return Err(ConfigError::at(
                        &at,
                        &format!("checks[{i}].field"),
                        format!(
                            "`{}` is a {}; a check reads a scalar port, or one component `port[k]` of a vector port",
                            c.field,
                            pp.kind.name()
                        ),
                    ))
                }
                (None, _) => {
                    return Err(ConfigError::at(
                        &at,
                        &format!("checks[{i}].field"),
                        format!("`{}` is not a produced port", c.field),
                    ))
                }
            }
        }

        if let Some(c) = &scene.schedule.stop_when {
            let at = scene
                .root
                .get("schedule")
                .and_then(|n| n.get("stop_when"))
                .unwrap_or(&scene.root);
            match find_port(&c.field) {
                Some((_, pp)) if pp.kind == FieldKind::Scalar => {}
                _ => {
                    return Err(ConfigError::at(
                        at,
                        "schedule.stop_when.field",
                        format!(
                            "`{}` is not a scalar port produced by an actor or coupler",
                            c.field
                        ),
                    ))
                }
            }
            if c.at_least.is_none() && c.at_most.is_none() {
                return Err(ConfigError::at(
                    at,
                    "schedule.stop_when",
                    "give `at_least` and/or `at_most`",
                ));
            }
        }

        // Sources some consumer is bound to (their producers are coupled).
        let bound_sources: Vec<String> = all_bindings
            .iter()
            .flatten()
            .map(|b| b.source.clone())
            .collect();
        // What each actor must publish.
        let mut needed: Vec<String> = all_bindings
            .iter()
            .flatten()
            .map(|b| b.source.clone())
            .collect();
        needed.extend(out_fields.iter().map(|f| f.key()));
        let stop_field: Option<String> = scene.schedule.stop_when.as_ref().map(|c| c.field.clone());
        needed.extend(stop_field.clone());
        needed.extend(
            scene
                .checks
                .iter()
                .map(|c| split_component(&c.field).0.to_string()),
        );
        let mut actors = Vec::new();
        let n_actors = built_actors.len();
        let mut bind_iter = all_bindings.into_iter();
        for (name, a, ports) in built_actors {
            let wanted: Vec<String> = ports
                .produces
                .iter()
                .filter(|p| needed.contains(&format!("{name}.{}", p.name)))
                .map(|p| p.name.clone())
                .collect();
            let exchanged: Vec<String> = wanted
                .iter()
                .filter(|p| {
                    let key = format!("{name}.{p}");
                    bound_sources.contains(&key) || stop_field.as_deref() == Some(key.as_str())
                })
                .cloned()
                .collect();
            let bindings = bind_iter.next().unwrap_or_default();
            let coupled = !bindings.is_empty()
                || bound_sources
                    .iter()
                    .any(|b| b.split_once('.').map(|x| x.0) == Some(name.as_str()));
            info!(actor = %name, wanted = ?wanted, coupled, "built actor");
            actors.push(ActorSlot {
                stats: ActorStats {
                    name: name.clone(),
                    ..Default::default()
                },
                thread: ActorThread::spawn(name.clone(), a),
                name,
                ports,
                bindings,
                wanted: Arc::new(wanted),
                exchanged: Arc::new(exchanged),
                coupled,
            });
        }
        debug_assert_eq!(actors.len(), n_actors);
        let couplers = built_couplers
            .into_iter()
            .map(|(name, coupler, ports)| CouplerSlot {
                stats: ActorStats {
                    name: name.clone(),
                    ..Default::default()
                },
                name,
                ports,
                bindings: bind_iter.next().unwrap_or_default(),
                coupler,
                inputs: Inputs::default(),
            })
            .collect();
        Ok(Simulation {
            scene,
            actors,
            couplers,
            out_fields,
            published: BTreeMap::new(),
            exchange_wall: 0.0,
        })
    }
}

fn ctx_for<'a>(c: &'a ComponentSpec, scene: &Scene, base_dir: &Path) -> BuildCtx<'a> {
    BuildCtx {
        name: &c.name,
        params: &c.params,
        path: format!("{}.params", c.path),
        seed: scene.seed,
        base_dir: base_dir.to_path_buf(),
    }
}

/// `actor.port[k]` -> (`actor.port`, Some(k)); `actor.port` -> (`actor.port`, None).
fn split_component(field: &str) -> (&str, Option<usize>) {
    if let Some(open) = field.rfind('[') {
        if let Some(k) = field[open + 1..]
            .strip_suffix(']')
            .and_then(|x| x.parse().ok())
        {
            return (&field[..open], Some(k));
        }
    }
    (field, None)
}

fn check_types(
    want: &crate::actor::PortSpec,
    have: &crate::actor::PortSpec,
    src: &str,
) -> Result<(), String> {
    if want.kind != have.kind {
        return Err(format!(
            "type mismatch: `{}` expects a {}, but `{src}` is a {}",
            want.name,
            want.kind.name(),
            have.kind.name()
        ));
    }
    if !want.unit.is_empty() && !have.unit.is_empty() && want.unit != have.unit {
        return Err(format!(
            "unit mismatch: `{}` expects {}, but `{src}` is in {}",
            want.name, want.unit, have.unit
        ));
    }
    Ok(())
}

fn order_ok(
    me: Option<usize>,
    producer: Option<usize>,
    my_name: &str,
    pname: &str,
) -> Result<(), String> {
    match (me, producer) {
        (Some(i), Some(j)) if j >= i => {
            Err(format!("coupler `{my_name}` consumes coupler `{pname}`, which runs after it: list `{pname}` before `{my_name}` under `couplers:`"))
        }
        _ => Ok(()),
    }
}

// ---------------------------------------------------------------------------------------------
// Running.

/// Where the run stands; the part of a checkpoint the scheduler owns.
struct Clock {
    t: Time,
    windows: u64,
    rejected: u64,
}

/// Window-start states: actors (shared with their threads), couplers.
type Snapshots = (Vec<Arc<Vec<u8>>>, Vec<Vec<u8>>);

/// Outcome of one window attempt.
enum Attempt {
    Ok,
    Unstable { actor: String, reason: String },
}

impl Simulation {
    fn fail(&self, who: &str, t: Time, e: ActorError) -> RunError {
        RunError::Actor {
            actor: who.to_string(),
            time: t.secs(),
            msg: e.to_string(),
        }
    }

    /// Publishes the ports consumers need (and, when `full`, the output and check ports too) and
    /// runs the couplers, at time `now`.
    fn exchange(&mut self, now: Time, full: bool) -> Result<Option<(String, String)>, RunError> {
        let _s = info_span!("exchange", t = now.secs()).entered();
        if let Some(unstable) = self.publish(now, full)? {
            return Ok(Some(unstable));
        }
        self.couple(now)
    }

    /// Every actor publishes the ports consumers need (all wanted ports when `full`); the values
    /// are checked against the declared kinds and for non-finite numbers.
    fn publish(&mut self, now: Time, full: bool) -> Result<Option<(String, String)>, RunError> {
        let lists: Vec<Arc<Vec<String>>> = self
            .actors
            .iter()
            .map(|a| {
                if full {
                    a.wanted.clone()
                } else {
                    a.exchanged.clone()
                }
            })
            .collect();
        for (a, ports) in self.actors.iter().zip(&lists) {
            a.thread.send(Cmd::Publish {
                ports: ports.clone(),
                now,
            });
        }
        let mut unstable = None;
        for (a, list) in self.actors.iter().zip(&lists) {
            let r = a.thread.recv();
            match r {
                Reply::Published(Ok(fields)) => {
                    for (port, f) in list.iter().zip(fields) {
                        if f.data.has_non_finite() && unstable.is_none() {
                            unstable = Some((
                                a.name.clone(),
                                format!("published a non-finite value in `{port}`"),
                            ));
                        }
                        let spec_kind = a.ports.produced(port).map(|p| p.kind);
                        if spec_kind != Some(f.kind()) {
                            return Err(RunError::Actor {
                                actor: a.name.clone(),
                                time: now.secs(),
                                msg: format!(
                                    "published `{port}` as a {} but declared it a {:?}",
                                    f.kind().name(),
                                    spec_kind.map(|k| k.name())
                                ),
                            });
                        }
                        self.published
                            .insert(format!("{}.{port}", a.name), Arc::new(f));
                    }
                }
                Reply::Published(Err(ActorError::Unstable(m))) => {
                    unstable = unstable.or(Some((a.name.clone(), m)))
                }
                Reply::Published(Err(e)) | Reply::Done(Err(e)) => {
                    return Err(self.fail(&a.name, now, e))
                }
                _ => {
                    return Err(self.fail(
                        &a.name,
                        now,
                        ActorError::Fatal("unexpected reply to publish".into()),
                    ))
                }
            }
        }
        Ok(unstable)
    }

    /// Runs the couplers in scene order on the latest published fields.
    fn couple(&mut self, now: Time) -> Result<Option<(String, String)>, RunError> {
        for ci in 0..self.couplers.len() {
            let c = &mut self.couplers[ci];
            for b in &c.bindings {
                if let Some(f) = self.published.get(&b.source) {
                    c.inputs.set(&b.port, f.clone());
                }
            }
            let t0 = Instant::now();
            let res = guarded(|| c.coupler.couple(&c.inputs, now));
            c.stats.windows += 1;
            c.stats.wall_s += t0.elapsed().as_secs_f64();
            match res {
                Ok(out) => {
                    for (port, f) in out {
                        if c.ports.produced(&port).map(|p| p.kind) != Some(f.kind()) {
                            return Err(RunError::Actor {
                                actor: c.name.clone(),
                                time: now.secs(),
                                msg: format!(
                                    "produced `{port}` ({}) which it does not declare",
                                    f.kind().name()
                                ),
                            });
                        }
                        if f.data.has_non_finite() {
                            return Ok(Some((
                                c.name.clone(),
                                format!("produced a non-finite value in `{port}`"),
                            )));
                        }
                        self.published
                            .insert(format!("{}.{port}", c.name), Arc::new(f));
                    }
                }
                Err(ActorError::Unstable(m)) => return Ok(Some((c.name.clone(), m))),
                Err(e) => {
                    let name = c.name.clone();
                    return Err(self.fail(&name, now, e));
                }
            }
        }
        Ok(None)
    }

    /// Hands every actor the fields bound to its inputs.
    fn deliver(&mut self, now: Time) -> Result<(), RunError> {
        for a in &self.actors {
            let list: Vec<(String, SharedField)> = a
                .bindings
                .iter()
                .filter_map(|b| {
                    self.published
                        .get(&b.source)
                        .map(|f| (b.port.clone(), f.clone()))
                })
                .collect();
            a.thread.send(Cmd::SetInputs(list));
        }
        for a in &self.actors {
            if let Reply::Done(Err(e)) = a.thread.recv() {
                return Err(self.fail(&a.name, now, e));
            }
        }
        Ok(())
    }

    fn snapshots(&self, t: Time) -> Result<Snapshots, RunError> {
        for a in &self.actors {
            a.thread.send(Cmd::Snapshot);
        }
        let mut snaps = Vec::new();
        let mut err = None;
        for a in &self.actors {
            match a.thread.recv() {
                Reply::Snapshot(Ok(s)) => snaps.push(Arc::new(s)),
                Reply::Snapshot(Err(e)) | Reply::Done(Err(e)) => {
                    err = err.or(Some(self.fail(&a.name, t, e)))
                }
                _ => {
                    err = err.or(Some(self.fail(
                        &a.name,
                        t,
                        ActorError::Fatal("unexpected reply to snapshot".into()),
                    )))
                }
            }
        }
        if let Some(e) = err {
            return Err(e);
        }
        let mut cs = Vec::new();
        for c in &self.couplers {
            cs.push(c.coupler.snapshot().map_err(|e| self.fail(&c.name, t, e))?);
        }
        Ok((snaps, cs))
    }

    fn restore(&mut self, t: Time, snaps: &[Arc<Vec<u8>>], cs: &[Vec<u8>]) -> Result<(), RunError> {
        for (a, s) in self.actors.iter().zip(snaps) {
            a.thread.send(Cmd::Restore(s.clone()));
        }
        for a in &self.actors {
            if let Reply::Done(Err(e)) = a.thread.recv() {
                return Err(self.fail(&a.name, t, e));
            }
        }
        let mut failed = None;
        for (c, snap) in self.couplers.iter_mut().zip(cs) {
            if let Err(e) = c.coupler.restore(snap) {
                failed = failed.or(Some((c.name.clone(), e)));
            }
        }
        if let Some((name, e)) = failed {
            return Err(self.fail(&name, t, e));
        }
        Ok(())
    }

    /// Advances every actor over `[start, end]` and exchanges at `end`.
    fn attempt(
        &mut self,
        start: Time,
        end: Time,
        span: &tracing::Span,
        full: bool,
    ) -> Result<Attempt, RunError> {
        for a in &self.actors {
            a.thread.send(Cmd::Advance {
                start,
                end,
                span: span.clone(),
            });
        }
        let mut first_unstable = None;
        let mut fatal = None;
        for i in 0..self.actors.len() {
            let r = self.actors[i].thread.recv();
            let a = &mut self.actors[i];
            match r {
                Reply::Advanced(Ok(rep), d) => {
                    a.stats.windows += 1;
                    a.stats.substeps += rep.substeps;
                    a.stats.wall_s += d.as_secs_f64();
                }
                Reply::Advanced(Err(ActorError::Unstable(m)), d) => {
                    a.stats.wall_s += d.as_secs_f64();
                    first_unstable = first_unstable.or(Some((a.name.clone(), m)));
                }
                Reply::Advanced(Err(e), _) | Reply::Done(Err(e)) => {
                    fatal = fatal.or(Some((a.name.clone(), e)))
                }
                _ => {
                    fatal = fatal.or(Some((
                        a.name.clone(),
                        ActorError::Fatal("unexpected reply to advance".into()),
                    )))
                }
            }
        }
        if let Some((n, e)) = fatal {
            return Err(self.fail(&n, start, e));
        }
        if let Some((actor, reason)) = first_unstable {
            return Ok(Attempt::Unstable { actor, reason });
        }
        let t_ex = Instant::now();
        let r = self.exchange(end, full)?;
        self.exchange_wall += t_ex.elapsed().as_secs_f64();
        match r {
            Some((actor, reason)) => Ok(Attempt::Unstable { actor, reason }),
            None => Ok(Attempt::Ok),
        }
    }

    /// Each actor's stable step at `t`. A step that cannot reach `end` in
    /// [`MAX_SUBSTEPS`] sub-steps (or is under one tick) stops the run with a message naming the
    /// actor: such a step comes from parameters out of range (a mass of 1e-30 kg, a stiffness of
    /// 1e30 N/m), and the run would otherwise sub-step for ever.
    fn stable_steps(&self, t: Time, end: Time) -> Result<Vec<f64>, RunError> {
        for a in &self.actors {
            a.thread.send(Cmd::StableStep);
        }
        let mut v = Vec::new();
        let left = (end - t).secs();
        for a in &self.actors {
            match a.thread.recv() {
                Reply::Step(s) if s > 0.0 => {
                    if s < 1.0 / TICKS_PER_SECOND as f64 || left / s > MAX_SUBSTEPS {
                        return Err(RunError::Actor {
                            actor: a.name.clone(),
                            time: t.secs(),
                            msg: format!(
                                "its stable step is {s:.3e} s, so the {left:.3e} s left to end_time would take about {:.1e} sub-steps (more than {MAX_SUBSTEPS:.0e}, or a step under the 1 fs tick); check its parameters: a mass, stiffness, speed or resolution out of range",
                                left / s
                            ),
                        });
                    }
                    v.push(s)
                }
                Reply::Step(s) => {
                    return Err(RunError::Unstable {
                        actor: a.name.clone(),
                        time: t.secs(),
                        reason: format!("reported a stable step of {s} s"),
                        retries: 0,
                        window: 0.0,
                    })
                }
                _ => {
                    return Err(self.fail(
                        &a.name,
                        t,
                        ActorError::Fatal("unexpected reply to stable_step".into()),
                    ))
                }
            }
        }
        Ok(v)
    }

    fn checkpoint(
        &self,
        clock: &Clock,
        frames: u64,
        out: &Option<PathBuf>,
        captured: &[(String, f64)],
    ) -> Result<Checkpoint, RunError> {
        let (snaps, cs) = self.snapshots(clock.t)?;
        let mut actors = Vec::new();
        for (a, s) in self.actors.iter().zip(snaps) {
            a.thread.send(Cmd::GetInputs);
            let inputs = match a.thread.recv() {
                Reply::Inputs(i) => i,
                _ => {
                    return Err(self.fail(
                        &a.name,
                        clock.t,
                        ActorError::Fatal("unexpected reply to inputs".into()),
                    ))
                }
            };
            let enc = postcard::to_stdvec(&inputs)
                .map_err(|e| OutputError(format!("encoding inputs: {e}")))?;
            actors.push((a.name.clone(), (*s).clone(), enc));
        }
        Ok(Checkpoint {
            scene_text: self.scene.text.clone(),
            scene_source: self.scene.source.clone(),
            overrides: self.scene.overrides.clone(),
            time: clock.t,
            windows: clock.windows,
            rejected: clock.rejected,
            frames,
            output: out.as_ref().map(|p| p.to_string_lossy().into_owned()),
            actors,
            couplers: self
                .couplers
                .iter()
                .map(|c| c.name.clone())
                .zip(cs)
                .collect(),
            captured: captured.to_vec(),
        })
    }

    fn resume_from(&mut self, ck: &Checkpoint) -> Result<(), RunError> {
        for (a, (name, snap, inputs)) in self.actors.iter().zip(&ck.actors) {
            if *name != a.name {
                return Err(RunError::Actor {
                    actor: a.name.clone(),
                    time: ck.time.secs(),
                    msg: format!("checkpoint holds `{name}` in its place"),
                });
            }
            a.thread.send(Cmd::Restore(Arc::new(snap.clone())));
            if let Reply::Done(Err(e)) = a.thread.recv() {
                return Err(self.fail(&a.name, ck.time, e));
            }
            let list: Vec<(String, Field)> = postcard::from_bytes(inputs)
                .map_err(|e| OutputError(format!("checkpoint inputs of `{name}`: {e}")))?;
            a.thread.send(Cmd::SetInputs(
                list.into_iter().map(|(p, f)| (p, Arc::new(f))).collect(),
            ));
            a.thread.recv();
        }
        for (c, (name, snap)) in self.couplers.iter_mut().zip(&ck.couplers) {
            if *name != c.name {
                return Err(RunError::Actor {
                    actor: c.name.clone(),
                    time: ck.time.secs(),
                    msg: format!("checkpoint holds `{name}` in its place"),
                });
            }
            c.coupler.restore(snap).map_err(|e| RunError::Actor {
                actor: c.name.clone(),
                time: ck.time.secs(),
                msg: e.to_string(),
            })?;
        }
        Ok(())
    }

    /// Runs the scene to its end (or to an interrupt / `stop_at`), writing output as it goes.
    pub fn run(mut self, opts: &RunOptions) -> Result<RunSummary, RunError> {
        let couplers: Vec<String> = self.couplers.iter().map(|c| c.name.clone()).collect();
        let who = |n: String| {
            if couplers.contains(&n) {
                format!("coupler `{n}`")
            } else {
                format!("actor `{n}`")
            }
        };
        self.run_inner(opts).map_err(|e| match e {
            RunError::Unstable {
                actor,
                time,
                reason,
                retries,
                window,
            } => RunError::Unstable {
                actor: who(actor),
                time,
                reason,
                retries,
                window,
            },
            RunError::Actor { actor, time, msg } => RunError::Actor {
                actor: who(actor),
                time,
                msg,
            },
            other => other,
        })
    }

    fn run_inner(&mut self, opts: &RunOptions) -> Result<RunSummary, RunError> {
        let wall0 = Instant::now();
        let sched = self.scene.schedule.clone();
        let end = Time::from_secs(sched.end_time);
        let max_w = Time(
            sched
                .max_window
                .map(Time::from_secs)
                .unwrap_or(end)
                .0
                .max(1),
        );
        let min_w = Time::from_secs(sched.min_window).max(Time(1));
        let interval = self
            .scene
            .output
            .interval
            .map(|i| Time::from_secs(i).max(Time(1)));
        let ck_interval = sched
            .checkpoint_interval
            .map(|i| Time::from_secs(i).max(Time(1)));
        let stop_at = opts
            .stop_at
            .map(Time::from_secs)
            .filter(|s| *s > Time::ZERO && *s < end);
        let mut fixed: Vec<Time> = sched
            .breakpoints
            .iter()
            .map(|b| Time::from_secs(*b))
            .collect();
        fixed.extend(
            self.scene
                .checks
                .iter()
                .filter_map(|c| c.at.map(Time::from_secs)),
        );
        fixed.extend(stop_at);
        fixed.push(end);
        fixed.sort();
        let next_multiple = |t: Time, step: Option<Time>| {
            step.map(|s| Time((t.0 / s.0 + 1).saturating_mul(s.0)))
                .unwrap_or(Time::MAX)
        };
        let landing = |t: Time| -> Time {
            let f = fixed.iter().copied().find(|x| *x > t).unwrap_or(end);
            f.min(next_multiple(t, interval))
                .min(next_multiple(t, ck_interval))
        };
        let is_multiple = |t: Time, step: Option<Time>| step.is_some_and(|s| t.0 % s.0 == 0);
        let ck_path = opts.checkpoint.clone().unwrap_or_else(|| {
            let base = opts
                .out
                .clone()
                .unwrap_or_else(|| PathBuf::from(format!("{}.h5", self.scene.name)));
            base.with_extension("ckpt.h5")
        });

        let mut clock = Clock {
            t: Time::ZERO,
            windows: 0,
            rejected: 0,
        };
        let mut captured: Vec<(String, f64)> = Vec::new();
        let root_attrs = [
            ("scene", self.scene.effective_text()),
            ("source", self.scene.source.clone()),
            ("seed", self.scene.seed.to_string()),
            ("grainflow_version", env!("CARGO_PKG_VERSION").to_string()),
        ];
        let mut file: Option<RunFile>;
        let mut out_wall = 0.0;
        let mut exch_wall = 0.0;
        let capture_checks =
            |sim: &Simulation, t: Time, end: Time, captured: &mut Vec<(String, f64)>| {
                for c in &sim.scene.checks {
                    let due = match c.at {
                        Some(at) => Time::from_secs(at) == t,
                        None => t == end,
                    };
                    if due {
                        let (key, comp) = split_component(&c.field);
                        let value = sim.published.get(key).and_then(|f| match (&f.data, comp) {
                            (FieldData::Scalar(x), None) => Some(*x),
                            (FieldData::Vector(v), Some(k)) => v.get(k).copied(),
                            _ => None,
                        });
                        if let Some(v) = value {
                            captured.retain(|(n, _)| *n != c.name);
                            captured.push((c.name.clone(), v));
                        }
                    }
                }
            };

        if let Some(rp) = &opts.resume {
            let ck = Checkpoint::read(rp)?;
            self.resume_from(&ck)?;
            clock = Clock {
                t: ck.time,
                windows: ck.windows,
                rejected: ck.rejected,
            };
            captured = ck.captured.clone();
            // Rebuild the latest published values (for checks and output) from the restored states.
            let t_ex = Instant::now();
            if let Some((a, r)) = self.publish(clock.t, true)? {
                return Err(RunError::Actor {
                    actor: a,
                    time: clock.t.secs(),
                    msg: r,
                });
            }
            exch_wall += t_ex.elapsed().as_secs_f64();
            file = match &opts.out {
                Some(p) if p.exists() => {
                    Some(RunFile::reopen(p, &self.out_fields, ck.frames as usize)?)
                }
                Some(p) => {
                    warn!(
                        "{} not found: writing the resumed frames to a new file",
                        p.display()
                    );
                    Some(RunFile::create(
                        p,
                        &root_attrs
                            .iter()
                            .map(|(k, v)| (*k, v.clone()))
                            .collect::<Vec<_>>(),
                        &self.out_fields,
                    )?)
                }
                None => None,
            };
            info!(t = clock.t.secs(), "resumed from {}", rp.display());
        } else {
            let t_ex = Instant::now();
            if let Some((a, r)) = self.exchange(Time::ZERO, true)? {
                return Err(RunError::Unstable {
                    actor: a,
                    time: 0.0,
                    reason: r,
                    retries: 0,
                    window: 0.0,
                });
            }
            self.deliver(Time::ZERO)?;
            exch_wall += t_ex.elapsed().as_secs_f64();
            file = match &opts.out {
                Some(p) => Some(RunFile::create(
                    p,
                    &root_attrs
                        .iter()
                        .map(|(k, v)| (*k, v.clone()))
                        .collect::<Vec<_>>(),
                    &self.out_fields,
                )?),
                None => None,
            };
            capture_checks(self, Time::ZERO, end, &mut captured);
            let t_o = Instant::now();
            self.write_frame(&mut file, Time::ZERO, 0)?;
            out_wall += t_o.elapsed().as_secs_f64();
        }

        let mut progress = Progress::new(opts.progress);
        let mut stopped_early = false;
        let mut ck_written = None;
        while clock.t < end {
            let steps = self.stable_steps(clock.t, end)?;
            let finite: Vec<f64> = steps
                .iter()
                .zip(&self.actors)
                .filter(|(s, a)| s.is_finite() && a.coupled)
                .map(|(s, _)| *s)
                .collect();
            let policy_s = match sched.window {
                WindowPolicy::Slowest => finite.iter().copied().fold(f64::NAN, f64::max),
                WindowPolicy::Fastest => finite.iter().copied().fold(f64::NAN, f64::min),
                WindowPolicy::Fixed => f64::NAN,
            };
            let coupler_s = self
                .couplers
                .iter()
                .map(|c| c.coupler.max_window())
                .fold(f64::INFINITY, f64::min);
            let mut w = max_w;
            if policy_s.is_finite() {
                w = w.min(Time::from_secs(policy_s).max(Time(1)));
            }
            if coupler_s.is_finite() {
                w = w.min(Time::from_secs(coupler_s).max(Time(1)));
            }
            let land = landing(clock.t);
            w = w.min(land - clock.t);
            debug!(target: "grainflow::scheduler", window = clock.windows, t = clock.t.secs(), proposed = ?steps, coupler_limit = coupler_s, chosen = w.secs(), "window chosen");
            let span = info_span!(
                "window",
                index = clock.windows,
                start = clock.t.secs(),
                len = w.secs()
            );
            let _g = span.clone().entered();
            let snaps = if sched.rollback {
                Some(self.snapshots(clock.t)?)
            } else {
                None
            };
            let mut retries = 0u32;
            loop {
                let t_end = clock.t + w;
                let full = is_multiple(t_end, interval)
                    || t_end == end
                    || self
                        .scene
                        .checks
                        .iter()
                        .any(|c| c.at.map(Time::from_secs) == Some(t_end));
                let r = self.attempt(clock.t, t_end, &span, full)?;
                match r {
                    Attempt::Ok => break,
                    Attempt::Unstable { actor, reason } => {
                        clock.rejected += 1;
                        let half = Time(w.0 / 2);
                        let Some((s, c)) = snaps
                            .as_ref()
                            .filter(|_| retries < sched.max_retries && half >= min_w)
                        else {
                            return Err(RunError::Unstable {
                                actor,
                                time: clock.t.secs(),
                                reason,
                                retries,
                                window: w.secs(),
                            });
                        };
                        debug!(target: "grainflow::scheduler", window = clock.windows, t = clock.t.secs(), rejected = w.secs(), retry = half.secs(), actor = %actor, reason = %reason, "window rejected; rolling back");
                        self.restore(clock.t, s, c)?;
                        retries += 1;
                        w = half;
                    }
                }
            }
            let t_ex = Instant::now();
            self.deliver(clock.t + w)?;
            exch_wall += t_ex.elapsed().as_secs_f64();
            clock.t = clock.t + w;
            clock.windows += 1;
            // `schedule.stop_when`: the run ends here, as if this were the end time.
            let converged = self.stop_condition_met();
            if converged && clock.t < end && !is_multiple(clock.t, interval) {
                // Output-only ports were not refreshed for this window: publish them now.
                if let Some((a, r)) = self.publish(clock.t, true)? {
                    return Err(RunError::Actor {
                        actor: a,
                        time: clock.t.secs(),
                        msg: r,
                    });
                }
            }
            let end_now = if converged { clock.t } else { end };
            capture_checks(self, clock.t, end_now, &mut captured);
            let t_o = Instant::now();
            if is_multiple(clock.t, interval) || clock.t == end_now {
                self.write_frame(&mut file, clock.t, clock.windows)?;
            }
            if converged && clock.t < end {
                info!(t = clock.t.secs(), "stop condition met: the run ends here");
                out_wall += t_o.elapsed().as_secs_f64();
                break;
            }
            let interrupted = opts
                .interrupt
                .as_ref()
                .is_some_and(|f| f.load(Ordering::SeqCst));
            let stop_here = interrupted || stop_at == Some(clock.t);
            if (is_multiple(clock.t, ck_interval) && clock.t < end) || stop_here {
                let frames = file.as_ref().map(|f| f.frames() as u64).unwrap_or(0);
                let ck = self.checkpoint(&clock, frames, &opts.out, &captured)?;
                ck.write(&ck_path)?;
                info!(
                    t = clock.t.secs(),
                    "checkpoint written to {}",
                    ck_path.display()
                );
                ck_written = Some(ck_path.clone());
            }
            out_wall += t_o.elapsed().as_secs_f64();
            progress.update(clock.t.secs(), sched.end_time);
            if stop_here {
                stopped_early = true;
                if interrupted {
                    warn!(
                        t = clock.t.secs(),
                        "interrupted: stopped after the current window"
                    );
                }
                break;
            }
        }
        progress.finish();

        let wall_s = wall0.elapsed().as_secs_f64();
        let checks = if stopped_early {
            Vec::new()
        } else {
            self.scene
                .checks
                .iter()
                .map(|c| {
                    let v = captured
                        .iter()
                        .find(|(n, _)| *n == c.name)
                        .map(|x| x.1)
                        .unwrap_or(f64::NAN);
                    CheckLine::new(&c.name, v, c.reference, c.tol, c.error, wall_s)
                })
                .collect()
        };
        let stats: Vec<ActorStats> = self.actors.iter().map(|a| a.stats.clone()).collect();
        if let Some(f) = &file {
            let rows: Vec<(String, f64, u64, u64)> = stats
                .iter()
                .map(|s| (s.name.clone(), s.wall_s, s.windows, s.substeps))
                .collect();
            f.write_timing(&rows, wall_s)?;
        }
        Ok(RunSummary {
            end_time: clock.t.secs(),
            windows: clock.windows,
            rejected: clock.rejected,
            frames: file.as_ref().map(|f| f.frames() as u64).unwrap_or(0),
            actors: stats,
            couplers: self.couplers.iter().map(|c| c.stats.clone()).collect(),
            exchange_wall_s: exch_wall + self.exchange_wall,
            output_wall_s: out_wall,
            wall_s,
            checks,
            checkpoint: ck_written,
            stopped_early,
            out: file.as_ref().map(|f| f.path().to_path_buf()),
        })
    }

    /// Whether `schedule.stop_when` holds for the latest published value of its field.
    fn stop_condition_met(&self) -> bool {
        let Some(c) = &self.scene.schedule.stop_when else {
            return false;
        };
        let Some(v) = self.published.get(&c.field).and_then(|f| f.as_scalar()) else {
            return false;
        };
        c.at_least.is_none_or(|lo| v >= lo) && c.at_most.is_none_or(|hi| v <= hi)
    }

    fn write_frame(&self, file: &mut Option<RunFile>, t: Time, step: u64) -> Result<(), RunError> {
        let Some(f) = file else { return Ok(()) };
        let _s = info_span!("output", t = t.secs()).entered();
        let mut vals = Vec::new();
        for of in &self.out_fields {
            match self.published.get(&of.key()) {
                Some(v) => vals.push(v.as_ref()),
                None => {
                    return Err(RunError::Output(OutputError(format!(
                        "field {} was not published",
                        of.key()
                    ))))
                }
            }
        }
        f.write_frame(t, step, &vals)?;
        Ok(())
    }
}

/// A progress line (simulated time, wall time, ETA) on stderr for runs longer than a few seconds.
struct Progress {
    on: bool,
    start: Instant,
    last: Instant,
    shown: bool,
}

impl Progress {
    fn new(on: bool) -> Progress {
        Progress {
            on,
            start: Instant::now(),
            last: Instant::now(),
            shown: false,
        }
    }

    fn update(&mut self, t: f64, end: f64) {
        if !self.on
            || self.start.elapsed().as_secs_f64() < 3.0
            || self.last.elapsed().as_secs_f64() < 0.5
        {
            return;
        }
        self.last = Instant::now();
        let wall = self.start.elapsed().as_secs_f64();
        let frac = (t / end).clamp(1e-9, 1.0);
        let eta = wall * (1.0 - frac) / frac;
        let bar = (frac * 30.0) as usize;
        eprint!(
            "\r[{}{}] t = {t:.4e} / {end:.4e} s  wall {wall:.1} s  ETA {eta:.1} s   ",
            "#".repeat(bar),
            ".".repeat(30 - bar)
        );
        self.shown = true;
    }

    fn finish(&mut self) {
        if self.shown {
            eprintln!();
        }
    }
}
