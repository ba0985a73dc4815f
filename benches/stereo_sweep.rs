//! Throughput of the kinematic Section V sweep: the full default sweep (4
//! laws × 21 types × 16 angles × 1000 start points) timed `RUNS` times,
//! median trajectories per second, with the machine it ran on.
//!
//! `cargo bench --bench stereo_sweep` (set SERVOCELL_BENCH_POINTS to time a
//! smaller sweep).

use servocell::camera::calibration::MiscalibrationType;
use servocell::experiment::stereo::{PointPlant, RotationSweep, StereoSetup};
use servocell::servo::kim::KimLaw;

const RUNS: usize = 3;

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
}
