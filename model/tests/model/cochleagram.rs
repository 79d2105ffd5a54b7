//! The cochleagram of a held tone against the tone's steady-state amplitude along the cochlea
//! (the projection onto the tone's frequency, `analysis::tone_response`): the envelope peaks at
//! the same segment and `√2 E` is the amplitude there.

use corti_model::active::{Cochlea, CochleaConfig, Frames, StapesInput};
use corti_model::analysis::tone_response;
use corti_model::cochleagram::Cochleagram;
use corti_model::stimulus::Stimulus;

#[test]
fn a_held_tone_peaks_at_its_place_with_its_amplitude() {
    for (f, level) in [(500.0, 40.0), (2000.0, 60.0), (6000.0, 80.0)] {
        let duration = 0.06;
        let config = CochleaConfig { input: StapesInput::Acceleration, ..Default::default() };
        let mut c = Cochlea::new(config).unwrap();
        let (n, dt) = (c.segments(), c.dt_s());
        let tone = Stimulus::tone(f, level, duration);
        let truth = tone_response(&mut c, &tone, f, duration, 5e-3).unwrap();
        let gw = c.config().params.greenwood;
        let cf: Vec<f64> = c.segment_table().x_m.iter().map(|&x| gw.frequency_hz(x)).collect();
        let hop = 100;
        let mut gram = Cochleagram::new(&cf, dt, hop).unwrap();
        c.reset();
        let steps = (duration / dt).round() as usize;
        let mut frames = Frames::<f64>::new(n, hop);
        let mut block = vec![0.0; hop];
        for start in (0..steps).step_by(hop) {
            tone.render_into(StapesInput::Acceleration, dt, start as u64 + 1, &mut block).unwrap();
            c.step_block(&block, &mut frames).unwrap();
            (0..hop).for_each(|j| gram.push(frames.rl_displacement(j)));
        }
        let e = gram.finish();
        // The last 5 ms: the same window as the projection.
        let last: Vec<f64> =
            (0..n).map(|i| (e.frames() - 5..e.frames()).map(|k| e.frame(k)[i]).sum::<f64>() / 5.0).collect();
        let argmax = |v: &[f64]| (0..v.len()).fold(0, |b, i| if v[i] > v[b] { i } else { b });
        let (seg, want) = (argmax(&last), argmax(&truth.rl_displacement_m));
        assert!(seg.abs_diff(want) <= 2, "{f} Hz: envelope peaks at segment {seg}, amplitude at {want}");
        let ratio = 2f64.sqrt() * last[want] / truth.rl_displacement_m[want];
        assert!((ratio - 1.0).abs() < 0.05, "{f} Hz: √2 E / amplitude = {ratio}");
    }
}
