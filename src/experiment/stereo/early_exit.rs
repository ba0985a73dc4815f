//! Deciding a trajectory before `t_max`: the Lyapunov region of the
//! target, spurious equilibria and divergence (module docs of
//! [`super`]).

use nalgebra::{Matrix3, Point3, Vector3};

use super::lockstep::LockstepField;
use super::plant::PointPlant;
use super::task::StereoSetup;
use crate::experiment::lyapunov::{LyapunovRegion, rk4_step_matrix};
use crate::servo::kim::KimController;

/// When a trajectory may stop before `t_max` because its outcome is
/// already decided (module docs). [`EarlyExit::none`] integrates every
/// trajectory to the end.
#[derive(Clone, Copy, Debug)]
pub struct EarlyExit {
    /// Converged once inside this region about the target and, at its
    /// certified contraction per step, within the tolerance by `t_max`.
    pub target: Option<LyapunovRegion>,
    /// Failed once inside the linearised region of a stable equilibrium
    /// found farther than the tolerance from the target (searched with
    /// Newton's method once a second while the point moves slowly).
    pub spurious_equilibria: bool,
    /// Failed (diverged) once farther than this from the target, m.
    pub divergence_radius_m: Option<f64>,
}

impl EarlyExit {
    /// No early exit: every trajectory runs to `t_max`.
    pub fn none() -> Self {
        Self {
            target: None,
            spurious_equilibria: false,
            divergence_radius_m: None,
        }
    }

    /// All early exits, for `controller` on `task`: the target region (when
    /// the RK4 map is a contraction there: linearised within half the
    /// tolerance, then grown along the true map up to half the start
    /// radius), spurious
    /// equilibria, and divergence beyond 100 m (forty times the working
    /// distance).
    pub fn certified(task: &StereoSetup, controller: &KimController, plant: &PointPlant) -> Self {
        let closed_loop = controller.closed_loop_jacobian(&task.rig.jacobian(&task.target));
        // The lockstep field is bit-identical to `closed_loop_field`, and
        // several times as fast over a shell of samples.
        let field = LockstepField::new(task, controller, plant);
        let step = |shell: &[Point3<f64>]| field.rk4_steps(shell, plant.dt_s);
        let target = LyapunovRegion::linearised(
            task.target,
            &rk4_step_matrix(&closed_loop, plant.dt_s),
            task.tolerance_m / 2.0,
        )
        .map(|region| region.grown(&step, task.start_radius_m / 2.0));
        Self {
            target,
            spurious_equilibria: true,
            divergence_radius_m: Some(100.0),
        }
    }
}

/// How often (in steps) and below which speed (m/s) the search for a
/// spurious equilibrium runs.
pub(super) const EQUILIBRIUM_SEARCH_EVERY: usize = 50;
pub(super) const EQUILIBRIUM_SEARCH_BELOW_SPEED: f64 = 0.02;

/// Newton's method on the closed-loop field f(r) = 0 from `guess`, with a
/// central-difference Jacobian; the region of the equilibrium found when it
/// is a stable fixed point of the RK4 map and farther than the tolerance
/// (plus the region's radius) from the target. f(r) and the six points of
/// the differences are evaluated in lockstep.
pub(super) fn find_spurious_equilibrium(
    task: &StereoSetup,
    field: &LockstepField,
    guess: Point3<f64>,
    dt: f64,
) -> Option<LyapunovRegion> {
    const STEP_M: f64 = 1e-6;
    // f(r) (`None` outside the field's domain) and its Jacobian (`None`
    // when a difference point is outside it).
    let evaluate = |r: &Point3<f64>| -> Option<(Vector3<f64>, Option<Matrix3<f64>>)> {
        let mut points = [*r; 7];
        for axis in 0..3 {
            let offset = Vector3::ith(axis, STEP_M);
            points[1 + 2 * axis] = r + offset;
            points[2 + 2 * axis] = r - offset;
        }
        let mut values = [None; 7];
        field.eval_points(&points, &mut values);
        let jacobian = (0..3).try_fold(Matrix3::zeros(), |mut j, axis| {
            let forward = values[1 + 2 * axis]?;
            let backward = values[2 + 2 * axis]?;
            j.set_column(axis, &((forward - backward) / (2.0 * STEP_M)));
            Some(j)
        });
        Some((values[0]?, jacobian))
    };
    let mut r = guess;
    for _ in 0..12 {
        let (f, jacobian) = evaluate(&r)?;
        if f.norm() < 1e-12 {
            let radius = task.tolerance_m / 10.0;
            if (r - task.target).norm() <= task.tolerance_m + radius {
                return None;
            }
            return LyapunovRegion::linearised(r, &rk4_step_matrix(&jacobian?, dt), radius);
        }
        r -= jacobian?.try_inverse()? * f;
    }
    None
}
