//! The perception stage: blob detection on the rendered frames, and for the
//! eye-in-hand task the tracker that keeps the object markers' identities,
//! or the AprilTag detector that reads them. Its
//! output is what was measured, or why it was not; it never guesses a
//! position.

use nalgebra::{Point3, Vector2};

use super::Capture;
use crate::camera::stereo::StereoImage;
use crate::camera::{Distortion, Intrinsics};
use crate::geometry::Pose;
use crate::render::Frame;
use crate::scenario::{CameraSetup, Cell, CellCamera, ObjectConfig};
use crate::vision::{
    Blob, ColorClass, Detector, DetectorParams, PixelWindow, TagDetection, TagDetector,
    TrackStatus, Tracker, TrackerParams, VisionError,
};

/// Perception without images (`runtime.features = "projected"`): the
/// pixels of world points through a camera's TRUE pose, intrinsics and
/// lens, with the arm at a capture's state. A point is seen when it is in
/// front of the camera, inside the image (pixel centres are integers, so
/// the image spans −0.5 to its size − 0.5) and, through a lens, no further
/// off the axis than the image's corners: a lens that folds back past them
/// (a strong barrel) would otherwise bring far points into the image
/// ([`FeatureSource::Projected`]).
///
/// [`FeatureSource::Projected`]: crate::scenario::FeatureSource::Projected
#[derive(Clone, Copy, Debug)]
pub struct ProjectedCamera {
    truth: CameraSetup,
    size: (u32, u32),
    /// The largest ideal (undistorted) radius of the image's corners.
    max_ideal_radius: f64,
}

impl ProjectedCamera {
    /// The cell camera `camera`'s projection.
    pub fn new(camera: &CellCamera) -> Self {
        let truth = camera.truth;
        let (width, height) = (f64::from(camera.size.0), f64::from(camera.size.1));
        let max_ideal_radius = [(-0.5, -0.5), (width - 0.5, -0.5), (-0.5, height - 0.5)]
            .into_iter()
            .chain([(width - 0.5, height - 0.5)])
            .map(|(u, v)| {
                let distorted = truth.intrinsics.normalized_from_pixel(&Vector2::new(u, v));
                truth.distortion.undistort(&distorted).norm()
            })
            .fold(0.0, f64::max);
        Self {
            truth,
            size: camera.size,
            max_ideal_radius,
        }
    }

    /// The pixel of each of `points_in_world` with the links at
    /// `world_from_link`, where the camera sees it.
    pub fn pixels<'a>(
        &self,
        world_from_link: &[Pose],
        points_in_world: impl IntoIterator<Item = &'a Point3<f64>>,
    ) -> Vec<Option<Vector2<f64>>> {
        let camera = self.truth.pinhole(world_from_link);
        let (width, height) = (f64::from(self.size.0), f64::from(self.size.1));
        points_in_world
            .into_iter()
            .map(|point| {
                let in_camera = camera.point_in_camera(point);
                (in_camera.z > 0.0
                    && (in_camera.coords.xy() / in_camera.z).norm() <= self.max_ideal_radius)
                    .then(|| self.truth.pixel_of_camera_point(&in_camera))
                    .filter(|px| {
                        (-0.5..=width - 0.5).contains(&px.x)
                            && (-0.5..=height - 0.5).contains(&px.y)
                    })
            })
            .collect()
    }

    /// Whether a flat target at `centre` whose face's normal is `normal`
    /// (world frame) faces the camera with the links at `world_from_link`.
    fn faces(
        &self,
        world_from_link: &[Pose],
        centre: &Point3<f64>,
        normal: &nalgebra::Vector3<f64>,
    ) -> bool {
        let eye = self.truth.mount.world_from_camera(world_from_link) * Point3::origin();
        (eye - centre).dot(normal) > 0.0
    }
}

/// The eye-in-hand task's object points projected into the wrist camera
/// (`runtime.features = "projected"`), in object order, as
/// [`EyeInHandPerception`] would measure them: a sphere's centre where it
/// is seen; a tag's four corners where all four are and the tag faces the
/// camera (a detector decodes a tag whole or not at all), none otherwise.
/// How small a tag can be and still be read is not modelled.
#[derive(Clone, Debug)]
pub struct ObjectProjection {
    camera: ProjectedCamera,
    points_in_world: Vec<Point3<f64>>,
    /// With tags: each tag's centre and face normal, world frame (its
    /// points are its four corners, tag after tag).
    tags: Vec<(Point3<f64>, nalgebra::Vector3<f64>)>,
}

impl ObjectProjection {
    /// `cell`'s object points projected into its camera `camera`.
    pub fn new(cell: &Cell, camera: usize) -> Self {
        Self {
            camera: ProjectedCamera::new(&cell.cameras[camera]),
            points_in_world: cell.object_points.clone(),
            tags: cell
                .object_tags
                .iter()
                .map(|tag| {
                    let pose = &tag.world_from_tag;
                    (
                        pose * Point3::origin(),
                        pose.rotation * nalgebra::Vector3::z(),
                    )
                })
                .collect(),
        }
    }

    /// Each object point's pixel with the links at `world_from_link`,
    /// where the camera sees it.
    pub fn pixels(&self, world_from_link: &[Pose]) -> Vec<Option<Vector2<f64>>> {
        let mut pixels = self.camera.pixels(world_from_link, &self.points_in_world);
        for (corners, (centre, normal)) in pixels.chunks_exact_mut(4).zip(&self.tags) {
            let faces = self.camera.faces(world_from_link, centre, normal);
            if !faces || corners.iter().any(Option::is_none) {
                corners.fill(None);
            }
        }
        pixels
    }
}

/// The stereo task's markers projected into its pair (`runtime.features =
/// "projected"`), as [`StereoPerception`] would see them: a ball's centre
/// where it is in view; a tag's centre where its four corners are and it
/// faces the camera.
#[derive(Clone, Debug)]
pub struct StereoProjection {
    cameras: [ProjectedCamera; 2],
    /// The gripper marker, then the target marker.
    markers: [ProjectedMarker; 2],
    /// θ_d when it is taught: the target marker is then not looked at.
    taught: Option<StereoImage>,
}

/// A stereo marker's geometry, in its parent's frame (a link, or the
/// world).
#[derive(Clone, Debug)]
struct ProjectedMarker {
    link: Option<crate::robot::LinkId>,
    centre_in_parent: Point3<f64>,
    /// A tag's corners and its face's normal.
    tag: Option<([Point3<f64>; 4], nalgebra::Vector3<f64>)>,
}

impl ProjectedMarker {
    fn new(marker: &crate::scenario::CellMarker) -> Self {
        Self {
            link: marker.link,
            centre_in_parent: marker.centre_in_parent,
            tag: marker.tag.as_ref().map(|tag| {
                let pose = &tag.parent_from_tag;
                (
                    crate::vision::tag_corners_in_tag(tag.size_m).map(|corner| pose * corner),
                    pose.rotation * nalgebra::Vector3::z(),
                )
            }),
        }
    }

    /// Its pixel in `camera` with the links at `world_from_link`, where
    /// the camera sees it; else why not: `out_of_view`, or `facing_away`
    /// for a tag seen from behind. How small or oblique a tag can be and
    /// still be read is not modelled.
    fn pixel(
        &self,
        camera: &ProjectedCamera,
        world_from_link: &[Pose],
    ) -> Result<Vector2<f64>, &'static str> {
        let parent = self
            .link
            .map_or_else(Pose::identity, |link| world_from_link[link.0]);
        let centre = parent * self.centre_in_parent;
        let pixel = camera.pixels(world_from_link, [&centre])[0].ok_or("out_of_view")?;
        let Some((corners, normal)) = &self.tag else {
            return Ok(pixel);
        };
        if !camera.faces(world_from_link, &centre, &(parent.rotation * normal)) {
            return Err("facing_away");
        }
        let corners = corners.map(|corner| parent * corner);
        let all_in = camera
            .pixels(world_from_link, &corners)
            .iter()
            .all(Option::is_some);
        if all_in {
            Ok(pixel)
        } else {
            Err("out_of_view")
        }
    }
}

impl StereoProjection {
    /// The projection of `cell`'s stereo markers into its pair.
    pub fn new(cell: &Cell) -> Result<Self, crate::scenario::NotStereoTask> {
        let stereo = cell.stereo()?;
        Ok(Self {
            cameras: stereo
                .cameras
                .map(|i| ProjectedCamera::new(&cell.cameras[i])),
            markers: stereo
                .markers
                .map(|i| ProjectedMarker::new(&cell.markers[i])),
            taught: None,
        })
    }

    /// Teaching by showing: θ_d is the gripper marker as the pair sees it
    /// with the links at `world_from_goal_link`; `None` (nothing taught)
    /// when a camera does not see it there.
    pub fn teach(&mut self, world_from_goal_link: &[Pose]) -> Option<StereoImage> {
        self.taught = self.seen(world_from_goal_link).gripper;
        self.taught
    }

    /// What the pair sees with the links at `world_from_link`: θ and θ_d
    /// where both cameras see the marker (θ_d as taught, if it is), each
    /// camera's status `projected`, `out_of_view` or `facing_away` (or
    /// the target's `taught`).
    pub fn seen(&self, world_from_link: &[Pose]) -> StereoSeen {
        let pixels = self.cameras.map(|camera| {
            self.markers
                .each_ref()
                .map(|marker| marker.pixel(&camera, world_from_link))
        });
        let mut statuses = [[""; 2]; 2];
        let mut images = [None; 2];
        for (marker, image) in images.iter_mut().enumerate() {
            for camera in 0..2 {
                statuses[camera][marker] = match pixels[camera][marker] {
                    Ok(_) => "projected",
                    Err(why) => why,
                };
            }
            *image = match (pixels[0][marker], pixels[1][marker]) {
                (Ok(a), Ok(b)) => Some(StereoImage::new(a.x, a.y, b.x, b.y)),
                _ => None,
            };
        }
        if self.taught.is_some() {
            statuses = statuses.map(|[gripper, _]| [gripper, "taught"]);
        }
        StereoSeen {
            gripper: images[GRIPPER],
            target: self.taught.or(images[TARGET]),
            statuses,
        }
    }
}

/// What the stereo perception saw in one frame set.
#[derive(Clone, Debug, PartialEq)]
pub struct StereoSeen {
    /// θ of the gripper marker, when both cameras measure it.
    pub gripper: Option<StereoImage>,
    /// θ_d of the target marker, latched from the first frame that
    /// measured it in both cameras.
    pub target: Option<StereoImage>,
    /// Per stereo camera, the marker statuses (gripper, target), as the
    /// detector names them (`measured`, `not_seen`, ...).
    pub statuses: [[&'static str; 2]; 2],
}

impl StereoSeen {
    /// Which markers are missing in which of the `cameras` (the pair's
    /// names), when the gripper is.
    pub fn missing(&self, cameras: &[String; 2]) -> Option<String> {
        self.gripper
            .is_none()
            .then(|| self.seen_as(GRIPPER, cameras))
    }

    /// How each of the `cameras` saw the target marker, while it is not
    /// latched.
    pub fn target_missing(&self, cameras: &[String; 2]) -> String {
        self.seen_as(TARGET, cameras)
    }

    /// `marker` (GRIPPER or TARGET) as each camera saw it.
    fn seen_as(&self, marker: usize, cameras: &[String; 2]) -> String {
        let name = ["gripper", "target"][marker];
        format!(
            "{name} marker: {} {}, {} {}",
            cameras[0], self.statuses[0][marker], cameras[1], self.statuses[1][marker]
        )
    }
}

/// What the stereo perception keeps between frame sets
/// ([`StereoPerception::tracking`]).
#[derive(Clone, Debug)]
pub struct StereoTracking {
    gripper_tracks: [Option<Tracker>; 2],
    gripper_tags: [Option<SeenTag>; 2],
    target: Option<StereoImage>,
}

/// A tag as last seen in a frame, to look for it in a window of the next.
#[derive(Clone, Copy, Debug)]
pub struct SeenTag {
    centre_px: Vector2<f64>,
    /// The centre's motion since the frame before, px a frame (0 when it
    /// was not seen then).
    velocity_px: Vector2<f64>,
    /// How far its white ring reaches from its centre, px.
    reach_px: f64,
}

impl SeenTag {
    /// Follows a tag to this frame: `found` as seen after what `seen` held
    /// (`None`: not found).
    fn follow(seen: &mut Option<SeenTag>, found: Option<&TagDetection>, ring_scale: f64) {
        let before = *seen;
        *seen = found.map(|tag| Self::new(tag, before.as_ref(), ring_scale));
    }

    /// `detection` seen after `before`; its ring `ring_scale` times as far
    /// from the centre as the border square's corners.
    fn new(detection: &TagDetection, before: Option<&SeenTag>, ring_scale: f64) -> Self {
        let centre_px = detection.centre_px;
        Self {
            centre_px,
            velocity_px: before.map_or_else(Vector2::zeros, |before| centre_px - before.centre_px),
            reach_px: ring_scale
                * detection
                    .corners_px
                    .iter()
                    .map(|corner| (corner - centre_px).norm())
                    .fold(0.0, f64::max),
        }
    }

    /// Where its centre will be in the next frame, moving as it did.
    fn predicted_px(&self) -> [f64; 2] {
        let predicted = self.centre_px + self.velocity_px;
        [predicted.x, predicted.y]
    }

    /// How far from its predicted centre its ring may reach in the next
    /// frame, px: its reach and its motion.
    fn reach_next_px(&self) -> f64 {
        self.reach_px + self.velocity_px.norm()
    }

    /// The window to look for it in next: around its predicted centre, its
    /// reach next and [`TAG_WINDOW_MARGIN_PX`] to spare.
    fn window(&self) -> Option<PixelWindow> {
        PixelWindow::around(
            [self.predicted_px()],
            self.reach_next_px() + TAG_WINDOW_MARGIN_PX,
        )
    }
}

/// Room around a tag's predicted ring in its window, px: AprilTag's quads
/// need some of the background beyond the ring, and the tag may move
/// faster than the frame before.
const TAG_WINDOW_MARGIN_PX: f64 = 16.0;

/// The tags `detector` finds in `frame`: in `window` when it holds the
/// whole ring of every one of `ids` (then it saw what the whole frame
/// would have), else in the whole frame when it is `whole`; `None` when
/// the frame is needed whole and is not.
fn read_tags(
    detector: &mut TagDetector,
    frame: &crate::image::RgbaView<'_>,
    window: Option<PixelWindow>,
    ids: &[u32],
    whole: bool,
) -> Option<Vec<TagDetection>> {
    let scale = detector.ring_scale();
    let windowed = window.and_then(|window| {
        let found = detector.detect_in(frame, window);
        ids.iter()
            .all(|id| {
                found
                    .iter()
                    .any(|tag| tag.id == *id && ring_inside(tag, scale, &window))
            })
            .then_some(found)
    });
    match windowed {
        Some(found) => Some(found),
        None => whole.then(|| detector.detect(frame)),
    }
}

/// Whether all of `detection`'s white ring (`ring_scale` times its border
/// square about its centre) is inside `window`, a pixel from its edges:
/// then the window saw what the whole frame would have.
fn ring_inside(detection: &TagDetection, ring_scale: f64, window: &PixelWindow) -> bool {
    let (u0, v0) = (f64::from(window.u0), f64::from(window.v0));
    let (u1, v1) = (
        u0 + f64::from(window.width) - 1.0,
        v0 + f64::from(window.height) - 1.0,
    );
    detection.corners_px.iter().all(|corner| {
        let ring = detection.centre_px + (corner - detection.centre_px) * ring_scale;
        (u0 + 1.0..=u1 - 1.0).contains(&ring.x) && (v0 + 1.0..=v1 - 1.0).contains(&ring.y)
    })
}

/// How the stereo perception finds one of its markers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum StereoMarker {
    /// A ball: this class of the blob detectors.
    Ball {
        /// Its class.
        class: usize,
    },
    /// A tag of the tag detectors' family: this id, its centre the point.
    Tag {
        /// Its id.
        id: u32,
    },
    /// The target, taught: never looked for.
    Taught,
}

/// The gripper and target markers in the two stereo frames: balls found
/// by their colour (the gripper's tracked), tags by their codes.
pub struct StereoPerception {
    /// The gripper marker, then the target marker.
    markers: [StereoMarker; 2],
    /// One blob detector per stereo camera, when a marker is a ball
    /// (classes: the balls, gripper first).
    blobs: Option<[Detector; 2]>,
    /// One tag detector per stereo camera, when a marker is a tag (each
    /// told its camera's BELIEVED lens).
    tags: Option<[TagDetector; 2]>,
    /// Per stereo camera, the gripper ball's track, started at its first
    /// clean detection: later frames take the blob in its gate, so stray
    /// blobs of the marker's colour elsewhere (the shaded arm under pixel
    /// noise) do not make it ambiguous. A tag needs none: its code is its
    /// identity.
    gripper_tracks: [Option<Tracker>; 2],
    /// Per stereo camera, the gripper tag as last seen, to read the next
    /// frame in a window around it.
    gripper_tags: [Option<SeenTag>; 2],
    /// θ_d: the target's stereo image, latched from the first frame that
    /// measures it in both cameras (the target does not move, and at
    /// convergence it hides inside the gripper marker), or taught before
    /// the run.
    target: Option<StereoImage>,
    /// The stereo frames' positions in [`Capture::frames`].
    frames: [usize; 2],
}

/// A stereo marker as the cell has it: a ball's colour, or a tag.
pub enum StereoMarkerLook<'a> {
    /// A ball of this named colour.
    Ball(&'a str),
    /// This tag.
    Tag(&'a crate::vision::TagPattern),
}

impl<'a> StereoMarkerLook<'a> {
    /// How perception knows `marker`.
    pub fn of(marker: &'a crate::scenario::CellMarker) -> Self {
        match &marker.tag {
            Some(tag) => Self::Tag(&tag.pattern),
            None => Self::Ball(&marker.color),
        }
    }
}

impl StereoPerception {
    /// The perception of `cell`'s stereo markers in its pair's frames at
    /// `frames`, each camera's seen through its believed lens, the target
    /// marker looked for.
    ///
    /// # Errors
    /// The scenario's task is not the stereo task, its target is taught
    /// (the task teaches it, rendering at the goal:
    /// [`crate::runtime::task::StereoTask`]; [`StereoPerception::new`]
    /// takes a θ_d), or a marker's colour is unknown.
    pub fn of_cell(cell: &Cell, frames: [usize; 2]) -> Result<Self, crate::runtime::RuntimeError> {
        let stereo = cell.stereo()?;
        if stereo.target_taught {
            return Err(crate::runtime::RuntimeError::Setup {
                key: "stereo.target",
                problem: "\"taught\": the target is not drawn, so it cannot be looked for; give StereoPerception::new the taught θ_d".to_owned(),
            });
        }
        Ok(Self::new(
            stereo
                .markers
                .map(|i| StereoMarkerLook::of(&cell.markers[i])),
            frames,
            believed_lenses(cell, stereo.cameras),
            None,
        )?)
    }

    /// The stereo task's perception of the gripper and target `markers`,
    /// frames at `frames`, seen through each camera's believed `lenses`
    /// (which only tags need: a ball's centroid is undistorted later);
    /// `taught`: θ_d known before the run (the target is then not looked
    /// for).
    ///
    /// # Errors
    /// An unknown colour, or two tags of different families.
    pub fn new(
        markers: [StereoMarkerLook<'_>; 2],
        frames: [usize; 2],
        lenses: [(Intrinsics, Distortion); 2],
        taught: Option<StereoImage>,
    ) -> Result<Self, VisionError> {
        let mut classes = Vec::new();
        let mut family = None;
        let mut looked_for = [StereoMarker::Tag { id: 0 }; 2];
        for (marker, look) in markers.iter().enumerate() {
            if marker == TARGET && taught.is_some() {
                looked_for[marker] = StereoMarker::Taught;
                continue;
            }
            looked_for[marker] = match look {
                StereoMarkerLook::Ball(color) => {
                    classes.push(ColorClass::named(color)?);
                    StereoMarker::Ball {
                        class: classes.len() - 1,
                    }
                }
                StereoMarkerLook::Tag(pattern) => {
                    if let Some(other) = family.filter(|family| *family != pattern.family) {
                        return Err(VisionError::InvalidParameter {
                            name: "stereo markers",
                            value: format!("{other} and {}", pattern.family),
                            reason: "the tool and target tags must be of one family",
                        });
                    }
                    family = Some(pattern.family);
                    StereoMarker::Tag { id: pattern.id }
                }
            };
        }
        let blobs = if classes.is_empty() {
            None
        } else {
            let detector = || Detector::new(&classes, DetectorParams::default());
            Some([detector()?, detector()?])
        };
        let tags = match family {
            Some(family) => {
                let [left, right] = lenses;
                let detector = |(intrinsics, distortion)| {
                    TagDetector::new(family).map(|d| d.with_lens(intrinsics, distortion))
                };
                Some([detector(left)?, detector(right)?])
            }
            None => None,
        };
        Ok(Self {
            markers: looked_for,
            blobs,
            tags,
            gripper_tracks: [None, None],
            gripper_tags: [None, None],
            target: taught,
            frames,
        })
    }

    /// What it keeps between frame sets: the gripper's tracks and the
    /// latched target ([`StereoPerception::set_tracking`]).
    pub fn tracking(&self) -> StereoTracking {
        StereoTracking {
            gripper_tracks: self.gripper_tracks.clone(),
            gripper_tags: self.gripper_tags,
            target: self.target,
        }
    }

    /// Puts back what [`StereoPerception::tracking`] returned.
    pub fn set_tracking(&mut self, tracking: StereoTracking) {
        self.gripper_tracks = tracking.gripper_tracks;
        self.gripper_tags = tracking.gripper_tags;
        self.target = tracking.target;
    }

    /// The window each stereo camera's next detection looks in, once the
    /// target is latched (`None`: the whole image): around the gripper
    /// ball's predicted position once it is tracked, or around the gripper
    /// tag's once it was seen in the frame before.
    pub fn windows(&self) -> [Option<PixelWindow>; 2] {
        std::array::from_fn(|camera| {
            self.target.as_ref()?;
            match self.markers[GRIPPER] {
                StereoMarker::Tag { .. } => self.gripper_tags[camera]?.window(),
                StereoMarker::Ball { .. } => self.gripper_tracks[camera]
                    .as_ref()
                    .map(|tracker| &tracker.tracks()[0])
                    .filter(|track| track.is_measured())
                    .and_then(|track| {
                        PixelWindow::around([predicted(track)], stereo_window_margin_px(track))
                    }),
                StereoMarker::Taught => None,
            }
        })
    }

    /// Whether this frame set looks for a ball (`tag` false) or a tag: the
    /// gripper, or the target until it is latched.
    fn looks_for(&self, tag: bool) -> bool {
        let is = |marker: usize| match self.markers[marker] {
            StereoMarker::Ball { .. } => !tag,
            StereoMarker::Tag { .. } => tag,
            StereoMarker::Taught => false,
        };
        is(GRIPPER) || (self.target.is_none() && is(TARGET))
    }

    /// Detects and tracks in one frame set; `None`, with nothing changed,
    /// when a camera's window cut a blob or missed the gripper tag's ring,
    /// or the target tag is still looked for, and that camera's frame was
    /// not rendered whole ([`Capture::is_whole`]): the caller renders it
    /// whole and asks again.
    pub fn perceive(&mut self, capture: &Capture) -> Result<Option<StereoSeen>, VisionError> {
        let (reads_balls, reads_tags) = (self.looks_for(false), self.looks_for(true));
        let windows = self.windows();
        let (gripper_tag, gripper_class) = match self.markers[GRIPPER] {
            StereoMarker::Tag { id } => (Some(id), None),
            StereoMarker::Ball { class } => (None, Some(class)),
            StereoMarker::Taught => (None, None),
        };
        let mut tags_seen: [Vec<TagDetection>; 2] = [Vec::new(), Vec::new()];
        for camera in 0..2 {
            let frame = capture.frames[self.frames[camera]].rgba_view()?;
            if reads_balls && let Some(blobs) = self.blobs.as_mut() {
                let detector = &mut blobs[camera];
                // A window exists once the target is latched: from then on
                // only the gripper's blobs are looked at, so only a cut one
                // of them needs the whole frame (the target hides behind
                // the gripper marker near convergence, inside its gate).
                let windowed = windows[camera]
                    .zip(gripper_class)
                    .is_some_and(|(window, class)| {
                        detector.detect_in(&frame, window, &[class]).is_some()
                    });
                if !windowed {
                    if !capture.is_whole(self.frames[camera]) {
                        return Ok(None);
                    }
                    detector.detect(&frame);
                }
            }
            if reads_tags && let Some(tags) = self.tags.as_mut() {
                let detector = &mut tags[camera];
                // A window exists once the target is latched: then only the
                // gripper tag is looked for, and a window that holds its
                // whole ring saw what the whole frame would have.
                let window = windows[camera].filter(|_| gripper_tag.is_some());
                let whole = capture.is_whole(self.frames[camera]);
                let Some(seen) = read_tags(detector, &frame, window, gripper_tag.as_slice(), whole)
                else {
                    return Ok(None);
                };
                tags_seen[camera] = seen;
            }
        }
        let mut pixels = [[None; 2]; 2];
        let mut statuses = [[""; 2]; 2];
        for camera in 0..2 {
            if self.target.is_none() {
                (pixels[camera][TARGET], statuses[camera][TARGET]) =
                    self.untracked(camera, TARGET, &tags_seen[camera]);
            } else if self.markers[TARGET] == StereoMarker::Taught {
                statuses[camera][TARGET] = "taught";
            } else {
                statuses[camera][TARGET] = "latched";
            }
            (pixels[camera][GRIPPER], statuses[camera][GRIPPER]) = match self.markers[GRIPPER] {
                StereoMarker::Tag { id } => self.see_gripper_tag(camera, id, &tags_seen[camera]),
                StereoMarker::Ball { class } => self.track_gripper(camera, class)?,
                StereoMarker::Taught => unreachable!("only the target is taught"),
            };
        }
        let stereo = |marker: usize| match [pixels[0][marker], pixels[1][marker]] {
            [Some(left), Some(right)] => Some(StereoImage::new(left.x, left.y, right.x, right.y)),
            _ => None,
        };
        if self.target.is_none() {
            self.target = stereo(TARGET);
        }
        Ok(Some(StereoSeen {
            gripper: stereo(GRIPPER),
            target: self.target,
            statuses,
        }))
    }

    /// `marker` in `camera`'s frame, untracked: a ball's clean blob, or
    /// the centre of the tag of its id among `tags`; and its status.
    fn untracked(
        &self,
        camera: usize,
        marker: usize,
        tags: &[TagDetection],
    ) -> (Option<Vector2<f64>>, &'static str) {
        match self.markers[marker] {
            StereoMarker::Ball { class } => {
                let blobs = self.blobs.as_ref().expect("a ball has blob detectors");
                let status = blobs[camera].detections().marker_status(class);
                (status.measured().map(centroid), status.name())
            }
            StereoMarker::Tag { id } => tag_centre(tags.iter().find(|tag| tag.id == id)),
            StereoMarker::Taught => (None, "taught"),
        }
    }

    /// The centre of the gripper tag `id` among `camera`'s `tags`, and its
    /// status; remembered, to read the next frame in a window around it.
    fn see_gripper_tag(
        &mut self,
        camera: usize,
        id: u32,
        tags: &[TagDetection],
    ) -> (Option<Vector2<f64>>, &'static str) {
        let found = tags.iter().find(|tag| tag.id == id);
        let scale = self.tags.as_ref().expect("a tag has tag detectors")[camera].ring_scale();
        SeenTag::follow(&mut self.gripper_tags[camera], found, scale);
        tag_centre(found)
    }

    /// The gripper ball of `class` in `camera`'s frame, tracked: the track
    /// starts at its first clean detection; and its status.
    fn track_gripper(
        &mut self,
        camera: usize,
        class: usize,
    ) -> Result<(Option<Vector2<f64>>, &'static str), VisionError> {
        let detections =
            self.blobs.as_ref().expect("a ball has blob detectors")[camera].detections();
        let track = &mut self.gripper_tracks[camera];
        let mut status = "";
        if track.is_none() {
            let first = detections.marker_status(class);
            status = first.name();
            if let Some(first) = first.measured() {
                *track = Some(Tracker::new(&[first.centroid_px], GRIPPER_TRACKING)?);
            }
        }
        let Some(tracker) = track else {
            return Ok((None, status));
        };
        // The gripper marker is the only marker of its colour: a non-convex
        // blob of it is the marker partly hidden (by the target in front of
        // it, near convergence), not two markers merged. Its centroid is off
        // by a fraction of the notch, and the notch closes as the target
        // hides inside it.
        let candidates: Vec<Blob> = detections
            .blobs_of(class)
            .map(|blob| {
                let mut blob = blob.clone();
                blob.flags.merged = false;
                blob
            })
            .collect();
        let gripper = &tracker.update(&candidates)[0];
        Ok((
            gripper
                .is_measured()
                .then(|| Vector2::new(gripper.position_px[0], gripper.position_px[1])),
            track_status_name(gripper),
        ))
    }
}

/// A stereo tag's centre and status: `measured` when it was `found`,
/// else `not_seen`.
fn tag_centre(found: Option<&TagDetection>) -> (Option<Vector2<f64>>, &'static str) {
    match found {
        Some(tag) => (Some(tag.centre_px), "measured"),
        None => (None, "not_seen"),
    }
}

/// The believed intrinsics and lens of each of `cameras` (indices into
/// [`Cell::cameras`]).
pub fn believed_lenses(cell: &Cell, cameras: [usize; 2]) -> [(Intrinsics, Distortion); 2] {
    cameras.map(|i| {
        let believed = &cell.cameras[i].believed;
        (believed.intrinsics, believed.distortion)
    })
}

/// A stereo marker in one whole `frame`, seen through `lens`: a ball's
/// clean blob, or the centre of its tag; `None` when it is not measured
/// (the taught target's image).
///
/// # Errors
/// An unknown colour or tag family.
pub fn find_marker(
    frame: &Frame,
    look: &StereoMarkerLook<'_>,
    lens: (Intrinsics, Distortion),
) -> Result<Option<Vector2<f64>>, VisionError> {
    let view = frame.rgba_view()?;
    Ok(match look {
        StereoMarkerLook::Ball(color) => {
            let mut detector =
                Detector::new(&[ColorClass::named(color)?], DetectorParams::default())?;
            detector
                .detect(&view)
                .marker_status(0)
                .measured()
                .map(centroid)
        }
        StereoMarkerLook::Tag(pattern) => TagDetector::new(pattern.family)?
            .with_lens(lens.0, lens.1)
            .detect(&view)
            .iter()
            .find(|tag| tag.id == pattern.id)
            .map(|tag| tag.centre_px),
    })
}

/// The object's points in the wrist frame: its markers' centroids, their
/// identities kept across frames, or its tags' corners, identified by
/// their codes.
pub struct EyeInHandPerception {
    markers: ObjectMarkers,
    /// The wrist frame's position in [`Capture::frames`].
    frame: usize,
}

/// The object's spheres' perception.
struct Blobs {
    /// One class: the object's colour.
    detector: Detector,
    /// The markers' identities across frames.
    tracker: Tracker,
}

/// How the object's points are found.
enum ObjectMarkers {
    /// Blobs of one colour, tracked (boxed: the blob detector and the
    /// tracker are much larger than the tag detector).
    Spheres(Box<Blobs>),
    /// AprilTags, found by their codes (a tag's code is its identity).
    Tags {
        detector: TagDetector,
        /// The object's tags' ids, object order.
        ids: Vec<u32>,
        /// Each as last seen, to read the next frame in a window around
        /// them all.
        seen: Vec<Option<SeenTag>>,
    },
}

/// What the eye-in-hand perception keeps between frames
/// ([`EyeInHandPerception::tracking`]).
#[derive(Clone, Debug)]
pub enum ObjectTracking {
    /// The spheres' tracks (boxed: a tracker is much larger).
    Spheres(Box<Tracker>),
    /// The tags as last seen.
    Tags(Vec<Option<SeenTag>>),
}

impl EyeInHandPerception {
    /// The eye-in-hand task's perception of `object`: with its tags, the
    /// tags of their ids, seen through the believed `lens` (intrinsics and
    /// distortion); otherwise markers of its colour, expected at
    /// `initial_px` in the first frame (the known initial correspondence).
    pub fn new(
        object: &ObjectConfig,
        lens: &(Intrinsics, Distortion),
        initial_px: &[[f64; 2]],
        frame: usize,
    ) -> Result<Self, VisionError> {
        let markers = match &object.tags {
            Some(tags) => ObjectMarkers::Tags {
                detector: TagDetector::new(tags.family)?.with_lens(lens.0, lens.1),
                ids: (tags.first_id..).take(object.markers).collect(),
                seen: vec![None; object.markers],
            },
            None => ObjectMarkers::Spheres(Box::new(Blobs {
                detector: Detector::new(
                    &[ColorClass::named(&object.color)?],
                    DetectorParams::default(),
                )?,
                tracker: Tracker::new(initial_px, OBJECT_TRACKING)?,
            })),
        };
        Ok(Self { markers, frame })
    }

    /// What it keeps between frames: the markers' tracks, or the tags as
    /// last seen.
    pub fn tracking(&self) -> ObjectTracking {
        match &self.markers {
            ObjectMarkers::Spheres(blobs) => {
                ObjectTracking::Spheres(Box::new(blobs.tracker.clone()))
            }
            ObjectMarkers::Tags { seen, .. } => ObjectTracking::Tags(seen.clone()),
        }
    }

    /// Puts back what [`EyeInHandPerception::tracking`] returned (of a
    /// perception of the same object).
    pub fn set_tracking(&mut self, tracking: ObjectTracking) {
        match (&mut self.markers, tracking) {
            (ObjectMarkers::Spheres(blobs), ObjectTracking::Spheres(tracker)) => {
                blobs.tracker = *tracker;
            }
            (ObjectMarkers::Tags { seen, .. }, ObjectTracking::Tags(tags)) => *seen = tags,
            _ => {}
        }
    }

    /// The window the next detection looks in: around every marker's
    /// predicted position; for tags, around all of them once each was seen
    /// in the frame before (`None`: the whole frame).
    pub fn window(&self) -> Option<PixelWindow> {
        match &self.markers {
            ObjectMarkers::Spheres(blobs) => PixelWindow::around(
                blobs.tracker.tracks().iter().map(predicted),
                EYE_IN_HAND_WINDOW_MARGIN_PX,
            ),
            ObjectMarkers::Tags { seen, .. } => {
                let seen: Vec<SeenTag> = seen.iter().copied().collect::<Option<_>>()?;
                let reach = seen.iter().map(SeenTag::reach_next_px).fold(0.0, f64::max);
                PixelWindow::around(
                    seen.iter().map(SeenTag::predicted_px),
                    reach + TAG_WINDOW_MARGIN_PX,
                )
            }
        }
    }

    /// Per object point, in object order: its pixel when it is measured
    /// in this frame set (a marker's track not lost nor merged with
    /// another, a tag decoded); `None`, with nothing changed, when the
    /// window cut a blob or the tags need the frame whole and it was not
    /// rendered whole ([`Capture::is_whole`]).
    pub fn perceive(
        &mut self,
        capture: &Capture,
    ) -> Result<Option<Vec<Option<Vector2<f64>>>>, VisionError> {
        let frame = capture.frames[self.frame].rgba_view()?;
        let window = self.window();
        match &mut self.markers {
            ObjectMarkers::Spheres(blobs) => {
                let Blobs { detector, tracker } = &mut **blobs;
                let windowed =
                    window.is_some_and(|window| detector.detect_in(&frame, window, &[0]).is_some());
                if !windowed {
                    if !capture.is_whole(self.frame) {
                        return Ok(None);
                    }
                    detector.detect(&frame);
                }
                let tracks = tracker.update(detector.detections().blobs_of(0));
                Ok(Some(
                    tracks
                        .iter()
                        .map(|track| {
                            track
                                .is_measured()
                                .then(|| Vector2::new(track.position_px[0], track.position_px[1]))
                        })
                        .collect(),
                ))
            }
            ObjectMarkers::Tags {
                detector,
                ids,
                seen,
            } => {
                // A window exists once every tag was seen.
                let Some(found) =
                    read_tags(detector, &frame, window, ids, capture.is_whole(self.frame))
                else {
                    return Ok(None);
                };
                let scale = detector.ring_scale();
                for (id, seen) in ids.iter().zip(seen.iter_mut()) {
                    SeenTag::follow(seen, found.iter().find(|tag| tag.id == *id), scale);
                }
                Ok(Some(tag_corners(&found, ids)))
            }
        }
    }
}

/// Four pixels per tag of `ids`, in object order: its detected corners,
/// or `None` four times when it was not found.
fn tag_corners(detections: &[TagDetection], ids: &[u32]) -> Vec<Option<Vector2<f64>>> {
    ids.iter()
        .flat_map(|id| {
            let found = detections.iter().find(|detection| detection.id == *id);
            (0..4).map(move |corner| found.map(|detection| detection.corners_px[corner]))
        })
        .collect()
}

/// The stereo detectors' class of the gripper marker.
const GRIPPER: usize = 0;
/// ... and of the target marker.
const TARGET: usize = 1;

/// Margin of the stereo detection window around the gripper marker's
/// predicted position, px: its gate, so that every blob the tracker could
/// take has its centroid inside the window (whole, or cut, which makes the
/// caller render the frame whole: the features are those of a whole
/// frame either way), plus the marker's radius as last seen with a quarter
/// and 2 px to spare, so that the window seldom cuts it. Before the marker
/// has been seen clean, the largest radius it has in view (40 px).
fn stereo_window_margin_px(track: &crate::vision::Track) -> f64 {
    let radius_px = track
        .reference_area_px
        .map_or(40.0, |area| (area / std::f64::consts::PI).sqrt());
    GRIPPER_TRACKING.gate_px + 1.25 * radius_px + 8.0
}
/// Margin of the wrist detection window around the object markers'
/// predicted positions: the widest gate plus a marker's radius, px.
const EYE_IN_HAND_WINDOW_MARGIN_PX: f64 = 30.0;

/// A track's predicted position in the next frame (constant velocity).
fn predicted(track: &crate::vision::Track) -> [f64; 2] {
    [
        track.position_px[0] + track.velocity_px_per_frame[0],
        track.position_px[1] + track.velocity_px_per_frame[1],
    ]
}

/// A blob's centroid as a vector.
fn centroid(blob: &Blob) -> Vector2<f64> {
    Vector2::new(blob.centroid_px[0], blob.centroid_px[1])
}

/// The gripper marker is the only marker of its colour, so its gate is
/// wide (it moves up to ~20 px a frame at the start of a run); it only has
/// to keep out stray blobs of the colour far from it.
const GRIPPER_TRACKING: TrackerParams = TrackerParams {
    gate_px: 30.0,
    gate_growth_px_per_frame: 10.0,
    max_gate_px: 120.0,
    velocity_smoothing: 0.3,
    merge_area_ratio: 1.4,
    max_coast_frames: MAX_COAST_FRAMES,
};

/// The object markers are at least 4 cm apart (about 50 px at the goal),
/// so their gates can be wider than the tracker's defaults: the image
/// moves fast when the rotation is released.
const OBJECT_TRACKING: TrackerParams = TrackerParams {
    gate_px: 15.0,
    gate_growth_px_per_frame: 3.0,
    max_gate_px: 30.0,
    velocity_smoothing: 0.3,
    merge_area_ratio: 1.4,
    max_coast_frames: MAX_COAST_FRAMES,
};

/// Lost tracks coast this many frames, then wait where they were: the
/// loop holds the arm once its command times out (0.1 s, 3 frames).
const MAX_COAST_FRAMES: usize = 3;

/// A track's status as the log names it.
fn track_status_name(track: &crate::vision::Track) -> &'static str {
    match track.status {
        TrackStatus::Tracked { .. } | TrackStatus::Reacquired { .. } => "measured",
        TrackStatus::Merged { .. } => "merged",
        TrackStatus::Lost { .. } => "lost",
        TrackStatus::Initialized => "initialized",
    }
}

/// The object's points in `frame`, object order, every one measured: the
/// markers of its colour matched to `expected_px` (one per marker), or its
/// tags' corners, seen through the believed `lens`. The reference image
/// of the eye-in-hand task.
///
/// # Errors
/// [`VisionError::InvalidParameter`] naming how many markers were found
/// when not every one is measured cleanly.
pub fn match_markers(
    frame: &Frame,
    object: &ObjectConfig,
    lens: &(Intrinsics, Distortion),
    expected_px: &[[f64; 2]],
) -> Result<Vec<Vector2<f64>>, VisionError> {
    let view = frame.rgba_view()?;
    let Some(tags) = &object.tags else {
        let mut detector = Detector::new(
            &[ColorClass::named(&object.color)?],
            DetectorParams::default(),
        )?;
        let mut tracker = Tracker::new(expected_px, OBJECT_TRACKING)?;
        let tracks = tracker.update(detector.detect(&view).blobs_of(0));
        if let Some(missing) = tracks.iter().find(|track| !track.is_measured()) {
            return Err(VisionError::InvalidParameter {
                name: "reference image",
                value: format!(
                    "{} of {} markers measured (marker {} is not)",
                    tracks.iter().filter(|t| t.is_measured()).count(),
                    tracks.len(),
                    missing.id
                ),
                reason: "every object marker must be seen cleanly at the goal",
            });
        }
        return Ok(tracks
            .iter()
            .map(|track| Vector2::new(track.position_px[0], track.position_px[1]))
            .collect());
    };
    let ids: Vec<u32> = (tags.first_id..).take(object.markers).collect();
    let detections = TagDetector::new(tags.family)?
        .with_lens(lens.0, lens.1)
        .detect(&view);
    let corners = tag_corners(&detections, &ids);
    if let Some(missing) = corners.iter().position(Option::is_none) {
        return Err(VisionError::InvalidParameter {
            name: "reference image",
            value: format!(
                "{} of {} {} tags found (tag {} is not)",
                corners.iter().flatten().count() / 4,
                ids.len(),
                tags.family,
                ids[missing / 4]
            ),
            reason: "every object tag must be seen at the goal (too small, out of view or hidden?)",
        });
    }
    Ok(corners.into_iter().flatten().collect())
}

#[cfg(test)]
mod tests {
    use nalgebra::{Point3, UnitQuaternion, Vector3};

    use super::{ObjectProjection, ProjectedCamera};
    use crate::camera::Distortion;
    use crate::geometry::Pose;
    use crate::scenario::{Cell, Scenario};

    fn links(cell: &Cell, q: &[f64]) -> Vec<Pose> {
        cell.robot
            .forward_kinematics(q, &cell.world_from_base)
            .unwrap()
            .world_from_link
    }

    /// A projected point is seen only where the camera could see it: in
    /// front of it, inside its image, and not past the image's corners
    /// where a strong barrel lens folds far points back into the image.
    #[test]
    fn a_point_is_projected_only_where_the_camera_sees_it() {
        let cell = Scenario::default().cell(None).unwrap();
        let links = links(&cell, &cell.initial_joints);
        let mut camera = cell.cameras[0].clone();
        let world_from_camera = *camera.truth.pinhole(&links).world_from_camera();
        let at = |x: f64, y: f64, z: f64| world_from_camera * Point3::new(x, y, z);
        let seen = ProjectedCamera::new(&camera).pixels(
            &links,
            &[at(0.0, 0.0, 1.0), at(0.0, 0.0, -1.0), at(10.0, 0.0, 1.0)],
        );
        let centre = seen[0].unwrap();
        let principal = camera
            .truth
            .intrinsics
            .pixel_from_normalized(&[0.0, 0.0].into());
        assert!((centre - principal).norm() < 1e-9, "{centre} {principal}");
        assert_eq!(&seen[1..], &[None, None]);
        // A barrel lens still monotonic out to the image's corners (as the
        // scenario's lens check requires), folding back beyond them.
        camera.truth.distortion = Distortion::PlumbBob {
            k1: -0.1,
            k2: 0.0,
            p1: 0.0,
            p2: 0.0,
            k3: 0.0,
        };
        // 72° off the axis (an ideal radius of 3, the corners' is 1.07),
        // the lens images the point inside the frame.
        let folded = camera
            .truth
            .pixel_of_camera_point(&Point3::new(3.0, 0.0, 1.0));
        assert!(
            (0.0..f64::from(camera.size.0)).contains(&folded.x),
            "{folded}"
        );
        let through_lens = ProjectedCamera::new(&camera);
        let seen = through_lens.pixels(&links, &[at(3.0, 0.0, 1.0), at(0.3, 0.2, 1.0)]);
        assert!(seen[0].is_none() && seen[1].is_some(), "{seen:?}");
    }

    /// A tag's corners are seen all four where it faces the camera, and
    /// none where it faces away.
    #[test]
    fn a_tag_is_projected_whole_and_only_when_it_faces_the_camera() {
        let scenario = Scenario::load_with_overrides(
            None,
            &[
                "task.kind=\"eye-in-hand\"".to_owned(),
                "object.tags={}".to_owned(),
                "object.markers=4".to_owned(),
                "object.min_separation_m=0.1".to_owned(),
                "eye_in_hand.reference_point=0".to_owned(),
            ],
        )
        .unwrap();
        let mut cell = scenario.cell(None).unwrap();
        let wrist = cell.eye_in_hand.unwrap().camera;
        let goal = links(&cell, cell.goal_joints.as_ref().unwrap());
        let seen = ObjectProjection::new(&cell, wrist).pixels(&goal);
        assert_eq!(seen.len(), 16);
        assert!(seen.iter().all(Option::is_some), "{seen:?}");
        let flip = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        cell.object_tags[1].world_from_tag.rotation *= flip;
        let seen = ObjectProjection::new(&cell, wrist).pixels(&goal);
        let (faces, away): (Vec<_>, Vec<_>) =
            seen.chunks(4).enumerate().partition(|(i, _)| *i != 1);
        assert!(faces.iter().all(|(_, c)| c.iter().all(Option::is_some)));
        assert!(away[0].1.iter().all(Option::is_none), "{seen:?}");
    }
}
