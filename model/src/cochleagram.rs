//! Cochleagrams: the envelope of a response along the cochlea over time, for any sound.
//!
//! Each segment's output `x_i` (a displacement, m) is squared and smoothed by a one-pole
//! low-pass whose time constant is one period of the segment's characteristic frequency,
//!
//! `τ_i P_i' = x_i² − P_i`,  `τ_i = 1 / CF_i`  (stepped exactly for a held input),
//!
//! and the envelope of frame `k` (`hop` steps) is the rms `E_ik = sqrt(mean_k P_i)` (m). So
//! every row is an envelope, not the ringing of its carrier (a tone's power ripple at twice
//! CF is 0.08 of its mean before the frame's average), the smoothing changes smoothly along
//! the cochlea, and onsets stay as sharp as each place's own period: about 0.1 ms at 10 kHz,
//! 10 ms at 100 Hz, the lag of the smoothing too. For a tone held long enough, `√2 E` is each
//! segment's amplitude at the tone's frequency.

use crate::check::{check, OutOfRange};

/// The envelope of one output of the model over place and time, gathered step by step.
#[derive(Debug, Clone)]
pub struct Cochleagram {
    hop: usize,
    /// Per segment `1 − e^{−dt/τ_i}`, the smoother's step.
    alpha: Vec<f64>,
    /// Per segment the smoothed square `P_i`, m².
    power: Vec<f64>,
    /// Sums of `P` over the frames so far, frame-major (m² · steps).
    sums: Vec<f64>,
    /// Steps in the frame being gathered.
    filled: usize,
    frame_s: f64,
}

/// A finished cochleagram: the envelope per frame and segment.
#[derive(Debug, Clone, PartialEq)]
pub struct Envelopes {
    /// Time between frames, s.
    pub frame_s: f64,
    /// Number of segments per frame.
    pub segments: usize,
    /// `E_ik`, frame-major: `envelope[k * segments + i]`, m.
    pub envelope: Vec<f64>,
}

impl Envelopes {
    /// The number of frames.
    pub fn frames(&self) -> usize {
        self.envelope.len() / self.segments.max(1)
    }

    /// The envelope of frame `k`, one value per segment (m).
    pub fn frame(&self, k: usize) -> &[f64] {
        &self.envelope[k * self.segments..(k + 1) * self.segments]
    }

    /// The largest envelope anywhere, m.
    pub fn max(&self) -> f64 {
        self.envelope.iter().copied().fold(0.0, f64::max)
    }

    /// The centre of frame `k`, s after the first step.
    pub fn time_s(&self, k: usize) -> f64 {
        (k as f64 + 0.5) * self.frame_s
    }
}

/// A cochleagram's settings out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("cochleagram {0}")]
pub struct CochleagramError(#[from] pub OutOfRange);

impl Cochleagram {
    /// Frames of `hop` steps of `dt_s` (s) over segments of characteristic frequencies
    /// `cf_hz` (Hz, one per segment).
    pub fn new(cf_hz: &[f64], dt_s: f64, hop: usize) -> Result<Self, CochleagramError> {
        check("segments", cf_hz.len() as f64, !cf_hz.is_empty(), "> 0")?;
        check("hop", hop as f64, hop > 0, "> 0 steps")?;
        check("dt_s", dt_s, dt_s > 0.0 && dt_s.is_finite(), "> 0 and finite")?;
        for &f in cf_hz {
            check("cf_hz", f, f > 0.0 && f.is_finite(), "> 0 and finite")?;
        }
        Ok(Self {
            hop,
            alpha: cf_hz.iter().map(|&f| -(-dt_s * f).exp_m1()).collect(),
            power: vec![0.0; cf_hz.len()],
            sums: Vec::new(),
            filled: 0,
            frame_s: hop as f64 * dt_s,
        })
    }

    /// The steps per frame.
    pub fn hop(&self) -> usize {
        self.hop
    }

    /// Adds one step of the output, one value per segment (m). Missing values and non-finite
    /// ones count as zero.
    pub fn push(&mut self, x: &[f64]) {
        let n = self.power.len();
        if self.filled == 0 {
            self.sums.resize(self.sums.len() + n, 0.0);
        }
        let at = self.sums.len() - n;
        for (i, (p, s)) in self.power.iter_mut().zip(&mut self.sums[at..]).enumerate() {
            let v = x.get(i).copied().filter(|v| v.is_finite()).unwrap_or(0.0);
            *p = self.alpha[i].mul_add(v * v - *p, *p);
            *s += *p;
        }
        self.filled = (self.filled + 1) % self.hop;
    }

    /// The envelopes so far. A last frame that is not full averages its own steps.
    pub fn finish(&self) -> Envelopes {
        let n = self.power.len();
        let frames = self.sums.len() / n;
        let envelope = self
            .sums
            .iter()
            .enumerate()
            .map(|(j, &s)| {
                let steps = if j / n + 1 == frames && self.filled > 0 { self.filled } else { self.hop };
                (s.max(0.0) / steps as f64).sqrt()
            })
            .collect();
        Envelopes { frame_s: self.frame_s, segments: n, envelope }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_held_sinusoid_gives_its_rms_on_every_row() {
        let (dt, f) = (1e-5, 1000.0);
        let mut c = Cochleagram::new(&[10_000.0, 100.0, 1000.0], dt, 100).unwrap();
        for k in 0..20_000 {
            let x = (2.0 * std::f64::consts::PI * f * k as f64 * dt).sin();
            c.push(&[x, 2.0 * x, 0.0]);
        }
        let e = c.finish();
        assert_eq!(e.frames(), 200);
        // Settled (after 100 ms): the rms of each row within the smoother's ripple.
        for k in 100..200 {
            assert!((e.frame(k)[0] / 0.5f64.sqrt() - 1.0).abs() < 0.01, "{k}: {}", e.frame(k)[0]);
            assert!((e.frame(k)[1] / 2.0f64.sqrt() - 1.0).abs() < 0.01, "{k}: {}", e.frame(k)[1]);
            assert_eq!(e.frame(k)[2], 0.0);
        }
        // The basal row follows the onset within a frame or two; the apical one lags.
        assert!(e.frame(1)[0] > 0.9 * 0.5f64.sqrt() && e.frame(1)[1] < 0.5 * 2.0f64.sqrt());
        assert!((e.time_s(0) - 0.5e-3).abs() < 1e-15);
    }

    #[test]
    fn a_partial_last_frame_averages_its_own_steps_and_bad_values_are_zero() {
        let mut c = Cochleagram::new(&[1e9], 1e-5, 10).unwrap();
        for _ in 0..15 {
            c.push(&[1.0]);
        }
        c.push(&[f64::NAN]);
        let e = c.finish();
        assert_eq!(e.frames(), 2);
        assert!((e.frame(0)[0] - 1.0).abs() < 1e-12);
        // Six steps in the last frame: five ones and a NaN counted as zero (the smoother at
        // 1 GHz follows within a step).
        assert!((e.frame(1)[0] - (5.0f64 / 6.0).sqrt()).abs() < 1e-9, "{}", e.frame(1)[0]);
        assert!(Cochleagram::new(&[], 1e-5, 10).unwrap_err().to_string().contains("segments"));
        assert!(Cochleagram::new(&[1.0], 1e-5, 0).unwrap_err().to_string().contains("hop"));
        assert!(Cochleagram::new(&[f64::NAN], 1e-5, 1).unwrap_err().to_string().contains("cf_hz"));
    }
}
