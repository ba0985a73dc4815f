//! Target 7: the journal of a sweep or the benchmark (`cases.jsonl` in its
//! `--out` folder), read back by `--resume` and by `servocell report`.
//!
//! The journals mutated are real ones: at start-up the harness runs each
//! of [`SWEEPS`] once (tiny sweeps, well under a second each) and keeps the
//! journal it writes ([`generate`]). A case places the mutated journal in
//! its `--out` folder (a staged file: servocell may rewrite it, so the
//! "nothing written on exit 2" check leaves it out) and runs the same
//! command with `--resume`, sometimes with other flags than the journal's
//! (a clean refusal), or `servocell report` on the folder.

use std::path::Path;

use crate::jsonl;
use crate::mutate::{self, Gen};
use crate::runner::{self, Limits};
use crate::{Case, Target};

/// A tiny sweep whose journal is fuzzed: its name, its flags (without
/// `--out` and `--resume`) and a flag and value that make it another sweep
/// than its journal's (the value replaces the flag's when it has one).
pub struct SweepSpec {
    pub name: &'static str,
    pub flags: &'static [&'static str],
    pub other_params: (&'static str, &'static str),
}

/// The sweeps: every journal kind (stereo, stereo-offset, hybrid, the
/// benchmark's stereo and eye-in-hand tasks) and both shards of a sharded
/// stereo sweep, each of a few cases that finish in well under a second.
pub const SWEEPS: &[SweepSpec] = &[
    SweepSpec {
        name: "stereo",
        flags: &[
            "sweep",
            "stereo",
            "--points",
            "1",
            "--angles",
            "0:4:2",
            "--types=-y/+y",
            "--laws",
            "local-newton,global-newton",
            "--t-max",
            "2",
        ],
        other_params: ("--seed", "2"),
    },
    SweepSpec {
        name: "stereo-offset",
        flags: &[
            "sweep",
            "stereo-offset",
            "--points",
            "1",
            "--offsets",
            "0:2:2",
            "--directions",
            "1",
            "--laws",
            "local-newton",
            "--t-max",
            "2",
        ],
        other_params: ("--vmax", "1"),
    },
    SweepSpec {
        name: "hybrid",
        flags: &[
            "sweep", "hybrid", "--trials", "1", "--levels", "0,0.5", "--deltas", "0.1", "--dt",
            "0.1",
        ],
        other_params: ("--errors", "up-to"),
    },
    SweepSpec {
        name: "benchmark-stereo",
        flags: &[
            "benchmark",
            "--quick",
            "--mode",
            "kinematic",
            "--trials",
            "1",
            "--tasks",
            "kim-stereo",
            "--laws",
            "local-newton",
        ],
        other_params: ("--trials", "2"),
    },
    SweepSpec {
        name: "benchmark-eye-in-hand",
        flags: &[
            "benchmark",
            "--quick",
            "--mode",
            "kinematic",
            "--trials",
            "1",
            "--tasks",
            "malis-section-4",
            "--laws",
            "malis-transpose,ibvs",
        ],
        other_params: ("--laws", "ibvs"),
    },
    SweepSpec {
        name: "stereo-shard-0",
        flags: &[
            "sweep",
            "stereo",
            "--points",
            "1",
            "--angles",
            "0:4:2",
            "--types=-y/+y",
            "--laws",
            "local-newton",
            "--t-max",
            "2",
            "--shard",
            "0/2",
        ],
        other_params: ("--seed", "2"),
    },
    SweepSpec {
        name: "stereo-shard-1",
        flags: &[
            "sweep",
            "stereo",
            "--points",
            "1",
            "--angles",
            "0:4:2",
            "--types=-y/+y",
            "--laws",
            "local-newton",
            "--t-max",
            "2",
            "--shard",
            "1/2",
        ],
        other_params: ("--seed", "2"),
    },
];

/// A sweep of [`SWEEPS`] with the journal it wrote.
pub struct SweepSeed {
    pub spec: &'static SweepSpec,
    pub journal: String,
}

/// Runs each of [`SWEEPS`] once in `work` and reads back its journal: the
/// seeds of this target. An error names the sweep and what servocell said.
pub fn generate(bin: &Path, work: &Path, limits: Limits) -> Result<Vec<SweepSeed>, String> {
    let mut seeds = Vec::new();
    for spec in SWEEPS {
        let dir = work.join(spec.name);
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let mut args: Vec<String> = spec.flags.iter().map(|s| s.to_string()).collect();
        args.extend(["--out".into(), "out".into()]);
        let outcome = runner::run(bin, &dir, &args, None, &[], limits);
        let journal = std::fs::read_to_string(dir.join("out/cases.jsonl"));
        match (outcome.code, journal) {
            (Some(0), Ok(journal)) if journal.lines().count() > 1 => seeds.push(SweepSeed {
                spec,
                journal: in_case_order(&journal),
            }),
            (_, journal) => {
                return Err(format!(
                    "the seed journal of `servocell {}` ({}): {}{}",
                    args.join(" "),
                    outcome.describe(),
                    match journal {
                        Ok(text) => format!("{} lines", text.lines().count()),
                        Err(e) => e.to_string(),
                    },
                    outcome
                        .stderr
                        .lines()
                        .next()
                        .map(|l| format!(" | {l}"))
                        .unwrap_or_default()
                ));
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
    Ok(seeds)
}

/// The journal with its case lines in id order: a sweep appends them in
/// the order they finish, which differs from run to run when cases run in
/// parallel, and the seeds must be the same every time.
fn in_case_order(journal: &str) -> String {
    let mut lines = mutate::lines(journal);
    if lines.is_empty() {
        return String::new();
    }
    let id = |line: &String| -> u64 {
        jsonl::values(line)
            .into_iter()
            .find(|v| v.key.as_deref() == Some("case"))
            .and_then(|v| line[v.start..v.end].parse().ok())
            .unwrap_or(u64::MAX)
    };
    lines[1..].sort_by_key(id);
    lines.concat()
}

/// Keys of the journals worth changing most: the header's (which decide
/// whether the journal is this sweep's) and the case lines' ids and counts
/// (which the report sums and divides by).
const PREFERRED: &[&str] = &[
    "case",
    "cases",
    "shard",
    "format",
    "version",
    "servocell",
    "sweep",
    "params",
    "result",
    "total",
    "converged",
    "left_view",
    "halted",
    "diverged",
    "counts",
    "laws",
    "outcome",
    "deltas",
    "success",
    "metrics",
    "stop",
    "time_to_converge_s",
    "trials",
    "points",
];

/// Shards as a header may name them, most of them wrong.
const SHARDS: &[&str] = &[
    "0/1",
    "1/2",
    "0/2",
    "2/2",
    "0/0",
    "1/0",
    "-1/2",
    "0/1000000",
    "0/1000001",
    "18446744073709551615/18446744073709551616",
    "1",
    "",
    "0/1/2",
    " 0 / 1 ",
];

/// Target 7: a mutated journal resumed (or merged by `report`).
pub fn journal_case(g: &mut Gen, seeds: &[SweepSeed]) -> Case {
    let index = g.below(seeds.len());
    let seed = &seeds[index];
    // lines of other files a line may be replaced by: the other journals'
    // headers and case lines, a hybrid case file's header, near misses
    let mut foreign: Vec<String> = Vec::new();
    for other in seeds {
        let mut lines = other.journal.lines();
        foreign.extend(lines.next().map(str::to_owned));
        foreign.extend(lines.next().map(str::to_owned));
    }
    foreign.extend(
        [
            r#"{"format":"servocell-hybrid-cases","version":1,"scene":{}}"#,
            r#"{"format":"servocell-sweep-cases","version":2}"#,
            r#"{"format":"servocell-sweep-cases","version":1,"servocell":"0.1.0","sweep":"stereo","shard":"0/1","cases":0,"params":null}"#,
            r#"{"case":0,"result":null}"#,
            r#"{"case":0}"#,
            "{}",
            "[]",
            "null",
            "\"servocell-sweep-cases\"",
        ]
        .map(str::to_owned),
    );
    let mut lines = mutate::lines(&seed.journal);
    let rounds = *g.skewed(&[1usize, 1, 2, 3, 5, 8]);
    for _ in 0..rounds {
        mutate_journal(g, &mut lines, &foreign);
    }
    let mut bytes = lines.concat().into_bytes();
    if g.chance(0.12) {
        jsonl::mutate_file_bytes(g, &mut bytes);
    }
    if g.chance(0.02) {
        // no newline in the first MiB: no header can be read
        bytes = vec![b' '; (1 << 20) + g.below(3) - 1];
    }
    let mut files = vec![("input.jsonl".to_owned(), bytes)];
    let mut staged = vec![("input.jsonl".to_owned(), "out/cases.jsonl".to_owned())];
    let shard_pair = seed.spec.name.starts_with("stereo-shard-");
    let (args, out_dir) = match g.below(20) {
        // `report` on the folder, and for a shard on its pair's (whole) one
        0..=3 => {
            let mut args: Vec<String> = vec!["report".into(), "out".into()];
            if shard_pair && g.chance(0.8) {
                let other = if seed.spec.name.ends_with('0') {
                    "stereo-shard-1"
                } else {
                    "stereo-shard-0"
                };
                if let Some(pair) = seeds.iter().find(|s| s.spec.name == other) {
                    files.push(("pair.jsonl".into(), pair.journal.clone().into_bytes()));
                    staged.push(("pair.jsonl".into(), "pair/cases.jsonl".into()));
                    args.push("pair".into());
                }
            }
            // the report next to the journal, or in a folder of its own
            if g.chance(0.5) {
                args.extend(["--out".into(), "out".into()]);
                (args, "out".to_owned())
            } else {
                args.extend(["--out".into(), "report".into()]);
                (args, "report".to_owned())
            }
        }
        // resumed with the flags of another sweep, or other parameters
        4 => {
            let other = &seeds[g.below(seeds.len())];
            (resume_args(other.spec.flags), "out".to_owned())
        }
        5 => {
            let (flag, value) = seed.spec.other_params;
            let mut flags: Vec<&str> = seed.spec.flags.to_vec();
            match flags.iter().position(|f| *f == flag) {
                Some(at) => flags[at + 1] = value,
                None => flags.extend([flag, value]),
            }
            (resume_args(&flags), "out".to_owned())
        }
        6 => {
            let shard = ["--shard".to_owned(), g.pick(SHARDS).to_string()];
            let flags: Vec<&str> = seed
                .spec
                .flags
                .iter()
                .copied()
                .take_while(|f| *f != "--shard")
                .collect();
            let mut args = resume_args(&flags);
            args.splice(args.len() - 3..args.len() - 3, shard);
            (args, "out".to_owned())
        }
        _ => (resume_args(seed.spec.flags), "out".to_owned()),
    };
    Case {
        target: Target::Journal,
        files,
        args,
        out_dir: Some(out_dir),
        staged,
    }
}

/// `flags`, then `--resume --out out`.
fn resume_args(flags: &[&str]) -> Vec<String> {
    flags
        .iter()
        .chain(&["--resume", "--out", "out"])
        .map(|s| s.to_string())
        .collect()
}

fn mutate_journal(g: &mut Gen, lines: &mut Vec<String>, foreign: &[String]) {
    if lines.is_empty() {
        lines.push(g.pick(foreign).clone() + "\n");
        return;
    }
    match g.below(14) {
        // a number of a case line changed to another of its type: the
        // journal still reads, and the report gets the value
        12 | 13 if lines.len() > 1 => {
            let i = 1 + g.below(lines.len() - 1);
            jsonl::replace_number_in_kind(g, &mut lines[i]);
        }
        // a value of the header (30%) or of a case line
        0..=4 => {
            let i = if lines.len() == 1 || g.chance(0.3) {
                0
            } else {
                1 + g.below(lines.len() - 1)
            };
            jsonl::mutate_line(g, &mut lines[i], PREFERRED);
        }
        5..=7 => jsonl::mutate_lines(g, lines, foreign, 400),
        // the header's shard, case count, version or sweep
        8 => {
            let (key, value) = match g.below(4) {
                0 => ("shard", format!("\"{}\"", g.pick(SHARDS))),
                1 => ("cases", g.pick(jsonl::EDGE_NUMBERS).to_string()),
                2 => (
                    "servocell",
                    g.pick(&["\"0.0.0\"", "\"\"", "\"0.1.0 \"", "null", "\"99.0.0\""])
                        .to_string(),
                ),
                _ => (
                    "sweep",
                    g.pick(&[
                        "\"stereo\"",
                        "\"stereo-offset\"",
                        "\"stereo-physics\"",
                        "\"hybrid\"",
                        "\"benchmark\"",
                        "\"\"",
                        "\"bogus\"",
                    ])
                    .to_string(),
                ),
            };
            jsonl::set_member(&mut lines[0], key, &value);
        }
        // a case line's id: past the end, another line's, off the shard
        9 if lines.len() > 1 => {
            let i = 1 + g.below(lines.len() - 1);
            let id = match g.below(4) {
                0 => g.pick(jsonl::EDGE_NUMBERS).to_string(),
                1 => format!("{}", g.below(lines.len() + 2)),
                2 => format!("{}", lines.len() - 1),
                _ => "1".to_owned(),
            };
            jsonl::set_member(&mut lines[i], "case", &id);
        }
        // a case line of one sweep in the journal of another
        10 if lines.len() > 1 => {
            let cases: Vec<&String> = foreign
                .iter()
                .filter(|l| l.starts_with("{\"case\""))
                .collect();
            if !cases.is_empty() {
                let line = (*g.pick(&cases)).clone() + "\n";
                let at = 1 + g.below(lines.len());
                lines.insert(at.min(lines.len()), line);
            }
        }
        // every case line gone, or all but one
        _ => {
            let keep = if g.chance(0.5) { 1 } else { 2 };
            lines.truncate(keep);
        }
    }
}
