# The two commands of the README: `make reproduce` and `make test`.
.PHONY: setup setup-selftest reproduce test lint bench bench-inner embedded install \
	install-check package-check msrv fuzz miri panic-check

# Cargo's own answer for where each workspace builds, so CARGO_TARGET_DIR
# (or a build.target-dir setting) is honoured.
target_dir = $(shell cd $(1) && cargo metadata --format-version 1 --no-deps \
	| python3 -c 'import json, sys; print(json.load(sys.stdin)["target_directory"])')

setup:
	@tools/setup.sh

## The main job: the paper's experiment at a quick default, results in results/.
reproduce: setup
	cargo run --release -p sim --bin experiment -- --out results

## Every test: unit and integration tests (release, then the core's and the
## ffi's again in debug so that overflow checks run: the core alone first,
## without the `std` feature the ffi turns on, as a contributor's `cargo
## test -p aces-bo` and the bare-metal build see it), the C/C++ checks, the
## embedded build, formatting, lints, the opt-in set-up self-test, the
## installed library used through pkg-config and CMake, the crates packaged
## for crates.io, the declared minimum Rust version, Miri and the no-panic
## link check of the bare-metal library.
test: setup lint embedded setup-selftest install-check package-check msrv miri panic-check
	cargo test --workspace --release
	cargo test -p aces-bo --profile checked
	cargo test -p aces-bo -p aces-bo-ffi --profile checked

## Proves tools/setup.sh on this machine by removing the packages it installs
## and running it again; only as root with ACES_SETUP_SELFTEST=1 (it
## uninstalls system packages), otherwise it says so and does nothing.
setup-selftest:
	@tools/setup-selftest.sh

lint:
	cargo fmt --all -- --check
	cargo clippy --workspace --all-targets -- -D warnings

## The bare-metal check: the ffi static library built for a Cortex-M4F
## (no_std, no allocator, opt-level z) and the programs of tests/embedded
## linked against it and the core, run under QEMU; the host prints their
## sizes and the bytes of the reference configurations, checks that they
## computed the same bits as the host, and continues on the host from the
## checkpoint the Cortex-M4F wrote; then the same for a Cortex-M7 with its
## double-precision FPU.
EMBEDDED_TARGET := thumbv7em-none-eabihf
EMBEDDED_LIB = $(call target_dir,.)/$(EMBEDDED_TARGET)/release
EMBEDDED_BIN = $(call target_dir,tests/embedded)/$(EMBEDDED_TARGET)/release
EMBEDDED_RUN = $(call target_dir,tests/embedded)/run
# Runs program $(2) of directory $(3) on QEMU board $(1) in directory $(4),
# with extra QEMU flags $(5); its semihosting output goes to $(2).out.
# With -icount shift=0 the emulated clock advances one nanosecond per
# executed instruction, so the `count` program's timer counts instructions.
qemu_run = cd $(4) && timeout 900 qemu-system-arm -M $(1) -nographic \
	-monitor none $(5) -chardev file,id=out,path=$(2).out \
	-semihosting-config enable=on,target=native,chardev=out \
	-kernel $(3)/$(2)

# The Cortex-M4F programs on QEMU's mps2-an386, a Cortex-M4F board that maps
# the memory of memory.x.
qemu_m4f = $(call qemu_run,mps2-an386,$(1),$(EMBEDDED_BIN),$(EMBEDDED_RUN),$(2))

# The same programs built for a Cortex-M7 with its double-precision FPU
# (the same target, LLVM's cortex-m7 CPU: f64 in hardware) in their own
# target directories, run on QEMU's mps2-an500 (a Cortex-M7 board with the
# AN386's memory map and timers).
M7_FLAGS := --config 'target.$(EMBEDDED_TARGET).rustflags=["-C", "target-cpu=cortex-m7"]'
M7_LIB = $(call target_dir,.)/cortex-m7/$(EMBEDDED_TARGET)/release
M7_BIN = $(call target_dir,.)/cortex-m7-programs/$(EMBEDDED_TARGET)/release
M7_RUN = $(EMBEDDED_RUN)/cortex-m7
qemu_m7 = $(call qemu_run,mps2-an500,$(1),$(M7_BIN),$(M7_RUN),$(2))

embedded: setup
	cargo clippy -p aces-bo-ffi --target $(EMBEDDED_TARGET) --no-default-features -- -D warnings
	cd tests/embedded && cargo fmt --check && ACES_FFI_LIB_DIR=$(EMBEDDED_LIB) cargo clippy --release -- -D warnings
	CARGO_PROFILE_RELEASE_OPT_LEVEL=z cargo rustc --release -p aces-bo-ffi --lib \
		--target $(EMBEDDED_TARGET) --no-default-features --crate-type staticlib
	cd tests/embedded && ACES_FFI_LIB_DIR=$(EMBEDDED_LIB) cargo build --release
	mkdir -p $(EMBEDDED_RUN)
	$(call qemu_m4f,gp)
	$(call qemu_m4f,ffi)
	$(call qemu_m4f,count,-icount shift=0)
	cargo run --release -p aces-bo-ffi --example embedded_report -- --part cortex-m4f \
		--gp $(EMBEDDED_RUN)/gp.out \
		--ffi $(EMBEDDED_RUN)/ffi.out $(EMBEDDED_RUN)/aces-embedded.ckpt \
		--count $(EMBEDDED_RUN)/count.out \
		$(EMBEDDED_BIN)/gp $(EMBEDDED_BIN)/ffi $(EMBEDDED_BIN)/count
	CARGO_PROFILE_RELEASE_OPT_LEVEL=z cargo rustc --release -p aces-bo-ffi --lib $(M7_FLAGS) \
		--target $(EMBEDDED_TARGET) --no-default-features --crate-type staticlib \
		--target-dir $(call target_dir,.)/cortex-m7
	cd tests/embedded && ACES_FFI_LIB_DIR=$(M7_LIB) cargo build --release $(M7_FLAGS) \
		--target-dir $(call target_dir,.)/cortex-m7-programs
	mkdir -p $(M7_RUN)
	$(call qemu_m7,gp)
	$(call qemu_m7,ffi)
	$(call qemu_m7,count,-icount shift=0)
	cargo run --release -p aces-bo-ffi --example embedded_report -- --part cortex-m7 \
		--gp $(M7_RUN)/gp.out --ffi $(M7_RUN)/ffi.out $(M7_RUN)/aces-embedded.ckpt \
		--count $(M7_RUN)/count.out $(M7_BIN)/gp $(M7_BIN)/ffi $(M7_BIN)/count

bench: setup
	cargo run --release -p bench

## The fuzz targets of fuzz/ (checkpoint loading, configuration validation,
## random call sequences against a shadow model, the same calls on one
## thread and on several), FUZZ_SECONDS each (60)
## from the committed seed corpus; nightly and cargo-fuzz are installed by
## tools/nightly-setup.sh when missing.
fuzz:
	@tools/fuzz.sh

## Miri (nightly; tools/nightly-setup.sh installs it) on the ffi's unit
## tests, which drive every unsafe path of the C ABI without a C compiler
## (the C checks under ffi/tests need one), and on the core's byte-level
## tests (the core forbids unsafe code; the rest is too slow under Miri).
## Miri cannot run libm's x86 assembly: its software square root is used
## instead (also correctly rounded, so the same bits).
MIRI = cargo +nightly miri test --lib --features libm/force-soft-floats
MIRI_CORE_TESTS := bounds:: checkpoint::tests::crc32 checkpoint::tests::layout \
	checkpoint::tests::written checkpoint::tests::writing checkpoint::tests::reading \
	checkpoint::tests::trailing linalg::tests::short_buffers linalg::tests::a_ladder
## The no-panic check of the bare-metal library at opt-level z (as `make
## embedded` builds it), s and 3 (the README's command) (tools/panic-check.sh):
## a link with every aces_* as a root whose panic handler references an
## undefined symbol, so any reachable panic fails it; the panic branches the
## link keeps are listed by function and source line.
panic-check:
	@tools/panic-check.sh

miri:
	@tools/nightly-setup.sh miri
	MIRIFLAGS=-Zmiri-strict-provenance $(MIRI) -p aces-bo-ffi
	$(MIRI) -p aces-bo -- $(MIRI_CORE_TESTS)

## The inner search's quality on recorded states against a 180-run search,
## over a grid of restarts and budgets (minutes; `bench` prints the
## paper's and the recommended search only).
bench-inner: setup
	cargo run --release -p bench -- inner

## The C library: libaces.a, libaces.so.X.Y.Z with its SONAME links,
## aces.h and aces.hpp, pkg-config's aces.pc and the CMake package
## (aces::aces) under PREFIX; LIBDIR relative to it (lib/x86_64-linux-gnu
## for Debian's layout); DESTDIR stages. tools/install.sh says what it writes.
PREFIX ?= /usr/local
LIBDIR ?= lib
RELEASE_DIR = $(call target_dir,.)/release
install:
	cargo build --release -p aces-bo-ffi
	PREFIX='$(PREFIX)' LIBDIR='$(LIBDIR)' DESTDIR='$(DESTDIR)' tools/install.sh '$(RELEASE_DIR)'

## Installs into a temporary DESTDIR, asserts the tree and the SONAME, and
## builds and runs tests/install/consumer.c through pkg-config and CMake.
install-check: setup
	cargo build --release -p aces-bo-ffi
	tools/install-check.sh '$(RELEASE_DIR)'

## The two published crates packaged and verified together (the ffi's
## dependency on aces-bo resolves to the local package, not crates.io).
## cargo verifies aces-bo-ffi against the packaged aces-bo through a local
## registry whose crates it extracts under the cargo home once per version:
## a second run at the same version would build the first run's sources, so
## those extractions (the local registries' directories start with '-') go.
## Cargo also treats a registry crate's build as fresh whatever its sources,
## so the verification builds in a target directory of its own, emptied
## first.
PACKAGE_TARGET = $(call target_dir,.)/package-check
package-check:
	rm -rf "$${CARGO_HOME:-$$HOME/.cargo}"/registry/src/-*/aces-bo-* $(PACKAGE_TARGET)
	CARGO_TARGET_DIR=$(PACKAGE_TARGET) cargo package -p aces-bo -p aces-bo-ffi --allow-dirty

## The declared rust-version (Cargo.toml; x.y means x.y.0) builds both
## published crates, hosted and bare-metal.
MSRV = $(shell cargo metadata --format-version 1 --no-deps | python3 -c 'import json, sys; \
	v = [p["rust_version"] for p in json.load(sys.stdin)["packages"] if p["name"] == "aces-bo"][0]; \
	print(v if v.count(".") == 2 else v + ".0")')
msrv:
	rustup toolchain list | grep -q '^$(MSRV)-' || rustup toolchain install $(MSRV) --profile minimal
	rustup target list --installed --toolchain $(MSRV) | grep -qx $(EMBEDDED_TARGET) \
		|| rustup target add $(EMBEDDED_TARGET) --toolchain $(MSRV)
	cargo +$(MSRV) check -p aces-bo -p aces-bo-ffi
	cargo +$(MSRV) check -p aces-bo-ffi --target $(EMBEDDED_TARGET) --no-default-features
