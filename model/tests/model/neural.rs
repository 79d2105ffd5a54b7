//! The neural drive on the active model's output, against the readout spec: spontaneous rate in
//! silence, the best channel at the characteristic place, a monotone saturating rate-level
//! function, onset adaptation and phase locking that fades with frequency.

use corti_model::active::{Cochlea, CochleaConfig, Frames, StapesInput};
use corti_model::neural::{NeuralDrive, NeuralParams};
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

fn run(stimulus: Option<Stimulus>, duration_s: f64) -> Run {
    let (mut c, x) = cochlea_and_input(stimulus.as_ref(), duration_s);
    let n = x.len();
    let channels = NeuralDrive::evenly_spaced(c.segments(), CHANNELS);
    let mut drive = NeuralDrive::new(NeuralParams::default(), channels.clone(), DT).unwrap();
    let mut frames = Frames::new(c.segments(), 100);
    let mut rates = Vec::with_capacity(n);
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

fn mean(r: &[Vec<f64>], from_s: f64, to_s: f64, k: usize) -> f64 {
    let (a, b) = ((from_s / DT) as usize, ((to_s / DT) as usize).min(r.len()));
    r[a..b].iter().map(|v| v[k]).sum::<f64>() / (b - a) as f64
}

fn best_channel(r: &Run, from_s: f64, to_s: f64) -> usize {
    (0..r.channels.len())
        .fold(0, |b, k| if mean(&r.rates, from_s, to_s, k) > mean(&r.rates, from_s, to_s, b) { k } else { b })
}

#[test]
fn silence_gives_the_spontaneous_rate() {
    let r = run(None, 0.05);
    for k in 0..CHANNELS {
        let m = mean(&r.rates, 0.01, 0.05, k);
        assert!((m / 50.0 - 1.0).abs() <= 0.01, "channel {k}: {m}");
    }
}

/// A 1 kHz tone at 60 dB drives hardest the channel at its characteristic place (within one
/// channel spacing of the envelope's peak).
#[test]
fn the_best_channel_sits_at_the_characteristic_place() {
    for f in [1000.0, 2000.0] {
        let r = run(Some(Stimulus::tone(f, 60.0, 0.06)), 0.06);
        let best = best_channel(&r, 0.02, 0.06);
        let peak = (0..r.envelope.len()).fold(0, |b, i| if r.envelope[i] > r.envelope[b] { i } else { b });
        let spacing = 700 / CHANNELS;
        let d = (r.channels[best] as i64 - peak as i64).unsigned_abs() as usize;
        assert!(d <= spacing, "{f} Hz: best channel at segment {}, place at segment {peak}", r.channels[best]);
    }
}

/// Rate against level at CF: monotone, from threshold to 90 % of saturation within 25–45 dB.
#[test]
fn rate_level_is_monotone_and_saturates() {
    let gw = corti_model::greenwood::Greenwood::HUMAN.place_m(1000.0);
    let levels: Vec<f64> = (0..=18).map(|i| -10.0 + 5.0 * i as f64).collect();
    let mut rates = Vec::new();
    let mut k_cf = 0;
    for &l in &levels {
        let r = run(Some(Stimulus::tone(1000.0, l, 0.05)), 0.05);
        let x = |k: usize| (r.channels[k] as f64 + 0.5) * 0.035 / 700.0;
        k_cf = (0..CHANNELS).fold(0, |b, k| if (x(k) - gw).abs() < (x(b) - gw).abs() { k } else { b });
        rates.push(mean(&r.rates, 0.02, 0.05, k_cf));
    }
    for w in rates.windows(2) {
        assert!(w[1] >= w[0] - 0.5, "not monotone: {rates:?}");
    }
    let top = rates[rates.len() - 1];
    assert!(top > 200.0 && top < 500.0, "saturated rate {top}");
    let thr = levels[rates.iter().position(|&r| r > 55.0).unwrap()];
    let sat = levels[rates.iter().position(|&r| r >= 50.0 + 0.9 * (top - 50.0)).unwrap()];
    assert!(
        (25.0..=45.0).contains(&(sat - thr)),
        "threshold {thr} dB, saturation {sat} dB: {rates:?} (channel {k_cf})"
    );
}

/// The rate in the first 3 ms of the response exceeds the adapted rate (150–200 ms) twice.
#[test]
fn onsets_adapt() {
    let r = run(Some(Stimulus::tone(1000.0, 60.0, 0.2)), 0.2);
    let best = best_channel(&r, 0.02, 0.2);
    let on = r.rates.iter().position(|v| v[best] > 100.0).unwrap() as f64 * DT;
    let onset = mean(&r.rates, on, on + 0.003, best);
    let steady = mean(&r.rates, 0.15, 0.2, best);
    assert!(onset >= 2.0 * steady, "onset {onset}, steady {steady}");
    assert!(steady > 200.0 && steady < 350.0, "steady {steady}");
}

/// Synchronisation index of the full-rate output to the tone: > 0.5 at 500 Hz, < 0.2 at 5 kHz.
#[test]
fn phase_locking_fades_with_frequency() {
    for (f, lo, hi) in [(500.0, 0.5, 1.0), (5000.0, 0.0, 0.2)] {
        let r = run(Some(Stimulus::tone(f, 60.0, 0.06)), 0.06);
        let best = best_channel(&r, 0.02, 0.06);
        let w = 2.0 * std::f64::consts::PI * f;
        let (mut re, mut im, mut total) = (0.0, 0.0, 0.0);
        for (s, v) in r.rates.iter().enumerate().skip(3000) {
            let t = s as f64 * DT;
            re += v[best] * (w * t).cos();
            im += v[best] * (w * t).sin();
            total += v[best];
        }
        let si = (re * re + im * im).sqrt() / total;
        assert!(si > lo && si < hi, "{f} Hz: synchronisation index {si}");
    }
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
/// channel spacing of the profile's peak, at a sustained rate of a driven high-spont fibre.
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
        let mut d = EnvelopeDrive::new(NeuralParams::default(), channels.clone(), &x, gw, DT).unwrap();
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
            assert!(mean.iter().all(|m| (m / 50.0 - 1.0).abs() <= 0.01), "silence: {mean:?}");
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
        assert!(mean[best] > 200.0 && mean[best] < 600.0, "{f} Hz: best rate {}", mean[best]);
    }
}
