//! The auditory-nerve fibres on the active model's output, against cat data: the spontaneous
//! rates of the three classes, monotone saturating rate-level functions with ordered
//! thresholds, onset and short-term adaptation and recovery, phase locking that fades by
//! 5 kHz, rate-place profiles at the place; and the drive rebuilt from profiles.

use corti_model::active::{Cochlea, CochleaConfig, Frames, StapesInput};
use corti_model::neural::{tone_at_cf, FibreResponse, FibreType, NeuralDrive, ToneResponse};
use corti_model::stimulus::Stimulus;

const DT: f64 = 1e-5;
const CHANNELS: usize = 100;

struct Run {
    /// Rate per step and channel, spikes/s.
    rates: Vec<Vec<f64>>,
    channels: Vec<usize>,
    /// Largest |xi_r| per segment over the last 10 ms.
    envelope: Vec<f64>,
}

/// The default (Boltzmann) cochlea and the stimulus as stapes acceleration (zeros: silence).
fn cochlea_and_input(stimulus: Option<&Stimulus>, duration_s: f64) -> (Cochlea, Vec<f64>) {
    let config = CochleaConfig { input: StapesInput::Acceleration, ..Default::default() };
    let n = (duration_s / DT).round() as usize;
    let x = match stimulus {
        Some(s) => s.render(StapesInput::Acceleration, DT, n).unwrap(),
        None => vec![0.0; n],
    };
    (Cochlea::new(config).unwrap(), x)
}

fn mean(r: &[Vec<f64>], from_s: f64, to_s: f64, k: usize) -> f64 {
    let (a, b) = ((from_s / DT) as usize, ((to_s / DT) as usize).min(r.len()));
    r[a..b].iter().map(|v| v[k]).sum::<f64>() / (b - a) as f64
}

/// Each fibre type's drive on 100 channels of one run of the cochlea.
fn rates_of(t: FibreType, stimulus: Option<Stimulus>, duration_s: f64) -> Run {
    let (mut c, x) = cochlea_and_input(stimulus.as_ref(), duration_s);
    let channels = NeuralDrive::evenly_spaced(c.segments(), CHANNELS);
    let mut drive = NeuralDrive::new(t.params(), channels.clone(), DT).unwrap();
    let mut frames = Frames::new(c.segments(), 100);
    let mut rates = Vec::with_capacity(x.len());
    let mut envelope = vec![0.0f64; c.segments()];
    let mut step = 0;
    for chunk in x.chunks(100) {
        c.step_block(chunk, &mut frames).unwrap();
        for s in 0..chunk.len() {
            rates.push(drive.step(frames.rl_velocity(s)).to_vec());
            if step as f64 * DT >= duration_s - 0.01 {
                for (e, v) in envelope.iter_mut().zip(frames.rl_displacement(s)) {
                    *e = e.max(f64::abs(*v));
                }
            }
            step += 1;
        }
    }
    Run { rates, channels, envelope }
}

/// Spontaneous rates of the three classes (cat, Liberman 1978): high 40–100 spikes/s, medium
/// 0.5–18, low below 0.5; and silence through the cochlea keeps every channel there.
#[test]
fn spontaneous_rates_are_the_three_classes() {
    let bounds = [(FibreType::Hsr, 40.0, 100.0), (FibreType::Msr, 0.5, 18.0), (FibreType::Lsr, 0.0, 0.5)];
    for (t, lo, hi) in bounds {
        let spont = t.params().spontaneous_rate();
        assert!(spont > lo && spont < hi, "{t:?}: {spont}");
        let r = rates_of(t, None, 0.05);
        for k in 0..CHANNELS {
            let m = mean(&r.rates, 0.01, 0.05, k);
            assert!((m / spont - 1.0).abs() <= 0.01, "{t:?} channel {k}: {m} against {spont}");
        }
    }
}

/// The tone of `f` at each level through the cochlea, for the three fibre types at CF.
fn at_cf(f: f64, levels: &[f64], duration_s: f64) -> ToneResponse {
    tone_at_cf(&CochleaConfig::default(), f, levels, duration_s).unwrap()
}

/// The first level whose adapted rate exceeds spont by 10 % of the fibre's driven range.
fn threshold(levels: &[f64], f: &FibreResponse) -> f64 {
    let top = f.adapted_rate_per_s.iter().copied().fold(0.0, f64::max);
    let at = f.spont_rate_per_s + 0.1 * (top - f.spont_rate_per_s);
    levels[f.adapted_rate_per_s.iter().position(|&r| r > at).unwrap()]
}

/// Rate-level functions at CF (500 Hz, 1 and 4 kHz): monotone and saturating, adapted
/// saturated rates of 150–300 spikes/s (cat), thresholds in the order high < medium < low
/// spontaneous, the medium fibres' 10–30 dB above the high ones' (Liberman 1978).
#[test]
fn rate_level_functions_are_monotone_and_saturate() {
    let levels: Vec<f64> = (0..=20).map(|i| 5.0 * i as f64).collect();
    for f in [500.0, 1000.0, 4000.0] {
        let r = at_cf(f, &levels, 0.1);
        let mut thresholds = Vec::new();
        for fib in &r.fibres {
            let a = &fib.adapted_rate_per_s;
            for w in a.windows(2) {
                assert!(w[1] >= w[0] - 2.0, "{f} Hz {:?}: not monotone: {a:?}", fib.fibre);
            }
            let top = a.iter().copied().fold(0.0, f64::max);
            assert!((150.0..=300.0).contains(&top), "{f} Hz {:?}: saturated rate {top}: {a:?}", fib.fibre);
            // Saturating: the last 10 dB add less than a tenth of the range; low-spontaneous
            // fibres saturate with a slope (at 4 kHz they still rise at 100 dB), so for them the
            // last 10 dB add less than the steepest 10 dB do.
            let n = a.len();
            let last = a[n - 1] - a[n - 3];
            if fib.fibre == FibreType::Lsr {
                let steepest = (2..n).map(|i| a[i] - a[i - 2]).fold(0.0, f64::max);
                assert!(last < steepest, "{f} Hz {:?}: {a:?}", fib.fibre);
            } else {
                assert!(last < 0.1 * (top - fib.spont_rate_per_s), "{f} Hz {:?}: {a:?}", fib.fibre);
            }
            thresholds.push(threshold(&levels, fib));
        }
        let (h, m, l) = (thresholds[0], thresholds[1], thresholds[2]);
        assert!(h < m && m < l, "{f} Hz: thresholds {thresholds:?}");
        assert!((10.0..=30.0).contains(&(m - h)), "{f} Hz: thresholds {thresholds:?}");
    }
}

/// The level (dB SPL) at which the adapted rate first reaches spont plus `fraction` of the
/// fibre's driven range, interpolated between the levels.
fn level_at(levels: &[f64], f: &FibreResponse, fraction: f64) -> f64 {
    let a = &f.adapted_rate_per_s;
    let top = a.iter().copied().fold(0.0, f64::max);
    let at = f.spont_rate_per_s + fraction * (top - f.spont_rate_per_s);
    let i = a.iter().position(|&r| r >= at).unwrap();
    assert!(i > 0, "{:?}: above {fraction} of the range at the lowest level: {a:?}", f.fibre);
    levels[i - 1] + (levels[i] - levels[i - 1]) * (at - a[i - 1]) / (a[i] - a[i - 1])
}

/// Dynamic ranges at CF (Sachs & Abbas 1974; Liberman 1978; Winter et al. 1990), from 10 % to
/// 90 % of the driven range of the adapted rate: high-spontaneous fibres 20–30 dB, medium and
/// low ones 40–60 dB, the medium ones' thresholds 10–30 dB above the high ones' and the low
/// ones' above the medium ones'. At 2, 3 and 4 kHz; at 0.5–1 kHz the model's ranges differ,
/// and the low fibres' thresholds lie 35–40 dB above the high ones' (the README says how and
/// why).
#[test]
fn dynamic_ranges_are_narrow_for_high_and_wide_for_low_spontaneous_fibres() {
    let levels: Vec<f64> = (0..=24).map(|i| -20.0 + 5.0 * i as f64).collect();
    for f in [2000.0, 3000.0, 4000.0] {
        let r = at_cf(f, &levels, 0.1);
        let ranges: Vec<f64> =
            r.fibres.iter().map(|fib| level_at(&levels, fib, 0.9) - level_at(&levels, fib, 0.1)).collect();
        let thresholds: Vec<f64> = r.fibres.iter().map(|fib| level_at(&levels, fib, 0.1)).collect();
        eprintln!("{f} Hz: dynamic ranges {ranges:?} dB, thresholds {thresholds:?} dB SPL");
        assert!((20.0..=30.0).contains(&ranges[0]), "{f} Hz: dynamic ranges {ranges:?} dB");
        for range in &ranges[1..] {
            assert!((40.0..=60.0).contains(range), "{f} Hz: dynamic ranges {ranges:?} dB");
        }
        let above = thresholds[1] - thresholds[0];
        assert!((10.0..=30.0).contains(&above), "{f} Hz: thresholds {thresholds:?} dB SPL");
        assert!(thresholds[2] > thresholds[1], "{f} Hz: thresholds {thresholds:?} dB SPL");
    }
}

/// Adaptation (Westerman & Smith 1984): at 60 and 80 dB SPL the onset is 2.5–5 times the
/// adapted rate for every fibre type; the rate then falls with a short-term time constant of
/// 40–60 ms, nearly the same at both levels; after the tone it drops below spont and recovers.
#[test]
fn onsets_adapt_and_recover_below_spont() {
    let r = at_cf(1000.0, &[60.0, 80.0], 0.3);
    let bin = corti_model::neural::PSTH_BIN_S;
    for fib in &r.fibres {
        let mut taus = Vec::new();
        for (i, level) in r.levels_db_spl.iter().enumerate() {
            let ratio = fib.onset_rate_per_s[i] / fib.adapted_rate_per_s[i];
            assert!((2.5..=5.0).contains(&ratio), "{:?} {level} dB: onset/adapted {ratio}", fib.fibre);
            // Short-term: a straight line through log(R - R_end) from 20 to 150 ms.
            let p = &fib.psth_per_s[i];
            let end = p[250..300].iter().sum::<f64>() / 50.0;
            let (mut sx, mut sy, mut sxx, mut sxy, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for (j, &v) in p.iter().enumerate().take(150).skip(20) {
                if v - end > 1.0 {
                    let (x, y) = (j as f64 * bin, (v - end).ln());
                    (sx, sy, sxx, sxy, n) = (sx + x, sy + y, sxx + x * x, sxy + x * y, n + 1.0);
                }
            }
            let slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);
            taus.push(-1.0 / slope);
            // Below spont 15–35 ms after the tone, back within 15 % of it 90–100 ms after.
            let spont = fib.spont_rate_per_s;
            assert!(
                fib.recovery_rate_per_s[i] < 0.9 * spont,
                "{:?} {level} dB: {}",
                fib.fibre,
                fib.recovery_rate_per_s[i]
            );
            let late = p[p.len() - 10..].iter().sum::<f64>() / 10.0;
            assert!((late / spont - 1.0).abs() < 0.15, "{:?} {level} dB: {late} against spont {spont}", fib.fibre);
        }
        for &tau in &taus {
            assert!((0.04..=0.06).contains(&tau), "{:?}: short-term time constants {taus:?} s", fib.fibre);
        }
        assert!((taus[0] / taus[1] - 1.0).abs() < 0.2, "{:?}: {taus:?}", fib.fibre);
    }
}

/// The rate of one fibre of type `t` at the CF place of `f` for a tone of `level` dB SPL held
/// for `duration_s` (and silence after it, to `total_s`), spikes/s per step.
fn rate_at_cf(t: FibreType, f: f64, level: f64, duration_s: f64, total_s: f64) -> Vec<f64> {
    let (mut c, x) = cochlea_and_input(Some(&Stimulus::tone(f, level, duration_s)), total_s);
    let place = c.config().params.greenwood.place_m(f);
    let x_m = &c.segment_table().x_m;
    let seg = (0..x_m.len()).fold(0, |b, i| if (x_m[i] - place).abs() < (x_m[b] - place).abs() { i } else { b });
    let mut drive = NeuralDrive::new(t.params(), vec![seg], DT).unwrap();
    let mut frames = Frames::<f64>::new(c.segments(), 100);
    let mut rate = Vec::with_capacity(x.len());
    for chunk in x.chunks(100) {
        c.step_block(chunk, &mut frames).unwrap();
        rate.extend((0..chunk.len()).map(|s| drive.step(frames.rl_velocity(s))[0]));
    }
    rate
}

/// The mean of `rate` (per step) in bins of `bin_s`.
fn binned(rate: &[f64], bin_s: f64) -> Vec<f64> {
    rate.chunks((bin_s / DT).round() as usize).map(|c| c.iter().sum::<f64>() / c.len() as f64).collect()
}

/// Rapid adaptation (Westerman & Smith 1984): what is left of a tone's onset once the
/// adapted rate and the short-term exponential (fitted 20–150 ms) are taken away decays with a
/// time constant of 2–5 ms, nearly the same at 60 and 80 dB SPL, and it is a large component:
/// at its peak more than the adapted rate. High-spontaneous fibres at 2 and 4 kHz, where phase
/// locking is weak enough for 0.5 ms bins (at 1 kHz the cochlea's own onset transient, a dip
/// of the BM envelope 2–4 ms after its first peak, falls in the same milliseconds).
#[test]
fn the_rapid_component_lasts_a_few_milliseconds() {
    const BIN: f64 = 0.5e-3;
    for f in [2000.0, 4000.0] {
        let mut taus = Vec::new();
        for level in [60.0, 80.0] {
            let p = binned(&rate_at_cf(FibreType::Hsr, f, level, 0.3, 0.3), BIN);
            let at = |s: f64| (s / BIN) as usize;
            let end = p[at(0.25)..at(0.3)].iter().sum::<f64>() / (at(0.3) - at(0.25)) as f64;
            // The short-term exponential: a straight line through log(R - R_end), 20–150 ms.
            let (mut sx, mut sy, mut sxx, mut sxy, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for (j, &v) in p.iter().enumerate().take(at(0.15)).skip(at(0.02)) {
                if v - end > 1.0 {
                    let (x, y) = ((j as f64 + 0.5) * BIN, (v - end).ln());
                    (sx, sy, sxx, sxy, n) = (sx + x, sy + y, sxx + x * x, sxy + x * y, n + 1.0);
                }
            }
            let slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);
            let intercept = (sy - slope * sx) / n;
            let rapid: Vec<f64> = p
                .iter()
                .enumerate()
                .map(|(j, &v)| v - end - (intercept + slope * (j as f64 + 0.5) * BIN).exp())
                .collect();
            let peak = (0..at(0.02)).fold(0, |b, j| if rapid[j] > rapid[b] { j } else { b });
            assert!(rapid[peak] > end, "{f} Hz {level} dB: rapid component {} against adapted {end}", rapid[peak]);
            // From the peak to 1/e of it, interpolated between bins.
            let target = rapid[peak] / std::f64::consts::E;
            let j = (peak + 1..at(0.05)).find(|&j| rapid[j] < target).unwrap();
            let tau = ((j - 1 - peak) as f64 + (rapid[j - 1] - target) / (rapid[j - 1] - rapid[j])) * BIN;
            taus.push(tau);
        }
        eprintln!("{f} Hz: rapid time constants {taus:?} s at 60 and 80 dB");
        for &tau in &taus {
            assert!((2e-3..=5e-3).contains(&tau), "{f} Hz: rapid time constants {taus:?} s at 60 and 80 dB");
        }
        assert!((taus[0] / taus[1] - 1.0).abs() < 0.3, "{f} Hz: {taus:?}");
    }
}

/// Phase locking (Johnson 1980): the largest vector strength over 20–80 dB SPL is 0.8–0.95 at
/// 500 Hz for every fibre type, falls with frequency, and is near zero (< 0.1) at 5 kHz.
#[test]
fn phase_locking_fades_above_a_few_kilohertz() {
    let levels = [20.0, 30.0, 40.0, 50.0, 60.0, 80.0];
    let best = |f: f64| -> Vec<f64> {
        at_cf(f, &levels, 0.06).fibres.iter().map(|x| x.vector_strength.iter().copied().fold(0.0, f64::max)).collect()
    };
    let curves: Vec<(f64, Vec<f64>)> = [500.0, 1000.0, 2000.0, 4000.0, 5000.0].iter().map(|&f| (f, best(f))).collect();
    for k in 0..3 {
        let vs: Vec<f64> = curves.iter().map(|(_, v)| v[k]).collect();
        assert!((0.8..=0.95).contains(&vs[0]), "type {k}: {curves:?}");
        for w in vs.windows(2) {
            assert!(w[1] < w[0] + 0.02, "type {k}: not falling with frequency: {curves:?}");
        }
        assert!(vs[4] < 0.1, "type {k}: {curves:?}");
    }
}

/// Rate-place profiles: for a 1 kHz tone at 30 dB SPL (high-spontaneous fibres) and a 4 kHz
/// one at 80 dB (low-spontaneous ones, whose dynamic range is widest there: the high ones
/// saturate over a plateau at 80 dB, as in Sachs & Young 1979, and at 1 kHz so do the low
/// ones, whose range is 30–35 dB there) the most driven channel lies within one channel
/// spacing of the response's place, and the stretch of high-spontaneous channels driven above
/// half their peak widens with level.
#[test]
fn rate_place_profiles_peak_at_the_place_and_widen_with_level() {
    let spacing = 700 / CHANNELS;
    let mut widths = Vec::new();
    for (t, f, level) in
        [(FibreType::Hsr, 1000.0, 30.0), (FibreType::Lsr, 4000.0, 80.0), (FibreType::Hsr, 1000.0, 80.0)]
    {
        let r = rates_of(t, Some(Stimulus::tone(f, level, 0.06)), 0.06);
        let spont = t.params().spontaneous_rate();
        let m: Vec<f64> = (0..CHANNELS).map(|k| mean(&r.rates, 0.02, 0.06, k)).collect();
        let best = (0..CHANNELS).fold(0, |b, k| if m[k] > m[b] { k } else { b });
        let peak = (0..r.envelope.len()).fold(0, |b, i| if r.envelope[i] > r.envelope[b] { i } else { b });
        let d = (r.channels[best] as i64 - peak as i64).unsigned_abs() as usize;
        if t == FibreType::Lsr || level < 50.0 {
            assert!(
                d <= spacing,
                "{t:?} {f} Hz {level} dB: best channel at segment {}, place at segment {peak}",
                r.channels[best]
            );
        }
        if t == FibreType::Hsr {
            widths.push(m.iter().filter(|&&v| v - spont > 0.5 * (m[best] - spont)).count());
        }
    }
    assert!(widths[1] > widths[0], "high-spontaneous channels above half the peak at 30 and 80 dB: {widths:?}");
}

/// Peak |xi_r| profiles per 10 ms (as `cochlea/profile` carries them) of a stimulus.
fn profiles(stimulus: Option<Stimulus>, duration_s: f64) -> (Vec<Vec<f32>>, usize) {
    let (mut c, x) = cochlea_and_input(stimulus.as_ref(), duration_s);
    let mut frames = Frames::new(c.segments(), 1000);
    let mut out = Vec::new();
    for chunk in x.chunks(1000) {
        c.step_block(chunk, &mut frames).unwrap();
        let mut peak = vec![0.0f32; c.segments()];
        for s in 0..chunk.len() {
            for (p, v) in peak.iter_mut().zip(frames.rl_displacement(s)) {
                *p = p.max(v.abs() as f32);
            }
        }
        out.push(peak);
    }
    (out, c.segments())
}

/// The drive rebuilt from 10 ms peak profiles without the rms fields (profiles of an earlier
/// cochlea, the readout's one-tone rule): spontaneous in silence, and at 60 dB the best channel within one
/// channel spacing of the profile's peak, at a sustained rate of a driven fibre.
#[test]
fn the_drive_from_profiles_keeps_the_rate_place_pattern() {
    use corti_model::greenwood::Greenwood;
    use corti_model::neural::{EnvelopeDrive, ProfileWindow};
    let gw = Greenwood::HUMAN;
    for (stimulus, f) in [
        (None, 0.0),
        (Some(Stimulus::tone(1000.0, 60.0, 0.08)), 1000.0),
        (Some(Stimulus::tone(2000.0, 60.0, 0.08)), 2000.0),
        (Some(Stimulus::tone(4000.0, 60.0, 0.08)), 4000.0),
    ] {
        let (profiles, segments) = profiles(stimulus, 0.08);
        let channels = NeuralDrive::evenly_spaced(segments, CHANNELS);
        let x: Vec<f64> = (0..segments).map(|i| (i as f64 + 0.5) * gw.length_m / segments as f64).collect();
        // Medium-spontaneous fibres: at 60 dB the high ones saturate over several mm.
        let mut d = EnvelopeDrive::new(channels.clone(), &x, gw, DT).unwrap();
        let mut sums = vec![0.0; CHANNELS];
        for (k, p) in profiles.iter().enumerate() {
            let w =
                ProfileWindow { rl_peak_m: p, rl_velocity_rms_m_per_s: &[], rl_displacement_rms_m: &[], steps: 1000 };
            d.push_profile(&w, |r| {
                if k >= 3 {
                    sums.iter_mut().zip(r[1]).for_each(|(s, r)| *s += r);
                }
            });
        }
        let steps = ((profiles.len() - 3) * 1000) as f64;
        let mean: Vec<f64> = sums.iter().map(|s| s / steps).collect();
        if f == 0.0 {
            let spont = FibreType::Msr.params().spontaneous_rate();
            assert!(mean.iter().all(|m| (m / spont - 1.0).abs() <= 0.01), "silence: {mean:?}");
            continue;
        }
        // At 60 dB a high-spont fibre saturates over a stretch around the place, so the test
        // asks that the channel at the place be driven within 5 % of the hardest-driven one,
        // and that channels 3 mm either side be clearly weaker (the rate-place pattern peaks
        // there).
        let best = (0..CHANNELS).fold(0, |b, k| if mean[k] > mean[b] { k } else { b });
        let last = profiles.last().unwrap();
        let peak = (0..segments).fold(0, |b, i| if last[i] > last[b] { i } else { b });
        let at = |seg: usize| (0..CHANNELS).min_by_key(|&k| (channels[k] as i64 - seg as i64).abs()).unwrap();
        let k_place = at(peak);
        assert!(
            mean[k_place] >= 0.95 * mean[best],
            "{f} Hz: {} at the place, {} at best channel {best}",
            mean[k_place],
            mean[best]
        );
        let away = (3e-3 / gw.length_m * segments as f64) as usize;
        for seg in [peak.saturating_sub(away), (peak + away).min(segments - 1)] {
            assert!(
                mean[at(seg)] < 0.8 * mean[best],
                "{f} Hz: {} 3 mm from the place, {} at best",
                mean[at(seg)],
                mean[best]
            );
        }
        assert!(mean[best] > 100.0 && mean[best] < 600.0, "{f} Hz: best rate {}", mean[best]);
    }
}

/// What `cochlea/profile` carries of one 10 ms window, per segment (f32).
struct Window {
    peak: Vec<f32>,
    velocity_rms: Vec<f32>,
    displacement_rms: Vec<f32>,
}

/// The three fibre types driven by the full-rate RL velocity (the truth), and the profile
/// windows of the same run.
fn frames_and_windows(stimulus: &Stimulus, duration_s: f64) -> (Vec<[Vec<f64>; 3]>, Vec<Window>, usize) {
    use corti_model::neural::Fibres;
    let (mut c, x) = cochlea_and_input(Some(stimulus), duration_s);
    let n = c.segments();
    let channels = NeuralDrive::evenly_spaced(n, CHANNELS);
    let mut fibres = Fibres::new(channels, DT).unwrap();
    let mut frames = Frames::new(n, 1000);
    let (mut rates, mut windows) = (Vec::new(), Vec::new());
    for chunk in x.chunks(1000) {
        c.step_block(chunk, &mut frames).unwrap();
        let mut w = Window { peak: vec![0.0; n], velocity_rms: vec![0.0; n], displacement_rms: vec![0.0; n] };
        let (mut su, mut sx) = (vec![0.0f64; n], vec![0.0f64; n]);
        for s in 0..chunk.len() {
            let r = fibres.step(frames.rl_velocity(s));
            rates.push(r.map(|v| v.to_vec()));
            for i in 0..n {
                let (xi, u) = (frames.rl_displacement(s)[i], frames.rl_velocity(s)[i]);
                w.peak[i] = w.peak[i].max(xi.abs() as f32);
                su[i] += u * u;
                sx[i] += xi * xi;
            }
        }
        let m = chunk.len() as f64;
        w.velocity_rms = su.iter().map(|s| (s / m).sqrt() as f32).collect();
        w.displacement_rms = sx.iter().map(|s| (s / m).sqrt() as f32).collect();
        windows.push(w);
    }
    (rates, windows, n)
}

/// The readout's fallback (`cochlea/profile` only, the cochlea on another host) against the
/// drive of the full-rate frames of the same run (the truth: the same fibres on the RL
/// velocity itself), for one tone, two tones far apart in place and broadband noise at three
/// levels, adapted rates over 0.1-0.3 s: per fibre type, the mean |error| over the 100
/// channels within 15 % of the frames' driven range (the largest rate above spont) or
/// 5 spikes/s. The one-tone rule of profiles without the rms fields is run beside it and its
/// mean error must be the larger on every two-tone and noise case (measured: 2-15x). Single
/// channels depart further (a steady carrier per window follows neither the envelope's
/// fluctuations within it nor two components of comparable size at one place): the worst
/// are printed, and the README lists them.
#[test]
fn the_drive_from_profiles_matches_the_frames_for_two_tones_and_noise() {
    use corti_model::greenwood::Greenwood;
    use corti_model::neural::{EnvelopeDrive, ProfileWindow};
    let gw = Greenwood::HUMAN;
    let noise = |level: f64| Stimulus::Noise {
        level_db_spl: level,
        seed: 7,
        gate: corti_model::stimulus::Gate { duration_s: 0.3, onset_s: 2.5e-3, offset_s: 0.0 },
    };
    let two = |f: [f64; 2], l: [f64; 2]| Stimulus::TwoTone {
        frequency_hz: f,
        level_db_spl: l,
        gate: corti_model::stimulus::Gate { duration_s: 0.3, onset_s: 2.5e-3, offset_s: 0.0 },
    };
    let cases = [
        ("tone 2 kHz 60 dB", Stimulus::tone(2000.0, 60.0, 0.3)),
        ("1 + 4 kHz at 60 dB", two([1000.0, 4000.0], [60.0, 60.0])),
        ("500 Hz 70 dB + 3 kHz 50 dB", two([500.0, 3000.0], [70.0, 50.0])),
        ("noise 40 dB", noise(40.0)),
        ("noise 60 dB", noise(60.0)),
        ("noise 80 dB", noise(80.0)),
    ];
    let (from, to) = (10_000, 30_000);
    let mut failures = Vec::new();
    for (name, stimulus) in cases {
        let (truth, windows, n) = frames_and_windows(&stimulus, 0.3);
        let x: Vec<f64> = (0..n).map(|i| (i as f64 + 0.5) * gw.length_m / n as f64).collect();
        let channels = NeuralDrive::evenly_spaced(n, CHANNELS);
        let mut mean_errors = [[0.0; 3]; 2];
        for rms in [true, false] {
            let mut d = EnvelopeDrive::new(channels.clone(), &x, gw, DT).unwrap();
            let mut sums = [vec![0.0; CHANNELS], vec![0.0; CHANNELS], vec![0.0; CHANNELS]];
            let mut step = 0;
            for w in &windows {
                let pw = ProfileWindow {
                    rl_peak_m: &w.peak,
                    rl_velocity_rms_m_per_s: if rms { &w.velocity_rms } else { &[] },
                    rl_displacement_rms_m: if rms { &w.displacement_rms } else { &[] },
                    steps: 1000,
                };
                d.push_profile(&pw, |r| {
                    if (from..to).contains(&step) {
                        for t in 0..3 {
                            sums[t].iter_mut().zip(r[t]).for_each(|(s, r)| *s += r);
                        }
                    }
                    step += 1;
                });
            }
            for (t, ty) in FibreType::ALL.iter().enumerate() {
                let spont = ty.params().spontaneous_rate();
                let want: Vec<f64> = (0..CHANNELS)
                    .map(|k| truth[from..to].iter().map(|r| r[t][k]).sum::<f64>() / (to - from) as f64)
                    .collect();
                let got: Vec<f64> = sums[t].iter().map(|s| s / (to - from) as f64).collect();
                let range = want.iter().fold(0.0f64, |m, &w| m.max(w - spont));
                let (worst, k) =
                    (0..CHANNELS)
                        .map(|k| ((got[k] - want[k]).abs(), k))
                        .fold((0.0, 0), |a, b| if b.0 > a.0 { b } else { a });
                let mean_error = (0..CHANNELS).map(|k| (got[k] - want[k]).abs()).sum::<f64>() / CHANNELS as f64;
                eprintln!(
                    "{name:28} {} {:?}: mean |error| {mean_error:5.1}, worst |error| {worst:6.1} sp/s at channel {k} (cf {:.0} Hz: {:.1} vs {:.1}), range {range:.1}",
                    if rms { "rms " } else { "peak" },
                    ty,
                    gw.frequency_hz(x[channels[k]]),
                    got[k],
                    want[k]
                );
                mean_errors[usize::from(!rms)][t] = mean_error;

                let mean_bound = (0.15 * range).max(5.0);
                if rms && mean_error > mean_bound {
                    failures.push(format!("{name} {ty:?}: mean |error| {mean_error:.1} > {mean_bound:.1} sp/s"));
                }
            }
        }
        if !name.starts_with("tone") {
            let [rms, peak] = mean_errors;
            for t in 0..3 {
                if peak[t] <= rms[t] {
                    failures.push(format!("{name}: type {t}: the peak rule's mean error {} <= {}", peak[t], rms[t]));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// Spike trains against the point process they stand for: at steady rates R of 10, 100 and
/// 250 spikes/s, 200 fibres over 2 s fire at R within four standard errors, no interval is
/// shorter than the dead time, and the intervals' coefficient of variation is that of a
/// Poisson process with dead time τ, `1 − R τ`, within 5 %; the same seed gives the same
/// spikes and another seed others.
#[test]
fn spike_trains_are_a_dead_time_poisson_process() {
    use corti_model::neural::{NeuralParams, SpikeTrains};
    let p = NeuralParams::default();
    let (fibres, steps) = (200, 200_000);
    for rate in [10.0, 100.0, 250.0] {
        let mut t = SpikeTrains::new(&p, 1, fibres, DT, 11).unwrap();
        let mut last = vec![None::<u64>; fibres];
        let mut intervals = Vec::new();
        let mut count = 0u64;
        for k in 0..steps {
            t.step(&[rate], |_, f| {
                count += 1;
                if let Some(l) = last[f] {
                    intervals.push((k - l) as f64 * DT);
                }
                last[f] = Some(k);
            });
        }
        let seconds = steps as f64 * DT * fibres as f64;
        let measured = count as f64 / seconds;
        let cv_want = 1.0 - rate * p.refractory_s;
        let se = rate * cv_want / (rate * seconds).sqrt();
        assert!((measured - rate).abs() < 4.0 * se, "{rate}: {measured} spikes/s (se {se})");
        let shortest = intervals.iter().copied().fold(f64::MAX, f64::min);
        assert!(shortest >= p.refractory_s + DT - 1e-12, "{rate}: an interval of {shortest} s");
        let m = intervals.iter().sum::<f64>() / intervals.len() as f64;
        let sd = (intervals.iter().map(|i| (i - m).powi(2)).sum::<f64>() / intervals.len() as f64).sqrt();
        assert!((sd / m / cv_want - 1.0).abs() < 0.05, "{rate}: CV {} against {cv_want}", sd / m);
    }
    let spikes = |seed: u64| {
        let mut t = SpikeTrains::new(&p, 2, 3, DT, seed).unwrap();
        let mut out = Vec::new();
        for k in 0..20_000u64 {
            t.step(&[100.0, 50.0], |c, f| out.push((k, c, f)));
        }
        out
    };
    assert_eq!(spikes(5), spikes(5));
    assert_ne!(spikes(5), spikes(6));
}

/// Spikes follow a time-varying rate: 200 high-spontaneous fibres driven by a 500 Hz RL
/// velocity. The truth is the dead-time process's own intensity for the drive's hazard
/// `r = R / (1 − R τ)` (the synapse's `R_s k c_I`), by its exact recursion in discrete time:
/// a fibre fires at step `k` with probability `p_k` times the probability that it is live,
/// `1 − Σ` of its firing probabilities over the `n_d` steps before. Over 0.5 s the spikes come
/// at that intensity's mean within four standard errors and with its vector strength within
/// 0.02. (The drive's own `R(t)` is the steady-state form of the dead time; with a rate
/// modulated at 500 Hz the process fires a few per cent more than its mean, as printed.)
#[test]
fn spikes_phase_lock_as_the_rate_does() {
    use corti_model::neural::{NeuralParams, SpikeTrains};
    use std::f64::consts::PI;
    let p = NeuralParams::default();
    let mut drive = NeuralDrive::new(p, vec![0], DT).unwrap();
    let mut t = SpikeTrains::new(&p, 1, 200, DT, 3).unwrap();
    let nd = (p.refractory_s / DT).round() as usize;
    let (f, steps, skip) = (500.0, 60_000, 10_000);
    // The intensity's history (probability of firing per step), for the live probability.
    let mut fired: std::collections::VecDeque<f64> = std::iter::repeat_n(0.0, nd).collect();
    let (mut want, mut wc, mut ws, mut rate_sum) = (0.0, 0.0, 0.0, 0.0);
    let (mut n, mut sc, mut ss) = (0.0, 0.0, 0.0);
    for k in 0..steps {
        let phase = 2.0 * PI * f * k as f64 * DT;
        let r = drive.step(&[3e-4 * phase.sin()])[0];
        let p_k = r * DT / (1.0 - r * nd as f64 * DT);
        let q = p_k * (1.0 - fired.iter().sum::<f64>());
        fired.pop_front();
        fired.push_back(q);
        t.step(&[r], |_, _| {
            if k >= skip {
                n += 1.0;
                (sc, ss) = (sc + phase.cos(), ss + phase.sin());
            }
        });
        if k >= skip {
            rate_sum += r * DT;
            want += q;
            (wc, ws) = (wc + q * phase.cos(), ws + q * phase.sin());
        }
    }
    let expected = 200.0 * want;
    assert!((n - expected).abs() < 4.0 * expected.sqrt(), "{n} spikes, {expected} expected");
    let (vs_want, vs_spikes) = (wc.hypot(ws) / want, sc.hypot(ss) / n);
    assert!(vs_want > 0.5, "{vs_want}");
    assert!((vs_spikes - vs_want).abs() < 0.02, "spikes {vs_spikes}, intensity {vs_want}");
    eprintln!(
        "spikes {:.1}/s, their intensity {:.1}/s, the drive's mean rate {:.1}/s; vector strength {vs_spikes:.3} ({vs_want:.3})",
        n / 200.0 / ((steps - skip) as f64 * DT),
        want / ((steps - skip) as f64 * DT),
        rate_sum / ((steps - skip) as f64 * DT)
    );
}

/// The three fibre types stepped on one shared IHC ([`Fibres`] with the default types) give
/// the rates of three separate drives exactly, through a tone, silence and a NaN.
#[test]
fn fibres_share_the_ihc_without_changing_a_rate() {
    use corti_model::neural::Fibres;
    let channels = vec![0, 1, 2];
    let mut shared = Fibres::new(channels.clone(), DT).unwrap();
    let mut alone: Vec<NeuralDrive> =
        FibreType::ALL.iter().map(|t| NeuralDrive::new(t.params(), channels.clone(), DT).unwrap()).collect();
    for k in 0..20_000 {
        let t = k as f64 * DT;
        let a = if k < 10_000 { 1e-4 } else { 0.0 };
        let mut u = vec![a * (6283.0 * t).sin(), 0.3 * a * (20_000.0 * t).sin(), 3.0 * a * (3000.0 * t).cos()];
        if k == 5000 {
            u[1] = f64::NAN;
        }
        let s = shared.step(&u);
        for (t, d) in alone.iter_mut().enumerate() {
            assert_eq!(s[t], d.step(&u), "type {t}, step {k}");
        }
    }
}

/// Three types whose IHCs differ (a medium fibre on a slower membrane) are stepped as three
/// separate drives: each type's rates are its own drive's, not the first type's IHC's.
#[test]
fn fibres_on_different_ihcs_step_apart() {
    use corti_model::neural::{Fibres, NeuralParams};
    let channels = vec![0, 1];
    let slow = NeuralParams { ihc_time_constant_s: 0.5e-3, ..FibreType::Msr.params() };
    let params = [FibreType::Hsr.params(), slow, FibreType::Lsr.params()];
    let mut fibres = Fibres::with_params(params, channels.clone(), DT).unwrap();
    let mut alone: Vec<NeuralDrive> =
        params.iter().map(|p| NeuralDrive::new(*p, channels.clone(), DT).unwrap()).collect();
    let mut shared_ihc = Fibres::new(channels.clone(), DT).unwrap();
    let mut differs = false;
    for k in 0..5000 {
        let u = [1e-4 * (6283.0 * k as f64 * DT).sin(), 2e-4 * (3000.0 * k as f64 * DT).cos()];
        let r = fibres.step(&u);
        for (t, d) in alone.iter_mut().enumerate() {
            assert_eq!(r[t], d.step(&u), "type {t}, step {k}");
        }
        differs |= r[1] != shared_ihc.step(&u)[1];
    }
    assert!(differs, "the slower membrane changed nothing");
}
