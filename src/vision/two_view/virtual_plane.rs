//! The virtual-plane (plane-plus-parallax) estimate of the motion from
//! non-coplanar points.

use nalgebra::{Matrix3, Rotation3, Unit, Vector2, Vector3};

use super::essential::{check_epipolar_input, linear_epipolar, triangulate_depths};
use super::homography::homography_from_directions;
use super::normalisation::{check_input, normalise};
use super::rotation::nearest_rotation;
use super::{TwoViewError, TwoViewOptions};
use crate::camera::Intrinsics;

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
    /// [`HomographyEstimate::homography`](super::HomographyEstimate::homography).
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
/// [`essential_with`](super::essential_with).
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
