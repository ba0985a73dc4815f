//! The faults a scenario injects between the cameras and perception:
//! dropped frame sets, a delay of k frames, pixel noise, and the schedule
//! of an occluding card held in front of one camera (the card itself is
//! drawn by the camera stage, so the occlusion is in the rendered pixels).
//!
//! Every random draw comes from generators seeded by `faults.seed` (the
//! scenario's seed when absent), so a scenario and seed give the same
//! faults in lockstep mode. [`FeatureNoise`] perturbs what perception
//! measured before the law sees it (the tasks apply it).

use std::collections::VecDeque;

use rand::{Rng, RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

use nalgebra::Vector2;

use super::Capture;
use crate::scenario::{FaultConfig, Scenario};

/// What happened to a captured frame set on its way to perception.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Delivery {
    /// Delivered (possibly an older one, when delayed).
    Delivered,
    /// Lost (`faults.drop_probability`).
    Dropped,
    /// Held back to build up the configured delay.
    Delaying,
}

impl Delivery {
    /// The status name in `log.csv` of a capture that perception did not
    /// get (`delivered` otherwise).
    pub fn name(self) -> &'static str {
        match self {
            Delivery::Delivered => "delivered",
            Delivery::Dropped => "frame_dropped",
            Delivery::Delaying => "delaying",
        }
    }
}

/// Applies a scenario's faults to the stream of captures.
#[derive(Clone, Debug)]
pub struct FaultInjector {
    config: FaultConfig,
    rng: Pcg64Mcg,
    delayed: VecDeque<Capture>,
}

impl FaultInjector {
    /// The injector of `config`, its draws seeded by `seed`.
    pub fn new(config: FaultConfig, seed: u64) -> Self {
        Self {
            config,
            rng: Pcg64Mcg::seed_from_u64(seed ^ 0x5eed_fa17),
            delayed: VecDeque::new(),
        }
    }

    /// Whether perception gets other pixels than were rendered for the
    /// capture it is handed (noise), or an older capture (delay): then a
    /// capture cannot be rendered in the windows perception asks for.
    pub fn alters_frames(&self) -> bool {
        self.config.pixel_noise_std > 0.0 || self.config.delay_frames > 0
    }

    /// The camera the card is in front of at time `t_s`, if any.
    pub fn occluded_camera(&self, t_s: f64) -> Option<&str> {
        self.config
            .occlusion_start_s
            .filter(|&start| t_s >= start && t_s < start + self.config.occlusion_duration_s)
            .map(|_| self.config.occlusion_camera.as_str())
    }

    /// Passes a capture through the faults: perhaps drops it, perhaps holds
    /// it back and hands over an older one, adds pixel noise to what is
    /// delivered.
    pub fn deliver(&mut self, capture: Capture) -> (Delivery, Option<Capture>) {
        if self.config.drop_probability > 0.0
            && self.rng.random::<f64>() < self.config.drop_probability
        {
            return (Delivery::Dropped, None);
        }
        self.delayed.push_back(capture);
        if self.delayed.len() <= self.config.delay_frames as usize {
            return (Delivery::Delaying, None);
        }
        let mut delivered = self.delayed.pop_front().expect("just pushed");
        if self.config.pixel_noise_std > 0.0 {
            for frame in &mut delivered.frames {
                add_noise(frame.data_mut(), self.config.pixel_noise_std, &mut self.rng);
            }
        }
        (Delivery::Delivered, Some(delivered))
    }
}

/// The seed of a scenario's fault draws: `faults.seed`, else `seed`.
pub fn fault_seed(scenario: &Scenario) -> u64 {
    scenario.faults.seed.unwrap_or(scenario.seed)
}

/// Zero-mean Gaussian noise of `faults.feature_noise_px` on every
/// coordinate of every measured feature, from a generator of its own (so
/// turning it on changes no other draw).
#[derive(Clone, Debug)]
pub struct FeatureNoise {
    std_px: f64,
    rng: Pcg64Mcg,
}

impl FeatureNoise {
    /// The scenario's feature noise.
    pub fn of(scenario: &Scenario) -> Self {
        Self {
            std_px: scenario.faults.feature_noise_px,
            rng: Pcg64Mcg::seed_from_u64(fault_seed(scenario) ^ 0xfea7_0e15),
        }
    }

    /// `pixel` with the noise added (unchanged, and no draw, when off).
    pub fn perturb(&mut self, pixel: Vector2<f64>) -> Vector2<f64> {
        if self.std_px <= 0.0 {
            return pixel;
        }
        // Box–Muller: two uniforms, two independent standard normals.
        let u1 = 1.0 - self.rng.random::<f64>();
        let u2 = self.rng.random::<f64>();
        let radius = (-2.0 * u1.ln()).sqrt() * self.std_px;
        let angle = std::f64::consts::TAU * u2;
        pixel + Vector2::new(radius * angle.cos(), radius * angle.sin())
    }
}

/// Adds zero-mean noise of standard deviation `std` grey levels to the R,
/// G and B bytes (alpha is left alone; row padding gets noise too, and
/// nothing reads it). The noise is the sum of four 16-bit uniforms
/// (Irwin–Hall), close to Gaussian at one 64-bit draw per channel.
fn add_noise(bytes: &mut [u8], std: f64, rng: &mut Pcg64Mcg) {
    // Sum of four U(0,1) has variance 4/12: scale to `std`.
    let scale = std / (4.0f64 / 12.0).sqrt() / 65536.0;
    for (index, byte) in bytes.iter_mut().enumerate() {
        if index % 4 == 3 {
            continue;
        }
        let draw = rng.next_u64();
        let sum =
            (draw & 0xffff) + ((draw >> 16) & 0xffff) + ((draw >> 32) & 0xffff) + (draw >> 48);
        let noise = (sum as f64 - 2.0 * 65536.0) * scale;
        *byte = (f64::from(*byte) + noise).round().clamp(0.0, 255.0) as u8;
    }
}
