//! Line charts rendered to PNG images with plotters.

use plotters::prelude::*;

/// Distinct colours for up to six series (then they repeat).
const SERIES_COLORS: [RGBColor; 6] = [
    RGBColor(200, 30, 45),
    RGBColor(240, 140, 0),
    RGBColor(20, 90, 200),
    RGBColor(40, 160, 70),
    RGBColor(120, 60, 170),
    RGBColor(90, 90, 90),
];

/// The polyline through `points` cut into straight segments and clipped to
/// the rectangle `x` × `y` (Liang–Barsky), for drawing one segment at a
/// time.
///
/// Two things make plotters draw a wide line outside its chart: nothing
/// clips a drawing area to its own rectangle (only the whole bitmap is a
/// bound), and a polyline wider than one pixel is turned into one polygon
/// whose corners at sharp reversals are offset-line intersections with no
/// limit on how far they lie (only the outer corners are capped), so a
/// zigzag draws spikes far beyond its data, across neighbouring panels.
/// Each segment drawn as its own two-point path has no corners, and
/// clipping keeps points outside the axis ranges inside the chart.
pub fn clipped_segments(
    points: impl IntoIterator<Item = (f64, f64)>,
    x: (f64, f64),
    y: (f64, f64),
) -> Vec<[(f64, f64); 2]> {
    let (x_lo, x_hi) = (x.0.min(x.1), x.0.max(x.1));
    let (y_lo, y_hi) = (y.0.min(y.1), y.0.max(y.1));
    let mut segments = Vec::new();
    let mut previous: Option<(f64, f64)> = None;
    for point in points {
        if !(point.0.is_finite() && point.1.is_finite()) {
            previous = None;
            continue;
        }
        if let Some(start) = previous {
            let d = (point.0 - start.0, point.1 - start.1);
            let (mut t0, mut t1) = (0.0f64, 1.0f64);
            let mut inside = true;
            for (p, q) in [
                (-d.0, start.0 - x_lo),
                (d.0, x_hi - start.0),
                (-d.1, start.1 - y_lo),
                (d.1, y_hi - start.1),
            ] {
                if p == 0.0 {
                    if q < 0.0 {
                        inside = false;
                    }
                } else {
                    let r = q / p;
                    if p < 0.0 {
                        t0 = t0.max(r);
                    } else {
                        t1 = t1.min(r);
                    }
                }
            }
            if inside && t0 <= t1 {
                segments.push([
                    (start.0 + t0 * d.0, start.1 + t0 * d.1),
                    (start.0 + t1 * d.0, start.1 + t1 * d.1),
                ]);
            }
        }
        previous = Some(point);
    }
    segments
}

/// One named line of a chart.
pub struct Series {
    /// Legend label.
    pub name: String,
    /// (x, y) points in drawing order.
    pub points: Vec<(f64, f64)>,
}

/// What a chart shows and how its axes are labelled.
pub struct LineChart<'a> {
    /// Caption above the chart.
    pub title: &'a str,
    /// x-axis label.
    pub x_label: &'a str,
    /// y-axis label.
    pub y_label: &'a str,
    /// x range.
    pub x_range: (f64, f64),
    /// y range.
    pub y_range: (f64, f64),
    /// How the series are drawn.
    pub style: LineStyle,
}

/// How a chart draws its series.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LineStyle {
    /// Few points per series (a sweep): a marker on every point, and lines
    /// thinner series by series so that coincident series stay visible.
    Markers,
    /// Many points per series (a time series): thin lines, no markers.
    Lines,
}

/// Decimals for axis labels over `range`: about two significant digits of
/// its span (0 for spans of 10 and more).
fn label_decimals(range: (f64, f64)) -> usize {
    let span = (range.1 - range.0).abs();
    if span > 0.0 && span.is_finite() {
        (1.0 - span.log10()).ceil().clamp(0.0, 6.0) as usize
    } else {
        0
    }
}

impl LineChart<'_> {
    /// Draws the series in the chart's style, with a legend, into an RGB
    /// image of `width`×`height` pixels.
    pub fn render(
        &self,
        series: &[Series],
        width: u32,
        height: u32,
    ) -> Result<image::RgbImage, String> {
        let mut buffer = vec![0u8; width as usize * height as usize * 3];
        self.draw(series, &mut buffer, width, height)
            .map_err(|e| format!("plotting '{}' failed: {e}", self.title))?;
        image::RgbImage::from_raw(width, height, buffer)
            .ok_or_else(|| format!("plot buffer of '{}' has the wrong size", self.title))
    }

    fn draw(
        &self,
        series: &[Series],
        buffer: &mut [u8],
        width: u32,
        height: u32,
    ) -> Result<(), Box<dyn std::error::Error>> {
        let root = BitMapBackend::with_buffer(buffer, (width, height)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(self.title, ("sans-serif", 22))
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(56)
            .build_cartesian_2d(
                self.x_range.0..self.x_range.1,
                self.y_range.0..self.y_range.1,
            )?;
        chart
            .configure_mesh()
            .x_desc(self.x_label)
            .y_desc(self.y_label)
            .x_label_formatter(&|x| format!("{x:.*}", label_decimals(self.x_range)))
            .y_label_formatter(&|y| format!("{y:.*}", label_decimals(self.y_range)))
            .label_style(("sans-serif", 15))
            .draw()?;
        // Lines get thinner series by series, so a line drawn over an earlier
        // one with the same values leaves the earlier one visible at its edges.
        let widths = (0..series.len()).map(|i| match self.style {
            LineStyle::Markers => 2 + 2 * (series.len() - 1 - i) as u32,
            LineStyle::Lines => 2,
        });
        for ((index, line), width) in series.iter().enumerate().zip(widths) {
            let color = SERIES_COLORS[index % SERIES_COLORS.len()];
            chart
                .draw_series(
                    clipped_segments(line.points.iter().copied(), self.x_range, self.y_range)
                        .into_iter()
                        .map(|segment| PathElement::new(segment, color.stroke_width(width))),
                )?
                .label(line.name.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 22, y)], color.stroke_width(width))
                });
            let inside = |&&(x, y): &&(f64, f64)| {
                (self.x_range.0.min(self.x_range.1)..=self.x_range.0.max(self.x_range.1))
                    .contains(&x)
                    && (self.y_range.0.min(self.y_range.1)..=self.y_range.0.max(self.y_range.1))
                        .contains(&y)
            };
            if self.style == LineStyle::Markers {
                chart.draw_series(
                    line.points
                        .iter()
                        .filter(inside)
                        .map(|&point| Circle::new(point, width + 1, color.filled())),
                )?;
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerLeft)
            .label_font(("sans-serif", 15))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
        root.present()?;
        Ok(())
    }
}
