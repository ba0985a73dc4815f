//! [`RuntimeError`]: why a loop could not be built or run, by the stage
//! that failed.

use thiserror::Error;

#[cfg(doc)]
use super::Task;
use crate::camera::CameraError;
use crate::physics::PhysicsError;
use crate::render::RenderError;
use crate::robot::RobotError;
use crate::vision::VisionError;

/// Why a loop could not be built or run.
#[derive(Debug, Error)]
pub enum RuntimeError {
    /// The renderer failed.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// The detector or tracker refused its input.
    #[error(transparent)]
    Vision(#[from] VisionError),
    /// The robot model refused a configuration.
    #[error(transparent)]
    Robot(#[from] RobotError),
    /// The physics world could not be built.
    #[error(transparent)]
    Physics(#[from] PhysicsError),
    /// A believed camera is invalid.
    #[error(transparent)]
    Camera(#[from] CameraError),
    /// The scenario cannot be run as written.
    #[error("{key}: {problem}")]
    Setup {
        /// The scenario key at fault.
        key: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// An output could not be written.
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    /// The scenario could not be read or resolved into a cell.
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    /// A stage of the stereo task was asked of a cell of another task.
    #[error("task.kind: {0}")]
    NotStereo(#[from] crate::scenario::NotStereoTask),
    /// A loop could not be saved, or a saved state not restored
    /// ([`Loop::save`](super::Loop::save), [`Loop::restore`](super::Loop::restore)).
    #[error("{0}")]
    State(String),
    /// A user's task failed in its cycle ([`Task::cycle`]): its own error.
    #[error("task: {0}")]
    Task(#[source] Box<dyn std::error::Error + Send + Sync>),
}
