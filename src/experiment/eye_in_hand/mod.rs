//! The eye-in-hand reproduction of Malis's Section 4: a kinematic plant, the
//! paper's scenario, and the Monte-Carlo sweep over calibration errors.
//!
//! **World.** The world frame is the REFERENCE camera frame F* (z forward,
//! x right, y down): the desired TRUE camera pose is the identity, and the
//! object is 16 points in a box about 1 m in front of it. The desired
//! end-effector pose follows from the true hand-eye.
//!
//! **Kinematic plant** ([`PosePlant`]): the end-effector integrates its
//! commanded twist (end-effector frame) exactly on SE(3) over each fixed
//! step dt: `world_from_effector ← world_from_effector · exp(dt v_e)` (the
//! twist is held constant over the step). The TRUE camera (true intrinsics,
//! true hand-eye) projects the points; the laws see those pixels, the
//! believed camera and the believed reference depth, nothing else. A run
//! ends early when a point is within 1 cm of the camera plane or behind it
//! (no image), when the law halts, or when the error explodes.
//!
//! **Success**: pose error of the true camera under 1 mm and 0.1° at
//! t_max = 40 s. To save time a run stops as soon as the error is below a
//! hundredth of both thresholds (10 µm and 0.001°) with the task shrinking;
//! `early_exit = false` integrates every run to the end. Visibility is
//! reported separately: all points in front of the camera at every step,
//! and all inside the 640×480 image at every step (the kinematic mode
//! keeps measuring points outside the image, as an infinite sensor would).
//!
//! **Calibration errors at level s** ([`CalibrationDraw`]): each intrinsic
//! parameter (fx, fy, cx, cy) off by a uniform relative error in
//! ±60·s %, the hand-eye rotation off by a uniform angle in [0, 30·s]°
//! about a uniform random axis, its translation off by a uniform length in
//! [0, 20·s] cm in a uniform random direction, and the believed reference
//! depth off by a uniform relative error in ±30·s %. The unit draws are the
//! same at every level (common random numbers), so level 0 is the perfect
//! calibration of the same trials.

mod calibration;
pub mod figure;
mod plant;
pub mod report;
mod run;
mod scene;
mod sweep;

pub mod cases;

pub use calibration::{BelievedCalibration, CalibrationDraw, ErrorMagnitude, section4_calibration};
pub use plant::{PosePlant, exp_twist};
pub use run::{
    EyeInHandOutcome, RunResult, SUCCESS_ROTATION_RAD, SUCCESS_TRANSLATION_M, TrajectorySample,
    simulate,
};
pub use scene::EyeInHandScene;
pub use sweep::{
    DeltaRow, EyeInHandRecord, EyeInHandSweep, EyeInHandSweepParams, RunTally, SweepCounts,
    SweepRow, TallyOutcome,
};

use crate::camera::CameraError;

/// Why a scenario or sweep could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum EyeInHandSweepError {
    /// A camera could not be built.
    #[error("invalid camera: {0}")]
    Camera(#[from] CameraError),
    /// No acceptable initial pose was found.
    #[error("no initial pose with every point in view after {0} draws")]
    NoInitialPose(usize),
    /// The journal could not be written.
    #[error(transparent)]
    Journal(#[from] crate::experiment::shard::JournalError),
    /// A Section 4 run's files could not be written into the folder.
    #[error("--out {}: {source}", .dir.display())]
    Output {
        /// The folder.
        dir: std::path::PathBuf,
        /// Why.
        source: crate::output::OutputError,
    },
}
