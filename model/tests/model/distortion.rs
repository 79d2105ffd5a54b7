//! The Boltzmann MET's distortion: with a symmetric operating point (p0 = 1/2) the MET is an
//! odd function, so a tone makes odd harmonics only; moving p0 off 1/2 adds even-order
//! distortion; two tones make the cubic distortion product 2 f1 - f2.

use corti_model::active::{Cochlea, CochleaConfig, Frames, Integrator, Met, StapesInput};
use corti_model::analysis::{window_steps, Projector};
use corti_model::greenwood::Greenwood;
use corti_model::stimulus::{Gate, Stimulus};

/// The largest amplitude (m) of the RL displacement at each frequency over the last 10 ms of a
/// 30 ms stimulus, taken where a wave of that frequency peaks: from 3 mm basal to 1 mm apical
/// of its Greenwood place. (Apical of a frequency's place its projection only sees the
/// leakage of slowly decaying low-frequency transients of the onset.)
fn spectrum(met: Met, p0: f64, stimulus: &Stimulus, freqs: &[f64]) -> Vec<f64> {
    let mut cfg = CochleaConfig {
        met,
        integrator: Integrator::Trapezoidal,
        input: StapesInput::Acceleration,
        ..Default::default()
    };
    cfg.params.met_resting_open_probability = p0;
    let mut c = Cochlea::new(cfg).expect("model");
    let (n, dt) = (c.segments(), c.dt_s());
    let total = 3000;
    let window = window_steps(100.0, dt, 10e-3);
    let input = stimulus.render(StapesInput::Acceleration, dt, total + 1).expect("render");
    let mut frames = Frames::new(n, total);
    c.step_block(&input[1..], &mut frames).expect("steps");
    let mut proj: Vec<Projector> = freqs.iter().map(|&f| Projector::new(f, n)).collect();
    for j in total - window..total {
        for p in &mut proj {
            p.add((j + 1) as f64 * dt, frames.rl_displacement(j));
        }
    }
    let x = &c.segment_table().x_m;
    let gw = Greenwood::HUMAN;
    proj.iter()
        .zip(freqs)
        .map(|(p, &f)| {
            let place = gw.place_m(f);
            let near = |xi: f64| xi > place - 3e-3 && xi < place + 1e-3;
            p.amplitudes().into_iter().zip(x).filter(|(_, &xi)| near(xi)).map(|(a, _)| a).fold(0.0, f64::max)
        })
        .collect()
}

#[test]
fn symmetric_met_makes_only_odd_harmonics() {
    let tone = Stimulus::tone(1000.0, 80.0, 0.03);
    let sym = spectrum(Met::Boltzmann, 0.5, &tone, &[1000.0, 2000.0, 3000.0]);
    let asym = spectrum(Met::Boltzmann, 0.3, &tone, &[1000.0, 2000.0, 3000.0]);
    // p0 = 1/2: the second harmonic is absent — what the projection sees (~5e-5) is the
    // leakage of the onset transient, as large as in the linear model — the third is present.
    assert!(sym[1] < 1e-3 * sym[0], "2f at p0 = 0.5: {:.2e} of f", sym[1] / sym[0]);
    assert!(sym[2] > 1e-4 * sym[0], "3f at p0 = 0.5: {:.2e} of f", sym[2] / sym[0]);
    // p0 = 0.3: even-order distortion appears.
    assert!(asym[1] > 1e-2 * asym[0], "2f at p0 = 0.3: {:.2e} of f", asym[1] / asym[0]);
}

#[test]
fn two_tones_make_the_cubic_distortion_product() {
    let gate = Gate { duration_s: 0.03, onset_s: 2.5e-3, offset_s: 0.0 };
    let (f1, f2) = (2000.0, 2400.0);
    let two = Stimulus::TwoTone { frequency_hz: [f1, f2], level_db_spl: [65.0, 55.0], gate };
    let s = spectrum(Met::Boltzmann, 0.5, &two, &[f1, 2.0 * f1 - f2]);
    assert!(s[1] > 1e-3 * s[0], "2f1 - f2 at {:.2e} of f1", s[1] / s[0]);
    // A linear MET makes none (the projection's floor, onset-transient leakage, is ~1e-6).
    let l = spectrum(Met::Linear, 0.5, &two, &[f1, 2.0 * f1 - f2]);
    assert!(l[1] < 1e-4 * l[0], "linear: 2f1 - f2 at {:.2e} of f1", l[1] / l[0]);
}
