//! The benchmark's kinematic mode: the same task, law, belief and faults
//! as the full loop, with the features projected through the TRUE cameras
//! (lens included) instead of rendered and detected, and an ideal plant
//! that moves the effector by the commanded twist, exactly on SE(3), over
//! each camera period. No physics, no joints, no images: what the loop
//! adds on top is what the two modes' reports differ by.
//!
//! The supervisor is the loop's: a cycle without fresh features holds the
//! last command for `runtime.command_timeout_s`, then rests; no fresh
//! command for `runtime.lost_timeout_s` stops the run; within tolerance
//! for `task.settle_s` is converged.

use std::collections::VecDeque;

use nalgebra::{Point3, Vector2};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

use super::CaseError;
use super::metrics::{Sample, TaskGeometry, Trace};
use crate::camera::stereo::StereoImage;
use crate::experiment::eye_in_hand::exp_twist;
use crate::geometry::{Pose, Twist};
use crate::robot::LinkId;
use crate::robot::resolve::ServoPoint;
use crate::runtime::task::{
    eye_in_hand_belief, eye_in_hand_features, stereo_belief, twist_in_world, undistorted,
};
use crate::runtime::{FeatureNoise, Settling, StopReason, TaskLaw, fault_seed};
use crate::scenario::{Cell, MIN_OBJECT_MARKERS, Scenario};
use crate::servo::{LawClock, LawCommand, LawHalt, StereoFeatures};

/// What the ideal plant's camera sees in one cycle: per feature its pixel,
/// `None` where it is out of view.
type Seen = Vec<Option<Vector2<f64>>>;

/// Runs `law` on `scenario`'s task in `cell` with the ideal plant.
pub fn run(
    scenario: &Scenario,
    cell: &Cell,
    geometry: &TaskGeometry,
    law: TaskLaw,
) -> Result<Trace, CaseError> {
    let links = |q: &[f64]| {
        cell.robot
            .forward_kinematics(q, &cell.world_from_base)
            .map(|p| p.world_from_link)
    };
    let start = links(&cell.initial_joints)?;
    let mut plant = Plant::new(scenario, geometry);
    let mut world_from_effector = start[cell.effector_link.0];
    let mut noise = FeatureNoise::of(scenario);
    match law {
        TaskLaw::EyeInHand(mut law) => {
            let wrist = cell.eye_in_hand.ok_or(CaseError::NoWristCamera)?;
            let camera = &cell.cameras[wrist.camera];
            let goal = links(cell.goal_joints.as_deref().ok_or(CaseError::NoGoal)?)?;
            let goal_camera = camera.truth.pinhole(&goal);
            let believed = eye_in_hand_belief(scenario, cell, &start, &goal_camera)?;
            let effector_from_camera = start[cell.effector_link.0].inverse()
                * camera.truth.mount.world_from_camera(&start);
            let (width, height) = camera.size;
            let project = |world_from_camera: &Pose| -> Seen {
                let camera_from_world = world_from_camera.inverse();
                cell.object_points
                    .iter()
                    .map(|p| project_into(&camera.truth, &(camera_from_world * p), width, height))
                    .collect()
            };
            let reference: Vec<Vector2<f64>> = project(goal_camera.world_from_camera())
                .into_iter()
                .collect::<Option<_>>()
                .ok_or(CaseError::MarkerOutOfGoalView)?;
            let lens = camera.believed.distortion;
            let first = scenario.eye_in_hand.reference_point;
            let markers = cell.object_points.len();
            plant.run(
                &mut world_from_effector,
                |world_from_effector, occluded| {
                    if occluded {
                        return vec![None; markers];
                    }
                    let seen = project(&(world_from_effector * effector_from_camera));
                    seen.into_iter()
                        .map(|p| p.map(|p| noise.perturb(p)))
                        .collect()
                },
                |seen, world_from_effector, clock| {
                    if seen.iter().flatten().count() < MIN_OBJECT_MARKERS {
                        return Err(("no_measurement", None));
                    }
                    let features = eye_in_hand_features(first, &lens, &believed, seen, &reference);
                    let command = law
                        .command(&features, &believed, clock)
                        .map_err(halt_status)?;
                    Ok(body_twist(&command, Point3::origin(), world_from_effector))
                },
            )
        }
        TaskLaw::Stereo(mut law) => {
            let stereo = cell.stereo()?;
            let (believed, lenses) = stereo_belief(scenario, cell)?;
            let cameras = stereo.cameras.map(|i| &cell.cameras[i]);
            let tool_in_link = stereo.tool_point.point_in_link;
            let project = |point: &Point3<f64>| -> Seen {
                cameras
                    .iter()
                    .map(|camera| {
                        let in_camera =
                            camera.truth.mount.world_from_camera(&start).inverse() * point;
                        project_into(&camera.truth, &in_camera, camera.size.0, camera.size.1)
                    })
                    .collect()
            };
            let target = project(&stereo.target);
            plant.run(
                &mut world_from_effector,
                |world_from_effector, occluded| {
                    // The tool point in both cameras, then the target; the
                    // card hides the first camera's view.
                    let mut seen = project(&(world_from_effector * tool_in_link));
                    seen.extend(target.iter().copied());
                    if occluded {
                        seen[0] = None;
                        seen[2] = None;
                    }
                    seen.into_iter()
                        .map(|p| p.map(|p| noise.perturb(p)))
                        .collect()
                },
                |seen, world_from_effector, clock| {
                    let image = |a: usize, b: usize| -> Option<StereoImage> {
                        let (left, right) = (seen[a]?, seen[b]?);
                        Some(StereoImage::new(left.x, left.y, right.x, right.y))
                    };
                    let (Some(image), Some(target)) = (image(0, 1), image(2, 3)) else {
                        return Err(("no_measurement", None));
                    };
                    let features = StereoFeatures {
                        image: undistorted(&image, &believed, &lenses),
                        target: undistorted(&target, &believed, &lenses),
                    };
                    let command = law
                        .command(&features, &believed, clock)
                        .map_err(halt_status)?;
                    Ok(body_twist(&command, tool_in_link, world_from_effector))
                },
            )
        }
    }
}

/// The pixel of a point given in camera coordinates through `camera`'s
/// lens, `None` when behind the camera or outside the image.
fn project_into(
    camera: &crate::scenario::CameraSetup,
    point_in_camera: &Point3<f64>,
    width: u32,
    height: u32,
) -> Option<Vector2<f64>> {
    if point_in_camera.z < 0.01 {
        return None;
    }
    let pixel = camera.pixel_of_camera_point(point_in_camera);
    let inside = pixel.x >= -0.5
        && pixel.y >= -0.5
        && pixel.x <= f64::from(width) - 0.5
        && pixel.y <= f64::from(height) - 0.5;
    inside.then_some(pixel)
}

/// What a cycle without a command was: its status, and the law's halt.
type NoCommand = (&'static str, Option<LawHalt>);

/// The status of a law's halt (a missing feature is a missing
/// measurement).
fn halt_status(halt: LawHalt) -> NoCommand {
    match halt {
        LawHalt::MissingFeature(_) => ("no_measurement", Some(halt)),
        halt => ("law_halted", Some(halt)),
    }
}

/// The body twist of the effector (its own axes, at its origin) that moves
/// it as `command` asks, `point_in_effector` being the law's tool point.
fn body_twist(
    command: &LawCommand,
    point_in_effector: Point3<f64>,
    world_from_effector: &Pose,
) -> Twist {
    // The ideal plant has one link, the effector: index 0.
    let effector = LinkId(0);
    let tool = ServoPoint {
        link: effector,
        point_in_link: point_in_effector,
    };
    let (point, twist) = twist_in_world(&command.twist, tool, effector, &[*world_from_effector]);
    let v_point = twist.fixed_rows::<3>(0).into_owned();
    let omega = twist.fixed_rows::<3>(3).into_owned();
    let point_in_world = world_from_effector * point.point_in_link;
    let v_origin =
        v_point + omega.cross(&(world_from_effector.translation.vector - point_in_world.coords));
    let inverse = world_from_effector.rotation.inverse();
    Twist {
        linear: inverse * v_origin,
        angular: inverse * omega,
    }
}

/// The ideal plant's clock, faults and supervisor.
struct Plant<'g> {
    geometry: &'g TaskGeometry,
    period_s: f64,
    duration_s: f64,
    command_timeout_s: f64,
    lost_timeout_s: f64,
    delay_frames: usize,
    drop_probability: f64,
    occlusion: Option<(f64, f64)>,
    rng: Pcg64Mcg,
}

impl<'g> Plant<'g> {
    fn new(scenario: &Scenario, geometry: &'g TaskGeometry) -> Self {
        let f = &scenario.faults;
        Self {
            geometry,
            period_s: 1.0 / scenario.runtime.camera_hz,
            duration_s: scenario.task.duration_s,
            command_timeout_s: scenario.runtime.command_timeout_s,
            lost_timeout_s: scenario.runtime.lost_timeout_s,
            delay_frames: f.delay_frames as usize,
            drop_probability: f.drop_probability,
            occlusion: f
                .occlusion_start_s
                .map(|start| (start, start + f.occlusion_duration_s)),
            rng: Pcg64Mcg::seed_from_u64(fault_seed(scenario) ^ 0x5eed_fa17),
        }
    }

    /// Runs the cycles: `observe` is what the camera sees with the
    /// effector at a pose (the card over it or not), `decide` what the law
    /// makes of a (delayed) view with the effector where it is now.
    fn run(
        &mut self,
        world_from_effector: &mut Pose,
        mut observe: impl FnMut(&Pose, bool) -> Seen,
        mut decide: impl FnMut(&Seen, &Pose, LawClock) -> Result<Twist, NoCommand>,
    ) -> Result<Trace, CaseError> {
        let mut samples = Vec::new();
        let mut delayed: VecDeque<Seen> = VecDeque::new();
        let mut twist = Twist::default();
        let mut last_fresh_s = 0.0;
        let mut settling = Settling::new(self.geometry.settle_s());
        let mut last_missing = String::new();
        let mut last_call_s: Option<f64> = None;
        let steps = (self.duration_s / self.period_s).floor() as usize;
        for step in 0..=steps {
            let t_s = step as f64 * self.period_s;
            let occluded = self
                .occlusion
                .is_some_and(|(from, to)| t_s >= from && t_s < to);
            let seen = observe(world_from_effector, occluded);
            let dropped =
                self.drop_probability > 0.0 && self.rng.random::<f64>() < self.drop_probability;
            let mut status = if dropped { "frame_dropped" } else { "servoing" };
            if !dropped {
                delayed.push_back(seen);
            }
            let delivered = if !dropped && delayed.len() > self.delay_frames {
                delayed.pop_front()
            } else {
                if !dropped {
                    status = "delaying";
                }
                None
            };
            match delivered {
                Some(seen) => {
                    let clock = LawClock {
                        t_s,
                        dt_s: last_call_s.map_or(self.period_s, |last| t_s - last),
                    };
                    last_call_s = Some(t_s);
                    match decide(&seen, world_from_effector, clock) {
                        Ok(commanded) => {
                            twist = commanded;
                            last_fresh_s = t_s;
                        }
                        Err((why, halt)) => {
                            status = why;
                            last_missing = match halt {
                                Some(halt) => format!("{why}: {halt}"),
                                None => why.to_owned(),
                            };
                        }
                    }
                }
                None => last_missing = status.to_owned(),
            }
            let sample = Sample {
                t_s,
                world_from_effector: *world_from_effector,
                q: Vec::new(),
                q_dot: Vec::new(),
                status,
                resolve: String::new(),
            };
            let within = self.geometry.converged_at(&sample);
            samples.push(sample);
            let trace = |samples, stop| Trace {
                samples,
                stop,
                law_fault: None,
            };
            if settling.observe_stop(t_s, within) {
                return Ok(trace(samples, StopReason::Converged));
            }
            let age_s = t_s - last_fresh_s;
            if age_s > self.lost_timeout_s {
                return Ok(trace(samples, StopReason::FeaturesLost(last_missing)));
            }
            if age_s >= self.command_timeout_s - 1e-9 {
                twist = Twist::default();
            }
            *world_from_effector *= exp_twist(&twist, self.period_s);
            world_from_effector.rotation.renormalize();
        }
        Ok(Trace {
            samples,
            stop: StopReason::Duration,
            law_fault: None,
        })
    }
}
