//! `corti teoae`: click-evoked otoacoustic emissions ([`corti_model::oae::teoae`]) at one
//! click level or over levels (an I/O function), as text, JSON lines and PNG.

use anyhow::{Context, Result};
use serde::Serialize;

use corti_model::oae::teoae::{measure, ClickMode, Teoae, TeoaeParams};

use crate::cli::{ClickModeArg, TeoaeArgs};
use crate::dpoae::{emission_config, middle_ear_name, Run};
use crate::figures::{line_plot, Curve, LinePlot};
use crate::neural::parse_range;

/// What every JSON object says about the levels.
const LEVEL_REF: &str = "click dB peSPL; response, noise and bands dB re 20uPa rms";

#[derive(Debug, Serialize)]
struct Point<'a> {
    #[serde(flatten)]
    teoae: &'a Teoae,
    #[serde(flatten)]
    run: Run,
}

/// Runs `corti teoae`.
pub fn run(a: &TeoaeArgs) -> Result<()> {
    let c = emission_config(&a.model, a.middle_ear)?;
    let levels = parse_range("--level", &a.level)?;
    let mode = match a.mode {
        ClickModeArg::Nonlinear => ClickMode::Nonlinear,
        ClickModeArg::Linear => ClickMode::Linear,
    };
    let mut results = Vec::with_capacity(levels.len());
    for &level in &levels {
        let p = TeoaeParams {
            level_db_pespl: level,
            mode,
            frame_s: a.frame,
            window_start_s: a.window_start,
            ..Default::default()
        };
        let t0 = std::time::Instant::now();
        let r = measure(&c, &p).with_context(|| format!("the TEOAE at {level} dB peSPL"))?;
        results.push((r, t0.elapsed().as_secs_f64()));
    }
    if let Some(path) = &a.plot {
        plot(path, a, &results)?;
    }
    let name = middle_ear_name(a.middle_ear);
    if a.json {
        for (teoae, wall) in &results {
            let point = Point { teoae, run: Run::new(&c, LEVEL_REF, a.middle_ear, *wall) };
            println!("{}", serde_json::to_string(&point)?);
        }
        return Ok(());
    }
    let window = results.first().map_or([0.0, 0.0], |r| r.0.window_s);
    println!(
        "TEOAEs in the ear canal ({name} middle ear), {} mode, analysed {:.1}–{:.1} ms after each click; \
         click dB peSPL, the rest dB re 20 µPa rms",
        mode.as_str(),
        window[0] * 1e3,
        window[1] * 1e3
    );
    println!("  click  p-p Pa  response  noise  repro %  | band levels dB at  1.0    1.4    2.0    2.8    4.0 kHz | latencies ms");
    for (t, _) in &results {
        let bands: Vec<String> = t.bands.iter().map(|b| format!("{:7.1}", b.response_db_spl_rms)).collect();
        let lat: Vec<String> = t.bands.iter().map(|b| format!("{:6.1}", b.latency_s * 1e3)).collect();
        println!(
            "  {:5.1} {:7.4} {:9.1} {:6.1} {:8.1}  | {} | {}",
            t.params.level_db_pespl,
            t.click_peak_to_peak_pa,
            t.response_db_spl_rms,
            t.noise_db_spl_rms,
            t.reproducibility_pct,
            bands.join(""),
            lat.join("")
        );
    }
    Ok(())
}

/// One level: the mean response of a frame against time, with the analysed part marked;
/// several: the I/O function of the response, the noise and the bands.
fn plot(path: &std::path::Path, a: &TeoaeArgs, results: &[(Teoae, f64)]) -> Result<()> {
    let name = middle_ear_name(a.middle_ear);
    let plot = if let [(t, _)] = results {
        let ms = |k: usize| k as f64 * t.dt_s * 1e3;
        let mpa = |x: &[f64]| -> Vec<(f64, f64)> { x.iter().enumerate().map(|(k, &v)| (ms(k + 1), v * 1e3)).collect() };
        let peak = t.response_band_pa.iter().fold(0.0f64, |m, v| m.max(v.abs())) * 1e3;
        LinePlot {
            title: format!(
                "TEOAE, {} mode, {:.0} dB peSPL click, {name} middle ear: {:.1} dB SPL rms",
                t.params.mode.as_str(),
                t.params.level_db_pespl,
                t.response_db_spl_rms
            ),
            x_label: "time after the click's onset (ms)".into(),
            y_label: "ear-canal pressure, mean of 4 frames (mPa)".into(),
            x_range: (0.0, t.window_s[1] * 1e3),
            y_range: (-1.2 * peak.max(1e-12), 1.2 * peak.max(1e-12)),
            curves: vec![Curve {
                label: "response (A + B) / 2, windowed, 0.5–5 kHz".into(),
                points: mpa(&t.response_band_pa),
                thin: false,
            }],
            markers: vec![(t.window_s[0] * 1e3, "analysis window starts".into())],
        }
    } else {
        let pts = |f: &dyn Fn(&Teoae) -> f64| results.iter().map(|(t, _)| (t.params.level_db_pespl, f(t))).collect();
        let mut curves = vec![
            Curve { label: "response, 0.5–5 kHz".into(), points: pts(&|t| t.response_db_spl_rms), thin: false },
            Curve {
                label: "noise (A − B) / 2, floored at −100".into(),
                points: pts(&|t| t.noise_db_spl_rms.max(-100.0)),
                thin: true,
            },
        ];
        for k in [0, 2, 4] {
            let centre = results[0].0.bands[k].centre_hz;
            curves.push(Curve {
                label: format!("{:.0} kHz half-octave band", centre / 1000.0),
                points: pts(&move |t| t.bands[k].response_db_spl_rms),
                thin: true,
            });
        }
        let ys: Vec<f64> = curves.iter().flat_map(|c| c.points.iter().map(|p| p.1)).filter(|v| v.is_finite()).collect();
        let (lo, hi) = ys.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
        let xs: Vec<f64> = results.iter().map(|r| r.0.params.level_db_pespl).collect();
        LinePlot {
            title: format!("TEOAE I/O, {} mode, {name} middle ear", results[0].0.params.mode.as_str()),
            x_label: "click level (dB peSPL)".into(),
            y_label: "level (dB SPL rms)".into(),
            x_range: (
                xs.iter().copied().fold(f64::INFINITY, f64::min),
                xs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            ),
            y_range: (lo - 5.0, hi + 5.0),
            curves,
            markers: vec![],
        }
    };
    line_plot(path, (900, 540), &plot)
}
