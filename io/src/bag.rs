//! rosbag2 bags in: MCAP (the default since Iron) and sqlite3 `.db3`, a bag directory with
//! `metadata.yaml` or a bare file, and the sound in them as pressure for
//! [`corti_model::sound`].
//!
//! The message type is picked from the bag's own schema (MCAP schema records, the sqlite
//! `message_definitions` table; built-in definitions when a bag has none) and decoded with
//! [`corti_wire::dynamic`]:
//! - `audio_common_msgs/msg/AudioDataStamped` or `AudioData` of ros-drivers (`uint8[] data`),
//!   with the format from the bag's `audio_common_msgs/msg/AudioInfo` topic: S16LE, S32LE or
//!   F32LE, interleaved channels, coding `wave` (anything else, e.g. mp3, is named and refused);
//! - the typed variant of the other `audio_common` (`AudioStamped`, or an `AudioData` with
//!   `float32_data`, `int32_data`, `int16_data`, `int8_data`, `uint8_data`), rate and channels
//!   from its `info`;
//! - `corti_msgs/msg/StapesMotion` with `quantity = VELOCITY`, taken back to the pressure that
//!   gives that velocity through the flat middle ear.
//!
//! Integer samples are read as full scale = 1 Pa, float samples as pascals, as for WAV files.

use std::path::{Path, PathBuf};

use corti_model::sound::Sound;
use corti_model::stimulus::STAPES_VELOCITY_PER_PA;
use corti_wire::dynamic::{Schema, Value};

/// Why a bag cannot be played.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// A file of the bag is missing, not a regular file, or too large.
    #[error(transparent)]
    File(#[from] crate::file::FileError),
    /// Cannot read the file or folder.
    #[error("cannot read {path}: {why}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The reason.
        why: std::io::Error,
    },
    /// Not a bag, or a damaged one.
    #[error("{path} is not a readable rosbag2 bag: {why}")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// The reason.
        why: String,
    },
    /// No topic to play.
    #[error("{path} has no {what}; its topics: {topics}")]
    NoTopic {
        /// The bag.
        path: PathBuf,
        /// What was looked for.
        what: String,
        /// What it has (`name [type]`, comma separated).
        topics: String,
    },
    /// A format or coding the reader does not take.
    #[error("{path}, topic {topic}: {why}")]
    Unsupported {
        /// The bag.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// What and why.
        why: String,
    },
}

/// A topic of a bag.
#[derive(Debug, Clone, PartialEq)]
pub struct Topic {
    /// Name, e.g. `/audio`.
    pub name: String,
    /// Type, e.g. `audio_common_msgs/msg/AudioDataStamped`.
    pub type_name: String,
    /// The `.msg` definition the bag carries, if any.
    pub definition: Option<String>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Storage {
    Mcap,
    Sqlite,
}

/// An opened bag: its storage files and topics.
#[derive(Debug, Clone)]
pub struct Bag {
    path: PathBuf,
    files: Vec<(Storage, PathBuf)>,
    /// The topics of all files.
    pub topics: Vec<Topic>,
}

fn storage_of(p: &Path) -> Option<Storage> {
    match p.extension().and_then(|e| e.to_str()) {
        Some("mcap") => Some(Storage::Mcap),
        Some("db3") => Some(Storage::Sqlite),
        _ => None,
    }
}

impl Bag {
    /// Opens a bag directory (with `metadata.yaml`) or a bare `.mcap` / `.db3` file.
    pub fn open(path: &Path) -> Result<Self, BagError> {
        let io = |e| BagError::Io { path: path.to_path_buf(), why: e };
        let bad = |why: String| BagError::Malformed { path: path.to_path_buf(), why };
        let meta = std::fs::metadata(path).map_err(io)?;
        let files: Vec<(Storage, PathBuf)> = if meta.is_dir() {
            let yaml = path.join("metadata.yaml");
            let text = crate::file::read_text(&yaml)?;
            let doc: serde_yaml_ng::Value =
                serde_yaml_ng::from_str(&text).map_err(|e| bad(format!("metadata.yaml: {e}")))?;
            let info = &doc["rosbag2_bagfile_information"];
            let storage = match info["storage_identifier"].as_str() {
                Some("mcap") => Storage::Mcap,
                Some("sqlite3") => Storage::Sqlite,
                other => {
                    return Err(bad(format!("metadata.yaml: storage_identifier {other:?} is not mcap or sqlite3")))
                }
            };
            let rel = info["relative_file_paths"].as_sequence().cloned().unwrap_or_default();
            let mut files: Vec<(Storage, PathBuf)> = Vec::new();
            for f in rel.iter().filter_map(|v| v.as_str()) {
                let file =
                    inside(path, f).map_err(|why| bad(format!("metadata.yaml: relative_file_paths {f:?} {why}")))?;
                if files.iter().any(|(_, k)| *k == file) {
                    return Err(bad(format!("metadata.yaml: relative_file_paths lists {f:?} twice")));
                }
                files.push((storage, file));
            }
            if files.is_empty() {
                return Err(bad("metadata.yaml lists no relative_file_paths".into()));
            }
            files
        } else {
            match storage_of(path) {
                Some(s) => vec![(s, path.to_path_buf())],
                None => return Err(bad("a bag is a folder with metadata.yaml, or a .mcap or .db3 file".into())),
            }
        };
        let mut topics: Vec<Topic> = Vec::new();
        for (storage, file) in &files {
            let found = match storage {
                Storage::Mcap => mcap_topics(file)?,
                Storage::Sqlite => sqlite_topics(file)?,
            };
            for t in found {
                if !topics.iter().any(|k| k.name == t.name) {
                    topics.push(t);
                }
            }
        }
        Ok(Self { path: path.to_path_buf(), files, topics })
    }

    /// The serialized payloads of `topic`, in time order: (log time in ns, CDR bytes).
    pub fn messages(&self, topic: &str) -> Result<Vec<(u64, Vec<u8>)>, BagError> {
        let mut out = Vec::new();
        for (storage, file) in &self.files {
            match storage {
                Storage::Mcap => mcap_messages(file, topic, &mut out)?,
                Storage::Sqlite => sqlite_messages(file, topic, &mut out)?,
            }
        }
        out.sort_by_key(|(t, _)| *t);
        Ok(out)
    }

    fn list(&self) -> String {
        let v: Vec<String> = self.topics.iter().map(|t| format!("{} [{}]", t.name, t.type_name)).collect();
        if v.is_empty() {
            "none".into()
        } else {
            v.join(", ")
        }
    }
}

/// The file `rel` of the bag folder `folder`: a relative path that stays inside the folder
/// (no `..`, no absolute path, no symlink out of it), or why not.
fn inside(folder: &Path, rel: &str) -> Result<PathBuf, &'static str> {
    use std::path::Component;
    let r = Path::new(rel);
    if !r.components().all(|c| matches!(c, Component::Normal(_) | Component::CurDir)) || rel.is_empty() {
        return Err("must be a file name inside the bag folder (no absolute path, no `..`)");
    }
    let file = folder.join(r);
    // A symlink may not lead out of the folder (a missing file is named when it is read).
    if let (Ok(real), Ok(root)) = (file.canonicalize(), folder.canonicalize()) {
        if !real.starts_with(root) {
            return Err("leads out of the bag folder (a symlink)");
        }
    }
    Ok(file)
}

fn read_all(file: &Path) -> Result<Vec<u8>, BagError> {
    Ok(crate::file::read_capped(file, crate::file::MAX_BAG_FILE_BYTES)?)
}

/// The MCAP magic, at both ends of a complete file.
const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// Messages of an MCAP file in file order, also of one cut short (no end magic): the stream
/// ends with an error at the damage. Chunk CRCs are checked: a chunk whose bytes changed
/// after it was written is an error ([`mcap_damage`]), not sound.
fn mcap_stream(bytes: &[u8]) -> mcap::McapResult<mcap::MessageStream<'_>> {
    mcap::MessageStream::new_with_options(
        bytes,
        mcap::read::Options::IgnoreEndMagic | mcap::read::Options::ValidateChunkCrcs,
    )
}

/// Whether an error of the message stream is damage to refuse (a CRC mismatch: the bytes
/// are there but wrong) rather than the end of a file cut short (whose complete records
/// play).
fn mcap_damage(e: &mcap::McapError) -> bool {
    matches!(e, mcap::McapError::BadChunkCrc { .. } | mcap::McapError::BadDataCrc { .. })
}

fn mcap_topics(file: &Path) -> Result<Vec<Topic>, BagError> {
    let bytes = read_all(file)?;
    let bad = |e: mcap::McapError| BagError::Malformed { path: file.to_path_buf(), why: e.to_string() };
    // A file that starts as MCAP but lacks the end (a recorder that died, a copy cut short)
    // has no summary: its complete records are read in order.
    let cut_short = bytes.starts_with(MCAP_MAGIC) && !bytes.ends_with(MCAP_MAGIC);
    let summary = match mcap::Summary::read(&bytes) {
        Ok(s) => s,
        Err(_) if cut_short => None,
        Err(e) => return Err(bad(e)),
    };
    let mut topics = Vec::new();
    let channels: Vec<_> = match &summary {
        Some(s) => s.channels.values().cloned().collect(),
        None => {
            // No summary section (a bag cut short): scan the messages.
            let mut seen: Vec<std::sync::Arc<mcap::Channel>> = Vec::new();
            for (k, m) in mcap_stream(&bytes).map_err(bad)?.enumerate() {
                let m = match m {
                    Ok(m) => m,
                    // Damage before the first message: not a bag at all.
                    Err(e) if k == 0 || mcap_damage(&e) => return Err(bad(e)),
                    Err(_) => break,
                };
                if !seen.iter().any(|c| c.id == m.channel.id) {
                    seen.push(m.channel.clone());
                }
            }
            seen.into_iter().map(|c| std::sync::Arc::new(mcap::Channel::clone(&c))).collect()
        }
    };
    for c in channels {
        let (type_name, definition) = match &c.schema {
            Some(s) => {
                (s.name.clone(), (s.encoding == "ros2msg").then(|| String::from_utf8_lossy(&s.data).into_owned()))
            }
            None => (String::new(), None),
        };
        topics.push(Topic { name: c.topic.clone(), type_name, definition });
    }
    Ok(topics)
}

fn mcap_messages(file: &Path, topic: &str, out: &mut Vec<(u64, Vec<u8>)>) -> Result<(), BagError> {
    let bytes = read_all(file)?;
    let bad = |e: mcap::McapError| BagError::Malformed { path: file.to_path_buf(), why: e.to_string() };
    for m in mcap_stream(&bytes).map_err(bad)? {
        // A truncated file ends the stream with an error: keep what came before it.
        let m = match m {
            Ok(m) => m,
            Err(e) if mcap_damage(&e) => return Err(bad(e)),
            // A file cut short: keep what came before the cut.
            Err(_) => break,
        };
        if m.channel.topic == topic {
            out.push((m.log_time, m.data.into_owned()));
        }
    }
    Ok(())
}

fn sqlite(file: &Path) -> Result<rusqlite::Connection, BagError> {
    crate::file::check_regular(file)?;
    rusqlite::Connection::open_with_flags(file, rusqlite::OpenFlags::SQLITE_OPEN_READ_ONLY)
        .map_err(|e| BagError::Malformed { path: file.to_path_buf(), why: e.to_string() })
}

fn sqlite_topics(file: &Path) -> Result<Vec<Topic>, BagError> {
    let db = sqlite(file)?;
    let bad = |e: rusqlite::Error| BagError::Malformed { path: file.to_path_buf(), why: e.to_string() };
    let mut stmt = db.prepare("SELECT name, type FROM topics ORDER BY id").map_err(bad)?;
    let rows = stmt.query_map([], |r| Ok((r.get::<_, String>(0)?, r.get::<_, String>(1)?))).map_err(bad)?;
    let mut topics = Vec::new();
    for row in rows {
        let (name, type_name) = row.map_err(bad)?;
        // Version 8 and later keep the definitions; older bags do not have the table.
        let definition = db
            .query_row(
                "SELECT encoded_message_definition FROM message_definitions WHERE topic_type = ?1 AND encoding = 'ros2msg'",
                [&type_name],
                |r| r.get::<_, String>(0),
            )
            .ok()
            .filter(|d| !d.trim().is_empty());
        topics.push(Topic { name, type_name, definition });
    }
    Ok(topics)
}

fn sqlite_messages(file: &Path, topic: &str, out: &mut Vec<(u64, Vec<u8>)>) -> Result<(), BagError> {
    let db = sqlite(file)?;
    let bad = |e: rusqlite::Error| BagError::Malformed { path: file.to_path_buf(), why: e.to_string() };
    let mut stmt = db
        .prepare(
            "SELECT m.timestamp, m.data FROM messages m JOIN topics t ON m.topic_id = t.id WHERE t.name = ?1 ORDER BY m.timestamp",
        )
        .map_err(bad)?;
    let rows = stmt.query_map([topic], |r| Ok((r.get::<_, i64>(0)?, r.get::<_, Vec<u8>>(1)?))).map_err(bad)?;
    for row in rows {
        let (t, data) = row.map_err(bad)?;
        out.push((t.max(0) as u64, data));
    }
    Ok(())
}

/// The definitions used when a bag carries none.
fn builtin_definition(type_name: &str) -> Option<&'static str> {
    Some(match type_name {
        "audio_common_msgs/msg/AudioDataStamped" => {
            "std_msgs/Header header\naudio_common_msgs/AudioData audio\n\
            ===\nMSG: audio_common_msgs/AudioData\nuint8[] data\n"
        }
        "audio_common_msgs/msg/AudioData" => "uint8[] data\n",
        "audio_common_msgs/msg/AudioInfo" => {
            "uint8 channels\nuint32 sample_rate\nstring sample_format\nuint32 bitrate\nstring coding_format\n"
        }
        "audio_common_msgs/msg/AudioStamped" => {
            "std_msgs/Header header\naudio_common_msgs/Audio audio\n\
            ===\nMSG: audio_common_msgs/Audio\naudio_common_msgs/AudioData audio\naudio_common_msgs/AudioInfo info\n\
            ===\nMSG: audio_common_msgs/AudioData\nfloat32[] float32_data\nint32[] int32_data\nint16[] int16_data\n\
            int8[] int8_data\nuint8[] uint8_data\n\
            ===\nMSG: audio_common_msgs/AudioInfo\nint32 format\nint32 channels\nint32 rate\nint32 chunk\n"
        }
        "corti_msgs/msg/StapesMotion" => {
            "std_msgs/Header header\nuint32 stream_id\nuint64 first_sample_index\n\
            float64 sample_rate\nuint8 quantity\nbool end_of_stream\nfloat64[] samples\n"
        }
        _ => return None,
    })
}

fn schema_of(bag: &Bag, t: &Topic) -> Result<Schema, BagError> {
    let text =
        t.definition.as_deref().or_else(|| builtin_definition(&t.type_name)).ok_or_else(|| BagError::Unsupported {
            path: bag.path.clone(),
            topic: t.name.clone(),
            why: format!("the bag has no definition of {}", t.type_name),
        })?;
    Schema::parse(&t.type_name, text).map_err(|e| BagError::Malformed { path: bag.path.clone(), why: e.to_string() })
}

/// Whether a topic carries sound the reader can play.
pub fn is_playable(type_name: &str) -> bool {
    matches!(
        type_name,
        "audio_common_msgs/msg/AudioDataStamped"
            | "audio_common_msgs/msg/AudioData"
            | "audio_common_msgs/msg/AudioStamped"
            | "audio_common_msgs/msg/Audio"
            | "corti_msgs/msg/StapesMotion"
    )
}

/// The sound of `topic` (or of the first playable topic), channel `channel`, as pressure.
pub fn read_sound(path: &Path, topic: Option<&str>, channel: usize) -> Result<Sound, BagError> {
    let bag = Bag::open(path)?;
    let t = match topic.filter(|t| !t.is_empty()) {
        Some(name) => bag.topics.iter().find(|t| t.name == name).ok_or_else(|| BagError::NoTopic {
            path: path.to_path_buf(),
            what: format!("topic {name}"),
            topics: bag.list(),
        })?,
        None => bag.topics.iter().find(|t| is_playable(&t.type_name)).ok_or_else(|| BagError::NoTopic {
            path: path.to_path_buf(),
            what:
                "audio topic (audio_common_msgs AudioDataStamped, AudioData, AudioStamped, or corti_msgs StapesMotion)"
                    .into(),
            topics: bag.list(),
        })?,
    }
    .clone();
    let unsupported = |why: String| BagError::Unsupported { path: path.to_path_buf(), topic: t.name.clone(), why };
    if !is_playable(&t.type_name) {
        return Err(unsupported(format!("{} is not an audio type this reader plays", t.type_name)));
    }
    let schema = schema_of(&bag, &t)?;
    let decode = |bytes: &[u8]| {
        schema.decode(bytes).map_err(|e| BagError::Malformed { path: path.to_path_buf(), why: e.to_string() })
    };
    let messages = bag.messages(&t.name)?;
    if messages.is_empty() {
        return Err(unsupported("the topic has no messages".into()));
    }
    let mut out: Vec<f32> = Vec::new();
    let rate: f64;
    if t.type_name == "corti_msgs/msg/StapesMotion" {
        let mut r = None;
        for (_, bytes) in &messages {
            let v = decode(bytes)?;
            let q = v.field("quantity").and_then(Value::as_f64).unwrap_or(-1.0);
            if q != 1.0 {
                return Err(unsupported(format!("quantity = {q}: only VELOCITY (1) StapesMotion is replayed")));
            }
            r = r.or(v.field("sample_rate").and_then(Value::as_f64));
            if let Some(Value::List(s)) = v.field("samples") {
                out.extend(s.iter().filter_map(Value::as_f64).map(|x| (x / STAPES_VELOCITY_PER_PA) as f32));
            }
        }
        rate = r.unwrap_or(0.0);
    } else if schema.has_field("float32_data") {
        // The typed variant: arrays per sample type, rate and channels in `info`.
        let (mut r, mut channels) = (None, 1usize);
        for (_, bytes) in &messages {
            let v = decode(bytes)?;
            let audio = v.field("audio").unwrap_or(&v);
            let (data, info) = match audio.field("audio") {
                Some(d) => (d, audio.field("info")),
                None => (audio, None),
            };
            if let Some(info) = info {
                r = r.or(info.field("rate").and_then(Value::as_f64));
                channels = channels_of(info).map_err(unsupported)?;
            }
            let interleaved = typed_samples(data);
            out.extend(interleaved.iter().skip(channel).step_by(channels).copied());
            if channel >= channels {
                return Err(unsupported(format!(
                    "channel {channel} is out of range: the audio has {channels} channel(s)"
                )));
            }
        }
        rate = r.ok_or_else(|| unsupported("no `info.rate`: the sample rate is unknown".into()))?;
    } else {
        // ros-drivers: bytes, with the format on an AudioInfo topic.
        let info_topic =
            bag.topics.iter().find(|k| k.type_name == "audio_common_msgs/msg/AudioInfo").ok_or_else(|| {
                unsupported(
                    "no audio_common_msgs/msg/AudioInfo topic in the bag: sample rate and format unknown".into(),
                )
            })?;
        let info_schema = schema_of(&bag, info_topic)?;
        let infos = bag.messages(&info_topic.name)?;
        let Some((_, first)) = infos.first() else { return Err(unsupported("the AudioInfo topic is empty".into())) };
        let info = info_schema
            .decode(first)
            .map_err(|e| BagError::Malformed { path: path.to_path_buf(), why: e.to_string() })?;
        let coding = info.field("coding_format").and_then(Value::as_str).unwrap_or("wave").to_ascii_lowercase();
        if !(coding.is_empty() || coding == "wave" || coding == "pcm" || coding == "raw") {
            return Err(unsupported(format!(
                "coding_format = {coding:?} is not supported (only raw wave PCM; decode {coding} first)"
            )));
        }
        let format = info.field("sample_format").and_then(Value::as_str).unwrap_or("").to_ascii_uppercase();
        let channels = channels_of(&info).map_err(unsupported)?;
        if channel >= channels {
            return Err(unsupported(format!("channel {channel} is out of range: the audio has {channels} channel(s)")));
        }
        rate = info.field("sample_rate").and_then(Value::as_f64).unwrap_or(0.0);
        let Some(pcm) = crate::audio::PcmFormat::parse(&format) else {
            return Err(unsupported(format!("sample_format = {format:?} is not supported: S16LE, S32LE or F32LE")));
        };
        for (_, bytes) in &messages {
            let v = decode(bytes)?;
            let data = match v.path("audio.data").or_else(|| v.field("data")) {
                Some(Value::Bytes(b)) => b,
                _ => return Err(unsupported("no `data` bytes in the message".into())),
            };
            crate::audio::push_pcm(data, pcm, channels, channel, &mut out);
        }
    }
    let whole = rate.round();
    if !(rate.is_finite() && (rate - whole).abs() < 1e-6 && whole >= 1.0 && whole <= f64::from(u32::MAX)) {
        return Err(unsupported(format!("sample rate {rate} Hz is not a whole number of Hz")));
    }
    Sound::new(whole as u32, out).map_err(|e| unsupported(e.to_string()))
}

/// Most interleaved channels an audio format may declare.
const MAX_CHANNELS: f64 = 64.0;

/// The `channels` of an audio info message: 1 when absent, else a whole number in 1..=64.
fn channels_of(info: &Value) -> Result<usize, String> {
    match info.field("channels").and_then(Value::as_f64) {
        None => Ok(1),
        Some(c) if c.fract() == 0.0 && (1.0..=MAX_CHANNELS).contains(&c) => Ok(c as usize),
        Some(c) => Err(format!("channels = {c} is out of range: it must be 1..=64")),
    }
}

/// The samples of the typed variant's first non-empty array, as full-scale fractions (floats
/// as they are).
fn typed_samples(data: &Value) -> Vec<f32> {
    let list = |name: &str| match data.field(name) {
        Some(Value::List(v)) if !v.is_empty() => Some(v.iter().filter_map(Value::as_f64).collect::<Vec<f64>>()),
        Some(Value::Bytes(b)) if !b.is_empty() => Some(b.iter().map(|&x| f64::from(x)).collect()),
        _ => None,
    };
    if let Some(v) = list("float32_data") {
        return v.into_iter().map(|x| x as f32).collect();
    }
    for (name, scale, offset) in [
        ("int32_data", 2_147_483_648.0, 0.0),
        ("int24_data", 8_388_608.0, 0.0),
        ("int16_data", 32_768.0, 0.0),
        ("int8_data", 128.0, 0.0),
        ("uint8_data", 128.0, 128.0),
    ] {
        if let Some(v) = list(name) {
            return v.into_iter().map(|x| ((x - offset) / scale) as f32).collect();
        }
    }
    Vec::new()
}
