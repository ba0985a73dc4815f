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
pub use perturbation::{Axis, PerturbationError};
pub use run::{Benchmark, BenchmarkParams, BenchmarkRecord};
pub use suite::Suite;

use suite::{MAX_CASES, MAX_TRIALS};

use crate::cancel::CancelFlag;
use crate::experiment::shard::{JournalError, JournalHeader, Shard, ShardRun, Timing};
use crate::output::OutputError;
use crate::plot::PlotError;
use crate::render::{RenderError, Renderer};
use crate::robot::RobotError;
use crate::runtime::RuntimeError;
use crate::scenario::{NotStereoTask, ScenarioError, TaskKind};
use crate::servo::kim::KimSetupError;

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
    #[error(transparent)]
    Suite(Box<SuiteError>),
    /// A law is unknown or the laws are wrong.
    #[error(transparent)]
    Law(#[from] LawError),
    /// The renderer could not be made.
    #[error(transparent)]
    Renderer(#[from] RenderError),
    /// A case through the loop was given no renderer.
    #[error("the loop mode needs a renderer")]
    NoRenderer,
    /// The region map of a stereo task could not be computed.
    #[error("the region map of task '{task}': {source}")]
    RegionMap {
        /// The task.
        task: String,
        /// Why.
        source: Box<CaseError>,
    },
    /// A figure could not be drawn.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// A figure could not be encoded as PNG.
    #[error("encoding {what}: {source}")]
    Png {
        /// The figure (`a plot`, `the region map`).
        what: &'static str,
        /// What the encoder said.
        source: image::ImageError,
    },
    /// The report's JSON could not be written.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// The journal could not be written or read.
    #[error(transparent)]
    Journal(JournalError),
    /// The report could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
}

impl From<SuiteError> for BenchmarkError {
    fn from(error: SuiteError) -> Self {
        BenchmarkError::Suite(Box::new(error))
    }
}

/// What is wrong with a suite: its file, a task, a variant, an axis, or
/// the cases it makes. `suite` is where the suite came from (a path, or
/// `<shipped suite NAME>`).
#[derive(Debug, Error)]
pub enum SuiteError {
    /// Neither a suite file nor a shipped suite.
    #[error("--suite {suite}: {source} (nor is it a shipped suite: {shipped})")]
    Unreadable {
        /// The name or path given.
        suite: String,
        /// The shipped suites, comma-separated.
        shipped: String,
        /// Why the file could not be read.
        source: std::io::Error,
    },
    /// The file is not a suite file.
    #[error("{suite}: {}", .source.to_string().trim().replace('\n', " "))]
    Parse {
        /// The suite.
        suite: String,
        /// What the TOML parser said.
        source: toml::de::Error,
    },
    /// `--tasks` names a task the suite does not have.
    #[error("--tasks: no task '{wanted}' in {suite} (its tasks: {tasks})")]
    NoSuchTask {
        /// The task asked for.
        wanted: String,
        /// The suite.
        suite: String,
        /// Its tasks, comma-separated.
        tasks: String,
    },
    /// The suite has no task.
    #[error("{suite}: the suite has no task")]
    NoTask {
        /// The suite.
        suite: String,
    },
    /// `trials` out of range.
    #[error("{suite}: trials = {trials}: must be from 1 to {MAX_TRIALS}")]
    Trials {
        /// The suite.
        suite: String,
        /// The value.
        trials: usize,
    },
    /// `start_jitter_m` out of range.
    #[error("{suite}: start_jitter_m = {value}: must be in [0, 0.1] m")]
    StartJitterM {
        /// The suite.
        suite: String,
        /// The value.
        value: f64,
    },
    /// `start_jitter_deg` out of range.
    #[error("{suite}: start_jitter_deg = {value}: must be in [0, 30] deg")]
    StartJitterDeg {
        /// The suite.
        suite: String,
        /// The value.
        value: f64,
    },
    /// Two tasks of one name.
    #[error("{suite}: two tasks are called '{task}'")]
    TwoTasks {
        /// The suite.
        suite: String,
        /// The name.
        task: String,
    },
    /// Two variants of one name in a task.
    #[error("{suite}: task '{task}' has two variants called '{variant}'")]
    TwoVariants {
        /// The suite.
        suite: String,
        /// The task.
        task: String,
        /// The name.
        variant: String,
    },
    /// An axis given twice.
    #[error("{suite}: axis {axis} is given twice")]
    AxisTwice {
        /// The suite.
        suite: String,
        /// The axis.
        axis: Axis,
    },
    /// An axis without levels.
    #[error("{suite}: axis {axis} has no level")]
    NoLevel {
        /// The suite.
        suite: String,
        /// The axis.
        axis: Axis,
    },
    /// A level an axis does not take.
    #[error("{suite}: {source}")]
    Level {
        /// The suite.
        suite: String,
        /// Why.
        source: PerturbationError,
    },
    /// A variant's scenario does not load or resolve.
    #[error("{suite}: task '{task}', variant '{variant}': {source}")]
    Variant {
        /// The suite.
        suite: String,
        /// The task.
        task: String,
        /// The variant.
        variant: String,
        /// Why.
        source: Box<ScenarioError>,
    },
    /// A task's variants are of different task kinds.
    #[error(
        "{suite}: task '{task}', variant '{variant}': its variants must all be of one task kind"
    )]
    MixedKinds {
        /// The suite.
        suite: String,
        /// The task.
        task: String,
        /// The first variant of another kind.
        variant: String,
    },
    /// No law runs on any of the suite's tasks.
    #[error("{suite}: no law runs on any of its tasks")]
    NoLawRuns {
        /// The suite.
        suite: String,
    },
    /// More cases than a benchmark may have.
    #[error("{suite}: {cases} cases, more than the {MAX_CASES} a benchmark may have")]
    TooManyCases {
        /// The suite.
        suite: String,
        /// How many.
        cases: usize,
    },
    /// A case's perturbed scenario is not a valid scenario.
    #[error("{suite}: task '{task}', {axis} {level}: {source}")]
    Case {
        /// The suite.
        suite: String,
        /// The task.
        task: String,
        /// The axis's name (`none` for the nominal case).
        axis: String,
        /// Its level.
        level: f64,
        /// Why.
        source: Box<CaseError>,
    },
}

/// What is wrong with the laws of a benchmark.
#[derive(Debug, Error)]
pub enum LawError {
    /// A name that is no built-in law's.
    #[error("no built-in law '{name}' (the built-in laws: {known})")]
    Unknown {
        /// The name.
        name: String,
        /// The built-in laws, comma-separated.
        known: String,
    },
    /// No law at all.
    #[error("no law to benchmark")]
    NoLaw,
    /// A law with an empty name.
    #[error("a law has an empty name")]
    EmptyName,
    /// Two laws of one name.
    #[error("two laws are called '{name}': give each its own name")]
    Duplicate {
        /// The name.
        name: String,
    },
    /// A law for a task kind the suite has no task of.
    #[error("law '{law}' is for the {} task, and suite {suite} has none (its tasks: {tasks})", .kind.label())]
    NoTask {
        /// The law.
        law: String,
        /// Its task kind.
        kind: TaskKind,
        /// The suite's name.
        suite: String,
        /// The suite's tasks, comma-separated.
        tasks: String,
    },
}

/// Why one case could not be set up or run. The benchmark goes on: the
/// case is a failed run, with this error's message as its detail.
#[derive(Debug, Error)]
pub enum CaseError {
    /// The perturbation does not apply.
    #[error(transparent)]
    Perturbation(#[from] PerturbationError),
    /// The perturbed scenario is invalid or does not resolve.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The arm's kinematics refused a configuration.
    #[error(transparent)]
    Robot(#[from] RobotError),
    /// The loop (or a task's belief) could not be built or run.
    #[error(transparent)]
    Runtime(Box<RuntimeError>),
    /// The scenario's task is not the stereo task.
    #[error(transparent)]
    NotStereo(#[from] NotStereoTask),
    /// A Kim controller could not be built.
    #[error(transparent)]
    KimSetup(#[from] KimSetupError),
    /// The eye-in-hand task without its camera.
    #[error("the eye-in-hand task has no wrist camera")]
    NoWristCamera,
    /// The eye-in-hand task without a goal configuration.
    #[error("no goal configuration")]
    NoGoal,
    /// An object marker the goal's camera does not see.
    #[error("an object marker is out of the goal's view")]
    MarkerOutOfGoalView,
}

impl From<RuntimeError> for CaseError {
    fn from(error: RuntimeError) -> Self {
        CaseError::Runtime(Box::new(error))
    }
}

/// What a benchmark run in one process came to.
#[derive(Clone, Debug)]
pub struct BenchmarkReport {
    /// Its parameters.
    pub params: BenchmarkParams,
    /// Every case's record, in id order.
    pub records: Vec<(usize, BenchmarkRecord)>,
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
    let shard = ShardRun::<BenchmarkRecord>::open(out, &header, false)?;
    let renderer = match mode {
        BenchmarkMode::Loop => Some(Arc::new(Renderer::new()?)),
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
