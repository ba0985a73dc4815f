//! Run-length encoding of classified pixels and 8-connected component
//! labelling of the runs with union-find: no recursion and no per-pixel
//! label image, so the cost is proportional to the number of runs.

use crate::image::RgbaView;
use crate::vision::color::{Classifier, PixelClass};

/// A maximal horizontal run of candidate pixels of one colour class.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PixelRun {
    /// Row index.
    pub(crate) v: u32,
    /// First column of the run.
    pub(crate) u_start: u32,
    /// One past the last column of the run.
    pub(crate) u_end: u32,
    /// Colour class index.
    pub(crate) class: u8,
    /// Whether any pixel of the run is a core pixel of its class.
    pub(crate) has_core: bool,
    /// Index of the run's first pixel in [`RunImage::chroma`].
    pub(crate) first_pixel: usize,
}

impl PixelRun {
    /// Number of pixels in the run.
    pub(crate) fn len(&self) -> usize {
        (self.u_end - self.u_start) as usize
    }
}

/// Pixels per block of the chroma pre-test.
const BLOCK_PX: usize = 16;

/// Bytes per block of the chroma pre-test.
const BLOCK_BYTES: usize = 4 * BLOCK_PX;

/// Largest chroma (max - min of R, G, B) of the 16 RGBA pixels in `block`.
///
/// Written over byte lanes so that it compiles to plain SIMD on the baseline
/// x86-64 target: in each 16-byte group (4 pixels) the chroma of the pixel
/// starting at byte `i` comes from bytes `i, i+1, i+2` (lane shifts of the
/// group); lanes that do not start a pixel are masked out.
#[inline]
fn block_max_chroma(block: &[u8; BLOCK_BYTES]) -> u8 {
    let mut lane_max = [0u8; 16];
    for &group in block.as_chunks::<16>().0 {
        let next1: [u8; 16] = std::array::from_fn(|i| if i < 15 { group[i + 1] } else { 0 });
        let next2: [u8; 16] = std::array::from_fn(|i| if i < 14 { group[i + 2] } else { 0 });
        for i in 0..16 {
            let (a, b, c) = (group[i], next1[i], next2[i]);
            let chroma = a.max(b).max(c) - a.min(b).min(c);
            lane_max[i] = lane_max[i].max(if i % 4 == 0 { chroma } else { 0 });
        }
    }
    lane_max.into_iter().fold(0, u8::max)
}

/// A frame reduced to runs of classified candidate pixels, in raster order,
/// with each candidate pixel's chroma.
#[derive(Debug, Default)]
pub(crate) struct RunImage {
    /// All runs, row by row, left to right.
    pub(crate) runs: Vec<PixelRun>,
    /// Runs of row `v` are `runs[row_start[v]..row_start[v + 1]]`.
    pub(crate) row_start: Vec<usize>,
    /// Chroma of every candidate pixel, in run order.
    pub(crate) chroma: Vec<u8>,
}

impl RunImage {
    /// Encodes `view`: a pixel is a candidate if its chroma is at least
    /// `min_chroma` (a cheap integer test, done 16 pixels at a time) and the
    /// classifier gives it a class (hue, done only for those pixels).
    pub(crate) fn encode(&mut self, view: &RgbaView<'_>, classifier: &Classifier, min_chroma: u8) {
        self.runs.clear();
        self.row_start.clear();
        self.chroma.clear();
        let mut last = None;
        for (v, row) in (0u32..).zip(view.rows()) {
            self.row_start.push(self.runs.len());
            let (blocks, tail) = row.as_chunks::<BLOCK_BYTES>();
            for (index, block) in blocks.iter().enumerate() {
                if block_max_chroma(block) >= min_chroma {
                    let u = index * BLOCK_PX;
                    self.push_pixels(v, u, block, classifier, min_chroma, &mut last);
                }
            }
            let u = blocks.len() * BLOCK_PX;
            self.push_pixels(v, u, tail, classifier, min_chroma, &mut last);
        }
        self.row_start.push(self.runs.len());
    }

    /// Classifies the pixels in `bytes` (row `v`, starting at column
    /// `u_first`) and appends the candidates to the runs.
    fn push_pixels(
        &mut self,
        v: u32,
        u_first: usize,
        bytes: &[u8],
        classifier: &Classifier,
        min_chroma: u8,
        last: &mut LastVerdict,
    ) {
        for (k, pixel) in bytes.as_chunks::<4>().0.iter().enumerate() {
            let rgb = u32::from_le_bytes(*pixel) & 0x00ff_ffff;
            let verdict = match *last {
                Some((seen, verdict)) if seen == rgb => verdict,
                _ => {
                    let [r, g, b, _] = *pixel;
                    let max = r.max(g).max(b);
                    let chroma = max - r.min(g).min(b);
                    let verdict = (chroma >= min_chroma)
                        .then(|| classifier.classify(r, g, b, max, chroma))
                        .flatten()
                        .map(|class| (class, chroma));
                    *last = Some((rgb, verdict));
                    verdict
                }
            };
            let Some((pixel, chroma)) = verdict else {
                continue;
            };
            let u = (u_first + k) as u32;
            match self.runs.last_mut() {
                Some(run) if run.v == v && run.u_end == u && run.class == pixel.class => {
                    run.u_end += 1;
                    run.has_core |= pixel.core;
                }
                _ => self.runs.push(PixelRun {
                    v,
                    u_start: u,
                    u_end: u + 1,
                    class: pixel.class,
                    has_core: pixel.core,
                    first_pixel: self.chroma.len(),
                }),
            }
            self.chroma.push(chroma);
        }
    }
}

/// The verdict on the last colour classified (RGB packed, alpha dropped):
/// its class and chroma when it is a candidate. Rendered images are mostly
/// flat (walls, floor, table), so a pixel is usually the colour of the one
/// before it and need not be classified again; the verdict is a function of
/// the colour alone, so the result is the same.
type LastVerdict = Option<(u32, Option<(PixelClass, u8)>)>;

/// 8-connected components of same-class runs, found with union-find.
#[derive(Debug, Default)]
pub(crate) struct Components {
    parent: Vec<usize>,
    component_of_run: Vec<usize>,
    offsets: Vec<usize>,
    cursor: Vec<usize>,
    order: Vec<usize>,
}

/// Root of `i`'s set, halving the path on the way.
fn find(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

/// Merges the sets of `a` and `b`; the root is always the smaller index, so
/// a set's root is its first run in raster order.
fn union(parent: &mut [usize], a: usize, b: usize) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra < rb {
        parent[rb] = ra;
    } else if rb < ra {
        parent[ra] = rb;
    }
}

impl Components {
    /// Labels the runs of `image`. Two runs of the same class in
    /// consecutive rows are connected when they overlap or touch diagonally.
    /// Components are numbered in raster order of their first pixel.
    pub(crate) fn label(&mut self, image: &RunImage) {
        let runs = &image.runs;
        self.parent.clear();
        self.parent.extend(0..runs.len());
        for rows in image.row_start.windows(3) {
            let (prev_start, cur_start, cur_end) = (rows[0], rows[1], rows[2]);
            let prev = &runs[prev_start..cur_start];
            let mut first_candidate = 0;
            for (offset, cur) in runs[cur_start..cur_end].iter().enumerate() {
                while first_candidate < prev.len() && prev[first_candidate].u_end < cur.u_start {
                    first_candidate += 1;
                }
                for (k, above) in prev.iter().enumerate().skip(first_candidate) {
                    if above.u_start > cur.u_end {
                        break;
                    }
                    if above.class == cur.class {
                        union(&mut self.parent, prev_start + k, cur_start + offset);
                    }
                }
            }
        }
        self.component_of_run.clear();
        let mut count = 0;
        for i in 0..runs.len() {
            let root = find(&mut self.parent, i);
            let component = if root == i {
                count += 1;
                count - 1
            } else {
                self.component_of_run[root]
            };
            self.component_of_run.push(component);
        }
        // Counting sort of run indices by component; stable, so each
        // component's runs stay in raster order.
        self.offsets.clear();
        self.offsets.resize(count + 1, 0);
        for &component in &self.component_of_run {
            self.offsets[component + 1] += 1;
        }
        for i in 0..count {
            self.offsets[i + 1] += self.offsets[i];
        }
        self.order.clear();
        self.order.resize(runs.len(), 0);
        self.cursor.clear();
        self.cursor.extend_from_slice(&self.offsets);
        for (run, &component) in self.component_of_run.iter().enumerate() {
            self.order[self.cursor[component]] = run;
            self.cursor[component] += 1;
        }
    }

    /// Number of components found by the last [`Components::label`].
    pub(crate) fn count(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// Indices (into [`RunImage::runs`]) of component `component`'s runs, in
    /// raster order.
    pub(crate) fn runs_of(&self, component: usize) -> &[usize] {
        &self.order[self.offsets[component]..self.offsets[component + 1]]
    }
}
