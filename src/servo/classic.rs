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
//!   features and depths (Ẑᵢ = ρ̂ᵢ Ẑᵢ*, ρ̂ the estimated depth ratios,
//!   [`MotionEstimate`]), at
//!   the desired features and believed reference depths, or the mean of
//!   the two matrices.
//! - **PBVS**: e = (position of the camera in the reference frame, θu of
//!   `reference_from_camera`), v_c = −λ (R̂ p, θu), so the camera centre
//!   moves on a straight line. The pose comes from the motion estimate
//!   (R̂ and the depth ratio of the reference point, [`MotionEstimate`]) and the believed
//!   reference depth: t̂ = Ẑ m̂ − Ẑ* R̂ m̂*, hence R̂ p = −t̂.

// `!(x > 0.0)` is deliberate throughout: it is also true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use nalgebra::{Matrix6, Vector3, Vector6};
use thiserror::Error;

use std::borrow::Cow;

use serde::{Deserialize, Serialize};

use super::malis::{Measurement, MotionEstimate, effector_twist, measure_features};
use super::{
    EyeInHandBelief, EyeInHandFeatures, LawClock, LawCommand, LawHalt, SavedState, ServoLaw,
    TwistFrame,
};
use crate::geometry::Twist;

/// Where IBVS evaluates its interaction matrix.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum IbvsDepth {
    /// L(s, Ẑ): current features, current estimated depths.
    Current,
    /// L(s*, Ẑ*): desired features, believed reference depths (constant).
    Desired,
    /// ½ (L(s, Ẑ) + L(s*, Ẑ*)).
    Mean,
}

serde_names!(IbvsDepth);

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

/// The 2×6 rows of a point's interaction matrix L (ṡ = L v_c, v_c the
/// camera twist in the camera frame), at normalised (x, y) and depth Z.
pub fn interaction_rows(x: f64, y: f64, z: f64) -> [Vector6<f64>; 2] {
    let inv_z = 1.0 / z;
    [
        Vector6::new(-inv_z, 0.0, x * inv_z, x * y, -(1.0 + x * x), y),
        Vector6::new(0.0, -inv_z, y * inv_z, 1.0 + y * y, -x * y, -x),
    ]
}

/// The end-effector twist of a camera twist, through the BELIEVED hand-eye
/// (v_e = Ŵ⁻¹ v_c), or why it is not a command.
fn effector_command(camera: &Twist, believed: &EyeInHandBelief) -> Result<Twist, ClassicHalt> {
    let twist = effector_twist(&believed.camera.world_from_camera().inverse(), camera);
    if twist.is_finite() {
        Ok(twist)
    } else {
        Err(ClassicHalt::NotFinite)
    }
}

/// IBVS on every measured point.
#[derive(Clone, Copy, Debug)]
pub struct IbvsServo {
    gain: f64,
    depth: IbvsDepth,
    motion_estimate: MotionEstimate,
}

impl IbvsServo {
    /// IBVS with gain λ (s⁻¹), the interaction matrix at `depth`.
    pub fn new(gain: f64, depth: IbvsDepth) -> Self {
        Self {
            gain,
            depth,
            motion_estimate: MotionEstimate::default(),
        }
    }

    /// The same law with its current depths from `motion_estimate`.
    pub fn with_motion_estimate(mut self, motion_estimate: MotionEstimate) -> Self {
        self.motion_estimate = motion_estimate;
        self
    }

    /// The end-effector twist for a measurement of the points
    /// `ids`, with the BELIEVED camera and reference depths: v_c = −λ L̂⁺ e
    /// by the normal equations of the 2n×6 system, and the stacked error e.
    pub fn twist(
        &self,
        measurement: &Measurement,
        ids: &[usize],
        believed: &EyeInHandBelief,
    ) -> Result<(Twist, Vec<f64>), ClassicHalt> {
        let n = ids.len();
        if measurement.current_normalised.len() != n {
            return Err(ClassicHalt::PointCount {
                expected: n,
                got: measurement.current_normalised.len(),
            });
        }
        let mut normal = Matrix6::zeros();
        let mut rhs = Vector6::zeros();
        let mut stacked_error = Vec::with_capacity(2 * n);
        for (i, &id) in ids.iter().enumerate() {
            let m = measurement.current_normalised[i];
            let m_star = measurement.reference_normalised[i];
            let z_star = *believed
                .reference_depths_m
                .get(id)
                .ok_or(ClassicHalt::PointCount {
                    expected: believed.reference_depths_m.len(),
                    got: id + 1,
                })?;
            let z = measurement.depth_ratios[i] * z_star;
            let error = [m.x - m_star.x, m.y - m_star.y];
            stacked_error.extend(error);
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
        Ok((effector_command(&camera, believed)?, stacked_error))
    }
}

impl ServoLaw for IbvsServo {
    type Features = EyeInHandFeatures;
    type Belief = EyeInHandBelief;

    fn save(&self) -> Option<SavedState> {
        Some(SavedState::new(*self))
    }

    fn restore(&mut self, saved: &SavedState) -> bool {
        saved.copy_into(self)
    }

    fn name(&self) -> Cow<'static, str> {
        Cow::Borrowed("ibvs")
    }

    fn command(
        &mut self,
        features: &EyeInHandFeatures,
        believed: &EyeInHandBelief,
        _clock: LawClock,
    ) -> Result<LawCommand, LawHalt> {
        let measurement = measure_features(features, believed, self.motion_estimate)?;
        let (twist, error) = self.twist(&measurement, &features.ids, believed)?;
        Ok(LawCommand::new(twist, TwistFrame::EffectorAtOrigin, error))
    }
}

/// PBVS on the two-view pose.
#[derive(Clone, Copy, Debug)]
pub struct PbvsServo {
    gain: f64,
    reference_point: usize,
    motion_estimate: MotionEstimate,
}

impl PbvsServo {
    /// PBVS with gain λ (s⁻¹), the scale of the two-view translation fixed
    /// by the believed reference depth Ẑ* of object point `reference_point`.
    pub fn new(gain: f64, reference_point: usize) -> Self {
        Self {
            gain,
            reference_point,
            motion_estimate: MotionEstimate::default(),
        }
    }

    /// The same law with its pose from `motion_estimate`.
    pub fn with_motion_estimate(mut self, motion_estimate: MotionEstimate) -> Self {
        self.motion_estimate = motion_estimate;
        self
    }

    /// The estimated t of `camera_from_reference`: Ẑ m̂ − Ẑ* R̂ m̂*, with the
    /// reference point at `index` of the measurement and Ẑ* = `z_star`.
    pub fn translation(
        measurement: &Measurement,
        index: usize,
        z_star: f64,
    ) -> Result<Vector3<f64>, ClassicHalt> {
        let count = measurement.depth_ratios.len();
        if index >= count {
            return Err(ClassicHalt::PointCount {
                expected: index + 1,
                got: count,
            });
        }
        let z = measurement.depth_ratios[index] * z_star;
        if !(z > 0.0) {
            return Err(ClassicHalt::BadDepth(z));
        }
        Ok(z * measurement.current_normalised[index]
            - z_star * (measurement.rotation * measurement.reference_normalised[index]))
    }

    /// The end-effector twist and the pose error (t̂, θu) for a measurement
    /// with the reference point at `index`.
    pub fn twist(
        &self,
        measurement: &Measurement,
        index: usize,
        believed: &EyeInHandBelief,
    ) -> Result<(Twist, Vec<f64>), ClassicHalt> {
        let z_star = *believed
            .reference_depths_m
            .get(self.reference_point)
            .ok_or(ClassicHalt::PointCount {
                expected: believed.reference_depths_m.len(),
                got: self.reference_point + 1,
            })?;
        let t = Self::translation(measurement, index, z_star)?;
        let theta_u = measurement.e_omega();
        // ṗ = R_rc v_c with p = −R̂ᵀ t̂: v_c = −λ R̂ p = λ t̂.
        let camera = Twist {
            linear: self.gain * t,
            angular: -self.gain * theta_u,
        };
        let error = t.iter().chain(theta_u.iter()).copied().collect();
        Ok((effector_command(&camera, believed)?, error))
    }
}

impl ServoLaw for PbvsServo {
    type Features = EyeInHandFeatures;
    type Belief = EyeInHandBelief;

    fn save(&self) -> Option<SavedState> {
        Some(SavedState::new(*self))
    }

    fn restore(&mut self, saved: &SavedState) -> bool {
        saved.copy_into(self)
    }

    fn name(&self) -> Cow<'static, str> {
        Cow::Borrowed("pbvs")
    }

    fn command(
        &mut self,
        features: &EyeInHandFeatures,
        believed: &EyeInHandBelief,
        _clock: LawClock,
    ) -> Result<LawCommand, LawHalt> {
        let index = features.require(self.reference_point)?;
        let measurement = measure_features(features, believed, self.motion_estimate)?;
        let (twist, error) = self.twist(&measurement, index, believed)?;
        Ok(LawCommand::new(twist, TwistFrame::EffectorAtOrigin, error))
    }
}
