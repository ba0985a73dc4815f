//! Helpers shared by the test binaries (and the physics bench): where the
//! robot test data lives, the shipped arm, random configurations.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

use rand::RngExt;
use rand_pcg::Pcg64Mcg;
use servocell::robot::{RobotModel, load_urdf};

/// The shipped arm.
pub fn shipped_arm() -> RobotModel {
    load_urdf(&Path::new(env!("CARGO_MANIFEST_DIR")).join("urdf/servocell_arm.urdf")).unwrap()
}

/// The data folder of `package` (`pybullet_data` or `example-robot-data`)
/// if installed, as scripts/robot_data.py reports it.
pub fn robot_data_dir_if_installed(package: &str) -> Option<PathBuf> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/robot_data.py");
    let output = Command::new("python3").arg(&script).output().ok()?;
    let text = String::from_utf8_lossy(&output.stdout).to_string();
    let dir = PathBuf::from(
        text.lines()
            .find_map(|line| line.strip_prefix(&format!("{package} ")))?,
    );
    dir.is_dir().then_some(dir)
}

/// The data folder of `package`; fails the test, saying what to run, when
/// it is missing.
pub fn robot_data_dir(package: &str) -> PathBuf {
    robot_data_dir_if_installed(package)
        .unwrap_or_else(|| panic!("{package} is not installed: run scripts/setup.sh"))
}

/// A configuration inside the joint limits, `margin` (a fraction of each
/// range) away from them; unbounded joints within ±3.
pub fn random_configuration(model: &RobotModel, rng: &mut Pcg64Mcg, margin: f64) -> Vec<f64> {
    model
        .configuration_joints
        .iter()
        .map(|&id| {
            let limits = model.joint(id).limits;
            let (lower, upper) = if limits.is_bounded() {
                (limits.lower, limits.upper)
            } else {
                (-3.0, 3.0)
            };
            let inset = margin * (upper - lower);
            rng.random_range(lower + inset..upper - inset)
        })
        .collect()
}
