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

mod animate;
mod camera;
mod control;
mod faults;
mod perception;
mod realtime;
mod record;
#[cfg(feature = "rerun")]
mod recording;
mod run;
mod settle;
mod setup;
pub mod task;
pub mod timing;

use std::time::{Duration, Instant};

use nalgebra::DVector;

pub use crate::scenario::Mode;
pub use animate::RowTap;
pub use camera::CameraStage;
pub use control::{Control, ControlOutput};
pub use faults::{Delivery, FaultInjector, FeatureNoise, fault_seed};
pub use perception::{StereoPerception, StereoSeen, WristPerception, match_markers};
pub use record::{FrameSink, Row, RunSummary, write_outputs};
pub use run::Run;
pub use settle::Settling;
pub use setup::{Loop, RuntimeError, TaskContext, WindowedCycle};
pub use task::{Convergence, CycleStatus, ImageFeature, Task, TaskCycle, TaskLaw, TrueError};
pub use timing::{LatencyStats, Stage, Timings};

use crate::cancel::CancelFlag;
use crate::geometry::Pose;
use crate::render::{Frame, Readout};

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
}

/// One frame set: what every camera saw at `state`.
#[derive(Debug)]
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
}

impl StopReason {
    /// The name in `summary.json`.
    pub fn name(&self) -> &'static str {
        match self {
            StopReason::Duration => "duration",
            StopReason::Converged => "converged",
            StopReason::FeaturesLost(_) => "features_lost",
            StopReason::Interrupted => "interrupted",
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
}

impl DeadlineMisses {
    /// All of them.
    pub fn total(&self) -> u64 {
        self.physics + self.camera + self.control
    }
}

/// Everything a run produced.
#[derive(Debug)]
pub struct RunRecord {
    /// The law that ran.
    pub law: String,
    /// One row per camera cycle.
    pub rows: Vec<Row>,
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

/// Decides when to hold and when to stop, from simulated time alone (so
/// lockstep runs stay deterministic). The hold and lost timers run on the
/// physics clock: [`Supervisor::tick`] is called every physics step, so a
/// command is acted on for `runtime.command_timeout_s` and no longer, and a
/// run without fresh commands stops `runtime.lost_timeout_s` after the last
/// one, however slow the cameras.
#[derive(Clone, Debug)]
struct Supervisor {
    command_timeout_s: f64,
    lost_timeout_s: f64,
    settling: Settling,
    last_fresh_s: f64,
    holding: bool,
    last_missing: String,
}

/// What the supervisor says at a physics step.
#[derive(Clone, Debug, PartialEq)]
enum Tick {
    /// Carry on.
    Continue,
    /// The last command has just timed out: command the joints to rest.
    Hold,
    /// No fresh command for the lost timeout: stop.
    Stop(StopReason),
}

impl Supervisor {
    fn new(scenario: &crate::scenario::Scenario) -> Self {
        Self {
            command_timeout_s: scenario.runtime.command_timeout_s,
            lost_timeout_s: scenario.runtime.lost_timeout_s,
            settling: Settling::new(scenario.task.settle_s),
            last_fresh_s: 0.0,
            holding: false,
            last_missing: String::new(),
        }
    }

    /// A fresh command was issued at `t_s`.
    fn fresh(&mut self, t_s: f64) {
        self.last_fresh_s = t_s;
        self.holding = false;
    }

    /// A cycle at `t_s` issued nothing, for `why`.
    fn missing(&mut self, why: &str) {
        self.last_missing = why.to_owned();
    }

    /// The physics step at `t_s`: hold once the last command is
    /// `command_timeout_s` old (up to the step's rounding), stop once it is
    /// `lost_timeout_s` old.
    fn tick(&mut self, t_s: f64) -> Tick {
        let age_s = t_s - self.last_fresh_s;
        if age_s > self.lost_timeout_s {
            Tick::Stop(StopReason::FeaturesLost(self.last_missing.clone()))
        } else if !self.holding && age_s >= self.command_timeout_s - 1e-9 {
            self.holding = true;
            Tick::Hold
        } else {
            Tick::Continue
        }
    }

    /// Whether the joints are held at rest.
    fn holding(&self) -> bool {
        self.holding
    }

    /// Whether the run stops converged at the camera frame at `t_s`, given
    /// whether the TRUE error is within the task's tolerance
    /// ([`Settling`]).
    fn converged(&mut self, t_s: f64, within_tolerance: bool) -> bool {
        self.settling.observe_stop(t_s, within_tolerance)
    }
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
        Mode::Lockstep => run_lockstep(&mut looped, frames, progress, cancel),
        Mode::Realtime => realtime::run(looped, frames, progress, cancel),
    }
}

/// Runs a built loop into the folder `out` as `servocell run` does: PNG
/// frames at the scenario's stride (encoded on a writer thread),
/// `animation.gif` at its animation stride (on another) and the rerun
/// recording `runtime.rerun` if any (on a third), then `log.csv`,
/// `features.csv`, `summary.json` and the plots. The folder must exist. Returns
/// the summary (`interrupted` when `cancel` cut the run short).
pub fn run_to_dir(
    looped: Loop,
    out: &std::path::Path,
    progress: &(dyn Fn(f64) + Sync),
    cancel: &CancelFlag,
) -> Result<RunSummary, RuntimeError> {
    let scenario = looped.scenario.clone();
    let adapter = looped.camera.adapter();
    let (warnings, repairs) = (
        looped.cell.robot.warnings().to_vec(),
        looped.physics.repaired_links().to_vec(),
    );
    let mut frames = FrameSink::for_run(out, &looped)?;
    let record = run(looped, scenario.runtime.mode, &mut frames, progress, cancel);
    // Whatever happened, the frames already handed over are written.
    let written = frames.finish();
    let record = record?;
    written?;
    let summary = RunSummary::new(&scenario, &record, adapter).with_robot(&warnings, &repairs);
    write_outputs(out, &record, &summary)?;
    Ok(summary)
}

fn run_lockstep(
    looped: &mut Loop,
    frames: &mut FrameSink,
    progress: &(dyn Fn(f64) + Sync),
    cancel: &CancelFlag,
) -> Result<RunRecord, RuntimeError> {
    let started = Instant::now();
    let mut supervisor = Supervisor::new(&looped.scenario);
    let mut timings = Timings::default();
    let mut misses = DeadlineMisses::default();
    let mut rows = Vec::new();
    let total_steps = looped.total_steps();
    let frame_period_s = 1.0 / looped.scenario.runtime.camera_hz;
    let mut next_capture_s = 0.0;
    let mut frames_dropped = 0;
    let mut stop = StopReason::Duration;
    let zeros = vec![0.0; looped.cell.robot.dof()];
    let animation_rows = frames.rows();
    for _ in 0..=total_steps {
        let t_s = looped.physics.time_s();
        match supervisor.tick(t_s) {
            Tick::Continue => {}
            Tick::Hold => looped.physics.command_velocities(&zeros),
            Tick::Stop(reason) => {
                stop = reason;
                break;
            }
        }
        if t_s + 1e-9 >= next_capture_s {
            next_capture_s += frame_period_s;
            let state = looped.state();
            let readouts = looped.readouts(frames.wants(looped.camera.frames_captured()));
            let capture = looped.camera.capture_with(
                &looped.cell,
                state.clone(),
                looped.faults.occluded_camera(t_s),
                readouts,
            )?;
            timings.record(Stage::Render, capture.render_time);
            timings.record(Stage::Readback, capture.readback_time);
            let capture_time = capture.render_time + capture.readback_time;
            frames.offer(&looped.camera, &capture, true);
            let (delivery, delivered) = looped.faults.deliver(capture);
            let true_error = looped.convergence.true_error(&state.world_from_link);
            let mut row = Row::new(&state, looped.cell.effector_link, delivery, true_error);
            if let Some(mut delivered) = delivered {
                let image_available = Instant::now();
                let cycle = looped.cycle_in_windows(&mut delivered, &state, &mut timings)?;
                let output = cycle.output;
                if let Some(command) = &output.command {
                    looped
                        .physics
                        .command_velocities(command.velocities.as_slice());
                    supervisor.fresh(t_s);
                } else {
                    supervisor.missing(&format!(
                        "{}: {}",
                        output.status.name(),
                        output.status.detail()
                    ));
                }
                let latency = image_available.elapsed() - cycle.render_whole;
                timings.record(Stage::PerceptionToCommand, latency);
                timings.record(
                    if cycle.acquisition {
                        Stage::PerceptionToCommandAcquisition
                    } else {
                        Stage::PerceptionToCommandSteady
                    },
                    latency,
                );
                if (capture_time + cycle.render_whole + latency).as_secs_f64() > frame_period_s {
                    misses.camera += 1;
                }
                row.fill(&output);
                looped.camera.recycle(delivered.frames);
            } else {
                if delivery == Delivery::Dropped {
                    frames_dropped += 1;
                }
                supervisor.missing(delivery.name());
            }
            row.held = supervisor.holding();
            animation_rows.send(&row);
            rows.push(row);
            progress(t_s);
            let within = looped.convergence.within_tolerance(&true_error);
            if supervisor.converged(t_s, within) {
                stop = StopReason::Converged;
                break;
            }
            if cancel.is_cancelled() {
                stop = StopReason::Interrupted;
                break;
            }
        }
        let step_start = Instant::now();
        looped.physics.step();
        timings.record(Stage::Physics, step_start.elapsed());
    }
    Ok(RunRecord {
        law: looped.task.law_name(),
        rows,
        timings,
        deadline_misses: misses,
        stop,
        sim_time_s: looped.physics.time_s(),
        wall_time_s: started.elapsed().as_secs_f64(),
        frames_captured: looped.camera.frames_captured(),
        frames_dropped,
        frames_saved: frames.saved(),
        frames_animated: frames.animated(),
        camera_sizes: looped.camera.sizes(),
    })
}
