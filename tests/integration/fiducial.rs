//! AprilTags through the renderer and the detector: corners where the
//! TRUE camera projects them, with and without the sensor model, and the
//! eye-in-hand task servoing on their corners.

use nalgebra::Vector2;
use servocell::camera::sensor::{Sensor, SensorModel};
use servocell::render::Renderer;
use servocell::scenario::Scenario;
use servocell::vision::{TagDetector, TagFamily};

/// The wrist scenario with its object as four 5 cm tag36h11 tags.
const TAGS: [&str; 4] = [
    "object.tags={}",
    "object.markers=4",
    "object.min_separation_m=0.1",
    "eye_in_hand.reference_point=0",
];

fn tag_scenario(extra: &[&str]) -> Scenario {
    let overrides: Vec<String> = TAGS.iter().chain(extra).map(|s| s.to_string()).collect();
    Scenario::load_with_overrides(Some(std::path::Path::new("assets/wrist.toml")), &overrides)
        .unwrap()
}

/// Per corner of every tag the wrist camera sees at `q`, the distance
/// from the detected corner to the TRUE projection of the tag's corner,
/// px; the scenario with `extra` overrides, the frame through `sensor`
/// when one is given.
fn corner_errors(
    q_at: impl Fn(&servocell::scenario::Cell) -> Vec<f64>,
    extra: &[&str],
    sensor: Option<&mut Sensor>,
) -> Vec<f64> {
    let renderer = Renderer::new().unwrap();
    let scenario = tag_scenario(extra);
    let cell = scenario.cell(None).unwrap();
    let q = q_at(&cell);
    let rendered = crate::common::render_cell(&renderer, &scenario, &cell, &q);
    let wrist = cell.eye_in_hand.unwrap().camera;
    let frame = rendered.views.views.frame(rendered.views.of(wrist));
    let mut bytes = frame.data().to_vec();
    let (width, height) = (frame.width(), frame.height());
    if let Some(sensor) = sensor {
        sensor
            .expose_rgba8(&mut bytes, width, height, frame.stride_bytes() as u32)
            .unwrap();
    }
    let view =
        servocell::image::RgbaView::new(width, height, frame.stride_bytes(), &bytes).unwrap();
    let camera = &cell.cameras[wrist];
    let detections = TagDetector::new(TagFamily::Tag36h11)
        .unwrap()
        .with_lens(camera.truth.intrinsics, camera.truth.distortion)
        .detect(&view);
    let pinhole = camera.truth.pinhole(&rendered.poses.world_from_link);
    let mut errors = Vec::new();
    for tag in &cell.object_tags {
        let detection = detections
            .iter()
            .find(|d| d.id == tag.pattern.id)
            .unwrap_or_else(|| panic!("tag {} not detected", tag.pattern.id));
        let first = errors.len();
        for (corner, detected) in tag.corners().iter().zip(&detection.corners_px) {
            let truth = camera
                .truth
                .pixel_of_camera_point(&pinhole.point_in_camera(corner));
            errors.push((detected - Vector2::new(truth.x, truth.y)).norm());
        }
        // The centre, where the refined corners' diagonals cross in the
        // pinhole image, is as close as its corners.
        let centre = tag.world_from_tag * nalgebra::Point3::origin();
        let truth = camera
            .truth
            .pixel_of_camera_point(&pinhole.point_in_camera(&centre));
        let centre_error = (detection.centre_px - truth).norm();
        let worst_corner = max(&errors[first..]);
        assert!(
            centre_error <= worst_corner + 0.005,
            "{extra:?}: tag {} centre {centre_error} px off, corners {worst_corner}",
            tag.pattern.id
        );
    }
    errors
}

fn rms(errors: &[f64]) -> f64 {
    (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt()
}

fn max(errors: &[f64]) -> f64 {
    errors.iter().copied().fold(0.0, f64::max)
}

/// Issue #27's accuracy: under 0.1 px without noise, at the start (the
/// tags rolled 30° and seen obliquely) and at the goal (seen from above,
/// edges along the pixel rows), and under a light from the side (grazing
/// the tags: only the ambient light is left on them) and through a barrel
/// lens the detector is told of; and measured with the default sensor at
/// a 3 ms exposure.
#[test]
fn rendered_tags_are_detected_at_their_true_corners() {
    let start = |cell: &servocell::scenario::Cell| cell.initial_joints.clone();
    let goal = |cell: &servocell::scenario::Cell| cell.goal_joints.clone().unwrap();
    let (start_errors, goal_errors) = (
        corner_errors(start, &[], None),
        corner_errors(goal, &[], None),
    );
    let side_light = corner_errors(start, &["lights.direction_to_light=[1.0, 0.0, 0.0]"], None);
    // A strong barrel lens: the tags' sides bow; the detector, told the
    // lens, fits them straight in the undistorted image.
    let lens = "cameras.2.intrinsics.distortion={ model = \"plumb_bob\", k1 = -0.3, k2 = 0.1, p1 = 0.0, p2 = 0.0, k3 = 0.0 }";
    let distorted = corner_errors(start, &[lens], None);
    let model = SensorModel {
        exposure_s: 3e-3,
        ..SensorModel::default()
    };
    let mut sensor = Sensor::new(model, 11).unwrap();
    let noisy = corner_errors(start, &[], Some(&mut sensor));
    println!(
        "tag corners against the TRUE projection: start rms {:.3} max {:.3} px, goal rms {:.3} max {:.3} px, side light at the start rms {:.3} max {:.3} px, through a barrel lens (k1 -0.3) rms {:.3} max {:.3} px; with the sensor (3 ms) at the start rms {:.3} max {:.3} px ({} corners each)",
        rms(&start_errors),
        max(&start_errors),
        rms(&goal_errors),
        max(&goal_errors),
        rms(&side_light),
        max(&side_light),
        rms(&distorted),
        max(&distorted),
        rms(&noisy),
        max(&noisy),
        start_errors.len()
    );
    assert_eq!(start_errors.len(), 16);
    assert!(max(&start_errors) < 0.1, "{start_errors:?}");
    assert!(max(&goal_errors) < 0.1, "{goal_errors:?}");
    assert!(max(&side_light) < 0.1, "{side_light:?}");
    assert!(max(&distorted) < 0.1, "{distorted:?}");
    assert!(max(&noisy) < 0.5, "{noisy:?}");
}
