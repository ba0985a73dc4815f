//! The scenario area: the TOML file, its validation, the cell it resolves
//! to.

use std::path::{Path, PathBuf};

use nalgebra::Point3;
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
    let marker = poses.world_from(cell.marker_link) * Point3::origin();
    assert!((marker - cell.stereo_target).norm() < cell.stereo_start_radius_m);
    let (width, height) = cell.stereo_size;
    for camera in &cell.stereo.cameras {
        for point in [marker, cell.stereo_target] {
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
    let [c1, c2] = cell.stereo.cameras.map(|c| c.centre());
    assert!(((c2 - c1).norm() - 0.4).abs() < 1e-12);
    assert!(((cell.stereo_target - nalgebra::center(&c1, &c2)).norm() - 1.0).abs() < 1e-12);
}

#[test]
fn bad_scenarios_name_the_file_the_key_and_the_value() {
    let cases = [
        (
            "[stereo]\nfocal_px = -300.0\n",
            vec!["stereo.focal_px", "-300", "between 1 and 100000 px"],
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
        ("[stereo]\nfocal_px = 1e-300\n", vec!["stereo.focal_px"]),
        ("[stereo]\nfocal_px = 1e300\n", vec!["stereo.focal_px"]),
        (
            "[table]\nrgb = [nan, 0.5, 0.5]\n",
            vec!["table.rgb[0]", "NaN"],
        ),
        ("[table]\nrgb = [-0.1, 0.5, 0.5]\n", vec!["table.rgb[0]"]),
        (
            "[table]\nsize_xy_m = [0.0, 0.5]\n",
            vec!["table.size_xy_m[0]"],
        ),
        (
            "[faults]\nocclusion_start_s = nan\n",
            vec!["faults.occlusion_start_s", "NaN"],
        ),
        (
            "[stereo]\ntarget_color = \"red\"\n",
            vec!["stereo.target_color", "must differ from arm.marker_color"],
        ),
        (
            "[task]\nkind = \"wrist\"\n[object]\nmarkers = 2\n[malis]\nreference_point = 0\n",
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
        ("[stereo]\nfocal_len = 300.0\n", vec!["focal_len"]),
        (
            "[arm]\nmarker_color = \"mauve\"\n",
            vec!["arm.marker_color", "mauve", "unknown colour"],
        ),
        (
            "[wrist_camera]\nwidth = 0\n",
            vec!["wrist_camera.width", "0"],
        ),
        ("[object]\nmarkers = 0\n", vec!["object.markers"]),
        ("seed = \"seven\"\n", vec!["seed"]),
        ("[stereo\n", vec!["TOML"]),
    ];
    for (index, (text, expected)) in cases.iter().enumerate() {
        let path = write(&format!("bad{index}"), text);
        let message = Scenario::load(&path).unwrap_err().to_string();
        assert!(message.contains(path.to_str().unwrap()), "{message}");
        for fragment in expected {
            assert!(message.contains(fragment), "'{fragment}' not in: {message}");
        }
        assert_eq!(message.lines().count(), 1, "{message}");
    }
    // Values only the cell can check: joint count, link names.
    for (text, fragment) in [
        ("[arm]\njoints = [0.0, 1.0]\n", "arm.joints"),
        ("[arm]\nmarker_link = \"nose\"\n", "arm.marker_link"),
        // A link that exists but carries no marker ball.
        ("[arm]\nmarker_link = \"tool_flange\"\n", "no sphere visual"),
    ] {
        let path = write("cell", text);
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
