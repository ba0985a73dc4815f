//! Experiments: sweeps and Monte-Carlo runs over servo laws and calibration
//! errors, as lists of cases with stable ids ([`shard`]: sharding, the
//! journal, resume, merging), their result tables and plots ([`report`]),
//! and the checks of their parameters ([`params`]).

pub mod benchmark;
pub mod eye_in_hand;
pub mod grid;
pub mod lyapunov;
pub mod params;
pub mod physics_sweep;
pub mod report;
pub mod shard;
pub mod stereo;
mod tables;

/// The rows of a sweep's cases that ran, and how many did not (because the
/// sweep was interrupted).
#[derive(Clone, Debug)]
pub struct Completed<R> {
    /// The rows of the cases that ran, in case order.
    pub rows: Vec<R>,
    /// Cases skipped after an interruption.
    pub skipped: usize,
}

impl<R> Completed<R> {
    pub(crate) fn from_options(rows: Vec<Option<R>>) -> Self {
        let total = rows.len();
        let rows: Vec<R> = rows.into_iter().flatten().collect();
        Self {
            skipped: total - rows.len(),
            rows,
        }
    }

    /// Whether some cases did not run.
    pub fn interrupted(&self) -> bool {
        self.skipped > 0
    }
}
