//! Hearing loss from an audiogram: the model's own thresholds against the audiogram (at its
//! points and between them), the normal ear kept exactly, and what an outer-hair-cell loss
//! does to the cochlea in the literature (Liberman & Dodds 1984; Ruggero & Rich 1991): the
//! tip of the tuning raised by about the loss while the tail stays, broader tuning, and
//! recruitment (steeper growth near CF that catches up with the normal ear at high levels).

use corti_model::active::{Cochlea, CochleaConfig, Met};
use corti_model::analysis::tone_response;
use corti_model::hearing_loss::{Audiogram, HearingLoss};
use corti_model::neural::Fibres;
use corti_model::stimulus::Stimulus;
use faer::c64;

/// The test's own threshold: bisection on the level (0.1 dB) for the largest steady-state
/// BM displacement along the cochlea to reach `criterion_m`, with 40 ms + 8 periods tones.
fn threshold(c: &mut Cochlea, f: f64, criterion_m: f64) -> (f64, f64) {
    let largest = |c: &mut Cochlea, level: f64| {
        let d = 0.04 + 8.0 / f;
        let r = tone_response(c, &Stimulus::tone(f, level, d), f, d, (3.0 / f).max(0.005)).unwrap();
        let (i, a) = r
            .bm_displacement_m
            .iter()
            .copied()
            .enumerate()
            .fold((0, 0.0), |b, (i, a)| if a > b.1 { (i, a) } else { b });
        (a, c.segment_table().x_m[i])
    };
    let (mut lo, mut hi) = (-30.0, 120.0);
    while hi - lo > 0.1 {
        let mid = 0.5 * (lo + hi);
        if largest(c, mid).0 < criterion_m {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let level = 0.5 * (lo + hi);
    (level, largest(c, level).1)
}

fn criterion(c: &mut Cochlea) -> f64 {
    let r = tone_response(c, &Stimulus::tone(1000.0, 0.0, 0.05), 1000.0, 0.05, 0.005).unwrap();
    r.bm_displacement_m.iter().copied().fold(0.0, f64::max)
}

/// A sloping high-frequency loss, beyond the OHCs' reach at 8 kHz. Between the audiogram's
/// points (and at the octave beyond its ends) the model's threshold shift, the OHC part
/// measured plus the IHC part at the tone's place, follows the audiogram interpolated in
/// log frequency within 3 dB; at its points too.
#[test]
fn the_model_s_threshold_shifts_follow_the_audiogram_between_its_points() {
    let audiogram = Audiogram::parse("250:10,500:15,1000:25,2000:40,4000:50,8000:65").unwrap();
    let config = CochleaConfig::default();
    let loss = HearingLoss::fit(&config, &audiogram).unwrap();
    let mut normal = Cochlea::new(config.clone()).unwrap();
    let mut impaired = Cochlea::new(loss.apply(&config)).unwrap();
    let c = criterion(&mut normal);
    assert!((c / loss.criterion_m - 1.0).abs() < 0.01, "criterion {c:e} vs the fit's {:e}", loss.criterion_m);
    let mut worst: f64 = 0.0;
    for f in [180.0, 250.0, 350.0, 700.0, 1000.0, 1400.0, 2800.0, 3000.0, 4000.0, 5600.0, 6000.0, 8000.0] {
        let (normal_db, place) = threshold(&mut normal, f, c);
        let (impaired_db, _) = threshold(&mut impaired, f, c);
        let ohc = impaired_db - normal_db;
        let ihc = loss.ihc_loss_db_at_place(place);
        let want = audiogram.loss_db_at(f);
        eprintln!("{f} Hz: OHC {ohc:.2} + IHC {ihc:.2} dB vs {want:.1} dB HL");
        worst = worst.max((ohc + ihc - want).abs());
        // Below 2 kHz the OHCs account for the whole loss.
        if f <= 1400.0 {
            assert!(ihc < 1.0, "{f} Hz: IHC part {ihc:.2} dB where the OHCs can give {want} dB");
        }
    }
    assert!(worst <= 3.0, "threshold shift misses the audiogram by {worst:.2} dB");
    // At 8 kHz the OHCs give less than 65 dB: the rest is the IHCs', and the split says so.
    let at_8k = loss.split.iter().find(|s| s.frequency_hz == 8000.0).unwrap();
    assert!(at_8k.ohc_gain == 0.0 && at_8k.ihc_db > 10.0, "{at_8k:?}");
    // Where the OHC shift overshoots the loss at a grid point, nothing can take it back.
    assert!(loss.residual_db() < 1.5, "overshoot at the grid {:.2} dB", loss.residual_db());
}

/// A normal audiogram is the normal ear: no knots, the same configuration, IHC gain 1.
#[test]
fn a_normal_audiogram_is_the_normal_ear_exactly() {
    let config = CochleaConfig::default();
    let loss = HearingLoss::fit(&config, &Audiogram::parse("500:0,1000:0,4000:0").unwrap()).unwrap();
    assert!(loss.knots().is_empty());
    assert_eq!(loss.apply(&config), config);
    assert!(loss.split.iter().all(|s| s.ohc_db == 0.0 && s.ihc_db == 0.0 && s.ohc_gain == 1.0));
    assert_eq!(loss.ihc_gain_at_place(0.02), 1.0);
    // The normal thresholds it reports: about 0 dB SPL at 1–4 kHz (by the criterion at 1 kHz),
    // higher at the low and high ends, as human hearing's.
    let at = |f: f64| loss.split.iter().find(|s| s.frequency_hz == f).unwrap().normal_threshold_db_spl;
    assert!(at(1000.0).abs() < 0.1);
    assert!(at(4000.0).abs() < 5.0 && at(125.0) > at(1000.0) + 5.0, "{} {}", at(4000.0), at(125.0));
}

/// The BM at the 4 kHz place with a 40 dB OHC loss: the tip of its linear tuning is raised by
/// about the loss while the tail an octave and more below CF stays within 3 dB, Q10 falls, and
/// the growth with level at CF is steeper than the normal ear's (recruitment), catching up
/// with it at 90–100 dB SPL.
#[test]
fn an_ohc_loss_raises_the_tip_keeps_the_tail_broadens_tuning_and_recruits() {
    let config = CochleaConfig::default();
    let loss = HearingLoss::fit(&config, &Audiogram::parse("2000:40,4000:40,8000:40").unwrap()).unwrap();
    let at_4k = loss.split.iter().find(|s| s.frequency_hz == 4000.0).unwrap();
    assert!(at_4k.ihc_db < 0.5, "40 dB at 4 kHz is within the OHCs' reach: {at_4k:?}");
    let linear = |c: &CochleaConfig| Cochlea::new(CochleaConfig { met: Met::Linear, ..c.clone() }).unwrap();
    let (normal, impaired) = (linear(&config), linear(&loss.apply(&config)));
    // The normal 4 kHz place: the peak of the normal response.
    let r = normal.frequency_response(4000.0, c64::new(0.0, 1.0)).unwrap();
    let place = r
        .bm_displacement_m
        .iter()
        .map(|z| z.norm())
        .enumerate()
        .fold((0, 0.0), |b, (i, a)| if a > b.1 { (i, a) } else { b })
        .0;
    let tuning = |c: &Cochlea| -> Vec<(f64, f64)> {
        (0..=80)
            .map(|k| {
                let f = 500.0 * 2f64.powf(k as f64 / 20.0);
                let omega = 2.0 * std::f64::consts::PI * f;
                // Per unit input velocity: |BM| at the place.
                (f, c.frequency_response(f, c64::new(0.0, omega)).unwrap().bm_displacement_m[place].norm())
            })
            .collect()
    };
    let db = |x: f64| 20.0 * x.log10();
    let q10 = |t: &[(f64, f64)]| {
        let (k, top) = t.iter().enumerate().fold((0, 0.0), |b, (i, p)| if p.1 > b.1 { (i, p.1) } else { b });
        let below = |i: &usize| db(t[*i].1 / top) < -10.0;
        // Where the tip is gone, the low side may not fall by 10 dB within the sweep: its
        // start bounds the bandwidth from below (and Q10 from above).
        let lo = t[(0..k).rev().find(below).unwrap_or(0)].0;
        let hi = t[(k..t.len()).find(below).unwrap()].0;
        (t[k].0 / (hi - lo), top)
    };
    let (tn, ti) = (tuning(&normal), tuning(&impaired));
    let ((qn, tip_n), (qi, tip_i)) = (q10(&tn), q10(&ti));
    let tail = |t: &[(f64, f64)]| t[0].1; // 500 Hz, three octaves below CF
    let tip_loss = db(tip_n / tip_i);
    let tail_change = db(tail(&tn) / tail(&ti)).abs();
    eprintln!("Q10 {qn:.2} → {qi:.2}; tip −{tip_loss:.1} dB; tail {tail_change:.2} dB");
    assert!(qi < 0.7 * qn, "Q10 {qn:.2} → {qi:.2}");
    assert!(tip_loss > 30.0, "tip lowered by {tip_loss:.1} dB");
    assert!(tail_change < 3.0, "tail changed by {tail_change:.2} dB");
    // Recruitment, on the nonlinear model at CF.
    let mut n = Cochlea::new(config.clone()).unwrap();
    let mut i = Cochlea::new(loss.apply(&config)).unwrap();
    let at = |c: &mut Cochlea, level: f64| {
        let r = tone_response(c, &Stimulus::tone(4000.0, level, 0.03), 4000.0, 0.03, 0.005).unwrap();
        db(r.bm_displacement_m[place])
    };
    let (n50, n70, n100) = (at(&mut n, 50.0), at(&mut n, 70.0), at(&mut n, 100.0));
    let (i50, i70, i100) = (at(&mut i, 50.0), at(&mut i, 70.0), at(&mut i, 100.0));
    let (sn, si) = ((n70 - n50) / 20.0, (i70 - i50) / 20.0);
    eprintln!(
        "growth 50–70 dB: normal {sn:.2}, impaired {si:.2} dB/dB; at 100 dB impaired {:.1} dB re normal",
        i100 - n100
    );
    assert!(si > sn + 0.25, "growth 50–70 dB: normal {sn:.2}, impaired {si:.2} dB/dB");
    assert!(i50 < n50 - 10.0, "at 50 dB the impaired response is smaller: {:.1} dB", i50 - n50);
    assert!((i100 - n100).abs() < 6.0, "at 100 dB within 6 dB of normal: {:.1} dB", i100 - n100);
}

/// An IHC loss of 20 dB at a channel shifts its fibres' rate-level function by 20 dB exactly:
/// the drive at ten times the velocity gives the normal ear's rates.
#[test]
fn an_ihc_loss_shifts_the_rate_level_function_by_its_decibels() {
    let dt = 1e-5;
    let mut normal = Fibres::new(vec![0], dt).unwrap();
    let mut impaired = Fibres::new(vec![0], dt).unwrap();
    impaired.set_input_gains(&[0.1]).unwrap();
    for k in 0..20_000 {
        let u = 2e-5 * (2.0 * std::f64::consts::PI * 1000.0 * k as f64 * dt).sin();
        let a = normal.step(&[u]).map(|r| r[0]);
        let b = impaired.step(&[10.0 * u]).map(|r| r[0]);
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() <= 1e-9 * x.abs().max(1.0), "step {k}: {x} vs {y}");
        }
    }
    for bad in [vec![1.5], vec![f64::NAN], vec![0.5, 0.5]] {
        let e = impaired.set_input_gains(&bad).unwrap_err().to_string();
        assert!(e.contains("input_gains"), "{e}");
    }
}
