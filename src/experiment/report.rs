//! A sweep's report from its cases: the files one process writes
//! (`results.csv`, `summary.md`, the plots), written from the cases of a
//! journal, so that a sweep run in one process and the same sweep run in
//! shards and merged (`merge_report`, `servocell report`) give the same
//! files (the same bytes for the tables; the summary's sentence on the
//! timing says how the cases were run).

use std::path::{Path, PathBuf};

use super::benchmark::BenchmarkError;
use super::eye_in_hand::report::{EyeInHandSweepStats, write_section4, write_sweep_report};
use super::eye_in_hand::{
    EyeInHandRecord, EyeInHandScene, EyeInHandSweep, EyeInHandSweepError, EyeInHandSweepParams,
};
use super::physics_sweep::{PhysicsRecord, PhysicsSweep, PhysicsSweepParams, write_physics_report};
use super::shard::{JOURNAL, JournalError, Timing, merge, read_journal_header};
use super::stereo::report::{StereoSweepStats, write_offset_report, write_rotation_report};
use super::stereo::{
    Counts, OffsetParams, OffsetSweep, RotationParams, RotationRecord, RotationSweep, StereoSetup,
};
use crate::camera::CameraError;
use crate::output::OutputError;

/// Why a report could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The journals could not be read or merged.
    #[error(transparent)]
    Journal(#[from] JournalError),
    /// An output could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// The stereo sweep's task cannot be set up at its focal length.
    #[error("focal_px {focal_px}: {source}")]
    Focal {
        /// The focal length, px.
        focal_px: f64,
        /// Why.
        source: CameraError,
    },
    /// The eye-in-hand sweep's scene or Section 4 runs could not be set up
    /// or written.
    #[error(transparent)]
    EyeInHand(#[from] EyeInHandSweepError),
    /// The benchmark's report could not be written.
    #[error(transparent)]
    Benchmark(Box<BenchmarkError>),
    /// The first folder to report holds no journal.
    #[error("{dir} holds no {JOURNAL}: not the output folder of a sweep")]
    NotASweep {
        /// The folder.
        dir: PathBuf,
    },
    /// The journal is of a sweep this version does not report.
    #[error("{journal}: sweep '{sweep}' is not one this servocell reports")]
    UnknownSweep {
        /// The journal.
        journal: PathBuf,
        /// Its sweep's name.
        sweep: String,
    },
}

impl From<BenchmarkError> for ReportError {
    fn from(error: BenchmarkError) -> Self {
        ReportError::Benchmark(Box::new(error))
    }
}

/// What a report wrote.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Written {
    /// The sweep (`stereo`, `stereo-offset`, `stereo-physics`, `hybrid`).
    pub sweep: String,
    /// Its cases.
    pub cases: usize,
    /// The files written, by name.
    pub files: Vec<&'static str>,
    /// Lines worth printing (the Section 4 runs of the hybrid sweep).
    pub notes: Vec<String>,
}

/// Writes the rotation sweep's report of `done` into `dir`.
pub(crate) fn write_stereo(
    dir: &Path,
    params: &RotationParams,
    done: &[(usize, RotationRecord)],
    skipped: usize,
    timing: Timing,
) -> Result<Written, ReportError> {
    let task =
        StereoSetup::kim_section_v(params.focal_px).map_err(|source| ReportError::Focal {
            focal_px: params.focal_px,
            source,
        })?;
    let sweep = &params.sweep;
    let rows: Vec<_> = done.iter().map(|(id, r)| sweep.row(*id, r)).collect();
    write_rotation_report(
        dir,
        sweep,
        &task,
        &rows,
        StereoSweepStats {
            timing,
            skipped_cases: skipped,
        },
    )?;
    let mut files = vec!["results.csv", "summary.md", "convergence.png"];
    if sweep
        .types
        .contains(&crate::camera::calibration::MiscalibrationType::OUTWARD)
    {
        files.push("outward.png");
    }
    Ok(written(RotationSweep::NAME, sweep.case_count(), files))
}

/// Writes the offset sweep's report of `done` into `dir`.
pub(crate) fn write_offset(
    dir: &Path,
    params: &OffsetParams,
    done: &[(usize, Counts)],
    skipped: usize,
    timing: Timing,
) -> Result<Written, ReportError> {
    let task =
        StereoSetup::kim_section_v(params.focal_px).map_err(|source| ReportError::Focal {
            focal_px: params.focal_px,
            source,
        })?;
    let sweep = &params.sweep;
    write_offset_report(
        dir,
        sweep,
        &task,
        &sweep.rows(done),
        StereoSweepStats {
            timing,
            skipped_cases: skipped,
        },
    )?;
    Ok(written(
        OffsetSweep::NAME,
        sweep.case_count(),
        vec!["offset_results.csv", "summary.md", "offset.png"],
    ))
}

/// Writes the physics sweep's report of `done` into `dir`.
pub(crate) fn write_physics(
    dir: &Path,
    params: &PhysicsSweepParams,
    done: &[(usize, PhysicsRecord)],
    skipped: usize,
    timing: Timing,
) -> Result<Written, ReportError> {
    let sweep = &params.sweep;
    let rows: Vec<_> = done
        .iter()
        .map(|(id, record)| sweep.result(*id, record.clone()))
        .collect();
    write_physics_report(dir, params, &rows, skipped, timing)?;
    Ok(written(
        PhysicsSweep::NAME,
        sweep.run_count(),
        vec!["physics_results.csv", "summary.md", "physics.png"],
    ))
}

/// Writes the hybrid sweep's Monte-Carlo report of `done` into `dir`
/// (`skipped` cases did not run); with `section4`, also the two Section 4
/// runs.
pub(crate) fn write_eye_in_hand(
    dir: &Path,
    params: &EyeInHandSweepParams,
    done: &[(usize, EyeInHandRecord)],
    skipped: usize,
    timing: Timing,
    section4: bool,
) -> Result<Written, ReportError> {
    let sweep = params.sweep();
    let mut notes = Vec::new();
    let mut files = Vec::new();
    if section4 {
        let scene = EyeInHandScene::section4()?;
        notes = write_section4(dir, &scene, &sweep.settings, &sweep.plant)?;
        files.extend([
            "section4-26.csv",
            "section4-26.png",
            "section4-26-planned.csv",
            "section4-26-planned.png",
        ]);
    }
    let rows = sweep.rows(done);
    let deltas = sweep.delta_rows(&params.deltas, &rows, done);
    write_sweep_report(
        dir,
        &sweep,
        &rows,
        &deltas,
        EyeInHandSweepStats {
            timing,
            skipped_runs: skipped * sweep.runs_per_case(&params.deltas),
        },
    )?;
    files.extend(["results.csv", "summary.md", "success.png"]);
    if !deltas.is_empty() {
        files.push("delta_results.csv");
    }
    let mut report = written(EyeInHandSweep::NAME, sweep.case_count(), files);
    report.notes = notes;
    Ok(report)
}

fn written(sweep: &str, cases: usize, files: Vec<&'static str>) -> Written {
    Written {
        sweep: sweep.to_owned(),
        cases,
        files,
        notes: Vec::new(),
    }
}

/// `servocell report DIR...`: merges the journals of `dirs` (the output
/// folders of a sweep's shards) and writes the report one process would
/// have written into `out`. Refuses shards of different sweeps, a case
/// given twice and missing cases ([`merge`]).
pub(crate) fn merge_report(dirs: &[PathBuf], out: &Path) -> Result<Written, ReportError> {
    let first = dirs.first().ok_or(JournalError::NoFolder)?;
    let path = first.join(JOURNAL);
    if !path.exists() {
        return Err(ReportError::NotASweep { dir: first.clone() });
    }
    let sweep = read_journal_header(&path)?
        .ok_or_else(|| JournalError::NoHeader { path: path.clone() })?
        .sweep;
    let timing = Timing::Merged { shards: dirs.len() };
    match sweep.as_str() {
        RotationSweep::NAME => {
            let (header, done) = merge::<RotationRecord>(dirs)?;
            write_stereo(out, &header.params()?, &done, 0, timing)
        }
        OffsetSweep::NAME => {
            let (header, done) = merge::<Counts>(dirs)?;
            write_offset(out, &header.params()?, &done, 0, timing)
        }
        PhysicsSweep::NAME => {
            let (header, done) = merge::<PhysicsRecord>(dirs)?;
            write_physics(out, &header.params()?, &done, 0, timing)
        }
        EyeInHandSweep::NAME => {
            let (header, done) = merge::<EyeInHandRecord>(dirs)?;
            write_eye_in_hand(out, &header.params()?, &done, 0, timing, true)
        }
        super::benchmark::NAME => {
            let (header, done) = merge::<super::benchmark::BenchmarkRecord>(dirs)?;
            let params: super::benchmark::BenchmarkParams = header.params()?;
            let files = super::benchmark::report::write(out, &params, &done, timing)?;
            Ok(Written {
                sweep: sweep.clone(),
                cases: done.len(),
                files,
                notes: Vec::new(),
            })
        }
        other => Err(ReportError::UnknownSweep {
            journal: path.clone(),
            sweep: other.to_owned(),
        }),
    }
}
