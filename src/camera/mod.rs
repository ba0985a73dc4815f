//! The pinhole camera: intrinsics, pose, projection and its Jacobian.
//!
//! Camera frame: x right, y down, z forward along the optical axis. Pixel
//! (u, v): u right, v down, the centre of the top-left pixel is (0, 0).
//! A point `p` with camera coordinates (X, Y, Z) lands on
//! `u = fx X/Z + skew Y/Z + cx`, `v = fy Y/Z + cy`.

pub mod calibration;
mod calibration_file;
mod distortion;
pub mod limits;
pub mod sensor;
pub mod shutter;
pub mod stereo;

pub use calibration_file::{CalibrationFile, CalibrationFileError, load_calibration};
pub use distortion::Distortion;
pub use limits::{CameraOutOfBounds, check_image_size, check_intrinsics, check_lens};

use nalgebra::{Matrix2x3, Matrix3, Point3, Vector2, Vector3};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::geometry::{Pose, pose_from_parts};

/// Why a camera could not be built or a point could not be imaged.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CameraError {
    /// A focal length that is zero, negative or not finite.
    #[error("focal length {name} must be a positive finite number of pixels, got {value}")]
    BadFocalLength {
        /// `fx` or `fy`.
        name: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A principal point or skew that is not finite.
    #[error("intrinsic parameter {name} must be finite, got {value}")]
    NotFinite {
        /// The parameter's name.
        name: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A look-at construction whose forward and down directions are parallel
    /// or zero.
    #[error(
        "camera orientation is undefined: forward {forward:?} and down {down:?} are parallel or zero"
    )]
    DegenerateOrientation {
        /// The requested optical axis, world frame.
        forward: [f64; 3],
        /// The requested image-down direction, world frame.
        down: [f64; 3],
    },
}

/// Pinhole intrinsics in pixels: focal lengths, principal point and skew.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Focal length along u, pixels.
    pub fx: f64,
    /// Focal length along v, pixels.
    pub fy: f64,
    /// Principal point u, pixels (pixel-centre convention).
    pub cx: f64,
    /// Principal point v, pixels (pixel-centre convention).
    pub cy: f64,
    /// Skew: the u-shift per unit of normalised y, pixels.
    pub skew: f64,
}

impl Intrinsics {
    /// Checked intrinsics: focal lengths positive and finite, the rest finite.
    pub fn new(fx: f64, fy: f64, cx: f64, cy: f64, skew: f64) -> Result<Self, CameraError> {
        let intrinsics = Self {
            fx,
            fy,
            cx,
            cy,
            skew,
        };
        intrinsics.validate()?;
        Ok(intrinsics)
    }

    /// Square pixels, no skew, principal point at the centre of a
    /// `width`×`height` image (pixel-centre convention: `(width-1)/2`).
    pub fn centred(focal_px: f64, width: u32, height: u32) -> Result<Self, CameraError> {
        Self::new(
            focal_px,
            focal_px,
            (f64::from(width) - 1.0) / 2.0,
            (f64::from(height) - 1.0) / 2.0,
            0.0,
        )
    }

    /// Checks the invariants [`Intrinsics::new`] promises.
    pub fn validate(&self) -> Result<(), CameraError> {
        for (name, value) in [("fx", self.fx), ("fy", self.fy)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(CameraError::BadFocalLength { name, value });
            }
        }
        for (name, value) in [("cx", self.cx), ("cy", self.cy), ("skew", self.skew)] {
            if !value.is_finite() {
                return Err(CameraError::NotFinite { name, value });
            }
        }
        Ok(())
    }

    /// The upper-triangular matrix K with `[u v 1]ᵀ ∝ K [X Y Z]ᵀ`.
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(
            self.fx, self.skew, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0,
        )
    }

    /// The pixel of the normalised image point (X/Z, Y/Z).
    pub fn pixel_from_normalized(&self, normalized: &Vector2<f64>) -> Vector2<f64> {
        Vector2::new(
            self.fx * normalized.x + self.skew * normalized.y + self.cx,
            self.fy * normalized.y + self.cy,
        )
    }

    /// The normalised image point (X/Z, Y/Z) of a pixel.
    pub fn normalized_from_pixel(&self, pixel: &Vector2<f64>) -> Vector2<f64> {
        let y = (pixel.y - self.cy) / self.fy;
        Vector2::new((pixel.x - self.cx - self.skew * y) / self.fx, y)
    }
}

/// A pinhole camera: intrinsics and the pose of its frame in the world.
///
/// The camera axes are cached as a rotation matrix, because projection sits
/// in the innermost loop of every sweep; build and change a camera through
/// [`PinholeCamera::new`] and [`PinholeCamera::with_pose`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PinholeCamera {
    intrinsics: Intrinsics,
    world_from_camera: Pose,
    /// Columns: the camera's x, y, z axes in the world frame.
    axes_in_world: Matrix3<f64>,
    centre: Point3<f64>,
}

impl PinholeCamera {
    /// A camera with these intrinsics whose frame sits at `world_from_camera`.
    pub fn new(intrinsics: Intrinsics, world_from_camera: Pose) -> Self {
        Self {
            intrinsics,
            world_from_camera,
            axes_in_world: world_from_camera.rotation.to_rotation_matrix().into_inner(),
            centre: world_from_camera.translation.vector.into(),
        }
    }

    /// The same camera moved to `world_from_camera`.
    pub fn with_pose(&self, world_from_camera: Pose) -> Self {
        Self::new(self.intrinsics, world_from_camera)
    }

    /// The same camera with other intrinsics.
    pub fn with_intrinsics(&self, intrinsics: Intrinsics) -> Self {
        Self::new(intrinsics, self.world_from_camera)
    }

    /// Intrinsic parameters, pixels.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    /// Takes camera coordinates to world coordinates.
    pub fn world_from_camera(&self) -> &Pose {
        &self.world_from_camera
    }

    /// A camera at `centre` looking along `forward`, with image-down
    /// (camera y) as close to `down` as orthogonality allows.
    pub fn look_along(
        intrinsics: Intrinsics,
        centre: Point3<f64>,
        forward: Vector3<f64>,
        down: Vector3<f64>,
    ) -> Result<Self, CameraError> {
        let rotation = crate::geometry::rotation_looking_along(&forward, &down).ok_or(
            CameraError::DegenerateOrientation {
                forward: forward.into(),
                down: down.into(),
            },
        )?;
        Ok(Self::new(intrinsics, pose_from_parts(rotation, centre)))
    }

    /// The centre of projection, world frame.
    #[inline]
    pub fn centre(&self) -> Point3<f64> {
        self.centre
    }

    /// The camera axes x (right), y (down), z (optical axis) as the columns
    /// of a rotation, world frame.
    #[inline]
    pub fn axes_in_world(&self) -> &Matrix3<f64> {
        &self.axes_in_world
    }

    /// A world point in camera coordinates.
    #[inline]
    pub fn point_in_camera(&self, point_in_world: &Point3<f64>) -> Point3<f64> {
        Point3::from(self.axes_in_world.tr_mul(&(point_in_world - self.centre)))
    }

    /// The depth Z of a world point along the optical axis (positive in
    /// front of the camera).
    #[inline]
    pub fn depth(&self, point_in_world: &Point3<f64>) -> f64 {
        self.point_in_camera(point_in_world).z
    }

    /// The pixel a world point projects to, or `None` when it is not in
    /// front of the camera (Z ≤ 0).
    #[inline]
    pub fn project(&self, point_in_world: &Point3<f64>) -> Option<Vector2<f64>> {
        let p = self.point_in_camera(point_in_world);
        (p.z > 0.0).then(|| self.pixel_of_camera_point(&p))
    }

    /// The pixel of a point given in camera coordinates, whatever its depth
    /// (a point behind the camera maps through the centre, mirrored): for
    /// callers that check visibility themselves.
    #[inline]
    pub fn pixel_of_camera_point(&self, point_in_camera: &Point3<f64>) -> Vector2<f64> {
        self.intrinsics
            .pixel_from_normalized(&(point_in_camera.coords.xy() / point_in_camera.z))
    }

    /// ∂(u, v)/∂p: the Jacobian of [`PinholeCamera::project`] with respect
    /// to the world point, pixels per metre.
    pub fn projection_jacobian(&self, point_in_world: &Point3<f64>) -> Matrix2x3<f64> {
        let [row_u, row_v] = self.projection_jacobian_rows(point_in_world);
        Matrix2x3::from_rows(&[row_u.transpose(), row_v.transpose()])
    }

    /// The rows of [`PinholeCamera::projection_jacobian`] as world-frame
    /// vectors: `(fx x + skew y − u' z) / Z` and `(fy y − v' z) / Z`, with
    /// x, y, z the camera axes in the world, Z the depth and
    /// (u', v') = (u − cx, v − cy) (the general form of Kim's eq. 2).
    #[inline]
    pub fn projection_jacobian_rows(&self, point_in_world: &Point3<f64>) -> [Vector3<f64>; 2] {
        let p = self.point_in_camera(point_in_world);
        let k = &self.intrinsics;
        let (x, y, z) = self.axes();
        let inv_z = 1.0 / p.z;
        let u_centred = (k.fx * p.x + k.skew * p.y) * inv_z;
        let v_centred = k.fy * p.y * inv_z;
        [
            (k.fx * x + k.skew * y - u_centred * z) * inv_z,
            (k.fy * y - v_centred * z) * inv_z,
        ]
    }

    /// The two rows of Kim's A(θ) (eq. 3) for this camera at `pixel`, as
    /// world-frame vectors: the normals `(u − cx) z − fx x − skew y` and
    /// `(v − cy) z − fy y` of the two planes through the centre that contain
    /// the pixel's ray.
    #[inline]
    pub fn ray_constraint_normals(&self, pixel: &Vector2<f64>) -> [Vector3<f64>; 2] {
        let (x, y, z) = self.axes();
        let k = &self.intrinsics;
        [
            (pixel.x - k.cx) * z - k.fx * x - k.skew * y,
            (pixel.y - k.cy) * z - k.fy * y,
        ]
    }

    /// The camera axes x, y, z in the world frame.
    #[inline]
    fn axes(&self) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let m = &self.axes_in_world;
        (
            Vector3::new(m.m11, m.m21, m.m31),
            Vector3::new(m.m12, m.m22, m.m32),
            Vector3::new(m.m13, m.m23, m.m33),
        )
    }
}
