//! Two-view geometry: the essential matrix (normalised 8-point algorithm)
//! and the homography of a plane (normalised DLT), with their
//! decompositions into rotation, translation direction and depth ratios.
//!
//! **Conventions.** Two views of the same rigid points: the REFERENCE view
//! (the paper's F*) and the CURRENT view (F). A point with reference-frame
//! coordinates X* has current coordinates X = R X* + t, i.e. (R, t) is
//! `camera_from_reference` (the paper's eqs. (1)-(2)). Points enter as
//! pixels and are turned into normalised coordinates m = K̂⁻¹ p with the
//! intrinsics the caller passes: with BELIEVED intrinsics K̂ ≠ K the
//! estimate is the one a controller can actually compute (the paper's
//! Section 2.2, with m̂ = Ã m, Ã = K̂⁻¹K).
//!
//! **Outputs.** The rotation R, the unit direction of t, and the depth
//! ratio Z/Z* of every point (Z in the current view, Z* in the reference
//! view), which is scale-free.
//!
//! **Degeneracies** are detected and returned as [`TwoViewError`], never as
//! NaN: too few points, non-finite input, zero translation (every
//! correspondence is explained by a rotation alone, so there are no
//! epipolar constraints), coplanar points for the essential matrix (the
//! 8-point system loses rank), collinear or repeated points for the
//! homography, and no decomposition with the points in front of both views.

// `!(x > 0.0)` is deliberate throughout: it is also true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use nalgebra::{DMatrix, Matrix3, Rotation3, Unit, Vector2, Vector3};
use thiserror::Error;

use crate::camera::Intrinsics;

/// Why two views gave no estimate.
#[derive(Debug, Error, Clone, Copy, PartialEq)]
pub enum TwoViewError {
    /// Fewer correspondences than the algorithm needs.
    #[error("{got} point correspondences, at least {needed} needed")]
    TooFewPoints {
        /// The minimum (8 for the essential matrix, 4 for a homography).
        needed: usize,
        /// How many were given.
        got: usize,
    },
    /// The two point lists differ in length.
    #[error("{current} current points but {reference} reference points")]
    MismatchedLengths {
        /// Current points given.
        current: usize,
        /// Reference points given.
        reference: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("a point coordinate is not finite")]
    NotFinite,
    /// A rotation alone explains every correspondence (largest bearing
    /// misalignment `parallax` rad below the tolerance): the translation is
    /// zero, and with it the epipolar geometry. [`rotation_only`] still
    /// gives the rotation.
    #[error("zero translation: a pure rotation explains all points (parallax {parallax:.2e} rad)")]
    ZeroTranslation {
        /// The largest angle between a current bearing and the rotated
        /// reference bearing, rad.
        parallax: f64,
    },
    /// The points lie on a plane (a homography explains them), so the
    /// 8-point system has a null space of dimension > 1.
    #[error("the points are coplanar: the essential matrix is not determined (use a homography)")]
    Coplanar,
    /// The linear system lost rank for another reason (repeated or collinear
    /// points): `ratio` is its second-smallest singular value over its
    /// largest.
    #[error("degenerate configuration (singular value ratio {ratio:.2e})")]
    Degenerate {
        /// σ₈/σ₁ of the essential system, σ₈/σ₁ of the homography system.
        ratio: f64,
    },
    /// No decomposition puts the points in front of both views.
    #[error("no decomposition puts the points in front of both views")]
    NoCheiralSolution,
}

/// Tolerances of the degeneracy tests.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoViewOptions {
    /// A linear system whose second-smallest singular value is below this
    /// fraction of its largest is degenerate.
    pub rank_tolerance: f64,
    /// Zero translation is declared when every current bearing is within
    /// this angle (rad) of its reference bearing rotated by the best pure
    /// rotation.
    pub parallax_tolerance: f64,
}

impl Default for TwoViewOptions {
    fn default() -> Self {
        Self {
            rank_tolerance: 1e-10,
            parallax_tolerance: 1e-11,
        }
    }
}

/// The essential matrix and the motion it decomposes into.
#[derive(Clone, Debug, PartialEq)]
pub struct EssentialEstimate {
    /// E with m_cᵀ E m* = 0 for every correspondence, on the essential
    /// manifold (singular values 1, 1, 0).
    pub essential: Matrix3<f64>,
    /// R of `camera_from_reference`.
    pub rotation: Rotation3<f64>,
    /// The direction of t of `camera_from_reference`.
    pub translation_direction: Unit<Vector3<f64>>,
    /// Z/Z* of each point, in input order.
    pub depth_ratios: Vec<f64>,
    /// How many points the chosen decomposition puts in front of both views
    /// (the cheirality vote it won).
    pub in_front: usize,
}

/// A pure rotation fitted to the bearings, and how far from pure the motion is.
#[derive(Clone, Debug, PartialEq)]
pub struct RotationOnlyEstimate {
    /// R of `camera_from_reference` best aligning the bearings.
    pub rotation: Rotation3<f64>,
    /// Z/Z* of each point assuming t = 0: (R m*)_z.
    pub depth_ratios: Vec<f64>,
    /// The largest angle between a current bearing and its rotated
    /// reference bearing, rad (zero for a pure rotation).
    pub parallax: f64,
}

/// Pixels to normalised image points m = K⁻¹ p (z = 1).
pub fn normalise(pixels: &[Vector2<f64>], intrinsics: &Intrinsics) -> Vec<Vector3<f64>> {
    pixels
        .iter()
        .map(|p| intrinsics.normalized_from_pixel(p).push(1.0))
        .collect()
}

fn check_input(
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
fn hartley(points: &[Vector3<f64>]) -> (Matrix3<f64>, Vec<Vector3<f64>>) {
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
fn null_vector(mut rows: DMatrix<f64>) -> Option<(Matrix3<f64>, f64)> {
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

/// The rotation R maximising Σ b_iᵀ R b*_i (orthogonal Procrustes), with
/// b, b* unit bearings.
fn procrustes(current: &[Vector3<f64>], reference: &[Vector3<f64>]) -> Rotation3<f64> {
    let mut correlation = Matrix3::zeros();
    for (m, m_ref) in current.iter().zip(reference) {
        correlation += m.normalize() * m_ref.normalize().transpose();
    }
    nearest_rotation(&correlation)
}

/// The rotation nearest to `m` in the Frobenius norm (U diag(1,1,det) Vᵀ).
fn nearest_rotation(m: &Matrix3<f64>) -> Rotation3<f64> {
    let svd = m.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Rotation3::identity();
    };
    let d = (u * v_t).determinant().signum();
    let r = u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * v_t;
    Rotation3::from_matrix_unchecked(r)
}

fn max_misalignment(
    current: &[Vector3<f64>],
    reference: &[Vector3<f64>],
    rotation: &Rotation3<f64>,
) -> f64 {
    current
        .iter()
        .zip(reference)
        .map(|(m, m_ref)| {
            let a = m.normalize();
            let b = rotation * m_ref.normalize();
            a.cross(&b).norm().atan2(a.dot(&b))
        })
        .fold(0.0, f64::max)
}

/// The best pure rotation between the views (Procrustes on the bearings)
/// and the depth ratios it implies, from pixels and intrinsics. Needs one
/// point; meaningful when the translation is (near) zero.
pub fn rotation_only(
    current: &[Vector2<f64>],
    reference: &[Vector2<f64>],
    intrinsics: &Intrinsics,
) -> Result<RotationOnlyEstimate, TwoViewError> {
    check_input(current, reference, 1)?;
    let m = normalise(current, intrinsics);
    let m_ref = normalise(reference, intrinsics);
    Ok(rotation_only_normalised(&m, &m_ref))
}

fn rotation_only_normalised(m: &[Vector3<f64>], m_ref: &[Vector3<f64>]) -> RotationOnlyEstimate {
    let rotation = procrustes(m, m_ref);
    let parallax = max_misalignment(m, m_ref, &rotation);
    let depth_ratios = m_ref.iter().map(|p| (rotation * p).z).collect();
    RotationOnlyEstimate {
        rotation,
        depth_ratios,
        parallax,
    }
}

/// Z and Z* of one point from Z m = Z* R m* + t (least squares), or `None`
/// when the two rays are parallel.
fn triangulate_depths(
    m: &Vector3<f64>,
    m_ref: &Vector3<f64>,
    rotation: &Rotation3<f64>,
    t: &Vector3<f64>,
) -> Option<(f64, f64)> {
    let a = *m;
    let b = -(rotation * m_ref);
    let (aa, ab, bb) = (a.dot(&a), a.dot(&b), b.dot(&b));
    let (at, bt) = (a.dot(t), b.dot(t));
    let det = aa * bb - ab * ab;
    if !(det > 1e-24 * aa * bb) {
        return None;
    }
    let z = (bb * at - ab * bt) / det;
    let z_ref = (aa * bt - ab * at) / det;
    Some((z, z_ref))
}

/// The linear (Hartley-normalised 8-point) solution F of m_cᵀ F m* = 0,
/// before any projection, with the rank test of [`essential_with`].
fn linear_epipolar(
    m: &[Vector3<f64>],
    m_ref: &[Vector3<f64>],
    options: &TwoViewOptions,
) -> Result<Matrix3<f64>, TwoViewError> {
    let (t_cur, n_cur) = hartley(m);
    let (t_ref, n_ref) = hartley(m_ref);
    let rows = DMatrix::from_fn(m.len(), 9, |i, j| n_cur[i][j / 3] * n_ref[i][j % 3]);
    let (f_normalised, ratio) = null_vector(rows).ok_or(TwoViewError::NotFinite)?;
    if !(ratio >= options.rank_tolerance) {
        return Err(if homography_fits(m, m_ref, options) {
            TwoViewError::Coplanar
        } else {
            TwoViewError::Degenerate { ratio }
        });
    }
    Ok(t_cur.transpose() * f_normalised * t_ref)
}

/// The essential matrix between the views by the normalised 8-point
/// algorithm, projected onto the essential manifold and decomposed, with
/// default tolerances ([`essential_with`]).
pub fn essential(
    current: &[Vector2<f64>],
    reference: &[Vector2<f64>],
    intrinsics: &Intrinsics,
) -> Result<EssentialEstimate, TwoViewError> {
    essential_with(current, reference, intrinsics, &TwoViewOptions::default())
}

/// [`essential`] with explicit tolerances.
///
/// 1. m = K⁻¹p; zero translation is tested first (the best pure rotation
///    aligns every bearing within `parallax_tolerance`).
/// 2. Hartley normalisation of each view, the n×9 system m_cᵀ E m* = 0,
///    its null vector by SVD; σ₈/σ₁ below `rank_tolerance` means a null
///    space of dimension ≥ 2 (coplanar points when a homography explains
///    them, [`TwoViewError::Coplanar`]; else [`TwoViewError::Degenerate`]).
/// 3. Denormalise, project onto the essential manifold: E = U diag(1,1,0)Vᵀ.
/// 4. The four (R, t) = (U W Vᵀ or U Wᵀ Vᵀ, ±u₃); the cheirality vote
///    keeps the one putting most points in front of both views (ties broken
///    by the bearing alignment of R), and the depth ratios come from
///    triangulating each point with it.
pub fn essential_with(
    current: &[Vector2<f64>],
    reference: &[Vector2<f64>],
    intrinsics: &Intrinsics,
    options: &TwoViewOptions,
) -> Result<EssentialEstimate, TwoViewError> {
    check_input(current, reference, 8)?;
    let m = normalise(current, intrinsics);
    let m_ref = normalise(reference, intrinsics);
    essential_normalised(&m, &m_ref, options)
}

/// The checks every epipolar estimate needs: matching lengths, at least
/// eight points, and enough parallax that the translation is not zero.
fn check_epipolar_input(
    m: &[Vector3<f64>],
    m_ref: &[Vector3<f64>],
    options: &TwoViewOptions,
) -> Result<(), TwoViewError> {
    if m.len() != m_ref.len() {
        return Err(TwoViewError::MismatchedLengths {
            current: m.len(),
            reference: m_ref.len(),
        });
    }
    if m.len() < 8 {
        return Err(TwoViewError::TooFewPoints {
            needed: 8,
            got: m.len(),
        });
    }
    let pure = rotation_only_normalised(m, m_ref);
    if pure.parallax < options.parallax_tolerance {
        return Err(TwoViewError::ZeroTranslation {
            parallax: pure.parallax,
        });
    }
    Ok(())
}

/// The essential matrix from normalised points (z = 1), see [`essential_with`].
pub fn essential_normalised(
    m: &[Vector3<f64>],
    m_ref: &[Vector3<f64>],
    options: &TwoViewOptions,
) -> Result<EssentialEstimate, TwoViewError> {
    check_epipolar_input(m, m_ref, options)?;
    let e = linear_epipolar(m, m_ref, options)?;
    let svd = e.svd(true, true);
    let (Some(mut u), Some(mut v_t)) = (svd.u, svd.v_t) else {
        return Err(TwoViewError::NotFinite);
    };
    if u.determinant() < 0.0 {
        u = -u;
    }
    if v_t.determinant() < 0.0 {
        v_t = -v_t;
    }
    let essential = u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 0.0)) * v_t;
    let w = Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    let rotations = [
        Rotation3::from_matrix_unchecked(u * w * v_t),
        Rotation3::from_matrix_unchecked(u * w.transpose() * v_t),
    ];
    let t0: Vector3<f64> = u.column(2).into_owned();
    let mut best: Option<(usize, f64, Rotation3<f64>, Vector3<f64>)> = None;
    for rotation in rotations {
        let alignment = max_misalignment(m, m_ref, &rotation);
        for t in [t0, -t0] {
            let votes = m
                .iter()
                .zip(m_ref)
                .filter(|(p, p_ref)| {
                    triangulate_depths(p, p_ref, &rotation, &t)
                        .is_some_and(|(z, z_ref)| z > 0.0 && z_ref > 0.0)
                })
                .count();
            let better = match &best {
                None => true,
                Some((best_votes, best_alignment, _, _)) => {
                    votes > *best_votes || (votes == *best_votes && alignment < *best_alignment)
                }
            };
            if better {
                best = Some((votes, alignment, rotation, t));
            }
        }
    }
    let Some((in_front, _, rotation, t)) = best.filter(|(votes, ..)| *votes > 0) else {
        return Err(TwoViewError::NoCheiralSolution);
    };
    let depth_ratios = m
        .iter()
        .zip(m_ref)
        .map(
            |(p, p_ref)| match triangulate_depths(p, p_ref, &rotation, &t) {
                Some((z, z_ref)) if z_ref.abs() > 1e-300 && (z / z_ref).is_finite() => z / z_ref,
                // A point on the baseline (at an epipole) cannot be
                // triangulated: fall back on the rotation-only ratio.
                _ => (rotation * p_ref).z,
            },
        )
        .collect();
    Ok(EssentialEstimate {
        essential,
        rotation,
        translation_direction: Unit::new_normalize(t),
        depth_ratios,
        in_front,
    })
}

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

fn homography_fits(m: &[Vector3<f64>], m_ref: &[Vector3<f64>], options: &TwoViewOptions) -> bool {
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

/// θu of a rotation (axis times angle in [0, π]), robust near 0 and π
/// (through the unit quaternion).
pub fn theta_u(rotation: &Rotation3<f64>) -> Vector3<f64> {
    nalgebra::UnitQuaternion::from_rotation_matrix(rotation).scaled_axis()
}

/// The plane-plus-parallax estimate of [`virtual_plane`].
#[derive(Clone, Debug, PartialEq)]
pub struct VirtualPlaneEstimate {
    /// R of `camera_from_reference`: the rotation nearest to the virtual
    /// plane's homography across the epipole ([`virtual_plane`], step 3).
    pub rotation: Rotation3<f64>,
    /// The direction of t of `camera_from_reference`.
    pub translation_direction: Unit<Vector3<f64>>,
    /// Z/Z* of each point, in input order.
    pub depth_ratios: Vec<f64>,
    /// The homography of the virtual plane, scaled as in
    /// [`HomographyEstimate::homography`].
    pub homography: Matrix3<f64>,
    /// The three points spanning the virtual plane.
    pub plane_points: [usize; 3],
}

/// The three points whose reference images span the largest triangle.
fn widest_triangle(m_ref: &[Vector3<f64>]) -> [usize; 3] {
    let n = m_ref.len();
    let mut best = (0.0, [0, 1, 2]);
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                let area = (m_ref[j] - m_ref[i]).cross(&(m_ref[k] - m_ref[i])).norm();
                if area > best.0 {
                    best = (area, [i, j, k]);
                }
            }
        }
    }
    best.1
}

/// The rotation, translation direction and depth ratios from non-coplanar
/// points by the virtual-plane scheme of Malis, Chaumette and Boudet
/// (*2 1/2 D visual servoing with respect to unknown objects through a new
/// estimation scheme of camera displacement*, IJCV 2000):
///
/// 1. the epipolar matrix F̂ of the points in the given coordinates
///    (normalised 8-point, no projection onto the essential manifold), and
///    its epipoles ê* (reference) and ê (current);
/// 2. the homography Ĥ of the virtual plane through the three points with
///    the widest reference triangle, from those three correspondences and
///    ê* ↦ ê (every plane's homography maps the epipoles);
/// 3. Ĥ scaled to a middle singular value of 1 (sign: the plane points in
///    front), and R̂ the rotation nearest to (I − ê êᵀ) Ĥ, with t̂ = ±ê
///    (the sign that triangulates the points in front);
/// 4. each point's ratio ρ = Z/Z* from plane plus parallax,
///    ρ m = Ĥ m* + κ ê (least squares in ρ and κ).
///
/// **Why step 3 uses the epipole as a constraint.** Every plane's
/// homography is H = R + t n*ᵀ/d* with t ∝ ê, so the rows of H across the
/// epipole, (I − ê êᵀ) H = (I − ê êᵀ) R, are those of R, and R is the only
/// rotation that fits them: (I − ê êᵀ) Q = I − ê êᵀ for an orthogonal Q
/// leaves only Q = I and the reflection I − 2 ê êᵀ, whose determinant is
/// −1. The Euclidean decomposition of H instead has two solutions with the
/// plane in front, the true one and its mirror (whose translation is not
/// along ê), and needs a choice between them. With believed intrinsics, in m̂ = Ã m, Ĥ = Ã H Ã⁻¹ is not a
/// Euclidean homography and neither decomposition has its translation along
/// ê: under the paper's Section 4 errors the two solutions' alignments with
/// ê stay within a few hundredths of each other for seconds, so choosing the
/// better aligned one at every image flipped between two rotations 5° to 20°
/// apart and the commands chattered (issue #6); following the previous
/// choice (in rotation, in normal, or with hysteresis on the alignment)
/// either kept a choice the epipole had ruled out or was driven back and
/// forth by the loop itself. (I − ê êᵀ) Ĥ = (I − ê êᵀ) Ã R Ã⁻¹ holds for
/// any Ã, so R̂ is unique, continuous in the images, and exact when Ã = I.
///
/// With the BELIEVED intrinsics this is the estimate Section 2.2 of the
/// hybrid paper reasons about: in m̂ = Ã m the homography is Ĥ = Ã H Ã⁻¹,
/// similar to the true Euclidean one, and it tends to Ã R Ã⁻¹ as the
/// translation vanishes. (An "essential" matrix from miscalibrated points,
/// Ã⁻ᵀ E Ã⁻¹, is congruent rather than similar to E, and its projection
/// onto the essential manifold gives far worse rotations and ratios under
/// the paper's 50 % intrinsic errors; see NOTES.md.) Same degeneracies as
/// [`essential_with`].
pub fn virtual_plane(
    current: &[Vector2<f64>],
    reference: &[Vector2<f64>],
    intrinsics: &Intrinsics,
) -> Result<VirtualPlaneEstimate, TwoViewError> {
    check_input(current, reference, 8)?;
    let m = normalise(current, intrinsics);
    let m_ref = normalise(reference, intrinsics);
    virtual_plane_normalised(&m, &m_ref, &TwoViewOptions::default())
}

/// [`virtual_plane`] from normalised points (z = 1).
pub fn virtual_plane_normalised(
    m: &[Vector3<f64>],
    m_ref: &[Vector3<f64>],
    options: &TwoViewOptions,
) -> Result<VirtualPlaneEstimate, TwoViewError> {
    check_epipolar_input(m, m_ref, options)?;
    let f = linear_epipolar(m, m_ref, options)?;
    let svd = f.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(TwoViewError::NotFinite);
    };
    // Sorted descending: the third singular vectors span the null spaces.
    let epipole: Vector3<f64> = u.column(2).into_owned();
    let epipole_ref: Vector3<f64> = v_t.row(2).transpose();
    let plane_points = widest_triangle(m_ref);
    let [i, j, k] = plane_points;
    // An epipole at infinity has z ≈ 0: keep it homogeneous by scaling it
    // to unit norm, which the DLT accepts (it only needs directions).
    let current4 = [m[i], m[j], m[k], epipole];
    let reference4 = [m_ref[i], m_ref[j], m_ref[k], epipole_ref];
    let h = homography_from_directions(&current4, &reference4)?;
    // Scale: middle singular value 1; sign: the plane points in front.
    let sigma = h.singular_values();
    let mut sorted = [sigma[0], sigma[1], sigma[2]];
    sorted.sort_by(|a, b| b.total_cmp(a));
    if !(sorted[1] > 0.0 && sorted[1].is_finite()) {
        return Err(TwoViewError::Degenerate { ratio: 0.0 });
    }
    let mut h = h / sorted[1];
    if [i, j, k]
        .iter()
        .filter(|&&p| m[p].dot(&(h * m_ref[p])) > 0.0)
        .count()
        < 2
    {
        h = -h;
    }
    // H a rotation (to rounding): no translation to estimate; the caller
    // falls back to the pure rotation, as for the parallax test above.
    let squared_singular = (h.transpose() * h).symmetric_eigen().eigenvalues;
    if squared_singular.max() - squared_singular.min() < 1e-12 {
        return Err(TwoViewError::ZeroTranslation { parallax: 0.0 });
    }
    let e_unit = epipole.normalize();
    // Step 3: Ĥ = M + ê wᵀ with M the image of R, so the rows of Ĥ across
    // ê are those of M: R̂ is the rotation nearest to (I − ê êᵀ) Ĥ.
    let across_epipole = Matrix3::identity() - e_unit * e_unit.transpose();
    let rotation = nearest_rotation(&(across_epipole * h));
    // The sign of t̂ = ±ê: the one that triangulates more points in front
    // of both views.
    let votes: i64 = m
        .iter()
        .zip(m_ref)
        .map(
            |(p, q)| match triangulate_depths(p, q, &rotation, &e_unit) {
                Some((z, z_ref)) if z > 0.0 && z_ref > 0.0 => 1,
                Some((z, z_ref)) if z < 0.0 && z_ref < 0.0 => -1,
                _ => 0,
            },
        )
        .sum();
    let t_unit = if votes >= 0 { e_unit } else { -e_unit };
    let parallax_direction = t_unit;
    let depth_ratios = m
        .iter()
        .zip(m_ref)
        .map(|(p, q)| {
            let mapped = h * q;
            // ρ p − κ t̂ = H q, least squares in (ρ, κ).
            let d = &parallax_direction;
            let (pp, pt, tt) = (p.dot(p), p.dot(d), d.dot(d));
            let (ph, th) = (p.dot(&mapped), d.dot(&mapped));
            let det = pp * tt - pt * pt;
            if det > 1e-18 * pp * tt {
                (tt * ph - pt * th) / det
            } else {
                mapped.z
            }
        })
        .collect();
    Ok(VirtualPlaneEstimate {
        rotation,
        translation_direction: Unit::new_normalize(t_unit),
        depth_ratios,
        homography: h,
        plane_points,
    })
}

/// The homography H with p ∝ H q for four direction pairs (DLT on the
/// exactly determined 8×9 system, Hartley-normalised on the unit sphere).
fn homography_from_directions(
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
