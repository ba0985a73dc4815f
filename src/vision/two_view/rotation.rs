//! Rotation helpers: the rotation nearest to a matrix, and θu.

use nalgebra::{Matrix3, Rotation3, Vector3};

/// The rotation nearest to `m` in the Frobenius norm (U diag(1,1,det) Vᵀ).
pub(super) fn nearest_rotation(m: &Matrix3<f64>) -> Rotation3<f64> {
    let svd = m.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Rotation3::identity();
    };
    let d = (u * v_t).determinant().signum();
    let r = u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * v_t;
    Rotation3::from_matrix_unchecked(r)
}

/// θu of a rotation (axis times angle in [0, π]), robust near 0 and π
/// (through the unit quaternion).
pub fn theta_u(rotation: &Rotation3<f64>) -> Vector3<f64> {
    nalgebra::UnitQuaternion::from_rotation_matrix(rotation).scaled_axis()
}
