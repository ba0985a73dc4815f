//! The exposure integrated over time (`camera::shutter`, the camera
//! stage): a marker moving at a known speed smears over speed × exposure,
//! and a rolling shutter skews it by speed × line time per row, both
//! measured in the rendered frames against the camera model.
//!
//! The rig: the stereo cell's left camera with a noiseless sensor (a deep
//! well and no read noise: the frame is the rendered irradiance, scaled),
//! a large gripper marker, and the whole arm translated rigidly along the
//! camera's x axis at constant depth, so the marker's image moves along
//! u at exactly `fx · speed / depth` px/s. The red marker's green channel
//! is 0 however it is lit, so its coverage of a pixel during the exposure
//! is `1 − G / G_behind`, where `G_behind` is the same pixel with the arm
//! gone: linear in time, exact whatever is behind it.

use std::sync::Arc;

use nalgebra::{Point3, Translation3, Vector3};
use servocell::geometry::Pose;
use servocell::physics::LinkTrajectory;
use servocell::render::{Frame, Renderer};
use servocell::runtime::{ArmState, CameraStage};
use servocell::scenario::{Cell, Scenario};

/// The capture's instant, s.
const T_CAPTURE_S: f64 = 1.0;
/// The marker's image speed, px/s.
const SPEED_PX_PER_S: f64 = 2000.0;

struct Rig {
    scenario: Scenario,
    cell: Cell,
    world_from_link: Vec<Pose>,
    /// The marker's centre, world.
    marker: Point3<f64>,
    /// The camera's x axis, world.
    right: Vector3<f64>,
    /// The marker's depth in the camera, m.
    depth_m: f64,
    fx: f64,
}

/// The rig, its camera's sensor given `sensor`'s keys besides, white
/// collecting 6.5e8 electrons over an exposure of `exposure_s`, the
/// marker's image `aim_px` right of the principal point.
fn rig(exposure_s: f64, sensor: &str, aim_px: f64) -> Rig {
    let sensor = format!(
        "exposure_s = {exposure_s}, photons_per_s_at_white = {}, {sensor}",
        1e9 / exposure_s
    );
    let overrides = [
        "markers.0.radius_m=0.04".to_owned(),
        // The eye-in-hand object and its table out of the way: only the
        // floor is behind the marker.
        "object.centre_xyz=[5.0, 5.0, 0.08]".to_owned(),
        "table.centre_xy=[5.0, 5.0]".to_owned(),
        format!(
            "cameras.0.sensor={{ dark_noise_e = 0.0, dsnu_e = 0.0, prnu = 0.0, saturation_e = 1e9, bits = 16, system_gain_dn_per_e = 6e-5, {sensor} }}"
        ),
    ];
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/stereo.toml");
    let scenario = Scenario::load_with_overrides(Some(&path), &overrides).unwrap();
    let cell = scenario.cell(Some(&path)).unwrap();
    let at_start = cell
        .robot
        .forward_kinematics(&cell.initial_joints, &cell.world_from_base)
        .unwrap()
        .world_from_link;
    let camera = cell.cameras[0].truth.pinhole(&at_start);
    let marker = cell.markers[0].centre(&at_start);
    let pixel = camera.project(&marker).unwrap();
    let (depth_m, k) = (camera.depth(&marker), *camera.intrinsics());
    let axes = camera.world_from_camera().rotation;
    // The arm moved at the marker's depth so that the marker's image is at
    // `aim_px` from the principal point, along u: near it a sphere's
    // image is a circle, whose rows' centres are its centre's wherever it
    // moves nearby (off the axis it is an ellipse that turns as it moves).
    let centring = Translation3::from(
        axes * Vector3::new(
            (k.cx + aim_px - pixel.x) * depth_m / k.fx,
            (k.cy - pixel.y) * depth_m / k.fy,
            0.0,
        ),
    );
    let world_from_link: Vec<Pose> = at_start.iter().map(|pose| centring * pose).collect();
    Rig {
        marker: cell.markers[0].centre(&world_from_link),
        right: axes * Vector3::x(),
        depth_m,
        fx: k.fx,
        scenario,
        cell,
        world_from_link,
    }
}

impl Rig {
    /// The speed of the arm, m/s, that moves the marker's image at
    /// [`SPEED_PX_PER_S`].
    fn speed_m_per_s(&self) -> f64 {
        SPEED_PX_PER_S * self.depth_m / self.fx
    }

    /// Every link moved by `offset_m` along the camera's x.
    fn shifted(&self, offset_m: f64) -> Vec<Pose> {
        let shift = Translation3::from(self.right * offset_m);
        self.world_from_link
            .iter()
            .map(|pose| shift * pose)
            .collect()
    }

    /// The arm at the capture, moving at the rig's speed (or still) over
    /// the 50 ms before it.
    fn state(&self, moving: bool, offset_m: f64) -> ArmState {
        let dof = self.cell.initial_joints.len();
        let speed = self.speed_m_per_s();
        let recent_links = if moving {
            let start_s = T_CAPTURE_S - 0.05;
            LinkTrajectory::new(vec![
                (start_s, self.shifted(offset_m - speed * 0.05)),
                (T_CAPTURE_S, self.shifted(offset_m)),
            ])
        } else {
            LinkTrajectory::default()
        };
        ArmState {
            t_s: T_CAPTURE_S,
            q: nalgebra::DVector::from_column_slice(&self.cell.initial_joints),
            q_dot: nalgebra::DVector::zeros(dof),
            world_from_link: self.shifted(offset_m),
            saturated: Vec::new(),
            recent_links,
        }
    }

    /// The left camera's frame of the marker still, moving, and with the
    /// arm gone (100 m aside).
    fn frames(&self) -> [Frame; 3] {
        let renderer = Arc::new(Renderer::new().unwrap());
        let mut stage =
            CameraStage::new(renderer, &self.scenario, &self.cell, &self.world_from_link).unwrap();
        let mut frame = |state: ArmState| {
            let mut capture = stage.capture(&self.cell, state, None).unwrap();
            capture.frames.swap_remove(0)
        };
        [
            frame(self.state(false, 0.0)),
            frame(self.state(true, 0.0)),
            frame(self.state(false, 100.0)),
        ]
    }

    /// The marker's image centre with the arm as at the start, px.
    fn marker_pixel(&self) -> nalgebra::Vector2<f64> {
        self.cell.cameras[0]
            .truth
            .pinhole(&self.world_from_link)
            .project(&self.marker)
            .unwrap()
    }

    /// The marker's radius in the image, px.
    fn marker_radius_px(&self) -> f64 {
        self.cell.markers[0].radius_m * self.fx / self.depth_m
    }
}

/// The marker's coverage of each pixel of the rows `rows` and the columns
/// `columns` of `frame` (row-major), from its green channel against the
/// same pixel of `empty` (the arm gone).
fn coverage(
    frame: &Frame,
    empty: &Frame,
    rows: std::ops::Range<u32>,
    columns: std::ops::Range<u32>,
) -> Vec<Vec<f64>> {
    rows.map(|v| {
        columns
            .clone()
            .map(|u| {
                let behind = f64::from(empty.pixel(u, v)[1]);
                assert!(behind > 20.0, "({u}, {v}) is too dark behind the marker");
                (1.0 - f64::from(frame.pixel(u, v)[1]) / behind).max(-1.0)
            })
            .collect()
    })
    .collect()
}

/// The mean and variance of `weights` over the positions `0, 1, ...`.
fn moments(weights: &[f64]) -> (f64, f64) {
    let mass: f64 = weights.iter().sum();
    let mean = weights
        .iter()
        .enumerate()
        .map(|(i, w)| i as f64 * w)
        .sum::<f64>()
        / mass;
    let variance = weights
        .iter()
        .enumerate()
        .map(|(i, w)| (i as f64 - mean).powi(2) * w)
        .sum::<f64>()
        / mass;
    (mean, variance)
}

/// A marker moving at a known image speed during a 10 ms exposure smears
/// along its motion: the image is the still one convolved with a box of
/// the speed × the exposure, so the coverage's variance along u grows by
/// (speed × exposure)² / 12, and its centroid lags by half the exposure.
#[test]
fn a_marker_moving_during_the_exposure_smears_over_its_speed_times_the_exposure() {
    let exposure_s = 0.01;
    let smear = SPEED_PX_PER_S * exposure_s;
    let rig = rig(exposure_s, "", smear / 2.0);
    let [still, moving, empty] = rig.frames();
    let centre = rig.marker_pixel();
    let radius = rig.marker_radius_px();
    assert!(
        smear > radius,
        "the smear ({smear} px) is longer than the radius ({radius} px)"
    );
    let rows = (centre.y - radius + 1.0) as u32..(centre.y + radius) as u32;
    let columns = (centre.x - radius - smear - 4.0) as u32..(centre.x + radius + 4.0) as u32;
    let marginal = |frame: &Frame| {
        let coverage = coverage(frame, &empty, rows.clone(), columns.clone());
        (0..columns.len())
            .map(|u| coverage.iter().map(|row| row[u]).sum::<f64>())
            .collect::<Vec<f64>>()
    };
    let (still_mean, still_variance) = moments(&marginal(&still));
    let (moving_mean, moving_variance) = moments(&marginal(&moving));
    let measured = (12.0 * (moving_variance - still_variance)).sqrt();
    let lag = still_mean - moving_mean;
    println!(
        "smear: {measured:.2} px measured against {smear:.2} px (speed x exposure); the centroid lags {lag:.2} px against {:.2}; marker radius {radius:.1} px",
        smear / 2.0
    );
    assert!(
        (measured - smear).abs() < 0.1 * smear,
        "smeared {measured} px, expected {smear} px"
    );
    assert!(
        (lag - smear / 2.0).abs() < 0.1 * smear / 2.0,
        "lags {lag} px"
    );
}

/// A rolling shutter reads each row a line time after the one above: a
/// marker moving sideways is skewed by speed × line time per row, and the
/// frame shows it where it was when each row was exposed.
#[test]
fn a_rolling_shutter_skews_a_moving_marker_by_speed_times_line_time_per_row() {
    let (exposure_s, line_time_s) = (1e-5, 1e-4);
    // The marker's image at the principal point's row, right of it by
    // its shift at that row.
    let shift_at_centre = SPEED_PX_PER_S * (240.0 * line_time_s + exposure_s / 2.0);
    let rig = rig(
        exposure_s,
        &format!("line_time_s = {line_time_s}"),
        shift_at_centre,
    );
    let [still, moving, empty] = rig.frames();
    let centre = rig.marker_pixel();
    let radius = rig.marker_radius_px();
    let height = rig.cell.cameras[0].size.1;
    // Where a row's exposure is, back from the capture: the row's shift.
    let expected_shift =
        |v: u32| -SPEED_PX_PER_S * (f64::from(height - 1 - v) * line_time_s + exposure_s / 2.0);
    // Each row's centroid of coverage, in a window about where the
    // marker is expected on it (the arm's links are not far).
    let centroid = |frame: &Frame, v: u32, at: f64| {
        let columns = (at - radius - 6.0) as u32..(at + radius + 6.0) as u32;
        let start = f64::from(columns.start);
        let coverage = coverage(frame, &empty, v..v + 1, columns);
        start + moments(&coverage[0]).0
    };
    let rows = (centre.y - 0.8 * radius) as u32..(centre.y + 0.8 * radius) as u32;
    let shifts: Vec<(f64, f64)> = rows
        .map(|v| {
            let moved = centroid(&moving, v, centre.x + expected_shift(v));
            (f64::from(v), moved - centroid(&still, v, centre.x))
        })
        .collect();
    // The least-squares line through the rows' shifts.
    let n = shifts.len() as f64;
    let (mean_v, mean_shift) = (
        shifts.iter().map(|s| s.0).sum::<f64>() / n,
        shifts.iter().map(|s| s.1).sum::<f64>() / n,
    );
    let slope = shifts
        .iter()
        .map(|(v, s)| (v - mean_v) * (s - mean_shift))
        .sum::<f64>()
        / shifts
            .iter()
            .map(|(v, _)| (v - mean_v).powi(2))
            .sum::<f64>();
    let expected_slope = SPEED_PX_PER_S * line_time_s;
    let skew = slope * n;
    println!(
        "skew: {slope:.4} px per row ({skew:.2} px over {n} rows) against {expected_slope:.4}; shift at row {mean_v:.0}: {mean_shift:.2} px against {:.2}",
        expected_shift(mean_v as u32)
    );
    assert!(
        (slope - expected_slope).abs() < 0.1 * expected_slope,
        "skewed {slope} px per row, expected {expected_slope}"
    );
    let expected = expected_shift(mean_v.round() as u32);
    assert!(
        (mean_shift - expected).abs() < 0.1 * expected.abs(),
        "shifted {mean_shift} px at row {mean_v}, expected {expected}"
    );
}
