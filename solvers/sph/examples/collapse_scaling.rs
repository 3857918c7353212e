//! Check 4 runs one series at a time (issue 4): `collapse_scaling <grit|glass> <beta 0|1>
//! <t_max s> <width in dx> <a> [<a> ...]` runs the gated columns of [`gated_column`] of each
//! aspect ratio, the periodic width (y) set to `width` Δx (the check's 8, or down to 6: a
//! periodic axis needs more than 5.3 Δx), to rest (or `t_max`), prints `L`, `H`, the kinetic energy density and the wall time of each, then
//! the eq. (5.32) fits `H0/H = λ1 a^α1`, `(L − L0)/L0 = λ2 a^α2` over the series. The model:
//! `SPH_MODEL=layer_weight` runs [`grainflow_sph::validation::layer_weight_model`] (as checks 2
//! and 5), anything else or unset the elastic model of `gated_column` (Shepard density).
use grainflow_sph::collapse::{run_series, CollapseModel, Material};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let material = match args.first().map(String::as_str) {
        Some("glass") => Material::Glass,
        _ => Material::Grit,
    };
    let beta = args.get(1).is_some_and(|b| b == "1");
    let t_max: f64 = args.get(2).and_then(|t| t.parse().ok()).unwrap_or(3.0);
    let width: usize = args.get(3).and_then(|t| t.parse().ok()).unwrap_or(8);
    let ratios: Vec<usize> = args.iter().skip(4).filter_map(|a| a.parse().ok()).collect();
    let model = match std::env::var("SPH_MODEL").as_deref() {
        Ok("layer_weight") => CollapseModel::LayerWeight,
        _ => CollapseModel::Elastic,
    };
    println!("{material:?} beta {beta} model {model:?}");
    let series = run_series(
        material,
        beta,
        model,
        t_max,
        &ratios,
        Some(width),
        |a, r| {
            match r {
            Ok(c) => println!(
            "{material:?} beta {beta} a {a}: L {:.4} (front {:.4}, {} detached) H {:.4} KE {:.2e} J/m3 steps {} wall {:.0} s",
            c.runout, c.front, c.detached, c.height, c.ke_density, c.steps, c.wall_s
        ),
            Err(e) => println!("{material:?} beta {beta} a {a}: error {e}"),
        }
        },
    );
    for ((a, h), l) in series.a.iter().zip(&series.h_ratio).zip(&series.l_ratio) {
        println!("{material:?} beta {beta} a {a:.2}: (L-L0)/L0 {l:.3} H0/H {h:.3}");
    }
    if let Some((h, l)) = series.fit() {
        println!(
            "{material:?} beta {beta}: lambda1 {:.3} alpha1 {:.3}, lambda2 {:.3} alpha2 {:.3} over a = {:?}",
            h.0, h.1, l.0, l.1, series.a
        );
    }
}
