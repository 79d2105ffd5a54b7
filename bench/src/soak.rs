//! `corti bench soak`: noise through nodes that already run, for minutes, and a line a minute:
//! the resident memory of each node process, the characteristic-place windows and neural-drive
//! frames that arrived, the gaps among them and in the cochlea's input, and the stapes →
//! place latency (p50, p99). At the end, whether memory grew and whether anything was lost.
//!
//! Latency is a window's arrival minus its end in the stream's time, measured from the play
//! reply; with `pace: realtime` it is the delay from the stapes sample to its place. A window
//! gap is a window stamp more than 1.5 windows after the last; a neural gap likewise with the
//! frame period. DDS: run it in a private network namespace (`scripts/soak.sh` does).

use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context, Result};
use futures::StreamExt;
use serde::Serialize;

use corti_wire::msg::StimulusSpec;
use corti_wire::topics;

use corti_ros::args::RosArgs;
use corti_ros::launch::{play, play_client};
use corti_ros::Identity;

use clap::Args;
/// `corti bench soak`.
#[derive(Debug, Clone, Args)]
pub struct BenchSoakArgs {
    /// Namespace of the running nodes.
    #[arg(long, default_value = "/soak")]
    pub ns: String,
    /// Minutes of noise.
    #[arg(long, default_value_t = 10.0)]
    pub minutes: f64,
    /// Noise level, dB SPL.
    #[arg(long, default_value_t = 50.0)]
    pub level_db_spl: f64,
    /// The node processes whose memory to follow: `name=pid,...`.
    #[arg(long, default_value = "")]
    pub pids: String,
    /// Print JSON lines.
    #[arg(long)]
    pub json: bool,
}

/// One minute of the soak.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Minute {
    /// Minute number, from 1.
    pub minute: u32,
    /// Resident memory of each node process at the end of the minute, bytes.
    pub rss_bytes: Vec<(String, u64)>,
    /// Windows that arrived in the minute.
    pub windows: u64,
    /// Missing windows (stamp jumps).
    pub window_gaps: u64,
    /// Neural-drive frames that arrived.
    pub neural_frames: u64,
    /// Missing neural frames (stamp jumps).
    pub neural_gaps: u64,
    /// The cochlea's input gaps and rejected blocks so far (from `cochlea/status`).
    pub cochlea_gaps: u64,
    /// Rejected blocks so far.
    pub cochlea_rejected: u64,
    /// iceoryx2 frames the readout lost so far (its `/diagnostics` `frames_lost`): neural
    /// gaps from there, not from DDS.
    pub readout_frames_lost: u64,
    /// Latency, s: median over the minute's windows.
    pub latency_p50_s: f64,
    /// 99th percentile.
    pub latency_p99_s: f64,
    /// Simulated seconds per wall second over the minute (cochlea).
    pub real_time_factor: f64,
}

fn rss_bytes(pid: u32) -> u64 {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    text.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|kb| kb.parse::<u64>().ok())
        .map_or(0, |kb| kb * 1024)
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((q * (sorted.len() - 1) as f64).round() as usize).min(sorted.len() - 1)]
}

/// Items missing between the last stamp and `t` (s) of a series with period `period_s`: 0
/// unless `t` comes more than 1.5 periods after the last. Remembers `t`.
fn missing(last: &mut Option<f64>, t: f64, period_s: f64) -> u64 {
    let gap = last.filter(|&l| t - l > 1.5 * period_s).map_or(0, |l| ((t - l) / period_s).round() as u64 - 1);
    *last = Some(t);
    gap
}

/// Parses `name=pid,name=pid`.
fn parse_pids(text: &str) -> Result<Vec<(String, u32)>> {
    text.split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|item| {
            let (name, pid) = item.split_once('=').ok_or_else(|| anyhow!("--pids: {item:?} is not name=pid"))?;
            let pid = pid.trim().parse::<u32>().map_err(|_| anyhow!("--pids: {pid:?} is not a process id"))?;
            Ok((name.trim().to_string(), pid))
        })
        .collect()
}

/// Runs the soak; calls `each` with every minute.
pub async fn soak(a: &BenchSoakArgs, mut each: impl FnMut(&Minute)) -> Result<Vec<Minute>> {
    if !(a.minutes.is_finite() && a.minutes > 0.0 && a.minutes <= 24.0 * 60.0) {
        bail!("--minutes {} is out of range: it must be in (0, 1440]", a.minutes);
    }
    let pids = parse_pids(&a.pids)?;
    let ns = corti_ros::args::normalise_namespace(&a.ns)?;
    let lid = Identity::new(&RosArgs { namespace: Some(ns.clone()), ..Default::default() }, "corti_soak", &ns)?;
    let ctx = corti_ros::context()?;
    let mut node = lid.node(&ctx)?;
    let client = play_client(&mut node, &lid)?;
    let places = corti_ros::subscription_with(
        &mut node,
        &lid,
        topics::CHARACTERISTIC_PLACE,
        topics::CHARACTERISTIC_PLACE.deep_qos(),
    )?;
    let drives = corti_ros::subscription(&mut node, &lid, topics::NEURAL_DRIVE)?;
    let status = corti_ros::subscription(&mut node, &lid, topics::COCHLEA_STATUS)?;
    let diagnostics = corti_ros::subscription(&mut node, &lid, topics::DIAGNOSTICS)?;
    let spinner = node.spinner().map_err(|e| anyhow!("{e:?}"))?;
    tokio::spawn(spinner.spin());
    let _ = tokio::time::timeout(Duration::from_secs(5), client.wait_for_service(&node)).await;
    tokio::time::sleep(Duration::from_millis(1000)).await;
    let spec = StimulusSpec {
        kind: StimulusSpec::NOISE,
        level_db_spl: a.level_db_spl,
        duration: a.minutes * 60.0,
        ramp_duration: 5e-3,
        ..Default::default()
    };
    let reply = play(&client, &spec, &ns).await?;
    if !reply.accepted {
        bail!("{ns}: the noise was rejected: {}", reply.message);
    }
    let played = Instant::now();
    let (mut places, mut drives, mut status, mut diagnostics) = (
        Box::pin(places.async_stream()),
        Box::pin(drives.async_stream()),
        Box::pin(status.async_stream()),
        Box::pin(diagnostics.async_stream()),
    );
    let readout_name = format!("{}/readout: readout", ns.trim_end_matches('/'));
    let mut frames_lost = 0u64;
    let minutes = a.minutes.ceil() as u32;
    let mut out = Vec::new();
    let (mut last_place, mut last_drive): (Option<f64>, Option<f64>) = (None, None);
    let mut cochlea = (0u64, 0u64, 0.0f64);
    for minute in 1..=minutes {
        let end = played + Duration::from_secs_f64((f64::from(minute) * 60.0).min(a.minutes * 60.0 + 1.0));
        let mut m = Minute { minute, ..Default::default() };
        let mut latencies = Vec::new();
        let (sim_before, began) = (cochlea.2, Instant::now());
        loop {
            tokio::select! {
                _ = tokio::time::sleep_until(end.into()) => break,
                p = places.next() => {
                    let Some(Ok((p, _))) = p else { continue };
                    if p.stream_id != reply.stream_id { continue }
                    let t = p.header.stamp.seconds();
                    m.window_gaps += missing(&mut last_place, t, p.window);
                    m.windows += 1;
                    latencies.push(played.elapsed().as_secs_f64() - t);
                }
                d = drives.next() => {
                    let Some(Ok((d, _))) = d else { continue };
                    if d.stream_id != reply.stream_id { continue }
                    m.neural_gaps += missing(&mut last_drive, d.header.stamp.seconds(), d.frame_period);
                    m.neural_frames += 1;
                }
                r = diagnostics.next() => {
                    let Some(Ok((r, _))) = r else { continue };
                    for st in r.status.iter().filter(|st| st.name == readout_name) {
                        if let Some(kv) = st.values.iter().find(|kv| kv.key == "frames_lost") {
                            frames_lost = kv.value.parse().unwrap_or(frames_lost);
                        }
                    }
                }
                s = status.next() => {
                    let Some(Ok((s, _))) = s else { continue };
                    if s.stream_id == reply.stream_id {
                        cochlea = (s.gaps_detected, s.samples_rejected, s.sim_time);
                    }
                }
            }
        }
        latencies.sort_by(f64::total_cmp);
        m.latency_p50_s = percentile(&latencies, 0.5);
        m.latency_p99_s = percentile(&latencies, 0.99);
        (m.cochlea_gaps, m.cochlea_rejected, m.readout_frames_lost) = (cochlea.0, cochlea.1, frames_lost);
        m.real_time_factor = (cochlea.2 - sim_before) / began.elapsed().as_secs_f64().max(1e-9);
        m.rss_bytes = pids.iter().map(|(n, p)| (n.clone(), rss_bytes(*p))).collect();
        each(&m);
        out.push(m);
    }
    Ok(out)
}

/// `corti bench soak`: prints the minutes and a verdict; fails if anything was lost.
pub fn from_cli(a: &BenchSoakArgs) -> Result<()> {
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().context("starting tokio")?;
    let json = a.json;
    if !json {
        println!("soak: {} min of noise at {} dB SPL through {}", a.minutes, a.level_db_spl, a.ns);
        println!(
            " min  windows gaps  neural   gaps (iceoryx2 lost)  cochlea gaps/rejected  RTF   latency p50/p99 ms   RSS MB"
        );
    }
    let minutes = rt.block_on(soak(a, |m| {
        if json {
            println!("{}", serde_json::to_string(m).unwrap_or_default());
        } else {
            let rss: Vec<String> = m.rss_bytes.iter().map(|(n, b)| format!("{n} {:.1}", *b as f64 / 1e6)).collect();
            println!(
                "{:>4} {:>8} {:>4} {:>7} {:>6} {:>9}       {:>10}/{:<10} {:>5.2} {:>8.1} {:>8.1}   {}",
                m.minute,
                m.windows,
                m.window_gaps,
                m.neural_frames,
                m.neural_gaps,
                format!("({})", m.readout_frames_lost),
                m.cochlea_gaps,
                m.cochlea_rejected,
                m.real_time_factor,
                m.latency_p50_s * 1e3,
                m.latency_p99_s * 1e3,
                rss.join(", ")
            );
        }
    }))?;
    rt.shutdown_timeout(Duration::from_secs(1));
    let lost: u64 = minutes.iter().map(|m| m.window_gaps + m.neural_gaps).sum::<u64>()
        + minutes.last().map_or(0, |m| m.cochlea_gaps + m.cochlea_rejected);
    // Memory: from the end of minute 1 (start-up done) to the end.
    let growth: Vec<String> = match (minutes.first(), minutes.last()) {
        (Some(a), Some(b)) => a
            .rss_bytes
            .iter()
            .zip(&b.rss_bytes)
            .map(|((n, x), (_, y))| format!("{n} {:+.1} MB", (*y as f64 - *x as f64) / 1e6))
            .collect(),
        _ => Vec::new(),
    };
    println!(
        "soak: {lost} lost (windows, neural frames, cochlea gaps and rejections); memory since minute 1: {}",
        growth.join(", ")
    );
    if lost > 0 {
        bail!("soak: {lost} windows, frames or blocks were lost");
    }
    Ok(())
}
