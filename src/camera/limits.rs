//! The bounds every camera is held to, wherever it comes from: a scenario's
//! keys, a calibration file, a hybrid sweep's case file, or Python (which
//! goes through the scenario). One set of numbers, one set of messages.
//!
//! - Image size: [`IMAGE_SIZE_PX`] on each side.
//! - Focal lengths fx, fy: [`FOCAL_PX`] pixels (a camera matrix written in
//!   metres, fx = 0.0042, is refused).
//! - Principal point cx, cy: [`principal_point_px`], at most one image
//!   size (the larger side) outside the image on either side.
//! - Skew: within ±[`MAX_SKEW_PX`].
//! - Distortion coefficients: finite and within
//!   ±[`MAX_DISTORTION_COEFFICIENT`].
//! - The lens may not fold inside the image ([`check_lens`]): its radial
//!   map must increase from the optical axis out to the image's farthest
//!   corner.
//!
//! Every failure is a [`CameraOutOfBounds`] that names the field (`fx`,
//! `cx`, `width`, `distortion.k1`, `distortion` for a fold), the value and
//! the rule; the callers add the file, key or line.

use std::f64::consts::FRAC_PI_2;
use std::ops::RangeInclusive;

use nalgebra::Vector2;
use thiserror::Error;

use super::{Distortion, Intrinsics};
use crate::input::readable;

/// Image width and height, pixels: 8 to 8192 on each side.
pub const IMAGE_SIZE_PX: RangeInclusive<u32> = 8..=8192;
/// The shortest focal length (fx, fy), pixels.
pub const MIN_FOCAL_PX: f64 = 1.0;
/// The longest focal length (fx, fy), pixels.
pub const MAX_FOCAL_PX: f64 = 100_000.0;
/// Focal lengths fx and fy, pixels: [`MIN_FOCAL_PX`] to [`MAX_FOCAL_PX`].
pub const FOCAL_PX: RangeInclusive<f64> = MIN_FOCAL_PX..=MAX_FOCAL_PX;
/// The largest skew magnitude, pixels (as large as the longest focal
/// length).
pub const MAX_SKEW_PX: f64 = MAX_FOCAL_PX;
/// The largest magnitude of a distortion coefficient (plumb_bob k1 k2 p1
/// p2 k3, fisheye k1..k4).
pub const MAX_DISTORTION_COEFFICIENT: f64 = 1e3;
/// How far out (undistorted normalised radius r = tan of the angle off the
/// optical axis) the fold check follows a plumb_bob lens: r = 1000 is
/// 89.94° off the axis. A lens still monotonic there whose r_d has not yet
/// reached the image's corner passes: what lies farther out is as good as
/// unseen.
pub const MAX_PLUMB_BOB_RADIUS: f64 = 1000.0;

/// The principal point's range (cx and cy alike), pixels: `-bound` to
/// `2 bound` with `bound` the larger of `width` and `height`, i.e. at most
/// one image size outside the image.
pub fn principal_point_px(width: u32, height: u32) -> RangeInclusive<f64> {
    let bound = f64::from(width.max(height));
    -bound..=2.0 * bound
}

/// A camera parameter outside its bounds. Displays on one line as
/// `field = value: problem`.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("{field} = {value}: {problem}")]
pub struct CameraOutOfBounds {
    /// The parameter: `width`, `height`, `fx`, `fy`, `cx`, `cy`, `skew`,
    /// `distortion.k1` (or another coefficient's name), or `distortion`
    /// for a lens that folds.
    pub field: String,
    /// The value as checked.
    pub value: String,
    /// What is wrong with it, with the bound.
    pub problem: String,
}

/// The names of a lens's coefficients in OpenCV's order, as
/// [`Distortion::coefficients`] lists them (plumb_bob: k1 k2 p1 p2 k3;
/// fisheye: k1..k4; none: none).
pub fn coefficient_names(distortion: &Distortion) -> &'static [&'static str] {
    match distortion {
        Distortion::None => &[],
        Distortion::PlumbBob { .. } => &["k1", "k2", "p1", "p2", "k3"],
        Distortion::Fisheye { .. } => &["k1", "k2", "k3", "k4"],
    }
}

/// Width and height within [`IMAGE_SIZE_PX`].
pub fn check_image_size(width: u32, height: u32) -> Result<(), CameraOutOfBounds> {
    for (field, value) in [("width", width), ("height", height)] {
        if !IMAGE_SIZE_PX.contains(&value) {
            return Err(CameraOutOfBounds {
                field: field.to_owned(),
                value: value.to_string(),
                problem: format!(
                    "must be between {} and {}",
                    IMAGE_SIZE_PX.start(),
                    IMAGE_SIZE_PX.end()
                ),
            });
        }
    }
    Ok(())
}

/// Intrinsics within bounds for a `width`×`height` image: fx and fy in
/// [`FOCAL_PX`], cx and cy in [`principal_point_px`], skew within
/// ±[`MAX_SKEW_PX`], every one finite. The first failure, in that order.
pub fn check_intrinsics(
    intrinsics: &Intrinsics,
    width: u32,
    height: u32,
) -> Result<(), CameraOutOfBounds> {
    within("fx", intrinsics.fx, FOCAL_PX, " px")?;
    within("fy", intrinsics.fy, FOCAL_PX, " px")?;
    let centre = principal_point_px(width, height);
    within("cx", intrinsics.cx, centre.clone(), " px")?;
    within("cy", intrinsics.cy, centre, " px")?;
    within("skew", intrinsics.skew, -MAX_SKEW_PX..=MAX_SKEW_PX, " px")
}

/// The image's largest normalised radius: the distance from the optical
/// axis, in normalised image coordinates (`K⁻¹` of the pixel, skew
/// included), of the farthest of the image's four corners, taken at the
/// pixel edges (u from −0.5 to `width` − 0.5, v from −0.5 to `height` − 0.5,
/// the pixel-centre convention). The image of the rectangle is a
/// parallelogram, so its farthest point is a corner. This is what the lens
/// must reach, distorted, before it may turn back.
pub fn image_radius(intrinsics: &Intrinsics, width: u32, height: u32) -> f64 {
    let (right, bottom) = (f64::from(width) - 0.5, f64::from(height) - 0.5);
    [(-0.5, -0.5), (right, -0.5), (-0.5, bottom), (right, bottom)]
        .iter()
        .map(|&(u, v)| intrinsics.normalized_from_pixel(&Vector2::new(u, v)).norm())
        .fold(0.0, f64::max)
}

/// A lens within bounds for these intrinsics and image: every coefficient
/// finite and within ±[`MAX_DISTORTION_COEFFICIENT`] (field
/// `distortion.k1` and so on), and no fold inside the image (field
/// `distortion`). Call it on intrinsics that passed [`check_intrinsics`].
///
/// **The fold check.** The distortion must be monotonic over the image's
/// radius ([`image_radius`], R below), so that every pixel has one ray:
///
/// - plumb_bob: the radial map r_d(r) = r (1 + k1 r² + k2 r⁴ + k3 r⁶) must
///   have a positive derivative 1 + 3 k1 r² + 5 k2 r⁴ + 7 k3 r⁶ for every
///   undistorted r from 0 until r_d reaches R (followed out to
///   [`MAX_PLUMB_BOB_RADIUS`]). The tangential p1, p2 are left out: they
///   shift points, they do not fold the radial map.
/// - fisheye: θ_d(θ) = θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸) must have a
///   positive derivative 1 + 3 k1 θ² + 5 k2 θ⁴ + 7 k3 θ⁶ + 9 k4 θ⁸ for θ
///   from 0 until θ_d reaches R or θ reaches π/2 (points 90° or more off
///   the axis cannot be seen).
///
/// The derivative is a polynomial in r² (θ²): its first positive root is
/// found exactly, not by sampling (the roots of its derivatives split the
/// range into monotonic pieces, each bisected to the resolution of an f64),
/// so a fold however narrow is found. The lens folds inside the image when
/// r_d (θ_d) at that root is still short of R; the message says where.
pub fn check_lens(
    distortion: &Distortion,
    intrinsics: &Intrinsics,
    width: u32,
    height: u32,
) -> Result<(), CameraOutOfBounds> {
    for (name, value) in coefficient_names(distortion)
        .iter()
        .zip(distortion.coefficients())
    {
        within(
            &format!("distortion.{name}"),
            value,
            -MAX_DISTORTION_COEFFICIENT..=MAX_DISTORTION_COEFFICIENT,
            "",
        )?;
    }
    let radius = image_radius(intrinsics, width, height);
    match fold(distortion, radius) {
        None => Ok(()),
        Some(problem) => Err(CameraOutOfBounds {
            field: "distortion".to_owned(),
            value: lens_text(distortion),
            problem,
        }),
    }
}

/// Where the lens folds inside an image of normalised radius `radius`, as
/// a message; `None` when it does not.
fn fold(distortion: &Distortion, radius: f64) -> Option<String> {
    match *distortion {
        Distortion::None => None,
        Distortion::PlumbBob { k1, k2, k3, .. } => {
            let s = first_root(
                &[1.0, 3.0 * k1, 5.0 * k2, 7.0 * k3],
                MAX_PLUMB_BOB_RADIUS * MAX_PLUMB_BOB_RADIUS,
            )?;
            let r = s.sqrt();
            let reached = r * horner(&[1.0, k1, k2, k3], s);
            (reached < radius).then(|| {
                format!(
                    "the plumb_bob lens folds back at r = {} (normalised, undistorted), having reached only r_d = {}, inside the image, whose farthest corner is at r_d = {}: r_d(r) must increase out to the image's corners",
                    short(r),
                    short(reached),
                    short(radius)
                )
            })
        }
        Distortion::Fisheye { k1, k2, k3, k4 } => {
            let s = first_root(
                &[1.0, 3.0 * k1, 5.0 * k2, 7.0 * k3, 9.0 * k4],
                FRAC_PI_2 * FRAC_PI_2,
            )?;
            let theta = s.sqrt();
            let reached = theta * horner(&[1.0, k1, k2, k3, k4], s);
            (reached < radius).then(|| {
                format!(
                    "the fisheye lens folds back at θ = {} rad ({:.1}°), having reached only θ_d = {}, inside the image, whose farthest corner is at θ_d = {} (normalised): θ_d(θ) must increase out to the image's corners or to 90°",
                    short(theta),
                    theta.to_degrees(),
                    short(reached),
                    short(radius)
                )
            })
        }
    }
}

/// A finite `value` in `range`, else the error naming `field`.
fn within(
    field: &str,
    value: f64,
    range: RangeInclusive<f64>,
    unit: &str,
) -> Result<(), CameraOutOfBounds> {
    if value.is_finite() && range.contains(&value) {
        Ok(())
    } else {
        Err(CameraOutOfBounds {
            field: field.to_owned(),
            value: readable(value),
            problem: format!(
                "must be between {} and {}{unit}",
                range.start(),
                range.end()
            ),
        })
    }
}

/// A position or radius in a fold message: three decimals, or three
/// significant digits in exponent form when that would hide it.
fn short(value: f64) -> String {
    let magnitude = value.abs();
    if value.is_finite() && value != 0.0 && !(1e-3..1e6).contains(&magnitude) {
        format!("{value:.3e}")
    } else {
        format!("{value:.3}")
    }
}

/// A lens as a scenario writes it: `{ model = "fisheye", k1 = -0.9, ... }`.
fn lens_text(distortion: &Distortion) -> String {
    let model = match distortion {
        Distortion::None => return "{ model = \"none\" }".to_owned(),
        Distortion::PlumbBob { .. } => "plumb_bob",
        Distortion::Fisheye { .. } => "fisheye",
    };
    let coefficients: Vec<String> = coefficient_names(distortion)
        .iter()
        .zip(distortion.coefficients())
        .map(|(name, value)| format!("{name} = {}", readable(value)))
        .collect();
    format!("{{ model = \"{model}\", {} }}", coefficients.join(", "))
}

/// The polynomial with ascending coefficients `c` at `x`.
fn horner(c: &[f64], x: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, a| acc * x + a)
}

/// The smallest root in (0, `upper`] of the polynomial with ascending
/// coefficients `c`, if any.
fn first_root(c: &[f64], upper: f64) -> Option<f64> {
    roots_in(c, 0.0, upper).into_iter().find(|&x| x > 0.0)
}

/// Every root from `lo` to `hi` (inclusive) of the polynomial with
/// ascending coefficients `c`, in ascending order; a root where the
/// polynomial touches zero without crossing is counted only when it is
/// exactly zero there. Between consecutive roots of the derivative (found
/// the same way) the polynomial is monotonic, so each piece holds at most
/// one root, found by bisection to adjacent floats. The zero polynomial
/// has none.
fn roots_in(c: &[f64], lo: f64, hi: f64) -> Vec<f64> {
    let Some(degree) = c.iter().rposition(|a| *a != 0.0) else {
        return Vec::new();
    };
    let c = &c[..=degree];
    match degree {
        0 => return Vec::new(),
        1 => {
            let root = -c[0] / c[1];
            return if (lo..=hi).contains(&root) {
                vec![root]
            } else {
                Vec::new()
            };
        }
        _ => {}
    }
    let derivative: Vec<f64> = c
        .iter()
        .enumerate()
        .skip(1)
        .map(|(power, a)| power as f64 * a)
        .collect();
    let mut edges = vec![lo];
    edges.extend(roots_in(&derivative, lo, hi));
    edges.push(hi);
    let mut roots: Vec<f64> = Vec::new();
    let mut push = |x: f64| {
        if roots.last() != Some(&x) {
            roots.push(x);
        }
    };
    for piece in edges.windows(2) {
        let (mut a, mut b) = (piece[0], piece[1]);
        let (at_a, at_b) = (horner(c, a), horner(c, b));
        if at_a == 0.0 {
            push(a);
        } else if at_b == 0.0 {
            push(b);
        } else if (at_a < 0.0) != (at_b < 0.0) {
            let negative_at_a = at_a < 0.0;
            for _ in 0..2000 {
                let middle = 0.5 * (a + b);
                if middle <= a || middle >= b {
                    break;
                }
                let at_middle = horner(c, middle);
                if at_middle == 0.0 {
                    (a, b) = (middle, middle);
                    break;
                }
                if (at_middle < 0.0) == negative_at_a {
                    a = middle;
                } else {
                    b = middle;
                }
            }
            push(0.5 * (a + b));
        }
    }
    roots
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 640×480 with the principal point at the centre.
    fn centred(focal_px: f64) -> Intrinsics {
        Intrinsics::centred(focal_px, 640, 480).unwrap()
    }

    fn plumb_bob(k1: f64, k2: f64, k3: f64) -> Distortion {
        Distortion::PlumbBob {
            k1,
            k2,
            p1: 0.0,
            p2: 0.0,
            k3,
        }
    }

    fn fisheye(k1: f64, k2: f64, k3: f64, k4: f64) -> Distortion {
        Distortion::Fisheye { k1, k2, k3, k4 }
    }

    /// The plumb_bob radial map r_d(r).
    fn radial(k1: f64, k2: f64, k3: f64, r: f64) -> f64 {
        let s = r * r;
        r * (1.0 + s * (k1 + s * (k2 + s * k3)))
    }

    #[test]
    fn the_image_radius_is_the_farthest_corner_normalised() {
        // 640×480 at 420 px, centred: corners 320 and 240 px off the axis.
        let r = image_radius(&centred(420.0), 640, 480);
        assert!((r - 400.0 / 420.0).abs() < 1e-12, "{r}");
        let ros = Intrinsics::new(612.5, 610.75, 318.25, 241.5, 0.0).unwrap();
        let expected = (321.25f64 / 612.5).hypot(242.0 / 610.75);
        assert!((image_radius(&ros, 640, 480) - expected).abs() < 1e-12);
    }

    #[test]
    fn the_lenses_the_tests_and_assets_use_pass() {
        // tests/data/calibration/ros_camera_info.yaml (and the OpenCV files).
        let ros = Intrinsics::new(612.5, 610.75, 318.25, 241.5, 0.0).unwrap();
        let lens = Distortion::PlumbBob {
            k1: -0.2815,
            k2: 0.0712,
            p1: 0.00041,
            p2: -0.00037,
            k3: -0.0089,
        };
        check_image_size(640, 480).unwrap();
        check_intrinsics(&ros, 640, 480).unwrap();
        check_lens(&lens, &ros, 640, 480).unwrap();
        // The README's and the stereo tests' true lens, tests/data/
        // opencv_lens_projection.json's two lenses, and the default
        // fisheye, on the 420 px stereo and 500 px wrist cameras.
        let lenses = [
            plumb_bob(-0.2, 0.05, 0.0),
            Distortion::PlumbBob {
                k1: -0.25,
                k2: 0.08,
                p1: 0.0008,
                p2: -0.0005,
                k3: -0.01,
            },
            Distortion::PlumbBob {
                k1: -0.28,
                k2: 0.07,
                p1: 0.001,
                p2: -0.0005,
                k3: 0.0,
            },
            fisheye(0.05, -0.01, 0.002, 0.0),
            fisheye(0.05, -0.02, 0.003, 0.0),
            Distortion::None,
        ];
        for focal in [420.0, 500.0] {
            let k = centred(focal);
            check_intrinsics(&k, 640, 480).unwrap();
            for lens in lenses {
                check_lens(&lens, &k, 640, 480).unwrap_or_else(|e| panic!("{lens:?}: {e}"));
            }
        }
    }

    #[test]
    fn a_fisheye_with_k1_minus_0_9_folds_inside_the_image() {
        // θ_d' = 1 − 2.7 θ² is zero at θ = 0.6086, where θ_d = 0.4057 <
        // 400/420 = 0.952: the lens turns back well inside the image.
        let error =
            check_lens(&fisheye(-0.9, 0.0, 0.0, 0.0), &centred(420.0), 640, 480).unwrap_err();
        assert_eq!(error.field, "distortion");
        assert!(error.value.contains("fisheye") && error.value.contains("-0.9"));
        let message = error.to_string();
        assert!(
            message.contains("folds back at θ = 0.609")
                && message.contains("θ_d = 0.406")
                && message.contains("0.952"),
            "{message}"
        );
        assert_eq!(message.lines().count(), 1);
    }

    #[test]
    fn a_plumb_bob_with_k1_minus_0_9_folds_inside_the_image() {
        // By hand: r_d' = 1 − 2.7 r² is zero at r = 1/√2.7 = 0.6086, where
        // r_d = 0.6086 (1 − 0.9 · 0.3704) = 0.4057; the corner of 640×480 at
        // 420 px is at 0.952. Numerically: r_d rises to 0.4057, then falls.
        let (k1, corner) = (-0.9, 400.0 / 420.0);
        let top = radial(k1, 0.0, 0.0, 1.0 / 2.7f64.sqrt());
        assert!((top - 0.40572).abs() < 1e-4, "{top}");
        assert!(radial(k1, 0.0, 0.0, 0.7) < top && radial(k1, 0.0, 0.0, 0.5) < top);
        assert!(top < corner);
        let error = check_lens(&plumb_bob(k1, 0.0, 0.0), &centred(420.0), 640, 480).unwrap_err();
        assert_eq!(error.field, "distortion");
        let message = error.to_string();
        assert!(
            message.contains("plumb_bob lens folds back at r = 0.609")
                && message.contains("r_d = 0.406")
                && message.contains("inside the image, whose farthest corner is at r_d = 0.952"),
            "{message}"
        );
    }

    #[test]
    fn a_fold_outside_the_image_or_past_90_degrees_passes() {
        // k1 = −0.9 folds at r_d = 0.406: a 40×40 image at 420 px reaches
        // only 0.067.
        check_lens(
            &plumb_bob(-0.9, 0.0, 0.0),
            &Intrinsics::centred(420.0, 40, 40).unwrap(),
            40,
            40,
        )
        .unwrap();
        // k1 = −0.3 alone folds at r = 1.054, r_d = 0.703: inside 640×480 at
        // 420 px (corner 0.952), outside it at 1000 px (corner 0.4).
        assert!(check_lens(&plumb_bob(-0.3, 0.0, 0.0), &centred(420.0), 640, 480).is_err());
        check_lens(&plumb_bob(-0.3, 0.0, 0.0), &centred(1000.0), 640, 480).unwrap();
        // With k2 = 0.05 its derivative 1 − 0.9 r² + 0.25 r⁴ has no root.
        check_lens(&plumb_bob(-0.3, 0.05, 0.0), &centred(420.0), 640, 480).unwrap();
        // A fisheye θ_d' = 1 − 0.3 θ² is zero at θ = 1.826 > π/2: no fold
        // among the points that can be seen, even on a 1 px-focal image.
        let wide = Intrinsics::centred(1.0, 640, 480).unwrap();
        check_lens(&fisheye(-0.1, 0.0, 0.0, 0.0), &wide, 640, 480).unwrap();
    }

    #[test]
    fn the_root_finder_agrees_with_a_dense_walk() {
        // Lenses drawn over the coefficient magnitudes that matter: the
        // exact check and a walk in steps of 1e-4 agree on fold or not.
        let mut state: u64 = 0x2545_f491_4f6c_dd1d;
        let mut uniform = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let corner = 400.0 / 420.0;
        for _ in 0..300 {
            let mut k = [0.0; 3];
            for value in &mut k {
                *value = (2.0 * uniform() - 1.0) * 10f64.powf(-3.0 + 3.5 * uniform());
            }
            let [k1, k2, k3] = k;
            let exact = check_lens(&plumb_bob(k1, k2, k3), &centred(420.0), 640, 480).is_err();
            let mut walked = false;
            let mut r = 0.0;
            while r < 20.0 {
                r += 1e-4;
                let s = r * r;
                if 1.0 + s * (3.0 * k1 + s * (5.0 * k2 + s * 7.0 * k3)) <= 0.0 {
                    walked = true;
                    break;
                }
                if radial(k1, k2, k3, r) >= corner {
                    break;
                }
            }
            assert_eq!(exact, walked, "k = {k:?}");
        }
    }

    #[test]
    fn out_of_range_values_are_refused_naming_the_field() {
        let k = centred(420.0);
        let with = |change: fn(&mut Intrinsics)| {
            let mut changed = k;
            change(&mut changed);
            check_intrinsics(&changed, 640, 480).unwrap_err()
        };
        // A camera matrix in metres.
        let error = with(|k| k.fx = 0.0042);
        assert_eq!(
            error.to_string(),
            "fx = 0.0042: must be between 1 and 100000 px"
        );
        assert_eq!(with(|k| k.fy = 1e-300).field, "fy");
        assert_eq!(with(|k| k.fy = 2e5).field, "fy");
        let error = with(|k| k.cx = 1e12);
        assert_eq!(
            (error.field.as_str(), error.problem.as_str()),
            ("cx", "must be between -640 and 1280 px")
        );
        assert_eq!(with(|k| k.cy = -641.0).field, "cy");
        assert_eq!(with(|k| k.skew = f64::NAN).field, "skew");
        let error = check_lens(&plumb_bob(1e200, 0.0, 0.0), &k, 640, 480).unwrap_err();
        assert_eq!(
            error.to_string(),
            "distortion.k1 = 1e200: must be between -1000 and 1000"
        );
        let error = check_lens(
            &Distortion::PlumbBob {
                k1: 0.0,
                k2: 0.0,
                p1: 0.0,
                p2: f64::INFINITY,
                k3: 0.0,
            },
            &k,
            640,
            480,
        )
        .unwrap_err();
        assert_eq!(error.field, "distortion.p2");
        assert_eq!(
            check_lens(&fisheye(0.0, 0.0, 0.0, -1e4), &k, 640, 480)
                .unwrap_err()
                .field,
            "distortion.k4"
        );
        for (width, height, field) in [(4, 480, "width"), (640, 65_536, "height")] {
            let error = check_image_size(width, height).unwrap_err();
            assert_eq!(error.field, field);
            assert_eq!(error.problem, "must be between 8 and 8192");
        }
        check_image_size(8, 8192).unwrap();
    }
}
