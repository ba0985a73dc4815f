"""Sweeps as plain dicts of numpy columns; the user guide's quick start
prints what the guide says it prints."""

import pathlib
import runpy
import shutil
import subprocess

import numpy as np
import pytest

import servocell
from conftest import REPO
from test_docs_figures import CHAPTER, QUICKSTART, compare, example_copying, examples


def test_sweep_stereo():
    r = servocell.sweep_stereo(points=20, laws=["local-newton", "global-newton"], types=["-y/+y"], angles_deg=[0, 10])
    assert r["law"] == ["local-newton", "local-newton", "global-newton", "global-newton"]
    assert r["percent"][0] == 100.0 and np.all(r["total"] == 20) and not r["interrupted"]
    offset = servocell.sweep_stereo_offset(points=10, laws=["local-newton"], offsets_cm=[0, 4], directions=2)
    assert offset["percent"][0] == 100.0


def test_sweep_eye_in_hand():
    r = servocell.sweep_eye_in_hand(trials=4, levels=[0.0, 0.5], laws=["malis-transpose", "ibvs"])
    assert r["law"] == ["malis-transpose", "malis-transpose", "ibvs", "ibvs"]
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


def test_the_cli_and_python_refuse_the_same_values_naming_the_same_parameter(servocell_bin, tmp_path):
    """One check per parameter, the library's: a value out of bounds is
    refused by `servocell sweep` (exit code 2, one line naming the flag) and
    by the Python sweep (ValueError naming the keyword) with the same words,
    before any work."""
    cases = [
        (["stereo", "--dt", "0.5"], servocell.sweep_stereo, {"dt": 0.5}, "--dt", "dt = 0.5",
         "not a number from 0.0001 to 0.1 s"),
        (["stereo", "--t-max", "4000"], servocell.sweep_stereo, {"t_max": 4000.0}, "--t-max", "t_max = 4000",
         "not a duration in (0, 3600] s"),
        (["stereo", "--points", "0"], servocell.sweep_stereo, {"points": 0}, "--points", "points = 0",
         "not a whole number from 1 to 1000000"),
        (["stereo", "--angles", "0:95:95"], servocell.sweep_stereo, {"angles_deg": [0, 95]}, "--angles",
         "angles_deg: 95 is", "95 is outside [0, 90) degrees"),
        (["stereo", "--laws", "local-newton,local-newton"], servocell.sweep_stereo,
         {"laws": ["local-newton", "local-newton"]}, "--laws", "laws:", "'local-newton' is given twice"),
        (["stereo-offset", "--directions", "1001"], servocell.sweep_stereo_offset, {"directions": 1001},
         "--directions", "directions = 1001", "not a whole number from 1 to 1000"),
        (["stereo", "--mode", "physics", "--starts", "1001"], servocell.sweep_stereo_physics, {"starts": 1001},
         "--starts", "starts = 1001", "not a whole number from 1 to 1000"),
        (["eye-in-hand", "--dt", "0.6"], servocell.sweep_eye_in_hand, {"dt": 0.6}, "--dt", "dt = 0.6",
         "not a step from 0.0001 to 0.5 seconds"),
        (["eye-in-hand", "--levels", "1.5"], servocell.sweep_eye_in_hand, {"levels": [1.5]}, "--levels", "levels: 1.5 is",
         "not a level in [0, 1]"),
        (["eye-in-hand", "--levels", "0.5,0.5"], servocell.sweep_eye_in_hand, {"levels": [0.5, 0.5]}, "--levels", "levels:",
         "'0.5' is given twice"),
    ]
    out = tmp_path / "never-written"
    for args, sweep, keywords, flag, named, words in cases:
        done = subprocess.run(
            [str(servocell_bin), "sweep", *args, "--out", str(out)], capture_output=True, text=True, timeout=120
        )
        assert done.returncode == 2, (args, done.stderr)
        assert len(done.stderr.strip().splitlines()) == 1, (args, done.stderr)
        assert flag in done.stderr and words in done.stderr, (args, done.stderr)
        with pytest.raises(ValueError) as caught:
            sweep(**keywords)
        assert named in str(caught.value) and words in str(caught.value), (keywords, str(caught.value))
    assert not out.exists()


def test_old_spellings_load_with_a_future_warning(tmp_path):
    """A file, an override and a function in the old words work as the new
    ones, each with a FutureWarning that names the new spelling."""
    old = tmp_path / "old.toml"
    old.write_text('[task]\nkind = "wrist"\n[kim]\nerror_angle_deg = 3.0\n')
    with pytest.warns(FutureWarning) as caught:
        scenario = servocell.load_scenario(str(old), overrides={"malis.law": "hybrid-22"})
    messages = [str(w.message) for w in caught]
    for new in ('write task.kind = "eye-in-hand"', "write [stereo]", "write --set eye_in_hand.law", "malis-decoupled"):
        assert any(new in m for m in messages), (new, messages)
    assert scenario["task"]["kind"] == "eye-in-hand"
    assert scenario["eye_in_hand"]["law"] == "malis-decoupled" and scenario["stereo"]["error_angle_deg"] == 3.0
    with pytest.warns(FutureWarning, match="sweep_eye_in_hand"):
        r = servocell.sweep_hybrid(trials=1, levels=[0.0], laws=["hybrid-26"])
    assert r["law"] == ["malis-transpose"]
