//! No self-oscillation with the default parameters: for gated tones over a grid of frequencies
//! and levels, the largest 10 ms envelope anywhere along the cochlea equals the phase-locked
//! amplitude of the tone's own peak (nothing sustained that the tone does not drive), and
//! after the tone the response dies away. Liu & Neely's boundaries are the negative control:
//! their rigid stapes reflects the waves that come back from the cochlea, and the nonlinear
//! model then self-oscillates at the apex; their inviscid fluid lets a slow apical mode ring
//! on (see `docs/active-model.md`).

use corti_model::active::{ActiveParams, Cochlea, CochleaConfig, Frames, Integrator, Stapes};
use corti_model::analysis::Projector;
use corti_model::stimulus::{Gate, Stimulus};

/// What one gated tone did.
struct Run {
    /// Largest 10 ms max-|xi_r| envelope over all segments in the second half of the tone,
    /// over the largest phase-locked amplitude (last 50 ms before the offset ramp), dB.
    excess_db: f64,
    /// Where that envelope was, m.
    excess_place_m: f64,
    /// Largest |xi_r| anywhere 150–160 ms after the tone, over the tone's largest envelope, dB.
    ring_db: f64,
}

const RAMP_S: f64 = 2.5e-3;
const WINDOW_S: f64 = 0.01;

fn run(cochlea: &mut Cochlea, frequency_hz: f64, level_db_spl: f64, duration_s: f64) -> Run {
    cochlea.reset();
    let dt = cochlea.dt_s();
    let n = cochlea.segments();
    let x_m = cochlea.segment_table().x_m.clone();
    let gate = Gate { duration_s, onset_s: RAMP_S, offset_s: RAMP_S };
    let tone = Stimulus::Tone { frequency_hz, level_db_spl, phase_rad: 0.0, gate };
    let win = (WINDOW_S / dt).round() as usize;
    let tone_end = (duration_s / dt).round() as usize;
    let (ring_from, ring_to) = (tone_end + (0.15 / dt).round() as usize, tone_end + (0.16 / dt).round() as usize);
    let ramp = (RAMP_S / dt).round() as usize;
    let locked = ((0.05 * frequency_hz).round().max(1.0) / (frequency_hz * dt)).round() as usize;
    let (lock_from, lock_to) = (tone_end - ramp - locked, tone_end - ramp);
    let mut projector = Projector::new(frequency_hz, n);
    let mut frames = Frames::new(n, win);
    let mut input = vec![0.0; win];
    let mut envelope = vec![0.0f64; n];
    let (mut best, mut best_place, mut tone_max, mut ring) = (0.0f64, 0.0, 0.0f64, 0.0f64);
    let mut done = 0;
    while done < ring_to {
        let len = win.min(ring_to - done);
        tone.render_into(cochlea.config().input, dt, (done + 1) as u64, &mut input[..len]).expect("tone");
        cochlea.step_block(&input[..len], &mut frames).expect("the model stays finite");
        envelope.fill(0.0);
        for k in 0..len {
            let step = done + k + 1;
            let frame = frames.rl_displacement(k);
            if step > lock_from && step <= lock_to {
                projector.add(step as f64 * dt, frame);
            }
            for (e, v) in envelope.iter_mut().zip(frame) {
                *e = e.max(v.abs());
            }
        }
        let end = done + len;
        let (i, top) = envelope.iter().enumerate().fold((0, 0.0), |a, (i, &v)| if v > a.1 { (i, v) } else { a });
        if end <= tone_end {
            tone_max = tone_max.max(top);
            if end > tone_end / 2 && top > best {
                (best, best_place) = (top, x_m[i]);
            }
        }
        if end > ring_from {
            ring = ring.max(top);
        }
        done = end;
    }
    let locked = projector.amplitudes().into_iter().fold(0.0, f64::max);
    Run {
        excess_db: 20.0 * (best / locked).log10(),
        excess_place_m: best_place,
        ring_db: 20.0 * (ring / tone_max).log10(),
    }
}

/// The default model, or Liu & Neely's (rigid stapes, inviscid fluid).
fn model(integrator: Integrator, stapes: Stapes) -> Cochlea {
    let mut config = CochleaConfig { integrator, ..Default::default() };
    if stapes == Stapes::Rigid {
        config.params = ActiveParams::liu_neely_2010();
    }
    Cochlea::new(config).expect("model")
}

/// The FE-derived model of the repository's calibrated set (`params/fe_human_700.json`).
fn fe_model(integrator: Integrator) -> Cochlea {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../params/fe_human_700.json");
    let set = serde_json::from_str(&std::fs::read_to_string(path).expect("the FE set")).expect("a valid set");
    let params = ActiveParams::default().with_fe_segments(set);
    Cochlea::new(CochleaConfig { params, integrator, ..Default::default() }).expect("model")
}

/// The grid: every 10 ms envelope within 0.5 dB of the phase-locked amplitude, and every tone
/// falls by 80 dB within 150 ms after it stops.
fn check_grid(integrator: Integrator, freqs: &[f64], levels: &[f64], duration_s: f64) {
    check_grid_of(&mut model(integrator, Stapes::MiddleEar), freqs, levels, duration_s, true);
}

/// The grid on `c`; with `ring`, every tone also falls by 80 dB within 150 ms.
fn check_grid_of(c: &mut Cochlea, freqs: &[f64], levels: &[f64], duration_s: f64, ring: bool) {
    let mut bad = Vec::new();
    let (mut worst_excess, mut worst_ring) = ((0.0f64, 0.0, 0.0), (f64::NEG_INFINITY, 0.0, 0.0));
    for &f in freqs {
        for &l in levels {
            let r = run(c, f, l, duration_s);
            if r.excess_db.abs() > worst_excess.0.abs() {
                worst_excess = (r.excess_db, f, l);
            }
            if r.ring_db > worst_ring.0 {
                worst_ring = (r.ring_db, f, l);
            }
            if r.excess_db.abs() > 0.5 || !r.excess_db.is_finite() {
                bad.push(format!("{f} Hz {l} dB: {:+.2} dB at {:.2} mm", r.excess_db, r.excess_place_m * 1e3));
            }
            if ring && (r.ring_db > -80.0 || !r.ring_db.is_finite()) {
                bad.push(format!("{f} Hz {l} dB: rings at {:.1} dB", r.ring_db));
            }
        }
    }
    let integrator = c.config().integrator;
    let ((e, ef, el), (g, gf, gl)) = (worst_excess, worst_ring);
    eprintln!(
        "{integrator:?}, {duration_s} s tones: largest |E| {e:+.2} dB ({ef} Hz, {el} dB SPL); \
         least ring-down {g:.1} dB ({gf} Hz, {gl} dB SPL)"
    );
    assert!(bad.is_empty(), "{integrator:?}: envelope beyond the tone's own or ringing: {}", bad.join("; "));
}

/// The FE-derived model (calibrated set) on the default model's grid, both integrators:
/// nothing sustained beyond the tone, and the ring-down. Before its partition was the BM's
/// own mass (the near-field fluid mass on it, `corti.fe_segments/1`), an apical oscillation at
/// 25–33 mm grew up to 46 dB above the tone once the MET saturated (from 0 dB SPL at 2 kHz,
/// 20 dB at 1 kHz; docs/active-model.md, "The FE-derived model").
#[test]
fn fe_derived_model_never_self_oscillates() {
    let freqs = [125.0, 250.0, 500.0, 700.0, 1000.0, 1400.0, 2000.0, 2800.0, 4000.0, 5600.0, 8000.0, 10000.0];
    let levels = [0.0, 10.0, 20.0, 30.0, 40.0, 60.0, 80.0, 100.0];
    check_grid_of(&mut fe_model(Integrator::Trapezoidal), &freqs, &levels, 0.3, true);
    check_grid_of(
        &mut fe_model(Integrator::Rk4),
        &[500.0, 1000.0, 2000.0, 4000.0],
        &[10.0, 20.0, 30.0, 40.0],
        0.3,
        false,
    );
    // Held for a second: where the heavy partition oscillated, and loud low tones.
    let mut c = fe_model(Integrator::Trapezoidal);
    check_grid_of(&mut c, &[1000.0, 2000.0, 3000.0], &[20.0, 30.0], 1.0, true);
    check_grid_of(&mut c, &[125.0, 250.0], &[90.0], 1.0, true);
}

/// The FE-derived model after loud low tones, clicks, noise and a two-tone complex: down by
/// 80 dB within 150 ms at every place.
#[test]
fn fe_derived_model_rings_down() {
    let mut c = fe_model(Integrator::Trapezoidal);
    let mut bad = Vec::new();
    for f in [125.0, 180.0, 250.0, 350.0, 500.0] {
        for l in [70.0, 90.0] {
            let r = run(&mut c, f, l, 0.3);
            eprintln!("{f} Hz {l} dB: {:.1} dB 150 ms after", r.ring_db);
            if r.ring_db > -80.0 || !r.ring_db.is_finite() {
                bad.push(format!("{f} Hz {l} dB: {:.1} dB", r.ring_db));
            }
        }
    }
    let gate = Gate { duration_s: 0.3, onset_s: RAMP_S, offset_s: RAMP_S };
    let sounds = [
        ("click 60 dB", Stimulus::click(60.0, 0.01), 0.0101),
        ("click 100 dB", Stimulus::click(100.0, 0.01), 0.0101),
        ("noise 70 dB", Stimulus::Noise { level_db_spl: 70.0, seed: 9, gate }, 0.3),
        (
            "1000 + 1200 Hz, 65/55 dB",
            Stimulus::TwoTone { frequency_hz: [1000.0, 1200.0], level_db_spl: [65.0, 55.0], gate },
            0.3,
        ),
    ];
    for (name, sound, end_s) in &sounds {
        let ring = ring_after(&mut c, sound, *end_s);
        eprintln!("{name}: {ring:.1} dB 150 ms after");
        if ring > -80.0 || !ring.is_finite() {
            bad.push(format!("{name}: {ring:.1} dB"));
        }
    }
    assert!(bad.is_empty(), "still ringing 150 ms after the sound: {}", bad.join("; "));
}

#[test]
fn no_self_oscillation_over_frequency_and_level_trapezoidal() {
    let freqs = [125.0, 250.0, 500.0, 700.0, 1000.0, 1400.0, 2000.0, 2800.0, 4000.0, 5600.0, 8000.0, 10000.0];
    let levels = [0.0, 10.0, 20.0, 30.0, 40.0, 60.0, 80.0, 100.0];
    check_grid(Integrator::Trapezoidal, &freqs, &levels, 0.3);
}

#[test]
fn no_self_oscillation_over_frequency_and_level_rk4() {
    check_grid(Integrator::Rk4, &[500.0, 1000.0, 2000.0, 3000.0, 4000.0], &[10.0, 20.0, 30.0, 40.0], 0.3);
}

/// Tones held for a second: where the rigid stapes oscillated hardest, and loud low tones,
/// which drive the slow apical fluid modes hardest.
#[test]
fn held_tones_stay_phase_locked() {
    check_grid(Integrator::Trapezoidal, &[1000.0, 2000.0, 3000.0], &[20.0, 30.0], 1.0);
    check_grid(Integrator::Trapezoidal, &[125.0, 250.0], &[90.0], 1.0);
}

/// The negative control: with the rigid stapes, a 3 kHz tone at 20–30 dB SPL sets off an apical
/// oscillation several dB above the tone's own peak and 8 mm or more apical of it, which rings
/// on after the tone; the test above would catch it.
#[test]
fn rigid_stapes_self_oscillates() {
    let mut c = model(Integrator::Trapezoidal, Stapes::Rigid);
    for level in [20.0, 30.0] {
        let r = run(&mut c, 3000.0, level, 0.3);
        assert!(r.excess_db > 3.0, "{level} dB: {:+.2} dB", r.excess_db);
        assert!(r.excess_place_m > 21e-3, "{level} dB: at {:.2} mm", r.excess_place_m * 1e3);
        assert!(r.ring_db > -80.0, "{level} dB: ring {:.1} dB", r.ring_db);
    }
}

/// Low tones at the levels between the main grid's (70 and 90 dB SPL), where the slowest
/// apical fluid modes are driven hardest: the response still falls by 80 dB within 150 ms.
/// Before the helicotrema was made lighter and less resistive, 125–350 Hz at 70–100 dB left
/// −73 to −78 dB (`docs/active-model.md`). Liu & Neely's model does not ring down
/// (`liu_neely_rings_on`).
#[test]
fn loud_low_tones_ring_down_by_80_db_in_150_ms() {
    ring_down(Stapes::MiddleEar, &[125.0, 180.0, 250.0, 350.0, 500.0], &[70.0, 90.0]);
}

/// The negative control of the ring-down: with a rigid stapes and an inviscid fluid a slow
/// apical fluid mode (≈ 10 Hz, −2.3 1/s) rings on after low tones.
#[test]
fn liu_neely_rings_on() {
    let mut c = model(Integrator::Trapezoidal, Stapes::Rigid);
    for f in [125.0, 250.0] {
        let r = run(&mut c, f, 0.0, 0.3);
        assert!(r.ring_db > -70.0, "{f} Hz: ring {:.1} dB", r.ring_db);
    }
}

/// Two-tone complexes drive nothing off their lattice: with `g = gcd(f1, f2)` every frequency
/// the nonlinear model can make from two tones (`m f1 + n f2`, distortion products of any
/// order) is a multiple of `g`, and a self-oscillation has no reason to be. Over 0.1–0.3 s of a
/// 0.3 s complex, at every 5th segment, the Hann-windowed spectrum of xi_r at the midpoints
/// `(k + 1/2) g` stays 40 dB below the largest lattice line anywhere. With Liu & Neely's
/// boundaries it does not (`two_tones_set_off_an_oscillation_with_a_rigid_stapes`).
#[test]
fn two_tones_drive_only_their_lattice() {
    let mut c = model(Integrator::Trapezoidal, Stapes::MiddleEar);
    let mut bad = Vec::new();
    for (f1, f2) in [(1000.0, 1200.0), (2000.0, 2400.0), (3000.0, 3300.0), (5000.0, 5500.0)] {
        for (l1, l2) in [(20.0, 20.0), (40.0, 40.0), (65.0, 55.0), (80.0, 80.0)] {
            let off = off_lattice_db(&mut c, [f1, f2], [l1, l2]);
            eprintln!("{f1} + {f2} Hz at {l1}/{l2} dB SPL: off-lattice {off:.1} dB");
            if off > -40.0 || !off.is_finite() {
                bad.push(format!("{f1} + {f2} Hz at {l1}/{l2} dB: {off:.1} dB"));
            }
        }
    }
    assert!(bad.is_empty(), "components off the two tones' lattice: {}", bad.join("; "));
}

/// The negative control: the rigid stapes, whose reflections let the model oscillate at the
/// apex after single tones, shows off-lattice components after a two-tone complex too.
#[test]
fn two_tones_set_off_an_oscillation_with_a_rigid_stapes() {
    let mut c = model(Integrator::Trapezoidal, Stapes::Rigid);
    let off = off_lattice_db(&mut c, [3000.0, 3300.0], [30.0, 30.0]);
    eprintln!("rigid stapes, 3000 + 3300 Hz at 30/30 dB SPL: off-lattice {off:.1} dB");
    assert!(off > -40.0, "rigid stapes: off-lattice {off:.1} dB");
}

/// The largest off-lattice spectral line of xi_r anywhere over the largest lattice line, dB
/// (see `two_tones_drive_only_their_lattice`).
fn off_lattice_db(cochlea: &mut Cochlea, frequency_hz: [f64; 2], level_db_spl: [f64; 2]) -> f64 {
    cochlea.reset();
    let dt = cochlea.dt_s();
    let gate = Gate { duration_s: 0.3, onset_s: RAMP_S, offset_s: RAMP_S };
    let sound = Stimulus::TwoTone { frequency_hz, level_db_spl, gate };
    let (from, to) = ((0.1 / dt).round() as usize, (0.3 / dt).round() as usize);
    let places: Vec<usize> = (0..cochlea.segments()).step_by(5).collect();
    let mut series = vec![Vec::with_capacity(to - from); places.len()];
    let win = (WINDOW_S / dt).round() as usize;
    let mut frames = Frames::new(cochlea.segments(), win);
    let mut input = vec![0.0; win];
    let mut done = 0;
    while done < to {
        let len = win.min(to - done);
        sound.render_into(cochlea.config().input, dt, (done + 1) as u64, &mut input[..len]).expect("sound");
        cochlea.step_block(&input[..len], &mut frames).expect("the model stays finite");
        for k in (0..len).filter(|k| done + k >= from) {
            let xi = frames.rl_displacement(k);
            for (s, &i) in series.iter_mut().zip(&places) {
                s.push(xi[i]);
            }
        }
        done += len;
    }
    let g = gcd(frequency_hz[0].round() as u64, frequency_hz[1].round() as u64) as f64;
    let n = to - from;
    let hann: Vec<f64> = (0..n).map(|k| 0.5 - 0.5 * (std::f64::consts::TAU * k as f64 / n as f64).cos()).collect();
    let (mut on, mut off) = (0.0f64, 0.0f64);
    // Lines at k g / 2 up to 12 kHz: even k on the lattice, odd k half-way between.
    for k in 1..=(24_000.0 / g) as usize {
        let w = std::f64::consts::TAU * k as f64 * g / 2.0 * dt;
        let (c, s) = (w.cos(), w.sin());
        for x in &series {
            let (mut re, mut im, mut pr, mut pi) = (0.0, 0.0, 1.0f64, 0.0f64);
            for (v, h) in x.iter().zip(&hann) {
                re += v * h * pr;
                im += v * h * pi;
                (pr, pi) = (pr * c - pi * s, pr * s + pi * c);
            }
            let a = re.hypot(im);
            if k % 2 == 0 {
                on = on.max(a);
            } else {
                off = off.max(a);
            }
        }
    }
    20.0 * (off / on).log10()
}

fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// Largest |xi_r| anywhere 150–160 ms after `end_s`, over the largest |xi_r| of the response
/// before that (a click's response peaks after the click), dB.
fn ring_after(cochlea: &mut Cochlea, sound: &Stimulus, end_s: f64) -> f64 {
    cochlea.reset();
    let dt = cochlea.dt_s();
    let n = cochlea.segments();
    let win = (WINDOW_S / dt).round() as usize;
    let end = (end_s / dt).round() as usize;
    let (from, to) = (end + (0.15 / dt).round() as usize, end + (0.16 / dt).round() as usize);
    let mut frames = Frames::new(n, win);
    let mut input = vec![0.0; win];
    let (mut during, mut after, mut done) = (0.0f64, 0.0f64, 0);
    while done < to {
        let len = win.min(to - done);
        sound.render_into(cochlea.config().input, dt, (done + 1) as u64, &mut input[..len]).expect("sound");
        cochlea.step_block(&input[..len], &mut frames).expect("the model stays finite");
        let top = (0..len).flat_map(|k| frames.rl_displacement(k).iter().map(|v| v.abs())).fold(0.0, f64::max);
        if done + len <= from {
            during = during.max(top);
        } else {
            after = after.max(top);
        }
        done += len;
    }
    20.0 * (after / during).log10()
}

/// Not only tones: after a click, a burst of noise, a two-tone complex and a chirp at
/// moderate levels the response also falls by 80 dB within 150 ms at every place.
#[test]
fn clicks_noise_two_tones_and_chirps_ring_down() {
    let gate = Gate { duration_s: 0.3, onset_s: RAMP_S, offset_s: RAMP_S };
    rings_down_after(&[
        ("click 60 dB", Stimulus::click(60.0, 0.01), 0.0101),
        ("noise 40 dB", Stimulus::Noise { level_db_spl: 40.0, seed: 7, gate }, 0.3),
        (
            "1000 + 1200 Hz, 65/55 dB",
            Stimulus::TwoTone { frequency_hz: [1000.0, 1200.0], level_db_spl: [65.0, 55.0], gate },
            0.3,
        ),
        (
            "2000 + 2440 Hz, 30/20 dB",
            Stimulus::TwoTone { frequency_hz: [2000.0, 2440.0], level_db_spl: [30.0, 20.0], gate },
            0.3,
        ),
        (
            "chirp 200-8000 Hz, 50 dB",
            Stimulus::Chirp { start_hz: 200.0, end_hz: 8000.0, level_db_spl: 50.0, gate },
            0.3,
        ),
    ]);
}

/// Loud clicks and noise. The OHCs' saturation turns part of a unipolar transient into a slow
/// drive of the apical fluid modes, so the tail grows faster than the level; with the slowest
/// mode at −80 1/s it still falls by 80 dB within 150 ms (with the earlier helicotrema, −47 1/s,
/// rectangular clicks of 80–100 dB SPL left −59 to −62 dB and 70 dB noise −72.5 dB).
#[test]
fn loud_clicks_and_noise_ring_down() {
    let gate = Gate { duration_s: 0.3, onset_s: RAMP_S, offset_s: RAMP_S };
    rings_down_after(&[
        ("click 80 dB", Stimulus::click(80.0, 0.01), 0.0101),
        ("click 100 dB", Stimulus::click(100.0, 0.01), 0.0101),
        ("noise 70 dB", Stimulus::Noise { level_db_spl: 70.0, seed: 8, gate }, 0.3),
    ]);
}

fn rings_down_after(sounds: &[(&str, Stimulus, f64)]) {
    let mut c = model(Integrator::Trapezoidal, Stapes::MiddleEar);
    let mut bad = Vec::new();
    for (name, sound, end_s) in sounds {
        let ring = ring_after(&mut c, sound, *end_s);
        eprintln!("{name}: {ring:.1} dB 150 ms after");
        if ring > -80.0 || !ring.is_finite() {
            bad.push(format!("{name}: {ring:.1} dB"));
        }
    }
    assert!(bad.is_empty(), "still ringing 150 ms after the sound: {}", bad.join("; "));
}

fn ring_down(stapes: Stapes, freqs: &[f64], levels: &[f64]) {
    let mut c = model(Integrator::Trapezoidal, stapes);
    let mut bad = Vec::new();
    for &f in freqs {
        for &l in levels {
            let r = run(&mut c, f, l, 0.3);
            eprintln!("{f} Hz {l} dB: {:.1} dB 150 ms after", r.ring_db);
            if r.ring_db > -80.0 || !r.ring_db.is_finite() {
                bad.push(format!("{f} Hz {l} dB: {:.1} dB", r.ring_db));
            }
        }
    }
    assert!(bad.is_empty(), "still ringing 150 ms after the tone: {}", bad.join("; "));
}
