//! Stopping long work cleanly: SIGINT (Ctrl-C), SIGTERM and SIGHUP set a
//! flag that sweeps and runs poll between units of work, so what was
//! finished is still written, complete, and the output says the work was
//! interrupted.
//!
//! The process installs one handler, first thing ([`install`]). What a
//! signal does depends on where the process is:
//!
//! - during work that polls the flag ([`CancelFlag::on_ctrl_c`] was
//!   called), the first signal raises the flag; a second one quits at once
//!   (exit code 130), after removing every temporary file and lock still
//!   registered ([`CleanupGuard`]);
//! - once the work is over and its outputs are being written
//!   (`begin_writing_outputs`), further signals only say so: the outputs
//!   are finished and the process then exits with 130;
//! - before any work polls the flag (or in a command that never does), a
//!   signal quits at once, cleaning up the same way.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

/// A shared "stop now" flag.
#[derive(Clone, Debug, Default)]
pub struct CancelFlag(Arc<AtomicBool>);

/// The process-wide signal state.
struct Signals {
    /// Raised by the first signal.
    flag: CancelFlag,
    /// Signals received.
    count: AtomicU32,
    /// Whether some work polls [`Signals::flag`].
    graceful: AtomicBool,
    /// Whether the outputs are being written (a one-way latch).
    writing: AtomicBool,
}

fn signals() -> &'static Signals {
    static SIGNALS: OnceLock<Signals> = OnceLock::new();
    SIGNALS.get_or_init(|| Signals {
        flag: CancelFlag::new(),
        count: AtomicU32::new(0),
        graceful: AtomicBool::new(false),
        writing: AtomicBool::new(false),
    })
}

/// What to remove if the process has to quit at once.
#[derive(Debug)]
enum Cleanup {
    /// A temporary or lock file.
    File(PathBuf),
    /// A folder this process created, removed only when empty.
    EmptyDir(PathBuf),
}

fn cleanups() -> &'static Mutex<Vec<(u64, Cleanup)>> {
    static CLEANUPS: Mutex<Vec<(u64, Cleanup)>> = Mutex::new(Vec::new());
    &CLEANUPS
}

/// The signal handler could not be installed.
#[derive(Clone, Debug, thiserror::Error)]
#[error("cannot install the signal handler: {0}")]
pub struct SignalError(#[source] Arc<ctrlc::Error>);

/// Installs the handler of SIGINT, SIGTERM and SIGHUP (once per process;
/// later calls do nothing). Call it first thing in `main`, before any
/// work, so an early signal cannot kill the process half-way.
pub fn install() -> Result<(), SignalError> {
    static INSTALLED: OnceLock<Result<(), SignalError>> = OnceLock::new();
    INSTALLED
        .get_or_init(|| {
            let state = signals();
            ctrlc::set_handler(move || on_signal(state)).map_err(|e| SignalError(Arc::new(e)))
        })
        .clone()
}

/// What a signal does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Action {
    /// Raise the flag and let the work finish what is under way.
    Finish,
    /// The outputs are being written: let them complete.
    LetWrite,
    /// Clean up and exit with 130.
    Quit,
}

/// What the `count`-th signal does, given whether the outputs are being
/// written and whether some work polls the flag.
fn action(count: u32, writing: bool, graceful: bool) -> Action {
    if writing {
        Action::LetWrite
    } else if count == 1 && graceful {
        Action::Finish
    } else {
        Action::Quit
    }
}

fn on_signal(state: &Signals) {
    let count = state.count.fetch_add(1, Ordering::SeqCst) + 1;
    state.flag.cancel();
    match action(
        count,
        state.writing.load(Ordering::SeqCst),
        state.graceful.load(Ordering::SeqCst),
    ) {
        Action::LetWrite => {
            eprintln!("\ninterrupted: writing the outputs, exiting when they are complete");
        }
        Action::Finish => eprintln!(
            "\ninterrupted: finishing the work under way and writing what is done (interrupt again to quit now)"
        ),
        Action::Quit => quit_now(),
    }
}

/// Removes every registered temporary file, lock and empty folder, then
/// exits with 130. Holds the registry's lock until the exit, so no writer
/// can register a new temporary file meanwhile.
fn quit_now() -> ! {
    let registry = cleanups().lock().unwrap_or_else(|e| e.into_inner());
    for (_, cleanup) in registry.iter() {
        if let Cleanup::File(path) = cleanup {
            let _ = std::fs::remove_file(path);
        }
    }
    for (_, cleanup) in registry.iter().rev() {
        if let Cleanup::EmptyDir(path) = cleanup {
            let _ = std::fs::remove_dir(path);
        }
    }
    eprintln!("\ninterrupted: quitting now");
    let _ = std::io::Write::flush(&mut std::io::stdout());
    // _exit, not exit: the cleanup is done, and exit's teardown (atexit
    // handlers, the GL driver's static destructors) races with the
    // renderer's and the writers' threads still running; under load it
    // could end the process by a signal instead of with 130.
    #[cfg(unix)]
    // SAFETY: _exit ends the process at once; nothing after it runs.
    unsafe {
        libc::_exit(130)
    }
    #[cfg(not(unix))]
    std::process::exit(130);
}

/// Says that the work is over and its outputs are being written: from now
/// on a signal no longer quits at once, so the outputs are completed.
pub(crate) fn begin_writing_outputs() {
    signals().writing.store(true, Ordering::SeqCst);
}

/// Whether a signal has been received.
pub fn interrupted() -> bool {
    signals().count.load(Ordering::SeqCst) > 0
}

/// A registered clean-up: removed from the registry when dropped (the
/// owner has removed or kept the path itself by then).
#[derive(Debug)]
pub struct CleanupGuard(u64);

impl CleanupGuard {
    fn register(cleanup: Cleanup) -> Self {
        static NEXT: AtomicU64 = AtomicU64::new(0);
        let id = NEXT.fetch_add(1, Ordering::Relaxed);
        cleanups()
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push((id, cleanup));
        Self(id)
    }

    /// Registers a file (a temporary file or a lock) to remove if the
    /// process quits at once while the guard lives.
    pub fn file(path: &Path) -> Self {
        Self::register(Cleanup::File(path.to_path_buf()))
    }

    /// Registers a folder this process created, to remove if it is empty
    /// when the process quits at once while the guard lives.
    pub fn empty_dir(path: &Path) -> Self {
        Self::register(Cleanup::EmptyDir(path.to_path_buf()))
    }
}

impl Drop for CleanupGuard {
    fn drop(&mut self) {
        cleanups()
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .retain(|(id, _)| *id != self.0);
    }
}

impl CancelFlag {
    /// A flag nobody sets (until [`CancelFlag::cancel`]).
    pub fn new() -> Self {
        Self::default()
    }

    /// The flag the process's signals raise (installing the handler if
    /// [`install`] was not called), for work that polls it: the first
    /// SIGINT, SIGTERM or SIGHUP raises it, a second one quits at once
    /// unless the outputs are being written. A signal received before this
    /// call has already raised it.
    pub fn on_ctrl_c() -> Result<Self, SignalError> {
        install()?;
        let state = signals();
        state.graceful.store(true, Ordering::SeqCst);
        Ok(state.flag.clone())
    }

    /// Asks the work to stop.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    /// Whether the work should stop.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_signal_quits_unless_the_outputs_are_being_written() {
        assert_eq!(action(1, false, true), Action::Finish);
        assert_eq!(action(2, false, true), Action::Quit);
        // Once the outputs are being written, no signal cuts them short.
        assert_eq!(action(1, true, true), Action::LetWrite);
        assert_eq!(action(2, true, true), Action::LetWrite);
        assert_eq!(action(5, true, false), Action::LetWrite);
        // No work polls the flag yet: quit at once (after the clean-up).
        assert_eq!(action(1, false, false), Action::Quit);
    }

    #[test]
    fn cleanup_guards_unregister_when_dropped() {
        let path = Path::new("/nonexistent/servocell-cleanup-test");
        let count = || {
            cleanups()
                .lock()
                .unwrap()
                .iter()
                .filter(|(_, c)| matches!(c, Cleanup::File(p) if p == path))
                .count()
        };
        let guard = CleanupGuard::file(path);
        assert_eq!(count(), 1);
        drop(guard);
        assert_eq!(count(), 0);
    }
}
