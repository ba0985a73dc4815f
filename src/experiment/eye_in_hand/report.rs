//! The files the eye-in-hand experiments write: a CSV and an eight-panel
//! figure per Section 4 run (the panels of the paper's Figs. 3 and 4), and
//! `results.csv`, `summary.md` and `success.png` for the Monte-Carlo sweep.
//! Every file is written atomically.

use std::fmt::Write as _;
use std::path::Path;

use nalgebra::Vector3;
use serde::Serialize;

use super::figure::run_figure;
use super::{
    DeltaRow, ErrorMagnitude, EyeInHandScene, EyeInHandSweep, EyeInHandSweepError, PosePlant,
    RunResult, SweepRow, TrajectorySample, section4_calibration, simulate,
};
use crate::experiment::shard::Timing;
use crate::experiment::tables::{Fixed, Sci, display, markdown_table, write_csv};
use crate::output::{OutputError, write_atomic, write_png_atomic};
use crate::plot::{LineChart, LineStyle, Series};
use crate::servo::EyeInHandLaw;
use crate::servo::EyeInHandSettings;
use crate::servo::malis::stability_condition;

/// What the run took, for the summary.
#[derive(Clone, Copy, Debug)]
pub struct EyeInHandSweepStats {
    /// How the cases were run.
    pub timing: Timing,
    /// Runs left out because the sweep was interrupted.
    pub skipped_runs: usize,
}

/// The columns of a recorded run's CSV, for `points` points.
fn run_header(points: usize) -> Vec<String> {
    let mut header = vec!["t_s".to_owned()];
    for i in 1..=points {
        header.extend([format!("u{i}"), format!("v{i}")]);
    }
    header.extend(
        [
            "tx_m",
            "ty_m",
            "tz_m",
            "rx_rad",
            "ry_rad",
            "rz_rad",
            "e_nu_x",
            "e_nu_y",
            "e_nu_w",
            "e_omega_x",
            "e_omega_y",
            "e_omega_z",
            "v_x",
            "v_y",
            "v_z",
            "w_x",
            "w_y",
            "w_z",
            "rotation_frozen",
        ]
        .map(str::to_owned),
    );
    header
}

/// One record of a recorded run's CSV: one step.
#[derive(Serialize)]
struct RunCsvRow {
    #[serde(serialize_with = "display")]
    t_s: f64,
    /// u1, v1, u2, v2, ... (px).
    pixels: Vec<Fixed<6>>,
    translation_m: [Sci<9>; 3],
    rotation_rad: [Sci<9>; 3],
    e_nu: [Sci<9>; 3],
    e_omega: [Sci<9>; 3],
    linear: [Sci<9>; 3],
    angular: [Sci<9>; 3],
    rotation_frozen: u8,
}

impl RunCsvRow {
    fn of(sample: &TrajectorySample) -> Self {
        let sci = |v: Vector3<f64>| [v.x, v.y, v.z].map(Sci);
        Self {
            t_s: sample.t_s,
            pixels: sample
                .pixels
                .iter()
                .flat_map(|p| [Fixed(p.x), Fixed(p.y)])
                .collect(),
            translation_m: sci(sample.translation_error()),
            rotation_rad: sci(sample.rotation_error()),
            e_nu: sci(sample.e_nu),
            e_omega: sci(sample.e_omega),
            linear: sci(sample.twist.linear),
            angular: sci(sample.twist.angular),
            rotation_frozen: u8::from(sample.rotation_frozen),
        }
    }
}

/// Writes `NAME.csv` and `NAME.png` (the eight panels) into `dir`.
pub fn write_run(
    dir: &Path,
    name: &str,
    scene: &EyeInHandScene,
    run: &RunResult,
    title: &str,
) -> Result<(), OutputError> {
    let points = run.samples.first().map_or(0, |s| s.pixels.len());
    write_csv(
        &dir.join(format!("{name}.csv")),
        &run_header(points),
        run.samples.iter().map(RunCsvRow::of),
    )?;
    let path = dir.join(format!("{name}.png"));
    let image = run_figure(scene, run, title).map_err(|e| OutputError::encode(&path, e))?;
    write_png_atomic(&path, &image)
}

/// The columns of `results.csv`.
const RESULTS_HEADER: &[&str] = &["law", "level", "success", "total"];

/// The columns of `delta_results.csv`.
const DELTA_HEADER: &[&str] = &["law", "delta", "level", "success", "total"];

/// One record of `delta_results.csv`.
#[derive(Serialize)]
struct DeltaCsvRow {
    law: &'static str,
    #[serde(serialize_with = "display")]
    delta: f64,
    #[serde(serialize_with = "display")]
    level: f64,
    success: usize,
    total: usize,
}

impl DeltaCsvRow {
    fn of(row: &DeltaRow) -> Self {
        Self {
            law: "malis-transpose",
            delta: row.delta,
            level: row.level,
            success: row.counts.success,
            total: row.counts.total,
        }
    }
}

/// The δ study as a Markdown table: one row per δ, one column per level.
fn delta_markdown(rows: &[DeltaRow]) -> String {
    let mut levels: Vec<f64> = rows.iter().map(|r| r.level).collect();
    levels.sort_by(f64::total_cmp);
    levels.dedup();
    let mut deltas: Vec<f64> = rows.iter().map(|r| r.delta).collect();
    deltas.sort_by(f64::total_cmp);
    deltas.dedup();
    let header: Vec<String> = std::iter::once("δ".to_owned())
        .chain(levels.iter().map(|l| format!("s = {l}")))
        .collect();
    let body: Vec<Vec<String>> = deltas
        .iter()
        .map(|&delta| {
            std::iter::once(format!("{delta}"))
                .chain(levels.iter().map(|&level| {
                    rows.iter()
                        .find(|r| r.delta == delta && r.level == level)
                        .map_or_else(|| "—".to_owned(), |r| format!("{:.1}", r.counts.percent()))
                }))
                .collect()
        })
        .collect();
    markdown_table(&header, &body)
}

/// One record of `results.csv`.
#[derive(Serialize)]
struct ResultsCsvRow {
    #[serde(serialize_with = "display")]
    law: EyeInHandLaw,
    #[serde(serialize_with = "display")]
    level: f64,
    success: usize,
    total: usize,
}

impl ResultsCsvRow {
    fn of(row: &SweepRow) -> Self {
        Self {
            law: row.law,
            level: row.level,
            success: row.counts.success,
            total: row.counts.total,
        }
    }
}

/// The `summary.md` text.
pub fn summary_markdown(
    sweep: &EyeInHandSweep,
    rows: &[SweepRow],
    stats: EyeInHandSweepStats,
) -> String {
    let runs: usize = rows.iter().map(|r| r.counts.total).sum();
    let mut text = String::from("# Malis Section 4: Monte Carlo over calibration errors\n\n");
    writeln!(
        text,
        "{} trials per level (seed {}), initial poses up to {} m and {:.0}° with every point in view, \
         dt = {} s, t_max = {} s, early exit {}. Level s: {}. Success: pose error < 1 mm \
         and < 0.1° at t_max. Gains λ_ν = {}, λ_ω = {}, δ = {}; law (22) {}; plan t̄ = {} s; \
         IBVS/PBVS λ = {}, IBVS depth {}; motion estimate {} (`--motion-estimate`).\n\n{}\n",
        sweep.trials,
        sweep.seed,
        sweep.max_translation_m,
        sweep.max_rotation_rad.to_degrees(),
        sweep.plant.dt_s,
        sweep.plant.t_max_s,
        if sweep.early_exit { "on" } else { "off" },
        match sweep.magnitude {
            ErrorMagnitude::Exact => {
                "intrinsics exactly ±60·s % (random signs), hand-eye rotation exactly 30·s ° \
                 about a random axis, translation exactly 20·s cm in a random direction, reference \
                 depth exactly ±30·s % (`--errors exact`)"
            }
            ErrorMagnitude::UpTo => {
                "each error drawn uniformly up to: intrinsics ±60·s %, hand-eye rotation \
                 ≤ 30·s °, translation ≤ 20·s cm, reference depth ±30·s % (`--errors up-to`)"
            }
        },
        sweep.settings.gains.lambda_v,
        sweep.settings.gains.lambda_w,
        sweep.settings.gains.delta,
        if sweep.settings.switching_22 {
            "with the switching rule (`--switching-22`)"
        } else {
            "as printed, without the switching rule"
        },
        sweep.settings.plan.duration_s,
        sweep.settings.classic_gain,
        sweep.settings.ibvs_depth,
        sweep.settings.motion_estimate,
        stats.timing.sentence("runs", runs, 1),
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

/// Section 4, Figs. 3 and 4: law (26) without and with path planning from
/// the paper's initial pose; writes each run's CSV and plot into `dir`
/// (`section4-26.{csv,png}`, `section4-26-planned.{csv,png}`) and returns
/// one line per run with its final errors.
pub fn write_section4(
    dir: &Path,
    scene: &EyeInHandScene,
    settings: &EyeInHandSettings,
    plant: &PosePlant,
) -> Result<Vec<String>, EyeInHandSweepError> {
    let calibration = section4_calibration(scene)?;
    let condition = stability_condition(
        scene.mounted.intrinsics(),
        scene.effector_from_camera(),
        &calibration.believed,
    );
    let initial = scene.section4_initial_pose();
    let mut lines = Vec::new();
    for (law, name, figure) in [
        (
            EyeInHandLaw::MalisTranspose,
            "section4-26",
            "Fig. 3: law (26)",
        ),
        (
            EyeInHandLaw::MalisTransposePlanned,
            "section4-26-planned",
            "Fig. 4: law (26) with path planning",
        ),
    ] {
        let run = simulate(
            scene,
            &calibration,
            law,
            settings,
            plant,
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
        write_run(dir, name, scene, &run, &title).map_err(|source| {
            EyeInHandSweepError::Output {
                dir: dir.to_path_buf(),
                source,
            }
        })?;
        lines.push(format!(
            "{figure}: {:?}, final error {:.2e} mm and {:.2e} deg; wrote {name}.csv and {name}.png",
            run.outcome,
            run.final_translation_m * 1e3,
            run.final_rotation_rad.to_degrees(),
        ));
    }
    Ok(lines)
}

/// Writes `results.csv`, `summary.md` and `success.png` into `dir`, and
/// `delta_results.csv` when there is a δ study.
pub fn write_sweep_report(
    dir: &Path,
    sweep: &EyeInHandSweep,
    rows: &[SweepRow],
    deltas: &[DeltaRow],
    stats: EyeInHandSweepStats,
) -> Result<(), OutputError> {
    write_csv(
        &dir.join("results.csv"),
        RESULTS_HEADER,
        rows.iter().map(ResultsCsvRow::of),
    )?;
    let mut summary = summary_markdown(sweep, rows, stats);
    if !deltas.is_empty() {
        write_csv(
            &dir.join("delta_results.csv"),
            DELTA_HEADER,
            deltas.iter().map(DeltaCsvRow::of),
        )?;
        summary.push_str(
            "\n## Law (26) against δ\n\nSuccess (%) of law (26) on the same trials with the \
             switching threshold δ of the rule λ_ω = 0 while ‖e_ν‖ > δ (the paper leaves δ free; \
             `delta_results.csv`):\n\n",
        );
        summary.push_str(&delta_markdown(deltas));
    }
    write_atomic(&dir.join("summary.md"), summary.as_bytes())?;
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
        .map_err(|e| OutputError::encode(&path, e))?;
    write_png_atomic(&path, &image)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::eye_in_hand::SweepCounts;
    use crate::experiment::tables::tests::serde_header;

    #[test]
    fn the_results_header_names_the_row_fields() {
        let row = SweepRow {
            law: EyeInHandLaw::ALL[0],
            level: 0.5,
            counts: SweepCounts::default(),
        };
        assert_eq!(
            serde_header(ResultsCsvRow::of(&row)),
            RESULTS_HEADER.join(",")
        );
    }
}
