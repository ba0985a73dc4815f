//! Every scenario value that has a range, checked by the config that owns
//! it, with an error that names the key, the value and the allowed range.
//!
//! The bounds on what an input sizes (counts, rates, durations, the number
//! of physics steps) keep a typo from allocating terabytes or running for a
//! century: they are the documented limits of the README.

use std::fmt::Display;
use std::path::Path;

use crate::input::readable;

use super::{
    ArmConfig, CameraConfig, EyeInHandConfig, FaultConfig, FeatureSource, IntrinsicsConfig,
    LightsConfig, MarkerConfig, MountConfig, ObjectConfig, PlaneConfig, RuntimeConfig, Scenario,
    ScenarioError, StereoConfig, StereoTarget, TableConfig, TagsConfig, TaskConfig, TaskKind,
    marker_rgb,
};
use crate::camera::limits::{
    FOCAL_PX, IMAGE_SIZE_PX, MAX_DISTORTION_COEFFICIENT, MAX_SKEW_PX, coefficient_names,
    principal_point_px,
};
use crate::camera::sensor::SensorError;

/// The most object markers a scenario may ask for.
pub const MAX_OBJECT_MARKERS: usize = 1000;
/// The fewest object markers the eye-in-hand task runs on (the eight-point
/// minimum of its two-view estimate).
pub const MIN_OBJECT_MARKERS: usize = 8;
/// The longest fault delay, camera frames.
pub const MAX_DELAY_FRAMES: u32 = 100;
/// The slowest physics rate, Hz (the physics steps at most 0.1 s).
pub const MIN_PHYSICS_HZ: f64 = 10.0;
/// The fastest physics rate, Hz.
pub const MAX_PHYSICS_HZ: f64 = 100_000.0;
/// The slowest camera rate, Hz.
pub const MIN_CAMERA_HZ: f64 = 0.1;
/// The longest simulated duration, s.
pub const MAX_DURATION_S: f64 = 3600.0;
/// The most physics steps in a run (duration × physics rate).
pub const MAX_PHYSICS_STEPS: f64 = 1e8;
/// How far from the world origin anything may be placed, m.
pub const MAX_DISTANCE_M: f64 = 1000.0;
/// The largest focal length, px ([`crate::camera::limits::MAX_FOCAL_PX`],
/// the bound of every camera however it is given).
pub const MAX_FOCAL_PX: f64 = crate::camera::limits::MAX_FOCAL_PX;
/// The largest animation stride, camera frames.
pub const MAX_ANIMATION_STRIDE: u64 = 100_000;
/// What a rerun recording asked of a build without the `rerun` feature
/// gets told.
pub(crate) const WITHOUT_RERUN: &str =
    "servocell was built without the rerun feature: cargo build --features rerun";
/// The largest animation shrink factor.
pub const MAX_ANIMATION_SHRINK: u64 = 16;

/// Checks values of one scenario file; every failure names the key.
pub(super) struct Check<'a> {
    file: &'a Path,
}

type Checked = Result<(), ScenarioError>;

impl Check<'_> {
    fn fail(&self, key: &str, value: impl Display, problem: impl Into<String>) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.file.to_path_buf(),
            key: key.to_owned(),
            value: value.to_string(),
            problem: problem.into(),
        }
    }

    /// A finite number above zero.
    fn positive(&self, key: &str, value: f64) -> Checked {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(self.fail(key, readable(value), "must be a positive number"))
        }
    }

    /// A finite number in `[low, high]`.
    fn within(&self, key: &str, value: f64, low: f64, high: f64, unit: &str) -> Checked {
        if value.is_finite() && (low..=high).contains(&value) {
            Ok(())
        } else {
            Err(self.fail(
                key,
                readable(value),
                format!("must be between {low} and {high}{unit}"),
            ))
        }
    }

    /// A positive number no larger than `high`.
    fn positive_up_to(&self, key: &str, value: f64, high: f64, unit: &str) -> Checked {
        self.positive(key, value)?;
        if value <= high {
            Ok(())
        } else {
            Err(self.fail(
                key,
                readable(value),
                format!("must be at most {high}{unit}"),
            ))
        }
    }

    /// Every element finite and within ±`bound`; the error names the element.
    fn coordinates(&self, key: &str, values: &[f64], bound: f64) -> Checked {
        for (i, value) in values.iter().enumerate() {
            if !(value.is_finite() && value.abs() <= bound) {
                return Err(self.fail(
                    &format!("{key}[{i}]"),
                    readable(*value),
                    format!("must be a finite number within ±{bound}"),
                ));
            }
        }
        Ok(())
    }

    /// An integer in `[low, high]`.
    fn count(&self, key: &str, value: u64, low: u64, high: u64) -> Checked {
        if (low..=high).contains(&value) {
            Ok(())
        } else {
            Err(self.fail(key, value, format!("must be between {low} and {high}")))
        }
    }

    /// A colour the renderer draws and the detector knows.
    fn color(&self, key: &str, name: &str) -> Checked {
        if marker_rgb(name).is_some() {
            Ok(())
        } else {
            Err(self.fail(
                key,
                format!("\"{name}\""),
                "unknown colour (red, orange, yellow, green, cyan, blue, purple, magenta)",
            ))
        }
    }
}

impl Scenario {
    /// Checks every value that has a range, each config its own, then the
    /// rules that tie configs together.
    pub fn validate(&self, file: &Path) -> Checked {
        let check = Check { file };
        self.arm.validate(&check)?;
        for (i, camera) in self.cameras.iter().enumerate() {
            camera.validate(&check, &format!("cameras[{i}]"))?;
        }
        for (i, marker) in self.markers.iter().enumerate() {
            marker.validate(&check, &format!("markers[{i}]"))?;
        }
        unique_names(
            &check,
            "cameras",
            self.cameras.iter().map(|c| c.name.as_str()),
        )?;
        unique_names(
            &check,
            "markers",
            self.markers.iter().map(|m| m.name.as_str()),
        )?;
        for (i, plane) in self.planes.iter().enumerate() {
            plane.validate(&check, &format!("planes[{i}]"))?;
        }
        unique_names(
            &check,
            "planes",
            self.planes.iter().map(|p| p.name.as_str()),
        )?;
        self.object.validate(&check)?;
        self.object.check_above(&check, self.table.top_z_m)?;
        self.table.validate(&check)?;
        self.lights.validate(&check)?;
        self.task.validate(&check)?;
        self.stereo.validate(&check)?;
        self.eye_in_hand.validate(&check)?;
        self.runtime.validate(&check)?;
        self.faults.validate(&check)?;
        self.validate_across(&check)
    }

    /// The rules between configs.
    fn validate_across(&self, check: &Check) -> Checked {
        let steps = self.task.duration_s * self.runtime.physics_hz;
        if steps > MAX_PHYSICS_STEPS {
            return Err(check.fail(
                "task.duration_s",
                self.task.duration_s,
                format!(
                    "times runtime.physics_hz = {} makes {steps:.3e} physics steps, more than {MAX_PHYSICS_STEPS:.0e}",
                    self.runtime.physics_hz
                ),
            ));
        }
        if self.eye_in_hand.reference_point >= self.object.points() {
            return Err(check.fail(
                "eye_in_hand.reference_point",
                self.eye_in_hand.reference_point,
                format!(
                    "must be less than {}, the object's points (object.markers, four times that with object.tags)",
                    self.object.points()
                ),
            ));
        }
        if self.task.kind == TaskKind::EyeInHand && self.object.points() < MIN_OBJECT_MARKERS {
            return Err(check.fail(
                "object.markers",
                self.object.markers,
                format!(
                    "the eye-in-hand task needs at least {MIN_OBJECT_MARKERS} points: markers, or tags of four corners each"
                ),
            ));
        }
        if self.runtime.features == FeatureSource::Projected {
            let sensor = self
                .cameras
                .iter()
                .position(|camera| camera.sensor.is_some())
                .map(|i| (format!("cameras[{i}].sensor"), "{...}".to_owned()));
            let needs_images = if self.faults.pixel_noise_std > 0.0 {
                Some((
                    "faults.pixel_noise_std".to_owned(),
                    self.faults.pixel_noise_std.to_string(),
                ))
            } else {
                self.faults
                    .occlusion_start_s
                    .map(|start| ("faults.occlusion_start_s".to_owned(), start.to_string()))
                    .or(sensor)
            };
            if let Some((key, value)) = needs_images {
                return Err(check.fail(
                    &key,
                    value,
                    "acts on the rendered images, and runtime.features = \"projected\" renders none for perception (use \"detected\", or faults.feature_noise_px)",
                ));
            }
        }
        self.check_tag_ids(check)?;
        let keys: Vec<String> = (0..self.markers.len())
            .map(|i| format!("markers[{i}].color"))
            .collect();
        let colors: Vec<(&str, &String)> = keys
            .iter()
            .map(String::as_str)
            .zip(self.markers.iter().map(|m| &m.color))
            .filter(|(_, color)| !color.is_empty())
            // Tags are read by their codes, not their colour.
            .chain(
                self.object
                    .tags
                    .is_none()
                    .then_some(("object.color", &self.object.color)),
            )
            .collect();
        for (i, (key, color)) in colors.iter().enumerate() {
            if let Some((other, _)) = colors[..i].iter().find(|(_, c)| c == color) {
                return Err(check.fail(
                    key,
                    format!("\"{color}\""),
                    format!("must differ from {other}: the detector tells markers apart by colour"),
                ));
            }
        }
        Ok(())
    }
}

impl ArmConfig {
    fn validate(&self, check: &Check) -> Checked {
        check.coordinates("arm.base_xyz", &self.base_xyz, MAX_DISTANCE_M)?;
        check.coordinates("arm.base_rpy", &self.base_rpy, 100.0)?;
        check.coordinates("arm.joints", &self.joints, 1e3)
    }
}

/// The least side of a `[[planes]]` item, m.
pub const MIN_PLANE_SIDE_M: f64 = 1e-6;

impl PlaneConfig {
    /// Its size, pose and image's name; the image itself is read when the
    /// cell is resolved, relative to the scenario file.
    fn validate(&self, check: &Check, prefix: &str) -> Checked {
        for (i, side) in self.size_m.iter().enumerate() {
            // A micrometre at least: the renderer's vertices are f32.
            check.within(
                &format!("{prefix}.size_m[{i}]"),
                *side,
                MIN_PLANE_SIDE_M,
                MAX_DISTANCE_M,
                " m",
            )?;
        }
        check.coordinates(&format!("{prefix}.xyz"), &self.xyz, MAX_DISTANCE_M)?;
        check.coordinates(&format!("{prefix}.rpy"), &self.rpy, 1e3)?;
        if self.image.as_os_str().is_empty() {
            return Err(check.fail(&format!("{prefix}.image"), "\"\"", "names no file"));
        }
        Ok(())
    }
}

/// The most cameras or markers a scenario may list.
pub const MAX_ITEMS: usize = 64;

/// Names non-empty, distinct, and at most [`MAX_ITEMS`] of them.
fn unique_names<'a>(check: &Check, list: &str, names: impl Iterator<Item = &'a str>) -> Checked {
    let names: Vec<&str> = names.collect();
    check.count(list, names.len() as u64, 0, MAX_ITEMS as u64)?;
    for (i, name) in names.iter().enumerate() {
        if name.is_empty() {
            return Err(check.fail(&format!("{list}[{i}].name"), "\"\"", "must not be empty"));
        }
        if names[..i].contains(name) {
            return Err(check.fail(
                &format!("{list}[{i}].name"),
                format!("\"{name}\""),
                format!("names two of the {list}"),
            ));
        }
    }
    Ok(())
}

impl MountConfig {
    fn validate(&self, check: &Check, prefix: &str) -> Checked {
        check.coordinates(&format!("{prefix}.xyz"), &self.xyz, MAX_DISTANCE_M)?;
        for (key, value) in [
            ("rpy", self.rpy),
            ("forward", self.forward),
            ("down", self.down),
        ] {
            if let Some(value) = value {
                check.coordinates(&format!("{prefix}.{key}"), &value, 1e3)?;
            }
        }
        Ok(())
    }
}

impl IntrinsicsConfig {
    /// The keys' bounds, those of [`crate::camera::limits`] (the cell
    /// checks the resolved camera again, whatever its values came from).
    fn validate(&self, check: &Check, prefix: &str) -> Checked {
        for (key, value) in [("width", self.width), ("height", self.height)] {
            if let Some(value) = value {
                check.count(
                    &format!("{prefix}.{key}"),
                    value.into(),
                    (*IMAGE_SIZE_PX.start()).into(),
                    (*IMAGE_SIZE_PX.end()).into(),
                )?;
            }
        }
        for (key, value) in [("fx", self.fx), ("fy", self.fy)] {
            if let Some(value) = value {
                check.within(
                    &format!("{prefix}.{key}"),
                    value,
                    *FOCAL_PX.start(),
                    *FOCAL_PX.end(),
                    " px",
                )?;
            }
        }
        // Without a width or height key the largest image bounds cx and cy.
        let side = self.width.max(self.height).unwrap_or(*IMAGE_SIZE_PX.end());
        let centre = principal_point_px(side, side);
        for (key, value) in [("cx", self.cx), ("cy", self.cy)] {
            if let Some(value) = value {
                check.within(
                    &format!("{prefix}.{key}"),
                    value,
                    *centre.start(),
                    *centre.end(),
                    " px",
                )?;
            }
        }
        if let Some(skew) = self.skew {
            check.within(
                &format!("{prefix}.skew"),
                skew,
                -MAX_SKEW_PX,
                MAX_SKEW_PX,
                " px",
            )?;
        }
        if let Some(distortion) = &self.distortion {
            for (name, value) in coefficient_names(distortion)
                .iter()
                .zip(distortion.coefficients())
            {
                check.within(
                    &format!("{prefix}.distortion.{name}"),
                    value,
                    -MAX_DISTORTION_COEFFICIENT,
                    MAX_DISTORTION_COEFFICIENT,
                    "",
                )?;
            }
        }
        Ok(())
    }
}

impl CameraConfig {
    fn validate(&self, check: &Check, prefix: &str) -> Checked {
        self.intrinsics
            .validate(check, &format!("{prefix}.intrinsics"))?;
        self.mount.validate(check, &format!("{prefix}.mount"))?;
        self.believed
            .intrinsics
            .validate(check, &format!("{prefix}.believed.intrinsics"))?;
        if let Some(mount) = &self.believed.mount {
            mount.validate(check, &format!("{prefix}.believed.mount"))?;
        }
        if let Some(sensor) = &self.sensor {
            sensor.validate().map_err(|error| {
                let (key, value, problem) = match &error {
                    SensorError::OutOfRange {
                        key,
                        value,
                        expected,
                    } => (*key, readable(*value), format!("must be {expected}")),
                    SensorError::BitDepth { value } => (
                        "sensor.bits",
                        value.to_string(),
                        "must be 1 to 16".to_owned(),
                    ),
                    SensorError::BlackLevel { value, max_dn, .. } => (
                        "sensor.black_level_dn",
                        value.to_string(),
                        format!("must be below 2^bits - 1 = {max_dn} DN"),
                    ),
                    other => ("sensor", String::new(), other.to_string()),
                };
                check.fail(&format!("{prefix}.{key}"), value, problem)
            })?;
        }
        Ok(())
    }
}

impl Scenario {
    /// Every tag in the cell, the markers' and the object's, has its own
    /// code (a detector tells tags apart by nothing else); and a tool tag
    /// needs a taught target, since the tool marker ends where the target
    /// is and two tags cannot share a place.
    fn check_tag_ids(&self, check: &Check) -> Checked {
        // (key, its value, family, id) of every tag.
        let object_ids = self.object.tags.iter().flat_map(|tags| {
            (tags.first_id..).take(self.object.markers).map(move |id| {
                let key = "object.tags.first_id".to_owned();
                (key, tags.first_id, tags.family, id)
            })
        });
        let tags: Vec<(String, u32, crate::vision::TagFamily, u32)> = self
            .markers
            .iter()
            .enumerate()
            .filter_map(|(i, marker)| {
                let tag = marker.tag.as_ref()?;
                Some((format!("markers[{i}].tag.id"), tag.id, tag.family, tag.id))
            })
            .chain(object_ids)
            .collect();
        for (i, (key, value, family, id)) in tags.iter().enumerate() {
            if let Some((other, ..)) = tags[..i].iter().find(|(_, _, f, d)| f == family && d == id)
            {
                return Err(check.fail(
                    key,
                    value,
                    format!(
                        "the cell would have the tag {family}:{id} twice (it is also {other}'s): every tag needs its own id"
                    ),
                ));
            }
        }
        if self.task.kind != TaskKind::Stereo || self.stereo.target == StereoTarget::Taught {
            return Ok(());
        }
        let tool = self
            .markers
            .iter()
            .find(|marker| marker.name == self.stereo.tool_marker);
        if tool.is_some_and(|marker| marker.tag.is_some()) {
            return Err(check.fail(
                "stereo.target",
                "\"marker\"",
                format!(
                    "the tool marker \"{}\" is a tag, which would end in the target marker's place, the two drawn into each other: use stereo.target = \"taught\" (the tool tag seen at the goal)",
                    self.stereo.tool_marker
                ),
            ));
        }
        Ok(())
    }
}

impl MarkerConfig {
    /// A ball has a colour and a radius and no orientation; a tag a size,
    /// an id of its family and neither colour nor radius.
    fn validate(&self, check: &Check, prefix: &str) -> Checked {
        check.coordinates(&format!("{prefix}.xyz"), &self.xyz, MAX_DISTANCE_M)?;
        let Some(tag) = &self.tag else {
            if self.rpy != [0.0; 3] {
                return Err(check.fail(
                    &format!("{prefix}.rpy"),
                    format!("{:?}", self.rpy),
                    "a ball has no orientation (only a tag marker, markers[i].tag, takes rpy)",
                ));
            }
            check.color(&format!("{prefix}.color"), &self.color)?;
            return check.positive_up_to(&format!("{prefix}.radius_m"), self.radius_m, 1.0, " m");
        };
        for (key, given) in [
            ("color", !self.color.is_empty()),
            ("radius_m", self.radius_m != 0.0),
        ] {
            if given {
                return Err(check.fail(
                    &format!("{prefix}.{key}"),
                    if key == "color" {
                        format!("\"{}\"", self.color)
                    } else {
                        self.radius_m.to_string()
                    },
                    "a tag marker is read by its code: leave out color and radius_m (or tag)",
                ));
            }
        }
        for (i, angle) in self.rpy.iter().enumerate() {
            check.within(
                &format!("{prefix}.rpy[{i}]"),
                *angle,
                -std::f64::consts::TAU,
                std::f64::consts::TAU,
                " rad",
            )?;
        }
        check.positive_up_to(&format!("{prefix}.tag.size_m"), tag.size_m, 1.0, " m")?;
        let count = tag.family.code_count();
        if tag.id >= count {
            return Err(check.fail(
                &format!("{prefix}.tag.id"),
                tag.id,
                format!("{} has ids 0 to {}", tag.family, count - 1),
            ));
        }
        Ok(())
    }
}

impl ObjectConfig {
    fn validate(&self, check: &Check) -> Checked {
        check.coordinates("object.centre_xyz", &self.centre_xyz, MAX_DISTANCE_M)?;
        for (i, size) in self.size_m.iter().enumerate() {
            check.positive_up_to(&format!("object.size_m[{i}]"), *size, 10.0, " m")?;
        }
        check.count(
            "object.markers",
            self.markers as u64,
            1,
            MAX_OBJECT_MARKERS as u64,
        )?;
        check.color("object.color", &self.color)?;
        check.positive_up_to("object.radius_m", self.radius_m, 1.0, " m")?;
        check.within(
            "object.min_separation_m",
            self.min_separation_m,
            0.0,
            10.0,
            " m",
        )?;
        match &self.tags {
            Some(tags) => tags.validate(check, self.markers, self.min_separation_m),
            None => Ok(()),
        }
    }

    /// Tags stand on posts on the table: the object's box must start above
    /// its top, or a tag would lie in it.
    fn check_above(&self, check: &Check, table_top_z_m: f64) -> Checked {
        let bottom_z_m = self.centre_xyz[2] - self.size_m[2] / 2.0;
        if self.tags.is_some() && bottom_z_m <= table_top_z_m {
            return Err(check.fail(
                "object.centre_xyz",
                format!("{:?}", self.centre_xyz),
                format!(
                    "with object.tags the object's box (object.size_m[2] = {}) must start above table.top_z_m = {}: its bottom is at {} m",
                    readable(self.size_m[2]),
                    readable(table_top_z_m),
                    readable(bottom_z_m)
                ),
            ));
        }
        Ok(())
    }
}

impl TagsConfig {
    /// The size, the ids of `markers` tags, and a separation that keeps
    /// the tags apart in top view.
    fn validate(&self, check: &Check, markers: usize, min_separation_m: f64) -> Checked {
        check.positive_up_to("object.tags.size_m", self.size_m, 1.0, " m")?;
        let count = self.family.code_count();
        if markers as u64 > u64::from(count) {
            return Err(check.fail(
                "object.markers",
                markers,
                format!("{} has only {count} tags", self.family),
            ));
        }
        let last = u64::from(self.first_id) + markers as u64 - 1;
        if last >= u64::from(count) {
            return Err(check.fail(
                "object.tags.first_id",
                self.first_id,
                format!(
                    "{markers} tags from id {} end at id {last}, but {} has ids 0 to {}",
                    self.first_id,
                    self.family,
                    count - 1
                ),
            ));
        }
        // Tags whose centres are closer than their diagonal (white ring
        // included) can overlap in top view, and one would hide another.
        let diagonal_m = self.diagonal_m();
        if min_separation_m < diagonal_m {
            return Err(check.fail(
                "object.min_separation_m",
                readable(min_separation_m),
                format!(
                    "must be at least {:.4} m, the diagonal of a {} tag of object.tags.size_m = {} m with its white ring, or the tags may overlap",
                    // Rounded up: the value shown is enough.
                    (diagonal_m * 1e4).ceil() / 1e4,
                    self.family,
                    readable(self.size_m)
                ),
            ));
        }
        Ok(())
    }
}

impl TableConfig {
    fn validate(&self, check: &Check) -> Checked {
        check.coordinates("table.centre_xy", &self.centre_xy, MAX_DISTANCE_M)?;
        check.within("table.top_z_m", self.top_z_m, 0.0, 100.0, " m")?;
        for (i, size) in self.size_xy_m.iter().enumerate() {
            check.positive_up_to(&format!("table.size_xy_m[{i}]"), *size, 100.0, " m")?;
        }
        for (i, channel) in self.rgb.iter().enumerate() {
            check.within(&format!("table.rgb[{i}]"), *channel, 0.0, 1.0, "")?;
        }
        Ok(())
    }
}

impl LightsConfig {
    fn validate(&self, check: &Check) -> Checked {
        for (name, rgb) in [
            ("ambient", &self.ambient),
            ("directional", &self.directional),
        ] {
            for (i, channel) in rgb.iter().enumerate() {
                check.within(&format!("lights.{name}[{i}]"), *channel, 0.0, 10.0, "")?;
            }
        }
        check.coordinates("lights.direction_to_light", &self.direction_to_light, 1e3)
    }
}

impl TaskConfig {
    fn validate(&self, check: &Check) -> Checked {
        check.positive_up_to("task.duration_s", self.duration_s, MAX_DURATION_S, " s")?;
        check.positive("task.tolerance_m", self.tolerance_m)?;
        check.positive("task.tolerance_deg", self.tolerance_deg)?;
        check.within("task.settle_s", self.settle_s, 0.0, MAX_DURATION_S, " s")
    }
}

impl StereoConfig {
    fn validate(&self, check: &Check) -> Checked {
        check.positive_up_to("stereo.gain_scale", self.gain_scale, 1e3, "")?;
        check.within(
            "stereo.error_angle_deg",
            self.error_angle_deg,
            -90.0,
            90.0,
            " deg",
        )?;
        check.positive_up_to("stereo.start_radius_m", self.start_radius_m, 100.0, " m")?;
        if let Some(offset) = &self.start_offset_m {
            check.coordinates("stereo.start_offset_m", offset, 10.0)?;
        }
        Ok(())
    }
}

impl EyeInHandConfig {
    fn validate(&self, check: &Check) -> Checked {
        check.positive_up_to("eye_in_hand.lambda_v", self.lambda_v, 1e3, " 1/s")?;
        check.positive_up_to("eye_in_hand.lambda_w", self.lambda_w, 1e3, " 1/s")?;
        check.positive("eye_in_hand.delta", self.delta)?;
        check.within(
            "eye_in_hand.delta_ramp",
            self.delta_ramp,
            0.0,
            self.delta,
            " (eye_in_hand.delta)",
        )?;
        check.positive_up_to(
            "eye_in_hand.plan_duration_s",
            self.plan_duration_s,
            MAX_DURATION_S,
            " s",
        )?;
        check.positive_up_to("eye_in_hand.classic_gain", self.classic_gain, 1e3, " 1/s")?;
        for (key, xyz) in [
            ("eye_in_hand.goal_camera_xyz", &self.goal_camera_xyz),
            ("eye_in_hand.goal_look_at_xyz", &self.goal_look_at_xyz),
            ("eye_in_hand.start_camera_xyz", &self.start_camera_xyz),
            ("eye_in_hand.start_look_at_xyz", &self.start_look_at_xyz),
        ] {
            check.coordinates(key, xyz, MAX_DISTANCE_M)?;
        }
        check.within(
            "eye_in_hand.goal_roll_deg",
            self.goal_roll_deg,
            -360.0,
            360.0,
            " deg",
        )?;
        check.within(
            "eye_in_hand.start_roll_deg",
            self.start_roll_deg,
            -360.0,
            360.0,
            " deg",
        )?;
        for (key, value) in [
            ("eye_in_hand.fx_error", self.fx_error),
            ("eye_in_hand.fy_error", self.fy_error),
            ("eye_in_hand.depth_error", self.depth_error),
        ] {
            if !(value > -0.95 && value < 10.0) {
                return Err(check.fail(
                    key,
                    value,
                    "must be a relative error between -0.95 and 10",
                ));
            }
        }
        check.coordinates(
            "eye_in_hand.principal_point_shift_px",
            &self.principal_point_shift_px,
            1e4,
        )?;
        check.within(
            "eye_in_hand.hand_eye_rotation_deg",
            self.hand_eye_rotation_deg,
            -180.0,
            180.0,
            " deg",
        )?;
        check.coordinates(
            "eye_in_hand.hand_eye_rotation_axis",
            &self.hand_eye_rotation_axis,
            1e6,
        )?;
        if self.hand_eye_rotation_axis.iter().all(|c| *c == 0.0) {
            return Err(check.fail(
                "eye_in_hand.hand_eye_rotation_axis",
                format!("{:?}", self.hand_eye_rotation_axis),
                "must not be zero",
            ));
        }
        check.coordinates(
            "eye_in_hand.hand_eye_translation_m",
            &self.hand_eye_translation_m,
            1.0,
        )
    }
}

impl RuntimeConfig {
    fn validate(&self, check: &Check) -> Checked {
        check.within(
            "runtime.physics_hz",
            self.physics_hz,
            1.0,
            MAX_PHYSICS_HZ,
            " Hz",
        )?;
        check.within(
            "runtime.camera_hz",
            self.camera_hz,
            MIN_CAMERA_HZ,
            self.physics_hz,
            " Hz (runtime.physics_hz)",
        )?;
        check.positive_up_to(
            "runtime.command_timeout_s",
            self.command_timeout_s,
            MAX_DURATION_S,
            " s",
        )?;
        check.positive_up_to(
            "runtime.lost_timeout_s",
            self.lost_timeout_s,
            MAX_DURATION_S,
            " s",
        )?;
        if let Some(budget_s) = self.law_budget_s {
            check.positive_up_to("runtime.law_budget_s", budget_s, MAX_DURATION_S, " s")?;
        }
        check.count(
            "runtime.animation_stride",
            self.animation_stride.into(),
            0,
            MAX_ANIMATION_STRIDE,
        )?;
        check.count(
            "runtime.animation_shrink",
            self.animation_shrink.into(),
            1,
            MAX_ANIMATION_SHRINK,
        )?;
        check.count(
            "runtime.rerun_image_stride",
            self.rerun_image_stride.into(),
            0,
            MAX_ANIMATION_STRIDE,
        )?;
        match &self.rerun {
            Some(path) if path.extension().is_none_or(|extension| extension != "rrd") => Err(check
                .fail(
                    "runtime.rerun",
                    format!("\"{}\"", path.display()),
                    "must name a file ending in .rrd",
                )),
            Some(path) if !cfg!(feature = "rerun") => Err(check.fail(
                "runtime.rerun",
                format!("\"{}\"", path.display()),
                WITHOUT_RERUN,
            )),
            _ => Ok(()),
        }
    }
}

impl FaultConfig {
    fn validate(&self, check: &Check) -> Checked {
        if !(0.0..1.0).contains(&self.drop_probability) {
            return Err(check.fail(
                "faults.drop_probability",
                self.drop_probability,
                "must be in [0, 1)",
            ));
        }
        check.count(
            "faults.delay_frames",
            self.delay_frames.into(),
            0,
            MAX_DELAY_FRAMES.into(),
        )?;
        check.within(
            "faults.pixel_noise_std",
            self.pixel_noise_std,
            0.0,
            100.0,
            " grey levels",
        )?;
        check.within(
            "faults.feature_noise_px",
            self.feature_noise_px,
            0.0,
            100.0,
            " px",
        )?;
        if let Some(start) = self.occlusion_start_s {
            check.within("faults.occlusion_start_s", start, 0.0, MAX_DURATION_S, " s")?;
        }
        check.within(
            "faults.occlusion_duration_s",
            self.occlusion_duration_s,
            0.0,
            MAX_DURATION_S,
            " s",
        )
    }
}
