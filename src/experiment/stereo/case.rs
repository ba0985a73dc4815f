//! One case: one law with one believed rig, from every start point.

use nalgebra::Point3;
use rayon::prelude::*;

use super::early_exit::EarlyExit;
use super::outcome::{Counts, LocalStability, RotationRecord};
use super::plant::PointPlant;
use super::task::StereoSetup;
use super::trajectory::simulate_each;
use crate::camera::calibration::Believed;
use crate::camera::stereo::StereoRig;
use crate::servo::kim::{KimLaw, KimSetupError, normalised_gain};

/// The gain of `law` normalised on the rig without calibration error
/// ([`normalised_gain`]), so every case of a sweep runs a law with the same
/// gain and the laws have the same local dynamics in the ideal case (Section
/// V: "the overall gains of both algorithms are comparable").
pub fn nominal_gain(task: &StereoSetup, law: KimLaw) -> Result<f64, KimSetupError> {
    normalised_gain(
        law,
        &Believed::assume_exact(task.rig),
        &task.rig.project(&task.target),
    )
}

/// Start points per parallel task: enough that the long trajectories of
/// a chunk share its lockstep lanes with the short ones (with 50, a chunk
/// often ended with one long trajectory running alone), and still four
/// tasks per case of the default sweep for the threads to balance.
const START_CHUNK: usize = 250;

/// Runs `law` with the `believed` rig from every start, at its nominal gain:
/// the controller's target image is the TRUE image of the target.
pub fn run_case(
    task: &StereoSetup,
    law: KimLaw,
    believed: Believed<StereoRig>,
    plant: &PointPlant,
    starts: &[Point3<f64>],
    early_exit: bool,
) -> Result<RotationRecord, KimSetupError> {
    let controller = task.controller(law, believed)?;
    let certified = EarlyExit::certified(task, &controller, plant);
    let closed_loop = controller.closed_loop_jacobian(&task.rig.jacobian(&task.target));
    let exit = if early_exit {
        certified
    } else {
        EarlyExit::none()
    };
    // Chunks of start points are tasks of their own: cases differ in cost
    // by two orders of magnitude, and whole cases alone balance badly.
    let counts = starts
        .par_chunks(START_CHUNK)
        .map(|chunk| {
            let mut counts = Counts::default();
            simulate_each(task, &controller, plant, &exit, chunk, |outcome| {
                counts.add(&outcome)
            });
            counts
        })
        .reduce(Counts::default, |mut total, part| {
            total += part;
            total
        });
    Ok(RotationRecord {
        counts,
        stability: LocalStability {
            continuous: crate::geometry::slowest_decay_rate(&closed_loop) > 0.0,
            integrated: certified.target.is_some(),
        },
    })
}
