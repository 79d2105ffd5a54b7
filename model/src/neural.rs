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
//! 3. **Synaptic filter.** The potential reaches the release sites through three first-order
//!    low-pass sections at `synapse_lowpass_hz` (2.5 kHz): with the membrane, the phase-locked
//!    part of the drive falls by ≈ 10 dB per octave above 2–3 kHz, as auditory-nerve phase locking
//!    does (Johnson 1980), while the mean (DC) part passes.
//! 4. **Release**, exponential in the filtered potential `V_f` and soft-capped:
//!    `e = k_rest exp((V_f - V_rest - V_off)/V_s)`, `k = e / (1 + e/k_max)` (1/s). The offset
//!    `V_off` sets the fibre's threshold (0 for high-spontaneous fibres, higher for medium and
//!    low), `k_rest e^{-V_off/V_s}` its spontaneous release.
//! 5. **Transmitter stores** (Westerman & Smith 1988, J. Acoust. Soc. Am. 83, 2266: an immediate
//!    store `c_I` fed by a local store `c_L` fed by a global one at concentration 1):
//!    `c_I' = g_IL (c_L - c_I) - k c_I`, `c_L' = g_LI (c_I - c_L) + g_LG (1 - c_L)`. The
//!    release depletes the stores: a step of `k` gives an onset rate that decays with a rapid
//!    and a short-term time constant, the eigenvalues of that 2 × 2 system, to a steady state
//!    `c_I = 1 / (1 + (k/g_IL)(1 + g_LI/g_LG))` whose release `k c_I` grows monotonically with
//!    `k` and saturates. The rapid one is about `1/(g_IL + k)`: the cap `k_max` bounds it from
//!    below (RAPID_MS ms for high-spontaneous fibres at `k_max`; 2.5–4 ms measured at CF, the
//!    cochlea's onset included), so that it stays nearly the same at every level that
//!    saturates the release, as Westerman & Smith (1984) found; the short-term one (SHORT_MS ms)
//!    is the local store's. After a tone the depleted stores give a rate below the spontaneous
//!    one that recovers.
//! 6. **Rate** with refractoriness: `r = R_s k c_I` spikes/s, and the discharge rate of a
//!    Poisson process with dead time `τ_ref`, `R = r / (1 + r τ_ref)`, which bounds onsets and
//!    the peaks of phase locking.
//!
//! Three fibre types ([`FibreType`]) share the IHC and differ in the synapse: the release's
//! threshold offset, slope and cap, tuned so that a tone at CF through the default cochlea gives
//! the cat figures (Liberman 1978; Westerman & Smith 1984; Johnson 1980) that the tests in
//! `model/tests/model/neural.rs` check.

use crate::check::{check, OutOfRange};
use serde::{Deserialize, Serialize};

/// `s1 / s0` of the second-order Boltzmann.
const S1_OVER_S0: f64 = 1.5;

/// The three classes of auditory-nerve fibre by spontaneous rate (Liberman 1978): each inner
/// hair cell synapses with fibres of all three.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FibreType {
    /// High spontaneous rate (> 18 spikes/s), lowest threshold, narrow dynamic range.
    Hsr,
    /// Medium spontaneous rate (0.5–18 spikes/s).
    Msr,
    /// Low spontaneous rate (< 0.5 spikes/s), highest threshold, widest dynamic range.
    Lsr,
}

impl FibreType {
    /// All three, from the most to the least sensitive.
    pub const ALL: [FibreType; 3] = [FibreType::Hsr, FibreType::Msr, FibreType::Lsr];

    /// `hsr`, `msr` or `lsr`.
    pub fn name(self) -> &'static str {
        match self {
            FibreType::Hsr => "hsr",
            FibreType::Msr => "msr",
            FibreType::Lsr => "lsr",
        }
    }

    /// The default parameters of this type (the IHC is the same for all three).
    pub fn params(self) -> NeuralParams {
        let hsr = NeuralParams::default();
        match self {
            FibreType::Hsr => hsr,
            FibreType::Msr => NeuralParams {
                release_offset_v: MSR_OFFSET_V,
                release_slope_v: MSR_SLOPE_V,
                release_max_per_s: MSR_MAX_PER_S,
                ..hsr
            },
            FibreType::Lsr => NeuralParams {
                release_offset_v: LSR_OFFSET_V,
                release_slope_v: LSR_SLOPE_V,
                release_max_per_s: LSR_MAX_PER_S,
                ..hsr
            },
        }
    }
}

/// The release threshold offset and slope (V) and the release cap (1/s) of medium- and
/// low-spontaneous fibres.
const MSR_OFFSET_V: f64 = 8.79e-3;
const MSR_SLOPE_V: f64 = 5.45e-3;
const MSR_MAX_PER_S: f64 = 296.0;
const LSR_OFFSET_V: f64 = 21.0e-3;
const LSR_SLOPE_V: f64 = 4.14e-3;
const LSR_MAX_PER_S: f64 = 382.0;

/// Parameters of the IHC and synapse of one fibre type (SI units; rates in spikes/s). The
/// default is a high-spontaneous-rate fibre ([`FibreType::params`] gives the others).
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
    /// Corner of each of the three synaptic low-pass sections, Hz (default 2500).
    pub synapse_lowpass_hz: f64,
    /// `V_off`, the release threshold above rest, V (default 0: a high-spontaneous fibre).
    pub release_offset_v: f64,
    /// `V_s`, the potential for an e-fold increase of release, V (default 2.56e-3).
    pub release_slope_v: f64,
    /// `k_rest`, release at rest without offset, 1/s (default 7.87).
    pub release_at_rest_per_s: f64,
    /// `k_max`, the soft cap of release, 1/s (default 384: with `g_IL`, the rapid adaptation).
    pub release_max_per_s: f64,
    /// `g_IL`, exchange between the local and immediate stores per unit immediate volume, 1/s
    /// (default 53.8: with `k_max`, the rapid adaptation).
    pub immediate_store_per_s: f64,
    /// `g_LI`, the same exchange per unit local volume, 1/s (default 5.45).
    pub local_store_exchange_per_s: f64,
    /// `g_LG`, refill of the local store from the global one, 1/s (default 15.0: with `g_LI`,
    /// the short-term adaptation).
    pub local_store_refill_per_s: f64,
    /// `R_s`, spikes per unit of released transmitter (default 7.38).
    pub rate_scale: f64,
    /// `τ_ref`, the dead time of the discharge, s (default 0.2e-3).
    pub refractory_s: f64,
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
            synapse_lowpass_hz: 2500.0,
            release_offset_v: 0.0,
            release_slope_v: 2.56e-3,
            release_at_rest_per_s: 7.87,
            release_max_per_s: 384.0,
            immediate_store_per_s: 53.8,
            local_store_exchange_per_s: 5.45,
            local_store_refill_per_s: 15.0,
            rate_scale: 7.38,
            refractory_s: 0.2e-3,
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
        let pos = |f, v: f64| check(f, v, v > 0.0 && v.is_finite(), "> 0 and finite");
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
        pos("synapse_lowpass_hz", self.synapse_lowpass_hz)?;
        let off = self.release_offset_v;
        check("release_offset_v", off, (0.0..=0.1).contains(&off), "in 0..=0.1 V")?;
        pos("release_slope_v", self.release_slope_v)?;
        pos("release_at_rest_per_s", self.release_at_rest_per_s)?;
        check(
            "release_max_per_s",
            self.release_max_per_s,
            self.release_max_per_s > self.release_at_rest_per_s && self.release_max_per_s.is_finite(),
            "> release_at_rest_per_s and finite",
        )?;
        pos("immediate_store_per_s", self.immediate_store_per_s)?;
        pos("local_store_exchange_per_s", self.local_store_exchange_per_s)?;
        pos("local_store_refill_per_s", self.local_store_refill_per_s)?;
        pos("rate_scale", self.rate_scale)?;
        let t = self.refractory_s;
        check("refractory_s", t, (0.0..=0.01).contains(&t), "in 0..=0.01 s")?;
        Ok(())
    }

    /// The release `k` (1/s) at filtered potential `v_f` (V).
    fn release(&self, v_f: f64) -> f64 {
        let e = self.release_at_rest_per_s
            * ((v_f - self.resting_potential_v - self.release_offset_v) / self.release_slope_v).min(50.0).exp();
        e / (1.0 + e / self.release_max_per_s)
    }

    /// The stores `(c_I, c_L)` in steady state at release `k` (1/s).
    fn stores_at(&self, k: f64) -> (f64, f64) {
        let (g_il, g_li, g_lg) =
            (self.immediate_store_per_s, self.local_store_exchange_per_s, self.local_store_refill_per_s);
        let c_i = 1.0 / (1.0 + k / g_il * (1.0 + g_li / g_lg));
        (c_i, c_i * (1.0 + k / g_il))
    }

    /// The discharge rate (spikes/s) of release `k` (1/s) from an immediate store at `c_i`.
    fn rate(&self, k: f64, c_i: f64) -> f64 {
        let r = self.rate_scale * k * c_i;
        r / (1.0 + r * self.refractory_s)
    }

    /// The spontaneous rate, spikes/s: the rate at rest in steady state.
    pub fn spontaneous_rate(&self) -> f64 {
        let k = self.release(self.resting_potential_v);
        self.rate(k, self.stores_at(k).0)
    }

    /// The largest adapted rate, spikes/s: the steady rate as release grows to `k_max`.
    pub fn saturated_rate(&self) -> f64 {
        let k = self.release_max_per_s;
        self.rate(k, self.stores_at(k).0)
    }
}

/// The neural drive of a set of channels (segments) for one fibre type, stepped at `dt`.
///
/// The channels' state is kept as one array per quantity, so that a step runs over them in
/// SIMD lanes (AVX2 and FMA where the CPU has them, by the same runtime dispatch as the
/// cochlea's kernels) with the branch-free [`crate::active::met::exp`].
#[derive(Debug, Clone)]
pub struct NeuralDrive {
    /// Step, s.
    dt: f64,
    channels: Vec<usize>,
    /// Per channel: the IHC potential `V` and its three low-passed versions (V), the immediate
    /// and local stores (dimensionless, the global store is 1), and the rate (spikes/s).
    v: Vec<f64>,
    lowpass: [Vec<f64>; 3],
    c_i: Vec<f64>,
    c_l: Vec<f64>,
    /// This step's RL velocity of each channel (m/s), gathered from the segments.
    input: Vec<f64>,
    /// Per channel, the factor on the RL velocity that drives the IHC: 1, or below 1 for an
    /// inner-hair-cell / neural hearing loss ([`crate::hearing_loss`]).
    input_gain: Vec<f64>,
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
        let k_rest = p.release(vr);
        let (c_i, c_l) = p.stores_at(k_rest);
        let n = channels.len();
        let mut d = Self {
            dt: dt_s,
            v: vec![vr; n],
            lowpass: [vec![vr; n], vec![vr; n], vec![vr; n]],
            c_i: vec![c_i; n],
            c_l: vec![c_l; n],
            input: vec![0.0; n],
            input_gain: vec![1.0; n],
            rate: vec![p.spontaneous_rate(); n],
            arch: faer::traits::pulp::Arch::new(),
            channels,
            c: Lanes {
                p,
                s1,
                g_max,
                g_k,
                x0: 0.5 * (lo + hi),
                lowpass: (-2.0 * std::f64::consts::PI * p.synapse_lowpass_hz * dt_s).exp(),
                dt_over_c: dt_s / p.ihc_capacitance_f,
                rest: (c_i, c_l),
            },
        };
        d.reset();
        Ok(d)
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

    /// The parameters.
    pub fn params(&self) -> &NeuralParams {
        &self.c.p
    }

    /// MET open probability at RL velocity `u` (m/s).
    pub fn open_probability(&self, u: f64) -> f64 {
        let (s0, s1, x0) = (self.c.p.met_sensitivity_m_per_s, self.c.s1, self.c.x0);
        let e0 = (-(u - x0) / s0).min(700.0).exp();
        let e1 = (-(u - x0) / s1).min(700.0).exp();
        1.0 / (1.0 + e0 * (1.0 + e1))
    }

    /// Advances one step with the RL velocity of every segment (m/s); returns each channel's
    /// instantaneous discharge rate, spikes/s. A non-finite input leaves the state as it was.
    pub fn step(&mut self, rl_velocity: &[f64]) -> &[f64] {
        for ((u, &seg), &g) in self.input.iter_mut().zip(&self.channels).zip(&self.input_gain) {
            *u = rl_velocity.get(seg).copied().unwrap_or(f64::NAN) * g;
        }
        let Self { c, input, v, lowpass: [l1, l2, l3], c_i, c_l, rate, arch, dt, .. } = self;
        arch.dispatch(StepLanes { c: *c, dt: *dt, input, v, l1, l2, l3, c_i, c_l, rate });
        &self.rate
    }

    /// Sets each channel's factor on its IHC drive (`gains[k]` for channel `k`; 1 is the
    /// normal ear, `10^(-dB/20)` an IHC loss of dB). Factors must be finite and in 0..=1;
    /// a slice of another length is refused.
    pub fn set_input_gains(&mut self, gains: &[f64]) -> Result<(), NeuralError> {
        check("input_gains.len", gains.len() as f64, gains.len() == self.channels.len(), "the number of channels")?;
        for &g in gains {
            check("input_gains", g, (0.0..=1.0).contains(&g), "in 0..=1")?;
        }
        self.input_gain.copy_from_slice(gains);
        Ok(())
    }

    /// Back to rest.
    pub fn reset(&mut self) {
        let vr = self.c.p.resting_potential_v;
        self.v.fill(vr);
        self.lowpass.iter_mut().for_each(|l| l.fill(vr));
        self.c_i.fill(self.c.rest.0);
        self.c_l.fill(self.c.rest.1);
        self.rate.fill(self.c.p.spontaneous_rate());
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
    /// `e^{-2π f_c dt}` of the synaptic low-pass sections.
    lowpass: f64,
    /// `dt / C`, s/F.
    dt_over_c: f64,
    /// The stores `(c_I, c_L)` at rest.
    rest: (f64, f64),
}

/// One step of every channel, as a SIMD operation (its body is compiled for the CPU's
/// instruction set by [`faer::traits::pulp::Arch::dispatch`]).
struct StepLanes<'a> {
    c: Lanes,
    dt: f64,
    input: &'a [f64],
    v: &'a mut [f64],
    l1: &'a mut [f64],
    l2: &'a mut [f64],
    l3: &'a mut [f64],
    c_i: &'a mut [f64],
    c_l: &'a mut [f64],
    rate: &'a mut [f64],
}

impl Lanes {
    /// One step of the IHC of a channel at RL velocity `u` (finite): the MET conductance, the
    /// exact step of `C V' = -g (V - Et) - Gk (V - Ek)` for constant `g` over `dt`, and the
    /// three low-pass sections (exact for a held input). Returns `(V, l1, l2, l3)`, V.
    #[inline(always)]
    fn ihc(&self, u: f64, v: f64, l: [f64; 3]) -> (f64, f64, f64, f64) {
        let Lanes { p, s1, g_max, g_k, x0, lowpass, dt_over_c, .. } = *self;
        let (et, ek, s0) = (p.endocochlear_potential_v, p.potassium_potential_v, p.met_sensitivity_m_per_s);
        let exp = crate::active::met::exp;
        // The open probability (`NeuralDrive::open_probability`) and the conductance.
        let e0 = exp(((x0 - u) / s0).min(700.0));
        let e1 = exp(((x0 - u) / s1).min(700.0));
        let g = g_max / e0.mul_add(1.0 + e1, 1.0);
        let g_sum = g + g_k;
        let v_inf = g.mul_add(et, g_k * ek) / g_sum;
        let v = (v - v_inf).mul_add(exp(-dt_over_c * g_sum), v_inf);
        let l1 = (l[0] - v).mul_add(lowpass, v);
        let l2 = (l[1] - l1).mul_add(lowpass, l1);
        let l3 = (l[2] - l2).mul_add(lowpass, l2);
        (v, l1, l2, l3)
    }

    /// One step of a synapse at filtered potential `l3` (V) from stores `(c_I, c_L)`: the
    /// soft-capped release, the stores (the immediate one implicitly, stiff in `k`; the local
    /// one explicitly) and the rate with dead time. Returns `(c_I, c_L, R)`.
    #[inline(always)]
    fn synapse(&self, dt: f64, l3: f64, ci_old: f64, cl_old: f64) -> (f64, f64, f64) {
        let p = self.p;
        let (g_il, g_li, g_lg) = (p.immediate_store_per_s, p.local_store_exchange_per_s, p.local_store_refill_per_s);
        let v_base = p.resting_potential_v + p.release_offset_v;
        // Reciprocals of constants (hoisted out of the channel loop once inlined).
        let (inv_slope, inv_kmax) = (1.0 / p.release_slope_v, 1.0 / p.release_max_per_s);
        let e = p.release_at_rest_per_s * crate::active::met::exp(((l3 - v_base) * inv_slope).min(50.0));
        let k = e / e.mul_add(inv_kmax, 1.0);
        let ci = dt.mul_add(g_il * cl_old, ci_old) / dt.mul_add(g_il + k, 1.0);
        let cl = dt.mul_add(g_li * (ci - cl_old) + g_lg * (1.0 - cl_old), cl_old);
        let r = p.rate_scale * k * ci;
        (ci, cl, r / r.mul_add(p.refractory_s, 1.0))
    }
}

impl faer::traits::pulp::WithSimd for StepLanes<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: faer::traits::pulp::Simd>(self, _simd: S) {
        let c = self.c;
        let dt = self.dt;
        // Every array re-sliced to the channel count: the loop's indexing needs no checks.
        let n = self.input.len();
        let (input, vv, ll1, ll2, ll3) =
            (&self.input[..n], &mut self.v[..n], &mut self.l1[..n], &mut self.l2[..n], &mut self.l3[..n]);
        let (cci, ccl, rr) = (&mut self.c_i[..n], &mut self.c_l[..n], &mut self.rate[..n]);
        for j in 0..n {
            let u_in = input[j];
            // A non-finite input leaves the channel as it was (selected, not branched).
            let ok = u_in.is_finite();
            let u = if ok { u_in } else { c.x0 };
            let (v, l1, l2, l3) = c.ihc(u, vv[j], [ll1[j], ll2[j], ll3[j]]);
            let (ci, cl, rate) = c.synapse(dt, l3, cci[j], ccl[j]);
            if ok {
                (vv[j], ll1[j], ll2[j], ll3[j]) = (v, l1, l2, l3);
                (cci[j], ccl[j], rr[j]) = (ci, cl, rate);
            }
        }
    }
}

/// One step of the shared IHC of every channel and of the three synapses it drives.
struct StepShared<'a> {
    c: [Lanes; 3],
    dt: f64,
    input: &'a [f64],
    v: &'a mut [f64],
    l1: &'a mut [f64],
    l2: &'a mut [f64],
    l3: &'a mut [f64],
    c_i: [&'a mut [f64]; 3],
    c_l: [&'a mut [f64]; 3],
    rate: [&'a mut [f64]; 3],
}

impl faer::traits::pulp::WithSimd for StepShared<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: faer::traits::pulp::Simd>(self, _simd: S) {
        let [c0, c1, c2] = self.c;
        let dt = self.dt;
        let n = self.input.len();
        let (input, vv, ll1, ll2, ll3) =
            (&self.input[..n], &mut self.v[..n], &mut self.l1[..n], &mut self.l2[..n], &mut self.l3[..n]);
        let [ci0, ci1, ci2] = self.c_i;
        let [cl0, cl1, cl2] = self.c_l;
        let [r0, r1, r2] = self.rate;
        let (ci0, ci1, ci2) = (&mut ci0[..n], &mut ci1[..n], &mut ci2[..n]);
        let (cl0, cl1, cl2) = (&mut cl0[..n], &mut cl1[..n], &mut cl2[..n]);
        let (r0, r1, r2) = (&mut r0[..n], &mut r1[..n], &mut r2[..n]);
        for j in 0..n {
            let u_in = input[j];
            let ok = u_in.is_finite();
            let u = if ok { u_in } else { c0.x0 };
            let (v, l1, l2, l3) = c0.ihc(u, vv[j], [ll1[j], ll2[j], ll3[j]]);
            let s0 = c0.synapse(dt, l3, ci0[j], cl0[j]);
            let s1 = c1.synapse(dt, l3, ci1[j], cl1[j]);
            let s2 = c2.synapse(dt, l3, ci2[j], cl2[j]);
            if ok {
                (vv[j], ll1[j], ll2[j], ll3[j]) = (v, l1, l2, l3);
                (ci0[j], cl0[j], r0[j]) = s0;
                (ci1[j], cl1[j], r1[j]) = s1;
                (ci2[j], cl2[j], r2[j]) = s2;
            }
        }
    }
}

/// The three fibre types of a set of channels: one [`NeuralDrive`] per [`FibreType`], in the
/// order of [`FibreType::ALL`] (high, medium, low spontaneous rate), on the same channels and
/// input.
///
/// When the three share the IHC (the same MET, membrane and synaptic low-pass parameters, as
/// the defaults do: an inner hair cell synapses with fibres of all three types), the IHC is
/// stepped once per channel and drives the three synapses, which halves the cost; the rates
/// are bit-identical to those of three separate drives.
#[derive(Debug, Clone)]
pub struct Fibres {
    drives: [NeuralDrive; 3],
    /// The three share the IHC (so only the first drive's IHC state is stepped).
    shared_ihc: bool,
}

/// Whether two parameter sets give the same IHC and synaptic filter.
fn same_ihc(a: &NeuralParams, b: &NeuralParams) -> bool {
    let ihc = |p: &NeuralParams| {
        [
            p.met_sensitivity_m_per_s,
            p.met_resting_open_probability,
            p.ihc_capacitance_f,
            p.ihc_time_constant_s,
            p.endocochlear_potential_v,
            p.potassium_potential_v,
            p.resting_potential_v,
            p.synapse_lowpass_hz,
        ]
    };
    ihc(a) == ihc(b)
}

impl Fibres {
    /// The three types with their default parameters at `channels` (segment indices),
    /// stepped every `dt_s`.
    pub fn new(channels: Vec<usize>, dt_s: f64) -> Result<Self, NeuralError> {
        Self::with_params(FibreType::ALL.map(FibreType::params), channels, dt_s)
    }

    /// The three types with the parameters `p` (high, medium, low spontaneous rate).
    pub fn with_params(p: [NeuralParams; 3], channels: Vec<usize>, dt_s: f64) -> Result<Self, NeuralError> {
        let [h, m, l] = p;
        Ok(Self {
            shared_ihc: same_ihc(&h, &m) && same_ihc(&h, &l),
            drives: [
                NeuralDrive::new(h, channels.clone(), dt_s)?,
                NeuralDrive::new(m, channels.clone(), dt_s)?,
                NeuralDrive::new(l, channels, dt_s)?,
            ],
        })
    }

    /// The segments of the channels.
    pub fn channels(&self) -> &[usize] {
        self.drives[0].channels()
    }

    /// The step, s.
    pub fn dt_s(&self) -> f64 {
        self.drives[0].dt
    }

    /// Sets each channel's factor on its IHC drive, for all three types
    /// ([`NeuralDrive::set_input_gains`]).
    pub fn set_input_gains(&mut self, gains: &[f64]) -> Result<(), NeuralError> {
        self.drives.iter_mut().try_for_each(|d| d.set_input_gains(gains))
    }

    /// Advances one step with the RL velocity of every segment (m/s); returns each type's
    /// rates (spikes/s), high, medium, low.
    pub fn step(&mut self, rl_velocity: &[f64]) -> [&[f64]; 3] {
        let [h, m, l] = &mut self.drives;
        if !self.shared_ihc {
            return [h.step(rl_velocity), m.step(rl_velocity), l.step(rl_velocity)];
        }
        for ((u, &seg), &g) in h.input.iter_mut().zip(&h.channels).zip(&h.input_gain) {
            *u = rl_velocity.get(seg).copied().unwrap_or(f64::NAN) * g;
        }
        let NeuralDrive { c, input, v, lowpass: [l1, l2, l3], c_i, c_l, rate, arch, dt, .. } = h;
        arch.dispatch(StepShared {
            c: [*c, m.c, l.c],
            dt: *dt,
            input,
            v,
            l1,
            l2,
            l3,
            c_i: [c_i, &mut m.c_i, &mut l.c_i],
            c_l: [c_l, &mut m.c_l, &mut l.c_l],
            rate: [rate, &mut m.rate, &mut l.rate],
        });
        [&h.rate, &m.rate, &l.rate]
    }

    /// Back to rest.
    pub fn reset(&mut self) {
        self.drives.iter_mut().for_each(NeuralDrive::reset);
    }
}

/// One window of `cochlea/profile` as [`EnvelopeDrive`] reads it: per segment, in the f32 the
/// message carries.
#[derive(Debug, Clone, Copy)]
pub struct ProfileWindow<'a> {
    /// `max |ξ_r|` over the window, m.
    pub rl_peak_m: &'a [f32],
    /// The root mean square of `u_r` over the window, m/s (empty when the profile does not
    /// carry it, e.g. from a cochlea of an earlier version).
    pub rl_velocity_rms_m_per_s: &'a [f32],
    /// The root mean square of `ξ_r` over the window, m (empty likewise).
    pub rl_displacement_rms_m: &'a [f32],
    /// Model steps since the previous window (the window's length in steps).
    pub steps: usize,
}

/// The lowest and highest carrier [`EnvelopeDrive`] uses, Hz (the highest also at most a
/// quarter of the step rate).
const CARRIER_MIN_HZ: f64 = 20.0;
const CARRIER_MAX_HZ: f64 = 30_000.0;

/// The neural drive of the three fibre types rebuilt from `cochlea/profile`, for a readout
/// that gets no full-rate frames (the cochlea on another host).
///
/// Each channel `k` (segment `i_k`) is driven by a sinusoid with the RL velocity's power and
/// mean frequency over each window:
/// `u_k(t) = √2 U_k(t) sin φ_k(t)`, `φ_k' = 2π f_k`, with `U_k` the window's rms of `u_r`
/// (interpolated linearly from one window's to the next over the steps between them, so one
/// window of latency) and `f_k = rms(u_r) / (2π rms(ξ_r))` — for a narrow-band response
/// `ξ = Σ a_j sin(2π f_j t)` this is `(Σ a_j² f_j² / Σ a_j²)^{1/2}`, Rice's mean frequency;
/// for a tone, its frequency exactly. Each segment's own response gives its carrier, so two
/// tones or broadband sound drive every place at the frequencies that reach it (clamped to
/// 20 Hz – 30 kHz and a quarter of the step rate).
///
/// Profiles without the rms fields (an earlier cochlea's) fall back to the peak: `U_k` from
/// `max |ξ_r|` as a tone's (`2π f_k max|ξ_r| / √2`) at `f_k = min(CF_k, f_peak)`, the
/// frequency of the profile's peak place basal of it (right for one tone only).
///
/// What this keeps: rates, the rate–place pattern and adaptation of all three types, to the
/// window's resolution (10 ms at the default 100 Hz). What it loses: the envelope's
/// fluctuations within a window (noise and speech drive a steady carrier of the same power),
/// and phase locking to the stimulus's waveform (it is to `f_k`).
#[derive(Debug, Clone)]
pub struct EnvelopeDrive {
    fibres: Fibres,
    x_m: Vec<f64>,
    greenwood: crate::greenwood::Greenwood,
    /// Each channel's carrier, rad/s, and phase, rad.
    omega: Vec<f64>,
    phase: Vec<f64>,
    /// Each channel's velocity amplitude `√2 U_k` at the end of the previous window, m/s.
    previous: Vec<f64>,
    target: Vec<f64>,
    velocity: Vec<f64>,
}

impl EnvelopeDrive {
    /// The three fibre types (default parameters) at `channels` (segment indices into `x_m`,
    /// the segment positions in m), stepped at `dt_s`.
    pub fn new(
        channels: Vec<usize>,
        x_m: &[f64],
        greenwood: crate::greenwood::Greenwood,
        dt_s: f64,
    ) -> Result<Self, NeuralError> {
        Self::with_fibres(Fibres::new(channels, dt_s)?, x_m, greenwood)
    }

    /// Sets each channel's factor on its IHC drive ([`Fibres::set_input_gains`]).
    pub fn set_input_gains(&mut self, gains: &[f64]) -> Result<(), NeuralError> {
        self.fibres.set_input_gains(gains)
    }

    /// `fibres` driven from profiles of segments at `x_m` (m).
    pub fn with_fibres(
        fibres: Fibres,
        x_m: &[f64],
        greenwood: crate::greenwood::Greenwood,
    ) -> Result<Self, NeuralError> {
        for &c in fibres.channels() {
            check("channels", c as f64, c < x_m.len(), "below the segment count")?;
        }
        let n = fibres.channels().len();
        let omega =
            fibres.channels().iter().map(|&c| 2.0 * std::f64::consts::PI * greenwood.frequency_hz(x_m[c])).collect();
        Ok(Self {
            fibres,
            x_m: x_m.to_vec(),
            greenwood,
            omega,
            phase: vec![0.0; n],
            previous: vec![0.0; n],
            target: vec![0.0; n],
            velocity: vec![0.0; x_m.len()],
        })
    }

    /// The channels' segments.
    pub fn channels(&self) -> &[usize] {
        self.fibres.channels()
    }

    /// Segments of the profiles it takes.
    pub fn segments(&self) -> usize {
        self.x_m.len()
    }

    /// Steps through one window; `each` gets every step's rates (spikes/s) of the three types.
    /// A profile of another length, or a non-finite value, holds the channel's previous
    /// envelope and carrier.
    pub fn push_profile(&mut self, w: &ProfileWindow<'_>, mut each: impl FnMut([&[f64]; 3])) {
        use std::f64::consts::{PI, SQRT_2};
        let n = self.x_m.len();
        let dt = self.fibres.dt_s();
        let f_max = CARRIER_MAX_HZ.min(0.25 / dt);
        let fits = w.rl_peak_m.len() == n;
        let has_rms = fits && w.rl_velocity_rms_m_per_s.len() == n && w.rl_displacement_rms_m.len() == n;
        // Without the rms fields: the one-tone rule from the peak profile.
        let f_peak = (fits && !has_rms)
            .then(|| {
                let e: Vec<f64> =
                    w.rl_peak_m.iter().map(|v| if v.is_finite() { f64::from(v.abs()) } else { 0.0 }).collect();
                crate::place::locate(&e, &self.x_m, -20.0).map(|p| p.peak.characteristic_frequency_hz(&self.greenwood))
            })
            .flatten();
        for (k, &seg) in self.fibres.drives[0].channels.iter().enumerate() {
            let cf = self.greenwood.frequency_hz(self.x_m[seg]);
            if has_rms {
                let (u, xi) = (f64::from(w.rl_velocity_rms_m_per_s[seg]), f64::from(w.rl_displacement_rms_m[seg]));
                if !(u.is_finite() && xi.is_finite()) {
                    continue;
                }
                let f = if xi > 0.0 && u > 0.0 {
                    (u / (2.0 * PI * xi)).clamp(CARRIER_MIN_HZ, f_max)
                } else {
                    cf.min(f_max)
                };
                self.omega[k] = 2.0 * PI * f;
                self.target[k] = SQRT_2 * u.abs();
            } else if fits {
                let peak = f64::from(w.rl_peak_m[seg]);
                if !peak.is_finite() {
                    continue;
                }
                if let Some(f_peak) = f_peak {
                    self.omega[k] = 2.0 * PI * cf.min(f_peak).clamp(CARRIER_MIN_HZ, f_max);
                }
                self.target[k] = self.omega[k] * peak.abs();
            }
        }
        let steps = w.steps;
        for s in 0..steps {
            let t = (s + 1) as f64 / steps as f64;
            for (k, &seg) in self.fibres.drives[0].channels.iter().enumerate() {
                let a = self.previous[k] + (self.target[k] - self.previous[k]) * t;
                self.phase[k] = (self.phase[k] + self.omega[k] * dt) % (2.0 * PI);
                self.velocity[seg] = a * self.phase[k].sin();
            }
            each(self.fibres.step(&self.velocity));
        }
        self.previous.copy_from_slice(&self.target);
    }

    /// Back to rest (a new stream).
    pub fn reset(&mut self) {
        self.fibres.reset();
        self.phase.fill(0.0);
        self.previous.fill(0.0);
        self.target.fill(0.0);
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

/// [`FrameAverage`] of the three fibre types of [`Fibres`].
#[derive(Debug, Clone)]
pub struct FibreAverage {
    types: [FrameAverage; 3],
}

impl FibreAverage {
    /// Frames of `steps` steps over `channels` channels of each type.
    pub fn new(channels: usize, steps: usize) -> Self {
        Self { types: std::array::from_fn(|_| FrameAverage::new(channels, steps)) }
    }

    /// Adds one step of the three types; returns their mean rates when the frame completes.
    pub fn push(&mut self, rates: [&[f64]; 3]) -> Option<[Vec<f64>; 3]> {
        let [h, m, l] = &mut self.types;
        match (h.push(rates[0]), m.push(rates[1]), l.push(rates[2])) {
            (Some(h), Some(m), Some(l)) => Some([h, m, l]),
            _ => None,
        }
    }
}

/// Spike trains of `fibres` fibres per channel drawn from the discharge rates of a
/// [`NeuralDrive`] (one fibre type): a renewal process with the drive's absolute dead time,
/// seeded and reproducible.
///
/// The drive's rate `R` is that of a Poisson process of hazard `r` with dead time `τ`,
/// `R = r / (1 + r τ)`. Each fibre is dead for the `n_d = round(τ / dt)` steps after a spike;
/// after that it fires at step `k` with probability `p_k = R_k dt / (1 − R_k n_d dt)`, so that
/// the mean interval `n_d dt + dt / p` is `1 / R` for a steady rate. The steps to the next
/// spike are drawn once per spike by time rescaling: an exponential deviate `E` (from
/// `seed`, the fibre and its spike count, counter-based) is spent by the hazard
/// `−ln(1 − p_k)` of each live step, and the fibre fires at the step that exhausts it. So a
/// step costs one subtraction per live fibre and a deviate per spike.
#[derive(Debug, Clone)]
pub struct SpikeTrains {
    dt: f64,
    /// Dead time in steps.
    dead_steps: u64,
    fibres: usize,
    seed: u64,
    step: u64,
    /// Per fibre (channel-major): the first step it can fire again, the hazard left before
    /// its next spike, and its spikes so far.
    live_from: Vec<u64>,
    hazard_left: Vec<f64>,
    count: Vec<u64>,
}

impl SpikeTrains {
    /// `fibres` fibres on each of `channels` channels, with the dead time of `p`, stepped at
    /// `dt_s`, reproducible from `seed`.
    pub fn new(p: &NeuralParams, channels: usize, fibres: usize, dt_s: f64, seed: u64) -> Result<Self, NeuralError> {
        check("fibres", fibres as f64, fibres <= 1000, "<= 1000 per channel")?;
        check("dt_s", dt_s, dt_s > 0.0 && dt_s <= 1e-4, "> 0 and <= 1e-4 s")?;
        let n = channels * fibres;
        let mut t = Self {
            dt: dt_s,
            dead_steps: (p.refractory_s / dt_s).round() as u64,
            fibres,
            seed,
            step: 0,
            live_from: vec![0; n],
            hazard_left: vec![0.0; n],
            count: vec![0; n],
        };
        t.reset();
        Ok(t)
    }

    /// Back to step 0 (a new stream), every fibre live and its draws started again.
    pub fn reset(&mut self) {
        self.step = 0;
        self.live_from.fill(0);
        self.count.fill(0);
        for j in 0..self.hazard_left.len() {
            self.hazard_left[j] = self.deviate(j, 0);
        }
    }

    /// An exponential deviate (mean 1) for spike `k` of fibre `j`.
    fn deviate(&self, j: usize, k: u64) -> f64 {
        use crate::stimulus::splitmix64;
        let z = splitmix64(self.seed ^ splitmix64((j as u64) << 40 ^ k));
        let u = ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
        -u.ln()
    }

    /// One step with each channel's discharge rate (spikes/s, as [`NeuralDrive::step`] gives
    /// it); `spike(channel, fibre)` is called for every fibre that fires in this step. A
    /// non-finite or negative rate counts as zero.
    pub fn step(&mut self, rates: &[f64], mut spike: impl FnMut(usize, usize)) {
        let (dt, nd) = (self.dt, self.dead_steps);
        for (c, &r) in rates.iter().enumerate().take(self.live_from.len() / self.fibres.max(1)) {
            let r = if r.is_finite() && r > 0.0 { r } else { 0.0 };
            // p = R dt / (1 - R n_d dt) (below 1: R < 1/τ), and its hazard -ln(1 - p).
            let p = (r * dt / (1.0 - r * nd as f64 * dt).max(1e-9)).min(0.999);
            let hazard = if p < 0.05 { p * (1.0 + p * (0.5 + p * (1.0 / 3.0 + 0.25 * p))) } else { -(-p).ln_1p() };
            for f in 0..self.fibres {
                let j = c * self.fibres + f;
                if self.step < self.live_from[j] {
                    continue;
                }
                self.hazard_left[j] -= hazard;
                if self.hazard_left[j] <= 0.0 {
                    spike(c, f);
                    self.count[j] += 1;
                    self.live_from[j] = self.step + nd + 1;
                    self.hazard_left[j] = self.deviate(j, self.count[j]);
                }
            }
        }
        self.step += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rest_is_exact_and_the_constants_follow() {
        for t in FibreType::ALL {
            let p = t.params();
            let mut d = NeuralDrive::new(p, vec![0, 1], 1e-5).unwrap();
            assert!((d.open_probability(0.0) - 0.1).abs() < 1e-12);
            // At rest the membrane stays at -60 mV and the rate at spont.
            for _ in 0..1000 {
                d.step(&[0.0, 0.0]);
            }
            assert!((d.v[0] + 0.06).abs() < 1e-12);
            let spont = p.spontaneous_rate();
            assert!((d.step(&[0.0, 0.0])[0] / spont - 1.0).abs() < 1e-9, "{t:?}");
            // A NaN leaves the state.
            let before = (d.v[1], d.c_i[1], d.c_l[1], d.rate[1]);
            d.step(&[0.0, f64::NAN]);
            assert_eq!((d.v[1], d.c_i[1], d.c_l[1], d.rate[1]), before);
        }
        let bad = NeuralParams { release_max_per_s: 1.0, ..Default::default() };
        assert!(NeuralDrive::new(bad, vec![0], 1e-5).unwrap_err().to_string().contains("release_max_per_s"));
        assert_eq!(NeuralDrive::evenly_spaced(700, 100)[0], 3);
        assert_eq!(NeuralDrive::evenly_spaced(700, 100).len(), 100);
    }

    /// The steady state of the stores solves their equations.
    #[test]
    fn the_stores_steady_state_is_a_fixed_point() {
        let p = NeuralParams::default();
        for k in [1.0, 20.0, 300.0, 4000.0] {
            let (ci, cl) = p.stores_at(k);
            let (g_il, g_li, g_lg) =
                (p.immediate_store_per_s, p.local_store_exchange_per_s, p.local_store_refill_per_s);
            assert!((g_il * (cl - ci) - k * ci).abs() < 1e-9 * k.max(1.0));
            assert!((g_li * (ci - cl) + g_lg * (1.0 - cl)).abs() < 1e-9);
        }
        assert!(p.saturated_rate() > p.spontaneous_rate());
    }
}

/// Why a tone response could not be computed.
#[derive(Debug, thiserror::Error)]
pub enum ResponseError {
    /// A bad cochlea configuration.
    #[error(transparent)]
    Model(#[from] crate::active::ModelError),
    /// The cochlea could not step.
    #[error(transparent)]
    Step(#[from] crate::active::StepError),
    /// A bad tone.
    #[error(transparent)]
    Stimulus(#[from] crate::stimulus::StimulusError),
    /// A bad fibre parameter.
    #[error(transparent)]
    Neural(#[from] NeuralError),
    /// A request outside its bounds.
    #[error("tone response {0}")]
    OutOfRange(#[from] OutOfRange),
}

/// The bin of [`FibreResponse::psth_per_s`], s.
pub const PSTH_BIN_S: f64 = 1e-3;

/// How long [`tone_at_cf`] follows each tone after its end, s (the recovery).
pub const AFTER_TONE_S: f64 = 0.1;

/// The response of the three fibre types of the channel whose CF is a tone's frequency.
#[derive(Debug, Clone, Serialize)]
pub struct ToneResponse {
    /// The tone's frequency, Hz.
    pub frequency_hz: f64,
    /// The channel: the segment at the tone's Greenwood place.
    pub segment: usize,
    /// Its characteristic frequency (Greenwood's at the segment's centre), Hz.
    pub cf_hz: f64,
    /// The levels, dB SPL.
    pub levels_db_spl: Vec<f64>,
    /// The tone's duration, s.
    pub duration_s: f64,
    /// One entry per fibre type.
    pub fibres: Vec<FibreResponse>,
}

/// One fibre type's response to a tone at each level.
#[derive(Debug, Clone, Serialize)]
pub struct FibreResponse {
    /// The fibre type.
    #[serde(rename = "type")]
    pub fibre: FibreType,
    /// The rate in silence, spikes/s.
    pub spont_rate_per_s: f64,
    /// The largest rate in 1 ms bins over the tone's first 25 ms (the onset, after the
    /// travelling wave's delay to the channel: up to ≈ 15 ms at low CFs), spikes/s.
    pub onset_rate_per_s: Vec<f64>,
    /// The mean rate over the tone's second half, spikes/s.
    pub adapted_rate_per_s: Vec<f64>,
    /// The vector strength of the rate at the tone's frequency over its second half.
    pub vector_strength: Vec<f64>,
    /// The mean rate from 15 to 35 ms after the tone's end (after the cochlea's ringing), spikes/s.
    pub recovery_rate_per_s: Vec<f64>,
    /// Per level, the rate in [`PSTH_BIN_S`] bins from the tone's start to
    /// [`AFTER_TONE_S`] after its end, spikes/s.
    pub psth_per_s: Vec<Vec<f64>>,
}

/// Tones of `frequency_hz` at each of `levels_db_spl` for `duration_s`, each from rest and
/// followed by [`AFTER_TONE_S`] of silence, through the cochlea of `config` (stapes input as
/// acceleration, the suite's level map) and the three fibre types of the channel at the
/// tone's Greenwood place.
pub fn tone_at_cf(
    config: &crate::active::CochleaConfig,
    frequency_hz: f64,
    levels_db_spl: &[f64],
    duration_s: f64,
) -> Result<ToneResponse, ResponseError> {
    use crate::active::{Cochlea, Frames, StapesInput};
    check("duration_s", duration_s, (0.01..=10.0).contains(&duration_s), "in 0.01..=10 s")?;
    let config = crate::active::CochleaConfig { input: StapesInput::Acceleration, ..config.clone() };
    let mut cochlea = Cochlea::new(config)?;
    let dt = cochlea.dt_s();
    let x_m = cochlea.segment_table().x_m.clone();
    let greenwood = cochlea.config().params.greenwood;
    let place = greenwood.place_m(frequency_hz);
    let segment = (0..x_m.len()).fold(0, |b, i| if (x_m[i] - place).abs() < (x_m[b] - place).abs() { i } else { b });
    let mut drives = FibreType::ALL
        .iter()
        .map(|t| NeuralDrive::new(t.params(), vec![segment], dt))
        .collect::<Result<Vec<_>, _>>()?;
    let tone_steps = (duration_s / dt).round() as usize;
    let total = tone_steps + (AFTER_TONE_S / dt).round() as usize;
    let bin = (PSTH_BIN_S / dt).round().max(1.0) as usize;
    let mut fibres: Vec<FibreResponse> = FibreType::ALL
        .iter()
        .map(|&t| FibreResponse {
            fibre: t,
            spont_rate_per_s: t.params().spontaneous_rate(),
            onset_rate_per_s: Vec::new(),
            adapted_rate_per_s: Vec::new(),
            vector_strength: Vec::new(),
            recovery_rate_per_s: Vec::new(),
            psth_per_s: Vec::new(),
        })
        .collect();
    let mut frames = Frames::<f64>::new(cochlea.segments(), 100);
    let omega_dt = 2.0 * std::f64::consts::PI * frequency_hz * dt;
    for &level in levels_db_spl {
        let tone = crate::stimulus::Stimulus::tone(frequency_hz, level, duration_s);
        tone.validate()?;
        let x = tone.render(StapesInput::Acceleration, dt, total)?;
        cochlea.reset();
        drives.iter_mut().for_each(NeuralDrive::reset);
        let mut rates = vec![Vec::with_capacity(total); drives.len()];
        for chunk in x.chunks(100) {
            cochlea.step_block(chunk, &mut frames)?;
            for s in 0..chunk.len() {
                let u = frames.rl_velocity(s);
                for (d, r) in drives.iter_mut().zip(&mut rates) {
                    r.push(d.step(u)[0]);
                }
            }
        }
        let half = tone_steps / 2;
        let after = |s: f64| tone_steps + (s / dt).round() as usize;
        for (f, r) in fibres.iter_mut().zip(&rates) {
            let psth: Vec<f64> = r.chunks(bin).map(|c| c.iter().sum::<f64>() / c.len() as f64).collect();
            let onset_bins = ((0.025_f64.min(duration_s) / PSTH_BIN_S) as usize).min(psth.len());
            f.onset_rate_per_s.push(psth[..onset_bins].iter().copied().fold(0.0, f64::max));
            let second = &r[half..tone_steps];
            let sum: f64 = second.iter().sum();
            f.adapted_rate_per_s.push(sum / second.len().max(1) as f64);
            let (mut re, mut im) = (0.0, 0.0);
            for (i, &v) in second.iter().enumerate() {
                let ph = omega_dt * (half + i) as f64;
                re += v * ph.cos();
                im += v * ph.sin();
            }
            f.vector_strength.push(if sum > 0.0 { re.hypot(im) / sum } else { 0.0 });
            let rec = &r[after(0.015).min(total)..after(0.035).min(total)];
            f.recovery_rate_per_s.push(rec.iter().sum::<f64>() / rec.len().max(1) as f64);
            f.psth_per_s.push(psth);
        }
    }
    Ok(ToneResponse {
        frequency_hz,
        segment,
        cf_hz: greenwood.frequency_hz(x_m[segment]),
        levels_db_spl: levels_db_spl.to_vec(),
        duration_s,
        fibres,
    })
}
