//! Case files: the Monte Carlo's sampled cases written out, and a list of
//! cases evaluated, so that two versions (or two tools) can be compared
//! case by case.
//!
//! **Format** (JSON Lines, one JSON object per line, SI units, poses as a
//! translation and a unit quaternion `[x, y, z, w]`):
//!
//! 1. a header: `{"format": "servocell-hybrid-cases", "version": 1,
//!    "scene": {...}}` with the object points (world = reference camera
//!    frame), the reference point, the TRUE intrinsics `{fx, fy, cx, cy,
//!    skew}`, the TRUE `effector_from_camera` and the image size;
//! 2. one line per case: `{"case": N, "trial": T, "level": s,
//!    "magnitude": "exact"|"up-to", "initial_world_from_camera": pose,
//!    "believed_intrinsics": {...}, "believed_effector_from_camera": pose,
//!    "depth_scale": Ẑ*/Z*}`.
//!
//! Floats are written in the shortest form that reads back to the same
//! bits, so a case file written and read back gives identical results.
//! Reading holds the scene's image size and both cameras' intrinsics (the
//! TRUE one and every case's believed one, on the scene's image size) to
//! the bounds of every camera, [`crate::camera::limits`].

use std::path::{Path, PathBuf};

use nalgebra::{Point3, Quaternion, Translation3, UnitQuaternion};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::EyeInHandSweepError;
use super::calibration::{BelievedCalibration, ErrorMagnitude};
use super::run::{RunResult, simulate};
use super::scene::EyeInHandScene;
use super::sweep::EyeInHandSweep;
use crate::camera::calibration::Believed;
use crate::camera::{
    CameraError, CameraOutOfBounds, Intrinsics, PinholeCamera, check_image_size, check_intrinsics,
};
use crate::cancel::CancelFlag;
use crate::experiment::Completed;
use crate::experiment::tables::{display, write_csv};
use crate::geometry::Pose;
use crate::output::OutputError;
use crate::scenario::{MAX_OBJECT_MARKERS, MIN_OBJECT_MARKERS};
use crate::servo::EyeInHandLaw;

/// The format name in a case file's header.
pub const CASES_FORMAT: &str = "servocell-hybrid-cases";

/// A pose as a case file writes it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseRecord {
    /// The translation, m.
    pub translation: [f64; 3],
    /// The rotation as a unit quaternion `[x, y, z, w]`.
    pub quaternion_xyzw: [f64; 4],
}

impl PoseRecord {
    fn of(pose: &Pose) -> Self {
        let q = pose.rotation.quaternion();
        Self {
            translation: pose.translation.vector.into(),
            quaternion_xyzw: [q.i, q.j, q.k, q.w],
        }
    }

    /// The pose; an error names the `line` and the `field`.
    fn pose(&self, line: usize, field: &'static str) -> Result<Pose, CaseTextError> {
        let [x, y, z, w] = self.quaternion_xyzw;
        let norm = (x * x + y * y + z * z + w * w).sqrt();
        if !(self.translation.iter().all(|t| t.is_finite()) && (norm - 1.0).abs() < 1e-9) {
            return Err(CaseTextError::Pose { line, field, norm });
        }
        Ok(Pose::from_parts(
            Translation3::from(self.translation),
            // Already of unit norm: taken as written, so the bits round-trip.
            UnitQuaternion::new_unchecked(Quaternion::new(w, x, y, z)),
        ))
    }
}

/// Intrinsics as a case file writes them.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntrinsicsRecord {
    /// fx, px.
    pub fx: f64,
    /// fy, px.
    pub fy: f64,
    /// cx, px.
    pub cx: f64,
    /// cy, px.
    pub cy: f64,
    /// Skew, px.
    pub skew: f64,
}

impl IntrinsicsRecord {
    fn of(k: &Intrinsics) -> Self {
        Self {
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
            skew: k.skew,
        }
    }

    /// The intrinsics, held to the bounds of every camera
    /// ([`crate::camera::limits`]) for an image of `image_size` (the
    /// scene's: a case file's cameras have no size of their own, and no
    /// lens); the error names the `line`, the `field` and its part (`line
    /// 2: believed_intrinsics.fx: fx = 1e-300: must be between 1 and
    /// 100000 px`).
    fn intrinsics(
        &self,
        line: usize,
        field: &'static str,
        image_size: (u32, u32),
    ) -> Result<Intrinsics, CaseTextError> {
        let intrinsics =
            Intrinsics::new(self.fx, self.fy, self.cx, self.cy, self.skew).map_err(|source| {
                CaseTextError::Intrinsics {
                    line,
                    field,
                    source,
                }
            })?;
        check_intrinsics(&intrinsics, image_size.0, image_size.1).map_err(|source| {
            CaseTextError::IntrinsicsOutOfBounds {
                line,
                field,
                source,
            }
        })?;
        Ok(intrinsics)
    }
}

/// The scene of a case file's header.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneRecord {
    /// The object points, world (= reference camera) frame, m.
    pub points: Vec<[f64; 3]>,
    /// The point that defines e_ν (0-based).
    pub reference_point: usize,
    /// The TRUE intrinsics.
    pub intrinsics: IntrinsicsRecord,
    /// The TRUE `effector_from_camera`.
    pub effector_from_camera: PoseRecord,
    /// Image width and height, px.
    pub image_size: (u32, u32),
}

/// A case file's first line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Header {
    format: String,
    version: u32,
    scene: SceneRecord,
}

/// One case: where the run starts and what the laws believe.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseRecord {
    /// The case's index in the file.
    pub case: usize,
    /// The Monte Carlo trial it was drawn for.
    pub trial: usize,
    /// The calibration error level s.
    pub level: f64,
    /// How the level scaled the errors.
    pub magnitude: ErrorMagnitude,
    /// The TRUE camera's initial pose, world (= reference camera) frame.
    pub initial_world_from_camera: PoseRecord,
    /// The believed intrinsics.
    pub believed_intrinsics: IntrinsicsRecord,
    /// The believed `effector_from_camera` (hand-eye).
    pub believed_effector_from_camera: PoseRecord,
    /// Ẑ*/Z*: the believed reference depths over the true ones.
    pub depth_scale: f64,
}

/// A case ready to run.
#[derive(Clone, Debug)]
pub struct Case {
    /// As written in the file.
    pub record: CaseRecord,
    /// The TRUE camera's initial pose.
    pub initial_world_from_camera: Pose,
    /// What the laws believe.
    pub calibration: BelievedCalibration,
}

/// A case file's scene and cases.
#[derive(Clone, Debug)]
pub struct CaseFile {
    /// The scene.
    pub scene: EyeInHandScene,
    /// The cases, in file order.
    pub cases: Vec<Case>,
}

impl EyeInHandSweep {
    /// The sweep's cases (every level × trial), as a case file's text.
    pub fn cases_text(&self, scene: &EyeInHandScene) -> Result<String, EyeInHandSweepError> {
        let header = Header {
            format: CASES_FORMAT.to_owned(),
            version: 1,
            scene: SceneRecord {
                points: scene.points.iter().map(|p| p.coords.into()).collect(),
                reference_point: scene.reference_point,
                intrinsics: IntrinsicsRecord::of(scene.mounted.intrinsics()),
                effector_from_camera: PoseRecord::of(scene.effector_from_camera()),
                image_size: scene.image_size,
            },
        };
        let mut text = serde_json::to_string(&header).expect("a header serialises");
        text.push('\n');
        let mut case = 0;
        for &level in &self.levels {
            for trial in 0..self.trials {
                let (pose, draw) = self.trial(scene, trial)?;
                let calibration = draw.at_level(scene, level, self.magnitude)?;
                let record = CaseRecord {
                    case,
                    trial,
                    level,
                    magnitude: self.magnitude,
                    initial_world_from_camera: PoseRecord::of(&pose),
                    believed_intrinsics: IntrinsicsRecord::of(calibration.believed.intrinsics()),
                    believed_effector_from_camera: PoseRecord::of(
                        calibration.believed.world_from_camera(),
                    ),
                    depth_scale: calibration.depth_scale,
                };
                text.push_str(&serde_json::to_string(&record).expect("a case serialises"));
                text.push('\n');
                case += 1;
            }
        }
        Ok(text)
    }
}

/// Reads a case file; the error names the file, the line and the field.
pub(crate) fn read_cases(path: &Path) -> Result<CaseFile, CaseFileError> {
    let text = crate::input::read_text_at_most(path, crate::input::MAX_CASE_FILE_BYTES).map_err(
        |source| CaseFileError::Read {
            path: path.to_path_buf(),
            source,
        },
    )?;
    parse_cases(&text).map_err(|source| CaseFileError::Invalid {
        path: path.to_path_buf(),
        source: Box::new(source),
    })
}

/// Why a case file could not be read: the file, and what is wrong with it.
#[derive(Debug, thiserror::Error)]
pub enum CaseFileError {
    /// The file could not be read.
    #[error("{}: cannot read: {source}", .path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// The file is not a case file.
    #[error("{}: {source}", .path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the line.
        source: Box<CaseTextError>,
    },
}

/// What is wrong with a case file's text: the line (1-based, counting
/// blank lines) and the field.
#[derive(Debug, thiserror::Error)]
pub enum CaseTextError {
    /// No line at all.
    #[error("empty: no header line")]
    Empty,
    /// The first line is not a header.
    #[error("line 1 (the header): {0}")]
    Header(#[source] serde_json::Error),
    /// A header of another format or version.
    #[error("line 1: format {format:?} version {version} is not {CASES_FORMAT:?} version 1")]
    Format {
        /// The header's format.
        format: String,
        /// Its version.
        version: u32,
    },
    /// Too few or too many points, or a reference point that is not one of
    /// them.
    #[error(
        "line 1: scene.reference_point {reference_point} must index one of 8 to {MAX_OBJECT_MARKERS} points ({points} given)"
    )]
    ReferencePoint {
        /// The reference point.
        reference_point: usize,
        /// The points given.
        points: usize,
    },
    /// The scene's image size is out of every camera's bounds.
    #[error("line 1: scene.image_size: {0}")]
    ImageSize(#[source] CameraOutOfBounds),
    /// A line that is not a case.
    #[error("line {line}: {source}")]
    Case {
        /// The line.
        line: usize,
        /// What the JSON parser said.
        source: serde_json::Error,
    },
    /// A depth scale that is not positive.
    #[error("line {line}: depth_scale: must be positive")]
    DepthScale {
        /// The line.
        line: usize,
    },
    /// Intrinsics that are not a camera's.
    #[error("line {line}: {field}: {source}")]
    Intrinsics {
        /// The line.
        line: usize,
        /// The field (`believed_intrinsics`).
        field: &'static str,
        /// Why.
        source: CameraError,
    },
    /// Intrinsics out of every camera's bounds.
    #[error("line {line}: {field}.{}: {source}", .source.field)]
    IntrinsicsOutOfBounds {
        /// The line.
        line: usize,
        /// The field (`believed_intrinsics`).
        field: &'static str,
        /// The parameter out of bounds and its bound.
        source: CameraOutOfBounds,
    },
    /// A pose that is not finite or whose quaternion is not of unit norm.
    #[error(
        "line {line}: {field}: the translation must be finite and the quaternion of unit norm (|q| = {norm})"
    )]
    Pose {
        /// The line.
        line: usize,
        /// The field (`initial_world_from_camera`).
        field: &'static str,
        /// The quaternion's norm.
        norm: f64,
    },
}

/// Parses a case file's text (see the module docs).
pub fn parse_cases(text: &str) -> Result<CaseFile, CaseTextError> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, first) = lines.next().ok_or(CaseTextError::Empty)?;
    let header: Header = serde_json::from_str(first).map_err(CaseTextError::Header)?;
    if header.format != CASES_FORMAT || header.version != 1 {
        return Err(CaseTextError::Format {
            format: header.format,
            version: header.version,
        });
    }
    let s = &header.scene;
    // As many points as a scenario's object may have (the cost of a case
    // grows with them).
    if s.reference_point >= s.points.len()
        || !(MIN_OBJECT_MARKERS..=MAX_OBJECT_MARKERS).contains(&s.points.len())
    {
        return Err(CaseTextError::ReferencePoint {
            reference_point: s.reference_point,
            points: s.points.len(),
        });
    }
    check_image_size(s.image_size.0, s.image_size.1).map_err(CaseTextError::ImageSize)?;
    let scene = EyeInHandScene {
        points: s.points.iter().map(|p| Point3::from(*p)).collect(),
        reference_point: s.reference_point,
        mounted: PinholeCamera::new(
            s.intrinsics
                .intrinsics(1, "scene.intrinsics", s.image_size)?,
            s.effector_from_camera
                .pose(1, "scene.effector_from_camera")?,
        ),
        image_size: s.image_size,
    };
    let mut cases = Vec::new();
    for (index, line) in lines {
        let at = index + 1;
        let record: CaseRecord = serde_json::from_str(line)
            .map_err(|source| CaseTextError::Case { line: at, source })?;
        if !(record.depth_scale.is_finite() && record.depth_scale > 0.0) {
            return Err(CaseTextError::DepthScale { line: at });
        }
        let believed = PinholeCamera::new(
            record
                .believed_intrinsics
                .intrinsics(at, "believed_intrinsics", scene.image_size)?,
            record
                .believed_effector_from_camera
                .pose(at, "believed_effector_from_camera")?,
        );
        cases.push(Case {
            initial_world_from_camera: record
                .initial_world_from_camera
                .pose(at, "initial_world_from_camera")?,
            calibration: BelievedCalibration {
                believed: Believed::given(believed),
                depth_scale: record.depth_scale,
            },
            record,
        });
    }
    Ok(CaseFile { scene, cases })
}

/// One law's run of one case.
#[derive(Clone, Debug)]
pub struct CaseFileResult {
    /// The case's index in the file.
    pub case: usize,
    /// Its level.
    pub level: f64,
    /// The law.
    pub law: EyeInHandLaw,
    /// How it ended, and its final errors.
    pub run: RunResult,
}

/// The laws of `sweep` (its settings, plant and early exit) on every case
/// of `file`, in parallel; results in case × law order.
pub fn evaluate(
    sweep: &EyeInHandSweep,
    file: &CaseFile,
    on_run_done: &(dyn Fn() + Sync),
    cancel: &CancelFlag,
) -> Completed<CaseFileResult> {
    let per_case: Vec<Option<Vec<CaseFileResult>>> = file
        .cases
        .par_iter()
        .map(|case| {
            if cancel.is_cancelled() {
                return None;
            }
            Some(
                sweep
                    .laws
                    .iter()
                    .map(|&law| {
                        let run = simulate(
                            &file.scene,
                            &case.calibration,
                            law,
                            &sweep.settings,
                            &sweep.plant,
                            &case.initial_world_from_camera,
                            sweep.early_exit,
                            false,
                        );
                        on_run_done();
                        CaseFileResult {
                            case: case.record.case,
                            level: case.record.level,
                            law,
                            run,
                        }
                    })
                    .collect(),
            )
        })
        .collect();
    let skipped = per_case.iter().filter(|case| case.is_none()).count() * sweep.laws.len();
    Completed {
        rows: per_case.into_iter().flatten().flatten().collect(),
        skipped,
    }
}

/// The columns of `case_results.csv`.
const CASE_HEADER: &[&str] = &[
    "case",
    "level",
    "law",
    "success",
    "outcome",
    "final_translation_m",
    "final_rotation_deg",
    "always_in_image",
];

#[derive(Serialize)]
struct CaseCsvRow {
    case: usize,
    #[serde(serialize_with = "display")]
    level: f64,
    #[serde(serialize_with = "display")]
    law: EyeInHandLaw,
    success: bool,
    outcome: &'static str,
    #[serde(serialize_with = "display")]
    final_translation_m: f64,
    #[serde(serialize_with = "display")]
    final_rotation_deg: f64,
    always_in_image: bool,
}

/// Writes `case_results.csv`: one row per case and law.
pub(crate) fn write_case_results(
    dir: &Path,
    results: &[CaseFileResult],
) -> Result<(), OutputError> {
    write_csv(
        &dir.join("case_results.csv"),
        CASE_HEADER,
        results.iter().map(|r| CaseCsvRow {
            case: r.case,
            level: r.level,
            law: r.law,
            success: r.run.outcome.success(),
            outcome: r.run.outcome.kind(),
            final_translation_m: r.run.final_translation_m,
            final_rotation_deg: r.run.final_rotation_rad.to_degrees(),
            always_in_image: r.run.always_in_image,
        }),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A case file's cameras are held to the bounds of every camera
    /// (issue #25: `fx = 1e-300` was accepted); the error names the line
    /// and the field.
    #[test]
    fn a_case_file_camera_out_of_bounds_names_the_line_and_the_field() {
        let scene = EyeInHandScene::section4().unwrap();
        let text = EyeInHandSweep::new(2, vec![0.5], 3)
            .cases_text(&scene)
            .unwrap();
        parse_cases(&text).unwrap();
        let edit = |line: usize, pointer: &str, value: serde_json::Value| {
            let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
            let mut json: serde_json::Value = serde_json::from_str(&lines[line]).unwrap();
            *json.pointer_mut(pointer).unwrap() = value;
            lines[line] = json.to_string();
            parse_cases(&lines.join("\n")).unwrap_err().to_string()
        };
        let error = edit(1, "/believed_intrinsics/fx", serde_json::json!(1e-300));
        assert!(
            error.starts_with(
                "line 2: believed_intrinsics.fx: fx = 1e-300: must be between 1 and 100000 px"
            ),
            "{error}"
        );
        let error = edit(0, "/scene/intrinsics/cx", serde_json::json!(1e12));
        assert!(
            error.starts_with("line 1: scene.intrinsics.cx: cx = "),
            "{error}"
        );
        let error = edit(0, "/scene/image_size", serde_json::json!([4, 480]));
        assert!(
            error.starts_with("line 1: scene.image_size: width = 4: must be between 8 and 8192"),
            "{error}"
        );
    }
}
