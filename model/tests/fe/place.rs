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

/// Other BM and fluid parameters move the map; the stiffness refits bring it back: the spec's
/// power-law procedure to 0.5 mm, the smooth table calibration to 0.2 mm.
#[test]
fn calibration_puts_other_parameter_sets_on_greenwood() {
    use corti_model::fe::reduce;
    let p0 = FeParams { loss_factor: 0.1, bm_mass_kg_per_m2: 0.1, chamber_height_m: 0.8e-3, ..FeParams::default() };
    let check = [150.0, 200.0, 500.0, 1000.0, 2000.0, 3000.0, 5000.0, 8000.0];
    let worst = |p: &FeParams| {
        sweep(&model(p.clone(), MESH_40K), &check)
            .iter()
            .map(|r| (r.peak_place_m - r.greenwood_place_m).abs())
            .fold(0.0, f64::max)
    };
    let before = worst(&p0);
    assert!(before > 0.8e-3, "the uncalibrated set is already on the map ({before})");
    let five = [200.0, 500.0, 1000.0, 2000.0, 5000.0];
    let power = reduce::calibrate_power_law(&p0, MESH_40K, &five, 3, 2).unwrap();
    assert!(worst(&power) <= 0.5e-3, "power law: {}", worst(&power));
    let sweep_hz = reduce::log_sweep(100.0, 10_000.0, 20);
    let table = reduce::calibrate_stiffness_table(&p0, MESH_40K, &sweep_hz, 3, 141, 2).unwrap();
    assert!(worst(&table) <= 0.2e-3, "table: {}", worst(&table));
    assert!(reduce::calibrate_stiffness_table(&p0, MESH_40K, &[1000.0], 1, 141, 1).is_err());
}
