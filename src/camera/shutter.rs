//! The shutter: when each row of a frame collects its light.
//!
//! A frame is read out at its capture instant `t_c`, the end of its last
//! row's exposure. With the exposure time `T` and the line time `L` (the
//! delay from one row's read-out to the next's; 0 is a global shutter),
//! row `r` of `H` integrates the scene over
//!
//! ```text
//! (1) [b_r − T, b_r],   b_r = t_c − (H − 1 − r) · L
//! ```
//!
//! so the whole frame sees `[t_c − S, t_c]`, `S = T + (H − 1) L`
//! ([`Shutter::span_s`]). The integral is a sum over renders at instants
//! a step `δ` apart, each at the middle of its step, back from the
//! capture over the span ([`ExposureSchedule`], the midpoint rule):
//!
//! ```text
//! (2) τ_k = t_c − (k − ½) δ,   k = 1 … N,   N = ⌈S / δ⌉
//! ```
//!
//! (so cameras with the same step share their instants, whatever their
//! spans).
//!
//! Between two instants the image is taken to change linearly (each
//! pixel interpolated from the two renders; before the first and after
//! the last, held), and row `r` is that interpolated image's mean over its
//! window (1): a weighted mean of the renders, with weights
//!
//! ```text
//! (3) w_rk = (1 / T) ∫ over (1) of λ_k(t) dt
//! ```
//!
//! where `λ_k` is instant `k`'s hat function of linear interpolation
//! (clamped at the ends); for an exposure much shorter than a step,
//! `w_rk → λ_k(b_r − T/2)`, the interpolation at the row's instant. The
//! weights of a row sum to 1, and with a global shutter they are the
//! same for every row and every instant. So the position of anything
//! moving at constant speed is exact in every row, however coarse the
//! steps, and a fast image is smeared rather than stepped. The renders of
//! one instant are needed only by a band of consecutive rows
//! ([`ExposureSchedule::rows_of`]), so a
//! rolling shutter renders each instant only in its band. How many
//! instants a frame needs depends on how fast its image moves, which the
//! camera stage estimates ([`crate::runtime::CameraStage`]).

use std::ops::Range;

/// When a camera's rows collect light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shutter {
    /// `T`: each row's exposure time, s (> 0).
    pub exposure_s: f64,
    /// `L`: the delay between the read-outs of two consecutive rows, s (0
    /// is a global shutter).
    pub line_time_s: f64,
}

impl Shutter {
    /// `S = T + (H − 1) L`: from the first row's exposure start to the last
    /// row's end, for a frame of `rows` rows.
    pub fn span_s(&self, rows: u32) -> f64 {
        self.exposure_s + f64::from(rows.saturating_sub(1)) * self.line_time_s
    }
}

/// The instants a frame is rendered at and the weight of each in each
/// row: (1)-(3) of the module docs.
#[derive(Clone, Debug, PartialEq)]
pub struct ExposureSchedule {
    times_s: Vec<f64>,
    /// Per row, the instants it takes (indices into `times_s`,
    /// consecutive) and their weights, which sum to 1.
    rows: Vec<(Range<usize>, Vec<f32>)>,
}

impl ExposureSchedule {
    /// The schedule of a frame of `rows` rows behind `shutter`, read out at
    /// `frame_end_s`, rendered at instants `step_s` apart ((2) of the
    /// module docs; at least one).
    ///
    /// # Panics
    /// Unless `step_s` is positive.
    pub fn new(shutter: &Shutter, rows: u32, frame_end_s: f64, step_s: f64) -> Self {
        assert!(step_s > 0.0, "an exposure's step is positive");
        let span_s = shutter.span_s(rows);
        // (Less a hair, so that a span of exactly N steps is not N + 1.)
        let samples = ((span_s / step_s - 1e-9).ceil() as usize).max(1);
        let times_s = (0..samples)
            .map(|j| frame_end_s - ((samples - j) as f64 - 0.5) * step_s)
            .collect();
        // In units of the step from N steps before the capture, row r's
        // window is [N − S/δ + r L/δ, that + T/δ] and instant j is at
        // j + ½.
        let lead = samples as f64 - span_s / step_s;
        let rows = (0..rows)
            .map(|row| {
                let opens = lead + f64::from(row) * shutter.line_time_s / step_s;
                row_weights(opens, opens + shutter.exposure_s / step_s, samples)
            })
            .collect();
        Self { times_s, rows }
    }

    /// The instants, s, oldest first.
    pub fn times_s(&self) -> &[f64] {
        &self.times_s
    }

    /// The instants row `row` takes (indices into
    /// [`ExposureSchedule::times_s`]) and their weights (3).
    pub fn weights_of_row(&self, row: u32) -> (Range<usize>, &[f32]) {
        let (samples, weights) = &self.rows[row as usize];
        (samples.clone(), weights)
    }

    /// The weight of instant `sample` in row `row` (0 if it takes none).
    pub fn weight(&self, row: u32, sample: usize) -> f32 {
        let (samples, weights) = &self.rows[row as usize];
        if samples.contains(&sample) {
            weights[sample - samples.start]
        } else {
            0.0
        }
    }

    /// The rows that take instant `sample`: consecutive rows, since a
    /// later row's window is later (empty when none does).
    pub fn rows_of(&self, sample: usize) -> Range<u32> {
        let first = self.rows.partition_point(|(s, _)| s.end <= sample);
        let after = self.rows.partition_point(|(s, _)| s.start <= sample);
        first as u32..(after.max(first)) as u32
    }
}

/// The weights (3) of the `samples` instants, at `j + ½` for instant `j`,
/// over the window `[opens, closes]` (in steps): the mean over the window
/// of each instant's clamped hat function.
fn row_weights(opens: f64, closes: f64, samples: usize) -> (Range<usize>, Vec<f32>) {
    let last = samples - 1;
    let clamp = |x: f64| x.clamp(0.5, last as f64 + 0.5);
    // ∫ from −∞ to y of the hat centred at 0 (half-width 1).
    let hat_integral = |y: f64| match y {
        y if y <= -1.0 => 0.0,
        y if y <= 0.0 => (y + 1.0).powi(2) / 2.0,
        y if y <= 1.0 => 1.0 - (1.0 - y).powi(2) / 2.0,
        _ => 1.0,
    };
    let hat = |y: f64| (1.0 - y.abs()).max(0.0);
    let (low, high) = (clamp(opens), clamp(closes));
    let first = ((low - 1.5).floor().max(0.0) as usize).min(last);
    let after = ((high + 0.5).ceil().max(0.0) as usize).clamp(first + 1, samples);
    let length = closes - opens;
    let mut weights: Vec<f64> = (first..after)
        .map(|j| {
            let centre = j as f64 + 0.5;
            if length < 1e-9 {
                // The interpolation at the window's instant.
                hat(low - centre)
            } else {
                // The window's parts before the first instant and after the
                // last hold those instants; between, the hats.
                let held = if j == 0 {
                    (0.5f64.min(closes) - opens).max(0.0)
                } else {
                    0.0
                } + if j == last {
                    (closes - (last as f64 + 0.5).max(opens)).max(0.0)
                } else {
                    0.0
                };
                (hat_integral(high - centre) - hat_integral(low - centre) + held) / length
            }
        })
        .collect();
    // Exactly 1 in all, and nothing for instants that got nothing.
    let total: f64 = weights.iter().sum();
    weights.iter_mut().for_each(|w| *w /= total);
    let from = weights.iter().position(|w| *w > 1e-9).unwrap_or(0);
    let to = weights
        .iter()
        .rposition(|w| *w > 1e-9)
        .map_or(weights.len(), |i| i + 1);
    (
        first + from..first + to,
        weights[from..to].iter().map(|w| *w as f32).collect(),
    )
}

/// The running weighted sums of a frame's renders, row by row, over a
/// window of the frame (some of its rows, some bytes of each): the exposed
/// image ([`ExposureSum::row`]), the weights of a row summing to 1.
#[derive(Clone, Debug, Default)]
pub struct ExposureSum {
    rows: Range<u32>,
    columns: Range<usize>,
    sums: Vec<f32>,
    taken: Vec<bool>,
}

impl ExposureSum {
    /// Empty sums over the bytes `columns` of the frame's rows `rows`.
    pub fn new(rows: Range<u32>, columns: Range<usize>) -> Self {
        let mut sums = Self::default();
        sums.reset(rows, columns);
        sums
    }

    /// Empties the sums, for the bytes `columns` of the rows `rows`.
    pub fn reset(&mut self, rows: Range<u32>, columns: Range<usize>) {
        let (row_count, row_bytes) = (rows.len(), columns.len());
        self.rows = rows;
        self.columns = columns;
        self.sums.clear();
        self.sums.resize(row_count * row_bytes, 0.0);
        self.taken.clear();
        self.taken.resize(row_count, false);
    }

    /// Adds one render of the frame's row `row` (the whole row's bytes:
    /// the window's are taken) with its weight; a row outside the window
    /// is ignored.
    pub fn add_row(&mut self, row: u32, bytes: &[u8], weight: f32) {
        let Some(start) = self.start_of(row) else {
            return;
        };
        let row_bytes = self.columns.len();
        for (sum, byte) in self.sums[start..start + row_bytes]
            .iter_mut()
            .zip(&bytes[self.columns.clone()])
        {
            *sum += weight * f32::from(*byte);
        }
        self.taken[(row - self.rows.start) as usize] = true;
    }

    /// The window's bytes of row `row` exposed, rounded, into `out` (the
    /// whole row's bytes; left as they are outside the window and in a row
    /// that took no render).
    pub fn row(&self, row: u32, out: &mut [u8]) {
        let Some(start) = self.start_of(row) else {
            return;
        };
        if !self.taken[(row - self.rows.start) as usize] {
            return;
        }
        let row_bytes = self.columns.len();
        for (byte, sum) in out[self.columns.clone()]
            .iter_mut()
            .zip(&self.sums[start..start + row_bytes])
        {
            *byte = byte_of(*sum);
        }
    }

    /// Where row `row`'s sums start, if it is in the window.
    fn start_of(&self, row: u32) -> Option<usize> {
        self.rows
            .contains(&row)
            .then(|| (row - self.rows.start) as usize * self.columns.len())
    }
}

/// `sum.round().clamp(0.0, 255.0) as u8`, bit for bit, without the libm
/// call that `f32::round` is on baseline x86-64 (a call for every byte of
/// an integrated frame: 5 % of a run with sensors in `perf`). Below 255
/// the truncation `t` is exact and so is `sum − t` (for `t ≥ 1`, `sum <
/// 2t`), so the fraction decides the half-away-from-zero rounding exactly;
/// a negative sum, and NaN, give 0 as the clamp does.
#[inline]
fn byte_of(sum: f32) -> u8 {
    if sum.is_nan() || sum <= 0.0 {
        return 0;
    }
    if sum >= 255.0 {
        return 255;
    }
    let truncated = sum as u8;
    truncated + u8::from(sum - f32::from(truncated) >= 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sum_rounds_to_the_byte_that_round_and_clamp_give() {
        let reference = |sum: f32| sum.round().clamp(0.0, 255.0) as u8;
        // Every 61st f32 bit pattern (NaNs, infinities, negatives and
        // subnormals among them), and each half-integer of the byte range
        // with its neighbours.
        let strided = (0..=u32::MAX).step_by(61).map(f32::from_bits);
        let halves = (0..=256).flat_map(|k| {
            let half = k as f32 - 0.5;
            [half.next_down(), half, half.next_up()]
        });
        for sum in strided.chain(halves) {
            assert_eq!(
                byte_of(sum),
                reference(sum),
                "{sum:e} ({:#x})",
                sum.to_bits()
            );
        }
    }

    fn weights(schedule: &ExposureSchedule, row: u32) -> Vec<(usize, f32)> {
        let (samples, weights) = schedule.weights_of_row(row);
        samples.zip(weights.iter().copied()).collect()
    }

    #[test]
    fn a_global_shutter_weighs_every_instant_alike_in_every_row() {
        let shutter = Shutter {
            exposure_s: 0.004,
            line_time_s: 0.0,
        };
        let schedule = ExposureSchedule::new(&shutter, 3, 1.0, 0.001);
        let expected = [0.9965, 0.9975, 0.9985, 0.9995];
        for (time, expected) in schedule.times_s().iter().zip(expected) {
            assert!((time - expected).abs() < 1e-12, "{time} against {expected}");
        }
        for row in 0..3 {
            for (sample, weight) in weights(&schedule, row) {
                assert!(
                    (weight - 0.25).abs() < 1e-6,
                    "row {row} instant {sample}: {weight}"
                );
            }
            assert_eq!(schedule.weights_of_row(row).0, 0..4);
        }
        assert_eq!(schedule.rows_of(2), 0..3);
    }

    #[test]
    fn a_short_exposure_interpolates_between_the_two_nearest_instants() {
        // 9 rows 1 ms apart, exposed 1 µs: a span of 8.001 ms in 4 steps of
        // 2.00025 ms. Row r is at (r + 0.0005) ms after the span's start.
        let shutter = Shutter {
            exposure_s: 1e-6,
            line_time_s: 0.001,
        };
        let step = 0.008001 / 4.0;
        let schedule = ExposureSchedule::new(&shutter, 9, 0.0, step);
        for row in 0..9 {
            let at = (f64::from(row) * 0.001 + 0.5e-6) / step;
            let position: f64 = weights(&schedule, row)
                .iter()
                .map(|(sample, weight)| (*sample as f64 + 0.5) * f64::from(*weight))
                .sum();
            let total: f32 = weights(&schedule, row).iter().map(|(_, w)| w).sum();
            assert!((total - 1.0).abs() < 1e-6);
            // Linear interpolation: the weighted instant is the row's, held
            // before the first instant (at ½) and after the last (at 3½).
            let expected = at.clamp(0.5, 3.5);
            assert!(
                (position - expected).abs() < 1e-4,
                "row {row}: {position} against {expected}"
            );
        }
        for sample in 0..4 {
            for row in 0..9 {
                let inside = schedule.rows_of(sample).contains(&row);
                assert_eq!(
                    inside,
                    schedule.weight(row, sample) > 0.0,
                    "row {row} instant {sample}"
                );
            }
        }
    }

    #[test]
    fn a_rolling_shutter_weighs_the_instants_of_each_rows_window() {
        // 10 rows 1 ms apart, a 2 ms exposure, 1 ms steps: row r's window
        // is [r, r + 2] steps: of the hats centred at r + ½ and r + 1½ it
        // holds 7/8 each, of their neighbours' 1/8, over its 2 steps.
        let shutter = Shutter {
            exposure_s: 0.002,
            line_time_s: 0.001,
        };
        let schedule = ExposureSchedule::new(&shutter, 10, 0.0, 0.001);
        let w = weights(&schedule, 5);
        let expected = [(4, 0.0625), (5, 0.4375), (6, 0.4375), (7, 0.0625)];
        assert_eq!(w.len(), 4, "{w:?}");
        for ((sample, weight), (expected_sample, expected_weight)) in w.iter().zip(expected) {
            assert_eq!(*sample, expected_sample);
            assert!((weight - expected_weight).abs() < 1e-6, "{w:?}");
        }
        // The first row holds instant 0 over its first half step.
        let first = weights(&schedule, 0);
        assert!((first[0].1 - 0.5).abs() < 1e-6, "{first:?}");
    }

    #[test]
    fn the_exposed_row_is_the_rounded_weighted_sum_of_its_renders() {
        // Rows 1 and 2 of a frame, bytes 1..4 of each.
        let mut sum = ExposureSum::new(1..3, 1..4);
        sum.add_row(1, &[9, 0, 10, 255, 9], 0.25);
        sum.add_row(1, &[9, 4, 20, 255, 9], 0.75);
        sum.add_row(0, &[9, 99, 99, 99, 9], 1.0);
        let mut out = [7u8; 5];
        sum.row(2, &mut out);
        assert_eq!(out, [7; 5], "a row with no render is left alone");
        sum.row(0, &mut out);
        assert_eq!(out, [7; 5], "a row outside the window is left alone");
        sum.row(1, &mut out);
        assert_eq!(out, [7, 3, 18, 255, 7], "the bytes outside it too");
    }
}
