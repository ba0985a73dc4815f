//! From a URDF file to a validated [`RobotModel`]: urdf-rs parses, this
//! module checks the tree, reads limits by joint type, resolves materials
//! and mesh paths.
//!
//! **Mesh paths.** `package://NAME/REST` is looked up, in order, in each
//! directory D of the [`MeshSearchPath`] (the `SERVOCELL_PACKAGE_PATH`
//! and `ROS_PACKAGE_PATH` variables, colon-separated, then the URDF's own
//! folder and its ancestors): D/NAME/REST, and D/REST when D itself is named
//! NAME or when NAME is a folder of the URDF's own directory tree (the
//! layout PyBullet's data uses). `file://PATH` and plain paths are taken
//! relative to the URDF's folder. The first file that exists wins; none is
//! an error naming the link and the file.
//!
//! **Size.** Before the XML reaches urdf-rs (whose parsers recurse once per
//! nesting level and overflow the stack at a few ten thousand levels), a
//! linear pre-scan bounds the nesting depth, the element count and the link
//! count by [`LIMITS`]; beyond them loading fails with
//! [`RobotError::TooLarge`]. Building the tree is linear in the number of
//! links and joints.
//!
//! **Plausibility.** Non-finite numbers, joint and geometry origins farther
//! than [`MAX_ORIGIN_M`] from their frames, limits out of order and negative
//! velocity or effort limits are errors. Implausible mass properties
//! (negative mass, an inertia that is not positive definite or violates the
//! triangle inequality, a far centre of mass) only matter to dynamics: they
//! load with a [`RobotWarning`] (see [`RobotModel::warnings`], also logged),
//! and the physics refuses or repairs them.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};

use super::{
    Inertial, Joint, JointId, JointKind, JointLimits, Link, LinkGeometry, LinkId, MAX_ORIGIN_M,
    Mimic, RobotError, RobotModel, RobotWarning, Shape, origin_distance_m,
};
use crate::geometry::Pose;
use crate::input::readable;

/// Where `package://` mesh paths are looked up (module docs).
#[derive(Clone, Debug, Default)]
pub struct MeshSearchPath {
    /// Directories searched before the URDF's own folder and its ancestors.
    pub directories: Vec<PathBuf>,
}

impl MeshSearchPath {
    /// The file `package://package/relative`: in each of the directories D,
    /// then `near` and its ancestors, D/package/relative, or D/relative
    /// when D itself is named `package`; the first that exists.
    pub fn find_package_file(&self, package: &str, relative: &str, near: &Path) -> Option<PathBuf> {
        // The ancestors of the absolute folder: from inside the package
        // (`cd my_pkg && servocell inspect urdf/arm.urdf`) a relative
        // `urdf` has no ancestor named `my_pkg`.
        let near = std::path::absolute(near).unwrap_or_else(|_| near.to_path_buf());
        let ancestors = near.ancestors().map(Path::to_path_buf);
        let candidates = self.directories.iter().cloned().chain(ancestors);
        for dir in candidates {
            let inside = dir.join(package).join(relative);
            if inside.is_file() {
                return Some(inside);
            }
            let named = dir.file_name().is_some_and(|name| name == package);
            let beside = dir.join(relative);
            if named && beside.is_file() {
                return Some(beside);
            }
        }
        None
    }

    /// The directories of `SERVOCELL_PACKAGE_PATH` and `ROS_PACKAGE_PATH`.
    pub fn from_env() -> Self {
        let directories = ["SERVOCELL_PACKAGE_PATH", "ROS_PACKAGE_PATH"]
            .iter()
            .filter_map(std::env::var_os)
            .flat_map(|value| std::env::split_paths(&value).collect::<Vec<_>>())
            .filter(|dir| !dir.as_os_str().is_empty())
            .collect();
        Self { directories }
    }
}

/// Bounds on the size of a URDF the loader accepts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LoadLimits {
    /// The deepest nesting of XML elements (a URDF needs 5 or 6:
    /// robot, link, visual, geometry, mesh).
    pub max_depth: usize,
    /// The most XML elements in the file.
    pub max_elements: usize,
    /// The most links of the robot.
    pub max_links: usize,
}

/// Which bound of [`LoadLimits`] a URDF exceeds ([`RobotError::TooLarge`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SizeLimit {
    /// Its elements nest deeper than this.
    #[error("XML elements nested more than {0} deep")]
    Depth(usize),
    /// It has more elements than this.
    #[error("more than {0} XML elements")]
    Elements(usize),
    /// Its robot has more links than this.
    #[error("more than {0} links")]
    Links(usize),
}

/// The bounds [`parse_urdf`] applies: 100 levels of nesting, 200,000
/// elements, 10,000 links. The largest real robot descriptions have a few
/// hundred links; urdf-rs parses about 200,000 elements a second (measured
/// on 2 cores, release), so a file within these bounds loads in about a
/// second at most (a 10,000-link chain, 90,000 elements: 0.5 s).
pub const LIMITS: LoadLimits = LoadLimits {
    max_depth: 100,
    max_elements: 200_000,
    max_links: 10_000,
};

/// Loads and validates the URDF at `path`, resolving meshes with the
/// environment's search path.
pub fn load_urdf(path: &Path) -> Result<RobotModel, RobotError> {
    let text =
        crate::input::read_text_at_most(path, crate::input::MAX_URDF_BYTES).map_err(|source| {
            RobotError::Read {
                file: path.to_path_buf(),
                source,
            }
        })?;
    parse_urdf(&text, path, &MeshSearchPath::from_env())
}

/// Parses and validates URDF `text` that came from `file` (used for
/// messages and to resolve relative mesh paths).
pub fn parse_urdf(
    text: &str,
    file: &Path,
    search: &MeshSearchPath,
) -> Result<RobotModel, RobotError> {
    check_size(text, &LIMITS).map_err(|problem| RobotError::TooLarge {
        file: file.to_path_buf(),
        problem,
    })?;
    let robot = urdf_rs::read_from_string(text).map_err(|e| RobotError::Parse {
        file: file.to_path_buf(),
        message: e.to_string(),
    })?;
    Builder { file, search }.build(&robot, text)
}

struct Builder<'a> {
    file: &'a Path,
    search: &'a MeshSearchPath,
}

impl Builder<'_> {
    fn invalid(&self, element: impl Into<String>, problem: impl Into<String>) -> RobotError {
        RobotError::Invalid {
            file: self.file.to_path_buf(),
            element: element.into(),
            problem: problem.into(),
        }
    }

    fn build(&self, robot: &urdf_rs::Robot, text: &str) -> Result<RobotModel, RobotError> {
        if robot.links.is_empty() {
            return Err(self.invalid(format!("robot '{}'", robot.name), "has no links"));
        }
        let mut links = Vec::with_capacity(robot.links.len());
        let mut link_ids = HashMap::with_capacity(robot.links.len());
        let mut warnings = Vec::new();
        for (index, link) in robot.links.iter().enumerate() {
            if link_ids.insert(link.name.as_str(), LinkId(index)).is_some() {
                return Err(self.invalid(format!("link '{}'", link.name), "is declared twice"));
            }
            let link = self.link(link, robot)?;
            if let Err(problem) = link.inertial.plausibility() {
                let warning = RobotWarning::ImplausibleInertia {
                    link: link.name.clone(),
                    problem,
                };
                log::warn!("{}: {warning}", self.file.display());
                warnings.push(warning);
            }
            links.push(link);
        }
        let link_id = |name: &str, joint: &str, role: &str| {
            link_ids.get(name).copied().ok_or_else(|| {
                self.invalid(
                    format!("joint '{joint}'"),
                    format!("its {role} link '{name}' does not exist"),
                )
            })
        };
        let axis_declared = joints_with_axis(text);
        let mut joints = Vec::with_capacity(robot.joints.len());
        let mut joint_names = HashSet::with_capacity(robot.joints.len());
        for joint in &robot.joints {
            if !joint_names.insert(joint.name.as_str()) {
                return Err(self.invalid(format!("joint '{}'", joint.name), "is declared twice"));
            }
            let parent = link_id(&joint.parent.link, &joint.name, "parent")?;
            let child = link_id(&joint.child.link, &joint.name, "child")?;
            joints.push(self.joint(joint, parent, child, axis_declared.contains(&joint.name))?);
        }
        for (index, joint) in joints.iter().enumerate() {
            let child = &mut links[joint.child.0];
            if let Some(other) = child.parent_joint {
                return Err(self.invalid(
                    format!("link '{}'", child.name),
                    format!(
                        "is the child of two joints, '{}' and '{}' (a URDF is a tree)",
                        robot.joints[other.0].name, joint.name
                    ),
                ));
            }
            child.parent_joint = Some(JointId(index));
            links[joint.parent.0].child_joints.push(JointId(index));
        }
        let roots: Vec<usize> = (0..links.len())
            .filter(|&i| links[i].parent_joint.is_none())
            .collect();
        let root = match roots.as_slice() {
            [root] => LinkId(*root),
            [] => {
                return Err(self.invalid(
                    format!("robot '{}'", robot.name),
                    "has no root link: the joints form a cycle",
                ));
            }
            many => {
                return Err(self.invalid(
                    format!("robot '{}'", robot.name),
                    format!(
                        "has {} root links ({}); a URDF has one, and the others are disconnected",
                        many.len(),
                        many.iter()
                            .map(|&i| links[i].name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ));
            }
        };
        // Every link must hang from the root: otherwise a cycle that the
        // single-parent check cannot see (a loop away from the root).
        let mut reached = vec![false; links.len()];
        let mut stack = vec![root];
        while let Some(link) = stack.pop() {
            if std::mem::replace(&mut reached[link.0], true) {
                continue;
            }
            stack.extend(links[link.0].child_joints.iter().map(|j| joints[j.0].child));
        }
        if let Some(unreached) = reached.iter().position(|r| !r) {
            return Err(self.invalid(
                format!("link '{}'", links[unreached].name),
                "is not connected to the root: the joints form a cycle",
            ));
        }
        let mut model = RobotModel {
            name: robot.name.clone(),
            source: self.file.to_path_buf(),
            links,
            joints,
            root,
            configuration_joints: Vec::new(),
            warnings,
        };
        self.resolve_mimics(robot, &mut model)?;
        Ok(model)
    }

    fn resolve_mimics(
        &self,
        robot: &urdf_rs::Robot,
        model: &mut RobotModel,
    ) -> Result<(), RobotError> {
        let joint_ids: HashMap<&str, usize> = robot
            .joints
            .iter()
            .enumerate()
            .map(|(index, joint)| (joint.name.as_str(), index))
            .collect();
        for (index, joint) in robot.joints.iter().enumerate() {
            let Some(mimic) = &joint.mimic else { continue };
            let leader = joint_ids
                .get(mimic.joint.as_str())
                .copied()
                .ok_or_else(|| {
                    self.invalid(
                        format!("joint '{}'", joint.name),
                        format!("mimics joint '{}', which does not exist", mimic.joint),
                    )
                })?;
            if robot.joints[leader].mimic.is_some() || !model.joints[leader].kind.is_movable() {
                return Err(self.invalid(
                    format!("joint '{}'", joint.name),
                    format!("mimics '{}', which is fixed or itself a mimic", mimic.joint),
                ));
            }
            let multiplier = mimic.multiplier.unwrap_or(1.0);
            let offset = mimic.offset.unwrap_or(0.0);
            if !(multiplier.is_finite() && offset.is_finite()) {
                return Err(self.invalid(
                    format!("joint '{}' <mimic>", joint.name),
                    format!("multiplier {multiplier} or offset {offset} is not finite"),
                ));
            }
            if model.joints[index].kind.is_movable() {
                model.joints[index].mimic = Some(Mimic {
                    leader: JointId(leader),
                    multiplier,
                    offset,
                });
            }
        }
        for index in 0..model.joints.len() {
            let joint = &mut model.joints[index];
            if joint.kind.is_movable() && joint.mimic.is_none() {
                joint.configuration_index = Some(model.configuration_joints.len());
                model.configuration_joints.push(JointId(index));
            }
        }
        Ok(())
    }

    fn joint(
        &self,
        joint: &urdf_rs::Joint,
        parent: LinkId,
        child: LinkId,
        axis_declared: bool,
    ) -> Result<Joint, RobotError> {
        let element = format!("joint '{}'", joint.name);
        let kind = match joint.joint_type {
            urdf_rs::JointType::Revolute => JointKind::Revolute,
            urdf_rs::JointType::Continuous => JointKind::Continuous,
            urdf_rs::JointType::Prismatic => JointKind::Prismatic,
            urdf_rs::JointType::Fixed => JointKind::Fixed,
            ref other => {
                return Err(self.invalid(
                    element,
                    format!("type {other:?} is not supported (revolute, continuous, prismatic and fixed are)"),
                ));
            }
        };
        if parent == child {
            return Err(self.invalid(element, "its parent and child are the same link"));
        }
        if kind.is_movable() && !axis_declared {
            return Err(self.invalid(
                element,
                format!("is {kind:?} but has no <axis>; write the axis it turns about, e.g. <axis xyz=\"0 0 1\"/>").to_lowercase(),
            ));
        }
        let axis = if kind.is_movable() {
            self.axis(joint)?
        } else {
            Vector3::x_axis()
        };
        let (lower, upper) = match kind {
            // urdf-rs reads a missing <limit> as [0, 0] before URDF 1.2 and
            // as ±∞ after: both mean "no position limit", not "locked".
            JointKind::Revolute | JointKind::Prismatic
                if !(joint.limit.lower == 0.0 && joint.limit.upper == 0.0) =>
            {
                (joint.limit.lower, joint.limit.upper)
            }
            _ => (f64::NEG_INFINITY, f64::INFINITY),
        };
        let limit_element = || format!("joint '{}' <limit>", joint.name);
        if lower.is_nan() || upper.is_nan() {
            return Err(self.invalid(
                limit_element(),
                format!("lower {lower} or upper {upper} is not a number"),
            ));
        }
        if lower > upper {
            return Err(self.invalid(
                limit_element(),
                format!("lower {lower} is above upper {upper}"),
            ));
        }
        // Zero (or no attribute) means "not given": unlimited.
        let rate_limit = |name: &str, value: f64| {
            if value > 0.0 {
                Ok(value)
            } else if value == 0.0 {
                Ok(f64::INFINITY)
            } else {
                Err(self.invalid(
                    limit_element(),
                    format!("{name} limit {value} must be positive (or 0 or absent for none)"),
                ))
            }
        };
        let velocity = rate_limit("velocity", joint.limit.velocity)?;
        let effort = rate_limit("effort", joint.limit.effort)?;
        Ok(Joint {
            name: joint.name.clone(),
            kind,
            parent,
            child,
            parent_from_joint: self.pose(&joint.origin, &element)?,
            axis,
            limits: JointLimits {
                lower,
                upper,
                velocity,
                effort,
            },
            mimic: None,
            configuration_index: None,
        })
    }

    /// The unit axis of a movable joint. Scaled by its largest component
    /// before normalising, so that neither huge nor tiny components
    /// overflow.
    fn axis(&self, joint: &urdf_rs::Joint) -> Result<Unit<Vector3<f64>>, RobotError> {
        let axis = Vector3::from(joint.axis.xyz.0);
        let element = || format!("joint '{}' <axis>", joint.name);
        if !axis.iter().all(|v| v.is_finite()) {
            return Err(self.invalid(element(), format!("{:?} is not finite", joint.axis.xyz.0)));
        }
        let largest = axis.amax();
        let direction = if largest > 0.0 {
            Unit::try_new(axis / largest, 1e-9)
        } else {
            None
        };
        direction.ok_or_else(|| {
            self.invalid(
                element(),
                format!("{:?} has no direction", joint.axis.xyz.0),
            )
        })
    }

    /// A finite pose; unless it is an inertial origin (checked by
    /// [`Inertial::plausibility`]), within [`MAX_ORIGIN_M`] of its frame.
    fn pose(&self, origin: &urdf_rs::Pose, element: &str) -> Result<Pose, RobotError> {
        let [x, y, z] = origin.xyz.0;
        let [roll, pitch, yaw] = origin.rpy.0;
        if ![x, y, z, roll, pitch, yaw].iter().all(|v| v.is_finite()) {
            return Err(self.invalid(
                format!("{element} <origin>"),
                "has a value that is not finite",
            ));
        }
        let distance_m = origin_distance_m(&Vector3::new(x, y, z));
        if !element.ends_with("<inertial>") && !(..=MAX_ORIGIN_M).contains(&distance_m) {
            return Err(self.invalid(
                format!("{element} <origin>"),
                format!(
                    "is {} m from its frame (more than {MAX_ORIGIN_M} m)",
                    readable(distance_m)
                ),
            ));
        }
        Ok(pose_from_xyz_rpy([x, y, z], [roll, pitch, yaw]))
    }

    fn link(&self, link: &urdf_rs::Link, robot: &urdf_rs::Robot) -> Result<Link, RobotError> {
        let element = format!("link '{}'", link.name);
        let visuals = link
            .visual
            .iter()
            .map(|visual| {
                let rgba = visual.material.as_ref().and_then(|material| {
                    material.color.as_ref().map(|c| c.rgba.0).or_else(|| {
                        robot
                            .materials
                            .iter()
                            .find(|m| m.name == material.name)
                            .and_then(|m| m.color.as_ref().map(|c| c.rgba.0))
                    })
                });
                Ok(LinkGeometry {
                    link_from_geometry: self
                        .pose(&visual.origin, &format!("{element} <visual>"))?,
                    shape: self.shape(&visual.geometry, &format!("{element} <visual>"))?,
                    rgba,
                })
            })
            .collect::<Result<Vec<_>, RobotError>>()?;
        let collisions = link
            .collision
            .iter()
            .map(|collision| {
                Ok(LinkGeometry {
                    link_from_geometry: self
                        .pose(&collision.origin, &format!("{element} <collision>"))?,
                    shape: self.shape(&collision.geometry, &format!("{element} <collision>"))?,
                    rgba: None,
                })
            })
            .collect::<Result<Vec<_>, RobotError>>()?;
        let i = &link.inertial.inertia;
        let inertia = Matrix3::new(
            i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
        );
        let mass_kg = link.inertial.mass.value;
        if !(mass_kg.is_finite() && inertia.iter().all(|v| v.is_finite())) {
            return Err(self.invalid(
                format!("{element} <inertial>"),
                format!("mass {mass_kg} or an inertia entry is not finite"),
            ));
        }
        Ok(Link {
            name: link.name.clone(),
            parent_joint: None,
            child_joints: Vec::new(),
            inertial: Inertial {
                mass_kg,
                link_from_com: self
                    .pose(&link.inertial.origin, &format!("{element} <inertial>"))?,
                inertia,
                from_urdf: mass_kg != 0.0,
            },
            visuals,
            collisions,
        })
    }

    fn shape(&self, geometry: &urdf_rs::Geometry, element: &str) -> Result<Shape, RobotError> {
        let positive = |name: &str, value: f64| {
            if value > 0.0 && value.is_finite() {
                Ok(value)
            } else {
                Err(self.invalid(
                    format!("{element} <geometry>"),
                    format!("{name} must be positive, got {value}"),
                ))
            }
        };
        Ok(match geometry {
            urdf_rs::Geometry::Box { size } => Shape::Box {
                size: [
                    positive("box x", size.0[0])?,
                    positive("box y", size.0[1])?,
                    positive("box z", size.0[2])?,
                ],
            },
            urdf_rs::Geometry::Cylinder { radius, length } => Shape::Cylinder {
                radius: positive("cylinder radius", *radius)?,
                length: positive("cylinder length", *length)?,
            },
            urdf_rs::Geometry::Capsule { radius, length } => Shape::Capsule {
                radius: positive("capsule radius", *radius)?,
                length: positive("capsule length", *length)?,
            },
            urdf_rs::Geometry::Sphere { radius } => Shape::Sphere {
                radius: positive("sphere radius", *radius)?,
            },
            urdf_rs::Geometry::Mesh { filename, scale } => Shape::Mesh {
                path: self.resolve_mesh(filename).ok_or_else(|| {
                    self.invalid(
                        format!("{element} <mesh>"),
                        format!(
                            "mesh file '{filename}' not found (searched {})",
                            self.searched().join(", ")
                        ),
                    )
                })?,
                scale: match scale.as_ref().map_or([1.0; 3], |s| s.0) {
                    scale if scale.iter().all(|v| v.is_finite()) => scale,
                    scale => {
                        return Err(self.invalid(
                            format!("{element} <mesh>"),
                            format!("scale {scale:?} is not finite"),
                        ));
                    }
                },
            },
        })
    }

    /// The URDF's folder (`.` for a bare file name).
    fn urdf_dir(&self) -> PathBuf {
        self.file
            .parent()
            .filter(|dir| !dir.as_os_str().is_empty())
            .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
    }

    fn searched(&self) -> Vec<String> {
        let mut dirs: Vec<String> = self
            .search
            .directories
            .iter()
            .map(|d| d.display().to_string())
            .collect();
        let urdf_dir = self.urdf_dir();
        let absolute = std::path::absolute(&urdf_dir).unwrap_or(urdf_dir);
        dirs.push(format!("{} and its ancestors", absolute.display()));
        dirs
    }

    fn resolve_mesh(&self, filename: &str) -> Option<PathBuf> {
        let urdf_dir = self.urdf_dir();
        if let Some(rest) = filename.strip_prefix("package://") {
            let (package, relative) = rest.split_once('/')?;
            if let Some(found) = self.search.find_package_file(package, relative, &urdf_dir) {
                return Some(found);
            }
            // PyBullet's layout: package://meshes/x.obj next to the URDF.
            let beside_urdf = urdf_dir.join(package).join(relative);
            return beside_urdf.is_file().then_some(beside_urdf);
        }
        let path = filename.strip_prefix("file://").unwrap_or(filename);
        let path = Path::new(path);
        let resolved = if path.is_absolute() {
            path.to_path_buf()
        } else {
            urdf_dir.join(path)
        };
        resolved.is_file().then_some(resolved)
    }
}

/// Checks, in one linear pass over the XML text, that its nesting depth,
/// element count and link count (`<link>` children of the root) are within
/// `limits`; the problem otherwise. Comments, CDATA, processing
/// instructions and declarations are skipped, quoted attribute values may
/// hold `>`. Malformed XML is left for the parser to report.
fn check_size(text: &str, limits: &LoadLimits) -> Result<(), SizeLimit> {
    let bytes = text.as_bytes();
    let skip_past = |from: usize, end: &[u8]| {
        bytes[from..]
            .windows(end.len())
            .position(|w| w == end)
            .map_or(bytes.len(), |at| from + at + end.len())
    };
    let (mut depth, mut elements, mut links) = (0usize, 0usize, 0usize);
    let mut at = 0;
    while let Some(offset) = bytes[at..].iter().position(|&b| b == b'<') {
        let start = at + offset;
        let rest = &bytes[start..];
        at = if rest.starts_with(b"<!--") {
            skip_past(start, b"-->")
        } else if rest.starts_with(b"<![CDATA[") {
            skip_past(start, b"]]>")
        } else if rest.starts_with(b"<?") {
            skip_past(start, b"?>")
        } else if rest.starts_with(b"<!") {
            skip_past(start, b">")
        } else if rest.starts_with(b"</") {
            depth = depth.saturating_sub(1);
            skip_past(start, b">")
        } else {
            // An opening tag: find its end outside quoted values.
            let mut quote = None;
            let mut end = bytes.len();
            for (i, &b) in rest.iter().enumerate().skip(1) {
                match (quote, b) {
                    (None, b'"' | b'\'') => quote = Some(b),
                    (Some(q), _) if b == q => quote = None,
                    (None, b'>') => {
                        end = start + i;
                        break;
                    }
                    _ => {}
                }
            }
            elements += 1;
            let name_end = rest[1..]
                .iter()
                .position(|b| b.is_ascii_whitespace() || matches!(b, b'>' | b'/'))
                .map_or(rest.len(), |n| n + 1);
            if depth == 1 && &rest[1..name_end] == b"link" {
                links += 1;
            }
            if end < bytes.len() && bytes[end - 1] != b'/' {
                depth += 1;
            }
            if depth > limits.max_depth {
                return Err(SizeLimit::Depth(limits.max_depth));
            }
            (end + 1).min(bytes.len())
        };
        if elements > limits.max_elements {
            return Err(SizeLimit::Elements(limits.max_elements));
        }
        if links > limits.max_links {
            return Err(SizeLimit::Links(limits.max_links));
        }
    }
    Ok(())
}

/// The names of the joints whose element has an `<axis>` child. urdf-rs
/// fills in (1, 0, 0) for a missing axis; we refuse movable joints without
/// one rather than guess.
fn joints_with_axis(text: &str) -> HashSet<String> {
    let mut names = HashSet::new();
    let mut rest = text;
    while let Some(start) = rest.find("<joint") {
        rest = &rest[start + "<joint".len()..];
        if !rest.starts_with(|c: char| c.is_whitespace()) {
            continue;
        }
        let Some(tag_end) = rest.find('>') else { break };
        let header = &rest[..tag_end];
        if header.ends_with('/') {
            continue;
        }
        let body_end = rest.find("</joint>").unwrap_or(rest.len());
        let name = header.split("name=").nth(1).and_then(|value| {
            let quote = value.chars().next()?;
            value[1..].split(quote).next()
        });
        if let Some(name) = name
            && rest[tag_end..body_end].contains("<axis")
        {
            names.insert(name.to_owned());
        }
        rest = &rest[body_end..];
    }
    names
}

/// The URDF pose convention: translation xyz, rotation
/// R = Rz(yaw) Ry(pitch) Rx(roll) (fixed axes X, then Y, then Z).
pub fn pose_from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Pose {
    let rotation = Rotation3::from_axis_angle(&Vector3::z_axis(), rpy[2])
        * Rotation3::from_axis_angle(&Vector3::y_axis(), rpy[1])
        * Rotation3::from_axis_angle(&Vector3::x_axis(), rpy[0]);
    Pose::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_rotation_matrix(&rotation),
    )
}
