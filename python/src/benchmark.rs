//! `benchmark(...)`: the benchmark from Python, a Python law a row beside
//! the built-in ones.

use std::path::PathBuf;

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use servocell::experiment::benchmark::suite::QUICK_SUITE;
use servocell::experiment::benchmark::{BenchmarkLaw, BenchmarkMode, LawSource, Suite, run_to_dir};
use servocell::scenario::TaskKind;

use crate::errors::benchmark_error;
use crate::pylaw::{OnRaise, claim_out, python_law, python_law_name};
use crate::work::{Pending, interruptible};

/// Runs a benchmark suite and writes its report into `out` (results.csv,
/// results.json, summary.md, index.html, the plots, the journal), as
/// `servocell benchmark --suite SUITE --out OUT` does.
///
/// `suite` is a shipped suite (`"quick"`, `"default"`) or a suite file;
/// `tasks` keeps only the tasks it names; `laws` names the built-in laws
/// (every one whose task kind the suite has when None); `mode` is
/// `"loop"` (the full loop) or `"kinematic"`.
///
/// `law` adds a Python law, a callable `law(features, belief, t)` as
/// `run(..., law=...)` takes it, for the tasks of `law_task` (`"eye-in-hand"`:
/// the eye-in-hand tasks, or `"stereo"`), named `law_name` (by default
/// `python:` and its `__name__`). It is a row of the same tables as the
/// built-in laws. An exception it raises, a NaN twist or a call slower
/// than the camera period fails the run it happened in (`law_error` in its
/// row), and the benchmark goes on. Ctrl-C stops it between runs and
/// raises KeyboardInterrupt. Returns `{"runs", "successes", "files",
/// "out"}`.
#[pyfunction]
#[pyo3(signature = (suite=QUICK_SUITE, *, out, law=None, law_name=None, law_task="eye-in-hand", laws=None, tasks=None, mode="loop", overwrite=false))]
#[allow(clippy::too_many_arguments)] // Python keyword arguments, each named at the call
pub fn benchmark(
    py: Python<'_>,
    suite: &str,
    out: PathBuf,
    law: Option<Py<PyAny>>,
    law_name: Option<String>,
    law_task: &str,
    laws: Option<Vec<String>>,
    tasks: Option<Vec<String>>,
    mode: &str,
    overwrite: bool,
) -> PyResult<Py<PyAny>> {
    let mode: BenchmarkMode = mode
        .parse()
        .map_err(|e| PyValueError::new_err(format!("mode = {mode:?}: {e}")))?;
    let kind = match law_task {
        "eye-in-hand" | "eye_in_hand" => TaskKind::EyeInHand,
        "wrist" => {
            log::warn!(
                target: "servocell::deprecated",
                "law_task=\"wrist\" is deprecated (read as \"eye-in-hand\"): write law_task=\"eye-in-hand\""
            );
            TaskKind::EyeInHand
        }
        "stereo" => TaskKind::Stereo,
        other => {
            return Err(PyValueError::new_err(format!(
                "law_task = {other:?}: expected \"eye-in-hand\" or \"stereo\""
            )));
        }
    };
    let tasks = tasks.unwrap_or_default();
    let loaded = Suite::load(suite, &tasks).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let mut all = BenchmarkLaw::for_suite(&loaded, laws.as_deref())
        .map_err(|e| PyValueError::new_err(format!("laws: {e}")))?;
    crate::warnings::raise_queued(py)?;
    let pending = Pending::default();
    if let Some(callable) = law {
        if !callable.bind(py).is_callable() {
            return Err(PyTypeError::new_err(
                "law must be a callable law(features, belief, t) or None",
            ));
        }
        let name = law_name.unwrap_or_else(|| python_law_name(callable.bind(py)));
        let for_runs = pending.clone();
        let made_name = name.clone();
        let make = move |_: &servocell::scenario::Scenario| {
            let callable = Python::attach(|py| callable.clone_ref(py));
            python_law(
                callable,
                made_name.clone(),
                kind,
                for_runs.clone(),
                OnRaise::FailRun,
            )
        };
        all.push(match kind {
            TaskKind::EyeInHand => {
                BenchmarkLaw::eye_in_hand(name, LawSource::Python, move |s| match make(s) {
                    servocell::runtime::TaskLaw::EyeInHand(law) => law,
                    servocell::runtime::TaskLaw::Stereo(_) => {
                        unreachable!("made for the eye-in-hand task")
                    }
                })
            }
            TaskKind::Stereo => {
                BenchmarkLaw::stereo(name, LawSource::Python, move |s| match make(s) {
                    servocell::runtime::TaskLaw::Stereo(law) => law,
                    servocell::runtime::TaskLaw::EyeInHand(_) => {
                        unreachable!("made for the stereo task")
                    }
                })
            }
        });
    }
    let suite = suite.to_owned();
    let cancel = pending.cancel.clone();
    let report = interruptible(py, &pending, move || {
        let _claim = claim_out(&out, overwrite)?;
        let report =
            run_to_dir(&suite, &tasks, all, mode, &out, &cancel).map_err(benchmark_error)?;
        Ok((report, out))
    })?;
    let (report, out) = report;
    crate::warnings::raise_queued(py)?;
    let dict = PyDict::new(py);
    dict.set_item("runs", report.runs)?;
    dict.set_item("successes", report.successes)?;
    dict.set_item("files", report.files)?;
    dict.set_item("out", out)?;
    Ok(dict.into_any().unbind())
}
