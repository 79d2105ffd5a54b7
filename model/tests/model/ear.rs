//! The ear's composition: ear-canal pressure through the flat middle ear, the cochlea and the
//! neural stage. Checked against Greenwood's map (the neural channel that fires most during
//! a tone is the one at the tone's place), the flat middle ear's definition (the stapes
//! velocity is `G p`), the synapse's spontaneous rate in silence, and bad parameters.

use corti_model::active::{CochleaConfig, Frames, Met};
use corti_model::ear::{Ear, EarError, EarParams, MiddleEar, MiddleEarParams};
use corti_model::greenwood::Greenwood;
use corti_model::stimulus::db_spl_to_pa;
use corti_model::stimulus::STAPES_VELOCITY_PER_PA;

/// `seconds` of a tone of `level_db_spl` (amplitude) at `frequency_hz` as ear-canal pressure,
/// with 5 ms raised-cosine ramps, one sample per `dt_s`.
fn tone_pa(frequency_hz: f64, level_db_spl: f64, seconds: f64, dt_s: f64) -> Vec<f64> {
    let n = (seconds / dt_s).round() as usize;
    let ramp = (5e-3 / dt_s) as usize;
    (0..n)
        .map(|i| {
            let t = i as f64 * dt_s;
            let edge = i.min(n - 1 - i).min(ramp) as f64 / ramp as f64;
            let gate = 0.5 * (1.0 - (std::f64::consts::PI * edge).cos());
            gate * db_spl_to_pa(level_db_spl) * (2.0 * std::f64::consts::PI * frequency_hz * t).sin()
        })
        .collect()
}

/// Runs `pressure` through `ear` in 1000-sample blocks; returns the mean rate of every channel
/// over the second half (spikes/s) and the largest stapes velocity seen, m/s.
fn run(ear: &mut Ear, pressure: &[f64]) -> (Vec<f64>, f64) {
    let n = ear.cochlea().segments();
    let channels = ear.channels().len();
    let mut frames = Frames::new(n, 1000);
    let mut rates = vec![0.0; 1000 * channels];
    let mut mean = vec![0.0; channels];
    let mut stapes = 0.0f64;
    let mut counted = 0usize;
    for (b, block) in pressure.chunks(1000).enumerate() {
        ear.step_block(block, &mut frames, &mut rates).unwrap();
        stapes = stapes.max(ear.cochlea().state().stapes_velocity_m_per_s().abs());
        for j in 0..block.len() {
            if b * 1000 + j >= pressure.len() / 2 {
                counted += 1;
                for (m, r) in mean.iter_mut().zip(&rates[j * channels..(j + 1) * channels]) {
                    *m += r;
                }
            }
        }
    }
    (mean.iter().map(|m| m / counted as f64).collect(), stapes)
}

/// At 30 dB SPL. At 60 dB the rates saturate over a few millimetres basal of the place (the
/// rate-place code of a saturating synapse broadens with level) and the largest mean rate
/// lies 1.5 mm basal at 500 Hz: the place there is the readout's job, not the rates'.
#[test]
fn the_channel_at_the_tones_place_fires_most() {
    let mut ear = Ear::new(EarParams::default()).unwrap();
    let dt = ear.cochlea().dt_s();
    let x = ear.cochlea().segment_table().x_m.clone();
    let gw = Greenwood::HUMAN;
    for f in [500.0, 1000.0, 2000.0, 4000.0] {
        ear.reset();
        let (mean, _) = run(&mut ear, &tone_pa(f, 30.0, 0.1, dt));
        let best = (0..mean.len()).fold(0, |b, k| if mean[k] > mean[b] { k } else { b });
        let place = x[ear.channels()[best]];
        // Channels are 0.35 mm apart; at 30 dB SPL the peak is within a channel of the low-level one.
        let err = place - gw.place_m(f);
        assert!(
            (-0.9e-3..=0.6e-3).contains(&err),
            "{f} Hz: channel at {:.2} mm, Greenwood {:.2} mm",
            place * 1e3,
            gw.place_m(f) * 1e3
        );
        let spont = mean.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(mean[best] > 2.0 * spont, "{f} Hz: {:.1} sp/s at the place, {spont:.1} sp/s floor", mean[best]);
    }
}

#[test]
fn silence_gives_the_spontaneous_rate_and_the_flat_middle_ear_scales_pressure() {
    let params = EarParams::default();
    let spont = params.neural.spontaneous_rate();
    let mut ear = Ear::new(params).unwrap();
    let dt = ear.cochlea().dt_s();
    let (mean, stapes) = run(&mut ear, &vec![0.0; 2000]);
    assert!(mean.iter().all(|&r| (r - spont).abs() < 1e-9 * spont.max(1.0)), "{:?}", &mean[..3]);
    assert_eq!(stapes, 0.0);
    // The flat middle ear is v = G p.
    let mut me = MiddleEar::new(&MiddleEarParams::default()).unwrap();
    let mut v = [0.0; 2];
    me.process(&[2.0, -0.5], &mut v);
    assert_eq!(v, [2.0 * STAPES_VELOCITY_PER_PA, -0.5 * STAPES_VELOCITY_PER_PA]);
    // Through a linear cochlea (linear MET), twice G moves the (loaded) stapes twice as fast.
    let linear = CochleaConfig { met: Met::Linear, ..Default::default() };
    let ear_with = |g: f64| {
        let middle_ear = MiddleEarParams::Flat { velocity_per_pa: g * STAPES_VELOCITY_PER_PA };
        Ear::new(EarParams { middle_ear, cochlea: linear.clone(), ..EarParams::default() }).unwrap()
    };
    let g = 2.0;
    let p = tone_pa(1000.0, 60.0, 0.02, dt);
    let (_, v1) = run(&mut ear_with(1.0), &p);
    let (_, v2) = run(&mut ear_with(g), &p);
    assert!((v2 / v1 - g).abs() < 1e-9, "stapes velocity ratio {} for a gain ratio {g}", v2 / v1);
}

#[test]
fn bad_ear_parameters_are_named() {
    let bad = EarParams { middle_ear: MiddleEarParams::Flat { velocity_per_pa: -1.0 }, ..EarParams::default() };
    let e = Ear::new(bad).unwrap_err();
    assert!(matches!(e, EarError::Param(_)) && e.to_string().contains("middle_ear.velocity_per_pa"), "{e}");
    let e = Ear::new(EarParams { neural_channels: 0, ..EarParams::default() }).unwrap_err();
    assert!(e.to_string().contains("neural_channels"), "{e}");
    let mut ear = Ear::new(EarParams::default()).unwrap();
    let mut frames = Frames::new(ear.cochlea().segments(), 10);
    let e = ear.step_block(&[0.0; 10], &mut frames, &mut [0.0; 5]).unwrap_err();
    assert!(matches!(e, EarError::RatesTooSmall { needed: 1000, .. }), "{e}");
}
