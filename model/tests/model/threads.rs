//! One cochlea on two threads (`Threads::Two`): the pressure solve is partitioned exactly, so
//! every output of every step must equal the one-thread kernel's to rounding, for tones from
//! 0 to 100 dB SPL, held tones, noise, clicks, both MET laws and both stapes boundaries; and
//! the two-thread model must behave as a model does (blocks of any size, save and restore,
//! divergence, errors).

use corti_model::active::{
    ActiveParams, Cochlea, CochleaConfig, Frames, Integrator, Met, ModelError, Output, Precision, Stapes, StepError,
    Threads,
};
use corti_model::stimulus::{Gate, Stimulus};

const DT: f64 = 1e-5;

fn render(s: Stimulus, seconds: f64) -> Vec<f64> {
    s.render(Default::default(), DT, (seconds / DT).round() as usize).expect("render")
}

/// Every frame of every output of `input`, stepped in blocks of `block` steps.
fn frames(config: &CochleaConfig, input: &[f64], block: usize) -> Vec<[Vec<f64>; 5]> {
    let mut c = Cochlea::new(config.clone()).expect("model");
    let mut f = Frames::new(c.segments(), block);
    let mut all = Vec::new();
    for chunk in input.chunks(block) {
        c.step_block(chunk, &mut f).expect("steps");
        for j in 0..chunk.len() {
            all.push(Output::ALL.map(|o| f.get(o, j).to_vec()));
        }
    }
    all
}

/// Per output, the largest difference over the run's largest magnitude of that output.
fn differences(a: &[[Vec<f64>; 5]], b: &[[Vec<f64>; 5]]) -> [f64; 5] {
    assert_eq!(a.len(), b.len());
    std::array::from_fn(|k| {
        let top = a.iter().flat_map(|f| f[k].iter()).fold(0.0f64, |m, v| m.max(v.abs()));
        let diff = a.iter().zip(b).flat_map(|(x, y)| x[k].iter().zip(&y[k])).map(|(x, y)| (x - y).abs());
        diff.fold(0.0f64, f64::max) / top
    })
}

fn show(d: &[f64; 5]) -> String {
    d.map(|e| format!("{e:.1e}")).join(", ")
}

fn two(mut config: CochleaConfig) -> CochleaConfig {
    config.threads = Threads::Two;
    config
}

/// Tones at 0–100 dB SPL (250 Hz to 8 kHz), a held tone, noise and clicks, Boltzmann and
/// linear MET, the middle-ear and the rigid stapes: all five outputs of every step within
/// 1e-9 of the one-thread kernel's largest value (rounding differences, amplified where the
/// nonlinear model is sensitive; the partition itself is exact).
#[test]
fn two_threads_give_the_one_thread_outputs() {
    let gate = Gate { duration_s: 0.1, onset_s: 2.5e-3, offset_s: 2.5e-3 };
    let mut clicks = vec![0.0; 20_000];
    let click = render(Stimulus::click(80.0, 1e-4), 0.005);
    clicks[..click.len()].copy_from_slice(&click);
    clicks[10_000..10_000 + click.len()].copy_from_slice(&click);
    let mut cases: Vec<(String, CochleaConfig, Vec<f64>)> = Vec::new();
    for (f, level) in [(250.0, 100.0), (1000.0, 0.0), (1000.0, 60.0), (4000.0, 30.0), (8000.0, 80.0)] {
        cases.push((
            format!("{f} Hz {level} dB"),
            CochleaConfig::default(),
            render(Stimulus::tone(f, level, 0.03), 0.03),
        ));
    }
    cases.push((
        "1 kHz 70 dB held 0.5 s".into(),
        CochleaConfig::default(),
        render(Stimulus::tone(1000.0, 70.0, 0.5), 0.5),
    ));
    let noise = Stimulus::Noise { level_db_spl: 60.0, seed: 5, gate };
    cases.push(("noise 60 dB".into(), CochleaConfig::default(), render(noise, 0.1)));
    cases.push(("clicks 80 dB".into(), CochleaConfig::default(), clicks));
    let linear = CochleaConfig { met: Met::Linear, ..Default::default() };
    cases.push(("linear, 2 kHz 40 dB".into(), linear, render(Stimulus::tone(2000.0, 40.0, 0.03), 0.03)));
    let mut rigid = CochleaConfig::default();
    rigid.params.stapes = Stapes::Rigid;
    cases.push(("rigid stapes, 1 kHz 50 dB".into(), rigid, render(Stimulus::tone(1000.0, 50.0, 0.03), 0.03)));
    let mut bad = Vec::new();
    for (name, config, input) in &cases {
        let one = frames(config, input, 100);
        let d = differences(&one, &frames(&two(config.clone()), input, 100));
        eprintln!("{name}: {} (xi_r, xi_b, u_r, V, p)", show(&d));
        if !d.iter().all(|&e| e < 1e-9) {
            bad.push(format!("{name}: {}", show(&d)));
        }
    }
    assert!(bad.is_empty(), "{bad:#?}");
}

/// Segment counts that do not fill the last lane group, or leave a half of one group: the
/// padding and the helicotrema's lane land elsewhere, the outputs are still one thread's.
#[test]
fn two_threads_split_any_segment_count() {
    let input = render(Stimulus::tone(2000.0, 50.0, 0.02), 0.02);
    for n in [9, 17, 333, 701, 1203] {
        let mut config = CochleaConfig::default();
        config.params.segments = n;
        let d = differences(&frames(&config, &input, 97), &frames(&two(config.clone()), &input, 97));
        assert!(d.iter().all(|&e| e < 1e-9), "{n} segments: {}", show(&d));
    }
    let mut tiny = CochleaConfig { precision: Precision::F32, ..Default::default() };
    tiny.params.segments = 8;
    let e = Cochlea::new(two(tiny)).unwrap_err();
    assert!(matches!(e, ModelError::TooFewSegmentsToSplit { segments: 8 }), "{e}");
}

/// The single-precision kernel (groups of sixteen f32) on one thread and on two, for segment
/// counts that are not multiples of its group or of the f64 kernel's (eight): every segment
/// is stepped and written, within the f32 kernel's bound of 0.5 % of the f64 model's peak.
#[test]
fn single_precision_steps_every_segment_count() {
    let input = render(Stimulus::tone(2000.0, 50.0, 0.02), 0.02);
    for n in [40, 600, 705, 1000] {
        let mut reference = CochleaConfig::default();
        reference.params.segments = n;
        let expected = frames(&reference, &input, 97);
        let single = CochleaConfig { precision: Precision::F32, ..reference };
        for config in [single.clone(), two(single)] {
            let d = differences(&expected, &frames(&config, &input, 97));
            assert!(d[0] < 5e-3 && d[1] < 5e-3, "{n} segments, {:?}: {}", config.threads, show(&d));
        }
    }
}

/// The single-precision kernel on two threads against the f64 model, with the bound the
/// one-thread f32 kernel is held to: 0.5 % of the peak in RL and BM displacement, here at
/// every step (the other outputs are printed).
#[test]
fn two_threads_in_single_precision_match_the_f64_model() {
    for (f, level) in [(1000.0, 0.0), (1000.0, 60.0), (4000.0, 100.0)] {
        let input = render(Stimulus::tone(f, level, 0.03), 0.03);
        let single = CochleaConfig { precision: Precision::F32, ..Default::default() };
        let d = differences(&frames(&CochleaConfig::default(), &input, 100), &frames(&two(single), &input, 100));
        eprintln!("{f} Hz {level} dB, f32 on two threads: {}", show(&d));
        assert!(d[0] < 5e-3 && d[1] < 5e-3, "{f} Hz {level} dB: {}", show(&d));
    }
}

/// The outputs do not depend on how the input is cut into blocks (bit for bit), and a state
/// saved between blocks and restored into another two-thread model continues bit for bit.
#[test]
fn two_thread_blocks_and_restores_are_seamless() {
    let config = two(CochleaConfig::default());
    let input = render(Stimulus::tone(1500.0, 70.0, 0.02), 0.02);
    let whole = frames(&config, &input, 1000);
    for block in [1, 37, 250] {
        assert!(frames(&config, &input, block) == whole, "blocks of {block} differ from blocks of 1000");
    }
    let mut a = Cochlea::new(config.clone()).expect("model");
    let mut f = Frames::new(a.segments(), 1000);
    a.step_block(&input[..1000], &mut f).expect("steps");
    let saved = a.state().clone();
    let mut b = Cochlea::new(config).expect("model");
    b.restore(&saved).expect("same model");
    let mut g = Frames::new(b.segments(), 1000);
    a.step_block(&input[1000..], &mut f).expect("steps");
    b.step_block(&input[1000..], &mut g).expect("steps");
    assert!(f == g, "a restored two-thread model continues exactly");
    assert!(a.state() == b.state());
}

/// An unstable two-thread model reports divergence, resets itself and steps on; bad input
/// is refused with the state untouched; RK4 on two threads is a typed error.
#[test]
fn two_thread_errors_are_the_models() {
    let mut p = ActiveParams::default();
    let av = &mut p.met_velocity_a_s_per_m;
    (av.base, av.middle, av.apex) = (3.0 * av.base, 3.0 * av.middle, 3.0 * av.apex);
    let mut c = Cochlea::new(two(CochleaConfig { params: p, met: Met::Linear, ..Default::default() })).expect("model");
    let input = Stimulus::click(60.0, 0.0).render(Default::default(), DT, 2000).expect("render");
    let mut frames = Frames::new(c.segments(), 2000);
    let diverged = (0..500).any(|_| match c.step_block(&input, &mut frames) {
        Ok(()) => false,
        Err(StepError::Diverged { step }) => step < 2000,
        Err(e) => panic!("{e}"),
    });
    assert!(diverged, "an unstable model must report divergence");
    assert_eq!(c.state().steps(), 0, "the model resets itself after divergence");
    c.step_block(&[0.0; 10], &mut frames).expect("steps on after the reset");

    let mut c = Cochlea::new(two(CochleaConfig::default())).expect("model");
    c.step_block(&render(Stimulus::tone(1000.0, 60.0, 0.001), 0.001), &mut frames).expect("steps");
    let before = c.state().clone();
    let e = c.step_block(&[0.0, f64::NAN], &mut frames).unwrap_err();
    assert!(matches!(e, StepError::NonFiniteInput { index: 1, .. }), "{e}");
    assert!(c.state() == &before);

    let e = Cochlea::new(two(CochleaConfig { integrator: Integrator::Rk4, ..Default::default() })).unwrap_err();
    assert!(matches!(e, ModelError::ThreadsNeedTrapezoidal { .. }), "{e}");
    assert!(e.to_string().contains("threads") && e.to_string().contains("trapezoidal"), "{e}");
}

/// Models on two threads can be made and dropped one after another without leaving threads
/// behind (each drop joins its worker), and several can step at once.
#[test]
fn two_thread_models_start_and_stop_cleanly() {
    let input = render(Stimulus::tone(1000.0, 60.0, 0.002), 0.002);
    for _ in 0..40 {
        let mut c = Cochlea::new(two(CochleaConfig::default())).expect("model");
        let mut f = Frames::new(c.segments(), input.len());
        c.step_block(&input, &mut f).expect("steps");
    }
    let reference = frames(&two(CochleaConfig::default()), &input, 100);
    let runs: Vec<_> = (0..3)
        .map(|_| {
            std::thread::spawn({
                let input = input.clone();
                move || frames(&two(CochleaConfig::default()), &input, 100)
            })
        })
        .collect();
    for r in runs {
        assert!(r.join().expect("runs") == reference, "concurrent two-thread models are independent");
    }
}
