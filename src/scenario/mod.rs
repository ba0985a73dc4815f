//! The scenario file: what the workcell holds and where (the arm, the fixed
//! stereo pair, the wrist camera, the markers, the target object, the
//! table), in TOML, validated with errors that name the key and the value.
//!
//! Every key has a default: the built-in default scenario is
//! `Scenario::default()` (what `assets/default.toml` spells out). Units are
//! SI (metres, radians; `_deg` keys are degrees and say so).
//!
//! The stereo pair is Kim's Section V geometry scaled by
//! [`StereoConfig::scale`] (0.4 by default) so that the shipped arm can
//! reach the workspace: baseline 1 m × 0.4, target 2.5 m × 0.4 in front of
//! the baseline, starts within 1 m × 0.4 of the target. The kinematic
//! results are scale-free; the tolerance scales with the geometry.

pub mod scene;
mod validate;

pub use validate::{
    MAX_DELAY_FRAMES, MAX_DISTANCE_M, MAX_DURATION_S, MAX_FOCAL_PX, MAX_OBJECT_MARKERS,
    MAX_PHYSICS_HZ, MAX_PHYSICS_STEPS, MIN_CAMERA_HZ, MIN_WRIST_MARKERS,
};

use std::path::{Path, PathBuf};

use nalgebra::Point3;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::camera::Intrinsics;
use crate::camera::calibration::MiscalibrationType;
use crate::camera::stereo::StereoRig;
use crate::geometry::Pose;
use crate::robot::ik::{self, IkGoal};
use crate::robot::urdf::pose_from_xyz_rpy;
use crate::robot::{LinkId, MeshSearchPath, RobotError, RobotModel, load_urdf, parse_urdf};
use crate::servo::EyeInHandLaw;
use crate::servo::classic::IbvsDepth;
use crate::servo::kim::KimLaw;

/// The left camera of the stereo pair (Kim's camera 1), as frame folders
/// and PNG files name it.
pub const STEREO_LEFT: &str = "stereo_left";
/// The right camera of the stereo pair (Kim's camera 2).
pub const STEREO_RIGHT: &str = "stereo_right";
/// The wrist camera.
pub const WRIST: &str = "wrist";

/// One of the cell's cameras, as frame folders name it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CellCamera {
    /// The left camera of the stereo pair ([`STEREO_LEFT`]).
    StereoLeft,
    /// The right camera ([`STEREO_RIGHT`]).
    StereoRight,
    /// The wrist camera ([`WRIST`]).
    Wrist,
}

serde_names!(CellCamera);

/// How the loop is run (`runtime.mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Simulated time, as fast as the machine allows, deterministic.
    Lockstep,
    /// Paced to the wall clock, stages on their own threads.
    Realtime,
}

serde_names!(Mode);

/// How the built-in scenario is named in messages.
const BUILT_IN: &str = "<built-in scenario>";

/// Sets `key=value` in a TOML table; the key is dotted, tables are created
/// as needed, the value is TOML or else a bare string.
fn set_dotted(table: &mut toml::Table, assignment: &str) -> Result<(), String> {
    let (key, text) = assignment
        .split_once('=')
        .ok_or_else(|| format!("--set {assignment}: expected KEY=VALUE"))?;
    let key = key.trim();
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|part| part.is_empty()) {
        return Err(format!("--set {assignment}: '{key}' is not a dotted key"));
    }
    let value = toml::from_str::<toml::Table>(&format!("value = {}", text.trim()))
        .ok()
        .and_then(|mut parsed| parsed.remove("value"))
        .unwrap_or_else(|| toml::Value::String(text.trim().to_owned()));
    let (last, path) = parts.split_last().expect("split gives one part at least");
    let mut current = table;
    for part in path {
        let entry = current
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        current = entry
            .as_table_mut()
            .ok_or_else(|| format!("--set {assignment}: '{part}' is not a table"))?;
    }
    current.insert(last.to_string(), value);
    Ok(())
}

/// The shipped arm, embedded so the default scenario runs from any folder.
const SHIPPED_ARM_URDF: &str = include_str!("../../urdf/servocell_arm.urdf");

/// Why a scenario could not be read or used.
#[derive(Debug, Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{file}: cannot read: {message}")]
    Read {
        /// The scenario file.
        file: PathBuf,
        /// What the system said.
        message: String,
    },
    /// The TOML is malformed or has an unknown key or a wrong type.
    #[error("{file}: {message}")]
    Parse {
        /// The scenario file.
        file: PathBuf,
        /// What the parser said (it names the key and the line).
        message: String,
    },
    /// A value is out of range.
    #[error("{file}: {key} = {value}: {problem}")]
    Invalid {
        /// The scenario file (or `<built-in>`).
        file: PathBuf,
        /// The key, dotted (`stereo.focal_px`).
        key: String,
        /// The value as written.
        value: String,
        /// What is wrong with it.
        problem: String,
    },
    /// The arm's URDF failed to load.
    #[error(transparent)]
    Robot(#[from] RobotError),
}

/// A whole scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// A name for reports.
    pub name: String,
    /// Seed of everything random in the scenario (the object's markers).
    pub seed: u64,
    /// The arm.
    pub arm: ArmConfig,
    /// The fixed stereo pair and its target marker.
    pub stereo: StereoConfig,
    /// The wrist camera.
    pub wrist_camera: CameraConfig,
    /// The target object of the wrist task.
    pub object: ObjectConfig,
    /// The table under the object.
    pub table: TableConfig,
    /// What the closed loop servos and when it counts as converged.
    pub task: TaskConfig,
    /// The eye-to-hand task of Kim's paper (used when `task.kind = "stereo"`).
    pub kim: KimConfig,
    /// The eye-in-hand task of Malis's paper (used when `task.kind = "wrist"`).
    pub malis: MalisConfig,
    /// Rates, timeouts and the loop's mode.
    pub runtime: RuntimeConfig,
    /// Faults injected into the loop.
    pub faults: FaultConfig,
    /// How the arm is simulated.
    pub physics: PhysicsConfig,
}

/// How the arm is simulated.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsConfig {
    /// Cap each joint motor's force at the URDF's effort limit (the log's
    /// `saturated` column says when it binds).
    pub enforce_effort_limits: bool,
    /// Replace link inertias the physics cannot simulate (not positive
    /// definite, breaking the triangle inequality, absurd) by those of the
    /// link's collision shapes instead of refusing the URDF; the summary
    /// lists what was repaired.
    pub repair_inertia: bool,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self {
            enforce_effort_limits: true,
            repair_inertia: false,
        }
    }
}

/// Which task the closed loop runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskKind {
    /// The fixed stereo pair servos the gripper marker onto the target
    /// marker (Kim's laws).
    Stereo,
    /// The wrist camera servos onto the object (Malis's 2 1/2 D laws).
    Wrist,
}

/// The task and its convergence test.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskConfig {
    /// `stereo` or `wrist`.
    pub kind: TaskKind,
    /// Simulated duration of the run, s.
    pub duration_s: f64,
    /// The run has converged once the TRUE position error stays under this,
    /// m (the gripper marker to the target; the camera to its goal).
    pub tolerance_m: f64,
    /// ... and, for the wrist task, the TRUE rotation error under this, deg.
    pub tolerance_deg: f64,
    /// The run stops early once the error has stayed within tolerance for
    /// this long, s (0: always run the whole duration).
    pub settle_s: f64,
}

/// Kim's eye-to-hand task in the cell.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KimConfig {
    /// The law: `global-newton`, `global-gradient`, `local-newton` or
    /// `local-gradient`.
    pub law: KimLaw,
    /// Multiplies the law's normalised gain (slowest ideal decay 1 s⁻¹).
    pub gain_scale: f64,
    /// The rotational miscalibration type of the BELIEVED pair, `AXIS/AXIS`
    /// (camera 1's own axis, camera 2's), e.g. `-y/+y` (both outward).
    pub error_type: MiscalibrationType,
    /// The angle of both rotations, deg (0: the believed pair is exact).
    pub error_angle_deg: f64,
    /// The target marker's centre, world frame, m (Kim's target: midway
    /// between the cameras, 2.5 m × scale in front, when absent).
    pub target_xyz: Option<[f64; 3]>,
    /// Where the gripper marker starts, relative to the target, world
    /// frame, m: the initial joints are solved for it from `arm.joints`.
    /// `arm.joints` as given when absent.
    pub start_offset_m: Option<[f64; 3]>,
}

/// Malis's eye-in-hand task in the cell: the wrist camera, the object, the
/// law, and the calibration errors the law is given.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MalisConfig {
    /// The law: `hybrid-26` (eqs. 18 + 26), `hybrid-22` (18 + 22),
    /// `hybrid-26-planned` (26 following the planned image path (24)-(25)),
    /// `ibvs` or `pbvs`.
    pub law: EyeInHandLaw,
    /// The plan's duration t̄ of `hybrid-26-planned`, s.
    pub plan_duration_s: f64,
    /// λ_ν, s⁻¹.
    pub lambda_v: f64,
    /// λ_ω, s⁻¹.
    pub lambda_w: f64,
    /// δ of the switching rule (normalised image units).
    pub delta: f64,
    /// A ramp below δ over which the rotation fades out (0: the paper's
    /// step, which toggles ω while ‖e_ν‖ sits at δ).
    pub delta_ramp: f64,
    /// Gain λ of `ibvs` and `pbvs`, s⁻¹.
    pub classic_gain: f64,
    /// Where `ibvs` evaluates its interaction matrix: `current`, `desired`
    /// (the default: it needs no depth estimate) or `mean`. Under the
    /// wrist scenario's intrinsic errors the two-view depth ratios that
    /// `current` needs turn negative within half a second and the law halts.
    pub ibvs_depth: IbvsDepth,
    /// The object marker whose image and depth define e_ν (0-based).
    pub reference_point: usize,
    /// The end-effector link: the twist the law outputs is this link's.
    pub effector_link: String,
    /// The goal: the wrist camera's centre, world frame, m, ...
    pub goal_camera_xyz: [f64; 3],
    /// ... the point it looks at, world frame, m, ...
    pub goal_look_at_xyz: [f64; 3],
    /// ... and its roll about the optical axis, deg. The reference image is
    /// rendered there (teaching by showing).
    pub goal_roll_deg: f64,
    /// The start: the wrist camera's centre, world frame, m, ...
    pub start_camera_xyz: [f64; 3],
    /// ... the point it looks at, m, ...
    pub start_look_at_xyz: [f64; 3],
    /// ... and its roll, deg.
    pub start_roll_deg: f64,
    /// Relative error of the believed fx (0.5: 50 % too large).
    pub fx_error: f64,
    /// Relative error of the believed fy.
    pub fy_error: f64,
    /// Shift of the believed principal point, px.
    pub principal_point_shift_px: [f64; 2],
    /// Hand-eye rotation error, deg, ...
    pub hand_eye_rotation_deg: f64,
    /// ... about this axis of the camera frame.
    pub hand_eye_rotation_axis: [f64; 3],
    /// Hand-eye translation error, effector frame, m.
    pub hand_eye_translation_m: [f64; 3],
    /// Relative error of the believed reference depth Ẑ*.
    pub depth_error: f64,
}

/// How the loop runs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RuntimeConfig {
    /// `lockstep` (deterministic simulated time, as fast as the machine
    /// allows) or `realtime` (paced to the wall clock, stages on threads).
    pub mode: Mode,
    /// Physics rate, Hz.
    pub physics_hz: f64,
    /// Rate of every camera, Hz.
    pub camera_hz: f64,
    /// With no fresh measurement for this long, the joints are commanded to
    /// rest (the last command is held until then), s.
    pub command_timeout_s: f64,
    /// With the features missing for this long, the run stops, s.
    pub lost_timeout_s: f64,
    /// Save every n-th camera frame as PNG (0: none).
    pub frame_stride: u32,
}

/// Faults injected into the loop (all off by default).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FaultConfig {
    /// Probability that a captured frame set is lost before perception.
    pub drop_probability: f64,
    /// Perception receives the frames captured this many frames earlier.
    pub delay_frames: u32,
    /// Gaussian noise added to every rendered pixel channel, grey levels
    /// (0-255 scale).
    pub pixel_noise_std: f64,
    /// A card held in front of `occlusion_camera` from this time, s ...
    pub occlusion_start_s: Option<f64>,
    /// ... for this long, s.
    pub occlusion_duration_s: f64,
    /// ... in front of this camera (`stereo_left`, `stereo_right`, `wrist`).
    pub occlusion_camera: CellCamera,
}

/// The arm and where it stands.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArmConfig {
    /// The URDF, relative to the scenario file; the shipped arm when absent.
    pub urdf: Option<PathBuf>,
    /// The base's position in the world, m.
    pub base_xyz: [f64; 3],
    /// The base's orientation (URDF roll, pitch, yaw), rad.
    pub base_rpy: [f64; 3],
    /// The initial joint values, configuration order.
    pub joints: Vec<f64>,
    /// The link carrying the gripper marker.
    pub marker_link: String,
    /// The marker's colour (a named colour, see [`marker_rgb`]).
    pub marker_color: String,
    /// The marker's radius, m (for rendering; the URDF's ball is drawn).
    pub marker_radius_m: f64,
    /// The link whose frame is the wrist camera's (x right, y down, z
    /// forward).
    pub camera_link: String,
}

/// Kim's stereo pair, scaled.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StereoConfig {
    /// The scale applied to Kim's geometry (1 m baseline, 2.5 m to the
    /// target, 1 m start radius).
    pub scale: f64,
    /// The midpoint of the baseline, world frame, m. The cameras lie along
    /// world x and look along world +y, image-down along world −z.
    pub baseline_centre_xyz: [f64; 3],
    /// The focal length of both cameras, px.
    pub focal_px: f64,
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// The target marker's colour.
    pub target_color: String,
    /// The target marker's radius, m.
    pub target_radius_m: f64,
}

/// A camera's image and intrinsics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Focal length along u, px.
    pub fx: f64,
    /// Focal length along v, px.
    pub fy: f64,
    /// Principal point u, px (the image centre when absent).
    pub cx: Option<f64>,
    /// Principal point v, px (the image centre when absent).
    pub cy: Option<f64>,
    /// Skew, px.
    pub skew: f64,
}

/// The object of the wrist task: markers at random points of a box.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObjectConfig {
    /// The centre of the box, world frame, m.
    pub centre_xyz: [f64; 3],
    /// The box's size, m.
    pub size_m: [f64; 3],
    /// How many markers.
    pub markers: usize,
    /// Their colour.
    pub color: String,
    /// Their radius, m.
    pub radius_m: f64,
    /// The least distance between two markers in top view, m.
    pub min_separation_m: f64,
}

/// A table: a box whose top is at `top_z_m`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TableConfig {
    /// The centre of the top face, x and y, m.
    pub centre_xy: [f64; 2],
    /// The height of the top face, m.
    pub top_z_m: f64,
    /// The top's size, x and y, m.
    pub size_xy_m: [f64; 2],
    /// Linear RGB, 0..1.
    pub rgb: [f64; 3],
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            name: "default".to_owned(),
            seed: 1,
            arm: ArmConfig::default(),
            stereo: StereoConfig::default(),
            wrist_camera: CameraConfig::default(),
            object: ObjectConfig::default(),
            table: TableConfig::default(),
            task: TaskConfig::default(),
            kim: KimConfig::default(),
            malis: MalisConfig::default(),
            runtime: RuntimeConfig::default(),
            faults: FaultConfig::default(),
            physics: PhysicsConfig::default(),
        }
    }
}

impl Default for TaskConfig {
    fn default() -> Self {
        Self {
            kind: TaskKind::Stereo,
            duration_s: 10.0,
            tolerance_m: 0.01,
            tolerance_deg: 1.0,
            settle_s: 1.0,
        }
    }
}

impl Default for KimConfig {
    fn default() -> Self {
        Self {
            law: KimLaw::LocalNewton,
            gain_scale: 1.0,
            error_type: MiscalibrationType::OUTWARD,
            error_angle_deg: 11.0,
            target_xyz: None,
            start_offset_m: Some([0.28, -0.04, -0.26]),
        }
    }
}

impl Default for MalisConfig {
    fn default() -> Self {
        Self {
            law: EyeInHandLaw::Hybrid26,
            plan_duration_s: 5.0,
            lambda_v: 1.0,
            lambda_w: 1.0,
            delta: 0.1,
            delta_ramp: 0.0,
            classic_gain: 1.0,
            ibvs_depth: IbvsDepth::Desired,
            reference_point: 8,
            effector_link: "tool_flange".to_owned(),
            goal_camera_xyz: [0.5, 1.05, 0.45],
            goal_look_at_xyz: [0.5, 1.05, 0.08],
            goal_roll_deg: 0.0,
            start_camera_xyz: [0.62, 0.9, 0.52],
            start_look_at_xyz: [0.5, 1.05, 0.08],
            start_roll_deg: 30.0,
            fx_error: 0.0,
            fy_error: 0.0,
            principal_point_shift_px: [0.0, 0.0],
            hand_eye_rotation_deg: 0.0,
            hand_eye_rotation_axis: [1.0, 1.0, 1.0],
            hand_eye_translation_m: [0.0, 0.0, 0.0],
            depth_error: 0.0,
        }
    }
}

impl Default for RuntimeConfig {
    fn default() -> Self {
        Self {
            mode: Mode::Lockstep,
            physics_hz: 1000.0,
            camera_hz: 30.0,
            command_timeout_s: 0.1,
            lost_timeout_s: 2.0,
            frame_stride: 3,
        }
    }
}

impl Default for FaultConfig {
    fn default() -> Self {
        Self {
            drop_probability: 0.0,
            delay_frames: 0,
            pixel_noise_std: 0.0,
            occlusion_start_s: None,
            occlusion_duration_s: 0.0,
            occlusion_camera: CellCamera::StereoLeft,
        }
    }
}

impl Default for ArmConfig {
    fn default() -> Self {
        Self {
            urdf: None,
            base_xyz: [0.0, 1.05, 0.0],
            base_rpy: [0.0; 3],
            joints: vec![-1.44, 0.0, 1.53, 0.0, 1.05, 0.0],
            marker_link: "gripper_marker".to_owned(),
            marker_color: "red".to_owned(),
            marker_radius_m: 0.02,
            camera_link: "camera_mount".to_owned(),
        }
    }
}

impl Default for StereoConfig {
    fn default() -> Self {
        Self {
            scale: 0.4,
            baseline_centre_xyz: [0.0, -0.45, 0.5],
            focal_px: 420.0,
            width: 640,
            height: 480,
            target_color: "green".to_owned(),
            target_radius_m: 0.01,
        }
    }
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            width: 640,
            height: 480,
            fx: 500.0,
            fy: 500.0,
            cx: None,
            cy: None,
            skew: 0.0,
        }
    }
}

impl Default for ObjectConfig {
    fn default() -> Self {
        Self {
            centre_xyz: [0.5, 1.05, 0.08],
            size_m: [0.24, 0.24, 0.1],
            markers: 16,
            color: "blue".to_owned(),
            radius_m: 0.008,
            min_separation_m: 0.04,
        }
    }
}

impl Default for TableConfig {
    fn default() -> Self {
        Self {
            centre_xy: [0.5, 1.05],
            top_z_m: 0.02,
            size_xy_m: [0.5, 0.5],
            rgb: [0.45, 0.36, 0.28],
        }
    }
}

/// The linear RGB of a named marker colour: saturated, so that the
/// detector's named classes ([`crate::vision::ColorClass::named`]) find them
/// under shading.
pub fn marker_rgb(name: &str) -> Option<[f64; 3]> {
    Some(match name {
        "red" => [0.9, 0.05, 0.05],
        "orange" => [0.95, 0.45, 0.02],
        "yellow" => [0.9, 0.85, 0.05],
        "green" => [0.05, 0.8, 0.1],
        "cyan" => [0.05, 0.8, 0.85],
        "blue" => [0.05, 0.2, 0.95],
        "purple" => [0.5, 0.1, 0.9],
        "magenta" => [0.9, 0.05, 0.8],
        _ => return None,
    })
}

/// The workcell a scenario describes, resolved: models, cameras, points.
#[derive(Clone, Debug)]
pub struct Cell {
    /// The arm.
    pub robot: RobotModel,
    /// Takes the arm's root-link coordinates to world coordinates.
    pub world_from_base: Pose,
    /// The initial configuration: `arm.joints`, or solved from it for the
    /// task's start (`kim.start_offset_m`, the wrist task's start pose).
    pub initial_joints: Vec<f64>,
    /// The wrist task's goal configuration (the camera at its goal pose),
    /// solved from the initial one; `None` for the stereo task.
    pub goal_joints: Option<Vec<f64>>,
    /// The wrist task's end-effector link.
    pub effector_link: LinkId,
    /// The link of the gripper marker.
    pub marker_link: LinkId,
    /// The link whose frame is the wrist camera's.
    pub camera_link: LinkId,
    /// The TRUE fixed stereo pair.
    pub stereo: StereoRig,
    /// The stereo images' size, px.
    pub stereo_size: (u32, u32),
    /// The stereo target marker's centre, world frame.
    pub stereo_target: Point3<f64>,
    /// The radius of the ball of start points about the target, m.
    pub stereo_start_radius_m: f64,
    /// The wrist camera's TRUE intrinsics and image size.
    pub wrist_intrinsics: Intrinsics,
    /// The wrist image size, px.
    pub wrist_size: (u32, u32),
    /// The object's marker centres, world frame.
    pub object_points: Vec<Point3<f64>>,
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        Self::load_with_overrides(Some(path), &[])
    }

    /// Reads a scenario file (the built-in default when `path` is `None`),
    /// applies `key=value` overrides (dotted keys, TOML values; a value that
    /// is not TOML is taken as a string: `kim.law=global-newton`), and
    /// validates the result.
    pub fn load_with_overrides(
        path: Option<&Path>,
        overrides: &[String],
    ) -> Result<Self, ScenarioError> {
        let file = path.map_or_else(|| PathBuf::from(BUILT_IN), Path::to_path_buf);
        let parse_error = |message: String| ScenarioError::Parse {
            file: file.clone(),
            message: message.trim().replace('\n', " "),
        };
        let text = match path {
            Some(path) => std::fs::read_to_string(path).map_err(|e| ScenarioError::Read {
                file: path.to_path_buf(),
                message: e.to_string(),
            })?,
            None => String::new(),
        };
        if overrides.is_empty() {
            // Straight from the text, so that errors name the line.
            let scenario: Scenario =
                toml::from_str(&text).map_err(|e| parse_error(e.to_string()))?;
            scenario.validate(&file)?;
            return Ok(scenario);
        }
        let mut table: toml::Table =
            toml::from_str(&text).map_err(|e| parse_error(e.to_string()))?;
        for assignment in overrides {
            set_dotted(&mut table, assignment).map_err(&parse_error)?;
        }
        let scenario: Scenario =
            toml::Value::Table(table)
                .try_into()
                .map_err(|e: toml::de::Error| {
                    parse_error(format!(
                        "{} (with --set {})",
                        e.message(),
                        overrides.join(" --set ")
                    ))
                })?;
        scenario.validate(&file)?;
        Ok(scenario)
    }

    /// Resolves the scenario into the cell it describes; `file` is where it
    /// came from (relative paths start there), `None` for the built-in one.
    pub fn cell(&self, file: Option<&Path>) -> Result<Cell, ScenarioError> {
        let shown = file.map_or_else(|| PathBuf::from("<built-in scenario>"), Path::to_path_buf);
        let invalid = |key: &str, value: String, problem: String| ScenarioError::Invalid {
            file: shown.clone(),
            key: key.to_owned(),
            value,
            problem,
        };
        let robot = match &self.arm.urdf {
            Some(urdf) => {
                let base = file
                    .and_then(Path::parent)
                    .unwrap_or_else(|| Path::new("."));
                load_urdf(&base.join(urdf))?
            }
            None => parse_urdf(
                SHIPPED_ARM_URDF,
                Path::new(concat!(
                    env!("CARGO_MANIFEST_DIR"),
                    "/urdf/servocell_arm.urdf"
                )),
                &MeshSearchPath::default(),
            )?,
        };
        if self.arm.joints.len() != robot.dof() {
            return Err(invalid(
                "arm.joints",
                format!("{:?}", self.arm.joints),
                format!("the arm has {} movable joints", robot.dof()),
            ));
        }
        let link = |key: &str, name: &str| {
            robot
                .link_id(name)
                .map_err(|e| invalid(key, format!("\"{name}\""), e.to_string()))
        };
        let marker_link = link("arm.marker_link", &self.arm.marker_link)?;
        let camera_link = link("arm.camera_link", &self.arm.camera_link)?;

        let s = &self.stereo;
        let intrinsics = Intrinsics::centred(s.focal_px, s.width, s.height)
            .map_err(|e| invalid("stereo.focal_px", s.focal_px.to_string(), e.to_string()))?;
        let centre = Point3::from(s.baseline_centre_xyz);
        let stereo = StereoRig::kim_section_v(centre, 1.0 * s.scale, intrinsics)
            .map_err(|e| invalid("stereo", String::new(), e.to_string()))?;
        let c = &self.wrist_camera;
        let wrist_intrinsics = Intrinsics::new(
            c.fx,
            c.fy,
            c.cx.unwrap_or((f64::from(c.width) - 1.0) / 2.0),
            c.cy.unwrap_or((f64::from(c.height) - 1.0) / 2.0),
            c.skew,
        )
        .map_err(|e| invalid("wrist_camera", String::new(), e.to_string()))?;

        let object_points = self.object_points(&shown)?;
        let effector_link = link("malis.effector_link", &self.malis.effector_link)?;
        let world_from_base = pose_from_xyz_rpy(self.arm.base_xyz, self.arm.base_rpy);
        let stereo_target = self.kim.target_xyz.map_or_else(
            || StereoRig::kim_target(centre, 2.5 * s.scale),
            Point3::from,
        );
        let reach = |key: &str, link: LinkId, goal: IkGoal, seed: &[f64]| match ik::solve(
            &robot,
            &world_from_base,
            link,
            &goal,
            seed,
        )? {
            Ok(q) => Ok(q),
            Err(failure) => Err(invalid(
                key,
                format!("{goal:?}"),
                format!(
                    "the arm cannot reach it from arm.joints ({:.3} m, {:.2} deg left)",
                    failure.position_error_m,
                    failure.rotation_error_rad.to_degrees()
                ),
            )),
        };
        let (initial_joints, goal_joints) = match self.task.kind {
            TaskKind::Stereo => match self.kim.start_offset_m {
                Some(offset) => {
                    let start = stereo_target + nalgebra::Vector3::from(offset);
                    let goal = IkGoal::Position(start);
                    (
                        reach("kim.start_offset_m", marker_link, goal, &self.arm.joints)?,
                        None,
                    )
                }
                None => (self.arm.joints.clone(), None),
            },
            TaskKind::Wrist => {
                let m = &self.malis;
                let pose = |key: &str, from: [f64; 3], to: [f64; 3], roll_deg: f64| {
                    camera_pose_looking_at(from, to, roll_deg).ok_or_else(|| {
                        invalid(
                            key,
                            format!("{from:?}"),
                            "the camera cannot look at its point from there".to_owned(),
                        )
                    })
                };
                let start = pose(
                    "malis.start_camera_xyz",
                    m.start_camera_xyz,
                    m.start_look_at_xyz,
                    m.start_roll_deg,
                )?;
                let goal = pose(
                    "malis.goal_camera_xyz",
                    m.goal_camera_xyz,
                    m.goal_look_at_xyz,
                    m.goal_roll_deg,
                )?;
                let q_start = reach(
                    "malis.start_camera_xyz",
                    camera_link,
                    IkGoal::Pose(start),
                    &self.arm.joints,
                )?;
                let q_goal = reach(
                    "malis.goal_camera_xyz",
                    camera_link,
                    IkGoal::Pose(goal),
                    &q_start,
                )?;
                (q_start, Some(q_goal))
            }
        };
        Ok(Cell {
            robot,
            world_from_base,
            initial_joints,
            goal_joints,
            effector_link,
            marker_link,
            camera_link,
            stereo,
            stereo_size: (s.width, s.height),
            stereo_target,
            stereo_start_radius_m: 1.0 * s.scale,
            wrist_intrinsics,
            wrist_size: (c.width, c.height),
            object_points,
        })
    }
}

impl Scenario {
    /// The object's marker centres: uniform in the box, each at least
    /// `object.min_separation_m` from the others in top view (so that a
    /// camera above the object sees them apart), drawn from the seed.
    fn object_points(&self, file: &Path) -> Result<Vec<Point3<f64>>, ScenarioError> {
        let o = &self.object;
        let mut rng = Pcg64Mcg::seed_from_u64(self.seed);
        let mut points: Vec<Point3<f64>> = Vec::with_capacity(o.markers);
        let mut attempts = 0;
        while points.len() < o.markers {
            attempts += 1;
            if attempts > 100_000 {
                return Err(ScenarioError::Invalid {
                    file: file.to_path_buf(),
                    key: "object.min_separation_m".to_owned(),
                    value: o.min_separation_m.to_string(),
                    problem: format!(
                        "{} markers that far apart do not fit in object.size_m",
                        o.markers
                    ),
                });
            }
            let candidate = Point3::new(
                o.centre_xyz[0] + o.size_m[0] * rng.random_range(-0.5..0.5),
                o.centre_xyz[1] + o.size_m[1] * rng.random_range(-0.5..0.5),
                o.centre_xyz[2] + o.size_m[2] * rng.random_range(-0.5..0.5),
            );
            if points
                .iter()
                .all(|p| (p.xy() - candidate.xy()).norm() >= o.min_separation_m)
            {
                points.push(candidate);
            }
        }
        Ok(points)
    }
}

/// `world_from_camera` of a camera (x right, y down, z forward) at `from`
/// looking at `to`, image-down as close to world −z as the view allows (or
/// to world +y when looking more than 45° down), then rolled by `roll_deg`
/// about its optical axis. `None` when `from` and `to` coincide or the view
/// is straight along the hint.
pub fn camera_pose_looking_at(from: [f64; 3], to: [f64; 3], roll_deg: f64) -> Option<Pose> {
    use nalgebra::{Rotation3, Vector3};
    let forward = Vector3::from(to) - Vector3::from(from);
    // Looking mostly down (more than 45° below the horizon), image-down is
    // towards world +y; otherwise towards world −z.
    let down = if forward.z < -std::f64::consts::FRAC_1_SQRT_2 * forward.norm() {
        Vector3::y()
    } else {
        -Vector3::z()
    };
    let looking = crate::geometry::rotation_looking_along(&forward, &down)?;
    let rolled = looking * Rotation3::from_axis_angle(&Vector3::z_axis(), roll_deg.to_radians());
    Some(crate::geometry::pose_from_parts(rolled, Point3::from(from)))
}
