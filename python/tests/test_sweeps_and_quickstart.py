"""Sweeps as plain dicts of numpy columns; the user guide's quick start
prints what the guide says it prints."""

import pathlib
import runpy
import shutil

import numpy as np

import servocell
from conftest import REPO
from test_docs_figures import CHAPTER, QUICKSTART, compare, example_copying, examples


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


def test_the_quickstart_prints_what_the_guide_says(tmp_path, monkeypatch, capsys):
    """python/tests/quickstart.py is the quick start of the Python chapter
    (docs/book/src/python.md, which holds a copy of it, checked by
    scripts/check-book.py and test_docs_figures.py); every line it prints
    must be the chapter's output block after it, figures included."""
    example = example_copying(QUICKSTART)
    shutil.copytree(REPO / "assets", tmp_path / "assets")
    monkeypatch.chdir(tmp_path)
    runpy.run_path(str(pathlib.Path(__file__).with_name("quickstart.py")), run_name="__main__")
    printed = capsys.readouterr().out
    assert len(example.expected) == 3, f"{CHAPTER}: the quick start's output block: {example.expected}"
    compare(printed, example)
    # The README's front page carries the same quick start and output.
    (front,) = [e for e in examples(REPO / "README.md") if e.copy_of == QUICKSTART]
    compare(printed, front)
    assert (tmp_path / "out" / "python-run" / "log.csv").is_file()
