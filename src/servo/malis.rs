//! Malis's 2 1/2 D (hybrid) visual servoing for an eye-in-hand camera (E.
//! Malis, *Hybrid vision-based robot control robust to large calibration
//! errors on both intrinsic and extrinsic camera parameters*, ECC 2001).
//!
//! **Frames.** (R, t) is `camera_from_reference`: a point X* of the
//! reference (desired) camera frame F* has coordinates X = R X* + t in the
//! current frame F (eqs. (1)-(2)). (R_e, t_e) is `camera_from_effector`
//! (Section 2.2: "between F_e and F" in the same sense as (R, t)); the
//! camera is mounted with the inverse, `effector_from_camera`. The control
//! output is the end-effector twist v_e = (ν, ω), expressed in the
//! end-effector frame at its origin; v_c = W v_e (12)-(15) is the camera
//! twist in the camera frame.
//!
//! **What a law sees.** Only the BELIEVED camera (intrinsics Â and
//! hand-eye R̂_e, t̂_e, as a [`Believed<PinholeCamera>`] whose pose is
//! `effector_from_camera`), the believed depth Ẑ* of the reference point in
//! the reference view, the reference image, and the current image. The
//! rotation R̂ and the depth ratio Z/Z* come from the images and the
//! believed parameters ([`measure`]: by default a resection against the
//! believed reference points, the paper's Section 2.2 estimate; or the
//! virtual-plane scheme, [`MotionEstimate`]), never from the true pose.
//!
//! **Task function** (5)-(6), with the three corrections this module was
//! verified against (tests in `tests/hybrid.rs`, finite differences):
//!
//! 1. *Sign of e_ω.* The paper's "uθ obtained from R" with R =
//!    `camera_from_reference` gives d(θu)/dt = −L ω_c, and law (18) with
//!    λ_ω > 0 then drives θ AWAY from zero. The e_ω for which (17)-(18)
//!    hold as written is θu of Rᵀ = `reference_from_camera` (ViSP's
//!    θu of c*Rc), with d(θu)/dt = L_ω ω_c.
//! 2. *L_ω (11).* For that e_ω, L_ω = I + (θ/2)\[u\]× + (1 − (θ/2)/tan(θ/2))\[u\]×².
//!    The printed third coefficient 1 − θ/tan(θ/2) is wrong: it tends to −1
//!    as θ → 0, so the printed L_ω does not even tend to I; the printed
//!    −(θ/2)\[u\]× is the sign of the Jacobian of θu of R (up to an overall
//!    minus sign), i.e. the other convention. Neither changes the law, since L_ω θu = θu for any
//!    first and third coefficient, but the finite-difference test fixes
//!    both.
//! 3. *Units of e_ν for (26).* Law (26) applied to pixel errors has a
//!    closed loop −λ L_ν Lᵥᵀ whose image rows scale with f² (≈ 6·10⁵ for
//!    f = 800 px) and whose depth row does not: no single λ makes both
//!    converge at a fixed step. [`TaskSpace::Normalised`] (the default)
//!    uses e_ν in estimated normalised coordinates m̂ = Â⁻¹p, where (9)
//!    becomes L_ν = [[−1,0,x],[0,−1,y],[0,0,−1]] and the paper's analysis
//!    carries over with A → Ã = Â⁻¹A. [`TaskSpace::Pixel`] keeps the
//!    literal version for comparison.
//!
//! **Stability.** [`stability_condition`] evaluates the sufficient
//! conditions of Theorems 2 and 4 for any calibration error. Theorem 2
//! needs sym(R̃Ã) > 0; Theorem 4 needs sym(R̃Ã⁻ᵀ) > 0, which is equivalent
//! to sym(ÃR̃) > 0 (substitute x = Ãᵀy), NOT to sym(R̃Ã) > 0 as the
//! paper's last line says; both are reported. The resection's R̂ is the
//! paper's (θ̂ = θ about û = Ãu/‖Ãu‖, Section 2.2); with the two-view
//! estimate R̂ = ÃRÃ⁻¹ holds only approximately (the virtual plane's
//! homography ÃHÃ⁻¹ tends to it as t → 0, but R̂ is the rotation fitted to
//! its rows across the epipole), and the conditions are then the paper's,
//! not a proof for that estimator.

// `!(x > 0.0)` is deliberate throughout: it is also true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::borrow::Cow;

use nalgebra::{Matrix3, Rotation3, Vector2, Vector3};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::camera::calibration::Believed;
use crate::camera::{Intrinsics, PinholeCamera};

use super::{
    EyeInHandBelief, EyeInHandFeatures, FramedTwist, LawClock, LawCommand, LawHalt, SavedState,
    ServoLaw, TwistFrame,
};
use crate::geometry::{Pose, Twist, skew};
use crate::vision::two_view::{self, TwoViewError, theta_u};

/// Which estimate a [`Measurement`]'s rotation came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EstimateSource {
    /// The virtual-plane homography and its epipoles
    /// ([`two_view::virtual_plane`]; translation big enough to have
    /// epipolar geometry).
    VirtualPlane,
    /// The best pure rotation, used when the two-view estimate reports a
    /// zero translation or a degenerate system (at and near convergence).
    RotationOnly,
    /// The resection's G∞ ([`MotionEstimate::Resection`]).
    Resection,
}

/// What the hybrid laws measure in the images at one instant.
#[derive(Clone, Debug, PartialEq)]
pub struct Measurement {
    /// R̂: estimated `camera_from_reference` rotation.
    pub rotation: Rotation3<f64>,
    /// Estimated Z/Z* of every point.
    pub depth_ratios: Vec<f64>,
    /// m̂ = Â⁻¹p of every current point (z = 1).
    pub current_normalised: Vec<Vector3<f64>>,
    /// m̂* = Â⁻¹p* of every reference point (z = 1).
    pub reference_normalised: Vec<Vector3<f64>>,
    /// The current pixels.
    pub current_px: Vec<Vector2<f64>>,
    /// Where the rotation came from.
    pub source: EstimateSource,
    /// The estimate that gave the rotation and the ratios (a resection that
    /// was asked for but that the points do not fix falls back to
    /// [`MotionEstimate::TwoView`]).
    pub estimate: MotionEstimate,
}

impl Measurement {
    /// ê_ω = θu of R̂ᵀ (`reference_from_camera`): the sign for which (18)
    /// is stable with λ_ω > 0 (module docs, correction 1).
    pub fn e_omega(&self) -> Vector3<f64> {
        theta_u(&self.rotation.inverse())
    }
}

/// Why a law produced no command.
#[derive(Debug, Error, Clone, Copy, PartialEq)]
pub enum MalisHalt {
    /// The two-view estimate failed and no fallback applies.
    #[error("two-view estimate failed: {0}")]
    TwoView(#[from] TwoViewError),
    /// The reference point index is out of range.
    #[error("reference point {index} out of range ({count} points)")]
    NoSuchPoint {
        /// The index asked for.
        index: usize,
        /// The number of points.
        count: usize,
    },
    /// The estimated depth ratio of the reference point is not positive,
    /// so w = log Z is undefined.
    #[error("estimated depth ratio {0} is not positive")]
    BadDepthRatio(f64),
    /// The command is not finite.
    #[error("the command is not finite")]
    NotFinite,
}

/// How a [`Measurement`] estimates the camera's motion: its rotation R̂
/// and the depth ratios Zⱼ/Z*ⱼ.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MotionEstimate {
    /// Both from the affine resection against the believed 3-D reference
    /// points Ẑ*ⱼ Â⁻¹p*ⱼ ([`two_view::affine_resection`]): the paper's
    /// Section 2.2 estimate, with G∞ known. The ratios are exact under any
    /// intrinsic error and a common depth error; R̂ has θ̂ = θ about
    /// û = Ãu/‖Ãu‖ (R̂ = ÃRÃ⁻¹ as a rotation), which is what the stability
    /// analysis of Theorems 2 and 4 assumes.
    #[default]
    Resection,
    /// The ratios from the resection, the rotation from the two-view
    /// estimate (fitted across the epipole; not ÃRÃ⁻¹ under intrinsic
    /// error).
    ResectionDepths,
    /// Both from the two-view estimate: the virtual plane scaled to σ₂ = 1,
    /// or the pure-rotation fit near convergence. Its ratios are biased by
    /// −log σ₂(ÃHÃ⁻¹) under intrinsic error (the estimate before issue #17).
    TwoView,
}

serde_names!(MotionEstimate);

/// The measurement of the current and reference pixels with the BELIEVED
/// intrinsics, as `estimate` says ([`MotionEstimate`]), with the believed
/// reference depths `reference_depths_m` (Ẑ*ⱼ, one per point, in the order
/// of the pixels). The two-view part is the virtual-plane estimate, or the
/// pure-rotation fit when the epipolar geometry reports zero translation or
/// a rank loss (which is what happens at convergence); a resection falls
/// back to it, and says so in [`Measurement::estimate`], where the points
/// do not fix one (coplanar, fewer than six, or no six that fit one camera). Stateless: neither estimate
/// has a second solution to choose from
/// ([`two_view::virtual_plane_normalised`]), so a servo loop needs no
/// memory of earlier images to keep it continuous.
pub fn measure(
    current_px: &[Vector2<f64>],
    reference_px: &[Vector2<f64>],
    believed: &Believed<PinholeCamera>,
    reference_depths_m: &[f64],
    estimate: MotionEstimate,
) -> Result<Measurement, MalisHalt> {
    let intrinsics = believed.intrinsics();
    let m = two_view::normalise(current_px, intrinsics);
    let m_ref = two_view::normalise(reference_px, intrinsics);
    let resection = match estimate {
        MotionEstimate::TwoView => None,
        MotionEstimate::Resection | MotionEstimate::ResectionDepths => {
            match two_view::affine_resection(&m, &m_ref, reference_depths_m, &Default::default()) {
                Ok(resection) => Some(resection),
                Err(
                    TwoViewError::Coplanar
                    | TwoViewError::Degenerate { .. }
                    | TwoViewError::TooFewPoints { .. }
                    | TwoViewError::Inconsistent { .. },
                ) => None,
                Err(error) => return Err(error.into()),
            }
        }
    };
    if let (Some(resection), MotionEstimate::Resection) = (&resection, estimate) {
        return Ok(Measurement {
            rotation: resection.rotation(),
            depth_ratios: resection.depth_ratios.clone(),
            current_normalised: m,
            reference_normalised: m_ref,
            current_px: current_px.to_vec(),
            source: EstimateSource::Resection,
            estimate: MotionEstimate::Resection,
        });
    }
    let (rotation, two_view_ratios, source) =
        match two_view::virtual_plane_normalised(&m, &m_ref, &Default::default()) {
            Ok(estimate) => (
                estimate.rotation,
                estimate.depth_ratios,
                EstimateSource::VirtualPlane,
            ),
            Err(
                TwoViewError::ZeroTranslation { .. }
                | TwoViewError::Degenerate { .. }
                | TwoViewError::Coplanar,
            ) => {
                let pure = two_view::rotation_only(current_px, reference_px, intrinsics)?;
                (
                    pure.rotation,
                    pure.depth_ratios,
                    EstimateSource::RotationOnly,
                )
            }
            Err(TwoViewError::NoCheiralSolution) => {
                // Tiny parallax: the decomposition is numerically lost
                // before the zero-translation test fires.
                let pure = two_view::rotation_only(current_px, reference_px, intrinsics)?;
                if pure.parallax > 1e-6 {
                    return Err(TwoViewError::NoCheiralSolution.into());
                }
                (
                    pure.rotation,
                    pure.depth_ratios,
                    EstimateSource::RotationOnly,
                )
            }
            Err(error) => return Err(error.into()),
        };
    let (depth_ratios, estimate) = match resection {
        Some(resection) => (resection.depth_ratios, MotionEstimate::ResectionDepths),
        None => (two_view_ratios, MotionEstimate::TwoView),
    };
    Ok(Measurement {
        rotation,
        depth_ratios,
        current_normalised: m,
        reference_normalised: m_ref,
        current_px: current_px.to_vec(),
        source,
        estimate,
    })
}

/// [`measure`] of the measured points of `features`, with the believed
/// reference depths of those points (by object id).
pub fn measure_features(
    features: &EyeInHandFeatures,
    believed: &EyeInHandBelief,
    ratios: MotionEstimate,
) -> Result<Measurement, MalisHalt> {
    let count = believed.reference_depths_m.len();
    let reference_depths_m = features
        .ids
        .iter()
        .map(|&index| {
            believed
                .reference_depths_m
                .get(index)
                .copied()
                .ok_or(MalisHalt::NoSuchPoint { index, count })
        })
        .collect::<Result<Vec<_>, _>>()?;
    measure(
        &features.current_px,
        &features.reference_px,
        &believed.camera,
        &reference_depths_m,
        ratios,
    )
}

/// L_ω for e_ω = θu of `reference_from_camera`, with ω the camera's
/// angular velocity in its own frame: d(θu)/dt = L_ω ω. Eq. (11) corrected
/// (module docs): I + (θ/2)\[u\]× + (1 − (θ/2)/tan(θ/2))\[u\]×².
pub fn l_omega(theta_u: &Vector3<f64>) -> Matrix3<f64> {
    let theta = theta_u.norm();
    if theta < 1e-12 {
        return Matrix3::identity() + 0.5 * skew(theta_u);
    }
    let u = skew(&(theta_u / theta));
    let half = 0.5 * theta;
    Matrix3::identity() + half * u + (1.0 - half / half.tan()) * u * u
}

/// Eq. (11) exactly as printed: I − (θ/2)\[u\]× + (1 − θ/tan(θ/2))\[u\]×².
/// Kept to show, in the tests, that it is not the Jacobian of either θu.
pub fn l_omega_as_printed(theta_u: &Vector3<f64>) -> Matrix3<f64> {
    let theta = theta_u.norm();
    if theta < 1e-12 {
        return Matrix3::identity();
    }
    let u = skew(&(theta_u / theta));
    Matrix3::identity() - 0.5 * theta * u + (1.0 - theta / (0.5 * theta).tan()) * u * u
}

/// Eq. (9) in normalised coordinates (A = I): the matrix with
/// d(x, y, log Z)/dt = L_ν (v/Z + \[m\]×ᵀ ω) for the point m = (x, y, 1).
pub fn l_nu(m: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(-1.0, 0.0, m.x, 0.0, -1.0, m.y, 0.0, 0.0, -1.0)
}

/// L_ν⁻¹ of [`l_nu`]: the same matrix with x, y negated.
pub fn l_nu_inverse(m: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(-1.0, 0.0, -m.x, 0.0, -1.0, -m.y, 0.0, 0.0, -1.0)
}

/// Eq. (9) literally, in pixels: [[−1,0,u],[0,−1,v],[0,0,−1]] A.
pub fn l_nu_pixel(pixel: &Vector2<f64>, intrinsics: &Intrinsics) -> Matrix3<f64> {
    Matrix3::new(-1.0, 0.0, pixel.x, 0.0, -1.0, pixel.y, 0.0, 0.0, -1.0) * intrinsics.matrix()
}

/// Eq. (10): L_νω = \[m\]×ᵀ with m = A⁻¹p.
pub fn l_nu_omega(m: &Vector3<f64>) -> Matrix3<f64> {
    skew(m).transpose()
}

/// The blocks of W (12)-(15) from `camera_from_effector` (R_e, t_e):
/// (W_ν, W_νω, W_ω) = (R_e, [R_eᵀ t_e]×, R_e), so that
/// v_c = W_ν ν + W_ν W_νω ω and ω_c = W_ω ω.
pub fn w_blocks(camera_from_effector: &Pose) -> (Matrix3<f64>, Matrix3<f64>, Matrix3<f64>) {
    let r = camera_from_effector
        .rotation
        .to_rotation_matrix()
        .into_inner();
    let t = camera_from_effector.translation.vector;
    (r, skew(&(r.transpose() * t)), r)
}

/// v_c = W v_e: the camera twist (camera frame, camera origin) of an
/// end-effector twist (end-effector frame, its origin).
pub fn camera_twist(camera_from_effector: &Pose, effector: &Twist) -> Twist {
    let (w_nu, w_nu_omega, w_omega) = w_blocks(camera_from_effector);
    Twist {
        linear: w_nu * (effector.linear + w_nu_omega * effector.angular),
        angular: w_omega * effector.angular,
    }
}

/// v_e = W⁻¹ v_c.
pub fn effector_twist(camera_from_effector: &Pose, camera: &Twist) -> Twist {
    let (w_nu, w_nu_omega, w_omega) = w_blocks(camera_from_effector);
    let angular = w_omega.transpose() * camera.angular;
    Twist {
        linear: w_nu.transpose() * camera.linear - w_nu_omega * angular,
        angular,
    }
}

/// The sufficient stability conditions of Theorems 2 and 4 for one
/// calibration error: the smallest eigenvalues of the symmetric parts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StabilityCondition {
    /// λ_min of sym(R̃Ã): Theorem 2 (rotation, law (18)) holds when > 0.
    pub rotation_min_eigenvalue: f64,
    /// λ_min of sym(R̃Ã⁻ᵀ) (⟺ sym(ÃR̃) > 0): Theorem 4 (law (26)) holds
    /// when > 0.
    pub translation_min_eigenvalue: f64,
    /// The angle of R̃ = R_e R̂_eᵀ, rad.
    pub hand_eye_angle_rad: f64,
}

impl StabilityCondition {
    /// Both conditions hold.
    pub fn holds(&self) -> bool {
        self.rotation_min_eigenvalue > 0.0 && self.translation_min_eigenvalue > 0.0
    }
}

fn min_symmetric_eigenvalue(m: &Matrix3<f64>) -> f64 {
    (0.5 * (m + m.transpose()))
        .symmetric_eigen()
        .eigenvalues
        .min()
}

/// The conditions of Theorems 2 and 4 for a TRUE mounted camera (true
/// intrinsics A, true `effector_from_camera`) and a BELIEVED one: Ã =
/// Â⁻¹A, R̃ = R_e R̂_eᵀ with R_e the rotation of `camera_from_effector`.
pub fn stability_condition(
    true_intrinsics: &Intrinsics,
    true_effector_from_camera: &Pose,
    believed: &Believed<PinholeCamera>,
) -> StabilityCondition {
    let a = true_intrinsics.matrix();
    let a_hat = believed.intrinsics().matrix();
    let a_tilde = a_hat.try_inverse().unwrap_or_else(Matrix3::identity) * a;
    let r_e = true_effector_from_camera
        .rotation
        .inverse()
        .to_rotation_matrix();
    let r_e_hat = believed
        .world_from_camera()
        .rotation
        .inverse()
        .to_rotation_matrix();
    let r_tilde = r_e * r_e_hat.inverse();
    let a_tilde_inv_t = a_tilde
        .try_inverse()
        .unwrap_or_else(Matrix3::zeros)
        .transpose();
    StabilityCondition {
        rotation_min_eigenvalue: min_symmetric_eigenvalue(&(r_tilde.matrix() * a_tilde)),
        translation_min_eigenvalue: min_symmetric_eigenvalue(&(r_tilde.matrix() * a_tilde_inv_t)),
        hand_eye_angle_rad: r_tilde.angle(),
    }
}

/// Which translation law.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TranslationLaw {
    /// Eq. (22): ν = −λ_ν e^ŵ Ŵ_ν⁻¹ L̂_ν⁻¹ e_ν − e^ŵ M̂ ω.
    Decoupled,
    /// Eq. (26): ν = −λ_ν e^ŵ Ŵ_νᵀ L̂_νᵀ e_ν − e^ŵ M̂ ω.
    Transpose,
}

/// Which coordinates e_ν's image part is in (module docs, correction 3).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TaskSpace {
    /// m̂ = Â⁻¹p (the default).
    Normalised,
    /// Pixels, as (5) is printed.
    Pixel,
}

/// Gains and the switching threshold.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MalisGains {
    /// λ_ν, s⁻¹.
    pub lambda_v: f64,
    /// λ_ω, s⁻¹ (used while ‖e_ν‖ ≤ δ).
    pub lambda_w: f64,
    /// δ: the rotation is frozen (λ_ω = 0) while ‖e_ν‖ > δ (Section 3.2).
    /// `f64::INFINITY` disables the switching.
    pub delta: f64,
    /// Width of a ramp below δ over which the rotation fades out: ω is
    /// scaled by (δ − ‖e_ν‖) / ramp, clamped to [0, 1]. 0 (the default) is
    /// the paper's step, which in discrete time switches ω on and off at
    /// every step while ‖e_ν‖ sits at δ; a ramp keeps the rotation frozen
    /// beyond δ and makes the command continuous.
    pub delta_ramp: f64,
}

impl Default for MalisGains {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl MalisGains {
    /// The paper's: λ_ν = λ_ω = 1 s⁻¹, δ = 0.1, no ramp.
    pub const DEFAULT: MalisGains = MalisGains {
        lambda_v: 1.0,
        lambda_w: 1.0,
        delta: 0.1,
        delta_ramp: 0.0,
    };
}

/// γ(t) of (24)-(25): the quintic smoothstep from 0 at t = 0 to 1 at t̄,
/// with zero velocity and acceleration at both ends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathPlan {
    /// t̄, s.
    pub duration_s: f64,
}

impl PathPlan {
    /// γ(t) and γ̇(t).
    pub fn gamma(&self, t: f64) -> (f64, f64) {
        if t <= 0.0 {
            return (0.0, 0.0);
        }
        if t >= self.duration_s {
            return (1.0, 0.0);
        }
        let s = t / self.duration_s;
        let gamma = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
        let rate = 30.0 * s * s * (1.0 - s) * (1.0 - s) / self.duration_s;
        (gamma, rate)
    }
}

/// The planned reference of (24)-(25): where it starts.
#[derive(Clone, Copy, Debug, PartialEq)]
struct PlannedStart {
    plan: PathPlan,
    /// s(0) − s* (x or u, y or v, w).
    feature_offset: Vector3<f64>,
    /// ê_ω(0).
    e_omega: Vector3<f64>,
}

/// One command and the quantities it was computed from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MalisCommand {
    /// v_e = (ν, ω), end-effector frame at its origin.
    pub twist: Twist,
    /// e_ν = s − s*(t) (task space units; log-depth in the third entry).
    pub e_nu: Vector3<f64>,
    /// ê_ω − e*_ω(t).
    pub e_omega: Vector3<f64>,
    /// The untracked ê_ω = θu of R̂ᵀ.
    pub e_omega_measured: Vector3<f64>,
    /// Whether the switching rule froze the rotation (‖e_ν‖ > δ).
    pub rotation_frozen: bool,
}

/// A 2 1/2 D law: (18) for the rotation, (22) or (26) for the
/// translation, optionally following a planned reference (24)-(25).
///
/// As a [`ServoLaw`] it runs the two-view estimate ([`measure`]) on the
/// measured points with the BELIEVED intrinsics, then the law with the
/// believed hand-eye and the believed reference depth Ẑ* of its reference
/// point. The plan starts at the first measurement, and its clock runs only
/// while the switching rule lets the rotation move, so a frozen rotation
/// does not fall behind its schedule.
#[derive(Clone, Debug)]
pub struct MalisServo {
    name: &'static str,
    law: TranslationLaw,
    space: TaskSpace,
    gains: MalisGains,
    /// The object point that defines e_ν (object index).
    reference_point: usize,
    plan: Option<PathPlan>,
    planned: Option<PlannedStart>,
    plan_clock_s: f64,
    motion_estimate: MotionEstimate,
}

/// The reference point of one command: where it is in the measurement, its
/// reference pixel and its believed reference depth.
#[derive(Clone, Copy, Debug)]
struct ReferencePoint<'a> {
    index: usize,
    reference_px: Vector2<f64>,
    believed_depth_m: f64,
    believed: &'a Believed<PinholeCamera>,
}

impl MalisServo {
    /// The law with `gains`, following `plan` when given, for object point
    /// `reference_point` (0-based; the paper's point 9 is index 8).
    pub fn new(
        law: TranslationLaw,
        gains: MalisGains,
        plan: Option<PathPlan>,
        reference_point: usize,
    ) -> Self {
        let name = match (law, plan) {
            (TranslationLaw::Transpose, None) => "malis-transpose",
            (TranslationLaw::Transpose, Some(_)) => "malis-transpose-planned",
            (TranslationLaw::Decoupled, None) => "malis-decoupled",
            (TranslationLaw::Decoupled, Some(_)) => "malis-decoupled-planned",
        };
        Self {
            name,
            law,
            space: TaskSpace::Normalised,
            gains,
            reference_point,
            plan,
            planned: None,
            plan_clock_s: 0.0,
            motion_estimate: MotionEstimate::default(),
        }
    }

    /// The same law with R̂ and the depth ratios from `motion_estimate`.
    pub fn with_motion_estimate(mut self, motion_estimate: MotionEstimate) -> Self {
        self.motion_estimate = motion_estimate;
        self
    }

    /// The same law with e_ν in `space`.
    pub fn in_space(mut self, space: TaskSpace) -> Self {
        self.space = space;
        self
    }

    /// s = (x̂, ŷ, w) or (u, v, w) of the reference point, w = log(Z/Z*).
    fn features(
        &self,
        measurement: &Measurement,
        reference: &ReferencePoint,
    ) -> Result<Vector3<f64>, MalisHalt> {
        let count = measurement.depth_ratios.len();
        let index = reference.index;
        if index >= count {
            return Err(MalisHalt::NoSuchPoint { index, count });
        }
        let ratio = measurement.depth_ratios[index];
        if !(ratio > 0.0 && ratio.is_finite()) {
            return Err(MalisHalt::BadDepthRatio(ratio));
        }
        let image = match self.space {
            TaskSpace::Normalised => measurement.current_normalised[index].xy(),
            TaskSpace::Pixel => measurement.current_px[index],
        };
        Ok(Vector3::new(image.x, image.y, ratio.ln()))
    }

    /// s* (w* = 0: w is measured relative to the reference depth).
    fn reference_features(&self, reference: &ReferencePoint) -> Vector3<f64> {
        let image = match self.space {
            TaskSpace::Normalised => reference
                .believed
                .intrinsics()
                .normalized_from_pixel(&reference.reference_px),
            TaskSpace::Pixel => reference.reference_px,
        };
        Vector3::new(image.x, image.y, 0.0)
    }

    /// The command at plan time `t_s` from a measurement.
    fn command_at(
        &self,
        measurement: &Measurement,
        reference: &ReferencePoint,
        t_s: f64,
    ) -> Result<MalisCommand, MalisHalt> {
        let s = self.features(measurement, reference)?;
        let s_star = self.reference_features(reference);
        let e_omega_measured = measurement.e_omega();
        // Planned reference (24)-(25): s*(t) = s(0) + γ (s* − s(0)), so
        // s*(t) − s* = (1 − γ)(s(0) − s*), ṡ*(t) = −γ̇ (s(0) − s*);
        // e*_ω(t) = (1 − γ) ê_ω(0), ė*_ω = −γ̇ ê_ω(0).
        let (s_ref, s_ref_rate, e_omega_ref, e_omega_ref_rate) = match &self.planned {
            Some(start) => {
                let (gamma, rate) = start.plan.gamma(t_s);
                (
                    s_star + (1.0 - gamma) * start.feature_offset,
                    -rate * start.feature_offset,
                    (1.0 - gamma) * start.e_omega,
                    -rate * start.e_omega,
                )
            }
            None => (s_star, Vector3::zeros(), Vector3::zeros(), Vector3::zeros()),
        };
        let e_nu = s - s_ref;
        let e_omega = e_omega_measured - e_omega_ref;

        let believed = reference.believed;
        let camera_from_effector = believed.world_from_camera().inverse();
        let (w_nu, w_nu_omega, w_omega) = w_blocks(&camera_from_effector);
        let index = reference.index;
        let m_hat = measurement.current_normalised[index];
        let (l_nu_hat, l_nu_hat_inverse) = match self.space {
            TaskSpace::Normalised => (l_nu(&m_hat), l_nu_inverse(&m_hat)),
            TaskSpace::Pixel => {
                let l = l_nu_pixel(&measurement.current_px[index], believed.intrinsics());
                let inverse = l.try_inverse().ok_or(MalisHalt::NotFinite)?;
                (l, inverse)
            }
        };

        // Rotation, law (18) with the switching rule: λ_ω = 0 while
        // ‖e_ν‖ > δ (faded in over `delta_ramp` below δ when it is set).
        // ω = Ŵ_ω⁻¹ L̂_ω⁻¹ (−λ_ω e_ω + ė*_ω); without a plan L̂_ω⁻¹ ê_ω = ê_ω
        // and this is −λ_ω R̂_eᵀ ê_ω.
        let rotation_frozen = e_nu.norm() > self.gains.delta;
        let rotation_scale = if self.gains.delta_ramp > 0.0 {
            ((self.gains.delta - e_nu.norm()) / self.gains.delta_ramp).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let angular = rotation_scale
            * if rotation_frozen {
                Vector3::zeros()
            } else if self.planned.is_none() {
                -self.gains.lambda_w * w_omega.transpose() * e_omega_measured
            } else {
                let l_inverse = l_omega(&e_omega_measured)
                    .try_inverse()
                    .ok_or(MalisHalt::NotFinite)?;
                w_omega.transpose()
                    * l_inverse
                    * (-self.gains.lambda_w * e_omega + e_omega_ref_rate)
            };

        // Translation, (22) or (26), with M̂ = e^{−ŵ} Ŵ_νω + Ŵ_ν⁻¹ L̂_νω Ŵ_ω
        // and the feed-forward e^ŵ Ŵ_ν⁻¹ L̂_ν⁻¹ ṡ*(t) of the planned reference.
        let z_hat = measurement.depth_ratios[index] * reference.believed_depth_m;
        let m_matrix = w_nu_omega / z_hat + w_nu.transpose() * l_nu_omega(&m_hat) * w_omega;
        let feedback = match self.law {
            TranslationLaw::Decoupled => w_nu.transpose() * l_nu_hat_inverse * e_nu,
            TranslationLaw::Transpose => w_nu.transpose() * l_nu_hat.transpose() * e_nu,
        };
        let linear = -self.gains.lambda_v * z_hat * feedback - z_hat * m_matrix * angular
            + z_hat * w_nu.transpose() * l_nu_hat_inverse * s_ref_rate;
        let twist = Twist { linear, angular };
        if !twist.is_finite() {
            return Err(MalisHalt::NotFinite);
        }
        Ok(MalisCommand {
            twist,
            e_nu,
            e_omega,
            e_omega_measured,
            rotation_frozen,
        })
    }
}

impl ServoLaw for MalisServo {
    type Features = EyeInHandFeatures;
    type Belief = EyeInHandBelief;

    fn save(&self) -> Option<SavedState> {
        Some(SavedState::new(self.clone()))
    }

    fn restore(&mut self, saved: &SavedState) -> bool {
        saved.copy_into(self)
    }

    fn name(&self) -> Cow<'static, str> {
        Cow::Borrowed(self.name)
    }

    fn command(
        &mut self,
        features: &EyeInHandFeatures,
        believed: &EyeInHandBelief,
        clock: LawClock,
    ) -> Result<LawCommand, LawHalt> {
        let index = features.require(self.reference_point)?;
        let reference = ReferencePoint {
            index,
            reference_px: features.reference_px[index],
            believed_depth_m: *believed
                .reference_depths_m
                .get(self.reference_point)
                .ok_or(MalisHalt::NoSuchPoint {
                    index: self.reference_point,
                    count: believed.reference_depths_m.len(),
                })?,
            believed: &believed.camera,
        };
        let measurement = measure_features(features, believed, self.motion_estimate)?;
        if let (Some(plan), None) = (self.plan, &self.planned) {
            let start =
                self.features(&measurement, &reference)? - self.reference_features(&reference);
            self.planned = Some(PlannedStart {
                plan,
                feature_offset: start,
                e_omega: measurement.e_omega(),
            });
        }
        let command = self.command_at(&measurement, &reference, self.plan_clock_s)?;
        if !command.rotation_frozen {
            self.plan_clock_s += clock.dt_s;
        }
        let task_error = command
            .e_nu
            .iter()
            .chain(command.e_omega.iter())
            .copied()
            .collect();
        Ok(LawCommand {
            twist: FramedTwist {
                twist: command.twist,
                frame: TwistFrame::EffectorAtOrigin,
            },
            task_error: nalgebra::DVector::from_vec(task_error),
            note: Cow::Borrowed(if command.rotation_frozen {
                ROTATION_FROZEN
            } else {
                ""
            }),
        })
    }
}

/// The note of a command whose rotation the switching rule froze.
pub const ROTATION_FROZEN: &str = "rotation frozen (|e_nu| > delta)";
