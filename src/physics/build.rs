//! Building the Rapier world from a robot model (see the module docs of
//! [`super`]).

use nalgebra::{Matrix3, Point3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;

use super::collider::{collider_for, shape_alignment};
use super::convert::{pose_to_rapier, vector_to_rapier};
use super::inertia::{rotate_inertia, simulated_inertial};
use super::{
    ArmSimulation, ControlMode, JointEffort, MimicMotor, MotorJoint, PhysicsError, PhysicsParams,
};
use crate::geometry::Pose;
use crate::robot::kinematics::LinkPoses;
use crate::robot::{
    Inertial, JointId, JointKind, LinkId, MAX_ORIGIN_M, RobotModel, origin_distance_m,
};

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

impl MotorGains {
    /// Gains for a driven inertia (the largest of the start and the zero
    /// configuration's; module docs).
    fn for_inertia(driven_inertia: f64, params: &PhysicsParams) -> Self {
        let omega = 2.0 * std::f64::consts::PI * params.motor_bandwidth_hz;
        Self {
            driven_inertia,
            stiffness: driven_inertia * omega * omega,
            damping: 2.0 * params.motor_damping_ratio * driven_inertia * omega,
            integral_rate: params.motor_integral_rate,
        }
    }
}

/// The smallest inertia a motor is sized for, so that massless links still
/// get a working motor.
const MIN_DRIVEN_INERTIA: f64 = 1e-4;
/// The point mass given to links with neither inertia nor collision shape.
const PLACEHOLDER_MASS_KG: f64 = 0.01;

/// The largest joint position limit passed to Rapier, rad or m: beyond it
/// a limit is treated as none (Rapier's f32 limits would overflow).
const MAX_RAPIER_LIMIT: f64 = 1e6;
/// The most solver iterations a step runs.
const MAX_SOLVER_ITERATIONS: usize = 100;

pub(super) fn build(
    model: &RobotModel,
    world_from_root: &Pose,
    q0: &[f64],
    params: PhysicsParams,
) -> Result<ArmSimulation, PhysicsError> {
    validate_parameters(world_from_root, q0, &params)?;
    // The world is simulated in the root link's frame: Rapier's multibody
    // places its fixed root at the origin whatever the root body's pose, so
    // gravity and the floor are expressed in the root frame instead and
    // `world_from_root` is applied when poses are read back.
    let poses = model.forward_kinematics(q0, &Pose::identity())?;
    let mut world = PhysicsWorld::new();
    world.gravity =
        vector_to_rapier(&(world_from_root.rotation.inverse() * Vector3::from(params.gravity)));
    world.integration_parameters.dt = params.dt_s as Real;
    // One substep (Rapier's "solver iterations"), iterated
    // `solver_iterations` times: every substep recomputes the multibody's
    // mass matrix and its factorisation, 40 % of a step in the profile.
    world.integration_parameters.num_solver_iterations = 1;
    world.integration_parameters.num_internal_pgs_iterations = params.solver_iterations;

    let mut repairs = Vec::new();
    let inertials = (0..model.links.len())
        .map(|l| simulated_inertial(model, LinkId(l), &params, &mut repairs))
        .collect::<Result<Vec<_>, _>>()?;
    let order = tree_order(model);
    let groups = FixedGroups::of(model, &order);
    let bodies = insert_bodies(
        &mut world, model, &order, &groups, &inertials, &poses, &params,
    )?;
    if let Some(height) = params.floor_height_m {
        insert_floor(&mut world, world_from_root, height);
    }
    let (motors, mimics) = insert_joints(
        &mut world, model, &order, &groups, &bodies, &inertials, &poses, &params,
    )?;
    move_to_initial_configuration(&mut world, &motors, &mimics);

    let link_bodies = (0..model.links.len())
        .map(|l| (bodies[l], groups.top_from_link[l]))
        .collect();
    Ok(ArmSimulation {
        world,
        world_from_root: *world_from_root,
        link_bodies,
        motors,
        mimics,
        params,
        steps: 0,
        mode: ControlMode::Velocity,
        repairs,
        history: None,
    })
}

/// Refuses parameters, a base pose or an initial configuration the
/// simulation cannot run with.
fn validate_parameters(
    world_from_root: &Pose,
    q0: &[f64],
    params: &PhysicsParams,
) -> Result<(), PhysicsError> {
    let check = |name: &str, value: f64, ok: bool, problem: &str| {
        if ok {
            Ok(())
        } else {
            Err(PhysicsError::Parameter {
                name: name.to_owned(),
                value,
                problem: problem.to_owned(),
            })
        }
    };
    let dt = params.dt_s;
    check("dt_s", dt, dt > 0.0 && dt <= 0.1, "must be in (0, 0.1] s")?;
    for (axis, &g) in params.gravity.iter().enumerate() {
        let name = format!("gravity[{axis}]");
        check(
            &name,
            g,
            g.abs() <= 1e3,
            "must be finite, at most 1000 m/s²",
        )?;
    }
    let bandwidth = params.motor_bandwidth_hz;
    let in_range = bandwidth > 0.0 && bandwidth <= 0.5 / dt;
    check(
        "motor_bandwidth_hz",
        bandwidth,
        in_range,
        "must be in (0, half the step rate] Hz",
    )?;
    let ratio = params.motor_damping_ratio;
    check(
        "motor_damping_ratio",
        ratio,
        (0.0..=1e3).contains(&ratio),
        "must be in [0, 1000]",
    )?;
    let rate = params.motor_integral_rate;
    check(
        "motor_integral_rate",
        rate,
        (0.0..=1e6).contains(&rate),
        "must be in [0, 1e6] 1/s",
    )?;
    let density = params.default_density;
    let in_range = density > 0.0 && density <= 1e5;
    check(
        "default_density",
        density,
        in_range,
        "must be in (0, 1e5] kg/m³",
    )?;
    if let Some(height) = params.floor_height_m {
        let ok = height.abs() <= MAX_ORIGIN_M;
        check(
            "floor_height_m",
            height,
            ok,
            "must be finite, within 1000 m",
        )?;
    }
    let iterations = params.solver_iterations;
    check(
        "solver_iterations",
        iterations as f64,
        (1..=MAX_SOLVER_ITERATIONS).contains(&iterations),
        "must be 1 to 100",
    )?;
    let base = origin_distance_m(&world_from_root.translation.vector);
    let ok = base <= MAX_ORIGIN_M
        && world_from_root
            .rotation
            .coords
            .iter()
            .all(|v| v.is_finite());
    check(
        "world_from_root",
        base,
        ok,
        "must be finite, within 1000 m of the origin",
    )?;
    for (index, &q) in q0.iter().enumerate() {
        let name = format!("q0[{index}]");
        check(
            &name,
            q,
            q.abs() <= MAX_RAPIER_LIMIT,
            "must be finite, within 1e6 rad or m",
        )?;
    }
    Ok(())
}

/// Links joined by fixed joints share a body, whose frame is the frame of
/// the group's top link.
struct FixedGroups {
    /// Per link: the top of its group.
    top: Vec<LinkId>,
    /// Per link: its frame in its group top's frame.
    top_from_link: Vec<Pose>,
    /// Per group top: its group's links, in link order (empty for links
    /// that are not a top).
    members: Vec<Vec<LinkId>>,
}

impl FixedGroups {
    fn of(model: &RobotModel, order: &[LinkId]) -> Self {
        let mut top: Vec<LinkId> = (0..model.links.len()).map(LinkId).collect();
        let mut top_from_link = vec![Pose::identity(); model.links.len()];
        for &link in order {
            if let Some(joint) = model.link(link).parent_joint {
                let joint = model.joint(joint);
                if joint.kind == JointKind::Fixed {
                    top[link.0] = top[joint.parent.0];
                    top_from_link[link.0] = top_from_link[joint.parent.0] * joint.parent_from_joint;
                }
            }
        }
        let mut members = vec![Vec::new(); model.links.len()];
        for (link, group) in top.iter().enumerate() {
            members[group.0].push(LinkId(link));
        }
        Self {
            top,
            top_from_link,
            members,
        }
    }
}

/// One rigid body per fixed group, with its colliders; the body of each
/// link.
fn insert_bodies(
    world: &mut PhysicsWorld,
    model: &RobotModel,
    order: &[LinkId],
    groups: &FixedGroups,
    inertials: &[Option<Inertial>],
    poses: &LinkPoses,
    params: &PhysicsParams,
) -> Result<Vec<RigidBodyHandle>, PhysicsError> {
    let mut body_of_top = vec![None; model.links.len()];
    for &top in order.iter().filter(|&&link| groups.top[link.0] == link) {
        let builder = if top == model.root {
            RigidBodyBuilder::fixed()
        } else {
            RigidBodyBuilder::dynamic().can_sleep(false)
        };
        let body = builder
            .pose(pose_to_rapier(poses.world_from(top)))
            .additional_mass_properties(group_mass(model, groups, top, inertials))
            .build();
        let handle = world.bodies.insert(body);
        for &member in &groups.members[top.0] {
            let density = if inertials[member.0].is_some() {
                0.0
            } else {
                params.default_density
            };
            for geometry in &model.link(member).collisions {
                let collider = collider_for(model, member, &geometry.shape, density)?
                    .position(pose_to_rapier(
                        &(groups.top_from_link[member.0]
                            * geometry.link_from_geometry
                            * shape_alignment(&geometry.shape)),
                    ))
                    .build();
                world
                    .colliders
                    .insert_with_parent(collider, handle, &mut world.bodies);
            }
        }
        body_of_top[top.0] = Some(handle);
    }
    Ok(groups
        .top
        .iter()
        .map(|top| body_of_top[top.0].expect("every group top has a body"))
        .collect())
}

/// The mass properties a group's body gets on top of its colliders': its
/// links' inertials, or a placeholder point mass when it has neither those
/// nor collision shapes to estimate them from.
fn group_mass(
    model: &RobotModel,
    groups: &FixedGroups,
    top: LinkId,
    inertials: &[Option<Inertial>],
) -> MassProperties {
    let members = &groups.members[top.0];
    let mut mass = MassProperties::default();
    let mut has_mass = false;
    for &member in members {
        if let Some(inertial) = &inertials[member.0] {
            let top_from_com = groups.top_from_link[member.0] * inertial.link_from_com;
            let inertia = rotate_inertia(&top_from_com.rotation, &inertial.inertia);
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
        .any(|&m| inertials[m.0].is_none() && !model.link(m).collisions.is_empty());
    if !has_mass && !estimated {
        let mut placeholder = MassProperties::from_ball(1.0, 0.01);
        placeholder.set_mass(PLACEHOLDER_MASS_KG as Real, true);
        mass += placeholder;
    }
    mass
}

/// A static floor: a thick slab whose top is at `height_m`, world frame.
fn insert_floor(world: &mut PhysicsWorld, world_from_root: &Pose, height_m: f64) {
    let world_from_floor = Pose::translation(0.0, 0.0, height_m - 0.05);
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

/// One multibody joint per movable joint, with its motor: the independent
/// joints' in configuration order, and the mimic followers'.
#[allow(clippy::too_many_arguments)]
fn insert_joints(
    world: &mut PhysicsWorld,
    model: &RobotModel,
    order: &[LinkId],
    groups: &FixedGroups,
    bodies: &[RigidBodyHandle],
    inertials: &[Option<Inertial>],
    poses: &LinkPoses,
    params: &PhysicsParams,
) -> Result<(Vec<MotorJoint>, Vec<MimicMotor>), PhysicsError> {
    let zero = model
        .forward_kinematics(&vec![0.0; model.dof()], &Pose::identity())
        .ok();
    let mut motors: Vec<Option<MotorJoint>> = vec![None; model.dof()];
    let mut mimics = Vec::new();
    for &link in order {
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
        let parent_frame = groups.top_from_link[joint.parent.0] * joint.parent_from_joint * align;
        let mut builder = GenericJointBuilder::new(locked)
            .local_frame1(pose_to_rapier(&parent_frame))
            .local_frame2(pose_to_rapier(&align))
            .contacts_enabled(false)
            .motor_model(axis, MotorModel::ForceBased);
        let limits = joint.limits;
        if limits.is_bounded()
            && limits.lower.abs() <= MAX_RAPIER_LIMIT
            && limits.upper.abs() <= MAX_RAPIER_LIMIT
        {
            builder = builder.limits(axis, [limits.lower as Real, limits.upper as Real]);
        }
        let effort_limit = if params.enforce_effort_limits {
            limits.effort
        } else {
            f64::INFINITY
        };
        if effort_limit.is_finite() {
            builder = builder.motor_max_force(axis, effort_limit as Real);
        }
        let handle = world
            .multibody_joints
            .insert(
                bodies[joint.parent.0],
                bodies[link.0],
                builder.build(),
                true,
            )
            .ok_or_else(|| PhysicsError::Joint {
                joint: joint.name.clone(),
            })?;
        let driven = [Some(poses), zero.as_ref()]
            .into_iter()
            .flatten()
            .map(|poses| driven_inertia(model, inertials, poses, joint_id))
            .fold(MIN_DRIVEN_INERTIA, f64::max);
        let motor = MotorJoint {
            handle,
            axis,
            coordinate,
            lower: limits.lower,
            upper: limits.upper,
            reference: poses.joint_values[joint_id.0],
            commanded_velocity: 0.0,
            velocity: 0.0,
            integral: 0.0,
            gains: MotorGains::for_inertia(driven, params),
            velocity_limit: if limits.velocity > 0.0 {
                limits.velocity
            } else {
                f64::INFINITY
            },
            effort_limit,
            effort: JointEffort {
                requested: 0.0,
                applied: 0.0,
                limit: effort_limit,
                saturated: false,
            },
            torque_command: 0.0,
            parent_body: bodies[joint.parent.0],
            child_body: bodies[link.0],
            axis_in_child: joint.axis.into_inner(),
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
    Ok((motors.into_iter().flatten().collect(), mimics))
}

/// Zeroes the multibody's built-in joint damping and moves its joints to
/// their motors' references (the initial configuration).
fn move_to_initial_configuration(
    world: &mut PhysicsWorld,
    motors: &[MotorJoint],
    mimics: &[MimicMotor],
) {
    let Some(first) = motors.first().or(mimics.first().map(|m| &m.motor)) else {
        return;
    };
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

fn matrix_to_rapier(m: &Matrix3<f64>) -> rapier3d::math::Matrix {
    rapier3d::math::Matrix::from_cols(
        Vector::new(m[(0, 0)] as f32, m[(1, 0)] as f32, m[(2, 0)] as f32),
        Vector::new(m[(0, 1)] as f32, m[(1, 1)] as f32, m[(2, 1)] as f32),
        Vector::new(m[(0, 2)] as f32, m[(1, 2)] as f32, m[(2, 2)] as f32),
    )
}

/// The inertia about (or mass along) `joint`'s axis of all links below it,
/// from the mass properties the physics uses (a placeholder mass for links
/// without).
fn driven_inertia(
    model: &RobotModel,
    inertials: &[Option<Inertial>],
    poses: &LinkPoses,
    joint: JointId,
) -> f64 {
    let j = model.joint(joint);
    let world_from_joint = poses.world_from(j.parent) * j.parent_from_joint;
    let axis = world_from_joint.rotation * j.axis.into_inner();
    let origin = Point3::from(world_from_joint.translation.vector);
    let mut below = vec![j.child];
    let mut total = 0.0;
    while let Some(link) = below.pop() {
        let inertial = inertials[link.0].unwrap_or(Inertial {
            mass_kg: PLACEHOLDER_MASS_KG,
            ..model.link(link).inertial
        });
        let mass = inertial.mass_kg;
        let world_from_com = poses.world_from(link) * inertial.link_from_com;
        total += match j.kind {
            JointKind::Prismatic => mass,
            _ => {
                let r = Point3::from(world_from_com.translation.vector) - origin;
                let off_axis = r - axis * axis.dot(&r);
                let about_axis =
                    axis.dot(&(rotate_inertia(&world_from_com.rotation, &inertial.inertia) * axis));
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
