//! A servo law written outside servocell, run through the full loop.
//!
//! The law triangulates the gripper marker and the target with the
//! BELIEVED stereo pair and moves the marker along the difference, u = k
//! (r̂_d − r̂): a proportional position law in the stereo task. It plugs
//! into the built-in stereo task through `servo::ServoLaw`; servocell's
//! own perception, physics, rendering and resolution do the rest, and the
//! run writes the usual output folder.
//!
//! ```sh
//! cargo run --release --example custom_law [OUT_DIR]
//! ```

use std::error::Error;
use std::path::{Path, PathBuf};

use servocell::prelude::*;

/// u = k (r̂_d − r̂), both points triangulated with the believed pair.
#[derive(Clone)]
struct TriangulatedProportional {
    /// k, s⁻¹.
    gain: f64,
}

impl ServoLaw for TriangulatedProportional {
    type Features = StereoFeatures;
    type Belief = StereoBelief;

    fn command(
        &mut self,
        features: &StereoFeatures,
        believed: &StereoBelief,
        _clock: LawClock,
    ) -> Result<LawCommand, LawHalt> {
        let untriangulable = || LawHalt::MissingFeature("the believed rays do not meet".into());
        let here = believed
            .rig
            .triangulate(&features.image)
            .ok_or_else(untriangulable)?;
        let goal = believed
            .rig
            .triangulate(&features.target)
            .ok_or_else(untriangulable)?;
        let error_in_world = goal - here;
        Ok(LawCommand::new(
            Twist::linear(error_in_world * self.gain),
            TwistFrame::WorldAtToolPoint,
            error_in_world.iter().copied().collect(),
        ))
    }

    // What `Loop::save` copies of the law, and how it is put back: a
    // `Clone` law copies itself.
    fn save(&self) -> Option<SavedState> {
        Some(SavedState::new(self.clone()))
    }

    fn restore(&mut self, saved: &SavedState) -> bool {
        saved.copy_into(self)
    }
}

fn main() -> Result<(), Box<dyn Error>> {
    let out = std::env::args()
        .nth(1)
        .map_or_else(|| PathBuf::from("out/example-custom-law"), PathBuf::from);
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/stereo.toml");
    // The shipped stereo scenario with both believed cameras rotated 6°
    // outward, and no PNG frames.
    let summary = Run::load(
        &file,
        &["stereo.error_angle_deg=6", "runtime.frame_stride=0"],
    )?
    .stereo_law(TriangulatedProportional { gain: 1.5 })
    .out(&out)
    .overwrite(true)
    .run()?;
    println!(
        "law {}: converged {} after {:.2} s simulated, final error {:.2} mm; outputs in {}",
        summary.law,
        summary.converged,
        summary.sim_time_s,
        summary.final_error_m * 1e3,
        out.display()
    );
    if !summary.converged {
        return Err(format!("the law did not converge ({})", summary.stop_reason).into());
    }
    Ok(())
}
