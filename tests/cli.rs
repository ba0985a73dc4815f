//! The `servocell` command line: help, bad input, and the files a sweep
//! writes.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn servocell(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_servocell"))
        .args(args)
        .output()
        .expect("the servocell binary runs")
}

/// Fails the test with the command's stderr unless it exited with 0.
fn assert_succeeded(result: &Output) {
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
}

/// A fresh folder under the system temp dir, unique to this test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("servocell-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn every_subcommand_has_complete_help() {
    let top = servocell(&["--help"]);
    assert!(top.status.success());
    let text = String::from_utf8_lossy(&top.stdout);
    assert!(text.contains("sweep"), "{text}");
    let sweep = String::from_utf8_lossy(&servocell(&["sweep", "--help"]).stdout).to_string();
    assert!(
        sweep.contains("stereo") && sweep.contains("stereo-offset"),
        "{sweep}"
    );
    let stereo =
        String::from_utf8_lossy(&servocell(&["sweep", "stereo", "--help"]).stdout).to_string();
    for flag in [
        "--points", "--angles", "--laws", "--types", "--seed", "--dt", "--vmax", "--out",
    ] {
        assert!(
            stereo.contains(flag),
            "sweep stereo --help lacks {flag}:\n{stereo}"
        );
    }
    let offset = String::from_utf8_lossy(&servocell(&["sweep", "stereo-offset", "--help"]).stdout)
        .to_string();
    for flag in ["--points", "--offsets", "--directions", "--laws", "--out"] {
        assert!(
            offset.contains(flag),
            "sweep stereo-offset --help lacks {flag}:\n{offset}"
        );
    }
}

#[test]
fn bad_input_is_one_line_naming_the_flag_with_exit_code_2_and_no_output() {
    let blocker = scratch("blocker");
    std::fs::write(&blocker, b"a file, not a folder").unwrap();
    let unwritable = blocker.join("out");
    let out = scratch("bad-input");
    let out_arg = out.to_str().unwrap().to_owned();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--angles", "5:1:2"], "5:1:2"),
        (vec!["--points", "0"], "--points"),
        (vec!["--laws", "global-newton,sideways"], "sideways"),
        (vec!["--types", "+x/+w"], "+x/+w"),
        (vec!["--dt", "-0.1"], "--dt"),
    ];
    for (flags, named) in cases {
        let mut args = vec!["sweep", "stereo", "--out", &out_arg];
        args.extend(flags.iter());
        let result = servocell(&args);
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{flags:?}: {stderr}");
        assert_eq!(stderr.trim_end().lines().count(), 1, "{flags:?}: {stderr}");
        assert!(stderr.contains(named), "{flags:?}: {stderr}");
        assert!(!out.exists(), "{flags:?} left {out:?} behind");
    }
    let result = servocell(&[
        "sweep",
        "stereo",
        "--points",
        "3",
        "--out",
        unwritable.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(2), "{stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("--out"), "{stderr}");
    let _ = std::fs::remove_file(&blocker);
}

#[test]
fn a_small_stereo_sweep_writes_its_table_summary_and_plots() {
    let out = scratch("stereo");
    let result = servocell(&[
        "sweep",
        "stereo",
        "--points",
        "6",
        "--angles",
        "0:4:2",
        "--types",
        "-y/+y,+x/+z",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_succeeded(&result);
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("law,type,angle_deg,converged,total"));
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 4 * 2 * 3);
    assert!(rows.contains(&"local-newton,-y/+y,4,6,6"), "{csv}");
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(
        summary.contains("Fig. 3") && summary.contains("Fig. 4"),
        "{summary}"
    );
    for plot in ["convergence.png", "outward.png"] {
        let image = image::open(out.join(plot)).unwrap();
        assert!(image.width() > 400 && image.height() > 300, "{plot}");
    }
    let leftovers: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".partial"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_small_offset_sweep_keeps_the_local_laws_at_100_percent() {
    let out = scratch("offset");
    let result = servocell(&[
        "sweep",
        "stereo-offset",
        "--points",
        "10",
        "--offsets",
        "0:20:10",
        "--directions",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_succeeded(&result);
    let csv = std::fs::read_to_string(out.join("offset_results.csv")).unwrap();
    assert!(csv.starts_with("law,offset_cm,converged,total\n"), "{csv}");
    for offset in [0, 10, 20] {
        for law in ["local-newton", "local-gradient"] {
            assert!(csv.contains(&format!("{law},{offset},20,20")), "{csv}");
        }
    }
    assert!(out.join("offset.png").exists());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn detect_prints_the_markers_of_a_png_as_json() {
    use servocell::vision::synth::SyntheticFrame;
    let dir = scratch("detect");
    std::fs::create_dir_all(&dir).unwrap();
    let png = dir.join("markers.png");
    SyntheticFrame::new(320, 240, 60.0)
        .with_disc([100.3, 80.6], 9.0, [230.0, 25.0, 25.0])
        .with_disc([220.7, 150.2], 12.0, [25.0, 50.0, 230.0])
        .render(8)
        .unwrap()
        .save(&png)
        .unwrap();
    let result = servocell(&[
        "detect",
        png.to_str().unwrap(),
        "--colors",
        "red,blue,green",
        "--repeat",
        "5",
    ]);
    assert_succeeded(&result);
    let report: serde_json::Value = serde_json::from_slice(&result.stdout).unwrap();
    let blobs = report["blobs"].as_array().unwrap();
    let centroid_of = |color: &str| {
        let blob = blobs.iter().find(|b| b["color"] == color).unwrap();
        let c = blob["centroid"].as_array().unwrap();
        [c[0].as_f64().unwrap(), c[1].as_f64().unwrap()]
    };
    let red = centroid_of("red");
    let blue = centroid_of("blue");
    assert!(
        (red[0] - 100.3).abs() < 0.1 && (red[1] - 80.6).abs() < 0.1,
        "{red:?}"
    );
    assert!(
        (blue[0] - 220.7).abs() < 0.1 && (blue[1] - 150.2).abs() < 0.1,
        "{blue:?}"
    );
    assert!(!blobs.iter().any(|b| b["color"] == "green"));
    assert!(report["median_ms"].as_f64().unwrap() > 0.0);
    assert!(report["p99_ms"].as_f64().unwrap() >= report["median_ms"].as_f64().unwrap());
    // Bad input: a missing file, an unknown colour.
    for args in [
        vec!["detect", "/nonexistent/x.png"],
        vec!["detect", png.to_str().unwrap(), "--colors", "mauve"],
    ] {
        let result = servocell(&args);
        assert_eq!(result.status.code(), Some(2));
        assert_eq!(
            String::from_utf8_lossy(&result.stderr)
                .trim_end()
                .lines()
                .count(),
            1
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn inspect_prints_joints_pose_and_jacobian_as_json() {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/urdf/servocell_arm.urdf");
    let result = servocell(&["inspect", urdf]);
    assert_succeeded(&result);
    let report: serde_json::Value = serde_json::from_slice(&result.stdout).unwrap();
    assert_eq!(report["tip"], "gripper_marker");
    assert_eq!(report["joints"].as_array().unwrap().len(), 10);
    assert_eq!(report["joints"][0]["type"], "revolute");
    assert_eq!(
        report["joints"][0]["axis"],
        serde_json::json!([0.0, 0.0, 1.0])
    );
    assert!(report["joints"][0]["limits"]["velocity"].as_f64().unwrap() > 0.0);
    // Straight up at zero: the marker is 1.43 m above the base.
    let z = report["pose"]["position"][2].as_f64().unwrap();
    assert!((z - 1.43).abs() < 1e-12, "{z}");
    assert_eq!(
        report["pose"]["quaternion_xyzw"],
        serde_json::json!([0.0, 0.0, 0.0, 1.0])
    );
    let jacobian = report["jacobian"].as_array().unwrap();
    assert_eq!(jacobian.len(), 6);
    assert!(
        jacobian
            .iter()
            .all(|row| row.as_array().unwrap().len() == 6)
    );
    // Pan about z at the origin moves a point on the z axis not at all;
    // shoulder lift about y moves it along +x by its height above the joint.
    assert!(jacobian[0][0].as_f64().unwrap().abs() < 1e-12);
    assert!((jacobian[0][1].as_f64().unwrap() - (1.43 - 0.26)).abs() < 1e-12);
    // A given configuration and tip.
    let result = servocell(&[
        "inspect",
        urdf,
        "--tip",
        "wrist_1_link",
        "--joints",
        "0.5,-0.3,1.0,0",
    ]);
    assert_succeeded(&result);
    let report: serde_json::Value = serde_json::from_slice(&result.stdout).unwrap();
    assert_eq!(report["chain"].as_array().unwrap().len(), 4);
    // Bad input: unknown tip, wrong count, not a number, missing file.
    for args in [
        vec!["inspect", urdf, "--tip", "nope"],
        vec!["inspect", urdf, "--joints", "1,2"],
        vec!["inspect", urdf, "--joints", "1,x,3,4,5,6"],
        vec!["inspect", "/nonexistent.urdf"],
    ] {
        let result = servocell(&args);
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{args:?}: {stderr}");
        assert_eq!(stderr.trim_end().lines().count(), 1, "{args:?}: {stderr}");
    }
}

/// Starts `servocell ARGS --out OUT`, sends it SIGINT after `millis`, and
/// checks it ended as an interrupted run: exit code 130 and a summary.md
/// that says so.
fn interrupt_after(args: &[&str], out: &Path, millis: u64) {
    let child = Command::new(env!("CARGO_BIN_EXE_servocell"))
        .args(args)
        .args(["--out", out.to_str().unwrap()])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(millis));
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let result = child.wait_with_output().unwrap();
    assert_eq!(
        result.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
}

/// [`interrupt_after`] for a sweep, whose summary.md says it was cut short.
fn interrupt_sweep_after(args: &[&str], out: &Path, millis: u64) {
    interrupt_after(args, out, millis);
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("**Interrupted**"), "{summary}");
}

#[test]
fn an_interrupted_sweep_writes_complete_files_that_say_so() {
    let out = scratch("interrupted");
    interrupt_sweep_after(
        &["sweep", "stereo", "--points", "400", "--no-early-exit"],
        &out,
        1500,
    );
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let rows = csv.lines().count() - 1;
    assert!(
        csv.starts_with("law,type,angle_deg,converged,total\n") && rows < 1344,
        "{rows} rows"
    );
    assert!(image::open(out.join("convergence.png")).is_ok());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn render_writes_one_png_per_camera_of_the_default_cell() {
    let out = scratch("render");
    let result = servocell(&["render", "--out", out.to_str().unwrap()]);
    assert_succeeded(&result);
    for name in ["stereo_left", "stereo_right", "wrist"] {
        let image = image::open(out.join(format!("{name}.png"))).unwrap();
        assert_eq!((image.width(), image.height()), (640, 480), "{name}");
    }
    // A bad scenario: one line naming the key, exit code 2, nothing written.
    let bad = out.join("bad.toml");
    std::fs::write(&bad, "[stereo]\nfocal_px = -1.0\n").unwrap();
    let elsewhere = scratch("render-bad");
    let result = servocell(&[
        "render",
        bad.to_str().unwrap(),
        "--out",
        elsewhere.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.lines().any(|l| l.contains("stereo.focal_px")),
        "{stderr}"
    );
    assert!(!elsewhere.exists());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn an_interrupted_hybrid_sweep_writes_complete_files_that_say_so() {
    let out = scratch("hybrid-interrupted");
    interrupt_sweep_after(
        &["sweep", "hybrid", "--trials", "400", "--no-early-exit"],
        &out,
        2500,
    );
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert!(csv.starts_with("law,level,success,total\n"), "{csv}");
    let _ = std::fs::remove_dir_all(&out);
}

/// The stereo scenario of the assets folder.
fn stereo_asset() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/stereo.toml")
        .display()
        .to_string()
}

#[test]
fn run_writes_frames_log_summary_and_plots() {
    let out = scratch("run");
    let result = servocell(&[
        "run",
        &stereo_asset(),
        "--out",
        out.to_str().unwrap(),
        "--set",
        "task.duration_s=0.5",
        "--set",
        "runtime.frame_stride=5",
    ]);
    assert_succeeded(&result);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in [
        "converged",
        "final_error_m",
        "time_to_converge_s",
        "sim_time_s",
        "wall_time_s",
        "real_time_factor",
        "deadline_misses",
        "seed",
    ] {
        assert!(summary.get(key).is_some(), "summary.json lacks {key}");
    }
    for stage in [
        "render",
        "readback",
        "detection",
        "law",
        "resolution",
        "perception_to_command",
    ] {
        let stats = &summary["latency_ms"][stage];
        for field in ["median", "p99", "max"] {
            assert!(stats[field].as_f64().unwrap() >= 0.0, "{stage}.{field}");
        }
    }
    assert_eq!(summary["interrupted"], false);
    assert_eq!(summary["scenario"]["task"]["duration_s"], 0.5);
    assert_eq!(summary["scenario"]["kim"]["error_angle_deg"], 11.0);
    let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
    assert!(log.starts_with("t_s,status,detail,held,image_error_px,error_m,"));
    // 0.5 s at 30 Hz: frames 0..=15, every fifth saved.
    assert_eq!(log.lines().count() - 1, 16);
    for camera in ["stereo_left", "stereo_right", "wrist"] {
        for index in [0, 5, 10, 15] {
            let path = out.join(format!("frames/{camera}/{index:06}.png"));
            assert!(image::open(&path).is_ok(), "{}", path.display());
        }
        assert!(!out.join(format!("frames/{camera}/000001.png")).exists());
    }
    for plot in [
        "error.png",
        "image_error.png",
        "velocities.png",
        "joints.png",
    ] {
        assert!(image::open(out.join(plot)).is_ok(), "{plot}");
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn run_rejects_a_bad_override_naming_the_key() {
    let out = scratch("run-bad");
    for (assignment, named) in [
        ("kim.lw=1", "lw"),
        ("kim.law=newton", "kim.law"),
        ("runtime.camera_hz=-30", "runtime.camera_hz"),
        ("task.duration_s", "KEY=VALUE"),
    ] {
        let result = servocell(&[
            "run",
            &stereo_asset(),
            "--out",
            out.to_str().unwrap(),
            "--set",
            assignment,
        ]);
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{assignment}: {stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{assignment}: {stderr}");
        assert!(stderr.contains(named), "{assignment}: {stderr}");
        assert!(!out.exists(), "{assignment} wrote output");
    }
}

#[test]
fn an_interrupted_run_writes_complete_files_that_say_so() {
    let out = scratch("run-interrupted");
    interrupt_after(
        &[
            "run",
            &stereo_asset(),
            "--set",
            "task.duration_s=120",
            "--set",
            "task.settle_s=0",
            "--set",
            "runtime.frame_stride=0",
        ],
        &out,
        4000,
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["interrupted"], true);
    assert_eq!(summary["stop_reason"], "interrupted");
    let simulated = summary["sim_time_s"].as_f64().unwrap();
    assert!(simulated > 0.0 && simulated < 120.0, "{simulated}");
    let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
    let last = log.lines().last().unwrap();
    assert_eq!(
        last.split(',').count(),
        log.lines().next().unwrap().split(',').count()
    );
    let _ = std::fs::remove_dir_all(&out);
}
