//! What a run leaves behind: the PNG frames (written on their own thread),
//! `log.csv` (one row per camera cycle), `summary.json`, and the plots of
//! the errors and velocities. Every file is written atomically.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::thread::JoinHandle;

use crossbeam_channel::{Sender, TrySendError, bounded};
use serde::Serialize;

use super::animate::{Animator, RowTap};
use super::control::ControlOutput;
#[cfg(feature = "rerun")]
use super::recording::Recorder;
use super::task::{ImageFeature, TrueError};
use super::timing::LatencyStats;
use super::{
    ArmState, CameraStage, Capture, DeadlineMisses, Delivery, Loop, RunRecord, RuntimeError,
    StopReason,
};
use crate::geometry::Pose;
use crate::output::{OutputError, write_atomic, write_png_atomic};
use crate::physics::InertiaRepair;
use crate::plot::{
    ImagePanel, ImagePath, Layout, LegendPlacement, LineChart, LineStyle, PlotError, Scale, Series,
    decades, image_trajectories,
};
use crate::render::{Frame, RenderError, save_frame_png};
use crate::robot::resolve::ResolveStatus;
use crate::robot::{LinkId, RobotWarning};
use crate::scenario::{Scenario, TaskKind};

/// One camera cycle of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// Simulated time of the capture, s.
    pub t_s: f64,
    /// What the cycle did: the control status (`servoing`,
    /// `no_measurement`, ...) or why perception got nothing
    /// (`frame_dropped`, `delaying`).
    pub status: &'static str,
    /// The status's detail.
    pub detail: String,
    /// Whether the joints were commanded to rest (no fresh command for
    /// `runtime.command_timeout_s`).
    pub held: bool,
    /// The image error the law saw, px (NaN when unmeasured).
    pub image_error_px: f64,
    /// TRUE position error, m.
    pub error_m: f64,
    /// TRUE rotation error, rad (0 for the stereo task).
    pub error_rad: f64,
    /// The commanded twist, world frame (v, ω) (NaN when none).
    pub twist_in_world: [f64; 6],
    /// What resolution did (`no_warning`, `scaled_for_velocity_limit`, ...).
    pub resolve: String,
    /// The Jacobian's condition number (NaN when no command).
    pub condition_number: f64,
    /// `world_from_effector`: the effector link's TRUE pose when the frames
    /// were taken (`malis.effector_link`, the tool flange).
    pub world_from_effector: Pose,
    /// The task's image features, measured and desired (empty when the
    /// cycle perceived nothing).
    pub features: Vec<ImageFeature>,
    /// Measured joint positions.
    pub q: Vec<f64>,
    /// Measured joint velocities.
    pub q_dot: Vec<f64>,
    /// Commanded joint velocities (NaN when none).
    pub command: Vec<f64>,
    /// The configuration indices of the joints whose actuator was
    /// saturated at its effort limit during the last physics step before
    /// the row.
    pub saturated: Vec<usize>,
}

impl Row {
    /// A row for the arm at `state` whose capture had `delivery`, with the
    /// effector link `effector`.
    pub fn new(
        state: &ArmState,
        effector: LinkId,
        delivery: Delivery,
        true_error: TrueError,
    ) -> Self {
        let dof = state.q.len();
        Self {
            t_s: state.t_s,
            status: delivery.name(),
            detail: String::new(),
            held: false,
            image_error_px: f64::NAN,
            error_m: true_error.position_m,
            error_rad: true_error.rotation_rad,
            twist_in_world: [f64::NAN; 6],
            resolve: String::new(),
            condition_number: f64::NAN,
            world_from_effector: state
                .world_from_link
                .get(effector.0)
                .copied()
                .unwrap_or_else(Pose::identity),
            features: Vec::new(),
            q: state.q.iter().copied().collect(),
            q_dot: state.q_dot.iter().copied().collect(),
            command: vec![f64::NAN; dof],
            saturated: state.saturated.clone(),
        }
    }

    /// The `saturated` column: the saturated joints' indices joined by
    /// `;`, empty when none.
    fn saturated_cell(&self) -> String {
        self.saturated
            .iter()
            .map(usize::to_string)
            .collect::<Vec<_>>()
            .join(";")
    }

    /// Adds what the control stage did.
    pub fn fill(&mut self, output: &ControlOutput) {
        self.status = output.status.name();
        self.detail = output.status.detail().replace([',', '\n'], ";");
        self.image_error_px = output.image_error_px;
        self.features.clone_from(&output.features);
        if let Some(twist) = &output.twist_in_world {
            self.twist_in_world.copy_from_slice(twist.as_slice());
        }
        if let Some(command) = &output.command {
            self.command = command.velocities.iter().copied().collect();
            self.condition_number = command.condition_number;
            self.resolve = command
                .statuses
                .iter()
                .map(ResolveStatus::name)
                .collect::<Vec<_>>()
                .join(";");
        }
    }
}

/// A frame set on its way to the PNG writer: its index and, per camera,
/// the name and the frame.
type FrameSet = (u64, NamedFrames);

/// Where the frames go: PNGs at a stride, encoded on a writer thread, and
/// `animation.gif` on a writer thread of its own ([`FrameSink::for_run`]).
pub struct FrameSink {
    stride: u32,
    sender: Option<Sender<FrameSet>>,
    writer: Option<JoinHandle<Result<(), RenderError>>>,
    saved: u64,
    skipped: u64,
    animation: Option<Animator>,
    #[cfg(feature = "rerun")]
    recording: Option<Recorder>,
}

impl FrameSink {
    /// Saves nothing.
    pub fn none() -> Self {
        Self {
            stride: 0,
            sender: None,
            writer: None,
            saved: 0,
            skipped: 0,
            animation: None,
            #[cfg(feature = "rerun")]
            recording: None,
        }
    }

    /// What `servocell run` writes into `dir` for the run of `looped`: the
    /// PNGs at `runtime.frame_stride`, `animation.gif` at
    /// `runtime.animation_stride` (each off when its stride is 0) and the
    /// rerun recording `runtime.rerun` (a relative path taken in `dir`; an
    /// error in a build without the `rerun` feature).
    pub fn for_run(dir: &Path, looped: &Loop) -> Result<Self, RuntimeError> {
        let scenario = &looped.scenario;
        let law = looped.task.law_name();
        let mut sink = Self::to_dir(dir, scenario.runtime.frame_stride);
        sink.animation = Animator::to_file(&dir.join("animation.gif"), scenario, &law);
        if let Some(path) = &scenario.runtime.rerun {
            #[cfg(feature = "rerun")]
            {
                let path = dir.join(path);
                if let Some(parent) = path.parent() {
                    crate::output::prepare_dir(parent)?;
                }
                sink.recording = Some(Recorder::to_file(&path, scenario, &law, &looped.cell.robot));
            }
            #[cfg(not(feature = "rerun"))]
            return Err(RuntimeError::Setup {
                key: "runtime.rerun",
                problem: format!("{}: {}", path.display(), crate::scenario::WITHOUT_RERUN),
            });
        }
        Ok(sink)
    }

    /// The handle the log's rows go to the animation and the recording
    /// through (every row: the tracks are drawn from all of them).
    pub fn rows(&self) -> RowTap {
        let tap = self
            .animation
            .as_ref()
            .map_or_else(RowTap::default, Animator::tap);
        #[cfg(feature = "rerun")]
        let tap = match &self.recording {
            Some(recording) => tap.and(recording.tap()),
            None => tap,
        };
        tap
    }

    /// Frame sets handed to the animation (its frame count once written).
    pub fn animated(&self) -> u64 {
        self.animation.as_ref().map_or(0, Animator::sent)
    }

    /// Saves every `stride`-th frame set into `dir/frames/<camera>/NNNNNN.png`
    /// (nothing when `stride` is 0).
    pub fn to_dir(dir: &Path, stride: u32) -> Self {
        if stride == 0 {
            return Self::none();
        }
        // A few frame sets in flight: enough to overlap encoding with the
        // loop, bounded so a slow disk cannot grow memory.
        let (sender, receiver) = bounded::<FrameSet>(4);
        let dir = dir.to_path_buf();
        let writer = std::thread::spawn(move || {
            for (index, frames) in receiver {
                for (name, frame) in frames.iter() {
                    save_frame_png(&dir, name, index, frame)?;
                }
            }
            Ok(())
        });
        Self {
            stride,
            sender: Some(sender),
            writer: Some(writer),
            saved: 0,
            skipped: 0,
            animation: None,
            #[cfg(feature = "rerun")]
            recording: None,
        }
    }

    /// Whether the capture `index` will be saved or animated (then every
    /// camera must be rendered whole for it).
    pub fn wants(&self, index: u64) -> bool {
        let on = |stride: u32| stride > 0 && index.is_multiple_of(u64::from(stride));
        let recorded = {
            #[cfg(feature = "rerun")]
            {
                self.recording
                    .as_ref()
                    .is_some_and(|r| on(r.image_stride()))
            }
            #[cfg(not(feature = "rerun"))]
            false
        };
        (self.sender.is_some() && on(self.stride))
            || self.animation.as_ref().is_some_and(|a| on(a.stride()))
            || recorded
    }

    /// Offers a capture: saved when its index is on the stride. With
    /// `block`, waits for the writer (lockstep: nothing is lost); without,
    /// a capture the writer has no room for is skipped and counted.
    pub fn offer(&mut self, camera: &CameraStage, capture: &Capture, block: bool) {
        let mut frames = SharedFrames {
            camera,
            capture,
            copied: None,
        };
        if let Some(animation) = &mut self.animation {
            animation.offer(capture, &mut frames, block);
        }
        #[cfg(feature = "rerun")]
        if let Some(recording) = &mut self.recording {
            recording.offer(camera, capture, &mut frames, block);
        }
        let Some(sender) = &self.sender else { return };
        let Some(sent) = send_on_stride(sender, self.stride, capture.index, block, || {
            (capture.index, frames.get())
        }) else {
            return;
        };
        if sent {
            self.saved += 1;
        } else {
            self.skipped += 1;
        }
    }

    /// Frame sets handed to the writer.
    pub fn saved(&self) -> u64 {
        self.saved
    }

    /// Waits for the writers to finish every PNG and the animation. The
    /// work is over from here on: a signal no longer quits the process at
    /// once ([`crate::cancel::begin_writing_outputs`]).
    pub fn finish(&mut self) -> Result<(), RuntimeError> {
        crate::cancel::begin_writing_outputs();
        self.sender = None;
        let animated = self.animation.as_mut().map(Animator::finish);
        #[cfg(feature = "rerun")]
        let recorded = self.recording.as_mut().map(Recorder::finish);
        let pngs = match self.writer.take() {
            Some(writer) => writer.join().unwrap_or_else(|_| {
                Err(RenderError::Write {
                    path: PathBuf::from("frames"),
                    detail: "the PNG writer thread panicked".to_owned(),
                })
            }),
            None => Ok(()),
        };
        pngs?;
        animated.transpose()?;
        #[cfg(feature = "rerun")]
        recorded.transpose()?;
        Ok(())
    }
}

/// A capture's frames named by camera, shared by the writer threads (one
/// copy for the PNGs and the animation).
pub(super) type NamedFrames = Arc<[(String, Frame)]>;

/// A capture's frames, copied once when first asked for.
pub(super) struct SharedFrames<'a> {
    camera: &'a CameraStage,
    capture: &'a Capture,
    copied: Option<NamedFrames>,
}

impl SharedFrames<'_> {
    /// The frames (copied at the first call, shared after).
    pub(super) fn get(&mut self) -> NamedFrames {
        let (camera, capture) = (self.camera, self.capture);
        self.copied
            .get_or_insert_with(|| {
                camera
                    .names()
                    .iter()
                    .cloned()
                    .zip(capture.frames.iter().cloned())
                    .collect()
            })
            .clone()
    }
}

/// Sends `message` to a writer thread when the capture `index` is on
/// `stride`: `None` off the stride, otherwise whether it was sent (with
/// `block`, waiting for room; without, not sent when the writer has none).
pub(super) fn send_on_stride<T>(
    sender: &Sender<T>,
    stride: u32,
    index: u64,
    block: bool,
    message: impl FnOnce() -> T,
) -> Option<bool> {
    if !index.is_multiple_of(u64::from(stride)) {
        return None;
    }
    let message = message();
    Some(if block {
        sender.send(message).is_ok()
    } else {
        match sender.try_send(message) {
            Ok(()) => true,
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => false,
        }
    })
}

/// The summary of a run (`summary.json`).
#[derive(Clone, Debug, Serialize)]
pub struct RunSummary {
    /// The scenario's name.
    pub name: String,
    /// `stereo` or `wrist`.
    pub task: TaskKind,
    /// The law.
    pub law: String,
    /// `lockstep` or `realtime`.
    pub mode: super::Mode,
    /// The scenario's seed.
    pub seed: u64,
    /// Whether the TRUE error ended within tolerance and had stayed there
    /// for `task.settle_s`.
    pub converged: bool,
    /// The TRUE position error at the end, m.
    pub final_error_m: f64,
    /// The TRUE rotation error at the end, deg (wrist task only).
    pub final_rotation_error_deg: Option<f64>,
    /// From which time on the error stayed within tolerance, s.
    pub time_to_converge_s: Option<f64>,
    /// `duration`, `converged`, `features_lost` or `interrupted`.
    pub stop_reason: &'static str,
    /// What was missing when the features were lost.
    pub stop_detail: String,
    /// Whether Ctrl-C stopped the run.
    pub interrupted: bool,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall-clock time of the loop, s.
    pub wall_time_s: f64,
    /// sim_time_s / wall_time_s.
    pub real_time_factor: f64,
    /// All missed deadlines.
    pub deadline_misses: u64,
    /// Missed deadlines per stage.
    pub deadline_misses_by_stage: DeadlineMisses,
    /// Frame sets captured.
    pub frames_captured: u64,
    /// Frame sets dropped by the faults.
    pub frames_dropped: u64,
    /// Frame sets saved as PNG.
    pub frames_saved: u64,
    /// Frames of `animation.gif` (0: none written).
    pub frames_animated: u64,
    /// Cycles by status.
    pub cycles: BTreeMap<&'static str, usize>,
    /// Per stage, ms.
    pub latency_ms: BTreeMap<&'static str, LatencyStats>,
    /// The machine.
    pub machine: String,
    /// The graphics adapter that rendered.
    pub adapter: String,
    /// What the URDF says that loading accepted but that deserves
    /// attention ([`crate::robot::RobotModel::warnings`]), naming the link.
    pub robot_warnings: Vec<RobotWarning>,
    /// The links whose implausible inertia the physics replaced
    /// (`physics.repair_inertia`), and with what.
    pub inertia_repairs: Vec<InertiaRepair>,
    /// Per joint (configuration order), the number of rows of `log.csv`
    /// at which its actuator was saturated at its effort limit.
    pub saturated_rows: Vec<usize>,
    /// The scenario exactly as run.
    pub scenario: Scenario,
}

impl RunSummary {
    /// The summary of `record` for `scenario`.
    pub fn new(scenario: &Scenario, record: &RunRecord, adapter: String) -> Self {
        let tolerance = |row: &super::Row| {
            row.error_m < scenario.task.tolerance_m
                && row.error_rad < scenario.task.tolerance_deg.to_radians()
        };
        let last = record.rows.last();
        let time_to_converge_s = super::Settling::converged_since(
            scenario.task.settle_s,
            record.rows.iter().map(|row| (row.t_s, tolerance(row))),
        );
        let converged = time_to_converge_s.is_some();
        let mut cycles = BTreeMap::new();
        for row in &record.rows {
            *cycles.entry(row.status).or_insert(0) += 1;
        }
        let wrist = scenario.task.kind == TaskKind::Wrist;
        Self {
            name: scenario.name.clone(),
            task: scenario.task.kind,
            law: record.law.clone(),
            mode: scenario.runtime.mode,
            seed: scenario.seed,
            converged,
            final_error_m: last.map_or(f64::NAN, |row| row.error_m),
            final_rotation_error_deg: wrist
                .then(|| last.map_or(f64::NAN, |row| row.error_rad.to_degrees())),
            time_to_converge_s,
            stop_reason: record.stop.name(),
            stop_detail: match &record.stop {
                StopReason::FeaturesLost(detail) => detail.clone(),
                _ => String::new(),
            },
            interrupted: record.stop == StopReason::Interrupted,
            sim_time_s: record.sim_time_s,
            wall_time_s: record.wall_time_s,
            real_time_factor: record.sim_time_s / record.wall_time_s.max(1e-9),
            deadline_misses: record.deadline_misses.total(),
            deadline_misses_by_stage: record.deadline_misses,
            frames_captured: record.frames_captured,
            frames_dropped: record.frames_dropped,
            frames_saved: record.frames_saved,
            frames_animated: record.frames_animated,
            cycles,
            latency_ms: record.timings.summary(),
            machine: crate::machine::describe(),
            adapter,
            robot_warnings: Vec::new(),
            inertia_repairs: Vec::new(),
            saturated_rows: saturated_rows(&record.rows),
            scenario: scenario.clone(),
        }
    }

    /// The summary with what the model and the physics said about the
    /// arm: the URDF's plausibility warnings and the inertia repairs.
    pub fn with_robot(mut self, warnings: &[RobotWarning], repairs: &[InertiaRepair]) -> Self {
        self.robot_warnings = warnings.to_vec();
        self.inertia_repairs = repairs.to_vec();
        self
    }
}

/// Per joint, the rows with that joint saturated.
fn saturated_rows(rows: &[Row]) -> Vec<usize> {
    let dof = rows.first().map_or(0, |row| row.q.len());
    let mut counts = vec![0; dof];
    for row in rows {
        for &joint in &row.saturated {
            if let Some(count) = counts.get_mut(joint) {
                *count += 1;
            }
        }
    }
    counts
}

/// `log.csv`: one row per camera cycle.
pub fn log_csv(rows: &[Row]) -> String {
    let dof = rows.first().map_or(0, |row| row.q.len());
    let mut text = String::from(
        "t_s,status,detail,held,image_error_px,error_m,error_deg,vx,vy,vz,wx,wy,wz,resolve,condition_number,ee_x,ee_y,ee_z,ee_qw,ee_qx,ee_qy,ee_qz",
    );
    for prefix in ["q", "qd", "cmd"] {
        for joint in 0..dof {
            let _ = write!(text, ",{prefix}{joint}");
        }
    }
    text.push_str(",saturated\n");
    for row in rows {
        let _ = write!(
            text,
            "{},{},{},{},{},{},{}",
            row.t_s,
            row.status,
            row.detail,
            row.held,
            row.image_error_px,
            row.error_m,
            row.error_rad.to_degrees()
        );
        for value in row.twist_in_world {
            let _ = write!(text, ",{value}");
        }
        let _ = write!(text, ",{},{}", row.resolve, row.condition_number);
        let (position, rotation) = (
            row.world_from_effector.translation.vector,
            row.world_from_effector.rotation.quaternion().coords,
        );
        // nalgebra stores (x, y, z, w); the log says (w, x, y, z).
        for value in position
            .iter()
            .chain([&rotation[3], &rotation[0], &rotation[1], &rotation[2]])
        {
            let _ = write!(text, ",{value}");
        }
        for value in row.q.iter().chain(&row.q_dot).chain(&row.command) {
            let _ = write!(text, ",{value}");
        }
        let _ = writeln!(text, ",{}", row.saturated_cell());
    }
    text
}

/// `features.csv`: one line per image feature per camera cycle, where it
/// was measured (u, v) and where the law wants it (u*, v*), pixels; NaN
/// when not measured (or the desired place not yet known).
pub fn features_csv(rows: &[Row]) -> String {
    let mut text = String::from("t_s,camera,feature,u_px,v_px,u_star_px,v_star_px\n");
    let nan = nalgebra::Vector2::repeat(f64::NAN);
    for row in rows {
        for feature in &row.features {
            let measured = feature.measured_px.unwrap_or(nan);
            let desired = feature.desired_px.unwrap_or(nan);
            let _ = writeln!(
                text,
                "{},{},{},{},{},{},{}",
                row.t_s, feature.camera, feature.name, measured.x, measured.y, desired.x, desired.y
            );
        }
    }
    text
}

/// Writes `log.csv`, `features.csv`, `summary.json` and the plots into
/// `dir`; returns the paths written.
pub fn write_outputs(
    dir: &Path,
    record: &RunRecord,
    summary: &RunSummary,
) -> Result<Vec<PathBuf>, OutputError> {
    crate::cancel::begin_writing_outputs();
    let mut written = Vec::new();
    let log = dir.join("log.csv");
    write_atomic(&log, log_csv(&record.rows).as_bytes())?;
    written.push(log);
    let features = dir.join("features.csv");
    write_atomic(&features, features_csv(&record.rows).as_bytes())?;
    written.push(features);
    let path = dir.join("summary.json");
    let json = serde_json::to_string_pretty(summary).expect("the summary serialises");
    write_atomic(&path, format!("{json}\n").as_bytes())?;
    written.push(path);
    for (name, chart, series) in plots(record, summary.task) {
        let path = dir.join(name);
        let image = chart_image(&chart, &series).map_err(|e| OutputError::encode(&path, e))?;
        write_png_atomic(&path, &image)?;
        written.push(path);
    }
    let panels = image_panels(&record.rows, &record.camera_sizes);
    if !panels.is_empty() {
        let path = dir.join("image_plane.png");
        let title = format!("image-plane trajectories ({})", record.law);
        let image =
            image_trajectories(&title, &panels, 560).map_err(|e| OutputError::encode(&path, e))?;
        write_png_atomic(&path, &image)?;
        written.push(path);
    }
    Ok(written)
}

/// A chart's owned labels and its y scale (its ranges come from the data).
struct Chart {
    title: String,
    y_label: String,
    y_scale: Scale,
}

fn chart_image(chart: &Chart, series: &[Series]) -> Result<image::RgbImage, PlotError> {
    let finite = || {
        series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|(x, y)| x.is_finite() && y.is_finite())
    };
    let x_max = finite().map(|p| p.0).fold(0.0f64, f64::max).max(1e-3);
    let y_range = match chart.y_scale {
        Scale::Linear => {
            let (y_min, y_max) =
                finite().fold((0.0f64, 0.0f64), |(lo, hi), p| (lo.min(p.1), hi.max(p.1)));
            let pad = ((y_max - y_min) * 0.05).max(1e-6);
            (y_min - pad, y_max + pad)
        }
        Scale::Log => decades(finite().map(|p| p.1)),
    };
    let line_chart = LineChart {
        title: &chart.title,
        x_label: "simulated time (s)",
        y_label: &chart.y_label,
        x_range: (0.0, x_max),
        y_range,
        style: LineStyle::Lines,
    };
    let layout = Layout {
        y_scale: chart.y_scale,
        legend: LegendPlacement::Right,
    };
    line_chart.render_with(series, 900, 480, layout)
}

/// Per camera (in the order the cameras first appear), each feature's
/// measured path through the run and its last desired pixel; the image
/// sizes from `sizes`.
fn image_panels(rows: &[Row], sizes: &[(String, (u32, u32))]) -> Vec<ImagePanel> {
    let mut panels: Vec<(String, Vec<(String, ImagePath)>)> = Vec::new();
    for feature in rows.iter().flat_map(|row| &row.features) {
        let index = match panels
            .iter()
            .position(|(camera, _)| *camera == feature.camera)
        {
            Some(index) => index,
            None => {
                panels.push((feature.camera.clone(), Vec::new()));
                panels.len() - 1
            }
        };
        let paths = &mut panels[index].1;
        let path = match paths.iter().position(|(name, _)| *name == feature.name) {
            Some(index) => &mut paths[index].1,
            None => {
                let path = ImagePath {
                    points: Vec::new(),
                    desired: None,
                };
                paths.push((feature.name.clone(), path));
                &mut paths.last_mut().expect("just pushed").1
            }
        };
        if let Some(pixel) = feature.measured_px {
            path.points.push((pixel.x, pixel.y));
        }
        if let Some(pixel) = feature.desired_px {
            path.desired = Some((pixel.x, pixel.y));
        }
    }
    panels
        .into_iter()
        .map(|(camera, paths)| {
            let paths: Vec<ImagePath> = paths.into_iter().map(|(_, path)| path).collect();
            // A camera of no known size: the extent of its features.
            let extent = || {
                let pixels = paths.iter().flat_map(|p| p.points.iter().chain(&p.desired));
                let (u, v) = pixels.fold((1.0f64, 1.0f64), |(u, v), p| (u.max(p.0), v.max(p.1)));
                (u.ceil() as u32 + 1, v.ceil() as u32 + 1)
            };
            ImagePanel {
                size_px: sizes
                    .iter()
                    .find(|(name, _)| *name == camera)
                    .map_or_else(extent, |(_, size)| *size),
                camera,
                paths,
            }
        })
        .collect()
}

/// The plots of a run: file name, chart, series (NaN points left out).
fn plots(record: &RunRecord, task: TaskKind) -> Vec<(&'static str, Chart, Vec<Series>)> {
    let series = |name: &str, value: &dyn Fn(&Row) -> f64| Series {
        name: name.to_owned(),
        points: record
            .rows
            .iter()
            .map(|row| (row.t_s, value(row)))
            .filter(|(_, y)| y.is_finite())
            .collect(),
    };
    let mut errors = vec![series("position error (mm)", &|row| row.error_m * 1e3)];
    if task == TaskKind::Wrist {
        errors.push(series("rotation error (deg)", &|row| {
            row.error_rad.to_degrees()
        }));
    }
    let axes = ["x", "y", "z"];
    let mut velocities: Vec<Series> = (0..3)
        .map(|i| {
            series(&format!("v{} (mm/s)", axes[i]), &|row| {
                row.twist_in_world[i] * 1e3
            })
        })
        .collect();
    if task == TaskKind::Wrist {
        velocities.extend((0..3).map(|i| {
            series(&format!("w{} (deg/s)", axes[i]), &|row| {
                row.twist_in_world[3 + i].to_degrees()
            })
        }));
    }
    let dof = record.rows.first().map_or(0, |row| row.q.len());
    let joints = (0..dof)
        .map(|j| series(&format!("joint {j}"), &|row| row.q_dot[j]))
        .collect();
    vec![
        (
            "error.png",
            Chart {
                title: "TRUE error".to_owned(),
                y_label: "mm, deg (log scale)".to_owned(),
                y_scale: Scale::Log,
            },
            errors,
        ),
        (
            "image_error.png",
            Chart {
                title: "image error the law sees".to_owned(),
                y_label: "px (log scale)".to_owned(),
                y_scale: Scale::Log,
            },
            vec![series("image error (px)", &|row| row.image_error_px)],
        ),
        (
            "velocities.png",
            Chart {
                title: "commanded twist (world frame)".to_owned(),
                y_label: "mm/s, deg/s".to_owned(),
                y_scale: Scale::Linear,
            },
            velocities,
        ),
        (
            "joints.png",
            Chart {
                title: "measured joint velocities".to_owned(),
                y_label: "rad/s".to_owned(),
                y_scale: Scale::Linear,
            },
            joints,
        ),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;

    fn row(t_s: f64, saturated: Vec<usize>) -> Row {
        let state = ArmState {
            t_s,
            q: DVector::zeros(3),
            q_dot: DVector::zeros(3),
            world_from_link: Vec::new(),
            saturated,
        };
        Row::new(
            &state,
            LinkId(0),
            Delivery::Delivered,
            TrueError {
                position_m: 0.1,
                rotation_rad: 0.0,
            },
        )
    }

    #[test]
    fn image_panels_follow_each_feature_per_camera_and_keep_the_last_desired_pixel() {
        let feature =
            |camera: &str, name: &str, measured: Option<(f64, f64)>, desired: f64| ImageFeature {
                camera: camera.to_owned(),
                name: name.to_owned(),
                measured_px: measured.map(|(u, v)| nalgebra::Vector2::new(u, v)),
                desired_px: Some(nalgebra::Vector2::new(desired, desired)),
            };
        let mut rows = vec![row(0.0, vec![]), row(0.1, vec![]), row(0.2, vec![])];
        rows[0].features = vec![
            feature("wrist", "marker0", Some((1.0, 2.0)), 5.0),
            feature("wrist", "marker1", Some((3.0, 4.0)), 6.0),
        ];
        rows[1].features = vec![
            feature("wrist", "marker0", None, 5.0),
            feature("wrist", "marker1", Some((3.5, 4.5)), 7.0),
        ];
        rows[2].features = vec![feature("stereo_left", "gripper", Some((9.0, 9.0)), 8.0)];
        let panels = image_panels(&rows, &[("wrist".to_owned(), (320, 240))]);
        assert_eq!(panels.len(), 2);
        assert_eq!(
            (panels[0].camera.as_str(), panels[0].size_px),
            ("wrist", (320, 240))
        );
        assert_eq!(panels[0].paths[0].points, vec![(1.0, 2.0)]);
        assert_eq!(panels[0].paths[1].points, vec![(3.0, 4.0), (3.5, 4.5)]);
        assert_eq!(panels[0].paths[1].desired, Some((7.0, 7.0)));
        assert_eq!(panels[1].camera, "stereo_left");
        assert_eq!(panels[1].size_px, (10, 10));
        let csv = features_csv(&rows);
        assert_eq!(csv.lines().count(), 1 + 5);
        assert!(csv.contains("\n0.1,wrist,marker0,NaN,NaN,5,5\n"), "{csv}");
    }

    #[test]
    fn log_csv_lists_the_saturated_joints_of_every_row() {
        let rows = vec![row(0.0, vec![]), row(0.1, vec![0, 2]), row(0.2, vec![2])];
        let csv = log_csv(&rows);
        let lines: Vec<&str> = csv.lines().collect();
        assert!(lines[0].ends_with(",cmd2,saturated"), "{}", lines[0]);
        let last = |line: &str| line.rsplit(',').next().unwrap().to_owned();
        assert_eq!(last(lines[1]), "");
        assert_eq!(last(lines[2]), "0;2");
        assert_eq!(last(lines[3]), "2");
        for line in &lines {
            assert_eq!(line.split(',').count(), lines[0].split(',').count());
        }
        assert_eq!(saturated_rows(&rows), vec![1, 0, 2]);
        assert_eq!(saturated_rows(&[]), Vec::<usize>::new());
    }
}
