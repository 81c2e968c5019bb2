"""Shared fixtures: the repository, the command-line binary the Python results are compared
with, and a runner for it."""

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def cli_binary() -> Path:
    """The `vbisweep` binary of the same checkout (`cargo build`, or the test build's)."""
    given = os.environ.get("VBISWEEP_BIN")
    if given:
        return Path(given)
    for profile in ("debug", "release"):
        p = ROOT / "target" / profile / "vbisweep"
        if p.exists():
            return p
    raise FileNotFoundError(
        "no vbisweep binary: run `cargo build` first, or set VBISWEEP_BIN"
    )


@pytest.fixture(scope="session")
def cli():
    binary = cli_binary()

    def run(*args, check=True):
        r = subprocess.run(
            [str(binary), *map(str, args)], capture_output=True, text=True, cwd=ROOT
        )
        if check and r.returncode != 0:
            raise AssertionError(f"vbisweep {' '.join(map(str, args))}: {r.stderr}")
        return r

    return run


@pytest.fixture(scope="session")
def root():
    return ROOT
