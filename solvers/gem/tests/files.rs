//! Issue 5 validation 6: a frame exported to the CSV schema and read back gives the same forces
//! as the in-process one (bit for bit: the numbers round-trip exactly); bad files get located
//! errors.

use grainflow_gem::csv::{read_csv, write_csv};
use grainflow_gem::*;

#[test]
fn csv_round_trip_gives_identical_forces() {
    let top = [(3u32, [false, true, false])];
    let case = scenes::disordered_static(Dim::Two, [8, 6, 1], 2e-3, 0.3, 100.0, 1, &top).unwrap();
    let mut m = case.measurement.clone();
    for p in &mut m.particles {
        p.angular_momentum_rate = [0.0; 3]; // not part of the schema (round-off here)
    }
    let dir = std::env::temp_dir().join(format!("gem_csv_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (pp, cp, bp) = (
        dir.join("particles.csv"),
        dir.join("contacts.csv"),
        dir.join("boundary.csv"),
    );
    write_csv(&m, &pp, &cp, Some(&bp)).unwrap();
    let back = read_csv(Dim::Two, &pp, &cp, Some(&bp)).unwrap();
    assert_eq!(back, m);
    let opts = Options::new(Formulation::Static, case.friction);
    let a = infer(&m, &opts).unwrap();
    let b = infer(&back, &opts).unwrap();
    assert_eq!(a.status, Status::Solved);
    let diff = a
        .forces
        .iter()
        .zip(&b.forces)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    println!(
        "max |Δf| = {diff:e}, eq2.15 error {:.3e}",
        relative_error(&b.forces, &case.truth)
    );
    assert_eq!(diff, 0.0);
    // A located error: a non-numeric field on the contacts file's third line.
    let text = std::fs::read_to_string(&cp).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[2] = lines[2].replacen(",", ",x", 3);
    std::fs::write(&cp, lines.join("\n")).unwrap();
    let err = read_csv(Dim::Two, &pp, &cp, None).unwrap_err();
    println!("{err}");
    assert_eq!(err.line, 3);
    std::fs::remove_dir_all(&dir).ok();
}
