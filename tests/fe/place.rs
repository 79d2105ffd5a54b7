//! The place map against Greenwood's: the peak of |W| within 0.5 mm of `x_GW(f)` at the five
//! reference frequencies, between them and beyond them, strictly monotone in frequency.

use corti_model::fe::FeParams;

use super::common::{model, sweep, MESH_40K};

#[test]
fn peaks_follow_greenwood_within_half_a_millimetre() {
    let m = model(FeParams::default(), MESH_40K);
    let freqs = [100.0, 150.0, 200.0, 300.0, 500.0, 700.0, 1000.0, 1500.0, 2000.0, 3000.0, 5000.0, 7000.0, 10_000.0];
    let rs = sweep(&m, &freqs);
    let gw = FeParams::default().greenwood;
    for r in &rs {
        let truth = gw.place_m(r.frequency_hz);
        assert!((r.greenwood_place_m - truth).abs() < 1e-12);
        let err = r.peak_place_m - truth;
        assert!(
            err.abs() <= 0.5e-3,
            "{} Hz: peak {:.3} mm, Greenwood {:.3} mm",
            r.frequency_hz,
            r.peak_place_m * 1e3,
            truth * 1e3
        );
        assert!(r.solve.relative_residual <= 1e-9, "{} Hz: residual {:e}", r.frequency_hz, r.solve.relative_residual);
        assert!(r.peak_width_m > 1e-3 && r.peak_width_m < 8e-3, "{} Hz: width {}", r.frequency_hz, r.peak_width_m);
    }
    for pair in rs.windows(2) {
        assert!(pair[1].peak_place_m < pair[0].peak_place_m, "not monotone at {} Hz", pair[1].frequency_hz);
    }
}
