//! `corti dpoae`: distortion-product otoacoustic emissions ([`corti_model::oae`]) at one point,
//! over `f2` (a DP-gram) or over `L2` (an I/O function), as text, JSON lines and PNG.

use anyhow::{bail, Context, Result};
use serde::Serialize;

use corti_model::active::{CochleaConfig, Integrator, Stapes, TwoPort};
use corti_model::greenwood::Greenwood;
use corti_model::oae::{
    c64, fit_io, measure, scissors_l1_db_spl, source_profile, Dpoae, DpoaeParams, IoFit, Linearisation, SourceProfile,
};
use corti_model::stimulus::pa_to_db_spl;

use crate::cli::{DpoaeArgs, LineariseArg, MiddleEarArg};
use crate::figures::{line_plot, Curve, LinePlot};
use crate::neural::parse_range;
use crate::simulate::model_config;

/// What every JSON object says about the levels.
const LEVEL_REF: &str = "20uPa_amplitude";

/// `f2` values: one number, a list, or `FROM:TO:1/Noct` (`FROM · 2^(k/N)` up to `TO`).
pub fn parse_f2(spec: &str) -> Result<Vec<f64>> {
    let parts: Vec<&str> = spec.split(':').collect();
    if let [from, to, step] = parts.as_slice() {
        if let Some(per) = step.trim().strip_prefix("1/").and_then(|s| s.strip_suffix("oct")) {
            let num = |t: &str| t.trim().parse::<f64>().with_context(|| format!("--f2: {t:?} is not a number"));
            let (from, to, per) = (num(from)?, num(to)?, num(per)?);
            if !(from > 0.0 && to >= from && (1.0..=48.0).contains(&per) && to.is_finite()) {
                bail!("--f2 {spec:?}: give FROM > 0, TO >= FROM and 1/N oct with N from 1 to 48");
            }
            let n = ((to / from).log2() * per + 1e-9).floor() as usize + 1;
            if n > 200 {
                bail!("--f2 {spec:?}: {n} values, at most 200");
            }
            return Ok((0..n).map(|k| from * 2f64.powf(k as f64 / per)).collect());
        }
        if step.trim().ends_with("oct") {
            bail!("--f2 {spec:?}: an octave step is written 1/N oct with N from 1 to 48, e.g. 1000:6000:1/4oct");
        }
    }
    parse_range("--f2", spec)
}

/// The model of `a` with the two-port middle ear it names.
fn config(a: &DpoaeArgs) -> Result<CochleaConfig> {
    emission_config(&a.model, a.middle_ear)
}

/// The model of `model` for an emission: the two-port middle ear `middle_ear`, and the RK4
/// integrator unless the options name one (its emissions are converged at 10 µs).
pub fn emission_config(model: &crate::cli::ModelArgs, middle_ear: MiddleEarArg) -> Result<CochleaConfig> {
    let mut c = model_config(model)?;
    if model.integrator.is_none() && model.config.is_none() {
        c.integrator = Integrator::Rk4;
    }
    c.params.stapes = Stapes::TwoPort;
    c.params.two_port = match middle_ear {
        MiddleEarArg::TwoPort => {
            TwoPort { ear_canal_volume_m3: c.params.two_port.ear_canal_volume_m3, ..TwoPort::default() }
        }
        MiddleEarArg::Talmadge => TwoPort::talmadge(None),
        MiddleEarArg::Talmadge214 => TwoPort::talmadge(Some(TwoPort::TALMADGE_GAIN)),
    };
    c.params.validate().context("the model")?;
    Ok(c)
}

#[derive(Debug, Serialize)]
struct Point<'a> {
    #[serde(flatten)]
    dp: &'a Dpoae,
    v_ec_m3: f64,
    dur_s: f64,
    #[serde(flatten)]
    run: Run,
}

/// What every emission's JSON object says of its run: the level convention, the middle ear,
/// the model's grid, integrator and MET, and the wall-clock seconds it took.
#[derive(Debug, Serialize)]
pub struct Run {
    level_ref: &'static str,
    middle_ear: &'static str,
    n_segments: usize,
    dt_s: f64,
    scheme: &'static str,
    met: &'static str,
    wall_s: f64,
}

impl Run {
    /// The run of `c` with `middle_ear`, levels in `level_ref`, `wall_s` long.
    pub fn new(c: &CochleaConfig, level_ref: &'static str, middle_ear: MiddleEarArg, wall_s: f64) -> Self {
        Self {
            level_ref,
            middle_ear: middle_ear_name(middle_ear),
            n_segments: c.params.segments,
            dt_s: c.params.dt_s,
            scheme: c.integrator.as_str(),
            met: c.met.as_str(),
            wall_s,
        }
    }
}

#[derive(Debug, Serialize)]
struct IoSummary<'a> {
    io_fit: &'a IoFit,
    f2_hz: f64,
    level_ref: &'static str,
}

/// Runs `corti dpoae`.
pub fn run(a: &DpoaeArgs) -> Result<()> {
    let f2s = parse_f2(&a.f2)?;
    let l2s = parse_range("--l2", &a.l2)?;
    if f2s.len() > 1 && l2s.len() > 1 {
        bail!("--f2 and --l2: give a range of one of them, not both");
    }
    let c = config(a)?;
    if a.sources {
        let (&[f2], &[l2]) = (f2s.as_slice(), l2s.as_slice()) else {
            bail!("--sources: give one --f2 and one --l2 (the profile is of one point)");
        };
        return sources(a, &c, &point(a, f2, l2));
    }
    let mut points = Vec::new();
    for &f2 in &f2s {
        for &l2 in &l2s {
            points.push(point(a, f2, l2));
        }
    }
    let results = run_points(&c, &points)?;
    let io = (l2s.len() > 1).then(|| fit_io(&results.iter().map(|r| r.0.clone()).collect::<Vec<_>>()));
    if let Some(path) = &a.plot {
        plot(path, a, &results, io.as_ref())?;
    }
    let name = middle_ear_name(a.middle_ear);
    if a.json {
        for (dp, wall) in &results {
            let point = Point {
                dp,
                v_ec_m3: c.params.two_port.ear_canal_volume_m3,
                dur_s: a.duration,
                run: Run::new(&c, LEVEL_REF, a.middle_ear, *wall),
            };
            println!("{}", serde_json::to_string(&point)?);
        }
        if let Some(fit) = &io {
            println!(
                "{}",
                serde_json::to_string(&IoSummary { io_fit: fit, f2_hz: results[0].0.f2_hz, level_ref: LEVEL_REF })?
            );
        }
        return Ok(());
    }
    println!(
        "DPOAEs in the ear canal ({name} middle ear, G_me {:.2}); levels dB re 20 µPa amplitude (−3.01 dB for rms SPL)",
        results.first().map_or(0.0, |r| r.0.ossicular_gain)
    );
    println!("  f2 Hz   f1 Hz   L1    L2   2f1-f2 Hz  Ldp dB  floor dB  SNR dB  steady  2f2-f1  3f1-2f2");
    for (d, _) in &results {
        let other = |n: &str| d.other_dp.iter().find(|c| c.name == n).map_or(f64::NAN, |c| c.level_db_spl);
        println!(
            "{:7.0} {:7.0} {:5.1} {:5.1} {:10.0} {:7.1} {:9.1} {:7.1}  {:>6} {:7.1} {:8.1}",
            d.f2_hz,
            d.f1_hz,
            d.l1_db_spl,
            d.l2_db_spl,
            d.fdp_hz,
            d.ldp_db_spl,
            d.noise_floor_db_spl,
            d.snr_db,
            if d.steady { "yes" } else { "NO" },
            other("2f2-f1"),
            other("3f1-2f2"),
        );
    }
    if let Some(fit) = &io {
        let show = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
        println!(
            "I/O: slope {} dB/dB at L2 <= 40, {} dB/dB at 40-65; threshold (DP pressure line) {} dB",
            show(fit.slope_low_db_per_db),
            show(fit.slope_mid_db_per_db),
            show(fit.threshold_l2_db)
        );
    }
    Ok(())
}

/// The measurement of `a` at `f2` (Hz) and `L2` (dB), `L1` fixed or by the scissors paradigm.
fn point(a: &DpoaeArgs, f2: f64, l2: f64) -> DpoaeParams {
    DpoaeParams {
        f2_hz: f2,
        ratio: a.ratio,
        l1_db_spl: if a.scissors { scissors_l1_db_spl(l2) } else { a.l1 },
        l2_db_spl: l2,
        duration_s: a.duration,
        window_s: a.window,
        ..Default::default()
    }
}

/// The name of a middle ear in the output (`two-port`, `talmadge`, `talmadge-21.4`).
pub fn middle_ear_name(m: MiddleEarArg) -> &'static str {
    match m {
        MiddleEarArg::TwoPort => "two-port",
        MiddleEarArg::Talmadge => "talmadge",
        MiddleEarArg::Talmadge214 => "talmadge-21.4",
    }
}

/// Each point on its own model, two at a time: `(result, wall seconds)` in order.
fn run_points(c: &CochleaConfig, points: &[DpoaeParams]) -> Result<Vec<(Dpoae, f64)>> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).clamp(1, 2);
    let mut out: Vec<Option<Result<(Dpoae, f64)>>> = (0..points.len()).map(|_| None).collect();
    std::thread::scope(|s| {
        for (t, chunk) in out.chunks_mut(points.len().div_ceil(threads).max(1)).enumerate() {
            let start = t * points.len().div_ceil(threads).max(1);
            s.spawn(move || {
                for (k, slot) in chunk.iter_mut().enumerate() {
                    let p = &points[start + k];
                    let t0 = std::time::Instant::now();
                    *slot = Some(
                        measure(c, p)
                            .map(|d| (d, t0.elapsed().as_secs_f64()))
                            .with_context(|| format!("f2 {} Hz, L1/L2 {}/{} dB", p.f2_hz, p.l1_db_spl, p.l2_db_spl)),
                    );
                }
            });
        }
    });
    out.into_iter().map(|r| r.unwrap_or_else(|| bail!("a DPOAE point was not measured"))).collect()
}

/// The DP-gram (against `f2`) or the I/O function (against `L2`) with the noise floor.
fn plot(path: &std::path::Path, a: &DpoaeArgs, results: &[(Dpoae, f64)], io: Option<&IoFit>) -> Result<()> {
    let by_level = io.is_some();
    let x = |d: &Dpoae| if by_level { d.l2_db_spl } else { d.f2_hz / 1000.0 };
    let pts = |f: &dyn Fn(&Dpoae) -> f64| results.iter().map(|(d, _)| (x(d), f(d))).collect::<Vec<_>>();
    let other = |name: &'static str| {
        move |d: &Dpoae| d.other_dp.iter().find(|c| c.name == name).map_or(f64::NAN, |c| c.level_db_spl)
    };
    let mut curves = vec![
        Curve { label: "2f1−f2".into(), points: pts(&|d| d.ldp_db_spl), thin: false },
        Curve {
            label: "noise floor (off-lattice bins; floored at −60)".into(),
            points: pts(&|d| d.noise_floor_db_spl.max(-60.0)),
            thin: true,
        },
        Curve { label: "2f2−f1".into(), points: pts(&other("2f2-f1")), thin: true },
        Curve { label: "3f1−2f2".into(), points: pts(&other("3f1-2f2")), thin: true },
    ];
    let mut title = format!("DPOAE, {} middle ear", middle_ear_name(a.middle_ear));
    if let Some(fit) = io {
        // The fitted lines over their ranges.
        let present: Vec<&Dpoae> = results.iter().map(|r| &r.0).filter(|d| d.present).collect();
        for (lo, hi, slope) in
            [(f64::NEG_INFINITY, 40.0, fit.slope_low_db_per_db), (40.0, 65.0, fit.slope_mid_db_per_db)]
        {
            let sel: Vec<&&Dpoae> = present.iter().filter(|d| d.l2_db_spl >= lo && d.l2_db_spl <= hi).collect();
            if let (Some(b), Some(first), Some(last)) = (slope, sel.first(), sel.last()) {
                let n = sel.len() as f64;
                let (mx, my) = (
                    sel.iter().map(|d| d.l2_db_spl).sum::<f64>() / n,
                    sel.iter().map(|d| d.ldp_db_spl).sum::<f64>() / n,
                );
                let line = |l: f64| my + b * (l - mx);
                curves.push(Curve {
                    label: format!("fit {b:.2} dB/dB"),
                    points: vec![(first.l2_db_spl, line(first.l2_db_spl)), (last.l2_db_spl, line(last.l2_db_spl))],
                    thin: true,
                });
            }
        }
        title = format!("{title}: I/O at f2 = {:.0} Hz", results[0].0.f2_hz);
    } else {
        title = format!("{title}: DP-gram at L1/L2 = {:.0}/{:.0} dB", results[0].0.l1_db_spl, results[0].0.l2_db_spl);
    }
    let all: Vec<f64> = curves.iter().flat_map(|c| c.points.iter().map(|p| p.1)).filter(|v| v.is_finite()).collect();
    let lo = all.iter().copied().fold(f64::INFINITY, f64::min).max(-60.0);
    let hi = all.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let xs: Vec<f64> = results.iter().map(|(d, _)| x(d)).collect();
    let (x0, x1) =
        (xs.iter().copied().fold(f64::INFINITY, f64::min), xs.iter().copied().fold(f64::NEG_INFINITY, f64::max));
    let plot = LinePlot {
        title,
        x_label: if by_level { "L2 (dB re 20 µPa)".into() } else { "f2 (kHz)".into() },
        y_label: "level in the ear canal (dB re 20 µPa amplitude)".into(),
        x_range: if x1 > x0 { (x0, x1) } else { (x0 - 1.0, x1 + 1.0) },
        y_range: (lo - 5.0, hi + 5.0),
        curves,
        markers: Vec::new(),
    };
    line_plot(path, (900, 560), &plot).with_context(|| format!("--plot {}", path.display()))
}

/// One product's source profile in `--sources --json`.
#[derive(Debug, Serialize)]
struct SourcesJson<'a> {
    name: &'static str,
    frequency_hz: f64,
    f1_hz: f64,
    f2_hz: f64,
    l1_db_spl: f64,
    l2_db_spl: f64,
    /// The product in the recorded ear-canal pressure.
    measured_db_spl: f64,
    measured_phase_rad: f64,
    /// `|Σ_i share_i|`: what the sources explain.
    explained_db_spl: f64,
    explained_phase_rad: f64,
    /// `Σ_i |share_i|`: the sources in phase.
    in_phase_db_spl: f64,
    /// `|Σ share| / Σ |share|`.
    coherence: f64,
    /// The segment of the largest share, m from the stapes.
    peak_place_m: f64,
    linearisation: &'static str,
    place_m: &'a [f64],
    share_db_spl: Vec<f64>,
    share_phase_rad: Vec<f64>,
    met_slope: &'a [f64],
    level_ref: &'static str,
}

/// `corti dpoae --sources`: the source profile of one point as text, JSON or a PNG.
fn sources(a: &DpoaeArgs, c: &CochleaConfig, p: &DpoaeParams) -> Result<()> {
    let (f1, f2) = corti_model::oae::primaries(p);
    let about = match a.linearise {
        LineariseArg::WorkingPoint => Linearisation::WorkingPoint,
        LineariseArg::Rest => Linearisation::Rest,
    };
    let nyquist = 0.5 / c.params.dt_s;
    let products: Vec<&str> = ["2f1-f2", "3f1-2f2", "4f1-3f2", "2f2-f1"]
        .into_iter()
        .filter_map(|n| corti_model::oae::product(n, f1, f2))
        .filter(|&(_, f)| f > 0.0 && f < nyquist)
        .map(|(n, _)| n)
        .collect();
    let prof = source_profile(c, p, &products, about)
        .with_context(|| format!("f2 {} Hz, L1/L2 {}/{} dB", p.f2_hz, p.l1_db_spl, p.l2_db_spl))?;
    let about_name = match about {
        Linearisation::WorkingPoint => "working_point",
        Linearisation::Rest => "rest",
    };
    let db = |z: f64| pa_to_db_spl(z.max(1e-300));
    let peak = |s: &SourceProfile| {
        let i =
            (0..s.share_pa.len()).max_by(|&i, &j| s.share_pa[i].norm().total_cmp(&s.share_pa[j].norm())).unwrap_or(0);
        s.place_m.get(i).copied().unwrap_or(f64::NAN)
    };
    if let Some(path) = &a.plot {
        plot_sources(path, a, p, &prof)?;
    }
    if a.json {
        for s in &prof {
            let j = SourcesJson {
                name: s.name,
                frequency_hz: s.frequency_hz,
                f1_hz: f1,
                f2_hz: f2,
                l1_db_spl: p.l1_db_spl,
                l2_db_spl: p.l2_db_spl,
                measured_db_spl: db(s.measured_pa.norm()),
                measured_phase_rad: s.measured_pa.arg(),
                explained_db_spl: db(s.sum_pa.norm()),
                explained_phase_rad: s.sum_pa.arg(),
                in_phase_db_spl: db(s.in_phase_pa),
                coherence: s.sum_pa.norm() / s.in_phase_pa.max(1e-300),
                peak_place_m: peak(s),
                linearisation: about_name,
                place_m: &s.place_m,
                share_db_spl: s.share_pa.iter().map(|z| db(z.norm())).collect(),
                share_phase_rad: s.share_pa.iter().map(|z| z.arg()).collect(),
                met_slope: &s.met_slope,
                level_ref: LEVEL_REF,
            };
            println!("{}", serde_json::to_string(&j)?);
        }
        return Ok(());
    }
    println!(
        "Sources of the DPOAE at f1 {f1:.0} Hz, f2 {f2:.0} Hz, L1/L2 {:.1}/{:.1} dB (MET linearised about {}); dB re 20 µPa amplitude",
        p.l1_db_spl,
        p.l2_db_spl,
        about_name.replace('_', " ")
    );
    println!("  product   f Hz  recorded  explained  in phase  coherence  largest share at");
    for s in &prof {
        println!(
            "  {:8} {:5.0} {:9.1} {:10.1} {:9.1} {:10.4} {:10.2} mm",
            s.name,
            s.frequency_hz,
            db(s.measured_pa.norm()),
            db(s.sum_pa.norm()),
            db(s.in_phase_pa),
            s.sum_pa.norm() / s.in_phase_pa.max(1e-300),
            peak(s) * 1e3
        );
    }
    println!("Per 1 mm band: the band's summed share, dB (and the running sum from the stapes, dB)");
    let header: Vec<String> = prof.iter().map(|s| format!("{:>18}", s.name)).collect();
    println!("  x mm  {}", header.join(""));
    let n = prof.first().map_or(0, |s| s.place_m.len());
    let dx = c.params.dx_m();
    let per_band = ((1e-3 / dx).round() as usize).max(1);
    let mut running = vec![c64::new(0.0, 0.0); prof.len()];
    for start in (0..n).step_by(per_band) {
        let end = (start + per_band).min(n);
        let cells: Vec<String> = prof
            .iter()
            .zip(running.iter_mut())
            .map(|(s, r)| {
                let band: c64 = s.share_pa[start..end].iter().sum();
                *r += band;
                format!("{:>9.1} ({:>6.1})", db(band.norm()), db(r.norm()))
            })
            .collect();
        println!("  {:4.0}  {}", prof[0].place_m[start] * 1e3, cells.join(""));
    }
    Ok(())
}

/// The source profile: each product's share per mm along the cochlea and its running sum
/// from the stapes, with the Greenwood places of f2 and of 2f1−f2.
fn plot_sources(path: &std::path::Path, a: &DpoaeArgs, p: &DpoaeParams, prof: &[SourceProfile]) -> Result<()> {
    let (f1, f2) = corti_model::oae::primaries(p);
    let mut curves = Vec::new();
    for s in prof.iter().filter(|s| s.name == "2f1-f2" || s.name == "3f1-2f2") {
        let dx_mm = s.place_m.get(1).zip(s.place_m.first()).map_or(1.0, |(b, a)| (b - a) * 1e3);
        let level = |pa: f64| pa_to_db_spl(pa.max(1e-300));
        let per_mm: Vec<f64> = s.share_pa.iter().map(|z| level(z.norm() / dx_mm)).collect();
        let running: Vec<f64> = s
            .share_pa
            .iter()
            .scan(c64::new(0.0, 0.0), |r, z| {
                *r += *z;
                Some(level(r.norm()))
            })
            .collect();
        let name = s.name.replace('-', "−");
        for (label, ys, thin) in [
            (format!("{name} share per mm"), per_mm, false),
            (format!("{name} running sum from the stapes"), running, true),
        ] {
            curves.push(Curve { label, points: s.place_m.iter().map(|x| x * 1e3).zip(ys).collect(), thin });
        }
    }
    let all: Vec<f64> = curves.iter().flat_map(|c| c.points.iter().map(|p| p.1)).filter(|v| v.is_finite()).collect();
    let hi = all.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let g = Greenwood::HUMAN;
    let plot = LinePlot {
        title: format!(
            "DPOAE sources, {} middle ear: f2 {f2:.0} Hz, f2/f1 {:.3}, L1/L2 {:.0}/{:.0} dB",
            middle_ear_name(a.middle_ear),
            f2 / f1,
            p.l1_db_spl,
            p.l2_db_spl,
        ),
        x_label: "place (mm from the stapes)".into(),
        y_label: "ear-canal pressure (dB re 20 µPa amplitude; per mm for the shares)".into(),
        x_range: (0.0, g.length_m * 1e3),
        y_range: (hi - 80.0, hi + 5.0),
        curves,
        markers: vec![
            (g.place_m(f2) * 1e3, "Greenwood place of f2".into()),
            (g.place_m(2.0 * f1 - f2) * 1e3, "Greenwood place of 2f1−f2".into()),
        ],
    };
    line_plot(path, (1000, 560), &plot).with_context(|| format!("--plot {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::parse_f2;

    #[test]
    fn f2_ranges_in_octave_steps_and_their_errors() {
        let f = parse_f2("1000:2000:1/2oct").unwrap_or_default();
        assert_eq!(f.len(), 3);
        assert!((f[1] - 1000.0 * 2f64.sqrt()).abs() < 1e-9 && (f[2] - 2000.0).abs() < 1e-9);
        for bad in ["1000:6000:0oct", "1000:6000:2oct", "1000:6000:1/0oct", "1000:6000:1/49oct"] {
            let e = parse_f2(bad).err().map(|e| format!("{e:#}")).unwrap_or_default();
            assert!(e.contains("1/N oct") && e.contains("48"), "{bad}: {e}");
        }
    }
}
