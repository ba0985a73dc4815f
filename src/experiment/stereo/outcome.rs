//! What a trajectory, and a case of many trajectories, came to.

use serde::{Deserialize, Serialize};

/// How one trajectory ended.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "outcome", rename_all = "snake_case", deny_unknown_fields)]
pub enum StereoOutcome {
    /// Within tolerance at `t_max` (or certified so, at `time_s`).
    Converged {
        /// When the trajectory was known to converge, s.
        time_s: f64,
    },
    /// The point went behind a true camera (depth ≤ 0) at `time_s`.
    LeftView {
        /// When, s.
        time_s: f64,
    },
    /// The law gave no finite command (parallel believed rays).
    Halted {
        /// When, s.
        time_s: f64,
    },
    /// Farther from the target than the divergence radius at `time_s`.
    Diverged {
        /// When, s.
        time_s: f64,
    },
    /// Still visible at `t_max` but farther than the tolerance (or
    /// certified to settle at a spurious equilibrium that far away).
    NotConverged {
        /// Distance to the target at the end, m.
        final_error_m: f64,
    },
}

impl StereoOutcome {
    /// Whether this counts as convergence in Section V's sense.
    pub fn converged(&self) -> bool {
        matches!(self, StereoOutcome::Converged { .. })
    }
}

/// The counts of one case (one law, one believed rig) over the start points.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Counts {
    /// Trajectories that converged.
    pub converged: usize,
    /// Trajectories that left the view of a true camera.
    pub left_view: usize,
    /// Trajectories on which the law halted (no finite command).
    pub halted: usize,
    /// Trajectories that ran away beyond the divergence radius.
    pub diverged: usize,
    /// Trajectories run.
    pub total: usize,
}

impl std::ops::AddAssign for Counts {
    fn add_assign(&mut self, other: Counts) {
        self.converged += other.converged;
        self.left_view += other.left_view;
        self.halted += other.halted;
        self.diverged += other.diverged;
        self.total += other.total;
    }
}

impl Counts {
    pub(super) fn add(&mut self, outcome: &StereoOutcome) {
        self.total += 1;
        match outcome {
            StereoOutcome::Converged { .. } => self.converged += 1,
            StereoOutcome::LeftView { .. } => self.left_view += 1,
            StereoOutcome::Halted { .. } => self.halted += 1,
            StereoOutcome::Diverged { .. } => self.diverged += 1,
            StereoOutcome::NotConverged { .. } => {}
        }
    }

    /// Converged share, percent.
    pub fn percent(&self) -> f64 {
        100.0 * self.converged as f64 / self.total.max(1) as f64
    }
}

/// The outcome of one law with one believed rig over all start points, and
/// how stable the loop is at the target: one case's line of a sweep's
/// journal.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotationRecord {
    /// The counts.
    pub counts: Counts,
    /// The stability of the true closed loop at the target.
    pub stability: LocalStability,
}

/// The stability of the true closed loop linearised at the target.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LocalStability {
    /// The continuous loop ṙ = u is exponentially stable there.
    pub continuous: bool,
    /// One RK4 step of it, at the plant's dt, is a contraction there: the
    /// loop as integrated is stable.
    pub integrated: bool,
}
