//! The visual-servoing benchmark: standard tasks × perturbations × laws,
//! through the full loop (rendered images, detection, physics) or
//! kinematically (projected features, an ideal plant), scored with the
//! metrics of Gans, Hutchinson and Corke, in one report where a user's law
//! is a row beside the built-in ones.
//!
//! - **Tasks** ([`suite`]): scenario files under `assets/benchmark/` (the
//!   canonical eye-in-hand motions of Chaumette 1998 and Gans et al. 2003 on
//!   the 16-marker object, Kim's stereo task, Malis's Section 4 case), each
//!   with its variants (start poses).
//! - **Perturbations** ([`perturbation`]): levels of named axes, applied to
//!   the scenario's keys: calibration errors of every kind, feature noise,
//!   latency, dropped frames, occlusion.
//! - **Laws** ([`law`]): the built-in ones by name, a user's from a
//!   factory ([`BenchmarkLaw::eye_in_hand`], [`BenchmarkLaw::stereo`]).
//! - **Cases** ([`case`]): task × variant × law × perturbation × trial,
//!   with stable ids, sharded and journalled as the sweeps are.
//! - **Metrics** ([`metrics`]) per run, and the stability condition of the
//!   paper where one is stated; the report ([`report`]) summarises them
//!   per task × law × level and writes `results.csv`, `summary.md`,
//!   `results.json`, the plots and a static `index.html`.
//!
//! A law of one's own, benchmarked beside the built-in ones:
//!
//! ```no_run
//! use servocell::experiment::benchmark::{self, BenchmarkLaw, BenchmarkMode, LawSource};
//! use servocell::servo::{classic::IbvsDepth, classic::IbvsServo};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let mut laws = BenchmarkLaw::built_in();
//! laws.push(BenchmarkLaw::eye_in_hand("ibvs-gain-2", LawSource::Rust, |_scenario| {
//!     Box::new(IbvsServo::new(2.0, IbvsDepth::Desired))
//! }));
//! let cancel = servocell::cancel::CancelFlag::new();
//! let report = benchmark::run_to_dir("quick", &[], laws, BenchmarkMode::Kinematic, "out/bench".as_ref(), &cancel)?;
//! println!("{} runs, {} succeeded", report.runs, report.successes);
//! # Ok(()) }
//! ```

pub mod case;
pub mod kinematic;
pub mod law;
pub mod metrics;
pub mod perturbation;
pub mod region;
pub mod report;
pub mod run;
pub mod suite;

use std::path::Path;
use std::sync::Arc;

use serde::{Deserialize, Serialize};
use thiserror::Error;

pub use law::{BenchmarkLaw, LawSource};
pub use metrics::{Failure, RunMetrics};
pub use perturbation::Axis;
pub use run::{Benchmark, BenchmarkParams, CaseRecord};
pub use suite::Suite;

use crate::cancel::CancelFlag;
use crate::experiment::shard::{JournalError, JournalHeader, Shard, ShardRun, Timing};
use crate::output::OutputError;
use crate::render::Renderer;

/// The journal's sweep name of a benchmark.
pub const NAME: &str = "benchmark";

/// How the cases are run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BenchmarkMode {
    /// Through the full loop: Rapier arm, rendered images, detection.
    Loop,
    /// Projected features and an ideal plant.
    Kinematic,
}

serde_names!(BenchmarkMode);

impl BenchmarkMode {
    /// What the reports call it.
    pub fn description(self) -> &'static str {
        match self {
            BenchmarkMode::Loop => {
                "through the full loop (Rapier arm, rendered images, blob detection)"
            }
            BenchmarkMode::Kinematic => "kinematic (projected features, an ideal plant)",
        }
    }
}

/// Why a benchmark did not run.
#[derive(Debug, Error)]
pub enum BenchmarkError {
    /// The suite (a task, a variant, an axis) is wrong.
    #[error("{0}")]
    Suite(String),
    /// A law is unknown or the laws are wrong.
    #[error("{0}")]
    Law(String),
    /// A run could not go on (the renderer failed).
    #[error("{0}")]
    Run(String),
    /// The journal could not be written or read.
    #[error(transparent)]
    Journal(JournalError),
    /// The report could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// What a benchmark run in one process came to.
#[derive(Clone, Debug)]
pub struct BenchmarkReport {
    /// Its parameters.
    pub params: BenchmarkParams,
    /// Every case's record, in id order.
    pub records: Vec<(usize, CaseRecord)>,
    /// Runs done.
    pub runs: usize,
    /// Runs that succeeded.
    pub successes: usize,
    /// The files written.
    pub files: Vec<&'static str>,
}

/// Runs the suite `suite` (a shipped suite's name or a suite file; only
/// the tasks `tasks` names when it is not empty) for `laws` in `mode`, in
/// this process, into the folder `out` (which must exist or be creatable;
/// its earlier benchmark files are replaced): the journal, then the report.
/// `cancel` stops it between runs (the report then holds the runs done).
pub fn run_to_dir(
    suite: &str,
    tasks: &[String],
    laws: Vec<BenchmarkLaw>,
    mode: BenchmarkMode,
    out: &Path,
    cancel: &CancelFlag,
) -> Result<BenchmarkReport, BenchmarkError> {
    let benchmark = Benchmark::new(Suite::load(suite, tasks)?, laws, mode)?;
    crate::output::prepare_dir(out)?;
    let params = benchmark.params();
    let header = JournalHeader::new(NAME, &params, benchmark.cases().len(), Shard::WHOLE)?;
    let shard = ShardRun::<CaseRecord>::open(out, &header, false)?;
    let renderer = match mode {
        BenchmarkMode::Loop => Some(Arc::new(
            Renderer::new().map_err(|e| BenchmarkError::Run(e.to_string()))?,
        )),
        BenchmarkMode::Kinematic => None,
    };
    let started = std::time::Instant::now();
    let done = benchmark.run_shard(shard, renderer.as_ref(), &|| {}, cancel)?;
    let timing = Timing::Run {
        wall_time_s: started.elapsed().as_secs_f64(),
        threads: rayon::current_num_threads(),
        resumed_cases: 0,
    };
    let files = report::write(out, &params, &done.rows, timing)?;
    Ok(BenchmarkReport {
        runs: done.rows.len(),
        successes: done.rows.iter().filter(|(_, r)| r.success).count(),
        records: done.rows,
        params,
        files,
    })
}
