#!/usr/bin/env bash
# Installs what the build needs on a fresh Debian machine, and nothing when it
# is all there already (so `make` stays fast on a prepared machine).
set -euo pipefail

need_apt=()
[ -f /usr/include/mujoco/mujoco.h ] || need_apt+=(libmujoco-dev)
ls /usr/lib/llvm-*/lib/libclang*.so* >/dev/null 2>&1 || need_apt+=(libclang-dev)
command -v gcc >/dev/null 2>&1 || need_apt+=(gcc)
command -v g++ >/dev/null 2>&1 || need_apt+=(g++)
command -v python3 >/dev/null 2>&1 || need_apt+=(python3)
# The embedded check runs the Cortex-M4F programs under QEMU; its
# recommendations (display, audio) are not needed.
need_apt_bare=()
command -v qemu-system-arm >/dev/null 2>&1 || need_apt_bare+=(qemu-system-arm)
if [ ${#need_apt[@]} -gt 0 ] || [ ${#need_apt_bare[@]} -gt 0 ]; then
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update
  [ ${#need_apt[@]} -eq 0 ] || DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y "${need_apt[@]}"
  [ ${#need_apt_bare[@]} -eq 0 ] || DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y --no-install-recommends "${need_apt_bare[@]}"
fi

for target in thumbv7em-none-eabihf; do
  rustup target list --installed | grep -qx "$target" || rustup target add "$target"
done
for component in rustfmt clippy; do
  rustup component list --installed | grep -q "^$component" || rustup component add "$component"
done
