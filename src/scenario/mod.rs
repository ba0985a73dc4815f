//! The scenario file: what the workcell holds and where (the arm, any
//! number of cameras fixed in the world or on links, the markers, the
//! target object, the table), which of them the task uses, in TOML,
//! validated with errors that name the key and the value.
//!
//! Every key has a default: the built-in default scenario is
//! `Scenario::default()` (what `assets/default.toml` spells out). Units are
//! SI (metres, radians; `_deg` keys are degrees and say so).
//!
//! The default's stereo pair is Kim's Section V geometry scaled by 0.4
//! ([`presets::kim_pair`]) so that the shipped arm can reach the
//! workspace: baseline 1 m × 0.4, target 2.5 m × 0.4 in front of the
//! baseline, starts within 1 m × 0.4 of the target. The kinematic results
//! are scale-free; the tolerance scales with the geometry.

mod cell;
mod config;
pub mod presets;
pub mod scene;
mod spelling;
mod validate;

pub use cell::Cell;
pub use cell::{
    CameraMount, CameraSetup, CellCamera, CellMarker, CellPlane, EyeInHandCell, MarkerTag,
    NotStereoTask, ObjectTag, StereoCell,
};
pub use config::{
    ArmConfig, BelievedConfig, CameraConfig, EyeInHandConfig, FaultConfig, IntrinsicsConfig,
    LightsConfig, MarkerConfig, MarkerTagConfig, MountConfig, ObjectConfig, PhysicsConfig,
    PlaneConfig, RuntimeConfig, StereoConfig, StereoTarget, TableConfig, TagsConfig, TaskConfig,
    TaskKind, WORLD,
};

pub use spelling::Deprecation;
pub(crate) use spelling::renamed_law;
pub(crate) use validate::WITHOUT_RERUN;
pub use validate::{
    MAX_DELAY_FRAMES, MAX_DISTANCE_M, MAX_DURATION_S, MAX_FOCAL_PX, MAX_OBJECT_MARKERS,
    MAX_PHYSICS_HZ, MAX_PHYSICS_STEPS, MIN_CAMERA_HZ, MIN_OBJECT_MARKERS, MIN_PHYSICS_HZ,
};

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::geometry::Pose;
use crate::robot::RobotError;

/// The default scenario's left camera of the stereo pair (Kim's camera
/// 1), as frame folders and PNG files name it.
pub const STEREO_LEFT: &str = "stereo_left";
/// The default scenario's right camera (Kim's camera 2).
pub const STEREO_RIGHT: &str = "stereo_right";
/// The default scenario's wrist camera.
pub const WRIST: &str = "wrist";

/// How the loop is run (`runtime.mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Simulated time, as fast as the machine allows, deterministic.
    Lockstep,
    /// Paced to the wall clock, stages on their own threads.
    Realtime,
}

serde_names!(Mode);
serde_names!(TaskKind);

/// What the lockstep loop renders and reads back every camera cycle
/// (`runtime.readout`). Frame sets that are saved or animated are always
/// rendered whole, from every camera; realtime runs render every camera
/// whole every cycle.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReadoutMode {
    /// The task's cameras, each only in the window its perception will
    /// look at (the whole image until it tracks its features, and again
    /// whenever a feature is cut by its window); the other cameras not at
    /// all. Lockstep output is bit-identical to `full`.
    #[default]
    Windows,
    /// The task's cameras whole; the others not at all.
    TaskCameras,
    /// Every camera whole.
    Full,
}

serde_names!(ReadoutMode);

/// Where the task's features come from (`runtime.features`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FeatureSource {
    /// Detected in the rendered images: the full loop.
    #[default]
    Detected,
    /// Projected from the TRUE geometry, with no image rendered for
    /// perception: each marker's centre (or tag corner) through its TRUE
    /// camera and lens, with the arm as it was at the capture; a point
    /// behind the camera or outside its image is not seen, and nothing
    /// hides another. Faster, and not the same experiment: the run's
    /// summary says which it used, and the faults that act on pixels
    /// (`faults.pixel_noise_std`, the occluding card) are refused. Frame
    /// sets that are saved or animated are still rendered.
    Projected,
}

serde_names!(FeatureSource);

/// How the built-in scenario is named in messages.
pub(crate) const BUILT_IN: &str = "<built-in scenario>";

/// The scenario files the binary carries (`assets/*.toml`), by name: a
/// scenario argument that names no file but one of these (`servocell run
/// stereo`) loads the shipped file, so an installed binary runs every
/// shipped scenario from any folder. A file of that name in the current
/// folder wins. None of them has a relative path in it.
pub const SHIPPED_SCENARIOS: [(&str, &str); 6] = [
    ("default", include_str!("../../assets/default.toml")),
    ("stereo", include_str!("../../assets/stereo.toml")),
    ("wrist", include_str!("../../assets/wrist.toml")),
    ("two-pairs", include_str!("../../assets/two-pairs.toml")),
    ("iiwa-stereo", include_str!("../../assets/iiwa-stereo.toml")),
    ("panda-wrist", include_str!("../../assets/panda-wrist.toml")),
];

/// The benchmark's task files the binary carries
/// (`assets/benchmark/*.toml`), named `benchmark/NAME` as scenarios
/// (`servocell run benchmark/optical-axis-rotation`).
pub const SHIPPED_BENCHMARK_TASKS: [(&str, &str); 6] = [
    (
        "optical-axis-rotation",
        include_str!("../../assets/benchmark/optical-axis-rotation.toml"),
    ),
    (
        "optical-axis-translation",
        include_str!("../../assets/benchmark/optical-axis-translation.toml"),
    ),
    (
        "parallel-axis-rotation",
        include_str!("../../assets/benchmark/parallel-axis-rotation.toml"),
    ),
    (
        "general-motion",
        include_str!("../../assets/benchmark/general-motion.toml"),
    ),
    (
        "malis-section-4",
        include_str!("../../assets/benchmark/malis-section-4.toml"),
    ),
    (
        "kim-stereo",
        include_str!("../../assets/benchmark/kim-stereo.toml"),
    ),
];

/// The text of the shipped scenario `path` names, when it names no file and
/// is one of [`SHIPPED_SCENARIOS`]' names (`stereo`, or `stereo.toml`), or
/// `benchmark/` and one of [`SHIPPED_BENCHMARK_TASKS`]' names.
fn shipped_scenario(path: &Path) -> Option<&'static str> {
    if path.exists() {
        return None;
    }
    let name = path.to_str()?;
    let name = name.strip_suffix(".toml").unwrap_or(name);
    let (list, name): (&[(&str, &str)], &str) = match name.split_once('/') {
        None => (&SHIPPED_SCENARIOS, name),
        Some(("benchmark", task)) => (&SHIPPED_BENCHMARK_TASKS, task),
        Some(_) => return None,
    };
    list.iter()
        .find(|(shipped, _)| *shipped == name)
        .map(|(_, text)| *text)
}

/// The most dotted parts a `--set` key may have (the schema is two deep;
/// a bound keeps a pathological key from nesting tables without end).
const MAX_KEY_PARTS: usize = 8;

/// Sets `key=value` in a TOML table; the key is dotted, tables are created
/// as needed, the value is TOML or else a bare string.
fn set_dotted(table: &mut toml::Table, assignment: &str) -> Result<(), OverrideError> {
    let (key, text) = assignment
        .split_once('=')
        .ok_or_else(|| OverrideError::NotAnAssignment {
            assignment: assignment.to_owned(),
        })?;
    let key = key.trim();
    let parts: Vec<&str> = key.split('.').collect();
    if parts.len() > MAX_KEY_PARTS {
        return Err(OverrideError::TooDeep { parts: parts.len() });
    }
    if parts.iter().any(|part| part.is_empty()) {
        return Err(OverrideError::NotADottedKey {
            assignment: assignment.to_owned(),
            key: key.to_owned(),
        });
    }
    let value = toml::from_str::<toml::Table>(&format!("value = {}", text.trim()))
        .ok()
        .and_then(|mut parsed| parsed.remove("value"))
        .unwrap_or_else(|| toml::Value::String(text.trim().to_owned()));
    let (last, path) = parts.split_last().expect("split gives one part at least");
    let mut current = table;
    let mut path = path.iter().peekable();
    while let Some(part) = path.next() {
        // What is missing is made: a list when the next part is an index
        // (`planes.0={ ... }` on a scenario without planes), else a table.
        let next = path.peek().map_or(*last, |next| **next);
        let mut entry = current.entry(part.to_string()).or_insert_with(|| {
            if next.parse::<usize>().is_ok() {
                toml::Value::Array(Vec::new())
            } else {
                toml::Value::Table(toml::Table::new())
            }
        });
        // An array of tables is indexed by the next part: `cameras.0.name`.
        if let toml::Value::Array(items) = entry {
            let Some(index) = path.next() else {
                // `markers.1={ ... }`: a whole item, or one more.
                return set_item(items, last, value, assignment, part);
            };
            let count = items.len();
            entry = index
                .parse::<usize>()
                .ok()
                .and_then(|i| items.get_mut(i))
                .ok_or_else(|| OverrideError::NotAnIndex {
                    assignment: assignment.to_owned(),
                    part: part.to_string(),
                    count,
                    index: index.to_string(),
                })?;
        }
        current = entry
            .as_table_mut()
            .ok_or_else(|| OverrideError::NotATable {
                assignment: assignment.to_owned(),
                part: part.to_string(),
            })?;
    }
    current.insert(last.to_string(), value);
    Ok(())
}

/// Sets the item `index` of the list `part` to `value`, or appends it when
/// `index` is the list's length: a table in a list of tables (or an empty
/// one), a value in a list of values.
fn set_item(
    items: &mut Vec<toml::Value>,
    index: &str,
    value: toml::Value,
    assignment: &str,
    part: &str,
) -> Result<(), OverrideError> {
    let count = items.len();
    let not_an_index = || OverrideError::NotAnIndex {
        assignment: assignment.to_owned(),
        part: part.to_owned(),
        count,
        index: index.to_owned(),
    };
    let index = index
        .parse::<usize>()
        .ok()
        .filter(|i| *i <= count)
        .ok_or_else(not_an_index)?;
    let of_tables = items.first().is_none_or(toml::Value::is_table);
    if value.is_table() != of_tables {
        return Err(OverrideError::NotAnItem {
            assignment: assignment.to_owned(),
            part: part.to_owned(),
            hint: if of_tables {
                format!(
                    "tables: set an item (or one more) to a table, `{part}.0={{ ... }}`, or a key of one item, `{part}.0.KEY`"
                )
            } else {
                format!("values: set an item (or one more) to a value, `{part}.0=VALUE`")
            },
        });
    }
    if index == count {
        items.push(value);
    } else {
        items[index] = value;
    }
    Ok(())
}

/// A `--set KEY=VALUE` override that cannot be applied.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
pub enum OverrideError {
    /// No `=`.
    #[error("--set {assignment}: expected KEY=VALUE")]
    NotAnAssignment {
        /// The override as given.
        assignment: String,
    },
    /// More dotted parts than a scenario key has.
    #[error("--set: the key has {parts} dotted parts; a scenario key has at most {MAX_KEY_PARTS}")]
    TooDeep {
        /// How many the key has.
        parts: usize,
    },
    /// An empty part (`a..b`, `.a`).
    #[error("--set {assignment}: '{key}' is not a dotted key")]
    NotADottedKey {
        /// The override as given.
        assignment: String,
        /// Its key.
        key: String,
    },
    /// An item of a list set to what its items are not.
    #[error("--set {assignment}: '{part}' is a list of {hint}")]
    NotAnItem {
        /// The override as given.
        assignment: String,
        /// The list's key.
        part: String,
        /// What its items are, and how to set one.
        hint: String,
    },
    /// A list indexed by what is not the index of one of its items.
    #[error("--set {assignment}: '{part}' is a list of {count}; '{index}' is not an index in it")]
    NotAnIndex {
        /// The override as given.
        assignment: String,
        /// The list's key.
        part: String,
        /// Its length.
        count: usize,
        /// The index as given.
        index: String,
    },
    /// A key under a value that is not a table.
    #[error("--set {assignment}: '{part}' is not a table")]
    NotATable {
        /// The override as given.
        assignment: String,
        /// The value's key.
        part: String,
    },
}

/// Why a scenario could not be read or used.
#[derive(Debug, Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{file}: cannot read: {message}")]
    Read {
        /// The scenario file.
        file: PathBuf,
        /// What the system said.
        message: String,
    },
    /// The TOML is malformed or has an unknown key or a wrong type.
    #[error("{file}: {message}")]
    Parse {
        /// The scenario file.
        file: PathBuf,
        /// What the parser said (it names the key and the line).
        message: String,
    },
    /// A value is out of range.
    #[error("{file}: {key} = {value}: {problem}")]
    Invalid {
        /// The scenario file (or `<built-in>`).
        file: PathBuf,
        /// The key, dotted (`stereo.focal_px`).
        key: String,
        /// The value as written.
        value: String,
        /// What is wrong with it.
        problem: String,
    },
    /// The arm's URDF failed to load.
    #[error(transparent)]
    Robot(#[from] RobotError),
    /// A `--set` override cannot be applied (the message on one line).
    #[error("{file}: {}", .source.to_string().replace('\n', " "))]
    Override {
        /// The scenario file (or `<built-in>`).
        file: PathBuf,
        /// Why.
        source: Box<OverrideError>,
    },
}

/// A whole scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// A name for reports.
    pub name: String,
    /// Seed of everything random in the scenario (the object's markers).
    pub seed: u64,
    /// The arm.
    pub arm: ArmConfig,
    /// The cameras (`[[cameras]]`): by default Kim's stereo pair
    /// (Section V scaled by 0.4) and the wrist camera on `camera_mount`.
    pub cameras: Vec<CameraConfig>,
    /// The markers (`[[markers]]`): by default the gripper marker on the
    /// shipped arm's `gripper_marker` link and Kim's target.
    pub markers: Vec<MarkerConfig>,
    /// The target object of the eye-in-hand task.
    pub object: ObjectConfig,
    /// The table under the object.
    pub table: TableConfig,
    /// Flat images in the cell (`[[planes]]`; none by default).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub planes: Vec<PlaneConfig>,
    /// The light (`[lights]`; left out when it is the default).
    #[serde(default, skip_serializing_if = "LightsConfig::is_default")]
    pub lights: LightsConfig,
    /// What the closed loop servos and when it counts as converged.
    pub task: TaskConfig,
    /// The stereo (eye-to-hand) task, with Kim's laws (used when
    /// `task.kind = "stereo"`; `[stereo]`, the deprecated `[kim]` is read
    /// too).
    #[serde(alias = "kim")]
    pub stereo: StereoConfig,
    /// The eye-in-hand task (used when `task.kind = "eye-in-hand"`), with
    /// Malis's laws among others (`[eye_in_hand]`; the deprecated
    /// `[malis]` is read too).
    #[serde(alias = "malis")]
    pub eye_in_hand: EyeInHandConfig,
    /// Rates, timeouts and the loop's mode.
    pub runtime: RuntimeConfig,
    /// Faults injected into the loop.
    pub faults: FaultConfig,
    /// How the arm is simulated.
    pub physics: PhysicsConfig,
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            name: "default".to_owned(),
            seed: 1,
            arm: ArmConfig::default(),
            cameras: presets::default_cameras(),
            markers: presets::default_markers(),
            object: ObjectConfig::default(),
            table: TableConfig::default(),
            planes: Vec::new(),
            lights: LightsConfig::default(),
            task: TaskConfig::default(),
            stereo: StereoConfig::default(),
            eye_in_hand: EyeInHandConfig::default(),
            runtime: RuntimeConfig::default(),
            faults: FaultConfig::default(),
            physics: PhysicsConfig::default(),
        }
    }
}

/// The linear RGB of a named marker colour: saturated, so that the
/// detector's named classes ([`crate::vision::ColorClass::named`]) find them
/// under shading.
pub fn marker_rgb(name: &str) -> Option<[f64; 3]> {
    Some(match name {
        "red" => [0.9, 0.05, 0.05],
        "orange" => [0.95, 0.45, 0.02],
        "yellow" => [0.9, 0.85, 0.05],
        "green" => [0.05, 0.8, 0.1],
        "cyan" => [0.05, 0.8, 0.85],
        "blue" => [0.05, 0.2, 0.95],
        "purple" => [0.5, 0.1, 0.9],
        "magenta" => [0.9, 0.05, 0.8],
        _ => return None,
    })
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        Self::load_with_overrides(Some(path), &[])
    }

    /// Reads a scenario file (the built-in default when `path` is `None`),
    /// applies `key=value` overrides (dotted keys, TOML values; a value that
    /// is not TOML is taken as a string: `stereo.law=global-newton`; an old
    /// spelling, such as `stereo.law`, is read and noted), and
    /// validates the result.
    pub fn load_with_overrides(
        path: Option<&Path>,
        overrides: &[String],
    ) -> Result<Self, ScenarioError> {
        let file = path.map_or_else(|| PathBuf::from(BUILT_IN), Path::to_path_buf);
        let parse_error = |message: String| ScenarioError::Parse {
            file: file.clone(),
            message: message.trim().replace('\n', " "),
        };
        let text = match path {
            Some(path) => match shipped_scenario(path) {
                Some(text) => text.to_owned(),
                None => crate::input::read_text_at_most(path, crate::input::MAX_SCENARIO_BYTES)
                    .map_err(|e| {
                        let mut message = e.to_string();
                        if e.kind() == std::io::ErrorKind::NotFound {
                            let names: Vec<&str> =
                                SHIPPED_SCENARIOS.iter().map(|(n, _)| *n).collect();
                            message.push_str(&format!(
                                " (nor is it a shipped scenario: {})",
                                names.join(", ")
                            ));
                        }
                        ScenarioError::Read {
                            file: path.to_path_buf(),
                            message,
                        }
                    })?,
            },
            None => String::new(),
        };
        let written =
            toml::from_str::<toml::Table>(&text).map_err(|e| parse_error(e.to_string()))?;
        let mut deprecations = spelling::deprecations_in(&written);
        let overrides: Vec<String> = overrides
            .iter()
            .map(|assignment| {
                let (modern, found) = spelling::modernise_override(assignment);
                deprecations.extend(found);
                modern
            })
            .collect();
        spelling::note(&file, &deprecations);
        // Read from the file's table, as `--set` reads: unlike the TOML
        // document's reader, which fills a fixed-length key (`xyz`,
        // `size_m`, ...) from the first values and drops the rest without
        // a word, it refuses an array longer than its key.
        let parsed: Scenario = toml::Value::Table(written)
            .try_into()
            .map_err(|e: toml::de::Error| parse_error(unreadable(&text, &e)))?;
        if overrides.is_empty() {
            parsed.validate(&file)?;
            return Ok(parsed);
        }
        // The overrides apply to the whole scenario, defaults included, so
        // that `--set cameras.0.intrinsics.fx=450` reaches a default camera.
        let mut table = toml::Table::try_from(&parsed).map_err(|e| parse_error(e.to_string()))?;
        for assignment in &overrides {
            set_dotted(&mut table, assignment).map_err(|source| ScenarioError::Override {
                file: file.clone(),
                source: Box::new(source),
            })?;
        }
        let scenario: Scenario =
            toml::Value::Table(table)
                .try_into()
                .map_err(|e: toml::de::Error| {
                    parse_error(format!(
                        "{} (with --set {})",
                        e.message(),
                        overrides.join(" --set ")
                    ))
                })?;
        scenario.validate(&file)?;
        Ok(scenario)
    }
}

/// Why the table of a file's `text` does not read as a scenario
/// (`table_error`): the TOML document reader's error, which names the line,
/// where the text does not read either; else the array that reader cut to
/// its key's length, named by [`longer_array`] (or in the table reader's
/// words, for a key the scenario leaves out). Only on the way to an error:
/// it reads the text again.
fn unreadable(text: &str, table_error: &toml::de::Error) -> String {
    let parsed: Scenario = match toml::from_str(text) {
        Ok(parsed) => parsed,
        Err(e) => return e.to_string(),
    };
    let in_table_words = || table_error.message().to_owned();
    let Ok(written) = toml::from_str::<toml::Table>(text) else {
        return in_table_words();
    };
    let Ok(mut read) = toml::Table::try_from(&parsed) else {
        return in_table_words();
    };
    // The default light is left out of a written scenario: put in, so
    // that a file's `[lights]` is compared with what was read of it.
    if !read.contains_key("lights")
        && let Ok(lights) = toml::Value::try_from(&parsed.lights)
    {
        read.insert("lights".to_owned(), lights);
    }
    longer_array(&written, &read, "").unwrap_or_else(in_table_words)
}

/// An array of the file that holds more values than the scenario read
/// from it, as a message naming its key (the first in the keys' order).
/// `written` is the file's table, `read` the scenario written back to
/// one; an old table name (`[kim]`) is compared with the new one.
fn longer_array(written: &toml::Table, read: &toml::Table, key: &str) -> Option<String> {
    written.iter().find_map(|(name, value)| {
        let (key, read_as) = if key.is_empty() {
            (name.clone(), spelling::modern_table(name))
        } else {
            (format!("{key}.{name}"), name.as_str())
        };
        longer_value(value, read.get(read_as)?, &key)
    })
}

fn longer_value(written: &toml::Value, read: &toml::Value, key: &str) -> Option<String> {
    match (written, read) {
        (toml::Value::Table(written), toml::Value::Table(read)) => longer_array(written, read, key),
        (toml::Value::Array(written), toml::Value::Array(read)) if written.len() > read.len() => {
            Some(format!(
                "{key}: {} values, where it takes {}",
                written.len(),
                read.len()
            ))
        }
        (toml::Value::Array(written), toml::Value::Array(read)) => written
            .iter()
            .zip(read)
            .enumerate()
            .find_map(|(index, (written, read))| {
                longer_value(written, read, &format!("{key}[{index}]"))
            }),
        _ => None,
    }
}

/// `world_from_camera` of a camera (x right, y down, z forward) at `from`
/// looking at `to`, image-down as close to world −z as the view allows (or
/// to world +y when looking more than 45° down), then rolled by `roll_deg`
/// about its optical axis. `None` when `from` and `to` coincide or the view
/// is straight along the hint.
pub fn camera_pose_looking_at(from: [f64; 3], to: [f64; 3], roll_deg: f64) -> Option<Pose> {
    use nalgebra::{Rotation3, Vector3};
    let forward = Vector3::from(to) - Vector3::from(from);
    // Looking mostly down (more than 45° below the horizon), image-down is
    // towards world +y; otherwise towards world −z.
    let down = if forward.z < -std::f64::consts::FRAC_1_SQRT_2 * forward.norm() {
        Vector3::y()
    } else {
        -Vector3::z()
    };
    let looking = crate::geometry::rotation_looking_along(&forward, &down)?;
    let rolled = looking * Rotation3::from_axis_angle(&Vector3::z_axis(), roll_deg.to_radians());
    Some(crate::geometry::pose_from_parts(
        rolled,
        nalgebra::Point3::from(from),
    ))
}
