#!/usr/bin/env bash
# The no-panic check of the bare-metal library (`make panic-check`): for
# opt-level z (as `make embedded` builds it), s and 3, builds the thumbv7em
# static library with `--cfg aces_panic_never` (its panic handler calls a
# symbol nothing defines), links it with every exported aces_* function as
# a root and --gc-sections, and
#  - counts the branches to panic functions that the link keeps, by calling
#    function (disassembly by llvm-objdump from rustup's llvm-tools);
#  - fails when the strict link fails, that is when a panic is reachable.
# Usage: tools/panic-check.sh [opt-level...]   (default: z s 3)
set -euo pipefail
cd "$(dirname "$0")/.."
tools/setup.sh
target=thumbv7em-none-eabihf
sysroot=$(rustc --print sysroot)
host=$(rustc -vV | sed -n 's/^host: //p')
bin="$sysroot/lib/rustlib/$host/bin"
root=$(cargo metadata --format-version 1 --no-deps \
  | python3 -c 'import json, sys; print(json.load(sys.stdin)["target_directory"])')/panic-check
levels=("$@")
[ ${#levels[@]} -gt 0 ] || levels=(z s 3)
failed=()
for opt in "${levels[@]}"; do
  dir="$root/opt-$opt"
  # Line tables only, for the sites by source line; the code is the same.
  RUSTFLAGS="--cfg aces_panic_never" CARGO_TARGET_DIR="$dir" CARGO_PROFILE_RELEASE_OPT_LEVEL="$opt" \
    CARGO_PROFILE_RELEASE_DEBUG=line-tables-only \
    cargo rustc --quiet --release -p aces-bo-ffi --lib --target "$target" --no-default-features \
    --crate-type staticlib
  lib="$dir/$target/release/libaces.a"
  roots=()
  while read -r sym; do roots+=("--undefined=$sym"); done < <(
    "$bin/llvm-nm" --defined-only --extern-only "$lib" 2>/dev/null \
      | awk '$2 == "T" && $3 ~ /^aces_/ { print $3 }' | sort -u)
  link=("$bin/rust-lld" -flavor gnu --gc-sections --entry=0 "${roots[@]}" "$lib")
  # What the link keeps, the undefined symbol allowed, to count the sites.
  "${link[@]}" --unresolved-symbols=ignore-all -o "$dir/counted.elf"
  echo "panic-check: opt-level $opt, ${#roots[@]} aces_* roots"
  "$bin/llvm-objdump" -d --demangle --no-show-raw-insn "$dir/counted.elf" > "$dir/counted.s"
  python3 - "$dir/counted.s" "$dir/counted.elf" "$PWD/" > "$dir/sites.txt" <<'PY'
import collections, re, subprocess, sys

def demangle(name):
    # llvm-objdump leaves the legacy mangling's escapes and hash.
    name = re.sub(r"::h[0-9a-f]{16}$", "", name)
    for a, b in [("$LT$", "<"), ("$GT$", ">"), ("$u20$", " "), ("$C$", ","), ("$u7b$", "{"),
                 ("$u7d$", "}"), ("$u5b$", "["), ("$u5d$", "]"), ("$RF$", "&"), ("$BP$", "*"),
                 ("$u27$", "'"), ("$u3b$", ";"), ("..", "::")]:
        name = name.replace(a, b)
    return name[1:] if name.startswith("_<") else name

# Functions and the branch targets in each, from the disassembly.
calls = collections.defaultdict(list)
fn = None
for line in open(sys.argv[1]):
    m = re.match(r"^[0-9a-f]+ <(.+)>:$", line)
    if m:
        fn = demangle(m.group(1))
        calls[fn]
        continue
    m = re.search(r"\s(b|bl|b\.w|beq|bne|bhs|blo|bhi|bls|bge|blt|bgt|ble|bmi|bpl|bcs|bcc|bvs|bvc)(\.w|\.n)?\s+0x[0-9a-f]+ <([^>+]+)(\+0x[0-9a-f]+)?>", line)
    if fn and m:
        calls[fn].append(demangle(m.group(3)))
# The project's code (and its dependencies'); the rest is core and the
# compiler's, whose functions that reach the handler are the panic functions.
ours = re.compile(r"^<?(aces|rand_core|rand_xoshiro|libm)::|^aces_|^OUTLINED_FUNCTION")
sinks = {f for f in calls if "rust_begin_unwind" in f}
changed = True
while changed:
    changed = False
    for f, targets in calls.items():
        if f not in sinks and not ours.search(f) and any(t in sinks for t in targets):
            sinks.add(f)
            changed = True
# Terminal panic functions (core::panicking, the index failures); the other
# panic functions are core's out-of-line helpers that call them (an index
# of an array, Zip::new, ...).
terminal = re.compile(r"core::panicking::|_fail$|unwrap_failed|expect_failed|rust_begin_unwind")
def kind(t):
    for k, pat in [("bounds check", "panic_bounds_check"), ("slice index", "_fail$"),
                   ("division by zero", "div_by_zero|rem_by_zero"), ("overflow", "overflow"),
                   ("panic_fmt", "panic_fmt")]:
        if re.search(pat, t):
            return k
    return "other"
direct, via = collections.Counter(), collections.Counter()
kinds = collections.Counter()
for f, targets in calls.items():
    if f in sinks and terminal.search(f):
        continue
    # The machine outliner's fragments serve several callers.
    name = "(machine-outlined fragments)" if f.startswith("OUTLINED_FUNCTION") else f
    if f in sinks:
        name = "core helper " + f
    for t in targets:
        if t in sinks and terminal.search(t):
            direct[name] += 1
            kinds[kind(t)] += 1
        elif t in sinks and name == f:
            via[name] += 1
total = sum(direct.values())
print(f"  {total} branches to panic functions in {len(direct)} functions"
      + (" (" + ", ".join(f"{n} {k}" for k, n in kinds.most_common()) + ")" if total else "")
      + f"; {sum(via.values())} calls to core helpers that can panic, in {len(via)} functions")
print("  direct  via-helper  function")
for f in sorted(set(direct) | set(via), key=lambda f: (-direct[f] - via[f], f)):
    print(f"  {direct[f]:6}  {via[f]:10}  {f}")
# The direct branches by the innermost source line of this repository that
# the inlining chain of each branch passes (addr2line from binutils).
addrs = []
fn = None
for line in open(sys.argv[1]):
    m = re.match(r"^[0-9a-f]+ <(.+)>:$", line)
    if m:
        fn = demangle(m.group(1))
        continue
    m = re.match(r"^\s*([0-9a-f]+):\s+b\S*\s+0x[0-9a-f]+ <([^>+]+)", line)
    t = demangle(m.group(2)) if m else None
    if t in sinks and terminal.search(t) and not (fn in sinks and terminal.search(fn)):
        addrs.append("0x" + m.group(1))
out = subprocess.run(["addr2line", "-a", "-i", "-e", sys.argv[2]], input="\n".join(addrs) + "\n",
                     capture_output=True, text=True).stdout if addrs else ""
frames = []
for line in out.splitlines():
    if line.startswith("0x"):
        frames.append([])
    elif frames:
        frames[-1].append(line)
where = collections.Counter()
for chain in frames:
    ours = [f[len(sys.argv[3]):] for f in chain if f.startswith(sys.argv[3])]
    where[ours[0].split(" ")[0] if ours else "(outside the repository)"] += 1
files = collections.Counter()
for w, n in where.items():
    files[w.rsplit(":", 1)[0]] += n
print("  direct branches by file: " + ", ".join(f"{f} {n}" for f, n in files.most_common()))
print("  by line:")
for w, n in sorted(where.items()):
    print(f"  {n:6}  {w}")
PY
  sed -n '1p; /by file/p' "$dir/sites.txt"
  echo "  (by function and by line: $dir/sites.txt)"
  if "${link[@]}" -o "$dir/strict.elf" 2> "$dir/strict.log"; then
    echo "panic-check: opt-level $opt: no panic reachable (the strict link passes)"
  else
    echo "panic-check: opt-level $opt: a panic is reachable (the strict link fails: $dir/strict.log)"
    failed+=("$opt")
  fi
done
[ ${#failed[@]} -eq 0 ] || { echo "panic-check: failed at opt-level ${failed[*]}" >&2; exit 1; }
