//! What the model must show, 5: the steady-state linear profile matches the model's own
//! frequency-domain solve; and that solve matches a dense solve of the assembled state matrix.

use super::common::{config, liu_neely, run};
use corti_model::active::{Cochlea, CochleaConfig, Integrator, Met, Stapes};
use corti_model::stimulus::db_spl_to_stapes_velocity;
use faer::prelude::*;
use faer::{c64, Mat};

fn max_abs(v: impl Iterator<Item = f64>) -> f64 {
    v.fold(0.0, f64::max)
}

/// Time domain against `(jω I - A)⁻¹ b`: with the reference RK4 the complex profile (amplitude
/// and phase) within 1 % of the peak; with the trapezoidal rule, whose error is mostly a phase
/// lag that accumulates along the travelling wave, the amplitude profile within 1 % of the
/// peak at 1 kHz (the spec's criterion; the fast integrator's error grows as (ω dt)², see
/// `integrators::trapezoidal_agrees_with_rk4` for 3 kHz).
#[test]
fn time_domain_matches_frequency_domain() {
    for f in [1000.0, 2000.0, 3000.0] {
        let c = Cochlea::new(config(Met::Linear, Integrator::Rk4)).expect("model");
        let v = db_spl_to_stapes_velocity(0.0);
        let omega = 2.0 * std::f64::consts::PI * f;
        // a(t) = V ω cos(ωt) = Re(V ω e^{jωt}) on the plateau of the tone.
        let fd = c.frequency_response(f, c64::new(v * omega, 0.0)).expect("solve");
        let peak = max_abs(fd.rl_displacement_m.iter().map(|z| z.norm()));
        let rk4 = run(config(Met::Linear, Integrator::Rk4), f, 0.0);
        let err = max_abs(
            rk4.rl_phasor_m.iter().zip(&fd.rl_displacement_m).map(|(&(re, im), z)| (c64::new(re, im) - z).norm()),
        );
        assert!(err < 0.01 * peak, "{f} Hz RK4: max phasor error {:.3} % of peak", 100.0 * err / peak);
        if f == 1000.0 {
            let trap = run(config(Met::Linear, Integrator::Trapezoidal), f, 0.0);
            let err =
                max_abs(trap.rl_displacement_m.iter().zip(&fd.rl_displacement_m).map(|(a, z)| (a - z.norm()).abs()));
            assert!(err < 0.01 * peak, "{f} Hz trapezoidal: max amplitude error {:.3} % of peak", 100.0 * err / peak);
        }
    }
}

/// The segment-by-segment frequency solve equals a dense LU solve of `(jω I - A) x = b u`
/// with the assembled state matrix (which also checks that assembly): 3500 × 3500 with a
/// rigid stapes (`u` the stapes acceleration), 3501 × 3501 with the middle-ear load (`u` the
/// input velocity, `1 / (jω)` per unit input acceleration), with and without the viscous
/// resistances of the perilymph and the helicotrema.
#[test]
fn segment_solve_matches_dense_state_space_solve() {
    for stapes in [Stapes::Rigid, Stapes::MiddleEar] {
        let mut cfg = config(Met::Linear, Integrator::Trapezoidal);
        cfg.params.stapes = stapes;
        if stapes == Stapes::Rigid {
            // With a rigid stapes the viscous terms hold the input's integral, which the
            // state space's input column cannot carry: compare the inviscid model.
            cfg = liu_neely(cfg);
        }
        let c = Cochlea::new(cfg).expect("model");
        let (a, b) = c.state_space().expect("state space");
        let f = 1500.0;
        let jw = c64::new(0.0, 2.0 * std::f64::consts::PI * f);
        let order = a.nrows();
        assert_eq!(order, 3500 + usize::from(stapes == Stapes::MiddleEar));
        let m = Mat::<c64>::from_fn(order, order, |i, j| {
            let d = if i == j { jw } else { c64::new(0.0, 0.0) };
            d - c64::new(a[(i, j)], 0.0)
        });
        let u = if stapes == Stapes::Rigid { c64::new(1.0, 0.0) } else { c64::new(1.0, 0.0) / jw };
        let rhs = Mat::<c64>::from_fn(order, 1, |i, _| c64::new(b[i], 0.0) * u);
        let x = m.partial_piv_lu().solve(&rhs);
        let fd = c.frequency_response(f, c64::new(1.0, 0.0)).expect("solve");
        let peak = max_abs(fd.rl_displacement_m.iter().map(|z| z.norm()));
        for (i, z) in fd.rl_displacement_m.iter().enumerate() {
            assert!((x[(5 * i, 0)] - z).norm() < 1e-8 * peak, "{stapes:?}: segment {i}");
        }
    }
}

/// The cochlear input impedance (base pressure per stapes volume velocity, rigidly driven):
/// about 2e10 Pa·s/m³ and nearly resistive above 500 Hz in human temporal bones (Aibara et
/// al. 2001, Hear. Res. 152:100, as recalled; the middle-ear spec's independent check). The
/// model: 1.9e10 at 1 kHz, within a factor 1.5 of 2e10 and within 30° of real from 500 Hz to
/// 8 kHz, active and passive; and the default middle-ear resistance is matched to it (within
/// 10 % at 1 kHz), so that the stapes absorbs what comes back from the cochlea.
#[test]
fn the_cochlear_input_impedance_is_the_human_one() {
    use corti_model::active::linear::input_impedance;
    for met in [Met::Boltzmann, Met::Off] {
        let config = CochleaConfig { met, ..Default::default() };
        for f in [500.0, 1000.0, 2000.0, 4000.0, 8000.0] {
            let z = input_impedance(&config, f).unwrap();
            let (m, phase) = (z.norm(), z.arg().to_degrees());
            assert!((2e10 / 1.5..=2e10 * 1.5).contains(&m), "{met:?}, {f} Hz: |Z_c| = {m:.3e} Pa·s/m³");
            assert!(phase.abs() < 30.0, "{met:?}, {f} Hz: phase {phase:.1}°");
        }
        let at_1k = input_impedance(&config, 1000.0).unwrap().norm();
        assert!((1.5e10..=2.5e10).contains(&at_1k), "{met:?}: |Z_c(1 kHz)| = {at_1k:.3e}");
        let r_me = config.params.middle_ear_resistance_pa_s_per_m3;
        assert!((at_1k / r_me - 1.0).abs() < 0.1, "{met:?}: |Z_c| {at_1k:.3e} vs R_me {r_me:.3e}");
    }
    assert!(input_impedance(&CochleaConfig::default(), -1.0).is_err());
}
