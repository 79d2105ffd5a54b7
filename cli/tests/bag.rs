//! rosbag2 bags written by the independent `rosbags` package (PyPI), read back by
//! `corti simulate --bag`: both storages, every audio message type, channels, bare files, and
//! each bad bag named.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;
use std::process::Command;

fn dir(test: &str) -> PathBuf {
    corti_testkit::scratch::fresh("bag", test)
}

fn peer(script: &str) -> String {
    format!("{}/../tests/peers/{script}", env!("CARGO_MANIFEST_DIR"))
}

/// Writes a bag (a folder) with `make_bag.py`.
fn make_bag(out: &PathBuf, args: &[&str]) {
    let st = Command::new("python3").arg(peer("make_bag.py")).arg(out).args(args).status().unwrap();
    assert!(st.success(), "make_bag.py {args:?} (pip install rosbags numpy)");
}

fn simulate(args: &[&str]) -> Result<serde_json::Value, String> {
    let out = Command::new(env!("CARGO_BIN_EXE_corti")).arg("simulate").args(args).arg("--json").output().unwrap();
    if out.status.success() {
        Ok(serde_json::from_slice(&out.stdout).unwrap())
    } else {
        Err(String::from_utf8_lossy(&out.stderr).into_owned())
    }
}

fn f64_of(v: &serde_json::Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or(f64::NAN)
}

/// A 1 kHz tone at 10 dB SPL (0.5 Pa at -78 dB) as each type in each storage: the same
/// frequency, level and place as the same tone from a WAV file.
#[test]
fn every_audio_type_in_both_storages_plays_like_the_wav() {
    let d = dir("types");
    let wav = d.join("tone.wav");
    let st = Command::new("python3")
        .arg(peer("make_wav.py"))
        .arg(&wav)
        .args(["--rate", "48000", "--freqs", "1000", "--seconds", "0.06", "--format", "f32"])
        .status()
        .unwrap();
    assert!(st.success());
    let reference = simulate(&["--wav", wav.to_str().unwrap(), "--gain-db", "-78"]).unwrap();
    for storage in ["mcap", "sqlite3"] {
        for (kind, format) in [
            ("drivers", "S16LE"),
            ("drivers", "S32LE"),
            ("drivers", "F32LE"),
            ("plain", "F32LE"),
            ("typed", "S16LE"),
            ("stapes", "F32LE"),
        ] {
            let bag = d.join(format!("{storage}-{kind}-{format}"));
            make_bag(&bag, &["--storage", storage, "--type", kind, "--format", format, "--freqs", "1000,3000"]);
            let v = simulate(&["--bag", bag.to_str().unwrap(), "--gain-db", "-78"])
                .unwrap_or_else(|e| panic!("{storage} {kind}: {e}"));
            let what = format!("{storage} {kind} {format}: {v}");
            assert!((f64_of(&v, "frequency_hz") - 1000.0).abs() < 0.5, "{what}");
            assert!((f64_of(&v, "level_db_spl") - f64_of(&reference, "level_db_spl")).abs() < 0.05, "{what}");
            assert!((f64_of(&v, "peak_place_m") - f64_of(&reference, "peak_place_m")).abs() < 0.02e-3, "{what}");
            assert_eq!(v["steps"], reference["steps"], "{what}");
        }
    }
    // The second channel, and the bag's bare storage file instead of its folder.
    let bag = d.join("mcap-drivers-S16LE");
    let right = simulate(&["--bag", bag.to_str().unwrap(), "--channel", "1", "--gain-db", "-78"]).unwrap();
    // A bag's pictures, as a WAV file's.
    let png = d.join("bag_cochleagram.png");
    let v = simulate(&["--bag", bag.to_str().unwrap(), "--cochleagram", png.to_str().unwrap()]).unwrap();
    assert_eq!(v["files_written"], serde_json::json!([png.to_str().unwrap()]), "{v}");
    assert_eq!(&std::fs::read(&png).unwrap()[..4], b"\x89PNG");
    assert!((f64_of(&right, "frequency_hz") - 3000.0).abs() < 0.5, "{right}");
    let typed = d.join("sqlite3-typed-S16LE");
    let right = simulate(&["--bag", typed.to_str().unwrap(), "--channel", "1", "--gain-db", "-78"]).unwrap();
    assert!((f64_of(&right, "frequency_hz") - 3000.0).abs() < 0.5, "{right}");
    for (folder, file) in
        [("mcap-drivers-S16LE", "mcap-drivers-S16LE_0.mcap"), ("sqlite3-drivers-S16LE", "sqlite3-drivers-S16LE.db3")]
    {
        let found: Vec<PathBuf> = std::fs::read_dir(d.join(folder)).unwrap().map(|e| e.unwrap().path()).collect();
        let bare = found
            .iter()
            .find(|p| p.extension().is_some_and(|e| e == "mcap" || e == "db3"))
            .unwrap_or_else(|| panic!("{file}: {found:?}"));
        let v = simulate(&["--bag", bare.to_str().unwrap(), "--gain-db", "-78"]).unwrap();
        assert!((f64_of(&v, "peak_place_m") - f64_of(&reference, "peak_place_m")).abs() < 0.02e-3, "{v}");
    }
    std::fs::remove_dir_all(d).ok();
}

#[test]
fn bad_bags_say_what_is_wrong() {
    let d = dir("bad");
    let expect = |path: &PathBuf, extra: &[&str], words: &[&str]| {
        let mut args = vec!["--bag", path.to_str().unwrap()];
        args.extend_from_slice(extra);
        let e = simulate(&args).expect_err("must fail");
        for w in words {
            assert!(e.contains(w), "{path:?} {extra:?}: {e:?} lacks {w:?}");
        }
    };
    expect(&d.join("nope"), &[], &["cannot read", "nope"]);
    let no_info = d.join("no-info");
    make_bag(&no_info, &["--no-info"]);
    expect(&no_info, &[], &["AudioInfo", "no-info"]);
    let mp3 = d.join("mp3");
    make_bag(&mp3, &["--coding", "mp3"]);
    expect(&mp3, &[], &["mp3", "not supported"]);
    let ok = d.join("ok");
    make_bag(&ok, &[]);
    expect(
        &ok,
        &["--bag-topic", "/camera"],
        &["has no topic /camera", "/audio/audio [audio_common_msgs/msg/AudioDataStamped]"],
    );
    expect(&ok, &["--channel", "3"], &["channel 3 is out of range"]);
    let junk = d.join("junk.db3");
    std::fs::write(&junk, b"not a database at all, not even close").unwrap();
    expect(&junk, &[], &["junk.db3", "not a readable rosbag2 bag"]);
    let junk = d.join("junk.mcap");
    std::fs::write(&junk, b"\x89MCAP0\r\nnot really").unwrap();
    expect(&junk, &[], &["junk.mcap", "not a readable rosbag2 bag"]);
    // A rate the resampler cannot take (below 1 kHz).
    let slow = d.join("slow");
    make_bag(&slow, &["--rate", "800", "--freqs", "100"]);
    expect(&slow, &[], &["slow", "sample_rate", "800"]);
    let other = d.join("notes.txt");
    std::fs::write(&other, b"hello").unwrap();
    expect(&other, &[], &["a bag is a folder with metadata.yaml"]);
    // metadata.yaml may name only files inside the bag folder, each once.
    let storage = std::fs::read_dir(&ok)
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .find(|n| n.ends_with(".mcap") || n.ends_with(".db3"))
        .unwrap();
    let id = if storage.ends_with(".mcap") { "mcap" } else { "sqlite3" };
    let outside = d.join("outside.mcap");
    std::fs::copy(ok.join(&storage), &outside).unwrap();
    for (name, files, words) in [
        ("climbs", "[\"../outside.mcap\"]".to_string(), vec!["relative_file_paths", "../outside.mcap", "no `..`"]),
        ("absolute", format!("[\"{}\"]", outside.display()), vec!["relative_file_paths", "no absolute path"]),
        ("twice", format!("[\"{storage}\", \"{storage}\"]"), vec!["relative_file_paths", "twice"]),
        ("linked", "[\"link.mcap\"]".to_string(), vec!["link.mcap", "leads out of the bag folder"]),
    ] {
        let bag = d.join(name);
        std::fs::create_dir_all(&bag).unwrap();
        std::fs::copy(ok.join(&storage), bag.join(&storage)).unwrap();
        std::os::unix::fs::symlink(&outside, bag.join("link.mcap")).unwrap();
        let yaml =
            format!("rosbag2_bagfile_information:\n  storage_identifier: {id}\n  relative_file_paths: {files}\n");
        std::fs::write(bag.join("metadata.yaml"), yaml).unwrap();
        expect(&bag, &[], &words);
    }
    // Chunk CRCs: a bag whose chunks carry their true CRC plays; one whose CRC does not match
    // its records (bytes changed after writing) is refused, naming the file.
    for (name, mode) in [("crc-good", "good"), ("crc-bad", "bad")] {
        let bag = d.join(name);
        make_bag(&bag, &["--storage", "mcap"]);
        let file = std::fs::read_dir(&bag)
            .unwrap()
            .filter_map(|e| Some(e.ok()?.path()))
            .find(|p| p.extension().is_some_and(|x| x == "mcap"))
            .unwrap();
        let st = Command::new("python3").arg(peer("set_mcap_crc.py")).arg(&file).arg(mode).status().unwrap();
        assert!(st.success());
        if mode == "good" {
            assert!(simulate(&["--bag", bag.to_str().unwrap()]).is_ok(), "{name}");
        } else {
            expect(&bag, &[], &[".mcap", "CRC"]);
        }
    }
    // An info that says 0 channels (or 200) is refused, naming the field, for both variants.
    for (name, kind, said) in [("zero-ch", "drivers", "0"), ("many-ch", "drivers", "200"), ("zero-typed", "typed", "0")]
    {
        let bag = d.join(name);
        make_bag(&bag, &["--type", kind, "--info-channels", said]);
        expect(&bag, &[], &[&format!("channels = {said} is out of range"), "1..=64"]);
    }
    // A metadata.yaml that is a device (or a FIFO) is refused at once, by name.
    let zero = d.join("zero");
    std::fs::create_dir_all(&zero).unwrap();
    std::os::unix::fs::symlink("/dev/zero", zero.join("metadata.yaml")).unwrap();
    expect(&zero, &[], &["metadata.yaml", "a device, not a regular file"]);
    std::fs::remove_dir_all(d).ok();
}

/// A truncated MCAP bag (a recorder that died, a copy cut short) plays what came before the
/// damage: every complete chunk, sample for sample the start of the whole bag's sound. A
/// truncated sqlite3 bag either plays a prefix in the same way or is refused, naming the file.
#[test]
fn a_truncated_bag_plays_what_came_before_the_cut() {
    let d = dir("truncated");
    for storage in ["mcap", "sqlite3"] {
        let bag = d.join(storage);
        // 24 s of 48 kHz S16 mono: rosbags writes MCAP chunks of 1 MiB, so this is three.
        make_bag(&bag, &["--storage", storage, "--seconds", "24"]);
        let full = corti_io::bag::read_sound(&bag, None, 0).unwrap();
        let ext = if storage == "mcap" { "mcap" } else { "db3" };
        let file = std::fs::read_dir(&bag)
            .unwrap()
            .filter_map(|e| e.ok().map(|e| e.path()))
            .find(|p| p.extension().is_some_and(|x| x == ext))
            .unwrap();
        let bytes = std::fs::read(&file).unwrap();
        std::fs::write(&file, &bytes[..bytes.len() * 3 / 4]).unwrap();
        match corti_io::bag::read_sound(&bag, None, 0) {
            Ok(part) => {
                let (n, m) = (part.pressure_pa().len(), full.pressure_pa().len());
                assert!(n >= m / 3 && n < m, "{storage}: {n} of {m} samples");
                assert_eq!(part.pressure_pa(), &full.pressure_pa()[..n], "{storage}: not the start of the sound");
                assert_eq!(part.sample_rate_hz(), full.sample_rate_hz());
            }
            Err(e) => {
                assert_eq!(storage, "sqlite3", "a truncated MCAP bag must play its complete chunks: {e}");
                assert!(e.to_string().contains(&file.display().to_string()), "{e}");
            }
        }
    }
    std::fs::remove_dir_all(d).ok();
}
