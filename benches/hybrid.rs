//! Throughput of the eye-in-hand Monte Carlo: a sweep of the five laws at
//! levels 0, 0.5 and 1 (SERVOCELL_BENCH_TRIALS trials per level, default
//! 40) timed three times; median trajectories per second, with the machine.
//!
//! `cargo bench --bench hybrid`

use std::time::Instant;

use servocell::experiment::hybrid::{HybridSweep, Scene};

const RUNS: usize = 3;

fn main() {
    let trials = std::env::var("SERVOCELL_BENCH_TRIALS")
        .ok()
        .and_then(|text| text.parse().ok())
        .unwrap_or(40);
    let scene = Scene::section4().expect("the Section 4 scene is valid");
    let sweep = HybridSweep::new(trials, vec![0.0, 0.5, 1.0], 1);
    let runs = sweep.run_count();
    println!("machine: {}", servocell::machine::describe());
    println!(
        "hybrid sweep: 5 laws × 3 levels × {trials} trials = {runs} trajectories (dt {} s, t_max {} s, early exit), {} threads",
        sweep.plant.dt_s,
        sweep.plant.t_max_s,
        rayon::current_num_threads()
    );
    let mut seconds: Vec<f64> = (0..RUNS)
        .map(|run| {
            let started = Instant::now();
            sweep
                .run(&scene, &|| {}, &servocell::cancel::CancelFlag::new())
                .expect("the sweep runs");
            let elapsed = started.elapsed().as_secs_f64();
            println!("  run {}: {elapsed:.2} s", run + 1);
            elapsed
        })
        .collect();
    seconds.sort_by(f64::total_cmp);
    let median = seconds[RUNS / 2];
    println!(
        "median {median:.2} s, {:.1} trajectories/s (min {:.2} s, max {:.2} s)",
        runs as f64 / median,
        seconds[0],
        seconds[RUNS - 1]
    );
}
