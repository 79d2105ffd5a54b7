//! The readout node: the characteristic place of every window from `cochlea/profile`.
//!
//! Each profile carries the largest |xi_r| of every segment over its window; the readout
//! combines `window_s` worth of them (largest value per segment) and locates the peak with
//! [`corti_model::place::locate`]: argmax, log-parabola refinement, Greenwood's frequency at
//! the place. Positions come from `cochlea/geometry` (latched) when it has arrived, else from
//! the segment count over 35 mm. The stimulus frequency is not known to the readout yet, so
//! `stimulus_frequency` and `place_error` are NaN.

use anyhow::{anyhow, Result};
use futures::StreamExt;
use serde::Deserialize;

use corti_model::greenwood::Greenwood;
use corti_model::neural::{FrameAverage, NeuralDrive as Drive, NeuralParams};
use corti_model::place;
use corti_wire::msg::{CharacteristicPlace, CochleaGeometry, CochleaProfile, Header, NeuralDrive, Time};
use corti_wire::{names, qos as wire_qos};
use ros2_client::Node;

use super::params::{check, ParamsError};
use super::Identity;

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
        }
    }
}

impl ReadoutParams {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), ParamsError> {
        check("window_s", self.window_s, self.window_s > 0.0 && self.window_s <= 10.0, "> 0 and <= 10 s")?;
        check(
            "peak_threshold_db",
            self.peak_threshold_db,
            (-120.0..=0.0).contains(&self.peak_threshold_db),
            "in -120..=0 dB",
        )?;
        Ok(())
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
    let profiles =
        super::subscription::<CochleaProfile>(&mut node, &id, names::COCHLEA_PROFILE, wire_qos::ROS_DEFAULT)?;
    let geometry = super::subscription::<CochleaGeometry>(&mut node, &id, names::COCHLEA_GEOMETRY, wire_qos::LATCHED)?;
    let place_pub =
        super::publisher::<CharacteristicPlace>(&mut node, &id, names::CHARACTERISTIC_PLACE, wire_qos::ROS_DEFAULT)?;
    let drive_pub = super::publisher::<NeuralDrive>(&mut node, &id, names::NEURAL_DRIVE, wire_qos::ROS_DEFAULT)?;
    let spinner = node.spinner().map_err(|e| anyhow!("{e:?}"))?;
    tokio::spawn(spinner.spin());
    // Full-rate frames, if the cochlea publishes them on this host.
    let mut frames = if params.use_frames {
        match super::frames::FrameSubscriber::start(&id.namespace) {
            Ok(f) => Some(f),
            Err(e) => {
                eprintln!("readout: no full-rate frames, so no neural drive: {e:#}");
                None
            }
        }
    } else {
        None
    };
    let mut neural: Option<Neural> = None;

    let mut positions: Option<Vec<f64>> = None;
    let mut greenwood = Greenwood::HUMAN;
    let mut acc: Vec<f64> = Vec::new();
    let mut covered = 0.0;
    let mut stream_id = 0u32;
    let mut profile_stream = Box::pin(profiles.async_stream());
    let mut geometry_stream = Box::pin(geometry.async_stream());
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
                let x: Vec<f64> = match &positions {
                    Some(x) if x.len() == frame.segments => x.clone(),
                    _ => (0..frame.segments).map(|i| (i as f64 + 0.5) * greenwood.length_m / frame.segments as f64).collect(),
                };
                let n = neural.get_or_insert_with(|| Neural::new(&params, frame.segments, frame.dt_ns, &x, &greenwood));
                for msg in n.process(&frame, &params, &x, &greenwood) {
                    if let Err(e) = drive_pub.async_publish(msg).await {
                        eprintln!("readout: publishing neural drive failed: {e:?}");
                    }
                }
            }
            g = geometry_stream.next() => {
                if let Some(Ok((g, _))) = g {
                    if g.position.len() == g.n_segments as usize && g.length > 0.0 && g.length.is_finite() {
                        positions = Some(g.position.iter().map(|&x| f64::from(x)).collect());
                        greenwood.length_m = g.length;
                    }
                }
            }
            p = profile_stream.next() => {
                let Some(Ok((p, _))) = p else { continue };
                let n = p.rl_displacement.len();
                if n < 3 || p.window.is_nan() || p.window <= 0.0 {
                    continue;
                }
                if p.stream_id != stream_id || acc.len() != n {
                    stream_id = p.stream_id;
                    acc = vec![0.0; n];
                    covered = 0.0;
                }
                for (a, &v) in acc.iter_mut().zip(&p.rl_displacement) {
                    *a = a.max(f64::from(v).abs());
                }
                covered += p.window;
                // `ros2 param set` takes effect at the next window.
                let window_s = live(&node, "window_s", params.window_s);
                if covered + 1e-12 < window_s {
                    continue;
                }
                let x: Vec<f64> = match &positions {
                    Some(x) if x.len() == n => x.clone(),
                    _ => (0..n).map(|i| (i as f64 + 0.5) * greenwood.length_m / n as f64).collect(),
                };
                let threshold = live(&node, "peak_threshold_db", params.peak_threshold_db);
                if let Some(found) = place::locate(&acc, &x, &greenwood, threshold) {
                    let msg = CharacteristicPlace {
                        header: p.header.clone(),
                        stream_id,
                        window: covered,
                        peak_index: found.peak.index as u32,
                        peak_position: found.peak.position_m as f32,
                        peak_value: found.peak.value as f32,
                        characteristic_frequency: found.peak.characteristic_frequency_hz as f32,
                        stimulus_frequency: f32::NAN,
                        place_error: f32::NAN,
                    };
                    if let Err(e) = place_pub.async_publish(msg).await {
                        eprintln!("readout: publishing failed: {e:?}");
                    }
                }
                acc.iter_mut().for_each(|a| *a = 0.0);
                covered = 0.0;
            }
        }
    }
    Ok(())
}

/// The current value of a numeric parameter (set at start or by `ros2 param set`).
fn live(node: &Node, name: &str, fallback: f64) -> f64 {
    match node.get_parameter(name) {
        Some(ros2_client::ParameterValue::Double(v)) => v,
        Some(ros2_client::ParameterValue::Integer(i)) => i as f64,
        _ => fallback,
    }
}

/// The neural drive of the frames of one stream at a time.
struct Neural {
    drive: Option<Drive>,
    average: FrameAverage,
    stream: u64,
    dt_ns: u64,
    velocity: Vec<f64>,
    cf: Vec<f32>,
    frame_steps: usize,
    step: u64,
}

impl Neural {
    fn new(p: &ReadoutParams, segments: usize, dt_ns: u64, x: &[f64], gw: &Greenwood) -> Self {
        let channels = Drive::evenly_spaced(segments, p.neural_channels);
        let dt = dt_ns as f64 * 1e-9;
        let frame_steps = ((1.0 / (p.frame_rate_hz * dt)).round() as usize).max(1);
        let cf = channels.iter().map(|&c| gw.frequency_hz(x.get(c).copied().unwrap_or(0.0)) as f32).collect();
        let drive = Drive::new(NeuralParams::default(), channels.clone(), dt).ok();
        Self {
            drive,
            average: FrameAverage::new(channels.len(), frame_steps),
            stream: u64::MAX,
            dt_ns,
            velocity: vec![0.0; segments],
            cf,
            frame_steps,
            step: 0,
        }
    }

    /// Steps the IHC and synapse over a frame; returns the completed `NeuralDrive` frames.
    fn process(&mut self, f: &super::frames::Frame, p: &ReadoutParams, x: &[f64], gw: &Greenwood) -> Vec<NeuralDrive> {
        if f.dt_ns != self.dt_ns || f.segments != self.velocity.len() {
            *self = Self::new(p, f.segments, f.dt_ns, x, gw);
        }
        let Some(drive) = self.drive.as_mut() else { return Vec::new() };
        if f.stream_id != self.stream {
            self.stream = f.stream_id;
            drive.reset();
            self.average = FrameAverage::new(drive.channels().len(), self.frame_steps);
        }
        let dt = self.dt_ns as f64 * 1e-9;
        let n = f.segments;
        let mut out = Vec::new();
        for s in 0..f.steps {
            let base = (s * super::frames::OUTPUTS + 1) * n;
            let Some(u) = f.data.get(base..base + n) else { break };
            for (v, &w) in self.velocity.iter_mut().zip(u) {
                *v = f64::from(w);
            }
            self.step = f.first_step + s as u64;
            let rates = drive.step(&self.velocity);
            if let Some(mean) = self.average.push(rates) {
                out.push(NeuralDrive {
                    header: Header {
                        stamp: Time::from_seconds((self.step + 1) as f64 * dt),
                        frame_id: "iceoryx2".into(),
                    },
                    stream_id: f.stream_id as u32,
                    frame_period: self.frame_steps as f64 * dt,
                    characteristic_frequency: self.cf.clone(),
                    rate: mean.iter().map(|&r| r as f32).collect(),
                });
            }
        }
        out
    }
}
