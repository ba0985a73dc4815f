//! Target 8: the hybrid sweep's case files (`sweep eye-in-hand --write-cases
//! FILE` writes one, `sweep eye-in-hand --cases FILE` evaluates one: the scene
//! of Malis's Section 4 and, a line each, the cases' start poses and
//! believed calibrations).
//!
//! The files mutated are real ones, written at start-up by two tiny sweeps
//! ([`generate`]). Most cases evaluate the mutated file with `--cases`
//! (steps of 0.02 s and more: a finer step is legitimately slow); one in ten
//! runs `--write-cases` onto it instead (it is written over unless it reads
//! as a sweep's journal, which is refused).

use std::path::Path;

use crate::jsonl;
use crate::mutate::{self, Gen};
use crate::runner::{self, Limits};
use crate::{Case, Target};

/// The sweeps whose case files seed this target: exact errors at levels 0
/// and 1, and errors drawn up to level 0.5.
const WRITERS: &[&[&str]] = &[
    &[
        "sweep", "hybrid", "--trials", "2", "--levels", "0,1", "--deltas", "0.1", "--dt", "0.1",
    ],
    &[
        "sweep", "hybrid", "--trials", "2", "--levels", "0.5", "--deltas", "0.1", "--dt", "0.1",
        "--errors", "up-to", "--seed", "7",
    ],
];

/// The case files [`WRITERS`] write, run in `work`.
pub fn generate(bin: &Path, work: &Path, limits: Limits) -> Result<Vec<String>, String> {
    let mut files = Vec::new();
    for (i, writer) in WRITERS.iter().enumerate() {
        let dir = work.join(format!("cases-{i}"));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let mut args: Vec<String> = writer.iter().map(|s| s.to_string()).collect();
        args.extend(["--write-cases", "cases.jsonl", "--out", "out"].map(str::to_owned));
        let outcome = runner::run(bin, &dir, &args, None, &[], limits);
        match (
            outcome.code,
            std::fs::read_to_string(dir.join("cases.jsonl")),
        ) {
            (Some(0), Ok(text)) if text.lines().count() > 1 => files.push(text),
            (_, text) => {
                return Err(format!(
                    "the seed case file of `servocell {}` ({}): {}",
                    args.join(" "),
                    outcome.describe(),
                    match text {
                        Ok(text) => format!("{} lines", text.lines().count()),
                        Err(e) => e.to_string(),
                    }
                ));
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
    Ok(files)
}

/// The keys of a case file worth changing most.
const PREFERRED: &[&str] = &[
    "fx",
    "fy",
    "cx",
    "cy",
    "skew",
    "points",
    "reference_point",
    "image_size",
    "quaternion_xyzw",
    "translation",
    "depth_scale",
    "case",
    "trial",
    "level",
    "magnitude",
    "format",
    "version",
    "scene",
    "intrinsics",
    "believed_intrinsics",
    "initial_world_from_camera",
];

/// Focal lengths and principal points at and past the cameras' bounds
/// (1 to 100000 px), in pixels and in metres.
const FOCAL: &[&str] = &[
    "1e-300", "0", "-0.0", "-1", "NaN", "1e300", "0.0042", "0.999", "1", "100000", "100000.1",
    "1e6", "5e-324", "-800", "800", "1e309",
];

/// Quaternions `[x, y, z, w]`: zero, off unit norm by more and less than
/// the 1e-9 accepted, huge, negative w (a valid one).
const QUATERNIONS: &[&str] = &[
    "[0,0,0,0]",
    "[0,0,0,1]",
    "[0,0,0,-1]",
    "[0,0,0,1.0000000001]",
    "[0,0,0,1.00000001]",
    "[0.5,0.5,0.5,0.5]",
    "[1,1,1,1]",
    "[1e300,0,0,0]",
    "[1e-300,0,0,0]",
    "[0,0,0]",
    "[0,0,0,1,0]",
];

/// Target 8: a mutated case file, evaluated or written over.
pub fn cases_case(g: &mut Gen, seeds: &[String]) -> Case {
    let base = g.pick(seeds);
    let foreign: Vec<String> = seeds
        .iter()
        .flat_map(|s| s.lines().take(2).map(str::to_owned))
        .chain(
            [
                r#"{"format":"servocell-sweep-cases","version":1,"servocell":"0.1.0","sweep":"hybrid","shard":"0/1","cases":1,"params":{}}"#,
                r#"{"format":"servocell-hybrid-cases","version":2,"scene":{}}"#,
                r#"{"format":"servocell-hybrid-cases","version":1}"#,
                "{}",
                "null",
            ]
            .map(str::to_owned),
        )
        .collect();
    let mut lines = mutate::lines(base);
    let rounds = *g.skewed(&[1usize, 1, 2, 3, 5, 8]);
    for _ in 0..rounds {
        mutate_cases(g, &mut lines, &foreign);
    }
    let mut bytes = lines.concat().into_bytes();
    if g.chance(0.12) {
        jsonl::mutate_file_bytes(g, &mut bytes);
    }
    let args: Vec<String> = if g.chance(0.1) {
        // written over: refused only when the file is a sweep's journal
        [
            "sweep",
            "hybrid",
            "--trials",
            "1",
            "--levels",
            "0",
            "--deltas",
            "0.1",
            "--dt",
            "0.1",
            "--write-cases",
            "input.jsonl",
            "--out",
            "out",
        ]
        .map(str::to_owned)
        .to_vec()
    } else {
        let file = if g.chance(0.02) {
            g.pick(&["/dev/null", ".", "missing.jsonl", "/", "/dev/zero"])
        } else {
            "input.jsonl"
        };
        let mut args: Vec<String> = ["sweep", "hybrid", "--cases", file, "--out", "out"]
            .map(str::to_owned)
            .to_vec();
        if g.chance(0.5) {
            args.extend([
                "--dt".into(),
                g.pick(&["0.02", "0.05", "0.1", "0.5"]).to_string(),
            ]);
        }
        if g.chance(0.3) {
            args.extend([
                "--motion-estimate".into(),
                g.pick(&["resection", "resection-depths", "two-view"])
                    .to_string(),
            ]);
        }
        if g.chance(0.2) {
            args.extend([
                "--ibvs-depth".into(),
                g.pick(&["current", "desired", "mean"]).to_string(),
            ]);
        }
        if g.chance(0.1) {
            args.extend([
                "--delta-ramp".into(),
                "0.05".into(),
                "--switching-22".into(),
            ]);
        }
        if g.chance(0.03) {
            args.push("--no-early-exit".into());
        }
        args
    };
    Case {
        target: Target::Cases,
        files: vec![("input.jsonl".into(), bytes)],
        args,
        out_dir: Some("out".into()),
        staged: Vec::new(),
    }
}

/// At most this many lines: every case runs five laws, about 0.1 s each
/// when it does not converge.
const MAX_LINES: usize = 24;

fn mutate_cases(g: &mut Gen, lines: &mut Vec<String>, foreign: &[String]) {
    if lines.is_empty() {
        lines.push(g.pick(foreign).clone() + "\n");
        return;
    }
    let any_line = |g: &mut Gen, lines: &Vec<String>| g.below(lines.len());
    match g.below(12) {
        0..=4 => {
            let i = any_line(g, lines);
            jsonl::mutate_line(g, &mut lines[i], PREFERRED);
        }
        5..=6 => {
            jsonl::mutate_lines(g, lines, foreign, MAX_LINES);
            lines.truncate(MAX_LINES);
        }
        // a focal length, principal point or skew at an edge
        7 => {
            let i = any_line(g, lines);
            let key = g.pick(&["fx", "fy", "cx", "cy", "skew"]);
            set_members(g, &mut lines[i], key, FOCAL);
        }
        // a quaternion of another norm, or a translation at an edge
        8 => {
            let i = any_line(g, lines);
            if g.chance(0.6) {
                set_members(g, &mut lines[i], "quaternion_xyzw", QUATERNIONS);
            } else {
                set_members(
                    g,
                    &mut lines[i],
                    "translation",
                    &[
                        "[0,0,0]",
                        "[1e300,0,0]",
                        "[0,0,-1e300]",
                        "[0,0,1e-300]",
                        "[0,0,100]",
                    ],
                );
            }
        }
        // the scene's points: coincident, collinear, coplanar, behind or on
        // the camera's plane, far, too few, many; the reference point
        9 => {
            let points = match g.below(9) {
                0 => ["[0,0,1]"; 8].join(","),
                1 => (0..8)
                    .map(|i| format!("[{},0,1]", i as f64 * 0.1))
                    .collect::<Vec<_>>()
                    .join(","),
                2 => (0..8)
                    .map(|i| format!("[{},{},1]", (i % 3) as f64 * 0.1, (i / 3) as f64 * 0.1))
                    .collect::<Vec<_>>()
                    .join(","),
                3 => (0..8)
                    .map(|i| format!("[{},{},-1]", (i % 3) as f64 * 0.1, (i / 3) as f64 * 0.1))
                    .collect::<Vec<_>>()
                    .join(","),
                4 => (0..8)
                    .map(|i| format!("[{},{},0]", (i % 3) as f64 * 0.1, (i / 3) as f64 * 0.1))
                    .collect::<Vec<_>>()
                    .join(","),
                5 => (0..8)
                    .map(|i| format!("[{},{},1e300]", i % 3, i / 3))
                    .collect::<Vec<_>>()
                    .join(","),
                6 => ["[0.1,0.2,1]"; 7].join(","),
                7 => (0..*g.skewed(&[9usize, 100, 10_000]))
                    .map(|i| {
                        format!(
                            "[{},{},1]",
                            (i % 100) as f64 * 0.001,
                            (i / 100) as f64 * 0.001
                        )
                    })
                    .collect::<Vec<_>>()
                    .join(","),
                _ => String::new(),
            };
            if points.is_empty() {
                let value = g.pick(&["0", "7", "8", "15", "16", "17", "-1", "1e20"]);
                jsonl::set_member(&mut lines[0], "reference_point", value);
            } else {
                jsonl::set_member(&mut lines[0], "points", &format!("[{points}]"));
            }
        }
        // the image size, the depth scale
        10 => {
            if g.chance(0.5) {
                let size = g.pick(&[
                    "[0,0]",
                    "[7,8]",
                    "[8,8]",
                    "[8192,8192]",
                    "[8193,480]",
                    "[4294967295,1]",
                    "[4294967296,1]",
                    "[-640,480]",
                    "[640]",
                    "[640,480,3]",
                    "{\"width\":640,\"height\":480}",
                ]);
                jsonl::set_member(&mut lines[0], "image_size", size);
            } else {
                let i = any_line(g, lines);
                let scale = g.pick(&["0", "-1", "5e-324", "1e-300", "1e300", "NaN", "1e309"]);
                jsonl::set_member(&mut lines[i], "depth_scale", scale);
            }
        }
        // huge counts: case and trial numbers, and many cases
        _ => {
            let i = any_line(g, lines);
            let key = g.pick(&["case", "trial", "level"]);
            jsonl::set_member(&mut lines[i], key, g.pick::<&str>(jsonl::EDGE_NUMBERS));
        }
    }
}

/// Sets one member `key` of `line` (a random one of those it has) to one of
/// `choices`.
fn set_members(g: &mut Gen, line: &mut String, key: &str, choices: &[&str]) {
    let members: Vec<jsonl::Value> = jsonl::values(line)
        .into_iter()
        .filter(|v| v.key.as_deref() == Some(key))
        .collect();
    if !members.is_empty() {
        let member = g.pick(&members).clone();
        line.replace_range(member.start..member.end, g.pick::<&str>(choices));
    }
}
