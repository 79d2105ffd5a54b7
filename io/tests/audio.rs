//! WAV files written by Python's `wave` module (and a hand-built float header), read back by
//! `corti_io::audio`: every sample format, channel choice, cuts, and each bad file named.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use std::process::Command;

use corti_io::audio::{read_wav, AudioError};

fn dir(test: &str) -> PathBuf {
    corti_testkit::scratch::dir("wav", test)
}

fn make(test: &str, name: &str, args: &[&str]) -> PathBuf {
    let out = dir(test).join(name);
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../tests/peers/make_wav.py");
    let st = Command::new("python3").arg(script).arg(&out).args(args).status().unwrap();
    assert!(st.success(), "make_wav.py {args:?}");
    out
}

/// Largest |x[n] − a sin(2π f (n + first) / rate)| relative to `a`.
fn error(x: &[f32], rate: f64, f: f64, a: f64, first: usize) -> f64 {
    x.iter()
        .enumerate()
        .map(|(n, &v)| (f64::from(v) - a * (2.0 * PI * f * (n + first) as f64 / rate).sin()).abs())
        .fold(0.0, f64::max)
        / a
}

#[test]
fn every_sample_format_reads_as_pascals() {
    // Quantisation bounds: half an LSB of each integer width, relative to the 0.5 amplitude.
    for (format, bound) in [("u8", 2.0 / 127.0), ("s16", 2e-4), ("s24", 1e-6), ("s32", 1e-6), ("f32", 1e-7)] {
        let p = make("formats", &format!("{format}.wav"), &["--rate", "48000", "--freqs", "1000", "--format", format]);
        let s = read_wav(&p, 0, 0.0, 0.0).unwrap();
        assert_eq!((s.sample_rate_hz(), s.pressure_pa().len()), (48_000, 4_800), "{format}");
        let e = error(s.pressure_pa(), 48_000.0, 1000.0, 0.5, 0);
        assert!(e < bound, "{format}: {e:.2e}");
    }
}

#[test]
fn channels_and_cuts() {
    let p = make("channels", "stereo.wav", &["--rate", "44100", "--freqs", "500,3000", "--seconds", "0.2"]);
    let left = read_wav(&p, 0, 0.0, 0.0).unwrap();
    let right = read_wav(&p, 1, 0.0, 0.0).unwrap();
    assert!(error(left.pressure_pa(), 44_100.0, 500.0, 0.5, 0) < 2e-4);
    assert!(error(right.pressure_pa(), 44_100.0, 3000.0, 0.5, 0) < 2e-4);
    // From 50 ms for 20 ms: 882 frames starting at frame 2205.
    let cut = read_wav(&p, 1, 0.05, 0.02).unwrap();
    assert_eq!(cut.pressure_pa().len(), 882);
    assert!(error(cut.pressure_pa(), 44_100.0, 3000.0, 0.5, 2205) < 2e-4);
    match read_wav(&p, 2, 0.0, 0.0) {
        Err(e @ AudioError::Channel { .. }) => assert!(e.to_string().contains("must be 0..=1"), "{e}"),
        other => panic!("{other:?}"),
    }
    assert!(matches!(read_wav(&p, 0, 0.5, 0.0), Err(AudioError::Sound { .. })));
}

fn message(p: &Path) -> String {
    let e = read_wav(p, 0, 0.0, 0.0).unwrap_err().to_string();
    assert!(e.contains(&p.display().to_string()), "the error names the file: {e}");
    e
}

#[test]
fn bad_files_say_what_is_wrong() {
    let d = dir("bad");
    assert!(message(&d.join("nope.wav")).contains("cannot open"));
    let mp3 = d.join("song.mp3");
    std::fs::write(&mp3, b"ID3\x04\x00\x00\x00\x00\x00\x00junk").unwrap();
    assert!(message(&mp3).contains("MP3"));
    let junk = d.join("junk.wav");
    std::fs::write(&junk, b"this is not a wav file at all").unwrap();
    assert!(message(&junk).contains("not a readable WAV"));
    let cut = make("bad", "cut.wav", &["--format", "s16", "--truncate", "1000"]);
    let e = message(&cut);
    assert!(e.contains("truncated") && e.contains("4410 frames"), "{e}");
    let slow = make("bad", "slow.wav", &["--rate", "800", "--freqs", "100"]);
    assert!(message(&slow).contains("sample_rate"));
    // A header with a rate of 0 is named as such (it was a duration of inf).
    let mut bytes = std::fs::read(&slow).unwrap();
    bytes[24..32].copy_from_slice(&[0; 8]); // sample rate and byte rate
    let zero = d.join("zero-rate.wav");
    std::fs::write(&zero, bytes).unwrap();
    let e = message(&zero);
    assert!(e.contains("`sample_rate` = 0 is out of range"), "{e}");
    // Not regular files: refused at once (a FIFO would block a reader forever, a device never
    // ends), also behind a symlink.
    let fifo = d.join("pipe.wav");
    assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    assert!(message(&fifo).contains("a FIFO (named pipe), not a regular file"));
    let zero = d.join("zero.wav");
    std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
    assert!(message(&zero).contains("a device, not a regular file"));
    assert!(message(&d).contains("a folder, not a regular file"));
    std::fs::remove_dir_all(d).ok();
}

/// The one sound loader: a WAV file's length from its header; a playback cut at the start
/// offset, at the model's rate; errors that name the file.
#[test]
fn a_sound_source_plays_the_cut_it_is_asked_for() {
    use corti_io::source::{SoundSource, SourceError};
    use corti_model::sound::PlaybackSpec;
    let p = make("source", "tone.wav", &["--rate", "44100", "--freqs", "1000", "--seconds", "0.3"]);
    let source = SoundSource::Wav(p.clone());
    assert!((source.duration_s().unwrap() - 0.3).abs() < 1e-9);
    let spec = PlaybackSpec { start_offset_s: 0.1, ..Default::default() };
    // 0.2 s left at 100 kHz.
    let playback = source.playback(0, 100_000.0, &spec).unwrap();
    assert!((playback.samples() as f64 - 20_000.0).abs() <= 2.0, "{}", playback.samples());
    let loud = PlaybackSpec { gain_db: 500.0, ..Default::default() };
    match source.playback(0, 100_000.0, &loud) {
        Err(e @ SourceError::Playback { .. }) => {
            let text = e.to_string();
            assert!(text.contains("tone.wav") && text.contains("gain_db"), "{text}");
        }
        other => panic!("{other:?}"),
    }
    let missing = SoundSource::Wav(p.with_file_name("nope.wav"));
    assert!(missing.duration_s().unwrap_err().to_string().contains("nope.wav"));
    assert_eq!(missing.flag(), "--wav");
}
