//! Prints the GEM validation lines: `cargo run --release -p grainflow-gem --example gem_validate [quick]`.
fn main() {
    let quick = std::env::args().nth(1).is_some_and(|a| a == "quick");
    let lines = grainflow_gem::validation(quick);
    let failed = lines.iter().filter(|l| !l.pass).count();
    for l in &lines {
        println!("{l}");
    }
    if failed > 0 {
        eprintln!("{failed} check(s) failed");
        std::process::exit(1);
    }
}
