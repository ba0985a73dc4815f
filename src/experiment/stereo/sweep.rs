//! The sweeps: the rotational one of Section V and the one over errors of
//! the believed camera centres, as lists of cases with stable ids
//! ([`crate::experiment::shard`]) run in parallel.
//!
//! Every case of a sweep uses the same start points, drawn from the seed
//! alone, and the offset sweep's direction pair `d` is the `d`-th pair of
//! one stream from the seed: a case's result depends on the parameters and
//! its id only.

use nalgebra::{Point3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::case::run_case;
use super::outcome::{CaseResult, Counts, LocalStability};
use super::plant::PointPlant;
use super::task::StereoSetup;
use crate::camera::CameraError;
use crate::camera::calibration::{Miscalibration, MiscalibrationType, believed_rig};
use crate::cancel::CancelFlag;
use crate::experiment::Completed;
use crate::experiment::shard::{JournalError, ShardRun};
use crate::servo::kim::{KimLaw, KimSetupError};

/// The rotational sweep of Section V. Case `id` is law × type × angle,
/// the angle innermost: `id = (law · types + type) · angles + angle`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotationSweep {
    /// Laws to compare.
    pub laws: Vec<KimLaw>,
    /// Miscalibration types.
    pub types: Vec<MiscalibrationType>,
    /// Rotation angles, degrees.
    pub angles_deg: Vec<f64>,
    /// Start points per case.
    pub points: usize,
    /// Seed of the start points (the same points for every case).
    pub seed: u64,
    /// The plant.
    pub plant: PointPlant,
    /// Count certified trajectories as converged early (module docs).
    pub early_exit: bool,
}

/// One row of `results.csv`.
#[derive(Clone, Debug)]
pub struct RotationRow {
    /// The law.
    pub law: KimLaw,
    /// The type, e.g. `+x/-y`.
    pub miscalibration: MiscalibrationType,
    /// The angle, degrees.
    pub angle_deg: f64,
    /// The result.
    pub counts: Counts,
    /// The stability of the loop at the target.
    pub stability: LocalStability,
}

/// Why a sweep could not run.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A believed camera could not be built.
    #[error("calibration error gives an invalid camera: {0}")]
    Camera(#[from] CameraError),
    /// A controller could not be built.
    #[error("law {law} cannot be set up for {case}: {source}")]
    Setup {
        /// The law.
        law: KimLaw,
        /// The case, in words.
        case: String,
        /// Why.
        source: KimSetupError,
    },
    /// The journal could not be written.
    #[error(transparent)]
    Journal(#[from] JournalError),
}

/// Runs `run` on every case id `0..count` in parallel; cases not started
/// once `cancel` is set are left out.
fn run_all<R: Send>(
    count: usize,
    cancel: &CancelFlag,
    run: impl Fn(usize) -> Result<R, SweepError> + Sync,
) -> Result<Completed<(usize, R)>, SweepError> {
    let rows: Vec<Option<(usize, R)>> = (0..count)
        .into_par_iter()
        .map(|id| {
            if cancel.is_cancelled() {
                return Ok(None);
            }
            run(id).map(|r| Some((id, r)))
        })
        .collect::<Result<_, SweepError>>()?;
    Ok(Completed::from_options(rows))
}

impl RotationSweep {
    /// The sweep's name in a journal.
    pub const NAME: &str = "stereo";

    /// The number of cases (law × type × angle); `on_case_done` is called
    /// once per case.
    pub fn case_count(&self) -> usize {
        self.laws.len() * self.types.len() * self.angles_deg.len()
    }

    /// The law, type and angle of case `id`.
    pub fn case(&self, id: usize) -> (KimLaw, MiscalibrationType, f64) {
        let angles = self.angles_deg.len();
        let types = self.types.len();
        (
            self.laws[id / (angles * types)],
            self.types[id / angles % types],
            self.angles_deg[id % angles],
        )
    }

    /// The start points of every case.
    pub fn starts(&self, task: &StereoSetup) -> Vec<Point3<f64>> {
        task.sample_starts(self.points, self.seed)
    }

    /// Runs case `id` from `starts` ([`RotationSweep::starts`]).
    pub fn run_one(
        &self,
        task: &StereoSetup,
        starts: &[Point3<f64>],
        id: usize,
    ) -> Result<CaseResult, SweepError> {
        let (law, miscalibration, angle_deg) = self.case(id);
        let errors = miscalibration.miscalibrations(angle_deg.to_radians());
        let believed = believed_rig(&task.rig, &errors)?;
        run_case(task, law, believed, &self.plant, starts, self.early_exit).map_err(|source| {
            SweepError::Setup {
                law,
                case: format!("type {miscalibration} at {angle_deg}°"),
                source,
            }
        })
    }

    /// The table row of case `id`.
    pub fn row(&self, id: usize, result: &CaseResult) -> RotationRow {
        let (law, miscalibration, angle_deg) = self.case(id);
        RotationRow {
            law,
            miscalibration,
            angle_deg,
            counts: result.counts,
            stability: result.stability,
        }
    }

    /// Runs every case in parallel over all cores; cases not started when
    /// `cancel` is set are left out (see [`Completed`]).
    pub fn run(
        &self,
        task: &StereoSetup,
        on_case_done: &(dyn Fn() + Sync),
        cancel: &CancelFlag,
    ) -> Result<Completed<RotationRow>, SweepError> {
        let starts = self.starts(task);
        let done = run_all(self.case_count(), cancel, |id| {
            let result = self.run_one(task, &starts, id)?;
            on_case_done();
            Ok(result)
        })?;
        Ok(Completed {
            rows: done.rows.iter().map(|(id, r)| self.row(*id, r)).collect(),
            skipped: done.skipped,
        })
    }

    /// Runs a shard's pending cases in parallel, each appended to its
    /// journal as it finishes; returns every case of the shard done so far
    /// (resumed ones included), in id order.
    pub fn run_shard(
        &self,
        task: &StereoSetup,
        shard: ShardRun<CaseResult>,
        on_case_done: &(dyn Fn() + Sync),
        cancel: &CancelFlag,
    ) -> Result<Completed<(usize, CaseResult)>, SweepError> {
        let starts = self.starts(task);
        shard.run(true, cancel, |id| {
            let result = self.run_one(task, &starts, id)?;
            on_case_done();
            Ok(result)
        })
    }
}

/// A rotation sweep's parameters: the sweep and the focal length of its
/// rig ([`StereoSetup::kim_section_v`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotationParams {
    /// The sweep.
    pub sweep: RotationSweep,
    /// Focal length of both cameras, px.
    pub focal_px: f64,
}

/// The sweep over errors of the believed camera CENTRES: at each offset
/// magnitude, `directions` random pairs of directions (one per camera).
/// Case `id` is law × offset × direction pair, the pair innermost.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OffsetSweep {
    /// Laws to compare.
    pub laws: Vec<KimLaw>,
    /// Offset magnitudes, centimetres.
    pub offsets_cm: Vec<f64>,
    /// Random direction pairs per magnitude.
    pub directions: usize,
    /// Start points per case.
    pub points: usize,
    /// Seed of the start points and of the directions.
    pub seed: u64,
    /// The plant.
    pub plant: PointPlant,
    /// Count certified trajectories as converged early.
    pub early_exit: bool,
}

/// One row of `offset_results.csv`: a law at one offset magnitude, summed
/// over the direction pairs.
#[derive(Clone, Debug)]
pub struct OffsetRow {
    /// The law.
    pub law: KimLaw,
    /// The offset of each believed centre, cm.
    pub offset_cm: f64,
    /// The result, over all direction pairs.
    pub counts: Counts,
}

impl OffsetSweep {
    /// The sweep's name in a journal.
    pub const NAME: &str = "stereo-offset";

    /// The number of cases (law × offset × direction pair).
    pub fn case_count(&self) -> usize {
        self.laws.len() * self.offsets_cm.len() * self.directions
    }

    /// The law, offset and direction pair index of case `id`.
    pub fn case(&self, id: usize) -> (KimLaw, f64, usize) {
        let per_law = self.offsets_cm.len() * self.directions;
        (
            self.laws[id / per_law],
            self.offsets_cm[id / self.directions % self.offsets_cm.len()],
            id % self.directions,
        )
    }

    /// The unit direction pairs, from the seed (pair `d` is the same for
    /// any number of pairs).
    pub fn direction_pairs(&self) -> Vec<[Vector3<f64>; 2]> {
        let mut rng = Pcg64Mcg::seed_from_u64(self.seed ^ 0x0ff5e7);
        let mut unit = || loop {
            let v = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            let norm = v.norm();
            if norm > 1e-3 && norm <= 1.0 {
                return v / norm;
            }
        };
        (0..self.directions).map(|_| [unit(), unit()]).collect()
    }

    /// Runs case `id` from `starts`, with the pairs of
    /// [`OffsetSweep::direction_pairs`].
    pub fn run_one(
        &self,
        task: &StereoSetup,
        starts: &[Point3<f64>],
        pairs: &[[Vector3<f64>; 2]],
        id: usize,
    ) -> Result<Counts, SweepError> {
        let (law, offset_cm, pair) = self.case(id);
        let errors = pairs[pair].map(|direction| Miscalibration::Translation {
            offset_in_world_m: (direction * offset_cm / 100.0).into(),
        });
        let believed = believed_rig(&task.rig, &errors)?;
        let result = run_case(task, law, believed, &self.plant, starts, self.early_exit).map_err(
            |source| SweepError::Setup {
                law,
                case: format!("centre offsets of {offset_cm} cm"),
                source,
            },
        )?;
        Ok(result.counts)
    }

    /// The table rows of the cases done: per law and offset, the counts
    /// summed over the direction pairs that ran, in law × offset order.
    pub fn rows(&self, done: &[(usize, Counts)]) -> Vec<OffsetRow> {
        let mut rows: Vec<OffsetRow> = Vec::new();
        for (id, counts) in done {
            let (law, offset_cm, _) = self.case(*id);
            match rows
                .iter_mut()
                .find(|row| row.law == law && row.offset_cm == offset_cm)
            {
                Some(row) => row.counts += *counts,
                None => rows.push(OffsetRow {
                    law,
                    offset_cm,
                    counts: *counts,
                }),
            }
        }
        rows
    }

    /// Runs every case in parallel over all cores; cases not started when
    /// `cancel` is set are left out.
    pub fn run(
        &self,
        task: &StereoSetup,
        on_case_done: &(dyn Fn() + Sync),
        cancel: &CancelFlag,
    ) -> Result<Completed<OffsetRow>, SweepError> {
        let starts = task.sample_starts(self.points, self.seed);
        let pairs = self.direction_pairs();
        let done = run_all(self.case_count(), cancel, |id| {
            let counts = self.run_one(task, &starts, &pairs, id)?;
            on_case_done();
            Ok(counts)
        })?;
        Ok(Completed {
            rows: self.rows(&done.rows),
            skipped: done.skipped,
        })
    }

    /// Runs a shard's pending cases in parallel, each appended to its
    /// journal as it finishes; returns every case of the shard done so far.
    pub fn run_shard(
        &self,
        task: &StereoSetup,
        shard: ShardRun<Counts>,
        on_case_done: &(dyn Fn() + Sync),
        cancel: &CancelFlag,
    ) -> Result<Completed<(usize, Counts)>, SweepError> {
        let starts = task.sample_starts(self.points, self.seed);
        let pairs = self.direction_pairs();
        shard.run(true, cancel, |id| {
            let counts = self.run_one(task, &starts, &pairs, id)?;
            on_case_done();
            Ok(counts)
        })
    }
}

/// An offset sweep's parameters: the sweep and the focal length of its rig.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OffsetParams {
    /// The sweep.
    pub sweep: OffsetSweep,
    /// Focal length of both cameras, px.
    pub focal_px: f64,
}
