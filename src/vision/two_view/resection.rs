//! The depth ratios and the rotation from an affine resection of the
//! current view against the BELIEVED 3-D reference points: the paper's
//! estimate (G∞ known), exact under intrinsic error where the virtual
//! plane's ratios are biased.
//!
//! **Why.** With believed intrinsics Â ≠ K the virtual-plane homography is
//! G = ÃHÃ⁻¹ (Ã = Â⁻¹K), and scaling it to σ₂ = 1, which is exact only for
//! a calibrated homography, divides every depth ratio by σ₂(ÃHÃ⁻¹): the
//! estimate ŵ = log(Z/Z*) is off by −log σ₂(ÃHÃ⁻¹), a bias of the rotation
//! alone (ÃRÃ⁻¹ is not orthogonal). Z/Z* is an affine, not a projective,
//! invariant: it needs the homography of the plane at infinity with its
//! scale, G∞ = ÃRÃ⁻¹ with det G∞ = 1, which the paper assumes known
//! (Malis, ECC 2001, Sec. 2.2). Two images and Â alone do not fix it
//! (docs/research/depth-ratio).
//!
//! **How.** The law also believes the reference depth Ẑ*ⱼ = c Z*ⱼ of every
//! point (one common depth error c). Then X̂ⱼ = Ẑ*ⱼ m̂*ⱼ = c Ã X*ⱼ is an
//! affine image of the true structure, and the current believed images
//! satisfy m̂ⱼ ∝ P̂ (X̂ⱼ, 1) with P̂ ∝ [ÃRÃ⁻¹ | cÃt]. A DLT resection gives
//! P̂ up to scale; det P̂₁:₃,₁:₃ = 1 fixes it, and
//!
//!   ρⱼ = Zⱼ / Z*ⱼ = (P̂ (X̂ⱼ, 1))₃ / Ẑ*ⱼ,
//!
//! exact for any Â and any common c (the third row of Ã is (0, 0, 1)), and
//! G∞ = P̂₁:₃,₁:₃ = ÃRÃ⁻¹ gives the paper's rotation estimate
//! ([`AffineResection::rotation`]). Independent per-point depth errors are
//! the estimate's weak point.

use nalgebra::{DMatrix, Matrix3, Matrix3x4, Matrix4, Rotation3, Unit, Vector3};

use super::normalisation::hartley;
use super::{TwoViewError, TwoViewOptions};

/// The fewest points a resection needs (11 unknowns, 2 equations each).
pub const RESECTION_MIN_POINTS: usize = 6;

/// The affine resection of [`affine_resection`].
#[derive(Clone, Debug, PartialEq)]
pub struct AffineResection {
    /// ρⱼ = Zⱼ/Z*ⱼ of every point, in input order.
    pub depth_ratios: Vec<f64>,
    /// G∞ = P̂₁:₃,₁:₃ = ÃRÃ⁻¹ (det 1): the homography of the plane at
    /// infinity in believed normalised coordinates.
    pub infinite_homography: Matrix3<f64>,
    /// The points left out of the fit, by index: their images were more
    /// than [`TwoViewOptions::outlier_tolerance`] off it (their ratios still
    /// come from the fit, which needs only their believed 3-D points).
    pub outliers: Vec<usize>,
}

impl AffineResection {
    /// R̂: the rotation of G∞ = ÃRÃ⁻¹, which is similar to R: the angle
    /// θ̂ = θ (tr G∞ = 1 + 2 cos θ) about the axis û = Ãu/‖Ãu‖ (G∞'s fixed
    /// direction), as Malis, ECC 2001, Section 2.2, estimates it.
    ///
    /// The sense of û: Ã = Â⁻¹K has a positive determinant, so it keeps
    /// orientations, and det[û, w, G∞w] has the sign of sin θ about the true
    /// û for any w off the axis.
    pub fn rotation(&self) -> Rotation3<f64> {
        let g = &self.infinite_homography;
        let angle = ((g.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos();
        let Some(v_t) = (g - Matrix3::identity()).svd(false, true).v_t else {
            return Rotation3::identity();
        };
        let Some(axis) = Unit::try_new(v_t.row(2).transpose(), 1e-300) else {
            return Rotation3::identity();
        };
        let off_axis = Vector3::ith(axis.iamin(), 1.0);
        let sense = Matrix3::from_columns(&[axis.into_inner(), off_axis, g * off_axis])
            .determinant()
            .signum();
        Rotation3::from_axis_angle(&axis, sense * angle)
    }
}

/// The depth ratios Zⱼ/Z*ⱼ from the current believed normalised images
/// `current` (m̂ = Â⁻¹p, z = 1), the reference ones `reference` (m̂*) and
/// the believed reference depths `reference_depths_m` (Ẑ*ⱼ), by a
/// Hartley-normalised DLT resection scaled to det P̂₁:₃,₁:₃ = 1 (module
/// docs).
///
/// Points whose images the fit misses by more than
/// `options.outlier_tolerance` are dropped, the worst first, down to
/// [`RESECTION_MIN_POINTS`] ([`AffineResection::outliers`]).
///
/// Errors: lists of different lengths, fewer than
/// [`RESECTION_MIN_POINTS`], a non-finite coordinate, a depth that is not
/// positive and finite ([`TwoViewError::BadDepth`]), reference points
/// on a plane ([`TwoViewError::Coplanar`]: a plane's points do not fix a
/// resection), a resection that loses rank for another reason, or one that
/// still misses a point with the fewest points left
/// ([`TwoViewError::Inconsistent`]).
pub fn affine_resection(
    current: &[Vector3<f64>],
    reference: &[Vector3<f64>],
    reference_depths_m: &[f64],
    options: &TwoViewOptions,
) -> Result<AffineResection, TwoViewError> {
    if current.len() != reference.len() {
        return Err(TwoViewError::MismatchedLengths {
            current: current.len(),
            reference: reference.len(),
        });
    }
    if reference_depths_m.len() != reference.len() {
        return Err(TwoViewError::DepthCount {
            points: reference.len(),
            depths: reference_depths_m.len(),
        });
    }
    let n = current.len();
    if n < RESECTION_MIN_POINTS {
        return Err(TwoViewError::TooFewPoints {
            needed: RESECTION_MIN_POINTS,
            got: n,
        });
    }
    let finite = |m: &Vector3<f64>| m.iter().all(|c| c.is_finite());
    if !current.iter().chain(reference).all(finite) {
        return Err(TwoViewError::NotFinite);
    }
    if let Some((index, &depth)) = reference_depths_m
        .iter()
        .enumerate()
        .find(|(_, z)| !(**z > 0.0 && z.is_finite()))
    {
        return Err(TwoViewError::BadDepth { index, depth });
    }
    // X̂ⱼ = Ẑ*ⱼ m̂*ⱼ (m̂* has z = 1, so X̂ⱼ's depth is Ẑ*ⱼ).
    let structure: Vec<Vector3<f64>> = reference
        .iter()
        .zip(reference_depths_m)
        .map(|(m, z)| (m / m.z) * *z)
        .collect();
    let current: Vec<Vector3<f64>> = current.iter().map(|m| m / m.z).collect();
    // The model is exact for the true correspondences, so a point it does
    // not fit is a gross outlier (a marker taken for another, or half
    // hidden). While the fit misses a point by more than the tolerance,
    // leave out the point without which the rest fit best (an outlier pulls
    // the fit, so the point the fit misses most need not be it).
    let mut inliers: Vec<usize> = (0..n).collect();
    let fit = |inliers: &[usize]| -> Result<(Matrix3x4<f64>, f64), TwoViewError> {
        let pick = |points: &[Vector3<f64>]| -> Vec<Vector3<f64>> {
            inliers.iter().map(|&j| points[j]).collect()
        };
        let projection = resect(&pick(&structure), &pick(&current), options)?;
        let residual = inliers
            .iter()
            .map(|&j| reprojection_error(&projection, &structure[j], &current[j]))
            .fold(0.0, f64::max);
        Ok((projection, residual))
    };
    let (mut projection, mut residual) = fit(&inliers)?;
    while !(residual <= options.outlier_tolerance) {
        if inliers.len() == RESECTION_MIN_POINTS {
            return Err(TwoViewError::Inconsistent { residual });
        }
        let best = (0..inliers.len())
            .filter_map(|k| {
                let mut rest = inliers.clone();
                rest.remove(k);
                fit(&rest).ok().map(|(p, r)| (rest, p, r))
            })
            .min_by(|a, b| a.2.total_cmp(&b.2))
            .ok_or(TwoViewError::Inconsistent { residual })?;
        (inliers, projection, residual) = best;
    }
    let depth_ratios = structure
        .iter()
        .zip(reference_depths_m)
        .map(|(x, z)| (projection * x.push(1.0))[2] / z)
        .collect();
    let outliers = (0..n).filter(|j| !inliers.contains(j)).collect();
    Ok(AffineResection {
        depth_ratios,
        infinite_homography: projection.fixed_view::<3, 3>(0, 0).into_owned(),
        outliers,
    })
}

/// The DLT resection of `current` (z = 1) against `structure`, scaled to
/// det P̂₁:₃,₁:₃ = 1.
fn resect(
    structure: &[Vector3<f64>],
    current: &[Vector3<f64>],
    options: &TwoViewOptions,
) -> Result<Matrix3x4<f64>, TwoViewError> {
    let (structure_from, structure_normalised) = hartley_3d(structure);
    if coplanarity(&structure_normalised) < options.rank_tolerance.sqrt() {
        return Err(TwoViewError::Coplanar);
    }
    let (image_from, image_normalised) = hartley(current);

    // m × (P X) = 0: two rows per point in the 12 entries of P, row-major.
    let mut rows = DMatrix::<f64>::zeros(2 * structure.len(), 12);
    for (j, (x, m)) in structure_normalised
        .iter()
        .zip(&image_normalised)
        .enumerate()
    {
        let x = x.push(1.0);
        for k in 0..4 {
            rows[(2 * j, k)] = x[k];
            rows[(2 * j, 8 + k)] = -m.x * x[k];
            rows[(2 * j + 1, 4 + k)] = x[k];
            rows[(2 * j + 1, 8 + k)] = -m.y * x[k];
        }
    }
    let svd = rows.svd(false, true);
    let v_t = svd.v_t.ok_or(TwoViewError::Degenerate { ratio: 0.0 })?;
    let sigma = svd.singular_values;
    let ratio = sigma[10] / sigma[0];
    if !(ratio > options.rank_tolerance) {
        return Err(TwoViewError::Degenerate { ratio });
    }
    let p = v_t.row(11);
    let projection_normalised = Matrix3x4::from_fn(|r, c| p[4 * r + c]);
    let image_to = image_from
        .try_inverse()
        .ok_or(TwoViewError::Degenerate { ratio: 0.0 })?;
    let projection = image_to * projection_normalised * structure_from;
    let det = projection.fixed_view::<3, 3>(0, 0).determinant();
    if !(det.abs() > f64::MIN_POSITIVE) || !det.is_finite() {
        return Err(TwoViewError::Degenerate { ratio: 0.0 });
    }
    // The real cube root keeps the sign: det(λP̂₁:₃) = λ³ det = 1.
    Ok(projection / det.cbrt())
}

/// How far, in normalised image units, `projection` puts the point `x`
/// from its image `m` (z = 1); infinite behind the camera.
fn reprojection_error(projection: &Matrix3x4<f64>, x: &Vector3<f64>, m: &Vector3<f64>) -> f64 {
    let image = projection * x.push(1.0);
    if !(image.z > 0.0) {
        return f64::INFINITY;
    }
    (image.xy() / image.z - m.xy()).norm()
}

/// Hartley's normalisation in 3-D: the similarity U taking the points'
/// centroid to the origin and their mean distance from it to √3, as a
/// 4×4 on homogeneous points, and the points mapped.
fn hartley_3d(points: &[Vector3<f64>]) -> (Matrix4<f64>, Vec<Vector3<f64>>) {
    let n = points.len() as f64;
    let centroid = points.iter().fold(Vector3::zeros(), |acc, x| acc + x) / n;
    let mean_distance = points.iter().map(|x| (x - centroid).norm()).sum::<f64>() / n;
    let scale = if mean_distance > 1e-300 {
        3f64.sqrt() / mean_distance
    } else {
        1.0
    };
    let mut u = Matrix4::identity() * scale;
    u[(3, 3)] = 1.0;
    u.fixed_view_mut::<3, 1>(0, 3)
        .copy_from(&(-scale * centroid));
    let mapped = points.iter().map(|x| (x - centroid) * scale).collect();
    (u, mapped)
}

/// The smallest over the largest singular value of the centred,
/// normalised points: 0 when they lie on a plane.
fn coplanarity(normalised: &[Vector3<f64>]) -> f64 {
    let scatter = normalised
        .iter()
        .fold(Matrix3::zeros(), |acc, x| acc + x * x.transpose());
    let eigen = scatter.symmetric_eigenvalues();
    let largest = eigen.max();
    if !(largest > 0.0) {
        return 0.0;
    }
    (eigen.min().max(0.0) / largest).sqrt()
}
