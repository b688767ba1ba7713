#!/usr/bin/env bash
# Installs the C library of aces from a release build (`make install` runs
# it after `cargo build --release -p aces-bo-ffi`):
#
#   LIBDIR/libaces.a                       static library
#   LIBDIR/libaces.so.X.Y.Z                shared library, SONAME from the build
#   LIBDIR/<SONAME>, LIBDIR/libaces.so     symlinks
#   INCLUDEDIR/aces.h, INCLUDEDIR/aces.hpp C99 header, C++17 wrapper
#   LIBDIR/pkgconfig/aces.pc               pkg-config
#   LIBDIR/cmake/aces/acesConfig.cmake     CMake package: aces::aces
#   LIBDIR/cmake/aces/acesConfigVersion.cmake
#
# Usage: tools/install.sh BUILD_DIR
#   BUILD_DIR holds cargo's release libaces.a and libaces.so (the Makefile
#   passes cargo metadata's target directory, so CARGO_TARGET_DIR counts).
# Environment:
#   PREFIX      absolute install prefix (/usr/local)
#   LIBDIR      library directory relative to PREFIX (lib; e.g.
#               lib/x86_64-linux-gnu for Debian's multiarch layout)
#   INCLUDEDIR  header directory relative to PREFIX (include)
#   DESTDIR     staging root prepended to every path written (empty); the
#               installed files name PREFIX, never DESTDIR
#
# Linux (ELF) only: the SONAME comes from ffi/build.rs.
set -euo pipefail

die() { echo "install: $*" >&2; exit 1; }

root=$(cd "$(dirname "$0")/.." && pwd)
build=${1:?usage: tools/install.sh BUILD_DIR}
prefix=${PREFIX:-/usr/local}
libdir=${LIBDIR:-lib}
includedir=${INCLUDEDIR:-include}
destdir=${DESTDIR:-}

case $prefix in /*) ;; *) die "PREFIX must be an absolute path, not '$prefix'" ;; esac
prefix=${prefix%/}
for dir in "$libdir" "$includedir"; do
  case $dir in
    '' | /* | .. | ../* | */.. | */../*) die "LIBDIR and INCLUDEDIR are relative to PREFIX, without '..': '$dir'" ;;
  esac
done

header=$root/include/aces.h
static=$build/libaces.a
shared=$build/libaces.so
for f in "$header" "$static" "$shared"; do
  [ -f "$f" ] || die "missing $f (build first: cargo build --release -p aces-bo-ffi)"
done

# The version is the header's (ffi/src/version.rs checks it against the
# crate version at compile time, ffi/tests/header.rs the header against it).
part() {
  sed -n "s/^#define ACES_VERSION_$1 \([0-9][0-9]*\)\$/\1/p" "$header"
}
major=$(part MAJOR) minor=$(part MINOR) patch=$(part PATCH)
[ -n "$major" ] && [ -n "$minor" ] && [ -n "$patch" ] \
  || die "no ACES_VERSION_MAJOR/MINOR/PATCH in $header"
version=$major.$minor.$patch

soname=$(readelf -d "$shared" | sed -n 's/.*Library soname: \[\(.*\)\]$/\1/p')
case $soname in
  libaces.so.?*) ;;
  *) die "$shared has no SONAME libaces.so.N (ffi/build.rs sets it on Linux)" ;;
esac
case $(readelf -h "$shared" | sed -n 's/^ *Class: *//p') in
  ELF64) pointer_bytes=8 ;;
  ELF32) pointer_bytes=4 ;;
  *) die "$shared is not an ELF library" ;;
esac
# How many leading parts a requested version must share with this one, as
# in Cargo's semver: up to the first non-zero part.
if [ "$major" != 0 ]; then compat_parts=1
elif [ "$minor" != 0 ]; then compat_parts=2
else compat_parts=3; fi

lib=$destdir$prefix/$libdir
inc=$destdir$prefix/$includedir
cmake=$lib/cmake/aces
real=libaces.so.$version
install -d "$lib" "$inc" "$lib/pkgconfig" "$cmake"
install -m 644 "$static" "$lib/libaces.a"
install -m 755 "$shared" "$lib/$real"
ln -sfn "$real" "$lib/$soname"
ln -sfn "$soname" "$lib/libaces.so"
install -m 644 "$header" "$root/include/aces.hpp" "$inc/"

# Libs.private: what Rust's standard library needs from the system when
# libaces.a is linked statically (`rustc --print native-static-libs`, the
# list of ffi/tests/c_abi.rs).
native_libs="gcc_s util rt pthread m dl c"

cat > "$lib/pkgconfig/aces.pc" <<PC
prefix=$prefix
libdir=\${prefix}/$libdir
includedir=\${prefix}/$includedir

Name: aces
Description: Active Contextual Entropy Search (Metzen 2015), C ABI
Version: $version
Libs: -L\${libdir} -laces
Libs.private:$(printf ' -l%s' $native_libs)
Cflags: -I\${includedir}
PC
chmod 644 "$lib/pkgconfig/aces.pc"

# From lib/cmake/aces back to the prefix: one level per part of LIBDIR,
# two for cmake/aces. The package is relocatable: it finds its files from
# where it lies, so it also works inside DESTDIR.
up=../..
rest=$libdir
while [ -n "$rest" ]; do
  up=$up/..
  case $rest in */*) rest=${rest#*/} ;; *) rest= ;; esac
done

cat > "$cmake/acesConfig.cmake" <<CMAKE
# CMake package of aces $version (written by tools/install.sh).
#
#   find_package(aces $major.$minor REQUIRED)
#   target_link_libraries(app PRIVATE aces::aces)
#
# aces::aces is the shared library, or the static one when
# ACES_USE_STATIC_LIBS is ON before find_package; aces::aces_shared and
# aces::aces_static name each explicitly. The static library brings the
# system libraries Rust's standard library needs.
get_filename_component(_aces_prefix "\${CMAKE_CURRENT_LIST_DIR}/$up" ABSOLUTE)
if(NOT TARGET aces::aces)
  add_library(aces::aces_shared SHARED IMPORTED)
  set_target_properties(aces::aces_shared PROPERTIES
    IMPORTED_LOCATION "\${_aces_prefix}/$libdir/$real"
    IMPORTED_SONAME "$soname"
    INTERFACE_INCLUDE_DIRECTORIES "\${_aces_prefix}/$includedir")
  add_library(aces::aces_static STATIC IMPORTED)
  set_target_properties(aces::aces_static PROPERTIES
    IMPORTED_LOCATION "\${_aces_prefix}/$libdir/libaces.a"
    IMPORTED_LINK_INTERFACE_LANGUAGES C
    INTERFACE_INCLUDE_DIRECTORIES "\${_aces_prefix}/$includedir"
    INTERFACE_LINK_LIBRARIES "$(echo $native_libs | tr ' ' ';')")
  add_library(aces::aces INTERFACE IMPORTED)
  if(ACES_USE_STATIC_LIBS)
    set_target_properties(aces::aces PROPERTIES INTERFACE_LINK_LIBRARIES aces::aces_static)
  else()
    set_target_properties(aces::aces PROPERTIES INTERFACE_LINK_LIBRARIES aces::aces_shared)
  endif()
endif()
unset(_aces_prefix)
CMAKE

cat > "$cmake/acesConfigVersion.cmake" <<CMAKE
# Version check of the aces CMake package (written by tools/install.sh).
# A single version is met as by Cargo's caret requirement: this version is
# not older and agrees with it in the parts given, up to the first non-zero
# part of this version (find_package(aces 0.1) takes 0.1.x, aces 1 takes
# 1.x). A range (min...max or min...<max) must contain this version.
set(PACKAGE_VERSION "$version")
set(PACKAGE_VERSION_COMPATIBLE FALSE)
set(PACKAGE_VERSION_EXACT FALSE)
if(NOT PACKAGE_FIND_VERSION)
  set(PACKAGE_VERSION_COMPATIBLE TRUE)
elseif(PACKAGE_FIND_VERSION_RANGE)
  if(PACKAGE_VERSION VERSION_GREATER_EQUAL PACKAGE_FIND_VERSION_MIN
     AND (PACKAGE_VERSION VERSION_LESS PACKAGE_FIND_VERSION_MAX
          OR (PACKAGE_FIND_VERSION_RANGE_MAX STREQUAL "INCLUDE"
              AND PACKAGE_VERSION VERSION_EQUAL PACKAGE_FIND_VERSION_MAX)))
    set(PACKAGE_VERSION_COMPATIBLE TRUE)
  endif()
elseif(PACKAGE_VERSION VERSION_GREATER_EQUAL PACKAGE_FIND_VERSION)
  set(PACKAGE_VERSION_COMPATIBLE TRUE)
  set(_aces_have "$major;$minor;$patch")
  set(_aces_want "\${PACKAGE_FIND_VERSION_MAJOR};\${PACKAGE_FIND_VERSION_MINOR};\${PACKAGE_FIND_VERSION_PATCH}")
  # Parts that must agree: $compat_parts, or as many as were given if fewer.
  set(_aces_n $compat_parts)
  if(PACKAGE_FIND_VERSION_COUNT LESS _aces_n)
    set(_aces_n \${PACKAGE_FIND_VERSION_COUNT})
  endif()
  math(EXPR _aces_last "\${_aces_n} - 1")
  foreach(_aces_i RANGE \${_aces_last})
    list(GET _aces_have \${_aces_i} _aces_a)
    list(GET _aces_want \${_aces_i} _aces_b)
    if(NOT _aces_a EQUAL _aces_b)
      set(PACKAGE_VERSION_COMPATIBLE FALSE)
    endif()
  endforeach()
  if(PACKAGE_VERSION VERSION_EQUAL PACKAGE_FIND_VERSION)
    set(PACKAGE_VERSION_EXACT TRUE)
  endif()
  foreach(_aces_v have want n last i a b)
    unset(_aces_\${_aces_v})
  endforeach()
  unset(_aces_v)
endif()
# A library built for another pointer size cannot be linked.
if(CMAKE_SIZEOF_VOID_P AND NOT CMAKE_SIZEOF_VOID_P STREQUAL "$pointer_bytes")
  set(PACKAGE_VERSION "\${PACKAGE_VERSION} ($((pointer_bytes * 8))-bit)")
  set(PACKAGE_VERSION_UNSUITABLE TRUE)
endif()
CMAKE
chmod 644 "$cmake/acesConfig.cmake" "$cmake/acesConfigVersion.cmake"

echo "install: aces $version ($soname) into $destdir$prefix"
# ld.so finds a new library outside /lib and /usr/lib through its cache.
if [ -z "$destdir" ] && [ "$(id -u)" -eq 0 ] && command -v ldconfig >/dev/null; then
  ldconfig
fi
