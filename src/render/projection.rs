//! The clip-space projection of a pinhole camera, built from its intrinsics
//! so that the rasteriser's pixel grid is the camera model's pixel grid.
//!
//! # Derivation
//!
//! The camera model (`crate::camera`) puts a camera-frame point (X, Y, Z)
//! on `u = (fx X + skew Y)/Z + cx`, `v = fy Y/Z + cy`, where the centre of
//! the top-left pixel is (0, 0). wgpu rasterises in framebuffer coordinates
//! (x right, y down, origin at the top-left *corner* of the image), where
//! the centre of pixel (i, j) is (i + 0.5, j + 0.5). So a point the model
//! puts on (u, v) must land on framebuffer (u + 0.5, v + 0.5).
//!
//! The viewport maps normalised device coordinates to the framebuffer as
//! `x_fb = (x_ndc + 1) W / 2`, `y_fb = (1 − y_ndc) H / 2` (NDC y points up).
//! Solving for NDC:
//!
//! ```text
//! x_ndc = 2 (u + 0.5) / W − 1 = [2 fx X + 2 skew Y + (2 (cx + 0.5) − W) Z] / (W Z)
//! y_ndc = 1 − 2 (v + 0.5) / H = [−2 fy Y + (H − 2 (cy + 0.5)) Z]          / (H Z)
//! ```
//!
//! With clip w = Z (the perspective divide), the rows of `clip_from_camera`
//! are therefore
//!
//! ```text
//! [ 2 fx / W   2 skew / W   (2 cx + 1) / W − 1        0             ]
//! [ 0          −2 fy / H    1 − (2 cy + 1) / H         0             ]
//! [ 0          0            f / (f − n)                −f n / (f − n) ]
//! [ 0          0            1                           0             ]
//! ```
//!
//! The third row maps the depth Z = n (near) to 0 and Z = f (far) to 1,
//! wgpu's depth range. The y row's minus sign turns the camera's y-down
//! into NDC's y-up; together with the camera's z-forward it makes a
//! triangle whose vertices are counter-clockwise seen from outside appear
//! counter-clockwise in NDC, so `FrontFace::Ccw` culls back faces.
//! A test renders markers and checks their centroids against
//! `PinholeCamera::project` to a fraction of a pixel.

use nalgebra::Matrix4;

use super::RenderError;
use crate::camera::{Distortion, Intrinsics, PinholeCamera};

/// `clip_from_camera` for a `width`×`height` image of a pinhole camera with
/// these intrinsics, depth clipped to `near..far` along the optical axis
/// (see the module documentation for the derivation).
pub fn clip_from_camera(
    intrinsics: &Intrinsics,
    width: u32,
    height: u32,
    near: f64,
    far: f64,
) -> Matrix4<f64> {
    let w = f64::from(width);
    let h = f64::from(height);
    let k = intrinsics;
    let depth_scale = far / (far - near);
    Matrix4::new(
        2.0 * k.fx / w,
        2.0 * k.skew / w,
        (2.0 * k.cx + 1.0) / w - 1.0,
        0.0,
        0.0,
        -2.0 * k.fy / h,
        1.0 - (2.0 * k.cy + 1.0) / h,
        0.0,
        0.0,
        0.0,
        depth_scale,
        -near * depth_scale,
        0.0,
        0.0,
        1.0,
        0.0,
    )
}

/// A pinhole camera as the renderer draws it: the true camera (intrinsics
/// and `world_from_camera`), the image size in pixels and the depth range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderCamera {
    /// Intrinsics and pose (the TRUE camera, never a believed one).
    pub camera: PinholeCamera,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Nearest depth drawn, metres along the optical axis.
    pub near: f64,
    /// Farthest depth drawn, metres along the optical axis.
    pub far: f64,
    /// The lens: with distortion, the view is drawn undistorted into a
    /// larger, wider source image ([`RenderCamera::lens_source`]) and every
    /// output pixel is remapped through the model (`shaders/lens.wgsl`).
    pub distortion: Distortion,
}

/// How much finer than the output the undistorted source of a distorted
/// view is drawn (per axis).
pub const LENS_SUPERSAMPLING: f64 = 2.0;
/// The margin around the undistorted output border in the source, output
/// pixels (room for the bilinear footprint).
const LENS_MARGIN_PX: f64 = 2.0;

impl RenderCamera {
    /// Default near plane, metres.
    pub const DEFAULT_NEAR: f64 = 0.01;
    /// Default far plane, metres.
    pub const DEFAULT_FAR: f64 = 50.0;

    /// A `width`×`height` view of `camera`, drawing depths
    /// [`Self::DEFAULT_NEAR`]..[`Self::DEFAULT_FAR`].
    pub fn new(camera: PinholeCamera, width: u32, height: u32) -> Result<Self, RenderError> {
        Self::with_depth_range(camera, width, height, Self::DEFAULT_NEAR, Self::DEFAULT_FAR)
    }

    /// A `width`×`height` view of `camera` drawing depths `near..far`.
    pub fn with_depth_range(
        camera: PinholeCamera,
        width: u32,
        height: u32,
        near: f64,
        far: f64,
    ) -> Result<Self, RenderError> {
        let this = Self {
            camera,
            width,
            height,
            near,
            far,
            distortion: Distortion::None,
        };
        this.validate()?;
        Ok(this)
    }

    /// Checks size, depth range and intrinsics.
    pub fn validate(&self) -> Result<(), RenderError> {
        let bad = |name, value: f64, reason| {
            Err(RenderError::InvalidCamera {
                name,
                value,
                reason,
            })
        };
        for (name, value) in [("width", self.width), ("height", self.height)] {
            if value == 0 || value > 8192 {
                return bad(name, f64::from(value), "must be 1..=8192 pixels");
            }
        }
        if !(self.near.is_finite() && self.near > 0.0) {
            return bad("near", self.near, "must be positive and finite");
        }
        if !(self.far.is_finite() && self.far > self.near) {
            return bad("far", self.far, "must be finite and beyond near");
        }
        if let Some(coefficient) = self
            .distortion
            .coefficients()
            .iter()
            .find(|c| !c.is_finite())
        {
            return bad("distortion", *coefficient, "coefficients must be finite");
        }
        if let Err(error) = self.camera.intrinsics().validate() {
            let (name, value) = match error {
                crate::camera::CameraError::BadFocalLength { name, value }
                | crate::camera::CameraError::NotFinite { name, value } => (name, value),
                crate::camera::CameraError::DegenerateOrientation { .. } => ("orientation", 0.0),
            };
            return bad(name, value, "invalid intrinsics");
        }
        Ok(())
    }

    /// The same view seen through `distortion`.
    pub fn with_distortion(self, distortion: Distortion) -> Result<Self, RenderError> {
        let this = Self { distortion, ..self };
        this.validate()?;
        Ok(this)
    }

    /// The pinhole camera a distorted view is drawn with before the lens
    /// pass: [`LENS_SUPERSAMPLING`] times the focal lengths, its image
    /// covering the undistorted output border (sampled every 4 px) with a
    /// margin; `None` without distortion.
    pub fn lens_source(&self) -> Option<Result<RenderCamera, RenderError>> {
        if self.distortion.is_none() {
            return None;
        }
        let k = self.camera.intrinsics();
        let (w, h) = (f64::from(self.width), f64::from(self.height));
        let mut border = Vec::new();
        let steps = |size: f64| {
            (0..=((size / 4.0).ceil() as usize)).map(move |i| (i as f64 * 4.0).min(size) - 0.5)
        };
        for u in steps(w) {
            border.push((u, -0.5));
            border.push((u, h - 0.5));
        }
        for v in steps(h) {
            border.push((-0.5, v));
            border.push((w - 0.5, v));
        }
        let s = LENS_SUPERSAMPLING;
        let (mut u_min, mut u_max, mut v_min, mut v_max) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for (u, v) in border {
            let distorted = k.normalized_from_pixel(&nalgebra::Vector2::new(u, v));
            let ideal = self.distortion.undistort(&distorted);
            let us = s * (k.fx * ideal.x + k.skew * ideal.y);
            let vs = s * k.fy * ideal.y;
            u_min = u_min.min(us);
            u_max = u_max.max(us);
            v_min = v_min.min(vs);
            v_max = v_max.max(vs);
        }
        let margin = s * LENS_MARGIN_PX;
        let (u_min, v_min) = (u_min - margin, v_min - margin);
        let (width, height) = (u_max + margin - u_min, v_max + margin - v_min);
        if !(width.is_finite() && height.is_finite() && width <= 8192.0 && height <= 8192.0) {
            return Some(Err(RenderError::InvalidCamera {
                name: "distortion",
                value: width.max(height),
                reason: "the undistorted field of this lens is too wide to draw (over 8192 px at twice the focal length)",
            }));
        }
        let intrinsics = match Intrinsics::new(s * k.fx, s * k.fy, -u_min, -v_min, s * k.skew) {
            Ok(intrinsics) => intrinsics,
            Err(_) => {
                return Some(Err(RenderError::InvalidCamera {
                    name: "distortion",
                    value: f64::NAN,
                    reason: "no source camera for this lens",
                }));
            }
        };
        Some(RenderCamera::with_depth_range(
            self.camera.with_intrinsics(intrinsics),
            width.ceil() as u32,
            height.ceil() as u32,
            self.near,
            self.far,
        ))
    }

    /// The same view with the camera moved to `world_from_camera`.
    pub fn with_pose(&self, world_from_camera: crate::geometry::Pose) -> Self {
        Self {
            camera: self.camera.with_pose(world_from_camera),
            ..*self
        }
    }

    /// See [`clip_from_camera`].
    pub fn clip_from_camera(&self) -> Matrix4<f64> {
        clip_from_camera(
            self.camera.intrinsics(),
            self.width,
            self.height,
            self.near,
            self.far,
        )
    }

    /// `clip_from_camera · camera_from_world`, in f64 (cast to f32 for the GPU).
    pub fn clip_from_world(&self) -> Matrix4<f64> {
        self.clip_from_camera() * self.camera.world_from_camera().inverse().to_homogeneous()
    }
}

/// What a camera's read window can see, to leave out of a windowed view
/// the instances that cannot touch it: most of what a windowed frame costs
/// on llvmpipe is the vertices of geometry outside its windows.
pub(crate) struct WindowSight {
    camera_from_world: crate::geometry::Pose,
    intrinsics: Intrinsics,
    near: f64,
    far: f64,
    /// The window in model pixels, one pixel wider on every side than the
    /// pixel centres it holds: (u, v) min and max.
    bounds: [f64; 4],
}

impl WindowSight {
    /// The sight of `camera` (undistorted) through `window`.
    pub(crate) fn new(camera: &RenderCamera, window: crate::image::PixelWindow) -> Self {
        let (u0, v0) = (f64::from(window.u0), f64::from(window.v0));
        Self {
            camera_from_world: camera.camera.world_from_camera().inverse(),
            intrinsics: *camera.camera.intrinsics(),
            near: camera.near,
            far: camera.far,
            bounds: [
                u0 - 1.0,
                v0 - 1.0,
                u0 + f64::from(window.width),
                v0 + f64::from(window.height),
            ],
        }
    }

    /// Whether anything inside the ball (`centre_in_world`, `radius`) may
    /// be drawn on a pixel of the window. Conservative: the ball's box in
    /// the camera frame, its depth clamped to the drawn `near..far`, is
    /// projected through its corners (x/z and y/z are monotone in each
    /// coordinate over a box in front of the camera, so the corners bound
    /// them), and the projection's rectangle must meet the window's.
    pub(crate) fn may_see(&self, centre_in_world: &nalgebra::Point3<f64>, radius: f64) -> bool {
        let c = self.camera_from_world * centre_in_world;
        let (z_lo, z_hi) = ((c.z - radius).max(self.near), c.z + radius);
        if z_hi < self.near || c.z - radius > self.far {
            return false;
        }
        let ratios = |a: f64| {
            let corners = [
                (a - radius) / z_lo,
                (a - radius) / z_hi,
                (a + radius) / z_lo,
                (a + radius) / z_hi,
            ];
            corners
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &r| {
                    (lo.min(r), hi.max(r))
                })
        };
        let (x, y) = (ratios(c.x), ratios(c.y));
        let k = &self.intrinsics;
        let skew = (k.skew * y.0).min(k.skew * y.1)..=(k.skew * y.0).max(k.skew * y.1);
        let u = (
            k.fx * x.0 + skew.start() + k.cx,
            k.fx * x.1 + skew.end() + k.cx,
        );
        let v = (k.fy * y.0 + k.cy, k.fy * y.1 + k.cy);
        let [u_min, v_min, u_max, v_max] = self.bounds;
        u.1 >= u_min && u.0 <= u_max && v.1 >= v_min && v.0 <= v_max
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Point3, Vector3};

    use super::*;
    use crate::image::PixelWindow;

    /// A sight never leaves out a ball one of whose points projects into
    /// the window (points on the surface and inside, of balls all around
    /// the window, in front, across the near plane and behind), and it
    /// does leave out balls far from it.
    #[test]
    fn a_window_sight_keeps_every_ball_that_reaches_the_window() {
        let world_from_camera = crate::geometry::Pose::face_towards(
            &Point3::new(0.3, -0.8, 0.9),
            &Point3::new(0.0, 0.1, 0.2),
            &Vector3::z(),
        );
        let intrinsics = Intrinsics {
            fx: 620.0,
            fy: 600.0,
            cx: 322.0,
            cy: 241.0,
            skew: 3.0,
        };
        let camera = RenderCamera {
            camera: PinholeCamera::new(intrinsics, world_from_camera),
            width: 640,
            height: 480,
            near: 0.05,
            far: 5.0,
            distortion: Distortion::default(),
        };
        let window = PixelWindow {
            u0: 250,
            v0: 180,
            width: 141,
            height: 141,
        };
        let sight = WindowSight::new(&camera, window);
        let camera_from_world = world_from_camera.inverse();
        let in_window = |p: &Point3<f64>| {
            let c = camera_from_world * p;
            if c.z < camera.near || c.z > camera.far {
                return false;
            }
            let u = intrinsics.fx * c.x / c.z + intrinsics.skew * c.y / c.z + intrinsics.cx;
            let v = intrinsics.fy * c.y / c.z + intrinsics.cy;
            let inside =
                |a: f64, lo: u32, n: u32| a >= f64::from(lo) - 0.5 && a <= f64::from(lo + n) - 0.5;
            inside(u, window.u0, window.width) && inside(v, window.v0, window.height)
        };
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut kept, mut left_out, mut reaching) = (0, 0, 0);
        for _ in 0..20_000 {
            let centre = Point3::new(next() * 2.0 - 1.0, next() * 2.0 - 0.9, next() * 1.4 - 0.2);
            let radius = 0.002 + 0.2 * next() * next();
            let reaches = (0..200).any(|_| {
                // On the surface mostly, inside the ball otherwise.
                let direction = Vector3::new(next() - 0.5, next() - 0.5, next() - 0.5).normalize();
                let depth = if next() < 0.7 { 1.0 } else { next().cbrt() };
                in_window(&(centre + direction * radius * depth))
            });
            let seen = sight.may_see(&centre, radius);
            assert!(
                seen || !reaches,
                "a ball at {centre:?} r {radius} reaches the window"
            );
            reaching += usize::from(reaches);
            if seen {
                kept += 1;
            } else {
                left_out += 1;
            }
        }
        assert!(reaching > 200, "{reaching} balls reached the window");
        assert!(left_out > 5_000, "{kept} kept, {left_out} left out");
    }
}
