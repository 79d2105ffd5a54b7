//! Mutation fuzzing of the file readers (`corti_testkit::fuzz`): WAV files of every sample
//! format, MCAP and sqlite3 bags of each audio message type, and their `metadata.yaml`, each
//! mutated and read back through the loaders the CLI and the stimulus node use. A reader must
//! return (an error names the file) and never panic.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use corti_io::source::SoundSource;
use corti_model::sound::PlaybackSpec;
use corti_testkit::fuzz;

fn peer(script: &str) -> String {
    format!("{}/../tests/peers/{script}", env!("CARGO_MANIFEST_DIR"))
}

fn python(script: &str, out: &Path, args: &[&str]) {
    let st = Command::new("python3").arg(peer(script)).arg(out).args(args).status().unwrap();
    assert!(st.success(), "{script} {args:?} (pip install rosbags numpy)");
}

/// Loads `source` as the stimulus node would (channel 0, resampled to 100 kHz, at most 50 ms).
fn load(source: &SoundSource) {
    let spec = PlaybackSpec { duration_s: 0.05, ..Default::default() };
    let _ = source.playback(0, 100_000.0, &spec);
    let _ = source.duration_s();
}

#[test]
fn the_wav_reader_never_panics() {
    let dir = corti_testkit::scratch::fresh("fuzz", "wav");
    let mut seeds = Vec::new();
    for (k, format) in ["u8", "s16", "s24", "s32", "f32"].iter().enumerate() {
        let wav = dir.join(format!("seed{k}.wav"));
        let freqs = if k % 2 == 0 { "1000" } else { "1000,2000" };
        python("make_wav.py", &wav, &["--format", format, "--rate", "16000", "--seconds", "0.005", "--freqs", freqs]);
        seeds.push(std::fs::read(&wav).unwrap());
    }
    let case = dir.join("case.wav");
    fuzz::run("wav", &seeds, fuzz::cases(2000), |b| {
        std::fs::write(&case, b).unwrap();
        load(&SoundSource::Wav(case.clone()));
    });
    std::fs::remove_dir_all(dir).ok();
}

/// The storage file of a bag folder made by `make_bag.py`.
fn storage_file(bag: &Path) -> PathBuf {
    std::fs::read_dir(bag)
        .unwrap()
        .filter_map(|e| Some(e.ok()?.path()))
        .find(|p| p.extension().is_some_and(|x| x == "mcap" || x == "db3"))
        .unwrap()
}

#[test]
fn the_bag_readers_never_panic() {
    let dir = corti_testkit::scratch::fresh("fuzz", "bag");
    for (storage, kinds, cases) in
        [("mcap", ["drivers", "typed", "stapes"], 600), ("sqlite3", ["drivers", "typed", "stapes"], 150)]
    {
        let mut seeds = Vec::new();
        for kind in kinds {
            let bag = dir.join(format!("{storage}-{kind}"));
            python("make_bag.py", &bag, &["--storage", storage, "--type", kind, "--seconds", "0.01"]);
            seeds.push(std::fs::read(storage_file(&bag)).unwrap());
        }
        let ext = if storage == "mcap" { "mcap" } else { "db3" };
        let case = dir.join(format!("case.{ext}"));
        fuzz::run(&format!("bag {storage}"), &seeds, fuzz::cases(cases), |b| {
            std::fs::write(&case, b).unwrap();
            load(&SoundSource::Bag { path: case.clone(), topic: None });
        });
    }
    // metadata.yaml of a bag folder.
    let bag = dir.join("mcap-drivers");
    let yaml = bag.join("metadata.yaml");
    let seed = std::fs::read(&yaml).unwrap();
    fuzz::run("metadata.yaml", &[seed], fuzz::cases(800), |b| {
        std::fs::write(&yaml, b).unwrap();
        load(&SoundSource::Bag { path: bag.clone(), topic: None });
    });
    std::fs::remove_dir_all(dir).ok();
}
