//! Throughput of the kinematic Section V sweep: the full default sweep (4
//! laws × 21 types × 16 angles × 1000 start points) timed `RUNS` times,
//! median trajectories per second, with the machine it ran on; then the
//! slice that benches/peers/numpy_kim_sweep.py integrates in numpy (global
//! Newton, type -y/+y, 10°, 1000 starts), with the default early exits and
//! with full integration (`--no-early-exit`, the numpy script's rules).
//!
//! `cargo bench --bench stereo_sweep` (set SERVOCELL_BENCH_POINTS to time a
//! smaller sweep).

use servocell::camera::calibration::{MiscalibrationType, believed_rig};
use servocell::experiment::stereo::{PointPlant, RotationSweep, StereoSetup, run_case};
use servocell::servo::kim::KimLaw;

const RUNS: usize = 3;

/// The numpy reference's slice (benches/peers/numpy_kim_sweep.py).
const SLICE_LAW: KimLaw = KimLaw::GlobalNewton;
const SLICE_TYPE: &str = "-y/+y";
const SLICE_ANGLE_DEG: f64 = 10.0;
const SLICE_POINTS: usize = 1000;

fn main() {
    let points = std::env::var("SERVOCELL_BENCH_POINTS")
        .ok()
        .and_then(|text| text.parse().ok())
        .unwrap_or(1000);
    let task = StereoSetup::kim_section_v(800.0).expect("the Section V rig is valid");
    let sweep = RotationSweep {
        laws: KimLaw::ALL.to_vec(),
        types: MiscalibrationType::representatives(),
        angles_deg: (0..16).map(|i| 2.0 * f64::from(i)).collect(),
        points,
        seed: 1,
        plant: PointPlant::default(),
        early_exit: true,
    };
    let trajectories = sweep.case_count() * points;
    println!("machine: {}", servocell::machine::describe());
    println!(
        "stereo sweep: {} cases × {points} points = {trajectories} trajectories, {} threads",
        sweep.case_count(),
        rayon::current_num_threads()
    );
    let times = servocell::machine::time_runs(RUNS, || {
        sweep
            .run(&task, &|| {}, &servocell::cancel::CancelFlag::new())
            .expect("the sweep runs");
    });
    println!(
        "median {:.2} s, {:.1} trajectories/s (min {:.2} s, max {:.2} s)",
        times.median_s,
        trajectories as f64 / times.median_s,
        times.min_s,
        times.max_s
    );

    let kind: MiscalibrationType = SLICE_TYPE.parse().expect("a valid type");
    let believed = believed_rig(
        &task.rig,
        &kind.miscalibrations(SLICE_ANGLE_DEG.to_radians()),
    )
    .expect("a valid believed rig");
    let starts = task.sample_starts(SLICE_POINTS, sweep.seed);
    for (early_exit, label) in [(true, "early exits"), (false, "full integration")] {
        // Enough repetitions for about a second of work.
        let repeats = if early_exit { 50 } else { 2 };
        let mut counts = None;
        let times = servocell::machine::time_runs(RUNS, || {
            for _ in 0..repeats {
                let result = run_case(
                    &task,
                    SLICE_LAW,
                    believed,
                    &sweep.plant,
                    &starts,
                    early_exit,
                )
                .expect("the slice runs");
                counts = Some(result.counts);
            }
        });
        println!(
            "slice {SLICE_LAW} {SLICE_TYPE} {SLICE_ANGLE_DEG}° × {SLICE_POINTS} starts, {label}: \
             median {:.1} trajectories/s, counts {:?}",
            (repeats * SLICE_POINTS) as f64 / times.median_s,
            counts.expect("ran")
        );
    }
}
