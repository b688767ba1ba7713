#!/usr/bin/env bash
# `make fuzz`: every cargo-fuzz target of fuzz/ for FUZZ_SECONDS each (60 by
# default), from the committed seed corpus fuzz/corpus/<target> (read only:
# new inputs go under fuzz/target/corpus). A crash, a failed assertion or
# an input slower than 30 s (a hang) stops it with the input saved under
# fuzz/artifacts/<target>; the summary gives executions per second.
set -euo pipefail
cd "$(dirname "$0")/.."
tools/nightly-setup.sh fuzz
seconds=${FUZZ_SECONDS:-60}
targets=(checkpoint_load config_validate call_sequence thread_counts)
cd fuzz
cargo fmt --check
cargo clippy --all-targets -- -D warnings
# The seed corpus is what its generator writes.
cargo test --lib
cargo +nightly fuzz build -O
summary=()
for t in "${targets[@]}"; do
  mkdir -p "target/corpus/$t"
  log="target/corpus/$t.log"
  set +e
  cargo +nightly fuzz run -O "$t" "target/corpus/$t" "corpus/$t" -- \
    -max_total_time="$seconds" -timeout=30 -print_funcs=0 -print_final_stats=1 2>&1 | tee "$log" \
    | grep -v '^#[0-9]\|Uses:'
  status=${PIPESTATUS[0]}
  set -e
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log")
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log")
  if [ "$status" -ne 0 ]; then
    echo "fuzz: $t failed (exit $status); see fuzz/artifacts/$t" >&2
    exit 1
  fi
  summary+=("$t: $runs executions in ${seconds} s, $rate per second")
done
printf 'fuzz: %s\n' "${summary[@]}"
