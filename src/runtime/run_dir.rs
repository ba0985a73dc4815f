//! The run's output folder: [`run_to_dir`] runs a loop into it, and
//! [`write_outputs`] writes its files once the loop is over (`log.csv`,
//! `features.csv`, `summary.json` and the plots).

use std::path::{Path, PathBuf};

use super::closed_loop::Loop;
use super::error::RuntimeError;
use super::frames::FrameSink;
use super::plots::{chart_image, image_panels, plots};
use super::run_log::{features_csv, log_csv};
use super::summary::RunSummary;
use super::{RunRecord, run};
use crate::cancel::CancelFlag;
use crate::output::{OutputError, write_atomic, write_png_atomic};
use crate::plot::image_trajectories;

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

/// Writes `log.csv`, `features.csv`, `summary.json` and the plots into
/// `dir`; returns the paths written.
pub fn write_outputs(
    dir: &Path,
    record: &RunRecord,
    summary: &RunSummary,
) -> Result<Vec<PathBuf>, OutputError> {
    crate::cancel::begin_writing_outputs();
    let mut written = Vec::new();
    let log = dir.join("log.csv");
    write_atomic(&log, log_csv(&record.rows).as_bytes())?;
    written.push(log);
    let features = dir.join("features.csv");
    write_atomic(&features, features_csv(&record.rows).as_bytes())?;
    written.push(features);
    let path = dir.join("summary.json");
    let json = serde_json::to_string_pretty(summary).expect("the summary serialises");
    write_atomic(&path, format!("{json}\n").as_bytes())?;
    written.push(path);
    for (name, chart, series) in plots(record, summary.task) {
        let path = dir.join(name);
        let image = chart_image(&chart, &series).map_err(|e| OutputError::encode(&path, e))?;
        write_png_atomic(&path, &image)?;
        written.push(path);
    }
    let panels = image_panels(&record.rows, &record.camera_sizes);
    if !panels.is_empty() {
        let path = dir.join("image_plane.png");
        let title = format!("image-plane trajectories ({})", record.law);
        let image =
            image_trajectories(&title, &panels, 560).map_err(|e| OutputError::encode(&path, e))?;
        write_png_atomic(&path, &image)?;
        written.push(path);
    }
    Ok(written)
}
