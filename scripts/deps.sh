#!/usr/bin/env bash
# Installs what building bondsim needs beyond the Rust toolchain and gcc: cmake (sundials-sys
# builds its vendored SUNDIALS with it) and libclang (bindgen). Says what it does; does nothing
# when both are present.
set -euo pipefail

have_cmake() { command -v cmake >/dev/null 2>&1; }
have_libclang() {
  [ -n "${LIBCLANG_PATH:-}" ] && return 0
  ls /usr/lib/llvm-*/lib/libclang*.so* /usr/lib/x86_64-linux-gnu/libclang*.so* /usr/lib/aarch64-linux-gnu/libclang*.so* >/dev/null 2>&1
}

if have_cmake && have_libclang; then
  exit 0
fi

missing=()
have_cmake || missing+=(cmake)
have_libclang || missing+=(libclang)
echo "bondsim: the build needs ${missing[*]} (sundials-sys compiles SUNDIALS with cmake and generates its bindings with libclang)."

if ! command -v apt-get >/dev/null 2>&1; then
  echo "bondsim: no apt-get here. Install cmake and libclang with your package manager, then run this again." >&2
  exit 1
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else
    echo "bondsim: installing needs root: run 'apt-get install cmake libclang-dev' as root, then this again." >&2
    exit 1
  fi
fi
pkgs=(cmake)
# The smallest set that gives bindgen a working libclang with its headers on Debian 12.
echo "bondsim: running apt-get update and apt-get install (about 100 MB)..."
$SUDO apt-get update -qq
if apt-cache show libclang1-14 >/dev/null 2>&1; then
  pkgs+=(libclang1-14 libclang-common-14-dev)
else
  pkgs+=(libclang-dev)
fi
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${pkgs[@]}" >/dev/null
echo "bondsim: installed ${pkgs[*]}."
