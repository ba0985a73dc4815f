//! The law interface: features and what the law believes in, a framed
//! twist out.
//!
//! A law is anything that implements [`ServoLaw`]: the built-in ones
//! ([`KimServo`](super::kim::KimServo), [`MalisServo`](super::malis::MalisServo),
//! [`IbvsServo`](super::classic::IbvsServo), [`PbvsServo`](super::classic::PbvsServo))
//! and a user's own, written outside the crate. A law names the features it
//! reads and the beliefs it needs as associated types, so a task can only
//! be given a law of its own kind (checked by the compiler, not at run time):
//!
//! | features | belief | tasks | built-in laws |
//! |---|---|---|---|
//! | [`StereoFeatures`] (θ, θ_d) | [`StereoBelief`] (the believed pair) | the stereo task, `sweep stereo` | Kim (9)–(12) |
//! | [`EyeInHandFeatures`] (p, p*) | [`EyeInHandBelief`] (intrinsics, hand-eye, Ẑ*) | the eye-in-hand task, `sweep eye-in-hand` | Malis (18)+(22)/(26), (24)-(25); IBVS; PBVS |
//!
//! The belief is handed to every call rather than stored in the law: it is
//! what the task believes about its cameras (true plus the injected
//! calibration error, [`Believed`]), never the truth.
//!
//! ```
//! use servocell::geometry::Twist;
//! use servocell::servo::{
//!     EyeInHandBelief, LawClock, LawCommand, LawHalt, EyeInHandFeatures, ServoLaw, TwistFrame,
//! };
//!
//! /// Moves the camera along its optical axis until the mean image point
//! /// spread matches the reference's (a toy law: the pattern of any law).
//! struct ZoomOnly {
//!     gain: f64,
//! }
//!
//! impl ServoLaw for ZoomOnly {
//!     type Features = EyeInHandFeatures;
//!     type Belief = EyeInHandBelief;
//!
//!     fn command(
//!         &mut self,
//!         features: &EyeInHandFeatures,
//!         believed: &EyeInHandBelief,
//!         _clock: LawClock,
//!     ) -> Result<LawCommand, LawHalt> {
//!         let spread = |points: &[nalgebra::Vector2<f64>]| {
//!             let n = points.len().max(1) as f64;
//!             let mean = points.iter().sum::<nalgebra::Vector2<f64>>() / n;
//!             points.iter().map(|p| (p - mean).norm()).sum::<f64>() / n
//!         };
//!         let error = spread(&features.reference_px) - spread(&features.current_px);
//!         // The camera's optical axis in the end-effector frame, from the
//!         // BELIEVED hand-eye.
//!         let axis = believed.camera.world_from_camera().rotation * nalgebra::Vector3::z();
//!         Ok(LawCommand::new(
//!             Twist::linear(axis * (self.gain * error)),
//!             TwistFrame::EffectorAtOrigin,
//!             vec![error],
//!         ))
//!     }
//! }
//! # let _law: Box<servocell::servo::EyeInHandServoLaw> = Box::new(ZoomOnly { gain: 1e-3 });
//! ```

use std::any::Any;
use std::borrow::Cow;
use std::sync::Arc;

use nalgebra::{DVector, Vector2};
use thiserror::Error;

use super::classic::ClassicHalt;
use super::kim::{KimHalt, KimSetupError};
use super::malis::MalisHalt;
use crate::camera::PinholeCamera;
use crate::camera::calibration::Believed;
use crate::camera::stereo::{StereoImage, StereoRig};
use crate::geometry::Twist;

/// A servo law: one command per measurement.
///
/// `command` is called once per control cycle with the features measured in
/// that cycle; a law may keep state between calls (a latched gain, a
/// planned path and its clock).
pub trait ServoLaw: Send {
    /// What the law reads from the images.
    type Features: ?Sized;
    /// What the law believes about the cameras.
    type Belief: ?Sized;

    /// The law's name in logs and summaries (by default its type's name).
    fn name(&self) -> Cow<'static, str> {
        let full = std::any::type_name::<Self>();
        Cow::Borrowed(full.rsplit("::").next().unwrap_or(full))
    }

    /// The command for `features`, using only `believed` cameras, at
    /// `clock`; or why there is none.
    fn command(
        &mut self,
        features: &Self::Features,
        believed: &Self::Belief,
        clock: LawClock,
    ) -> Result<LawCommand, LawHalt>;

    /// A copy of what the law keeps between calls (a latched gain, a
    /// planned path and its clock), for [`ServoLaw::restore`]: what
    /// [`crate::runtime::Loop::save`] keeps of the law. `None`, the
    /// default, says the law cannot be saved, and a loop running it cannot
    /// be either. A law that keeps nothing returns `Some(SavedState::new(()))`;
    /// a law that is `Clone` returns `Some(SavedState::new(self.clone()))`.
    fn save(&self) -> Option<SavedState> {
        None
    }

    /// Puts back what [`ServoLaw::save`] copied, so that the next calls
    /// command as they did after the save. `false` (the default) when
    /// `saved` is not this law's: nothing changes. A `Clone` law's is
    /// `saved.copy_into(self)`.
    fn restore(&mut self, saved: &SavedState) -> bool {
        let _ = saved;
        false
    }
}

/// A copy of a part's state (a law's, a task's): what its `save` method
/// returns and its `restore` method takes. It is opaque: only the part that
/// saved it reads it back.
pub struct SavedState(Box<dyn Any + Send + Sync>);

impl SavedState {
    /// The state `state`.
    pub fn new<T: Any + Send + Sync>(state: T) -> Self {
        Self(Box::new(state))
    }

    /// The state, if it is a `T`.
    pub fn get<T: Any>(&self) -> Option<&T> {
        self.0.downcast_ref()
    }

    /// Copies the state into `target` if it is a `T`; `false`, and nothing
    /// changes, if it is not.
    pub fn copy_into<T: Any + Clone>(&self, target: &mut T) -> bool {
        self.get::<T>()
            .map(|saved| *target = saved.clone())
            .is_some()
    }
}

impl std::fmt::Debug for SavedState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SavedState")
    }
}

/// A stereo law behind a pointer: what the stereo task runs.
pub type StereoServoLaw = dyn ServoLaw<Features = StereoFeatures, Belief = StereoBelief>;
/// An eye-in-hand point law behind a pointer: what the eye-in-hand task runs.
pub type EyeInHandServoLaw = dyn ServoLaw<Features = EyeInHandFeatures, Belief = EyeInHandBelief>;

/// When a law is called.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LawClock {
    /// The time the measurement was taken, s.
    pub t_s: f64,
    /// The time since the previous command, s (the control period; the
    /// first call gets the nominal period).
    pub dt_s: f64,
}

/// The axes a twist is expressed in and the point whose velocity its
/// linear part is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TwistFrame {
    /// World axes; `linear` is the velocity of the task's tool point (Kim's
    /// gripper point: the plant ṙ = u).
    WorldAtToolPoint,
    /// The end-effector link's own axes at its origin (Malis's v_e).
    EffectorAtOrigin,
}

/// A twist that names its frame and reference point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FramedTwist {
    /// (v, ω).
    pub twist: Twist,
    /// Where it is expressed.
    pub frame: TwistFrame,
}

/// One command of a law.
#[derive(Clone, Debug, PartialEq)]
pub struct LawCommand {
    /// The commanded twist.
    pub twist: FramedTwist,
    /// The law's own task function e (θₑ for Kim's laws; (e_ν, e_ω) for
    /// Malis's; the stacked point errors for IBVS; the pose error for
    /// PBVS), in the law's units.
    pub task_error: DVector<f64>,
    /// What the law did that the twist alone does not show (empty when
    /// nothing), e.g. that Malis's switching rule froze the rotation.
    pub note: Cow<'static, str>,
}

impl LawCommand {
    /// A command with no note.
    pub fn new(twist: Twist, frame: TwistFrame, task_error: Vec<f64>) -> Self {
        Self {
            twist: FramedTwist { twist, frame },
            task_error: DVector::from_vec(task_error),
            note: Cow::Borrowed(""),
        }
    }
}

/// Why a law produced no command: typed, so a caller can tell a singular
/// configuration from a failed estimate.
#[derive(Clone, Debug, Error)]
pub enum LawHalt {
    /// A Kim law halted.
    #[error(transparent)]
    Kim(#[from] KimHalt),
    /// A Kim controller could not be built for the measured target.
    #[error(transparent)]
    KimSetup(#[from] KimSetupError),
    /// A Malis law halted (or its two-view estimate failed).
    #[error(transparent)]
    Malis(#[from] MalisHalt),
    /// IBVS or PBVS halted.
    #[error(transparent)]
    Classic(#[from] ClassicHalt),
    /// The features do not hold what the law needs (e.g. its reference
    /// point was not measured).
    #[error("missing feature: {0}")]
    MissingFeature(Cow<'static, str>),
    /// A user law's own reason.
    #[error("{0}")]
    Custom(Arc<dyn std::error::Error + Send + Sync>),
}

impl LawHalt {
    /// A user law's halt from any error.
    pub fn custom(error: impl std::error::Error + Send + Sync + 'static) -> Self {
        LawHalt::Custom(Arc::new(error))
    }
}

/// Kim's features: the stereo image θ of the tool point and θ_d of the
/// target, pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StereoFeatures {
    /// θ: the tool point in both cameras.
    pub image: StereoImage,
    /// θ_d: the target in both cameras.
    pub target: StereoImage,
}

/// What a stereo law believes.
#[derive(Clone, Copy, Debug)]
pub struct StereoBelief {
    /// The BELIEVED pair (true plus the injected calibration error).
    pub rig: Believed<StereoRig>,
    /// The pair as designed (no injected error): gains are normalised on
    /// it, so that a gain is a design constant that does not change with
    /// the calibration error.
    pub nominal: Believed<StereoRig>,
}

/// Point features of one camera: the measured points and their reference
/// image, in corresponding order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EyeInHandFeatures {
    /// The object point each entry is (its index in the object model).
    pub ids: Vec<usize>,
    /// p: the current pixels.
    pub current_px: Vec<Vector2<f64>>,
    /// p*: the same points in the reference (desired) image.
    pub reference_px: Vec<Vector2<f64>>,
}

impl EyeInHandFeatures {
    /// Where object point `id` is in the lists, if it was measured.
    pub fn position_of(&self, id: usize) -> Option<usize> {
        self.ids.iter().position(|&i| i == id)
    }

    /// Where object point `id` is in the lists, or the halt of a law that
    /// needs it (a missing measurement, not a failed law).
    pub fn require(&self, id: usize) -> Result<usize, LawHalt> {
        self.position_of(id).ok_or_else(|| {
            LawHalt::MissingFeature(Cow::Owned(format!("reference marker {id} not measured")))
        })
    }
}

/// What an eye-in-hand law believes.
#[derive(Clone, Debug)]
pub struct EyeInHandBelief {
    /// The BELIEVED camera: intrinsics Â and, as its pose, the believed
    /// `effector_from_camera` (hand-eye).
    pub camera: Believed<PinholeCamera>,
    /// Ẑᵢ*: the believed depth of every object point in the reference
    /// view, m, by object index.
    pub reference_depths_m: Vec<f64>,
}
