//! The report of `servocell inspect`: a robot's joints, a tip link's pose
//! and Jacobian, as serialisable data.

use serde::Serialize;

use super::{JointKind, LinkId, RobotError, RobotModel};
use crate::geometry::Pose;

/// One joint of the report. Unbounded limits serialise as `null`.
#[derive(Debug, Serialize)]
pub struct JointReport {
    /// The joint's name.
    pub name: String,
    /// Its kind.
    #[serde(rename = "type")]
    pub kind: JointKind,
    /// Its axis in its own frame.
    pub axis: [f64; 3],
    /// Lower, upper, velocity and effort limits (null when unbounded;
    /// absent for fixed joints).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub limits: Option<LimitsReport>,
    /// The parent and child links.
    pub parent: String,
    /// The child link.
    pub child: String,
    /// The joint it mimics, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mimics: Option<String>,
}

/// Limits, `None` (null) where unbounded.
#[derive(Debug, Serialize)]
pub struct LimitsReport {
    /// Lower position limit.
    pub lower: Option<f64>,
    /// Upper position limit.
    pub upper: Option<f64>,
    /// Speed limit.
    pub velocity: Option<f64>,
    /// Effort limit.
    pub effort: Option<f64>,
}

/// The tip's pose.
#[derive(Debug, Serialize)]
pub struct PoseReport {
    /// Position of the tip link's origin, m.
    pub position: [f64; 3],
    /// Orientation as a unit quaternion (x, y, z, w).
    pub quaternion_xyzw: [f64; 4],
}

/// The whole report.
#[derive(Debug, Serialize)]
pub(crate) struct InspectReport {
    /// The robot's name.
    pub robot: String,
    /// The URDF file.
    pub file: String,
    /// The root link (the frame of `pose` and `jacobian`).
    pub root: String,
    /// Every joint, in URDF order.
    pub joints: Vec<JointReport>,
    /// The tip link.
    pub tip: String,
    /// The movable joints of the chain from the root to the tip, in order:
    /// the columns of `jacobian` and the values of `joint_values`.
    pub chain: Vec<String>,
    /// The values the pose was computed at, chain order.
    pub joint_values: Vec<f64>,
    /// The tip link's pose in the root frame.
    pub pose: PoseReport,
    /// The 6 × n geometric Jacobian of the tip link's origin, rows
    /// (vx, vy, vz, ωx, ωy, ωz) in the root frame.
    pub jacobian: Vec<Vec<f64>>,
}

fn finite(value: f64) -> Option<f64> {
    value.is_finite().then_some(value)
}

impl InspectReport {
    /// The report for `tip` at configuration `q` (full length), with the
    /// chain's configuration indices `chain`.
    pub fn new(
        model: &RobotModel,
        tip: LinkId,
        chain: &[usize],
        q: &[f64],
    ) -> Result<Self, RobotError> {
        let poses = model.forward_kinematics(q, &Pose::identity())?;
        let pose = poses.world_from(tip);
        let origin = pose.translation.vector.into();
        let full = model.jacobian(&poses, tip, &origin);
        let quaternion = pose.rotation.quaternion();
        Ok(Self {
            robot: model.name.clone(),
            file: model.source().display().to_string(),
            root: model.link(model.root).name.clone(),
            joints: model
                .joints
                .iter()
                .map(|joint| JointReport {
                    name: joint.name.clone(),
                    kind: joint.kind,
                    axis: joint.axis.into_inner().into(),
                    limits: joint.kind.is_movable().then(|| LimitsReport {
                        lower: finite(joint.limits.lower),
                        upper: finite(joint.limits.upper),
                        velocity: finite(joint.limits.velocity),
                        effort: finite(joint.limits.effort),
                    }),
                    parent: model.link(joint.parent).name.clone(),
                    child: model.link(joint.child).name.clone(),
                    mimics: joint.mimic.map(|m| model.joint(m.leader).name.clone()),
                })
                .collect(),
            tip: model.link(tip).name.clone(),
            chain: chain
                .iter()
                .map(|&i| model.joint(model.configuration_joints[i]).name.clone())
                .collect(),
            joint_values: chain.iter().map(|&i| q[i]).collect(),
            pose: PoseReport {
                position: pose.translation.vector.into(),
                quaternion_xyzw: [quaternion.i, quaternion.j, quaternion.k, quaternion.w],
            },
            jacobian: (0..6)
                .map(|row| chain.iter().map(|&column| full[(row, column)]).collect())
                .collect(),
        })
    }
}
