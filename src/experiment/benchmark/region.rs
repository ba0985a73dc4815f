//! Theory beside observation for Kim's task: a region map. A slice of
//! start positions through the target (the plane of the world's x and z
//! axes, parallel to the cameras' image planes), each start run with a
//! Kim law and the believed pair of a case, coloured by its outcome, with
//! the region Kim's stability analysis certifies drawn on it: the
//! Lyapunov sublevel set of the closed loop as integrated
//! ([`crate::experiment::lyapunov`]), inside which every start converges.
//!
//! The starts are run kinematically (the sweep's point plant ṙ = u, RK4,
//! over the task's duration), so the map is the same in both modes.

use nalgebra::{Point3, Vector3};

use super::run::BenchmarkParams;
use super::{BenchmarkError, CaseError};
use crate::experiment::stereo::{EarlyExit, PointPlant, StereoOutcome, StereoSetup, simulate};
use crate::plot::{CategoryMaps, CategoryPanel};
use crate::scenario::{Scenario, TaskKind};
use crate::servo::kim::KimLaw;

/// Starts per side of the slice.
const GRID: usize = 31;

/// The outcome classes, their names and colours.
const CLASSES: [(&str, [u8; 3]); 4] = [
    ("converged", [120, 190, 120]),
    ("not converged", [240, 180, 60]),
    ("left a view", [220, 80, 70]),
    ("halted or diverged", [150, 150, 150]),
];

fn class(outcome: &StereoOutcome) -> usize {
    match outcome {
        StereoOutcome::Converged { .. } => 0,
        StereoOutcome::NotConverged { .. } => 1,
        StereoOutcome::LeftView { .. } => 2,
        StereoOutcome::Halted { .. } | StereoOutcome::Diverged { .. } => 3,
    }
}

/// The region map of the benchmark's first stereo task, per Kim law of the
/// benchmark and per camera-rotation angle (0 and the suite's levels), as
/// PNG bytes; `None` without a stereo task or a Kim law.
pub fn kim_region_map(params: &BenchmarkParams) -> Result<Option<Vec<u8>>, BenchmarkError> {
    let Some(task) = params.tasks.iter().find(|t| t.kind == TaskKind::Stereo) else {
        return Ok(None);
    };
    let laws: Vec<KimLaw> = params
        .laws
        .iter()
        .filter(|l| l.source == super::LawSource::BuiltIn)
        .filter_map(|l| l.name.parse().ok())
        .collect();
    if laws.is_empty() {
        return Ok(None);
    }
    let fail = |e: CaseError| BenchmarkError::RegionMap {
        task: task.name.clone(),
        source: Box::new(e),
    };
    let sets = task.sets.first().cloned().unwrap_or_default();
    let scenario = Scenario::load_with_overrides(Some(task.scenario.as_ref()), &sets)
        .map_err(|e| fail(e.into()))?;
    let cell = scenario
        .cell(Some(task.scenario.as_ref()))
        .map_err(|e| fail(e.into()))?;
    let stereo = cell.stereo().map_err(|e| fail(e.into()))?;
    let setup = StereoSetup {
        rig: stereo.rig,
        target: stereo.target,
        start_radius_m: stereo.start_radius_m,
        tolerance_m: scenario.task.tolerance_m,
    };
    let plant = PointPlant {
        t_max_s: scenario.task.duration_s,
        ..PointPlant::default()
    };
    let mut angles = vec![0.0];
    for axis in params
        .axes
        .iter()
        .filter(|a| a.name == super::Axis::CameraRotation)
    {
        angles.extend(axis.levels.iter().copied().filter(|&l| l != 0.0));
    }
    let radius = setup.start_radius_m;
    let step = 2.0 * radius / (GRID - 1) as f64;
    let starts: Vec<(f64, f64)> = (0..GRID * GRID)
        .map(|i| {
            (
                -radius + step * (i % GRID) as f64,
                -radius + step * (i / GRID) as f64,
            )
        })
        .collect();
    let at = |(x, z): (f64, f64)| setup.target + Vector3::new(x, 0.0, z);
    let mut panels = Vec::new();
    for &angle in &angles {
        let mut angled = scenario.clone();
        angled.stereo.error_angle_deg = angle;
        let (believed, _) =
            crate::runtime::task::stereo_belief(&angled, &cell).map_err(|e| fail(e.into()))?;
        for &law in &laws {
            let controller = setup
                .controller(law, believed.rig)
                .map_err(|e| fail(e.into()))?;
            let exit = EarlyExit::certified(&setup, &controller, &plant);
            let cells = starts
                .iter()
                .map(|&offset| {
                    let start: Point3<f64> = at(offset);
                    let certified = exit.target.is_some_and(|region| region.contains(&start));
                    (
                        offset,
                        class(&simulate(&setup, &controller, &plant, &exit, start)),
                        certified,
                    )
                })
                .collect();
            panels.push(CategoryPanel {
                title: format!("{law}, {} {angle} deg", angled.stereo.error_type),
                x_range: (-radius - step / 2.0, radius + step / 2.0),
                y_range: (-radius - step / 2.0, radius + step / 2.0),
                cell: step,
                cells,
            });
        }
    }
    let legend: Vec<(String, [u8; 3])> =
        CLASSES.iter().map(|(n, c)| ((*n).to_owned(), *c)).collect();
    let image = CategoryMaps {
        title: &format!(
            "Kim's task: outcome by start, and the certified region (outlined); task {}",
            task.name
        ),
        x_label: "start x − target x (m)",
        y_label: "start z − target z (m)",
        legend: &legend,
        outline_label: "certified (Lyapunov)",
        columns: laws.len().min(4),
        panel_size: (330, 330),
    }
    .render(&panels)?;
    let mut png = Vec::new();
    image::DynamicImage::ImageRgb8(image)
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|source| BenchmarkError::Png {
            what: "the region map",
            source,
        })?;
    Ok(Some(png))
}
