//! The cell a scenario resolves to: the arm's model loaded, the cameras
//! built, the object's markers drawn, and the start (and goal) joints solved
//! by inverse kinematics.

use std::path::{Path, PathBuf};

use nalgebra::Point3;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

use nalgebra::{Translation3, UnitQuaternion, Vector3};

use super::{
    IntrinsicsConfig, MountConfig, Scenario, ScenarioError, TaskKind, WORLD, camera_pose_looking_at,
};
use crate::camera::calibration::Believed;
use crate::camera::stereo::StereoRig;
use crate::camera::{
    Distortion, Intrinsics, PinholeCamera, check_image_size, check_intrinsics, check_lens,
    load_calibration,
};
use crate::geometry::{Pose, pose_from_parts, rotation_looking_along};
use crate::input::readable;
use crate::robot::ik::{self, IkGoal};
use crate::robot::resolve::ServoPoint;
use crate::robot::urdf::pose_from_xyz_rpy;
use crate::robot::{LinkId, MeshSearchPath, RobotModel, load_urdf, parse_urdf};
use crate::vision::{TagPattern, tag_corners_in_tag};

/// The shipped arm, embedded so the default scenario runs from any folder.
const SHIPPED_ARM_URDF: &str = include_str!("../../urdf/servocell_arm.urdf");
/// How messages name the shipped arm (it has no file on the user's machine).
const SHIPPED_ARM_NAME: &str = "<shipped arm urdf/servocell_arm.urdf>";
/// The shipped arm's end-effector link.
const SHIPPED_ARM_EFFECTOR: &str = "tool_flange";

/// Where a camera is, resolved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CameraMount {
    /// Fixed in the world: `world_from_camera`.
    World(Pose),
    /// On a link of the arm.
    Link {
        /// The link.
        link: LinkId,
        /// The camera frame in the link's: `link_from_camera`.
        link_from_camera: Pose,
    },
}

impl CameraMount {
    /// `world_from_camera` with the arm's links at `world_from_link`.
    pub fn world_from_camera(&self, world_from_link: &[Pose]) -> Pose {
        match self {
            CameraMount::World(pose) => *pose,
            CameraMount::Link {
                link,
                link_from_camera,
            } => world_from_link[link.0] * link_from_camera,
        }
    }

    /// The link it rides on, `None` in the world.
    pub fn link(&self) -> Option<LinkId> {
        match self {
            CameraMount::World(_) => None,
            CameraMount::Link { link, .. } => Some(*link),
        }
    }
}

/// A camera's parameters: intrinsics, lens and mount.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraSetup {
    /// Pinhole intrinsics, px.
    pub intrinsics: Intrinsics,
    /// Lens distortion.
    pub distortion: Distortion,
    /// Where it is.
    pub mount: CameraMount,
}

impl CameraSetup {
    /// The pixel a point given in camera coordinates is imaged at, through
    /// the lens (for a point in front of the camera).
    pub fn pixel_of_camera_point(&self, point_in_camera: &Point3<f64>) -> nalgebra::Vector2<f64> {
        let ideal = point_in_camera.coords.xy() / point_in_camera.z;
        self.intrinsics
            .pixel_from_normalized(&self.distortion.distort(&ideal))
    }

    /// The pinhole camera at its pose with the links at `world_from_link`.
    pub fn pinhole(&self, world_from_link: &[Pose]) -> PinholeCamera {
        PinholeCamera::new(
            self.intrinsics,
            self.mount.world_from_camera(world_from_link),
        )
    }
}

/// A camera of the cell: TRUE (what the renderer draws) and BELIEVED
/// (what the laws are given, before a task's injected errors).
#[derive(Clone, Debug)]
pub struct CellCamera {
    /// Its name.
    pub name: String,
    /// Image size, px.
    pub size: (u32, u32),
    /// The truth.
    pub truth: CameraSetup,
    /// The controller's belief (`believed` keys; the truth where absent).
    pub believed: Believed<CameraSetup>,
}

/// A marker of the cell, resolved.
#[derive(Clone, Debug)]
pub struct CellMarker {
    /// Its name.
    pub name: String,
    /// The link it is on, `None` in the world.
    pub link: Option<LinkId>,
    /// Its centre in the parent's frame.
    pub centre_in_parent: Point3<f64>,
    /// A ball's colour's name (empty for a tag).
    pub color: String,
    /// A ball's radius, m (0 for a tag).
    pub radius_m: f64,
    /// `Some`: the marker is this tag, centred on its point.
    pub tag: Option<MarkerTag>,
    /// Whether it glows (drawn unshaded).
    pub emissive: bool,
}

/// A marker drawn as an AprilTag, resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct MarkerTag {
    /// Its pattern (family and id).
    pub pattern: TagPattern,
    /// The side of its border square, m.
    pub size_m: f64,
    /// Takes tag coordinates (x along the pattern's columns, facing +z,
    /// the origin at its centre) to the parent's.
    pub parent_from_tag: Pose,
}

/// A flat image of the cell (`[[planes]]`), resolved: its file found and
/// decoded, so that a bad file is refused before any output is touched.
#[derive(Clone, Debug)]
pub struct CellPlane {
    /// Its name.
    pub name: String,
    /// The link it is on, `None` in the world.
    pub link: Option<LinkId>,
    /// Takes plane coordinates (x, y across it, z out of its face) to the
    /// parent's.
    pub parent_from_plane: Pose,
    /// Its width and height, m.
    pub size_m: [f64; 2],
    /// The PNG drawn on it, decoded (shared by the cell's copies).
    pub texture: std::sync::Arc<crate::render::TextureImage>,
    /// Whether it is drawn unshaded.
    pub emissive: bool,
}

impl CellMarker {
    /// Its centre, world frame, with the links at `world_from_link`.
    pub fn centre(&self, world_from_link: &[Pose]) -> Point3<f64> {
        match self.link {
            Some(link) => world_from_link[link.0] * self.centre_in_parent,
            None => self.centre_in_parent,
        }
    }
}

/// What the stereo task uses of the cell.
#[derive(Clone, Debug)]
pub struct StereoCell {
    /// Kim's camera 1 and camera 2: indices into [`Cell::cameras`].
    pub cameras: [usize; 2],
    /// The TRUE pair.
    pub rig: StereoRig,
    /// The pair as believed before the task's injected rotation errors.
    pub believed: Believed<StereoRig>,
    /// The tool marker and the target marker: indices into
    /// [`Cell::markers`].
    pub markers: [usize; 2],
    /// The tool marker's centre on its link: the point the law moves.
    pub tool_point: ServoPoint,
    /// The target marker's centre, world frame.
    pub target: Point3<f64>,
    /// θ_d is taught (`stereo.target = "taught"`): the tool marker seen
    /// with the arm at [`Cell::goal_joints`], the target marker not drawn.
    pub target_taught: bool,
    /// The radius of the ball of start points about the target, m.
    pub start_radius_m: f64,
}

/// What the eye-in-hand task uses of the cell.
#[derive(Clone, Copy, Debug)]
pub struct EyeInHandCell {
    /// The wrist camera: an index into [`Cell::cameras`].
    pub camera: usize,
    /// The link it rides on.
    pub camera_link: LinkId,
}

/// The workcell a scenario describes, resolved: models, cameras, markers,
/// points, and what the scenario's task uses of them.
#[derive(Clone, Debug)]
pub struct Cell {
    /// The arm.
    pub robot: RobotModel,
    /// Takes the arm's root-link coordinates to world coordinates.
    pub world_from_base: Pose,
    /// The initial configuration: `arm.joints`, or solved from it for the
    /// task's start (`stereo.start_offset_m`, the eye-in-hand task's start pose).
    pub initial_joints: Vec<f64>,
    /// The goal configuration, solved from the initial one: the eye-in-hand
    /// task's (the camera at its goal pose), and the stereo task's with a
    /// taught target (the tool point at the target marker's centre);
    /// `None` for the stereo task with a target marker.
    pub goal_joints: Option<Vec<f64>>,
    /// The link whose origin the laws' effector twists move: `arm.effector_link`
    /// for the eye-in-hand task, the tool marker's link for the stereo task.
    pub effector_link: LinkId,
    /// Every camera, in scenario order.
    pub cameras: Vec<CellCamera>,
    /// Every marker, in scenario order.
    pub markers: Vec<CellMarker>,
    /// Every flat image (`[[planes]]`), in scenario order.
    pub planes: Vec<CellPlane>,
    /// The stereo task's pair and markers (`None` for the eye-in-hand task).
    pub stereo: Option<StereoCell>,
    /// The eye-in-hand task's camera (`None` for the stereo task).
    pub eye_in_hand: Option<EyeInHandCell>,
    /// The object's points, world frame: its markers' centres, or with
    /// `object.tags` each tag's four corners (in [`tag_corners_in_tag`]'s
    /// order, the detector's), tag after tag.
    pub object_points: Vec<Point3<f64>>,
    /// The object's AprilTags (empty when its markers are spheres).
    pub object_tags: Vec<ObjectTag>,
}

/// One AprilTag of the object.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectTag {
    /// Its pattern (family and id).
    pub pattern: TagPattern,
    /// The side of its border square, m.
    pub size_m: f64,
    /// Where it lies: x along the pattern's columns, facing +z.
    pub world_from_tag: Pose,
}

impl ObjectTag {
    /// The corners, world frame, in [`tag_corners_in_tag`]'s order.
    pub fn corners(&self) -> [Point3<f64>; 4] {
        tag_corners_in_tag(self.size_m).map(|corner| self.world_from_tag * corner)
    }
}

impl Cell {
    /// The camera named `name`.
    pub fn camera(&self, name: &str) -> Option<&CellCamera> {
        self.cameras.iter().find(|camera| camera.name == name)
    }

    /// The stereo task's part, or an error saying the task is not stereo.
    pub fn stereo(&self) -> Result<&StereoCell, NotStereoTask> {
        self.stereo.as_ref().ok_or(NotStereoTask)
    }
}

/// The stereo task's part of a cell was asked for, and the scenario's task
/// is another ([`Cell::stereo`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("the scenario's task is not the stereo task (task.kind)")]
pub struct NotStereoTask;

/// What a cell is resolved with: the file the scenario came from (or its
/// name for the built-in one), for relative paths and error messages.
struct Resolving<'a> {
    scenario: &'a Scenario,
    file: Option<&'a Path>,
    shown: PathBuf,
}

impl Resolving<'_> {
    fn invalid(&self, key: &str, value: String, problem: String) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.shown.clone(),
            key: key.to_owned(),
            value,
            problem,
        }
    }

    /// The arm's model: the scenario's URDF (relative to the scenario file)
    /// or the shipped arm.
    fn robot(&self) -> Result<RobotModel, ScenarioError> {
        Ok(match &self.scenario.arm.urdf {
            Some(urdf) => {
                let base = self
                    .file
                    .and_then(Path::parent)
                    .unwrap_or_else(|| Path::new("."));
                let path = match urdf.to_str().and_then(|u| u.strip_prefix("package://")) {
                    Some(uri) => {
                        let search = MeshSearchPath::from_env();
                        let found = uri.split_once('/').and_then(|(package, relative)| {
                            search.find_package_file(package, relative, base)
                        });
                        found.ok_or_else(|| {
                            self.invalid(
                                "arm.urdf",
                                format!("{urdf:?}"),
                                format!(
                                    "not found in SERVOCELL_PACKAGE_PATH, ROS_PACKAGE_PATH ({}) or {} and its ancestors",
                                    search
                                        .directories
                                        .iter()
                                        .map(|d| d.display().to_string())
                                        .collect::<Vec<_>>()
                                        .join(":"),
                                    base.display()
                                ),
                            )
                        })?
                    }
                    None => base.join(urdf),
                };
                load_urdf(&path).map_err(|error| {
                    self.invalid("arm.urdf", format!("{urdf:?}"), error.to_string())
                })?
            }
            None => parse_urdf(
                SHIPPED_ARM_URDF,
                Path::new(SHIPPED_ARM_NAME),
                &MeshSearchPath::default(),
            )?,
        })
    }

    /// A link of the arm named by a scenario key.
    fn link(&self, robot: &RobotModel, key: &str, name: &str) -> Result<LinkId, ScenarioError> {
        robot
            .link_id(name)
            .map_err(|e| self.invalid(key, format!("\"{name}\""), e.to_string()))
    }

    /// A parent named by `key`: `None` for the world, else the link.
    fn parent(
        &self,
        robot: &RobotModel,
        key: &str,
        name: &str,
    ) -> Result<Option<LinkId>, ScenarioError> {
        if name == WORLD {
            Ok(None)
        } else {
            self.link(robot, key, name).map(Some)
        }
    }

    /// A mount: the parent's frame, then the offset.
    fn mount(
        &self,
        robot: &RobotModel,
        key: &str,
        mount: &MountConfig,
    ) -> Result<CameraMount, ScenarioError> {
        let parent_from_camera = match (mount.rpy, mount.forward, mount.down) {
            (None, None, None) => Pose::from_parts(
                Translation3::from(Vector3::from(mount.xyz)),
                UnitQuaternion::identity(),
            ),
            (Some(rpy), None, None) => pose_from_xyz_rpy(mount.xyz, rpy),
            (None, Some(forward), Some(down)) => {
                let rotation =
                    rotation_looking_along(&Vector3::from(forward), &Vector3::from(down))
                        .ok_or_else(|| {
                            self.invalid(
                                &format!("{key}.forward"),
                                format!("{forward:?}"),
                                format!("is parallel to {key}.down = {down:?} or zero"),
                            )
                        })?;
                pose_from_parts(rotation, Point3::from(mount.xyz))
            }
            _ => {
                return Err(self.invalid(
                    key,
                    format!("{mount:?}"),
                    "give the orientation as rpy, or as forward and down, not both".to_owned(),
                ));
            }
        };
        Ok(
            match self.parent(robot, &format!("{key}.parent"), &mount.parent)? {
                None => CameraMount::World(parent_from_camera),
                Some(link) => CameraMount::Link {
                    link,
                    link_from_camera: parent_from_camera,
                },
            },
        )
    }

    /// Intrinsics, image size and lens from `config`, each absent key taken
    /// from `base` (the truth, for a belief); without a base `width`,
    /// `height`, `fx` and `fy` are required. The resolved camera is held to
    /// [`crate::camera::limits`] whatever its values came from (keys, a
    /// calibration file, the truth): the error names `{key}.{field}`, and
    /// the calibration file when the camera has one.
    fn intrinsics(
        &self,
        key: &str,
        config: &IntrinsicsConfig,
        truth: Option<(&Intrinsics, (u32, u32), Distortion)>,
    ) -> Result<(Intrinsics, (u32, u32), Distortion), ScenarioError> {
        let true_size = truth.map(|t| t.1);
        // A calibration file takes the place of the truth as the base.
        let calibration_path = config.calibration.as_ref().map(|file| {
            self.file
                .and_then(Path::parent)
                .unwrap_or(Path::new("."))
                .join(file)
        });
        let calibration = match (&config.calibration, &calibration_path) {
            (Some(file), Some(path)) => Some(load_calibration(path).map_err(|error| {
                self.invalid(
                    &format!("{key}.calibration"),
                    format!("{file:?}"),
                    error.to_string(),
                )
            })?),
            _ => None,
        };
        let base = match &calibration {
            Some(c) => Some((&c.intrinsics, (c.width, c.height), c.distortion)),
            None => truth,
        };
        let required = |name: &str, value: Option<f64>, from_base: Option<f64>| {
            value.or(from_base).ok_or_else(|| {
                self.invalid(
                    &format!("{key}.{name}"),
                    "absent".to_owned(),
                    "is required".to_owned(),
                )
            })
        };
        let width = required(
            "width",
            config.width.map(f64::from),
            base.map(|b| f64::from(b.1.0)),
        )? as u32;
        let height = required(
            "height",
            config.height.map(f64::from),
            base.map(|b| f64::from(b.1.1)),
        )? as u32;
        if let Some(size) = true_size
            && size != (width, height)
        {
            return Err(self.invalid(
                &format!("{key}.width"),
                format!("{width}x{height}"),
                format!("a belief has the true image size, {}x{}", size.0, size.1),
            ));
        }
        let fx = required("fx", config.fx, base.map(|b| b.0.fx))?;
        let fy = required("fy", config.fy, base.map(|b| b.0.fy))?;
        let centre = |size: u32| (f64::from(size) - 1.0) / 2.0;
        let cx = config
            .cx
            .or(base.map(|b| b.0.cx))
            .unwrap_or_else(|| centre(width));
        let cy = config
            .cy
            .or(base.map(|b| b.0.cy))
            .unwrap_or_else(|| centre(height));
        let skew = config.skew.or(base.map(|b| b.0.skew)).unwrap_or(0.0);
        let intrinsics = Intrinsics::new(fx, fy, cx, cy, skew)
            .map_err(|e| self.invalid(key, String::new(), e.to_string()))?;
        let distortion = config.distortion.or(base.map(|b| b.2)).unwrap_or_default();
        let checked = check_image_size(width, height)
            .and_then(|()| check_intrinsics(&intrinsics, width, height))
            .and_then(|()| check_lens(&distortion, &intrinsics, width, height));
        if let Err(error) = checked {
            let problem = match &calibration_path {
                Some(path) => {
                    let field = error.field.as_str();
                    let given = match field {
                        "width" => config.width.is_some(),
                        "height" => config.height.is_some(),
                        "fx" => config.fx.is_some(),
                        "fy" => config.fy.is_some(),
                        "cx" => config.cx.is_some(),
                        "cy" => config.cy.is_some(),
                        "skew" => config.skew.is_some(),
                        _ => config.distortion.is_some(),
                    };
                    let whence = if given { "with" } else { "from" };
                    format!(
                        "{} ({whence} calibration file {})",
                        error.problem,
                        path.display()
                    )
                }
                None => error.problem,
            };
            return Err(self.invalid(&format!("{key}.{}", error.field), error.value, problem));
        }
        Ok((intrinsics, (width, height), distortion))
    }

    /// Every camera, TRUE and BELIEVED.
    fn cameras(&self, robot: &RobotModel) -> Result<Vec<CellCamera>, ScenarioError> {
        self.scenario
            .cameras
            .iter()
            .enumerate()
            .map(|(index, camera)| {
                let key = format!("cameras[{index}]");
                let (intrinsics, size, distortion) =
                    self.intrinsics(&format!("{key}.intrinsics"), &camera.intrinsics, None)?;
                let mount = self.mount(robot, &format!("{key}.mount"), &camera.mount)?;
                let truth = CameraSetup {
                    intrinsics,
                    distortion,
                    mount,
                };
                let believed = &camera.believed;
                let (intrinsics, _, distortion) = self.intrinsics(
                    &format!("{key}.believed.intrinsics"),
                    &believed.intrinsics,
                    Some((&intrinsics, size, distortion)),
                )?;
                let believed_mount = match &believed.mount {
                    None => mount,
                    Some(config) => {
                        let believed_key = format!("{key}.believed.mount");
                        let believed_mount = self.mount(robot, &believed_key, config)?;
                        if believed_mount.link() != mount.link() {
                            return Err(self.invalid(
                                &format!("{believed_key}.parent"),
                                format!("\"{}\"", config.parent),
                                format!("must be the true parent, \"{}\"", camera.mount.parent),
                            ));
                        }
                        believed_mount
                    }
                };
                Ok(CellCamera {
                    name: camera.name.clone(),
                    size,
                    truth,
                    believed: Believed::given(CameraSetup {
                        intrinsics,
                        distortion,
                        mount: believed_mount,
                    }),
                })
            })
            .collect()
    }

    /// Every marker.
    fn markers(&self, robot: &RobotModel) -> Result<Vec<CellMarker>, ScenarioError> {
        self.scenario
            .markers
            .iter()
            .enumerate()
            .map(|(index, marker)| {
                Ok(CellMarker {
                    name: marker.name.clone(),
                    link: self.parent(
                        robot,
                        &format!("markers[{index}].parent"),
                        &marker.parent,
                    )?,
                    centre_in_parent: Point3::from(marker.xyz),
                    color: marker.color.clone(),
                    radius_m: marker.radius_m,
                    tag: marker
                        .tag
                        .as_ref()
                        .map(|tag| {
                            let pattern = tag.family.pattern(tag.id).map_err(|error| {
                                self.invalid(
                                    &format!("markers[{index}].tag"),
                                    format!("{}:{}", tag.family, tag.id),
                                    error.to_string(),
                                )
                            })?;
                            Ok::<_, ScenarioError>(MarkerTag {
                                pattern,
                                size_m: tag.size_m,
                                parent_from_tag: pose_from_xyz_rpy(marker.xyz, marker.rpy),
                            })
                        })
                        .transpose()?,
                    emissive: marker.emissive,
                })
            })
            .collect()
    }

    /// Every flat image, its file relative to the scenario's folder,
    /// decoded.
    fn planes(&self, robot: &RobotModel) -> Result<Vec<CellPlane>, ScenarioError> {
        let base = self
            .file
            .and_then(Path::parent)
            .unwrap_or_else(|| Path::new("."));
        self.scenario
            .planes
            .iter()
            .enumerate()
            .map(|(index, plane)| {
                let image = base.join(&plane.image);
                let texture = crate::render::TextureImage::from_file(&image).map_err(|error| {
                    let detail = match error {
                        crate::render::RenderError::TextureFile { detail, .. } => detail,
                        other => other.to_string(),
                    };
                    self.invalid(
                        &format!("planes[{index}].image"),
                        format!("{:?}", plane.image),
                        format!("{detail} (read {})", image.display()),
                    )
                })?;
                Ok(CellPlane {
                    name: plane.name.clone(),
                    link: self.parent(robot, &format!("planes[{index}].parent"), &plane.parent)?,
                    parent_from_plane: pose_from_xyz_rpy(plane.xyz, plane.rpy),
                    size_m: plane.size_m,
                    texture: std::sync::Arc::new(texture),
                    emissive: plane.emissive,
                })
            })
            .collect()
    }

    /// The index of the camera or marker `name` in `names`, named by `key`.
    fn named<'n>(
        &self,
        key: &str,
        name: &str,
        names: impl Iterator<Item = &'n str>,
    ) -> Result<usize, ScenarioError> {
        let names: Vec<&str> = names.collect();
        names.iter().position(|n| *n == name).ok_or_else(|| {
            self.invalid(
                key,
                format!("\"{name}\""),
                format!(
                    "names none of the scenario's (they are {})",
                    names
                        .iter()
                        .map(|n| format!("\"{n}\""))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            )
        })
    }

    /// The stereo task's part: its pair (fixed in the world) and markers
    /// (the tool on the arm, the target in the world).
    fn stereo(
        &self,
        cameras: &[CellCamera],
        markers: &[CellMarker],
    ) -> Result<StereoCell, ScenarioError> {
        let stereo_task = &self.scenario.stereo;
        let mut pair = [0; 2];
        let mut truth = Vec::new();
        let mut believed = Vec::new();
        for (i, name) in stereo_task.cameras.iter().enumerate() {
            let key = format!("stereo.cameras[{i}]");
            let index = self.named(&key, name, cameras.iter().map(|c| c.name.as_str()))?;
            let camera = &cameras[index];
            let (CameraMount::World(pose), CameraMount::World(believed_pose)) =
                (camera.truth.mount, camera.believed.mount)
            else {
                return Err(self.invalid(
                    &key,
                    format!("\"{name}\""),
                    "the stereo task's cameras are fixed in the world (mount.parent = \"world\")"
                        .to_owned(),
                ));
            };
            pair[i] = index;
            truth.push(PinholeCamera::new(camera.truth.intrinsics, pose));
            believed.push(PinholeCamera::new(
                camera.believed.intrinsics,
                believed_pose,
            ));
        }
        if pair[0] == pair[1] {
            return Err(self.invalid(
                "stereo.cameras",
                format!("{:?}", stereo_task.cameras),
                "must be two different cameras".to_owned(),
            ));
        }
        let names = || markers.iter().map(|m| m.name.as_str());
        let tool = self.named("stereo.tool_marker", &stereo_task.tool_marker, names())?;
        let target = self.named("stereo.target_marker", &stereo_task.target_marker, names())?;
        let Some(tool_link) = markers[tool].link else {
            return Err(self.invalid(
                "stereo.tool_marker",
                format!("\"{}\"", stereo_task.tool_marker),
                "the tool marker must be on a link of the arm".to_owned(),
            ));
        };
        if markers[target].link.is_some() {
            return Err(self.invalid(
                "stereo.target_marker",
                format!("\"{}\"", stereo_task.target_marker),
                "the target marker must be fixed in the world (parent = \"world\")".to_owned(),
            ));
        }
        Ok(StereoCell {
            cameras: pair,
            rig: StereoRig {
                cameras: [truth[0], truth[1]],
            },
            believed: Believed::given(StereoRig {
                cameras: [believed[0], believed[1]],
            }),
            markers: [tool, target],
            tool_point: ServoPoint {
                link: tool_link,
                point_in_link: markers[tool].centre_in_parent,
            },
            target: markers[target].centre_in_parent,
            target_taught: stereo_task.target == super::StereoTarget::Taught,
            start_radius_m: stereo_task.start_radius_m,
        })
    }

    /// The eye-in-hand task's camera: on a link of the arm.
    fn wrist(&self, cameras: &[CellCamera]) -> Result<EyeInHandCell, ScenarioError> {
        let name = &self.scenario.eye_in_hand.camera;
        let camera = self.named(
            "eye_in_hand.camera",
            name,
            cameras.iter().map(|c| c.name.as_str()),
        )?;
        let camera_link = cameras[camera].truth.mount.link().ok_or_else(|| {
            self.invalid(
                "eye_in_hand.camera",
                format!("\"{name}\""),
                "the eye-in-hand task's camera rides on a link of the arm (mount.parent)"
                    .to_owned(),
            )
        })?;
        Ok(EyeInHandCell {
            camera,
            camera_link,
        })
    }

    /// The arm's end-effector link (`arm.effector_link`, or the shipped
    /// arm's `tool_flange`, or the last link of the URDF's longest chain).
    fn effector_link(&self, robot: &RobotModel) -> Result<LinkId, ScenarioError> {
        let arm = &self.scenario.arm;
        match (&arm.effector_link, &arm.urdf) {
            (Some(name), _) => self.link(robot, "arm.effector_link", name),
            (None, None) => self.link(robot, "arm.effector_link", SHIPPED_ARM_EFFECTOR),
            (None, Some(_)) => Ok(robot.deepest_link()),
        }
    }

    /// The joints that put `link` at `goal`, solved from `seed` (named
    /// `from` in the error); the error names `key` and its `value`.
    fn reach(
        &self,
        arm: (&RobotModel, &Pose),
        (key, value): (&str, String),
        link: LinkId,
        goal: IkGoal,
        (seed, from): (&[f64], &str),
    ) -> Result<Vec<f64>, ScenarioError> {
        match ik::solve(arm.0, arm.1, link, &goal, seed)? {
            Ok(q) => Ok(q),
            Err(failure) => Err(self.invalid(
                key,
                value,
                format!(
                    "the arm cannot reach it from {from} ({:.3} m, {:.2} deg left)",
                    failure.position_error_m,
                    failure.rotation_error_rad.to_degrees()
                ),
            )),
        }
    }

    /// The wrist camera's pose at `from` looking at `to`, named by `key`.
    fn camera_pose(
        &self,
        key: &str,
        from: [f64; 3],
        to: [f64; 3],
        roll_deg: f64,
    ) -> Result<Pose, ScenarioError> {
        camera_pose_looking_at(from, to, roll_deg).ok_or_else(|| {
            self.invalid(
                key,
                format!("{from:?}"),
                "the camera cannot look at its point from there".to_owned(),
            )
        })
    }

    /// The start joints and, for the eye-in-hand task, the goal joints.
    fn start_and_goal(
        &self,
        arm: (&RobotModel, &Pose),
        cameras: &[CellCamera],
        task: (Option<&StereoCell>, Option<&EyeInHandCell>),
    ) -> Result<(Vec<f64>, Option<Vec<f64>>), ScenarioError> {
        let scenario = self.scenario;
        if let Some(stereo) = task.0 {
            let tool = stereo.tool_point;
            let start = match scenario.stereo.start_offset_m {
                Some(offset) => self.reach(
                    arm,
                    ("stereo.start_offset_m", format!("{offset:?}")),
                    tool.link,
                    IkGoal::Point {
                        point_in_link: tool.point_in_link,
                        target: stereo.target + Vector3::from(offset),
                    },
                    (&scenario.arm.joints, "arm.joints"),
                )?,
                None => scenario.arm.joints.clone(),
            };
            if !stereo.target_taught {
                return Ok((start, None));
            }
            // Taught where the tool will arrive: at the target, turned as
            // at the start (the stereo laws command no rotation).
            let world_from_tool_link = *arm
                .0
                .forward_kinematics(&start, arm.1)?
                .world_from(tool.link);
            let rotation = world_from_tool_link.rotation;
            let goal = Pose::from_parts(
                (stereo.target - rotation * tool.point_in_link).into(),
                rotation,
            );
            let target = &self.scenario.stereo.target_marker;
            let goal = self.reach(
                arm,
                (
                    "stereo.target",
                    format!(
                        "\"taught\" (the tool at marker \"{target}\", {:?}, turned as at the start)",
                        stereo.target.coords.as_slice()
                    ),
                ),
                tool.link,
                IkGoal::Pose(goal),
                (&start, "the start"),
            )?;
            return Ok((start, Some(goal)));
        }
        let Some(wrist) = task.1 else {
            return Ok((scenario.arm.joints.clone(), None));
        };
        let CameraMount::Link {
            link,
            link_from_camera,
        } = cameras[wrist.camera].truth.mount
        else {
            unreachable!("the wrist camera rides on a link (EyeInHandCell)")
        };
        let camera_from_link = link_from_camera.inverse();
        let m = &scenario.eye_in_hand;
        let start = self.camera_pose(
            "eye_in_hand.start_camera_xyz",
            m.start_camera_xyz,
            m.start_look_at_xyz,
            m.start_roll_deg,
        )?;
        let goal = self.camera_pose(
            "eye_in_hand.goal_camera_xyz",
            m.goal_camera_xyz,
            m.goal_look_at_xyz,
            m.goal_roll_deg,
        )?;
        let q_start = self.reach(
            arm,
            (
                "eye_in_hand.start_camera_xyz",
                format!("{:?}", m.start_camera_xyz),
            ),
            link,
            IkGoal::Pose(start * camera_from_link),
            (&scenario.arm.joints, "arm.joints"),
        )?;
        let q_goal = self.reach(
            arm,
            (
                "eye_in_hand.goal_camera_xyz",
                format!("{:?}", m.goal_camera_xyz),
            ),
            link,
            IkGoal::Pose(goal * camera_from_link),
            (&q_start, "the start"),
        )?;
        Ok((q_start, Some(q_goal)))
    }
}

impl Scenario {
    /// Resolves the scenario into the cell it describes; `file` is where it
    /// came from (relative paths start there), `None` for the built-in one.
    /// Only the task's own cameras, markers and links are required to be
    /// what the task needs (a stereo run needs no effector link).
    pub fn cell(&self, file: Option<&Path>) -> Result<Cell, ScenarioError> {
        let resolving = Resolving {
            scenario: self,
            file,
            shown: file.map_or_else(|| PathBuf::from(super::BUILT_IN), Path::to_path_buf),
        };
        let robot = resolving.robot()?;
        if self.arm.joints.len() != robot.dof() {
            return Err(resolving.invalid(
                "arm.joints",
                format!("{:?}", self.arm.joints),
                format!("the arm has {} movable joints", robot.dof()),
            ));
        }
        let cameras = resolving.cameras(&robot)?;
        let markers = resolving.markers(&robot)?;
        let planes = resolving.planes(&robot)?;
        if self.faults.occlusion_start_s.is_some() {
            resolving.named(
                "faults.occlusion_camera",
                &self.faults.occlusion_camera,
                cameras.iter().map(|c| c.name.as_str()),
            )?;
        }
        let (stereo, wrist) = match self.task.kind {
            TaskKind::Stereo => (Some(resolving.stereo(&cameras, &markers)?), None),
            TaskKind::EyeInHand => (None, Some(resolving.wrist(&cameras)?)),
        };
        let effector_link = match &stereo {
            Some(stereo) => stereo.tool_point.link,
            None => resolving.effector_link(&robot)?,
        };
        let object_centres = self.object_points(&resolving.shown)?;
        let object_tags = self.object_tags(&object_centres, &resolving.shown)?;
        let object_points = if object_tags.is_empty() {
            object_centres
        } else {
            object_tags.iter().flat_map(ObjectTag::corners).collect()
        };
        let world_from_base = pose_from_xyz_rpy(self.arm.base_xyz, self.arm.base_rpy);
        let (initial_joints, goal_joints) = resolving.start_and_goal(
            (&robot, &world_from_base),
            &cameras,
            (stereo.as_ref(), wrist.as_ref()),
        )?;
        Ok(Cell {
            robot,
            world_from_base,
            initial_joints,
            goal_joints,
            effector_link,
            cameras,
            markers,
            planes,
            stereo,
            eye_in_hand: wrist,
            object_points,
            object_tags,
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
                    value: readable(o.min_separation_m),
                    problem: format!(
                        "{} {} that far apart do not fit in object.size_m",
                        o.markers,
                        if o.tags.is_some() { "tags" } else { "markers" }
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

    /// With `object.tags`, a tag face up at each of the object's
    /// `centres`; otherwise none.
    fn object_tags(
        &self,
        centres: &[Point3<f64>],
        file: &Path,
    ) -> Result<Vec<ObjectTag>, ScenarioError> {
        let Some(tags) = &self.object.tags else {
            return Ok(Vec::new());
        };
        centres
            .iter()
            .zip(tags.first_id..)
            .map(|(centre, id)| {
                let pattern = tags
                    .family
                    .pattern(id)
                    .map_err(|error| ScenarioError::Invalid {
                        file: file.to_path_buf(),
                        key: "object.tags.first_id".to_owned(),
                        value: tags.first_id.to_string(),
                        problem: error.to_string(),
                    })?;
                Ok(ObjectTag {
                    pattern,
                    size_m: tags.size_m,
                    world_from_tag: Pose::from_parts(
                        Translation3::from(centre.coords),
                        UnitQuaternion::identity(),
                    ),
                })
            })
            .collect()
    }
}
