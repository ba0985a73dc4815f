//! The run's animation, `animation.gif`: every `runtime.animation_stride`-th
//! frame set as a mosaic of every camera the run rendered, composed from the
//! rendered frames (nothing is rendered again) on a writer thread of its
//! own, with the time, the law's image error and the TRUE error written
//! above, and on the images each feature where it was measured (yellow
//! circle), where the law wants it (cyan cross) and its track so far
//! (yellow line).
//!
//! The loop hands over two streams: the frame sets on the stride (bounded:
//! lockstep waits for room, realtime skips a frame set the writer has no
//! room for) and every row of the log (unbounded and small: the tracks
//! are drawn from every cycle, not only the animated ones). A frame set is
//! drawn with the rows up to its capture time; its own row, which the loop
//! sends after it, is waited for, so in lockstep every frame shows the
//! features measured on it (`faults.delay_frames` makes them the features
//! of the delayed frame the law saw). The file is written through a
//! temporary name and renamed when complete
//! ([`crate::output::write_atomic_with`]): an interrupted run leaves a
//! whole animation of what ran, or none.

use std::collections::{BTreeMap, VecDeque};
use std::io;
use std::path::Path;
use std::thread::JoinHandle;

use crossbeam_channel::{Receiver, Sender, bounded, unbounded};

use super::Capture;
use super::handoff::{NamedFrames, RowTap, SharedFrames, send_on_stride};
use super::run_log::LogRow;
use crate::mosaic::{CameraPanel, GifWriter, PanelMarks, compose};
use crate::output::{OutputError, write_atomic_with};
use crate::scenario::{Scenario, TaskKind};

/// A frame set on its way to the animation: its capture time and, per
/// camera, the name and the frame.
type Shot = (f64, NamedFrames);

/// How the animation looks.
#[derive(Clone, Debug)]
struct Look {
    /// The first caption line's start: the scenario and the law.
    title: String,
    /// Whether to write the TRUE rotation error (the eye-in-hand task).
    rotation: bool,
    /// Panels shrunk by this factor.
    shrink: u32,
    /// Each frame's display time, 1/100 s.
    delay_cs: u16,
}

/// The animation writer: its channels and its thread.
pub(super) struct Animator {
    stride: u32,
    shots: Option<Sender<Shot>>,
    rows: RowTap,
    writer: Option<JoinHandle<Result<u64, OutputError>>>,
    sent: u64,
}

impl Animator {
    /// An animation of `scenario`'s run of `law` into `path`, or none when
    /// `runtime.animation_stride` is 0.
    pub(super) fn to_file(path: &Path, scenario: &Scenario, law: &str) -> Option<Self> {
        let runtime = &scenario.runtime;
        let stride = runtime.animation_stride;
        if stride == 0 {
            return None;
        }
        let look = Look {
            title: format!("{} ({law})", scenario.name),
            rotation: scenario.task.kind == TaskKind::EyeInHand,
            shrink: runtime.animation_shrink,
            delay_cs: (100.0 * f64::from(stride) / runtime.camera_hz)
                .round()
                .clamp(2.0, f64::from(u16::MAX)) as u16,
        };
        // A few frame sets in flight, as for the PNGs.
        let (shots, shot_rx) = bounded::<Shot>(4);
        let (rows, row_rx) = unbounded::<LogRow>();
        let path = path.to_path_buf();
        let writer = std::thread::spawn(move || write_animation(&path, &look, &shot_rx, &row_rx));
        Some(Self {
            stride,
            shots: Some(shots),
            rows: RowTap::to(rows),
            writer: Some(writer),
            sent: 0,
        })
    }

    /// Offers a capture: animated when its index is on the stride (with
    /// `block`, waiting for room; without, skipped when there is none).
    pub(super) fn offer(&mut self, capture: &Capture, frames: &mut SharedFrames<'_>, block: bool) {
        let Some(shots) = &self.shots else { return };
        let sent = send_on_stride(shots, self.stride, capture.index, block, || {
            (capture.state.t_s, frames.get())
        });
        self.sent += u64::from(sent == Some(true));
    }

    /// Every how many frame sets one is animated.
    pub(super) fn stride(&self) -> u32 {
        self.stride
    }

    /// The handle rows go through.
    pub(super) fn tap(&self) -> RowTap {
        self.rows.clone()
    }

    /// Frame sets handed to the writer (the animation's frames).
    pub(super) fn sent(&self) -> u64 {
        self.sent
    }

    /// Closes the streams and waits for the file; returns its frame count.
    pub(super) fn finish(&mut self) -> Result<u64, OutputError> {
        self.shots = None;
        self.rows = RowTap::default();
        match self.writer.take() {
            Some(writer) => writer.join().unwrap_or_else(|_| {
                Err(OutputError::encode(
                    Path::new("animation.gif"),
                    "the animation writer thread panicked",
                ))
            }),
            None => Ok(0),
        }
    }
}

/// What the animation knows of the run so far: every feature's track and
/// last desired pixel, per camera, and the latest row.
#[derive(Default)]
struct Tracks {
    /// (camera, feature) → measured pixels in time order.
    paths: BTreeMap<(String, String), Vec<(f64, f64)>>,
    /// (camera, feature) → the last desired pixel.
    desired: BTreeMap<(String, String), (f64, f64)>,
    /// The latest row applied.
    last: Option<LogRow>,
}

impl Tracks {
    fn apply(&mut self, row: LogRow) {
        for feature in &row.features {
            let key = (feature.camera.clone(), feature.name.clone());
            if let Some(p) = feature.measured_px {
                self.paths.entry(key.clone()).or_default().push((p.x, p.y));
            }
            if let Some(p) = feature.desired_px {
                self.desired.insert(key, (p.x, p.y));
            }
        }
        self.last = Some(row);
    }

    /// The marks on `camera`'s panel at the latest row: the tracks so far,
    /// the features measured at that row and every known desired pixel.
    fn marks(&self, camera: &str) -> PanelMarks {
        let ours = |(c, _): &&(String, String)| c == camera;
        PanelMarks {
            tracks: self
                .paths
                .iter()
                .filter(|(key, _)| ours(key))
                .map(|(_, path)| path.clone())
                .collect(),
            measured: self
                .last
                .iter()
                .flat_map(|row| &row.features)
                .filter(|f| f.camera == camera)
                .filter_map(|f| f.measured_px.map(|p| (p.x, p.y)))
                .collect(),
            desired: self
                .desired
                .iter()
                .filter(|(key, _)| ours(key))
                .map(|(_, &pixel)| pixel)
                .collect(),
        }
    }

    /// The caption at the latest row, for a frame set taken at `t_s`.
    fn caption(&self, look: &Look, t_s: f64) -> Vec<String> {
        let mut lines = vec![format!("{}   t = {t_s:.2} s", look.title)];
        lines.push(match &self.last {
            Some(row) => {
                let rotation = if look.rotation {
                    format!(", {:.3} deg", row.error_rad.to_degrees())
                } else {
                    String::new()
                };
                format!(
                    "image error {:.2} px   TRUE error {:.2} mm{rotation}   {}",
                    row.image_error_px,
                    row.error_m * 1e3,
                    row.status
                )
            }
            None => "no cycle yet".to_owned(),
        });
        lines.push("yellow circle: detected, line: its track   cyan cross: desired".to_owned());
        lines
    }
}

/// The writer thread: composes each frame set with the rows up to its time
/// and streams the GIF into `path` atomically; returns the frame count
/// (nothing is written when no frame set came).
fn write_animation(
    path: &Path,
    look: &Look,
    shots: &Receiver<Shot>,
    rows: &Receiver<LogRow>,
) -> Result<u64, OutputError> {
    let Ok(first) = shots.recv() else {
        return Ok(0);
    };
    let mut frames = 0;
    write_atomic_with(path, |out| {
        let mut tracks = Tracks::default();
        let mut pending = VecDeque::<LogRow>::new();
        let mut latest_row_s = f64::NEG_INFINITY;
        let mut rows_open = true;
        let mut frame = |(t_s, set): Shot| -> io::Result<image::RgbImage> {
            // Wait for the frame set's own row (or a later one: realtime
            // skips the rows of dropped frames), unless the loop is over.
            while rows_open && latest_row_s < t_s {
                match rows.recv() {
                    Ok(row) => {
                        latest_row_s = row.t_s;
                        pending.push_back(row);
                    }
                    Err(_) => rows_open = false,
                }
            }
            while pending.front().is_some_and(|row| row.t_s <= t_s) {
                tracks.apply(pending.pop_front().expect("checked"));
            }
            let views = set
                .iter()
                .map(|(_, frame)| frame.rgba_view())
                .collect::<Result<Vec<_>, _>>()
                .map_err(io::Error::other)?;
            let panels: Vec<CameraPanel<'_>> = set
                .iter()
                .zip(views)
                .map(|((name, _), image)| CameraPanel {
                    name,
                    image,
                    marks: tracks.marks(name),
                })
                .collect();
            compose(&panels, &tracks.caption(look, t_s), look.shrink).map_err(io::Error::other)
        };
        let mut gif =
            GifWriter::start(out, &frame(first)?, look.delay_cs).map_err(io::Error::other)?;
        for shot in shots {
            gif.frame(&frame(shot)?).map_err(io::Error::other)?;
        }
        frames = gif.frames();
        gif.finish().map_err(io::Error::other)?;
        Ok(())
    })?;
    Ok(frames)
}
