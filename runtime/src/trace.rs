//! Tracing set-up: human-readable logs on stderr and, on request, a Chrome-trace JSON file
//! (open it in Perfetto or chrome://tracing).
//!
//! Spans: `window` (scheduler thread; fields `index`, `start`, `len`), `advance` (one per actor and
//! window, on the actor's thread, child of its window), `substep` (trace level, inside solvers),
//! `exchange` and `output`. Scheduler events (`window chosen` with the proposed steps, `window
//! rejected; rolling back`) are at debug level under the target `grainflow::scheduler`.

use tracing_subscriber::layer::SubscriberExt;
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::{EnvFilter, Layer};

/// Keeps the Chrome-trace writer alive; dropping it flushes the file.
pub struct TraceGuard {
    _chrome: Option<tracing_chrome::FlushGuard>,
}

/// Installs the global subscriber. `log` is an env-filter directive (e.g. `info`,
/// `grainflow::scheduler=debug`); `RUST_LOG` overrides it. `chrome` writes a trace file with
/// spans down to `chrome_level` (`info` by default; `trace` adds every sub-step).
pub fn init(log: &str, chrome: Option<&std::path::Path>, chrome_level: &str) -> TraceGuard {
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(log));
    let fmt = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_target(false)
        .with_filter(filter);
    let (chrome_layer, guard) = match chrome {
        Some(p) => {
            let (layer, guard) = tracing_chrome::ChromeLayerBuilder::new()
                .file(p)
                .include_args(true)
                .trace_style(tracing_chrome::TraceStyle::Threaded)
                .build();
            let lvl = EnvFilter::new(chrome_level);
            (Some(layer.with_filter(lvl)), Some(guard))
        }
        None => (None, None),
    };
    let _ = tracing_subscriber::registry()
        .with(fmt)
        .with(chrome_layer)
        .try_init();
    TraceGuard { _chrome: guard }
}
