//! [`Run`]: one run through the closed loop with every default of
//! `servocell run`, the library's front door.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::{FrameSink, Loop, RunSummary, RuntimeError, TaskLaw, run, run_to_dir};
use crate::cancel::CancelFlag;
use crate::output::{OUTPUTS, OutDir};
use crate::render::Renderer;
use crate::scenario::{Scenario, ScenarioError};
use crate::servo::{EyeInHandBelief, EyeInHandFeatures, ServoLaw, StereoBelief, StereoFeatures};

/// A run of a scenario through the closed loop, configured by its builder
/// methods and started by [`Run::run`]: the scenario's own law unless
/// [`Run::law`] gives another, a renderer of its own unless one is shared,
/// and no files unless [`Run::out`] names a folder (which it then owns as
/// `servocell run --out` does: locked, refused when it holds an earlier
/// run's outputs unless [`Run::overwrite`]).
///
/// ```no_run
/// # fn main() -> Result<(), servocell::RuntimeError> {
/// let summary = servocell::Run::load("stereo", &["stereo.error_angle_deg=8"])?
///     .out("out/stereo")
///     .overwrite(true)
///     .run()?;
/// assert!(summary.converged);
/// # Ok(()) }
/// ```
pub struct Run {
    scenario: Scenario,
    file: Option<PathBuf>,
    law: Option<TaskLaw>,
    out: Option<PathBuf>,
    overwrite: bool,
    renderer: Option<Arc<Renderer>>,
    cancel: CancelFlag,
}

impl Run {
    /// A run of `scenario` (relative paths in it, such as `arm.urdf`, are
    /// taken from the current folder: [`Run::load`] takes them from the
    /// file's).
    pub fn new(scenario: Scenario) -> Self {
        Self {
            scenario,
            file: None,
            law: None,
            out: None,
            overwrite: false,
            renderer: None,
            cancel: CancelFlag::new(),
        }
    }

    /// A run of the scenario file at `name_or_path`, or of a shipped
    /// scenario by name (`stereo`, `wrist`, ..., `benchmark/kim-stereo`),
    /// with `KEY=VALUE` overrides as `--set` takes them
    /// ([`Scenario::load_with_overrides`]).
    pub fn load(name_or_path: impl AsRef<Path>, overrides: &[&str]) -> Result<Self, ScenarioError> {
        let file = name_or_path.as_ref();
        let overrides: Vec<String> = overrides.iter().map(|s| (*s).to_owned()).collect();
        let scenario = Scenario::load_with_overrides(Some(file), &overrides)?;
        Ok(Self {
            file: Some(file.to_path_buf()),
            ..Self::new(scenario)
        })
    }

    /// Takes the scenario's relative paths (`arm.urdf`, calibration files)
    /// from `file`'s folder, the file it was read from (`None`: the current
    /// folder).
    pub fn file(mut self, file: Option<&Path>) -> Self {
        self.file = file.map(Path::to_path_buf);
        self
    }

    /// The scenario as it will run.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Runs `law` instead of the scenario's own ([`TaskLaw`]: its task must
    /// be the scenario's `task.kind`).
    pub fn law(mut self, law: TaskLaw) -> Self {
        self.law = Some(law);
        self
    }

    /// Runs a stereo law of the caller's.
    pub fn stereo_law(
        self,
        law: impl ServoLaw<Features = StereoFeatures, Belief = StereoBelief> + 'static,
    ) -> Self {
        self.law(TaskLaw::Stereo(Box::new(law)))
    }

    /// Runs an eye-in-hand law of the caller's.
    pub fn eye_in_hand_law(
        self,
        law: impl ServoLaw<Features = EyeInHandFeatures, Belief = EyeInHandBelief> + 'static,
    ) -> Self {
        self.law(TaskLaw::EyeInHand(Box::new(law)))
    }

    /// Writes the run's folder into `dir` (created): the frames,
    /// `animation.gif`, `log.csv`, `features.csv`, `summary.json` and the
    /// plots, as `servocell run --out DIR` does.
    pub fn out(mut self, dir: impl Into<PathBuf>) -> Self {
        self.out = Some(dir.into());
        self
    }

    /// Replaces an earlier run's outputs in the [`Run::out`] folder
    /// (without it, such a folder is refused: its later frames would mix
    /// with this run's).
    pub fn overwrite(mut self, overwrite: bool) -> Self {
        self.overwrite = overwrite;
        self
    }

    /// Renders on `renderer` (one device shared by many runs) instead of a
    /// new one.
    pub fn renderer(mut self, renderer: Arc<Renderer>) -> Self {
        self.renderer = Some(renderer);
        self
    }

    /// Stops the run early (its summary says `interrupted`) when `cancel`
    /// is raised, e.g. by [`CancelFlag::on_ctrl_c`].
    pub fn cancel_on(mut self, cancel: CancelFlag) -> Self {
        self.cancel = cancel;
        self
    }

    /// Runs to the end.
    pub fn run(self) -> Result<RunSummary, RuntimeError> {
        self.run_with_progress(&|_| {})
    }

    /// Runs to the end, calling `progress` with the simulated time now and
    /// then.
    pub fn run_with_progress(
        self,
        progress: &(dyn Fn(f64) + Sync),
    ) -> Result<RunSummary, RuntimeError> {
        let cell = self.scenario.cell(self.file.as_deref())?;
        let renderer = match self.renderer {
            Some(renderer) => renderer,
            None => Arc::new(Renderer::new()?),
        };
        let mode = self.scenario.runtime.mode;
        let looped = match self.law {
            Some(law) => Loop::build_with_law(self.scenario, cell, renderer, law)?,
            None => Loop::build(self.scenario, cell, renderer)?,
        };
        // The loop is built (its reference image rendered, its task's
        // markers found): only now is the folder claimed, owned until the
        // run is written (an error on the way removes it again if it is
        // empty), so that a run that cannot start leaves an earlier run's
        // outputs in place even with `--overwrite`.
        let claimed = match &self.out {
            Some(dir) => Some(OutDir::claim(dir, OUTPUTS, self.overwrite)?),
            None => None,
        };
        let summary = match &self.out {
            Some(dir) => run_to_dir(looped, dir, progress, &self.cancel)?,
            None => {
                let scenario = looped.scenario.clone();
                let adapter = looped.camera.adapter();
                let (warnings, repairs) = (
                    looped.cell.robot.warnings().to_vec(),
                    looped.physics.repaired_links().to_vec(),
                );
                let record = run(looped, mode, &mut FrameSink::none(), progress, &self.cancel)?;
                RunSummary::new(&scenario, &record, adapter).with_robot(&warnings, &repairs)
            }
        };
        drop(claimed);
        Ok(summary)
    }
}
