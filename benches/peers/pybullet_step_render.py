#!/usr/bin/env python3
"""PyBullet beside `cargo bench --bench physics` and `--bench render`: one
physics step of the shipped arm at 1 kHz with velocity motors, and one
640x480 RGBA image from each of three cameras with its CPU renderer
(TinyRenderer, what PyBullet has without a GPU). A peer for comparison
only: PyBullet is never a dependency of servocell.

    pip install pybullet numpy
    python3 benches/peers/pybullet_step_render.py

Prints `pybullet step: median X us, p99 Y us` and `pybullet render 3
views: median X ms, p99 Y ms`.
"""

import os
import sys
import time

import numpy as np

try:
    import pybullet as p
except ImportError:
    print("pybullet: skipped (pip install pybullet numpy)")
    sys.exit(0)

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
STEPS = 20_000
FRAMES = 30


def main():
    p.connect(p.DIRECT)
    p.setGravity(0, 0, -9.81)
    p.setTimeStep(1e-3)
    import pybullet_data

    p.setAdditionalSearchPath(pybullet_data.getDataPath())
    p.loadURDF("plane.urdf")
    arm = p.loadURDF(os.path.join(ROOT, "urdf/servocell_arm.urdf"), useFixedBase=True)
    hinges = [j for j in range(p.getNumJoints(arm)) if p.getJointInfo(arm, j)[2] == p.JOINT_REVOLUTE]
    for j in hinges:
        p.resetJointState(arm, j, 0.3)
    micros = np.empty(STEPS)
    for step in range(STEPS):
        targets = 0.2 * np.sin(step * 1e-3 + np.arange(len(hinges)))
        p.setJointMotorControlArray(arm, hinges, p.VELOCITY_CONTROL, targetVelocities=targets, forces=[200.0] * len(hinges))
        started = time.perf_counter()
        p.stepSimulation()
        micros[step] = (time.perf_counter() - started) * 1e6
    print(f"pybullet step: median {np.median(micros):.1f} us, p99 {np.percentile(micros, 99):.1f} us over {STEPS} steps (servocell_arm, 1 kHz)")

    projection = p.computeProjectionMatrixFOV(fov=60, aspect=640 / 480, nearVal=0.05, farVal=10)
    eyes = [([-0.5, -0.45, 0.5], [0, 0.55, 0.5]), ([0.5, -0.45, 0.5], [0, 0.55, 0.5]), ([0.4, 0.3, 0.9], [0, 0, 0.4])]
    views = [p.computeViewMatrix(eye, target, [0, 0, 1]) for eye, target in eyes]
    millis = np.empty(FRAMES)
    for frame in range(FRAMES):
        started = time.perf_counter()
        for view in views:
            p.getCameraImage(640, 480, view, projection, renderer=p.ER_TINY_RENDERER)
        millis[frame] = (time.perf_counter() - started) * 1e3
    print(f"pybullet render 3 views: median {np.median(millis):.1f} ms, p99 {np.percentile(millis, 99):.1f} ms over {FRAMES} frame sets (640x480, TinyRenderer)")


if __name__ == "__main__":
    main()
