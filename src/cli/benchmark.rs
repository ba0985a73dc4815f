//! `servocell benchmark`: a suite's tasks × perturbations × laws, through
//! the full loop or kinematically, into one report.

use std::path::PathBuf;
use std::sync::Arc;

use clap::Args;

use super::Finish;
use super::shard::{ShardArgs, SweepCommand};
use crate::experiment::benchmark::suite::{DEFAULT_SUITE, QUICK_SUITE};
use crate::experiment::benchmark::{self, Benchmark, BenchmarkLaw, BenchmarkMode, Suite, report};
use crate::experiment::report::Written;
use crate::render::Renderer;

/// `servocell benchmark`: the flags.
#[derive(Args)]
pub struct BenchmarkArgs {
    /// The suite: a shipped one by name (quick: what CI runs; default: the
    /// loop in under 20 minutes on 2 cores; full: every variant; the binary
    /// carries assets/benchmark/NAME.toml and its task files) or a suite
    /// file (TOML: its tasks' scenario files, their variants, the axes and
    /// their levels).
    #[arg(long, default_value = DEFAULT_SUITE)]
    suite: String,
    /// The quick suite (what CI runs): the same as --suite quick.
    #[arg(long, conflicts_with = "suite")]
    quick: bool,
    /// The built-in laws to compare, comma-separated (malis-transpose,
    /// malis-decoupled, malis-transpose-planned, ibvs, pbvs for the eye-in-hand tasks;
    /// global-newton, global-gradient, local-newton, local-gradient for
    /// the stereo task); every one whose task kind the suite has when left
    /// out.
    #[arg(long, value_delimiter = ',')]
    laws: Vec<String>,
    /// Only these tasks of the suite, comma-separated.
    #[arg(long, value_delimiter = ',')]
    tasks: Vec<String>,
    /// `loop`: through the full loop (Rapier arm, rendered images, blob
    /// detection); `kinematic`: projected features and an ideal plant, for
    /// large counts.
    #[arg(long, default_value = "loop", value_parser = parse_mode)]
    mode: BenchmarkMode,
    /// Runs per case, instead of the suite's `trials` (trial 0 from the
    /// variant's start, the others from a jittered start and with fresh
    /// fault draws).
    #[arg(long)]
    trials: Option<usize>,
    /// The output folder: results.csv, results.json, summary.md,
    /// index.html, the plots and the journal cases.jsonl.
    #[arg(long, default_value = "out/benchmark")]
    out: PathBuf,
    /// Replace the outputs of an earlier run found in the output folder
    /// (without it, such a folder is refused).
    #[arg(long)]
    overwrite: bool,
    #[command(flatten)]
    shards: ShardArgs,
}

fn parse_mode(text: &str) -> Result<BenchmarkMode, String> {
    text.parse::<BenchmarkMode>().map_err(|e| e.to_string())
}

/// Runs `servocell benchmark`.
pub fn benchmark(args: BenchmarkArgs) -> Result<Finish, String> {
    let name = if args.quick {
        QUICK_SUITE
    } else {
        args.suite.as_str()
    };
    let mut suite = Suite::load(name, &args.tasks).map_err(|e| e.to_string())?;
    if let Some(trials) = args.trials {
        suite.set_trials(trials).map_err(|e| e.to_string())?;
    }
    // No --laws: every built-in law whose task kind the suite has.
    let named = (!args.laws.is_empty()).then_some(args.laws.as_slice());
    let laws = BenchmarkLaw::for_suite(&suite, named).map_err(|e| format!("--laws: {e}"))?;
    let benchmark = Benchmark::new(suite, laws, args.mode).map_err(|e| e.to_string())?;
    let params = benchmark.params();
    let cases = (benchmark::NAME, &params, benchmark.cases().len());
    let command = SweepCommand::claim("benchmark", cases, &args.out, args.overwrite, &args.shards)?;
    let renderer = match args.mode {
        BenchmarkMode::Loop => Some(Arc::new(Renderer::new().map_err(|e| e.to_string())?)),
        BenchmarkMode::Kinematic => None,
    };
    command.run(
        ("runs", 1),
        |shard, progress, cancel| {
            benchmark
                .run_shard(shard, renderer.as_ref(), progress, cancel)
                .map_err(|e| e.to_string())
        },
        |done, _skipped, timing| {
            let files = report::write(&args.out, &params, done, timing)
                .map_err(crate::experiment::report::ReportError::from)?;
            Ok(Written {
                sweep: benchmark::NAME.to_owned(),
                cases: done.len(),
                files,
                notes: vec![format!(
                    "benchmark: {} of {} runs succeeded ({}); open {} in a browser",
                    done.iter().filter(|(_, r)| r.success).count(),
                    done.len(),
                    params.mode.description(),
                    args.out.join("index.html").display()
                )],
            })
        },
    )
}
