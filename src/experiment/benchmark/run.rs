//! Running a benchmark: its cases one by one through the full loop (the
//! renderer already uses every core), or in parallel with the ideal plant,
//! each case's record appended to the journal as it finishes
//! ([`crate::experiment::shard`]).

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::case::{CaseGrid, CaseSpec, case_scenario};
use super::law::{BenchmarkLaw, LawInfo, check_laws};
use super::metrics::{Failure, RunMetrics, Sample, TaskGeometry, Trace, failure};
use super::perturbation::Axis;
use super::suite::{AxisLevels, LoadedTask, MAX_CASES, Suite, SuiteFile};
use super::{BenchmarkError, BenchmarkMode, CaseError, LawError, SuiteError, kinematic};
use crate::cancel::CancelFlag;
use crate::experiment::Completed;
use crate::experiment::shard::{JournalError, ShardRun};
use crate::experiment::stereo::StereoSetup;
use crate::render::Renderer;
use crate::runtime::{self, FrameSink, Loop, Mode, TaskLaw};
use crate::scenario::{Cell, Scenario, TaskKind};
use crate::servo::guard::BudgetClock;
use crate::servo::malis::stability_condition;

/// A benchmark ready to run: a suite, the laws, the mode and the cases.
#[derive(Debug)]
pub struct Benchmark {
    suite: Suite,
    laws: Vec<BenchmarkLaw>,
    mode: BenchmarkMode,
    cases: Vec<CaseSpec>,
}

/// What one case came to: a line of the journal, a row of `results.csv`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BenchmarkRecord {
    /// Within tolerance (for `task.settle_s`) before the time limit.
    pub success: bool,
    /// Why not.
    pub failure: Option<Failure>,
    /// The failure's detail (empty on success).
    pub detail: String,
    /// Why the run stopped (`converged`, `duration`, `features_lost`).
    pub stop: String,
    /// The metrics (`None` when the case could not be set up).
    pub metrics: Option<RunMetrics>,
    /// Whether the paper's stability condition held for the case's
    /// calibration (Kim's local stability of the true loop at the target;
    /// Malis's Theorems 2 and 4); `None` for a law without one.
    pub theory_holds: Option<bool>,
}

/// What a report says of a task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskInfo {
    /// Its name.
    pub name: String,
    /// Its kind.
    pub kind: TaskKind,
    /// Its scenario file.
    pub scenario: String,
    /// What it is.
    pub description: String,
    /// Its variants' names.
    pub variants: Vec<String>,
    /// Its variants' overrides.
    pub sets: Vec<Vec<String>>,
    /// A digest of each variant's scenario (the check that shards ran the
    /// same tasks).
    pub digests: Vec<String>,
}

/// A benchmark's parameters: what its journal's header holds and its
/// report is written from (the case list follows from them).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BenchmarkParams {
    /// The suite's name.
    pub suite: String,
    /// Its description.
    pub description: String,
    /// Where it came from.
    pub source: String,
    /// The seed.
    pub seed: u64,
    /// Runs per case.
    pub trials: usize,
    /// Through the loop or kinematic.
    pub mode: BenchmarkMode,
    /// The tasks.
    pub tasks: Vec<TaskInfo>,
    /// The laws.
    pub laws: Vec<LawInfo>,
    /// The axes and their levels.
    pub axes: Vec<AxisLevels>,
}

impl BenchmarkParams {
    /// The cases, in id order.
    pub fn cases(&self) -> Vec<CaseSpec> {
        CaseGrid {
            tasks: self
                .tasks
                .iter()
                .map(|t| (t.kind, t.variants.len()))
                .collect(),
            laws: self.laws.iter().map(|l| l.kind).collect(),
            axes: &self.axes,
            trials: self.trials,
            rendered: self.mode == BenchmarkMode::Loop,
        }
        .cases()
    }

    /// The unit of `axis`'s levels, `-` for the nominal case.
    pub fn unit(axis: Option<Axis>) -> &'static str {
        axis.map_or("-", Axis::unit)
    }
}

impl Benchmark {
    /// The benchmark of `laws` on `suite` in `mode`. Refuses an empty law
    /// list, two laws of one name, a law whose task kind the suite has no
    /// task of, and a benchmark without cases.
    pub fn new(
        suite: Suite,
        laws: Vec<BenchmarkLaw>,
        mode: BenchmarkMode,
    ) -> Result<Self, BenchmarkError> {
        check_laws(&laws)?;
        for law in &laws {
            if !suite.tasks.iter().any(|t| t.kind == law.kind) {
                let tasks: Vec<&str> = suite.tasks.iter().map(|t| t.entry.name.as_str()).collect();
                return Err(LawError::NoTask {
                    law: law.name.clone(),
                    kind: law.kind,
                    suite: suite.file.name.clone(),
                    tasks: tasks.join(", "),
                }
                .into());
            }
        }
        let grid = CaseGrid {
            tasks: suite
                .tasks
                .iter()
                .map(|t| (t.kind, t.variants.len()))
                .collect(),
            laws: laws.iter().map(|l| l.kind).collect(),
            axes: &suite.file.axes,
            trials: suite.file.trials,
            rendered: mode == BenchmarkMode::Loop,
        };
        let cases = grid.cases();
        if cases.is_empty() {
            return Err(SuiteError::NoLawRuns {
                suite: suite.source.clone(),
            }
            .into());
        }
        if cases.len() > MAX_CASES {
            return Err(SuiteError::TooManyCases {
                suite: suite.source.clone(),
                cases: cases.len(),
            }
            .into());
        }
        // Every perturbed scenario is checked before anything runs.
        for case in &cases {
            let task = &suite.tasks[case.task];
            case_scenario(&suite.file, task, case)
                .map_err(CaseError::from)
                .and_then(|s| s.validate(&task.scenario_file).map_err(CaseError::from))
                .map_err(|source| SuiteError::Case {
                    suite: suite.source.clone(),
                    task: task.entry.name.clone(),
                    axis: case.perturbation.axis_name(),
                    level: case.perturbation.level,
                    source: Box::new(source),
                })?;
        }
        Ok(Self {
            suite,
            laws,
            mode,
            cases,
        })
    }

    /// The mode.
    pub fn mode(&self) -> BenchmarkMode {
        self.mode
    }

    /// Its cases, in id order.
    pub fn cases(&self) -> &[CaseSpec] {
        &self.cases
    }

    /// The parameters its journal and report hold.
    pub fn params(&self) -> BenchmarkParams {
        let file: &SuiteFile = &self.suite.file;
        BenchmarkParams {
            suite: file.name.clone(),
            description: file.description.clone(),
            source: self.suite.source.clone(),
            seed: file.seed,
            trials: file.trials,
            mode: self.mode,
            tasks: self.suite.tasks.iter().map(task_info).collect(),
            laws: self.laws.iter().map(LawInfo::from).collect(),
            axes: file.axes.clone(),
        }
    }

    /// Runs case `id` (`renderer` is needed through the loop). A case that
    /// cannot be set up, or whose law misbehaves, is a failed run, not an
    /// error; an error is what stops the benchmark (the renderer failing).
    pub fn run_case(
        &self,
        id: usize,
        renderer: Option<&Arc<Renderer>>,
    ) -> Result<BenchmarkRecord, BenchmarkError> {
        let case = &self.cases[id];
        let task = &self.suite.tasks[case.task];
        let law = &self.laws[case.law];
        let setup_failed = |detail: String| BenchmarkRecord {
            success: false,
            failure: Some(Failure::Setup),
            detail,
            stop: "setup".to_owned(),
            metrics: None,
            theory_holds: None,
        };
        let scenario = match case_scenario(&self.suite.file, task, case) {
            Ok(scenario) => scenario,
            Err(e) => return Ok(setup_failed(e.to_string())),
        };
        let cell = match scenario.cell(Some(&task.scenario_file)) {
            Ok(cell) => cell,
            Err(e) => return Ok(setup_failed(e.to_string())),
        };
        let geometry = match TaskGeometry::of(&scenario, &cell) {
            Ok(geometry) => geometry,
            Err(e) => return Ok(setup_failed(e.to_string())),
        };
        let theory_holds = theory(&scenario, &cell, law);
        // Every law behind a guard, its budget on CPU time (the loop's own
        // in lockstep; the kinematic run's here).
        let task_law = law.make(&scenario);
        let trace = match self.mode {
            BenchmarkMode::Loop => {
                let renderer = renderer.ok_or(BenchmarkError::NoRenderer)?;
                loop_trace(scenario, cell, task_law, renderer)
            }
            BenchmarkMode::Kinematic => {
                let budget = scenario.runtime.law_budget();
                let (task_law, fault) = task_law.guarded(budget, BudgetClock::ThreadCpu);
                kinematic::run(&scenario, &cell, &geometry, task_law).map(|mut trace| {
                    trace.law_fault = fault.get();
                    trace
                })
            }
        };
        let trace = match trace {
            Ok(trace) => trace,
            Err(e) => return Ok(setup_failed(e.to_string())),
        };
        let success =
            matches!(trace.stop, runtime::StopReason::Converged) && trace.law_fault.is_none();
        let failed = if success { None } else { failure(&trace) };
        Ok(BenchmarkRecord {
            success,
            failure: failed.as_ref().map(|(f, _)| *f),
            detail: failed.map(|(_, d)| d).unwrap_or_default(),
            stop: trace.stop.name().to_owned(),
            metrics: geometry.metrics(&trace, success),
            theory_holds,
        })
    }

    /// Runs a shard's pending cases (through the loop one after the other,
    /// kinematic ones in parallel), each appended to its journal as it
    /// finishes; stops between cases when `cancel` is set.
    pub fn run_shard(
        &self,
        shard: ShardRun<BenchmarkRecord>,
        renderer: Option<&Arc<Renderer>>,
        on_case_done: &(dyn Fn() + Sync),
        cancel: &CancelFlag,
    ) -> Result<Completed<(usize, BenchmarkRecord)>, BenchmarkError> {
        // Two loops side by side on 2 cores took 0.87 of the time of one
        // after the other (the quick suite): not worth a second renderer's
        // memory and the cores' contention.
        let parallel = self.mode == BenchmarkMode::Kinematic;
        shard.run(parallel, cancel, |id| {
            let record = self.run_case(id, renderer)?;
            on_case_done();
            Ok(record)
        })
    }
}

/// A run through the full loop, as the metrics see it.
fn loop_trace(
    mut scenario: Scenario,
    cell: Cell,
    law: TaskLaw,
    renderer: &Arc<Renderer>,
) -> Result<Trace, CaseError> {
    scenario.runtime.mode = Mode::Lockstep;
    let looped = Loop::build_with_law(scenario, cell, renderer.clone(), law)?;
    let record = runtime::run(
        looped,
        Mode::Lockstep,
        &mut FrameSink::none(),
        &|_| {},
        &CancelFlag::new(),
    )?;
    let samples = record
        .rows
        .iter()
        .map(|row| Sample {
            t_s: row.t_s,
            world_from_effector: row.world_from_effector,
            q: row.q.clone(),
            q_dot: row.q_dot.clone(),
            status: row.status,
            resolve: row.resolve.clone(),
        })
        .collect();
    Ok(Trace {
        samples,
        stop: record.stop,
        law_fault: None,
    })
}

/// Whether the paper's stability condition holds for `law` in the case's
/// calibration: Kim's (the TRUE loop linearised at the target is
/// exponentially stable) for his laws, Malis's Theorems 2 and 4 for the
/// 2 1/2 D laws; `None` for the others.
fn theory(scenario: &Scenario, cell: &Cell, law: &BenchmarkLaw) -> Option<bool> {
    match scenario.task.kind {
        TaskKind::Stereo => {
            let kim = law.kim_law()?;
            let stereo = cell.stereo().ok()?;
            let (believed, _) = crate::runtime::task::stereo_belief(scenario, cell).ok()?;
            let setup = StereoSetup {
                rig: stereo.rig,
                target: stereo.target,
                start_radius_m: stereo.start_radius_m,
                tolerance_m: scenario.task.tolerance_m,
            };
            let controller = setup.controller(kim, believed.rig).ok()?;
            let closed_loop = controller.closed_loop_jacobian(&stereo.rig.jacobian(&stereo.target));
            Some(crate::geometry::slowest_decay_rate(&closed_loop) > 0.0)
        }
        TaskKind::EyeInHand => {
            if !law.eye_in_hand_law()?.is_malis() {
                return None;
            }
            let wrist = cell.eye_in_hand?;
            let camera = &cell.cameras[wrist.camera];
            let start = cell
                .robot
                .forward_kinematics(&cell.initial_joints, &cell.world_from_base)
                .ok()?
                .world_from_link;
            let goal = cell
                .robot
                .forward_kinematics(cell.goal_joints.as_deref()?, &cell.world_from_base)
                .ok()?
                .world_from_link;
            let goal_camera = camera.truth.pinhole(&goal);
            let believed =
                crate::runtime::task::eye_in_hand_belief(scenario, cell, &start, &goal_camera)
                    .ok()?;
            let effector_from_camera = start[cell.effector_link.0].inverse()
                * camera.truth.mount.world_from_camera(&start);
            Some(
                stability_condition(
                    &camera.truth.intrinsics,
                    &effector_from_camera,
                    &believed.camera,
                )
                .holds(),
            )
        }
    }
}

/// A task as its report names it.
fn task_info(task: &LoadedTask) -> TaskInfo {
    TaskInfo {
        name: task.entry.name.clone(),
        kind: task.kind,
        scenario: task.scenario_file.display().to_string(),
        description: task.entry.description.clone(),
        variants: SuiteFile::variants(&task.entry)
            .into_iter()
            .map(|v| v.name)
            .collect(),
        sets: SuiteFile::variants(&task.entry)
            .into_iter()
            .map(|v| v.set)
            .collect(),
        digests: task
            .variants
            .iter()
            .map(|(scenario, _)| digest(scenario))
            .collect(),
    }
}

/// A digest of a scenario: FNV-1a of its JSON, in hex.
fn digest(scenario: &Scenario) -> String {
    let text = serde_json::to_string(scenario).unwrap_or_default();
    let hash = text.bytes().fold(0xcbf2_9ce4_8422_2325u64, |hash, byte| {
        (hash ^ u64::from(byte)).wrapping_mul(0x0100_0000_01b3)
    });
    format!("{hash:016x}")
}

impl From<JournalError> for BenchmarkError {
    fn from(error: JournalError) -> Self {
        BenchmarkError::Journal(error)
    }
}
