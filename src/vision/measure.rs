//! Sub-pixel measurement of one connected component: membership weights,
//! weighted moments and the digital convex hull.
//!
//! # Membership weights
//! An anti-aliased edge pixel is a blend `a * marker + (1 - a) * background`.
//! With a grey (zero-chroma) background its chroma is `a` times the local
//! marker chroma, whatever the brightness of either, so `a` is estimated as
//! the pixel's chroma over the chroma of a fully covered pixel nearby. Two
//! steps inward from any pixel that straddles the edge there is a fully
//! covered pixel, so the reference is the largest chroma in the 5x5
//! neighbourhood.
//!
//! * Interior pixels (whole 5x5 neighbourhood in the blob) weigh exactly 1.
//! * Lambert shading makes the chroma vary across the marker, and a plain
//!   maximum would then pick a brighter pixel than the local level on the
//!   dark side, biasing the centroid towards the light. So the chroma
//!   gradient is estimated (a least-squares plane through the interior
//!   pixels; for small blobs without enough of them, a fixed-point
//!   iteration on the moments) and the maximum is taken over
//!   `chroma(q) - gradient · (q - p)` instead.
//! * A one-pixel ring of faint same-class pixels (chroma at least
//!   `fringe_min_chroma`, below the detection threshold) is added with its
//!   fractional weight, so that the faintest edge coverage is not lost
//!   unevenly around a shaded marker.
//! * Impulse noise is neutralised before weighing: one-pixel holes are
//!   filled, and every chroma is clipped to the range of its neighbours so
//!   that a single bright speck cannot become the reference of 24 others.

use crate::image::RgbaView;
use crate::vision::color::Classifier;
use crate::vision::components::{PixelRun, RunImage};
use serde::Serialize;

/// Warnings attached to a blob. A blob with any flag set is still measured,
/// but its centroid is not a trustworthy marker position.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct BlobFlags {
    /// Some pixel lies on the first or last row or column: the marker may
    /// be cut by the image border and its centroid pulled inward.
    pub touches_border: bool,
    /// The silhouette is markedly non-convex ([`Blob::solidity`] below
    /// [`DetectorParams::min_solidity`](crate::vision::DetectorParams::min_solidity)): typically two or more touching
    /// markers, or one with a notch bitten out by an occluder.
    pub merged: bool,
    /// [`Blob::circularity`] below [`DetectorParams::min_circularity`](crate::vision::DetectorParams::min_circularity).
    pub elongated: bool,
    /// More pixels than [`DetectorParams::max_area_px`](crate::vision::DetectorParams::max_area_px).
    pub too_large: bool,
}

impl BlobFlags {
    /// Whether any flag is set.
    pub fn any(&self) -> bool {
        self.touches_border || self.merged || self.elongated || self.too_large
    }

    /// Names of the set flags, e.g. `["touches_border"]`.
    pub fn names(&self) -> Vec<&'static str> {
        [
            (self.touches_border, "touches_border"),
            (self.merged, "merged"),
            (self.elongated, "elongated"),
            (self.too_large, "too_large"),
        ]
        .into_iter()
        .filter_map(|(set, name)| set.then_some(name))
        .collect()
    }
}

/// One connected component of same-class pixels, measured with sub-pixel
/// membership weights. Coordinates follow the project convention: `u`
/// right, `v` down, centre of the top-left pixel at `(0, 0)`.
///
/// Each pixel's weight in `[0, 1]` is its estimated coverage by the marker:
/// interior pixels weigh 1; an anti-aliased edge pixel, a blend of the
/// marker with a grey background, weighs its chroma divided by the chroma
/// of the nearest fully covered pixels (the 5x5 maximum, corrected for the
/// shading gradient across the marker). A one-pixel ring of faint
/// same-class pixels around the component is included, one-pixel holes are
/// filled and isolated specks clipped, so impulse noise does not move the
/// centroid.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Blob {
    /// Index of the colour class in the detector's class list.
    pub class_index: usize,
    /// Number of pixels in the component (edge pixels count 1).
    pub area_px: usize,
    /// Sum of membership weights: the anti-aliased area, close to the
    /// marker's true projected area.
    pub weighted_area_px: f64,
    /// Inclusive pixel bounding box `[u_min, v_min, u_max, v_max]`.
    pub bbox_px: [u32; 4],
    /// Weighted centroid `[u, v]`: `Σ w·(i, j) / Σ w`.
    pub centroid_px: [f64; 2],
    /// Weighted second central moments `[μ20, μ11, μ02]` divided by the
    /// weighted area (the covariance of the pixel positions), in px².
    pub covariance_px2: [f64; 3],
    /// Semi-axes `[major, minor]` of the ellipse with the same second
    /// moments, after removing the 1/12 px² that anti-aliasing adds; a disc
    /// of radius r gives `[r, r]`.
    pub semi_axes_px: [f64; 2],
    /// Angle of the major axis from +u towards +v, in `(-π/2, π/2]`.
    pub orientation_rad: f64,
    /// `sqrt(1 - minor² / major²)`: 0 for a disc, towards 1 for a line.
    pub eccentricity: f64,
    /// Minor / major semi-axis: 1 for a disc, 0 for a line.
    pub circularity: f64,
    /// Pixel count (pinholes from impulse noise filled) divided by the
    /// number of pixel centres in the convex hull of the component: exactly 1 for a clean digitised disc or
    /// ellipse (they are digitally convex), 0.89–0.94 for two touching
    /// discs of radius 3–20 px.
    pub solidity: f64,
    /// Warnings; see [`BlobFlags`].
    pub flags: BlobFlags,
}

/// Radius of the reference window (5x5).
const WINDOW: usize = 2;

/// Width of the faint-fringe ring grown around a component.
const RING: usize = 1;

/// Empty border of the tile: the ring plus the window around it.
const BORDER: usize = WINDOW + RING;

/// Interior pixels needed to fit the shading plane to them directly.
const MIN_PLANE_PIXELS: f64 = 9.0;

/// Most refinements of the shading gradient estimate.
const GRADIENT_ITERATIONS: usize = 4;

/// Over-relaxation of the gradient refinement (the fixed-point iteration
/// converges slowly for small markers).
const GRADIENT_RELAXATION: f64 = 1.5;

/// The refinement stops when it changes the reference chroma across the
/// window by at most this many levels.
const GRADIENT_TOLERANCE: f64 = 0.5;

/// Variance of a unit box: the anti-aliasing filter adds it to the
/// second moments of the true shape along each axis.
const PIXEL_BOX_VARIANCE: f64 = 1.0 / 12.0;

/// What the measurement needs besides the component's runs.
#[derive(Clone, Copy, Debug)]
pub(crate) struct MeasureContext<'a, 'v> {
    /// The frame, read for the faint ring around the component.
    pub(crate) view: &'a RgbaView<'v>,
    /// Classifier of the detector.
    pub(crate) classifier: &'a Classifier,
    /// Smallest chroma of a ring pixel.
    pub(crate) fringe_min_chroma: u8,
    /// Where the view's pixel (0, 0) is in the frame the centroid is given
    /// in: a window's corner, zero for a whole frame. The centroid is the
    /// bounding box's corner in that frame plus the centroid within the
    /// box, one rounding, so a blob measured in a window has the bits of
    /// the same blob measured in the whole frame.
    pub(crate) origin_px: [u32; 2],
}

/// Reusable buffers for [`Measurer::measure`].
#[derive(Debug, Default)]
pub(crate) struct Measurer {
    tile: Vec<u8>,
    clipped: Vec<u8>,
    members: Vec<Member>,
    edge: Vec<EdgePixel>,
    window_max: Vec<u8>,
    window_min: Vec<u8>,
    shifted: Vec<f64>,
    shifted_max: Vec<f64>,
    hull_points: Vec<[i64; 2]>,
    hull: Vec<[i64; 2]>,
}

/// A pixel taking part in the measurement: a component pixel or a faint
/// ring pixel.
#[derive(Clone, Copy, Debug)]
struct Member {
    /// Tile index.
    index: usize,
    /// Position relative to the bounding-box corner.
    offset: [f64; 2],
}

/// Sums over a component's members.
#[derive(Clone, Copy, Debug, Default)]
struct MemberSums {
    /// Unit-weight moments of the interior pixels.
    interior: Moments,
    /// Chroma-weighted sums of the interior pixels.
    interior_chroma: Moments,
    /// Chroma-weighted sums of all members.
    chroma: Moments,
}

/// A member pixel near the component's edge, whose weight depends on the
/// shading gradient.
#[derive(Clone, Copy, Debug)]
struct EdgePixel {
    index: usize,
    offset: [f64; 2],
    chroma: f64,
}

/// Geometry of the chroma tile of one component: its bounding box plus a
/// [`BORDER`]-wide border, stored row-major.
#[derive(Clone, Copy, Debug)]
struct Tile {
    u_min: u32,
    v_min: u32,
    width: usize,
    height: usize,
}

impl Tile {
    /// Tile index of image pixel `(u, v)` (which must be in the tile).
    fn index(&self, u: u32, v: u32) -> usize {
        (v as usize + BORDER - self.v_min as usize) * self.width
            + (u as usize + BORDER - self.u_min as usize)
    }

    /// Position of image pixel `(u, v)` relative to the bounding-box corner.
    fn offset(&self, u: u32, v: u32) -> [f64; 2] {
        [
            f64::from(u) - f64::from(self.u_min),
            f64::from(v) - f64::from(self.v_min),
        ]
    }

    /// Tile indices of the 5 pixels of `i`'s column in the window.
    fn column(&self, i: usize) -> [usize; 2 * WINDOW + 1] {
        let w = self.width;
        [i - 2 * w, i - w, i, i + w, i + 2 * w]
    }

    /// Index ranges of the rows whose window fits in the tile, and of
    /// their window centres.
    fn window_rows(
        &self,
    ) -> impl Iterator<Item = (std::ops::Range<usize>, std::ops::Range<usize>)> {
        let width = self.width;
        (WINDOW..self.height - WINDOW).map(move |y| {
            let row = y * width..(y + 1) * width;
            let centres = row.start + WINDOW..row.end - WINDOW;
            (row, centres)
        })
    }
}

/// Sliding 5-wide reduction: `out[i] = pick(src[i..i + 5])`, where `src`
/// is 4 longer than `out`.
#[inline]
fn window5<T: Copy>(src: &[T], out: &mut [T], pick: impl Fn(T, T) -> T) {
    let n = out.len().min(src.len().saturating_sub(4));
    let (s0, s1, s2, s3, s4) = (
        &src[..n],
        &src[1..n + 1],
        &src[2..n + 2],
        &src[3..n + 3],
        &src[4..n + 4],
    );
    for (i, o) in out[..n].iter_mut().enumerate() {
        *o = pick(pick(pick(s0[i], s1[i]), pick(s2[i], s3[i])), s4[i]);
    }
}

/// The larger of two non-NaN numbers (compiles to one instruction, unlike
/// `f64::max`, which must handle NaN).
#[inline]
fn larger(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

/// Weighted sums of positions (bbox-local coordinates).
#[derive(Clone, Copy, Debug, Default)]
struct Moments {
    w: f64,
    u: f64,
    v: f64,
    uu: f64,
    uv: f64,
    vv: f64,
}

impl Moments {
    fn add(&mut self, w: f64, [u, v]: [f64; 2]) {
        self.w += w;
        self.u += w * u;
        self.v += w * v;
        self.uu += w * u * u;
        self.uv += w * u * v;
        self.vv += w * v * v;
    }

    fn plus(&self, other: &Self) -> Self {
        Self {
            w: self.w + other.w,
            u: self.u + other.u,
            v: self.v + other.v,
            uu: self.uu + other.uu,
            uv: self.uv + other.uv,
            vv: self.vv + other.vv,
        }
    }

    fn centroid(&self) -> [f64; 2] {
        [self.u / self.w, self.v / self.w]
    }

    /// `[μ20, μ11, μ02] / w`.
    fn covariance(&self) -> [f64; 3] {
        let [cu, cv] = self.centroid();
        [
            self.uu / self.w - cu * cu,
            self.uv / self.w - cu * cv,
            self.vv / self.w - cv * cv,
        ]
    }
}

/// Least-squares chroma gradient (per pixel, tile axes) of a blob whose
/// chroma is `membership · (a + gradient · (p - centroid))`:
/// `gradient = Σ⁻¹ (Σ c·p - centroid · Σ c) / Σ w`, with `Σ` the
/// membership covariance. `None` when `Σ` is singular (a line or a point).
fn chroma_gradient(membership: &Moments, chroma: &Moments) -> Option<[f64; 2]> {
    let [s20, s11, s02] = membership.covariance();
    let det = s20 * s02 - s11 * s11;
    if det.is_nan() || det <= 1e-6 {
        return None;
    }
    let [cu, cv] = membership.centroid();
    let r = [
        (chroma.u - cu * chroma.w) / membership.w,
        (chroma.v - cv * chroma.w) / membership.w,
    ];
    Some([
        (s02 * r[0] - s11 * r[1]) / det,
        (s20 * r[1] - s11 * r[0]) / det,
    ])
}

/// z component of `(a - o) x (b - o)`.
fn cross(o: [i64; 2], a: [i64; 2], b: [i64; 2]) -> i64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// Greatest common divisor of two non-negative integers.
fn gcd(mut a: i64, mut b: i64) -> i64 {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

impl Measurer {
    /// Measures the component made of `image.runs[i]` for `i` in
    /// `run_indices` (non-empty, raster order, one class). Flags are left
    /// clear for the caller to set.
    pub(crate) fn measure(
        &mut self,
        context: MeasureContext<'_, '_>,
        image: &RunImage,
        run_indices: &[usize],
    ) -> Blob {
        let runs = || run_indices.iter().map(|&i| &image.runs[i]);
        let (mut u_min, mut u_max) = (u32::MAX, 0);
        let mut area_px = 0;
        for run in runs() {
            u_min = u_min.min(run.u_start);
            u_max = u_max.max(run.u_end - 1);
            area_px += run.len();
        }
        let first = runs().next().copied();
        let class = first.map_or(0, |run| run.class);
        let v_min = first.map_or(0, |run| run.v);
        let v_max = runs().next_back().map_or(0, |run| run.v);
        let tile = Tile {
            u_min,
            v_min,
            width: (u_max - u_min) as usize + 1 + 2 * BORDER,
            height: (v_max - v_min) as usize + 1 + 2 * BORDER,
        };
        let pinholes = self.fill_tile(image, run_indices, tile);
        self.grow_fringe(context, runs(), tile, class);
        self.clip_impulses(tile);
        self.fill_windows(tile);

        let sums = self.split_members(tile);
        let plane = chroma_gradient(&sums.interior, &sums.interior_chroma)
            .filter(|_| sums.interior.w >= MIN_PLANE_PIXELS);
        let moments = match plane {
            Some(gradient) => {
                self.fill_shifted(tile, gradient);
                sums.interior.plus(&self.weigh_edge(tile, Some(gradient)))
            }
            None => self.refine_gradient(tile, &sums),
        };
        let [cu, cv] = moments.centroid();
        let covariance = moments.covariance();

        // Principal axes of the shape itself: remove the anti-aliasing box.
        let a = (covariance[0] - PIXEL_BOX_VARIANCE).max(0.0);
        let c = (covariance[2] - PIXEL_BOX_VARIANCE).max(0.0);
        let b = covariance[1];
        let half_trace = (a + c) / 2.0;
        let spread = ((a - c) / 2.0).hypot(b);
        let major = half_trace + spread;
        let minor = (half_trace - spread).max(0.0);
        let (circularity, eccentricity) = if major > f64::EPSILON {
            ((minor / major).sqrt(), (1.0 - minor / major).sqrt())
        } else {
            (1.0, 0.0)
        };

        Blob {
            class_index: usize::from(class),
            area_px,
            weighted_area_px: moments.w,
            bbox_px: [u_min, v_min, u_max, v_max],
            centroid_px: [
                f64::from(u_min + context.origin_px[0]) + cu,
                f64::from(v_min + context.origin_px[1]) + cv,
            ],
            covariance_px2: covariance,
            semi_axes_px: [2.0 * major.sqrt(), 2.0 * minor.sqrt()],
            orientation_rad: 0.5 * (2.0 * covariance[1]).atan2(covariance[0] - covariance[2]),
            eccentricity,
            circularity,
            solidity: (area_px + pinholes) as f64 / self.hull_lattice_points(runs()) as f64,
            flags: BlobFlags::default(),
        }
    }

    /// Writes the component's chroma into the zeroed tile and lists its
    /// pixels as members, then fills its pinholes; returns how many.
    ///
    /// A pinhole is a single non-member pixel whose four neighbours are
    /// members: no marker geometry makes one, impulse noise (a dead or
    /// saturated pixel) does. It gets the mean chroma of its left and right
    /// neighbours and counts as a member.
    fn fill_tile(&mut self, image: &RunImage, run_indices: &[usize], tile: Tile) -> usize {
        self.tile.clear();
        self.tile.resize(tile.width * tile.height, 0);
        self.members.clear();
        for &i in run_indices {
            let run = &image.runs[i];
            let start = tile.index(run.u_start, run.v);
            self.tile[start..start + run.len()]
                .copy_from_slice(&image.chroma[run.first_pixel..run.first_pixel + run.len()]);
            self.members.extend(
                (run.u_start..run.u_end)
                    .zip(start..)
                    .map(|(u, index)| Member {
                        index,
                        offset: tile.offset(u, run.v),
                    }),
            );
        }
        let mut pinholes = 0;
        for pair in run_indices.windows(2) {
            let (left, right) = (&image.runs[pair[0]], &image.runs[pair[1]]);
            if left.v != right.v || left.u_end + 1 != right.u_start {
                continue;
            }
            let index = tile.index(left.u_end, left.v);
            if self.tile[index - tile.width] != 0 && self.tile[index + tile.width] != 0 {
                let sides = u16::from(self.tile[index - 1]) + u16::from(self.tile[index + 1]);
                self.tile[index] = (sides / 2) as u8;
                self.members.push(Member {
                    index,
                    offset: tile.offset(left.u_end, left.v),
                });
                pinholes += 1;
            }
        }
        pinholes
    }

    /// Adds the faint ring: pixels 8-adjacent to the component's runs, not
    /// in it, inside the image, of the same class and with chroma at least
    /// `fringe_min_chroma`.
    fn grow_fringe<'r>(
        &mut self,
        context: MeasureContext<'_, '_>,
        runs: impl Iterator<Item = &'r PixelRun>,
        tile: Tile,
        class: u8,
    ) {
        let width = context.view.width();
        for run in runs {
            let u_first = run.u_start.saturating_sub(1);
            let u_end = run.u_end.saturating_add(1).min(width);
            for v in run.v.saturating_sub(1)..=run.v.saturating_add(1) {
                let Some(row) = context.view.row(v) else {
                    continue;
                };
                let start = tile.index(u_first, v);
                let pixels = row[4 * u_first as usize..4 * u_end as usize]
                    .as_chunks::<4>()
                    .0;
                for ((u, index), &[r, g, b, _]) in (u_first..).zip(start..).zip(pixels) {
                    if self.tile[index] != 0 {
                        continue;
                    }
                    let max = r.max(g).max(b);
                    let chroma = max - r.min(g).min(b);
                    if chroma >= context.fringe_min_chroma
                        && context
                            .classifier
                            .classify(r, g, b, max, chroma)
                            .is_some_and(|pixel| pixel.class == class)
                    {
                        self.tile[index] = chroma;
                        self.members.push(Member {
                            index,
                            offset: tile.offset(u, v),
                        });
                    }
                }
            }
        }
    }

    /// Clips every member's chroma to the range of its eight neighbours'
    /// (non-members count as 0), which removes isolated bright or dark
    /// specks (impulse noise) but leaves smooth shading and anti-aliased
    /// edges unchanged. Without it one bright speck would become the
    /// reference of its whole 5x5 neighbourhood.
    fn clip_impulses(&mut self, tile: Tile) {
        self.clipped.clear();
        self.clipped.extend_from_slice(&self.tile);
        let w = tile.width;
        for &Member { index, .. } in &self.members {
            let (above, below) = (
                &self.tile[index - w - 1..index - w + 2],
                &self.tile[index + w - 1..index + w + 2],
            );
            let (left, right) = (self.tile[index - 1], self.tile[index + 1]);
            let mut low = left.min(right);
            let mut high = left.max(right);
            for &c in above.iter().chain(below) {
                low = low.min(c);
                high = high.max(c);
            }
            self.clipped[index] = self.tile[index].clamp(low.max(1), high.max(1));
        }
        std::mem::swap(&mut self.tile, &mut self.clipped);
    }

    /// Row-wise 5-wide maximum and minimum of the tile.
    fn fill_windows(&mut self, tile: Tile) {
        for buffer in [&mut self.window_max, &mut self.window_min] {
            buffer.clear();
            buffer.resize(self.tile.len(), 0);
        }
        for (row, centres) in tile.window_rows() {
            window5(
                &self.tile[row.clone()],
                &mut self.window_max[centres.clone()],
                u8::max,
            );
            window5(&self.tile[row], &mut self.window_min[centres], u8::min);
        }
    }

    /// Fills `shifted` with `chroma - gradient · position` (minus infinity
    /// outside the members) and its row-wise 5-wide maximum, so that the
    /// 5x5 maximum of `shifted` plus `gradient · p` is the shading-corrected
    /// full-coverage chroma at `p`.
    fn fill_shifted(&mut self, tile: Tile, gradient: [f64; 2]) {
        self.shifted.clear();
        for (y, row) in self.tile.chunks_exact(tile.width).enumerate() {
            let row_term = gradient[1] * (y as f64 - BORDER as f64);
            self.shifted.extend(row.iter().enumerate().map(|(x, &c)| {
                if c == 0 {
                    f64::NEG_INFINITY
                } else {
                    f64::from(c) - gradient[0] * (x as f64 - BORDER as f64) - row_term
                }
            }));
        }
        self.shifted_max.clear();
        self.shifted_max
            .resize(self.shifted.len(), f64::NEG_INFINITY);
        for (row, centres) in tile.window_rows() {
            window5(&self.shifted[row], &mut self.shifted_max[centres], larger);
        }
    }

    /// Splits the members into interior pixels (whole 5x5 neighbourhood
    /// inside: weight exactly 1), summed once, and edge pixels, listed in
    /// `edge` for [`Measurer::weigh_edge`].
    fn split_members(&mut self, tile: Tile) -> MemberSums {
        let mut sums = MemberSums::default();
        self.edge.clear();
        for &Member { index, offset } in &self.members {
            let chroma = f64::from(self.tile[index]);
            if tile.column(index).iter().all(|&j| self.window_min[j] > 0) {
                sums.interior.add(1.0, offset);
                sums.interior_chroma.add(chroma, offset);
            } else {
                self.edge.push(EdgePixel {
                    index,
                    offset,
                    chroma,
                });
            }
            sums.chroma.add(chroma, offset);
        }
        sums
    }

    /// Moments of a blob with too few interior pixels for a plane fit:
    /// the shading gradient is found by fixed-point iteration of
    /// [`chroma_gradient`] on all members' current weights, starting from
    /// no compensation.
    fn refine_gradient(&mut self, tile: Tile, sums: &MemberSums) -> Moments {
        let mut moments = sums.interior.plus(&self.weigh_edge(tile, None));
        let mut gradient = [0.0; 2];
        for _ in 0..GRADIENT_ITERATIONS {
            let Some(target) = chroma_gradient(&moments, &sums.chroma) else {
                break;
            };
            let step = [
                GRADIENT_RELAXATION * (target[0] - gradient[0]),
                GRADIENT_RELAXATION * (target[1] - gradient[1]),
            ];
            gradient = [gradient[0] + step[0], gradient[1] + step[1]];
            self.fill_shifted(tile, gradient);
            moments = sums.interior.plus(&self.weigh_edge(tile, Some(gradient)));
            if (step[0].abs() + step[1].abs()) * WINDOW as f64 <= GRADIENT_TOLERANCE {
                break;
            }
        }
        moments
    }

    /// Membership-weighted moments of the edge pixels: each weighs its
    /// chroma over the reference, the 5x5 maximum chroma, shading-corrected
    /// with `gradient` when given (then [`Measurer::fill_shifted`] must have
    /// been called with it).
    fn weigh_edge(&self, tile: Tile, gradient: Option<[f64; 2]>) -> Moments {
        let mut moments = Moments::default();
        for pixel in &self.edge {
            let column = tile.column(pixel.index);
            let reference = match gradient {
                None => f64::from(
                    column
                        .map(|j| self.window_max[j])
                        .into_iter()
                        .fold(0, u8::max),
                ),
                Some(g) => {
                    column
                        .map(|j| self.shifted_max[j])
                        .into_iter()
                        .fold(f64::NEG_INFINITY, larger)
                        + g[0] * pixel.offset[0]
                        + g[1] * pixel.offset[1]
                }
            };
            moments.add((pixel.chroma / reference).clamp(0.0, 1.0), pixel.offset);
        }
        moments
    }

    /// Number of pixel centres inside or on the convex hull of the
    /// component's pixel centres (Pick's theorem: `A + B/2 + 1`). A
    /// digitally convex shape (a digitised disc or ellipse) has exactly its
    /// own pixel count; two touching discs have many more.
    fn hull_lattice_points<'r>(&mut self, runs: impl Iterator<Item = &'r PixelRun>) -> i64 {
        // Each row's extreme pixels, as (v, u): already in lexicographic
        // order because runs are in raster order.
        self.hull_points.clear();
        let mut row: Option<(u32, u32, u32)> = None;
        let flush = |points: &mut Vec<[i64; 2]>, (v, left, right): (u32, u32, u32)| {
            points.push([i64::from(v), i64::from(left)]);
            if right != left {
                points.push([i64::from(v), i64::from(right)]);
            }
        };
        for run in runs {
            row = match row {
                Some((v, left, _)) if v == run.v => Some((v, left, run.u_end - 1)),
                Some(done) => {
                    flush(&mut self.hull_points, done);
                    Some((run.v, run.u_start, run.u_end - 1))
                }
                None => Some((run.v, run.u_start, run.u_end - 1)),
            };
        }
        if let Some(done) = row {
            flush(&mut self.hull_points, done);
        }

        // Andrew's monotone chain.
        self.hull.clear();
        if self.hull_points.len() == 1 {
            self.hull.extend_from_slice(&self.hull_points);
        } else {
            for pass in 0..2 {
                let chain_start = self.hull.len();
                for i in 0..self.hull_points.len() {
                    let p = if pass == 0 {
                        self.hull_points[i]
                    } else {
                        self.hull_points[self.hull_points.len() - 1 - i]
                    };
                    while self.hull.len() >= chain_start + 2
                        && cross(
                            self.hull[self.hull.len() - 2],
                            self.hull[self.hull.len() - 1],
                            p,
                        ) <= 0
                    {
                        self.hull.pop();
                    }
                    self.hull.push(p);
                }
                self.hull.pop();
            }
        }

        let (mut twice_area, mut boundary) = (0i64, 0i64);
        for (i, &p) in self.hull.iter().enumerate() {
            let q = self.hull[(i + 1) % self.hull.len()];
            twice_area += p[0] * q[1] - q[0] * p[1];
            boundary += gcd((q[0] - p[0]).abs(), (q[1] - p[1]).abs());
        }
        (twice_area.abs() + boundary) / 2 + 1
    }
}
