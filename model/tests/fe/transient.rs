//! The box model in the time domain against independent truths: its steady state against the
//! frequency-domain solution with the same damping (and Greenwood's map), the discrete energy
//! without damping, the orders of convergence in time and space, the group delay against the
//! frequency-domain phase slope, and the fluid's volume balance at every step.

use corti_model::fe::transient::{BmLaw, ConstantQ, TimeDamping, Transient, TransientError, TransientParams};
use corti_model::fe::wave::{self, Record};
use corti_model::fe::{Derivative, FeModel, FeParams, MeshParams};
use corti_model::stimulus::Stimulus;

use super::common::{model, trapezoid, MESH_10K};

const US: f64 = 1e-9;

/// The step a user would take at `f`: 10 µs, or 50 per period above 2 kHz.
fn dt_for(f: f64) -> f64 {
    1e-5_f64.min(1.0 / (50.0 * f))
}

/// A tone run until its envelope is steady (two periods apart within 1e-3 of the peak).
fn steady_tone(m: &FeModel, f: f64, dt: f64, damping: TimeDamping) -> Record {
    let mut t = Transient::new(m, TransientParams { dt_s: dt, damping, ..Default::default() }).unwrap();
    let steps = (0.15 / dt) as usize;
    let acc = wave::tone_acceleration(f, US, 2.5e-3, dt, steps).unwrap();
    let rec = wave::run(&mut t, acc, &[], wave::steady(f, 2.0, 1e-3, 0.01)).unwrap();
    assert!(rec.steps < steps, "{f} Hz: not steady within 0.15 s");
    rec
}

fn last_periods(rec: &Record, f: f64, periods: f64) -> Vec<f64> {
    let span = (periods / f / rec.dt_s).round() as usize;
    rec.envelope(f, rec.steps + 1 - span, rec.steps + 1)
}

#[test]
fn a_held_tone_settles_on_the_frequency_domain_solution_with_the_same_damping() {
    let m = model(FeParams::default(), MESH_10K);
    let cases = [
        (TimeDamping::ConstantQ, 500.0),
        (TimeDamping::ConstantQ, 1000.0),
        (TimeDamping::ConstantQ, 2000.0),
        (TimeDamping::ConstantQ, 4000.0),
        (TimeDamping::EquivalentViscous, 1000.0),
        (TimeDamping::EquivalentViscous, 4000.0),
    ];
    for (damping, f) in cases {
        let law = BmLaw::of(&m, damping).unwrap();
        let rec = steady_tone(&m, f, dt_for(f), damping);
        let env = last_periods(&rec, f, 4.0);
        let fd = m.solve_law(f, &law, US).unwrap();
        let fd_env: Vec<f64> = fd.bm_displacement_m.iter().map(|z| z.norm()).collect();
        let (place, peak) = wave::peak_place_m(&rec.bm_x_m, &env).unwrap();
        let worst = env.iter().zip(&fd_env).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max) / fd.peak_displacement_m;
        let peak_err = (peak / fd.peak_displacement_m - 1.0).abs();
        println!(
            "{damping:?} {f} Hz: time domain {:.3} mm {:.4e} m, frequency domain {:.3} mm {:.4e} m, Greenwood {:.3} mm; \
             envelope error {:.3} %, {} steps",
            place * 1e3,
            peak,
            fd.peak_place_m * 1e3,
            fd.peak_displacement_m,
            fd.greenwood_place_m * 1e3,
            worst * 100.0,
            rec.steps
        );
        assert!(peak_err <= 0.02, "{f} Hz: peak off by {:.2} %", peak_err * 100.0);
        assert!(worst <= 0.02, "{f} Hz: envelope off by {:.2} % of the peak", worst * 100.0);
        assert!((place - fd.peak_place_m).abs() <= 0.2e-3, "{f} Hz: place {place} vs {}", fd.peak_place_m);
        assert!((place - fd.greenwood_place_m).abs() <= 0.5e-3, "{f} Hz: place {place} vs Greenwood");
    }
}

/// Without damping the average-acceleration scheme conserves the discrete energy to round-off
/// once the click has passed; generalised-α with ρ∞ < 1, the viscous and the constant-Q BM take
/// energy out at every step.
#[test]
fn without_damping_the_energy_is_conserved_to_round_off() {
    let m = model(FeParams::default(), MESH_10K);
    let dt = 1e-5;
    let click = Stimulus::click(80.0, 0.0);
    let acc = wave::stimulus_acceleration(&click, dt, 600).unwrap();
    let energies = |params: TransientParams| -> Vec<f64> {
        let mut t = Transient::new(&m, params).unwrap();
        let mut e = Vec::new();
        for (n, &a) in acc.iter().enumerate() {
            t.step(a).unwrap();
            if n >= 20 && n % 20 == 0 {
                e.push(t.energy_j_per_m().unwrap());
            }
        }
        e
    };
    let base = TransientParams { dt_s: dt, damping: TimeDamping::Undamped, ..Default::default() };
    let e = energies(base);
    let drift = e.iter().map(|x| (x / e[0] - 1.0).abs()).fold(0.0, f64::max);
    println!("undamped, average acceleration: E = {:.6e} J/m, drift {drift:.2e}", e[0]);
    assert!(e[0] > 0.0 && drift <= 1e-9, "energy drifted by {drift:e}");
    for params in [
        TransientParams { spectral_radius: 0.6, ..base },
        TransientParams { damping: TimeDamping::EquivalentViscous, ..base },
        TransientParams { damping: TimeDamping::ConstantQ, ..base },
    ] {
        let e = energies(params);
        let lost = 1.0 - e[e.len() - 1] / e[0];
        println!("{params:?}: {:.2} % lost", lost * 100.0);
        assert!(e.windows(2).all(|w| w[1] <= w[0] * (1.0 + 1e-12)) && lost > 1e-4, "{params:?}: {e:?}");
    }
}

/// The BM at `t_end` of a 1 kHz onset, for step `dt`.
fn bm_at(m: &FeModel, dt: f64, t_end: f64, spectral_radius: f64) -> Vec<f64> {
    let mut t = Transient::new(m, TransientParams { dt_s: dt, spectral_radius, ..Default::default() }).unwrap();
    let steps = (t_end / dt).round() as usize;
    for a in wave::tone_acceleration(1000.0, US, 1e-3, dt, steps).unwrap() {
        t.step(a).unwrap();
    }
    let mut w = vec![0.0; m.mesh().nx + 1];
    t.bm_into(Derivative::Value, &mut w);
    w
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

#[test]
fn the_error_is_second_order_in_the_time_step() {
    let m = model(FeParams::default(), MeshParams { nx: 125, ny: 10, grading: 1.0 });
    for rho in [1.0, 0.7] {
        let w: Vec<Vec<f64>> = [40e-6, 20e-6, 10e-6, 5e-6].iter().map(|&dt| bm_at(&m, dt, 3e-3, rho)).collect();
        let e: Vec<f64> = (0..3).map(|k| max_diff(&w[k], &w[3])).collect();
        let orders = [(e[0] / e[1]).log2(), (e[1] / e[2]).log2()];
        // Against the finest: e_h ≈ C(h² − h_ref²), so e(2h)/e(h) = (4h² − h_ref²)/(h² − h_ref²).
        let expect = |h: f64, r: f64| ((4.0 * h * h - r * r) / (h * h - r * r)).log2();
        println!(
            "ρ∞ = {rho}: errors {e:?}, ratios' log2 {orders:?} (second order: {:.2}, {:.2})",
            expect(20e-6, 5e-6),
            expect(10e-6, 5e-6)
        );
        assert!((orders[0] - expect(20e-6, 5e-6)).abs() <= 0.25, "ρ∞ = {rho}: {orders:?}");
        assert!((orders[1] - expect(10e-6, 5e-6)).abs() <= 0.25, "ρ∞ = {rho}: {orders:?}");
    }
}

#[test]
fn the_error_is_second_order_in_the_element_size() {
    let dt = 1e-5;
    let meshes = [(125, 10), (250, 20), (500, 40)];
    let w: Vec<(Vec<f64>, usize)> = meshes
        .iter()
        .map(|&(nx, ny)| (bm_at(&model(FeParams::default(), MeshParams { nx, ny, grading: 1.0 }), dt, 4e-3, 1.0), nx))
        .collect();
    // On the coarse nodes.
    let on_coarse = |(v, nx): &(Vec<f64>, usize)| -> Vec<f64> { (0..=125).map(|i| v[i * nx / 125]).collect() };
    let (a, b, c) = (on_coarse(&w[0]), on_coarse(&w[1]), on_coarse(&w[2]));
    let order = (max_diff(&a, &b) / max_diff(&b, &c)).log2();
    println!("mesh: differences {:.3e}, {:.3e}; order {order:.2}", max_diff(&a, &b), max_diff(&b, &c));
    assert!((1.7..=2.5).contains(&order), "order {order}");
}

/// The envelope's arrival at the CF place of a Hann-gated tone burst against the group delay
/// `−dφ/dω` of the frequency-domain solution (same damping) there.
#[test]
fn a_tone_burst_arrives_at_its_place_after_the_group_delay() {
    let m = model(FeParams::default(), MESH_10K);
    let law = BmLaw::of(&m, TimeDamping::ConstantQ).unwrap();
    for f in [1000.0, 4000.0] {
        let dt = dt_for(f);
        let burst_s = 24.0 / f;
        let tone = Stimulus::Tone {
            frequency_hz: f,
            level_db_spl: 60.0,
            phase_rad: std::f64::consts::FRAC_PI_2,
            gate: corti_model::stimulus::Gate { duration_s: burst_s, onset_s: burst_s / 2.0, offset_s: burst_s / 2.0 },
        };
        let steps = ((burst_s + 0.015) / dt) as usize;
        let acc = wave::stimulus_acceleration(&tone, dt, steps).unwrap();
        let mut t = Transient::new(&m, TransientParams { dt_s: dt, ..Default::default() }).unwrap();
        let rec = wave::run(&mut t, acc, &[], |_: &Record| false).unwrap();
        let fd = m.solve_law(f, &law, US).unwrap();
        let node = (fd.peak_place_m / m.mesh().dx_m()).round() as usize;
        // The envelope at the node, one period at a time.
        let period = (1.0 / (f * dt)).round() as usize;
        let env: Vec<(f64, f64)> = (0..rec.steps / period)
            .map(|k| {
                let e = rec.envelope(f, k * period, (k + 1) * period);
                ((k as f64 + 0.5) * period as f64 * dt, e[node])
            })
            .collect();
        let k = (1..env.len() - 1).max_by(|&a, &b| env[a].1.total_cmp(&env[b].1)).unwrap();
        let (y0, y1, y2) = (env[k - 1].1, env[k].1, env[k + 1].1);
        let shift = 0.5 * (y0 - y2) / (y0 - 2.0 * y1 + y2);
        let arrival = env[k].0 + shift * period as f64 * dt - burst_s / 2.0;
        let df = 0.01 * f;
        let phase = |g: f64| m.solve_law(g, &law, US).unwrap().bm_displacement_m[node].arg();
        let mut dphi = phase(f + df) - phase(f - df);
        while dphi > std::f64::consts::PI {
            dphi -= 2.0 * std::f64::consts::PI;
        }
        while dphi < -std::f64::consts::PI {
            dphi += 2.0 * std::f64::consts::PI;
        }
        let group = -dphi / (2.0 * std::f64::consts::PI * 2.0 * df);
        println!(
            "{f} Hz at {:.2} mm: envelope arrives {:.3} ms, group delay {:.3} ms",
            fd.peak_place_m * 1e3,
            arrival * 1e3,
            group * 1e3
        );
        assert!(group > 0.0 && (arrival / group - 1.0).abs() <= 0.1, "{f} Hz: {arrival} s vs {group} s");
    }
}

/// Per unit depth and at every step, with the fluid acceleration `−∇p/ρ`: SV gains the stapes'
/// and the BM's volume accelerations `H a_s + ∫Ẅ dx` and loses them through the helicotrema
/// (`∫_gap ∂p/∂y dx / ρ`) or to compression (`∫ p̈ dA / ρc²`); ST likewise with the round window
/// (`∫_RW ∂p/∂x dy / ρ`).
#[test]
fn the_fluid_volume_balances_at_every_step() {
    let p = FeParams::default();
    let m = model(p.clone(), MeshParams { nx: 1000, ny: 40, grading: 1.0 });
    let dt = 1e-5;
    let f = 1000.0;
    let steps = 300;
    let acc = wave::tone_acceleration(f, US, 1e-3, dt, steps).unwrap();
    let mut t = Transient::new(&m, TransientParams { dt_s: dt, ..Default::default() }).unwrap();
    let rho = p.fluid_density_kg_per_m3;
    let c2 = p.sound_speed_m_per_s.powi(2);
    let scale = 2.0 * std::f64::consts::PI * f * 2.0 * std::f64::consts::PI * f * US * p.chamber_height_m;
    let mut worst: f64 = 0.0;
    for (n, &a_s) in acc.iter().enumerate() {
        t.step(a_s).unwrap();
        if n % 50 != 49 {
            continue;
        }
        let (pv, acc_f) = (t.field(Derivative::Value), t.field(Derivative::Second));
        let rows = m.mesh().ny + 1;
        let nx = m.mesh().nx;
        let (x, y) = (&m.mesh().x_m, &m.mesh().y_m);
        let d1 = |p0: f64, p1: f64, p2: f64, h: f64| (-3.0 * p0 + 4.0 * p1 - p2) / (2.0 * h);
        let bm = trapezoid(&x[..=nx], |i| acc_f.bm[i]);
        let gap = trapezoid(&x[nx..], |k| {
            let i = nx + k;
            d1(pv.sv[i * rows], pv.sv[i * rows + 1], pv.sv[i * rows + 2], y[1])
        }) / rho;
        let rw = trapezoid(y, |j| d1(pv.st[j], pv.st[rows + j], pv.st[2 * rows + j], x[1])) / rho;
        let area = |g: &[f64]| trapezoid(x, |i| trapezoid(y, |j| g[i * rows + j]));
        let (comp_sv, comp_st) = (area(&acc_f.sv) / (rho * c2), area(&acc_f.st) / (rho * c2));
        let sv = p.chamber_height_m * a_s + bm - gap - comp_sv;
        let st = bm + rw - gap + comp_st;
        worst = worst.max(sv.abs().max(st.abs()) / scale);
    }
    println!("volume residual at most {:.3} % of the stapes' volume acceleration", worst * 100.0);
    assert!(worst <= 0.005, "{:.3} %", worst * 100.0);
}

#[test]
fn bad_steps_and_schemes_are_refused_naming_the_bound() {
    let m = model(FeParams::default(), MeshParams { nx: 50, ny: 4, grading: 1.0 });
    let e = Transient::new(&m, TransientParams { spectral_radius: 1.5, ..Default::default() }).unwrap_err();
    assert!(matches!(e, TransientError::Unstable { .. }) && e.to_string().contains("0 <= spectral_radius <= 1"), "{e}");
    let e = Transient::new(&m, TransientParams { dt_s: -1e-5, ..Default::default() }).unwrap_err();
    assert!(e.to_string().contains("dt_s") && e.to_string().contains("> 0"), "{e}");
    let e = TransientParams { dt_s: 1e-4, ..Default::default() }.check_resolves(1000.0).unwrap_err();
    assert!(e.to_string().contains("dt_s <= 5.000e-5"), "{e}");
    let loud = model(FeParams { loss_factor: 1.5, ..FeParams::default() }, MeshParams { nx: 50, ny: 4, grading: 1.0 });
    let e = Transient::new(&loud, TransientParams::default()).unwrap_err();
    assert!(e.to_string().contains("loss_factor = 1.5") && e.to_string().contains("equivalent_viscous"), "{e}");
    assert!(Transient::new(&loud, TransientParams { damping: TimeDamping::EquivalentViscous, ..Default::default() })
        .is_ok());
    let mut t = Transient::new(&m, TransientParams::default()).unwrap();
    assert!(matches!(t.step(f64::NAN), Err(TransientError::NotFinite { step: 1, .. })));
    assert_eq!(t.steps(), 0);
}

/// The constant-Q body: loss factor η within 1 % over its band (an independent evaluation of
/// its fitted `K(ω)`), every element passive, and its stiffness growing with frequency as
/// causality requires of a constant loss: `K ∝ (iω)^α` with `tan(απ/2) = η`, so
/// `d ln Re K / d ln ω = (2/π) atan η`.
#[test]
fn the_constant_q_body_has_the_loss_factor_over_its_band() {
    for eta in [0.05, 0.2, 0.5] {
        let q = ConstantQ::fit(eta).unwrap();
        assert!(q.weights.iter().all(|&a| a >= 0.0), "{:?}", q.weights);
        let k = |f: f64| q.factor(2.0 * std::f64::consts::PI * f);
        for k_f in (0..=40).map(|i| 50.0 * 400f64.powf(i as f64 / 40.0)) {
            let z = k(k_f);
            assert!((z.im / z.re / eta - 1.0).abs() <= 0.01, "η {eta}, {k_f} Hz: {}", z.im / z.re);
        }
        let slope = (k(2000.0).re / k(1000.0).re).ln() / 2f64.ln();
        let kk = 2.0 / std::f64::consts::PI * eta.atan();
        println!("η {eta}: d ln Re K / d ln ω = {slope:.4}, (2/π) atan η = {kk:.4}");
        assert!((slope / kk - 1.0).abs() <= 0.03, "η {eta}: {slope} against {kk}");
    }
}
