//! The cochlea node: steps the active model on `stapes_motion`, publishes
//! `cochlea/geometry` (latched), `cochlea/status` and `cochlea/profile`, serves
//! `cochlea/reset`. With the two-port middle ear (`middle_ear` `two_port` or `talmadge`) it
//! also publishes the ear-canal pressure on `otoacoustic_emission` (one message per profile
//! window) and, when a DPOAE or on-grid two-tone stream ends, its DP on `dpoae` (the
//! stream's stimulus from `stimulus/stream`).
//!
//! Every `StapesMotion` is checked before it touches the model: its sample rate must be the
//! model's `1/dt`, its samples finite and between 1 and `max_block_samples`, its quantity one of
//! the three. A new `stream_id` starts a new stream from rest; within a stream,
//! `first_sample_index` must continue where the last block ended (a gap is counted and
//! stepped over, an overlap rejected), except that index 0 starts the stream again from rest.
//! A running stream without blocks for `stream_timeout_s` is ended. Rejections are counted in `CochleaStatus` and logged.
//!
//! The model steps on its own thread (`cochlea-model`), so that the DDS reader is always
//! drained at once. Blocks wait for it in a [`backlog::Backlog`]; when the model falls behind a
//! real-time source (a slow or shared CPU, a stall), the queue keeps the newest
//! `max_backlog_s` of the stream and sheds the oldest blocks, and the stream continues from
//! the new position: the latency stays bounded and every sample never stepped is counted in
//! `samples_lost` (`cochlea/status`), `/diagnostics` (WARN) and `/rosout` (at most once a
//! second).

mod backlog;

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use self::backlog::{Backlog, Job, Pushed};

use anyhow::{anyhow, Result};
use futures::StreamExt;
use serde::Deserialize;

use corti_model::active::{
    Cochlea, CochleaConfig, Frames, Integrator, Met, Precision, Stapes, StapesInput, Threads, TwoPort, WindowEnvelope,
};
use corti_model::greenwood::Greenwood;
use corti_model::hearing_loss::{Audiogram, HearingLoss};
use corti_wire::diagnostics::{Clock, DiagnosticArray, DiagnosticStatus, KeyValue};
use corti_wire::msg::{
    CochleaGeometry, CochleaProfile, CochleaStatus, DpoaeResult, Header, OtoacousticEmission, StapesMotion,
    StimulusSpec, StimulusStream, Time,
};
use corti_wire::srv::{TriggerRequest, TriggerResponse};
use corti_wire::{names, topics};
use ros2_client::Node;

use crate::params::{check, ParamsError};
use crate::Identity;

/// Parameters of the cochlea node.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CochleaParams {
    /// ROS sim time (accepted; the node stamps with simulation time anyway).
    pub use_sim_time: bool,
    /// Segments (8 to 20 000).
    pub segments: usize,
    /// Time step, s (1e-8 to 1e-3).
    pub dt_s: f64,
    /// The MET: `boltzmann`, `linear` or `off` (the passive cochlea; `passive` is still read).
    pub met: Met,
    /// The integrator: `trapezoidal` or `rk4`.
    pub integrator: Integrator,
    /// The trapezoidal kernel's number type: `f64` (default) or `f32` (about twice as fast,
    /// within 1e-4 of f64; trapezoidal only).
    pub precision: Precision,
    /// Threads that step the model: 1 (default) or 2 (the segments split between the model
    /// thread and a worker, the pressure solve partitioned exactly; about 1.6–1.9× faster
    /// where both have a core of their own, slower where they share one; trapezoidal only).
    pub threads: usize,
    /// `cochlea/profile` rate, Hz (1 to 1000).
    pub profile_rate_hz: f64,
    /// `cochlea/status` rate, Hz (1 to 100).
    pub status_rate_hz: f64,
    /// Largest `StapesMotion` block accepted, samples (1 to 1 000 000).
    pub max_block_samples: usize,
    /// An FE-derived parameter set (`corti fe --export`), or "".
    pub fe_params: String,
    /// Publish full-rate frames on iceoryx2 (`corti/<ns>/frames`).
    pub frames: bool,
    /// Publish `/clock` (`rosgraph_msgs/Clock`) from solver time with every profile: the
    /// simulated seconds stepped since the node started, monotonic across streams.
    pub publish_clock: bool,
    /// A running stream that gets no `StapesMotion` for this long, s, is ended (state
    /// `ended`, said on `/rosout` and `/diagnostics`): its stimulus has gone. 0 = never
    /// (0 or 0.01 to 3600).
    pub stream_timeout_s: f64,
    /// When the model falls behind its source, the queue keeps the newest this-many seconds of
    /// the stream and sheds the oldest blocks (counted in `samples_lost`), s; the wait of a
    /// sample is at most this over the real-time factor. 0 = never shed (the queue then holds
    /// up to 10 s and refuses what comes beyond). A source paced by the cochlea (the stimulus
    /// node's `as_fast_as_possible`) queues at most its `credit_s` (0.05 s) and loses nothing
    /// while that is smaller. (0 or 0.001 to 10; default 0.06.)
    pub max_backlog_s: f64,
    /// A hearing loss: the audiogram as `HZ:DB,…` (125–16000 Hz increasing, 0–120 dB HL),
    /// e.g. `250:10,1000:20,4000:60`; "" (default) is the normal ear. The node fits the OHC
    /// gain along the cochlea to it at start-up (`corti_model::hearing_loss`, 6–10 s), says
    /// the split on `/rosout`, and publishes the IHC part per segment in `cochlea/geometry`
    /// for the readout to apply.
    pub audiogram: String,
    /// The middle ear as the cochlea sees it: `resistive` (default; the stapes loaded by a
    /// resistance matched to the cochlea, one way), `two_port` (the reciprocal oval window and
    /// sealed ear canal, matched; the ear-canal pressure and DPOAEs are published) or
    /// `talmadge` (the same with Talmadge's oval window, which reflects more).
    pub middle_ear: String,
    /// The fitted loss of `audiogram` (set by [`CochleaParams::fit_hearing_loss`]).
    #[serde(skip)]
    pub hearing_loss: Option<corti_model::hearing_loss::HearingLoss>,
}

impl Default for CochleaParams {
    fn default() -> Self {
        Self {
            use_sim_time: false,
            segments: 700,
            dt_s: 1e-5,
            met: Met::Boltzmann,
            integrator: Integrator::Trapezoidal,
            precision: Precision::F64,
            threads: 1,
            profile_rate_hz: 100.0,
            status_rate_hz: 100.0,
            max_block_samples: 100_000,
            fe_params: String::new(),
            frames: true,
            publish_clock: false,
            stream_timeout_s: 1.0,
            max_backlog_s: 0.06,
            audiogram: String::new(),
            middle_ear: "resistive".into(),
            hearing_loss: None,
        }
    }
}

impl CochleaParams {
    /// Checks the ranges; the model checks its own.
    pub fn validate(&self) -> Result<(), ParamsError> {
        check("dt_s", self.dt_s, (1e-8..=1e-3).contains(&self.dt_s), "in 1e-8..=1e-3 s")?;
        check(
            "integrator",
            self.integrator.as_str(),
            matches!(self.integrator, Integrator::Trapezoidal | Integrator::Rk4),
            "trapezoidal or rk4",
        )?;
        check(
            "precision",
            self.precision.as_str(),
            self.precision == Precision::F64 || self.integrator == Integrator::Trapezoidal,
            "f64 with integrator rk4 (f32 is a trapezoidal kernel)",
        )?;
        check("threads", self.threads, Threads::from_count(self.threads as i64).is_some(), "1 or 2")?;
        check(
            "threads",
            self.threads,
            self.threads == 1 || self.integrator == Integrator::Trapezoidal,
            "1 with integrator rk4 (two threads step the trapezoidal kernel)",
        )?;
        check(
            "profile_rate_hz",
            self.profile_rate_hz,
            (1.0..=1000.0).contains(&self.profile_rate_hz),
            "in 1..=1000 Hz",
        )?;
        check("status_rate_hz", self.status_rate_hz, (1.0..=100.0).contains(&self.status_rate_hz), "in 1..=100 Hz")?;
        check(
            "max_block_samples",
            self.max_block_samples,
            (1..=1_000_000).contains(&self.max_block_samples),
            "in 1..=1000000",
        )?;
        check(
            "stream_timeout_s",
            self.stream_timeout_s,
            self.stream_timeout_s == 0.0 || (0.01..=3600.0).contains(&self.stream_timeout_s),
            "0 (never) or in 0.01..=3600 s",
        )?;
        check(
            "max_backlog_s",
            self.max_backlog_s,
            self.max_backlog_s == 0.0 || (0.001..=10.0).contains(&self.max_backlog_s),
            "0 (never shed) or in 0.001..=10 s",
        )?;
        check(
            "middle_ear",
            self.middle_ear.as_str(),
            matches!(self.middle_ear.as_str(), "resistive" | "two_port" | "talmadge"),
            "resistive, two_port or talmadge",
        )?;
        self.audiogram()?;
        Ok(())
    }

    /// The `audiogram` parameter read, `None` when it is "".
    pub fn audiogram(&self) -> Result<Option<Audiogram>, ParamsError> {
        if self.audiogram.trim().is_empty() {
            return Ok(None);
        }
        Audiogram::parse(&self.audiogram)
            .map(Some)
            .map_err(|e| ParamsError::Typed { node: "cochlea".into(), message: format!("`audiogram`: {e}") })
    }

    /// Fits `audiogram` (if any) to the model of these parameters, so that every model built
    /// from them has the loss. A normal audiogram is fitted too (and changes nothing).
    pub fn fit_hearing_loss(&mut self) -> Result<()> {
        self.hearing_loss = None;
        if let Some(audiogram) = self.audiogram()? {
            let config = self.config(StapesInput::Velocity)?;
            self.hearing_loss = Some(HearingLoss::fit(&config, &audiogram)?);
        }
        Ok(())
    }

    /// The samples the input queue keeps behind its front block (0: never shed).
    fn backlog_samples(&self) -> u64 {
        (self.max_backlog_s / self.dt_s).round() as u64
    }

    /// The most samples the input queue holds: 10 s of stream, and room for two of the largest
    /// blocks.
    fn queue_cap_samples(&self) -> u64 {
        ((10.0 / self.dt_s).round() as u64).max(2 * self.max_block_samples as u64).max(self.backlog_samples() * 2)
    }

    /// The model configuration for stapes input `input`.
    pub fn config(&self, input: StapesInput) -> Result<CochleaConfig> {
        let mut c = CochleaConfig {
            met: self.met,
            integrator: self.integrator,
            precision: self.precision,
            threads: Threads::from_count(self.threads as i64).unwrap_or_default(),
            input,
            ..Default::default()
        };
        c.params.segments = self.segments;
        c.params.dt_s = self.dt_s;
        if !self.fe_params.is_empty() {
            c.params =
                c.params.with_fe_segments(corti_io::fe_params::read_segments(std::path::Path::new(&self.fe_params))?);
        }
        match self.middle_ear.as_str() {
            "two_port" => c.params.stapes = Stapes::TwoPort,
            "talmadge" => {
                c.params.stapes = Stapes::TwoPort;
                c.params.two_port = TwoPort::talmadge(None);
            }
            _ => {}
        }
        c.params.validate().map_err(|e| anyhow!("cochlea parameters: {e}"))?;
        if let Some(loss) = &self.hearing_loss {
            c = loss.apply(&c);
        }
        Ok(c)
    }
}

/// The state of the stream the cochlea steps, as `cochlea/status` spells it in `state`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StreamState {
    /// No stream yet, or after a reset.
    #[default]
    Idle,
    /// Stepping a stream.
    Running,
    /// The stream got no `StapesMotion` within `stream_timeout_s`.
    Ended,
}

impl StreamState {
    /// `idle`, `running` or `ended`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Idle => "idle",
            Self::Running => "running",
            Self::Ended => "ended",
        }
    }
}

/// Why a `StapesMotion` block is rejected (logged, counted in `rejected`; the node goes on).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Rejection {
    /// Not at the model's rate.
    #[error("sample_rate = {got_hz} Hz, the model runs at {model_hz} Hz")]
    SampleRate {
        /// The block's rate, Hz.
        got_hz: f64,
        /// The model's `1 / dt_s`, Hz.
        model_hz: f64,
    },
    /// Empty, or longer than `max_block_samples`.
    #[error("{len} samples: a block must have 1 to {max} (max_block_samples)")]
    Length {
        /// The block's length.
        len: usize,
        /// `max_block_samples`.
        max: usize,
    },
    /// A NaN or infinite sample.
    #[error("sample {index} is {value}")]
    NotFinite {
        /// Its index in the block.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// An unknown input quantity.
    #[error("quantity = {0} (0 displacement, 1 velocity, 2 acceleration)")]
    Quantity(u8),
}

/// What the status reports.
#[derive(Debug, Clone, Default)]
struct Counters {
    stream_id: u32,
    /// The stream's position: the index of its next sample (samples stepped, plus those
    /// skipped in gaps or shed).
    step_index: u64,
    /// Samples stepped since the stream started (the real-time factor).
    stepped: u64,
    samples_rejected: u64,
    gaps_detected: u64,
    /// Samples missing in the gaps of the streams.
    samples_missing: u64,
    state: StreamState,
    started: Option<std::time::Instant>,
    /// Streams ended by `stream_timeout_s`.
    timeouts: u64,
    /// Running streams cut off by a block of another stream (the cochlea steps one stream at
    /// a time).
    interrupted: u64,
    /// When an interruption was last said, and how many since then were not.
    interrupt_said: Option<std::time::Instant>,
    interrupts_unsaid: u64,
    /// The stream stepped before the current one.
    previous_stream: Option<u32>,
}

struct Model {
    params: CochleaParams,
    cochlea: Cochlea,
    input: StapesInput,
    /// The chunk's outputs in f32: what the frames and profiles carry (the f64 values
    /// rounded, value for value), written so by the kernel itself.
    frames: Frames<f32>,
    /// The largest |value| of every segment over the current profile window (f32, as the
    /// profile carries it: the maximum of the rounded values is the rounded maximum), and the
    /// sums of squares of the RL velocity and displacement for their rms.
    envelope: WindowEnvelope,
    window_steps: u64,
    in_window: u64,
    expected_index: Option<u64>,
    frames_out: Option<crate::frames::FramePublisher>,
    /// The ear-canal pressure of the two-port (`None` for the other middle ears).
    emission: Option<Emission>,
    /// Emissions and DP results for the model thread to publish.
    pending: Vec<Outgoing>,
    /// What `stimulus/stream` says each stream plays.
    streams: Arc<Mutex<Streams>>,
}

/// The ear-canal pressure of the stream: the current profile window's block, and a ring of
/// the stream's last DP analysis window (0.1 s), both allocated once.
struct Emission {
    block: Vec<f64>,
    first_index: u64,
    ring: Vec<f64>,
    next: usize,
    filled: usize,
}

impl Model {
    /// `samples` of the stream were never stepped (a gap, or shed behind a real-time
    /// source): the emission block so far goes out as it is, and the DP window starts again
    /// after them (a window with a hole in it is no DP).
    fn skipped(&mut self, c: &Counters) {
        let dt = self.params.dt_s;
        let Some(e) = self.emission.as_mut() else { return };
        if let Some(m) = e.take(c.stream_id, dt) {
            self.pending.push(Outgoing::Emission(m));
        }
        e.next = 0;
        e.filled = 0;
    }
}

impl Emission {
    fn new(block_steps: usize, window_steps: usize) -> Self {
        Self {
            block: Vec::with_capacity(block_steps),
            first_index: 0,
            ring: vec![0.0; window_steps],
            next: 0,
            filled: 0,
        }
    }

    fn clear(&mut self) {
        self.block.clear();
        self.next = 0;
        self.filled = 0;
    }

    /// Sample `index` of the stream, Pa.
    #[inline]
    fn push(&mut self, index: u64, p: f64) {
        if self.block.is_empty() {
            self.first_index = index;
        }
        self.block.push(p);
        self.ring[self.next] = p;
        self.next = (self.next + 1) % self.ring.len();
        self.filled = (self.filled + 1).min(self.ring.len());
    }

    /// The block so far as a message (and the block emptied), or `None` if it is empty.
    fn take(&mut self, stream_id: u32, dt: f64) -> Option<OtoacousticEmission> {
        if self.block.is_empty() {
            return None;
        }
        let pressure = self.block.clone();
        self.block.clear();
        Some(OtoacousticEmission {
            header: Header { stamp: Time::from_seconds(self.first_index as f64 * dt), frame_id: String::new() },
            stream_id,
            first_sample_index: self.first_index,
            // 1 / dt to the µHz (1 / 1e-5 is 99999.99999999999 in f64).
            sample_rate: (1e6 / dt).round() / 1e6,
            pressure,
        })
    }

    /// The full ring in time order, or `None` before the window has filled.
    fn window(&self) -> Option<Vec<f64>> {
        (self.filled == self.ring.len()).then(|| [&self.ring[self.next..], &self.ring[..self.next]].concat())
    }
}

/// What the model thread publishes besides profiles.
enum Outgoing {
    Emission(OtoacousticEmission),
    Dpoae(DpoaeResult),
}

/// The stimuli of the latest streams, as `stimulus/stream` announced them.
#[derive(Default)]
struct Streams(std::collections::VecDeque<(u32, StimulusSpec)>);

impl Streams {
    /// Streams remembered.
    const KEEP: usize = 32;

    fn note(&mut self, s: StimulusStream) {
        self.0.retain(|(id, _)| *id != s.stream_id);
        if self.0.len() >= Self::KEEP {
            self.0.pop_front();
        }
        self.0.push_back((s.stream_id, s.stimulus));
    }

    fn get(&self, stream_id: u32) -> Option<&StimulusSpec> {
        self.0.iter().rev().find(|(id, _)| *id == stream_id).map(|(_, s)| s)
    }
}

/// The DP analysis of a stream's stimulus, if it is two primaries on the analysis grid:
/// a DPOAE request, or a two-tone one whose tones are on the grid.
fn dp_params(spec: &StimulusSpec, samples: u64, dt: f64) -> Option<corti_model::oae::DpoaeParams> {
    use corti_model::oae::{on_grid, DpoaeParams};
    let window = DpoaeParams::default().window_s;
    let (l1, l2) = match spec.kind {
        StimulusSpec::DPOAE => (spec.level_db_spl, spec.level2_db_spl),
        StimulusSpec::TWO_TONE => (spec.level_db_spl, spec.level_db_spl),
        _ => return None,
    };
    let (f1, f2) = (spec.frequency.min(spec.frequency2), spec.frequency.max(spec.frequency2));
    let on = |f: f64| (f - on_grid(f, window)).abs() < 1e-6;
    (f2 > f1 && f1 > 0.0 && on(f1) && on(f2)).then(|| DpoaeParams {
        f2_hz: f2,
        ratio: f2 / f1,
        l1_db_spl: if spec.frequency <= spec.frequency2 { l1 } else { l2 },
        l2_db_spl: if spec.frequency <= spec.frequency2 { l2 } else { l1 },
        duration_s: samples as f64 * dt,
        window_s: window,
        ..Default::default()
    })
}

/// Steps per call of the model (the frame buffer holds this many).
const CHUNK_STEPS: usize = 100;

fn input_of(q: u8) -> Option<StapesInput> {
    match q {
        StapesMotion::DISPLACEMENT => Some(StapesInput::Displacement),
        StapesMotion::VELOCITY => Some(StapesInput::Velocity),
        StapesMotion::ACCELERATION => Some(StapesInput::Acceleration),
        _ => None,
    }
}

impl Model {
    fn new(params: CochleaParams, input: StapesInput) -> Result<Self> {
        let cochlea = Cochlea::new(params.config(input)?)?;
        let n = cochlea.segments();
        let window_steps = ((1.0 / (params.profile_rate_hz * params.dt_s)).round() as u64).max(1);
        let frames = Frames::new_f32(n, CHUNK_STEPS);
        let dp_steps = (corti_model::oae::DpoaeParams::default().window_s / params.dt_s).round() as usize;
        let emission = cochlea
            .stapes_load()
            .and_then(|s| s.ear_canal)
            .map(|_| Emission::new(window_steps as usize, dp_steps.max(1)));
        Ok(Self {
            params,
            cochlea,
            input,
            frames,
            envelope: WindowEnvelope::new(n),
            window_steps,
            in_window: 0,
            expected_index: None,
            frames_out: None,
            emission,
            pending: Vec::new(),
            streams: Arc::new(Mutex::new(Streams::default())),
        })
    }

    /// Checks a block; `Err` says why it is rejected.
    fn check(&self, m: &StapesMotion) -> Result<(), Rejection> {
        let rate = 1.0 / self.params.dt_s;
        let off = (m.sample_rate - rate).abs();
        if off.is_nan() || off > 1e-9 * rate {
            return Err(Rejection::SampleRate { got_hz: m.sample_rate, model_hz: rate });
        }
        if m.samples.is_empty() || m.samples.len() > self.params.max_block_samples {
            return Err(Rejection::Length { len: m.samples.len(), max: self.params.max_block_samples });
        }
        if let Some(index) = m.samples.iter().position(|v| !v.is_finite()) {
            return Err(Rejection::NotFinite { index, value: m.samples[index] });
        }
        if input_of(m.quantity).is_none() {
            return Err(Rejection::Quantity(m.quantity));
        }
        Ok(())
    }
}

/// Runs the node until `shutdown` fires.
pub async fn run(
    mut node: Node,
    id: Identity,
    params: CochleaParams,
    mut shutdown: tokio::sync::watch::Receiver<bool>,
) -> Result<()> {
    params.validate()?;
    let mut params = params;
    if !params.audiogram.trim().is_empty() {
        say!(node, Info, "cochlea", "fitting the audiogram {} to the model (6–10 s on two cores)", params.audiogram);
        // Seconds of tones: off the async runtime.
        params = tokio::task::spawn_blocking(move || {
            let mut p = params;
            p.fit_hearing_loss().map(|()| p)
        })
        .await
        .map_err(|e| anyhow!("fitting the audiogram: {e}"))??;
    }
    let mut first = Model::new(params.clone(), StapesInput::Velocity)?;
    let (bulk_service, frames_dropped, frames_warning) = start_frames(&params, &id, &mut first);
    let geometry = geometry(&first, bulk_service)?;
    let counters = Arc::new(Mutex::new(Counters::default()));
    let failures = Arc::new(AtomicU64::new(0));
    let backlog = Arc::new(Backlog::new(params.backlog_samples(), params.queue_cap_samples()));
    let geometry_pub = crate::publisher(&mut node, &id, topics::COCHLEA_GEOMETRY)?;
    let profile_pub = crate::publisher(&mut node, &id, topics::COCHLEA_PROFILE)?;
    let (motion_tx, mut motion_rx) = tokio::sync::mpsc::channel::<StapesMotion>(MOTION_IN_FLIGHT);
    let listener = listen(crate::subscription(&mut node, &id, topics::STAPES_MOTION)?, motion_tx);
    let clock_pub = if params.publish_clock { Some(crate::publisher(&mut node, &id, topics::CLOCK)?) } else { None };
    let emission_pubs = if first.emission.is_some() {
        Some((
            crate::publisher(&mut node, &id, topics::OTOACOUSTIC_EMISSION)?,
            crate::publisher(&mut node, &id, topics::DPOAE)?,
        ))
    } else {
        None
    };
    let stream_task = if first.emission.is_some() {
        Some(listen_streams(crate::subscription(&mut node, &id, topics::STIMULUS_STREAM)?, first.streams.clone()))
    } else {
        None
    };
    let shared = Shared { counters: counters.clone(), backlog: backlog.clone(), failures: failures.clone() };
    let status_task = spawn_status(&mut node, &id, &params, shared.clone(), frames_dropped, shutdown.clone())?;
    let reset_task = spawn_reset(&mut node, &id, backlog.clone(), failures.clone())?;
    let spinner = node.spinner().map_err(|e| anyhow!("{e:?}"))?;
    tokio::spawn(spinner.spin());
    geometry_pub.async_publish(geometry).await.map_err(|e| anyhow!("publishing geometry: {e:?}"))?;
    if let Some(line) = frames_warning {
        say!(node, Warn, "cochlea", "{line}");
    }
    if let Some(loss) = &params.hearing_loss {
        say!(node, Info, "cochlea", "{}", hearing_loss_line(loss));
    }

    let (log_tx, mut log_rx) = tokio::sync::mpsc::channel::<String>(LOG_LINES);
    let outputs = Outputs { profile: profile_pub, emission: emission_pubs, clock: clock_pub, log: log_tx, failures };
    let worker = {
        let shared = shared.clone();
        std::thread::Builder::new()
            .name("cochlea-model".into())
            .spawn(move || model_thread(first, &shared, &outputs))
            .map_err(|e| anyhow!("starting the model thread: {e}"))?
    };
    let timeout = std::time::Duration::from_secs_f64(params.stream_timeout_s);
    let mut last_block = tokio::time::Instant::now();
    let mut overload = OverloadLog::default();
    loop {
        let running = params.stream_timeout_s > 0.0 && counters.lock().is_ok_and(|c| c.state == StreamState::Running);
        tokio::select! {
            biased;
            _ = shutdown.changed() => break,
            m = motion_rx.recv() => {
                let Some(m) = m else { break };
                last_block = tokio::time::Instant::now();
                let stream_id = m.stream_id;
                let pushed = backlog.push_block(m);
                if let Some(line) = overload.note(stream_id, pushed, params.max_backlog_s) {
                    say!(node, Warn, "cochlea", "{line}");
                }
            }
            line = log_rx.recv() => {
                if let Some(line) = line {
                    say!(node, Warn, "cochlea", "{line}");
                }
            }
            _ = tokio::time::sleep_until(last_block + timeout), if running => {
                let now = tokio::time::Instant::now();
                if now > last_block + timeout + STALL_GRACE {
                    // This process was stalled (SIGSTOP, a suspended VM): what the source sent
                    // meanwhile may be on its way. Look again shortly instead.
                    last_block = now - timeout + STALL_GRACE;
                    continue;
                }
                // The model thread ends the stream after what is queued (if still running).
                backlog.push(Job::TimeOut);
                last_block = now;
            }
        }
    }
    listener.abort();
    backlog.push(Job::Stop);
    // The model (and its iceoryx2 publisher) is dropped on its thread: wait for it.
    let _ = tokio::task::spawn_blocking(move || worker.join()).await;
    status_task.abort();
    reset_task.abort();
    if let Some(t) = stream_task {
        t.abort();
    }
    Ok(())
}

/// Notes what `stimulus/stream` announces (the stimulus of each stream, for its DP).
fn listen_streams(
    sub: ros2_client::Subscription<StimulusStream>,
    streams: Arc<Mutex<Streams>>,
) -> tokio::task::JoinHandle<()> {
    tokio::spawn(async move {
        let mut stream = Box::pin(sub.async_stream());
        while let Some(m) = stream.next().await {
            let Ok((m, _info)) = m else { continue };
            if let Ok(mut s) = streams.lock() {
                s.note(m);
            }
        }
    })
}

/// `stapes_motion` messages on their way from the DDS reader to the queue.
const MOTION_IN_FLIGHT: usize = 64;

/// Hands what `sub` receives to `tx` (a task that owns the reader: aborting it drops the
/// reader). Messages that do not decode are skipped.
fn listen(
    sub: ros2_client::Subscription<StapesMotion>,
    tx: tokio::sync::mpsc::Sender<StapesMotion>,
) -> tokio::task::JoinHandle<()> {
    tokio::spawn(async move {
        let mut stream = Box::pin(sub.async_stream());
        while let Some(m) = stream.next().await {
            let Ok((m, _info)) = m else { continue };
            if tx.send(m).await.is_err() {
                break;
            }
        }
    })
}

/// A stream timeout that fires this late means the process itself did not run (a stall): it
/// is given this long again for blocks to arrive.
const STALL_GRACE: std::time::Duration = std::time::Duration::from_millis(250);

/// Lines the model thread may have waiting for `/rosout` (beyond them, stderr only).
const LOG_LINES: usize = 256;

/// What the model thread, the status task and the DDS loop share.
#[derive(Clone)]
struct Shared {
    /// The model thread's counters, copied after every chunk.
    counters: Arc<Mutex<Counters>>,
    /// The input queue (its losses go in the status).
    backlog: Arc<Backlog>,
    /// Messages DDS refused to take (status, diagnostics, profiles, clock, reset replies).
    failures: Arc<AtomicU64>,
}

/// Where the model thread's results go.
struct Outputs {
    profile: ros2_client::Publisher<CochleaProfile>,
    /// `otoacoustic_emission` and `dpoae`, with the two-port middle ear.
    emission: Option<(ros2_client::Publisher<OtoacousticEmission>, ros2_client::Publisher<DpoaeResult>)>,
    clock: Option<ros2_client::Publisher<Clock>>,
    log: tokio::sync::mpsc::Sender<String>,
    failures: Arc<AtomicU64>,
}

/// The model thread: steps the queued blocks in order, publishes their profiles (and `/clock`),
/// ends timed-out streams and serves resets, until `Stop`.
fn model_thread(mut md: Model, shared: &Shared, out: &Outputs) {
    let mut c = Counters::default();
    let mut clock_s = 0.0;
    let mut log = Vec::new();
    loop {
        match shared.backlog.pop() {
            Job::Stop => break,
            Job::Block { msg, shed_before } => {
                let profiles = step_block(&mut md, &mut c, &msg, shed_before, &mut log, Some(&shared.counters));
                for p in profiles {
                    if let Some(clock) = &out.clock {
                        clock_s += p.window;
                        let sent = clock.publish(Clock { clock: Time::from_seconds(clock_s) });
                        count_failure(&out.failures, sent.is_err());
                    }
                    if let Err(e) = out.profile.publish(p) {
                        count_failure(&out.failures, true);
                        eprintln!("cochlea: publishing a profile failed: {e:?}");
                    }
                }
            }
            Job::TimeOut => {
                if let Some(line) = time_out(&mut md, &mut c) {
                    log.push(line);
                }
            }
            Job::Reset(reply) => {
                reset(&mut md, &mut c);
                let _ = reply.send(());
            }
        }
        publish_pending(&mut md, out);
        snapshot(&shared.counters, &c);
        for line in log.drain(..) {
            if let Err(e) = out.log.try_send(line) {
                eprintln!("cochlea: {}", e.into_inner());
            }
        }
    }
}

/// Publishes (or, without the publishers, drops) the emissions and DP results waiting.
fn publish_pending(md: &mut Model, out: &Outputs) {
    for o in md.pending.drain(..) {
        let Some((emission, dpoae)) = &out.emission else { continue };
        let sent = match o {
            Outgoing::Emission(m) => emission.publish(m).is_ok(),
            Outgoing::Dpoae(d) => dpoae.publish(d).is_ok(),
        };
        count_failure(&out.failures, !sent);
    }
}

/// Copies the model thread's counters where the status task reads them.
fn snapshot(shared: &Mutex<Counters>, c: &Counters) {
    if let Ok(mut s) = shared.lock() {
        s.clone_from(c);
    }
}

/// The model at rest and the stream state idle (the `reset` service).
fn reset(md: &mut Model, c: &mut Counters) {
    md.cochlea.reset();
    if let Some(e) = &mut md.emission {
        e.clear();
    }
    md.expected_index = None;
    md.in_window = 0;
    md.envelope.clear();
    c.step_index = 0;
    c.state = StreamState::Idle;
}

/// Says what the input queue shed or refused, at most once a second (the counts in between
/// are summed into the next line).
#[derive(Debug, Default)]
struct OverloadLog {
    last: Option<std::time::Instant>,
    shed: u64,
    refused: u64,
}

impl OverloadLog {
    /// Notes what pushing a block of `stream_id` did; a line to log when one is due.
    fn note(&mut self, stream_id: u32, p: Pushed, max_backlog_s: f64) -> Option<String> {
        self.shed += p.shed_samples;
        self.refused += u64::from(p.refused);
        if self.shed == 0 && self.refused == 0 {
            return None;
        }
        let now = std::time::Instant::now();
        if self.last.is_some_and(|t| now.duration_since(t) < std::time::Duration::from_secs(1)) {
            return None;
        }
        let line = if self.refused > 0 {
            format!(
                "input queue full: refused {} StapesMotion blocks and shed {} samples (stream {stream_id}); \
                 the samples are counted in samples_lost",
                self.refused, self.shed
            )
        } else {
            format!(
                "the model is behind its source: shed the oldest {} samples of stream {stream_id}, keeping the \
                 newest max_backlog_s = {max_backlog_s} s (counted in samples_lost)",
                self.shed
            )
        };
        (self.last, self.shed, self.refused) = (Some(now), 0, 0);
        Some(line)
    }
}

/// Counts a message DDS refused (`failed`).
fn count_failure(failures: &AtomicU64, failed: bool) {
    if failed {
        failures.fetch_add(1, Ordering::Relaxed);
    }
}

/// Starts the full-rate iceoryx2 frames when `params.frames` asks for them: the service name
/// for `cochlea/geometry` (empty without frames), the publisher's drop counter (reported in
/// `/diagnostics`; the publisher moves with the model when it is rebuilt, and so does this
/// counter), and a warning to log when the frames are off or serve fewer readers.
fn start_frames(params: &CochleaParams, id: &Identity, model: &mut Model) -> (String, Arc<AtomicU64>, Option<String>) {
    let dropped = Arc::new(AtomicU64::new(0));
    if !params.frames {
        return (String::new(), dropped, None);
    }
    match crate::frames::FramePublisher::start(&id.namespace, model.cochlea.segments(), CHUNK_STEPS) {
        Ok(p) => {
            if p.cleaned_dead_nodes > 0 {
                eprintln!(
                    "cochlea: removed the stale iceoryx2 resources of {} dead node(s) (a process killed earlier)",
                    p.cleaned_dead_nodes
                );
            }
            let warning = (p.subscribers < crate::frames::MAX_SUBSCRIBERS).then(|| {
                format!(
                    "full-rate frames for {} reader(s) at most, not {}: {} is small",
                    p.subscribers,
                    crate::frames::MAX_SUBSCRIBERS,
                    crate::frames::SHM_DIR
                )
            });
            let dropped = p.dropped.clone();
            model.frames_out = Some(p);
            (crate::frames::service_name(&id.namespace), dropped, warning)
        }
        Err(e) => (
            String::new(),
            dropped,
            Some(format!("no full-rate frames (the readout takes the profiles): {}", crate::explain(&e))),
        ),
    }
}

/// The latched `cochlea/geometry` of `model`.
fn geometry(model: &Model, bulk_service: String) -> Result<CochleaGeometry> {
    let x = &model.cochlea.segment_table().x_m;
    let gw = Greenwood { length_m: model.params.config(StapesInput::Velocity)?.params.length_m, ..Greenwood::HUMAN };
    Ok(CochleaGeometry {
        header: Header::default(),
        model: "liu_neely_2010".into(),
        n_segments: x.len() as u32,
        length: gw.length_m,
        position: x.iter().map(|&v| v as f32).collect(),
        characteristic_frequency: x.iter().map(|&v| gw.frequency_hz(v) as f32).collect(),
        bulk_service,
        audiogram: model.params.hearing_loss.as_ref().map(|l| l.audiogram.to_string()).unwrap_or_default(),
        ohc_gain: match &model.params.hearing_loss {
            Some(l) => x.iter().map(|&v| l.ohc_gain_at_place(v) as f32).collect(),
            None => Vec::new(),
        },
        ihc_loss_db: match &model.params.hearing_loss {
            Some(l) => x.iter().map(|&v| l.ihc_loss_db_at_place(v) as f32).collect(),
            None => Vec::new(),
        },
    })
}

/// What the node says of its hearing loss: per audiogram point, the OHC and IHC parts.
fn hearing_loss_line(loss: &HearingLoss) -> String {
    let points: Vec<String> = loss
        .split
        .iter()
        .filter(|s| s.on_audiogram)
        .map(|s| format!("{} Hz {} dB HL = OHC {:.1} + IHC {:.1} dB", s.frequency_hz, s.loss_db_hl, s.ohc_db, s.ihc_db))
        .collect();
    format!(
        "hearing loss {} fitted (threshold criterion {:.3e} m of BM): {}",
        loss.audiogram,
        loss.criterion_m,
        points.join("; ")
    )
}

/// `cochlea/status` at `status_rate_hz`, and `/diagnostics` once a second.
fn spawn_status(
    node: &mut Node,
    id: &Identity,
    params: &CochleaParams,
    shared: Shared,
    frames_dropped: Arc<AtomicU64>,
    mut shutdown: tokio::sync::watch::Receiver<bool>,
) -> Result<tokio::task::JoinHandle<()>> {
    let status_pub = crate::publisher(node, id, topics::COCHLEA_STATUS)?;
    let diagnostics_pub = crate::publisher(node, id, topics::DIAGNOSTICS)?;
    let name = format!("{}/{}: model", id.namespace.trim_end_matches('/'), id.name);
    let dt = params.dt_s;
    let period = std::time::Duration::from_secs_f64(1.0 / params.status_rate_hz);
    // `/diagnostics` once a second (every `per_report` status ticks).
    let per_report = params.status_rate_hz.round().max(1.0) as u64;
    Ok(tokio::spawn(async move {
        let mut tick = tokio::time::interval(period);
        let (mut ticks, mut reported) = (0u64, Fresh::default());
        loop {
            tokio::select! {
                _ = tick.tick() => {}
                _ = shutdown.changed() => break,
            }
            let Some((status, timeouts, interrupted)) = status_of(&shared, dt) else { break };
            ticks += 1;
            if ticks % per_report == 1 || per_report == 1 {
                let now = Fresh {
                    rejected: status.samples_rejected,
                    gaps: status.gaps_detected,
                    timeouts,
                    lost: status.samples_lost,
                };
                let fresh = now.since(reported);
                reported = now;
                let losses = shared.backlog.losses();
                let totals = Totals {
                    timeouts,
                    interrupted,
                    frames_dropped: frames_dropped.load(Ordering::Relaxed),
                    publish_failures: shared.failures.load(Ordering::Relaxed),
                    samples_shed: losses.shed_samples,
                    samples_refused: losses.refused_samples,
                    samples_queued: shared.backlog.queued_samples(),
                };
                let sent = diagnostics_pub.async_publish(diagnostics(&name, &status, fresh, totals)).await;
                count_failure(&shared.failures, sent.is_err());
            }
            let sent = status_pub.async_publish(status).await;
            count_failure(&shared.failures, sent.is_err());
        }
    }))
}

/// The status message and the totals of timeouts and interrupted streams, or `None` when the
/// counters are poisoned.
fn status_of(shared: &Shared, dt: f64) -> Option<(CochleaStatus, u64, u64)> {
    let lost_in_queue = shared.backlog.losses().samples();
    let c = shared.counters.lock().ok()?;
    let sim = c.step_index as f64 * dt;
    let stepped_s = c.stepped as f64 * dt;
    let rtf = c.started.map_or(0.0, |t| stepped_s / t.elapsed().as_secs_f64().max(1e-9));
    let status = CochleaStatus {
        header: Header { stamp: Time::from_seconds(sim), frame_id: String::new() },
        stream_id: c.stream_id,
        step_index: c.step_index,
        sim_time: sim,
        real_time_factor: rtf,
        samples_rejected: c.samples_rejected,
        gaps_detected: c.gaps_detected,
        samples_lost: c.samples_missing + lost_in_queue,
        state: c.state.as_str().into(),
    };
    Some((status, c.timeouts, c.interrupted))
}

/// The `reset` service: the model at rest, the stream state idle (after the blocks queued
/// before the request).
fn spawn_reset(
    node: &mut Node,
    id: &Identity,
    backlog: Arc<Backlog>,
    failures: Arc<AtomicU64>,
) -> Result<tokio::task::JoinHandle<()>> {
    let reset_srv = crate::server::<TriggerRequest, TriggerResponse>(node, id, names::RESET, "std_srvs", "Trigger")?;
    Ok(tokio::spawn(async move {
        let mut requests = Box::pin(reset_srv.receive_request_stream());
        while let Some(r) = requests.next().await {
            let Ok((req_id, _)) = r else { continue };
            let (done, reset) = tokio::sync::oneshot::channel();
            backlog.push(Job::Reset(done));
            let reply = match reset.await {
                Ok(()) => TriggerResponse { success: true, message: "cochlea at rest".into() },
                Err(_) => TriggerResponse { success: false, message: "the model thread has stopped".into() },
            };
            let sent = reset_srv.async_send_response(req_id, reply).await;
            count_failure(&failures, sent.is_err());
        }
    }))
}

/// Steps one block; returns the profiles it completed and what to log (why a block was
/// rejected, gaps).
#[cfg(test)]
fn handle(md: &mut Model, c: &mut Counters, m: &StapesMotion) -> (Vec<CochleaProfile>, Vec<String>) {
    let mut log = Vec::new();
    let out = step_block(md, c, m, 0, &mut log, None);
    (out, log)
}

/// Steps one block that comes after `shed_before` samples of its stream were shed; returns the
/// profiles it completed, pushes onto `log` what to say, and copies the counters to `shared`
/// after every chunk (the status reports progress within a long block).
fn step_block(
    md: &mut Model,
    c: &mut Counters,
    m: &StapesMotion,
    shed_before: u64,
    log: &mut Vec<String>,
    shared: Option<&Mutex<Counters>>,
) -> Vec<CochleaProfile> {
    if let Err(why) = md.check(m) {
        c.samples_rejected += 1;
        log.push(format!("rejected StapesMotion (stream {}, index {}): {why}", m.stream_id, m.first_sample_index));
        return Vec::new();
    }
    let Some(input) = input_of(m.quantity) else { return Vec::new() };
    let shed = match begin(md, c, m, input, log) {
        None => return Vec::new(),
        // Continuing: what the queue shed is not a gap.
        Some(false) => {
            md.expected_index = md.expected_index.map(|e| e + shed_before);
            shed_before
        }
        Some(true) => 0,
    };
    let Some(gap) = in_sequence(md, c, m, log) else { return Vec::new() };
    // The stream's position moves over what was never stepped.
    if shed + gap > 0 {
        md.skipped(c);
    }
    c.step_index += shed + gap;
    md.expected_index = Some(m.first_sample_index + m.samples.len() as u64);
    let mut out = Vec::new();
    for chunk in m.samples.chunks(CHUNK_STEPS) {
        if let Err(e) = md.step_chunk(chunk, c, &mut out) {
            c.samples_rejected += 1;
            log.push(e.to_string());
            return out;
        }
        if let Some(s) = shared {
            snapshot(s, c);
        }
    }
    if m.end_of_stream {
        c.state = StreamState::Ended;
        md.expected_index = None;
        if let Some(line) = md.end_emission(c) {
            log.push(line);
        }
    }
    out
}

/// Starts a new stream from rest when `m` begins one (a new stream id, the first block, or a
/// block at index 0 of the running stream: a restarted stimulus node numbers its streams from
/// 1 again), rebuilding the model for the input quantity it brings. Returns `Some(true)` for a
/// new stream, `Some(false)` when `m` continues the running one, `None` when it is rejected
/// (the quantity changed within a stream, or the model cannot be rebuilt).
fn begin(
    md: &mut Model,
    c: &mut Counters,
    m: &StapesMotion,
    input: StapesInput,
    log: &mut Vec<String>,
) -> Option<bool> {
    let restarted = m.first_sample_index == 0 && md.expected_index.is_some_and(|e| e > 0);
    if m.stream_id == c.stream_id && md.expected_index.is_some() && !restarted {
        if input != md.input {
            c.samples_rejected += 1;
            log.push(format!("rejected StapesMotion: quantity changed within stream {}", m.stream_id));
            return None;
        }
        return Some(false);
    }
    if restarted && m.stream_id == c.stream_id {
        log.push(format!("stream {} started again at sample 0: stepping it from rest", m.stream_id));
    }
    if m.stream_id != c.stream_id && c.state == StreamState::Running && md.expected_index.is_some() {
        interrupted(c, m, log);
    }
    if input != md.input {
        match Model::new(md.params.clone(), input) {
            Ok(mut new) => {
                new.frames_out = md.frames_out.take();
                new.streams = md.streams.clone();
                *md = new;
            }
            Err(e) => {
                c.samples_rejected += 1;
                log.push(format!("cannot switch input to {input:?}: {}", crate::explain(&e)));
                return None;
            }
        }
    }
    md.cochlea.reset();
    md.in_window = 0;
    md.envelope.clear();
    if let Some(e) = &mut md.emission {
        e.clear();
    }
    md.expected_index = Some(m.first_sample_index);
    if m.stream_id != c.stream_id {
        c.previous_stream = Some(c.stream_id);
    }
    c.stream_id = m.stream_id;
    // Profiles and the status count in the stream's own sample index (a stream joined after
    // its start, e.g. after a timeout, starts at its block's index).
    c.step_index = m.first_sample_index;
    c.stepped = 0;
    c.started = Some(std::time::Instant::now());
    c.state = StreamState::Running;
    Some(true)
}

/// Counts a running stream cut off by a block of another stream, and says so at most once a
/// second (two sources on one `stapes_motion` would otherwise flood the log).
fn interrupted(c: &mut Counters, m: &StapesMotion, log: &mut Vec<String>) {
    c.interrupted += 1;
    let now = std::time::Instant::now();
    if c.interrupt_said.is_some_and(|t| now.duration_since(t) < std::time::Duration::from_secs(1)) {
        c.interrupts_unsaid += 1;
        return;
    }
    let more = match c.interrupts_unsaid {
        0 => String::new(),
        k => format!(" ({k} more since the last such line)"),
    };
    // Back to the stream before: two sources take turns.
    let hint = if c.previous_stream == Some(m.stream_id) { "; are two sources publishing stapes_motion?" } else { "" };
    log.push(format!(
        "stream {} (at sample {}) interrupts running stream {} at sample {}: the cochlea steps one stream at a \
         time, from rest at each change{more}{hint}",
        m.stream_id, m.first_sample_index, c.stream_id, c.step_index
    ));
    (c.interrupt_said, c.interrupts_unsaid) = (Some(now), 0);
}

/// Checks the block's index against the one expected: an overlap is rejected (`None`), a gap
/// is counted and stepped over (its length in samples is returned; 0 in sequence).
fn in_sequence(md: &Model, c: &mut Counters, m: &StapesMotion, log: &mut Vec<String>) -> Option<u64> {
    let expected = md.expected_index.unwrap_or(m.first_sample_index);
    if m.first_sample_index < expected {
        c.samples_rejected += 1;
        c.gaps_detected += 1;
        log.push(format!("rejected an overlap: index {} < expected {expected}", m.first_sample_index));
        return None;
    }
    let gap = m.first_sample_index - expected;
    if gap > 0 {
        c.gaps_detected += 1;
        c.samples_missing += gap;
        log.push(format!("gap of {gap} samples in stream {}", m.stream_id));
    }
    Some(gap)
}

impl Model {
    /// Steps one chunk (≤ `CHUNK_STEPS` samples), offers its frame to the iceoryx2 publisher
    /// and pushes the profiles of the windows it completes onto `out`. `Err` says why the
    /// model refused the chunk.
    fn step_chunk(
        &mut self,
        chunk: &[f64],
        c: &mut Counters,
        out: &mut Vec<CochleaProfile>,
    ) -> Result<(), corti_model::active::StepError> {
        self.cochlea.step_block(chunk, &mut self.frames)?;
        if self.frames_out.is_some() {
            self.offer_frame(chunk.len(), c);
        }
        let dt = self.params.dt_s;
        let mut from = 0;
        while from < chunk.len() {
            // Up to the end of the chunk or of the profile window, whichever comes first.
            let to = chunk.len().min(from + self.window_steps.saturating_sub(self.in_window).max(1) as usize);
            self.envelope.add(&self.frames, from..to);
            for s in from..to {
                if let Some(e) = &mut self.emission {
                    e.push(c.step_index, self.frames.ear_canal_pressure(s));
                }
                c.step_index += 1;
            }
            let steps = (to - from) as u64;
            self.in_window += steps;
            c.stepped += steps;
            from = to;
            if self.in_window >= self.window_steps {
                let e = &self.envelope;
                out.push(CochleaProfile {
                    header: Header { stamp: Time::from_seconds(c.step_index as f64 * dt), frame_id: String::new() },
                    stream_id: c.stream_id,
                    step_index: c.step_index,
                    reduction: CochleaProfile::PEAK_ABS,
                    window: self.window_steps as f64 * dt,
                    rl_displacement: e.rl_peak_m.clone(),
                    bm_displacement: e.bm_peak_m.clone(),
                    ohc_potential: e.ohc_peak_v.clone(),
                    rl_velocity_rms: WindowEnvelope::rms(&e.rl_velocity_sq, self.window_steps),
                    rl_displacement_rms: WindowEnvelope::rms(&e.rl_displacement_sq, self.window_steps),
                });
                self.envelope.clear();
                self.in_window = 0;
                if let Some(m) = self.emission.as_mut().and_then(|e| e.take(c.stream_id, dt)) {
                    self.pending.push(Outgoing::Emission(m));
                }
            }
        }
        Ok(())
    }

    /// The stream has ended: the rest of its emission block, and its DP if its stimulus is two
    /// primaries on the grid and the stream filled the analysis window without a gap. Returns
    /// what to say when such a stream has no DP.
    fn end_emission(&mut self, c: &Counters) -> Option<String> {
        let dt = self.params.dt_s;
        let e = self.emission.as_mut()?;
        if let Some(m) = e.take(c.stream_id, dt) {
            self.pending.push(Outgoing::Emission(m));
        }
        let spec = self.streams.lock().ok().and_then(|s| s.get(c.stream_id).cloned())?;
        let p = dp_params(&spec, c.step_index, dt)?;
        let Some(window) = e.window() else {
            return Some(format!(
                "stream {} ended without {} s of ear-canal pressure free of gaps: no DP for it",
                c.stream_id, p.window_s
            ));
        };
        let gain = self.cochlea.stapes_load().and_then(|s| s.ear_canal).map_or(0.0, |e| e.ossicular_gain);
        let first_step = c.step_index.saturating_sub(window.len() as u64);
        let rec = corti_model::oae::Recording { ear_canal_pa: window, dt_s: dt, ossicular_gain: gain, first_step };
        let d = corti_model::oae::analyse(&p, &rec);
        let other = |name: &str| d.other_dp.iter().find(|x| x.name == name).map_or(f64::NAN, |x| x.level_db_spl);
        self.pending.push(Outgoing::Dpoae(DpoaeResult {
            header: Header { stamp: Time::from_seconds(c.step_index as f64 * dt), frame_id: String::new() },
            stream_id: c.stream_id,
            f1: d.f1_hz,
            f2: d.f2_hz,
            fdp: d.fdp_hz,
            l1_db: d.l1_db_spl,
            l2_db: d.l2_db_spl,
            l1_measured_db: d.l1_measured_db_spl,
            l2_measured_db: d.l2_measured_db_spl,
            ldp_db: d.ldp_db_spl,
            phase_rad: d.phase_dp_rad,
            noise_floor_db: d.noise_floor_db_spl,
            snr_db: d.snr_db,
            present: d.present,
            steady: d.steady,
            l_2f2_f1_db: other("2f2-f1"),
            l_3f1_2f2_db: other("3f1-2f2"),
            level_ref: "20uPa_amplitude".into(),
        }));
        None
    }

    /// Offers the chunk's `steps` RL displacements and velocities as one full-rate frame.
    fn offer_frame(&mut self, steps: usize, c: &Counters) {
        let n_seg = self.envelope.rl_peak_m.len();
        let Some(publisher) = self.frames_out.as_mut() else { return };
        let mut data = publisher.buffer(steps * crate::frames::OUTPUTS * n_seg);
        for s in 0..steps {
            data.extend_from_slice(self.frames.rl_displacement(s));
            data.extend_from_slice(self.frames.rl_velocity(s));
        }
        let frame = crate::frames::Frame {
            sequence: 0,
            stream_id: u64::from(c.stream_id),
            first_step: c.step_index,
            segments: n_seg,
            steps,
            dt_ns: (self.params.dt_s * 1e9).round() as u64,
            data,
        };
        publisher.offer(frame);
    }
}

/// Ends the running stream because no `StapesMotion` came for `stream_timeout_s` (its
/// stimulus has gone): the state becomes `ended` and the next block starts from rest. Returns
/// what to log, or `None` if no stream was running.
fn time_out(md: &mut Model, c: &mut Counters) -> Option<String> {
    if c.state != StreamState::Running {
        return None;
    }
    md.expected_index = None;
    c.state = StreamState::Ended;
    c.timeouts += 1;
    if let Some(m) = md.emission.as_mut().and_then(|e| e.take(c.stream_id, md.params.dt_s)) {
        md.pending.push(Outgoing::Emission(m));
    }
    Some(format!(
        "stream {} ended: no StapesMotion for {} s (stream_timeout_s), after {} steps (at {:.3} s of the stream)",
        c.stream_id,
        md.params.stream_timeout_s,
        c.stepped,
        c.step_index as f64 * md.params.dt_s
    ))
}

/// What happened since the last `/diagnostics` report (or, as [`Fresh::since`]'s
/// arguments, the totals at a report).
#[derive(Debug, Clone, Copy, Default)]
pub struct Fresh {
    /// Blocks rejected.
    pub rejected: u64,
    /// Gaps or overlaps.
    pub gaps: u64,
    /// Streams ended by `stream_timeout_s`.
    pub timeouts: u64,
    /// Samples never stepped (shed, refused, missing in gaps).
    pub lost: u64,
}

impl Fresh {
    /// What these totals added since the `earlier` ones.
    pub fn since(self, earlier: Fresh) -> Fresh {
        Fresh {
            rejected: self.rejected.saturating_sub(earlier.rejected),
            gaps: self.gaps.saturating_sub(earlier.gaps),
            timeouts: self.timeouts.saturating_sub(earlier.timeouts),
            lost: self.lost.saturating_sub(earlier.lost),
        }
    }
}

/// Totals so far that the cochlea's `/diagnostics` reports.
#[derive(Debug, Clone, Copy, Default)]
pub struct Totals {
    /// Streams ended by `stream_timeout_s`.
    pub timeouts: u64,
    /// Running streams cut off by a block of another stream.
    pub interrupted: u64,
    /// iceoryx2 frames the publishing thread could not take.
    pub frames_dropped: u64,
    /// Messages DDS refused to take.
    pub publish_failures: u64,
    /// Samples the input queue shed because the model was behind.
    pub samples_shed: u64,
    /// Samples the input queue refused because it was full.
    pub samples_refused: u64,
    /// Samples waiting in the input queue now.
    pub samples_queued: u64,
}

/// The cochlea's `/diagnostics` entry: WARN while samples are lost (shed behind a faster
/// source, refused, missing in gaps), blocks rejected or streams timed out (`fresh`: since
/// the last report), else OK; the status figures and the `totals` as key–value pairs.
pub fn diagnostics(name: &str, st: &CochleaStatus, fresh: Fresh, totals: Totals) -> DiagnosticArray {
    let (level, message) = match fresh {
        Fresh { rejected: 0, gaps: 0, timeouts: 0, lost: 0 } => {
            (DiagnosticStatus::OK, format!("{} at {:.3} s simulated", st.state, st.sim_time))
        }
        Fresh { rejected: 0, gaps: 0, lost: 0, .. } => {
            (DiagnosticStatus::WARN, format!("stream {} ended: no StapesMotion within stream_timeout_s", st.stream_id))
        }
        Fresh { rejected: 0, gaps: 0, lost, .. } => (
            DiagnosticStatus::WARN,
            format!("{lost} samples lost in the last second: the model is behind its source (shed, max_backlog_s)"),
        ),
        Fresh { rejected, gaps, lost, .. } => (
            DiagnosticStatus::WARN,
            format!("{rejected} StapesMotion blocks rejected, {gaps} gaps and {lost} samples lost in the last second"),
        ),
    };
    let kv = |key: &str, value: String| KeyValue { key: key.into(), value };
    DiagnosticArray {
        header: st.header.clone(),
        status: vec![DiagnosticStatus {
            level,
            name: name.into(),
            message,
            hardware_id: "corti_cochlea".into(),
            values: vec![
                kv("stream_id", st.stream_id.to_string()),
                kv("step_index", st.step_index.to_string()),
                kv("sim_time_s", format!("{:.6}", st.sim_time)),
                kv("real_time_factor", format!("{:.3}", st.real_time_factor)),
                kv("samples_rejected", st.samples_rejected.to_string()),
                kv("gaps_detected", st.gaps_detected.to_string()),
                kv("samples_lost", st.samples_lost.to_string()),
                kv("samples_shed", totals.samples_shed.to_string()),
                kv("samples_refused", totals.samples_refused.to_string()),
                kv("samples_queued", totals.samples_queued.to_string()),
                kv("streams_timed_out", totals.timeouts.to_string()),
                kv("streams_interrupted", totals.interrupted.to_string()),
                kv("frames_dropped", totals.frames_dropped.to_string()),
                kv("publish_failures", totals.publish_failures.to_string()),
                kv("state", st.state.clone()),
            ],
        }],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `audiogram`: a bad one is refused naming the parameter; a fitted one gives every model
    /// built from the parameters its OHC map, and the geometry carries it and the IHC part.
    #[test]
    fn an_audiogram_is_fitted_and_published_in_the_geometry() {
        let bad = CochleaParams { audiogram: "1000:200".into(), ..Default::default() };
        let e = bad.validate().unwrap_err().to_string();
        assert!(e.contains("audiogram") && e.contains("0..=120"), "{e}");
        let mut p = CochleaParams { audiogram: "1000:20,4000:60".into(), ..Default::default() };
        p.validate().unwrap();
        p.fit_hearing_loss().unwrap();
        let c = p.config(StapesInput::Velocity).unwrap();
        assert!(!c.params.ohc_gain_knots.is_empty());
        let md = Model::new(p.clone(), StapesInput::Velocity).unwrap();
        let g = geometry(&md, String::new()).unwrap();
        assert_eq!(g.audiogram, "1000:20,4000:60");
        assert_eq!((g.ohc_gain.len(), g.ihc_loss_db.len()), (700, 700));
        assert!(g.ohc_gain.iter().all(|v| (0.0..=1.0).contains(v)) && g.ohc_gain.iter().any(|&v| v < 0.1));
        // 60 dB at 4 kHz is beyond the OHCs (about 50 dB there): the rest is the IHCs', basally.
        let at = |x: f32| g.ihc_loss_db[g.position.iter().position(|&p| p >= x).unwrap()];
        assert!(at(0.012) > 5.0 && at(0.025) < 1.0, "{} {}", at(0.012), at(0.025));
        let normal =
            geometry(&Model::new(CochleaParams::default(), StapesInput::Velocity).unwrap(), String::new()).unwrap();
        assert!(normal.audiogram.is_empty() && normal.ohc_gain.is_empty() && normal.ihc_loss_db.is_empty());
    }

    #[test]
    fn diagnostics_warn_only_while_input_is_rejected() {
        let st = CochleaStatus { samples_rejected: 3, gaps_detected: 1, state: "running".into(), ..Default::default() };
        let quiet = diagnostics("/ear/cochlea: model", &st, Fresh::default(), Totals::default());
        assert_eq!(quiet.status[0].level, DiagnosticStatus::OK);
        let totals = Totals { frames_dropped: 7, publish_failures: 2, ..Totals::default() };
        let busy = diagnostics("/ear/cochlea: model", &st, Fresh { rejected: 2, gaps: 1, ..Fresh::default() }, totals);
        assert_eq!(busy.status[0].level, DiagnosticStatus::WARN);
        assert!(busy.status[0].message.contains("2 StapesMotion blocks rejected"));
        let v = &busy.status[0].values;
        assert!(v.iter().any(|kv| kv.key == "samples_rejected" && kv.value == "3"));
        assert!(v.iter().any(|kv| kv.key == "gaps_detected" && kv.value == "1"));
        assert!(v.iter().any(|kv| kv.key == "frames_dropped" && kv.value == "7"));
        assert!(v.iter().any(|kv| kv.key == "publish_failures" && kv.value == "2"));
        let ended = diagnostics(
            "/ear/cochlea: model",
            &st,
            Fresh { timeouts: 1, ..Fresh::default() },
            Totals { timeouts: 4, ..Totals::default() },
        );
        assert_eq!(ended.status[0].level, DiagnosticStatus::WARN);
        assert!(ended.status[0].message.contains("stream_timeout_s"), "{}", ended.status[0].message);
        assert!(ended.status[0].values.iter().any(|kv| kv.key == "streams_timed_out" && kv.value == "4"));
    }

    /// A running stream whose stimulus is gone is ended, once; the next block of the same
    /// stream starts again from rest (step 0), a new stream as usual.
    #[test]
    fn a_stream_without_blocks_times_out_once() {
        let params = CochleaParams { frames: false, segments: 100, ..Default::default() };
        let (mut md, mut c) = (Model::new(params, StapesInput::Velocity).unwrap(), Counters::default());
        assert_eq!(time_out(&mut md, &mut c), None, "nothing running");
        let _ = handle(&mut md, &mut c, &block(4, 0, 300));
        let line = time_out(&mut md, &mut c).unwrap();
        assert!(line.contains("stream 4 ended") && line.contains("300 steps"), "{line}");
        assert_eq!(c.state, StreamState::Ended);
        assert_eq!(time_out(&mut md, &mut c), None, "ended once");
        assert_eq!(c.timeouts, 1);
        // From rest, at the stream's own index.
        let _ = handle(&mut md, &mut c, &block(4, 300, 100));
        assert_eq!((c.state, c.step_index, c.stepped, c.gaps_detected), (StreamState::Running, 400, 100, 0));
    }

    /// `met` and `integrator` are the model's enums: one spelling of "MET off" (`off`, the
    /// older `passive` still read), and anything else named with the spellings it accepts.
    #[test]
    fn met_and_integrator_parameters_are_the_models_enums() {
        use crate::args::RosArgs;
        use crate::params::{collect, typed};
        let parse = |pairs: &[(&str, &str)]| {
            let ros = RosArgs {
                params: pairs.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect(),
                ..Default::default()
            };
            typed::<CochleaParams>("cochlea", &collect(&ros, "cochlea", "/").unwrap())
        };
        for (text, met) in
            [("off", Met::Off), ("passive", Met::Off), ("linear", Met::Linear), ("boltzmann", Met::Boltzmann)]
        {
            let p = parse(&[("met", text)]).unwrap();
            assert_eq!(p.met, met, "{text}");
            assert_eq!(p.config(StapesInput::Velocity).unwrap().met, met);
        }
        assert_eq!(parse(&[("integrator", "rk4")]).unwrap().integrator, Integrator::Rk4);
        let e = parse(&[("met", "cubic")]).unwrap_err().to_string();
        assert!(e.contains("met") && e.contains("off"), "{e}");
        let euler = parse(&[("integrator", "forward_euler")]).unwrap();
        let e = euler.validate().unwrap_err().to_string();
        assert!(e.contains("integrator") && e.contains("trapezoidal or rk4"), "{e}");
        let single = parse(&[("precision", "f32")]).unwrap();
        assert_eq!(single.config(StapesInput::Velocity).unwrap().precision, Precision::F32);
        let e = parse(&[("precision", "f32"), ("integrator", "rk4")]).unwrap().validate().unwrap_err().to_string();
        assert!(e.contains("precision") && e.contains("trapezoidal"), "{e}");
        let e = parse(&[("precision", "f16")]).unwrap_err().to_string();
        assert!(e.contains("precision") && e.contains("f32"), "{e}");
        let two = parse(&[("threads", "2")]).unwrap();
        two.validate().unwrap();
        assert_eq!(two.config(StapesInput::Velocity).unwrap().threads, Threads::Two);
        for bad in ["0", "3"] {
            let e = parse(&[("threads", bad)]).unwrap().validate().unwrap_err().to_string();
            assert!(e.contains("threads") && e.contains("1 or 2"), "{e}");
        }
        let e = parse(&[("threads", "2"), ("integrator", "rk4")]).unwrap().validate().unwrap_err().to_string();
        assert!(e.contains("threads") && e.contains("trapezoidal"), "{e}");
    }

    /// Two sources alternating on one `stapes_motion`: every switch is counted, and said once
    /// a second, not once a block.
    #[test]
    fn alternating_streams_are_counted_and_said_once_a_second() {
        let params = CochleaParams { frames: false, segments: 100, ..Default::default() };
        let (mut md, mut c) = (Model::new(params, StapesInput::Velocity).unwrap(), Counters::default());
        let mut lines = Vec::new();
        for k in 0..10u64 {
            let (_, log) = handle(&mut md, &mut c, &block(1 + (k % 2) as u32, k * 10, 10));
            lines.extend(log.into_iter().filter(|l| l.contains("interrupts")));
        }
        assert_eq!(c.interrupted, 9);
        assert_eq!(lines.len(), 1, "{lines:?}");
        // One change of stream is ordinary (a new sound): no hint of two sources yet.
        assert!(!lines[0].contains("two sources"), "{lines:?}");
        assert_eq!(c.interrupts_unsaid, 8);
        // A second later (here: the rate limit cleared), going back to the stream before is.
        c.interrupt_said = None;
        let (_, log) = handle(&mut md, &mut c, &block(1, 100, 10));
        assert!(log.iter().any(|l| l.contains("8 more since") && l.contains("two sources")), "{log:?}");
    }

    /// DPOAE primaries f1 = 1640, f2 = 2000 Hz at 65/55 dB.
    fn dpoae_65_55() -> StimulusSpec {
        StimulusSpec {
            kind: StimulusSpec::DPOAE,
            frequency: 1640.0,
            frequency2: 2000.0,
            level_db_spl: 65.0,
            level2_db_spl: 55.0,
            ..Default::default()
        }
    }

    /// With the two-port middle ear the node publishes the ear-canal pressure, one message per
    /// profile window with consecutive sample indices, and at the end of a DPOAE stream (as the
    /// stimulus node plans it) the DP the offline measurement finds (`corti_model::oae::
    /// measure`, same model) within 0.05 dB; the resistive middle ear publishes neither.
    #[test]
    fn a_two_port_cochlea_publishes_the_ear_canal_pressure_and_the_dp() {
        let spec = StimulusSpec { duration: 0.2, ramp_duration: 0.01, ..dpoae_65_55() };
        let plan = crate::stimulus::plan(&spec, 1e5, 1).unwrap();
        let n = plan.stream_samples() as usize;
        let mut input = vec![0.0; n];
        plan.render(0, 1e-5, &mut input);
        for (middle_ear, two_port) in [("two_port", true), ("resistive", false)] {
            let params = CochleaParams { frames: false, middle_ear: middle_ear.into(), ..Default::default() };
            let (mut md, mut c) = (Model::new(params, StapesInput::Velocity).unwrap(), Counters::default());
            let announced =
                StimulusStream { stream_id: 3, stimulus: crate::stimulus::as_played(&spec), ..Default::default() };
            md.streams.lock().unwrap().note(announced);
            for (k, chunk) in input.chunks(100).enumerate() {
                let m = StapesMotion {
                    stream_id: 3,
                    first_sample_index: (k * 100) as u64,
                    sample_rate: 1e5,
                    quantity: StapesMotion::VELOCITY,
                    end_of_stream: (k + 1) * 100 >= n,
                    samples: chunk.to_vec(),
                    ..Default::default()
                };
                let _ = handle(&mut md, &mut c, &m);
            }
            let pending: Vec<Outgoing> = md.pending.drain(..).collect();
            if !two_port {
                assert!(pending.is_empty());
                continue;
            }
            let blocks: Vec<&OtoacousticEmission> =
                pending.iter().filter_map(|o| if let Outgoing::Emission(m) = o { Some(m) } else { None }).collect();
            assert_eq!(blocks.len(), n / 1000);
            for (k, b) in blocks.iter().enumerate() {
                assert_eq!((b.first_sample_index, b.pressure.len(), b.sample_rate), ((k * 1000) as u64, 1000, 1e5));
            }
            let dp: Vec<&DpoaeResult> =
                pending.iter().filter_map(|o| if let Outgoing::Dpoae(d) = o { Some(d) } else { None }).collect();
            assert_eq!(dp.len(), 1);
            let mut config = CochleaConfig::default();
            config.params.stapes = Stapes::TwoPort;
            let offline = corti_model::oae::measure(
                &config,
                &corti_model::oae::DpoaeParams { f2_hz: 2000.0, ratio: 2000.0 / 1640.0, ..Default::default() },
            )
            .unwrap();
            let d = dp[0];
            assert_eq!((d.f1, d.f2, d.fdp), (1640.0, 2000.0, 1280.0));
            assert!((d.ldp_db - offline.ldp_db_spl).abs() < 0.05, "{} vs {}", d.ldp_db, offline.ldp_db_spl);
            assert!((d.l1_measured_db - 65.0).abs() < 0.1 && (d.l2_measured_db - 55.0).abs() < 0.1, "{d:?}");
            assert!(d.present && d.steady && d.level_ref == "20uPa_amplitude", "{d:?}");
        }
    }

    /// A gap in the last 0.1 s of a DPOAE stream: no DP (said), and the emission blocks around
    /// the gap still say where their samples are.
    #[test]
    fn a_gap_in_the_dp_window_gives_no_dp() {
        let spec = StimulusSpec { duration: 0.15, ..dpoae_65_55() };
        let params = CochleaParams { frames: false, middle_ear: "two_port".into(), ..Default::default() };
        let (mut md, mut c) = (Model::new(params, StapesInput::Velocity).unwrap(), Counters::default());
        md.streams.lock().unwrap().note(StimulusStream {
            stream_id: 5,
            stimulus: crate::stimulus::as_played(&spec),
            ..Default::default()
        });
        let mut said = Vec::new();
        for k in (0..150).filter(|&k| k != 120) {
            let m = StapesMotion {
                stream_id: 5,
                first_sample_index: k * 100,
                sample_rate: 1e5,
                quantity: StapesMotion::VELOCITY,
                end_of_stream: k == 149,
                samples: vec![1e-6; 100],
                ..Default::default()
            };
            said.extend(handle(&mut md, &mut c, &m).1);
        }
        assert!(said.iter().any(|l| l.contains("no DP")), "{said:?}");
        let mut next = 0;
        for o in &md.pending {
            match o {
                Outgoing::Dpoae(d) => panic!("a DP from a stream with a gap: {d:?}"),
                Outgoing::Emission(b) => {
                    assert!(b.first_sample_index >= next, "{} < {next}", b.first_sample_index);
                    next = b.first_sample_index + b.pressure.len() as u64;
                    assert!(!(12_000..12_100).contains(&b.first_sample_index), "a block from the gap");
                }
            }
        }
        assert_eq!(next, 15_000);
    }

    fn block(stream_id: u32, first: u64, n: usize) -> StapesMotion {
        StapesMotion {
            stream_id,
            first_sample_index: first,
            sample_rate: 100_000.0,
            quantity: StapesMotion::VELOCITY,
            samples: vec![1e-9; n],
            ..Default::default()
        }
    }

    /// A profile ends where its window ends, also inside one of the model's chunks, and a
    /// window left open at a block's end is completed by the next block.
    #[test]
    fn profiles_end_where_their_window_ends_inside_a_chunk() {
        // 400 profiles a second: windows of 250 steps end inside the model's chunks of 100.
        let params = CochleaParams { frames: false, segments: 100, profile_rate_hz: 400.0, ..Default::default() };
        let (mut md, mut c) = (Model::new(params, StapesInput::Velocity).unwrap(), Counters::default());
        let (profiles, log) = handle(&mut md, &mut c, &block(1, 0, 1130));
        assert!(log.is_empty(), "{log:?}");
        let ends: Vec<u64> = profiles.iter().map(|p| p.step_index).collect();
        assert_eq!(ends, [250, 500, 750, 1000]);
        assert_eq!((c.step_index, c.stepped, md.in_window), (1130, 1130, 130));
        // The next block completes the window that was open.
        let (profiles, _) = handle(&mut md, &mut c, &block(1, 1130, 120));
        assert_eq!(profiles.iter().map(|p| p.step_index).collect::<Vec<_>>(), [1250]);
        assert!(profiles[0].rl_displacement.iter().any(|v| *v > 0.0));
    }

    /// Bad blocks are rejected and counted, gaps counted, overlaps refused; the model keeps
    /// stepping on the good ones (no iceoryx2 here: frames off).
    #[test]
    fn blocks_are_checked_counted_and_stepped() {
        let params = CochleaParams { frames: false, segments: 100, ..Default::default() };
        let (mut md, mut c) = (Model::new(params, StapesInput::Velocity).unwrap(), Counters::default());
        let _ = handle(&mut md, &mut c, &block(1, 0, 100));
        assert_eq!(c.step_index, 100);
        // NaN, wrong rate, empty, oversized, unknown quantity: rejected, state unchanged.
        let mut nan = block(1, 100, 10);
        nan.samples[3] = f64::NAN;
        let mut rate = block(1, 100, 10);
        rate.sample_rate = 44_100.0;
        let empty = block(1, 100, 0);
        let huge = block(1, 100, 200_000);
        let mut q = block(1, 100, 10);
        q.quantity = 9;
        for (k, b) in [nan, rate, empty, huge, q].iter().enumerate() {
            let (_, log) = handle(&mut md, &mut c, b);
            assert_eq!(log.len(), 1, "{log:?}");
            assert_eq!(c.samples_rejected, k as u64 + 1);
            assert_eq!(c.step_index, 100);
        }
        // A gap is counted (and its samples) and stepped over; an overlap is refused.
        let _ = handle(&mut md, &mut c, &block(1, 150, 50));
        assert_eq!((c.gaps_detected, c.samples_missing), (1, 50));
        assert_eq!((c.step_index, c.stepped), (200, 150));
        let _ = handle(&mut md, &mut c, &block(1, 120, 50));
        assert_eq!(c.gaps_detected, 2);
        assert_eq!(c.samples_rejected, 6);
        // What the queue shed before a block is no gap: the stream continues after it.
        let mut log = Vec::new();
        let _ = step_block(&mut md, &mut c, &block(1, 400, 50), 200, &mut log, None);
        assert!(log.is_empty(), "{log:?}");
        assert_eq!((c.gaps_detected, c.samples_missing, c.step_index, c.stepped), (2, 50, 450, 200));
        // Index 0 again (a restarted stimulus reuses stream 1): from rest, not an overlap.
        let (_, log) = handle(&mut md, &mut c, &block(1, 0, 30));
        assert!(log[0].contains("started again"), "{log:?}");
        assert_eq!(c.step_index, 30);
        assert_eq!((c.samples_rejected, c.gaps_detected), (6, 2));
        // A profile every 10 ms (1000 steps): none yet; a new stream starts from rest, and
        // cutting off the running one is said and counted.
        let (profiles, log) = handle(&mut md, &mut c, &block(2, 0, 1000));
        assert!(log.iter().any(|l| l.contains("stream 2 (at sample 0) interrupts running stream 1")), "{log:?}");
        assert_eq!(c.interrupted, 1);
        assert_eq!(profiles.len(), 1);
        assert_eq!(profiles[0].stream_id, 2);
        assert_eq!(profiles[0].rl_displacement.len(), 100);
        assert!(profiles[0].rl_displacement.iter().all(|v| v.is_finite()));
        // The rms of the window's RL displacement never exceeds its peak, and the velocity's
        // is there for every segment.
        let p = &profiles[0];
        assert_eq!((p.rl_displacement_rms.len(), p.rl_velocity_rms.len()), (100, 100));
        for (rms, peak) in p.rl_displacement_rms.iter().zip(&p.rl_displacement) {
            assert!(*rms >= 0.0 && *rms <= peak.abs() * (1.0 + 1e-6), "rms {rms} > peak {peak}");
        }
        assert!(p.rl_velocity_rms.iter().all(|u| u.is_finite() && *u >= 0.0));
        assert!(p.rl_velocity_rms.iter().any(|u| *u > 0.0));
    }
}
