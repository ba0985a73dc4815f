#!/usr/bin/env python3
"""Memory over many runs in one process (issue #25): resident memory after
the first 50 runs against after all of them, for each kind of work a long
job repeats.

    scripts/soak.py [--runs N] [--gym-steps M] [--kinds physics,benchmark,cell,gym]

- ``physics``: ``servocell.sweep_stereo_physics`` through the full loop, N
  runs of the stereo task cut to 0.3 s (the per-run cost is building the
  loop: physics, camera stage, task, on the process's one renderer), in
  sweeps of 50.
- ``benchmark``: ``servocell.benchmark`` in ``loop`` mode, a suite of the
  rotation about the optical axis cut to 0.3 s with 50 trials, one law,
  repeated until N runs.
- ``cell``: ``Cell.reset`` N times, 3 steps each.
- ``gym``: M steps of ``servocell/VisualServo-v0`` (feature observations,
  random twists; reset when an episode ends).

Each kind prints its resident memory after 50 runs (or 1,000 env steps)
and at the end, and the ratio; the exit code is 1 if a ratio is over 1.10.
Uses the installed ``servocell`` package.
"""

import argparse
import pathlib
import sys
import tempfile
import time

import servocell

ROOT = pathlib.Path(__file__).resolve().parent.parent


def resident_mb() -> float:
    for line in pathlib.Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError("no VmRSS in /proc/self/status")


def short_stereo(folder: pathlib.Path) -> pathlib.Path:
    """The shipped stereo scenario with a 0.3 s task."""
    text = (ROOT / "assets" / "stereo.toml").read_text()
    lines = ["duration_s = 0.3" if line.startswith("duration_s =") else line for line in text.splitlines()]
    path = folder / "short-stereo.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def soak_physics(runs: int, folder: pathlib.Path) -> tuple[float, float]:
    scenario = short_stereo(folder)
    levels, done = [], 0
    while done < runs:
        batch = min(50, runs - done)
        servocell.sweep_stereo_physics(starts=batch, laws=["local-newton"], angles_deg=[3], scenario=scenario)
        done += batch
        if done == 50:
            levels.append(resident_mb())
    levels.append(resident_mb())
    return levels[0], levels[-1]


def soak_benchmark(runs: int, folder: pathlib.Path) -> tuple[float, float]:
    suite = folder / "soak-suite.toml"
    task = ROOT / "assets" / "benchmark" / "optical-axis-rotation.toml"
    suite.write_text(
        f'''name = "soak"
description = "a rotation about the optical axis cut to 0.3 s, 50 trials, for the memory soak"
seed = 1
trials = 50

[[tasks]]
name = "rotation"
scenario = "{task}"
description = "90 degrees about the optical axis, 0.3 s"
variants = [{{ name = "short", set = ["eye_in_hand.start_roll_deg=90", "task.duration_s=0.3"] }}]
'''
    )
    levels, done, round_ = [], 0, 0
    while done < runs:
        result = servocell.benchmark(str(suite), out=folder / f"bench-{round_}", laws=["ibvs"], overwrite=True)
        done += result["runs"]
        round_ += 1
        if not levels and done >= 50:
            levels.append(resident_mb())
    levels.append(resident_mb())
    return levels[0], levels[-1]


def soak_cell(runs: int) -> tuple[float, float]:
    cell = servocell.Cell("stereo", {"runtime.frame_stride": 0})
    levels = []
    for run in range(runs):
        cell.reset(images=False)
        for _ in range(3):
            cell.step(images=False)
        if run + 1 == 50:
            levels.append(resident_mb())
    levels.append(resident_mb())
    return levels[0], levels[-1]


def soak_gym(steps: int) -> tuple[float, float]:
    import gymnasium

    env = gymnasium.make(servocell.ENV_ID)
    env.reset(seed=1)
    levels = []
    for step in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
        if step + 1 == 1000:
            levels.append(resident_mb())
    levels.append(resident_mb())
    env.close()
    return levels[0], levels[-1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=1000, help="runs of each kind (at least 51)")
    parser.add_argument("--gym-steps", type=int, default=100_000, help="steps of the Gymnasium env (at least 1001)")
    parser.add_argument("--kinds", default="physics,benchmark,cell,gym")
    args = parser.parse_args()
    kinds = args.kinds.split(",")
    unknown = set(kinds) - {"physics", "benchmark", "cell", "gym"}
    if unknown:
        parser.error(f"--kinds: unknown {sorted(unknown)}")
    if args.runs <= 50 or args.gym_steps <= 1000:
        parser.error("--runs must be over 50 and --gym-steps over 1000")
    failed = False
    with tempfile.TemporaryDirectory() as scratch:
        folder = pathlib.Path(scratch)
        for kind in kinds:
            started = time.monotonic()
            if kind == "physics":
                first, last = soak_physics(args.runs, folder)
                what = f"{args.runs} physics-sweep runs"
            elif kind == "benchmark":
                first, last = soak_benchmark(args.runs, folder)
                what = f"{args.runs}+ benchmark runs"
            elif kind == "cell":
                first, last = soak_cell(args.runs)
                what = f"{args.runs} Cell resets"
            else:
                first, last = soak_gym(args.gym_steps)
                what = f"{args.gym_steps} env steps"
            ratio = last / first
            failed |= ratio > 1.10
            print(
                f"soak: {what}: {first:.1f} MB after the first {'1000 steps' if kind == 'gym' else '50'}, "
                f"{last:.1f} MB at the end ({ratio:.3f}x) in {time.monotonic() - started:.0f} s",
                flush=True,
            )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
