//! AprilTags in the wrist camera: the wrist scenario's object as four
//! tag36h11 tags, drawn at the start (rolled 30° and seen obliquely) and
//! at the goal, each frame read by the detector, its corners marked (red)
//! and compared with where the TRUE camera projects the tags' corners.
//!
//! ```sh
//! cargo run --release --example apriltags [OUT_DIR]
//! ```
//!
//! writes `OUT_DIR/apriltags.png` (the figure of the book's cameras
//! chapter) and prints the corner errors.

use std::error::Error;
use std::path::PathBuf;

use image::{Rgba, RgbaImage, imageops};
use servocell::image::RgbaView;
use servocell::render::{Frame, Renderer, save_png_atomic};
use servocell::scenario::Scenario;
use servocell::scenario::scene::{CellScene, CellViews};
use servocell::vision::{TagDetector, TagFamily};

/// The wrist scenario's object as four 5 cm tag36h11 tags.
const TAGS: [&str; 4] = [
    "object.tags={ family = \"tag36h11\", size_m = 0.05 }",
    "object.markers=4",
    "object.min_separation_m=0.1",
    "eye_in_hand.reference_point=0",
];
/// Half the side of a corner's mark, px.
const MARK_PX: i64 = 4;

fn main() -> Result<(), Box<dyn Error>> {
    let out = std::env::args()
        .nth(1)
        .map_or_else(|| PathBuf::from("out/example-apriltags"), PathBuf::from);
    std::fs::create_dir_all(&out)?;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/wrist.toml");
    let overrides: Vec<String> = TAGS.iter().map(|s| s.to_string()).collect();
    let scenario = Scenario::load_with_overrides(Some(&path), &overrides)?;
    let cell = scenario.cell(Some(&path))?;
    let wrist = cell
        .eye_in_hand
        .ok_or("the wrist scenario has a wrist camera")?
        .camera;
    let renderer = Renderer::new()?;
    let mut detector = TagDetector::new(TagFamily::Tag36h11)?;
    let goal = cell
        .goal_joints
        .clone()
        .ok_or("the eye-in-hand task has a goal")?;
    let mut panels = Vec::new();
    for (name, joints) in [("start", cell.initial_joints.clone()), ("goal", goal)] {
        let poses = cell
            .robot
            .forward_kinematics(&joints, &cell.world_from_base)?;
        let scene = CellScene::new(&renderer, &scenario, &cell, &poses.world_from_link)?;
        let mut views = CellViews::new(&renderer, &cell, &poses.world_from_link)?;
        renderer.render(&scene.scene, &mut views.views)?;
        let frame = views.views.frame(views.of(wrist));
        let view = RgbaView::new(
            frame.width(),
            frame.height(),
            frame.stride_bytes(),
            frame.data(),
        )?;
        let detections = detector.detect(&view);
        let camera = &cell.cameras[wrist];
        let pinhole = camera.truth.pinhole(&poses.world_from_link);
        let mut image = frame.to_rgba_image();
        let mut worst: f64 = 0.0;
        for tag in &cell.object_tags {
            let Some(found) = detections.iter().find(|d| d.id == tag.pattern.id) else {
                println!("{name}: tag {} not found", tag.pattern.id);
                continue;
            };
            for (corner, detected) in tag.corners().iter().zip(&found.corners_px) {
                let truth = camera
                    .truth
                    .pixel_of_camera_point(&pinhole.point_in_camera(corner));
                worst = worst.max((detected - truth).norm());
                mark(&mut image, detected.x, detected.y);
            }
        }
        println!(
            "{name}: {} of {} tags found, corners within {worst:.3} px of the TRUE projection",
            detections.len(),
            cell.object_tags.len()
        );
        panels.push(image);
    }
    let (width, height) = (panels[0].width(), panels[0].height());
    let mut strip = RgbaImage::new(width * panels.len() as u32, height);
    for (index, panel) in panels.iter().enumerate() {
        imageops::replace(&mut strip, panel, i64::from(width) * index as i64, 0);
    }
    let path = out.join("apriltags.png");
    save_png_atomic(&Frame::from_rgba_image(&strip), &path)?;
    println!("wrote {}", path.display());
    Ok(())
}

/// A red cross centred on pixel (u, v).
fn mark(image: &mut RgbaImage, u: f64, v: f64) {
    let (u, v) = (u.round() as i64, v.round() as i64);
    for d in -MARK_PX..=MARK_PX {
        for (x, y) in [(u + d, v), (u, v + d)] {
            if (0..i64::from(image.width())).contains(&x)
                && (0..i64::from(image.height())).contains(&y)
            {
                image.put_pixel(x as u32, y as u32, Rgba([230, 30, 30, 255]));
            }
        }
    }
}
