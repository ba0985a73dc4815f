//! The files the eye-in-hand experiments write: a CSV and an eight-panel
//! figure per Section 4 run (the panels of the paper's Figs. 3 and 4), and
//! `results.csv`, `summary.md` and `success.png` for the Monte-Carlo sweep.
//! Every file is written atomically.

use std::fmt::Write as _;
use std::path::Path;

use super::figure::run_figure;
use super::{HybridScene, HybridSweep, RunResult, SweepRow};
use crate::experiment::stereo::report::markdown_table;
use crate::output::{OutputError, write_atomic, write_png_atomic};
use crate::plot::{LineChart, LineStyle, Series};

/// What the run took, for the summary.
#[derive(Clone, Copy, Debug)]
pub struct HybridSweepStats {
    /// Wall-clock time of the sweep, s.
    pub wall_time_s: f64,
    /// Worker threads used.
    pub threads: usize,
    /// Runs left out because the sweep was interrupted.
    pub skipped_runs: usize,
}

fn encode_error(path: &Path, message: String) -> OutputError {
    OutputError::Encode {
        path: path.to_path_buf(),
        message,
    }
}

/// The per-step CSV of a recorded run.
pub fn run_csv(run: &RunResult) -> String {
    let mut csv = String::from("t_s");
    let points = run.samples.first().map_or(0, |s| s.pixels.len());
    for i in 1..=points {
        write!(csv, ",u{i},v{i}").unwrap_or_default();
    }
    csv.push_str(
        ",tx_m,ty_m,tz_m,rx_rad,ry_rad,rz_rad,e_nu_x,e_nu_y,e_nu_w,e_omega_x,e_omega_y,e_omega_z,\
         v_x,v_y,v_z,w_x,w_y,w_z,rotation_frozen\n",
    );
    for s in &run.samples {
        write!(csv, "{}", s.t_s).unwrap_or_default();
        for p in &s.pixels {
            write!(csv, ",{:.6},{:.6}", p.x, p.y).unwrap_or_default();
        }
        let t = s.translation_error();
        let r = s.rotation_error();
        for v in [t, r, s.e_nu, s.e_omega, s.twist.linear, s.twist.angular] {
            write!(csv, ",{:.9e},{:.9e},{:.9e}", v.x, v.y, v.z).unwrap_or_default();
        }
        writeln!(csv, ",{}", u8::from(s.rotation_frozen)).unwrap_or_default();
    }
    csv
}

/// Writes `NAME.csv` and `NAME.png` (the eight panels) into `dir`.
pub fn write_run(
    dir: &Path,
    name: &str,
    scene: &HybridScene,
    run: &RunResult,
    title: &str,
) -> Result<(), OutputError> {
    write_atomic(&dir.join(format!("{name}.csv")), run_csv(run).as_bytes())?;
    let path = dir.join(format!("{name}.png"));
    let image = run_figure(scene, run, title).map_err(|m| encode_error(&path, m))?;
    write_png_atomic(&path, &image)
}

/// The `results.csv` text: `law,level,success,total`.
pub fn results_csv(rows: &[SweepRow]) -> String {
    let mut csv = String::from("law,level,success,total\n");
    for row in rows {
        writeln!(
            csv,
            "{},{},{},{}",
            row.law, row.level, row.counts.success, row.counts.total
        )
        .unwrap_or_default();
    }
    csv
}

/// The `summary.md` text.
pub fn summary_markdown(sweep: &HybridSweep, rows: &[SweepRow], stats: HybridSweepStats) -> String {
    let runs: usize = rows.iter().map(|r| r.counts.total).sum();
    let mut text = String::from("# Malis Section 4: Monte Carlo over calibration errors\n\n");
    writeln!(
        text,
        "{} trials per level (seed {}), initial poses up to {} m and {:.0}° with every point in view, \
         dt = {} s, t_max = {} s, early exit {}. Level s: intrinsics ±60·s %, hand-eye rotation \
         ≤ 30·s °, translation ≤ 20·s cm, reference depth ±30·s %. Success: pose error < 1 mm \
         and < 0.1° at t_max. Gains λ_ν = {}, λ_ω = {}, δ = {}; plan t̄ = {} s; IBVS/PBVS λ = {}, \
         IBVS depth {}.\n\n{} runs in {:.1} s on {} threads of {}: {:.0} runs/s.\n",
        sweep.trials,
        sweep.seed,
        sweep.max_translation_m,
        sweep.max_rotation_rad.to_degrees(),
        sweep.plant.dt_s,
        sweep.plant.t_max_s,
        if sweep.early_exit { "on" } else { "off" },
        sweep.settings.gains.lambda_v,
        sweep.settings.gains.lambda_w,
        sweep.settings.gains.delta,
        sweep.settings.plan.duration_s,
        sweep.settings.classic_gain,
        sweep.settings.ibvs_depth,
        runs,
        stats.wall_time_s,
        stats.threads,
        crate::machine::describe(),
        runs as f64 / stats.wall_time_s.max(1e-9),
    )
    .unwrap_or_default();
    if stats.skipped_runs > 0 {
        writeln!(
            text,
            "**Interrupted**: {} runs did not run; the table holds the runs that did.\n",
            stats.skipped_runs
        )
        .unwrap_or_default();
    }
    let header: Vec<String> = [
        "law",
        "level",
        "success",
        "success %",
        "all in front",
        "all in image",
        "condition held (all runs)",
        "failures",
        "condition held on failures",
        "behind / halted / diverged / away",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let body: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            let c = &r.counts;
            vec![
                r.law.to_string(),
                format!("{}", r.level),
                format!("{}/{}", c.success, c.total),
                format!("{:.1}", c.percent()),
                c.in_front.to_string(),
                c.in_image.to_string(),
                c.condition_held.to_string(),
                c.failures.to_string(),
                c.failures_condition_held.to_string(),
                format!("{} / {} / {} / {}", c.behind, c.halted, c.diverged, c.away),
            ]
        })
        .collect();
    text.push_str("\n## Results\n\n");
    text.push_str(&markdown_table(&header, &body));
    text.push_str(
        "\n\"condition\": sym(R̃Ã) > 0 and sym(R̃Ã⁻ᵀ) > 0 (Theorems 2 and 4), evaluated from the \
         true and believed calibrations. \"all in image\": every point inside the 640×480 image \
         at every step (the kinematic mode keeps measuring outside it).\n",
    );
    text
}

/// Writes `results.csv`, `summary.md` and `success.png` into `dir`.
pub fn write_sweep_report(
    dir: &Path,
    sweep: &HybridSweep,
    rows: &[SweepRow],
    stats: HybridSweepStats,
) -> Result<(), OutputError> {
    write_atomic(&dir.join("results.csv"), results_csv(rows).as_bytes())?;
    write_atomic(
        &dir.join("summary.md"),
        summary_markdown(sweep, rows, stats).as_bytes(),
    )?;
    let path = dir.join("success.png");
    let series: Vec<Series> = sweep
        .laws
        .iter()
        .map(|&law| Series {
            name: law.to_string(),
            points: rows
                .iter()
                .filter(|r| r.law == law)
                .map(|r| (100.0 * r.level, r.counts.percent()))
                .collect(),
        })
        .collect();
    let chart = LineChart {
        title: "Success under calibration errors (1 mm, 0.1 deg within 40 s)",
        x_label: "calibration error level (% of the maximum errors)",
        y_label: "success (%)",
        x_range: (-2.0, 102.0),
        y_range: (0.0, 101.0),

        style: LineStyle::Markers,
    };
    let image = chart
        .render(&series, 900, 560)
        .map_err(|m| encode_error(&path, m))?;
    write_png_atomic(&path, &image)
}
