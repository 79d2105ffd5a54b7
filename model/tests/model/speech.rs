//! Speech through the active cochlea: after a spoken sentence (espeak-ng, 2.8 s, 10–80 dB SPL)
//! the response falls by 80 dB within 150 ms at every place, as after tones; Liu & Neely's
//! boundaries ring on (the negative control).
//!
//! Open (ignored test): during the sentence the nonlinear model's largest |xi_r| exceeds the
//! linear model's for the same input by up to 28 dB (10–40 dB SPL), during and after loud
//! fricatives, at 400–1000 Hz near 20–25 mm. It is not a self-oscillation (two-tone
//! complexes drive nothing off their lattice, `self_oscillation.rs`) but distortion products
//! of the saturated MET, amplified at their own places (see docs/active-model.md, "Speech").

use corti_model::active::{ActiveParams, Cochlea, CochleaConfig, Frames, Met};
use std::sync::OnceLock;

use corti_model::sound::{Playback, PlaybackSpec, Sound};

const SENTENCE: &str = "The quick brown fox jumps over the lazy dog";
const WINDOW_S: f64 = 0.01;
const RING_S: f64 = 0.16;

/// The sentence as spoken by espeak-ng (installed by `.ci/run`): sample rate and samples
/// scaled to unit RMS over the whole sentence, its pauses included, its trailing silence not. Spoken once per test process.
fn spoken() -> &'static (u32, Vec<f64>) {
    static SPOKEN: OnceLock<(u32, Vec<f64>)> = OnceLock::new();
    SPOKEN.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("corti-speech-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let wav = dir.join("sentence.wav");
        let status = std::process::Command::new("espeak-ng")
            .arg("-w")
            .arg(&wav)
            .arg(SENTENCE)
            .status()
            .expect("espeak-ng (apt install espeak-ng; .ci/run installs it)");
        assert!(status.success(), "espeak-ng failed");
        let (rate, mut samples) = pcm16_mono(&std::fs::read(&wav).unwrap());
        let _ = std::fs::remove_dir_all(&dir);
        // espeak-ng ends the file with silence: cut it after the last sample within 60 dB of
        // the largest, so the ring-down is timed from the end of the speech itself.
        let top = samples.iter().fold(0.0f64, |a, &s| a.max(s.abs()));
        let last = samples.iter().rposition(|&s| s.abs() > 1e-3 * top).unwrap_or(0);
        samples.truncate(last + 1);
        let rms = (samples.iter().map(|&s| s * s).sum::<f64>() / samples.len() as f64).sqrt();
        (rate, samples.iter().map(|&s| s / rms).collect())
    })
}

/// The sentence in pascals at `level_db_spl` (RMS over the whole file).
pub(super) fn sentence(level_db_spl: f64) -> Sound {
    let (rate, unit) = spoken();
    let scale = 20e-6 * 10f64.powf(level_db_spl / 20.0);
    Sound::new(*rate, unit.iter().map(|&s| (s * scale) as f32).collect()).unwrap()
}

/// Sample rate and samples (full scale 1) of a 16-bit PCM mono RIFF/WAVE file.
fn pcm16_mono(b: &[u8]) -> (u32, Vec<f64>) {
    assert!(b.len() > 12 && &b[0..4] == b"RIFF" && &b[8..12] == b"WAVE", "not a WAVE file");
    let u16_at = |i: usize| u16::from_le_bytes([b[i], b[i + 1]]);
    let u32_at = |i: usize| u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    let (mut i, mut rate, mut data) = (12, 0, None);
    while i + 8 <= b.len() {
        let (id, len) = (&b[i..i + 4], u32_at(i + 4) as usize);
        let body = i + 8;
        let end = (body + len).min(b.len());
        if id == b"fmt " {
            assert_eq!((u16_at(body), u16_at(body + 2), u16_at(body + 14)), (1, 1, 16), "16-bit PCM mono");
            rate = u32_at(body + 4);
        } else if id == b"data" {
            data = Some(&b[body..end]);
        }
        i = body + len + (len & 1);
    }
    let data = data.expect("a data chunk");
    (rate, data.chunks_exact(2).map(|c| f64::from(i16::from_le_bytes([c[0], c[1]])) / 32768.0).collect())
}

/// Per 10 ms window, the largest |xi_r| anywhere (m), through the sentence and `RING_S` after.
fn window_maxima(params: &ActiveParams, met: Met, sound: &Sound) -> (Vec<f64>, usize) {
    let mut c = Cochlea::new(CochleaConfig { params: params.clone(), met, ..Default::default() }).unwrap();
    let dt = c.dt_s();
    let play =
        Playback::new(sound, (1.0 / dt).round(), &PlaybackSpec { ramp_s: 2.5e-3, ..Default::default() }).unwrap();
    let win = (WINDOW_S / dt).round() as usize;
    let total = play.samples() as usize + (RING_S / dt).round() as usize;
    let mut frames = Frames::new(c.segments(), win);
    let mut input = vec![0.0; win];
    let mut out = Vec::new();
    let mut done = 0;
    while done < total {
        let len = win.min(total - done);
        play.render_velocity_into(done as u64, &mut input[..len]);
        c.step_block(&input[..len], &mut frames).expect("the model stays finite");
        out.push((0..len).flat_map(|k| frames.rl_displacement(k).iter().map(|v| v.abs())).fold(0.0, f64::max));
        done += len;
    }
    (out, play.samples() as usize / win)
}

/// The largest excess (dB) of the nonlinear model's window maxima over the linear model's,
/// over windows where the linear response is within 60 dB of its largest, and the ring-down:
/// the largest |xi_r| 150–160 ms after the sentence over the largest during it, dB.
fn excess_and_ring(params: &ActiveParams, level_db_spl: f64, linear_0db: &[f64]) -> (f64, f64) {
    let (nl, end) = window_maxima(params, Met::Boltzmann, &sentence(level_db_spl));
    let scale = 10f64.powf(level_db_spl / 20.0);
    let top = linear_0db.iter().fold(0.0f64, |a, &v| a.max(v)) * scale;
    let excess = nl
        .iter()
        .zip(linear_0db)
        .take(end)
        .filter(|(_, &l)| l * scale > 1e-3 * top)
        .map(|(&n, &l)| 20.0 * (n / (l * scale)).log10())
        .fold(f64::NEG_INFINITY, f64::max);
    let during = nl[..end].iter().fold(0.0f64, |a, &v| a.max(v));
    let ring_from = end + (0.15 / WINDOW_S).round() as usize;
    let after = nl[ring_from..].iter().fold(0.0f64, |a, &v| a.max(v));
    (excess, 20.0 * (after / during).log10())
}

/// After the sentence the response falls by 80 dB within 150 ms at every level.
#[test]
fn speech_rings_down_by_80_db_in_150_ms() {
    rings_down(&ActiveParams::default());
}

/// The same for the FE-derived model (the repository's calibrated set).
#[test]
fn speech_rings_down_in_the_fe_derived_model() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../params/fe_human_700.json");
    let set = serde_json::from_str(&std::fs::read_to_string(path).expect("the FE set")).expect("a valid set");
    rings_down(&ActiveParams::default().with_fe_segments(set));
}

fn rings_down(params: &ActiveParams) {
    let (linear, _) = window_maxima(params, Met::Linear, &sentence(0.0));
    let mut bad = Vec::new();
    for level in [10.0, 30.0, 50.0, 80.0] {
        let (_, ring) = excess_and_ring(params, level, &linear);
        eprintln!("{level} dB SPL: {ring:.1} dB 150 ms after the sentence");
        if ring > -80.0 || !ring.is_finite() {
            bad.push(format!("{level} dB SPL: {ring:.1} dB 150 ms after the sentence"));
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("; "));
}

/// The negative control: with Liu & Neely's boundaries the sentence leaves the response
/// ringing 150 ms later (timed from the end of the speech, its trailing silence cut).
#[test]
fn speech_rings_on_with_liu_neely_boundaries() {
    let params = ActiveParams::liu_neely_2010();
    let (linear, _) = window_maxima(&params, Met::Linear, &sentence(0.0));
    // At 80 dB SPL: −32.5 dB (−67.6, −81.5 and −49.1 dB at 10, 30 and 50 dB SPL).
    let (_, ring) = excess_and_ring(&params, 80.0, &linear);
    assert!(ring > -80.0, "Liu & Neely: {ring:.1} dB 150 ms after the sentence");
}

/// The compressive MET never drives more than the linear model (within 0.5 dB) in any 10 ms
/// window of the sentence. Open: see the module doc.
#[test]
#[ignore = "open: during loud fricatives the MET distortion products exceed the linear response by up to 28 dB"]
fn speech_never_drives_more_than_the_linear_model() {
    let params = ActiveParams::default();
    let (linear, _) = window_maxima(&params, Met::Linear, &sentence(0.0));
    let mut bad = Vec::new();
    for level in [10.0, 20.0, 30.0, 40.0, 60.0, 80.0] {
        let (excess, _) = excess_and_ring(&params, level, &linear);
        if excess > 0.5 || !excess.is_finite() {
            bad.push(format!("{level} dB SPL: {excess:+.2} dB above the linear model"));
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("; "));
}
