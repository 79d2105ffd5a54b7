//! Recorded sound: resampling against the analytic waveform, cuts, gain, loops, gates, errors.

use std::f64::consts::PI;

use corti_model::sound::{Playback, PlaybackSpec, Sound, SoundError};
use corti_model::stimulus::STAPES_VELOCITY_PER_PA;

const MODEL_HZ: f64 = 100_000.0;

fn tone(rate_hz: u32, f_hz: f64, seconds: f64, amplitude_pa: f64) -> Sound {
    let n = (seconds * f64::from(rate_hz)) as usize;
    let p = (0..n).map(|i| (amplitude_pa * (2.0 * PI * f_hz * i as f64 / f64::from(rate_hz)).sin()) as f32).collect();
    Sound::new(rate_hz, p).unwrap()
}

/// Largest deviation from `a sin(2π f t)` (m/s) over the interior of the playback, relative to `a`.
fn error_against_sine(pb: &Playback, f_hz: f64, amplitude: f64, skip: usize) -> f64 {
    let mut v = vec![0.0; pb.samples() as usize];
    pb.render_velocity_into(0, &mut v);
    v[skip..v.len() - skip]
        .iter()
        .enumerate()
        .map(|(i, x)| (x - amplitude * (2.0 * PI * f_hz * (i + skip) as f64 / MODEL_HZ).sin()).abs())
        .fold(0.0, f64::max)
        / amplitude
}

#[test]
fn resampled_tones_match_the_analytic_waveform_at_the_model_rate() {
    // Common rates up to the model rate and above it; 0.1 s, a 1 Pa tone.
    for rate in [16_000, 22_050, 44_100, 48_000, 96_000, 192_000] {
        for f in [250.0, 1000.0, 4000.0, 7000.0] {
            let pb = Playback::new(&tone(rate, f, 0.1, 1.0), MODEL_HZ, &PlaybackSpec::default()).unwrap();
            assert_eq!(pb.samples(), 10_000, "{rate} Hz");
            // Edges ring (the clip starts and stops abruptly): skip 2 ms each side.
            let e = error_against_sine(&pb, f, STAPES_VELOCITY_PER_PA, 200);
            // The anti-aliasing filter's pass band: flat to 0.01 dB up to a tenth of the input
            // rate, to 0.05 dB up to 0.32 of it; above that it rolls off (not checked).
            let fraction = f / f64::from(rate);
            let bound = if fraction <= 0.1 { 1e-3 } else { 6e-3 };
            if fraction <= 0.32 {
                assert!(e < bound, "{rate} Hz, {f} Hz tone: max error {e:.2e} of the amplitude (bound {bound})");
            }
        }
    }
}

#[test]
fn downsampling_removes_what_the_model_rate_cannot_carry() {
    // 70 kHz at 192 kHz lies above the model's Nyquist frequency (50 kHz): it must not alias
    // to 30 kHz. 10 kHz passes.
    let n = 19_200;
    let p: Vec<f32> = (0..n)
        .map(|i| {
            let t = i as f64 / 192_000.0;
            ((2.0 * PI * 10_000.0 * t).sin() + (2.0 * PI * 70_000.0 * t).sin()) as f32
        })
        .collect();
    let pb = Playback::new(&Sound::new(192_000, p).unwrap(), MODEL_HZ, &PlaybackSpec::default()).unwrap();
    let e = error_against_sine(&pb, 10_000.0, STAPES_VELOCITY_PER_PA, 500);
    assert!(e < 5e-3, "the residue after removing the 10 kHz tone is {e:.2e} of it");
}

#[test]
fn cut_gain_loop_and_gate_do_what_they_say() {
    let s = tone(48_000, 1000.0, 0.05, 1.0);
    // Gain +20 dB: ten times the velocity.
    let spec = PlaybackSpec { gain_db: 20.0, ..Default::default() };
    let pb = Playback::new(&s, MODEL_HZ, &spec).unwrap();
    let e = error_against_sine(&pb, 1000.0, 10.0 * STAPES_VELOCITY_PER_PA, 300);
    assert!(e < 2e-3, "gain: {e:.2e}");
    // A cut from 10 ms for 20 ms: the sine starts at phase 2π·1000·0.01 = 20π, i.e. 0 again.
    let spec = PlaybackSpec { start_offset_s: 0.01, duration_s: 0.02, ..Default::default() };
    let pb = Playback::new(&s, MODEL_HZ, &spec).unwrap();
    assert_eq!(pb.samples(), 2000);
    assert!(error_against_sine(&pb, 1000.0, STAPES_VELOCITY_PER_PA, 300) < 2e-3);
    // Longer than the clip: silence after it, or the clip again when looped.
    let spec = PlaybackSpec { duration_s: 0.12, ..Default::default() };
    let pb = Playback::new(&s, MODEL_HZ, &spec).unwrap();
    let mut v = vec![1.0; 12_000];
    pb.render_velocity_into(0, &mut v);
    assert!(v[5_000..].iter().all(|x| *x == 0.0));
    let looped = Playback::new(&s, MODEL_HZ, &PlaybackSpec { looped: true, ..spec }).unwrap();
    let mut w = vec![0.0; 12_000];
    looped.render_velocity_into(0, &mut w);
    assert_eq!(&w[..5_000], &w[5_000..10_000]);
    assert_eq!(&w[..2_000], &w[10_000..12_000]);
    // Past the end of the playback: zeros. A block that straddles it: zeros after.
    let mut tail = vec![1.0; 100];
    looped.render_velocity_into(11_950, &mut tail);
    assert!(tail[50..].iter().all(|x| *x == 0.0) && tail[..50].iter().any(|x| *x != 0.0));
    // A 5 ms ramp: zero at the start, the raised cosine's half-way value at 2.5 ms.
    let ramped = Playback::new(&s, MODEL_HZ, &PlaybackSpec { ramp_s: 0.005, ..Default::default() }).unwrap();
    let mut r = vec![0.0; 5_000];
    ramped.render_velocity_into(0, &mut r);
    let mut plain = vec![0.0; 5_000];
    Playback::new(&s, MODEL_HZ, &PlaybackSpec::default()).unwrap().render_velocity_into(0, &mut plain);
    assert_eq!(r[0], 0.0);
    let ratio = r[225] / plain[225]; // 2.25 ms: (1 - cos(0.45π))/2
    assert!((ratio - 0.5 * (1.0 - (0.45 * PI).cos())).abs() < 1e-9, "{ratio}");
    // Rendering in blocks equals rendering at once.
    let mut blocks = vec![0.0; 12_000];
    for (k, chunk) in blocks.chunks_mut(137).enumerate() {
        looped.render_velocity_into((k * 137) as u64, chunk);
    }
    assert_eq!(blocks, w);
}

#[test]
fn bad_sounds_and_settings_are_named() {
    let s = tone(48_000, 1000.0, 0.01, 1.0);
    let field = |r: Result<Playback, SoundError>| match r.unwrap_err() {
        SoundError::OutOfRange(o) => o.field.to_string(),
        other => other.to_string(),
    };
    assert!(matches!(Sound::new(500, vec![0.0; 10]), Err(SoundError::OutOfRange(o)) if o.field == "sample_rate"));
    assert!(matches!(Sound::new(2_000_000, vec![0.0; 10]), Err(SoundError::OutOfRange(o)) if o.field == "sample_rate"));
    assert!(matches!(Sound::new(48_000, vec![0.0, f32::NAN]), Err(SoundError::NotFinite { index: 1, .. })));
    for (spec, name) in [
        (PlaybackSpec { start_offset_s: -1.0, ..Default::default() }, "start_offset"),
        (PlaybackSpec { duration_s: f64::NAN, ..Default::default() }, "duration"),
        (PlaybackSpec { duration_s: 1e5, ..Default::default() }, "duration"),
        (PlaybackSpec { gain_db: 500.0, ..Default::default() }, "gain_db"),
        (PlaybackSpec { ramp_s: 0.006, ..Default::default() }, "ramp_duration"),
    ] {
        assert_eq!(field(Playback::new(&s, MODEL_HZ, &spec)), name);
    }
    assert_eq!(field(Playback::new(&s, 99_999.5, &PlaybackSpec::default())), "model_rate");
    let past = PlaybackSpec { start_offset_s: 0.02, ..Default::default() };
    assert!(matches!(Playback::new(&s, MODEL_HZ, &past), Err(SoundError::Empty { .. })));
}

/// Finite but absurd samples (a float WAV of ±3e38) are refused with their index before the
/// resampler could overflow; a playback louder than 200 dB SPL after its gain is refused with
/// its peak; the streamed resampler turns such samples into silence instead of failing.
#[test]
fn absurd_and_too_loud_sounds_are_refused() {
    let mut x = vec![0.1_f32; 4410];
    x[7] = 3e38;
    let e = Sound::new(44_100, x).unwrap_err();
    assert!(matches!(e, SoundError::Huge { index: 7, .. }), "{e}");
    // A 1 Pa peak sine is 90.97 dB SPL (0.707 Pa rms); +112 dB makes it 202.97 dB SPL.
    let s = tone(44_100, 1000.0, 0.05, 1.0);
    let loud = PlaybackSpec { gain_db: 112.0, ..Default::default() };
    match Playback::new(&s, MODEL_HZ, &loud).unwrap_err() {
        SoundError::TooLoud { level_db_spl, .. } => assert!((level_db_spl - 202.97).abs() < 0.02, "{level_db_spl}"),
        other => panic!("{other}"),
    }
    assert!(Playback::new(&s, MODEL_HZ, &PlaybackSpec { gain_db: 108.0, ..Default::default() }).is_ok());
    let mut r = corti_model::sound::StreamResampler::new(44_100, 100_000).unwrap();
    let wild: Vec<f32> = (0..44_100).map(|i| if i % 2 == 0 { 3e38 } else { -3e38 }).collect();
    let out = r.push(&wild);
    assert!(!out.is_empty() && out.iter().all(|v| v.is_finite() && v.abs() < 1e-3), "{:?}", &out[..4]);
}

#[test]
fn the_dominant_frequency_of_tones_and_mixtures() {
    use corti_model::sound::dominant_frequency_hz;
    for (rate, f) in [(100_000.0, 1000.0), (100_000.0, 3333.3), (44_100.0, 440.0), (48_000.0, 12_345.0)] {
        let x: Vec<f32> = (0..4000).map(|i| (2.0 * PI * f * i as f64 / rate).sin() as f32).collect();
        let got = dominant_frequency_hz(&x, rate).unwrap();
        // Within a tenth of the unpadded bin width.
        assert!((got - f).abs() < 0.1 * rate / 4000.0, "{f} Hz at {rate}: {got}");
    }
    // The louder of two tones wins.
    let x: Vec<f32> = (0..8000)
        .map(|i| {
            let t = i as f64 / 100_000.0;
            (0.3 * (2.0 * PI * 800.0 * t).sin() + (2.0 * PI * 2500.0 * t).sin()) as f32
        })
        .collect();
    assert!((dominant_frequency_hz(&x, 100_000.0).unwrap() - 2500.0).abs() < 2.0);
    assert_eq!(dominant_frequency_hz(&[0.0; 100], 100_000.0), None);
}

#[test]
fn streamed_resampling_matches_the_analytic_waveform() {
    use corti_model::sound::StreamResampler;
    for (rate, f) in [(16_000u32, 1000.0), (44_100, 2500.0), (48_000, 440.0)] {
        let mut r = StreamResampler::new(rate, 100_000).unwrap();
        let x: Vec<f32> =
            (0..rate as usize / 5).map(|i| (2.0 * PI * f * i as f64 / f64::from(rate)).sin() as f32).collect();
        let mut y = Vec::new();
        // Odd chunk sizes, as a microphone driver would send them.
        for chunk in x.chunks(333) {
            y.extend_from_slice(r.push(chunk));
        }
        assert!(y.len() > 15_000, "{rate}: {} samples out", y.len());
        let e = y[500..y.len() - 500]
            .iter()
            .enumerate()
            .map(|(k, v)| (f64::from(*v) - (2.0 * PI * f * (k + 500) as f64 / 100_000.0).sin()).abs())
            .fold(0.0, f64::max);
        assert!(e < 2e-3, "{rate} Hz: max error {e:.2e}");
    }
}
