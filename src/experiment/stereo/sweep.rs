//! The sweeps: the rotational one of Section V and the one over errors of
//! the believed camera centres, as lists of cases run in parallel.

use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;

use super::case::run_case;
use super::outcome::{Counts, LocalStability};
use super::plant::PointPlant;
use super::task::StereoSetup;
use crate::camera::CameraError;
use crate::camera::calibration::{Miscalibration, MiscalibrationType, believed_rig};
use crate::cancel::CancelFlag;
use crate::experiment::Completed;
use crate::servo::kim::{KimLaw, KimSetupError};

/// The rotational sweep of Section V.
#[derive(Clone, Debug)]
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
}

impl RotationSweep {
    /// The number of cases (law × type × angle); `on_case_done` is called
    /// once per case.
    pub fn case_count(&self) -> usize {
        self.laws.len() * self.types.len() * self.angles_deg.len()
    }

    /// Runs every case in parallel over all cores; cases not started when
    /// `cancel` is set are left out (see [`Completed`]).
    pub fn run(
        &self,
        task: &StereoSetup,
        on_case_done: &(dyn Fn() + Sync),
        cancel: &CancelFlag,
    ) -> Result<Completed<RotationRow>, SweepError> {
        let starts = task.sample_starts(self.points, self.seed);
        let cases: Vec<(KimLaw, MiscalibrationType, f64)> = self
            .laws
            .iter()
            .flat_map(|&law| {
                self.types.iter().flat_map(move |&miscalibration| {
                    self.angles_deg
                        .iter()
                        .map(move |&angle_deg| (law, miscalibration, angle_deg))
                })
            })
            .collect();
        let rows: Vec<Option<RotationRow>> = cases
            .par_iter()
            .map(|&(law, miscalibration, angle_deg)| {
                if cancel.is_cancelled() {
                    return Ok(None);
                }
                let errors = miscalibration.miscalibrations(angle_deg.to_radians());
                let believed = believed_rig(&task.rig, &errors)?;
                let result = run_case(task, law, believed, &self.plant, &starts, self.early_exit)
                    .map_err(|source| SweepError::Setup {
                    law,
                    case: format!("type {miscalibration} at {angle_deg}°"),
                    source,
                })?;
                on_case_done();
                Ok(Some(RotationRow {
                    law,
                    miscalibration,
                    angle_deg,
                    counts: result.counts,
                    stability: result.stability,
                }))
            })
            .collect::<Result<_, SweepError>>()?;
        Ok(Completed::from_options(rows))
    }
}

/// The sweep over errors of the believed camera CENTRES: at each offset
/// magnitude, `directions` random pairs of directions (one per camera).
#[derive(Clone, Debug)]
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
    /// The number of cases (law × offset × direction pair).
    pub fn case_count(&self) -> usize {
        self.laws.len() * self.offsets_cm.len() * self.directions
    }

    /// The unit direction pairs, from the seed.
    fn direction_pairs(&self) -> Vec<[Vector3<f64>; 2]> {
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
        let cases: Vec<(KimLaw, f64, [Vector3<f64>; 2])> = self
            .laws
            .iter()
            .flat_map(|&law| {
                let pairs = &pairs;
                self.offsets_cm.iter().flat_map(move |&offset_cm| {
                    pairs.iter().map(move |pair| (law, offset_cm, *pair))
                })
            })
            .collect();
        let per_case: Vec<Option<(KimLaw, f64, Counts)>> = cases
            .par_iter()
            .map(|&(law, offset_cm, directions)| {
                if cancel.is_cancelled() {
                    return Ok(None);
                }
                let errors = directions.map(|direction| Miscalibration::Translation {
                    offset_in_world_m: (direction * offset_cm / 100.0).into(),
                });
                let believed = believed_rig(&task.rig, &errors)?;
                let result = run_case(task, law, believed, &self.plant, &starts, self.early_exit)
                    .map_err(|source| SweepError::Setup {
                    law,
                    case: format!("centre offsets of {offset_cm} cm"),
                    source,
                })?;
                on_case_done();
                Ok(Some((law, offset_cm, result.counts)))
            })
            .collect::<Result<_, SweepError>>()?;
        let done = Completed::from_options(per_case);
        let mut rows: Vec<OffsetRow> = Vec::new();
        for (law, offset_cm, counts) in done.rows {
            match rows
                .iter_mut()
                .find(|row| row.law == law && row.offset_cm == offset_cm)
            {
                Some(row) => row.counts += counts,
                None => rows.push(OffsetRow {
                    law,
                    offset_cm,
                    counts,
                }),
            }
        }
        Ok(Completed {
            rows,
            skipped: done.skipped,
        })
    }
}
