//! True versus believed cameras, and the calibration errors that separate
//! them.
//!
//! The renderer and the plant use TRUE cameras; the servo laws only ever see
//! BELIEVED ones. A [`Believed`] value can only be made by applying
//! [`Miscalibration`]s to a true value, or by [`Believed::assume_exact`],
//! which says in the code that the believed model is the truth.

use std::fmt;
use std::ops::Deref;
use std::str::FromStr;

use nalgebra::{Rotation3, Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::stereo::StereoRig;
use super::{CameraError, PinholeCamera};

/// A camera model as the controller believes it, which may differ from the
/// truth. Reads like the wrapped value through `Deref`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Believed<T>(T);

impl<T> Believed<T> {
    /// The belief that the model is exactly `truth` (no calibration error).
    pub fn assume_exact(truth: T) -> Self {
        Self(truth)
    }

    /// A belief given as such: parameters a calibration produced, or read
    /// from a calibration or case file. The name says in the code that the
    /// value did not come from injecting errors into the truth.
    pub fn given(believed: T) -> Self {
        Self(believed)
    }

    /// The believed model itself.
    pub fn model(&self) -> &T {
        &self.0
    }
}

impl<T> Deref for Believed<T> {
    type Target = T;
    fn deref(&self) -> &T {
        &self.0
    }
}

impl Believed<StereoRig> {
    /// The believed rig made of two believed cameras.
    pub fn from_cameras(cameras: [Believed<PinholeCamera>; 2]) -> Self {
        Self(StereoRig {
            cameras: [cameras[0].0, cameras[1].0],
        })
    }
}

/// One of a camera's own principal axes with a sign: ±x (right), ±y (down),
/// ±z (optical axis). Written `+x`, `-y`, ...
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum SignedAxis {
    /// +x, image right.
    #[serde(rename = "+x")]
    PlusX,
    /// −x, image left.
    #[serde(rename = "-x")]
    MinusX,
    /// +y, image down.
    #[serde(rename = "+y")]
    PlusY,
    /// −y, image up.
    #[serde(rename = "-y")]
    MinusY,
    /// +z, along the optical axis.
    #[serde(rename = "+z")]
    PlusZ,
    /// −z, against the optical axis.
    #[serde(rename = "-z")]
    MinusZ,
}

impl SignedAxis {
    /// All six, in the order +x, −x, +y, −y, +z, −z.
    pub const ALL: [SignedAxis; 6] = [
        SignedAxis::PlusX,
        SignedAxis::MinusX,
        SignedAxis::PlusY,
        SignedAxis::MinusY,
        SignedAxis::PlusZ,
        SignedAxis::MinusZ,
    ];

    /// The axis as a unit vector in the camera's own frame.
    pub fn unit_in_camera(self) -> Unit<Vector3<f64>> {
        let v = match self {
            SignedAxis::PlusX => Vector3::x(),
            SignedAxis::MinusX => -Vector3::x(),
            SignedAxis::PlusY => Vector3::y(),
            SignedAxis::MinusY => -Vector3::y(),
            SignedAxis::PlusZ => Vector3::z(),
            SignedAxis::MinusZ => -Vector3::z(),
        };
        Unit::new_unchecked(v)
    }

    /// The same axis with the opposite sign.
    pub fn negated(self) -> Self {
        match self {
            SignedAxis::PlusX => SignedAxis::MinusX,
            SignedAxis::MinusX => SignedAxis::PlusX,
            SignedAxis::PlusY => SignedAxis::MinusY,
            SignedAxis::MinusY => SignedAxis::PlusY,
            SignedAxis::PlusZ => SignedAxis::MinusZ,
            SignedAxis::MinusZ => SignedAxis::PlusZ,
        }
    }
}

serde_names!(SignedAxis);

/// One calibration error: how a believed camera differs from the true one.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Miscalibration {
    /// The believed frame is the true frame rotated by `angle_rad` about the
    /// camera's own `axis`, about its own centre:
    /// `world_from_believed = world_from_true · Rot(axis, angle)`.
    Rotation {
        /// The camera's own signed principal axis.
        axis: SignedAxis,
        /// The rotation angle, radians.
        angle_rad: f64,
    },
    /// The believed centre is the true centre moved by `offset_in_world_m`.
    Translation {
        /// The displacement of the centre, world frame, metres.
        offset_in_world_m: [f64; 3],
    },
    /// The believed intrinsics are the true ones scaled: `fx·(1+fx)`, ...
    IntrinsicsScale {
        /// Relative error of fx.
        fx: f64,
        /// Relative error of fy.
        fy: f64,
    },
    /// The believed principal point is the true one shifted, pixels.
    PrincipalPointShift {
        /// Shift of cx, pixels.
        du: f64,
        /// Shift of cy, pixels.
        dv: f64,
    },
}

impl Miscalibration {
    /// The believed camera made from a true one by this error alone.
    pub fn apply_to(&self, truth: &PinholeCamera) -> Result<PinholeCamera, CameraError> {
        let mut pose = *truth.world_from_camera();
        let mut intrinsics = *truth.intrinsics();
        match *self {
            Miscalibration::Rotation { axis, angle_rad } => {
                pose.rotation *= UnitQuaternion::from_axis_angle(&axis.unit_in_camera(), angle_rad);
            }
            Miscalibration::Translation { offset_in_world_m } => {
                pose.translation.vector += Vector3::from(offset_in_world_m);
            }
            Miscalibration::IntrinsicsScale { fx, fy } => {
                intrinsics.fx *= 1.0 + fx;
                intrinsics.fy *= 1.0 + fy;
            }
            Miscalibration::PrincipalPointShift { du, dv } => {
                intrinsics.cx += du;
                intrinsics.cy += dv;
            }
        }
        intrinsics.validate()?;
        Ok(PinholeCamera::new(intrinsics, pose))
    }
}

/// The believed camera made from a true one by applying `errors` in order.
pub fn believe(
    truth: &PinholeCamera,
    errors: &[Miscalibration],
) -> Result<Believed<PinholeCamera>, CameraError> {
    errors
        .iter()
        .try_fold(*truth, |camera, error| error.apply_to(&camera))
        .map(Believed)
}

/// A pairwise rotational miscalibration type: the believed camera 1 is
/// rotated about its own `camera1` axis and camera 2 about its `camera2`
/// axis, by the same angle. Written `+x/-y`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct MiscalibrationType {
    /// Camera 1's rotation axis, in its own frame.
    pub camera1: SignedAxis,
    /// Camera 2's rotation axis, in its own frame.
    pub camera2: SignedAxis,
}

impl MiscalibrationType {
    /// Both believed cameras rotated outward (Fig. 4): camera 1 (left)
    /// about −y, camera 2 (right) about +y.
    pub const OUTWARD: MiscalibrationType = MiscalibrationType {
        camera1: SignedAxis::MinusY,
        camera2: SignedAxis::PlusY,
    };

    /// The equivalent type under the rig's mirror symmetry (module docs).
    pub fn mirrored(self) -> Self {
        Self {
            camera1: mirror_axis(self.camera2),
            camera2: mirror_axis(self.camera1),
        }
    }

    /// All 36 pairs.
    pub fn all() -> Vec<Self> {
        SignedAxis::ALL
            .into_iter()
            .flat_map(|camera1| {
                SignedAxis::ALL
                    .into_iter()
                    .map(move |camera2| Self { camera1, camera2 })
            })
            .collect()
    }

    /// The 21 types that remain when mirror-equivalent pairs are counted
    /// once: of each pair {t, mirrored(t)}, the one that sorts first.
    pub fn representatives() -> Vec<Self> {
        Self::all()
            .into_iter()
            .filter(|t| *t <= t.mirrored())
            .collect()
    }

    /// The calibration errors of the two cameras at `angle_rad`.
    pub fn miscalibrations(self, angle_rad: f64) -> [Miscalibration; 2] {
        [self.camera1, self.camera2].map(|axis| Miscalibration::Rotation { axis, angle_rad })
    }
}

/// m(a): the axis of the mirrored rotation (module docs).
fn mirror_axis(axis: SignedAxis) -> SignedAxis {
    match axis {
        SignedAxis::PlusX | SignedAxis::MinusX => axis,
        _ => axis.negated(),
    }
}

impl fmt::Display for MiscalibrationType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.camera1, self.camera2)
    }
}

/// A text that is not a [`MiscalibrationType`].
#[derive(Clone, Debug, thiserror::Error)]
pub enum MiscalibrationTypeError {
    /// Not two axes around a `/`.
    #[error("type '{text}' is not AXIS/AXIS (e.g. +x/-y)")]
    NotTwoAxes {
        /// The text.
        text: String,
    },
    /// An axis that is not a signed axis (the message names the accepted
    /// ones).
    #[error(transparent)]
    Axis(#[from] serde_plain::Error),
}

impl FromStr for MiscalibrationType {
    type Err = MiscalibrationTypeError;
    fn from_str(text: &str) -> Result<Self, MiscalibrationTypeError> {
        let (first, second) =
            text.split_once('/')
                .ok_or_else(|| MiscalibrationTypeError::NotTwoAxes {
                    text: text.to_owned(),
                })?;
        Ok(Self {
            camera1: first.parse()?,
            camera2: second.parse()?,
        })
    }
}

impl TryFrom<String> for MiscalibrationType {
    type Error = MiscalibrationTypeError;
    fn try_from(text: String) -> Result<Self, MiscalibrationTypeError> {
        text.parse()
    }
}

impl From<MiscalibrationType> for String {
    fn from(kind: MiscalibrationType) -> String {
        kind.to_string()
    }
}

/// The believed rig: each true camera with its own calibration error.
pub fn believed_rig(
    truth: &StereoRig,
    errors: &[Miscalibration; 2],
) -> Result<Believed<StereoRig>, CameraError> {
    Ok(Believed::from_cameras([
        believe(&truth.cameras[0], &errors[0..1])?,
        believe(&truth.cameras[1], &errors[1..2])?,
    ]))
}

/// The calibration error of a camera mounted on the arm (eye-in-hand):
/// intrinsics, and the hand-eye rotation and translation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandEyeMiscalibration {
    /// Relative error of fx.
    pub fx: f64,
    /// Relative error of fy.
    pub fy: f64,
    /// Shift of cx, pixels.
    pub du_px: f64,
    /// Shift of cy, pixels.
    pub dv_px: f64,
    /// `true_camera_from_believed_camera` rotation (camera frame).
    pub rotation: Rotation3<f64>,
    /// Offset of the believed camera centre, effector frame, m.
    pub translation_m: Vector3<f64>,
}

impl HandEyeMiscalibration {
    /// The believed camera made from the TRUE `mounted` one (its pose being
    /// `effector_from_camera`) by these errors.
    pub fn believe_mounted(
        &self,
        mounted: &PinholeCamera,
    ) -> Result<Believed<PinholeCamera>, CameraError> {
        let (roll, pitch, yaw) = self.rotation.euler_angles();
        let errors = [
            Miscalibration::IntrinsicsScale {
                fx: self.fx,
                fy: self.fy,
            },
            Miscalibration::PrincipalPointShift {
                du: self.du_px,
                dv: self.dv_px,
            },
            Miscalibration::Translation {
                offset_in_world_m: self.translation_m.into(),
            },
            Miscalibration::Rotation {
                axis: SignedAxis::PlusZ,
                angle_rad: yaw,
            },
            Miscalibration::Rotation {
                axis: SignedAxis::PlusY,
                angle_rad: pitch,
            },
            Miscalibration::Rotation {
                axis: SignedAxis::PlusX,
                angle_rad: roll,
            },
        ];
        believe(mounted, &errors)
    }
}
