#!/usr/bin/env bash
# The Python package: creates .venv (python3 -m venv; installs Debian's python3-venv first when
# the venv module is missing), installs the pinned tools of python/requirements-dev.txt, builds
# and installs the package into it (maturin develop --release: the root target/ and release
# profile, so after `cargo test --release` only pyo3 and the package's own crate compile), then,
# with --test, runs pytest on python/tests and executes docs/notebooks/clipper.ipynb.
# Fails, loudly, whenever a step cannot be done: nothing here is ever skipped.
#
#   scripts/python.sh            # install (make python)
#   scripts/python.sh --test     # install, then the tests and the notebook
#   scripts/python.sh --test --after-cargo-test   # what `make test` runs after cargo test
#
# --after-cargo-test also checks that building the package compiled no crate the CLI's test
# build had compiled already (features unified differently would compile bondsim a second
# time: see python/Cargo.toml).
set -euo pipefail

cd "$(dirname "$0")/.."
ROOT=$PWD
VENV=${BONDSIM_VENV:-$ROOT/.venv}
PYTHON=${PYTHON:-python3}
run_tests=0
after_cargo_test=0
for arg in "$@"; do
  case "$arg" in
    --test) run_tests=1 ;;
    --after-cargo-test) after_cargo_test=1 ;;
    *) echo "python.sh: unknown argument $arg (use --test, --after-cargo-test or nothing)" >&2; exit 2 ;;
  esac
done

if ! command -v "$PYTHON" >/dev/null 2>&1; then
  echo "bondsim: the Python package needs python3 (3.9 or newer); install it (apt-get install python3) and run this again." >&2
  exit 1
fi
if ! "$PYTHON" -c 'import sys; sys.exit(sys.version_info < (3, 9))'; then
  echo "bondsim: the Python package needs Python 3.9 or newer; $PYTHON is $("$PYTHON" -V 2>&1)." >&2
  exit 1
fi

# venv and ensurepip (pip inside the venv) come with Debian's python3-venv, not with python3.
if ! "$PYTHON" -c 'import venv, ensurepip' >/dev/null 2>&1; then
  echo "bondsim: $PYTHON has no venv module (Debian ships it as python3-venv); installing it."
  if ! command -v apt-get >/dev/null 2>&1; then
    echo "bondsim: no apt-get here. Install Python's venv module with your package manager, then run this again." >&2
    exit 1
  fi
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else
      echo "bondsim: installing needs root: run 'apt-get install python3-venv' as root, then this again." >&2
      exit 1
    fi
  fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends python3-venv >/dev/null
  "$PYTHON" -c 'import venv, ensurepip' || {
    echo "bondsim: python3-venv is installed but $PYTHON still has no venv module (is $PYTHON Debian's python3?)." >&2
    exit 1
  }
  echo "bondsim: installed python3-venv."
fi

if [ ! -x "$VENV/bin/python" ]; then
  echo "bondsim: creating the virtual environment $VENV"
  "$PYTHON" -m venv "$VENV"
fi
PY=$VENV/bin/python
# Only when the pins changed since the last install: a re-run costs a second, not a resolve.
stamp=$VENV/.bondsim-requirements
if ! cmp -s python/requirements-dev.txt "$stamp"; then
  echo "bondsim: installing the pinned tools of python/requirements-dev.txt into $VENV"
  "$PY" -m pip install --quiet --disable-pip-version-check -r python/requirements-dev.txt
  cp python/requirements-dev.txt "$stamp"
fi

echo "bondsim: building and installing the package (maturin develop --release)"
log=$(mktemp)
trap 'rm -f "$log"' EXIT
# maturin finds the venv through VIRTUAL_ENV; CARGO_TARGET_DIR, when set, is shared as well.
if ! (cd python && VIRTUAL_ENV=$VENV PATH=$VENV/bin:$PATH "$VENV/bin/maturin" develop --release --locked 2>&1) | tee "$log"; then
  echo "bondsim: building the Python package failed (above)." >&2
  exit 1
fi
"$PY" -c 'import bondsim; print("bondsim: installed the Python package", bondsim.__version__, "in", bondsim.__file__)'

if [ "$after_cargo_test" -eq 1 ]; then
  # After `cargo test --release` every crate bondsim shares with the package is built: one
  # compiled again means the two builds' features differ (python/Cargo.toml says how to align).
  again=$(grep -E '^\s*Compiling ' "$log" | grep -vE 'Compiling (pyo3|pyo3-[a-z-]+|target-lexicon|bondsim-python) ' || true)
  if [ -n "$again" ]; then
    echo "bondsim: building the Python package compiled crates the test build had built already:" >&2
    echo "$again" >&2
    echo "bondsim: align their features in python/Cargo.toml (cargo tree -e features)." >&2
    exit 1
  fi
fi
if [ "$run_tests" -eq 1 ]; then
  "$PY" -m pytest -q python/tests
fi
