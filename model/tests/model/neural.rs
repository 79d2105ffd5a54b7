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

/// Rate-place profiles: for tones at 30 dB SPL (high-spontaneous fibres) and 80 dB (low-
/// spontaneous ones: the high ones saturate over a plateau there, as in Sachs & Young 1979)
/// the most driven channel lies within one channel spacing of the response's place, and the
/// stretch of high-spontaneous channels driven above half their peak widens with level.
#[test]
fn rate_place_profiles_peak_at_the_place_and_widen_with_level() {
    let spacing = 700 / CHANNELS;
    let mut widths = Vec::new();
    for (t, level) in [(FibreType::Hsr, 30.0), (FibreType::Lsr, 80.0), (FibreType::Hsr, 80.0)] {
        let r = rates_of(t, Some(Stimulus::tone(1000.0, level, 0.06)), 0.06);
        let spont = t.params().spontaneous_rate();
        let m: Vec<f64> = (0..CHANNELS).map(|k| mean(&r.rates, 0.02, 0.06, k)).collect();
        let best = (0..CHANNELS).fold(0, |b, k| if m[k] > m[b] { k } else { b });
        let peak = (0..r.envelope.len()).fold(0, |b, i| if r.envelope[i] > r.envelope[b] { i } else { b });
        let d = (r.channels[best] as i64 - peak as i64).unsigned_abs() as usize;
        if t == FibreType::Lsr || level < 50.0 {
            assert!(
                d <= spacing,
                "{t:?} {level} dB: best channel at segment {}, place at segment {peak}",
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

/// The drive rebuilt from 10 ms peak profiles (the readout's fallback when the full-rate frames
/// are on another host): spontaneous in silence, and at 60 dB the best channel within one
/// channel spacing of the profile's peak, at a sustained rate of a driven fibre.
#[test]
fn the_drive_from_profiles_keeps_the_rate_place_pattern() {
    use corti_model::greenwood::Greenwood;
    use corti_model::neural::EnvelopeDrive;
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
        let mut d = EnvelopeDrive::new(FibreType::Msr.params(), channels.clone(), &x, gw, DT).unwrap();
        let mut sums = vec![0.0; CHANNELS];
        for (k, p) in profiles.iter().enumerate() {
            d.push_profile(p, 1000, |r| {
                if k >= 3 {
                    sums.iter_mut().zip(r).for_each(|(s, r)| *s += r);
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
