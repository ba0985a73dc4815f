//! The perturbation axes: what a level of each does to a task's scenario.
//! Every axis is applied to the scenario file's keys, so a case is a
//! scenario a user can run alone (`servocell run TASK --set ...`), and the
//! same perturbation reaches the full loop and the kinematic plant.

use serde::{Deserialize, Serialize};

use crate::camera::Distortion;
use crate::camera::sensor::{MAX_EXPOSURE_S, MAX_LINE_TIME_S, SensorModel};
use crate::scenario::{Cell, Scenario, TagsConfig, TaskKind};

/// A named perturbation axis; its level's unit is [`Axis::unit`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Axis {
    /// The believed camera rotated, deg: the hand-eye rotation
    /// (`eye_in_hand.hand_eye_rotation_deg`, about `eye_in_hand.hand_eye_rotation_axis`)
    /// of an eye-in-hand task; both cameras of a stereo task
    /// (`stereo.error_angle_deg`, of `stereo.error_type`).
    CameraRotation,
    /// The believed focal lengths too large by this fraction (0.1: +10 %
    /// on fx and fy).
    IntrinsicScale,
    /// The believed principal point shifted by this many px along u and v.
    PrincipalPoint,
    /// The believed hand-eye translation off by this distance along
    /// (1, −1, 1), m (eye-in-hand only).
    HandEyeTranslation,
    /// The believed reference depths too large by this fraction
    /// (eye-in-hand only).
    Depth,
    /// A true plumb-bob lens of this k1 that the law believes absent.
    Distortion,
    /// Gaussian noise on every measured centroid, σ px
    /// (`faults.feature_noise_px`).
    FeatureNoise,
    /// The images reach perception this many frames late
    /// (`faults.delay_frames`).
    Latency,
    /// The probability that a frame set is lost (`faults.drop_probability`).
    FrameDrop,
    /// A card held over the task's (first) camera from t = 1 s for this
    /// long, s.
    Occlusion,
    /// Every task camera sees through an EMVA 1288 sensor (its own, else
    /// the default one) exposed for this long, ms: shorter is darker and
    /// noisier (the default sensor's white is 90 % of its range at 10 ms).
    /// It needs rendered images: the kinematic mode runs none of its
    /// cases.
    Exposure,
    /// Every task camera's sensor (its own, else the default one) reads
    /// its rows through a rolling shutter of this line time, µs: a moving
    /// image is skewed. It needs rendered images, as the exposure does.
    LineTime,
    /// The directional light tilted from overhead towards +x by this
    /// angle, deg (`lights.direction_to_light`): the shading across a lit
    /// sphere shifts its centroid. It needs rendered images.
    Light,
    /// The eye-in-hand object's markers replaced by [`TAG_COUNT`] tag36h11
    /// AprilTags of this side, cm (`object.tags`), served on by their 16
    /// corners, apart by their diagonal and 5 %: the task's object box must
    /// hold four that far apart (a `setup` failure says so otherwise: 6 cm
    /// tags do not fit the 16 cm box of `optical-axis-rotation`). It needs
    /// rendered images (the detector reads the tags); eye-in-hand only.
    Tags,
}

/// How many tags the [`Axis::Tags`] object has: 16 corners, the points of
/// the 16-marker object it replaces.
pub const TAG_COUNT: usize = 4;

serde_names!(Axis);

/// Why a perturbation cannot be applied to a task's scenario.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PerturbationError {
    /// A level the axis does not take.
    #[error("axis {axis}: level {level} {problem}")]
    Level {
        /// The axis.
        axis: Axis,
        /// The level.
        level: f64,
        /// What is wrong with it (`must be in [0, 1)`).
        problem: &'static str,
    },
    /// An axis that means nothing for the task.
    #[error("axis {axis} does not apply to the {} task", .kind.label())]
    NotApplicable {
        /// The axis.
        axis: Axis,
        /// The task's kind.
        kind: TaskKind,
    },
    /// A camera the task names that the scenario does not have.
    #[error("the task's camera '{name}' is not in the scenario")]
    NoCamera {
        /// Its name.
        name: String,
    },
}

impl Axis {
    /// Every axis, in the order of the reports.
    pub const ALL: [Axis; 14] = [
        Axis::CameraRotation,
        Axis::IntrinsicScale,
        Axis::PrincipalPoint,
        Axis::HandEyeTranslation,
        Axis::Depth,
        Axis::Distortion,
        Axis::FeatureNoise,
        Axis::Latency,
        Axis::FrameDrop,
        Axis::Occlusion,
        Axis::Exposure,
        Axis::LineTime,
        Axis::Light,
        Axis::Tags,
    ];

    /// The unit of its levels.
    pub fn unit(self) -> &'static str {
        match self {
            Axis::CameraRotation => "deg",
            Axis::IntrinsicScale | Axis::Depth => "fraction",
            Axis::PrincipalPoint | Axis::FeatureNoise => "px",
            Axis::HandEyeTranslation => "m",
            Axis::Distortion => "k1",
            Axis::Latency => "frames",
            Axis::FrameDrop => "probability",
            Axis::Occlusion => "s",
            Axis::Exposure => "ms",
            Axis::LineTime => "µs",
            Axis::Light => "deg",
            Axis::Tags => "cm",
        }
    }

    /// Whether the nominal case (the scenario as it is) is its level 0:
    /// for every axis but those on the images: the exposure and the line
    /// time (the nominal camera has no sensor), the light (the nominal one
    /// is the scenario's) and the tags (the nominal markers are spheres).
    pub fn nominal_is_zero(self) -> bool {
        !self.needs_images()
    }

    /// Whether it acts on the rendered images, so that only the full loop
    /// can run it (the kinematic mode projects features and renders
    /// nothing).
    pub fn needs_images(self) -> bool {
        matches!(
            self,
            Axis::Exposure | Axis::LineTime | Axis::Light | Axis::Tags
        )
    }

    /// Whether it means anything for a task of `kind`.
    pub fn applies_to(self, kind: TaskKind) -> bool {
        !matches!(
            (self, kind),
            (
                Axis::HandEyeTranslation | Axis::Depth | Axis::Tags,
                TaskKind::Stereo
            )
        )
    }

    /// Whether `level` is one it takes (the scenario's own checks come on
    /// top, when the case is made).
    pub fn check_level(self, level: f64) -> Result<(), PerturbationError> {
        let fail = |problem: &'static str| {
            Err(PerturbationError::Level {
                axis: self,
                level,
                problem,
            })
        };
        if !level.is_finite() {
            return fail("is not a number");
        }
        match self {
            Axis::Latency if level < 0.0 || level.fract() != 0.0 => {
                fail("must be a whole number of frames")
            }
            Axis::FrameDrop if !(0.0..1.0).contains(&level) => fail("must be in [0, 1)"),
            Axis::FeatureNoise | Axis::Occlusion if level < 0.0 => fail("must not be negative"),
            Axis::IntrinsicScale | Axis::Depth if level <= -1.0 => fail("must be above -1"),
            Axis::Exposure if level <= 0.0 || level > 1e3 * MAX_EXPOSURE_S => {
                fail("must be in (0, 10000] ms")
            }
            Axis::LineTime if level <= 0.0 || level > 1e6 * MAX_LINE_TIME_S => {
                fail("must be in (0, 1000] µs")
            }
            Axis::Light if !(0.0..=90.0).contains(&level) => fail("must be in [0, 90] deg"),
            Axis::Tags if level <= 0.0 || level > MAX_TAG_CM => fail("must be in (0, 6] cm"),
            _ => Ok(()),
        }
    }

    /// Applies `level` to `scenario`, whose resolved cell (without the
    /// perturbation) is `cell`.
    pub fn apply(
        self,
        scenario: &mut Scenario,
        cell: &Cell,
        level: f64,
    ) -> Result<(), PerturbationError> {
        self.check_level(level)?;
        let kind = scenario.task.kind;
        if !self.applies_to(kind) {
            return Err(PerturbationError::NotApplicable { axis: self, kind });
        }
        let cameras = task_cameras(scenario, cell)?;
        match (self, kind) {
            (Axis::CameraRotation, TaskKind::EyeInHand) => {
                scenario.eye_in_hand.hand_eye_rotation_deg = level
            }
            (Axis::CameraRotation, TaskKind::Stereo) => scenario.stereo.error_angle_deg = level,
            (Axis::IntrinsicScale, TaskKind::EyeInHand) => {
                scenario.eye_in_hand.fx_error = level;
                scenario.eye_in_hand.fy_error = level;
            }
            (Axis::PrincipalPoint, TaskKind::EyeInHand) => {
                scenario.eye_in_hand.principal_point_shift_px = [level, level];
            }
            (Axis::IntrinsicScale | Axis::PrincipalPoint, TaskKind::Stereo) => {
                for (config, truth) in cameras {
                    let believed = &mut scenario.cameras[config].believed.intrinsics;
                    let intrinsics = cell.cameras[truth].truth.intrinsics;
                    if self == Axis::IntrinsicScale {
                        believed.fx = Some(intrinsics.fx * (1.0 + level));
                        believed.fy = Some(intrinsics.fy * (1.0 + level));
                    } else {
                        believed.cx = Some(intrinsics.cx + level);
                        believed.cy = Some(intrinsics.cy + level);
                    }
                }
            }
            (Axis::HandEyeTranslation, _) => {
                let along = level / 3f64.sqrt();
                scenario.eye_in_hand.hand_eye_translation_m = [along, -along, along];
            }
            (Axis::Depth, _) => scenario.eye_in_hand.depth_error = level,
            (Axis::Distortion, _) => {
                for (config, _) in cameras {
                    let camera = &mut scenario.cameras[config];
                    camera.intrinsics.distortion = Some(Distortion::PlumbBob {
                        k1: level,
                        k2: 0.0,
                        p1: 0.0,
                        p2: 0.0,
                        k3: 0.0,
                    });
                    camera.believed.intrinsics.distortion = Some(Distortion::None);
                }
            }
            (Axis::Exposure | Axis::LineTime, _) => {
                for (config, _) in cameras {
                    let sensor = scenario.cameras[config]
                        .sensor
                        .get_or_insert_with(SensorModel::default);
                    if self == Axis::Exposure {
                        sensor.exposure_s = level * 1e-3;
                    } else {
                        sensor.line_time_s = level / 1e6;
                    }
                }
            }
            (Axis::Light, _) => {
                let tilt = level.to_radians();
                scenario.lights.direction_to_light = [tilt.sin(), 0.0, tilt.cos()];
            }
            (Axis::Tags, _) => {
                let tags = TagsConfig {
                    size_m: level / 100.0,
                    ..TagsConfig::default()
                };
                // Apart by their diagonal and 5 % more: never touching.
                let object = &mut scenario.object;
                object.min_separation_m = object.min_separation_m.max(1.05 * tags.diagonal_m());
                object.markers = TAG_COUNT;
                object.tags = Some(tags);
                if scenario.eye_in_hand.reference_point >= object.points() {
                    scenario.eye_in_hand.reference_point = 0;
                }
            }
            (Axis::FeatureNoise, _) => scenario.faults.feature_noise_px = level,
            (Axis::Latency, _) => scenario.faults.delay_frames = level as u32,
            (Axis::FrameDrop, _) => scenario.faults.drop_probability = level,
            (Axis::Occlusion, _) => {
                scenario.faults.occlusion_start_s = Some(OCCLUSION_START_S);
                scenario.faults.occlusion_duration_s = level;
                scenario.faults.occlusion_camera = match kind {
                    TaskKind::EyeInHand => scenario.eye_in_hand.camera.clone(),
                    TaskKind::Stereo => scenario.stereo.cameras[0].clone(),
                };
            }
        }
        Ok(())
    }
}

/// The largest tag the [`Axis::Tags`] object takes, cm: four fit apart in
/// the default object's 24 cm box.
pub const MAX_TAG_CM: f64 = 6.0;

/// When the occlusion axis's card comes, s.
pub const OCCLUSION_START_S: f64 = 1.0;

/// The task's cameras: their index in `scenario.cameras` and in
/// `cell.cameras`.
fn task_cameras(
    scenario: &Scenario,
    cell: &Cell,
) -> Result<Vec<(usize, usize)>, PerturbationError> {
    let names: Vec<&str> = match scenario.task.kind {
        TaskKind::EyeInHand => vec![scenario.eye_in_hand.camera.as_str()],
        TaskKind::Stereo => scenario.stereo.cameras.iter().map(String::as_str).collect(),
    };
    names
        .into_iter()
        .map(|name| {
            let config = scenario.cameras.iter().position(|c| c.name == name);
            let truth = cell.cameras.iter().position(|c| c.name == name);
            config
                .zip(truth)
                .ok_or_else(|| PerturbationError::NoCamera {
                    name: name.to_owned(),
                })
        })
        .collect()
}

/// One perturbation: the nominal case, or an axis at a level.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Perturbation {
    /// The axis, `None` for the nominal case.
    pub axis: Option<Axis>,
    /// Its level (0 for the nominal case).
    pub level: f64,
}

impl Perturbation {
    /// The nominal case: the task's scenario as it is.
    pub const NOMINAL: Perturbation = Perturbation {
        axis: None,
        level: 0.0,
    };

    /// The axis's name, `none` for the nominal case.
    pub fn axis_name(&self) -> String {
        self.axis
            .map_or_else(|| "none".to_owned(), |a| a.to_string())
    }

    /// Applies it (nothing for the nominal case).
    pub fn apply(&self, scenario: &mut Scenario, cell: &Cell) -> Result<(), PerturbationError> {
        match self.axis {
            Some(axis) => axis.apply(scenario, cell, self.level),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_exposure_axis_puts_a_sensor_on_the_task_cameras_only() {
        let mut scenario = Scenario::default();
        let cell = scenario.cell(None).unwrap();
        Axis::Exposure.apply(&mut scenario, &cell, 2.5).unwrap();
        let exposures: Vec<Option<f64>> = scenario
            .cameras
            .iter()
            .map(|c| c.sensor.as_ref().map(|s| s.exposure_s))
            .collect();
        // The default scenario's stereo task: both stereo cameras, not the
        // wrist camera.
        assert_eq!(exposures, [Some(0.0025), Some(0.0025), None]);
        for bad in [0.0, -1.0, 2e4, f64::NAN] {
            assert!(Axis::Exposure.check_level(bad).is_err(), "{bad}");
        }
        assert!(Axis::Exposure.needs_images() && !Axis::Occlusion.needs_images());
        Axis::LineTime.apply(&mut scenario, &cell, 30.0).unwrap();
        let line_times: Vec<Option<f64>> = scenario
            .cameras
            .iter()
            .map(|c| c.sensor.as_ref().map(|s| s.line_time_s))
            .collect();
        assert_eq!(line_times, [Some(30e-6), Some(30e-6), None]);
        for bad in [0.0, -1.0, 1001.0, f64::NAN] {
            assert!(Axis::LineTime.check_level(bad).is_err(), "{bad}");
        }
        assert!(Axis::LineTime.needs_images() && !Axis::LineTime.nominal_is_zero());
        assert!(!Axis::Exposure.nominal_is_zero() && Axis::Latency.nominal_is_zero());
    }

    #[test]
    fn the_light_and_tag_axes_set_their_keys_and_the_tags_resolve() {
        let mut scenario = Scenario::default();
        let cell = scenario.cell(None).unwrap();
        Axis::Light.apply(&mut scenario, &cell, 90.0).unwrap();
        let d = scenario.lights.direction_to_light;
        assert!((d[0] - 1.0).abs() < 1e-12 && d[2].abs() < 1e-12, "{d:?}");
        assert!(Axis::Light.check_level(91.0).is_err());
        assert!(matches!(
            Axis::Tags.apply(&mut scenario, &cell, 5.0),
            Err(PerturbationError::NotApplicable { .. })
        ));
        // The shipped wrist scenario, by name.
        let mut wrist = Scenario::load(std::path::Path::new("wrist")).unwrap();
        let wrist_cell = wrist.cell(None).unwrap();
        Axis::Tags.apply(&mut wrist, &wrist_cell, 6.0).unwrap();
        let tagged = wrist.cell(None).unwrap();
        assert_eq!(tagged.object_tags.len(), TAG_COUNT);
        assert_eq!(tagged.object_points.len(), 4 * TAG_COUNT);
        for bad in [0.0, -1.0, 6.5, f64::NAN] {
            assert!(Axis::Tags.check_level(bad).is_err(), "{bad}");
        }
        assert!(Axis::Tags.needs_images() && !Axis::Tags.nominal_is_zero());
    }
}
