# The two commands of the README: `make reproduce` and `make test`.
.PHONY: setup reproduce test lint bench embedded

setup:
	@tools/setup.sh

## The main job: the paper's experiment at a quick default, results in results/.
reproduce: setup
	cargo run --release -p sim --bin experiment -- --out results

## Every test: unit and integration tests, the C/C++ checks, the embedded
## build, formatting and lints.
test: setup lint embedded
	cargo test --workspace --release

lint:
	cargo fmt --all -- --check
	cargo clippy --workspace --all-targets -- -D warnings

embedded:
	cd tests/embedded && cargo run --release

bench: setup
	cargo run --release -p bench
