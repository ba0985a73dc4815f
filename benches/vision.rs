//! Detection benchmark on a realistic 640x480 frame, compared with OpenCV,
//! and the sensor's cost on that frame.
//!
//! `cargo bench --bench vision`. Prints the median and p99 of single-thread
//! detection time, the machine, the centroid errors, and the same numbers
//! for `benches/opencv_blobs.py` (HSV + inRange + connectedComponentsWithStats
//! on the same PNG) when python3 with cv2 is available; then the median
//! single-thread time of the default sensor at 5 ms exposing the frame.
//!
//! Each `detect` call on one reused `Detector` is timed with `Instant`; the
//! samples are summarised by the library's `TimingStats`, the same code as
//! the CLI's `--repeat`. The frame is written to
//! `target/vision-bench/frame.png` (or under `$CARGO_TARGET_DIR`).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use servocell::camera::sensor::{Sensor, SensorModel};
use servocell::vision::synth::{Disc, PixelShape, SyntheticFrame};
use servocell::vision::{ColorClass, Detector, DetectorParams, RgbaView, TimingStats};

/// Timed repetitions (after warm-up).
const REPEAT: usize = 3000;

/// Untimed warm-up repetitions.
const WARMUP: usize = 200;

/// The benchmark frame and the true centre of every marker, by class.
fn frame() -> (image::RgbaImage, Vec<(usize, [f64; 2])>) {
    let mut scene = SyntheticFrame::new(640, 480, 0.0);
    scene.background_top_left = 32.0;
    scene.background_bottom_right = 78.0;
    let mut truth = Vec::new();
    let singles = [
        (0, [142.37, 118.81], 12.0, [200.0, 38.0, 30.0], [0.2, -0.1]),
        (1, [301.62, 92.15], 10.0, [40.0, 185.0, 60.0], [-0.15, 0.1]),
        (2, [521.2, 141.55], 14.0, [30.0, 62.0, 190.0], [0.1, 0.2]),
    ];
    for (class, center_px, radius_px, rgb, shade_gradient) in singles {
        scene.shapes.push(PixelShape::Disc(Disc {
            center_px,
            radius_px,
            rgb,
            shade_gradient,
        }));
        truth.push((class, center_px));
    }
    // The wrist-camera target: 16 yellow markers on a slightly rotated,
    // foreshortened 4x4 grid.
    let (angle, spacing): (f64, f64) = (0.12, 27.0);
    for row in 0..4 {
        for col in 0..4 {
            let (x, y) = (f64::from(col) - 1.5, (f64::from(row) - 1.5) * 0.85);
            let center_px = [
                402.3 + spacing * (x * angle.cos() - y * angle.sin()),
                331.7 + spacing * (x * angle.sin() + y * angle.cos()),
            ];
            scene.shapes.push(PixelShape::Disc(Disc {
                center_px,
                radius_px: 4.5,
                rgb: [195.0, 175.0, 35.0],
                shade_gradient: [0.1, 0.05],
            }));
            truth.push((3, center_px));
        }
    }
    (scene.render(16).expect("valid scene"), truth)
}

/// Distance between two points.
fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Largest and mean distance from each true centre to the nearest found
/// centre of the same class; `found` is (class, centre).
fn centroid_errors(truth: &[(usize, [f64; 2])], found: &[(usize, [f64; 2])]) -> (f64, f64) {
    let errors: Vec<f64> = truth
        .iter()
        .map(|&(class, t)| {
            found
                .iter()
                .filter(|(c, _)| *c == class)
                .map(|&(_, p)| dist(p, t))
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let max = errors.iter().copied().fold(0.0, f64::max);
    (max, errors.iter().sum::<f64>() / errors.len() as f64)
}

/// Times `detector` on `view`: warm-up, then [`REPEAT`] timed runs.
fn time_detection(detector: &mut Detector, view: &RgbaView<'_>) -> TimingStats {
    for _ in 0..WARMUP {
        std::hint::black_box(detector.detect(view));
    }
    let samples: Vec<Duration> = (0..REPEAT)
        .map(|_| {
            let start = Instant::now();
            std::hint::black_box(detector.detect(std::hint::black_box(view)));
            start.elapsed()
        })
        .collect();
    TimingStats::from_durations(&samples).expect("samples")
}

/// Sensor exposures timed (after one that builds the fixed patterns).
const SENSOR_REPEAT: usize = 40;

/// The median time of the default sensor at 5 ms exposing `img` whole, on
/// one thread.
fn time_sensor(img: &image::RgbaImage) -> TimingStats {
    let model = SensorModel {
        exposure_s: 0.005,
        ..SensorModel::default()
    };
    let mut sensor = Sensor::new(model, 7).expect("a valid model");
    let (width, height) = img.dimensions();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a pool of one thread");
    pool.install(|| {
        let mut bytes = img.as_raw().clone();
        let mut expose = |bytes: &mut [u8]| {
            bytes.copy_from_slice(img.as_raw());
            let start = Instant::now();
            sensor
                .expose_rgba8(bytes, width, height, 4 * width)
                .expect("a whole image");
            start.elapsed()
        };
        expose(&mut bytes);
        let samples: Vec<Duration> = (0..SENSOR_REPEAT).map(|_| expose(&mut bytes)).collect();
        TimingStats::from_durations(&samples).expect("samples")
    })
}

/// Where the frame PNG goes: `$CARGO_TARGET_DIR` or `target/` of the crate.
fn frame_path() -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("target"),
        PathBuf::from,
    );
    target.join("vision-bench").join("frame.png")
}

/// Runs `benches/opencv_blobs.py` on the frame if python3 can import cv2;
/// returns its JSON output, or why it was skipped.
fn run_opencv(frame: &Path, classes: &[ColorClass]) -> Result<serde_json::Value, String> {
    let has_cv2 = Command::new("python3")
        .args(["-c", "import cv2, numpy"])
        .output()
        .map_err(|e| format!("python3 not runnable: {e}"))?;
    if !has_cv2.status.success() {
        return Err(
            "python3 cannot import cv2 and numpy (pip install opencv-python-headless numpy)".into(),
        );
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/opencv_blobs.py");
    let specs: Vec<String> = classes.iter().map(ToString::to_string).collect();
    let output = Command::new("python3")
        .arg(&script)
        .arg(frame)
        .args([
            "--colors",
            &specs.join(","),
            "--repeat",
            &REPEAT.to_string(),
        ])
        .args([
            "--min-area",
            &DetectorParams::default().min_area_px.to_string(),
        ])
        .output()
        .map_err(|e| format!("cannot run {}: {e}", script.display()))?;
    if !output.status.success() {
        return Err(format!(
            "{} failed: {}",
            script.display(),
            String::from_utf8_lossy(&output.stderr)
        ));
    }
    serde_json::from_slice(&output.stdout).map_err(|e| format!("bad JSON from OpenCV script: {e}"))
}

fn main() {
    let (img, truth) = frame();
    let classes: Vec<ColorClass> = ["red", "green", "blue", "yellow"]
        .iter()
        .map(|n| ColorClass::named(n).expect("preset"))
        .collect();
    let view = RgbaView::from(&img);
    let mut detector = Detector::new(&classes, DetectorParams::default()).expect("valid");
    println!(
        "machine: {}; single-thread timings; load average {}",
        servocell::machine::describe(),
        std::fs::read_to_string("/proc/loadavg")
            .map(|l| l.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
            .unwrap_or_else(|_| "unknown".to_string())
    );

    let stats = time_detection(&mut detector, &view);
    let detections = detector.detections();
    let found: Vec<(usize, [f64; 2])> = detections
        .blobs
        .iter()
        .map(|b| (b.class_index, b.centroid_px))
        .collect();
    let (max_err, mean_err) = centroid_errors(&truth, &found);
    println!(
        "servocell  640x480, 4 colours, {} markers: median {:.4} ms, p99 {:.4} ms (min {:.4}, n={}); \
         {} blobs, {} flagged; centroid error max {:.4} px, mean {:.4} px",
        truth.len(),
        stats.median_ms,
        stats.p99_ms,
        stats.min_ms,
        stats.repeat,
        detections.blobs.len(),
        detections.blobs.iter().filter(|b| b.flags.any()).count(),
        max_err,
        mean_err
    );

    let mut background = SyntheticFrame::new(640, 480, 0.0);
    background.background_top_left = 32.0;
    background.background_bottom_right = 78.0;
    let empty = background.render(1).expect("valid scene");
    let scan = time_detection(&mut detector, &RgbaView::from(&empty));
    println!(
        "servocell  same background, no markers (scan cost): median {:.4} ms, p99 {:.4} ms",
        scan.median_ms, scan.p99_ms
    );

    let sensor = time_sensor(&img);
    println!(
        "sensor     default model at 5 ms, the frame whole: median {:.2} ms, p99 {:.2} ms (min {:.2}, n={})",
        sensor.median_ms, sensor.p99_ms, sensor.min_ms, sensor.repeat
    );

    let path = frame_path();
    let saved = path
        .parent()
        .map_or(Ok(()), std::fs::create_dir_all)
        .map_err(|e| e.to_string())
        .and_then(|()| img.save(&path).map_err(|e| e.to_string()));
    if let Err(e) = saved {
        println!("opencv     skipped: cannot write {}: {e}", path.display());
        return;
    }
    println!("frame      {}", path.display());
    match run_opencv(&path, &classes) {
        Ok(json) => {
            let median = json["median_ms"].as_f64().unwrap_or(f64::NAN);
            let p99 = json["p99_ms"].as_f64().unwrap_or(f64::NAN);
            let min = json["min_ms"].as_f64().unwrap_or(f64::NAN);
            let found: Vec<(usize, [f64; 2])> = json["blobs"]
                .as_array()
                .map(|blobs| {
                    blobs
                        .iter()
                        .filter_map(|b| {
                            let class =
                                classes.iter().position(|c| b["color"] == c.name.as_str())?;
                            Some((
                                class,
                                [b["centroid"][0].as_f64()?, b["centroid"][1].as_f64()?],
                            ))
                        })
                        .collect()
                })
                .unwrap_or_default();
            let (max_err, mean_err) = centroid_errors(&truth, &found);
            println!(
                "opencv {}  HSV + inRange + connectedComponentsWithStats ({}), 1 thread: \
                 median {:.4} ms, p99 {:.4} ms (min {:.4}); {} blobs; centroid error max {:.4} px, mean {:.4} px",
                json["opencv"].as_str().unwrap_or("?"),
                json["algorithm"].as_str().unwrap_or("?"),
                median,
                p99,
                min,
                found.len(),
                max_err,
                mean_err
            );
            println!(
                "ratio      OpenCV / servocell: median {:.2}x, p99 {:.2}x, min {:.2}x",
                median / stats.median_ms,
                p99 / stats.p99_ms,
                min / stats.min_ms
            );
        }
        Err(reason) => println!("opencv     skipped: {reason}"),
    }
}
