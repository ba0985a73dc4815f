//! `Cell`: one scenario's workcell stepped from Python, a camera period at
//! a time.

use std::borrow::Cow;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use rayon::prelude::*;

use nalgebra::{DVector, Point3, Rotation3, Unit, Vector3};
use numpy::PyArray3;
use numpy::ndarray::{ArrayView3, ShapeBuilder};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use servocell::camera::calibration::{HandEyeMiscalibration, believed_rig};
use servocell::camera::{Distortion, PinholeCamera};
use servocell::geometry::Twist;
use servocell::render::{Frame, Readout, RenderCamera};
use servocell::robot::RobotModel;
use servocell::robot::resolve::{JointVelocityCommand, ResolveParams, ServoPoint, resolve_twist};
use servocell::runtime::task::twist_in_world;
use servocell::runtime::{
    Loop, LoopState, Settling, TaskLaw, Timings, TrueError, ViewExtras, ViewImages,
};
use servocell::scenario::Scenario;
use servocell::servo::{
    EyeInHandBelief, EyeInHandFeatures, FramedTwist, LawClock, LawCommand, LawHalt, SavedState,
    ServoLaw, StereoBelief, StereoFeatures,
};

use crate::convert;
use crate::errors::{catch, other, runtime_error, scenario_error};
use crate::pylaw::{
    eye_in_hand_belief, eye_in_hand_features, frame_name, parse_frame, stereo_belief,
    stereo_features,
};
use crate::work::{Pending, interruptible, renderer};

/// What the task's law was last handed, and what it answered.
struct Seen<F, B> {
    features: Option<F>,
    belief: Option<B>,
    command: Option<LawCommand>,
}

/// The scenario's built-in law, recording its inputs: so the cell reports
/// exactly the features the task perceived and the belief it holds.
struct TappedLaw<F: 'static, B: 'static> {
    inner: Box<dyn ServoLaw<Features = F, Belief = B>>,
    seen: Arc<Mutex<Seen<F, B>>>,
}

impl<F: Clone + Send + 'static, B: Clone + Send + 'static> ServoLaw for TappedLaw<F, B> {
    type Features = F;
    type Belief = B;
    fn name(&self) -> Cow<'static, str> {
        self.inner.name()
    }
    fn command(
        &mut self,
        features: &F,
        believed: &B,
        clock: LawClock,
    ) -> Result<LawCommand, LawHalt> {
        let result = self.inner.command(features, believed, clock);
        if let Ok(mut seen) = self.seen.lock() {
            seen.features = Some(features.clone());
            seen.belief = Some(believed.clone());
            seen.command = result.as_ref().ok().cloned();
        }
        result
    }
    fn save(&self) -> Option<SavedState> {
        self.inner.save()
    }
    fn restore(&mut self, saved: &SavedState) -> bool {
        self.inner.restore(saved)
    }
}

enum Taps {
    Stereo(Arc<Mutex<Seen<StereoFeatures, StereoBelief>>>),
    EyeInHand(Arc<Mutex<Seen<EyeInHandFeatures, EyeInHandBelief>>>),
}

fn seen<F, B>() -> Arc<Mutex<Seen<F, B>>> {
    Arc::new(Mutex::new(Seen {
        features: None,
        belief: None,
        command: None,
    }))
}

/// One camera cycle's observation, in Rust types.
#[derive(Clone)]
struct Observed {
    t_s: f64,
    q: DVector<f64>,
    q_dot: DVector<f64>,
    true_error: TrueError,
    within: bool,
    converged: bool,
    status: String,
    detail: String,
    delivery: &'static str,
    image_error_px: f64,
    stereo: Option<(StereoFeatures, StereoBelief)>,
    wrist: Option<(EyeInHandFeatures, EyeInHandBelief)>,
    law_command: Option<LawCommand>,
}

/// A built loop and where the stepping is.
struct Inner {
    looped: Loop,
    recorder: Taps,
    period_s: f64,
    /// The cameras (frame order) rendered whole on every capture and
    /// shown in the observation's images; None: every camera.
    imaged: Option<Vec<usize>>,
    stepping: Stepping,
}

/// What changes as a cell steps besides its loop (saved with it).
#[derive(Clone)]
struct Stepping {
    next_capture_s: f64,
    /// The last delivered frames of the cameras in `imaged`, by name.
    frames: Vec<(String, Arc<Frame>)>,
    observed: Option<Observed>,
    /// The settle rule, as the runtime judges a run.
    settling: Settling,
    resolved: Option<JointVelocityCommand>,
    /// The last belief the law held (kept across cycles that measured nothing).
    stereo_belief: Option<StereoBelief>,
    eye_in_hand_belief: Option<EyeInHandBelief>,
}

/// The action of one step.
enum Action {
    Joints(Vec<f64>),
    Twist(FramedTwist),
}

impl Inner {
    fn build(
        scenario: &Scenario,
        path: Option<&std::path::Path>,
        imaged: Option<&[String]>,
    ) -> PyResult<Self> {
        let cell = scenario.cell(path).map_err(scenario_error)?;
        let imaged = imaged
            .map(|names| {
                names
                    .iter()
                    .map(|name| {
                        cell.cameras
                            .iter()
                            .position(|c| &c.name == name)
                            .ok_or_else(|| {
                                let known: Vec<&str> =
                                    cell.cameras.iter().map(|c| c.name.as_str()).collect();
                                PyValueError::new_err(format!(
                                    "render: no camera named {name:?} (the cameras: {})",
                                    known.join(", ")
                                ))
                            })
                    })
                    .collect::<PyResult<Vec<usize>>>()
            })
            .transpose()?;
        let (law, recorder) = match TaskLaw::from_scenario(scenario) {
            TaskLaw::Stereo(inner) => {
                let s = seen();
                (
                    TaskLaw::Stereo(Box::new(TappedLaw {
                        inner,
                        seen: s.clone(),
                    })),
                    Taps::Stereo(s),
                )
            }
            TaskLaw::EyeInHand(inner) => {
                let s = seen();
                (
                    TaskLaw::EyeInHand(Box::new(TappedLaw {
                        inner,
                        seen: s.clone(),
                    })),
                    Taps::EyeInHand(s),
                )
            }
        };
        let looped = Loop::build_with_law(scenario.clone(), cell, renderer()?, law)
            .map_err(runtime_error)?;
        let mut inner = Self {
            period_s: 1.0 / scenario.runtime.camera_hz,
            looped,
            recorder,
            imaged,
            stepping: Stepping {
                next_capture_s: 0.0,
                frames: Vec::new(),
                observed: None,
                settling: Settling::new(scenario.task.settle_s),
                resolved: None,
                stereo_belief: None,
                eye_in_hand_belief: None,
            },
        };
        inner.observe()?;
        Ok(inner)
    }

    /// Captures now, passes the frames through the scenario's faults and
    /// the task (perception and the built-in law, whose command is
    /// reported, not applied). The cameras in `imaged` are rendered whole;
    /// the others only as the task needs them (its cameras, in the windows
    /// `runtime.readout` says, as the lockstep loop reads them: the same
    /// features bit for bit), or not at all.
    fn observe(&mut self) -> PyResult<()> {
        let looped = &mut self.looped;
        let t_s = looped.time_s();
        let state = looped.state();
        let readouts = match &self.imaged {
            None => Vec::new(),
            Some(imaged) => {
                let mut readouts = looped.readouts(false);
                if !readouts.is_empty() {
                    for &i in imaged {
                        readouts[i] = Readout::Full;
                    }
                }
                readouts
            }
        };
        let (delivery, delivered) = looped
            .capture_through_faults(state.clone(), readouts)
            .map_err(runtime_error)?;
        match &self.recorder {
            Taps::Stereo(s) => {
                if let Ok(mut s) = s.lock() {
                    s.features = None;
                    s.command = None;
                }
            }
            Taps::EyeInHand(s) => {
                if let Ok(mut s) = s.lock() {
                    s.features = None;
                    s.command = None;
                }
            }
        }
        let true_error = looped.true_error(&state.world_from_link);
        let within = looped.within_tolerance(&true_error);
        let converged = self.stepping.settling.observe(t_s, within);
        let mut observed = Observed {
            t_s,
            q: state.q.clone(),
            q_dot: state.q_dot.clone(),
            true_error,
            within,
            converged,
            status: delivery.name().to_owned(),
            detail: String::new(),
            delivery: delivery.name(),
            image_error_px: f64::NAN,
            stereo: None,
            wrist: None,
            law_command: None,
        };
        if let Some(mut delivered) = delivered {
            let mut timings = Timings::default();
            let output = looped
                .cycle_in_windows(&mut delivered, &state, &mut timings)
                .map_err(runtime_error)?
                .output;
            observed.status = output.status.name().to_owned();
            observed.detail = output.status.detail();
            observed.image_error_px = output.image_error_px;
            // The frames Python sees are kept (numpy views them without a
            // copy); the others, and the last step's kept frames that no
            // array holds any more, go back to the camera stage as the next
            // capture's buffers: fresh buffers would fault in the pages of
            // every window each step.
            let names = looped.camera_names();
            let mut last = std::mem::take(&mut self.stepping.frames);
            let mut spare = Vec::with_capacity(delivered.frames.len());
            for (i, frame) in delivered.frames.into_iter().enumerate() {
                if self
                    .imaged
                    .as_ref()
                    .is_none_or(|imaged| imaged.contains(&i))
                {
                    let reusable = last
                        .iter()
                        .position(|(name, _)| *name == names[i])
                        .and_then(|at| Arc::try_unwrap(last.swap_remove(at).1).ok());
                    spare.push(reusable.unwrap_or_else(|| Frame::new(0, 0)));
                    self.stepping
                        .frames
                        .push((names[i].clone(), Arc::new(frame)));
                } else {
                    spare.push(frame);
                }
            }
            looped.recycle_frames(spare);
        }
        match &self.recorder {
            Taps::Stereo(s) => {
                if let Ok(s) = s.lock() {
                    if let Some(b) = s.belief {
                        self.stepping.stereo_belief = Some(b);
                    }
                    observed.stereo = s.features.zip(s.belief);
                    observed.law_command = s.command.clone();
                }
            }
            Taps::EyeInHand(s) => {
                if let Ok(s) = s.lock() {
                    if let Some(b) = &s.belief {
                        self.stepping.eye_in_hand_belief = Some(b.clone());
                    }
                    observed.wrist = s.features.clone().zip(s.belief.clone());
                    observed.law_command = s.command.clone();
                }
            }
        }
        self.stepping.observed = Some(observed);
        Ok(())
    }

    /// A copy of the loop and of where the stepping is ([`CellState`]).
    fn save(&self) -> PyResult<SavedCell> {
        Ok(SavedCell {
            looped: self.looped.save().map_err(runtime_error)?,
            imaged: self.imaged.clone(),
            stepping: self.stepping.clone(),
        })
    }

    /// Puts back what [`Inner::save`] copied (of this cell, or of another
    /// of the same scenario that renders the same cameras).
    fn restore(&mut self, saved: &SavedCell) -> PyResult<()> {
        if saved.imaged != self.imaged {
            return Err(PyValueError::new_err(
                "restore: the state was saved from a cell that renders other cameras whole (its render=...)",
            ));
        }
        self.looped
            .restore(&saved.looped)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        self.stepping = saved.stepping.clone();
        // What the law was last handed is the belief it last held.
        match &self.recorder {
            Taps::Stereo(s) => {
                if let Ok(mut s) = s.lock() {
                    s.belief = saved.stepping.stereo_belief;
                }
            }
            Taps::EyeInHand(s) => {
                if let Ok(mut s) = s.lock() {
                    s.belief = saved.stepping.eye_in_hand_belief.clone();
                }
            }
        }
        Ok(())
    }

    /// Applies `action` at the measured joints, runs the physics for one
    /// camera period at its own rate, then observes.
    fn step(&mut self, action: &Action) -> PyResult<()> {
        let q = self.looped.state().q;
        let velocities = match action {
            Action::Joints(v) => {
                self.stepping.resolved = None;
                v.clone()
            }
            Action::Twist(framed) => {
                let command = self.resolve(framed, q.as_slice())?;
                let v = command.velocities.iter().copied().collect();
                self.stepping.resolved = Some(command);
                v
            }
        };
        self.looped.command_velocities(&velocities);
        self.stepping.next_capture_s += self.period_s;
        // The lockstep loop's clock: capture once physics time reaches the
        // next camera instant (so 30 Hz over 1 kHz is 33 or 34 steps).
        while self.looped.time_s() + 1e-9 < self.stepping.next_capture_s {
            self.looped.step();
        }
        self.observe()
    }

    /// The twist resolved at the measured joints `q`.
    fn resolve(&self, framed: &FramedTwist, q: &[f64]) -> PyResult<JointVelocityCommand> {
        self.resolve_with(framed, q)
    }

    /// The twist resolved at joints `q` for the point its frame names.
    fn resolve_with(&self, framed: &FramedTwist, q: &[f64]) -> PyResult<JointVelocityCommand> {
        let cell = self.looped.cell();
        let tool_point = match &cell.stereo {
            Some(stereo) => stereo.tool_point,
            None => ServoPoint {
                link: cell.effector_link,
                point_in_link: Point3::origin(),
            },
        };
        let world_from_link = cell
            .robot
            .forward_kinematics(q, &cell.world_from_base)
            .map_err(|e| PyValueError::new_err(e.to_string()))?
            .world_from_link;
        let (point, twist) =
            twist_in_world(framed, tool_point, cell.effector_link, &world_from_link);
        resolve_twist(
            &cell.robot,
            &cell.world_from_base,
            &point,
            q,
            &twist,
            &ResolveParams::default(),
        )
        .map_err(other)
    }
}

/// What [`Inner::save`] copies: the loop's state and the cell's own.
struct SavedCell {
    looped: LoopState,
    imaged: Option<Vec<usize>>,
    stepping: Stepping,
}

/// A cell's state, saved by `Cell.save()` for `Cell.restore()`:
/// everything that changes as the cell steps (the physics world, the
/// task's tracking, belief and law, the faults' draws, the sensor's frame
/// count, the last observation and its images), copied. Opaque; `t` is
/// the simulated time it was saved at.
#[pyclass(module = "servocell._servocell", frozen)]
pub struct CellState {
    saved: SavedCell,
    t_s: f64,
}

#[pymethods]
impl CellState {
    /// The simulated time when it was saved, s.
    #[getter]
    fn t(&self) -> f64 {
        self.t_s
    }

    fn __repr__(&self) -> String {
        format!("CellState(t={:.4})", self.t_s)
    }
}

/// A camera frame kept alive for the numpy arrays that view it (no copy).
#[pyclass(module = "servocell._servocell", frozen)]
pub struct FrameBuffer {
    frame: Arc<Frame>,
}

#[pymethods]
impl FrameBuffer {
    /// Width, pixels.
    #[getter]
    fn width(&self) -> u32 {
        self.frame.width()
    }
    /// Height, pixels.
    #[getter]
    fn height(&self) -> u32 {
        self.frame.height()
    }
    /// Bytes from one row to the next (4 · width rounded up to 256).
    #[getter]
    fn stride_bytes(&self) -> usize {
        self.frame.stride_bytes()
    }
    /// The frame as a read-only (H, W, 4) uint8 array viewing this buffer.
    fn array<'py>(slf: Bound<'py, Self>) -> PyResult<Bound<'py, PyArray3<u8>>> {
        frame_array(slf)
    }
}

/// The (H, W, 4) uint8 RGBA view of a frame: strides (stride_bytes, 4, 1),
/// so padded rows need no copy; the array keeps the frame alive.
fn frame_array<'py>(owner: Bound<'py, FrameBuffer>) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let frame = &owner.get().frame;
    let (h, w, stride) = (
        frame.height() as usize,
        frame.width() as usize,
        frame.stride_bytes(),
    );
    // SAFETY: the frame's bytes are `stride · height` long, every (v, u, c)
    // offset `v·stride + 4u + c` lies inside them, and they are never
    // written or moved while `owner` (which holds the Arc) lives: the array
    // takes `owner` as its base object.
    let view = unsafe {
        ArrayView3::from_shape_ptr((h, w, 4).strides((stride, 4, 1)), frame.data().as_ptr())
    };
    let array = unsafe { PyArray3::borrow_from_array(&view, owner.into_any()) };
    array.call_method1("setflags", (false,))?;
    Ok(array)
}

/// One scenario's workcell, stepped a camera period at a time.
///
/// `Cell(scenario=None, overrides=None, seed=None, render=None)` loads the
/// scenario file (None: the built-in default), applies `overrides` (a dict
/// `{"stereo.error_angle_deg": 8}` or a list `["key=value", ...]`, as
/// `servocell run --set`) and `seed`, and builds the loop: the Rapier arm
/// at its start, the cameras, the task's perception and believed cameras.
/// The first frames are captured at t = 0. `render` names the cameras
/// rendered whole on every capture, the ones `images` shows (None: every
/// camera); the task's own cameras are rendered too, only where it looks
/// (as `runtime.readout` says, as the lockstep loop does: the features are
/// the same bit for bit), so `render=[]` is the cheapest cell.
///
/// `step(...)` commands the arm, runs the physics at its own rate
/// (`runtime.physics_hz`) for one camera period (`1 / runtime.camera_hz`),
/// captures the cameras, passes the frames through the scenario's faults
/// and the task's perception, and returns the observation. The scenario's
/// built-in law also runs on what was perceived (its twist is reported as
/// `law_twist`), but only your action moves the arm.
#[pyclass(module = "servocell._servocell", frozen)]
pub struct Cell {
    path: Option<PathBuf>,
    /// The cameras rendered whole on every capture (None: all of them).
    render: Option<Vec<String>>,
    overrides: Mutex<Vec<String>>,
    inner: Mutex<Option<Inner>>,
    /// The process that built `inner`: a forked child cannot use it (its
    /// renderer belongs to the parent, see [`renderer`]).
    built_in_pid: u32,
}

impl Cell {
    /// Runs `work` on the built loop with the GIL released, panics caught.
    fn with_inner<T: Send>(
        &self,
        py: Python<'_>,
        work: impl FnOnce(&mut Inner) -> PyResult<T> + Send,
    ) -> PyResult<T> {
        self.built_here()?;
        py.detach(|| catch(|| self.on_built(work)))
    }

    /// Runs `work` on the built loop, on this thread, as it is (the GIL
    /// and panics are the caller's).
    fn on_built<T>(&self, work: impl FnOnce(&mut Inner) -> PyResult<T>) -> PyResult<T> {
        let mut guard = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        let inner = guard.as_mut().ok_or_else(|| {
            other("the cell is not built (an earlier reset failed): call reset()")
        })?;
        work(inner)
    }

    /// Refuses a cell inherited through a fork: its loop renders on the
    /// parent's device, which the child cannot use (see [`renderer`]).
    fn built_here(&self) -> PyResult<()> {
        if self.built_in_pid == std::process::id() {
            return Ok(());
        }
        Err(crate::work::forked(self.built_in_pid))
    }

    fn scenario_now(&self, seed: Option<u64>, extra: &[String]) -> PyResult<Scenario> {
        let mut sets = self
            .overrides
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone();
        sets.extend_from_slice(extra);
        if let Some(seed) = seed {
            sets.push(format!("seed={seed}"));
        }
        convert::load_scenario(self.path.as_deref(), &sets)
    }
}

impl Drop for Cell {
    /// A cell inherited through a fork is leaked, not dropped: releasing
    /// its GPU objects would wait on the parent's rasteriser threads.
    fn drop(&mut self) {
        if self.built_in_pid != std::process::id() {
            let inner = self.inner.get_mut().unwrap_or_else(|p| p.into_inner());
            std::mem::forget(inner.take());
        }
    }
}

#[pymethods]
impl Cell {
    #[new]
    #[pyo3(signature = (scenario=None, overrides=None, seed=None, render=None))]
    fn new(
        py: Python<'_>,
        scenario: Option<PathBuf>,
        overrides: Option<&Bound<'_, PyAny>>,
        seed: Option<i128>,
        render: Option<Vec<String>>,
    ) -> PyResult<Self> {
        let seed = convert::seed(seed)?;
        let sets = convert::overrides(overrides, seed)?;
        let loaded = convert::load_scenario(scenario.as_deref(), &sets)?;
        let path = scenario.clone();
        let inner =
            py.detach(|| catch(|| Inner::build(&loaded, path.as_deref(), render.as_deref())))?;
        Ok(Self {
            path: scenario,
            render,
            overrides: Mutex::new(sets),
            inner: Mutex::new(Some(inner)),
            built_in_pid: std::process::id(),
        })
    }

    /// Rebuilds the loop from the scenario (the arm back at its start,
    /// t = 0) and returns the first observation. `seed` replaces the
    /// scenario's seed from now on; `overrides` are added to the cell's.
    #[pyo3(signature = (seed=None, overrides=None, images=true))]
    fn reset<'py>(
        &self,
        py: Python<'py>,
        seed: Option<i128>,
        overrides: Option<&Bound<'py, PyAny>>,
        images: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        self.built_here()?;
        let seed = convert::seed(seed)?;
        let extra = convert::overrides(overrides, None)?;
        let scenario = self.scenario_now(seed, &extra)?;
        {
            let mut sets = self.overrides.lock().unwrap_or_else(|p| p.into_inner());
            sets.extend(extra);
            if let Some(seed) = seed {
                sets.push(format!("seed={seed}"));
            }
        }
        let path = self.path.clone();
        py.detach(|| {
            catch(|| {
                let mut guard = self.inner.lock().unwrap_or_else(|p| p.into_inner());
                *guard = None;
                *guard = Some(Inner::build(
                    &scenario,
                    path.as_deref(),
                    self.render.as_deref(),
                )?);
                Ok(())
            })
        })?;
        self.observation(py, images)
    }

    /// Commands the arm and advances one camera period; returns the
    /// observation (see `observation()`).
    ///
    /// Give at most one of `joint_velocities` (dof,) rad/s or `twist` (6,)
    /// (vx, vy, vz, wx, wy, wz) with its `frame`: `"world"` is world axes
    /// at the task's tool point (the gripper marker for the stereo task,
    /// the end-effector origin for the eye-in-hand task), `"effector"` the
    /// end-effector's own axes at its origin. A twist is resolved into joint
    /// velocities at the MEASURED joints by the loop's resolution
    /// (`robot::resolve::resolve_twist`, damped least squares with
    /// singularity, joint-limit and velocity-limit handling); its statuses
    /// are `observation["resolve"]`. With neither, the joints are commanded
    /// to rest.
    #[pyo3(signature = (joint_velocities=None, twist=None, frame="world", images=true))]
    fn step<'py>(
        &self,
        py: Python<'py>,
        joint_velocities: Option<&Bound<'py, PyAny>>,
        twist: Option<&Bound<'py, PyAny>>,
        frame: &str,
        images: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let action = self.action(py, joint_velocities, twist, frame)?;
        self.with_inner(py, |inner| inner.step(&action))?;
        self.observation(py, images)
    }

    /// Puts the arm at joint positions `q` (dof,) moving at `q_dot` (dof,;
    /// default at rest) at simulated time `t` (s, default the cell's time
    /// now), then captures and perceives there: returns the observation.
    /// The physics is rebuilt at `q` (the motors hold it, no command); the
    /// task (its tracking, its law, the believed cameras), the faults and
    /// the scenario carry on, the task perceiving this one cycle more, and
    /// the settle timer starts again. The next `step` ends one camera
    /// period after `t`.
    #[pyo3(signature = (q, q_dot=None, t=None, images=true))]
    fn set_state<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        q_dot: Option<&Bound<'py, PyAny>>,
        t: Option<f64>,
        images: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let dof = self.dof()?;
        let q = convert::vector_n(q, dof, "q")?;
        let q_dot = match q_dot.filter(|v| !v.is_none()) {
            Some(v) => convert::vector_n(v, dof, "q_dot")?,
            None => vec![0.0; dof],
        };
        self.with_inner(py, |inner| {
            let t_s = t.unwrap_or_else(|| inner.looped.time_s());
            inner
                .looped
                .set_joint_state(&q, &q_dot, t_s)
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            inner.stepping.next_capture_s = inner.looped.time_s();
            inner.stepping.settling = Settling::new(inner.looped.scenario().task.settle_s);
            inner.observe()
        })?;
        self.observation(py, images)
    }

    /// Changes the task's calibration errors now, without a rebuild:
    /// `overrides` (a dict or a list, as the constructor's) of the stereo
    /// task's `stereo.error_type` and `stereo.error_angle_deg`, or the
    /// eye-in-hand task's `eye_in_hand` intrinsic, hand-eye and depth
    /// errors. The arm, the time, the tracking and the law's state carry
    /// on; the law believes the new cameras from the next step on. Until
    /// the next `reset`, which builds from the cell's scenario again
    /// (unlike `reset(overrides=...)`, nothing sticks). ValueError for a
    /// key that is not one of this task's calibration errors (nothing
    /// changes).
    fn set_calibration_errors(&self, py: Python<'_>, overrides: &Bound<'_, PyAny>) -> PyResult<()> {
        let sets = convert::overrides(Some(overrides), None)?;
        let scenario = self.scenario_now(None, &sets)?;
        self.with_inner(py, |inner| {
            inner
                .looped
                .set_calibration_errors(scenario)
                .map_err(|e| PyValueError::new_err(e.to_string()))
        })
    }

    /// A copy of everything that changes as the cell steps: the physics
    /// world (the arm, its contacts, the time), the task's tracking, belief
    /// and law state, the faults' draws and delayed frames, the sensors'
    /// frame count, and the last observation with its images. `restore`
    /// puts it back: the steps after are those after the save, to the bit.
    fn save(&self, py: Python<'_>) -> PyResult<CellState> {
        let saved = self.with_inner(py, |inner| inner.save())?;
        Ok(CellState {
            t_s: saved.looped.time_s(),
            saved,
        })
    }

    /// Puts the cell back as it was at `state`'s save (from this cell, or
    /// another built from the same scenario and overrides, with the same
    /// `render`), and returns the observation it had then. The state is
    /// kept: restore it as often as asked. ValueError, and nothing
    /// changes, for a state of another scenario.
    #[pyo3(signature = (state, images=true))]
    fn restore<'py>(
        &self,
        py: Python<'py>,
        state: &CellState,
        images: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        self.with_inner(py, |inner| inner.restore(&state.saved))?;
        self.observation(py, images)
    }

    /// The scene as it is now, seen by any camera: `{"rgba": (H, W, 4)
    /// uint8, "depth": (H, W) float32}`, the depth metric along the
    /// camera's optical axis (camera-frame Z, metres; 0 where nothing is
    /// drawn), the TRUE scene with no sensor and no fault (what PyBullet's
    /// `getCameraImage` and MuJoCo's `Renderer` give). `camera` names a
    /// cell camera (None: the first), whose TRUE pose, intrinsics, size and
    /// lens are the defaults; `world_from_camera` (4, 4; camera x right, y
    /// down, z forward), `K` (3, 3) and `size` (width, height) replace
    /// them, and `lens=False` drops the lens (a pinhole view). `depth=False`
    /// skips the depth pass. `segmentation=True` adds "segmentation": (H,
    /// W) int32, the index into `scene_objects` of what each pixel sees,
    /// -1 where nothing is drawn (PyBullet's convention), on the depth
    /// image's pixels. A view with a lens renders colour only (ValueError
    /// with `depth=True` or `segmentation=True`). Does not change the cell:
    /// its next step captures as before.
    #[pyo3(signature = (camera=None, *, world_from_camera=None, K=None, size=None, lens=true, depth=true, segmentation=false))]
    #[allow(non_snake_case, clippy::too_many_arguments)] // Python keyword arguments, `K` as written
    fn render<'py>(
        &self,
        py: Python<'py>,
        camera: Option<&Bound<'py, PyAny>>,
        world_from_camera: Option<&Bound<'py, PyAny>>,
        K: Option<&Bound<'py, PyAny>>,
        size: Option<(i64, i64)>,
        lens: bool,
        depth: bool,
        segmentation: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let size = size
            .map(
                |(width, height)| match (u32::try_from(width), u32::try_from(height)) {
                    (Ok(w), Ok(h)) => Ok((w, h)),
                    _ => Err(PyValueError::new_err(format!(
                        "size: ({width}, {height}): width and height must be 1 to 8192 pixels"
                    ))),
                },
            )
            .transpose()?;
        let names = self.camera_names()?;
        let camera = camera
            .filter(|v| !v.is_none())
            .map(|v| {
                v.extract::<String>().map_err(|_| {
                    PyTypeError::new_err(format!(
                        "camera: expected a camera's name (str) or None, got {}",
                        v.get_type()
                            .name()
                            .map_or_else(|_| "?".into(), |n| n.to_string())
                    ))
                })
            })
            .transpose()?;
        let index = match camera {
            None => 0,
            Some(name) => names.iter().position(|n| *n == name).ok_or_else(|| {
                PyValueError::new_err(format!(
                    "camera: no camera named {name:?} in the cell (it has {names:?})"
                ))
            })?,
        };
        let pose = world_from_camera
            .filter(|v| !v.is_none())
            .map(|v| convert::pose_from(v, "world_from_camera"))
            .transpose()?;
        let intrinsics = K
            .filter(|v| !v.is_none())
            .map(|v| convert::intrinsics(v, "K"))
            .transpose()?;
        let images = self.with_inner(py, |inner| {
            let default = inner.looped.camera_now(index).map_err(runtime_error)?;
            let pinhole = PinholeCamera::new(
                intrinsics.unwrap_or(*default.camera.intrinsics()),
                pose.unwrap_or(*default.camera.world_from_camera()),
            );
            let (width, height) = size.unwrap_or((default.width, default.height));
            let view = RenderCamera {
                distortion: if lens {
                    default.distortion
                } else {
                    Distortion::None
                },
                ..RenderCamera::with_depth_range(pinhole, width, height, default.near, default.far)
                    .map_err(|e| PyValueError::new_err(format!("size or K: {e}")))?
            };
            view.validate().map_err(|e| {
                PyValueError::new_err(format!("size or K, with the camera's lens: {e}"))
            })?;
            let asked: Vec<&str> = [("depth", depth), ("segmentation", segmentation)]
                .into_iter()
                .filter_map(|(key, asked)| asked.then_some(key))
                .collect();
            if !asked.is_empty() && !view.distortion.is_none() {
                let pass: Vec<String> = asked.iter().map(|key| format!("{key}=False")).collect();
                return Err(PyValueError::new_err(format!(
                    "{}: camera {:?} has a lens, whose {} not rendered: pass lens=False (a pinhole view) or {}",
                    asked.join(", "),
                    names[index],
                    match asked.len() {
                        1 => format!("{} is", asked[0]),
                        _ => "depth and segmentation are".to_owned(),
                    },
                    pass.join(", ")
                )));
            }
            let extras = ViewExtras {
                depth,
                segmentation,
            };
            inner
                .looped
                .render_view(&view, extras)
                .map_err(runtime_error)
        })?;
        let ViewImages {
            colour,
            depth: depth_frame,
            segmentation: labels,
        } = images;
        let dict = PyDict::new(py);
        let buffer = Bound::new(
            py,
            FrameBuffer {
                frame: Arc::new(colour),
            },
        )?;
        dict.set_item("rgba", frame_array(buffer)?)?;
        if let Some(d) = depth_frame {
            let (h, w) = (d.height as usize, d.width as usize);
            let array =
                numpy::PyArrayMethods::reshape(&numpy::PyArray1::from_vec(py, d.data), [h, w])?;
            dict.set_item("depth", array)?;
        }
        if let Some(labels) = labels {
            let (h, w) = (labels.height as usize, labels.width as usize);
            // 0 (nothing) becomes -1 and instance k + 1 becomes k.
            let indices: Vec<i32> = labels.data.iter().map(|&l| l as i32 - 1).collect();
            let array =
                numpy::PyArrayMethods::reshape(&numpy::PyArray1::from_vec(py, indices), [h, w])?;
            dict.set_item("segmentation", array)?;
        }
        Ok(dict)
    }

    /// What each instance of the rendered scene is, the labels of
    /// `render(segmentation=True)`: `link NAME` for each visual of an arm
    /// link, `marker NAME`, `floor`, `table`, `plane NAME`, `object point I`, `tag
    /// FAMILY:ID`, `tag post FAMILY:ID` and `card` (the occluding card of
    /// the faults; `render` shows the scene without faults, so there it is
    /// parked under the floor).
    #[getter]
    fn scene_objects(&self, py: Python<'_>) -> PyResult<Vec<String>> {
        self.with_inner(py, |inner| Ok(inner.looped.scene_objects().to_vec()))
    }

    /// Runs `n` steps in Rust with the same action (a twist is re-resolved
    /// at every step's measured joints), without building observations;
    /// returns the wall time in seconds. For benchmarks (the cost of a
    /// Python `step` against the same step in Rust) and open-loop moves.
    /// Ctrl-C stops it after the step under way (the cell stays where that
    /// step left it) and raises KeyboardInterrupt.
    #[pyo3(signature = (n, joint_velocities=None, twist=None, frame="world"))]
    fn step_many(
        &self,
        py: Python<'_>,
        n: i128,
        joint_velocities: Option<&Bound<'_, PyAny>>,
        twist: Option<&Bound<'_, PyAny>>,
        frame: &str,
    ) -> PyResult<f64> {
        let n = convert::count(n, "n")?;
        self.built_here()?;
        let action = self.action(py, joint_velocities, twist, frame)?;
        let pending = Pending::default();
        let cancel = pending.cancel.clone();
        interruptible(py, &pending, || {
            self.on_built(|inner| {
                let start = Instant::now();
                for _ in 0..n {
                    if cancel.is_cancelled() {
                        break;
                    }
                    inner.step(&action)?;
                }
                Ok(start.elapsed().as_secs_f64())
            })
        })
    }

    /// The observation now: a dict with
    ///
    /// - `t` (s), `q`, `q_dot` (dof,) measured joint positions and velocities;
    /// - `true_error`: `{"position_m", "rotation_rad"}` (the simulator's
    ///   TRUE error, which no law sees; rotation 0 for the stereo task),
    ///   `within_tolerance`, `converged` (within tolerance for
    ///   `task.settle_s`, or now when it is 0);
    /// - `features`: what the task perceived this cycle, exactly as a
    ///   Python law gets it (stereo: `image` θ, `target` θ_d; wrist: `ids`,
    ///   `current_px`, `reference_px`), or None when it measured too little
    ///   (`status`, `detail` say why); `by_camera`: the same per camera;
    /// - `belief`: what the law believes (as a Python law gets it), once known;
    /// - `status`, `detail`, `delivery` (`delivered`, `frame_dropped`,
    ///   `delaying`), `image_error_px`;
    /// - `law_twist`: the built-in law's twist (6,) and `law_frame`, or None;
    /// - `resolve`: the last twist action's resolution (`velocities`,
    ///   `statuses`, `condition_number`, `halted`), or None;
    /// - `images` (when `images=True`), for the cameras rendered whole
    ///   (`render`): camera name → read-only (H, W, 4)
    ///   uint8 RGBA array viewing the rendered frame without a copy (a
    ///   strided view when rows are padded: 640 px rows are not).
    #[pyo3(signature = (images=true))]
    fn observation<'py>(&self, py: Python<'py>, images: bool) -> PyResult<Bound<'py, PyDict>> {
        let guard = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        let inner = guard
            .as_ref()
            .ok_or_else(|| other("the cell is not built: call reset()"))?;
        let o = inner
            .stepping
            .observed
            .as_ref()
            .ok_or_else(|| other("no observation yet"))?;
        let d = PyDict::new(py);
        d.set_item("t", o.t_s)?;
        d.set_item("q", convert::vector(py, o.q.as_slice()))?;
        d.set_item("q_dot", convert::vector(py, o.q_dot.as_slice()))?;
        let e = PyDict::new(py);
        e.set_item("position_m", o.true_error.position_m)?;
        e.set_item("rotation_rad", o.true_error.rotation_rad)?;
        d.set_item("true_error", e)?;
        d.set_item("within_tolerance", o.within)?;
        d.set_item("converged", o.converged)?;
        d.set_item("status", &o.status)?;
        d.set_item("detail", &o.detail)?;
        d.set_item("delivery", o.delivery)?;
        d.set_item("image_error_px", o.image_error_px)?;
        let by_camera = PyDict::new(py);
        if let Some((f, _)) = &o.stereo {
            d.set_item("features", stereo_features(py, f)?)?;
            let cell = inner.looped.cell();
            let names = cell
                .stereo
                .as_ref()
                .map(|stereo| stereo.cameras.map(|i| cell.cameras[i].name.clone()))
                .unwrap_or_default();
            for (i, name) in names.into_iter().enumerate() {
                let c = PyDict::new(py);
                c.set_item(
                    "gripper",
                    convert::vector(py, &f.image.as_slice()[2 * i..2 * i + 2]),
                )?;
                c.set_item(
                    "target",
                    convert::vector(py, &f.target.as_slice()[2 * i..2 * i + 2]),
                )?;
                by_camera.set_item(name, c)?;
            }
            d.set_item("by_camera", by_camera)?;
        } else if let Some((f, _)) = &o.wrist {
            let features = eye_in_hand_features(py, f)?;
            let cell = inner.looped.cell();
            if let Some(wrist) = &cell.eye_in_hand {
                by_camera.set_item(&cell.cameras[wrist.camera].name, features.copy()?)?;
            }
            d.set_item("features", features)?;
            d.set_item("by_camera", by_camera)?;
        } else {
            d.set_item("features", py.None())?;
            d.set_item("by_camera", py.None())?;
        }
        match (
            &inner.stepping.stereo_belief,
            &inner.stepping.eye_in_hand_belief,
        ) {
            (Some(b), _) => d.set_item("belief", stereo_belief(py, b)?)?,
            (_, Some(b)) => d.set_item("belief", eye_in_hand_belief(py, b)?)?,
            _ => d.set_item("belief", py.None())?,
        }
        match &o.law_command {
            Some(c) => {
                d.set_item(
                    "law_twist",
                    convert::vector(py, c.twist.twist.to_vector6().as_slice()),
                )?;
                d.set_item("law_frame", frame_name(c.twist.frame))?;
            }
            None => {
                d.set_item("law_twist", py.None())?;
                d.set_item("law_frame", py.None())?;
            }
        }
        match &inner.stepping.resolved {
            Some(r) => d.set_item("resolve", resolution(py, r)?)?,
            None => d.set_item("resolve", py.None())?,
        }
        if images {
            d.set_item("images", images_dict(py, inner)?)?;
        }
        Ok(d)
    }

    /// Camera name → the latest frame perception got, as a read-only
    /// (H, W, 4) uint8 RGBA array (no copy).
    fn images<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let guard = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        let inner = guard
            .as_ref()
            .ok_or_else(|| other("the cell is not built: call reset()"))?;
        images_dict(py, inner)
    }

    /// The cameras' parameters, TRUE and BELIEVED: `{"true": {name: cam},
    /// "believed": {name: cam}}`, each cam `{"K" (3, 3), "world_from_camera"
    /// (4, 4), "distortion" (OpenCV's order: k1 k2 p1 p2 k3 for
    /// `plumb_bob`, k1..k4 padded to 5 for `equidistant`),
    /// "distortion_model", "width", "height"}`; the wrist camera's also has
    /// `effector_from_camera` (the hand-eye, true or believed) and its
    /// `world_from_camera` is at the arm's measured pose now. The believed
    /// stereo pair is `stereo.error_type` rotated by `stereo.error_angle_deg`,
    /// the believed wrist camera carries the `malis` intrinsic and hand-eye
    /// errors.
    fn cameras<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let guard = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        let inner = guard
            .as_ref()
            .ok_or_else(|| other("the cell is not built: call reset()"))?;
        let looped = &inner.looped;
        let (cell, scenario) = (looped.cell(), looped.scenario());
        let world_from_link = looped.state().world_from_link;
        let truth = PyDict::new(py);
        let believed = PyDict::new(py);
        // Every camera, TRUE and as believed before the task's errors; the
        // task's own cameras then carry its injected errors.
        for camera in &cell.cameras {
            let size = Some(camera.size);
            let pose = "world_from_camera";
            let true_camera = camera.truth.pinhole(&world_from_link);
            truth.set_item(&camera.name, convert::camera(py, &true_camera, pose, size)?)?;
            let belief = camera.believed.model().pinhole(&world_from_link);
            believed.set_item(&camera.name, convert::camera(py, &belief, pose, size)?)?;
        }
        if let Some(stereo) = &cell.stereo {
            let stereo_task = &scenario.stereo;
            let rig = believed_rig(
                stereo.believed.model(),
                &stereo_task
                    .error_type
                    .miscalibrations(stereo_task.error_angle_deg.to_radians()),
            )
            .map_err(other)?;
            for (i, index) in stereo.cameras.into_iter().enumerate() {
                let camera = &cell.cameras[index];
                believed.set_item(
                    &camera.name,
                    convert::camera(
                        py,
                        &rig.model().cameras[i],
                        "world_from_camera",
                        Some(camera.size),
                    )?,
                )?;
            }
        }
        if let Some(wrist) = &cell.eye_in_hand {
            let camera = &cell.cameras[wrist.camera];
            let world_from_effector = world_from_link[cell.effector_link.0];
            let effector_from_camera = world_from_effector.inverse()
                * camera.truth.mount.world_from_camera(&world_from_link);
            let wrist_true = truth
                .get_item(&camera.name)?
                .ok_or_else(|| other("no camera"))?;
            wrist_true.set_item(
                "effector_from_camera",
                convert::pose(py, &effector_from_camera),
            )?;
            let belief = camera.believed.model();
            let mounted = PinholeCamera::new(
                belief.intrinsics,
                world_from_effector.inverse() * belief.mount.world_from_camera(&world_from_link),
            );
            let m = &scenario.eye_in_hand;
            if let Some(axis) = Unit::try_new(Vector3::from(m.hand_eye_rotation_axis), 1e-12) {
                let miscalibration = HandEyeMiscalibration {
                    fx: m.fx_error,
                    fy: m.fy_error,
                    du_px: m.principal_point_shift_px[0],
                    dv_px: m.principal_point_shift_px[1],
                    rotation: Rotation3::from_axis_angle(
                        &axis,
                        m.hand_eye_rotation_deg.to_radians(),
                    ),
                    translation_m: Vector3::from(m.hand_eye_translation_m),
                };
                if let Ok(b) = miscalibration.believe_mounted(&mounted) {
                    let b = b.model();
                    let in_world = b.with_pose(world_from_effector * b.world_from_camera());
                    let wrist =
                        convert::camera(py, &in_world, "world_from_camera", Some(camera.size))?;
                    wrist.set_item(
                        "effector_from_camera",
                        convert::pose(py, b.world_from_camera()),
                    )?;
                    believed.set_item(&camera.name, wrist)?;
                }
            }
        }
        // The lenses, true and believed: OpenCV's coefficient order, and the
        // ROS model name.
        for camera in &cell.cameras {
            for (dict, lens) in [
                (&truth, camera.truth.distortion),
                (&believed, camera.believed.distortion),
            ] {
                if let Some(entry) = dict.get_item(&camera.name)? {
                    let mut coefficients = lens.coefficients();
                    coefficients.resize(coefficients.len().max(5), 0.0);
                    entry.set_item("distortion", convert::vector(py, &coefficients))?;
                    entry.set_item("distortion_model", lens.ros_name())?;
                }
            }
        }
        let d = PyDict::new(py);
        d.set_item("true", truth)?;
        d.set_item("believed", believed)?;
        Ok(d)
    }

    /// The scenario exactly as built (seed and overrides applied), as a dict.
    #[getter]
    fn scenario<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let guard = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        let inner = guard
            .as_ref()
            .ok_or_else(|| other("the cell is not built: call reset()"))?;
        convert::serialised(py, inner.looped.scenario())
    }

    /// `"stereo"` or `"eye-in-hand"`.
    #[getter]
    fn task(&self) -> PyResult<&'static str> {
        let guard = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        let inner = guard
            .as_ref()
            .ok_or_else(|| other("the cell is not built: call reset()"))?;
        Ok(inner.looped.scenario().task.kind.label())
    }

    /// The camera names, in frame order.
    #[getter]
    fn camera_names(&self) -> PyResult<Vec<String>> {
        let guard = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        let inner = guard
            .as_ref()
            .ok_or_else(|| other("the cell is not built: call reset()"))?;
        Ok(inner.looped.camera_names().to_vec())
    }

    /// The arm's movable joints: `{"names", "lower", "upper", "velocity",
    /// "effort"}` in configuration order.
    #[getter]
    fn joints<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let guard = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        let inner = guard
            .as_ref()
            .ok_or_else(|| other("the cell is not built: call reset()"))?;
        joints_dict(py, &inner.looped.cell().robot)
    }

    /// Number of movable joints.
    #[getter]
    fn dof(&self) -> PyResult<usize> {
        let guard = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        let inner = guard
            .as_ref()
            .ok_or_else(|| other("the cell is not built: call reset()"))?;
        Ok(inner.looped.cell().robot.dof())
    }

    /// The camera period, s (one `step`).
    #[getter]
    fn period(&self) -> PyResult<f64> {
        let guard = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        let inner = guard
            .as_ref()
            .ok_or_else(|| other("the cell is not built: call reset()"))?;
        Ok(inner.period_s)
    }

    /// Simulated time now, s.
    #[getter]
    fn t(&self) -> PyResult<f64> {
        let guard = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        let inner = guard
            .as_ref()
            .ok_or_else(|| other("the cell is not built: call reset()"))?;
        Ok(inner.looped.time_s())
    }

    fn __repr__(&self) -> String {
        let guard = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        match guard.as_ref() {
            Some(inner) => format!(
                "Cell(scenario={:?}, task={:?}, t={:.3})",
                inner.looped.scenario().name,
                inner.looped.scenario().task.kind.to_string(),
                inner.looped.time_s()
            ),
            None => "Cell(<not built>)".to_owned(),
        }
    }
}

impl Cell {
    /// `resolve_twist` at `q` (default: measured), nothing commanded.
    pub(crate) fn resolve_at<'py>(
        &self,
        py: Python<'py>,
        framed: &FramedTwist,
        q: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let dof = self.dof()?;
        let q = q
            .filter(|q| !q.is_none())
            .map(|q| convert::vector_n(q, dof, "q"))
            .transpose()?;
        let framed = *framed;
        let command = self.with_inner(py, move |inner| {
            let q = q.unwrap_or_else(|| inner.looped.state().q.iter().copied().collect());
            inner.resolve_with(&framed, &q)
        })?;
        resolution(py, &command)
    }

    fn action(
        &self,
        py: Python<'_>,
        joint_velocities: Option<&Bound<'_, PyAny>>,
        twist: Option<&Bound<'_, PyAny>>,
        frame: &str,
    ) -> PyResult<Action> {
        let dof = self.dof()?;
        let _ = py;
        match (
            joint_velocities.filter(|v| !v.is_none()),
            twist.filter(|v| !v.is_none()),
        ) {
            (Some(_), Some(_)) => Err(PyValueError::new_err(
                "give joint_velocities or twist, not both",
            )),
            (Some(v), None) => Ok(Action::Joints(convert::vector_n(
                v,
                dof,
                "joint_velocities",
            )?)),
            (None, Some(t)) => {
                let t = convert::vector_n(t, 6, "twist (vx, vy, vz, wx, wy, wz)")?;
                Ok(Action::Twist(FramedTwist {
                    twist: Twist {
                        linear: Vector3::new(t[0], t[1], t[2]),
                        angular: Vector3::new(t[3], t[4], t[5]),
                    },
                    frame: parse_frame(frame)?,
                }))
            }
            (None, None) => Ok(Action::Joints(vec![0.0; dof])),
        }
    }
}

fn images_dict<'py>(py: Python<'py>, inner: &Inner) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, frame) in &inner.stepping.frames {
        let owner = Bound::new(
            py,
            FrameBuffer {
                frame: frame.clone(),
            },
        )?;
        d.set_item(name, frame_array(owner)?)?;
    }
    Ok(d)
}

/// A resolution as a dict.
pub fn resolution<'py>(py: Python<'py>, r: &JointVelocityCommand) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("velocities", convert::vector(py, r.velocities.as_slice()))?;
    d.set_item("statuses", convert::serialised(py, &r.statuses)?)?;
    d.set_item("condition_number", r.condition_number)?;
    d.set_item("halted", r.halted())?;
    Ok(d)
}

/// Steps every cell of `cells` one camera period, in parallel on Rust
/// threads with the GIL released: cell i with `actions[i]`, the joint
/// velocities (dof,) when `kind` is `"joints"`, a twist (6,) in `frame`
/// when it is `"twist"` (as `Cell.step`). The vectorised Gymnasium env
/// steps its cells with it; read each cell's `observation()` after.
#[pyfunction]
#[pyo3(signature = (cells, actions, kind="twist", frame="world"))]
pub fn step_cells(
    py: Python<'_>,
    cells: Vec<Bound<'_, Cell>>,
    actions: Vec<Bound<'_, PyAny>>,
    kind: &str,
    frame: &str,
) -> PyResult<()> {
    if actions.len() != cells.len() {
        return Err(PyValueError::new_err(format!(
            "actions: {} for {} cells",
            actions.len(),
            cells.len()
        )));
    }
    let cells: Vec<&Cell> = cells.iter().map(|c| c.get()).collect();
    for (i, cell) in cells.iter().enumerate() {
        if cells[..i].iter().any(|other| std::ptr::eq(*other, *cell)) {
            return Err(PyValueError::new_err(format!(
                "cells: cell {i} is in the list twice"
            )));
        }
        cell.built_here()?;
    }
    let actions = cells
        .iter()
        .zip(&actions)
        .map(|(cell, action)| match kind {
            "twist" => cell.action(py, None, Some(action), frame),
            "joints" => cell.action(py, Some(action), None, frame),
            _ => Err(PyValueError::new_err(format!(
                "kind = {kind:?}: expected \"twist\" or \"joints\""
            ))),
        })
        .collect::<PyResult<Vec<Action>>>()?;
    py.detach(|| {
        cells
            .par_iter()
            .zip(&actions)
            .map(|(cell, action)| catch(|| cell.on_built(|inner| inner.step(action))))
            .collect::<PyResult<Vec<()>>>()
    })?;
    Ok(())
}

/// The arm's movable joints as `Cell.joints` gives them.
fn joints_dict<'py>(py: Python<'py>, robot: &RobotModel) -> PyResult<Bound<'py, PyDict>> {
    let joints: Vec<_> = robot
        .configuration_joints
        .iter()
        .map(|&id| robot.joint(id))
        .collect();
    let d = PyDict::new(py);
    d.set_item(
        "names",
        joints.iter().map(|j| j.name.clone()).collect::<Vec<_>>(),
    )?;
    d.set_item(
        "lower",
        convert::vector(
            py,
            &joints.iter().map(|j| j.limits.lower).collect::<Vec<_>>(),
        ),
    )?;
    d.set_item(
        "upper",
        convert::vector(
            py,
            &joints.iter().map(|j| j.limits.upper).collect::<Vec<_>>(),
        ),
    )?;
    d.set_item(
        "velocity",
        convert::vector(
            py,
            &joints.iter().map(|j| j.limits.velocity).collect::<Vec<_>>(),
        ),
    )?;
    d.set_item(
        "effort",
        convert::vector(
            py,
            &joints.iter().map(|j| j.limits.effort).collect::<Vec<_>>(),
        ),
    )?;
    Ok(d)
}

/// What a cell of `scenario` (with `overrides`) is, without building it:
/// `{"task", "dof", "joints" (as `Cell.joints`), "camera_names", "image_shapes"
/// (name → (H, W, 4)), "period", "scenario" (as `load_scenario` gives it)}`. It reads the scenario and the robot and
/// touches no renderer: the Gymnasium env reads its spaces from it, so a
/// process that forks its workers afterwards can still render in them.
#[pyfunction]
#[pyo3(signature = (scenario=None, overrides=None))]
pub fn describe<'py>(
    py: Python<'py>,
    scenario: Option<PathBuf>,
    overrides: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let sets = convert::overrides(overrides, None)?;
    let loaded = convert::load_scenario(scenario.as_deref(), &sets)?;
    let cell = loaded.cell(scenario.as_deref()).map_err(scenario_error)?;
    let d = PyDict::new(py);
    d.set_item("task", loaded.task.kind.label())?;
    d.set_item("dof", cell.robot.dof())?;
    d.set_item("joints", joints_dict(py, &cell.robot)?)?;
    let names: Vec<&str> = cell.cameras.iter().map(|c| c.name.as_str()).collect();
    d.set_item("camera_names", &names)?;
    let shapes = PyDict::new(py);
    for camera in &cell.cameras {
        let (width, height) = camera.size;
        shapes.set_item(&camera.name, (height, width, 4))?;
    }
    d.set_item("image_shapes", shapes)?;
    d.set_item("period", 1.0 / loaded.runtime.camera_hz)?;
    d.set_item("scenario", convert::serialised(py, &loaded)?)?;
    Ok(d)
}

/// Reads and validates a scenario (None: the built-in default) with
/// `overrides` (a dict or a list of "key=value") and `seed`, and returns it
/// as a dict, every key filled in. Raises ScenarioError (a ValueError) with
/// servocell's message for an unknown key or a bad value.
#[pyfunction]
#[pyo3(signature = (scenario=None, overrides=None, seed=None))]
pub fn load_scenario<'py>(
    py: Python<'py>,
    scenario: Option<PathBuf>,
    overrides: Option<&Bound<'py, PyAny>>,
    seed: Option<i128>,
) -> PyResult<Bound<'py, PyAny>> {
    let sets = convert::overrides(overrides, convert::seed(seed)?)?;
    let loaded = convert::load_scenario(scenario.as_deref(), &sets)?;
    convert::serialised(py, &loaded)
}
