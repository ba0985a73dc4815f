//! The Monte-Carlo experiment of Kim's Section V: the four laws under
//! rotational (and positional) miscalibration of a fixed stereo pair, in
//! kinematic mode (the gripper point integrates its command, ṙ = u).
//!
//! **The 21 types.** A type rotates camera 1's believed frame about one of
//! its signed principal axes and camera 2's about one of its own, by the
//! same angle: 6 × 6 = 36 pairs. The rig is symmetric under the mirror
//! M = diag(−1, 1, 1) in the plane between the cameras, which swaps them
//! (camera 2's axes are −Mx₁, My₁, Mz₁). A reflection turns a rotation
//! about n by α into one about Mn by −α, so a rotation of camera 1 about
//! its +x becomes one of camera 2 about its +x, and ±y, ±z become ∓y, ∓z.
//! The pair (a₁, a₂) is therefore equivalent to (m(a₂), m(a₁)) with
//! m(±x) = ±x, m(±y) = ∓y, m(±z) = ∓z. The six pairs with a₂ = m(a₁) are
//! their own mirror image and the other 30 fall into 15 mirror pairs:
//! 6 + 15 = 21 types ([`MiscalibrationType::representatives`]).
//!
//! **Convergence** (Section V): the point stays in front of both TRUE
//! cameras at every integration stage and ends within the tolerance (1 cm)
//! of the target at `t_max` (90 s).
//!
//! **Early exit** ([`EarlyExit`]). Most of a sweep's trajectories converge,
//! and integrating each to 90 s would cost ten times what deciding it does.
//! A trajectory is counted as converged once it is inside a Lyapunov region
//! of the target ([`LyapunovRegion`], certified for the RK4 step map the
//! simulation iterates: from its linearisation, then grown along the true
//! map by sampling) and the region's contraction brings it within the
//! tolerance by 90 s; as failed once it is inside the linearised
//! region of a stable spurious equilibrium (found by Newton's method while
//! the point moves slowly), or once it leaves the view; as diverged once it
//! is farther than 100 m from the target (forty times the working
//! distance). The regions rest on linearisation and sampling and the last
//! rule is a cut, so the test suite checks that full integration
//! (`--no-early-exit`) gives the same counts on a sample of cases.
//!
//! [`LyapunovRegion`]: crate::experiment::lyapunov::LyapunovRegion
//! [`MiscalibrationType::representatives`]: crate::camera::calibration::MiscalibrationType::representatives

mod case;
mod early_exit;
mod lockstep;
mod outcome;
mod plant;
pub mod report;
mod sweep;
mod task;
mod trajectory;

pub use case::{nominal_gain, run_case};
pub use early_exit::EarlyExit;
pub use outcome::{Counts, LocalStability, RotationRecord, StereoOutcome};
pub use plant::{PointPlant, closed_loop_field, rk4_step};
pub use sweep::{
    OffsetParams, OffsetRow, OffsetSweep, RotationParams, RotationRow, RotationSweep, SweepError,
    TypeChoice,
};
pub use task::StereoSetup;
pub use trajectory::simulate;
