//! The closed loop: perception-to-command latency stage by stage for the
//! three 640×480 cameras (target: under 1 ms from image available to motor
//! command), steady state and acquisition apart, and the real-time factor
//! of lockstep runs with physics at 1 kHz and three cameras at 30 Hz
//! (target: 10×), the loop alone and writing what `servocell run` writes
//! (every 3rd frame set as PNGs and in `animation.gif`, the log, the
//! plots). Three runs of each; the per-stage figures pool the cycles of
//! the loop-alone runs. Then what the physics stage costs besides Rapier's
//! step: the loop's physics stepped back to back, and with the cameras'
//! captures between the steps, as in the loop.
//!
//! `cargo bench --bench closed_loop`

use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

use servocell::cancel::CancelFlag;
use servocell::geometry::Pose;
use servocell::physics::{ArmSimulation, PhysicsParams};
use servocell::render::Renderer;
use servocell::runtime::{self, FrameSink, Loop, RunSummary, Stage, Timings};
use servocell::scenario::Scenario;

const RUNS: usize = 3;

fn main() {
    println!("machine: {}", servocell::machine::describe());
    let renderer = Arc::new(Renderer::new().unwrap());
    println!("adapter: {}", renderer.adapter_info().name);
    for (file, mode) in [
        ("stereo.toml", "lockstep"),
        ("wrist.toml", "lockstep"),
        ("stereo.toml", "realtime"),
    ] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("assets")
            .join(file);
        let overrides = [
            // The whole duration, no PNGs: the loop alone.
            "task.settle_s=0".to_owned(),
            "runtime.frame_stride=0".to_owned(),
            format!("runtime.mode={mode}"),
        ];
        let scenario = Scenario::load_with_overrides(Some(&path), &overrides).unwrap();
        let mut timings = Timings::default();
        let mut factors = Vec::new();
        let mut misses = Vec::new();
        for _ in 0..RUNS {
            let cell = scenario.cell(Some(&path)).unwrap();
            let looped = Loop::build(scenario.clone(), cell, renderer.clone()).unwrap();
            let record = runtime::run(
                looped,
                scenario.runtime.mode,
                &mut FrameSink::none(),
                &|_| {},
                &CancelFlag::new(),
            )
            .unwrap();
            let summary = RunSummary::new(&scenario, &record, String::new());
            factors.push(summary.real_time_factor);
            misses.push(summary.deadline_misses_by_stage);
            timings.merge(record.timings);
        }
        factors.sort_by(f64::total_cmp);
        println!(
            "\n{file} ({mode}, {} s simulated, {RUNS} runs): real-time factor median {:.2}x (min {:.2}, max {:.2}); deadline misses per run {misses:?}",
            scenario.task.duration_s,
            factors[RUNS / 2],
            factors[0],
            factors[RUNS - 1]
        );
        if mode == "lockstep" {
            // As `servocell run` runs it: the scenario's own outputs.
            let scenario = Scenario::load(&path).unwrap();
            let mut saving: Vec<f64> = (0..RUNS)
                .map(|run| {
                    let out = std::env::temp_dir()
                        .join(format!("servocell-bench-{}-{run}", std::process::id()));
                    std::fs::create_dir_all(&out).unwrap();
                    let cell = scenario.cell(Some(&path)).unwrap();
                    let looped = Loop::build(scenario.clone(), cell, renderer.clone()).unwrap();
                    let summary =
                        runtime::run_to_dir(looped, &out, &|_| {}, &CancelFlag::new()).unwrap();
                    let _ = std::fs::remove_dir_all(&out);
                    summary.real_time_factor
                })
                .collect();
            saving.sort_by(f64::total_cmp);
            println!(
                "{file} (lockstep, saving frames and animation as `servocell run` does, {RUNS} runs): real-time factor median {:.2}x (min {:.2}, max {:.2})",
                saving[RUNS / 2],
                saving[0],
                saving[RUNS - 1]
            );
        }
        println!("| stage | median ms | p99 ms | max ms | samples |");
        println!("|---|---|---|---|---|");
        for stage in [
            Stage::Render,
            Stage::Readback,
            Stage::RenderWhole,
            Stage::Detection,
            Stage::Law,
            Stage::Resolution,
            Stage::PerceptionToCommand,
            Stage::PerceptionToCommandSteady,
            Stage::PerceptionToCommandAcquisition,
            Stage::Physics,
        ] {
            if let Some(stats) = timings.stage(stage) {
                println!(
                    "| {} | {:.3} | {:.3} | {:.3} | {} |",
                    stage.name(),
                    stats.median,
                    stats.p99,
                    stats.max,
                    stats.samples
                );
            }
        }
    }
    physics_apart(&renderer);
}

/// The physics stage of the lockstep stereo loop, apart: each step timed as
/// the loop times it (`ArmSimulation::step` alone), joints commanded as
/// `cargo bench --bench physics` commands them, in four settings side by
/// side, three rounds of each in turn (medians of the rounds' medians):
/// the physics bench's own set-up (the shipped arm at 0.3 rad, its base at
/// the origin), the scenario's arm (its base and start joints) in an
/// `ArmSimulation` of its own, the loop's physics stepped back to back, and
/// the loop's physics with a capture of every camera (whole) each camera
/// period between the steps, where the loop has its camera cycles. The
/// difference between the last two is what the cycles between the steps
/// cost the step (its caches).
fn physics_apart(renderer: &Arc<Renderer>) {
    const STEPS: usize = 6_000;
    const ROUNDS: usize = 3;
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/stereo.toml");
    let scenario = Scenario::load(&path).unwrap();
    let per_capture = (scenario.runtime.physics_hz / scenario.runtime.camera_hz).round() as usize;
    let cell = scenario.cell(Some(&path)).unwrap();
    let dof = cell.initial_joints.len();
    let command = |step: usize| -> Vec<f64> {
        let t = step as f64 / scenario.runtime.physics_hz;
        (0..dof).map(|j| 0.2 * (t + j as f64).sin()).collect()
    };
    let params = PhysicsParams {
        dt_s: 1.0 / scenario.runtime.physics_hz,
        enforce_effort_limits: scenario.physics.enforce_effort_limits,
        repair_inertia: scenario.physics.repair_inertia,
        ..PhysicsParams::default()
    };
    let settings = [
        "the physics bench's set-up: the shipped arm at 0.3 rad, its base at the origin",
        "the scenario's arm, base and start joints, in an ArmSimulation of its own",
        "the loop's physics, stepped back to back",
        "the loop's physics, every camera captured each camera period between the steps",
    ];
    let mut results = vec![Vec::new(); settings.len()];
    for _ in 0..ROUNDS {
        for (setting, result) in results.iter_mut().enumerate() {
            // Each step: the command, then the step alone timed.
            let timed = match setting {
                0 | 1 => {
                    let (base, joints) = match setting {
                        0 => (Pose::identity(), vec![0.3; dof]),
                        _ => (cell.world_from_base, cell.initial_joints.clone()),
                    };
                    let mut sim = ArmSimulation::new(&cell.robot, &base, &joints, params).unwrap();
                    timed_steps(STEPS, |i| {
                        sim.command_velocities(&command(i));
                        let started = Instant::now();
                        sim.step();
                        started.elapsed()
                    })
                }
                _ => {
                    let cell = scenario.cell(Some(&path)).unwrap();
                    let mut looped = Loop::build(scenario.clone(), cell, renderer.clone()).unwrap();
                    timed_steps(STEPS, |i| {
                        looped.command_velocities(&command(i));
                        if setting == 3 && i % per_capture == 0 {
                            looped.capture().unwrap();
                        }
                        let started = Instant::now();
                        looped.step();
                        started.elapsed()
                    })
                }
            };
            result.push(timed.stage(Stage::Physics).expect("steps were timed"));
        }
    }
    println!("\nthe stereo loop's physics stage apart ({STEPS} steps, {ROUNDS} rounds in turn):");
    println!("| setting | step median µs | p99 µs |");
    println!("|---|---|---|");
    let middle = |mut ms: Vec<f64>| {
        ms.sort_by(f64::total_cmp);
        ms[ms.len() / 2] * 1e3
    };
    for (setting, rounds) in settings.iter().zip(results) {
        let medians = rounds.iter().map(|stats| stats.median).collect();
        let p99s = rounds.iter().map(|stats| stats.p99).collect();
        println!(
            "| {setting} | {:.1} | {:.1} |",
            middle(medians),
            middle(p99s)
        );
    }
}

/// `steps` steps, each timed by `step` (its index in, the time of what it
/// timed out), as the loop's physics stage.
fn timed_steps(steps: usize, mut step: impl FnMut(usize) -> Duration) -> Timings {
    let mut timings = Timings::default();
    for i in 0..steps {
        timings.record(Stage::Physics, step(i));
    }
    timings
}
