//! Malis's eye-in-hand task: the wrist camera sees the object's markers; an
//! eye-in-hand law moves the camera to where it took the reference image.
//! Converged = the TRUE camera pose within tolerance of its pose at the
//! goal.

use std::sync::Arc;
use std::time::Instant;

use nalgebra::{Rotation3, Unit, Vector2, Vector3};

use super::{
    Convergence, CycleStatus, ImageFeature, LawTimer, Task, TaskCycle, Tolerance, TrueError,
    twist_in_world,
};
use crate::camera::calibration::{Believed, HandEyeMiscalibration};
use crate::camera::{Distortion, PinholeCamera};
use crate::geometry::Pose;
use crate::image::PixelWindow;
use crate::robot::LinkId;
use crate::robot::resolve::ServoPoint;
use crate::runtime::perception::{
    EyeInHandPerception, ObjectProjection, ObjectTracking, match_markers,
};
use crate::runtime::{ArmState, CameraStage, Capture, FeatureNoise, RuntimeError};
use crate::scenario::{
    CameraMount, Cell, FeatureSource, MIN_OBJECT_MARKERS, ObjectConfig, Scenario,
};
use crate::servo::{EyeInHandBelief, EyeInHandFeatures, EyeInHandServoLaw, LawHalt, SavedState};

/// The eye-in-hand task with any eye-in-hand law.
pub struct EyeInHandTask {
    perception: EyeInHandPerception,
    /// With `runtime.features = "projected"`: the object points projected,
    /// not detected.
    projection: Option<ObjectProjection>,
    law: Box<EyeInHandServoLaw>,
    believed: EyeInHandBelief,
    /// The reference image, object order.
    reference_px: Vec<Vector2<f64>>,
    /// The object's points' names in the features: `marker<i>`, or
    /// `tag<id>.corner<k>`.
    point_names: Vec<String>,
    /// The marker listed first in the law's features (the scenario's
    /// `eye_in_hand.reference_point`).
    first_marker: usize,
    effector_link: LinkId,
    /// The name of the task's camera.
    camera: String,
    /// The believed lens: measured pixels are undistorted with it.
    lens: Distortion,
    /// `faults.feature_noise_px` on the measured centroids.
    noise: FeatureNoise,
    convergence: Arc<EyeInHandConvergence>,
    timer: LawTimer,
    /// What the belief is built from besides the scenario: the arm's links
    /// at the start and the TRUE camera at the goal.
    belief_basis: (Vec<Pose>, PinholeCamera),
}

/// The eye-in-hand task's TRUE error: the wrist camera's pose to the pose it had
/// in the reference image.
#[derive(Clone, Debug)]
pub struct EyeInHandConvergence {
    /// Where the camera is on the arm.
    pub mount: CameraMount,
    /// `world_from_camera` at the goal.
    pub world_from_goal: Pose,
    /// The tolerance.
    pub tolerance: Tolerance,
}

impl Convergence for EyeInHandConvergence {
    fn true_error(&self, world_from_link: &[Pose]) -> TrueError {
        let goal_from_camera =
            self.world_from_goal.inverse() * self.mount.world_from_camera(world_from_link);
        TrueError {
            position_m: goal_from_camera.translation.vector.norm(),
            rotation_rad: goal_from_camera.rotation.angle(),
        }
    }

    fn within_tolerance(&self, error: &TrueError) -> bool {
        self.tolerance.holds(error)
    }
}

impl EyeInHandTask {
    /// The scenario's eye-in-hand task with `law`, the arm at `world_from_link`:
    /// the reference image is rendered with the arm at the goal (teaching
    /// by showing), the believed camera carries the scenario's intrinsic
    /// and hand-eye errors, and the believed reference depths its depth
    /// error.
    pub fn new(
        scenario: &Scenario,
        cell: &Cell,
        camera: &mut CameraStage,
        world_from_link: &[Pose],
        law: Box<EyeInHandServoLaw>,
    ) -> Result<Self, RuntimeError> {
        let goal_joints = cell.goal_joints.as_ref().ok_or(RuntimeError::Setup {
            key: "task.kind",
            problem: "the eye-in-hand task needs a goal configuration".to_owned(),
        })?;
        let goal_poses = cell
            .robot
            .forward_kinematics(goal_joints, &cell.world_from_base)?
            .world_from_link;
        let wrist = cell.eye_in_hand.ok_or(RuntimeError::Setup {
            key: "task.kind",
            problem: "the scenario's task is not the eye-in-hand task".to_owned(),
        })?;
        let wrist_camera = &cell.cameras[wrist.camera];
        let true_camera = |world_from_link: &[Pose]| wrist_camera.truth.pinhole(world_from_link);
        // Through the true lens: where the markers are in the images.
        let expected = |camera: &PinholeCamera| -> Vec<[f64; 2]> {
            cell.object_points
                .iter()
                .map(|p| {
                    let pixel = wrist_camera
                        .truth
                        .pixel_of_camera_point(&camera.point_in_camera(p));
                    [pixel.x, pixel.y]
                })
                .collect()
        };
        // Teaching by showing: the reference image is rendered with the arm
        // at the goal; the correspondence comes from the object model
        // projected through the TRUE camera (a user labelling the markers
        // once).
        // What perception is told of the lens: the believed camera's.
        let believed_camera = &wrist_camera.believed;
        let believed_lens = (believed_camera.intrinsics, believed_camera.distortion);
        let goal_camera = true_camera(&goal_poses);
        let projection = (scenario.runtime.features == FeatureSource::Projected)
            .then(|| ObjectProjection::new(cell, wrist.camera));
        let reference_px: Vec<Vector2<f64>> = match &projection {
            Some(projection) => projection
                .pixels(&goal_poses)
                .into_iter()
                .collect::<Option<_>>()
                .ok_or_else(|| RuntimeError::Setup {
                    key: "object",
                    problem: format!(
                        "part of the object is out of the {} camera's view at the goal",
                        wrist_camera.name
                    ),
                })?,
            None => camera.render_camera_at(cell, wrist.camera, &goal_poses, |frame| {
                match_markers(
                    frame,
                    &scenario.object,
                    &believed_lens,
                    &expected(&goal_camera),
                )
            })??,
        };
        let start_camera = true_camera(world_from_link);
        let wrist_frame = camera.position(camera.views().of(wrist.camera));
        let perception = EyeInHandPerception::new(
            &scenario.object,
            &believed_lens,
            &expected(&start_camera),
            wrist_frame,
        )?;

        let believed = eye_in_hand_belief(scenario, cell, world_from_link, &goal_camera)?;
        Ok(Self {
            perception,
            projection,
            law,
            believed,
            reference_px,
            point_names: point_names(&scenario.object),
            first_marker: scenario.eye_in_hand.reference_point,
            effector_link: cell.effector_link,
            camera: wrist_camera.name.clone(),
            lens: wrist_camera.believed.distortion,
            noise: FeatureNoise::of(scenario),
            convergence: Arc::new(EyeInHandConvergence {
                mount: wrist_camera.truth.mount,
                world_from_goal: *goal_camera.world_from_camera(),
                tolerance: Tolerance::of(scenario),
            }),
            timer: LawTimer::new(scenario),
            belief_basis: (world_from_link.to_vec(), goal_camera),
        })
    }

    /// What the law believes.
    pub fn believed(&self) -> &EyeInHandBelief {
        &self.believed
    }

    /// The reference image, object order.
    pub fn reference_px(&self) -> &[Vector2<f64>] {
        &self.reference_px
    }
}

impl Task for EyeInHandTask {
    fn cameras(&self) -> Vec<String> {
        vec![self.camera.clone()]
    }

    fn law_name(&self) -> String {
        self.law.name().into_owned()
    }

    fn cycle(&mut self, capture: &Capture, now: &ArmState) -> Result<TaskCycle, RuntimeError> {
        let start = Instant::now();
        let pixels = match &self.projection {
            Some(projection) => Some(projection.pixels(&capture.state.world_from_link)),
            None => self.perception.perceive(capture)?,
        };
        let detection_time = start.elapsed();
        let Some(mut pixels) = pixels else {
            return Ok(TaskCycle::whole_frames_needed(detection_time));
        };
        for pixel in pixels.iter_mut().flatten() {
            *pixel = self.noise.perturb(*pixel);
        }
        let start = Instant::now();
        let mut cycle = TaskCycle::perceived(detection_time);
        cycle.features = pixels
            .iter()
            .zip(&self.reference_px)
            .zip(&self.point_names)
            .map(|((measured, desired), name)| ImageFeature {
                camera: self.camera.clone(),
                name: name.clone(),
                measured_px: *measured,
                desired_px: Some(*desired),
            })
            .collect();
        let measured = pixels.iter().flatten().count();
        if measured < MIN_OBJECT_MARKERS {
            cycle.status = CycleStatus::NoMeasurement(format!(
                "{measured} of {} object points measured (at least {MIN_OBJECT_MARKERS} needed)",
                pixels.len()
            ));
            cycle.law_time = start.elapsed();
            return Ok(cycle);
        }
        let features = eye_in_hand_features(
            self.first_marker,
            &self.lens,
            &self.believed,
            &pixels,
            &self.reference_px,
        );
        let clock = self.timer.clock(now.t_s);
        match self.law.command(&features, &self.believed, clock) {
            Ok(command) => {
                cycle.image_error_px = rms_distance(&features.current_px, &features.reference_px);
                cycle.status = CycleStatus::Servoing(command.note.to_string());
                let tool_point = ServoPoint {
                    link: self.effector_link,
                    point_in_link: nalgebra::Point3::origin(),
                };
                cycle.twist_in_world = Some(twist_in_world(
                    &command.twist,
                    tool_point,
                    self.effector_link,
                    &now.world_from_link,
                ));
                cycle.law_command = Some(command);
            }
            Err(halt @ LawHalt::MissingFeature(_)) => cycle.status = CycleStatus::from_halt(halt),
            Err(halt) => {
                cycle.image_error_px = rms_distance(&features.current_px, &features.reference_px);
                cycle.status = CycleStatus::from_halt(halt);
            }
        }
        cycle.law_time = start.elapsed();
        Ok(cycle)
    }

    fn convergence(&self) -> Arc<dyn Convergence> {
        self.convergence.clone()
    }

    fn next_windows(&self) -> Vec<Option<PixelWindow>> {
        vec![self.perception.window()]
    }

    /// The believed intrinsics, hand-eye and reference depths of
    /// `scenario`'s `eye_in_hand` errors, as [`EyeInHandTask::new`] builds
    /// them; the reference image and the tracking are kept.
    fn set_calibration_errors(
        &mut self,
        scenario: &Scenario,
        cell: &Cell,
    ) -> Result<(), RuntimeError> {
        let (world_from_link, goal_camera) = &self.belief_basis;
        self.believed = eye_in_hand_belief(scenario, cell, world_from_link, goal_camera)?;
        Ok(())
    }

    fn save(&self) -> Option<SavedState> {
        Some(SavedState::new(SavedEyeInHandTask {
            tracking: self.perception.tracking(),
            law: self.law.save()?,
            believed: self.believed.clone(),
            noise: self.noise.clone(),
            timer: self.timer,
        }))
    }

    fn restore(&mut self, saved: &SavedState) -> bool {
        let Some(saved) = saved.get::<SavedEyeInHandTask>() else {
            return false;
        };
        if !self.law.restore(&saved.law) {
            return false;
        }
        self.perception.set_tracking(saved.tracking.clone());
        self.believed = saved.believed.clone();
        self.noise = saved.noise.clone();
        self.timer = saved.timer;
        true
    }
}

/// What [`EyeInHandTask::save`] copies: what changes as the task runs.
struct SavedEyeInHandTask {
    tracking: ObjectTracking,
    law: SavedState,
    believed: EyeInHandBelief,
    noise: FeatureNoise,
    timer: LawTimer,
}

/// What the eye-in-hand task's law believes with the arm at `world_from_link`
/// and the TRUE camera at the goal `goal_camera`: the cell's belief (the
/// truth unless the scenario says otherwise) with the scenario's intrinsic
/// and hand-eye errors on top, and the reference depths with its depth
/// error.
pub(crate) fn eye_in_hand_belief(
    scenario: &Scenario,
    cell: &Cell,
    world_from_link: &[Pose],
    goal_camera: &PinholeCamera,
) -> Result<EyeInHandBelief, RuntimeError> {
    let m = &scenario.eye_in_hand;
    let wrist = cell.eye_in_hand.ok_or(RuntimeError::Setup {
        key: "task.kind",
        problem: "the scenario's task is not the eye-in-hand task".to_owned(),
    })?;
    let believed_setup = cell.cameras[wrist.camera].believed.model();
    let effector_from_camera = world_from_link[cell.effector_link.0].inverse()
        * believed_setup.mount.world_from_camera(world_from_link);
    let mounted = PinholeCamera::new(believed_setup.intrinsics, effector_from_camera);
    let axis = Unit::try_new(Vector3::from(m.hand_eye_rotation_axis), 1e-12).ok_or(
        RuntimeError::Setup {
            key: "eye_in_hand.hand_eye_rotation_axis",
            problem: "must not be zero".to_owned(),
        },
    )?;
    let miscalibration = HandEyeMiscalibration {
        fx: m.fx_error,
        fy: m.fy_error,
        du_px: m.principal_point_shift_px[0],
        dv_px: m.principal_point_shift_px[1],
        rotation: Rotation3::from_axis_angle(&axis, m.hand_eye_rotation_deg.to_radians()),
        translation_m: Vector3::from(m.hand_eye_translation_m),
    };
    let camera: Believed<PinholeCamera> = miscalibration.believe_mounted(&mounted)?;
    let reference_depths_m = cell
        .object_points
        .iter()
        .map(|point| goal_camera.point_in_camera(point).z * (1.0 + m.depth_error))
        .collect();
    Ok(EyeInHandBelief {
        camera,
        reference_depths_m,
    })
}

/// The measured markers as the law's features: marker `first` first (when
/// measured), then the others in object order, each image undistorted
/// with the BELIEVED lens and intrinsics (both images came through the
/// lens).
pub(crate) fn eye_in_hand_features(
    first: usize,
    lens: &Distortion,
    believed: &EyeInHandBelief,
    pixels: &[Option<Vector2<f64>>],
    reference_px: &[Vector2<f64>],
) -> EyeInHandFeatures {
    let order = std::iter::once(first)
        .chain((0..pixels.len()).filter(|&i| i != first))
        .filter(|&i| pixels.get(i).is_some_and(Option::is_some));
    let intrinsics = believed.camera.intrinsics();
    let undistort = |pixel: &Vector2<f64>| lens.undistort_pixel(intrinsics, pixel);
    let mut features = EyeInHandFeatures::default();
    for id in order {
        features.ids.push(id);
        features
            .current_px
            .push(undistort(&pixels[id].expect("filtered")));
        features.reference_px.push(undistort(&reference_px[id]));
    }
    features
}

/// The names of `object`'s points, object order.
fn point_names(object: &ObjectConfig) -> Vec<String> {
    match &object.tags {
        Some(tags) => (tags.first_id..)
            .take(object.markers)
            .flat_map(|id| (0..4).map(move |corner| format!("tag{id}.corner{corner}")))
            .collect(),
        None => (0..object.markers).map(|i| format!("marker{i}")).collect(),
    }
}

/// RMS distance between corresponding pixels.
fn rms_distance(current: &[Vector2<f64>], reference: &[Vector2<f64>]) -> f64 {
    let sum: f64 = current
        .iter()
        .zip(reference)
        .map(|(a, b)| (a - b).norm_squared())
        .sum();
    (sum / current.len().max(1) as f64).sqrt()
}
