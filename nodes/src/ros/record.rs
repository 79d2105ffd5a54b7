//! `corti record`: the suite's outputs into a rosbag2 MCAP bag that `ros2 bag play`, Foxglove
//! and `rosbags` open.
//!
//! A node subscribes to `characteristic_place`, `neural_drive`, `cochlea/profile`,
//! `cochlea/status` and `stimulus/stream` under a namespace and writes each message's CDR
//! bytes (re-encoded from the serde mirror, identical to what DDS carried) into
//! `<out>/<name>_0.mcap`: profile `ros2`, schemas `ros2msg` with the `.msg` text embedded,
//! message encoding `cdr`, log time = receive time. Chunks are small (64 KiB, uncompressed)
//! so a crash loses little; on Ctrl-C, the end of `--duration`, or a write error (a full
//! disk) the file is finished properly and `metadata.yaml` is written, so the bag is readable
//! up to the last message written.

use std::collections::BTreeMap;
use std::io::{BufWriter, Write as _};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{anyhow, bail, Context as _, Result};
use futures::StreamExt;

use corti_wire::msg::{CharacteristicPlace, CochleaProfile, CochleaStatus, NeuralDrive, StimulusStream};
use corti_wire::names::{self, RosType};
use corti_wire::qos as wire_qos;

use super::args::RosArgs;
use super::Identity;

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
}

fn now_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0)
}

impl Recorder {
    fn create(dir: &Path) -> Result<Self> {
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
        Ok(Self { writer: Some(writer), channels: Vec::new(), file_name, first_ns: None, last_ns: 0, error: None })
    }

    fn add<T: RosType>(&mut self, topic: &str) -> Result<usize> {
        let w = self.writer.as_mut().ok_or_else(|| anyhow!("the bag is closed"))?;
        let definition = names::ros2msg_definition::<T>().unwrap_or_default();
        let schema = w.add_schema(&T::ros_name(), "ros2msg", definition.as_bytes()).map_err(|e| anyhow!("{e}"))?;
        let mut meta = BTreeMap::new();
        meta.insert("offered_qos_profiles".to_string(), String::new());
        let id = w.add_channel(schema, topic, "cdr", &meta).map_err(|e| anyhow!("{e}"))?;
        self.channels.push(Channel { topic: topic.to_string(), type_name: T::ros_name(), id, count: 0 });
        Ok(self.channels.len() - 1)
    }

    /// Writes one message; after a write error nothing more is written.
    fn write<T: serde::Serialize>(&mut self, channel: usize, msg: &T) {
        if self.error.is_some() {
            return;
        }
        let (Some(w), Some(c)) = (self.writer.as_mut(), self.channels.get_mut(channel)) else { return };
        let Ok(bytes) = corti_wire::cdr::encode(msg) else { return };
        let t = now_ns();
        let header =
            mcap::records::MessageHeader { channel_id: c.id, sequence: c.count as u32, log_time: t, publish_time: t };
        match w.write_to_known_channel(&header, &bytes) {
            Ok(()) => {
                c.count += 1;
                self.first_ns.get_or_insert(t);
                self.last_ns = t;
            }
            Err(e) => self.error = Some(e.to_string()),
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
        std::fs::File::create(&path)
            .and_then(|mut f| f.write_all(y.as_bytes()))
            .with_context(|| format!("writing {}", path.display()))?;
        match &self.error {
            Some(e) => {
                bail!("recording stopped early ({e}); the bag in {} holds what was written before", dir.display())
            }
            None => Ok(()),
        }
    }
}

/// Records the outputs of the nodes under `namespace` into the new bag folder `out`, for
/// `duration_s` (0: until Ctrl-C).
pub async fn record(out: &Path, namespace: &str, duration_s: f64) -> Result<Vec<(String, u64)>> {
    let ns = super::args::normalise_namespace(namespace)?;
    let id = Identity::new(&RosArgs { namespace: Some(ns.clone()), ..Default::default() }, "corti_record", &ns)?;
    let mut rec = Recorder::create(out)?;
    let ctx = super::context()?;
    let mut node = id.node(&ctx)?;
    let places =
        super::subscription::<CharacteristicPlace>(&mut node, &id, names::CHARACTERISTIC_PLACE, wire_qos::ROS_DEFAULT)?;
    let drives = super::subscription::<NeuralDrive>(&mut node, &id, names::NEURAL_DRIVE, wire_qos::ROS_DEFAULT)?;
    let profiles =
        super::subscription::<CochleaProfile>(&mut node, &id, names::COCHLEA_PROFILE, wire_qos::ROS_DEFAULT)?;
    let status = super::subscription::<CochleaStatus>(&mut node, &id, names::COCHLEA_STATUS, wire_qos::ROS_DEFAULT)?;
    let streams = super::subscription::<StimulusStream>(&mut node, &id, names::STIMULUS_STREAM, wire_qos::LATCHED)?;
    let resolved = |t: &str| id.resolve(t).map(|n| n.to_string());
    let c_place = rec.add::<CharacteristicPlace>(&resolved(names::CHARACTERISTIC_PLACE)?)?;
    let c_drive = rec.add::<NeuralDrive>(&resolved(names::NEURAL_DRIVE)?)?;
    let c_profile = rec.add::<CochleaProfile>(&resolved(names::COCHLEA_PROFILE)?)?;
    let c_status = rec.add::<CochleaStatus>(&resolved(names::COCHLEA_STATUS)?)?;
    let c_stream = rec.add::<StimulusStream>(&resolved(names::STIMULUS_STREAM)?)?;
    let spinner = node.spinner().map_err(|e| anyhow!("{e:?}"))?;
    tokio::spawn(spinner.spin());
    let (mut p, mut d, mut f, mut s, mut k) = (
        Box::pin(places.async_stream()),
        Box::pin(drives.async_stream()),
        Box::pin(profiles.async_stream()),
        Box::pin(status.async_stream()),
        Box::pin(streams.async_stream()),
    );
    let until = (duration_s > 0.0).then(|| Instant::now() + Duration::from_secs_f64(duration_s));
    let stop = async {
        match until {
            Some(t) => tokio::time::sleep_until(t.into()).await,
            None => std::future::pending().await,
        }
    };
    tokio::pin!(stop);
    loop {
        tokio::select! {
            _ = &mut stop => break,
            _ = tokio::signal::ctrl_c() => break,
            m = p.next() => if let Some(Ok((m, _))) = m { rec.write(c_place, &m) },
            m = d.next() => if let Some(Ok((m, _))) = m { rec.write(c_drive, &m) },
            m = f.next() => if let Some(Ok((m, _))) = m { rec.write(c_profile, &m) },
            m = s.next() => if let Some(Ok((m, _))) = m { rec.write(c_status, &m) },
            m = k.next() => if let Some(Ok((m, _))) = m { rec.write(c_stream, &m) },
        }
        if rec.error.is_some() {
            break;
        }
    }
    let counts = rec.channels.iter().map(|c| (c.topic.clone(), c.count)).collect();
    rec.finish(out)?;
    drop(ctx);
    Ok(counts)
}

/// `corti record` from its command-line arguments.
pub fn from_cli(a: &crate::cli::RecordArgs) -> Result<()> {
    let out: PathBuf = a.output.clone();
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().context("starting tokio")?;
    let counts = rt.block_on(record(&out, &a.ns, a.duration))?;
    for (topic, n) in counts {
        eprintln!("{topic}: {n} messages");
    }
    eprintln!("bag: {}", out.display());
    Ok(())
}
