//! Bad input: typed errors that name the field (or sample), the value and the bound; the model
//! state is untouched by rejected input.

use corti_model::active::{ActiveParams, Cochlea, CochleaConfig, Frames, ModelError, ParamError, StepError};
use corti_model::stimulus::Stimulus;

#[test]
fn non_finite_samples_are_rejected_and_leave_the_state() {
    let mut c = Cochlea::new(CochleaConfig::default()).expect("model");
    let input = Stimulus::tone(1000.0, 60.0, 0.01).render(Default::default(), 1e-5, 300).expect("render");
    let mut frames = Frames::new(c.segments(), 300);
    c.step_block(&input[..200], &mut frames).expect("steps");
    let before = c.state().clone();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut block = input[200..].to_vec();
        block[37] = bad;
        let err = c.step_block(&block, &mut frames).unwrap_err();
        assert!(matches!(err, StepError::NonFiniteInput { index: 37, .. }), "{err:?}");
        assert!(err.to_string().contains("37"), "{err}");
        assert_eq!(c.state(), &before);
        assert!(frames.is_empty());
    }
    // And the model keeps serving.
    c.step_block(&input[200..], &mut frames).expect("steps");
    assert_eq!(frames.len(), 100);
}

#[test]
fn too_small_output_is_rejected() {
    let mut c = Cochlea::new(CochleaConfig::default()).expect("model");
    let mut frames = Frames::new(c.segments(), 10);
    let err = c.step_block(&[0.0; 11], &mut frames).unwrap_err();
    assert!(matches!(err, StepError::OutputTooSmall { needed: 11, capacity: 10, .. }), "{err:?}");
    let mut wrong = Frames::new(100, 20);
    assert!(c.step_block(&[0.0; 11], &mut wrong).is_err());
    assert_eq!(c.state().steps(), 0);
}

fn param_error(edit: impl Fn(&mut ActiveParams)) -> ParamError {
    let mut p = ActiveParams::default();
    edit(&mut p);
    match Cochlea::new(CochleaConfig { params: p, ..Default::default() }) {
        Err(ModelError::Param(e)) => e,
        other => panic!("expected a parameter error, got {other:?}"),
    }
}

#[test]
fn out_of_range_parameters_name_field_value_and_bound() {
    type Edit = Box<dyn Fn(&mut ActiveParams)>;
    let cases: Vec<(Edit, &str, &str)> = vec![
        (Box::new(|p| p.segments = 3), "segments", "8..=20000"),
        (Box::new(|p| p.dt_s = -1e-5), "dt_s", "1e-8..=1e-3 s"),
        (Box::new(|p| p.dt_s = f64::NAN), "dt_s", "1e-8..=1e-3 s"),
        (Box::new(|p| p.dt_s = 1e-300), "dt_s", "1e-8..=1e-3 s"),
        (Box::new(|p| p.met_resting_open_probability = 1.5), "met_resting_open_probability", "< 1"),
        (Box::new(|p| p.bm_mass_kg_per_m2.apex = -2.0), "bm_mass_kg_per_m2.apex", "> 0"),
        (Box::new(|p| p.ohc_stiffness_n_per_m.middle = 0.0), "ohc_stiffness_n_per_m.middle", "> 0"),
        (Box::new(|p| p.gain_scale = 5.0), "gain_scale", "<= 2"),
        (Box::new(|p| p.place_shift_m = 0.03), "place_shift_m", "length_m / 2"),
        (Box::new(|p| p.greenwood.length_m = 0.025), "greenwood.length_m", "length_m"),
    ];
    for (edit, field, bound) in cases {
        let e = param_error(edit);
        let ParamError::OutOfRange(o) = &e else { panic!("expected OutOfRange, got {e}") };
        assert_eq!(o.field, field);
        let text = e.to_string();
        assert!(text.contains(field) && text.contains(bound), "{text}");
    }
}

/// A state that grows without bound is a typed error, never garbage or a panic: tripling the
/// MET velocity sensitivity makes the linear model unstable (eigenvalues with positive real
/// part near 16 kHz).
#[test]
fn unstable_parameters_give_a_divergence_error() {
    let mut p = ActiveParams::default();
    let av = &mut p.met_velocity_a_s_per_m;
    (av.base, av.middle, av.apex) = (3.0 * av.base, 3.0 * av.middle, 3.0 * av.apex);
    let cfg = CochleaConfig { params: p, met: corti_model::active::Met::Linear, ..Default::default() };
    let c = Cochlea::new(cfg.clone()).expect("valid, if unstable");
    let (s, _) = c.stability().expect("eigenvalues");
    assert!(!s.is_stable(), "doubled gain should be unstable: {s:?}");
    let mut c = Cochlea::new(cfg).expect("model");
    let input = Stimulus::click(60.0, 0.0).render(Default::default(), 1e-5, 2000).expect("render");
    let mut frames = Frames::new(c.segments(), 2000);
    let mut diverged = false;
    for _ in 0..500 {
        match c.step_block(&input, &mut frames) {
            Ok(()) => {}
            Err(StepError::Diverged { step }) => {
                assert!(step < 2000);
                diverged = true;
                break;
            }
            Err(e) => panic!("{e}"),
        }
    }
    assert!(diverged, "an unstable model must report divergence");
    assert_eq!(c.state().steps(), 0, "the model resets itself after divergence");
}
