fn main() {
    std::process::exit(grainflow::cli::main());
}
