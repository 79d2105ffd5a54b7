//! `corti neural`: the auditory-nerve fibres of the channel whose CF is a tone, against level
//! ([`corti_model::neural::tone_at_cf`]).

use anyhow::{bail, Context, Result};
use serde::Serialize;

use corti_model::neural::{tone_at_cf, FibreType};

use crate::cli::NeuralArgs;
use crate::simulate::model_config;

/// Levels from `FROM:TO:STEP` (inclusive) or a comma-separated list, dB SPL.
pub fn parse_levels(spec: &str) -> Result<Vec<f64>> {
    let num = |t: &str| t.trim().parse::<f64>().with_context(|| format!("--levels: {t:?} is not a number"));
    let levels = if spec.contains(':') {
        let parts: Vec<&str> = spec.split(':').collect();
        let [from, to, step] = parts.as_slice() else { bail!("--levels {spec:?}: give FROM:TO:STEP") };
        let (from, to, step) = (num(from)?, num(to)?, num(step)?);
        if !(step > 0.0 && step.is_finite() && from.is_finite() && to.is_finite() && to >= from) {
            bail!("--levels {spec:?}: STEP must be > 0 and TO >= FROM");
        }
        let n = ((to - from) / step + 1e-9).floor() as usize + 1;
        if n > 200 {
            bail!("--levels {spec:?}: {n} levels, at most 200");
        }
        (0..n).map(|i| from + step * i as f64).collect()
    } else {
        spec.split(',').map(num).collect::<Result<Vec<_>>>()?
    };
    if levels.is_empty() || levels.len() > 200 {
        bail!("--levels {spec:?}: give 1 to 200 levels");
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
