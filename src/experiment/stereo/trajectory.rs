//! One trajectory of the closed loop, from a start to its outcome.

use nalgebra::Point3;

use super::early_exit::{
    EQUILIBRIUM_SEARCH_BELOW_SPEED, EQUILIBRIUM_SEARCH_EVERY, EarlyExit, find_spurious_equilibrium,
};
use super::outcome::Outcome;
use super::plant::{KinematicPlant, closed_loop_field, rk4_step};
use super::task::StereoTask;
use crate::experiment::lyapunov::LyapunovRegion;
use crate::servo::kim::KimController;

/// Integrates one trajectory of the closed loop ṙ = sat(u(g(r))) from
/// `start` with RK4, judging visibility with the TRUE rig.
pub fn simulate(
    task: &StereoTask,
    controller: &KimController,
    plant: &KinematicPlant,
    exit: &EarlyExit,
    start: Point3<f64>,
) -> Outcome {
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
            return Outcome::Converged { time_s };
        }
        if let Some(region) = spurious.filter(|region| region.contains(&position)) {
            return Outcome::NotConverged {
                final_error_m: (region.fixed_point() - task.target).norm(),
            };
        }
        if exit
            .divergence_radius_m
            .is_some_and(|radius| (position - task.target).norm() > radius)
        {
            return Outcome::Diverged { time_s };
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
            Err(Outcome::LeftView { .. }) => return Outcome::LeftView { time_s },
            Err(_) => return Outcome::Halted { time_s },
        }
    }
    if !task.rig.sees(&position) {
        return Outcome::LeftView {
            time_s: plant.t_max_s,
        };
    }
    let final_error_m = (position - task.target).norm();
    if final_error_m <= task.tolerance_m {
        Outcome::Converged {
            time_s: plant.t_max_s,
        }
    } else {
        Outcome::NotConverged { final_error_m }
    }
}
