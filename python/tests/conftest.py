"""Shared helpers of the binding's tests."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def uavmec_bin():
    """The CLI binary: $UAVMEC_BIN, else target/release/uavmec (built by `cargo test
    --release` in CI; built here if missing)."""
    path = os.environ.get("UAVMEC_BIN") or str(ROOT / "target" / "release" / "uavmec")
    if not os.path.exists(path):
        subprocess.run(["cargo", "build", "--release", "--bin", "uavmec"], cwd=ROOT, check=True)
    return path
