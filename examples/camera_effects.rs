//! What a real camera adds to the rendered image, side by side: the wrist
//! camera of the default cell while the arm swings its base joint (the
//! camera pans at 2 rad/s), seen clean (no sensor), through the default
//! EMVA 1288 sensor at a 1 ms exposure and 10 times the gain (shot noise),
//! exposed for 30 ms (motion blur), and read through a rolling shutter of
//! 60 µs a row (a skewed image). Each panel is a run of its own from the
//! same start with the same command, so the arm is at the same place at
//! the capture; the exposures are matched in brightness.
//!
//! ```sh
//! cargo run --release --example camera_effects [OUT_DIR]
//! ```
//!
//! writes `OUT_DIR/camera-effects.png` (the README's figure) and each
//! panel's whole frame.
//!
//! A second figure, `OUT_DIR/light-and-tags.png`, is the wrist scenario's
//! start as the wrist camera sees it, three times: the clean cell (its 16
//! spheres under the default light), the light tilted 80° from overhead
//! towards +x (the benchmark's `light` axis at 80: a sphere is lit on one
//! side, so the blob detector's centroid is pulled towards the light),
//! and the object as four tag36h11 AprilTags (the `tags` axis at 5 cm).

use std::error::Error;
use std::path::PathBuf;
use std::sync::Arc;

use image::{RgbaImage, imageops};
use servocell::render::{Frame, Renderer, save_png_atomic};
use servocell::runtime::Loop;
use servocell::scenario::Scenario;
use servocell::scenario::scene::{CellScene, CellViews};

/// The base joint's commanded speed, rad/s, and how long it swings before
/// the capture, s.
const SWING_RAD_PER_S: f64 = 2.0;
const SWING_S: f64 = 0.4;
/// The crop of each frame's centre, px.
const CROP: (u32, u32) = (320, 240);
/// The camera shown: the wrist camera.
const CAMERA: usize = 2;

fn main() -> Result<(), Box<dyn Error>> {
    let out = std::env::args().nth(1).map_or_else(
        || PathBuf::from("out/example-camera-effects"),
        PathBuf::from,
    );
    std::fs::create_dir_all(&out)?;
    let renderer = Arc::new(Renderer::new()?);
    // The default sensor's white is 90 % of its range at 10 ms: the
    // photon rate scaled by 10 ms / exposure keeps it there.
    let matched = |exposure_s: f64| 1.4e6 * 0.01 / exposure_s;
    let panels = [
        ("clean", None),
        (
            "sensor-1ms-gain10",
            Some("exposure_s = 0.001, system_gain_dn_per_e = 4.0".to_owned()),
        ),
        (
            "blur-30ms",
            Some(format!(
                "exposure_s = 0.03, photons_per_s_at_white = {}",
                matched(0.03)
            )),
        ),
        (
            "rolling-60us",
            Some(format!(
                "exposure_s = 0.001, photons_per_s_at_white = {}, line_time_s = 6e-5",
                matched(0.001)
            )),
        ),
    ];
    let mut strip = RgbaImage::new(CROP.0 * panels.len() as u32, CROP.1);
    for (index, (name, sensor)) in panels.iter().enumerate() {
        let overrides: Vec<String> = sensor
            .iter()
            .map(|keys| format!("cameras.{CAMERA}.sensor={{ {keys} }}"))
            .collect();
        let scenario = Scenario::load_with_overrides(None, &overrides)?;
        let cell = scenario.cell(None)?;
        let mut looped = Loop::build(scenario, cell, renderer.clone())?;
        let mut command = vec![0.0; looped.cell().robot.dof()];
        command[0] = SWING_RAD_PER_S;
        looped.command_velocities(&command);
        looped.step_for(SWING_S);
        let capture = looped.capture()?;
        let frame = &capture.frames[CAMERA];
        save_png_atomic(frame, &out.join(format!("{name}.png")))?;
        place_centre(&mut strip, frame, index);
        println!(
            "{name}: the {} camera at t = {:.3} s, base joint at {:.2} rad/s",
            looped.camera_names()[CAMERA],
            capture.state.t_s,
            capture.state.q_dot[0]
        );
    }
    let path = out.join("camera-effects.png");
    save_png_atomic(&Frame::from_rgba_image(&strip), &path)?;
    println!("wrote {}", path.display());
    light_and_tags(&renderer, &out)
}

/// The light tilted from overhead towards +x, deg.
const SIDE_LIGHT_DEG: f64 = 80.0;

/// The second figure: the wrist camera at the wrist scenario's start,
/// clean, under side light, and on AprilTags.
fn light_and_tags(renderer: &Renderer, out: &std::path::Path) -> Result<(), Box<dyn Error>> {
    let tilt = SIDE_LIGHT_DEG.to_radians();
    let panels: [(&str, Vec<String>); 3] = [
        ("clean", vec![]),
        (
            "side-light-80deg",
            vec![format!(
                "lights.direction_to_light=[{}, 0.0, {}]",
                tilt.sin(),
                tilt.cos()
            )],
        ),
        (
            "tags-5cm",
            [
                "object.tags={ family = \"tag36h11\", size_m = 0.05 }",
                "object.markers=4",
                "object.min_separation_m=0.1",
                "eye_in_hand.reference_point=0",
            ]
            .map(str::to_owned)
            .to_vec(),
        ),
    ];
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/wrist.toml");
    let mut strip = RgbaImage::new(CROP.0 * panels.len() as u32, CROP.1);
    for (index, (name, overrides)) in panels.iter().enumerate() {
        let scenario = Scenario::load_with_overrides(Some(&path), overrides)?;
        let cell = scenario.cell(Some(&path))?;
        let wrist = cell
            .eye_in_hand
            .as_ref()
            .ok_or("the wrist scenario has a wrist camera")?
            .camera;
        let poses = cell
            .robot
            .forward_kinematics(&cell.initial_joints, &cell.world_from_base)?;
        let scene = CellScene::new(renderer, &scenario, &cell, &poses.world_from_link)?;
        let mut views = CellViews::new(renderer, &cell, &poses.world_from_link)?;
        renderer.render(&scene.scene, &mut views.views)?;
        let frame = views.views.frame(views.of(wrist));
        save_png_atomic(frame, &out.join(format!("{name}.png")))?;
        place_centre(&mut strip, frame, index);
        println!("{name}: the wrist camera at the wrist task's start");
    }
    let path = out.join("light-and-tags.png");
    save_png_atomic(&Frame::from_rgba_image(&strip), &path)?;
    println!("wrote {}", path.display());
    Ok(())
}

/// Puts the centre of `frame`, [`CROP`] px, at panel `index` of `strip`.
fn place_centre(strip: &mut RgbaImage, frame: &Frame, index: usize) {
    let image = frame.to_rgba_image();
    let (left, top) = ((image.width() - CROP.0) / 2, (image.height() - CROP.1) / 2);
    let crop = imageops::crop_imm(&image, left, top, CROP.0, CROP.1).to_image();
    imageops::replace(strip, &crop, i64::from(CROP.0) * index as i64, 0);
}
