# The README's two commands: `make run` (the embedded default coupled scene) and `make test`.
# Both install what they need first (scripts/setup.sh: Debian's libhdf5-dev).
.PHONY: setup run test validate bench

setup:
	@bash scripts/setup.sh

run: setup
	cargo run --release -- run $(ARGS)

test: setup
	cargo fmt --all -- --check
	cargo clippy --release --workspace --all-targets -- -D warnings
	cargo clippy --release --no-default-features --features dem -- -D warnings
	cargo test --release --workspace
	# the DEM's block-timing build (dem_profile's per-block times) stays compiled and tested
	cargo clippy --release -p grainflow-dem --all-targets --features block-timing -- -D warnings
	cargo test --release -p grainflow-dem --features block-timing --lib timing

validate: setup
	cargo run --release -- validate $(ARGS)

bench: setup
	cargo run --release -- bench $(ARGS)
