//! The Monte-Carlo sweep: laws × calibration error levels × trials, run in
//! parallel, counted per (law, level).

use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;

use super::HybridError;
use super::calibration::{CalibrationDraw, ErrorMagnitude};
use super::plant::PosePlant;
use super::run::{HybridOutcome, RunResult, simulate};
use super::scene::HybridScene;
use crate::cancel::CancelFlag;
use crate::experiment::Completed;
use crate::geometry::Pose;
use crate::servo::malis::{StabilityCondition, stability_condition};
use crate::servo::{EyeInHandLaw, EyeInHandSettings};

/// One (law, level) row of the sweep.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SweepCounts {
    /// Successful runs.
    pub success: usize,
    /// Runs.
    pub total: usize,
    /// Runs with every point in front of the camera throughout.
    pub in_front: usize,
    /// Runs with every point inside the image throughout.
    pub in_image: usize,
    /// Failed runs.
    pub failures: usize,
    /// Failed runs whose calibration satisfies the stability condition.
    pub failures_condition_held: usize,
    /// Runs whose calibration satisfies the stability condition.
    pub condition_held: usize,
    /// Failures by kind: a point behind the camera, halted, diverged, still
    /// away at the end.
    pub behind: usize,
    /// Halted.
    pub halted: usize,
    /// Diverged.
    pub diverged: usize,
    /// Still away at t_max.
    pub away: usize,
}

impl SweepCounts {
    fn add(&mut self, run: &RunResult, condition: &StabilityCondition) {
        let held = condition.holds();
        self.total += 1;
        self.condition_held += usize::from(held);
        self.in_front += usize::from(run.always_in_front);
        self.in_image += usize::from(run.always_in_image);
        match run.outcome {
            HybridOutcome::Converged { .. } => self.success += 1,
            other => {
                self.failures += 1;
                self.failures_condition_held += usize::from(held);
                match other {
                    HybridOutcome::PointBehind { .. } => self.behind += 1,
                    HybridOutcome::Halted { .. } => self.halted += 1,
                    HybridOutcome::Diverged { .. } => self.diverged += 1,
                    _ => self.away += 1,
                }
            }
        }
    }

    fn merge(&mut self, other: &SweepCounts) {
        self.success += other.success;
        self.total += other.total;
        self.in_front += other.in_front;
        self.in_image += other.in_image;
        self.failures += other.failures;
        self.failures_condition_held += other.failures_condition_held;
        self.condition_held += other.condition_held;
        self.behind += other.behind;
        self.halted += other.halted;
        self.diverged += other.diverged;
        self.away += other.away;
    }

    /// Success share, percent.
    pub fn percent(&self) -> f64 {
        100.0 * self.success as f64 / self.total.max(1) as f64
    }
}

/// One row of `results.csv`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SweepRow {
    /// The law.
    pub law: EyeInHandLaw,
    /// The calibration error level s.
    pub level: f64,
    /// The counts.
    pub counts: SweepCounts,
}

/// The Monte-Carlo sweep (module docs).
#[derive(Clone, Debug)]
pub struct HybridSweep {
    /// Laws to compare.
    pub laws: Vec<EyeInHandLaw>,
    /// Calibration error levels s in [0, 1].
    pub levels: Vec<f64>,
    /// Trials per level (the same initial poses and unit draws at every level).
    pub trials: usize,
    /// Seed of the trials.
    pub seed: u64,
    /// The plant.
    pub plant: PosePlant,
    /// The laws' tuning.
    pub settings: EyeInHandSettings,
    /// Largest initial translation, m.
    pub max_translation_m: f64,
    /// Largest initial rotation, rad.
    pub max_rotation_rad: f64,
    /// Stop runs once certified converged (module docs).
    pub early_exit: bool,
    /// How a level scales the errors (exactly the stated magnitudes, or up
    /// to them).
    pub magnitude: ErrorMagnitude,
}

impl HybridSweep {
    /// The default sweep: all five laws, levels 0, 0.25, 0.5, 0.75, 1, 500
    /// trials, seed 1, initial poses up to 1 m and 120°.
    pub fn new(trials: usize, levels: Vec<f64>, seed: u64) -> Self {
        Self {
            laws: EyeInHandLaw::ALL.to_vec(),
            levels,
            trials,
            seed,
            plant: PosePlant::default(),
            settings: EyeInHandSettings::default(),
            max_translation_m: 1.0,
            max_rotation_rad: 120f64.to_radians(),
            early_exit: true,
            magnitude: ErrorMagnitude::Exact,
        }
    }

    /// Runs in the sweep: laws × levels × trials (`on_run_done` is called
    /// once per run).
    pub fn run_count(&self) -> usize {
        self.laws.len() * self.levels.len() * self.trials
    }

    /// The initial pose and the unit calibration draw of trial `index`.
    pub fn trial(
        &self,
        scene: &HybridScene,
        index: usize,
    ) -> Result<(Pose, CalibrationDraw), HybridError> {
        let mut rng = Pcg64Mcg::seed_from_u64(
            self.seed
                .wrapping_mul(0x9E37_79B9_7F4A_7C15)
                .wrapping_add(index as u64),
        );
        let pose =
            scene.random_initial_pose(&mut rng, self.max_translation_m, self.max_rotation_rad)?;
        Ok((pose, CalibrationDraw::sample(&mut rng)))
    }

    /// Runs every (level, trial) in parallel over all cores; rows in the
    /// order law × level.
    pub fn run(
        &self,
        scene: &HybridScene,
        on_run_done: &(dyn Fn() + Sync),
        cancel: &CancelFlag,
    ) -> Result<Completed<SweepRow>, HybridError> {
        let trials: Vec<(Pose, CalibrationDraw)> = (0..self.trials)
            .into_par_iter()
            .map(|i| self.trial(scene, i))
            .collect::<Result<_, _>>()?;
        let cases: Vec<(usize, usize)> = (0..self.levels.len())
            .flat_map(|level| (0..self.trials).map(move |trial| (level, trial)))
            .collect();
        let per_case: Vec<Option<Vec<SweepCounts>>> = cases
            .par_iter()
            .map(|&(level_index, trial)| {
                if cancel.is_cancelled() {
                    return Ok(None);
                }
                let level = self.levels[level_index];
                let (pose, draw) = &trials[trial];
                let calibration = draw.at_level(scene, level, self.magnitude)?;
                let condition = stability_condition(
                    scene.mounted.intrinsics(),
                    scene.effector_from_camera(),
                    &calibration.believed,
                );
                Ok(self
                    .laws
                    .iter()
                    .map(|&law| {
                        let run = simulate(
                            scene,
                            &calibration,
                            law,
                            &self.settings,
                            &self.plant,
                            pose,
                            self.early_exit,
                            false,
                        );
                        on_run_done();
                        let mut counts = SweepCounts::default();
                        counts.add(&run, &condition);
                        counts
                    })
                    .collect::<Vec<_>>()
                    .into())
            })
            .collect::<Result<_, HybridError>>()?;
        let skipped = per_case.iter().filter(|case| case.is_none()).count() * self.laws.len();
        let mut rows = Vec::new();
        for (law_index, &law) in self.laws.iter().enumerate() {
            for (level_index, &level) in self.levels.iter().enumerate() {
                let mut counts = SweepCounts::default();
                for (case, (l, _)) in per_case.iter().zip(&cases) {
                    if let Some(case) = case
                        && *l == level_index
                    {
                        counts.merge(&case[law_index]);
                    }
                }
                rows.push(SweepRow { law, level, counts });
            }
        }
        Ok(Completed { rows, skipped })
    }
}

/// One row of the δ study: law (26)'s success at one switching threshold
/// and level.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeltaRow {
    /// δ of the switching rule.
    pub delta: f64,
    /// The calibration error level s.
    pub level: f64,
    /// The counts.
    pub counts: SweepCounts,
}

impl HybridSweep {
    /// Law (26)'s success against δ: the same trials at every δ of
    /// `deltas` and every level (the paper leaves δ free). Rows of this
    /// sweep's own δ are taken from `rows` instead of being run again.
    pub fn delta_study(
        &self,
        scene: &HybridScene,
        deltas: &[f64],
        rows: &[SweepRow],
        on_run_done: &(dyn Fn() + Sync),
        cancel: &CancelFlag,
    ) -> Result<Completed<DeltaRow>, HybridError> {
        let mut study = Vec::new();
        let mut skipped = 0;
        for &delta in deltas {
            let reused: Vec<DeltaRow> = rows
                .iter()
                .filter(|row| row.law == EyeInHandLaw::Hybrid26)
                .filter(|_| delta == self.settings.gains.delta)
                .map(|row| DeltaRow {
                    delta,
                    level: row.level,
                    counts: row.counts,
                })
                .collect();
            if !reused.is_empty() {
                study.extend(reused);
                continue;
            }
            let mut at_delta = self.clone();
            at_delta.laws = vec![EyeInHandLaw::Hybrid26];
            at_delta.settings.gains.delta = delta;
            at_delta.settings.gains.delta_ramp = self.settings.gains.delta_ramp.min(delta);
            let done = at_delta.run(scene, on_run_done, cancel)?;
            skipped += done.skipped;
            study.extend(done.rows.iter().map(|row| DeltaRow {
                delta,
                level: row.level,
                counts: row.counts,
            }));
        }
        Ok(Completed {
            rows: study,
            skipped,
        })
    }

    /// Runs the δ study adds (the rows of δ = this sweep's own come free).
    pub fn delta_study_run_count(&self, deltas: &[f64]) -> usize {
        deltas
            .iter()
            .filter(|&&delta| delta != self.settings.gains.delta)
            .count()
            * self.levels.len()
            * self.trials
    }
}
