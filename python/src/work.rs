//! Long Rust work from Python: the GIL released, Ctrl-C honoured, panics
//! caught.

use std::sync::{Arc, Mutex, OnceLock};
use std::time::Duration;

use pyo3::prelude::*;

use servocell::cancel::CancelFlag;
use servocell::render::Renderer;

use crate::errors::{catch, other};

/// How often the calling thread looks for Ctrl-C while the work runs.
const SIGNAL_POLL: Duration = Duration::from_millis(20);

/// Why long work must stop early: the first Python exception raised while
/// it ran (Ctrl-C's `KeyboardInterrupt`, or a Python law's own exception),
/// and the crate's cancel flag that makes the work stop cleanly.
#[derive(Clone, Default)]
pub struct Pending {
    error: Arc<Mutex<Option<PyErr>>>,
    /// What stopped the work, in words, for its summary.
    detail: Arc<Mutex<Option<String>>>,
    /// The flag the work polls.
    pub cancel: CancelFlag,
}

impl Pending {
    /// Records `error` (the first one wins) and asks the work to stop.
    pub fn fail(&self, error: PyErr) {
        if let Ok(mut slot) = self.error.lock() {
            slot.get_or_insert(error);
        }
        self.cancel.cancel();
    }

    /// [`Pending::fail`], saying in `detail` what happened.
    pub fn fail_with(&self, error: PyErr, detail: String) {
        if let Ok(mut slot) = self.detail.lock() {
            slot.get_or_insert(detail);
        }
        self.fail(error);
    }

    /// What stopped the work, if [`Pending::fail_with`] said.
    pub fn detail(&self) -> Option<String> {
        self.detail.lock().ok().and_then(|slot| slot.clone())
    }

    /// The recorded error, if any.
    pub fn take(&self) -> Option<PyErr> {
        self.error.lock().ok().and_then(|mut slot| slot.take())
    }
}

/// Runs `work` on a worker thread with the GIL released; meanwhile the
/// calling thread polls `Python::check_signals`, and on Ctrl-C raises the
/// cancel flag and waits for the work to stop cleanly, then raises
/// `KeyboardInterrupt`. A panic in the work is a `ServocellError`.
pub fn interruptible<T: Send>(
    py: Python<'_>,
    pending: &Pending,
    work: impl FnOnce() -> PyResult<T> + Send,
) -> PyResult<T> {
    let result = py.detach(|| {
        std::thread::scope(|scope| {
            let handle = std::thread::Builder::new()
                .name("servocell-work".into())
                .spawn_scoped(scope, move || catch(work))
                .map_err(|e| other(format!("cannot start a worker thread: {e}")))?;
            while !handle.is_finished() {
                std::thread::sleep(SIGNAL_POLL);
                if let Err(error) = Python::attach(|py| py.check_signals()) {
                    pending.fail(error);
                }
            }
            handle
                .join()
                .unwrap_or_else(|payload| Err(crate::errors::panic_message(payload)))
        })
    });
    match pending.take() {
        Some(error) => Err(error),
        None => result,
    }
}

/// The one renderer of the process (a wgpu device on llvmpipe or
/// lavapipe), shared by every cell and run.
///
/// A process forked after its parent made the renderer cannot render:
/// it inherits Mesa's display without the rasteriser's threads, and its
/// first read-back, even on a device of its own (Mesa hands the child the
/// parent's display again), waits forever for them. So the renderer
/// remembers the process that made it, and a forked child gets
/// [`forked`]'s error, which names the fix, instead of a hang.
pub fn renderer() -> PyResult<Arc<Renderer>> {
    static RENDERER: OnceLock<Mutex<Option<Owned>>> = OnceLock::new();
    let slot = RENDERER.get_or_init(|| Mutex::new(None));
    let mut guard = slot.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    let pid = std::process::id();
    if let Some(owned) = guard.as_ref() {
        if owned.pid != pid {
            return Err(forked(owned.pid));
        }
        return Ok(owned.renderer.clone());
    }
    let renderer = Arc::new(Renderer::new().map_err(other)?);
    *guard = Some(Owned {
        pid,
        renderer: renderer.clone(),
    });
    Ok(renderer)
}

/// The error of a process forked from `parent` after it made the renderer.
pub fn forked(parent: u32) -> PyErr {
    other(format!(
        "this process is a fork of process {parent}, which had already made servocell's \
         renderer, and Mesa's rasteriser cannot run in a fork (it would wait forever): start \
         the workers with the 'spawn' or 'forkserver' method (gymnasium's \
         AsyncVectorEnv(..., context=\"spawn\"), multiprocessing.get_context(\"spawn\")), or \
         fork before the first Cell is built"
    ))
}

/// A renderer and the process that made it.
struct Owned {
    pid: u32,
    renderer: Arc<Renderer>,
}
