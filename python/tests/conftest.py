"""Shared fixtures: the repository's paths and the CLI binary."""

import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
ASSETS = REPO / "assets"


@pytest.fixture(scope="session")
def repo() -> pathlib.Path:
    return REPO


@pytest.fixture(scope="session")
def servocell_bin() -> pathlib.Path:
    """The `servocell` binary: $SERVOCELL_BIN, else built with cargo (a
    no-op after scripts/test.sh's cargo test --release)."""
    if os.environ.get("SERVOCELL_BIN"):
        path = pathlib.Path(os.environ["SERVOCELL_BIN"])
    else:
        subprocess.run(
            ["cargo", "build", "--release", "-q", "--bin", "servocell"], cwd=REPO, check=True
        )
        target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
        path = target / "release" / "servocell"
    assert path.is_file(), f"no servocell binary at {path}"
    return path
