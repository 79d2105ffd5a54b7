//! What the model must show, 3: compression of the nonlinear MET at 1 kHz.

use super::common::{active, config, db, run};
use corti_model::active::{Integrator, Met};

#[test]
fn compression_at_one_kilohertz() {
    let low = active(1000.0, 0.0);
    let low_peak = low.peak.expect("peak");
    let i = low_peak.index;
    let levels: Vec<f64> = (0..=10).map(|k| 10.0 * k as f64).collect();
    let runs: Vec<_> = levels.iter().map(|&l| active(1000.0, l)).collect();
    let at_segment: Vec<f64> = runs.iter().map(|r| db(r.rl_displacement_m[i])).collect();
    let slope = |a: usize, b: usize| (at_segment[b] - at_segment[a]) / (levels[b] - levels[a]);
    let mid = slope(4, 8);
    assert!((0.2..=0.45).contains(&mid), "growth 40–80 dB: {mid:.3} dB/dB");
    let below = slope(0, 1);
    assert!(below >= 0.8, "growth 0–10 dB: {below:.3} dB/dB");
    let above = slope(9, 10);
    assert!(above >= 0.8, "growth 90–100 dB: {above:.3} dB/dB");
    // The peak moves basally 1.2 ± 0.4 mm from 0 to 60 dB.
    let shift = low_peak.place_m - runs[6].peak.expect("peak").place_m;
    assert!((0.8e-3..=1.6e-3).contains(&shift), "basal shift 0→60 dB: {:.2} mm", shift * 1e3);
    // Gain below 3 dB at 90 dB.
    let passive = run(config(Met::Off, Integrator::Trapezoidal), 1000.0, 90.0).peak.expect("peak");
    let gain = db(runs[9].peak.expect("peak").value / passive.value);
    assert!(gain < 3.0, "gain at 90 dB: {gain:.2} dB");
}
