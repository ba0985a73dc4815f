//! The files a stereo sweep writes: result tables (CSV), a Markdown summary
//! and plots, each written atomically.

use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;

use super::{OffsetRow, OffsetSweep, RotationRow, RotationSweep, StereoSetup};
use crate::camera::calibration::{Believed, MiscalibrationType};
use crate::experiment::shard::Timing;
use crate::experiment::tables::{display, markdown_table, write_csv};
use crate::output::{OutputError, write_atomic, write_png_atomic};
use crate::plot::{LineChart, LineStyle, Series};
use crate::servo::kim::{KimLaw, normalised_gain};

/// What the run took, for the summary.
#[derive(Clone, Copy, Debug)]
pub struct StereoSweepStats {
    /// How the cases were run.
    pub timing: Timing,
    /// Cases left out because the sweep was interrupted.
    pub skipped_cases: usize,
}

impl StereoSweepStats {
    fn line(&self, trajectories: usize) -> String {
        let interrupted = if self.skipped_cases > 0 {
            format!(
                "\n\n**Interrupted**: {} cases did not run; the tables hold the cases that did.",
                self.skipped_cases
            )
        } else {
            String::new()
        };
        format!(
            "{}{interrupted}",
            self.timing.sentence("trajectories", trajectories, 2)
        )
    }
}

/// The columns of `results.csv`.
const ROTATION_HEADER: &[&str] = &["law", "type", "angle_deg", "converged", "total"];

/// One record of `results.csv`.
#[derive(Serialize)]
struct RotationCsvRow {
    #[serde(serialize_with = "display")]
    law: KimLaw,
    #[serde(rename = "type", serialize_with = "display")]
    miscalibration: MiscalibrationType,
    #[serde(serialize_with = "display")]
    angle_deg: f64,
    converged: usize,
    total: usize,
}

impl RotationCsvRow {
    fn of(row: &RotationRow) -> Self {
        Self {
            law: row.law,
            miscalibration: row.miscalibration,
            angle_deg: row.angle_deg,
            converged: row.counts.converged,
            total: row.counts.total,
        }
    }
}

/// The columns of `offset_results.csv`.
const OFFSET_HEADER: &[&str] = &["law", "offset_cm", "converged", "total"];

/// One record of `offset_results.csv`.
#[derive(Serialize)]
struct OffsetCsvRow {
    #[serde(serialize_with = "display")]
    law: KimLaw,
    #[serde(serialize_with = "display")]
    offset_cm: f64,
    converged: usize,
    total: usize,
}

impl OffsetCsvRow {
    fn of(row: &OffsetRow) -> Self {
        Self {
            law: row.law,
            offset_cm: row.offset_cm,
            converged: row.counts.converged,
            total: row.counts.total,
        }
    }
}

/// What a table shows for a cell with no data (a case an interrupted
/// sweep did not run).
const NOT_RUN: &str = "not run";

/// The normalised gain of each law for the ideal rig, as a Markdown list.
fn gains_section(task: &StereoSetup, laws: &[KimLaw]) -> String {
    let target_image = task.rig.project(&task.target);
    let mut text = String::from(
        "Gains (normalised so the ideal loop, linearised at the target, decays at 1 s⁻¹ at its slowest):\n\n",
    );
    for &law in laws {
        match normalised_gain(law, &Believed::assume_exact(task.rig), &target_image) {
            Ok(gain) => writeln!(text, "- {law}: k = {gain:.6e}").unwrap_or_default(),
            Err(error) => writeln!(text, "- {law}: {error}").unwrap_or_default(),
        }
    }
    text
}

/// Writes `results.csv`, `summary.md`, `convergence.png` and (when the
/// outward type was run) `outward.png` into `dir`.
pub fn write_rotation_report(
    dir: &Path,
    sweep: &RotationSweep,
    task: &StereoSetup,
    rows: &[RotationRow],
    stats: StereoSweepStats,
) -> Result<(), OutputError> {
    write_csv(
        &dir.join("results.csv"),
        ROTATION_HEADER,
        rows.iter().map(RotationCsvRow::of),
    )?;
    let cells = RotationCells { sweep, rows };
    let summary = rotation_summary(&cells, task, stats);
    write_atomic(&dir.join("summary.md"), summary.as_bytes())?;
    write_rotation_plots(dir, &cells)
}

/// The rows of a rotation sweep read cell by cell: one cell per law and
/// angle, over the types run.
struct RotationCells<'a> {
    sweep: &'a RotationSweep,
    rows: &'a [RotationRow],
}

impl<'a> RotationCells<'a> {
    /// The rows of one cell (one per type run).
    fn select(&self, law: KimLaw, angle: f64) -> impl Iterator<Item = &'a RotationRow> + use<'a> {
        self.rows
            .iter()
            .filter(move |row| row.law == law && row.angle_deg == angle)
    }

    /// The average convergence over the types and how many types ran;
    /// `None` for a cell no case of which ran (an interrupted sweep): a
    /// missing result is never shown as 0 %.
    fn average_percent(&self, law: KimLaw, angle: f64) -> Option<(f64, usize)> {
        let (sum, count) = self
            .select(law, angle)
            .fold((0.0, 0usize), |(sum, count), row| {
                (sum + row.counts.percent(), count + 1)
            });
        (count > 0).then(|| (sum / count as f64, count))
    }

    /// Whether any case of the cell ran.
    fn ran(&self, law: KimLaw, angle: f64) -> bool {
        self.select(law, angle).next().is_some()
    }

    /// The converged count of the outward type, if it ran.
    fn outward(&self, law: KimLaw, angle: f64) -> Option<usize> {
        self.select(law, angle)
            .find(|row| row.miscalibration == MiscalibrationType::OUTWARD)
            .map(|row| row.counts.converged)
    }

    /// Fig. 3's cell: the average, with how many types when not all ran.
    fn average_cell(&self, law: KimLaw, angle: f64) -> String {
        let types = self.sweep.types.len();
        match self.average_percent(law, angle) {
            None => NOT_RUN.to_owned(),
            Some((percent, count)) if count < types => {
                format!("{percent:.1} ({count} of {types} types)")
            }
            Some((percent, _)) => format!("{percent:.1}"),
        }
    }

    /// The types unstable at the target, as a continuous loop / as integrated.
    fn unstable_cell(&self, law: KimLaw, angle: f64) -> String {
        if !self.ran(law, angle) {
            return NOT_RUN.to_owned();
        }
        let unstable = |stable: fn(&RotationRow) -> bool| {
            self.select(law, angle).filter(|row| !stable(row)).count()
        };
        format!(
            "{} / {}",
            unstable(|row| row.stability.continuous),
            unstable(|row| row.stability.integrated)
        )
    }

    /// Why trajectories failed: left the view / halted / diverged / away.
    fn failure_cell(&self, law: KimLaw, angle: f64) -> String {
        if !self.ran(law, angle) {
            return NOT_RUN.to_owned();
        }
        let (left, halted, diverged, away) =
            self.select(law, angle)
                .fold((0, 0, 0, 0), |(l, h, d, a), row| {
                    let c = &row.counts;
                    (
                        l + c.left_view,
                        h + c.halted,
                        d + c.diverged,
                        a + c.total - c.converged - c.left_view - c.halted - c.diverged,
                    )
                });
        format!("{left} / {halted} / {diverged} / {away}")
    }

    /// A Markdown table of one row per angle and one column per law.
    fn table(&self, cell: &dyn Fn(KimLaw, f64) -> String) -> String {
        let sweep = self.sweep;
        let header: Vec<String> = std::iter::once("angle (°)".to_owned())
            .chain(sweep.laws.iter().map(|law| law.to_string()))
            .collect();
        let body: Vec<Vec<String>> = sweep
            .angles_deg
            .iter()
            .map(|&angle| {
                std::iter::once(format!("{angle}"))
                    .chain(sweep.laws.iter().map(|&law| cell(law, angle)))
                    .collect()
            })
            .collect();
        markdown_table(&header, &body)
    }

    /// One series per law over the angles, leaving out cells without a value.
    fn series(&self, value: &dyn Fn(KimLaw, f64) -> Option<f64>) -> Vec<Series> {
        let sweep = self.sweep;
        sweep
            .laws
            .iter()
            .map(|&law| Series {
                name: law.to_string(),
                points: sweep
                    .angles_deg
                    .iter()
                    .filter_map(|&angle| value(law, angle).map(|y| (angle, y)))
                    .collect(),
            })
            .collect()
    }
}

/// The text of the rotation sweep's `summary.md`.
fn rotation_summary(cells: &RotationCells, task: &StereoSetup, stats: StereoSweepStats) -> String {
    let sweep = cells.sweep;
    let trajectories: usize = cells.rows.iter().map(|row| row.counts.total).sum();
    let mut summary =
        String::from("# Kim Section V: convergence under rotational miscalibration\n\n");
    writeln!(
        summary,
        "{} start points (seed {}) uniform within {} m of the target, {} types, angles {:?}°, \
         RK4 at dt = {} s for up to {} s, speed limit {}, early exit {}.\n\n{}\n",
        sweep.points,
        sweep.seed,
        task.start_radius_m,
        sweep.types.len(),
        sweep.angles_deg,
        sweep.plant.dt_s,
        sweep.plant.t_max_s,
        sweep
            .plant
            .vmax_m_s
            .map_or("none".to_owned(), |v| format!("{v} m/s")),
        if sweep.early_exit { "on" } else { "off" },
        stats.line(trajectories),
    )
    .unwrap_or_default();
    summary.push_str(&gains_section(task, &sweep.laws));
    summary.push_str("\n## Average convergence over the types (%), Fig. 3\n\n");
    summary.push_str(&cells.table(&|law, angle| cells.average_cell(law, angle)));
    if sweep.types.contains(&MiscalibrationType::OUTWARD) {
        writeln!(
            summary,
            "\n## Both believed cameras rotated outward ({}), converged of {}, Fig. 4\n",
            MiscalibrationType::OUTWARD,
            sweep.points
        )
        .unwrap_or_default();
        summary.push_str(&cells.table(&|law, angle| {
            cells
                .outward(law, angle)
                .map_or(NOT_RUN.to_owned(), |n| n.to_string())
        }));
    }
    summary.push_str(
        "\n## Types whose loop is unstable at the target: as a continuous loop / as integrated (RK4 at dt)\n\n",
    );
    summary.push_str(&cells.table(&|law, angle| cells.unstable_cell(law, angle)));
    summary.push_str("\n## Why trajectories failed (all types): left the view / law halted / diverged / still away at the end\n\n");
    summary.push_str(&cells.table(&|law, angle| cells.failure_cell(law, angle)));
    summary
}

/// Writes `convergence.png` and (when the outward type was run)
/// `outward.png` into `dir`.
fn write_rotation_plots(dir: &Path, cells: &RotationCells) -> Result<(), OutputError> {
    let sweep = cells.sweep;
    let x_range = (
        sweep.angles_deg.first().copied().unwrap_or(0.0) - 0.5,
        sweep.angles_deg.last().copied().unwrap_or(1.0) + 0.5,
    );
    let chart = LineChart {
        title: "Average convergence over the miscalibration types",
        x_label: "rotation of the believed cameras (degrees)",
        y_label: "converged (%)",
        x_range,
        y_range: (0.0, 101.0),

        style: LineStyle::Markers,
    };
    let series = cells.series(&|law, angle| {
        cells
            .average_percent(law, angle)
            .map(|(percent, _)| percent)
    });
    write_chart(&dir.join("convergence.png"), &chart, &series)?;
    if sweep.types.contains(&MiscalibrationType::OUTWARD) {
        let chart = LineChart {
            title: "Both believed cameras rotated outward (-y/+y)",
            x_label: "rotation of the believed cameras (degrees)",
            y_label: "converging start points",
            x_range,
            y_range: (0.0, sweep.points as f64 * 1.01),
            style: LineStyle::Markers,
        };
        let series = cells.series(&|law, angle| cells.outward(law, angle).map(|n| n as f64));
        write_chart(&dir.join("outward.png"), &chart, &series)?;
    }
    Ok(())
}

/// Renders `chart` at 900 × 560 and writes it to `path`.
fn write_chart(path: &Path, chart: &LineChart, series: &[Series]) -> Result<(), OutputError> {
    let image = chart
        .render(series, 900, 560)
        .map_err(|e| OutputError::encode(path, e))?;
    write_png_atomic(path, &image)
}

/// Writes `offset_results.csv`, `summary.md` and `offset.png` into `dir`.
pub fn write_offset_report(
    dir: &Path,
    sweep: &OffsetSweep,
    task: &StereoSetup,
    rows: &[OffsetRow],
    stats: StereoSweepStats,
) -> Result<(), OutputError> {
    write_csv(
        &dir.join("offset_results.csv"),
        OFFSET_HEADER,
        rows.iter().map(OffsetCsvRow::of),
    )?;

    let percent = |law: KimLaw, offset: f64| {
        rows.iter()
            .find(|row| row.law == law && row.offset_cm == offset)
            .map(|row| row.counts.percent())
    };
    let trajectories: usize = rows.iter().map(|row| row.counts.total).sum();
    let mut summary = String::from(
        "# Kim Section V: convergence under errors of the believed camera centres\n\n",
    );
    writeln!(
        summary,
        "Each believed centre moved by the offset in a random direction ({} direction pairs per offset, seed {}), \
         {} start points each, RK4 at dt = {} s for up to {} s, speed limit {}.\n\n{}\n",
        sweep.directions,
        sweep.seed,
        sweep.points,
        sweep.plant.dt_s,
        sweep.plant.t_max_s,
        sweep
            .plant
            .vmax_m_s
            .map_or("none".to_owned(), |v| format!("{v} m/s")),
        stats.line(trajectories),
    )
    .unwrap_or_default();
    summary.push_str(&gains_section(task, &sweep.laws));
    summary.push_str("\n## Convergence (%)\n\n");
    let header: Vec<String> = std::iter::once("offset (cm)".to_owned())
        .chain(sweep.laws.iter().map(|law| law.to_string()))
        .collect();
    let body: Vec<Vec<String>> = sweep
        .offsets_cm
        .iter()
        .map(|&offset| {
            std::iter::once(format!("{offset}"))
                .chain(sweep.laws.iter().map(|&law| {
                    percent(law, offset).map_or(NOT_RUN.to_owned(), |p| format!("{p:.1}"))
                }))
                .collect()
        })
        .collect();
    summary.push_str(&markdown_table(&header, &body));
    write_atomic(&dir.join("summary.md"), summary.as_bytes())?;

    let path = dir.join("offset.png");
    let chart = LineChart {
        title: "Convergence under errors of the believed camera centres",
        x_label: "offset of each believed centre (cm)",
        y_label: "converged (%)",
        x_range: (
            sweep.offsets_cm.first().copied().unwrap_or(0.0) - 0.5,
            sweep.offsets_cm.last().copied().unwrap_or(1.0) + 0.5,
        ),
        y_range: (0.0, 101.0),

        style: LineStyle::Markers,
    };
    let series: Vec<Series> = sweep
        .laws
        .iter()
        .map(|&law| Series {
            name: law.to_string(),
            points: sweep
                .offsets_cm
                .iter()
                .filter_map(|&offset| percent(law, offset).map(|p| (offset, p)))
                .collect(),
        })
        .collect();
    let image = chart
        .render(&series, 900, 560)
        .map_err(|e| OutputError::encode(&path, e))?;
    write_png_atomic(&path, &image)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::stereo::{Counts, LocalStability};
    use crate::experiment::tables::tests::serde_header;

    fn counts() -> Counts {
        Counts {
            converged: 3,
            total: 4,
            ..Counts::default()
        }
    }

    #[test]
    fn the_headers_name_the_row_fields() {
        let rotation = RotationRow {
            law: KimLaw::ALL[0],
            miscalibration: MiscalibrationType::OUTWARD,
            angle_deg: 2.0,
            counts: counts(),
            stability: LocalStability {
                continuous: true,
                integrated: true,
            },
        };
        assert_eq!(
            serde_header(RotationCsvRow::of(&rotation)),
            ROTATION_HEADER.join(",")
        );
        let offset = OffsetRow {
            law: KimLaw::ALL[0],
            offset_cm: 2.0,
            counts: counts(),
        };
        assert_eq!(
            serde_header(OffsetCsvRow::of(&offset)),
            OFFSET_HEADER.join(",")
        );
    }
}
