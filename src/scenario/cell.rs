//! The cell a scenario resolves to: the arm's model loaded, the cameras
//! built, the object's markers drawn, and the start (and goal) joints solved
//! by inverse kinematics.

use std::path::{Path, PathBuf};

use nalgebra::Point3;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

use super::{Scenario, ScenarioError, TaskKind, camera_pose_looking_at};
use crate::camera::Intrinsics;
use crate::camera::stereo::StereoRig;
use crate::geometry::Pose;
use crate::robot::ik::{self, IkGoal};
use crate::robot::urdf::pose_from_xyz_rpy;
use crate::robot::{LinkId, MeshSearchPath, RobotModel, Shape, load_urdf, parse_urdf};

/// The shipped arm, embedded so the default scenario runs from any folder.
const SHIPPED_ARM_URDF: &str = include_str!("../../urdf/servocell_arm.urdf");
/// How messages name the shipped arm (it has no file on the user's machine).
const SHIPPED_ARM_NAME: &str = "<shipped arm urdf/servocell_arm.urdf>";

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
                load_urdf(&base.join(urdf)).map_err(|error| {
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

    /// The TRUE stereo pair (Kim's rig, scaled) and the wrist camera's
    /// TRUE intrinsics.
    fn cameras(&self) -> Result<(StereoRig, Intrinsics), ScenarioError> {
        let s = &self.scenario.stereo;
        let intrinsics = Intrinsics::centred(s.focal_px, s.width, s.height)
            .map_err(|e| self.invalid("stereo.focal_px", s.focal_px.to_string(), e.to_string()))?;
        let centre = Point3::from(s.baseline_centre_xyz);
        let stereo = StereoRig::kim_section_v(centre, 1.0 * s.scale, intrinsics)
            .map_err(|e| self.invalid("stereo", String::new(), e.to_string()))?;
        let c = &self.scenario.wrist_camera;
        let wrist = Intrinsics::new(
            c.fx,
            c.fy,
            c.cx.unwrap_or((f64::from(c.width) - 1.0) / 2.0),
            c.cy.unwrap_or((f64::from(c.height) - 1.0) / 2.0),
            c.skew,
        )
        .map_err(|e| self.invalid("wrist_camera", String::new(), e.to_string()))?;
        Ok((stereo, wrist))
    }

    /// The joints that put `link` at `goal`, solved from `seed`; an error
    /// naming `key` when the arm cannot reach it.
    fn reach(
        &self,
        arm: (&RobotModel, &Pose),
        key: &str,
        link: LinkId,
        goal: IkGoal,
        seed: &[f64],
    ) -> Result<Vec<f64>, ScenarioError> {
        match ik::solve(arm.0, arm.1, link, &goal, seed)? {
            Ok(q) => Ok(q),
            Err(failure) => Err(self.invalid(
                key,
                format!("{goal:?}"),
                format!(
                    "the arm cannot reach it from arm.joints ({:.3} m, {:.2} deg left)",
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

    /// The start joints and, for the wrist task, the goal joints.
    fn start_and_goal(
        &self,
        arm: (&RobotModel, &Pose),
        links: (LinkId, LinkId),
        stereo_target: Point3<f64>,
    ) -> Result<(Vec<f64>, Option<Vec<f64>>), ScenarioError> {
        let scenario = self.scenario;
        let (marker_link, camera_link) = links;
        match scenario.task.kind {
            TaskKind::Stereo => match scenario.kim.start_offset_m {
                Some(offset) => {
                    let start = stereo_target + nalgebra::Vector3::from(offset);
                    let q = self.reach(
                        arm,
                        "kim.start_offset_m",
                        marker_link,
                        IkGoal::Position(start),
                        &scenario.arm.joints,
                    )?;
                    Ok((q, None))
                }
                None => Ok((scenario.arm.joints.clone(), None)),
            },
            TaskKind::Wrist => {
                let m = &scenario.malis;
                let start = self.camera_pose(
                    "malis.start_camera_xyz",
                    m.start_camera_xyz,
                    m.start_look_at_xyz,
                    m.start_roll_deg,
                )?;
                let goal = self.camera_pose(
                    "malis.goal_camera_xyz",
                    m.goal_camera_xyz,
                    m.goal_look_at_xyz,
                    m.goal_roll_deg,
                )?;
                let q_start = self.reach(
                    arm,
                    "malis.start_camera_xyz",
                    camera_link,
                    IkGoal::Pose(start),
                    &scenario.arm.joints,
                )?;
                let q_goal = self.reach(
                    arm,
                    "malis.goal_camera_xyz",
                    camera_link,
                    IkGoal::Pose(goal),
                    &q_start,
                )?;
                Ok((q_start, Some(q_goal)))
            }
        }
    }
}

impl Scenario {
    /// Resolves the scenario into the cell it describes; `file` is where it
    /// came from (relative paths start there), `None` for the built-in one.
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
        let marker_link = resolving.link(&robot, "arm.marker_link", &self.arm.marker_link)?;
        // The gripper marker is the URDF's ball on that link: without one
        // the stereo task would look for a marker that is not there.
        let carries_ball = robot
            .link(marker_link)
            .visuals
            .iter()
            .any(|visual| matches!(visual.shape, Shape::Sphere { .. }));
        if self.task.kind == TaskKind::Stereo && !carries_ball {
            return Err(resolving.invalid(
                "arm.marker_link",
                format!("\"{}\"", self.arm.marker_link),
                "the link carries no sphere visual to serve as the gripper marker".to_owned(),
            ));
        }
        let camera_link = resolving.link(&robot, "arm.camera_link", &self.arm.camera_link)?;
        let effector_link =
            resolving.link(&robot, "malis.effector_link", &self.malis.effector_link)?;
        let (stereo, wrist_intrinsics) = resolving.cameras()?;
        let object_points = self.object_points(&resolving.shown)?;
        let world_from_base = pose_from_xyz_rpy(self.arm.base_xyz, self.arm.base_rpy);
        let s = &self.stereo;
        let stereo_target = self.kim.target_xyz.map_or_else(
            || StereoRig::kim_target(Point3::from(s.baseline_centre_xyz), 2.5 * s.scale),
            Point3::from,
        );
        let (initial_joints, goal_joints) = resolving.start_and_goal(
            (&robot, &world_from_base),
            (marker_link, camera_link),
            stereo_target,
        )?;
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
            wrist_size: (self.wrist_camera.width, self.wrist_camera.height),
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
