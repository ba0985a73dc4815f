//! Kim's eye-to-hand task: two fixed cameras of the scenario
//! (`stereo.cameras`) see the tool marker and the target marker; a stereo law
//! moves the tool marker onto the target. Converged = the TRUE marker centre within tolerance of the
//! target's.

use std::sync::Arc;
use std::time::Instant;

use nalgebra::{Point3, Vector2};

use crate::camera::stereo::StereoImage;
use crate::camera::{Distortion, Intrinsics};

use super::{
    Convergence, CycleStatus, ImageFeature, LawTimer, Task, TaskCycle, Tolerance, TrueError,
    twist_in_world,
};
use crate::camera::calibration::{Believed, believed_rig};
use crate::geometry::Pose;
use crate::image::PixelWindow;
use crate::robot::LinkId;
use crate::robot::resolve::ServoPoint;
use crate::runtime::perception::{
    StereoMarkerLook, StereoPerception, StereoProjection, StereoTracking, believed_lenses,
    find_marker,
};
use crate::runtime::{ArmState, CameraStage, Capture, FeatureNoise, RuntimeError};
use crate::scenario::{Cell, FeatureSource, Scenario};
use crate::servo::{SavedState, StereoBelief, StereoFeatures, StereoServoLaw};

/// The stereo task with any stereo law.
pub struct StereoTask {
    perception: StereoPerception,
    /// With `runtime.features = "projected"`: the markers projected, not
    /// detected.
    projection: Option<StereoProjection>,
    law: Box<StereoServoLaw>,
    believed: StereoBelief,
    /// The tool marker's centre: the tool point the law's
    /// [`crate::servo::TwistFrame::WorldAtToolPoint`] twists move.
    tool_point: ServoPoint,
    /// The names of the task's two cameras.
    cameras: [String; 2],
    /// The believed lens of each: measured pixels are undistorted with it.
    lenses: [Distortion; 2],
    effector_link: LinkId,
    /// `faults.feature_noise_px` on the measured centroids.
    noise: FeatureNoise,
    convergence: Arc<StereoConvergence>,
    timer: LawTimer,
}

/// The stereo task's TRUE error: the tool marker's centre to the target
/// marker's.
#[derive(Clone, Debug)]
pub struct StereoConvergence {
    /// The tool marker's centre on its link.
    pub tool_point: ServoPoint,
    /// The target marker's centre, world frame.
    pub target_in_world: Point3<f64>,
    /// The tolerance.
    pub tolerance: Tolerance,
}

impl Convergence for StereoConvergence {
    fn true_error(&self, world_from_link: &[Pose]) -> TrueError {
        let tool = &self.tool_point;
        let marker = world_from_link[tool.link.0] * tool.point_in_link;
        TrueError {
            position_m: (marker - self.target_in_world).norm(),
            rotation_rad: 0.0,
        }
    }

    fn within_tolerance(&self, error: &TrueError) -> bool {
        self.tolerance.holds(error)
    }
}

impl StereoTask {
    /// The scenario's stereo task with `law` on the pair `stereo.cameras`:
    /// the believed pair is the cell's belief with `stereo.error_type` rotated
    /// by `stereo.error_angle_deg`.
    pub fn new(
        scenario: &Scenario,
        cell: &Cell,
        camera: &mut CameraStage,
        law: Box<StereoServoLaw>,
    ) -> Result<Self, RuntimeError> {
        let stereo = cell.stereo()?;
        let (believed, lenses) = stereo_belief(scenario, cell)?;
        let frames = {
            let views = camera.views();
            stereo.cameras.map(|i| camera.position(views.of(i)))
        };
        let believed_lenses = believed_lenses(cell, stereo.cameras);
        let mut projection = match scenario.runtime.features {
            FeatureSource::Detected => None,
            FeatureSource::Projected => Some(StereoProjection::new(cell)?),
        };
        let taught = match (stereo.target_taught, &mut projection) {
            (false, _) => None,
            (true, Some(projection)) => {
                let goal = goal_links(cell)?;
                Some(
                    projection
                        .teach(&goal)
                        .ok_or_else(|| not_seen_at_goal(cell, "the pair"))?,
                )
            }
            (true, None) => Some(teach(cell, camera, &believed_lenses)?),
        };
        let perception = StereoPerception::new(
            stereo
                .markers
                .map(|i| StereoMarkerLook::of(&cell.markers[i])),
            frames,
            believed_lenses,
            taught,
        )?;
        Ok(Self {
            perception,
            projection,
            law,
            believed,
            tool_point: stereo.tool_point,
            cameras: stereo.cameras.map(|i| cell.cameras[i].name.clone()),
            lenses,
            noise: FeatureNoise::of(scenario),
            effector_link: cell.effector_link,
            convergence: Arc::new(StereoConvergence {
                tool_point: stereo.tool_point,
                target_in_world: stereo.target,
                tolerance: Tolerance::of(scenario),
            }),
            timer: LawTimer::new(scenario),
        })
    }

    /// What the law believes.
    pub fn believed(&self) -> &StereoBelief {
        &self.believed
    }

    /// `image` with the feature noise on each camera's centroid.
    fn noisy(&mut self, image: &StereoImage) -> StereoImage {
        let mut noisy = *image;
        for camera in 0..2 {
            let pixel = self
                .noise
                .perturb(Vector2::new(image[2 * camera], image[2 * camera + 1]));
            noisy[2 * camera] = pixel.x;
            noisy[2 * camera + 1] = pixel.y;
        }
        noisy
    }
}

/// The arm's links at the stereo task's goal ([`Cell::goal_joints`]).
fn goal_links(cell: &Cell) -> Result<Vec<Pose>, RuntimeError> {
    let goal_joints = cell.goal_joints.as_ref().ok_or(RuntimeError::Setup {
        key: "stereo.target",
        problem: "a taught target needs the goal configuration".to_owned(),
    })?;
    Ok(cell
        .robot
        .forward_kinematics(goal_joints, &cell.world_from_base)?
        .world_from_link)
}

/// Teaching by showing: θ_d is the tool marker detected in the pair's
/// frames rendered with the arm at the goal (the tool point at the target
/// marker's centre, turned as at the start: [`Cell::goal_joints`]), each
/// camera's seen through its believed lens (`lenses`) as the run's are.
fn teach(
    cell: &Cell,
    camera: &mut CameraStage,
    lenses: &[(Intrinsics, Distortion); 2],
) -> Result<StereoImage, RuntimeError> {
    let stereo = cell.stereo()?;
    let goal = goal_links(cell)?;
    let tool = &cell.markers[stereo.markers[0]];
    let look = StereoMarkerLook::of(tool);
    let seen = camera.render_cameras_at(cell, stereo.cameras, &goal, |frames| {
        [0, 1].map(|i| find_marker(frames[i], &look, lenses[i]))
    })?;
    let mut pixels = [Vector2::zeros(); 2];
    for (i, (pixel, seen)) in pixels.iter_mut().zip(seen).enumerate() {
        let name = &cell.cameras[stereo.cameras[i]].name;
        *pixel = seen?.ok_or_else(|| not_seen_at_goal(cell, &format!("camera \"{name}\"")))?;
    }
    Ok(StereoImage::new(
        pixels[0].x,
        pixels[0].y,
        pixels[1].x,
        pixels[1].y,
    ))
}

/// The error of a taught target whose tool marker `camera` (a name, or
/// the pair) does not see at the goal.
fn not_seen_at_goal(cell: &Cell, camera: &str) -> RuntimeError {
    let markers = cell.stereo.as_ref().map_or([0, 0], |stereo| stereo.markers);
    let (tool, target) = (&cell.markers[markers[0]], &cell.markers[markers[1]]);
    RuntimeError::Setup {
        key: "stereo.target",
        problem: format!(
            "\"taught\": {camera} does not see the tool marker \"{}\" cleanly with it at the target marker \"{}\" ({:?}), turned as at the start (out of view, hidden, facing away or touching the border: move the target marker, or turn the tool marker towards the pair)",
            tool.name,
            target.name,
            target.centre_in_parent.coords.as_slice()
        ),
    }
}

/// What the stereo task's law believes, and the BELIEVED lens of each of
/// its cameras: the cell's belief with `stereo.error_type` rotated by
/// `stereo.error_angle_deg`; gains are normalised on the pair as designed.
pub(crate) fn stereo_belief(
    scenario: &Scenario,
    cell: &Cell,
) -> Result<(StereoBelief, [Distortion; 2]), RuntimeError> {
    let stereo = cell.stereo()?;
    let stereo_task = &scenario.stereo;
    let rig = believed_rig(
        stereo.believed.model(),
        &stereo_task
            .error_type
            .miscalibrations(stereo_task.error_angle_deg.to_radians()),
    )?;
    let believed = StereoBelief {
        rig,
        nominal: Believed::assume_exact(stereo.rig),
    };
    Ok((
        believed,
        believed_lenses(cell, stereo.cameras).map(|(_, distortion)| distortion),
    ))
}

/// A measured stereo image undistorted with the BELIEVED lenses and
/// intrinsics (unchanged for pinhole beliefs).
pub(crate) fn undistorted(
    image: &StereoImage,
    believed: &StereoBelief,
    lenses: &[Distortion; 2],
) -> StereoImage {
    let mut pinhole = *image;
    for camera in 0..2 {
        let pixel = Vector2::new(image[2 * camera], image[2 * camera + 1]);
        let intrinsics = believed.rig.cameras[camera].intrinsics();
        let undistorted = lenses[camera].undistort_pixel(intrinsics, &pixel);
        pinhole[2 * camera] = undistorted.x;
        pinhole[2 * camera + 1] = undistorted.y;
    }
    pinhole
}

impl Task for StereoTask {
    fn cameras(&self) -> Vec<String> {
        self.cameras.to_vec()
    }

    fn law_name(&self) -> String {
        self.law.name().into_owned()
    }

    fn cycle(&mut self, capture: &Capture, now: &ArmState) -> Result<TaskCycle, RuntimeError> {
        let start = Instant::now();
        let seen = match &self.projection {
            Some(projection) => Some(projection.seen(&capture.state.world_from_link)),
            None => self.perception.perceive(capture)?,
        };
        let detection_time = start.elapsed();
        let Some(seen) = seen else {
            return Ok(TaskCycle::whole_frames_needed(detection_time));
        };
        let start = Instant::now();
        let mut cycle = TaskCycle::perceived(detection_time);
        let Some(target) = seen.target.map(|target| self.noisy(&target)) else {
            cycle.status = CycleStatus::WaitingForTarget(seen.target_missing(&self.cameras));
            cycle.law_time = start.elapsed();
            return Ok(cycle);
        };
        let gripper = seen.gripper.map(|image| self.noisy(&image));
        cycle.features = image_features(&self.cameras, gripper.as_ref(), &target);
        let Some(image) = gripper else {
            cycle.status =
                CycleStatus::NoMeasurement(seen.missing(&self.cameras).unwrap_or_default());
            cycle.law_time = start.elapsed();
            return Ok(cycle);
        };
        cycle.image_error_px = (target - image).norm();
        let features = StereoFeatures {
            image: undistorted(&image, &self.believed, &self.lenses),
            target: undistorted(&target, &self.believed, &self.lenses),
        };
        let clock = self.timer.clock(now.t_s);
        match self.law.command(&features, &self.believed, clock) {
            Ok(command) => {
                cycle.status = CycleStatus::Servoing(command.note.to_string());
                cycle.twist_in_world = Some(twist_in_world(
                    &command.twist,
                    self.tool_point,
                    self.effector_link,
                    &now.world_from_link,
                ));
                cycle.law_command = Some(command);
            }
            Err(halt) => cycle.status = CycleStatus::from_halt(halt),
        }
        cycle.law_time = start.elapsed();
        Ok(cycle)
    }

    fn convergence(&self) -> Arc<dyn Convergence> {
        self.convergence.clone()
    }

    fn next_windows(&self) -> Vec<Option<PixelWindow>> {
        self.perception.windows().to_vec()
    }

    /// The believed pair of `scenario`'s `stereo.error_type` and
    /// `stereo.error_angle_deg`, as [`StereoTask::new`] builds it; the
    /// latched target and the tracks are kept.
    fn set_calibration_errors(
        &mut self,
        scenario: &Scenario,
        cell: &Cell,
    ) -> Result<(), RuntimeError> {
        (self.believed, self.lenses) = stereo_belief(scenario, cell)?;
        Ok(())
    }

    fn save(&self) -> Option<SavedState> {
        Some(SavedState::new(SavedStereoTask {
            tracking: self.perception.tracking(),
            law: self.law.save()?,
            believed: self.believed,
            lenses: self.lenses,
            noise: self.noise.clone(),
            timer: self.timer,
        }))
    }

    fn restore(&mut self, saved: &SavedState) -> bool {
        let Some(saved) = saved.get::<SavedStereoTask>() else {
            return false;
        };
        if !self.law.restore(&saved.law) {
            return false;
        }
        self.perception.set_tracking(saved.tracking.clone());
        self.believed = saved.believed;
        self.lenses = saved.lenses;
        self.noise = saved.noise.clone();
        self.timer = saved.timer;
        true
    }
}

/// What [`StereoTask::save`] copies: what changes as the task runs.
struct SavedStereoTask {
    tracking: StereoTracking,
    law: SavedState,
    believed: StereoBelief,
    lenses: [Distortion; 2],
    noise: FeatureNoise,
    timer: LawTimer,
}

/// The tool marker in each of the task's cameras: θ where measured (in
/// both cameras, as the law takes it), θ_d from the target.
fn image_features(
    cameras: &[String; 2],
    image: Option<&StereoImage>,
    target: &StereoImage,
) -> Vec<ImageFeature> {
    let pixel =
        |theta: &StereoImage, camera: usize| Vector2::new(theta[2 * camera], theta[2 * camera + 1]);
    cameras
        .iter()
        .enumerate()
        .map(|(camera, name)| ImageFeature {
            camera: (*name).to_owned(),
            name: "gripper".to_owned(),
            measured_px: image.map(|theta| pixel(theta, camera)),
            desired_px: Some(pixel(target, camera)),
        })
        .collect()
}
