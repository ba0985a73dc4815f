//! f64 nalgebra poses to and from Rapier's f32 glam poses.

use rapier3d::math::{Pose as RapierPose, Rotation, Vector};

use crate::geometry::Pose;

/// A servocell pose as a Rapier pose (f32).
pub fn pose_to_rapier(pose: &Pose) -> RapierPose {
    let t = pose.translation.vector;
    let q = pose.rotation.quaternion();
    RapierPose::from_parts(
        Vector::new(t.x as f32, t.y as f32, t.z as f32),
        Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
    )
}

/// A Rapier pose as a servocell pose (f64).
pub fn pose_from_rapier(pose: &RapierPose) -> Pose {
    let t = pose.translation;
    let q = pose.rotation;
    Pose::from_parts(
        nalgebra::Translation3::new(f64::from(t.x), f64::from(t.y), f64::from(t.z)),
        nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            f64::from(q.w),
            f64::from(q.x),
            f64::from(q.y),
            f64::from(q.z),
        )),
    )
}

/// A servocell vector as a Rapier vector (f32).
pub fn vector_to_rapier(v: &nalgebra::Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

/// A Rapier vector as a servocell vector (f64).
pub fn vector_from_rapier(v: &Vector) -> nalgebra::Vector3<f64> {
    nalgebra::Vector3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}
