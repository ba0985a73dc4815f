//! Building a loop from a scenario: the physics world, the camera stage,
//! the believed cameras and the law, the perception of the task, the faults
//! and the TRUE error the run is judged by.

use std::sync::Arc;

use nalgebra::{Rotation3, Unit, Vector2, Vector3};
use thiserror::Error;

use super::control::link_origin;
use super::perception::match_markers;
use super::{ArmState, Capture, ControlOutput, Stage, Timings};
use super::{CameraStage, Control, FaultInjector, Law, Perception};
use crate::camera::calibration::Believed;
use crate::camera::{CameraError, PinholeCamera};
use crate::experiment::hybrid::HandEyeError;
use crate::experiment::stereo::believed_rig;
use crate::geometry::Pose;
use crate::physics::{ArmSimulation, PhysicsError, PhysicsParams};
use crate::render::{RenderError, Renderer};
use crate::robot::{LinkId, RobotError};
use crate::scenario::{Cell, Scenario, TaskKind};
use crate::servo::malis::{MalisController, MalisGains, PathPlan, TranslationLaw};
use crate::vision::VisionError;

/// Why a loop could not be built or run.
#[derive(Debug, Error)]
pub enum RuntimeError {
    /// The renderer failed.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// The detector or tracker refused its input.
    #[error(transparent)]
    Vision(#[from] VisionError),
    /// The robot model refused a configuration.
    #[error(transparent)]
    Robot(#[from] RobotError),
    /// The physics world could not be built.
    #[error(transparent)]
    Physics(#[from] PhysicsError),
    /// A believed camera is invalid.
    #[error(transparent)]
    Camera(#[from] CameraError),
    /// The scenario cannot be run as written.
    #[error("{key}: {problem}")]
    Setup {
        /// The scenario key at fault.
        key: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// An output could not be written.
    #[error(transparent)]
    Output(#[from] crate::experiment::output::OutputError),
}

/// The TRUE error a run is judged by (never seen by the law).
#[derive(Clone, Debug)]
pub enum Truth {
    /// The gripper marker's centre to the target marker's.
    Stereo {
        /// The gripper marker's link.
        marker_link: LinkId,
        /// The target marker's centre, world frame.
        target: nalgebra::Point3<f64>,
    },
    /// The wrist camera's pose to the pose it had in the reference image.
    Wrist {
        /// The camera's link.
        camera_link: LinkId,
        /// `world_from_camera` at the goal.
        world_from_goal: Pose,
    },
}

impl Truth {
    /// The position error, m, and the rotation error, rad (0 for the
    /// stereo task), with the arm at `world_from_link`.
    pub fn errors(&self, world_from_link: &[Pose]) -> (f64, f64) {
        match self {
            Truth::Stereo {
                marker_link,
                target,
            } => {
                let marker = world_from_link[marker_link.0].translation.vector;
                ((marker - target.coords).norm(), 0.0)
            }
            Truth::Wrist {
                camera_link,
                world_from_goal,
            } => {
                let goal_from_camera = world_from_goal.inverse() * world_from_link[camera_link.0];
                (
                    goal_from_camera.translation.vector.norm(),
                    goal_from_camera.rotation.angle(),
                )
            }
        }
    }
}

/// A loop ready to run: every stage built from one scenario.
pub struct Loop {
    /// The scenario, exactly as run.
    pub scenario: Scenario,
    /// Its cell.
    pub cell: Cell,
    /// The physics stage.
    pub physics: ArmSimulation,
    /// The camera stage.
    pub camera: CameraStage,
    /// The perception stage.
    pub perception: Perception,
    /// The control stage.
    pub control: Control,
    /// The faults between camera and perception.
    pub faults: FaultInjector,
    /// What the run is judged by.
    pub truth: Truth,
}

impl Loop {
    /// Builds every stage of `scenario`'s loop on `renderer` (shared: a
    /// sweep builds many loops on one device).
    pub fn build(
        scenario: Scenario,
        cell: Cell,
        renderer: Arc<Renderer>,
    ) -> Result<Self, RuntimeError> {
        let physics_params = PhysicsParams {
            dt_s: 1.0 / scenario.runtime.physics_hz,
            ..PhysicsParams::default()
        };
        let physics = ArmSimulation::new(
            &cell.robot,
            &cell.world_from_base,
            &cell.initial_joints,
            physics_params,
        )?;
        let world_from_link = physics.link_poses();
        let mut camera = CameraStage::new(renderer, &scenario, &cell, &world_from_link)?;
        let faults = FaultInjector::new(scenario.faults.clone(), scenario.seed);
        let (perception, control, truth) = match scenario.task.kind {
            TaskKind::Stereo => stereo_task(&scenario, &cell, &camera)?,
            TaskKind::Wrist => wrist_task(&scenario, &cell, &mut camera, &world_from_link)?,
        };
        Ok(Self {
            scenario,
            cell,
            physics,
            camera,
            perception,
            control,
            faults,
            truth,
        })
    }

    /// Physics steps in the scenario's duration.
    pub fn total_steps(&self) -> u64 {
        (self.scenario.task.duration_s * self.scenario.runtime.physics_hz).round() as u64
    }

    /// The arm now.
    pub fn state(&self) -> ArmState {
        ArmState {
            t_s: self.physics.time_s(),
            q: self.physics.joint_positions(),
            q_dot: self.physics.joint_velocities(),
            world_from_link: self.physics.link_poses(),
        }
    }

    /// Perception and control of one delivered capture, with the arm
    /// measured `now` (the joints are read when the command is computed,
    /// even when the image is older).
    pub fn cycle(
        &mut self,
        capture: &Capture,
        now: &ArmState,
        timings: &mut Timings,
    ) -> Result<ControlOutput, RuntimeError> {
        cycle(
            &mut self.perception,
            &mut self.control,
            capture,
            now,
            timings,
        )
    }
}

/// Perception and control of one capture (shared by both modes).
pub(super) fn cycle(
    perception: &mut Perception,
    control: &mut Control,
    capture: &Capture,
    now: &ArmState,
    timings: &mut Timings,
) -> Result<ControlOutput, RuntimeError> {
    let (features, detection) = perception.perceive(capture)?;
    timings.record(Stage::Detection, detection);
    let output = control.control(&features, &now.q, &now.world_from_link, now.t_s)?;
    timings.record(Stage::Law, output.law_time);
    timings.record(Stage::Resolution, output.resolve_time);
    Ok(output)
}

/// Kim's task: the believed pair, the law, the two stereo frames.
fn stereo_task(
    scenario: &Scenario,
    cell: &Cell,
    camera: &CameraStage,
) -> Result<(Perception, Control, Truth), RuntimeError> {
    let kim = &scenario.kim;
    let law = kim.law;
    let error_type = kim.error_type;
    let rig = believed_rig(
        &cell.stereo,
        &error_type.miscalibrations(kim.error_angle_deg.to_radians()),
    )?;
    let views = camera.views();
    let perception = Perception::stereo(
        &scenario.arm.marker_color,
        &scenario.stereo.target_color,
        [
            camera.position(views.stereo[0]),
            camera.position(views.stereo[1]),
        ],
    )?;
    let control = Control::new(
        cell.robot.clone(),
        cell.world_from_base,
        link_origin(cell.marker_link),
        Law::Kim {
            law,
            rig,
            nominal: Believed::assume_exact(cell.stereo),
            gain_scale: kim.gain_scale,
            controller: None,
        },
    );
    let truth = Truth::Stereo {
        marker_link: cell.marker_link,
        target: cell.stereo_target,
    };
    Ok((perception, control, truth))
}

/// Malis's task: the reference image rendered at the goal, the believed
/// camera, the law, the tracker started on the first frame.
fn wrist_task(
    scenario: &Scenario,
    cell: &Cell,
    camera: &mut CameraStage,
    world_from_link: &[Pose],
) -> Result<(Perception, Control, Truth), RuntimeError> {
    let m = &scenario.malis;
    let goal_joints = cell.goal_joints.as_ref().ok_or(RuntimeError::Setup {
        key: "task.kind",
        problem: "the wrist task needs a goal configuration".to_owned(),
    })?;
    let goal_poses = cell
        .robot
        .forward_kinematics(goal_joints, &cell.world_from_base)?
        .world_from_link;
    let true_camera = |world_from_link: &[Pose]| {
        PinholeCamera::new(cell.wrist_intrinsics, world_from_link[cell.camera_link.0])
    };
    let expected = |camera: &PinholeCamera| -> Vec<[f64; 2]> {
        cell.object_points
            .iter()
            .map(|p| {
                let pixel = camera.pixel_of_camera_point(&camera.point_in_camera(p));
                [pixel.x, pixel.y]
            })
            .collect()
    };
    // Teaching by showing: the reference image is rendered with the arm at
    // the goal; the correspondence comes from the object model projected
    // through the TRUE camera (a user labelling the markers once).
    let goal_camera = true_camera(&goal_poses);
    let reference_px: Vec<Vector2<f64>> =
        camera.render_wrist_at(cell, &goal_poses, |frame| {
            match_markers(frame, &scenario.object.color, &expected(&goal_camera))
        })??;
    let start_camera = true_camera(world_from_link);
    let wrist_frame = camera.position(camera.views().wrist);
    let perception = Perception::wrist(
        &scenario.object.color,
        &expected(&start_camera),
        wrist_frame,
    )?;

    // The believed camera: intrinsics and hand-eye with the scenario's
    // errors; `effector_from_camera` is the true mounting otherwise.
    let effector_from_camera =
        world_from_link[cell.effector_link.0].inverse() * world_from_link[cell.camera_link.0];
    let mounted = PinholeCamera::new(cell.wrist_intrinsics, effector_from_camera);
    let axis = Unit::try_new(Vector3::from(m.hand_eye_rotation_axis), 1e-12).ok_or(
        RuntimeError::Setup {
            key: "malis.hand_eye_rotation_axis",
            problem: "must not be zero".to_owned(),
        },
    )?;
    let hand_eye = HandEyeError {
        fx: m.fx_error,
        fy: m.fy_error,
        du_px: m.principal_point_shift_px[0],
        dv_px: m.principal_point_shift_px[1],
        rotation: Rotation3::from_axis_angle(&axis, m.hand_eye_rotation_deg.to_radians()),
        translation_m: Vector3::from(m.hand_eye_translation_m),
    };
    let believed: Believed<PinholeCamera> = hand_eye.believe_mounted(&mounted)?;
    let reference_depth_m = goal_camera
        .point_in_camera(&cell.object_points[m.reference_point])
        .z;
    let law = match m.law.as_str() {
        "hybrid-22" => TranslationLaw::Decoupled,
        _ => TranslationLaw::Transpose,
    };
    let controller = MalisController::new(
        law,
        MalisGains {
            lambda_v: m.lambda_v,
            lambda_w: m.lambda_w,
            delta: m.delta,
            delta_ramp: m.delta_ramp,
        },
        believed,
        reference_depth_m * (1.0 + m.depth_error),
        // The control stage puts the reference point first.
        0,
        reference_px[m.reference_point],
    );
    let control = Control::new(
        cell.robot.clone(),
        cell.world_from_base,
        link_origin(cell.effector_link),
        Law::Malis {
            controller,
            believed,
            reference_px,
            reference_point: m.reference_point,
            plan: m.planned.then_some(PathPlan {
                duration_s: m.plan_duration_s,
            }),
            started_s: None,
        },
    );
    let truth = Truth::Wrist {
        camera_link: cell.camera_link,
        world_from_goal: *goal_camera.world_from_camera(),
    };
    Ok((perception, control, truth))
}
