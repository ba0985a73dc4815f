//! The object, the true mounted camera, the image, and the initial poses
//! the runs start from.

use nalgebra::{Point3, Rotation3, Unit, UnitQuaternion, Vector2, Vector3};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

use super::EyeInHandSweepError;
use crate::camera::{Intrinsics, PinholeCamera};
use crate::geometry::{Pose, pose_from_parts, rotation_looking_along};

/// The object, the true mounted camera and the image it must stay in.
#[derive(Clone, Debug)]
pub struct EyeInHandScene {
    /// The points, world (= reference camera) frame.
    pub points: Vec<Point3<f64>>,
    /// The point defining e_ν (0-based; the paper's point 9 is index 8).
    pub reference_point: usize,
    /// The TRUE camera: true intrinsics, and as its pose the true
    /// `effector_from_camera`.
    pub mounted: PinholeCamera,
    /// Image width and height, pixels.
    pub image_size: (u32, u32),
}

impl EyeInHandScene {
    /// Section 4: 16 points uniform in a 0.4 m cube centred 1 m in front of
    /// the reference camera (seed 9), point 9 as reference; f = 800 px,
    /// 640×480, principal point at the centre; the camera 12 cm in front of
    /// the flange, 5 cm off its axis, rotated 30° about (1, 2, 0)/√5.
    pub fn section4() -> Result<Self, EyeInHandSweepError> {
        let mut rng = Pcg64Mcg::seed_from_u64(9);
        let points = (0..16)
            .map(|_| {
                Point3::new(
                    rng.random_range(-0.2..0.2),
                    rng.random_range(-0.2..0.2),
                    1.0 + rng.random_range(-0.2..0.2),
                )
            })
            .collect();
        let intrinsics = Intrinsics::centred(800.0, 640, 480)?;
        let effector_from_camera = pose_from_parts(
            Rotation3::from_axis_angle(
                &Unit::new_normalize(Vector3::new(1.0, 2.0, 0.0)),
                30f64.to_radians(),
            ),
            Point3::new(0.05, 0.0, 0.12),
        );
        Ok(Self {
            points,
            reference_point: 8,
            mounted: PinholeCamera::new(intrinsics, effector_from_camera),
            image_size: (640, 480),
        })
    }

    /// The TRUE `effector_from_camera`.
    pub fn effector_from_camera(&self) -> &Pose {
        self.mounted.world_from_camera()
    }

    /// The TRUE camera at `world_from_camera`.
    pub fn camera_at(&self, world_from_camera: &Pose) -> PinholeCamera {
        self.mounted.with_pose(*world_from_camera)
    }

    /// The reference image: the TRUE camera at the desired pose (identity).
    pub fn reference_image(&self) -> Vec<Vector2<f64>> {
        let camera = self.camera_at(&Pose::identity());
        self.points
            .iter()
            .map(|p| camera.pixel_of_camera_point(&camera.point_in_camera(p)))
            .collect()
    }

    /// The TRUE reference depths Z*ᵢ.
    pub fn reference_depths(&self) -> Vec<f64> {
        self.points.iter().map(|p| p.z).collect()
    }

    pub(super) fn in_image(&self, pixel: &Vector2<f64>) -> bool {
        let (w, h) = self.image_size;
        pixel.x >= -0.5
            && pixel.y >= -0.5
            && pixel.x <= f64::from(w) - 0.5
            && pixel.y <= f64::from(h) - 0.5
    }

    /// Whether every point is at least `min_depth_m` in front of a camera
    /// at `world_from_camera` and inside the image.
    pub fn sees_all(&self, world_from_camera: &Pose, min_depth_m: f64) -> bool {
        let camera = self.camera_at(world_from_camera);
        self.points.iter().all(|p| {
            let q = camera.point_in_camera(p);
            q.z >= min_depth_m && self.in_image(&camera.pixel_of_camera_point(&q))
        })
    }

    /// The Section 4 initial camera pose: the centre 1 m from the reference
    /// centre, looking at the object's centre, rolled about its optical axis
    /// so that the rotation from the reference is 120°.
    pub fn section4_initial_pose(&self) -> Pose {
        let centre = Point3::from(Vector3::new(0.35, -0.3, -0.89).normalize());
        let target = Point3::new(0.0, 0.0, 1.0);
        let base = look_at(centre, target).expect("the Section 4 centre is not the object's");
        let mut best = (f64::INFINITY, base);
        for step in 0..7200 {
            let roll = (f64::from(step) / 20.0).to_radians() - std::f64::consts::PI;
            let pose = base * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll);
            let miss = (pose.rotation.angle() - 120f64.to_radians()).abs();
            if miss < best.0 && self.sees_all(&pose, 0.1) {
                best = (miss, pose);
            }
        }
        best.1
    }

    /// A random initial camera pose: the centre uniform-in-radius within
    /// `max_translation_m` in a uniform direction, looking at a random point
    /// of the object's box, rolled uniformly; kept when the rotation from
    /// the reference is at most `max_rotation_rad` and every point is 10 cm
    /// or more in front and inside the image.
    pub fn random_initial_pose(
        &self,
        rng: &mut Pcg64Mcg,
        max_translation_m: f64,
        max_rotation_rad: f64,
    ) -> Result<Pose, EyeInHandSweepError> {
        const DRAWS: usize = 100_000;
        for _ in 0..DRAWS {
            let direction = unit_vector(rng);
            let radius = rng.random_range(0.0..=max_translation_m);
            let centre = Point3::from(direction * radius);
            let target = Point3::new(
                rng.random_range(-0.1..0.1),
                rng.random_range(-0.1..0.1),
                1.0 + rng.random_range(-0.1..0.1),
            );
            let roll = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
            let Some(base) = look_at(centre, target) else {
                continue;
            };
            let pose = base * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll);
            if pose.rotation.angle() <= max_rotation_rad && self.sees_all(&pose, 0.1) {
                return Ok(pose);
            }
        }
        Err(EyeInHandSweepError::NoInitialPose(DRAWS))
    }
}

/// A uniform random unit vector.
pub(super) fn unit_vector(rng: &mut Pcg64Mcg) -> Vector3<f64> {
    loop {
        let v = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let n = v.norm();
        if n > 1e-3 && n <= 1.0 {
            return v / n;
        }
    }
}

/// `world_from_camera` of a camera at `centre` whose optical axis points at
/// `target`, with image-down as close to world +y as possible (world +x
/// when the axis is along y); `None` when `centre` is `target`.
fn look_at(centre: Point3<f64>, target: Point3<f64>) -> Option<Pose> {
    let forward = target - centre;
    let down = if forward.normalize().cross(&Vector3::y()).norm() > 1e-6 {
        Vector3::y()
    } else {
        Vector3::x()
    };
    let rotation = rotation_looking_along(&forward, &down)?;
    Some(pose_from_parts(rotation, centre))
}
