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

use nalgebra::{Unit, UnitQuaternion, Vector3};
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
#[serde(try_from = "String", into = "String")]
pub enum SignedAxis {
    /// +x, image right.
    PlusX,
    /// −x, image left.
    MinusX,
    /// +y, image down.
    PlusY,
    /// −y, image up.
    MinusY,
    /// +z, along the optical axis.
    PlusZ,
    /// −z, against the optical axis.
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

impl fmt::Display for SignedAxis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            SignedAxis::PlusX => "+x",
            SignedAxis::MinusX => "-x",
            SignedAxis::PlusY => "+y",
            SignedAxis::MinusY => "-y",
            SignedAxis::PlusZ => "+z",
            SignedAxis::MinusZ => "-z",
        })
    }
}

impl FromStr for SignedAxis {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        SignedAxis::ALL
            .into_iter()
            .find(|axis| axis.to_string() == text)
            .ok_or_else(|| {
                format!("unknown axis '{text}' (expected one of +x, -x, +y, -y, +z, -z)")
            })
    }
}

impl TryFrom<String> for SignedAxis {
    type Error = String;
    fn try_from(text: String) -> Result<Self, String> {
        text.parse()
    }
}

impl From<SignedAxis> for String {
    fn from(axis: SignedAxis) -> String {
        axis.to_string()
    }
}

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
