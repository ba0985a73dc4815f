//! `servocell run`: one scenario through the closed loop, headless.

use std::path::{Path, PathBuf};

use clap::Args;

use super::progress_bar;

use crate::cancel::CancelFlag;
use crate::render::RenderError;
use crate::runtime::{Run, RunSummary, RuntimeError};
use crate::scenario::{FeatureSource, Scenario, WITHOUT_RERUN};

/// Flags of `servocell run`.
#[derive(Args)]
pub struct RunArgs {
    /// The scenario file (TOML; e.g. assets/stereo.toml), or a shipped
    /// scenario by name (default, stereo, wrist, two-pairs, iiwa-stereo,
    /// panda-wrist: the binary carries assets/NAME.toml); the built-in
    /// default scenario when left out.
    pub scenario: Option<PathBuf>,
    /// Output folder: frames/<camera>/NNNNNN.png, animation.gif, log.csv,
    /// features.csv, summary.json and plots.
    #[arg(long, default_value = "out/run")]
    pub out: PathBuf,
    /// Override a scenario value, e.g. `--set stereo.law=global-newton
    /// --set stereo.error_angle_deg=10` (dotted keys, TOML values; repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE", allow_hyphen_values = true)]
    pub set: Vec<String>,
    /// Replace the outputs of an earlier run found in the output folder
    /// (without it, such a folder is refused: its later frames would mix
    /// with this run's).
    #[arg(long)]
    pub overwrite: bool,
    /// Also write a rerun recording of the run to FILE.rrd (relative to the
    /// current folder; `runtime.rerun` in the scenario does the same,
    /// relative to --out): the arm's link poses, the cameras (pinholes and
    /// poses), every 3rd frame set's images (`runtime.rerun_image_stride`),
    /// the features and the time series, on the simulated time. Needs a
    /// build with `--features rerun`.
    #[arg(long, value_name = "FILE.rrd")]
    pub rerun: Option<PathBuf>,
}

/// Runs the scenario; `Ok(true)` when Ctrl-C cut it short.
pub fn run(args: RunArgs) -> Result<bool, String> {
    if let Some(file) = &args.rerun
        && !cfg!(feature = "rerun")
    {
        return Err(format!("--rerun {}: {WITHOUT_RERUN}", file.display()));
    }
    let mut scenario = Scenario::load_with_overrides(args.scenario.as_deref(), &args.set)
        .map_err(|e| e.to_string())?;
    if let Some(file) = &args.rerun {
        let file =
            std::path::absolute(file).map_err(|e| format!("--rerun {}: {e}", file.display()))?;
        scenario.runtime.rerun = Some(file);
        scenario
            .validate(
                args.scenario
                    .as_deref()
                    .unwrap_or(Path::new("<built-in scenario>")),
            )
            .map_err(|e| e.to_string())?;
    }
    let cancel = CancelFlag::on_ctrl_c().map_err(|e| e.to_string())?;
    let bar = progress_bar(
        (scenario.task.duration_s * 1e3).round() as u64,
        &format!("run {}", scenario.name),
        "ms simulated",
    );
    let summary = Run::new(scenario.clone())
        .file(args.scenario.as_deref())
        .out(&args.out)
        .overwrite(args.overwrite)
        .cancel_on(cancel)
        .run_with_progress(&|t_s| bar.set_position((t_s * 1e3) as u64));
    bar.finish_and_clear();
    let summary = summary.map_err(|error| match error {
        RuntimeError::Output(error) => format!("--out {}: {error}", args.out.display()),
        RuntimeError::Render(error @ RenderError::Write { .. }) => {
            format!("--out {}: {error}", args.out.display())
        }
        error => error.to_string(),
    })?;
    report(&summary, &args.out);
    if let Some(file) = &scenario.runtime.rerun {
        let file = args.out.join(file);
        println!(
            "  wrote the rerun recording {} (the rerun 0.36 viewer opens it: rerun {})",
            file.display(),
            file.display()
        );
    }
    Ok(summary.interrupted)
}

/// The steady-state and acquisition cycles' perception-to-command times,
/// as " (steady: N cycles, p99 x ms; acquisition: ...)".
fn steady_and_acquisition(summary: &RunSummary) -> String {
    let parts: Vec<String> = [
        ("steady", "perception_to_command_steady"),
        ("acquisition", "perception_to_command_acquisition"),
    ]
    .iter()
    .filter_map(|(what, stage)| {
        let l = summary.latency_ms.get(stage)?;
        Some(format!("{what}: {} cycles, p99 {:.3} ms", l.samples, l.p99))
    })
    .collect();
    if parts.is_empty() {
        String::new()
    } else {
        format!(" ({})", parts.join("; "))
    }
}

/// The result in a few lines.
fn report(summary: &RunSummary, out: &Path) {
    let latency = summary.latency_ms.get("perception_to_command");
    println!(
        "run {}: {} law {}, {} after {:.2} s simulated ({}): final error {:.2} mm{}",
        summary.name,
        serde_json::to_value(summary.task)
            .ok()
            .and_then(|v| v.as_str().map(str::to_owned))
            .unwrap_or_default(),
        summary.law,
        if summary.converged {
            "converged"
        } else {
            "NOT converged"
        },
        summary.sim_time_s,
        summary.stop_reason,
        summary.final_error_m * 1e3,
        summary
            .final_rotation_error_deg
            .map_or(String::new(), |deg| format!(", {deg:.3} deg")),
    );
    if !summary.stop_detail.is_empty() {
        println!("  stopped because: {}", summary.stop_detail);
    }
    println!(
        "  {:.1} s wall, {:.2}x real time ({} mode{}), perception-to-command median {:.3} ms, p99 {:.3} ms{}, {} deadline misses",
        summary.wall_time_s,
        summary.real_time_factor,
        summary.mode,
        match summary.features {
            FeatureSource::Detected => "",
            FeatureSource::Projected => ", features projected from the TRUE geometry, not detected",
        },
        latency.map_or(f64::NAN, |l| l.median),
        latency.map_or(f64::NAN, |l| l.p99),
        steady_and_acquisition(summary),
        summary.deadline_misses,
    );
    // No animation.gif is written without frames for it.
    let animation = match summary.frames_animated {
        0 => String::new(),
        frames => format!(" and animation.gif ({frames} frames)"),
    };
    println!(
        "  wrote {}/summary.json, log.csv, features.csv, error.png, image_error.png, velocities.png, joints.png, image_plane.png, {} frame sets under frames/{animation}",
        out.display(),
        summary.frames_saved,
    );
}
