#!/usr/bin/env bash
# Installs what `make fuzz` and `make miri` need (a nightly toolchain with
# Miri, cargo-fuzz) and nothing when it is there already. Separate from
# tools/setup.sh so the stable build never waits for nightly.
#
# Usage: tools/nightly-setup.sh fuzz|miri
set -euo pipefail

rustup toolchain list | grep -q '^nightly-' || rustup toolchain install nightly --profile minimal

case "${1:-}" in
  fuzz)
    # cargo-fuzz drives libFuzzer through the nightly compiler's sanitizer
    # coverage; the binary is a stable cargo subcommand.
    cargo fuzz --version >/dev/null 2>&1 || cargo install cargo-fuzz --locked
    ;;
  miri)
    for component in miri rust-src; do
      rustup component list --installed --toolchain nightly | grep -q "^$component" \
        || rustup component add --toolchain nightly "$component"
    done
    # Builds Miri's standard library once (a no-op when it is built).
    cargo +nightly miri setup
    ;;
  *)
    echo "usage: $0 fuzz|miri" >&2
    exit 2
    ;;
esac
