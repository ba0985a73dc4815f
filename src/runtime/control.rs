//! The control stage: the task's twist, world frame, resolved into joint
//! velocities at the MEASURED joint positions, with its statuses.

use std::time::{Duration, Instant};

use nalgebra::{DVector, Vector6};

use super::task::{CycleStatus, ImageFeature, TaskCycle};
use crate::geometry::Pose;
use crate::robot::resolve::{JointVelocityCommand, ResolveParams, resolve_twist};
use crate::robot::{RobotError, RobotModel};

/// What one control cycle produced.
#[derive(Clone, Debug)]
pub struct ControlOutput {
    /// What happened.
    pub status: CycleStatus,
    /// The commanded twist of the servo point, world frame, (v, ω).
    pub twist_in_world: Option<Vector6<f64>>,
    /// The joint velocities and what resolution did to them.
    pub command: Option<JointVelocityCommand>,
    /// The task's image error, px (NaN when unmeasured).
    pub image_error_px: f64,
    /// The task's image features, measured and desired.
    pub features: Vec<ImageFeature>,
    /// Time in detection.
    pub detection_time: Duration,
    /// Time in the law.
    pub law_time: Duration,
    /// Time in the resolution.
    pub resolve_time: Duration,
}

/// The resolution stage.
pub struct Control {
    model: RobotModel,
    world_from_base: Pose,
    params: ResolveParams,
}

impl Control {
    /// The stage for `model` standing at `world_from_base`.
    pub fn new(model: RobotModel, world_from_base: Pose) -> Self {
        Self {
            model,
            world_from_base,
            params: ResolveParams::default(),
        }
    }

    /// Resolves a task cycle's twist at the measured joints `q`.
    pub fn resolve(&self, cycle: TaskCycle, q: &DVector<f64>) -> Result<ControlOutput, RobotError> {
        let start = Instant::now();
        let command = match &cycle.twist_in_world {
            Some((point, twist)) => Some(resolve_twist(
                &self.model,
                &self.world_from_base,
                point,
                q.as_slice(),
                twist,
                &self.params,
            )?),
            None => None,
        };
        Ok(ControlOutput {
            status: cycle.status,
            twist_in_world: cycle.twist_in_world.map(|(_, twist)| twist),
            command,
            image_error_px: cycle.image_error_px,
            features: cycle.features,
            detection_time: cycle.detection_time,
            law_time: cycle.law_time,
            resolve_time: start.elapsed(),
        })
    }
}
