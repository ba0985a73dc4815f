//! Integration tests of the vision stage.

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use servocell::image::ImageError;
use servocell::vision::synth::{Disc, PixelShape, SyntheticFrame};
use servocell::vision::*;

/// Counts heap allocations per thread, to check that the real-time path
/// does not allocate once warmed up.
struct CountingAllocator;

thread_local! {
    static ALLOCATIONS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

fn count_allocation() {
    let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
}

// SAFETY: forwards to the system allocator; counting touches only a
// const-initialised thread-local, which never allocates.
unsafe impl std::alloc::GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        count_allocation();
        // SAFETY: same contract as the caller's.
        unsafe { std::alloc::System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: std::alloc::Layout, new_size: usize) -> *mut u8 {
        count_allocation();
        // SAFETY: same contract as the caller's.
        unsafe { std::alloc::System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

fn allocations() -> usize {
    ALLOCATIONS.with(std::cell::Cell::get)
}

// Marker colours, kept below 196 per channel so that the +30 % side of a
// shaded disc does not clip at 255 (clipping is measured in NOTES.md).
const RED: [f64; 3] = [190.0, 35.0, 26.0];
const GREEN: [f64; 3] = [35.0, 190.0, 55.0];
const BLUE: [f64; 3] = [28.0, 55.0, 195.0];
const YELLOW: [f64; 3] = [195.0, 178.0, 34.0];

fn classes(names: &[&str]) -> Vec<ColorClass> {
    names
        .iter()
        .map(|n| ColorClass::named(n).unwrap())
        .collect()
}

fn detect_with(img: &image::RgbaImage, names: &[&str], params: DetectorParams) -> Detections {
    let mut detector = Detector::new(&classes(names), params).unwrap();
    detector.detect(&RgbaView::from(img)).clone()
}

fn detect(img: &image::RgbaImage, names: &[&str]) -> Detections {
    detect_with(img, names, DetectorParams::default())
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// Anti-aliased discs (16x16 supersampling) at random sub-pixel centres on
/// a grey gradient, half of them with a ±30 % Lambert-like brightness
/// gradient across the disc: the centroid error must stay below 0.1 px for
/// radii 3 to 30. Run with `--nocapture` to see the worst error per radius.
#[test]
fn centroid_error_below_a_tenth_of_a_pixel() {
    let mut rng = Pcg64Mcg::seed_from_u64(5);
    let colors = [
        ("red", RED),
        ("green", GREEN),
        ("blue", BLUE),
        ("yellow", YELLOW),
    ];
    let radii = [
        3.0, 3.5, 4.0, 5.0, 6.0, 8.0, 10.0, 12.0, 15.0, 20.0, 25.0, 30.0,
    ];
    let mut worst: f64 = 0.0;
    for (ri, &r) in radii.iter().enumerate() {
        let mut worst_flat: f64 = 0.0;
        let mut worst_shaded: f64 = 0.0;
        for trial in 0..8 {
            let (name, rgb) = colors[(ri + trial) % colors.len()];
            let size = (2.0 * r) as u32 + 24;
            let c = [
                f64::from(size) / 2.0 + rng.random_range(-1.0..1.0),
                f64::from(size) / 2.0 + rng.random_range(-1.0..1.0),
            ];
            let shaded = trial % 2 == 1;
            let shade_gradient = if shaded {
                let a: f64 = rng.random_range(0.0..std::f64::consts::TAU);
                [0.3 * a.cos(), 0.3 * a.sin()]
            } else {
                [0.0, 0.0]
            };
            let mut scene = SyntheticFrame::new(size, size, 0.0);
            scene.background_top_left = rng.random_range(20.0..60.0);
            scene.background_bottom_right = rng.random_range(60.0..130.0);
            scene.shapes.push(PixelShape::Disc(Disc {
                center_px: c,
                radius_px: r,
                rgb,
                shade_gradient,
            }));
            let img = scene.render(16).unwrap();
            let d = detect(&img, &[name]);
            let status = d.marker_status(0);
            let blob = status
                .measured()
                .unwrap_or_else(|| panic!("r={r} c={c:?}: {status:?}"));
            let err = dist(blob.centroid_px, c);
            if shaded {
                worst_shaded = worst_shaded.max(err);
            } else {
                worst_flat = worst_flat.max(err);
            }
        }
        eprintln!(
            "radius {r:4.1} px: worst centroid error {worst_flat:.4} px flat, {worst_shaded:.4} px shaded"
        );
        worst = worst.max(worst_flat).max(worst_shaded);
    }
    assert!(worst < 0.1, "worst centroid error {worst}");
}

// ---------------------------------------------------------------- helpers

/// Standard normal sample (Box–Muller).
fn gaussian(rng: &mut Pcg64Mcg) -> f64 {
    let u1: f64 = rng.random_range(f64::EPSILON..1.0);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

fn add_gaussian_noise(img: &mut image::RgbaImage, sigma: f64, rng: &mut Pcg64Mcg) {
    for px in img.pixels_mut() {
        for c in &mut px.0[..3] {
            *c = (f64::from(*c) + sigma * gaussian(rng))
                .round()
                .clamp(0.0, 255.0) as u8;
        }
    }
}

/// Sets a fraction `density` of pixels to black or white, and another
/// `density / 2` to a random saturated colour.
fn add_salt_and_pepper(img: &mut image::RgbaImage, density: f64, rng: &mut Pcg64Mcg) {
    for px in img.pixels_mut() {
        let x: f64 = rng.random();
        if x < density / 2.0 {
            px.0 = [0, 0, 0, 255];
        } else if x < density {
            px.0 = [255, 255, 255, 255];
        } else if x < 1.5 * density {
            let hue: f64 = rng.random_range(0.0..6.0);
            let f = (hue.fract() * 220.0) as u8;
            px.0 = match hue as u32 {
                0 => [230, f, 10, 255],
                1 => [230 - f, 230, 10, 255],
                2 => [10, 230, f, 255],
                3 => [10, 230 - f, 230, 255],
                4 => [f, 10, 230, 255],
                _ => [230, 10, 230 - f, 255],
            };
        }
    }
}

/// Red, green and blue markers of radius 10 on a grey gradient.
fn three_marker_scene() -> (SyntheticFrame, [[f64; 2]; 3]) {
    let centres = [[40.3, 35.7], [100.55, 60.2], [150.8, 30.45]];
    let mut scene = SyntheticFrame::new(200, 100, 0.0);
    scene.background_top_left = 40.0;
    scene.background_bottom_right = 90.0;
    for (c, rgb) in centres.iter().zip([RED, GREEN, BLUE]) {
        scene
            .shapes
            .push(PixelShape::Disc(Disc::new(*c, 10.0, rgb)));
    }
    (scene, centres)
}

/// Asserts that class `i` has one clean measured blob within `tol` px of
/// `centres[i]`, and that there are no other blobs.
fn assert_three_markers(d: &Detections, centres: &[[f64; 2]; 3], tol: f64) {
    assert_eq!(d.blobs.len(), 3, "blobs: {:#?}", d.blobs);
    for (i, c) in centres.iter().enumerate() {
        let status = d.marker_status(i);
        let blob = status
            .measured()
            .unwrap_or_else(|| panic!("marker {i}: {status:?}"));
        let err = dist(blob.centroid_px, *c);
        assert!(err < tol, "marker {i}: error {err} px");
    }
}

// ------------------------------------------------------- robustness

#[test]
fn empty_background_gives_no_blobs() {
    let (mut scene, _) = three_marker_scene();
    scene.shapes.clear();
    let img = scene.render(1).unwrap();
    let d = detect(&img, &["red", "green", "blue"]);
    assert!(d.blobs.is_empty());
    assert_eq!((d.rejected_small, d.rejected_fringe), (0, 0));
    for i in 0..3 {
        assert_eq!(d.marker_status(i), MarkerStatus::NotSeen);
    }
}

#[test]
fn fully_saturated_image_is_one_flagged_blob() {
    let img = image::RgbaImage::from_pixel(640, 480, image::Rgba([200, 30, 30, 255]));
    let d = detect(&img, &["red", "green"]);
    assert_eq!(d.blobs.len(), 1);
    let blob = &d.blobs[0];
    assert_eq!(blob.area_px, 640 * 480);
    assert_eq!(blob.bbox_px, [0, 0, 639, 479]);
    assert!(dist(blob.centroid_px, [319.5, 239.5]) < 1e-9);
    assert!(blob.flags.touches_border && blob.flags.too_large);
    assert!(matches!(
        d.marker_status(0),
        MarkerStatus::TouchingBorder { .. }
    ));
    assert_eq!(d.marker_status(1), MarkerStatus::NotSeen);
}

#[test]
fn gaussian_noise_markers_found_noise_rejected() {
    let (scene, centres) = three_marker_scene();
    let clean = scene.render(16).unwrap();
    for (seed, sigma) in [(1, 3.0), (2, 6.0), (3, 8.0)] {
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let mut img = clean.clone();
        add_gaussian_noise(&mut img, sigma, &mut rng);
        let d = detect(&img, &["red", "green", "blue"]);
        assert_three_markers(&d, &centres, 0.1);
        if sigma > 5.0 {
            assert!(
                d.rejected_small + d.rejected_fringe > 0,
                "noise components were rejected"
            );
        }
    }
}

#[test]
fn salt_and_pepper_markers_found_noise_rejected() {
    let (scene, centres) = three_marker_scene();
    let clean = scene.render(16).unwrap();
    for seed in 0..4 {
        let mut rng = Pcg64Mcg::seed_from_u64(100 + seed);
        let mut img = clean.clone();
        add_salt_and_pepper(&mut img, 0.02, &mut rng);
        let d = detect(&img, &["red", "green", "blue"]);
        assert_three_markers(&d, &centres, 0.25);
        assert!(d.rejected_small > 0, "coloured specks must be rejected");
    }
}

#[test]
fn single_pixel_blobs_rejected_by_default_measured_on_request() {
    let mut img = image::RgbaImage::from_pixel(40, 40, image::Rgba([60, 60, 60, 255]));
    let spots = [(5, 5), (20, 7), (33, 30)];
    for &(u, v) in &spots {
        img.put_pixel(u, v, image::Rgba([220, 30, 30, 255]));
    }
    let d = detect(&img, &["red"]);
    assert!(d.blobs.is_empty());
    assert_eq!(d.rejected_small, 3);

    let params = DetectorParams {
        min_area_px: 1,
        ..DetectorParams::default()
    };
    let d = detect_with(&img, &["red"], params);
    assert_eq!(d.blobs.len(), 3);
    for (blob, &(u, v)) in d.blobs.iter().zip(&spots) {
        assert_eq!(blob.area_px, 1);
        assert!((blob.weighted_area_px - 1.0).abs() < 1e-12);
        assert!(dist(blob.centroid_px, [f64::from(u), f64::from(v)]) < 1e-12);
        assert_eq!(blob.semi_axes_px, [0.0, 0.0]);
        assert_eq!((blob.circularity, blob.solidity), (1.0, 1.0));
    }
    assert!(
        matches!(d.marker_status(0), MarkerStatus::Ambiguous { ref candidates } if candidates.len() == 3)
    );
}

#[test]
fn blob_cut_by_border_is_flagged() {
    let img = SyntheticFrame::new(64, 64, 50.0)
        .with_disc([4.2, 30.7], 8.0, GREEN)
        .render(16)
        .unwrap();
    let d = detect(&img, &["green"]);
    assert_eq!(d.blobs.len(), 1);
    assert!(d.blobs[0].flags.touches_border);
    assert_eq!(d.blobs[0].bbox_px[0], 0);
    assert!(matches!(
        d.marker_status(0),
        MarkerStatus::TouchingBorder { .. }
    ));

    let inside = SyntheticFrame::new(64, 64, 50.0)
        .with_disc([12.2, 30.7], 8.0, GREEN)
        .render(16)
        .unwrap();
    assert!(
        detect(&inside, &["green"])
            .marker_status(0)
            .measured()
            .is_some()
    );
}

#[test]
fn touching_blobs_are_flagged_not_averaged() {
    for r in [4.0, 8.0, 15.0] {
        let size = (6.0 * r) as u32 + 20;
        let c = f64::from(size) / 2.0;
        for gap_factor in [2.0, 1.95] {
            let img = SyntheticFrame::new(size, size, 50.0)
                .with_disc([c - gap_factor * r / 2.0, c + 0.3], r, BLUE)
                .with_disc([c + gap_factor * r / 2.0, c - 0.2], r, BLUE)
                .render(16)
                .unwrap();
            let d = detect(&img, &["blue"]);
            assert_eq!(d.blobs.len(), 1, "r={r}");
            assert!(
                d.blobs[0].flags.merged,
                "r={r}: solidity {}",
                d.blobs[0].solidity
            );
            let status = d.marker_status(0);
            assert!(matches!(status, MarkerStatus::Merged { .. }), "{status:?}");
            assert!(status.measured().is_none());
        }
        // Apart: two candidates, no guess.
        let img = SyntheticFrame::new(size, size, 50.0)
            .with_disc([c - 1.3 * r, c], r, BLUE)
            .with_disc([c + 1.3 * r, c], r, BLUE)
            .render(8)
            .unwrap();
        let d = detect(&img, &["blue"]);
        assert!(d.blobs.iter().all(|b| !b.flags.any()));
        assert!(
            matches!(d.marker_status(0), MarkerStatus::Ambiguous { ref candidates } if candidates.len() == 2)
        );
    }
}

#[test]
fn partially_occluded_marker_reports_visible_part() {
    let (centre, r, cut_u) = ([40.3, 30.6], 12.0, 36.0);
    let mut scene = SyntheticFrame::new(80, 60, 45.0).with_disc(centre, r, RED);
    scene.shapes.push(PixelShape::Rect {
        min_px: [-1.0, -1.0],
        max_px: [cut_u, 61.0],
        rgb: [70.0, 70.0, 70.0],
    });
    let img = scene.render(16).unwrap();
    // Visible part of the disc by fine numerical integration.
    let (mut area, mut su, mut sv) = (0.0, 0.0, 0.0);
    let step = 0.01;
    let mut v = centre[1] - r;
    while v < centre[1] + r {
        let mut u = cut_u + step / 2.0;
        while u < centre[0] + r {
            if (u - centre[0]).powi(2) + (v - centre[1]).powi(2) <= r * r {
                area += step * step;
                su += u * step * step;
                sv += v * step * step;
            }
            u += step;
        }
        v += step;
    }
    let visible = [su / area, sv / area];
    let d = detect(&img, &["red"]);
    assert_eq!(d.blobs.len(), 1);
    let blob = &d.blobs[0];
    assert!(
        (blob.weighted_area_px / area - 1.0).abs() < 0.01,
        "area {} vs visible {area} of {}",
        blob.weighted_area_px,
        std::f64::consts::PI * r * r
    );
    assert!(
        dist(blob.centroid_px, visible) < 0.1,
        "{:?} vs {visible:?}",
        blob.centroid_px
    );
    // The area says the marker is only partly visible.
    assert!(blob.weighted_area_px < 0.8 * std::f64::consts::PI * r * r);
}

#[test]
fn one_by_one_images() {
    let red = image::RgbaImage::from_pixel(1, 1, image::Rgba([220, 30, 30, 255]));
    let d = detect(&red, &["red"]);
    assert!(d.blobs.is_empty());
    assert_eq!(d.rejected_small, 1);
    let params = DetectorParams {
        min_area_px: 1,
        ..DetectorParams::default()
    };
    let d = detect_with(&red, &["red"], params);
    assert_eq!(d.blobs.len(), 1);
    assert_eq!(d.blobs[0].centroid_px, [0.0, 0.0]);
    assert!(d.blobs[0].flags.touches_border);

    let grey = image::RgbaImage::from_pixel(1, 1, image::Rgba([90, 90, 90, 255]));
    assert!(detect(&grey, &["red"]).blobs.is_empty());
    let empty = image::RgbaImage::new(0, 0);
    assert!(detect(&empty, &["red"]).blobs.is_empty());
}

#[test]
fn bad_buffers_are_errors_not_panics() {
    let data = vec![0u8; 1000];
    let err = RgbaView::new(640, 480, 2560, &data).unwrap_err();
    assert!(
        matches!(err, ImageError::BufferTooSmall { len_bytes: 1000, needed_bytes, .. } if needed_bytes == 2560 * 479 + 2560)
    );
    assert!(err.to_string().contains("1000 bytes"), "{err}");
    assert!(matches!(
        RgbaView::new(10, 10, 39, &data),
        Err(ImageError::StrideTooSmall {
            stride_bytes: 39,
            min_stride_bytes: 40,
            ..
        })
    ));
    assert!(matches!(
        RgbaView::new(0, 10, 40, &data),
        Err(ImageError::EmptyImage { .. })
    ));
    assert!(matches!(
        RgbaView::new(10, 0, 40, &data),
        Err(ImageError::EmptyImage { .. })
    ));
    assert!(matches!(
        RgbaView::new(u32::MAX, u32::MAX, usize::MAX, &data),
        Err(ImageError::SizeOverflow { .. } | ImageError::BufferTooSmall { .. })
    ));
    assert!(RgbaView::packed(10, 25, &data).is_ok());
    assert!(RgbaView::packed(10, 26, &data).is_err());
    let view = RgbaView::packed(10, 25, &data).unwrap();
    assert_eq!(view.pixel(10, 0), None);
    assert_eq!(view.pixel(0, 25), None);
    assert_eq!(view.row(25), None);
    assert_eq!(view.pixel(9, 24), Some([0, 0, 0, 0]));
}

#[test]
fn padded_gpu_rows_are_read_in_place() {
    let (scene, centres) = three_marker_scene();
    let img = scene.render(8).unwrap();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let stride = (4 * w).div_ceil(256) * 256;
    assert!(stride > 4 * w);
    // Padding filled with saturated red: it must never be read. The last
    // row is not padded.
    let mut buffer = vec![0u8; stride * (h - 1) + 4 * w];
    for (v, row) in img.as_raw().chunks_exact(4 * w).enumerate() {
        buffer[v * stride..v * stride + 4 * w].copy_from_slice(row);
        if v + 1 < h {
            for px in buffer[v * stride + 4 * w..(v + 1) * stride].chunks_exact_mut(4) {
                px.copy_from_slice(&[230, 10, 10, 255]);
            }
        }
    }
    let view = RgbaView::new(w as u32, h as u32, stride, &buffer).unwrap();
    assert_eq!(view.stride_bytes(), stride);
    let mut detector = Detector::new(
        &classes(&["red", "green", "blue"]),
        DetectorParams::default(),
    )
    .unwrap();
    let padded = detector.detect(&view).clone();
    assert_eq!(padded, detect(&img, &["red", "green", "blue"]));
    assert_three_markers(&padded, &centres, 0.05);
}

#[test]
fn detector_is_reusable_and_deterministic() {
    let (scene, centres) = three_marker_scene();
    let img = scene.render(8).unwrap();
    let empty = image::RgbaImage::from_pixel(30, 20, image::Rgba([50, 50, 50, 255]));
    let mut detector = Detector::new(
        &classes(&["red", "green", "blue"]),
        DetectorParams::default(),
    )
    .unwrap();
    let first = detector.detect(&RgbaView::from(&img)).clone();
    assert_three_markers(&first, &centres, 0.05);
    assert!(detector.detect(&RgbaView::from(&empty)).blobs.is_empty());
    assert_eq!(detector.detect(&RgbaView::from(&img)), &first);
    assert_eq!(detector.detections(), &first);
}

#[test]
fn steady_state_detection_and_tracking_do_not_allocate() {
    let frames = crossing_sequence();
    let mut detector = Detector::new(&classes(&["yellow"]), DetectorParams::default()).unwrap();
    let initial: Vec<[f64; 2]> = frames[0].truth.iter().flatten().copied().collect();
    let mut tracker = Tracker::new(&initial, TrackerParams::default()).unwrap();
    for frame in &frames[..3] {
        tracker.update(detector.detect(&RgbaView::from(&frame.image)).blobs_of(0));
    }
    let before = allocations();
    for frame in &frames[3..8] {
        tracker.update(detector.detect(&RgbaView::from(&frame.image)).blobs_of(0));
    }
    assert_eq!(
        allocations() - before,
        0,
        "allocations in the real-time path"
    );
    // The counter does count.
    let probe = allocations();
    drop(std::hint::black_box(vec![1u8; 16]));
    assert_eq!(allocations(), probe + 1);
}

#[test]
fn heavy_noise_everywhere_does_not_panic() {
    let mut rng = Pcg64Mcg::seed_from_u64(9);
    let mut img = image::RgbaImage::from_pixel(320, 240, image::Rgba([128, 128, 128, 255]));
    add_gaussian_noise(&mut img, 60.0, &mut rng);
    let d = detect(
        &img,
        &[
            "red", "green", "blue", "yellow", "cyan", "magenta", "orange", "purple",
        ],
    );
    assert!(d.rejected_small + d.rejected_fringe + d.blobs.len() > 100);
}

// ------------------------------------------------------- shape measures

#[test]
fn ellipse_moments_orientation_and_elongation() {
    let (a, b, angle) = (12.0, 6.0, 0.5);
    let mut scene = SyntheticFrame::new(60, 60, 50.0);
    scene.shapes.push(PixelShape::Ellipse {
        center_px: [30.4, 29.7],
        semi_axes_px: [a, b],
        angle_rad: angle,
        rgb: GREEN,
    });
    let img = scene.render(16).unwrap();
    let d = detect(&img, &["green"]);
    let blob = d.marker_status(0).measured().cloned().expect("measured");
    assert!(dist(blob.centroid_px, [30.4, 29.7]) < 0.02);
    assert!(
        (blob.semi_axes_px[0] - a).abs() < 0.1,
        "{:?}",
        blob.semi_axes_px
    );
    assert!(
        (blob.semi_axes_px[1] - b).abs() < 0.1,
        "{:?}",
        blob.semi_axes_px
    );
    assert!((blob.orientation_rad - angle).abs() < 0.01);
    assert!((blob.eccentricity - (1.0f64 - 0.25).sqrt()).abs() < 0.01);
    assert!((blob.circularity - 0.5).abs() < 0.01);
    assert!((blob.weighted_area_px / (std::f64::consts::PI * a * b) - 1.0).abs() < 0.01);
    assert_eq!(blob.solidity, 1.0);

    let mut thin = SyntheticFrame::new(60, 60, 50.0);
    thin.shapes.push(PixelShape::Ellipse {
        center_px: [30.0, 30.0],
        semi_axes_px: [15.0, 3.0],
        angle_rad: -1.0,
        rgb: GREEN,
    });
    let d = detect(&thin.render(8).unwrap(), &["green"]);
    assert!(d.blobs[0].flags.elongated);
    assert!((d.blobs[0].orientation_rad + 1.0).abs() < 0.01);
    assert!(matches!(d.marker_status(0), MarkerStatus::Rejected { .. }));
}

#[test]
fn disc_semi_axes_and_area_match_radius() {
    for r in [3.0, 7.5, 20.0] {
        let size = (2.0 * r) as u32 + 12;
        let c = f64::from(size) / 2.0 + 0.37;
        let img = SyntheticFrame::new(size, size, 60.0)
            .with_disc([c, c - 0.21], r, BLUE)
            .render(16)
            .unwrap();
        let blob = detect(&img, &["blue"]).blobs[0].clone();
        for axis in blob.semi_axes_px {
            assert!(
                (axis / r - 1.0).abs() < 0.015,
                "r={r}: {:?}",
                blob.semi_axes_px
            );
        }
        assert!((blob.weighted_area_px / (std::f64::consts::PI * r * r) - 1.0).abs() < 0.01);
        assert!(blob.eccentricity < 0.2 && blob.circularity > 0.98);
    }
}

// ------------------------------------------------------- colours

#[test]
fn hue_survives_shading_and_classes_stay_apart() {
    // Dark (shadowed) and bright versions of red, plus an orange marker.
    let img = SyntheticFrame::new(120, 40, 40.0)
        .with_disc([20.0, 20.0], 8.0, [95.0, 18.0, 12.0])
        .with_disc([60.0, 20.0], 8.0, [250.0, 60.0, 50.0])
        .with_disc([100.0, 20.0], 8.0, [240.0, 130.0, 20.0])
        .render(8)
        .unwrap();
    let d = detect(&img, &["red", "orange"]);
    let red: Vec<_> = d.blobs_of(0).collect();
    let orange: Vec<_> = d.blobs_of(1).collect();
    assert_eq!((red.len(), orange.len()), (2, 1));
    assert!(
        (red[0].centroid_px[0] - 20.0).abs() < 0.05 && (red[1].centroid_px[0] - 60.0).abs() < 0.05
    );
    assert!((orange[0].centroid_px[0] - 100.0).abs() < 0.05);
    // Hsv of the pure colours.
    let hsv = Hsv::from_rgb([255, 0, 0]);
    assert_eq!((hsv.hue_deg, hsv.saturation, hsv.value), (0.0, 1.0, 1.0));
    assert_eq!(Hsv::from_rgb([0, 0, 255]).hue_deg, 240.0);
    assert_eq!(Hsv::from_rgb([255, 0, 255]).hue_deg, 300.0);
    assert_eq!(Hsv::from_rgb([0, 0, 0]).saturation, 0.0);
    assert!(
        ColorClass::named("red")
            .unwrap()
            .accepts(Hsv::from_rgb([200, 20, 60]))
    );
    assert!(
        !ColorClass::named("red")
            .unwrap()
            .accepts(Hsv::from_rgb([200, 180, 170]))
    );
}

#[test]
fn color_specs_parse_print_and_serialize() {
    let red = ColorClass::parse("red").unwrap();
    assert_eq!((red.hue_min_deg, red.hue_max_deg), (340.0, 15.0));
    assert!(red.contains_hue(350.0) && red.contains_hue(5.0) && !red.contains_hue(30.0));
    assert!((red.hue_center_deg() - 357.5).abs() < 1e-12);
    assert_eq!(ColorClass::parse(" Blue ").unwrap().name, "blue");
    for name in ColorClass::preset_names() {
        let class = ColorClass::named(name).unwrap();
        assert_eq!(class.to_string().parse::<ColorClass>().unwrap(), class);
    }
    let tool = ColorClass::parse("tool:200-250:0.5:0.2").unwrap();
    assert_eq!(
        tool,
        ColorClass::new("tool", 200.0, 250.0, 0.5, 0.2).unwrap()
    );
    let pink = ColorClass::parse("pink:330-10").unwrap();
    assert!(pink.contains_hue(0.0) && (pink.hue_width_deg() - 40.0).abs() < 1e-12);
    assert_eq!(
        pink.min_saturation,
        servocell::vision::color::DEFAULT_MIN_SATURATION
    );
    let list = ColorClass::parse_list("red,green,tool:200-250").unwrap();
    assert_eq!(
        list.iter().map(|c| c.name.as_str()).collect::<Vec<_>>(),
        ["red", "green", "tool"]
    );

    let err = ColorClass::parse("teal").unwrap_err();
    assert!(
        matches!(err, VisionError::UnknownColor { .. }) && err.to_string().contains("\"teal\""),
        "{err}"
    );
    for bad in [
        "x:10",
        "x:10-20:0.5",
        "x:a-20",
        "x:10-20:s:0.1",
        ":10-20",
        "x,y:1-2",
        "a:b:c:d:e",
    ] {
        assert!(ColorClass::parse(bad).is_err(), "{bad}");
    }
    let err = ColorClass::parse("x:10-400").unwrap_err();
    assert!(err.to_string().contains("400"), "{err}");
    assert!(ColorClass::parse("x:10-20:1.5:0.1").is_err());
    assert!(ColorClass::parse_list("red,,blue").is_err());
    assert!(ColorClass::parse_list(" ").is_err());

    let json = serde_json::to_string(&tool).unwrap();
    assert_eq!(serde_json::from_str::<ColorClass>(&json).unwrap(), tool);
    assert!(serde_json::from_str::<ColorClass>(r#"{"name":"x","hue_min_deg":1,"hue_max_deg":2,"min_saturation":0.1,"min_value":0.1,"extra":1}"#).is_err());
    // Out-of-range values that serde accepted are caught by the detector.
    let bad: ColorClass = serde_json::from_str(
        r#"{"name":"x","hue_min_deg":400,"hue_max_deg":2,"min_saturation":0.1,"min_value":0.1}"#,
    )
    .unwrap();
    let err = Detector::new(&[bad], DetectorParams::default()).unwrap_err();
    assert!(
        matches!(err, VisionError::InvalidColorClass { .. }) && err.to_string().contains("400"),
        "{err}"
    );
}

#[test]
fn invalid_parameters_are_errors() {
    let red = classes(&["red"]);
    assert!(Detector::new(&[], DetectorParams::default()).is_err());
    let too_many: Vec<ColorClass> = (0..256).map(|_| red[0].clone()).collect();
    assert!(Detector::new(&too_many, DetectorParams::default()).is_err());
    for params in [
        DetectorParams {
            min_chroma: 0,
            ..DetectorParams::default()
        },
        DetectorParams {
            fringe_min_chroma: 30,
            ..DetectorParams::default()
        },
        DetectorParams {
            min_area_px: 0,
            ..DetectorParams::default()
        },
        DetectorParams {
            min_solidity: 1.5,
            ..DetectorParams::default()
        },
        DetectorParams {
            min_circularity: f64::NAN,
            ..DetectorParams::default()
        },
    ] {
        let err = Detector::new(&red, params.clone()).unwrap_err();
        assert!(
            matches!(err, VisionError::InvalidParameter { .. }),
            "{params:?}"
        );
    }
    for params in [
        TrackerParams {
            gate_px: 0.0,
            ..TrackerParams::default()
        },
        TrackerParams {
            max_gate_px: 1.0,
            ..TrackerParams::default()
        },
        TrackerParams {
            velocity_smoothing: 1.0,
            ..TrackerParams::default()
        },
        TrackerParams {
            merge_area_ratio: 1.0,
            ..TrackerParams::default()
        },
        TrackerParams {
            gate_growth_px_per_frame: f64::INFINITY,
            ..TrackerParams::default()
        },
    ] {
        assert!(Tracker::new(&[[0.0, 0.0]], params).is_err());
    }
    assert!(Tracker::new(&[[f64::NAN, 0.0]], TrackerParams::default()).is_err());
    let json: DetectorParams = serde_json::from_str(r#"{"min_area_px": 10}"#).unwrap();
    assert_eq!(
        json,
        DetectorParams {
            min_area_px: 10,
            ..DetectorParams::default()
        }
    );
}

// ------------------------------------------------------- PNG and report

#[test]
fn png_loader_converts_every_colour_type() {
    let dir = std::env::temp_dir().join(format!("servocell-vision-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let grey = image::GrayImage::from_pixel(3, 2, image::Luma([77]));
    grey.save(dir.join("grey.png")).unwrap();
    let rgb = image::RgbImage::from_pixel(3, 2, image::Rgb([10, 20, 30]));
    rgb.save(dir.join("rgb.png")).unwrap();
    let rgba = image::RgbaImage::from_pixel(3, 2, image::Rgba([1, 2, 3, 4]));
    rgba.save(dir.join("rgba.png")).unwrap();
    let grey16 =
        image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_pixel(3, 2, image::Luma([65535]));
    grey16.save(dir.join("grey16.png")).unwrap();
    for (file, expected) in [
        ("grey.png", [77, 77, 77, 255]),
        ("rgb.png", [10, 20, 30, 255]),
        ("rgba.png", [1, 2, 3, 4]),
        ("grey16.png", [255, 255, 255, 255]),
    ] {
        let img = load_png(dir.join(file)).unwrap();
        assert_eq!(img.dimensions(), (3, 2));
        assert!(img.pixels().all(|p| p.0 == expected), "{file}");
    }
    std::fs::write(dir.join("bad.png"), b"not a png").unwrap();
    assert!(matches!(
        load_png(dir.join("bad.png")),
        Err(ImageError::Decode { .. })
    ));
    let err = load_png(dir.join("missing.png")).unwrap_err();
    assert!(matches!(err, ImageError::Io { .. }) && err.to_string().contains("missing.png"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn detect_report_json() {
    let (scene, centres) = three_marker_scene();
    let img = scene.render(8).unwrap();
    let view = RgbaView::from(&img);
    let colors = ColorClass::parse_list("red,green,yellow").unwrap();
    let report = detect_report(&view, &colors, &DetectorParams::default(), 5).unwrap();
    let json = serde_json::to_value(&report).unwrap();
    assert_eq!(json["width"], 200);
    assert_eq!(json["colors"][0], "red:340-15:0.35:0.15");
    let blobs = json["blobs"].as_array().unwrap();
    assert_eq!(blobs.len(), 2);
    assert_eq!(blobs[0]["color"], "red");
    let u = blobs[0]["centroid"][0].as_f64().unwrap();
    let v = blobs[0]["centroid"][1].as_f64().unwrap();
    assert!(dist([u, v], centres[0]) < 0.05);
    assert_eq!(blobs[0]["bbox"].as_array().unwrap().len(), 4);
    assert!(blobs[0]["area"].as_u64().unwrap() > 300);
    assert_eq!(blobs[0]["flags"], serde_json::json!([]));
    assert_eq!(json["markers"][0]["status"], "measured");
    assert_eq!(json["markers"][2]["status"], "not_seen");
    assert_eq!(json["markers"][1]["blobs"], serde_json::json!([1]));
    assert_eq!(json["repeat"], 5);
    assert!(json["median_ms"].as_f64().unwrap() > 0.0);
    assert!(json["p99_ms"].as_f64().unwrap() >= json["median_ms"].as_f64().unwrap());

    let once =
        serde_json::to_value(detect_report(&view, &colors, &DetectorParams::default(), 1).unwrap())
            .unwrap();
    assert!(once.get("median_ms").is_none());
    assert!(matches!(
        detect_report(&view, &colors, &DetectorParams::default(), 0),
        Err(VisionError::InvalidParameter { name: "repeat", .. })
    ));
    // Marker statuses serialise with their tag.
    let status = serde_json::to_value(detect(&img, &["red"]).marker_status(0)).unwrap();
    assert_eq!(status["status"], "measured");
    assert!(status["blob"]["centroid_px"].is_array());
}

#[test]
fn timing_stats_percentiles() {
    use std::time::Duration;
    let samples: Vec<Duration> = (1..=100).rev().map(Duration::from_millis).collect();
    let stats = TimingStats::from_durations(&samples).unwrap();
    assert_eq!(
        (stats.median_ms, stats.p99_ms, stats.min_ms, stats.max_ms),
        (50.5, 99.0, 1.0, 100.0)
    );
    let one = TimingStats::from_durations(&[Duration::from_millis(3)]).unwrap();
    assert_eq!((one.median_ms, one.p99_ms), (3.0, 3.0));
    assert!(TimingStats::from_durations(&[]).is_none());
}

// ------------------------------------------------------- assignment and tracking

/// Minimum total cost over all injective row -> column maps, by brute force.
fn brute_force_cost(cost: &[f64], rows: usize, cols: usize) -> f64 {
    fn go(cost: &[f64], rows: usize, cols: usize, row: usize, used: &mut Vec<bool>) -> f64 {
        if row == rows {
            return 0.0;
        }
        let mut best = f64::INFINITY;
        for col in 0..cols {
            if !used[col] {
                used[col] = true;
                best = best.min(cost[row * cols + col] + go(cost, rows, cols, row + 1, used));
                used[col] = false;
            }
        }
        best
    }
    go(cost, rows, cols, 0, &mut vec![false; cols])
}

#[test]
fn hungarian_matches_brute_force() {
    let mut rng = Pcg64Mcg::seed_from_u64(77);
    let mut solver = servocell::vision::track::AssignmentSolver::default();
    for trial in 0..300 {
        let rows = 1 + trial % 6;
        let cols = rows + (trial / 6) % 3;
        let cost: Vec<f64> = (0..rows * cols)
            .map(|_| {
                // Integer-valued costs make ties (and so degenerate cases) common.
                if trial % 2 == 0 {
                    f64::from(rng.random_range(0..5u32))
                } else {
                    rng.random_range(-10.0..10.0)
                }
            })
            .collect();
        let assignment = solver.solve(&cost, rows, cols).unwrap().to_vec();
        let mut seen = vec![false; cols];
        for &col in &assignment {
            assert!(col < cols && !seen[col], "not injective: {assignment:?}");
            seen[col] = true;
        }
        let total: f64 = assignment
            .iter()
            .enumerate()
            .map(|(r, &c)| cost[r * cols + c])
            .sum();
        let best = brute_force_cost(&cost, rows, cols);
        assert!(
            (total - best).abs() < 1e-9,
            "trial {trial}: {total} vs optimum {best}"
        );
    }
    assert!(solver.solve(&[1.0, 2.0], 2, 1).is_err());
    assert!(solver.solve(&[1.0, 2.0, 3.0], 2, 2).is_err());
    assert!(solver.solve(&[1.0, f64::NAN, 3.0, 4.0], 2, 2).is_err());
    assert!(solver.solve(&[], 0, 0).unwrap().is_empty());
}

/// One frame of a tracking sequence: the image and the true position of
/// every marker (`None` while hidden).
struct Frame {
    image: image::RgbaImage,
    truth: Vec<Option<[f64; 2]>>,
}

fn render_markers(
    positions: &[Option<[f64; 2]>],
    radius: f64,
    noise_seed: u64,
) -> image::RgbaImage {
    let mut scene = SyntheticFrame::new(320, 240, 0.0);
    scene.background_top_left = 35.0;
    scene.background_bottom_right = 70.0;
    for p in positions.iter().flatten() {
        scene
            .shapes
            .push(PixelShape::Disc(Disc::new(*p, radius, YELLOW)));
    }
    let mut img = scene.render(8).unwrap();
    add_gaussian_noise(&mut img, 2.0, &mut Pcg64Mcg::seed_from_u64(noise_seed));
    img
}

/// Position at frame `t` of marker `i` of a moving, slowly rotating 4x4
/// target (30 px pitch), on which markers 5 and 6 swap places between
/// frames 6 and 24, passing 11 px apart.
fn crossing_position(i: u32, t: u32) -> [f64; 2] {
    let t = f64::from(t);
    let (angle, shift) = (0.008 * t, [60.0 + 1.2 * t, 50.0 + 0.6 * t]);
    let (mut x, mut y) = (30.0 * f64::from(i % 4), 30.0 * f64::from(i / 4));
    let s = ((t - 6.0) / 18.0).clamp(0.0, 1.0);
    let bulge = 5.5 * (std::f64::consts::PI * s).sin();
    if i == 5 {
        x += 30.0 * s;
        y += bulge;
    } else if i == 6 {
        x -= 30.0 * s;
        y -= bulge;
    }
    let (sin, cos) = angle.sin_cos();
    [shift[0] + x * cos - y * sin, shift[1] + x * sin + y * cos]
}

/// Frames in which marker 12 of the crossing sequence is hidden.
const HIDDEN_FRAMES: std::ops::RangeInclusive<u32> = 10..=14;

/// How many frames marker 12 has been missing at hidden frame `t`.
fn missing_since_hidden(t: usize) -> usize {
    t + 1 - *HIDDEN_FRAMES.start() as usize
}

/// 30 frames of the crossing target; marker 12 is hidden in
/// [`HIDDEN_FRAMES`].
fn crossing_sequence() -> Vec<Frame> {
    (0..30)
        .map(|t| {
            let truth: Vec<Option<[f64; 2]>> = (0..16)
                .map(|i| (i != 12 || !HIDDEN_FRAMES.contains(&t)).then(|| crossing_position(i, t)))
                .collect();
            Frame {
                image: render_markers(&truth, 4.0, u64::from(t)),
                truth,
            }
        })
        .collect()
}

#[test]
fn tracker_keeps_identities_through_crossing_loss_and_reappearance() {
    let frames = crossing_sequence();
    let initial: Vec<[f64; 2]> = frames[0]
        .truth
        .iter()
        .map(|p| {
            let p = p.unwrap();
            [p[0] + 0.7, p[1] - 0.5] // the model projection is a little off
        })
        .collect();
    let params = TrackerParams {
        gate_px: 12.0,
        max_gate_px: 18.0,
        ..TrackerParams::default()
    };
    let mut tracker = Tracker::new(&initial, params).unwrap();
    assert!(
        tracker
            .tracks()
            .iter()
            .all(|t| t.status == TrackStatus::Initialized)
    );
    let mut detector = Detector::new(&classes(&["yellow"]), DetectorParams::default()).unwrap();
    let mut closest_pass = f64::INFINITY;
    for (t, frame) in frames.iter().enumerate() {
        let detections = detector.detect(&RgbaView::from(&frame.image));
        let blobs: Vec<&Blob> = detections.blobs_of(0).collect();
        let tracks = tracker.update(blobs.iter().copied());
        for track in tracks {
            if let TrackStatus::Tracked { observation }
            | TrackStatus::Reacquired { observation, .. } = track.status
            {
                assert_eq!(track.position_px, blobs[observation].centroid_px);
            }
        }
        let (p5, p6) = (frame.truth[5].unwrap(), frame.truth[6].unwrap());
        closest_pass = closest_pass.min(dist(p5, p6));
        for (i, track) in tracks.iter().enumerate() {
            assert_eq!(track.id, i);
            match frame.truth[i] {
                Some(truth) => {
                    let expected_reacquired = i == 12 && t as u32 == HIDDEN_FRAMES.end() + 1;
                    match track.status {
                        TrackStatus::Tracked { .. } if !expected_reacquired => {}
                        TrackStatus::Reacquired { frames_missing, .. }
                            if expected_reacquired
                                && frames_missing == HIDDEN_FRAMES.clone().count() => {}
                        other => panic!("frame {t} track {i}: {other:?}"),
                    }
                    assert!(track.is_measured());
                    let err = dist(track.position_px, truth);
                    assert!(
                        err < 0.2,
                        "frame {t} track {i}: {err} px from its own marker"
                    );
                }
                None => {
                    assert_eq!(
                        track.status,
                        TrackStatus::Lost {
                            frames_missing: missing_since_hidden(t)
                        },
                        "frame {t} track {i}"
                    );
                    assert!(!track.is_measured());
                    assert_eq!(track.frames_missing(), missing_since_hidden(t));
                }
            }
        }
        // While hidden, the prediction follows the target.
        if HIDDEN_FRAMES.contains(&(t as u32)) {
            assert!(dist(tracks[12].position_px, crossing_position(12, t as u32)) < 2.0);
        }
    }
    assert!(
        closest_pass < 12.0,
        "markers 5 and 6 pass within each other's gate"
    );
    let v = tracker.tracks()[0].velocity_px_per_frame;
    assert!(
        (v[0] - 1.2).abs() < 0.3 && (v[1] - 0.6).abs() < 0.4,
        "{v:?}"
    );
}

#[test]
fn tracker_reports_merging_and_does_not_average() {
    // A and B run into each other and out the other side; C and D stay put.
    let truth_at = |t: usize| -> Vec<Option<[f64; 2]>> {
        let t = t as f64;
        vec![
            Some([100.0 + 2.0 * t, 120.0]),
            Some([160.0 - 2.0 * t, 122.0]),
            Some([60.0, 60.0]),
            Some([250.0, 180.0]),
        ]
    };
    let initial: Vec<[f64; 2]> = truth_at(0).into_iter().flatten().collect();
    let mut tracker = Tracker::new(&initial, TrackerParams::default()).unwrap();
    let mut detector = Detector::new(&classes(&["yellow"]), DetectorParams::default()).unwrap();
    let mut merged_frames = 0;
    for t in 0..30 {
        let truth = truth_at(t);
        let img = render_markers(&truth, 5.0, 1000 + t as u64);
        let detections = detector.detect(&RgbaView::from(&img));
        let blobs: Vec<Blob> = detections.blobs_of(0).cloned().collect();
        let tracks = tracker.update(&blobs).to_vec();
        let (a, b) = (truth[0].unwrap(), truth[1].unwrap());
        let gap = dist(a, b);
        if gap < 9.0 {
            // One blob for two markers: both tracks say so, and neither
            // takes the blob's (averaged) centroid as its position.
            assert_eq!(blobs.len(), 3, "frame {t}");
            let (TrackStatus::Merged { observation: oa }, TrackStatus::Merged { observation: ob }) =
                (tracks[0].status, tracks[1].status)
            else {
                panic!(
                    "frame {t} gap {gap}: {:?} {:?}",
                    tracks[0].status, tracks[1].status
                );
            };
            assert_eq!(oa, ob);
            assert!(dist(tracks[0].position_px, a) < 0.5 && dist(tracks[1].position_px, b) < 0.5);
            assert!(dist(tracks[0].position_px, blobs[oa].centroid_px) > gap / 2.0 - 0.5);
            merged_frames += 1;
        } else if gap > 13.0 {
            for (i, track) in tracks.iter().enumerate() {
                assert!(
                    track.is_measured(),
                    "frame {t} track {i}: {:?}",
                    track.status
                );
                let err = dist(track.position_px, truth[i].unwrap());
                assert!(err < 0.2, "frame {t} track {i}: {err}");
            }
        }
        assert!(tracks[2].is_measured() && tracks[3].is_measured());
    }
    assert!(merged_frames >= 3, "{merged_frames}");
    // After the crossing A is on the right of B: identities kept.
    let tracks = tracker.tracks();
    assert!(tracks[0].position_px[0] > tracks[1].position_px[0] + 50.0);
}

#[test]
fn components_are_8_connected_per_class_without_recursion_limits() {
    const RED_PX: image::Rgba<u8> = image::Rgba([210, 30, 30, 255]);
    const ORANGE_PX: image::Rgba<u8> = image::Rgba([230, 120, 20, 255]);
    let mut img = image::RgbaImage::from_pixel(200, 120, image::Rgba([50, 50, 50, 255]));
    // A "W": three arms that only join in the bottom rows.
    for v in 5..30 {
        for u in [5, 6, 20, 21, 35, 36] {
            img.put_pixel(u, v, RED_PX);
        }
    }
    for u in 5..37 {
        img.put_pixel(u, 30, RED_PX);
    }
    // A diagonal chain: connected only through corners.
    for k in 0..8 {
        img.put_pixel(60 + k, 5 + k, RED_PX);
    }
    // Red and orange squares side by side: two classes, two blobs.
    for v in 40..50 {
        for u in 60..70 {
            img.put_pixel(u, v, RED_PX);
            img.put_pixel(u + 10, v, ORANGE_PX);
        }
    }
    // A long serpentine (one blob of 2 * 55 + 54 px per turn) that would
    // overflow a naive recursive flood fill on a larger image.
    for row in 0..10u32 {
        let v = 60 + 2 * row;
        for u in 100..190 {
            img.put_pixel(u, v, RED_PX);
        }
        let u = if row % 2 == 0 { 189 } else { 100 };
        if row < 9 {
            img.put_pixel(u, v + 1, RED_PX);
        }
    }
    let params = DetectorParams {
        min_area_px: 1,
        min_solidity: 0.0,
        min_circularity: 0.0,
        ..DetectorParams::default()
    };
    let d = detect_with(&img, &["red", "orange"], params);
    let areas: Vec<(usize, usize)> = d.blobs.iter().map(|b| (b.class_index, b.area_px)).collect();
    assert_eq!(
        areas,
        [
            (0, 6 * 25 + 32),
            (0, 8),
            (0, 100),
            (1, 100),
            (0, 10 * 90 + 9)
        ],
        "{:#?}",
        d.blobs.iter().map(|b| b.bbox_px).collect::<Vec<_>>()
    );
    assert!(d.blobs[0].solidity < 0.5, "the W is far from convex");
    assert!(
        d.blobs[1].circularity < 0.05,
        "the diagonal chain is a line"
    );
}

// ------------------------------------------------------- windows

#[test]
fn a_detection_window_finds_the_same_blobs_as_the_whole_frame() {
    let (scene, centres) = three_marker_scene();
    let img = scene.render(4).unwrap();
    let view = RgbaView::from(&img);
    let mut detector = Detector::new(
        &classes(&["red", "green", "blue"]),
        DetectorParams::default(),
    )
    .unwrap();
    let whole = detector.detect(&view).clone();
    // A window around the green marker only: its blob, in frame
    // coordinates, as the whole frame measured it, to the bit.
    let window = PixelWindow::around([centres[1]], 16.0).unwrap();
    let windowed = detector
        .detect_in(&view, window, &[0, 1, 2])
        .unwrap()
        .clone();
    assert_eq!(windowed.blobs.len(), 1);
    let (inside, expected) = (&windowed.blobs[0], whole.blobs_of(1).next().unwrap());
    assert_eq!(inside.class_index, 1);
    assert_eq!(inside.area_px, expected.area_px);
    assert_eq!(inside.bbox_px, expected.bbox_px);
    assert_eq!(inside.flags, expected.flags);
    assert_eq!(format!("{inside:?}"), format!("{expected:?}"));
    // ... from any window holding it whole, whatever its corner.
    for (du, dv) in [(-7.3, 2.1), (5.6, -4.4), (0.4, 9.9), (-11.0, -11.0)] {
        let centre = [centres[1][0] + du, centres[1][1] + dv];
        let window = PixelWindow::around([centre], 24.0).unwrap();
        let windowed = detector.detect_in(&view, window, &[1]).unwrap();
        let inside = windowed.blobs_of(1).next().unwrap();
        assert_eq!(format!("{inside:?}"), format!("{expected:?}"), "{window:?}");
    }
    assert_eq!((windowed.width, windowed.height), (200, 100));
    // A window that cuts the red marker is refused.
    let cutting = PixelWindow {
        u0: 40,
        v0: 20,
        width: 40,
        height: 40,
    };
    assert!(detector.detect_in(&view, cutting, &[0]).is_none());
    // ... unless red is not needed: the cut red blob is its part inside.
    let cut_red = detector.detect_in(&view, cutting, &[1, 2]).unwrap();
    let red = cut_red.blobs_of(0).next().unwrap();
    assert!(red.area_px < whole.blobs_of(0).next().unwrap().area_px);
    // A window reaching past the frame is clamped to it.
    let past = PixelWindow::around([[195.0, 95.0]], 30.0).unwrap();
    let clamped = detector.detect_in(&view, past, &[0, 1, 2]).unwrap();
    assert!(clamped.blobs.is_empty());
}

#[test]
fn a_crop_shares_the_pixels_of_its_view() {
    let (scene, _) = three_marker_scene();
    let img = scene.render(1).unwrap();
    let view = RgbaView::from(&img);
    let crop = view.crop(30, 20, 50, 40);
    assert_eq!((crop.width(), crop.height()), (50, 40));
    for (u, v) in [(0, 0), (49, 39), (10, 25)] {
        assert_eq!(crop.pixel(u, v), view.pixel(u + 30, v + 20));
    }
    assert_eq!(crop.pixel(50, 0), None);
    let edge = view.crop(190, 90, 50, 50);
    assert_eq!((edge.width(), edge.height()), (10, 10));
    assert_eq!(view.crop(300, 0, 10, 10).width(), 0);
}
