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

mod build;
mod convert;

use nalgebra::DVector;
use rapier3d::prelude::*;
use thiserror::Error;

use crate::geometry::Pose;
use crate::robot::{LinkId, RobotError, RobotModel};

pub use build::MotorGains;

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
    /// Rapier's solver iterations per step. The arm's joints are reduced
    /// coordinates, so the solver only handles limits, motors and contacts:
    /// 2 (Rapier's default is 4) keeps the tracking the tests require and
    /// halves the step time.
    pub solver_iterations: usize,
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
            solver_iterations: 2,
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
    /// the next command.
    pub fn command_velocities(&mut self, velocities: &[f64]) {
        for (motor, &velocity) in self.motors.iter_mut().zip(velocities) {
            motor.commanded_velocity = velocity;
        }
    }

    /// Advances the world by one step: integrates each reference from its
    /// commanded velocity, sets the motors, steps Rapier.
    pub fn step(&mut self) {
        let dt = self.params.dt_s;
        for index in 0..self.motors.len() {
            let measured = coordinate(&self.world, &self.motors[index]);
            let motor = &mut self.motors[index];
            let next = motor.reference + motor.commanded_velocity * dt;
            let clamped = next.clamp(motor.lower, motor.upper);
            motor.velocity = if clamped == next {
                motor.commanded_velocity
            } else {
                0.0
            };
            motor.reference = clamped;
            drive(&mut self.world, motor, measured, dt);
        }
        for index in 0..self.mimics.len() {
            let measured = coordinate(&self.world, &self.mimics[index].motor);
            let leader = &self.motors[self.mimics[index].leader];
            let (reference, velocity) = (leader.reference, leader.velocity);
            let mimic = &mut self.mimics[index];
            mimic.motor.reference = reference * mimic.multiplier + mimic.offset;
            mimic.motor.velocity = velocity * mimic.multiplier;
            drive(&mut self.world, &mut mimic.motor, measured, dt);
        }
        self.world.step();
        self.steps += 1;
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

/// The joint coordinate a motor drives, as Rapier measures it.
fn coordinate(world: &PhysicsWorld, motor: &MotorJoint) -> f64 {
    world
        .multibody_joints
        .get(motor.handle)
        .and_then(|(multibody, link)| multibody.link(link))
        .map_or(0.0, |link| {
            f64::from(link.joint().coords()[motor.coordinate])
        })
}

/// Updates the integral term from the tracking error and sets the motor:
/// target q_ref + integral, velocity the reference's.
fn drive(world: &mut PhysicsWorld, motor: &mut MotorJoint, measured: f64, dt: f64) {
    motor.integral += motor.gains.integral_rate * (motor.reference - measured) * dt;
    if let Some((multibody, link)) = world.multibody_joints.get_mut(motor.handle)
        && let Some(link) = multibody.link_mut(link)
    {
        link.joint.data.set_motor(
            motor.axis,
            (motor.reference + motor.integral) as Real,
            motor.velocity as Real,
            motor.gains.stiffness as Real,
            motor.gains.damping as Real,
        );
    }
}
