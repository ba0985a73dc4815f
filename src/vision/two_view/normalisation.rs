//! From pixels to the normalised linear systems: m = K⁻¹p, the input
//! checks, Hartley's normalisation, and the SVD null vector that the
//! 8-point and DLT systems share.

use nalgebra::{DMatrix, Matrix3, Vector2, Vector3};

use super::TwoViewError;
use crate::camera::Intrinsics;

/// Pixels to normalised image points m = K⁻¹ p (z = 1).
pub fn normalise(pixels: &[Vector2<f64>], intrinsics: &Intrinsics) -> Vec<Vector3<f64>> {
    pixels
        .iter()
        .map(|p| intrinsics.normalized_from_pixel(p).push(1.0))
        .collect()
}

pub(super) fn check_input(
    current: &[Vector2<f64>],
    reference: &[Vector2<f64>],
    needed: usize,
) -> Result<(), TwoViewError> {
    if current.len() != reference.len() {
        return Err(TwoViewError::MismatchedLengths {
            current: current.len(),
            reference: reference.len(),
        });
    }
    if current.len() < needed {
        return Err(TwoViewError::TooFewPoints {
            needed,
            got: current.len(),
        });
    }
    if current
        .iter()
        .chain(reference)
        .any(|p| !(p.x.is_finite() && p.y.is_finite()))
    {
        return Err(TwoViewError::NotFinite);
    }
    Ok(())
}

/// Hartley's normalisation: the similarity T taking the points' centroid to
/// the origin and their mean distance from it to √2, and the points mapped.
pub(super) fn hartley(points: &[Vector3<f64>]) -> (Matrix3<f64>, Vec<Vector3<f64>>) {
    let n = points.len() as f64;
    let centroid = points.iter().fold(Vector2::zeros(), |acc, m| acc + m.xy()) / n;
    let mean_distance = points
        .iter()
        .map(|m| (m.xy() - centroid).norm())
        .sum::<f64>()
        / n;
    let scale = if mean_distance > 1e-300 {
        std::f64::consts::SQRT_2 / mean_distance
    } else {
        1.0
    };
    let t = Matrix3::new(
        scale,
        0.0,
        -scale * centroid.x,
        0.0,
        scale,
        -scale * centroid.y,
        0.0,
        0.0,
        1.0,
    );
    let mapped = points.iter().map(|m| t * m).collect();
    (t, mapped)
}

/// The right singular vector of the smallest singular value of `rows`
/// (n×9, padded to 9 rows when shorter) and σ₈/σ₁.
pub(super) fn null_vector(mut rows: DMatrix<f64>) -> Option<(Matrix3<f64>, f64)> {
    if rows.nrows() < 9 {
        let n = rows.nrows();
        rows = rows.insert_rows(n, 9 - n, 0.0);
    }
    let svd = rows.svd(false, true);
    let v_t = svd.v_t?;
    let sigma = svd.singular_values;
    // Sorted descending by `svd`.
    let s1 = sigma[0];
    if !(s1 > 0.0 && s1.is_finite()) {
        return None;
    }
    let ratio = sigma[7] / s1;
    let h = v_t.row(8);
    Some((
        Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]),
        ratio,
    ))
}
