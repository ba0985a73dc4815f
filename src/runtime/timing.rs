//! Per-stage wall-clock timing: one sample per cycle (or per physics
//! step), summarised as median, p99 and maximum in milliseconds.

use std::collections::BTreeMap;
use std::time::Duration;

use serde::Serialize;

/// The stages whose time every cycle records, in loop order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// One Rapier step with the motors (per step, not per cycle).
    Physics,
    /// Drawing the views of the cycle (encode, submit, wait for the
    /// rasteriser).
    Render,
    /// Drawing again, whole, the frames a perception window missed in
    /// (`runtime.readout = "windows"`; one sample per such cycle).
    RenderWhole,
    /// Copying the mapped read-back buffers into the frames.
    Readback,
    /// Blob detection (and tracking) on every frame the task uses.
    Detection,
    /// The servo law: features to twist.
    Law,
    /// The twist to joint velocities (Jacobian, damping, limits).
    Resolution,
    /// From the images being available to the motor command being issued
    /// (detection + law + resolution + hand-over; a [`Stage::RenderWhole`]
    /// in between is not counted).
    PerceptionToCommand,
    /// [`Stage::PerceptionToCommand`] of the cycles whose perception looked
    /// only in its windows: the steady state.
    PerceptionToCommandSteady,
    /// ... and of the others, which searched a whole image: acquisition,
    /// and every cycle after a window missed.
    PerceptionToCommandAcquisition,
}

impl Stage {
    /// The name in `summary.json`.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Physics => "physics",
            Stage::Render => "render",
            Stage::RenderWhole => "render_whole",
            Stage::Readback => "readback",
            Stage::Detection => "detection",
            Stage::Law => "law",
            Stage::Resolution => "resolution",
            Stage::PerceptionToCommand => "perception_to_command",
            Stage::PerceptionToCommandSteady => "perception_to_command_steady",
            Stage::PerceptionToCommandAcquisition => "perception_to_command_acquisition",
        }
    }
}

/// Median, 99th percentile and maximum of one stage's samples, ms.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct LatencyStats {
    /// Median, ms.
    pub median: f64,
    /// 99th percentile (nearest rank), ms.
    pub p99: f64,
    /// Maximum, ms.
    pub max: f64,
    /// How many samples.
    pub samples: usize,
}

/// The samples of every stage.
#[derive(Clone, Debug, Default)]
pub struct Timings {
    samples: BTreeMap<Stage, Vec<f64>>,
}

impl Timings {
    /// Records one sample of `stage`.
    pub fn record(&mut self, stage: Stage, duration: Duration) {
        self.samples
            .entry(stage)
            .or_default()
            .push(duration.as_secs_f64() * 1e3);
    }

    /// Adds all of `other`'s samples.
    pub fn merge(&mut self, other: Timings) {
        for (stage, mut samples) in other.samples {
            self.samples.entry(stage).or_default().append(&mut samples);
        }
    }

    /// The summary of every stage that has samples, by name.
    pub fn summary(&self) -> BTreeMap<&'static str, LatencyStats> {
        self.samples
            .iter()
            .filter(|(_, samples)| !samples.is_empty())
            .map(|(stage, samples)| (stage.name(), stats(samples)))
            .collect()
    }

    /// The summary of one stage, if it has samples.
    pub fn stage(&self, stage: Stage) -> Option<LatencyStats> {
        self.samples
            .get(&stage)
            .filter(|samples| !samples.is_empty())
            .map(|samples| stats(samples))
    }
}

/// Nearest-rank statistics of a non-empty sample.
fn stats(samples: &[f64]) -> LatencyStats {
    let mut sorted = samples.to_vec();
    sorted.sort_by(f64::total_cmp);
    let rank =
        |q: f64| sorted[((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1];
    LatencyStats {
        median: rank(0.5),
        p99: rank(0.99),
        max: sorted[sorted.len() - 1],
        samples: sorted.len(),
    }
}
