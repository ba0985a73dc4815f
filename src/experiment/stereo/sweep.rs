//! The sweeps: the rotational one of Section V and the one over errors of
//! the believed camera centres, as lists of cases with stable ids
//! ([`crate::experiment::shard`]) run in parallel.
//!
//! Every case of a sweep uses the same start points, drawn from the seed
//! alone, and the offset sweep's direction pair `d` is the `d`-th pair of
//! one stream from the seed: a case's result depends on the parameters and
//! its id only.

use std::fmt;
use std::str::FromStr;

use nalgebra::{Point3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::case::run_case;
use super::outcome::{Counts, LocalStability, RotationRecord};
use super::plant::PointPlant;
use super::task::StereoSetup;
use crate::camera::CameraError;
use crate::camera::calibration::{
    Miscalibration, MiscalibrationType, MiscalibrationTypeError, believed_rig,
};
use crate::cancel::CancelFlag;
use crate::experiment::Completed;
use crate::experiment::grid::Grid;
use crate::experiment::params::{self, DEFAULT_SEED, ParamError, ParamProblem};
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

impl Default for RotationSweep {
    /// Section V: the four laws, the 21 types, 0° to 30° in steps of 2°,
    /// 1000 start points from seed 1, the default plant, early exit.
    fn default() -> Self {
        Self {
            laws: KimLaw::ALL.to_vec(),
            types: MiscalibrationType::representatives(),
            angles_deg: Self::DEFAULT_ANGLES_DEG.values(),
            points: Self::DEFAULT_POINTS,
            seed: DEFAULT_SEED,
            plant: PointPlant::DEFAULT,
            early_exit: true,
        }
    }
}

impl RotationSweep {
    /// The sweep's name in a journal.
    pub const NAME: &str = "stereo";

    /// Start points per case by default (the stereo sweeps').
    pub const DEFAULT_POINTS: usize = 1000;
    /// The most start points per case (the stereo sweeps').
    pub const MAX_POINTS: usize = 1_000_000;
    /// The rotation angles by default, degrees.
    pub const DEFAULT_ANGLES_DEG: Grid = Grid {
        start: 0.0,
        stop: 30.0,
        step: 2.0,
    };
    /// The bound the rotation angles stay below, degrees (from 0).
    pub const MAX_ANGLE_DEG: f64 = 90.0;
    /// The most rotation angles.
    pub const MAX_ANGLES: usize = 1000;

    /// `points` when it is from 1 to [`RotationSweep::MAX_POINTS`]; else
    /// the error of parameter `points`.
    pub fn check_points(points: usize) -> Result<usize, ParamError> {
        params::count("points", points, 1, Self::MAX_POINTS)
    }

    /// An error (parameter `laws`) unless there is a law and none is given
    /// twice.
    pub fn check_laws(laws: &[KimLaw]) -> Result<(), ParamError> {
        params::list("laws", laws, ("law", "laws"), usize::MAX)?;
        params::distinct("laws", laws)
    }

    /// An error (parameter `types`) unless there is a type and none is
    /// given twice.
    pub fn check_types(types: &[MiscalibrationType]) -> Result<(), ParamError> {
        params::list("types", types, ("type", "types"), usize::MAX)?;
        params::distinct("types", types)
    }

    /// An error (parameter `angles`) unless there are from 1 to
    /// [`RotationSweep::MAX_ANGLES`] angles, each from 0 up to (not
    /// including) [`RotationSweep::MAX_ANGLE_DEG`] degrees.
    pub fn check_angles(angles_deg: &[f64]) -> Result<(), ParamError> {
        params::list("angles", angles_deg, ("angle", "angles"), Self::MAX_ANGLES)?;
        match angles_deg
            .iter()
            .find(|angle| !(angle.is_finite() && (0.0..Self::MAX_ANGLE_DEG).contains(*angle)))
        {
            Some(angle) => Err(ParamError::item(
                "angles",
                angle,
                ParamProblem::OutsideOpen {
                    min: 0.0,
                    max: Self::MAX_ANGLE_DEG,
                    unit: " degrees",
                },
            )),
            None => Ok(()),
        }
    }

    /// An error naming the first parameter out of its bounds: the plant's
    /// ([`PointPlant::validate`]), then the laws, types, angles and start
    /// points.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.plant.validate()?;
        Self::check_laws(&self.laws)?;
        Self::check_types(&self.types)?;
        Self::check_angles(&self.angles_deg)?;
        Self::check_points(self.points)?;
        Ok(())
    }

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
    ) -> Result<RotationRecord, SweepError> {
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
    pub fn row(&self, id: usize, result: &RotationRecord) -> RotationRow {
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
        shard: ShardRun<RotationRecord>,
        on_case_done: &(dyn Fn() + Sync),
        cancel: &CancelFlag,
    ) -> Result<Completed<(usize, RotationRecord)>, SweepError> {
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

impl Default for RotationParams {
    fn default() -> Self {
        Self {
            sweep: RotationSweep::default(),
            focal_px: Self::DEFAULT_FOCAL_PX,
        }
    }
}

impl RotationParams {
    /// The focal length of both cameras by default, px (the results do not
    /// depend on it: the gains are normalised).
    pub const DEFAULT_FOCAL_PX: f64 = 800.0;
    /// The shortest focal length, px.
    pub const MIN_FOCAL_PX: f64 = 1.0;
    /// The longest focal length, px.
    pub const MAX_FOCAL_PX: f64 = 1e5;

    /// `focal_px` when it is from [`RotationParams::MIN_FOCAL_PX`] to
    /// [`RotationParams::MAX_FOCAL_PX`]; else the error of parameter
    /// `focal` (the stereo sweeps').
    pub fn check_focal(focal_px: f64) -> Result<f64, ParamError> {
        if focal_px.is_finite() && (Self::MIN_FOCAL_PX..=Self::MAX_FOCAL_PX).contains(&focal_px) {
            Ok(focal_px)
        } else {
            Err(ParamError::value(
                "focal",
                focal_px,
                ParamProblem::Number {
                    min: Self::MIN_FOCAL_PX,
                    max: Self::MAX_FOCAL_PX,
                    unit: " px",
                    why: "",
                },
            ))
        }
    }

    /// An error naming the first parameter out of its bounds
    /// ([`RotationSweep::validate`], then the focal length).
    pub fn validate(&self) -> Result<(), ParamError> {
        self.sweep.validate()?;
        Self::check_focal(self.focal_px)?;
        Ok(())
    }
}

/// One entry of a sweep's list of miscalibration types: a type, or a name
/// for a set of them (`all`, `representatives`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TypeChoice {
    /// `all`: the 36 pairs.
    All,
    /// `representatives`: the 21 mirror-distinct types.
    Representatives,
    /// One type, `AXIS1/AXIS2`.
    One(MiscalibrationType),
}

impl FromStr for TypeChoice {
    type Err = MiscalibrationTypeError;
    fn from_str(text: &str) -> Result<Self, MiscalibrationTypeError> {
        match text {
            "all" => Ok(TypeChoice::All),
            "representatives" => Ok(TypeChoice::Representatives),
            _ => text.parse().map(TypeChoice::One),
        }
    }
}

impl fmt::Display for TypeChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TypeChoice::All => f.write_str("all"),
            TypeChoice::Representatives => f.write_str("representatives"),
            TypeChoice::One(kind) => fmt::Display::fmt(kind, f),
        }
    }
}

impl TypeChoice {
    /// The types `choices` name: the 36 pairs when one of them is `all`,
    /// else the 21 representatives when one is `representatives`, else the
    /// types listed; an error (parameter `types`) when none is given or
    /// one twice.
    pub fn types(choices: &[TypeChoice]) -> Result<Vec<MiscalibrationType>, ParamError> {
        params::list("types", choices, ("type", "types"), usize::MAX)?;
        params::distinct("types", choices)?;
        Ok(if choices.contains(&TypeChoice::All) {
            MiscalibrationType::all()
        } else if choices.contains(&TypeChoice::Representatives) {
            MiscalibrationType::representatives()
        } else {
            choices
                .iter()
                .filter_map(|choice| match choice {
                    TypeChoice::One(kind) => Some(*kind),
                    _ => None,
                })
                .collect()
        })
    }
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

impl Default for OffsetSweep {
    /// The four laws, offsets of 0 to 20 cm in steps of 2 cm, 8 direction
    /// pairs, 1000 start points from seed 1, the default plant, early exit.
    fn default() -> Self {
        Self {
            laws: KimLaw::ALL.to_vec(),
            offsets_cm: Self::DEFAULT_OFFSETS_CM.values(),
            directions: Self::DEFAULT_DIRECTIONS,
            points: RotationSweep::DEFAULT_POINTS,
            seed: DEFAULT_SEED,
            plant: PointPlant::DEFAULT,
            early_exit: true,
        }
    }
}

impl OffsetSweep {
    /// The sweep's name in a journal.
    pub const NAME: &str = "stereo-offset";

    /// The offsets by default, cm.
    pub const DEFAULT_OFFSETS_CM: Grid = Grid {
        start: 0.0,
        stop: 20.0,
        step: 2.0,
    };
    /// The largest offset, cm (from 0).
    pub const MAX_OFFSET_CM: f64 = 100.0;
    /// The most offsets.
    pub const MAX_OFFSETS: usize = 1000;
    /// Direction pairs per offset by default.
    pub const DEFAULT_DIRECTIONS: usize = 8;
    /// The most direction pairs per offset.
    pub const MAX_DIRECTIONS: usize = 1000;

    /// An error (parameter `offsets`) unless there are from 1 to
    /// [`OffsetSweep::MAX_OFFSETS`] offsets, each from 0 to
    /// [`OffsetSweep::MAX_OFFSET_CM`] cm.
    pub fn check_offsets(offsets_cm: &[f64]) -> Result<(), ParamError> {
        params::list(
            "offsets",
            offsets_cm,
            ("offset", "offsets"),
            Self::MAX_OFFSETS,
        )?;
        match offsets_cm
            .iter()
            .find(|offset| !(offset.is_finite() && (0.0..=Self::MAX_OFFSET_CM).contains(*offset)))
        {
            Some(offset) => Err(ParamError::item(
                "offsets",
                offset,
                ParamProblem::Outside {
                    min: 0.0,
                    max: Self::MAX_OFFSET_CM,
                    unit: " cm",
                },
            )),
            None => Ok(()),
        }
    }

    /// `directions` when it is from 1 to [`OffsetSweep::MAX_DIRECTIONS`];
    /// else the error of parameter `directions`.
    pub fn check_directions(directions: usize) -> Result<usize, ParamError> {
        params::count("directions", directions, 1, Self::MAX_DIRECTIONS)
    }

    /// An error naming the first parameter out of its bounds: the plant's
    /// ([`PointPlant::validate`]), then the laws, offsets, direction pairs
    /// and start points.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.plant.validate()?;
        RotationSweep::check_laws(&self.laws)?;
        Self::check_offsets(&self.offsets_cm)?;
        Self::check_directions(self.directions)?;
        RotationSweep::check_points(self.points)?;
        Ok(())
    }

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

impl Default for OffsetParams {
    fn default() -> Self {
        Self {
            sweep: OffsetSweep::default(),
            focal_px: RotationParams::DEFAULT_FOCAL_PX,
        }
    }
}

impl OffsetParams {
    /// An error naming the first parameter out of its bounds
    /// ([`OffsetSweep::validate`], then the focal length as
    /// [`RotationParams::check_focal`] checks it).
    pub fn validate(&self) -> Result<(), ParamError> {
        self.sweep.validate()?;
        RotationParams::check_focal(self.focal_px)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_section_v_and_valid() {
        let params = RotationParams::default();
        assert!(params.validate().is_ok());
        assert_eq!(params.sweep.angles_deg.len(), 16);
        assert_eq!(params.sweep.angles_deg[15], 30.0);
        assert_eq!(params.sweep.types.len(), 21);
        let offsets = OffsetParams::default();
        assert!(offsets.validate().is_ok());
        assert_eq!(offsets.sweep.offsets_cm.len(), 11);
    }

    #[test]
    fn rotation_params_are_bounded_naming_the_parameter() {
        let named = |params: RotationParams| params.validate().unwrap_err().param;
        let with = |edit: fn(&mut RotationSweep)| {
            let mut params = RotationParams::default();
            edit(&mut params.sweep);
            params
        };
        assert_eq!(named(with(|s| s.points = 0)), "points");
        assert_eq!(named(with(|s| s.points = 1_000_001)), "points");
        assert_eq!(named(with(|s| s.laws.clear())), "laws");
        assert_eq!(
            named(with(|s| s.laws = vec![KimLaw::LocalNewton; 2])),
            "laws"
        );
        assert_eq!(named(with(|s| s.types.clear())), "types");
        assert_eq!(named(with(|s| s.angles_deg = vec![90.0])), "angles");
        assert_eq!(named(with(|s| s.angles_deg = vec![-1.0])), "angles");
        assert_eq!(named(with(|s| s.angles_deg = vec![f64::NAN])), "angles");
        assert_eq!(named(with(|s| s.angles_deg = vec![1.0; 1001])), "angles");
        assert_eq!(named(with(|s| s.angles_deg.clear())), "angles");
        assert_eq!(named(with(|s| s.plant.dt_s = 0.5)), "dt");
        assert!(with(|s| s.angles_deg = vec![89.9]).validate().is_ok());
        let focal = RotationParams {
            focal_px: 1e12,
            ..RotationParams::default()
        };
        let error = focal.validate().unwrap_err();
        assert_eq!(error.param, "focal");
        assert_eq!(
            error.problem.to_string(),
            "not a number from 1 to 100000 px"
        );
        let angles = RotationSweep::check_angles(&[0.0, 95.0]).unwrap_err();
        assert_eq!(angles.to_string(), "angles: 95 is outside [0, 90) degrees");
    }

    #[test]
    fn offset_params_are_bounded_naming_the_parameter() {
        let named = |edit: fn(&mut OffsetSweep)| {
            let mut params = OffsetParams::default();
            edit(&mut params.sweep);
            params.validate().unwrap_err().param
        };
        assert_eq!(named(|s| s.offsets_cm = vec![100.5]), "offsets");
        assert_eq!(named(|s| s.offsets_cm = vec![-0.5]), "offsets");
        assert_eq!(named(|s| s.offsets_cm = vec![1.0; 1001]), "offsets");
        assert_eq!(named(|s| s.directions = 0), "directions");
        assert_eq!(named(|s| s.directions = 1001), "directions");
        assert_eq!(named(|s| s.points = 0), "points");
        assert_eq!(named(|s| s.laws.clear()), "laws");
        assert_eq!(named(|s| s.plant.t_max_s = 0.0), "t_max");
        assert!(OffsetSweep::check_offsets(&[0.0, 100.0]).is_ok());
    }

    #[test]
    fn type_choices_name_sets_of_types_each_once() {
        let choices = |text: &str| -> Vec<TypeChoice> {
            text.split(',').map(|t| t.parse().unwrap()).collect()
        };
        assert_eq!(TypeChoice::types(&choices("all")).unwrap().len(), 36);
        assert_eq!(
            TypeChoice::types(&choices("-y/+y,representatives"))
                .unwrap()
                .len(),
            21
        );
        assert_eq!(
            TypeChoice::types(&choices("-y/+y,+x/-y")).unwrap(),
            vec![
                MiscalibrationType::OUTWARD,
                "+x/-y".parse::<MiscalibrationType>().unwrap()
            ]
        );
        let twice = TypeChoice::types(&choices("all,all")).unwrap_err();
        assert_eq!(twice.to_string(), "types: 'all' is given twice");
        assert_eq!(
            TypeChoice::types(&[]).unwrap_err().to_string(),
            "types: no type given"
        );
        assert!("+x/+w".parse::<TypeChoice>().is_err());
        assert_eq!(choices("-y/+y")[0].to_string(), "-y/+y");
    }
}
