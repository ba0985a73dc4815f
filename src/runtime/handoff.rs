//! What the loop hands its writer threads: a capture's frames, copied
//! once into buffers the writers hand back ([`FramePool`]) and shared
//! ([`NamedFrames`], [`SharedFrames`]), sent on a stride
//! ([`send_on_stride`]), and the log's rows ([`RowTap`]).

use std::ops::Deref;
use std::sync::{Arc, Mutex, PoisonError};

use crossbeam_channel::{Sender, TrySendError};

use super::run_log::LogRow;
use super::{CameraStage, Capture};
use crate::render::Frame;

/// A capture's frames named by camera, shared by the writer threads (one
/// copy for the PNGs, the animation and the recording).
pub(super) type NamedFrames = Arc<PooledFrames>;

/// Frame sets kept for reuse: as many as the writers hold in flight.
const MAX_POOLED_SETS: usize = 8;

/// The frame sets the writers are done with, kept as the buffers of the
/// next copies: a saved frame set costs a copy, not fresh pages of memory
/// (3.6 MB for three 640×480 cameras, which the kernel faults in and
/// zeroes page by page: most of a run's page faults before).
#[derive(Clone, Debug, Default)]
pub(super) struct FramePool(Arc<Mutex<Vec<CameraFrames>>>);

/// A frame set's buffers: each camera's name and frame.
type CameraFrames = Vec<(String, Frame)>;

impl FramePool {
    fn take(&self) -> CameraFrames {
        self.0
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .pop()
            .unwrap_or_default()
    }

    fn give_back(&self, frames: CameraFrames) {
        let mut pool = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        if pool.len() < MAX_POOLED_SETS {
            pool.push(frames);
        }
    }
}

/// A capture's frames named by camera, back to their pool when the last
/// writer lets go of them.
#[derive(Debug)]
pub(super) struct PooledFrames {
    frames: CameraFrames,
    pool: FramePool,
}

impl Deref for PooledFrames {
    type Target = [(String, Frame)];

    fn deref(&self) -> &Self::Target {
        &self.frames
    }
}

impl Drop for PooledFrames {
    fn drop(&mut self) {
        self.pool.give_back(std::mem::take(&mut self.frames));
    }
}

/// A capture's frames, copied once when first asked for.
pub(super) struct SharedFrames<'a> {
    names: &'a [String],
    frames: &'a [Frame],
    pool: &'a FramePool,
    copied: Option<NamedFrames>,
}

impl<'a> SharedFrames<'a> {
    /// The frames of `capture`, named by `camera`, to be copied into sets
    /// from `pool`.
    pub(super) fn new(camera: &'a CameraStage, capture: &'a Capture, pool: &'a FramePool) -> Self {
        Self {
            names: camera.names(),
            frames: &capture.frames,
            pool,
            copied: None,
        }
    }

    /// The frames (copied at the first call, into a set from the pool;
    /// shared after).
    pub(super) fn get(&mut self) -> NamedFrames {
        let (names, captured, pool) = (self.names, self.frames, self.pool);
        self.copied
            .get_or_insert_with(|| {
                let mut frames = pool.take();
                frames.resize_with(captured.len(), || (String::new(), Frame::new(0, 0)));
                for ((name, frame), (new_name, new_frame)) in
                    names.iter().zip(captured).zip(&mut frames)
                {
                    new_name.clone_from(name);
                    new_frame.copy_from(frame);
                }
                Arc::new(PooledFrames {
                    frames,
                    pool: pool.clone(),
                })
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

/// Where the log's rows go for the writers that need every row (the
/// animation's tracks, the rerun recording): a cheap handle the control
/// stage keeps (it does nothing when no such writer runs).
#[derive(Clone, Debug, Default)]
pub struct RowTap(Vec<Sender<LogRow>>);

impl RowTap {
    /// A tap into `sender`.
    pub(super) fn to(sender: Sender<LogRow>) -> Self {
        Self(vec![sender])
    }

    /// A tap into both this one's writers and `other`'s.
    #[cfg(feature = "rerun")]
    pub(super) fn and(mut self, other: RowTap) -> Self {
        self.0.extend(other.0);
        self
    }

    /// Hands `row` to every writer.
    pub fn send(&self, row: &LogRow) {
        for sender in &self.0 {
            let _ = sender.send(row.clone());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(width: u32, height: u32, fill: u8) -> Frame {
        let pixels = vec![fill; 4 * (width * height) as usize];
        Frame::from_rgba_image(&image::RgbaImage::from_raw(width, height, pixels).unwrap())
    }

    #[test]
    fn a_frame_set_comes_back_to_its_pool_and_the_next_copy_is_exact() {
        let pool = FramePool::default();
        let names = ["left".to_owned(), "right".to_owned()];
        let first = [frame(64, 4, 9), frame(37, 3, 200)];
        let copied = SharedFrames {
            names: &names,
            frames: &first,
            pool: &pool,
            copied: None,
        }
        .get();
        assert_eq!(copied[1], ("right".to_owned(), first[1].clone()));
        let buffer = copied[0].1.data().as_ptr();
        drop(copied);
        // A set of other sizes, copied into the buffers handed back.
        let next = [frame(32, 2, 1), frame(70, 5, 2)];
        let mut shared = SharedFrames {
            names: &names[..],
            frames: &next,
            pool: &pool,
            copied: None,
        };
        let copied = shared.get();
        assert_eq!(copied[0].1.data().as_ptr(), buffer, "the buffer was reused");
        for ((name, frame), (expected_name, expected)) in copied.iter().zip(names.iter().zip(&next))
        {
            assert_eq!((name, frame), (expected_name, expected));
        }
        assert!(
            Arc::ptr_eq(&copied, &shared.get()),
            "copied once, then shared"
        );
    }
}
