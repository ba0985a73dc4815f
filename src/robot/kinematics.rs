//! Forward kinematics and geometric Jacobians.
//!
//! The model is immutable; [`LinkPoses`] is the scratch data a call fills
//! (Pinocchio's model/data split). Joint values follow the URDF: a joint
//! frame is `parent_from_joint` in its parent link, the child link frame is
//! the joint frame moved by the joint (a rotation by q about the axis, or a
//! translation by q along it).

use nalgebra::{DMatrix, Point3, Translation3, UnitQuaternion};

use super::{JointId, JointKind, LinkId, RobotError, RobotModel};
use crate::geometry::Pose;

/// `world_from_link` for every link, indexed by [`LinkId`], for one
/// configuration; the root link sits at `world_from_root`.
#[derive(Clone, Debug)]
pub struct LinkPoses {
    /// Takes link coordinates to world coordinates, per link.
    pub world_from_link: Vec<Pose>,
    /// The value of every joint (mimics resolved), indexed by [`JointId`].
    pub joint_values: Vec<f64>,
}

impl LinkPoses {
    /// The pose of one link.
    pub fn world_from(&self, link: LinkId) -> &Pose {
        &self.world_from_link[link.0]
    }
}

impl RobotModel {
    /// Checks that `q` has one value per independent movable joint.
    pub fn check_configuration(&self, q: &[f64]) -> Result<(), RobotError> {
        if q.len() == self.dof() {
            Ok(())
        } else {
            Err(RobotError::ConfigurationLength {
                file: self.source.clone(),
                what: format!(
                    "the {} independent movable joints of '{}'",
                    self.dof(),
                    self.name
                ),
                expected: self.dof(),
                got: q.len(),
            })
        }
    }

    /// The value of every joint (by [`JointId`]) for configuration `q`:
    /// independent joints from q, mimic joints from their leader, fixed 0.
    pub fn joint_values(&self, q: &[f64]) -> Vec<f64> {
        self.joints
            .iter()
            .map(|joint| match (joint.configuration_index, joint.mimic) {
                (Some(index), _) => q[index],
                (None, Some(mimic)) => {
                    let leader = self.joint(mimic.leader);
                    leader.configuration_index.map_or(0.0, |i| q[i]) * mimic.multiplier
                        + mimic.offset
                }
                (None, None) => 0.0,
            })
            .collect()
    }

    /// The motion of a joint by `value`: the child link's frame in the
    /// joint frame.
    pub fn joint_motion(&self, joint: JointId, value: f64) -> Pose {
        let joint = self.joint(joint);
        match joint.kind {
            JointKind::Revolute | JointKind::Continuous => Pose::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&joint.axis, value),
            ),
            JointKind::Prismatic => Pose::from_parts(
                Translation3::from(joint.axis.into_inner() * value),
                UnitQuaternion::identity(),
            ),
            JointKind::Fixed => Pose::identity(),
        }
    }

    /// Forward kinematics of every link for configuration `q`.
    pub fn forward_kinematics(
        &self,
        q: &[f64],
        world_from_root: &Pose,
    ) -> Result<LinkPoses, RobotError> {
        self.check_configuration(q)?;
        let joint_values = self.joint_values(q);
        let mut world_from_link = vec![Pose::identity(); self.links.len()];
        world_from_link[self.root.0] = *world_from_root;
        // Parents before children: walk the tree from the root.
        let mut stack = vec![self.root];
        while let Some(link) = stack.pop() {
            for &joint_id in &self.link(link).child_joints {
                let joint = self.joint(joint_id);
                world_from_link[joint.child.0] = world_from_link[link.0]
                    * joint.parent_from_joint
                    * self.joint_motion(joint_id, joint_values[joint_id.0]);
                stack.push(joint.child);
            }
        }
        Ok(LinkPoses {
            world_from_link,
            joint_values,
        })
    }

    /// The geometric Jacobian of the point `point_in_world` rigidly attached
    /// to `link`: 6 × dof, rows (v, ω) in the world frame, v the velocity of
    /// that point, columns in configuration order (zero for joints that are
    /// not between the root and `link`; a mimic joint adds its multiplier
    /// times its column to its leader's).
    pub fn jacobian(
        &self,
        poses: &LinkPoses,
        link: LinkId,
        point_in_world: &Point3<f64>,
    ) -> DMatrix<f64> {
        let mut jacobian = DMatrix::zeros(6, self.dof());
        for joint_id in self.joints_to(link) {
            let joint = self.joint(joint_id);
            let (column, factor) = match (joint.configuration_index, joint.mimic) {
                (Some(index), _) => (index, 1.0),
                (None, Some(mimic)) => match self.joint(mimic.leader).configuration_index {
                    Some(index) => (index, mimic.multiplier),
                    None => continue,
                },
                (None, None) => continue,
            };
            // The joint frame after the motion shares its axis with the one
            // before; its origin is the child link's origin for revolute
            // joints (the motion is a pure rotation).
            let world_from_joint = poses.world_from(joint.parent) * joint.parent_from_joint;
            let axis_in_world = world_from_joint.rotation * joint.axis.into_inner();
            let (linear, angular) = match joint.kind {
                JointKind::Revolute | JointKind::Continuous => {
                    let origin = Point3::from(world_from_joint.translation.vector);
                    (
                        axis_in_world.cross(&(point_in_world - origin)),
                        axis_in_world,
                    )
                }
                JointKind::Prismatic => (axis_in_world, nalgebra::Vector3::zeros()),
                JointKind::Fixed => continue,
            };
            for row in 0..3 {
                jacobian[(row, column)] += factor * linear[row];
                jacobian[(row + 3, column)] += factor * angular[row];
            }
        }
        jacobian
    }
}
