//! Check 4 runs one series at a time (issue 4): `collapse_scaling <grit|glass> <beta 0|1>
//! <t_max s> <width in dx> <a> [<a> ...]` runs the gated columns of [`gated_column`] of each
//! aspect ratio, the periodic width (y) set to `width` Δx (the check's 8, or down to 6: a
//! periodic axis needs more than 5.3 Δx), to rest (or `t_max`), prints `L`, `H`, the kinetic energy density and the wall time of each, then
//! the eq. (5.32) fits `H0/H = λ1 a^α1`, `(L − L0)/L0 = λ2 a^α2` over the series.
use grainflow_sph::collapse::{gated_column, power_law, run_collapse, Material};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let material = match args.first().map(String::as_str) {
        Some("glass") => Material::Glass,
        _ => Material::Grit,
    };
    let beta = args.get(1).is_some_and(|b| b == "1");
    let t_max: f64 = args.get(2).and_then(|t| t.parse().ok()).unwrap_or(3.0);
    let width: usize = args.get(3).and_then(|t| t.parse().ok()).unwrap_or(8);
    let l0 = material.l0();
    let (mut av, mut hr, mut lr) = (Vec::new(), Vec::new(), Vec::new());
    for a in args.iter().skip(4).filter_map(|a| a.parse::<usize>().ok()) {
        let mut p = gated_column(material, a as f64, beta, 3 + 2 * a);
        let w = p.box_lo[1] + width as f64 * p.dx;
        p.box_hi[1] = w;
        p.block_hi[1] = w;
        let h0 = p.block_hi[2];
        match run_collapse(p, t_max) {
            Ok(c) => {
                println!(
                    "{material:?} beta {beta} a {a}: H0 {h0:.3} L {:.4} H {:.4} (L-L0)/L0 {:.3} H0/H {:.3} KE {:.2e} J/m3 steps {} wall {:.0} s",
                    c.runout,
                    c.height,
                    (c.runout - l0) / l0,
                    h0 / c.height,
                    c.ke_density,
                    c.steps,
                    c.wall_s
                );
                av.push(h0 / l0);
                hr.push(h0 / c.height);
                lr.push((c.runout - l0) / l0);
            }
            Err(e) => println!("{material:?} beta {beta} a {a}: error {e}"),
        }
    }
    if let (Some(h), Some(l)) = (power_law(&av, &hr), power_law(&av, &lr)) {
        println!(
            "{material:?} beta {beta}: lambda1 {:.3} alpha1 {:.3}, lambda2 {:.3} alpha2 {:.3} over a = {av:?}",
            h.0, h.1, l.0, l.1
        );
    }
}
