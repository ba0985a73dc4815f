//! [`FrameSink`]: where a run's frames go, the PNGs (encoded on a writer
//! thread), `animation.gif` and the rerun recording (each on its own).

use std::path::{Path, PathBuf};
use std::thread::JoinHandle;

use crossbeam_channel::{Sender, bounded};

use super::animation::Animator;
use super::closed_loop::Loop;
use super::error::RuntimeError;
use super::handoff::{FramePool, NamedFrames, RowTap, SharedFrames, send_on_stride};
#[cfg(feature = "rerun")]
use super::rerun_recording::RerunWriter;
use super::{CameraStage, Capture};
use crate::render::{RenderError, save_frame_png};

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
    recording: Option<RerunWriter>,
    /// The buffers the frame sets handed to the writers are copied into.
    pool: FramePool,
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
            pool: FramePool::default(),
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
                sink.recording = Some(RerunWriter::to_file(
                    &path,
                    scenario,
                    &law,
                    &looped.cell.robot,
                ));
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
            pool: FramePool::default(),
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
        let mut frames = SharedFrames::new(camera, capture, &self.pool);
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
    /// once (`cancel::begin_writing_outputs`).
    pub fn finish(&mut self) -> Result<(), RuntimeError> {
        crate::cancel::begin_writing_outputs();
        self.sender = None;
        let animated = self.animation.as_mut().map(Animator::finish);
        #[cfg(feature = "rerun")]
        let recorded = self.recording.as_mut().map(RerunWriter::finish);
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
