//! Where the experiment happens: the true rig, the target and the start
//! ball.

use nalgebra::{Point3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

use crate::camera::calibration::Believed;
use crate::camera::stereo::StereoRig;
use crate::camera::{CameraError, Intrinsics};
use crate::servo::StereoBelief;
use crate::servo::kim::{KimController, KimLaw, KimSetupError};

/// The set-up of the experiment: the true rig, the target, where
/// trajectories start and what counts as converged (not the loop's
/// [`crate::runtime::task::StereoTask`], which runs a law on rendered images).
#[derive(Clone, Copy, Debug)]
pub struct StereoSetup {
    /// The TRUE cameras: they produce the images and judge visibility.
    pub rig: StereoRig,
    /// The target point, world frame.
    pub target: Point3<f64>,
    /// Initial positions are uniform in the ball of this radius about the
    /// target, metres.
    pub start_radius_m: f64,
    /// Converged means within this distance of the target at the end, m.
    pub tolerance_m: f64,
}

impl StereoSetup {
    /// `law` on the `believed` rig as the kinematic sweeps run it: θ_d is
    /// the TRUE image of the target and the gain is normalised on the true
    /// rig ([`KimController::normalised`]).
    pub fn controller(
        &self,
        law: KimLaw,
        believed: Believed<StereoRig>,
    ) -> Result<KimController, KimSetupError> {
        KimController::normalised(
            law,
            &StereoBelief {
                rig: believed,
                nominal: Believed::assume_exact(self.rig),
            },
            self.rig.project(&self.target),
            1.0,
        )
    }

    /// Section V: cameras 1 m apart, target midway and 2.5 m in front of
    /// the baseline, starts within 1 m, tolerance 1 cm. `focal_px` is
    /// free: with normalised gains the results do not depend on it.
    pub fn kim_section_v(focal_px: f64) -> Result<Self, CameraError> {
        let intrinsics = Intrinsics::centred(focal_px, 640, 480)?;
        Ok(Self {
            rig: StereoRig::kim_section_v(Point3::origin(), 1.0, intrinsics)?,
            target: StereoRig::kim_target(Point3::origin(), 2.5),
            start_radius_m: 1.0,
            tolerance_m: 0.01,
        })
    }

    /// `count` points uniform in the start ball, from `seed` (rejection
    /// sampling from the enclosing cube, so the stream is reproducible).
    pub fn sample_starts(&self, count: usize, seed: u64) -> Vec<Point3<f64>> {
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let mut starts = Vec::with_capacity(count);
        while starts.len() < count {
            let offset = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            if offset.norm_squared() <= 1.0 {
                starts.push(self.target + offset * self.start_radius_m);
            }
        }
        starts
    }
}
