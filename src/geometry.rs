//! Poses, rotations and the small linear-algebra helpers every stage shares.
//!
//! Conventions (see the README): SI units, right-handed frames, a pose is
//! named for what it maps (`world_from_camera` takes camera coordinates to
//! world coordinates), twists are ordered (v, ω).

use nalgebra::{Isometry3, Matrix3, Matrix4x3, Point3, Rotation3, Vector3, Vector4, Vector6};

/// A rigid transform. Name every value of this type `a_from_b`.
pub type Pose = Isometry3<f64>;

/// A twist (v, ω): linear velocity first, angular second. The frame it is
/// expressed in and the point whose velocity `linear` is are named by
/// whoever holds it (`twist_in_world`, [`crate::servo::FramedTwist`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Twist {
    /// Linear velocity, m/s.
    pub linear: Vector3<f64>,
    /// Angular velocity, rad/s.
    pub angular: Vector3<f64>,
}

impl Twist {
    /// A pure translation.
    pub fn linear(linear: Vector3<f64>) -> Self {
        Self {
            linear,
            angular: Vector3::zeros(),
        }
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.linear
            .iter()
            .chain(self.angular.iter())
            .all(|c| c.is_finite())
    }

    /// The same twist with both parts rotated by `rotation` (a change of
    /// axes that keeps the reference point).
    pub fn rotated(&self, rotation: &nalgebra::UnitQuaternion<f64>) -> Self {
        Self {
            linear: rotation * self.linear,
            angular: rotation * self.angular,
        }
    }

    /// (v, ω) as one vector.
    pub fn to_vector6(&self) -> Vector6<f64> {
        let mut stacked = Vector6::zeros();
        stacked.fixed_rows_mut::<3>(0).copy_from(&self.linear);
        stacked.fixed_rows_mut::<3>(3).copy_from(&self.angular);
        stacked
    }
}

/// The skew-symmetric matrix `[v]×`, so that `skew(a) * b == a.cross(&b)`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// A pose from a rotation and the position of its origin.
pub fn pose_from_parts(rotation: Rotation3<f64>, origin: Point3<f64>) -> Pose {
    Isometry3::from_parts(origin.coords.into(), rotation.into())
}

/// The orientation of a camera frame (x right, y down, z forward) whose
/// optical axis is along `forward` and whose image-down is as close to
/// `down` as that allows; `None` when either vanishes or they are parallel.
pub fn rotation_looking_along(
    forward: &Vector3<f64>,
    down: &Vector3<f64>,
) -> Option<Rotation3<f64>> {
    let z = nalgebra::Unit::try_new(*forward, 1e-12)?;
    let x = nalgebra::Unit::try_new(down.cross(&z), 1e-12)?;
    let y = z.cross(&x);
    Some(Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
        x.into_inner(),
        y,
        *z,
    ])))
}

/// The least-squares solution x = (MᵀM)⁻¹Mᵀy of an overdetermined 4×3
/// system, or `None` when MᵀM is numerically singular (its determinant
/// below 10⁻¹² of the product of its diagonal). Solves the symmetric normal
/// equations by their adjugate rather than forming the pseudo-inverse: this
/// sits in the innermost loop of the stereo sweeps.
#[inline]
pub fn solve_normal_equations(m: &Matrix4x3<f64>, y: &Vector4<f64>) -> Option<Vector3<f64>> {
    let n = m.tr_mul(m);
    let rhs = m.tr_mul(y);
    let (a, b, c, d, e, f) = (
        n[(0, 0)],
        n[(0, 1)],
        n[(0, 2)],
        n[(1, 1)],
        n[(1, 2)],
        n[(2, 2)],
    );
    let cofactor = Matrix3::new(
        d * f - e * e,
        c * e - b * f,
        b * e - c * d,
        c * e - b * f,
        a * f - c * c,
        b * c - a * e,
        b * e - c * d,
        b * c - a * e,
        a * d - b * b,
    );
    let determinant = a * cofactor[(0, 0)] + b * cofactor[(0, 1)] + c * cofactor[(0, 2)];
    // Hadamard: det ≤ a·d·f for a positive semi-definite N, with equality
    // for orthogonal columns; the ratio is a scale-free measure of how far
    // N is from singular (for two rays meeting at an angle φ it is ∝ φ²).
    (determinant > 1e-12 * a * d * f && determinant.is_finite())
        .then(|| cofactor * rhs / determinant)
}

/// The slowest decay rate of the linear system `ẋ = J x`: the smallest
/// `-Re(λ)` over the eigenvalues λ of `J`. Positive when the system is
/// exponentially stable, zero or negative when it is not.
pub fn slowest_decay_rate(jacobian: &Matrix3<f64>) -> f64 {
    jacobian
        .complex_eigenvalues()
        .iter()
        .map(|lambda| -lambda.re)
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn skew_is_the_cross_product() {
        let a = Vector3::new(0.3, -1.2, 2.0);
        let b = Vector3::new(-0.7, 0.4, 1.1);
        assert!((skew(&a) * b - a.cross(&b)).norm() < 1e-15);
    }

    #[test]
    fn normal_equations_match_the_pseudo_inverse() {
        let m = Matrix4x3::new(
            1.0, 2.0, -0.5, 0.3, -1.0, 2.0, 4.0, 0.1, 0.0, -2.0, 1.5, 1.0,
        );
        let y = Vector4::new(0.5, -1.0, 2.0, 0.25);
        let expected = (m.transpose() * m).try_inverse().unwrap() * m.transpose() * y;
        let solved = solve_normal_equations(&m, &y).unwrap();
        assert!((solved - expected).norm() < 1e-12 * expected.norm());
        let mut rank_deficient = m;
        rank_deficient.set_column(1, &(m.column(0) * 2.0));
        assert!(solve_normal_equations(&rank_deficient, &y).is_none());
    }

    #[test]
    fn decay_rate_of_a_diagonal_system() {
        let j = Matrix3::from_diagonal(&Vector3::new(-1.0, -2.0, -3.0));
        assert!((slowest_decay_rate(&j) - 1.0).abs() < 1e-12);
    }
}
