//! Kim's Section V through the full loop: a sample of the kinematic
//! sweep's cases (laws × miscalibration types × angles) run from a few
//! dozen start points the arm can reach, with the arm in Rapier, the
//! images rendered and the markers detected; each start is also run
//! kinematically (the same law, rig and start as `sweep stereo`) so the
//! two can be compared start by start.
//!
//! Case `id` is one run: law × type × angle × start, the start innermost.
//! The starts are drawn from the seed and the scenario alone, and a run is
//! in lockstep, so a case's result depends on the parameters and its id
//! only ([`crate::experiment::shard`]).

use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;

use nalgebra::{DVector, Point3};
use serde::{Deserialize, Serialize};

use super::Completed;
use super::grid::Grid;
use super::params::{self, DEFAULT_SEED, ParamError};
use super::shard::{JournalError, ShardRun, Timing};
use super::stereo::{EarlyExit, PointPlant, RotationSweep, StereoOutcome, StereoSetup, simulate};
use super::tables::{display, display_or_empty, write_csv};
use crate::camera::CameraError;
use crate::camera::calibration::{MiscalibrationType, believed_rig};
use crate::cancel::CancelFlag;
use crate::image::ImageError;
use crate::output::{OutputError, write_atomic, write_png_atomic};
use crate::plot::{Panel, Series, SmallMultiples};
use crate::render::{RenderError, Renderer};
use crate::robot::RobotError;
use crate::robot::ik::{self, IkGoal};
use crate::runtime::{
    self, ArmState, CameraStage, FrameSink, Loop, Mode, RunSummary, RuntimeError,
};
use crate::scenario::{Cell, NotStereoTask, Scenario, ScenarioError};
use crate::servo::kim::{KimLaw, KimSetupError};
use crate::vision::{ColorClass, Detector, DetectorParams, VisionError};

/// The sample and how its kinematic twin is integrated.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsSweep {
    /// Laws to compare.
    pub laws: Vec<KimLaw>,
    /// Miscalibration types.
    pub types: Vec<MiscalibrationType>,
    /// Rotation angles, degrees.
    pub angles_deg: Vec<f64>,
    /// Start points (reachable by the arm and seen by both cameras).
    pub starts: usize,
    /// Seed of the start points.
    pub seed: u64,
    /// The kinematic plant of the comparison (the kinematic sweep's).
    pub plant: PointPlant,
}

/// One start of one case.
#[derive(Clone, Debug)]
pub struct PhysicsRow {
    /// The law.
    pub law: KimLaw,
    /// The type.
    pub miscalibration: MiscalibrationType,
    /// The angle, degrees.
    pub angle_deg: f64,
    /// Index of the start in the sample.
    pub start: usize,
    /// The start relative to the target, world frame, m.
    pub start_offset_m: [f64; 3],
    /// The kinematic outcome from the same start.
    pub kinematic: StereoOutcome,
    /// The full loop's summary.
    pub physics: RunSummary,
}

/// What one run came to: a case's line of the sweep's journal.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsRecord {
    /// The start relative to the target, world frame, m.
    pub start_offset_m: [f64; 3],
    /// The kinematic outcome from the same start.
    pub kinematic: StereoOutcome,
    /// Whether the full loop converged.
    pub converged: bool,
    /// The loop's TRUE position error at the end, m.
    pub final_error_m: f64,
    /// Why the loop stopped (`RunSummary::stop_reason`).
    pub stop_reason: String,
    /// From which time on the error stayed within tolerance, s.
    pub time_to_converge_s: Option<f64>,
}

/// One run as the report shows it.
#[derive(Clone, Debug)]
pub struct PhysicsResult {
    /// The law.
    pub law: KimLaw,
    /// The type.
    pub miscalibration: MiscalibrationType,
    /// The angle, degrees.
    pub angle_deg: f64,
    /// Index of the start in the sample.
    pub start: usize,
    /// What it came to.
    pub record: PhysicsRecord,
}

impl PhysicsRow {
    /// The row's journal record.
    pub fn record(&self) -> PhysicsRecord {
        PhysicsRecord {
            start_offset_m: self.start_offset_m,
            kinematic: self.kinematic,
            converged: self.physics.converged,
            final_error_m: self.physics.final_error_m,
            stop_reason: self.physics.stop_reason.to_owned(),
            time_to_converge_s: self.physics.time_to_converge_s,
        }
    }
}

/// A physics sweep's parameters: the sample, the scenario it runs in (as
/// loaded, overrides applied) and that scenario's tolerance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsSweepParams {
    /// The sample.
    pub sweep: PhysicsSweep,
    /// Converged = within this distance, m (`task.tolerance_m`).
    pub tolerance_m: f64,
    /// The scenario, for the check that shards ran the same one.
    pub scenario: serde_json::Value,
}

impl PhysicsSweepParams {
    /// The parameters of `sweep` in `scenario`.
    pub fn new(sweep: &PhysicsSweep, scenario: &Scenario) -> Result<Self, serde_json::Error> {
        Ok(Self {
            sweep: sweep.clone(),
            tolerance_m: scenario.task.tolerance_m,
            scenario: serde_json::to_value(scenario)?,
        })
    }
}

/// Why a physics sweep stopped: its cell, its start points or a case could
/// not be set up or run, or the journal could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PhysicsSweepError {
    /// The scenario does not resolve into a cell.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The scenario's task is not the stereo task.
    #[error(transparent)]
    NotStereo(#[from] NotStereoTask),
    /// The arm's kinematics refused a configuration.
    #[error(transparent)]
    Robot(#[from] RobotError),
    /// A start could not be rendered.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// A rendered frame is not an image.
    #[error(transparent)]
    Image(#[from] ImageError),
    /// The detector could not be set up.
    #[error(transparent)]
    Vision(#[from] VisionError),
    /// A believed rig could not be built.
    #[error(transparent)]
    Camera(#[from] CameraError),
    /// A Kim controller could not be built.
    #[error(transparent)]
    KimSetup(#[from] KimSetupError),
    /// A run through the loop could not be built or run.
    #[error(transparent)]
    Runtime(Box<RuntimeError>),
    /// The sweep's start check finds balls by their colour: a tag marker
    /// or a taught target (a place, not drawn) cannot pass it.
    #[error(
        "sweep stereo --mode physics samples starts where both balls are in view: its markers must be balls and its target a marker (stereo.target = \"marker\"), not {0}"
    )]
    NotBalls(String),
    /// Fewer start points qualify than the sweep asks for.
    #[error(
        "only {found} of the {wanted} start points asked for are reachable with the marker in both views"
    )]
    TooFewStarts {
        /// The starts that qualify.
        found: usize,
        /// The starts asked for.
        wanted: usize,
    },
    /// The journal could not be written.
    #[error(transparent)]
    Journal(#[from] JournalError),
}

impl From<RuntimeError> for PhysicsSweepError {
    fn from(error: RuntimeError) -> Self {
        PhysicsSweepError::Runtime(Box::new(error))
    }
}

/// What every run of a sweep shares: the cell, its kinematic task and the
/// start points.
struct Prepared {
    cell: Cell,
    task: StereoSetup,
    starts: Vec<Point3<f64>>,
}

impl Default for PhysicsSweep {
    /// Global and local Newton, the type -y/+y at 3°, 7° and 11°, 24
    /// starts from seed 1, the default plant.
    fn default() -> Self {
        Self {
            laws: vec![KimLaw::GlobalNewton, KimLaw::LocalNewton],
            types: vec![MiscalibrationType::OUTWARD],
            angles_deg: Self::DEFAULT_ANGLES_DEG.values(),
            starts: Self::DEFAULT_STARTS,
            seed: DEFAULT_SEED,
            plant: PointPlant::DEFAULT,
        }
    }
}

impl PhysicsSweep {
    /// The sweep's name in a journal.
    pub const NAME: &str = "stereo-physics";

    /// The rotation angles by default, degrees.
    pub const DEFAULT_ANGLES_DEG: Grid = Grid {
        start: 3.0,
        stop: 11.0,
        step: 4.0,
    };
    /// Start points by default.
    pub const DEFAULT_STARTS: usize = 24;
    /// The most start points.
    pub const MAX_STARTS: usize = 1000;

    /// `starts` when it is from 1 to [`PhysicsSweep::MAX_STARTS`]; else
    /// the error of parameter `starts`.
    pub fn check_starts(starts: usize) -> Result<usize, ParamError> {
        params::count("starts", starts, 1, Self::MAX_STARTS)
    }

    /// An error naming the first parameter out of its bounds: the
    /// kinematic twin's plant ([`PointPlant::validate`]), then the laws,
    /// types and angles (as [`RotationSweep`] checks them) and the starts.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.plant.validate()?;
        RotationSweep::check_laws(&self.laws)?;
        RotationSweep::check_types(&self.types)?;
        RotationSweep::check_angles(&self.angles_deg)?;
        Self::check_starts(self.starts)?;
        Ok(())
    }

    /// Runs in the sample.
    pub fn run_count(&self) -> usize {
        self.laws.len() * self.types.len() * self.angles_deg.len() * self.starts
    }

    /// The law, type, angle and start index of case `id`.
    pub fn case(&self, id: usize) -> (KimLaw, MiscalibrationType, f64, usize) {
        let angles = self.angles_deg.len();
        let per_type = angles * self.starts;
        let per_law = self.types.len() * per_type;
        (
            self.laws[id / per_law],
            self.types[id / per_type % self.types.len()],
            self.angles_deg[id / self.starts % angles],
            id % self.starts,
        )
    }

    /// The report's row of case `id`.
    pub fn result(&self, id: usize, record: PhysicsRecord) -> PhysicsResult {
        let (law, miscalibration, angle_deg, start) = self.case(id);
        PhysicsResult {
            law,
            miscalibration,
            angle_deg,
            start,
            record,
        }
    }

    /// The start points: uniform in the scenario's start ball, kept when
    /// the arm reaches them from `arm.joints` and the detector finds both
    /// the gripper marker and the target in both rendered stereo frames
    /// with the arm there (the arm can hide either).
    pub fn sample_starts(
        &self,
        scenario: &Scenario,
        cell: &Cell,
        renderer: &Arc<Renderer>,
    ) -> Result<Vec<Point3<f64>>, PhysicsSweepError> {
        let task = kinematic_task(scenario, cell)?;
        Self::check_markers(scenario)?;
        let stereo_cell = cell.stereo()?;
        let world_from_link = |q: &[f64]| {
            cell.robot
                .forward_kinematics(q, &cell.world_from_base)
                .map(|poses| poses.world_from_link)
        };
        let mut camera = CameraStage::new(
            renderer.clone(),
            scenario,
            cell,
            &world_from_link(&cell.initial_joints)?,
        )?;
        let mut detector = Detector::new(
            &[
                ColorClass::named(&cell.markers[stereo_cell.markers[0]].color)?,
                ColorClass::named(&cell.markers[stereo_cell.markers[1]].color)?,
            ],
            DetectorParams::default(),
        )?;
        let stereo = stereo_cell
            .cameras
            .map(|index| camera.position(camera.views().of(index)));
        let mut starts = Vec::with_capacity(self.starts);
        for candidate in task.sample_starts(self.starts * 20, self.seed) {
            if starts.len() == self.starts {
                break;
            }
            let Ok(Ok(q)) = ik::solve(
                &cell.robot,
                &cell.world_from_base,
                stereo_cell.tool_point.link,
                &IkGoal::Point {
                    point_in_link: stereo_cell.tool_point.point_in_link,
                    target: candidate,
                },
                &scenario.arm.joints,
            ) else {
                continue;
            };
            let dof = q.len();
            let state = ArmState {
                t_s: 0.0,
                q: DVector::from_vec(q.clone()),
                q_dot: DVector::zeros(dof),
                world_from_link: world_from_link(&q)?,
                saturated: Vec::new(),
                recent_links: Default::default(),
            };
            let capture = camera.capture(cell, state, None)?;
            let mut seen = true;
            for index in stereo {
                let view = capture.frames[index].rgba_view()?;
                let detections = detector.detect(&view);
                seen &= (0..2).all(|class| detections.marker_status(class).measured().is_some());
            }
            if seen {
                starts.push(candidate);
            }
        }
        Ok(starts)
    }

    /// The sweep's start check finds balls by their colour: `scenario`'s
    /// stereo markers must be balls and its target a marker.
    ///
    /// # Errors
    /// [`PhysicsSweepError::NotBalls`] naming the tag or the taught target.
    pub fn check_markers(scenario: &Scenario) -> Result<(), PhysicsSweepError> {
        let stereo = &scenario.stereo;
        if stereo.target == crate::scenario::StereoTarget::Taught {
            return Err(PhysicsSweepError::NotBalls(
                "a taught target (stereo.target = \"taught\")".to_owned(),
            ));
        }
        let tag = scenario
            .markers
            .iter()
            .filter(|m| [&stereo.tool_marker, &stereo.target_marker].contains(&&m.name))
            .find_map(|m| m.tag.as_ref().map(|tag| (&m.name, tag)));
        match tag {
            Some((name, tag)) => Err(PhysicsSweepError::NotBalls(format!(
                "the tag {}:{} (marker \"{name}\")",
                tag.family, tag.id
            ))),
            None => Ok(()),
        }
    }

    /// The cell, its task and the start points, or an error when fewer
    /// starts than asked for qualify.
    fn prepare(
        &self,
        scenario: &Scenario,
        file: Option<&Path>,
        renderer: &Arc<Renderer>,
    ) -> Result<Prepared, PhysicsSweepError> {
        let cell = scenario.cell(file)?;
        let task = kinematic_task(scenario, &cell)?;
        let starts = self.sample_starts(scenario, &cell, renderer)?;
        if starts.len() < self.starts {
            return Err(PhysicsSweepError::TooFewStarts {
                found: starts.len(),
                wanted: self.starts,
            });
        }
        Ok(Prepared { cell, task, starts })
    }

    /// Runs case `id`: its start kinematically and through the full loop.
    fn run_one(
        &self,
        prepared: &Prepared,
        scenario: &Scenario,
        file: Option<&Path>,
        renderer: &Arc<Renderer>,
        id: usize,
    ) -> Result<PhysicsRow, PhysicsSweepError> {
        let (law, miscalibration, angle_deg, index) = self.case(id);
        let Prepared { cell, task, starts } = prepared;
        let start = starts[index];
        let errors = miscalibration.miscalibrations(angle_deg.to_radians());
        let believed = believed_rig(cell.stereo()?.believed.model(), &errors)?;
        let controller = task.controller(law, believed)?;
        let kinematic = simulate(task, &controller, &self.plant, &EarlyExit::none(), start);
        let offset = start - task.target;
        let mut case = scenario.clone();
        case.stereo.law = law;
        case.stereo.error_type = miscalibration;
        case.stereo.error_angle_deg = angle_deg;
        case.stereo.start_offset_m = Some(offset.into());
        case.runtime.frame_stride = 0;
        case.runtime.mode = Mode::Lockstep;
        // Through the full loop: features found in the images.
        case.runtime.features = crate::scenario::FeatureSource::Detected;
        let case_cell = case.cell(file)?;
        let looped = Loop::build(case.clone(), case_cell, renderer.clone())?;
        let record = runtime::run(
            looped,
            Mode::Lockstep,
            &mut FrameSink::none(),
            &|_| {},
            &CancelFlag::new(),
        )?;
        let physics = RunSummary::new(&case, &record, String::new());
        Ok(PhysicsRow {
            law,
            miscalibration,
            angle_deg,
            start: index,
            start_offset_m: offset.into(),
            kinematic,
            physics,
        })
    }

    /// Runs every case from every start, one full loop at a time (the
    /// renderer already uses every core); stops between runs when `cancel`
    /// is set.
    pub fn run(
        &self,
        scenario: &Scenario,
        file: Option<&Path>,
        renderer: Arc<Renderer>,
        on_run_done: &(dyn Fn() + Sync),
        cancel: &CancelFlag,
    ) -> Result<Completed<PhysicsRow>, PhysicsSweepError> {
        let prepared = self.prepare(scenario, file, &renderer)?;
        let mut rows = Vec::new();
        for id in 0..self.run_count() {
            if cancel.is_cancelled() {
                rows.push(None);
                continue;
            }
            rows.push(Some(
                self.run_one(&prepared, scenario, file, &renderer, id)?,
            ));
            on_run_done();
        }
        Ok(Completed::from_options(rows))
    }

    /// Runs a shard's pending cases one after the other, each appended to
    /// its journal as it finishes; stops between runs when `cancel` is set
    /// (a run under way is finished and kept). Returns every case of the
    /// shard done so far (resumed ones included), in id order.
    pub fn run_shard(
        &self,
        scenario: &Scenario,
        file: Option<&Path>,
        renderer: Arc<Renderer>,
        shard: ShardRun<PhysicsRecord>,
        on_run_done: &(dyn Fn() + Sync),
        cancel: &CancelFlag,
    ) -> Result<Completed<(usize, PhysicsRecord)>, PhysicsSweepError> {
        // The starts are sampled (a render per candidate) only when a
        // case is left to run.
        let prepared = if shard.pending.is_empty() {
            None
        } else {
            Some(self.prepare(scenario, file, &renderer)?)
        };
        shard.run(false, cancel, |id| {
            let prepared = prepared.as_ref().expect("prepared when a case is pending");
            let row = self.run_one(prepared, scenario, file, &renderer, id)?;
            on_run_done();
            Ok(row.record())
        })
    }
}

/// The kinematic task of the scenario's cell: its TRUE pair, target, start
/// ball and tolerance.
fn kinematic_task(scenario: &Scenario, cell: &Cell) -> Result<StereoSetup, NotStereoTask> {
    let stereo = cell.stereo()?;
    Ok(StereoSetup {
        rig: stereo.rig,
        target: stereo.target,
        start_radius_m: stereo.start_radius_m,
        tolerance_m: scenario.task.tolerance_m,
    })
}

/// The kinematic outcome's name.
fn outcome_name(outcome: &StereoOutcome) -> &'static str {
    match outcome {
        StereoOutcome::Converged { .. } => "converged",
        StereoOutcome::LeftView { .. } => "left_view",
        StereoOutcome::Halted { .. } => "halted",
        StereoOutcome::Diverged { .. } => "diverged",
        StereoOutcome::NotConverged { .. } => "not_converged",
    }
}

/// The columns of `physics_results.csv`.
const PHYSICS_HEADER: &[&str] = &[
    "law",
    "type",
    "angle_deg",
    "start",
    "offset_x_m",
    "offset_y_m",
    "offset_z_m",
    "kinematic",
    "physics_converged",
    "physics_final_error_m",
    "physics_stop",
    "physics_time_to_converge_s",
];

/// One record of `physics_results.csv`.
#[derive(Serialize)]
struct PhysicsCsvRow<'a> {
    #[serde(serialize_with = "display")]
    law: KimLaw,
    #[serde(rename = "type", serialize_with = "display")]
    miscalibration: MiscalibrationType,
    #[serde(serialize_with = "display")]
    angle_deg: f64,
    start: usize,
    #[serde(serialize_with = "display")]
    offset_x_m: f64,
    #[serde(serialize_with = "display")]
    offset_y_m: f64,
    #[serde(serialize_with = "display")]
    offset_z_m: f64,
    kinematic: &'static str,
    physics_converged: bool,
    #[serde(serialize_with = "display")]
    physics_final_error_m: f64,
    physics_stop: &'a str,
    #[serde(serialize_with = "display_or_empty")]
    physics_time_to_converge_s: Option<f64>,
}

impl<'a> PhysicsCsvRow<'a> {
    fn of(row: &'a PhysicsResult) -> Self {
        let record = &row.record;
        Self {
            law: row.law,
            miscalibration: row.miscalibration,
            angle_deg: row.angle_deg,
            start: row.start,
            offset_x_m: record.start_offset_m[0],
            offset_y_m: record.start_offset_m[1],
            offset_z_m: record.start_offset_m[2],
            kinematic: outcome_name(&record.kinematic),
            physics_converged: record.converged,
            physics_final_error_m: record.final_error_m,
            physics_stop: &record.stop_reason,
            physics_time_to_converge_s: record.time_to_converge_s,
        }
    }
}

/// Writes `physics_results.csv`, `summary.md` and `physics.png` into `dir`:
/// `rows` are the runs done, in id order, `skipped` those that did not run.
pub fn write_physics_report(
    dir: &Path,
    params: &PhysicsSweepParams,
    rows: &[PhysicsResult],
    skipped: usize,
    timing: Timing,
) -> Result<(), OutputError> {
    let sweep = &params.sweep;
    write_csv(
        &dir.join("physics_results.csv"),
        PHYSICS_HEADER,
        rows.iter().map(PhysicsCsvRow::of),
    )?;
    let mut md = physics_summary(params, rows, skipped, timing);
    if sweep.types.len() > 1 {
        md.push_str(&over_the_types(sweep, rows));
    }
    md.push_str(&disagreements(rows));
    write_atomic(&dir.join("summary.md"), md.as_bytes())?;
    write_physics_plot(dir, sweep, rows)
}

/// `summary.md` up to its list of disagreements: the setup and one table
/// row per case.
fn physics_summary(
    params: &PhysicsSweepParams,
    rows: &[PhysicsResult],
    skipped: usize,
    timing: Timing,
) -> String {
    let sweep = &params.sweep;
    let mut md = format!(
        "# Kim's Section V through the full loop\n\n{}{}\n\n\
         Each start is run twice: kinematically (RK4 at dt {} s for {} s, as `sweep stereo`) and \
         through the loop (Rapier arm at 1 kHz, three cameras rendered at 30 Hz, blob detection, \
         the same law and believed rig). Converged = within {} m of the target (TRUE error).\n\n\
         | law | type | angle (deg) | kinematic | physics | only kinematic | only physics |\n|---|---|---|---|---|---|---|\n",
        timing.sentence("runs", rows.len(), 0),
        if skipped > 0 {
            format!(" **Interrupted**: {skipped} runs did not run.")
        } else {
            String::new()
        },
        sweep.plant.dt_s,
        sweep.plant.t_max_s,
        params.tolerance_m,
    );
    for group in groups(rows) {
        let count =
            |f: &dyn Fn(&PhysicsRecord) -> bool| group.iter().filter(|r| f(&r.record)).count();
        let total = group.len();
        let first = group[0];
        let _ = writeln!(
            md,
            "| {} | {} | {} | {}/{total} | {}/{total} | {} | {} |",
            first.law,
            first.miscalibration,
            first.angle_deg,
            count(&|r| r.kinematic.converged()),
            count(&|r| r.converged),
            count(&|r| r.kinematic.converged() && !r.converged),
            count(&|r| !r.kinematic.converged() && r.converged),
        );
    }
    md
}

/// `summary.md`'s list of the runs where kinematics and physics disagree.
fn disagreements(rows: &[PhysicsResult]) -> String {
    let mut md =
        String::from("\nRuns where the two disagree (start offsets in m, world frame):\n\n");
    for row in rows
        .iter()
        .filter(|r| r.record.kinematic.converged() != r.record.converged)
    {
        let record = &row.record;
        let _ = writeln!(
            md,
            "- {} {} {}° start {} [{:.3}, {:.3}, {:.3}]: kinematic {}, physics {} ({}, final error {:.1} mm)",
            row.law,
            row.miscalibration,
            row.angle_deg,
            row.start,
            record.start_offset_m[0],
            record.start_offset_m[1],
            record.start_offset_m[2],
            outcome_name(&record.kinematic),
            if record.converged {
                "converged"
            } else {
                "not converged"
            },
            record.stop_reason,
            record.final_error_m * 1e3,
        );
    }
    md
}

/// The share converged (%) against the angle, kinematic and through the
/// loop, for each law and type, or for each law over all types when the
/// sweep has several: the panels of `physics.png`, one per group.
fn physics_panels(sweep: &PhysicsSweep, rows: &[PhysicsResult]) -> Vec<Panel> {
    let groups: Vec<(KimLaw, Option<MiscalibrationType>)> = if sweep.types.len() > 1 {
        sweep.laws.iter().map(|&law| (law, None)).collect()
    } else {
        sweep
            .laws
            .iter()
            .flat_map(|&law| sweep.types.iter().map(move |&t| (law, Some(t))))
            .collect()
    };
    let (lo, hi) = sweep
        .angles_deg
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let mut panels = Vec::new();
    for (law, miscalibration) in groups {
        let mut series = Vec::new();
        for (what, converged) in [
            (
                KINEMATIC,
                &(|r: &PhysicsRecord| r.kinematic.converged()) as &dyn Fn(&PhysicsRecord) -> bool,
            ),
            (FULL_LOOP, &|r: &PhysicsRecord| r.converged),
        ] {
            let points = sweep
                .angles_deg
                .iter()
                .filter_map(|&angle| {
                    let case: Vec<&PhysicsResult> = rows
                        .iter()
                        .filter(|r| {
                            r.law == law
                                && miscalibration.is_none_or(|t| r.miscalibration == t)
                                && r.angle_deg == angle
                        })
                        .collect();
                    (!case.is_empty()).then(|| {
                        let share = case.iter().filter(|r| converged(&r.record)).count() as f64
                            / case.len() as f64;
                        (angle, 100.0 * share)
                    })
                })
                .collect();
            series.push(Series {
                name: what.to_owned(),
                points,
            });
        }
        panels.push(Panel {
            title: match miscalibration {
                Some(t) => format!("{law}, {t}"),
                None => format!("{law} (all {} types)", sweep.types.len()),
            },
            x_range: (lo - 0.5, hi + 0.5),
            y_range: (-2.0, 102.0),
            series,
        });
    }
    panels
}

/// The two series of every panel of `physics.png`.
const KINEMATIC: &str = "kinematic";
const FULL_LOOP: &str = "full loop";

/// `summary.md`'s table over the types, per law and angle (for a sweep of
/// several types): converged runs kinematically and through the loop.
fn over_the_types(sweep: &PhysicsSweep, rows: &[PhysicsResult]) -> String {
    let mut md = format!(
        "\n## Over the {} types, per law and angle\n\n\
         | law | angle (deg) | kinematic | physics | only kinematic | only physics |\n|---|---|---|---|---|---|\n",
        sweep.types.len()
    );
    for &law in &sweep.laws {
        for &angle in &sweep.angles_deg {
            let cell: Vec<&PhysicsRecord> = rows
                .iter()
                .filter(|r| r.law == law && r.angle_deg == angle)
                .map(|r| &r.record)
                .collect();
            if cell.is_empty() {
                continue;
            }
            let count = |f: &dyn Fn(&PhysicsRecord) -> bool| cell.iter().filter(|r| f(r)).count();
            let total = cell.len();
            let _ = writeln!(
                md,
                "| {law} | {angle} | {}/{total} | {}/{total} | {} | {} |",
                count(&|r| r.kinematic.converged()),
                count(&|r| r.converged),
                count(&|r| r.kinematic.converged() && !r.converged),
                count(&|r| !r.kinematic.converged() && r.converged),
            );
        }
    }
    md
}

/// Writes `physics.png` into `dir`: one panel per law (and type), the
/// kinematic share and the loop's in each, thin lines and hollow markers.
fn write_physics_plot(
    dir: &Path,
    sweep: &PhysicsSweep,
    rows: &[PhysicsResult],
) -> Result<(), OutputError> {
    let legend = [KINEMATIC.to_owned(), FULL_LOOP.to_owned()];
    let panels = physics_panels(sweep, rows);
    let figure = SmallMultiples {
        title: "Section V sample: kinematic against the full loop",
        x_label: "rotation of both believed cameras (deg)",
        y_label: "converged (%)",
        legend: &legend,
        columns: panels.len().min(4),
        panel_size: (340, 300),
    };
    let path = dir.join("physics.png");
    let image = figure
        .render(&panels)
        .map_err(|e| OutputError::encode(&path, e))?;
    write_png_atomic(&path, &image)
}

/// The rows grouped by case, in run order.
fn groups(rows: &[PhysicsResult]) -> Vec<Vec<&PhysicsResult>> {
    let mut groups: Vec<Vec<&PhysicsResult>> = Vec::new();
    for row in rows {
        match groups.last_mut() {
            Some(group)
                if group[0].law == row.law
                    && group[0].miscalibration == row.miscalibration
                    && group[0].angle_deg == row.angle_deg =>
            {
                group.push(row);
            }
            _ => groups.push(vec![row]),
        }
    }
    groups
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sample_is_bounded_naming_the_parameter() {
        let sweep = PhysicsSweep::default();
        assert!(sweep.validate().is_ok());
        assert_eq!(sweep.angles_deg, vec![3.0, 7.0, 11.0]);
        let named = |edit: fn(&mut PhysicsSweep)| {
            let mut sweep = PhysicsSweep::default();
            edit(&mut sweep);
            sweep.validate().unwrap_err().param
        };
        assert_eq!(named(|s| s.starts = 0), "starts");
        assert_eq!(named(|s| s.starts = 1001), "starts");
        assert_eq!(named(|s| s.angles_deg = vec![90.0]), "angles");
        assert_eq!(named(|s| s.types.clear()), "types");
        assert_eq!(named(|s| s.laws = vec![KimLaw::GlobalNewton; 2]), "laws");
        assert_eq!(named(|s| s.plant.vmax_m_s = Some(0.0)), "vmax");
        assert!(PhysicsSweep::check_starts(1000).is_ok());
    }
}
