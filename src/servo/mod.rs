//! The servo laws: image features and what the law believes in, a framed
//! Cartesian twist out ([`ServoLaw`]).
//!
//! Every law here sees only BELIEVED camera models
//! ([`crate::camera::calibration::Believed`]) and measured image features;
//! the truth stays with the plant. The built-in laws are built in one place
//! each, whoever runs them (the loop, `sweep stereo`, `sweep eye-in-hand`, the
//! physics sweep): [`kim::KimServo::new`] for the stereo laws and
//! [`eye_in_hand_law`] for the eye-in-hand ones.

pub mod classic;
pub mod guard;
pub mod kim;
mod law;
pub mod malis;

use serde::{Deserialize, Serialize};

pub use law::{
    EyeInHandBelief, EyeInHandFeatures, EyeInHandServoLaw, FramedTwist, LawClock, LawCommand,
    LawHalt, SavedState, ServoLaw, StereoBelief, StereoFeatures, StereoServoLaw, TwistFrame,
};

use classic::{IbvsDepth, IbvsServo, PbvsServo};
use malis::{MalisGains, MalisServo, MotionEstimate, PathPlan, TranslationLaw};

/// The built-in eye-in-hand laws (`eye_in_hand.law` in a scenario, `sweep eye-in-hand`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EyeInHandLaw {
    /// Malis's (18) + (26): the translation by the transposes of the
    /// interaction matrices (`TranslationLaw::Transpose`):
    /// `malis-transpose` (the deprecated `hybrid-26` is read too).
    #[serde(alias = "hybrid-26")]
    MalisTranspose,
    /// (18) + (22): the translation by their inverses, decoupled
    /// (`TranslationLaw::Decoupled`): `malis-decoupled` (or the deprecated `hybrid-22`).
    #[serde(alias = "hybrid-22")]
    MalisDecoupled,
    /// (18) + (26) following the planned image path (24)-(25):
    /// `malis-transpose-planned` (or the deprecated `hybrid-26-planned`).
    #[serde(alias = "hybrid-26-planned")]
    MalisTransposePlanned,
    /// IBVS on every measured point.
    Ibvs,
    /// PBVS on the two-view pose.
    Pbvs,
}

serde_names!(EyeInHandLaw);

impl EyeInHandLaw {
    /// All five, in the order of the tables.
    pub const ALL: [EyeInHandLaw; 5] = [
        EyeInHandLaw::MalisTranspose,
        EyeInHandLaw::MalisDecoupled,
        EyeInHandLaw::MalisTransposePlanned,
        EyeInHandLaw::Ibvs,
        EyeInHandLaw::Pbvs,
    ];

    /// Whether it is one of Malis's 2 1/2 D laws (whose task function is
    /// (e_ν, e_ω)).
    pub fn is_malis(self) -> bool {
        matches!(
            self,
            EyeInHandLaw::MalisTranspose
                | EyeInHandLaw::MalisDecoupled
                | EyeInHandLaw::MalisTransposePlanned
        )
    }
}

/// The parameters of the eye-in-hand laws: the one type that holds them.
/// A scenario's `[eye_in_hand]` table converts into it (`From<&EyeInHandConfig>`,
/// in [`crate::scenario`]), `sweep eye-in-hand` applies its flags to
/// [`EyeInHandSettings::DEFAULT`] (`EyeInHandSweepParams::settings`), and every
/// built-in eye-in-hand law is built from it ([`eye_in_hand_law`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EyeInHandSettings {
    /// Gains and δ of the hybrid laws.
    pub gains: MalisGains,
    /// The plan of `malis-transpose-planned`.
    pub plan: PathPlan,
    /// Gain λ of IBVS and PBVS, s⁻¹.
    pub classic_gain: f64,
    /// Where IBVS evaluates its interaction matrix.
    pub ibvs_depth: IbvsDepth,
    /// The object point whose image and depth define e_ν (Malis) and fix
    /// the scale of the translation (PBVS), by object index (the paper's
    /// point 9 is index 8).
    pub reference_point: usize,
    /// Apply the switching rule (λ_ω = 0 while ‖e_ν‖ > δ) to law (22) too.
    /// The paper states it for (26) only, so (22) runs without it by
    /// default (as printed).
    pub switching_22: bool,
    /// How every law estimates the depth ratios Z/Z* (hybrid: w; IBVS at
    /// current depths: Ẑ; PBVS: the translation's scale).
    pub motion_estimate: MotionEstimate,
}

impl Default for EyeInHandSettings {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl EyeInHandSettings {
    /// Malis's Section 4: the paper's gains and δ ([`MalisGains::DEFAULT`]),
    /// a plan of 15 s, λ = 1 s⁻¹ for IBVS and PBVS, IBVS at the current
    /// depths, the paper's point 9 (index 8) as the reference point, no
    /// switching rule for law (22), the resection's motion estimate.
    pub const DEFAULT: EyeInHandSettings = EyeInHandSettings {
        gains: MalisGains::DEFAULT,
        plan: PathPlan { duration_s: 15.0 },
        classic_gain: 1.0,
        ibvs_depth: IbvsDepth::Current,
        reference_point: 8,
        switching_22: false,
        motion_estimate: MotionEstimate::Resection,
    };
}

/// The built-in eye-in-hand law `law` with `settings`: the one constructor
/// the eye-in-hand task, `sweep eye-in-hand` and the Python package share.
pub fn eye_in_hand_law(law: EyeInHandLaw, settings: &EyeInHandSettings) -> Box<EyeInHandServoLaw> {
    let malis = |translation, gains, plan| {
        Box::new(
            MalisServo::new(translation, gains, plan, settings.reference_point)
                .with_motion_estimate(settings.motion_estimate),
        ) as Box<EyeInHandServoLaw>
    };
    // Law (22) as printed has no switching rule: δ = ∞ never freezes ω.
    let gains_22 = if settings.switching_22 {
        settings.gains
    } else {
        MalisGains {
            delta: f64::INFINITY,
            delta_ramp: 0.0,
            ..settings.gains
        }
    };
    match law {
        EyeInHandLaw::MalisTranspose => malis(TranslationLaw::Transpose, settings.gains, None),
        EyeInHandLaw::MalisDecoupled => malis(TranslationLaw::Decoupled, gains_22, None),
        EyeInHandLaw::MalisTransposePlanned => malis(
            TranslationLaw::Transpose,
            settings.gains,
            Some(settings.plan),
        ),
        EyeInHandLaw::Ibvs => Box::new(
            IbvsServo::new(settings.classic_gain, settings.ibvs_depth)
                .with_motion_estimate(settings.motion_estimate),
        ),
        EyeInHandLaw::Pbvs => Box::new(
            PbvsServo::new(settings.classic_gain, settings.reference_point)
                .with_motion_estimate(settings.motion_estimate),
        ),
    }
}
