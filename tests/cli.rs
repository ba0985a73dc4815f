//! The `servocell` command line: help, bad input, and the files a sweep
//! writes.

use std::path::PathBuf;
use std::process::{Command, Output};

fn servocell(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_servocell"))
        .args(args)
        .output()
        .expect("the servocell binary runs")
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
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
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
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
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
