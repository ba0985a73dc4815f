//! The scenario's tables, one config each, with their defaults (what
//! `assets/default.toml` spells out). Each config validates itself
//! (`validate.rs`).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::Mode;
use crate::camera::Distortion;
use crate::camera::calibration::MiscalibrationType;
use crate::camera::sensor::SensorModel;
use crate::servo::classic::IbvsDepth;
use crate::servo::kim::KimLaw;
use crate::servo::malis::{MalisGains, MotionEstimate, PathPlan};
use crate::servo::{EyeInHandLaw, EyeInHandSettings};
use crate::vision::TagFamily;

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
    /// The eye-in-hand task: the wrist camera servos onto the object
    /// (Malis's 2 1/2 D laws, IBVS, PBVS). Written `eye-in-hand`;
    /// `eye_in_hand` and the deprecated `wrist` are read too.
    #[serde(rename = "eye-in-hand", alias = "eye_in_hand", alias = "wrist")]
    EyeInHand,
}

impl TaskKind {
    /// The task's name in prose and reports: `stereo` or `eye-in-hand`.
    pub fn label(self) -> &'static str {
        match self {
            TaskKind::Stereo => "stereo",
            TaskKind::EyeInHand => "eye-in-hand",
        }
    }
}

/// The task and its convergence test.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskConfig {
    /// `stereo` or `eye-in-hand`.
    pub kind: TaskKind,
    /// Simulated duration of the run, s.
    pub duration_s: f64,
    /// The run has converged once the TRUE position error stays under this,
    /// m (the gripper marker to the target; the camera to its goal).
    pub tolerance_m: f64,
    /// ... and, for the eye-in-hand task, the TRUE rotation error under this, deg.
    pub tolerance_deg: f64,
    /// The run stops early once the error has stayed within tolerance for
    /// this long, s (0: always run the whole duration).
    pub settle_s: f64,
}

/// Kim's eye-to-hand task in the cell.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StereoConfig {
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
    /// The stereo pair the task uses: Kim's camera 1 and camera 2, by
    /// name (both fixed in the world).
    pub cameras: [String; 2],
    /// The marker on the arm the task moves (the tool point), by name.
    pub tool_marker: String,
    /// The marker in the world it moves onto (the target), by name.
    pub target_marker: String,
    /// Where θ_d, the target's stereo image, comes from: the target
    /// marker seen by the pair (`marker`, Kim's setting), or the tool
    /// marker seen at the goal (`taught`).
    #[serde(skip_serializing_if = "StereoTarget::is_marker")]
    pub target: StereoTarget,
    /// The radius of the ball about the target that `sweep stereo --mode
    /// physics` draws its start points from, m (Kim's 1 m, scaled).
    pub start_radius_m: f64,
    /// Where the gripper marker starts, relative to the target, world
    /// frame, m: the initial joints are solved for it from `arm.joints`.
    /// `arm.joints` as given when absent.
    pub start_offset_m: Option<[f64; 3]>,
}

/// Where the stereo task's θ_d comes from (`stereo.target`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StereoTarget {
    /// The target marker's stereo image, latched from the first frame set
    /// that measures it in both cameras: the tool marker meets the target
    /// marker, so the target must hide inside the tool marker at the end
    /// (a sphere smaller than the tool's).
    #[default]
    Marker,
    /// Teaching by showing: before the run the arm is posed with the tool
    /// point at the target marker's centre (inverse kinematics from the
    /// start), the pair renders it there and the tool marker's stereo
    /// image is θ_d. The target marker is then a place, not drawn. A tool
    /// tag needs it: two tags cannot end in one place.
    Taught,
}

impl StereoTarget {
    /// Whether it is the default, the target marker (left out of written
    /// scenarios).
    pub fn is_marker(&self) -> bool {
        *self == Self::Marker
    }
}

/// Malis's eye-in-hand task in the cell: the wrist camera, the object, the
/// law, and the calibration errors the law is given.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EyeInHandConfig {
    /// The law: `malis-transpose` (eqs. 18 + 26), `malis-decoupled` (18 + 22),
    /// `malis-transpose-planned` (26 following the planned image path (24)-(25)),
    /// `ibvs` or `pbvs`.
    pub law: EyeInHandLaw,
    /// The plan's duration t̄ of `malis-transpose-planned`, s.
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
    /// Apply the switching rule to `malis-decoupled` too (the paper states it for
    /// (26) only: off by default, as printed).
    pub switching_22: bool,
    /// How the laws estimate the rotation and the depth ratios Z/Z*:
    /// `resection` (against the believed 3-D reference points: the paper's
    /// estimate, unbiased under intrinsic error), `resection-depths` (its
    /// ratios with the two-view rotation) or `two-view` (the virtual
    /// plane's, its ratios biased by −log σ₂(ÃHÃ⁻¹) under intrinsic error).
    pub motion_estimate: MotionEstimate,
    /// Gain λ of `ibvs` and `pbvs`, s⁻¹.
    pub classic_gain: f64,
    /// Where `ibvs` evaluates its interaction matrix: `current`, `desired`
    /// (the default: it needs no depth estimate) or `mean`. Under the
    /// wrist scenario's errors the first two commands of `current` throw
    /// the markers out of view (the run stops with `features_lost` at
    /// 2.0 s), with any `motion_estimate`.
    pub ibvs_depth: IbvsDepth,
    /// The object marker whose image and depth define e_ν (0-based).
    pub reference_point: usize,
    /// The camera the task uses, by name (mounted on a link of the arm).
    pub camera: String,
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
    /// The law's time budget per call, s; None: one camera period. A law
    /// over it for 3 calls in a row (CPU time in lockstep, the wall clock
    /// in realtime) stops the run with `law_error`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub law_budget_s: Option<f64>,
    /// Save every n-th camera frame as PNG (0: none).
    pub frame_stride: u32,
    /// Animate every n-th camera frame set in `animation.gif` (0: none).
    pub animation_stride: u32,
    /// The animation shows each camera's image shrunk by this factor
    /// (1: full size), which bounds its size.
    pub animation_shrink: u32,
    /// What the lockstep loop renders and reads back each cycle.
    pub readout: super::ReadoutMode,
    /// Where the task's features come from: `detected` in the rendered
    /// images, or `projected` from the TRUE geometry (no rendering for
    /// perception).
    pub features: super::FeatureSource,
    /// Write a rerun recording of the run to this `.rrd` file (needs the
    /// `rerun` cargo feature); a relative path is taken in the run's output
    /// folder. `servocell run --rerun FILE` sets it. None: no recording.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rerun: Option<PathBuf>,
    /// The recording holds the images of every n-th frame set (0: none);
    /// everything else in it (poses, features, time series) is every cycle.
    pub rerun_image_stride: u32,
}

impl RuntimeConfig {
    /// The law's time budget per call: `law_budget_s`, or one camera
    /// period.
    pub fn law_budget(&self) -> std::time::Duration {
        std::time::Duration::from_secs_f64(self.law_budget_s.unwrap_or(1.0 / self.camera_hz))
    }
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
    /// Gaussian noise added to every measured image feature (each
    /// coordinate of each centroid) before the law sees it, px: the image
    /// noise of the benchmark, the same in both of its modes.
    pub feature_noise_px: f64,
    /// The seed of the faults' draws (drops, pixel and feature noise); the
    /// scenario's `seed` when absent (which also places the object's
    /// markers: a benchmark's trials vary this one alone).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// A card held in front of `occlusion_camera` from this time, s ...
    pub occlusion_start_s: Option<f64>,
    /// ... for this long, s.
    pub occlusion_duration_s: f64,
    /// ... in front of this camera, by name.
    pub occlusion_camera: String,
}

/// The arm and where it stands.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArmConfig {
    /// The URDF, relative to the scenario file, or `package://NAME/PATH`
    /// (looked up as meshes are: `SERVOCELL_PACKAGE_PATH`,
    /// `ROS_PACKAGE_PATH`, then the scenario's folder and its ancestors);
    /// the shipped arm when absent.
    pub urdf: Option<PathBuf>,
    /// The base's position in the world, m.
    pub base_xyz: [f64; 3],
    /// The base's orientation (URDF roll, pitch, yaw), rad.
    pub base_rpy: [f64; 3],
    /// The initial joint values, configuration order.
    pub joints: Vec<f64>,
    /// The end-effector link: the link whose twist the eye-in-hand laws
    /// command and whose frame the hand-eye errors are given in. Only the
    /// tasks that need it resolve it (the eye-in-hand task); when absent, the
    /// shipped arm's `tool_flange`, or the last link of the longest chain of
    /// a URDF of one's own.
    pub effector_link: Option<String>,
}

/// Where a camera or a marker is attached: fixed in the world, or on a link
/// of the arm with an offset in the link's frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MountConfig {
    /// `world`, or the name of a link of the arm.
    pub parent: String,
    /// The position in the parent's frame, m.
    pub xyz: [f64; 3],
    /// The orientation in the parent's frame (URDF roll, pitch, yaw of the
    /// camera frame: x right, y down, z forward), rad. Leave out with
    /// `forward` and `down`; identity when all three are absent.
    pub rpy: Option<[f64; 3]>,
    /// The optical axis in the parent's frame (with `down`, instead of `rpy`).
    pub forward: Option<[f64; 3]>,
    /// Image-down in the parent's frame, made orthogonal to `forward`.
    pub down: Option<[f64; 3]>,
}

/// A camera's image size and intrinsics; every key optional, so that the
/// same table gives the TRUE camera (where `width`, `height`, `fx` and `fy`
/// are required) and the BELIEVED one (where an absent key is the truth's).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IntrinsicsConfig {
    /// A calibration file (relative to the scenario file): OpenCV's
    /// `cv::FileStorage` YAML or XML, or a ROS `camera_info` YAML. Its
    /// image size, camera matrix and distortion are the values of every key
    /// not given here.
    pub calibration: Option<PathBuf>,
    /// Image width, px.
    pub width: Option<u32>,
    /// Image height, px.
    pub height: Option<u32>,
    /// Focal length along u, px.
    pub fx: Option<f64>,
    /// Focal length along v, px.
    pub fy: Option<f64>,
    /// Principal point u, px (the image centre, (width − 1)/2, when absent).
    pub cx: Option<f64>,
    /// Principal point v, px (the image centre when absent).
    pub cy: Option<f64>,
    /// Skew, px (0 when absent).
    pub skew: Option<f64>,
    /// Lens distortion: `{ model = "plumb_bob", k1, k2, p1, p2, k3 }` or
    /// `{ model = "fisheye", k1, k2, k3, k4 }` (none when absent).
    pub distortion: Option<Distortion>,
}

/// What the controller believes about a camera, where it differs from the
/// truth: any intrinsic, and the mount. The task's injected errors
/// (`kim.error_*`, `malis.*_error`) are applied on top of this.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BelievedConfig {
    /// The believed intrinsics; an absent key is the truth's.
    pub intrinsics: IntrinsicsConfig,
    /// The believed mount (same parent as the truth's); the truth's when
    /// absent.
    pub mount: Option<MountConfig>,
}

/// One camera of the cell.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Its name: frame folders, PNG files and tasks name it so.
    pub name: String,
    /// The TRUE intrinsics.
    pub intrinsics: IntrinsicsConfig,
    /// Where it is: in the world, or on a link.
    pub mount: MountConfig,
    /// What the controller believes, where it differs from the truth.
    #[serde(default)]
    pub believed: BelievedConfig,
    /// The image sensor, to the EMVA 1288 linear model
    /// ([`crate::camera::sensor`]): absent, a pixel is the rendered
    /// irradiance as it is (no noise); `sensor = {}` is the default
    /// machine-vision sensor, and any of its keys may be given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor: Option<SensorModel>,
}

/// A marker: a coloured ball on a link or in the world, drawn by the
/// renderer, found by the detector by its colour; or, with `tag`, an
/// AprilTag found by its code, its centre the marker's point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarkerConfig {
    /// Its name: tasks name their markers so.
    pub name: String,
    /// `world`, or the link of the arm it is attached to.
    #[serde(default = "world")]
    pub parent: String,
    /// Its centre in the parent's frame, m.
    #[serde(default)]
    pub xyz: [f64; 3],
    /// A tag's orientation in the parent's frame (URDF roll, pitch, yaw),
    /// rad: the tag faces its +z, its columns along x. A ball has none.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub rpy: [f64; 3],
    /// A ball's named colour (see [`marker_rgb`](super::marker_rgb)).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub color: String,
    /// A ball's radius, m.
    #[serde(default, skip_serializing_if = "is_zero_m")]
    pub radius_m: f64,
    /// `Some`: the marker is this AprilTag, not a ball (`color` and
    /// `radius_m` are then not given).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tag: Option<MarkerTagConfig>,
    /// Whether it glows (an LED marker): drawn in its colour whatever the
    /// light, a flat disc in every image, so the light cannot move its
    /// centroid. Otherwise (the default) it is shaded as everything else.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub emissive: bool,
}

/// A flat image in the cell (`[[planes]]`): a poster, a printed target, a
/// textured part. A `size_m` rectangle in its frame's x–y plane, facing
/// its +z, with the image over it whole (column 0 at −x, row 0 at +y),
/// filtered through its mipmaps as [`crate::render::TriangleMesh::texture`]
/// says. The image is shaded as everything else unless `emissive`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlaneConfig {
    /// Its name: the segmentation image calls it `plane NAME`.
    pub name: String,
    /// The image, a PNG of at most [`crate::render::MAX_TEXTURE_SIDE`] px a
    /// side, relative to the scenario file.
    pub image: PathBuf,
    /// Its width (along x) and height (along y), m.
    pub size_m: [f64; 2],
    /// `world`, or the link of the arm it is fixed to.
    #[serde(default = "world")]
    pub parent: String,
    /// Its centre in the parent's frame, m.
    #[serde(default)]
    pub xyz: [f64; 3],
    /// Its orientation in the parent's frame (URDF roll, pitch, yaw), rad.
    #[serde(default)]
    pub rpy: [f64; 3],
    /// Drawn as it is whatever the light (a screen, a backlit print).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub emissive: bool,
}

/// The cell's light: ambient light and one directional light, Lambert
/// shading (`rgb = colour · (ambient + directional · max(0, n · l))`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LightsConfig {
    /// The ambient light's intensity, linear R, G, B (0 to 10).
    pub ambient: [f64; 3],
    /// The directional light's intensity, linear R, G, B (0 to 10).
    pub directional: [f64; 3],
    /// The direction towards the directional light, world frame (any
    /// length; zero switches it off).
    pub direction_to_light: [f64; 3],
}

impl Default for LightsConfig {
    /// Ambient 0.35 and a white light of 0.65 from above, slightly from +x
    /// and −y ([`crate::render::Lights::default`]).
    fn default() -> Self {
        let lights = crate::render::Lights::default();
        Self {
            ambient: lights.ambient.map(f64::from),
            directional: lights.directional.map(f64::from),
            direction_to_light: lights.direction_to_light,
        }
    }
}

impl LightsConfig {
    /// The renderer's lights.
    pub fn lights(&self) -> crate::render::Lights {
        crate::render::Lights {
            ambient: self.ambient.map(|c| c as f32),
            directional: self.directional.map(|c| c as f32),
            direction_to_light: self.direction_to_light,
        }
    }

    /// Whether it is the default light (left out of written scenarios).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

/// The parent that is no link: the world.
pub const WORLD: &str = "world";

fn world() -> String {
    WORLD.to_owned()
}

impl Default for MountConfig {
    fn default() -> Self {
        Self {
            parent: world(),
            xyz: [0.0; 3],
            rpy: None,
            forward: None,
            down: None,
        }
    }
}

/// The object of the eye-in-hand task: markers at random points of a box.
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
    /// `Some`: the markers are AprilTags lying face up, each tag's four
    /// corners a point of the target; `None`: coloured spheres.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tags: Option<TagsConfig>,
}

/// A marker drawn as an AprilTag (`markers[i].tag`): one tag of a family,
/// flat, centred on the marker's point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarkerTagConfig {
    /// The family, as AprilTag spells it (`tag36h11`, ...).
    pub family: TagFamily,
    /// Its id in the family.
    pub id: u32,
    /// The side of its black border square, m (the white ring is outside
    /// it).
    pub size_m: f64,
}

fn is_zero(values: &[f64; 3]) -> bool {
    *values == [0.0; 3]
}

fn is_zero_m(value: &f64) -> bool {
    *value == 0.0
}

/// The object's markers as AprilTags: `object.markers` tags of one family
/// with consecutive ids, face up, their x along the world's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TagsConfig {
    /// The family, as AprilTag spells it (`tag36h11`, ...).
    pub family: TagFamily,
    /// The side of a tag's black border square, m (the white ring is
    /// outside it).
    pub size_m: f64,
    /// The first tag's id; the others follow.
    pub first_id: u32,
}

impl ObjectConfig {
    /// How many points the object has: a sphere's centre, or a tag's four
    /// corners, per marker.
    pub fn points(&self) -> usize {
        match self.tags {
            Some(_) => 4 * self.markers,
            None => self.markers,
        }
    }
}

impl TagsConfig {
    /// A tag's diagonal with everything outside its border square (the
    /// white ring), m: tags whose centres are closer can overlap in top
    /// view.
    pub fn diagonal_m(&self) -> f64 {
        let outer_m = self
            .family
            .pattern(self.first_id)
            .map_or(self.size_m, |pattern| pattern.outer_size_m(self.size_m));
        outer_m * std::f64::consts::SQRT_2
    }
}

impl Default for TagsConfig {
    /// tag36h11 from id 0, 5 cm.
    fn default() -> Self {
        Self {
            family: TagFamily::Tag36h11,
            size_m: 0.05,
            first_id: 0,
        }
    }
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

impl Default for StereoConfig {
    fn default() -> Self {
        Self {
            law: KimLaw::LocalNewton,
            gain_scale: 1.0,
            error_type: MiscalibrationType::OUTWARD,
            error_angle_deg: 11.0,
            cameras: ["stereo_left".to_owned(), "stereo_right".to_owned()],
            tool_marker: "gripper".to_owned(),
            target_marker: "target".to_owned(),
            target: StereoTarget::Marker,
            start_radius_m: 0.4,
            start_offset_m: Some([0.28, -0.04, -0.26]),
        }
    }
}

impl Default for EyeInHandConfig {
    /// The laws' settings of [`EyeInHandSettings::DEFAULT`], but a plan of
    /// 5 s and IBVS at the desired depths (which needs no depth estimate).
    fn default() -> Self {
        let laws = EyeInHandSettings::DEFAULT;
        Self {
            law: EyeInHandLaw::MalisTranspose,
            plan_duration_s: 5.0,
            lambda_v: laws.gains.lambda_v,
            lambda_w: laws.gains.lambda_w,
            delta: laws.gains.delta,
            delta_ramp: laws.gains.delta_ramp,
            switching_22: laws.switching_22,
            motion_estimate: laws.motion_estimate,
            classic_gain: laws.classic_gain,
            ibvs_depth: IbvsDepth::Desired,
            reference_point: laws.reference_point,
            camera: "wrist".to_owned(),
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

impl From<&EyeInHandConfig> for EyeInHandSettings {
    /// The laws' settings of the table: its keys are the settings' fields
    /// (`plan_duration_s` is the plan's duration), one to one.
    fn from(m: &EyeInHandConfig) -> Self {
        EyeInHandSettings {
            gains: MalisGains {
                lambda_v: m.lambda_v,
                lambda_w: m.lambda_w,
                delta: m.delta,
                delta_ramp: m.delta_ramp,
            },
            plan: PathPlan {
                duration_s: m.plan_duration_s,
            },
            classic_gain: m.classic_gain,
            ibvs_depth: m.ibvs_depth,
            reference_point: m.reference_point,
            switching_22: m.switching_22,
            motion_estimate: m.motion_estimate,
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
            law_budget_s: None,
            frame_stride: 3,
            animation_stride: 3,
            animation_shrink: 2,
            readout: super::ReadoutMode::Windows,
            features: super::FeatureSource::Detected,
            rerun: None,
            rerun_image_stride: 3,
        }
    }
}

impl Default for FaultConfig {
    fn default() -> Self {
        Self {
            drop_probability: 0.0,
            delay_frames: 0,
            pixel_noise_std: 0.0,
            feature_noise_px: 0.0,
            seed: None,
            occlusion_start_s: None,
            occlusion_duration_s: 0.0,
            occlusion_camera: "stereo_left".to_owned(),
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
            effector_link: None,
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
            tags: None,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_malis_table_converts_into_the_one_settings_type() {
        let settings = EyeInHandSettings::from(&EyeInHandConfig::default());
        // The scenario's defaults are the laws' own, but for the plan and
        // IBVS's depths.
        assert_eq!(
            settings,
            EyeInHandSettings {
                plan: PathPlan { duration_s: 5.0 },
                ibvs_depth: IbvsDepth::Desired,
                ..EyeInHandSettings::DEFAULT
            }
        );
        let table = EyeInHandConfig {
            lambda_v: 2.0,
            lambda_w: 3.0,
            delta: 0.2,
            delta_ramp: 0.05,
            plan_duration_s: 7.0,
            classic_gain: 4.0,
            ibvs_depth: IbvsDepth::Mean,
            reference_point: 3,
            switching_22: true,
            motion_estimate: MotionEstimate::TwoView,
            ..EyeInHandConfig::default()
        };
        let settings = EyeInHandSettings::from(&table);
        assert_eq!(
            settings.gains,
            MalisGains {
                lambda_v: 2.0,
                lambda_w: 3.0,
                delta: 0.2,
                delta_ramp: 0.05,
            }
        );
        assert_eq!(settings.plan.duration_s, 7.0);
        assert_eq!(settings.classic_gain, 4.0);
        assert_eq!(settings.ibvs_depth, IbvsDepth::Mean);
        assert_eq!(settings.reference_point, 3);
        assert!(settings.switching_22);
        assert_eq!(settings.motion_estimate, MotionEstimate::TwoView);
    }
}
