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

## The bare-metal check: the programs of tests/embedded built for a
## Cortex-M4F and run under QEMU; the host prints their sizes and checks
## that they computed the same bits as the host.
EMBEDDED_TARGET := thumbv7em-none-eabihf
EMBEDDED_BIN := tests/embedded/target/$(EMBEDDED_TARGET)/release
EMBEDDED_RUN := tests/embedded/target/run
# Runs program $(1) on QEMU's netduinoplus2, an STM32F405 (Cortex-M4F, flash
# at 0x08000000) as memory.x describes; its semihosting output goes to $(1).out.
qemu = cd $(EMBEDDED_RUN) && timeout 900 qemu-system-arm -M netduinoplus2 -nographic \
	-monitor none -chardev file,id=out,path=$(1).out \
	-semihosting-config enable=on,target=native,chardev=out \
	-kernel ../$(EMBEDDED_TARGET)/release/$(1)

embedded: setup
	cd tests/embedded && cargo fmt --check && cargo clippy --release -- -D warnings
	cd tests/embedded && cargo build --release
	mkdir -p $(EMBEDDED_RUN)
	$(call qemu,gp)
	cargo run --release -p aces-ffi --example embedded_report -- \
		--gp $(EMBEDDED_RUN)/gp.out $(EMBEDDED_BIN)/gp

bench: setup
	cargo run --release -p bench
