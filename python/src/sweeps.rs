//! The papers' sweeps from Python, as dicts of columns (numpy arrays for
//! numbers, lists for names): what `servocell sweep` computes, without the
//! report files.

use std::path::PathBuf;
use std::time::Instant;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use servocell::camera::calibration::MiscalibrationType;
use servocell::cancel::CancelFlag;
use servocell::experiment::Completed;
use servocell::experiment::eye_in_hand::{
    EyeInHandScene, EyeInHandSweep, EyeInHandSweepParams, PosePlant,
};
use servocell::experiment::params::{DEFAULT_SEED, ParamError};
use servocell::experiment::physics_sweep::PhysicsSweep;
use servocell::experiment::stereo::Counts;
use servocell::experiment::stereo::{
    OffsetParams, OffsetSweep, PointPlant, RotationParams, RotationSweep, StereoOutcome,
    StereoSetup, TypeChoice,
};
use servocell::servo::classic::IbvsDepth;
use servocell::servo::kim::KimLaw;
use servocell::servo::malis::MotionEstimate;
use servocell::servo::{EyeInHandLaw, EyeInHandSettings};

use crate::convert;
use crate::errors::other;
use crate::work::{Pending, interruptible, renderer};

fn parse<T: std::str::FromStr<Err: std::fmt::Display>>(
    what: &str,
    items: &[String],
) -> PyResult<Vec<T>> {
    items
        .iter()
        .map(|s| {
            s.parse::<T>()
                .map_err(|e| PyValueError::new_err(format!("{what} {s:?}: {e}")))
        })
        .collect()
}

/// The laws named, `default` when none is given (an empty list is the
/// library's error, [`RotationSweep::check_laws`]).
fn kim_laws(laws: Option<Vec<String>>, default: Vec<KimLaw>) -> PyResult<Vec<KimLaw>> {
    match laws {
        None => Ok(default),
        Some(laws) => parse("law", &laws),
    }
}

/// The types named ([`TypeChoice::types`]: "AXIS1/AXIS2", "all",
/// "representatives"), `default` when none is given.
fn types(
    types: Option<Vec<String>>,
    default: Vec<MiscalibrationType>,
) -> PyResult<Vec<MiscalibrationType>> {
    match types {
        None => Ok(default),
        Some(names) => {
            TypeChoice::types(&parse::<TypeChoice>("type", &names)?).map_err(param_error)
        }
    }
}

/// A library parameter as its keyword here: the library's name, with the
/// unit the keyword carries where it has one.
fn keyword(param: &'static str) -> String {
    match param {
        "angles" => "angles_deg",
        "offsets" => "offsets_cm",
        "focal" => "focal_px",
        other => other,
    }
    .to_owned()
}

/// A parameter out of its bounds (the library's one check) as a
/// ValueError naming the keyword: `dt = 0.5: not a number from ...`.
fn param_error(error: ParamError) -> PyErr {
    PyValueError::new_err(error.message_with(keyword))
}

/// The plant of the stereo sweeps' keywords (checked with the sweep).
fn plant(dt: f64, t_max: f64, vmax: Option<f64>) -> PointPlant {
    PointPlant {
        dt_s: dt,
        t_max_s: t_max,
        vmax_m_s: vmax,
    }
}

/// A sweep run with the GIL released and Ctrl-C polled: `work` gets the
/// flag to poll; returns its result and the wall time.
fn run_sweep<R: Send>(
    py: Python<'_>,
    work: impl FnOnce(&CancelFlag) -> PyResult<Completed<R>> + Send,
) -> PyResult<(Completed<R>, f64)> {
    let pending = Pending::default();
    let cancel = pending.cancel.clone();
    let started = Instant::now();
    let done = interruptible(py, &pending, || work(&cancel))?;
    Ok((done, started.elapsed().as_secs_f64()))
}

/// A sweep's result as a dict of columns, one entry per row.
struct Columns<'py, 'r, R> {
    py: Python<'py>,
    dict: Bound<'py, PyDict>,
    rows: &'r [R],
}

impl<'py, 'r, R> Columns<'py, 'r, R> {
    fn new(py: Python<'py>, rows: &'r [R]) -> Self {
        Self {
            py,
            dict: PyDict::new(py),
            rows,
        }
    }

    /// A list of names.
    fn names<T: std::fmt::Display>(self, key: &str, of: impl Fn(&R) -> T) -> PyResult<Self> {
        let names = PyList::new(self.py, self.rows.iter().map(|r| of(r).to_string()))?;
        self.dict.set_item(key, names)?;
        Ok(self)
    }

    /// A float array.
    fn floats(self, key: &str, of: impl Fn(&R) -> f64) -> PyResult<Self> {
        let values: Vec<f64> = self.rows.iter().map(of).collect();
        self.dict.set_item(key, convert::vector(self.py, &values))?;
        Ok(self)
    }

    /// An integer array.
    fn ints(self, key: &str, of: impl Fn(&R) -> usize) -> PyResult<Self> {
        let values: Vec<i64> = self.rows.iter().map(|r| of(r) as i64).collect();
        self.dict
            .set_item(key, numpy::PyArray1::from_vec(self.py, values))?;
        Ok(self)
    }

    /// A bool array.
    fn bools(self, key: &str, of: impl Fn(&R) -> bool) -> PyResult<Self> {
        let values: Vec<bool> = self.rows.iter().map(of).collect();
        self.dict
            .set_item(key, numpy::PyArray1::from_vec(self.py, values))?;
        Ok(self)
    }

    /// Kim's counts: `converged`, `left_view`, `halted`, `diverged`,
    /// `total` and `percent`, or only `converged`, `total` and `percent`.
    fn kim_counts(self, of: impl Fn(&R) -> &Counts, every_outcome: bool) -> PyResult<Self> {
        let mut columns = self.ints("converged", |r| of(r).converged)?;
        if every_outcome {
            columns = columns
                .ints("left_view", |r| of(r).left_view)?
                .ints("halted", |r| of(r).halted)?
                .ints("diverged", |r| of(r).diverged)?;
        }
        columns
            .ints("total", |r| of(r).total)?
            .floats("percent", |r| of(r).percent())
    }

    /// The dict, with `wall_time_s`, `skipped` and `interrupted`.
    fn finish(self, wall_time_s: f64, skipped: usize) -> PyResult<Bound<'py, PyDict>> {
        self.dict.set_item("wall_time_s", wall_time_s)?;
        self.dict.set_item("skipped", skipped)?;
        self.dict.set_item("interrupted", skipped > 0)?;
        Ok(self.dict)
    }
}

/// Kim's Section V (`servocell sweep stereo`, kinematic): the laws under
/// rotations of the believed cameras about their own axes, `points` start
/// points per case, RK4 at `dt` for `t_max` s.
///
/// `laws`: any of global-newton, global-gradient, local-newton,
/// local-gradient (all four by default); `types`: "AXIS1/AXIS2" strings
/// such as "-y/+y", "all" for the 36 pairs or "representatives" for the 21
/// mirror-distinct types (the default); `angles_deg`: the rotation angles
/// (0, 2, ..., 30 by default). The defaults and bounds are `servocell
/// sweep stereo`'s, from the same library check
/// (`RotationParams::validate`). Returns one entry per (law, type, angle):
/// `law`, `type` (lists), `angle_deg`, `converged`, `left_view`, `halted`,
/// `diverged`, `total`, `percent` (arrays), `stable_continuous`, `stable_integrated`
/// (bool arrays: the local stability at the target), and `wall_time_s`,
/// `skipped`, `interrupted`. Ctrl-C stops it after the cases under way and
/// raises KeyboardInterrupt.
#[pyfunction]
#[pyo3(signature = (*, points=RotationSweep::DEFAULT_POINTS as i128, laws=None, types=None, angles_deg=None, seed=DEFAULT_SEED as i128, dt=PointPlant::DEFAULT.dt_s, t_max=PointPlant::DEFAULT.t_max_s, vmax=None, focal_px=RotationParams::DEFAULT_FOCAL_PX, early_exit=true))]
#[allow(clippy::too_many_arguments)]
pub fn sweep_stereo<'py>(
    py: Python<'py>,
    points: i128,
    laws: Option<Vec<String>>,
    types: Option<Vec<String>>,
    angles_deg: Option<Vec<f64>>,
    seed: i128,
    dt: f64,
    t_max: f64,
    vmax: Option<f64>,
    focal_px: f64,
    early_exit: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let points = convert::count(points, "points")? as usize;
    let seed = convert::count(seed, "seed")?;
    let defaults = RotationSweep::default();
    let params = RotationParams {
        sweep: RotationSweep {
            laws: kim_laws(laws, defaults.laws)?,
            types: self::types(types, defaults.types)?,
            angles_deg: angles_deg.unwrap_or(defaults.angles_deg),
            points,
            seed,
            plant: plant(dt, t_max, vmax),
            early_exit,
        },
        focal_px,
    };
    params.validate().map_err(param_error)?;
    let task = section_v(focal_px)?;
    let sweep = &params.sweep;
    let (done, wall_time_s) =
        run_sweep(py, |cancel| sweep.run(&task, &|| {}, cancel).map_err(other))?;
    Columns::new(py, &done.rows)
        .names("law", |r| r.law)?
        .names("type", |r| r.miscalibration)?
        .floats("angle_deg", |r| r.angle_deg)?
        .kim_counts(|r| &r.counts, true)?
        .bools("stable_continuous", |r| r.stability.continuous)?
        .bools("stable_integrated", |r| r.stability.integrated)?
        .finish(wall_time_s, done.skipped)
}

/// Kim's Section V with errors of the believed camera CENTRES
/// (`servocell sweep stereo-offset`): at each offset (cm), `directions`
/// random direction pairs. Returns `law`, `offset_cm`, `converged`,
/// `total`, `percent` per (law, offset), and `wall_time_s`, `skipped`,
/// `interrupted`.
#[pyfunction]
#[pyo3(signature = (*, points=RotationSweep::DEFAULT_POINTS as i128, laws=None, offsets_cm=None, directions=OffsetSweep::DEFAULT_DIRECTIONS as i128, seed=DEFAULT_SEED as i128, dt=PointPlant::DEFAULT.dt_s, t_max=PointPlant::DEFAULT.t_max_s, vmax=None, focal_px=RotationParams::DEFAULT_FOCAL_PX, early_exit=true))]
#[allow(clippy::too_many_arguments)]
pub fn sweep_stereo_offset<'py>(
    py: Python<'py>,
    points: i128,
    laws: Option<Vec<String>>,
    offsets_cm: Option<Vec<f64>>,
    directions: i128,
    seed: i128,
    dt: f64,
    t_max: f64,
    vmax: Option<f64>,
    focal_px: f64,
    early_exit: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let points = convert::count(points, "points")? as usize;
    let directions = convert::count(directions, "directions")? as usize;
    let seed = convert::count(seed, "seed")?;
    let defaults = OffsetSweep::default();
    let params = OffsetParams {
        sweep: OffsetSweep {
            laws: kim_laws(laws, defaults.laws)?,
            offsets_cm: offsets_cm.unwrap_or(defaults.offsets_cm),
            directions,
            points,
            seed,
            plant: plant(dt, t_max, vmax),
            early_exit,
        },
        focal_px,
    };
    params.validate().map_err(param_error)?;
    let task = section_v(focal_px)?;
    let sweep = &params.sweep;
    let (done, wall_time_s) =
        run_sweep(py, |cancel| sweep.run(&task, &|| {}, cancel).map_err(other))?;
    Columns::new(py, &done.rows)
        .names("law", |r| r.law)?
        .floats("offset_cm", |r| r.offset_cm)?
        .kim_counts(|r| &r.counts, false)?
        .finish(wall_time_s, done.skipped)
}

/// Section V's set-up with `focal_px`.
fn section_v(focal_px: f64) -> PyResult<StereoSetup> {
    StereoSetup::kim_section_v(focal_px)
        .map_err(|e| PyValueError::new_err(format!("focal_px = {focal_px}: {e}")))
}

fn outcome(o: &StereoOutcome) -> (&'static str, f64) {
    match *o {
        StereoOutcome::Converged { time_s } => ("converged", time_s),
        StereoOutcome::LeftView { time_s } => ("left_view", time_s),
        StereoOutcome::Halted { time_s } => ("halted", time_s),
        StereoOutcome::Diverged { time_s } => ("diverged", time_s),
        StereoOutcome::NotConverged { .. } => ("not_converged", f64::NAN),
    }
}

/// Kim's Section V sample through the full loop (`servocell sweep stereo
/// --mode physics`): `starts` start points reachable by the arm with the
/// marker in both views, each run through the closed loop (Rapier arm,
/// rendered images, blob detection) next to the kinematic outcome from the
/// same start. `laws` default global-newton and local-newton, `types`
/// "-y/+y", `angles_deg` 3, 7, 11; `scenario` the file whose cell and loop
/// settings are used (None: the built-in default). Returns one entry per
/// run: `law`, `type`, `angle_deg`, `start`, `start_offset_m` (n, 3),
/// `kinematic` (outcome names), `kinematic_time_s`, `converged`,
/// `final_error_m`, `time_to_converge_s` (NaN when not), `stop_reason`, and
/// `summaries` (each run's summary.json as a dict), plus `wall_time_s`,
/// `skipped`, `interrupted`.
#[pyfunction]
#[pyo3(signature = (*, starts=PhysicsSweep::DEFAULT_STARTS as i128, laws=None, types=None, angles_deg=None, seed=DEFAULT_SEED as i128, dt=PointPlant::DEFAULT.dt_s, t_max=PointPlant::DEFAULT.t_max_s, vmax=None, scenario=None))]
#[allow(clippy::too_many_arguments)]
pub fn sweep_stereo_physics<'py>(
    py: Python<'py>,
    starts: i128,
    laws: Option<Vec<String>>,
    types: Option<Vec<String>>,
    angles_deg: Option<Vec<f64>>,
    seed: i128,
    dt: f64,
    t_max: f64,
    vmax: Option<f64>,
    scenario: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let starts = convert::count(starts, "starts")? as usize;
    let seed = convert::count(seed, "seed")?;
    let defaults = PhysicsSweep::default();
    let sweep = PhysicsSweep {
        laws: kim_laws(laws, defaults.laws)?,
        types: self::types(types, defaults.types)?,
        angles_deg: angles_deg.unwrap_or(defaults.angles_deg),
        starts,
        seed,
        plant: plant(dt, t_max, vmax),
    };
    sweep.validate().map_err(param_error)?;
    let loaded = convert::load_scenario(scenario.as_deref(), &[])?;
    let (done, wall_time_s) = run_sweep(py, |cancel| {
        let renderer = renderer()?;
        sweep
            .run(&loaded, scenario.as_deref(), renderer, &|| {}, cancel)
            .map_err(other)
    })?;
    let rows = &done.rows;
    let offsets: Vec<f64> = rows.iter().flat_map(|r| r.start_offset_m).collect();
    let columns = Columns::new(py, rows)
        .names("law", |r| r.law)?
        .names("type", |r| r.miscalibration)?
        .floats("angle_deg", |r| r.angle_deg)?
        .ints("start", |r| r.start)?
        .names("kinematic", |r| outcome(&r.kinematic).0)?
        .floats("kinematic_time_s", |r| outcome(&r.kinematic).1)?
        .bools("converged", |r| r.physics.converged)?
        .floats("final_error_m", |r| r.physics.final_error_m)?
        .floats("time_to_converge_s", |r| {
            r.physics.time_to_converge_s.unwrap_or(f64::NAN)
        })?
        .names("stop_reason", |r| r.physics.stop_reason)?;
    columns.dict.set_item("start_offset_m", {
        use numpy::PyArrayMethods;
        numpy::PyArray1::from_vec(py, offsets).reshape([rows.len(), 3])?
    })?;
    let summaries = PyList::empty(py);
    for row in rows {
        summaries.append(convert::serialised(py, &row.physics)?)?;
    }
    columns.dict.set_item("summaries", summaries)?;
    columns.finish(wall_time_s, done.skipped)
}

/// Malis's Section 4 Monte Carlo (`servocell sweep eye-in-hand`, kinematic):
/// `laws` (default all five: malis-transpose, malis-decoupled, malis-transpose-planned, ibvs,
/// pbvs) × calibration error `levels` in [0, 1] × `trials` random initial
/// poses and calibration draws. Returns per (law, level): `law`, `level`,
/// `success`, `total`, `percent`, `in_front`, `in_image`, `failures`,
/// `failures_condition_held`, `condition_held`, `behind`, `halted`,
/// `diverged`, `away`, and `wall_time_s`, `skipped`, `interrupted`.
/// `motion_estimate` is `resection` (the paper's estimate, unbiased under
/// intrinsic error), `resection-depths` (its ratios with the two-view
/// rotation) or `two-view` (the estimate before issue #17).
#[pyfunction]
#[pyo3(signature = (*, trials=EyeInHandSweepParams::DEFAULT_TRIALS as i128, levels=None, laws=None, seed=DEFAULT_SEED as i128, dt=PosePlant::DEFAULT.dt_s, ibvs_depth="current", delta_ramp=EyeInHandSettings::DEFAULT.gains.delta_ramp, early_exit=true, motion_estimate="resection"))]
#[allow(clippy::too_many_arguments)]
pub fn sweep_eye_in_hand<'py>(
    py: Python<'py>,
    trials: i128,
    levels: Option<Vec<f64>>,
    laws: Option<Vec<String>>,
    seed: i128,
    dt: f64,
    ibvs_depth: &str,
    delta_ramp: f64,
    early_exit: bool,
    motion_estimate: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let trials = convert::count(trials, "trials")? as usize;
    let seed = convert::count(seed, "seed")?;
    let ibvs_depth: IbvsDepth = ibvs_depth
        .parse::<IbvsDepth>()
        .map_err(|e| PyValueError::new_err(format!("ibvs_depth {ibvs_depth:?}: {e}")))?;
    let motion_estimate: MotionEstimate = motion_estimate
        .parse::<MotionEstimate>()
        .map_err(|e| PyValueError::new_err(format!("motion_estimate {motion_estimate:?}: {e}")))?;
    // `sweep eye-in-hand`'s parameters; those without a keyword here at their
    // defaults (the exact magnitudes, law (22) without the switching rule;
    // the δ study does not run).
    let params = EyeInHandSweepParams {
        trials,
        levels: levels.unwrap_or_else(|| EyeInHandSweepParams::DEFAULT_LEVELS.to_vec()),
        seed,
        dt_s: dt,
        ibvs_depth,
        delta_ramp,
        motion_estimate,
        early_exit,
        ..EyeInHandSweepParams::default()
    };
    params.validate().map_err(param_error)?;
    let mut sweep = params.sweep();
    if let Some(laws) = laws {
        sweep.laws = parse::<EyeInHandLaw>("law", &laws)?;
        EyeInHandSweep::check_laws(&sweep.laws).map_err(param_error)?;
    }
    let (done, wall_time_s) = run_sweep(py, |cancel| {
        let scene = EyeInHandScene::section4().map_err(other)?;
        sweep.run(&scene, &|| {}, cancel).map_err(other)
    })?;
    Columns::new(py, &done.rows)
        .names("law", |r| r.law)?
        .floats("level", |r| r.level)?
        .ints("success", |r| r.counts.success)?
        .ints("total", |r| r.counts.total)?
        .ints("in_front", |r| r.counts.in_front)?
        .ints("in_image", |r| r.counts.in_image)?
        .ints("failures", |r| r.counts.failures)?
        .ints("failures_condition_held", |r| {
            r.counts.failures_condition_held
        })?
        .ints("condition_held", |r| r.counts.condition_held)?
        .ints("behind", |r| r.counts.behind)?
        .ints("halted", |r| r.counts.halted)?
        .ints("diverged", |r| r.counts.diverged)?
        .ints("away", |r| r.counts.away)?
        .floats("percent", |r| r.counts.percent())?
        .finish(wall_time_s, done.skipped)
}
