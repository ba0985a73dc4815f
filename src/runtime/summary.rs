//! [`RunSummary`]: the summary of a run, `summary.json`.

use std::collections::BTreeMap;

use serde::Serialize;

use super::run_log::saturated_rows;
use super::timing::LatencyStats;
use super::{DeadlineMisses, RunRecord, StopReason};
use crate::physics::InertiaRepair;
use crate::robot::RobotWarning;
use crate::scenario::{Scenario, TaskKind};

/// The summary of a run (`summary.json`).
#[derive(Clone, Debug, Serialize)]
pub struct RunSummary {
    /// The scenario's name.
    pub name: String,
    /// `stereo` or `wrist`.
    pub task: TaskKind,
    /// The law.
    pub law: String,
    /// `lockstep` or `realtime`.
    pub mode: super::Mode,
    /// Where the features came from: `detected` in the rendered images or
    /// `projected` from the TRUE geometry (`runtime.features`).
    pub features: crate::scenario::FeatureSource,
    /// The scenario's seed.
    pub seed: u64,
    /// Whether the TRUE error ended within tolerance and had stayed there
    /// for `task.settle_s`.
    pub converged: bool,
    /// The TRUE position error at the end, m.
    pub final_error_m: f64,
    /// The TRUE rotation error at the end, deg (eye-in-hand task only).
    pub final_rotation_error_deg: Option<f64>,
    /// From which time on the error stayed within tolerance, s.
    pub time_to_converge_s: Option<f64>,
    /// `duration`, `converged`, `features_lost` or `interrupted`.
    pub stop_reason: &'static str,
    /// What was missing when the features were lost.
    pub stop_detail: String,
    /// Whether Ctrl-C stopped the run.
    pub interrupted: bool,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall-clock time of the loop, s.
    pub wall_time_s: f64,
    /// sim_time_s / wall_time_s.
    pub real_time_factor: f64,
    /// All missed deadlines.
    pub deadline_misses: u64,
    /// Missed deadlines per stage.
    pub deadline_misses_by_stage: DeadlineMisses,
    /// Frame sets captured.
    pub frames_captured: u64,
    /// Frame sets dropped by the faults.
    pub frames_dropped: u64,
    /// Frame sets saved as PNG.
    pub frames_saved: u64,
    /// Frames of `animation.gif` (0: none written).
    pub frames_animated: u64,
    /// Cycles by status.
    pub cycles: BTreeMap<&'static str, usize>,
    /// Per stage, ms.
    pub latency_ms: BTreeMap<&'static str, LatencyStats>,
    /// The machine.
    pub machine: String,
    /// The graphics adapter that rendered.
    pub adapter: String,
    /// What the URDF says that loading accepted but that deserves
    /// attention ([`crate::robot::RobotModel::warnings`]), naming the link.
    pub robot_warnings: Vec<RobotWarning>,
    /// The links whose implausible inertia the physics replaced
    /// (`physics.repair_inertia`), and with what.
    pub inertia_repairs: Vec<InertiaRepair>,
    /// Per joint (configuration order), the number of rows of `log.csv`
    /// at which its actuator was saturated at its effort limit.
    pub saturated_rows: Vec<usize>,
    /// The scenario exactly as run.
    pub scenario: Scenario,
}

impl RunSummary {
    /// The summary of `record` for `scenario`.
    pub fn new(scenario: &Scenario, record: &RunRecord, adapter: String) -> Self {
        let tolerance = |row: &super::LogRow| {
            row.error_m < scenario.task.tolerance_m
                && row.error_rad < scenario.task.tolerance_deg.to_radians()
        };
        let last = record.rows.last();
        let time_to_converge_s = super::Settling::converged_since(
            scenario.task.settle_s,
            record.rows.iter().map(|row| (row.t_s, tolerance(row))),
        );
        let converged = time_to_converge_s.is_some();
        let mut cycles = BTreeMap::new();
        for row in &record.rows {
            *cycles.entry(row.status).or_insert(0) += 1;
        }
        let wrist = scenario.task.kind == TaskKind::EyeInHand;
        Self {
            name: scenario.name.clone(),
            task: scenario.task.kind,
            law: record.law.clone(),
            mode: scenario.runtime.mode,
            features: scenario.runtime.features,
            seed: scenario.seed,
            converged,
            final_error_m: last.map_or(f64::NAN, |row| row.error_m),
            final_rotation_error_deg: wrist
                .then(|| last.map_or(f64::NAN, |row| row.error_rad.to_degrees())),
            time_to_converge_s,
            stop_reason: record.stop.name(),
            stop_detail: match &record.stop {
                StopReason::FeaturesLost(detail) => detail.clone(),
                StopReason::LawError(fault) => fault.to_string(),
                _ => String::new(),
            },
            interrupted: record.stop == StopReason::Interrupted,
            sim_time_s: record.sim_time_s,
            wall_time_s: record.wall_time_s,
            real_time_factor: record.sim_time_s / record.wall_time_s.max(1e-9),
            deadline_misses: record.deadline_misses.total(),
            deadline_misses_by_stage: record.deadline_misses,
            frames_captured: record.frames_captured,
            frames_dropped: record.frames_dropped,
            frames_saved: record.frames_saved,
            frames_animated: record.frames_animated,
            cycles,
            latency_ms: record.timings.summary(),
            machine: crate::machine::describe(),
            adapter,
            robot_warnings: Vec::new(),
            inertia_repairs: Vec::new(),
            saturated_rows: saturated_rows(&record.rows),
            scenario: scenario.clone(),
        }
    }

    /// The summary with what the model and the physics said about the
    /// arm: the URDF's plausibility warnings and the inertia repairs.
    pub fn with_robot(mut self, warnings: &[RobotWarning], repairs: &[InertiaRepair]) -> Self {
        self.robot_warnings = warnings.to_vec();
        self.inertia_repairs = repairs.to_vec();
        self
    }
}
