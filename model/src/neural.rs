//! Neural drive: inner-hair-cell transduction, the IHC membrane and the synapse of an
//! auditory-nerve fibre, per channel, at the model rate.
//!
//! For each channel (a segment), driven by the RL velocity `u_r` (m/s; the IHC stereocilia are
//! free-standing and follow the fluid, so velocity, not displacement):
//!
//! 1. **MET conductance**, a second-order Boltzmann with resting open probability `p0 = 0.1`:
//!    `G(u) = G_max / (1 + e^{-(u - x0)/s0} (1 + e^{-(u - x0)/s1}))`, `s1 = 1.5 s0`, and `x0` set
//!    so that `G(0) = p0 G_max` (asymmetric, so the receptor potential has a DC part).
//! 2. **IHC membrane**, `C V' = -G(u)(V - E_t) - G_k (V - E_k)`, with the endocochlear
//!    `E_t = +0.1 V`, `E_k = -0.07 V` and a resting potential of −0.06 V; `C = 10 pF` and
//!    `G_k`, `G_max` follow from the rest and from the membrane time constant
//!    `τ = C / (G(0) + G_k) = 0.16 ms` (corner ≈ 1 kHz: phase locking fades above 2–4 kHz).
//!    Stepped exactly for the conductances of each step (exponential integrator).
//! 3. **Synapse and rate.** Release follows a calcium-like sigmoid of V,
//!    `q(V) = 1 / (1 + e^{-(V - V_h)/V_s})`; the drive above rest is
//!    `x = max(0, q - q_rest) / (1 - q_rest)`. Two adapting states `a' = (x - a)/τ`, rapid
//!    (`τ_f` = 2 ms) and short-term (`τ_s` = 60 ms), divide the drive:
//!    `R = spont + (R_max - spont) x / ((1 + k_f a_f)(1 + k_s a_s))` spikes/s. At silence
//!    `R = spont` exactly; a sustained saturating drive settles at
//!    `spont + (R_max - spont)/((1 + k_f)(1 + k_s))` (≈ 270 spikes/s with the defaults) after an
//!    onset up to `R_max`.
//!
//! Values after the standard IHC and synapse descriptions (e.g. Sumner et al. 2002, J. Acoust.
//! Soc. Am. 111, 2178; Zilany et al. 2009, 126, 2390), simplified to what the readout spec asks.

use crate::check::{check, OutOfRange};
use serde::{Deserialize, Serialize};

/// `s1 / s0` of the second-order Boltzmann.
const S1_OVER_S0: f64 = 1.5;

/// Parameters of the IHC and synapse (SI units; rates in spikes/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NeuralParams {
    /// `s0`, MET sensitivity to RL velocity, m/s (default 1e-4).
    pub met_sensitivity_m_per_s: f64,
    /// `p0`, resting open probability (default 0.1).
    pub met_resting_open_probability: f64,
    /// IHC capacitance, F (default 10e-12).
    pub ihc_capacitance_f: f64,
    /// Membrane time constant at rest, s (default 0.16e-3).
    pub ihc_time_constant_s: f64,
    /// `E_t`, endocochlear potential, V (default 0.1).
    pub endocochlear_potential_v: f64,
    /// `E_k`, potassium reversal potential, V (default −0.07).
    pub potassium_potential_v: f64,
    /// Resting potential, V (default −0.06).
    pub resting_potential_v: f64,
    /// `V_h`, half-activation of release, V (default −0.045).
    pub release_half_v: f64,
    /// `V_s`, slope of release, V (default 0.004).
    pub release_slope_v: f64,
    /// Spontaneous rate, spikes/s (default 50, a high-spontaneous fibre).
    pub spont_rate: f64,
    /// Largest (onset) rate, spikes/s (default 2000).
    pub max_rate: f64,
    /// `τ_f`, rapid adaptation, s (default 2e-3).
    pub rapid_adaptation_s: f64,
    /// `τ_s`, short-term adaptation, s (default 60e-3).
    pub short_term_adaptation_s: f64,
    /// `k_f`, strength of rapid adaptation (default 2).
    pub rapid_strength: f64,
    /// `k_s`, strength of short-term adaptation (default 2).
    pub short_term_strength: f64,
}

impl Default for NeuralParams {
    fn default() -> Self {
        Self {
            met_sensitivity_m_per_s: 1e-4,
            met_resting_open_probability: 0.1,
            ihc_capacitance_f: 10e-12,
            ihc_time_constant_s: 0.16e-3,
            endocochlear_potential_v: 0.1,
            potassium_potential_v: -0.07,
            resting_potential_v: -0.06,
            release_half_v: -0.045,
            release_slope_v: 0.004,
            spont_rate: 50.0,
            max_rate: 2000.0,
            rapid_adaptation_s: 2e-3,
            short_term_adaptation_s: 60e-3,
            rapid_strength: 2.0,
            short_term_strength: 2.0,
        }
    }
}

/// A parameter out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("neural parameter {0}")]
pub struct NeuralError(#[from] pub OutOfRange);

impl NeuralParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), NeuralError> {
        let pos = |f, v: f64| check(f, v, v > 0.0, "> 0");
        pos("met_sensitivity_m_per_s", self.met_sensitivity_m_per_s)?;
        let p0 = self.met_resting_open_probability;
        check("met_resting_open_probability", p0, p0 > 0.0 && p0 < 0.5, "> 0 and < 0.5")?;
        pos("ihc_capacitance_f", self.ihc_capacitance_f)?;
        pos("ihc_time_constant_s", self.ihc_time_constant_s)?;
        let (et, ek, vr) = (self.endocochlear_potential_v, self.potassium_potential_v, self.resting_potential_v);
        check(
            "resting_potential_v",
            vr,
            ek < vr && vr < et,
            "between potassium_potential_v and endocochlear_potential_v",
        )?;
        pos("release_slope_v", self.release_slope_v)?;
        check("release_half_v", self.release_half_v, self.release_half_v.is_finite(), "finite")?;
        check("spont_rate", self.spont_rate, self.spont_rate >= 0.0, ">= 0")?;
        check("max_rate", self.max_rate, self.max_rate > self.spont_rate, "> spont_rate")?;
        pos("rapid_adaptation_s", self.rapid_adaptation_s)?;
        pos("short_term_adaptation_s", self.short_term_adaptation_s)?;
        check("rapid_strength", self.rapid_strength, self.rapid_strength >= 0.0, ">= 0")?;
        check("short_term_strength", self.short_term_strength, self.short_term_strength >= 0.0, ">= 0")?;
        Ok(())
    }
}

/// The neural drive of a set of channels (segments), stepped at `dt`.
///
/// The channels' state is kept as one array per quantity, so that a step runs over them in
/// SIMD lanes (AVX2 and FMA where the CPU has them, by the same runtime dispatch as the
/// cochlea's kernels) with the branch-free [`crate::active::met::exp`].
#[derive(Debug, Clone)]
pub struct NeuralDrive {
    /// Step, s.
    dt: f64,
    channels: Vec<usize>,
    /// IHC potential `V` (volts), fast and slow adaptation states, per channel.
    v: Vec<f64>,
    a_fast: Vec<f64>,
    a_slow: Vec<f64>,
    /// This step's RL velocity of each channel (m/s), gathered from the segments.
    input: Vec<f64>,
    rate: Vec<f64>,
    arch: faer::traits::pulp::Arch,
    /// The parameters and the constants derived from them, fixed at construction.
    c: Lanes,
}

impl NeuralDrive {
    /// Channels at `segments` (indices into the model's segments), stepped every `dt_s`.
    pub fn new(p: NeuralParams, channels: Vec<usize>, dt_s: f64) -> Result<Self, NeuralError> {
        p.validate()?;
        check("dt_s", dt_s, dt_s > 0.0 && dt_s <= 1e-4, "> 0 and <= 1e-4 s")?;
        let (et, ek, vr) = (p.endocochlear_potential_v, p.potassium_potential_v, p.resting_potential_v);
        // Rest: G0 (vr - et) + Gk (vr - ek) = 0 and G0 + Gk = C / τ.
        let g_total = p.ihc_capacitance_f / p.ihc_time_constant_s;
        let g0 = g_total * (vr - ek) / (et - ek);
        let g_k = g_total - g0;
        let p0 = p.met_resting_open_probability;
        let g_max = g0 / p0;
        // x0: e^{x0/s0} (1 + e^{x0/s1}) = 1/p0 - 1, monotone in x0: bisection.
        let (s0, s1) = (p.met_sensitivity_m_per_s, S1_OVER_S0 * p.met_sensitivity_m_per_s);
        let f = |x: f64| (x / s0).exp() * (1.0 + (x / s1).exp()) - (1.0 / p0 - 1.0);
        let (mut lo, mut hi) = (-50.0 * s0, 50.0 * s0);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if f(mid) > 0.0 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let q_rest = 1.0 / (1.0 + (-(vr - p.release_half_v) / p.release_slope_v).exp());
        let n = channels.len();
        Ok(Self {
            dt: dt_s,
            v: vec![vr; n],
            a_fast: vec![0.0; n],
            a_slow: vec![0.0; n],
            input: vec![0.0; n],
            rate: vec![p.spont_rate; n],
            arch: faer::traits::pulp::Arch::new(),
            channels,
            c: Lanes {
                p,
                s1,
                g_max,
                g_k,
                x0: 0.5 * (lo + hi),
                q_rest,
                decay_fast: (-dt_s / p.rapid_adaptation_s).exp(),
                decay_slow: (-dt_s / p.short_term_adaptation_s).exp(),
                dt_over_c: dt_s / p.ihc_capacitance_f,
            },
        })
    }

    /// `n` channels evenly spaced in place over `segments` segments (so log-spaced in CF).
    pub fn evenly_spaced(segments: usize, n: usize) -> Vec<usize> {
        let n = n.clamp(1, segments.max(1));
        (0..n).map(|k| (((k as f64 + 0.5) * segments as f64 / n as f64) as usize).min(segments - 1)).collect()
    }

    /// The segments of the channels.
    pub fn channels(&self) -> &[usize] {
        &self.channels
    }

    /// MET open probability at RL velocity `u` (m/s).
    pub fn open_probability(&self, u: f64) -> f64 {
        let (s0, s1, x0) = (self.c.p.met_sensitivity_m_per_s, self.c.s1, self.c.x0);
        let e0 = (-(u - x0) / s0).min(700.0).exp();
        let e1 = (-(u - x0) / s1).min(700.0).exp();
        1.0 / (1.0 + e0 * (1.0 + e1))
    }

    /// Advances one step with the RL velocity of every segment (m/s); returns each channel's
    /// instantaneous rate, spikes/s. A non-finite input leaves the state as it was.
    pub fn step(&mut self, rl_velocity: &[f64]) -> &[f64] {
        for (u, &seg) in self.input.iter_mut().zip(&self.channels) {
            *u = rl_velocity.get(seg).copied().unwrap_or(f64::NAN);
        }
        let Self { c, input, v, a_fast, a_slow, rate, arch, .. } = self;
        arch.dispatch(StepLanes { c: *c, input, v, a_fast, a_slow, rate });
        &self.rate
    }

    /// Back to rest.
    pub fn reset(&mut self) {
        self.v.fill(self.c.p.resting_potential_v);
        self.a_fast.fill(0.0);
        self.a_slow.fill(0.0);
        self.rate.fill(self.c.p.spont_rate);
    }
}

/// The parameters of a [`NeuralDrive`] and the constants of its step derived from them.
#[derive(Debug, Clone, Copy)]
struct Lanes {
    p: NeuralParams,
    /// The second Boltzmann sensitivity, m/s.
    s1: f64,
    g_max: f64,
    g_k: f64,
    x0: f64,
    q_rest: f64,
    decay_fast: f64,
    decay_slow: f64,
    /// `dt / C`, s/F.
    dt_over_c: f64,
}

/// One step of every channel, as a SIMD operation (its body is compiled for the CPU's
/// instruction set by [`faer::traits::pulp::Arch::dispatch`]).
struct StepLanes<'a> {
    c: Lanes,
    input: &'a [f64],
    v: &'a mut [f64],
    a_fast: &'a mut [f64],
    a_slow: &'a mut [f64],
    rate: &'a mut [f64],
}

impl faer::traits::pulp::WithSimd for StepLanes<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: faer::traits::pulp::Simd>(self, _simd: S) {
        let Lanes { p, s1, g_max, g_k, x0, q_rest, decay_fast, decay_slow, dt_over_c } = self.c;
        let (et, ek, s0) = (p.endocochlear_potential_v, p.potassium_potential_v, p.met_sensitivity_m_per_s);
        let exp = crate::active::met::exp;
        let lanes = self.input.iter().zip(self.v.iter_mut()).zip(self.a_fast.iter_mut()).zip(self.a_slow.iter_mut());
        for ((((&u_in, v), af), a_s), r) in lanes.zip(self.rate.iter_mut()) {
            // A non-finite input leaves the channel as it was (selected, not branched).
            let ok = u_in.is_finite();
            let u = if ok { u_in } else { x0 };
            // The open probability (`NeuralDrive::open_probability`), the conductance, and the
            // exact step of C V' = -g (V - Et) - Gk (V - Ek) for constant g over dt.
            let e0 = exp(((x0 - u) / s0).min(700.0));
            let e1 = exp(((x0 - u) / s1).min(700.0));
            let g = g_max / e0.mul_add(1.0 + e1, 1.0);
            let g_sum = g + g_k;
            let v_inf = g.mul_add(et, g_k * ek) / g_sum;
            let v_new = (*v - v_inf).mul_add(exp(-dt_over_c * g_sum), v_inf);
            let q = 1.0 / (1.0 + exp(-(v_new - p.release_half_v) / p.release_slope_v));
            let x = ((q - q_rest) / (1.0 - q_rest)).max(0.0);
            let af_new = (*af - x).mul_add(decay_fast, x);
            let as_new = (*a_s - x).mul_add(decay_slow, x);
            let gain = 1.0 / (p.rapid_strength.mul_add(af_new, 1.0) * p.short_term_strength.mul_add(as_new, 1.0));
            let r_new = (p.max_rate - p.spont_rate).mul_add(x * gain, p.spont_rate);
            if ok {
                (*v, *af, *a_s, *r) = (v_new, af_new, as_new, r_new);
            }
        }
    }
}

/// The neural drive rebuilt from decimated peak profiles, for a readout that gets only
/// `cochlea/profile` (the cochlea on another host).
///
/// Each channel `k` (segment `i_k` at `x_k`) is driven by a tone whose RL-velocity amplitude
/// follows the profile's peak displacement: `u_k(t) = 2π f_k A_k(t) sin(φ_k(t))`, `φ_k' = 2π f_k`,
/// with `A_k` interpolated linearly from one profile's `max |ξ_r,i_k|` to the next over the
/// `steps` model steps between them. The carrier is the local response frequency of a tone,
/// `f_k = min(CF_k, f_peak)`: places basal of the envelope's peak follow the frequency that
/// peaks there (Greenwood's at the peak, [`crate::place::locate`]), places apical of it their
/// own CF.
///
/// What this keeps: rates, the rate–place pattern and adaptation, to the profile's resolution
/// (10 ms at 100 Hz, one profile of latency). What it loses: phase locking is to `f_k`, not to
/// the stimulus waveform; with two tones or broadband input, channels basal of the largest
/// peak are driven at its frequency rather than their own, so their rates are too low.
#[derive(Debug, Clone)]
pub struct EnvelopeDrive {
    drive: NeuralDrive,
    x_m: Vec<f64>,
    greenwood: crate::greenwood::Greenwood,
    omega: Vec<f64>,
    phase: Vec<f64>,
    previous_m: Vec<f64>,
    velocity: Vec<f64>,
}

impl EnvelopeDrive {
    /// Channels at `channels` (segment indices into `x_m`, the segment positions in m),
    /// stepped at `dt_s`.
    pub fn new(
        p: NeuralParams,
        channels: Vec<usize>,
        x_m: &[f64],
        greenwood: crate::greenwood::Greenwood,
        dt_s: f64,
    ) -> Result<Self, NeuralError> {
        for &c in &channels {
            check("channels", c as f64, c < x_m.len(), "below the segment count")?;
        }
        let n = channels.len();
        let omega = channels.iter().map(|&c| 2.0 * std::f64::consts::PI * greenwood.frequency_hz(x_m[c])).collect();
        Ok(Self {
            drive: NeuralDrive::new(p, channels, dt_s)?,
            x_m: x_m.to_vec(),
            greenwood,
            omega,
            phase: vec![0.0; n],
            previous_m: vec![0.0; n],
            velocity: vec![0.0; x_m.len()],
        })
    }

    /// The channels' segments.
    pub fn channels(&self) -> &[usize] {
        self.drive.channels()
    }

    /// Segments of the profiles it takes.
    pub fn segments(&self) -> usize {
        self.x_m.len()
    }

    /// Steps through one profile: `peak_m[i]` is `max |ξ_r|` of segment `i` (m) over the
    /// `steps` steps since the previous profile; `each` gets every step's rates (spikes/s).
    /// Non-finite values, or a profile of another length, hold the previous envelope.
    pub fn push_profile(&mut self, peak_m: &[f32], steps: usize, mut each: impl FnMut(&[f64])) {
        use std::f64::consts::PI;
        let fits = peak_m.len() == self.x_m.len();
        let target: Vec<f64> = self
            .drive
            .channels
            .iter()
            .zip(&self.previous_m)
            .map(|(&i, &prev)| match peak_m.get(i) {
                Some(&v) if fits && v.is_finite() => f64::from(v).abs(),
                _ => prev,
            })
            .collect();
        if fits {
            let e: Vec<f64> = peak_m.iter().map(|v| if v.is_finite() { f64::from(v.abs()) } else { 0.0 }).collect();
            if let Some(found) = crate::place::locate(&e, &self.x_m, -20.0) {
                let f_peak = found.peak.characteristic_frequency_hz(&self.greenwood);
                for (k, &seg) in self.drive.channels.iter().enumerate() {
                    let cf = self.greenwood.frequency_hz(self.x_m[seg]);
                    self.omega[k] = 2.0 * PI * cf.min(f_peak);
                }
            }
        }
        let dt = self.drive.dt;
        for s in 0..steps {
            let w = (s + 1) as f64 / steps as f64;
            for (k, &seg) in self.drive.channels.iter().enumerate() {
                let a = self.previous_m[k] + (target[k] - self.previous_m[k]) * w;
                self.phase[k] = (self.phase[k] + self.omega[k] * dt) % (2.0 * PI);
                self.velocity[seg] = self.omega[k] * a * self.phase[k].sin();
            }
            each(self.drive.step(&self.velocity));
        }
        self.previous_m = target;
    }

    /// Back to rest (a new stream).
    pub fn reset(&mut self) {
        self.drive.reset();
        self.phase.iter_mut().for_each(|p| *p = 0.0);
        self.previous_m.iter_mut().for_each(|a| *a = 0.0);
    }
}

/// Averages rates over frames of `steps` steps (the anti-aliasing average before `frame_rate`).
#[derive(Debug, Clone)]
pub struct FrameAverage {
    steps: usize,
    count: usize,
    sum: Vec<f64>,
}

impl FrameAverage {
    /// Frames of `steps` steps over `channels` channels.
    pub fn new(channels: usize, steps: usize) -> Self {
        Self { steps: steps.max(1), count: 0, sum: vec![0.0; channels] }
    }

    /// Adds one step; returns the frame's mean rates when it completes.
    pub fn push(&mut self, rates: &[f64]) -> Option<Vec<f64>> {
        for (s, r) in self.sum.iter_mut().zip(rates) {
            *s += r;
        }
        self.count += 1;
        if self.count < self.steps {
            return None;
        }
        let n = self.count as f64;
        let out = self.sum.iter().map(|s| s / n).collect();
        self.sum.iter_mut().for_each(|s| *s = 0.0);
        self.count = 0;
        Some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rest_is_exact_and_the_constants_follow() {
        let d = NeuralDrive::new(NeuralParams::default(), vec![0, 1], 1e-5).unwrap();
        assert!((d.open_probability(0.0) - 0.1).abs() < 1e-12);
        // At rest the membrane stays at -60 mV and the rate at spont.
        let mut d = d;
        for _ in 0..1000 {
            d.step(&[0.0, 0.0]);
        }
        assert!((d.v[0] + 0.06).abs() < 1e-12);
        assert_eq!(d.step(&[0.0, 0.0])[0], 50.0);
        // A NaN leaves the state.
        let before = (d.v[1], d.a_fast[1], d.a_slow[1], d.rate[1]);
        d.step(&[0.0, f64::NAN]);
        assert_eq!((d.v[1], d.a_fast[1], d.a_slow[1], d.rate[1]), before);
        assert!(NeuralDrive::new(NeuralParams { spont_rate: 2000.0, ..Default::default() }, vec![0], 1e-5).is_err());
        assert_eq!(NeuralDrive::evenly_spaced(700, 100)[0], 3);
        assert_eq!(NeuralDrive::evenly_spaced(700, 100).len(), 100);
    }
}
