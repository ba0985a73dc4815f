//! The scenario area: the TOML file, its validation, the cell it resolves
//! to.

use std::path::{Path, PathBuf};

use servocell::scenario::Scenario;

fn write(name: &str, text: &str) -> PathBuf {
    let path = std::env::temp_dir().join(format!(
        "servocell-scenario-{}-{name}.toml",
        std::process::id()
    ));
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn the_default_file_spells_out_the_built_in_default() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/default.toml");
    assert_eq!(Scenario::load(&file).unwrap(), Scenario::default());
    // Every key may be left out.
    assert_eq!(
        Scenario::load(&write("empty", "")).unwrap(),
        Scenario::default()
    );
}

#[test]
fn the_default_cell_has_the_marker_in_view_of_both_cameras_near_the_target() {
    let cell = Scenario::default().cell(None).unwrap();
    let poses = cell
        .robot
        .forward_kinematics(&cell.initial_joints, &cell.world_from_base)
        .unwrap();
    let stereo = cell.stereo.as_ref().unwrap();
    let marker = poses.world_from(stereo.tool_point.link) * stereo.tool_point.point_in_link;
    assert!((marker - stereo.target).norm() < stereo.start_radius_m);
    let (width, height) = cell.cameras[stereo.cameras[0]].size;
    for camera in &stereo.rig.cameras {
        for point in [marker, stereo.target] {
            let pixel = camera.project(&point).expect("in front of the camera");
            assert!(
                pixel.x > 20.0 && pixel.x < f64::from(width) - 20.0,
                "{pixel}"
            );
            assert!(
                pixel.y > 20.0 && pixel.y < f64::from(height) - 20.0,
                "{pixel}"
            );
        }
    }
    assert_eq!(cell.object_points.len(), 16);
    // Kim's geometry, scaled: 0.4 m baseline, target 1 m in front.
    let [c1, c2] = stereo.rig.cameras.map(|c| c.centre());
    assert!(((c2 - c1).norm() - 0.4).abs() < 1e-12);
    assert!(((stereo.target - nalgebra::center(&c1, &c2)).norm() - 1.0).abs() < 1e-12);
}

/// A one-camera list with these intrinsics (width and height 640x480
/// unless given).
fn camera(intrinsics: &str) -> String {
    let size = if intrinsics.contains("width") {
        ""
    } else {
        "width = 640, height = 480, "
    };
    format!("[[cameras]]\nname = \"c\"\nmount = {{}}\nintrinsics = {{ {size}{intrinsics} }}\n")
}

#[test]
fn bad_scenarios_name_the_file_the_key_and_the_value() {
    let cases: [(&str, Vec<&str>); _] = [
        (
            &camera("fx = -300.0, fy = 300.0"),
            vec![
                "cameras[0].intrinsics.fx",
                "-300",
                "between 1 and 100000 px",
            ],
        ),
        // A fixed-length key given more values than it takes: the TOML
        // reader used to keep the first and drop the rest.
        (
            "[table]\ncentre_xy = [0.5, 0.9, 7.0]\n",
            vec!["table.centre_xy", "3 values", "takes 2"],
        ),
        (
            &camera("fx = 300.0, fy = 300.0")
                .replace("mount = {}", "mount = { xyz = [0.0, 0.0, 1.0, 9.0] }"),
            vec!["cameras[0].mount.xyz", "4 values", "takes 3"],
        ),
        // Under an old table name, and where the first values are the
        // default (the default light is left out of a written scenario).
        (
            "[kim]\nstart_offset_m = [0.28, -0.04, -0.26, 9.0]\n",
            vec!["kim.start_offset_m", "4 values", "takes 3"],
        ),
        (
            "[lights]\ndirection_to_light = [0.3, -0.4, 1.0, 5.0]\n",
            vec!["lights.direction_to_light", "4 values", "takes 3"],
        ),
        // Bounds on what an input sizes, and nonsense that used to pass.
        (
            "[object]\nmarkers = 1000000000000\n",
            vec!["object.markers", "between 1 and 1000"],
        ),
        (
            "[faults]\ndelay_frames = 4294967295\n",
            vec!["faults.delay_frames", "between 0 and 100"],
        ),
        (
            "[runtime]\nphysics_hz = 1e9\n",
            vec!["runtime.physics_hz", "100000"],
        ),
        (
            "[task]\nduration_s = 1e300\nsettle_s = 0.0\n",
            vec!["task.duration_s", "at most 3600"],
        ),
        (
            "[task]\nduration_s = 3600.0\n[runtime]\nphysics_hz = 100000.0\n",
            vec!["task.duration_s", "physics steps"],
        ),
        (
            &camera("fx = 1e-300, fy = 300.0"),
            vec!["cameras[0].intrinsics.fx"],
        ),
        (
            &camera("fx = 300.0, fy = 1e300"),
            vec!["cameras[0].intrinsics.fy"],
        ),
        (
            &camera("fx = 300.0, fy = 300.0, distortion = { model = \"plumb_bob\", k1 = nan }"),
            vec!["cameras[0].intrinsics.distortion.k1", "NaN"],
        ),
        (
            &camera("fx = 300.0, fy = 300.0, distortion = { model = \"tsai\" }"),
            vec!["tsai"],
        ),
        (
            &format!(
                "{}{}",
                camera("fx = 300.0, fy = 300.0"),
                camera("fx = 300.0, fy = 300.0")
            ),
            vec!["cameras[1].name", "names two of the cameras"],
        ),
        (
            "[table]\nrgb = [nan, 0.5, 0.5]\n",
            vec!["table.rgb[0]", "NaN"],
        ),
        ("[table]\nrgb = [-0.1, 0.5, 0.5]\n", vec!["table.rgb[0]"]),
        (
            "[lights]\nambient = [0.3, -0.1, 0.3]\n",
            vec!["lights.ambient[1]", "-0.1"],
        ),
        (
            "[lights]\ndirectional = [0.5, 0.5, 11.0]\n",
            vec!["lights.directional[2]", "11"],
        ),
        (
            "[lights]\ndirection_to_light = [inf, 0.0, 1.0]\n",
            vec!["lights.direction_to_light"],
        ),
        ("[lights]\nspot = 1.0\n", vec!["spot"]),
        (
            "[table]\nsize_xy_m = [0.0, 0.5]\n",
            vec!["table.size_xy_m[0]"],
        ),
        (
            "[faults]\nocclusion_start_s = nan\n",
            vec!["faults.occlusion_start_s", "NaN"],
        ),
        (
            "[[markers]]\nname = \"a\"\ncolor = \"red\"\nradius_m = 0.01\n\
             [[markers]]\nname = \"b\"\ncolor = \"red\"\nradius_m = 0.01\n",
            vec!["markers[1].color", "must differ from markers[0].color"],
        ),
        (
            "[[markers]]\nname = \"a\"\ncolor = \"red\"\nradius_m = -0.01\n",
            vec!["markers[0].radius_m"],
        ),
        (
            "[task]\nkind = \"eye-in-hand\"\n[object]\nmarkers = 2\n[eye_in_hand]\nreference_point = 0\n",
            vec!["object.markers", "at least 8"],
        ),
        (
            "[arm]\nbase_xyz = [nan, 0.0, 0.0]\n",
            vec!["arm.base_xyz[0]"],
        ),
        (
            "[object]\nsize_m = [nan, 0.1, 0.1]\n",
            vec!["object.size_m[0]"],
        ),
        (
            "[[cameras]]\nname = \"a\"\nmount = {}\nintrinsics = { focal_len = 300.0 }\n",
            vec!["focal_len"],
        ),
        (
            "[[markers]]\nname = \"a\"\ncolor = \"mauve\"\nradius_m = 0.01\n",
            vec!["markers[0].color", "mauve", "unknown colour"],
        ),
        (
            &camera("width = 0, fx = 300.0, fy = 300.0"),
            vec!["cameras[0].intrinsics.width", "0"],
        ),
        ("[object]\nmarkers = 0\n", vec!["object.markers"]),
        // AprilTag objects (issue #27).
        (
            "[object]\nmarkers = 4\nmin_separation_m = 0.1\ntags = { family = \"tag99h1\" }\n",
            vec!["family = \"tag99h1\"", "unknown variant", "tag36h11"],
        ),
        (
            "[object]\nmarkers = 4\nmin_separation_m = 0.1\ntags = { first_id = 585 }\n",
            vec!["object.tags.first_id", "585", "end at id 588", "0 to 586"],
        ),
        (
            "[object]\nmarkers = 4\nmin_separation_m = 0.05\ntags = { size_m = 0.05 }\n",
            vec!["object.min_separation_m", "0.05", "0.0884", "overlap"],
        ),
        (
            "[object]\nmarkers = 4\nmin_separation_m = 0.1\ntags = { size_m = -0.05 }\n",
            vec!["object.tags.size_m", "-0.05"],
        ),
        (
            "[object]\nmarkers = 1000\nmin_separation_m = 0.0\ntags = { size_m = 0.001 }\n",
            vec!["object.markers", "1000", "only 587"],
        ),
        (
            "[object]\ncentre_xyz = [0.5, 1.05, 0.02]\nsize_m = [0.24, 0.24, 0.01]\nmarkers = 4\nmin_separation_m = 0.1\ntags = {}\n",
            vec!["object.centre_xyz", "table.top_z_m"],
        ),
        // Tag markers (issue #27).
        (
            "[[markers]]\nname = \"gripper\"\nparent = \"gripper_marker\"\ntag = { family = \"tag36h11\", id = 0, size_m = 0.1 }\n\
             [[markers]]\nname = \"target\"\nxyz = [0.0, 0.55, 0.5]\ncolor = \"green\"\nradius_m = 0.01\n",
            vec!["stereo.target", "\"marker\"", "is a tag", "taught"],
        ),
        (
            "[[markers]]\nname = \"t\"\ncolor = \"red\"\ntag = { family = \"tag36h11\", id = 0, size_m = 0.05 }\n",
            vec!["markers[0].color", "leave out color and radius_m"],
        ),
        (
            "[[markers]]\nname = \"t\"\ntag = { family = \"tag36h11\", id = 587, size_m = 0.05 }\n",
            vec!["markers[0].tag.id", "587", "0 to 586"],
        ),
        (
            "[[markers]]\nname = \"t\"\ntag = { family = \"tag36h11\", id = 3, size_m = 0.0 }\n",
            vec!["markers[0].tag.size_m", "0"],
        ),
        (
            "[[markers]]\nname = \"a\"\ntag = { family = \"tag16h5\", id = 3, size_m = 0.05 }\n\
             [[markers]]\nname = \"b\"\ntag = { family = \"tag16h5\", id = 3, size_m = 0.05 }\n",
            vec!["markers[1].tag.id", "tag16h5:3 twice", "markers[0].tag.id"],
        ),
        (
            "[[markers]]\nname = \"a\"\ntag = { family = \"tag36h11\", id = 2, size_m = 0.05 }\n\
             [object]\nmarkers = 4\nmin_separation_m = 0.1\ntags = {}\n",
            vec![
                "object.tags.first_id = 0",
                "tag36h11:2 twice",
                "markers[0].tag.id",
            ],
        ),
        (
            "[[markers]]\nname = \"b\"\nrpy = [0.0, 1.0, 0.0]\ncolor = \"red\"\nradius_m = 0.01\n",
            vec!["markers[0].rpy", "a ball has no orientation"],
        ),
        (
            "[[markers]]\nname = \"b\"\nradius_m = 0.01\n",
            vec!["markers[0].color", "unknown colour"],
        ),
        ("seed = \"seven\"\n", vec!["seed"]),
        ("[stereo\n", vec!["TOML"]),
    ];
    for (index, (text, expected)) in cases.iter().enumerate() {
        let text: &str = text;
        let path = write(&format!("bad{index}"), text);
        let message = Scenario::load(&path).unwrap_err().to_string();
        assert!(message.contains(path.to_str().unwrap()), "{message}");
        for fragment in expected {
            assert!(message.contains(fragment), "'{fragment}' not in: {message}");
        }
        assert_eq!(message.lines().count(), 1, "{message}");
    }
    // Values only the cell can check: joint count, link and camera names,
    // what the task needs of its cameras and markers.
    let marker = |parent: &str| {
        format!(
            "[[markers]]\nname = \"gripper\"\nparent = \"{parent}\"\ncolor = \"red\"\nradius_m = 0.02\n\
             [[markers]]\nname = \"target\"\nxyz = [0.0, 0.55, 0.5]\ncolor = \"green\"\nradius_m = 0.01\n"
        )
    };
    for (text, fragment) in [
        ("[arm]\njoints = [0.0, 1.0]\n".to_owned(), "arm.joints"),
        (
            "[arm]\nurdf = \"package://nope/arm.urdf\"\n".to_owned(),
            "arm.urdf",
        ),
        (marker("nose"), "markers[0].parent"),
        (marker("world"), "the tool marker must be on a link"),
        (
            "[stereo]\ncameras = [\"stereo_left\", \"wrist\"]\n".to_owned(),
            "stereo.cameras[1]",
        ),
        (
            "[stereo]\ncameras = [\"stereo_left\", \"left\"]\n".to_owned(),
            "stereo.cameras[1]",
        ),
        (
            "[stereo]\ntarget_marker = \"gripper\"\n".to_owned(),
            "stereo.target_marker",
        ),
        (
            "[task]\nkind = \"eye-in-hand\"\n[eye_in_hand]\ncamera = \"stereo_left\"\n".to_owned(),
            "eye_in_hand.camera",
        ),
        (
            "[task]\nkind = \"eye-in-hand\"\n[arm]\neffector_link = \"flange\"\n".to_owned(),
            "arm.effector_link",
        ),
        (
            "[faults]\nocclusion_start_s = 1.0\nocclusion_camera = \"top\"\n".to_owned(),
            "faults.occlusion_camera",
        ),
    ] {
        let path = write("cell", &text);
        let scenario = Scenario::load(&path).unwrap();
        let message = scenario.cell(Some(&path)).unwrap_err().to_string();
        assert!(
            message.contains(fragment) && message.contains(path.to_str().unwrap()),
            "{message}"
        );
    }
    let missing = Scenario::load(Path::new("/nonexistent/s.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        missing.contains("/nonexistent/s.toml") && missing.contains("cannot read"),
        "{missing}"
    );
}

/// `--set LIST.I={ ... }` replaces an item whole, `LIST.N={ ... }` (N its
/// length) adds one; any other index, or an item that is no table, is
/// refused naming the list.
#[test]
fn set_replaces_or_adds_a_whole_list_item() {
    let load = |overrides: &[&str]| {
        let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        Scenario::load_with_overrides(None, &overrides)
    };
    let scenario = load(&[
        "markers.0={ name = \"g\", parent = \"gripper_marker\", color = \"red\", radius_m = 0.03 }",
        "markers.2={ name = \"extra\", xyz = [0.0, 0.5, 0.5], color = \"yellow\", radius_m = 0.01 }",
        "stereo.tool_marker=g",
    ])
    .unwrap();
    let names: Vec<&str> = scenario.markers.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["g", "target", "extra"]);
    // Replaced whole: the old item's keys are gone, the new one's
    // defaults taken.
    assert_eq!(scenario.markers[0].radius_m, 0.03);
    assert_eq!(scenario.markers[0].xyz, [0.0; 3]);
    // A list the scenario leaves out is made; a list of values takes
    // values.
    let scenario = load(&[
        "planes.0={ name = \"p\", image = \"p.png\", size_m = [0.1, 0.1] }",
        "arm.joints.2=0.5",
    ])
    .unwrap();
    assert_eq!(scenario.planes.len(), 1);
    assert_eq!(scenario.arm.joints[2], 0.5);
    for (bad, fragment) in [
        (
            "markers.3={ name = \"x\" }",
            "is a list of 2; '3' is not an index",
        ),
        ("markers.0=7", "a list of tables: set an item"),
        ("arm.joints.6={ a = 1 }", "a list of values"),
    ] {
        let message = load(&[bad]).unwrap_err().to_string();
        assert!(message.contains(fragment), "{bad}: {message}");
    }
}

/// What the controller believes is its own typed set: a believed key
/// replaces the truth's, every other is the truth's; `--set` reaches the
/// default cameras by index.
#[test]
fn a_believed_camera_takes_the_truth_where_it_says_nothing() {
    let scenario = Scenario::load_with_overrides(
        None,
        &[
            "cameras.1.believed.intrinsics.fx=430.0".to_owned(),
            "cameras.1.believed.mount={ xyz = [0.21, -0.45, 0.5], forward = [0.0, 1.0, 0.0], down = [0.0, 0.0, -1.0] }".to_owned(),
        ],
    )
    .unwrap();
    let cell = scenario.cell(None).unwrap();
    let stereo = cell.stereo.as_ref().unwrap();
    let [truth, believed] = [stereo.rig.cameras[1], stereo.believed.model().cameras[1]];
    assert_eq!(truth.intrinsics().fx, 420.0);
    assert_eq!(believed.intrinsics().fx, 430.0);
    assert_eq!(believed.intrinsics().fy, truth.intrinsics().fy);
    assert_eq!(believed.intrinsics().cx, 319.5);
    assert!((believed.centre().x - 0.21).abs() < 1e-15 && (truth.centre().x - 0.2).abs() < 1e-15);
    assert_eq!(stereo.believed.model().cameras[0], stereo.rig.cameras[0]);
    // An index past the list is an error naming it.
    let error = Scenario::load_with_overrides(None, &["cameras.7.name=x".to_owned()]).unwrap_err();
    assert!(error.to_string().contains("cameras"), "{error}");
}

/// `arm.effector_link` belongs to the arm and only the task that needs it
/// resolves it: on a stock iiwa a stereo cell builds with a name the arm
/// lacks (the shipped arm's `tool_flange`), the wrist cell refuses it
/// naming the key, and left out it is the URDF's deepest link.
#[test]
fn only_the_wrist_task_resolves_the_effector_link() {
    let Some(data) = crate::common::robot_data_dir_if_installed("pybullet_data") else {
        eprintln!("skipped: pybullet_data is not installed (scripts/setup.sh installs it)");
        return;
    };
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/iiwa-stereo.toml");
    let urdf = data.join("kuka_iiwa/model.urdf");
    let load = |sets: &[&str]| {
        let mut overrides = vec![format!("arm.urdf={}", urdf.display())];
        overrides.extend(sets.iter().map(|s| s.to_string()));
        Scenario::load_with_overrides(Some(&file), &overrides).unwrap()
    };
    let stereo = load(&["arm.effector_link=tool_flange"])
        .cell(Some(&file))
        .unwrap();
    let tool = stereo.stereo.as_ref().unwrap().tool_point.link;
    assert_eq!(stereo.robot.link(tool).name, "lbr_iiwa_link_7");
    let error = load(&["arm.effector_link=tool_flange", "task.kind=eye-in-hand"])
        .cell(Some(&file))
        .unwrap_err()
        .to_string();
    assert!(
        error.contains("arm.effector_link") && error.contains("tool_flange"),
        "{error}"
    );
    let mut scenario = load(&["task.kind=eye-in-hand"]);
    scenario.arm.effector_link = None;
    let wrist = scenario.cell(Some(&file)).unwrap();
    assert_eq!(
        wrist.robot.link(wrist.effector_link).name,
        "lbr_iiwa_link_7"
    );
}

/// The same calibration from OpenCV's FileStorage (YAML as OpenCV 4 writes
/// it, with `%YAML:1.0` and `!!opencv-matrix`; as OpenCV 5 writes it; XML)
/// and from a ROS camera_info YAML gives identical cameras (the OpenCV files
/// were written by cv2.FileStorage from the same K and D).
#[test]
fn opencv_and_ros_calibration_files_give_identical_cameras() {
    use servocell::camera::{Distortion, load_calibration};
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/calibration");
    let ros = load_calibration(&data.join("ros_camera_info.yaml")).unwrap();
    for file in ["opencv4.yaml", "opencv.yaml", "opencv.xml"] {
        assert_eq!(load_calibration(&data.join(file)).unwrap(), ros, "{file}");
    }
    assert_eq!((ros.width, ros.height), (640, 480));
    let k = ros.intrinsics;
    assert_eq!(
        [k.fx, k.fy, k.cx, k.cy, k.skew],
        [612.5, 610.75, 318.25, 241.5, 0.0]
    );
    assert_eq!(
        ros.distortion,
        Distortion::PlumbBob {
            k1: -0.2815,
            k2: 0.0712,
            p1: 0.00041,
            p2: -0.00037,
            k3: -0.0089
        }
    );
}

/// A bad calibration file: one line naming the file and the field.
#[test]
fn a_bad_calibration_file_names_the_file_and_the_field() {
    use servocell::camera::load_calibration;
    let ros = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/calibration/ros_camera_info.yaml"),
    )
    .unwrap();
    let cases = [
        (
            ros.replace("image_width: 640\n", ""),
            "image_width",
            "missing",
        ),
        (
            ros.replace("image_height: 480", "image_height: -4"),
            "image_height",
            "-4",
        ),
        (
            ros.replace("[612.5, 0, 318.25,", "[612.5, 0, x,"),
            "camera_matrix.data[2]",
            "'x'",
        ),
        (
            ros.replace(
                "data: [612.5, 0, 318.25, 0, 610.75, 241.5, 0, 0, 1]",
                "data: [612.5, 0, 318.25]",
            ),
            "camera_matrix.data",
            "3 values",
        ),
        (
            ros.replace(
                "data: [612.5, 0, 318.25, 0, 610.75",
                "data: [-612.5, 0, 318.25, 0, 610.75",
            ),
            "camera_matrix",
            "fx",
        ),
        (
            ros.replace("plumb_bob", "rational_polynomial"),
            "distortion_model",
            "rational_polynomial",
        ),
        (
            ros.replace("cols: 5", "cols: 4"),
            "distortion_coefficients.data",
            "5 values",
        ),
        (
            ros.replace(
                "distortion_model: plumb_bob",
                "distortion_model: equidistant",
            ),
            "distortion_coefficients",
            "4 (k1..k4)",
        ),
        ("image_width: [\n".to_owned(), "file", "not YAML"),
        // A "billion laughs": nine levels of nine aliases each would expand
        // to 9^9 strings; refused before it is loaded (issue #25).
        (
            {
                let mut text = String::from("a0: &a0 [\"lol\"]\n");
                for level in 1..10 {
                    let refs = vec![format!("*a{}", level - 1); 9].join(", ");
                    text.push_str(&format!("a{level}: &a{level} [{refs}]\n"));
                }
                text
            },
            "file",
            "YAML alias",
        ),
        (
            format!("{ros}{}", "x: [".repeat(20) + &"]".repeat(20)),
            "file",
            "nested deeper",
        ),
        (" ".repeat(2 << 20), "file", "at most 1048576"),
    ];
    assert_calibration_refusals("syntax", &cases);
    let xml =
        std::env::temp_dir().join(format!("servocell-calibration-{}.xml", std::process::id()));
    std::fs::write(&xml, "<calibration/>").unwrap();
    let message = load_calibration(&xml).unwrap_err().to_string();
    assert!(message.contains("opencv_storage"), "{message}");
}

/// A scenario camera takes its TRUE (or BELIEVED) parameters from a
/// calibration file: the OpenCV and ROS files give identical cameras, a key
/// beside the file replaces its value, and a bad file names the scenario
/// key, the file and the field.
#[test]
fn scenario_cameras_load_their_calibration_from_opencv_or_ros_files() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/calibration");
    // Camera c from `file` (and `extra` keys), believed from the ROS file;
    // camera d completes the stereo task's pair.
    let cell_of = |file: &str, extra: &str| {
        let text = format!(
            "[[cameras]]\nname = \"c\"\nmount = {{}}\n\
             intrinsics = {{ calibration = \"{}\"{extra} }}\n\
             believed = {{ intrinsics = {{ calibration = \"{}\" }} }}\n\
             [[cameras]]\nname = \"d\"\nmount = {{ xyz = [0.1, 0.0, 0.0] }}\n\
             intrinsics = {{ width = 640, height = 480, fx = 500.0, fy = 500.0 }}\n\
             [stereo]\ncameras = [\"c\", \"d\"]\n",
            data.join(file).display(),
            data.join("ros_camera_info.yaml").display()
        );
        let path = write(&format!("calibrated-{file}"), &text);
        Scenario::load(&path).unwrap().cell(Some(&path))
    };
    let ros = cell_of("ros_camera_info.yaml", "").unwrap();
    for file in ["opencv4.yaml", "opencv.yaml", "opencv.xml"] {
        let cell = cell_of(file, "").unwrap();
        assert_eq!(cell.cameras[0].truth, ros.cameras[0].truth, "{file}");
        assert_eq!(cell.cameras[0].size, (640, 480));
    }
    let k = ros.cameras[0].truth.intrinsics;
    assert_eq!([k.fx, k.cy], [612.5, 241.5]);
    assert_eq!(*ros.cameras[0].believed.model(), ros.cameras[0].truth);
    let replaced = cell_of("opencv.xml", ", fx = 600.0").unwrap();
    assert_eq!(replaced.cameras[0].truth.intrinsics.fx, 600.0);
    assert_eq!(replaced.cameras[0].believed.intrinsics.fx, 612.5);
    let bad = std::env::temp_dir().join(format!("servocell-bad-{}.yaml", std::process::id()));
    std::fs::write(&bad, "image_width: 640\n").unwrap();
    let path = write(
        "calibrated-bad",
        &format!(
            "[[cameras]]\nname = \"c\"\nmount = {{}}\nintrinsics = {{ calibration = \"{}\" }}\n",
            bad.display()
        ),
    );
    let message = Scenario::load(&path)
        .unwrap()
        .cell(Some(&path))
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("cameras[0].intrinsics.calibration")
            && message.contains(bad.to_str().unwrap())
            && message.contains("image_height: is missing"),
        "{message}"
    );
}

/// A calibration file is held to the scenario's bounds (issue #25): a K
/// written in metres, a principal point far off the image, a huge
/// coefficient, an image size outside 8 to 8192 and a lens that folds
/// inside the image are refused by `load_calibration` itself, in one line
/// naming the file and the field.
#[test]
fn a_calibration_file_out_of_the_scenario_bounds_names_the_file_and_the_field() {
    let ros = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/calibration/ros_camera_info.yaml"),
    )
    .unwrap();
    let matrix = "data: [612.5, 0, 318.25, 0, 610.75, 241.5, 0, 0, 1]";
    let lens = "data: [-0.2815, 0.0712, 0.00041, -0.00037, -0.0089]";
    let cases = [
        (
            ros.replace(
                matrix,
                "data: [0.0042, 0, 0.0021, 0, 0.0042, 0.0016, 0, 0, 1]",
            ),
            "camera_matrix.data[0]",
            "fx = 0.0042: must be between 1 and 100000 px",
        ),
        (
            ros.replace(matrix, "data: [612.5, 0, 1e12, 0, 610.75, 241.5, 0, 0, 1]"),
            "camera_matrix.data[2]",
            "must be between -640 and 1280 px",
        ),
        (
            ros.replace(lens, "data: [1e200, 0.0712, 0.00041, -0.00037, -0.0089]"),
            "distortion_coefficients.data[0]",
            "k1 = 1e200: must be between -1000 and 1000",
        ),
        (
            ros.replace("image_width: 640", "image_width: 4"),
            "image_width",
            "must be between 8 and 8192",
        ),
        (
            ros.replace("image_height: 480", "image_height: 65536"),
            "image_height",
            "must be between 8 and 8192",
        ),
        (
            ros.replace(
                "distortion_model: plumb_bob",
                "distortion_model: equidistant",
            )
            .replace("cols: 5", "cols: 4")
            .replace(lens, "data: [-0.9, 0, 0, 0]"),
            "distortion_coefficients",
            "fisheye lens folds back",
        ),
    ];
    assert_calibration_refusals("bounds", &cases);
}

/// A lens that folds inside the image is refused when the cell is built,
/// whether it is the TRUE lens or the BELIEVED one, in one line naming the
/// camera's key and saying that it folds (issue #25); a key beside a
/// calibration file that takes the file's values out of bounds names the
/// key and the file.
#[test]
fn a_lens_that_folds_inside_the_image_is_refused_naming_the_camera() {
    for (set, key) in [
        (
            "cameras.0.intrinsics.distortion={ model = \"fisheye\", k1 = -0.9 }",
            "cameras[0].intrinsics.distortion",
        ),
        (
            "cameras.1.intrinsics.distortion={ model = \"plumb_bob\", k1 = -0.9 }",
            "cameras[1].intrinsics.distortion",
        ),
        (
            "cameras.0.believed.intrinsics.distortion={ model = \"fisheye\", k1 = -0.9 }",
            "cameras[0].believed.intrinsics.distortion",
        ),
    ] {
        let scenario = Scenario::load_with_overrides(None, &[set.to_owned()]).unwrap();
        let message = scenario.cell(None).unwrap_err().to_string();
        assert!(
            message.contains(&format!("{key} = {{ model = "))
                && message.contains("folds back")
                && message.contains("inside the image"),
            "{set}: {message}"
        );
        assert_eq!(message.lines().count(), 1, "{message}");
    }
    // The same lens that does not fold (the README's) builds.
    let lens = "{ model = \"plumb_bob\", k1 = -0.2, k2 = 0.05 }";
    Scenario::load_with_overrides(None, &[format!("cameras.0.intrinsics.distortion={lens}")])
        .unwrap()
        .cell(None)
        .unwrap();
    // The ROS file's cx = 318.25 on a 64x48 image given beside it.
    let ros =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/calibration/ros_camera_info.yaml");
    let path = write(
        "calibrated-small",
        &format!(
            "[[cameras]]\nname = \"c\"\nmount = {{}}\n\
             intrinsics = {{ calibration = \"{}\", width = 64, height = 48 }}\n",
            ros.display()
        ),
    );
    let message = Scenario::load(&path)
        .unwrap()
        .cell(Some(&path))
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("cameras[0].intrinsics.cx = 318.25: must be between -64 and 128 px")
            && message.contains(&format!("(from calibration file {})", ros.display())),
        "{message}"
    );
}

/// Each calibration file text of `cases` is refused by `load_calibration`
/// in one line that starts with the file and the field and contains the
/// detail.
fn assert_calibration_refusals(name: &str, cases: &[(String, &str, &str)]) {
    use servocell::camera::load_calibration;
    for (index, (text, field, detail)) in cases.iter().enumerate() {
        let path = std::env::temp_dir().join(format!(
            "servocell-calibration-{name}-{}-{index}.yaml",
            std::process::id()
        ));
        std::fs::write(&path, text).unwrap();
        let message = load_calibration(&path).unwrap_err().to_string();
        let _ = std::fs::remove_file(&path);
        assert!(
            message.starts_with(&format!("{}: {field}: ", path.display()))
                && message.contains(detail),
            "{name} case {index}: {message}"
        );
        assert_eq!(message.lines().count(), 1, "{message}");
    }
}

/// Every leaf of `value` as a dotted key (`[]` for an item of an array of
/// tables), with its value.
fn leaves(
    prefix: &str,
    value: &toml::Value,
    out: &mut std::collections::BTreeMap<String, toml::Value>,
) {
    let join = |key: &str| {
        if prefix.is_empty() {
            key.to_owned()
        } else {
            format!("{prefix}.{key}")
        }
    };
    match value {
        toml::Value::Table(table) => {
            for (key, value) in table {
                leaves(&join(key), value, out);
            }
        }
        toml::Value::Array(items)
            if items.iter().all(toml::Value::is_table) && !items.is_empty() =>
        {
            for item in items {
                leaves(&format!("{prefix}[]"), item, out);
            }
        }
        leaf => {
            out.insert(prefix.to_owned(), leaf.clone());
        }
    }
}

/// A TOML value as the reference's default column writes it, numbers
/// compared as numbers (`10.0` is `10`).
fn same_value(a: &toml::Value, b: &toml::Value) -> bool {
    match (a, b) {
        (toml::Value::Array(a), toml::Value::Array(b)) => {
            a.len() == b.len() && a.iter().zip(b).all(|(a, b)| same_value(a, b))
        }
        (
            toml::Value::Integer(_) | toml::Value::Float(_),
            toml::Value::Integer(_) | toml::Value::Float(_),
        ) => {
            let number = |v: &toml::Value| v.as_float().or(v.as_integer().map(|i| i as f64));
            number(a) == number(b)
        }
        (a, b) => a == b,
    }
}

/// The user guide's scenario reference cannot drift from the code: it
/// lists every key of the built-in default scenario with that scenario's
/// value, and every key it lists is one the scenario accepts.
#[test]
fn the_scenario_reference_lists_every_key_with_its_default() {
    let reference = include_str!("../../docs/book/src/scenario-reference.md");
    // | `key` | unit | default | bounds | meaning |
    let mut listed = std::collections::BTreeMap::new();
    for (number, line) in reference.lines().enumerate() {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        if cells.len() < 7 || !cells[1].starts_with('`') {
            continue;
        }
        let key = cells[1].trim_matches('`').to_owned();
        let default = (cells[3] != "—").then(|| cells[3].trim_matches('`').to_owned());
        assert!(
            listed.insert(key.clone(), default).is_none(),
            "line {}: {key} is listed twice",
            number + 1
        );
    }
    assert!(listed.len() > 100, "only {} keys parsed", listed.len());

    let default = toml::Value::try_from(Scenario::default()).unwrap();
    let mut built_in = std::collections::BTreeMap::new();
    leaves("", &default, &mut built_in);
    let unlisted: Vec<&String> = built_in
        .keys()
        .filter(|k| !listed.contains_key(*k))
        .collect();
    assert!(
        unlisted.is_empty(),
        "keys the reference lacks: {unlisted:?}"
    );

    for (key, value) in &built_in {
        if key.contains("[]") {
            // Items of arrays of tables: the column gives an item's own
            // default, the built-in list is described in prose.
            continue;
        }
        let literal = listed[key].as_ref().unwrap_or_else(|| {
            panic!("{key}: the built-in default has {value}, the reference says —")
        });
        let parsed: toml::Table = toml::from_str(&format!("v = {literal}"))
            .unwrap_or_else(|e| panic!("{key}: the default `{literal}` is not TOML: {e}"));
        assert!(
            same_value(&parsed["v"], value),
            "{key}: the reference says {literal}, the built-in default has {value}"
        );
    }

    // A key the default leaves out must still be one the scenario knows:
    // set to a wrong value, it fails on the value, not as unknown.
    for key in listed.keys().filter(|k| !built_in.contains_key(*k)) {
        let dotted = key.replace("[]", ".0");
        let error = Scenario::load_with_overrides(None, &[format!("{dotted}=\"§\"")])
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            !error.contains("unknown field"),
            "{key} is listed but the scenario does not know it: {error}"
        );
    }
}

/// The old spellings still load, as the new ones: `[kim]` for
/// `[stereo]`, `[malis]` for `[eye_in_hand]`, `wrist` for `eye-in-hand`,
/// the laws' equation numbers for their descriptive names; what is written
/// back is the new spelling (the CLI test sees the deprecation notes).
#[test]
fn the_old_spellings_of_the_tasks_and_laws_load_as_the_new() {
    let old = write(
        "old-words",
        "[task]\nkind = \"wrist\"\n[malis]\nlaw = \"hybrid-22\"\n[kim]\nerror_angle_deg = 4.0\n",
    );
    let new = write(
        "new-words",
        "[task]\nkind = \"eye-in-hand\"\n[eye_in_hand]\nlaw = \"malis-decoupled\"\n[stereo]\nerror_angle_deg = 4.0\n",
    );
    let (old, new) = (Scenario::load(&old).unwrap(), Scenario::load(&new).unwrap());
    assert_eq!(old, new);
    let written = toml::to_string(&old).unwrap();
    assert!(
        written.contains("[stereo]") && written.contains("[eye_in_hand]"),
        "{written}"
    );
    assert!(
        written.contains("kind = \"eye-in-hand\"") && written.contains("law = \"malis-decoupled\""),
        "{written}"
    );
    for (old, new) in [
        ("malis.law=hybrid-26", "malis-transpose"),
        ("malis.law=hybrid-26-planned", "malis-transpose-planned"),
        ("eye_in_hand.law=hybrid-22", "malis-decoupled"),
    ] {
        let scenario = Scenario::load_with_overrides(None, &[old.to_owned()]).unwrap();
        assert_eq!(scenario.eye_in_hand.law.to_string(), new);
    }
    let scenario =
        Scenario::load_with_overrides(None, &["kim.error_angle_deg=6".to_owned()]).unwrap();
    assert_eq!(scenario.stereo.error_angle_deg, 6.0);
}

/// A camera's sensor is checked with the scenario: a bad value names the
/// camera's key, the value and the range.
#[test]
fn a_bad_sensor_value_names_the_cameras_key() {
    for (set, named) in [
        (
            "cameras.1.sensor={ exposure_s = -1.0 }",
            "cameras[1].sensor.exposure_s = -1",
        ),
        (
            "cameras.0.sensor={ bits = 20 }",
            "cameras[0].sensor.bits = 20: must be 1 to 16",
        ),
        (
            "cameras.2.sensor={ bits = 8, black_level_dn = 255 }",
            "cameras[2].sensor.black_level_dn = 255: must be below",
        ),
    ] {
        let error = Scenario::load_with_overrides(None, &[set.to_owned()])
            .unwrap_err()
            .to_string();
        assert!(error.contains(named), "{set}: {error}");
    }
    let scenario =
        Scenario::load_with_overrides(None, &["cameras.2.sensor={}".to_owned()]).unwrap();
    assert_eq!(
        scenario.cameras[2].sensor,
        Some(servocell::camera::sensor::SensorModel::default())
    );
    assert!(scenario.cameras[0].sensor.is_none());
}
