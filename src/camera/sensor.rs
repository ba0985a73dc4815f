//! The image sensor: what a camera's pixels make of the light the renderer
//! drew, to the linear camera model of EMVA 1288 (Release 4.0 Linear, the
//! successor of Release 3.1; both §2, "Sensitivity, linearity and noise"):
//! photons to electrons to digital numbers (DN), with photon shot noise,
//! temporal dark noise, quantisation, saturation, the fixed patterns
//! (PRNU, DSNU, hot pixels) and lens vignetting.
//!
//! # The model
//!
//! The render target is `Rgba8Unorm` and linear, so a channel's value
//! `v = byte / 255` is the pixel's irradiance relative to white. For pixel
//! `i` (row-major, `r_i` its distance from the image centre relative to the
//! corner's) and each of R, G and B:
//!
//! ```text
//! (1) μ_p = v · Φ_white · t_exp · V(r_i)                              photons
//! (2) n_p ~ Poisson(η · g_i · μ_p),   g_i = max(0, 1 + PRNU_i)          electrons
//! (3) n_e = min(n_p + DSNU_i + H_i, μ_e.sat)                           electrons
//! (4) y   = clamp(round(K · (n_e + σ_d · z)) + y_black, 0, 2^bits − 1) DN
//! ```
//!
//! with `Φ_white` = [`SensorModel::photons_per_s_at_white`], `t_exp` =
//! [`SensorModel::exposure_s`], `η` the quantum efficiency, `K` the system
//! gain (DN per electron), `σ_d` the temporal dark noise in electrons, `z`
//! a standard normal drawn anew every frame, and the fixed patterns
//! `PRNU_i ~ N(0, prnu²)`, `DSNU_i ~ N(0, dsnu_e²)` and `H_i` (half the
//! saturation capacity on a fraction `hot_pixel_fraction` of the pixels,
//! else 0) drawn once per camera. The photon count of (1) is the
//! standard's `μ_p = A E t_exp / (h ν)` with the irradiance `E` in units of
//! white. Without clipping, this is the standard's linear model:
//!
//! ```text
//! (5) μ_y  = μ_y.dark + K η μ_p,       μ_y.dark = y_black + K μ_d
//! (6) σ_y² = K² σ_d² + σ_q² + K (μ_y − μ_y.dark),   σ_q² = 1/12 DN²
//! ```
//!
//! (5) is its linear signal model `μ_y = K (μ_d + μ_e)`, `μ_e = η μ_p`; (6)
//! its noise model, Poisson electrons (`σ_e² = μ_e`) and uniform
//! quantisation, which the photon-transfer method fits to measure `K`.
//! The numbers (1)-(6) are this file's; the standard's own equation
//! numbers differ between its releases.
//!
//! - PRNU scales the Poisson mean, not the Poisson draw: a pixel more
//!   sensitive by `g_i` collects `g_i` times the charge, still Poisson, so
//!   every pixel lies on the photon-transfer line of slope `K`.
//! - The dark offset of (3) is signed: `DSNU_i` is a deviation about the
//!   black level, and the black level keeps it, and the dark noise, off the
//!   bottom of the digital range (clipped at 0 DN only there).
//! - No dark current: the dark signal is the fixed DSNU and hot pixels,
//!   the same at every exposure.
//! - The well clips the charge (3) before the read-out adds its noise (4);
//!   the analogue-to-digital converter clips the result. The default
//!   camera's converter is full (4095 DN) just before its well is.
//! - Vignetting is the cos⁴ law of a thin lens, `V(r) = 1 / (1 + a r²)²`
//!   with `a = 1/√vignetting − 1`: 1 at the centre, `vignetting` at the
//!   corners (an ideal lens whose corner ray is at `θ_c` with `cos⁴ θ_c =
//!   vignetting`), smooth and decreasing in between. It is folded into the
//!   fixed pattern.
//! - Colour: R, G and B are three planes of photosites with the same
//!   parameters, independent noise and independent fixed patterns (the
//!   three samples of an RGB pixel come from different photosites); alpha
//!   is never touched. A single-channel image ([`Sensor::expose_to_dn`])
//!   uses the first plane's pattern.
//!
//! # Determinism
//!
//! A [`Sensor`] numbers its frames from 0: every exposure, by
//! [`Sensor::expose_rgba8`], [`Sensor::expose_rgba8_in`] or
//! [`Sensor::expose_to_dn`], of an image with pixels (a rejected or empty
//! one is not a frame). Pixel `i` of frame `n` draws its temporal noise
//! (R, G and B in turn) from a generator of its own, seeded by the
//! sensor's seed, `n` and `i`; so a model, a seed and the same frames give
//! the same output, bit for bit, independent of the thread count (the
//! rows are exposed in parallel on rayon's pool, the caller's inside
//! `ThreadPool::install`, in any order) and of which pixels are exposed:
//! a window of a frame ([`Sensor::expose_rgba8_in`], the perception
//! windows of the loop) is exactly those pixels of the whole frame.
//! Its fixed patterns are drawn from generators of their own, seeded by the
//! seed, the image size and the plane: they depend on nothing else (not on
//! how many frames came before, nor on the exposure), and are built on the
//! first frame of a size and kept.
//!
//! # Cost
//!
//! The draws are exact: Poisson electrons by Ahrens and Dieter's PD (one
//! normal and one uniform, 99.86 % of the time at a mean of 10 000
//! electrons), normals by a ziggurat. A 640 x 480 RGBA frame of the default
//! camera costs about 10 ms of one thread's time when black and 23 ms from
//! mid-grey to white, at 5 or 10 ms of exposure (medians, on a 2-vCPU AMD
//! EPYC shared with other jobs; 21 and 62-65 ms for the first version of
//! this file, measured side by side); the first frame of a size builds the
//! fixed patterns too, some 15-25 ms more. The rows are shared out among
//! rayon's threads, which should divide the wall time by the number of
//! free cores (not measured: that machine had none free).

use std::fmt;
use std::sync::LazyLock;

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::shutter::Shutter;
use crate::image::PixelWindow;

/// The longest exposure a model may have, s.
pub const MAX_EXPOSURE_S: f64 = 10.0;

/// The longest line time a rolling shutter may have, s: a millisecond a
/// row, 0.48 s to read 480 rows, is already slower than any camera.
pub const MAX_LINE_TIME_S: f64 = 1e-3;

/// A hot pixel's fixed dark charge, as a fraction of the saturation
/// capacity: half the well, so a hot pixel is mid-grey in the dark and
/// saturates at half the light that saturates the others.
pub const HOT_PIXEL_DARK_FRACTION: f64 = 0.5;

/// The largest charge a parameter in electrons (saturation capacity, dark
/// noise, DSNU) may be: no pixel holds a billion electrons.
const MAX_ELECTRONS: f64 = 1e9;

/// Poisson means from here on are drawn by Ahrens and Dieter's PD (O(1)),
/// below it by inversion (O(mean)): PD is exact from a mean of 10.
const PD_MIN_MEAN: f64 = 10.0;

/// Poisson means above this are drawn at it: a thousand times the largest
/// well, so the pixel saturates either way, and within f64's exact
/// integers.
const MAX_POISSON_MEAN: f64 = 1e12;

/// Salts that keep the temporal stream and the fixed patterns' streams
/// apart for one seed.
const TEMPORAL_SALT: u64 = 0x5e45_0a7e_0e1a_1288;
const PATTERN_SALT: u64 = 0xf1ed_9a77_e4a0_1288;

/// Why a sensor model or an image handed to a sensor is rejected.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SensorError {
    /// A parameter that is not finite or is outside its physical range.
    #[error("{key} = {}: must be {expected}", crate::input::readable(*.value))]
    OutOfRange {
        /// The scenario key (`sensor.quantum_efficiency`, ...).
        key: &'static str,
        /// The offending value.
        value: f64,
        /// The range it must be in, in words.
        expected: &'static str,
    },
    /// A bit depth outside 1 to 16.
    #[error("sensor.bits = {value}: must be 1 to 16")]
    BitDepth {
        /// The offending value.
        value: u32,
    },
    /// A black level at or above the top of the digital range.
    #[error(
        "sensor.black_level_dn = {value}: must be below 2^bits - 1 = {max_dn} DN (sensor.bits = {bits})"
    )]
    BlackLevel {
        /// The offending value, DN.
        value: u32,
        /// The model's bit depth.
        bits: u32,
        /// `2^bits - 1`, DN.
        max_dn: u32,
    },
    /// RGBA8 rows closer together than a row of pixels is long.
    #[error(
        "an RGBA8 image {width} px wide needs rows at least 4 x {width} bytes apart, got {bytes_per_row}"
    )]
    RowsTooClose {
        /// Image width, px.
        width: u32,
        /// The given distance between rows, bytes.
        bytes_per_row: u32,
    },
    /// An RGBA8 buffer shorter than its size and row distance need.
    #[error(
        "an RGBA8 image of {width} x {height} px with rows {bytes_per_row} bytes apart needs {needed_bytes} bytes, got {len_bytes}"
    )]
    BufferTooShort {
        /// Image width, px.
        width: u32,
        /// Image height, px.
        height: u32,
        /// The distance between rows, bytes.
        bytes_per_row: u32,
        /// `bytes_per_row · (height − 1) + 4 · width` (the last row need
        /// not be padded).
        needed_bytes: u64,
        /// The buffer's length, bytes.
        len_bytes: usize,
    },
    /// A single-channel image whose length is not width x height.
    #[error(
        "an irradiance image of {width} x {height} px needs {width} x {height} values, got {len}"
    )]
    IrradianceSize {
        /// Image width, px.
        width: u32,
        /// Image height, px.
        height: u32,
        /// The slice's length.
        len: usize,
    },
}

/// A camera's image sensor, to the EMVA 1288 linear model (see the module
/// docs for the equations). The default is a plausible current
/// global-shutter machine-vision CMOS camera at 12 bits, of the magnitudes
/// such cameras' EMVA 1288 datasheets report: quantum efficiency around
/// 0.6-0.7 in the green, saturation capacity around 10 ke⁻, temporal dark
/// noise of 2-3 e⁻, DSNU of 1-2 e⁻ and PRNU well under 1 %. Its converter
/// is full at (4095 - 64) / 0.4 ≈ 10 080 e⁻, just under the 10 500 e⁻ well,
/// and a white pixel at the default exposure collects 0.65 · 1.4e6 · 0.01
/// = 9100 e⁻ (3704 DN, 90 % of the range, 230 on the 8-bit display; the
/// top is 9 standard deviations of its shot noise and PRNU above). No hot
/// pixels and no vignetting (they belong to a given sensor and lens: turn
/// them on).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorModel {
    /// η: the fraction of the photons that hit a pixel that it turns into
    /// electrons, in [0, 1].
    pub quantum_efficiency: f64,
    /// K: the system gain, DN per electron (> 0).
    pub system_gain_dn_per_e: f64,
    /// σ_d: the temporal dark (read) noise, electrons (≥ 0).
    pub dark_noise_e: f64,
    /// μ_e.sat: the well's saturation capacity, electrons (> 0).
    pub saturation_e: f64,
    /// The digital output's bit depth, 1 to 16.
    pub bits: u32,
    /// The DN of a dark pixel (the offset that keeps the dark noise off
    /// 0 DN), below 2^bits - 1.
    pub black_level_dn: u32,
    /// Φ_white: the mean number of photons a pixel of value 1.0 (white)
    /// receives per second of exposure, at the image centre (> 0).
    pub photons_per_s_at_white: f64,
    /// t_exp: the exposure time, s (> 0, at most [`MAX_EXPOSURE_S`]). The
    /// camera stage integrates the scene over it: a moving image is
    /// blurred ([`crate::camera::shutter`]).
    pub exposure_s: f64,
    /// The rolling shutter's line time: the delay from one row's read-out
    /// to the next's, s (0, the default, is a global shutter; at most
    /// [`MAX_LINE_TIME_S`]).
    pub line_time_s: f64,
    /// The standard deviation of the fixed per-pixel dark offset (DSNU),
    /// electrons (≥ 0).
    pub dsnu_e: f64,
    /// The standard deviation of the fixed per-pixel relative sensitivity
    /// (PRNU), a fraction in [0, 1] (0.01 is 1 %).
    pub prnu: f64,
    /// The fraction of the pixels that are hot, in [0, 1]: each has a fixed
    /// dark charge of [`HOT_PIXEL_DARK_FRACTION`] of the saturation
    /// capacity.
    pub hot_pixel_fraction: f64,
    /// The relative irradiance at the image's corners, in (0, 1]: 1.0 is
    /// no vignetting (the cos⁴ law of the module docs in between).
    pub vignetting: f64,
}

impl Default for SensorModel {
    fn default() -> Self {
        Self {
            quantum_efficiency: 0.65,
            system_gain_dn_per_e: 0.4,
            dark_noise_e: 2.5,
            saturation_e: 10_500.0,
            bits: 12,
            black_level_dn: 64,
            photons_per_s_at_white: 1.4e6,
            exposure_s: 0.01,
            line_time_s: 0.0,
            dsnu_e: 1.5,
            prnu: 0.005,
            hot_pixel_fraction: 0.0,
            vignetting: 1.0,
        }
    }
}

impl SensorModel {
    /// Checks that every parameter is physical.
    ///
    /// # Errors
    /// The first parameter that is not, by its scenario key and value:
    /// [`SensorError::OutOfRange`] for a non-finite value, a quantum
    /// efficiency, PRNU or hot-pixel fraction outside [0, 1], a gain,
    /// saturation capacity or photon rate ≤ 0, a negative noise or DSNU (or
    /// one of more than 1e9 e⁻), an exposure ≤ 0 or over
    /// [`MAX_EXPOSURE_S`], a line time < 0 or over [`MAX_LINE_TIME_S`], a
    /// vignetting outside (0, 1];
    /// [`SensorError::BitDepth`] for bits outside 1 to 16;
    /// [`SensorError::BlackLevel`] for a black level at or above 2^bits - 1.
    pub fn validate(&self) -> Result<(), SensorError> {
        let unit = |value: f64| (0.0..=1.0).contains(&value);
        let positive = |value: f64| value > 0.0;
        let electrons = |value: f64| (0.0..=MAX_ELECTRONS).contains(&value);
        within(
            "sensor.quantum_efficiency",
            self.quantum_efficiency,
            unit,
            "in [0, 1]",
        )?;
        within(
            "sensor.system_gain_dn_per_e",
            self.system_gain_dn_per_e,
            positive,
            "a positive number of DN per electron",
        )?;
        within(
            "sensor.dark_noise_e",
            self.dark_noise_e,
            electrons,
            "in [0, 1e9] electrons",
        )?;
        within(
            "sensor.saturation_e",
            self.saturation_e,
            |value| value > 0.0 && value <= MAX_ELECTRONS,
            "in (0, 1e9] electrons",
        )?;
        if !(1..=16).contains(&self.bits) {
            return Err(SensorError::BitDepth { value: self.bits });
        }
        if self.black_level_dn >= self.max_dn() {
            return Err(SensorError::BlackLevel {
                value: self.black_level_dn,
                bits: self.bits,
                max_dn: self.max_dn(),
            });
        }
        within(
            "sensor.photons_per_s_at_white",
            self.photons_per_s_at_white,
            positive,
            "a positive number of photons per second",
        )?;
        within(
            "sensor.exposure_s",
            self.exposure_s,
            |value| value > 0.0 && value <= MAX_EXPOSURE_S,
            "in (0, 10] s",
        )?;
        within(
            "sensor.line_time_s",
            self.line_time_s,
            |value| (0.0..=MAX_LINE_TIME_S).contains(&value),
            "in [0, 0.001] s (0 is a global shutter)",
        )?;
        within(
            "sensor.dsnu_e",
            self.dsnu_e,
            electrons,
            "in [0, 1e9] electrons",
        )?;
        within("sensor.prnu", self.prnu, unit, "in [0, 1]")?;
        within(
            "sensor.hot_pixel_fraction",
            self.hot_pixel_fraction,
            unit,
            "in [0, 1]",
        )?;
        within(
            "sensor.vignetting",
            self.vignetting,
            |value| value > 0.0 && value <= 1.0,
            "in (0, 1] (1 is none)",
        )
    }

    /// When its rows collect light.
    pub fn shutter(&self) -> Shutter {
        Shutter {
            exposure_s: self.exposure_s,
            line_time_s: self.line_time_s,
        }
    }

    /// The top of the digital range, `2^bits - 1` DN (for bits in 1 to 16).
    pub fn max_dn(&self) -> u32 {
        (1u32 << self.bits.clamp(1, 16)) - 1
    }

    /// The mean DN of a saturated pixel: the well's, `y_black + K μ_e.sat`,
    /// or the top of the digital range if the converter is full first.
    /// The white of [`SensorModel::display_byte`].
    pub fn saturation_dn(&self) -> f64 {
        let well = f64::from(self.black_level_dn) + self.system_gain_dn_per_e * self.saturation_e;
        well.min(f64::from(self.max_dn()))
    }

    /// The model's mean DN for a pixel of value `v` at the image centre,
    /// unclipped: (5) of the module docs, `μ_y = y_black + K (μ_d + η μ_p)`
    /// with `μ_p = v Φ_white t_exp` and `μ_d` the fixed pattern's mean dark
    /// charge (the hot pixels'; DSNU has mean zero, and PRNU mean one while
    /// `prnu` ≪ 1, where the clamp of `g_i` at zero is negligible).
    pub fn mean_dn(&self, v: f64) -> f64 {
        let dark_e = self.hot_pixel_fraction * HOT_PIXEL_DARK_FRACTION * self.saturation_e;
        f64::from(self.black_level_dn)
            + self.system_gain_dn_per_e * (dark_e + self.quantum_efficiency * self.photons(v))
    }

    /// The model's temporal variance of the DN of a pixel of value `v` at
    /// the image centre, unclipped, DN²: (6) of the module docs,
    /// `σ_y² = K² σ_d² + σ_q² + K (μ_y − μ_y.dark)` with `σ_q² = 1/12` and
    /// `μ_y − μ_y.dark = K η μ_p`.
    pub fn variance_dn(&self, v: f64) -> f64 {
        let gain = self.system_gain_dn_per_e;
        let signal_dn = gain * self.quantum_efficiency * self.photons(v);
        gain * gain * self.dark_noise_e * self.dark_noise_e + 1.0 / 12.0 + gain * signal_dn
    }

    /// The 8-bit display of a DN, what [`Sensor::expose_rgba8`] hands the
    /// detector: linear from the black level (0) to
    /// [`SensorModel::saturation_dn`] (255), rounded and clamped, so
    /// `byte = round(255 (y − y_black) / (y_sat − y_black))`.
    pub fn display_byte(&self, dn: u16) -> u8 {
        Display::of(self).byte(dn)
    }

    /// `μ_p` of a pixel of value `v` at the image centre: `v Φ_white t_exp`.
    fn photons(&self, v: f64) -> f64 {
        v * self.photons_per_s_at_white * self.exposure_s
    }

    /// Whether any pixel differs from another before noise (PRNU, DSNU,
    /// hot pixels or vignetting on).
    fn has_fixed_pattern(&self) -> bool {
        self.prnu > 0.0
            || self.dsnu_e > 0.0
            || self.hot_pixel_fraction > 0.0
            || self.vignetting < 1.0
    }
}

/// `Ok` if `value` is finite and `ok(value)`, else the error naming `key`.
fn within(
    key: &'static str,
    value: f64,
    ok: impl Fn(f64) -> bool,
    expected: &'static str,
) -> Result<(), SensorError> {
    if value.is_finite() && ok(value) {
        Ok(())
    } else {
        Err(SensorError::OutOfRange {
            key,
            value,
            expected,
        })
    }
}

/// An image sensor of a [`SensorModel`] with its seed: its fixed patterns
/// and the number of the next frame, which with the seed seeds the frame's
/// temporal noise (see the module docs' "Determinism"). One per camera; a
/// clone exposes the same frames as the original from there on.
#[derive(Clone, Debug)]
pub struct Sensor {
    model: SensorModel,
    seed: u64,
    /// The frames exposed so far (images of no pixels aside).
    frame: u64,
    pattern: Option<FixedPattern>,
    display: DisplayTable,
}

impl Sensor {
    /// The sensor of `model`, its noise and fixed patterns seeded by `seed`.
    ///
    /// # Errors
    /// What [`SensorModel::validate`] finds.
    pub fn new(model: SensorModel, seed: u64) -> Result<Self, SensorError> {
        model.validate()?;
        Ok(Self {
            display: DisplayTable::of(&model),
            model,
            seed,
            frame: 0,
            pattern: None,
        })
    }

    /// The model.
    pub fn model(&self) -> &SensorModel {
        &self.model
    }

    /// Makes the next exposure frame number `frame` (its temporal noise is
    /// that frame's, whatever came before; the frames after it count on
    /// from there): a camera that is exposed for some captures and not
    /// others, or twice for one, numbers its frames by the capture.
    pub fn seek_frame(&mut self, frame: u64) {
        self.frame = frame;
    }

    /// Sets the exposure time of the frames to come, s; the fixed patterns
    /// stay.
    ///
    /// # Errors
    /// [`SensorError::OutOfRange`] (`sensor.exposure_s`) unless in
    /// (0, [`MAX_EXPOSURE_S`]]; the exposure is then unchanged.
    pub fn set_exposure_s(&mut self, exposure_s: f64) -> Result<(), SensorError> {
        let model = SensorModel {
            exposure_s,
            ..self.model.clone()
        };
        model.validate()?;
        self.model = model;
        Ok(())
    }

    /// Exposes one frame of a single-channel image, `irradiance` row-major
    /// `width` x `height` values of `v` (relative to white: 0 dark, 1
    /// white, more is brighter; negative and NaN read as 0), and returns
    /// its raw DN, row-major: (1)-(4) of the module docs, with the first
    /// plane's fixed pattern. The rows are exposed in parallel (rayon); the
    /// result does not depend on how many threads there are.
    ///
    /// # Errors
    /// [`SensorError::IrradianceSize`] if `irradiance` does not hold
    /// `width · height` values.
    pub fn expose_to_dn(
        &mut self,
        irradiance: &[f32],
        width: u32,
        height: u32,
    ) -> Result<Vec<u16>, SensorError> {
        let len = irradiance.len();
        if u64::try_from(len).ok() != Some(u64::from(width) * u64::from(height)) {
            return Err(SensorError::IrradianceSize { width, height, len });
        }
        if len == 0 {
            return Ok(Vec::new());
        }
        let conversion = Conversion::of(&self.model);
        let frame = self.next_frame();
        self.keep_pattern_for(width, height);
        // u32 to usize: lossless on every target with 32-bit or wider
        // pointers.
        let width = width as usize;
        let neutral = vec![PixelPattern::NEUTRAL; width];
        let plane = self
            .pattern
            .as_ref()
            .and_then(|pattern| pattern.planes.as_ref())
            .map(|planes| planes[0].as_slice());
        let mut dn = vec![0; len];
        dn.par_chunks_mut(width)
            .zip(irradiance.par_chunks(width))
            .enumerate()
            .for_each(|(row, (dn, irradiance))| {
                let pattern = plane.map_or(neutral.as_slice(), |plane| {
                    &plane[row * width..(row + 1) * width]
                });
                for (column, ((dn, &v), pixel)) in
                    dn.iter_mut().zip(irradiance).zip(pattern).enumerate()
                {
                    let mut draws = frame.pixel(row * width + column);
                    let mean_e =
                        conversion.electrons_at_white * f64::from(pixel.response) * f64::from(v);
                    let charge = conversion.charge(&mut draws, mean_e, pixel.dark_e);
                    *dn = conversion.read(&mut draws, charge);
                }
            });
        Ok(dn)
    }

    /// Exposes one frame of an RGBA8 image in place: each R, G and B byte
    /// is read as `v = byte / 255`, exposed ((1)-(4) of the module docs, its
    /// plane's fixed pattern) and written back as the 8-bit display of its
    /// DN ([`SensorModel::display_byte`]). Pixel `(u, v)` is at bytes
    /// `v · bytes_per_row + 4 u ..+ 4`; alpha and the row padding are left
    /// alone, and the last row need not be padded. An empty image is left
    /// as it is. The rows are exposed in parallel (rayon); the result does
    /// not depend on how many threads there are.
    ///
    /// # Errors
    /// [`SensorError::RowsTooClose`] if `bytes_per_row < 4 · width`,
    /// [`SensorError::BufferTooShort`] if `bytes` is shorter than
    /// `bytes_per_row · (height − 1) + 4 · width`; nothing is changed then.
    pub fn expose_rgba8(
        &mut self,
        bytes: &mut [u8],
        width: u32,
        height: u32,
        bytes_per_row: u32,
    ) -> Result<(), SensorError> {
        let whole = PixelWindow::whole(width, height);
        self.expose_rgba8_in(bytes, width, height, bytes_per_row, whole)
    }

    /// [`Sensor::expose_rgba8`] of only the pixels of `window` (clamped to
    /// the image): they come out bit for bit as the same pixels of the
    /// whole frame exposed would (each pixel's noise is its own: the
    /// module docs' "Determinism"), and every other byte is left as it
    /// is. A frame however small the window: the next exposure is the
    /// next frame.
    ///
    /// # Errors
    /// As [`Sensor::expose_rgba8`].
    pub fn expose_rgba8_in(
        &mut self,
        bytes: &mut [u8],
        width: u32,
        height: u32,
        bytes_per_row: u32,
        window: PixelWindow,
    ) -> Result<(), SensorError> {
        if width == 0 || height == 0 {
            return Ok(());
        }
        let row_bytes = 4 * u64::from(width);
        if u64::from(bytes_per_row) < row_bytes {
            return Err(SensorError::RowsTooClose {
                width,
                bytes_per_row,
            });
        }
        let needed_bytes = u64::from(bytes_per_row)
            .saturating_mul(u64::from(height - 1))
            .saturating_add(row_bytes);
        let needed = match usize::try_from(needed_bytes) {
            Ok(needed) if needed <= bytes.len() => needed,
            _ => {
                return Err(SensorError::BufferTooShort {
                    width,
                    height,
                    bytes_per_row,
                    needed_bytes,
                    len_bytes: bytes.len(),
                });
            }
        };
        let conversion = Conversion::of(&self.model);
        let electrons_of_byte: [f64; 256] = std::array::from_fn(|byte| {
            conversion.electrons_at_white * (f64::from(byte as u8) / 255.0)
        });
        let frame = self.next_frame();
        let Some(window) = window.clamped(width, height) else {
            return Ok(());
        };
        self.keep_pattern_for(width, height);
        // u32 to usize: lossless on every target with 32-bit or wider
        // pointers.
        let (width, stride) = (width as usize, bytes_per_row as usize);
        let columns = window.u0 as usize..(window.u0 + window.width) as usize;
        let first_row = window.v0 as usize;
        let neutral = vec![PixelPattern::NEUTRAL; width];
        let planes = self
            .pattern
            .as_ref()
            .and_then(|pattern| pattern.planes.as_ref());
        let display = &self.display.0;
        bytes[..needed]
            .par_chunks_mut(stride)
            .skip(first_row)
            .take(window.height as usize)
            .enumerate()
            .for_each(|(row, row_bytes)| {
                let row = first_row + row;
                let pattern = |plane: usize| {
                    let start = row * width;
                    &planes.map_or(neutral.as_slice(), |planes| {
                        &planes[plane][start..start + width]
                    })[columns.clone()]
                };
                let (red, green, blue) = (pattern(0), pattern(1), pattern(2));
                let (pixels, _) = row_bytes[..4 * width].as_chunks_mut::<4>();
                let first_pixel = row * width + columns.start;
                for (column, (((pixel, red), green), blue)) in pixels[columns.clone()]
                    .iter_mut()
                    .zip(red)
                    .zip(green)
                    .zip(blue)
                    .enumerate()
                {
                    let mut draws = frame.pixel(first_pixel + column);
                    let mut charges = [0.0; 3];
                    for (channel, pattern) in [red, green, blue].into_iter().enumerate() {
                        let mean_e = electrons_of_byte[usize::from(pixel[channel])]
                            * f64::from(pattern.response);
                        charges[channel] = conversion.charge(&mut draws, mean_e, pattern.dark_e);
                    }
                    for (byte, charge) in pixel.iter_mut().zip(charges) {
                        *byte = display[usize::from(conversion.read(&mut draws, charge))];
                    }
                }
            });
        Ok(())
    }

    /// The temporal noise of the next frame, and counts it.
    fn next_frame(&mut self) -> FrameNoise {
        let frame = self.frame;
        self.frame = self.frame.wrapping_add(1);
        FrameNoise {
            seed: mix(mix(self.seed ^ TEMPORAL_SALT) ^ frame),
            ziggurat: &ZIGGURAT,
        }
    }

    /// Builds the fixed pattern of a `width` x `height` image unless it is
    /// the one kept.
    fn keep_pattern_for(&mut self, width: u32, height: u32) {
        if self
            .pattern
            .as_ref()
            .is_none_or(|pattern| pattern.width != width || pattern.height != height)
        {
            self.pattern = Some(FixedPattern::build(&self.model, self.seed, width, height));
        }
    }
}

/// The temporal noise of one frame: a generator a pixel, seeded by the
/// sensor's seed, the frame's number and the pixel's row-major index
/// (SplitMix64's finaliser of each in turn, twice for PCG's 128-bit
/// state), so that any window of a frame draws the noise the whole frame
/// draws there.
#[derive(Clone, Copy)]
struct FrameNoise {
    seed: u64,
    ziggurat: &'static Ziggurat,
}

impl FrameNoise {
    /// The generator of pixel `index`: PCG from a state already well
    /// mixed, without its seeding rounds.
    #[inline(always)]
    fn pixel(self, index: usize) -> Draws {
        let high = mix(self.seed ^ index as u64);
        Draws {
            rng: Pcg64Mcg::new((u128::from(high) << 64) | u128::from(mix(high))),
            ziggurat: self.ziggurat,
        }
    }
}

/// The per-frame constants of (1)-(4).
#[derive(Clone, Copy, Debug)]
struct Conversion {
    /// `η Φ_white t_exp`: the mean electrons of a white pixel of unit
    /// response.
    electrons_at_white: f64,
    saturation_e: f64,
    dark_noise_e: f64,
    gain: f64,
    /// `y_black + ½` and `2^bits − 1 + ½`, DN: rounding half up is
    /// truncating from there.
    black_dn_and_half: f64,
    max_dn_and_half: f64,
}

impl Conversion {
    fn of(model: &SensorModel) -> Self {
        Self {
            electrons_at_white: model.quantum_efficiency
                * model.photons_per_s_at_white
                * model.exposure_s,
            saturation_e: model.saturation_e,
            dark_noise_e: model.dark_noise_e,
            gain: model.system_gain_dn_per_e,
            black_dn_and_half: f64::from(model.black_level_dn) + 0.5,
            max_dn_and_half: f64::from(model.max_dn()) + 0.5,
        }
    }

    /// The charge of a pixel whose mean photo-electrons are `mean_e` and
    /// whose fixed dark charge is `dark_e`, electrons: (2) and (3).
    #[inline(always)]
    fn charge(&self, draws: &mut Draws, mean_e: f64, dark_e: f32) -> f64 {
        // Finite: `min` by a comparison, one instruction.
        let charge_e = draws.poisson(mean_e) + f64::from(dark_e);
        if charge_e < self.saturation_e {
            charge_e
        } else {
            self.saturation_e
        }
    }

    /// The DN read out of a charge: (4).
    #[inline(always)]
    fn read(&self, draws: &mut Draws, charge_e: f64) -> u16 {
        let read_e = if self.dark_noise_e > 0.0 {
            charge_e + self.dark_noise_e * draws.normal()
        } else {
            charge_e
        };
        // Clamped to [0, 2^bits - 1] ⊂ u16 and rounded half up: the top
        // by the comparison, the bottom by the cast, which saturates.
        let dn = self.gain * read_e + self.black_dn_and_half;
        (if dn < self.max_dn_and_half {
            dn
        } else {
            self.max_dn_and_half
        }) as u16
    }
}

/// The 8-bit display of DN: black level to 0, saturation to 255.
#[derive(Clone, Copy, Debug)]
struct Display {
    black_dn: f64,
    bytes_per_dn: f64,
}

impl Display {
    fn of(model: &SensorModel) -> Self {
        let black_dn = f64::from(model.black_level_dn);
        Self {
            black_dn,
            // Positive for a valid model: black level < 2^bits - 1, K μ_e.sat > 0.
            bytes_per_dn: 255.0 / (model.saturation_dn() - black_dn),
        }
    }

    #[inline]
    fn byte(&self, dn: u16) -> u8 {
        let byte =
            round_to_u16(((f64::from(dn) - self.black_dn) * self.bytes_per_dn).clamp(0.0, 255.0));
        // At most 255.
        byte as u8
    }
}

/// [`Display::byte`] of every u16, DN: the display of a model's every DN
/// (and past its top, never reached), a lookup a pixel.
#[derive(Clone)]
struct DisplayTable(Box<[u8; 1 << 16]>);

impl DisplayTable {
    fn of(model: &SensorModel) -> Self {
        let display = Display::of(model);
        let bytes: Vec<u8> = (0..=u16::MAX).map(|dn| display.byte(dn)).collect();
        Self(bytes.into_boxed_slice().try_into().expect("2^16 bytes"))
    }
}

/// Not its 65 536 bytes.
impl fmt::Debug for DisplayTable {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("DisplayTable")
    }
}

/// One pixel's fixed pattern: its response `g_i V(r_i)` (PRNU and
/// vignetting) and its dark charge `DSNU_i + H_i`, electrons.
#[derive(Clone, Copy, Debug, PartialEq)]
struct PixelPattern {
    response: f32,
    dark_e: f32,
}

impl PixelPattern {
    /// The pattern of every pixel of a sensor without one.
    const NEUTRAL: Self = Self {
        response: 1.0,
        dark_e: 0.0,
    };
}

/// The fixed patterns of one image size: R, G and B planes, row-major
/// (`None` when the model has none, every pixel [`PixelPattern::NEUTRAL`]).
#[derive(Clone, PartialEq)]
struct FixedPattern {
    width: u32,
    height: u32,
    planes: Option<[Vec<PixelPattern>; 3]>,
}

/// The size, not the megabytes of pixels.
impl fmt::Debug for FixedPattern {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("FixedPattern")
            .field("width", &self.width)
            .field("height", &self.height)
            .field("uniform", &self.planes.is_none())
            .finish()
    }
}

impl FixedPattern {
    fn build(model: &SensorModel, seed: u64, width: u32, height: u32) -> Self {
        // The three planes at once (each from its own generator: the same
        // planes on any number of threads).
        let planes = model.has_fixed_pattern().then(|| {
            let (red, (green, blue)) = rayon::join(
                || Self::plane(model, seed, width, height, 0),
                || {
                    rayon::join(
                        || Self::plane(model, seed, width, height, 1),
                        || Self::plane(model, seed, width, height, 2),
                    )
                },
            );
            [red, green, blue]
        });
        Self {
            width,
            height,
            planes,
        }
    }

    /// One plane, from a generator of its own seeded by (seed, size,
    /// plane). Every pixel takes two normals and a uniform whatever is
    /// turned on, so that no pattern's parameter changes another pattern.
    fn plane(
        model: &SensorModel,
        seed: u64,
        width: u32,
        height: u32,
        plane: u64,
    ) -> Vec<PixelPattern> {
        let size = (u64::from(width) << 32) | u64::from(height);
        let mut draws = Draws::new(mix(mix(mix(seed ^ PATTERN_SALT) ^ size) ^ plane));
        let vignetting = Vignetting::new(model.vignetting, width, height);
        let hot_e = HOT_PIXEL_DARK_FRACTION * model.saturation_e;
        let mut pixels = Vec::with_capacity(width as usize * height as usize);
        for row in 0..height {
            for column in 0..width {
                let prnu = draws.normal();
                let dsnu = draws.normal();
                let hot = draws.uniform() < model.hot_pixel_fraction;
                let response = (1.0 + model.prnu * prnu).max(0.0) * vignetting.at(column, row);
                let dark_e = model.dsnu_e * dsnu + if hot { hot_e } else { 0.0 };
                pixels.push(PixelPattern {
                    response: response as f32,
                    dark_e: dark_e as f32,
                });
            }
        }
        pixels
    }
}

/// The cos⁴ vignetting law `V(r) = 1 / (1 + a r²)²` over an image, `r` the
/// distance from the image centre relative to the centre of a corner pixel.
#[derive(Clone, Copy, Debug)]
struct Vignetting {
    centre_u: f64,
    centre_v: f64,
    /// `a / r_corner²`, px⁻² (0 for none or a single pixel).
    falloff_per_px2: f64,
}

impl Vignetting {
    /// `corner` is `V(1)`, in (0, 1].
    fn new(corner: f64, width: u32, height: u32) -> Self {
        // Pixel centres at integers from (0, 0): the image centre is at
        // ((width - 1) / 2, (height - 1) / 2).
        let centre_u = 0.5 * (f64::from(width) - 1.0);
        let centre_v = 0.5 * (f64::from(height) - 1.0);
        let corner_r2 = centre_u * centre_u + centre_v * centre_v;
        let a = 1.0 / corner.sqrt() - 1.0;
        Self {
            centre_u,
            centre_v,
            falloff_per_px2: if corner_r2 > 0.0 { a / corner_r2 } else { 0.0 },
        }
    }

    fn at(&self, column: u32, row: u32) -> f64 {
        let du = f64::from(column) - self.centre_u;
        let dv = f64::from(row) - self.centre_v;
        let denominator = 1.0 + self.falloff_per_px2 * (du * du + dv * dv);
        1.0 / (denominator * denominator)
    }
}

/// `x ≥ 0` rounded half up, saturating at `u16::MAX`: without the libm
/// call that `f64::round` is on baseline x86-64.
#[inline]
fn round_to_u16(x: f64) -> u16 {
    (x + 0.5) as u16
}

/// `⌊x⌋` for `x` in [0, 2^52): `x + 2^52` rounds `x` to an integer (to
/// nearest), one down if that is above `x`. Without the libm call that
/// `f64::floor` is on baseline x86-64, and without the saturating
/// conversion to an integer and back.
#[inline(always)]
fn floor_of_nonnegative(x: f64) -> f64 {
    const TWO_TO_52: f64 = (1u64 << 52) as f64;
    let rounded = (x + TWO_TO_52) - TWO_TO_52;
    if rounded > x { rounded - 1.0 } else { rounded }
}

/// The layers of the normal ziggurat.
const ZIGGURAT_LAYERS: usize = 128;
/// Where the ziggurat's base layer hands over to the tail, and the area of
/// every layer, for 128 layers (Marsaglia and Tsang's constants).
const ZIGGURAT_R: f64 = 3.442_619_855_899;
const ZIGGURAT_AREA: f64 = 9.912_563_035_262_17e-3;

/// The ziggurat of the standard normal density `f(x) = exp(−x²/2)`
/// (unnormalised), as Doornik lays it out: layer `i` spans heights
/// `f(x_i)` to `f(x_{i+1})`, `x_0 = area / f(r)` (the base layer as a
/// rectangle, its part beyond `r` standing for the tail), `x_1 = r`,
/// `x_{i+1} = f⁻¹(f(x_i) + area / x_i)`, `x_128 = 0`.
struct Ziggurat {
    x: [f64; ZIGGURAT_LAYERS + 1],
    /// `x_{i+1} / x_i`: the fraction of layer `i` under the density at
    /// every height.
    inner: [f64; ZIGGURAT_LAYERS],
    /// `⌈2^52 inner_i⌉`: `|u| < inner_i` for `u = j / 2^52` and an integer
    /// `j` if and only if `|j|` is below it.
    inner_steps: [u64; ZIGGURAT_LAYERS],
    /// `x_i / 2^52`, exactly: `j x_i / 2^52 = u x_i`.
    x_per_step: [f64; ZIGGURAT_LAYERS],
    /// `f(x_i)`: the heights of the layers' edges (`f(x_128) = 1`).
    f: [f64; ZIGGURAT_LAYERS + 1],
}

/// `2^-52`: the step of the ziggurat's abscissa `u` in [−1, 1).
const ZIGGURAT_STEP: f64 = 1.0 / (1u64 << 52) as f64;

impl Ziggurat {
    fn new() -> Self {
        let f = |x: f64| (-0.5 * x * x).exp();
        let mut x = [0.0; ZIGGURAT_LAYERS + 1];
        x[0] = ZIGGURAT_AREA / f(ZIGGURAT_R);
        x[1] = ZIGGURAT_R;
        for i in 2..ZIGGURAT_LAYERS {
            x[i] = (-2.0 * (ZIGGURAT_AREA / x[i - 1] + f(x[i - 1])).ln()).sqrt();
        }
        let inner: [f64; ZIGGURAT_LAYERS] = std::array::from_fn(|i| x[i + 1] / x[i]);
        Self {
            x,
            inner,
            // In [0, 2^52]: exact, as is the scaling by 2^±52.
            inner_steps: std::array::from_fn(|i| (inner[i] / ZIGGURAT_STEP).ceil() as u64),
            x_per_step: std::array::from_fn(|i| x[i] * ZIGGURAT_STEP),
            f: x.map(f),
        }
    }
}

/// Built on the first generator of the process.
static ZIGGURAT: LazyLock<Ziggurat> = LazyLock::new(Ziggurat::new);

/// The random draws of the model: uniform, normal and Poisson variates
/// from one PCG generator, in the order they are asked for.
#[derive(Clone)]
struct Draws {
    rng: Pcg64Mcg,
    ziggurat: &'static Ziggurat,
}

impl Draws {
    fn new(seed: u64) -> Self {
        Self {
            rng: Pcg64Mcg::seed_from_u64(seed),
            ziggurat: &ZIGGURAT,
        }
    }

    /// Uniform on [0, 1), from the top 53 bits of one 64-bit draw.
    #[inline(always)]
    fn uniform(&mut self) -> f64 {
        unit_of(self.rng.next_u64())
    }

    /// A standard normal, exact: the ziggurat of G. Marsaglia and W. W.
    /// Tsang, "The ziggurat method for generating random variables",
    /// Journal of Statistical Software 5 (2000), in the form of J. A.
    /// Doornik, "An improved ziggurat method to generate normal random
    /// samples" (2005). One 64-bit draw (the layer from its low 7 bits, the
    /// abscissa `u = j / 2^52` in [−1, 1) from its top 53, `j` signed) and
    /// an integer comparison, 98.8 % of the time; the rest in
    /// [`Draws::normal_beyond`].
    #[inline(always)]
    fn normal(&mut self) -> f64 {
        let bits = self.rng.next_u64();
        let layer = (bits & 0x7f) as usize;
        let j = (bits as i64) >> 11;
        if j.unsigned_abs() < self.ziggurat.inner_steps[layer] {
            return j as f64 * self.ziggurat.x_per_step[layer];
        }
        let (z, draws) = self.clone().normal_beyond(bits);
        *self = draws;
        z
    }

    /// The ziggurat's draw `bits` outside its layer's rectangle: the tail
    /// (layer 0) or the wedge under the density; on rejection, new draws.
    /// By value, as the other rare paths: the generator of the common path
    /// stays in registers.
    #[cold]
    #[inline(never)]
    fn normal_beyond(mut self, mut bits: u64) -> (f64, Self) {
        let ziggurat = self.ziggurat;
        loop {
            let layer = (bits & 0x7f) as usize;
            let u = ((bits as i64) >> 11) as f64 * ZIGGURAT_STEP;
            if u.abs() < ziggurat.inner[layer] {
                return (u * ziggurat.x[layer], self);
            }
            if layer == 0 {
                return (self.normal_tail(u < 0.0), self);
            }
            // The wedge between the layer's rectangle and the density: a
            // height uniform over the layer's, accepted under f(x).
            let x = u * ziggurat.x[layer];
            let (bottom, top) = (ziggurat.f[layer], ziggurat.f[layer + 1]);
            if bottom + self.uniform() * (top - bottom) < (-0.5 * x * x).exp() {
                return (x, self);
            }
            bits = self.rng.next_u64();
        }
    }

    /// A normal beyond the ziggurat's `r` (below `−r` if `negative`):
    /// Marsaglia's exponential rejection.
    fn normal_tail(&mut self, negative: bool) -> f64 {
        loop {
            // 1 − uniform is in (0, 1]: both logarithms finite.
            let x = (1.0 - self.uniform()).ln() / ZIGGURAT_R;
            let y = (1.0 - self.uniform()).ln();
            if -2.0 * y >= x * x {
                return if negative {
                    x - ZIGGURAT_R
                } else {
                    ZIGGURAT_R - x
                };
            }
        }
    }

    /// A standard exponential, by inversion.
    fn exponential(&mut self) -> f64 {
        // 1 − uniform is in (0, 1]: the logarithm is finite.
        -(1.0 - self.uniform()).ln()
    }

    /// A Poisson variate of `mean` (0 for a mean ≤ 0 or NaN; means above
    /// 1e12 are drawn at 1e12), as an integral f64: by inversion below a
    /// mean of 10, by PD from there.
    #[inline(always)]
    fn poisson(&mut self, mean: f64) -> f64 {
        // Before the cap: NaN.min(cap) would be the cap.
        if mean.is_nan() || mean <= 0.0 {
            return 0.0;
        }
        let mean = if mean < MAX_POISSON_MEAN {
            mean
        } else {
            MAX_POISSON_MEAN
        };
        if mean < PD_MIN_MEAN {
            let (k, draws) = self.clone().poisson_by_inversion(mean);
            *self = draws;
            k
        } else {
            self.poisson_by_pd(mean)
        }
    }

    /// Inversion by sequential search: the smallest `k` whose cumulative
    /// probability exceeds one uniform (O(mean) steps; exact up to the
    /// last term that can change the sum).
    #[inline(never)]
    fn poisson_by_inversion(mut self, mean: f64) -> (f64, Self) {
        let u = self.uniform();
        let mut k = 0.0;
        let mut p = (-mean).exp();
        let mut cumulative = p;
        while u >= cumulative && p > f64::EPSILON * cumulative {
            k += 1.0;
            p *= mean / k;
            cumulative += p;
        }
        (k, self)
    }

    /// J. H. Ahrens and U. Dieter, "Computer generation of Poisson deviates
    /// from modified normal distributions", ACM Transactions on
    /// Mathematical Software 8 (1982), algorithm PD (as R's `rpois` has it),
    /// exact for means ≥ 10: `k = ⌊μ + √μ z⌋` of one normal `z`, accepted
    /// at once if `k ≥ ⌊μ − 1.1484⌋` (where the Poisson probabilities
    /// exceed those of the discretised normal), else by a squeeze on one
    /// uniform; the rest (0.14 % of the draws at a mean of 10 000, 5 % at
    /// 10) by [`Draws::poisson_pd_rare`].
    #[inline(always)]
    fn poisson_by_pd(&mut self, mean: f64) -> f64 {
        let s = mean.sqrt();
        let g = mean + s * self.normal();
        // The squeeze's uniform, drawn whether or not the squeeze is
        // needed (a branch less to mispredict; unused, it changes nothing).
        let u = self.uniform();
        let rejected = if g >= 0.0 {
            let k = floor_of_nonnegative(g);
            let gap = mean - k;
            // Step I, immediate acceptance if k ≥ ⌊μ − 1.1484⌋, or step S,
            // squeeze acceptance if 6μ²u ≥ (μ − k)³: both in one comparison
            // (the differences of finite numbers have the sign of the
            // comparisons), without a branch to mispredict half the time.
            let immediately = k - floor_of_nonnegative(mean - 1.1484);
            let squeezed = 6.0 * mean * mean * u - gap * gap * gap;
            if (if immediately > squeezed {
                immediately
            } else {
                squeezed
            }) >= 0.0
            {
                return k;
            }
            Some((k, u))
        } else {
            None
        };
        let (k, draws) = self.clone().poisson_pd_rare(mean, s, rejected);
        *self = draws;
        k
    }

    /// PD's steps P, Q and E: the quotient acceptance of the `k` and the
    /// uniform `u` that the squeeze rejected (none if the normal sample was
    /// negative), then, on rejection, draws from the Laplace hat until one
    /// is accepted. The Poisson probabilities are exact
    /// ([`ln_poisson_probability`], not R's seven-digit series); those of
    /// the discretised normal are Ahrens and Dieter's Hermite expansion.
    #[cold]
    #[inline(never)]
    fn poisson_pd_rare(mut self, mean: f64, s: f64, rejected: Option<(f64, f64)>) -> (f64, Self) {
        // Step P.
        const ONE_OVER_SQRT_TAU: f64 = 0.398_942_280_401_432_7;
        let omega = ONE_OVER_SQRT_TAU / s;
        let b1 = 1.0 / (24.0 * mean);
        let b2 = 0.3 * b1 * b1;
        let c3 = b1 * b2 / 7.0;
        let c2 = b2 - 15.0 * c3;
        let c1 = b1 - 6.0 * b2 + 45.0 * c3;
        let c0 = 1.0 - b1 + 3.0 * b2 - 15.0 * c3;
        // The hat's scale: it majorises for every mean ≥ 10.
        let c = 0.1069 / mean;
        // Step F: ln p_k, and the exponent and factor of the discretised
        // normal's probability of k, `fy · exp(fx)`.
        let at = |k: f64| {
            let x = (k + 0.5 - mean) / s;
            let xx = x * x;
            let fy = omega * (((c3 * xx + c2) * xx + c1) * xx + c0);
            (ln_poisson_probability(mean, k), -0.5 * xx, fy)
        };
        // Step Q, quotient acceptance.
        if let Some((k, u)) = rejected {
            let (ln_p, fx, fy) = at(k);
            if fy - u * fy <= (ln_p - fx).exp() {
                return (k, self);
            }
        }
        loop {
            // Step E: t from the Laplace hat about 1.8 (below −0.6744,
            // p_k < f_k for every mean ≥ 10: nothing to draw there).
            let e = self.exponential();
            let u = 2.0 * self.uniform() - 1.0;
            let t = 1.8 + if u >= 0.0 { e } else { -e };
            if t > -0.6744 {
                let k = floor_of_nonnegative(mean + s * t);
                let (ln_p, fx, fy) = at(k);
                // Step H, hat acceptance.
                if c * u.abs() <= (ln_p + e).exp() - fy * (fx + e).exp() {
                    return (k, self);
                }
            }
        }
    }
}

/// `ln P(X = k)` for `X ~ Poisson(mean)`, an integral `k ≥ 0` and `mean >
/// 0`: below 10 directly, `k ln μ − μ − ln k!`; from 10 on about `k`,
/// `k ln(1 + (μ − k)/k) − (μ − k) − ½ ln 2πk − δ(k)` with Stirling's
/// correction `δ(k) = ln k! − (k ln k − k + ½ ln 2πk)` to five terms (error
/// below 1e-13), which keeps `k ln μ` and `μ` from cancelling at large
/// means.
fn ln_poisson_probability(mean: f64, k: f64) -> f64 {
    if k < 10.0 {
        return k * mean.ln() - mean - ln_factorial(k);
    }
    let gap = mean - k;
    let inv = 1.0 / k;
    let inv2 = inv * inv;
    let delta = inv
        * (1.0 / 12.0
            - inv2 * (1.0 / 360.0 - inv2 * (1.0 / 1260.0 - inv2 * (1.0 / 1680.0 - inv2 / 1188.0))));
    k * (gap / k).ln_1p() - gap - 0.5 * (std::f64::consts::TAU * k).ln() - delta
}

/// `ln k!` for an integral `k ≥ 0`: Stirling's series for `ln Γ(x)`, `x =
/// k + 1` raised to at least 7 by `Γ(x) = Γ(x + n) / (x (x + 1) ... (x + n
/// − 1))`, to five terms (error below 1e-12).
fn ln_factorial(k: f64) -> f64 {
    let mut x = k + 1.0;
    let mut raised = 1.0;
    while x < 7.0 {
        raised *= x;
        x += 1.0;
    }
    let inv = 1.0 / x;
    let inv2 = inv * inv;
    let series = inv
        * (1.0 / 12.0
            - inv2 * (1.0 / 360.0 - inv2 * (1.0 / 1260.0 - inv2 * (1.0 / 1680.0 - inv2 / 1188.0))));
    // ½ ln 2π.
    const HALF_LN_TAU: f64 = 0.918_938_533_204_672_7;
    let stirling = (x - 0.5) * x.ln() - x + HALF_LN_TAU + series;
    // From k = 6 on, nothing to divide by (and no logarithm to take).
    if raised > 1.0 {
        stirling - raised.ln()
    } else {
        stirling
    }
}

/// The uniform on [0, 1) of a 64-bit draw's top 53 bits.
#[inline]
fn unit_of(bits: u64) -> f64 {
    const ULP: f64 = 1.0 / (1u64 << 53) as f64;
    (bits >> 11) as f64 * ULP
}

/// SplitMix64's finaliser: a well-mixed 64-bit function of `z`, so that
/// nearby seeds, sizes and planes seed unrelated generators.
fn mix(z: u64) -> u64 {
    let z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    let z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 12-bit camera for the photon-transfer test: K = 0.25 DN/e⁻ and
    /// σ_d = 8 e⁻ (2 DN, so quantisation is 2 % of the dark variance); its
    /// converter is full at (4095 − 100) / 0.25 = 15 980 e⁻, before its
    /// 20 000 e⁻ well.
    fn transfer_model() -> SensorModel {
        SensorModel {
            quantum_efficiency: 0.5,
            system_gain_dn_per_e: 0.25,
            dark_noise_e: 8.0,
            saturation_e: 20_000.0,
            bits: 12,
            black_level_dn: 100,
            photons_per_s_at_white: 1e6,
            exposure_s: 0.01,
            line_time_s: 0.0,
            dsnu_e: 0.0,
            prnu: 0.0,
            hot_pixel_fraction: 0.0,
            vignetting: 1.0,
        }
    }

    fn flat(size: u32, v: f32) -> Vec<f32> {
        vec![v; (size * size) as usize]
    }

    fn mean_of(dn: &[u16]) -> f64 {
        dn.iter().map(|&y| f64::from(y)).sum::<f64>() / dn.len() as f64
    }

    /// EMVA's two-frame estimates of one scene: μ_y the mean of both
    /// frames, σ_y² half the variance of their difference (which cancels
    /// the fixed patterns): `Σ (y_A − y_B)² / 2N − (μ_A − μ_B)² / 2`.
    fn two_frames(sensor: &mut Sensor, scene: &[f32], size: u32) -> (f64, f64) {
        let a = sensor.expose_to_dn(scene, size, size).expect("square");
        let b = sensor.expose_to_dn(scene, size, size).expect("square");
        let (mean_a, mean_b) = (mean_of(&a), mean_of(&b));
        let squares: f64 = a
            .iter()
            .zip(&b)
            .map(|(&a, &b)| (f64::from(a) - f64::from(b)).powi(2))
            .sum();
        let variance = squares / (2.0 * a.len() as f64) - 0.5 * (mean_a - mean_b).powi(2);
        (0.5 * (mean_a + mean_b), variance)
    }

    /// The photon-transfer measurement of K and σ_d on a flat patch at
    /// v = 0.5: two frames at each of 24 exposures, from dark to past the
    /// top of the digital range; K the slope of σ_y² − σ_y.dark² against
    /// μ_y − μ_y.dark through the origin over the points up to 70 % of
    /// saturation (the point of largest variance), σ_d from the dark
    /// variance. Each fitted point is also checked against the model's
    /// mean and variance.
    fn photon_transfer(model: &SensorModel) -> (f64, f64) {
        const SIZE: u32 = 256;
        let mut sensor = Sensor::new(model.clone(), 1288).expect("valid");
        let (dark_mean, dark_variance) = two_frames(&mut sensor, &flat(SIZE, 0.0), SIZE);
        assert!(
            (dark_mean - model.mean_dn(0.0)).abs() < 0.1,
            "dark mean {dark_mean} vs {}",
            model.mean_dn(0.0)
        );
        let scene = flat(SIZE, 0.5);
        let full_e = f64::from(model.max_dn() - model.black_level_dn) / model.system_gain_dn_per_e;
        let full_s = full_e / (model.quantum_efficiency * model.photons_per_s_at_white * 0.5);
        let points: Vec<(f64, f64, f64)> = (1..=24)
            .map(|step| {
                let exposure_s = full_s * f64::from(step) / 20.0;
                sensor.set_exposure_s(exposure_s).expect("short");
                let (mean, variance) = two_frames(&mut sensor, &scene, SIZE);
                (exposure_s, mean, variance)
            })
            .collect();
        let saturation_mean = points
            .iter()
            .max_by(|a, b| a.2.total_cmp(&b.2))
            .expect("points")
            .1;
        let limit = 0.7 * (saturation_mean - dark_mean);
        let fitted: Vec<_> = points
            .iter()
            .filter(|point| point.1 - dark_mean <= limit)
            .collect();
        assert!(fitted.len() >= 10, "{} points below 70 %", fitted.len());
        for &&(exposure_s, mean, variance) in &fitted {
            let at = SensorModel {
                exposure_s,
                ..model.clone()
            };
            assert!(
                (mean - at.mean_dn(0.5)).abs() < 0.005 * at.mean_dn(0.5),
                "t = {exposure_s} s: mean {mean} vs {}",
                at.mean_dn(0.5)
            );
            assert!(
                (variance / at.variance_dn(0.5) - 1.0).abs() < 0.05,
                "t = {exposure_s} s: variance {variance} vs {}",
                at.variance_dn(0.5)
            );
        }
        let (xy, xx) = fitted.iter().fold((0.0, 0.0), |(xy, xx), point| {
            let x = point.1 - dark_mean;
            (xy + x * (point.2 - dark_variance), xx + x * x)
        });
        let gain = xy / xx;
        (gain, (dark_variance - 1.0 / 12.0).sqrt() / gain)
    }

    fn assert_within_5_percent(name: &str, measured: f64, truth: f64) {
        assert!(
            (measured / truth - 1.0).abs() < 0.05,
            "{name}: measured {measured}, model {truth}"
        );
    }

    #[test]
    fn the_photon_transfer_method_recovers_the_gain_and_the_dark_noise() {
        let model = transfer_model();
        let (gain, dark_noise_e) = photon_transfer(&model);
        assert_within_5_percent("K", gain, model.system_gain_dn_per_e);
        assert_within_5_percent("σ_d", dark_noise_e, model.dark_noise_e);
    }

    #[test]
    fn a_frame_sought_again_has_the_same_noise() {
        let (width, height, stride) = (64u32, 48u32, 64 * 4 + 12);
        let image: Vec<u8> = (0..stride * height).map(|i| (i * 7 % 251) as u8).collect();
        let mut sensor = Sensor::new(SensorModel::default(), 7).unwrap();
        let expose = |sensor: &mut Sensor| {
            let mut bytes = image.clone();
            sensor
                .expose_rgba8(&mut bytes, width, height, stride)
                .unwrap();
            bytes
        };
        let (first, second) = (expose(&mut sensor), expose(&mut sensor));
        assert_ne!(first, second, "two frames, two draws of the noise");
        sensor.seek_frame(0);
        assert_eq!(expose(&mut sensor), first);
        assert_eq!(
            expose(&mut sensor),
            second,
            "counting on from the sought frame"
        );
    }

    #[test]
    fn a_window_of_a_frame_is_those_pixels_of_the_whole_frame() {
        let (width, height, stride) = (64u32, 48u32, 64 * 4 + 12);
        let image: Vec<u8> = (0..stride * height).map(|i| (i * 7 % 251) as u8).collect();
        // The fixed patterns too: they are per pixel already.
        let model = SensorModel {
            prnu: 0.02,
            dsnu_e: 3.0,
            hot_pixel_fraction: 0.01,
            vignetting: 0.8,
            ..SensorModel::default()
        };
        let mut sensor = Sensor::new(model, 11).unwrap();
        let mut whole = image.clone();
        sensor
            .expose_rgba8(&mut whole, width, height, stride)
            .unwrap();
        let window = PixelWindow {
            u0: 13,
            v0: 7,
            width: 20,
            height: 31,
        };
        let mut windowed = image.clone();
        sensor.seek_frame(0);
        sensor
            .expose_rgba8_in(&mut windowed, width, height, stride, window)
            .unwrap();
        let mut changed_outside = 0;
        for (i, ((windowed, whole), original)) in
            windowed.iter().zip(&whole).zip(&image).enumerate()
        {
            let (row, byte) = (i as u32 / stride, i as u32 % stride);
            let column = byte / 4;
            let inside = (window.v0..window.v0 + window.height).contains(&row)
                && (window.u0..window.u0 + window.width).contains(&column)
                && byte < 4 * width;
            if inside {
                assert_eq!(windowed, whole, "row {row}, byte {byte}");
            } else {
                assert_eq!(windowed, original, "row {row}, byte {byte} is outside");
                changed_outside += usize::from(whole != original);
            }
        }
        assert!(
            changed_outside > 1000,
            "the whole frame's noise is elsewhere too"
        );
        // A window reaching past the image is clamped to it.
        let mut clamped = image.clone();
        sensor.seek_frame(0);
        let past = PixelWindow {
            u0: 50,
            v0: 40,
            width: 100,
            height: 100,
        };
        sensor
            .expose_rgba8_in(&mut clamped, width, height, stride, past)
            .unwrap();
        let last_row = (height - 1) * stride;
        assert_eq!(
            clamped[(last_row + 4 * 50) as usize..(last_row + 4 * width) as usize],
            whole[(last_row + 4 * 50) as usize..(last_row + 4 * width) as usize]
        );
        assert_eq!(
            clamped[..(40 * stride) as usize],
            image[..(40 * stride) as usize]
        );
    }

    #[test]
    fn the_two_frame_method_cancels_prnu_and_dsnu() {
        let model = SensorModel {
            prnu: 0.01,
            dsnu_e: 10.0,
            ..transfer_model()
        };
        let (gain, dark_noise_e) = photon_transfer(&model);
        assert_within_5_percent("K", gain, model.system_gain_dn_per_e);
        assert_within_5_percent("σ_d", dark_noise_e, model.dark_noise_e);
    }

    /// `ln P(X = k)` for X ~ Poisson(mean).
    fn ln_poisson(mean: f64, k: f64) -> f64 {
        k * mean.ln() - mean - ln_factorial(k)
    }

    #[test]
    fn ln_factorial_is_the_sum_of_logarithms() {
        let mut sum = 0.0;
        for k in 0..=2000u32 {
            if k > 0 {
                sum += f64::from(k).ln();
            }
            let value = ln_factorial(f64::from(k));
            assert!(
                (value - sum).abs() <= 1e-11 * sum.max(1.0),
                "ln {k}! = {sum}, got {value}"
            );
        }
    }

    #[test]
    fn poisson_draws_have_the_mean_and_the_variance_of_their_mean() {
        const N: usize = 400_000;
        let mut draws = Draws::new(27);
        // Both sides of the switch to PD at 10, and of 30; the default
        // white (9100 e⁻); a flood.
        for mean in [
            0.5, 5.0, 9.5, 10.0, 10.5, 14.3, 29.0, 31.0, 100.0, 1000.0, 9100.0, 1e5, 1e9,
        ] {
            let (mut sum, mut squares) = (0.0, 0.0);
            for _ in 0..N {
                let k = draws.poisson(mean);
                assert!(k >= 0.0 && k.fract() == 0.0, "mean {mean}: drew {k}");
                let deviation = k - mean;
                sum += deviation;
                squares += deviation * deviation;
            }
            let n = N as f64;
            let sample_mean = mean + sum / n;
            let sample_variance = (squares - sum * sum / n) / (n - 1.0);
            // Six standard errors: of the mean, sqrt(μ/N); of the
            // variance, sqrt((μ4 − σ⁴)/N) = sqrt((μ + 2μ²)/N).
            let mean_tolerance = 6.0 * (mean / n).sqrt();
            let variance_tolerance = 6.0 * ((mean + 2.0 * mean * mean) / n).sqrt();
            assert!(
                (sample_mean - mean).abs() < mean_tolerance,
                "mean {mean}: sample mean {sample_mean}"
            );
            assert!(
                (sample_variance - mean).abs() < variance_tolerance,
                "mean {mean}: sample variance {sample_variance}"
            );
        }
    }

    #[test]
    fn poisson_draws_follow_the_poisson_distribution() {
        // Pearson's χ² over bins of `width` values from μ − 4σ to μ + 4σ
        // plus the two tails, against df + 8 sqrt(2 df) (far beyond any
        // fluctuation: the seed is fixed, the test cannot flake).
        const N: usize = 400_000;
        let mut draws = Draws::new(1993);
        for (mean, width) in [
            (5.0, 1.0),
            (10.0, 1.0),
            (10.5, 1.0),
            (14.3, 1.0),
            (31.0, 1.0),
            (100.0, 1.0),
            (1000.0, 4.0),
            (9100.0, 10.0),
            (1e5, 40.0),
            (1e9, 4000.0),
        ] {
            let sigma = f64::sqrt(mean);
            let low = (mean - 4.0 * sigma).floor().max(0.0);
            let bins = (8.0 * sigma / width).ceil();
            let high = low + bins * width;
            let bin_of = |k: f64| {
                if k < low {
                    0
                } else if k >= high {
                    bins as usize + 1
                } else {
                    ((k - low) / width) as usize + 1
                }
            };
            let mut probability = vec![0.0; bins as usize + 2];
            // From 12 σ below the mean: the mass further down is below 1e-32.
            let mut k = (mean - 12.0 * sigma).floor().max(0.0);
            while k < high {
                probability[bin_of(k)] += ln_poisson(mean, k).exp();
                k += 1.0;
            }
            let inside: f64 = probability.iter().sum();
            probability[bins as usize + 1] = 1.0 - inside;
            let mut observed = vec![0.0; bins as usize + 2];
            for _ in 0..N {
                observed[bin_of(draws.poisson(mean))] += 1.0;
            }
            let (mut chi2, mut df) = (0.0, -1.0);
            for (p, o) in probability.iter().zip(&observed) {
                let expected = p * N as f64;
                if expected > 0.0 {
                    chi2 += (o - expected).powi(2) / expected;
                    df += 1.0;
                } else {
                    assert_eq!(*o, 0.0, "mean {mean}: draws where none can be");
                }
            }
            let limit = df + 8.0 * f64::sqrt(2.0 * df);
            assert!(chi2 < limit, "mean {mean}: χ² = {chi2} over {df} df");
        }
    }

    #[test]
    fn the_poisson_probabilities_of_pd_are_exact() {
        // Against the sum of logarithms, where cancellation costs nothing;
        // on both sides of the switch at k = 10.
        for mean in [10.0, 14.3, 100.0, 1000.0, 9100.0] {
            let mut ln_k_factorial = 0.0;
            for k in 0..=3 * (mean as u32) {
                if k > 0 {
                    ln_k_factorial += f64::from(k).ln();
                }
                let k = f64::from(k);
                let direct = k * f64::ln(mean) - mean - ln_k_factorial;
                let value = ln_poisson_probability(mean, k);
                assert!(
                    (value - direct).abs() <= 1e-9 * direct.abs().max(1.0),
                    "mean {mean}, k {k}: {value} vs {direct}"
                );
            }
        }
        // At a large mean, about the mode: the probabilities sum to one.
        let mean: f64 = 1e9;
        let sigma = mean.sqrt();
        let mut total = 0.0;
        let mut k = floor_of_nonnegative(mean - 10.0 * sigma);
        while k <= mean + 10.0 * sigma {
            total += ln_poisson_probability(mean, k).exp();
            k += 1.0;
        }
        assert!((total - 1.0).abs() < 1e-9, "{total}");
    }

    #[test]
    fn floor_of_nonnegative_is_floor() {
        let mut draws = Draws::new(52);
        let mut values = vec![
            0.0,
            0.5,
            1.0,
            1.5,
            2.5,
            1e12,
            1e12 + 0.5,
            2f64.powi(51) + 0.5,
        ];
        for i in 0..10_000 {
            let scale = 10f64.powi(i % 16);
            values.push(draws.uniform() * scale);
            let integer = f64::from(i) * scale.min(1e6);
            values.extend([integer, integer + 0.5, integer - integer * f64::EPSILON]);
        }
        for x in values
            .into_iter()
            .filter(|&x| (0.0..2f64.powi(52)).contains(&x))
        {
            assert_eq!(floor_of_nonnegative(x), x.floor(), "{x}");
        }
    }

    #[test]
    fn the_ziggurat_closes_at_the_top() {
        // The top layer, from x_127 to 0 under f = 1, has every layer's
        // area: Marsaglia and Tsang's r and area are consistent (to 1e-9,
        // what their 13 digits carry through 127 layers).
        let ziggurat = Ziggurat::new();
        let top = ziggurat.x[ZIGGURAT_LAYERS - 1];
        let area = top * (1.0 - (-0.5 * top * top).exp());
        assert!((area / ZIGGURAT_AREA - 1.0).abs() < 1e-8, "{area}");
        assert!(ziggurat.x.windows(2).all(|pair| pair[1] < pair[0]));
        // The integer thresholds are the real ones, to the step of u.
        for layer in 0..ZIGGURAT_LAYERS {
            let steps = ziggurat.inner[layer] / ZIGGURAT_STEP;
            let threshold = ziggurat.inner_steps[layer] as f64;
            assert!(
                threshold - 1.0 < steps && steps <= threshold,
                "layer {layer}"
            );
            assert_eq!(
                ziggurat.x_per_step[layer] / ZIGGURAT_STEP,
                ziggurat.x[layer]
            );
        }
    }

    #[test]
    fn normal_draws_follow_the_normal_distribution() {
        // Pearson's χ² over bins of 0.25 from −4 to 4 plus the tails
        // (through the ziggurat's layers, wedges and tail beyond 3.44),
        // the bins' probabilities by Simpson's rule; and the moments.
        const N: usize = 1_000_000;
        let density = |x: f64| (-0.5 * x * x).exp() / std::f64::consts::TAU.sqrt();
        let simpson = |a: f64, b: f64| {
            let h = (b - a) / 64.0;
            (0..=64)
                .map(|i| {
                    let weight = if i == 0 || i == 64 {
                        1.0
                    } else if i % 2 == 1 {
                        4.0
                    } else {
                        2.0
                    };
                    weight * density(a + h * f64::from(i))
                })
                .sum::<f64>()
                * h
                / 3.0
        };
        let mut probability: Vec<f64> = (0..32)
            .map(|bin| simpson(-4.0 + 0.25 * f64::from(bin), -3.75 + 0.25 * f64::from(bin)))
            .collect();
        let tail = 0.5 * (1.0 - probability.iter().sum::<f64>());
        probability.insert(0, tail);
        probability.push(tail);
        let mut observed = vec![0.0; probability.len()];
        let mut draws = Draws::new(2000);
        let (mut sum, mut squares, mut fourths) = (0.0, 0.0, 0.0);
        for _ in 0..N {
            let z = draws.normal();
            sum += z;
            squares += z * z;
            fourths += z.powi(4);
            let bin = if z < -4.0 {
                0
            } else if z >= 4.0 {
                33
            } else {
                ((z + 4.0) / 0.25) as usize + 1
            };
            observed[bin] += 1.0;
        }
        let n = N as f64;
        assert!((sum / n).abs() < 6.0 / n.sqrt(), "mean {}", sum / n);
        assert!(
            (squares / n - 1.0).abs() < 6.0 * (2.0 / n).sqrt(),
            "variance {}",
            squares / n
        );
        assert!(
            (fourths / n - 3.0).abs() < 6.0 * (96.0 / n).sqrt(),
            "fourth moment {}",
            fourths / n
        );
        let chi2: f64 = probability
            .iter()
            .zip(&observed)
            .map(|(p, o)| (o - p * n).powi(2) / (p * n))
            .sum();
        let df = (probability.len() - 1) as f64;
        assert!(
            chi2 < df + 8.0 * (2.0 * df).sqrt(),
            "χ² = {chi2} over {df} df"
        );
    }

    #[test]
    fn poisson_of_nothing_or_nonsense_is_zero_and_of_a_flood_is_finite() {
        let mut draws = Draws::new(0);
        for mean in [0.0, -3.0, f64::NAN] {
            assert_eq!(draws.poisson(mean), 0.0);
        }
        let flood = draws.poisson(f64::INFINITY);
        assert!(flood.is_finite() && flood > 0.9 * MAX_POISSON_MEAN);
    }

    /// A 64 x 48 RGBA8 gradient with alpha 77 and 16 bytes of padding a
    /// row (0xAB), the last row unpadded.
    fn gradient() -> (Vec<u8>, u32, u32, u32) {
        let (width, height, stride) = (64u32, 48u32, 64 * 4 + 16);
        let mut bytes = vec![0xAB; (stride * (height - 1) + 4 * width) as usize];
        for v in 0..height {
            for u in 0..width {
                let at = (v * stride + 4 * u) as usize;
                bytes[at..at + 4].copy_from_slice(&[(4 * u) as u8, (5 * v) as u8, 200, 77]);
            }
        }
        (bytes, width, height, stride)
    }

    #[test]
    fn a_seed_gives_the_same_frames_and_another_seed_others() {
        let (image, width, height, stride) = gradient();
        let frames = |seed| {
            let mut sensor = Sensor::new(SensorModel::default(), seed).expect("valid");
            (0..3)
                .map(|_| {
                    let mut bytes = image.clone();
                    sensor
                        .expose_rgba8(&mut bytes, width, height, stride)
                        .expect("fits");
                    bytes
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(frames(7), frames(7));
        assert_ne!(frames(7), frames(8));
        let frames = frames(7);
        assert_ne!(frames[0], frames[1], "temporal noise changes every frame");
    }

    #[test]
    fn the_frames_are_the_same_on_any_number_of_threads() {
        let (image, width, height, stride) = gradient();
        let scene: Vec<f32> = (0..width * height)
            .map(|i| (i % 97) as f32 / 50.0)
            .collect();
        let frames = |threads| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("a pool");
            pool.install(|| {
                let model = SensorModel {
                    hot_pixel_fraction: 0.01,
                    vignetting: 0.5,
                    ..SensorModel::default()
                };
                let mut sensor = Sensor::new(model, 4).expect("valid");
                let mut frames = Vec::new();
                for _ in 0..3 {
                    let mut bytes = image.clone();
                    sensor
                        .expose_rgba8(&mut bytes, width, height, stride)
                        .expect("fits");
                    let dn = sensor.expose_to_dn(&scene, width, height).expect("sized");
                    frames.push((bytes, dn));
                }
                frames
            })
        };
        let one = frames(1);
        assert_eq!(one, frames(3));
        assert_eq!(one, frames(8));
    }

    #[test]
    fn every_row_has_noise_of_its_own() {
        let (width, height) = (32, 64);
        let mut sensor = Sensor::new(SensorModel::default(), 3).expect("valid");
        let dn = sensor
            .expose_to_dn(&vec![0.5; width * height], width as u32, height as u32)
            .expect("sized");
        let mut rows: Vec<&[u16]> = dn.chunks(width).collect();
        rows.sort();
        rows.dedup();
        assert_eq!(rows.len(), height, "rows repeat");
    }

    #[test]
    fn the_display_table_is_the_display_of_every_dn() {
        let deep = SensorModel {
            bits: 16,
            black_level_dn: 1000,
            system_gain_dn_per_e: 3.0,
            ..SensorModel::default()
        };
        for model in [SensorModel::default(), deep] {
            let table = DisplayTable::of(&model);
            for dn in 0..=u16::MAX {
                assert_eq!(table.0[usize::from(dn)], model.display_byte(dn), "{dn}");
            }
        }
    }

    #[test]
    fn the_fixed_pattern_depends_on_the_seed_and_the_size_alone() {
        let model = SensorModel {
            hot_pixel_fraction: 0.001,
            vignetting: 0.6,
            ..SensorModel::default()
        };
        let (image, width, height, stride) = gradient();
        let mut used = Sensor::new(model.clone(), 7).expect("valid");
        for _ in 0..5 {
            let mut bytes = image.clone();
            used.expose_rgba8(&mut bytes, width, height, stride)
                .expect("fits");
        }
        used.expose_to_dn(&flat(32, 0.5), 32, 32).expect("square");
        used.set_exposure_s(0.02).expect("short");
        used.expose_to_dn(&vec![0.5; (width * height) as usize], width, height)
            .expect("sized");
        let mut fresh = Sensor::new(model, 7).expect("valid");
        fresh.keep_pattern_for(width, height);
        assert!(fresh.pattern.as_ref().is_some_and(|p| p.planes.is_some()));
        assert_eq!(used.pattern, fresh.pattern);
        let planes = fresh.pattern.and_then(|p| p.planes).expect("a pattern");
        assert_ne!(
            planes[0], planes[1],
            "R, G and B have patterns of their own"
        );
    }

    #[test]
    fn vignetting_falls_from_one_at_the_centre_to_its_value_at_the_corners() {
        let model = SensorModel {
            prnu: 0.0,
            dsnu_e: 0.0,
            vignetting: 0.25,
            ..SensorModel::default()
        };
        let pattern = FixedPattern::build(&model, 3, 65, 33);
        let plane = &pattern.planes.expect("vignetting is a pattern")[0];
        let response = |u: usize, v: usize| f64::from(plane[v * 65 + u].response);
        assert!((response(32, 16) - 1.0).abs() < 1e-6);
        for (u, v) in [(0, 0), (64, 0), (0, 32), (64, 32)] {
            assert!((response(u, v) - 0.25).abs() < 1e-6, "corner ({u}, {v})");
        }
        for step in 0..32 {
            assert!(response(32 + step + 1, 16) < response(32 + step, 16));
        }
    }

    #[test]
    fn hot_pixels_are_the_given_fraction_at_half_the_well() {
        let model = SensorModel {
            hot_pixel_fraction: 0.01,
            ..SensorModel::default()
        };
        let mut sensor = Sensor::new(model.clone(), 5).expect("valid");
        let dark = sensor
            .expose_to_dn(&flat(256, 0.0), 256, 256)
            .expect("square");
        let hot_dn = f64::from(model.black_level_dn)
            + model.system_gain_dn_per_e * HOT_PIXEL_DARK_FRACTION * model.saturation_e;
        let hot = dark
            .iter()
            .filter(|&&y| (f64::from(y) - hot_dn).abs() < 10.0)
            .count();
        // 655 expected; the binomial's standard deviation is 25.
        assert!((500..=810).contains(&hot), "{hot} hot pixels");
        let cold = dark.iter().filter(|&&y| f64::from(y) < 100.0).count();
        assert_eq!(hot + cold, dark.len());
    }

    #[test]
    fn a_dark_frame_averages_the_black_level() {
        let model = SensorModel::default();
        let mut sensor = Sensor::new(model.clone(), 11).expect("valid");
        let dark = sensor
            .expose_to_dn(&flat(256, 0.0), 256, 256)
            .expect("square");
        let mean = mean_of(&dark);
        assert!(
            (mean - f64::from(model.black_level_dn)).abs() < 0.05,
            "{mean}"
        );
        assert_eq!(model.mean_dn(0.0), f64::from(model.black_level_dn));
    }

    #[test]
    fn a_saturated_pixel_reads_the_top_of_the_range_and_never_overflows() {
        // The default converter is full before its well.
        let long = SensorModel {
            exposure_s: MAX_EXPOSURE_S,
            ..SensorModel::default()
        };
        let mut sensor = Sensor::new(long.clone(), 1).expect("valid");
        let white = sensor.expose_to_dn(&flat(64, 1.0), 64, 64).expect("square");
        assert!(white.iter().all(|&y| u32::from(y) == long.max_dn()));
        assert_eq!(long.display_byte(4095), 255);
        // Brighter than white, at an absurd gain and 16 bits: clipped, not
        // wrapped.
        let steep = SensorModel {
            bits: 16,
            system_gain_dn_per_e: 1000.0,
            black_level_dn: 0,
            ..long.clone()
        };
        let mut sensor = Sensor::new(steep, 1).expect("valid");
        let scene = [1.0, 1e30, f32::INFINITY, f32::NAN, -1.0, 0.0];
        let dn = sensor.expose_to_dn(&scene, 6, 1).expect("sized");
        assert_eq!(&dn[..3], &[u16::MAX; 3]);
        // NaN, negative and 0 are dark: the dark noise around 0 DN, clipped
        // below at 0.
        assert!(dn[3..].iter().all(|&y| y < 20_000), "{dn:?}");
        // A well that fills before the converter: saturated pixels read
        // the well's DN (with the read-out's noise).
        let shallow = SensorModel {
            system_gain_dn_per_e: 0.2,
            ..long
        };
        let well_dn = f64::from(shallow.black_level_dn) + 0.2 * shallow.saturation_e;
        assert_eq!(shallow.saturation_dn(), well_dn);
        let mut sensor = Sensor::new(shallow, 1).expect("valid");
        let white = sensor.expose_to_dn(&flat(64, 1.0), 64, 64).expect("square");
        assert!(
            (mean_of(&white) - well_dn).abs() < 0.1,
            "{}",
            mean_of(&white)
        );
        assert!(white.iter().all(|&y| (f64::from(y) - well_dn).abs() <= 5.0));
    }

    #[test]
    fn the_default_white_is_bright_and_below_saturation() {
        let model = SensorModel::default();
        assert!(model.validate().is_ok());
        let white = model.mean_dn(1.0);
        let top = model.saturation_dn();
        assert!(white > 0.85 * top && white + 5.0 * model.variance_dn(1.0).sqrt() < top);
        // A white and a black pixel a row, 256 rows: the white bytes
        // average the display of the mean white DN (their standard error
        // is 0.17).
        let mut bytes = [[255u8, 255, 255, 255], [0, 0, 0, 255]]
            .repeat(256)
            .concat();
        let mut sensor = Sensor::new(model.clone(), 2).expect("valid");
        sensor.expose_rgba8(&mut bytes, 2, 256, 8).expect("fits");
        let black = f64::from(model.black_level_dn);
        let expected = 255.0 * (white - black) / (top - black);
        for channel in 0..3 {
            let mean = bytes[channel..]
                .iter()
                .step_by(8)
                .map(|&byte| f64::from(byte))
                .sum::<f64>()
                / 256.0;
            assert!((mean - expected).abs() < 1.0, "white {mean} vs {expected}");
        }
        assert!(
            bytes
                .chunks(4)
                .skip(1)
                .step_by(2)
                .all(|pixel| pixel == [0, 0, 0, 255]),
            "black stays black"
        );
    }

    #[test]
    fn expose_rgba8_leaves_alpha_and_padding_alone() {
        let (image, width, height, stride) = gradient();
        let mut bytes = image.clone();
        let mut sensor = Sensor::new(SensorModel::default(), 9).expect("valid");
        sensor
            .expose_rgba8(&mut bytes, width, height, stride)
            .expect("fits");
        for (at, (&after, &before)) in bytes.iter().zip(&image).enumerate() {
            let in_row = at % stride as usize;
            let untouched = in_row >= 4 * width as usize || in_row % 4 == 3;
            if untouched {
                assert_eq!(after, before, "byte {at}");
            }
        }
        assert_ne!(bytes, image);
    }

    #[test]
    fn a_badly_sized_image_is_rejected_and_left_alone() {
        let mut sensor = Sensor::new(SensorModel::default(), 9).expect("valid");
        let mut bytes = vec![10; 4 * 4 * 4];
        let before = bytes.clone();
        assert!(matches!(
            sensor.expose_rgba8(&mut bytes, 4, 4, 12),
            Err(SensorError::RowsTooClose { .. })
        ));
        let error = sensor
            .expose_rgba8(&mut bytes, 4, 5, 16)
            .expect_err("short");
        assert!(matches!(
            error,
            SensorError::BufferTooShort {
                needed_bytes: 80,
                len_bytes: 64,
                ..
            }
        ));
        assert_eq!(bytes, before);
        assert!(sensor.expose_rgba8(&mut bytes, 0, 4, 0).is_ok());
        assert!(matches!(
            sensor.expose_to_dn(&[0.5; 5], 2, 3),
            Err(SensorError::IrradianceSize { len: 5, .. })
        ));
        assert_eq!(sensor.expose_to_dn(&[], 0, 3), Ok(Vec::new()));
    }

    #[test]
    fn every_unphysical_value_is_rejected_by_its_key() {
        type Edit = fn(&mut SensorModel);
        let cases: [(&str, Edit); 29] = [
            ("sensor.quantum_efficiency", |m| m.quantum_efficiency = -0.1),
            ("sensor.quantum_efficiency", |m| m.quantum_efficiency = 1.1),
            ("sensor.quantum_efficiency", |m| {
                m.quantum_efficiency = f64::NAN
            }),
            ("sensor.system_gain_dn_per_e", |m| {
                m.system_gain_dn_per_e = 0.0
            }),
            ("sensor.system_gain_dn_per_e", |m| {
                m.system_gain_dn_per_e = f64::INFINITY
            }),
            ("sensor.dark_noise_e", |m| m.dark_noise_e = -1.0),
            ("sensor.dark_noise_e", |m| m.dark_noise_e = f64::NAN),
            ("sensor.saturation_e", |m| m.saturation_e = 0.0),
            ("sensor.saturation_e", |m| m.saturation_e = 1e10),
            ("sensor.bits", |m| m.bits = 0),
            ("sensor.bits", |m| m.bits = 17),
            ("sensor.black_level_dn", |m| m.black_level_dn = 4095),
            ("sensor.black_level_dn", |m| {
                m.bits = 8;
                m.black_level_dn = 300;
            }),
            ("sensor.photons_per_s_at_white", |m| {
                m.photons_per_s_at_white = 0.0
            }),
            ("sensor.photons_per_s_at_white", |m| {
                m.photons_per_s_at_white = f64::NAN
            }),
            ("sensor.exposure_s", |m| m.exposure_s = 0.0),
            ("sensor.exposure_s", |m| m.exposure_s = 10.5),
            ("sensor.exposure_s", |m| m.exposure_s = f64::INFINITY),
            ("sensor.line_time_s", |m| m.line_time_s = -1e-6),
            ("sensor.line_time_s", |m| m.line_time_s = 0.002),
            ("sensor.line_time_s", |m| m.line_time_s = f64::NAN),
            ("sensor.dsnu_e", |m| m.dsnu_e = -0.5),
            ("sensor.prnu", |m| m.prnu = -0.01),
            ("sensor.prnu", |m| m.prnu = 1.5),
            ("sensor.hot_pixel_fraction", |m| m.hot_pixel_fraction = 2.0),
            ("sensor.hot_pixel_fraction", |m| {
                m.hot_pixel_fraction = f64::NAN
            }),
            ("sensor.vignetting", |m| m.vignetting = 0.0),
            ("sensor.vignetting", |m| m.vignetting = 1.01),
            ("sensor.vignetting", |m| m.vignetting = f64::NEG_INFINITY),
        ];
        for (key, edit) in cases {
            let mut model = SensorModel::default();
            edit(&mut model);
            let message = model.validate().expect_err(key).to_string();
            assert!(message.starts_with(key), "{key}: {message}");
            assert!(Sensor::new(model, 0).is_err());
        }
        let mut sensor = Sensor::new(SensorModel::default(), 0).expect("valid");
        let message = sensor.set_exposure_s(11.0).expect_err("long").to_string();
        assert!(message.starts_with("sensor.exposure_s = 11"), "{message}");
        assert_eq!(sensor.model().exposure_s, SensorModel::default().exposure_s);
    }

    #[test]
    fn a_model_reads_from_toml_with_defaults_and_rejects_unknown_keys() {
        let model: SensorModel = toml::from_str("exposure_s = 0.02\nbits = 10").expect("valid");
        assert_eq!(
            model,
            SensorModel {
                exposure_s: 0.02,
                bits: 10,
                ..SensorModel::default()
            }
        );
        assert!(toml::from_str::<SensorModel>("exposure = 0.02").is_err());
    }
}
