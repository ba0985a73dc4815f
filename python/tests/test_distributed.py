"""servocell.distributed: a sweep as Ray tasks on a local cluster, merged by
``servocell report``, equals the sweep run in one process."""

import pathlib
import signal
import subprocess
import sys
import time

import pytest

ray = pytest.importorskip("ray", reason="Ray is installed by scripts/setup.sh --tests")

from servocell.distributed import ShardFailed, run_sweep  # noqa: E402


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False)
    yield
    ray.shutdown()


def physics_args(tmp_path: pathlib.Path, duration_s: float = 1.5, starts: int = 2) -> list:
    """A small physics sweep: 2 laws × 2 angles × `starts` starts, runs of
    `duration_s` simulated seconds."""
    scenario = tmp_path / "short.toml"
    scenario.write_text(f"[task]\nduration_s = {duration_s}\nsettle_s = 0.0\n")
    return [
        "sweep", "stereo", "--mode", "physics", "--scenario", str(scenario),
        "--starts", str(starts), "--angles", "3:11:8", "--laws", "global-newton,local-newton",
    ]


def test_a_physics_sweep_in_4_ray_shards_equals_one_process(local_ray, servocell_bin, tmp_path):
    args = physics_args(tmp_path)
    whole = tmp_path / "whole"
    subprocess.run([str(servocell_bin), *args, "--out", str(whole)], check=True, capture_output=True)
    # Shard 1 fails on its first attempt (before doing anything): the driver
    # retries it with --resume.
    marker = tmp_path / "failed-once"
    flaky = tmp_path / "flaky-servocell"
    flaky.write_text(
        "#!/usr/bin/env bash\n"
        f'if [[ " $* " == *" --shard 1/4 "* && ! -e {marker} ]]; then touch {marker}; exit 1; fi\n'
        f'exec {servocell_bin} "$@"\n'
    )
    flaky.chmod(0o755)
    seen = []
    result = run_sweep(
        args, 4, tmp_path / "ray", binary=flaky, progress=lambda *p: seen.append(p), poll_s=0.2
    )
    assert result.attempts == [1, 2, 1, 1]
    assert (result.out / "physics_results.csv").read_bytes() == (whole / "physics_results.csv").read_bytes()
    assert (result.out / "physics.png").is_file()
    summary = (result.out / "summary.md").read_text()
    assert "merged by `servocell report` from 4 shard journals" in summary
    assert seen and seen[-1][1] == 8
    # Every shard kept its journal, each with its own cases only.
    assert [len((d / "cases.jsonl").read_text().splitlines()) - 1 for d in result.shard_dirs] == [2, 2, 2, 2]


def test_a_benchmark_in_3_ray_shards_equals_one_process(local_ray, servocell_bin, tmp_path):
    args = ["benchmark", "--quick", "--mode", "kinematic"]
    whole = tmp_path / "whole"
    subprocess.run([str(servocell_bin), *args, "--out", str(whole)], check=True, capture_output=True)
    result = run_sweep(args, 3, tmp_path / "ray", binary=servocell_bin, progress=None, poll_s=0.2)
    for name in ("results.csv", "results.json", "index.html"):
        assert (result.out / name).read_bytes() == (whole / name).read_bytes(), name


def test_a_bad_sweep_fails_at_once_without_retries(local_ray, servocell_bin, tmp_path):
    with pytest.raises(ShardFailed, match=r"\(exit code 2\) after 1 attempt"):
        run_sweep(
            ["sweep", "stereo", "--points", "0"], 2, tmp_path / "bad", binary=servocell_bin, progress=None
        )
    with pytest.raises(ValueError, match="--shard"):
        run_sweep(["sweep", "stereo", "--shard", "0/2"], 2, tmp_path / "bad", binary=servocell_bin)


def journal_cases(shards: pathlib.Path) -> int:
    """Finished cases in the shards' journals (whole lines but the headers)."""
    total = 0
    for journal in shards.glob("*/cases.jsonl"):
        lines = journal.read_bytes().split(b"\n")
        total += len(lines) - 2  # the header, and the empty piece after the last newline
    return total


def test_the_driver_stopped_by_ctrl_c_resumes_where_it_stopped(servocell_bin, tmp_path):
    # Enough cases that the stop reaches the shards while some are left: a
    # case of 6 s simulated takes about 0.3 s of wall time, and with 8 cases
    # every one could finish before the signal did (it happened).
    cases = 2 * 2 * 8
    args = physics_args(tmp_path, duration_s=6.0, starts=8)
    whole = tmp_path / "whole"
    subprocess.run([str(servocell_bin), *args, "--out", str(whole)], check=True, capture_output=True)
    out = tmp_path / "driver"
    driver = [
        sys.executable, "-m", "servocell.distributed", "--shards", "2", "--out", str(out),
        "--binary", str(servocell_bin), "--", *args,
    ]
    first = subprocess.Popen(driver, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    started = time.monotonic()
    while journal_cases(out / "shards") < 2 if (out / "shards").exists() else True:
        assert first.poll() is None, first.communicate()
        assert time.monotonic() - started < 180, "no case finished"
        time.sleep(0.1)
    first.send_signal(signal.SIGINT)
    _, stderr = first.communicate(timeout=240)
    assert first.returncode == 130, stderr
    kept = journal_cases(out / "shards")
    assert 2 <= kept < cases, stderr
    # Every journal ends with a whole line: the shards were stopped cleanly.
    for journal in (out / "shards").glob("*/cases.jsonl"):
        assert journal.read_bytes().endswith(b"\n")
    second = subprocess.run(driver, capture_output=True, text=True, timeout=300)
    assert second.returncode == 0, second.stderr
    assert journal_cases(out / "shards") == cases
    assert (out / "physics_results.csv").read_bytes() == (whole / "physics_results.csv").read_bytes()
