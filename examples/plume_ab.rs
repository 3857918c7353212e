//! A/B check of the coupled plume (`rocket_plume_coarse`): runs it to `END` seconds (argument,
//! 0.01 by default) with an output every millisecond and prints the wall time, the windows and
//! a hash of the bits of every frame's gas and sand particles (positions, velocities), gas
//! pressures and the crater and balance series. Two builds that give the same hash gave the
//! same run, bit for bit; compare the wall times of runs made side by side.
//!
//! `cargo run --release --example plume_ab -- [END]` (`RAYON_NUM_THREADS` sets the threads;
//! `PLUME_AB_OVERRIDES="actors[0].params.sort_every=50"` adds scene overrides).
use grainflow::suites::gas::{read_rows, run_text, PLUME_COARSE};
use std::hash::{Hash, Hasher};
use std::time::Instant;

const DATASETS: [&str; 12] = [
    "time",
    "gas/particles/position",
    "gas/particles/velocity",
    "gas/pressure/value",
    "sand/particles/position",
    "sand/particles/velocity",
    "gas/probe_pressure",
    "gas/mass_in",
    "gas/mass_out",
    "crater/crater_depth",
    "crater/eroded_mass",
    "drag/min_porosity",
];

fn main() -> Result<(), String> {
    let end: f64 = match std::env::args().nth(1) {
        Some(s) => s.parse().map_err(|e| format!("END: {e}"))?,
        None => 0.01,
    };
    let out = grainflow::suites::scratch_dir("plume_ab").join("plume_ab.h5");
    let mut overrides = vec![
        format!("schedule.end_time={end}"),
        "output.interval=1.0e-3".to_string(),
        "output.pictures=null".to_string(),
    ];
    // `PLUME_AB_OVERRIDES="a=1;b=2"`: more scene overrides (an A/B of a parameter)
    if let Ok(extra) = std::env::var("PLUME_AB_OVERRIDES") {
        overrides.extend(extra.split(';').filter(|o| !o.is_empty()).map(String::from));
    }
    let t0 = Instant::now();
    let s = run_text(PLUME_COARSE, "rocket_plume_coarse", &overrides, Some(&out))?;
    let wall = t0.elapsed().as_secs_f64();
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for name in DATASETS {
        for row in read_rows(&out, name)? {
            for v in row {
                v.to_bits().hash(&mut h);
            }
        }
    }
    let sub = |n: &str| {
        s.actors
            .iter()
            .find(|a| a.name == n)
            .map_or(0, |a| a.substeps)
    };
    println!(
        "plume_ab end={end} windows={} gas_substeps={} sand_substeps={} wall_s={wall:.3} hash {:016x}",
        s.windows,
        sub("gas"),
        sub("sand"),
        h.finish()
    );
    Ok(())
}
