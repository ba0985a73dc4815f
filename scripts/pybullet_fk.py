#!/usr/bin/env python3
"""Forward kinematics of real-world URDFs computed by PyBullet, for
tests/robot.rs to compare servocell's against.

PyBullet is a peer here, never a dependency: this script writes the figures
it computes to tests/data/pybullet_fk.json (committed), and the Rust test
reads the same URDF files from the installed pybullet_data and
example-robot-data packages (scripts/setup.sh --tests installs both).

Usage: python3 scripts/pybullet_fk.py tests/data/pybullet_fk.json
(PyBullet prints its own warnings on stdout, so the JSON goes to a file.)
"""
import json
import random
import re
import sys

import pybullet as p
import pybullet_data

from robot_data import ROBOTS, robot_path


def main():
    random.seed(7)
    client = p.connect(p.DIRECT)
    robots = []
    for name, (package, relative) in ROBOTS.items():
        path = robot_path(package, relative)
        body = p.loadURDF(path, useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE)
        joints = []
        for index in range(p.getNumJoints(body)):
            info = p.getJointInfo(body, index)
            joints.append({
                "index": index,
                "name": info[1].decode(),
                "type": info[2],
                "lower": info[8],
                "upper": info[9],
                "link": info[12].decode(),
            })
        # PyBullet ignores <mimic>: set such joints from their leader, as
        # servocell does, and record only the independent values.
        mimics = mimic_joints(open(path).read())
        movable = [j for j in joints if j["type"] in (p.JOINT_REVOLUTE, p.JOINT_PRISMATIC)]
        by_name = {j["name"]: j for j in joints}
        samples = []
        for _ in range(5):
            values = {}
            for joint in movable:
                if joint["name"] in mimics:
                    continue
                lower, upper = joint["lower"], joint["upper"]
                if not (lower < upper) or upper - lower > 20:
                    lower, upper = -3.0, 3.0
                values[joint["name"]] = random.uniform(lower, upper)
                p.resetJointState(body, joint["index"], values[joint["name"]])
            for follower, (leader, multiplier, offset) in mimics.items():
                p.resetJointState(body, by_name[follower]["index"], values[leader] * multiplier + offset)
            links = {}
            for joint in joints:
                state = p.getLinkState(body, joint["index"], computeForwardKinematics=True)
                links[joint["link"]] = {
                    "position": list(state[4]),
                    "quaternion_xyzw": list(state[5]),
                }
            samples.append({"joints": values, "links": links})
        robots.append({"name": name, "package": package, "urdf": relative, "samples": samples})
        p.removeBody(body)
    with open(sys.argv[1], "w") as out:
        json.dump({"generator": "scripts/pybullet_fk.py", "pybullet": p.getAPIVersion(), "robots": robots},
                  out, indent=1)


def mimic_joints(text):
    """follower -> (leader, multiplier, offset) from the URDF's <mimic> tags."""
    mimics = {}
    for match in re.finditer(r'<joint\s[^>]*name="([^"]+)"[^>]*>(.*?)</joint>', text, re.S):
        tag = re.search(r'<mimic\s([^>]*)/?>', match.group(2))
        if tag:
            attrs = dict(re.findall(r'(\w+)="([^"]*)"', tag.group(1)))
            mimics[match.group(1)] = (attrs["joint"], float(attrs.get("multiplier", 1)), float(attrs.get("offset", 0)))
    return mimics


if __name__ == "__main__":
    main()
