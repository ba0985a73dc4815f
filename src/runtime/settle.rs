//! The settle rule, one for the whole crate: when a run has converged and
//! when that stops it.

/// Convergence by the settle rule: a run has converged once its TRUE error
/// has been within the task's tolerance at every camera frame for at least
/// `task.settle_s` (no slack: a frame time summed in floating point a
/// hair short of it waits for the next frame, so a run stopped converged
/// has always settled for the whole time). A loop circling the target in
/// and out of tolerance has not converged. With `settle_s = 0` one frame within
/// tolerance is converged, but the run is never stopped for it: it runs to
/// `task.duration_s`.
///
/// The lockstep and realtime loops, the run's summary, the benchmark's
/// ideal plant and the Python cell all judge by this one type.
#[derive(Clone, Debug)]
pub struct Settling {
    settle_s: f64,
    within_since_s: Option<f64>,
}

impl Settling {
    /// The rule for `settle_s` (the scenario's `task.settle_s`), before the
    /// first frame.
    pub fn new(settle_s: f64) -> Self {
        Self {
            settle_s,
            within_since_s: None,
        }
    }

    /// Observes the frame at `t_s`, whose TRUE error is within tolerance or
    /// not: whether the run has converged at it.
    pub fn observe(&mut self, t_s: f64, within_tolerance: bool) -> bool {
        if !within_tolerance {
            self.within_since_s = None;
            return false;
        }
        let since = *self.within_since_s.get_or_insert(t_s);
        t_s - since >= self.settle_s
    }

    /// [`Settling::observe`], and whether that stops the run (converged,
    /// with a settle time above zero).
    pub fn observe_stop(&mut self, t_s: f64, within_tolerance: bool) -> bool {
        self.observe(t_s, within_tolerance) && self.settle_s > 0.0
    }

    /// The start of the current stretch within tolerance, if the last frame
    /// observed was within it.
    pub fn within_since_s(&self) -> Option<f64> {
        self.within_since_s
    }

    /// Replays a finished run's frames (time, within tolerance): the start
    /// of its final stretch within tolerance when the run ended converged.
    pub fn converged_since(
        settle_s: f64,
        frames: impl IntoIterator<Item = (f64, bool)>,
    ) -> Option<f64> {
        let mut rule = Self::new(settle_s);
        let mut converged = false;
        for (t_s, within) in frames {
            converged = rule.observe(t_s, within);
        }
        rule.within_since_s.filter(|_| converged)
    }
}

#[cfg(test)]
mod tests {
    use super::Settling;

    #[test]
    fn converged_after_settle_time_within_tolerance() {
        let mut rule = Settling::new(0.1);
        assert!(!rule.observe_stop(0.0, true));
        assert!(!rule.observe_stop(0.05, true));
        assert!(!rule.observe_stop(0.0999999999999, false));
        assert!(!rule.observe_stop(0.2, true));
        // 0.3 - 0.2 is 0.09999999999999998 in floating point: a hair short.
        assert!(!rule.observe_stop(0.3, true));
        assert!(rule.observe_stop(0.30000000000000004, true));
        assert_eq!(rule.within_since_s(), Some(0.2));
    }

    #[test]
    fn zero_settle_converges_at_once_and_never_stops() {
        let mut rule = Settling::new(0.0);
        assert!(rule.observe(1.0, true));
        assert!(!rule.observe_stop(1.1, true));
        assert_eq!(
            Settling::converged_since(0.0, [(0.0, false), (1.0, true)]),
            Some(1.0)
        );
    }

    #[test]
    fn replay_needs_the_final_stretch() {
        let frames = [
            (0.0, true),
            (0.5, true),
            (0.6, false),
            (0.7, true),
            (0.75, true),
        ];
        assert_eq!(Settling::converged_since(0.1, frames), None);
        assert_eq!(Settling::converged_since(0.05, frames), Some(0.7));
    }
}
