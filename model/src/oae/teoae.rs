//! Transient-evoked (click-evoked) otoacoustic emissions (TEOAEs), the clinic's other daily
//! emission test, in the ear-canal pressure of the two-port middle ear.
//!
//! **Stimulus.** A train of clicks, one per frame of `frame_s` (20 ms: 50 clicks/s), each a
//! raised-cosine (Hann) pulse of `click_s` in the probe's source pressure. In the
//! *nonlinear* (derived) mode the clicks of each group of four are `+1, +1, +1, -3` times the
//! click, so that whatever grows in proportion to the stimulus, the click itself included,
//! cancels in the mean of the four frames; in the *linear* mode all four are `+1` and the
//! mean is the response to one click, stimulus included. `warmup_groups` groups of four
//! frames bring the cochlea to the train's periodic state (the cancellation is exact only
//! there: the slowest apical mode, −73 1/s, rings from frame to frame, and each group of 80 ms
//! takes what remains of the start 50 dB further down); the next two groups are the buffers
//! `A` and `B`, as a clinical device keeps two.
//!
//! **Calibration.** The click's level is the clinic's peak-equivalent SPL in the ear canal:
//! the peak-to-peak ear-canal pressure of the (positive) click equals that of a tone whose rms
//! level is `level_db_pespl`, `p_pp = 2 √2 · 20 µPa · 10^(L/20)` (so "80 dB peSPL" is a tone
//! of 83 dB re 20 µPa amplitude, the project's convention elsewhere). It is set from the
//! linearised model (its MET linear), whose ear-canal response to a unit click is measured in
//! the first `window_start_s`.
//!
//! **Analysis.** Each buffer is the mean of its four frames, `r(t) = (r_1 + r_2 + r_3 + r_4) /
//! 4`, `t` from the click's onset: one period of the train's periodic response. It is limited
//! to 0.5–5 kHz (its DFT's bins of `1 / frame_s` outside are dropped: exact for a period), then
//! windowed from `window_start_s` (2.5 ms, past the click and the canal's ringing) to the
//! frame's end with 1 ms raised-cosine edges, and read by its DFT. Reported: the response `(A + B) / 2` and the noise
//! `(A - B) / 2` (a deterministic model has no physiological noise: the noise shows what is
//! not periodic) as rms levels in dB re 20 µPa **rms** (the clinic's convention for a
//! waveform) over 0.5–5 kHz and in half-octave bands at 1, 1.4, 2, 2.8 and 4 kHz, the
//! reproducibility (the correlation of `A` and `B`, %), and each band's latency: the energy
//! centroid `Σ t |a(t)|² / Σ |a(t)|²` of the band's analytic signal `a(t)`, s after the click's
//! onset.

use crate::active::{Cochlea, CochleaConfig, Frames, Met, Stapes, StapesInput};
use crate::check::{within, OutOfRange};
use crate::stimulus::{db_spl_to_pa, REFERENCE_PRESSURE_PA, STAPES_VELOCITY_PER_PA};

use super::{c64, OaeError};

/// How the clicks of a group of four are weighted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ClickMode {
    /// `+1, +1, +1, -3`: the linear part, the click included, cancels in the mean.
    Nonlinear,
    /// `+1, +1, +1, +1`: the response to one click, the click included.
    Linear,
}

impl ClickMode {
    /// The weights of the four clicks of a group.
    pub fn weights(self) -> [f64; 4] {
        match self {
            Self::Nonlinear => [1.0, 1.0, 1.0, -3.0],
            Self::Linear => [1.0; 4],
        }
    }

    /// `"nonlinear"` or `"linear"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Nonlinear => "nonlinear",
            Self::Linear => "linear",
        }
    }
}

/// One TEOAE measurement's stimulus and analysis.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TeoaeParams {
    /// The click's peak-equivalent SPL in the ear canal, dB peSPL (the rms level of the tone
    /// of equal peak-to-peak pressure; 0 to 100; default 80, the clinic's usual level).
    pub level_db_pespl: f64,
    /// How the clicks of a group are weighted (default nonlinear).
    pub mode: ClickMode,
    /// The click's duration, s (a Hann pulse; default 100 µs; 2 steps to 1 ms).
    pub click_s: f64,
    /// One click per frame, s (default 0.02; 0.01 to 0.1).
    pub frame_s: f64,
    /// Where the analysed part of a frame starts after the click's onset, s (default 2.5 ms;
    /// from 1 ms to half the frame).
    pub window_start_s: f64,
    /// Groups of four frames played before the buffers (default 3; 1 to 20).
    pub warmup_groups: usize,
}

impl Default for TeoaeParams {
    fn default() -> Self {
        Self {
            level_db_pespl: 80.0,
            mode: ClickMode::Nonlinear,
            click_s: 100e-6,
            frame_s: 0.02,
            window_start_s: 2.5e-3,
            warmup_groups: 3,
        }
    }
}

/// The half-octave bands' centres, Hz.
pub const BAND_CENTRES_HZ: [f64; 5] = [1000.0, 1414.0, 2000.0, 2828.0, 4000.0];
/// The overall band, Hz.
pub const OVERALL_HZ: [f64; 2] = [500.0, 5000.0];
/// Frames in a group.
const GROUP: usize = 4;
/// The raised-cosine edges of the analysis window, s.
const TAPER_S: f64 = 1e-3;

/// One half-octave band of a TEOAE.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Band {
    /// Centre, Hz.
    pub centre_hz: f64,
    /// Edges `[centre / 2^(1/4), centre · 2^(1/4))`, Hz.
    pub edges_hz: [f64; 2],
    /// The response's level in the band, dB re 20 µPa rms.
    pub response_db_spl_rms: f64,
    /// The noise's level in the band, dB re 20 µPa rms.
    pub noise_db_spl_rms: f64,
    /// `response - noise`, dB.
    pub snr_db: f64,
    /// The energy centroid of the band's analytic signal, s after the click's onset.
    pub latency_s: f64,
}

/// The result of [`measure`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Teoae {
    /// The parameters, as measured.
    pub params: TeoaeParams,
    /// The click's peak-to-peak pressure in the ear canal, Pa (linearised model).
    pub click_peak_to_peak_pa: f64,
    /// The probe's source amplitude of the positive click, Pa.
    pub source_peak_pa: f64,
    /// The response `(A + B) / 2` over 0.5–5 kHz, dB re 20 µPa rms.
    pub response_db_spl_rms: f64,
    /// The noise `(A - B) / 2` over 0.5–5 kHz, dB re 20 µPa rms.
    pub noise_db_spl_rms: f64,
    /// The correlation of the windowed buffers A and B, % (100: identical).
    pub reproducibility_pct: f64,
    /// The half-octave bands.
    pub bands: Vec<Band>,
    /// The analysed part of a frame `[t0, t1]`, s after the click's onset.
    pub window_s: [f64; 2],
    /// The mean response `(A + B) / 2` of a frame, Pa: sample `k` after step `k + 1` from the
    /// click's onset (not windowed; not in the JSON).
    #[serde(skip_serializing)]
    pub response_pa: Vec<f64>,
    /// The same limited to 0.5–5 kHz, then windowed, Pa (what is analysed, and what a clinical
    /// device shows; not in the JSON).
    #[serde(skip_serializing)]
    pub response_band_pa: Vec<f64>,
    /// The step, s.
    pub dt_s: f64,
}

fn validate(p: &TeoaeParams, dt_s: f64) -> Result<(), OutOfRange> {
    within("level_db_pespl", p.level_db_pespl, 0.0, 100.0, ">= 0 and <= 100 dB peSPL")?;
    within("frame_s", p.frame_s, 0.01, 0.1, ">= 0.01 and <= 0.1 s")?;
    within("click_s", p.click_s, 2.0 * dt_s, 1e-3, ">= 2 steps and <= 1 ms")?;
    within("window_start_s", p.window_start_s, 1e-3, 0.5 * p.frame_s, ">= 1 ms and <= half of frame_s")?;
    within("window_start_s", p.window_start_s, p.click_s, f64::INFINITY, ">= click_s")?;
    within("warmup_groups", p.warmup_groups as f64, 1.0, 20.0, ">= 1 and <= 20")?;
    Ok(())
}

/// The probe's source pressure of a Hann click of unit amplitude and `click_s`, at `t` s after
/// its onset.
fn click(t: f64, click_s: f64) -> f64 {
    if (0.0..click_s).contains(&t) {
        0.5 * (1.0 - (2.0 * std::f64::consts::PI * t / click_s).cos())
    } else {
        0.0
    }
}

/// Steps `cochlea` through `frames` frames of `frame_steps` with a click of source amplitude
/// `weights[k % 4] · amplitude` Pa at each frame's start; the ear-canal pressure after each
/// step, Pa.
fn play(
    cochlea: &mut Cochlea,
    p: &TeoaeParams,
    amplitude: f64,
    weights: [f64; 4],
    frames: usize,
    frame_steps: usize,
) -> Result<Vec<f64>, OaeError> {
    let dt = cochlea.dt_s();
    let mut out = Vec::with_capacity(frames * frame_steps);
    let mut buf = Frames::new(cochlea.segments(), frame_steps);
    let mut input = vec![0.0; frame_steps];
    for f in 0..frames {
        let a = amplitude * weights[f % GROUP];
        for (k, v) in input.iter_mut().enumerate() {
            // Step k ends at (k + 1) dt after the frame's start; the input is the source then.
            *v = STAPES_VELOCITY_PER_PA * a * click((k + 1) as f64 * dt, p.click_s);
        }
        cochlea.step_block(&input, &mut buf)?;
        out.extend((0..frame_steps).map(|k| buf.ear_canal_pressure(k)));
    }
    Ok(out)
}

/// Plays the click train of `p` into `config`'s two-port middle ear and analyses the
/// ear-canal pressure (see the module's documentation). `config.input` is ignored.
pub fn measure(config: &CochleaConfig, p: &TeoaeParams) -> Result<Teoae, OaeError> {
    let mut config = config.clone();
    if config.params.stapes != Stapes::TwoPort {
        return Err(OaeError::NoReversePath(config.params.stapes));
    }
    config.input = StapesInput::Velocity;
    let dt = config.params.dt_s;
    validate(p, dt)?;
    let frame_steps = (p.frame_s / dt).round() as usize;
    let start = ((p.window_start_s / dt).round() as usize).min(frame_steps);
    // The calibration: the linearised model's ear-canal click for a unit source.
    let mut lin = config.clone();
    if lin.met == Met::Boltzmann {
        lin.met = Met::Linear;
    }
    let mut lin = Cochlea::new(lin)?;
    let unit = play(&mut lin, p, 1.0, [1.0; 4], 1, frame_steps)?;
    let (lo, hi) = unit[..start].iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
    let unit_pp = hi - lo;
    let wanted_pp = 2.0 * std::f64::consts::SQRT_2 * db_spl_to_pa(p.level_db_pespl);
    let amplitude = wanted_pp / unit_pp;
    if !(amplitude.is_finite() && amplitude > 0.0) {
        return Err(OaeError::Param(OutOfRange::new(
            "click_s",
            p.click_s,
            "a click the ear canal sees (its pressure was 0)",
        )));
    }
    let mut cochlea = Cochlea::new(config)?;
    let recorded = play(&mut cochlea, p, amplitude, p.mode.weights(), GROUP * (p.warmup_groups + 2), frame_steps)?;
    let buffer = |g: usize| -> Vec<f64> {
        (0..frame_steps)
            .map(|k| (0..GROUP).map(|f| recorded[(g * GROUP + f) * frame_steps + k]).sum::<f64>() / GROUP as f64)
            .collect()
    };
    let (a, b) = (buffer(p.warmup_groups), buffer(p.warmup_groups + 1));
    let response: Vec<f64> = a.iter().zip(&b).map(|(x, y)| 0.5 * (x + y)).collect();
    let noise: Vec<f64> = a.iter().zip(&b).map(|(x, y)| 0.5 * (x - y)).collect();
    // Filter, then window (as a clinical device does): each mean frame is one period of the
    // train's periodic response, so its DFT has no leakage, and the band 0.5–5 kHz is cut
    // from it exactly. Windowing first would spread the large sub-0.5 kHz part of the derived
    // response (the MET's rectified, slow residual) into the band through the window's edges.
    let f_max = OVERALL_HZ[1] * 2f64.powf(0.25);
    let window = analysis_window(frame_steps, start, dt);
    let prepared = |x: &[f64]| -> Vec<f64> {
        let band = Spectrum::new(x, dt, f_max).analytic(OVERALL_HZ);
        band.iter().zip(&window).map(|(a, w)| a.re * w).collect()
    };
    let (wr, wn, wa, wb) = (prepared(&response), prepared(&noise), prepared(&a), prepared(&b));
    let spectrum_r = Spectrum::new(&wr, dt, f_max);
    let spectrum_n = Spectrum::new(&wn, dt, f_max);
    let bands = BAND_CENTRES_HZ
        .iter()
        .map(|&c| {
            let edges = [c / 2f64.powf(0.25), c * 2f64.powf(0.25)];
            let (r, n) = (spectrum_r.rms_db(edges), spectrum_n.rms_db(edges));
            Band {
                centre_hz: c,
                edges_hz: edges,
                response_db_spl_rms: r,
                noise_db_spl_rms: n,
                snr_db: r - n,
                latency_s: spectrum_r.centroid_s(edges),
            }
        })
        .collect();
    let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(u, v)| u * v).sum::<f64>();
    let reproducibility = 100.0 * dot(&wa, &wb) / (dot(&wa, &wa) * dot(&wb, &wb)).sqrt();
    Ok(Teoae {
        params: *p,
        click_peak_to_peak_pa: unit_pp * amplitude,
        source_peak_pa: amplitude,
        response_db_spl_rms: spectrum_r.rms_db(OVERALL_HZ),
        noise_db_spl_rms: spectrum_n.rms_db(OVERALL_HZ),
        reproducibility_pct: if reproducibility.is_finite() { reproducibility } else { 0.0 },
        bands,
        window_s: [start as f64 * dt, frame_steps as f64 * dt],
        response_band_pa: wr,
        response_pa: response,
        dt_s: dt,
    })
}

/// The analysis window of a frame of `n` samples: zero before sample `start`, raised-cosine
/// edges of [`TAPER_S`] at both ends of the rest, one between.
fn analysis_window(n: usize, start: usize, dt: f64) -> Vec<f64> {
    let taper = ((TAPER_S / dt).round() as usize).max(1);
    (0..n)
        .map(|k| {
            if k < start {
                return 0.0;
            }
            let (from_start, to_end) = (k - start, n - 1 - k);
            let edge = |j: usize| {
                if j < taper {
                    0.5 * (1.0 - (std::f64::consts::PI * j as f64 / taper as f64).cos())
                } else {
                    1.0
                }
            };
            edge(from_start) * edge(to_end)
        })
        .collect()
}

/// The DFT of a frame up to `f_max` as complex amplitudes re `cos` ([`super::amplitude`]:
/// `A_k = (2 / n) Σ_j x_j e^{-i 2π k j / n}`, bins of `1 / T`), with the sampling step for the
/// band signals.
struct Spectrum {
    /// `A_k` of bins 0, 1, … up to `f_max`.
    bins: Vec<c64>,
    n: usize,
    dt: f64,
}

impl Spectrum {
    fn new(x: &[f64], dt: f64, f_max: f64) -> Self {
        let n = x.len();
        let df = 1.0 / (n as f64 * dt);
        let kmax = ((f_max / df).ceil() as usize).min(n / 2);
        let bins = (0..=kmax).map(|k| super::amplitude(x, 0.0, dt, k as f64 * df)).collect();
        Self { bins, n, dt }
    }

    /// The bins in `[lo, hi)` Hz.
    fn band(&self, [lo, hi]: [f64; 2]) -> impl Iterator<Item = (usize, c64)> + '_ {
        let df = 1.0 / (self.n as f64 * self.dt);
        self.bins
            .iter()
            .copied()
            .enumerate()
            .filter(move |&(k, _)| k > 0 && k as f64 * df >= lo && (k as f64 * df) < hi)
    }

    /// The rms over the frame of the frame's part in `[lo, hi)` (Parseval: `|A_k|² / 2` a
    /// bin), in dB re 20 µPa rms.
    fn rms_db(&self, edges: [f64; 2]) -> f64 {
        let ms: f64 = self.band(edges).map(|(_, a)| 0.5 * a.norm_sqr()).sum();
        20.0 * (ms.sqrt() / REFERENCE_PRESSURE_PA).log10()
    }

    /// The analytic signal of the band `[lo, hi)`, `a_j = Σ_k A_k e^{i 2π k j / n}` over its
    /// bins (its real part is the band's part of the frame).
    fn analytic(&self, edges: [f64; 2]) -> Vec<c64> {
        let bins: Vec<(usize, c64)> = self.band(edges).collect();
        (0..self.n)
            .map(|j| {
                bins.iter()
                    .map(|&(k, a)| {
                        let (s, c) = (2.0 * std::f64::consts::PI * ((k * j) % self.n) as f64 / self.n as f64).sin_cos();
                        a * c64::new(c, s)
                    })
                    .sum()
            })
            .collect()
    }

    /// The energy centroid of the analytic signal of the band `[lo, hi)`, s.
    fn centroid_s(&self, edges: [f64; 2]) -> f64 {
        let (mut num, mut den) = (0.0, 0.0);
        for (j, a) in self.analytic(edges).into_iter().enumerate() {
            let e = a.norm_sqr();
            num += e * j as f64 * self.dt;
            den += e;
        }
        if den > 0.0 {
            num / den
        } else {
            f64::NAN
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tone burst's band level and latency come out of the analysis as constructed: a
    /// 2 kHz tone of 1 Pa amplitude under a Gaussian envelope centred at 8 ms.
    #[test]
    fn the_analysis_reads_a_known_burst() {
        let dt = 1e-5;
        let n = 2000;
        let (t0, sigma) = (8e-3, 1.5e-3);
        let x: Vec<f64> = (0..n)
            .map(|j| {
                let t = j as f64 * dt;
                (-(t - t0).powi(2) / (2.0 * sigma * sigma)).exp() * (2.0 * std::f64::consts::PI * 2000.0 * t).cos()
            })
            .collect();
        let s = Spectrum::new(&x, dt, 6000.0);
        let latency = s.centroid_s([1000.0, 3000.0]);
        assert!((latency - t0).abs() < 0.05e-3, "{latency}");
        // rms of the burst over the frame: sqrt(Σ x² / n).
        let rms = (x.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
        let level = s.rms_db([1000.0, 3000.0]);
        assert!((level - 20.0 * (rms / REFERENCE_PRESSURE_PA).log10()).abs() < 0.05, "{level}");
        // The band's real signal is the burst (its spectrum lies inside the band).
        let back = s.analytic([1000.0, 3000.0]);
        let err = back.iter().zip(&x).map(|(a, v)| (a.re - v).abs()).fold(0.0, f64::max);
        assert!(err < 1e-3, "{err}");
    }

    #[test]
    fn parameters_out_of_range_are_refused_by_name() {
        let bad = [
            TeoaeParams { level_db_pespl: 120.0, ..Default::default() },
            TeoaeParams { frame_s: 0.001, ..Default::default() },
            TeoaeParams { click_s: 1e-6, ..Default::default() },
            TeoaeParams { window_start_s: 0.015, ..Default::default() },
        ];
        for (p, field) in bad.iter().zip(["level_db_pespl", "frame_s", "click_s", "window_start_s"]) {
            let e = validate(p, 1e-5).unwrap_err();
            assert!(e.to_string().contains(field), "{e}");
        }
        assert!(validate(&TeoaeParams::default(), 1e-5).is_ok());
    }
}
