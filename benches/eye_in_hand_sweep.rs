//! Throughput of the eye-in-hand Monte Carlo: a sweep of the five laws at
//! levels 0, 0.5 and 1 (SERVOCELL_BENCH_TRIALS trials per level, default
//! 40) timed three times; median trajectories per second, with the machine.
//!
//! `cargo bench --bench eye_in_hand_sweep`

use servocell::experiment::eye_in_hand::{EyeInHandScene, EyeInHandSweep};

const RUNS: usize = 3;

fn main() {
    let trials = std::env::var("SERVOCELL_BENCH_TRIALS")
        .ok()
        .and_then(|text| text.parse().ok())
        .unwrap_or(40);
    let scene = EyeInHandScene::section4().expect("the Section 4 scene is valid");
    let sweep = EyeInHandSweep::new(trials, vec![0.0, 0.5, 1.0], 1);
    let runs = sweep.run_count();
    println!("machine: {}", servocell::machine::describe());
    println!(
        "hybrid sweep: 5 laws × 3 levels × {trials} trials = {runs} trajectories (dt {} s, t_max {} s, early exit), {} threads",
        sweep.plant.dt_s,
        sweep.plant.t_max_s,
        rayon::current_num_threads()
    );
    let times = servocell::machine::time_runs(RUNS, || {
        sweep
            .run(&scene, &|| {}, &servocell::cancel::CancelFlag::new())
            .expect("the sweep runs");
    });
    println!(
        "median {:.2} s, {:.1} trajectories/s (min {:.2} s, max {:.2} s)",
        times.median_s,
        runs as f64 / times.median_s,
        times.min_s,
        times.max_s
    );
}
