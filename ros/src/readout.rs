//! The readout node: the characteristic place of every window from `cochlea/profile`.
//!
//! Each profile carries the largest |xi_r| of every segment over its window; the readout
//! combines `window_s` worth of them (largest value per segment) and locates the peak with
//! [`corti_model::place::locate`]: argmax, log-parabola refinement, Greenwood's frequency at
//! the place. Positions come from `cochlea/geometry` (latched) when it has arrived, else from
//! the segment count over 35 mm. Secondary peaks within `peak_threshold_db` of the largest go
//! in the message's `secondary_*` lists, largest first.
//!
//! The stimulus of each stream comes from `stimulus/stream` (latched): for a tone,
//! `stimulus_frequency` is its frequency; for two tones, the one whose Greenwood place is
//! nearest the peak; for a chirp, its instantaneous frequency at the window's centre; and
//! `place_error` is the peak minus Greenwood's place of it. Otherwise (noise, clicks, sound
//! files, streams from other publishers) both are NaN.
//!
//! Neural drive (`neural_source`) of the three fibre types ([`corti_model::neural::Fibres`]:
//! `rate` high-, `rate_msr` medium-, `rate_lsr` low-spontaneous-rate fibres): from the
//! cochlea's full-rate iceoryx2 frames when they are on this host (`frame_id` = `iceoryx2`),
//! else rebuilt from the profiles' rms RL velocity and displacement
//! ([`corti_model::neural::EnvelopeDrive`], `frame_id` = `cochlea/profile`). With `auto` a
//! stream uses the frames if any of its frames arrives before its third profile, otherwise the
//! profiles for the rest of the stream; `frames` and `profile` force one source.
//!
//! The live cochleagram (`cochleagram`, `sensor_msgs/Image`, [`cochleagram`]): every profile
//! is a column of a scrolling place × time picture, published `cochleagram_rate_hz` times
//! per simulated second, for `rqt_image_view`, RViz and Foxglove.

pub mod cochleagram;

use anyhow::{anyhow, Result};
use futures::StreamExt;
use serde::Deserialize;

use corti_model::greenwood::Greenwood;
use corti_model::neural::{
    EnvelopeDrive, FibreAverage, FibreType, Fibres, NeuralDrive as Drive, ProfileWindow, SpikeTrains,
};
use corti_model::place;
use corti_wire::msg::{
    CharacteristicPlace, CochleaGeometry, CochleaProfile, Header, NeuralDrive, NeuralSpikes, StimulusSpec,
    StimulusStream, Time,
};
use corti_wire::{names, topics};
use ros2_client::Node;

use crate::params::{check, ParamsError};
use crate::Identity;

/// Where the readout's neural drive comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NeuralSource {
    /// The full-rate frames if any arrives before a stream's third profile, else the profiles.
    #[default]
    Auto,
    /// The full-rate iceoryx2 frames only (same host).
    Frames,
    /// The 10 ms profiles only.
    Profile,
}

/// Parameters of the readout node.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReadoutParams {
    /// ROS sim time (accepted).
    pub use_sim_time: bool,
    /// Window of each place estimate, s (≥ one profile; default 0.01).
    pub window_s: f64,
    /// Secondary peaks within this many dB of the largest (≤ 0; default -20).
    pub peak_threshold_db: f64,
    /// Neural-drive channels, evenly spaced in place (1 to 1000; default 100).
    pub neural_channels: usize,
    /// `neural_drive` frames per second of simulated time (1 to 10 000; default 1000).
    pub frame_rate_hz: f64,
    /// Read the cochlea's full-rate iceoryx2 frames when they are on this host (default true).
    pub use_frames: bool,
    /// Where the neural drive comes from: `auto` (frames if they arrive, else profiles),
    /// `frames` or `profile`.
    pub neural_source: NeuralSource,
    /// Spike trains on `neural_spikes`: fibres per channel and fibre type (0 to 100; default
    /// 0, none).
    pub spike_fibres: usize,
    /// Seed of the spike trains (the same seed and input give the same spikes; default 1).
    pub spike_seed: u64,
    /// `cochleagram` pictures per simulated second (0: none; up to 100; default 20).
    pub cochleagram_rate_hz: f64,
    /// Simulated seconds across a `cochleagram` picture (0.1 to 60; default 3).
    pub cochleagram_span_s: f64,
    /// dB below a picture's largest value that it draws (10 to 120; default 60).
    pub cochleagram_range_db: f64,
    /// Rows (place) of a picture, at most the segments (8 to 4096; default 350).
    pub cochleagram_rows: usize,
    /// Pixel format: `rgb8` (viridis, default) or `mono16`.
    pub cochleagram_encoding: cochleagram::Encoding,
}

impl Default for ReadoutParams {
    fn default() -> Self {
        Self {
            use_sim_time: false,
            window_s: 0.01,
            peak_threshold_db: -20.0,
            neural_channels: 100,
            frame_rate_hz: 1000.0,
            use_frames: true,
            neural_source: NeuralSource::Auto,
            spike_fibres: 0,
            spike_seed: 1,
            cochleagram_rate_hz: 20.0,
            cochleagram_span_s: 3.0,
            cochleagram_range_db: 60.0,
            cochleagram_rows: 350,
            cochleagram_encoding: cochleagram::Encoding::Rgb8,
        }
    }
}

impl ReadoutParams {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), ParamsError> {
        check("window_s", self.window_s, (0.001..=10.0).contains(&self.window_s), "in 0.001..=10 s")?;
        check(
            "peak_threshold_db",
            self.peak_threshold_db,
            (-120.0..=0.0).contains(&self.peak_threshold_db),
            "in -120..=0 dB",
        )?;
        check("neural_channels", self.neural_channels, (1..=1000).contains(&self.neural_channels), "in 1..=1000")?;
        check("spike_fibres", self.spike_fibres, self.spike_fibres <= 100, "in 0..=100")?;
        check(
            "frame_rate_hz",
            self.frame_rate_hz,
            self.frame_rate_hz >= 1.0 && self.frame_rate_hz <= 10_000.0,
            "in 1..=10000 Hz",
        )?;
        let rate = self.cochleagram_rate_hz;
        check("cochleagram_rate_hz", rate, rate == 0.0 || (0.1..=100.0).contains(&rate), "0 (off) or in 0.1..=100 Hz")?;
        let span = self.cochleagram_span_s;
        check("cochleagram_span_s", span, (0.1..=60.0).contains(&span), "in 0.1..=60 s")?;
        let range = self.cochleagram_range_db;
        check("cochleagram_range_db", range, (10.0..=120.0).contains(&range), "in 10..=120 dB")?;
        check("cochleagram_rows", self.cochleagram_rows, (8..=4096).contains(&self.cochleagram_rows), "in 8..=4096")?;
        Ok(())
    }

    /// The live cochleagram's settings.
    pub fn cochleagram(&self) -> cochleagram::Settings {
        cochleagram::Settings {
            rate_hz: self.cochleagram_rate_hz,
            span_s: self.cochleagram_span_s,
            range_db: self.cochleagram_range_db,
            rows: self.cochleagram_rows,
            encoding: self.cochleagram_encoding,
        }
    }
}

/// The readout's state and its answer to each event, without DDS: the event loop of [`run`]
/// hands it what arrives and publishes what it returns.
pub struct Readout {
    params: ReadoutParams,
    /// Segment positions from `cochlea/geometry`, m (None: evenly spaced over the length).
    positions: Option<Vec<f64>>,
    greenwood: Greenwood,
    /// The largest |xi_r| per segment over the current window, m.
    window_max: Vec<f64>,
    /// Simulated time the current window covers, s.
    covered_s: f64,
    stream_id: u32,
    /// The StimulusSpec of the last few streams.
    specs: std::collections::VecDeque<(u32, StimulusSpec)>,
    neural: Option<Neural>,
    fallback: Fallback,
    /// Non-finite inputs to the neural drive: the count, and the streams already said.
    nonfinite: NonFinite,
    /// Per segment, dB of inner-hair-cell loss from `cochlea/geometry` (empty: none).
    ihc_loss_db: Vec<f64>,
    /// The scrolling picture of `cochleagram`.
    picture: cochleagram::LiveCochleagram,
}

/// Frames (steps) and profiles whose values for the neural drive were not finite: the
/// channels there hold their state; each stream's first one is said with its index.
#[derive(Debug, Default)]
struct NonFinite {
    count: u64,
    said: Option<u64>,
    log: Vec<String>,
}

impl NonFinite {
    /// Counts one input of stream `stream` whose value `index` (a segment) is not finite.
    fn found(&mut self, stream: u64, what: &str, index: usize) {
        self.count += 1;
        if self.said != Some(stream) {
            self.said = Some(stream);
            self.log.push(format!(
                "non-finite {what} at segment {index} in stream {stream}: the neural channels there hold their state (counted in nonfinite_inputs; said once per stream)"
            ));
        }
    }
}

/// The first non-finite value of `values`, if any.
fn first_non_finite(values: &[f32]) -> Option<usize> {
    values.iter().position(|v| !v.is_finite())
}

/// What one profile produced.
#[derive(Debug, Default)]
pub struct ProfileOutput {
    /// Neural-drive frames rebuilt from the profiles (when they drive this stream).
    pub drives: Vec<NeuralFrame>,
    /// The place of the window this profile completed, if it completed one.
    pub place: Option<CharacteristicPlace>,
    /// The live cochleagram, when a picture is due.
    pub image: Option<corti_wire::diagnostics::Image>,
}

impl Readout {
    /// A readout with `params`; `have_frames` says whether a frame subscriber runs.
    pub fn new(params: ReadoutParams, have_frames: bool) -> Self {
        let params_picture = params.cochleagram();
        let fallback = Fallback::new(
            params.neural_source == NeuralSource::Profile
                || (params.neural_source == NeuralSource::Auto && !have_frames),
            params.neural_source != NeuralSource::Frames,
        );
        Self {
            params,
            positions: None,
            greenwood: Greenwood::HUMAN,
            window_max: Vec::new(),
            covered_s: 0.0,
            stream_id: 0,
            specs: std::collections::VecDeque::new(),
            neural: None,
            fallback,
            nonfinite: NonFinite::default(),
            ihc_loss_db: Vec::new(),
            picture: cochleagram::LiveCochleagram::new(params_picture),
        }
    }

    /// Segment positions for `n` segments, m.
    fn positions(&self, n: usize) -> Vec<f64> {
        match &self.positions {
            Some(x) if x.len() == n => x.clone(),
            _ => (0..n).map(|i| (i as f64 + 0.5) * self.greenwood.length_m / n as f64).collect(),
        }
    }

    /// A full-rate frame: the neural-drive frames it completes (none when the profiles drive
    /// its stream).
    pub fn on_frame(&mut self, frame: &crate::frames::Frame) -> Vec<NeuralFrame> {
        self.fallback.frames_seen(frame.stream_id);
        if self.fallback.owns(frame.stream_id) {
            return Vec::new();
        }
        let x = self.positions(frame.segments);
        let (params, greenwood) = (&self.params, &self.greenwood);
        let ihc = &self.ihc_loss_db;
        let n = self.neural.get_or_insert_with(|| Neural::new(params, frame.segments, frame.dt_ns, &x, greenwood, ihc));
        n.process(frame, params, &x, greenwood, &mut self.nonfinite)
    }

    /// Inputs of the neural drive so far that held a non-finite value (frame steps and
    /// profiles).
    pub fn nonfinite_inputs(&self) -> u64 {
        self.nonfinite.count
    }

    /// What to say since the last call (the first non-finite input of each stream).
    pub fn take_log(&mut self) -> Vec<String> {
        std::mem::take(&mut self.nonfinite.log)
    }

    /// A stream announced on `stimulus/stream`: its stimulus, for `stimulus_frequency`.
    pub fn on_stream(&mut self, s: StimulusStream) {
        self.specs.retain(|(id, _)| *id != s.stream_id);
        self.specs.push_back((s.stream_id, s.stimulus));
        if self.specs.len() > 16 {
            self.specs.pop_front();
        }
    }

    /// The cochlea's geometry (latched); an inconsistent one is ignored. Its IHC loss (one
    /// value per segment, each finite in 0..=200 dB; otherwise none) attenuates the neural
    /// drive of each channel from the next frame or profile on.
    pub fn on_geometry(&mut self, g: &CochleaGeometry) {
        if g.position.len() == g.n_segments as usize && g.length > 0.0 && g.length.is_finite() {
            self.positions = Some(g.position.iter().map(|&x| f64::from(x)).collect());
            self.greenwood.length_m = g.length;
            let valid = g.ihc_loss_db.len() == g.position.len()
                && g.ihc_loss_db.iter().all(|d| d.is_finite() && (0.0..=200.0).contains(d));
            let ihc: Vec<f64> = if valid { g.ihc_loss_db.iter().map(|&d| f64::from(d)).collect() } else { Vec::new() };
            if ihc != self.ihc_loss_db {
                self.ihc_loss_db = ihc.clone();
                self.neural = None;
                self.fallback.ihc_loss_db = ihc;
                self.fallback.drive = None;
            }
        }
    }

    /// The IHC loss the neural drive applies per segment, dB (empty: none).
    pub fn ihc_loss_db(&self) -> &[f64] {
        &self.ihc_loss_db
    }

    /// One profile. `window_s` and `threshold_db` are the live parameter values (`ros2 param
    /// set` takes effect at the next window). A malformed profile (fewer than 3 segments, a
    /// window that is not positive) yields nothing.
    pub fn on_profile(&mut self, p: &CochleaProfile, window_s: f64, threshold_db: f64) -> ProfileOutput {
        let n = p.rl_displacement.len();
        if n < 3 || p.window.is_nan() || p.window <= 0.0 {
            return ProfileOutput::default();
        }
        if p.stream_id != self.stream_id || self.window_max.len() != n {
            self.stream_id = p.stream_id;
            self.window_max = vec![0.0; n];
            self.covered_s = 0.0;
        }
        let x = self.positions(n);
        for (what, values) in [
            ("RL velocity rms", &p.rl_velocity_rms),
            ("RL displacement rms", &p.rl_displacement_rms),
            ("RL displacement peak", &p.rl_displacement),
        ] {
            if let Some(i) = first_non_finite(values) {
                self.nonfinite.found(u64::from(p.stream_id), what, i);
                break;
            }
        }
        let drives = self.fallback.profile(p, &self.params, &x, &self.greenwood);
        let image = self.picture.push(&p.rl_displacement, p.window, p.header.stamp);
        for (a, &v) in self.window_max.iter_mut().zip(&p.rl_displacement) {
            *a = a.max(f64::from(v).abs());
        }
        self.covered_s += p.window;
        if self.covered_s + 1e-12 < window_s {
            return ProfileOutput { drives, place: None, image };
        }
        let place = place::locate(&self.window_max, &x, threshold_db).map(|found| {
            let centre_s = p.header.stamp.seconds() - 0.5 * self.covered_s;
            let stim_f = self
                .specs
                .iter()
                .find(|(id, _)| *id == self.stream_id)
                .and_then(|(_, spec)| stimulus_frequency(spec, centre_s, found.peak.place_m, &self.greenwood));
            let (stimulus_frequency, place_error) = match stim_f {
                // A stimulus above the base's CF has no Greenwood place: no error either.
                Some(f) => (
                    f as f32,
                    self.greenwood.place_on_cochlea_m(f).map_or(f32::NAN, |gw| (found.peak.place_m - gw) as f32),
                ),
                None => (f32::NAN, f32::NAN),
            };
            CharacteristicPlace {
                header: p.header.clone(),
                stream_id: self.stream_id,
                window: self.covered_s,
                peak_index: found.peak.index as u32,
                peak_position: found.peak.place_m as f32,
                peak_value: found.peak.value as f32,
                characteristic_frequency: found.peak.characteristic_frequency_hz(&self.greenwood) as f32,
                stimulus_frequency,
                place_error,
                secondary_position: found.secondary.iter().map(|s| s.place_m as f32).collect(),
                secondary_value: found.secondary.iter().map(|s| s.value as f32).collect(),
                secondary_frequency: found
                    .secondary
                    .iter()
                    .map(|s| s.characteristic_frequency_hz(&self.greenwood) as f32)
                    .collect(),
            }
        });
        self.window_max.iter_mut().for_each(|a| *a = 0.0);
        self.covered_s = 0.0;
        ProfileOutput { drives, place, image }
    }
}

/// Publishes `msg`, counting it under `sent` or, when DDS refuses it, under
/// `publish_failures` (reported in `/diagnostics`) with a line on stderr.
async fn publish<T: serde::Serialize + std::fmt::Debug>(
    publisher: &ros2_client::Publisher<T>,
    msg: T,
    counters: &crate::Counters,
    sent: &str,
) {
    match publisher.async_publish(msg).await {
        Ok(()) => counters.add(sent, 1),
        Err(e) => {
            counters.add("publish_failures", 1);
            eprintln!("readout: publishing failed ({sent}): {e:?}");
        }
    }
}

/// Publishes one frame period's drive and, if drawn, its spikes.
async fn publish_frame(
    drive_pub: &ros2_client::Publisher<NeuralDrive>,
    spikes_pub: Option<&ros2_client::Publisher<NeuralSpikes>>,
    frame: NeuralFrame,
    counters: &crate::Counters,
) {
    publish(drive_pub, frame.drive, counters, "neural_frames_published").await;
    if let (Some(p), Some(s)) = (spikes_pub, frame.spikes) {
        counters.add("spikes_published", s.channel.len() as u64);
        publish(p, s, counters, "spike_frames_published").await;
    }
}

/// Runs the node until `shutdown` fires.
pub async fn run(
    mut node: Node,
    id: Identity,
    params: ReadoutParams,
    mut shutdown: tokio::sync::watch::Receiver<bool>,
) -> Result<()> {
    params.validate()?;
    let profiles = crate::subscription(&mut node, &id, topics::COCHLEA_PROFILE)?;
    let geometry = crate::subscription(&mut node, &id, topics::COCHLEA_GEOMETRY)?;
    let streams = crate::subscription(&mut node, &id, topics::STIMULUS_STREAM)?;
    let place_pub = crate::publisher(&mut node, &id, topics::CHARACTERISTIC_PLACE)?;
    let image_pub = crate::publisher(&mut node, &id, topics::COCHLEAGRAM)?;
    let drive_pub = crate::publisher(&mut node, &id, topics::NEURAL_DRIVE)?;
    let spikes_pub =
        if params.spike_fibres > 0 { Some(crate::publisher(&mut node, &id, topics::NEURAL_SPIKES)?) } else { None };
    let spinner = node.spinner().map_err(|e| anyhow!("{e:?}"))?;
    tokio::spawn(spinner.spin());
    let mut frames = frame_subscriber(&params, &id.namespace);
    let counters = crate::Counters::default();
    for key in [
        "places_published",
        "neural_frames_published",
        "spike_frames_published",
        "spikes_published",
        "frames_lost",
        "nonfinite_inputs",
        "publish_failures",
    ] {
        counters.set(key, 0);
    }
    let warn_on = &["frames_lost", "nonfinite_inputs", "publish_failures"];
    let diagnostics = crate::spawn_diagnostics(&mut node, &id, "readout", counters.clone(), warn_on, shutdown.clone())?;
    let mut readout = Readout::new(params.clone(), frames.is_some());
    let mut profile_stream = Box::pin(profiles.async_stream());
    let mut geometry_stream = Box::pin(geometry.async_stream());
    let mut stream_specs = Box::pin(streams.async_stream());
    loop {
        tokio::select! {
            _ = shutdown.changed() => break,
            frame = async {
                match frames.as_mut() {
                    Some(f) => f.rx.recv().await,
                    None => std::future::pending().await,
                }
            }, if frames.is_some() => {
                let Some(frame) = frame else { frames = None; continue };
                if let Some(f) = frames.as_ref() {
                    counters.set("frames_lost", f.lost.load(std::sync::atomic::Ordering::Relaxed));
                }
                for out in readout.on_frame(&frame) {
                    publish_frame(&drive_pub, spikes_pub.as_ref(), out, &counters).await;
                }
                counters.set("nonfinite_inputs", readout.nonfinite_inputs());
                for line in readout.take_log() {
                    say!(node, Warn, "readout", "{line}");
                }
            }
            s = stream_specs.next() => {
                if let Some(Ok((s, _))) = s {
                    readout.on_stream(s);
                }
            }
            g = geometry_stream.next() => {
                if let Some(Ok((g, _))) = g {
                    readout.on_geometry(&g);
                }
            }
            p = profile_stream.next() => {
                let Some(Ok((p, _))) = p else { continue };
                let window_s = live(&node, "window_s", params.window_s);
                let threshold_db = live(&node, "peak_threshold_db", params.peak_threshold_db);
                let out = readout.on_profile(&p, window_s, threshold_db);
                for frame in out.drives {
                    publish_frame(&drive_pub, spikes_pub.as_ref(), frame, &counters).await;
                }
                counters.set("nonfinite_inputs", readout.nonfinite_inputs());
                for line in readout.take_log() {
                    say!(node, Warn, "readout", "{line}");
                }
                if let Some(msg) = out.place {
                    publish(&place_pub, msg, &counters, "places_published").await;
                }
                if let Some(msg) = out.image {
                    publish(&image_pub, msg, &counters, "cochleagrams_published").await;
                }
            }
        }
    }
    diagnostics.abort();
    Ok(())
}

/// The cochlea's full-rate frames, if it publishes them on this host and the parameters ask
/// for them.
fn frame_subscriber(params: &ReadoutParams, namespace: &str) -> Option<crate::frames::FrameSubscriber> {
    if !params.use_frames || params.neural_source == NeuralSource::Profile {
        return None;
    }
    match crate::frames::FrameSubscriber::start(namespace) {
        Ok(f) => Some(f),
        Err(e) => {
            eprintln!("readout: no full-rate frames, so no neural drive: {}", crate::explain(&e));
            None
        }
    }
}

/// The current value of a numeric parameter (set at start or by `ros2 param set`).
fn live(node: &Node, name: &str, fallback: f64) -> f64 {
    match node.get_parameter(name) {
        Some(ros2_client::ParameterValue::Double(v)) => v,
        Some(ros2_client::ParameterValue::Integer(i)) => i as f64,
        _ => fallback,
    }
}

/// What one `neural_drive` frame period produced: the drive and, with `spike_fibres` > 0,
/// its spikes.
#[derive(Debug)]
pub struct NeuralFrame {
    /// The mean rates of the three fibre types.
    pub drive: NeuralDrive,
    /// The spikes of the same period.
    pub spikes: Option<NeuralSpikes>,
}

/// The averaging of the three types' rates over a frame period, and their spike trains.
struct Framer {
    average: FibreAverage,
    spikes: Option<Spiking>,
    frame_steps: usize,
    dt: f64,
}

/// `spike_fibres` fibres per channel and type, and the spikes of the current frame.
struct Spiking {
    trains: [SpikeTrains; 3],
    fibres: u16,
    in_frame: usize,
    channel: Vec<u16>,
    fibre_type: Vec<u8>,
    fibre: Vec<u16>,
    time: Vec<f32>,
}

impl Framer {
    fn new(params: &ReadoutParams, channels: usize, frame_steps: usize, dt: f64) -> Self {
        let spikes = if params.spike_fibres == 0 {
            None
        } else {
            // Each type's trains from a seed of their own.
            let train = |k: usize| {
                let seed = params.spike_seed.wrapping_mul(3).wrapping_add(k as u64);
                SpikeTrains::new(&FibreType::ALL[k].params(), channels, params.spike_fibres, dt, seed)
            };
            match (train(0), train(1), train(2)) {
                (Ok(h), Ok(m), Ok(l)) => Some(Spiking {
                    trains: [h, m, l],
                    fibres: params.spike_fibres as u16,
                    in_frame: 0,
                    channel: Vec::new(),
                    fibre_type: Vec::new(),
                    fibre: Vec::new(),
                    time: Vec::new(),
                }),
                (Err(e), ..) | (_, Err(e), _) | (.., Err(e)) => {
                    eprintln!("readout: no spike trains: {e}");
                    None
                }
            }
        };
        Self { average: FibreAverage::new(channels, frame_steps), spikes, frame_steps, dt }
    }

    /// A new stream: an empty frame, and every fibre's train started again.
    fn reset(&mut self, channels: usize) {
        self.average = FibreAverage::new(channels, self.frame_steps);
        if let Some(s) = self.spikes.as_mut() {
            s.trains.iter_mut().for_each(SpikeTrains::reset);
            s.in_frame = 0;
            s.channel.clear();
            s.fibre_type.clear();
            s.fibre.clear();
            s.time.clear();
        }
    }

    /// One step's rates; at the end of a frame period (whose last step ends at `end_s`), the
    /// frame's messages.
    fn push(
        &mut self,
        rates: [&[f64]; 3],
        end_s: f64,
        frame_id: &str,
        stream_id: u32,
        cf: &[f32],
    ) -> Option<NeuralFrame> {
        if let Some(s) = self.spikes.as_mut() {
            let t = ((s.in_frame + 1) as f64 * self.dt) as f32;
            for (k, train) in s.trains.iter_mut().enumerate() {
                let (channel, fibre_type, fibre, time) = (&mut s.channel, &mut s.fibre_type, &mut s.fibre, &mut s.time);
                train.step(rates[k], |c, f| {
                    channel.push(c as u16);
                    fibre_type.push(k as u8);
                    fibre.push(f as u16);
                    time.push(t);
                });
            }
            s.in_frame += 1;
        }
        let mean = self.average.push(rates)?;
        let frame_period = self.frame_steps as f64 * self.dt;
        let header = Header { stamp: Time::from_seconds(end_s), frame_id: frame_id.into() };
        let spikes = self.spikes.as_mut().map(|s| {
            s.in_frame = 0;
            NeuralSpikes {
                header: header.clone(),
                stream_id,
                frame_period,
                fibres_per_type: s.fibres,
                characteristic_frequency: cf.to_vec(),
                channel: std::mem::take(&mut s.channel),
                fibre_type: std::mem::take(&mut s.fibre_type),
                fibre: std::mem::take(&mut s.fibre),
                time: std::mem::take(&mut s.time),
            }
        });
        let [hsr, msr, lsr] = mean.map(|r| r.iter().map(|&v| v as f32).collect());
        let drive = NeuralDrive {
            header,
            stream_id,
            frame_period,
            characteristic_frequency: cf.to_vec(),
            rate: hsr,
            rate_msr: msr,
            rate_lsr: lsr,
        };
        Some(NeuralFrame { drive, spikes })
    }
}

/// The neural drive of the frames of one stream at a time.
struct Neural {
    drive: Option<Fibres>,
    framer: Framer,
    stream: u64,
    dt_ns: u64,
    velocity: Vec<f64>,
    cf: Vec<f32>,
    step: u64,
    /// Per segment, dB of IHC loss (empty: none).
    ihc_loss_db: Vec<f64>,
}

impl Neural {
    fn new(p: &ReadoutParams, segments: usize, dt_ns: u64, x: &[f64], gw: &Greenwood, ihc_loss_db: &[f64]) -> Self {
        let channels = Drive::evenly_spaced(segments, p.neural_channels);
        let dt = dt_ns as f64 * 1e-9;
        let frame_steps = ((1.0 / (p.frame_rate_hz * dt)).round() as usize).max(1);
        let cf = channels.iter().map(|&c| gw.frequency_hz(x.get(c).copied().unwrap_or(0.0)) as f32).collect();
        let mut drive = Fibres::new(channels.clone(), dt).ok();
        if let (Some(d), Some(gains)) = (drive.as_mut(), ihc_gains(&channels, ihc_loss_db)) {
            // The gains are in 0..=1 by construction.
            d.set_input_gains(&gains).ok();
        }
        Self {
            drive,
            framer: Framer::new(p, channels.len(), frame_steps, dt),
            stream: u64::MAX,
            dt_ns,
            velocity: vec![0.0; segments],
            cf,
            step: 0,
            ihc_loss_db: ihc_loss_db.to_vec(),
        }
    }

    /// Steps the IHC and synapse over a frame; returns the completed `neural_drive` frames.
    fn process(
        &mut self,
        f: &crate::frames::Frame,
        p: &ReadoutParams,
        x: &[f64],
        gw: &Greenwood,
        nonfinite: &mut NonFinite,
    ) -> Vec<NeuralFrame> {
        if f.dt_ns != self.dt_ns || f.segments != self.velocity.len() {
            let ihc = std::mem::take(&mut self.ihc_loss_db);
            *self = Self::new(p, f.segments, f.dt_ns, x, gw, &ihc);
        }
        let Some(drive) = self.drive.as_mut() else { return Vec::new() };
        if f.stream_id != self.stream {
            self.stream = f.stream_id;
            drive.reset();
            self.framer.reset(drive.channels().len());
        }
        let dt = self.dt_ns as f64 * 1e-9;
        let n = f.segments;
        let mut out = Vec::new();
        for s in 0..f.steps {
            let base = (s * crate::frames::OUTPUTS + 1) * n;
            let Some(u) = f.data.get(base..base + n) else { break };
            for (v, &w) in self.velocity.iter_mut().zip(u) {
                *v = f64::from(w);
            }
            if let Some(i) = first_non_finite(u) {
                nonfinite.found(f.stream_id, "RL velocity in a frame", i);
            }
            self.step = f.first_step + s as u64;
            let rates = drive.step(&self.velocity);
            let end_s = (self.step + 1) as f64 * dt;
            out.extend(self.framer.push(rates, end_s, names::NEURAL_FROM_FRAMES, f.stream_id as u32, &self.cf));
        }
        out
    }
}

/// Each channel's factor on its IHC drive, `10^(-dB/20)` of the IHC loss at its segment;
/// `None` without a loss for these segments.
fn ihc_gains(channels: &[usize], ihc_loss_db: &[f64]) -> Option<Vec<f64>> {
    if ihc_loss_db.is_empty() {
        return None;
    }
    channels.iter().map(|&c| ihc_loss_db.get(c).map(|d| 10f64.powf(-d / 20.0))).collect()
}

/// How many profiles of a stream `auto` waits for frames before it uses the profiles.
const PROFILES_BEFORE_FALLBACK: usize = 3;

/// The neural drive from `cochlea/profile`, for streams whose frames do not arrive.
struct Fallback {
    /// Use profiles for every stream (`profile`, or `auto` without a frame subscriber).
    always: bool,
    /// Profiles may be used at all (not `frames`).
    allowed: bool,
    /// The stream the profiles drive, once decided.
    owned: Option<u32>,
    /// The last stream that frames arrived for.
    frames_stream: Option<u64>,
    /// Profiles of an undecided stream.
    pending: Vec<CochleaProfile>,
    /// Stream and step index of the last profile.
    last: Option<(u32, u64)>,
    drive: Option<(EnvelopeDrive, f64)>,
    framer: Option<Framer>,
    /// Per segment, dB of IHC loss (empty: none).
    ihc_loss_db: Vec<f64>,
}

impl Fallback {
    fn new(always: bool, allowed: bool) -> Self {
        Self {
            always,
            allowed,
            owned: None,
            frames_stream: None,
            pending: Vec::new(),
            last: None,
            drive: None,
            framer: None,
            ihc_loss_db: Vec::new(),
        }
    }

    /// Frames arrived for `stream`. Under `auto` they take the stream back from the profiles
    /// even after the fallback decided (a restarted readout's shared-memory subscriber can
    /// connect after its first profiles have arrived).
    fn frames_seen(&mut self, stream: u64) {
        self.frames_stream = Some(stream);
        if !self.always && self.owns(stream) {
            self.owned = None;
            self.pending.clear();
        }
    }

    /// Whether the profiles drive `stream` (so its frames are ignored).
    fn owns(&self, stream: u64) -> bool {
        self.owned.map(u64::from) == Some(stream)
    }

    /// Takes one profile; returns the completed `neural_drive` frames.
    fn profile(&mut self, p: &CochleaProfile, params: &ReadoutParams, x: &[f64], gw: &Greenwood) -> Vec<NeuralFrame> {
        if !self.allowed {
            return Vec::new();
        }
        if self.owned != Some(p.stream_id) {
            let has_frames = self.frames_stream == Some(u64::from(p.stream_id));
            if !self.always && has_frames {
                self.pending.clear();
                return Vec::new();
            }
            if self.pending.first().is_some_and(|q| q.stream_id != p.stream_id) {
                self.pending.clear();
            }
            self.pending.push(p.clone());
            if !self.always && self.pending.len() < PROFILES_BEFORE_FALLBACK {
                return Vec::new();
            }
            self.owned = Some(p.stream_id);
            self.last = None;
            if let Some((d, _)) = self.drive.as_mut() {
                d.reset();
                if let Some(f) = self.framer.as_mut() {
                    f.reset(d.channels().len());
                }
            }
            let pending = std::mem::take(&mut self.pending);
            return pending.iter().flat_map(|q| self.step(q, params, x, gw)).collect();
        }
        self.step(p, params, x, gw)
    }

    fn step(&mut self, p: &CochleaProfile, params: &ReadoutParams, x: &[f64], gw: &Greenwood) -> Vec<NeuralFrame> {
        // Steps since the previous profile of the stream (from its start for the first one).
        let steps = match self.last {
            Some((s, i)) if s == p.stream_id && p.step_index > i => p.step_index - i,
            _ => p.step_index,
        };
        self.last = Some((p.stream_id, p.step_index));
        let dt = p.window / steps as f64;
        if steps == 0 || !(1e-7..=1e-4).contains(&dt) || x.len() != p.rl_displacement.len() {
            return Vec::new();
        }
        let rebuild = match &self.drive {
            Some((d, old_dt)) => (old_dt / dt - 1.0).abs() > 1e-6 || d.segments() != x.len(),
            None => true,
        };
        if rebuild {
            let channels = Drive::evenly_spaced(x.len(), params.neural_channels);
            let gains = ihc_gains(&channels, &self.ihc_loss_db);
            match EnvelopeDrive::new(channels, x, *gw, dt) {
                Ok(mut d) => {
                    if let Some(g) = gains {
                        d.set_input_gains(&g).ok();
                    }
                    self.drive = Some((d, dt));
                }
                Err(e) => {
                    eprintln!("readout: no neural drive from profiles: {e}");
                    return Vec::new();
                }
            }
            let frame_steps = ((1.0 / (params.frame_rate_hz * dt)).round() as usize).max(1);
            self.framer = Some(Framer::new(params, params.neural_channels.min(x.len()), frame_steps, dt));
        }
        let (Some((drive, _)), Some(framer)) = (self.drive.as_mut(), self.framer.as_mut()) else { return Vec::new() };
        let cf: Vec<f32> = drive.channels().iter().map(|&c| gw.frequency_hz(x[c]) as f32).collect();
        let first = p.step_index - steps;
        let mut out = Vec::new();
        let mut k = 0u64;
        let window = ProfileWindow {
            rl_peak_m: &p.rl_displacement,
            rl_velocity_rms_m_per_s: &p.rl_velocity_rms,
            rl_displacement_rms_m: &p.rl_displacement_rms,
            steps: steps as usize,
        };
        drive.push_profile(&window, |rates| {
            k += 1;
            out.extend(framer.push(rates, (first + k) as f64 * dt, names::NEURAL_FROM_PROFILE, p.stream_id, &cf));
        });
        out
    }
}

/// The frequency a stimulus puts at its place in the window centred at `t_s` (simulated time
/// of the stream): a tone's frequency; of two tones the one whose Greenwood place is nearest
/// the peak at `peak_m`; a chirp's instantaneous frequency
/// `f(τ) = f0 (f1/f0)^(τ/T)` at `τ = t - delay`; None for anything else or outside a chirp.
pub fn stimulus_frequency(spec: &StimulusSpec, t_s: f64, peak_m: f64, gw: &Greenwood) -> Option<f64> {
    let ok = |f: f64| (f.is_finite() && f > 0.0).then_some(f);
    match spec.kind {
        StimulusSpec::TONE => ok(spec.frequency),
        StimulusSpec::TWO_TONE => {
            let (a, b) = (ok(spec.frequency)?, ok(spec.frequency2)?);
            Some(if (gw.place_m(a) - peak_m).abs() <= (gw.place_m(b) - peak_m).abs() { a } else { b })
        }
        StimulusSpec::CHIRP => {
            let (f0, f1) = (ok(spec.frequency)?, ok(spec.frequency2)?);
            let tau = t_s - spec.delay;
            (spec.duration > 0.0 && (0.0..=spec.duration).contains(&tau))
                .then(|| f0 * (f1 / f0).powf(tau / spec.duration))
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Profile `k` (10 ms windows) of stream 3 with `n` segments, every segment driven at the
    /// rms RL velocity `u` (m/s) of a 1 kHz carrier.
    fn driven_profile(k: u64, u: f32, n: usize) -> CochleaProfile {
        CochleaProfile {
            header: Header { stamp: Time::from_seconds(0.01 * k as f64), frame_id: String::new() },
            stream_id: 3,
            step_index: 1000 * k,
            window: 0.01,
            rl_displacement: vec![1e-9; n],
            rl_velocity_rms: vec![u; n],
            rl_displacement_rms: vec![u / (2.0 * std::f32::consts::PI * 1000.0); n],
            ..Default::default()
        }
    }

    /// The fallback's frames carry the three fibre types on every channel: spontaneous rates
    /// in silence (HSR > MSR > LSR), and a channel driven by the rms velocity of a profile
    /// above its spontaneous rate in every type.
    #[test]
    fn profiles_drive_three_fibre_types() {
        let mut r = Readout::new(ReadoutParams { neural_source: NeuralSource::Profile, ..Default::default() }, false);
        let n = 700;
        let profile = |k: u64, u: f32| driven_profile(k, u, n);
        let mut quiet = Vec::new();
        let mut loud = Vec::new();
        for k in 1..=20 {
            quiet.extend(r.on_profile(&profile(k, 0.0), 0.01, -20.0).drives);
        }
        for k in 21..=40 {
            loud.extend(r.on_profile(&profile(k, 3e-4), 0.01, -20.0).drives);
        }
        let (q, l) =
            (&quiet.last().expect("frames in silence").drive, &loud.last().expect("frames of the drive").drive);
        for m in [q, l] {
            assert_eq!(m.header.frame_id, names::NEURAL_FROM_PROFILE);
            for rates in [&m.rate, &m.rate_msr, &m.rate_lsr] {
                assert_eq!(rates.len(), 100);
                assert!(rates.iter().all(|v| v.is_finite() && *v >= 0.0));
            }
        }
        assert!(q.rate[50] > 40.0 && q.rate_msr[50] > 0.5 && q.rate_msr[50] < 18.0 && q.rate_lsr[50] < 0.5, "{q:?}");
        for (quiet, loud) in [(&q.rate, &l.rate), (&q.rate_msr, &l.rate_msr), (&q.rate_lsr, &l.rate_lsr)] {
            assert!(loud[50] > quiet[50] + 10.0, "{} -> {}", quiet[50], loud[50]);
        }
        assert_eq!(r.nonfinite_inputs(), 0);
        // A NaN in a profile is counted and said once with its segment, and the drive goes on.
        let mut bad = profile(41, 3e-4);
        bad.rl_velocity_rms[123] = f32::NAN;
        let out = r.on_profile(&bad, 0.01, -20.0).drives;
        assert!(!out.is_empty() && out.iter().all(|f| f.drive.rate.iter().all(|v| v.is_finite())));
        r.on_profile(&CochleaProfile { step_index: 42_000, ..bad }, 0.01, -20.0);
        assert_eq!(r.nonfinite_inputs(), 2);
        let said = r.take_log();
        assert_eq!(said.len(), 1, "{said:?}");
        assert!(said[0].contains("segment 123") && said[0].contains("stream 3"), "{said:?}");
    }

    /// The IHC loss of `cochlea/geometry` (20 dB on every segment) lowers the profile-driven
    /// rates of a driven channel to those of a drive 20 dB weaker; a geometry whose loss is
    /// malformed (a NaN, a negative value, the wrong length) is taken as no loss.
    #[test]
    fn the_geometry_s_ihc_loss_attenuates_the_neural_drive() {
        let n = 700;
        let geometry = |ihc: Vec<f32>| CochleaGeometry {
            n_segments: n as u32,
            length: 0.035,
            position: (0..n).map(|i| (i as f32 + 0.5) * 0.035 / n as f32).collect(),
            ihc_loss_db: ihc,
            ..Default::default()
        };
        let profile = |k: u64, u: f32| driven_profile(k, u, n);
        let last_rate = |ihc: Vec<f32>, u: f32| {
            let mut r =
                Readout::new(ReadoutParams { neural_source: NeuralSource::Profile, ..Default::default() }, false);
            r.on_geometry(&geometry(ihc));
            let mut out = Vec::new();
            for k in 1..=20 {
                out.extend(r.on_profile(&profile(k, u), 0.01, -20.0).drives);
            }
            (out.last().expect("frames").drive.rate[50], r.ihc_loss_db().len())
        };
        let (normal, none) = last_rate(Vec::new(), 1e-5);
        let (impaired, held) = last_rate(vec![20.0; n], 1e-4);
        assert_eq!((none, held), (0, n));
        assert!((impaired - normal).abs() < 1e-3 * normal, "20 dB loss at 10x the drive: {impaired} vs {normal}");
        let (louder, _) = last_rate(Vec::new(), 1e-4);
        assert!(louder > normal + 10.0, "the loss matters: {normal} -> {louder}");
        for bad in [vec![f32::NAN; n], vec![-1.0; n], vec![20.0; n - 1]] {
            assert_eq!(last_rate(bad, 1e-4).1, 0);
        }
    }

    /// Under `auto`, frames that arrive after the fallback took a stream take it back; under
    /// `profile` the profiles keep it.
    #[test]
    fn late_frames_take_the_stream_back_from_the_profiles() {
        let mut auto = Fallback::new(false, true);
        auto.owned = Some(1);
        auto.frames_seen(2);
        assert!(auto.owns(1), "frames of another stream change nothing");
        auto.frames_seen(1);
        assert!(!auto.owns(1));
        let mut profile = Fallback::new(true, true);
        profile.owned = Some(1);
        profile.frames_seen(1);
        assert!(profile.owns(1));
    }

    /// A profile whose envelope peaks at Greenwood's 1 kHz place: a window of two 5 ms
    /// profiles completes one place, on the tone's stream, with the tone's frequency and an
    /// error of a fraction of a segment; a malformed profile and a profile of another stream
    /// start nothing. No DDS.
    #[test]
    fn profiles_of_a_tone_give_its_place() {
        let gw = Greenwood::HUMAN;
        let mut r = Readout::new(ReadoutParams { neural_source: NeuralSource::Frames, ..Default::default() }, false);
        let tone = StimulusSpec { kind: StimulusSpec::TONE, frequency: 1000.0, duration: 0.1, ..Default::default() };
        r.on_stream(StimulusStream { stream_id: 7, stimulus: tone, ..Default::default() });
        let n = 700;
        let target = gw.place_m(1000.0);
        let profile = |stream_id: u32, window: f64| CochleaProfile {
            header: Header { stamp: Time::from_seconds(0.05), frame_id: String::new() },
            stream_id,
            window,
            rl_displacement: (0..n)
                .map(|i| {
                    let x = (i as f64 + 0.5) * gw.length_m / n as f64;
                    (1e-9 * (-((x - target) / 1e-3).powi(2)).exp()) as f32
                })
                .collect(),
            ..Default::default()
        };
        assert!(r.on_profile(&CochleaProfile { window: f64::NAN, ..profile(7, 0.005) }, 0.01, -20.0).place.is_none());
        assert!(r.on_profile(&profile(7, 0.005), 0.01, -20.0).place.is_none(), "half a window");
        let place = r.on_profile(&profile(7, 0.005), 0.01, -20.0).place.expect("a full window");
        assert_eq!(place.stream_id, 7);
        assert_eq!(place.stimulus_frequency, 1000.0);
        assert!(f64::from(place.place_error).abs() < 0.5 * gw.length_m / n as f64, "{}", place.place_error);
        assert!((place.window - 0.01).abs() < 1e-12);
        let other = r.on_profile(&profile(8, 0.01), 0.01, -20.0).place.expect("a window of stream 8");
        assert!(other.stimulus_frequency.is_nan(), "stream 8 was never announced");
    }

    /// `neural_source` and the stimulus's `pace` are enums: each spelling parses, a bad one
    /// is refused with the key and the choices named.
    #[test]
    fn neural_source_and_pace_are_enums() {
        use crate::args::RosArgs;
        use crate::params::{collect, typed};
        use crate::stimulus::{Pace, StimulusParams};
        let map = |node: &str, k: &str, v: &str| {
            let ros = RosArgs { params: vec![(k.to_string(), v.to_string())], ..Default::default() };
            collect(&ros, node, "/").unwrap()
        };
        for (text, source) in
            [("auto", NeuralSource::Auto), ("frames", NeuralSource::Frames), ("profile", NeuralSource::Profile)]
        {
            let p: ReadoutParams = typed("readout", &map("readout", "neural_source", text)).unwrap();
            assert_eq!(p.neural_source, source);
        }
        let e = typed::<ReadoutParams>("readout", &map("readout", "neural_source", "spikes")).unwrap_err().to_string();
        assert!(e.contains("neural_source") && e.contains("profile"), "{e}");
        for pace in [Pace::Realtime, Pace::AsFastAsPossible] {
            let p: StimulusParams = typed("stimulus", &map("stimulus", "pace", pace.as_str())).unwrap();
            assert_eq!(p.pace, pace);
        }
        let e = typed::<StimulusParams>("stimulus", &map("stimulus", "pace", "fast")).unwrap_err().to_string();
        assert!(e.contains("pace") && e.contains("as_fast_as_possible"), "{e}");
    }

    #[test]
    fn the_stimulus_frequency_of_each_kind() {
        let gw = Greenwood::HUMAN;
        let tone = StimulusSpec { kind: StimulusSpec::TONE, frequency: 1000.0, duration: 0.1, ..Default::default() };
        assert_eq!(stimulus_frequency(&tone, 0.05, 0.02, &gw), Some(1000.0));
        let two = StimulusSpec { kind: StimulusSpec::TWO_TONE, frequency2: 4000.0, ..tone.clone() };
        assert_eq!(stimulus_frequency(&two, 0.05, gw.place_m(1100.0), &gw), Some(1000.0));
        assert_eq!(stimulus_frequency(&two, 0.05, gw.place_m(3500.0), &gw), Some(4000.0));
        let chirp = StimulusSpec {
            kind: StimulusSpec::CHIRP,
            frequency: 500.0,
            frequency2: 8000.0,
            delay: 0.01,
            ..tone.clone()
        };
        // Half-way through a 500 Hz → 8 kHz log sweep: sqrt(500 · 8000) = 2 kHz.
        let mid = stimulus_frequency(&chirp, 0.06, 0.0, &gw).unwrap();
        assert!((mid - 2000.0).abs() < 1e-9, "{mid}");
        assert_eq!(stimulus_frequency(&chirp, 0.005, 0.0, &gw), None);
        for kind in [StimulusSpec::NOISE, StimulusSpec::CLICK, StimulusSpec::WAV_FILE, StimulusSpec::SILENCE] {
            assert_eq!(stimulus_frequency(&StimulusSpec { kind, ..tone.clone() }, 0.05, 0.02, &gw), None);
        }
    }
}
