//! `servocell sweep eye-in-hand`: the flags ([`EyeInHandArgs`]) and the command
//! ([`sweep_eye_in_hand`]). Parsing stays in the struct, the work in the library.

use std::path::{Path, PathBuf};

use clap::Args;

use super::shard::{self, ShardArgs};
use super::{Finish, claim_out, flag_error, parse_seed, progress_bar, sweep_count};

use crate::cancel::CancelFlag;
use crate::experiment::eye_in_hand::cases::{evaluate, read_cases, write_case_results};
use crate::experiment::eye_in_hand::report::write_section4;
use crate::experiment::eye_in_hand::{
    ErrorMagnitude, EyeInHandScene, EyeInHandSweep, EyeInHandSweepParams, PosePlant,
};
use crate::experiment::params::{DEFAULT_SEED, ParamError};
use crate::experiment::report::write_eye_in_hand;
use crate::output::write_atomic;
use crate::servo::EyeInHandSettings;
use crate::servo::classic::IbvsDepth;
use crate::servo::malis::MotionEstimate;

/// Malis's Section 4: the two runs of Figs. 3 and 4 (law (26) without and
/// with path planning) and the Monte Carlo of five laws over calibration
/// error levels, in kinematic mode. Writes results.csv, summary.md,
/// success.png, and section4-26.{csv,png}, section4-26-planned.{csv,png}.
#[derive(Args, Clone, Debug)]
pub struct EyeInHandArgs {
    /// Trials per level (random initial pose and calibration error), 1 to
    /// 100000.
    #[arg(long, default_value_t = EyeInHandSweepParams::DEFAULT_TRIALS, value_parser = parse_trials, allow_hyphen_values = true)]
    pub trials: usize,
    /// Calibration error levels s in [0, 1], comma-separated, each once, at
    /// most 100.
    #[arg(long, value_delimiter = ',', value_parser = parse_level,
          default_values_t = EyeInHandSweepParams::DEFAULT_LEVELS, allow_hyphen_values = true)]
    pub levels: Vec<f64>,
    /// Seed of the trials, 0 to 2^64 - 1.
    #[arg(long, default_value_t = DEFAULT_SEED, value_parser = parse_seed, allow_hyphen_values = true)]
    pub seed: u64,
    /// Control and integration step, seconds, 0.0001 to 0.5.
    #[arg(long, default_value_t = PosePlant::DEFAULT.dt_s, value_parser = parse_dt, allow_hyphen_values = true)]
    pub dt: f64,
    /// Where IBVS evaluates its interaction matrix: current, desired or mean.
    #[arg(long, default_value_t = EyeInHandSettings::DEFAULT.ibvs_depth, value_parser = parse_named::<IbvsDepth>)]
    pub ibvs_depth: IbvsDepth,
    /// Integrate every run to t_max instead of stopping once converged.
    #[arg(long)]
    pub no_early_exit: bool,
    /// Fade the rotation in over this width below δ instead of the paper's
    /// switch at δ (which toggles ω while ‖e_ν‖ sits at δ); 0 is the paper.
    #[arg(long, default_value_t = EyeInHandSettings::DEFAULT.gains.delta_ramp, value_parser = parse_ramp, allow_hyphen_values = true)]
    pub delta_ramp: f64,
    /// How a level scales the errors: `exact` (the stated magnitudes with
    /// random signs and axes) or `up-to` (each drawn uniformly up to them).
    #[arg(long, default_value_t = ErrorMagnitude::default(), value_parser = parse_errors)]
    pub errors: ErrorMagnitude,
    /// Law (26)'s success against the switching threshold δ at these
    /// values, comma-separated (`--deltas 0.1`, the sweep's own δ, adds no run).
    #[arg(long, value_delimiter = ',', value_parser = parse_delta, default_values_t = EyeInHandSweepParams::DEFAULT_DELTAS,
          allow_hyphen_values = true)]
    pub deltas: Vec<f64>,
    /// Apply (26)'s switching rule to law (22) too (the paper does not).
    #[arg(long)]
    pub switching_22: bool,
    /// How the laws estimate the rotation and the depth ratios Z/Z*:
    /// `resection` (against the believed 3-D reference points: the paper's
    /// estimate, unbiased under intrinsic error), `resection-depths` (its
    /// ratios, the two-view rotation) or `two-view` (as before issue #17).
    #[arg(long, default_value_t = EyeInHandSettings::DEFAULT.motion_estimate, value_parser = parse_named::<MotionEstimate>)]
    pub motion_estimate: MotionEstimate,
    /// Only the paper's Section 4 case (Figs. 3 and 4): print its final
    /// errors and write its figures, no Monte Carlo.
    #[arg(long)]
    pub section4_only: bool,
    /// Also write the sampled cases (start poses, calibration errors, the
    /// object) to FILE as JSON Lines (format: `experiment::eye_in_hand::cases`).
    #[arg(long, value_name = "FILE")]
    pub write_cases: Option<PathBuf>,
    /// Evaluate the five laws on the cases of FILE (written by
    /// --write-cases or another tool) instead of sampling: writes
    /// case_results.csv, one row per case and law.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["write_cases", "section4_only"])]
    pub cases: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "out/sweep-hybrid")]
    pub out: PathBuf,
    /// Replace the outputs of an earlier run found in the output folder
    /// (without it, such a folder is refused).
    #[arg(long)]
    pub overwrite: bool,
    /// A case is one trial at one level (all five laws, and law (26) at
    /// each extra δ). The whole sweep (no --shard) also writes the Section
    /// 4 runs; `servocell report` writes them for merged shards.
    #[command(flatten)]
    pub shards: ShardArgs,
}

fn parse_errors(text: &str) -> Result<ErrorMagnitude, String> {
    text.parse::<ErrorMagnitude>().map_err(|e| e.to_string())
}

/// One value of a hybrid flag, within the bounds the library's `check`
/// owns; the message leads with the text given, as `'2' is not a level in
/// [0, 1]` (a text that is no number is NaN, which no bound admits).
fn eye_in_hand_number(
    text: &str,
    number: &str,
    check: fn(f64) -> Result<f64, ParamError>,
) -> Result<f64, String> {
    check(number.parse::<f64>().unwrap_or(f64::NAN))
        .map_err(|e| format!("'{text}' is {}", e.problem))
}

fn parse_trials(text: &str) -> Result<usize, String> {
    sweep_count(text, EyeInHandSweepParams::check_trials)
}

fn parse_delta(text: &str) -> Result<f64, String> {
    eye_in_hand_number(text, text.trim(), EyeInHandSweepParams::check_delta)
}

fn parse_level(text: &str) -> Result<f64, String> {
    eye_in_hand_number(text, text.trim(), EyeInHandSweepParams::check_level)
}

fn parse_ramp(text: &str) -> Result<f64, String> {
    eye_in_hand_number(text, text, EyeInHandSweepParams::check_delta_ramp)
}

fn parse_dt(text: &str) -> Result<f64, String> {
    eye_in_hand_number(text, text, EyeInHandSweepParams::check_dt)
}

/// A named value of the library (`serde_names!`: its serde name, and an
/// error listing the names otherwise), as clap's value parser.
fn parse_named<T: std::str::FromStr<Err: std::fmt::Display>>(text: &str) -> Result<T, String> {
    text.parse().map_err(|e: T::Err| e.to_string())
}

/// Runs `servocell sweep eye-in-hand`: prepares `--out` (failing before any
/// work when it is unwritable), runs the two Section 4 runs (for the whole
/// sweep) and the sweep's cases with a progress bar, writes the reports,
/// prints one line. `Interrupted` when Ctrl-C cut the sweep short (what
/// was written is complete and `summary.md` says so).
pub fn sweep_eye_in_hand(args: EyeInHandArgs) -> Result<Finish, String> {
    let params = params_of(&args);
    params.validate().map_err(|e| flag_error(&e))?;
    if args.shards.shard.is_some() || args.shards.resume {
        if args.cases.is_some() {
            return Err(
                "--cases evaluates a case file: it takes no --shard or --resume".to_owned(),
            );
        }
        if args.section4_only {
            return Err(
                "--section4-only runs no cases: it takes no --shard or --resume".to_owned(),
            );
        }
    }
    if let Some(file) = &args.cases {
        let cancel = CancelFlag::on_ctrl_c().map_err(|e| e.to_string())?;
        let _out = claim_out(&args.out, args.overwrite)?;
        return evaluate_cases(&args, file, params.settings(), params.plant(), &cancel)
            .map(super::finish_interrupted);
    }
    let sweep = params.sweep();
    let cases = (EyeInHandSweep::NAME, &params, sweep.case_count());
    let command = shard::SweepCommand::claim(
        "sweep eye-in-hand",
        cases,
        &args.out,
        args.overwrite,
        &args.shards,
    )?;
    let scene = EyeInHandScene::section4().map_err(|e| e.to_string())?;
    if args.section4_only {
        run_section4(&args.out, &scene, &sweep.settings, &sweep.plant)?;
        return Ok(Finish::Done);
    }
    if let Some(file) = &args.write_cases {
        write_cases(&sweep, &scene, file)?;
    }
    command.run(
        ("runs", sweep.runs_per_case(&params.deltas)),
        |shard, progress, cancel| {
            sweep
                .run_shard(&scene, &params.deltas, shard, progress, cancel)
                .map_err(|e| e.to_string())
        },
        |done, skipped, timing| write_eye_in_hand(&args.out, &params, done, skipped, timing, true),
    )
}

/// The sweep's parameters from the flags.
fn params_of(args: &EyeInHandArgs) -> EyeInHandSweepParams {
    EyeInHandSweepParams {
        trials: args.trials,
        levels: args.levels.clone(),
        seed: args.seed,
        dt_s: args.dt,
        ibvs_depth: args.ibvs_depth,
        delta_ramp: args.delta_ramp,
        errors: args.errors,
        deltas: args.deltas.clone(),
        switching_22: args.switching_22,
        motion_estimate: args.motion_estimate,
        early_exit: !args.no_early_exit,
    }
}

/// Section 4, Figs. 3 and 4 ([`write_section4`]), printing a line per run.
fn run_section4(
    out: &Path,
    scene: &EyeInHandScene,
    settings: &EyeInHandSettings,
    plant: &PosePlant,
) -> Result<(), String> {
    for line in write_section4(out, scene, settings, plant).map_err(|e| e.to_string())? {
        println!("{line}");
    }
    Ok(())
}

/// `--write-cases FILE`: the sweep's sampled cases as JSON Lines.
fn write_cases(sweep: &EyeInHandSweep, scene: &EyeInHandScene, file: &Path) -> Result<(), String> {
    // A sweep's journal holds finished work: never written over.
    if let Ok(Some(header)) = crate::experiment::shard::read_journal_header(file) {
        return Err(format!(
            "--write-cases {}: the file is the journal of a sweep {} ({} cases); it is not written over: give another file",
            file.display(),
            header.sweep,
            header.cases
        ));
    }
    let text = sweep.cases_text(scene).map_err(|e| e.to_string())?;
    write_atomic(file, text.as_bytes())
        .map_err(|e| format!("--write-cases {}: {e}", file.display()))?;
    println!(
        "wrote {} cases to {}",
        sweep.levels.len() * sweep.trials,
        file.display()
    );
    Ok(())
}

/// `--cases FILE`: the laws on the given cases; writes case_results.csv.
fn evaluate_cases(
    args: &EyeInHandArgs,
    file: &Path,
    settings: EyeInHandSettings,
    plant: PosePlant,
    cancel: &CancelFlag,
) -> Result<bool, String> {
    let cases = read_cases(file).map_err(|e| format!("--cases {e}"))?;
    let mut sweep = EyeInHandSweep::new(1, vec![0.0], args.seed);
    sweep.plant = plant;
    sweep.settings = settings;
    sweep.early_exit = !args.no_early_exit;
    let runs = cases.cases.len() * sweep.laws.len();
    let bar = progress_bar(runs as u64, "sweep eye-in-hand --cases", "runs");
    let done = evaluate(&sweep, &cases, &|| bar.inc(1), cancel);
    bar.finish_and_clear();
    crate::cancel::begin_writing_outputs();
    write_case_results(&args.out, &done.rows)
        .map_err(|e| format!("--out {}: {e}", args.out.display()))?;
    for law in &sweep.laws {
        let of_law: Vec<_> = done.rows.iter().filter(|r| r.law == *law).collect();
        let success = of_law.iter().filter(|r| r.run.outcome.success()).count();
        println!("{law}: {success}/{} cases succeeded", of_law.len());
    }
    println!(
        "sweep eye-in-hand --cases: {} cases x {} laws; wrote {}",
        cases.cases.len(),
        sweep.laws.len(),
        args.out.join("case_results.csv").display()
    );
    Ok(done.skipped > 0)
}
