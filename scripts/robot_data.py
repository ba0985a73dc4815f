"""Where the real-world URDFs of the test set live: in the pybullet_data
and example-robot-data packages from PyPI (installed by scripts/setup.sh --tests)."""
import os
import sysconfig

# test name -> (package, path inside the package's data folder)
ROBOTS = {
    "kuka_iiwa": ("pybullet_data", "kuka_iiwa/model.urdf"),
    "franka_panda": ("pybullet_data", "franka_panda/panda.urdf"),
    "xarm6": ("pybullet_data", "xarm/xarm6_robot.urdf"),
    "ur5": ("example-robot-data", "ur_description/urdf/ur5_robot.urdf"),
    "xarm7": ("example-robot-data", "xarm_description/urdf/xarm7.urdf"),
}


def data_dir(package):
    site = sysconfig.get_paths()["purelib"]
    if package == "pybullet_data":
        return os.path.join(site, "pybullet_data")
    return os.path.join(site, "cmeel.prefix", "share", "example-robot-data", "robots")


def robot_path(package, relative):
    return os.path.join(data_dir(package), relative)


if __name__ == "__main__":
    # Prints "PACKAGE DIR" lines for the Rust tests.
    for package in ("pybullet_data", "example-robot-data"):
        print(package, data_dir(package))
