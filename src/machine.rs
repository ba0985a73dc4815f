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

/// Tunes the C allocator for a process that runs many loops: every run
/// allocates and frees render targets and read-back buffers of a few MB
/// (the driver's, through C `malloc`), and glibc's dynamic mmap threshold
/// then serves them from a heap that small long-lived blocks fragment, so
/// resident memory climbs by about 0.5 MB a run. A fixed threshold of
/// 128 KiB keeps such blocks in their own mappings, returned on free.
/// Called by the binary's `main` and the Python module; a no-op where the
/// C library is not glibc.
pub fn tune_allocator() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets a parameter of the allocator, under
    // glibc's own lock.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 128 * 1024);
    }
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
