"""The benchmark from Python: a numpy law as a row beside the built-in ones,
and a law that raises failing only its own runs."""

import csv

import numpy as np
import pytest

import servocell
from test_run import ibvs


def numpy_ibvs(features, belief, t):
    """IBVS at the desired features, in numpy (test_run's)."""
    return ibvs(features, belief, t)


def rows(out):
    with open(out / "results.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_a_python_law_is_a_row_beside_the_built_in_ones(tmp_path):
    result = servocell.benchmark(
        "quick", out=tmp_path, law=numpy_ibvs, laws=["malis-transpose", "ibvs"], mode="kinematic"
    )
    assert result["runs"] > 0 and "index.html" in result["files"]
    table = rows(tmp_path)
    laws = {row["law"] for row in table}
    assert laws == {"malis-transpose", "ibvs", "python:numpy_ibvs"}, laws
    mine = [row for row in table if row["law"] == "python:numpy_ibvs"]
    assert all(row["source"] == "python" for row in mine)
    # The numpy IBVS is the built-in ibvs written again: the same outcomes.
    theirs = {(r["task"], r["variant"], r["axis"], r["level"]): r["success"] for r in table if r["law"] == "ibvs"}
    for row in mine:
        assert theirs[(row["task"], row["variant"], row["axis"], row["level"])] == row["success"], row


def test_a_law_that_raises_fails_its_own_runs_and_the_benchmark_goes_on(tmp_path):
    calls = []

    def flaky(features, belief, t):
        calls.append(t)
        if len(calls) % 7 == 0:
            raise ValueError("a bug in the user's law")
        return np.zeros(6)

    servocell.benchmark("quick", out=tmp_path, law=flaky, law_name="flaky", laws=["malis-transpose"], mode="kinematic")
    table = rows(tmp_path)
    mine = [row for row in table if row["law"] == "flaky"]
    assert mine and all(row["failure"] == "law_error" for row in mine), mine
    assert any("ValueError" in row["detail"] for row in mine)
    theirs = [row for row in table if row["law"] == "malis-transpose"]
    assert all(row["failure"] != "law_error" for row in theirs)
    assert all(row["success"] == "true" for row in theirs if row["axis"] == "none")


def test_bad_arguments_name_themselves(tmp_path):
    with pytest.raises(ValueError, match="nonesuch"):
        servocell.benchmark("nonesuch", out=tmp_path)
    with pytest.raises(ValueError, match="hybrid-27"):
        servocell.benchmark("quick", out=tmp_path, laws=["hybrid-27"])
    with pytest.raises(ValueError, match="mode"):
        servocell.benchmark("quick", out=tmp_path, mode="fast")
    with pytest.raises(TypeError, match="callable"):
        servocell.benchmark("quick", out=tmp_path, law=3)
