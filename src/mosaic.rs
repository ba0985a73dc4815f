//! Animations a browser plays without plugins: a mosaic of camera images
//! side by side under a caption, with features drawn on them, encoded as an
//! animated GIF frame by frame (streaming: nothing but the previous frame
//! is kept).
//!
//! - [`compose`]: one mosaic frame from RGBA images (shrunk by an integer
//!   factor, box-filtered), each with its [`PanelMarks`] (features' tracks
//!   so far, where they are measured, where they are wanted) and a caption
//!   above them.
//! - [`GifWriter`]: the frames into a GIF whose palette is the first
//!   frame's most frequent colours, the marks' colours and a coarse colour
//!   cube (no dithering: the renderer's flat shading stays flat areas that
//!   compress well). Every
//!   frame after the first stores only the rectangle that changed, its
//!   unchanged pixels transparent, so fixed cameras cost little.

use std::borrow::Cow;
use std::io::Write;

use plotters::prelude::*;

use crate::image::RgbaView;
use crate::plot::clipped_segments;

/// The colour of a feature's track and of the circle where it is measured.
pub const MEASURED_RGB: [u8; 3] = [255, 255, 0];
/// The colour of the cross where a feature is wanted.
pub const DESIRED_RGB: [u8; 3] = [0, 255, 255];
/// The caption band's background.
const CAPTION_BACKGROUND: RGBColor = RGBColor(0, 0, 0);
/// The caption band's height per line, pixels.
const CAPTION_LINE_PX: u32 = 20;

/// Why an animation frame could not be drawn or the GIF written.
#[derive(Debug, thiserror::Error)]
pub enum MosaicError {
    /// plotters failed while drawing the marks or the caption.
    #[error("drawing the animation frame failed: {0}")]
    Draw(#[source] Box<dyn std::error::Error + Send + Sync>),
    /// The frames are larger than a GIF can be (65535 pixels a side).
    #[error("a {width}x{height} animation is too large for a GIF")]
    TooLarge {
        /// Width, pixels.
        width: u32,
        /// Height, pixels.
        height: u32,
    },
    /// A frame of another size than the animation's.
    #[error("an animation frame of {frame:?} in a {animation:?} animation")]
    FrameSize {
        /// The frame's width and height, pixels.
        frame: (u32, u32),
        /// The animation's.
        animation: (u32, u32),
    },
    /// The GIF encoder (or the writer under it) failed.
    #[error(transparent)]
    Encode(#[from] gif::EncodingError),
}

/// What is drawn on one camera's panel, in that camera's pixels (u right,
/// v down, the centre of the top-left pixel at (0, 0)).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PanelMarks {
    /// Each feature's measured path so far.
    pub tracks: Vec<Vec<(f64, f64)>>,
    /// Where the features are measured now.
    pub measured: Vec<(f64, f64)>,
    /// Where the features are wanted.
    pub desired: Vec<(f64, f64)>,
}

/// One camera's panel of the mosaic.
pub struct CameraPanel<'a> {
    /// The camera's name, written in the panel's corner.
    pub name: &'a str,
    /// Its image.
    pub image: RgbaView<'a>,
    /// What to draw on it.
    pub marks: PanelMarks,
}

/// The size of the mosaic of images of `sizes` shrunk by `shrink`, under a
/// caption of `caption_lines` lines, pixels.
pub fn mosaic_size(sizes: &[(u32, u32)], shrink: u32, caption_lines: usize) -> (u32, u32) {
    let shrink = shrink.max(1);
    let width = sizes.iter().map(|(w, _)| w / shrink).sum::<u32>();
    let height = sizes.iter().map(|(_, h)| h / shrink).max().unwrap_or(0);
    (width.max(1), height + caption_band_px(caption_lines))
}

fn caption_band_px(lines: usize) -> u32 {
    CAPTION_LINE_PX * lines as u32 + 8
}

/// The panels side by side, each shrunk by `shrink` (box filter), under the
/// `caption` lines, with every panel's marks drawn: tracks as lines,
/// measured features as circles, desired ones as crosses.
pub fn compose(
    panels: &[CameraPanel<'_>],
    caption: &[String],
    shrink: u32,
) -> Result<image::RgbImage, MosaicError> {
    let shrink = shrink.max(1);
    let sizes: Vec<(u32, u32)> = panels
        .iter()
        .map(|p| (p.image.width(), p.image.height()))
        .collect();
    let (width, height) = mosaic_size(&sizes, shrink, caption.len());
    let top = caption_band_px(caption.len());
    let mut mosaic = image::RgbImage::new(width, height);
    let mut left = 0;
    for panel in panels {
        shrink_into(&panel.image, shrink, &mut mosaic, (left, top));
        left += panel.image.width() / shrink;
    }
    draw_marks(panels, caption, shrink, &mut mosaic).map_err(MosaicError::Draw)?;
    Ok(mosaic)
}

/// Box-filters `image` by `shrink` into `out` with its top-left corner at
/// `origin` (at `shrink` 1, a copy of the RGB channels).
fn shrink_into(image: &RgbaView<'_>, shrink: u32, out: &mut image::RgbImage, origin: (u32, u32)) {
    let (w, h) = (
        (image.width() / shrink) as usize,
        (image.height() / shrink) as usize,
    );
    let out_width = out.width() as usize;
    let shrink = shrink as usize;
    let area = (shrink * shrink) as u32;
    let buffer: &mut [u8] = out.as_mut();
    let mut sums = vec![0u32; 3 * w];
    for y in 0..h {
        let start = 3 * ((origin.1 as usize + y) * out_width + origin.0 as usize);
        let out_row = &mut buffer[start..start + 3 * w];
        let source_row = |dy: usize| {
            image
                .row((y * shrink + dy) as u32)
                .expect("inside the image")
        };
        if shrink == 1 {
            for (rgb, rgba) in out_row
                .chunks_exact_mut(3)
                .zip(source_row(0).chunks_exact(4))
            {
                rgb.copy_from_slice(&rgba[..3]);
            }
            continue;
        }
        sums.fill(0);
        for dy in 0..shrink {
            let row = source_row(dy);
            if shrink == 2 {
                // The common case, unrolled: two pixels per output pixel.
                for (sum, pair) in sums.chunks_exact_mut(3).zip(row.chunks_exact(8)) {
                    sum[0] += u32::from(pair[0]) + u32::from(pair[4]);
                    sum[1] += u32::from(pair[1]) + u32::from(pair[5]);
                    sum[2] += u32::from(pair[2]) + u32::from(pair[6]);
                }
                continue;
            }
            let blocks = row.chunks_exact(4 * shrink).take(w);
            for (sum, block) in sums.chunks_exact_mut(3).zip(blocks) {
                for pixel in block.chunks_exact(4) {
                    sum[0] += u32::from(pixel[0]);
                    sum[1] += u32::from(pixel[1]);
                    sum[2] += u32::from(pixel[2]);
                }
            }
        }
        // The mean, rounded (a shift for power-of-two areas: a division
        // per channel dominated the mosaic's cost).
        if area.is_power_of_two() {
            let shift = area.trailing_zeros();
            for (value, sum) in out_row.iter_mut().zip(&sums) {
                *value = ((sum + area / 2) >> shift) as u8;
            }
        } else {
            for (value, sum) in out_row.iter_mut().zip(&sums) {
                *value = ((sum + area / 2) / area) as u8;
            }
        }
    }
}

fn draw_marks(
    panels: &[CameraPanel<'_>],
    caption: &[String],
    shrink: u32,
    mosaic: &mut image::RgbImage,
) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    let (width, height) = mosaic.dimensions();
    let top = caption_band_px(caption.len());
    let root = BitMapBackend::with_buffer(mosaic.as_mut(), (width, height)).into_drawing_area();
    root.draw(&Rectangle::new(
        [(0, 0), (width as i32, top as i32)],
        CAPTION_BACKGROUND.filled(),
    ))?;
    let text = ("sans-serif", 16).into_font().color(&WHITE);
    for (line, words) in caption.iter().enumerate() {
        let y = 4 + (CAPTION_LINE_PX * line as u32) as i32;
        root.draw(&Text::new(words.as_str(), (8, y), text.clone()))?;
    }
    let measured = RGBColor(MEASURED_RGB[0], MEASURED_RGB[1], MEASURED_RGB[2]);
    let desired = RGBColor(DESIRED_RGB[0], DESIRED_RGB[1], DESIRED_RGB[2]);
    let mut left = 0i32;
    for panel in panels {
        let scale = f64::from(shrink);
        // A camera pixel centre to the mosaic's pixel grid.
        let at = |&(u, v): &(f64, f64)| -> (i32, i32) {
            (
                left + ((u + 0.5) / scale - 0.5).round() as i32,
                top as i32 + ((v + 0.5) / scale - 0.5).round() as i32,
            )
        };
        let (w, h) = (
            (panel.image.width() / shrink) as i32,
            (panel.image.height() / shrink) as i32,
        );
        let area = root
            .clone()
            .shrink((left, top as i32), (w as u32, h as u32));
        let local = |p: &(f64, f64)| {
            let (x, y) = at(p);
            (x - left, y - top as i32)
        };
        // Nothing clips a drawing area to itself: marks are kept inside
        // their panel by hand.
        let bounds = (0.0, f64::from(w - 1));
        let bounds_v = (0.0, f64::from(h - 1));
        let inside = |&(x, y): &(i32, i32)| (0..w).contains(&x) && (0..h).contains(&y);
        for track in &panel.marks.tracks {
            let points = track.iter().map(|p| {
                let (x, y) = local(p);
                (f64::from(x), f64::from(y))
            });
            for [a, b] in clipped_segments(points, bounds, bounds_v) {
                let pixel = |(x, y): (f64, f64)| (x.round() as i32, y.round() as i32);
                area.draw(&PathElement::new(
                    vec![pixel(a), pixel(b)],
                    measured.stroke_width(1),
                ))?;
            }
        }
        for point in panel.marks.desired.iter().map(local).filter(inside) {
            area.draw(&Cross::new(point, 6, desired.stroke_width(2)))?;
        }
        for point in panel.marks.measured.iter().map(local).filter(inside) {
            area.draw(&Circle::new(point, 6, measured.stroke_width(2)))?;
        }
        area.draw(&Rectangle::new(
            [(0, 0), (8 + 8 * panel.name.len() as i32, 20)],
            CAPTION_BACKGROUND.mix(0.6).filled(),
        ))?;
        area.draw(&Text::new(
            panel.name,
            (4, 2),
            ("sans-serif", 15).into_font().color(&WHITE),
        ))?;
        left += w;
    }
    root.present()?;
    Ok(())
}

/// Bits kept per channel when colours are counted and looked up.
const BITS: u32 = 5;
/// Levels per channel of the coarse cube every palette holds, so that a
/// colour the first frame lacks still finds a near entry (4 × 4 × 4 = 64).
const CUBE_LEVELS: u32 = 4;
/// The palette index meaning "unchanged since the last frame".
const TRANSPARENT: u8 = 255;

/// The colour bin of `rgb` (`BITS` per channel).
fn bin(rgb: [u8; 3]) -> usize {
    let keep = |c: u8| usize::from(c >> (8 - BITS));
    (keep(rgb[0]) << (2 * BITS)) | (keep(rgb[1]) << BITS) | keep(rgb[2])
}

/// A palette for frames like `first`, and its look-up table from colour
/// bin to index: the mark colours, a coarse colour cube, and then the
/// first frame's most frequent colours (each bin's mean) up to 255
/// entries (index 255 is [`TRANSPARENT`]).
struct Palette {
    colors: Vec<[u8; 3]>,
    lookup: Vec<u8>,
}

impl Palette {
    fn of(first: &image::RgbImage) -> Self {
        let mut colors = vec![MEASURED_RGB, DESIRED_RGB, [0, 0, 0], [255, 255, 255]];
        let level = |i: u32| (i * 255 / (CUBE_LEVELS - 1)) as u8;
        for r in 0..CUBE_LEVELS {
            for g in 0..CUBE_LEVELS {
                for b in 0..CUBE_LEVELS {
                    let rgb = [level(r), level(g), level(b)];
                    if !colors.contains(&rgb) {
                        colors.push(rgb);
                    }
                }
            }
        }
        let mut sums = vec![[0u64; 4]; 1 << (3 * BITS)];
        for pixel in first.pixels() {
            let sum = &mut sums[bin(pixel.0)];
            for (s, &c) in sum.iter_mut().zip(&pixel.0) {
                *s += u64::from(c);
            }
            sum[3] += 1;
        }
        let mut popular: Vec<usize> = (0..sums.len()).filter(|&b| sums[b][3] > 0).collect();
        // Most frequent first; ties by bin, so the palette is reproducible.
        popular.sort_by_key(|&b| (std::cmp::Reverse(sums[b][3]), b));
        for b in popular {
            if colors.len() == usize::from(TRANSPARENT) {
                break;
            }
            let [r, g, b, n] = sums[b];
            let rgb = [r, g, b].map(|c| ((c + n / 2) / n) as u8);
            if !colors.contains(&rgb) {
                colors.push(rgb);
            }
        }
        let lookup = (0..1usize << (3 * BITS))
            .map(|b| {
                // The bin's centre.
                let centre = |shift: u32| {
                    let c = (b >> shift) & ((1 << BITS) - 1);
                    ((c << (8 - BITS)) | (1 << (7 - BITS))) as i32
                };
                let rgb = [centre(2 * BITS), centre(BITS), centre(0)];
                let distance = |color: &[u8; 3]| -> i32 {
                    rgb.iter()
                        .zip(color)
                        .map(|(&a, &c)| (a - i32::from(c)).pow(2))
                        .sum()
                };
                let nearest = (0..colors.len()).min_by_key(|&i| distance(&colors[i]));
                nearest.expect("the palette is not empty") as u8
            })
            .collect();
        Self { colors, lookup }
    }

    /// The index of the entry nearest `rgb`.
    fn index(&self, rgb: [u8; 3]) -> u8 {
        self.lookup[bin(rgb)]
    }

    /// The 256 entries as the GIF stores them.
    fn bytes(&self) -> Vec<u8> {
        let mut bytes: Vec<u8> = self.colors.iter().flatten().copied().collect();
        bytes.resize(256 * 3, 0);
        bytes
    }
}

/// An animated GIF written frame by frame, looping forever; its palette is
/// chosen from the first frame.
pub struct GifWriter<W: Write> {
    encoder: gif::Encoder<W>,
    palette: Palette,
    size: (u32, u32),
    delay_cs: u16,
    /// The last frame's palette indices.
    previous: Option<Vec<u8>>,
    /// The frame before's, reused as the next frame's buffer.
    spare: Option<Vec<u8>>,
    frames: u64,
}

impl<W: Write> GifWriter<W> {
    /// A GIF of frames the size of `first`, shown `delay_cs` hundredths of
    /// a second each, written to `out`, starting with `first`.
    pub fn start(out: W, first: &image::RgbImage, delay_cs: u16) -> Result<Self, MosaicError> {
        let (width, height) = first.dimensions();
        let too_big = |_| MosaicError::TooLarge { width, height };
        let (w, h) = (
            u16::try_from(width).map_err(too_big)?,
            u16::try_from(height).map_err(too_big)?,
        );
        let palette = Palette::of(first);
        let mut encoder = gif::Encoder::new(out, w, h, &palette.bytes())?;
        encoder.set_repeat(gif::Repeat::Infinite)?;
        let mut writer = Self {
            encoder,
            palette,
            size: (width, height),
            delay_cs: delay_cs.max(2),
            previous: None,
            spare: None,
            frames: 0,
        };
        writer.frame(first)?;
        Ok(writer)
    }

    /// Appends `image` (the GIF's size): the rectangle that changed since
    /// the previous frame, unchanged pixels transparent.
    pub fn frame(&mut self, image: &image::RgbImage) -> Result<(), MosaicError> {
        if image.dimensions() != self.size {
            return Err(MosaicError::FrameSize {
                frame: image.dimensions(),
                animation: self.size,
            });
        }
        let mut indexed = self.spare.take().unwrap_or_default();
        indexed.clear();
        indexed.extend(
            image
                .as_raw()
                .chunks_exact(3)
                .map(|p| self.palette.index([p[0], p[1], p[2]])),
        );
        let width = self.size.0 as usize;
        let (left, top, w, h, buffer) =
            match &self.previous {
                None => (0, 0, self.size.0, self.size.1, Cow::Borrowed(&indexed[..])),
                Some(previous) => match changed_rect(previous, &indexed, width) {
                    Some((x0, y0, x1, y1)) => {
                        let mut buffer = Vec::with_capacity((x1 - x0 + 1) * (y1 - y0 + 1));
                        for y in y0..=y1 {
                            let row = y * width + x0..=y * width + x1;
                            buffer.extend(indexed[row.clone()].iter().zip(&previous[row]).map(
                                |(&now, &before)| if now != before { now } else { TRANSPARENT },
                            ));
                        }
                        let (w, h) = ((x1 - x0 + 1) as u32, (y1 - y0 + 1) as u32);
                        (x0 as u32, y0 as u32, w, h, Cow::Owned(buffer))
                    }
                    // Nothing changed: one transparent pixel keeps the time.
                    None => (0, 0, 1, 1, Cow::Owned(vec![TRANSPARENT])),
                },
            };
        let frame = gif::Frame {
            left: left as u16,
            top: top as u16,
            width: w as u16,
            height: h as u16,
            delay: self.delay_cs,
            dispose: gif::DisposalMethod::Keep,
            transparent: Some(TRANSPARENT),
            buffer,
            ..gif::Frame::default()
        };
        self.encoder.write_frame(&frame)?;
        self.spare = self.previous.replace(indexed);
        self.frames += 1;
        Ok(())
    }

    /// Frames written.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Writes the trailer and hands back the output.
    pub fn finish(self) -> Result<W, MosaicError> {
        Ok(self.encoder.into_inner()?)
    }
}

/// The smallest rectangle holding every pixel where two frames of palette
/// indices, `width` pixels wide, differ: (x0, y0, x1, y1), inclusive.
fn changed_rect(
    previous: &[u8],
    current: &[u8],
    width: usize,
) -> Option<(usize, usize, usize, usize)> {
    let mut rect: Option<(usize, usize, usize, usize)> = None;
    let rows = previous
        .chunks_exact(width)
        .zip(current.chunks_exact(width));
    for (y, (before, now)) in rows.enumerate() {
        if before == now {
            continue;
        }
        let differs = |(a, b): (&u8, &u8)| a != b;
        let first = before
            .iter()
            .zip(now)
            .position(differs)
            .expect("the rows differ");
        let last = before
            .iter()
            .zip(now)
            .rposition(differs)
            .expect("the rows differ");
        rect = Some(match rect {
            None => (first, y, last, y),
            Some((x0, y0, x1, _)) => (x0.min(first), y0, x1.max(last), y),
        });
    }
    rect
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_palette_holds_the_marks_and_the_first_frames_colours() {
        let mut first = image::RgbImage::from_pixel(40, 30, image::Rgb([115, 92, 71]));
        for x in 0..40 {
            first.put_pixel(x, 0, image::Rgb([140, 150, 160]));
        }
        let palette = Palette::of(&first);
        assert!(palette.colors.len() <= 255);
        for rgb in [MEASURED_RGB, DESIRED_RGB, [0, 0, 0], [255, 255, 255]] {
            let i = palette.index(rgb) as usize;
            assert_eq!(palette.colors[i], rgb, "{rgb:?}");
        }
        // The frame's own colours come back to within the look-up's bins.
        for rgb in [[115, 92, 71], [140, 150, 160]] {
            let back = palette.colors[palette.index(rgb) as usize];
            for (a, b) in rgb.iter().zip(back) {
                assert!(a.abs_diff(b) <= 4, "{rgb:?} -> {back:?}");
            }
        }
        for index in 0..=255u8 {
            assert!(palette.index([index, index / 2, 255 - index]) < TRANSPARENT);
        }
    }

    #[test]
    fn a_gif_decodes_to_its_frames_with_unchanged_pixels_kept() {
        let mut image = image::RgbImage::from_pixel(40, 30, image::Rgb([255, 0, 0]));
        let mut writer = GifWriter::start(Vec::new(), &image, 5).unwrap();
        image.put_pixel(10, 20, image::Rgb([0, 0, 255]));
        writer.frame(&image).unwrap();
        writer.frame(&image).unwrap();
        assert_eq!(writer.frames(), 3);
        let bytes = writer.finish().unwrap();
        let mut options = gif::DecodeOptions::new();
        options.set_color_output(gif::ColorOutput::RGBA);
        let mut decoder = options.read_info(&bytes[..]).unwrap();
        assert_eq!((decoder.width(), decoder.height()), (40, 30));
        let mut rects = Vec::new();
        while let Some(frame) = decoder.read_next_frame().unwrap() {
            rects.push((
                frame.left,
                frame.top,
                frame.width,
                frame.height,
                frame.delay,
            ));
        }
        assert_eq!(
            rects,
            vec![(0, 0, 40, 30, 5), (10, 20, 1, 1, 5), (0, 0, 1, 1, 5)]
        );
        assert!(
            GifWriter::start(Vec::new(), &image, 5)
                .unwrap()
                .frame(&image::RgbImage::new(4, 4))
                .is_err()
        );
    }

    #[test]
    fn a_mosaic_puts_the_panels_side_by_side_under_the_caption() {
        let left = image::RgbaImage::from_pixel(64, 48, image::Rgba([200, 10, 10, 255]));
        let right = image::RgbaImage::from_pixel(96, 48, image::Rgba([10, 10, 200, 255]));
        let marks = PanelMarks {
            tracks: vec![vec![(10.0, 10.0), (30.0, 20.0)]],
            measured: vec![(30.0, 20.0)],
            desired: vec![(40.0, 30.0)],
        };
        let panels = [
            CameraPanel {
                name: "a",
                image: (&left).into(),
                marks,
            },
            CameraPanel {
                name: "b",
                image: (&right).into(),
                marks: PanelMarks::default(),
            },
        ];
        let caption = vec!["t = 0 s".to_owned()];
        let mosaic = compose(&panels, &caption, 2).unwrap();
        let top = caption_band_px(1);
        assert_eq!(mosaic.dimensions(), (32 + 48, 24 + top));
        assert_eq!(
            mosaic_size(&[(64, 48), (96, 48)], 2, 1),
            mosaic.dimensions()
        );
        // The right panel's far corner is its own colour; the left panel
        // has the desired cross at (40, 30) / 2.
        assert_eq!(mosaic.get_pixel(79, top + 23).0, [10, 10, 200]);
        assert_eq!(mosaic.get_pixel(20, top + 15).0, DESIRED_RGB);
        assert_eq!(mosaic.get_pixel(31, top + 23).0, [200, 10, 10]);
    }
}
