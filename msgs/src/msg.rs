//! Messages: `corti_msgs/msg/*` and the standard types they contain.

use serde::{Deserialize, Serialize};

/// `builtin_interfaces/msg/Time`: seconds and nanoseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds, 0 to 999 999 999.
    pub nanosec: u32,
}

impl Time {
    /// The time `seconds` after the epoch, rounded to the nanosecond (negative times clamp to 0).
    pub fn from_seconds(seconds: f64) -> Self {
        let ns = (seconds.max(0.0) * 1e9).round() as u64;
        Self { sec: (ns / 1_000_000_000).min(i32::MAX as u64) as i32, nanosec: (ns % 1_000_000_000) as u32 }
    }

    /// Seconds as a float.
    pub fn seconds(&self) -> f64 {
        f64::from(self.sec) + 1e-9 * f64::from(self.nanosec)
    }
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Header {
    /// Simulation time of the message's first sample.
    pub stamp: Time,
    /// Coordinate frame (empty for Corti's messages).
    pub frame_id: String,
}

/// `corti_msgs/msg/StapesMotion`: a block of stapes motion.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StapesMotion {
    /// Stamp of the first sample.
    pub header: Header,
    /// New for every stimulus.
    pub stream_id: u32,
    /// Index of `samples[0]` in the stream.
    pub first_sample_index: u64,
    /// Hz.
    pub sample_rate: f64,
    /// [`StapesMotion::DISPLACEMENT`], [`StapesMotion::VELOCITY`] or
    /// [`StapesMotion::ACCELERATION`].
    pub quantity: u8,
    /// The last block of the stream.
    pub end_of_stream: bool,
    /// Samples in the unit of `quantity`.
    pub samples: Vec<f64>,
}

impl StapesMotion {
    /// Samples in m.
    pub const DISPLACEMENT: u8 = 0;
    /// Samples in m/s.
    pub const VELOCITY: u8 = 1;
    /// Samples in m/s².
    pub const ACCELERATION: u8 = 2;
}

/// `corti_msgs/msg/StimulusSpec`: what the stimulus node plays.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StimulusSpec {
    /// One of the kinds below.
    pub kind: u8,
    /// Hz.
    pub frequency: f64,
    /// Hz.
    pub frequency2: f64,
    /// dB SPL re 20 µPa.
    pub level_db_spl: f64,
    /// dB re 20 µPa, the second primary of a DPOAE.
    pub level2_db_spl: f64,
    /// rad.
    pub phase: f64,
    /// s.
    pub duration: f64,
    /// s.
    pub ramp_duration: f64,
    /// s.
    pub delay: f64,
    /// WAV path or bag.
    pub uri: String,
    /// Audio topic of the bag.
    pub bag_topic: String,
    /// s.
    pub start_offset: f64,
    /// dB.
    pub gain_db: f64,
    /// Repeat a file or bag.
    #[serde(rename = "loop")]
    pub looped: bool,
}

impl StimulusSpec {
    /// Silence.
    pub const SILENCE: u8 = 0;
    /// A tone.
    pub const TONE: u8 = 1;
    /// Two tones.
    pub const TWO_TONE: u8 = 2;
    /// A click.
    pub const CLICK: u8 = 3;
    /// A chirp.
    pub const CHIRP: u8 = 4;
    /// Seeded noise.
    pub const NOISE: u8 = 5;
    /// A WAV file.
    pub const WAV_FILE: u8 = 6;
    /// A rosbag2 bag.
    pub const BAG: u8 = 7;
    /// DPOAE primaries (f1 < f2, L1, L2 in the ear canal).
    pub const DPOAE: u8 = 8;
}

/// `corti_msgs/msg/CochleaGeometry` (latched).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CochleaGeometry {
    /// Stamp.
    pub header: Header,
    /// Model name.
    pub model: String,
    /// Segments.
    pub n_segments: u32,
    /// m.
    pub length: f64,
    /// m from the base.
    pub position: Vec<f32>,
    /// Hz.
    pub characteristic_frequency: Vec<f32>,
    /// iceoryx2 service name, "" if off.
    pub bulk_service: String,
    /// The hearing loss applied (`HZ:DB,…`, dB HL), "" for the normal ear.
    pub audiogram: String,
    /// Per segment, the factor on the OHC gain (empty: the normal ear).
    pub ohc_gain: Vec<f32>,
    /// Per segment, dB of inner-hair-cell / neural loss for the readout (empty: none).
    pub ihc_loss_db: Vec<f32>,
}

/// `corti_msgs/msg/CochleaProfile`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CochleaProfile {
    /// Stamp of the window's last step.
    pub header: Header,
    /// Stream.
    pub stream_id: u32,
    /// Step of the window's end.
    pub step_index: u64,
    /// [`CochleaProfile::SNAPSHOT`], [`CochleaProfile::PEAK_ABS`] or [`CochleaProfile::RMS`].
    pub reduction: u8,
    /// s.
    pub window: f64,
    /// m.
    pub bm_displacement: Vec<f32>,
    /// m.
    pub rl_displacement: Vec<f32>,
    /// V.
    pub ohc_potential: Vec<f32>,
    /// m/s: the rms of the RL velocity over the window, whatever the reduction (empty in
    /// profiles of an earlier cochlea and in decimated frames).
    pub rl_velocity_rms: Vec<f32>,
    /// m: the rms of the RL displacement over the window (empty likewise).
    pub rl_displacement_rms: Vec<f32>,
}

impl CochleaProfile {
    /// The window's last step.
    pub const SNAPSHOT: u8 = 0;
    /// Largest magnitude over the window.
    pub const PEAK_ABS: u8 = 1;
    /// Root mean square over the window.
    pub const RMS: u8 = 2;
}

/// `corti_msgs/msg/CochleaStatus`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CochleaStatus {
    /// Stamp.
    pub header: Header,
    /// Stream.
    pub stream_id: u32,
    /// The stream's position: index of its next sample (stepped, or skipped in gaps and shed).
    pub step_index: u64,
    /// s.
    pub sim_time: f64,
    /// Simulated over wall-clock seconds.
    pub real_time_factor: f64,
    /// Rejected StapesMotion messages.
    pub samples_rejected: u64,
    /// Gaps or overlaps seen.
    pub gaps_detected: u64,
    /// Samples never stepped: shed when the cochlea fell behind, missing in gaps, or refused
    /// on a full queue.
    pub samples_lost: u64,
    /// "idle", "running", "ended", ...
    pub state: String,
}

/// `corti_msgs/msg/CharacteristicPlace`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CharacteristicPlace {
    /// Stamp.
    pub header: Header,
    /// Stream.
    pub stream_id: u32,
    /// s.
    pub window: f64,
    /// Segment of the peak.
    pub peak_index: u32,
    /// m from the base.
    pub peak_position: f32,
    /// m.
    pub peak_value: f32,
    /// Hz.
    pub characteristic_frequency: f32,
    /// Hz, NaN if unknown.
    pub stimulus_frequency: f32,
    /// m, NaN if unknown.
    pub place_error: f32,
    /// Secondary peaks, largest first: m from the base.
    pub secondary_position: Vec<f32>,
    /// Their values, m.
    pub secondary_value: Vec<f32>,
    /// Greenwood's frequency at each, Hz.
    pub secondary_frequency: Vec<f32>,
}

/// `corti_msgs/msg/StimulusStream`: the StimulusSpec of a stream.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StimulusStream {
    /// Stamp: the time of the stream's first sample, s (0 for a new stream; for a
    /// continuation, its place in the timeline of the stream it continues).
    pub header: Header,
    /// Stream.
    pub stream_id: u32,
    /// Hz.
    pub sample_rate: f64,
    /// Samples in the stream, delay included.
    pub samples: u64,
    /// What it plays.
    pub stimulus: StimulusSpec,
    /// 0, or the stream this one continues (after a cochlea restart or reset mid-stream: the
    /// same sound goes on under this id, indices from 0, the cochlea from rest).
    pub continues_stream_id: u32,
    /// Samples of the continued stream played before this one took over.
    pub continues_from_sample: u64,
}

/// `corti_msgs/msg/NeuralDrive`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct NeuralDrive {
    /// Stamp.
    pub header: Header,
    /// Stream.
    pub stream_id: u32,
    /// s.
    pub frame_period: f64,
    /// Hz per channel.
    pub characteristic_frequency: Vec<f32>,
    /// spikes/s per channel: high-spontaneous-rate fibres.
    pub rate: Vec<f32>,
    /// spikes/s per channel: medium-spontaneous-rate fibres.
    pub rate_msr: Vec<f32>,
    /// spikes/s per channel: low-spontaneous-rate fibres.
    pub rate_lsr: Vec<f32>,
}

/// `corti_msgs/msg/NeuralSpikes`: the spikes of one `neural_drive` frame period.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct NeuralSpikes {
    /// Stamp: the frame's end (simulated time).
    pub header: Header,
    /// Stream.
    pub stream_id: u32,
    /// s.
    pub frame_period: f64,
    /// Fibres per channel and type.
    pub fibres_per_type: u16,
    /// Hz per channel.
    pub characteristic_frequency: Vec<f32>,
    /// Per spike: channel.
    pub channel: Vec<u16>,
    /// Per spike: [`NeuralSpikes::HSR`], [`NeuralSpikes::MSR`] or [`NeuralSpikes::LSR`].
    pub fibre_type: Vec<u8>,
    /// Per spike: fibre within its channel and type.
    pub fibre: Vec<u16>,
    /// Per spike: s after the frame's start.
    pub time: Vec<f32>,
}

impl NeuralSpikes {
    /// High spontaneous rate.
    pub const HSR: u8 = 0;
    /// Medium spontaneous rate.
    pub const MSR: u8 = 1;
    /// Low spontaneous rate.
    pub const LSR: u8 = 2;
}

/// `corti_msgs/msg/OtoacousticEmission`: the ear-canal pressure at the probe, stimulus
/// included, one message per profile window.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct OtoacousticEmission {
    /// Stamp: simulation time of the first sample.
    pub header: Header,
    /// Stream.
    pub stream_id: u32,
    /// Index of the first sample within the stream.
    pub first_sample_index: u64,
    /// Hz.
    pub sample_rate: f64,
    /// Pa, after each step.
    pub pressure: Vec<f64>,
}

/// `corti_msgs/msg/DpoaeResult`: a DPOAE read from the end of a two-tone stream. Levels are
/// dB re 20 µPa amplitude.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DpoaeResult {
    /// Stamp: simulation time of the stream's end.
    pub header: Header,
    /// Stream.
    pub stream_id: u32,
    /// Hz.
    pub f1: f64,
    /// Hz.
    pub f2: f64,
    /// Hz, `2 f1 - f2`.
    pub fdp: f64,
    /// dB, asked for.
    pub l1_db: f64,
    /// dB, asked for.
    pub l2_db: f64,
    /// dB, measured in the ear canal.
    pub l1_measured_db: f64,
    /// dB, measured in the ear canal.
    pub l2_measured_db: f64,
    /// dB.
    pub ldp_db: f64,
    /// rad.
    pub phase_rad: f64,
    /// dB.
    pub noise_floor_db: f64,
    /// dB.
    pub snr_db: f64,
    /// `snr_db >= 6`.
    pub present: bool,
    /// Steady over the window.
    pub steady: bool,
    /// dB, `2 f2 - f1`.
    pub l_2f2_f1_db: f64,
    /// dB, `3 f1 - 2 f2`.
    pub l_3f1_2f2_db: f64,
    /// `"20uPa_amplitude"`.
    pub level_ref: String,
}
