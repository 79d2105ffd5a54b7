//! `corti bench neural`: the auditory-nerve stage's cost, 100 channels of each of the three
//! fibre types at the model rate, against the real-time budget of one step and the machine's
//! FMA latency.
//!
//! The input is what a tone gives the channels (each a sinusoid of RL velocity around the
//! MET's operating range, 1e-4 m/s at 1 kHz, phases spread), so that the release and the
//! stores move as they do in use. CPU time of this thread. Timed twice in the same run: the
//! three types on one shared IHC (`Fibres`, what the readout runs) and as three separate
//! drives (each its own IHC).

use anyhow::Result;
use serde::Serialize;

use corti_model::neural::{FibreType, Fibres, NeuralDrive};

use crate::cpu_time::CpuTimer;

/// `corti bench neural`.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchNeuralArgs {
    /// Channels per fibre type.
    #[arg(long, default_value_t = 100)]
    pub channels: usize,
    /// Model seconds to time (at 10 µs steps).
    #[arg(long, default_value_t = 1.0)]
    pub seconds: f64,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Serialize)]
struct Report {
    cpu_model: String,
    fma_latency_ns: Option<f64>,
    channels_per_type: usize,
    fibre_types: usize,
    dt_s: f64,
    /// All three types on the shared IHC, one step, ns.
    ns_per_step: f64,
    /// The three as separate drives (each its own IHC), one step, ns.
    separate_ns_per_step: f64,
    ns_per_channel_step: f64,
    /// The step's budget (dt) over its cost.
    real_time_factor: f64,
    /// ns per channel-step in FMA latencies.
    channel_step_in_fma_latencies: Option<f64>,
    cpu_time: bool,
}

/// Runs the benchmark and prints its figures.
pub fn bench(a: &BenchNeuralArgs) -> Result<()> {
    const DT: f64 = 1e-5;
    anyhow::ensure!((1..=10_000).contains(&a.channels), "--channels {}: in 1..=10000", a.channels);
    anyhow::ensure!(a.seconds > 0.0 && a.seconds <= 100.0, "--seconds {}: > 0 and <= 100", a.seconds);
    let steps = (a.seconds / DT).round() as usize;
    let segments: Vec<usize> = (0..a.channels).collect();
    let mut drives = FibreType::ALL
        .iter()
        .map(|t| NeuralDrive::new(t.params(), segments.clone(), DT))
        .collect::<Result<Vec<_>, _>>()?;
    // One period of the input per channel, 100 steps (1 kHz), phases spread.
    let period: Vec<Vec<f64>> = (0..100)
        .map(|s| {
            (0..a.channels)
                .map(|k| 1e-4 * (2.0 * std::f64::consts::PI * (s as f64 / 100.0 + k as f64 / a.channels as f64)).sin())
                .collect()
        })
        .collect();
    let mut fibres = Fibres::new(segments.clone(), DT)?;
    let mut sink = 0.0;
    let timer = CpuTimer::start();
    for s in 0..steps {
        let u = &period[s % 100];
        for d in &mut drives {
            sink += d.step(u)[0];
        }
    }
    let (separate_secs, _) = timer.elapsed_s();
    let timer = CpuTimer::start();
    for s in 0..steps {
        sink += fibres.step(&period[s % 100])[2][0];
    }
    let (secs, cpu_time) = timer.elapsed_s();
    std::hint::black_box(sink);
    let fma = crate::fma::latency_ns();
    let ns_per_step = secs * 1e9 / steps as f64;
    let per_channel = ns_per_step / (a.channels * FibreType::ALL.len()) as f64;
    let r = Report {
        cpu_model: crate::fma::cpu_model(),
        fma_latency_ns: fma.map(|f| f.0),
        channels_per_type: a.channels,
        fibre_types: FibreType::ALL.len(),
        dt_s: DT,
        ns_per_step,
        separate_ns_per_step: separate_secs * 1e9 / steps as f64,
        ns_per_channel_step: per_channel,
        real_time_factor: DT * 1e9 / ns_per_step,
        channel_step_in_fma_latencies: fma.map(|f| per_channel / f.0),
        cpu_time,
    };
    if a.json {
        println!("{}", serde_json::to_string(&r)?);
        return Ok(());
    }
    println!("CPU {}; FMA latency {}", r.cpu_model, fma.map_or("none".into(), |f| format!("{:.2} ns", f.0)));
    println!(
        "neural stage: {} channels x {} fibre types on a shared IHC at dt = 10 us: {:.0} ns per step ({:.0} as three separate drives; {:.2} ns per channel-step{}), {:.2}x real time on one core ({} time)",
        r.channels_per_type,
        r.fibre_types,
        r.ns_per_step,
        r.separate_ns_per_step,
        r.ns_per_channel_step,
        r.channel_step_in_fma_latencies.map_or(String::new(), |x| format!(", {x:.1} FMA latencies")),
        r.real_time_factor,
        if cpu_time { "CPU" } else { "wall" }
    );
    Ok(())
}
