//! Distortion-product otoacoustic emissions (DPOAEs): two primaries played into the sealed ear
//! canal of the two-port middle ear ([`Stapes::TwoPort`]), the ear-canal pressure recorded at
//! the probe, and its spectrum read at the distortion products.
//!
//! **Primaries.** `f2` and `f1 ≈ f2 / ratio` are put on a grid of `2 / T_win` (20 Hz for the
//! default 100 ms window), so that every primary and every distortion product `m f1 - n f2`
//! falls on a bin of the window's DFT (no leakage with a rectangular window) and every other
//! bin lies off the intermodulation lattice `gcd(f1, f2)`.
//!
//! **Calibration.** The probe's source pressure `p_src` of each primary is set so that the
//! *ear-canal* pressure `p_ec` of that primary has the wanted level: `|p_src| = p(L) /
//! |p_ec / p_src|`, the ratio from the linearised model's frequency response
//! ([`Cochlea::frequency_response`]). Levels are dB re 20 µPa **amplitude**, the project's
//! convention ([`crate::stimulus::db_spl_to_pa`]); subtract 3.01 dB for the rms dB SPL of
//! clinical data.
//!
//! **Analysis** (after the spec's DP protocol). The primaries start with a raised-cosine onset
//! and run for the whole duration; the last `T_win` is analysed. The noise floor is the mean
//! power of the 10 bins nearest `f_dp` that lie off the lattice (a deterministic model has no
//! physiological noise: the floor shows what is not steady, and numerical noise). A DP is
//! *present* when it is at least 6 dB above the floor; the response is *steady* when the two
//! halves of the window agree within 1 dB at `f_dp` and the floor is below −30 dB SPL.
//!
//! Click-evoked emissions (TEOAEs) are in [`teoae`].

pub mod teoae;

pub use faer::c64;

use crate::active::linear::LinearError;
use crate::active::{Cochlea, CochleaConfig, Frames, Met, ModelError, Stapes, StapesInput, StepError, Threads};
use crate::check::{within, OutOfRange};
use crate::stimulus::{db_spl_to_pa, pa_to_db_spl, STAPES_VELOCITY_PER_PA};

/// The scissors paradigm of Kummer, Janssen & Arnold (1998): `L1 = 0.4 L2 + 39` dB.
pub fn scissors_l1_db_spl(l2_db_spl: f64) -> f64 {
    0.4f64.mul_add(l2_db_spl, 39.0)
}

/// One DPOAE measurement's stimulus and analysis.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DpoaeParams {
    /// `f2`, Hz (before rounding to the grid; 100 Hz to a quarter of the sampling rate).
    pub f2_hz: f64,
    /// `f2 / f1` wanted (1.05 to 1.6; the grid moves it slightly).
    pub ratio: f64,
    /// `L1`, dB re 20 µPa amplitude in the ear canal (−20 to 100).
    pub l1_db_spl: f64,
    /// `L2`, dB re 20 µPa amplitude in the ear canal (−20 to 100).
    pub l2_db_spl: f64,
    /// The whole stimulus, s (default 0.2; at least the window plus the onset).
    pub duration_s: f64,
    /// `T_win`, the analysed end of it, s (default 0.1; 0.02 to 1).
    pub window_s: f64,
    /// The raised-cosine onset of both primaries, s (default 0.01).
    pub onset_s: f64,
}

impl Default for DpoaeParams {
    fn default() -> Self {
        Self {
            f2_hz: 2000.0,
            ratio: 1.22,
            l1_db_spl: 65.0,
            l2_db_spl: 55.0,
            duration_s: 0.2,
            window_s: 0.1,
            onset_s: 0.01,
        }
    }
}

/// One spectral component of the ear-canal pressure.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Component {
    /// Which: `"2f1-f2"`, `"2f2-f1"`, `"3f1-2f2"`, `"4f1-3f2"`, `"f2-f1"`, `"f1"`, `"f2"`.
    pub name: &'static str,
    /// Frequency, Hz.
    pub frequency_hz: f64,
    /// Level, dB re 20 µPa amplitude.
    pub level_db_spl: f64,
    /// Phase of `p_ec` re `cos(2π f t)`, rad.
    pub phase_rad: f64,
}

/// The result of [`measure`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Dpoae {
    /// `f1`, Hz, on the grid.
    pub f1_hz: f64,
    /// `f2`, Hz, on the grid.
    pub f2_hz: f64,
    /// `f2 / f1` as played.
    pub ratio_actual: f64,
    /// `2 f1 - f2`, Hz.
    pub fdp_hz: f64,
    /// `L1` and `L2` wanted, dB re 20 µPa amplitude.
    pub l1_db_spl: f64,
    /// See `l1_db_spl`.
    pub l2_db_spl: f64,
    /// The primaries' levels measured in `p_ec`, dB.
    pub l1_measured_db_spl: f64,
    /// See `l1_measured_db_spl`.
    pub l2_measured_db_spl: f64,
    /// The level of `2 f1 - f2` in `p_ec`, dB re 20 µPa amplitude.
    pub ldp_db_spl: f64,
    /// Its phase, rad.
    pub phase_dp_rad: f64,
    /// The off-lattice noise floor near `f_dp`, dB.
    pub noise_floor_db_spl: f64,
    /// `ldp_db_spl - noise_floor_db_spl`.
    pub snr_db: f64,
    /// `snr_db >= 6`.
    pub present: bool,
    /// The two halves of the window within 1 dB at `f_dp`, and the floor below −30 dB.
    pub steady: bool,
    /// `L_dp` of the first and the second half of the window, dB.
    pub halves_db_spl: [f64; 2],
    /// The other distortion products (and the primaries), in the order of [`Component::name`].
    pub other_dp: Vec<Component>,
    /// `gcd(f1, f2)`, Hz: the intermodulation lattice.
    pub lattice_hz: f64,
    /// The DFT's bin, `1 / T_win`, Hz.
    pub df_hz: f64,
    /// The analysed window `[t0, t1]`, s.
    pub window_s: [f64; 2],
    /// `G_me`, the ossicular gain of the two-port in use.
    pub ossicular_gain: f64,
}

/// Why a DPOAE could not be measured.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OaeError {
    /// A parameter out of range.
    #[error("parameter {0}")]
    Param(#[from] OutOfRange),
    /// The middle ear has no reverse path.
    #[error("params.stapes is {0:?}: emissions need the two-port middle ear (stapes: two_port), whose ear canal the cochlea drives back")]
    NoReversePath(Stapes),
    /// The model could not be built.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The calibration's frequency solve failed.
    #[error("calibrating the primaries: {0}")]
    Linear(#[from] LinearError),
    /// A step failed (the model diverged).
    #[error(transparent)]
    Step(#[from] StepError),
    /// A product name that is not one of the components, or whose frequency is not between 0
    /// and the Nyquist frequency.
    #[error("products: {0:?} is not one of 2f1-f2, 2f2-f1, 3f1-2f2, 4f1-3f2, f2-f1, f1, f2 with a frequency between 0 and fs/2")]
    UnknownProduct(String),
}

/// The grid of an analysis window of `window_s`: `2 / window_s`, Hz (20 Hz for 0.1 s).
pub fn grid_hz(window_s: f64) -> f64 {
    2.0 / window_s
}

/// `f` on the grid of `window_s` (at least one grid step), Hz.
pub fn on_grid(f_hz: f64, window_s: f64) -> f64 {
    let grid = grid_hz(window_s);
    (f_hz / grid).round().max(1.0) * grid
}

/// The primaries on the grid of `2 / window_s`: `(f1, f2)` in Hz.
pub fn primaries(p: &DpoaeParams) -> (f64, f64) {
    let grid = grid_hz(p.window_s);
    let f2 = (p.f2_hz / grid).round().max(2.0) * grid;
    let f1 = (f2 / p.ratio / grid).round().max(1.0) * grid;
    (f1, f2)
}

fn validate(p: &DpoaeParams, dt_s: f64) -> Result<(), OutOfRange> {
    within("window_s", p.window_s, 0.02, 1.0, ">= 0.02 and <= 1 s")?;
    within("onset_s", p.onset_s, 0.0, 0.1, ">= 0 and <= 0.1 s")?;
    within("duration_s", p.duration_s, p.window_s + p.onset_s, 10.0, ">= window_s + onset_s and <= 10 s")?;
    within("f2_hz", p.f2_hz, 100.0, 0.25 / dt_s, ">= 100 Hz and <= a quarter of the sampling rate")?;
    within("ratio", p.ratio, 1.05, 1.6, ">= 1.05 and <= 1.6")?;
    within("l1_db_spl", p.l1_db_spl, -20.0, 100.0, ">= -20 and <= 100 dB re 20 µPa")?;
    within("l2_db_spl", p.l2_db_spl, -20.0, 100.0, ">= -20 and <= 100 dB re 20 µPa")?;
    let (f1, f2) = primaries(p);
    within("f2_hz", f2 - f1, 1e-9, f64::INFINITY, "far enough above f1 that the grid keeps them apart")?;
    Ok(())
}

/// `p_ec / p_src` of the linearised model at `frequency_hz`: what the probe's source pressure
/// becomes in the sealed canal.
pub fn ear_canal_per_source(cochlea: &Cochlea, frequency_hz: f64) -> Result<c64, LinearError> {
    let r = cochlea.frequency_response(frequency_hz, c64::new(1.0, 0.0))?;
    let jw = c64::new(0.0, 2.0 * std::f64::consts::PI * frequency_hz);
    let source = c64::new(1.0, 0.0) / jw / STAPES_VELOCITY_PER_PA;
    Ok(r.ear_canal_pressure_pa / source)
}

/// `X(f) = (2 / n) Σ x_k e^{-j 2π f t_k}`, `t_k = t0 + k dt`: the complex amplitude (re
/// `cos`) of `x` at `f`.
fn amplitude(x: &[f64], t0: f64, dt: f64, f: f64) -> c64 {
    let w = 2.0 * std::f64::consts::PI * f;
    let (mut re, mut im) = (0.0, 0.0);
    // A rotating phasor, renormalised every 1024 samples.
    let step = c64::new((w * dt).cos(), -(w * dt).sin());
    let mut z = c64::new((w * t0).cos(), -(w * t0).sin());
    for (k, &v) in x.iter().enumerate() {
        re += v * z.re;
        im += v * z.im;
        z *= step;
        if k % 1024 == 1023 {
            let t = t0 + (k + 1) as f64 * dt;
            z = c64::new((w * t).cos(), -(w * t).sin());
        }
    }
    c64::new(re, im) * (2.0 / x.len() as f64)
}

fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// Plays the primaries of `p` into the ear canal of `config`'s two-port middle ear and reads
/// the distortion products from the ear-canal pressure. `config.input` is ignored (the
/// primaries are the probe's source pressure); the MET, integrator and parameters are used as
/// they are.
pub fn measure(config: &CochleaConfig, p: &DpoaeParams) -> Result<Dpoae, OaeError> {
    let recorded = record(config, p)?;
    Ok(analyse(p, &recorded))
}

/// The ear-canal pressure of a DPOAE run, Pa per step, with what [`analyse`] needs.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// `p_ec` after each step, Pa.
    pub ear_canal_pa: Vec<f64>,
    /// The step, s.
    pub dt_s: f64,
    /// `G_me` in use.
    pub ossicular_gain: f64,
    /// Steps of the stream before sample 0: sample `k` is `p_ec` after step `first_step + k +
    /// 1`, at time `(first_step + k + 1) dt` (the phases refer to the stream's time).
    pub first_step: u64,
}

/// The probe's source levels (dB re 20 µPa amplitude of `p_src`, the stimulus levels of the
/// flat middle ear's convention) that give primaries of `l1_db_spl` at `f1_hz` and `l2_db_spl`
/// at `f2_hz` in the ear canal of `config`'s two-port, from its linearised model.
pub fn source_levels(
    config: &CochleaConfig,
    [f1_hz, f2_hz]: [f64; 2],
    [l1_db_spl, l2_db_spl]: [f64; 2],
) -> Result<[f64; 2], OaeError> {
    if config.params.stapes != Stapes::TwoPort {
        return Err(OaeError::NoReversePath(config.params.stapes));
    }
    let mut lin = config.clone();
    lin.threads = Threads::One;
    if lin.met == Met::Boltzmann {
        lin.met = Met::Linear;
    }
    let lin = Cochlea::new(lin)?;
    let gain = |f: f64| -> Result<f64, LinearError> { Ok(20.0 * ear_canal_per_source(&lin, f)?.norm().log10()) };
    Ok([l1_db_spl - gain(f1_hz)?, l2_db_spl - gain(f2_hz)?])
}

/// Runs the primaries of `p` through `config` and returns the ear-canal pressure.
pub fn record(config: &CochleaConfig, p: &DpoaeParams) -> Result<Recording, OaeError> {
    play(config, p, |_, _, _| {})
}

/// Plays the primaries of `p` into `config`'s two-port (calibrated in the ear canal) and
/// records the ear-canal pressure; `on_block(cochlea, frames, first)` sees every block's
/// frames, `first` the index of its first step (0-based: frame `k` is after step `first + k +
/// 1`).
fn play(
    config: &CochleaConfig,
    p: &DpoaeParams,
    mut on_block: impl FnMut(&Cochlea, &Frames, usize),
) -> Result<Recording, OaeError> {
    let mut config = config.clone();
    if config.params.stapes != Stapes::TwoPort {
        return Err(OaeError::NoReversePath(config.params.stapes));
    }
    config.input = StapesInput::Velocity;
    validate(p, config.params.dt_s)?;
    let (f1, f2) = primaries(p);
    // The calibration: the linearised model (its MET linear, or off) on one thread.
    let [s1, s2] = source_levels(&config, [f1, f2], [p.l1_db_spl, p.l2_db_spl])?;
    let (a1, a2) = (db_spl_to_pa(s1), db_spl_to_pa(s2));
    let mut cochlea = Cochlea::new(config)?;
    let gain = cochlea.stapes_load().and_then(|s| s.ear_canal).map_or(0.0, |e| e.ossicular_gain);
    let dt = cochlea.dt_s();
    let total = (p.duration_s / dt).round() as usize;
    const BLOCK: usize = 1000;
    let mut frames = Frames::new(cochlea.segments(), BLOCK);
    let mut input = vec![0.0; BLOCK];
    let mut out = Vec::with_capacity(total);
    let (w1, w2) = (2.0 * std::f64::consts::PI * f1, 2.0 * std::f64::consts::PI * f2);
    let mut done = 0;
    while done < total {
        let len = BLOCK.min(total - done);
        for (k, v) in input[..len].iter_mut().enumerate() {
            let t = (done + k + 1) as f64 * dt;
            let ramp = if t < p.onset_s { 0.5 * (1.0 - (std::f64::consts::PI * t / p.onset_s).cos()) } else { 1.0 };
            *v = STAPES_VELOCITY_PER_PA * ramp * (a1 * (w1 * t).cos() + a2 * (w2 * t).cos());
        }
        cochlea.step_block(&input[..len], &mut frames)?;
        out.extend((0..len).map(|k| frames.ear_canal_pressure(k)));
        on_block(&cochlea, &frames, done);
        done += len;
    }
    Ok(Recording { ear_canal_pa: out, dt_s: dt, ossicular_gain: gain, first_step: 0 })
}

/// What [`source_profile`] linearises the MET about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Linearisation {
    /// Rest: `I(z) ≈ z`. The sources are then the whole remainder `I(z) - z`, including
    /// the primaries' suppression of the product's own amplification, which shows as large
    /// sources of opposite sign near the product's place.
    Rest,
    /// Each segment's mean slope under the primaries, `s_i = <I'(z_i(t))>` over the window:
    /// the product travels through the cochlea as the primaries leave it, and the sources are
    /// what is left, `I(z) - s_i z`.
    WorkingPoint,
}

/// Where one distortion product in the ear canal comes from (see [`source_profile`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SourceProfile {
    /// Which product, as [`Component::name`].
    pub name: &'static str,
    /// Its frequency, Hz.
    pub frequency_hz: f64,
    /// Segment centres, m from the stapes.
    pub place_m: Vec<f64>,
    /// Each segment's share of the ear-canal pressure, complex amplitude (Pa) re
    /// `cos(2π f t)`: `G_i N_i`, the linearised model's answer at the probe to the segment's
    /// Boltzmann remainder at this frequency.
    pub share_pa: Vec<c64>,
    /// The MET slope `s_i` each segment was linearised about (1: rest).
    pub met_slope: Vec<f64>,
    /// `Σ_i share_pa[i]`, Pa: the emission the sources explain.
    pub sum_pa: c64,
    /// The product in the recorded ear-canal pressure, Pa (the same window).
    pub measured_pa: c64,
    /// `Σ_i |share_pa[i]|`, Pa: what the sources would give in phase. `|sum_pa|` over it is
    /// the coherence of the generator (1: no cancellation).
    pub in_phase_pa: f64,
}

/// The sources of the distortion products of a DPOAE run, segment by segment.
///
/// The nonlinear model is a linearisation of itself, each segment's MET `I(z) ≈ s_i z`
/// (`z = alpha_d xi_r + alpha_v u_r`, A), driven by the remainder `n_i(t) = I(z_i(t)) - s_i
/// z_i(t)` of every segment; the split is exact for any `s_i` ([`Linearisation`]). In the
/// steady state each product at the probe is therefore `p_ec(f) = Σ_i G_i(f) N_i(f)`: `N_i`
/// the remainder's complex amplitude at `f` over the analysis window (from the model's
/// frames), `G_i` the linearisation's ear-canal pressure per ampere injected at segment `i`
/// ([`Cochlea::met_current_to_stapes`], `p_ec = -c v_s / (jω)`). `sum_pa` against
/// `measured_pa` checks the decomposition (superposition in the frequency domain against the
/// time-stepped model); `share_pa` says where the emission is generated and how much of it
/// cancels on the way to the base (`|sum_pa| / in_phase_pa`). The run is [`record`]'s (the same
/// primaries and calibration); `products` are names of [`Component`] (`"2f1-f2"`,
/// `"3f1-2f2"`, …).
pub fn source_profile(
    config: &CochleaConfig,
    p: &DpoaeParams,
    products: &[&str],
    about: Linearisation,
) -> Result<Vec<SourceProfile>, OaeError> {
    let (f1, f2) = primaries(p);
    let mut freqs = Vec::with_capacity(products.len());
    for &name in products {
        let (name, f) = product(name, f1, f2).ok_or_else(|| OaeError::UnknownProduct(name.to_owned()))?;
        if !(f > 0.0 && f < 0.5 / config.params.dt_s) {
            return Err(OaeError::UnknownProduct(name.to_owned()));
        }
        freqs.push((name, f));
    }
    let dt = config.params.dt_s;
    let total = (p.duration_s / dt).round() as usize;
    let window = ((p.window_s / dt).round() as usize).min(total);
    let start = total - window;
    let n = config.params.segments;
    // Σ_k I(z_i) e^{-jω t_k} and Σ_k z_i e^{-jω t_k} per product and segment, and Σ_k I'(z_i).
    let mut acc_i = vec![vec![c64::new(0.0, 0.0); n]; freqs.len()];
    let mut acc_z = vec![vec![c64::new(0.0, 0.0); n]; freqs.len()];
    let mut slope = vec![0.0; n];
    let mut rot = vec![c64::new(0.0, 0.0); freqs.len()];
    // A linear or absent MET has no remainder: I(z) = z and slope 1 (then every share is 0).
    let boltzmann = config.met == Met::Boltzmann;
    let rec = play(config, p, |cochlea, frames, first| {
        let locals = cochlea.locals();
        for k in 0..frames.len() {
            let step = first + k;
            if step < start {
                continue;
            }
            let t = (step + 1) as f64 * dt;
            for (r, &(_, f)) in rot.iter_mut().zip(&freqs) {
                let ph = -2.0 * std::f64::consts::PI * f * t;
                *r = c64::new(ph.cos(), ph.sin());
            }
            let (xi, u) = (frames.rl_displacement(k), frames.rl_velocity(k));
            for (i, l) in locals.iter().enumerate() {
                if l.met_gain == 0.0 {
                    continue;
                }
                let z = l.alpha_d.mul_add(xi[i], l.alpha_v * u[i]);
                let (current, ds) = if boltzmann { (l.boltzmann.current(z), l.boltzmann.slope(z)) } else { (z, 1.0) };
                slope[i] += ds;
                for ((ai, az), r) in acc_i.iter_mut().zip(acc_z.iter_mut()).zip(&rot) {
                    ai[i] += *r * current;
                    az[i] += *r * z;
                }
            }
        }
    })?;
    let mut lin = config.clone();
    lin.threads = Threads::One;
    lin.input = StapesInput::Velocity;
    if lin.met == Met::Boltzmann {
        lin.met = Met::Linear;
    }
    let lin = Cochlea::new(lin)?;
    let canal = lin.stapes_load().and_then(|s| s.ear_canal).ok_or(OaeError::NoReversePath(config.params.stapes))?;
    let t0 = (start + 1) as f64 * dt;
    let x = &rec.ear_canal_pa[start..];
    // The working point: each segment's mean small-signal slope over the window (1 at rest;
    // a segment without a MET keeps 1, its remainder is 0 either way).
    let slopes: Vec<f64> = match about {
        Linearisation::Rest => vec![1.0; n],
        Linearisation::WorkingPoint => slope
            .iter()
            .zip(lin.locals())
            .map(|(s, l)| if l.met_gain == 0.0 { 1.0 } else { s / window as f64 })
            .collect(),
    };
    let mut out = Vec::with_capacity(freqs.len());
    for (((name, f), ai), az) in freqs.into_iter().zip(acc_i).zip(acc_z) {
        let jw = c64::new(0.0, 2.0 * std::f64::consts::PI * f);
        let g = lin.met_current_to_stapes(f, (about == Linearisation::WorkingPoint).then_some(&slopes[..]))?;
        let scale = 2.0 / window as f64;
        // N_i = I(z_i) - s_i z_i at f.
        let share: Vec<c64> = g
            .iter()
            .zip(ai.iter().zip(&az).zip(&slopes))
            .map(|(gi, ((a, b), s))| -*gi / jw * canal.pressure_per_displacement_pa_per_m * ((*a - *b * *s) * scale))
            .collect();
        out.push(SourceProfile {
            name,
            frequency_hz: f,
            place_m: lin.segment_table().x_m.clone(),
            sum_pa: share.iter().sum(),
            in_phase_pa: share.iter().map(|z| z.norm()).sum(),
            share_pa: share,
            met_slope: slopes.clone(),
            measured_pa: amplitude(x, t0, dt, f),
        });
    }
    Ok(out)
}

/// The product `name` (as [`Component::name`]: `"2f1-f2"`, `"2f2-f1"`, `"3f1-2f2"`,
/// `"4f1-3f2"`, `"f2-f1"`, `"f1"`, `"f2"`) of `f1 < f2`: its name and frequency in Hz (which
/// may be negative or beyond the Nyquist frequency), or `None` for another name.
pub fn product(name: &str, f1: f64, f2: f64) -> Option<(&'static str, f64)> {
    const PRODUCTS: [(&str, f64, f64); 7] = [
        ("2f1-f2", 2.0, -1.0),
        ("2f2-f1", -1.0, 2.0),
        ("3f1-2f2", 3.0, -2.0),
        ("4f1-3f2", 4.0, -3.0),
        ("f2-f1", -1.0, 1.0),
        ("f1", 1.0, 0.0),
        ("f2", 0.0, 1.0),
    ];
    PRODUCTS.iter().find(|(n, _, _)| *n == name).map(|&(n, a, b)| (n, a * f1 + b * f2))
}

/// Reads the distortion products of `p`'s primaries from a recording of them (at least the
/// last `p.window_s` of the stream; what is before it is not used).
pub fn analyse(p: &DpoaeParams, rec: &Recording) -> Dpoae {
    let (f1, f2) = primaries(p);
    let dt = rec.dt_s;
    let x = &rec.ear_canal_pa;
    let n = ((p.window_s / dt).round() as usize).min(x.len());
    let start = x.len() - n;
    let t0 = (rec.first_step + start as u64 + 1) as f64 * dt;
    let window = &x[start..];
    let df = 1.0 / (n as f64 * dt);
    let level = |z: c64| pa_to_db_spl(z.norm().max(1e-300));
    let component = |name: &'static str, f: f64| {
        let z = amplitude(window, t0, dt, f);
        Component { name, frequency_hz: f, level_db_spl: level(z), phase_rad: z.arg() }
    };
    let fdp = 2.0 * f1 - f2;
    let dp = component("2f1-f2", fdp);
    // The lattice in bins, and the 10 off-lattice bins nearest f_dp.
    let bins = |f: f64| (f / df).round() as u64;
    let lattice = gcd(bins(f1), bins(f2)).max(1);
    let centre = bins(fdp);
    let mut noise = Vec::with_capacity(10);
    let mut offset = 1u64;
    while noise.len() < 10 && offset < centre + 1000 {
        for b in [centre + offset, centre.wrapping_sub(offset)] {
            if b > 0 && b <= centre + 1000 && b % lattice != 0 && noise.len() < 10 {
                noise.push(amplitude(window, t0, dt, b as f64 * df).norm_sqr());
            }
        }
        offset += 1;
    }
    let floor = if noise.is_empty() {
        f64::NEG_INFINITY
    } else {
        level_of_power(noise.iter().sum::<f64>() / noise.len() as f64)
    };
    let half = n / 2;
    let halves = [
        level(amplitude(&window[..half], t0, dt, fdp)),
        level(amplitude(&window[half..], t0 + half as f64 * dt, dt, fdp)),
    ];
    let mut other = Vec::new();
    for (name, f) in ["2f2-f1", "3f1-2f2", "4f1-3f2", "f2-f1"].into_iter().filter_map(|n| product(n, f1, f2)) {
        if f > 0.0 && f < 0.5 / dt {
            other.push(component(name, f));
        }
    }
    let primary1 = component("f1", f1);
    let primary2 = component("f2", f2);
    let snr = dp.level_db_spl - floor;
    Dpoae {
        f1_hz: f1,
        f2_hz: f2,
        ratio_actual: f2 / f1,
        fdp_hz: fdp,
        l1_db_spl: p.l1_db_spl,
        l2_db_spl: p.l2_db_spl,
        l1_measured_db_spl: primary1.level_db_spl,
        l2_measured_db_spl: primary2.level_db_spl,
        ldp_db_spl: dp.level_db_spl,
        phase_dp_rad: dp.phase_rad,
        noise_floor_db_spl: floor,
        snr_db: snr,
        present: snr >= 6.0,
        steady: (halves[0] - halves[1]).abs() <= 1.0 && floor < -30.0,
        halves_db_spl: halves,
        other_dp: other.into_iter().chain([primary1, primary2]).collect(),
        lattice_hz: lattice as f64 * df,
        df_hz: df,
        window_s: [t0 - dt, (rec.first_step + x.len() as u64) as f64 * dt],
        ossicular_gain: rec.ossicular_gain,
    }
}

/// The level (dB re 20 µPa amplitude) of a mean squared amplitude, Pa².
fn level_of_power(power_pa2: f64) -> f64 {
    pa_to_db_spl(power_pa2.max(1e-300).sqrt())
}

/// The straight lines of a DPOAE I/O function (after Boege & Janssen 2002).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct IoFit {
    /// Slope of `L_dp` against `L2` over `L2 <= 40` dB, dB/dB (`None` with fewer than 2 points).
    pub slope_low_db_per_db: Option<f64>,
    /// Slope over `40 <= L2 <= 65` dB, dB/dB.
    pub slope_mid_db_per_db: Option<f64>,
    /// Where the straight line fitted to the DP *pressure* (Pa) against `L2` (dB) crosses 0:
    /// the estimated DPOAE threshold, dB (`None` if the line does not rise).
    pub threshold_l2_db: Option<f64>,
}

/// Least-squares line `y = a + b x`: `(a, b)`, or `None` with fewer than 2 distinct `x`.
fn line(points: &[(f64, f64)]) -> Option<(f64, f64)> {
    let n = points.len() as f64;
    if points.len() < 2 {
        return None;
    }
    let mx = points.iter().map(|p| p.0).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let b = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>() / sxx;
    Some((my - b * mx, b))
}

/// Fits the I/O function `(L2, L_dp)` (dB, dB re 20 µPa): the two slopes and the threshold.
/// Only points with the DP present are used.
pub fn fit_io(points: &[Dpoae]) -> IoFit {
    let present: Vec<&Dpoae> = points.iter().filter(|d| d.present).collect();
    let range = |lo: f64, hi: f64| -> Vec<(f64, f64)> {
        present.iter().filter(|d| d.l2_db_spl >= lo && d.l2_db_spl <= hi).map(|d| (d.l2_db_spl, d.ldp_db_spl)).collect()
    };
    let slope = |lo, hi| line(&range(lo, hi)).map(|(_, b)| b);
    let pressure: Vec<(f64, f64)> =
        present.iter().filter(|d| d.l2_db_spl <= 65.0).map(|d| (d.l2_db_spl, db_spl_to_pa(d.ldp_db_spl))).collect();
    let threshold = line(&pressure).and_then(|(a, b)| (b > 0.0).then(|| -a / b));
    IoFit {
        slope_low_db_per_db: slope(f64::NEG_INFINITY, 40.0),
        slope_mid_db_per_db: slope(40.0, 65.0),
        threshold_l2_db: threshold,
    }
}
