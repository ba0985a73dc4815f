"""The rerun recording (`servocell run --rerun FILE.rrd`, the `rerun` cargo
feature) opens in the rerun Python SDK and viewer of the matching version
(0.36): skipped when the `rerun` module (`pip install rerun-sdk==0.36.3`) is
missing, or when $SERVOCELL_RERUN_BIN does not name a servocell built with
`--features rerun` (scripts/test-rerun.sh sets it)."""

import collections
import os
import pathlib
import subprocess
import sys

import pytest

from conftest import ASSETS

rr = pytest.importorskip("rerun")


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> pathlib.Path:
    binary = os.environ.get("SERVOCELL_RERUN_BIN")
    if not binary:
        pytest.skip("SERVOCELL_RERUN_BIN is not set (a servocell built with --features rerun)")
    out = tmp_path_factory.mktemp("rerun")
    path = out / "run.rrd"
    subprocess.run(
        [binary, "run", str(ASSETS / "wrist.toml"), "--out", str(out / "run"),
         "--set", "task.duration_s=0.5", "--set", "runtime.frame_stride=0",
         "--set", "runtime.animation_stride=0", "--rerun", str(path)],
        check=True, capture_output=True,
    )
    return path


def test_the_sdk_is_the_version_the_crate_writes():
    assert rr.__version__.startswith("0.36."), rr.__version__


def test_the_rerun_viewer_verifies_the_recording(recording):
    # The viewer's own loader (`rerun rrd verify`: every chunk decoded and
    # checked against the archetypes the viewer knows).
    verified = subprocess.run(
        [sys.executable, "-m", "rerun", "rrd", "verify", str(recording)],
        capture_output=True, text=True,
    )
    assert verified.returncode == 0, verified.stdout + verified.stderr


def test_the_sdk_reads_every_entity_of_the_wrist_run(recording):
    from rerun.experimental import RrdReader

    reader = RrdReader(recording)
    (store,) = reader.recordings()
    rows = collections.Counter()
    for chunk in reader.stream(store=store).to_chunks():
        if not chunk.is_static:
            assert "sim_time" in chunk.timeline_names, chunk.entity_path
            rows[chunk.entity_path.lstrip("/")] += chunk.num_rows
    # 0.5 s at 30 Hz: 16 cycles; the images of every third.
    cycles = 16
    assert rows["world/arm/skeleton"] == cycles
    links = [e for e in rows if e.startswith("world/arm/links/")]
    assert len(links) >= 7 and all(rows[e] == cycles for e in links), rows
    assert rows["world/cameras/wrist"] == 2 * cycles  # the pose and the pinhole
    assert rows["world/cameras/wrist/image"] == 6
    # The eye-in-hand task reads the wrist camera's markers.
    assert rows["world/cameras/wrist/image/detected"] == cycles
    assert rows["world/cameras/wrist/image/desired"] == cycles
    for series in ("true_error_mm", "true_error_deg"):
        assert rows[f"series/{series}"] == cycles, series
    assert 0 < rows["series/image_error_px"] <= cycles
    assert sum(1 for e in rows if e.startswith("series/joint_velocity/")) == 6
