//! Kim's Section V through the full loop: a sample of the kinematic
//! sweep's cases (laws × miscalibration types × angles) run from a few
//! dozen start points the arm can reach, with the arm in Rapier, the
//! images rendered and the markers detected; each start is also run
//! kinematically (the same law, rig and start as `sweep stereo`) so the
//! two can be compared start by start.

use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;

use nalgebra::{DVector, Point3};
use serde::Serialize;

use super::Completed;
use super::stereo::{EarlyExit, PointPlant, StereoOutcome, StereoSetup, simulate};
use super::tables::{display, display_or_empty, write_csv};
use crate::camera::calibration::{MiscalibrationType, believed_rig};
use crate::cancel::CancelFlag;
use crate::output::{OutputError, write_atomic, write_png_atomic};
use crate::plot::{LineChart, LineStyle, Series};
use crate::render::Renderer;
use crate::robot::ik::{self, IkGoal};
use crate::runtime::{self, ArmState, CameraStage, FrameSink, Loop, Mode, RunSummary};
use crate::scenario::{Cell, Scenario};
use crate::servo::kim::KimLaw;
use crate::vision::{ColorClass, Detector, DetectorParams};

/// The sample and how its kinematic twin is integrated.
#[derive(Clone, Debug)]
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

impl PhysicsSweep {
    /// Runs in the sample.
    pub fn run_count(&self) -> usize {
        self.laws.len() * self.types.len() * self.angles_deg.len() * self.starts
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
    ) -> Result<Vec<Point3<f64>>, String> {
        let task = kinematic_task(scenario, cell)?;
        let stereo_cell = cell.stereo()?;
        let world_from_link = |q: &[f64]| {
            cell.robot
                .forward_kinematics(q, &cell.world_from_base)
                .map(|poses| poses.world_from_link)
                .map_err(|e| e.to_string())
        };
        let mut camera = CameraStage::new(
            renderer.clone(),
            scenario,
            cell,
            &world_from_link(&cell.initial_joints)?,
        )
        .map_err(|e| e.to_string())?;
        let class = |name: &str| ColorClass::named(name).map_err(|e| e.to_string());
        let mut detector = Detector::new(
            &[
                class(&cell.markers[stereo_cell.markers[0]].color)?,
                class(&cell.markers[stereo_cell.markers[1]].color)?,
            ],
            DetectorParams::default(),
        )
        .map_err(|e| e.to_string())?;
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
            };
            let capture = camera
                .capture(cell, state, None)
                .map_err(|e| e.to_string())?;
            let mut seen = true;
            for index in stereo {
                let view = capture.frames[index]
                    .rgba_view()
                    .map_err(|e| e.to_string())?;
                let detections = detector.detect(&view);
                seen &= (0..2).all(|class| detections.marker_status(class).measured().is_some());
            }
            if seen {
                starts.push(candidate);
            }
        }
        Ok(starts)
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
    ) -> Result<Completed<PhysicsRow>, String> {
        let cell = scenario.cell(file).map_err(|e| e.to_string())?;
        let task = kinematic_task(scenario, &cell)?;
        let starts = self.sample_starts(scenario, &cell, &renderer)?;
        if starts.len() < self.starts {
            return Err(format!(
                "only {} of the {} start points asked for are reachable with the marker in both views",
                starts.len(),
                self.starts
            ));
        }
        let mut rows = Vec::new();
        for &law in &self.laws {
            for &miscalibration in &self.types {
                for &angle_deg in &self.angles_deg {
                    let errors = miscalibration.miscalibrations(angle_deg.to_radians());
                    let believed = believed_rig(cell.stereo()?.believed.model(), &errors)
                        .map_err(|e| e.to_string())?;
                    let controller = task.controller(law, believed).map_err(|e| e.to_string())?;
                    for (index, start) in starts.iter().enumerate() {
                        if cancel.is_cancelled() {
                            rows.push(None);
                            continue;
                        }
                        let kinematic =
                            simulate(&task, &controller, &self.plant, &EarlyExit::none(), *start);
                        let offset = start - task.target;
                        let mut case = scenario.clone();
                        case.kim.law = law;
                        case.kim.error_type = miscalibration;
                        case.kim.error_angle_deg = angle_deg;
                        case.kim.start_offset_m = Some(offset.into());
                        case.runtime.frame_stride = 0;
                        case.runtime.mode = Mode::Lockstep;
                        let case_cell = case.cell(file).map_err(|e| e.to_string())?;
                        let looped = Loop::build(case.clone(), case_cell, renderer.clone())
                            .map_err(|e| e.to_string())?;
                        let record = runtime::run(
                            looped,
                            Mode::Lockstep,
                            &mut FrameSink::none(),
                            &|_| {},
                            &CancelFlag::new(),
                        )
                        .map_err(|e| e.to_string())?;
                        let physics = RunSummary::new(&case, &record, String::new());
                        on_run_done();
                        rows.push(Some(PhysicsRow {
                            law,
                            miscalibration,
                            angle_deg,
                            start: index,
                            start_offset_m: offset.into(),
                            kinematic,
                            physics,
                        }));
                    }
                }
            }
        }
        Ok(Completed::from_options(rows))
    }
}

/// The kinematic task of the scenario's cell: its TRUE pair, target, start
/// ball and tolerance.
fn kinematic_task(scenario: &Scenario, cell: &Cell) -> Result<StereoSetup, String> {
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
struct PhysicsCsvRow {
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
    physics_stop: &'static str,
    #[serde(serialize_with = "display_or_empty")]
    physics_time_to_converge_s: Option<f64>,
}

impl PhysicsCsvRow {
    fn of(row: &PhysicsRow) -> Self {
        Self {
            law: row.law,
            miscalibration: row.miscalibration,
            angle_deg: row.angle_deg,
            start: row.start,
            offset_x_m: row.start_offset_m[0],
            offset_y_m: row.start_offset_m[1],
            offset_z_m: row.start_offset_m[2],
            kinematic: outcome_name(&row.kinematic),
            physics_converged: row.physics.converged,
            physics_final_error_m: row.physics.final_error_m,
            physics_stop: row.physics.stop_reason,
            physics_time_to_converge_s: row.physics.time_to_converge_s,
        }
    }
}

/// Writes `physics_results.csv`, `summary.md` and `physics.png` into `dir`.
pub fn write_physics_report(
    dir: &Path,
    sweep: &PhysicsSweep,
    rows: &[PhysicsRow],
    skipped: usize,
    wall_time_s: f64,
) -> Result<(), OutputError> {
    write_csv(
        &dir.join("physics_results.csv"),
        PHYSICS_HEADER,
        rows.iter().map(PhysicsCsvRow::of),
    )?;
    let mut md = physics_summary(sweep, rows, skipped, wall_time_s);
    md.push_str(&disagreements(rows));
    write_atomic(&dir.join("summary.md"), md.as_bytes())?;
    write_physics_plot(dir, sweep, rows)
}

/// `summary.md` up to its list of disagreements: the setup and one table
/// row per case.
fn physics_summary(
    sweep: &PhysicsSweep,
    rows: &[PhysicsRow],
    skipped: usize,
    wall_time_s: f64,
) -> String {
    let mut md = format!(
        "# Kim's Section V through the full loop\n\n{} runs in {wall_time_s:.0} s on {}{}.\n\n\
         Each start is run twice: kinematically (RK4 at dt {} s for {} s, as `sweep stereo`) and \
         through the loop (Rapier arm at 1 kHz, three cameras rendered at 30 Hz, blob detection, \
         the same law and believed rig). Converged = within {} m of the target (TRUE error).\n\n\
         | law | type | angle (deg) | kinematic | physics | only kinematic | only physics |\n|---|---|---|---|---|---|---|\n",
        rows.len(),
        crate::machine::describe(),
        if skipped > 0 {
            format!(" (interrupted: {skipped} runs did not run)")
        } else {
            String::new()
        },
        sweep.plant.dt_s,
        sweep.plant.t_max_s,
        rows.first()
            .map_or(f64::NAN, |row| row.physics.scenario.task.tolerance_m),
    );
    for group in groups(rows) {
        let count = |f: &dyn Fn(&PhysicsRow) -> bool| group.iter().filter(|r| f(r)).count();
        let total = group.len();
        let first = group[0];
        let _ = writeln!(
            md,
            "| {} | {} | {} | {}/{total} | {}/{total} | {} | {} |",
            first.law,
            first.miscalibration,
            first.angle_deg,
            count(&|r| r.kinematic.converged()),
            count(&|r| r.physics.converged),
            count(&|r| r.kinematic.converged() && !r.physics.converged),
            count(&|r| !r.kinematic.converged() && r.physics.converged),
        );
    }
    md
}

/// `summary.md`'s list of the runs where kinematics and physics disagree.
fn disagreements(rows: &[PhysicsRow]) -> String {
    let mut md =
        String::from("\nRuns where the two disagree (start offsets in m, world frame):\n\n");
    for row in rows
        .iter()
        .filter(|r| r.kinematic.converged() != r.physics.converged)
    {
        let _ = writeln!(
            md,
            "- {} {} {}° start {} [{:.3}, {:.3}, {:.3}]: kinematic {}, physics {} ({}, final error {:.1} mm)",
            row.law,
            row.miscalibration,
            row.angle_deg,
            row.start,
            row.start_offset_m[0],
            row.start_offset_m[1],
            row.start_offset_m[2],
            outcome_name(&row.kinematic),
            if row.physics.converged {
                "converged"
            } else {
                "not converged"
            },
            row.physics.stop_reason,
            row.physics.final_error_m * 1e3,
        );
    }
    md
}

/// The share converged (%) against the angle, kinematic and physics, for
/// each law and type: the series of `physics.png`.
fn physics_series(sweep: &PhysicsSweep, rows: &[PhysicsRow]) -> Vec<Series> {
    let mut series = Vec::new();
    for &law in &sweep.laws {
        for &miscalibration in &sweep.types {
            for (what, converged) in [
                (
                    "kinematic",
                    &(|r: &PhysicsRow| r.kinematic.converged()) as &dyn Fn(&PhysicsRow) -> bool,
                ),
                ("physics", &|r: &PhysicsRow| r.physics.converged),
            ] {
                let points = sweep
                    .angles_deg
                    .iter()
                    .filter_map(|&angle| {
                        let case: Vec<&PhysicsRow> = rows
                            .iter()
                            .filter(|r| {
                                r.law == law
                                    && r.miscalibration == miscalibration
                                    && r.angle_deg == angle
                            })
                            .collect();
                        (!case.is_empty()).then(|| {
                            let share = case.iter().filter(|r| converged(r)).count() as f64
                                / case.len() as f64;
                            (angle, 100.0 * share)
                        })
                    })
                    .collect();
                series.push(Series {
                    name: format!("{law} {miscalibration} {what}"),
                    points,
                });
            }
        }
    }
    series
}

/// Writes `physics.png` into `dir`.
fn write_physics_plot(
    dir: &Path,
    sweep: &PhysicsSweep,
    rows: &[PhysicsRow],
) -> Result<(), OutputError> {
    let (lo, hi) = sweep
        .angles_deg
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let chart = LineChart {
        title: "Section V sample: kinematic against the full loop",
        x_label: "rotation of both believed cameras (deg)",
        y_label: "converged (%)",
        x_range: (lo - 0.5, hi + 0.5),
        y_range: (-2.0, 102.0),
        style: LineStyle::Markers,
    };
    let path = dir.join("physics.png");
    let image = chart
        .render(&physics_series(sweep, rows), 900, 520)
        .map_err(|message| OutputError::Encode {
            path: path.clone(),
            message,
        })?;
    write_png_atomic(&path, &image)
}

/// The rows grouped by case, in run order.
fn groups(rows: &[PhysicsRow]) -> Vec<Vec<&PhysicsRow>> {
    let mut groups: Vec<Vec<&PhysicsRow>> = Vec::new();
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
