//! The cochlea node: steps the active model on `stapes_motion`, publishes
//! `cochlea/geometry` (latched), `cochlea/status` and `cochlea/profile`, serves
//! `cochlea/reset`.
//!
//! Every `StapesMotion` is checked before it touches the model: its sample rate must be the
//! model's `1/dt`, its samples finite and between 1 and `max_block_samples`, its quantity one of
//! the three. A new `stream_id` starts a new stream from rest; within a stream,
//! `first_sample_index` must continue where the last block ended (a gap is counted and
//! stepped over, an overlap rejected), except that index 0 starts the stream again from rest.
//! A running stream without blocks for `stream_timeout_s` is ended. Rejections are counted in `CochleaStatus` and logged.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use anyhow::{anyhow, Result};
use futures::StreamExt;
use serde::Deserialize;

use corti_model::active::{Cochlea, CochleaConfig, Frames, Integrator, Met, Precision, StapesInput};
use corti_model::greenwood::Greenwood;
use corti_wire::diagnostics::{Clock, DiagnosticArray, DiagnosticStatus, KeyValue};
use corti_wire::msg::{CochleaGeometry, CochleaProfile, CochleaStatus, Header, StapesMotion, Time};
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
    /// Time step, s (> 0, ≤ 1e-3).
    pub dt_s: f64,
    /// The MET: `boltzmann`, `linear` or `off` (the passive cochlea; `passive` is still read).
    pub met: Met,
    /// The integrator: `trapezoidal` or `rk4`.
    pub integrator: Integrator,
    /// The trapezoidal kernel's number type: `f64` (default) or `f32` (about twice as fast,
    /// within 1e-4 of f64; trapezoidal only).
    pub precision: Precision,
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
            profile_rate_hz: 100.0,
            status_rate_hz: 100.0,
            max_block_samples: 100_000,
            fe_params: String::new(),
            frames: true,
            publish_clock: false,
            stream_timeout_s: 1.0,
        }
    }
}

impl CochleaParams {
    /// Checks the ranges; the model checks its own.
    pub fn validate(&self) -> Result<(), ParamsError> {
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
        Ok(())
    }

    /// The model configuration for stapes input `input`.
    pub fn config(&self, input: StapesInput) -> Result<CochleaConfig> {
        let mut c = CochleaConfig {
            met: self.met,
            integrator: self.integrator,
            precision: self.precision,
            input,
            ..Default::default()
        };
        c.params.segments = self.segments;
        c.params.dt_s = self.dt_s;
        if !self.fe_params.is_empty() {
            c.params =
                c.params.with_fe_segments(corti_io::fe_params::read_segments(std::path::Path::new(&self.fe_params))?);
        }
        c.params.validate().map_err(|e| anyhow!("cochlea parameters: {e}"))?;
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
    step_index: u64,
    samples_rejected: u64,
    gaps_detected: u64,
    state: StreamState,
    started: Option<std::time::Instant>,
    sim_at_start: f64,
    /// Streams ended by `stream_timeout_s`.
    timeouts: u64,
    /// Messages DDS refused to take (status, diagnostics, profiles, clock, reset replies).
    publish_failures: u64,
}

struct Model {
    params: CochleaParams,
    cochlea: Cochlea,
    input: StapesInput,
    frames: Frames,
    envelope: Vec<[f32; 3]>,
    window_steps: u64,
    in_window: u64,
    expected_index: Option<u64>,
    frames_out: Option<crate::frames::FramePublisher>,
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
        let frames = Frames::new(n, CHUNK_STEPS);
        Ok(Self {
            params,
            cochlea,
            input,
            frames,
            envelope: vec![[0.0; 3]; n],
            window_steps,
            in_window: 0,
            expected_index: None,
            frames_out: None,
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
    let mut first = Model::new(params.clone(), StapesInput::Velocity)?;
    let (bulk_service, frames_dropped) = start_frames(&params, &id, &mut first);
    let geometry = geometry(&first, bulk_service)?;
    let model = Arc::new(Mutex::new(first));
    let counters = Arc::new(Mutex::new(Counters::default()));
    let geometry_pub = crate::publisher(&mut node, &id, topics::COCHLEA_GEOMETRY)?;
    let profile_pub = crate::publisher(&mut node, &id, topics::COCHLEA_PROFILE)?;
    let motion_sub = crate::subscription(&mut node, &id, topics::STAPES_MOTION)?;
    let clock_pub = if params.publish_clock { Some(crate::publisher(&mut node, &id, topics::CLOCK)?) } else { None };
    let status_task = spawn_status(&mut node, &id, &params, counters.clone(), frames_dropped, shutdown.clone())?;
    let reset_task = spawn_reset(&mut node, &id, model.clone(), counters.clone())?;
    let spinner = node.spinner().map_err(|e| anyhow!("{e:?}"))?;
    tokio::spawn(spinner.spin());
    geometry_pub.async_publish(geometry).await.map_err(|e| anyhow!("publishing geometry: {e:?}"))?;

    let mut clock_s = 0.0;
    let mut stream = Box::pin(motion_sub.async_stream());
    let timeout = std::time::Duration::from_secs_f64(params.stream_timeout_s);
    let mut last_block = tokio::time::Instant::now();
    loop {
        let running = params.stream_timeout_s > 0.0 && counters.lock().is_ok_and(|c| c.state == StreamState::Running);
        let msg = tokio::select! {
            m = stream.next() => m,
            _ = tokio::time::sleep_until(last_block + timeout), if running => {
                if let Some(line) = time_out(&model, &counters, params.stream_timeout_s) {
                    say!(node, Warn, "cochlea", "{line}");
                }
                continue;
            }
            _ = shutdown.changed() => None,
        };
        last_block = tokio::time::Instant::now();
        let Some(msg) = msg else { break };
        let Ok((m, _info)) = msg else { continue };
        let (profiles, log) = handle(&model, &counters, &m);
        for line in log {
            say!(node, Warn, "cochlea", "{line}");
        }
        for p in profiles {
            if let Some(c) = &clock_pub {
                clock_s += p.window;
                let sent = c.async_publish(Clock { clock: Time::from_seconds(clock_s) }).await;
                count_failure(&counters, sent.is_err());
            }
            if let Err(e) = profile_pub.async_publish(p).await {
                count_failure(&counters, true);
                eprintln!("cochlea: publishing a profile failed: {e:?}");
            }
        }
    }
    status_task.abort();
    reset_task.abort();
    Ok(())
}

/// Counts a message DDS refused (`failed`) in the status counters.
fn count_failure(counters: &Mutex<Counters>, failed: bool) {
    if failed {
        if let Ok(mut c) = counters.lock() {
            c.publish_failures += 1;
        }
    }
}

/// Starts the full-rate iceoryx2 frames when `params.frames` asks for them: the service name
/// for `cochlea/geometry` (empty without frames) and the publisher's drop counter (reported in
/// `/diagnostics`; the publisher moves with the model when it is rebuilt, and so does this
/// counter).
fn start_frames(params: &CochleaParams, id: &Identity, model: &mut Model) -> (String, Arc<AtomicU64>) {
    let dropped = Arc::new(AtomicU64::new(0));
    if !params.frames {
        return (String::new(), dropped);
    }
    match crate::frames::FramePublisher::start(&id.namespace, model.cochlea.segments(), CHUNK_STEPS) {
        Ok(p) => {
            if p.cleaned_dead_nodes > 0 {
                eprintln!(
                    "cochlea: removed the stale iceoryx2 resources of {} dead node(s) (a process killed earlier)",
                    p.cleaned_dead_nodes
                );
            }
            let dropped = p.dropped.clone();
            model.frames_out = Some(p);
            (crate::frames::service_name(&id.namespace), dropped)
        }
        Err(e) => {
            eprintln!("cochlea: no full-rate frames: {e:#}");
            (String::new(), dropped)
        }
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
    })
}

/// `cochlea/status` at `status_rate_hz`, and `/diagnostics` once a second.
fn spawn_status(
    node: &mut Node,
    id: &Identity,
    params: &CochleaParams,
    counters: Arc<Mutex<Counters>>,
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
        let (mut ticks, mut reported) = (0u64, (0u64, 0u64, 0u64));
        loop {
            tokio::select! {
                _ = tick.tick() => {}
                _ = shutdown.changed() => break,
            }
            let Some((status, timeouts, publish_failures)) = status_of(&counters, dt) else { break };
            ticks += 1;
            if ticks % per_report == 1 || per_report == 1 {
                let fresh = Fresh {
                    rejected: status.samples_rejected - reported.0.min(status.samples_rejected),
                    gaps: status.gaps_detected - reported.1.min(status.gaps_detected),
                    timeouts: timeouts - reported.2.min(timeouts),
                };
                reported = (status.samples_rejected, status.gaps_detected, timeouts);
                let totals =
                    Totals { timeouts, frames_dropped: frames_dropped.load(Ordering::Relaxed), publish_failures };
                let sent = diagnostics_pub.async_publish(diagnostics(&name, &status, fresh, totals)).await;
                count_failure(&counters, sent.is_err());
            }
            let sent = status_pub.async_publish(status).await;
            count_failure(&counters, sent.is_err());
        }
    }))
}

/// The status message and the totals of timeouts and failed publishes, or `None` when the
/// counters are poisoned.
fn status_of(counters: &Mutex<Counters>, dt: f64) -> Option<(CochleaStatus, u64, u64)> {
    let c = counters.lock().ok()?;
    let sim = c.step_index as f64 * dt;
    let rtf = c.started.map_or(0.0, |t| (sim - c.sim_at_start) / t.elapsed().as_secs_f64().max(1e-9));
    let status = CochleaStatus {
        header: Header { stamp: Time::from_seconds(sim), frame_id: String::new() },
        stream_id: c.stream_id,
        step_index: c.step_index,
        sim_time: sim,
        real_time_factor: rtf,
        samples_rejected: c.samples_rejected,
        gaps_detected: c.gaps_detected,
        state: c.state.as_str().into(),
    };
    Some((status, c.timeouts, c.publish_failures))
}

/// The `reset` service: the model at rest, the stream state idle.
fn spawn_reset(
    node: &mut Node,
    id: &Identity,
    model: Arc<Mutex<Model>>,
    counters: Arc<Mutex<Counters>>,
) -> Result<tokio::task::JoinHandle<()>> {
    let reset_srv = crate::server::<TriggerRequest, TriggerResponse>(node, id, names::RESET, "std_srvs", "Trigger")?;
    Ok(tokio::spawn(async move {
        let mut requests = Box::pin(reset_srv.receive_request_stream());
        while let Some(r) = requests.next().await {
            let Ok((req_id, _)) = r else { continue };
            if let Ok(mut m) = model.lock() {
                m.cochlea.reset();
                m.expected_index = None;
                m.in_window = 0;
            }
            if let Ok(mut c) = counters.lock() {
                c.step_index = 0;
                c.state = StreamState::Idle;
            }
            let reply = TriggerResponse { success: true, message: "cochlea at rest".into() };
            let sent = reset_srv.async_send_response(req_id, reply).await;
            count_failure(&counters, sent.is_err());
        }
    }))
}

/// Steps one block; returns the profiles it completed and what to log (why a block was
/// rejected, gaps).
fn handle(model: &Mutex<Model>, counters: &Mutex<Counters>, m: &StapesMotion) -> (Vec<CochleaProfile>, Vec<String>) {
    let mut log = Vec::new();
    let out = step_block(model, counters, m, &mut log);
    (out, log)
}

/// Steps one block; returns the profiles it completed, and pushes onto `log` what to say.
fn step_block(
    model: &Mutex<Model>,
    counters: &Mutex<Counters>,
    m: &StapesMotion,
    log: &mut Vec<String>,
) -> Vec<CochleaProfile> {
    let (Ok(mut md), Ok(mut c)) = (model.lock(), counters.lock()) else { return Vec::new() };
    let (md, c) = (&mut *md, &mut *c);
    if let Err(why) = md.check(m) {
        c.samples_rejected += 1;
        log.push(format!("rejected StapesMotion (stream {}, index {}): {why}", m.stream_id, m.first_sample_index));
        return Vec::new();
    }
    let Some(input) = input_of(m.quantity) else { return Vec::new() };
    if !begin(md, c, m, input, log) || !in_sequence(md, c, m, log) {
        return Vec::new();
    }
    md.expected_index = Some(m.first_sample_index + m.samples.len() as u64);
    let mut out = Vec::new();
    for chunk in m.samples.chunks(CHUNK_STEPS) {
        if let Err(e) = md.step_chunk(chunk, c, &mut out) {
            c.samples_rejected += 1;
            log.push(e.to_string());
            return out;
        }
    }
    if m.end_of_stream {
        c.state = StreamState::Ended;
        md.expected_index = None;
    }
    out
}

/// Starts a new stream from rest when `m` begins one (a new stream id, the first block, or a
/// block at index 0 of the running stream: a restarted stimulus node numbers its streams from
/// 1 again), rebuilding the model for the input quantity it brings. Returns false when the
/// block is rejected (the quantity changed within a stream, or the model cannot be rebuilt).
fn begin(md: &mut Model, c: &mut Counters, m: &StapesMotion, input: StapesInput, log: &mut Vec<String>) -> bool {
    let restarted = m.first_sample_index == 0 && md.expected_index.is_some_and(|e| e > 0);
    if m.stream_id == c.stream_id && md.expected_index.is_some() && !restarted {
        if input != md.input {
            c.samples_rejected += 1;
            log.push(format!("rejected StapesMotion: quantity changed within stream {}", m.stream_id));
            return false;
        }
        return true;
    }
    if restarted && m.stream_id == c.stream_id {
        log.push(format!("stream {} started again at sample 0: stepping it from rest", m.stream_id));
    }
    if input != md.input {
        match Model::new(md.params.clone(), input) {
            Ok(mut new) => {
                new.frames_out = md.frames_out.take();
                *md = new;
            }
            Err(e) => {
                c.samples_rejected += 1;
                log.push(format!("cannot switch input to {input:?}: {e:#}"));
                return false;
            }
        }
    }
    md.cochlea.reset();
    md.in_window = 0;
    md.envelope.iter_mut().for_each(|e| *e = [0.0; 3]);
    md.expected_index = Some(m.first_sample_index);
    c.stream_id = m.stream_id;
    c.step_index = 0;
    c.started = Some(std::time::Instant::now());
    c.sim_at_start = 0.0;
    c.state = StreamState::Running;
    true
}

/// Checks the block's index against the one expected: an overlap is rejected (false), a gap
/// is counted and stepped over.
fn in_sequence(md: &Model, c: &mut Counters, m: &StapesMotion, log: &mut Vec<String>) -> bool {
    let expected = md.expected_index.unwrap_or(m.first_sample_index);
    if m.first_sample_index < expected {
        c.samples_rejected += 1;
        c.gaps_detected += 1;
        log.push(format!("rejected an overlap: index {} < expected {expected}", m.first_sample_index));
        return false;
    }
    if m.first_sample_index > expected {
        c.gaps_detected += 1;
        log.push(format!("gap of {} samples in stream {}", m.first_sample_index - expected, m.stream_id));
    }
    true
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
        for s in 0..chunk.len() {
            let (rl, bm, v) =
                (self.frames.rl_displacement(s), self.frames.bm_displacement(s), self.frames.ohc_potential(s));
            for (i, e) in self.envelope.iter_mut().enumerate() {
                e[0] = e[0].max(rl[i].abs() as f32);
                e[1] = e[1].max(bm[i].abs() as f32);
                e[2] = e[2].max(v[i].abs() as f32);
            }
            self.in_window += 1;
            c.step_index += 1;
            if self.in_window >= self.window_steps {
                out.push(CochleaProfile {
                    header: Header { stamp: Time::from_seconds(c.step_index as f64 * dt), frame_id: String::new() },
                    stream_id: c.stream_id,
                    step_index: c.step_index,
                    reduction: CochleaProfile::PEAK_ABS,
                    window: self.window_steps as f64 * dt,
                    rl_displacement: self.envelope.iter().map(|e| e[0]).collect(),
                    bm_displacement: self.envelope.iter().map(|e| e[1]).collect(),
                    ohc_potential: self.envelope.iter().map(|e| e[2]).collect(),
                });
                self.envelope.iter_mut().for_each(|e| *e = [0.0; 3]);
                self.in_window = 0;
            }
        }
        Ok(())
    }

    /// Offers the chunk's `steps` RL displacements and velocities as one full-rate frame.
    fn offer_frame(&mut self, steps: usize, c: &Counters) {
        let n_seg = self.envelope.len();
        let mut data = Vec::with_capacity(steps * crate::frames::OUTPUTS * n_seg);
        for s in 0..steps {
            data.extend(self.frames.rl_displacement(s).iter().map(|&v| v as f32));
            data.extend(self.frames.rl_velocity(s).iter().map(|&v| v as f32));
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
        if let Some(p) = self.frames_out.as_mut() {
            p.offer(frame);
        }
    }
}

/// Ends the running stream because no `StapesMotion` came for `timeout_s` (its stimulus has
/// gone): the state becomes `ended` and the next block starts from rest. Returns what to log,
/// or `None` if no stream was running.
fn time_out(model: &Mutex<Model>, counters: &Mutex<Counters>, timeout_s: f64) -> Option<String> {
    let (Ok(mut md), Ok(mut c)) = (model.lock(), counters.lock()) else { return None };
    if c.state != StreamState::Running {
        return None;
    }
    md.expected_index = None;
    c.state = StreamState::Ended;
    c.timeouts += 1;
    Some(format!(
        "stream {} ended: no StapesMotion for {timeout_s} s (stream_timeout_s), after {} steps ({:.3} s simulated)",
        c.stream_id,
        c.step_index,
        c.step_index as f64 * md.params.dt_s
    ))
}

/// What happened since the last `/diagnostics` report.
#[derive(Debug, Clone, Copy, Default)]
pub struct Fresh {
    /// Blocks rejected.
    pub rejected: u64,
    /// Gaps or overlaps.
    pub gaps: u64,
    /// Streams ended by `stream_timeout_s`.
    pub timeouts: u64,
}

/// Totals so far that the cochlea's `/diagnostics` reports.
#[derive(Debug, Clone, Copy, Default)]
pub struct Totals {
    /// Streams ended by `stream_timeout_s`.
    pub timeouts: u64,
    /// iceoryx2 frames the publishing thread could not take.
    pub frames_dropped: u64,
    /// Messages DDS refused to take.
    pub publish_failures: u64,
}

/// The cochlea's `/diagnostics` entry: WARN while blocks are being rejected, gaps found or
/// streams timed out (`fresh`: since the last report), else OK; the status figures and the
/// `totals` (`streams_timed_out`, `frames_dropped`, `publish_failures`) as key–value pairs.
pub fn diagnostics(name: &str, st: &CochleaStatus, fresh: Fresh, totals: Totals) -> DiagnosticArray {
    let (level, message) = match fresh {
        Fresh { rejected: 0, gaps: 0, timeouts: 0 } => {
            (DiagnosticStatus::OK, format!("{} at {:.3} s simulated", st.state, st.sim_time))
        }
        Fresh { rejected: 0, gaps: 0, .. } => {
            (DiagnosticStatus::WARN, format!("stream {} ended: no StapesMotion within stream_timeout_s", st.stream_id))
        }
        Fresh { rejected, gaps, .. } => (
            DiagnosticStatus::WARN,
            format!("{rejected} StapesMotion blocks rejected and {gaps} gaps in the last second"),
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
                kv("streams_timed_out", totals.timeouts.to_string()),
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

    #[test]
    fn diagnostics_warn_only_while_input_is_rejected() {
        let st = CochleaStatus { samples_rejected: 3, gaps_detected: 1, state: "running".into(), ..Default::default() };
        let quiet = diagnostics("/ear/cochlea: model", &st, Fresh::default(), Totals::default());
        assert_eq!(quiet.status[0].level, DiagnosticStatus::OK);
        let totals = Totals { frames_dropped: 7, publish_failures: 2, ..Totals::default() };
        let busy = diagnostics("/ear/cochlea: model", &st, Fresh { rejected: 2, gaps: 1, timeouts: 0 }, totals);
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
        let model = Mutex::new(Model::new(params, StapesInput::Velocity).unwrap());
        let counters = Mutex::new(Counters::default());
        assert_eq!(time_out(&model, &counters, 1.0), None, "nothing running");
        let _ = handle(&model, &counters, &block(4, 0, 300));
        let line = time_out(&model, &counters, 1.0).unwrap();
        assert!(line.contains("stream 4 ended") && line.contains("300 steps"), "{line}");
        assert_eq!(counters.lock().unwrap().state, StreamState::Ended);
        assert_eq!(time_out(&model, &counters, 1.0), None, "ended once");
        assert_eq!(counters.lock().unwrap().timeouts, 1);
        let _ = handle(&model, &counters, &block(4, 300, 100));
        let c = counters.lock().unwrap();
        assert_eq!((c.state, c.step_index, c.gaps_detected), (StreamState::Running, 100, 0));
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

    /// Bad blocks are rejected and counted, gaps counted, overlaps refused; the model keeps
    /// stepping on the good ones (no iceoryx2 here: frames off).
    #[test]
    fn blocks_are_checked_counted_and_stepped() {
        let params = CochleaParams { frames: false, segments: 100, ..Default::default() };
        let model = Mutex::new(Model::new(params, StapesInput::Velocity).unwrap());
        let counters = Mutex::new(Counters::default());
        let rejected = |c: &Mutex<Counters>| c.lock().unwrap().samples_rejected;
        let _ = handle(&model, &counters, &block(1, 0, 100));
        assert_eq!(counters.lock().unwrap().step_index, 100);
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
            let (_, log) = handle(&model, &counters, b);
            assert_eq!(log.len(), 1, "{log:?}");
            assert_eq!(rejected(&counters), k as u64 + 1);
            assert_eq!(counters.lock().unwrap().step_index, 100);
        }
        // A gap is counted and stepped over; an overlap is refused.
        let _ = handle(&model, &counters, &block(1, 150, 50));
        assert_eq!(counters.lock().unwrap().gaps_detected, 1);
        assert_eq!(counters.lock().unwrap().step_index, 150);
        let _ = handle(&model, &counters, &block(1, 120, 50));
        assert_eq!(counters.lock().unwrap().gaps_detected, 2);
        assert_eq!(rejected(&counters), 6);
        // Index 0 again (a restarted stimulus reuses stream 1): from rest, not an overlap.
        let (_, log) = handle(&model, &counters, &block(1, 0, 30));
        assert!(log[0].contains("started again"), "{log:?}");
        assert_eq!(counters.lock().unwrap().step_index, 30);
        assert_eq!((rejected(&counters), counters.lock().unwrap().gaps_detected), (6, 2));
        // A profile every 10 ms (1000 steps): none yet; a new stream starts from rest.
        let (profiles, _) = handle(&model, &counters, &block(2, 0, 1000));
        assert_eq!(profiles.len(), 1);
        assert_eq!(profiles[0].stream_id, 2);
        assert_eq!(profiles[0].rl_displacement.len(), 100);
        assert!(profiles[0].rl_displacement.iter().all(|v| v.is_finite()));
    }
}
