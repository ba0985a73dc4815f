//! The paced mode: physics on the calling thread at the wall clock's pace,
//! the camera stage on a second thread, perception and control on a third.
//! Channels of capacity one with latest-wins replacement connect them
//! (module docs of [`super`]).

use std::thread;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, Sender, TrySendError, bounded};

use super::closed_loop::{cycle, task_camera_readouts};
use super::supervisor::{Supervisor, Tick};
use super::{
    ArmState, CameraStage, Capture, Control, ControlOutput, Convergence, DeadlineMisses, Delivery,
    FaultInjector, FrameSink, LogRow, Loop, RowTap, RunRecord, RuntimeError, Stage, StopReason,
    Task, Timings,
};
use crate::cancel::CancelFlag;
use crate::physics::ArmSimulation;
use crate::render::{Frame, Readout};
use crate::robot::LinkId;
use crate::scenario::{Cell, FeatureSource, ReadoutMode, Scenario};
use crate::servo::guard::FaultSlot;

/// Sends `value`, replacing a value the consumer has not taken yet; returns
/// whether one was replaced (the consumer missed its deadline).
fn send_latest<T>(sender: &Sender<T>, stale: &Receiver<T>, value: T) -> bool {
    match sender.try_send(value) {
        Ok(()) => false,
        Err(TrySendError::Full(value)) => {
            let _ = stale.try_recv();
            let _ = sender.try_send(value);
            true
        }
        Err(TrySendError::Disconnected(_)) => false,
    }
}

/// A command from the control thread to the physics thread.
struct Command {
    /// Joint velocities, or `None` when the cycle issued nothing.
    velocities: Option<Vec<f64>>,
    /// Why nothing was issued.
    missing: String,
}

/// Frame sets perception may hand back to the camera stage at a time.
const SPARE_SETS: usize = 2;

/// A delivered frame set and the arm state it shows.
type Delivered = (Capture, ArmState);

/// What the camera worker reports at the end.
#[derive(Default)]
struct CameraReport {
    timings: Timings,
    /// Frame sets not rendered within one camera period.
    late: u64,
    /// Frame sets replaced before perception took them.
    replaced: u64,
    /// Frame sets dropped by the faults.
    dropped: u64,
}

/// What the control worker reports at the end.
#[derive(Default)]
struct ControlReport {
    timings: Timings,
    rows: Vec<LogRow>,
    /// Commands issued more than one camera period after the images, the
    /// law within its budget.
    late: u64,
    /// Cycles whose law ran over its budget.
    law_late: u64,
}

/// What the physics pacer reports at the end.
struct PhysicsReport {
    timings: Timings,
    misses: DeadlineMisses,
    stop: StopReason,
}

/// The camera stage: renders each state it is handed, passes the frames
/// through the faults and hands them to perception, latest wins; renders
/// into the frame sets perception handed back (`spares`), when there are.
#[allow(clippy::too_many_arguments)] // the worker's channels and stages, each named
fn camera_worker(
    states: Receiver<ArmState>,
    captures: (Sender<Delivered>, Receiver<Delivered>),
    spares: Receiver<Vec<Frame>>,
    cell: &Cell,
    camera: &mut CameraStage,
    faults: &mut FaultInjector,
    frames: &mut FrameSink,
    (frame_period, task_cameras): (Duration, &[Readout]),
) -> Result<CameraReport, RuntimeError> {
    let (capture_tx, stale_captures) = captures;
    let mut report = CameraReport::default();
    for state in states {
        for spare in spares.try_iter() {
            camera.recycle(spare);
        }
        let readouts = if frames.wants(camera.frames_captured()) {
            Vec::new()
        } else {
            task_cameras.to_vec()
        };
        let occluded = faults.occluded_camera(state.t_s);
        let capture = camera.capture_with(cell, state.clone(), occluded, readouts)?;
        report.timings.record(Stage::Render, capture.render_time);
        report
            .timings
            .record(Stage::Readback, capture.readback_time);
        if capture.render_time + capture.readback_time > frame_period {
            report.late += 1;
        }
        frames.offer(camera, &capture, false);
        let (delivery, delivered) = faults.deliver(capture);
        if delivery == Delivery::Dropped {
            report.dropped += 1;
        }
        let replaced_stale = delivered
            .is_some_and(|capture| send_latest(&capture_tx, &stale_captures, (capture, state)));
        if replaced_stale {
            report.replaced += 1;
        }
    }
    Ok(report)
}

/// Perception, law and resolution: one cycle per frame set, the command
/// handed to physics, latest wins; every row also to `animation_rows`, and
/// each frame set, once perceived, back to the camera stage (`spares`) to
/// render into again.
#[allow(clippy::too_many_arguments)] // the worker's channels and stages, each named
fn control_worker(
    captures: Receiver<Delivered>,
    spares: Sender<Vec<Frame>>,
    commands: (Sender<Command>, Receiver<Command>),
    task: &mut dyn Task,
    control: &Control,
    convergence: &dyn Convergence,
    effector: LinkId,
    (frame_period_s, law_budget): (f64, Duration),
    animation_rows: RowTap,
) -> Result<ControlReport, RuntimeError> {
    let (command_tx, stale_commands) = commands;
    let mut report = ControlReport::default();
    for (capture, state) in captures {
        let image_available = Instant::now();
        let output: ControlOutput = cycle(task, control, &capture, &state, &mut report.timings)?;
        let command = Command {
            velocities: output
                .command
                .as_ref()
                .map(|c| c.velocities.iter().copied().collect()),
            missing: format!("{}: {}", output.status.name(), output.status.detail()),
        };
        send_latest(&command_tx, &stale_commands, command);
        let latency = image_available.elapsed();
        report.timings.record(Stage::PerceptionToCommand, latency);
        if output.law_time > law_budget {
            report.law_late += 1;
        } else if latency.as_secs_f64() > frame_period_s {
            report.late += 1;
        }
        let mut row = LogRow::new(
            &state,
            effector,
            Delivery::Delivered,
            convergence.true_error(&state.world_from_link),
        );
        row.fill(&output);
        animation_rows.send(&row);
        report.rows.push(row);
        // Full (the camera stage keeps a few): the set is dropped.
        let _ = spares.try_send(capture.frames);
    }
    Ok(report)
}

/// Physics at the wall clock's pace on the calling thread: applies the
/// freshest command, hands the camera stage a state every camera period,
/// and decides when to hold and when to stop.
#[allow(clippy::too_many_arguments)] // the pacer's channels and stages, each named
fn pace_physics(
    physics: &mut ArmSimulation,
    scenario: &Scenario,
    convergence: &dyn Convergence,
    states: (Sender<ArmState>, Receiver<ArmState>),
    commands: &Receiver<Command>,
    (started, law_fault): (Instant, Option<&FaultSlot>),
    progress: &(dyn Fn(f64) + Sync),
    cancel: &CancelFlag,
) -> PhysicsReport {
    let (state_tx, stale_states) = states;
    let dt = Duration::from_secs_f64(1.0 / scenario.runtime.physics_hz);
    let frame_period_s = 1.0 / scenario.runtime.camera_hz;
    let total_steps = (scenario.task.duration_s * scenario.runtime.physics_hz).round() as u64;
    let mut supervisor = Supervisor::new(scenario);
    let mut timings = Timings::default();
    let mut misses = DeadlineMisses::default();
    let mut stop = StopReason::Duration;
    let mut next_capture_s = 0.0;
    let zeros = vec![0.0; physics.joint_positions().len()];
    let mut last_progress = Instant::now();
    for step in 0..=total_steps {
        let deadline = started + dt.mul_f64(step as f64);
        let now = Instant::now();
        if now < deadline {
            thread::sleep(deadline - now);
        } else if now - deadline > dt {
            misses.physics += 1;
        }
        let t_s = physics.time_s();
        while let Ok(command) = commands.try_recv() {
            match command.velocities {
                Some(velocities) => {
                    physics.command_velocities(&velocities);
                    supervisor.fresh(t_s);
                }
                None => supervisor.missing(&command.missing),
            }
        }
        match supervisor.tick(t_s) {
            Tick::Continue => {}
            Tick::Hold => physics.command_velocities(&zeros),
            Tick::Stop(reason) => {
                stop = reason;
                break;
            }
        }
        if t_s + 1e-9 >= next_capture_s {
            next_capture_s += frame_period_s;
            let state = ArmState::measure(physics);
            let true_error = convergence.true_error(&state.world_from_link);
            let within = convergence.within_tolerance(&true_error);
            if send_latest(&state_tx, &stale_states, state) {
                // The camera stage had not taken the previous state.
                misses.camera += 1;
            }
            if supervisor.converged(t_s, within) {
                stop = StopReason::Converged;
                break;
            }
            if let Some(fault) = law_fault.and_then(FaultSlot::get) {
                stop = StopReason::LawError(fault);
                break;
            }
        }
        if cancel.is_cancelled() {
            stop = StopReason::Interrupted;
            break;
        }
        if last_progress.elapsed() > Duration::from_millis(100) {
            progress(t_s);
            last_progress = Instant::now();
        }
        let step_start = Instant::now();
        physics.step();
        timings.record(Stage::Physics, step_start.elapsed());
    }
    PhysicsReport {
        timings,
        misses,
        stop,
    }
}

/// Runs `looped` paced to the wall clock: physics on this thread, the
/// camera stage and perception + control on their own.
pub fn run(
    looped: Loop,
    frames: &mut FrameSink,
    progress: &(dyn Fn(f64) + Sync),
    cancel: &CancelFlag,
) -> Result<RunRecord, RuntimeError> {
    let Loop {
        scenario,
        cell,
        mut physics,
        mut camera,
        mut task,
        convergence,
        control,
        mut faults,
        law_fault,
    } = looped;
    let frame_period = Duration::from_secs_f64(1.0 / scenario.runtime.camera_hz);
    // Realtime renders the task's cameras whole every cycle (perception
    // runs on its own thread, after the render), the others only for the
    // frame sets that are saved or animated.
    let task_cameras = match (scenario.runtime.features, scenario.runtime.readout) {
        (FeatureSource::Projected, _) => vec![Readout::Skip; camera.names().len()],
        (FeatureSource::Detected, ReadoutMode::Full) => Vec::new(),
        (FeatureSource::Detected, ReadoutMode::Windows | ReadoutMode::TaskCameras) => {
            task_camera_readouts(task.as_ref(), &camera, &[])
        }
    };
    let (state_tx, state_rx) = bounded::<ArmState>(1);
    let (capture_tx, capture_rx) = bounded::<Delivered>(1);
    let (command_tx, command_rx) = bounded::<Command>(1);
    let (spare_tx, spare_rx) = bounded::<Vec<Frame>>(SPARE_SETS);
    let started = Instant::now();
    let animation_rows = frames.rows();

    let (camera_result, control_result, physics_report) = thread::scope(|scope| {
        let camera_thread = {
            let states = state_rx.clone();
            let captures = (capture_tx.clone(), capture_rx.clone());
            let (cell, camera, faults, frames) = (&cell, &mut camera, &mut faults, &mut *frames);
            let timing = (frame_period, task_cameras.as_slice());
            scope.spawn(move || {
                camera_worker(
                    states, captures, spare_rx, cell, camera, faults, frames, timing,
                )
            })
        };
        drop(capture_tx);
        let control_thread = {
            let commands = (command_tx.clone(), command_rx.clone());
            let (task, control, convergence) = (task.as_mut(), &control, convergence.as_ref());
            let timing = (frame_period.as_secs_f64(), scenario.runtime.law_budget());
            let effector = cell.effector_link;
            scope.spawn(move || {
                control_worker(
                    capture_rx,
                    spare_tx,
                    commands,
                    task,
                    control,
                    convergence,
                    effector,
                    timing,
                    animation_rows,
                )
            })
        };
        drop(command_tx);
        let physics_report = pace_physics(
            &mut physics,
            &scenario,
            convergence.as_ref(),
            (state_tx, state_rx),
            &command_rx,
            (started, law_fault.as_ref()),
            progress,
            cancel,
        );
        let camera_result = camera_thread
            .join()
            .expect("the camera thread does not panic");
        let control_result = control_thread
            .join()
            .expect("the control thread does not panic");
        (camera_result, control_result, physics_report)
    });
    let camera_report = camera_result?;
    let control_report = control_result?;
    let mut timings = physics_report.timings;
    timings.merge(camera_report.timings);
    timings.merge(control_report.timings);
    let mut misses = physics_report.misses;
    misses.camera += camera_report.late;
    misses.control += control_report.late + camera_report.replaced;
    misses.law += control_report.law_late;
    Ok(RunRecord {
        law: task.law_name(),
        rows: control_report.rows,
        timings,
        deadline_misses: misses,
        stop: physics_report.stop,
        sim_time_s: physics.time_s(),
        wall_time_s: started.elapsed().as_secs_f64(),
        frames_captured: camera.frames_captured(),
        frames_dropped: camera_report.dropped,
        frames_saved: frames.saved(),
        frames_animated: frames.animated(),
        camera_sizes: camera.sizes(),
    })
}
