//! The faults a scenario injects between the cameras and perception:
//! dropped frame sets, a delay of k frames, pixel noise, and the schedule
//! of an occluding card held in front of one camera (the card itself is
//! drawn by the camera stage, so the occlusion is in the rendered pixels).
//!
//! Every random draw comes from one generator seeded by the scenario's
//! seed, so a scenario and seed give the same faults in lockstep mode.

use std::collections::VecDeque;

use rand::{Rng, RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

use super::Capture;
use crate::scenario::FaultConfig;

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
#[derive(Debug)]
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
