//! What a measurement ran on, for every figure servocell reports.

/// The CPU model and the number of hardware threads, e.g.
/// "Intel(R) Xeon(R) Processor, 2 hardware threads".
pub fn describe() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|text| {
            text.lines()
                .find(|line| line.starts_with("model name"))
                .and_then(|line| line.split(':').nth(1))
                .map(|name| name.trim().to_owned())
        })
        .unwrap_or_else(|| "unknown CPU".to_owned());
    let threads = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!("{cpu}, {threads} hardware threads")
}

/// Wall-clock seconds of repeated runs of one measurement.
#[derive(Clone, Copy, Debug)]
pub struct RunTimes {
    /// The median, s.
    pub median_s: f64,
    /// The fastest run, s.
    pub min_s: f64,
    /// The slowest run, s.
    pub max_s: f64,
}

/// Times `runs` runs of `work` (printing each), for the benchmarks.
pub fn time_runs(runs: usize, mut work: impl FnMut()) -> RunTimes {
    let mut seconds: Vec<f64> = (0..runs.max(1))
        .map(|run| {
            let started = std::time::Instant::now();
            work();
            let elapsed = started.elapsed().as_secs_f64();
            println!("  run {}: {elapsed:.2} s", run + 1);
            elapsed
        })
        .collect();
    seconds.sort_by(f64::total_cmp);
    RunTimes {
        median_s: seconds[seconds.len() / 2],
        min_s: seconds[0],
        max_s: seconds[seconds.len() - 1],
    }
}
