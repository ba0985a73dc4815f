//! The library used directly: load a scenario, step the cell one camera
//! period at a time, read the rendered frames and the features detected in
//! them, and command the arm yourself.
//!
//! Every camera period it renders the three cameras, detects the gripper
//! and target markers in the two stereo frames, and runs the scenario's
//! law and the resolution on them (the same stages `servocell run` runs),
//! printing what was seen; the last frame of each camera is saved as PNG.
//!
//! ```sh
//! cargo run --release --example step_cell [OUT_DIR]
//! ```

use std::error::Error;
use std::path::PathBuf;
use std::sync::Arc;

use servocell::render::{Renderer, save_png_atomic};
use servocell::runtime::{Loop, StereoPerception, Timings};
use servocell::scenario::Scenario;

fn main() -> Result<(), Box<dyn Error>> {
    let out = std::env::args()
        .nth(1)
        .map_or_else(|| PathBuf::from("out/example-step-cell"), PathBuf::from);
    std::fs::create_dir_all(&out)?;
    // The built-in default scenario (assets/default.toml spells it out).
    let scenario = Scenario::default();
    let cell = scenario.cell(None)?;
    let mut looped = Loop::build(scenario.clone(), cell.clone(), Arc::new(Renderer::new()?))?;
    // A perception of our own next to the task's: it reads the same frames.
    let names = looped.camera_names().to_vec();
    let stereo = [
        names
            .iter()
            .position(|n| n == "stereo_left")
            .expect("a left camera"),
        names
            .iter()
            .position(|n| n == "stereo_right")
            .expect("a right camera"),
    ];
    // The markers the stereo task names (stereo.tool_marker,
    // stereo.target_marker), balls or tags.
    let mut perception = StereoPerception::of_cell(&cell, stereo)?;
    let period_s = 1.0 / scenario.runtime.camera_hz;
    let mut timings = Timings::default();
    let mut last = None;
    for _ in 0..45 {
        let capture = looped.capture()?;
        let seen = perception
            .perceive(&capture)?
            .expect("a whole capture is always perceived");
        let now = looped.state();
        let output = looped.cycle(&capture, &now, &mut timings)?;
        if let Some(command) = &output.command {
            looped.command_velocities(command.velocities.as_slice());
        }
        let error = looped.true_error(&now.world_from_link);
        println!(
            "t {:5.3} s  gripper θ {:?}  target θ_d {:?}  {}  TRUE error {:6.1} mm",
            now.t_s,
            seen.gripper
                .map(|g| [g.x, g.y, g.z, g.w].map(|x| x.round())),
            seen.target.map(|g| [g.x, g.y, g.z, g.w].map(|x| x.round())),
            output.status.name(),
            error.position_m * 1e3,
        );
        looped.step_for(period_s);
        last = Some(capture);
    }
    let capture = last.expect("at least one frame");
    for (name, frame) in names.iter().zip(&capture.frames) {
        let path = out.join(format!("{name}.png"));
        save_png_atomic(frame, &path)?;
        println!(
            "wrote {} ({}x{})",
            path.display(),
            frame.width(),
            frame.height()
        );
    }
    Ok(())
}
