//! From a Cartesian twist to joint velocities, with the safety behaviour of
//! MoveIt Servo: damped least squares, velocity scaling as the Jacobian's
//! condition number rises towards a singularity and a halt past a hard
//! threshold, a halt for joints about to cross a position limit, and a
//! uniform scaling that keeps every joint under its velocity limit. Every
//! command says what was done to it ([`ResolveStatus`]).
//!
//! For redundant arms (more joints than task dimensions) the damped
//! least-squares solution is the minimum-norm one: the null space is left
//! at rest.

use nalgebra::{DMatrix, DVector, Point3, Vector6};
use serde::Serialize;

use super::{LinkId, RobotError, RobotModel};
use crate::geometry::Pose;

/// Tuning of [`resolve_twist`].
#[derive(Clone, Copy, Debug, Serialize)]
pub struct ResolveParams {
    /// Damping λ of q̇ = Jᵀ(JJᵀ + λ²I)⁻¹ v.
    pub damping: f64,
    /// Condition number above which commands towards the singularity are
    /// scaled down (MoveIt Servo's `lower_singularity_threshold`, 17).
    pub singularity_slowdown: f64,
    /// Condition number at which such commands halt
    /// (`hard_stop_singularity_threshold`, 30).
    pub singularity_halt: f64,
    /// A joint within this margin of a position limit may only move away
    /// from it, rad or m.
    pub joint_limit_margin: f64,
    /// Fraction of each joint's URDF velocity limit that may be used.
    pub velocity_limit_fraction: f64,
}

impl Default for ResolveParams {
    fn default() -> Self {
        Self {
            damping: 1e-3,
            singularity_slowdown: 17.0,
            singularity_halt: 30.0,
            joint_limit_margin: 0.05,
            velocity_limit_fraction: 1.0,
        }
    }
}

/// What resolution did to a command, and why (MoveIt Servo's status codes).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum ResolveStatus {
    /// Passed through unchanged.
    NoWarning,
    /// Scaled down: approaching a singularity.
    DecelerateForApproachingSingularity {
        /// The Jacobian's condition number.
        condition_number: f64,
        /// The scale applied.
        scale: f64,
    },
    /// Halted: too close to a singularity and moving towards it.
    HaltForSingularity {
        /// The Jacobian's condition number.
        condition_number: f64,
    },
    /// Halted: a joint is at its position-limit margin and the command
    /// would push it further.
    HaltForJointLimit {
        /// The joint's configuration index.
        joint: usize,
    },
    /// Scaled down uniformly so that no joint exceeds its velocity limit.
    ScaledForVelocityLimit {
        /// The joint that set the scale.
        joint: usize,
        /// The scale applied.
        scale: f64,
    },
}

impl ResolveStatus {
    /// The name used in JSON and logs (`no_warning`, `halt_for_singularity`,
    /// ...), as its `status` tag serialises.
    pub fn name(&self) -> &'static str {
        match self {
            ResolveStatus::NoWarning => "no_warning",
            ResolveStatus::DecelerateForApproachingSingularity { .. } => {
                "decelerate_for_approaching_singularity"
            }
            ResolveStatus::HaltForSingularity { .. } => "halt_for_singularity",
            ResolveStatus::HaltForJointLimit { .. } => "halt_for_joint_limit",
            ResolveStatus::ScaledForVelocityLimit { .. } => "scaled_for_velocity_limit",
        }
    }
}

/// Joint velocities for a twist, with what was done to them.
#[derive(Clone, Debug)]
pub struct JointVelocityCommand {
    /// q̇, configuration order, rad/s or m/s.
    pub velocities: DVector<f64>,
    /// What resolution did, most severe first; `[NoWarning]` when nothing.
    pub statuses: Vec<ResolveStatus>,
    /// The condition number of the Jacobian used.
    pub condition_number: f64,
}

impl JointVelocityCommand {
    /// Whether the command was halted (all velocities zero).
    pub fn halted(&self) -> bool {
        self.statuses.iter().any(|status| {
            matches!(
                status,
                ResolveStatus::HaltForSingularity { .. } | ResolveStatus::HaltForJointLimit { .. }
            )
        })
    }
}

/// The point whose twist is commanded: a point fixed in a link.
#[derive(Clone, Copy, Debug)]
pub struct ServoPoint {
    /// The link.
    pub link: LinkId,
    /// The point in the link frame, m.
    pub point_in_link: Point3<f64>,
}

impl ServoPoint {
    /// The geometric Jacobian (6 × dof, world frame, (v, ω)) of the point at
    /// configuration `q`.
    pub fn jacobian(
        &self,
        model: &RobotModel,
        world_from_root: &Pose,
        q: &[f64],
    ) -> Result<DMatrix<f64>, RobotError> {
        let poses = model.forward_kinematics(q, world_from_root)?;
        let point_in_world = poses.world_from(self.link) * self.point_in_link;
        Ok(model.jacobian(&poses, self.link, &point_in_world))
    }
}

/// Resolves `twist_in_world` (v, ω) of the servo point into joint
/// velocities at configuration `q`.
pub fn resolve_twist(
    model: &RobotModel,
    world_from_root: &Pose,
    point: &ServoPoint,
    q: &[f64],
    twist_in_world: &Vector6<f64>,
    params: &ResolveParams,
) -> Result<JointVelocityCommand, RobotError> {
    let jacobian = point.jacobian(model, world_from_root, q)?;
    let dof = jacobian.ncols();
    let twist = DVector::from_column_slice(twist_in_world.as_slice());
    let condition = condition_number(&jacobian);
    let halt = |statuses| JointVelocityCommand {
        velocities: DVector::zeros(dof),
        statuses,
        condition_number: condition,
    };

    let Some(mut velocities) = damped_least_squares(&jacobian, &twist, params.damping) else {
        return Ok(halt(vec![ResolveStatus::HaltForSingularity {
            condition_number: condition,
        }]));
    };
    let mut statuses = Vec::new();

    // Singularity: only a command that brings the arm closer to it slows
    // down. As MoveIt Servo does, probe: take a small step along the
    // command and see whether the condition number rises.
    if condition > params.singularity_slowdown {
        let step_norm = velocities.norm();
        let approaching = step_norm == 0.0 || {
            let probe: Vec<f64> = q
                .iter()
                .zip(velocities.iter())
                .map(|(value, rate)| value + rate / step_norm * 1e-3)
                .collect();
            condition_number(&point.jacobian(model, world_from_root, &probe)?) > condition
        };
        if approaching {
            if condition >= params.singularity_halt {
                return Ok(halt(vec![ResolveStatus::HaltForSingularity {
                    condition_number: condition,
                }]));
            }
            let scale = 1.0
                - (condition - params.singularity_slowdown)
                    / (params.singularity_halt - params.singularity_slowdown);
            velocities *= scale;
            statuses.push(ResolveStatus::DecelerateForApproachingSingularity {
                condition_number: condition,
                scale,
            });
        }
    }

    // Position limits: halt when a joint in its margin would go further.
    for (index, &joint_id) in model.configuration_joints.iter().enumerate() {
        let limits = &model.joint(joint_id).limits;
        let value = q[index];
        let towards_lower =
            value < limits.lower + params.joint_limit_margin && velocities[index] < 0.0;
        let towards_upper =
            value > limits.upper - params.joint_limit_margin && velocities[index] > 0.0;
        if towards_lower || towards_upper {
            return Ok(halt(vec![ResolveStatus::HaltForJointLimit {
                joint: index,
            }]));
        }
    }

    // Velocity limits: one scale for all joints keeps the direction.
    let (worst, ratio) = model
        .configuration_joints
        .iter()
        .enumerate()
        .map(|(index, &joint_id)| {
            let limit = model.joint(joint_id).limits.velocity * params.velocity_limit_fraction;
            (index, velocities[index].abs() / limit)
        })
        .fold(
            (0, 0.0),
            |best, item| if item.1 > best.1 { item } else { best },
        );
    if ratio > 1.0 {
        velocities /= ratio;
        statuses.push(ResolveStatus::ScaledForVelocityLimit {
            joint: worst,
            scale: 1.0 / ratio,
        });
    }
    if statuses.is_empty() {
        statuses.push(ResolveStatus::NoWarning);
    }
    Ok(JointVelocityCommand {
        velocities,
        statuses,
        condition_number: condition,
    })
}

/// The damped least-squares solution Jᵀ(JJᵀ + λ²I)⁻¹ y of J x = y (the
/// minimum-norm one for a wide J), or `None` when JJᵀ + λ²I is singular.
pub(crate) fn damped_least_squares(
    jacobian: &DMatrix<f64>,
    y: &DVector<f64>,
    damping: f64,
) -> Option<DVector<f64>> {
    let rows = jacobian.nrows();
    let damped =
        jacobian * jacobian.transpose() + DMatrix::identity(rows, rows) * (damping * damping);
    Some(jacobian.transpose() * damped.try_inverse()? * y)
}

/// σ_max / σ_min of a Jacobian (∞ when it is rank deficient).
pub fn condition_number(jacobian: &DMatrix<f64>) -> f64 {
    let singular_values = jacobian.clone().svd(false, false).singular_values;
    let smallest = singular_values.min();
    if smallest > 0.0 {
        singular_values.max() / smallest
    } else {
        f64::INFINITY
    }
}
