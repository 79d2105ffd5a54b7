//! Standard and foreign messages the nodes use: `diagnostic_msgs` for `/diagnostics`,
//! `rosgraph_msgs/Clock` for `/clock`, ros-drivers' `audio_common_msgs` audio for
//! `stimulus/audio_in`, and `sensor_msgs/Image` for the readout's live `cochleagram` (serde
//! mirrors, field for field).

use serde::{Deserialize, Serialize};

use crate::msg::{Header, Time};

/// `diagnostic_msgs/msg/KeyValue`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct KeyValue {
    /// What is measured.
    pub key: String,
    /// Its value, as text.
    pub value: String,
}

/// `diagnostic_msgs/msg/DiagnosticStatus`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    /// OK, WARN, ERROR or STALE.
    pub level: u8,
    /// `node_name: component`.
    pub name: String,
    /// One line for humans.
    pub message: String,
    /// The hardware or process it runs on.
    pub hardware_id: String,
    /// Counters and figures.
    pub values: Vec<KeyValue>,
}

impl DiagnosticStatus {
    /// All well.
    pub const OK: u8 = 0;
    /// Something to look at (e.g. rejected input, gaps).
    pub const WARN: u8 = 1;
    /// Not working.
    pub const ERROR: u8 = 2;
    /// No recent information.
    pub const STALE: u8 = 3;
}

/// `diagnostic_msgs/msg/DiagnosticArray`, published on `/diagnostics`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticArray {
    /// Stamp of the report.
    pub header: Header,
    /// One status per component.
    pub status: Vec<DiagnosticStatus>,
}

/// `rosgraph_msgs/msg/Clock`, published on `/clock`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Clock {
    /// The simulated time.
    pub clock: Time,
}

/// `audio_common_msgs/msg/AudioData` of ros-drivers: raw interleaved samples.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AudioData {
    /// Bytes in the stream's sample format.
    pub data: Vec<u8>,
}

/// `audio_common_msgs/msg/AudioInfo` of ros-drivers: the format of an audio topic.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AudioInfo {
    /// Interleaved channels.
    pub channels: u8,
    /// Hz.
    pub sample_rate: u32,
    /// `S16LE`, `S32LE`, `F32LE`, ...
    pub sample_format: String,
    /// bit/s (of compressed codings).
    pub bitrate: u32,
    /// `wave` (raw PCM), `mp3`, ...
    pub coding_format: String,
}

/// `audio_common_msgs/msg/AudioDataStamped` of ros-drivers (what `audio_capture` publishes).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AudioDataStamped {
    /// Stamp of the first sample.
    pub header: Header,
    /// The samples.
    pub audio: AudioData,
}

/// `sensor_msgs/msg/Image`: a picture, row by row from the top.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Image {
    /// Stamp and frame.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Pixel format: `rgb8`, `mono16`, … (`sensor_msgs/image_encodings`).
    pub encoding: String,
    /// 1 if multi-byte pixels are big-endian.
    pub is_bigendian: u8,
    /// Bytes per row.
    pub step: u32,
    /// `height × step` bytes.
    pub data: Vec<u8>,
}
