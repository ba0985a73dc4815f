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
}

impl LineChart<'_> {
    /// Draws the series as lines with markers, with a legend, into an RGB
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
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y:.0}"))
            .label_style(("sans-serif", 15))
            .draw()?;
        // Lines get thinner series by series, so a line drawn over an earlier
        // one with the same values leaves the earlier one visible at its edges.
        let widths = (0..series.len()).map(|i| 2 + 2 * (series.len() - 1 - i) as u32);
        for ((index, line), width) in series.iter().enumerate().zip(widths) {
            let color = SERIES_COLORS[index % SERIES_COLORS.len()];
            chart
                .draw_series(LineSeries::new(
                    line.points.iter().copied(),
                    color.stroke_width(width),
                ))?
                .label(line.name.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 22, y)], color.stroke_width(width))
                });
            chart.draw_series(
                line.points
                    .iter()
                    .map(|&point| Circle::new(point, width + 1, color.filled())),
            )?;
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
