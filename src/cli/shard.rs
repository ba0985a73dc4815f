//! The flags every sweep shares for running in parts (`--shard`,
//! `--resume`), running a shard under a progress bar, and what a sweep
//! writes when it ends; and `servocell report`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Args;
use serde::Serialize;
use serde::de::DeserializeOwned;

use super::{Finish, claim_out, progress_bar};
use crate::cancel::{self, CancelFlag};
use crate::experiment::Completed;
use crate::experiment::report::{ReportError, Written, merge_report};
use crate::experiment::shard::{JOURNAL, JournalHeader, Shard, ShardRun, Timing};
use crate::output::OutDir;

/// `--shard` and `--resume`.
#[derive(Args, Clone, Debug, Default)]
pub struct ShardArgs {
    /// Run only shard K of N: the cases whose id is K modulo N, with K
    /// from 0 to N-1 (numbered from 0, like $SLURM_ARRAY_TASK_ID of
    /// `--array=0-(N-1)` and a Kubernetes Indexed Job's
    /// $JOB_COMPLETION_INDEX). A shard's folder holds only the journal
    /// cases.jsonl; `servocell report DIR...` merges the shards' folders
    /// into the files one process writes.
    #[arg(long, value_name = "K/N", value_parser = parse_shard, allow_hyphen_values = true)]
    pub shard: Option<Shard>,
    /// Continue the sweep whose journal (cases.jsonl, one line per finished
    /// case) is in --out: finished cases are kept and not run again, a torn
    /// last line (a killed process) is dropped and its case rerun; refused
    /// when the flags differ from the journal's. With no journal in --out,
    /// starts afresh (so a requeued job can always pass it).
    #[arg(long, conflicts_with = "overwrite")]
    pub resume: bool,
}

fn parse_shard(text: &str) -> Result<Shard, String> {
    text.parse::<Shard>().map_err(|e| e.to_string())
}

impl ShardArgs {
    /// The shard, the whole sweep without `--shard`.
    pub fn shard(&self) -> Shard {
        self.shard.unwrap_or(Shard::WHOLE)
    }
}

/// Claims a sweep's `--out`: as [`claim_out`], except that with `--resume`
/// a folder holding a journal is taken as it is (its report files are
/// rewritten at the end).
fn claim_sweep_out(out: &Path, overwrite: bool, resume: bool) -> Result<OutDir, String> {
    if resume && out.join(JOURNAL).exists() {
        OutDir::claim(out, &[], false).map_err(|e| format!("--out {}: {e}", out.display()))
    } else {
        debug_assert!(crate::output::OUTPUTS.contains(&JOURNAL));
        claim_out(out, overwrite)
    }
}

/// A sweep command from its journal to its report: the journal header of
/// the shard's part and the claimed `--out` ([`SweepCommand::claim`],
/// failing before any work), then the run and the report
/// ([`SweepCommand::run`]).
pub struct SweepCommand<'a> {
    what: &'a str,
    out: &'a Path,
    header: JournalHeader,
    resume: bool,
    _claimed: OutDir,
}

impl<'a> SweepCommand<'a> {
    /// Claims `out` (with `overwrite`) for the part `shards` names of the
    /// sweep `name` of `cases` cases with `params`; `what` names the
    /// command in messages.
    pub fn claim(
        what: &'a str,
        (name, params, cases): (&str, &impl Serialize, usize),
        out: &'a Path,
        overwrite: bool,
        shards: &ShardArgs,
    ) -> Result<Self, String> {
        let header =
            JournalHeader::new(name, params, cases, shards.shard()).map_err(|e| e.to_string())?;
        let claimed = claim_sweep_out(out, overwrite, shards.resume)?;
        Ok(Self {
            what,
            out,
            header,
            resume: shards.resume,
            _claimed: claimed,
        })
    }

    /// Opens the shard's journal (afresh, or continuing it with `--resume`),
    /// runs its pending cases under a progress bar of `units_per_case` ×
    /// pending `unit`s (Ctrl-C or SIGTERM stops it cleanly) and ends the
    /// sweep with `write` ([`finish_sweep`]).
    pub fn run<R, F>(
        self,
        (unit, units_per_case): (&str, usize),
        run: F,
        write: impl FnOnce(&[(usize, R)], usize, Timing) -> Result<Written, ReportError>,
    ) -> Result<Finish, String>
    where
        R: Serialize + DeserializeOwned + Send,
        F: FnOnce(
            ShardRun<R>,
            &(dyn Fn() + Sync),
            &CancelFlag,
        ) -> Result<Completed<(usize, R)>, String>,
    {
        let Self {
            what, out, header, ..
        } = &self;
        let cancel = CancelFlag::on_ctrl_c().map_err(|e| e.to_string())?;
        let shard_run = ShardRun::<R>::open(out, header, self.resume)
            .map_err(|e| format!("--out {}: {e}", out.display()))?;
        let resumed = shard_run.done.len();
        if resumed > 0 {
            eprintln!(
                "{what}: resuming {}: {resumed} of its {} cases are done, {} to run",
                out.join(JOURNAL).display(),
                shard_run.shard_cases(),
                shard_run.pending.len()
            );
        }
        let bar = progress_bar(
            (shard_run.pending.len() * units_per_case) as u64,
            what,
            unit,
        );
        let started = Instant::now();
        let done = run(shard_run, &|| bar.inc(1), &cancel)?;
        bar.finish_and_clear();
        cancel::begin_writing_outputs();
        if done.interrupted() {
            eprintln!(
                "{what}: interrupted, {} cases did not run; the {} done are in {}",
                done.skipped,
                done.rows.len(),
                out.join(JOURNAL).display()
            );
        }
        let ran = ShardDone {
            done,
            timing: Timing::Run {
                wall_time_s: started.elapsed().as_secs_f64(),
                threads: rayon::current_num_threads(),
                resumed_cases: resumed,
            },
            shard: header.shard,
            total: header.cases,
        };
        finish_sweep(self.what, self.out, ran, write)
    }
}

/// A shard run: the cases done (resumed ones included) and how.
struct ShardDone<R> {
    /// The cases done, in id order, and how many pending ones did not run.
    done: Completed<(usize, R)>,
    /// How the cases were run.
    timing: Timing,
    /// The shard.
    shard: Shard,
    /// The whole sweep's case count.
    total: usize,
}

/// Ends a sweep: the whole sweep writes its report (`write` with the
/// cases done and how many did not run); a shard only says where its
/// journal is. `Interrupted` when cases did not run.
fn finish_sweep<R>(
    what: &str,
    out: &Path,
    ran: ShardDone<R>,
    write: impl FnOnce(&[(usize, R)], usize, Timing) -> Result<Written, ReportError>,
) -> Result<Finish, String> {
    let ShardDone {
        done,
        timing,
        shard,
        total,
    } = ran;
    if shard.is_whole() {
        let written = write(&done.rows, total - done.rows.len(), timing)
            .map_err(|e| format!("--out {}: {e}", out.display()))?;
        for note in &written.notes {
            println!("{note}");
        }
        println!(
            "{what}: {} of {total} cases; wrote {} to {}",
            done.rows.len(),
            written.files.join(", "),
            out.display()
        );
    } else {
        println!(
            "{what}: shard {shard}: {} of its {} cases done, in {}; merge the shards' folders with `servocell report DIR... --out OUT`",
            done.rows.len(),
            shard.ids(total).count(),
            out.join(JOURNAL).display()
        );
    }
    Ok(if done.interrupted() {
        Finish::Interrupted
    } else {
        Finish::Done
    })
}

/// `servocell report`: the flags.
#[derive(Args)]
pub struct ReportArgs {
    /// The output folders of a sweep's shards (each holding its
    /// cases.jsonl), every shard once; one folder is a whole sweep.
    #[arg(required = true, value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
    /// Where to write the merged report: the files the sweep writes when
    /// run in one process (results.csv or physics_results.csv or
    /// offset_results.csv, summary.md and the plots).
    #[arg(long, default_value = "out/report")]
    pub out: PathBuf,
    /// Replace the outputs of an earlier run found in the output folder
    /// (without it, such a folder is refused).
    #[arg(long)]
    pub overwrite: bool,
}

/// Runs `servocell report`.
pub fn report(args: ReportArgs) -> Result<Finish, String> {
    for dir in &args.dirs {
        if !dir.join(JOURNAL).is_file() {
            return Err(format!(
                "{}: holds no {JOURNAL}; give the --out folders of the sweep's shards",
                dir.display()
            ));
        }
    }
    // The journals stay, even when --out is one of the folders.
    let outputs: Vec<&str> = crate::output::OUTPUTS
        .iter()
        .copied()
        .filter(|n| *n != JOURNAL)
        .collect();
    let _out = OutDir::claim(&args.out, &outputs, args.overwrite)
        .map_err(|e| format!("--out {}: {e}", args.out.display()))?;
    cancel::begin_writing_outputs();
    let written = merge_report(&args.dirs, &args.out).map_err(|e| e.to_string())?;
    for note in &written.notes {
        println!("{note}");
    }
    println!(
        "report: sweep {}, {} cases from {} folder{}; wrote {} to {}",
        written.sweep,
        written.cases,
        args.dirs.len(),
        if args.dirs.len() == 1 { "" } else { "s" },
        written.files.join(", "),
        args.out.display()
    );
    Ok(Finish::Done)
}
