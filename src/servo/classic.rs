//! The classical baselines for the eye-in-hand comparison: image-based
//! visual servoing (IBVS) on all points and position-based visual servoing
//! (PBVS) on the two-view pose.
//!
//! Both work in estimated normalised coordinates m̂ = Â⁻¹p (as ViSP's
//! `vpFeaturePoint` does with the believed intrinsics), compute a camera
//! twist v_c (camera frame, camera origin) and map it to the end-effector
//! twist with the BELIEVED hand-eye, v_e = Ŵ⁻¹ v_c ([`effector_twist`]).
//!
//! - **IBVS** (Espiau, Chaumette, Rives 1992; the Chaumette–Hutchinson
//!   tutorial): e = (x̂ᵢ − x̂ᵢ*, ŷᵢ − ŷᵢ*) over all points, v_c = −λ L̂⁺ e,
//!   with the 2×6 interaction matrix of each point
//!   [[−1/Z, 0, x/Z, xy, −(1+x²), y], [0, −1/Z, y/Z, 1+y², −xy, −x]]
//!   evaluated as ViSP's `vpServo` offers ([`IbvsDepth`]): at the current
//!   features and depths (Ẑᵢ = ρ̂ᵢ Ẑᵢ*, ρ̂ the two-view depth ratios), at
//!   the desired features and believed reference depths, or the mean of
//!   the two matrices.
//! - **PBVS**: e = (position of the camera in the reference frame, θu of
//!   `reference_from_camera`), v_c = −λ (R̂ p, θu), so the camera centre
//!   moves on a straight line. The pose comes from the two-view estimate
//!   (R̂ and the depth ratio of the reference point) and the believed
//!   reference depth: t̂ = Ẑ m̂ − Ẑ* R̂ m̂*, hence R̂ p = −t̂.

// `!(x > 0.0)` is deliberate throughout: it is also true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use nalgebra::{Matrix6, Vector3, Vector6};
use thiserror::Error;

use super::malis::{Measurement, Twist, effector_twist};
use crate::camera::PinholeCamera;
use crate::camera::calibration::Believed;

/// Where IBVS evaluates its interaction matrix.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IbvsDepth {
    /// L(s, Ẑ): current features, current estimated depths.
    Current,
    /// L(s*, Ẑ*): desired features, believed reference depths (constant).
    Desired,
    /// ½ (L(s, Ẑ) + L(s*, Ẑ*)).
    Mean,
}

impl IbvsDepth {
    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            IbvsDepth::Current => "current",
            IbvsDepth::Desired => "desired",
            IbvsDepth::Mean => "mean",
        }
    }
}

impl std::str::FromStr for IbvsDepth {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        [IbvsDepth::Current, IbvsDepth::Desired, IbvsDepth::Mean]
            .into_iter()
            .find(|d| d.name() == text)
            .ok_or_else(|| {
                format!("unknown IBVS depth '{text}' (expected current, desired or mean)")
            })
    }
}

/// Why a baseline produced no command.
#[derive(Debug, Error, Clone, Copy, PartialEq)]
pub enum ClassicHalt {
    /// The interaction matrix lost rank.
    #[error("the interaction matrix is singular")]
    Singular,
    /// A depth estimate is not positive.
    #[error("estimated depth {0} is not positive")]
    BadDepth(f64),
    /// Point lists of different lengths.
    #[error("the measurement has {got} points, the controller {expected}")]
    PointCount {
        /// Points the controller was built for.
        expected: usize,
        /// Points measured.
        got: usize,
    },
    /// The command is not finite.
    #[error("the command is not finite")]
    NotFinite,
}

/// One baseline command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClassicCommand {
    /// v_e, end-effector frame at its origin.
    pub twist: Twist,
    /// ‖e‖ of the law's own task function.
    pub error_norm: f64,
}

/// The 2×6 rows of a point's interaction matrix (x, y normalised, depth Z).
fn interaction_rows(x: f64, y: f64, z: f64) -> [Vector6<f64>; 2] {
    let inv_z = 1.0 / z;
    [
        Vector6::new(-inv_z, 0.0, x * inv_z, x * y, -(1.0 + x * x), y),
        Vector6::new(0.0, -inv_z, y * inv_z, 1.0 + y * y, -x * y, -x),
    ]
}

/// IBVS on all points.
#[derive(Clone, Debug)]
pub struct IbvsController {
    gain: f64,
    depth: IbvsDepth,
    believed: Believed<PinholeCamera>,
    /// Ẑᵢ*: the believed depths of the points in the reference view.
    believed_reference_depths_m: Vec<f64>,
}

impl IbvsController {
    /// IBVS with gain λ (s⁻¹), the interaction matrix at `depth`, the
    /// BELIEVED camera (intrinsics and `effector_from_camera`) and the
    /// believed reference depths of the points.
    pub fn new(
        gain: f64,
        depth: IbvsDepth,
        believed: Believed<PinholeCamera>,
        believed_reference_depths_m: Vec<f64>,
    ) -> Self {
        Self {
            gain,
            depth,
            believed,
            believed_reference_depths_m,
        }
    }

    /// The end-effector twist for a measurement.
    pub fn command(&self, measurement: &Measurement) -> Result<ClassicCommand, ClassicHalt> {
        let n = self.believed_reference_depths_m.len();
        if measurement.current_normalised.len() != n {
            return Err(ClassicHalt::PointCount {
                expected: n,
                got: measurement.current_normalised.len(),
            });
        }
        // Normal equations of the 2n×6 system: v_c = −λ (LᵀL)⁻¹ Lᵀ e.
        let mut normal = Matrix6::zeros();
        let mut rhs = Vector6::zeros();
        let mut squared = 0.0;
        for i in 0..n {
            let m = measurement.current_normalised[i];
            let m_star = measurement.reference_normalised[i];
            let z_star = self.believed_reference_depths_m[i];
            let z = measurement.depth_ratios[i] * z_star;
            let error = [m.x - m_star.x, m.y - m_star.y];
            squared += error[0] * error[0] + error[1] * error[1];
            let rows = match self.depth {
                IbvsDepth::Current => {
                    if !(z > 0.0) {
                        return Err(ClassicHalt::BadDepth(z));
                    }
                    interaction_rows(m.x, m.y, z)
                }
                IbvsDepth::Desired => interaction_rows(m_star.x, m_star.y, z_star),
                IbvsDepth::Mean => {
                    if !(z > 0.0) {
                        return Err(ClassicHalt::BadDepth(z));
                    }
                    let a = interaction_rows(m.x, m.y, z);
                    let b = interaction_rows(m_star.x, m_star.y, z_star);
                    [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])]
                }
            };
            for (row, e) in rows.iter().zip(error) {
                normal += row * row.transpose();
                rhs += row * e;
            }
        }
        let solution = normal.cholesky().ok_or(ClassicHalt::Singular)?.solve(&rhs);
        let camera = Twist {
            linear: -self.gain * solution.fixed_rows::<3>(0).into_owned(),
            angular: -self.gain * solution.fixed_rows::<3>(3).into_owned(),
        };
        let twist = effector_twist(&self.believed.world_from_camera().inverse(), &camera);
        if !twist.is_finite() {
            return Err(ClassicHalt::NotFinite);
        }
        Ok(ClassicCommand {
            twist,
            error_norm: squared.sqrt(),
        })
    }
}

/// PBVS on the two-view pose.
#[derive(Clone, Debug)]
pub struct PbvsController {
    gain: f64,
    believed: Believed<PinholeCamera>,
    believed_reference_depth_m: f64,
    reference_point: usize,
}

impl PbvsController {
    /// PBVS with gain λ (s⁻¹), the BELIEVED camera, and the believed depth
    /// Ẑ* of `reference_point` in the reference view (which fixes the scale
    /// of the two-view translation).
    pub fn new(
        gain: f64,
        believed: Believed<PinholeCamera>,
        believed_reference_depth_m: f64,
        reference_point: usize,
    ) -> Self {
        Self {
            gain,
            believed,
            believed_reference_depth_m,
            reference_point,
        }
    }

    /// The estimated t of `camera_from_reference`: Ẑ m̂ − Ẑ* R̂ m̂*.
    pub fn translation(&self, measurement: &Measurement) -> Result<Vector3<f64>, ClassicHalt> {
        let i = self.reference_point;
        let count = measurement.depth_ratios.len();
        if i >= count {
            return Err(ClassicHalt::PointCount {
                expected: i + 1,
                got: count,
            });
        }
        let z_star = self.believed_reference_depth_m;
        let z = measurement.depth_ratios[i] * z_star;
        if !(z > 0.0) {
            return Err(ClassicHalt::BadDepth(z));
        }
        Ok(z * measurement.current_normalised[i]
            - z_star * (measurement.rotation * measurement.reference_normalised[i]))
    }

    /// The end-effector twist for a measurement.
    pub fn command(&self, measurement: &Measurement) -> Result<ClassicCommand, ClassicHalt> {
        let t = self.translation(measurement)?;
        let theta_u = measurement.e_omega();
        // ṗ = R_rc v_c with p = −R̂ᵀ t̂: v_c = −λ R̂ p = λ t̂.
        let camera = Twist {
            linear: self.gain * t,
            angular: -self.gain * theta_u,
        };
        let twist = effector_twist(&self.believed.world_from_camera().inverse(), &camera);
        if !twist.is_finite() {
            return Err(ClassicHalt::NotFinite);
        }
        Ok(ClassicCommand {
            twist,
            error_norm: (t.norm_squared() + theta_u.norm_squared()).sqrt(),
        })
    }
}
