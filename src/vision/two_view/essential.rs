//! The essential matrix: the normalised 8-point system, its projection
//! onto the essential manifold, and the cheirality vote among its four
//! decompositions.

use nalgebra::{DMatrix, Matrix3, Rotation3, Unit, Vector2, Vector3};

use super::homography::homography_fits;
use super::normalisation::{check_input, hartley, normalise, null_vector};
use super::pure_rotation::{max_misalignment, rotation_only_normalised};
use super::{TwoViewError, TwoViewOptions};
use crate::camera::Intrinsics;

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

/// Z and Z* of one point from Z m = Z* R m* + t (least squares), or `None`
/// when the two rays are parallel.
pub(super) fn triangulate_depths(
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
pub(super) fn linear_epipolar(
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
pub(super) fn check_epipolar_input(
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
