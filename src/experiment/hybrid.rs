//! The eye-in-hand reproduction of Malis's Section 4: a kinematic plant, the
//! paper's scenario, and the Monte-Carlo sweep over calibration errors.
//!
//! **World.** The world frame is the REFERENCE camera frame F* (z forward,
//! x right, y down): the desired TRUE camera pose is the identity, and the
//! object is 16 points in a box about 1 m in front of it. The desired
//! end-effector pose follows from the true hand-eye.
//!
//! **Kinematic plant** ([`KinematicPlant`]): the end-effector integrates its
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

// `!(x > 0.0)` is deliberate throughout: it is also true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::Completed;
use crate::cancel::CancelFlag;

use nalgebra::{
    Isometry3, Point3, Rotation3, Translation3, Unit, UnitQuaternion, Vector2, Vector3,
};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;

use crate::camera::calibration::Believed;
use crate::camera::calibration::HandEyeMiscalibration;
use crate::camera::{CameraError, Intrinsics, PinholeCamera};
use crate::geometry::Twist;
use crate::geometry::{Pose, pose_from_parts, skew};
use crate::servo::malis::{ROTATION_FROZEN, StabilityCondition, stability_condition};
use crate::servo::{
    EyeInHandBelief, EyeInHandLaw, EyeInHandSettings, LawClock, PointFeatures, eye_in_hand_law,
};
use crate::vision::two_view::theta_u;

/// Why a scenario or sweep could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum HybridError {
    /// A camera could not be built.
    #[error("invalid camera: {0}")]
    Camera(#[from] CameraError),
    /// No acceptable initial pose was found.
    #[error("no initial pose with every point in view after {0} draws")]
    NoInitialPose(usize),
}

/// The object, the true mounted camera and the image it must stay in.
#[derive(Clone, Debug)]
pub struct Scene {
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

impl Scene {
    /// Section 4: 16 points uniform in a 0.4 m cube centred 1 m in front of
    /// the reference camera (seed 9), point 9 as reference; f = 800 px,
    /// 640×480, principal point at the centre; the camera 12 cm in front of
    /// the flange, 5 cm off its axis, rotated 30° about (1, 2, 0)/√5.
    pub fn section4() -> Result<Self, HybridError> {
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

    fn in_image(&self, pixel: &Vector2<f64>) -> bool {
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
        let base = look_at(centre, target);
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
    ) -> Result<Pose, HybridError> {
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
            let pose =
                look_at(centre, target) * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll);
            if pose.rotation.angle() <= max_rotation_rad && self.sees_all(&pose, 0.1) {
                return Ok(pose);
            }
        }
        Err(HybridError::NoInitialPose(DRAWS))
    }
}

/// A uniform random unit vector.
fn unit_vector(rng: &mut Pcg64Mcg) -> Vector3<f64> {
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
/// `target`, with image-down as close to world +y as possible.
fn look_at(centre: Point3<f64>, target: Point3<f64>) -> Pose {
    let z = (target - centre).normalize();
    let down = if z.cross(&Vector3::y()).norm() > 1e-6 {
        Vector3::y()
    } else {
        Vector3::x()
    };
    let x = down.cross(&z).normalize();
    let y = z.cross(&x);
    let rotation = Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[x, y, z]));
    pose_from_parts(rotation, centre)
}

/// The exponential of a twist held for `dt`: the pose of the moving frame
/// at `dt` in the frame it started in (twist in that frame).
pub fn exp_twist(twist: &Twist, dt: f64) -> Pose {
    let phi = twist.angular * dt;
    let rho = twist.linear * dt;
    let theta = phi.norm();
    let k = skew(&phi);
    let v = if theta < 1e-6 {
        nalgebra::Matrix3::identity() + 0.5 * k + k * k / 6.0
    } else {
        nalgebra::Matrix3::identity()
            + (1.0 - theta.cos()) / (theta * theta) * k
            + (theta - theta.sin()) / (theta * theta * theta) * k * k
    };
    Isometry3::from_parts(
        Translation3::from(v * rho),
        UnitQuaternion::from_scaled_axis(phi),
    )
}

/// How the end-effector moves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KinematicPlant {
    /// Control and integration step, s.
    pub dt_s: f64,
    /// Duration of a run, s.
    pub t_max_s: f64,
}

impl Default for KinematicPlant {
    fn default() -> Self {
        Self {
            dt_s: 0.02,
            t_max_s: 40.0,
        }
    }
}

/// What the controller believes.
#[derive(Clone, Debug)]
pub struct Calibration {
    /// Believed intrinsics and believed `effector_from_camera`.
    pub believed: Believed<PinholeCamera>,
    /// Ẑ*/Z*: the believed reference depths over the true ones.
    pub depth_scale: f64,
}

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

    /// The calibration at `level` s: intrinsics ±60 s %, hand-eye 30 s °
    /// and 20 s cm, reference depth ±30 s %.
    pub fn at_level(&self, scene: &Scene, level: f64) -> Result<Calibration, HybridError> {
        let k = [
            0.6 * level * self.intrinsics[0],
            0.6 * level * self.intrinsics[1],
        ];
        let intrinsics = scene.mounted.intrinsics();
        let errors = HandEyeMiscalibration {
            fx: k[0],
            fy: k[1],
            du_px: 0.6 * level * self.intrinsics[2] * intrinsics.cx,
            dv_px: 0.6 * level * self.intrinsics[3] * intrinsics.cy,
            rotation: Rotation3::from_axis_angle(
                &Unit::new_normalize(self.rotation_axis),
                (30.0 * level * self.rotation_fraction).to_radians(),
            ),
            translation_m: self.translation_direction * 0.2 * level * self.translation_fraction,
        };
        Ok(Calibration {
            believed: errors.believe_mounted(&scene.mounted)?,
            depth_scale: 1.0 + 0.3 * level * self.depth,
        })
    }
}

/// The calibration error of Section 4: fx +50 %, fy −40 %, cx +50 %,
/// cy −40 %, hand-eye rotation 20° about (1, 1, 1)/√3, translation 20 cm
/// along (1, −1, 1)/√3, reference depth +20 %.
pub fn section4_calibration(scene: &Scene) -> Result<Calibration, HybridError> {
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
    Ok(Calibration {
        believed: errors.believe_mounted(&scene.mounted)?,
        depth_scale: 1.2,
    })
}

/// One step of a recorded run.
#[derive(Clone, Debug)]
pub struct Sample {
    /// Time, s.
    pub t_s: f64,
    /// The TRUE pixels of the points.
    pub pixels: Vec<Vector2<f64>>,
    /// The TRUE camera pose.
    pub world_from_camera: Pose,
    /// e_ν (zero for the baselines).
    pub e_nu: Vector3<f64>,
    /// e_ω, tracked (zero for the baselines).
    pub e_omega: Vector3<f64>,
    /// The commanded end-effector twist.
    pub twist: Twist,
    /// Whether the switching rule froze the rotation.
    pub rotation_frozen: bool,
}

impl Sample {
    /// The true translation error: the camera centre in the reference frame, m.
    pub fn translation_error(&self) -> Vector3<f64> {
        self.world_from_camera.translation.vector
    }

    /// The true rotation error: θu of `reference_from_camera`, rad.
    pub fn rotation_error(&self) -> Vector3<f64> {
        theta_u(&self.world_from_camera.rotation.to_rotation_matrix())
    }
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Outcome {
    /// Pose error within 1 mm and 0.1° at t_max (or certified early).
    Converged {
        /// When it stopped, s.
        time_s: f64,
    },
    /// Still too far at t_max.
    NotConverged {
        /// Translation error at the end, m.
        translation_m: f64,
        /// Rotation error at the end, rad.
        rotation_rad: f64,
    },
    /// A point came within 1 cm of the camera plane or behind it.
    PointBehind {
        /// When, s.
        time_s: f64,
    },
    /// The law produced no command.
    Halted {
        /// When, s.
        time_s: f64,
    },
    /// The error grew beyond 100 m.
    Diverged {
        /// When, s.
        time_s: f64,
    },
}

impl Outcome {
    /// Success in the sweep's sense.
    pub fn success(&self) -> bool {
        matches!(self, Outcome::Converged { .. })
    }
}

/// The result of one run.
#[derive(Clone, Debug)]
pub struct RunResult {
    /// How it ended.
    pub outcome: Outcome,
    /// Every point in front of the camera at every step.
    pub always_in_front: bool,
    /// Every point inside the image at every step.
    pub always_in_image: bool,
    /// Translation error at the end, m.
    pub final_translation_m: f64,
    /// Rotation error at the end, rad.
    pub final_rotation_rad: f64,
    /// The steps, when recorded.
    pub samples: Vec<Sample>,
}

/// Pose error thresholds of success.
pub const SUCCESS_TRANSLATION_M: f64 = 1e-3;
/// 0.1°.
pub const SUCCESS_ROTATION_RAD: f64 = 0.1 * std::f64::consts::PI / 180.0;

/// Runs `law` from `initial_world_from_camera` (TRUE camera) with the
/// calibration `calibration`; records every step when `record`.
#[allow(clippy::too_many_arguments)] // the run's inputs, each named at the call
pub fn simulate(
    scene: &Scene,
    calibration: &Calibration,
    law: EyeInHandLaw,
    settings: &EyeInHandSettings,
    plant: &KinematicPlant,
    initial_world_from_camera: &Pose,
    early_exit: bool,
    record: bool,
) -> RunResult {
    let reference_px = scene.reference_image();
    let believed = EyeInHandBelief {
        camera: calibration.believed,
        reference_depths_m: scene
            .reference_depths()
            .iter()
            .map(|z| z * calibration.depth_scale)
            .collect(),
    };
    let mut law_state = eye_in_hand_law(
        law,
        &EyeInHandSettings {
            reference_point: scene.reference_point,
            ..*settings
        },
    );
    let mut features = PointFeatures {
        ids: (0..scene.points.len()).collect(),
        current_px: Vec::with_capacity(scene.points.len()),
        reference_px: reference_px.clone(),
    };
    let effector_from_camera = *scene.effector_from_camera();
    let camera_from_effector = effector_from_camera.inverse();
    let mut world_from_effector = initial_world_from_camera * camera_from_effector;
    let steps = (plant.t_max_s / plant.dt_s).round() as usize;
    let mut always_in_image = true;
    let mut samples = Vec::new();
    let result =
        |outcome: Outcome, pose: &Pose, in_front: bool, in_image: bool, samples: Vec<Sample>| {
            RunResult {
                outcome,
                always_in_front: in_front,
                always_in_image: in_image,
                final_translation_m: pose.translation.vector.norm(),
                final_rotation_rad: pose.rotation.angle(),
                samples,
            }
        };
    for step in 0..=steps {
        let t_s = step as f64 * plant.dt_s;
        let world_from_camera = world_from_effector * effector_from_camera;
        let camera = scene.camera_at(&world_from_camera);
        let mut pixels = Vec::with_capacity(scene.points.len());
        let mut in_front = true;
        for p in &scene.points {
            let q = camera.point_in_camera(p);
            in_front &= q.z > 0.01;
            let pixel = camera.pixel_of_camera_point(&q);
            always_in_image &= scene.in_image(&pixel);
            pixels.push(pixel);
        }
        let translation = world_from_camera.translation.vector.norm();
        let rotation = world_from_camera.rotation.angle();
        if !in_front {
            return result(
                Outcome::PointBehind { time_s: t_s },
                &world_from_camera,
                false,
                false,
                samples,
            );
        }
        if translation > 100.0 {
            return result(
                Outcome::Diverged { time_s: t_s },
                &world_from_camera,
                true,
                always_in_image,
                samples,
            );
        }
        if early_exit
            && translation < 0.01 * SUCCESS_TRANSLATION_M
            && rotation < 0.01 * SUCCESS_ROTATION_RAD
        {
            return result(
                Outcome::Converged { time_s: t_s },
                &world_from_camera,
                true,
                always_in_image,
                samples,
            );
        }
        if step == steps {
            let outcome = if translation < SUCCESS_TRANSLATION_M && rotation < SUCCESS_ROTATION_RAD
            {
                Outcome::Converged { time_s: t_s }
            } else {
                Outcome::NotConverged {
                    translation_m: translation,
                    rotation_rad: rotation,
                }
            };
            return result(outcome, &world_from_camera, true, always_in_image, samples);
        }
        let halted = |samples| RunResult {
            outcome: Outcome::Halted { time_s: t_s },
            always_in_front: true,
            always_in_image,
            final_translation_m: translation,
            final_rotation_rad: rotation,
            samples,
        };
        features.current_px.clone_from(&pixels);
        let clock = LawClock {
            t_s,
            dt_s: plant.dt_s,
        };
        let Ok(command) = law_state.command(&features, &believed, clock) else {
            return halted(samples);
        };
        let twist = command.twist.twist;
        if record {
            let (e_nu, e_omega) = if law.is_hybrid() {
                (
                    command.task_error.fixed_rows::<3>(0).into_owned(),
                    command.task_error.fixed_rows::<3>(3).into_owned(),
                )
            } else {
                (Vector3::zeros(), Vector3::zeros())
            };
            samples.push(Sample {
                t_s,
                pixels,
                world_from_camera,
                e_nu,
                e_omega,
                twist,
                rotation_frozen: command.note == ROTATION_FROZEN,
            });
        }
        world_from_effector *= exp_twist(&twist, plant.dt_s);
        world_from_effector.rotation.renormalize();
    }
    unreachable!("the loop returns at its last step")
}

/// One (law, level) row of the sweep.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SweepCounts {
    /// Successful runs.
    pub success: usize,
    /// Runs.
    pub total: usize,
    /// Runs with every point in front of the camera throughout.
    pub in_front: usize,
    /// Runs with every point inside the image throughout.
    pub in_image: usize,
    /// Failed runs.
    pub failures: usize,
    /// Failed runs whose calibration satisfies the stability condition.
    pub failures_condition_held: usize,
    /// Runs whose calibration satisfies the stability condition.
    pub condition_held: usize,
    /// Failures by kind: a point behind the camera, halted, diverged, still
    /// away at the end.
    pub behind: usize,
    /// Halted.
    pub halted: usize,
    /// Diverged.
    pub diverged: usize,
    /// Still away at t_max.
    pub away: usize,
}

impl SweepCounts {
    fn add(&mut self, run: &RunResult, condition: &StabilityCondition) {
        let held = condition.holds();
        self.total += 1;
        self.condition_held += usize::from(held);
        self.in_front += usize::from(run.always_in_front);
        self.in_image += usize::from(run.always_in_image);
        match run.outcome {
            Outcome::Converged { .. } => self.success += 1,
            other => {
                self.failures += 1;
                self.failures_condition_held += usize::from(held);
                match other {
                    Outcome::PointBehind { .. } => self.behind += 1,
                    Outcome::Halted { .. } => self.halted += 1,
                    Outcome::Diverged { .. } => self.diverged += 1,
                    _ => self.away += 1,
                }
            }
        }
    }

    fn merge(&mut self, other: &SweepCounts) {
        self.success += other.success;
        self.total += other.total;
        self.in_front += other.in_front;
        self.in_image += other.in_image;
        self.failures += other.failures;
        self.failures_condition_held += other.failures_condition_held;
        self.condition_held += other.condition_held;
        self.behind += other.behind;
        self.halted += other.halted;
        self.diverged += other.diverged;
        self.away += other.away;
    }

    /// Success share, percent.
    pub fn percent(&self) -> f64 {
        100.0 * self.success as f64 / self.total.max(1) as f64
    }
}

/// One row of `results.csv`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SweepRow {
    /// The law.
    pub law: EyeInHandLaw,
    /// The calibration error level s.
    pub level: f64,
    /// The counts.
    pub counts: SweepCounts,
}

/// The Monte-Carlo sweep (module docs).
#[derive(Clone, Debug)]
pub struct HybridSweep {
    /// Laws to compare.
    pub laws: Vec<EyeInHandLaw>,
    /// Calibration error levels s in [0, 1].
    pub levels: Vec<f64>,
    /// Trials per level (the same initial poses and unit draws at every level).
    pub trials: usize,
    /// Seed of the trials.
    pub seed: u64,
    /// The plant.
    pub plant: KinematicPlant,
    /// The laws' tuning.
    pub settings: EyeInHandSettings,
    /// Largest initial translation, m.
    pub max_translation_m: f64,
    /// Largest initial rotation, rad.
    pub max_rotation_rad: f64,
    /// Stop runs once certified converged (module docs).
    pub early_exit: bool,
}

impl HybridSweep {
    /// The default sweep: all five laws, levels 0, 0.25, 0.5, 0.75, 1, 500
    /// trials, seed 1, initial poses up to 1 m and 120°.
    pub fn new(trials: usize, levels: Vec<f64>, seed: u64) -> Self {
        Self {
            laws: EyeInHandLaw::ALL.to_vec(),
            levels,
            trials,
            seed,
            plant: KinematicPlant::default(),
            settings: EyeInHandSettings::default(),
            max_translation_m: 1.0,
            max_rotation_rad: 120f64.to_radians(),
            early_exit: true,
        }
    }

    /// Runs in the sweep: laws × levels × trials (`on_run_done` is called
    /// once per run).
    pub fn run_count(&self) -> usize {
        self.laws.len() * self.levels.len() * self.trials
    }

    /// The initial pose and the unit calibration draw of trial `index`.
    pub fn trial(
        &self,
        scene: &Scene,
        index: usize,
    ) -> Result<(Pose, CalibrationDraw), HybridError> {
        let mut rng = Pcg64Mcg::seed_from_u64(
            self.seed
                .wrapping_mul(0x9E37_79B9_7F4A_7C15)
                .wrapping_add(index as u64),
        );
        let pose =
            scene.random_initial_pose(&mut rng, self.max_translation_m, self.max_rotation_rad)?;
        Ok((pose, CalibrationDraw::sample(&mut rng)))
    }

    /// Runs every (level, trial) in parallel over all cores; rows in the
    /// order law × level.
    pub fn run(
        &self,
        scene: &Scene,
        on_run_done: &(dyn Fn() + Sync),
        cancel: &CancelFlag,
    ) -> Result<Completed<SweepRow>, HybridError> {
        let trials: Vec<(Pose, CalibrationDraw)> = (0..self.trials)
            .into_par_iter()
            .map(|i| self.trial(scene, i))
            .collect::<Result<_, _>>()?;
        let cases: Vec<(usize, usize)> = (0..self.levels.len())
            .flat_map(|level| (0..self.trials).map(move |trial| (level, trial)))
            .collect();
        let per_case: Vec<Option<Vec<SweepCounts>>> = cases
            .par_iter()
            .map(|&(level_index, trial)| {
                if cancel.is_cancelled() {
                    return Ok(None);
                }
                let level = self.levels[level_index];
                let (pose, draw) = &trials[trial];
                let calibration = draw.at_level(scene, level)?;
                let condition = stability_condition(
                    scene.mounted.intrinsics(),
                    scene.effector_from_camera(),
                    &calibration.believed,
                );
                Ok(self
                    .laws
                    .iter()
                    .map(|&law| {
                        let run = simulate(
                            scene,
                            &calibration,
                            law,
                            &self.settings,
                            &self.plant,
                            pose,
                            self.early_exit,
                            false,
                        );
                        on_run_done();
                        let mut counts = SweepCounts::default();
                        counts.add(&run, &condition);
                        counts
                    })
                    .collect::<Vec<_>>()
                    .into())
            })
            .collect::<Result<_, HybridError>>()?;
        let skipped = per_case.iter().filter(|case| case.is_none()).count() * self.laws.len();
        let mut rows = Vec::new();
        for (law_index, &law) in self.laws.iter().enumerate() {
            for (level_index, &level) in self.levels.iter().enumerate() {
                let mut counts = SweepCounts::default();
                for (case, (l, _)) in per_case.iter().zip(&cases) {
                    if let Some(case) = case
                        && *l == level_index
                    {
                        counts.merge(&case[law_index]);
                    }
                }
                rows.push(SweepRow { law, level, counts });
            }
        }
        Ok(Completed { rows, skipped })
    }
}
