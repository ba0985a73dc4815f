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
//!
//! **Parts.** `normalisation` (m = K⁻¹p, input checks, Hartley's
//! normalisation, the SVD null vector), `essential` (the 8-point
//! algorithm), `homography` (the DLT and its decompositions),
//! `virtual_plane` (plane plus parallax), `pure_rotation` (the Procrustes
//! fit and the parallax test), `resection` (the depth ratios from the
//! believed 3-D reference points, unbiased under intrinsic error), `rotation` (θu, the nearest rotation) and
//! `error` (the degeneracies and their tolerances).

// `!(x > 0.0)` is deliberate throughout: it is also true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod error;
mod essential;
mod homography;
mod normalisation;
mod pure_rotation;
mod resection;
mod rotation;
mod virtual_plane;

pub use error::{TwoViewError, TwoViewOptions};
pub use essential::{EssentialEstimate, essential, essential_normalised, essential_with};
pub use homography::{HomographyEstimate, HomographyMotion, homography, homography_normalised};
pub use normalisation::normalise;
pub use pure_rotation::{RotationOnlyEstimate, rotation_only};
pub use resection::{AffineResection, RESECTION_MIN_POINTS, affine_resection};
pub use rotation::theta_u;
pub use virtual_plane::{VirtualPlaneEstimate, virtual_plane, virtual_plane_normalised};
