//! The robot: URDF loading and validation, the kinematic tree, forward
//! kinematics, geometric Jacobians and twist-to-joint-velocity resolution.
//!
//! In the manner of Pinocchio, [`RobotModel`] is immutable once loaded and
//! every computation writes into scratch data the caller owns
//! ([`kinematics::LinkPoses`]). Links and joints are addressed by index
//! handles ([`LinkId`], [`JointId`]); the configuration q holds one value per
//! independent movable joint (revolute, continuous, prismatic, not mimic) in
//! the order the URDF declares them.

pub mod ik;
pub mod inspect;
pub mod kinematics;
pub mod resolve;
pub mod urdf;

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Unit, Vector3};
use serde::Serialize;
use thiserror::Error;

use crate::geometry::Pose;
use crate::input::readable;

pub use urdf::{LIMITS, LoadLimits, MeshSearchPath, load_urdf, parse_urdf};

/// Index of a link in [`RobotModel::links`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct LinkId(pub usize);

/// Index of a joint in [`RobotModel::joints`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct JointId(pub usize);

/// Why a robot could not be loaded or a request on it failed. Every message
/// names the file, the element and the problem.
#[derive(Debug, Error)]
pub enum RobotError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Read {
        /// The URDF file.
        file: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// The XML is not a URDF urdf-rs can parse.
    #[error("{file}: not a valid URDF: {message}")]
    Parse {
        /// The URDF file.
        file: PathBuf,
        /// What the parser said.
        message: String,
    },
    /// A structural or value problem in one element.
    #[error("{file}: {element}: {problem}")]
    Invalid {
        /// The URDF file.
        file: PathBuf,
        /// The element, e.g. `joint 'elbow'`.
        element: String,
        /// What is wrong with it.
        problem: String,
    },
    /// A request named a link the robot does not have.
    #[error("{file}: no link named '{name}' (links: {known})")]
    UnknownLink {
        /// The URDF file.
        file: PathBuf,
        /// The requested name.
        name: String,
        /// The links it has, comma-separated.
        known: String,
    },
    /// The file is larger than the loader accepts (see [`urdf::LIMITS`]).
    #[error("{file}: too large to load: {problem}")]
    TooLarge {
        /// The URDF file.
        file: PathBuf,
        /// Which bound it exceeds.
        problem: urdf::SizeLimit,
    },
    /// A configuration of the wrong length.
    #[error("{file}: expected {expected} joint values for {what}, got {got}")]
    ConfigurationLength {
        /// The URDF file.
        file: PathBuf,
        /// What the values are for.
        what: String,
        /// How many it takes.
        expected: usize,
        /// How many were given.
        got: usize,
    },
}

/// A link's mass properties that the kinematics accepts but a dynamics
/// simulation cannot use as they are (the physics refuses them, or repairs
/// them when asked).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "problem", rename_all = "snake_case")]
pub enum InertiaProblem {
    /// The mass is not in [[`MIN_MASS_KG`], [`MAX_MASS_KG`]] (negative,
    /// below a milligram, or above a thousand tonnes).
    Mass {
        /// The URDF's mass, kg.
        mass_kg: f64,
    },
    /// A principal moment of the inertia tensor is not positive, or lies
    /// outside [[`MIN_PRINCIPAL_MOMENT`], [`MAX_PRINCIPAL_MOMENT`]].
    NotPositiveDefinite {
        /// The smallest principal moment, kg·m².
        min_moment: f64,
        /// The largest principal moment, kg·m².
        max_moment: f64,
    },
    /// The principal moments violate the triangle inequality (the largest
    /// exceeds the sum of the other two by more than
    /// [`TRIANGLE_TOLERANCE`] of it): no mass distribution has them.
    TriangleInequality {
        /// The principal moments, ascending, kg·m².
        moments: [f64; 3],
    },
    /// The centre of mass lies more than [`MAX_ORIGIN_M`] from the link
    /// frame.
    ComOrigin {
        /// Its distance from the link frame, m.
        distance_m: f64,
    },
}

/// The smallest mass the physics accepts for one link, kg (Rapier computes
/// in f32: much lighter links make its inverse masses overflow).
pub const MIN_MASS_KG: f64 = 1e-6;
/// The largest mass the physics accepts for one link, kg.
pub const MAX_MASS_KG: f64 = 1e6;
/// The smallest principal moment of inertia the physics accepts, kg·m²
/// (Rapier computes in f32: smaller moments make its inverse inertia
/// overflow).
pub const MIN_PRINCIPAL_MOMENT: f64 = 1e-12;
/// The largest principal moment of inertia the physics accepts, kg·m².
pub const MAX_PRINCIPAL_MOMENT: f64 = 1e6;
/// The relative slack of the triangle inequality check on principal moments
/// (rounding in a URDF's printed digits).
pub const TRIANGLE_TOLERANCE: f64 = 1e-6;
/// The largest distance of any `<origin>` from its frame, m: no workcell is
/// a kilometre across, and beyond it f32 physics loses millimetres.
/// Joint and geometry origins beyond it are load errors; an inertial origin
/// beyond it is an [`InertiaProblem::ComOrigin`].
pub const MAX_ORIGIN_M: f64 = 1e3;

impl std::fmt::Display for InertiaProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            InertiaProblem::Mass { mass_kg } => write!(
                f,
                "mass {} kg is not in [{MIN_MASS_KG:e}, {MAX_MASS_KG:e}] kg",
                readable(mass_kg)
            ),
            InertiaProblem::NotPositiveDefinite {
                min_moment,
                max_moment,
            } => write!(
                f,
                "inertia is not positive definite within [{MIN_PRINCIPAL_MOMENT:e}, {MAX_PRINCIPAL_MOMENT:e}] kg·m² (principal moments {} to {} kg·m²)",
                readable(min_moment),
                readable(max_moment)
            ),
            InertiaProblem::TriangleInequality { moments } => write!(
                f,
                "principal moments [{}, {}, {}] kg·m² violate the triangle inequality (the largest exceeds the sum of the others)",
                readable(moments[0]),
                readable(moments[1]),
                readable(moments[2])
            ),
            InertiaProblem::ComOrigin { distance_m } => write!(
                f,
                "centre of mass {} m from the link frame (more than {MAX_ORIGIN_M} m)",
                readable(distance_m)
            ),
        }
    }
}

/// The length of an origin's translation, m, without overflow for huge
/// components (NaN stays NaN).
pub fn origin_distance_m(xyz: &Vector3<f64>) -> f64 {
    let largest = xyz.amax();
    if largest > 0.0 && largest.is_finite() {
        largest * (xyz / largest).norm()
    } else {
        largest
    }
}

/// Something a URDF says that loading accepts but that deserves attention.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "warning", rename_all = "snake_case")]
pub enum RobotWarning {
    /// A link's mass properties are physically implausible.
    ImplausibleInertia {
        /// The link.
        link: String,
        /// What is wrong.
        #[serde(flatten)]
        problem: InertiaProblem,
    },
}

impl std::fmt::Display for RobotWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RobotWarning::ImplausibleInertia { link, problem } => {
                write!(f, "link '{link}' <inertial>: {problem}")
            }
        }
    }
}

/// The kind of a joint, with what it needs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JointKind {
    /// Rotation about the axis, with limits.
    Revolute,
    /// Rotation about the axis, unlimited.
    Continuous,
    /// Translation along the axis.
    Prismatic,
    /// Rigid.
    Fixed,
}

impl JointKind {
    /// Whether the joint moves.
    pub fn is_movable(self) -> bool {
        !matches!(self, JointKind::Fixed)
    }
}

/// Position, velocity and effort limits of a movable joint. Position limits
/// are ±∞ for continuous joints (and for revolute joints whose URDF gives
/// none); velocity and effort are ∞ where the URDF gives none.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct JointLimits {
    /// Lower position limit, rad or m.
    pub lower: f64,
    /// Upper position limit, rad or m.
    pub upper: f64,
    /// Speed limit, rad/s or m/s.
    pub velocity: f64,
    /// Effort limit, N·m or N.
    pub effort: f64,
}

impl JointLimits {
    /// Whether the position range is bounded.
    pub fn is_bounded(&self) -> bool {
        self.lower.is_finite() && self.upper.is_finite()
    }
}

/// A joint whose value follows another's: q = multiplier · q_leader + offset.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Mimic {
    /// The joint it follows.
    #[serde(skip)]
    pub leader: JointId,
    /// Multiplier.
    pub multiplier: f64,
    /// Offset, rad or m.
    pub offset: f64,
}

/// A joint of the tree.
#[derive(Clone, Debug)]
pub struct Joint {
    /// Its URDF name.
    pub name: String,
    /// Its kind.
    pub kind: JointKind,
    /// The parent link.
    pub parent: LinkId,
    /// The child link.
    pub child: LinkId,
    /// The joint frame in the parent link's frame (the URDF `<origin>`).
    pub parent_from_joint: Pose,
    /// The unit axis, joint frame (meaningful for movable joints).
    pub axis: Unit<Vector3<f64>>,
    /// Limits (for movable joints).
    pub limits: JointLimits,
    /// Set when the joint mimics another.
    pub mimic: Option<Mimic>,
    /// Its index in the configuration, for independent movable joints.
    pub configuration_index: Option<usize>,
}

/// A shape of a link's visual or collision geometry.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// A box of the given full sizes, centred.
    Box {
        /// Sizes along x, y, z, m.
        size: [f64; 3],
    },
    /// A cylinder along z, centred.
    Cylinder {
        /// Radius, m.
        radius: f64,
        /// Length, m.
        length: f64,
    },
    /// A capsule along z, centred (cylinder part of `length`).
    Capsule {
        /// Radius, m.
        radius: f64,
        /// Length of the cylindrical part, m.
        length: f64,
    },
    /// A sphere, centred.
    Sphere {
        /// Radius, m.
        radius: f64,
    },
    /// A mesh file, resolved to a path that exists.
    Mesh {
        /// The file.
        path: PathBuf,
        /// Scale along x, y, z.
        scale: [f64; 3],
    },
}

/// A visual or collision element of a link.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkGeometry {
    /// Its frame in the link frame.
    pub link_from_geometry: Pose,
    /// Its shape.
    pub shape: Shape,
    /// RGBA colour (visuals; the robot-level material resolved), if any.
    pub rgba: Option<[f64; 4]>,
}

/// Mass properties of a link.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertial {
    /// Mass, kg.
    pub mass_kg: f64,
    /// The frame of the centre of mass (and of the inertia) in the link
    /// frame.
    pub link_from_com: Pose,
    /// The inertia tensor about the centre of mass, in that frame, kg·m².
    pub inertia: Matrix3<f64>,
    /// Whether the URDF gave these (a non-zero mass; false: estimated from
    /// collision geometry, or a default for links with none).
    pub from_urdf: bool,
}

impl Inertial {
    /// Whether a dynamics simulation can use these mass properties: a
    /// mass in [[`MIN_MASS_KG`], [`MAX_MASS_KG`]], a positive-definite inertia whose principal
    /// moments are bounded and satisfy the triangle inequality, and a centre
    /// of mass within [`MAX_ORIGIN_M`]. Mass properties not from the URDF
    /// are not checked (the physics makes its own).
    pub fn plausibility(&self) -> Result<(), InertiaProblem> {
        if !self.from_urdf {
            return Ok(());
        }
        if !(MIN_MASS_KG..=MAX_MASS_KG).contains(&self.mass_kg) {
            return Err(InertiaProblem::Mass {
                mass_kg: self.mass_kg,
            });
        }
        let distance_m = origin_distance_m(&self.link_from_com.translation.vector);
        if !(..=MAX_ORIGIN_M).contains(&distance_m) {
            return Err(InertiaProblem::ComOrigin { distance_m });
        }
        let moments = self.principal_moments();
        let [min_moment, _, max_moment] = moments;
        if !(min_moment >= MIN_PRINCIPAL_MOMENT && max_moment <= MAX_PRINCIPAL_MOMENT) {
            return Err(InertiaProblem::NotPositiveDefinite {
                min_moment,
                max_moment,
            });
        }
        if moments[0] + moments[1] < moments[2] * (1.0 - TRIANGLE_TOLERANCE) {
            return Err(InertiaProblem::TriangleInequality { moments });
        }
        Ok(())
    }

    /// The principal moments of the inertia tensor, ascending, kg·m² (NaN
    /// for a tensor with non-finite entries).
    pub fn principal_moments(&self) -> [f64; 3] {
        if !self.inertia.iter().all(|v| v.is_finite()) {
            return [f64::NAN; 3];
        }
        let mut moments: [f64; 3] = self
            .inertia
            .symmetric_eigenvalues()
            .as_slice()
            .try_into()
            .expect("a 3 × 3 matrix has three eigenvalues");
        moments.sort_by(f64::total_cmp);
        moments
    }
}

/// A link of the tree.
#[derive(Clone, Debug)]
pub struct Link {
    /// Its URDF name.
    pub name: String,
    /// The joint whose child it is (none for the root).
    pub parent_joint: Option<JointId>,
    /// The joints whose parent it is.
    pub child_joints: Vec<JointId>,
    /// Mass properties.
    pub inertial: Inertial,
    /// Visual elements.
    pub visuals: Vec<LinkGeometry>,
    /// Collision elements.
    pub collisions: Vec<LinkGeometry>,
}

/// A robot: an immutable kinematic tree loaded from a URDF.
#[derive(Clone, Debug)]
pub struct RobotModel {
    /// The URDF's robot name.
    pub name: String,
    /// The file it came from (for messages).
    pub source: PathBuf,
    /// Links, indexed by [`LinkId`].
    pub links: Vec<Link>,
    /// Joints, indexed by [`JointId`].
    pub joints: Vec<Joint>,
    /// The root link.
    pub root: LinkId,
    /// Independent movable joints, in configuration order.
    pub configuration_joints: Vec<JointId>,
    /// What loading accepted but warned about.
    warnings: Vec<RobotWarning>,
}

impl RobotModel {
    /// The link named `name`.
    pub fn link_id(&self, name: &str) -> Result<LinkId, RobotError> {
        self.links
            .iter()
            .position(|link| link.name == name)
            .map(LinkId)
            .ok_or_else(|| RobotError::UnknownLink {
                file: self.source.clone(),
                name: name.to_owned(),
                known: self
                    .links
                    .iter()
                    .map(|link| link.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    /// The link.
    pub fn link(&self, id: LinkId) -> &Link {
        &self.links[id.0]
    }

    /// The joint.
    pub fn joint(&self, id: JointId) -> &Joint {
        &self.joints[id.0]
    }

    /// The number of independent joint values (the length of q).
    pub fn dof(&self) -> usize {
        self.configuration_joints.len()
    }

    /// The joints from the root to `tip`, root first.
    pub fn joints_to(&self, tip: LinkId) -> Vec<JointId> {
        let mut joints = Vec::new();
        let mut link = tip;
        while let Some(joint) = self.link(link).parent_joint {
            joints.push(joint);
            link = self.joint(joint).parent;
        }
        joints.reverse();
        joints
    }

    /// The configuration indices the pose of `tip` depends on, in the order
    /// their joints appear from the root: the independent movable joints on
    /// the chain, and the leaders of the mimic joints on it.
    pub fn chain_configuration(&self, tip: LinkId) -> Vec<usize> {
        let mut indices = Vec::new();
        for joint in self.joints_to(tip) {
            let joint = self.joint(joint);
            let index = joint.configuration_index.or_else(|| {
                joint
                    .mimic
                    .and_then(|mimic| self.joint(mimic.leader).configuration_index)
            });
            if let Some(index) = index
                && !indices.contains(&index)
            {
                indices.push(index);
            }
        }
        indices
    }

    /// The deepest link (most joints from the root; the first declared on a
    /// tie): the tip of the longest chain.
    pub fn deepest_link(&self) -> LinkId {
        (0..self.links.len())
            .map(LinkId)
            .max_by_key(|&id| (self.joints_to(id).len(), std::cmp::Reverse(id.0)))
            .unwrap_or(self.root)
    }

    /// What loading accepted but warned about (also logged at load), in
    /// link order.
    pub fn warnings(&self) -> &[RobotWarning] {
        &self.warnings
    }

    /// The file the model came from.
    pub fn source(&self) -> &Path {
        &self.source
    }
}
