//! The run's rerun recording (`runtime.rerun`, `servocell run --rerun
//! FILE.rrd`; the `rerun` cargo feature), written on a writer thread of its
//! own from what the loop already hands its other outputs: every capture's
//! arm state and TRUE camera poses (images only every
//! `runtime.rerun_image_stride`-th, so the file stays bounded) and every row
//! of the log. Nothing in the control loop logs to rerun.
//!
//! The timeline is `sim_time`, the simulated time in seconds. The entities
//! (world frame: right-handed, z up):
//!
//! - `world/arm/links/<link>`: each link's TRUE pose `world_from_link`
//!   (shown as axes), every capture; `world/arm/skeleton`: a line from each
//!   link's parent to it.
//! - `world/cameras/<camera>`: the TRUE `world_from_camera` (the wrist
//!   camera moves with the arm) and the camera's pinhole (its TRUE
//!   intrinsics: fx, fy, skew, principal point; the viewer draws the
//!   frustum), every capture; `.../image`: the rendered frame as PNG (with
//!   lens distortion, when the camera has one: the pinhole has none);
//!   `.../image/detected` and `.../image/desired`: the task's features
//!   where they were measured and where the law wants them (θ_d, or the
//!   reference image s*), labelled by feature.
//! - `series/image_error_px` (the law's image error), `series/true_error_mm`
//!   (and `series/true_error_deg`, eye-in-hand task), and per joint (URDF name)
//!   `series/joint_velocity/<joint>` and `series/joint_command/<joint>`,
//!   rad/s, every cycle.
//!
//! Rerun's pixel coordinates put the top-left pixel's centre at
//! (0.5, 0.5); ours put it at (0, 0) (DESIGN.md): principal points and
//! features are shifted by half a pixel on the way in.
//!
//! The file is written through a temporary name and renamed when complete
//! ([`crate::output::write_atomic_with`]): an interrupted run leaves a whole
//! recording of what ran, or none.

use std::collections::BTreeSet;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::thread::JoinHandle;

use crossbeam_channel::{Receiver, Sender, bounded, never, select, unbounded};
use nalgebra::Vector2;
use re_log_encoding::{CrateVersion, Encoder, EncodingOptions};
use re_sdk::log::LogMsg;
use re_sdk::sink::{LogSink, SinkFlushError};
use re_sdk::{
    EntityPath, EntityPathPart, RecordingStream, RecordingStreamBuilder, RecordingStreamError,
};
use re_sdk_types::archetypes::{
    EncodedImage, LineStrips3D, Pinhole, Points2D, Scalars, Transform3D, TransformAxes3D,
    ViewCoordinates,
};
use re_sdk_types::components::{Color, MediaType};
use re_sdk_types::datatypes::Quaternion;

use super::handoff::{NamedFrames, RowTap, SharedFrames};
use super::run_log::LogRow;
use super::{CameraStage, Capture, ImageFeature};
use crate::camera::PinholeCamera;
use crate::geometry::Pose;
use crate::output::{OutputError, write_atomic_with};
use crate::render::Frame;
use crate::robot::RobotModel;
use crate::scenario::{Scenario, TaskKind};

/// The timeline: simulated time, s.
const TIMELINE: &str = "sim_time";
/// Length of the axes drawn at each link's frame, m.
const LINK_AXIS_M: f32 = 0.05;
/// Where the viewer draws each camera's image plane in front of its
/// centre (the frustum's depth), m.
const IMAGE_PLANE_M: f32 = 0.1;
/// Half a pixel: our pixel centres are at integers, rerun's at halves.
const HALF_PIXEL: f64 = 0.5;

/// One camera at a capture: its name and its TRUE model and pose.
struct CameraShot {
    name: String,
    camera: PinholeCamera,
    size: (u32, u32),
}

/// A capture on its way to the recording.
struct Shot {
    t_s: f64,
    world_from_link: Vec<Pose>,
    cameras: Vec<CameraShot>,
    /// The frames, in camera order, on the image stride.
    frames: Option<NamedFrames>,
}

/// What the recording says about the arm and the run that does not change.
struct Cast {
    /// The recording's name: the scenario and the law.
    name: String,
    /// Per link, its entity and its parent link's index.
    links: Vec<(EntityPath, Option<usize>)>,
    /// The joint names, in configuration order.
    joints: Vec<String>,
    /// Whether to log the TRUE rotation error (the eye-in-hand task).
    rotation: bool,
}

impl Cast {
    fn new(scenario: &Scenario, law: &str, robot: &RobotModel) -> Self {
        let links = robot
            .links
            .iter()
            .map(|link| {
                let parent = link
                    .parent_joint
                    .map(|joint| robot.joints[joint.0].parent.0);
                (path(&["world", "arm", "links", link.name.as_str()]), parent)
            })
            .collect();
        let mut joints: Vec<(usize, String)> = robot
            .joints
            .iter()
            .filter_map(|joint| Some((joint.configuration_index?, joint.name.clone())))
            .collect();
        joints.sort();
        Self {
            name: format!("{} ({law})", scenario.name),
            links,
            joints: joints.into_iter().map(|(_, name)| name).collect(),
            rotation: scenario.task.kind == TaskKind::EyeInHand,
        }
    }
}

/// The recording writer: its channels and its thread.
pub(super) struct RerunWriter {
    image_stride: u32,
    shots: Option<Sender<Shot>>,
    rows: RowTap,
    writer: Option<JoinHandle<Result<(), OutputError>>>,
    path: PathBuf,
}

impl RerunWriter {
    /// A recording of `scenario`'s run of `law` on `robot` into `path`.
    pub(super) fn to_file(path: &Path, scenario: &Scenario, law: &str, robot: &RobotModel) -> Self {
        let cast = Cast::new(scenario, law, robot);
        // A few captures in flight, as for the PNGs and the animation.
        let (shots, shot_rx) = bounded::<Shot>(4);
        let (rows, row_rx) = unbounded::<LogRow>();
        let file = path.to_path_buf();
        let writer = std::thread::spawn(move || write_recording(&file, &cast, &shot_rx, &row_rx));
        Self {
            image_stride: scenario.runtime.rerun_image_stride,
            shots: Some(shots),
            rows: RowTap::to(rows),
            writer: Some(writer),
            path: path.to_path_buf(),
        }
    }

    /// Offers a capture: its arm state and camera poses always, its frames
    /// when its index is on the image stride (with `block`, waiting for
    /// room; without, the capture is skipped when there is none).
    pub(super) fn offer(
        &mut self,
        camera: &CameraStage,
        capture: &Capture,
        frames: &mut SharedFrames<'_>,
        block: bool,
    ) {
        let Some(shots) = &self.shots else { return };
        let views = &camera.views().views;
        let cameras = views
            .ids()
            .map(|id| {
                let view = views.camera(id);
                CameraShot {
                    name: views.name(id).to_owned(),
                    camera: view.camera,
                    size: (view.width, view.height),
                }
            })
            .collect();
        let images =
            self.image_stride != 0 && capture.index.is_multiple_of(u64::from(self.image_stride));
        let shot = Shot {
            t_s: capture.state.t_s,
            world_from_link: capture.state.world_from_link.clone(),
            cameras,
            frames: images.then(|| frames.get()),
        };
        // A writer gone away reports its error at `finish`; without
        // `block`, a capture the writer has no room for is left out.
        if block {
            let _ = shots.send(shot);
        } else {
            let _ = shots.try_send(shot);
        }
    }

    /// Every how many frame sets one's images are recorded (0: none).
    pub(super) fn image_stride(&self) -> u32 {
        self.image_stride
    }

    /// The handle rows go through.
    pub(super) fn tap(&self) -> RowTap {
        self.rows.clone()
    }

    /// Closes the streams and waits for the file.
    pub(super) fn finish(&mut self) -> Result<(), OutputError> {
        self.shots = None;
        self.rows = RowTap::default();
        match self.writer.take() {
            Some(writer) => writer.join().unwrap_or_else(|_| {
                Err(OutputError::encode(
                    &self.path,
                    "the rerun recording writer thread panicked",
                ))
            }),
            None => Ok(()),
        }
    }
}

/// The entity path of `parts` (each part taken as written, `/` included).
fn path(parts: &[&str]) -> EntityPath {
    EntityPath::new(
        parts
            .iter()
            .map(|part| EntityPathPart::new(*part))
            .collect(),
    )
}

/// Where the recording stream's messages go: to the writer thread, which
/// encodes them into the file as they come.
struct ChannelSink(Sender<LogMsg>);

impl LogSink for ChannelSink {
    fn send(&self, msg: LogMsg) {
        // The receiver lives as long as the stream.
        let _ = self.0.send(msg);
    }

    fn flush_blocking(&self, _timeout: std::time::Duration) -> Result<(), SinkFlushError> {
        Ok(())
    }
}

/// The writer thread: logs every capture and row as it comes and streams
/// the encoded messages into `path` atomically.
fn write_recording(
    path: &Path,
    cast: &Cast,
    shots: &Receiver<Shot>,
    rows: &Receiver<LogRow>,
) -> Result<(), OutputError> {
    write_atomic_with(path, |out| {
        let (messages, encoded) = unbounded::<LogMsg>();
        let rec = RecordingStreamBuilder::new("servocell")
            .recording_name(cast.name.clone())
            .enabled(true)
            .buffered()
            .map_err(io::Error::other)?;
        rec.set_sink(Box::new(ChannelSink(messages)));
        let mut encoder = Encoder::new_eager(
            CrateVersion::LOCAL,
            EncodingOptions::PROTOBUF_COMPRESSED,
            out,
        )
        .map_err(io::Error::other)?;
        log_static(&rec, cast).map_err(io::Error::other)?;
        // The cameras features were logged for: a row without a camera's
        // features clears its points.
        let mut featured = BTreeSet::new();
        let (no_shots, no_rows) = (never::<Shot>(), never::<LogRow>());
        let (mut shots_open, mut rows_open) = (true, true);
        while shots_open || rows_open {
            select! {
                recv(if shots_open { shots } else { &no_shots }) -> shot => match shot {
                    Ok(shot) => log_shot(&rec, cast, &shot)?,
                    Err(_) => shots_open = false,
                },
                recv(if rows_open { rows } else { &no_rows }) -> row => match row {
                    Ok(row) => log_row(&rec, cast, &mut featured, &row).map_err(io::Error::other)?,
                    Err(_) => rows_open = false,
                },
            }
            drain(&encoded, &mut encoder)?;
        }
        rec.flush_blocking().map_err(io::Error::other)?;
        drop(rec);
        drain(&encoded, &mut encoder)?;
        encoder.finish().map_err(io::Error::other)?;
        encoder.flush_blocking().map_err(io::Error::other)
    })
}

/// Encodes the messages the stream has sent so far.
fn drain(encoded: &Receiver<LogMsg>, encoder: &mut Encoder<impl Write>) -> io::Result<()> {
    for msg in encoded.try_iter() {
        encoder.append(&msg).map_err(io::Error::other)?;
    }
    Ok(())
}

/// The result of logging.
type Logged = Result<(), RecordingStreamError>;

/// What holds for the whole run: the world's axes (z up) and the axes
/// drawn at each link's frame.
fn log_static(rec: &RecordingStream, cast: &Cast) -> Logged {
    rec.log_static("world", &ViewCoordinates::RIGHT_HAND_Z_UP())?;
    for (entity, _) in &cast.links {
        rec.log_static(entity.clone(), &TransformAxes3D::new(LINK_AXIS_M))?;
    }
    Ok(())
}

/// A point as rerun's f32 (the viewer draws in f32).
fn point(vector: &nalgebra::Vector3<f64>) -> [f32; 3] {
    [vector.x as f32, vector.y as f32, vector.z as f32]
}

/// A pose as rerun's transform.
fn transform(pose: &Pose) -> Transform3D {
    let q = pose.rotation.quaternion().coords; // (x, y, z, w)
    Transform3D::from_translation_rotation(
        point(&pose.translation.vector),
        Quaternion::from_xyzw([q[0] as f32, q[1] as f32, q[2] as f32, q[3] as f32]),
    )
}

/// The pinhole of a TRUE camera: its K, with rerun's half-pixel shift.
fn pinhole(camera: &PinholeCamera, (width, height): (u32, u32)) -> Pinhole {
    let k = camera.intrinsics();
    // The columns of K = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]].
    Pinhole::new([
        [k.fx as f32, 0.0, 0.0],
        [k.skew as f32, k.fy as f32, 0.0],
        [(k.cx + HALF_PIXEL) as f32, (k.cy + HALF_PIXEL) as f32, 1.0],
    ])
    .with_resolution([width as f32, height as f32])
    .with_image_plane_distance(IMAGE_PLANE_M)
}

/// A frame as PNG bytes (RGB: the rendered alpha is always opaque).
fn png(frame: &Frame) -> Result<Vec<u8>, image::ImageError> {
    let mut rgb = Vec::with_capacity(3 * frame.width() as usize * frame.height() as usize);
    for row in frame.rows() {
        for pixel in row.chunks_exact(4) {
            rgb.extend_from_slice(&pixel[..3]);
        }
    }
    let image = image::RgbImage::from_raw(frame.width(), frame.height(), rgb)
        .expect("three bytes per pixel of every row");
    let mut bytes = Vec::new();
    image.write_to(&mut io::Cursor::new(&mut bytes), image::ImageFormat::Png)?;
    Ok(bytes)
}

/// Logs a capture: the links, the skeleton, the cameras and, on the
/// stride, the images.
fn log_shot(rec: &RecordingStream, cast: &Cast, shot: &Shot) -> io::Result<()> {
    rec.set_duration_secs(TIMELINE, shot.t_s);
    let poses = || -> Logged {
        for ((entity, _), pose) in cast.links.iter().zip(&shot.world_from_link) {
            rec.log(entity.clone(), &transform(pose))?;
        }
        let bones =
            cast.links
                .iter()
                .zip(&shot.world_from_link)
                .filter_map(|((_, parent), pose)| {
                    let parent = shot.world_from_link.get((*parent)?)?;
                    Some([
                        point(&parent.translation.vector),
                        point(&pose.translation.vector),
                    ])
                });
        rec.log("world/arm/skeleton", &LineStrips3D::new(bones))?;
        for camera in &shot.cameras {
            let entity = path(&["world", "cameras", camera.name.as_str()]);
            rec.log(
                entity.clone(),
                &transform(camera.camera.world_from_camera()),
            )?;
            rec.log(entity, &pinhole(&camera.camera, camera.size))?;
        }
        Ok(())
    };
    poses().map_err(io::Error::other)?;
    let frames = shot
        .frames
        .iter()
        .flat_map(|set| set.iter().map(|(_, frame)| frame));
    for (camera, frame) in shot.cameras.iter().zip(frames) {
        let image = EncodedImage::from_file_contents(png(frame).map_err(io::Error::other)?)
            .with_media_type(MediaType::png());
        rec.log(
            path(&["world", "cameras", camera.name.as_str(), "image"]),
            &image,
        )
        .map_err(io::Error::other)?;
    }
    Ok(())
}

/// Logs a row: every camera's features (measured and desired) and the time
/// series.
fn log_row(
    rec: &RecordingStream,
    cast: &Cast,
    featured: &mut BTreeSet<String>,
    row: &LogRow,
) -> Logged {
    rec.set_duration_secs(TIMELINE, row.t_s);
    featured.extend(row.features.iter().map(|f| f.camera.clone()));
    for camera in featured.iter() {
        let points = |pixel: fn(&ImageFeature) -> Option<Vector2<f64>>, color: Color| {
            let (positions, labels): (Vec<[f32; 2]>, Vec<String>) = row
                .features
                .iter()
                .filter(|f| f.camera == *camera)
                .filter_map(|f| {
                    let p = pixel(f)?;
                    let position = [(p.x + HALF_PIXEL) as f32, (p.y + HALF_PIXEL) as f32];
                    Some((position, f.name.clone()))
                })
                .unzip();
            Points2D::new(positions)
                .with_labels(labels)
                .with_colors([color])
        };
        rec.log(
            path(&["world", "cameras", camera.as_str(), "image", "detected"]),
            &points(|f| f.measured_px, Color::from_rgb(255, 220, 0)),
        )?;
        rec.log(
            path(&["world", "cameras", camera.as_str(), "image", "desired"]),
            &points(|f| f.desired_px, Color::from_rgb(0, 220, 255)),
        )?;
    }
    let scalar = |parts: &[&str], value: f64| -> Logged {
        if value.is_finite() {
            rec.log(path(parts), &Scalars::single(value))
        } else {
            Ok(())
        }
    };
    scalar(&["series", "image_error_px"], row.image_error_px)?;
    scalar(&["series", "true_error_mm"], row.error_m * 1e3)?;
    if cast.rotation {
        scalar(&["series", "true_error_deg"], row.error_rad.to_degrees())?;
    }
    for (joint, (measured, command)) in cast.joints.iter().zip(row.q_dot.iter().zip(&row.command)) {
        scalar(&["series", "joint_velocity", joint.as_str()], *measured)?;
        scalar(&["series", "joint_command", joint.as_str()], *command)?;
    }
    Ok(())
}
