"""Environment steps per second of the Gymnasium env, vectorised, beside a
MuJoCo env, side by side in one run on one machine.

Each figure is env steps per second (vector steps × envs), the median over
repetitions of a fixed number of vector steps with a zero twist (the same
work every step) on the stereo task, for two observations:

- features only (``features``, ``features_valid``, ``joints``);
- a 640x480 image (``stereo_left``) with the features.

Three ways to run servocell's envs:

- ``SyncVectorEnv`` of ``VisualServoEnv`` as it was before the env learnt
  to render only what it needs: every camera (the wrist camera too) whole
  on every step. It is today's env with its cell built by ``Cell(...,
  render=None)``, which is what the env built then;
- ``SyncVectorEnv`` of ``VisualServoEnv`` now;
- ``VisualServoVectorEnv`` (``gymnasium.make_vec``): the cells stepped in
  Rust threads by one call;
- the same with ``features="projected"``: the features projected from the
  TRUE geometry, not detected, with no image rendered for perception (the
  observed image is still rendered). A different experiment, in its own
  column.

The peer is Gymnasium's ``Reacher-v5`` under ``SyncVectorEnv``, rendering an
``rgb_array`` of 640x480 every step (``MUJOCO_GL=egl``: Mesa's llvmpipe
here), skipped when mujoco is not installed (``pip install
"gymnasium[mujoco]"``).

    python3 benches/vector_env.py [--envs 2] [--steps 40] [--repeats 5]
"""

import argparse
import os
import platform
import statistics
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import servocell  # noqa: E402
from servocell.gym import VisualServoEnv  # noqa: E402

FEATURES = ("features", "features_valid", "joints")
IMAGE = ("features", "images")
SETTINGS = {"runtime.frame_stride": 0, "task.duration_s": 1000}


def servocell_env(observation, every_camera=False):
    kwargs = {"observation": observation}
    if "images" in observation:
        kwargs["cameras"] = ("stereo_left",)
    env = VisualServoEnv("stereo", SETTINGS, **kwargs)
    if every_camera:
        # The env before it rendered only what it needs: a cell that renders
        # every camera whole (the first reset builds it).
        env._rendered = None
    return env


def steps_per_second(envs, steps, repeats, render=False):
    n = envs.num_envs
    envs.reset(seed=0)
    actions = np.zeros(envs.action_space.shape, dtype=envs.action_space.dtype)
    for _ in range(3):
        envs.step(actions)
        if render:
            envs.render()
    rates = []
    for _ in range(repeats):
        started = time.perf_counter()
        for _ in range(steps):
            envs.step(actions)
            if render:
                envs.render()
        rates.append(n * steps / (time.perf_counter() - started))
    envs.close()
    return statistics.median(rates)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=2)
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    n, steps, repeats = args.envs, args.steps, args.repeats

    with open("/proc/cpuinfo") as cpuinfo:
        model = next((line.split(":", 1)[1].strip() for line in cpuinfo if line.startswith("model name")), "?")
    print(f"machine: {model}, {os.cpu_count()} hardware threads, Python {platform.python_version()}")
    print(f"{n} envs, {steps} vector steps x {repeats} repeats, median env steps/s")
    rows = []
    for label, observation in (("features only", FEATURES), ("640x480 image", IMAGE)):
        before = steps_per_second(
            gym.vector.SyncVectorEnv([lambda: servocell_env(observation, every_camera=True)] * n), steps, repeats
        )
        sync = steps_per_second(gym.vector.SyncVectorEnv([lambda: servocell_env(observation)] * n), steps, repeats)
        kwargs = {"cameras": ("stereo_left",)} if "images" in observation else {}
        native = steps_per_second(
            gym.make_vec(servocell.ENV_ID, num_envs=n, scenario="stereo", overrides=SETTINGS, observation=observation, **kwargs),
            steps,
            repeats,
        )
        projected = steps_per_second(
            gym.make_vec(
                servocell.ENV_ID, num_envs=n, scenario="stereo", overrides=SETTINGS, observation=observation,
                features="projected", **kwargs,
            ),
            steps,
            repeats,
        )
        rows.append((label, before, sync, native, projected))
    try:
        import imageio  # noqa: F401  (gymnasium's MuJoCo renderer needs it)
        import mujoco  # noqa: F401

        reacher = steps_per_second(
            gym.vector.SyncVectorEnv(
                [lambda: gym.make("Reacher-v5", render_mode="rgb_array", width=640, height=480)] * n
            ),
            steps,
            repeats,
            render=True,
        )
    except ImportError:
        reacher = None
    print(
        "| observation | SyncVectorEnv, every camera (before) | SyncVectorEnv now | VisualServoVectorEnv"
        " | MuJoCo Reacher-v5, rgb_array 640x480 | VisualServoVectorEnv, features projected (not detected) |"
    )
    print("|---|---|---|---|---|---|")
    for label, before, sync, native, projected in rows:
        peer = f"{reacher:.1f}" if reacher else 'not installed (pip install "gymnasium[mujoco]")'
        print(f"| {label} | {before:.1f} | {sync:.1f} | {native:.1f} | {peer} | {projected:.1f} |")
    for label, before, sync, native, projected in rows:
        ratio = f", {native / reacher:.1f}x MuJoCo" if reacher else ""
        projected_ratio = f", {projected / reacher:.1f}x MuJoCo" if reacher else ""
        print(f"vector env, {label}: {native / before:.1f}x the env before{ratio}")
        print(f"vector env, {label}, features projected: {projected / native:.1f}x the detected{projected_ratio}")


if __name__ == "__main__":
    main()
