//! `corti levels`: the characteristic place against level, as the readout finds it.
//!
//! Each tone (2.5 ms raised-cosine onset) runs for `--duration`; the place is the peak of the
//! largest-|xi_r| envelope of the last 10 ms window ([`corti_model::place::locate`], the
//! readout's estimate), against Greenwood's place of the tone.

use anyhow::{bail, Context, Result};
use serde::Serialize;

use corti_model::active::{ActiveParams, Cochlea, CochleaConfig, Frames};
use corti_model::place::{locate, Envelope, WindowEnvelope};
use corti_model::stimulus::Stimulus;

use crate::cli::LevelsArgs;
use crate::figures::{line_plot, two_line_plots, Curve, LinePlot};
use crate::simulate::model_config;

/// The readout's window, s.
const WINDOW_S: f64 = 0.01;

/// One tone's place.
#[derive(Debug, Clone, Serialize)]
struct Row {
    model: &'static str,
    frequency_hz: f64,
    level_db_spl: f64,
    place_m: f64,
    greenwood_place_m: f64,
    place_error_m: f64,
}

/// The place of the last window of a tone of `duration_s` (m), or `None` if it has none.
fn place(cochlea: &mut Cochlea, frequency_hz: f64, level_db_spl: f64, duration_s: f64) -> Result<Option<f64>> {
    cochlea.reset();
    let dt = cochlea.dt_s();
    let n = cochlea.segments();
    let tone = Stimulus::tone(frequency_hz, level_db_spl, duration_s);
    let win = (WINDOW_S / dt).round().max(1.0) as usize;
    let total = (duration_s / dt).round() as usize;
    let mut frames = Frames::new(n, win);
    let mut input = vec![0.0; win];
    let mut envelope = WindowEnvelope::new(n, Envelope::PeakAbs);
    let mut done = 0;
    while done < total {
        let len = win.min(total - done);
        tone.render_into(cochlea.config().input, dt, (done + 1) as u64, &mut input[..len])?;
        cochlea.step_block(&input[..len], &mut frames)?;
        if done + len + win > total {
            for k in 0..len {
                envelope.push(frames.rl_displacement(k));
            }
        }
        done += len;
    }
    let e = envelope.take();
    let table = cochlea.segment_table();
    Ok(locate(&e, &table.x_m, -20.0).map(|p| p.peak.place_m))
}

/// Runs `corti levels`.
pub fn run(args: &LevelsArgs) -> Result<()> {
    if !(args.duration.is_finite() && args.duration >= 2.0 * WINDOW_S && args.duration <= 60.0) {
        bail!("--duration = {} is out of range: it must be >= 0.02 and <= 60 s", args.duration);
    }
    if let Some(f) = args.freqs.iter().find(|f| !(f.is_finite() && **f > 0.0 && **f <= 20_000.0)) {
        bail!("--freqs: {f} is out of range: each must be > 0 and <= 20000 Hz");
    }
    if let Some(l) = args.levels.iter().find(|l| !(l.is_finite() && (-40.0..=140.0).contains(*l))) {
        bail!("--levels: {l} is out of range: each must be >= -40 and <= 140 dB SPL");
    }
    if args.plot.is_some() && args.compare_liu_neely && args.compare_fe.is_some() {
        bail!("--plot draws one comparison: give --compare-liu-neely or --compare-fe, not both");
    }
    let config = model_config(&args.model)?;
    let mut models: Vec<(&'static str, CochleaConfig)> = vec![("default", config.clone())];
    if args.compare_liu_neely {
        let p = &config.params;
        let params = ActiveParams { segments: p.segments, dt_s: p.dt_s, ..ActiveParams::liu_neely_2010() };
        models.push(("liu_neely_2010", CochleaConfig { params, ..config.clone() }));
    }
    if let Some(file) = &args.compare_fe {
        let set = corti_io::fe_params::read_segments(file)?;
        let p = &config.params;
        let params = ActiveParams { dt_s: p.dt_s, ..ActiveParams::default() }.with_fe_segments(set);
        params.validate().with_context(|| format!("checking --compare-fe {}", file.display()))?;
        models.push(("fe_derived", CochleaConfig { params, ..config.clone() }));
    }
    let mut rows = Vec::new();
    for (name, cfg) in &models {
        let mut cochlea = Cochlea::new(cfg.clone())?;
        let gw = cfg.params.greenwood;
        for &f in &args.freqs {
            for &l in &args.levels {
                let Some(x) = place(&mut cochlea, f, l, args.duration)? else { continue };
                let row = Row {
                    model: name,
                    frequency_hz: f,
                    level_db_spl: l,
                    place_m: x,
                    greenwood_place_m: gw.place_m(f),
                    place_error_m: x - gw.place_m(f),
                };
                if args.json {
                    println!("{}", serde_json::to_string(&row)?);
                } else {
                    println!(
                        "{name:>15} {f:7.0} Hz {l:5.1} dB SPL: place {:7.3} mm, Greenwood {:7.3} mm, error {:+.3} mm",
                        x * 1e3,
                        row.greenwood_place_m * 1e3,
                        row.place_error_m * 1e3
                    );
                }
                rows.push(row);
            }
        }
    }
    if let Some(path) = &args.plot {
        // Each panel its own range: a self-oscillating model's errors would flatten the other.
        let range = |name: &str| {
            rows.iter()
                .filter(|r| r.model == name)
                .fold((-2.0f64, 1.0f64), |(a, b), r| (a.min(r.place_error_m * 1e3), b.max(r.place_error_m * 1e3)))
        };
        let x0 = args.levels.iter().copied().fold(f64::INFINITY, f64::min);
        let x1 = args.levels.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let panel = |name: &str, title: String| LinePlot {
            y_range: {
                let (lo, hi) = range(name);
                (lo - 0.5, hi + 0.5)
            },
            title,
            x_label: "level (dB SPL)".into(),
            y_label: "place − Greenwood (mm, + apical)".into(),
            x_range: (x0, x1.max(x0 + 1.0)),
            curves: args
                .freqs
                .iter()
                .map(|&f| Curve {
                    label: format!("{f} Hz"),
                    points: rows
                        .iter()
                        .filter(|r| r.model == name && r.frequency_hz == f)
                        .map(|r| (r.level_db_spl, r.place_error_m * 1e3))
                        .collect(),
                    thin: false,
                })
                .collect(),
            markers: Vec::new(),
        };
        let top = panel(
            "default",
            format!("Characteristic place against level: default ({} s tones, last 10 ms)", args.duration),
        );
        if args.compare_liu_neely {
            let bottom = panel("liu_neely_2010", "Liu & Neely's boundaries (rigid stapes, inviscid fluid)".into());
            two_line_plots(path, (1100, 1200), &top, &bottom)?;
        } else if let Some(file) = &args.compare_fe {
            let bottom = panel("fe_derived", format!("FE-derived model ({})", file.display()));
            two_line_plots(path, (1100, 1200), &top, &bottom)?;
        } else {
            line_plot(path, (1100, 650), &top)?;
        }
        println!("wrote {}", path.display());
    }
    Ok(())
}
