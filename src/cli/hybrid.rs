//! `servocell sweep hybrid`: the flags ([`HybridArgs`]) and the command
//! ([`sweep_hybrid`]). Parsing stays in the struct, the work in the library.

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;

use super::{claim_out, count, distinct, parse_seed, progress_bar};

use servocell::cancel::{self, CancelFlag};
use servocell::experiment::hybrid::report::{HybridSweepStats, write_run, write_sweep_report};
use servocell::experiment::hybrid::{
    HybridScene, HybridSweep, PosePlant, section4_calibration, simulate,
};
use servocell::servo::classic::IbvsDepth;
use servocell::servo::malis::{MalisGains, stability_condition};
use servocell::servo::{EyeInHandLaw, EyeInHandSettings};

/// Malis's Section 4: the two runs of Figs. 3 and 4 (law (26) without and
/// with path planning) and the Monte Carlo of five laws over calibration
/// error levels, in kinematic mode. Writes results.csv, summary.md,
/// success.png, and section4-26.{csv,png}, section4-26-planned.{csv,png}.
#[derive(Args, Clone, Debug)]
pub struct HybridArgs {
    /// Trials per level (random initial pose and calibration error), 1 to
    /// 100000.
    #[arg(long, default_value_t = 500, value_parser = count::<1, 100_000>, allow_hyphen_values = true)]
    pub trials: u64,
    /// Calibration error levels s in [0, 1], comma-separated, each once, at
    /// most 100.
    #[arg(long, value_delimiter = ',', value_parser = parse_level,
          default_value = "0,0.25,0.5,0.75,1", allow_hyphen_values = true)]
    pub levels: Vec<f64>,
    /// Seed of the trials, 0 to 2^64 - 1.
    #[arg(long, default_value_t = 1, value_parser = parse_seed, allow_hyphen_values = true)]
    pub seed: u64,
    /// Control and integration step, seconds, 0.0001 to 0.5.
    #[arg(long, default_value_t = 0.02, value_parser = parse_dt, allow_hyphen_values = true)]
    pub dt: f64,
    /// Where IBVS evaluates its interaction matrix: current, desired or mean.
    #[arg(long, default_value = "current", value_parser = parse_ibvs_depth)]
    pub ibvs_depth: IbvsDepth,
    /// Integrate every run to t_max instead of stopping once converged.
    #[arg(long)]
    pub no_early_exit: bool,
    /// Fade the rotation in over this width below δ instead of the paper's
    /// switch at δ (which toggles ω while ‖e_ν‖ sits at δ); 0 is the paper.
    #[arg(long, default_value_t = 0.0, value_parser = parse_ramp, allow_hyphen_values = true)]
    pub delta_ramp: f64,
    /// Output folder.
    #[arg(long, default_value = "out/sweep-hybrid")]
    pub out: PathBuf,
    /// Replace the outputs of an earlier run found in the output folder
    /// (without it, such a folder is refused).
    #[arg(long)]
    pub overwrite: bool,
}

fn parse_level(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(value) if (0.0..=1.0).contains(&value) => Ok(value),
        _ => Err(format!("'{text}' is not a level in [0, 1]")),
    }
}

fn parse_ramp(text: &str) -> Result<f64, String> {
    let delta = MalisGains::default().delta;
    match text.parse::<f64>() {
        Ok(value) if (0.0..=delta).contains(&value) => Ok(value),
        _ => Err(format!(
            "'{text}' is not a ramp in [0, {delta}] (δ = {delta})"
        )),
    }
}

fn parse_dt(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(value) if value.is_finite() && (1e-4..=0.5).contains(&value) => Ok(value),
        _ => Err(format!("'{text}' is not a step from 0.0001 to 0.5 seconds")),
    }
}

fn parse_ibvs_depth(text: &str) -> Result<IbvsDepth, String> {
    text.parse()
}

/// Runs `servocell sweep hybrid`: prepares `--out` (failing before any
/// work when it is unwritable), runs the two Section 4 runs and the sweep
/// with a progress bar, writes the reports, prints one line. Returns
/// whether Ctrl-C cut the sweep short (what was written is complete and
/// `summary.md` says so).
pub fn sweep_hybrid(args: HybridArgs) -> Result<bool, String> {
    if args.levels.is_empty() {
        return Err("--levels: no level given".to_owned());
    }
    if args.levels.len() > 100 {
        return Err(format!(
            "--levels: {} levels given, at most 100 allowed",
            args.levels.len()
        ));
    }
    distinct("--levels", &args.levels)?;
    let cancel = CancelFlag::on_ctrl_c()?;
    let out = &args.out;
    let out_error = |e: &dyn std::fmt::Display| format!("--out {}: {e}", out.display());
    let _out = claim_out(out, args.overwrite)?;
    let scene = HybridScene::section4().map_err(|e| e.to_string())?;
    let plant = PosePlant {
        dt_s: args.dt,
        ..PosePlant::default()
    };
    let defaults = EyeInHandSettings::default();
    let settings = EyeInHandSettings {
        ibvs_depth: args.ibvs_depth,
        gains: MalisGains {
            delta_ramp: args.delta_ramp,
            ..defaults.gains
        },
        ..defaults
    };

    // Section 4, Figs. 3 and 4.
    let calibration = section4_calibration(&scene).map_err(|e| e.to_string())?;
    let condition = stability_condition(
        scene.mounted.intrinsics(),
        scene.effector_from_camera(),
        &calibration.believed,
    );
    let initial = scene.section4_initial_pose();
    for (law, name, figure) in [
        (EyeInHandLaw::Hybrid26, "section4-26", "Fig. 3: law (26)"),
        (
            EyeInHandLaw::Hybrid26Planned,
            "section4-26-planned",
            "Fig. 4: law (26) with path planning",
        ),
    ] {
        let run = simulate(
            &scene,
            &calibration,
            law,
            &settings,
            &plant,
            &initial,
            false,
            true,
        );
        let title = format!(
            "{figure}; {:?}; final error {:.2e} m, {:.2e} deg; all in image: {}; \
             stability condition min eig {:.2} / {:.2}",
            run.outcome,
            run.final_translation_m,
            run.final_rotation_rad.to_degrees(),
            run.always_in_image,
            condition.rotation_min_eigenvalue,
            condition.translation_min_eigenvalue,
        );
        write_run(out, name, &scene, &run, &title).map_err(|e| out_error(&e))?;
    }

    let mut sweep = HybridSweep::new(args.trials as usize, args.levels.clone(), args.seed);
    sweep.plant = plant;
    sweep.settings = settings;
    sweep.early_exit = !args.no_early_exit;
    let bar = progress_bar(sweep.run_count() as u64, "sweep hybrid", "runs");
    let started = Instant::now();
    let done = sweep
        .run(&scene, &|| bar.inc(1), &cancel)
        .map_err(|e| e.to_string())?;
    bar.finish_and_clear();
    cancel::begin_writing_outputs();
    let stats = HybridSweepStats {
        wall_time_s: started.elapsed().as_secs_f64(),
        threads: rayon::current_num_threads(),
        skipped_runs: done.skipped,
    };
    let rows = done.rows;
    write_sweep_report(out, &sweep, &rows, stats).map_err(|e| out_error(&e))?;
    println!(
        "sweep hybrid: {} runs in {:.1} s; wrote results.csv, summary.md, success.png and the Section 4 runs to {}",
        sweep.run_count(),
        stats.wall_time_s,
        out.display()
    );
    Ok(stats.skipped_runs > 0)
}
