//! The Monte-Carlo sweep: laws × calibration error levels × trials, run in
//! parallel, counted per (law, level).
//!
//! As a list of cases ([`crate::experiment::shard`]): case `id` is one
//! trial at one level, `id = level · trials + trial`, and runs every law on
//! it (and law (26) at every extra δ of the δ study). A trial's initial
//! pose and unit calibration draw come from (seed, trial) alone
//! ([`EyeInHandSweep::trial`]), so a case's result depends on the parameters
//! and its id only.

use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::EyeInHandSweepError;
use super::calibration::{BelievedCalibration, CalibrationDraw, ErrorMagnitude};
use super::plant::PosePlant;
use super::run::{EyeInHandOutcome, RunResult, simulate};
use super::scene::EyeInHandScene;
use crate::cancel::CancelFlag;
use crate::experiment::Completed;
use crate::experiment::params::{self, DEFAULT_SEED, ParamError, ParamProblem};
use crate::experiment::shard::ShardRun;
use crate::geometry::Pose;
use crate::servo::classic::IbvsDepth;
use crate::servo::malis::{MalisGains, MotionEstimate, stability_condition};
use crate::servo::{EyeInHandLaw, EyeInHandSettings};

/// How one run ended, as the counts see it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TallyOutcome {
    /// Succeeded.
    Converged,
    /// A point came behind the camera.
    Behind,
    /// The law halted.
    Halted,
    /// The error exploded.
    Diverged,
    /// Still away at t_max.
    Away,
}

/// One run as the counts see it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunTally {
    /// How it ended.
    pub outcome: TallyOutcome,
    /// Every point in front of the camera throughout.
    pub in_front: bool,
    /// Every point inside the image throughout.
    pub in_image: bool,
}

impl RunTally {
    /// The tally of `run`.
    pub fn of(run: &RunResult) -> Self {
        Self {
            outcome: match run.outcome {
                EyeInHandOutcome::Converged { .. } => TallyOutcome::Converged,
                EyeInHandOutcome::PointBehind { .. } => TallyOutcome::Behind,
                EyeInHandOutcome::Halted { .. } => TallyOutcome::Halted,
                EyeInHandOutcome::Diverged { .. } => TallyOutcome::Diverged,
                EyeInHandOutcome::NotConverged { .. } => TallyOutcome::Away,
            },
            in_front: run.always_in_front,
            in_image: run.always_in_image,
        }
    }
}

/// One case (a trial at a level): a line of the sweep's journal.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EyeInHandRecord {
    /// Whether the calibration satisfies the stability condition.
    pub condition_held: bool,
    /// One run per law, in the sweep's law order.
    pub laws: Vec<RunTally>,
    /// Law (26) at each extra δ of the study ([`EyeInHandSweep::extra_deltas`]).
    pub deltas: Vec<RunTally>,
}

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
    fn add(&mut self, run: &RunTally, held: bool) {
        self.total += 1;
        self.condition_held += usize::from(held);
        self.in_front += usize::from(run.in_front);
        self.in_image += usize::from(run.in_image);
        match run.outcome {
            TallyOutcome::Converged => self.success += 1,
            other => {
                self.failures += 1;
                self.failures_condition_held += usize::from(held);
                match other {
                    TallyOutcome::Behind => self.behind += 1,
                    TallyOutcome::Halted => self.halted += 1,
                    TallyOutcome::Diverged => self.diverged += 1,
                    _ => self.away += 1,
                }
            }
        }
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
pub struct EyeInHandSweep {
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

impl EyeInHandSweep {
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

    /// An error (parameter `laws`) unless there is a law and none is given
    /// twice.
    pub fn check_laws(laws: &[EyeInHandLaw]) -> Result<(), ParamError> {
        params::list("laws", laws, ("law", "laws"), usize::MAX)?;
        params::distinct("laws", laws)
    }

    /// Runs in the sweep: laws × levels × trials (`on_run_done` is called
    /// once per run).
    pub fn run_count(&self) -> usize {
        self.laws.len() * self.levels.len() * self.trials
    }

    /// The initial pose and the unit calibration draw of trial `index`.
    pub fn trial(
        &self,
        scene: &EyeInHandScene,
        index: usize,
    ) -> Result<(Pose, CalibrationDraw), EyeInHandSweepError> {
        let mut rng = Pcg64Mcg::seed_from_u64(
            self.seed
                .wrapping_mul(0x9E37_79B9_7F4A_7C15)
                .wrapping_add(index as u64),
        );
        let pose =
            scene.random_initial_pose(&mut rng, self.max_translation_m, self.max_rotation_rad)?;
        Ok((pose, CalibrationDraw::sample(&mut rng)))
    }

    /// The sweep's name in a journal: `hybrid`, its name before the tasks'
    /// words were settled, kept so that the journals written then still
    /// resume and merge.
    pub const NAME: &'static str = "hybrid";

    /// The number of cases (level × trial).
    pub fn case_count(&self) -> usize {
        self.levels.len() * self.trials
    }

    /// The level index and trial of case `id`.
    pub fn case(&self, id: usize) -> (usize, usize) {
        (id / self.trials, id % self.trials)
    }

    /// The δ of `deltas` whose study runs law (26) again: all but this
    /// sweep's own δ when law (26) is among its laws (those rows are the
    /// sweep's own).
    pub fn extra_deltas(&self, deltas: &[f64]) -> Vec<f64> {
        deltas
            .iter()
            .copied()
            .filter(|&delta| !self.reuses(delta))
            .collect()
    }

    /// Whether the δ study's rows at `delta` are the sweep's own law (26).
    fn reuses(&self, delta: f64) -> bool {
        delta == self.settings.gains.delta && self.laws.contains(&EyeInHandLaw::MalisTranspose)
    }

    /// This sweep's settings with law (26)'s switching threshold at `delta`.
    fn settings_at(&self, delta: f64) -> EyeInHandSettings {
        let mut settings = self.settings;
        settings.gains.delta = delta;
        settings.gains.delta_ramp = self.settings.gains.delta_ramp.min(delta);
        settings
    }

    /// Runs case `id`: every law, then law (26) at each of `extra_deltas`;
    /// `on_run_done` is called once per run.
    pub fn run_one(
        &self,
        scene: &EyeInHandScene,
        extra_deltas: &[f64],
        id: usize,
        on_run_done: &(dyn Fn() + Sync),
    ) -> Result<EyeInHandRecord, EyeInHandSweepError> {
        let (level_index, trial) = self.case(id);
        let (pose, draw) = self.trial(scene, trial)?;
        let calibration = draw.at_level(scene, self.levels[level_index], self.magnitude)?;
        let condition = stability_condition(
            scene.mounted.intrinsics(),
            scene.effector_from_camera(),
            &calibration.believed,
        );
        let run = |law: EyeInHandLaw, settings: &EyeInHandSettings| {
            let run = self.run_law(scene, &calibration, law, settings, &pose);
            on_run_done();
            run
        };
        Ok(EyeInHandRecord {
            condition_held: condition.holds(),
            laws: self
                .laws
                .iter()
                .map(|&law| run(law, &self.settings))
                .collect(),
            deltas: extra_deltas
                .iter()
                .map(|&delta| run(EyeInHandLaw::MalisTranspose, &self.settings_at(delta)))
                .collect(),
        })
    }

    fn run_law(
        &self,
        scene: &EyeInHandScene,
        calibration: &BelievedCalibration,
        law: EyeInHandLaw,
        settings: &EyeInHandSettings,
        pose: &Pose,
    ) -> RunTally {
        RunTally::of(&simulate(
            scene,
            calibration,
            law,
            settings,
            &self.plant,
            pose,
            self.early_exit,
            false,
        ))
    }

    /// The table rows of the cases done, law × level (every row, with
    /// zero counts where no case ran).
    pub fn rows(&self, done: &[(usize, EyeInHandRecord)]) -> Vec<SweepRow> {
        let mut rows = Vec::new();
        for (law_index, &law) in self.laws.iter().enumerate() {
            for (level_index, &level) in self.levels.iter().enumerate() {
                let mut counts = SweepCounts::default();
                for (id, record) in done {
                    if self.case(*id).0 == level_index {
                        counts.add(&record.laws[law_index], record.condition_held);
                    }
                }
                rows.push(SweepRow { law, level, counts });
            }
        }
        rows
    }

    /// The δ study's rows of the cases done, δ × level in the order of
    /// `deltas` (`rows` are [`EyeInHandSweep::rows`] of the same cases).
    pub fn delta_rows(
        &self,
        deltas: &[f64],
        rows: &[SweepRow],
        done: &[(usize, EyeInHandRecord)],
    ) -> Vec<DeltaRow> {
        let extra = self.extra_deltas(deltas);
        let mut study = Vec::new();
        for &delta in deltas {
            if self.reuses(delta) {
                study.extend(
                    rows.iter()
                        .filter(|row| row.law == EyeInHandLaw::MalisTranspose)
                        .map(|row| DeltaRow {
                            delta,
                            level: row.level,
                            counts: row.counts,
                        }),
                );
                continue;
            }
            let k = extra.iter().position(|&d| d == delta).expect("an extra δ");
            for (level_index, &level) in self.levels.iter().enumerate() {
                let mut counts = SweepCounts::default();
                for (id, record) in done {
                    if self.case(*id).0 == level_index {
                        counts.add(&record.deltas[k], record.condition_held);
                    }
                }
                study.push(DeltaRow {
                    delta,
                    level,
                    counts,
                });
            }
        }
        study
    }

    /// Runs every (level, trial) in parallel over all cores; rows in the
    /// order law × level.
    pub fn run(
        &self,
        scene: &EyeInHandScene,
        on_run_done: &(dyn Fn() + Sync),
        cancel: &CancelFlag,
    ) -> Result<Completed<SweepRow>, EyeInHandSweepError> {
        let per_case: Vec<Option<(usize, EyeInHandRecord)>> = (0..self.case_count())
            .into_par_iter()
            .map(|id| {
                if cancel.is_cancelled() {
                    return Ok(None);
                }
                Ok(Some((id, self.run_one(scene, &[], id, on_run_done)?)))
            })
            .collect::<Result<_, EyeInHandSweepError>>()?;
        let done = Completed::from_options(per_case);
        Ok(Completed {
            rows: self.rows(&done.rows),
            skipped: done.skipped * self.laws.len(),
        })
    }

    /// Runs a shard's pending cases in parallel (each with law (26) at the
    /// extra δ of `deltas`), each appended to its journal as it finishes;
    /// returns every case of the shard done so far, in id order.
    pub fn run_shard(
        &self,
        scene: &EyeInHandScene,
        deltas: &[f64],
        shard: ShardRun<EyeInHandRecord>,
        on_run_done: &(dyn Fn() + Sync),
        cancel: &CancelFlag,
    ) -> Result<Completed<(usize, EyeInHandRecord)>, EyeInHandSweepError> {
        let extra = self.extra_deltas(deltas);
        shard.run(true, cancel, |id| {
            self.run_one(scene, &extra, id, on_run_done)
        })
    }

    /// Runs per case: the laws and the extra δ of `deltas`.
    pub fn runs_per_case(&self, deltas: &[f64]) -> usize {
        self.laws.len() + self.extra_deltas(deltas).len()
    }
}

/// A hybrid sweep's parameters, as `servocell sweep eye-in-hand` takes them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EyeInHandSweepParams {
    /// Trials per level.
    pub trials: usize,
    /// Calibration error levels s.
    pub levels: Vec<f64>,
    /// Seed of the trials.
    pub seed: u64,
    /// Control and integration step, s.
    pub dt_s: f64,
    /// Where IBVS evaluates its interaction matrix.
    pub ibvs_depth: IbvsDepth,
    /// The width of the fade of law (26)'s rotation below δ (0: the paper).
    pub delta_ramp: f64,
    /// How a level scales the errors.
    pub errors: ErrorMagnitude,
    /// The δ of law (26)'s δ study.
    pub deltas: Vec<f64>,
    /// Law (22) with the switching rule.
    pub switching_22: bool,
    /// How the laws estimate the rotation and the depth ratios.
    pub motion_estimate: MotionEstimate,
    /// Stop runs once certified converged.
    pub early_exit: bool,
}

impl Default for EyeInHandSweepParams {
    /// Section 4's Monte Carlo: 500 trials at levels 0, 0.25, 0.5, 0.75
    /// and 1 from seed 1, the default plant and laws' settings
    /// ([`PosePlant::DEFAULT`], [`EyeInHandSettings::DEFAULT`]), the exact
    /// magnitudes, law (26)'s δ study at 0.05, 0.1 and 0.2, early exit.
    fn default() -> Self {
        let settings = EyeInHandSettings::DEFAULT;
        Self {
            trials: Self::DEFAULT_TRIALS,
            levels: Self::DEFAULT_LEVELS.to_vec(),
            seed: DEFAULT_SEED,
            dt_s: PosePlant::DEFAULT.dt_s,
            ibvs_depth: settings.ibvs_depth,
            delta_ramp: settings.gains.delta_ramp,
            errors: ErrorMagnitude::Exact,
            deltas: Self::DEFAULT_DELTAS.to_vec(),
            switching_22: settings.switching_22,
            motion_estimate: settings.motion_estimate,
            early_exit: true,
        }
    }
}

impl EyeInHandSweepParams {
    /// Trials per level by default.
    pub const DEFAULT_TRIALS: usize = 500;
    /// The most trials per level.
    pub const MAX_TRIALS: usize = 100_000;
    /// The calibration error levels by default.
    pub const DEFAULT_LEVELS: [f64; 5] = [0.0, 0.25, 0.5, 0.75, 1.0];
    /// The most levels.
    pub const MAX_LEVELS: usize = 100;
    /// The highest level (from 0).
    pub const MAX_LEVEL: f64 = 1.0;
    /// The shortest step, s.
    pub const MIN_DT_S: f64 = 1e-4;
    /// The longest step, s.
    pub const MAX_DT_S: f64 = 0.5;
    /// The δ of law (26)'s δ study by default.
    pub const DEFAULT_DELTAS: [f64; 3] = [0.05, 0.1, 0.2];
    /// The largest δ of the study.
    pub const MAX_DELTA: f64 = 10.0;

    /// `trials` when it is from 1 to [`EyeInHandSweepParams::MAX_TRIALS`]; else the
    /// error of parameter `trials`.
    pub fn check_trials(trials: usize) -> Result<usize, ParamError> {
        params::count("trials", trials, 1, Self::MAX_TRIALS)
    }

    /// `level` when it is from 0 to [`EyeInHandSweepParams::MAX_LEVEL`]; else the
    /// error of an item of parameter `levels`.
    pub fn check_level(level: f64) -> Result<f64, ParamError> {
        if (0.0..=Self::MAX_LEVEL).contains(&level) {
            Ok(level)
        } else {
            Err(ParamError::item(
                "levels",
                level,
                ParamProblem::Level {
                    min: 0.0,
                    max: Self::MAX_LEVEL,
                },
            ))
        }
    }

    /// An error (parameter `levels`) unless there are from 1 to
    /// [`EyeInHandSweepParams::MAX_LEVELS`] levels, each in range
    /// ([`EyeInHandSweepParams::check_level`]) and given once.
    pub fn check_levels(levels: &[f64]) -> Result<(), ParamError> {
        params::list("levels", levels, ("level", "levels"), Self::MAX_LEVELS)?;
        for &level in levels {
            Self::check_level(level)?;
        }
        params::distinct("levels", levels)
    }

    /// `dt_s` when it is from [`EyeInHandSweepParams::MIN_DT_S`] to
    /// [`EyeInHandSweepParams::MAX_DT_S`]; else the error of parameter `dt`.
    pub fn check_dt(dt_s: f64) -> Result<f64, ParamError> {
        let (min, max) = (Self::MIN_DT_S, Self::MAX_DT_S);
        params::within("dt", dt_s, min, max, ParamProblem::Step { min, max })
    }

    /// `delta_ramp` when it is in [0, δ] for the sweep's δ (that of
    /// [`EyeInHandSettings::DEFAULT`]); else the error of parameter
    /// `delta_ramp`.
    pub fn check_delta_ramp(delta_ramp: f64) -> Result<f64, ParamError> {
        let delta = EyeInHandSettings::DEFAULT.gains.delta;
        if (0.0..=delta).contains(&delta_ramp) {
            Ok(delta_ramp)
        } else {
            Err(ParamError::value(
                "delta_ramp",
                delta_ramp,
                ParamProblem::Ramp { delta },
            ))
        }
    }

    /// `delta` when it is a switching threshold above 0 and at most
    /// [`EyeInHandSweepParams::MAX_DELTA`]; else the error of an item of parameter
    /// `deltas`.
    pub fn check_delta(delta: f64) -> Result<f64, ParamError> {
        if delta.is_finite() && delta > 0.0 && delta <= Self::MAX_DELTA {
            Ok(delta)
        } else {
            Err(ParamError::item(
                "deltas",
                delta,
                ParamProblem::Threshold {
                    max: Self::MAX_DELTA,
                },
            ))
        }
    }

    /// An error naming the first parameter out of its bounds: the trials,
    /// the levels, the step, the ramp, then each δ of the study.
    pub fn validate(&self) -> Result<(), ParamError> {
        Self::check_trials(self.trials)?;
        Self::check_levels(&self.levels)?;
        Self::check_dt(self.dt_s)?;
        Self::check_delta_ramp(self.delta_ramp)?;
        for &delta in &self.deltas {
            Self::check_delta(delta)?;
        }
        Ok(())
    }

    /// The plant: the default with `dt_s`.
    pub fn plant(&self) -> PosePlant {
        PosePlant {
            dt_s: self.dt_s,
            ..PosePlant::DEFAULT
        }
    }

    /// The laws' settings: [`EyeInHandSettings::DEFAULT`] with these
    /// parameters applied.
    pub fn settings(&self) -> EyeInHandSettings {
        let defaults = EyeInHandSettings::DEFAULT;
        EyeInHandSettings {
            ibvs_depth: self.ibvs_depth,
            switching_22: self.switching_22,
            motion_estimate: self.motion_estimate,
            gains: MalisGains {
                delta_ramp: self.delta_ramp,
                ..defaults.gains
            },
            ..defaults
        }
    }

    /// The sweep.
    pub fn sweep(&self) -> EyeInHandSweep {
        let mut sweep = EyeInHandSweep::new(self.trials, self.levels.clone(), self.seed);
        sweep.plant = self.plant();
        sweep.settings = self.settings();
        sweep.early_exit = self.early_exit;
        sweep.magnitude = self.errors;
        sweep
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_section_4_and_valid() {
        let params = EyeInHandSweepParams::default();
        assert!(params.validate().is_ok());
        assert_eq!(params.settings(), EyeInHandSettings::DEFAULT);
        assert_eq!(params.plant(), PosePlant::DEFAULT);
        let sweep = params.sweep();
        assert_eq!(sweep.levels, vec![0.0, 0.25, 0.5, 0.75, 1.0]);
        assert_eq!((sweep.trials, sweep.seed), (500, 1));
        assert_eq!(sweep.laws, EyeInHandLaw::ALL.to_vec());
    }

    #[test]
    fn eye_in_hand_sweep_params_are_bounded_naming_the_parameter() {
        let named = |edit: fn(&mut EyeInHandSweepParams)| {
            let mut params = EyeInHandSweepParams::default();
            edit(&mut params);
            params.validate().unwrap_err()
        };
        assert_eq!(named(|p| p.trials = 0).param, "trials");
        assert_eq!(named(|p| p.trials = 100_001).param, "trials");
        assert_eq!(
            named(|p| p.levels.clear()).to_string(),
            "levels: no level given"
        );
        assert_eq!(
            named(|p| p.levels = vec![0.5, 1.5]).to_string(),
            "levels: 1.5 is not a level in [0, 1]"
        );
        assert_eq!(
            named(|p| p.levels = vec![0.5, 0.5]).to_string(),
            "levels: '0.5' is given twice"
        );
        assert_eq!(
            named(|p| p.levels = (0..=100).map(|i| f64::from(i) / 100.0).collect()).to_string(),
            "levels: 101 levels given, at most 100 allowed"
        );
        for dt in [0.0, 1e-5, 0.6, f64::NAN] {
            let error = EyeInHandSweepParams::check_dt(dt).unwrap_err();
            assert_eq!(error.param, "dt");
            assert_eq!(
                error.problem.to_string(),
                "not a step from 0.0001 to 0.5 seconds"
            );
        }
        assert!(EyeInHandSweepParams::check_dt(0.5).is_ok());
        assert_eq!(
            named(|p| p.delta_ramp = 0.2).problem.to_string(),
            "not a ramp in [0, 0.1] (δ = 0.1)"
        );
        assert_eq!(named(|p| p.delta_ramp = -1.0).param, "delta_ramp");
        assert_eq!(named(|p| p.deltas = vec![0.0]).param, "deltas");
        assert_eq!(named(|p| p.deltas = vec![10.5]).param, "deltas");
        assert!(EyeInHandSweepParams::check_delta(10.0).is_ok());
        assert_eq!(
            EyeInHandSweep::check_laws(&[]).unwrap_err().to_string(),
            "laws: no law given"
        );
        assert_eq!(
            EyeInHandSweep::check_laws(&[EyeInHandLaw::Ibvs, EyeInHandLaw::Ibvs])
                .unwrap_err()
                .to_string(),
            "laws: 'ibvs' is given twice"
        );
    }
}
