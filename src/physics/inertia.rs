//! Link mass properties the physics can simulate: the URDF's when
//! plausible, a replacement when they are not and repair was asked for
//! (see the module docs of [`super`]).

use nalgebra::{Matrix3, Translation3, UnitQuaternion};
use rapier3d::prelude::MassProperties;
use serde::Serialize;

use super::collider::{collider_for, shape_alignment};
use super::convert::{pose_to_rapier, vector_from_rapier};
use super::{PhysicsError, PhysicsParams};
use crate::geometry::Pose;
use crate::robot::{InertiaProblem, Inertial, LinkId, MAX_ORIGIN_M, RobotModel, origin_distance_m};

/// The radius of the solid sphere that replaces an implausible inertia of a
/// link without collision shapes, m.
pub const REPAIR_SPHERE_RADIUS_M: f64 = 0.05;
/// The mass given to a link whose mass itself is implausible and that has
/// no collision shapes to estimate one from, kg.
pub const REPAIR_MASS_KG: f64 = 0.01;

/// What replaced an implausible inertia.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "replacement", rename_all = "snake_case")]
pub enum InertiaReplacement {
    /// The mass properties of the link's collision shapes, scaled to the
    /// link's mass (at [`PhysicsParams::default_density`] where the mass was
    /// the problem).
    CollisionShapes {
        /// The mass used, kg.
        mass_kg: f64,
    },
    /// A solid sphere of the link's mass (of `REPAIR_MASS_KG` where the
    /// mass was the problem) centred at its centre of mass (at the link
    /// frame where that was the problem).
    Sphere {
        /// Its radius, m.
        radius_m: f64,
        /// The mass used, kg.
        mass_kg: f64,
    },
}

/// A link whose inertia was replaced, and why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct InertiaRepair {
    /// The link.
    pub link: String,
    /// What was wrong with the URDF's.
    pub problem: InertiaProblem,
    /// What replaced it.
    pub replacement: InertiaReplacement,
}

impl std::fmt::Display for InertiaRepair {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let replacement = match self.replacement {
            InertiaReplacement::CollisionShapes { mass_kg } => {
                format!("its collision shapes' inertia at {mass_kg} kg")
            }
            InertiaReplacement::Sphere { radius_m, mass_kg } => {
                format!("a {radius_m} m solid sphere of {mass_kg} kg")
            }
        };
        write!(
            f,
            "link '{}': {}; replaced by {replacement}",
            self.link, self.problem
        )
    }
}

/// The mass properties the physics uses for `link`, in the link frame: the
/// URDF's if plausible (none for links without them); otherwise an error,
/// or with [`PhysicsParams::repair_inertia`] a replacement recorded in
/// `repairs`.
pub(super) fn simulated_inertial(
    model: &RobotModel,
    link: LinkId,
    params: &PhysicsParams,
    repairs: &mut Vec<InertiaRepair>,
) -> Result<Option<Inertial>, PhysicsError> {
    let inertial = &model.link(link).inertial;
    if !inertial.from_urdf {
        return Ok(None);
    }
    let Err(problem) = inertial.plausibility() else {
        return Ok(Some(*inertial));
    };
    let name = &model.link(link).name;
    if !params.repair_inertia {
        return Err(PhysicsError::ImplausibleInertia {
            file: model.source().display().to_string(),
            link: name.clone(),
            problem,
        });
    }
    let mass_problem = matches!(problem, InertiaProblem::Mass { .. });
    let (repaired, replacement) = match collision_inertial(model, link)? {
        Some(shapes) => {
            let mass_kg = if mass_problem {
                shapes.mass_kg * params.default_density
            } else {
                inertial.mass_kg
            };
            let scale = mass_kg / shapes.mass_kg;
            let repaired = Inertial {
                mass_kg,
                inertia: shapes.inertia * scale,
                ..shapes
            };
            (repaired, InertiaReplacement::CollisionShapes { mass_kg })
        }
        None => {
            let mass_kg = if mass_problem {
                REPAIR_MASS_KG
            } else {
                inertial.mass_kg
            };
            let radius_m = REPAIR_SPHERE_RADIUS_M;
            let moment = 0.4 * mass_kg * radius_m * radius_m;
            let com_is_sane =
                origin_distance_m(&inertial.link_from_com.translation.vector) <= MAX_ORIGIN_M;
            let link_from_com = if com_is_sane {
                Pose::from_parts(
                    inertial.link_from_com.translation,
                    UnitQuaternion::identity(),
                )
            } else {
                Pose::identity()
            };
            let repaired = Inertial {
                mass_kg,
                link_from_com,
                inertia: Matrix3::from_diagonal_element(moment),
                from_urdf: true,
            };
            (repaired, InertiaReplacement::Sphere { radius_m, mass_kg })
        }
    };
    // The repair itself must be simulable (a collision shape may be tiny).
    if let Err(problem) = repaired.plausibility() {
        return Err(PhysicsError::ImplausibleInertia {
            file: model.source().display().to_string(),
            link: name.clone(),
            problem,
        });
    }
    let repair = InertiaRepair {
        link: name.clone(),
        problem,
        replacement,
    };
    log::warn!("{}: {repair}", model.source().display());
    repairs.push(repair);
    Ok(Some(repaired))
}

/// The mass properties of `link`'s collision shapes at unit density, in the
/// link frame; none without collision shapes.
fn collision_inertial(model: &RobotModel, link: LinkId) -> Result<Option<Inertial>, PhysicsError> {
    let mut total = MassProperties::default();
    for geometry in &model.link(link).collisions {
        let link_from_shape = geometry.link_from_geometry * shape_alignment(&geometry.shape);
        let collider = collider_for(model, link, &geometry.shape, 1.0)?.build();
        total += collider
            .mass_properties()
            .transform_by(&pose_to_rapier(&link_from_shape));
    }
    if total.mass() <= 0.0 {
        return Ok(None);
    }
    let inertia = total.reconstruct_inertia_matrix();
    let column = |c: usize| vector_from_rapier(&inertia.col(c));
    Ok(Some(Inertial {
        mass_kg: f64::from(total.mass()),
        link_from_com: Pose::from_parts(
            Translation3::from(vector_from_rapier(&total.local_com)),
            UnitQuaternion::identity(),
        ),
        inertia: Matrix3::from_columns(&[column(0), column(1), column(2)]),
        from_urdf: true,
    }))
}

/// An inertia tensor from its rotation into a frame: R I Rᵀ.
pub(super) fn rotate_inertia(
    rotation: &UnitQuaternion<f64>,
    inertia: &Matrix3<f64>,
) -> Matrix3<f64> {
    let rotation = rotation.to_rotation_matrix().into_inner();
    rotation * inertia * rotation.transpose()
}
