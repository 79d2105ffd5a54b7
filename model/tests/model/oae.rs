//! Distortion-product otoacoustic emissions: what the physics says without reference to the
//! code's own earlier output. The only nonlinearity of the model is the MET, so without it
//! there is no distortion product; the primaries are calibrated in the ear canal; a held
//! two-tone response of the default ear is steady; both integrators agree.

use corti_model::active::{CochleaConfig, Integrator, Met, Stapes, TwoPort};
use corti_model::oae::{measure, primaries, scissors_l1_db_spl, DpoaeParams};

fn ear(met: Met, integrator: Integrator) -> CochleaConfig {
    let mut c = CochleaConfig { met, integrator, ..Default::default() };
    c.params.stapes = Stapes::TwoPort;
    c
}

/// With the MET off (passive) or linearised, 2f1−f2 is at the numerical floor: over 100 dB
/// below the nonlinear model's, which is present (over 40 dB above its floor) and steady.
#[test]
fn there_is_no_distortion_product_without_the_met_nonlinearity() {
    let p = DpoaeParams::default();
    let nl = measure(&ear(Met::Boltzmann, Integrator::Trapezoidal), &p).unwrap();
    assert!(nl.present && nl.steady && nl.snr_db > 40.0, "{nl:?}");
    for met in [Met::Off, Met::Linear] {
        let d = measure(&ear(met, Integrator::Trapezoidal), &p).unwrap();
        assert!(d.ldp_db_spl < nl.ldp_db_spl - 100.0, "{met:?}: {} vs {}", d.ldp_db_spl, nl.ldp_db_spl);
        // The primaries are there, linear or not.
        assert!((d.l1_measured_db_spl - p.l1_db_spl).abs() < 0.1, "{met:?}: {d:?}");
    }
}

/// The primaries as measured in the ear canal are the levels asked for, within 0.1 dB (the
/// calibration uses the linearised model; the nonlinear cochlea changes its input impedance
/// a little), across f2 = 1–6 kHz and both oval windows.
#[test]
fn the_primaries_are_calibrated_in_the_ear_canal() {
    for tp in [TwoPort::default(), TwoPort::talmadge(None)] {
        let mut c = ear(Met::Boltzmann, Integrator::Trapezoidal);
        c.params.two_port = tp;
        for f2 in [1000.0, 2500.0, 6000.0] {
            let l2 = 40.0;
            let p = DpoaeParams { f2_hz: f2, l1_db_spl: scissors_l1_db_spl(l2), l2_db_spl: l2, ..Default::default() };
            let d = measure(&c, &p).unwrap();
            assert!((d.l1_measured_db_spl - p.l1_db_spl).abs() < 0.1, "{f2} Hz: L1 {}", d.l1_measured_db_spl);
            assert!((d.l2_measured_db_spl - p.l2_db_spl).abs() < 0.1, "{f2} Hz: L2 {}", d.l2_measured_db_spl);
        }
    }
}

/// The grid: primaries and every DP on a bin, the lattice at least two bins so that the
/// noise floor has bins off it; f2 = 1000 (whose f1 = 820 has gcd 20 Hz) included.
#[test]
fn the_primaries_sit_on_the_analysis_grid() {
    for (f2, ratio) in [(1000.0, 1.22), (1189.2, 1.22), (2000.0, 1.22), (5656.9, 1.3)] {
        let p = DpoaeParams { f2_hz: f2, ratio, ..Default::default() };
        let (f1, f2g) = primaries(&p);
        let df = 1.0 / p.window_s;
        for f in [f1, f2g, 2.0 * f1 - f2g] {
            assert!((f / df - (f / df).round()).abs() < 1e-9, "{f} Hz off the grid");
        }
        assert!((f2g - f2).abs() <= df + 1e-9 && (f2g / f1 - ratio).abs() < 0.02, "{f1} {f2g}");
        let d = measure(&ear(Met::Boltzmann, Integrator::Trapezoidal), &p).unwrap();
        assert!(d.lattice_hz >= 2.0 * d.df_hz && d.noise_floor_db_spl.is_finite(), "{d:?}");
    }
}

/// Both integrators converge to the same emission: RK4 at 10 µs is converged (within 0.1 dB
/// of RK4 at 5 µs), and the trapezoidal (IMEX) rule's error is second order, shrinking at
/// least 3× when the step halves; at 10 µs it is within 3.5 dB at 65/55 (measured: 1.2 dB at
/// f2 = 1.5 kHz, 2.8 dB at 4 kHz: why `corti dpoae` uses RK4).
#[test]
fn both_integrators_converge_to_the_same_emission() {
    let at = |integrator, dt_s: f64, f2_hz: f64| {
        let mut c = ear(Met::Boltzmann, integrator);
        c.params.dt_s = dt_s;
        measure(&c, &DpoaeParams { f2_hz, ..Default::default() }).unwrap().ldp_db_spl
    };
    for f2 in [1500.0, 4000.0] {
        let rk4 = at(Integrator::Rk4, 1e-5, f2);
        let rk4_half = at(Integrator::Rk4, 5e-6, f2);
        assert!((rk4 - rk4_half).abs() < 0.1, "{f2} Hz: RK4 {rk4} vs {rk4_half}");
        let e1 = (at(Integrator::Trapezoidal, 1e-5, f2) - rk4_half).abs();
        let e2 = (at(Integrator::Trapezoidal, 5e-6, f2) - rk4_half).abs();
        assert!(e1 < 3.5, "{f2} Hz: trapezoidal off by {e1} dB");
        assert!(e2 < e1 / 3.0 || e2 < 0.05, "{f2} Hz: trapezoidal error {e1} -> {e2} dB");
    }
}

/// A model without the reverse path is refused, naming what it needs.
#[test]
fn emissions_need_the_two_port() {
    let c = CochleaConfig::default();
    let e = measure(&c, &DpoaeParams::default()).unwrap_err().to_string();
    assert!(e.contains("two_port"), "{e}");
    let bad = DpoaeParams { ratio: 2.5, ..Default::default() };
    let e = measure(&ear(Met::Boltzmann, Integrator::Trapezoidal), &bad).unwrap_err().to_string();
    assert!(e.contains("ratio") && e.contains("1.6"), "{e}");
}

/// Below the level where f2 starts to compress its own place, 2f1−f2 grows as f2 does: at
/// fixed L1 = 65 dB, 1 dB/dB (within 0.05) for L2 from −10 to 30 dB (the growth of human
/// DPOAEs near threshold; a DP linear in the weaker primary). And there 2f1−f2 is the largest
/// lower-sideband DP, over 10 dB above 3f1−2f2 and 4f1−3f2.
#[test]
fn near_threshold_the_emission_grows_one_db_per_db_and_2f1_f2_leads() {
    let c = ear(Met::Boltzmann, Integrator::Rk4);
    for f2 in [1000.0, 2000.0, 4000.0] {
        let at = |l2: f64| measure(&c, &DpoaeParams { f2_hz: f2, l2_db_spl: l2, ..Default::default() }).unwrap();
        let (lo, hi) = (at(-10.0), at(30.0));
        let slope = (hi.ldp_db_spl - lo.ldp_db_spl) / 40.0;
        assert!((slope - 1.0).abs() < 0.05, "{f2} Hz: {slope:.3} dB/dB");
        for d in [&lo, &hi] {
            for c in d.other_dp.iter().filter(|c| c.name == "3f1-2f2" || c.name == "4f1-3f2") {
                assert!(d.ldp_db_spl > c.level_db_spl + 10.0, "{f2} Hz L2 {}: {} vs {c:?}", d.l2_db_spl, d.ldp_db_spl);
            }
        }
    }
}

/// Every trapezoidal kernel steps the two-port alike: one thread or two (the segments split,
/// the stapes on the base half's thread), f64 or f32, the same DP within 0.05 dB.
#[test]
fn every_trapezoidal_kernel_gives_the_same_emission() {
    use corti_model::active::{Precision, Threads};
    let p = DpoaeParams { f2_hz: 3000.0, ..Default::default() };
    let base = measure(&ear(Met::Boltzmann, Integrator::Trapezoidal), &p).unwrap().ldp_db_spl;
    for (threads, precision) in [(Threads::Two, Precision::F64), (Threads::One, Precision::F32)] {
        let mut c = ear(Met::Boltzmann, Integrator::Trapezoidal);
        (c.threads, c.precision) = (threads, precision);
        let d = measure(&c, &p).unwrap().ldp_db_spl;
        assert!((d - base).abs() < 0.05, "{threads:?} {precision:?}: {d} vs {base}");
    }
}

/// Superposition: the nonlinear model is its linearisation driven by each segment's MET
/// remainder, so the ear-canal DP computed as `Σ_i G_i N_i` (each `G_i` from one transposed
/// frequency-domain solve, each `N_i` from the time-stepped model's frames) is the DP the
/// probe records, for 2f1−f2 and 3f1−2f2, linearised about rest or about the primaries'
/// working point, at a loud and a soft point: within 0.2 dB and 0.02 rad (RK4 at 10 µs is
/// converged to about 0.03 dB). With the MET linear there is no source at all.
#[test]
fn the_dp_sources_along_the_cochlea_add_up_to_the_emission() {
    use corti_model::oae::{source_profile, Linearisation};
    let c = ear(Met::Boltzmann, Integrator::Rk4);
    for (f2, l1, l2) in [(2000.0, 65.0, 55.0), (3000.0, 51.0, 30.0)] {
        let p = DpoaeParams { f2_hz: f2, l1_db_spl: l1, l2_db_spl: l2, ..Default::default() };
        for about in [Linearisation::Rest, Linearisation::WorkingPoint] {
            let prof = source_profile(&c, &p, &["2f1-f2", "3f1-2f2"], about).unwrap();
            for s in &prof {
                let db = 20.0 * (s.sum_pa.norm() / s.measured_pa.norm()).log10();
                let dphi = (s.sum_pa / s.measured_pa).arg();
                assert!(
                    db.abs() < 0.2 && dphi.abs() < 0.02,
                    "{f2} Hz {l1}/{l2} {about:?} {}: {db:.3} dB, {dphi:.4} rad",
                    s.name
                );
                assert!(s.in_phase_pa >= s.sum_pa.norm() && s.place_m.len() == c.params.segments, "{s:?}");
                // At rest the slopes are 1; under the primaries the MET is compressed (< 1) at least somewhere.
                let min = s.met_slope.iter().copied().fold(f64::INFINITY, f64::min);
                match about {
                    Linearisation::Rest => assert!(s.met_slope.iter().all(|&x| x == 1.0)),
                    Linearisation::WorkingPoint => assert!(min < 0.99 && min > 0.0, "{min}"),
                }
            }
        }
    }
    let lin = source_profile(
        &ear(Met::Linear, Integrator::Rk4),
        &DpoaeParams::default(),
        &["2f1-f2"],
        Linearisation::WorkingPoint,
    )
    .unwrap();
    assert!(lin[0].share_pa.iter().all(|z| z.norm() == 0.0), "{:?}", lin[0].sum_pa);
    let e = source_profile(&c, &DpoaeParams::default(), &["5f1-4f2"], Linearisation::Rest).unwrap_err().to_string();
    assert!(e.contains("5f1-4f2") && e.contains("3f1-2f2"), "{e}");
}

/// Near threshold the emission comes from around the place of f2, as in real ears (the
/// distortion sources of the wave-interference picture lie where the primaries' waves overlap
/// near x2): at L2 = 10 dB (scissors, L1 = 43 dB), f2 = 1, 2 and 4 kHz, the shares of 2f1−f2
/// within 1 mm of x2 (Greenwood) sum to within 4 dB of the recorded DP, and those basal of it
/// sum to at least 4 dB less than they do.
#[test]
fn near_threshold_the_emission_comes_from_around_the_place_of_f2() {
    use corti_model::greenwood::Greenwood;
    use corti_model::oae::{c64, source_profile, Linearisation};
    let c = ear(Met::Boltzmann, Integrator::Rk4);
    for f2 in [1000.0, 2000.0, 4000.0] {
        let l2 = 10.0;
        let p = DpoaeParams { f2_hz: f2, l1_db_spl: scissors_l1_db_spl(l2), l2_db_spl: l2, ..Default::default() };
        let s = source_profile(&c, &p, &["2f1-f2"], Linearisation::WorkingPoint).unwrap().remove(0);
        let x2 = Greenwood::HUMAN.place_m(f2);
        let sum = |keep: &dyn Fn(f64) -> bool| -> f64 {
            let z: c64 = s.place_m.iter().zip(&s.share_pa).filter(|(x, _)| keep(**x)).map(|(_, z)| *z).sum();
            20.0 * z.norm().log10()
        };
        let near = sum(&|x| (x - x2).abs() <= 1e-3);
        let basal = sum(&|x| x < x2 - 1e-3);
        let recorded = 20.0 * s.measured_pa.norm().log10();
        assert!((near - recorded).abs() < 4.0, "{f2} Hz: near x2 {near:.1} dB, recorded {recorded:.1} dB");
        assert!(basal < near - 4.0, "{f2} Hz: basal {basal:.1} dB, near x2 {near:.1} dB");
    }
}
