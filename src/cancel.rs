//! Stopping long work cleanly: Ctrl-C sets a flag that sweeps and runs poll
//! between units of work, so what was finished is still written, complete,
//! and the output says the work was interrupted.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// A shared "stop now" flag.
#[derive(Clone, Debug, Default)]
pub struct CancelFlag(Arc<AtomicBool>);

impl CancelFlag {
    /// A flag nobody sets (until [`CancelFlag::cancel`]).
    pub fn new() -> Self {
        Self::default()
    }

    /// A flag that Ctrl-C (SIGINT) sets. A second Ctrl-C, while the work is
    /// finishing up, ends the process at once.
    pub fn on_ctrl_c() -> Result<Self, String> {
        let flag = Self::new();
        let handler_flag = flag.clone();
        ctrlc::set_handler(move || {
            if handler_flag.0.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
            eprintln!("\ninterrupted: finishing the work under way and writing what is done (Ctrl-C again to quit now)");
        })
        .map_err(|e| format!("cannot install the Ctrl-C handler: {e}"))?;
        Ok(flag)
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
