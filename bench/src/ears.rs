//! `corti bench active --ears N [--threads T]`: how many ears a machine steps in real time.
//!
//! Each ear is a default cochlea of its own (N = 700, dt = 10 µs, Boltzmann MET, trapezoidal,
//! every output written into f32 frames), driven by its own 1 kHz tone: ear `i` at
//! `60 - 6 i` dB SPL (an interaural level difference, so no two ears compute the same
//! numbers). The ears are dealt round-robin to `T` threads; each thread steps its ears one
//! block at a time in turn, as a node serving several ears would. After an untimed warm-up,
//! three runs per precision in the same process: one ear on one thread (the peer every other figure is a ratio to),
//! N ears on one thread, N ears on `T` threads. The aggregate speed is section-samples per
//! wall-clock second from the common start to the last thread's end.

use std::sync::Barrier;
use std::time::Instant;

use anyhow::{anyhow, bail, Result};
use serde::Serialize;

use corti_model::active::{Cochlea, CochleaConfig, Frames, Met, Precision, StapesInput};
use corti_model::stimulus::Stimulus;

use crate::cpu_time::CpuTimer;

/// Most ears one run steps (each holds about 1 MB of model and frames).
pub const MAX_EARS: usize = 64;

/// One run: `ears` cochleae on `threads` threads.
#[derive(Debug, Serialize)]
pub struct EarsRun {
    /// `f64` (the default kernel) or `f32` (the opt-in single-precision kernel).
    pub precision: &'static str,
    /// Ears stepped.
    pub ears: usize,
    /// Threads they were dealt to.
    pub threads: usize,
    /// Wall-clock seconds from the common start to the last thread's end.
    pub wall_s: f64,
    /// Section-samples of all ears per wall-clock second: `ears · N · steps / wall_s`.
    pub aggregate_section_samples_per_s: f64,
    /// Simulated seconds per wall-clock second, each ear (> 1: every ear in real time).
    pub real_time_factor_per_ear: f64,
    /// `aggregate_section_samples_per_s` over the one-ear, one-thread run of the same
    /// precision in the same process.
    pub speedup_over_one_ear: f64,
    /// Thread CPU seconds of all threads over `threads · wall_s` (1: no thread waited for a
    /// core).
    pub cpu_share: f64,
}

/// What `corti bench active --ears N --json` prints.
#[derive(Debug, Serialize)]
pub struct EarsReport {
    /// The CPU (`/proc/cpuinfo` model name).
    pub cpu_model: String,
    /// Logical CPUs this process may run on.
    pub available_cpus: usize,
    /// Segments per ear.
    pub segments: usize,
    /// Time step, s.
    pub dt_s: f64,
    /// Simulated seconds per ear.
    pub simulated_s: f64,
    /// Steps per block.
    pub block_steps: usize,
    /// The runs.
    pub runs: Vec<EarsRun>,
}

/// Logical CPUs this process may run on (1 if unknown).
pub fn available_cpus() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Checks the ear and thread counts: 1..=[`MAX_EARS`] ears, 1..=ears threads.
pub fn check_counts(ears: usize, threads: usize) -> Result<()> {
    if !(1..=MAX_EARS).contains(&ears) {
        bail!("--ears {ears} is out of range: it must be 1..={MAX_EARS}");
    }
    if !(1..=ears).contains(&threads) {
        bail!("--threads {threads} is out of range: it must be 1..={ears} (one ear per thread at most)");
    }
    Ok(())
}

/// One ear: its cochlea, its input and its frame buffer.
struct Ear {
    cochlea: Cochlea,
    input: Vec<f64>,
    frames: Frames<f32>,
}

/// Steps `ears` cochleae on `threads` threads through `steps` steps each; returns the wall
/// seconds and the threads' CPU seconds.
fn run(precision: Precision, ears: usize, threads: usize, steps: usize, block: usize) -> Result<(f64, f64)> {
    let cfg = CochleaConfig { met: Met::Boltzmann, precision, input: StapesInput::Velocity, ..Default::default() };
    let dt = cfg.params.dt_s;
    let mut dealt: Vec<Vec<Ear>> = (0..threads).map(|_| Vec::new()).collect();
    for i in 0..ears {
        let level = 60.0 - 6.0 * i as f64;
        let input = Stimulus::tone(1000.0, level, steps as f64 * dt).render(StapesInput::Velocity, dt, steps)?;
        let cochlea = Cochlea::new(cfg.clone())?;
        let frames = Frames::<f32>::with_capacity(cochlea.segments(), block);
        dealt[i % threads].push(Ear { cochlea, input, frames });
    }
    let start = Barrier::new(threads + 1);
    std::thread::scope(|scope| -> Result<(f64, f64)> {
        let handles: Vec<_> = dealt
            .into_iter()
            .map(|mut mine| {
                let start = &start;
                scope.spawn(move || -> Result<f64> {
                    start.wait();
                    let timer = CpuTimer::start();
                    for b in (0..steps).step_by(block) {
                        for ear in &mut mine {
                            let end = (b + block).min(steps);
                            ear.cochlea.step_block(&ear.input[b..end], &mut ear.frames)?;
                        }
                    }
                    Ok(timer.elapsed_s().0)
                })
            })
            .collect();
        start.wait();
        let wall = Instant::now();
        let mut cpu = 0.0;
        for h in handles {
            cpu += h.join().map_err(|_| anyhow!("an ear's thread panicked"))??;
        }
        Ok((wall.elapsed().as_secs_f64(), cpu))
    })
}

/// Runs the three runs per precision and returns the report.
pub fn measure(ears: usize, threads: usize, seconds: f64, block: usize) -> Result<EarsReport> {
    check_counts(ears, threads)?;
    let base = CochleaConfig::default();
    let dt = base.params.dt_s;
    let n = base.params.segments;
    let steps = (seconds / dt).round() as usize;
    let mut runs = Vec::new();
    for precision in [Precision::F64, Precision::F32] {
        // Untimed: the first run of a process pays for page faults and clock ramp-up.
        run(precision, ears, threads, steps.min(20_000), block)?;
        let mut one = None;
        for (e, t) in [(1, 1), (ears, 1), (ears, threads)] {
            let (wall_s, cpu_s) = run(precision, e, t, steps, block)?;
            let aggregate = (e * n * steps) as f64 / wall_s;
            let peer = *one.get_or_insert(aggregate);
            runs.push(EarsRun {
                precision: precision.as_str(),
                ears: e,
                threads: t,
                wall_s,
                aggregate_section_samples_per_s: aggregate,
                real_time_factor_per_ear: steps as f64 * dt / wall_s,
                speedup_over_one_ear: aggregate / peer,
                cpu_share: cpu_s / (t as f64 * wall_s),
            });
        }
    }
    Ok(EarsReport {
        cpu_model: crate::fma::cpu_model(),
        available_cpus: available_cpus(),
        segments: n,
        dt_s: dt,
        simulated_s: steps as f64 * dt,
        block_steps: block,
        runs,
    })
}

/// The plain-text form of the report.
pub fn print(out: &mut impl std::io::Write, r: &EarsReport) -> Result<()> {
    writeln!(
        out,
        "corti bench active --ears: N = {} per ear, dt = {} µs, {} s simulated per ear, blocks of {} steps, \
         trapezoidal, Boltzmann MET, f32 frames; CPU {} ({} logical CPUs available)",
        r.segments,
        r.dt_s * 1e6,
        r.simulated_s,
        r.block_steps,
        r.cpu_model,
        r.available_cpus
    )?;
    writeln!(
        out,
        "{:<9} {:>5} {:>8} {:>9} {:>26} {:>24} {:>22} {:>10}",
        "precision",
        "ears",
        "threads",
        "wall s",
        "aggregate section-samp/s",
        "real-time factor per ear",
        "x one ear, one thread",
        "CPU share"
    )?;
    for run in &r.runs {
        writeln!(
            out,
            "{:<9} {:>5} {:>8} {:>9.3} {:>26.3e} {:>24.2} {:>22.2} {:>10.2}",
            run.precision,
            run.ears,
            run.threads,
            run.wall_s,
            run.aggregate_section_samples_per_s,
            run.real_time_factor_per_ear,
            run.speedup_over_one_ear,
            run.cpu_share
        )?;
    }
    writeln!(
        out,
        "Each ear is its own cochlea (ear i: a 1 kHz tone at 60 - 6 i dB SPL); threads step their ears a block at a time in turn. \
         Aggregate: all ears' section-samples per wall-clock second; CPU share: the threads' CPU time over threads x wall time."
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_are_checked_with_their_bounds() {
        assert!(check_counts(2, 2).is_ok());
        let e = check_counts(0, 1).map_err(|e| e.to_string()).err().unwrap_or_default();
        assert!(e.contains("--ears 0") && e.contains("1..=64"), "{e}");
        let e = check_counts(2, 3).map_err(|e| e.to_string()).err().unwrap_or_default();
        assert!(e.contains("--threads 3") && e.contains("1..=2"), "{e}");
    }

    /// Two ears on two threads step every sample of both: the run returns and the aggregate
    /// counts both ears (the figures themselves are the benchmark's, not a test's).
    #[test]
    fn two_ears_on_two_threads_run_to_the_end() {
        let r = measure(2, 2, 0.002, 100);
        let r = r.map_err(|e| e.to_string());
        assert!(r.is_ok(), "{r:?}");
        if let Ok(r) = r {
            assert_eq!(r.runs.len(), 6);
            assert!(r.runs.iter().all(|x| x.wall_s > 0.0 && x.aggregate_section_samples_per_s.is_finite()));
            assert_eq!((r.runs[2].ears, r.runs[2].threads), (2, 2));
        }
    }
}
