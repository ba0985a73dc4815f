#!/usr/bin/env python3
"""What one run through the full loop costs a batch job (issue #28): the
core-seconds (user + system CPU time of the process and its threads) and
the resident memory of a physics-sweep shard, at the margin.

    python3 benches/run_cost.py [--repeats 3]

Runs shard 0/64 (21 runs) and shard 0/16 (84 runs, the first 21 among
them) of Kim's Section V through the loop (`sweep stereo --mode physics
--starts 1 --angles 0:30:2 --types representatives`, all four laws: the
10 s task, stopped 1 s after it converges), alternately, `--repeats` times
each, and reports the medians and the cost of a run at the margin, (cost
of 84 - cost of 21) / 63, which leaves out what a process pays once (the
renderer, sampling the start). Each size runs twice: as servocell runs it
(llvmpipe rasterising on the render thread) and with `LP_NUM_THREADS=2`
(a rasteriser worker per core, llvmpipe's own default), side by side. The
full Section V (1,344,000 runs) through the loop is then the marginal cost
times 1,344,000.

Builds the release binary first (`cargo build --release`).
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BINARY = os.path.join(ROOT, "target", "release", "servocell")
SWEEP = [
    "sweep", "stereo", "--mode", "physics", "--starts", "1", "--angles", "0:30:2",
    "--types", "representatives", "--laws", "global-newton,global-gradient,local-newton,local-gradient",
]
SIZES = {64: 21, 16: 84}  # shard count N: the runs of shard 0/N
SECTION_V_RUNS = 1_344_000


def measure(shards: int, env: dict, out: str) -> tuple[float, float, float]:
    """One shard's (core-seconds, wall seconds, max resident MB)."""
    command = [BINARY, *SWEEP, "--shard", f"0/{shards}", "--out", out, "--overwrite"]
    started = time.monotonic()
    child = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    _, status, usage = os.wait4(child.pid, 0)
    wall = time.monotonic() - started
    stderr = child.stderr.read()
    child.stderr.close()
    if os.waitstatus_to_exitcode(status) != 0:
        sys.exit(f"run_cost: {' '.join(command)} failed:\n{stderr[-2000:]}")
    return usage.ru_utime + usage.ru_stime, wall, usage.ru_maxrss / 1024


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error(f"--repeats {args.repeats}: give at least 1")
    subprocess.run(["cargo", "build", "--release", "--quiet"], cwd=ROOT, check=True)

    variants = {"servocell's default (rasteriser on the render thread)": {}, "LP_NUM_THREADS=2": {"LP_NUM_THREADS": "2"}}
    samples = {(variant, shards): [] for variant in variants for shards in SIZES}
    with tempfile.TemporaryDirectory() as scratch:
        for _ in range(args.repeats):
            for variant, extra in variants.items():
                env = {key: value for key, value in os.environ.items() if key != "LP_NUM_THREADS"}
                env.update(extra)
                for shards in SIZES:
                    samples[variant, shards].append(measure(shards, env, os.path.join(scratch, f"s{shards}")))

    cpu = os.cpu_count()
    with open("/proc/cpuinfo") as cpuinfo:
        model = next((line.split(":", 1)[1].strip() for line in cpuinfo if line.startswith("model name")), "?")
    print(f"machine: {model}, {cpu} hardware threads; load average {' '.join(open('/proc/loadavg').read().split()[:3])}")
    print(f"physics-sweep shards, {args.repeats} alternating runs each, medians:")
    print("| rasteriser | runs | core-s | wall s | max RSS MB | core-s per run at the margin | Section V through the loop, core-hours |")
    print("|---|---|---|---|---|---|---|")
    summaries = []
    for variant in variants:
        medians = {
            shards: [statistics.median(s[i] for s in samples[variant, shards]) for i in range(3)] for shards in SIZES
        }
        small, large = medians[64], medians[16]
        margin = (large[0] - small[0]) / (SIZES[16] - SIZES[64])
        for shards, runs in SIZES.items():
            core, wall, rss = medians[shards]
            tail = f"{margin:.3f} | {margin * SECTION_V_RUNS / 3600:.0f}" if shards == 16 else " | "
            print(f"| {variant} | {runs} | {core:.2f} | {wall:.2f} | {rss:.0f} | {tail} |")
        summaries.append(
            f"run cost, {variant}: {margin:.3f} core-s a run at the margin, "
            f"Section V {margin * SECTION_V_RUNS / 3600:.0f} core-hours"
        )
    print("\n".join(summaries))


if __name__ == "__main__":
    main()
