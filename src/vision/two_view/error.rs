//! Why two views give no estimate ([`TwoViewError`]), and the tolerances
//! of the degeneracy tests that decide it ([`TwoViewOptions`]).

use thiserror::Error;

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
    /// A resection got a different number of depths than points.
    #[error("{points} points but {depths} reference depths")]
    DepthCount {
        /// Reference points given.
        points: usize,
        /// Depths given.
        depths: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("a point coordinate is not finite")]
    NotFinite,
    /// A resection's reference depth is not positive and finite.
    #[error("the reference depth {depth} of point {index} is not positive and finite")]
    BadDepth {
        /// The point.
        index: usize,
        /// Its depth, m.
        depth: f64,
    },
    /// A rotation alone explains every correspondence (largest bearing
    /// misalignment `parallax` rad below the tolerance): the translation is
    /// zero, and with it the epipolar geometry.
    /// [`rotation_only`](super::rotation_only) still gives the rotation.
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
    /// A resection that still misses a point by `residual` (normalised
    /// image units) with the fewest points left: the images do not fit one
    /// camera.
    #[error(
        "the points do not fit one camera (reprojection error {residual:.2e} after rejecting outliers)"
    )]
    Inconsistent {
        /// The largest reprojection error left.
        residual: f64,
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
    /// A resection leaves out a point whose image it misses by more than
    /// this, in normalised image units (4e-3: 2 px at f = 500 px; the
    /// detector's centroids are good to a tenth of a pixel).
    pub outlier_tolerance: f64,
}

impl Default for TwoViewOptions {
    fn default() -> Self {
        Self {
            rank_tolerance: 1e-10,
            parallax_tolerance: 1e-11,
            outlier_tolerance: 4e-3,
        }
    }
}
