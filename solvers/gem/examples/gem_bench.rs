//! Prints the GEM bench lines: `cargo run --release -p grainflow-gem --example gem_bench [N...]`
//! (2D; set `GEM_BENCH_3D=1` for 3D packings).
fn main() {
    let sizes: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let sizes = if sizes.is_empty() {
        vec![1000, 10000]
    } else {
        sizes
    };
    let three_d = std::env::var("GEM_BENCH_3D").is_ok();
    let lines = if three_d {
        grainflow_gem::bench_3d(&sizes)
    } else {
        grainflow_gem::bench(&sizes)
    };
    for l in lines {
        println!("{l}");
    }
}
