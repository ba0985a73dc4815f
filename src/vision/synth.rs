//! Synthetic frames with exactly known marker geometry: discs (optionally
//! with a Lambert-like brightness gradient) and rectangles over a grey
//! gradient background, anti-aliased by supersampling. Used by the tests
//! and the benchmark; useful for any test that needs ground truth.

use crate::vision::VisionError;

/// A filled disc.
#[derive(Clone, Debug, PartialEq)]
pub struct Disc {
    /// Centre in pixels (pixel-centre convention).
    pub center_px: [f64; 2],
    /// Radius in pixels.
    pub radius_px: f64,
    /// Colour at full illumination, 0–255 per channel.
    pub rgb: [f64; 3],
    /// Lambert-like shading: at point `p` the colour is scaled by
    /// `1 + shade_gradient · (p - center) / radius` (clamped at 0), so
    /// `[0.3, 0.0]` makes the right rim 30 % brighter than the centre and
    /// the left rim 30 % darker (bright values saturate at 255).
    pub shade_gradient: [f64; 2],
}

impl Disc {
    /// An unshaded disc.
    pub fn new(center_px: [f64; 2], radius_px: f64, rgb: [f64; 3]) -> Self {
        Self {
            center_px,
            radius_px,
            rgb,
            shade_gradient: [0.0, 0.0],
        }
    }
}

/// A shape in pixel coordinates drawn over a [`SyntheticFrame`]'s
/// background; later shapes cover earlier ones (not a robot link's
/// geometry, which is in metres).
#[derive(Clone, Debug, PartialEq)]
pub enum PixelShape {
    /// A disc (a marker).
    Disc(Disc),
    /// A filled ellipse (a disc seen obliquely).
    Ellipse {
        /// Centre in pixels.
        center_px: [f64; 2],
        /// Semi-axes `[a, b]` in pixels; `a` lies along `angle_rad`.
        semi_axes_px: [f64; 2],
        /// Angle of the `a` axis from +u towards +v, radians.
        angle_rad: f64,
        /// Colour, 0–255 per channel.
        rgb: [f64; 3],
    },
    /// An axis-aligned rectangle `[u0, v0] .. [u1, v1]` in continuous
    /// coordinates (pixel `(i, j)` spans `i ± 0.5`, `j ± 0.5`), e.g. an
    /// occluder.
    Rect {
        /// Corner with the smallest coordinates.
        min_px: [f64; 2],
        /// Corner with the largest coordinates.
        max_px: [f64; 2],
        /// Colour, 0–255 per channel.
        rgb: [f64; 3],
    },
}

impl PixelShape {
    /// Colour of the shape at `p`, if `p` is inside it.
    fn color_at(&self, p: [f64; 2]) -> Option<[f64; 3]> {
        match self {
            Self::Disc(disc) => {
                let d = [p[0] - disc.center_px[0], p[1] - disc.center_px[1]];
                if d[0] * d[0] + d[1] * d[1] > disc.radius_px * disc.radius_px {
                    return None;
                }
                let g = disc.shade_gradient;
                let shade = (1.0 + (g[0] * d[0] + g[1] * d[1]) / disc.radius_px).max(0.0);
                Some(disc.rgb.map(|c| c * shade))
            }
            Self::Ellipse {
                center_px,
                semi_axes_px: [a, b],
                angle_rad,
                rgb,
            } => {
                let d = [p[0] - center_px[0], p[1] - center_px[1]];
                let (sin, cos) = angle_rad.sin_cos();
                let along = (d[0] * cos + d[1] * sin) / a;
                let across = (-d[0] * sin + d[1] * cos) / b;
                (along * along + across * across <= 1.0).then_some(*rgb)
            }
            Self::Rect {
                min_px,
                max_px,
                rgb,
            } => {
                let inside = (0..2).all(|k| p[k] >= min_px[k] && p[k] < max_px[k]);
                inside.then_some(*rgb)
            }
        }
    }

    /// Bounding box `[u0, v0, u1, v1]` in continuous coordinates.
    fn bounds(&self) -> [f64; 4] {
        match self {
            Self::Disc(d) => [
                d.center_px[0] - d.radius_px,
                d.center_px[1] - d.radius_px,
                d.center_px[0] + d.radius_px,
                d.center_px[1] + d.radius_px,
            ],
            Self::Ellipse {
                center_px,
                semi_axes_px,
                ..
            } => {
                let r = semi_axes_px[0].max(semi_axes_px[1]);
                [
                    center_px[0] - r,
                    center_px[1] - r,
                    center_px[0] + r,
                    center_px[1] + r,
                ]
            }
            Self::Rect { min_px, max_px, .. } => [min_px[0], min_px[1], max_px[0], max_px[1]],
        }
    }
}

/// The description of a synthetic frame: size, grey background gradient
/// and the shapes drawn over it, in pixels; [`SyntheticFrame::render`]
/// turns it into an image (no 3-D scene, no renderer).
#[derive(Clone, Debug, PartialEq)]
pub struct SyntheticFrame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Grey level (0–255) of the background at pixel (0, 0).
    pub background_top_left: f64,
    /// Grey level of the background at the bottom-right pixel; the level
    /// varies linearly with `u + v` in between.
    pub background_bottom_right: f64,
    /// Shapes, drawn in order.
    pub shapes: Vec<PixelShape>,
}

impl SyntheticFrame {
    /// An empty frame with a uniform grey background.
    pub fn new(width: u32, height: u32, grey: f64) -> Self {
        Self {
            width,
            height,
            background_top_left: grey,
            background_bottom_right: grey,
            shapes: Vec::new(),
        }
    }

    /// Adds an unshaded disc; returns `self` for chaining.
    pub fn with_disc(mut self, center_px: [f64; 2], radius_px: f64, rgb: [f64; 3]) -> Self {
        self.shapes
            .push(PixelShape::Disc(Disc::new(center_px, radius_px, rgb)));
        self
    }

    /// Background grey level at `p`.
    fn background_at(&self, p: [f64; 2]) -> f64 {
        let span = f64::from(self.width - 1) + f64::from(self.height - 1);
        let t = if span > 0.0 {
            (p[0] + p[1]) / span
        } else {
            0.0
        };
        self.background_top_left + (self.background_bottom_right - self.background_top_left) * t
    }

    /// Renders the frame, averaging `samples_per_axis`² samples per pixel
    /// (16 gives 256 samples: coverage error below 0.4 %). Pixels that no
    /// shape's bounding box reaches get the background at their centre.
    ///
    /// # Errors
    /// [`crate::image::ImageError::EmptyImage`] for a zero dimension,
    /// [`VisionError::InvalidParameter`] for `samples_per_axis == 0`.
    pub fn render(&self, samples_per_axis: u32) -> Result<image::RgbaImage, VisionError> {
        if self.width == 0 || self.height == 0 {
            return Err(crate::image::ImageError::EmptyImage {
                width: self.width,
                height: self.height,
            }
            .into());
        }
        if samples_per_axis == 0 {
            return Err(VisionError::InvalidParameter {
                name: "samples_per_axis",
                value: samples_per_axis.to_string(),
                reason: "must be at least 1",
            });
        }
        let n = f64::from(samples_per_axis);
        let offsets: Vec<f64> = (0..samples_per_axis)
            .map(|k| (f64::from(k) + 0.5) / n - 0.5)
            .collect();
        let bounds: Vec<[f64; 4]> = self.shapes.iter().map(PixelShape::bounds).collect();
        let quantize = |x: f64| x.round().clamp(0.0, 255.0) as u8;
        let mut img = image::RgbaImage::new(self.width, self.height);
        let mut near = Vec::new();
        for (u, v, px) in img.enumerate_pixels_mut() {
            let centre = [f64::from(u), f64::from(v)];
            near.clear();
            near.extend(self.shapes.iter().zip(&bounds).filter_map(|(shape, b)| {
                let reaches = centre[0] + 0.5 >= b[0]
                    && centre[0] - 0.5 <= b[2]
                    && centre[1] + 0.5 >= b[1]
                    && centre[1] - 0.5 <= b[3];
                reaches.then_some(shape)
            }));
            let rgb = if near.is_empty() {
                [self.background_at(centre); 3]
            } else {
                let mut sum = [0.0; 3];
                for &dv in &offsets {
                    for &du in &offsets {
                        let p = [centre[0] + du, centre[1] + dv];
                        let color = near
                            .iter()
                            .rev()
                            .find_map(|shape| shape.color_at(p))
                            .unwrap_or([self.background_at(p); 3]);
                        for k in 0..3 {
                            sum[k] += color[k].min(255.0);
                        }
                    }
                }
                sum.map(|s| s / (n * n))
            };
            *px = image::Rgba([quantize(rgb[0]), quantize(rgb[1]), quantize(rgb[2]), 255]);
        }
        Ok(img)
    }
}
