//! The camera stage: the cell's scene posed from the arm state, drawn by
//! every TRUE camera of the scenario and read back
//! into frames. The occluding card of the faults is part of the scene. A
//! camera with a `sensor` turns its rendered irradiance into what its
//! sensor reads ([`crate::camera::sensor`]: shot and read noise,
//! quantisation, fixed patterns) before anything else sees the frame, in
//! the window it is read in (a pixel's noise is its own, so a window is
//! exposed exactly as in the whole frame).
//!
//! A camera with a sensor also integrates the scene over its exposure, row
//! by row behind its shutter ([`crate::camera::shutter`]): when its image
//! moves during the exposure, the frame is the mean of renders at
//! instants between the physics steps ([`ArmState::recent_links`]), spaced
//! so that the image of every camera with a sensor (read for the capture
//! or not, so that a frame does not depend on which others are read)
//! moves at most [`MAX_STEP_PX`] from one to the next (at most
//! [`MAX_INSTANTS`] of them), each drawn only in the rows of the camera's
//! window whose exposure takes it. How far the image moves is the path,
//! in the camera's true image, of the origin of every drawn object (links,
//! markers, target, world objects) over the exposure, at its start,
//! middle and end; an image that moves less than [`STILL_PX`] is rendered
//! once, at the capture's instant, as a camera without a sensor is.

use std::sync::Arc;
use std::time::Duration;

use nalgebra::{Translation3, UnitQuaternion};

use super::{ArmState, Capture};
use crate::camera::sensor::{Sensor, SensorError};
use crate::camera::shutter::{ExposureSchedule, ExposureSum, Shutter};
use crate::geometry::Pose;
use crate::image::PixelWindow;
use crate::render::{
    DepthFrame, Frame, InstanceId, Readout, RenderCamera, RenderError, RenderStats, Renderer,
    SegmentationFrame, TriangleMesh, ViewId,
};
use crate::scenario::scene::{CellScene, CellViews};
use crate::scenario::{Cell, Scenario};

/// Where the card waits when it occludes nothing: under the floor.
const CARD_PARKED_Z_M: f64 = -10.0;
/// Frame sets kept for reuse (the delay fault holds a few in flight).
const MAX_SPARE_SETS: usize = 4;
/// How far in front of the lens the card is held, m.
const CARD_DISTANCE_M: f64 = 0.05;
/// Below this path over its exposure, px, a camera's image is still: it is
/// rendered once, at the capture's instant.
pub const STILL_PX: f64 = 0.1;
/// The most an image moves from one render of an exposure to the next, px.
pub const MAX_STEP_PX: f64 = 0.5;
/// The most renders an exposure takes (a faster image is sampled more
/// coarsely than [`MAX_STEP_PX`]).
pub const MAX_INSTANTS: usize = 64;
/// Objects whose image stays this far outside a camera's image, px, do not
/// count in how fast its image moves.
const MOTION_MARGIN_PX: f64 = 64.0;

/// What [`CameraStage::render_capture`] rendered: each camera's window
/// (frame order; `None`: not read), and the cameras whose exposures were
/// integrated.
struct Rendered {
    windows: Vec<Option<PixelWindow>>,
    integrated: Vec<usize>,
}

/// Renders the cell for every camera.
pub struct CameraStage {
    renderer: Arc<Renderer>,
    scene: CellScene,
    views: CellViews,
    card: InstanceId,
    /// The views in frame order (the order of [`Capture::frames`]).
    order: Vec<ViewId>,
    names: Vec<String>,
    frames_captured: u64,
    /// Frame sets handed back by [`CameraStage::recycle`], reused as the
    /// next renders' buffers.
    spare: Vec<Vec<Frame>>,
    /// Each camera's sensor, in frame order (`None`: the rendered pixels
    /// as they are).
    sensors: Vec<Option<Sensor>>,
    /// Each camera's exposure sums, in frame order, kept for reuse.
    exposures: Vec<Option<ExposureSum>>,
}

/// The seed of the sensor of the camera at `index` (in the scenario's
/// order): the scenario's seed, mixed so that each camera's noise is its
/// own.
fn sensor_seed(scenario_seed: u64, index: usize) -> u64 {
    scenario_seed
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add((index as u64 + 1).wrapping_mul(0xD1B5_4A32_D192_ED03))
}

impl CameraStage {
    /// The stage for `cell`, with the arm at `world_from_link`.
    pub fn new(
        renderer: Arc<Renderer>,
        scenario: &Scenario,
        cell: &Cell,
        world_from_link: &[Pose],
    ) -> Result<Self, RenderError> {
        let mut scene = CellScene::new(&renderer, scenario, cell, world_from_link)?;
        let card_mesh = renderer.upload_mesh(&TriangleMesh::cuboid([0.4, 0.4, 0.004]))?;
        let card = scene.add("card", card_mesh, parked(), [0.15, 0.15, 0.16, 1.0]);
        let views = CellViews::new(&renderer, cell, world_from_link)?;
        let order: Vec<ViewId> = views.views.ids().collect();
        let names: Vec<String> = order
            .iter()
            .map(|id| views.views.name(*id).to_owned())
            .collect();
        let sensors = names
            .iter()
            .map(|name| {
                let (index, camera) = scenario
                    .cameras
                    .iter()
                    .enumerate()
                    .find(|(_, camera)| &camera.name == name)?;
                let model = camera.sensor.clone()?;
                Some(Sensor::new(model, sensor_seed(scenario.seed, index)))
            })
            .map(Option::transpose)
            .collect::<Result<Vec<_>, SensorError>>()?;
        Ok(Self {
            renderer,
            scene,
            views,
            card,
            order,
            names,
            frames_captured: 0,
            spare: Vec::new(),
            exposures: vec![None; sensors.len()],
            sensors,
        })
    }

    /// How far back a capture's exposures reach, s: the longest span of
    /// the cameras' shutters ([`Shutter::span_s`]), 0 when no camera
    /// integrates its exposure. The arm's trajectory over it is what
    /// [`ArmState::recent_links`] must hold.
    pub fn exposure_window_s(&self) -> f64 {
        self.sensors
            .iter()
            .enumerate()
            .filter_map(|(i, sensor)| {
                Some(sensor.as_ref()?.model().shutter().span_s(self.height(i)))
            })
            .fold(0.0, f64::max)
    }

    /// The graphics adapter that renders, as summaries name it.
    pub fn adapter(&self) -> String {
        let info = self.renderer.adapter_info();
        format!("{} ({:?})", info.name, info.backend)
    }

    /// How many frame sets have been captured.
    pub fn frames_captured(&self) -> u64 {
        self.frames_captured
    }

    /// Sets the frame sets captured so far: the next capture's index
    /// (its sensor noise is keyed by it), as [`crate::runtime::Loop::restore`]
    /// puts a saved loop back.
    pub(crate) fn set_frames_captured(&mut self, frames_captured: u64) {
        self.frames_captured = frames_captured;
    }

    /// The camera names, in frame order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Every camera's name and image size (width, height), in frame order.
    pub fn sizes(&self) -> Vec<(String, (u32, u32))> {
        self.order
            .iter()
            .map(|id| {
                let camera = self.views.views.camera(*id);
                (
                    self.views.views.name(*id).to_owned(),
                    (camera.width, camera.height),
                )
            })
            .collect()
    }

    /// The index in frame order of the view `id`.
    pub fn position(&self, id: ViewId) -> usize {
        self.order
            .iter()
            .position(|view| *view == id)
            .expect("the view belongs to the stage")
    }

    /// The cell's views (their ids say which is which).
    pub fn views(&self) -> &CellViews {
        &self.views
    }

    /// Renders the scene at `state` from every camera, the card in front of
    /// the camera named `occluded` if any, and returns the frames with the
    /// time it took.
    pub fn capture(
        &mut self,
        cell: &Cell,
        state: ArmState,
        occluded: Option<&str>,
    ) -> Result<Capture, RenderError> {
        self.capture_with(cell, state, occluded, Vec::new())
    }

    /// Like [`CameraStage::capture`], drawing and reading back of each
    /// camera only what `readouts` says (frame order; empty: every camera
    /// whole).
    pub fn capture_with(
        &mut self,
        cell: &Cell,
        state: ArmState,
        occluded: Option<&str>,
        readouts: Vec<Readout>,
    ) -> Result<Capture, RenderError> {
        let (rendered, stats) = self.render_capture(cell, &state, occluded, &readouts)?;
        let mut frames: Vec<Frame> = match self.spare.pop() {
            Some(spare) if spare.len() == self.order.len() => self
                .order
                .iter()
                .zip(spare)
                .map(|(id, spare)| self.views.views.swap_frame(*id, spare))
                .collect(),
            _ => self
                .order
                .iter()
                .map(|id| self.views.views.take_frame(*id))
                .collect(),
        };
        let index = self.frames_captured;
        for (i, frame) in frames.iter_mut().enumerate() {
            self.finish_frame(i, index, frame, &rendered)?;
        }
        self.frames_captured += 1;
        Ok(Capture {
            index,
            state,
            frames,
            readouts,
            render_time: stats.encode_submit + stats.gpu_wait,
            readback_time: stats.readback_copy,
        })
    }

    /// Renders again, whole, the frames of `capture` that were read in a
    /// window (the same instant, exposure and noise: a window's pixels come
    /// out as they were), so perception can look past its windows;
    /// `occluded` is the camera the card was in front of. The cameras
    /// skipped stay skipped. Returns the time it took.
    pub fn complete(
        &mut self,
        cell: &Cell,
        occluded: Option<&str>,
        capture: &mut Capture,
    ) -> Result<Duration, RenderError> {
        let readouts: Vec<Readout> = (0..self.order.len())
            .map(|i| match capture.readouts.get(i) {
                Some(Readout::Window(_)) => Readout::Full,
                _ => Readout::Skip,
            })
            .collect();
        let (rendered, stats) = self.render_capture(cell, &capture.state, occluded, &readouts)?;
        for (i, readout) in readouts.iter().enumerate() {
            if *readout == Readout::Full {
                // The stale frame goes back to the view as its next buffer.
                let stale = std::mem::replace(&mut capture.frames[i], Frame::new(0, 0));
                let mut frame = self.views.views.swap_frame(self.order[i], stale);
                let finished = self.finish_frame(i, capture.index, &mut frame, &rendered);
                capture.frames[i] = frame;
                capture.readouts[i] = Readout::Full;
                finished?;
            }
        }
        Ok(stats.total())
    }

    /// Renders what `readouts` asks of each camera (frame order; empty:
    /// every camera whole) for a capture at `state`: each moving camera
    /// with a sensor integrated over its exposure
    /// ([`CameraStage::integrate_exposures`]), the others at the capture's
    /// instant, into their views (the scene is left posed at that
    /// instant). Returns what was rendered and the renders' cost.
    fn render_capture(
        &mut self,
        cell: &Cell,
        state: &ArmState,
        occluded: Option<&str>,
        readouts: &[Readout],
    ) -> Result<(Rendered, RenderStats), RenderError> {
        self.set_readouts(readouts);
        let windows: Vec<Option<PixelWindow>> = self
            .order
            .iter()
            .map(|id| self.views.views.read_window(*id))
            .collect();
        let (integrated, mut stats) = self.integrate_exposures(cell, state, occluded, &windows)?;
        let mut at_capture: Vec<Readout> = (0..self.order.len())
            .map(|i| readouts.get(i).copied().unwrap_or_default())
            .collect();
        for &i in &integrated {
            at_capture[i] = Readout::Skip;
        }
        self.set_readouts(&at_capture);
        self.pose(cell, &state.world_from_link, occluded)?;
        stats.add(
            &self
                .renderer
                .render(&self.scene.scene, &mut self.views.views)?,
        );
        Ok((
            Rendered {
                windows,
                integrated,
            },
            stats,
        ))
    }

    /// Makes `frame`, the view's render of the camera at `index` (frame
    /// order) for the capture numbered `capture`, what the camera reads in
    /// its window: its integrated exposure if it has one, then its
    /// sensor's exposure, if it has a sensor. A camera not read is left as
    /// it is.
    fn finish_frame(
        &mut self,
        index: usize,
        capture: u64,
        frame: &mut Frame,
        rendered: &Rendered,
    ) -> Result<(), RenderError> {
        let Some(window) = rendered.windows[index] else {
            return Ok(());
        };
        if rendered.integrated.contains(&index) {
            let exposure = self.exposures[index]
                .as_ref()
                .expect("an integrated camera has its sums");
            let (row_bytes, stride) = (4 * frame.width() as usize, frame.stride_bytes());
            for (row, bytes) in frame
                .data_mut()
                .chunks_exact_mut(stride)
                .enumerate()
                .skip(window.v0 as usize)
                .take(window.height as usize)
            {
                exposure.row(row as u32, &mut bytes[..row_bytes]);
            }
        }
        self.expose(index, capture, frame, window)
    }

    /// Poses the scene and the cameras with the arm's links at
    /// `world_from_link`, the card in front of the camera named `occluded`
    /// (if any) or parked.
    fn pose(
        &mut self,
        cell: &Cell,
        world_from_link: &[Pose],
        occluded: Option<&str>,
    ) -> Result<(), RenderError> {
        self.scene.update(world_from_link);
        self.views.update(cell, world_from_link)?;
        let card_pose = match occluded.and_then(|camera| self.views.views.find(camera)) {
            Some(view) => {
                *self.views.views.camera(view).camera.world_from_camera()
                    * Pose::from_parts(
                        Translation3::new(0.0, 0.0, CARD_DISTANCE_M),
                        UnitQuaternion::identity(),
                    )
            }
            None => parked(),
        };
        self.scene.scene.set_pose(self.card, card_pose);
        Ok(())
    }

    /// Integrates the exposure of every camera (frame order) that is read
    /// for this capture (in its window of `windows`; `None`: not read), has
    /// a sensor, and whose image moves during its exposure (module docs):
    /// renders the instants of its schedule, each in the rows of its window
    /// that take it, into its sums. The instants are a step apart that
    /// every moving camera with a sensor sets, read or not. Returns those
    /// cameras' indices and the renders' cost; the scene is left posed
    /// anywhere.
    fn integrate_exposures(
        &mut self,
        cell: &Cell,
        state: &ArmState,
        occluded: Option<&str>,
        windows: &[Option<PixelWindow>],
    ) -> Result<(Vec<usize>, RenderStats), RenderError> {
        let mut stats = RenderStats::default();
        if state.recent_links.is_empty() {
            return Ok((Vec::new(), stats));
        }
        // Every camera with a sensor, read or not: the step depends on all
        // of them, so that a camera's exposure is the same whichever
        // cameras a capture reads (a window completed whole, every readout
        // mode).
        let shutters: Vec<Option<Shutter>> = self
            .sensors
            .iter()
            .map(|sensor| sensor.as_ref().map(|sensor| sensor.model().shutter()))
            .collect();
        // Each moving camera's shutter, span (s) and wanted step (s), from
        // its image's path.
        let mut moving: Vec<(usize, Shutter, f64, f64)> = Vec::new();
        let paths = self.image_paths_px(cell, state, &shutters)?;
        for (i, (shutter, path_px)) in shutters.iter().zip(paths).enumerate() {
            let Some(shutter) = shutter else { continue };
            if path_px >= STILL_PX {
                let span_s = shutter.span_s(self.height(i));
                moving.push((i, *shutter, span_s, span_s * MAX_STEP_PX / path_px));
            }
        }
        // One step for all, so that they share their instants' renders.
        let longest_span_s = moving.iter().map(|m| m.2).fold(0.0, f64::max);
        let step_s = moving
            .iter()
            .map(|m| m.3)
            .fold(f64::INFINITY, f64::min)
            .max(longest_span_s / MAX_INSTANTS as f64);
        // The moving cameras read, each with its window and schedule.
        let schedules: Vec<(usize, PixelWindow, ExposureSchedule)> = moving
            .iter()
            .filter_map(|(i, shutter, _, _)| {
                let window = windows[*i]?;
                let schedule = ExposureSchedule::new(shutter, self.height(*i), state.t_s, step_s);
                Some((*i, window, schedule))
            })
            .collect();
        if schedules.is_empty() {
            return Ok((Vec::new(), stats));
        }
        for (i, window, _) in &schedules {
            let columns = 4 * window.u0 as usize..4 * (window.u0 + window.width) as usize;
            self.exposures[*i]
                .get_or_insert_with(ExposureSum::default)
                .reset(window.v0..window.v0 + window.height, columns);
        }
        let instants = schedules
            .iter()
            .map(|(.., schedule)| schedule.times_s().len())
            .max()
            .unwrap_or(0);
        // Instant k back from the capture: the k-th from the end of every
        // schedule (the same instant in each: they share the step).
        for back in 1..=instants {
            let mut readouts = vec![Readout::Skip; self.order.len()];
            let mut bands = Vec::new();
            let mut t_s = None;
            for (slot, (i, window, schedule)) in schedules.iter().enumerate() {
                let Some(sample) = schedule.times_s().len().checked_sub(back) else {
                    continue;
                };
                let taking = schedule.rows_of(sample);
                let rows = taking.start.max(window.v0)..taking.end.min(window.v0 + window.height);
                if rows.is_empty() {
                    continue;
                }
                t_s = Some(schedule.times_s()[sample]);
                readouts[*i] = Readout::Window(PixelWindow {
                    u0: window.u0,
                    v0: rows.start,
                    width: window.width,
                    height: rows.end - rows.start,
                });
                bands.push((slot, sample, rows));
            }
            let Some(t_s) = t_s else { continue };
            let world_from_link = state
                .recent_links
                .at(t_s)
                .expect("the trajectory is not empty");
            self.set_readouts(&readouts);
            self.pose(cell, &world_from_link, occluded)?;
            stats.add(
                &self
                    .renderer
                    .render(&self.scene.scene, &mut self.views.views)?,
            );
            for (slot, sample, rows) in bands {
                let (i, _, schedule) = &schedules[slot];
                let i = *i;
                let frame = self.views.views.frame(self.order[i]);
                let sums = self.exposures[i].as_mut().expect("reset above");
                for row in rows {
                    sums.add_row(row, frame.row(row), schedule.weight(row, sample));
                }
            }
        }
        Ok((schedules.into_iter().map(|(i, ..)| i).collect(), stats))
    }

    /// Per camera (frame order) with a shutter, the path its image moves
    /// over its shutter's span up to the capture, px: the longest, over the
    /// drawn objects' origins seen near the image, of the polyline through
    /// their projections at the span's start, middle and end (0 for a
    /// camera without a shutter).
    fn image_paths_px(
        &mut self,
        cell: &Cell,
        state: &ArmState,
        shutters: &[Option<Shutter>],
    ) -> Result<Vec<f64>, RenderError> {
        let mut paths = vec![0.0; shutters.len()];
        // Every camera's projections of every object at the three
        // instants (the fraction of its span back from the capture).
        let mut seen: Vec<Vec<[Option<nalgebra::Vector2<f64>>; 3]>> =
            vec![Vec::new(); shutters.len()];
        for (k, back) in [1.0, 0.5, 0.0].into_iter().enumerate() {
            // Each camera has its own span: posed per camera, once for
            // cameras of the same span (the common case).
            let mut posed_at = None;
            for (i, shutter) in shutters.iter().enumerate() {
                let Some(shutter) = shutter else { continue };
                let t_s = state.t_s - back * shutter.span_s(self.height(i));
                if posed_at != Some(t_s) {
                    let world_from_link = state
                        .recent_links
                        .at(t_s)
                        .expect("the trajectory is not empty");
                    self.scene.update(&world_from_link);
                    self.views.update(cell, &world_from_link)?;
                    posed_at = Some(t_s);
                }
                let camera = self.views.views.camera(self.order[i]);
                let (width, height) = (f64::from(camera.width), f64::from(camera.height));
                let pinhole = camera.camera;
                let objects = &self.scene.scene.instances;
                seen[i].resize(objects.len(), [None; 3]);
                for (object, projections) in objects.iter().zip(&mut seen[i]) {
                    let origin = nalgebra::Point3::from(object.world_from_mesh.translation.vector);
                    projections[k] = pinhole.project(&origin).filter(|pixel| {
                        (-MOTION_MARGIN_PX..width + MOTION_MARGIN_PX).contains(&pixel.x)
                            && (-MOTION_MARGIN_PX..height + MOTION_MARGIN_PX).contains(&pixel.y)
                    });
                }
            }
        }
        for (path, projections) in paths.iter_mut().zip(&seen) {
            *path = projections
                .iter()
                .filter_map(|[start, middle, end]| {
                    Some(
                        (middle.as_ref()? - start.as_ref()?).norm()
                            + (end.as_ref()? - middle.as_ref()?).norm(),
                    )
                })
                .fold(0.0, f64::max);
        }
        Ok(paths)
    }

    /// The height of the camera at `index` (frame order), px.
    fn height(&self, index: usize) -> u32 {
        self.views.views.camera(self.order[index]).height
    }

    /// Exposes the pixels in `window` of the frame of the camera at `index`
    /// (frame order) for the capture `capture` on its sensor, if it has
    /// one. The sensor's frame is the capture's number, so a frame's noise
    /// is the same whichever captures before it read the camera (the
    /// readout modes skip the cameras the task does not look at) and
    /// however often.
    fn expose(
        &mut self,
        index: usize,
        capture: u64,
        frame: &mut Frame,
        window: PixelWindow,
    ) -> Result<(), RenderError> {
        let Some(sensor) = self.sensors[index].as_mut() else {
            return Ok(());
        };
        sensor.seek_frame(capture);
        let (width, height) = (frame.width(), frame.height());
        let stride = u32::try_from(frame.stride_bytes()).expect("a row of a frame fits in u32");
        Ok(sensor.expose_rgba8_in(frame.data_mut(), width, height, stride, window)?)
    }

    /// Sets every view's readout from `readouts` (frame order; empty: all
    /// whole).
    fn set_readouts(&mut self, readouts: &[Readout]) {
        for (i, id) in self.order.iter().enumerate() {
            let readout = readouts.get(i).copied().unwrap_or_default();
            self.views.views.set_readout(*id, readout);
        }
    }

    /// Hands back a frame set perception is done with, to render into
    /// again (a few are kept; no allocation and no fresh pages per frame).
    pub fn recycle(&mut self, frames: Vec<Frame>) {
        if self.spare.len() < MAX_SPARE_SETS {
            self.spare.push(frames);
        }
    }

    /// The TRUE camera at frame index `index` (pose, intrinsics, size and
    /// lens) with the arm's links at `world_from_link`: a wrist camera
    /// rides its link.
    pub fn camera_at(
        &mut self,
        cell: &Cell,
        index: usize,
        world_from_link: &[Pose],
    ) -> Result<RenderCamera, RenderError> {
        self.views.update(cell, world_from_link)?;
        Ok(*self.views.views.camera(self.order[index]))
    }

    /// The scene with the arm's links at `world_from_link` (the occluding
    /// card parked) seen by `camera`, any pose and intrinsics: its colour
    /// image and the `extras` asked for, the TRUE scene with no sensor and
    /// no fault. Allocates its targets each call (an inspection, not the
    /// loop's path); the next capture poses the stage again.
    pub fn render_view(
        &mut self,
        cell: &Cell,
        world_from_link: &[Pose],
        camera: &RenderCamera,
        extras: ViewExtras,
    ) -> Result<ViewImages, RenderError> {
        self.pose(cell, world_from_link, None)?;
        let scene = &self.scene.scene;
        Ok(ViewImages {
            colour: self.renderer.render_frame(scene, camera)?,
            depth: extras
                .depth
                .then(|| self.renderer.render_depth(scene, camera))
                .transpose()?,
            segmentation: extras
                .segmentation
                .then(|| self.renderer.render_segmentation(scene, camera))
                .transpose()?,
        })
    }

    /// What each instance of the stage's scene is: the labels of a
    /// segmentation image ([`CellScene::objects`], and `card`, the
    /// occluding card of the faults, parked under the floor when it
    /// occludes nothing).
    pub fn scene_objects(&self) -> &[String] {
        self.scene.objects()
    }

    /// Renders the scene with the arm at `world_from_link` and hands the
    /// frame of the camera at `camera` (an index into [`Cell::cameras`]) to
    /// `inspect` (the reference image of the eye-in-hand task), leaving the stage
    /// as it was for the next capture.
    pub fn render_camera_at<T>(
        &mut self,
        cell: &Cell,
        camera: usize,
        world_from_link: &[Pose],
        inspect: impl FnOnce(&crate::render::Frame) -> T,
    ) -> Result<T, RenderError> {
        self.render_cameras_at(cell, [camera], world_from_link, |[frame]| inspect(frame))
    }

    /// [`CameraStage::render_camera_at`] for several cameras, in one render
    /// that reads only theirs (the taught target of the stereo task).
    pub fn render_cameras_at<T, const N: usize>(
        &mut self,
        cell: &Cell,
        cameras: [usize; N],
        world_from_link: &[Pose],
        inspect: impl FnOnce([&crate::render::Frame; N]) -> T,
    ) -> Result<T, RenderError> {
        let mut readouts = vec![Readout::Skip; self.order.len()];
        for camera in cameras {
            readouts[self.position(self.views.of(camera))] = Readout::Full;
        }
        self.set_readouts(&readouts);
        self.scene.update(world_from_link);
        self.views.update(cell, world_from_link)?;
        self.renderer
            .render(&self.scene.scene, &mut self.views.views)?;
        let views = &self.views;
        Ok(inspect(
            cameras.map(|camera| views.views.frame(views.of(camera))),
        ))
    }
}

/// What [`CameraStage::render_view`] draws besides the colour image.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ViewExtras {
    /// The metric depth along the optical axis.
    pub depth: bool,
    /// The segmentation image.
    pub segmentation: bool,
}

/// A view's images ([`CameraStage::render_view`]).
#[derive(Clone, Debug)]
pub struct ViewImages {
    /// The colour image.
    pub colour: Frame,
    /// Camera-frame Z, m, 0 where nothing is drawn.
    pub depth: Option<DepthFrame>,
    /// Which instance each pixel sees, 0 where nothing is drawn, `k + 1`
    /// for instance `k` of [`CameraStage::scene_objects`].
    pub segmentation: Option<SegmentationFrame>,
}

/// Under the floor, out of every camera's sight.
fn parked() -> Pose {
    Pose::from_parts(
        Translation3::new(0.0, 0.0, CARD_PARKED_Z_M),
        UnitQuaternion::identity(),
    )
}
