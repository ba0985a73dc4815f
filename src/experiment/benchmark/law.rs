//! The laws a benchmark compares: the built-in ones by name, and a user's
//! own (Rust or Python) from a factory. Every law is built afresh for
//! every run from the run's scenario, and runs behind a guard
//! ([`crate::servo::guard`]): a law that panics, returns NaN or overruns
//! the camera period fails its own run, typed, and the benchmark goes on.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::{BenchmarkError, LawError, Suite};
use crate::runtime::TaskLaw;
use crate::runtime::task::eye_in_hand_settings;
use crate::scenario::{Scenario, TaskKind};
use crate::servo::classic::IbvsDepth;
use crate::servo::kim::{KimLaw, KimServo};
use crate::servo::{
    EyeInHandLaw, EyeInHandServoLaw, EyeInHandSettings, StereoServoLaw, eye_in_hand_law,
};

/// The built-in IBVS at the current features.
pub const IBVS_CURRENT: &str = "ibvs-current";

/// Where a law comes from (a column of the reports).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LawSource {
    /// One of servocell's.
    BuiltIn,
    /// A user's, in Rust.
    Rust,
    /// A user's, in Python.
    Python,
}

serde_names!(LawSource);

/// What makes a law for one run from its scenario.
type MakeLaw = Arc<dyn Fn(&Scenario) -> TaskLaw + Send + Sync>;

/// A law of the benchmark: its name, the task kind it is for, where it
/// comes from, and how it is made.
#[derive(Clone)]
pub struct BenchmarkLaw {
    /// Its name in the reports (unique in a benchmark).
    pub name: String,
    /// The task kind it runs on.
    pub kind: TaskKind,
    /// Where it comes from.
    pub source: LawSource,
    make: MakeLaw,
}

impl std::fmt::Debug for BenchmarkLaw {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BenchmarkLaw")
            .field("name", &self.name)
            .field("kind", &self.kind)
            .field("source", &self.source)
            .finish_non_exhaustive()
    }
}

impl BenchmarkLaw {
    /// A user's stereo law: `make` builds it for a run from the run's
    /// scenario.
    pub fn stereo(
        name: impl Into<String>,
        source: LawSource,
        make: impl Fn(&Scenario) -> Box<StereoServoLaw> + Send + Sync + 'static,
    ) -> Self {
        Self {
            name: name.into(),
            kind: TaskKind::Stereo,
            source,
            make: Arc::new(move |scenario| TaskLaw::Stereo(make(scenario))),
        }
    }

    /// A user's eye-in-hand law: `make` builds it for a run from the run's
    /// scenario (its `[eye_in_hand]` table has the gains and the reference
    /// point).
    pub fn eye_in_hand(
        name: impl Into<String>,
        source: LawSource,
        make: impl Fn(&Scenario) -> Box<EyeInHandServoLaw> + Send + Sync + 'static,
    ) -> Self {
        Self {
            name: name.into(),
            kind: TaskKind::EyeInHand,
            source,
            make: Arc::new(move |scenario| TaskLaw::EyeInHand(make(scenario))),
        }
    }

    /// Every built-in law: the five eye-in-hand laws, IBVS with its
    /// interaction matrix at the current features and estimated depths
    /// (`ibvs-current`, the classic of Chaumette's 1998 examples; `ibvs`
    /// evaluates it at the desired features), then Kim's four.
    pub fn built_in() -> Vec<Self> {
        let wrist = EyeInHandLaw::ALL.into_iter().map(|law| {
            Self::eye_in_hand(law.to_string(), LawSource::BuiltIn, move |scenario| {
                eye_in_hand_law(law, &eye_in_hand_settings(scenario))
            })
        });
        let ibvs_current = Self::eye_in_hand(IBVS_CURRENT, LawSource::BuiltIn, |scenario| {
            let settings = EyeInHandSettings {
                ibvs_depth: IbvsDepth::Current,
                ..eye_in_hand_settings(scenario)
            };
            eye_in_hand_law(EyeInHandLaw::Ibvs, &settings)
        });
        let wrist = wrist.chain(std::iter::once(ibvs_current));
        let stereo = KimLaw::ALL.into_iter().map(|law| {
            Self::stereo(law.to_string(), LawSource::BuiltIn, move |scenario| {
                Box::new(KimServo::new(law, scenario.stereo.gain_scale))
            })
        });
        wrist.chain(stereo).collect()
    }

    /// The built-in laws of a benchmark of `suite`: those `names` names, in
    /// that order, or when `names` is `None` every built-in law whose task
    /// kind the suite has (what `servocell benchmark` and Python's
    /// `benchmark()` run without `--laws` / `laws=`).
    pub fn for_suite(suite: &Suite, names: Option<&[String]>) -> Result<Vec<Self>, BenchmarkError> {
        match names {
            Some(names) => Self::built_in_named(names),
            None => Ok(Self::built_in()
                .into_iter()
                .filter(|law| suite.tasks.iter().any(|task| task.kind == law.kind))
                .collect()),
        }
    }

    /// The built-in laws `names` names, in that order (a law's deprecated
    /// name, such as `malis-transpose`, is read as its new one and noted).
    pub fn built_in_named(names: &[String]) -> Result<Vec<Self>, BenchmarkError> {
        let all = Self::built_in();
        names
            .iter()
            .map(|name| {
                let current = crate::scenario::renamed_law(name).inspect(|new| {
                    log::warn!(
                        target: "servocell::deprecated",
                        "the law name {name} is deprecated (read as {new}): write {new}"
                    );
                });
                let current = current.unwrap_or(name);
                all.iter()
                    .find(|law| law.name == current)
                    .cloned()
                    .ok_or_else(|| {
                        let known: Vec<&str> = all.iter().map(|l| l.name.as_str()).collect();
                        BenchmarkError::Law(LawError::Unknown {
                            name: name.clone(),
                            known: known.join(", "),
                        })
                    })
            })
            .collect()
    }

    /// The built-in law's EyeInHandLaw, when it is one (for the stability
    /// conditions).
    pub(crate) fn eye_in_hand_law(&self) -> Option<EyeInHandLaw> {
        (self.source == LawSource::BuiltIn)
            .then(|| self.name.parse().ok())
            .flatten()
    }

    /// The built-in law's KimLaw, when it is one.
    pub(crate) fn kim_law(&self) -> Option<KimLaw> {
        (self.source == LawSource::BuiltIn)
            .then(|| self.name.parse().ok())
            .flatten()
    }

    /// The law for a run of `scenario`.
    pub(crate) fn make(&self, scenario: &Scenario) -> TaskLaw {
        (self.make)(scenario)
    }
}

/// What a report says of a law.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LawInfo {
    /// Its name.
    pub name: String,
    /// The task kind it runs on.
    pub kind: TaskKind,
    /// Where it comes from.
    pub source: LawSource,
}

impl From<&BenchmarkLaw> for LawInfo {
    fn from(law: &BenchmarkLaw) -> Self {
        Self {
            name: law.name.clone(),
            kind: law.kind,
            source: law.source,
        }
    }
}

/// Checks a benchmark's laws: at least one, the names distinct.
pub(crate) fn check_laws(laws: &[BenchmarkLaw]) -> Result<(), LawError> {
    if laws.is_empty() {
        return Err(LawError::NoLaw);
    }
    for (index, law) in laws.iter().enumerate() {
        if law.name.trim().is_empty() {
            return Err(LawError::EmptyName);
        }
        if laws[..index].iter().any(|other| other.name == law.name) {
            return Err(LawError::Duplicate {
                name: law.name.clone(),
            });
        }
    }
    Ok(())
}
