//! The camera stage: the cell's scene posed from the arm state, drawn by
//! every TRUE camera of the scenario and read back
//! into frames. The occluding card of the faults is part of the scene. A
//! camera with a `sensor` turns its rendered irradiance into what its
//! sensor reads ([`crate::camera::sensor`]: shot and read noise,
//! quantisation, fixed patterns) before anything else sees the frame;
//! such a camera is read whole, never in a window.

use std::sync::Arc;
use std::time::Duration;

use nalgebra::{Translation3, UnitQuaternion};

use super::{ArmState, Capture};
use crate::camera::sensor::{Sensor, SensorError};
use crate::geometry::Pose;
use crate::render::{Frame, InstanceId, Readout, RenderError, Renderer, TriangleMesh, ViewId};
use crate::scenario::scene::{CellScene, CellViews};
use crate::scenario::{Cell, Scenario};

/// Where the card waits when it occludes nothing: under the floor.
const CARD_PARKED_Z_M: f64 = -10.0;
/// Frame sets kept for reuse (the delay fault holds a few in flight).
const MAX_SPARE_SETS: usize = 4;
/// How far in front of the lens the card is held, m.
const CARD_DISTANCE_M: f64 = 0.05;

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
        let card = scene
            .scene
            .add(card_mesh, parked(), [0.15, 0.15, 0.16, 1.0]);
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
            sensors,
        })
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
        mut readouts: Vec<Readout>,
    ) -> Result<Capture, RenderError> {
        // A camera with a sensor is read whole: the noise of a pixel
        // depends on the pixels before it in its row (the row's draws), so
        // a window of a frame is not the window of a whole frame's noise.
        for (readout, sensor) in readouts.iter_mut().zip(&self.sensors) {
            if sensor.is_some() && matches!(readout, Readout::Window(_)) {
                *readout = Readout::Full;
            }
        }
        self.set_readouts(&readouts);
        self.scene.update(&state.world_from_link);
        self.views.update(cell, &state.world_from_link)?;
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
        let stats = self
            .renderer
            .render(&self.scene.scene, &mut self.views.views)?;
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
            if readouts.get(i) != Some(&Readout::Skip) {
                self.expose(i, index, frame)?;
            }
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

    /// Renders again, whole, the frames of `capture` that were not (the
    /// same instant: the scene and the card are still posed for it), so
    /// perception can look past its windows; returns the time it took.
    pub fn complete(&mut self, capture: &mut Capture) -> Result<Duration, RenderError> {
        let readouts: Vec<Readout> = (0..self.order.len())
            .map(|i| {
                if capture.is_whole(i) {
                    Readout::Skip
                } else {
                    Readout::Full
                }
            })
            .collect();
        self.set_readouts(&readouts);
        let stats = self
            .renderer
            .render(&self.scene.scene, &mut self.views.views)?;
        for (i, readout) in readouts.iter().enumerate() {
            if *readout == Readout::Full {
                // The stale frame goes back to the view as its next buffer.
                let stale = std::mem::replace(&mut capture.frames[i], Frame::new(0, 0));
                capture.frames[i] = self.views.views.swap_frame(self.order[i], stale);
                self.expose(i, capture.index, &mut capture.frames[i])?;
            }
        }
        capture.readouts.clear();
        Ok(stats.total())
    }

    /// Exposes the frame of the camera at `index` (frame order) for the
    /// capture `capture` on its sensor, if it has one. The sensor's frame
    /// is the capture's number, so a frame's noise is the same whichever
    /// captures before it read the camera (the readout modes skip the
    /// cameras the task does not look at) and however often.
    fn expose(&mut self, index: usize, capture: u64, frame: &mut Frame) -> Result<(), RenderError> {
        let Some(sensor) = self.sensors[index].as_mut() else {
            return Ok(());
        };
        sensor.seek_frame(capture);
        let (width, height) = (frame.width(), frame.height());
        let stride = u32::try_from(frame.stride_bytes()).expect("a row of a frame fits in u32");
        Ok(sensor.expose_rgba8(frame.data_mut(), width, height, stride)?)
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
        self.set_readouts(&[]);
        self.scene.update(world_from_link);
        self.views.update(cell, world_from_link)?;
        self.renderer
            .render(&self.scene.scene, &mut self.views.views)?;
        Ok(inspect(self.views.views.frame(self.views.of(camera))))
    }
}

/// Under the floor, out of every camera's sight.
fn parked() -> Pose {
    Pose::from_parts(
        Translation3::new(0.0, 0.0, CARD_PARKED_Z_M),
        UnitQuaternion::identity(),
    )
}
