"""Whole runs from Python: a numpy law in the Rust loop, and the same log as the CLI."""

import json
import subprocess

import numpy as np
import pytest

import servocell
from conftest import ASSETS


def ibvs(features, belief, t, gain=1.0):
    """IBVS on every measured marker, the interaction matrix at the desired
    features and the believed reference depths, in numpy."""
    k_inv = np.linalg.inv(belief["K"])

    def normalised(px):
        return (np.c_[px, np.ones(len(px))] @ k_inv.T)[:, :2]

    m, m_star = normalised(features["current_px"]), normalised(features["reference_px"])
    z_star = belief["reference_depths_m"][features["ids"]]
    L = servocell.point_interaction_matrix(m_star, z_star)
    v_camera = -gain * np.linalg.lstsq(L, (m - m_star).ravel(), rcond=None)[0]
    return servocell.effector_twist(belief["effector_from_camera"], v_camera), "effector"


def test_numpy_ibvs_converges_on_the_wrist_scenario(tmp_path):
    summary = servocell.run(ASSETS / "wrist.toml", {"runtime.frame_stride": 0}, out=tmp_path, law=ibvs)
    assert summary["converged"], summary["stop_reason"]
    assert summary["final_error_m"] < 1e-3
    assert summary["final_rotation_error_deg"] < 0.1
    assert summary["law"] == "python:ibvs"
    # The Python call is inside the law stage and has a stage of its own.
    law, python_law = summary["latency_ms"]["law"], summary["latency_ms"]["python_law"]
    assert python_law["samples"] == law["samples"] > 100
    assert python_law["median"] <= law["median"]
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["latency_ms"]["python_law"]["samples"] == python_law["samples"]
    assert (tmp_path / "log.csv").read_text().count("\n") > 100


def test_a_run_from_python_writes_the_same_log_as_the_cli(tmp_path, servocell_bin):
    sets = ["runtime.frame_stride=0", "task.duration_s=3"]
    cli = tmp_path / "cli"
    args = [str(servocell_bin), "run", str(ASSETS / "stereo.toml"), "--out", str(cli)]
    for s in sets:
        args += ["--set", s]
    subprocess.run(args, check=True, capture_output=True)
    summary = servocell.run(ASSETS / "stereo.toml", sets, out=tmp_path / "py")
    assert (tmp_path / "py" / "log.csv").read_bytes() == (cli / "log.csv").read_bytes()
    cli_summary = json.loads((cli / "summary.json").read_text())
    assert summary["final_error_m"] == cli_summary["final_error_m"]
    assert summary["scenario"] == cli_summary["scenario"]


def test_a_stereo_python_law_and_its_exception(tmp_path):
    calls = []

    def proportional(features, belief, t):
        calls.append(t)
        error = servocell.triangulate(belief, features["target"]) - servocell.triangulate(belief, features["image"])
        return np.r_[error, 0.0, 0.0, 0.0]

    summary = servocell.run(ASSETS / "stereo.toml", {"runtime.frame_stride": 0, "task.duration_s": 1}, out=tmp_path / "ok", law=proportional)
    assert summary["law"] == "python:proportional" and len(calls) > 20
    assert summary["cycles"]["servoing"] == len(calls)

    def broken(features, belief, t):
        if t > 0.2:
            raise ZeroDivisionError("my law broke")
        return np.zeros(6)

    with pytest.raises(ZeroDivisionError, match="my law broke"):
        servocell.run(ASSETS / "stereo.toml", {"runtime.frame_stride": 0}, out=tmp_path / "broken", law=broken)
    written = json.loads((tmp_path / "broken" / "summary.json").read_text())
    assert written["interrupted"] and written["sim_time_s"] < 1.0
    # The summary says why, not only log.csv.
    assert "the Python law raised" in written["stop_detail"] and "my law broke" in written["stop_detail"]

    with pytest.raises(ValueError, match="expected 6 values"):
        servocell.run(ASSETS / "stereo.toml", {"runtime.frame_stride": 0}, out=tmp_path / "bad", law=lambda f, b, t: np.zeros(5))


def test_run_owns_its_folder_as_the_cli_does(tmp_path):
    """A used folder is refused unless overwrite=True, which removes the
    earlier run's outputs first: a short run after a long one leaves only
    its own frames (issue #25)."""
    out = tmp_path / "run"
    long = servocell.run(ASSETS / "stereo.toml", {"task.duration_s": 1.0}, out=out)
    assert long["frames_saved"] > 0
    with pytest.raises(FileExistsError, match="overwrite=True"):
        servocell.run(ASSETS / "stereo.toml", {"task.duration_s": 0.3}, out=out)
    short = servocell.run(ASSETS / "stereo.toml", {"task.duration_s": 0.3}, out=out, overwrite=True)
    saved = sorted((out / "frames").rglob("*.png"))
    cameras = [d for d in (out / "frames").iterdir() if d.is_dir()]
    assert len(saved) == short["frames_saved"] * len(cameras), (len(saved), short["frames_saved"], cameras)
