//! Lens distortion: OpenCV's plumb_bob (Brown–Conrady, k1 k2 p1 p2 k3) and
//! fisheye (equidistant, k1..k4) models, as `cv::projectPoints` and
//! `cv::fisheye::projectPoints` apply them.
//!
//! Both map an ideal normalised image point (X/Z, Y/Z) to the distorted
//! normalised point the lens images it at; the intrinsics then take that
//! to pixels. [`Distortion::undistort`] inverts the map by fixed-point
//! iteration, as `cv::undistortPoints` does.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use super::Intrinsics;

/// A lens model. `none` is the ideal pinhole.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum Distortion {
    /// No distortion.
    #[default]
    None,
    /// OpenCV's default model (ROS `plumb_bob`): radial k1, k2, k3 and
    /// tangential p1, p2. With r² = x² + y²:
    /// `x' = x (1 + k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x y + p2 (r² + 2 x²)`,
    /// `y' = y (1 + k1 r² + k2 r⁴ + k3 r⁶) + p1 (r² + 2 y²) + 2 p2 x y`.
    PlumbBob {
        /// Radial, r².
        #[serde(default)]
        k1: f64,
        /// Radial, r⁴.
        #[serde(default)]
        k2: f64,
        /// Tangential.
        #[serde(default)]
        p1: f64,
        /// Tangential.
        #[serde(default)]
        p2: f64,
        /// Radial, r⁶.
        #[serde(default)]
        k3: f64,
    },
    /// OpenCV's fisheye model (ROS `equidistant`): with θ = atan(r),
    /// `θ_d = θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸)` and the point scaled
    /// by θ_d / r.
    Fisheye {
        /// θ².
        #[serde(default)]
        k1: f64,
        /// θ⁴.
        #[serde(default)]
        k2: f64,
        /// θ⁶.
        #[serde(default)]
        k3: f64,
        /// θ⁸.
        #[serde(default)]
        k4: f64,
    },
}

/// Fixed-point iterations of [`Distortion::undistort`].
const UNDISTORT_ITERATIONS: usize = 50;

impl Distortion {
    /// Whether the model is the ideal pinhole (every coefficient zero
    /// counts as none).
    pub fn is_none(&self) -> bool {
        self.coefficients().iter().all(|c| *c == 0.0)
    }

    /// The coefficients in OpenCV's order (plumb_bob: k1 k2 p1 p2 k3;
    /// fisheye: k1 k2 k3 k4; none: empty).
    pub fn coefficients(&self) -> Vec<f64> {
        match *self {
            Distortion::None => Vec::new(),
            Distortion::PlumbBob { k1, k2, p1, p2, k3 } => vec![k1, k2, p1, p2, k3],
            Distortion::Fisheye { k1, k2, k3, k4 } => vec![k1, k2, k3, k4],
        }
    }

    /// The ROS `distortion_model` name (`plumb_bob`, `equidistant`; `none`
    /// has none and reads as plumb_bob with zeros).
    pub fn ros_name(&self) -> &'static str {
        match self {
            Distortion::Fisheye { .. } => "equidistant",
            _ => "plumb_bob",
        }
    }

    /// The distorted normalised point of the ideal one.
    pub fn distort(&self, ideal: &Vector2<f64>) -> Vector2<f64> {
        let (x, y) = (ideal.x, ideal.y);
        match *self {
            Distortion::None => *ideal,
            Distortion::PlumbBob { k1, k2, p1, p2, k3 } => {
                let r2 = x * x + y * y;
                let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
                Vector2::new(
                    x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
                    y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
                )
            }
            Distortion::Fisheye { k1, k2, k3, k4 } => {
                let r = (x * x + y * y).sqrt();
                if r < 1e-12 {
                    return *ideal;
                }
                let theta = r.atan();
                let t2 = theta * theta;
                let theta_d = theta * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))));
                ideal * (theta_d / r)
            }
        }
    }

    /// The pinhole pixel of `pixel` as this lens with `intrinsics` imaged
    /// it: `K · undistort(K⁻¹ pixel)` (unchanged without distortion), what
    /// a law is given in place of the measured pixel.
    pub fn undistort_pixel(&self, intrinsics: &Intrinsics, pixel: &Vector2<f64>) -> Vector2<f64> {
        if self.is_none() {
            return *pixel;
        }
        intrinsics.pixel_from_normalized(&self.undistort(&intrinsics.normalized_from_pixel(pixel)))
    }

    /// The ideal normalised point the lens images at `distorted`: the
    /// inverse of [`Distortion::distort`] by fixed-point iteration (OpenCV's
    /// `undistortPoints`), exact where the model is invertible.
    pub fn undistort(&self, distorted: &Vector2<f64>) -> Vector2<f64> {
        match *self {
            Distortion::None => *distorted,
            Distortion::PlumbBob { k1, k2, p1, p2, k3 } => {
                let mut p = *distorted;
                for _ in 0..UNDISTORT_ITERATIONS {
                    let r2 = p.norm_squared();
                    let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
                    let dx = 2.0 * p1 * p.x * p.y + p2 * (r2 + 2.0 * p.x * p.x);
                    let dy = p1 * (r2 + 2.0 * p.y * p.y) + 2.0 * p2 * p.x * p.y;
                    p = Vector2::new((distorted.x - dx) / radial, (distorted.y - dy) / radial);
                }
                // The fixed point is a contraction only while the
                // distortion is mild (k1 r² well below 1, OpenCV's case);
                // past that it oscillates, and Newton takes over.
                if self.inverts(&p, distorted) {
                    p
                } else {
                    self.undistort_plumb_bob_by_newton(distorted, [k1, k2, k3], [p1, p2])
                }
            }
            Distortion::Fisheye { k1, k2, k3, k4 } => {
                let theta_d = distorted.norm();
                if theta_d < 1e-12 {
                    return *distorted;
                }
                // Newton on θ (1 + k1 θ² + ...) = θ_d, as cv::fisheye does.
                let mut theta = theta_d;
                for _ in 0..UNDISTORT_ITERATIONS {
                    let t2 = theta * theta;
                    let f = theta * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4)))) - theta_d;
                    let df =
                        1.0 + t2 * (3.0 * k1 + t2 * (5.0 * k2 + t2 * (7.0 * k3 + t2 * 9.0 * k4)));
                    let step = f / df;
                    theta -= step;
                    if step.abs() < 1e-15 {
                        break;
                    }
                }
                distorted * (theta.tan() / theta_d)
            }
        }
    }
}

impl Distortion {
    /// Whether `ideal` is where the lens images `distorted`, to 1e-12
    /// (relative to the point's radius, at least 1).
    fn inverts(&self, ideal: &Vector2<f64>, distorted: &Vector2<f64>) -> bool {
        let residual = (self.distort(ideal) - distorted).norm();
        residual.is_finite() && residual <= 1e-12 * distorted.norm().max(1.0)
    }

    /// plumb_bob's inverse where the fixed point does not converge: the
    /// radius first, by Newton safeguarded by bisection on the radial map
    /// r (1 + k1 r² + k2 r⁴ + k3 r⁶), which is increasing out to the image's
    /// corners for every lens that passes the fold check
    /// ([`super::limits::check_lens`]); then Newton on the whole map, the
    /// tangential terms included, from there.
    fn undistort_plumb_bob_by_newton(
        &self,
        distorted: &Vector2<f64>,
        [k1, k2, k3]: [f64; 3],
        [p1, p2]: [f64; 2],
    ) -> Vector2<f64> {
        let r_d = distorted.norm();
        if r_d < 1e-300 {
            return *distorted;
        }
        let radial_map = |r: f64| {
            let s = r * r;
            r * (1.0 + s * (k1 + s * (k2 + s * k3)))
        };
        let slope = |r: f64| {
            let s = r * r;
            1.0 + s * (3.0 * k1 + s * (5.0 * k2 + s * 7.0 * k3))
        };
        let (mut lo, mut hi) = (0.0, r_d);
        while radial_map(hi) < r_d && hi < super::limits::MAX_PLUMB_BOB_RADIUS {
            lo = hi;
            hi *= 2.0;
        }
        let mut r = 0.5 * (lo + hi);
        for _ in 0..UNDISTORT_ITERATIONS * 4 {
            let f = radial_map(r) - r_d;
            if f > 0.0 {
                hi = r;
            } else {
                lo = r;
            }
            let newton = r - f / slope(r);
            r = if newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
            if hi - lo <= f64::EPSILON * hi || f == 0.0 {
                break;
            }
        }
        let mut p = distorted * (r / r_d);
        for _ in 0..UNDISTORT_ITERATIONS {
            let residual = self.distort(&p) - distorted;
            if residual.norm() <= 1e-15 * r_d.max(1.0) {
                break;
            }
            let (x, y) = (p.x, p.y);
            let s = x * x + y * y;
            let radial = 1.0 + s * (k1 + s * (k2 + s * k3));
            let d_radial = k1 + s * (2.0 * k2 + s * 3.0 * k3);
            let xx = radial + 2.0 * x * x * d_radial + 2.0 * p1 * y + 6.0 * p2 * x;
            let xy = 2.0 * x * y * d_radial + 2.0 * p1 * x + 2.0 * p2 * y;
            let yy = radial + 2.0 * y * y * d_radial + 6.0 * p1 * y + 2.0 * p2 * x;
            let determinant = xx * yy - xy * xy;
            if determinant.abs() < 1e-300 {
                break;
            }
            p -= Vector2::new(
                (yy * residual.x - xy * residual.y) / determinant,
                (xx * residual.y - xy * residual.x) / determinant,
            );
        }
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn undistort_inverts_distort() {
        let models = [
            Distortion::PlumbBob {
                k1: -0.28,
                k2: 0.07,
                p1: 0.001,
                p2: -0.0005,
                k3: 0.0,
            },
            Distortion::Fisheye {
                k1: 0.05,
                k2: -0.01,
                k3: 0.002,
                k4: 0.0,
            },
        ];
        for model in models {
            for ideal in [Vector2::new(0.3, -0.2), Vector2::new(-0.55, 0.4)] {
                let back = model.undistort(&model.distort(&ideal));
                assert!(
                    (back - ideal).norm() < 1e-10,
                    "{model:?}: {back} vs {ideal}"
                );
            }
        }
        assert!(Distortion::None.is_none());
    }

    #[test]
    fn a_strong_lens_that_does_not_fold_is_inverted_too() {
        // k1 = 900 (within the bounds, monotonic): the fixed point
        // oscillates from k1 r² > 1 on, and used to return where it
        // stopped, as if undistorted.
        let lens = Distortion::PlumbBob {
            k1: 900.0,
            k2: 0.0,
            p1: 0.0005,
            p2: -0.0003,
            k3: 0.0,
        };
        for ideal in [
            Vector2::new(0.01, -0.02),
            Vector2::new(0.1, 0.05),
            Vector2::new(-0.2, 0.3),
        ] {
            let distorted = lens.distort(&ideal);
            let back = lens.undistort(&distorted);
            assert!((back - ideal).norm() < 1e-9, "{back} vs {ideal}");
        }
    }
}
