//! What the controller believes: the calibration errors of the Monte Carlo
//! (scaled unit draws) and of Section 4.

use nalgebra::{Rotation3, Unit, Vector3};
use rand::RngExt;
use rand_pcg::Pcg64Mcg;

use super::EyeInHandSweepError;
use super::scene::{EyeInHandScene, unit_vector};
use crate::camera::PinholeCamera;
use crate::camera::calibration::{Believed, HandEyeMiscalibration};

/// What the controller believes.
#[derive(Clone, Debug)]
pub struct BelievedCalibration {
    /// Believed intrinsics and believed `effector_from_camera`.
    pub believed: Believed<PinholeCamera>,
    /// Ẑ*/Z*: the believed reference depths over the true ones.
    pub depth_scale: f64,
}

/// How a level scales a trial's unit draw into calibration errors.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ErrorMagnitude {
    /// The stated magnitudes exactly, with the draw's random signs, axis
    /// and direction: at level s, 60·s % on each intrinsic, a 30·s °
    /// hand-eye rotation, 20·s cm of hand-eye translation, 30·s % on the
    /// reference depth.
    #[default]
    Exact,
    /// Each magnitude drawn uniformly up to the stated one (the draw's
    /// fractions and uniform relative errors).
    UpTo,
}

serde_names!(ErrorMagnitude);

/// The unit-scale random draw of one trial's calibration error (scaled by
/// the level, module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrationDraw {
    /// Relative errors of fx, fy, cx, cy in [−1, 1].
    pub intrinsics: [f64; 4],
    /// Hand-eye rotation axis (camera frame) and angle fraction in [0, 1].
    pub rotation_axis: Vector3<f64>,
    /// Fraction of the maximum hand-eye rotation.
    pub rotation_fraction: f64,
    /// Hand-eye translation direction (effector frame).
    pub translation_direction: Vector3<f64>,
    /// Fraction of the maximum hand-eye translation.
    pub translation_fraction: f64,
    /// Relative error of the reference depth in [−1, 1].
    pub depth: f64,
}

impl CalibrationDraw {
    /// A draw from `rng`.
    pub fn sample(rng: &mut Pcg64Mcg) -> Self {
        Self {
            intrinsics: [(); 4].map(|_| rng.random_range(-1.0..=1.0)),
            rotation_axis: unit_vector(rng),
            rotation_fraction: rng.random_range(0.0..=1.0),
            translation_direction: unit_vector(rng),
            translation_fraction: rng.random_range(0.0..=1.0),
            depth: rng.random_range(-1.0..=1.0),
        }
    }

    /// The same draw with the stated magnitudes exactly: every relative
    /// error ±1 with the draw's sign, both hand-eye fractions 1.
    pub fn exact(&self) -> Self {
        let sign = |x: f64| if x < 0.0 { -1.0 } else { 1.0 };
        Self {
            intrinsics: self.intrinsics.map(sign),
            rotation_fraction: 1.0,
            translation_fraction: 1.0,
            depth: sign(self.depth),
            ..*self
        }
    }

    /// The calibration at `level` s: intrinsics ±60 s %, hand-eye 30 s °
    /// and 20 s cm, reference depth ±30 s %, exactly or drawn up to those
    /// magnitudes (`magnitude`).
    pub fn at_level(
        &self,
        scene: &EyeInHandScene,
        level: f64,
        magnitude: ErrorMagnitude,
    ) -> Result<BelievedCalibration, EyeInHandSweepError> {
        let draw = match magnitude {
            ErrorMagnitude::Exact => self.exact(),
            ErrorMagnitude::UpTo => *self,
        };
        let intrinsics = scene.mounted.intrinsics();
        let errors = HandEyeMiscalibration {
            fx: 0.6 * level * draw.intrinsics[0],
            fy: 0.6 * level * draw.intrinsics[1],
            du_px: 0.6 * level * draw.intrinsics[2] * intrinsics.cx,
            dv_px: 0.6 * level * draw.intrinsics[3] * intrinsics.cy,
            rotation: Rotation3::from_axis_angle(
                &Unit::new_normalize(draw.rotation_axis),
                (30.0 * level * draw.rotation_fraction).to_radians(),
            ),
            translation_m: draw.translation_direction * 0.2 * level * draw.translation_fraction,
        };
        Ok(BelievedCalibration {
            believed: errors.believe_mounted(&scene.mounted)?,
            depth_scale: 1.0 + 0.3 * level * draw.depth,
        })
    }
}

/// The calibration error of Section 4: fx +50 %, fy −40 %, cx +50 %,
/// cy −40 %, hand-eye rotation 20° about (1, 1, 1)/√3, translation 20 cm
/// along (1, −1, 1)/√3, reference depth +20 %.
pub fn section4_calibration(
    scene: &EyeInHandScene,
) -> Result<BelievedCalibration, EyeInHandSweepError> {
    let intrinsics = scene.mounted.intrinsics();
    let errors = HandEyeMiscalibration {
        fx: 0.5,
        fy: -0.4,
        du_px: 0.5 * intrinsics.cx,
        dv_px: -0.4 * intrinsics.cy,
        rotation: Rotation3::from_axis_angle(
            &Unit::new_normalize(Vector3::new(1.0, 1.0, 1.0)),
            20f64.to_radians(),
        ),
        translation_m: Vector3::new(1.0, -1.0, 1.0).normalize() * 0.2,
    };
    Ok(BelievedCalibration {
        believed: errors.believe_mounted(&scene.mounted)?,
        depth_scale: 1.2,
    })
}
