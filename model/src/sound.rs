//! Recorded sound as stapes motion.
//!
//! A [`Sound`] is one channel of ear-canal pressure `p[n]` in pascals at its own sample rate
//! (a WAV file, a bag's audio messages, a microphone). A [`Playback`] turns it into stapes
//! velocity at the model rate:
//!
//! 1. cut: `start_offset_s` into the clip, `duration_s` long (0: to the end of the clip);
//! 2. resample to the model rate `1/dt` with rubato's synchronous FFT resampler (band-limited,
//!    anti-aliased, startup delay trimmed, so sample 0 stays sample 0);
//! 3. scale by `10^(gain_db / 20)`;
//! 4. loop the clip (`looped`) or pad with silence until `duration_s`, and gate the whole
//!    playback with raised-cosine ramps of `ramp_s`;
//! 5. the flat middle ear of [`crate::stimulus`]: `v_st = 1e-4 (m/s)/Pa · p`.
//!
//! Sample scale: integer audio is read as full scale = 1 Pa (94 dB SPL peak), float audio as
//! pascals; `gain_db` sets any other calibration.

use rubato::audioadapter_buffers::direct::InterleavedSlice;
use rubato::{Fft, FixedSync, Resampler, WindowFunction};

use crate::check::OutOfRange;
use crate::stimulus::{Gate, STAPES_VELOCITY_PER_PA};

/// Lowest input sample rate accepted, Hz.
pub const MIN_SAMPLE_RATE_HZ: u32 = 1_000;
/// Highest input sample rate accepted, Hz.
pub const MAX_SAMPLE_RATE_HZ: u32 = 768_000;
/// Longest clip held in memory at the model rate, s (f32: 0.4 MB per second at 100 kHz).
pub const MAX_CLIP_S: f64 = 600.0;
/// Longest playback (looped or padded), s.
pub const MAX_PLAYBACK_S: f64 = 3600.0;

/// Largest sample magnitude a sound may hold, Pa: far beyond any sound (the played level is
/// bounded by [`MAX_PEAK_PA`]), but small enough that the resampler's f32 sums cannot overflow.
pub const MAX_SAMPLE_PA: f32 = 1e30;

/// Largest peak pressure a playback may reach after its gain, Pa: the peak of a 200 dB SPL
/// sine (`20e-6 · 10^(200/20) · √2`), the stimuli's own upper level.
pub const MAX_PEAK_PA: f64 = 2.828_427e5;

/// Bad sound or playback settings.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SoundError {
    /// A number outside its bound.
    #[error(transparent)]
    OutOfRange(#[from] OutOfRange),
    /// A NaN or infinite sample.
    #[error("sample {index} of the sound is not finite ({value})")]
    NotFinite {
        /// Sample index in the clip.
        index: usize,
        /// The value.
        value: f32,
    },
    /// A sample beyond [`MAX_SAMPLE_PA`].
    #[error("sample {index} of the sound is {value:e} Pa: it must be within ±1e30 Pa")]
    Huge {
        /// Sample index in the clip.
        index: usize,
        /// The value, Pa.
        value: f32,
    },
    /// The playback would be louder than [`MAX_PEAK_PA`].
    #[error("the sound peaks at {peak_pa:.4e} Pa after gain_db = {gain_db} dB ({level_db_spl:.1} dB SPL as a sine): it must peak at most at 2.83e5 Pa (200 dB SPL); lower gain_db")]
    TooLoud {
        /// Peak of the clip after the gain, Pa.
        peak_pa: f64,
        /// The gain, dB.
        gain_db: f64,
        /// The level of a sine with that peak, dB SPL.
        level_db_spl: f64,
    },
    /// Nothing left to play after the cut.
    #[error("the sound has no samples after `start_offset` = {start_offset_s} s (it is {length_s} s long)")]
    Empty {
        /// Start offset asked for, s.
        start_offset_s: f64,
        /// Clip length, s.
        length_s: f64,
    },
    /// The resampler refused the rates.
    #[error("cannot resample {from_hz} Hz to {to_hz} Hz: {why}")]
    Resampler {
        /// Input rate, Hz.
        from_hz: u32,
        /// Output rate, Hz.
        to_hz: u32,
        /// The resampler's words.
        why: String,
    },
}

fn out_of_range(field: &'static str, value: f64, bound: impl Into<String>) -> SoundError {
    SoundError::OutOfRange(OutOfRange::new(field, value, bound.into()))
}

/// One channel of ear-canal pressure, Pa, at `sample_rate_hz`.
#[derive(Debug, Clone, PartialEq)]
pub struct Sound {
    sample_rate_hz: u32,
    pressure_pa: Vec<f32>,
}

impl Sound {
    /// A sound from its samples (Pa); the rate must be in
    /// [`MIN_SAMPLE_RATE_HZ`]..=[`MAX_SAMPLE_RATE_HZ`] and every sample finite.
    pub fn new(sample_rate_hz: u32, pressure_pa: Vec<f32>) -> Result<Self, SoundError> {
        if !(MIN_SAMPLE_RATE_HZ..=MAX_SAMPLE_RATE_HZ).contains(&sample_rate_hz) {
            return Err(out_of_range(
                "sample_rate",
                f64::from(sample_rate_hz),
                format!("in {MIN_SAMPLE_RATE_HZ}..={MAX_SAMPLE_RATE_HZ} Hz"),
            ));
        }
        if let Some((index, &value)) = pressure_pa.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(SoundError::NotFinite { index, value });
        }
        if let Some((index, &value)) = pressure_pa.iter().enumerate().find(|(_, v)| v.abs() > MAX_SAMPLE_PA) {
            return Err(SoundError::Huge { index, value });
        }
        Ok(Self { sample_rate_hz, pressure_pa })
    }

    /// Sample rate, Hz.
    pub fn sample_rate_hz(&self) -> u32 {
        self.sample_rate_hz
    }

    /// The samples, Pa.
    pub fn pressure_pa(&self) -> &[f32] {
        &self.pressure_pa
    }

    /// Length, s.
    pub fn duration_s(&self) -> f64 {
        self.pressure_pa.len() as f64 / f64::from(self.sample_rate_hz)
    }

    /// This sound at `to_hz` (band-limited FFT resampling; the same samples when the rates
    /// agree). The output has `ceil(len · to/from)` samples, aligned with the input.
    pub fn resampled(&self, to_hz: u32) -> Result<Sound, SoundError> {
        if to_hz == self.sample_rate_hz || self.pressure_pa.is_empty() {
            return Ok(Sound { sample_rate_hz: to_hz, pressure_pa: self.pressure_pa.clone() });
        }
        let fail = |why: String| SoundError::Resampler { from_hz: self.sample_rate_hz, to_hz, why };
        // rubato trims `fft_size_out / 2` frames of delay, exact only when both FFT sizes are
        // even (an odd size leaves a half-sample shift): use an even number of minimal blocks.
        let (from, to) = (self.sample_rate_hz as usize, to_hz as usize);
        let min_in = from / gcd(from, to);
        let chunk = 2 * 1024_usize.div_ceil(2 * min_in) * min_in;
        let mut fft = Fft::<f32>::new(from, to, chunk, 1, FixedSync::Both).map_err(|e| fail(e.to_string()))?;
        let n = self.pressure_pa.len();
        let input = InterleavedSlice::new(&self.pressure_pa, 1, n).map_err(|e| fail(e.to_string()))?;
        let out = fft.process_all(&input, n, None).map_err(|e| fail(e.to_string()))?;
        let pressure_pa = out.take_data();
        if let Some((index, &value)) = pressure_pa.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(SoundError::NotFinite { index, value });
        }
        Ok(Sound { sample_rate_hz: to_hz, pressure_pa })
    }
}

fn gcd(a: usize, b: usize) -> usize {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// How to play a [`Sound`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaybackSpec {
    /// Where to start in the clip, s (≥ 0).
    pub start_offset_s: f64,
    /// How long to play, s; 0 plays the clip once from `start_offset_s` to its end.
    pub duration_s: f64,
    /// Gain, dB (pressure scale `10^(gain_db/20)`), in −120..=120.
    pub gain_db: f64,
    /// Repeat the clip until `duration_s` (otherwise silence after the clip's end).
    pub looped: bool,
    /// Raised-cosine onset and offset ramps of the whole playback, s.
    pub ramp_s: f64,
}

impl Default for PlaybackSpec {
    fn default() -> Self {
        Self { start_offset_s: 0.0, duration_s: 0.0, gain_db: 0.0, looped: false, ramp_s: 0.0 }
    }
}

impl PlaybackSpec {
    /// Checks the ranges (every bound named).
    pub fn validate(&self) -> Result<(), SoundError> {
        let finite = |field, v: f64, ok: bool, bound: &str| {
            if ok && v.is_finite() {
                Ok(())
            } else {
                Err(out_of_range(field, v, bound))
            }
        };
        finite("start_offset", self.start_offset_s, self.start_offset_s >= 0.0, ">= 0 s")?;
        finite(
            "duration",
            self.duration_s,
            (0.0..=MAX_PLAYBACK_S).contains(&self.duration_s),
            ">= 0 and <= 3600 s (0: to the end of the clip)",
        )?;
        finite("gain_db", self.gain_db, (-120.0..=120.0).contains(&self.gain_db), "in -120..=120 dB")?;
        finite("ramp_duration", self.ramp_s, self.ramp_s >= 0.0, ">= 0 s")
    }
}

/// A sound ready to stream as stapes velocity at the model rate.
#[derive(Debug, Clone)]
pub struct Playback {
    /// The cut, resampled, scaled clip: stapes velocity, m/s.
    velocity_m_per_s: Vec<f32>,
    /// Samples in the whole playback.
    samples: u64,
    looped: bool,
    gate: Gate,
    dt_s: f64,
}

impl Playback {
    /// Prepares `sound` for a model running at `model_rate_hz` (must be a whole number of Hz).
    pub fn new(sound: &Sound, model_rate_hz: f64, spec: &PlaybackSpec) -> Result<Self, SoundError> {
        spec.validate()?;
        let rounded = model_rate_hz.round();
        if !(model_rate_hz.is_finite() && (rounded - model_rate_hz).abs() < 1e-6 && (1.0..=1e8).contains(&rounded)) {
            return Err(out_of_range("model_rate", model_rate_hz, "a whole number of Hz in 1..=1e8"));
        }
        let to_hz = rounded as u32;
        let rate_in = f64::from(sound.sample_rate_hz);
        let first = (spec.start_offset_s * rate_in).round() as usize;
        let all = sound.pressure_pa.len();
        if first >= all {
            return Err(SoundError::Empty { start_offset_s: spec.start_offset_s, length_s: sound.duration_s() });
        }
        // The clip: to the end, or just what `duration` needs when the playback is shorter.
        let wanted = if spec.duration_s > 0.0 { (spec.duration_s * rate_in).ceil() as usize } else { usize::MAX };
        let last = all.min(first.saturating_add(wanted));
        let clip_s = (last - first) as f64 / rate_in;
        if clip_s > MAX_CLIP_S {
            return Err(out_of_range(
                "duration",
                clip_s,
                format!("at most {MAX_CLIP_S} s of the clip at a time (set duration, or loop a shorter cut)"),
            ));
        }
        let cut = Sound { sample_rate_hz: sound.sample_rate_hz, pressure_pa: sound.pressure_pa[first..last].to_vec() };
        let gain = 10f64.powf(spec.gain_db / 20.0);
        let peak_pa = gain * f64::from(cut.pressure_pa.iter().fold(0.0_f32, |m, v| m.max(v.abs())));
        if peak_pa > MAX_PEAK_PA {
            let level_db_spl = 20.0 * (peak_pa / std::f64::consts::SQRT_2 / 20e-6).log10();
            return Err(SoundError::TooLoud { peak_pa, gain_db: spec.gain_db, level_db_spl });
        }
        let resampled = cut.resampled(to_hz)?;
        let scale = (STAPES_VELOCITY_PER_PA * gain) as f32;
        let mut velocity_m_per_s = resampled.pressure_pa;
        // Exactly the clip's length at the new rate (the resampler rounds up).
        velocity_m_per_s.truncate(((last - first) as f64 * f64::from(to_hz) / rate_in).round().max(1.0) as usize);
        velocity_m_per_s.iter_mut().for_each(|v| *v *= scale);
        let samples = if spec.duration_s > 0.0 {
            (spec.duration_s * f64::from(to_hz)).round().max(1.0) as u64
        } else {
            velocity_m_per_s.len() as u64
        };
        let dt_s = 1.0 / f64::from(to_hz);
        let total_s = samples as f64 * dt_s;
        if 2.0 * spec.ramp_s > total_s {
            return Err(out_of_range("ramp_duration", spec.ramp_s, format!("<= half the playback ({total_s} s)")));
        }
        let gate = Gate { duration_s: total_s, onset_s: spec.ramp_s, offset_s: spec.ramp_s };
        Ok(Self { velocity_m_per_s, samples, looped: spec.looped, gate, dt_s })
    }

    /// Samples in the whole playback (at the model rate).
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// The clip after cutting and resampling: stapes velocity, m/s.
    pub fn clip_velocity_m_per_s(&self) -> &[f32] {
        &self.velocity_m_per_s
    }

    /// Writes stapes velocity (m/s) for samples `start .. start + out.len()`; zero past the end.
    pub fn render_velocity_into(&self, start: u64, out: &mut [f64]) {
        let len = self.velocity_m_per_s.len() as u64;
        for (i, o) in out.iter_mut().enumerate() {
            let n = start + i as u64;
            let k = if self.looped { n % len } else { n };
            *o = if n >= self.samples || k >= len {
                0.0
            } else {
                let (w, _) = self.gate.at(n as f64 * self.dt_s);
                w * f64::from(self.velocity_m_per_s[k as usize])
            };
        }
    }
}

/// The frequency (Hz) that carries the most power in `x` sampled at `rate_hz`: the largest bin
/// of the Hann-windowed power spectrum (zero-padded to at least 4× the length, a power of two),
/// refined by a parabola through the log power of it and its neighbours. None for silence or
/// fewer than 16 samples.
pub fn dominant_frequency_hz(x: &[f32], rate_hz: f64) -> Option<f64> {
    use realfft::RealFftPlanner;
    let n = x.len();
    if n < 16 || rate_hz.is_nan() || rate_hz <= 0.0 {
        return None;
    }
    let len = (4 * n).next_power_of_two();
    let mut input = vec![0.0f64; len];
    for (i, (o, &v)) in input.iter_mut().zip(x).enumerate() {
        let w = 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / (n - 1) as f64).cos();
        *o = w * f64::from(v);
    }
    let fft = RealFftPlanner::<f64>::new().plan_fft_forward(len);
    let mut spectrum = fft.make_output_vec();
    fft.process(&mut input, &mut spectrum).ok()?;
    let power: Vec<f64> = spectrum.iter().map(|c| c.norm_sqr()).collect();
    let k = (1..power.len()).fold(1, |b, k| if power[k] > power[b] { k } else { b });
    if power[k] <= 0.0 {
        return None;
    }
    let shift = if k + 1 < power.len() && power[k - 1] > 0.0 && power[k + 1] > 0.0 {
        let (a, b, c) = (power[k - 1].ln(), power[k].ln(), power[k + 1].ln());
        let d = a - 2.0 * b + c;
        if d < 0.0 {
            0.5 * (a - c) / d
        } else {
            0.0
        }
    } else {
        0.0
    };
    Some((k as f64 + shift) * rate_hz / len as f64)
}

/// Live sound resampled as it arrives: pressure chunks (Pa) at `from_hz` in, samples at `to_hz`
/// out, in order, with the resampler's start-up delay dropped so that output sample `k` is the
/// input at time `k / to_hz`. Band-limited like [`Sound::resampled`] (rubato's FFT resampler,
/// fixed input blocks); output lags the input by up to one block.
pub struct StreamResampler {
    fft: Option<Fft<f32>>,
    pending: Vec<f32>,
    block: Vec<f32>,
    out: Vec<f32>,
    skip: usize,
}

impl std::fmt::Debug for StreamResampler {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StreamResampler").field("pending", &self.pending.len()).field("skip", &self.skip).finish()
    }
}

impl StreamResampler {
    /// `from_hz` in [`MIN_SAMPLE_RATE_HZ`]..=[`MAX_SAMPLE_RATE_HZ`] to `to_hz`.
    pub fn new(from_hz: u32, to_hz: u32) -> Result<Self, SoundError> {
        Sound::new(from_hz, Vec::new())?;
        if from_hz == to_hz {
            return Ok(Self { fft: None, pending: Vec::new(), block: Vec::new(), out: Vec::new(), skip: 0 });
        }
        let fail = |why: String| SoundError::Resampler { from_hz, to_hz, why };
        let (from, to) = (from_hz as usize, to_hz as usize);
        let min_in = from / gcd(from, to);
        // Even FFT sizes (see `Sound::resampled`), blocks of about 10 ms.
        let chunk = 2 * (from / 100).max(1).div_ceil(2 * min_in) * min_in;
        // One sub-chunk, so the FFT block is `chunk` itself (an even number of minimal blocks).
        let fft = Fft::<f32>::new_custom(from, to, chunk, 1, 1, WindowFunction::BlackmanHarris2, FixedSync::Input)
            .map_err(|e| fail(e.to_string()))?;
        let skip = fft.output_delay();
        let block = vec![0.0; fft.output_frames_max()];
        Ok(Self { fft: Some(fft), pending: Vec::new(), block, out: Vec::new(), skip })
    }

    /// Takes `pressure_pa`; returns what is ready at the output rate.
    pub fn push(&mut self, pressure_pa: &[f32]) -> &[f32] {
        self.out.clear();
        let Some(fft) = self.fft.as_mut() else {
            self.out.extend_from_slice(pressure_pa);
            return &self.out;
        };
        // Non-finite or absurd samples (beyond ±1e30 Pa, which would overflow the FFT) are
        // silence; the caller checks levels before it pushes.
        self.pending.extend(pressure_pa.iter().map(|v| if v.abs() <= MAX_SAMPLE_PA { *v } else { 0.0 }));
        loop {
            let need = fft.input_frames_next();
            if self.pending.len() < need {
                break;
            }
            let capacity = self.block.len();
            let (Ok(input), Ok(mut output)) = (
                InterleavedSlice::new(&self.pending[..need], 1, need),
                InterleavedSlice::new_mut(&mut self.block, 1, capacity),
            ) else {
                break;
            };
            let Ok((_, written)) = fft.process_into_buffer(&input, &mut output, None) else { break };
            let drop = self.skip.min(written);
            self.skip -= drop;
            self.out.extend_from_slice(&self.block[drop..written]);
            self.pending.drain(..need);
        }
        &self.out
    }
}
