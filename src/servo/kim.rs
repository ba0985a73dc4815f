//! Kim's stereo image-based laws for positioning a gripper point seen by two
//! fixed cameras (D. M. Kim, *An image-based stereo visual servoing
//! algorithm robust to the camera extrinsic parameters*).
//!
//! The visual error is θₑ = θ_d − θ (Section III), with θ the measured
//! stereo image of the gripper point and θ_d that of the target; the plant is
//! ṙ = u with u the gripper point's velocity in the world frame, so that
//! θ̇ₑ = −Dg(r) u (eq. 8). All four laws have the form u = M(θ) θₑ with a
//! 3×4 gain matrix M built from the BELIEVED rig:
//!
//! | law | M(θ) | equation |
//! |---|---|---|
//! | global Newton | k · Dĝ(ĝ†(θ))† | (9) at the triangulated position |
//! | global gradient | k · Dĝ(ĝ†(θ))ᵀ | (10) at the triangulated position |
//! | local Newton | −k · Â(θ_d)† | (11) with K = k I |
//! | local gradient | −k · Â(θ_d)ᵀ | (12) with K = k I |
//!
//! Signs: by Property 1, Dg = −Γ⁻¹A, so −A† and −Aᵀ point the same way as
//! Dg† and Dgᵀ; every law converges in the ideal case (tested).
//!
//! Gains: [`KimController::new`] sets the scalar k so that, in the believed
//! rig taken as exact, the closed loop linearised at the target has its
//! slowest eigenvalue at −1 s⁻¹ ([`normalised_gain`]). For the symmetric
//! rig of Section V this gives k = 1 for global Newton (its linearisation is
//! −k I), k = Z for local Newton (−k A†Γ⁻¹A = −(k/Z) I when both depths equal
//! Z), and k = 1/λ_min(DgᵀDg) and 1/λ_min(AᵀΓ⁻¹A) for the two gradient laws,
//! whose other directions are then faster.

use std::borrow::Cow;

use nalgebra::{Matrix3, Matrix3x4, Matrix4x3, Vector3};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::{
    LawClock, LawCommand, LawHalt, SavedState, ServoLaw, StereoBelief, StereoFeatures, TwistFrame,
};
use crate::camera::calibration::Believed;
use crate::camera::stereo::{StereoImage, StereoRig};
use crate::geometry::{Twist, slowest_decay_rate, solve_normal_equations};

/// One of Kim's four laws.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum KimLaw {
    /// Eq. (9): Newton–Raphson at the triangulated position.
    GlobalNewton,
    /// Eq. (10): gradient descent at the triangulated position.
    GlobalGradient,
    /// Eq. (11): u = −A†(θ_d) K θₑ.
    LocalNewton,
    /// Eq. (12): u = −Aᵀ(θ_d) K θₑ.
    LocalGradient,
}

impl KimLaw {
    /// All four, in the paper's order.
    pub const ALL: [KimLaw; 4] = [
        KimLaw::GlobalNewton,
        KimLaw::GlobalGradient,
        KimLaw::LocalNewton,
        KimLaw::LocalGradient,
    ];

    /// Whether the law evaluates its gain at the current (triangulated)
    /// position, as (9) and (10) do, rather than at the target.
    pub fn is_global(self) -> bool {
        matches!(self, KimLaw::GlobalNewton | KimLaw::GlobalGradient)
    }
}

serde_names!(KimLaw);

/// Why a law produced no command.
#[derive(Debug, Error, Clone, Copy, PartialEq)]
pub enum KimHalt {
    /// The believed rays through the two image points are parallel, so the
    /// triangulation g† (eq. 4) the global laws need does not exist.
    #[error("the believed rays are parallel: the point cannot be triangulated")]
    DegenerateTriangulation,
    /// The believed image Jacobian lost rank (the point is on the believed
    /// baseline), so its generalised inverse does not exist.
    #[error("the believed image Jacobian is singular")]
    SingularJacobian,
    /// The command is not a finite number (the believed depth vanished).
    #[error("the command is not finite")]
    NotFinite,
}

/// Why a controller could not be built.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum KimSetupError {
    /// The target's image cannot be triangulated with the believed rig.
    #[error("the target image cannot be triangulated with the believed rig")]
    UntriangulableTarget,
    /// The linearised ideal loop has no decay (a singular rig at the target).
    #[error("the believed rig gives a closed loop with no decay at the target (rate {rate})")]
    NoDecay {
        /// The slowest decay rate found, s⁻¹.
        rate: f64,
    },
}

/// A Kim law bound to a believed rig and a target image, with its gain.
#[derive(Clone, Debug)]
pub struct KimController {
    law: KimLaw,
    gain: f64,
    rig: Believed<StereoRig>,
    target_image: StereoImage,
    /// M(θ_d) for the local laws, which never change it; for the global
    /// laws, M at the target (used for linearisation only).
    gain_matrix_at_target: Matrix3x4<f64>,
}

impl KimController {
    /// The controller with its gain normalised so that the ideal
    /// linearised loop decays at 1 s⁻¹ at its slowest ([`normalised_gain`]).
    pub fn new(
        law: KimLaw,
        rig: Believed<StereoRig>,
        target_image: StereoImage,
    ) -> Result<Self, KimSetupError> {
        let gain = normalised_gain(law, &rig, &target_image)?;
        Self::with_gain(law, rig, target_image, gain)
    }

    /// The controller for `target_image` with its gain normalised on the
    /// `nominal` pair (the rig as designed, so the gain does not change
    /// with the calibration error) and scaled by `gain_scale`: the one
    /// constructor of the loop, `sweep stereo` and the physics sweep.
    pub fn normalised(
        law: KimLaw,
        believed: &StereoBelief,
        target_image: StereoImage,
        gain_scale: f64,
    ) -> Result<Self, KimSetupError> {
        let gain = normalised_gain(law, &believed.nominal, &target_image)?;
        Self::with_gain(law, believed.rig, target_image, gain * gain_scale)
    }

    /// The controller with an explicit scalar gain k (K = k I).
    pub fn with_gain(
        law: KimLaw,
        rig: Believed<StereoRig>,
        target_image: StereoImage,
        gain: f64,
    ) -> Result<Self, KimSetupError> {
        let gain_matrix_at_target = unit_gain_matrix(law, &rig, &target_image, &target_image)
            .map_err(|_| KimSetupError::UntriangulableTarget)?
            * gain;
        Ok(Self {
            law,
            gain,
            rig,
            target_image,
            gain_matrix_at_target,
        })
    }

    /// The law.
    pub fn law(&self) -> KimLaw {
        self.law
    }

    /// The scalar gain k, in the law's own units.
    pub fn gain(&self) -> f64 {
        self.gain
    }

    /// The target image θ_d.
    pub fn target_image(&self) -> &StereoImage {
        &self.target_image
    }

    /// The believed rig the law triangulates with.
    pub fn believed_rig(&self) -> &Believed<StereoRig> {
        &self.rig
    }

    /// M(θ_d) including the gain: the gain matrix of the local laws, and
    /// the global laws' at the target.
    pub fn gain_matrix_at_target(&self) -> &Matrix3x4<f64> {
        &self.gain_matrix_at_target
    }

    /// The gripper point's commanded velocity in the world frame, m/s, for
    /// the measured stereo image θ: u = M(θ) θₑ with θₑ = θ_d − θ. The global
    /// laws apply M(θ) without forming it (same result as the module
    /// table's M, faster).
    #[inline]
    pub fn command(&self, image: &StereoImage) -> Result<Vector3<f64>, KimHalt> {
        let error = self.target_image - image;
        let velocity_in_world = match self.law {
            KimLaw::GlobalNewton => {
                let dg = self.believed_jacobian_at(image)?;
                solve_normal_equations(&dg, &error).ok_or(KimHalt::SingularJacobian)? * self.gain
            }
            KimLaw::GlobalGradient => self.believed_jacobian_at(image)?.tr_mul(&error) * self.gain,
            KimLaw::LocalNewton | KimLaw::LocalGradient => self.gain_matrix_at_target * error,
        };
        if velocity_in_world.iter().all(|x| x.is_finite()) {
            Ok(velocity_in_world)
        } else {
            Err(KimHalt::NotFinite)
        }
    }

    /// Dĝ(ĝ†(θ)): the believed image Jacobian at the believed triangulated
    /// position, as the global laws (9) and (10) evaluate it.
    #[inline]
    fn believed_jacobian_at(&self, image: &StereoImage) -> Result<Matrix4x3<f64>, KimHalt> {
        self.rig
            .triangulate(image)
            .map(|position| self.rig.jacobian(&position))
            .ok_or(KimHalt::DegenerateTriangulation)
    }

    /// M(θ) including the gain (see the module table): u = M(θ) θₑ.
    pub fn gain_matrix(&self, image: &StereoImage) -> Result<Matrix3x4<f64>, KimHalt> {
        Ok(unit_gain_matrix(self.law, &self.rig, &self.target_image, image)? * self.gain)
    }

    /// The Jacobian ∂u/∂r of the closed loop ṙ = u(g(r)) at the target,
    /// given the plant's true image Jacobian Dg(r_d): −M(θ_d) Dg(r_d). The
    /// loop is locally exponentially stable iff its eigenvalues have
    /// negative real parts.
    pub fn closed_loop_jacobian(&self, plant_image_jacobian: &Matrix4x3<f64>) -> Matrix3<f64> {
        -self.gain_matrix_at_target * plant_image_jacobian
    }
}

/// The scalar gain that makes the loop, linearised at the target in the
/// believed rig taken as exact, decay at 1 s⁻¹ in its slowest direction.
/// Computed numerically from the eigenvalues of −M(θ_d) Dĝ(ĝ†(θ_d)).
pub fn normalised_gain(
    law: KimLaw,
    rig: &Believed<StereoRig>,
    target_image: &StereoImage,
) -> Result<f64, KimSetupError> {
    let believed_target = rig
        .triangulate(target_image)
        .ok_or(KimSetupError::UntriangulableTarget)?;
    let unit_gain = unit_gain_matrix(law, rig, target_image, target_image)
        .map_err(|_| KimSetupError::UntriangulableTarget)?;
    let linearised = -unit_gain * rig.jacobian(&believed_target);
    let rate = slowest_decay_rate(&linearised);
    if rate > 0.0 && rate.is_finite() {
        Ok(1.0 / rate)
    } else {
        Err(KimSetupError::NoDecay { rate })
    }
}

/// M(θ) with k = 1: the matrix mapping θₑ to u (see the module table).
#[inline]
fn unit_gain_matrix(
    law: KimLaw,
    rig: &StereoRig,
    target_image: &StereoImage,
    image: &StereoImage,
) -> Result<Matrix3x4<f64>, KimHalt> {
    match law {
        KimLaw::GlobalNewton | KimLaw::GlobalGradient => {
            let position = rig
                .triangulate(image)
                .ok_or(KimHalt::DegenerateTriangulation)?;
            let dg = rig.jacobian(&position);
            if law == KimLaw::GlobalNewton {
                left_pseudo_inverse(&dg).ok_or(KimHalt::SingularJacobian)
            } else {
                Ok(dg.transpose())
            }
        }
        KimLaw::LocalNewton => left_pseudo_inverse(&rig.a_matrix(target_image))
            .map(|pinv| -pinv)
            .ok_or(KimHalt::SingularJacobian),
        KimLaw::LocalGradient => Ok(-rig.a_matrix(target_image).transpose()),
    }
}

/// The generalised inverse (MᵀM)⁻¹Mᵀ of a full-column-rank 4×3 matrix.
#[inline]
pub fn left_pseudo_inverse(m: &Matrix4x3<f64>) -> Option<Matrix3x4<f64>> {
    let transposed = m.transpose();
    (transposed * m)
        .try_inverse()
        .map(|inverse| inverse * transposed)
}

/// A Kim law as the loop runs it: the controller is built from the first
/// measured target image θ_d and the belief ([`KimController::normalised`])
/// and rebuilt if either changes (the loop's calibration errors can change
/// while it runs: `Loop::set_calibration_errors`).
#[derive(Clone, Debug)]
pub struct KimServo {
    law: KimLaw,
    gain_scale: f64,
    controller: Option<KimController>,
}

impl KimServo {
    /// `law` with its normalised gain times `gain_scale`.
    pub fn new(law: KimLaw, gain_scale: f64) -> Self {
        Self {
            law,
            gain_scale,
            controller: None,
        }
    }
}

impl ServoLaw for KimServo {
    type Features = StereoFeatures;
    type Belief = StereoBelief;

    fn save(&self) -> Option<SavedState> {
        Some(SavedState::new(self.clone()))
    }

    fn restore(&mut self, saved: &SavedState) -> bool {
        saved.copy_into(self)
    }

    fn name(&self) -> Cow<'static, str> {
        Cow::Owned(self.law.to_string())
    }

    fn command(
        &mut self,
        features: &StereoFeatures,
        believed: &StereoBelief,
        _clock: LawClock,
    ) -> Result<LawCommand, LawHalt> {
        let controller = match &mut self.controller {
            Some(built)
                if *built.target_image() == features.target
                    && *built.believed_rig() == believed.rig =>
            {
                built
            }
            slot => slot.insert(KimController::normalised(
                self.law,
                believed,
                features.target,
                self.gain_scale,
            )?),
        };
        let velocity_in_world = controller.command(&features.image)?;
        let error = features.target - features.image;
        Ok(LawCommand {
            twist: super::FramedTwist {
                twist: Twist::linear(velocity_in_world),
                frame: TwistFrame::WorldAtToolPoint,
            },
            task_error: nalgebra::DVector::from_column_slice(error.as_slice()),
            note: Cow::Borrowed(""),
        })
    }
}
