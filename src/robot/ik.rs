//! Inverse kinematics by damped least squares: the configuration that puts
//! a link's frame (or only a point of it) at a goal, found from a seed.
//!
//! Scenarios use it to place the arm: the stereo task's start (the gripper
//! marker at a point) and the eye-in-hand task's start and goal (the camera frame
//! at a pose). It is set-up code, not part of the servo loop.

use nalgebra::{DMatrix, DVector, Point3, Vector3};

use super::resolve::damped_least_squares;
use super::{LinkId, RobotError, RobotModel};
use crate::geometry::Pose;

/// What the solver must reach.
#[derive(Clone, Copy, Debug)]
pub enum IkGoal {
    /// The link's origin at this point, world frame (orientation free).
    Position(Point3<f64>),
    /// The link's frame at this pose, `world_from_link`.
    Pose(Pose),
    /// A point fixed in the link (`point_in_link`) at `target`, world frame
    /// (orientation free).
    Point {
        /// The point, link frame.
        point_in_link: Point3<f64>,
        /// Where it should be, world frame.
        target: Point3<f64>,
    },
}

/// Why no configuration was found.
#[derive(Clone, Debug, PartialEq)]
pub struct IkFailure {
    /// The position error left, m.
    pub position_error_m: f64,
    /// The rotation error left, rad (0 for a position goal).
    pub rotation_error_rad: f64,
}

/// Damping λ of the least-squares steps.
const DAMPING: f64 = 1e-3;
/// Position tolerance, m.
const POSITION_TOLERANCE_M: f64 = 1e-6;
/// Rotation tolerance, rad.
const ROTATION_TOLERANCE_RAD: f64 = 1e-6;

/// Solves for `goal` from `seed`, inside the joint limits (each step is
/// clamped to them). Damped least squares with a step bounded to 0.2 rad,
/// at most 500 iterations.
///
/// # Errors
/// `Ok(Err(failure))` when the goal is not reached (out of reach, or a
/// limit in the way from this seed); `Err` for a seed of the wrong length.
pub fn solve(
    model: &RobotModel,
    world_from_root: &Pose,
    link: LinkId,
    goal: &IkGoal,
    seed: &[f64],
) -> Result<Result<Vec<f64>, IkFailure>, RobotError> {
    model.check_configuration(seed)?;
    let limits: Vec<(f64, f64)> = model
        .configuration_joints
        .iter()
        .map(|&joint| {
            let limits = &model.joint(joint).limits;
            (limits.lower, limits.upper)
        })
        .collect();
    let mut q: Vec<f64> = seed
        .iter()
        .zip(&limits)
        .map(|(value, (lower, upper))| value.clamp(*lower, *upper))
        .collect();
    let mut errors = (f64::INFINITY, f64::INFINITY);
    for _ in 0..500 {
        let poses = model.forward_kinematics(&q, world_from_root)?;
        let world_from_link = poses.world_from(link);
        let origin = match goal {
            IkGoal::Point { point_in_link, .. } => world_from_link * point_in_link,
            _ => Point3::from(world_from_link.translation.vector),
        };
        let full = model.jacobian(&poses, link, &origin);
        let (error, jacobian): (DVector<f64>, DMatrix<f64>) = match goal {
            IkGoal::Position(target) | IkGoal::Point { target, .. } => (
                DVector::from_column_slice((target - origin).as_slice()),
                full.rows(0, 3).into_owned(),
            ),
            IkGoal::Pose(target) => {
                let rotation_error: Vector3<f64> =
                    (target.rotation * world_from_link.rotation.inverse()).scaled_axis();
                let position_error = target.translation.vector - origin.coords;
                let mut error = DVector::zeros(6);
                error.rows_mut(0, 3).copy_from(&position_error);
                error.rows_mut(3, 3).copy_from(&rotation_error);
                (error, full)
            }
        };
        let position_error_m = error.rows(0, 3).norm();
        let rotation_error_rad = if error.len() == 6 {
            error.rows(3, 3).norm()
        } else {
            0.0
        };
        errors = (position_error_m, rotation_error_rad);
        if position_error_m < POSITION_TOLERANCE_M && rotation_error_rad < ROTATION_TOLERANCE_RAD {
            return Ok(Ok(q));
        }
        let Some(mut step) = damped_least_squares(&jacobian, &error, DAMPING) else {
            break;
        };
        let largest = step.amax();
        if largest > 0.2 {
            step *= 0.2 / largest;
        }
        for ((value, delta), (lower, upper)) in q.iter_mut().zip(step.iter()).zip(&limits) {
            *value = (*value + delta).clamp(*lower, *upper);
        }
    }
    Ok(Err(IkFailure {
        position_error_m: errors.0,
        rotation_error_rad: errors.1,
    }))
}
