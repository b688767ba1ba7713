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

## The bare-metal check: the ffi static library built for a Cortex-M4F
## (no_std, no allocator, opt-level z) and the programs of tests/embedded
## linked against it and the core, run under QEMU; the host prints their
## sizes and the bytes of the reference configurations, checks that they
## computed the same bits as the host, and continues on the host from the
## checkpoint the Cortex-M4F wrote.
EMBEDDED_TARGET := thumbv7em-none-eabihf
EMBEDDED_BIN := tests/embedded/target/$(EMBEDDED_TARGET)/release
EMBEDDED_RUN := tests/embedded/target/run
# Runs program $(1) on QEMU's mps2-an386, a Cortex-M4F board that maps the
# memory of memory.x; its semihosting output goes to $(1).out.
qemu = cd $(EMBEDDED_RUN) && timeout 900 qemu-system-arm -M mps2-an386 -nographic \
	-monitor none -chardev file,id=out,path=$(1).out \
	-semihosting-config enable=on,target=native,chardev=out \
	-kernel ../$(EMBEDDED_TARGET)/release/$(1)

embedded: setup
	cargo clippy -p aces-ffi --target $(EMBEDDED_TARGET) --no-default-features -- -D warnings
	cd tests/embedded && cargo fmt --check && cargo clippy --release -- -D warnings
	CARGO_PROFILE_RELEASE_OPT_LEVEL=z cargo rustc --release -p aces-ffi --lib \
		--target $(EMBEDDED_TARGET) --no-default-features --crate-type staticlib
	cd tests/embedded && cargo build --release
	mkdir -p $(EMBEDDED_RUN)
	$(call qemu,gp)
	$(call qemu,ffi)
	cargo run --release -p aces-ffi --example embedded_report -- \
		--gp $(EMBEDDED_RUN)/gp.out \
		--ffi $(EMBEDDED_RUN)/ffi.out $(EMBEDDED_RUN)/aces-embedded.ckpt \
		$(EMBEDDED_BIN)/gp $(EMBEDDED_BIN)/ffi

bench: setup
	cargo run --release -p bench
