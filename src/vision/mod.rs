//! The vision stage: finds coloured markers in rendered RGBA frames with
//! sub-pixel accuracy, and keeps the identity of many same-coloured markers
//! from frame to frame.
//!
//! * [`RgbaView`] and [`load_png`] (from [`crate::image`]): the frames it
//!   reads in place.
//! * [`color`]: [`ColorClass`] (HSV range, serde, CLI syntax) and [`Hsv`].
//! * [`detect`]: [`Detector`] → [`Detections`] of [`Blob`]s, and
//!   [`MarkerStatus`] for markers expected once per colour.
//! * [`track`]: [`Tracker`] for many same-coloured markers (constant
//!   velocity prediction, gating, optimal assignment).
//! * [`fiducial`]: AprilTag families ([`TagFamily`], [`TagPattern`]) and
//!   the reference detector ([`TagDetector`] → [`TagDetection`]s).
//! * [`report`]: [`detect_report`] and [`tag_report`], the JSON report of
//!   `servocell detect`.
//! * [`synth`]: supersampled synthetic frames with known marker centres,
//!   for tests and benchmarks.
//! * [`two_view`]: the essential matrix and the homography between a
//!   current and a reference view, and their decompositions.
//!
//! Pixel convention: `u` right, `v` down, the centre of the top-left pixel
//! is `(0, 0)`.
#![warn(missing_docs)]

pub mod color;
mod components;
pub mod detect;
mod error;
pub mod fiducial;
mod measure;
pub mod report;
pub mod synth;
pub mod track;
pub mod two_view;

pub use crate::image::{RgbaView, load_png};
pub use color::{ColorClass, Hsv};
pub use detect::{
    Blob, BlobFlags, Detections, Detector, DetectorParams, MarkerStatus, PixelWindow,
};
pub use error::VisionError;
pub use fiducial::{TagDetection, TagDetector, TagFamily, TagPattern, tag_corners_in_tag};
pub use report::{DetectReport, TagReport, TimingStats, detect_report, tag_report};
pub use track::{Track, TrackStatus, Tracker, TrackerParams};
