//! The homography of a plane: the normalised DLT, its Euclidean
//! decompositions, and the four-direction DLT the virtual plane uses.

use nalgebra::{DMatrix, Matrix3, Rotation3, Unit, Vector2, Vector3};

use super::normalisation::{check_input, hartley, normalise, null_vector};
use super::rotation::nearest_rotation;
use super::{TwoViewError, TwoViewOptions};
use crate::camera::Intrinsics;

/// The homography of a plane between the views: m ∝ H m* for every point.
#[derive(Clone, Debug, PartialEq)]
pub struct HomographyEstimate {
    /// H scaled so its middle singular value is 1 and m_cᵀ H m* > 0: then
    /// H = R + t n*ᵀ/d* exactly for a plane n*ᵀX* = d* (reference frame).
    pub homography: Matrix3<f64>,
    /// Z/Z* of each point: (H m*)_z, whichever decomposition is right.
    pub depth_ratios: Vec<f64>,
    /// Root-mean-square transfer error |π(H m*) − m| over the points, in
    /// normalised units (0 for exactly coplanar points).
    pub rms_residual: f64,
}

/// One decomposition H = R + (t/d*) n*ᵀ.
#[derive(Clone, Debug, PartialEq)]
pub struct HomographyMotion {
    /// R of `camera_from_reference`.
    pub rotation: Rotation3<f64>,
    /// t/d*: the translation over the distance of the plane from the
    /// reference centre.
    pub translation_over_distance: Vector3<f64>,
    /// The unit normal n* of the plane, reference frame (pointing away from
    /// the reference camera: n*ᵀ m* > 0 for visible points).
    pub normal: Unit<Vector3<f64>>,
}

/// The homography by the normalised DLT (Hartley normalisation, the 2n×9
/// system m × (H m*) = 0, its null vector by SVD), from pixels.
pub fn homography(
    current: &[Vector2<f64>],
    reference: &[Vector2<f64>],
    intrinsics: &Intrinsics,
) -> Result<HomographyEstimate, TwoViewError> {
    check_input(current, reference, 4)?;
    let m = normalise(current, intrinsics);
    let m_ref = normalise(reference, intrinsics);
    homography_normalised(&m, &m_ref, &TwoViewOptions::default())
}

pub(super) fn homography_fits(
    m: &[Vector3<f64>],
    m_ref: &[Vector3<f64>],
    options: &TwoViewOptions,
) -> bool {
    homography_normalised(m, m_ref, options).is_ok_and(|h| h.rms_residual < 1e-9)
}

/// [`homography`] from normalised points (z = 1).
pub fn homography_normalised(
    m: &[Vector3<f64>],
    m_ref: &[Vector3<f64>],
    options: &TwoViewOptions,
) -> Result<HomographyEstimate, TwoViewError> {
    if m.len() < 4 {
        return Err(TwoViewError::TooFewPoints {
            needed: 4,
            got: m.len(),
        });
    }
    let (t_cur, n_cur) = hartley(m);
    let (t_ref, n_ref) = hartley(m_ref);
    let mut rows = DMatrix::zeros(2 * m.len(), 9);
    for (i, (p, q)) in n_cur.iter().zip(&n_ref).enumerate() {
        // Rows of [p]× (H q) = 0 for the first two components:
        //  row 1: -p_z (h₂·q) + p_y (h₃·q) = 0
        //  row 2:  p_z (h₁·q) - p_x (h₃·q) = 0
        for j in 0..3 {
            rows[(2 * i, 3 + j)] = -p.z * q[j];
            rows[(2 * i, 6 + j)] = p.y * q[j];
            rows[(2 * i + 1, j)] = p.z * q[j];
            rows[(2 * i + 1, 6 + j)] = -p.x * q[j];
        }
    }
    let (h_normalised, ratio) = null_vector(rows).ok_or(TwoViewError::NotFinite)?;
    if !(ratio >= options.rank_tolerance) {
        return Err(TwoViewError::Degenerate { ratio });
    }
    let t_cur_inv = t_cur.try_inverse().ok_or(TwoViewError::NotFinite)?;
    let mut h = t_cur_inv * h_normalised * t_ref;
    let sigma = h.singular_values();
    let mut sorted = [sigma[0], sigma[1], sigma[2]];
    sorted.sort_by(|a, b| b.total_cmp(a));
    if !(sorted[1] > 0.0) {
        return Err(TwoViewError::Degenerate { ratio: 0.0 });
    }
    h /= sorted[1];
    let positive = m
        .iter()
        .zip(m_ref)
        .filter(|(p, q)| p.dot(&(h * *q)) > 0.0)
        .count();
    if 2 * positive < m.len() {
        h = -h;
    }
    let mut squared = 0.0;
    let mut depth_ratios = Vec::with_capacity(m.len());
    for (p, q) in m.iter().zip(m_ref) {
        let mapped = h * q;
        depth_ratios.push(mapped.z);
        let projected = if mapped.z.abs() > 1e-300 {
            mapped.xy() / mapped.z
        } else {
            Vector2::repeat(f64::MAX.sqrt())
        };
        squared += (projected - p.xy()).norm_squared();
    }
    Ok(HomographyEstimate {
        homography: h,
        depth_ratios,
        rms_residual: (squared / m.len() as f64).sqrt(),
    })
}

impl HomographyEstimate {
    /// The decompositions H = R + (t/d*) n*ᵀ with every reference point in
    /// front of the plane's visible side (n*ᵀ m* > 0): two in general, the
    /// true one and its mirror (Ma, Soatto, Košecká, Sastry, *An Invitation
    /// to 3-D Vision*, Sec. 5.3.3; equivalent to Faugeras's). Picking one of
    /// the two needs outside knowledge, such as the approximate normal
    /// ([`HomographyEstimate::closest_to_normal`]). Zero translation (H a
    /// rotation) is [`TwoViewError::ZeroTranslation`].
    pub fn decompose(
        &self,
        reference_points: &[Vector3<f64>],
    ) -> Result<Vec<HomographyMotion>, TwoViewError> {
        let motions: Vec<HomographyMotion> = self
            .decompose_all()?
            .into_iter()
            .filter(|motion| reference_points.iter().all(|q| motion.normal.dot(q) > 0.0))
            .collect();
        if motions.is_empty() {
            return Err(TwoViewError::NoCheiralSolution);
        }
        Ok(motions)
    }

    /// All four decompositions (two rotations, each normal with both signs).
    pub fn decompose_all(&self) -> Result<Vec<HomographyMotion>, TwoViewError> {
        let h = self.homography;
        let svd = (h.transpose() * h).symmetric_eigen();
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| svd.eigenvalues[b].total_cmp(&svd.eigenvalues[a]));
        let s1 = svd.eigenvalues[order[0]];
        let s3 = svd.eigenvalues[order[2]];
        if s1 - s3 < 1e-12 {
            return Err(TwoViewError::ZeroTranslation { parallax: 0.0 });
        }
        let mut v1: Vector3<f64> = svd.eigenvectors.column(order[0]).into_owned();
        let v2: Vector3<f64> = svd.eigenvectors.column(order[1]).into_owned();
        let v3: Vector3<f64> = svd.eigenvectors.column(order[2]).into_owned();
        if v1.cross(&v2).dot(&v3) < 0.0 {
            v1 = -v1;
        }
        let a = (1.0 - s3).max(0.0).sqrt();
        let b = (s1 - 1.0).max(0.0).sqrt();
        let c = (s1 - s3).sqrt();
        let u1 = (a * v1 + b * v3) / c;
        let u2 = (a * v1 - b * v3) / c;
        let mut motions = Vec::new();
        for u in [u1, u2] {
            let basis = Matrix3::from_columns(&[v2, u, v2.cross(&u)]);
            let hv2 = h * v2;
            let hu = h * u;
            let image = Matrix3::from_columns(&[hv2, hu, hv2.cross(&hu)]);
            let rotation = nearest_rotation(&(image * basis.transpose()));
            let normal = v2.cross(&u);
            let t = (h - rotation.matrix()) * normal;
            for sign in [1.0, -1.0] {
                motions.push(HomographyMotion {
                    rotation,
                    translation_over_distance: sign * t,
                    normal: Unit::new_normalize(sign * normal),
                });
            }
        }
        Ok(motions)
    }

    /// Of [`HomographyEstimate::decompose`]'s solutions, the one whose
    /// normal is closest to `normal_guess` (reference frame).
    pub fn closest_to_normal(
        &self,
        reference_points: &[Vector3<f64>],
        normal_guess: &Vector3<f64>,
    ) -> Result<HomographyMotion, TwoViewError> {
        let motions = self.decompose(reference_points)?;
        motions
            .into_iter()
            .max_by(|a, b| {
                a.normal
                    .dot(normal_guess)
                    .total_cmp(&b.normal.dot(normal_guess))
            })
            .ok_or(TwoViewError::NoCheiralSolution)
    }
}

/// The homography H with p ∝ H q for four direction pairs (DLT on the
/// exactly determined 8×9 system, Hartley-normalised on the unit sphere).
pub(super) fn homography_from_directions(
    current: &[Vector3<f64>; 4],
    reference: &[Vector3<f64>; 4],
) -> Result<Matrix3<f64>, TwoViewError> {
    let mut rows = DMatrix::zeros(8, 9);
    for (i, (p, q)) in current.iter().zip(reference).enumerate() {
        let p = p.normalize();
        let q = q.normalize();
        // Two independent rows of p × (H q) = 0: pick the two that do not
        // use p's largest component as the divisor.
        let big = p.iamax();
        let (a, b) = match big {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        // Row for component a of p × Hq ∝ p_big (h_a·q) − p_a (h_big·q) = 0.
        for (r, other) in [(2 * i, a), (2 * i + 1, b)] {
            for c in 0..3 {
                rows[(r, 3 * other + c)] = p[big] * q[c];
                rows[(r, 3 * big + c)] = -p[other] * q[c];
            }
        }
    }
    let (h, ratio) = null_vector(rows).ok_or(TwoViewError::NotFinite)?;
    if !(ratio > 1e-12) {
        return Err(TwoViewError::Degenerate { ratio });
    }
    Ok(h)
}
