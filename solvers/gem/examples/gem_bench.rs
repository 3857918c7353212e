//! Prints the GEM bench lines: `cargo run --release -p grainflow-gem --example gem_bench [N...]`.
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
    for l in grainflow_gem::bench(&sizes) {
        println!("{l}");
    }
}
