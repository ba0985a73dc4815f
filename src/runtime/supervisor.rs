//! [`Supervisor`]: when the loop holds the arm at rest and when it stops,
//! decided on the physics clock (both modes).

use super::StopReason;
use super::settle::Settling;

/// Decides when to hold and when to stop, from simulated time alone (so
/// lockstep runs stay deterministic). The hold and lost timers run on the
/// physics clock: [`Supervisor::tick`] is called every physics step, so a
/// command is acted on for `runtime.command_timeout_s` and no longer, and a
/// run without fresh commands stops `runtime.lost_timeout_s` after the last
/// one, however slow the cameras.
#[derive(Clone, Debug)]
pub(super) struct Supervisor {
    command_timeout_s: f64,
    lost_timeout_s: f64,
    settling: Settling,
    last_fresh_s: f64,
    holding: bool,
    last_missing: String,
}

/// What the supervisor says at a physics step.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Tick {
    /// Carry on.
    Continue,
    /// The last command has just timed out: command the joints to rest.
    Hold,
    /// No fresh command for the lost timeout: stop.
    Stop(StopReason),
}

impl Supervisor {
    pub(super) fn new(scenario: &crate::scenario::Scenario) -> Self {
        Self {
            command_timeout_s: scenario.runtime.command_timeout_s,
            lost_timeout_s: scenario.runtime.lost_timeout_s,
            settling: Settling::new(scenario.task.settle_s),
            last_fresh_s: 0.0,
            holding: false,
            last_missing: String::new(),
        }
    }

    /// A fresh command was issued at `t_s`.
    pub(super) fn fresh(&mut self, t_s: f64) {
        self.last_fresh_s = t_s;
        self.holding = false;
    }

    /// A cycle at `t_s` issued nothing, for `why`.
    pub(super) fn missing(&mut self, why: &str) {
        self.last_missing = why.to_owned();
    }

    /// The physics step at `t_s`: hold once the last command is
    /// `command_timeout_s` old (up to the step's rounding), stop once it is
    /// `lost_timeout_s` old.
    pub(super) fn tick(&mut self, t_s: f64) -> Tick {
        let age_s = t_s - self.last_fresh_s;
        if age_s > self.lost_timeout_s {
            Tick::Stop(StopReason::FeaturesLost(self.last_missing.clone()))
        } else if !self.holding && age_s >= self.command_timeout_s - 1e-9 {
            self.holding = true;
            Tick::Hold
        } else {
            Tick::Continue
        }
    }

    /// Whether the joints are held at rest.
    pub(super) fn holding(&self) -> bool {
        self.holding
    }

    /// Whether the run stops converged at the camera frame at `t_s`, given
    /// whether the TRUE error is within the task's tolerance
    /// ([`Settling`]).
    pub(super) fn converged(&mut self, t_s: f64, within_tolerance: bool) -> bool {
        self.settling.observe_stop(t_s, within_tolerance)
    }
}
