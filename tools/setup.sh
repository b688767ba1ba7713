#!/usr/bin/env bash
# Installs what the build needs on a fresh Debian machine, and nothing when it
# is all there already (so `make` stays fast on a prepared machine).
#
# What is missing is decided from dpkg's own state of each package, never from
# files that another package could also provide (libclang-cpp14 ships a
# libclang-cpp.so that bindgen cannot load, so a file glob once passed on a
# machine without libclang).
set -euo pipefail

installed() {
  [ "$(dpkg-query -W -f='${Status}' "$1" 2>/dev/null)" = "install ok installed" ]
}

# Package: who needs it.
#   libmujoco-dev  sim: MuJoCo 2.2.2 headers and libmujoco.so
#   libclang-dev   sim/build.rs: bindgen loads libclang.so (from libclang1-N)
#   gcc, g++       the C/C++ checks against include/aces.h; linking
#   python3        the ctypes smoke test; the Makefile asks cargo metadata
#                  for the target directory through it
#   cmake,         make install-check builds a program against the installed
#   pkg-config     library through both (readelf comes with gcc's binutils)
need_apt=()
for package in libmujoco-dev libclang-dev gcc g++ python3 cmake pkg-config; do
  installed "$package" || need_apt+=("$package")
done
# The embedded check runs the Cortex-M4F programs under QEMU; its
# recommendations (display, audio) are not needed.
need_apt_bare=()
installed qemu-system-arm || need_apt_bare+=(qemu-system-arm)

if [ ${#need_apt[@]} -gt 0 ] || [ ${#need_apt_bare[@]} -gt 0 ]; then
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  echo "setup: installing ${need_apt[*]} ${need_apt_bare[*]}"
  $sudo apt-get update
  [ ${#need_apt[@]} -eq 0 ] || DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y "${need_apt[@]}"
  [ ${#need_apt_bare[@]} -eq 0 ] || DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y --no-install-recommends "${need_apt_bare[@]}"
fi

host=$(rustc -vV | sed -n 's/^host: //p')
for target in thumbv7em-none-eabihf; do
  rustup target list --installed | grep -qx "$target" || rustup target add "$target"
done
# llvm-tools: llvm-objdump, with which the panic check counts panic sites.
for component in rustfmt clippy llvm-tools; do
  rustup component list --installed | grep -qx "$component-$host" || rustup component add "$component"
done
