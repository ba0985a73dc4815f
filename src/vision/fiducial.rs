//! AprilTag fiducials: the families' bit patterns, from which the scene
//! draws its tags, and the detector that finds them in a frame, with the
//! tag's id and its four corners to sub-pixel accuracy.
//!
//! Both come from the reference implementation (AprilRobotics' apriltag 3,
//! built from source by `apriltag-sys`): the pattern is the library's own
//! `apriltag_to_image`, so a rendered tag is the family's code exactly, and
//! the detector is the one every AprilTag result in the literature uses.
//!
//! A tag's frame: the tag lies in its x-y plane and faces +z; x runs along
//! the pattern's columns and y against its rows, so a camera looking down
//! −z with its image x along the tag's x sees the pattern as printed. The
//! tag's size is the side of its border square (`width_at_border` cells),
//! the size AprilTag's pose estimation takes; what lies outside it (the
//! white ring, and the outer data cells of tagCircle21h7 and
//! tagStandard41h12) is part of the pattern.

use std::fmt;
use std::str::FromStr;

use nalgebra::{Point3, Vector2};
use serde::{Deserialize, Serialize};

use super::{PixelWindow, RgbaView, VisionError};
use crate::camera::{Distortion, Intrinsics};

/// The AprilTag families servocell renders and detects.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum TagFamily {
    /// 16 bits, minimum Hamming distance 5, 30 codes.
    #[serde(rename = "tag16h5")]
    Tag16h5,
    /// 25 bits, distance 9, 35 codes.
    #[serde(rename = "tag25h9")]
    Tag25h9,
    /// 36 bits, distance 11, 587 codes: the family most cells use.
    #[serde(rename = "tag36h11")]
    Tag36h11,
    /// 21 bits on a circular layout, distance 7, 38 codes.
    #[serde(rename = "tagCircle21h7")]
    TagCircle21h7,
    /// 41 bits with a reversed border, distance 12, 2115 codes.
    #[serde(rename = "tagStandard41h12")]
    TagStandard41h12,
}

impl TagFamily {
    /// Every family, in the order of [`TagFamily::name`]'s list.
    pub const ALL: [TagFamily; 5] = [
        TagFamily::Tag16h5,
        TagFamily::Tag25h9,
        TagFamily::Tag36h11,
        TagFamily::TagCircle21h7,
        TagFamily::TagStandard41h12,
    ];

    /// The family's name, as AprilTag and the scenario spell it.
    pub fn name(self) -> &'static str {
        match self {
            TagFamily::Tag16h5 => "tag16h5",
            TagFamily::Tag25h9 => "tag25h9",
            TagFamily::Tag36h11 => "tag36h11",
            TagFamily::TagCircle21h7 => "tagCircle21h7",
            TagFamily::TagStandard41h12 => "tagStandard41h12",
        }
    }

    /// How many tags (codes) the family has: ids are `0..code_count()`.
    pub fn code_count(self) -> u32 {
        RawFamily::new(self).get().ncodes
    }

    /// The pattern of tag `id`.
    ///
    /// # Errors
    /// [`VisionError::InvalidParameter`] when `id` is not in the family.
    pub fn pattern(self, id: u32) -> Result<TagPattern, VisionError> {
        let family = RawFamily::new(self);
        let raw = family.get();
        if id >= raw.ncodes {
            return Err(VisionError::UnknownTag {
                family: self.name(),
                id,
                count: raw.ncodes,
            });
        }
        // SAFETY: the family is alive and `id` is one of its codes, which
        // is all `apriltag_to_image` asserts; the image it returns is ours
        // to read and to destroy.
        let cells = unsafe {
            let image = apriltag_sys::apriltag_to_image(family.ptr, id as i32);
            let width = (*image).width as usize;
            let stride = (*image).stride as usize;
            let buf = std::slice::from_raw_parts((*image).buf, stride * (*image).height as usize);
            let cells: Vec<bool> = (0..width * width)
                .map(|i| buf[(i / width) * stride + i % width] > 127)
                .collect();
            apriltag_sys::image_u8_destroy(image);
            cells
        };
        Ok(TagPattern {
            family: self,
            id,
            total_width: raw.total_width as u32,
            width_at_border: raw.width_at_border as u32,
            white: cells,
        })
    }

    /// The detector's family object.
    fn detector_family(self) -> apriltag::Family {
        match self {
            TagFamily::Tag16h5 => apriltag::Family::tag_16h5(),
            TagFamily::Tag25h9 => apriltag::Family::tag_25h9(),
            TagFamily::Tag36h11 => apriltag::Family::tag_36h11(),
            TagFamily::TagCircle21h7 => apriltag::Family::tag_circle_21h7(),
            TagFamily::TagStandard41h12 => apriltag::Family::tag_standard_41h12(),
        }
    }
}

impl fmt::Display for TagFamily {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for TagFamily {
    type Err = VisionError;

    fn from_str(name: &str) -> Result<Self, Self::Err> {
        TagFamily::ALL
            .into_iter()
            .find(|family| family.name() == name)
            .ok_or_else(|| VisionError::UnknownTagFamily {
                name: name.to_owned(),
                known: TagFamily::ALL.map(TagFamily::name).join(", "),
            })
    }
}

/// A family's C object, destroyed when dropped.
struct RawFamily {
    ptr: *mut apriltag_sys::apriltag_family_t,
    destroy: unsafe extern "C" fn(*mut apriltag_sys::apriltag_family_t),
}

impl RawFamily {
    fn new(family: TagFamily) -> Self {
        use apriltag_sys as sys;
        // SAFETY: the constructors take nothing and return a new family
        // (its codes are static tables); `destroy` is the matching one.
        let (ptr, destroy): (_, unsafe extern "C" fn(_)) = unsafe {
            match family {
                TagFamily::Tag16h5 => (sys::tag16h5_create(), sys::tag16h5_destroy),
                TagFamily::Tag25h9 => (sys::tag25h9_create(), sys::tag25h9_destroy),
                TagFamily::Tag36h11 => (sys::tag36h11_create(), sys::tag36h11_destroy),
                TagFamily::TagCircle21h7 => {
                    (sys::tagCircle21h7_create(), sys::tagCircle21h7_destroy)
                }
                TagFamily::TagStandard41h12 => (
                    sys::tagStandard41h12_create(),
                    sys::tagStandard41h12_destroy,
                ),
            }
        };
        assert!(!ptr.is_null(), "apriltag could not allocate {family}");
        Self { ptr, destroy }
    }

    fn get(&self) -> &apriltag_sys::apriltag_family_t {
        // SAFETY: non-null, created by the family's constructor and alive
        // until `drop`.
        unsafe { &*self.ptr }
    }
}

impl Drop for RawFamily {
    fn drop(&mut self) {
        // SAFETY: created by the matching constructor, destroyed once.
        unsafe { (self.destroy)(self.ptr) }
    }
}

/// One tag's pattern: `total_width` × `total_width` cells, row-major from
/// the top-left as printed, white or black.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TagPattern {
    /// The family.
    pub family: TagFamily,
    /// The tag's id in its family.
    pub id: u32,
    /// Cells per side of the whole pattern, white ring included.
    pub total_width: u32,
    /// Cells per side of the black border's square, whose side is the
    /// tag's size.
    pub width_at_border: u32,
    /// Whether each cell is white, row-major, `total_width²` of them.
    pub white: Vec<bool>,
}

impl TagPattern {
    /// The side of one cell for a tag of `size_m` (its border square).
    pub fn cell_m(&self, size_m: f64) -> f64 {
        size_m / f64::from(self.width_at_border)
    }

    /// The side of the whole pattern, white ring included, for a tag of
    /// `size_m`.
    pub fn outer_size_m(&self, size_m: f64) -> f64 {
        self.cell_m(size_m) * f64::from(self.total_width)
    }
}

/// The corners of a tag of side `size_m` in its own frame, in the order
/// [`TagDetector`] reports them: counter-clockwise about +z from the
/// corner at (−x, −y), i.e. from the pattern's bottom-left as printed.
pub fn tag_corners_in_tag(size_m: f64) -> [Point3<f64>; 4] {
    let h = size_m / 2.0;
    [
        Point3::new(-h, -h, 0.0),
        Point3::new(h, -h, 0.0),
        Point3::new(h, h, 0.0),
        Point3::new(-h, h, 0.0),
    ]
}

/// One tag found in a frame.
#[derive(Clone, Debug, PartialEq)]
pub struct TagDetection {
    /// The tag's id in the detector's family.
    pub id: u32,
    /// The corners in pixels, in the order of [`tag_corners_in_tag`].
    pub corners_px: [Vector2<f64>; 4],
    /// The centre in pixels: where the refined corners' diagonals cross
    /// (in the pinhole image, through the lens), the image of the tag's
    /// centre; AprilTag's own where the corners could not be refined.
    pub centre_px: Vector2<f64>,
    /// Bits corrected to decode it.
    pub hamming: u32,
    /// AprilTag's decision margin: the mean contrast of the code's bits
    /// against the threshold, in grey levels (higher is surer).
    pub decision_margin: f32,
}

/// How many bit errors the detector corrects. Two is AprilTag's usual
/// setting; the families here are small enough for its lookup table.
const BITS_CORRECTED: usize = 2;

/// AprilTag's detector for one family, one thread: quads found at half
/// resolution, their edges and corners refined on the full-resolution
/// frame (the accuracy the corners need).
pub struct TagDetector {
    family: TagFamily,
    detector: apriltag::Detector,
    /// The grey frame, reused while frames keep their size.
    grey: Option<apriltag::Image>,
    /// Cells per side of the family's border square.
    cells_at_border: u32,
    /// Cells per side of the whole pattern, its white ring and (for the
    /// circle and standard families) the bits outside the border.
    total_cells: u32,
    /// The lens the frames come through, if any: a tag's sides are
    /// straight lines only in the pinhole image.
    lens: Option<(Intrinsics, Distortion)>,
}

// SAFETY: the detector and its image are plain heap objects that the C
// library reaches only through the pointers this struct owns; nothing in
// them is tied to the thread that created them (its worker pool, with one
// thread, runs inline), so moving the owner to another thread is sound.
// It is not `Sync`: `detect` takes `&mut self`.
unsafe impl Send for TagDetector {}

impl TagDetector {
    /// A detector for `family`.
    ///
    /// # Errors
    /// [`VisionError::InvalidParameter`] if the C library cannot make one.
    pub fn new(family: TagFamily) -> Result<Self, VisionError> {
        let mut detector = apriltag::Detector::builder()
            .add_family_bits(family.detector_family(), BITS_CORRECTED)
            .build()
            .map_err(|error| VisionError::InvalidParameter {
                name: "tag family",
                value: format!("{family}: {error}"),
                reason: "the AprilTag detector could not be built",
            })?;
        detector.set_thread_number(1);
        detector.set_decimation(2.0);
        detector.set_sigma(0.0);
        detector.set_refine_edges(true);
        let raw = RawFamily::new(family);
        Ok(Self {
            family,
            detector,
            grey: None,
            cells_at_border: raw.get().width_at_border as u32,
            total_cells: raw.get().total_width as u32,
            lens: None,
        })
    }

    /// The detector for frames taken through `distortion` with
    /// `intrinsics` (what the camera is believed to be): the sides of a
    /// tag are fitted as lines in the undistorted image, and the corners
    /// returned in the frame's pixels. A lens of no distortion changes
    /// nothing.
    pub fn with_lens(mut self, intrinsics: Intrinsics, distortion: Distortion) -> Self {
        self.lens = (!distortion.is_none()).then_some((intrinsics, distortion));
        self
    }

    /// The family it detects.
    pub fn family(&self) -> TagFamily {
        self.family
    }

    /// Every tag of the family in `frame`, by increasing id (a tag seen
    /// twice keeps its detection with the larger decision margin).
    pub fn detect(&mut self, frame: &RgbaView<'_>) -> Vec<TagDetection> {
        self.detect_in(frame, PixelWindow::whole(frame.width(), frame.height()))
    }

    /// Every tag of the family inside `window` of `frame` (clamped to it),
    /// as [`TagDetector::detect`] finds them, in the frame's pixels. A tag
    /// needs its white ring and a little of what is around it inside the
    /// window: AprilTag finds quads on thresholds of the window's own
    /// tiles, so a tag found in a window can differ from the whole frame's
    /// by a small fraction of a pixel.
    pub fn detect_in(&mut self, frame: &RgbaView<'_>, window: PixelWindow) -> Vec<TagDetection> {
        let Some(window) = window.clamped(frame.width(), frame.height()) else {
            return Vec::new();
        };
        let (width, height) = (window.width as usize, window.height as usize);
        let reuse = self
            .grey
            .as_ref()
            .is_some_and(|grey| grey.width() == width && grey.height() == height);
        if !reuse {
            self.grey = Some(
                apriltag::Image::zeros_with_stride(width, height, width)
                    .expect("the width is the stride"),
            );
        }
        let grey = self.grey.as_mut().expect("made above");
        let stride = grey.stride();
        let (u0, v0) = (window.u0 as usize, window.v0 as usize);
        for (v, row) in frame.rows().skip(v0).take(height).enumerate() {
            let out = &mut grey.as_slice_mut()[v * stride..v * stride + width];
            for (grey, rgba) in out.iter_mut().zip(row[4 * u0..].chunks_exact(4)) {
                // Rec. 601 luma in fixed point.
                let luma =
                    77 * u32::from(rgba[0]) + 150 * u32::from(rgba[1]) + 29 * u32::from(rgba[2]);
                *grey = (luma >> 8) as u8;
            }
        }
        let grey = &*grey;
        // AprilTag's pixel (x, y) covers [x, x+1) × [y, y+1); servocell's
        // pixel centres are at integers.
        let origin = Vector2::new(u0 as f64, v0 as f64);
        let pixel = |p: [f64; 2]| Vector2::new(p[0] - 0.5, p[1] - 0.5) + origin;
        let cells = self.cells_at_border;
        let lens = self.lens.as_ref();
        let image = GreyImage {
            data: grey.as_slice(),
            width,
            height,
            stride,
            origin,
        };
        let mut found: Vec<TagDetection> = self
            .detector
            .detect(grey)
            .into_iter()
            .map(|detection| {
                let corners = detection.corners().map(pixel);
                let (corners_px, centre_px) = refine_corners(&image, &corners, cells, lens)
                    .unwrap_or((corners, pixel(detection.center())));
                TagDetection {
                    id: detection.id() as u32,
                    corners_px,
                    centre_px,
                    hamming: detection.hamming() as u32,
                    decision_margin: detection.decision_margin(),
                }
            })
            .collect();
        found.sort_by(|a, b| {
            a.id.cmp(&b.id)
                .then(b.decision_margin.total_cmp(&a.decision_margin))
        });
        found.dedup_by_key(|detection| detection.id);
        found
    }

    /// How far a tag's pattern reaches (its white ring, and the bits the
    /// circle and standard families have outside their border), as a
    /// multiple of its border square's half-diagonal.
    pub fn ring_scale(&self) -> f64 {
        f64::from(self.total_cells) / f64::from(self.cells_at_border)
    }
}

/// A grey frame, pixel centres at integers.
struct GreyImage<'a> {
    data: &'a [u8],
    width: usize,
    height: usize,
    stride: usize,
    /// The frame pixel of its pixel (0, 0): it may be a window of a frame.
    origin: Vector2<f64>,
}

impl GreyImage<'_> {
    /// The bilinear interpolation at frame pixel `p`, if its four pixels
    /// are inside.
    fn sample(&self, p: Vector2<f64>) -> Option<f64> {
        let p = p - self.origin;
        let (u0, v0) = (p.x.floor(), p.y.floor());
        if u0 < 0.0 || v0 < 0.0 || u0 + 1.0 >= self.width as f64 || v0 + 1.0 >= self.height as f64 {
            return None;
        }
        let (fu, fv) = (p.x - u0, p.y - v0);
        let at = |u: usize, v: usize| f64::from(self.data[v * self.stride + u]);
        let (u, v) = (u0 as usize, v0 as usize);
        let top = at(u, v) * (1.0 - fu) + at(u + 1, v) * fu;
        let bottom = at(u, v + 1) * (1.0 - fu) + at(u + 1, v + 1) * fu;
        Some(top * (1.0 - fv) + bottom * fv)
    }
}

/// The least cell side, px, at which the corners are refined: the profile
/// across an edge must fit in the border's one cell with room for the
/// edge's blur.
const MIN_REFINED_CELL_PX: f64 = 5.0;
/// Profile samples per pixel across an edge.
const PROFILE_SAMPLES_PER_PX: f64 = 4.0;

/// The corners re-measured from the border's four edges, the detector's
/// `corners` (in [`tag_corners_in_tag`] order) as the start.
///
/// AprilTag's own refinement fits the edges to the gradient's peak, which
/// is biased by up to about 0.2 px on a sharp edge. Here each edge is
/// found where it is by area: across the edge, the fraction of the way
/// from the border's grey level to the ring's, integrated over a window
/// that holds the whole transition, is the distance from the window's
/// start to the edge, exactly for a straight edge under any symmetric blur
/// (the pixel's area, the anti-aliasing, the interpolation). Edge points
/// every pixel along the middle 70 % of each side give a line by total
/// least squares; adjacent lines meet at the corners. Through a `lens`,
/// the edge points are undistorted before the fit and the corners
/// distorted back: the sides are straight in the pinhole image only. The
/// centre is where the refined corners' diagonals cross.
///
/// `None` (keep the detector's corners) when the tag is too small for the
/// window or an edge leaves the frame.
fn refine_corners(
    image: &GreyImage<'_>,
    corners: &[Vector2<f64>; 4],
    cells_at_border: u32,
    lens: Option<&(Intrinsics, Distortion)>,
) -> Option<([Vector2<f64>; 4], Vector2<f64>)> {
    let to_pinhole = |pixel: Vector2<f64>| match lens {
        Some((intrinsics, distortion)) => distortion.undistort_pixel(intrinsics, &pixel),
        None => pixel,
    };
    let to_image = |pinhole: Vector2<f64>| match lens {
        Some((intrinsics, distortion)) => intrinsics.pixel_from_normalized(
            &distortion.distort(&intrinsics.normalized_from_pixel(&pinhole)),
        ),
        None => pinhole,
    };
    let centre = corners.iter().sum::<Vector2<f64>>() / 4.0;
    let mut lines = Vec::with_capacity(4);
    for i in 0..4 {
        let (a, b) = (corners[i], corners[(i + 1) % 4]);
        let length = (b - a).norm();
        let cell_px = length / f64::from(cells_at_border);
        if cell_px < MIN_REFINED_CELL_PX {
            return None;
        }
        let along = (b - a) / length;
        let mut outward = Vector2::new(-along.y, along.x);
        if outward.dot(&(a - centre)) < 0.0 {
            outward = -outward;
        }
        // Half the window: within the border's cell on the inside and the
        // ring's on the outside, with half a cell's margin for the bits
        // and the background beyond them.
        let half_window = 0.45 * cell_px;
        let steps = (2.0 * half_window * PROFILE_SAMPLES_PER_PX).ceil() as usize;
        let ds = 2.0 * half_window / steps as f64;
        let mut points = Vec::new();
        let mut t = 0.15 * length;
        while t <= 0.85 * length {
            let base = a + along * t;
            let profile: Option<Vec<f64>> = (0..=steps)
                .map(|k| image.sample(base + outward * (-half_window + k as f64 * ds)))
                .collect();
            let profile = profile?;
            let ends = 2.min(steps / 4).max(1);
            let inside = profile[..ends].iter().sum::<f64>() / ends as f64;
            let outside = profile[profile.len() - ends..].iter().sum::<f64>() / ends as f64;
            let contrast = outside - inside;
            if contrast.abs() > 1.0 {
                // Trapezoid rule over the fraction still on the border's side.
                let fraction = |value: f64| ((outside - value) / contrast).clamp(0.0, 1.0);
                let area: f64 = profile
                    .windows(2)
                    .map(|pair| 0.5 * (fraction(pair[0]) + fraction(pair[1])) * ds)
                    .sum();
                points.push(to_pinhole(base + outward * (-half_window + area)));
            }
            t += 1.0;
        }
        lines.push(fit_line(&points)?);
    }
    let mut pinhole = [Vector2::zeros(); 4];
    for (i, corner) in pinhole.iter_mut().enumerate() {
        *corner = intersect(lines[(i + 3) % 4], lines[i])?;
    }
    // A plane's homography keeps lines and where they meet: the centre is
    // where the pinhole image's diagonals cross.
    let centre = intersect(
        (pinhole[0], pinhole[2] - pinhole[0]),
        (pinhole[1], pinhole[3] - pinhole[1]),
    )?;
    Some((pinhole.map(to_image), to_image(centre)))
}

/// A line as a point on it and its unit direction.
type Line = (Vector2<f64>, Vector2<f64>);

/// The total-least-squares line through `points` (at least 3).
fn fit_line(points: &[Vector2<f64>]) -> Option<Line> {
    if points.len() < 3 {
        return None;
    }
    let mean = points.iter().sum::<Vector2<f64>>() / points.len() as f64;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in points {
        let d = p - mean;
        sxx += d.x * d.x;
        sxy += d.x * d.y;
        syy += d.y * d.y;
    }
    // The principal axis of the scatter.
    let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    Some((mean, Vector2::new(angle.cos(), angle.sin())))
}

/// Where two lines meet, if they are not parallel.
fn intersect((p, d): Line, (q, e): Line) -> Option<Vector2<f64>> {
    let cross = d.x * e.y - d.y * e.x;
    if cross.abs() < 1e-9 {
        return None;
    }
    let w = q - p;
    let t = (w.x * e.y - w.y * e.x) / cross;
    Some(p + d * t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tag36h11_has_its_587_codes_a_black_border_and_a_white_ring() {
        let family = TagFamily::Tag36h11;
        assert_eq!(family.code_count(), 587);
        let pattern = family.pattern(0).unwrap();
        assert_eq!((pattern.total_width, pattern.width_at_border), (10, 8));
        let cell = |row: u32, col: u32| pattern.white[(row * 10 + col) as usize];
        for i in 0..10 {
            assert!(cell(0, i) && cell(9, i) && cell(i, 0) && cell(i, 9), "ring");
        }
        for i in 1..9 {
            assert!(
                !cell(1, i) && !cell(8, i) && !cell(i, 1) && !cell(i, 8),
                "border"
            );
        }
        let bits = (2..8)
            .flat_map(|row| (2..8).map(move |col| (row, col)))
            .filter(|&(row, col)| cell(row, col))
            .count();
        assert!(bits > 0 && bits < 36);
        assert_ne!(pattern, family.pattern(1).unwrap());
    }

    #[test]
    fn an_id_outside_the_family_and_an_unknown_family_are_named() {
        let error = TagFamily::Tag16h5.pattern(30).unwrap_err().to_string();
        assert!(error.contains("30") && error.contains("tag16h5"), "{error}");
        let error = "tag99h1".parse::<TagFamily>().unwrap_err().to_string();
        assert!(
            error.contains("tag99h1") && error.contains("tag36h11"),
            "{error}"
        );
    }

    #[test]
    fn a_drawn_pattern_is_detected_with_its_id_and_corners() {
        // The pattern drawn at 8 px a cell, 16 px of white margin: the
        // border square's corners are at 16 + 8 − 0.5 and 16 + 72 − 0.5
        // (pixel centres at integers, edges half a pixel before them).
        let pattern = TagFamily::Tag36h11.pattern(42).unwrap();
        let (cell_px, margin) = (8usize, 16usize);
        let size = margin * 2 + cell_px * 10;
        let mut rgba = vec![255u8; size * size * 4];
        for v in 0..size {
            for u in 0..size {
                let (row, col) = (
                    (v as isize - margin as isize),
                    (u as isize - margin as isize),
                );
                if row < 0 || col < 0 || row >= 80 || col >= 80 {
                    continue;
                }
                let white = pattern.white[(row as usize / cell_px) * 10 + col as usize / cell_px];
                if !white {
                    rgba[(v * size + u) * 4..][..3].fill(0);
                }
            }
        }
        let view = RgbaView::packed(size as u32, size as u32, &rgba).unwrap();
        let found = TagDetector::new(TagFamily::Tag36h11).unwrap().detect(&view);
        assert_eq!(found.len(), 1);
        assert_eq!(found[0].id, 42);
        let (low, high) = (23.5, 87.5);
        // Counter-clockwise about the tag's +z from its (−x, −y) corner: in
        // the image (v down), bottom-left, bottom-right, top-right, top-left.
        let expected = [[low, high], [high, high], [high, low], [low, low]];
        for (corner, expected) in found[0].corners_px.iter().zip(expected) {
            assert!(
                (corner - Vector2::from(expected)).norm() < 0.05,
                "{:?} against {expected:?}",
                found[0].corners_px
            );
        }
    }
}
