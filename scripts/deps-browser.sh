#!/usr/bin/env bash
# Installs what the browser tests (tests/browser.rs: the workbench of `bondsim serve` driven in
# headless Chromium) need beyond scripts/deps.sh: Debian's `chromium`. Says what it does; does
# nothing when a Chromium is present (BONDSIM_CHROMIUM, or chromium on the PATH).
set -euo pipefail

if [ -n "${BONDSIM_CHROMIUM:-}" ] && [ -x "$BONDSIM_CHROMIUM" ]; then
  exit 0
fi
if command -v chromium >/dev/null 2>&1; then
  exit 0
fi

echo "bondsim: the browser tests need chromium (tests/browser.rs drives the workbench of 'bondsim serve' in headless Chromium)."
if ! command -v apt-get >/dev/null 2>&1; then
  echo "bondsim: no apt-get here. Install Chromium with your package manager (or set BONDSIM_CHROMIUM to its binary), then run this again." >&2
  exit 1
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else
    echo "bondsim: installing needs root: run 'apt-get install chromium' as root, then this again." >&2
    exit 1
  fi
fi
echo "bondsim: running apt-get update and apt-get install chromium (about 300 MB)..."
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends chromium fonts-dejavu-core >/dev/null
echo "bondsim: installed chromium."
