"""Shared fixtures of the Python package's tests (run by scripts/test.sh)."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def cli():
    """Runs the `wiresort` binary (WIRESORT_BIN, else the debug build) and returns its stdout."""
    binary = os.environ.get("WIRESORT_BIN", str(ROOT / "target" / "debug" / "wiresort"))
    if not os.path.exists(binary):
        pytest.fail(f"{binary} is missing: build it with `cargo build -p wiresort-cli` (scripts/test.sh does)")

    def run(*args):
        return subprocess.run([binary, "--quiet", *map(str, args)], check=True, capture_output=True, text=True).stdout

    return run


@pytest.fixture(scope="session")
def root():
    return ROOT
