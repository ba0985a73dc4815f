//! Helpers shared by the integration tests (and the physics and render benches): where the
//! robot test data lives, the shipped arm, random configurations.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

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
        .unwrap_or_else(|| panic!("{package} is not installed: run scripts/setup.sh --tests"))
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

/// The built-in default scenario and its cell.
pub fn default_cell() -> (servocell::scenario::Scenario, servocell::scenario::Cell) {
    let scenario = servocell::scenario::Scenario::default();
    let cell = scenario.cell(None).unwrap();
    (scenario, cell)
}

/// Where every link of `cell`'s arm is with the joints at `q`.
pub fn cell_poses(
    cell: &servocell::scenario::Cell,
    q: &[f64],
) -> servocell::robot::kinematics::LinkPoses {
    cell.robot
        .forward_kinematics(q, &cell.world_from_base)
        .unwrap()
}

/// A cell drawn once: the link poses, the scene and the camera views
/// (frames read back).
pub struct RenderedCell {
    pub poses: servocell::robot::kinematics::LinkPoses,
    pub scene: servocell::scenario::scene::CellScene,
    pub views: servocell::scenario::scene::CellViews,
}

/// Draws `cell` with the arm at `q` from all its cameras.
pub fn render_cell(
    renderer: &servocell::render::Renderer,
    scenario: &servocell::scenario::Scenario,
    cell: &servocell::scenario::Cell,
    q: &[f64],
) -> RenderedCell {
    use servocell::scenario::scene::{CellScene, CellViews};
    let poses = cell_poses(cell, q);
    let scene = CellScene::new(renderer, scenario, cell, &poses.world_from_link).unwrap();
    let mut views = CellViews::new(renderer, cell, &poses.world_from_link).unwrap();
    renderer.render(&scene.scene, &mut views.views).unwrap();
    RenderedCell {
        poses,
        scene,
        views,
    }
}

/// The toy workbench of the render test and benchmark, added to `scene`:
/// a square floor `floor_side_m` wide, a 1.2 × 0.8 m table top 0.74 m up
/// on four legs, and on it the target object, a dark plate with a 4 × 4
/// grid (6 cm apart) of white `target_sphere`s.
pub fn add_workbench(
    renderer: &servocell::render::Renderer,
    scene: &mut servocell::render::Scene,
    floor_side_m: f64,
    target_sphere: servocell::render::MeshHandle,
) {
    use servocell::geometry::Pose;
    use servocell::render::TriangleMesh;
    let upload = |mesh: &TriangleMesh| renderer.upload_mesh(mesh).unwrap();
    let floor = upload(&TriangleMesh::plane(floor_side_m, floor_side_m));
    let table_top = upload(&TriangleMesh::cuboid([1.2, 0.8, 0.04]));
    let leg = upload(&TriangleMesh::cuboid([0.05, 0.05, 0.7]));
    let plate = upload(&TriangleMesh::cuboid([0.3, 0.3, 0.01]));
    scene.add(floor, Pose::identity(), [0.35, 0.35, 0.38, 1.0]);
    scene.add(
        table_top,
        Pose::translation(0.3, 0.0, 0.72),
        [0.55, 0.42, 0.3, 1.0],
    );
    for (x, y) in [(-0.25, -0.35), (0.85, -0.35), (-0.25, 0.35), (0.85, 0.35)] {
        scene.add(leg, Pose::translation(x, y, 0.35), [0.3, 0.25, 0.2, 1.0]);
    }
    scene.add(
        plate,
        Pose::translation(0.54, 0.09, 0.745),
        [0.1, 0.1, 0.12, 1.0],
    );
    for i in 0..4 {
        for j in 0..4 {
            let at = Pose::translation(0.45 + 0.06 * f64::from(i), 0.06 * f64::from(j), 0.762);
            scene.add(target_sphere, at, [0.95, 0.95, 0.9, 1.0]);
        }
    }
}

/// How long a test waits for a child process to reach a state (or to
/// end) before failing: only a bound on a hang, never what a test
/// measures, and generous since a busy CI machine is slow.
pub const WAIT_LIMIT: Duration = Duration::from_secs(120);

/// Polls `condition` (every 10 ms) until it holds; panics, naming `what`
/// (what the test waited for), when it still does not hold at `deadline`.
/// For waiting on another process's observable state (a file it writes,
/// a line it prints) instead of sleeping a fixed time before acting.
pub fn wait_until(deadline: Instant, what: &str, mut condition: impl FnMut() -> bool) {
    loop {
        if condition() {
            return;
        }
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The stereo scenarios' tool marker as a 10 cm tag36h11 tag (id 0) on
/// the gripper link, facing the pair (−y in the world at the start), 4 cm
/// in front of the gripper's fingers and 3 cm below them, so that nothing
/// of the arm touches its white ring; θ_d taught at the goal.
pub const TOOL_TAG: [&str; 2] = [
    "markers.0={ name = \"gripper\", parent = \"gripper_marker\", xyz = [-0.037, -0.016, 0.03], rpy = [-1.5725, -0.09, 1.9758], tag = { family = \"tag36h11\", id = 0, size_m = 0.1 } }",
    "stereo.target=\"taught\"",
];
