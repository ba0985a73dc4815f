//! The closed loop: perception-to-command latency stage by stage for the
//! three 640×480 cameras (target: under 1 ms from image available to motor
//! command), steady state and acquisition apart, and the real-time factor
//! of lockstep runs with physics at 1 kHz and three cameras at 30 Hz
//! (target: 10×), the loop alone and writing what `servocell run` writes
//! (every 3rd frame set as PNGs and in `animation.gif`, the log, the
//! plots). Three runs of each; the per-stage figures pool the cycles of
//! the loop-alone runs.
//!
//! `cargo bench --bench closed_loop`

use std::path::Path;
use std::sync::Arc;

use servocell::cancel::CancelFlag;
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
}
