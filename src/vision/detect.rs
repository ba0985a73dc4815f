//! The marker detector: colour segmentation, connected components and
//! per-blob measurement, with all buffers reused from frame to frame.

use serde::Serialize;

pub use crate::image::PixelWindow;
use crate::image::RgbaView;
use crate::vision::VisionError;
use crate::vision::color::{Classifier, ColorClass, MAX_CLASSES};
use crate::vision::components::{Components, RunImage};
pub use crate::vision::measure::{Blob, BlobFlags};
use crate::vision::measure::{MeasureContext, Measurer};

/// Detector thresholds. The defaults suit markers of radius 2 to 100 px on a
/// grey or dark background.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DetectorParams {
    /// Smallest chroma (max - min of R, G, B, in 8-bit levels) of a candidate
    /// pixel. Edge pixels down to `min_chroma / marker chroma` coverage are
    /// kept (with fractional weight); below it they are background. Must be
    /// at least 1.
    pub min_chroma: u8,
    /// Smallest chroma of the faint pixels of the same class that are added,
    /// with their fractional weight, in a one-pixel ring around each
    /// component (they are below `min_chroma`, so not part of it). Between 1
    /// and `min_chroma`; equal to `min_chroma` disables the ring.
    pub fringe_min_chroma: u8,
    /// Components with fewer pixels are rejected as noise (counted in
    /// [`Detections::rejected_small`]). Must be at least 1.
    pub min_area_px: usize,
    /// Blobs with more pixels are flagged [`BlobFlags::too_large`].
    pub max_area_px: usize,
    /// Blobs whose [`Blob::circularity`] (minor / major axis) is lower are
    /// flagged [`BlobFlags::elongated`]. In `[0, 1]`.
    pub min_circularity: f64,
    /// Blobs whose [`Blob::solidity`] is lower are flagged
    /// [`BlobFlags::merged`]. In `[0, 1]`.
    pub min_solidity: f64,
}

impl Default for DetectorParams {
    fn default() -> Self {
        Self {
            min_chroma: 24,
            fringe_min_chroma: 8,
            min_area_px: 6,
            max_area_px: 40_000,
            min_circularity: 0.3,
            min_solidity: 0.95,
        }
    }
}

impl DetectorParams {
    /// Checks the ranges documented on each field.
    ///
    /// # Errors
    /// [`VisionError::InvalidParameter`] naming the first bad field.
    pub fn validate(&self) -> Result<(), VisionError> {
        if self.min_chroma == 0 {
            return Err(VisionError::InvalidParameter {
                name: "min_chroma",
                value: self.min_chroma.to_string(),
                reason: "must be at least 1",
            });
        }
        if self.fringe_min_chroma == 0 || self.fringe_min_chroma > self.min_chroma {
            return Err(VisionError::InvalidParameter {
                name: "fringe_min_chroma",
                value: self.fringe_min_chroma.to_string(),
                reason: "must be between 1 and min_chroma",
            });
        }
        if self.min_area_px == 0 {
            return Err(VisionError::InvalidParameter {
                name: "min_area_px",
                value: self.min_area_px.to_string(),
                reason: "must be at least 1",
            });
        }
        for (name, value) in [
            ("min_circularity", self.min_circularity),
            ("min_solidity", self.min_solidity),
        ] {
            if !(0.0..=1.0).contains(&value) {
                return Err(VisionError::InvalidParameter {
                    name,
                    value: value.to_string(),
                    reason: "must be in [0, 1]",
                });
            }
        }
        Ok(())
    }
}

/// The result of [`Detector::detect`] on one frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Detections {
    /// Width of the frame in pixels.
    pub width: u32,
    /// Height of the frame in pixels.
    pub height: u32,
    /// Blobs of every class, in raster order of their first pixel.
    pub blobs: Vec<Blob>,
    /// Components rejected for having fewer than
    /// [`DetectorParams::min_area_px`] pixels (noise).
    pub rejected_small: usize,
    /// Components rejected because none of their pixels passed the class's
    /// saturation and value minimums (faint tints, noise).
    pub rejected_fringe: usize,
}

/// What the detections say about a marker that is expected exactly once in
/// the frame (one marker per colour class). Only [`MarkerStatus::Measured`]
/// is a position to act on; the others carry the evidence, never a guess.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum MarkerStatus {
    /// Exactly one blob of the class, with no flags.
    Measured {
        /// The measurement.
        blob: Blob,
    },
    /// No blob of the class.
    NotSeen,
    /// More than one blob of the class: which one is the marker is unknown.
    Ambiguous {
        /// All blobs of the class.
        candidates: Vec<Blob>,
    },
    /// One blob, touching the image border (possibly cut).
    TouchingBorder {
        /// The blob.
        blob: Blob,
    },
    /// One blob that looks like several merged markers (non-convex).
    Merged {
        /// The blob.
        blob: Blob,
    },
    /// One blob whose shape rules it out: elongated or too large.
    Rejected {
        /// The blob.
        blob: Blob,
    },
}

impl MarkerStatus {
    /// The status name used in JSON: `measured`, `not_seen`, `ambiguous`,
    /// `touching_border`, `merged` or `rejected`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Measured { .. } => "measured",
            Self::NotSeen => "not_seen",
            Self::Ambiguous { .. } => "ambiguous",
            Self::TouchingBorder { .. } => "touching_border",
            Self::Merged { .. } => "merged",
            Self::Rejected { .. } => "rejected",
        }
    }

    /// The measurement, only for [`MarkerStatus::Measured`].
    pub fn measured(&self) -> Option<&Blob> {
        match self {
            Self::Measured { blob } => Some(blob),
            _ => None,
        }
    }
}

impl Detections {
    /// Blobs of class `class_index`, in raster order.
    pub fn blobs_of(&self, class_index: usize) -> impl Iterator<Item = &Blob> + '_ {
        self.blobs
            .iter()
            .filter(move |blob| blob.class_index == class_index)
    }

    /// Status of the single marker expected for class `class_index`
    /// (an out-of-range index is simply [`MarkerStatus::NotSeen`]).
    pub fn marker_status(&self, class_index: usize) -> MarkerStatus {
        let mut blobs = self.blobs_of(class_index);
        let (Some(blob), None) = (blobs.next(), blobs.next()) else {
            let candidates: Vec<Blob> = self.blobs_of(class_index).cloned().collect();
            return if candidates.is_empty() {
                MarkerStatus::NotSeen
            } else {
                MarkerStatus::Ambiguous { candidates }
            };
        };
        let blob = blob.clone();
        if blob.flags.touches_border {
            MarkerStatus::TouchingBorder { blob }
        } else if blob.flags.merged {
            MarkerStatus::Merged { blob }
        } else if blob.flags.elongated || blob.flags.too_large {
            MarkerStatus::Rejected { blob }
        } else {
            MarkerStatus::Measured { blob }
        }
    }
}

/// Finds coloured marker blobs in RGBA frames. Owns all its scratch
/// buffers, so after the first frames `detect` does not allocate.
///
/// Pipeline per frame: a 16-pixel-wide integer chroma pre-test skips the
/// grey background; candidate pixels get their hue looked up and are
/// run-length encoded per class; runs are joined into 8-connected
/// components with union-find; each surviving component is measured with
/// sub-pixel membership weights.
#[derive(Debug)]
pub struct Detector {
    classes: Vec<ColorClass>,
    params: DetectorParams,
    classifier: Classifier,
    runs: RunImage,
    components: Components,
    measurer: Measurer,
    detections: Detections,
}

impl Detector {
    /// A detector for `classes` (blob `class_index` refers to this order).
    ///
    /// # Errors
    /// [`VisionError::InvalidParameter`] for no classes, more than 255, or
    /// bad `params`; [`VisionError::InvalidColorClass`] for a bad class.
    pub fn new(classes: &[ColorClass], params: DetectorParams) -> Result<Self, VisionError> {
        if classes.is_empty() || classes.len() > MAX_CLASSES {
            return Err(VisionError::InvalidParameter {
                name: "classes",
                value: format!("{} classes", classes.len()),
                reason: "need between 1 and 255 colour classes",
            });
        }
        for class in classes {
            class.validate()?;
        }
        params.validate()?;
        Ok(Self {
            classes: classes.to_vec(),
            params,
            classifier: Classifier::new(classes),
            runs: RunImage::default(),
            components: Components::default(),
            measurer: Measurer::default(),
            detections: Detections::default(),
        })
    }

    /// The colour classes, in `class_index` order.
    pub fn classes(&self) -> &[ColorClass] {
        &self.classes
    }

    /// The thresholds in use.
    pub fn params(&self) -> &DetectorParams {
        &self.params
    }

    /// Detects the blobs of every class in `view`. Never fails: an empty
    /// view gives no blobs.
    pub fn detect(&mut self, view: &RgbaView<'_>) -> &Detections {
        self.detect_at(view, [0, 0])
    }

    /// [`Detector::detect`] on `view`, a crop whose pixel (0, 0) is
    /// `origin_px` of the frame: the centroids are the frame's, the rest
    /// the crop's.
    fn detect_at(&mut self, view: &RgbaView<'_>, origin_px: [u32; 2]) -> &Detections {
        self.runs
            .encode(view, &self.classifier, self.params.min_chroma);
        self.components.label(&self.runs);
        let detections = &mut self.detections;
        detections.width = view.width();
        detections.height = view.height();
        detections.blobs.clear();
        detections.rejected_small = 0;
        detections.rejected_fringe = 0;
        for component in 0..self.components.count() {
            let run_indices = self.components.runs_of(component);
            let (mut area_px, mut has_core) = (0, false);
            for &i in run_indices {
                area_px += self.runs.runs[i].len();
                has_core |= self.runs.runs[i].has_core;
            }
            if !has_core {
                detections.rejected_fringe += 1;
                continue;
            }
            if area_px < self.params.min_area_px {
                detections.rejected_small += 1;
                continue;
            }
            let context = MeasureContext {
                view,
                classifier: &self.classifier,
                fringe_min_chroma: self.params.fringe_min_chroma,
                origin_px,
            };
            let mut blob = self.measurer.measure(context, &self.runs, run_indices);
            let [u_min, v_min, u_max, v_max] = blob.bbox_px;
            blob.flags = BlobFlags {
                touches_border: u_min == 0
                    || v_min == 0
                    || u_max + 1 >= view.width()
                    || v_max + 1 >= view.height(),
                merged: blob.solidity < self.params.min_solidity,
                elongated: blob.circularity < self.params.min_circularity,
                too_large: blob.area_px > self.params.max_area_px,
            };
            detections.blobs.push(blob);
        }
        &self.detections
    }

    /// Detects in `window` of `view` only (a region of interest around
    /// where the markers are expected), with every blob in `view`'s pixel
    /// coordinates and `touches_border` meaning `view`'s border. `None`
    /// when a blob of one of the `needed` classes (indices into the
    /// detector's classes) is cut by the window's edge inside the image:
    /// the caller must then detect in the whole view. A cut blob of
    /// another class is kept as the part of it inside the window, for a
    /// caller that does not look at that class.
    pub fn detect_in(
        &mut self,
        view: &RgbaView<'_>,
        window: PixelWindow,
        needed: &[usize],
    ) -> Option<&Detections> {
        let crop = view.crop(window.u0, window.v0, window.width, window.height);
        let (u0, v0) = (window.u0.min(view.width()), window.v0.min(view.height()));
        let (crop_width, crop_height) = (crop.width(), crop.height());
        self.detect_at(&crop, [u0, v0]);
        let detections = &mut self.detections;
        detections.width = view.width();
        detections.height = view.height();
        for blob in &mut detections.blobs {
            let [u_min, v_min, u_max, v_max] = blob.bbox_px;
            let cut = (u_min == 0 && u0 > 0)
                || (v_min == 0 && v0 > 0)
                || (u_max + 1 >= crop_width && u0 + crop_width < view.width())
                || (v_max + 1 >= crop_height && v0 + crop_height < view.height());
            if cut && needed.contains(&blob.class_index) {
                return None;
            }
            blob.bbox_px = [u_min + u0, v_min + v0, u_max + u0, v_max + v0];
            blob.flags.touches_border = blob.bbox_px[0] == 0
                || blob.bbox_px[1] == 0
                || blob.bbox_px[2] + 1 >= view.width()
                || blob.bbox_px[3] + 1 >= view.height();
        }
        Some(&self.detections)
    }

    /// The result of the last [`Detector::detect`] (empty before the first).
    pub fn detections(&self) -> &Detections {
        &self.detections
    }
}
