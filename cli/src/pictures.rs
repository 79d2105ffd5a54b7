//! `corti simulate --cochleagram FILE.png --neurogram FILE.png --save FILE.npz`: a sound
//! through the ear as pictures over time and place, and as NumPy arrays, for tones, WAV
//! files and bags alike.
//!
//! The cochleagram is the envelope of the RL (or BM) displacement of every segment
//! ([`corti_model::cochleagram`]) in dB re its largest value; the neurogram is the mean rate of
//! the readout's 100 channels for each fibre type ([`corti_model::neural::Fibres`]), spikes/s,
//! smoothed (the longer of one period of the channel's CF and 2.5 ms) and averaged over
//! frames of at least 5 ms.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::ValueEnum;

use corti_model::active::{Cochlea, CochleaConfig, Frames};
use corti_model::cochleagram::{Cochleagram, Envelopes};
use corti_model::neural::{FibreAverage, FibreType, Fibres, NeuralDrive};

use crate::figures::{heatmaps, Heatmap};

/// The output a cochleagram shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Envelope {
    /// The reticular lamina displacement `xi_r` (what drives the readout's place).
    Rl,
    /// The basilar membrane displacement `xi_b`.
    Bm,
}

/// What to draw, and where.
#[derive(Debug, Clone)]
pub struct Request {
    /// The cochleagram's file, if asked.
    pub cochleagram: Option<PathBuf>,
    /// The neurogram's file, if asked.
    pub neurogram: Option<PathBuf>,
    /// RL or BM displacement.
    pub envelope: Envelope,
    /// The cochleagram's colour range below its maximum, dB.
    pub dynamic_range_db: f64,
    /// What the pictures are of (a file name, a tone), for their titles.
    pub what: String,
    /// The arrays' file (`--save FILE.npz`), if asked.
    pub save: Option<PathBuf>,
    /// A hearing loss whose IHC part the neural drive applies, if any.
    pub hearing_loss: Option<corti_model::hearing_loss::HearingLoss>,
}

/// Columns of a picture: frames of at least 1 ms, and at most this many of them.
const MAX_FRAMES: f64 = 1500.0;
/// Channels of the neurogram (the readout's default).
const CHANNELS: usize = 100;
/// The neurogram's shortest frame, s: the mean rate over 5 ms, so that the columns show the
/// rate's envelope rather than its phase locking to each cycle below 200 Hz.
const NEURAL_FRAME_S: f64 = 5e-3;
/// The share of the neurogram's rates below the top of its colour scale: the onsets above
/// it (up to 3–5 times the adapted rate) are drawn at the top colour.
const NEURAL_SCALE_QUANTILE: f64 = 0.995;
/// Picture width and panel height, pixels.
const WIDTH: u32 = 1400;
const PANEL: u32 = 460;

impl Request {
    /// Nothing to draw.
    pub fn is_empty(&self) -> bool {
        self.cochleagram.is_none() && self.neurogram.is_none() && self.save.is_none()
    }

    /// Checks the settings before anything runs.
    pub fn validate(&self) -> Result<()> {
        let d = self.dynamic_range_db;
        if !(d.is_finite() && (10.0..=200.0).contains(&d)) {
            bail!("--dynamic-range-db {d} is out of range: it must be in 10..=200 dB");
        }
        for p in [&self.cochleagram, &self.neurogram].into_iter().flatten() {
            if p.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() != Some("png") {
                bail!("{}: the pictures are PNG files: give a name ending in .png", p.display());
            }
        }
        if let Some(p) = &self.save {
            if p.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() != Some("npz") {
                bail!("--save {}: the arrays are NumPy's .npz: give a name ending in .npz", p.display());
            }
        }
        Ok(())
    }
}

/// The frame of a run of `duration_s`: 1 ms, longer for long sounds so that at most
/// [`MAX_FRAMES`] columns are drawn; in steps of `dt_s`.
fn hop_steps(duration_s: f64, dt_s: f64) -> usize {
    let frame_s = (duration_s / MAX_FRAMES).max(1e-3);
    ((frame_s / dt_s).round() as usize).max(1)
}

/// Runs the cochlea of `config` for `steps` steps, its input (stapes motion in `config.input`'s
/// kind) given block by block by `fill(first_step, block)`, and draws and saves what `req`
/// asks; `input_pa` gives the sound played (Pa per step) for `--save`. Returns the files
/// written.
pub fn draw(
    req: &Request,
    config: &CochleaConfig,
    steps: usize,
    mut fill: impl FnMut(u64, &mut [f64]) -> Result<()>,
    input_pa: impl FnOnce() -> Result<Vec<f32>>,
) -> Result<Vec<PathBuf>> {
    req.validate()?;
    let mut cochlea = Cochlea::new(config.clone()).context("building the model")?;
    let (n, dt) = (cochlea.segments(), cochlea.dt_s());
    let hop = hop_steps(steps as f64 * dt, dt);
    let x_m = cochlea.segment_table().x_m.clone();
    let gw = cochlea.config().params.greenwood;
    let cf: Vec<f64> = x_m.iter().map(|&x| gw.frequency_hz(x)).collect();
    let (mut rl, mut bm) = (Cochleagram::new(&cf, dt, hop)?, Cochleagram::new(&cf, dt, hop)?);
    let mut neural = (req.neurogram.is_some() || req.save.is_some())
        .then(|| NeuralFrames::new(NeuralDrive::evenly_spaced(n, CHANNELS), &cf, dt, hop))
        .transpose()?;
    if let (Some(neural), Some(loss)) = (neural.as_mut(), &req.hearing_loss) {
        let gains: Vec<f64> = neural.channels.iter().map(|&c| loss.ihc_gain_at_place(x_m[c])).collect();
        neural.fibres.set_input_gains(&gains)?;
    }
    let mut frames = Frames::<f64>::new(n, 1000);
    let mut block = vec![0.0; 1000];
    for start in (0..steps).step_by(1000) {
        let len = 1000.min(steps - start);
        fill(start as u64, &mut block[..len])?;
        cochlea.step_block(&block[..len], &mut frames).context("simulating the sound")?;
        for j in 0..len {
            rl.push(frames.rl_displacement(j));
            bm.push(frames.bm_displacement(j));
            if let Some(nf) = &mut neural {
                nf.push(frames.rl_velocity(j));
            }
        }
    }
    let (rl, bm) = (rl.finish(), bm.finish());
    let ticks = cf_ticks(&gw, x_m.last().copied().unwrap_or(0.0));
    let mut written = Vec::new();
    if let Some(path) = &req.cochleagram {
        let shown = match req.envelope {
            Envelope::Rl => &rl,
            Envelope::Bm => &bm,
        };
        cochleagram_png(path, req, shown, &x_m, &ticks)?;
        written.push(path.clone());
    }
    let Some(neural) = neural else { return Ok(written) };
    if let Some(path) = &req.neurogram {
        neurogram_png(path, req, &neural, &x_m, &ticks)?;
        written.push(path.clone());
    }
    if let Some(path) = &req.save {
        let arrays = Arrays {
            dt_s: dt,
            x_m: &x_m,
            cf_hz: &cf,
            rl: &rl,
            bm: &bm,
            channels: &neural.channels,
            neural_frame_s: neural.frame_s,
            rates: &neural.raw,
            input_pa: input_pa()?,
            hearing_loss: req.hearing_loss.as_ref(),
        };
        arrays.write(path).with_context(|| format!("--save {}", path.display()))?;
        written.push(path.clone());
    }
    Ok(written)
}

/// The three fibre types' rates on the readout's channels, in frames of at least
/// [`NEURAL_FRAME_S`]: as they are (`raw`, for `--save`), and smoothed for the neurogram.
struct NeuralFrames {
    channels: Vec<usize>,
    fibres: Fibres,
    /// Frame length, s.
    frame_s: f64,
    /// Per channel the smoother's step: one pole, time constant the longer of one period of
    /// its CF and half a frame, so that a frame holding a fraction of a phase-locked period
    /// more or less does not stripe the picture.
    alpha: Vec<f64>,
    smooth: [Vec<f64>; 3],
    raw_average: FibreAverage,
    shown_average: FibreAverage,
    /// Per type, per frame, per channel, spikes/s.
    raw: [Vec<Vec<f64>>; 3],
    shown: [Vec<Vec<f64>>; 3],
}

impl NeuralFrames {
    fn new(channels: Vec<usize>, cf_hz: &[f64], dt: f64, hop: usize) -> Result<Self> {
        let fibres = Fibres::new(channels.clone(), dt)?;
        let frame = hop.max((NEURAL_FRAME_S / dt).round() as usize);
        let alpha = channels.iter().map(|&c| -(-dt / (1.0 / cf_hz[c]).max(0.5 * NEURAL_FRAME_S)).exp_m1()).collect();
        let c = channels.len();
        Ok(Self {
            fibres,
            frame_s: frame as f64 * dt,
            alpha,
            smooth: std::array::from_fn(|t| vec![FibreType::ALL[t].params().spontaneous_rate(); c]),
            raw_average: FibreAverage::new(c, frame),
            shown_average: FibreAverage::new(c, frame),
            raw: Default::default(),
            shown: Default::default(),
            channels,
        })
    }

    /// One model step of the RL velocity of every segment (m/s).
    fn push(&mut self, rl_velocity: &[f64]) {
        let step = self.fibres.step(rl_velocity);
        if let Some(frame) = self.raw_average.push(step) {
            self.raw.iter_mut().zip(frame).for_each(|(r, f)| r.push(f));
        }
        for (m, r) in self.smooth.iter_mut().zip(step) {
            for ((m, &r), &a) in m.iter_mut().zip(r).zip(&self.alpha) {
                *m = a.mul_add(r - *m, *m);
            }
        }
        let [h, m, l] = &self.smooth;
        if let Some(frame) = self.shown_average.push([h, m, l]) {
            self.shown.iter_mut().zip(frame).for_each(|(r, f)| r.push(f));
        }
    }
}

fn neurogram_png(path: &Path, req: &Request, n: &NeuralFrames, x_m: &[f64], ticks: &[(f64, String)]) -> Result<()> {
    let rates = &n.shown;
    if rates[0].is_empty() {
        bail!("{}: the sound is shorter than one frame ({} ms): no neurogram", path.display(), n.frame_s * 1e3);
    }
    let rows_mm: Vec<f64> = n.channels.iter().map(|&s| x_m[s] * 1e3).collect();
    let mut all: Vec<f64> = rates.iter().flatten().flatten().copied().filter(|r| r.is_finite()).collect();
    all.sort_by(f64::total_cmp);
    let q = all.get(((all.len() as f64 * NEURAL_SCALE_QUANTILE) as usize).min(all.len().saturating_sub(1)));
    let top = (q.copied().unwrap_or(0.0) / 50.0).ceil().max(2.0) * 50.0;
    let frames = rates[0].len();
    let panels: Vec<Heatmap> = FibreType::ALL
        .iter()
        .zip(rates)
        .map(|(t, r)| Heatmap {
            title: format!("Neurogram, {} fibres: {}", fibre_words(*t), req.what),
            t_range_s: (0.0, frames as f64 * n.frame_s),
            rows_mm: rows_mm.clone(),
            values: (0..n.channels.len()).map(|c| r.iter().map(|f| f[c]).collect()).collect(),
            value_range: (0.0, top),
            value_label: format!("rate (spikes/s; ≥ {top:.0} at the top)"),
            cf_ticks: ticks.to_vec(),
        })
        .collect();
    heatmaps(path, WIDTH, PANEL, &panels)
}

/// What `--save FILE.npz` writes: NumPy arrays with their units in their names.
struct Arrays<'a> {
    dt_s: f64,
    x_m: &'a [f64],
    cf_hz: &'a [f64],
    rl: &'a Envelopes,
    bm: &'a Envelopes,
    channels: &'a [usize],
    neural_frame_s: f64,
    rates: &'a [Vec<Vec<f64>>; 3],
    input_pa: Vec<f32>,
    hearing_loss: Option<&'a corti_model::hearing_loss::HearingLoss>,
}

impl Arrays<'_> {
    fn write(&self, path: &Path) -> Result<()> {
        use ndarray::{aview0, Array1, Array2};
        let file = std::fs::File::create(path).context("cannot create the file")?;
        let mut npz = ndarray_npy::NpzWriter::new(std::io::BufWriter::new(file));
        let mut add1 = |name: &str, v: Vec<f64>| npz.add_array(name, &Array1::from(v));
        let (frames, n) = (self.rl.frames(), self.rl.segments);
        add1("time_s", (0..frames).map(|k| self.rl.time_s(k)).collect())?;
        add1("place_m", self.x_m.to_vec())?;
        add1("cf_hz", self.cf_hz.to_vec())?;
        let nf = self.rates[0].len();
        add1("neural_time_s", (0..nf).map(|k| (k as f64 + 0.5) * self.neural_frame_s).collect())?;
        add1("channel_place_m", self.channels.iter().map(|&c| self.x_m[c]).collect())?;
        add1("channel_cf_hz", self.channels.iter().map(|&c| self.cf_hz[c]).collect())?;
        let envelope = |e: &Envelopes| Array2::from_shape_fn((frames, n), |(k, i)| e.frame(k)[i] as f32);
        npz.add_array("rl_envelope_m", &envelope(self.rl))?;
        npz.add_array("bm_envelope_m", &envelope(self.bm))?;
        let c = self.channels.len();
        for (name, r) in ["rate_hsr_per_s", "rate_msr_per_s", "rate_lsr_per_s"].iter().zip(self.rates) {
            npz.add_array(*name, &Array2::from_shape_fn((nf, c), |(k, j)| r[k][j] as f32))?;
        }
        npz.add_array("channel_segment", &Array1::from(self.channels.iter().map(|&c| c as u32).collect::<Vec<_>>()))?;
        npz.add_array("input_pa", &Array1::from(self.input_pa.clone()))?;
        npz.add_array("sample_rate_hz", &aview0(&(1.0 / self.dt_s)))?;
        npz.add_array("frame_s", &aview0(&self.rl.frame_s))?;
        npz.add_array("neural_frame_s", &aview0(&self.neural_frame_s))?;
        if let Some(loss) = self.hearing_loss {
            // The loss applied (`--audiogram`): the OHC gain factor per segment, the IHC loss
            // per channel (dB), and the fit's grid (Hz, dB HL, dB, dB).
            let ohc: Vec<f64> = self.x_m.iter().map(|&x| loss.ohc_gain_at_place(x)).collect();
            npz.add_array("ohc_gain", &Array1::from(ohc))?;
            let ihc: Vec<f64> = self.channels.iter().map(|&c| loss.ihc_loss_db_at_place(self.x_m[c])).collect();
            npz.add_array("channel_ihc_loss_db", &Array1::from(ihc))?;
            let grid = |f: fn(&corti_model::hearing_loss::LossSplit) -> f64| {
                Array1::from(loss.split.iter().map(f).collect::<Vec<_>>())
            };
            npz.add_array("audiogram_grid_hz", &grid(|s| s.frequency_hz))?;
            npz.add_array("audiogram_loss_db_hl", &grid(|s| s.loss_db_hl))?;
            npz.add_array("audiogram_ohc_db", &grid(|s| s.ohc_db))?;
            npz.add_array("audiogram_ihc_db", &grid(|s| s.ihc_db))?;
        }
        npz.finish()?;
        Ok(())
    }
}

fn fibre_words(t: FibreType) -> &'static str {
    match t {
        FibreType::Hsr => "high-spontaneous",
        FibreType::Msr => "medium-spontaneous",
        FibreType::Lsr => "low-spontaneous",
    }
}

/// Round characteristic frequencies and their places (mm) inside the cochlea's `length_m`.
pub(crate) fn cf_ticks(gw: &corti_model::greenwood::Greenwood, length_m: f64) -> Vec<(f64, String)> {
    [50.0, 100.0, 200.0, 500.0, 1000.0, 2000.0, 5000.0, 10_000.0, 20_000.0]
        .iter()
        .filter_map(|&f| gw.place_on_cochlea_m(f).filter(|&x| x <= length_m).map(|x| (x * 1e3, hz_words(f))))
        .collect()
}

fn hz_words(f: f64) -> String {
    if f >= 1000.0 {
        format!("{}k", f / 1000.0)
    } else {
        format!("{f}")
    }
}

fn cochleagram_png(path: &Path, req: &Request, e: &Envelopes, x_m: &[f64], ticks: &[(f64, String)]) -> Result<()> {
    let max = e.max();
    if !(max > 0.0 && max.is_finite()) {
        bail!("{}: the response is zero everywhere (silence?): no cochleagram", path.display());
    }
    let floor = -req.dynamic_range_db;
    let db = |v: f64| if v > 0.0 { (20.0 * (v / max).log10()).max(floor) } else { floor };
    let frames = e.frames();
    let values: Vec<Vec<f64>> = (0..e.segments).map(|i| (0..frames).map(|k| db(e.frame(k)[i])).collect()).collect();
    let what = match req.envelope {
        Envelope::Rl => "RL displacement",
        Envelope::Bm => "BM displacement",
    };
    let panel = Heatmap {
        title: format!("Cochleagram, {what} envelope (max {max:.2e} m): {}", req.what),
        t_range_s: (0.0, frames as f64 * e.frame_s),
        rows_mm: x_m.iter().map(|x| x * 1e3).collect(),
        values,
        value_range: (floor, 0.0),
        value_label: "dB re maximum".into(),
        cf_ticks: ticks.to_vec(),
    };
    heatmaps(path, WIDTH, 2 * PANEL - 100, &[panel])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_a_millisecond_or_longer_for_long_sounds() {
        assert_eq!(hop_steps(0.1, 1e-5), 100);
        assert_eq!(hop_steps(3.0, 1e-5), 200);
        assert_eq!(hop_steps(1e-4, 1e-5), 100);
    }

    #[test]
    fn bad_requests_name_the_option() {
        let r = Request {
            cochleagram: Some("a.jpg".into()),
            neurogram: None,
            envelope: Envelope::Rl,
            dynamic_range_db: 60.0,
            what: String::new(),
            save: None,
            hearing_loss: None,
        };
        assert!(r.validate().unwrap_err().to_string().contains("a.jpg"));
        let r = Request { cochleagram: None, dynamic_range_db: 5.0, ..r };
        assert!(r.validate().unwrap_err().to_string().contains("--dynamic-range-db"));
        let r = Request { dynamic_range_db: 60.0, save: Some("a.csv".into()), ..r };
        assert!(r.validate().unwrap_err().to_string().contains("--save a.csv"));
    }
}
