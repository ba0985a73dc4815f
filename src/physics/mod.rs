//! The Rapier world: the arm as a multibody built from the robot model,
//! joint motors that track commanded joint velocities under gravity, a
//! static floor, stepping, and joint-state and link-pose read-back.
//!
//! Rapier's math is f32 (glam); the rest of servocell is f64 (nalgebra):
//! conversions happen here and nowhere else.
//!
//! **Bodies.** Links joined by fixed joints are merged into one rigid body
//! (their colliders and mass properties combined), so the multibody has one
//! link per movable joint; the root body is fixed in the world.
//! Mass properties come from the URDF, or, for links without `<inertial>`,
//! from their collision shapes at [`PhysicsParams::default_density`]; a link
//! with neither gets a 10 g point mass so the multibody stays well posed.
//!
//! **Motors** (see `../shared/PLATFORM-NOTES.md`). Velocity-only motors sag
//! under gravity; each joint instead tracks a reference q_ref integrated from
//! the commanded velocity (q_ref += q̇_cmd dt, clamped to the limits) with a
//! force-based position + velocity motor, plus an integral term on the
//! tracking error that removes the gravity sag. Gains are derived per joint
//! from the inertia it drives (the subtree's inertia about its axis with the
//! arm stretched, the worst case) for a chosen bandwidth and damping ratio:
//! k = I ω², c = 2 ζ I ω.
//!
//! **Effort limits.** Each motor's force is capped at its joint's URDF
//! effort limit (Rapier's motor `max_force`); the integral term stops
//! accumulating while the motor is saturated, and the target leads the
//! joint by at most 1.25 τ_max / k, a little beyond the error at which the
//! position term alone asks for the limit (anti-windup of both: a lagging
//! joint otherwise overshoots its velocity limit to catch up). Rapier does not
//! write a multibody motor's impulse back, so the effort a motor asks for is
//! computed from its law at the start of each step, in the limit of a heavy
//! link: τ = k (q_target − q) + (c + k dt)(q̇_target − q̇)
//! ([`ArmSimulation::joint_efforts`]); it is saturated when |τ| reaches the
//! limit, and the applied effort is τ clamped to it.
//!
//! **Torque control.** [`ControlMode::Torque`] removes the motors (a Rapier
//! motor with zero gains is a rigid velocity lock, not a free joint) and
//! applies the torques of [`ArmSimulation::apply_joint_torques`], clamped to
//! the effort limits, as equal and opposite couples (forces for prismatic
//! joints) on each joint's child and parent bodies; mimic followers keep a
//! motor that tracks their leader's measured position.
//!
//! **Plausibility.** [`ArmSimulation::new`] refuses what Rapier cannot
//! simulate (see [`crate::robot::InertiaProblem`] and
//! [`PhysicsError`]), or, with [`PhysicsParams::repair_inertia`], replaces an
//! implausible link inertia by that of its collision shapes (or of a 5 cm
//! sphere of its mass) and says so in [`ArmSimulation::repaired_links`].

mod build;
mod collider;
mod convert;
mod inertia;
mod trajectory;

use nalgebra::{DVector, Vector3};
use rapier3d::prelude::*;
use serde::Serialize;
use thiserror::Error;

use crate::geometry::Pose;
use crate::robot::{InertiaProblem, LinkId, RobotError, RobotModel};

pub use build::MotorGains;
pub use inertia::{InertiaRepair, InertiaReplacement};
pub use trajectory::LinkTrajectory;

/// Why the world could not be built.
#[derive(Debug, Error)]
pub enum PhysicsError {
    /// The robot model rejected the request.
    #[error(transparent)]
    Robot(#[from] RobotError),
    /// A collision mesh could not be loaded or has no volume.
    #[error("{file}: collision mesh of link '{link}': {problem}")]
    Mesh {
        /// The mesh file.
        file: String,
        /// The link.
        link: String,
        /// What is wrong.
        problem: String,
    },
    /// Rapier refused a joint (a loop in the tree).
    #[error("joint '{joint}' could not be added to the multibody")]
    Joint {
        /// The joint.
        joint: String,
    },
    /// A link's mass properties cannot be simulated (and repair was not
    /// asked for).
    #[error(
        "{file}: link '{link}' <inertial>: {problem}; the physics cannot simulate it (fix the URDF, or set repair_inertia to replace it by its collision shapes' inertia)"
    )]
    ImplausibleInertia {
        /// The URDF file.
        file: String,
        /// The link.
        link: String,
        /// What is wrong, with the values.
        problem: InertiaProblem,
    },
    /// A collision shape is too large or too small for the f32 physics.
    #[error("{file}: link '{link}' <collision>: {problem}")]
    ImplausibleShape {
        /// The URDF file.
        file: String,
        /// The link.
        link: String,
        /// What is wrong, with the value.
        problem: String,
    },
    /// A parameter or the initial configuration is out of range.
    #[error("physics parameter {name} = {value}: {problem}")]
    Parameter {
        /// The parameter, e.g. `dt_s` or `q0[2]`.
        name: String,
        /// Its value.
        value: f64,
        /// The range it must be in.
        problem: String,
    },
    /// A per-joint vector of the wrong length.
    #[error("expected {expected} joint values for {what}, got {got}")]
    ConfigurationLength {
        /// What the values are for.
        what: &'static str,
        /// How many it takes (the configuration's length).
        expected: usize,
        /// How many were given.
        got: usize,
    },
    /// Joint torques were given while the joints are motor-driven.
    #[error("joint torques are only applied in torque control mode (call set_control_mode)")]
    NotInTorqueMode,
}

/// How the joints are actuated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ControlMode {
    /// Motors track references integrated from commanded joint velocities
    /// ([`ArmSimulation::command_velocities`]).
    Velocity,
    /// Motors off; the joints carry the torques of
    /// [`ArmSimulation::apply_joint_torques`].
    Torque,
}

/// The effort of one joint's actuator over the last step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct JointEffort {
    /// What the motor law (or the torque command) asked for, N·m or N.
    pub requested: f64,
    /// What was applied: `requested` clamped to the limit, N·m or N.
    pub applied: f64,
    /// The URDF effort limit (∞ when it gives none, or when limits are not
    /// enforced), N·m or N.
    pub limit: f64,
    /// Whether the request reached the limit.
    pub saturated: bool,
}

/// Parameters of the simulated world.
#[derive(Clone, Copy, Debug)]
pub struct PhysicsParams {
    /// Time step, s (1 kHz by default).
    pub dt_s: f64,
    /// Gravity, world frame, m/s².
    pub gravity: [f64; 3],
    /// Closed-loop bandwidth of each joint's position motor, Hz.
    pub motor_bandwidth_hz: f64,
    /// Damping ratio of each joint's position motor.
    pub motor_damping_ratio: f64,
    /// Rate of the integral term that removes gravity sag, 1/s (a fraction
    /// of the bandwidth).
    pub motor_integral_rate: f64,
    /// Density of collision shapes for links without `<inertial>`, kg/m³.
    pub default_density: f64,
    /// Height of a static floor (a thick slab whose top is at this z), m;
    /// none when `None`.
    pub floor_height_m: Option<f64>,
    /// Constraint-solver (PGS) iterations per step, in a single substep.
    /// The arm's joints are reduced coordinates, so the solver only handles
    /// limits, motors and contacts. Rapier's own knob of that name is the
    /// number of substeps, each of which recomputes and factorises the
    /// multibody's mass matrix: one substep of 4 iterations tracks a
    /// commanded 0.3 rad/s sinusoid within 0.9 mrad/s at 11.5 µs a step,
    /// where Rapier's 2 substeps gave 5.0 mrad/s at 17.7 µs.
    pub solver_iterations: usize,
    /// Cap each joint's motor force (and applied torque) at its URDF effort
    /// limit.
    pub enforce_effort_limits: bool,
    /// Replace link inertias the physics cannot simulate by those of their
    /// collision shapes (or of a small sphere of their mass) instead of
    /// refusing them; [`ArmSimulation::repaired_links`] lists them.
    pub repair_inertia: bool,
}

impl Default for PhysicsParams {
    fn default() -> Self {
        Self {
            dt_s: 1e-3,
            gravity: [0.0, 0.0, -9.81],
            motor_bandwidth_hz: 15.0,
            motor_damping_ratio: 1.0,
            motor_integral_rate: 10.0,
            default_density: 1000.0,
            floor_height_m: Some(0.0),
            solver_iterations: 4,
            enforce_effort_limits: true,
            repair_inertia: false,
        }
    }
}

/// One motorised joint: where it is in the multibody and what it tracks.
#[derive(Clone, Debug)]
struct MotorJoint {
    /// The multibody link it drives.
    handle: MultibodyJointHandle,
    /// Its axis in Rapier's joint frame.
    axis: JointAxis,
    /// Index in Rapier's joint coordinates (3 = angular x, 0 = linear x).
    coordinate: usize,
    /// Position limits, rad or m.
    lower: f64,
    upper: f64,
    /// The reference position, the commanded velocity, and the reference's
    /// velocity (zero where the reference is held at a limit).
    reference: f64,
    commanded_velocity: f64,
    velocity: f64,
    /// Accumulated integral correction of the reference.
    integral: f64,
    gains: MotorGains,
    /// The URDF's velocity limit, rad/s or m/s (∞ when it gives none).
    velocity_limit: f64,
    /// The effort limit applied, N·m or N (∞ when none).
    effort_limit: f64,
    /// The effort over the last step.
    effort: JointEffort,
    /// The torque (or force) commanded in torque mode, N·m or N.
    torque_command: f64,
    /// The bodies of the joint's parent and child links.
    parent_body: RigidBodyHandle,
    child_body: RigidBodyHandle,
    /// The joint axis in the child body's frame.
    axis_in_child: Vector3<f64>,
}

impl MotorJoint {
    /// How far the target may lead the joint: 1.25 τ_max / k (module docs;
    /// a quarter beyond the error at which the position term alone asks for
    /// the limit, so that a joint held back, by a load or a contact, reads
    /// as saturated), unbounded without an effort limit.
    fn max_lead(&self) -> f64 {
        let lead = 1.25 * self.effort_limit / self.gains.stiffness;
        if lead.is_nan() { f64::INFINITY } else { lead }
    }
}

/// A mimic joint's motor: it tracks multiplier · q_ref(leader) + offset.
#[derive(Clone, Debug)]
struct MimicMotor {
    leader: usize,
    multiplier: f64,
    offset: f64,
    motor: MotorJoint,
}

/// The arm in a Rapier world, stepped at a fixed rate.
pub struct ArmSimulation {
    world: PhysicsWorld,
    /// Where the root (and the simulated world's origin) is in the world.
    world_from_root: Pose,
    /// Per link: the rigid body it belongs to and its frame in that body's.
    link_bodies: Vec<(RigidBodyHandle, Pose)>,
    /// Per configuration index.
    motors: Vec<MotorJoint>,
    /// Mimic followers, driven from their leader's reference.
    mimics: Vec<MimicMotor>,
    params: PhysicsParams,
    steps: u64,
    mode: ControlMode,
    /// The links whose inertia was replaced.
    repairs: Vec<InertiaRepair>,
    /// The links' recent poses, when kept
    /// ([`ArmSimulation::keep_link_history`]).
    history: Option<trajectory::LinkHistory>,
}

/// A copy of the simulation, exact to the bit: the next steps of the copy
/// and of the original are the same. Everything the world holds between
/// steps is copied (bodies, colliders, joints, the contacts and their
/// warm-start impulses, the islands, the broad phase); the pipelines are
/// Rapier's workspace only, so the copy gets fresh ones.
impl Clone for ArmSimulation {
    fn clone(&self) -> Self {
        let world = &self.world;
        Self {
            world: PhysicsWorld {
                gravity: world.gravity,
                integration_parameters: world.integration_parameters,
                physics_pipeline: PhysicsPipeline::new(),
                collision_pipeline: CollisionPipeline::new(),
                islands: world.islands.clone(),
                broad_phase: world.broad_phase.clone(),
                narrow_phase: world.narrow_phase.clone(),
                bodies: world.bodies.clone(),
                colliders: world.colliders.clone(),
                impulse_joints: world.impulse_joints.clone(),
                multibody_joints: world.multibody_joints.clone(),
                soft_bodies: world.soft_bodies.clone(),
                ccd_solver: world.ccd_solver.clone(),
            },
            world_from_root: self.world_from_root,
            link_bodies: self.link_bodies.clone(),
            motors: self.motors.clone(),
            mimics: self.mimics.clone(),
            params: self.params,
            steps: self.steps,
            mode: self.mode,
            repairs: self.repairs.clone(),
            history: self.history.clone(),
        }
    }
}

impl ArmSimulation {
    /// The arm of `model` with its root at `world_from_root`, at
    /// configuration `q0`, at rest.
    pub fn new(
        model: &RobotModel,
        world_from_root: &Pose,
        q0: &[f64],
        params: PhysicsParams,
    ) -> Result<Self, PhysicsError> {
        build::build(model, world_from_root, q0, params)
    }

    /// Sets the commanded joint velocities (configuration order), held until
    /// the next command. The motors hold the URDF's velocity limits
    /// whatever the command: a command that asks a joint for more is scaled
    /// down as a whole (its direction in joint space kept, as the twist
    /// resolution scales), and a command that is not finite stops the
    /// joints.
    pub fn command_velocities(&mut self, velocities: &[f64]) {
        if !velocities.iter().all(|v| v.is_finite()) {
            for motor in &mut self.motors {
                motor.commanded_velocity = 0.0;
            }
            return;
        }
        let over = self
            .motors
            .iter()
            .zip(velocities)
            .map(|(motor, velocity)| velocity.abs() / motor.velocity_limit)
            .fold(0.0, f64::max);
        // Within the limits to rounding: the twist resolution scales to
        // exactly the limit, and its commands pass untouched.
        let scale = if over > 1.0 + 1e-9 { 1.0 / over } else { 1.0 };
        for (motor, &velocity) in self.motors.iter_mut().zip(velocities) {
            motor.commanded_velocity = velocity * scale;
        }
    }

    /// Sets how the joints are actuated. Switching to torque control
    /// removes the motors (torques start at zero); switching back to
    /// velocity control holds the joints where they are.
    pub fn set_control_mode(&mut self, mode: ControlMode) {
        if mode == self.mode {
            return;
        }
        self.mode = mode;
        let positions = self.joint_positions();
        for (motor, &position) in self.motors.iter_mut().zip(positions.iter()) {
            motor.torque_command = 0.0;
            motor.commanded_velocity = 0.0;
            motor.velocity = 0.0;
            motor.reference = position;
            motor.integral = 0.0;
            if mode == ControlMode::Torque {
                disable_motor(&mut self.world, motor);
            }
        }
    }

    /// Puts the arm at `q` moving at `q_dot` (configuration order) at
    /// simulated time `t_s` (rounded to whole steps), as if the world had
    /// been built there: it is rebuilt from `model` at `q` (so the state a
    /// run was built at, set again, continues exactly as a fresh world
    /// would), each motor holds its joint where it is with no command and no
    /// integral, mimic joints move with their leaders, and the control
    /// mode and the link history's window carry on (the history starts
    /// again from the new state).
    pub fn set_joint_state(
        &mut self,
        model: &RobotModel,
        q: &[f64],
        q_dot: &[f64],
        t_s: f64,
    ) -> Result<(), PhysicsError> {
        for (what, values) in [("the joint positions", q), ("the joint velocities", q_dot)] {
            if values.len() != self.motors.len() {
                return Err(PhysicsError::ConfigurationLength {
                    what,
                    expected: self.motors.len(),
                    got: values.len(),
                });
            }
        }
        if !(t_s.is_finite() && t_s >= 0.0) {
            return Err(PhysicsError::Parameter {
                name: "t_s".to_owned(),
                value: t_s,
                problem: "must be finite and at least 0".to_owned(),
            });
        }
        if let Some((i, &rate)) = q_dot.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(PhysicsError::Parameter {
                name: format!("q_dot[{i}]"),
                value: rate,
                problem: "must be finite".to_owned(),
            });
        }
        for (i, (motor, &position)) in self.motors.iter().zip(q).enumerate() {
            if !(motor.lower..=motor.upper).contains(&position) {
                return Err(PhysicsError::Parameter {
                    name: format!("q[{i}]"),
                    value: position,
                    problem: format!(
                        "outside the joint's limits [{}, {}]",
                        motor.lower, motor.upper
                    ),
                });
            }
        }
        let mut rebuilt = build::build(model, &self.world_from_root, q, self.params)?;
        rebuilt.steps = (t_s / self.params.dt_s).round() as u64;
        rebuilt.set_control_mode(self.mode);
        for (motor, &rate) in rebuilt.motors.iter().zip(q_dot) {
            set_joint_rate(&mut rebuilt.world, motor, rate);
        }
        for mimic in &rebuilt.mimics {
            let rate = q_dot[mimic.leader] * mimic.multiplier;
            set_joint_rate(&mut rebuilt.world, &mimic.motor, rate);
        }
        if let Some(history) = &self.history {
            rebuilt.keep_link_history(history.window_s());
        }
        *self = rebuilt;
        Ok(())
    }

    /// How the joints are actuated.
    pub fn control_mode(&self) -> ControlMode {
        self.mode
    }

    /// Sets the joint torques (N·m; N for prismatic joints; configuration
    /// order) applied at every step until the next call, clamped to the
    /// effort limits. Only in [`ControlMode::Torque`].
    pub fn apply_joint_torques(&mut self, torques: &[f64]) -> Result<(), PhysicsError> {
        if self.mode != ControlMode::Torque {
            return Err(PhysicsError::NotInTorqueMode);
        }
        if torques.len() != self.motors.len() {
            return Err(PhysicsError::ConfigurationLength {
                what: "joint torques",
                expected: self.motors.len(),
                got: torques.len(),
            });
        }
        for (motor, &torque) in self.motors.iter_mut().zip(torques) {
            motor.torque_command = torque;
        }
        Ok(())
    }

    /// Advances the world by one step. In velocity control: integrates each
    /// reference from its commanded velocity and sets the motors; in torque
    /// control: applies the joint torques. Then steps Rapier.
    pub fn step(&mut self) {
        let dt = self.params.dt_s;
        match self.mode {
            ControlMode::Velocity => {
                for index in 0..self.motors.len() {
                    let (measured, rate) = joint_state(&self.world, &self.motors[index]);
                    let motor = &mut self.motors[index];
                    // The reference's anti-windup: the target it sets
                    // (with the integral term) leads the joint by at most
                    // [`MotorJoint::max_lead`]. A saturated joint lags, and
                    // a reference left to run ahead would drive it past
                    // its velocity limit to catch up.
                    let lead = motor.max_lead();
                    let held = measured - motor.integral;
                    let next = motor.reference + motor.commanded_velocity * dt;
                    let led = next.clamp(held - lead, held + lead);
                    let clamped = led.clamp(motor.lower, motor.upper);
                    // At a joint limit the reference stops; held back by
                    // its lead it moves on as commanded.
                    motor.velocity = if clamped == led {
                        motor.commanded_velocity
                    } else {
                        0.0
                    };
                    motor.reference = clamped;
                    drive(&mut self.world, motor, measured, rate, dt);
                }
            }
            ControlMode::Torque => self.apply_torques(),
        }
        for index in 0..self.mimics.len() {
            let (measured, rate) = joint_state(&self.world, &self.mimics[index].motor);
            let leader = &self.motors[self.mimics[index].leader];
            let (reference, velocity) = match self.mode {
                ControlMode::Velocity => (leader.reference, leader.velocity),
                ControlMode::Torque => joint_state(&self.world, leader),
            };
            let mimic = &mut self.mimics[index];
            mimic.motor.reference = reference * mimic.multiplier + mimic.offset;
            mimic.motor.velocity = velocity * mimic.multiplier;
            drive(&mut self.world, &mut mimic.motor, measured, rate, dt);
        }
        self.world.step();
        self.steps += 1;
        if self.history.is_some() {
            let (t_s, world_from_link) = (self.time_s(), self.link_poses());
            if let Some(history) = &mut self.history {
                history.record(t_s, world_from_link);
            }
        }
    }

    /// Keeps every link's pose after each step of the last `window_s`
    /// (from now on, starting with the present), for
    /// [`ArmSimulation::recent_links`]; a window of 0 keeps nothing. A
    /// camera integrating its exposure renders from it.
    pub fn keep_link_history(&mut self, window_s: f64) {
        self.history = (window_s > 0.0).then(|| {
            let mut history = trajectory::LinkHistory::new(window_s);
            history.record(self.time_s(), self.link_poses());
            history
        });
    }

    /// The links' poses over the window kept by
    /// [`ArmSimulation::keep_link_history`], up to now (empty when none is
    /// kept).
    pub fn recent_links(&self) -> LinkTrajectory {
        self.history
            .as_ref()
            .map(trajectory::LinkHistory::trajectory)
            .unwrap_or_default()
    }

    /// Torque control: each joint's torque as a couple on its child and
    /// parent bodies (a force pair at the child's centre of mass for a
    /// prismatic joint), replacing last step's.
    fn apply_torques(&mut self) {
        for motor in &self.motors {
            for handle in [motor.parent_body, motor.child_body] {
                if let Some(body) = self.world.bodies.get_mut(handle) {
                    body.reset_forces(false);
                    body.reset_torques(false);
                }
            }
        }
        for motor in &mut self.motors {
            let applied = motor
                .torque_command
                .clamp(-motor.effort_limit, motor.effort_limit);
            motor.effort = JointEffort {
                requested: motor.torque_command,
                applied,
                limit: motor.effort_limit,
                saturated: motor.torque_command.abs() >= motor.effort_limit,
            };
            let child = &self.world.bodies[motor.child_body];
            let axis_world =
                convert::pose_from_rapier(child.position()).rotation * motor.axis_in_child;
            let effort = convert::vector_to_rapier(&(axis_world * applied));
            let child_com = child.center_of_mass();
            let linear = motor.axis == JointAxis::LinX;
            for (handle, sign) in [(motor.child_body, 1.0), (motor.parent_body, -1.0)] {
                let body = &mut self.world.bodies[handle];
                if linear {
                    body.add_force_at_point(effort * sign, child_com, false);
                } else {
                    body.add_torque(effort * sign, false);
                }
            }
        }
    }

    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        self.steps as f64 * self.params.dt_s
    }

    /// The time step, s.
    pub fn dt_s(&self) -> f64 {
        self.params.dt_s
    }

    /// Measured joint positions (configuration order), rad or m.
    pub fn joint_positions(&self) -> DVector<f64> {
        DVector::from_iterator(
            self.motors.len(),
            self.motors
                .iter()
                .map(|motor| coordinate(&self.world, motor)),
        )
    }

    /// Measured joint velocities (configuration order), rad/s or m/s.
    pub fn joint_velocities(&self) -> DVector<f64> {
        DVector::from_iterator(
            self.motors.len(),
            self.motors.iter().map(|motor| {
                let (multibody, link) = self
                    .world
                    .multibody_joints
                    .get(motor.handle)
                    .expect("motor joints stay in the world");
                let link = multibody
                    .link(link)
                    .expect("motor links stay in the multibody");
                f64::from(multibody.joint_velocity(link)[0])
            }),
        )
    }

    /// The reference each joint's motor tracks (configuration order).
    pub fn joint_references(&self) -> DVector<f64> {
        DVector::from_iterator(
            self.motors.len(),
            self.motors.iter().map(|motor| motor.reference),
        )
    }

    /// `world_from_link` of every link of the model, from the simulated
    /// bodies.
    pub fn link_poses(&self) -> Vec<Pose> {
        self.link_bodies
            .iter()
            .map(|(handle, body_from_link)| {
                let body = &self.world.bodies[*handle];
                self.world_from_root * convert::pose_from_rapier(body.position()) * body_from_link
            })
            .collect()
    }

    /// `world_from_link` of one link.
    pub fn link_pose(&self, link: LinkId) -> Pose {
        let (handle, body_from_link) = &self.link_bodies[link.0];
        self.world_from_root
            * convert::pose_from_rapier(self.world.bodies[*handle].position())
            * body_from_link
    }

    /// The effort of each joint's actuator over the last step
    /// (configuration order; zero before the first step).
    pub fn joint_efforts(&self) -> Vec<JointEffort> {
        self.motors.iter().map(|motor| motor.effort).collect()
    }

    /// The configuration indices of the joints whose actuator was saturated
    /// at its effort limit during the last step.
    pub fn saturated_joints(&self) -> Vec<usize> {
        (0..self.motors.len())
            .filter(|&index| self.motors[index].effort.saturated)
            .collect()
    }

    /// The links whose implausible inertia was replaced
    /// ([`PhysicsParams::repair_inertia`]), in link order.
    pub fn repaired_links(&self) -> &[InertiaRepair] {
        &self.repairs
    }

    /// The gains of each joint's motor (configuration order).
    pub fn motor_gains(&self) -> Vec<MotorGains> {
        self.motors.iter().map(|motor| motor.gains).collect()
    }

    /// The number of arm-arm contact pairs currently touching.
    pub fn self_contacts(&self) -> usize {
        let arm: std::collections::HashSet<RigidBodyHandle> =
            self.link_bodies.iter().map(|(handle, _)| *handle).collect();
        self.world
            .narrow_phase
            .contact_pairs()
            .filter(|pair| pair.has_any_active_contact())
            .filter(|pair| {
                let body = |collider| self.world.colliders.get(collider).and_then(|c: &Collider| c.parent());
                matches!((body(pair.collider1), body(pair.collider2)), (Some(a), Some(b)) if arm.contains(&a) && arm.contains(&b))
            })
            .count()
    }
}

/// The joint coordinate a motor drives and its rate, as Rapier measures
/// them.
fn joint_state(world: &PhysicsWorld, motor: &MotorJoint) -> (f64, f64) {
    world
        .multibody_joints
        .get(motor.handle)
        .and_then(|(multibody, link)| Some((multibody, multibody.link(link)?)))
        .map_or((0.0, 0.0), |(multibody, link)| {
            (
                f64::from(link.joint().coords()[motor.coordinate]),
                f64::from(multibody.joint_velocity(link)[0]),
            )
        })
}

/// Sets the rate of the joint a motor drives, in the multibody's
/// generalised velocities (where [`joint_state`] reads it).
fn set_joint_rate(world: &mut PhysicsWorld, motor: &MotorJoint, rate: f64) {
    let (multibody, link) = world
        .multibody_joints
        .get_mut(motor.handle)
        .expect("motor joints stay in the world");
    let first = multibody
        .link(link)
        .expect("motor links stay in the multibody")
        .assembly_id();
    multibody.generalized_velocity_mut()[first] = rate as Real;
}

/// The joint coordinate a motor drives, as Rapier measures it.
fn coordinate(world: &PhysicsWorld, motor: &MotorJoint) -> f64 {
    joint_state(world, motor).0
}

/// Sets the motor to target q_ref + integral at the reference's velocity,
/// records the effort its law asks for (module docs), and updates the
/// integral term from the tracking error unless the motor is saturated.
fn drive(world: &mut PhysicsWorld, motor: &mut MotorJoint, measured: f64, rate: f64, dt: f64) {
    let integral = motor.integral + motor.gains.integral_rate * (motor.reference - measured) * dt;
    let MotorGains {
        stiffness, damping, ..
    } = motor.gains;
    let requested = stiffness * (motor.reference + integral - measured)
        + (damping + stiffness * dt) * (motor.velocity - rate);
    let saturated = requested.abs() >= motor.effort_limit;
    motor.effort = JointEffort {
        requested,
        applied: requested.clamp(-motor.effort_limit, motor.effort_limit),
        limit: motor.effort_limit,
        saturated,
    };
    if !saturated {
        motor.integral = integral;
    }
    if let Some((multibody, link)) = world.multibody_joints.get_mut(motor.handle)
        && let Some(link) = multibody.link_mut(link)
    {
        link.joint.data.set_motor(
            motor.axis,
            (motor.reference + motor.integral) as Real,
            motor.velocity as Real,
            stiffness as Real,
            damping as Real,
        );
    }
}

/// Removes a joint's motor: the joint is free (up to its limits).
fn disable_motor(world: &mut PhysicsWorld, motor: &MotorJoint) {
    if let Some((multibody, link)) = world.multibody_joints.get_mut(motor.handle)
        && let Some(link) = multibody.link_mut(link)
    {
        link.joint.data.motor_axes.remove(motor.axis.into());
    }
}
