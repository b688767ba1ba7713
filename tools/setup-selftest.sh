#!/usr/bin/env bash
# Proves tools/setup.sh on a machine without the packages the build needs:
# removes them (libclang-dev with every libclang1-N and libclang-common-N-dev,
# libmujoco-dev, qemu-system-arm, cmake, pkg-config), runs the set-up, then
# builds what needs each of them: `sim` (bindgen loads libclang, links
# MuJoCo), the embedded programs under QEMU (`make embedded`: bindgen with
# clang's builtin headers, QEMU) and the installed library through
# pkg-config and CMake (`make install-check`).
#
# It uninstalls system packages, so it runs only as root with
# ACES_SETUP_SELFTEST=1; otherwise it says how to run it and succeeds.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ "${ACES_SETUP_SELFTEST:-0}" != 1 ] || [ "$(id -u)" -ne 0 ]; then
  echo "setup-selftest: skipped (run as root with ACES_SETUP_SELFTEST=1 to remove the build's packages and reinstall them with tools/setup.sh)"
  exit 0
fi

installed() {
  [ "$(dpkg-query -W -f='${Status}' "$1" 2>/dev/null)" = "install ok installed" ]
}

mapfile -t libclang1 < <(dpkg-query -W -f='${Package}\n' 'libclang1-*' 2>/dev/null || true)
# clang's builtin headers (stddef.h, stdint.h), which the embedded check's
# bindgen run for the bare-metal target needs, come in libclang-common-N-dev.
mapfile -t common < <(dpkg-query -W -f='${Package}\n' 'libclang-common-*-dev' 2>/dev/null || true)
remove=(libclang-dev libmujoco-dev qemu-system-arm cmake pkg-config "${libclang1[@]}" "${common[@]}")
echo "setup-selftest: removing ${remove[*]}"
DEBIAN_FRONTEND=noninteractive apt-get remove -y "${remove[@]}"
for package in "${remove[@]}"; do
  if installed "$package"; then
    echo "setup-selftest: $package is still installed" >&2
    exit 1
  fi
done

tools/setup.sh
for package in libclang-dev libmujoco-dev qemu-system-arm cmake pkg-config; do
  if ! installed "$package"; then
    echo "setup-selftest: tools/setup.sh did not install $package" >&2
    exit 1
  fi
done

# Rebuild from the reinstalled packages, not from an earlier build's output.
cargo clean -p sim --release
cargo build --release -p sim
make --no-print-directory embedded
make --no-print-directory install-check
echo "setup-selftest: passed (removed ${remove[*]}; tools/setup.sh reinstalled them; sim and the embedded programs built and ran)"
