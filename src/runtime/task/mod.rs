//! Tasks: perception + a law + what "converged" means, behind one
//! interface ([`Task`]). The loop runs any task; the built-in ones are
//! [`StereoTask`] (Kim's eye-to-hand positioning) and [`EyeInHandTask`]
//! (Malis's eye-in-hand task), each taking any law of its kind.
//!
//! A user brings a law of their own by handing it to a built-in task
//! ([`TaskLaw`], [`super::Loop::build_with_law`]), or a whole task by
//! implementing [`Task`] ([`super::Loop::build_with_task`]).

mod eye_in_hand;
mod stereo;

use std::sync::Arc;
use std::time::Duration;

pub use eye_in_hand::{EyeInHandConvergence, EyeInHandTask};
pub(crate) use eye_in_hand::{eye_in_hand_belief, eye_in_hand_features};
pub use stereo::{StereoConvergence, StereoTask};
pub(crate) use stereo::{stereo_belief, undistorted};

use super::{ArmState, Capture, RuntimeError};
use nalgebra::{Vector2, Vector6};

use crate::geometry::Pose;
use crate::image::PixelWindow;
use crate::robot::LinkId;
use crate::robot::resolve::ServoPoint;
use crate::scenario::{Cell, Scenario, TaskKind};
use crate::servo::guard::{BudgetClock, FaultSlot, GuardedLaw};
use crate::servo::kim::KimServo;
use crate::servo::{
    EyeInHandServoLaw, EyeInHandSettings, FramedTwist, LawCommand, LawHalt, SavedState,
    StereoServoLaw, TwistFrame, eye_in_hand_law,
};

/// A task of the closed loop.
///
/// Every camera cycle the loop hands the task the frames it captured and
/// the arm as measured now; the task perceives, runs its law on what it
/// BELIEVES about its cameras, and returns the twist of a point of the arm
/// (world frame), or why it has none. Separately, the loop asks the task
/// for the TRUE error of the arm (which the law never sees) to decide when
/// the run has converged.
///
/// A task of one's own: hold the tool flange still and call it converged
/// once the wrist camera's link has not moved (a pattern, not a useful task):
///
/// ```no_run
/// use std::sync::Arc;
/// use servocell::geometry::{Pose, Twist};
/// use servocell::robot::{LinkId, resolve::ServoPoint};
/// use servocell::runtime::{
///     ArmState, Capture, Convergence, CycleStatus, Loop, RuntimeError, Task, TaskCycle, TrueError,
/// };
///
/// struct Hold { flange: LinkId, start: Pose }
/// struct Still { link: LinkId, start: Pose }
///
/// impl Convergence for Still {
///     fn true_error(&self, world_from_link: &[Pose]) -> TrueError {
///         let moved = self.start.inverse() * world_from_link[self.link.0];
///         TrueError { position_m: moved.translation.vector.norm(), rotation_rad: moved.rotation.angle() }
///     }
///     fn within_tolerance(&self, error: &TrueError) -> bool { error.position_m < 1e-3 }
/// }
///
/// impl Task for Hold {
///     fn cameras(&self) -> Vec<String> { vec!["wrist".into()] }
///     fn law_name(&self) -> String { "hold".into() }
///     fn cycle(&mut self, _capture: &Capture, _now: &ArmState) -> Result<TaskCycle, RuntimeError> {
///         let point = ServoPoint { link: self.flange, point_in_link: nalgebra::Point3::origin() };
///         Ok(TaskCycle {
///             status: CycleStatus::Servoing(String::new()),
///             twist_in_world: Some((point, Twist::default().to_vector6())),
///             law_command: None,
///             image_error_px: 0.0,
///             features: Vec::new(),
///             detection_time: Default::default(),
///             law_time: Default::default(),
///         })
///     }
///     fn convergence(&self) -> Arc<dyn Convergence> {
///         Arc::new(Still { link: self.flange, start: self.start })
///     }
/// }
///
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// let scenario = servocell::scenario::Scenario::default();
/// let cell = scenario.cell(None)?;
/// let renderer = Arc::new(servocell::render::Renderer::new()?);
/// let looped = Loop::build_with_task(scenario, cell, renderer, |context| {
///     let flange = context.cell.effector_link;
///     Ok(Box::new(Hold { flange, start: context.world_from_link[flange.0] }))
/// })?;
/// # let _ = looped; Ok(()) }
/// ```
pub trait Task: Send {
    /// The cameras whose frames the task reads, by name.
    fn cameras(&self) -> Vec<String>;

    /// The name of the law it runs (in the summary).
    fn law_name(&self) -> String;

    /// One cycle: perception and law on `capture`, with the joints and links
    /// measured `now` (the joints are read when the command is computed,
    /// even when the image is older). A failure of the task's own is
    /// [`RuntimeError::Task`] holding its error.
    fn cycle(&mut self, capture: &Capture, now: &ArmState) -> Result<TaskCycle, RuntimeError>;

    /// What "converged" means for this task: the TRUE error and its
    /// tolerance (shared with the thread that judges the run).
    fn convergence(&self) -> Arc<dyn Convergence>;

    /// Where in each of its cameras ([`Task::cameras`] order) the next
    /// cycle will look: a window, or `None` for the whole image (an empty
    /// list: every image whole, the default). With `runtime.readout =
    /// "windows"` the lockstep loop then renders and reads back only these
    /// windows ([`Capture::is_whole`] says which frames are whole). A cycle
    /// that finds it needs more of a frame (a feature cut by its window)
    /// returns [`CycleStatus::WholeFramesNeeded`] before it changes any
    /// state; the loop renders the same instant whole and runs the cycle
    /// again.
    fn next_windows(&self) -> Vec<Option<PixelWindow>> {
        Vec::new()
    }

    /// Takes the calibration errors of `scenario` (the loop's scenario with
    /// only those changed: [`Loop::set_calibration_errors`]) into what the
    /// law believes, now, keeping the perception's tracking and the law's
    /// state. The default refuses: a task of the user's believes what it
    /// was built with.
    ///
    /// [`Loop::set_calibration_errors`]: crate::runtime::Loop::set_calibration_errors
    fn set_calibration_errors(
        &mut self,
        scenario: &Scenario,
        cell: &Cell,
    ) -> Result<(), RuntimeError> {
        let _ = (scenario, cell);
        Err(RuntimeError::Setup {
            key: "task",
            problem: format!(
                "the task running {} cannot change its calibration errors without a rebuild",
                self.law_name()
            ),
        })
    }

    /// A copy of what the task keeps between cycles (its perception's
    /// tracking, what it believes, its law's state), for
    /// [`Task::restore`]: what [`Loop::save`] keeps of the task. `None`,
    /// the default, says the task cannot be saved; the built-in tasks can
    /// when their law can ([`crate::servo::ServoLaw::save`]).
    ///
    /// [`Loop::save`]: crate::runtime::Loop::save
    fn save(&self) -> Option<SavedState> {
        None
    }

    /// Puts back what [`Task::save`] copied. `false` (the default) when
    /// `saved` is not this task's: nothing changes.
    fn restore(&mut self, saved: &SavedState) -> bool {
        let _ = saved;
        false
    }
}

/// What a task's convergence is judged by: the TRUE error of the arm, which
/// the simulator knows and the law never sees, and its tolerance.
pub trait Convergence: Send + Sync {
    /// The TRUE error with the arm at `world_from_link`.
    fn true_error(&self, world_from_link: &[Pose]) -> TrueError;

    /// Whether `error` is within the task's tolerance.
    fn within_tolerance(&self, error: &TrueError) -> bool;
}

/// What one task cycle produced.
#[derive(Clone, Debug)]
pub struct TaskCycle {
    /// What happened.
    pub status: CycleStatus,
    /// The commanded twist, world frame, of `servo_point`, (v, ω).
    pub twist_in_world: Option<(ServoPoint, Vector6<f64>)>,
    /// The law's command as it returned it (its own frame and task error).
    pub law_command: Option<LawCommand>,
    /// The image error: ‖θ_d − θ‖ for the stereo task, the RMS distance to
    /// the reference image for the eye-in-hand task, px (NaN when unmeasured).
    pub image_error_px: f64,
    /// The image features of the cycle, per camera: where they were
    /// measured and where the law wants them (for `features.csv`, the
    /// image-plane plot and the animation; empty when the task has none).
    pub features: Vec<ImageFeature>,
    /// Time in detection.
    pub detection_time: Duration,
    /// Time in the law.
    pub law_time: Duration,
}

/// One image feature in one camera at one cycle: where perception measured
/// it and where the law wants it (θ_d of Kim's stereo task, s* of the
/// eye-in-hand task's reference image), pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct ImageFeature {
    /// The camera's name (one of [`Task::cameras`]).
    pub camera: String,
    /// The feature's name (`gripper`, `marker3`, ...).
    pub name: String,
    /// Where it was measured (None when not measured this cycle).
    pub measured_px: Option<Vector2<f64>>,
    /// Where the law wants it (None when not known yet).
    pub desired_px: Option<Vector2<f64>>,
}

impl TaskCycle {
    /// A cycle that found, after `detection_time`, that it needs whole
    /// frames ([`CycleStatus::WholeFramesNeeded`]).
    pub fn whole_frames_needed(detection_time: Duration) -> Self {
        Self {
            status: CycleStatus::WholeFramesNeeded,
            ..Self::perceived(detection_time)
        }
    }

    /// A cycle that perceived for `detection_time` and has not (yet) a
    /// command: waiting for its target (no detail), NaN image error.
    pub fn perceived(detection_time: Duration) -> Self {
        Self {
            status: CycleStatus::WaitingForTarget(String::new()),
            twist_in_world: None,
            law_command: None,
            image_error_px: f64::NAN,
            features: Vec::new(),
            detection_time,
            law_time: Duration::ZERO,
        }
    }
}

/// The TRUE error a run is judged by (never seen by the law).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TrueError {
    /// Position error, m.
    pub position_m: f64,
    /// Rotation error, rad (0 when the task has none).
    pub rotation_rad: f64,
}

/// The tolerance of the convergence test.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance {
    /// Position, m.
    pub position_m: f64,
    /// Rotation, rad.
    pub rotation_rad: f64,
}

impl Tolerance {
    /// The scenario's `task.tolerance_m` and `task.tolerance_deg`.
    pub fn of(scenario: &Scenario) -> Self {
        Self {
            position_m: scenario.task.tolerance_m,
            rotation_rad: scenario.task.tolerance_deg.to_radians(),
        }
    }

    /// Whether `error` is within it.
    pub fn holds(&self, error: &TrueError) -> bool {
        error.position_m < self.position_m && error.rotation_rad < self.rotation_rad
    }
}

/// Why a cycle issued no fresh command, or that it did.
#[derive(Clone, Debug)]
pub enum CycleStatus {
    /// A command was computed from this cycle's measurement (the detail
    /// says what the law did that the twist alone does not show, e.g. that
    /// Malis's switching rule froze the rotation).
    Servoing(String),
    /// The stereo target has not been measured in both cameras yet (the
    /// detail says how each camera saw it).
    WaitingForTarget(String),
    /// The features are missing (the detail says which, and why).
    NoMeasurement(String),
    /// The law could not produce a command.
    LawHalted(LawHalt),
    /// Perception needs a frame rendered whole that was rendered only in
    /// a window ([`Task::next_windows`]); nothing was changed. The loop
    /// renders it whole and repeats the cycle, so no row says this.
    WholeFramesNeeded,
}

impl CycleStatus {
    /// The name in `log.csv`.
    pub fn name(&self) -> &'static str {
        match self {
            CycleStatus::Servoing(_) => "servoing",
            CycleStatus::WaitingForTarget(_) => "waiting_for_target",
            CycleStatus::NoMeasurement(_) => "no_measurement",
            CycleStatus::LawHalted(_) => "law_halted",
            CycleStatus::WholeFramesNeeded => "whole_frames_needed",
        }
    }

    /// The detail, empty when there is none.
    pub fn detail(&self) -> String {
        match self {
            CycleStatus::Servoing(detail)
            | CycleStatus::NoMeasurement(detail)
            | CycleStatus::WaitingForTarget(detail) => detail.clone(),
            CycleStatus::LawHalted(halt) => halt.to_string(),
            CycleStatus::WholeFramesNeeded => String::new(),
        }
    }

    /// The status of a law's halt: a missing feature is a missing
    /// measurement, anything else a halted law.
    pub fn from_halt(halt: LawHalt) -> Self {
        match halt {
            LawHalt::MissingFeature(what) => CycleStatus::NoMeasurement(what.into_owned()),
            halt => CycleStatus::LawHalted(halt),
        }
    }
}

/// The law a built-in task runs.
pub enum TaskLaw {
    /// A law for the stereo task.
    Stereo(Box<StereoServoLaw>),
    /// A law for the eye-in-hand task.
    EyeInHand(Box<EyeInHandServoLaw>),
}

impl TaskLaw {
    /// The built-in law the scenario names (`stereo.law` for the stereo task,
    /// `eye_in_hand.law` for the eye-in-hand task).
    pub fn from_scenario(scenario: &Scenario) -> Self {
        match scenario.task.kind {
            TaskKind::Stereo => TaskLaw::Stereo(Box::new(KimServo::new(
                scenario.stereo.law,
                scenario.stereo.gain_scale,
            ))),
            TaskKind::EyeInHand => TaskLaw::EyeInHand(eye_in_hand_law(
                scenario.eye_in_hand.law,
                &eye_in_hand_settings(scenario),
            )),
        }
    }

    /// The task kind the law is for.
    pub fn kind(&self) -> TaskKind {
        match self {
            TaskLaw::Stereo(_) => TaskKind::Stereo,
            TaskLaw::EyeInHand(_) => TaskKind::EyeInHand,
        }
    }

    /// The law behind a guard ([`GuardedLaw`]) of `budget` per call on
    /// `clock`, and the cell its fault goes to.
    pub fn guarded(self, budget: Duration, clock: BudgetClock) -> (Self, FaultSlot) {
        match self {
            TaskLaw::Stereo(law) => {
                let (guarded, fault) = GuardedLaw::new(law, budget, clock);
                (TaskLaw::Stereo(Box::new(guarded)), fault)
            }
            TaskLaw::EyeInHand(law) => {
                let (guarded, fault) = GuardedLaw::new(law, budget, clock);
                (TaskLaw::EyeInHand(Box::new(guarded)), fault)
            }
        }
    }
}

/// The eye-in-hand law settings of a scenario's `[eye_in_hand]` table.
pub fn eye_in_hand_settings(scenario: &Scenario) -> EyeInHandSettings {
    EyeInHandSettings::from(&scenario.eye_in_hand)
}

/// The law's clock: the time of each measurement and the time since the
/// previous command (the nominal camera period at the first).
#[derive(Clone, Copy, Debug)]
pub struct LawTimer {
    period_s: f64,
    last_s: Option<f64>,
}

impl LawTimer {
    /// A timer at the scenario's camera rate.
    pub fn new(scenario: &Scenario) -> Self {
        Self {
            period_s: 1.0 / scenario.runtime.camera_hz,
            last_s: None,
        }
    }

    /// The clock of a law call at `t_s`.
    pub fn clock(&mut self, t_s: f64) -> crate::servo::LawClock {
        let dt_s = self.last_s.map_or(self.period_s, |last| t_s - last);
        self.last_s = Some(t_s);
        crate::servo::LawClock { t_s, dt_s }
    }
}

/// A law's twist in world axes and the point of the arm it moves: the
/// task's tool point for [`TwistFrame::WorldAtToolPoint`], the origin of
/// `effector_link` (the twist rotated into world axes) for
/// [`TwistFrame::EffectorAtOrigin`].
pub fn twist_in_world(
    command: &FramedTwist,
    tool_point: ServoPoint,
    effector_link: LinkId,
    world_from_link: &[Pose],
) -> (ServoPoint, Vector6<f64>) {
    match command.frame {
        TwistFrame::WorldAtToolPoint => (tool_point, command.twist.to_vector6()),
        TwistFrame::EffectorAtOrigin => (
            ServoPoint {
                link: effector_link,
                point_in_link: nalgebra::Point3::origin(),
            },
            command
                .twist
                .rotated(&world_from_link[effector_link.0].rotation)
                .to_vector6(),
        ),
    }
}
