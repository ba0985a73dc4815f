//! Rust errors as Python exceptions, with the crate's own messages.

use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyValueError};
use pyo3::prelude::*;

use servocell::experiment::benchmark::BenchmarkError;
use servocell::runtime::RuntimeError;
use servocell::scenario::ScenarioError as RustScenarioError;

pyo3::create_exception!(
    _servocell,
    ServocellError,
    pyo3::exceptions::PyRuntimeError,
    "An error of the simulator (rendering, physics, a robot model, an output), with servocell's message."
);
pyo3::create_exception!(
    _servocell,
    ScenarioError,
    PyValueError,
    "A scenario that cannot be used: an unknown key, a value out of range, malformed TOML, a URDF that does not load. The message names the file, the key and the value."
);

/// A scenario error: a missing file is `FileNotFoundError`, the rest
/// `ScenarioError` (a `ValueError`).
pub fn scenario_error(error: RustScenarioError) -> PyErr {
    match error {
        RustScenarioError::Read { .. } => PyFileNotFoundError::new_err(error.to_string()),
        error => ScenarioError::new_err(error.to_string()),
    }
}

/// A loop error: a setup problem names a scenario key (`ScenarioError`), an
/// unwritable output is an `OSError`, the rest `ServocellError`.
pub fn runtime_error(error: RuntimeError) -> PyErr {
    match error {
        RuntimeError::Setup { .. } | RuntimeError::Camera(_) | RuntimeError::NotStereo(_) => {
            ScenarioError::new_err(error.to_string())
        }
        RuntimeError::Output(_) => PyOSError::new_err(error.to_string()),
        error => ServocellError::new_err(error.to_string()),
    }
}

/// A benchmark error: a wrong suite or wrong laws are a `ValueError`, the
/// rest (the renderer, the journal, the report) `ServocellError`.
pub fn benchmark_error(error: BenchmarkError) -> PyErr {
    match error {
        BenchmarkError::Suite(_) | BenchmarkError::Law(_) => {
            PyValueError::new_err(error.to_string())
        }
        error => ServocellError::new_err(error.to_string()),
    }
}

/// Any other error of the crate.
pub fn other(error: impl std::fmt::Display) -> PyErr {
    ServocellError::new_err(error.to_string())
}

/// The message of a caught panic.
pub fn panic_message(payload: Box<dyn std::any::Any + Send>) -> PyErr {
    let message = payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".to_owned());
    ServocellError::new_err(format!(
        "internal error in servocell (a Rust panic, caught): {message}"
    ))
}

/// Runs `work` catching any panic as a `ServocellError`.
pub fn catch<T>(work: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(work))
        .unwrap_or_else(|p| Err(panic_message(p)))
}
