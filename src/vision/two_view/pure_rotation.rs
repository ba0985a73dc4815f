//! The pure-rotation fit: the rotation best aligning the bearings
//! (Procrustes), and the parallax it leaves, which decides zero
//! translation.

use nalgebra::{Matrix3, Rotation3, Vector2, Vector3};

use super::TwoViewError;
use super::normalisation::{check_input, normalise};
use super::rotation::nearest_rotation;
use crate::camera::Intrinsics;

/// A pure rotation fitted to the bearings, and how far from pure the motion is.
#[derive(Clone, Debug, PartialEq)]
pub struct RotationOnlyEstimate {
    /// R of `camera_from_reference` best aligning the bearings.
    pub rotation: Rotation3<f64>,
    /// Z/Z* of each point assuming t = 0: (R m*)_z.
    pub depth_ratios: Vec<f64>,
    /// The largest angle between a current bearing and its rotated
    /// reference bearing, rad (zero for a pure rotation).
    pub parallax: f64,
}

/// The rotation R maximising Σ b_iᵀ R b*_i (orthogonal Procrustes), with
/// b, b* unit bearings.
pub(super) fn procrustes(current: &[Vector3<f64>], reference: &[Vector3<f64>]) -> Rotation3<f64> {
    let mut correlation = Matrix3::zeros();
    for (m, m_ref) in current.iter().zip(reference) {
        correlation += m.normalize() * m_ref.normalize().transpose();
    }
    nearest_rotation(&correlation)
}

pub(super) fn max_misalignment(
    current: &[Vector3<f64>],
    reference: &[Vector3<f64>],
    rotation: &Rotation3<f64>,
) -> f64 {
    current
        .iter()
        .zip(reference)
        .map(|(m, m_ref)| {
            let a = m.normalize();
            let b = rotation * m_ref.normalize();
            a.cross(&b).norm().atan2(a.dot(&b))
        })
        .fold(0.0, f64::max)
}

/// The best pure rotation between the views (Procrustes on the bearings)
/// and the depth ratios it implies, from pixels and intrinsics. Needs one
/// point; meaningful when the translation is (near) zero.
pub fn rotation_only(
    current: &[Vector2<f64>],
    reference: &[Vector2<f64>],
    intrinsics: &Intrinsics,
) -> Result<RotationOnlyEstimate, TwoViewError> {
    check_input(current, reference, 1)?;
    let m = normalise(current, intrinsics);
    let m_ref = normalise(reference, intrinsics);
    Ok(rotation_only_normalised(&m, &m_ref))
}

pub(super) fn rotation_only_normalised(
    m: &[Vector3<f64>],
    m_ref: &[Vector3<f64>],
) -> RotationOnlyEstimate {
    let rotation = procrustes(m, m_ref);
    let parallax = max_misalignment(m, m_ref, &rotation);
    let depth_ratios = m_ref.iter().map(|p| (rotation * p).z).collect();
    RotationOnlyEstimate {
        rotation,
        depth_ratios,
        parallax,
    }
}
