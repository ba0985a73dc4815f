//! The eight-panel figure of a recorded Section 4 run: the panels of the
//! paper's Figs. 3 and 4.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{EyeInHandScene, RunResult, TrajectorySample};
use crate::plot::{PlotError, clipped_segments};

type DrawResult = Result<(), Box<dyn std::error::Error + Send + Sync>>;

const XYZ: [RGBColor; 3] = [
    RGBColor(200, 30, 45),
    RGBColor(40, 150, 60),
    RGBColor(20, 90, 200),
];

fn range_of(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if !(lo.is_finite() && hi.is_finite()) {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-9);
    (lo - pad, hi + pad)
}

/// A panel of three components against time.
fn time_panel(
    area: &DrawingArea<BitMapBackend, Shift>,
    title: &str,
    y_label: &str,
    samples: &[TrajectorySample],
    value: &dyn Fn(&TrajectorySample) -> [f64; 3],
    names: [&str; 3],
) -> DrawResult {
    let t_max = samples.last().map_or(1.0, |s| s.t_s).max(1e-3);
    let y = range_of(samples.iter().flat_map(value));
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..t_max, y.0..y.1)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc(y_label)
        .label_style(("sans-serif", 13))
        .draw()?;
    for (c, color) in XYZ.iter().enumerate() {
        // One clipped segment at a time (`clipped_segments` says why a
        // wide polyline spills out of its panel).
        chart
            .draw_series(
                clipped_segments(
                    samples.iter().map(|s| (s.t_s, value(s)[c])),
                    (0.0, t_max),
                    y,
                )
                .into_iter()
                .map(|segment| PathElement::new(segment, color.stroke_width(2))),
            )?
            .label(names[c])
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font(("sans-serif", 13))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// Panel (a): the image trajectories, v down, start triangles, end circles.
fn image_panel(
    area: &DrawingArea<BitMapBackend, Shift>,
    scene: &EyeInHandScene,
    samples: &[TrajectorySample],
    reference: &[nalgebra::Vector2<f64>],
) -> DrawResult {
    let (w, h) = scene.image_size;
    let (w, h) = (f64::from(w), f64::from(h));
    let u = range_of(
        samples
            .iter()
            .flat_map(|s| s.pixels.iter().map(|p| p.x))
            .chain([-0.5, w - 0.5]),
    );
    let v = range_of(
        samples
            .iter()
            .flat_map(|s| s.pixels.iter().map(|p| p.y))
            .chain([-0.5, h - 0.5]),
    );
    let mut chart = ChartBuilder::on(area)
        .caption(
            "(a) image trajectories (triangle: start, circle: reference)",
            ("sans-serif", 20),
        )
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .build_cartesian_2d(u.0..u.1, v.1..v.0)?;
    chart
        .configure_mesh()
        .x_desc("u (px)")
        .y_desc("v (px)")
        .label_style(("sans-serif", 13))
        .draw()?;
    chart.draw_series(std::iter::once(PathElement::new(
        vec![
            (-0.5, -0.5),
            (w - 0.5, -0.5),
            (w - 0.5, h - 0.5),
            (-0.5, h - 0.5),
            (-0.5, -0.5),
        ],
        BLACK.stroke_width(1),
    )))?;
    let points = samples.first().map_or(0, |s| s.pixels.len());
    for (i, r) in reference.iter().enumerate().take(points) {
        let color = Palette99::pick(i).to_rgba();
        chart.draw_series(LineSeries::new(
            samples.iter().map(|s| (s.pixels[i].x, s.pixels[i].y)),
            color.stroke_width(1),
        ))?;
        if let Some(first) = samples.first() {
            let p = first.pixels[i];
            chart.draw_series(std::iter::once(TriangleMarker::new(
                (p.x, p.y),
                6,
                color.filled(),
            )))?;
            chart.draw_series(std::iter::once(Text::new(
                format!("{}", i + 1),
                (p.x, p.y),
                ("sans-serif", 12),
            )))?;
        }
        chart.draw_series(std::iter::once(Circle::new(
            (r.x, r.y),
            5,
            color.stroke_width(2),
        )))?;
    }
    Ok(())
}

/// Panel (b): the points and the camera frame along the trajectory.
fn space_panel(
    area: &DrawingArea<BitMapBackend, Shift>,
    scene: &EyeInHandScene,
    samples: &[TrajectorySample],
) -> DrawResult {
    let all = samples
        .iter()
        .map(|s| s.world_from_camera.translation.vector)
        .chain(scene.points.iter().map(|p| p.coords));
    let coords: Vec<nalgebra::Vector3<f64>> = all.collect();
    let x = range_of(coords.iter().map(|c| c.x));
    let y = range_of(coords.iter().map(|c| c.y));
    let z = range_of(coords.iter().map(|c| c.z));
    let mut chart = ChartBuilder::on(area)
        .caption(
            "(b) points and camera frames (x red, y green, z blue)",
            ("sans-serif", 20),
        )
        .margin(10)
        .build_cartesian_3d(x.0..x.1, z.0..z.1, y.0..y.1)?;
    chart.with_projection(|mut p| {
        p.pitch = 0.45;
        p.yaw = 0.7;
        p.scale = 0.85;
        p.into_matrix()
    });
    chart
        .configure_axes()
        .label_style(("sans-serif", 11))
        .draw()?;
    // Plotted as (x, z, y): depth along the second axis, image-down along
    // the third, so the reference camera looks along the second axis.
    chart.draw_series(
        scene
            .points
            .iter()
            .map(|p| Circle::new((p.x, p.z, p.y), 3, BLACK.filled())),
    )?;
    chart.draw_series(LineSeries::new(
        samples.iter().map(|s| {
            let c = s.world_from_camera.translation.vector;
            (c.x, c.z, c.y)
        }),
        BLACK.stroke_width(1),
    ))?;
    let every = (samples.len() / 40).max(1);
    let length = 0.06;
    for s in samples.iter().step_by(every).chain(samples.last()) {
        let c = s.world_from_camera.translation.vector;
        let r = s.world_from_camera.rotation.to_rotation_matrix();
        for (axis, color) in XYZ.iter().enumerate() {
            let tip = c + r.matrix().column(axis) * length;
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(c.x, c.z, c.y), (tip.x, tip.z, tip.y)],
                color.stroke_width(1),
            )))?;
        }
    }
    Ok(())
}

fn draw_panels(
    root: &DrawingArea<BitMapBackend, Shift>,
    scene: &EyeInHandScene,
    run: &RunResult,
    title: &str,
) -> DrawResult {
    root.fill(&WHITE)?;
    let (top, body) = root.split_vertically(40);
    top.draw(&Text::new(title.to_owned(), (12, 8), ("sans-serif", 24)))?;
    let panels = body.split_evenly((4, 2));
    let samples = &run.samples;
    let reference = scene.reference_image();
    image_panel(&panels[0], scene, samples, &reference)?;
    space_panel(&panels[1], scene, samples)?;
    time_panel(
        &panels[2],
        "(c) e_nu (normalised image error of point 9, log depth ratio)",
        "e_nu",
        samples,
        &|s| s.e_nu.into(),
        ["x", "y", "w"],
    )?;
    time_panel(
        &panels[3],
        "(d) e_omega (estimated theta-u, tracked)",
        "rad",
        samples,
        &|s| s.e_omega.into(),
        ["x", "y", "z"],
    )?;
    time_panel(
        &panels[4],
        "(e) translation error (camera centre in F*)",
        "m",
        samples,
        &|s| s.translation_error().into(),
        ["x", "y", "z"],
    )?;
    time_panel(
        &panels[5],
        "(f) rotation error (theta-u of reference_from_camera)",
        "deg",
        samples,
        &|s| (s.rotation_error() * 180.0 / std::f64::consts::PI).into(),
        ["x", "y", "z"],
    )?;
    time_panel(
        &panels[6],
        "(g) end-effector translational velocity",
        "m/s",
        samples,
        &|s| s.twist.linear.into(),
        ["x", "y", "z"],
    )?;
    time_panel(
        &panels[7],
        "(h) end-effector rotational velocity",
        "rad/s",
        samples,
        &|s| s.twist.angular.into(),
        ["x", "y", "z"],
    )?;
    root.present()?;
    Ok(())
}

/// The eight panels of Figs. 3/4 for a recorded run, as one RGB image.
pub fn run_figure(
    scene: &EyeInHandScene,
    run: &RunResult,
    title: &str,
) -> Result<image::RgbImage, PlotError> {
    let (width, height) = (1600u32, 2040u32);
    let mut buffer = vec![0u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (width, height)).into_drawing_area();
        draw_panels(&root, scene, run, title).map_err(|source| PlotError::draw(title, source))?;
    }
    image::RgbImage::from_raw(width, height, buffer).ok_or_else(|| PlotError::buffer_size(title))
}
