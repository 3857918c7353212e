//! Per-λ path (equality KKT, active set, interior point) and time of a 20-value Tikhonov sweep on
//! a 2D bench packing (wall and thread CPU time): `cargo run --release -p grainflow-gem --example sweep_probe [N]`.
use grainflow_gem::*;
use std::time::Instant;
fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(1000);
    let nx = (n as f64).sqrt().round() as usize;
    let case = scenes::random_lattice(
        Dim::Two,
        [nx, n.div_ceil(nx), 1],
        2e-3,
        1000.0,
        100.0,
        0.5,
        1,
    );
    let topts = Options::new(
        Formulation::Tikhonov {
            lambda: 1e-5,
            form: NormForm::Squared,
        },
        case.friction,
    );
    let t0 = Instant::now();
    let mut s = Session::new(&case.measurement, &topts).unwrap();
    println!("session {:.3}", t0.elapsed().as_secs_f64());
    let cpu = || -> f64 {
        std::fs::read_to_string("/proc/thread-self/schedstat")
            .ok()
            .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
            .map_or(f64::NAN, |ns| ns * 1e-9)
    };
    for lam in log_space(1e-5, 1e-2, 20) {
        let t = Instant::now();
        let c = cpu();
        s.set_lambda(lam).unwrap();
        let r = s.solve();
        println!(
            "λ {lam:.2e} {:?} {:?} it {} {:.3}s (cpu {:.3}s) viol {:.2e}",
            r.status,
            r.method,
            r.iterations,
            t.elapsed().as_secs_f64(),
            cpu() - c,
            r.constraint_violation
        );
    }
    println!("total {:.3}", t0.elapsed().as_secs_f64());
}
