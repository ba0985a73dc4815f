//! The JSON report behind `servocell detect IMAGE.png [--colors ..]
//! [--tags FAMILY] [--repeat N]`: the CLI parses its arguments, calls
//! [`detect_report`] (and [`tag_report`] for the tags) and prints the
//! result with `serde_json`.

use std::time::{Duration, Instant};

use serde::Serialize;

use crate::image::RgbaView;
use crate::vision::VisionError;
use crate::vision::color::ColorClass;
use crate::vision::detect::{Blob, Detector, DetectorParams};
use crate::vision::fiducial::{TagDetection, TagDetector, TagFamily};

/// Median and 99th percentile of repeated timings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TimingStats {
    /// Number of timed runs.
    pub repeat: usize,
    /// Median run time in milliseconds (mean of the two middle runs for an
    /// even count).
    pub median_ms: f64,
    /// 99th percentile (nearest rank) in milliseconds.
    pub p99_ms: f64,
    /// Fastest run in milliseconds.
    pub min_ms: f64,
    /// Slowest run in milliseconds.
    pub max_ms: f64,
}

impl TimingStats {
    /// Statistics of `samples`; `None` if there are none.
    pub fn from_durations(samples: &[Duration]) -> Option<Self> {
        let mut ms: Vec<f64> = samples.iter().map(|d| d.as_secs_f64() * 1e3).collect();
        ms.sort_by(f64::total_cmp);
        let n = ms.len();
        let (&min_ms, &max_ms) = (ms.first()?, ms.last()?);
        let median_ms = if n % 2 == 1 {
            ms[n / 2]
        } else {
            (ms[n / 2 - 1] + ms[n / 2]) / 2.0
        };
        let p99_rank = (n * 99).div_ceil(100).max(1);
        Some(Self {
            repeat: n,
            median_ms,
            p99_ms: ms[p99_rank - 1],
            min_ms,
            max_ms,
        })
    }
}

/// One blob in the report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BlobReport {
    /// Name of the blob's colour class.
    pub color: String,
    /// Weighted centroid `[u, v]` in pixels.
    pub centroid: [f64; 2],
    /// Pixel count.
    pub area: usize,
    /// Sum of membership weights (anti-aliased area) in px².
    pub weighted_area: f64,
    /// Inclusive bounding box `[u_min, v_min, u_max, v_max]`.
    pub bbox: [u32; 4],
    /// Ellipse semi-axes `[major, minor]` in pixels.
    pub semi_axes: [f64; 2],
    /// Major-axis angle from +u towards +v, radians.
    pub orientation_rad: f64,
    /// Minor / major axis ratio.
    pub circularity: f64,
    /// Pixel count / pixel centres in the convex hull.
    pub solidity: f64,
    /// Names of the set [`crate::vision::BlobFlags`].
    pub flags: Vec<&'static str>,
}

impl BlobReport {
    /// The report entry of `blob`, whose class is `class`.
    pub fn new(blob: &Blob, class: &ColorClass) -> Self {
        Self {
            color: class.name.clone(),
            centroid: blob.centroid_px,
            area: blob.area_px,
            weighted_area: blob.weighted_area_px,
            bbox: blob.bbox_px,
            semi_axes: blob.semi_axes_px,
            orientation_rad: blob.orientation_rad,
            circularity: blob.circularity,
            solidity: blob.solidity,
            flags: blob.flags.names(),
        }
    }
}

/// One AprilTag in the report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TagReport {
    /// Its family.
    pub family: &'static str,
    /// Its id in the family.
    pub id: u32,
    /// The corners `[u, v]`, px, counter-clockwise about the tag's normal
    /// from its bottom-left as printed.
    pub corners: [[f64; 2]; 4],
    /// The centre `[u, v]`, px.
    pub centre: [f64; 2],
    /// Bits corrected to decode it.
    pub hamming: u32,
    /// AprilTag's decision margin (grey levels; higher is surer).
    pub decision_margin: f32,
}

impl TagReport {
    fn new(family: TagFamily, detection: &TagDetection) -> Self {
        Self {
            family: family.name(),
            id: detection.id,
            corners: detection.corners_px.map(|c| [c.x, c.y]),
            centre: [detection.centre_px.x, detection.centre_px.y],
            hamming: detection.hamming,
            decision_margin: detection.decision_margin,
        }
    }
}

/// The tags of `family` in `view`, by id.
///
/// # Errors
/// [`VisionError::InvalidParameter`] if the detector cannot be built.
pub fn tag_report(view: &RgbaView<'_>, family: TagFamily) -> Result<Vec<TagReport>, VisionError> {
    Ok(TagDetector::new(family)?
        .detect(view)
        .iter()
        .map(|detection| TagReport::new(family, detection))
        .collect())
}

/// Per colour: the status of the single marker of that colour.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MarkerReport {
    /// Colour class name.
    pub color: String,
    /// [`crate::vision::MarkerStatus::name`].
    pub status: &'static str,
    /// Indices into [`DetectReport::blobs`] of this colour's blobs.
    pub blobs: Vec<usize>,
}

/// Everything `servocell detect` prints.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DetectReport {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// The colour classes searched for, in spec form
    /// (`NAME:HMIN-HMAX:SMIN:VMIN`).
    pub colors: Vec<String>,
    /// All blobs, in raster order.
    pub blobs: Vec<BlobReport>,
    /// One entry per colour class.
    pub markers: Vec<MarkerReport>,
    /// Components rejected as too small (noise).
    pub rejected_small: usize,
    /// Components rejected for having no fully coloured pixel.
    pub rejected_fringe: usize,
    /// The AprilTags found, when a family was asked for ([`tag_report`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tags: Option<Vec<TagReport>>,
    /// In-process detection time, present when `repeat > 1`: its fields
    /// (`median_ms`, `p99_ms`, ...) appear at the top level of the JSON.
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub timing: Option<TimingStats>,
}

/// Detects `classes` in `view` and builds the report. With `repeat > 1` the
/// detection is run `repeat` times on one reused [`Detector`] (the
/// steady state of a real-time loop) and the per-run times are summarised.
///
/// # Errors
/// [`VisionError::InvalidParameter`] if `repeat` is 0; the errors of
/// [`Detector::new`] for bad classes or parameters.
pub fn detect_report(
    view: &RgbaView<'_>,
    classes: &[ColorClass],
    params: &DetectorParams,
    repeat: usize,
) -> Result<DetectReport, VisionError> {
    if repeat == 0 {
        return Err(VisionError::InvalidParameter {
            name: "repeat",
            value: repeat.to_string(),
            reason: "must be at least 1",
        });
    }
    let mut detector = Detector::new(classes, params.clone())?;
    let mut samples = Vec::with_capacity(repeat);
    for _ in 0..repeat {
        let start = Instant::now();
        std::hint::black_box(detector.detect(view));
        samples.push(start.elapsed());
    }
    let detections = detector.detections();
    let class_of = |blob: &Blob| &classes[blob.class_index];
    Ok(DetectReport {
        width: view.width(),
        height: view.height(),
        colors: classes.iter().map(ToString::to_string).collect(),
        blobs: detections
            .blobs
            .iter()
            .map(|blob| BlobReport::new(blob, class_of(blob)))
            .collect(),
        markers: classes
            .iter()
            .enumerate()
            .map(|(index, class)| MarkerReport {
                color: class.name.clone(),
                status: detections.marker_status(index).name(),
                blobs: (0..detections.blobs.len())
                    .filter(|&b| detections.blobs[b].class_index == index)
                    .collect(),
            })
            .collect(),
        rejected_small: detections.rejected_small,
        rejected_fringe: detections.rejected_fringe,
        tags: None,
        timing: if repeat > 1 {
            TimingStats::from_durations(&samples)
        } else {
            None
        },
    })
}
