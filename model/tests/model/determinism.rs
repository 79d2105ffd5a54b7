//! Same parameters and stimulus give bit-identical frames; save, restore and reset are exact.

use corti_model::active::{Cochlea, CochleaConfig, Frames, Integrator, Met, Output, Precision};
use corti_model::stimulus::Stimulus;

fn frames_of(c: &mut Cochlea, input: &[f64]) -> Vec<Vec<f64>> {
    let mut f = Frames::new(c.segments(), input.len());
    c.step_block(input, &mut f).expect("steps");
    (0..input.len()).flat_map(|j| Output::ALL.map(|o| f.get(o, j).to_vec())).collect()
}

/// Index of the first value that differs in its bits, if any.
fn first_difference(a: &[Vec<f64>], b: &[Vec<f64>]) -> Option<usize> {
    if a.len() != b.len() {
        return Some(0);
    }
    a.iter().flatten().zip(b.iter().flatten()).position(|(x, y)| x.to_bits() != y.to_bits())
}

fn configs() -> Vec<CochleaConfig> {
    [
        (Integrator::Trapezoidal, Precision::F64),
        (Integrator::Rk4, Precision::F64),
        (Integrator::Trapezoidal, Precision::F32),
    ]
    .into_iter()
    .map(|(integrator, precision)| CochleaConfig { integrator, precision, met: Met::Boltzmann, ..Default::default() })
    .collect()
}

fn name(cfg: &CochleaConfig) -> String {
    format!("{} {}", cfg.integrator.as_str(), cfg.precision.as_str())
}

#[test]
fn identical_runs_are_bit_identical() {
    let input = Stimulus::click(80.0, 1e-4).render(Default::default(), 1e-5, 600).expect("render");
    for cfg in configs() {
        let a = frames_of(&mut Cochlea::new(cfg.clone()).expect("model"), &input);
        let b = frames_of(&mut Cochlea::new(cfg.clone()).expect("model"), &input);
        assert_eq!(first_difference(&a, &b), None);
        assert!(a.iter().flatten().any(|x| *x != 0.0));
    }
}

/// Blocks of any size, a saved and restored state, and a reset all continue exactly.
#[test]
fn blocks_save_restore_and_reset_are_exact() {
    let input = Stimulus::tone(2000.0, 70.0, 0.01).render(Default::default(), 1e-5, 1000).expect("render");
    for cfg in configs() {
        let mut whole = Cochlea::new(cfg.clone()).expect("model");
        let reference = frames_of(&mut whole, &input);
        let mut c = Cochlea::new(cfg.clone()).expect("model");
        let mut pieces = Vec::new();
        let mut odd = None;
        for block in [&input[..1], &input[1..333], &input[333..400]] {
            pieces.extend(frames_of(&mut c, block));
            if c.state().steps() == 333 {
                odd = Some(c.state().clone());
            }
        }
        let saved = c.state().clone();
        let tail = frames_of(&mut c, &input[400..]);
        pieces.extend(tail.clone());
        assert_eq!(first_difference(&pieces, &reference), None, "{}: blocked run differs", name(&cfg));
        c.restore(&saved).expect("same model");
        let again = frames_of(&mut c, &input[400..]);
        assert_eq!(first_difference(&again, &tail), None, "{}: restored run differs", name(&cfg));
        // A state saved after an odd number of steps (the fused sweeps alternate direction).
        c.restore(&odd.expect("saved at step 333")).expect("same model");
        let from_odd = frames_of(&mut c, &input[333..]);
        assert_eq!(first_difference(&from_odd, &reference[333 * 5..]), None, "{}: odd restore differs", name(&cfg));
        c.reset();
        let fresh = frames_of(&mut c, &input);
        assert_eq!(first_difference(&fresh, &reference), None, "{}: reset run differs", name(&cfg));
    }
}

/// f32 frames hold the f64 frames rounded to nearest, value for value.
#[test]
fn f32_frames_are_the_rounded_f64_frames() {
    let input = Stimulus::tone(1500.0, 50.0, 0.005).render(Default::default(), 1e-5, 500).expect("render");
    for cfg in configs() {
        let mut a = Cochlea::new(cfg.clone()).expect("model");
        let mut b = Cochlea::new(cfg.clone()).expect("model");
        let mut f64s = Frames::new(a.segments(), input.len());
        let mut f32s = Frames::new_f32(b.segments(), input.len());
        a.step_block(&input, &mut f64s).expect("steps");
        b.step_block(&input, &mut f32s).expect("steps");
        for j in 0..input.len() {
            for o in Output::ALL {
                let (x, y) = (f64s.get(o, j), f32s.get(o, j));
                assert_eq!(x.len(), y.len());
                assert!(
                    x.iter().zip(y).all(|(x, y)| (*x as f32).to_bits() == y.to_bits()),
                    "{} {o:?} frame {j}",
                    name(&cfg)
                );
            }
        }
    }
}

/// The window envelope of the cochlea node's profiles (one fused SIMD pass over each step's
/// rows) is exactly the plain per-segment maximum and sum of squares, for any split of a
/// window into ranges of steps: a 2 kHz tone at 60 dB, 250 steps in frames of 100, windows
/// split at 37, 100 and 213 steps.
#[test]
fn the_window_envelope_is_the_plain_maximum_and_sum_of_squares() {
    use corti_model::active::WindowEnvelope;
    let mut c = Cochlea::new(CochleaConfig::default()).unwrap();
    let n = c.segments();
    let input = Stimulus::tone(2000.0, 60.0, 0.0025).render(Default::default(), 1e-5, 250).expect("render");
    let mut env = WindowEnvelope::new(n);
    let (mut peak, mut sq) = (vec![[0f32; 3]; n], vec![[0f64; 2]; n]);
    let mut frames = Frames::new_f32(n, 100);
    let cuts = [37usize, 100, 213];
    let mut step = 0;
    for block in input.chunks(100) {
        c.step_block(block, &mut frames).unwrap();
        let mut from = 0;
        for cut in cuts.iter().filter(|&&k| k > step && k < step + block.len()).map(|k| k - step).chain([block.len()]) {
            env.add(&frames, from..cut);
            from = cut;
        }
        for j in 0..block.len() {
            for i in 0..n {
                let (xr, xb, u, v) = (
                    frames.rl_displacement(j)[i],
                    frames.bm_displacement(j)[i],
                    frames.rl_velocity(j)[i],
                    frames.ohc_potential(j)[i],
                );
                peak[i] = [peak[i][0].max(xr.abs()), peak[i][1].max(xb.abs()), peak[i][2].max(v.abs())];
                sq[i][0] += f64::from(u) * f64::from(u);
                sq[i][1] += f64::from(xr) * f64::from(xr);
            }
        }
        step += block.len();
    }
    assert!(peak.iter().any(|p| p[0] > 0.0), "the tone moves the cochlea");
    for i in 0..n {
        assert_eq!([env.rl_peak_m[i], env.bm_peak_m[i], env.ohc_peak_v[i]], peak[i], "segment {i}");
        assert_eq!([env.rl_velocity_sq[i], env.rl_displacement_sq[i]], sq[i], "segment {i}");
    }
    env.clear();
    assert!(
        env.rl_peak_m.iter().chain(&env.ohc_peak_v).all(|&x| x == 0.0) && env.rl_velocity_sq.iter().all(|&x| x == 0.0)
    );
    assert_eq!(WindowEnvelope::rms(&[4.0, 0.0], 4), [1.0, 0.0]);
}
