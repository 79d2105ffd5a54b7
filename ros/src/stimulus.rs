//! The stimulus node: `stimulus/play` and `stimulus/stop`, and the `stapes_motion` stream.
//!
//! A play request is checked field by field (the reply names the field and its bound); an
//! accepted one starts a new stream (new `stream_id`, indices from 0) and replaces the one
//! playing. Blocks of `block_samples` are rendered on the fly and paced in real time
//! (`pace: realtime`) or as fast as the cochlea consumes them (`pace: as_fast_as_possible`:
//! at most `credit_s` ahead of the step count the cochlea reports on `cochlea/status`).
//!
//! WAV files (`kind = WAV_FILE`, `uri` a path or `file://` URI): channel `audio_channel`, from
//! `start_offset` for `duration` (0: to the end of the file), scaled by `gain_db`, looped when
//! `loop`, resampled to `sample_rate_hz` ([`corti_model::sound`]); the file is read off the
//! DDS threads, and a missing or bad file is refused in the reply with the file and the reason.

mod roots;

use std::path::PathBuf;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use std::sync::Arc;

use anyhow::{anyhow, Result};
use futures::StreamExt;
use serde::Deserialize;

use corti_io::audio::PcmFormat;
use corti_io::source::SoundSource;
use corti_model::active::StapesInput;
use corti_model::sound::{Playback, PlaybackSpec};
use corti_model::stimulus::{Gate, Stimulus};
use corti_wire::diagnostics::{AudioDataStamped, AudioInfo};
use corti_wire::msg::{CochleaStatus, Header, StapesMotion, StimulusSpec, StimulusStream, Time};
use corti_wire::srv::{PlayStimulusRequest, PlayStimulusResponse, TriggerRequest, TriggerResponse};
use corti_wire::{names, topics};
use ros2_client::Node;

use crate::params::{check, ParamsError};
use crate::Identity;

/// How the stimulus node paces its blocks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Pace {
    /// At the wall clock's pace (or `/clock`'s with `use_sim_time`).
    #[default]
    Realtime,
    /// As fast as the cochlea consumes them, up to `credit_s` ahead of it.
    AsFastAsPossible,
}

impl Pace {
    /// `realtime` or `as_fast_as_possible`, as the parameter spells it.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Realtime => "realtime",
            Self::AsFastAsPossible => "as_fast_as_possible",
        }
    }
}

/// Parameters of the stimulus node.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StimulusParams {
    /// Pace `realtime` by `/clock` (ROS sim time, e.g. `ros2 bag play --clock`) instead of the
    /// wall clock: a stream's samples go out up to `credit_s` ahead of the clock's advance
    /// since the stream started.
    pub use_sim_time: bool,
    /// `realtime` or `as_fast_as_possible`.
    pub pace: Pace,
    /// Hz; must match the cochlea's `1/dt` (default 100 000).
    pub sample_rate_hz: f64,
    /// Samples per `StapesMotion` (default 100 = 1 ms).
    pub block_samples: usize,
    /// How far ahead of the cochlea `as_fast_as_possible` may run, s (default 0.05).
    pub credit_s: f64,
    /// Seed of the noise stimuli.
    pub seed: u64,
    /// Channel of multi-channel sound files to play (0 = first).
    pub audio_channel: usize,
    /// `stimulus/audio_in` (ros-drivers AudioDataStamped): sample rate, Hz.
    pub audio_in_sample_rate_hz: u32,
    /// Its sample format: `S16LE`, `S32LE` or `F32LE` (full scale 1 Pa; floats in Pa).
    pub audio_in_format: PcmFormat,
    /// Its interleaved channels (`audio_channel` picks one).
    pub audio_in_channels: usize,
    /// Its gain, dB.
    pub audio_in_gain_db: f64,
    /// Absolute folders (or single files) that `stimulus/play` may read sound files from;
    /// empty (the default): no file is played on request ([`roots`]).
    pub sound_roots: Vec<PathBuf>,
}

impl Default for StimulusParams {
    fn default() -> Self {
        Self {
            use_sim_time: false,
            pace: Pace::Realtime,
            sample_rate_hz: 100_000.0,
            block_samples: 100,
            credit_s: 0.05,
            seed: 1,
            audio_channel: 0,
            audio_in_sample_rate_hz: 16_000,
            audio_in_format: PcmFormat::S16le,
            audio_in_channels: 1,
            audio_in_gain_db: 0.0,
            sound_roots: Vec::new(),
        }
    }
}

impl StimulusParams {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), ParamsError> {
        check(
            "sample_rate_hz",
            self.sample_rate_hz,
            self.sample_rate_hz >= 1000.0 && self.sample_rate_hz <= 1e7,
            "in 1000..=1e7 Hz",
        )?;
        check("block_samples", self.block_samples, (1..=10_000).contains(&self.block_samples), "in 1..=10000")?;
        check("credit_s", self.credit_s, self.credit_s > 0.0 && self.credit_s <= 1.0, "> 0 and <= 1 s")?;
        check("audio_channel", self.audio_channel, self.audio_channel <= 255, "in 0..=255")?;
        check(
            "audio_in_sample_rate_hz",
            self.audio_in_sample_rate_hz,
            (corti_model::sound::MIN_SAMPLE_RATE_HZ..=corti_model::sound::MAX_SAMPLE_RATE_HZ)
                .contains(&self.audio_in_sample_rate_hz),
            "in 1000..=768000 Hz",
        )?;
        check("audio_in_channels", self.audio_in_channels, (1..=32).contains(&self.audio_in_channels), "in 1..=32")?;
        check(
            "audio_in_gain_db",
            self.audio_in_gain_db,
            (-120.0..=120.0).contains(&self.audio_in_gain_db),
            "in -120..=120 dB",
        )?;
        check("sound_roots", self.sound_roots.len(), self.sound_roots.len() <= 64, "at most 64 paths")?;
        for root in &self.sound_roots {
            check(
                "sound_roots",
                root.display(),
                root.is_absolute() && root.exists(),
                "absolute paths of existing folders or files",
            )?;
        }
        Ok(())
    }
}

/// Longest stimulus accepted, s.
pub const MAX_DURATION_S: f64 = 3600.0;

/// Longest `uri`, bytes (Linux's PATH_MAX).
pub const MAX_URI_BYTES: usize = 4096;

/// Longest `bag_topic`, bytes.
pub const MAX_TOPIC_BYTES: usize = 1024;

/// What a stream plays.
#[derive(Debug, Clone)]
pub enum Source {
    /// Zeros.
    Silence,
    /// A synthetic stimulus.
    Synth(Stimulus),
    /// A sound file still to read ([`load`] turns it into [`Source::Sound`]).
    Wav {
        /// The file.
        path: PathBuf,
        /// Cut, gain, loop and ramps.
        spec: PlaybackSpec,
    },
    /// A bag still to read ([`load`] turns it into [`Source::Sound`]).
    Bag {
        /// The bag (folder or file).
        path: PathBuf,
        /// Its topic ("" = the first audio topic).
        topic: String,
        /// Cut, gain, loop and ramps.
        spec: PlaybackSpec,
    },
    /// Recorded sound at the model rate.
    Sound(Arc<Playback>),
}

/// A request as something to render: the source, its delay in samples and its length.
#[derive(Debug, Clone)]
pub struct Plan {
    /// What to render.
    pub source: Source,
    /// Silent samples first.
    pub delay_samples: u64,
    /// Samples of the stimulus after the delay (0 for a file until [`load`] reads it).
    pub samples: u64,
    /// Samples (delay included) played by earlier streams: a continuation after a cochlea
    /// restart starts here.
    pub skip: u64,
}

impl Plan {
    /// Samples a stream of this plan sends: delay and stimulus, less those skipped.
    pub fn stream_samples(&self) -> u64 {
        (self.delay_samples + self.samples).saturating_sub(self.skip)
    }

    /// The rest of this plan once a stream of it has sent `played` samples.
    pub fn after(&self, played: u64) -> Plan {
        Plan { skip: self.skip + played, ..self.clone() }
    }

    /// Renders the stream's samples from index `start` into `out` (stapes velocity, m/s;
    /// zeros in the delay and after the end).
    pub fn render(&self, start: u64, dt_s: f64, out: &mut [f64]) {
        out.iter_mut().for_each(|v| *v = 0.0);
        // Position in the whole plan, and the first sample after the delay.
        let at = start + self.skip;
        let first = at.max(self.delay_samples);
        let end = (at + out.len() as u64).min(self.delay_samples + self.samples);
        if first >= end {
            return;
        }
        let (k, from) = ((first - at) as usize, first - self.delay_samples);
        let out = &mut out[k..k + (end - first) as usize];
        match &self.source {
            Source::Synth(stim) => {
                let _ = stim.render_into(StapesInput::Velocity, dt_s, from, out);
            }
            Source::Sound(sound) => sound.render_velocity_into(from, out),
            Source::Silence | Source::Wav { .. } | Source::Bag { .. } => {}
        }
    }
}

/// Why a `StimulusSpec` cannot be played (the `stimulus/play` reply's message).
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// A field outside its bound.
    #[error("{name} = {value} is out of range: it must be {bound}")]
    Field {
        /// The `StimulusSpec` field.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The bound, in words.
        bound: &'static str,
    },
    /// An unknown stimulus kind.
    #[error("kind = {0} is out of range: it must be 0..=8")]
    Kind(u8),
    /// The DPOAE primaries could not be calibrated.
    #[error("calibrating the DPOAE primaries: {0}")]
    Calibration(String),
    /// A WAV or bag request without a file.
    #[error("uri is empty: it must name a WAV file or a bag (a path or file:// URI)")]
    EmptyUri,
    /// A text field longer than its bound (a path longer than Linux's PATH_MAX, say).
    #[error("{name} is {bytes} bytes long: it must be at most {limit} bytes")]
    TooLong {
        /// The `StimulusSpec` field.
        name: &'static str,
        /// Its length, bytes.
        bytes: usize,
        /// The bound, bytes.
        limit: usize,
    },
    /// A looped file with no end.
    #[error("duration = 0 with loop = true: a looped file needs a duration > 0 s")]
    EndlessLoop,
    /// The synthetic stimulus is invalid.
    #[error(transparent)]
    Stimulus(#[from] corti_model::stimulus::StimulusError),
    /// The playback settings are invalid.
    #[error(transparent)]
    Playback(#[from] corti_model::sound::SoundError),
    /// The file or bag cannot be played.
    #[error(transparent)]
    Source(#[from] corti_io::source::SourceError),
    /// The file lies outside the node's `sound_roots` (the reply says only that; the reason
    /// is for the local log).
    #[error("{}", roots::REFUSED)]
    NotPermitted(roots::Refusal),
    /// The task that reads the file failed (it panicked or was cancelled); the detail is for
    /// the local log, the reply says only this.
    #[error("reading the file failed (an internal error of the stimulus node; its log has the detail)")]
    Reader(String),
}

impl PlanError {
    /// What the node's own log adds to the reply's message (nothing for most errors).
    fn detail(&self) -> Option<String> {
        match self {
            Self::NotPermitted(why) => Some(why.to_string()),
            Self::Reader(why) => Some(why.clone()),
            _ => None,
        }
    }
}

/// The plan with its file's path resolved under `roots`, or refused (other plans pass).
pub fn confine(mut plan: Plan, roots: &roots::SoundRoots) -> Result<Plan, PlanError> {
    if let Source::Wav { path, .. } | Source::Bag { path, .. } = &mut plan.source {
        *path = roots.resolve(path).map_err(PlanError::NotPermitted)?;
    }
    Ok(plan)
}

fn field(name: &'static str, value: f64, ok: bool, bound: &'static str) -> Result<(), PlanError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(PlanError::Field { name, value, bound })
    }
}

/// Checks a `StimulusSpec` and turns it into a [`Plan`] at `sample_rate_hz`.
pub fn plan(spec: &StimulusSpec, sample_rate_hz: f64, seed: u64) -> Result<Plan, PlanError> {
    // Replies and the stream announcement carry these: keep every packet small.
    for (name, text, limit) in [("uri", &spec.uri, MAX_URI_BYTES), ("bag_topic", &spec.bag_topic, MAX_TOPIC_BYTES)] {
        if text.len() > limit {
            return Err(PlanError::TooLong { name, bytes: text.len(), limit });
        }
    }
    let nyquist = 0.5 * sample_rate_hz;
    field("delay", spec.delay, spec.delay >= 0.0 && spec.delay <= MAX_DURATION_S, ">= 0 and <= 3600 s")?;
    let delay_samples = (spec.delay * sample_rate_hz).round() as u64;
    if spec.kind == StimulusSpec::WAV_FILE || spec.kind == StimulusSpec::BAG {
        return plan_wav(spec, sample_rate_hz, delay_samples);
    }
    field("duration", spec.duration, spec.duration > 0.0 && spec.duration <= MAX_DURATION_S, "> 0 and <= 3600 s")?;
    field(
        "ramp_duration",
        spec.ramp_duration,
        spec.ramp_duration >= 0.0 && 2.0 * spec.ramp_duration <= spec.duration,
        ">= 0 and <= duration / 2",
    )?;
    let level_ok = |l: f64| l.is_finite() && (-50.0..=130.0).contains(&l);
    let gate = Gate { duration_s: spec.duration, onset_s: spec.ramp_duration, offset_s: spec.ramp_duration };
    let freq =
        |name: &'static str, f: f64| field(name, f, f > 0.0 && f < nyquist, "> 0 and below half the sample rate");
    let source = match spec.kind {
        StimulusSpec::SILENCE => Source::Silence,
        StimulusSpec::TONE
        | StimulusSpec::TWO_TONE
        | StimulusSpec::CHIRP
        | StimulusSpec::NOISE
        | StimulusSpec::CLICK => {
            field("level_db_spl", spec.level_db_spl, level_ok(spec.level_db_spl), ">= -50 and <= 130 dB SPL")?;
            Source::Synth(match spec.kind {
                StimulusSpec::TONE => {
                    freq("frequency", spec.frequency)?;
                    field("phase", spec.phase, spec.phase.is_finite(), "finite")?;
                    Stimulus::Tone {
                        frequency_hz: spec.frequency,
                        level_db_spl: spec.level_db_spl,
                        phase_rad: spec.phase,
                        gate,
                    }
                }
                StimulusSpec::TWO_TONE => {
                    freq("frequency", spec.frequency)?;
                    freq("frequency2", spec.frequency2)?;
                    Stimulus::TwoTone {
                        frequency_hz: [spec.frequency, spec.frequency2],
                        level_db_spl: [spec.level_db_spl, spec.level_db_spl],
                        gate,
                    }
                }
                StimulusSpec::CHIRP => {
                    freq("frequency", spec.frequency)?;
                    freq("frequency2", spec.frequency2)?;
                    Stimulus::Chirp {
                        start_hz: spec.frequency,
                        end_hz: spec.frequency2,
                        level_db_spl: spec.level_db_spl,
                        gate,
                    }
                }
                StimulusSpec::NOISE => Stimulus::Noise { level_db_spl: spec.level_db_spl, seed, gate },
                _ => Stimulus::Click { level_db_spl: spec.level_db_spl, width_s: 100e-6, delay_s: 0.0 },
            })
        }
        StimulusSpec::DPOAE => Source::Synth(dpoae_primaries(spec, gate)?),
        other => return Err(PlanError::Kind(other)),
    };
    if let Source::Synth(s) = &source {
        s.validate()?;
    }
    Ok(Plan { source, delay_samples, samples: (spec.duration * sample_rate_hz).round().max(1.0) as u64, skip: 0 })
}

/// The primaries of a DPOAE request: `frequency` = f1 < `frequency2` = f2 on the 20 Hz grid
/// of the cochlea's DP analysis, `level_db_spl` = L1 and `level2_db_spl` = L2 in the ear
/// canal of the default two-port middle ear (the source levels from its linearised model),
/// and no offset ramp (the analysis reads the stream's last 0.1 s).
fn dpoae_primaries(spec: &StimulusSpec, gate: Gate) -> Result<Stimulus, PlanError> {
    let window = corti_model::oae::DpoaeParams::default().window_s;
    field(
        "frequency",
        spec.frequency,
        spec.frequency >= 100.0 && spec.frequency <= 20_000.0,
        ">= 100 and <= 20000 Hz",
    )?;
    field(
        "frequency2",
        spec.frequency2,
        spec.frequency2 >= 1.05 * spec.frequency && spec.frequency2 <= 1.6 * spec.frequency,
        "f2 / f1 >= 1.05 and <= 1.6",
    )?;
    for (name, l) in [("level_db_spl", spec.level_db_spl), ("level2_db_spl", spec.level2_db_spl)] {
        field(name, l, (-20.0..=100.0).contains(&l), ">= -20 and <= 100 dB re 20 µPa in the ear canal")?;
    }
    field("duration", spec.duration, spec.duration >= 0.12, ">= 0.12 s for a DPOAE (the last 0.1 s is analysed)")?;
    let f = [corti_model::oae::on_grid(spec.frequency, window), corti_model::oae::on_grid(spec.frequency2, window)];
    let mut ear = corti_model::active::CochleaConfig::default();
    ear.params.stapes = corti_model::active::Stapes::TwoPort;
    let levels = corti_model::oae::source_levels(&ear, f, [spec.level_db_spl, spec.level2_db_spl])
        .map_err(|e| PlanError::Calibration(e.to_string()))?;
    Ok(Stimulus::TwoTone { frequency_hz: f, level_db_spl: levels, gate: Gate { offset_s: 0.0, ..gate } })
}

/// What a request plays, as the stream announcement says it: a DPOAE's primaries on the
/// analysis grid; every other request as it came.
pub fn as_played(spec: &StimulusSpec) -> StimulusSpec {
    let mut played = spec.clone();
    if spec.kind == StimulusSpec::DPOAE {
        let window = corti_model::oae::DpoaeParams::default().window_s;
        played.frequency = corti_model::oae::on_grid(spec.frequency, window);
        played.frequency2 = corti_model::oae::on_grid(spec.frequency2, window);
    }
    played
}

/// The checks of a WAV or bag request that need no file.
fn plan_wav(spec: &StimulusSpec, sample_rate_hz: f64, delay_samples: u64) -> Result<Plan, PlanError> {
    let path = spec.uri.strip_prefix("file://").unwrap_or(&spec.uri);
    if path.is_empty() {
        return Err(PlanError::EmptyUri);
    }
    let playback = PlaybackSpec {
        start_offset_s: spec.start_offset,
        duration_s: spec.duration,
        gain_db: spec.gain_db,
        looped: spec.looped,
        ramp_s: spec.ramp_duration,
    };
    playback.validate()?;
    if spec.duration > 0.0 {
        field("ramp_duration", spec.ramp_duration, 2.0 * spec.ramp_duration <= spec.duration, "<= duration / 2")?;
    }
    if spec.looped && spec.duration == 0.0 {
        return Err(PlanError::EndlessLoop);
    }
    let samples = (spec.duration * sample_rate_hz).round() as u64;
    let path = PathBuf::from(path);
    let source = if spec.kind == StimulusSpec::BAG {
        Source::Bag { path, topic: spec.bag_topic.clone(), spec: playback }
    } else {
        Source::Wav { path, spec: playback }
    };
    Ok(Plan { source, delay_samples, samples, skip: 0 })
}

/// Reads the file of a WAV plan (blocking I/O); other plans pass through.
pub fn load(plan: Plan, sample_rate_hz: f64, channel: usize) -> Result<Plan, PlanError> {
    let (source, spec) = match &plan.source {
        Source::Wav { path, spec } => (SoundSource::Wav(path.clone()), spec),
        Source::Bag { path, topic, spec } => {
            (SoundSource::Bag { path: path.clone(), topic: Some(topic.clone()) }, spec)
        }
        _ => return Ok(plan),
    };
    let playback = source.playback(channel, sample_rate_hz, spec)?;
    Ok(Plan {
        samples: playback.samples(),
        source: Source::Sound(Arc::new(playback)),
        delay_samples: plan.delay_samples,
        skip: plan.skip,
    })
}

/// The stimulus node's state between events: what plays, the live sound, the cochlea's
/// progress, and the publishers a new stream needs. [`run`] is the event loop; each arm calls
/// one method here and says what it returns.
struct StimulusNode {
    params: StimulusParams,
    motion_pub: Arc<ros2_client::Publisher<StapesMotion>>,
    stream_pub: ros2_client::Publisher<StimulusStream>,
    counters: crate::Counters,
    /// `/clock` in ns since an arbitrary origin, 0 until one arrives (only with use_sim_time).
    sim_clock: Arc<AtomicU64>,
    /// The cochlea's progress: (stream, steps).
    consumed: Arc<(AtomicU32, AtomicU64)>,
    /// When the last status came, ms since `t0` (0: none yet).
    last_status_ms: Arc<AtomicU64>,
    t0: std::time::Instant,
    next_stream: u32,
    playing: Option<Playing>,
    live: Option<Live>,
    /// The parameters of live sound: `params`, with the format of the last good AudioInfo.
    live_params: StimulusParams,
    silent_said: bool,
    /// Where play requests may read files.
    roots: roots::SoundRoots,
}

/// A line for the operator, at a level.
enum Say {
    Info(String),
    Warn(String),
}

impl StimulusNode {
    fn new(
        params: StimulusParams,
        motion_pub: Arc<ros2_client::Publisher<StapesMotion>>,
        stream_pub: ros2_client::Publisher<StimulusStream>,
        sim_clock: Arc<AtomicU64>,
    ) -> Self {
        Self {
            live_params: params.clone(),
            params,
            motion_pub,
            stream_pub,
            counters: crate::Counters::default(),
            sim_clock,
            consumed: Arc::new((AtomicU32::new(0), AtomicU64::new(0))),
            last_status_ms: Arc::new(AtomicU64::new(0)),
            t0: std::time::Instant::now(),
            next_stream: 1,
            playing: None,
            live: None,
            silent_said: false,
            roots: roots::SoundRoots::default(),
        }
    }

    /// A new stream's id, counted in the diagnostics.
    fn new_stream(&mut self) -> u32 {
        let stream_id = self.next_stream;
        self.next_stream += 1;
        self.counters.add("streams_started", 1);
        self.counters.set("stream_id", u64::from(stream_id));
        stream_id
    }

    /// Stops what plays, announces `plan` as a new stream (continuing `continues`: a stream
    /// and its samples already played) and starts sending it; returns its id.
    async fn start_stream(&mut self, plan: Plan, spec: StimulusSpec, continues: Option<(u32, u64)>) -> u32 {
        if let Some(p) = self.playing.take() {
            p.handle.abort();
        }
        let stream_id = self.new_stream();
        let announce = announcement(stream_id, &plan, &spec, continues, self.params.sample_rate_hz);
        if let Err(e) = self.stream_pub.async_publish(announce).await {
            self.counters.add("publish_failures", 1);
            eprintln!("stimulus: announcing stream {stream_id} failed: {e:?}");
        }
        let clock = self.params.use_sim_time.then(|| self.sim_clock.clone());
        self.playing =
            Some(Playing::start(&self.motion_pub, plan, spec, stream_id, &self.params, &self.consumed, clock));
        stream_id
    }

    /// Every 250 ms: a warning, once, when a stream plays and the cochlea has said nothing for
    /// a second.
    fn on_watchdog(&mut self) -> Option<String> {
        let last = self.last_status_ms.load(Ordering::Relaxed);
        let silent = last > 0 && self.t0.elapsed().as_millis() as u64 > last + 1000;
        let busy = self.playing.as_ref().is_some_and(|p| !p.handle.is_finished()) || self.live.is_some();
        let say = (silent && busy && !self.silent_said).then(|| {
            self.counters.add("cochlea_silences", 1);
            self.silent_said = true;
            "no cochlea/status for over 1 s while a stream plays: the cochlea may have stopped (a new one is taken up when it appears)".to_string()
        });
        self.silent_said &= silent;
        say
    }

    /// The cochlea restarted (`why`): what played goes on as a new stream from where the
    /// cochlea was, live sound starts a new stream with its next chunk.
    async fn on_restart(&mut self, restart: Restart) -> String {
        let Restart { why, last } = restart;
        self.counters.add("cochlea_restarts", 1);
        let live_was = self.live.take().map(|l| l.stream_id);
        let going = self.playing.take().filter(|p| !p.handle.is_finished());
        match (going, live_was) {
            (Some(p), _) => {
                p.handle.abort();
                let played = p.progress.load(Ordering::Relaxed);
                let plan = p.plan.after(played);
                if plan.stream_samples() == 0 {
                    return format!("{why}; stream {} had ended", p.stream_id);
                }
                // What the old cochlea had not stepped when it last said where it was is lost.
                let lost = match last {
                    Some((stream, step)) if stream == p.stream_id => played.saturating_sub(step),
                    _ => 0,
                };
                self.counters.add("samples_lost_in_restarts", lost);
                let stream_id = self.start_stream(plan, p.spec, Some((p.stream_id, played))).await;
                format!(
                    "{why}: stream {} goes on as stream {stream_id} from its sample {played} ({:.3} s), the cochlea from rest; \
                     {lost} samples sent to the old cochlea after its last status were never stepped",
                    p.stream_id,
                    played as f64 / self.params.sample_rate_hz
                )
            }
            (None, Some(old)) => format!("{why}: live stream {old} ends; the next audio_in chunk starts a new one"),
            (None, None) => format!("{why}; nothing was playing"),
        }
    }

    /// `stop`: ends what plays.
    fn on_stop(&mut self) -> &'static str {
        match self.playing.take() {
            Some(p) => {
                p.handle.abort();
                "stopped"
            }
            None => "nothing was playing",
        }
    }

    /// A chunk of `audio_in`: live sound, a new stream after 500 ms of silence.
    async fn on_audio(&mut self, a: &AudioDataStamped) -> Option<Say> {
        let fresh = self.live.as_ref().is_none_or(|l| l.last.elapsed() > std::time::Duration::from_millis(500));
        if fresh {
            if let Some(p) = self.playing.take() {
                p.handle.abort();
            }
            let stream_id = self.new_stream();
            match Live::new(&self.live_params, stream_id, &a.header.stamp) {
                Ok(l) => self.live = Some(l),
                Err(why) => {
                    self.counters.add("audio_in_rejected", 1);
                    eprintln!("stimulus: stimulus/audio_in: {why}");
                    return None;
                }
            }
        }
        let l = self.live.as_mut()?;
        match l.push(&a.audio.data, &self.live_params) {
            Ok(blocks) => {
                for msg in blocks {
                    if let Err(e) = self.motion_pub.async_publish(msg).await {
                        self.counters.add("publish_failures", 1);
                        eprintln!("stimulus: publishing live audio failed: {e:?}");
                    }
                }
                None
            }
            Err(why) => {
                self.counters.add("audio_in_rejected", 1);
                Some(Say::Warn(format!("stimulus/audio_in: {why}")))
            }
        }
    }

    /// `audio_info`: a new live format takes effect with the next chunk (a new stream).
    fn on_info(&mut self, info: &AudioInfo) -> Option<Say> {
        match with_audio_info(&self.params, info) {
            Ok(p) if p == self.live_params => None,
            Ok(p) => {
                self.live = None;
                self.live_params = p;
                let lp = &self.live_params;
                Some(Say::Info(format!(
                    "stimulus/audio_info: audio_in is {} channel(s) of {} at {} Hz",
                    lp.audio_in_channels, lp.audio_in_format, lp.audio_in_sample_rate_hz
                )))
            }
            Err(why) => {
                self.counters.add("audio_info_rejected", 1);
                Some(Say::Warn(format!("stimulus/audio_info: {why} (the format stays as it was)")))
            }
        }
    }

    /// `play`: plans (and loads, off the event loop) the requested stimulus; on success it
    /// replaces what plays.
    async fn on_play(&mut self, spec: StimulusSpec) -> (PlayStimulusResponse, Say) {
        let planned = match plan(&spec, self.params.sample_rate_hz, self.params.seed) {
            Ok(p @ Plan { source: Source::Wav { .. } | Source::Bag { .. }, .. }) => match confine(p, &self.roots) {
                Ok(p) => {
                    let (rate, channel) = (self.params.sample_rate_hz, self.params.audio_channel);
                    tokio::task::spawn_blocking(move || load(p, rate, channel))
                        .await
                        .unwrap_or_else(|e| Err(PlanError::Reader(e.to_string())))
                }
                Err(why) => {
                    self.counters.add("files_refused", 1);
                    Err(why)
                }
            },
            other => other,
        };
        match planned {
            Err(why) => {
                self.counters.add("requests_rejected", 1);
                let say = Say::Warn(match why.detail() {
                    Some(detail) => format!("rejected play request: {why} ({detail})"),
                    None => format!("rejected play request: {why}"),
                });
                (PlayStimulusResponse { accepted: false, message: why.to_string(), stream_id: 0 }, say)
            }
            Ok(plan) => {
                let samples = plan.stream_samples();
                let stream_id = self.start_stream(plan, spec, None).await;
                let message = format!("playing stream {stream_id}: {samples} samples");
                (PlayStimulusResponse { accepted: true, message: message.clone(), stream_id }, Say::Info(message))
            }
        }
    }
}

/// Runs the node until `shutdown` fires.
pub async fn run(
    mut node: Node,
    id: Identity,
    params: StimulusParams,
    mut shutdown: tokio::sync::watch::Receiver<bool>,
) -> Result<()> {
    params.validate()?;
    let motion_pub = Arc::new(crate::publisher(&mut node, &id, topics::STAPES_MOTION)?);
    let sim_clock = Arc::new(AtomicU64::new(0));
    let clock_task = if params.use_sim_time { Some(spawn_sim_clock(&mut node, &id, sim_clock.clone())?) } else { None };
    let audio_sub = crate::subscription(&mut node, &id, topics::AUDIO_IN)?;
    let info_sub = crate::subscription(&mut node, &id, topics::AUDIO_INFO)?;
    let stream_pub = crate::publisher(&mut node, &id, topics::STIMULUS_STREAM)?;
    let play = crate::server::<PlayStimulusRequest, PlayStimulusResponse>(
        &mut node,
        &id,
        names::PLAY,
        "corti_msgs",
        "PlayStimulus",
    )?;
    let stop = crate::server::<TriggerRequest, TriggerResponse>(&mut node, &id, names::STOP, "std_srvs", "Trigger")?;
    let (restart_tx, mut restarts) = tokio::sync::mpsc::channel::<Restart>(16);
    let mut me = StimulusNode::new(params.clone(), motion_pub, stream_pub, sim_clock);
    me.roots = roots::SoundRoots::new(&params.sound_roots)?;
    let status_task = spawn_status_watch(&mut node, &id, &me, restart_tx)?;
    for key in [
        "streams_started",
        "requests_rejected",
        "files_refused",
        "publish_failures",
        "cochlea_restarts",
        "samples_lost_in_restarts",
    ] {
        me.counters.set(key, 0);
    }
    let warn_on = &["requests_rejected", "publish_failures", "samples_lost_in_restarts"];
    let diagnostics =
        crate::spawn_diagnostics(&mut node, &id, "stimulus", me.counters.clone(), warn_on, shutdown.clone())?;
    let spinner = node.spinner().map_err(|e| anyhow!("{e:?}"))?;
    tokio::spawn(spinner.spin());
    let (mut audio_stream, mut info_stream) = (Box::pin(audio_sub.async_stream()), Box::pin(info_sub.async_stream()));
    let (mut plays, mut stops) = (Box::pin(play.receive_request_stream()), Box::pin(stop.receive_request_stream()));
    let mut watchdog = tokio::time::interval(std::time::Duration::from_millis(250));
    if me.roots.is_empty() {
        say!(node, Info, "stimulus", "sound files: none on request (parameter sound_roots is empty)");
    } else {
        let shown: Vec<String> = params.sound_roots.iter().map(|r| r.display().to_string()).collect();
        say!(node, Info, "stimulus", "sound files on request: under {}", shown.join(", "));
    }
    loop {
        let said = tokio::select! {
            _ = shutdown.changed() => break,
            _ = watchdog.tick() => me.on_watchdog().map(Say::Warn),
            why = restarts.recv() => match why {
                Some(why) => Some(Say::Warn(me.on_restart(why).await)),
                None => None,
            },
            r = stops.next() => {
                let Some(Ok((req_id, _))) = r else { continue };
                let reply = TriggerResponse { success: true, message: me.on_stop().into() };
                if stop.async_send_response(req_id, reply).await.is_err() {
                    me.counters.add("publish_failures", 1);
                }
                None
            }
            a = audio_stream.next() => match a {
                Some(Ok((a, _))) => me.on_audio(&a).await,
                _ => None,
            },
            i = info_stream.next() => match i {
                Some(Ok((info, _))) => me.on_info(&info),
                _ => None,
            },
            r = plays.next() => {
                let Some(Ok((req_id, req))) = r else { continue };
                let (reply, say) = me.on_play(req.stimulus).await;
                if play.async_send_response(req_id, reply).await.is_err() {
                    me.counters.add("publish_failures", 1);
                }
                Some(say)
            }
        };
        match said {
            Some(Say::Info(line)) => say!(node, Info, "stimulus", "{line}"),
            Some(Say::Warn(line)) => say!(node, Warn, "stimulus", "{line}"),
            None => {}
        }
    }
    if let Some(p) = me.playing.take() {
        p.handle.abort();
    }
    status_task.abort();
    diagnostics.abort();
    if let Some(t) = clock_task {
        t.abort();
    }
    Ok(())
}

/// Follows `/clock` into `sim_clock` (ns, at least 1 once a clock arrived).
fn spawn_sim_clock(node: &mut Node, id: &Identity, sim_clock: Arc<AtomicU64>) -> Result<tokio::task::JoinHandle<()>> {
    let clock_sub = crate::subscription(node, id, topics::CLOCK)?;
    Ok(tokio::spawn(async move {
        let mut s = Box::pin(clock_sub.async_stream());
        while let Some(r) = s.next().await {
            if let Ok((c, _)) = r {
                let ns = (c.clock.seconds() * 1e9).max(1.0) as u64;
                sim_clock.store(ns, Ordering::Relaxed);
            }
        }
    }))
}

/// Follows `cochlea/status`: the cochlea's progress into `me.consumed`, the time of the last
/// status into `me.last_status_ms`, and word of a cochlea restart into `restarts`.
fn spawn_status_watch(
    node: &mut Node,
    id: &Identity,
    me: &StimulusNode,
    restarts: tokio::sync::mpsc::Sender<Restart>,
) -> Result<tokio::task::JoinHandle<()>> {
    let status_sub = crate::subscription(node, id, topics::COCHLEA_STATUS)?;
    let (consumed, last_status_ms, t0) = (me.consumed.clone(), me.last_status_ms.clone(), me.t0);
    Ok(tokio::spawn(async move {
        let mut s = Box::pin(status_sub.async_stream());
        let mut watch = CochleaWatch::default();
        while let Some(r) = s.next().await {
            let Ok((st, info)) = r else { continue };
            consumed.0.store(st.stream_id, Ordering::Relaxed);
            consumed.1.store(st.step_index, Ordering::Relaxed);
            last_status_ms.store(t0.elapsed().as_millis().max(1) as u64, Ordering::Relaxed);
            let last = watch.last;
            if let Some(why) = watch.see(info.publisher_gid(), &st) {
                // A full queue drops the word: the restarts already queued handle it.
                let _ = restarts.try_send(Restart { why, last });
            }
        }
    }))
}

/// The `stimulus/stream` announcement of a stream (`continues`: the stream it continues and
/// the samples of it already played).
fn announcement(
    stream_id: u32,
    plan: &Plan,
    spec: &StimulusSpec,
    continues: Option<(u32, u64)>,
    sample_rate_hz: f64,
) -> StimulusStream {
    let (continues_stream_id, continues_from_sample) = continues.unwrap_or((0, 0));
    StimulusStream {
        header: Header { stamp: Time::from_seconds(plan.skip as f64 / sample_rate_hz), frame_id: String::new() },
        stream_id,
        sample_rate: sample_rate_hz,
        samples: plan.stream_samples(),
        stimulus: as_played(spec),
        continues_stream_id,
        continues_from_sample,
    }
}

/// The stream being played.
struct Playing {
    handle: tokio::task::JoinHandle<()>,
    plan: Plan,
    spec: StimulusSpec,
    stream_id: u32,
    /// Samples sent so far.
    progress: Arc<AtomicU64>,
}

impl Playing {
    fn start(
        publisher: &Arc<ros2_client::Publisher<StapesMotion>>,
        plan: Plan,
        spec: StimulusSpec,
        stream_id: u32,
        params: &StimulusParams,
        consumed: &Arc<(AtomicU32, AtomicU64)>,
        clock: Option<Arc<AtomicU64>>,
    ) -> Self {
        let progress = Arc::new(AtomicU64::new(0));
        let task = stream(
            publisher.clone(),
            plan.clone(),
            stream_id,
            params.clone(),
            consumed.clone(),
            clock,
            progress.clone(),
        );
        Self { handle: tokio::spawn(task), plan, spec, stream_id, progress }
    }
}

/// Word of a cochlea restart: why, and the stream and step the old cochlea last reported.
#[derive(Debug)]
struct Restart {
    why: String,
    last: Option<(u32, u64)>,
}

/// Tells from `cochlea/status` when the cochlea restarted: a publisher never seen before takes
/// over (a new cochlea process), or the running stream's step count falls (a reset, or the
/// stream ended by the cochlea's timeout and started again).
#[derive(Debug, Default)]
struct CochleaWatch {
    publishers: Vec<ros2_client::Gid>,
    last: Option<(u32, u64)>,
}

impl CochleaWatch {
    fn see(&mut self, publisher: ros2_client::Gid, st: &CochleaStatus) -> Option<String> {
        let new_publisher = !self.publishers.contains(&publisher);
        if new_publisher {
            self.publishers.push(publisher);
        }
        let why = match self.last {
            Some(_) if new_publisher => {
                Some("a new cochlea took over cochlea/status (the cochlea restarted)".to_string())
            }
            Some((s, steps)) if s == st.stream_id && st.step_index < steps => {
                Some(format!("the cochlea stepped stream {s} again from rest (a reset, or its stream timeout)"))
            }
            _ => None,
        };
        self.last = Some((st.stream_id, st.step_index));
        why
    }
}

/// Publishes one stream, paced; `progress` counts the samples sent.
async fn stream(
    publisher: Arc<ros2_client::Publisher<StapesMotion>>,
    plan: Plan,
    stream_id: u32,
    params: StimulusParams,
    consumed: Arc<(AtomicU32, AtomicU64)>,
    sim_clock: Option<Arc<AtomicU64>>,
    progress: Arc<AtomicU64>,
) {
    let rate = params.sample_rate_hz;
    let dt = 1.0 / rate;
    let total = plan.stream_samples();
    let block = params.block_samples as u64;
    let credit = (params.credit_s * rate) as u64;
    let realtime = params.pace == Pace::Realtime;
    let mut tick = tokio::time::interval(std::time::Duration::from_secs_f64(block as f64 * dt));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Burst);
    let mut buf = vec![0.0; params.block_samples];
    let mut start = 0u64;
    // Sim time: the clock's value when the stream started (0: no clock yet; then the first one).
    let mut clock_origin = sim_clock.as_ref().map_or(0, |c| c.load(Ordering::Relaxed));
    while start < total {
        let n = block.min(total - start) as usize;
        if let (true, Some(clock)) = (realtime, &sim_clock) {
            // Up to `credit` ahead of the clock's advance since the stream started (before any
            // clock arrives, `credit` ahead of zero: the cochlea's clock starts when it steps).
            loop {
                let now = clock.load(Ordering::Relaxed);
                if clock_origin == 0 {
                    clock_origin = now;
                }
                let advanced = now.saturating_sub(clock_origin) as f64 * 1e-9;
                if (start as f64) * dt <= advanced + params.credit_s {
                    break;
                }
                tokio::time::sleep(std::time::Duration::from_millis(1)).await;
            }
        } else if realtime {
            tick.tick().await;
        } else {
            // Stay within `credit` samples of what the cochlea has stepped in this stream.
            let mut waited = 0u32;
            loop {
                let (s, steps) = (consumed.0.load(Ordering::Relaxed), consumed.1.load(Ordering::Relaxed));
                let done = if s == stream_id { steps } else { 0 };
                if start < done + credit || waited > 2000 {
                    break;
                }
                waited += 1;
                tokio::time::sleep(std::time::Duration::from_millis(1)).await;
            }
            tokio::task::yield_now().await;
        }
        let out = &mut buf[..n];
        plan.render(start, dt, out);
        let msg = StapesMotion {
            // The stamp keeps the timeline of the first stream of a continuation.
            header: Header { stamp: Time::from_seconds((start + plan.skip) as f64 * dt), frame_id: String::new() },
            stream_id,
            first_sample_index: start,
            sample_rate: rate,
            quantity: StapesMotion::VELOCITY,
            end_of_stream: start + n as u64 >= total,
            samples: out.to_vec(),
        };
        if let Err(e) = publisher.async_publish(msg).await {
            eprintln!("stimulus: publishing stream {stream_id} failed: {e:?}");
            return;
        }
        start += n as u64;
        progress.store(start, Ordering::Relaxed);
    }
}

/// `params` with the format an AudioInfo gives for `stimulus/audio_in`, checked: raw PCM only
/// (`coding_format` wave, pcm, raw or empty), S16LE/S32LE/F32LE, the rate and the channels in
/// the parameters' bounds, and `audio_channel` among the channels.
fn with_audio_info(params: &StimulusParams, info: &AudioInfo) -> Result<StimulusParams, String> {
    let coding = info.coding_format.to_ascii_lowercase();
    if !matches!(coding.as_str(), "" | "wave" | "pcm" | "raw") {
        return Err(format!("coding_format = {coding:?} is not supported (only raw wave PCM; decode {coding} first)"));
    }
    let p = StimulusParams {
        audio_in_sample_rate_hz: info.sample_rate,
        audio_in_format: PcmFormat::parse(&info.sample_format).ok_or_else(|| {
            format!("AudioInfo: audio_in_format = {:?} is not supported: S16LE, S32LE or F32LE", info.sample_format)
        })?,
        audio_in_channels: usize::from(info.channels),
        ..params.clone()
    };
    p.validate().map_err(|e| e.to_string().replacen("audio_in_", "AudioInfo: audio_in_", 1))?;
    if p.audio_channel >= p.audio_in_channels {
        return Err(format!(
            "channels = {}: audio_channel = {} is out of range (it must be below the channel count)",
            info.channels, p.audio_channel
        ));
    }
    Ok(p)
}

/// Live sound from `stimulus/audio_in`: re-timed by sample count (the stamp of the first
/// message is the stream's origin), resampled as it arrives, sent as 1-block `StapesMotion`.
struct Live {
    stream_id: u32,
    origin_s: f64,
    resampler: corti_model::sound::StreamResampler,
    pending: Vec<f64>,
    next_index: u64,
    rate: f64,
    scale: f32,
    last: std::time::Instant,
}

impl Live {
    fn new(p: &StimulusParams, stream_id: u32, stamp: &Time) -> Result<Self, String> {
        if p.audio_channel >= p.audio_in_channels {
            return Err(format!(
                "audio_channel = {} is out of range: audio_in_channels = {}, so it must be below that",
                p.audio_channel, p.audio_in_channels
            ));
        }
        let to = p.sample_rate_hz.round() as u32;
        let resampler =
            corti_model::sound::StreamResampler::new(p.audio_in_sample_rate_hz, to).map_err(|e| e.to_string())?;
        Ok(Self {
            stream_id,
            origin_s: stamp.seconds(),
            resampler,
            pending: Vec::new(),
            next_index: 0,
            rate: p.sample_rate_hz,
            scale: (10f64.powf(p.audio_in_gain_db / 20.0) * corti_model::stimulus::STAPES_VELOCITY_PER_PA) as f32,
            last: std::time::Instant::now(),
        })
    }

    /// Decodes one message's bytes; returns the complete blocks.
    fn push(&mut self, data: &[u8], p: &StimulusParams) -> Result<Vec<StapesMotion>, String> {
        self.last = std::time::Instant::now();
        let frame = p.audio_in_format.width() * p.audio_in_channels;
        if !data.len().is_multiple_of(frame) {
            return Err(format!(
                "{} bytes is not a whole number of {}-channel {} frames ({frame} bytes each)",
                data.len(),
                p.audio_in_channels,
                p.audio_in_format
            ));
        }
        let mut pa = Vec::with_capacity(data.len() / frame);
        corti_io::audio::push_pcm(data, p.audio_in_format, p.audio_in_channels, p.audio_channel, &mut pa);
        let out = self.resampler.push(&pa);
        self.pending.extend(out.iter().map(|v| f64::from(v * self.scale)));
        let block = p.block_samples;
        let mut msgs = Vec::new();
        while self.pending.len() >= block {
            let samples: Vec<f64> = self.pending.drain(..block).collect();
            msgs.push(StapesMotion {
                header: Header {
                    stamp: Time::from_seconds(self.origin_s + self.next_index as f64 / self.rate),
                    frame_id: String::new(),
                },
                stream_id: self.stream_id,
                first_sample_index: self.next_index,
                sample_rate: self.rate,
                quantity: StapesMotion::VELOCITY,
                end_of_stream: false,
                samples,
            });
            self.next_index += block as u64;
        }
        Ok(msgs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tone() -> StimulusSpec {
        StimulusSpec {
            kind: StimulusSpec::TONE,
            frequency: 1000.0,
            level_db_spl: 60.0,
            duration: 0.1,
            ramp_duration: 0.0025,
            ..Default::default()
        }
    }

    /// DPOAE primaries: on the 20 Hz grid (as the announcement says them), no offset ramp, the
    /// source levels above the ear-canal ones by what the canal takes (within 1 dB from 1 to
    /// 4 kHz); bad requests name the field and the bound.
    #[test]
    fn dpoae_primaries_are_put_on_the_grid_and_checked() {
        let spec = StimulusSpec {
            kind: StimulusSpec::DPOAE,
            frequency: 1633.0,
            frequency2: 2007.0,
            level_db_spl: 65.0,
            level2_db_spl: 55.0,
            duration: 0.2,
            ramp_duration: 0.01,
            ..Default::default()
        };
        let played = as_played(&spec);
        assert_eq!((played.frequency, played.frequency2), (1640.0, 2000.0));
        let p = plan(&spec, 100_000.0, 1).unwrap();
        let Source::Synth(Stimulus::TwoTone { frequency_hz, level_db_spl, gate }) = &p.source else {
            panic!("{:?}", p.source)
        };
        assert_eq!(*frequency_hz, [1640.0, 2000.0]);
        assert_eq!((gate.onset_s, gate.offset_s), (0.01, 0.0));
        assert!((level_db_spl[0] - 65.0).abs() < 1.0 && (level_db_spl[1] - 55.0).abs() < 1.0, "{level_db_spl:?}");
        for (bad, field) in [
            (StimulusSpec { frequency2: 4000.0, ..spec.clone() }, "frequency2"),
            (StimulusSpec { frequency2: 1600.0, ..spec.clone() }, "frequency2"),
            (StimulusSpec { level2_db_spl: f64::NAN, ..spec.clone() }, "level2_db_spl"),
            (StimulusSpec { level_db_spl: 120.0, ..spec.clone() }, "level_db_spl"),
            (StimulusSpec { duration: 0.05, ramp_duration: 0.0, ..spec.clone() }, "duration"),
            (StimulusSpec { frequency: 50.0, frequency2: 60.0, ..spec.clone() }, "frequency"),
        ] {
            let e = plan(&bad, 100_000.0, 1).unwrap_err().to_string();
            assert!(e.starts_with(field), "{field}: {e}");
        }
    }

    #[test]
    fn good_specs_plan_and_bad_ones_name_the_field() {
        let p = plan(&StimulusSpec { delay: 0.01, ..tone() }, 100_000.0, 1).unwrap();
        assert_eq!((p.delay_samples, p.samples), (1000, 10_000));
        for (spec, field) in [
            (StimulusSpec { frequency: 60_000.0, ..tone() }, "frequency"),
            (StimulusSpec { frequency: f64::NAN, ..tone() }, "frequency"),
            (StimulusSpec { level_db_spl: 200.0, ..tone() }, "level_db_spl"),
            (StimulusSpec { duration: 0.0, ..tone() }, "duration"),
            (StimulusSpec { duration: 1e6, ..tone() }, "duration"),
            (StimulusSpec { delay: -1.0, ..tone() }, "delay"),
            (StimulusSpec { ramp_duration: 0.08, ..tone() }, "ramp_duration"),
            (StimulusSpec { kind: StimulusSpec::TWO_TONE, frequency2: -5.0, ..tone() }, "frequency2"),
            (StimulusSpec { kind: 42, ..tone() }, "kind"),
            (StimulusSpec { kind: StimulusSpec::BAG, ..tone() }, "uri"),
            (StimulusSpec { kind: StimulusSpec::WAV_FILE, uri: "a".repeat(1 << 20), ..tone() }, "uri is 1048576 bytes"),
            (StimulusSpec { uri: "/".repeat(5000), ..tone() }, "uri is 5000 bytes"),
            (
                StimulusSpec { kind: StimulusSpec::BAG, uri: "b".into(), bag_topic: "t".repeat(2000), ..tone() },
                "bag_topic is 2000 bytes",
            ),
            (StimulusSpec { kind: StimulusSpec::WAV_FILE, ..tone() }, "uri"),
            (StimulusSpec { kind: StimulusSpec::WAV_FILE, uri: "a.wav".into(), gain_db: 1e9, ..tone() }, "`gain_db`"),
            (
                StimulusSpec { kind: StimulusSpec::WAV_FILE, uri: "a.wav".into(), start_offset: -1.0, ..tone() },
                "`start_offset`",
            ),
            (
                StimulusSpec {
                    kind: StimulusSpec::WAV_FILE,
                    uri: "a.wav".into(),
                    duration: 0.0,
                    looped: true,
                    ..tone()
                },
                "duration",
            ),
        ] {
            let why = plan(&spec, 100_000.0, 1).unwrap_err().to_string();
            assert!(why.starts_with(field), "{field}: {why}");
        }
        for kind in [StimulusSpec::SILENCE, StimulusSpec::CLICK, StimulusSpec::NOISE] {
            assert!(plan(&StimulusSpec { kind, ..tone() }, 100_000.0, 1).is_ok());
        }
        let chirp = StimulusSpec { kind: StimulusSpec::CHIRP, frequency2: 4000.0, ..tone() };
        assert!(plan(&chirp, 100_000.0, 1).is_ok());
    }

    /// A continuation renders what the whole plan would have from where it took over, delay
    /// included, and stamps nothing itself (the caller does).
    #[test]
    fn a_continued_plan_renders_the_rest_of_the_sound() {
        let dt = 1e-5;
        let whole = plan(&StimulusSpec { delay: 0.002, ..tone() }, 1.0 / dt, 1).unwrap();
        let total = whole.stream_samples();
        let mut all = vec![0.0; total as usize];
        whole.render(0, dt, &mut all);
        assert!(all[..200].iter().all(|&v| v == 0.0) && all[300..].iter().any(|&v| v != 0.0));
        for played in [0, 150, 200, 5_000, total - 1, total] {
            let rest = whole.after(played);
            assert_eq!(rest.stream_samples(), total - played);
            let mut out = vec![1.0; 700];
            rest.render(0, dt, &mut out);
            for (i, v) in out.iter().enumerate() {
                let want = all.get(played as usize + i).copied().unwrap_or(0.0);
                assert!((v - want).abs() <= 1e-12 * want.abs().max(1e-9), "played {played}, sample {i}");
            }
        }
        // Twice continued adds up.
        assert_eq!(whole.after(100).after(50).skip, 150);
    }

    /// A new status publisher (a restarted cochlea) or a step count that falls within the same
    /// stream is a restart; the first publisher, a new stream and steady progress are not.
    #[test]
    fn the_watch_tells_a_cochlea_restart() {
        let st = |stream_id: u32, step_index: u64| CochleaStatus { stream_id, step_index, ..Default::default() };
        let (a, b) = (ros2_client::Gid::from([1; 16]), ros2_client::Gid::from([2; 16]));
        let mut w = CochleaWatch::default();
        assert_eq!(w.see(a, &st(0, 0)), None);
        assert_eq!(w.see(a, &st(1, 500)), None);
        assert_eq!(w.see(a, &st(1, 900)), None);
        assert_eq!(w.see(a, &st(2, 10)), None, "a new stream");
        let why = w.see(a, &st(2, 0)).unwrap();
        assert!(why.contains("from rest"), "{why}");
        let why = w.see(b, &st(0, 0)).unwrap();
        assert!(why.contains("restarted"), "{why}");
        // Two cochleas in one namespace: each new publisher once, not every alternation.
        assert_eq!(w.see(a, &st(0, 10)), None);
        assert_eq!(w.see(b, &st(0, 20)), None);
    }

    /// An AudioInfo sets the live format; codings other than PCM, unknown formats, rates out
    /// of bounds and a channel count below `audio_channel` are refused by name.
    #[test]
    fn audio_info_sets_the_live_format_or_says_why_not() {
        let p = StimulusParams { audio_channel: 1, ..Default::default() };
        let info = AudioInfo {
            channels: 2,
            sample_rate: 48_000,
            sample_format: "s32le".into(),
            bitrate: 0,
            coding_format: "wave".into(),
        };
        let q = with_audio_info(&p, &info).unwrap();
        assert_eq!((q.audio_in_channels, q.audio_in_sample_rate_hz, q.audio_in_format), (2, 48_000, PcmFormat::S32le));
        for (bad, words) in [
            (AudioInfo { coding_format: "mp3".into(), ..info.clone() }, "mp3"),
            (AudioInfo { sample_format: "U8".into(), ..info.clone() }, "audio_in_format"),
            (AudioInfo { sample_rate: 10, ..info.clone() }, "audio_in_sample_rate_hz"),
            (AudioInfo { channels: 1, ..info.clone() }, "audio_channel = 1 is out of range"),
        ] {
            let why = with_audio_info(&p, &bad).unwrap_err();
            assert!(why.contains(words), "{words}: {why}");
        }
    }
}
