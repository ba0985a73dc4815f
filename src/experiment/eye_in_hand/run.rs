//! One run: the law in the loop with the plant, from an initial pose to its
//! outcome, optionally recorded step by step.

use nalgebra::{Vector2, Vector3};

use super::calibration::BelievedCalibration;
use super::plant::PosePlant;
use super::scene::EyeInHandScene;
use crate::geometry::{Pose, Twist};
use crate::servo::malis::ROTATION_FROZEN;
use crate::servo::{
    EyeInHandBelief, EyeInHandFeatures, EyeInHandLaw, EyeInHandSettings, LawClock, LawCommand,
    eye_in_hand_law,
};
use crate::vision::two_view::theta_u;

/// One step of a recorded run.
#[derive(Clone, Debug)]
pub struct TrajectorySample {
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

impl TrajectorySample {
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
pub enum EyeInHandOutcome {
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

impl EyeInHandOutcome {
    /// The outcome's name in `case_results.csv`.
    pub fn kind(&self) -> &'static str {
        match self {
            EyeInHandOutcome::Converged { .. } => "converged",
            EyeInHandOutcome::NotConverged { .. } => "not_converged",
            EyeInHandOutcome::PointBehind { .. } => "point_behind",
            EyeInHandOutcome::Halted { .. } => "halted",
            EyeInHandOutcome::Diverged { .. } => "diverged",
        }
    }

    /// Success in the sweep's sense.
    pub fn success(&self) -> bool {
        matches!(self, EyeInHandOutcome::Converged { .. })
    }
}

/// The result of one run.
#[derive(Clone, Debug)]
pub struct RunResult {
    /// How it ended.
    pub outcome: EyeInHandOutcome,
    /// Every point in front of the camera at every step.
    pub always_in_front: bool,
    /// Every point inside the image at every step.
    pub always_in_image: bool,
    /// Translation error at the end, m.
    pub final_translation_m: f64,
    /// Rotation error at the end, rad.
    pub final_rotation_rad: f64,
    /// The steps, when recorded.
    pub samples: Vec<TrajectorySample>,
}

/// Pose error thresholds of success.
pub const SUCCESS_TRANSLATION_M: f64 = 1e-3;
/// 0.1°.
pub const SUCCESS_ROTATION_RAD: f64 = 0.1 * std::f64::consts::PI / 180.0;

/// Runs `law` from `initial_world_from_camera` (TRUE camera) with the
/// calibration `calibration`; records every step when `record`.
#[allow(clippy::too_many_arguments)] // the run's inputs, each named at the call
pub fn simulate(
    scene: &EyeInHandScene,
    calibration: &BelievedCalibration,
    law: EyeInHandLaw,
    settings: &EyeInHandSettings,
    plant: &PosePlant,
    initial_world_from_camera: &Pose,
    early_exit: bool,
    record: bool,
) -> RunResult {
    let believed = belief(scene, calibration);
    let mut law_state = eye_in_hand_law(
        law,
        &EyeInHandSettings {
            reference_point: scene.reference_point,
            ..*settings
        },
    );
    let mut features = EyeInHandFeatures {
        ids: (0..scene.points.len()).collect(),
        current_px: Vec::with_capacity(scene.points.len()),
        reference_px: scene.reference_image(),
    };
    let effector_from_camera = *scene.effector_from_camera();
    let camera_from_effector = effector_from_camera.inverse();
    let mut world_from_effector = initial_world_from_camera * camera_from_effector;
    let steps = (plant.t_max_s / plant.dt_s).round() as usize;
    let mut always_in_image = true;
    let mut samples = Vec::new();
    for step in 0..=steps {
        let t_s = step as f64 * plant.dt_s;
        let world_from_camera = world_from_effector * effector_from_camera;
        let view = observe(scene, &world_from_camera);
        always_in_image &= view.in_image;
        if let Some(outcome) = judge(&view, &world_from_camera, t_s, early_exit, step == steps) {
            return finish(outcome, &world_from_camera, always_in_image, samples);
        }
        features.current_px.clone_from(&view.pixels);
        let clock = LawClock {
            t_s,
            dt_s: plant.dt_s,
        };
        let Ok(command) = law_state.command(&features, &believed, clock) else {
            let halted = EyeInHandOutcome::Halted { time_s: t_s };
            return finish(halted, &world_from_camera, always_in_image, samples);
        };
        let twist = command.twist.twist;
        if record {
            samples.push(record_step(
                law,
                t_s,
                view.pixels,
                world_from_camera,
                &command,
            ));
        }
        plant.step(&mut world_from_effector, &twist);
    }
    unreachable!("the loop returns at its last step")
}

/// What the law believes: the believed camera and the believed reference
/// depths (the true ones scaled by the calibration's depth error).
fn belief(scene: &EyeInHandScene, calibration: &BelievedCalibration) -> EyeInHandBelief {
    EyeInHandBelief {
        camera: calibration.believed,
        reference_depths_m: scene
            .reference_depths()
            .iter()
            .map(|z| z * calibration.depth_scale)
            .collect(),
    }
}

/// What the TRUE camera sees of the points at one step.
struct View {
    /// The TRUE pixels of the points.
    pixels: Vec<Vector2<f64>>,
    /// Every point more than 1 cm in front of the camera.
    in_front: bool,
    /// Every point inside the image.
    in_image: bool,
}

/// Projects the points with the TRUE camera at `world_from_camera`.
fn observe(scene: &EyeInHandScene, world_from_camera: &Pose) -> View {
    let camera = scene.camera_at(world_from_camera);
    let mut view = View {
        pixels: Vec::with_capacity(scene.points.len()),
        in_front: true,
        in_image: true,
    };
    for p in &scene.points {
        let q = camera.point_in_camera(p);
        view.in_front &= q.z > 0.01;
        let pixel = camera.pixel_of_camera_point(&q);
        view.in_image &= scene.in_image(&pixel);
        view.pixels.push(pixel);
    }
    view
}

/// How the run ends at this step, if it does: a point behind the camera,
/// divergence beyond 100 m, certified convergence (with `early_exit`), or
/// the verdict of the `last` step.
fn judge(
    view: &View,
    world_from_camera: &Pose,
    t_s: f64,
    early_exit: bool,
    last: bool,
) -> Option<EyeInHandOutcome> {
    let translation = world_from_camera.translation.vector.norm();
    let rotation = world_from_camera.rotation.angle();
    if !view.in_front {
        return Some(EyeInHandOutcome::PointBehind { time_s: t_s });
    }
    if translation > 100.0 {
        return Some(EyeInHandOutcome::Diverged { time_s: t_s });
    }
    if early_exit
        && translation < 0.01 * SUCCESS_TRANSLATION_M
        && rotation < 0.01 * SUCCESS_ROTATION_RAD
    {
        return Some(EyeInHandOutcome::Converged { time_s: t_s });
    }
    if last {
        return Some(
            if translation < SUCCESS_TRANSLATION_M && rotation < SUCCESS_ROTATION_RAD {
                EyeInHandOutcome::Converged { time_s: t_s }
            } else {
                EyeInHandOutcome::NotConverged {
                    translation_m: translation,
                    rotation_rad: rotation,
                }
            },
        );
    }
    None
}

/// The result of a run that ended with `outcome` at `world_from_camera`: a
/// point behind the camera counts as out of view and out of the image.
fn finish(
    outcome: EyeInHandOutcome,
    world_from_camera: &Pose,
    always_in_image: bool,
    samples: Vec<TrajectorySample>,
) -> RunResult {
    let in_front = !matches!(outcome, EyeInHandOutcome::PointBehind { .. });
    RunResult {
        outcome,
        always_in_front: in_front,
        always_in_image: in_front && always_in_image,
        final_translation_m: world_from_camera.translation.vector.norm(),
        final_rotation_rad: world_from_camera.rotation.angle(),
        samples,
    }
}

/// The recorded step: what the camera saw, where it was and what the law
/// commanded (e_ν and e_ω are zero for the baselines).
fn record_step(
    law: EyeInHandLaw,
    t_s: f64,
    pixels: Vec<Vector2<f64>>,
    world_from_camera: Pose,
    command: &LawCommand,
) -> TrajectorySample {
    let (e_nu, e_omega) = if law.is_malis() {
        (
            command.task_error.fixed_rows::<3>(0).into_owned(),
            command.task_error.fixed_rows::<3>(3).into_owned(),
        )
    } else {
        (Vector3::zeros(), Vector3::zeros())
    };
    TrajectorySample {
        t_s,
        pixels,
        world_from_camera,
        e_nu,
        e_omega,
        twist: command.twist.twist,
        rotation_frozen: command.note == ROTATION_FROZEN,
    }
}
