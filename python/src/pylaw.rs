//! Whole runs from Python: `run(...)` with the scenario's built-in law or
//! with a Python callable implementing `servocell::servo::ServoLaw`.

use std::borrow::Cow;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use nalgebra::Vector3;
use numpy::PyArray1;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString, PyTuple};

use servocell::geometry::Twist;
use servocell::output::{OUTPUTS, OutDir, OutputError};
use servocell::runtime::{self, FrameSink, LatencyStats, Loop, RunSummary, TaskLaw, write_outputs};
use servocell::scenario::TaskKind;
use servocell::servo::{
    EyeInHandBelief, EyeInHandFeatures, LawClock, LawCommand, LawHalt, ServoLaw, StereoBelief,
    StereoFeatures, TwistFrame,
};

use crate::convert;
use crate::errors::{other, runtime_error, scenario_error};
use crate::work::{Pending, interruptible, renderer};

/// `"world"` or `"effector"` as a twist frame.
pub fn parse_frame(frame: &str) -> PyResult<TwistFrame> {
    match frame {
        "world" => Ok(TwistFrame::WorldAtToolPoint),
        "effector" => Ok(TwistFrame::EffectorAtOrigin),
        other => Err(PyValueError::new_err(format!(
            "frame = {other:?}: expected \"world\" (world axes, at the task's tool point) or \"effector\" (the end-effector's axes, at its origin)"
        ))),
    }
}

/// The name of a twist frame.
pub fn frame_name(frame: TwistFrame) -> &'static str {
    match frame {
        TwistFrame::WorldAtToolPoint => "world",
        TwistFrame::EffectorAtOrigin => "effector",
    }
}

/// Kim's features as a dict: `image` θ and `target` θ_d, each (u₁, v₁, u₂, v₂).
pub fn stereo_features<'py>(py: Python<'py>, f: &StereoFeatures) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    dict.set_item("image", convert::vector(py, f.image.as_slice()))?;
    dict.set_item("target", convert::vector(py, f.target.as_slice()))?;
    Ok(dict)
}

/// What a stereo law believes: the believed pair (and the nominal one).
pub fn stereo_belief<'py>(py: Python<'py>, b: &StereoBelief) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    let cams = |rig: &servocell::camera::stereo::StereoRig| -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for camera in &rig.cameras {
            list.append(convert::camera(py, camera, "world_from_camera", None)?)?;
        }
        Ok(list)
    };
    dict.set_item("cameras", cams(b.rig.model())?)?;
    dict.set_item("nominal", cams(b.nominal.model())?)?;
    Ok(dict)
}

/// Point features as a dict: `ids` (n,), `current_px` and `reference_px` (n, 2).
pub fn eye_in_hand_features<'py>(
    py: Python<'py>,
    f: &EyeInHandFeatures,
) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    let ids: Vec<i64> = f.ids.iter().map(|&i| i as i64).collect();
    dict.set_item("ids", PyArray1::from_vec(py, ids))?;
    let flat = |points: &[nalgebra::Vector2<f64>]| -> PyResult<Bound<'py, PyAny>> {
        let values: Vec<f64> = points.iter().flat_map(|p| [p.x, p.y]).collect();
        Ok(PyArray1::from_vec(py, values)
            .reshape([points.len(), 2])?
            .into_any())
    };
    use numpy::PyArrayMethods;
    dict.set_item("current_px", flat(&f.current_px)?)?;
    dict.set_item("reference_px", flat(&f.reference_px)?)?;
    Ok(dict)
}

/// What an eye-in-hand law believes: K̂, the hand-eye, Ẑ*.
pub fn eye_in_hand_belief<'py>(
    py: Python<'py>,
    b: &EyeInHandBelief,
) -> PyResult<Bound<'py, PyDict>> {
    let dict = convert::camera(py, b.camera.model(), "effector_from_camera", None)?;
    dict.set_item(
        "reference_depths_m",
        convert::vector(py, &b.reference_depths_m),
    )?;
    Ok(dict)
}

/// A law's return value: `twist` (6,) alone (in the task's default frame),
/// `(twist, frame)` or `(twist, frame, task_error)`; `None` declines.
pub fn parse_command(
    value: &Bound<'_, PyAny>,
    default_frame: TwistFrame,
) -> PyResult<Option<LawCommand>> {
    if value.is_none() {
        return Ok(None);
    }
    let (twist, frame, error) = match value.cast::<PyTuple>() {
        Ok(tuple)
            if (2..=3).contains(&tuple.len())
                && tuple.get_item(1)?.is_instance_of::<PyString>() =>
        {
            let frame = parse_frame(tuple.get_item(1)?.extract::<String>()?.as_str())?;
            let error = if tuple.len() == 3 {
                convert::floats(&tuple.get_item(2)?, "the law's task error")?.0
            } else {
                Vec::new()
            };
            (tuple.get_item(0)?, frame, error)
        }
        _ => (value.clone(), default_frame, Vec::new()),
    };
    let t = convert::vector_n(&twist, 6, "the law's twist (vx, vy, vz, wx, wy, wz)")?;
    Ok(Some(LawCommand::new(
        Twist {
            linear: Vector3::new(t[0], t[1], t[2]),
            angular: Vector3::new(t[3], t[4], t[5]),
        },
        frame,
        error,
    )))
}

/// Claims `out` as the CLI claims its `--out`: locked while the work lasts,
/// and another run's outputs in it refused (FileExistsError) unless
/// `overwrite`, which removes them first.
pub fn claim_out(out: &std::path::Path, overwrite: bool) -> PyResult<OutDir> {
    OutDir::claim(out, OUTPUTS, overwrite).map_err(|e| {
        let message = format!("out {}: {e}", out.display())
            .replace("pass --overwrite", "pass overwrite=True");
        match e {
            OutputError::HoldsOutputs { .. } => {
                pyo3::exceptions::PyFileExistsError::new_err(message)
            }
            _ => pyo3::exceptions::PyOSError::new_err(message),
        }
    })
}

/// A Python callable as a servo law: `law(features, belief, t)`.
struct PyLaw {
    callable: Py<PyAny>,
    name: String,
    pending: Pending,
    /// Wall time of every Python call (GIL, conversions and the call).
    latencies: Arc<Mutex<Vec<Duration>>>,
    /// What an exception does: stop the work and re-raise it (`run`), or
    /// fail this run alone as a panic its guard turns into a law error (the
    /// benchmark, which goes on with the other runs).
    on_raise: OnRaise,
}

/// What a Python law's exception does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OnRaise {
    /// Stop the work; the exception is re-raised.
    StopWork,
    /// Fail the run it happened in.
    FailRun,
}

/// A Python callable as the law of a task of `kind`, named `name`.
pub fn python_law(
    callable: Py<PyAny>,
    name: String,
    kind: TaskKind,
    pending: Pending,
    on_raise: OnRaise,
) -> TaskLaw {
    let law = PyLaw {
        callable,
        name,
        pending,
        latencies: Arc::new(Mutex::new(Vec::new())),
        on_raise,
    };
    match kind {
        TaskKind::Stereo => TaskLaw::Stereo(Box::new(StereoPyLaw(law))),
        TaskKind::EyeInHand => TaskLaw::EyeInHand(Box::new(EyeInHandPyLaw(law))),
    }
}

/// The name a callable's law gets: `python:` and its `__name__`.
pub fn python_law_name(callable: &Bound<'_, PyAny>) -> String {
    callable
        .getattr("__name__")
        .and_then(|n| n.extract::<String>())
        .map_or_else(|_| "python".to_owned(), |n| format!("python:{n}"))
}

#[derive(Debug)]
struct Declined(&'static str);
impl std::fmt::Display for Declined {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.0)
    }
}
impl std::error::Error for Declined {}

impl PyLaw {
    fn call(
        &self,
        arguments: impl for<'py> FnOnce(
            Python<'py>,
        ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)>,
        clock: LawClock,
        default_frame: TwistFrame,
    ) -> Result<LawCommand, LawHalt> {
        let start = Instant::now();
        let result = Python::attach(|py| -> PyResult<Option<LawCommand>> {
            let (features, belief) = arguments(py)?;
            let value = self
                .callable
                .bind(py)
                .call1((features, belief, clock.t_s))?;
            parse_command(&value, default_frame)
        });
        if let Ok(mut latencies) = self.latencies.lock() {
            latencies.push(start.elapsed());
        }
        match result {
            Ok(Some(command)) => Ok(command),
            Ok(None) => Err(LawHalt::custom(Declined("the Python law returned None"))),
            Err(error) if self.on_raise == OnRaise::FailRun => {
                // The benchmark's guard turns this into the run's law error.
                panic!("the Python law raised {error}")
            }
            Err(error) => {
                // The run stops at the end of this cycle; run() re-raises it
                // and its summary says why.
                let detail = format!("the Python law raised {error}");
                self.pending.fail_with(error, detail);
                Err(LawHalt::custom(Declined(
                    "the Python law raised an exception",
                )))
            }
        }
    }
}

struct StereoPyLaw(PyLaw);
struct EyeInHandPyLaw(PyLaw);

impl ServoLaw for StereoPyLaw {
    type Features = StereoFeatures;
    type Belief = StereoBelief;
    fn name(&self) -> Cow<'static, str> {
        Cow::Owned(self.0.name.clone())
    }
    fn command(
        &mut self,
        f: &StereoFeatures,
        b: &StereoBelief,
        clock: LawClock,
    ) -> Result<LawCommand, LawHalt> {
        self.0.call(
            |py| Ok((stereo_features(py, f)?, stereo_belief(py, b)?)),
            clock,
            TwistFrame::WorldAtToolPoint,
        )
    }
}

impl ServoLaw for EyeInHandPyLaw {
    type Features = EyeInHandFeatures;
    type Belief = EyeInHandBelief;
    fn name(&self) -> Cow<'static, str> {
        Cow::Owned(self.0.name.clone())
    }
    fn command(
        &mut self,
        f: &EyeInHandFeatures,
        b: &EyeInHandBelief,
        clock: LawClock,
    ) -> Result<LawCommand, LawHalt> {
        self.0.call(
            |py| Ok((eye_in_hand_features(py, f)?, eye_in_hand_belief(py, b)?)),
            clock,
            TwistFrame::EffectorAtOrigin,
        )
    }
}

/// Nearest-rank median, p99 and maximum, ms (as summary.json's stages).
fn latency_stats(samples: &[Duration]) -> Option<LatencyStats> {
    if samples.is_empty() {
        return None;
    }
    let mut sorted: Vec<f64> = samples.iter().map(|d| d.as_secs_f64() * 1e3).collect();
    sorted.sort_by(f64::total_cmp);
    let rank =
        |q: f64| sorted[((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1];
    Some(LatencyStats {
        median: rank(0.5),
        p99: rank(0.99),
        max: sorted[sorted.len() - 1],
        samples: sorted.len(),
    })
}

/// Runs a scenario through the closed loop and writes the usual folder
/// (`out/frames/<camera>/NNNNNN.png`, `log.csv`, `summary.json`, plots),
/// exactly as `servocell run SCENARIO --set ... --out OUT` does.
///
/// `scenario` is a TOML file (None: the built-in default); `overrides` a
/// dict `{"stereo.error_angle_deg": 8}` or a list `["key=value", ...]`;
/// `seed` overrides the scenario's seed. `out` is owned as the CLI owns
/// its `--out`: locked while the run lasts, and a folder that already holds
/// servocell outputs raises FileExistsError unless `overwrite=True`, which
/// removes them first (a shorter run into a used folder would otherwise
/// leave the longer run's frames beside its own).
///
/// `law=None` runs the scenario's built-in law (`stereo.law` or `eye_in_hand.law`).
/// Otherwise `law` is a callable `law(features, belief, t)` called once per
/// camera cycle that measured what the task needs, returning the twist
/// (vx, vy, vz, wx, wy, wz) as a (6,) array, or `(twist, frame)` with frame
/// `"world"` (world axes, at the task's tool point: the gripper marker of
/// the stereo task, the end-effector origin of the eye-in-hand task) or
/// `"effector"` (end-effector axes at its origin), or `(twist, frame,
/// task_error)`; a bare twist is in the task's natural frame (stereo:
/// "world", wrist: "effector"); `None` issues no command this cycle
/// (logged `law_halted`). Features and belief:
///
/// - stereo task: features `{"image": θ (4,), "target": θ_d (4,)}` (u₁, v₁,
///   u₂, v₂ in pixels, left camera first); belief `{"cameras": [left,
///   right], "nominal": [...]}`, each `{"K", "world_from_camera",
///   "distortion"}` of the BELIEVED cameras;
/// - eye-in-hand task: features `{"ids" (n,), "current_px" (n, 2),
///   "reference_px" (n, 2)}`; belief `{"K", "effector_from_camera",
///   "distortion", "reference_depths_m"}` (believed intrinsics, hand-eye,
///   Ẑ* per object marker).
///
/// The Python call runs inside the loop's `law` stage (summary.json's
/// `latency_ms.law`); its own latency (GIL, conversions, the call) is the
/// extra stage `latency_ms.python_law`. An exception in the law stops the
/// run (the folder is still written, `"interrupted": true`) and is
/// re-raised. Ctrl-C stops the run the same way and raises
/// KeyboardInterrupt. Returns summary.json as a dict.
#[pyfunction]
#[pyo3(signature = (scenario=None, overrides=None, *, out, law=None, seed=None, overwrite=false))]
pub fn run(
    py: Python<'_>,
    scenario: Option<PathBuf>,
    overrides: Option<&Bound<'_, PyAny>>,
    out: PathBuf,
    law: Option<Py<PyAny>>,
    seed: Option<i128>,
    overwrite: bool,
) -> PyResult<Py<PyAny>> {
    let sets = convert::overrides(overrides, convert::seed(seed)?)?;
    let loaded = convert::load_scenario(scenario.as_deref(), &sets)?;
    if law.as_ref().is_some_and(|law| !law.bind(py).is_callable()) {
        return Err(PyTypeError::new_err(
            "law must be a callable law(features, belief, t) or None",
        ));
    }
    let pending = Pending::default();
    let latencies = Arc::new(Mutex::new(Vec::new()));
    let task_law = match law {
        None => TaskLaw::from_scenario(&loaded),
        Some(callable) => {
            let name = python_law_name(callable.bind(py));
            let law = PyLaw {
                callable,
                name,
                pending: pending.clone(),
                latencies: latencies.clone(),
                on_raise: OnRaise::StopWork,
            };
            match loaded.task.kind {
                TaskKind::Stereo => TaskLaw::Stereo(Box::new(StereoPyLaw(law))),
                TaskKind::EyeInHand => TaskLaw::EyeInHand(Box::new(EyeInHandPyLaw(law))),
            }
        }
    };
    let path = scenario.clone();
    let out_dir = out.clone();
    let cancel = pending.cancel.clone();
    let said = pending.clone();
    let summary = interruptible(py, &pending, move || {
        let cell = loaded.cell(path.as_deref()).map_err(scenario_error)?;
        // The folder is owned as the CLI owns its --out: locked while the
        // run lasts, and another run's outputs in it refused unless
        // `overwrite`, which removes them first.
        let _claim = claim_out(&out_dir, overwrite)?;
        let looped = Loop::build_with_law(loaded.clone(), cell, renderer()?, task_law)
            .map_err(runtime_error)?;
        // run_to_dir, with the Python law's latency as a stage of its own.
        let adapter = looped.adapter();
        let mut frames = FrameSink::for_run(&out_dir, &looped).map_err(runtime_error)?;
        let record = runtime::run(looped, loaded.runtime.mode, &mut frames, &|_| {}, &cancel);
        let written = frames.finish();
        let record = record.map_err(runtime_error)?;
        written.map_err(other)?;
        let mut summary = RunSummary::new(&loaded, &record, adapter);
        if let Some(detail) = said.detail() {
            summary.stop_detail = detail;
        }
        if let Some(stats) = latencies.lock().ok().and_then(|l| latency_stats(&l)) {
            summary.latency_ms.insert("python_law", stats);
        }
        write_outputs(&out_dir, &record, &summary).map_err(|e| {
            pyo3::exceptions::PyOSError::new_err(format!("out {}: {e}", out_dir.display()))
        })?;
        Ok(summary)
    })?;
    Ok(convert::serialised(py, &summary)?.unbind())
}
