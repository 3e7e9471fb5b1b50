#!/usr/bin/env bash
# Installs what building bondsim needs beyond the Rust toolchain and gcc: cmake (sundials-sys
# builds its vendored SUNDIALS with it) and libclang (bindgen). Says what it does; does nothing
# when both are present.
set -euo pipefail

have_cmake() { command -v cmake >/dev/null 2>&1; }
# Where bindgen (clang-sys) looks for libclang, by existence of the files: a glob that matches
# nothing expands to nothing (nullglob), so no directory that is absent makes the answer "no".
# libclang-cpp is the C++ library, not the one bindgen loads.
have_libclang() {
  local dirs=() dir lib found=1
  if [ -n "${LIBCLANG_PATH:-}" ]; then
    [ -f "$LIBCLANG_PATH" ] && return 0
    dirs+=("$LIBCLANG_PATH")
  fi
  if command -v llvm-config >/dev/null 2>&1; then
    dirs+=("$(llvm-config --libdir 2>/dev/null || true)")
  fi
  shopt -s nullglob
  dirs+=(/usr/lib/llvm-*/lib /usr/lib/*-linux-gnu /usr/lib64 /usr/lib /usr/local/lib /usr/local/lib64)
  for dir in "${dirs[@]}"; do
    for lib in "$dir"/libclang.so* "$dir"/libclang-[0-9]*.so*; do
      [ -e "$lib" ] && found=0 && break 2
    done
  done
  shopt -u nullglob
  return "$found"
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
