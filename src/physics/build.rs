//! Building the Rapier world from a robot model (see the module docs of
//! [`super`]).

use nalgebra::{Matrix3, Point3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;

use super::convert::{pose_to_rapier, vector_to_rapier};
use super::{ArmSimulation, MimicMotor, MotorJoint, PhysicsError, PhysicsParams};
use crate::geometry::Pose;
use crate::robot::kinematics::LinkPoses;
use crate::robot::{JointId, JointKind, LinkId, RobotModel, Shape};

/// The gains of one joint's motor, derived from the inertia it drives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorGains {
    /// The inertia about the joint axis (kg·m²) or mass along it (kg) the
    /// gains were sized for.
    pub driven_inertia: f64,
    /// Stiffness, N·m/rad or N/m.
    pub stiffness: f64,
    /// Damping, N·m·s/rad or N·s/m.
    pub damping: f64,
    /// Rate of the integral term, 1/s.
    pub integral_rate: f64,
}

/// The smallest inertia a motor is sized for, so that massless links still
/// get a working motor.
const MIN_DRIVEN_INERTIA: f64 = 1e-4;
/// The point mass given to links with neither inertia nor collision shape.
const PLACEHOLDER_MASS_KG: f64 = 0.01;

pub(super) fn build(
    model: &RobotModel,
    world_from_root: &Pose,
    q0: &[f64],
    params: PhysicsParams,
) -> Result<ArmSimulation, PhysicsError> {
    // The world is simulated in the root link's frame: Rapier's multibody
    // places its fixed root at the origin whatever the root body's pose, so
    // gravity and the floor are expressed in the root frame instead and
    // `world_from_root` is applied when poses are read back.
    let poses = model.forward_kinematics(q0, &Pose::identity())?;
    let mut world = PhysicsWorld::new();
    world.gravity =
        vector_to_rapier(&(world_from_root.rotation.inverse() * Vector3::from(params.gravity)));
    world.integration_parameters.dt = params.dt_s as Real;
    world.integration_parameters.num_solver_iterations = params.solver_iterations;

    // Links joined by fixed joints share a body: its frame is the frame of
    // the group's top link.
    let mut group_top: Vec<LinkId> = (0..model.links.len()).map(LinkId).collect();
    let mut top_from_link = vec![Pose::identity(); model.links.len()];
    for link in tree_order(model) {
        if let Some(joint) = model.link(link).parent_joint {
            let joint = model.joint(joint);
            if joint.kind == JointKind::Fixed {
                group_top[link.0] = group_top[joint.parent.0];
                top_from_link[link.0] = top_from_link[joint.parent.0] * joint.parent_from_joint;
            }
        }
    }

    let mut body_of_top = std::collections::HashMap::new();
    for link in tree_order(model) {
        let top = group_top[link.0];
        if top != link {
            continue;
        }
        let members: Vec<LinkId> = (0..model.links.len())
            .map(LinkId)
            .filter(|&l| group_top[l.0] == top)
            .collect();
        let builder = if top == model.root {
            RigidBodyBuilder::fixed()
        } else {
            RigidBodyBuilder::dynamic().can_sleep(false)
        };
        let mut mass = MassProperties::default();
        let mut has_mass = false;
        for &member in &members {
            let inertial = &model.link(member).inertial;
            if inertial.from_urdf {
                let top_from_com = top_from_link[member.0] * inertial.link_from_com;
                let rotation = top_from_com.rotation.to_rotation_matrix().into_inner();
                let inertia = rotation * inertial.inertia * rotation.transpose();
                mass += MassProperties::with_inertia_matrix(
                    vector_to_rapier(&top_from_com.translation.vector),
                    inertial.mass_kg as Real,
                    matrix_to_rapier(&inertia),
                );
                has_mass = true;
            }
        }
        let estimated = members
            .iter()
            .any(|&m| !model.link(m).inertial.from_urdf && !model.link(m).collisions.is_empty());
        if !has_mass && !estimated {
            let mut placeholder = MassProperties::from_ball(1.0, 0.01);
            placeholder.set_mass(PLACEHOLDER_MASS_KG as Real, true);
            mass += placeholder;
        }
        let body = builder
            .pose(pose_to_rapier(poses.world_from(top)))
            .additional_mass_properties(mass)
            .build();
        let handle = world.bodies.insert(body);
        for &member in &members {
            let density = if model.link(member).inertial.from_urdf {
                0.0
            } else {
                params.default_density
            };
            for geometry in &model.link(member).collisions {
                let collider = collider_for(model, member, &geometry.shape, density)?
                    .position(pose_to_rapier(
                        &(top_from_link[member.0]
                            * geometry.link_from_geometry
                            * shape_alignment(&geometry.shape)),
                    ))
                    .build();
                world
                    .colliders
                    .insert_with_parent(collider, handle, &mut world.bodies);
            }
        }
        body_of_top.insert(top, handle);
    }
    let body_of = |link: LinkId| body_of_top[&group_top[link.0]];

    if let Some(height) = params.floor_height_m {
        let world_from_floor = Pose::translation(0.0, 0.0, height - 0.05);
        let floor = world
            .bodies
            .insert(RigidBodyBuilder::fixed().pose(pose_to_rapier(
                &(world_from_root.inverse() * world_from_floor),
            )));
        let slab = ColliderBuilder::cuboid(10.0, 10.0, 0.05).build();
        world
            .colliders
            .insert_with_parent(slab, floor, &mut world.bodies);
    }

    // One multibody joint per movable joint.
    let mut motors: Vec<Option<MotorJoint>> = vec![None; model.dof()];
    let mut mimics = Vec::new();
    for link in tree_order(model) {
        let Some(joint_id) = model.link(link).parent_joint else {
            continue;
        };
        let joint = model.joint(joint_id);
        if joint.kind == JointKind::Fixed {
            continue;
        }
        let (locked, axis, coordinate) = match joint.kind {
            JointKind::Prismatic => (JointAxesMask::LOCKED_PRISMATIC_AXES, JointAxis::LinX, 0),
            _ => (JointAxesMask::LOCKED_REVOLUTE_AXES, JointAxis::AngX, 3),
        };
        let align = x_to_axis(&joint.axis.into_inner());
        let parent_frame = top_from_link[joint.parent.0] * joint.parent_from_joint * align;
        let mut builder = GenericJointBuilder::new(locked)
            .local_frame1(pose_to_rapier(&parent_frame))
            .local_frame2(pose_to_rapier(&align))
            .contacts_enabled(false)
            .motor_model(axis, MotorModel::ForceBased);
        if joint.limits.is_bounded() {
            builder = builder.limits(
                axis,
                [joint.limits.lower as Real, joint.limits.upper as Real],
            );
        }
        let handle = world
            .multibody_joints
            .insert(body_of(joint.parent), body_of(link), builder.build(), true)
            .ok_or_else(|| PhysicsError::Joint {
                joint: joint.name.clone(),
            })?;
        let value = poses.joint_values[joint_id.0];
        let motor = MotorJoint {
            handle,
            axis,
            coordinate,
            lower: joint.limits.lower,
            upper: joint.limits.upper,
            reference: value,
            commanded_velocity: 0.0,
            velocity: 0.0,
            integral: 0.0,
            gains: gains_for(model, &poses, joint_id, &params),
        };
        match (joint.configuration_index, joint.mimic) {
            (Some(index), _) => motors[index] = Some(motor),
            (None, Some(mimic)) => {
                if let Some(leader) = model.joint(mimic.leader).configuration_index {
                    mimics.push(MimicMotor {
                        leader,
                        multiplier: mimic.multiplier,
                        offset: mimic.offset,
                        motor,
                    });
                }
            }
            (None, None) => {}
        }
    }
    let motors: Vec<MotorJoint> = motors.into_iter().flatten().collect();

    // Zero the built-in joint damping, then move the joints to q0.
    if let Some(first) = motors.first().or(mimics.first().map(|m| &m.motor)) {
        let handle = first.handle;
        let mut displacement = Vec::new();
        if let Some((multibody, _)) = world.multibody_joints.get_mut(handle) {
            multibody.damping_mut().fill(0.0);
            displacement = vec![0.0; multibody.ndofs()];
        }
        for motor in motors.iter().chain(mimics.iter().map(|m| &m.motor)) {
            if let Some((multibody, link)) = world.multibody_joints.get(motor.handle) {
                let assembly = multibody.link(link).map(|l| l.assembly_id());
                if let Some(assembly) = assembly {
                    displacement[assembly] = motor.reference as Real;
                }
            }
        }
        if let Some((multibody, _)) = world.multibody_joints.get_mut(handle) {
            multibody.apply_displacements(&displacement);
            multibody.forward_kinematics(&world.bodies, false);
            multibody.update_rigid_bodies(&mut world.bodies, false);
        }
    }

    let link_bodies = (0..model.links.len())
        .map(|l| (body_of(LinkId(l)), top_from_link[l]))
        .collect();
    Ok(ArmSimulation {
        world,
        world_from_root: *world_from_root,
        link_bodies,
        motors,
        mimics,
        params,
        steps: 0,
    })
}

/// Links in an order where every parent comes before its children.
fn tree_order(model: &RobotModel) -> Vec<LinkId> {
    let mut order = Vec::with_capacity(model.links.len());
    let mut stack = vec![model.root];
    while let Some(link) = stack.pop() {
        order.push(link);
        for &joint in model.link(link).child_joints.iter().rev() {
            stack.push(model.joint(joint).child);
        }
    }
    order
}

/// A rotation taking the x axis to `axis` (Rapier's joints turn about, or
/// slide along, their frames' x axis).
fn x_to_axis(axis: &Vector3<f64>) -> Pose {
    let rotation = UnitQuaternion::rotation_between(&Vector3::x(), axis).unwrap_or_else(|| {
        // axis = -x: half a turn about z.
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
    });
    Pose::from_parts(nalgebra::Translation3::identity(), rotation)
}

/// Rapier's cylinders and capsules lie along y, URDF's along z.
fn shape_alignment(shape: &Shape) -> Pose {
    match shape {
        Shape::Cylinder { .. } => Pose::from_parts(
            nalgebra::Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
        ),
        _ => Pose::identity(),
    }
}

fn collider_for(
    model: &RobotModel,
    link: LinkId,
    shape: &Shape,
    density: f64,
) -> Result<ColliderBuilder, PhysicsError> {
    let builder = match shape {
        Shape::Box { size } => ColliderBuilder::cuboid(
            (size[0] / 2.0) as Real,
            (size[1] / 2.0) as Real,
            (size[2] / 2.0) as Real,
        ),
        Shape::Cylinder { radius, length } => {
            ColliderBuilder::cylinder((length / 2.0) as Real, *radius as Real)
        }
        Shape::Capsule { radius, length } => {
            ColliderBuilder::capsule_z((length / 2.0) as Real, *radius as Real)
        }
        Shape::Sphere { radius } => ColliderBuilder::ball(*radius as Real),
        Shape::Mesh { path, scale } => {
            let mesh_error = |problem: String| PhysicsError::Mesh {
                file: path.display().to_string(),
                link: model.link(link).name.clone(),
                problem,
            };
            let scene = mesh_loader::Loader::default()
                .load(path)
                .map_err(|e| mesh_error(e.to_string()))?;
            let points: Vec<Vector> = scene
                .meshes
                .iter()
                .flat_map(|mesh| mesh.vertices.iter())
                .map(|v| {
                    Vector::new(
                        v[0] * scale[0] as f32,
                        v[1] * scale[1] as f32,
                        v[2] * scale[2] as f32,
                    )
                })
                .collect();
            ColliderBuilder::convex_hull(&points).ok_or_else(|| {
                mesh_error(format!(
                    "its {} vertices have no convex hull with volume",
                    points.len()
                ))
            })?
        }
    };
    Ok(builder.density(density as Real))
}

fn matrix_to_rapier(m: &Matrix3<f64>) -> rapier3d::math::Matrix {
    rapier3d::math::Matrix::from_cols(
        Vector::new(m[(0, 0)] as f32, m[(1, 0)] as f32, m[(2, 0)] as f32),
        Vector::new(m[(0, 1)] as f32, m[(1, 1)] as f32, m[(2, 1)] as f32),
        Vector::new(m[(0, 2)] as f32, m[(1, 2)] as f32, m[(2, 2)] as f32),
    )
}

/// Gains for a joint from the inertia of everything it moves, the largest
/// of the configuration it starts at and the zero configuration.
fn gains_for(
    model: &RobotModel,
    start: &LinkPoses,
    joint: JointId,
    params: &PhysicsParams,
) -> MotorGains {
    let zero = model
        .forward_kinematics(
            &vec![0.0; model.dof()],
            &start.world_from_link[model.root.0],
        )
        .ok();
    let driven = [Some(start), zero.as_ref()]
        .into_iter()
        .flatten()
        .map(|poses| driven_inertia(model, poses, joint))
        .fold(MIN_DRIVEN_INERTIA, f64::max);
    let omega = 2.0 * std::f64::consts::PI * params.motor_bandwidth_hz;
    MotorGains {
        driven_inertia: driven,
        stiffness: driven * omega * omega,
        damping: 2.0 * params.motor_damping_ratio * driven * omega,
        integral_rate: params.motor_integral_rate,
    }
}

/// The inertia about (or mass along) `joint`'s axis of all links below it.
fn driven_inertia(model: &RobotModel, poses: &LinkPoses, joint: JointId) -> f64 {
    let j = model.joint(joint);
    let world_from_joint = poses.world_from(j.parent) * j.parent_from_joint;
    let axis = world_from_joint.rotation * j.axis.into_inner();
    let origin = Point3::from(world_from_joint.translation.vector);
    let mut below = vec![j.child];
    let mut total = 0.0;
    while let Some(link) = below.pop() {
        let inertial = &model.link(link).inertial;
        let mass = if inertial.from_urdf {
            inertial.mass_kg
        } else {
            PLACEHOLDER_MASS_KG
        };
        let world_from_com = poses.world_from(link) * inertial.link_from_com;
        total += match j.kind {
            JointKind::Prismatic => mass,
            _ => {
                let r = Point3::from(world_from_com.translation.vector) - origin;
                let off_axis = r - axis * axis.dot(&r);
                let rotation = world_from_com.rotation.to_rotation_matrix().into_inner();
                let about_axis =
                    axis.dot(&(rotation * inertial.inertia * rotation.transpose() * axis));
                mass * off_axis.norm_squared() + about_axis
            }
        };
        below.extend(
            model
                .link(link)
                .child_joints
                .iter()
                .map(|&c| model.joint(c).child),
        );
    }
    total
}
