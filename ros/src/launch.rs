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

use corti_model::greenwood::Greenwood;
use corti_wire::msg::{CharacteristicPlace, NeuralDrive, StimulusSpec, StimulusStream};
use corti_wire::srv::{PlayStimulusRequest, PlayStimulusResponse};
use corti_wire::{names, qos as wire_qos};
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
    /// Place of the neural channel with the highest mean rate after 20 ms (m), if neural
    /// drive arrived.
    pub best_channel_position_m: Option<f64>,
    /// Its mean rate, spikes/s.
    pub best_channel_rate: Option<f64>,
    /// Mean rate of the channel nearest the characteristic place, spikes/s.
    pub place_channel_rate: Option<f64>,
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
    let ears: Vec<String> = if opts.ears.is_empty() { vec!["/".into()] } else { opts.ears.clone() };
    // One DDS participant per node, as if each ran in its own process (ros2-client's graph
    // events, which service clients wait on, come from discovery between participants).
    let mut contexts = Vec::new();
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let mut tasks = Vec::new();
    let mut coordinators = Vec::new();
    for ear in &ears {
        let ns = crate::args::normalise_namespace(ear)?;
        let mut ros = opts.ros.clone();
        ros.namespace = Some(ns.clone());
        ros.node_name = None;
        let lid = Identity::new(&RosArgs { namespace: Some(ns.clone()), ..Default::default() }, "corti_launch", &ns)?;
        if opts.external {
            coordinators.push((ns, lid));
            continue;
        }
        let cid = Identity::new(&ros, "cochlea", &ns)?;
        let cp: cochlea::CochleaParams = params::typed("cochlea", &cid.params)?;
        cp.validate()?;
        let mut sros = ros.clone();
        sros.params.push(("pace".into(), opts.pace.clone()));
        let sid = Identity::new(&sros, "stimulus", &ns)?;
        let sp: stimulus::StimulusParams = params::typed("stimulus", &sid.params)?;
        sp.validate()?;
        let rid = Identity::new(&ros, "readout", &ns)?;
        let rp: readout::ReadoutParams = params::typed("readout", &rid.params)?;
        rp.validate()?;
        if (sp.sample_rate_hz * cp.dt_s - 1.0).abs() > 1e-9 {
            bail!(
                "stimulus sample_rate_hz = {} does not match the cochlea's 1 / dt_s = {}",
                sp.sample_rate_hz,
                1.0 / cp.dt_s
            );
        }
        for _ in 0..3 {
            contexts.push(crate::context()?);
        }
        let k = contexts.len();
        tasks.push(tokio::spawn(cochlea::run(
            cid.node_with_params::<cochlea::CochleaParams>(&contexts[k - 3])?,
            cid,
            cp,
            stop_rx.clone(),
        )));
        tasks.push(tokio::spawn(stimulus::run(
            sid.node_with_params::<stimulus::StimulusParams>(&contexts[k - 2])?,
            sid,
            sp,
            stop_rx.clone(),
        )));
        tasks.push(tokio::spawn(readout::run(
            rid.node_with_params::<readout::ReadoutParams>(&contexts[k - 1])?,
            rid,
            rp,
            stop_rx.clone(),
        )));
        coordinators.push((ns, lid));
    }
    let mut rows = Vec::new();
    let gw = Greenwood::HUMAN;
    let mut result = Ok(());
    // The launcher's own node per ear (its own participant), all created before the first
    // tone so that discovery runs while the first ear plays.
    let mut launcher_contexts = Vec::new();
    let mut drivers = Vec::new();
    for (ns, lid) in coordinators {
        let ctx = crate::context()?;
        let mut node = lid.node(&ctx)?;
        launcher_contexts.push(ctx);
        let client = play_client(&mut node, &lid)?;
        let places = crate::subscription::<CharacteristicPlace>(
            &mut node,
            &lid,
            names::CHARACTERISTIC_PLACE,
            wire_qos::ROS_DEFAULT,
        )?;
        let spinner = node.spinner().map_err(|e| anyhow!("{e:?}"))?;
        tokio::spawn(spinner.spin());
        let drives = crate::subscription::<NeuralDrive>(&mut node, &lid, names::NEURAL_DRIVE, wire_qos::DEEP)?;
        let streams =
            crate::subscription::<StimulusStream>(&mut node, &lid, names::STIMULUS_STREAM, wire_qos::LATCHED)?;
        drivers.push((ns, node, client, places, drives, streams));
    }
    for (ns, node, client, places, drives, streams) in drivers {
        // Matching events can come before anyone waits for them: wait a little, then rely on
        // retried calls (a request sent before the match is simply not answered).
        let _ = tokio::time::timeout(Duration::from_secs(5), client.wait_for_service(&node)).await;
        // Let the stimulus → cochlea → readout topics match before the first tone.
        tokio::time::sleep(Duration::from_millis(1000)).await;
        let mut place_stream = Box::pin(places.async_stream());
        let mut drive_stream = Box::pin(drives.async_stream());
        let mut announced = Box::pin(streams.async_stream());
        let items: Vec<(f64, StimulusSpec)> = match (&opts.wav, &opts.bag) {
            (Some(path), _) => vec![(f64::NAN, wav_spec(path, opts.duration_s, opts.gain_db)?)],
            (None, Some(path)) => vec![(f64::NAN, bag_spec(path, &opts.bag_topic, opts.duration_s, opts.gain_db)?)],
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
        };
        for (f, spec) in items {
            let uri = matches!(spec.kind, StimulusSpec::WAV_FILE | StimulusSpec::BAG).then(|| spec.uri.clone());
            let reply = match play(&client, &spec, &ns).await {
                Ok(r) => r,
                Err(e) => {
                    result = Err(e);
                    break;
                }
            };
            if !reply.accepted {
                let what = uri.clone().unwrap_or_else(|| format!("{f} Hz"));
                result = Err(anyhow!("{ns}: {what} rejected: {}", reply.message));
                break;
            }
            // Windows of this stream, and of the streams that continue it after a cochlea
            // restart (`stimulus/stream`), until the tone's end is reached to within a window
            // (a continuation need not end on a window's edge; or 30 s pass). `chain`:
            // (stream, time of its first sample, s).
            let played = Instant::now();
            let mut latencies_s = Vec::new();
            let deadline = Instant::now() + Duration::from_secs(30 + spec.duration as u64);
            let mut last: Option<CharacteristicPlace> = None;
            let mut windows = 0usize;
            let (mut reached, mut window) = (0.0, 0.0);
            let mut chain: Vec<(u32, f64)> = vec![(reply.stream_id, 0.0)];
            while reached + window <= spec.duration + 1e-9 {
                let left = deadline.saturating_duration_since(Instant::now());
                let p = tokio::select! {
                    _ = tokio::time::sleep(left) => break,
                    a = announced.next() => {
                        if let Some(Ok((a, _))) = a {
                            if a.continues_stream_id != 0 && chain.iter().any(|c| c.0 == a.continues_stream_id) {
                                chain.push((a.stream_id, a.header.stamp.seconds()));
                            }
                        }
                        continue;
                    }
                    p = place_stream.next() => match p {
                        Some(Ok((p, _))) => p,
                        Some(Err(_)) => continue,
                        None => break,
                    },
                };
                let Some(&(_, origin)) = chain.iter().find(|c| c.0 == p.stream_id) else { continue };
                let end = origin + p.header.stamp.seconds();
                (reached, window) = (end, p.window);
                windows += 1;
                latencies_s.push(played.elapsed().as_secs_f64() - end);
                last = Some(p);
            }
            let wall_s = played.elapsed().as_secs_f64();
            let Some(p) = last else {
                result = Err(anyhow!("{ns}: no characteristic place arrived for stream {}", reply.stream_id));
                break;
            };
            // Neural drive of this stream, already received (it runs alongside the places).
            let mut sums: Vec<f64> = Vec::new();
            let mut cfs: Vec<f32> = Vec::new();
            let mut source = None;
            let mut frames = 0usize;
            let mut last_drive_stream = None;
            while let Ok(Some(Ok((d, _)))) = tokio::time::timeout(Duration::from_millis(300), drive_stream.next()).await
            {
                if !chain.iter().any(|c| c.0 == d.stream_id) || d.header.stamp.seconds() < 0.02 {
                    continue;
                }
                if sums.len() != d.rate.len() {
                    sums = vec![0.0; d.rate.len()];
                }
                for (a, &r) in sums.iter_mut().zip(&d.rate) {
                    *a += f64::from(r);
                }
                cfs = d.characteristic_frequency.clone();
                last_drive_stream = Some(d.stream_id);
                source = Some(d.header.frame_id.clone());
                frames += 1;
            }
            let best =
                (!sums.is_empty()).then(|| (0..sums.len()).fold(0, |b, k| if sums[k] > sums[b] { k } else { b }));
            let x = f64::from(p.peak_position);
            let at_place = (!sums.is_empty()).then(|| {
                let d = |k: usize| cfs.get(k).map(|&cf| (gw.place_m(f64::from(cf)) - x).abs()).unwrap_or(f64::MAX);
                (0..sums.len()).fold(0, |b, k| if d(k) < d(b) { k } else { b })
            });
            let row = Row {
                place_channel_rate: at_place.map(|k| sums[k] / frames.max(1) as f64),
                best_channel_position_m: best.and_then(|k| cfs.get(k)).map(|&cf| gw.place_m(f64::from(cf))),
                best_channel_rate: best.map(|k| sums[k] / frames.max(1) as f64),
                neural_source: source,
                neural_stream_id: last_drive_stream,
                end_s: reached,
                ear: ns.clone(),
                stream_id: reply.stream_id,
                stream_ids: chain.iter().map(|c| c.0).collect(),
                frequency_hz: f,
                uri,
                peak_position_m: x,
                greenwood_place_m: gw.place_m(f),
                place_error_m: x - gw.place_m(f),
                characteristic_frequency_hz: f64::from(p.characteristic_frequency),
                reported_stimulus_frequency_hz: Some(f64::from(p.stimulus_frequency)).filter(|v| v.is_finite()),
                reported_place_error_m: Some(f64::from(p.place_error)).filter(|v| v.is_finite()),
                windows,
                wall_s,
                latencies_s,
            };
            if opts.json {
                println!("{}", serde_json::to_string(&row)?);
            } else {
                if let Some(uri) = &row.uri {
                    println!(
                        "{:>8}  {uri}  place {:>7.3} mm  CF at peak {:>7.0} Hz",
                        row.ear,
                        x * 1e3,
                        row.characteristic_frequency_hz
                    );
                } else {
                    println!(
                    "{:>8}  {:>7.0} Hz  place {:>7.3} mm  Greenwood {:>7.3} mm  error {:>+6.3} mm  CF at peak {:>7.0} Hz",
                    row.ear,
                    f,
                    x * 1e3,
                    row.greenwood_place_m * 1e3,
                    row.place_error_m * 1e3,
                    row.characteristic_frequency_hz
                );
                }
            }
            rows.push(row);
        }
        if result.is_err() {
            break;
        }
    }
    let _ = stop_tx.send(true);
    for t in tasks {
        match tokio::time::timeout(Duration::from_secs(5), t).await {
            Ok(Ok(Err(e))) => eprintln!("a node stopped with an error: {e:#}"),
            Ok(Err(e)) => eprintln!("a node task failed: {e}"),
            _ => {}
        }
    }
    drop(launcher_contexts);
    drop(contexts);
    result.context("the demo sequence")?;
    Ok(rows)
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

fn sound_spec(
    kind: u8,
    path: &std::path::Path,
    bag_topic: &str,
    duration_s: f64,
    gain_db: f64,
    length_s: impl FnOnce() -> Result<f64>,
) -> Result<StimulusSpec> {
    let flag = if kind == StimulusSpec::BAG { "--bag" } else { "--wav" };
    let duration =
        if duration_s > 0.0 { duration_s } else { length_s().with_context(|| format!("{flag} {}", path.display()))? };
    let uri = std::path::absolute(path).with_context(|| format!("{flag} {}", path.display()))?;
    Ok(StimulusSpec {
        kind,
        uri: uri.display().to_string(),
        bag_topic: bag_topic.to_string(),
        duration,
        gain_db,
        ramp_duration: 2.5e-3_f64.min(duration / 2.0),
        ..Default::default()
    })
}

fn wav_spec(path: &std::path::Path, duration_s: f64, gain_db: f64) -> Result<StimulusSpec> {
    sound_spec(StimulusSpec::WAV_FILE, path, "", duration_s, gain_db, || {
        let r = hound::WavReader::open(path)?;
        Ok(f64::from(r.duration()) / f64::from(r.spec().sample_rate.max(1)))
    })
}

fn bag_spec(path: &std::path::Path, topic: &str, duration_s: f64, gain_db: f64) -> Result<StimulusSpec> {
    sound_spec(StimulusSpec::BAG, path, topic, duration_s, gain_db, || {
        Ok(corti_io::bag::read_sound(path, Some(topic), 0)?.duration_s())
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
    };
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().context("starting tokio")?;
    rt.block_on(async {
        tokio::select! {
            r = run(opts) => r.map(|_| ()),
            _ = tokio::signal::ctrl_c() => Ok(()),
        }
    })
}
