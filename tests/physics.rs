//! The physics area: the Rapier multibody against the kinematics, joint
//! motors tracking commanded velocities under gravity, Cartesian twists
//! through the resolution stage.

mod common;

use nalgebra::{Point3, Vector3, Vector6};
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use servocell::geometry::Pose;
use servocell::physics::{ArmSimulation, PhysicsParams};
use servocell::robot::resolve::{ResolveParams, ResolveStatus, ServoPoint, resolve_twist};
use servocell::robot::{RobotModel, load_urdf};

use common::{random_configuration, robot_data_dir, shipped_arm};

fn assert_poses_match(model: &RobotModel, sim: &ArmSimulation, q: &[f64], what: &str) {
    let expected = model.forward_kinematics(q, &Pose::identity()).unwrap();
    for (index, link) in model.links.iter().enumerate() {
        let kinematic = expected.world_from_link[index];
        let simulated = sim.link_pose(servocell::robot::LinkId(index));
        let position_error = (kinematic.translation.vector - simulated.translation.vector).norm();
        let angle_error = kinematic.rotation.angle_to(&simulated.rotation);
        assert!(
            position_error < 1e-4 && angle_error < 1e-3,
            "{what}: link {} off by {position_error} m and {angle_error} rad",
            link.name
        );
    }
}

#[test]
fn rapier_link_poses_match_forward_kinematics() {
    let mut rng = Pcg64Mcg::seed_from_u64(5);
    let panda =
        load_urdf(&robot_data_dir("pybullet_data").join("franka_panda/panda.urdf")).unwrap();
    let iiwa = load_urdf(&robot_data_dir("pybullet_data").join("kuka_iiwa/model.urdf")).unwrap();
    for model in [shipped_arm(), panda, iiwa] {
        for _ in 0..5 {
            let q = random_configuration(&model, &mut rng, 0.1);
            let mut sim =
                ArmSimulation::new(&model, &Pose::identity(), &q, PhysicsParams::default())
                    .unwrap();
            let measured: Vec<f64> = sim.joint_positions().iter().copied().collect();
            for (a, b) in measured.iter().zip(&q) {
                assert!(
                    (a - b).abs() < 1e-5,
                    "{}: joint read back {a}, set {b}",
                    model.name
                );
            }
            assert_poses_match(&model, &sim, &q, &format!("{} at start", model.name));
            // After holding for a second the bodies still follow the joints
            // (mimic fingers included, once their integral term has settled).
            for _ in 0..1000 {
                sim.step();
            }
            let measured: Vec<f64> = sim.joint_positions().iter().copied().collect();
            assert_poses_match(
                &model,
                &sim,
                &measured,
                &format!("{} after 1 s", model.name),
            );
        }
    }
}

#[test]
fn motor_gains_follow_the_inertia_they_drive() {
    let arm = shipped_arm();
    let sim =
        ArmSimulation::new(&arm, &Pose::identity(), &[0.0; 6], PhysicsParams::default()).unwrap();
    let gains = sim.motor_gains();
    // The shoulder lift moves most of the arm's mass far from its axis; the
    // last wrist joint moves a small tool about its own axis.
    assert!(gains[1].driven_inertia > 1.0, "{:?}", gains[1]);
    assert!(gains[5].driven_inertia < 0.01, "{:?}", gains[5]);
    let omega = 2.0 * std::f64::consts::PI * PhysicsParams::default().motor_bandwidth_hz;
    for g in &gains {
        assert!((g.stiffness - g.driven_inertia * omega * omega).abs() < 1e-9 * g.stiffness);
    }
}

#[test]
fn commanded_joint_velocities_are_tracked_under_gravity() {
    let arm = shipped_arm();
    let q0 = [0.2, 0.6, 0.9, 0.1, 0.7, 0.0];
    let mut sim =
        ArmSimulation::new(&arm, &Pose::identity(), &q0, PhysicsParams::default()).unwrap();
    let mut worst_position: f64 = 0.0;
    let mut worst_velocity: f64 = 0.0;
    let mut integrated = q0;
    for step in 0..4000 {
        let t = step as f64 * sim.dt_s();
        let velocities: Vec<f64> = (0..6).map(|j| 0.3 * (2.0 * t + j as f64).sin()).collect();
        sim.command_velocities(&velocities);
        sim.step();
        for j in 0..6 {
            integrated[j] += velocities[j] * sim.dt_s();
        }
        if t > 0.5 {
            let measured = sim.joint_positions();
            let rates = sim.joint_velocities();
            for j in 0..6 {
                worst_position = worst_position.max((measured[j] - integrated[j]).abs());
                worst_velocity = worst_velocity.max((rates[j] - velocities[j]).abs());
            }
        }
    }
    // Stated accuracy: within 2 mrad of the integrated command and 0.05
    // rad/s of the commanded rate, at 0.3 rad/s sinusoids for 4 s.
    assert!(worst_position < 2e-3, "position error {worst_position} rad");
    assert!(
        worst_velocity < 0.05,
        "velocity error {worst_velocity} rad/s"
    );
}

#[test]
fn a_held_pose_does_not_sag() {
    let arm = shipped_arm();
    // Stretched out horizontally: the largest gravity torque on the shoulder.
    let q0 = [0.0, 1.4, 0.1, 0.0, 0.0, 0.0];
    let mut sim =
        ArmSimulation::new(&arm, &Pose::identity(), &q0, PhysicsParams::default()).unwrap();
    let marker = arm.link_id("gripper_marker").unwrap();
    let start = sim.link_pose(marker).translation.vector;
    sim.command_velocities(&[0.0; 6]);
    for _ in 0..1000 {
        sim.step();
    }
    let mut worst: f64 = 0.0;
    for _ in 0..9000 {
        sim.step();
        let q = sim.joint_positions();
        for j in 0..6 {
            worst = worst.max((q[j] - q0[j]).abs());
        }
    }
    let drift = (sim.link_pose(marker).translation.vector - start).norm();
    assert!(worst < 1e-3, "joint sag {worst} rad between 1 s and 10 s");
    assert!(drift < 1e-3, "the marker moved {drift} m in 10 s");
}

#[test]
fn a_displaced_and_tilted_base_is_honoured_with_gravity_along_world_z() {
    // The base 1 m away, yawed and rolled: the links must come back in the
    // world frame, and gravity must act along world −z, not the base's.
    let arm = shipped_arm();
    let world_from_base = servocell::geometry::pose_from_parts(
        nalgebra::Rotation3::from_euler_angles(0.3, 0.0, 0.8),
        Point3::new(0.4, 1.0, 0.2),
    );
    let q0 = [0.3, 0.9, 0.4, 0.0, 0.5, 0.0];
    let sim = ArmSimulation::new(&arm, &world_from_base, &q0, PhysicsParams::default()).unwrap();
    let expected = arm.forward_kinematics(&q0, &world_from_base).unwrap();
    for (index, link) in arm.links.iter().enumerate() {
        let simulated = sim.link_pose(servocell::robot::LinkId(index));
        let error = (expected.world_from_link[index].translation.vector
            - simulated.translation.vector)
            .norm();
        assert!(error < 1e-5, "link {} off by {error} m", link.name);
    }
    // Gravity along world −z: limp arms on bases that differ by a turn
    // about world z move their joints alike; by a turn about world x, not.
    let limp_joints = |world_from_base: &Pose| {
        let params = PhysicsParams {
            motor_bandwidth_hz: 1e-6,
            motor_integral_rate: 0.0,
            ..PhysicsParams::default()
        };
        let mut limp = ArmSimulation::new(&arm, world_from_base, &q0, params).unwrap();
        for _ in 0..300 {
            limp.step();
        }
        limp.joint_positions()
    };
    let turned = |axis: Vector3<f64>, angle: f64| {
        Pose::from_parts(
            nalgebra::Translation3::identity(),
            nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle),
        ) * world_from_base
    };
    let reference = limp_joints(&world_from_base);
    let yawed = limp_joints(&turned(Vector3::z(), 1.0));
    let rolled = limp_joints(&turned(Vector3::x(), 0.5));
    let moved = (&reference - nalgebra::DVector::from_column_slice(&q0)).amax();
    assert!(moved > 0.01, "the limp arm barely moved ({moved} rad)");
    assert!((&yawed - &reference).amax() < 1e-4, "yaw changed the fall");
    assert!(
        (&rolled - &reference).amax() > 1e-3,
        "roll did not change the fall"
    );
}

fn marker_point(arm: &RobotModel) -> ServoPoint {
    ServoPoint {
        link: arm.link_id("gripper_marker").unwrap(),
        point_in_link: Point3::origin(),
    }
}

/// Runs a Cartesian twist through the resolution stage at 1 kHz for
/// `seconds` and returns the marker's displacement and the statuses seen.
fn drive_twist(
    arm: &RobotModel,
    q0: &[f64],
    twist: &Vector6<f64>,
    seconds: f64,
) -> (Vector3<f64>, Vec<ResolveStatus>) {
    let mut sim = ArmSimulation::new(arm, &Pose::identity(), q0, PhysicsParams::default()).unwrap();
    let point = marker_point(arm);
    let start = sim.link_pose(point.link).translation.vector;
    let mut statuses = Vec::new();
    for _ in 0..(seconds / sim.dt_s()).round() as usize {
        let q: Vec<f64> = sim.joint_positions().iter().copied().collect();
        let command = resolve_twist(
            arm,
            &Pose::identity(),
            &point,
            &q,
            twist,
            &ResolveParams::default(),
        )
        .unwrap();
        statuses.extend(command.statuses.iter().copied());
        sim.command_velocities(command.velocities.as_slice());
        sim.step();
    }
    (
        sim.link_pose(point.link).translation.vector - start,
        statuses,
    )
}

#[test]
fn a_cartesian_twist_moves_the_simulated_tip_with_that_twist() {
    let arm = shipped_arm();
    let q0 = [0.3, 0.5, 1.2, 0.2, -0.9, 0.4];
    let velocity = Vector3::new(0.05, -0.04, 0.03);
    let twist = Vector6::new(velocity.x, velocity.y, velocity.z, 0.0, 0.0, 0.0);
    let (moved, statuses) = drive_twist(&arm, &q0, &twist, 1.0);
    assert!(
        statuses.iter().all(|s| *s == ResolveStatus::NoWarning),
        "{statuses:?}"
    );
    let error = (moved - velocity).norm();
    assert!(
        error < 0.02 * velocity.norm(),
        "moved {moved}, commanded {velocity} for 1 s (error {error} m)"
    );
}

#[test]
fn near_a_singularity_the_motion_is_scaled_and_the_status_says_so() {
    let arm = shipped_arm();
    // Elbow nearly straight; stretching up along the arm heads into the
    // singularity.
    let q0 = [0.0, 0.3, 0.6, 0.0, 0.5, 0.0];
    let up = Vector6::new(0.0, 0.0, 0.05, 0.0, 0.0, 0.0);
    let (moved, statuses) = drive_twist(&arm, &q0, &up, 3.0);
    let slowed = statuses
        .iter()
        .filter(|s| matches!(s, ResolveStatus::DecelerateForApproachingSingularity { .. }))
        .count();
    assert!(slowed > 0, "no slow-down reported: {:?}", statuses.last());
    // It moved less than the 15 cm an unscaled command would have, and it
    // did move before it was stopped.
    assert!(moved.z > 0.01 && moved.z < 0.15 * 0.9, "moved {moved}");
}

#[test]
fn every_real_arm_of_the_test_set_simulates_and_the_shipped_one_has_no_self_contact() {
    let dir = robot_data_dir;
    let files = [
        dir("pybullet_data").join("kuka_iiwa/model.urdf"),
        dir("pybullet_data").join("franka_panda/panda.urdf"),
        dir("pybullet_data").join("xarm/xarm6_robot.urdf"),
        dir("example-robot-data").join("ur_description/urdf/ur5_robot.urdf"),
        dir("example-robot-data").join("xarm_description/urdf/xarm7.urdf"),
    ];
    for file in files {
        let model = load_urdf(&file).unwrap();
        // 0.1 rad or m on every joint, or mid-range where that is outside
        // the joint's limits (the Panda's fingers open to 4 cm).
        let mut q: Vec<f64> = model
            .configuration_joints
            .iter()
            .map(|&id| {
                let limits = model.joint(id).limits;
                if (limits.lower..=limits.upper).contains(&0.1) {
                    0.1
                } else {
                    (limits.lower + limits.upper) / 2.0
                }
            })
            .collect();
        // The Panda's wrist at its ready pose: at 0.1 rad the hull of its
        // hand overlaps link 5's, and its 12 N·m effort limit cannot hold
        // the wrist against that contact.
        if model.name == "panda" {
            q[5] = std::f64::consts::FRAC_PI_2;
        }
        // No floor: at these configurations the UR5 and the xArms would rest
        // on it. PyBullet's xArm 6 has two links whose inertias violate the
        // triangle inequality: the physics refuses it unless asked to repair.
        let params = PhysicsParams {
            floor_height_m: None,
            ..PhysicsParams::default()
        };
        let refused = ArmSimulation::new(&model, &Pose::identity(), &q, params);
        let pybullet_xarm = file.ends_with("xarm/xarm6_robot.urdf");
        assert_eq!(refused.is_err(), pybullet_xarm, "{file:?}");
        let params = PhysicsParams {
            repair_inertia: true,
            ..params
        };
        let mut sim = ArmSimulation::new(&model, &Pose::identity(), &q, params)
            .unwrap_or_else(|e| panic!("{e}"));
        let repaired: Vec<&str> = sim
            .repaired_links()
            .iter()
            .map(|repair| repair.link.as_str())
            .collect();
        let expected: &[&str] = if pybullet_xarm {
            &["link2", "link3"]
        } else {
            &[]
        };
        assert_eq!(repaired, expected, "{file:?}");
        for _ in 0..500 {
            sim.step();
        }
        let measured = sim.joint_positions();
        assert!(measured.iter().all(|v| v.is_finite()), "{file:?}");
        for (a, b) in measured.iter().zip(&q) {
            assert!(
                (a - b).abs() < 5e-3,
                "{file:?}: drifted from {b} to {a} while holding"
            );
        }
    }
    let arm = shipped_arm();
    let mut sim = ArmSimulation::new(
        &arm,
        &Pose::identity(),
        &[0.3, 0.5, 1.2, 0.2, -0.9, 0.4],
        PhysicsParams::default(),
    )
    .unwrap();
    for _ in 0..10 {
        sim.step();
    }
    assert_eq!(sim.self_contacts(), 0);
}
