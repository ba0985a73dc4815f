//! [`Loop`], the closed loop: built from a scenario (the physics world, the
//! camera stage, the task (perception, the believed cameras and the law,
//! the TRUE error it is judged by), the resolution stage and the faults),
//! and the cycle both modes run on it (perception, law and resolution).

use std::sync::Arc;
use std::time::Duration;

use super::error::RuntimeError;
use super::task::{Convergence, CycleStatus, EyeInHandTask, StereoTask, Task, TaskLaw, TrueError};
use super::{ArmState, Capture, ControlOutput, Delivery, Stage, Timings};
use super::{CameraStage, Control, FaultInjector, ViewExtras, ViewImages, faults};
use crate::geometry::Pose;
use crate::image::PixelWindow;
use crate::physics::{ArmSimulation, PhysicsParams};
use crate::render::{Frame, Readout, RenderCamera, Renderer};
use crate::scenario::{Cell, FeatureSource, Mode, ReadoutMode, Scenario, TaskKind};
use crate::servo::SavedState;
use crate::servo::guard::{BudgetClock, FaultSlot, LawFault};

/// A loop ready to run: every stage built from one scenario. Its stages are
/// its own (the task's convergence test is the task's, the physics runs at
/// the scenario's rate): read them through its methods, drive it with
/// [`Loop::capture`], [`Loop::cycle`], [`Loop::command_velocities`] and
/// [`Loop::step_for`].
pub struct Loop {
    /// The scenario, exactly as run.
    pub(crate) scenario: Scenario,
    /// Its cell.
    pub(crate) cell: Cell,
    /// The physics stage.
    pub(crate) physics: ArmSimulation,
    /// The camera stage.
    pub(crate) camera: CameraStage,
    /// The task: perception and law.
    pub(crate) task: Box<dyn Task>,
    /// What converged means: the task's TRUE error and tolerance.
    pub(crate) convergence: Arc<dyn Convergence>,
    /// The resolution stage.
    pub(crate) control: Control,
    /// The faults between camera and perception.
    pub(crate) faults: FaultInjector,
    /// Where the guard of a law handed to [`Loop::build_with_law`] keeps
    /// its fault (a task of the caller's has none).
    pub(crate) law_fault: Option<FaultSlot>,
}

/// Everything of a [`Loop`] that changes as it runs, copied by
/// [`Loop::save`]: the physics world (the arm, its contacts, the time), the
/// camera stage's frame count (the sensor noise is keyed by it), the faults'
/// draws and delayed frames, the task's tracking and belief and its law's
/// state, and the scenario as it then was (its calibration errors can
/// change: [`Loop::set_calibration_errors`]). [`Loop::restore`] puts it back,
/// into the loop that saved it or into another built from the same
/// scenario, as often as asked.
pub struct LoopState {
    scenario: Scenario,
    physics: ArmSimulation,
    frames_captured: u64,
    /// The cameras' names and image sizes, frame order.
    frame_sizes: Vec<(String, (u32, u32))>,
    faults: FaultInjector,
    task: SavedState,
}

impl LoopState {
    /// Simulated time when it was saved, s.
    pub fn time_s(&self) -> f64 {
        self.physics.time_s()
    }
}

impl std::fmt::Debug for LoopState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoopState")
            .field("time_s", &self.time_s())
            .field("frames_captured", &self.frames_captured)
            .finish_non_exhaustive()
    }
}

/// What a task is built from: the scenario, its cell, the camera stage (to
/// render reference images and find the task's frames) and the arm at the
/// start.
pub struct TaskContext<'a> {
    /// The scenario.
    pub scenario: &'a Scenario,
    /// Its cell.
    pub cell: &'a Cell,
    /// The camera stage.
    pub camera: &'a mut CameraStage,
    /// `world_from_link` of every link at the start.
    pub world_from_link: &'a [Pose],
}

impl Loop {
    /// Builds every stage of `scenario`'s loop on `renderer` (shared: a
    /// sweep builds many loops on one device), with the law the scenario
    /// names.
    pub fn build(
        scenario: Scenario,
        cell: Cell,
        renderer: Arc<Renderer>,
    ) -> Result<Self, RuntimeError> {
        let law = TaskLaw::from_scenario(&scenario);
        Self::build_with_law(scenario, cell, renderer, law)
    }

    /// Builds the loop of the scenario's task with `law` (a user's own, or
    /// a built-in one): the law's kind must be the scenario's `task.kind`.
    /// The law runs behind a guard ([`crate::servo::guard`]): a panic, a
    /// twist that is not finite or 3 calls in a row over
    /// `runtime.law_budget_s` (CPU time in lockstep, the wall clock in
    /// realtime, as `runtime.mode` says) stop the run with
    /// [`super::StopReason::LawError`].
    pub fn build_with_law(
        scenario: Scenario,
        cell: Cell,
        renderer: Arc<Renderer>,
        law: TaskLaw,
    ) -> Result<Self, RuntimeError> {
        if law.kind() != scenario.task.kind {
            return Err(RuntimeError::Setup {
                key: "task.kind",
                problem: format!(
                    "the scenario's task is {} but the law is for the {} task",
                    scenario.task.kind.label(),
                    law.kind().label()
                ),
            });
        }
        let clock = match scenario.runtime.mode {
            Mode::Lockstep => BudgetClock::ThreadCpu,
            Mode::Realtime => BudgetClock::Wall,
        };
        let (law, fault) = law.guarded(scenario.runtime.law_budget(), clock);
        let mut looped = Self::build_with_task(scenario, cell, renderer, |context| {
            Ok(match law {
                TaskLaw::Stereo(law) => Box::new(StereoTask::new(
                    context.scenario,
                    context.cell,
                    context.camera,
                    law,
                )?),
                TaskLaw::EyeInHand(law) => Box::new(EyeInHandTask::new(
                    context.scenario,
                    context.cell,
                    context.camera,
                    context.world_from_link,
                    law,
                )?),
            })
        })?;
        looped.law_fault = Some(fault);
        Ok(looped)
    }

    /// Builds the loop with a task of the caller's: `make_task` gets the
    /// scenario, the cell, the camera stage and the arm at the start.
    pub fn build_with_task(
        scenario: Scenario,
        cell: Cell,
        renderer: Arc<Renderer>,
        make_task: impl FnOnce(TaskContext) -> Result<Box<dyn Task>, RuntimeError>,
    ) -> Result<Self, RuntimeError> {
        let physics_params = PhysicsParams {
            dt_s: 1.0 / scenario.runtime.physics_hz,
            enforce_effort_limits: scenario.physics.enforce_effort_limits,
            repair_inertia: scenario.physics.repair_inertia,
            ..PhysicsParams::default()
        };
        let mut physics = ArmSimulation::new(
            &cell.robot,
            &cell.world_from_base,
            &cell.initial_joints,
            physics_params,
        )?;
        let world_from_link = physics.link_poses();
        let mut camera = CameraStage::new(renderer, &scenario, &cell, &world_from_link)?;
        physics.keep_link_history(camera.exposure_window_s());
        let faults = FaultInjector::new(scenario.faults.clone(), faults::fault_seed(&scenario));
        let task = make_task(TaskContext {
            scenario: &scenario,
            cell: &cell,
            camera: &mut camera,
            world_from_link: &world_from_link,
        })?;
        let control = Control::new(cell.robot.clone(), cell.world_from_base);
        let convergence = task.convergence();
        Ok(Self {
            scenario,
            cell,
            physics,
            camera,
            task,
            convergence,
            control,
            faults,
            law_fault: None,
        })
    }

    /// The fault of the guarded law, once it has one (module docs of
    /// [`crate::servo::guard`]).
    pub fn law_fault(&self) -> Option<LawFault> {
        self.law_fault.as_ref().and_then(FaultSlot::get)
    }

    /// The scenario, exactly as run.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Its cell.
    pub fn cell(&self) -> &Cell {
        &self.cell
    }

    /// The cameras' names, in frame order (a capture's frames are in it).
    pub fn camera_names(&self) -> &[String] {
        self.camera.names()
    }

    /// The graphics adapter the cameras render on.
    pub fn adapter(&self) -> String {
        self.camera.adapter()
    }

    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        self.physics.time_s()
    }

    /// The task's TRUE error with the arm's links at `world_from_link` (a
    /// state's), which the law never sees.
    pub fn true_error(&self, world_from_link: &[Pose]) -> TrueError {
        self.convergence.true_error(world_from_link)
    }

    /// Whether `error` is within the task's tolerance.
    pub fn within_tolerance(&self, error: &TrueError) -> bool {
        self.convergence.within_tolerance(error)
    }

    /// Commands the joint velocities, rad/s (or m/s), one per joint, that
    /// the motors track from the next physics step on.
    pub fn command_velocities(&mut self, joint_velocities: &[f64]) {
        self.physics.command_velocities(joint_velocities);
    }

    /// Puts the arm at `q` moving at `q_dot` at time `t_s`
    /// ([`ArmSimulation::set_joint_state`]): the physics is rebuilt there,
    /// the rest of the loop (the task, its tracking and law, the faults)
    /// carries on, and the next capture sees the arm where it now is.
    pub fn set_joint_state(
        &mut self,
        q: &[f64],
        q_dot: &[f64],
        t_s: f64,
    ) -> Result<(), RuntimeError> {
        if t_s > crate::scenario::MAX_DURATION_S {
            return Err(RuntimeError::Setup {
                key: "t",
                problem: format!(
                    "{t_s:e} s is past the longest run, {} s",
                    crate::scenario::MAX_DURATION_S
                ),
            });
        }
        self.physics
            .set_joint_state(&self.cell.robot, q, q_dot, t_s)
            .map_err(RuntimeError::from)
    }

    /// A copy of everything of the loop that changes as it runs
    /// ([`LoopState`]), to go on from later with [`Loop::restore`]: the
    /// steps after a restore are those after the save, to the bit.
    /// [`RuntimeError::State`] when the task cannot be saved (a law or a
    /// task of the user's that does not implement `save`:
    /// [`crate::servo::ServoLaw::save`], [`Task::save`]).
    pub fn save(&self) -> Result<LoopState, RuntimeError> {
        let task = self.task.save().ok_or_else(|| {
            RuntimeError::State(format!(
                "save: the law {} cannot be saved (it does not implement ServoLaw::save, or its task Task::save)",
                self.task.law_name()
            ))
        })?;
        Ok(LoopState {
            scenario: self.scenario.clone(),
            physics: self.physics.clone(),
            frames_captured: self.camera.frames_captured(),
            frame_sizes: self.camera.sizes(),
            faults: self.faults.clone(),
            task,
        })
    }

    /// Puts the loop back as it was when `state` was saved ([`Loop::save`]),
    /// by this loop or by another built from the same scenario (only the
    /// calibration errors may differ: they are the state's). The state is
    /// kept, so it can be restored again. [`RuntimeError::State`], and
    /// nothing changes, when `state` is of a loop of another scenario or
    /// another task.
    pub fn restore(&mut self, state: &LoopState) -> Result<(), RuntimeError> {
        let mut others = state.scenario.clone();
        copy_calibration_errors(self.scenario.task.kind, &self.scenario, &mut others);
        // The same scenario names the same files; the arm and the cameras
        // are compared too, in case a file changed between the two builds.
        if others != self.scenario
            || state.physics.joint_positions().len() != self.physics.joint_positions().len()
            || state.frame_sizes != self.camera.sizes()
        {
            return Err(RuntimeError::State(
                "restore: the state was saved from a loop of another scenario (only the calibration errors may differ)".to_owned(),
            ));
        }
        if !self.task.restore(&state.task) {
            return Err(RuntimeError::State(format!(
                "restore: the state is not of this loop's task (the law {})",
                self.task.law_name()
            )));
        }
        self.scenario = state.scenario.clone();
        self.physics = state.physics.clone();
        self.camera.set_frames_captured(state.frames_captured);
        self.faults = state.faults.clone();
        Ok(())
    }

    /// Advances the physics by one step of the scenario's rate.
    pub fn step(&mut self) {
        self.physics.step();
    }

    /// Renders what the cameras see in `state` (the arm now:
    /// [`Loop::state`]), each as `readouts` says (frame order; empty: every
    /// camera whole; [`Loop::readouts`] is what the lockstep loop reads),
    /// and passes it through the scenario's faults (occlusion, drops,
    /// delay, noise), as the loop does: what was delivered to perception,
    /// if anything.
    pub fn capture_through_faults(
        &mut self,
        state: ArmState,
        readouts: Vec<Readout>,
    ) -> Result<(Delivery, Option<Capture>), RuntimeError> {
        let occluded = self.faults.occluded_camera(state.t_s);
        let capture = self
            .camera
            .capture_with(&self.cell, state, occluded, readouts)?;
        Ok(self.faults.deliver(capture))
    }

    /// Hands the frames of a delivered capture back to the camera stage
    /// once perception is done with them, as the next captures' buffers
    /// (frame order; a slot of another size gets a fresh buffer): a loop
    /// that recycles renders into pages it already touched.
    pub fn recycle_frames(&mut self, frames: Vec<Frame>) {
        self.camera.recycle(frames);
    }

    /// Advances the physics by `duration_s` (whole steps at the scenario's
    /// rate), acting on the joint velocities last commanded.
    pub fn step_for(&mut self, duration_s: f64) {
        let steps = (duration_s * self.scenario.runtime.physics_hz).round() as u64;
        for _ in 0..steps {
            self.physics.step();
        }
    }

    /// Renders what every camera sees now (no faults applied).
    pub fn capture(&mut self) -> Result<Capture, RuntimeError> {
        let state = self.state();
        Ok(self.camera.capture(&self.cell, state, None)?)
    }

    /// Takes `scenario`'s calibration errors into the task's BELIEVED
    /// cameras now, without a rebuild: for the stereo task
    /// `stereo.error_type` and `stereo.error_angle_deg`, for the
    /// eye-in-hand task the `eye_in_hand` intrinsic (`fx_error`,
    /// `fy_error`, `principal_point_shift_px`), hand-eye
    /// (`hand_eye_rotation_deg`, `hand_eye_rotation_axis`,
    /// `hand_eye_translation_m`) and depth (`depth_error`) errors. The arm,
    /// the time, the perception's tracking and the law's state carry on,
    /// and the loop's scenario becomes `scenario`. Every other key of
    /// `scenario` must be the loop's own ([`RuntimeError::Setup`]
    /// otherwise, and nothing changes); a task that cannot change its
    /// belief refuses ([`Task::set_calibration_errors`]).
    pub fn set_calibration_errors(&mut self, scenario: Scenario) -> Result<(), RuntimeError> {
        let kind = self.scenario.task.kind;
        let mut others = scenario.clone();
        copy_calibration_errors(kind, &self.scenario, &mut others);
        if others != self.scenario {
            let errors = match kind {
                TaskKind::Stereo => {
                    "the stereo task's calibration errors (stereo.error_type, stereo.error_angle_deg)"
                }
                TaskKind::EyeInHand => {
                    "the eye-in-hand task's calibration errors (eye_in_hand.fx_error, fy_error, principal_point_shift_px, hand_eye_rotation_deg, hand_eye_rotation_axis, hand_eye_translation_m, depth_error)"
                }
            };
            return Err(RuntimeError::Setup {
                key: "calibration errors",
                problem: format!(
                    "only {errors} change without a rebuild; another key differs from the loop's scenario (rebuild the loop for it)"
                ),
            });
        }
        self.task.set_calibration_errors(&scenario, &self.cell)?;
        self.scenario = scenario;
        Ok(())
    }

    /// The cell's TRUE camera at frame index `index` ([`Loop::camera_names`]
    /// order) as it is now: a wrist camera where the measured arm holds it.
    pub fn camera_now(&mut self, index: usize) -> Result<RenderCamera, RuntimeError> {
        let world_from_link = self.state().world_from_link;
        Ok(self.camera.camera_at(&self.cell, index, &world_from_link)?)
    }

    /// The scene as it is now (the measured arm) seen by `camera`, any
    /// pose and intrinsics: colour and the `extras` asked for, metric
    /// depth and segmentation ([`CameraStage::render_view`]). The loop's
    /// own captures are not touched.
    pub fn render_view(
        &mut self,
        camera: &RenderCamera,
        extras: ViewExtras,
    ) -> Result<ViewImages, RuntimeError> {
        let world_from_link = self.state().world_from_link;
        Ok(self
            .camera
            .render_view(&self.cell, &world_from_link, camera, extras)?)
    }

    /// What each instance of the rendered scene is: the labels of
    /// [`ViewImages::segmentation`] ([`CameraStage::scene_objects`]).
    pub fn scene_objects(&self) -> &[String] {
        self.camera.scene_objects()
    }

    /// What the lockstep loop renders of each camera (frame order) for a
    /// capture, per `runtime.readout`: everything when `whole` (a frame set
    /// that is saved or animated), or when the mode is `full`; else the
    /// task's cameras only, each in the window its next cycle will look at
    /// ([`Task::next_windows`]; whole in mode `task-cameras`, or when the
    /// faults add noise or delay, which a window cannot follow); nothing
    /// with `runtime.features = "projected"`.
    pub fn readouts(&self, whole: bool) -> Vec<Readout> {
        if whole {
            return Vec::new();
        }
        if self.scenario.runtime.features == FeatureSource::Projected {
            return vec![Readout::Skip; self.camera.names().len()];
        }
        let mode = self.scenario.runtime.readout;
        if mode == ReadoutMode::Full {
            return Vec::new();
        }
        let windows = if mode == ReadoutMode::Windows && !self.faults.alters_frames() {
            self.task.next_windows()
        } else {
            Vec::new()
        };
        task_camera_readouts(self.task.as_ref(), &self.camera, &windows)
    }

    /// Physics steps in the scenario's duration.
    pub fn total_steps(&self) -> u64 {
        (self.scenario.task.duration_s * self.scenario.runtime.physics_hz).round() as u64
    }

    /// The arm now.
    pub fn state(&self) -> ArmState {
        ArmState::measure(&self.physics)
    }

    /// Perception, law and resolution of one delivered capture, with the
    /// arm measured `now` (the joints are read when the command is
    /// computed, even when the image is older).
    pub fn cycle(
        &mut self,
        capture: &Capture,
        now: &ArmState,
        timings: &mut Timings,
    ) -> Result<ControlOutput, RuntimeError> {
        cycle(self.task.as_mut(), &self.control, capture, now, timings)
    }

    /// [`Loop::cycle`] on a capture rendered in windows
    /// ([`Loop::readouts`]): when the task needs frames the capture has
    /// only in windows, they are rendered whole (the same instant) and the
    /// cycle runs again.
    pub fn cycle_in_windows(
        &mut self,
        capture: &mut Capture,
        now: &ArmState,
        timings: &mut Timings,
    ) -> Result<WindowedCycle, RuntimeError> {
        let windows = self.task.next_windows();
        let mut acquisition = self.scenario.runtime.features == FeatureSource::Detected
            && (windows.is_empty() || windows.iter().any(Option::is_none));
        let mut render_whole = Duration::ZERO;
        let mut task_cycle = self.task.cycle(capture, now)?;
        if matches!(task_cycle.status, CycleStatus::WholeFramesNeeded) && !capture.is_all_whole() {
            let first_look = task_cycle.detection_time;
            let occluded = self.faults.occluded_camera(capture.state.t_s);
            render_whole = self.camera.complete(&self.cell, occluded, capture)?;
            timings.record(Stage::RenderWhole, render_whole);
            task_cycle = self.task.cycle(capture, now)?;
            task_cycle.detection_time += first_look;
            acquisition = true;
        }
        Ok(WindowedCycle {
            output: resolve(task_cycle, &self.control, now, timings)?,
            acquisition,
            render_whole,
        })
    }
}

/// Copies the calibration errors of a `kind` task, those
/// [`Loop::set_calibration_errors`] takes, from `from` into `to`.
fn copy_calibration_errors(kind: TaskKind, from: &Scenario, to: &mut Scenario) {
    match kind {
        TaskKind::Stereo => {
            to.stereo.error_type = from.stereo.error_type;
            to.stereo.error_angle_deg = from.stereo.error_angle_deg;
        }
        TaskKind::EyeInHand => {
            let (e, f) = (&mut to.eye_in_hand, &from.eye_in_hand);
            e.fx_error = f.fx_error;
            e.fy_error = f.fy_error;
            e.principal_point_shift_px = f.principal_point_shift_px;
            e.hand_eye_rotation_deg = f.hand_eye_rotation_deg;
            e.hand_eye_rotation_axis = f.hand_eye_rotation_axis;
            e.hand_eye_translation_m = f.hand_eye_translation_m;
            e.depth_error = f.depth_error;
        }
    }
}

/// Of each camera of `camera` (frame order), what a cycle of `task` needs:
/// its cameras in their `windows` (in [`Task::cameras`] order; whole where
/// there is none), the others skipped.
pub(super) fn task_camera_readouts(
    task: &dyn Task,
    camera: &CameraStage,
    windows: &[Option<PixelWindow>],
) -> Vec<Readout> {
    let names = camera.names();
    let mut readouts = vec![Readout::Skip; names.len()];
    for (i, name) in task.cameras().iter().enumerate() {
        if let Some(frame) = names.iter().position(|n| n == name) {
            readouts[frame] = windows
                .get(i)
                .copied()
                .flatten()
                .map_or(Readout::Full, Readout::Window);
        }
    }
    readouts
}

/// What [`Loop::cycle_in_windows`] did.
#[derive(Debug)]
pub struct WindowedCycle {
    /// The cycle's output.
    pub output: ControlOutput,
    /// Whether perception searched a whole image (no window for a camera,
    /// or a window missed) rather than only its windows.
    pub acquisition: bool,
    /// The time spent rendering frames whole again after a window missed.
    pub render_whole: Duration,
}

/// Perception, law and resolution of one capture (shared by both modes).
pub(super) fn cycle(
    task: &mut dyn Task,
    control: &Control,
    capture: &Capture,
    now: &ArmState,
    timings: &mut Timings,
) -> Result<ControlOutput, RuntimeError> {
    let task_cycle = task.cycle(capture, now)?;
    resolve(task_cycle, control, now, timings)
}

/// The resolution of a task's cycle, with the stages' times recorded.
fn resolve(
    mut task_cycle: super::TaskCycle,
    control: &Control,
    now: &ArmState,
    timings: &mut Timings,
) -> Result<ControlOutput, RuntimeError> {
    if matches!(task_cycle.status, CycleStatus::WholeFramesNeeded) {
        // Whole frames it had: a cycle without a measurement.
        task_cycle.status =
            CycleStatus::NoMeasurement("the task asked for whole frames and had them".to_owned());
    }
    let output = control.resolve(task_cycle, &now.q)?;
    timings.record(Stage::Detection, output.detection_time);
    timings.record(Stage::Law, output.law_time);
    timings.record(Stage::Resolution, output.resolve_time);
    Ok(output)
}
