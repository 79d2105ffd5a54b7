//! The fast integrator against the reference, and the input quantities against each other.

use super::common::{config, db, run, DURATION_S, WINDOW_S};
use corti_model::active::{Cochlea, CochleaConfig, Integrator, Met, StapesInput};
use corti_model::analysis::tone_response;
use corti_model::stimulus::Stimulus;

/// Trapezoidal/IMEX against RK4: peak place within 0.05 mm, peak amplitude within 0.5 dB, at
/// 1 and 3 kHz, 0 and 60 dB.
#[test]
fn trapezoidal_agrees_with_rk4() {
    for f in [1000.0, 3000.0] {
        for level in [0.0, 60.0] {
            let t = run(config(Met::Boltzmann, Integrator::Trapezoidal), f, level).peak.expect("peak");
            let r = run(config(Met::Boltzmann, Integrator::Rk4), f, level).peak.expect("peak");
            assert!(
                (t.place_m - r.place_m).abs() < 0.05e-3,
                "{f} Hz {level} dB: place {:.4} vs {:.4} mm",
                t.place_m * 1e3,
                r.place_m * 1e3
            );
            let d = db(t.value / r.value).abs();
            assert!(d < 0.5, "{f} Hz {level} dB: amplitude differs by {d:.3} dB");
        }
    }
}

/// Driving with stapes displacement or velocity gives the acceleration-driven profile (the
/// backward differences are accurate to (ω dt)² / 12).
#[test]
fn input_quantities_agree() {
    let f = 1000.0;
    let reference = run(config(Met::Boltzmann, Integrator::Trapezoidal), f, 40.0);
    let peak = reference.peak.expect("peak").value;
    for input in [StapesInput::Velocity, StapesInput::Displacement] {
        let cfg = CochleaConfig { input, ..config(Met::Boltzmann, Integrator::Trapezoidal) };
        let mut c = Cochlea::new(cfg).expect("model");
        let r = tone_response(&mut c, &Stimulus::tone(f, 40.0, DURATION_S), f, DURATION_S, WINDOW_S).expect("run");
        for (a, b) in r.rl_displacement_m.iter().zip(&reference.rl_displacement_m) {
            assert!((a - b).abs() < 2e-3 * peak, "{input:?}");
        }
    }
}
