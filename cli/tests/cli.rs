//! The `corti` command as a user runs it: JSON keys and values, figures, CSV, errors.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;
use std::process::Command;

fn corti(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_corti")).args(args).output().expect("corti runs")
}

fn json(args: &[&str]) -> serde_json::Value {
    let out = corti(args);
    assert!(out.status.success(), "corti {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

/// The JSON lines of a successful run's stdout (one object per tone).
fn json_lines(out: &std::process::Output) -> Vec<serde_json::Value> {
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|l| l.starts_with('{'))
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn scratch(name: &str) -> PathBuf {
    corti_testkit::scratch::dir("cli", name)
}

/// PNG signature and the IHDR width and height.
fn png_size(path: &std::path::Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{} is not a PNG", path.display());
    let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    (be(16), be(20))
}

#[test]
fn simulate_json_has_the_documented_keys_and_greenwood_place() {
    for f in ["600", "1000", "2500"] {
        let v = json(&["simulate", "--tone", f, "--level-db-spl", "0", "--duration", "0.025", "--json"]);
        for key in [
            "frequency_hz",
            "level_db_spl",
            "peak_place_m",
            "greenwood_place_m",
            "place_error_m",
            "peak_amplitude_m",
            "segments",
            "dt_s",
            "integrator",
        ] {
            assert!(v.get(key).is_some(), "missing {key}: {v}");
        }
        let err = v["place_error_m"].as_f64().unwrap();
        assert!(err.abs() < 0.5e-3, "{f} Hz: place error {err}");
        let gw = v["greenwood_place_m"].as_f64().unwrap();
        let f: f64 = f.parse().unwrap();
        let expect = 0.035 - 0.035 / 2.1 * (f / 165.4 + 0.88).log10();
        assert!((gw - expect).abs() < 1e-9);
        assert_eq!(v["segments"], 700);
        assert_eq!(v["integrator"], "trapezoidal");
    }
}

/// A tone above the base's characteristic frequency (20.7 kHz on the human map) has no
/// Greenwood place: the JSON says null (not a negative place) and stderr says why; the
/// model still runs and its peak lies on the cochlea.
#[test]
fn a_tone_outside_the_cochlea_has_no_greenwood_place() {
    for f in ["25000", "45000"] {
        let out = corti(&["simulate", "--tone", f, "--duration", "0.01", "--json"]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert!(v["greenwood_place_m"].is_null() && v["place_error_m"].is_null(), "{v}");
        let x = v["peak_place_m"].as_f64().unwrap();
        assert!((0.0..=0.035).contains(&x), "{v}");
        let why = String::from_utf8_lossy(&out.stderr);
        assert!(
            why.contains("above the base's characteristic frequency") && why.contains("outside the cochlea"),
            "{why}"
        );
    }
    // Just inside the base, the place is there and small.
    let v = json(&["simulate", "--tone", "20000", "--duration", "0.01", "--json"]);
    assert!(v["greenwood_place_m"].as_f64().is_some_and(|g| g > 0.0 && g < 0.5e-3), "{v}");
    // The FE box model likewise (it solves up to 30 kHz).
    let v = json(&["fe", "--freqs", "1000,25000", "--nx", "400", "--ny", "20", "--json"]);
    let rows = v["results"].as_array().unwrap();
    assert!(rows[0]["greenwood_place_m"].as_f64().is_some() && rows[0]["place_error_m"].as_f64().is_some(), "{v}");
    assert!(rows[1]["greenwood_place_m"].is_null() && rows[1]["place_error_m"].is_null(), "{v}");
}

#[test]
fn simulate_options_change_the_model() {
    let active = json(&["simulate", "--tone", "1000", "--json"]);
    let passive = json(&["simulate", "--tone", "1000", "--passive", "--json"]);
    let gain =
        20.0 * (active["peak_amplitude_m"].as_f64().unwrap() / passive["peak_amplitude_m"].as_f64().unwrap()).log10();
    assert!(gain > 30.0, "gain {gain} dB");
    assert_eq!(passive["met"], "off");
    let rk4 = json(&[
        "simulate",
        "--tone",
        "1000",
        "--integrator",
        "rk4",
        "--linear",
        "--segments",
        "500",
        "--dt",
        "5e-6",
        "--json",
    ]);
    assert_eq!(rk4["integrator"], "rk4");
    assert_eq!(rk4["met"], "linear");
    assert_eq!(rk4["segments"], 500);
    assert_eq!(rk4["dt_s"], 5e-6);
    assert!(rk4["place_error_m"].as_f64().unwrap().abs() < 0.5e-3);
    // Two threads step the same model: the same place and amplitude to rounding.
    let two = json(&["simulate", "--tone", "1000", "--threads", "2", "--json"]);
    assert_eq!((active["threads"].clone(), two["threads"].clone()), (1.into(), 2.into()));
    for key in ["peak_place_m", "peak_amplitude_m", "bm_peak_amplitude_m"] {
        let (a, b) = (active[key].as_f64().unwrap(), two[key].as_f64().unwrap());
        assert!((a - b).abs() <= 1e-9 * a.abs(), "{key}: {a} against {b}");
    }
}

#[test]
fn a_json_config_file_sets_any_parameter() {
    let dir = scratch("config");
    let good = dir.join("model.json");
    // A shorter place shift moves the low-level peaks basally by about the difference.
    std::fs::write(&good, r#"{"met": "boltzmann", "params": {"place_shift_m": 0.0011}}"#).unwrap();
    let shifted = json(&["simulate", "--tone", "1000", "--config", good.to_str().unwrap(), "--json"]);
    let default = json(&["simulate", "--tone", "1000", "--json"]);
    let moved = default["peak_place_m"].as_f64().unwrap() - shifted["peak_place_m"].as_f64().unwrap();
    assert!((0.5e-3..1.5e-3).contains(&moved), "moved {moved}");
    let bad = dir.join("bad.json");
    std::fs::write(&bad, r#"{"params": {"place_shift": 0.001}}"#).unwrap();
    let out = corti(&["simulate", "--tone", "1000", "--config", bad.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("place_shift"));
    std::fs::write(&bad, r#"{"params": {"met_resting_open_probability": 2}}"#).unwrap();
    let out = corti(&["simulate", "--tone", "1000", "--config", bad.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("met_resting_open_probability"));
    let out = corti(&["simulate", "--tone", "1000", "--config", good.to_str().unwrap(), "--linear"]);
    assert!(!out.status.success(), "--config excludes the other model options");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn plot_csv_and_figure_five_are_written() {
    let dir = scratch("files");
    let png = dir.join("profile.png");
    let csv = dir.join("profile.csv");
    let out = corti(&["simulate", "--tone", "2000", "--plot", png.to_str().unwrap(), "--csv", csv.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (w, h) = png_size(&png);
    assert!(w >= 800 && h >= 500);
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.starts_with("x_m,rl_amplitude_m,"));
    assert_eq!(text.lines().count(), 701);
    let fig = dir.join("fig");
    let out = corti(&["simulate", "--figure", "5", "--out", fig.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (w, h) = png_size(&fig.join("fig5.png"));
    assert!(w >= 1200 && h >= 500);
    // The left panel's data: three frequencies × 700 segments, normalised to at most 1.
    let left = std::fs::read_to_string(fig.join("fig5_left.csv")).unwrap();
    assert_eq!(left.lines().count(), 1 + 3 * 700);
    let max =
        left.lines().skip(1).map(|l| l.split(',').nth(2).unwrap().parse::<f64>().unwrap().abs()).fold(0.0, f64::max);
    assert!((max - 1.0).abs() < 1e-12);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_arguments_are_errors_that_name_the_field() {
    for (args, needle) in [
        (vec!["simulate", "--tone", "-5"], "--tone"),
        (vec!["simulate", "--tone", "80000"], "--tone"),
        (vec!["simulate", "--tone", "1000", "--segments", "3"], "segments"),
        (vec!["simulate", "--tone", "1000", "--dt", "0"], "dt_s"),
        // A bad dt is named as dt (its Nyquist bound would have blamed the tone), in short form.
        (vec!["simulate", "--tone", "1000", "--dt", "1e-2"], "`dt_s` = 0.01 is out of range"),
        (vec!["simulate", "--tone", "1000", "--dt", "1e-300"], "`dt_s` = 1e-300 is out of range"),
        // Steps are bounded: a small dt cannot ask for hours.
        (vec!["simulate", "--tone", "1000", "--dt", "1e-7", "--duration", "5"], "5e7 steps: at most 2e7"),
        (vec!["simulate", "--tone", "1000", "--duration", "0.001"], "duration"),
        (vec!["simulate", "--figure", "7"], "--figure"),
        (vec!["simulate", "--tone", "1000", "--threads", "3"], "--threads"),
        (
            vec!["simulate", "--tone", "1000", "--threads", "2", "--integrator", "rk4"],
            "threads 2 needs integrator trapezoidal",
        ),
        // Sound files draw nothing yet: refused, not silently ignored.
        (vec!["simulate", "--wav", "x.wav", "--plot", "x.png"], "--plot"),
        (vec!["simulate", "--bag", "b", "--csv", "x.csv"], "--csv"),
        (vec!["bench", "active", "--seconds", "-1"], "--seconds"),
        (vec!["levels", "--duration", "0.001"], "--duration"),
        (vec!["levels", "--freqs", "0"], "--freqs"),
        (vec!["levels", "--levels", "200"], "--levels"),
    ] {
        let out = corti(&args);
        assert!(!out.status.success(), "{args:?} should fail");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

/// `corti levels`: one JSON row per model and tone; at 30 dB SPL the 3 kHz tone lands within
/// 0.5 mm apical / 1.2 mm basal of Greenwood's place, where Liu & Neely's boundaries put it
/// more than 5 mm apical (their self-oscillation, which grows from rounding noise: over
/// durations of 0.28–0.32 s and 25–35 dB it lands 6.7–13.3 mm apical); the figure is a PNG.
#[test]
fn levels_reports_places_and_draws_them() {
    let dir = scratch("levels");
    let png = dir.join("levels.png");
    let out = corti(&[
        "levels",
        "--freqs",
        "3000",
        "--levels",
        "30",
        "--duration",
        "0.3",
        "--compare-liu-neely",
        "--json",
        "--plot",
        png.to_str().unwrap(),
    ]);
    let rows = json_lines(&out);
    assert_eq!(rows.len(), 2, "{rows:?}");
    let err = |model: &str| {
        let r = rows.iter().find(|r| r["model"] == model).unwrap();
        assert_eq!(r["frequency_hz"], 3000.0);
        r["place_error_m"].as_f64().unwrap()
    };
    let e = err("default");
    assert!((-1.2e-3..=0.5e-3).contains(&e), "default: {:.3} mm", e * 1e3);
    let ln = err("liu_neely_2010");
    assert!(ln > 5e-3, "Liu & Neely: {:.3} mm", ln * 1e3);
    assert_eq!(png_size(&png), (1100, 1200));
}

/// `--compare-fe` runs the FE-derived set beside the default (its 1 kHz place at 0 dB SPL
/// within 0.5 mm of Greenwood, as `model/tests/fe` requires); a missing set is named, and
/// one plot takes one comparison.
#[test]
fn levels_compares_the_fe_derived_model() {
    let set = concat!(env!("CARGO_MANIFEST_DIR"), "/../params/fe_human_700.json");
    let out =
        corti(&["levels", "--freqs", "1000", "--levels", "0", "--duration", "0.1", "--compare-fe", set, "--json"]);
    let rows = json_lines(&out);
    let fe = rows.iter().find(|r| r["model"] == "fe_derived").expect("an fe_derived row");
    let e = fe["place_error_m"].as_f64().unwrap();
    assert!(e.abs() < 0.5e-3, "FE-derived 1 kHz at 0 dB: {:.3} mm", e * 1e3);
    let missing = corti(&["levels", "--freqs", "1000", "--levels", "0", "--compare-fe", "/nonexistent/set.json"]);
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("/nonexistent/set.json"));
    let both = corti(&["levels", "--compare-fe", set, "--compare-liu-neely", "--plot", "/tmp/x.png"]);
    assert!(!both.status.success());
    assert!(String::from_utf8_lossy(&both.stderr).contains("not both"));
}

#[test]
fn bench_reports_rates_per_configuration() {
    let v = json(&["bench", "active", "--seconds", "0.01", "--json"]);
    let configs = v["configurations"].as_array().unwrap();
    // trapezoidal f64 and f32 on one thread and on two, rk4 f64; linear and Boltzmann; tone
    // and click; f64 and f32 frames.
    assert_eq!(configs.len(), 40);
    let single = configs.iter().filter(|c| c["precision"] == "f32").count();
    assert_eq!(single, 16);
    let two: Vec<_> = configs.iter().filter(|c| c["threads"] == 2).collect();
    assert_eq!(two.len(), 16);
    assert!(two.iter().all(|c| c["integrator"] == "trapezoidal" && c["cpu_time"] == false));
    assert!(configs.iter().filter(|c| c["precision"] == "f32").all(|c| c["integrator"] == "trapezoidal"));
    for c in configs {
        let rate = c["section_samples_per_s"].as_f64().unwrap();
        let rtf = c["real_time_factor"].as_f64().unwrap();
        assert!(rate > 0.0 && rtf > 0.0);
        // Both describe the same measurement: rate = N fs rtf.
        assert!((rate / (700.0 * 1e5 * rtf) - 1.0).abs() < 1e-9);
        // The step against the machine's floor (2 N dependent FMAs), measured in the same run.
        if let Some(floor) = v["floor_ns_per_step"].as_f64() {
            let fma = v["fma_latency_ns"].as_f64().unwrap();
            assert!(fma > 0.05 && fma < 50.0, "FMA latency {fma} ns");
            assert!((floor / (2.0 * 700.0 * fma) - 1.0).abs() < 1e-9);
            let step = c["ns_per_step"].as_f64().unwrap();
            assert!((c["floor_multiple"].as_f64().unwrap() * floor / step - 1.0).abs() < 1e-9);
        }
    }
    assert!(v["cpu_model"].is_string());
    let isa = v["instruction_set"].as_str().unwrap();
    assert!(["avx512", "avx2+fma", "portable"].contains(&isa), "instruction set {isa}");
}

#[test]
fn fe_json_has_results_mesh_and_figures() {
    let dir = scratch("fe");
    let export = dir.join("fe_set.json");
    let v = json(&[
        "fe",
        "--freqs",
        "300,1000,4000",
        "--nx",
        "250",
        "--ny",
        "20",
        "--json",
        "--plots",
        dir.to_str().unwrap(),
        "--export",
        export.to_str().unwrap(),
        "--segments",
        "500",
    ]);
    let results = v["results"].as_array().unwrap();
    assert_eq!(results.len(), 3);
    for r in results {
        for key in ["frequency_hz", "peak_place_m", "greenwood_place_m", "w_max_over_us", "relative_residual"] {
            assert!(r[key].is_number(), "missing {key}: {r}");
        }
        let err = r["peak_place_m"].as_f64().unwrap() - r["greenwood_place_m"].as_f64().unwrap();
        assert!(err.abs() < 0.5e-3, "{r}");
        assert!(r["relative_residual"].as_f64().unwrap() <= 1e-9);
    }
    assert_eq!(v["mesh"]["nx"], 250);
    assert!(v["mesh"]["unknowns"].as_u64().unwrap() > 10_000);
    for fig in ["fig1_bm_envelopes.png", "fig2_bm_displacement_velocity.png", "fig3_pressure.png"] {
        let (w, h) = png_size(&dir.join(fig));
        assert!(w >= 1000 && h >= 600, "{fig}: {w}×{h}");
    }
    // The export drives the active model.
    let s = json(&["simulate", "--tone", "1000", "--passive", "--fe-params", export.to_str().unwrap(), "--json"]);
    assert!(s["peak_place_m"].as_f64().unwrap() > 0.0);
}

#[test]
fn fe_bad_input_is_named() {
    let out = corti(&["fe", "--freqs", "0"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("frequency_hz"));
    let out = corti(&["fe", "--freqs", "300", "--nx", "40", "--ny", "4"]);
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success() && err.contains("too coarse") && err.contains("nx"), "{err}");
    let dir = scratch("fe-bad");
    let bad = dir.join("bad.json");
    std::fs::write(&bad, r#"{"schema": "corti.fe_segments/0"}"#).unwrap();
    let out = corti(&["simulate", "--tone", "1000", "--fe-params", bad.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success() && err.contains("bad.json"), "{err}");
    std::fs::write(&bad, r#"{"chamber_height_m": -1}"#).unwrap();
    let out = corti(&["fe", "--config", bad.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success() && err.contains("chamber_height_m"), "{err}");
    // A mesh inside the documented bounds whose model needs ~150 GB is refused with the
    // estimate, before it allocates (which aborted the process). Only where the machine does
    // not have that much free, which is every machine this runs on.
    let free_gb = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| {
            t.lines().find(|l| l.starts_with("MemAvailable:"))?.split_whitespace().nth(1)?.parse::<f64>().ok()
        })
        .map_or(0.0, |kib| kib * 1024.0 / 1e9);
    if free_gb < 100.0 {
        let out = corti(&["fe", "--freqs", "1000", "--nx", "20000", "--ny", "1000"]);
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        assert!(!out.status.success() && err.contains("needs at least") && err.contains("GB available"), "{err}");
    }
}

/// `corti simulate --wav`: a WAV of a tone (written by Python, 44.1 and 48 kHz, 16 bit) gives the
/// keys of `--tone`, its frequency and level back, and lands where the same tone does (the
/// tone run's phase-locked amplitude and the WAV run's last 10 ms window agree to 0.1 mm) and
/// within 0.5 mm of Greenwood.
#[test]
fn simulate_a_wav_file_like_a_tone() {
    let dir = scratch("wav");
    for (rate, f) in [("44100", 1000.0), ("48000", 2500.0)] {
        let wav = dir.join(format!("{rate}.wav"));
        let make = concat!(env!("CARGO_MANIFEST_DIR"), "/../tests/peers/make_wav.py");
        let st = Command::new("python3")
            .args([make, wav.to_str().unwrap(), "--rate", rate, "--freqs", &f.to_string(), "--seconds", "0.06"])
            .status()
            .unwrap();
        assert!(st.success());
        // 0.5 of full scale (88 dB SPL peak) at -78 dB: 10 dB SPL.
        let v = json(&["simulate", "--wav", wav.to_str().unwrap(), "--gain-db", "-78", "--json"]);
        let t = json(&["simulate", "--tone", &f.to_string(), "--level-db-spl", "10", "--duration", "0.06", "--json"]);
        let keys = |v: &serde_json::Value| v.as_object().unwrap().keys().cloned().collect::<Vec<_>>();
        assert_eq!(keys(&v), keys(&t));
        assert!((v["frequency_hz"].as_f64().unwrap() - f).abs() < 1.0, "{v}");
        assert!((v["level_db_spl"].as_f64().unwrap() - 10.0).abs() < 0.1, "{v}");
        let (pw, pt) = (v["peak_place_m"].as_f64().unwrap(), t["peak_place_m"].as_f64().unwrap());
        assert!((pw - pt).abs() < 0.1e-3, "{f} Hz: WAV {pw}, tone {pt}");
        assert!(v["place_error_m"].as_f64().unwrap().abs() < 0.5e-3, "{v}");
    }
    let out = corti(&["simulate", "--wav", dir.join("missing.wav").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("missing.wav") && err.contains("cannot open"), "{err}");
}

/// `corti neural --json`: one object with the three fibre types of the tone's CF channel, each
/// with its spontaneous rate and one onset, adapted rate and vector strength per level; the
/// adapted rates grow with level and a low-spontaneous fibre fires less at rest than a high
/// one; `--plot` writes its three figures. Bad levels are refused by name.
#[test]
fn neural_reports_three_fibre_types_per_level() {
    let dir = scratch("neural");
    let out = corti(&[
        "neural",
        "--tone",
        "1000",
        "--levels",
        "20:60:40",
        "--duration",
        "0.05",
        "--json",
        "--plot",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for png in ["rate_level.png", "psth.png", "vector_strength.png"] {
        let bytes = std::fs::read(dir.join(png)).unwrap();
        assert!(bytes.len() > 10_000 && bytes.starts_with(b"\x89PNG"), "{png}: {} bytes", bytes.len());
    }
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["levels_db_spl"], serde_json::json!([20.0, 60.0]));
    let cf = v["cf_hz"].as_f64().unwrap();
    assert!((cf / 1000.0 - 1.0).abs() < 0.02, "{cf}");
    let fibres = v["fibres"].as_array().unwrap();
    let types: Vec<&str> = fibres.iter().map(|f| f["type"].as_str().unwrap()).collect();
    assert_eq!(types, ["hsr", "msr", "lsr"]);
    for f in fibres {
        for key in ["onset_rate_per_s", "adapted_rate_per_s", "vector_strength"] {
            assert_eq!(f[key].as_array().unwrap().len(), 2, "{key}: {f}");
        }
        let a = &f["adapted_rate_per_s"];
        assert!(a[1].as_f64().unwrap() > a[0].as_f64().unwrap(), "{f}");
    }
    assert!(fibres[2]["spont_rate_per_s"].as_f64().unwrap() < fibres[0]["spont_rate_per_s"].as_f64().unwrap());
    let bad = corti(&["neural", "--tone", "1000", "--levels", "60:20:5"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--levels"), "{}", String::from_utf8_lossy(&bad.stderr));
    // Levels below 0 dB SPL, as a range that starts with a minus sign.
    let v = json(&["neural", "--tone", "1000", "--levels", "-20:-10:10", "--duration", "0.02", "--json"]);
    assert_eq!(v["levels_db_spl"], serde_json::json!([-20.0, -10.0]), "{v}");
}

/// `corti simulate --cochleagram --neurogram`: PNGs of a tone and of a WAV file (written by
/// Python, a 500 Hz tone in channel 0), at the documented sizes, listed in `files_written`; a
/// name that is not `.png` and a dynamic range out of bounds are refused by name before
/// anything runs.
#[test]
fn cochleagrams_and_neurograms_of_tones_and_wav_files_are_written() {
    let dir = scratch("pictures");
    let (cg, ng) = (dir.join("tone_cg.png"), dir.join("tone_ng.png"));
    let v = json(&[
        "simulate",
        "--tone",
        "2000",
        "--level-db-spl",
        "60",
        "--duration",
        "0.03",
        "--cochleagram",
        cg.to_str().unwrap(),
        "--neurogram",
        ng.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(v["files_written"], serde_json::json!([cg.to_str().unwrap(), ng.to_str().unwrap()]), "{v}");
    assert_eq!(png_size(&cg), (1400, 820));
    assert_eq!(png_size(&ng), (1400, 1380));
    let wav = dir.join("two.wav");
    let make = concat!(env!("CARGO_MANIFEST_DIR"), "/../tests/peers/make_wav.py");
    let st = Command::new("python3")
        .args([make, wav.to_str().unwrap(), "--rate", "16000", "--freqs", "500,3000", "--seconds", "0.05"])
        .status()
        .unwrap();
    assert!(st.success());
    let wcg = dir.join("wav_cg.png");
    let out = corti(&[
        "simulate",
        "--wav",
        wav.to_str().unwrap(),
        "--envelope",
        "bm",
        "--cochleagram",
        wcg.to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && text.contains("wrote"), "{text}{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(png_size(&wcg), (1400, 820));
    for (args, needle) in [
        (vec!["simulate", "--tone", "1000", "--cochleagram", "x.jpg"], "x.jpg"),
        (vec!["simulate", "--tone", "1000", "--cochleagram", "x.png", "--dynamic-range-db", "5"], "--dynamic-range-db"),
    ] {
        let out = corti(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(needle), "{args:?}: {err}");
    }
}

/// `corti simulate --save FILE.npz`: NumPy reads the archive back (`tests/peers/read_npz.py`)
/// with the documented arrays, shapes and units; the RL envelope of a held tone peaks where the
/// tone run's own phase-locked amplitude does, the high-spontaneous channel there fires well
/// above the median channel, and the pressure played is the tone's amplitude (60 dB SPL:
/// 0.02 Pa). The example `examples/python/plot_npz.py` plots it with matplotlib.
#[test]
fn saved_arrays_read_back_with_numpy() {
    let dir = scratch("npz");
    let npz = dir.join("tone.npz");
    let args = ["simulate", "--tone", "2000", "--level-db-spl", "60", "--duration", "0.05"];
    let v = json(&[&args[..], &["--save", npz.to_str().unwrap(), "--json"]].concat());
    assert_eq!(v["files_written"], serde_json::json!([npz.to_str().unwrap()]), "{v}");
    let read = Command::new("python3")
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/../tests/peers/read_npz.py"))
        .arg(&npz)
        .output()
        .unwrap();
    assert!(read.status.success(), "{}", String::from_utf8_lossy(&read.stderr));
    let r: serde_json::Value = serde_json::from_slice(&read.stdout).unwrap();
    let shape = |k: &str| r["arrays"][k]["shape"].clone();
    // 1 ms frames over 50 ms; 5 ms neural frames; one input value per 10 µs step.
    assert_eq!(shape("time_s"), serde_json::json!([50]), "{r}");
    assert_eq!(shape("place_m"), serde_json::json!([700]));
    assert_eq!(shape("cf_hz"), serde_json::json!([700]));
    assert_eq!(shape("rl_envelope_m"), serde_json::json!([50, 700]));
    assert_eq!(shape("bm_envelope_m"), serde_json::json!([50, 700]));
    for k in ["rate_hsr_per_s", "rate_msr_per_s", "rate_lsr_per_s"] {
        assert_eq!(shape(k), serde_json::json!([10, 100]), "{k}: {r}");
    }
    assert_eq!(shape("channel_cf_hz"), serde_json::json!([100]));
    assert_eq!(shape("input_pa"), serde_json::json!([5000]));
    assert!((r["sample_rate_hz"].as_f64().unwrap() - 1e5).abs() < 1e-6 && r["time_monotone"] == true, "{r}");
    let peak = r["envelope_peak_place_m"].as_f64().unwrap();
    let want = v["peak_place_m"].as_f64().unwrap();
    assert!((peak - want).abs() < 0.3e-3, "envelope peak {peak} m, tone run {want} m");
    let (at, median) = (r["hsr_at_peak_per_s"].as_f64().unwrap(), r["hsr_median_per_s"].as_f64().unwrap());
    assert!(at > 150.0 && at > 2.0 * median, "{r}");
    assert!((r["input_peak_pa"].as_f64().unwrap() / 0.02 - 1.0).abs() < 0.01, "{r}");
    let png = dir.join("tone_npz.png");
    let plot = Command::new("python3")
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/python/plot_npz.py"))
        .args([&npz, &png])
        .output()
        .unwrap();
    assert!(plot.status.success(), "{}", String::from_utf8_lossy(&plot.stderr));
    assert_eq!(&std::fs::read(&png).unwrap()[..4], b"\x89PNG");
    let out = corti(&["simulate", "--tone", "1000", "--save", "x.csv"]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("--save x.csv"));
}

/// A sound that ends in silence (a 1 kHz tone for 60 ms with 5 ms raised-cosine ramps, then
/// 100 ms of nothing): the last window is the silence, so `corti simulate --wav` also reports the loudest 10 ms window,
/// whose place is the tone's (within 0.5 mm of Greenwood's), and says so in its text.
#[test]
fn a_sound_ending_in_silence_reports_its_loudest_window() {
    let dir = scratch("silence");
    let wav = dir.join("tone_then_silence.wav");
    let script = "import math, struct, sys, wave\n\
        r = 16000\n\
        g = lambda t: min(1.0, math.sin(math.pi * min(t, 0.06 - t) / 0.01) ** 2 if min(t, 0.06 - t) < 0.005 else 1.0)\n\
        x = [0.3 * g(k / r) * math.sin(2 * math.pi * 1000 * k / r) if k < 0.06 * r else 0.0 for k in range(int(0.16 * r))]\n\
        w = wave.open(sys.argv[1], 'wb'); w.setnchannels(1); w.setsampwidth(2); w.setframerate(r)\n\
        w.writeframes(b''.join(struct.pack('<h', int(32767 * v)) for v in x)); w.close()\n";
    let st = Command::new("python3").args(["-c", script, wav.to_str().unwrap()]).status().unwrap();
    assert!(st.success());
    let v = json(&["simulate", "--wav", wav.to_str().unwrap(), "--gain-db", "-40", "--json"]);
    assert!(v["last_window_re_loudest_db"].as_f64().unwrap() < -40.0, "{v}");
    assert!(v["loudest_window_start_s"].as_f64().unwrap() < 0.06, "{v}");
    let level = 20.0 * (0.3f64 / 2e-5).log10() - 40.0;
    let t = json(&["simulate", "--tone", "1000", "--level-db-spl", &level.to_string(), "--duration", "0.06", "--json"]);
    let (place, want) = (v["loudest_peak_place_m"].as_f64().unwrap(), t["peak_place_m"].as_f64().unwrap());
    assert!((place - want).abs() < 0.2e-3, "loudest place {place} m, the tone's {want} m");
    let out = corti(&["simulate", "--wav", wav.to_str().unwrap(), "--gain-db", "-40"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && text.contains("below the loudest"), "{text}");
}

/// `--audiogram`: a flat 30 dB loss fitted to the model (the split in the JSON: at 1 kHz the
/// OHCs give the 30 dB within 1 dB, no IHC part) makes a 30 dB tone's response smaller than
/// the normal ear's; the normal run says null; bad audiograms name the field and bound.
#[test]
fn an_audiogram_is_fitted_reported_and_applied() {
    let args = ["simulate", "--tone", "1000", "--level-db-spl", "30", "--duration", "0.03", "--json"];
    let normal = json(&args);
    assert!(normal["audiogram"].is_null() && normal["hearing_loss"].is_null(), "{normal}");
    let npz = scratch("audiogram").join("impaired.npz");
    let npz_arg = npz.display().to_string();
    let impaired = json(&[&args[..], &["--audiogram", "1000:30", "--save", &npz_arg]].concat());
    // The arrays carry the loss applied: the OHC gain per segment, the IHC loss per channel,
    // and the fit's grid.
    let check = "import numpy as np, sys; a = np.load(sys.argv[1]); \
        assert a['ohc_gain'].shape == (700,) and 0 <= a['ohc_gain'].min() < 0.9 and a['ohc_gain'].max() <= 1, a['ohc_gain']; \
        assert a['channel_ihc_loss_db'].shape == (100,) and a['channel_ihc_loss_db'].min() >= 0; \
        g = list(a['audiogram_grid_hz']); k = g.index(1000.0); \
        assert abs(a['audiogram_ohc_db'][k] - 30) < 1 and a['audiogram_loss_db_hl'][k] == 30; print('ok')";
    let out = std::process::Command::new("python3").args(["-c", check]).arg(&npz).output().expect("python3 runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(impaired["audiogram"], "1000:30");
    let split = impaired["hearing_loss"]["split"].as_array().unwrap();
    let at_1k = split.iter().find(|s| s["frequency_hz"] == 1000.0).unwrap();
    assert_eq!(at_1k["on_audiogram"], true);
    let ohc = at_1k["ohc_db"].as_f64().unwrap();
    assert!((ohc - 30.0).abs() < 1.0 && at_1k["ihc_db"].as_f64().unwrap() < 1.0, "{at_1k}");
    assert!(impaired["hearing_loss"]["criterion_m"].as_f64().unwrap() > 0.0);
    let (n, i) = (normal["bm_peak_amplitude_m"].as_f64().unwrap(), impaired["bm_peak_amplitude_m"].as_f64().unwrap());
    assert!(i < 0.5 * n, "a 30 dB tone: normal {n:e} m, impaired {i:e} m");
    for (bad, needle) in [
        ("1000:200", "loss_db_hl"),
        ("1000:200", "0..=120"),
        ("1k:20", "not a number"),
        ("2000:10,1000:5", "frequency_hz"),
    ] {
        let out = corti(&["simulate", "--tone", "1000", "--audiogram", bad]);
        assert!(!out.status.success(), "{bad}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{bad}: {err}");
    }
}

/// `corti dpoae`: a point's JSON has the issue's keys and the level convention; a DP-gram and
/// an I/O function write their PNGs, the I/O its fitted slopes; bad input names the option.
#[test]
fn dpoae_reports_points_dp_grams_and_io_functions() {
    let out = corti(&["dpoae", "--f2", "2000", "--json"]);
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 1);
    let p = &lines[0];
    for key in
        ["f1_hz", "f2_hz", "fdp_hz", "ldp_db_spl", "noise_floor_db_spl", "snr_db", "steady", "present", "other_dp"]
    {
        assert!(!p[key].is_null(), "{key} missing: {p}");
    }
    assert_eq!(p["level_ref"], "20uPa_amplitude");
    assert_eq!(p["f1_hz"], 1640.0);
    assert_eq!(p["fdp_hz"], 1280.0);
    assert_eq!(p["scheme"], "rk4");
    assert!(p["other_dp"].as_array().unwrap().iter().any(|c| c["name"] == "3f1-2f2"));
    let dir = scratch("dpoae");
    let gram = dir.join("gram.png");
    let out = corti(&["dpoae", "--f2", "1000:2000:1/2oct", "--json", "--plot", gram.to_str().unwrap()]);
    let lines = json_lines(&out);
    let f2: Vec<f64> = lines.iter().map(|l| l["f2_hz"].as_f64().unwrap()).collect();
    assert_eq!(f2, [1000.0, 1420.0, 2000.0], "{f2:?}");
    assert_eq!(png_size(&gram), (900, 560));
    let io = dir.join("io.png");
    let out =
        corti(&["dpoae", "--f2", "3000", "--l2", "20:50:10", "--scissors", "--json", "--plot", io.to_str().unwrap()]);
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 5, "4 points and the fit");
    assert_eq!(lines[0]["l1_db_spl"], 47.0);
    assert!(lines[4]["io_fit"]["slope_low_db_per_db"].is_number(), "{}", lines[4]);
    assert_eq!(png_size(&io), (900, 560));
    for (args, needle) in [
        (&["dpoae", "--ratio", "3"][..], "ratio"),
        (&["dpoae", "--f2", "50"][..], "f2_hz"),
        (&["dpoae", "--f2", "1000:2000:1/4oct", "--l2", "20:40:10"][..], "not both"),
        (&["dpoae", "--l2", "x"][..], "--l2"),
    ] {
        let out = corti(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(needle), "{args:?}: {err}");
    }
}

/// `corti teoae`: one level's JSON has the click's calibration, the response, noise,
/// reproducibility and five half-octave bands with latencies, and states the conventions; an
/// I/O function writes its PNG and a level's response its own; bad input names the option.
#[test]
fn teoae_reports_levels_bands_and_latencies() {
    let out = corti(&["teoae", "--level", "80", "--json"]);
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 1);
    let p = &lines[0];
    for key in ["click_peak_to_peak_pa", "response_db_spl_rms", "noise_db_spl_rms", "reproducibility_pct", "window_s"] {
        assert!(p[key].is_number() || p[key].is_array(), "{key} missing: {p}");
    }
    assert!(p["level_ref"].as_str().unwrap().contains("peSPL"), "{p}");
    assert_eq!(p["scheme"], "rk4");
    assert_eq!(p["params"]["mode"], "nonlinear");
    let bands = p["bands"].as_array().unwrap();
    assert_eq!(bands.len(), 5);
    assert!(bands.iter().all(|b| b["latency_s"].as_f64().is_some_and(|t| t > 0.0 && t < 0.02)), "{p}");
    // 80 dB peSPL: p-p = 2 √2 · 20 µPa · 10^4.
    assert!((p["click_peak_to_peak_pa"].as_f64().unwrap() - 0.565_685).abs() < 1e-5, "{p}");
    let dir = scratch("teoae");
    let io = dir.join("io.png");
    let out = corti(&["teoae", "--level", "60:80:10", "--plot", io.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && text.contains("nonlinear mode") && text.lines().count() == 5, "{text}");
    assert_eq!(png_size(&io), (900, 540));
    let wave = dir.join("wave.png");
    let out = corti(&["teoae", "--mode", "linear", "--plot", wave.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(png_size(&wave), (900, 540));
    for (args, needle) in [
        (&["teoae", "--level", "120"][..], "level_db_pespl"),
        (&["teoae", "--frame", "0.5"][..], "frame_s"),
        (&["teoae", "--level", "x"][..], "--level"),
    ] {
        let out = corti(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(needle), "{args:?}: {err}");
    }
}

/// `corti dpoae --sources`: one JSON object per product whose shares add up to the recorded DP
/// (superposition, checked in the model's tests; here that the CLI reports it), one share per
/// segment; the text table and the PNG; a range refused.
#[test]
fn dpoae_sources_profile_one_point() {
    let dir = scratch("dpoae-sources");
    let png = dir.join("sources.png");
    let out = corti(&[
        "dpoae",
        "--f2",
        "3000",
        "--l2",
        "40",
        "--scissors",
        "--sources",
        "--json",
        "--plot",
        png.to_str().unwrap(),
    ]);
    let lines = json_lines(&out);
    let names: Vec<&str> = lines.iter().map(|l| l["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["2f1-f2", "3f1-2f2", "4f1-3f2", "2f2-f1"]);
    for l in &lines {
        let (m, e) = (l["measured_db_spl"].as_f64().unwrap(), l["explained_db_spl"].as_f64().unwrap());
        assert!((m - e).abs() < 0.2, "{m} vs {e}: {}", l["name"]);
        let c = l["coherence"].as_f64().unwrap();
        assert!(c > 0.0 && c <= 1.0, "{c}");
        assert_eq!(l["share_db_spl"].as_array().unwrap().len(), 700);
        assert_eq!(l["linearisation"], "working_point");
        assert_eq!(l["level_ref"], "20uPa_amplitude");
    }
    assert_eq!(png_size(&png), (1000, 560));
    let out = corti(&["dpoae", "--f2", "2000", "--sources", "--linearise", "rest"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && text.contains("about rest") && text.contains("coherence"), "{text}");
    let out = corti(&["dpoae", "--f2", "1000,2000", "--sources"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("--sources"), "{err}");
}

/// `corti … | head`: a reader that closes the pipe early ends the command with status 141 and no
/// panic (the JSON of `--sources` is some 160 KB, more than a pipe holds).
#[test]
fn a_closed_stdout_ends_the_command_quietly() {
    use std::io::Read;
    let mut child = Command::new(env!("CARGO_BIN_EXE_corti"))
        .args(["dpoae", "--f2", "2000", "--sources", "--json"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("corti runs");
    let mut first = [0u8; 100];
    child.stdout.take().expect("stdout").read_exact(&mut first).expect("some output");
    let out = child.wait_with_output().expect("corti ends");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(141), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

/// `corti fe --time-domain`: Fig. 4, the place × time picture and the steady-state JSON of a
/// tone (its steady envelope on the frequency-domain solution with the same damping, and on
/// Greenwood's place), and a click's wave moving apically.
#[test]
fn fe_time_domain_tone_and_click() {
    let dir = scratch("fe-time");
    let v = json(&[
        "fe",
        "--time-domain",
        "--tone",
        "1500",
        "--nx",
        "250",
        "--ny",
        "20",
        "--t-end",
        "0.006",
        "--snapshots",
        "0.001,0.003,0.006",
        "--plots",
        dir.to_str().unwrap(),
        "--json",
    ]);
    for key in [
        "frequency_hz",
        "steady_peak_place_m",
        "frequency_domain_peak_place_m",
        "steady_envelope_rel_error",
        "greenwood_place_m",
    ] {
        assert!(v[key].is_number(), "missing {key}: {v}");
    }
    assert_eq!(v["steady"], true, "{v}");
    let place = v["steady_peak_place_m"].as_f64().unwrap();
    let place_of_tone = place;
    assert!((place - v["frequency_domain_peak_place_m"].as_f64().unwrap()).abs() <= 0.2e-3, "{v}");
    assert!((place - v["greenwood_place_m"].as_f64().unwrap()).abs() <= 0.5e-3, "{v}");
    assert!(v["steady_envelope_rel_error"].as_f64().unwrap() <= 0.02, "{v}");
    assert_eq!(v["snapshots"].as_array().unwrap().len(), 3, "{v}");
    // The wave's peak moves toward its place while the tone builds up.
    let over_time = v["peak_place_over_time"].as_array().unwrap();
    assert!(over_time.len() >= 9, "{v}");
    let first = over_time[0]["place_m"].as_f64().unwrap();
    assert!(first < place - 2e-3, "the first period's peak {first} is not basal of {place}");
    for key in ["steps", "factor_s", "per_step_s", "simulated_ms_per_wall_s", "frequency_domain_solve_s"] {
        assert!(v["cost"][key].is_number(), "missing cost.{key}: {v}");
    }
    assert_eq!(v["damping_departure"].as_array().unwrap().len(), 6, "{v}");
    for png in ["fig4_travelling_wave.png", "fe_place_time.png", "fe_steady_envelope.png"] {
        let bytes = std::fs::read(dir.join(png)).unwrap_or_default();
        assert!(bytes.len() > 10_000 && bytes.starts_with(b"\x89PNG"), "{png}");
    }
    let v = json(&["fe", "--time-domain", "--click", "--nx", "250", "--ny", "20", "--t-end", "0.006", "--json"]);
    let at = v["peak_place_over_time"].as_array().unwrap();
    let place = |k: usize| at[k]["place_m"].as_f64().unwrap();
    assert!(place(at.len() - 1) > place(1) + 5e-3, "the click's wave does not travel: {v}");
    assert!(v["steady"].is_null() && v["cost"]["steps"] == 600, "{v}");
    // A WAV file of a 1.5 kHz sine (half of full scale, 1 Pa, at -60 dB: 27.96 dB SPL) moves
    // the BM as the same sine from the stimulus module does.
    let wav = dir.join("tone.wav");
    let make = concat!(env!("CARGO_MANIFEST_DIR"), "/../tests/peers/make_wav.py");
    let st = Command::new("python3")
        .args([make, wav.to_str().unwrap(), "--rate", "48000", "--freqs", "1500", "--seconds", "0.05"])
        .status()
        .unwrap();
    assert!(st.success());
    let args = ["fe", "--time-domain", "--nx", "250", "--ny", "20", "--t-end", "0.02", "--json", "--wav"];
    let w = json(&[&args[..], &[wav.to_str().unwrap(), "--gain-db", "-60"]].concat());
    let sine = dir.join("sine.json");
    let level = 20.0 * (0.5e-3f64 / 20e-6).log10();
    std::fs::write(
        &sine,
        format!(
            r#"{{"tone": {{"frequency_hz": 1500, "level_db_spl": {level}, "phase_rad": 0, "gate": {{"duration_s": 0.05, "onset_s": 0, "offset_s": 0}}}}}}"#
        ),
    )
    .unwrap();
    let j = json(&[&args[..9], &["--stimulus", sine.to_str().unwrap()]].concat());
    // Over the first 8 ms, before the apex's slow response to the sine's mean displacement
    // (an abrupt sine of velocity moves the stapes by V/ω on average) takes the maximum over.
    let at = |v: &serde_json::Value, k: usize, key: &str| v["peak_place_over_time"][k][key].as_f64().unwrap();
    for k in 3..16 {
        assert!((at(&w, k, "place_m") - at(&j, k, "place_m")).abs() <= 0.2e-3, "{k}: WAV {w}\nsine {j}");
        assert!(
            (at(&w, k, "displacement_m") / at(&j, k, "displacement_m") - 1.0).abs() <= 0.05,
            "{k}: WAV {w}\nsine {j}"
        );
    }
    assert!((at(&w, 15, "place_m") - place_of_tone).abs() <= 0.3e-3, "the sine's place against the tone's");
    // A chirp to 8 kHz gets a step that resolves 8 kHz by default.
    let chirp = dir.join("chirp.json");
    std::fs::write(
        &chirp,
        r#"{"chirp": {"start_hz": 200, "end_hz": 8000, "level_db_spl": 60, "gate": {"duration_s": 0.004, "onset_s": 0.001, "offset_s": 0.001}}}"#,
    )
    .unwrap();
    let c = json(&[
        "fe",
        "--time-domain",
        "--nx",
        "250",
        "--ny",
        "20",
        "--t-end",
        "0.004",
        "--json",
        "--stimulus",
        chirp.to_str().unwrap(),
    ]);
    assert!(c["dt_s"].as_f64().unwrap() <= 1.0 / (50.0 * 8000.0) * (1.0 + 1e-9), "{c}");
}

#[test]
fn fe_time_domain_bad_input_is_named() {
    let err = |args: &[&str]| {
        let out = corti(args);
        assert!(!out.status.success(), "{args:?} succeeded");
        String::from_utf8_lossy(&out.stderr).to_string()
    };
    let e = err(&["fe", "--time-domain", "--tone", "1000", "--dt", "1e-4"]);
    assert!(e.contains("dt_s") && e.contains("5.000e-5"), "{e}");
    let e = err(&["fe", "--time-domain", "--tone", "1000", "--spectral-radius", "1.2"]);
    assert!(e.contains("spectral_radius") && e.contains("0 <= spectral_radius <= 1"), "{e}");
    let e = err(&["fe", "--time-domain", "--tone", "2000", "--nx", "40", "--ny", "4"]);
    assert!(e.contains("too coarse") && e.contains("nx"), "{e}");
    let e = err(&["fe", "--time-domain"]);
    assert!(e.contains("--tone") && e.contains("--click"), "{e}");
    let e = err(&["fe", "--time-domain", "--tone", "1000", "--snapshots", "0.02"]);
    assert!(e.contains("--snapshots") && e.contains("0.01"), "{e}");
    let e = err(&["fe", "--time-domain", "--click", "--t-end", "10"]);
    assert!(e.contains("--t-end 10") && e.contains("MB of the BM"), "{e}");
    let e = err(&["fe", "--time-domain", "--wav", "/nonexistent/x.wav", "--t-end", "0.001"]);
    assert!(e.contains("x.wav"), "{e}");
}
