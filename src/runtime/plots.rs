//! The plots of a run: the TRUE error, the image error, the commanded
//! twist and the joint velocities over time, and the features' paths in
//! the image plane.

use super::RunRecord;
use super::run_log::LogRow;
use crate::plot::{
    ImagePanel, ImagePath, Layout, LegendPlacement, LineChart, LineStyle, PlotError, Scale, Series,
    decades,
};
use crate::scenario::TaskKind;

/// A chart's owned labels and its y scale (its ranges come from the data).
pub(super) struct Chart {
    title: String,
    y_label: String,
    y_scale: Scale,
}

pub(super) fn chart_image(chart: &Chart, series: &[Series]) -> Result<image::RgbImage, PlotError> {
    let finite = || {
        series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|(x, y)| x.is_finite() && y.is_finite())
    };
    let x_max = finite().map(|p| p.0).fold(0.0f64, f64::max).max(1e-3);
    let y_range = match chart.y_scale {
        Scale::Linear => {
            let (y_min, y_max) =
                finite().fold((0.0f64, 0.0f64), |(lo, hi), p| (lo.min(p.1), hi.max(p.1)));
            let pad = ((y_max - y_min) * 0.05).max(1e-6);
            (y_min - pad, y_max + pad)
        }
        Scale::Log => decades(finite().map(|p| p.1)),
    };
    let line_chart = LineChart {
        title: &chart.title,
        x_label: "simulated time (s)",
        y_label: &chart.y_label,
        x_range: (0.0, x_max),
        y_range,
        style: LineStyle::Lines,
    };
    let layout = Layout {
        y_scale: chart.y_scale,
        legend: LegendPlacement::Right,
    };
    line_chart.render_with(series, 900, 480, layout)
}

/// Per camera (in the order the cameras first appear), each feature's
/// measured path through the run and its last desired pixel; the image
/// sizes from `sizes`.
pub(super) fn image_panels(rows: &[LogRow], sizes: &[(String, (u32, u32))]) -> Vec<ImagePanel> {
    let mut panels: Vec<(String, Vec<(String, ImagePath)>)> = Vec::new();
    for feature in rows.iter().flat_map(|row| &row.features) {
        let index = match panels
            .iter()
            .position(|(camera, _)| *camera == feature.camera)
        {
            Some(index) => index,
            None => {
                panels.push((feature.camera.clone(), Vec::new()));
                panels.len() - 1
            }
        };
        let paths = &mut panels[index].1;
        let path = match paths.iter().position(|(name, _)| *name == feature.name) {
            Some(index) => &mut paths[index].1,
            None => {
                let path = ImagePath {
                    points: Vec::new(),
                    desired: None,
                };
                paths.push((feature.name.clone(), path));
                &mut paths.last_mut().expect("just pushed").1
            }
        };
        if let Some(pixel) = feature.measured_px {
            path.points.push((pixel.x, pixel.y));
        }
        if let Some(pixel) = feature.desired_px {
            path.desired = Some((pixel.x, pixel.y));
        }
    }
    panels
        .into_iter()
        .map(|(camera, paths)| {
            let paths: Vec<ImagePath> = paths.into_iter().map(|(_, path)| path).collect();
            // A camera of no known size: the extent of its features.
            let extent = || {
                let pixels = paths.iter().flat_map(|p| p.points.iter().chain(&p.desired));
                let (u, v) = pixels.fold((1.0f64, 1.0f64), |(u, v), p| (u.max(p.0), v.max(p.1)));
                (u.ceil() as u32 + 1, v.ceil() as u32 + 1)
            };
            ImagePanel {
                size_px: sizes
                    .iter()
                    .find(|(name, _)| *name == camera)
                    .map_or_else(extent, |(_, size)| *size),
                camera,
                paths,
            }
        })
        .collect()
}

/// The plots of a run: file name, chart, series (NaN points left out).
pub(super) fn plots(record: &RunRecord, task: TaskKind) -> Vec<(&'static str, Chart, Vec<Series>)> {
    let series = |name: &str, value: &dyn Fn(&LogRow) -> f64| Series {
        name: name.to_owned(),
        points: record
            .rows
            .iter()
            .map(|row| (row.t_s, value(row)))
            .filter(|(_, y)| y.is_finite())
            .collect(),
    };
    let mut errors = vec![series("position error (mm)", &|row| row.error_m * 1e3)];
    if task == TaskKind::EyeInHand {
        errors.push(series("rotation error (deg)", &|row| {
            row.error_rad.to_degrees()
        }));
    }
    let axes = ["x", "y", "z"];
    let mut velocities: Vec<Series> = (0..3)
        .map(|i| {
            series(&format!("v{} (mm/s)", axes[i]), &|row| {
                row.twist_in_world[i] * 1e3
            })
        })
        .collect();
    if task == TaskKind::EyeInHand {
        velocities.extend((0..3).map(|i| {
            series(&format!("w{} (deg/s)", axes[i]), &|row| {
                row.twist_in_world[3 + i].to_degrees()
            })
        }));
    }
    let dof = record.rows.first().map_or(0, |row| row.q.len());
    let joints = (0..dof)
        .map(|j| series(&format!("joint {j}"), &|row| row.q_dot[j]))
        .collect();
    vec![
        (
            "error.png",
            Chart {
                title: "TRUE error".to_owned(),
                y_label: "mm, deg (log scale)".to_owned(),
                y_scale: Scale::Log,
            },
            errors,
        ),
        (
            "image_error.png",
            Chart {
                title: "image error the law sees".to_owned(),
                y_label: "px (log scale)".to_owned(),
                y_scale: Scale::Log,
            },
            vec![series("image error (px)", &|row| row.image_error_px)],
        ),
        (
            "velocities.png",
            Chart {
                title: "commanded twist (world frame)".to_owned(),
                y_label: "mm/s, deg/s".to_owned(),
                y_scale: Scale::Linear,
            },
            velocities,
        ),
        (
            "joints.png",
            Chart {
                title: "measured joint velocities".to_owned(),
                y_label: "rad/s".to_owned(),
                y_scale: Scale::Linear,
            },
            joints,
        ),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runtime::run_log::{features_csv, test_row as row};
    use crate::runtime::task::ImageFeature;

    #[test]
    fn image_panels_follow_each_feature_per_camera_and_keep_the_last_desired_pixel() {
        let feature =
            |camera: &str, name: &str, measured: Option<(f64, f64)>, desired: f64| ImageFeature {
                camera: camera.to_owned(),
                name: name.to_owned(),
                measured_px: measured.map(|(u, v)| nalgebra::Vector2::new(u, v)),
                desired_px: Some(nalgebra::Vector2::new(desired, desired)),
            };
        let mut rows = vec![row(0.0, vec![]), row(0.1, vec![]), row(0.2, vec![])];
        rows[0].features = vec![
            feature("wrist", "marker0", Some((1.0, 2.0)), 5.0),
            feature("wrist", "marker1", Some((3.0, 4.0)), 6.0),
        ];
        rows[1].features = vec![
            feature("wrist", "marker0", None, 5.0),
            feature("wrist", "marker1", Some((3.5, 4.5)), 7.0),
        ];
        rows[2].features = vec![feature("stereo_left", "gripper", Some((9.0, 9.0)), 8.0)];
        let panels = image_panels(&rows, &[("wrist".to_owned(), (320, 240))]);
        assert_eq!(panels.len(), 2);
        assert_eq!(
            (panels[0].camera.as_str(), panels[0].size_px),
            ("wrist", (320, 240))
        );
        assert_eq!(panels[0].paths[0].points, vec![(1.0, 2.0)]);
        assert_eq!(panels[0].paths[1].points, vec![(3.0, 4.0), (3.5, 4.5)]);
        assert_eq!(panels[0].paths[1].desired, Some((7.0, 7.0)));
        assert_eq!(panels[1].camera, "stereo_left");
        assert_eq!(panels[1].size_px, (10, 10));
        let csv = features_csv(&rows);
        assert_eq!(csv.lines().count(), 1 + 5);
        assert!(csv.contains("\n0.1,wrist,marker0,NaN,NaN,5,5\n"), "{csv}");
    }
}
