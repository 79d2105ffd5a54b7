//! `corti neural`: the auditory-nerve fibres of the channel whose CF is a tone, against level
//! ([`corti_model::neural::tone_at_cf`]).

use anyhow::{bail, Context, Result};
use serde::Serialize;

use corti_model::neural::{tone_at_cf, FibreType, ToneResponse, PSTH_BIN_S};

use crate::cli::NeuralArgs;
use crate::figures::{line_plot, Curve, LinePlot};
use crate::simulate::model_config;

/// Levels from `FROM:TO:STEP` (inclusive) or a comma-separated list, dB SPL.
pub fn parse_levels(spec: &str) -> Result<Vec<f64>> {
    parse_range("--levels", spec)
}

/// Values of option `flag` from `FROM:TO:STEP` (inclusive) or a comma-separated list.
pub fn parse_range(flag: &str, spec: &str) -> Result<Vec<f64>> {
    let num = |t: &str| t.trim().parse::<f64>().with_context(|| format!("{flag}: {t:?} is not a number"));
    let levels = if spec.contains(':') {
        let parts: Vec<&str> = spec.split(':').collect();
        let [from, to, step] = parts.as_slice() else { bail!("{flag} {spec:?}: give FROM:TO:STEP") };
        let (from, to, step) = (num(from)?, num(to)?, num(step)?);
        if !(step > 0.0 && step.is_finite() && from.is_finite() && to.is_finite() && to >= from) {
            bail!("{flag} {spec:?}: STEP must be > 0 and TO >= FROM");
        }
        let n = ((to - from) / step + 1e-9).floor() as usize + 1;
        if n > 200 {
            bail!("{flag} {spec:?}: {n} values, at most 200");
        }
        (0..n).map(|i| from + step * i as f64).collect()
    } else {
        spec.split(',').map(num).collect::<Result<Vec<_>>>()?
    };
    if levels.is_empty() || levels.len() > 200 {
        bail!("{flag} {spec:?}: give 1 to 200 values");
    }
    Ok(levels)
}

#[derive(Debug, Serialize)]
struct Fibre<'a> {
    #[serde(rename = "type")]
    fibre: &'static str,
    spont_rate_per_s: f64,
    onset_rate_per_s: &'a [f64],
    adapted_rate_per_s: &'a [f64],
    vector_strength: &'a [f64],
    recovery_rate_per_s: &'a [f64],
    psth_per_s: &'a [Vec<f64>],
}

#[derive(Debug, Serialize)]
struct Report<'a> {
    frequency_hz: f64,
    cf_hz: f64,
    segment: usize,
    duration_s: f64,
    levels_db_spl: &'a [f64],
    psth_bin_s: f64,
    fibres: Vec<Fibre<'a>>,
}

/// Runs `corti neural`.
pub fn run(a: &NeuralArgs) -> Result<()> {
    let levels = parse_levels(&a.levels)?;
    let config = model_config(&a.model)?;
    let r = tone_at_cf(&config, a.tone, &levels, a.duration).context("corti neural")?;
    let report = Report {
        frequency_hz: r.frequency_hz,
        cf_hz: r.cf_hz,
        segment: r.segment,
        duration_s: r.duration_s,
        levels_db_spl: &r.levels_db_spl,
        psth_bin_s: corti_model::neural::PSTH_BIN_S,
        fibres: r
            .fibres
            .iter()
            .map(|f| Fibre {
                fibre: f.fibre.name(),
                spont_rate_per_s: f.spont_rate_per_s,
                onset_rate_per_s: &f.onset_rate_per_s,
                adapted_rate_per_s: &f.adapted_rate_per_s,
                vector_strength: &f.vector_strength,
                recovery_rate_per_s: &f.recovery_rate_per_s,
                psth_per_s: &f.psth_per_s,
            })
            .collect(),
    };
    if let Some(dir) = &a.plot {
        plots(dir, &r)?;
    }
    if a.json {
        println!("{}", serde_json::to_string(&report)?);
        return Ok(());
    }
    println!(
        "Auditory-nerve fibres at segment {} (CF {:.0} Hz) for a {:.0} Hz tone of {} s; rates in spikes/s",
        r.segment, r.cf_hz, r.frequency_hz, r.duration_s
    );
    for (t, f) in FibreType::ALL.iter().zip(&r.fibres) {
        println!("{}: spontaneous {:.2}", t.name(), f.spont_rate_per_s);
        println!("   dB SPL    onset  adapted  vector strength  after the tone");
        for (i, l) in r.levels_db_spl.iter().enumerate() {
            println!(
                "   {l:6.1} {:8.1} {:8.1} {:16.3} {:15.2}",
                f.onset_rate_per_s[i], f.adapted_rate_per_s[i], f.vector_strength[i], f.recovery_rate_per_s[i]
            );
        }
    }
    Ok(())
}

/// `rate_level.png`, `psth.png` and `vector_strength.png` in `dir`.
fn plots(dir: &std::path::Path, r: &ToneResponse) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("--plot {}", dir.display()))?;
    let levels = &r.levels_db_spl;
    let lo = levels.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = levels.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let x_range = if hi > lo { (lo, hi) } else { (lo - 5.0, hi + 5.0) };
    let curve = |label: String, ys: &[f64], thin: bool| Curve {
        label,
        points: levels.iter().copied().zip(ys.iter().copied()).collect(),
        thin,
    };
    let top = |v: &mut dyn Iterator<Item = f64>| v.fold(0.0, f64::max) * 1.1 + 1.0;
    let mut curves = Vec::new();
    for f in &r.fibres {
        curves.push(curve(format!("{} adapted", f.fibre.name()), &f.adapted_rate_per_s, false));
        curves.push(curve(format!("{} onset", f.fibre.name()), &f.onset_rate_per_s, true));
    }
    let y_max = top(&mut r.fibres.iter().flat_map(|f| f.onset_rate_per_s.iter().copied()));
    line_plot(
        &dir.join("rate_level.png"),
        (900, 600),
        &LinePlot {
            title: format!("Rate against level at CF {:.0} Hz ({:.0} Hz tone)", r.cf_hz, r.frequency_hz),
            x_label: "level (dB SPL)".into(),
            y_label: "rate (spikes/s)".into(),
            x_range,
            y_range: (0.0, y_max),
            curves,
            markers: Vec::new(),
        },
    )?;
    let last = levels.len() - 1;
    let psth: Vec<Curve> = r
        .fibres
        .iter()
        .map(|f| Curve {
            label: f.fibre.name().into(),
            points: f.psth_per_s[last]
                .iter()
                .enumerate()
                .map(|(i, &v)| ((i as f64 + 0.5) * PSTH_BIN_S * 1e3, v))
                .collect(),
            thin: false,
        })
        .collect();
    let t_max = r.fibres[0].psth_per_s[last].len() as f64 * PSTH_BIN_S * 1e3;
    let y_max = top(&mut r.fibres.iter().flat_map(|f| f.psth_per_s[last].iter().copied()));
    line_plot(
        &dir.join("psth.png"),
        (900, 600),
        &LinePlot {
            title: format!("PSTH, {:.0} dB SPL, 1 ms bins", levels[last]),
            x_label: "time from the tone's start (ms)".into(),
            y_label: "rate (spikes/s)".into(),
            x_range: (0.0, t_max),
            y_range: (0.0, y_max),
            curves: psth,
            markers: vec![(r.duration_s * 1e3, "tone ends".into())],
        },
    )?;
    let vs: Vec<Curve> = r.fibres.iter().map(|f| curve(f.fibre.name().into(), &f.vector_strength, false)).collect();
    line_plot(
        &dir.join("vector_strength.png"),
        (900, 600),
        &LinePlot {
            title: format!("Phase locking to {:.0} Hz", r.frequency_hz),
            x_label: "level (dB SPL)".into(),
            y_label: "vector strength".into(),
            x_range,
            y_range: (0.0, 1.0),
            curves: vs,
            markers: Vec::new(),
        },
    )?;
    Ok(())
}
