"""The overhead of a Python `Cell.step` against the same step in Rust.

Both sides run the same loop work per step on the stereo scenario: command
the arm (a twist resolved at the measured joints), one camera period of
physics at 1 kHz, render and read back the three cameras, the faults, the
task's perception and its law. The Rust side is `Cell.step_many(N, ...)`, N
steps inside one call; the Python side is N calls of `Cell.step(...)`, each
also converting the action and building the observation dict (numpy
features, belief, joints, and the zero-copy image views). The overhead is
the difference per step, reported as the median over repetitions and as a
share of the camera period (goal: under 10 %).

    python3 benches/python_step.py [--steps 60] [--repeats 7] [--scenario assets/stereo.toml]
"""

import argparse
import json
import os
import platform
import statistics
import time

import numpy as np

import servocell


def main() -> None:
    here = os.path.dirname(os.path.abspath(__file__))
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=os.path.join(here, "..", "assets", "stereo.toml"))
    parser.add_argument("--steps", type=int, default=60)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()

    cell = servocell.Cell(args.scenario, {"runtime.frame_stride": 0})
    period_ms = cell.period * 1e3
    twist = np.array([0.01, 0.0, 0.0, 0.0, 0.0, 0.0])  # a slow, constant move: same work every step
    rust, python, python_no_images = [], [], []
    for _ in range(args.repeats):
        cell.reset()
        rust.append(cell.step_many(args.steps, twist=twist) / args.steps * 1e3)
        cell.reset()
        start = time.perf_counter()
        for _ in range(args.steps):
            cell.step(twist=twist)
        python.append((time.perf_counter() - start) / args.steps * 1e3)
        cell.reset()
        start = time.perf_counter()
        for _ in range(args.steps):
            cell.step(twist=twist, images=False)
        python_no_images.append((time.perf_counter() - start) / args.steps * 1e3)
    # The Python side's own work in isolation: building the observation.
    observe = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        for _ in range(args.steps):
            cell.observation()
        observe.append((time.perf_counter() - start) / args.steps * 1e3)
    overhead = [p - r for p, r in zip(python, rust)]
    overhead_no_images = [p - r for p, r in zip(python_no_images, rust)]
    result = {
        "scenario": os.path.relpath(args.scenario),
        "steps": args.steps,
        "repeats": args.repeats,
        "camera_period_ms": period_ms,
        "rust_step_ms_median": statistics.median(rust),
        "python_step_ms_median": statistics.median(python),
        "python_overhead_ms_median": statistics.median(overhead),
        "python_overhead_percent_of_period": 100 * statistics.median(overhead) / period_ms,
        "python_overhead_no_images_ms_median": statistics.median(overhead_no_images),
        "observation_dict_ms_median": statistics.median(observe),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.python_implementation()} {platform.python_version()}",
    }
    print(json.dumps(result, indent=2))
    goal = 0.1 * period_ms
    verdict = "within" if result["python_overhead_ms_median"] < goal else "OVER"
    print(f"bench_step: Python step overhead {result['python_overhead_ms_median']:.3f} ms per step, "
          f"{result['python_overhead_percent_of_period']:.2f} % of the {period_ms:.1f} ms camera period ({verdict} the 10 % goal)")


if __name__ == "__main__":
    main()
