//! Click-evoked otoacoustic emissions: what the physics says without reference to the code's
//! own earlier output. The model's only nonlinearity is the MET, so with it linear the
//! derived (nonlinear-mode) response is at the numerical floor; the derived mean cancels the
//! click itself; the click is the level asked for in the ear canal; a saturating MET makes the
//! emission grow compressively at high levels; the travelling wave sends low frequencies back
//! later.

use corti_model::active::{CochleaConfig, Integrator, Met, Stapes};
use corti_model::oae::teoae::{measure, ClickMode, TeoaeParams};

/// The RK4 integrator: its emissions are converged at 10 µs (the trapezoidal rule's bands
/// at 2–4 kHz are not, for a click's broad spectrum; the overall levels agree within 2 dB).
fn ear(met: Met) -> CochleaConfig {
    let mut c = CochleaConfig { met, integrator: Integrator::Rk4, ..Default::default() };
    c.params.stapes = Stapes::TwoPort;
    c
}

/// `20 log10` of the peak-to-peak of `x[..n]` over that of `y[..n]`.
fn pp_ratio_db(x: &[f64], y: &[f64], n: usize) -> f64 {
    let pp = |v: &[f64]| {
        let (lo, hi) = v[..n].iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &s| (l.min(s), h.max(s)));
        hi - lo
    };
    20.0 * (pp(x) / pp(y)).log10()
}

/// With the MET off or linear, the nonlinear mode's response is at the numerical floor: over
/// 100 dB below the nonlinear model's, which is periodic (its noise, the difference of the
/// buffers A and B, over 60 dB below it).
#[test]
fn there_is_no_click_evoked_emission_without_the_met_nonlinearity() {
    let p = TeoaeParams::default();
    let nl = measure(&ear(Met::Boltzmann), &p).unwrap();
    assert!(nl.response_db_spl_rms - nl.noise_db_spl_rms > 60.0, "{nl:?}");
    for met in [Met::Off, Met::Linear] {
        let t = measure(&ear(met), &p).unwrap();
        assert!(
            t.response_db_spl_rms < nl.response_db_spl_rms - 100.0,
            "{met:?}: {} against {}",
            t.response_db_spl_rms,
            nl.response_db_spl_rms
        );
    }
}

/// The click in the ear canal: in the linear mode the mean of the four frames is one click,
/// whose peak-to-peak pressure (within the first 2.5 ms) is that of a tone of the asked rms
/// level, 2√2 · 20 µPa · 10^(L/20), within 0.1 dB, with the nonlinear MET (the calibration
/// uses the linearised model) at 60 and 80 dB peSPL. In the nonlinear mode the click cancels:
/// the same part of the mean is over 40 dB below it.
#[test]
fn the_click_is_calibrated_and_cancels_in_the_derived_response() {
    for level in [60.0, 80.0] {
        let c = ear(Met::Boltzmann);
        let lin =
            measure(&c, &TeoaeParams { level_db_pespl: level, mode: ClickMode::Linear, ..Default::default() }).unwrap();
        let n = (2.5e-3 / lin.dt_s).round() as usize;
        let (lo, hi) =
            lin.response_pa[..n].iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &s| (l.min(s), h.max(s)));
        let want = 2.0 * std::f64::consts::SQRT_2 * 20e-6 * 10f64.powf(level / 20.0);
        let err_db = 20.0 * ((hi - lo) / want).log10();
        assert!(err_db.abs() < 0.1, "{level} dB peSPL: the click's p-p is {err_db:+.3} dB off");
        let nl = measure(&c, &TeoaeParams { level_db_pespl: level, ..Default::default() }).unwrap();
        let cancelled = pp_ratio_db(&nl.response_pa, &lin.response_pa, n);
        assert!(cancelled < -40.0, "{level} dB peSPL: the derived mean keeps the click at {cancelled:.1} dB");
    }
}

/// The emission saturates with the MET: from 70 to 90 dB peSPL the derived response grows by
/// less than 0.6 dB/dB (human click-evoked emissions saturate at these levels too), and it
/// does grow (more than 0 dB/dB).
#[test]
fn the_emission_grows_compressively_at_high_levels() {
    let c = ear(Met::Boltzmann);
    let at = |level: f64| measure(&c, &TeoaeParams { level_db_pespl: level, ..Default::default() }).unwrap();
    let (lo, hi) = (at(70.0), at(90.0));
    let slope = (hi.response_db_spl_rms - lo.response_db_spl_rms) / 20.0;
    assert!(
        slope > 0.0 && slope < 0.6,
        "slope {slope:.2} dB/dB ({} → {} dB)",
        lo.response_db_spl_rms,
        hi.response_db_spl_rms
    );
}

/// A travelling-wave cochlea sends the low frequencies back later: at 80 and 90 dB peSPL the
/// 1 kHz band's latency exceeds the 4 kHz band's by over 2 ms (human ears: about 10 against
/// 4–5 ms).
#[test]
fn the_low_frequencies_come_back_later() {
    let c = ear(Met::Boltzmann);
    for level in [80.0, 90.0] {
        let t = measure(&c, &TeoaeParams { level_db_pespl: level, ..Default::default() }).unwrap();
        let (low, high) = (t.bands[0].latency_s, t.bands[4].latency_s);
        assert!(low > high + 2e-3, "{level} dB peSPL: 1 kHz {:.1} ms, 4 kHz {:.1} ms", low * 1e3, high * 1e3);
    }
}

/// Bad parameters and the flat middle ear are refused, naming the field.
#[test]
fn teoaes_need_the_two_port_and_sane_parameters() {
    let flat = CochleaConfig::default();
    assert!(measure(&flat, &TeoaeParams::default()).unwrap_err().to_string().contains("two_port"));
    let e = measure(&ear(Met::Boltzmann), &TeoaeParams { frame_s: 1.0, ..Default::default() }).unwrap_err();
    assert!(e.to_string().contains("frame_s"), "{e}");
}
