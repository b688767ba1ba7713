#!/usr/bin/env bash
# `make install-check`: installs with tools/install.sh into a temporary
# DESTDIR as `make install` would, checks the installed tree and the
# library's SONAME, then builds tests/install/consumer.c against it the ways
# a user would and runs it: pkg-config (shared, and static through
# Libs.private), the CMake package (aces::aces shared, and static with
# ACES_USE_STATIC_LIBS), and checks that the CMake package refuses an
# incompatible version.
#
# Usage: tools/install-check.sh BUILD_DIR (as tools/install.sh).
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
build=${1:?usage: tools/install-check.sh BUILD_DIR}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

say() { echo "install-check: $*"; }
fail() { echo "install-check: FAIL $*" >&2; exit 1; }

# The files name /usr/local; the check reads them inside the staging root.
prefix=/usr/local
stage=$work/stage
DESTDIR=$stage PREFIX=$prefix LIBDIR=lib INCLUDEDIR=include "$root/tools/install.sh" "$build"
base=$stage$prefix
lib=$base/lib

part() { sed -n "s/^#define ACES_VERSION_$1 \([0-9][0-9]*\)\$/\1/p" "$root/include/aces.h"; }
major=$(part MAJOR) minor=$(part MINOR) patch=$(part PATCH)
version=$major.$minor.$patch
# The ABI boundary of Cargo's semver (ffi/build.rs): the major version, the
# minor one while the major is 0.
if [ "$major" = 0 ]; then
  soname=libaces.so.0.$minor
  refused=0.$((minor + 1))
else
  soname=libaces.so.$major
  refused=$((major + 1))
fi

for f in lib/libaces.a "lib/libaces.so.$version" include/aces.h include/aces.hpp \
  lib/pkgconfig/aces.pc lib/cmake/aces/acesConfig.cmake lib/cmake/aces/acesConfigVersion.cmake; do
  [ -f "$base/$f" ] && [ ! -L "$base/$f" ] || fail "no file $prefix/$f"
done
[ "$(readlink "$lib/$soname")" = "libaces.so.$version" ] || fail "$soname is not a link to libaces.so.$version"
[ "$(readlink "$lib/libaces.so")" = "$soname" ] || fail "libaces.so is not a link to $soname"
cmp -s "$root/include/aces.h" "$base/include/aces.h" || fail "installed aces.h differs from include/aces.h"
grep -qr "$stage" "$lib/pkgconfig" "$lib/cmake" && fail "an installed file names DESTDIR"
line=$(readelf -d "$lib/libaces.so.$version" | grep '(SONAME)') || fail "libaces.so.$version has no SONAME"
say "readelf -d: ${line#"${line%%[! ]*}"}"
case $line in *"Library soname: [$soname]") ;; *) fail "SONAME is not $soname" ;; esac

needed() { readelf -d "$1" | sed -n 's/.*(NEEDED).*Shared library: \[\(.*\)\]$/\1/p'; }
# $1 the program, $2 "shared" or "static"; the rest: environment to run it in.
check_consumer() {
  local exe=$1 kind=$2 out
  shift 2
  if [ "$kind" = shared ]; then
    needed "$exe" | grep -qx "$soname" || fail "$exe does not need $soname"
  else
    needed "$exe" | grep -q '^libaces' && fail "$exe needs a shared libaces"
  fi
  out=$(env "$@" "$exe") || fail "$exe: $out"
  [ "$out" = "consumer ok version $version trials 8" ] || fail "$exe: $out"
  say "$(basename "$exe"): $out"
}

# pkg-config: only the staged aces.pc, its paths under the staging root.
export PKG_CONFIG_LIBDIR=$lib/pkgconfig PKG_CONFIG_SYSROOT_DIR=$stage
[ "$(pkg-config --modversion aces)" = "$version" ] || fail "pkg-config --modversion aces"
cflags=(-std=c99 -Wall -Wextra -Werror -pedantic)
read -ra pc_cflags <<< "$(pkg-config --cflags aces)"
read -ra pc_libs <<< "$(pkg-config --libs aces)"
cc "${cflags[@]}" "${pc_cflags[@]}" "$root/tests/install/consumer.c" "${pc_libs[@]}" \
  -o "$work/pkg-config-shared"
check_consumer "$work/pkg-config-shared" shared LD_LIBRARY_PATH="$lib"
# Static: -laces taken as the archive (what Meson's static: true does), the
# rest of Libs.private as given.
static_libs=()
for word in $(pkg-config --static --libs aces); do
  [ "$word" = -laces ] && word=$lib/libaces.a
  static_libs+=("$word")
done
cc "${cflags[@]}" "${pc_cflags[@]}" "$root/tests/install/consumer.c" "${static_libs[@]}" \
  -o "$work/pkg-config-static"
check_consumer "$work/pkg-config-static" static
unset PKG_CONFIG_LIBDIR PKG_CONFIG_SYSROOT_DIR

# CMake: find_package(aces MAJOR.MINOR) through CMAKE_PREFIX_PATH.
cmake_build() {
  local dir=$work/$1
  shift
  cmake -S "$root/tests/install" -B "$dir" -DCMAKE_PREFIX_PATH="$base" "$@" > "$dir.log" 2>&1
}
for kind in shared static; do
  static=OFF
  [ "$kind" = static ] && static=ON
  cmake_build "cmake-$kind" -DACES_REQUESTED_VERSION="$major.$minor" -DACES_USE_STATIC_LIBS=$static \
    || fail "cmake configure ($kind): $(cat "$work/cmake-$kind.log")"
  grep -qx "aces_DIR:PATH=$lib/cmake/aces" "$work/cmake-$kind/CMakeCache.txt" \
    || fail "CMake found another aces package: $(grep aces_DIR "$work/cmake-$kind/CMakeCache.txt")"
  cmake --build "$work/cmake-$kind" > "$work/cmake-$kind-build.log" 2>&1 \
    || fail "cmake build ($kind): $(cat "$work/cmake-$kind-build.log")"
  mv "$work/cmake-$kind/consumer" "$work/cmake-$kind/cmake-$kind"
  # The shared one runs through the build tree's RPATH CMake writes.
  check_consumer "$work/cmake-$kind/cmake-$kind" "$kind"
done
# Refused: the next incompatible version, and a newer patch release.
for want in "$refused" "$major.$minor.$((patch + 1))"; do
  if cmake_build cmake-refused -DACES_REQUESTED_VERSION="$want"; then
    fail "find_package(aces $want) accepted version $version"
  fi
  grep -q "acesConfig.cmake, version: $version\$" "$work/cmake-refused.log" \
    || fail "find_package(aces $want) failed for another reason: $(cat "$work/cmake-refused.log")"
  say "find_package(aces $want) refuses $version"
  rm -rf "$work/cmake-refused"
done
say "ok"
