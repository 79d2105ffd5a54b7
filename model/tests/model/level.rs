//! What the model must show, 3: compression of the nonlinear MET at 1 kHz.

use super::common::{active, config, db, run};
use corti_model::active::{ActiveParams, Integrator, Met};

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

/// The FE-derived model (the repository's calibrated set, `params/fe_human_700.json`):
/// compressive growth of 0.2–0.45 dB/dB from 40 to 80 dB SPL at the 0 dB peak, nearly linear
/// growth from 0 to 10 dB, and a basal shift of the peak of no more than 1.2 mm up to 40 dB.
#[test]
fn fe_derived_compression_at_one_kilohertz() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../params/fe_human_700.json");
    let set = serde_json::from_str(&std::fs::read_to_string(path).expect("the FE set")).expect("a valid set");
    let mut c = config(Met::Boltzmann, Integrator::Trapezoidal);
    c.params = ActiveParams::default().with_fe_segments(set);
    let levels = [0.0, 10.0, 40.0, 80.0];
    let runs: Vec<_> = levels.iter().map(|&l| run(c.clone(), 1000.0, l)).collect();
    let low = runs[0].peak.expect("peak");
    let at: Vec<f64> = runs.iter().map(|r| db(r.rl_displacement_m[low.index])).collect();
    let below = (at[1] - at[0]) / 10.0;
    let mid = (at[3] - at[2]) / 40.0;
    eprintln!("FE-derived, 1 kHz: {below:.3} dB/dB at 0–10 dB, {mid:.3} dB/dB at 40–80 dB");
    assert!((0.2..=0.45).contains(&mid), "growth 40–80 dB: {mid:.3} dB/dB");
    assert!(below >= 0.8, "growth 0–10 dB: {below:.3} dB/dB");
    let shift = low.place_m - runs[2].peak.expect("peak").place_m;
    assert!(shift <= 1.2e-3, "basal shift 0→40 dB: {:.2} mm", shift * 1e3);
}
