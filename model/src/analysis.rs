//! Steady-state analysis of simulated responses: the amplitude of every segment at a tone's
//! frequency, and the place of the peak.
//!
//! Amplitude is the projection onto `e^{jωt}` over whole cycles of the analysis window,
//! `X = (2/K) Σ x_n e^{-jω t_n}`; the peak place interpolates a parabola through the log
//! amplitude of the largest segment and its two neighbours.

use crate::active::{Cochlea, Frames, StapesInput, StepError};
use crate::place::{peak, Peak};
use crate::stimulus::{Stimulus, StimulusError};

/// Accumulates `Σ x_n cos(ω t_n)` and `Σ x_n sin(ω t_n)` for every segment.
#[derive(Debug, Clone, PartialEq)]
pub struct Projector {
    omega: f64,
    cos: Vec<f64>,
    sin: Vec<f64>,
    count: usize,
}

impl Projector {
    /// A projector at `frequency_hz` for `segments` channels.
    pub fn new(frequency_hz: f64, segments: usize) -> Self {
        Self {
            omega: 2.0 * std::f64::consts::PI * frequency_hz,
            cos: vec![0.0; segments],
            sin: vec![0.0; segments],
            count: 0,
        }
    }

    /// Adds one frame `x` taken at time `t_s`.
    pub fn add(&mut self, t_s: f64, x: &[f64]) {
        let (s, c) = (self.omega * t_s).sin_cos();
        for ((ac, as_), v) in self.cos.iter_mut().zip(self.sin.iter_mut()).zip(x) {
            *ac += v * c;
            *as_ += v * s;
        }
        self.count += 1;
    }

    /// Frames added.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Amplitudes `(2/K) |Σ x e^{-jωt}|`, one per segment.
    pub fn amplitudes(&self) -> Vec<f64> {
        let k = self.count.max(1) as f64;
        self.cos.iter().zip(&self.sin).map(|(c, s)| 2.0 / k * c.hypot(*s)).collect()
    }

    /// Complex amplitudes `(2/K) Σ x e^{-jωt}` as (re, im) pairs: `x(t) ≈ Re(X e^{jωt})`.
    pub fn phasors(&self) -> Vec<(f64, f64)> {
        let k = self.count.max(1) as f64;
        self.cos.iter().zip(&self.sin).map(|(c, s)| (2.0 / k * c, -2.0 / k * s)).collect()
    }
}

/// Number of steps of the analysis window for a tone: the whole cycles nearest to `window_s`
/// (at least one), in steps of `dt_s`.
pub fn window_steps(frequency_hz: f64, dt_s: f64, window_s: f64) -> usize {
    let cycles = (frequency_hz * window_s).round().max(1.0);
    (cycles / (frequency_hz * dt_s)).round().max(1.0) as usize
}

/// Errors of [`tone_response`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnalysisError {
    /// The stimulus is invalid.
    #[error(transparent)]
    Stimulus(#[from] StimulusError),
    /// The model rejected the input or diverged.
    #[error(transparent)]
    Step(#[from] StepError),
    /// The tone is shorter than its analysis window.
    #[error("duration_s = {value} is out of range: it must be at least the analysis window of {window_s} s")]
    TooShort {
        /// The duration asked for, s.
        value: f64,
        /// The analysis window, s.
        window_s: f64,
    },
}

/// Steady-state amplitudes at a tone's frequency, of one run of the model.
#[derive(Debug, Clone, PartialEq)]
pub struct ToneResponse {
    /// Tone frequency, Hz.
    pub frequency_hz: f64,
    /// `|xi_r|` per segment, m.
    pub rl_displacement_m: Vec<f64>,
    /// `|xi_b|` per segment, m.
    pub bm_displacement_m: Vec<f64>,
    /// Complex RL displacement per segment, (re, im) in m.
    pub rl_phasor_m: Vec<(f64, f64)>,
    /// The RL displacement at the last step, m (the "snapshot" profile of Liu & Neely Fig. 5).
    pub rl_snapshot_m: Vec<f64>,
    /// Peak of `|xi_r|`.
    pub peak: Option<Peak>,
    /// Steps in the analysis window.
    pub window_steps: usize,
}

/// Runs `cochlea` from rest on `stimulus` for `duration_s` and projects the last
/// `window_s` (rounded to whole cycles) onto `frequency_hz`. The stimulus is rendered as the
/// cochlea's configured input quantity; blocks of `block` steps reuse one buffer.
pub fn tone_response(
    cochlea: &mut Cochlea,
    stimulus: &Stimulus,
    frequency_hz: f64,
    duration_s: f64,
    window_s: f64,
) -> Result<ToneResponse, AnalysisError> {
    stimulus.validate()?;
    let dt = cochlea.dt_s();
    let n = cochlea.segments();
    let total = (duration_s / dt).round() as usize;
    let window = window_steps(frequency_hz, dt, window_s);
    if window > total {
        return Err(AnalysisError::TooShort { value: duration_s, window_s: window as f64 * dt });
    }
    cochlea.reset();
    let kind: StapesInput = cochlea.config().input;
    const BLOCK: usize = 250;
    let mut frames = Frames::new(n, BLOCK);
    let mut input = vec![0.0; BLOCK];
    let mut rl = Projector::new(frequency_hz, n);
    let mut bm = Projector::new(frequency_hz, n);
    let mut snapshot = vec![0.0; n];
    let mut done = 0usize;
    while done < total {
        let len = BLOCK.min(total - done);
        // Sample k of the block is the input at the time of frame k: t = (done + k + 1) dt.
        stimulus.render_into(kind, dt, (done + 1) as u64, &mut input[..len])?;
        cochlea.step_block(&input[..len], &mut frames)?;
        for k in 0..len {
            let step = done + k + 1;
            if step > total - window {
                let t = step as f64 * dt;
                rl.add(t, frames.rl_displacement(k));
                bm.add(t, frames.bm_displacement(k));
            }
        }
        snapshot.copy_from_slice(frames.rl_displacement(len - 1));
        done += len;
    }
    let amp = rl.amplitudes();
    let peak = peak(&cochlea.segment_table().x_m, &amp);
    Ok(ToneResponse {
        frequency_hz,
        rl_displacement_m: amp,
        bm_displacement_m: bm.amplitudes(),
        rl_phasor_m: rl.phasors(),
        rl_snapshot_m: snapshot,
        peak,
        window_steps: window,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projection_recovers_amplitude_and_phase() {
        let f = 1000.0;
        let dt = 1e-5;
        let mut p = Projector::new(f, 1);
        let w = window_steps(f, dt, 5e-3);
        assert_eq!(w, 500);
        for k in 0..w {
            let t = (k + 1000) as f64 * dt;
            p.add(t, &[3.0 * (2.0 * std::f64::consts::PI * f * t + 0.4).cos()]);
        }
        assert!((p.amplitudes()[0] - 3.0).abs() < 1e-9);
        let (re, im) = p.phasors()[0];
        assert!((im.atan2(re) - 0.4).abs() < 1e-9);
    }
}
