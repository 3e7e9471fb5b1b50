"""Shared paths: the repository root, the CLI built by `cargo build --release` (or `cargo test
--release`), and a runner of it. The CLI is required: a missing binary fails the tests that
compare against it, it never skips them."""

import json
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CLIPPER = ROOT / "models" / "clipper" / "ch5.json"


def cli_path() -> Path:
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return target / "release" / "bondsim"


@pytest.fixture(scope="session")
def bondsim_cli():
    """Runs `bondsim ARGS...` from the repository root; returns stdout (JSON parsed with
    json=True). A non-zero exit fails the test with the CLI's stderr."""
    exe = cli_path()
    assert exe.is_file(), f"{exe} is missing: run `cargo build --release --locked` first"

    def run(*args, json_out=False, expect=0):
        p = subprocess.run(
            [str(exe), *map(str, args)], cwd=ROOT, capture_output=True, text=True, timeout=600
        )
        assert p.returncode == expect, f"bondsim {' '.join(map(str, args))}: {p.stderr}"
        return json.loads(p.stdout) if json_out else p.stdout

    return run
