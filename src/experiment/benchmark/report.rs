//! The benchmark's report, from its parameters and its case records alone
//! (so `servocell report` writes from merged shards what one process
//! writes): `results.csv` (one row per run, every metric), `results.json`
//! (the same with the summaries and the figures: the leaderboard's input),
//! `summary.md`, the plots and `index.html` (static, self-contained: the
//! JSON in the page). Only `summary.md` says how the cases were run (its
//! last line): every other file is the same, byte for byte, however the
//! cases were split.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;
use serde_json::{Value, json};

use super::case::CaseSpec;
use super::metrics::{Failure, RunMetrics};
use super::perturbation::Axis;
use super::run::{BenchmarkParams, BenchmarkRecord};
use super::{BenchmarkError, BenchmarkMode};
use crate::experiment::shard::Timing;
use crate::experiment::tables::write_csv;
use crate::output::write_atomic;
use crate::plot::{Panel, Series, SmallMultiples};
use crate::scenario::TaskKind;

/// The page template; the JSON replaces its placeholder.
const PAGE: &str = include_str!("page.html");

/// What the template holds where the JSON goes.
const PLACEHOLDER: &str = r#"{"servocell_benchmark_placeholder": true}"#;

/// The plots' files.
const SUCCESS_PNG: &str = "benchmark_success.png";
const RETREAT_PNG: &str = "benchmark_retreat.png";
const PATH_PNG: &str = "benchmark_path.png";
const REGION_PNG: &str = "benchmark_kim_region.png";

/// One run as the tables show it.
#[derive(Clone, Debug, Serialize)]
struct RunRow<'a> {
    case: usize,
    task: &'a str,
    variant: &'a str,
    law: &'a str,
    source: String,
    axis: String,
    level: f64,
    unit: &'static str,
    trial: usize,
    success: bool,
    failure: String,
    detail: &'a str,
    stop: &'a str,
    theory_holds: Option<bool>,
    #[serde(flatten)]
    metrics: MetricsColumns,
}

/// The metrics as columns (empty when a case was not set up).
#[derive(Clone, Debug, Default, Serialize)]
struct MetricsColumns {
    time_to_converge_s: Option<f64>,
    path_length_m: Option<f64>,
    path_ratio: Option<f64>,
    max_line_deviation_m: Option<f64>,
    max_retreat_m: Option<f64>,
    rotation_excursion_deg: Option<f64>,
    min_border_px: Option<f64>,
    left_view: Option<bool>,
    peak_joint_speed_rad_s: Option<f64>,
    time_at_limit_s: Option<f64>,
    min_limit_margin_rad: Option<f64>,
    final_position_error_m: Option<f64>,
    final_rotation_error_deg: Option<f64>,
}

impl From<&Option<RunMetrics>> for MetricsColumns {
    fn from(metrics: &Option<RunMetrics>) -> Self {
        let Some(m) = metrics else {
            return Self::default();
        };
        Self {
            time_to_converge_s: m.time_to_converge_s,
            path_length_m: Some(m.path_length_m),
            path_ratio: m.path_ratio,
            max_line_deviation_m: Some(m.max_line_deviation_m),
            max_retreat_m: m.max_retreat_m,
            rotation_excursion_deg: m.rotation_excursion_deg,
            min_border_px: Some(m.min_border_px),
            left_view: Some(m.left_view),
            peak_joint_speed_rad_s: m.peak_joint_speed_rad_s,
            time_at_limit_s: m.time_at_limit_s,
            min_limit_margin_rad: m.min_limit_margin_rad,
            final_position_error_m: Some(m.final_position_error_m),
            final_rotation_error_deg: m.final_rotation_error_deg,
        }
    }
}

/// The runs of one task × law × axis × level, summarised.
#[derive(Clone, Debug, Serialize)]
struct SummaryRow {
    task: String,
    law: String,
    axis: String,
    level: f64,
    runs: usize,
    success_rate: f64,
    median_time_s: Option<f64>,
    median_path_ratio: Option<f64>,
    max_line_deviation_m: Option<f64>,
    max_retreat_m: Option<f64>,
    max_rotation_excursion_deg: Option<f64>,
    worst_border_px: Option<f64>,
    left_view_rate: f64,
    peak_joint_speed_rad_s: Option<f64>,
    median_time_at_limit_s: Option<f64>,
    min_limit_margin_rad: Option<f64>,
    median_final_error_m: Option<f64>,
    theory_holds_rate: Option<f64>,
    failures: BTreeMap<String, usize>,
}

/// A law over every run it had.
#[derive(Clone, Debug, Serialize)]
struct LeaderRow {
    law: String,
    kind: TaskKind,
    source: String,
    runs: usize,
    success_rate: f64,
    nominal_success_rate: f64,
    median_time_s: Option<f64>,
    median_path_ratio: Option<f64>,
    worst_border_px: Option<f64>,
    left_view_rate: f64,
}

/// The summary columns the page and `summary.md` show: key, label, unit,
/// which way is better.
const SUMMARY_METRICS: &[(&str, &str, &str, &str)] = &[
    ("success_rate", "success", "%", "higher"),
    ("median_time_s", "time to converge (median)", "s", "lower"),
    (
        "median_path_ratio",
        "path / straight line (median)",
        "",
        "lower",
    ),
    (
        "max_line_deviation_m",
        "largest deviation from the line",
        "m",
        "lower",
    ),
    (
        "max_retreat_m",
        "largest retreat along the optical axis",
        "m",
        "lower",
    ),
    (
        "max_rotation_excursion_deg",
        "largest rotation excursion",
        "deg",
        "lower",
    ),
    (
        "worst_border_px",
        "closest approach to the border",
        "px",
        "higher",
    ),
    ("left_view_rate", "a feature left the view", "%", "lower"),
    (
        "peak_joint_speed_rad_s",
        "peak joint speed",
        "rad/s",
        "lower",
    ),
    (
        "median_time_at_limit_s",
        "time at a joint limit (median)",
        "s",
        "lower",
    ),
    (
        "min_limit_margin_rad",
        "least joint-limit margin",
        "rad",
        "higher",
    ),
    (
        "median_final_error_m",
        "final TRUE error (median)",
        "m",
        "lower",
    ),
    (
        "theory_holds_rate",
        "stability condition holds",
        "%",
        "higher",
    ),
];

/// Writes the report into `out`; returns the files' names.
pub fn write(
    out: &Path,
    params: &BenchmarkParams,
    records: &[(usize, BenchmarkRecord)],
    timing: Timing,
) -> Result<Vec<&'static str>, BenchmarkError> {
    let cases = params.cases();
    let rows: Vec<RunRow> = records
        .iter()
        .map(|(id, record)| run_row(params, &cases[*id], *id, record))
        .collect();
    let summary = summarise(params, &cases, records);
    let leaderboard = leaderboard(params, &cases, records);
    let mut files = Vec::new();
    let output = |e: crate::output::OutputError| BenchmarkError::Output(e);
    let table: Vec<Vec<String>> = rows.iter().map(csv_record).collect();
    write_csv(&out.join("results.csv"), RUN_COLUMNS, &table).map_err(output)?;
    files.push("results.csv");
    let figures = figures(params, &cases, records)?;
    let mut figure_list = Vec::new();
    for (name, title, caption, png) in &figures {
        crate::output::write_atomic(&out.join(name), png).map_err(output)?;
        files.push(*name);
        figure_list.push(json!({
            "title": title,
            "caption": caption,
            "file": name,
            "src": format!("data:image/png;base64,{}", base64(png)),
        }));
    }
    let document = json!({
        "format": "servocell-benchmark",
        "version": 1,
        "servocell": env!("CARGO_PKG_VERSION"),
        "suite": params.suite,
        "description": params.description,
        "source": params.source,
        "mode": params.mode,
        "mode_description": params.mode.description(),
        "seed": params.seed,
        "trials": params.trials,
        "tasks": params.tasks.iter().map(|t| json!({
            "name": t.name, "kind": t.kind, "scenario": t.scenario,
            "description": t.description, "starts": t.variants,
        })).collect::<Vec<_>>(),
        "laws": params.laws,
        "axes": params.axes.iter().map(|a| json!({
            "name": a.name, "unit": a.name.unit(), "levels": a.levels,
        })).collect::<Vec<_>>(),
        "metrics": SUMMARY_METRICS.iter().map(|(key, label, unit, better)| json!({
            "key": key, "label": label, "unit": unit, "better": better,
        })).collect::<Vec<_>>(),
        "summary": summary,
        "leaderboard": leaderboard,
        "runs": rows,
        "figures": figure_list,
    });
    let mut text = serde_json::to_string_pretty(&without_figure_data(&document))?;
    text.push('\n');
    write_atomic(&out.join("results.json"), text.as_bytes()).map_err(output)?;
    files.push("results.json");
    let embedded = serde_json::to_string(&document)?
        // Every `<` escaped (valid JSON: it only occurs in strings), so no
        // string can open or close a tag or a comment in the page.
        .replace('<', "\\u003c");
    let page = PAGE.replacen(PLACEHOLDER, &embedded, 1);
    write_atomic(&out.join("index.html"), page.as_bytes()).map_err(output)?;
    files.push("index.html");
    let markdown = summary_markdown(
        params,
        &summary,
        &leaderboard,
        records.len(),
        &cases,
        timing,
    );
    write_atomic(&out.join("summary.md"), markdown.as_bytes()).map_err(output)?;
    files.push("summary.md");
    Ok(files)
}

/// The columns of `results.csv`, in order.
const RUN_COLUMNS: &[&str] = &[
    "case",
    "task",
    "variant",
    "law",
    "source",
    "axis",
    "level",
    "unit",
    "trial",
    "success",
    "failure",
    "detail",
    "stop",
    "theory_holds",
    "time_to_converge_s",
    "path_length_m",
    "path_ratio",
    "max_line_deviation_m",
    "max_retreat_m",
    "rotation_excursion_deg",
    "min_border_px",
    "left_view",
    "peak_joint_speed_rad_s",
    "time_at_limit_s",
    "min_limit_margin_rad",
    "final_position_error_m",
    "final_rotation_error_deg",
];

/// A run's `results.csv` record: its JSON values in [`RUN_COLUMNS`] order
/// (an absent value empty, floats in their shortest exact form).
fn csv_record(row: &RunRow) -> Vec<String> {
    let value = serde_json::to_value(row).unwrap_or(Value::Null);
    RUN_COLUMNS
        .iter()
        .map(|key| match value.get(key) {
            None | Some(Value::Null) => String::new(),
            Some(Value::String(text)) => text.clone(),
            Some(other) => other.to_string(),
        })
        .collect()
}

/// Standard base64 with padding (RFC 4648), for the page's images.
fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut text = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for i in 0..4 {
            if i <= chunk.len() {
                text.push(ALPHABET[(n >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                text.push('=');
            }
        }
    }
    text
}

/// The document with the figures named by file instead of embedded.
fn without_figure_data(document: &Value) -> Value {
    let mut copy = document.clone();
    if let Some(figures) = copy.get_mut("figures").and_then(Value::as_array_mut) {
        for figure in figures {
            if let Some(object) = figure.as_object_mut() {
                object.remove("src");
            }
        }
    }
    copy
}

/// The table row of case `id`.
fn run_row<'a>(
    params: &'a BenchmarkParams,
    case: &CaseSpec,
    id: usize,
    record: &'a BenchmarkRecord,
) -> RunRow<'a> {
    let task = &params.tasks[case.task];
    let law = &params.laws[case.law];
    RunRow {
        case: id,
        task: &task.name,
        variant: &task.variants[case.variant],
        law: &law.name,
        source: law.source.to_string(),
        axis: case.perturbation.axis_name(),
        level: case.perturbation.level,
        unit: BenchmarkParams::unit(case.perturbation.axis),
        trial: case.trial,
        success: record.success,
        failure: record.failure.map(|f| f.to_string()).unwrap_or_default(),
        detail: &record.detail,
        stop: &record.stop,
        theory_holds: record.theory_holds,
        metrics: MetricsColumns::from(&record.metrics),
    }
}

/// The median of the finite `values`, `None` when there are none.
fn median(values: impl IntoIterator<Item = f64>) -> Option<f64> {
    let mut values: Vec<f64> = values.into_iter().filter(|v| v.is_finite()).collect();
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let middle = values.len() / 2;
    Some(if values.len() % 2 == 1 {
        values[middle]
    } else {
        0.5 * (values[middle - 1] + values[middle])
    })
}

/// The largest (or, with `min`, the smallest) of the finite `values`.
fn extreme(values: impl IntoIterator<Item = f64>, min: bool) -> Option<f64> {
    values
        .into_iter()
        .filter(|v| v.is_finite())
        .reduce(|a, b| if (b < a) == min { b } else { a })
}

/// A percentage of `count` in `total`.
fn percent(count: usize, total: usize) -> f64 {
    if total == 0 {
        0.0
    } else {
        100.0 * count as f64 / total as f64
    }
}

/// The summary of a group of runs.
fn summary_row(
    task: &str,
    law: &str,
    axis: String,
    level: f64,
    group: &[&BenchmarkRecord],
) -> SummaryRow {
    let metric = |f: fn(&RunMetrics) -> Option<f64>| {
        group
            .iter()
            .filter_map(|r| r.metrics.as_ref().and_then(f))
            .collect::<Vec<f64>>()
    };
    let successes: Vec<&&BenchmarkRecord> = group.iter().filter(|r| r.success).collect();
    let mut failures = BTreeMap::new();
    for record in group {
        if let Some(failure) = record.failure {
            *failures.entry(failure.to_string()).or_insert(0) += 1;
        }
    }
    let with_theory: Vec<bool> = group.iter().filter_map(|r| r.theory_holds).collect();
    SummaryRow {
        task: task.to_owned(),
        law: law.to_owned(),
        axis,
        level,
        runs: group.len(),
        success_rate: percent(successes.len(), group.len()),
        median_time_s: median(
            successes
                .iter()
                .filter_map(|r| r.metrics.as_ref().and_then(|m| m.time_to_converge_s)),
        ),
        median_path_ratio: median(metric(|m| m.path_ratio)),
        max_line_deviation_m: extreme(metric(|m| Some(m.max_line_deviation_m)), false),
        max_retreat_m: extreme(metric(|m| m.max_retreat_m), false),
        max_rotation_excursion_deg: extreme(metric(|m| m.rotation_excursion_deg), false),
        worst_border_px: extreme(metric(|m| Some(m.min_border_px)), true),
        left_view_rate: percent(
            group
                .iter()
                .filter(|r| r.metrics.as_ref().is_some_and(|m| m.left_view))
                .count(),
            group.len(),
        ),
        peak_joint_speed_rad_s: extreme(metric(|m| m.peak_joint_speed_rad_s), false),
        median_time_at_limit_s: median(metric(|m| m.time_at_limit_s)),
        min_limit_margin_rad: extreme(metric(|m| m.min_limit_margin_rad), true),
        median_final_error_m: median(metric(|m| Some(m.final_position_error_m))),
        theory_holds_rate: (!with_theory.is_empty()).then(|| {
            percent(
                with_theory.iter().filter(|h| **h).count(),
                with_theory.len(),
            )
        }),
        failures,
    }
}

/// A summary group: task, law, axis name and the level's bits.
type GroupKey = (usize, usize, String, u64);

/// Per task × law × axis × level, in case order.
fn summarise(
    params: &BenchmarkParams,
    cases: &[CaseSpec],
    records: &[(usize, BenchmarkRecord)],
) -> Vec<SummaryRow> {
    let mut groups: Vec<(GroupKey, Vec<&BenchmarkRecord>)> = Vec::new();
    for (id, record) in records {
        let case = &cases[*id];
        let key = (
            case.task,
            case.law,
            case.perturbation.axis_name(),
            case.perturbation.level.to_bits(),
        );
        match groups.iter_mut().find(|(k, _)| *k == key) {
            Some((_, group)) => group.push(record),
            None => groups.push((key, vec![record])),
        }
    }
    groups
        .into_iter()
        .map(|((task, law, axis, level), group)| {
            summary_row(
                &params.tasks[task].name,
                &params.laws[law].name,
                axis,
                f64::from_bits(level),
                &group,
            )
        })
        .collect()
}

/// Per law over all its runs, in the laws' order.
fn leaderboard(
    params: &BenchmarkParams,
    cases: &[CaseSpec],
    records: &[(usize, BenchmarkRecord)],
) -> Vec<LeaderRow> {
    params
        .laws
        .iter()
        .enumerate()
        .map(|(index, law)| {
            let runs: Vec<(&CaseSpec, &BenchmarkRecord)> = records
                .iter()
                .map(|(id, r)| (&cases[*id], r))
                .filter(|(c, _)| c.law == index)
                .collect();
            let nominal: Vec<&BenchmarkRecord> = runs
                .iter()
                .filter(|(c, _)| c.perturbation.axis.is_none())
                .map(|(_, r)| *r)
                .collect();
            let metric = |f: fn(&RunMetrics) -> Option<f64>| {
                runs.iter()
                    .filter_map(|(_, r)| r.metrics.as_ref().and_then(f))
                    .collect::<Vec<f64>>()
            };
            LeaderRow {
                law: law.name.clone(),
                kind: law.kind,
                source: law.source.to_string(),
                runs: runs.len(),
                success_rate: percent(runs.iter().filter(|(_, r)| r.success).count(), runs.len()),
                nominal_success_rate: percent(
                    nominal.iter().filter(|r| r.success).count(),
                    nominal.len(),
                ),
                median_time_s: median(
                    runs.iter()
                        .filter(|(_, r)| r.success)
                        .filter_map(|(_, r)| r.metrics.as_ref().and_then(|m| m.time_to_converge_s)),
                ),
                median_path_ratio: median(metric(|m| m.path_ratio)),
                worst_border_px: extreme(metric(|m| Some(m.min_border_px)), true),
                left_view_rate: percent(
                    runs.iter()
                        .filter(|(_, r)| r.metrics.as_ref().is_some_and(|m| m.left_view))
                        .count(),
                    runs.len(),
                ),
            }
        })
        .collect()
}

/// A figure: file name, title, caption, PNG bytes.
type Figure = (&'static str, String, String, Vec<u8>);

/// The plots: success against each axis's level (small multiples, one per
/// axis), and per eye-in-hand task the camera's retreat and its path ratio
/// over the variants.
fn figures(
    params: &BenchmarkParams,
    cases: &[CaseSpec],
    records: &[(usize, BenchmarkRecord)],
) -> Result<Vec<Figure>, BenchmarkError> {
    let legend: Vec<String> = params.laws.iter().map(|l| l.name.clone()).collect();
    let mut figures = Vec::new();
    let by_case: Vec<(&CaseSpec, &BenchmarkRecord)> =
        records.iter().map(|(id, r)| (&cases[*id], r)).collect();
    // Success by level: per axis, per law, the nominal case at level 0.
    let mut panels = Vec::new();
    for axis in &params.axes {
        // The nominal case is level 0 of every axis but the sensor's (no
        // sensor at all, not a black image or a global shutter).
        let nominal = axis.name.nominal_is_zero();
        let mut levels: Vec<f64> = nominal
            .then_some(0.0)
            .into_iter()
            .chain(axis.levels.iter().copied())
            .collect();
        levels.sort_by(f64::total_cmp);
        levels.dedup();
        let series: Vec<Series> = params
            .laws
            .iter()
            .enumerate()
            .filter_map(|(law, info)| {
                let points: Vec<(f64, f64)> = levels
                    .iter()
                    .filter_map(|&level| {
                        let group: Vec<&BenchmarkRecord> = by_case
                            .iter()
                            .filter(|(c, _)| {
                                c.law == law
                                    && match c.perturbation.axis {
                                        None => {
                                            nominal && level == 0.0 && !axis.levels.contains(&0.0)
                                        }
                                        Some(a) => a == axis.name && c.perturbation.level == level,
                                    }
                            })
                            .map(|(_, r)| *r)
                            .collect();
                        (!group.is_empty()).then(|| {
                            (
                                level,
                                percent(group.iter().filter(|r| r.success).count(), group.len()),
                            )
                        })
                    })
                    .collect();
                // A line needs two points; an axis whose nominal case is
                // not its level 0 may have one level, drawn as a marker.
                (points.len() > usize::from(nominal)).then(|| Series {
                    name: info.name.clone(),
                    points,
                })
            })
            .collect();
        if series.is_empty() {
            continue;
        }
        let (lo, hi) = (levels[0], levels[levels.len() - 1]);
        // The x span the dodge and the padding scale with (one level: a
        // unit about it).
        let span = if hi > lo { hi - lo } else { hi.abs().max(1.0) };
        // Each law's points a little to the side of the others' (a dodge),
        // so that equal rates do not hide each other's markers.
        let count = series.len() as f64;
        let series: Vec<Series> = series
            .into_iter()
            .enumerate()
            .map(|(index, line)| Series {
                points: line
                    .points
                    .iter()
                    .map(|&(x, y)| (x + (index as f64 - (count - 1.0) / 2.0) * span * 0.012, y))
                    .collect(),
                ..line
            })
            .collect();
        let pad = if hi > lo {
            (span * 0.06).max(1e-9)
        } else {
            0.5 * span
        };
        panels.push(Panel {
            title: format!("{} ({})", axis.name, axis.name.unit()),
            x_range: (lo - pad, hi + pad),
            y_range: (-5.0, 105.0),
            series,
        });
    }
    if !panels.is_empty() {
        let png = render(
            &SmallMultiples {
                title: "Success rate against each perturbation's level",
                x_label: "level",
                y_label: "success (%)",
                legend: &legend,
                columns: 3,
                panel_size: (420, 300),
            },
            &panels,
        )?;
        figures.push((
            SUCCESS_PNG,
            "Success by perturbation level".to_owned(),
            "One panel per axis: the share of a law's runs (over its tasks, variants and trials) that converged, at each level; level 0 is the nominal case. The laws' markers are set a little apart so that equal rates stay visible.".to_owned(),
            png,
        ));
    }
    if let Some(png) = super::region::kim_region_map(params)? {
        figures.push((
            REGION_PNG,
            "Kim's task: outcome by start, and the certified region".to_owned(),
            "Starts on a slice through the target (parallel to the image planes), each run kinematically with a Kim law and the believed pair of the case (the task's first variant's miscalibration type at angle 0 and at the suite's camera-rotation levels), coloured by outcome; the outline is the Lyapunov region of the closed loop as integrated (grown along the true map to at most half the start radius), which Kim's stability analysis certifies: every start inside it converges. No outline: no region could be certified, which does not mean the loop fails.".to_owned(),
            png,
        ));
    }
    for (file, title, caption, label, metric) in [
        (
            RETREAT_PNG,
            "Camera retreat along the optical axis",
            "Per eye-in-hand task, the wrist camera's largest retreat behind both its start and its goal (nominal cases), over the task's variants in order: Chaumette's IBVS retreat under a rotation about the optical axis grows with the angle.",
            "retreat (m)",
            (|m: &RunMetrics| m.max_retreat_m) as fn(&RunMetrics) -> Option<f64>,
        ),
        (
            PATH_PNG,
            "Path length over the straight line",
            "Per task, the moving point's path (the wrist camera's centre, or the tool point) over the straight-line distance from its start to its goal (nominal cases; 1 is a straight line), over the task's variants in order.",
            "path / straight line",
            (|m: &RunMetrics| m.path_ratio) as fn(&RunMetrics) -> Option<f64>,
        ),
    ] {
        let mut panels = Vec::new();
        for (task_index, task) in params.tasks.iter().enumerate() {
            let series: Vec<Series> = params
                .laws
                .iter()
                .enumerate()
                .filter(|(_, l)| l.kind == task.kind)
                .filter_map(|(law, info)| {
                    let points: Vec<(f64, f64)> = (0..task.variants.len())
                        .filter_map(|variant| {
                            let values: Vec<f64> = by_case
                                .iter()
                                .filter(|(c, _)| {
                                    c.task == task_index
                                        && c.law == law
                                        && c.variant == variant
                                        && c.perturbation.axis.is_none()
                                })
                                .filter_map(|(_, r)| r.metrics.as_ref().and_then(metric))
                                .collect();
                            median(values).map(|v| ((variant + 1) as f64, v))
                        })
                        .collect();
                    (!points.is_empty()).then(|| Series {
                        name: info.name.clone(),
                        points,
                    })
                })
                .collect();
            if series.is_empty() {
                continue;
            }
            let top = series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.1))
                .fold(0.0, f64::max);
            let bottom = series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.1))
                .fold(top, f64::min)
                .min(if file == PATH_PNG { 1.0 } else { 0.0 });
            let span = (top - bottom).max(1e-3);
            panels.push(Panel {
                title: format!("{} ({})", task.name, task.variants.join(", ")),
                x_range: (0.5, task.variants.len() as f64 + 0.5),
                y_range: (bottom - 0.05 * span, top + 0.08 * span),
                series,
            });
        }
        if panels.is_empty() {
            continue;
        }
        let png = render(
            &SmallMultiples {
                title,
                x_label: "variant",
                y_label: label,
                legend: &legend,
                columns: 3,
                panel_size: (420, 300),
            },
            &panels,
        )?;
        figures.push((file, title.to_owned(), caption.to_owned(), png));
    }
    Ok(figures)
}

/// A figure as PNG bytes.
fn render(figure: &SmallMultiples, panels: &[Panel]) -> Result<Vec<u8>, BenchmarkError> {
    let image = figure.render(panels)?;
    let mut png = Vec::new();
    image::DynamicImage::ImageRgb8(image)
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|source| BenchmarkError::Png {
            what: "a plot",
            source,
        })?;
    Ok(png)
}

/// A value for a Markdown table: 3 significant digits, `–` when none.
fn cell(value: Option<f64>) -> String {
    match value {
        Some(v) if v.is_finite() => {
            if v == 0.0 {
                "0".to_owned()
            } else {
                let digits = (2 - v.abs().log10().floor() as i32).clamp(0, 6) as usize;
                format!("{v:.digits$}")
            }
        }
        _ => "–".to_owned(),
    }
}

/// `summary.md`.
fn summary_markdown(
    params: &BenchmarkParams,
    summary: &[SummaryRow],
    leaderboard: &[LeaderRow],
    runs: usize,
    cases: &[CaseSpec],
    timing: Timing,
) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# Benchmark: suite {}\n", params.suite);
    if !params.description.is_empty() {
        let _ = writeln!(md, "{}\n", params.description);
    }
    let _ = writeln!(
        md,
        "Mode: **{}**: {}. {runs} of {} runs; seed {}, {} trial{} per case; suite {}.\n",
        params.mode,
        params.mode.description(),
        cases.len(),
        params.seed,
        params.trials,
        if params.trials == 1 { "" } else { "s" },
        params.source
    );
    let unrendered: Vec<String> = params
        .axes
        .iter()
        .filter(|a| params.mode != BenchmarkMode::Loop && a.name.needs_images())
        .map(|a| a.name.to_string())
        .collect();
    if !unrendered.is_empty() {
        let _ = writeln!(
            md,
            "Not run: the axes {} act on the rendered images, and this mode renders none (run the suite with `--mode loop`).\n",
            unrendered.join(", ")
        );
    }
    let _ = writeln!(md, "## Laws\n");
    let _ = writeln!(
        md,
        "| law | task kind | source | runs | success | nominal success | time to converge (median) | path / line (median) | closest to border | left view |"
    );
    let _ = writeln!(md, "|---|---|---|---:|---:|---:|---:|---:|---:|---:|");
    for row in leaderboard {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {:.1} % | {:.1} % | {} s | {} | {} px | {:.1} % |",
            row.law,
            row.kind.label(),
            row.source,
            row.runs,
            row.success_rate,
            row.nominal_success_rate,
            cell(row.median_time_s),
            cell(row.median_path_ratio),
            cell(row.worst_border_px),
            row.left_view_rate
        );
    }
    for task in &params.tasks {
        let _ = writeln!(md, "\n## Task {} ({})\n", task.name, task.kind.label());
        if !task.description.is_empty() {
            let _ = writeln!(md, "{}\n", task.description);
        }
        let _ = writeln!(
            md,
            "Scenario `{}`; variants: {}.\n",
            task.scenario,
            task.variants.join(", ")
        );
        let _ = writeln!(
            md,
            "| law | perturbation | runs | success | time (median) | path / line | retreat | rotation excursion | closest to border | stability condition | failures |"
        );
        let _ = writeln!(md, "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|");
        for row in summary.iter().filter(|r| r.task == task.name) {
            let perturbation = if row.axis == "none" {
                "nominal".to_owned()
            } else {
                let unit = row.axis.parse::<Axis>().map_or("", Axis::unit);
                format!("{} {} {unit}", row.axis, row.level)
            };
            let failures: Vec<String> = row
                .failures
                .iter()
                .map(|(name, count)| format!("{name} {count}"))
                .collect();
            let _ = writeln!(
                md,
                "| {} | {perturbation} | {} | {:.0} % | {} s | {} | {} m | {} deg | {} px | {} | {} |",
                row.law,
                row.runs,
                row.success_rate,
                cell(row.median_time_s),
                cell(row.median_path_ratio),
                cell(row.max_retreat_m),
                cell(row.max_rotation_excursion_deg),
                cell(row.worst_border_px),
                row.theory_holds_rate
                    .map_or("–".to_owned(), |r| format!("{r:.0} %")),
                failures.join(", ")
            );
        }
    }
    let _ = writeln!(md, "\n## Failures\n");
    let _ = writeln!(
        md,
        "{}\n",
        Failure::ALL
            .iter()
            .map(|f| f.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    let ran = match timing {
        Timing::Run {
            wall_time_s,
            threads,
            resumed_cases,
        } => format!(
            "Ran in {wall_time_s:.1} s on {} ({threads} threads){}.",
            crate::machine::describe(),
            if resumed_cases > 0 {
                format!(", {resumed_cases} cases resumed from the journal")
            } else {
                String::new()
            }
        ),
        Timing::Merged { shards } => format!("Merged from {shards} shards by `servocell report`."),
    };
    let _ = writeln!(md, "{ran}");
    if params.mode == BenchmarkMode::Kinematic {
        let _ = writeln!(
            md,
            "\nKinematic mode: the joint metrics are empty (the ideal plant has no joints)."
        );
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_is_rfc_4648() {
        // The RFC's test vectors.
        for (bytes, text) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(bytes.as_bytes()), text);
        }
    }

    #[test]
    fn medians_and_extremes_skip_what_is_not_a_number() {
        assert_eq!(median([3.0, f64::NAN, 1.0, 2.0]), Some(2.0));
        assert_eq!(median([4.0, 1.0, 2.0, 3.0]), Some(2.5));
        assert_eq!(median(std::iter::empty()), None);
        assert_eq!(extreme([2.0, -1.0, f64::INFINITY], true), Some(-1.0));
        assert_eq!(extreme([2.0, -1.0], false), Some(2.0));
    }

    #[test]
    fn a_table_cell_has_three_significant_digits() {
        assert_eq!(cell(Some(0.012345)), "0.0123");
        assert_eq!(cell(Some(123.456)), "123");
        assert_eq!(cell(Some(1.5)), "1.50");
        assert_eq!(cell(None), "–");
    }
}
