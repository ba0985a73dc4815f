//! One trajectory of the closed loop, from a start to its outcome.

use nalgebra::Point3;

use super::early_exit::{
    EQUILIBRIUM_SEARCH_BELOW_SPEED, EQUILIBRIUM_SEARCH_EVERY, EarlyExit, find_spurious_equilibrium,
};
use super::outcome::StereoOutcome;
use super::plant::{PointPlant, closed_loop_field, rk4_step};
use super::task::StereoSetup;
use crate::experiment::lyapunov::LyapunovRegion;
use crate::servo::kim::KimController;

/// Integrates one trajectory of the closed loop ṙ = sat(u(g(r))) from
/// `start` with RK4, judging visibility with the TRUE rig.
pub fn simulate(
    task: &StereoSetup,
    controller: &KimController,
    plant: &PointPlant,
    exit: &EarlyExit,
    start: Point3<f64>,
) -> StereoOutcome {
    let rhs = closed_loop_field(task, controller, plant);
    let steps = (plant.t_max_s / plant.dt_s).round() as usize;
    let dt = plant.dt_s;
    let mut position = start;
    let mut spurious: Option<LyapunovRegion> = None;
    for step in 0..steps {
        let time_s = step as f64 * dt;
        if exit.target.is_some_and(|region| {
            region.certifies_within(&position, steps - step, task.tolerance_m)
        }) {
            return StereoOutcome::Converged { time_s };
        }
        if let Some(region) = spurious.filter(|region| region.contains(&position)) {
            return StereoOutcome::NotConverged {
                final_error_m: (region.fixed_point() - task.target).norm(),
            };
        }
        if exit
            .divergence_radius_m
            .is_some_and(|radius| (position - task.target).norm() > radius)
        {
            return StereoOutcome::Diverged { time_s };
        }
        match rk4_step(&rhs, &position, dt) {
            Ok(next) => {
                if exit.spurious_equilibria
                    && spurious.is_none()
                    && step % EQUILIBRIUM_SEARCH_EVERY == 0
                    && (next - position).norm() < EQUILIBRIUM_SEARCH_BELOW_SPEED * dt
                    && (position - task.target).norm() > task.tolerance_m
                {
                    spurious = find_spurious_equilibrium(task, &rhs, position, dt);
                }
                position = next;
            }
            Err(StereoOutcome::LeftView { .. }) => return StereoOutcome::LeftView { time_s },
            Err(_) => return StereoOutcome::Halted { time_s },
        }
    }
    if !task.rig.sees(&position) {
        return StereoOutcome::LeftView {
            time_s: plant.t_max_s,
        };
    }
    let final_error_m = (position - task.target).norm();
    if final_error_m <= task.tolerance_m {
        StereoOutcome::Converged {
            time_s: plant.t_max_s,
        }
    } else {
        StereoOutcome::NotConverged { final_error_m }
    }
}
