//! `corti launch`: the three nodes in one process (a set per ear), and a demo sequence of tones
//! played through `stimulus/play`, each characteristic place printed against Greenwood's as
//! it arrives.
//!
//! Everything goes over DDS, as between separate processes: the launcher is a fourth node
//! that calls the play service and subscribes to `characteristic_place`.

use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context as _, Result};
use futures::StreamExt;
use serde::Serialize;

use corti_io::source::SoundSource;
use corti_model::greenwood::Greenwood;
use corti_wire::msg::{CharacteristicPlace, CochleaStatus, NeuralDrive, StimulusSpec, StimulusStream};
use corti_wire::srv::{PlayStimulusRequest, PlayStimulusResponse};
use corti_wire::{names, qos as wire_qos, topics};
use ros2_client::{ServiceMapping, ServiceTypeName};

use crate::args::RosArgs;
use crate::{cochlea, params, readout, stimulus, Identity};

use clap::Args;
use std::path::PathBuf;
/// `corti launch`.
#[derive(Debug, Clone, Args)]
pub struct LaunchArgs {
    /// Namespaces, one set of nodes each (e.g. `left,right`); default: one set in `/`.
    #[arg(long, value_delimiter = ',')]
    pub ears: Vec<String>,
    /// Tone frequencies of the demo, Hz.
    #[arg(long, value_delimiter = ',', default_value = "200,500,1000,2000,5000", allow_negative_numbers = true)]
    pub freqs: Vec<f64>,
    /// Tone level, dB SPL (amplitude).
    #[arg(long, default_value_t = 10.0, allow_negative_numbers = true)]
    pub level_db_spl: f64,
    /// Tone duration, s (with `--wav`: how much of the file; 0 = all of it).
    #[arg(long, default_value_t = 0.06, allow_negative_numbers = true)]
    pub duration: f64,
    /// Play this WAV file through the service instead of the tones (full scale = 1 Pa).
    #[arg(long, value_name = "FILE.wav")]
    pub wav: Option<PathBuf>,
    /// Play the sound of this rosbag2 bag through the service instead (folder or .mcap/.db3).
    #[arg(long, value_name = "PATH", conflicts_with = "wav")]
    pub bag: Option<PathBuf>,
    /// Topic of `--bag` (default: the first audio topic).
    #[arg(long, value_name = "TOPIC", requires = "bag")]
    pub bag_topic: Option<String>,
    /// Gain of `--wav` or `--bag`, dB.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub gain_db: f64,
    /// Stimulus pacing: `as_fast_as_possible` (the cochlea's speed) or `realtime`.
    #[arg(long, default_value = "as_fast_as_possible")]
    pub pace: String,
    /// ROS 2 parameter files for the nodes (applied in order over the built-in defaults).
    #[arg(long = "params-file", value_name = "FILE.yaml")]
    pub params_files: Vec<PathBuf>,
    /// A hearing loss for every cochlea: the audiogram as `HZ:DB,…` (dB HL), e.g.
    /// `250:10,1000:20,4000:60` (the cochlea's `audiogram` parameter; its fit takes 6–10 s at
    /// start-up).
    #[arg(long, value_name = "HZ:DB,…")]
    pub audiogram: Option<String>,
    /// Print one JSON object per tone instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Start no nodes: drive nodes that already run (`corti_stimulus`, `corti_cochlea`,
    /// `corti_readout` under the same namespaces).
    #[arg(long)]
    pub external: bool,
}

/// What to launch and play.
#[derive(Debug, Clone)]
pub struct Launch {
    /// Namespaces, one node set each (empty: one set in `/`).
    pub ears: Vec<String>,
    /// Tone frequencies, Hz.
    pub freqs: Vec<f64>,
    /// Tone level, dB SPL.
    pub level_db_spl: f64,
    /// Tone duration, s.
    pub duration_s: f64,
    /// `--ros-args` for every node (parameter files, -p).
    pub ros: RosArgs,
    /// The stimulus node's `pace` (`realtime` or `as_fast_as_possible`).
    pub pace: String,
    /// Print JSON lines instead of the table.
    pub json: bool,
    /// Start no nodes, only drive the ones already running.
    pub external: bool,
    /// Play this WAV file instead of the tones.
    pub wav: Option<std::path::PathBuf>,
    /// Play this rosbag2 bag's sound instead of the tones.
    pub bag: Option<std::path::PathBuf>,
    /// Its topic ("" = the first audio topic).
    pub bag_topic: String,
    /// Gain of the WAV file, dB (its full scale is 1 Pa).
    pub gain_db: f64,
    /// The cochleae's `audiogram` (a hearing loss), if any.
    pub audiogram: Option<String>,
}

/// One tone's result.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// Namespace.
    pub ear: String,
    /// Stream of the tone.
    pub stream_id: u32,
    /// It and the streams that continued it after cochlea restarts.
    pub stream_ids: Vec<u32>,
    /// Tone frequency, Hz (null for a sound file).
    pub frequency_hz: f64,
    /// The sound file played, if any.
    pub uri: Option<String>,
    /// Characteristic place of the last full window, m from the base.
    pub peak_position_m: f64,
    /// Greenwood's place of the tone, m.
    pub greenwood_place_m: f64,
    /// Difference, m.
    pub place_error_m: f64,
    /// Greenwood's frequency at the peak, Hz.
    pub characteristic_frequency_hz: f64,
    /// The stimulus frequency the readout reported (null if it did not know it), Hz.
    pub reported_stimulus_frequency_hz: Option<f64>,
    /// The place error the readout reported, m.
    pub reported_place_error_m: Option<f64>,
    /// Windows received for the tone.
    pub windows: usize,
    /// Windows the tone spans (its duration over the readout's window).
    pub windows_expected: usize,
    /// Samples the cochlea never stepped while the tone played (`cochlea/status`
    /// `samples_lost`: shed behind a faster source, refused, missing in gaps).
    pub samples_lost: u64,
    /// Gaps the cochlea found meanwhile.
    pub gaps_detected: u64,
    /// StapesMotion blocks the cochlea rejected meanwhile.
    pub samples_rejected: u64,
    /// Place of the neural channel with the highest mean rate after 20 ms (m), if neural
    /// drive arrived.
    pub best_channel_position_m: Option<f64>,
    /// Its mean rate, spikes/s.
    pub best_channel_rate: Option<f64>,
    /// Mean rate of the channel nearest the characteristic place, spikes/s.
    pub place_channel_rate: Option<f64>,
    /// The same channel's mean rate per fibre type (high, medium, low spontaneous rate),
    /// spikes/s (empty when the drive carried the high-spontaneous fibres only).
    pub place_channel_rates_by_type: Vec<f64>,
    /// Where the neural drive came from (`iceoryx2`), if any.
    pub neural_source: Option<String>,
    /// The stream of the last neural drive frame received.
    pub neural_stream_id: Option<u32>,
    /// Where the last window ended in the tone's timeline, s (its duration when every stream
    /// of it played to the end).
    pub end_s: f64,
    /// Wall time from the play reply to the last window of the tone, s.
    pub wall_s: f64,
    /// Each window's arrival after the play reply minus the simulated time at the window's end,
    /// s: with `pace: realtime` the latency from the stapes sample to its characteristic place.
    #[serde(skip)]
    pub latencies_s: Vec<f64>,
}

/// Runs the nodes and the demo; returns one row per ear and tone.
pub async fn run(opts: Launch) -> Result<Vec<Row>> {
    if opts.freqs.is_empty() {
        bail!("--freqs: give at least one frequency");
    }
    // The demo reports each tone's place error against Greenwood: a tone needs a place.
    let gw = corti_model::greenwood::Greenwood::HUMAN;
    if let Some(&f) = opts.freqs.iter().find(|&&f| gw.place_on_cochlea_m(f).is_none()) {
        bail!(
            "--freqs {f}: {} (give frequencies in {:.0}..={:.0} Hz)",
            gw.outside_words(f),
            gw.apex_cf_hz().ceil(),
            gw.base_cf_hz().floor()
        );
    }
    let items = demo_items(&opts)?;
    let watchdog = Watchdog::start();
    watchdog.expect("creating its DDS participants and endpoints", WATCH_MARGIN);
    let ears: Vec<String> = if opts.ears.is_empty() { vec!["/".into()] } else { opts.ears.clone() };
    // One DDS participant per node, as if each ran in its own process (ros2-client's graph
    // events, which service clients wait on, come from discovery between participants).
    let mut nodes = Nodes { contexts: Vec::new(), tasks: Vec::new() };
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let mut coordinators = Vec::new();
    for ear in &ears {
        let ns = crate::args::normalise_namespace(ear)?;
        let lid = Identity::new(&RosArgs { namespace: Some(ns.clone()), ..Default::default() }, "corti_launch", &ns)?;
        if !opts.external {
            nodes.start_ear(&opts, &ns, &stop_rx)?;
        }
        coordinators.push((ns, lid));
    }
    // The launcher's own node per ear (its own participant), all created before the first
    // tone so that discovery runs while the first ear plays.
    let mut launcher_contexts = Vec::new();
    let mut drivers = Vec::new();
    for (ns, lid) in coordinators {
        let ctx = crate::context()?;
        drivers.push(Driver::new(ns, &ctx, &lid)?);
        launcher_contexts.push(ctx);
    }
    let mut rows = Vec::new();
    let mut result = Ok(());
    for driver in drivers {
        if let Err(e) = driver.play_all(&opts, &items, &mut rows, &watchdog).await {
            result = Err(e);
            break;
        }
    }
    watchdog.expect("stopping its nodes and participants", WATCH_MARGIN);
    let _ = stop_tx.send(true);
    for t in nodes.tasks {
        match tokio::time::timeout(Duration::from_secs(5), t).await {
            Ok(Ok(Err(e))) => eprintln!("a node stopped with an error: {}", crate::explain(&e)),
            Ok(Err(e)) => eprintln!("a node task failed: {e}"),
            _ => {}
        }
    }
    drop(launcher_contexts);
    drop(nodes.contexts);
    drop(watchdog);
    result.context("the demo sequence")?;
    Ok(rows)
}

/// The nodes the launcher runs in this process: their participants and tasks.
struct Nodes {
    contexts: Vec<ros2_client::Context>,
    tasks: Vec<tokio::task::JoinHandle<Result<()>>>,
}

impl Nodes {
    /// Starts the cochlea, stimulus and readout of namespace `ns`, each on its own participant,
    /// after checking their parameters (and that the stimulus rate is the cochlea's).
    fn start_ear(&mut self, opts: &Launch, ns: &str, stop: &tokio::sync::watch::Receiver<bool>) -> Result<()> {
        let mut ros = opts.ros.clone();
        ros.namespace = Some(ns.to_string());
        ros.node_name = None;
        let mut cros = ros.clone();
        if let Some(a) = &opts.audiogram {
            cros.params.push(("audiogram".into(), serde_yaml_ng::to_string(a)?.trim().to_string()));
        }
        let cid = Identity::new(&cros, "cochlea", ns)?;
        let cp: cochlea::CochleaParams = params::typed("cochlea", &cid.params)?;
        cp.validate()?;
        let mut sros = ros.clone();
        sros.params.push(("pace".into(), opts.pace.clone()));
        // The sound the demo plays is the one file the stimulus node may open on request.
        if let Some(path) = opts.wav.as_ref().or(opts.bag.as_ref()) {
            let flag = if opts.wav.is_some() { "--wav" } else { "--bag" };
            std::fs::metadata(path).with_context(|| format!("{flag} {}: cannot open", path.display()))?;
            let root = std::path::absolute(path).with_context(|| format!("{flag} {}", path.display()))?;
            let quoted = serde_yaml_ng::to_string(&root.display().to_string())?;
            sros.params.push(("sound_roots".into(), format!("[{}]", quoted.trim())));
        }
        let sid = Identity::new(&sros, "stimulus", ns)?;
        let sp: stimulus::StimulusParams = params::typed("stimulus", &sid.params)?;
        sp.validate()?;
        let rid = Identity::new(&ros, "readout", ns)?;
        let rp: readout::ReadoutParams = params::typed("readout", &rid.params)?;
        rp.validate()?;
        if (sp.sample_rate_hz * cp.dt_s - 1.0).abs() > 1e-9 {
            bail!(
                "stimulus sample_rate_hz = {} does not match the cochlea's 1 / dt_s = {}",
                sp.sample_rate_hz,
                1.0 / cp.dt_s
            );
        }
        let (c, s, r) = (crate::context()?, crate::context()?, crate::context()?);
        let cnode = cid.node_with_params::<cochlea::CochleaParams>(&c)?;
        self.tasks.push(tokio::spawn(cochlea::run(cnode, cid, cp, stop.clone())));
        let snode = sid.node_with_params::<stimulus::StimulusParams>(&s)?;
        self.tasks.push(tokio::spawn(stimulus::run(snode, sid, sp, stop.clone())));
        let rnode = rid.node_with_params::<readout::ReadoutParams>(&r)?;
        self.tasks.push(tokio::spawn(readout::run(rnode, rid, rp, stop.clone())));
        self.contexts.extend([c, s, r]);
        Ok(())
    }
}

/// What the demo plays: the WAV file, the bag, or one tone per frequency (with its frequency,
/// NaN for sound files).
fn demo_items(opts: &Launch) -> Result<Vec<(f64, StimulusSpec)>> {
    Ok(match (&opts.wav, &opts.bag) {
        (Some(path), _) => {
            vec![(f64::NAN, sound_spec(&SoundSource::Wav(path.clone()), opts.duration_s, opts.gain_db)?)]
        }
        (None, Some(path)) => {
            let source = SoundSource::Bag { path: path.clone(), topic: Some(opts.bag_topic.clone()) };
            vec![(f64::NAN, sound_spec(&source, opts.duration_s, opts.gain_db)?)]
        }
        (None, None) => opts
            .freqs
            .iter()
            .map(|&f| {
                let spec = StimulusSpec {
                    kind: StimulusSpec::TONE,
                    frequency: f,
                    level_db_spl: opts.level_db_spl,
                    duration: opts.duration_s,
                    ramp_duration: 2.5e-3_f64.min(opts.duration_s / 2.0),
                    ..Default::default()
                };
                (f, spec)
            })
            .collect(),
    })
}

/// The launcher's node of one ear: the play client and what it listens to.
struct Driver {
    ns: String,
    node: ros2_client::Node,
    client: ros2_client::Client<PlayStimulusRequest, PlayStimulusResponse>,
    places: ros2_client::Subscription<CharacteristicPlace>,
    drives: ros2_client::Subscription<NeuralDrive>,
    streams: ros2_client::Subscription<StimulusStream>,
    status: ros2_client::Subscription<CochleaStatus>,
}

/// A counter of `cochlea/status` over an item: what it added since the first value seen,
/// across cochlea restarts (a counter that falls started again from 0).
#[derive(Debug, Clone, Copy, Default)]
struct Tally {
    base: Option<u64>,
    last: u64,
    done: u64,
}

impl Tally {
    fn see(&mut self, v: u64) {
        let base = *self.base.get_or_insert(v);
        if v < self.last {
            self.done += self.last - base;
            self.base = Some(0);
        }
        self.last = v;
    }

    fn total(&self) -> u64 {
        self.done + self.last.saturating_sub(self.base.unwrap_or(self.last))
    }
}

/// `samples_lost`, `gaps_detected` and `samples_rejected` over an item.
#[derive(Debug, Clone, Copy, Default)]
struct Losses {
    lost: Tally,
    gaps: Tally,
    rejected: Tally,
}

impl Losses {
    fn see(&mut self, st: &CochleaStatus) {
        self.lost.see(st.samples_lost);
        self.gaps.see(st.gaps_detected);
        self.rejected.see(st.samples_rejected);
    }
}

/// The place windows of one played item.
struct Windows {
    /// The last place, if any arrived.
    last: Option<CharacteristicPlace>,
    count: usize,
    /// Simulated time the last window ended, s.
    reached_s: f64,
    /// The stream and the streams that continued it: (stream, time of its first sample, s).
    chain: Vec<(u32, f64)>,
    /// Wall time from the request to each window, minus the window's simulated end, s.
    latencies_s: Vec<f64>,
    /// What the cochlea lost meanwhile.
    losses: Losses,
    /// The item's duration, s.
    duration_s: f64,
}

/// The neural drive of one played item, summed per channel.
#[derive(Default)]
struct Drives {
    sums: Vec<f64>,
    /// The medium- and low-spontaneous fibres' sums.
    sums_msr: Vec<f64>,
    sums_lsr: Vec<f64>,
    cfs: Vec<f32>,
    source: Option<String>,
    frames: usize,
    last_stream: Option<u32>,
}

impl Driver {
    fn new(ns: String, ctx: &ros2_client::Context, lid: &Identity) -> Result<Self> {
        let mut node = lid.node(ctx)?;
        let client = play_client(&mut node, lid)?;
        let places = crate::subscription(&mut node, lid, topics::CHARACTERISTIC_PLACE)?;
        let drives = crate::subscription(&mut node, lid, topics::NEURAL_DRIVE)?;
        let streams = crate::subscription(&mut node, lid, topics::STIMULUS_STREAM)?;
        let status = crate::subscription(&mut node, lid, topics::COCHLEA_STATUS)?;
        // Every endpoint before the spinner, as in the nodes (the spinner creates endpoints of
        // its own and handles discovery events): fewer DDS operations overlap.
        let spinner = node.spinner().map_err(|e| anyhow!("{e:?}"))?;
        tokio::spawn(spinner.spin());
        Ok(Self { ns, node, client, places, drives, streams, status })
    }

    /// Plays `items` one after another, pushing (and printing) a row for each.
    async fn play_all(
        &self,
        opts: &Launch,
        items: &[(f64, StimulusSpec)],
        rows: &mut Vec<Row>,
        watchdog: &Watchdog,
    ) -> Result<()> {
        // Wait until the play service and the readout's places have matched: a tone played
        // before its places are matched is lost in part or whole (with DDS-Security the
        // handshakes take seconds on a loaded machine). Bounded: past MATCH_WAIT_S the
        // launcher plays anyway and relies on retried calls (a request sent before the match
        // is simply not answered).
        let wait = if opts.audiogram.is_some() { 600 } else { 60 };
        watchdog.expect(
            "waiting for the nodes to match",
            Duration::from_secs_f64(MATCH_WAIT_S + 1.0 + wait as f64) + WATCH_MARGIN,
        );
        let matched =
            futures::future::join(self.client.wait_for_service(&self.node), self.places.wait_for_publisher(&self.node));
        let _ = tokio::time::timeout(Duration::from_secs_f64(MATCH_WAIT_S), matched).await;
        // Let the stimulus → cochlea → readout topics match before the first tone.
        tokio::time::sleep(Duration::from_millis(1000)).await;
        let mut place_stream = Box::pin(self.places.async_stream());
        let mut drive_stream = Box::pin(self.drives.async_stream());
        let mut announced = Box::pin(self.streams.async_stream());
        let mut status = Box::pin(self.status.async_stream());
        // A cochlea that fits a hearing loss first subscribes seconds later: wait for its
        // status (a minute; ten when this launcher gave it an audiogram, as the fit takes
        // 6–10 s here and several times that on a slow, busy machine).
        let _ = tokio::time::timeout(Duration::from_secs(wait), status.next()).await;
        for (f, spec) in items {
            let uri = matches!(spec.kind, StimulusSpec::WAV_FILE | StimulusSpec::BAG).then(|| spec.uri.clone());
            watchdog.expect("calling stimulus/play", Duration::from_secs(30) + WATCH_MARGIN);
            let reply = play(&self.client, spec, &self.ns).await?;
            if !reply.accepted {
                let what = uri.clone().unwrap_or_else(|| format!("{f} Hz"));
                bail!("{}: {what} rejected: {}", self.ns, reply.message);
            }
            let played = Instant::now();
            watchdog.expect("waiting for characteristic places", Duration::from_secs_f64(SILENCE_S) + WATCH_MARGIN);
            let w = windows(
                &mut place_stream,
                &mut announced,
                &mut status,
                reply.stream_id,
                spec.duration,
                played,
                watchdog,
            )
            .await;
            let wall_s = played.elapsed().as_secs_f64();
            let Some(p) = w.last.clone() else {
                bail!("{}: no characteristic place arrived for stream {}", self.ns, reply.stream_id);
            };
            watchdog.expect("reading the neural drive", WATCH_MARGIN);
            let d = drives(&mut drive_stream, &w.chain, watchdog).await;
            let row = self.row(*f, uri, &reply, &p, &w, &d, wall_s);
            print_row(opts, &row)?;
            rows.push(row);
        }
        Ok(())
    }

    /// The row of one played item.
    #[allow(clippy::too_many_arguments)]
    fn row(
        &self,
        f: f64,
        uri: Option<String>,
        reply: &PlayStimulusResponse,
        p: &CharacteristicPlace,
        w: &Windows,
        d: &Drives,
        wall_s: f64,
    ) -> Row {
        let gw = Greenwood::HUMAN;
        let best =
            (!d.sums.is_empty()).then(|| (0..d.sums.len()).fold(0, |b, k| if d.sums[k] > d.sums[b] { k } else { b }));
        let x = f64::from(p.peak_position);
        let at_place = (!d.sums.is_empty()).then(|| {
            let dist = |k: usize| d.cfs.get(k).map(|&cf| (gw.place_m(f64::from(cf)) - x).abs()).unwrap_or(f64::MAX);
            (0..d.sums.len()).fold(0, |b, k| if dist(k) < dist(b) { k } else { b })
        });
        Row {
            place_channel_rate: at_place.map(|k| d.sums[k] / d.frames.max(1) as f64),
            place_channel_rates_by_type: at_place
                .and_then(|k| Some([d.sums[k], *d.sums_msr.get(k)?, *d.sums_lsr.get(k)?]))
                .map(|s| s.iter().map(|s| s / d.frames.max(1) as f64).collect())
                .unwrap_or_default(),
            best_channel_position_m: best.and_then(|k| d.cfs.get(k)).map(|&cf| gw.place_m(f64::from(cf))),
            best_channel_rate: best.map(|k| d.sums[k] / d.frames.max(1) as f64),
            neural_source: d.source.clone(),
            neural_stream_id: d.last_stream,
            end_s: w.reached_s,
            ear: self.ns.clone(),
            stream_id: reply.stream_id,
            stream_ids: w.chain.iter().map(|c| c.0).collect(),
            frequency_hz: f,
            uri,
            peak_position_m: x,
            greenwood_place_m: gw.place_m(f),
            place_error_m: x - gw.place_m(f),
            characteristic_frequency_hz: f64::from(p.characteristic_frequency),
            reported_stimulus_frequency_hz: Some(f64::from(p.stimulus_frequency)).filter(|v| v.is_finite()),
            reported_place_error_m: Some(f64::from(p.place_error)).filter(|v| v.is_finite()),
            windows: w.count,
            windows_expected: w.last.as_ref().map_or(0, |p| (w.duration_s / p.window.max(1e-9)).round() as usize),
            samples_lost: w.losses.lost.total(),
            gaps_detected: w.losses.gaps.total(),
            samples_rejected: w.losses.rejected.total(),
            wall_s,
            latencies_s: w.latencies_s.clone(),
        }
    }
}

/// How long the launcher waits for its play service and its characteristic places to match
/// before the first item, s.
pub const MATCH_WAIT_S: f64 = 30.0;

/// How long the launcher waits for the next window of what it plays before it gives up, s
/// (the first window included: discovery, a cochlea restart).
pub const SILENCE_S: f64 = 30.0;

/// Exit status of a launcher whose phase overran its bound ([`Watchdog`]).
pub const HUNG_EXIT_CODE: i32 = 75;

/// The launcher's phases and their bounds: every wait of the launcher has its own timeout, so
/// a phase that overruns its bound is blocked below it (a DDS participant that stopped
/// answering its own thread). The watchdog's thread then says which phase and exits with
/// [`HUNG_EXIT_CODE`] instead of letting the launcher hang unseen.
#[derive(Clone)]
pub struct Watchdog {
    phase: std::sync::Arc<std::sync::Mutex<Option<(Instant, &'static str)>>>,
}

impl Watchdog {
    /// Starts the watching thread (it ends when the last clone of the watchdog is dropped).
    pub fn start() -> Self {
        let w = Self { phase: Default::default() };
        let phase = w.phase.clone();
        std::thread::spawn(move || loop {
            std::thread::sleep(Duration::from_millis(500));
            if std::sync::Arc::strong_count(&phase) == 1 {
                return;
            }
            let overrun = phase.lock().ok().and_then(|p| *p).filter(|(deadline, _)| Instant::now() > *deadline);
            if let Some((_, what)) = overrun {
                eprintln!(
                    "error: the launcher made no progress while {what}, past that phase's bound; \
                     something below its own timeouts is blocked (a DDS participant); exiting with {HUNG_EXIT_CODE}"
                );
                std::process::exit(HUNG_EXIT_CODE);
            }
        });
        w
    }

    /// Enters phase `what`, which must end (or make progress again) within `bound`.
    pub fn expect(&self, what: &'static str, bound: Duration) {
        if let Ok(mut p) = self.phase.lock() {
            *p = Some((Instant::now() + bound, what));
        }
    }

    /// No phase: nothing to watch.
    pub fn idle(&self) {
        if let Ok(mut p) = self.phase.lock() {
            *p = None;
        }
    }
}

impl Drop for Watchdog {
    fn drop(&mut self) {
        // The last clone but the thread's: nothing left to watch.
        if std::sync::Arc::strong_count(&self.phase) <= 2 {
            self.idle();
        }
    }
}

/// A phase's margin over the longest its own timeouts allow.
const WATCH_MARGIN: Duration = Duration::from_secs(60);

/// Windows of stream `stream_id`, and of the streams that continue it after a cochlea restart
/// (`stimulus/stream`), until the item's end is reached to within a window (a continuation
/// need not end on a window's edge), or nothing of it arrives for [`SILENCE_S`] (a slow
/// machine takes longer, but keeps sending windows: the launcher waits as long as they come).
async fn windows(
    places: &mut (impl futures::Stream<Item = ros2_client::ReadResult<(CharacteristicPlace, ros2_client::MessageInfo)>>
              + Unpin),
    announced: &mut (impl futures::Stream<Item = ros2_client::ReadResult<(StimulusStream, ros2_client::MessageInfo)>>
              + Unpin),
    status: &mut (impl futures::Stream<Item = ros2_client::ReadResult<(CochleaStatus, ros2_client::MessageInfo)>> + Unpin),
    stream_id: u32,
    duration_s: f64,
    played: Instant,
    watchdog: &Watchdog,
) -> Windows {
    let silence = Duration::from_secs_f64(SILENCE_S);
    let mut deadline = Instant::now() + silence;
    let mut w = Windows {
        last: None,
        count: 0,
        reached_s: 0.0,
        chain: vec![(stream_id, 0.0)],
        latencies_s: Vec::new(),
        losses: Losses::default(),
        duration_s,
    };
    let mut window = 0.0;
    while w.reached_s + window <= duration_s + 1e-9 {
        let left = deadline.saturating_duration_since(Instant::now());
        let p = tokio::select! {
            _ = tokio::time::sleep(left) => break,
            st = status.next() => {
                if let Some(Ok((st, _))) = st {
                    w.losses.see(&st);
                }
                continue;
            }
            a = announced.next() => {
                if let Some(Ok((a, _))) = a {
                    if a.continues_stream_id != 0 && w.chain.iter().any(|c| c.0 == a.continues_stream_id) {
                        w.chain.push((a.stream_id, a.header.stamp.seconds()));
                    }
                }
                continue;
            }
            p = places.next() => match p {
                Some(Ok((p, _))) => p,
                Some(Err(_)) => continue,
                None => break,
            },
        };
        let Some(&(_, origin)) = w.chain.iter().find(|c| c.0 == p.stream_id) else { continue };
        deadline = Instant::now() + silence;
        watchdog.expect("waiting for characteristic places", silence + WATCH_MARGIN);
        let end = origin + p.header.stamp.seconds();
        (w.reached_s, window) = (end, p.window);
        w.count += 1;
        w.latencies_s.push(played.elapsed().as_secs_f64() - end);
        w.last = Some(p);
    }
    w
}

/// The neural drive of the streams in `chain` already received (it runs alongside the
/// places), after its first 20 ms.
async fn drives(
    drive_stream: &mut (impl futures::Stream<Item = ros2_client::ReadResult<(NeuralDrive, ros2_client::MessageInfo)>>
              + Unpin),
    chain: &[(u32, f64)],
    watchdog: &Watchdog,
) -> Drives {
    let mut d = Drives::default();
    while let Ok(Some(Ok((m, _)))) = tokio::time::timeout(Duration::from_millis(300), drive_stream.next()).await {
        watchdog.expect("reading the neural drive", WATCH_MARGIN);
        if !chain.iter().any(|c| c.0 == m.stream_id) || m.header.stamp.seconds() < 0.02 {
            continue;
        }
        for (sums, rates) in [(&mut d.sums, &m.rate), (&mut d.sums_msr, &m.rate_msr), (&mut d.sums_lsr, &m.rate_lsr)] {
            if sums.len() != rates.len() {
                *sums = vec![0.0; rates.len()];
            }
            for (a, &r) in sums.iter_mut().zip(rates) {
                *a += f64::from(r);
            }
        }
        d.cfs = m.characteristic_frequency.clone();
        d.last_stream = Some(m.stream_id);
        d.source = Some(m.header.frame_id.clone());
        d.frames += 1;
    }
    d
}

/// Prints a row as JSON or as a line of the table.
fn print_row(opts: &Launch, row: &Row) -> Result<()> {
    if opts.json {
        println!("{}", serde_json::to_string(row)?);
    } else if let Some(uri) = &row.uri {
        println!(
            "{:>8}  {uri}  place {:>7.3} mm  CF at peak {:>7.0} Hz",
            row.ear,
            row.peak_position_m * 1e3,
            row.characteristic_frequency_hz
        );
    } else {
        println!(
            "{:>8}  {:>7.0} Hz  place {:>7.3} mm  Greenwood {:>7.3} mm  error {:>+6.3} mm  CF at peak {:>7.0} Hz",
            row.ear,
            row.frequency_hz,
            row.peak_position_m * 1e3,
            row.greenwood_place_m * 1e3,
            row.place_error_m * 1e3,
            row.characteristic_frequency_hz
        );
    }
    if !opts.json {
        if let [hsr, msr, lsr] = row.place_channel_rates_by_type[..] {
            println!("{:>8}  auditory nerve at the place: HSR {hsr:.0}, MSR {msr:.0}, LSR {lsr:.0} spikes/s", row.ear);
        }
    }
    if !opts.json && (row.samples_lost > 0 || row.gaps_detected > 0 || row.samples_rejected > 0) {
        println!(
            "{:>8}  the cochlea lost {} samples ({} gaps, {} blocks rejected) meanwhile; {} of {} windows arrived",
            row.ear, row.samples_lost, row.gaps_detected, row.samples_rejected, row.windows, row.windows_expected
        );
    }
    Ok(())
}

/// The request for a sound file (`kind` WAV_FILE, or BAG with `bag_topic`): `duration_s` of it
/// (0: all of it, measured here by `length_s` so that the launcher knows how long to listen).
/// A client of the stimulus node's `stimulus/play` in the namespace of `lid`.
pub fn play_client(
    node: &mut ros2_client::Node,
    lid: &Identity,
) -> Result<ros2_client::Client<PlayStimulusRequest, PlayStimulusResponse>> {
    let q = crate::qos(wire_qos::ROS_DEFAULT);
    node.create_client::<PlayStimulusRequest, PlayStimulusResponse>(
        ServiceMapping::Enhanced,
        &lid.resolve(names::PLAY)?,
        &ServiceTypeName::new("corti_msgs", "PlayStimulus"),
        q.clone(),
        q,
    )
    .map_err(|e| anyhow!("{e:?}"))
}

/// Calls `stimulus/play` with `spec`, retrying every 2 s for 30 s (a request sent before the
/// service matched is not answered).
pub async fn play(
    client: &ros2_client::Client<PlayStimulusRequest, PlayStimulusResponse>,
    spec: &StimulusSpec,
    ns: &str,
) -> Result<PlayStimulusResponse> {
    for _ in 0..15 {
        let call = client.async_call_service(PlayStimulusRequest { stimulus: spec.clone() });
        if let Ok(r) = tokio::time::timeout(Duration::from_secs(2), call).await {
            return r.map_err(|e| anyhow!("{ns}: calling stimulus/play: {e:?}"));
        }
    }
    Err(anyhow!("{ns}: stimulus/play did not answer within 30 s"))
}

/// The `stimulus/play` request of a recorded sound: `duration_s` of it (0: all of it,
/// measured here so that the launcher knows how long to listen), absolute path.
fn sound_spec(source: &SoundSource, duration_s: f64, gain_db: f64) -> Result<StimulusSpec> {
    let path = source.path();
    let named = || format!("{} {}", source.flag(), path.display());
    let duration = if duration_s > 0.0 { duration_s } else { source.duration_s().with_context(named)? };
    let uri = std::path::absolute(path).with_context(named)?;
    let (kind, bag_topic) = match source {
        SoundSource::Wav(_) => (StimulusSpec::WAV_FILE, String::new()),
        SoundSource::Bag { topic, .. } => (StimulusSpec::BAG, topic.clone().unwrap_or_default()),
    };
    Ok(StimulusSpec {
        kind,
        uri: uri.display().to_string(),
        bag_topic,
        duration,
        gain_db,
        ramp_duration: 2.5e-3_f64.min(duration / 2.0),
        ..Default::default()
    })
}

/// `corti launch` from its command-line arguments.
pub fn from_cli(a: &LaunchArgs) -> Result<()> {
    let ros = RosArgs { params_files: a.params_files.clone(), ..Default::default() };
    let opts = Launch {
        pace: a.pace.clone(),
        ears: a.ears.clone(),
        freqs: a.freqs.clone(),
        level_db_spl: a.level_db_spl,
        duration_s: a.duration,
        ros,
        json: a.json,
        external: a.external,
        wav: a.wav.clone(),
        bag: a.bag.clone(),
        bag_topic: a.bag_topic.clone().unwrap_or_default(),
        gain_db: a.gain_db,
        audiogram: a.audiogram.clone(),
    };
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().context("starting tokio")?;
    rt.block_on(async {
        tokio::select! {
            r = run(opts) => r.map(|_| ()),
            _ = tokio::signal::ctrl_c() => Ok(()),
        }
    })
}

#[cfg(test)]
mod tests {
    use super::Tally;

    /// A status counter over an item: its rise since the first value seen, summed across a
    /// cochlea restart (the counter falls and starts again from 0).
    #[test]
    fn a_tally_counts_the_rise_across_restarts() {
        let mut t = Tally::default();
        assert_eq!(t.total(), 0);
        for v in [40, 40, 55, 70] {
            t.see(v);
        }
        assert_eq!(t.total(), 30);
        for v in [0, 5, 12] {
            t.see(v);
        }
        assert_eq!(t.total(), 42);
    }
}
