//! FE → 1-D: the near-field mass against the deep-chamber expansion, the exported set's 1-D
//! model against the FE places, its round trip and its rejection of bad files, and the active
//! model built from it.

use std::sync::OnceLock;

use corti_model::active::{fe_maps, ActiveParams, Cochlea, CochleaConfig, Met};
use corti_model::fe::reduce::{self, FeSegments, SegmentsError, SCHEMA};
use corti_model::fe::{FeModel, FeParams};
use corti_model::greenwood::Greenwood;
use corti_model::place::peak;
use faer::c64;

use super::common::{model, MESH_40K};

struct Fixture {
    model: FeModel,
    set: FeSegments,
    /// The set with the active model's calibration (`corti fe --export` writes this).
    calibrated: FeSegments,
}

/// One FE model and its 700-segment export, shared by the tests of this file.
fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let model = model(FeParams::default(), MESH_40K);
        let sweep = reduce::log_sweep(100.0, 16_000.0, 24);
        let set = reduce::export(&model, 700, &sweep, 2, "corti tests").unwrap();
        let calibrated = fe_maps::calibrate(&set, &ActiveParams::default()).unwrap();
        Fixture { model, set, calibrated }
    })
}

/// `2ρ coth(κH)/κ = 2ρ/(κ²H) + 2ρH/3 + O(κ²H³)`: the near-field mass of a chamber pair of
/// height H over the long-wave one is `2ρH/3` (0.6667 kg/m² for 1 mm).
#[test]
fn near_field_mass_is_two_thirds_rho_h() {
    let (m_nf, ell) = reduce::near_field_mass(&fixture().model).unwrap();
    let truth = 2.0 * 1000.0 * 1e-3 / 3.0;
    let nb = m_nf.len();
    for &i in &[nb / 4, nb / 2, 3 * nb / 4] {
        assert!((m_nf[i] / truth - 1.0).abs() < 0.01, "m_nf[{i}] = {}", m_nf[i]);
    }
    // The helicotrema's 1-D length is of the order of the gap (0.5 mm) and the height (1 mm).
    assert!(ell > 0.1e-3 && ell < 1.5e-3, "ℓ = {ell}");
}

#[test]
fn the_1d_model_of_the_export_lands_on_the_fe_peaks() {
    let f = fixture();
    f.set.validate().unwrap();
    let mut bare = f.set.clone();
    for s in &mut bare.segments {
        s.m_nf_kg_per_m2 = 0.0;
    }
    for hz in [200.0, 300.0, 500.0, 700.0, 1000.0, 2000.0, 3000.0, 5000.0, 8000.0] {
        let fe = f.model.solve(hz).unwrap().peak_place_m;
        let one = f.set.long_wave_peak_m(hz).unwrap();
        assert!((one - fe).abs() <= 0.5e-3, "{hz} Hz: 1-D {:.3} mm, FE {:.3} mm", one * 1e3, fe * 1e3);
        // Without the near-field mass the 1-D model peaks millimetres apical of the FE.
        let without = bare.long_wave_peak_m(hz).unwrap();
        assert!(without - fe > 1.5e-3, "{hz} Hz: without m_nf {:.3} mm", without * 1e3);
    }
}

#[test]
fn the_place_map_is_monotone_and_inverts_the_sweep() {
    let set = &fixture().set;
    assert!(set.segments.windows(2).all(|w| w[1].cf_hz < w[0].cf_hz));
    // The CF at each sweep frequency's FE peak place is that frequency.
    let x: Vec<f64> = set.segments.iter().map(|s| s.x_m).collect();
    let pr = &set.provenance;
    for (&f, &xp) in pr.sweep_hz.iter().zip(&pr.sweep_peak_place_m) {
        let k = x.partition_point(|&v| v < xp).clamp(1, x.len() - 1);
        let t = (xp - x[k - 1]) / (x[k] - x[k - 1]);
        let cf = (set.segments[k - 1].cf_hz.ln() * (1.0 - t) + set.segments[k].cf_hz.ln() * t).exp();
        assert!((cf / f - 1.0).abs() < 0.01, "{f} Hz at {xp}: CF {cf}");
    }
    for s in &set.segments {
        let r = s.eta * s.k_n_per_m3 / (2.0 * std::f64::consts::PI * s.cf_hz);
        assert!((s.r_pa_s_per_m / r - 1.0).abs() < 1e-12);
    }
}

#[test]
fn export_round_trips_and_bad_files_are_named() {
    let set = &fixture().set;
    let text = serde_json::to_string(set).unwrap();
    let back: FeSegments = serde_json::from_str(&text).unwrap();
    assert_eq!(&back, set);
    assert_eq!(back.schema, SCHEMA);
    let mut wrong = set.clone();
    wrong.schema = "corti.fe_segments/0".into();
    assert!(matches!(wrong.validate(), Err(SegmentsError::Schema { .. })));
    let mut bad = set.clone();
    bad.segments[12].k_n_per_m3 = f64::NAN;
    match bad.validate() {
        Err(SegmentsError::OutOfRange(o)) => assert_eq!(o.field, "segments[12].k_n_per_m3"),
        other => panic!("{other:?}"),
    }
    let mut short = set.clone();
    short.segments.pop();
    assert!(short.validate().unwrap_err().to_string().contains("dx_m"));
    assert!(serde_json::from_str::<FeSegments>(&text.replace("\"segments\"", "\"segmentz\"")).is_err());
}

/// The active model with the FE set: its BM takes the set's mechanics and the box's fluid, and
/// with the MET off (its own frequency-domain solve) its peaks land within 0.5 mm of the FE.
#[test]
fn the_active_model_loads_the_set_and_its_passive_places_follow_the_fe() {
    let f = fixture();
    let params = corti_model::active::ActiveParams::default().with_fe_segments(f.set.clone());
    let c = Cochlea::new(CochleaConfig { params, met: Met::Off, ..Default::default() }).unwrap();
    let table = c.segment_table();
    for (i, s) in f.set.segments.iter().enumerate() {
        assert_eq!(table.k[i], s.k_n_per_m3);
        assert_eq!(table.m[i], s.m_bm_kg_per_m2 + s.m_nf_kg_per_m2);
        assert_eq!(table.r[i], s.r_pa_s_per_m);
        assert!((table.x_m[i] - s.x_m).abs() < 1e-12);
    }
    let x: Vec<f64> = table.x_m.clone();
    for hz in [300.0, 500.0, 1000.0, 2000.0, 5000.0] {
        let r = c.frequency_response(hz, faer::c64::new(1.0, 0.0)).unwrap();
        let amp: Vec<f64> = r.bm_displacement_m.iter().map(|z| z.norm()).collect();
        let peak = peak(&x, &amp).expect("a peak").place_m;
        let fe = f.model.solve(hz).unwrap().peak_place_m;
        assert!((peak - fe).abs() <= 0.5e-3, "{hz} Hz: active passive {:.3} mm, FE {:.3} mm", peak * 1e3, fe * 1e3);
    }
    // A set that does not match the segment count is refused, naming the field.
    let mut p = corti_model::active::ActiveParams::default().with_fe_segments(f.set.clone());
    p.segments = 600;
    let e = Cochlea::new(CochleaConfig { params: p, ..Default::default() }).unwrap_err();
    assert!(e.to_string().contains("segments"), "{e}");
}

/// The calibrated partition is the BM's own (no near-field mass on it) and resonates at the
/// FE place map's frequency of the shifted place, `f(x) = CF_FE(x + s(x))`.
#[test]
fn the_calibrated_partition_is_the_bm_on_the_shifted_place_map() {
    let f = fixture();
    let cal = f.calibrated.active.clone().expect("calibrated");
    let c = calibrated_model(Met::Linear, 1.0);
    let t = c.segment_table();
    for (i, s) in f.set.segments.iter().enumerate() {
        assert_eq!(t.m[i], s.m_bm_kg_per_m2);
        let want = fe_maps::fe_cf_hz(&f.set, s.x_m + reduce::shift_at(&cal.resonance_shift, s.x_m));
        let got = (t.k[i] / t.m[i]).sqrt() / (2.0 * std::f64::consts::PI);
        assert!((got / want - 1.0).abs() < 1e-9, "segment {i}: {got} Hz, want {want} Hz");
    }
    // The shift is about the default model's own offset of resonance from place (2.1 mm).
    for k in &cal.resonance_shift {
        assert!((-3.5e-3..=-0.5e-3).contains(&k.shift_m), "{k:?}");
    }
}

/// Peak place (m) and peak `|xi_r|` (m) of the linearised model at `hz`.
fn linear_peak(c: &Cochlea, hz: f64) -> (f64, f64) {
    let r = c.frequency_response(hz, c64::new(1.0, 0.0)).unwrap();
    let amp: Vec<f64> = r.rl_displacement_m.iter().map(|z| z.norm()).collect();
    let p = peak(&c.segment_table().x_m, &amp).expect("a peak");
    (p.place_m, p.value)
}

fn calibrated_model(met: Met, gain_scale: f64) -> Cochlea {
    let mut params = ActiveParams::default().with_fe_segments(fixture().calibrated.clone());
    params.gain_scale = gain_scale;
    Cochlea::new(CochleaConfig { params, met, ..Default::default() }).unwrap()
}

/// The calibrated FE-derived model (deliverable 3 of the model-fidelity issue, linear part):
/// stable at gain 1 with every mode decaying by 80 dB within 150 ms (61.4 1/s), stable under
/// a uniform loss of OHC gain, at least 40 dB of active gain at 1 kHz (measured here, not
/// read from the file) and 30 dB from 500 Hz to 4 kHz, and active peaks within 0.5 mm of the
/// FE's own peaks (solved here) and of Greenwood's place from 250 Hz to 6 kHz.
#[test]
fn the_calibrated_active_model_is_stable_with_40_db_of_gain() {
    let f = fixture();
    let cal = f.calibrated.active.clone().expect("calibrated");
    assert_eq!(f.calibrated.segments, f.set.segments, "calibration must not touch the FE mechanics");
    for (g, slowest) in [(1.0, -61.4), (0.5, -5.0)] {
        let (s, _) = calibrated_model(Met::Linear, g).stability().unwrap();
        assert_eq!(s.unstable_modes, 0, "gain {g}: {s:?}");
        assert!(s.max_real_part_per_s < slowest, "gain {g}: {s:?}");
    }
    let (act, pas) = (calibrated_model(Met::Linear, 1.0), calibrated_model(Met::Off, 1.0));
    for hz in [500.0, 1000.0, 2000.0, 4000.0] {
        let gain = 20.0 * (linear_peak(&act, hz).1 / linear_peak(&pas, hz).1).log10();
        let floor = if hz == 1000.0 { 40.0 } else { 30.0 };
        assert!(gain >= floor, "{hz} Hz: gain {gain:.1} dB (calibrated {:.1} dB at 1 kHz)", cal.gain_1khz_db);
    }
    let gw = Greenwood::HUMAN;
    let mut bad = Vec::new();
    for hz in [250.0, 350.0, 500.0, 700.0, 1000.0, 1500.0, 2000.0, 3000.0, 4000.0, 5000.0, 6000.0] {
        let (x, _) = linear_peak(&act, hz);
        let fe = f.model.solve(hz).unwrap().peak_place_m;
        let g = gw.place_m(hz);
        eprintln!(
            "{hz} Hz: active {:.3} mm, FE {:+.3} mm, Greenwood {:+.3} mm",
            x * 1e3,
            (x - fe) * 1e3,
            (x - g) * 1e3
        );
        if (x - fe).abs() > 0.5e-3 || (x - g).abs() > 0.5e-3 {
            bad.push(format!("{hz} Hz: active {:.3} mm, FE {:.3} mm, Greenwood {:.3} mm", x * 1e3, fe * 1e3, g * 1e3));
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("; "));
}

/// `params/fe_human_700.json` is this mesh's calibrated export (regenerate it with
/// `corti fe --nx 500 --ny 40 --export params/fe_human_700.json`).
#[test]
fn the_repository_set_is_the_calibrated_export() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../params/fe_human_700.json");
    let file: FeSegments = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let fresh = &fixture().calibrated;
    // The FE solve's rounding depends on the instruction set faer dispatches to (AVX-512,
    // AVX2, scalar), so the file is the export to within rounding, not bit for bit: the
    // segments' values within 1e-9 relative (their x_m and dx_m exactly).
    assert_eq!(file.segments.len(), fresh.segments.len());
    let near = |x: f64, y: f64| (x - y).abs() <= 1e-9 * y.abs();
    let mut worst = 0.0_f64;
    for (s, t) in file.segments.iter().zip(&fresh.segments) {
        assert!(s.x_m == t.x_m && s.dx_m == t.dx_m, "{s:?} vs {t:?}");
        for (x, y) in [
            (s.cf_hz, t.cf_hz),
            (s.k_n_per_m3, t.k_n_per_m3),
            (s.m_bm_kg_per_m2, t.m_bm_kg_per_m2),
            (s.eta, t.eta),
            (s.r_pa_s_per_m, t.r_pa_s_per_m),
        ] {
            assert!(near(x, y), "{s:?} vs {t:?}");
            worst = worst.max((x - y).abs() / y.abs());
        }
        // The near-field mass is zero at the apex: relative to the segments' largest.
        assert!((s.m_nf_kg_per_m2 - t.m_nf_kg_per_m2).abs() <= 1e-9, "{s:?} vs {t:?}");
    }
    eprintln!("largest relative difference of a segment value: {worst:.1e}");
    let (a, b) = (file.active.expect("the file is calibrated"), fresh.active.clone().unwrap());
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-6 * y.abs().max(1.0);
    assert!(close(a.met_sensitivity_scale, b.met_sensitivity_scale), "{a:?} vs {b:?}");
    assert!(close(a.met_saturation_scale, b.met_saturation_scale), "{a:?} vs {b:?}");
    assert!(close(a.middle_ear_resistance_pa_s_per_m3, b.middle_ear_resistance_pa_s_per_m3), "{a:?} vs {b:?}");
    assert_eq!(a.resonance_shift.len(), b.resonance_shift.len());
    for (p, q) in a.resonance_shift.iter().zip(&b.resonance_shift) {
        assert!(close(p.place_m, q.place_m) && (p.shift_m - q.shift_m).abs() <= 1e-9, "{p:?} vs {q:?}");
    }
    assert_eq!(a.profile.len(), b.profile.len());
    for (p, q) in a.profile.iter().zip(&b.profile) {
        assert!(close(p.met_sensitivity_rel, q.met_sensitivity_rel), "{p:?} vs {q:?}");
    }
}
