//! The benchmark: the literature's known outcomes, a user's law beside the
//! built-in ones, a misbehaving law failing only its own runs, shards
//! merged equal to one process, and bad input.
//!
//! The outcomes are asserted kinematically (projected features, an ideal
//! plant: a second a suite); `scripts/test.sh` runs the quick suite through
//! the full loop and checks its page in a browser.

use crate::command::servocell;
use std::path::{Path, PathBuf};

use servocell::experiment::benchmark::{
    self, BenchmarkLaw, BenchmarkMode, BenchmarkRecord, BenchmarkReport, Failure, LawSource,
};
use servocell::geometry::Twist;
use servocell::servo::{
    EyeInHandBelief, EyeInHandFeatures, LawClock, LawCommand, LawHalt, ServoLaw, TwistFrame,
};

/// A fresh folder under the system temp dir, unique to this test.
fn scratch(name: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("servocell-benchmark-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// `laws` on the shipped suite `suite`'s tasks `tasks` (all when empty),
/// kinematically, into a scratch folder `name`.
fn kinematic(name: &str, suite: &str, tasks: &[&str], laws: Vec<BenchmarkLaw>) -> BenchmarkReport {
    let tasks: Vec<String> = tasks.iter().map(|t| (*t).to_owned()).collect();
    benchmark::run_to_dir(
        suite,
        &tasks,
        laws,
        BenchmarkMode::Kinematic,
        &scratch(name),
        &servocell::cancel::CancelFlag::new(),
    )
    .expect("the benchmark runs")
}

/// The scratch folder `name` as [`kinematic`] left it.
fn folder(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("servocell-benchmark-{}-{name}", std::process::id()))
}

fn laws(names: &[&str]) -> Vec<BenchmarkLaw> {
    BenchmarkLaw::built_in_named(&names.iter().map(|n| (*n).to_owned()).collect::<Vec<_>>())
        .unwrap()
}

/// The nominal runs of `law` on `task`, by variant name.
fn nominal<'a>(
    report: &'a BenchmarkReport,
    task: &str,
    law: &str,
) -> Vec<(String, &'a BenchmarkRecord)> {
    let cases = report.params.cases();
    report
        .records
        .iter()
        .filter_map(|(id, record)| {
            let case = &cases[*id];
            let info = &report.params.tasks[case.task];
            (info.name == task
                && report.params.laws[case.law].name == law
                && case.perturbation.axis.is_none()
                && case.trial == 0)
                .then(|| (info.variants[case.variant].clone(), record))
        })
        .collect()
}

#[test]
fn the_2_1_2_d_law_converges_on_every_canonical_task() {
    let tasks = [
        "optical-axis-rotation",
        "optical-axis-translation",
        "parallel-axis-rotation",
        "general-motion",
        "malis-section-4",
    ];
    let report = kinematic("hybrid", "full", &tasks, laws(&["malis-transpose"]));
    for task in tasks {
        let runs = nominal(&report, task, "malis-transpose");
        assert!(!runs.is_empty(), "{task}");
        for (variant, record) in runs {
            assert!(record.success, "{task} {variant}: {record:?}");
            let metrics = record.metrics.as_ref().unwrap();
            assert!(metrics.final_position_error_m < 1e-3, "{task} {variant}");
        }
    }
}

#[test]
fn ibvs_retreats_more_as_the_optical_axis_rotation_grows_and_fails_near_180_degrees() {
    let report = kinematic(
        "retreat",
        "full",
        &["optical-axis-rotation"],
        laws(&["ibvs-current"]),
    );
    let runs = nominal(&report, "optical-axis-rotation", "ibvs-current");
    let retreat = |variant: &str| {
        let (_, record) = runs.iter().find(|(v, _)| v == variant).unwrap();
        (
            record.success,
            record.metrics.as_ref().unwrap().max_retreat_m.unwrap(),
        )
    };
    let (r30, r90, r150) = (retreat("30deg"), retreat("90deg"), retreat("150deg"));
    assert!(
        r30.1 < r90.1 && r90.1 < r150.1,
        "retreat at 30, 90, 150 deg: {r30:?} {r90:?} {r150:?}"
    );
    assert!(r90.1 > 0.01, "{r90:?}");
    let (success_180, _) = retreat("180deg");
    assert!(!success_180, "IBVS at 180 deg should fail");
}

#[test]
fn pbvs_keeps_the_camera_on_a_straight_line() {
    let report = kinematic(
        "pbvs",
        "full",
        &["optical-axis-translation", "parallel-axis-rotation"],
        laws(&["pbvs"]),
    );
    for task in ["optical-axis-translation", "parallel-axis-rotation"] {
        for (variant, record) in nominal(&report, task, "pbvs") {
            let metrics = record.metrics.as_ref().unwrap();
            assert!(record.success, "{task} {variant}: {record:?}");
            // Straight up to the sampling: the twist is held for a camera
            // period, a screw, not a line, when it turns.
            assert!(
                metrics.max_line_deviation_m < 0.01 * metrics.path_length_m,
                "{task} {variant}: {} m off the line over {} m",
                metrics.max_line_deviation_m,
                metrics.path_length_m
            );
        }
    }
}

/// A user law that does what it is told.
struct Misbehaving(&'static str);

impl ServoLaw for Misbehaving {
    type Features = EyeInHandFeatures;
    type Belief = EyeInHandBelief;
    fn command(
        &mut self,
        _: &EyeInHandFeatures,
        _: &EyeInHandBelief,
        _: LawClock,
    ) -> Result<LawCommand, LawHalt> {
        match self.0 {
            "panics" => panic!("a user law's bug"),
            _ => Ok(LawCommand::new(
                Twist::linear(nalgebra::Vector3::new(f64::NAN, 0.0, 0.0)),
                TwistFrame::EffectorAtOrigin,
                Vec::new(),
            )),
        }
    }
}

#[test]
fn a_user_law_that_panics_or_returns_nan_fails_its_own_runs_and_the_others_go_on() {
    let mut all = laws(&["malis-transpose"]);
    for behaviour in ["panics", "nan"] {
        all.push(BenchmarkLaw::eye_in_hand(
            behaviour,
            LawSource::Rust,
            move |_| Box::new(Misbehaving(behaviour)),
        ));
    }
    let report = kinematic("faults", "quick", &[], all);
    let cases = report.params.cases();
    let mut seen = [0usize; 3];
    for (id, record) in &report.records {
        let law = cases[*id].law;
        seen[law] += 1;
        match law {
            // The built-in law's runs are its own: the nominal ones converge
            // (feature noise keeps it above the 0.1 deg tolerance).
            0 => {
                assert_ne!(record.failure, Some(Failure::LawError), "{record:?}");
                if cases[*id].perturbation.axis.is_none() {
                    assert!(record.success, "malis-transpose: {record:?}");
                }
            }
            _ => {
                assert_eq!(record.failure, Some(Failure::LawError), "{record:?}");
                let expected = if law == 1 { "panicked" } else { "not finite" };
                assert!(record.detail.contains(expected), "{}", record.detail);
            }
        }
    }
    assert!(seen.iter().all(|&n| n > 0), "{seen:?}");
    // The user's laws are rows of the same tables.
    let csv = std::fs::read_to_string(folder("faults").join("results.csv")).unwrap();
    let json = std::fs::read_to_string(folder("faults").join("results.json")).unwrap();
    for name in ["malis-transpose", "panics", "nan"] {
        assert!(
            csv.contains(&format!(",{name},")),
            "{name} not in results.csv"
        );
        assert!(
            json.contains(&format!("\"law\": \"{name}\"")),
            "{name} not in results.json"
        );
    }
}

#[test]
fn shards_merged_equal_one_process_byte_for_byte() {
    let whole = scratch("whole");
    let flags = ["benchmark", "--quick", "--mode", "kinematic", "--out"];
    let result = servocell(&[&flags[..], &[whole.to_str().unwrap()]].concat());
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    let shards: Vec<PathBuf> = (0..3).map(|k| scratch(&format!("shard{k}"))).collect();
    for (k, dir) in shards.iter().enumerate() {
        let shard = format!("{k}/3");
        let result = servocell(&[&flags[..], &[dir.to_str().unwrap(), "--shard", &shard]].concat());
        assert!(
            result.status.success(),
            "{}",
            String::from_utf8_lossy(&result.stderr)
        );
    }
    let merged = scratch("merged");
    let mut args = vec!["report".to_owned()];
    args.extend(shards.iter().map(|d| d.display().to_string()));
    args.extend(["--out".to_owned(), merged.display().to_string()]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let result = servocell(&args);
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    for file in [
        "results.csv",
        "results.json",
        "index.html",
        "benchmark_success.png",
    ] {
        let read = |dir: &Path| std::fs::read(dir.join(file)).unwrap();
        assert!(read(&whole) == read(&merged), "{file} differs");
    }
}

#[test]
fn bad_input_is_one_line_naming_it_and_nothing_is_written() {
    let suite_dir = scratch("bad-suites");
    std::fs::create_dir_all(&suite_dir).unwrap();
    let write = |name: &str, text: &str| {
        let path = suite_dir.join(name);
        std::fs::write(&path, text).unwrap();
        path.display().to_string()
    };
    let task = format!(
        "[[tasks]]\nname = \"t\"\nscenario = \"{}\"\n",
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("assets/benchmark/optical-axis-rotation.toml")
            .display()
    );
    let unknown_axis = write(
        "axis.toml",
        &format!("name = \"x\"\n{task}[[axes]]\nname = \"wobble\"\nlevels = [1.0]\n"),
    );
    let empty = write("empty.toml", "name = \"x\"\n");
    let bad_level = write(
        "level.toml",
        &format!("name = \"x\"\n{task}[[axes]]\nname = \"frame-drop\"\nlevels = [1.5]\n"),
    );
    let cases: [(&[&str], &str); 6] = [
        (&["--suite", "nonesuch"], "nonesuch"),
        (&["--quick", "--laws", "hybrid-27"], "hybrid-27"),
        (&["--quick", "--tasks", "no-task"], "no-task"),
        (&["--suite", &unknown_axis], "wobble"),
        (&["--suite", &empty], "no task"),
        (&["--suite", &bad_level], "1.5"),
    ];
    for (flags, named) in cases {
        let out = scratch("bad-out");
        let mut args = vec![
            "benchmark",
            "--mode",
            "kinematic",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(flags);
        let result = servocell(&args);
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{flags:?}: {stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{flags:?}: {stderr}");
        assert!(stderr.contains(named), "{flags:?}: {stderr}");
        assert!(!out.exists(), "{flags:?} wrote {}", out.display());
    }
}

/// The exposure axis puts a sensor on the task's cameras, through the full
/// loop only: at 3 ms Kim's stereo task still converges on a noisier path
/// than the nominal (noiseless) run's; the kinematic mode, which renders
/// nothing, leaves its cases out and says so.
#[test]
fn the_exposure_axis_runs_through_the_loop_and_is_left_out_kinematically() {
    let dir = scratch("exposure-suite");
    std::fs::create_dir_all(&dir).unwrap();
    let task = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/benchmark/kim-stereo.toml");
    let suite = dir.join("exposure.toml");
    std::fs::write(
        &suite,
        format!(
            "name = \"exposure\"\nseed = 1\ntrials = 1\n\n[[tasks]]\nname = \"kim-stereo\"\nscenario = \"{}\"\nvariants = [{{ name = \"outward-a\", set = [\"stereo.error_type='-y/+y'\"] }}]\n\n[[axes]]\nname = \"exposure\"\nlevels = [3.0]\n",
            task.display()
        ),
    )
    .unwrap();
    let suite = suite.to_str().unwrap().to_owned();
    let cancel = servocell::cancel::CancelFlag::new();
    let looped = benchmark::run_to_dir(
        &suite,
        &[],
        laws(&["local-newton"]),
        BenchmarkMode::Loop,
        &dir.join("loop"),
        &cancel,
    )
    .unwrap();
    let cases = looped.params.cases();
    assert_eq!(cases.len(), 2);
    let final_error = |axis: bool| {
        let (_, record) = looped
            .records
            .iter()
            .find(|(id, _)| cases[*id].perturbation.axis.is_some() == axis)
            .unwrap();
        assert!(record.success, "{record:?}");
        record.metrics.as_ref().unwrap().final_position_error_m
    };
    let (nominal, exposed) = (final_error(false), final_error(true));
    assert_ne!(nominal, exposed, "the sensor changed nothing");

    let kinematic = benchmark::run_to_dir(
        &suite,
        &[],
        laws(&["local-newton"]),
        BenchmarkMode::Kinematic,
        &dir.join("kinematic"),
        &cancel,
    )
    .unwrap();
    let cases = kinematic.params.cases();
    assert_eq!(cases.len(), 1);
    assert!(cases[0].perturbation.axis.is_none());
    let summary = std::fs::read_to_string(dir.join("kinematic/summary.md")).unwrap();
    assert!(summary.contains("Not run: the axes exposure"), "{summary}");
    let _ = std::fs::remove_dir_all(&dir);
}
