//! A benchmark suite: its tasks (scenario files and their variants) and
//! its perturbation axes with their levels, read from a TOML file. The
//! shipped suites (`quick`: CI's; `default`: the loop in under 20 minutes;
//! `full`: every variant) are `assets/benchmark/*.toml`, and
//! the binary carries them with their task files.
//!
//! ```toml
//! name = "mine"
//! description = "what it is for"
//! seed = 1          # the faults' draws and the trials' start jitter
//! trials = 1        # runs per case: trial 0 from the variant's start, the
//!                   # others from a start jittered by start_jitter_m/_deg
//!
//! [[tasks]]
//! name = "optical-axis-rotation"
//! scenario = "optical-axis-rotation.toml"   # relative to this file
//! description = "Rotation about the optical axis (Chaumette 1998)"
//! variants = [ { name = "90deg", set = ["eye_in_hand.start_roll_deg=90"] } ]
//!
//! [[axes]]
//! name = "camera-rotation"   # see Axis
//! levels = [5.0, 10.0]
//! ```

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::perturbation::Axis;
use super::{BenchmarkError, SuiteError};
use crate::scenario::{Cell, Scenario, ScenarioError, TaskKind};

/// The suites the binary carries, by name, with their text.
pub const SHIPPED_SUITES: [(&str, &str); 3] = [
    (
        "quick",
        include_str!("../../../assets/benchmark/quick.toml"),
    ),
    (
        "default",
        include_str!("../../../assets/benchmark/default.toml"),
    ),
    ("full", include_str!("../../../assets/benchmark/full.toml")),
];

/// The folder the shipped suites' task files are named from.
const SHIPPED_FOLDER: &str = "benchmark";

/// The most cases one benchmark may have.
pub const MAX_CASES: usize = 1_000_000;

/// The suite `servocell benchmark` runs when none is given (the loop in
/// under 20 minutes on 2 cores).
pub const DEFAULT_SUITE: &str = "default";

/// The suite CI runs (`servocell benchmark --quick`, and Python's
/// `benchmark()` when no suite is given).
pub const QUICK_SUITE: &str = "quick";

/// The most runs per case (a suite's `trials`, `--trials`).
pub const MAX_TRIALS: usize = 10_000;

/// A suite file as written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuiteFile {
    /// Its name in the reports.
    pub name: String,
    /// What it is for.
    #[serde(default)]
    pub description: String,
    /// The seed of the faults' draws and the start jitter.
    #[serde(default = "one")]
    pub seed: u64,
    /// Runs per case.
    #[serde(default = "one_usize")]
    pub trials: usize,
    /// How far a trial after the first moves the start, m (uniform in a
    /// ball).
    #[serde(default = "default_jitter_m")]
    pub start_jitter_m: f64,
    /// ... and how far it rolls the wrist camera's start, deg (uniform).
    #[serde(default = "default_jitter_deg")]
    pub start_jitter_deg: f64,
    /// The tasks.
    #[serde(default)]
    pub tasks: Vec<TaskEntry>,
    /// The axes.
    #[serde(default)]
    pub axes: Vec<AxisLevels>,
}

fn one() -> u64 {
    1
}
fn one_usize() -> usize {
    1
}
fn default_jitter_m() -> f64 {
    0.01
}
fn default_jitter_deg() -> f64 {
    2.0
}

/// A task of a suite file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskEntry {
    /// Its name in the reports.
    pub name: String,
    /// The scenario file, relative to the suite file.
    pub scenario: PathBuf,
    /// What it is.
    #[serde(default)]
    pub description: String,
    /// Its variants (start poses, or any other `--set`); one variant
    /// `nominal` of the file as it is when absent.
    #[serde(default)]
    pub variants: Vec<Variant>,
}

/// A variant of a task: `--set` overrides on its scenario file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Variant {
    /// Its name in the reports.
    pub name: String,
    /// The overrides, `key=value` as `servocell run --set` takes them.
    #[serde(default)]
    pub set: Vec<String>,
}

/// An axis and its levels (the nominal case, the scenario as it is, is
/// always run besides).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisLevels {
    /// The axis.
    pub name: Axis,
    /// Its levels.
    pub levels: Vec<f64>,
}

/// A suite ready to run: the file, and each task's scenario loaded per
/// variant.
#[derive(Clone, Debug)]
pub struct Suite {
    /// The file.
    pub file: SuiteFile,
    /// Where it came from (a path, or `<shipped suite NAME>`).
    pub source: String,
    /// Per task, per variant: the scenario and where it came from.
    pub tasks: Vec<LoadedTask>,
}

/// A task with its variants' scenarios.
#[derive(Clone, Debug)]
pub struct LoadedTask {
    /// The entry.
    pub entry: TaskEntry,
    /// The task kind (the same for every variant).
    pub kind: TaskKind,
    /// The scenario file, as the messages name it.
    pub scenario_file: PathBuf,
    /// Per variant: the scenario with its overrides, and its cell.
    pub variants: Vec<(Scenario, Cell)>,
}

impl Suite {
    /// The suite `name_or_path` names: a shipped suite by name, or a suite
    /// file. Loads every task's scenario for every variant (so a bad task
    /// fails here, before anything runs), keeping the tasks `only` names
    /// when it is not empty.
    pub fn load(name_or_path: &str, only: &[String]) -> Result<Self, BenchmarkError> {
        let shipped = SHIPPED_SUITES
            .iter()
            .find(|(name, _)| *name == name_or_path);
        let path = Path::new(name_or_path);
        let (text, source, folder) = match shipped {
            Some((name, text)) if !path.is_file() => {
                ((*text).to_owned(), format!("<shipped suite {name}>"), None)
            }
            _ => {
                let text = crate::input::read_text_at_most(path, crate::input::MAX_SCENARIO_BYTES)
                    .map_err(|source| {
                        let shipped: Vec<&str> = SHIPPED_SUITES.iter().map(|(n, _)| *n).collect();
                        SuiteError::Unreadable {
                            suite: name_or_path.to_owned(),
                            shipped: shipped.join(", "),
                            source,
                        }
                    })?;
                let folder = path.parent().map(Path::to_path_buf).unwrap_or_default();
                (text, path.display().to_string(), Some(folder))
            }
        };
        let mut file: SuiteFile = toml::from_str(&text).map_err(|e| SuiteError::Parse {
            suite: source.clone(),
            source: e,
        })?;
        if !only.is_empty() {
            let names: Vec<&str> = file.tasks.iter().map(|t| t.name.as_str()).collect();
            for wanted in only {
                if !names.contains(&wanted.as_str()) {
                    return Err(SuiteError::NoSuchTask {
                        wanted: wanted.clone(),
                        suite: source,
                        tasks: names.join(", "),
                    }
                    .into());
                }
            }
            file.tasks.retain(|t| only.contains(&t.name));
        }
        file.check(&source)?;
        let tasks = file
            .tasks
            .iter()
            .map(|entry| load_task(entry, folder.as_deref(), &source))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            file,
            source,
            tasks,
        })
    }
}

impl Suite {
    /// Runs `trials` per case instead of the file's.
    pub fn set_trials(&mut self, trials: usize) -> Result<(), BenchmarkError> {
        self.file.trials = trials;
        self.file.check(&self.source)
    }
}

impl SuiteFile {
    /// What is wrong with it, before any scenario is loaded.
    fn check(&self, source: &str) -> Result<(), BenchmarkError> {
        let suite = || source.to_owned();
        if self.tasks.is_empty() {
            return Err(SuiteError::NoTask { suite: suite() }.into());
        }
        if self.trials == 0 || self.trials > MAX_TRIALS {
            return Err(SuiteError::Trials {
                suite: suite(),
                trials: self.trials,
            }
            .into());
        }
        if !(0.0..=0.1).contains(&self.start_jitter_m) {
            return Err(SuiteError::StartJitterM {
                suite: suite(),
                value: self.start_jitter_m,
            }
            .into());
        }
        if !(0.0..=30.0).contains(&self.start_jitter_deg) {
            return Err(SuiteError::StartJitterDeg {
                suite: suite(),
                value: self.start_jitter_deg,
            }
            .into());
        }
        let mut names = BTreeSet::new();
        for task in &self.tasks {
            if !names.insert(&task.name) {
                return Err(SuiteError::TwoTasks {
                    suite: suite(),
                    task: task.name.clone(),
                }
                .into());
            }
            let mut variants = BTreeSet::new();
            for variant in &task.variants {
                if !variants.insert(&variant.name) {
                    return Err(SuiteError::TwoVariants {
                        suite: suite(),
                        task: task.name.clone(),
                        variant: variant.name.clone(),
                    }
                    .into());
                }
            }
        }
        let mut axes = BTreeSet::new();
        for axis in &self.axes {
            if !axes.insert(axis.name) {
                return Err(SuiteError::AxisTwice {
                    suite: suite(),
                    axis: axis.name,
                }
                .into());
            }
            if axis.levels.is_empty() {
                return Err(SuiteError::NoLevel {
                    suite: suite(),
                    axis: axis.name,
                }
                .into());
            }
            for &level in &axis.levels {
                axis.name
                    .check_level(level)
                    .map_err(|source| SuiteError::Level {
                        suite: suite(),
                        source,
                    })?;
            }
        }
        Ok(())
    }

    /// The variants of `task`: its own, or the one nominal variant.
    pub fn variants(task: &TaskEntry) -> Vec<Variant> {
        if task.variants.is_empty() {
            vec![Variant {
                name: "nominal".to_owned(),
                set: Vec::new(),
            }]
        } else {
            task.variants.clone()
        }
    }
}

/// Loads a task's scenario for each of its variants.
fn load_task(
    entry: &TaskEntry,
    folder: Option<&Path>,
    source: &str,
) -> Result<LoadedTask, BenchmarkError> {
    // A shipped suite's tasks are shipped scenarios (`benchmark/NAME`).
    let scenario_file = match folder {
        Some(folder) => folder.join(&entry.scenario),
        None => Path::new(SHIPPED_FOLDER).join(&entry.scenario),
    };
    let mut kind = None;
    let mut variants = Vec::new();
    for variant in SuiteFile::variants(entry) {
        let context = |e: ScenarioError| SuiteError::Variant {
            suite: source.to_owned(),
            task: entry.name.clone(),
            variant: variant.name.clone(),
            source: Box::new(e),
        };
        let scenario =
            Scenario::load_with_overrides(Some(&scenario_file), &variant.set).map_err(context)?;
        if *kind.get_or_insert(scenario.task.kind) != scenario.task.kind {
            return Err(SuiteError::MixedKinds {
                suite: source.to_owned(),
                task: entry.name.clone(),
                variant: variant.name.clone(),
            }
            .into());
        }
        let cell = scenario.cell(Some(&scenario_file)).map_err(context)?;
        variants.push((scenario, cell));
    }
    Ok(LoadedTask {
        entry: entry.clone(),
        kind: kind.expect("a task has at least one variant"),
        scenario_file,
        variants,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::benchmark::BenchmarkLaw;

    #[test]
    fn trials_are_bounded_and_the_laws_default_to_the_suites_kinds() {
        let mut suite = Suite::load(QUICK_SUITE, &[]).unwrap();
        for trials in [0, MAX_TRIALS + 1] {
            let error = suite.set_trials(trials).unwrap_err();
            assert!(
                matches!(&error, BenchmarkError::Suite(e) if matches!(**e, SuiteError::Trials { .. })),
                "{error}"
            );
            assert!(
                error.to_string().contains("must be from 1 to 10000"),
                "{error}"
            );
        }
        suite.set_trials(MAX_TRIALS).unwrap();
        let laws = BenchmarkLaw::for_suite(&suite, None).unwrap();
        assert!(!laws.is_empty());
        assert!(
            laws.iter()
                .all(|law| suite.tasks.iter().any(|task| task.kind == law.kind))
        );
        let named = BenchmarkLaw::for_suite(&suite, Some(&["ibvs".to_owned()])).unwrap();
        assert_eq!(named.len(), 1);
        assert!(BenchmarkLaw::for_suite(&suite, Some(&["nope".to_owned()])).is_err());
        assert!(
            SHIPPED_SUITES
                .iter()
                .any(|(name, _)| *name == DEFAULT_SUITE)
        );
    }
}
