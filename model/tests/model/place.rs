//! What the model must show, 1 and 2: the place map and active vs passive.

use super::common::{active, config, db, liu_neely, run};
use corti_model::active::{Integrator, Met};
use corti_model::greenwood::Greenwood;

/// At 0 dB SPL the peak of |xi_r| lies within 0.5 mm of Greenwood's place from 250 Hz to
/// 5.7 kHz (half-octave steps). Not yet at 8–12 kHz, where it is 0.54–0.55 mm apical
/// (README, "Limits").
#[test]
fn low_level_peak_follows_greenwood() {
    let gw = Greenwood::HUMAN;
    for f in [250.0, 350.0, 500.0, 707.0, 1000.0, 1414.0, 2000.0, 2828.0, 4000.0, 5657.0] {
        let r = active(f, 0.0);
        let peak = r.peak.expect("a peak");
        let err = peak.place_m - gw.place_m(f);
        assert!(
            err.abs() < 0.5e-3,
            "{f} Hz: peak {:.3} mm, Greenwood {:.3} mm",
            peak.place_m * 1e3,
            gw.place_m(f) * 1e3
        );
    }
}

/// The reference place of the 1 kHz peak (20.80 mm) and of the passive peak (17.70 mm), of
/// Liu & Neely's model (rigid stapes, inviscid fluid), on which the spec measured them. The
/// default's active peak is the same; its passive peak lies 0.2 mm more basal (the viscous
/// loss), still 2–4 mm basal of the active one (`active_gain_and_passive_shift`).
#[test]
fn one_kilohertz_reference_places() {
    let a = run(liu_neely(config(Met::Boltzmann, Integrator::Trapezoidal)), 1000.0, 0.0).peak.expect("peak");
    let p = run(liu_neely(config(Met::Off, Integrator::Trapezoidal)), 1000.0, 0.0).peak.expect("peak");
    let d = active(1000.0, 0.0).peak.expect("peak");
    assert!((d.place_m - 20.80e-3).abs() < 0.1e-3, "default active peak {:.3} mm", d.place_m * 1e3);
    assert!((a.place_m - 20.80e-3).abs() < 0.1e-3, "active peak {:.3} mm", a.place_m * 1e3);
    assert!((p.place_m - 17.70e-3).abs() < 0.1e-3, "passive peak {:.3} mm", p.place_m * 1e3);
}

/// Gain (active peak over passive peak) >= 30 dB at 1–3 kHz, rising with frequency from
/// 500 Hz, 45.2 dB at 1 kHz; the passive peak 2–4 mm basal of the active one.
#[test]
fn active_gain_and_passive_shift() {
    let mut last_gain = f64::NEG_INFINITY;
    for f in [500.0, 1000.0, 2000.0, 3000.0] {
        let a = active(f, 0.0).peak.expect("peak");
        let p = run(config(Met::Off, Integrator::Trapezoidal), f, 0.0).peak.expect("peak");
        let gain = db(a.value / p.value);
        let shift = a.place_m - p.place_m;
        if f >= 1000.0 {
            assert!(gain >= 30.0, "{f} Hz: gain {gain:.1} dB");
        }
        assert!(gain > last_gain, "{f} Hz: gain {gain:.1} dB does not rise (previous {last_gain:.1} dB)");
        assert!((2e-3..=4e-3).contains(&shift), "{f} Hz: passive peak {:.2} mm basal of active", shift * 1e3);
        if f == 1000.0 {
            assert!((gain - 45.2).abs() < 1.0, "1 kHz gain {gain:.2} dB, reference 45.2 dB");
        }
        last_gain = gain;
    }
}

/// At very low levels the Boltzmann MET is its own linearisation (at -40 dB the Boltzmann
/// argument at the peak is ~0.004, so the cubic term is ~1e-6 of the linear one; at 0 dB it is
/// already ~0.4 and the growth is compressive).
#[test]
fn boltzmann_is_linear_at_low_level() {
    let b = run(config(Met::Boltzmann, Integrator::Trapezoidal), 1000.0, -40.0);
    let l = run(config(Met::Linear, Integrator::Trapezoidal), 1000.0, -40.0);
    let peak = l.rl_displacement_m.iter().cloned().fold(0.0, f64::max);
    for (x, y) in b.rl_displacement_m.iter().zip(&l.rl_displacement_m) {
        assert!((x - y).abs() < 1e-4 * peak);
    }
}
