//! `corti record`: the suite's outputs into a rosbag2 MCAP bag that `ros2 bag play`, Foxglove
//! and `rosbags` open.
//!
//! A node subscribes to `characteristic_place`, `neural_drive`, `cochlea/profile`,
//! `cochlea/status` and `stimulus/stream` under a namespace and writes each message's CDR
//! bytes (re-encoded from the serde mirror, identical to what DDS carried) into
//! `<out>/<name>_0.mcap`: profile `ros2`, schemas `ros2msg` with the `.msg` text embedded,
//! message encoding `cdr`, log time = receive time. Chunks are small (64 KiB, uncompressed)
//! so a crash loses little; on Ctrl-C, the end of `--duration`, or a write error the file is
//! finished properly and `metadata.yaml` is written, so the bag is readable up to the last
//! message written.
//!
//! With `frames_every` = N > 0 the cochlea's iceoryx2 frames (same host) are recorded too,
//! decimated to every N-th step, on `<ns>/cochlea/frames_decimated` as `CochleaProfile`
//! SNAPSHOTs: `step_index` the step after the snapshot (as for profiles), `window` = N dt,
//! `rl_displacement` (m) filled, `bm_displacement` and `ohc_potential` empty (the frames
//! carry RL displacement and velocity only).
//!
//! A full disk: the recorder checks the free space of the bag's device every 64 KiB of
//! messages and stops while at least `keep_free` bytes remain, so that the last chunk, the
//! summary and `metadata.yaml` still fit (the bag is complete up to that moment). With
//! `keep_free` = 0 it writes until the device refuses; the bag is then finished as far as the
//! device allows.

use std::collections::BTreeMap;
use std::io::{BufWriter, Write as _};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{anyhow, bail, Context as _, Result};
use futures::StreamExt;

use corti_wire::msg::CochleaProfile;
use corti_wire::names::{self, RosType};
use corti_wire::topics::{self, Topic};

use crate::args::RosArgs;
use crate::Identity;

use clap::Args;
/// `corti record`.
#[derive(Debug, Clone, Args)]
pub struct RecordArgs {
    /// The new bag folder.
    #[arg(long, short = 'o', value_name = "DIR")]
    pub output: PathBuf,
    /// Namespace of the nodes (e.g. `/left`).
    #[arg(long, default_value = "/")]
    pub ns: String,
    /// Seconds to record (0: until Ctrl-C).
    #[arg(long, default_value_t = 0.0)]
    pub duration: f64,
    /// Stop, and finish the bag, when less than this much space is left on its device, MB
    /// (10^6 bytes); 0 = write until the disk refuses.
    #[arg(long, default_value_t = 16.0)]
    pub keep_free_mb: f64,
    /// Also record the cochlea's iceoryx2 frames (same host only), every N-th step, as
    /// `CochleaProfile` SNAPSHOTs of the RL displacement on `cochlea/frames_decimated`
    /// (0 = no frames; 100 = 1 kHz at the default 10 µs step).
    #[arg(long, default_value_t = 0)]
    pub frames_every: u64,
    /// Also record the readout's live `cochleagram` pictures (`sensor_msgs/Image`; about
    /// 0.3 MB each at 20 per simulated second with the defaults).
    #[arg(long)]
    pub cochleagram: bool,
}

/// One recorded topic.
struct Channel {
    topic: String,
    type_name: String,
    id: u16,
    count: u64,
}

/// The MCAP writer and what `metadata.yaml` needs.
struct Recorder {
    writer: Option<mcap::Writer<BufWriter<std::fs::File>>>,
    channels: Vec<Channel>,
    file_name: String,
    first_ns: Option<u64>,
    last_ns: u64,
    error: Option<String>,
    /// The bag folder (its device's free space is checked).
    dir: PathBuf,
    /// Bytes to keep free on it; 0 = no check.
    keep_free: u64,
    /// Message bytes written since the last check.
    since_check: u64,
}

fn now_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0)
}

impl Recorder {
    fn create(dir: &Path, keep_free: u64) -> Result<Self> {
        if dir.exists() {
            bail!("--output {}: it exists already (a bag is a new folder)", dir.display());
        }
        std::fs::create_dir_all(dir)
            .with_context(|| format!("--output {}: cannot create the folder", dir.display()))?;
        let name = dir.file_name().and_then(|n| n.to_str()).unwrap_or("corti").to_string();
        let file_name = format!("{name}_0.mcap");
        let path = dir.join(&file_name);
        let file = std::fs::File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .compression(None)
            .chunk_size(Some(64 * 1024))
            .create(BufWriter::new(file))
            .map_err(|e| anyhow!("{}: {e}", path.display()))?;
        let mut rec = Self {
            writer: Some(writer),
            channels: Vec::new(),
            file_name,
            first_ns: None,
            last_ns: 0,
            error: None,
            dir: dir.to_path_buf(),
            keep_free,
            since_check: 0,
        };
        rec.check_space();
        if let Some(e) = rec.error.take() {
            let _ = std::fs::remove_dir_all(dir);
            bail!("--output {}: {e}", dir.display());
        }
        Ok(rec)
    }

    /// Sets `error` when the bag's device has less than `keep_free` bytes free.
    fn check_space(&mut self) {
        self.since_check = 0;
        if self.keep_free == 0 {
            return;
        }
        match rustix::fs::statvfs(&self.dir) {
            Ok(st) => {
                let free = st.f_bavail.saturating_mul(st.f_frsize);
                if free < self.keep_free {
                    self.error = Some(format!(
                        "the disk is full: {free} bytes free on the device of {}, less than the {} kept free to finish the bag (--keep-free-mb)",
                        self.dir.display(),
                        self.keep_free
                    ));
                }
            }
            Err(e) => self.error = Some(format!("cannot tell the free space of {}: {e}", self.dir.display())),
        }
    }

    /// A channel for the fully qualified `topic` of `type_name` whose `.msg` text is
    /// `definition`; returns its index.
    fn add_channel(&mut self, topic: &str, type_name: String, definition: String) -> Result<usize> {
        let w = self.writer.as_mut().ok_or_else(|| anyhow!("the bag is closed"))?;
        let schema = w.add_schema(&type_name, "ros2msg", definition.as_bytes()).map_err(|e| anyhow!("{e}"))?;
        let mut meta = BTreeMap::new();
        meta.insert("offered_qos_profiles".to_string(), String::new());
        let id = w.add_channel(schema, topic, "cdr", &meta).map_err(|e| anyhow!("{e}"))?;
        self.channels.push(Channel { topic: topic.to_string(), type_name, id, count: 0 });
        Ok(self.channels.len() - 1)
    }

    /// Writes one message's CDR bytes; after a write error nothing more is written.
    fn write_cdr(&mut self, channel: usize, bytes: &[u8]) {
        if self.error.is_some() {
            return;
        }
        let (Some(w), Some(c)) = (self.writer.as_mut(), self.channels.get_mut(channel)) else { return };
        let t = now_ns();
        let header =
            mcap::records::MessageHeader { channel_id: c.id, sequence: c.count as u32, log_time: t, publish_time: t };
        match w.write_to_known_channel(&header, bytes) {
            Ok(()) => {
                c.count += 1;
                self.first_ns.get_or_insert(t);
                self.last_ns = t;
                self.since_check += bytes.len() as u64;
                if self.since_check >= 64 * 1024 {
                    self.check_space();
                }
            }
            Err(e) => self.error = Some(format!("{}: {e}", self.dir.join(&self.file_name).display())),
        }
    }

    /// Finishes the MCAP file and writes `metadata.yaml`.
    fn finish(&mut self, dir: &Path) -> Result<()> {
        if let Some(mut w) = self.writer.take() {
            if let Err(e) = w.finish() {
                self.error.get_or_insert(format!("finishing the MCAP file: {e}"));
            }
        }
        let start = self.first_ns.unwrap_or_else(now_ns);
        let duration = self.last_ns.saturating_sub(start);
        let total: u64 = self.channels.iter().map(|c| c.count).sum();
        let mut y = String::new();
        y.push_str("rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n");
        y.push_str(&format!("  duration:\n    nanoseconds: {duration}\n"));
        y.push_str(&format!("  starting_time:\n    nanoseconds_since_epoch: {start}\n"));
        y.push_str(&format!("  message_count: {total}\n  topics_with_message_count:\n"));
        for c in &self.channels {
            y.push_str(&format!(
                "    - topic_metadata:\n        name: {}\n        type: {}\n        serialization_format: cdr\n        offered_qos_profiles: \"\"\n        type_description_hash: \"\"\n      message_count: {}\n",
                c.topic, c.type_name, c.count
            ));
        }
        y.push_str("  compression_format: \"\"\n  compression_mode: \"\"\n");
        y.push_str(&format!("  relative_file_paths:\n    - {}\n", self.file_name));
        y.push_str(&format!(
            "  files:\n    - path: {}\n      starting_time:\n        nanoseconds_since_epoch: {start}\n      duration:\n        nanoseconds: {duration}\n      message_count: {total}\n",
            self.file_name
        ));
        y.push_str("  custom_data: ~\n  ros_distro: jazzy\n");
        let path = dir.join("metadata.yaml");
        let written = std::fs::File::create(&path).and_then(|mut f| f.write_all(y.as_bytes()));
        match (&self.error, written) {
            (None, Ok(())) => Ok(()),
            (None, Err(e)) => bail!("writing {}: {e}", path.display()),
            (Some(e), Ok(())) => bail!(
                "recording stopped early: {e}; the bag in {} holds the {total} messages written before",
                dir.display()
            ),
            (Some(e), Err(m)) => bail!(
                "recording stopped early: {e}; and writing {} failed too ({m}): the .mcap file holds what was written before",
                path.display()
            ),
        }
    }
}

/// What a recording holds.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// Messages written, per topic.
    pub counts: Vec<(String, u64)>,
    /// With `frames_every` > 0: the iceoryx2 frames received, and those lost (missing from the
    /// publisher's sequence, or refused because the recorder was behind).
    pub frames: Option<(u64, u64)>,
}

/// Records the outputs of the nodes under `namespace` into the new bag folder `out`, for
/// `duration_s` (0: until Ctrl-C).
pub async fn record(
    out: &Path,
    namespace: &str,
    duration_s: f64,
    keep_free: u64,
    frames_every: u64,
    cochleagram: bool,
) -> Result<Recording> {
    let ns = crate::args::normalise_namespace(namespace)?;
    let id = Identity::new(&RosArgs { namespace: Some(ns.clone()), ..Default::default() }, "corti_record", &ns)?;
    let mut rec = Recorder::create(out, keep_free)?;
    let ctx = crate::context()?;
    let mut node = id.node(&ctx)?;
    let resolved = |t: &str| id.resolve(t).map(|n| n.to_string());
    let (tx, mut rx) = tokio::sync::mpsc::channel::<(usize, Vec<u8>)>(4096);
    let asked: [&dyn Recorded; 1] = [&topics::COCHLEAGRAM];
    for topic in RECORDED.iter().chain(asked.iter().filter(|_| cochleagram)) {
        let channel = rec.add_channel(&resolved(topic.row().name)?, topic.row().ros_type_name(), topic.definition())?;
        topic.forward(&mut node, &id, channel, tx.clone())?;
    }
    drop(tx);
    let mut frames = if frames_every > 0 {
        let t = topics::COCHLEA_FRAMES_DECIMATED;
        let c = rec.add_channel(&resolved(t.name())?, t.row.ros_type_name(), Recorded::definition(&t))?;
        Some((crate::frames::FrameSubscriber::start(&ns)?, c))
    } else {
        None
    };
    let spinner = node.spinner().map_err(|e| anyhow!("{e:?}"))?;
    tokio::spawn(spinner.spin());
    let until = (duration_s > 0.0).then(|| Instant::now() + Duration::from_secs_f64(duration_s));
    let stop = async {
        match until {
            Some(t) => tokio::time::sleep_until(t.into()).await,
            None => std::future::pending().await,
        }
    };
    tokio::pin!(stop);
    let mut received = 0u64;
    loop {
        tokio::select! {
            _ = &mut stop => break,
            _ = tokio::signal::ctrl_c() => break,
            Some((channel, bytes)) = rx.recv() => rec.write_cdr(channel, &bytes),
            f = async { match frames.as_mut() { Some((sub, _)) => sub.rx.recv().await, None => std::future::pending().await } } => {
                if let (Some(frame), Some((_, c))) = (f, frames.as_ref()) {
                    received += 1;
                    for snapshot in decimate(&frame, frames_every) {
                        if let Ok(bytes) = corti_wire::cdr::encode(&snapshot) {
                            rec.write_cdr(*c, &bytes);
                        }
                    }
                }
            }
        }
        if rec.error.is_some() {
            break;
        }
    }
    let counts = rec.channels.iter().map(|c| (c.topic.clone(), c.count)).collect();
    let frames = frames.map(|(sub, _)| (received, sub.lost.load(std::sync::atomic::Ordering::Relaxed)));
    rec.finish(out)?;
    drop(ctx);
    Ok(Recording { counts, frames })
}

/// A topic the recorder records: its row, its `.msg` text, and a task that forwards the CDR
/// bytes of every sample (re-encoded from the serde mirror, identical to what DDS carried).
trait Recorded: Sync {
    fn row(&self) -> corti_wire::topics::Row;
    fn definition(&self) -> String;
    fn forward(
        &self,
        node: &mut ros2_client::Node,
        id: &Identity,
        channel: usize,
        tx: tokio::sync::mpsc::Sender<(usize, Vec<u8>)>,
    ) -> Result<()>;
}

impl<T> Recorded for Topic<T>
where
    T: RosType + serde::Serialize + serde::de::DeserializeOwned + Send + Sync + 'static,
{
    fn row(&self) -> corti_wire::topics::Row {
        self.row
    }

    fn definition(&self) -> String {
        names::ros2msg_definition::<T>().unwrap_or_default()
    }

    fn forward(
        &self,
        node: &mut ros2_client::Node,
        id: &Identity,
        channel: usize,
        tx: tokio::sync::mpsc::Sender<(usize, Vec<u8>)>,
    ) -> Result<()> {
        // Deep history: samples wait in DDS while the writer is busy, not lost.
        let sub = crate::subscription_with(node, id, *self, self.deep_qos())?;
        tokio::spawn(async move {
            let mut samples = Box::pin(sub.async_stream());
            while let Some(sample) = samples.next().await {
                let Ok((m, _)) = sample else { continue };
                let Ok(bytes) = corti_wire::cdr::encode(&m) else { continue };
                if tx.send((channel, bytes)).await.is_err() {
                    break;
                }
            }
        });
        Ok(())
    }
}

/// What `corti record` records: the rows of the topic table marked `recorded`.
const RECORDED: [&dyn Recorded; 8] = [
    &topics::CHARACTERISTIC_PLACE,
    &topics::NEURAL_DRIVE,
    &topics::NEURAL_SPIKES,
    &topics::COCHLEA_PROFILE,
    &topics::COCHLEA_STATUS,
    &topics::STIMULUS_STREAM,
    &topics::OTOACOUSTIC_EMISSION,
    &topics::DPOAE,
];

/// The snapshots of one frame at every `every`-th step of its stream (steps `k` with
/// `(k + 1) % every == 0`).
pub fn decimate(frame: &crate::frames::Frame, every: u64) -> Vec<CochleaProfile> {
    let n = frame.segments;
    let dt = frame.dt_ns as f64 * 1e-9;
    (0..frame.steps)
        .filter(|s| every > 0 && (frame.first_step + *s as u64 + 1).is_multiple_of(every))
        .filter_map(|s| {
            let at = s * crate::frames::OUTPUTS * n;
            let rl = frame.data.get(at..at + n)?;
            let step_index = frame.first_step + s as u64 + 1;
            Some(CochleaProfile {
                header: corti_wire::msg::Header {
                    stamp: corti_wire::msg::Time::from_seconds(step_index as f64 * dt),
                    frame_id: String::new(),
                },
                stream_id: frame.stream_id as u32,
                step_index,
                reduction: CochleaProfile::SNAPSHOT,
                window: every as f64 * dt,
                bm_displacement: Vec::new(),
                rl_displacement: rl.to_vec(),
                ohc_potential: Vec::new(),
                rl_velocity_rms: Vec::new(),
                rl_displacement_rms: Vec::new(),
            })
        })
        .collect()
}

/// `corti record` from its command-line arguments.
pub fn from_cli(a: &RecordArgs) -> Result<()> {
    let out: PathBuf = a.output.clone();
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().context("starting tokio")?;
    if !(a.keep_free_mb.is_finite() && a.keep_free_mb >= 0.0) {
        bail!("--keep-free-mb {} is out of range: it must be >= 0", a.keep_free_mb);
    }
    let recording =
        rt.block_on(record(&out, &a.ns, a.duration, (a.keep_free_mb * 1e6) as u64, a.frames_every, a.cochleagram))?;
    for (topic, n) in recording.counts {
        eprintln!("{topic}: {n} messages");
    }
    if let Some((received, lost)) = recording.frames {
        eprintln!("iceoryx2 frames: {received} received, {lost} lost");
    }
    eprintln!("bag: {}", out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The recorder records exactly the rows of the topic table marked `recorded`.
    #[test]
    fn the_recorder_follows_the_topic_table() {
        let mut ours: Vec<&str> = RECORDED.iter().map(|t| t.row().name).collect();
        let mut table: Vec<&str> = topics::ALL.iter().filter(|r| r.recorded).map(|r| r.name).collect();
        ours.sort_unstable();
        table.sort_unstable();
        assert_eq!(ours, table);
        assert!(RECORDED.iter().all(|t| !t.definition().is_empty()), "every recorded type embeds its .msg text");
    }
}
