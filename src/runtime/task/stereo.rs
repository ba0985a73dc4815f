//! Kim's eye-to-hand task: the two fixed stereo cameras see the gripper
//! marker and the target marker; a stereo law moves the marker onto the
//! target. Converged = the TRUE marker centre within tolerance of the
//! target's.

use std::sync::Arc;
use std::time::Instant;

use nalgebra::{Point3, Vector2};

use super::{
    Convergence, CycleStatus, ImageFeature, LawTimer, Task, TaskCycle, Tolerance, TrueError,
    twist_in_world,
};
use crate::camera::calibration::Believed;
use crate::camera::stereo::StereoImage;
use crate::geometry::Pose;
use crate::robot::LinkId;
use crate::robot::resolve::ServoPoint;
use crate::runtime::perception::StereoPerception;
use crate::runtime::{ArmState, CameraStage, Capture, RuntimeError};
use crate::scenario::{Cell, STEREO_LEFT, STEREO_RIGHT, Scenario};
use crate::servo::{StereoBelief, StereoFeatures, StereoServoLaw};

/// The stereo task with any stereo law.
pub struct StereoTask {
    perception: StereoPerception,
    law: Box<StereoServoLaw>,
    believed: StereoBelief,
    /// The gripper marker's centre: the tool point the law's
    /// [`crate::servo::TwistFrame::WorldAtToolPoint`] twists move.
    tool_point: ServoPoint,
    effector_link: LinkId,
    convergence: Arc<StereoConvergence>,
    timer: LawTimer,
}

/// The stereo task's TRUE error: the gripper marker's centre to the target
/// marker's.
#[derive(Clone, Debug)]
pub struct StereoConvergence {
    /// The gripper marker's link.
    pub marker_link: LinkId,
    /// The target marker's centre, world frame.
    pub target_in_world: Point3<f64>,
    /// The tolerance.
    pub tolerance: Tolerance,
}

impl Convergence for StereoConvergence {
    fn true_error(&self, world_from_link: &[Pose]) -> TrueError {
        let marker = world_from_link[self.marker_link.0].translation.vector;
        TrueError {
            position_m: (marker - self.target_in_world.coords).norm(),
            rotation_rad: 0.0,
        }
    }

    fn within_tolerance(&self, error: &TrueError) -> bool {
        self.tolerance.holds(error)
    }
}

impl StereoTask {
    /// The scenario's stereo task with `law`: the believed pair is the
    /// cell's with `kim.error_type` rotated by `kim.error_angle_deg`.
    pub fn new(
        scenario: &Scenario,
        cell: &Cell,
        camera: &CameraStage,
        law: Box<StereoServoLaw>,
    ) -> Result<Self, RuntimeError> {
        let kim = &scenario.kim;
        let rig = crate::camera::calibration::believed_rig(
            &cell.stereo,
            &kim.error_type
                .miscalibrations(kim.error_angle_deg.to_radians()),
        )?;
        let views = camera.views();
        let perception = StereoPerception::new(
            &scenario.arm.marker_color,
            &scenario.stereo.target_color,
            [
                camera.position(views.stereo[0]),
                camera.position(views.stereo[1]),
            ],
        )?;
        Ok(Self {
            perception,
            law,
            believed: StereoBelief {
                rig,
                nominal: Believed::assume_exact(cell.stereo),
            },
            tool_point: ServoPoint {
                link: cell.marker_link,
                point_in_link: Point3::origin(),
            },
            effector_link: cell.effector_link,
            convergence: Arc::new(StereoConvergence {
                marker_link: cell.marker_link,
                target_in_world: cell.stereo_target,
                tolerance: Tolerance::of(scenario),
            }),
            timer: LawTimer::new(scenario),
        })
    }

    /// What the law believes.
    pub fn believed(&self) -> &StereoBelief {
        &self.believed
    }
}

impl Task for StereoTask {
    fn cameras(&self) -> Vec<String> {
        vec![STEREO_LEFT.to_owned(), STEREO_RIGHT.to_owned()]
    }

    fn law_name(&self) -> String {
        self.law.name().into_owned()
    }

    fn cycle(&mut self, capture: &Capture, now: &ArmState) -> Result<TaskCycle, RuntimeError> {
        let start = Instant::now();
        let seen = self.perception.perceive(capture)?;
        let detection_time = start.elapsed();
        let start = Instant::now();
        let mut cycle = TaskCycle::perceived(detection_time);
        let Some(target) = seen.target else {
            cycle.law_time = start.elapsed();
            return Ok(cycle);
        };
        cycle.features = image_features(seen.gripper.as_ref(), &target);
        let Some(image) = seen.gripper else {
            cycle.status = CycleStatus::NoMeasurement(seen.missing().unwrap_or_default());
            cycle.law_time = start.elapsed();
            return Ok(cycle);
        };
        cycle.image_error_px = (target - image).norm();
        let features = StereoFeatures { image, target };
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
}

/// The gripper marker in each stereo camera: θ where measured (in both
/// cameras, as the law takes it), θ_d from the target.
fn image_features(image: Option<&StereoImage>, target: &StereoImage) -> Vec<ImageFeature> {
    let pixel =
        |theta: &StereoImage, camera: usize| Vector2::new(theta[2 * camera], theta[2 * camera + 1]);
    [STEREO_LEFT, STEREO_RIGHT]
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
