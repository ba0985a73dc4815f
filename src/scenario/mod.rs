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

use std::path::{Path, PathBuf};

use nalgebra::Point3;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::camera::Intrinsics;
use crate::camera::stereo::StereoRig;
use crate::geometry::Pose;
use crate::robot::urdf::pose_from_xyz_rpy;
use crate::robot::{LinkId, MeshSearchPath, RobotError, RobotModel, load_urdf, parse_urdf};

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
            target_radius_m: 0.02,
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
            size_m: [0.2, 0.2, 0.1],
            markers: 16,
            color: "blue".to_owned(),
            radius_m: 0.008,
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
    /// The initial configuration.
    pub initial_joints: Vec<f64>,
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
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Read {
            file: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let scenario: Scenario = toml::from_str(&text).map_err(|e| ScenarioError::Parse {
            file: path.to_path_buf(),
            message: e.to_string().trim().replace('\n', " "),
        })?;
        scenario.validate(path)?;
        Ok(scenario)
    }

    /// Checks every value that has a range.
    pub fn validate(&self, file: &Path) -> Result<(), ScenarioError> {
        let invalid = |key: &str, value: String, problem: &str| ScenarioError::Invalid {
            file: file.to_path_buf(),
            key: key.to_owned(),
            value,
            problem: problem.to_owned(),
        };
        let positive = |key: &str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(invalid(key, value.to_string(), "must be a positive number"))
            }
        };
        positive("stereo.scale", self.stereo.scale)?;
        positive("stereo.focal_px", self.stereo.focal_px)?;
        positive("stereo.target_radius_m", self.stereo.target_radius_m)?;
        positive("arm.marker_radius_m", self.arm.marker_radius_m)?;
        positive("wrist_camera.fx", self.wrist_camera.fx)?;
        positive("wrist_camera.fy", self.wrist_camera.fy)?;
        positive("object.radius_m", self.object.radius_m)?;
        for (key, size) in [
            ("stereo.width", self.stereo.width),
            ("stereo.height", self.stereo.height),
            ("wrist_camera.width", self.wrist_camera.width),
            ("wrist_camera.height", self.wrist_camera.height),
        ] {
            if !(8..=8192).contains(&size) {
                return Err(invalid(
                    key,
                    size.to_string(),
                    "must be between 8 and 8192 pixels",
                ));
            }
        }
        for (key, color) in [
            ("arm.marker_color", &self.arm.marker_color),
            ("stereo.target_color", &self.stereo.target_color),
            ("object.color", &self.object.color),
        ] {
            if marker_rgb(color).is_none() {
                return Err(invalid(
                    key,
                    format!("\"{color}\""),
                    "unknown colour (red, orange, yellow, green, cyan, blue, purple, magenta)",
                ));
            }
        }
        if self.object.markers == 0 {
            return Err(invalid(
                "object.markers",
                "0".to_owned(),
                "must be at least 1",
            ));
        }
        Ok(())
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

        let mut rng = Pcg64Mcg::seed_from_u64(self.seed);
        let o = &self.object;
        let object_points = (0..o.markers)
            .map(|_| {
                Point3::new(
                    o.centre_xyz[0] + o.size_m[0] * rng.random_range(-0.5..0.5),
                    o.centre_xyz[1] + o.size_m[1] * rng.random_range(-0.5..0.5),
                    o.centre_xyz[2] + o.size_m[2] * rng.random_range(-0.5..0.5),
                )
            })
            .collect();
        Ok(Cell {
            robot,
            world_from_base: pose_from_xyz_rpy(self.arm.base_xyz, self.arm.base_rpy),
            initial_joints: self.arm.joints.clone(),
            marker_link,
            camera_link,
            stereo,
            stereo_size: (s.width, s.height),
            stereo_target: StereoRig::kim_target(centre, 2.5 * s.scale),
            stereo_start_radius_m: 1.0 * s.scale,
            wrist_intrinsics,
            wrist_size: (c.width, c.height),
            object_points,
        })
    }
}
