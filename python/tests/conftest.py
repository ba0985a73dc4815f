"""Shared fixtures: the repository's paths and the CLI binary."""

import json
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
    """The `servocell` binary of this checkout: $SERVOCELL_BIN, else the
    executable cargo reports for `cargo build --release --bin servocell` (a
    no-op after scripts/test.sh's cargo test --release; asking cargo rather
    than guessing target/release/ also holds in a target folder that
    several checkouts share)."""
    if os.environ.get("SERVOCELL_BIN"):
        path = pathlib.Path(os.environ["SERVOCELL_BIN"])
    else:
        built = subprocess.run(
            ["cargo", "build", "--release", "--bin", "servocell", "--message-format=json-render-diagnostics"],
            cwd=REPO, check=True, capture_output=True, text=True,
        )
        executables = [
            message["executable"]
            for message in map(json.loads, built.stdout.splitlines())
            if message.get("reason") == "compiler-artifact" and message.get("executable")
            and message["target"]["name"] == "servocell"
        ]
        assert executables, "cargo built no servocell executable"
        path = pathlib.Path(executables[-1])
    assert path.is_file(), f"no servocell binary at {path}"
    return path
