//! What the loop hands its writer threads: a capture's frames, copied
//! once and shared ([`NamedFrames`], [`SharedFrames`]), sent on a stride
//! ([`send_on_stride`]), and the log's rows ([`RowTap`]).

use std::sync::Arc;

use crossbeam_channel::{Sender, TrySendError};

use super::run_log::LogRow;
use super::{CameraStage, Capture};
use crate::render::Frame;

/// A capture's frames named by camera, shared by the writer threads (one
/// copy for the PNGs and the animation).
pub(super) type NamedFrames = Arc<[(String, Frame)]>;

/// A capture's frames, copied once when first asked for.
pub(super) struct SharedFrames<'a> {
    pub(super) camera: &'a CameraStage,
    pub(super) capture: &'a Capture,
    pub(super) copied: Option<NamedFrames>,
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
