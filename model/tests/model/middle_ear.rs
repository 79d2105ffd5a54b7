//! The two-port middle ear and sealed ear canal (`Stapes::TwoPort`) against independent
//! truths: the draft spec's forward-transfer table (computed by a separate implementation),
//! the frequency-domain solution, the power balance and reciprocity of a passive two-port,
//! the reverse transfer of its equations, the eigenvalues, and the resistive middle ear's
//! places and gains.

use std::f64::consts::PI;

use corti_model::active::{Cochlea, CochleaConfig, Frames, Integrator, Met, Stapes, StapesInput, TwoPort};
use corti_model::stimulus::{db_spl_to_pa, Stimulus, STAPES_VELOCITY_PER_PA};
use faer::c64;

fn two_port(met: Met, integrator: Integrator, tp: TwoPort) -> CochleaConfig {
    let mut c = CochleaConfig { met, integrator, input: StapesInput::Velocity, ..Default::default() };
    c.params.stapes = Stapes::TwoPort;
    c.params.two_port = tp;
    c
}

/// Per-step series of one run: stapes velocity, ear-canal pressure, base pressure, and the
/// BM's largest steady amplitude and its place.
struct Run {
    v: Vec<f64>,
    p_ec: Vec<f64>,
    p0: Vec<f64>,
}

fn run(config: &CochleaConfig, input: &[f64]) -> Run {
    let mut c = Cochlea::new(config.clone()).unwrap();
    let mut frames = Frames::new(c.segments(), 1000);
    let mut r = Run { v: vec![], p_ec: vec![], p0: vec![] };
    for block in input.chunks(1000) {
        c.step_block(block, &mut frames).unwrap();
        for k in 0..block.len() {
            r.v.push(frames.stapes_velocity(k));
            r.p_ec.push(frames.ear_canal_pressure(k));
            r.p0.push(frames.pressure(k)[0]);
        }
    }
    r
}

/// Complex amplitude at `f` of the last `n` samples (step `k` at time `(k + 1) dt`).
fn phasor(x: &[f64], dt: f64, f: f64, n: usize) -> c64 {
    let start = x.len() - n;
    let (mut re, mut im) = (0.0, 0.0);
    for (k, v) in x[start..].iter().enumerate() {
        let t = (start + k + 1) as f64 * dt;
        re += v * (2.0 * PI * f * t).cos();
        im -= v * (2.0 * PI * f * t).sin();
    }
    c64::new(re, im) * (2.0 / n as f64)
}

fn tone(f: f64, level: f64, seconds: f64, dt: f64) -> Vec<f64> {
    let n = (seconds / dt).round() as usize;
    let mut v = vec![0.0; n];
    Stimulus::tone(f, level, seconds).render_into(StapesInput::Velocity, dt, 1, &mut v).unwrap();
    v
}

/// Whole cycles of `f` in about 20 ms.
fn window(f: f64, dt: f64) -> usize {
    ((0.02 * f).round().max(1.0) / f / dt).round() as usize
}

/// Talmadge's oval window with the gain normalised: the spec's table of `|v_s / p_ec|` (in
/// 1e-4 (m/s)/Pa) and its phase, from a separate implementation of the same equations on
/// the same cochlea, within 1 % and 1.5 degrees; `G_me` within 0.5 % of its 7.0652.
#[test]
fn the_forward_transfer_is_the_specs_table() {
    let c = Cochlea::new(two_port(Met::Linear, Integrator::Trapezoidal, TwoPort::talmadge(None))).unwrap();
    let g = c.stapes_load().unwrap().ear_canal.unwrap().ossicular_gain;
    assert!((g / 7.0652 - 1.0).abs() < 0.005, "G_me {g}");
    let table = [
        (200.0, 0.500, 70.8),
        (500.0, 0.964, 31.5),
        (750.0, 1.011, 14.5),
        (1000.0, 1.000, 5.3),
        (1500.0, 0.965, -5.2),
        (2000.0, 0.933, -12.1),
        (3000.0, 0.873, -22.4),
        (4000.0, 0.812, -30.6),
        (6000.0, 0.693, -43.0),
        (8000.0, 0.591, -52.0),
    ];
    for (f, mag, phase) in table {
        let r = c.frequency_response(f, c64::new(1.0, 0.0)).unwrap();
        let h = r.stapes_velocity_m_per_s / r.ear_canal_pressure_pa / STAPES_VELOCITY_PER_PA;
        assert!((h.norm() / mag - 1.0).abs() < 0.01, "{f} Hz: |H| {:.4} vs {mag}", h.norm());
        assert!((h.arg().to_degrees() - phase).abs() < 1.5, "{f} Hz: phase {:.1} vs {phase}", h.arg().to_degrees());
    }
}

/// Both integrators' stapes velocity per ear-canal pressure, read from the time series of a
/// held tone, is the frequency-domain transfer within 1 % and 1 degree (linear MET).
#[test]
fn the_time_domain_transfer_is_the_frequency_domain_one() {
    for integrator in [Integrator::Trapezoidal, Integrator::Rk4] {
        let config = two_port(Met::Linear, integrator, TwoPort::default());
        let lin = Cochlea::new(config.clone()).unwrap();
        for f in [300.0, 1000.0, 4000.0] {
            let dt = lin.dt_s();
            let r = run(&config, &tone(f, 40.0, 0.08, dt));
            let n = window(f, dt);
            let measured = phasor(&r.v, dt, f, n) / phasor(&r.p_ec, dt, f, n);
            let fr = lin.frequency_response(f, c64::new(1.0, 0.0)).unwrap();
            let want = fr.stapes_velocity_m_per_s / fr.ear_canal_pressure_pa;
            let err = (measured / want - 1.0).norm();
            assert!(err < 0.01, "{integrator:?} {f} Hz: {measured} vs {want} ({err:.4})");
        }
    }
}

/// Power balance of the passive two-port in steady state: what the drum takes in,
/// `<G_me Ast p_ec v>`, is what the oval window dissipates, `<σ γ Ast v²>`, plus what enters
/// the cochlea, `<Ast p0 v>` (the stored energy averages out), within 1 %. And the two-port
/// is reciprocal: its transfer matrix `[p_ec; U_drum] = T [p0; U_stapes]`, identified from
/// two runs with different cochlear loads (the active cochlea, and a passive one with a
/// quarter of the scala area), has `det T = 1` within 1e-3.
#[test]
fn the_two_port_conserves_energy_and_is_reciprocal() {
    // A fixed gain: the normalised one would follow the cochlea.
    let tp = TwoPort::talmadge(Some(7.0652));
    let mut ports = Vec::new();
    for met in [Met::Linear, Met::Off] {
        let mut config = two_port(met, Integrator::Trapezoidal, tp);
        if met == Met::Off {
            config.params.scala_area_m2 *= 0.25;
        }
        let c = Cochlea::new(config.clone()).unwrap();
        let load = *c.stapes_load().unwrap();
        let g = load.ear_canal.unwrap().ossicular_gain;
        let ast = config.params.stapes_area_m2;
        let f = 1500.0;
        let dt = c.dt_s();
        let r = run(&config, &tone(f, 60.0, 0.1, dt));
        let n = window(f, dt);
        let s = r.v.len() - n;
        let mean = |a: &[f64], b: &[f64]| a[s..].iter().zip(&b[s..]).map(|(x, y)| x * y).sum::<f64>() / n as f64;
        let input = g * ast * mean(&r.p_ec, &r.v);
        let lost = tp.oval_window_mass_kg_per_m2 * tp.oval_window_damping_per_s * ast * mean(&r.v, &r.v);
        let cochlea = ast * mean(&r.p0, &r.v);
        assert!(cochlea > 0.0, "{met:?}: the cochlea absorbs");
        let err = (input - lost - cochlea).abs() / input;
        assert!(err < 0.01, "{met:?}: in {input:e} W, oval window {lost:e}, cochlea {cochlea:e}: {err:.4}");
        let v = phasor(&r.v, dt, f, n);
        ports.push((phasor(&r.p_ec, dt, f, n), g * ast * v, phasor(&r.p0, dt, f, n), ast * v));
    }
    // p_ec = A p0 + B U_s and U_d = C p0 + D U_s from the two runs.
    let [(e1, d1, p1, u1), (e2, d2, p2, u2)] = [ports[0], ports[1]];
    let det = p1 * u2 - p2 * u1;
    let (a, b) = ((e1 * u2 - e2 * u1) / det, (p1 * e2 - p2 * e1) / det);
    let (c, d) = ((d1 * u2 - d2 * u1) / det, (p1 * d2 - p2 * d1) / det);
    let t = a * d - b * c;
    assert!((t - c64::new(1.0, 0.0)).norm() < 1e-3, "det T = {t}");
}

/// With the probe silent at a frequency, the ear-canal pressure there is what the cochlea's
/// base pressure drives back through the two-port: `p_ec / p0 = K_ec G Ast / (jω z)` with
/// `z = σγ + jωσ + (K_ow + G² Ast K_ec) / (jω)` (per unit area, from the equations, not the
/// code's impedance). Read at the distortion product of two primaries (the only source of
/// `p0` there is the cochlea), within 1 %; and the spec's −33.8 dB at 1 kHz for Talmadge's
/// oval window.
#[test]
fn the_reverse_transfer_is_the_two_ports() {
    let tp = TwoPort::talmadge(None);
    let config = two_port(Met::Boltzmann, Integrator::Trapezoidal, tp);
    let c = Cochlea::new(config.clone()).unwrap();
    let g = c.stapes_load().unwrap().ear_canal.unwrap().ossicular_gain;
    let ast = config.params.stapes_area_m2;
    let k_ec = 1.2 * 343.0 * 343.0 / tp.ear_canal_volume_m3;
    let reverse = |f: f64| {
        let jw = c64::new(0.0, 2.0 * PI * f);
        let z = c64::new(tp.oval_window_mass_kg_per_m2 * tp.oval_window_damping_per_s, 0.0)
            + jw * tp.oval_window_mass_kg_per_m2
            + c64::new(tp.oval_window_stiffness_n_per_m3 + g * g * ast * k_ec, 0.0) / jw;
        c64::new(k_ec * g * ast, 0.0) / (jw * z)
    };
    assert!((20.0 * reverse(1000.0).norm().log10() + 33.8).abs() < 0.15, "{}", reverse(1000.0).norm());
    let dt = c.dt_s();
    let (f1, f2) = (1640.0, 2000.0);
    let n = (0.15 / dt) as usize;
    let a = |l: f64| STAPES_VELOCITY_PER_PA * db_spl_to_pa(l);
    let input: Vec<f64> = (0..n)
        .map(|k| {
            let t = (k + 1) as f64 * dt;
            let ramp = (t / 0.01).min(1.0);
            ramp * (a(65.0) * (2.0 * PI * f1 * t).cos() + a(55.0) * (2.0 * PI * f2 * t).cos())
        })
        .collect();
    let r = run(&config, &input);
    let w = (0.05 / dt) as usize;
    for fdp in [2.0 * f1 - f2, 3.0 * f1 - 2.0 * f2, 2.0 * f2 - f1] {
        let measured = phasor(&r.p_ec, dt, fdp, w) / phasor(&r.p0, dt, fdp, w);
        let err = (measured / reverse(fdp) - 1.0).norm();
        assert!(err < 0.01, "{fdp} Hz: {measured} vs {} ({err:.4})", reverse(fdp));
    }
}

/// The linearised model with the two middle-ear states (order 5N + 2) is stable: every
/// eigenvalue (of the balanced matrix) in the left half-plane, for both oval windows.
#[test]
fn the_two_port_model_is_stable() {
    for tp in [TwoPort::default(), TwoPort::talmadge(Some(TwoPort::TALMADGE_GAIN))] {
        let c = Cochlea::new(two_port(Met::Boltzmann, Integrator::Trapezoidal, tp)).unwrap();
        let (s, _) = c.stability().unwrap();
        assert_eq!(s.order, 5 * c.segments() + 2);
        assert_eq!(s.unstable_modes, 0, "{tp:?}: {s:?}");
        assert!(s.max_real_part_per_s < -10.0, "{tp:?}: {s:?}");
    }
}

/// The default two-port leaves the ear as the resistive middle ear had it: the BM's peak
/// place within 0.1 mm and its largest amplitude per source pressure within 1 dB, for tones
/// of 0–80 dB SPL at 0.5–4 kHz (nonlinear model).
#[test]
fn places_and_gains_are_those_of_the_resistive_middle_ear() {
    let peak = |stapes: Stapes, f: f64, level: f64| {
        let mut config = CochleaConfig { input: StapesInput::Velocity, ..Default::default() };
        config.params.stapes = stapes;
        let mut c = Cochlea::new(config).unwrap();
        let r = corti_model::analysis::tone_response(&mut c, &Stimulus::tone(f, level, 0.06), f, 0.06, 0.02).unwrap();
        let largest = r.bm_displacement_m.iter().copied().fold(0.0, f64::max);
        (r.peak.unwrap().place_m, largest)
    };
    for f in [500.0, 1000.0, 4000.0] {
        for level in [0.0, 40.0, 80.0] {
            let (x0, a0) = peak(Stapes::MiddleEar, f, level);
            let (x1, a1) = peak(Stapes::TwoPort, f, level);
            let db = 20.0 * (a1 / a0).log10();
            assert!((x1 - x0).abs() <= 1.0e-4 + 1e-9, "{f} Hz {level} dB: {x0} vs {x1} m");
            assert!(db.abs() < 1.0, "{f} Hz {level} dB: {db:.2} dB");
        }
    }
}

/// What is left in the stapes velocity after the tone and its harmonics, relative to the
/// tone, over the last 100 ms of 300 ms: 0 for a steady (periodic) response.
fn unsteadiness(config: &CochleaConfig, f: f64, level: f64) -> f64 {
    let dt = config.params.dt_s;
    let r = run(config, &tone(f, level, 0.3, dt));
    let n = (0.1 / dt) as usize;
    let s = r.v.len() - n;
    let total: f64 = r.v[s..].iter().map(|x| x * x).sum::<f64>() / n as f64;
    let tonal: f64 = (1..6)
        .map(|h| f * h as f64)
        .filter(|&fh| fh < 0.5 / dt)
        .map(|fh| phasor(&r.v, dt, fh, n).norm_sqr() / 2.0)
        .sum();
    ((total - tonal).max(0.0) / tonal).sqrt()
}

/// The matched oval window keeps the nonlinear cochlea's response to a held tone steady
/// (what is not the tone or a harmonic is under 3 % of it), where Talmadge's, which
/// reflects most of a retrograde wave, lets it wander (over 10 %) at moderate levels.
#[test]
fn the_matched_oval_window_keeps_tones_steady() {
    let cells = [(1000.0, 30.0), (2000.0, 20.0), (3000.0, 30.0)];
    let matched = two_port(Met::Boltzmann, Integrator::Trapezoidal, TwoPort::default());
    let talmadge = two_port(Met::Boltzmann, Integrator::Trapezoidal, TwoPort::talmadge(None));
    for (f, level) in cells {
        let m = unsteadiness(&matched, f, level);
        let t = unsteadiness(&talmadge, f, level);
        assert!(m < 0.03, "matched, {f} Hz {level} dB: {m:.3}");
        assert!(t > 0.1, "Talmadge, {f} Hz {level} dB: {t:.3}");
    }
}
