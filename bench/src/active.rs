//! `corti bench active`: section-samples per second of the active model.
//!
//! One thread, the default model (N = 700, dt = 10 µs), a stimulus of `seconds` simulated
//! seconds fed in blocks, every output (RL and BM displacement, RL velocity, OHC potential,
//! pressure) of every segment written at every step into a reused caller-owned buffer.
//! Speed = N · fs · T / CPU seconds; real-time factor = simulated / CPU seconds.

use std::io::Write;

use anyhow::{bail, Result};
use serde::Serialize;

use corti_model::active::{Cochlea, CochleaConfig, Frames, Integrator, Met, Precision, Sample, StapesInput, Threads};
use corti_model::stimulus::Stimulus;

use crate::cpu_time::CpuTimer;

use clap::Args;
/// `corti bench active`.
#[derive(Debug, Clone, Args)]
pub struct BenchArgs {
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Simulated seconds per configuration.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub seconds: f64,
    /// Steps per block (the caller-owned frame buffer holds one block).
    #[arg(long, default_value_t = 100)]
    pub block: usize,
    /// Instead of the table: N ears (cochleae) stepped together, their aggregate speed
    /// against one ear on one thread (1..=64).
    #[arg(long)]
    pub ears: Option<usize>,
    /// Threads the ears are dealt to (with --ears; default: the CPUs available, at most one
    /// per ear).
    #[arg(long, requires = "ears")]
    pub threads: Option<usize>,
}

/// One measured configuration.
#[derive(Debug, Serialize)]
pub struct Measurement {
    /// `trapezoidal` or `rk4`.
    pub integrator: &'static str,
    /// The kernel's number type: `f64`, or `f32` (the opt-in single-precision trapezoidal
    /// kernel).
    pub precision: &'static str,
    /// Threads stepping the one cochlea: 1, or 2 (the segments split between the caller's
    /// thread and a worker; timed by the wall clock).
    pub threads: usize,
    /// `linear` or `boltzmann`.
    pub met: &'static str,
    /// `tone_1khz_60db` or `click_60db`.
    pub stimulus: &'static str,
    /// Number type of the frame buffer the outputs are written to: `f64` or `f32`.
    pub frames: &'static str,
    /// Segment updates per CPU second: N · steps / seconds.
    pub section_samples_per_s: f64,
    /// Simulated seconds per CPU second (> 1: faster than real time).
    pub real_time_factor: f64,
    /// CPU nanoseconds per segment and step.
    pub ns_per_section_sample: f64,
    /// CPU nanoseconds per model step (all N segments).
    pub ns_per_step: f64,
    /// `ns_per_step` over the latency floor `2 N` FMA latencies ([`Report::floor_ns_per_step`]);
    /// absent when the CPU has no FMA.
    pub floor_multiple: Option<f64>,
    /// Bytes one step streams through the caches (coefficients, pressure and remainder, pending step, outputs;
    /// trapezoidal only).
    pub streamed_bytes_per_step: Option<usize>,
    /// Those bytes over `ns_per_step`: the cache bandwidth the kernel uses, GB/s.
    pub streamed_gb_per_s: Option<f64>,
    /// CPU (or wall) seconds measured.
    pub seconds: f64,
    /// True if `seconds` is thread CPU time, false if wall-clock time.
    pub cpu_time: bool,
}

/// What `corti bench active --json` prints.
#[derive(Debug, Serialize)]
pub struct Report {
    /// The CPU (`/proc/cpuinfo` model name).
    pub cpu_model: String,
    /// The instruction set the kernels run in ([`corti_model::active::instruction_set`]).
    pub instruction_set: &'static str,
    /// Latency of one dependent FMA, ns, measured in this run (absent without FMA).
    pub fma_latency_ns: Option<f64>,
    /// The floor of one trapezoidal step: two dependent chains of N FMAs, ns.
    pub floor_ns_per_step: Option<f64>,
    /// Segments N.
    pub segments: usize,
    /// Time step, s.
    pub dt_s: f64,
    /// Simulated seconds per configuration.
    pub simulated_s: f64,
    /// Steps per block.
    pub block_steps: usize,
    /// The configurations.
    pub configurations: Vec<Measurement>,
    /// What runs every step, per integrator.
    pub every_step: Vec<(&'static str, &'static str)>,
}

const TRAPEZOIDAL_STEP: &str = "one fused sweep over the segments in groups of 8 f64 or 16 f32 lanes (one AVX-512 register or two AVX2 halves), alternating direction: \
back-substitution of this step's pressure solve (log2(lanes)-step parallel scan + one FMA on the chain per group), \
local update q = y + (h/2) P b p, output of 5 quantities, Boltzmann remainder (exp + divide; in f32 without cancellation, see met::remainder_f32) with AB2; \
one group behind: the next step's explicit part y = 2P (v/2) - q in the velocity and potential rows \
(15 FMA; displacements from xi' = u) and its elimination (the other Thomas factorisation)";
const RK4_STEP: &str = "five fused sweeps over the segments in 8-lane f64 groups, alternating direction: \
stage 1 derivative at the known pressure; stages 2-4 each substitute their pressure (a parallel-scan \
recurrence), evaluate the derivative with the Boltzmann MET, form the next stage state and eliminate its \
fluid rows one group behind; the fifth sweep substitutes the new pressure and writes the output (four \
pressure solves a step)";

/// Steps a fresh model through `input` in blocks; returns the seconds, whether they are CPU
/// seconds, and the bytes a step streams (trapezoidal only).
fn measure<T: Sample>(cfg: &CochleaConfig, input: &[f64], block: usize) -> Result<(f64, bool, Option<usize>)> {
    let mut cochlea = Cochlea::new(cfg.clone())?;
    let mut frames = Frames::<T>::with_capacity(cochlea.segments(), block);
    let bytes = cochlea.streamed_bytes_per_step::<T>();
    let timer = CpuTimer::start();
    let wall = std::time::Instant::now();
    for chunk in input.chunks(block) {
        cochlea.step_block(chunk, &mut frames)?;
    }
    // Two threads: the caller's CPU time would leave the worker's out.
    if cfg.threads == Threads::Two {
        return Ok((wall.elapsed().as_secs_f64(), false, bytes));
    }
    let (seconds, cpu) = timer.elapsed_s();
    Ok((seconds, cpu, bytes))
}

/// Runs the benchmark.
pub fn bench_active(args: &BenchArgs) -> Result<()> {
    if !(args.seconds.is_finite() && args.seconds > 0.0 && args.seconds <= 100.0) {
        bail!("--seconds {} is out of range: it must be > 0 and <= 100", args.seconds);
    }
    if !(1..=100_000).contains(&args.block) {
        bail!("--block {} is out of range: it must be 1..=100000 steps", args.block);
    }
    if let Some(ears) = args.ears {
        let threads = args.threads.unwrap_or_else(|| crate::ears::available_cpus().min(ears.max(1)));
        let report = crate::ears::measure(ears, threads, args.seconds, args.block)?;
        let mut out = std::io::stdout().lock();
        if args.json {
            writeln!(out, "{}", serde_json::to_string_pretty(&report)?)?;
            return Ok(());
        }
        return crate::ears::print(&mut out, &report);
    }
    let base = CochleaConfig::default();
    let dt = base.params.dt_s;
    let steps = (args.seconds / dt).round() as usize;
    let stimuli =
        [("tone_1khz_60db", Stimulus::tone(1000.0, 60.0, args.seconds)), ("click_60db", Stimulus::click(60.0, 1e-3))];
    let fma = crate::fma::latency_ns();
    let floor_ns_per_step = fma.map(|(ns, _)| 2.0 * base.params.segments as f64 * ns);
    let mut configurations = Vec::new();
    let kernels = [
        (Integrator::Trapezoidal, Precision::F64, Threads::One),
        (Integrator::Trapezoidal, Precision::F64, Threads::Two),
        (Integrator::Trapezoidal, Precision::F32, Threads::One),
        (Integrator::Trapezoidal, Precision::F32, Threads::Two),
        (Integrator::Rk4, Precision::F64, Threads::One),
    ];
    for (integrator, precision, threads) in kernels {
        for (met, mname) in [(Met::Linear, "linear"), (Met::Boltzmann, "boltzmann")] {
            for (sname, stimulus) in &stimuli {
                let cfg =
                    CochleaConfig { integrator, met, precision, threads, input: StapesInput::Velocity, ..base.clone() };
                let input = stimulus.render(StapesInput::Velocity, dt, steps)?;
                for frames in ["f64", "f32"] {
                    let (seconds, cpu_time, bytes) = if frames == "f64" {
                        measure::<f64>(&cfg, &input, args.block)?
                    } else {
                        measure::<f32>(&cfg, &input, args.block)?
                    };
                    let samples = (cfg.params.segments * steps) as f64;
                    configurations.push(Measurement {
                        integrator: integrator.as_str(),
                        precision: precision.as_str(),
                        threads: threads.count(),
                        met: mname,
                        stimulus: sname,
                        frames,
                        section_samples_per_s: samples / seconds,
                        real_time_factor: steps as f64 * dt / seconds,
                        ns_per_section_sample: seconds * 1e9 / samples,
                        ns_per_step: seconds * 1e9 / steps as f64,
                        floor_multiple: floor_ns_per_step.map(|f| seconds * 1e9 / steps as f64 / f),
                        streamed_bytes_per_step: bytes,
                        streamed_gb_per_s: bytes.map(|b| b as f64 * steps as f64 / (seconds * 1e9)),
                        seconds,
                        cpu_time,
                    });
                }
            }
        }
    }
    let report = Report {
        cpu_model: crate::fma::cpu_model(),
        instruction_set: corti_model::active::instruction_set(),
        fma_latency_ns: fma.map(|(ns, _)| ns),
        floor_ns_per_step,
        segments: base.params.segments,
        dt_s: dt,
        simulated_s: steps as f64 * dt,
        block_steps: args.block,
        configurations,
        every_step: vec![("trapezoidal", TRAPEZOIDAL_STEP), ("rk4", RK4_STEP)],
    };
    let mut out = std::io::stdout().lock();
    if args.json {
        writeln!(out, "{}", serde_json::to_string_pretty(&report)?)?;
        return Ok(());
    }
    print_table(&mut out, &report)
}

/// The plain-text form of the report: the setup, the machine's floor, one line per
/// configuration, and what the columns and a step mean.
fn print_table(out: &mut impl Write, report: &Report) -> Result<()> {
    writeln!(
        out,
        "corti bench active: one cochlea on one thread (or two: threads 2), N = {}, dt = {} µs, {} s simulated per configuration, blocks of {} steps, all outputs written every step",
        report.segments,
        report.dt_s * 1e6,
        report.simulated_s,
        report.block_steps
    )?;
    match (report.fma_latency_ns, report.floor_ns_per_step) {
        (Some(fma), Some(floor)) => writeln!(
            out,
            "CPU {} ({}): one dependent FMA {fma:.3} ns; floor of a step (2 N FMA latencies) {floor:.0} ns",
            report.cpu_model, report.instruction_set
        )?,
        _ => writeln!(out, "CPU {} ({}): no hardware FMA, no floor", report.cpu_model, report.instruction_set)?,
    }
    writeln!(
        out,
        "{:<12} {:<9} {:<7} {:<10} {:<15} {:<7} {:>20} {:>17} {:>18} {:>12} {:>8} {:>8} {:>6}",
        "integrator",
        "precision",
        "threads",
        "MET",
        "stimulus",
        "frames",
        "section-samples/s",
        "real-time factor",
        "ns/section-sample",
        "ns/step",
        "x floor",
        "KB/step",
        "GB/s"
    )?;
    for m in &report.configurations {
        writeln!(
            out,
            "{:<12} {:<9} {:<7} {:<10} {:<15} {:<7} {:>20.3e} {:>17.2} {:>18.2} {:>12.0} {:>8} {:>8} {:>6}",
            m.integrator,
            m.precision,
            m.threads,
            m.met,
            m.stimulus,
            m.frames,
            m.section_samples_per_s,
            m.real_time_factor,
            m.ns_per_section_sample,
            m.ns_per_step,
            m.floor_multiple.map_or("-".into(), |x| format!("{x:.2}")),
            m.streamed_bytes_per_step.map_or("-".into(), |b| format!("{:.0}", b as f64 / 1e3)),
            m.streamed_gb_per_s.map_or("-".into(), |g| format!("{g:.1}"))
        )?;
    }
    let one = report.configurations.iter().filter(|m| m.threads == 1).all(|m| m.cpu_time);
    writeln!(
        out,
        "(times are {} seconds with one thread, wall-clock seconds with two; KB/step is per thread with two)",
        if one { "thread CPU" } else { "wall-clock" }
    )?;
    writeln!(
        out,
        "KB/step: what one trapezoidal step streams through the caches (coefficients, the pressure and remainder and the pending step in and out, the outputs; \
         inside a block the rest of the state stays unstored); GB/s: that rate. Both exceed L1, so every step comes from L2: where L2 gives about 32 bytes a cycle (Zen 3), \
         a kernel near that rate is bound by it, not by the FMA chains."
    )?;
    writeln!(out, "Every step, trapezoidal: {TRAPEZOIDAL_STEP}.")?;
    writeln!(out, "Every step, rk4: {RK4_STEP}.")?;
    Ok(())
}
