//! The closed loop: physics, cameras, perception and control, as stages
//! with explicit inputs and outputs, run in one of two modes.
//!
//! ```text
//! physics (1 kHz) ──ArmState──▶ camera (30 Hz: render + read-back)
//!     ▲                               │ Capture (frames, the state they show)
//!     │                               ▼
//!     │                         faults (drop, delay, noise)
//!     │                               │
//!     └──joint velocities── control ◀─┴─ perception (blobs, tracks)
//!                   (law → twist → resolution)
//! ```
//!
//! - [`Mode::Lockstep`]: one thread, simulated time. Every camera period the
//!   scene is rendered at the current state, perceived, and the command is
//!   applied before the next physics step (no simulated processing
//!   latency; `faults.delay_frames` adds one). Output is bit-identical for a
//!   scenario and seed.
//! - [`Mode::Realtime`]: physics paced to the wall clock on the calling
//!   thread, the camera stage and the perception + control stages on their
//!   own threads. They talk through crossbeam channels of capacity one with
//!   a latest-wins policy: a stale state or frame set is replaced, never
//!   queued, and each replacement is counted as a missed deadline of the
//!   stage that was too slow.
//!
//! **Holding.** The loop never acts on a missing measurement: a cycle
//! without fresh features issues no command. The last command is held for
//! at most `runtime.command_timeout_s` (so one dropped frame does not jerk
//! the arm), then the joints are commanded to rest; with no fresh command
//! for `runtime.lost_timeout_s` the run stops with the reason.
//!
//! **Truth.** The simulator knows where the gripper marker and the wrist
//! camera really are; the log and the summary report those TRUE errors
//! next to the image errors the law sees. The law never sees them.

mod animation;
mod camera;
mod closed_loop;
mod control;
mod error;
mod faults;
mod frames;
mod handoff;
mod lockstep;
mod perception;
mod plots;
mod realtime;
#[cfg(feature = "rerun")]
mod rerun_recording;
mod run;
mod run_dir;
mod run_log;
mod settle;
mod summary;
mod supervisor;
pub mod task;
pub mod timing;

use std::time::Duration;

use nalgebra::DVector;

pub use crate::scenario::Mode;
pub use camera::{CameraStage, ViewExtras, ViewImages};
pub use closed_loop::{Loop, LoopState, TaskContext, WindowedCycle};
pub use control::{Control, ControlOutput};
pub use error::RuntimeError;
pub use faults::{Delivery, FaultInjector, FeatureNoise, fault_seed};
pub use frames::FrameSink;
pub use handoff::RowTap;
pub use perception::{
    EyeInHandPerception, ObjectProjection, ProjectedCamera, StereoPerception, StereoProjection,
    StereoSeen, StereoTracking, match_markers,
};
pub use run::Run;
pub use run_dir::{run_to_dir, write_outputs};
pub use run_log::LogRow;
pub use settle::Settling;
pub use summary::RunSummary;
pub use task::{Convergence, CycleStatus, ImageFeature, Task, TaskCycle, TaskLaw, TrueError};
pub use timing::{LatencyStats, Stage, Timings};

use crate::cancel::CancelFlag;
use crate::geometry::Pose;
use crate::physics::{ArmSimulation, LinkTrajectory};
use crate::render::{Frame, Readout};
use crate::servo::guard::LawFault;

/// What the physics stage hands the camera stage: the arm at one instant.
#[derive(Clone, Debug)]
pub struct ArmState {
    /// Simulated time, s.
    pub t_s: f64,
    /// Measured joint positions.
    pub q: DVector<f64>,
    /// Measured joint velocities.
    pub q_dot: DVector<f64>,
    /// `world_from_link` of every link.
    pub world_from_link: Vec<Pose>,
    /// The joints whose motor was saturated at its effort limit in the
    /// last physics step.
    pub saturated: Vec<usize>,
    /// Every link's pose over the recent past, up to `t_s`: what a camera
    /// integrating its exposure renders (empty when no camera does,
    /// [`CameraStage::exposure_window_s`]).
    pub recent_links: LinkTrajectory,
}

impl ArmState {
    /// The arm of `physics` now.
    pub fn measure(physics: &ArmSimulation) -> Self {
        Self {
            t_s: physics.time_s(),
            q: physics.joint_positions(),
            q_dot: physics.joint_velocities(),
            world_from_link: physics.link_poses(),
            saturated: physics.saturated_joints(),
            recent_links: physics.recent_links(),
        }
    }
}

/// One frame set: what every camera saw at `state`.
#[derive(Clone, Debug)]
pub struct Capture {
    /// The frame index (0, 1, ... at the camera rate).
    pub index: u64,
    /// The arm when the frames were taken.
    pub state: ArmState,
    /// One frame per camera, in [`CameraStage::names`] order.
    pub frames: Vec<Frame>,
    /// What of each frame was rendered for this capture (in frame order;
    /// empty: every frame whole). A frame read in a window holds stale
    /// pixels outside it; a skipped one holds an older image.
    pub readouts: Vec<Readout>,
    /// Drawing time.
    pub render_time: Duration,
    /// Read-back time.
    pub readback_time: Duration,
}

impl Capture {
    /// Whether the frame at `index` was rendered whole for this capture.
    pub fn is_whole(&self, index: usize) -> bool {
        self.readouts.get(index).is_none_or(|r| *r == Readout::Full)
    }

    /// Whether every frame was.
    pub fn is_all_whole(&self) -> bool {
        (0..self.frames.len()).all(|index| self.is_whole(index))
    }
}

/// Why a run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum StopReason {
    /// The scenario's duration elapsed.
    Duration,
    /// The TRUE error stayed within tolerance for `task.settle_s`.
    Converged,
    /// No fresh command for `runtime.lost_timeout_s`; the detail says what
    /// was missing.
    FeaturesLost(String),
    /// Ctrl-C.
    Interrupted,
    /// The law panicked, returned a twist that is not finite, or ran over
    /// its time budget (`runtime.law_budget_s`).
    LawError(LawFault),
}

impl StopReason {
    /// The name in `summary.json`.
    pub fn name(&self) -> &'static str {
        match self {
            StopReason::Duration => "duration",
            StopReason::Converged => "converged",
            StopReason::FeaturesLost(_) => "features_lost",
            StopReason::Interrupted => "interrupted",
            StopReason::LawError(_) => "law_error",
        }
    }
}

/// Missed deadlines, per stage.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct DeadlineMisses {
    /// Physics steps that started more than one step late.
    pub physics: u64,
    /// Frame sets not rendered within one camera period (realtime: a state
    /// replaced before the camera stage took it).
    pub camera: u64,
    /// Commands issued more than one camera period after the images were
    /// available (realtime: a frame set replaced before perception took it).
    pub control: u64,
    /// Cycles whose law alone ran over its budget (`runtime.law_budget_s`,
    /// on the wall clock): counted here and not as the camera's or
    /// control's.
    pub law: u64,
}

impl DeadlineMisses {
    /// All of them.
    pub fn total(&self) -> u64 {
        self.physics + self.camera + self.control + self.law
    }
}

/// Everything a run produced.
#[derive(Debug)]
pub struct RunRecord {
    /// The law that ran.
    pub law: String,
    /// One row per camera cycle.
    pub rows: Vec<LogRow>,
    /// Stage timings.
    pub timings: Timings,
    /// Missed deadlines.
    pub deadline_misses: DeadlineMisses,
    /// Why it ended.
    pub stop: StopReason,
    /// Simulated time reached, s.
    pub sim_time_s: f64,
    /// Wall-clock time of the loop, s.
    pub wall_time_s: f64,
    /// Frame sets captured, dropped by the faults, and saved as PNG.
    pub frames_captured: u64,
    /// Dropped by `faults.drop_probability`.
    pub frames_dropped: u64,
    /// Frame sets written as PNGs.
    pub frames_saved: u64,
    /// Frame sets handed to the animation (its frames).
    pub frames_animated: u64,
    /// Every camera rendered: its name and image size, in frame order.
    pub camera_sizes: Vec<(String, (u32, u32))>,
}

/// Runs a built loop to its end in `mode`, calling `progress` with the
/// simulated time now and then and handing frames to `frames` at the
/// scenario's stride; stops early when `cancel` is raised.
pub fn run(
    mut looped: Loop,
    mode: Mode,
    frames: &mut FrameSink,
    progress: &(dyn Fn(f64) + Sync),
    cancel: &CancelFlag,
) -> Result<RunRecord, RuntimeError> {
    match mode {
        Mode::Lockstep => lockstep::run(&mut looped, frames, progress, cancel),
        Mode::Realtime => realtime::run(looped, frames, progress, cancel),
    }
}
