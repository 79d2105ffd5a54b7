//! Stimuli as stapes motion, and the level conversions.
//!
//! The middle ear is taken as flat: stapes velocity `v_st = 1e-4 m/s per Pa` of ear-canal
//! pressure, so `v_st = 2e-9 m/s · 10^(L / 20)` for a level of `L` dB SPL. Levels of tones,
//! chirps and clicks refer to the **amplitude** (peak) of the waveform (20 µPa amplitude at
//! 0 dB), as in the model's sources; the level of noise refers to its RMS value.

use crate::check::{check, OutOfRange};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

use crate::active::StapesInput;

/// Reference pressure of the dB SPL scale, Pa.
pub const REFERENCE_PRESSURE_PA: f64 = 20e-6;
/// Middle-ear transfer: stapes velocity per ear-canal pressure, (m/s)/Pa.
pub const STAPES_VELOCITY_PER_PA: f64 = 1e-4;

/// `p = 20 µPa · 10^(L/20)`, the pressure (Pa) of a level in dB SPL.
pub fn db_spl_to_pa(level_db_spl: f64) -> f64 {
    REFERENCE_PRESSURE_PA * 10f64.powf(level_db_spl / 20.0)
}

/// `L = 20 log10(p / 20 µPa)`, the level in dB SPL of a pressure in Pa.
pub fn pa_to_db_spl(pressure_pa: f64) -> f64 {
    20.0 * (pressure_pa / REFERENCE_PRESSURE_PA).log10()
}

/// `v_st = 2e-9 m/s · 10^(L/20)`: stapes velocity (m/s) of a level in dB SPL.
pub fn db_spl_to_stapes_velocity(level_db_spl: f64) -> f64 {
    STAPES_VELOCITY_PER_PA * db_spl_to_pa(level_db_spl)
}

/// The level in dB SPL that drives the stapes at `velocity_m_per_s`.
pub fn stapes_velocity_to_db_spl(velocity_m_per_s: f64) -> f64 {
    pa_to_db_spl(velocity_m_per_s / STAPES_VELOCITY_PER_PA)
}

/// A bad stimulus description.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StimulusError {
    /// A number outside its bound.
    #[error("stimulus field {0}")]
    OutOfRange(#[from] OutOfRange),
}

/// A raised-cosine gate: onset ramp `(1 - cos(π t / τ_on)) / 2`, a plateau, and an offset ramp
/// mirrored at the end; zero outside `[0, duration]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gate {
    /// Total duration in seconds (`f64::INFINITY` for an ungated stream).
    pub duration_s: f64,
    /// Onset ramp in seconds (default 2.5 ms).
    pub onset_s: f64,
    /// Offset ramp in seconds (0: the signal stops at `duration_s` without a ramp).
    pub offset_s: f64,
}

impl Gate {
    /// The envelope `w(t)` and its derivative `w'(t)` (1/s).
    pub fn at(&self, t: f64) -> (f64, f64) {
        if t < 0.0 || t > self.duration_s {
            return (0.0, 0.0);
        }
        let ramp = |u: f64, tau: f64| (0.5 * (1.0 - (PI * u / tau).cos()), 0.5 * PI / tau * (PI * u / tau).sin());
        if self.onset_s > 0.0 && t < self.onset_s {
            return ramp(t, self.onset_s);
        }
        let to_end = self.duration_s - t;
        if self.offset_s > 0.0 && to_end < self.offset_s {
            let (w, dw) = ramp(to_end, self.offset_s);
            return (w, -dw);
        }
        (1.0, 0.0)
    }

    fn validate(&self) -> Result<(), StimulusError> {
        check("duration_s", 1.0, self.duration_s > 0.0, "> 0 s")?;
        check(
            "onset_s",
            self.onset_s,
            self.onset_s >= 0.0 && self.onset_s <= self.duration_s,
            ">= 0 and <= duration_s",
        )?;
        check(
            "offset_s",
            self.offset_s,
            self.offset_s >= 0.0 && self.onset_s + self.offset_s <= self.duration_s,
            ">= 0 and onset_s + offset_s <= duration_s",
        )?;
        Ok(())
    }
}

/// A stimulus, rendered as stapes motion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Stimulus {
    /// `v(t) = V w(t) sin(2π f t + φ)`, `V` from the level map.
    Tone {
        /// Frequency, Hz.
        frequency_hz: f64,
        /// Level (amplitude), dB SPL.
        level_db_spl: f64,
        /// Starting phase, rad.
        phase_rad: f64,
        /// Gate.
        gate: Gate,
    },
    /// The sum of two tones (for distortion products), both under the same gate.
    TwoTone {
        /// Frequencies f1 and f2, Hz.
        frequency_hz: [f64; 2],
        /// Levels L1 and L2, dB SPL.
        level_db_spl: [f64; 2],
        /// Gate.
        gate: Gate,
    },
    /// A rectangular condensation click: stapes velocity `+V` for `width_s`, starting at
    /// `delay_s`. The level is peak-equivalent.
    Click {
        /// Peak-equivalent level, dB SPL.
        level_db_spl: f64,
        /// Pulse width, s (default 100 µs).
        width_s: f64,
        /// Onset time, s.
        delay_s: f64,
    },
    /// Logarithmic sweep from `start_hz` to `end_hz` over the gate's duration:
    /// `φ(t) = 2π f0 T / ln(f1/f0) (e^{t ln(f1/f0) / T} - 1)`.
    Chirp {
        /// Start frequency, Hz.
        start_hz: f64,
        /// End frequency, Hz.
        end_hz: f64,
        /// Level (amplitude), dB SPL.
        level_db_spl: f64,
        /// Gate (its duration is the sweep time).
        gate: Gate,
    },
    /// Gaussian white noise, reproducible from `seed` (counter-based: sample `n` depends only
    /// on `seed` and `n`). The level is RMS.
    Noise {
        /// RMS level, dB SPL.
        level_db_spl: f64,
        /// Seed.
        seed: u64,
        /// Gate.
        gate: Gate,
    },
}

/// `splitmix64`, the finaliser used as a counter-based generator.
pub(crate) fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A standard normal deviate for sample `n` of stream `seed` (Box–Muller).
fn gaussian(seed: u64, n: u64) -> f64 {
    let a = splitmix64(seed ^ splitmix64(n.wrapping_mul(2)));
    let b = splitmix64(seed ^ splitmix64(n.wrapping_mul(2) + 1));
    let u1 = ((a >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
    let u2 = (b >> 11) as f64 / (1u64 << 53) as f64;
    (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
}

impl Stimulus {
    /// A tone of `duration_s` with 2.5 ms raised-cosine onset and no offset ramp.
    pub fn tone(frequency_hz: f64, level_db_spl: f64, duration_s: f64) -> Self {
        Self::Tone {
            frequency_hz,
            level_db_spl,
            phase_rad: 0.0,
            gate: Gate { duration_s, onset_s: 2.5e-3_f64.min(duration_s), offset_s: 0.0 },
        }
    }

    /// A 100 µs click at `delay_s`.
    pub fn click(level_db_spl: f64, delay_s: f64) -> Self {
        Self::Click { level_db_spl, width_s: 100e-6, delay_s }
    }

    /// Checks every field; the error names field, value and bound.
    pub fn validate(&self) -> Result<(), StimulusError> {
        // Below -100 dB SPL a tone is under 2e-10 Pa: nothing the model resolves, and a typo
        // more likely than a stimulus.
        let level = |v: f64| check("level_db_spl", v, (-100.0..=200.0).contains(&v), "in -100..=200 dB SPL");
        let freq = |v: f64| check("frequency_hz", v, v > 0.0 && v <= 1e6, "> 0 and <= 1e6 Hz");
        match self {
            Self::Tone { frequency_hz, level_db_spl, phase_rad, gate } => {
                freq(*frequency_hz)?;
                level(*level_db_spl)?;
                check("phase_rad", *phase_rad, true, "finite")?;
                gate.validate()
            }
            Self::TwoTone { frequency_hz, level_db_spl, gate } => {
                frequency_hz.iter().try_for_each(|f| freq(*f))?;
                level_db_spl.iter().try_for_each(|l| level(*l))?;
                gate.validate()
            }
            Self::Click { level_db_spl, width_s, delay_s } => {
                level(*level_db_spl)?;
                check("width_s", *width_s, *width_s > 0.0, "> 0 s")?;
                Ok(check("delay_s", *delay_s, *delay_s >= 0.0, ">= 0 s")?)
            }
            Self::Chirp { start_hz, end_hz, level_db_spl, gate } => {
                check("start_hz", *start_hz, *start_hz > 0.0, "> 0 Hz")?;
                check("end_hz", *end_hz, *end_hz > 0.0, "> 0 Hz")?;
                level(*level_db_spl)?;
                check("gate.duration_s", gate.duration_s, gate.duration_s.is_finite(), "finite for a chirp")?;
                gate.validate()
            }
            Self::Noise { level_db_spl, gate, .. } => {
                level(*level_db_spl)?;
                gate.validate()
            }
        }
    }

    /// Stapes velocity (m/s) and, where the waveform is smooth, its exact derivative (m/s²) at
    /// sample `n` of a stream sampled every `dt_s` (`t = n dt`).
    fn velocity_and_acceleration(&self, n: u64, dt_s: f64) -> (f64, Option<f64>) {
        let t = n as f64 * dt_s;
        let tone = |f: f64, l: f64, phi: f64, gate: &Gate| {
            let v = db_spl_to_stapes_velocity(l);
            let (w, dw) = gate.at(t);
            let (s, c) = (2.0 * PI * f * t + phi).sin_cos();
            (v * w * s, v * (dw * s + w * 2.0 * PI * f * c))
        };
        match self {
            Self::Tone { frequency_hz, level_db_spl, phase_rad, gate } => {
                let (v, a) = tone(*frequency_hz, *level_db_spl, *phase_rad, gate);
                (v, Some(a))
            }
            Self::TwoTone { frequency_hz, level_db_spl, gate } => {
                let (v1, a1) = tone(frequency_hz[0], level_db_spl[0], 0.0, gate);
                let (v2, a2) = tone(frequency_hz[1], level_db_spl[1], 0.0, gate);
                (v1 + v2, Some(a1 + a2))
            }
            Self::Click { level_db_spl, width_s, delay_s } => {
                let on = t >= *delay_s && t < delay_s + width_s;
                (if on { db_spl_to_stapes_velocity(*level_db_spl) } else { 0.0 }, None)
            }
            Self::Chirp { start_hz, end_hz, level_db_spl, gate } => {
                let v = db_spl_to_stapes_velocity(*level_db_spl);
                let (w, dw) = gate.at(t);
                let big_t = gate.duration_s;
                let rate = (end_hz / start_hz).ln() / big_t;
                let (phi, f) = if rate.abs() < 1e-12 {
                    (2.0 * PI * start_hz * t, *start_hz)
                } else {
                    (2.0 * PI * start_hz / rate * ((rate * t).exp() - 1.0), start_hz * (rate * t).exp())
                };
                let (s, c) = phi.sin_cos();
                (v * w * s, Some(v * (dw * s + w * 2.0 * PI * f * c)))
            }
            Self::Noise { level_db_spl, seed, gate } => {
                let (w, _) = gate.at(t);
                (db_spl_to_stapes_velocity(*level_db_spl) * w * gaussian(*seed, n), None)
            }
        }
    }

    /// Renders samples `start .. start + out.len()` of the stimulus as the stapes quantity
    /// `kind`, sampled every `dt_s`. Acceleration is exact for tones and chirps and a backward
    /// difference of the velocity otherwise; displacement is the trapezoidal integral of the
    /// velocity from `t = 0`.
    pub fn render_into(&self, kind: StapesInput, dt_s: f64, start: u64, out: &mut [f64]) -> Result<(), StimulusError> {
        self.validate()?;
        check("dt_s", dt_s, dt_s > 0.0, "> 0 s")?;
        match kind {
            StapesInput::Velocity => {
                for (k, o) in out.iter_mut().enumerate() {
                    *o = self.velocity_and_acceleration(start + k as u64, dt_s).0;
                }
            }
            StapesInput::Acceleration => {
                for (k, o) in out.iter_mut().enumerate() {
                    let n = start + k as u64;
                    let (v, a) = self.velocity_and_acceleration(n, dt_s);
                    *o = match a {
                        Some(a) => a,
                        None if n == 0 => v / dt_s,
                        None => (v - self.velocity_and_acceleration(n - 1, dt_s).0) / dt_s,
                    };
                }
            }
            StapesInput::Displacement => {
                let mut x = 0.0;
                let mut v_prev = 0.0;
                for n in 0..start + out.len() as u64 {
                    let v = self.velocity_and_acceleration(n, dt_s).0;
                    if n > 0 {
                        x += 0.5 * dt_s * (v + v_prev);
                    }
                    v_prev = v;
                    if n >= start {
                        out[(n - start) as usize] = x;
                    }
                }
            }
        }
        Ok(())
    }

    /// The first `samples` samples as the stapes quantity `kind`.
    pub fn render(&self, kind: StapesInput, dt_s: f64, samples: usize) -> Result<Vec<f64>, StimulusError> {
        let mut out = vec![0.0; samples];
        self.render_into(kind, dt_s, 0, &mut out)?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn level_map() {
        assert!((db_spl_to_pa(0.0) - 20e-6).abs() < 1e-18);
        assert!((db_spl_to_pa(94.0) - 1.0024).abs() < 1e-3);
        assert!((db_spl_to_stapes_velocity(0.0) - 2e-9).abs() < 1e-21);
        assert!((stapes_velocity_to_db_spl(2e-6) - 60.0).abs() < 1e-9);
        assert!((pa_to_db_spl(db_spl_to_pa(37.5)) - 37.5).abs() < 1e-12);
    }

    #[test]
    fn tone_acceleration_is_the_derivative_of_velocity() {
        let s = Stimulus::tone(1000.0, 60.0, 0.01);
        let dt = 1e-6;
        let v = s.render(StapesInput::Velocity, dt, 10_000).unwrap();
        let a = s.render(StapesInput::Acceleration, dt, 10_000).unwrap();
        let amp = db_spl_to_stapes_velocity(60.0) * 2.0 * PI * 1000.0;
        for n in 1..9_999 {
            let fd = (v[n + 1] - v[n - 1]) / (2.0 * dt);
            assert!((fd - a[n]).abs() < 1e-4 * amp, "n = {n}: {fd} vs {}", a[n]);
        }
        // Plateau amplitude.
        let peak = v[5000..].iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!((peak - 2e-6).abs() < 1e-9);
    }

    #[test]
    fn chirp_sweeps_logarithmically_and_two_tones_add() {
        let gate = Gate { duration_s: 0.1, onset_s: 0.0, offset_s: 0.0 };
        let chirp = Stimulus::Chirp { start_hz: 500.0, end_hz: 8000.0, level_db_spl: 60.0, gate };
        let dt = 1e-6;
        let v = chirp.render(StapesInput::Velocity, dt, 100_000).unwrap();
        // Zero crossings per millisecond measure the instantaneous frequency: 500 Hz at the
        // start, 2 kHz half-way (the geometric mean), 8 kHz at the end.
        let rate = |from: usize| {
            let n = (from..from + 1000).filter(|&i| v[i] <= 0.0 && v[i + 1] > 0.0).count();
            n as f64 / 1e-3
        };
        assert!((rate(0) - 500.0).abs() <= 1000.0);
        assert!((rate(50_000) - 2000.0).abs() <= 1000.0);
        assert!((rate(98_000) - 8000.0).abs() <= 1000.0);
        // A two-tone complex is the sum of its tones.
        let g = Gate { duration_s: 0.01, onset_s: 2.5e-3, offset_s: 0.0 };
        let two = Stimulus::TwoTone { frequency_hz: [1000.0, 1200.0], level_db_spl: [60.0, 50.0], gate: g };
        let a = Stimulus::Tone { frequency_hz: 1000.0, level_db_spl: 60.0, phase_rad: 0.0, gate: g };
        let b = Stimulus::Tone { frequency_hz: 1200.0, level_db_spl: 50.0, phase_rad: 0.0, gate: g };
        for kind in [StapesInput::Velocity, StapesInput::Acceleration] {
            let (s, x, y) = (
                two.render(kind, 1e-5, 1000).unwrap(),
                a.render(kind, 1e-5, 1000).unwrap(),
                b.render(kind, 1e-5, 1000).unwrap(),
            );
            for i in 0..1000 {
                assert!((s[i] - x[i] - y[i]).abs() <= 1e-12 * x[i].abs().max(1e-9));
            }
        }
        // A click is a rectangular velocity pulse of its width.
        let click = Stimulus::click(60.0, 1e-3).render(StapesInput::Velocity, 1e-5, 300).unwrap();
        assert_eq!(click.iter().filter(|v| **v > 0.0).count(), 10);
        assert!((click[100] - 2e-6).abs() < 1e-18);
    }

    #[test]
    fn noise_is_reproducible_and_has_its_rms() {
        let gate = Gate { duration_s: f64::INFINITY, onset_s: 0.0, offset_s: 0.0 };
        let s = Stimulus::Noise { level_db_spl: 60.0, seed: 7, gate };
        let a = s.render(StapesInput::Velocity, 1e-5, 20_000).unwrap();
        let mut b = vec![0.0; 1000];
        s.render_into(StapesInput::Velocity, 1e-5, 5_000, &mut b).unwrap();
        assert_eq!(&a[5_000..6_000], &b[..]);
        let rms = (a.iter().map(|x| x * x).sum::<f64>() / a.len() as f64).sqrt();
        assert!((rms / 2e-6 - 1.0).abs() < 0.03, "rms {rms}");
        let other =
            Stimulus::Noise { level_db_spl: 60.0, seed: 8, gate }.render(StapesInput::Velocity, 1e-5, 10).unwrap();
        assert_ne!(&a[..10], &other[..]);
    }

    #[test]
    fn bad_fields_are_named() {
        let e = Stimulus::tone(-5.0, 60.0, 0.01).validate().unwrap_err();
        assert!(e.to_string().contains("frequency_hz"), "{e}");
        let e = Stimulus::tone(1000.0, f64::NAN, 0.01).validate().unwrap_err();
        assert!(e.to_string().contains("level_db_spl"), "{e}");
        let e = Stimulus::tone(1000.0, -300.0, 0.01).validate().unwrap_err();
        assert!(e.to_string().contains("level_db_spl") && e.to_string().contains("-100..=200"), "{e}");
        let e = Stimulus::click(218.0, 0.0).validate().unwrap_err();
        assert!(e.to_string().contains("218"), "{e}");
    }
}
