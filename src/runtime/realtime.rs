//! The paced mode: physics on the calling thread at the wall clock's pace,
//! the camera stage on a second thread, perception and control on a third.
//! Channels of capacity one with latest-wins replacement connect them
//! (module docs of [`super`]).

use std::thread;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, Sender, TrySendError, bounded};

use super::setup::cycle;
use super::{
    ArmState, Capture, ControlOutput, DeadlineMisses, Delivery, FrameSink, Loop, Row, RunRecord,
    RuntimeError, Stage, StopReason, Supervisor, Timings,
};
use crate::cancel::CancelFlag;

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

/// Runs `looped` paced to the wall clock.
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
    } = looped;
    let dt = Duration::from_secs_f64(1.0 / scenario.runtime.physics_hz);
    let frame_period = Duration::from_secs_f64(1.0 / scenario.runtime.camera_hz);
    let frame_period_s = frame_period.as_secs_f64();
    let total_steps = (scenario.task.duration_s * scenario.runtime.physics_hz).round() as u64;
    let (state_tx, state_rx) = bounded::<ArmState>(1);
    let (capture_tx, capture_rx) = bounded::<(Capture, ArmState)>(1);
    let (command_tx, command_rx) = bounded::<Command>(1);
    let mut supervisor = Supervisor::new(&scenario);
    let started = Instant::now();

    let stale_states = state_rx.clone();
    let (record_parts, physics_result) = thread::scope(|scope| {
        // Camera stage: renders each state it is handed.
        let camera_thread = {
            let (capture_tx, stale_captures) = (capture_tx.clone(), capture_rx.clone());
            let (cell, camera, faults) = (&cell, &mut camera, &mut faults);
            let frames = &mut *frames;
            scope.spawn(move || -> Result<(Timings, u64, u64, u64), RuntimeError> {
                let mut timings = Timings::default();
                let (mut late, mut replaced, mut dropped) = (0, 0, 0);
                for state in state_rx {
                    let capture =
                        camera.capture(cell, state.clone(), faults.occluded_camera(state.t_s))?;
                    timings.record(Stage::Render, capture.render_time);
                    timings.record(Stage::Readback, capture.readback_time);
                    if capture.render_time + capture.readback_time > frame_period {
                        late += 1;
                    }
                    frames.offer(camera, &capture, false);
                    let (delivery, delivered) = faults.deliver(capture);
                    if delivery == Delivery::Dropped {
                        dropped += 1;
                    }
                    let replaced_stale = delivered.is_some_and(|capture| {
                        send_latest(&capture_tx, &stale_captures, (capture, state))
                    });
                    if replaced_stale {
                        replaced += 1;
                    }
                }
                Ok((timings, late, replaced, dropped))
            })
        };
        drop(capture_tx);

        // Perception and control: one cycle per frame set.
        let control_thread = {
            let (command_tx, stale_commands) = (command_tx.clone(), command_rx.clone());
            let (task, control, convergence) = (&mut task, &control, &convergence);
            scope.spawn(move || -> Result<(Timings, Vec<Row>, u64), RuntimeError> {
                let mut timings = Timings::default();
                let mut rows = Vec::new();
                let mut late = 0;
                for (capture, state) in capture_rx {
                    let image_available = Instant::now();
                    let output: ControlOutput =
                        cycle(task.as_mut(), control, &capture, &state, &mut timings)?;
                    let command = Command {
                        velocities: output
                            .command
                            .as_ref()
                            .map(|c| c.velocities.iter().copied().collect()),
                        missing: format!("{}: {}", output.status.name(), output.status.detail()),
                    };
                    send_latest(&command_tx, &stale_commands, command);
                    let latency = image_available.elapsed();
                    timings.record(Stage::PerceptionToCommand, latency);
                    if latency.as_secs_f64() > frame_period_s {
                        late += 1;
                    }
                    let mut row = Row::new(
                        &state,
                        Delivery::Delivered,
                        convergence.true_error(&state.world_from_link),
                    );
                    row.fill(&output);
                    rows.push(row);
                }
                Ok((timings, rows, late))
            })
        };
        drop(command_tx);

        // Physics, paced, on this thread.
        let mut timings = Timings::default();
        let mut misses = DeadlineMisses::default();
        let mut stop = StopReason::Duration;
        let mut next_capture_s = 0.0;
        let zeros = vec![0.0; cell.robot.dof()];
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
            while let Ok(command) = command_rx.try_recv() {
                match command.velocities {
                    Some(velocities) => {
                        physics.command_velocities(&velocities);
                        supervisor.fresh(t_s);
                    }
                    None => supervisor.missing(&command.missing),
                }
            }
            if supervisor.stale(t_s) {
                physics.command_velocities(&zeros);
            }
            if t_s + 1e-9 >= next_capture_s {
                next_capture_s += frame_period_s;
                let state = ArmState {
                    t_s,
                    q: physics.joint_positions(),
                    q_dot: physics.joint_velocities(),
                    world_from_link: physics.link_poses(),
                };
                let true_error = convergence.true_error(&state.world_from_link);
                let within = convergence.within_tolerance(&true_error);
                if send_latest(&state_tx, &stale_states, state) {
                    // The camera stage had not taken the previous state.
                    misses.camera += 1;
                }
                if let Some(reason) = supervisor.check(t_s, within) {
                    stop = reason;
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
        drop(state_tx);
        let camera_result = camera_thread
            .join()
            .expect("the camera thread does not panic");
        let control_result = control_thread
            .join()
            .expect("the control thread does not panic");
        ((camera_result, control_result), (timings, misses, stop))
    });
    let ((camera_result, control_result), (mut timings, mut misses, stop)) =
        (record_parts, physics_result);
    let (camera_timings, camera_late, replaced, frames_dropped) = camera_result?;
    let (control_timings, rows, control_late) = control_result?;
    timings.merge(camera_timings);
    timings.merge(control_timings);
    misses.camera += camera_late;
    misses.control += control_late + replaced;
    Ok(RunRecord {
        law: task.law_name(),
        rows,
        timings,
        deadline_misses: misses,
        stop,
        sim_time_s: physics.time_s(),
        wall_time_s: started.elapsed().as_secs_f64(),
        frames_captured: camera.frames_captured(),
        frames_dropped,
        frames_saved: frames.saved(),
    })
}
