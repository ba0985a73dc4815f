//! `servocell-fuzz`: a generated-input fuzzing harness for the `servocell`
//! binary (issue #12).
//!
//! cargo-fuzz needs a nightly toolchain, so this is a plain stable program
//! instead: it generates and mutates inputs for eight targets and runs the
//! servocell binary on each one as a child process, so that aborts, stack
//! overflows, hangs and runaway memory are caught as well as panics.
//!
//! ```text
//! servocell-fuzz --bin PATH [--seconds N] [--seed S] [--corpus-out DIR]
//!                [--targets scenario,set,urdf,png,calibration,lens,journal,cases]
//!                [--timeout SECS] [--max-memory MIB] [--max-inputs N]
//!                [--jobs N] [--case I] [--root DIR] [--verbose]
//! servocell-fuzz --bin PATH --minimize FAILURE_DIR [--timeout SECS] [--max-memory MIB]
//! ```
//!
//! The targets (taken in turn: case `i` is target `i mod 8`, or with
//! `--targets` the `i mod n`-th of the n named, in the order named):
//!
//! 1. `scenario`: `assets/default.toml`, `stereo.toml` and `wrist.toml`
//!    mutated (values replaced by edge numbers, wrong types and words of the
//!    schema, lines deleted and duplicated, unknown keys and sections,
//!    commented-out keys switched on, truncation, deep nesting, odd
//!    `arm.urdf` paths, stray bytes), run as `servocell run input.toml --set
//!    task.duration_s=0.2 --set runtime.frame_stride=0 --out out`.
//! 2. `set`: random `--set` assignments (the schema's dotted keys, read
//!    from `assets/default.toml`, and broken ones; values of every TOML
//!    type, nested, unicode, `=` missing) on `servocell run [scenario]`
//!    with the same cheap overrides.
//! 3. `urdf`: `urdf/servocell_arm.urdf` mutated (numbers to edge values,
//!    whole attributes, elements deleted and duplicated, cycles and missing
//!    links, joint types, deep nesting, long chains and huge element counts,
//!    broken XML and entities, primitives swapped for missing or garbage
//!    meshes), run as `servocell inspect input.urdf [--joints ..] [--tip ..]`
//!    and one time in five as `servocell run --set arm.urdf=input.urdf ...`.
//! 4. `png`: PNGs of every colour type and depth (noise, flat, discs,
//!    checkerboards, from 1x1 to 1200x900) written with the `png` crate,
//!    then often mutated (declared sizes up to 2^32-1 with the CRC fixed,
//!    IHDR fields, bytes inside chunks with the CRC fixed, chunks duplicated,
//!    dropped or invented, lying lengths, truncation), run as `servocell
//!    detect input.png [--colors ..] [--repeat ..]`.
//! 5. `calibration`: the calibration files of `tests/data/calibration/`
//!    (OpenCV YAML with and without `%YAML:1.0`, OpenCV XML, ROS
//!    `camera_info`) mutated (edge numbers in YAML's and XML's spellings:
//!    0, -0, 1e-300, 1e300, `.nan`, `nan`, image sizes past 8192 and u32,
//!    negative sizes, fx in metres like 0.0042; wrong types and tags; YAML
//!    anchors and aliases up to a "billion laughs", XML entities the same;
//!    deep nesting; truncation; keys dropped and duplicated; coefficient
//!    lists of every length; unknown distortion models; matrices of other
//!    shapes; BOMs, CRLF, stray and non-UTF-8 bytes; files at and past
//!    1 MiB; the wrong extension; a folder or a device instead of a file),
//!    run as `servocell render --set 'cameras.N.intrinsics={ calibration =
//!    "input.yaml" }' --out out` (also `believed.intrinsics`, with keys
//!    beside the file, through a scenario file, on `wrist`) and one time in
//!    three as `servocell run ...` with the cheap overrides.
//! 6. `lens`: lens parameters by `--set
//!    cameras.N[.believed].intrinsics.distortion=...`: plumb_bob, fisheye,
//!    none and unknown models, coefficients at the edges (k1 = -0.9, 900,
//!    ±1000.0001, 1e200, nan, inf, the fold at -0.3) and of the wrong type,
//!    the other model's and unknown keys, lists of any length, one
//!    coefficient dotted in, the camera's focal length and size changed
//!    too; run as `servocell render ...` or `servocell run ...` (cheap).
//! 7. `journal`: a real journal (`cases.jsonl`, written at start-up by
//!    tiny stereo, stereo-offset, hybrid and benchmark sweeps and both
//!    shards of a sharded one) mutated (empty, header only, foreign or
//!    changed headers, torn and truncated lines, lines duplicated, dropped
//!    and reordered, case ids past the end, twice and off the shard, values
//!    of the wrong type and at the edges, members dropped and invented,
//!    CRLF, BOMs, NUL and non-UTF-8 bytes, a first MiB without a newline),
//!    placed in the `--out` folder and run as `servocell sweep ... --resume
//!    --out out` or `servocell benchmark ... --resume --out out` with the
//!    journal's flags (sometimes another sweep's, other parameters or
//!    another `--shard`), or as `servocell report out [pair] --out DIR`.
//! 8. `cases`: a real case file of the hybrid sweep (written at start-up by
//!    `sweep eye-in-hand --write-cases`) mutated the same way plus focal lengths
//!    of 1e-300, NaN and in metres, quaternions off unit norm, degenerate
//!    and far object points, image sizes and depth scales at the edges,
//!    huge case and trial numbers, run as `servocell sweep eye-in-hand --cases
//!    input.jsonl --out out [--dt ..] [--motion-estimate ..] ...` and one
//!    time in ten as `sweep eye-in-hand ... --write-cases input.jsonl` over it.
//!
//! A case FAILS if the child is killed by a signal, exits with 101 (a Rust
//! panic) or any code other than 0, 2 and 130, prints `panicked` or `stack
//! overflow` on stderr, runs past `--timeout` (default 20 s; it is then
//! killed), holds more than `--max-memory` MiB resident (default 3072; it
//! is then killed: an input must not make servocell read or expand without
//! end), leaves `*.partial`, `.*.tmp` or the write probe in its `--out`
//! folder, or exits with 2 (a clean error) having written files there (the
//! README: "nothing is written"; the files a case places in its `--out`
//! folder itself, a journal to resume, do not count, whatever servocell did
//! to them). Each failure prints one line (`FAIL case I [target]
//! class: ...`) and is saved under `--corpus-out` (default
//! `$TMPDIR/servocell-fuzz-failures`) as `CLASS/seed-S-case-I/`: the input
//! files, `cmd.sh` (run it with `SERVOCELL=path/to/servocell`; it places
//! the staged files afresh each time), `args.nul`, `staged.txt`,
//! `class.txt` and `stderr.txt`, at most 5 per class and run. The last line
//! is `fuzz: N inputs, K failures`, and the exit code is 1 if K > 0.
//!
//! Determinism: case `i` is generated from a PCG seeded with a mix of
//! `--seed` and `i` only, and generation never depends on what earlier runs
//! did, so a seed gives the same sequence of inputs on every machine; the
//! time budget only decides how long a prefix of it runs (`--max-inputs`
//! fixes that too). `--jobs N` children run at once (default: one per
//! core), taking the cases in index order, so the cases run are the same
//! with any N; the lines of failures come in the order the cases end.
//! `--case I` regenerates and runs case `I` alone. The
//! `journal` and `cases` targets mutate files the binary under test writes
//! at start-up (from fixed flags and seeds: the same files for the same
//! servocell), so their inputs are the same for a given servocell.
//! `--minimize DIR` shrinks a saved failure (the `--set` list, then the
//! input file's lines, then its bytes) while it keeps failing with the same
//! class, and writes the result to `DIR/min/` (files and `cmd.sh`).

mod calibration;
mod cases;
mod journal;
mod jsonl;
mod lens;
mod mutate;
mod pngs;
mod runner;
mod scenario;
mod urdf;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use mutate::Gen;

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Target {
    Scenario,
    Set,
    Urdf,
    Png,
    Calibration,
    Lens,
    Journal,
    Cases,
}

impl Target {
    const ALL: [Target; 8] = [
        Target::Scenario,
        Target::Set,
        Target::Urdf,
        Target::Png,
        Target::Calibration,
        Target::Lens,
        Target::Journal,
        Target::Cases,
    ];

    fn name(self) -> &'static str {
        match self {
            Target::Scenario => "scenario",
            Target::Set => "set",
            Target::Urdf => "urdf",
            Target::Png => "png",
            Target::Calibration => "calibration",
            Target::Lens => "lens",
            Target::Journal => "journal",
            Target::Cases => "cases",
        }
    }
}

/// One generated input: files written into a fresh folder, the arguments
/// to servocell (paths relative to that folder) and its `--out` folder.
pub struct Case {
    pub target: Target,
    pub files: Vec<(String, Vec<u8>)>,
    pub args: Vec<String>,
    pub out_dir: Option<String>,
    /// Files of `files` copied into place before each run, `(name, path
    /// in the case folder)`: inputs servocell finds in its `--out` folder
    /// (a journal to resume) and may rewrite. They are left out of the
    /// check that a clean error writes nothing.
    pub staged: Vec<(String, String)>,
}

/// The files mutations start from.
pub struct Seeds {
    pub scenarios: Vec<(String, String)>,
    pub urdf: String,
    /// The schema's dotted keys and their default values (TOML text).
    pub keys: Vec<(String, String)>,
    /// The sample calibration files, `(file name, text)`.
    pub calibrations: Vec<(String, String)>,
    /// Journals the binary wrote at start-up (empty unless the `journal`
    /// target runs).
    pub journals: Vec<journal::SweepSeed>,
    /// Case files the binary wrote at start-up (empty unless the `cases`
    /// target runs).
    pub case_files: Vec<String>,
}

impl Seeds {
    fn load(root: &Path) -> Result<Seeds, String> {
        let read = |rel: &str| {
            std::fs::read_to_string(root.join(rel))
                .map_err(|e| format!("{}: {e}", root.join(rel).display()))
        };
        let mut scenarios = Vec::new();
        for name in ["default.toml", "stereo.toml", "wrist.toml"] {
            scenarios.push((name.to_owned(), read(&format!("assets/{name}"))?));
        }
        let keys = scenario::schema_keys(&scenarios[0].1);
        let mut calibrations = Vec::new();
        for name in [
            "opencv.yaml",
            "opencv4.yaml",
            "opencv.xml",
            "ros_camera_info.yaml",
        ] {
            let text = read(&format!("tests/data/calibration/{name}"))?;
            calibrations.push((name.to_owned(), text));
        }
        Ok(Seeds {
            scenarios,
            urdf: read("urdf/servocell_arm.urdf")?,
            keys,
            calibrations,
            journals: Vec::new(),
            case_files: Vec::new(),
        })
    }

    /// The seeds the binary itself writes, for the targets that need them:
    /// journals of tiny sweeps and hybrid case files, made in `work`.
    fn generate(&mut self, o: &Options, work: &Path) -> Result<(), String> {
        let limits = o.limits();
        if o.targets.contains(&Target::Journal) {
            self.journals = journal::generate(&o.bin, work, limits)?;
        }
        if o.targets.contains(&Target::Cases) {
            self.case_files = cases::generate(&o.bin, work, limits)?;
        }
        Ok(())
    }
}

fn generate(seed: u64, index: u64, target: Target, seeds: &Seeds) -> Case {
    let mut g = Gen::for_case(seed, index);
    let mut case = match target {
        Target::Scenario => scenario::scenario_case(&mut g, seeds),
        Target::Set => scenario::set_case(&mut g, seeds),
        Target::Urdf => urdf::urdf_case(&mut g, seeds),
        Target::Png => pngs::png_case(&mut g),
        Target::Calibration => calibration::calibration_case(&mut g, seeds),
        Target::Lens => lens::lens_case(&mut g),
        Target::Journal => journal::journal_case(&mut g, &seeds.journals),
        Target::Cases => cases::cases_case(&mut g, &seeds.case_files),
    };
    // an argument cannot hold a NUL byte
    for arg in &mut case.args {
        if arg.contains('\0') {
            *arg = arg.replace('\0', "\u{1}");
        }
    }
    case
}

struct Options {
    bin: PathBuf,
    seconds: f64,
    seed: u64,
    corpus_out: PathBuf,
    targets: Vec<Target>,
    timeout: Duration,
    max_memory_mib: u64,
    max_inputs: u64,
    case: Option<u64>,
    root: PathBuf,
    minimize: Option<PathBuf>,
    verbose: bool,
    /// How many children run at once.
    jobs: usize,
}

impl Options {
    /// What each child may use.
    fn limits(&self) -> runner::Limits {
        runner::Limits {
            timeout: self.timeout,
            max_rss_bytes: self.max_memory_mib << 20,
        }
    }
}

const USAGE: &str = "usage: servocell-fuzz --bin PATH [--seconds N] [--seed S] [--corpus-out DIR] \
[--targets scenario,set,urdf,png,calibration,lens,journal,cases] [--timeout SECS] [--max-memory MIB] \
[--max-inputs N] [--jobs N] [--case I] [--root DIR] [--verbose]\n       \
servocell-fuzz --bin PATH --minimize FAILURE_DIR [--timeout SECS] [--max-memory MIB]";

fn parse_args() -> Result<Options, String> {
    let mut o = Options {
        bin: PathBuf::new(),
        seconds: 60.0,
        seed: 12,
        corpus_out: std::env::temp_dir().join("servocell-fuzz-failures"),
        targets: Target::ALL.to_vec(),
        timeout: Duration::from_secs(20),
        max_memory_mib: 3072,
        max_inputs: u64::MAX,
        case: None,
        root: Path::new(env!("CARGO_MANIFEST_DIR")).join(".."),
        minimize: None,
        verbose: false,
        jobs: std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        if flag == "--verbose" {
            o.verbose = true;
            continue;
        }
        if flag == "--help" || flag == "-h" {
            println!("{USAGE}");
            std::process::exit(0);
        }
        let value = args.next().ok_or_else(|| format!("{flag} needs a value"))?;
        let number = |v: &str| v.parse::<f64>().ok().filter(|x| x.is_finite() && *x >= 0.0);
        let bad = || format!("{flag} {value}: not a valid value");
        match flag.as_str() {
            "--bin" => o.bin = PathBuf::from(&value),
            "--seconds" => o.seconds = number(&value).ok_or_else(bad)?,
            "--seed" => o.seed = value.parse().map_err(|_| bad())?,
            "--corpus-out" => o.corpus_out = PathBuf::from(&value),
            "--timeout" => {
                o.timeout =
                    Duration::from_secs_f64(number(&value).filter(|&t| t > 0.0).ok_or_else(bad)?)
            }
            "--max-memory" => {
                o.max_memory_mib = value
                    .parse()
                    .ok()
                    .filter(|&m: &u64| (1..1 << 40).contains(&m))
                    .ok_or_else(bad)?
            }
            "--max-inputs" => o.max_inputs = value.parse().map_err(|_| bad())?,
            "--jobs" => {
                o.jobs = value
                    .parse()
                    .ok()
                    .filter(|&j: &usize| (1..=256).contains(&j))
                    .ok_or_else(bad)?
            }
            "--case" => o.case = Some(value.parse().map_err(|_| bad())?),
            "--root" => o.root = PathBuf::from(&value),
            "--minimize" => o.minimize = Some(PathBuf::from(&value)),
            "--targets" => {
                o.targets = value
                    .split(',')
                    .map(|t| {
                        Target::ALL
                            .into_iter()
                            .find(|x| x.name() == t)
                            .ok_or_else(bad)
                    })
                    .collect::<Result<_, _>>()?;
            }
            _ => return Err(format!("unknown flag {flag}\n{USAGE}")),
        }
    }
    if o.bin.as_os_str().is_empty() {
        return Err(format!("--bin is required\n{USAGE}"));
    }
    o.bin = std::fs::canonicalize(&o.bin).map_err(|e| format!("--bin {}: {e}", o.bin.display()))?;
    Ok(o)
}

/// A scratch folder of this process, removed at the end.
fn scratch() -> PathBuf {
    std::env::temp_dir().join(format!("servocell-fuzz-{}", std::process::id()))
}

fn write_case(dir: &Path, files: &[(String, Vec<u8>)]) {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).expect("scratch folder");
    for (name, bytes) in files {
        std::fs::write(dir.join(name), bytes).expect("write input");
    }
}

fn shell_quote(arg: &str) -> String {
    format!("'{}'", arg.replace('\'', "'\\''"))
}

/// The script that reruns a case from its folder: the output folder
/// removed, the staged files placed afresh, then servocell.
fn cmd_script(
    args: &[String],
    note: &str,
    out_dir: Option<&str>,
    staged: &[(String, String)],
) -> String {
    let quoted: Vec<String> = args.iter().map(|a| shell_quote(a)).collect();
    let mut setup = format!("rm -rf {}", shell_quote(out_dir.unwrap_or("out")));
    for (from, to) in staged {
        if let Some(parent) = Path::new(to).parent().filter(|p| !p.as_os_str().is_empty()) {
            setup.push_str(&format!(
                " && mkdir -p {}",
                shell_quote(&parent.to_string_lossy())
            ));
        }
        setup.push_str(&format!(" && cp {} {}", shell_quote(from), shell_quote(to)));
    }
    format!(
        "#!/bin/sh\n# {note}\ncd \"$(dirname \"$0\")\" && {setup} && exec \"${{SERVOCELL:-servocell}}\" {}\n",
        quoted.join(" ")
    )
}

/// `staged.txt`: one `name<TAB>path` line per staged file.
fn staged_text(staged: &[(String, String)]) -> String {
    staged.iter().map(|(f, t)| format!("{f}\t{t}\n")).collect()
}

fn parse_staged(text: &str) -> Vec<(String, String)> {
    text.lines()
        .filter_map(|l| l.split_once('\t'))
        .map(|(f, t)| (f.to_owned(), t.to_owned()))
        .collect()
}

fn slug(class: &str) -> String {
    let s: String = class
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '.' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    s.chars().take(120).collect()
}

fn save_failure(
    o: &Options,
    index: u64,
    case: &Case,
    class: &str,
    outcome: &runner::Outcome,
) -> PathBuf {
    let dir = o
        .corpus_out
        .join(format!("{}-{}", case.target.name(), slug(class)))
        .join(format!("seed-{}-case-{index}", o.seed));
    write_case(&dir, &case.files);
    let note = format!(
        "servocell-fuzz seed {} case {index} [{}]: {class}",
        o.seed,
        case.target.name()
    );
    let script = dir.join("cmd.sh");
    let text = cmd_script(&case.args, &note, case.out_dir.as_deref(), &case.staged);
    std::fs::write(&script, text).expect("write cmd.sh");
    std::fs::write(dir.join("staged.txt"), staged_text(&case.staged)).expect("write staged");
    use std::os::unix::fs::PermissionsExt;
    let _ = std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755));
    std::fs::write(dir.join("args.nul"), case.args.join("\0")).expect("write args");
    std::fs::write(dir.join("class.txt"), format!("{class}\n")).expect("write class");
    std::fs::write(dir.join("target.txt"), format!("{}\n", case.target.name()))
        .expect("write target");
    std::fs::write(
        dir.join("out_dir.txt"),
        case.out_dir.clone().unwrap_or_default(),
    )
    .expect("write out_dir");
    std::fs::write(dir.join("stderr.txt"), &outcome.stderr).expect("write stderr");
    dir
}

/// What a worker reports of one case: the case and the child's outcome,
/// or why the case was skipped.
struct Ran {
    index: u64,
    target: Target,
    ran: Result<(Case, runner::Outcome), String>,
}

/// Generates case `index`, writes it into a folder of its own under
/// `base`, runs servocell on it and removes the folder.
fn run_case(o: &Options, seeds: &Seeds, base: &Path, index: u64) -> Ran {
    let target = o.targets[(index % o.targets.len() as u64) as usize];
    // a panic here is a bug of the harness, not of servocell: say which
    // case and go on
    let generated = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        generate(o.seed, index, target, seeds)
    }));
    let Ok(case) = generated else {
        return Ran {
            index,
            target,
            ran: Err("the generator panicked (a harness bug)".to_owned()),
        };
    };
    let dir = base.join(format!("case-{index}"));
    write_case(&dir, &case.files);
    if o.case.is_some() {
        let quoted: Vec<String> = case.args.iter().map(|a| shell_quote(a)).collect();
        let files: Vec<String> = case
            .files
            .iter()
            .map(|(n, b)| format!("{n} ({} bytes)", b.len()))
            .collect();
        println!(
            "case {index} [{}]: files {} | servocell {}",
            target.name(),
            files.join(", "),
            quoted.join(" ")
        );
    }
    let outcome = runner::run(
        &o.bin,
        &dir,
        &case.args,
        case.out_dir.as_deref(),
        &case.staged,
        o.limits(),
    );
    let _ = std::fs::remove_dir_all(&dir);
    let ran = match &outcome.spawn_error {
        Some(e) => Err(format!("cannot start the child: {e}")),
        None => Ok((case, outcome)),
    };
    Ran { index, target, ran }
}

fn main() -> ExitCode {
    let o = match parse_args() {
        Ok(o) => o,
        Err(e) => {
            eprintln!("servocell-fuzz: {e}");
            return ExitCode::from(2);
        }
    };
    if let Some(dir) = &o.minimize {
        return minimize(&o, dir);
    }
    let mut seeds = match Seeds::load(&o.root) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("servocell-fuzz: seed files (--root): {e}");
            return ExitCode::from(2);
        }
    };
    let base = scratch();
    if let Err(e) = seeds.generate(&o, &base.join("seeds")) {
        eprintln!("servocell-fuzz: the seeds the binary writes: {e}");
        let _ = std::fs::remove_dir_all(&base);
        return ExitCode::from(2);
    }
    let start = Instant::now();
    let budget = Duration::from_secs_f64(o.seconds);
    let (first, last) = match o.case {
        Some(i) => (i, i + 1),
        None => (0, o.max_inputs),
    };
    println!(
        "fuzz: seed {}, {} s, {} at once, targets {}, binary {}, failures to {}",
        o.seed,
        o.seconds,
        o.jobs,
        o.targets
            .iter()
            .map(|t| t.name())
            .collect::<Vec<_>>()
            .join(","),
        o.bin.display(),
        o.corpus_out.display()
    );
    let mut inputs = 0u64;
    let mut failures = 0u64;
    let mut skipped = 0u64;
    let mut classes: BTreeMap<String, (u64, u64, String)> = BTreeMap::new();
    let mut per_target: BTreeMap<&str, (u64, u64, u64)> = BTreeMap::new(); // inputs, exit 0, exit 2
    let mut last_report = Instant::now();
    // `--jobs` workers take the cases in index order from one counter and
    // run them; this thread tallies what they report. Whatever the order
    // they finish in, the cases run are the same: every index below the
    // last one taken.
    let next_index = AtomicU64::new(first);
    let (report, reports) = std::sync::mpsc::channel::<Ran>();
    std::thread::scope(|scope| {
        for _ in 0..o.jobs {
            let report = report.clone();
            let (o, seeds, base, next_index) = (&o, &seeds, &base, &next_index);
            scope.spawn(move || {
                loop {
                    if o.case.is_none() && start.elapsed() >= budget {
                        break;
                    }
                    let index = next_index.fetch_add(1, Ordering::Relaxed);
                    if index >= last || report.send(run_case(o, seeds, base, index)).is_err() {
                        break;
                    }
                }
            });
        }
        drop(report);
        for Ran { index, target, ran } in reports {
            let (case, outcome) = match ran {
                Ok(ran) => ran,
                Err(why) => {
                    println!("fuzz: case {index} [{}] skipped: {why}", target.name());
                    skipped += 1;
                    continue;
                }
            };
            inputs += 1;
            let t = per_target.entry(target.name()).or_default();
            t.0 += 1;
            match outcome.code {
                Some(0) => t.1 += 1,
                Some(2) => t.2 += 1,
                _ => {}
            }
            if o.verbose || o.case.is_some() {
                println!(
                    "case {index} [{}] {:.2} s {} MiB {}",
                    target.name(),
                    outcome.elapsed.as_secs_f64(),
                    outcome.peak_rss_bytes >> 20,
                    outcome.describe()
                );
            }
            if let Some(class) = outcome.failure() {
                failures += 1;
                let key = format!("{} {class}", target.name());
                let entry = classes.entry(key).or_insert((0, index, String::new()));
                entry.0 += 1;
                entry.1 = entry.1.min(index);
                let saved = if entry.0 <= 5 {
                    let d = save_failure(&o, index, &case, &class, &outcome);
                    // the class's folder: with --jobs above 1 the cases
                    // saved are the first to end, not the lowest
                    if let Some(folder) = d.parent().filter(|_| entry.2.is_empty()) {
                        entry.2 = folder.display().to_string();
                    }
                    format!(" -> {}", d.display())
                } else {
                    String::new()
                };
                println!(
                    "FAIL case {index} [{}] {class}: {}{saved}",
                    target.name(),
                    outcome.describe()
                );
            }
            if last_report.elapsed() > Duration::from_secs(60) {
                last_report = Instant::now();
                println!(
                    "fuzz: {:.0} s, {inputs} inputs, {failures} failures",
                    start.elapsed().as_secs_f64()
                );
            }
        }
    });
    let _ = std::fs::remove_dir_all(&base);
    for (name, (n, ok, clean)) in &per_target {
        println!("fuzz: target {name}: {n} inputs, {ok} exit 0, {clean} exit 2");
    }
    for (class, (count, first_case, dir)) in &classes {
        println!("fuzz: class {class}: {count} failures, first case {first_case} (saved in {dir})");
    }
    if skipped > 0 {
        println!("fuzz: {skipped} cases skipped (the child could not be started)");
    }
    println!("fuzz: {inputs} inputs, {failures} failures");
    if failures > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}

/// Shrinks a saved failure while it fails with the same class.
fn minimize(o: &Options, dir: &Path) -> ExitCode {
    let read = |name: &str| {
        std::fs::read(dir.join(name))
            .unwrap_or_else(|e| panic!("{}: {e}", dir.join(name).display()))
    };
    let class = String::from_utf8_lossy(&read("class.txt"))
        .trim()
        .to_owned();
    let mut args: Vec<String> = String::from_utf8_lossy(&read("args.nul"))
        .split('\0')
        .map(str::to_owned)
        .collect();
    let out_dir = String::from_utf8_lossy(&read("out_dir.txt")).into_owned();
    let out_dir = if out_dir.is_empty() {
        None
    } else {
        Some(out_dir)
    };
    // older failure folders have no staged.txt: nothing staged
    let staged = parse_staged(&String::from_utf8_lossy(
        &std::fs::read(dir.join("staged.txt")).unwrap_or_default(),
    ));
    // the input: the first of the case's files named input.*
    let input = std::fs::read_dir(dir)
        .expect("failure folder")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n == "input" || n.starts_with("input."))
        .min();
    // the case's files (folders are what a run of cmd.sh left)
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .expect("failure folder")
        .flatten()
        .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| {
            !n.ends_with(".txt")
                && !n.ends_with(".sh")
                && n != "args.nul"
                && n != "min"
                && n != "out"
        })
        .map(|n| {
            let bytes = read(&n);
            (n, bytes)
        })
        .collect();
    files.sort();
    let work = scratch().join("minimize");
    let mut tries = 0u64;
    let mut fails = |files: &[(String, Vec<u8>)], args: &[String]| {
        tries += 1;
        write_case(&work, files);
        let outcome = runner::run(&o.bin, &work, args, out_dir.as_deref(), &staged, o.limits());
        outcome.failure().as_deref() == Some(class.as_str())
    };
    if !fails(&files, &args) {
        eprintln!(
            "servocell-fuzz: {} does not fail with '{class}' any more",
            dir.display()
        );
        let _ = std::fs::remove_dir_all(scratch());
        return ExitCode::from(1);
    }
    // 1. drop `--set` assignments one by one
    let mut i = 0;
    while i + 1 < args.len() {
        if args[i] == "--set" {
            let mut fewer = args.clone();
            fewer.drain(i..i + 2);
            if fails(&files, &fewer) {
                args = fewer;
                continue;
            }
        }
        i += 1;
    }
    // 2. the input's lines, then its bytes: remove chunks, halving their size
    if let Some(name) = input.as_deref() {
        let at = files
            .iter()
            .position(|(n, _)| n == name)
            .expect("input file");
        for by_lines in [true, false] {
            let units = |bytes: &[u8]| -> Vec<Vec<u8>> {
                if by_lines {
                    bytes
                        .split_inclusive(|&b| b == b'\n')
                        .map(<[u8]>::to_vec)
                        .collect()
                } else {
                    bytes.iter().map(|&b| vec![b]).collect()
                }
            };
            let mut parts = units(&files[at].1);
            if !by_lines && parts.len() > 4096 {
                continue;
            }
            let mut chunk = parts.len().div_ceil(2).max(1);
            loop {
                let mut start = 0;
                while start < parts.len() {
                    let end = (start + chunk).min(parts.len());
                    let mut candidate = parts.clone();
                    candidate.drain(start..end);
                    let mut trial = files.clone();
                    trial[at].1 = candidate.concat();
                    if fails(&trial, &args) {
                        parts = candidate;
                        files = trial;
                    } else {
                        start = end;
                    }
                }
                if chunk == 1 {
                    break;
                }
                chunk = chunk.div_ceil(2);
            }
        }
    }
    let min = dir.join("min");
    write_case(&min, &files);
    let script = min.join("cmd.sh");
    let text = cmd_script(
        &args,
        &format!("minimized: {class}"),
        out_dir.as_deref(),
        &staged,
    );
    std::fs::write(&script, text).expect("write min/cmd.sh");
    std::fs::write(min.join("staged.txt"), staged_text(&staged)).expect("write min/staged.txt");
    use std::os::unix::fs::PermissionsExt;
    let _ = std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755));
    let _ = std::fs::remove_dir_all(scratch());
    let sizes: Vec<String> = files
        .iter()
        .map(|(n, b)| format!("{n} {} bytes", b.len()))
        .collect();
    let shown: Vec<String> = args
        .iter()
        .map(|a| {
            if a.chars().count() > 80 {
                format!(
                    "{}...({} bytes)",
                    a.chars().take(60).collect::<String>(),
                    a.len()
                )
            } else {
                a.clone()
            }
        })
        .collect();
    println!(
        "minimized in {tries} runs to {}: {} | args: {}",
        min.display(),
        sizes.join(", "),
        shown.join(" ")
    );
    ExitCode::SUCCESS
}
