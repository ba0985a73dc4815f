"""Memory stays flat over many runs in one process (#25): a loop rebuilt
150 times (Cell.reset builds the physics, the camera stage and the task
again, on the one renderer of the process) ends within 10 % of its
resident memory after the first 50."""

import pathlib

import servocell


def resident_mb() -> float:
    for line in pathlib.Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS in /proc/self/status")


def test_memory_is_flat_over_150_loop_builds():
    cell = servocell.Cell("stereo", {"runtime.frame_stride": 0})
    levels = []
    for run in range(150):
        cell.reset(images=False)
        for _ in range(3):
            cell.step(images=False)
        if run + 1 in (50, 150):
            levels.append(resident_mb())
    after_50, after_150 = levels
    assert after_150 <= 1.10 * after_50, f"{after_50:.1f} MB after 50 builds, {after_150:.1f} MB after 150"
