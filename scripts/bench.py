#!/usr/bin/env python3
"""Every benchmark of servocell and, where installed, its peers, in one
run on one machine: `cargo bench` for each bench in benches/ (release
builds), then the peer scripts in benches/peers/ (MuJoCo, PyBullet) and
OpenCV's blobs (inside the vision bench). Prints a headline table (the
median of each figure beside the peer's, measured in this run) and writes
it with every bench's full output to out/bench/report.md.

    python3 scripts/bench.py [--only physics,render,...] [--out DIR]

The peers are never dependencies: a missing one is reported as skipped
(`pip install mujoco pybullet numpy opencv-python-headless` to add them).
The numpy Kim sweep also checks its counts against `servocell sweep stereo`
(it fails, and says so in the report, if they differ).
The benches took 6 minutes on 2 cores in the book's figures run, most of
it `stereo_sweep`, `closed_loop` and `run_cost` (the per-run cost of a
batch job); `soak`, memory over 1,000 runs, takes about one more.
"""

import argparse
import os
import re
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BENCHES = ["physics", "render", "vision", "closed_loop", "stereo_sweep", "eye_in_hand_sweep"]
PEERS = {
    "mujoco": ["benches/peers/mujoco_step.py"],
    "pybullet": ["benches/peers/pybullet_step_render.py"],
    "numpy": ["benches/peers/numpy_kim_sweep.py"],
    # The Gymnasium env, vectorised, beside MuJoCo's Reacher-v5 (needs the
    # Python package installed: scripts/build-python.sh).
    "vector_env": ["benches/vector_env.py"],
    # What a batch job pays per run through the full loop (physics-sweep
    # shards under os.wait4's accounting), llvmpipe's worker threads on and off.
    "run_cost": ["benches/run_cost.py"],
    # Saving and restoring a Python cell (Cell.save / Cell.restore).
    "cell_state": ["benches/cell_state.py"],
    # Resident memory over 1,000 physics-sweep runs through the full loop in
    # one process (scripts/soak.py has the other kinds of work too).
    "soak": ["scripts/soak.py", "--kinds", "physics", "--runs", "1000"],
}

# The Kim sweep's slice (benches/stereo_sweep.rs, benches/peers/numpy_kim_sweep.py).
SLICE_EARLY = r"slice .*?, early exits: median ([\d.]+) trajectories/s"
SLICE_FULL = r"slice .*?, full integration: median ([\d.]+) trajectories/s"
NUMPY_SLICE = r"numpy kim sweep slice .*?([\d.]+) trajectories/s"

# (label, (section, pattern), (section, pattern)): the first figure over the second.
RATIOS = [
    ("Kim sweep slice, early exits / numpy", ("stereo_sweep", SLICE_EARLY), ("numpy", NUMPY_SLICE)),
    ("Kim sweep slice, full integration / numpy", ("stereo_sweep", SLICE_FULL), ("numpy", NUMPY_SLICE)),
]

# (label, section, pattern whose first group is the figure, unit)
HEADLINES = [
    ("physics step, 6-DOF arm", "physics", r"servocell_arm \(6-DOF\): step median ([\d.]+) µs", "µs"),
    ("  MuJoCo, same arm", "mujoco", r"mujoco servocell_arm \(6-DOF\): step median ([\d.]+) us", "µs"),
    ("  PyBullet, same arm", "pybullet", r"pybullet step: median ([\d.]+) us", "µs"),
    ("physics step, KUKA iiwa", "physics", r"kuka_iiwa \(7-DOF\): step median ([\d.]+) µs", "µs"),
    ("  MuJoCo, same arm", "mujoco", r"mujoco kuka_iiwa \(7-DOF\): step median ([\d.]+) us", "µs"),
    ("render 3 views + read-back", "render", r"render \+ read-back, all 3 views\s+median\s+([\d.]+) ms", "ms"),
    ("  PyBullet TinyRenderer, 3 views", "pybullet", r"pybullet render 3 views: median ([\d.]+) ms", "ms"),
    ("render, stereo task's cycle: the pair in 141x141 windows", "render",
     r"stereo pair in windows, wrist skipped\s+median\s+([\d.]+) ms", "ms"),
    ("marker detection, 640x480", "vision", r"servocell\s+640x480.*?median ([\d.]+) ms", "ms"),
    ("  OpenCV, same frame", "vision", r"opencv .*?median ([\d.]+) ms", "ms"),
    ("perception to command, stereo task (median / p99)", "closed_loop",
     r"(?s)stereo\.toml \(lockstep.*?\| perception_to_command \| ([\d.]+ \| [\d.]+) \|", "ms"),
    ("perception to command, eye-in-hand task (median / p99)", "closed_loop",
     r"(?s)wrist\.toml \(lockstep.*?\| perception_to_command \| ([\d.]+ \| [\d.]+) \|", "ms"),
    ("  steady state (median / p99)", "closed_loop",
     r"(?s)stereo\.toml \(lockstep.*?\| perception_to_command_steady \| ([\d.]+ \| [\d.]+) \|", "ms"),
    ("  acquisition (median / p99)", "closed_loop",
     r"(?s)stereo\.toml \(lockstep.*?\| perception_to_command_acquisition \| ([\d.]+ \| [\d.]+) \|", "ms"),
    ("real-time factor, stereo task, saving frames and animation", "closed_loop",
     r"stereo\.toml \(lockstep, saving.*?median ([\d.]+)x", "×"),
    ("real-time factor, eye-in-hand task, saving frames and animation", "closed_loop",
     r"wrist\.toml \(lockstep, saving.*?median ([\d.]+)x", "×"),
    ("real-time factor, stereo task, the loop alone", "closed_loop", r"stereo\.toml \(lockstep, [\d.]+ s.*?median ([\d.]+)x", "×"),
    ("real-time factor, eye-in-hand task, the loop alone", "closed_loop", r"wrist\.toml \(lockstep, [\d.]+ s.*?median ([\d.]+)x", "×"),
    ("Kim sweep, trajectories/s", "stereo_sweep", r"median [\d.]+ s, ([\d.]+) trajectories/s", "/s"),
    ("Kim sweep slice, early exits, trajectories/s", "stereo_sweep", SLICE_EARLY, "/s"),
    ("Kim sweep slice, full integration, trajectories/s", "stereo_sweep", SLICE_FULL, "/s"),
    ("  numpy, same slice, full integration", "numpy", NUMPY_SLICE, "/s"),
    ("Malis sweep, trajectories/s", "eye_in_hand_sweep", r"median [\d.]+ s, ([\d.]+) trajectories/s", "/s"),
    ("a physics-sweep run through the full loop, core-s at the margin", "run_cost",
     r"run cost, servocell's default.*?: ([\d.]+) core-s", "core-s"),
    ("  with llvmpipe's worker per core (LP_NUM_THREADS=2)", "run_cost", r"run cost, LP_NUM_THREADS=2: ([\d.]+) core-s", "core-s"),
    ("Kim's Section V through the loop, core-hours", "run_cost",
     r"run cost, servocell's default.*?Section V ([\d.]+) core-hours", "core-h"),
    ("vector env, 2 stereo cells, features only, env steps/s", "vector_env", r"\| features only \| [\d.]+ \| [\d.]+ \| ([\d.]+) \|", "/s"),
    ("  SyncVectorEnv of the env", "vector_env", r"\| features only \| [\d.]+ \| ([\d.]+) \|", "/s"),
    ("vector env, 2 stereo cells, a 640x480 image, env steps/s", "vector_env", r"\| 640x480 image \| [\d.]+ \| [\d.]+ \| ([\d.]+) \|", "/s"),
    ("  MuJoCo Reacher-v5, rgb_array 640x480, SyncVectorEnv", "vector_env", r"\| features only \| [\d.]+ \| [\d.]+ \| [\d.]+ \| ([\d.]+) \|", "/s"),
    ("  the vector env, features projected (not detected)", "vector_env", r"\| features only \| [\d.]+ \| [\d.]+ \| [\d.]+ \| [^|]+ \| ([\d.]+) \|", "/s"),
    ("resident memory over 1,000 physics-sweep runs in one process: after 50 / after 1,000", "soak",
     r"soak: 1000 physics-sweep runs: ([\d.]+) MB after the first 50, ([\d.]+) MB at the end", "MB"),
    ("a Python cell's save, stereo, every camera, µs", "cell_state", r"\| stereo, every camera whole \| ([\d.]+) \|", "µs"),
    ("  its restore, µs", "cell_state", r"\| stereo, every camera whole \| [\d.]+ \| ([\d.]+) \|", "µs"),
]


def run(command, timeout_s):
    started = time.monotonic()
    try:
        done = subprocess.run(
            command, cwd=ROOT, capture_output=True, text=True, timeout=timeout_s, check=False
        )
        text = done.stdout + ("" if done.returncode == 0 else f"\n(exit code {done.returncode})\n{done.stderr[-2000:]}")
    except subprocess.TimeoutExpired:
        text = f"(timed out after {timeout_s} s)"
    return text, time.monotonic() - started


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", default=",".join(BENCHES + list(PEERS)), help="comma-separated sections")
    parser.add_argument("--out", default=os.path.join(ROOT, "out/bench"))
    args = parser.parse_args()
    only = [name for name in args.only.split(",") if name]
    unknown = [name for name in only if name not in BENCHES and name not in PEERS]
    if unknown:
        parser.error(f"unknown sections {unknown}: choose from {BENCHES + list(PEERS)}")

    outputs = {}
    for name in only:
        if name in BENCHES:
            command = ["cargo", "bench", "--quiet", "--bench", name]
        else:
            command = [sys.executable, *PEERS[name]]
        print(f"bench: {name} ...", file=sys.stderr, flush=True)
        outputs[name], seconds = run(command, timeout_s=1800)
        print(f"bench: {name} took {seconds:.0f} s", file=sys.stderr, flush=True)

    with open("/proc/cpuinfo") as cpuinfo:
        model = next((line.split(":", 1)[1].strip() for line in cpuinfo if line.startswith("model name")), "?")
    with open("/proc/loadavg") as loadavg:
        load = loadavg.read().split()[:3]
    lines = [
        "# servocell benchmarks",
        "",
        f"machine: {model}, {os.cpu_count()} hardware threads; load average at the end {' '.join(load)}; "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}",
        "",
        "| figure | median |",
        "|---|---|",
    ]
    for label, section, pattern, unit in HEADLINES:
        if section not in outputs:
            continue
        found = re.search(pattern, outputs[section])
        figure = " / ".join(found.groups()).replace(" | ", " / ") + " " + unit if found else "not measured (see below)"
        lines.append(f"| {label} | {figure} |")
    for label, (section, pattern), (peer, peer_pattern) in RATIOS:
        if section not in outputs or peer not in outputs:
            continue
        ours, theirs = re.search(pattern, outputs[section]), re.search(peer_pattern, outputs[peer])
        figure = f"{float(ours.group(1)) / float(theirs.group(1)):.0f}×" if ours and theirs else "not measured (see below)"
        lines.append(f"| {label} | {figure} |")
    for name, text in outputs.items():
        lines += ["", f"## {name}", "", "```", text.strip(), "```"]
    report = "\n".join(lines) + "\n"
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "report.md")
    with open(path + ".tmp", "w") as file:
        file.write(report)
    os.replace(path + ".tmp", path)
    print(lines[2])
    print("\n".join(line for line in lines if line.startswith("|")))
    print(f"wrote {os.path.relpath(path, ROOT)}")


if __name__ == "__main__":
    main()
