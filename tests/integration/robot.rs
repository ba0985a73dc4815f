//! The robot area: URDF loading and validation, forward kinematics against
//! finite differences and against PyBullet, twist resolution.

use std::path::Path;

use nalgebra::{DMatrix, Point3, UnitQuaternion, Vector3, Vector6};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use servocell::geometry::Pose;
use servocell::robot::resolve::{ResolveParams, ResolveStatus, ServoPoint, resolve_twist};
use servocell::robot::{MeshSearchPath, RobotModel, load_urdf, parse_urdf};

use crate::common::{random_configuration, robot_data_dir, shipped_arm};

/// Central differences of the position and orientation of `point_in_link`
/// fixed in `link`, as a 6 × dof matrix (v, ω).
fn numeric_jacobian(
    model: &RobotModel,
    q: &[f64],
    link: servocell::robot::LinkId,
    point_in_link: &Point3<f64>,
) -> DMatrix<f64> {
    let h = 1e-6;
    let base = Pose::identity();
    let mut jacobian = DMatrix::zeros(6, q.len());
    for column in 0..q.len() {
        let mut plus = q.to_vec();
        let mut minus = q.to_vec();
        plus[column] += h;
        minus[column] -= h;
        let pose_plus = *model
            .forward_kinematics(&plus, &base)
            .unwrap()
            .world_from(link);
        let pose_minus = *model
            .forward_kinematics(&minus, &base)
            .unwrap()
            .world_from(link);
        let velocity = (pose_plus * point_in_link - pose_minus * point_in_link) / (2.0 * h);
        let rotation = pose_plus.rotation * pose_minus.rotation.inverse();
        let angular = rotation.scaled_axis() / (2.0 * h);
        for row in 0..3 {
            jacobian[(row, column)] = velocity[row];
            jacobian[(row + 3, column)] = angular[row];
        }
    }
    jacobian
}

#[test]
fn the_shipped_arm_loads_with_its_tool_marker_and_camera_mount() {
    let arm = shipped_arm();
    assert_eq!(arm.dof(), 6);
    let names: Vec<&str> = arm
        .configuration_joints
        .iter()
        .map(|&j| arm.joint(j).name.as_str())
        .collect();
    assert_eq!(
        names,
        [
            "shoulder_pan",
            "shoulder_lift",
            "elbow",
            "wrist_1",
            "wrist_2",
            "wrist_3"
        ]
    );
    for link in ["tool_flange", "gripper_marker", "camera_mount"] {
        arm.link_id(link).unwrap();
    }
    assert_eq!(arm.link(arm.deepest_link()).name, "gripper_marker");
    let total_mass: f64 = arm.links.iter().map(|link| link.inertial.mass_kg).sum();
    assert!((total_mass - 18.55).abs() < 1e-9, "{total_mass}");
    for &joint in &arm.configuration_joints {
        let limits = arm.joint(joint).limits;
        assert!(limits.is_bounded() && limits.velocity.is_finite() && limits.effort.is_finite());
    }
    // Straight up at q = 0: the marker is above the base at the sum of the
    // link offsets.
    let poses = arm
        .forward_kinematics(&[0.0; 6], &Pose::identity())
        .unwrap();
    let marker = poses
        .world_from(arm.link_id("gripper_marker").unwrap())
        .translation
        .vector;
    assert!(
        (marker
            - Vector3::new(
                0.0,
                0.0,
                0.10 + 0.16 + 0.45 + 0.40 + 0.12 + 0.06 + 0.03 + 0.11
            ))
        .norm()
            < 1e-12
    );
}

#[test]
fn jacobians_match_finite_differences() {
    let panda =
        load_urdf(&robot_data_dir("pybullet_data").join("franka_panda/panda.urdf")).unwrap();
    let mut rng = Pcg64Mcg::seed_from_u64(3);
    for model in [shipped_arm(), panda] {
        let tip = model.deepest_link();
        let point_in_link = Point3::new(0.03, -0.02, 0.05);
        for _ in 0..20 {
            let q = random_configuration(&model, &mut rng, 0.0);
            let poses = model.forward_kinematics(&q, &Pose::identity()).unwrap();
            let point_in_world = poses.world_from(tip) * point_in_link;
            let analytic = model.jacobian(&poses, tip, &point_in_world);
            let numeric = numeric_jacobian(&model, &q, tip, &point_in_link);
            let error = (&analytic - &numeric).abs().max();
            assert!(
                error < 1e-7,
                "{}: Jacobian off by {error}\n{analytic}\n{numeric}",
                model.name
            );
        }
    }
}

#[test]
fn forward_kinematics_agrees_with_pybullet_on_real_arms() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/pybullet_fk.json");
    let data: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let robots = data["robots"].as_array().unwrap();
    assert_eq!(robots.len(), 5);
    for robot in robots {
        let file = robot_data_dir(robot["package"].as_str().unwrap())
            .join(robot["urdf"].as_str().unwrap());
        let model = load_urdf(&file).unwrap_or_else(|e| panic!("{e}"));
        for sample in robot["samples"].as_array().unwrap() {
            let joints = sample["joints"].as_object().unwrap();
            assert_eq!(joints.len(), model.dof(), "{}", robot["name"]);
            let q: Vec<f64> = model
                .configuration_joints
                .iter()
                .map(|&id| joints[&model.joint(id).name].as_f64().unwrap())
                .collect();
            let poses = model.forward_kinematics(&q, &Pose::identity()).unwrap();
            for (link_name, expected) in sample["links"].as_object().unwrap() {
                let link = model.link_id(link_name).unwrap();
                let pose = poses.world_from(link);
                let p: Vec<f64> = expected["position"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect();
                let r: Vec<f64> = expected["quaternion_xyzw"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect();
                let position_error =
                    (pose.translation.vector - Vector3::new(p[0], p[1], p[2])).norm();
                let expected_rotation = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                    r[3], r[0], r[1], r[2],
                ));
                let angle_error = pose.rotation.angle_to(&expected_rotation);
                assert!(
                    position_error < 1e-5 && angle_error < 1e-5,
                    "{} link {link_name}: position off by {position_error} m, orientation by {angle_error} rad",
                    robot["name"]
                );
            }
        }
    }
}

#[test]
fn real_world_urdfs_load_with_their_meshes_mimics_and_fixed_joints() {
    let pybullet = robot_data_dir("pybullet_data");
    let erd = robot_data_dir("example-robot-data");
    let cases = [
        (pybullet.join("kuka_iiwa/model.urdf"), 7),
        (pybullet.join("franka_panda/panda.urdf"), 8),
        (pybullet.join("xarm/xarm6_robot.urdf"), 6),
        (erd.join("ur_description/urdf/ur5_robot.urdf"), 6),
        (erd.join("xarm_description/urdf/xarm7.urdf"), 7),
    ];
    let mut extensions = std::collections::BTreeSet::new();
    for (file, dof) in cases {
        let model = load_urdf(&file).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(model.dof(), dof, "{file:?}");
        for link in &model.links {
            for geometry in link.visuals.iter().chain(&link.collisions) {
                if let servocell::robot::Shape::Mesh { path, .. } = &geometry.shape {
                    assert!(path.is_file(), "{path:?}");
                    extensions.insert(path.extension().unwrap().to_string_lossy().to_lowercase());
                }
            }
        }
    }
    // OBJ, STL and COLLADA meshes are all resolved.
    for extension in ["obj", "stl", "dae"] {
        assert!(extensions.contains(extension), "{extensions:?}");
    }
    let panda = load_urdf(&pybullet.join("franka_panda/panda.urdf")).unwrap();
    let finger = panda
        .joints
        .iter()
        .find(|j| j.name == "panda_finger_joint2")
        .unwrap();
    assert!(finger.mimic.is_some() && finger.configuration_index.is_none());
}

fn parse(text: &str) -> String {
    match parse_urdf(
        text,
        Path::new("/tmp/test.urdf"),
        &MeshSearchPath::default(),
    ) {
        Ok(model) => panic!("accepted a malformed URDF: {}", model.name),
        Err(error) => error.to_string(),
    }
}

const LINK: &str = r#"<link name="a"/><link name="b"/><link name="c"/>"#;

#[test]
fn malformed_urdfs_give_clear_errors() {
    let joint = |name: &str, parent: &str, child: &str| {
        format!(
            r#"<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#
        )
    };
    let robot = |body: String| format!(r#"<robot name="r">{body}</robot>"#);
    let cases = [
        (robot(format!("{LINK}{}{}{}", joint("j1", "a", "b"), joint("j2", "b", "c"), joint("j3", "c", "b"))), vec!["link 'b'", "child of two joints"]),
        (robot(format!("{LINK}{}{}{}", joint("j1", "a", "b"), joint("j2", "b", "c"), joint("j3", "c", "a"))), vec!["cycle"]),
        (robot(format!("{LINK}{}", joint("j1", "nowhere", "b"))), vec!["joint 'j1'", "parent link 'nowhere' does not exist"]),
        (robot(format!(r#"{LINK}{}<joint name="j2" type="revolute"><parent link="b"/><child link="c"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#, joint("j1", "a", "b"))), vec!["joint 'j2'", "no <axis>"]),
        (robot(format!("{LINK}{}", joint("j1", "a", "b"))), vec!["2 root links", "c"]),
        (robot(r#"<link name="a"><visual><geometry><mesh filename="package://nothing/here.stl"/></geometry></visual></link>"#.to_owned()), vec!["link 'a' <visual> <mesh>", "here.stl", "not found"]),
        (robot(r#"<link name="a"><visual><geometry><sphere radius="-1"/></geometry></visual></link>"#.to_owned()), vec!["link 'a'", "radius must be positive"]),
        (robot(format!(r#"{LINK}<joint name="j1" type="floating"><parent link="a"/><child link="b"/></joint>{}"#, joint("j2", "b", "c"))), vec!["joint 'j1'", "not supported"]),
        (robot(format!(r#"{LINK}<joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>{}"#, joint("j2", "b", "c"))), vec!["joint 'j1' <axis>", "no direction"]),
        (robot(format!(r#"{LINK}<joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/><limit lower="1" upper="-1" effort="1" velocity="1"/></joint>{}"#, joint("j2", "b", "c"))), vec!["joint 'j1' <limit>", "above upper"]),
        ("<robot name=\"r\"><link name=\"a\"".to_owned(), vec!["not a valid URDF"]),
        ("this is not XML at all".to_owned(), vec!["not a valid URDF"]),
    ];
    for (text, expected) in cases {
        let message = parse(&text);
        assert!(message.starts_with("/tmp/test.urdf: "), "{message}");
        for fragment in expected {
            assert!(message.contains(fragment), "'{fragment}' not in: {message}");
        }
    }
    let missing = load_urdf(Path::new("/nonexistent/robot.urdf"))
        .unwrap_err()
        .to_string();
    assert!(
        missing.contains("/nonexistent/robot.urdf") && missing.contains("cannot read"),
        "{missing}"
    );
}

fn marker_point(arm: &RobotModel) -> ServoPoint {
    ServoPoint {
        link: arm.link_id("gripper_marker").unwrap(),
        point_in_link: Point3::origin(),
    }
}

#[test]
fn a_twist_is_resolved_exactly_away_from_singularities() {
    let arm = shipped_arm();
    let point = marker_point(&arm);
    let q = [0.3, 0.5, 1.2, 0.2, -0.9, 0.4];
    let twist = Vector6::new(0.05, -0.02, 0.03, 0.1, 0.0, -0.05);
    let command = resolve_twist(
        &arm,
        &Pose::identity(),
        &point,
        &q,
        &twist,
        &ResolveParams::default(),
    )
    .unwrap();
    assert_eq!(command.statuses, [ResolveStatus::NoWarning]);
    let jacobian = point.jacobian(&arm, &Pose::identity(), &q).unwrap();
    let achieved = &jacobian * &command.velocities;
    assert!((achieved - nalgebra::DVector::from_column_slice(twist.as_slice())).norm() < 1e-5);
}

#[test]
fn a_redundant_arm_leaves_its_null_space_at_rest() {
    let iiwa = load_urdf(&robot_data_dir("pybullet_data").join("kuka_iiwa/model.urdf")).unwrap();
    let point = ServoPoint {
        link: iiwa.deepest_link(),
        point_in_link: Point3::new(0.0, 0.0, 0.05),
    };
    let q = [0.2, 0.6, -0.3, -1.2, 0.4, 0.8, 0.1];
    let twist = Vector6::new(0.02, 0.03, -0.01, 0.0, 0.05, 0.02);
    let command = resolve_twist(
        &iiwa,
        &Pose::identity(),
        &point,
        &q,
        &twist,
        &ResolveParams::default(),
    )
    .unwrap();
    let jacobian = point.jacobian(&iiwa, &Pose::identity(), &q).unwrap();
    assert!(
        (&jacobian * &command.velocities - nalgebra::DVector::from_column_slice(twist.as_slice()))
            .norm()
            < 1e-5
    );
    // Minimum norm: no component along the null space of J.
    let eigen = (jacobian.transpose() * &jacobian).symmetric_eigen();
    let null_index = eigen.eigenvalues.imin();
    let null_direction = eigen.eigenvectors.column(null_index).into_owned();
    assert!(eigen.eigenvalues[null_index].abs() < 1e-12);
    assert!(null_direction.dot(&command.velocities).abs() < 1e-6 * command.velocities.norm());
}

#[test]
fn singularities_slow_then_halt_and_say_so() {
    let arm = shipped_arm();
    let point = marker_point(&arm);
    let params = ResolveParams::default();
    // The elbow almost straight: stretching further (up, along the arm)
    // heads into the singularity.
    let up = Vector6::new(0.0, 0.0, 0.05, 0.0, 0.0, 0.0);
    let statuses_at = |elbow: f64, twist: &Vector6<f64>| {
        let q = [0.0, 0.3, elbow, 0.0, 0.5, 0.0];
        resolve_twist(&arm, &Pose::identity(), &point, &q, twist, &params).unwrap()
    };
    let far = statuses_at(1.2, &up);
    assert_eq!(
        far.statuses,
        [ResolveStatus::NoWarning],
        "cond {}",
        far.condition_number
    );
    let mut saw_slowdown = false;
    let mut saw_halt = false;
    for step in 0..200 {
        let elbow = 0.6 * (1.0 - f64::from(step) / 200.0);
        let command = statuses_at(elbow, &up);
        for status in &command.statuses {
            match status {
                ResolveStatus::DecelerateForApproachingSingularity { scale, .. } => {
                    assert!(*scale > 0.0 && *scale < 1.0);
                    saw_slowdown = true;
                }
                ResolveStatus::HaltForSingularity { .. } => {
                    assert!(command.velocities.iter().all(|v| *v == 0.0));
                    saw_halt = true;
                }
                _ => {}
            }
        }
    }
    assert!(saw_slowdown && saw_halt);
    // Moving away from the singularity (pulling the tool back down) is not
    // slowed, even where the condition number is high.
    let down = -up;
    let near = statuses_at(0.05, &down);
    assert!(
        near.condition_number > params.singularity_slowdown,
        "{}",
        near.condition_number
    );
    assert!(!near.halted(), "{:?}", near.statuses);
}

#[test]
fn joint_and_velocity_limits_are_enforced_with_a_status() {
    let arm = shipped_arm();
    let point = marker_point(&arm);
    let params = ResolveParams::default();
    let pan_limit = arm.joint(arm.configuration_joints[0]).limits.upper;
    let q = [pan_limit - 0.01, 0.5, 1.2, 0.2, -0.9, 0.4];
    // The twist the pan joint alone would make pushes it past its limit.
    let jacobian = point.jacobian(&arm, &Pose::identity(), &q).unwrap();
    let spin = Vector6::from_iterator(jacobian.column(0).iter().map(|v| v * 0.2));
    let command = resolve_twist(&arm, &Pose::identity(), &point, &q, &spin, &params).unwrap();
    assert_eq!(
        command.statuses,
        [ResolveStatus::HaltForJointLimit { joint: 0 }]
    );
    assert!(command.halted());
    let back = resolve_twist(&arm, &Pose::identity(), &point, &q, &(-spin), &params).unwrap();
    assert!(!back.halted());
    // A fast twist is scaled so no joint exceeds its limit, direction kept.
    let q = [0.3, 0.5, 1.2, 0.2, -0.9, 0.4];
    let fast = Vector6::new(3.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let command = resolve_twist(&arm, &Pose::identity(), &point, &q, &fast, &params).unwrap();
    let Some(ResolveStatus::ScaledForVelocityLimit { joint, scale }) =
        command.statuses.last().copied()
    else {
        panic!("{:?}", command.statuses);
    };
    let limit = arm.joint(arm.configuration_joints[joint]).limits.velocity;
    assert!((command.velocities[joint].abs() - limit).abs() < 1e-9 && scale < 1.0);
    for (index, &id) in arm.configuration_joints.iter().enumerate() {
        assert!(command.velocities[index].abs() <= arm.joint(id).limits.velocity + 1e-12);
    }
}

/// The stereo cell of the default scenario is Kim's Section V scaled by 0.4
/// so the arm can reach it: baseline 0.4 m, target 1.0 m in front of it,
/// starts within 0.4 m (the kinematic results are scale-free). The target
/// sits at (0, 0.55, 0.5) and the arm's base at (0, 1.05, 0), behind it as
/// the cameras see it: relative to the base the target is at (0, −0.5, 0.5).
const SCALED_TARGET: [f64; 3] = [0.0, -0.5, 0.5];
const SCALED_RADIUS_M: f64 = 0.4;

#[test]
fn the_shipped_arm_reaches_the_scaled_stereo_workspace() {
    let arm = shipped_arm();
    let point = marker_point(&arm);
    let target = Point3::from(SCALED_TARGET);
    let mut rng = Pcg64Mcg::seed_from_u64(17);
    let mut reached = 0;
    let trials = 200;
    for _ in 0..trials {
        let goal = loop {
            let offset = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            if offset.norm() <= 1.0 {
                break target + offset * SCALED_RADIUS_M;
            }
        };
        // Position-only damped least squares from a bent home pose, within
        // the joint limits (the orientation is free: the task is 3-DOF).
        let mut q = vec![0.0, 0.4, 1.2, 0.0, 0.8, 0.0];
        for _ in 0..300 {
            let poses = arm.forward_kinematics(&q, &Pose::identity()).unwrap();
            let at = poses.world_from(point.link) * point.point_in_link;
            let error = goal - at;
            if error.norm() < 1e-3 {
                break;
            }
            let jacobian = arm
                .jacobian(&poses, point.link, &at)
                .rows(0, 3)
                .into_owned();
            let damped =
                &jacobian * jacobian.transpose() + nalgebra::DMatrix::identity(3, 3) * 1e-4;
            let step = jacobian.transpose()
                * damped.try_inverse().unwrap()
                * nalgebra::DVector::from_column_slice(error.as_slice());
            for (index, &id) in arm.configuration_joints.iter().enumerate() {
                let limits = arm.joint(id).limits;
                q[index] = (q[index] + 0.5 * step[index]).clamp(limits.lower, limits.upper);
            }
        }
        let poses = arm.forward_kinematics(&q, &Pose::identity()).unwrap();
        if (poses.world_from(point.link) * point.point_in_link - goal).norm() < 1e-3 {
            reached += 1;
        }
    }
    assert!(
        reached >= trials * 99 / 100,
        "reached {reached} of {trials} points of the scaled workspace"
    );
}

#[test]
fn resolve_status_names_are_their_json_tags() {
    use servocell::robot::resolve::ResolveStatus;
    for status in [
        ResolveStatus::NoWarning,
        ResolveStatus::DecelerateForApproachingSingularity {
            condition_number: 20.0,
            scale: 0.5,
        },
        ResolveStatus::HaltForSingularity {
            condition_number: 40.0,
        },
        ResolveStatus::HaltForJointLimit { joint: 2 },
        ResolveStatus::ScaledForVelocityLimit {
            joint: 1,
            scale: 0.7,
        },
    ] {
        let json = serde_json::to_value(status).unwrap();
        assert_eq!(json["status"], status.name());
    }
}

/// A chain of `links` links joined by revolute joints.
fn chain_urdf(links: usize) -> String {
    let mut text = String::from(r#"<robot name="chain"><link name="l0"/>"#);
    for i in 1..links {
        text.push_str(&format!(
            r#"<link name="l{i}"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link><joint name="j{i}" type="revolute"><parent link="l{}"/><child link="l{i}"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#,
            i - 1
        ));
    }
    text.push_str("</robot>");
    text
}

/// Parses `text` (a URDF with no meshes).
fn parse_big(text: &str) -> Result<RobotModel, String> {
    parse_urdf(text, Path::new("/tmp/big.urdf"), &MeshSearchPath::default())
        .map_err(|e| e.to_string())
}

// How fast the pre-scan refuses and how loading scales with the link count
// are timings: this test checks what is refused and what loads, not how
// long it takes (no wall-clock bound outside a benchmark, issue #26).
#[test]
fn oversized_urdfs_are_refused_by_the_size_pre_scan_and_the_largest_allowed_load() {
    // Deep nesting used to overflow the parser's stack (32,000 levels) or
    // hang (200,000): now the pre-scan refuses it before the parser runs.
    for depth in [32_000, 200_000] {
        let text = format!(
            r#"<robot name="deep"><link name="a">{}{}</link></robot>"#,
            "<x>".repeat(depth),
            "</x>".repeat(depth)
        );
        let message = parse_big(&text).expect_err("deep nesting was accepted");
        assert!(
            message.contains("too large") && message.contains("nested more than 100 deep"),
            "{message}"
        );
    }
    let flat = format!(
        r#"<robot name="flat"><link name="a">{}</link></robot>"#,
        "<x/>".repeat(250_000)
    );
    let message = parse_big(&flat).expect_err("250,000 elements were accepted");
    assert!(
        message.contains("more than 200000 XML elements"),
        "{message}"
    );
    // 16,000 links (5 s to load before), and one link past the documented
    // limit, are refused by the pre-scan.
    for links in [16_000, 10_001] {
        let message = parse_big(&chain_urdf(links)).expect_err("too many links were accepted");
        assert!(
            message.contains("more than 10000 links"),
            "{links}: {message}"
        );
    }
    // At the limit it loads, whole.
    let small = parse_big(&chain_urdf(2_500)).unwrap();
    let large = parse_big(&chain_urdf(10_000)).unwrap();
    assert_eq!(small.links.len(), 2_500);
    assert_eq!(large.links.len(), 10_000);
    assert_eq!(large.dof(), 9_999);
}

#[test]
fn the_size_pre_scan_skips_comments_cdata_and_quoted_angle_brackets() {
    let text = r#"<?xml version="1.0"?>
<!-- a comment with <tags> <that> <never> <close> -->
<robot name="r"><![CDATA[ <<< ]]><link name="a"><visual name="x>y"><geometry><sphere radius="0.1"/></geometry></visual></link></robot>"#;
    let model = parse_urdf(
        text,
        Path::new("/tmp/test.urdf"),
        &MeshSearchPath::default(),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(model.links.len(), 1);
}

#[test]
fn implausible_inertias_load_with_typed_warnings_naming_the_link() {
    use servocell::robot::{InertiaProblem, RobotWarning};
    assert!(
        shipped_arm().warnings().is_empty(),
        "{:?}",
        shipped_arm().warnings()
    );
    // PyBullet's xArm 6 violates the triangle inequality on two links
    // (PyBullet warns too); the kinematics uses it all the same.
    let xarm = load_urdf(&robot_data_dir("pybullet_data").join("xarm/xarm6_robot.urdf")).unwrap();
    let flagged: Vec<&str> = xarm
        .warnings()
        .iter()
        .map(|warning| match warning {
            RobotWarning::ImplausibleInertia {
                link,
                problem: InertiaProblem::TriangleInequality { moments },
            } => {
                assert!(moments[2] > moments[0] + moments[1], "{moments:?}");
                link.as_str()
            }
            other => panic!("unexpected warning {other:?}"),
        })
        .collect();
    assert_eq!(flagged, ["link2", "link3"]);
    assert_eq!(xarm.dof(), 6);
    let link = |inertial: &str| {
        format!(r#"<robot name="r"><link name="a"><inertial>{inertial}</inertial></link></robot>"#)
    };
    let inertia = |ixx: &str, ixy: &str, mass: &str, xyz: &str| {
        link(&format!(
            r#"<origin xyz="{xyz}"/><mass value="{mass}"/><inertia ixx="{ixx}" ixy="{ixy}" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>"#
        ))
    };
    let cases = [
        (inertia("-0.04", "0", "1", "0 0 0"), "not positive definite"),
        (inertia("0.1", "1e9", "1", "0 0 0"), "not positive definite"),
        (inertia("0", "0", "1", "0 0 0"), "not positive definite"),
        (inertia("0.1", "0", "-2", "0 0 0"), "mass -2 kg"),
        (
            inertia("0.1", "0", "1", "0 0 1e308"),
            "centre of mass 1e308 m",
        ),
        (inertia("0.5", "0", "1", "0 0 0"), "triangle inequality"),
    ];
    for (text, fragment) in cases {
        let model = parse_urdf(
            &text,
            Path::new("/tmp/test.urdf"),
            &MeshSearchPath::default(),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let warnings: Vec<String> = model.warnings().iter().map(|w| w.to_string()).collect();
        assert!(
            warnings.len() == 1
                && warnings[0].starts_with("link 'a' <inertial>: ")
                && warnings[0].contains(fragment),
            "'{fragment}' not in {warnings:?}"
        );
    }
}

#[test]
fn non_finite_values_far_origins_and_negative_rate_limits_are_load_errors() {
    let robot = |joint: &str, inertial: &str| {
        let inertial = if inertial.is_empty() {
            String::new()
        } else {
            format!("<inertial>{inertial}</inertial>")
        };
        format!(
            r#"<robot name="r"><link name="a">{inertial}</link><link name="b"/>{joint}</robot>"#
        )
    };
    let joint = |origin: &str, axis: &str, limit: &str| {
        format!(
            r#"<joint name="j" type="revolute"><parent link="a"/><child link="b"/><origin {origin}/><axis xyz="{axis}"/><limit {limit}/></joint>"#
        )
    };
    let ok_origin = r#"xyz="0 0 0.1""#;
    let ok_limit = r#"lower="-1" upper="1" effort="1" velocity="1""#;
    let ok_joint = joint(ok_origin, "0 0 1", ok_limit);
    let cases = [
        (
            robot(
                &joint(
                    ok_origin,
                    "0 0 1",
                    r#"lower="-1" upper="1" effort="1" velocity="-1""#,
                ),
                "",
            ),
            vec!["joint 'j' <limit>", "velocity limit -1 must be positive"],
        ),
        (
            robot(
                &joint(
                    ok_origin,
                    "0 0 1",
                    r#"lower="-1" upper="1" effort="-5" velocity="1""#,
                ),
                "",
            ),
            vec!["joint 'j' <limit>", "effort limit -5 must be positive"],
        ),
        (
            robot(
                &joint(
                    ok_origin,
                    "0 0 1",
                    r#"lower="NaN" upper="1" effort="1" velocity="1""#,
                ),
                "",
            ),
            vec!["joint 'j' <limit>", "not a number"],
        ),
        (
            robot(
                &joint(
                    ok_origin,
                    "0 0 1",
                    r#"lower="-1" upper="1" effort="1" velocity="NaN""#,
                ),
                "",
            ),
            vec!["joint 'j' <limit>", "velocity limit NaN"],
        ),
        (
            robot(&joint(r#"xyz="1e308 0 0""#, "0 0 1", ok_limit), ""),
            vec!["joint 'j' <origin>", "more than 1000 m"],
        ),
        (
            robot(&joint(r#"xyz="0 0 inf""#, "0 0 1", ok_limit), ""),
            vec!["joint 'j' <origin>", "not finite"],
        ),
        (
            robot(&joint(ok_origin, "NaN 0 1", ok_limit), ""),
            vec!["joint 'j' <axis>", "not finite"],
        ),
        (
            robot(
                &ok_joint,
                r#"<mass value="1"/><inertia ixx="NaN" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>"#,
            ),
            vec!["link 'a' <inertial>", "not finite"],
        ),
        (
            robot(
                &ok_joint,
                r#"<mass value="inf"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>"#,
            ),
            vec!["link 'a' <inertial>", "not finite"],
        ),
    ];
    for (text, expected) in cases {
        let message = parse(&text);
        for fragment in expected {
            assert!(message.contains(fragment), "'{fragment}' not in: {message}");
        }
    }
    // Huge and tiny axis components still give a direction.
    let model = parse_urdf(
        &robot(&joint(ok_origin, "1e300 1e300 0", ok_limit), ""),
        Path::new("/tmp/test.urdf"),
        &MeshSearchPath::default(),
    )
    .unwrap();
    let axis = model.joints[0].axis;
    assert!(
        (axis.x - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12,
        "{axis:?}"
    );
}
