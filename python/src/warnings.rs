//! The library's warnings (`log::warn!`: a scenario's deprecated spelling,
//! a URDF's implausible inertia) as Python warnings.
//!
//! A log record can come from any thread, some without the GIL, so the
//! logger only queues it; the binding that loaded a scenario or ran a
//! benchmark raises the queued ones, with the GIL, before it returns:
//! `FutureWarning` for a deprecated spelling (a warning for the author of
//! a file, shown by default), `UserWarning` for the rest.

use std::sync::Mutex;

use pyo3::exceptions::{PyFutureWarning, PyUserWarning};
use pyo3::prelude::*;

/// The queued warnings: (deprecated?, message).
static QUEUED: Mutex<Vec<(bool, String)>> = Mutex::new(Vec::new());

struct Queue;

impl log::Log for Queue {
    fn enabled(&self, metadata: &log::Metadata<'_>) -> bool {
        metadata.level() <= log::Level::Warn && metadata.target().starts_with("servocell")
    }

    fn log(&self, record: &log::Record<'_>) {
        if self.enabled(record.metadata()) {
            let deprecated = record.target() == "servocell::deprecated";
            QUEUED
                .lock()
                .unwrap_or_else(|poisoned| poisoned.into_inner())
                .push((deprecated, record.args().to_string()));
        }
    }

    fn flush(&self) {}
}

/// Installs the queue as the process's logger (once; a host that has its
/// own logger keeps it).
pub fn install() {
    if log::set_logger(&Queue).is_ok() {
        log::set_max_level(log::LevelFilter::Warn);
    }
}

/// Raises every queued warning (an error when a filter turns warnings
/// into errors).
pub fn raise_queued(py: Python<'_>) -> PyResult<()> {
    let queued = std::mem::take(
        &mut *QUEUED
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner()),
    );
    for (deprecated, message) in queued {
        let category = if deprecated {
            py.get_type::<PyFutureWarning>()
        } else {
            py.get_type::<PyUserWarning>()
        };
        let message =
            std::ffi::CString::new(message.replace('\0', " ")).expect("no NUL left in the message");
        PyErr::warn(py, &category, &message, 1)?;
    }
    Ok(())
}
