//! `corti bench pipeline` and `corti bench frames`: figures of the node suite, printed.
//!
//! - pipeline: a tone through the three nodes (one process, one DDS participant each) with
//!   `pace: as_fast_as_possible` gives the end-to-end real-time factor (simulated seconds per
//!   wall second, from the play reply to the last characteristic place); with
//!   `pace: realtime` each window's arrival minus its simulated end time gives the
//!   stapes → characteristic-place latency, reported as p50 and p99. DDS: run it in a private
//!   network namespace (`scripts/bench.sh` does).
//! - frames: one iceoryx2 frame publisher and one subscriber in this process, the publisher
//!   offering full-size frames (700 segments × 100 steps × 2 outputs, f32) as fast as it can;
//!   delivered frames per second and bytes per second through the readout's path (copy out of
//!   shared memory included), and what the bounded queues dropped.

use std::time::Instant;

use anyhow::{bail, Context, Result};
use serde::Serialize;

use corti_ros::args::RosArgs;
use corti_ros::frames::{Frame, FramePublisher, FrameSubscriber, OUTPUTS};
use corti_ros::launch::{self, Launch};

use clap::Args;
/// `corti bench pipeline`.
#[derive(Debug, Clone, Args)]
pub struct BenchPipelineArgs {
    /// Tone duration, s (each of the two runs).
    #[arg(long, default_value_t = 2.0)]
    pub duration: f64,
    /// Tone frequency, Hz.
    #[arg(long, default_value_t = 1000.0)]
    pub frequency: f64,
    /// The cochlea's trapezoidal kernel: `f64` (default) or `f32` (the node's `precision`).
    #[arg(long, default_value = "f64", value_parser = ["f64", "f32"])]
    pub precision: String,
    /// Threads that step the cochlea: 1 (default) or 2 (the node's `threads`).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2))]
    pub threads: u8,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// `corti bench frames`.
#[derive(Debug, Clone, Args)]
pub struct BenchFramesArgs {
    /// Frames to offer.
    #[arg(long, default_value_t = 5000)]
    pub frames: u64,
    /// Segments per frame.
    #[arg(long, default_value_t = 700)]
    pub segments: usize,
    /// Steps per frame.
    #[arg(long, default_value_t = 100)]
    pub steps: usize,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// What `corti bench pipeline` prints.
#[derive(Debug, Serialize)]
pub struct PipelineReport {
    /// Tone duration, s (simulated).
    pub duration_s: f64,
    /// The cochlea's kernel precision (`f64` or `f32`).
    pub precision: String,
    /// Threads stepping the cochlea (1 or 2).
    pub threads: u8,
    /// Simulated seconds per wall second, `as_fast_as_possible`.
    pub real_time_factor: f64,
    /// Median stapes → place latency in real-time pace, s.
    pub latency_p50_s: f64,
    /// 99th percentile of it, s.
    pub latency_p99_s: f64,
    /// Windows the latency figures come from.
    pub latency_windows: usize,
    /// What the `as_fast_as_possible` run delivered and lost.
    pub fast: RunCounts,
    /// What the `realtime` run delivered and lost.
    pub realtime: RunCounts,
}

/// Windows and losses of one run.
#[derive(Debug, Serialize)]
pub struct RunCounts {
    /// `characteristic_place` windows received.
    pub windows: usize,
    /// Windows the tone spans.
    pub windows_expected: usize,
    /// Samples the cochlea never stepped (`cochlea/status` `samples_lost`).
    pub samples_lost: u64,
    /// Gaps the cochlea found in `stapes_motion`.
    pub gaps_detected: u64,
    /// Blocks it rejected.
    pub samples_rejected: u64,
}

impl RunCounts {
    fn of(row: &corti_ros::launch::Row) -> Self {
        Self {
            windows: row.windows,
            windows_expected: row.windows_expected,
            samples_lost: row.samples_lost,
            gaps_detected: row.gaps_detected,
            samples_rejected: row.samples_rejected,
        }
    }
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((q * (sorted.len() - 1) as f64).round() as usize).min(sorted.len() - 1)]
}

/// Runs the pipeline figures for a tone of `duration_s`, the cochlea in `precision` on
/// `threads` threads.
pub fn pipeline(duration_s: f64, frequency_hz: f64, precision: &str, threads: u8) -> Result<PipelineReport> {
    if !(duration_s.is_finite() && (0.1..=600.0).contains(&duration_s)) {
        bail!("--duration {duration_s} is out of range: it must be in 0.1..=600 s");
    }
    // The cochlea's precision through a parameter file of its own (a `-p` would reach every node).
    let params = std::env::temp_dir().join(format!("corti-bench-pipeline-{}.yaml", std::process::id()));
    std::fs::write(
        &params,
        format!("cochlea:\n  ros__parameters:\n    precision: {precision}\n    threads: {threads}\n"),
    )
    .with_context(|| format!("writing {}", params.display()))?;
    let ros = RosArgs { params_files: vec![params.clone()], ..RosArgs::default() };
    let report = pipeline_with(duration_s, frequency_hz, precision, threads, &ros);
    let _ = std::fs::remove_file(&params);
    report
}

fn pipeline_with(
    duration_s: f64,
    frequency_hz: f64,
    precision: &str,
    threads: u8,
    ros: &RosArgs,
) -> Result<PipelineReport> {
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().context("starting tokio")?;
    let run = |pace: &str| {
        let opts = Launch {
            ears: Vec::new(),
            freqs: vec![frequency_hz],
            level_db_spl: 10.0,
            duration_s,
            ros: ros.clone(),
            pace: pace.into(),
            json: true,
            external: false,
            wav: None,
            bag: None,
            bag_topic: String::new(),
            gain_db: 0.0,
            audiogram: None,
        };
        rt.block_on(launch::run(opts))
    };
    let fast = run("as_fast_as_possible")?;
    let Some(fast) = fast.first() else { bail!("no result from the as_fast_as_possible run") };
    let real = run("realtime")?;
    let Some(real) = real.first() else { bail!("no result from the realtime run") };
    // The first window includes the stream's start-up (matching, first block): leave it out.
    let mut lat: Vec<f64> = real.latencies_s.iter().skip(1).copied().collect();
    lat.sort_by(f64::total_cmp);
    Ok(PipelineReport {
        duration_s,
        precision: precision.to_string(),
        threads,
        real_time_factor: duration_s / fast.wall_s,
        latency_p50_s: percentile(&lat, 0.5),
        latency_p99_s: percentile(&lat, 0.99),
        latency_windows: lat.len(),
        fast: RunCounts::of(fast),
        realtime: RunCounts::of(real),
    })
}

/// What `corti bench frames` prints.
#[derive(Debug, Serialize)]
pub struct FramesReport {
    /// Frames offered by the publisher.
    pub offered: u64,
    /// Frames the subscriber handed on.
    pub delivered: u64,
    /// Dropped in the publisher's hand-off queue (its thread was behind).
    pub dropped_publisher: u64,
    /// Missing in the subscriber's sequence or dropped in its hand-off.
    pub lost_subscriber: u64,
    /// Wall time, s.
    pub seconds: f64,
    /// Delivered frames per second.
    pub frames_per_s: f64,
    /// Delivered payload, bytes per second.
    pub bytes_per_s: f64,
    /// Bytes per frame.
    pub frame_bytes: usize,
}

/// Pushes `frames` full-size frames through iceoryx2 and counts what arrives.
pub fn frames(frames: u64, segments: usize, steps: usize) -> Result<FramesReport> {
    let ns = format!("bench{}", std::process::id());
    let mut sub = FrameSubscriber::start(&ns)?;
    let mut publisher = FramePublisher::start(&ns, segments, steps)?;
    let len = segments * steps * OUTPUTS;
    let template =
        Frame { sequence: 0, stream_id: 1, first_step: 0, segments, steps, dt_ns: 10_000, data: vec![0.5; len] };
    // Let the subscriber open the service (it retries every 50 ms).
    std::thread::sleep(std::time::Duration::from_millis(300));
    let delivered = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let last_ns = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let (counter, last) = (delivered.clone(), last_ns.clone());
    let start = Instant::now();
    let reader = std::thread::spawn(move || {
        while sub.rx.blocking_recv().is_some() {
            counter.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            last.store(start.elapsed().as_nanos() as u64, std::sync::atomic::Ordering::Relaxed);
        }
    });
    for k in 0..frames {
        publisher.offer(Frame { first_step: k * steps as u64, ..template.clone() });
        // As fast as the hand-off takes them: yield when the publisher thread is behind.
        std::thread::yield_now();
    }
    // Wait for the tail to arrive (or 2 s).
    let until = Instant::now() + std::time::Duration::from_secs(2);
    let dropped = || publisher.dropped.load(std::sync::atomic::Ordering::Relaxed);
    while delivered.load(std::sync::atomic::Ordering::Relaxed) + dropped() < frames && Instant::now() < until {
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    let seconds = last_ns.load(std::sync::atomic::Ordering::Relaxed) as f64 * 1e-9;
    let dropped_publisher = dropped();
    drop(publisher);
    let got = delivered.load(std::sync::atomic::Ordering::Relaxed);
    // The reader thread ends when the subscriber thread sees no publisher; do not wait for it.
    drop(reader);
    let frame_bytes = len * 4;
    Ok(FramesReport {
        offered: frames,
        delivered: got,
        dropped_publisher,
        lost_subscriber: frames.saturating_sub(got + dropped_publisher),
        seconds,
        frames_per_s: got as f64 / seconds,
        bytes_per_s: (got as usize * frame_bytes) as f64 / seconds,
        frame_bytes,
    })
}

/// `corti bench pipeline`.
pub fn from_cli_pipeline(a: &BenchPipelineArgs) -> Result<()> {
    let r = pipeline(a.duration, a.frequency, &a.precision, a.threads)?;
    if a.json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        println!(
            "pipeline, {} s tone at {} Hz, three nodes in one process, cochlea kernel {} on {} thread{}:",
            r.duration_s,
            a.frequency,
            r.precision,
            r.threads,
            if r.threads == 1 { "" } else { "s" }
        );
        println!("  real-time factor (as_fast_as_possible)   {:>8.2}", r.real_time_factor);
        println!(
            "  stapes -> place latency (realtime)       p50 {:>6.1} ms   p99 {:>6.1} ms   ({} windows)",
            r.latency_p50_s * 1e3,
            r.latency_p99_s * 1e3,
            r.latency_windows
        );
        for (name, c) in [("as_fast_as_possible", &r.fast), ("realtime", &r.realtime)] {
            println!(
                "  {name:<20} {:>5} of {:>5} windows   samples lost {:>7}   gaps {:>3}   rejected {:>3}",
                c.windows, c.windows_expected, c.samples_lost, c.gaps_detected, c.samples_rejected
            );
        }
    }
    Ok(())
}

/// `corti bench frames`.
pub fn from_cli_frames(a: &BenchFramesArgs) -> Result<()> {
    if a.frames == 0 || a.segments == 0 || a.steps == 0 {
        bail!("--frames, --segments and --steps must be > 0");
    }
    let r = frames(a.frames, a.segments, a.steps)?;
    if a.json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        println!(
            "iceoryx2 frames of {} KB: {} offered, {} delivered, {} dropped by the publisher, {} lost by the subscriber",
            r.frame_bytes / 1024,
            r.offered,
            r.delivered,
            r.dropped_publisher,
            r.lost_subscriber
        );
        println!(
            "  {:.0} frames/s, {:.2} GB/s delivered ({:.1} times the 1000 frames/s of a real-time cochlea)",
            r.frames_per_s,
            r.bytes_per_s / 1e9,
            r.frames_per_s / 1000.0
        );
    }
    Ok(())
}
