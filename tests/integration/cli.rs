//! The `servocell` command line: help, bad input, and the files a sweep
//! writes.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::command::{
    assert_succeeded, interrupt_when, leftovers, saved_frame, scratch, servocell, signal, spawn,
    stereo_asset, wait_for,
};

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
    for sweep in ["stereo", "stereo-offset", "eye-in-hand"] {
        let help =
            String::from_utf8_lossy(&servocell(&["sweep", sweep, "--help"]).stdout).to_string();
        for flag in ["--shard <K/N>", "--resume", "SLURM_ARRAY_TASK_ID"] {
            assert!(help.contains(flag), "sweep {sweep} --help lacks {flag}");
        }
    }
    let report = String::from_utf8_lossy(&servocell(&["report", "--help"]).stdout).to_string();
    assert!(
        report.contains("[DIR]...") || report.contains("<DIR>..."),
        "{report}"
    );
    assert!(report.contains("--out"), "{report}");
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
    // The physics sweep's start check reads balls: a scenario on tags is
    // refused before anything is written.
    rejected(
        &[
            "sweep",
            "stereo",
            "--mode",
            "physics",
            "--scenario",
            "examples/stereo-tags/stereo-tags.toml",
            "--out",
            &out_arg,
        ],
        &["stereo.target = \"taught\"", "balls"],
    );
    assert!(!out.exists(), "the tag sweep left {out:?} behind");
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

/// `detect --tags FAMILY` lists the tags of that family with their ids and
/// corners, none of another family's, and names an unknown family.
#[test]
fn detect_lists_the_apriltags_of_a_png() {
    use servocell::vision::TagFamily;
    let dir = scratch("detect-tags");
    std::fs::create_dir_all(&dir).unwrap();
    let png = dir.join("tag.png");
    // tag25h9 id 7 at 6 px a cell with 20 px of white around: its border
    // square (cells 1 to 8 of 9) spans pixels 26 to 67, edges at 25.5 and
    // 67.5 (pixel centres at integers).
    let pattern = TagFamily::Tag25h9.pattern(7).unwrap();
    let (cell, margin) = (6u32, 20u32);
    let side = 2 * margin + cell * pattern.total_width;
    let image = image::RgbaImage::from_fn(side, side, |u, v| {
        let inside = |x: u32| (margin..margin + cell * pattern.total_width).contains(&x);
        let white = !(inside(u) && inside(v))
            || pattern.white
                [(((v - margin) / cell) * pattern.total_width + (u - margin) / cell) as usize];
        image::Rgba(if white {
            [255, 255, 255, 255]
        } else {
            [0, 0, 0, 255]
        })
    });
    image.save(&png).unwrap();
    let path = png.to_str().unwrap();
    let result = servocell(&["detect", path, "--tags", "tag25h9"]);
    assert_succeeded(&result);
    let report: serde_json::Value = serde_json::from_slice(&result.stdout).unwrap();
    let tags = report["tags"].as_array().unwrap();
    assert_eq!(tags.len(), 1, "{report}");
    assert_eq!(
        (tags[0]["id"].as_u64(), tags[0]["family"].as_str()),
        (Some(7), Some("tag25h9"))
    );
    let corner = |k: usize, axis: usize| tags[0]["corners"][k][axis].as_f64().unwrap();
    // The first corner is the bottom-left as printed.
    assert!(
        (corner(0, 0) - 25.5).abs() < 0.05 && (corner(0, 1) - 67.5).abs() < 0.05,
        "{tags:?}"
    );
    let other = servocell(&["detect", path, "--tags", "tag36h11"]);
    assert_succeeded(&other);
    let report: serde_json::Value = serde_json::from_slice(&other.stdout).unwrap();
    assert_eq!(report["tags"], serde_json::json!([]));
    let unknown = servocell(&["detect", path, "--tags", "tag99h1"]);
    let message = String::from_utf8_lossy(&unknown.stderr);
    assert!(
        !unknown.status.success() && message.contains("tag99h1") && message.contains("tag36h11"),
        "{message}"
    );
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

/// [`interrupt_when`] for a sweep, once a case is in its journal (the work
/// is under way, most cases still to run); its summary.md says it was cut
/// short.
fn interrupt_sweep(args: &[&str], out: &Path) {
    interrupt_when(args, out, "a finished case in the sweep's journal", |out| {
        journal_cases(out) >= 1
    });
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("**Interrupted**"), "{summary}");
}

#[test]
fn an_interrupted_sweep_writes_complete_files_that_say_so() {
    let out = scratch("interrupted");
    interrupt_sweep(
        &["sweep", "stereo", "--points", "400", "--no-early-exit"],
        &out,
    );
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let rows = csv.lines().count() - 1;
    assert!(
        csv.starts_with("law,type,angle_deg,converged,total\n") && rows < 1344,
        "{rows} rows"
    );
    assert!(image::open(out.join("convergence.png")).is_ok());
    // Cells whose cases did not run say so: never a made-up 0 %.
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    let fig3 = summary
        .split("Fig. 3")
        .nth(1)
        .and_then(|rest| rest.split("\n## ").next())
        .unwrap();
    assert!(
        fig3.contains("not run") || fig3.contains("types)"),
        "{fig3}"
    );
    assert!(leftovers(&out).is_empty(), "{:?}", leftovers(&out));
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_burst_of_interrupts_on_a_sweep_exits_130_whatever_it_lands_on() {
    // The first SIGINT asks the sweep to stop between cases and write its
    // outputs; the ones after it land before that writing (the sweep then
    // quits at once, src/cancel.rs), during it or after it (two used to
    // end with exit 0). Every case: exit 130, no temporary file, the
    // journal whole, and the outputs either not begun or complete and
    // saying the sweep was cut short.
    let out = scratch("interrupted-burst");
    let mut child = spawn(
        &["sweep", "stereo", "--points", "400", "--no-early-exit"],
        &out,
    );
    wait_for(&mut child, "a finished case in the sweep's journal", || {
        journal_cases(&out) >= 1
    });
    for _ in 0..20 {
        signal(&child, "INT");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let result = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(130), "{stderr}");
    assert!(leftovers(&out).is_empty(), "{:?}", leftovers(&out));
    assert!(journal_cases(&out) >= 1);
    let journal = std::fs::read_to_string(out.join("cases.jsonl")).unwrap();
    assert!(journal.ends_with('\n'), "a journal line cut short");
    if let Ok(summary) = std::fs::read_to_string(out.join("summary.md")) {
        assert!(summary.contains("**Interrupted**"), "{summary}");
        assert!(image::open(out.join("convergence.png")).is_ok());
    }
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
    std::fs::write(&bad, "[stereo]\nerror_angle_deg = 100.0\n").unwrap();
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
        stderr.lines().any(|l| l.contains("stereo.error_angle_deg")),
        "{stderr}"
    );
    assert!(!elsewhere.exists());
    let _ = std::fs::remove_dir_all(&out);
}

/// `render` takes the same `--set` overrides as `run`: one changes the
/// picture, a bad one is the same one-line error naming the key.
#[test]
fn render_takes_the_set_overrides_of_run() {
    let plain = scratch("render-set-plain");
    assert_succeeded(&servocell(&["render", "--out", plain.to_str().unwrap()]));
    let magenta = scratch("render-set-magenta");
    assert_succeeded(&servocell(&[
        "render",
        "--set",
        "table.rgb=[1.0, 0.0, 1.0]",
        "--out",
        magenta.to_str().unwrap(),
    ]));
    let read = |dir: &PathBuf| std::fs::read(dir.join("stereo_left.png")).unwrap();
    assert_ne!(read(&plain), read(&magenta), "the override was not applied");
    let bad = scratch("render-set-bad");
    rejected(
        &[
            "render",
            "--set",
            "stereo.law=newton",
            "--out",
            bad.to_str().unwrap(),
        ],
        &["stereo.law", "newton"],
    );
    assert!(!bad.exists());
    let _ = std::fs::remove_dir_all(&plain);
    let _ = std::fs::remove_dir_all(&magenta);
}

#[test]
fn an_interrupted_eye_in_hand_sweep_writes_complete_files_that_say_so() {
    let out = scratch("hybrid-interrupted");
    interrupt_sweep(
        &["sweep", "eye-in-hand", "--trials", "400", "--no-early-exit"],
        &out,
    );
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert!(csv.starts_with("law,level,success,total\n"), "{csv}");
    let _ = std::fs::remove_dir_all(&out);
}

/// A file and `--set`s in the old spellings run as in the new ones, with
/// one note per old spelling on stderr naming the new one; the outputs
/// write the new spellings.
#[test]
fn old_spellings_run_with_a_deprecation_note_each() {
    let out = scratch("old-spellings");
    std::fs::create_dir_all(&out).unwrap();
    let file = out.join("old.toml");
    let wrist = include_str!("../../assets/wrist.toml");
    assert!(wrist.contains("\n[eye_in_hand]\n") && wrist.contains("kind = \"eye-in-hand\""));
    let old = wrist
        .replace("\n[eye_in_hand]\n", "\n[malis]\n")
        .replace("kind = \"eye-in-hand\"", "kind = \"wrist\"")
        .replace("law = \"malis-transpose\"", "law = \"hybrid-26\"");
    std::fs::write(&file, old).unwrap();
    let run_dir = out.join("run");
    let result = servocell(&[
        "run",
        file.to_str().unwrap(),
        "--set",
        "malis.lambda_v=0.2",
        "--set",
        "task.duration_s=0.2",
        "--out",
        run_dir.to_str().unwrap(),
    ]);
    assert_succeeded(&result);
    let stderr = String::from_utf8_lossy(&result.stderr);
    let notes: Vec<&str> = stderr
        .lines()
        .filter(|line| line.starts_with("warning:") && line.contains("is deprecated"))
        .collect();
    for (old, new) in [
        ("task.kind = \"wrist\"", "task.kind = \"eye-in-hand\""),
        ("[malis]", "[eye_in_hand]"),
        (
            "eye_in_hand.law = \"hybrid-26\"",
            "eye_in_hand.law = \"malis-transpose\"",
        ),
        ("--set malis.lambda_v", "--set eye_in_hand.lambda_v"),
    ] {
        assert!(
            notes.iter().any(|n| n.contains("old.toml")
                && n.contains(old)
                && n.ends_with(&format!("write {new}"))),
            "no note for {old}:\n{stderr}"
        );
    }
    assert_eq!(notes.len(), 4, "{stderr}");
    let summary = std::fs::read_to_string(run_dir.join("summary.json")).unwrap();
    assert!(
        summary.contains("\"eye-in-hand\"") && summary.contains("\"malis-transpose\""),
        "{summary}"
    );
    assert!(
        !summary.contains("hybrid-26") && !summary.contains("\"kind\": \"wrist\""),
        "{summary}"
    );
    // The new spellings print no note.
    let quiet = servocell(&[
        "run",
        "wrist",
        "--set",
        "task.duration_s=0.2",
        "--out",
        run_dir.to_str().unwrap(),
        "--overwrite",
    ]);
    assert_succeeded(&quiet);
    assert!(
        !String::from_utf8_lossy(&quiet.stderr).contains("deprecated"),
        "{}",
        String::from_utf8_lossy(&quiet.stderr)
    );
    let _ = std::fs::remove_dir_all(&out);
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
    assert_eq!(summary["scenario"]["stereo"]["error_angle_deg"], 11.0);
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
        "image_plane.png",
    ] {
        assert!(image::open(out.join(plot)).is_ok(), "{plot}");
    }
    // The animation: every third of the 16 frame sets (the saved ones), the
    // three cameras side by side at half size under the three-line caption.
    let (size, frames) = decode_animation(&out.join("animation.gif"));
    assert_eq!(size, (3 * 320, 240 + 68));
    assert_eq!(frames, 6);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["frames_animated"], 6);
    // One line per stereo camera per cycle, both cameras every cycle.
    let features = std::fs::read_to_string(out.join("features.csv")).unwrap();
    assert!(features.starts_with("t_s,camera,feature,u_px,v_px,u_star_px,v_star_px\n"));
    assert_eq!(features.lines().count() - 1, 2 * 16, "{features}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn run_rejects_a_bad_override_naming_the_key() {
    let out = scratch("run-bad");
    for (assignment, named) in [
        ("stereo.lw=1", "lw"),
        ("stereo.law=newton", "stereo.law"),
        ("runtime.camera_hz=-30", "runtime.camera_hz"),
        ("runtime.animation_shrink=0", "runtime.animation_shrink"),
        ("runtime.animation_stride=-1", "runtime.animation_stride"),
        ("runtime.rerun=run.txt", "runtime.rerun"),
        (
            "runtime.rerun_image_stride=-1",
            "runtime.rerun_image_stride",
        ),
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
    // PNGs at the animation's stride: in lockstep a frame set goes to the
    // animation before the PNG writer, so frame set 3's PNG on disk means
    // two frame sets (0 and 3) were handed to the animation.
    interrupt_when(
        &[
            "run",
            &stereo_asset(),
            "--set",
            "task.duration_s=120",
            "--set",
            "task.settle_s=0",
            "--set",
            "runtime.frame_stride=3",
            "--set",
            "runtime.animation_stride=3",
            "--set",
            "runtime.animation_shrink=2",
        ],
        &out,
        "frame set 3 saved as PNG",
        |out| saved_frame(out, 3),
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
    // A whole animation of what ran: every frame set handed over is in it,
    // at half size here, and no temporary file is left.
    let (size, frames) = decode_animation(&out.join("animation.gif"));
    assert_eq!(size, (3 * 320, 240 + 68));
    assert!(frames > 1, "{frames}");
    assert_eq!(summary["frames_animated"].as_u64(), Some(frames));
    assert_eq!(leftovers(&out), Vec::<PathBuf>::new());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_realtime_run_animates_the_frame_sets_its_writer_took() {
    // Realtime: the camera thread hands frame sets over without waiting
    // and the control thread the rows; the animation holds every frame set
    // handed over.
    let out = scratch("run-realtime-animation");
    let o = out.to_str().unwrap();
    let asset = stereo_asset();
    assert_succeeded(&servocell(&[
        "run",
        asset.as_str(),
        "--out",
        o,
        "--set",
        "runtime.mode=realtime",
        "--set",
        "task.duration_s=1.0",
        "--set",
        "runtime.frame_stride=0",
        "--set",
        "runtime.animation_shrink=4",
    ]));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let (size, frames) = decode_animation(&out.join("animation.gif"));
    assert_eq!(size, (3 * 160, 120 + 68));
    assert!(frames > 5, "{frames} frames");
    assert_eq!(summary["frames_animated"].as_u64(), Some(frames));
    let _ = std::fs::remove_dir_all(&out);
}

/// A build without the `rerun` feature refuses a recording, the flag's and
/// the scenario key's alike, saying how to build one, before it writes
/// anything.
#[cfg(not(feature = "rerun"))]
#[test]
fn a_build_without_rerun_refuses_a_recording_saying_how_to_build_one() {
    let out = scratch("run-no-rerun");
    let o = out.to_str().unwrap();
    let asset = stereo_asset();
    for args in [
        vec!["run", &asset, "--out", o, "--rerun", "run.rrd"],
        vec!["run", &asset, "--out", o, "--set", "runtime.rerun=run.rrd"],
    ] {
        let result = servocell(&args);
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains("built without the rerun feature: cargo build --features rerun"),
            "{args:?}: {stderr}"
        );
        assert!(!out.exists(), "{args:?} wrote output");
        assert!(!Path::new("run.rrd").exists());
    }
}

/// The logical screen size and frame count of the GIF at `path`, every
/// frame decoded.
fn decode_animation(path: &Path) -> ((u32, u32), u64) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options.read_info(std::io::BufReader::new(file)).unwrap();
    let size = (u32::from(decoder.width()), u32::from(decoder.height()));
    let mut frames = 0;
    while let Some(frame) = decoder.read_next_frame().unwrap() {
        assert!(u32::from(frame.left) + u32::from(frame.width) <= size.0);
        assert!(u32::from(frame.top) + u32::from(frame.height) <= size.1);
        frames += 1;
    }
    (size, frames)
}

// ---------------------------------------------------------------------------
// Reliability (issue #12): no panic, abort, hang or half-written file on any
// input.

/// Runs `args`, expects exit code 2 and one line of stderr containing every
/// one of `named`; returns the line.
fn rejected(args: &[&str], named: &[&str]) -> String {
    let result = servocell(args);
    let stderr = String::from_utf8_lossy(&result.stderr).to_string();
    assert_eq!(result.status.code(), Some(2), "{args:?}: {stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "{args:?}: {stderr}");
    for name in named {
        assert!(
            stderr.contains(name),
            "{args:?} does not name {name}: {stderr}"
        );
    }
    stderr
}

#[test]
fn count_and_size_flags_are_bounded_naming_the_flag_and_the_range() {
    let out = scratch("bounds");
    let o = out.to_str().unwrap();
    let png = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/img/cell-stereo-left.png");
    for (args, named) in [
        (
            vec!["detect", png, "--repeat", "18446744073709551615"],
            vec!["--repeat", "1 to 10000"],
        ),
        (
            vec!["sweep", "stereo", "--points", "10000000000", "--out", o],
            vec!["--points", "1 to 1000000"],
        ),
        (
            vec![
                "sweep", "stereo", "--mode", "physics", "--starts", "5000", "--out", o,
            ],
            vec!["--starts", "1 to 1000"],
        ),
        (
            vec![
                "sweep",
                "stereo-offset",
                "--directions",
                "100000",
                "--out",
                o,
            ],
            vec!["--directions", "1 to 1000"],
        ),
        (
            vec![
                "sweep",
                "eye-in-hand",
                "--trials",
                "1000000000000",
                "--out",
                o,
            ],
            vec!["--trials", "1 to 100000"],
        ),
        (
            vec!["sweep", "stereo", "--angles", "0:89:0.001", "--out", o],
            vec!["--angles", "1000"],
        ),
        (
            vec![
                "sweep",
                "stereo-offset",
                "--offsets",
                "0:100:0.0001",
                "--out",
                o,
            ],
            vec!["--offsets", "1000"],
        ),
        (
            vec!["sweep", "stereo", "--focal", "1e12", "--out", o],
            vec!["--focal", "100000"],
        ),
    ] {
        rejected(&args, &named);
    }
    let many_levels: Vec<String> = (0..=200).map(|i| format!("{}", i as f64 / 200.0)).collect();
    rejected(
        &[
            "sweep",
            "eye-in-hand",
            "--levels",
            &many_levels.join(","),
            "--out",
            o,
        ],
        &["--levels", "100"],
    );
    assert!(!out.exists());
}

#[test]
fn step_and_duration_flags_are_bounded_so_no_sweep_hangs() {
    let out = scratch("steps");
    let o = out.to_str().unwrap();
    for (flags, named) in [
        (
            vec!["--dt", "1e-9", "--no-early-exit"],
            vec!["--dt", "0.0001 to 0.1"],
        ),
        (vec!["--t-max", "1e300"], vec!["--t-max", "3600"]),
        (vec!["--dt", "1000"], vec!["--dt", "much shorter"]),
        (
            vec!["--dt", "0.0001", "--t-max", "3600"],
            vec!["--t-max", "--dt", "RK4 steps"],
        ),
        (vec!["--vmax", "inf"], vec!["--vmax"]),
    ] {
        let mut args = vec!["sweep", "stereo", "--out", o];
        args.extend(flags);
        rejected(&args, &named);
    }
    rejected(
        &["sweep", "eye-in-hand", "--dt", "1e-300", "--out", o],
        &["--dt"],
    );
    assert!(!out.exists());
    // The largest step allowed still integrates the loops correctly.
    let result = servocell(&[
        "sweep", "stereo", "--dt", "0.1", "--points", "20", "--angles", "0:0:1", "--types",
        "-y/+y", "--out", o,
    ]);
    assert_succeeded(&result);
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert_eq!(csv.matches(",20,20").count(), 4, "{csv}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn the_flags_bounds_and_messages_are_the_librarys_own_check() {
    use servocell::experiment::eye_in_hand::EyeInHandSweepParams;
    use servocell::experiment::stereo::{OffsetSweep, PointPlant, RotationParams, RotationSweep};
    let help = |sweep: &str| {
        String::from_utf8_lossy(&servocell(&["sweep", sweep, "--help"]).stdout).to_string()
    };
    // The help states the bounds the library checks.
    let stereo = help("stereo");
    for bound in [
        format!("{} to {}", PointPlant::MIN_DT_S, PointPlant::MAX_DT_S),
        format!("up to {}", PointPlant::MAX_T_MAX_S),
        format!("up to {}", PointPlant::MAX_VMAX_M_S),
        format!("1 to {}", RotationSweep::MAX_POINTS),
        format!("at most {} angles", RotationSweep::MAX_ANGLES),
        format!(
            "{} to {}",
            RotationParams::MIN_FOCAL_PX,
            RotationParams::MAX_FOCAL_PX
        ),
    ] {
        assert!(stereo.contains(&bound), "sweep stereo --help lacks {bound}");
    }
    let offset = help("stereo-offset");
    for bound in [
        format!("[0, {}]", OffsetSweep::MAX_OFFSET_CM),
        format!("1 to {}", OffsetSweep::MAX_DIRECTIONS),
    ] {
        assert!(
            offset.contains(&bound),
            "sweep stereo-offset --help lacks {bound}"
        );
    }
    let hybrid = help("eye-in-hand");
    for bound in [
        format!("1 to {}", EyeInHandSweepParams::MAX_TRIALS),
        format!(
            "{} to {}",
            EyeInHandSweepParams::MIN_DT_S,
            EyeInHandSweepParams::MAX_DT_S
        ),
        format!("most {}", EyeInHandSweepParams::MAX_LEVELS),
    ] {
        assert!(
            hybrid.contains(&bound),
            "sweep eye-in-hand --help lacks {bound}"
        );
    }
    // A value out of bounds is refused with the library's words for it.
    let out = scratch("library-bounds");
    let o = out.to_str().unwrap();
    let problem = |error: servocell::experiment::params::ParamError| error.problem.to_string();
    for (args, flag, message) in [
        (
            vec!["sweep", "stereo", "--dt", "0.5"],
            "--dt",
            problem(PointPlant::check_dt(0.5).unwrap_err()),
        ),
        (
            vec!["sweep", "stereo", "--points", "0"],
            "--points",
            problem(RotationSweep::check_points(0).unwrap_err()),
        ),
        (
            vec!["sweep", "stereo", "--angles", "0:95:95"],
            "--angles",
            RotationSweep::check_angles(&[0.0, 95.0])
                .unwrap_err()
                .to_string()
                .replace("angles: ", ""),
        ),
        (
            vec!["sweep", "eye-in-hand", "--dt", "0.6"],
            "--dt",
            problem(EyeInHandSweepParams::check_dt(0.6).unwrap_err()),
        ),
        (
            vec!["sweep", "eye-in-hand", "--levels", "0.5,0.5"],
            "--levels",
            EyeInHandSweepParams::check_levels(&[0.5, 0.5])
                .unwrap_err()
                .message_with(|param| format!("--{param}")),
        ),
    ] {
        let mut args = args;
        args.extend(["--out", o]);
        rejected(&args, &[flag, message.as_str()]);
    }
    assert!(!out.exists());
}

#[test]
fn negative_values_are_taken_as_values_not_flags() {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/urdf/servocell_arm.urdf");
    let result = servocell(&["inspect", urdf, "--joints", "-0.5,0.2,0.3,0.4,0.5,0.6"]);
    assert_succeeded(&result);
    let report: serde_json::Value = serde_json::from_slice(&result.stdout).unwrap();
    assert!(report["pose"]["position"][0].is_f64());
    let out = scratch("negative");
    let o = out.to_str().unwrap();
    // Out of range, but read as the flag's value and rejected by it.
    for (args, flag) in [
        (
            vec!["sweep", "stereo", "--angles", "-5:5:1", "--out", o],
            "--angles",
        ),
        (
            vec!["sweep", "stereo-offset", "--offsets", "-5:5:1", "--out", o],
            "--offsets",
        ),
        (
            vec!["sweep", "eye-in-hand", "--levels", "-0.5,0.5", "--out", o],
            "--levels",
        ),
        (
            vec!["sweep", "stereo", "--seed", "-1", "--out", o],
            "--seed",
        ),
        (
            vec!["sweep", "stereo", "--points", "-3", "--out", o],
            "--points",
        ),
        (
            vec!["sweep", "eye-in-hand", "--delta-ramp", "-1", "--out", o],
            "--delta-ramp",
        ),
    ] {
        let line = rejected(&args, &[flag]);
        assert!(!line.contains("unexpected argument"), "{line}");
    }
    assert!(!out.exists());
}

#[test]
fn duplicates_and_non_finite_values_are_errors_not_silent_results() {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/urdf/servocell_arm.urdf");
    let png = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/img/cell-stereo-left.png");
    rejected(
        &["detect", png, "--colors", "red,red"],
        &["--colors", "red", "twice"],
    );
    rejected(
        &["inspect", urdf, "--joints", "nan,inf,0,0,0,0"],
        &["--joints", "value 1", "finite"],
    );
    rejected(
        &["inspect", urdf, "--joints", "0,inf,0,0,0,0"],
        &["--joints", "value 2"],
    );
    let out = scratch("duplicates");
    let o = out.to_str().unwrap();
    rejected(
        &[
            "sweep",
            "stereo",
            "--laws",
            "local-newton,local-newton",
            "--out",
            o,
        ],
        &["--laws", "twice"],
    );
    rejected(
        &["sweep", "stereo", "--types", "-y/+y,-y/+y", "--out", o],
        &["--types", "twice"],
    );
    rejected(
        &["sweep", "eye-in-hand", "--levels", "0.5,0.5", "--out", o],
        &["--levels", "twice"],
    );
    assert!(!out.exists());
}

#[test]
fn every_parse_error_names_its_flag_and_a_bare_sweep_lists_its_subcommands() {
    let png = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/img/cell-stereo-left.png");
    rejected(&["detect", png, "--repeat", "-1"], &["--repeat"]);
    rejected(&["detect", png, "--repeat", "lots"], &["--repeat"]);
    rejected(&["inspect"], &["URDF"]);
    let result = servocell(&["sweep"]);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("choose one of stereo, stereo-offset, eye-in-hand")
            && stderr.contains("Usage: servocell sweep"),
        "{stderr}"
    );
    assert!(!stderr.contains("Reproduce the papers"), "{stderr}");
}

#[test]
fn a_failed_write_leaves_no_temporary_file() {
    let out = scratch("failed-write");
    // The plot's name is taken by a folder: the write fails at the end.
    std::fs::create_dir_all(out.join("convergence.png")).unwrap();
    let result = servocell(&[
        "sweep",
        "stereo",
        "--points",
        "3",
        "--angles",
        "0:0:1",
        "--types",
        "-y/+y",
        "--out",
        out.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("convergence.png"), "{stderr}");
    assert!(leftovers(&out).is_empty(), "{:?}", leftovers(&out));
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn an_output_folder_belongs_to_one_run() {
    let out = scratch("own-out");
    let o = out.to_str().unwrap();
    let asset = stereo_asset();
    let run = |duration: &str, extra: &[&str]| {
        let mut args = vec![
            "run",
            asset.as_str(),
            "--out",
            o,
            "--set",
            duration,
            "--set",
            "runtime.frame_stride=5",
        ];
        args.extend(extra);
        servocell(&args)
    };
    assert_succeeded(&run("task.duration_s=1.0", &[]));
    assert!(out.join("frames/wrist/000030.png").exists());
    // Again without --overwrite: refused, naming the outputs and the flag.
    let result = run("task.duration_s=0.5", &[]);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("--overwrite") && stderr.contains("summary.json"),
        "{stderr}"
    );
    // With it: the earlier run's later frames are gone.
    assert_succeeded(&run("task.duration_s=0.5", &["--overwrite"]));
    assert!(out.join("frames/wrist/000015.png").exists());
    assert!(!out.join("frames/wrist/000030.png").exists());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let on_disk = std::fs::read_dir(out.join("frames/wrist")).unwrap().count() as u64;
    assert_eq!(summary["frames_saved"].as_u64(), Some(on_disk));
    // A run that cannot start (the wrist task's object out of its goal
    // view: no reference image) leaves the earlier run's outputs in place,
    // --overwrite or not.
    let wrist = stereo_asset().replace("stereo.toml", "wrist.toml");
    let line = rejected(
        &[
            "run",
            &wrist,
            "--out",
            o,
            "--overwrite",
            "--set",
            "object.centre_xyz=[3.0, 3.0, 0.1]",
        ],
        &["reference image", "0 of 16 markers"],
    );
    assert!(out.join("summary.json").exists(), "{line}");
    assert!(out.join("frames/wrist/000015.png").exists(), "{line}");
    // The same for the other commands.
    rejected(&["render", "--out", o], &["--out", "--overwrite"]);
    rejected(
        &["sweep", "stereo", "--points", "2", "--out", o],
        &["--out", "--overwrite"],
    );
    // A live process's lock is respected; a dead one's is taken over. (The
    // holder is killed below; its sleep only has to outlast the refusal on
    // a slow machine.)
    let mut holder = Command::new("sleep").arg("600").spawn().unwrap();
    let lock = out.join(".servocell.lock");
    std::fs::write(&lock, format!("{}\n", holder.id())).unwrap();
    let line = rejected(
        &["render", "--out", o, "--overwrite"],
        &["in use", &holder.id().to_string()],
    );
    assert!(line.contains("--out"), "{line}");
    holder.kill().unwrap();
    holder.wait().unwrap();
    assert_succeeded(&servocell(&["render", "--out", o, "--overwrite"]));
    assert!(out.join("wrist.png").exists() && !out.join("summary.json").exists());
    assert!(leftovers(&out).is_empty(), "{:?}", leftovers(&out));
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_command_failing_after_its_folder_was_made_leaves_no_empty_folder() {
    let dir = scratch("bad-mesh");
    std::fs::create_dir_all(&dir).unwrap();
    let urdf = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/urdf/servocell_arm.urdf"
    ))
    .unwrap()
    .replacen(
        "<visual>",
        "<visual><geometry><mesh filename=\"missing/mesh.stl\"/></geometry></visual><visual>",
        1,
    );
    std::fs::write(dir.join("arm.urdf"), urdf).unwrap();
    let scenario = dir.join("scenario.toml");
    std::fs::write(&scenario, "[arm]\nurdf = \"arm.urdf\"\n").unwrap();
    let out = dir.join("out/deeper");
    for command in ["run", "render"] {
        let result = servocell(&[
            command,
            scenario.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{command}: {stderr}");
        assert!(!dir.join("out").exists(), "{command} left {out:?}");
    }
    // No adapter (a backend not compiled in): found after the folder was
    // claimed, which is removed again.
    for args in [
        vec!["run", "--out", out.to_str().unwrap()],
        vec!["render", "--out", out.to_str().unwrap()],
    ] {
        let result = Command::new(env!("CARGO_BIN_EXE_servocell"))
            .args(&args)
            .env("WGPU_BACKEND", "dx12")
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains("adapter"), "{args:?}: {stderr}");
        assert!(!dir.join("out").exists(), "{args:?} left {out:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn inspect_lists_the_urdf_warnings_naming_the_link() {
    let dir = scratch("inspect-warnings");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/urdf/servocell_arm.urdf"
    ))
    .unwrap();
    let good = "<inertia ixx=\"0.0123885\" ixy=\"0\" ixz=\"0\" iyy=\"0.0123885\" iyz=\"0\" izz=\"0.00984375\"/>";
    assert!(text.contains(good));
    let bad = "<inertia ixx=\"0.0001\" ixy=\"0\" ixz=\"0\" iyy=\"0.0001\" iyz=\"0\" izz=\"5.0\"/>";
    let urdf = dir.join("arm.urdf");
    std::fs::write(&urdf, text.replace(good, bad)).unwrap();
    let result = servocell(&["inspect", urdf.to_str().unwrap()]);
    assert_succeeded(&result);
    let report: serde_json::Value = serde_json::from_slice(&result.stdout).unwrap();
    let warnings = report["warnings"].as_array().unwrap();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert_eq!(warnings[0]["link"], "shoulder_link");
    assert!(
        warnings[0]["message"]
            .as_str()
            .unwrap()
            .contains("shoulder_link")
    );
    // The shipped arm is plausible.
    let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/urdf/servocell_arm.urdf");
    let report: serde_json::Value =
        serde_json::from_slice(&servocell(&["inspect", shipped]).stdout).unwrap();
    assert_eq!(report["warnings"], serde_json::json!([]));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_run_records_saturation_and_the_arm_model_in_its_log_and_summary() {
    let out = scratch("saturation");
    let result = servocell(&[
        "run",
        &stereo_asset(),
        "--out",
        out.to_str().unwrap(),
        "--set",
        "task.duration_s=0.3",
        "--set",
        "runtime.frame_stride=0",
    ]);
    assert_succeeded(&result);
    let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
    let header = log.lines().next().unwrap();
    assert!(header.ends_with(",saturated"), "{header}");
    let columns = header.split(',').count();
    for line in log.lines().skip(1) {
        assert_eq!(line.split(',').count(), columns, "{line}");
        let cell = line.rsplit(',').next().unwrap();
        assert!(
            cell.is_empty() || cell.split(';').all(|j| j.parse::<usize>().is_ok()),
            "{cell}"
        );
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["robot_warnings"], serde_json::json!([]));
    assert_eq!(summary["inertia_repairs"], serde_json::json!([]));
    assert_eq!(summary["saturated_rows"].as_array().unwrap().len(), 6);
    let _ = std::fs::remove_dir_all(&out);
}

/// A long run with every frame saved.
const LONG_RUN: [&str; 8] = [
    "--set",
    "task.duration_s=120",
    "--set",
    "task.settle_s=0",
    "--set",
    "runtime.frame_stride=1",
    "--set",
    "runtime.mode=lockstep",
];

#[test]
fn sigterm_and_sighup_stop_a_run_like_ctrl_c() {
    for name in ["TERM", "HUP"] {
        let out = scratch(&format!("sig{name}"));
        let asset = stereo_asset();
        let mut args = vec!["run", asset.as_str()];
        args.extend(LONG_RUN);
        let mut child = spawn(&args, &out);
        // The run is in its loop once its first frame set is saved.
        wait_for(&mut child, "the first frame set saved as PNG", || {
            saved_frame(&out, 0)
        });
        signal(&child, name);
        let result = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(130), "SIG{name}: {stderr}");
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["interrupted"], true, "SIG{name}");
        assert!(
            leftovers(&out).is_empty(),
            "SIG{name}: {:?}",
            leftovers(&out)
        );
        let _ = std::fs::remove_dir_all(&out);
    }
}

#[test]
fn an_early_or_repeated_interrupt_leaves_no_partial_file() {
    let asset = stereo_asset();
    let mut args = vec!["run", asset.as_str()];
    args.extend(LONG_RUN);
    // Early: the handler is installed first thing in main, so a signal
    // once the run has claimed its folder (before the renderer and the
    // loop are built), or while its first frame set is being saved, only
    // raises the flag: the run stops at the end of the cycle under way (its
    // first, for the former) and writes a complete summary. (A signal
    // before main runs at all cannot be caught: the test waits for what
    // the run writes, never a fixed time.)
    type Ready = fn(&Path) -> bool;
    let early: [(&str, Ready); 2] = [
        ("its folder claimed (its lock file)", |out| {
            out.join(".servocell.lock").exists()
        }),
        ("its first frame set being saved (frames/)", |out| {
            out.join("frames").is_dir()
        }),
    ];
    for (index, (what, ready)) in early.into_iter().enumerate() {
        let out = scratch(&format!("early-{index}"));
        let mut child = spawn(&args, &out);
        wait_for(&mut child, what, || ready(&out));
        signal(&child, "INT");
        let result = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(130), "{what}: {stderr}");
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["interrupted"], true, "{what}");
        assert_eq!(summary["stop_reason"], "interrupted", "{what}");
        assert!(leftovers(&out).is_empty(), "{what}: {:?}", leftovers(&out));
        let _ = std::fs::remove_dir_all(&out);
    }
    // A burst of interrupts: whatever the second one lands on (the work,
    // or the outputs being written), no temporary file stays and what was
    // written is complete.
    let out = scratch("burst");
    let mut child = spawn(&args, &out);
    wait_for(&mut child, "the first frame set saved as PNG", || {
        saved_frame(&out, 0)
    });
    // Spread over 150 ms so that later signals can land on the outputs
    // being written (what they land on is not asserted: every case must
    // end the same way).
    for _ in 0..10 {
        signal(&child, "INT");
        std::thread::sleep(std::time::Duration::from_millis(15));
    }
    let result = child.wait_with_output().unwrap();
    assert_eq!(result.status.code(), Some(130));
    assert!(leftovers(&out).is_empty(), "{:?}", leftovers(&out));
    if out.join("summary.json").exists() {
        let text = std::fs::read_to_string(out.join("summary.json")).unwrap();
        serde_json::from_str::<serde_json::Value>(&text).unwrap();
        let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
        assert!(log.ends_with('\n'));
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// Runs `servocell ARGS --out DIR` and checks it succeeded.
fn sweep_into(args: &[&str], dir: &Path) {
    let mut all = args.to_vec();
    let out = dir.to_str().unwrap().to_owned();
    all.extend(["--out", &out]);
    assert_succeeded(&servocell(&all));
}

/// `args` in one process and in `shards` shards merged by `servocell
/// report`: the files named in `same` are byte for byte equal.
fn shards_merge_to_one_process(name: &str, args: &[&str], shards: usize, same: &[&str]) {
    let whole = scratch(&format!("{name}-whole"));
    sweep_into(args, &whole);
    let dirs: Vec<PathBuf> = (0..shards)
        .map(|k| {
            let dir = scratch(&format!("{name}-shard{k}"));
            let shard = format!("{k}/{shards}");
            let mut with_shard = args.to_vec();
            with_shard.extend(["--shard", &shard]);
            sweep_into(&with_shard, &dir);
            dir
        })
        .collect();
    let merged = scratch(&format!("{name}-merged"));
    let mut report = vec!["report".to_owned()];
    report.extend(dirs.iter().rev().map(|d| d.display().to_string()));
    report.extend(["--out".to_owned(), merged.display().to_string()]);
    let report: Vec<&str> = report.iter().map(String::as_str).collect();
    assert_succeeded(&servocell(&report));
    for file in same {
        let one = std::fs::read(whole.join(file)).unwrap();
        assert!(one.len() > 40, "{name}: {file} is {} bytes", one.len());
        assert_eq!(
            one,
            std::fs::read(merged.join(file)).unwrap(),
            "{name}: {file} differs"
        );
    }
    let summary = std::fs::read_to_string(merged.join("summary.md")).unwrap();
    assert!(
        summary.contains("merged by `servocell report`"),
        "{summary}"
    );
    // A missing shard, a shard given twice, and a shard of other
    // parameters are refused, naming what is wrong, and nothing is written.
    let refused = scratch(&format!("{name}-refused"));
    let out = refused.display().to_string();
    let dir = |k: usize| dirs[k].display().to_string();
    let missing = rejected(&["report", &dir(0), "--out", &out], &["missing"]);
    assert!(
        missing.contains(&format!(
            "shards {} were not given",
            (1..shards)
                .map(|k| format!("{k}/{shards}"))
                .collect::<Vec<_>>()
                .join(", ")
        )),
        "{missing}"
    );
    rejected(
        &["report", &dir(0), &dir(1), &dir(0), "--out", &out],
        &["case 0 is in both"],
    );
    let other = scratch(&format!("{name}-other-seed"));
    let shard = format!("1/{shards}");
    sweep_into(
        &[args, &["--seed", "2", "--shard", &shard]].concat(),
        &other,
    );
    rejected(
        &[
            "report",
            &dir(0),
            &other.display().to_string(),
            "--out",
            &out,
        ],
        &["different sweeps", "seed is 1 against 2"],
    );
    assert!(!refused.exists());
    for dir in dirs.iter().chain([&whole, &merged, &other]) {
        let _ = std::fs::remove_dir_all(dir);
    }
}

#[test]
fn sweeps_in_shards_merged_by_report_equal_one_process_byte_for_byte() {
    shards_merge_to_one_process(
        "shard-stereo",
        &[
            "sweep",
            "stereo",
            "--points",
            "30",
            "--angles",
            "0:30:6",
            "--types",
            "-y/+y,+x/+x,-z/+z",
        ],
        3,
        &["results.csv", "convergence.png", "outward.png"],
    );
    shards_merge_to_one_process(
        "shard-offset",
        &[
            "sweep",
            "stereo-offset",
            "--points",
            "20",
            "--offsets",
            "0:20:10",
            "--directions",
            "3",
            "--laws",
            "global-newton,local-gradient",
        ],
        2,
        &["offset_results.csv", "offset.png"],
    );
    shards_merge_to_one_process(
        "shard-hybrid",
        &["sweep", "eye-in-hand", "--trials", "5", "--levels", "0,1"],
        4,
        &[
            "results.csv",
            "delta_results.csv",
            "success.png",
            "section4-26.csv",
            "section4-26-planned.csv",
        ],
    );
}

#[test]
fn shard_and_resume_flags_are_checked() {
    let out = scratch("shard-flags");
    let o = out.to_str().unwrap();
    for bad in ["3/3", "0/0", "1", "-1/2"] {
        rejected(
            &["sweep", "stereo", "--shard", bad, "--out", o],
            &["--shard"],
        );
    }
    rejected(
        &["sweep", "stereo", "--resume", "--overwrite", "--out", o],
        &["--resume", "--overwrite"],
    );
    rejected(
        &[
            "sweep",
            "eye-in-hand",
            "--section4-only",
            "--shard",
            "0/2",
            "--out",
            o,
        ],
        &["--section4-only"],
    );
    rejected(&["report", o, "--out", o], &["cases.jsonl"]);
    assert!(!out.exists());
}

/// The lines of a sweep's journal (header included).
fn journal_lines(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("cases.jsonl"))
        .map(|text| text.lines().count())
        .unwrap_or(0)
}

/// The finished cases in a sweep's journal while it runs: its whole lines
/// (ended by a newline; the last may be half written) but the header.
fn journal_cases(dir: &Path) -> usize {
    std::fs::read(dir.join("cases.jsonl")).map_or(0, |bytes| {
        bytes
            .iter()
            .filter(|&&byte| byte == b'\n')
            .count()
            .saturating_sub(1)
    })
}

#[test]
fn a_physics_sweep_stopped_by_sigterm_and_resumed_gives_the_same_results_file() {
    let dir = scratch("physics-resume");
    std::fs::create_dir_all(&dir).unwrap();
    // Short runs: the loop for 1.5 s of simulated time.
    let scenario = dir.join("short.toml");
    std::fs::write(&scenario, "[task]\nduration_s = 1.5\nsettle_s = 0.0\n").unwrap();
    let scenario = scenario.display().to_string();
    let args = [
        "sweep",
        "stereo",
        "--mode",
        "physics",
        "--scenario",
        &scenario,
        "--starts",
        "2",
        "--angles",
        "3:11:8",
        "--laws",
        "global-newton,local-newton",
    ];
    let whole = dir.join("whole");
    sweep_into(&args, &whole);
    let whole_csv = std::fs::read(whole.join("physics_results.csv")).unwrap();
    assert_eq!(String::from_utf8_lossy(&whole_csv).lines().count(), 9);

    // SIGTERM once two runs are in the journal: the run under way is
    // finished and kept, the rest is left for --resume.
    let cut = dir.join("cut");
    let mut child = spawn(&args, &cut);
    wait_for(&mut child, "two finished cases in the journal", || {
        journal_cases(&cut) >= 2
    });
    signal(&child, "TERM");
    let result = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(130), "{stderr}");
    let kept = journal_lines(&cut) - 1;
    assert!((2..8).contains(&kept), "{kept} cases kept: {stderr}");
    let summary = std::fs::read_to_string(cut.join("summary.md")).unwrap();
    assert!(summary.contains("**Interrupted**"), "{summary}");
    assert!(leftovers(&cut).is_empty(), "{:?}", leftovers(&cut));
    // A process killed outright leaves a torn last line: dropped on resume.
    let mut journal = std::fs::OpenOptions::new()
        .append(true)
        .open(cut.join("cases.jsonl"))
        .unwrap();
    std::io::Write::write_all(&mut journal, b"{\"case\":7,\"result\":{\"start_off").unwrap();
    drop(journal);

    // Other parameters are refused; the same ones finish the sweep.
    let mut other = args.to_vec();
    other[9] = "3:11:4";
    other.extend(["--resume"]);
    let refused = servocell(&[other.as_slice(), &["--out", cut.to_str().unwrap()]].concat());
    let refusal = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(2), "{refusal}");
    assert!(refusal.contains("angles_deg"), "{refusal}");
    let resumed = servocell(&[&args[..], &["--resume", "--out", cut.to_str().unwrap()]].concat());
    assert_succeeded(&resumed);
    let stderr = String::from_utf8_lossy(&resumed.stderr);
    assert!(
        stderr.contains(&format!("{kept} of its 8 cases are done")),
        "{stderr}"
    );
    assert_eq!(journal_lines(&cut), 9);
    assert_eq!(
        String::from_utf8_lossy(&std::fs::read(cut.join("physics_results.csv")).unwrap()),
        String::from_utf8_lossy(&whole_csv)
    );
    let summary = std::fs::read_to_string(cut.join("summary.md")).unwrap();
    assert!(!summary.contains("**Interrupted**"), "{summary}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A small stereo sweep's arguments, for the journal tests.
const SMALL_STEREO: [&str; 8] = [
    "sweep", "stereo", "--points", "4", "--angles", "0:4:2", "--types", "-y/+y",
];

/// An empty journal (what a kill between creating it and writing its
/// header leaves) and a header-only one both resume as a fresh start, and
/// give the table one process gives (issue #25).
#[test]
fn an_empty_or_header_only_journal_resumes_as_a_fresh_start() {
    let dir = scratch("empty-journal");
    let whole = dir.join("whole");
    assert_succeeded(&servocell(
        &[&SMALL_STEREO[..], &["--out", whole.to_str().unwrap()]].concat(),
    ));
    let expected = std::fs::read_to_string(whole.join("results.csv")).unwrap();
    let journal = std::fs::read_to_string(whole.join("cases.jsonl")).unwrap();
    let header = format!("{}\n", journal.lines().next().unwrap());
    for (name, content) in [("empty", String::new()), ("header-only", header)] {
        let cut = dir.join(name);
        std::fs::create_dir_all(&cut).unwrap();
        std::fs::write(cut.join("cases.jsonl"), content).unwrap();
        let resumed = servocell(
            &[
                &SMALL_STEREO[..],
                &["--resume", "--out", cut.to_str().unwrap()],
            ]
            .concat(),
        );
        assert_succeeded(&resumed);
        assert_eq!(
            std::fs::read_to_string(cut.join("results.csv")).unwrap(),
            expected,
            "{name}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--resume` on a folder that holds another sweep's journal names it from
/// the header, and `report` of two different sweeps does too, before any
/// case line is read as the wrong type; `--write-cases` never writes over
/// a journal (issue #25).
#[test]
fn a_foreign_journal_is_named_from_its_header_and_never_written_over() {
    let dir = scratch("foreign-journal");
    let hybrid = dir.join("hybrid");
    let h = hybrid.to_str().unwrap();
    assert_succeeded(&servocell(&[
        "sweep",
        "eye-in-hand",
        "--trials",
        "2",
        "--levels",
        "0",
        "--out",
        h,
    ]));
    let journal_before = std::fs::read(hybrid.join("cases.jsonl")).unwrap();
    let resumed = servocell(&[&SMALL_STEREO[..], &["--resume", "--out", h]].concat());
    let stderr = String::from_utf8_lossy(&resumed.stderr);
    assert_eq!(resumed.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("holds another sweep") && stderr.contains("'eye-in-hand'"),
        "{stderr}"
    );
    assert!(!stderr.contains("not a case line"), "{stderr}");

    let stereo = dir.join("stereo");
    assert_succeeded(&servocell(
        &[&SMALL_STEREO[..], &["--out", stereo.to_str().unwrap()]].concat(),
    ));
    let merged = dir.join("merged");
    let report = servocell(&[
        "report",
        stereo.to_str().unwrap(),
        h,
        "--out",
        merged.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&report.stderr);
    assert_eq!(report.status.code(), Some(2), "{stderr}");
    assert!(!stderr.contains("not a case line"), "{stderr}");
    assert!(stderr.contains("'eye-in-hand'"), "{stderr}");
    assert!(!merged.exists());

    let journal = hybrid.join("cases.jsonl");
    let write = servocell(&[
        "sweep",
        "eye-in-hand",
        "--trials",
        "2",
        "--levels",
        "0",
        "--write-cases",
        journal.to_str().unwrap(),
        "--out",
        dir.join("unused").to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&write.stderr);
    assert_eq!(write.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("--write-cases") && stderr.contains("journal"),
        "{stderr}"
    );
    assert_eq!(std::fs::read(&journal).unwrap(), journal_before);
    let _ = std::fs::remove_dir_all(&dir);
}

/// An unknown camera name in a scenario is refused with the names there
/// are (issue #25: the message was cut off).
#[test]
fn an_unknown_camera_name_lists_the_scenario_cameras() {
    let out = scratch("unknown-camera");
    let result = servocell(&[
        "run",
        "stereo",
        "--set",
        "faults.occlusion_start_s=0.5",
        "--set",
        "faults.occlusion_camera=nope",
        "--out",
        out.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("faults.occlusion_camera")
            && stderr.contains("\"nope\"")
            && stderr.contains("\"stereo_left\""),
        "{stderr}"
    );
    assert!(!out.exists());
}

/// `package://` meshes resolve from inside the package's own folder, the
/// ROS habit (`cd my_pkg && servocell inspect urdf/arm.urdf`), and from
/// inside its `urdf/` folder; a missing one names the absolute folder
/// searched (issue #25).
#[test]
fn package_paths_resolve_from_inside_the_package() {
    let dir = scratch("package-cwd");
    let package = dir.join("my_pkg");
    std::fs::create_dir_all(package.join("urdf")).unwrap();
    std::fs::create_dir_all(package.join("meshes")).unwrap();
    // A one-triangle ASCII STL.
    std::fs::write(
        package.join("meshes/link.stl"),
        "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0.1 0 0\nvertex 0 0.1 0\nendloop\nendfacet\nendsolid t\n",
    )
    .unwrap();
    let urdf = |mesh: &str| {
        format!(
            r#"<robot name="one"><link name="base"/><link name="arm"><visual><geometry><mesh filename="{mesh}"/></geometry></visual></link>
<joint name="j" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint></robot>"#
        )
    };
    std::fs::write(
        package.join("urdf/arm.urdf"),
        urdf("package://my_pkg/meshes/link.stl"),
    )
    .unwrap();
    std::fs::write(
        package.join("urdf/missing.urdf"),
        urdf("package://my_pkg/meshes/none.stl"),
    )
    .unwrap();
    let inspect = |cwd: &Path, file: &str| {
        Command::new(env!("CARGO_BIN_EXE_servocell"))
            .args(["inspect", file])
            .current_dir(cwd)
            .env_remove("SERVOCELL_PACKAGE_PATH")
            .env_remove("ROS_PACKAGE_PATH")
            .output()
            .unwrap()
    };
    assert_succeeded(&inspect(&package, "urdf/arm.urdf"));
    assert_succeeded(&inspect(&package.join("urdf"), "arm.urdf"));
    let missing = inspect(&package.join("urdf"), "missing.urdf");
    let stderr = String::from_utf8_lossy(&missing.stderr);
    assert_eq!(missing.status.code(), Some(2), "{stderr}");
    let searched = format!("{} and its ancestors", package.join("urdf").display());
    assert!(stderr.contains(&searched), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A scenario argument that is neither a file nor a shipped scenario's name
/// is refused naming the shipped ones; a shipped name runs from any folder
/// (issue #23).
#[test]
fn shipped_scenarios_go_by_name() {
    let out = scratch("shipped-name");
    let o = out.to_str().unwrap();
    let refused = servocell(&["run", "no-such-scenario", "--out", o]);
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("no-such-scenario") && stderr.contains("stereo, wrist"),
        "{stderr}"
    );
    assert!(!out.exists());
    let elsewhere = scratch("shipped-name-cwd");
    std::fs::create_dir_all(&elsewhere).unwrap();
    let run = Command::new(env!("CARGO_BIN_EXE_servocell"))
        .args([
            "run",
            "wrist",
            "--set",
            "task.duration_s=0.3",
            "--out",
            "run",
        ])
        .current_dir(&elsewhere)
        .output()
        .unwrap();
    assert_succeeded(&run);
    let summary = std::fs::read_to_string(elsewhere.join("run/summary.json")).unwrap();
    assert!(summary.contains("\"wrist\""), "{summary}");
    let _ = std::fs::remove_dir_all(&elsewhere);
}
