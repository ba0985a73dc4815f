#!/usr/bin/env python3
"""MuJoCo's physics step for the same arms as `cargo bench --bench physics`,
set up alike: 1 kHz, velocity servos on every hinge, a floor the arm can
touch, no contacts between the arm's own links (servocell filters them
too). A peer for comparison only: MuJoCo is never a dependency of servocell.

    pip install mujoco==3.3.0
    python3 benches/peers/mujoco_step.py [URDF ...]

Prints one line per arm: `mujoco <name>: step median X us, p99 Y us`.
"""

import os
import subprocess
import sys
import time

import numpy as np

try:
    import mujoco
except ImportError:
    print("mujoco: skipped (pip install mujoco)")
    sys.exit(0)

STEPS = 20_000
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def arms():
    """The shipped arm and, when installed, PyBullet's KUKA iiwa."""
    yield "servocell_arm (6-DOF)", os.path.join(ROOT, "urdf/servocell_arm.urdf")
    found = subprocess.run(
        [sys.executable, os.path.join(ROOT, "scripts/robot_data.py")],
        capture_output=True,
        text=True,
        check=False,
    ).stdout.split()
    data = dict(zip(found[::2], found[1::2]))
    if "pybullet_data" in data:
        yield "kuka_iiwa (7-DOF)", os.path.join(data["pybullet_data"], "kuka_iiwa/model.urdf")


def model(urdf):
    spec = mujoco.MjSpec.from_file(urdf)
    # MuJoCo's URDF reader keeps a mesh's file name (3.x) or its path
    # relative to the URDF (4.x): give each mesh the absolute path of the
    # file, found relative to the URDF or else by name below its folder.
    here = os.path.dirname(urdf)
    found = {}
    for folder, _, files in os.walk(here):
        for name in files:
            found.setdefault(name, os.path.join(folder, name))
    for mesh in spec.meshes:
        relative = os.path.join(here, mesh.file)
        mesh.file = relative if os.path.isfile(relative) else found.get(os.path.basename(mesh.file), mesh.file)
    spec.option.timestep = 1e-3
    # Arm geoms collide with the floor only: (contype 1, conaffinity 2)
    # against the floor's (2, 1).
    for geom in spec.geoms:
        geom.contype, geom.conaffinity = 1, 2
    floor = spec.worldbody.add_geom()
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [10, 10, 0.1]
    floor.pos = [0, 0, -0.001]
    floor.contype, floor.conaffinity = 2, 1
    kv = 50.0
    for joint in spec.joints:
        if joint.type != mujoco.mjtJoint.mjJNT_HINGE:
            continue
        servo = spec.add_actuator()
        servo.target = joint.name
        servo.trntype = mujoco.mjtTrn.mjTRN_JOINT
        servo.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        servo.gainprm[0] = kv
        servo.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        servo.biasprm[2] = -kv
    return spec.compile()


def main():
    paths = [(os.path.basename(p), p) for p in sys.argv[1:]] or list(arms())
    for name, urdf in paths:
        m = model(urdf)
        d = mujoco.MjData(m)
        d.qpos[:] = 0.3
        micros = np.empty(STEPS)
        phases = np.arange(m.nu)
        for step in range(STEPS):
            d.ctrl[:] = 0.2 * np.sin(step * m.opt.timestep + phases)
            started = time.perf_counter()
            mujoco.mj_step(m, d)
            micros[step] = (time.perf_counter() - started) * 1e6
        print(
            f"mujoco {name}: step median {np.median(micros):.1f} us, "
            f"p99 {np.percentile(micros, 99):.1f} us over {STEPS} steps at dt = 1 ms "
            f"(MuJoCo {mujoco.__version__})"
        )


if __name__ == "__main__":
    main()
