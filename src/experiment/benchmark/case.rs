//! The cases of a benchmark, with stable ids: task × variant × law ×
//! perturbation × trial, in that order (the trial innermost, then the
//! perturbation: neighbours differ most in cost, so the round-robin shards
//! balance). A law runs on the tasks of its kind, an axis on the tasks it
//! applies to. A case's scenario depends on the suite, the seed and the
//! case alone ([`case_scenario`]), so any split into shards gives the same
//! runs.

use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use super::perturbation::{Perturbation, PerturbationError};
use super::suite::{AxisLevels, LoadedTask, SuiteFile};
use crate::scenario::{Scenario, TaskKind};

/// One case: which task, variant, law, perturbation and trial.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CaseSpec {
    /// The task's index in the suite.
    pub task: usize,
    /// The variant's index in the task.
    pub variant: usize,
    /// The law's index in the benchmark's laws.
    pub law: usize,
    /// The perturbation.
    pub perturbation: Perturbation,
    /// The trial, 0-based.
    pub trial: usize,
}

/// What the case list is made of: per task its kind and variant count,
/// per law its kind, the axes, the trials.
#[derive(Clone, Debug)]
pub struct CaseGrid<'a> {
    /// Per task: its kind and how many variants it has.
    pub tasks: Vec<(TaskKind, usize)>,
    /// Per law: its kind.
    pub laws: Vec<TaskKind>,
    /// The axes.
    pub axes: &'a [AxisLevels],
    /// Runs per case.
    pub trials: usize,
    /// Whether the cases are rendered (the full loop): the axes that act on
    /// the images ([`super::Axis::needs_images`]) run only then.
    pub rendered: bool,
}

impl CaseGrid<'_> {
    /// Every case, in id order.
    pub fn cases(&self) -> Vec<CaseSpec> {
        let mut cases = Vec::new();
        for (task, &(kind, variants)) in self.tasks.iter().enumerate() {
            let perturbations = perturbations(self.axes, kind, self.rendered);
            for variant in 0..variants {
                for (law, _) in self.laws.iter().enumerate().filter(|(_, k)| **k == kind) {
                    for &perturbation in &perturbations {
                        for trial in 0..self.trials {
                            cases.push(CaseSpec {
                                task,
                                variant,
                                law,
                                perturbation,
                                trial,
                            });
                        }
                    }
                }
            }
        }
        cases
    }
}

/// The perturbations of a task of `kind`: the nominal case, then every
/// level of every axis that applies (and, unless `rendered`, acts on
/// something but the images), in the suite's order.
pub fn perturbations(axes: &[AxisLevels], kind: TaskKind, rendered: bool) -> Vec<Perturbation> {
    let mut all = vec![Perturbation::NOMINAL];
    for axis in axes
        .iter()
        .filter(|a| a.name.applies_to(kind) && (rendered || !a.name.needs_images()))
    {
        all.extend(axis.levels.iter().map(|&level| Perturbation {
            axis: Some(axis.name),
            level,
        }));
    }
    all
}

/// The scenario of `case`: the variant's, perturbed, its start jittered
/// for a trial after the first, its faults seeded from the suite's seed
/// and the case's task, variant, perturbation and trial (not its law: every
/// law meets the same noise and drops), and set up for a benchmark run (no
/// frames, lockstep).
pub fn case_scenario(
    suite: &SuiteFile,
    task: &LoadedTask,
    case: &CaseSpec,
) -> Result<Scenario, PerturbationError> {
    let (base, cell) = &task.variants[case.variant];
    let mut scenario = base.clone();
    case.perturbation.apply(&mut scenario, cell)?;
    let variant = &SuiteFile::variants(&task.entry)[case.variant];
    let seed = stable_seed(
        suite.seed,
        &[
            &task.entry.name,
            &variant.name,
            &case.perturbation.axis_name(),
            &case.perturbation.level.to_string(),
            &case.trial.to_string(),
        ],
    );
    scenario.faults.seed = Some(seed);
    if case.trial > 0 {
        jitter_start(&mut scenario, suite, seed);
    }
    scenario.runtime.frame_stride = 0;
    scenario.runtime.animation_stride = 0;
    scenario.runtime.rerun = None;
    scenario.runtime.mode = crate::scenario::Mode::Lockstep;
    // The benchmark runs the full loop: features found in the images.
    scenario.runtime.features = crate::scenario::FeatureSource::Detected;
    Ok(scenario)
}

/// Moves the start by up to `start_jitter_m` (uniform in a ball) and, for
/// the wrist camera, rolls it by up to `start_jitter_deg`.
fn jitter_start(scenario: &mut Scenario, suite: &SuiteFile, seed: u64) {
    let mut rng = Pcg64Mcg::seed_from_u64(seed ^ 0x5747_a27e);
    let offset = loop {
        let v = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        if v.norm_squared() <= 1.0 {
            break v * suite.start_jitter_m;
        }
    };
    match scenario.task.kind {
        TaskKind::EyeInHand => {
            let m = &mut scenario.eye_in_hand;
            for (axis, value) in m.start_camera_xyz.iter_mut().enumerate() {
                *value += offset[axis];
            }
            m.start_roll_deg += rng.random_range(-1.0..1.0) * suite.start_jitter_deg;
        }
        TaskKind::Stereo => {
            let start = scenario.stereo.start_offset_m.get_or_insert([0.0; 3]);
            for (axis, value) in start.iter_mut().enumerate() {
                *value += offset[axis];
            }
        }
    }
}

/// A seed from `seed` and `parts`: FNV-1a over the parts, mixed with the
/// seed by SplitMix64 (stable across platforms and versions).
fn stable_seed(seed: u64, parts: &[&str]) -> u64 {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for part in parts {
        for byte in part.bytes().chain([0xff]) {
            hash ^= u64::from(byte);
            hash = hash.wrapping_mul(0x0100_0000_01b3);
        }
    }
    let mut z = hash ^ seed.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::benchmark::perturbation::Axis;

    #[test]
    fn the_cases_follow_the_documented_order_and_laws_run_on_their_own_kind() {
        let axes = vec![
            AxisLevels {
                name: Axis::Depth,
                levels: vec![0.1],
            },
            AxisLevels {
                name: Axis::Latency,
                levels: vec![1.0, 2.0],
            },
        ];
        let grid = CaseGrid {
            tasks: vec![(TaskKind::EyeInHand, 2), (TaskKind::Stereo, 1)],
            laws: vec![TaskKind::EyeInHand, TaskKind::Stereo, TaskKind::EyeInHand],
            axes: &axes,
            trials: 2,
            rendered: true,
        };
        let cases = grid.cases();
        // Wrist: 2 variants × 2 laws × (nominal + 3 levels) × 2 trials;
        // stereo: 1 × 1 × (nominal + 2: depth does not apply) × 2.
        assert_eq!(cases.len(), 2 * 2 * 4 * 2 + 3 * 2);
        assert_eq!(cases[0].perturbation, Perturbation::NOMINAL);
        assert_eq!(
            (cases[1].trial, cases[2].perturbation.axis),
            (1, Some(Axis::Depth))
        );
        assert!(
            cases
                .iter()
                .all(|c| grid.laws[c.law] == grid.tasks[c.task].0)
        );
        assert!(
            cases
                .iter()
                .filter(|c| c.task == 1)
                .all(|c| c.perturbation.axis != Some(Axis::Depth))
        );
    }

    #[test]
    fn a_seed_depends_on_every_part_and_on_nothing_else() {
        let seed = stable_seed(1, &["a", "b"]);
        assert_eq!(seed, stable_seed(1, &["a", "b"]));
        assert_ne!(seed, stable_seed(2, &["a", "b"]));
        assert_ne!(seed, stable_seed(1, &["ab", ""]));
        assert_ne!(seed, stable_seed(1, &["b", "a"]));
    }
}
