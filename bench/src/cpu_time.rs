//! CPU time of the calling thread, for benchmarks.

use std::time::Instant;

/// A stopwatch of the calling thread's CPU time where the OS reports it (Linux
/// `/proc/thread-self/schedstat`, nanoseconds on CPU), else of wall-clock time.
#[derive(Debug)]
pub struct CpuTimer {
    start_ns: Option<u64>,
    wall: Instant,
}

fn thread_cpu_ns() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    text.split_whitespace().next()?.parse().ok()
}

impl CpuTimer {
    /// Starts the stopwatch.
    pub fn start() -> Self {
        Self { start_ns: thread_cpu_ns(), wall: Instant::now() }
    }

    /// Seconds since start, and whether they are CPU seconds (true) or wall seconds.
    pub fn elapsed_s(&self) -> (f64, bool) {
        match (self.start_ns, thread_cpu_ns()) {
            (Some(a), Some(b)) if b > a => ((b - a) as f64 * 1e-9, true),
            _ => (self.wall.elapsed().as_secs_f64(), false),
        }
    }
}
