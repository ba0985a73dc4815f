//! The control stage: the servo law turns features into a Cartesian twist
//! with the BELIEVED cameras only, and the resolution turns the twist into
//! joint velocities at the MEASURED joint positions, with its statuses.

use std::time::{Duration, Instant};

use nalgebra::{DVector, Point3, Vector2, Vector6};

use super::perception::Features;
use crate::camera::PinholeCamera;
use crate::camera::calibration::Believed;
use crate::camera::stereo::{StereoImage, StereoRig};
use crate::geometry::Pose;
use crate::robot::resolve::{JointVelocityCommand, ResolveParams, ServoPoint, resolve_twist};
use crate::robot::{RobotError, RobotModel};
use crate::servo::kim::{KimController, KimLaw, normalised_gain};
use crate::servo::malis::{MalisController, PathPlan, measure};

/// Why a cycle issued no fresh command, or that it did.
#[derive(Clone, Debug, PartialEq)]
pub enum CycleStatus {
    /// A command was computed from this cycle's measurement (the detail
    /// says what the law did that the twist alone does not show, e.g. that
    /// Malis's switching rule froze the rotation).
    Servoing(String),
    /// The stereo target has not been measured in both cameras yet.
    WaitingForTarget,
    /// The features are missing (the detail says which, and why).
    NoMeasurement(String),
    /// The law could not produce a command (the detail says why).
    LawHalted(String),
}

impl CycleStatus {
    /// The name in `log.csv`.
    pub fn name(&self) -> &'static str {
        match self {
            CycleStatus::Servoing(_) => "servoing",
            CycleStatus::WaitingForTarget => "waiting_for_target",
            CycleStatus::NoMeasurement(_) => "no_measurement",
            CycleStatus::LawHalted(_) => "law_halted",
        }
    }

    /// The detail, empty when there is none.
    pub fn detail(&self) -> &str {
        match self {
            CycleStatus::Servoing(detail)
            | CycleStatus::NoMeasurement(detail)
            | CycleStatus::LawHalted(detail) => detail,
            CycleStatus::WaitingForTarget => "",
        }
    }
}

/// What one control cycle produced.
#[derive(Clone, Debug)]
pub struct ControlOutput {
    /// What happened.
    pub status: CycleStatus,
    /// The commanded twist of the servo point, world frame, (v, ω).
    pub twist_in_world: Option<Vector6<f64>>,
    /// The joint velocities and what resolution did to them.
    pub command: Option<JointVelocityCommand>,
    /// The image error: ‖θ_d − θ‖ for the stereo task, the RMS distance to
    /// the reference image for the wrist task, px (NaN when unmeasured).
    pub image_error_px: f64,
    /// Time in the law.
    pub law_time: Duration,
    /// Time in the resolution.
    pub resolve_time: Duration,
}

/// The law of a task and its state.
// One per loop: the size difference between the tasks does not matter.
#[allow(clippy::large_enum_variant)]
pub enum Law {
    /// Kim's stereo laws; the controller is built from the first
    /// measurement of the target (its stereo image is θ_d).
    Kim {
        /// Which law.
        law: KimLaw,
        /// The BELIEVED pair.
        rig: Believed<StereoRig>,
        /// The pair as designed (no injected error): the gain is normalised
        /// on it, so that it is a design constant that does not change
        /// with the calibration error (as in `sweep stereo`).
        nominal: Believed<StereoRig>,
        /// Multiplies the normalised gain.
        gain_scale: f64,
        /// Built once the target is measured.
        controller: Option<KimController>,
    },
    /// Malis's 2 1/2 D laws.
    Malis {
        /// The controller (reference image, believed camera, gains).
        controller: MalisController,
        /// The BELIEVED camera (intrinsics and `effector_from_camera`).
        believed: Believed<PinholeCamera>,
        /// The reference image, object order.
        reference_px: Vec<Vector2<f64>>,
        /// The object marker that defines e_ν (object order).
        reference_point: usize,
        /// The planned path, set on the first measurement.
        plan: Option<PathPlan>,
        /// Time of the first measurement (the plan's t = 0), s.
        started_s: Option<f64>,
    },
}

/// The control stage.
pub struct Control {
    model: RobotModel,
    world_from_base: Pose,
    point: ServoPoint,
    params: ResolveParams,
    law: Law,
}

impl Control {
    /// The stage commanding the twist of `point` with `law`.
    pub fn new(model: RobotModel, world_from_base: Pose, point: ServoPoint, law: Law) -> Self {
        Self {
            model,
            world_from_base,
            point,
            params: ResolveParams::default(),
            law,
        }
    }

    /// One cycle: features and measured joints at the capture instant `t_s`
    /// → twist → joint velocities.
    pub fn control(
        &mut self,
        features: &Features,
        q: &DVector<f64>,
        world_from_link: &[Pose],
        t_s: f64,
    ) -> Result<ControlOutput, RobotError> {
        let start = Instant::now();
        let (status, twist, image_error_px) = self.law_twist(features, world_from_link, t_s);
        let law_time = start.elapsed();
        let start = Instant::now();
        let command = match &twist {
            Some(twist) => Some(resolve_twist(
                &self.model,
                &self.world_from_base,
                &self.point,
                q.as_slice(),
                twist,
                &self.params,
            )?),
            None => None,
        };
        Ok(ControlOutput {
            status,
            twist_in_world: twist,
            command,
            image_error_px,
            law_time,
            resolve_time: start.elapsed(),
        })
    }

    fn law_twist(
        &mut self,
        features: &Features,
        world_from_link: &[Pose],
        t_s: f64,
    ) -> (CycleStatus, Option<Vector6<f64>>, f64) {
        match (&mut self.law, features) {
            (
                Law::Kim {
                    law,
                    rig,
                    nominal,
                    gain_scale,
                    controller,
                },
                Features::Stereo {
                    gripper, target, ..
                },
            ) => {
                if controller.is_none() {
                    let Some(target) = target else {
                        return (CycleStatus::WaitingForTarget, None, f64::NAN);
                    };
                    match build_kim(*law, rig, nominal, *target, *gain_scale) {
                        Ok(built) => *controller = Some(built),
                        Err(reason) => return (CycleStatus::LawHalted(reason), None, f64::NAN),
                    }
                }
                let controller = controller.as_ref().expect("built above");
                let Some(gripper) = gripper else {
                    let detail = features.missing().unwrap_or_default();
                    return (CycleStatus::NoMeasurement(detail), None, f64::NAN);
                };
                let error = (controller.target_image() - gripper).norm();
                match controller.command(gripper) {
                    Ok(velocity) => {
                        let mut twist = Vector6::zeros();
                        twist.fixed_rows_mut::<3>(0).copy_from(&velocity);
                        (CycleStatus::Servoing(String::new()), Some(twist), error)
                    }
                    Err(halt) => (CycleStatus::LawHalted(halt.to_string()), None, error),
                }
            }
            (
                Law::Malis {
                    controller,
                    believed,
                    reference_px,
                    reference_point,
                    plan,
                    started_s,
                },
                Features::Wrist { pixels },
            ) => {
                // The law runs on the markers measured in this frame, the
                // reference point first (the controller is built with
                // point 0 as its reference point).
                let reference_point = *reference_point;
                if pixels[reference_point].is_none() || features.missing().is_some() {
                    let detail = features.missing().unwrap_or_else(|| {
                        format!("reference marker {reference_point} not measured")
                    });
                    return (CycleStatus::NoMeasurement(detail), None, f64::NAN);
                }
                let order = std::iter::once(reference_point).chain(
                    (0..pixels.len()).filter(|&i| i != reference_point && pixels[i].is_some()),
                );
                let (current, reference): (Vec<Vector2<f64>>, Vec<Vector2<f64>>) = order
                    .map(|i| (pixels[i].expect("measured"), reference_px[i]))
                    .unzip();
                let error = rms_distance(&current, &reference);
                let measurement = match measure(&current, &reference, believed) {
                    Ok(measurement) => measurement,
                    Err(halt) => {
                        return (CycleStatus::LawHalted(halt.to_string()), None, error);
                    }
                };
                let started = *started_s.get_or_insert(t_s);
                if let Some(plan) = plan.take() {
                    match controller.clone().with_plan(plan, &measurement) {
                        Ok(planned) => *controller = planned,
                        Err(halt) => {
                            return (CycleStatus::LawHalted(halt.to_string()), None, error);
                        }
                    }
                }
                let command = controller.command(&measurement, t_s - started);
                match command {
                    Ok(command) => {
                        // v_e is in the end-effector frame at its origin.
                        let world_from_effector = &world_from_link[self.point.link.0];
                        let mut twist = Vector6::zeros();
                        twist
                            .fixed_rows_mut::<3>(0)
                            .copy_from(&(world_from_effector.rotation * command.twist.linear));
                        twist
                            .fixed_rows_mut::<3>(3)
                            .copy_from(&(world_from_effector.rotation * command.twist.angular));
                        let note = if command.rotation_frozen {
                            "rotation frozen (|e_nu| > delta)"
                        } else {
                            ""
                        };
                        (CycleStatus::Servoing(note.to_owned()), Some(twist), error)
                    }
                    Err(halt) => (CycleStatus::LawHalted(halt.to_string()), None, error),
                }
            }
            _ => (
                CycleStatus::LawHalted("the features are not the law's task".to_owned()),
                None,
                f64::NAN,
            ),
        }
    }
}

/// Kim's controller for the measured target image, its gain normalised on
/// the nominal pair.
fn build_kim(
    law: KimLaw,
    rig: &Believed<StereoRig>,
    nominal: &Believed<StereoRig>,
    target: StereoImage,
    gain_scale: f64,
) -> Result<KimController, String> {
    let gain = normalised_gain(law, nominal, &target).map_err(|e| e.to_string())?;
    KimController::with_gain(law, *rig, target, gain * gain_scale).map_err(|e| e.to_string())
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

/// The servo point at a link's origin.
pub fn link_origin(link: crate::robot::LinkId) -> ServoPoint {
    ServoPoint {
        link,
        point_in_link: Point3::origin(),
    }
}
