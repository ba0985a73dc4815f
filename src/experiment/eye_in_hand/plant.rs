//! How the end-effector moves: its commanded twist integrated exactly on
//! SE(3) over each step.

use nalgebra::{Isometry3, Translation3, UnitQuaternion};

use crate::geometry::{Pose, Twist, skew};

/// The exponential of a twist held for `dt`: the pose of the moving frame
/// at `dt` in the frame it started in (twist in that frame).
pub fn exp_twist(twist: &Twist, dt: f64) -> Pose {
    let phi = twist.angular * dt;
    let rho = twist.linear * dt;
    let theta = phi.norm();
    let k = skew(&phi);
    let v = if theta < 1e-6 {
        nalgebra::Matrix3::identity() + 0.5 * k + k * k / 6.0
    } else {
        nalgebra::Matrix3::identity()
            + (1.0 - theta.cos()) / (theta * theta) * k
            + (theta - theta.sin()) / (theta * theta * theta) * k * k
    };
    Isometry3::from_parts(
        Translation3::from(v * rho),
        UnitQuaternion::from_scaled_axis(phi),
    )
}

/// How the end-effector moves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PosePlant {
    /// Control and integration step, s.
    pub dt_s: f64,
    /// Duration of a run, s.
    pub t_max_s: f64,
}

impl Default for PosePlant {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl PosePlant {
    /// Section 4's plant: steps of 0.02 s for 40 s.
    pub const DEFAULT: PosePlant = PosePlant {
        dt_s: 0.02,
        t_max_s: 40.0,
    };

    /// One step: the end-effector moves by `twist` (its own frame) held for
    /// `dt_s`, exactly on SE(3), and its rotation is renormalised.
    pub fn step(&self, world_from_effector: &mut Pose, twist: &Twist) {
        *world_from_effector *= exp_twist(twist, self.dt_s);
        world_from_effector.rotation.renormalize();
    }
}
