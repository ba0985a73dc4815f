"""What saving and restoring a Python cell costs: `Cell.save()` and
`Cell.restore(state)`, beside one `Cell.step` of the same cell.

For each shipped scenario (the stereo cell rendering every camera whole, the
stereo cell rendering only what its task reads, the wrist cell), the cell is
stepped a few times, then saved and restored `--repeats` times; it reports
the medians, in µs, and one step's median, in ms. A save copies the physics
world and shares the last images (they are not copied); the frame sets
`faults.delay_frames` holds back would be copied too (none here).

    python3 benches/cell_state.py [--repeats 200]
"""

import argparse
import os
import platform
import statistics
import time

import servocell


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()
    with open("/proc/cpuinfo") as cpuinfo:
        model = next((line.split(":", 1)[1].strip() for line in cpuinfo if line.startswith("model name")), "?")
    print(f"machine: {model}, {os.cpu_count()} hardware threads, Python {platform.python_version()}")
    print("| cell | save, µs | restore, µs | a step, ms |")
    print("|---|---|---|---|")
    for label, scenario, render in (
        ("stereo, every camera whole", "stereo", None),
        ("stereo, the task's windows only", "stereo", []),
        ("wrist, every camera whole", "wrist", None),
    ):
        cell = servocell.Cell(scenario, {"runtime.frame_stride": 0}, render=render)
        o = cell.observation()
        steps = []
        for _ in range(10):
            started = time.perf_counter()
            o = cell.step(twist=o["law_twist"], frame=o["law_frame"])
            steps.append(time.perf_counter() - started)
        saves, restores = [], []
        for _ in range(args.repeats):
            started = time.perf_counter()
            state = cell.save()
            saves.append(time.perf_counter() - started)
            started = time.perf_counter()
            cell.restore(state, images=False)
            restores.append(time.perf_counter() - started)
        print(
            f"| {label} | {1e6 * statistics.median(saves):.1f} | {1e6 * statistics.median(restores):.1f}"
            f" | {1e3 * statistics.median(steps):.2f} |"
        )


if __name__ == "__main__":
    main()
