//! Trajectories of the closed loop, from their starts to their outcomes,
//! integrated [`LANES`] at a time in lockstep ([`super::lockstep`]).

use nalgebra::Point3;

use super::early_exit::{
    EQUILIBRIUM_SEARCH_BELOW_SPEED, EQUILIBRIUM_SEARCH_EVERY, EarlyExit, find_spurious_equilibrium,
};
use super::lockstep::{LANES, LaneStatus, LockstepField, lane, to_lanes};
use super::outcome::StereoOutcome;
use super::plant::PointPlant;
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
    let mut outcome = None;
    simulate_each(task, controller, plant, exit, &[start], |o| {
        outcome = Some(o)
    });
    outcome.expect("every trajectory ends with an outcome")
}

/// One trajectory in flight.
#[derive(Clone, Copy, Debug)]
struct Trajectory {
    position: Point3<f64>,
    step: usize,
    /// The region of a stable spurious equilibrium found on the way.
    spurious: Option<LyapunovRegion>,
}

/// Integrates the trajectory from every start (as [`simulate`] does each)
/// and hands each outcome to `record`, in no particular order. The
/// trajectories run in lockstep, [`LANES`] at a time; a lane whose
/// trajectory ends takes the next start.
pub(super) fn simulate_each(
    task: &StereoSetup,
    controller: &KimController,
    plant: &PointPlant,
    exit: &EarlyExit,
    starts: &[Point3<f64>],
    mut record: impl FnMut(StereoOutcome),
) {
    let field = LockstepField::new(task, controller, plant);
    let steps = (plant.t_max_s / plant.dt_s).round() as usize;
    let dt = plant.dt_s;
    let mut pending = starts.iter();
    let mut lanes: [Option<Trajectory>; LANES] = [None; LANES];
    loop {
        for slot in &mut lanes {
            loop {
                let trajectory = match slot {
                    Some(trajectory) => trajectory,
                    None => match pending.next() {
                        Some(start) => slot.insert(Trajectory {
                            position: *start,
                            step: 0,
                            spurious: None,
                        }),
                        None => break,
                    },
                };
                match decided_before_step(task, plant, exit, trajectory, steps) {
                    Some(outcome) => {
                        record(outcome);
                        *slot = None;
                    }
                    None => break,
                }
            }
        }
        if lanes.iter().all(Option::is_none) {
            return;
        }
        // Idle lanes integrate the target, where the field is defined.
        let positions = to_lanes(&lanes.map(|slot| slot.map_or(task.target, |t| t.position)));
        let (next, status) = field.rk4_step(&positions, dt);
        for (index, slot) in lanes.iter_mut().enumerate() {
            let Some(trajectory) = slot else { continue };
            let time_s = trajectory.step as f64 * dt;
            match status[index] {
                LaneStatus::Defined => {
                    after_step(task, exit, &field, trajectory, lane(&next, index), dt);
                }
                LaneStatus::LeftView => {
                    record(StereoOutcome::LeftView { time_s });
                    *slot = None;
                }
                LaneStatus::Halted => {
                    record(StereoOutcome::Halted { time_s });
                    *slot = None;
                }
            }
        }
    }
}

/// The outcome of a trajectory before its next step, if decided: at
/// `t_max`, by the state it ended in; before, by the early exits.
#[inline]
fn decided_before_step(
    task: &StereoSetup,
    plant: &PointPlant,
    exit: &EarlyExit,
    trajectory: &Trajectory,
    steps: usize,
) -> Option<StereoOutcome> {
    let Trajectory {
        position,
        step,
        spurious,
    } = trajectory;
    if *step == steps {
        if !task.rig.sees(position) {
            return Some(StereoOutcome::LeftView {
                time_s: plant.t_max_s,
            });
        }
        let final_error_m = (position - task.target).norm();
        return Some(if final_error_m <= task.tolerance_m {
            StereoOutcome::Converged {
                time_s: plant.t_max_s,
            }
        } else {
            StereoOutcome::NotConverged { final_error_m }
        });
    }
    let time_s = *step as f64 * plant.dt_s;
    if exit
        .target
        .is_some_and(|region| region.certifies_within(position, steps - step, task.tolerance_m))
    {
        return Some(StereoOutcome::Converged { time_s });
    }
    if let Some(region) = spurious.filter(|region| region.contains(position)) {
        return Some(StereoOutcome::NotConverged {
            final_error_m: (region.fixed_point() - task.target).norm(),
        });
    }
    if exit
        .divergence_radius_m
        .is_some_and(|radius| (position - task.target).norm() > radius)
    {
        return Some(StereoOutcome::Diverged { time_s });
    }
    None
}

/// Moves a trajectory to `next` after a step, first searching for a
/// spurious equilibrium near it when it moves slowly.
#[inline]
fn after_step(
    task: &StereoSetup,
    exit: &EarlyExit,
    field: &LockstepField,
    trajectory: &mut Trajectory,
    next: Point3<f64>,
    dt: f64,
) {
    let position = trajectory.position;
    if exit.spurious_equilibria
        && trajectory.spurious.is_none()
        && trajectory.step.is_multiple_of(EQUILIBRIUM_SEARCH_EVERY)
        && (next - position).norm() < EQUILIBRIUM_SEARCH_BELOW_SPEED * dt
        && (position - task.target).norm() > task.tolerance_m
    {
        trajectory.spurious = find_spurious_equilibrium(task, field, position, dt);
    }
    trajectory.position = next;
    trajectory.step += 1;
}
