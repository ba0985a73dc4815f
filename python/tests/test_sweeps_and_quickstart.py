"""Sweeps as plain dicts of numpy columns; the README's quick start runs."""

import pathlib
import runpy
import shutil

import numpy as np

import servocell
from conftest import REPO


def test_sweep_stereo():
    r = servocell.sweep_stereo(points=20, laws=["local-newton", "global-newton"], types=["-y/+y"], angles_deg=[0, 10])
    assert r["law"] == ["local-newton", "local-newton", "global-newton", "global-newton"]
    assert r["percent"][0] == 100.0 and np.all(r["total"] == 20) and not r["interrupted"]
    offset = servocell.sweep_stereo_offset(points=10, laws=["local-newton"], offsets_cm=[0, 4], directions=2)
    assert offset["percent"][0] == 100.0


def test_sweep_hybrid():
    r = servocell.sweep_hybrid(trials=4, levels=[0.0, 0.5], laws=["hybrid-26", "ibvs"])
    assert r["law"] == ["hybrid-26", "hybrid-26", "ibvs", "ibvs"]
    assert np.all(r["total"] == 4) and r["success"][0] == 4


def test_sweep_stereo_physics():
    r = servocell.sweep_stereo_physics(starts=1, laws=["local-newton"], angles_deg=[3])
    assert r["start_offset_m"].shape == (1, 3) and r["converged"][0]
    assert r["summaries"][0]["law"] == "local-newton"


def test_the_quickstart_runs(tmp_path, monkeypatch, capsys):
    shutil.copytree(REPO / "assets", tmp_path / "assets")
    monkeypatch.chdir(tmp_path)
    runpy.run_path(str(pathlib.Path(__file__).with_name("quickstart.py")), run_name="__main__")
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("(480, 640, 4)") and out[-1].startswith("True")
    assert (tmp_path / "out" / "python-run" / "log.csv").is_file()
