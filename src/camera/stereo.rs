//! Two cameras seeing one point: Kim's stereo projection g (eq. 1), its
//! Jacobian Dg (eq. 2), the linear form A(θ) r = b(θ) (eq. 3), the
//! triangulation g† (eq. 4) and the depth matrix Γ (Property 1).
//!
//! A stereo image θ = (u₁, v₁, u₂, v₂) stacks the pixels of the point in
//! camera 1 and camera 2.

use nalgebra::{Matrix4, Matrix4x3, Point3, Vector2, Vector3, Vector4};

use super::{Intrinsics, PinholeCamera};
use crate::camera::CameraError;
use crate::geometry::solve_normal_equations;

/// The stereo image θ = (u₁, v₁, u₂, v₂) of one point, pixels.
pub type StereoImage = Vector4<f64>;

/// Two cameras observing the same point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StereoRig {
    /// Camera 1 and camera 2, in the order of θ.
    pub cameras: [PinholeCamera; 2],
}

impl StereoRig {
    /// The rig of Kim's Section V with its baseline's midpoint at
    /// `baseline_centre`: two cameras `baseline_m` apart along world x
    /// (camera 1 at −baseline/2, camera 2 at +baseline/2), optical axes
    /// parallel along world +y and perpendicular to the baseline,
    /// image-down along world −z. The task's target is
    /// [`StereoRig::kim_target`].
    pub fn kim_section_v(
        baseline_centre: Point3<f64>,
        baseline_m: f64,
        intrinsics: Intrinsics,
    ) -> Result<Self, CameraError> {
        let camera_at = |dx: f64| {
            PinholeCamera::look_along(
                intrinsics,
                baseline_centre + Vector3::new(dx, 0.0, 0.0),
                Vector3::y(),
                -Vector3::z(),
            )
        };
        Ok(Self {
            cameras: [camera_at(-baseline_m / 2.0)?, camera_at(baseline_m / 2.0)?],
        })
    }

    /// The target of Kim's Section V: midway between the cameras,
    /// `distance_m` in front of the baseline's midpoint `baseline_centre`.
    pub fn kim_target(baseline_centre: Point3<f64>, distance_m: f64) -> Point3<f64> {
        baseline_centre + Vector3::new(0.0, distance_m, 0.0)
    }

    /// The depths (Z₁, Z₂) of a world point in the two cameras.
    #[inline]
    pub fn depths(&self, point_in_world: &Point3<f64>) -> [f64; 2] {
        [
            self.cameras[0].depth(point_in_world),
            self.cameras[1].depth(point_in_world),
        ]
    }

    /// Whether a point is in front of both cameras (both depths positive).
    #[inline]
    pub fn sees(&self, point_in_world: &Point3<f64>) -> bool {
        let [z1, z2] = self.depths(point_in_world);
        z1 > 0.0 && z2 > 0.0
    }

    /// Kim's g (eq. 1): the stereo image of a world point. Defined for any
    /// point off the two focal planes; [`StereoRig::observe`] checks
    /// visibility as well.
    #[inline]
    pub fn project(&self, point_in_world: &Point3<f64>) -> StereoImage {
        let p1 = self.cameras[0].point_in_camera(point_in_world);
        let p2 = self.cameras[1].point_in_camera(point_in_world);
        self.image_of_camera_points(&p1, &p2)
    }

    /// The stereo image of a point in front of both cameras, or `None`.
    #[inline]
    pub fn observe(&self, point_in_world: &Point3<f64>) -> Option<StereoImage> {
        let p1 = self.cameras[0].point_in_camera(point_in_world);
        let p2 = self.cameras[1].point_in_camera(point_in_world);
        (p1.z > 0.0 && p2.z > 0.0).then(|| self.image_of_camera_points(&p1, &p2))
    }

    #[inline]
    fn image_of_camera_points(&self, p1: &Point3<f64>, p2: &Point3<f64>) -> StereoImage {
        let pixel1 = self.cameras[0].pixel_of_camera_point(p1);
        let pixel2 = self.cameras[1].pixel_of_camera_point(p2);
        Vector4::new(pixel1.x, pixel1.y, pixel2.x, pixel2.y)
    }

    /// Kim's Dg (eq. 2): ∂θ/∂r at a world point, pixels per metre.
    #[inline]
    pub fn jacobian(&self, point_in_world: &Point3<f64>) -> Matrix4x3<f64> {
        let [u1, v1] = self.cameras[0].projection_jacobian_rows(point_in_world);
        let [u2, v2] = self.cameras[1].projection_jacobian_rows(point_in_world);
        Matrix4x3::from_rows(&[
            u1.transpose(),
            v1.transpose(),
            u2.transpose(),
            v2.transpose(),
        ])
    }

    /// Γ(r) of Property 1: diag(Z₁, Z₁, Z₂, Z₂).
    pub fn gamma(&self, point_in_world: &Point3<f64>) -> Matrix4<f64> {
        let [z1, z2] = self.depths(point_in_world);
        Matrix4::from_diagonal(&Vector4::new(z1, z1, z2, z2))
    }

    /// Kim's A(θ) (eq. 3): one row per image coordinate, the normal of the
    /// plane through that camera's centre containing the pixel's ray.
    #[inline]
    pub fn a_matrix(&self, image: &StereoImage) -> Matrix4x3<f64> {
        let [u1, v1] = self.cameras[0].ray_constraint_normals(&Vector2::new(image[0], image[1]));
        let [u2, v2] = self.cameras[1].ray_constraint_normals(&Vector2::new(image[2], image[3]));
        Matrix4x3::from_rows(&[
            u1.transpose(),
            v1.transpose(),
            u2.transpose(),
            v2.transpose(),
        ])
    }

    /// Kim's b(θ) (eq. 3): row i is cᵢᵀ times row i of A(θ), so that
    /// A(θ) r = b(θ) for the point r imaged at θ.
    pub fn b_vector(&self, image: &StereoImage) -> Vector4<f64> {
        self.b_vector_from(&self.a_matrix(image))
    }

    /// Kim's g† (eq. 4): the least-squares point \[AᵀA\]⁻¹Aᵀb of a stereo
    /// image, or `None` when AᵀA is singular (the two rays are parallel).
    #[inline]
    pub fn triangulate(&self, image: &StereoImage) -> Option<Point3<f64>> {
        let a = self.a_matrix(image);
        solve_normal_equations(&a, &self.b_vector_from(&a)).map(Point3::from)
    }

    /// b(θ) from an A(θ) already computed.
    #[inline]
    fn b_vector_from(&self, a: &Matrix4x3<f64>) -> Vector4<f64> {
        let c1 = self.cameras[0].centre().coords;
        let c2 = self.cameras[1].centre().coords;
        Vector4::new(
            a.row(0).dot(&c1.transpose()),
            a.row(1).dot(&c1.transpose()),
            a.row(2).dot(&c2.transpose()),
            a.row(3).dot(&c2.transpose()),
        )
    }
}
