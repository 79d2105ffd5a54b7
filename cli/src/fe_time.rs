//! `corti fe --time-domain`: the box model's travelling wave in time (the paper's Fig. 4), and
//! for a tone its steady state against the frequency-domain solution with the same damping.

use std::path::Path;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use serde::Serialize;

use corti_model::fe::transient::{BmLaw, TimeDamping, Transient, TransientParams};
use corti_model::fe::wave::{self, Record};
use corti_model::fe::{FeModel, FeResponse, MeshParams, Ordering};
use corti_model::stimulus::Stimulus;

use crate::cli::{FeArgs, TimeDampingArg};
use crate::figures::{self, Curve, Heatmap, LinePlot, Surface};

/// Frequencies at which the viscous damping's response is set against `K(1 + iη)`'s.
const DEPARTURE_HZ: [f64; 6] = [200.0, 500.0, 1000.0, 2000.0, 4000.0, 8000.0];

/// Longest simulated time, s.
const MAX_T_END_S: f64 = 10.0;

/// Largest record of the BM a run keeps (every step, every node), bytes; half the memory
/// available when that is less.
const MAX_RECORD_BYTES: u64 = 2_000_000_000;

/// The place of the BM's largest excursion at one time.
#[derive(Debug, Serialize)]
struct PlaceAt {
    t_s: f64,
    place_m: f64,
    /// The envelope (a tone: over the period ending here) or largest |W| (over the window), m.
    displacement_m: f64,
}

#[derive(Debug, Serialize)]
struct SnapshotRow {
    t_s: f64,
    /// Place of the largest |W| at this time, m.
    bm_peak_place_m: f64,
    bm_max_abs_m: f64,
    pressure_max_abs_pa: f64,
}

/// The time domain's damping against the hysteretic `K(1 + iη)`, frequency domain, one
/// frequency.
#[derive(Debug, Serialize)]
struct Departure {
    frequency_hz: f64,
    hysteretic_peak_place_m: Option<f64>,
    /// The peak with the time domain's damping, m.
    equivalent_peak_place_m: Option<f64>,
    /// Equivalent minus hysteretic, m.
    place_shift_m: Option<f64>,
    /// Equivalent over hysteretic peak |W|.
    amplitude_ratio: Option<f64>,
    /// `Im K / Re K` of the equivalent damping at the hysteretic peak, at f (η there).
    loss_factor_at_peak: Option<f64>,
    /// Why a row is empty (a mesh too coarse at this frequency).
    error: Option<String>,
}

#[derive(Debug, Serialize)]
struct Cost {
    steps: usize,
    unknowns: usize,
    factor_entries: usize,
    /// Assembly of the effective matrix, ordering and its one factorisation, s.
    factor_s: f64,
    /// Wall time per step (one solve), s.
    per_step_s: f64,
    simulated_ms_per_wall_s: f64,
    /// One frequency-domain solve on the same mesh (its factorisation included), s.
    frequency_domain_solve_s: Option<f64>,
}

#[derive(Debug, Serialize)]
struct MeshRow {
    nx: usize,
    ny: usize,
    grading: f64,
}

#[derive(Debug, Serialize)]
struct Report {
    stimulus: String,
    frequency_hz: Option<f64>,
    stapes_displacement_m: Option<f64>,
    dt_s: f64,
    spectral_radius: f64,
    damping: TimeDamping,
    t_end_s: f64,
    /// Simulated time (a tone runs on to its steady state), s.
    simulated_s: f64,
    /// Whether the tone's envelope became steady (two periods apart within 1e-3 of its peak)
    /// before `--max-steady`.
    steady: Option<bool>,
    steady_peak_place_m: Option<f64>,
    steady_peak_displacement_m: Option<f64>,
    frequency_domain_peak_place_m: Option<f64>,
    frequency_domain_peak_displacement_m: Option<f64>,
    /// Max over the BM of |steady envelope − frequency-domain |W||, over the latter's peak.
    steady_envelope_rel_error: Option<f64>,
    steady_peak_rel_error: Option<f64>,
    /// The frequency-domain peak with the hysteretic `K(1 + iη)` instead, m.
    hysteretic_peak_place_m: Option<f64>,
    hysteretic_peak_displacement_m: Option<f64>,
    greenwood_place_m: Option<f64>,
    peak_place_over_time: Vec<PlaceAt>,
    snapshots: Vec<SnapshotRow>,
    damping_departure: Vec<Departure>,
    mesh: MeshRow,
    cost: Cost,
}

/// What drives the stapes.
enum Drive {
    Tone(f64),
    Other(String, Stimulus),
    Wav(std::path::PathBuf),
}

fn drive(args: &FeArgs) -> Result<Drive> {
    let given = [args.tone.is_some(), args.click, args.stimulus.is_some(), args.wav.is_some()];
    if given.iter().filter(|&&g| g).count() != 1 {
        bail!("--time-domain: give one of --tone HZ, --click, --stimulus FILE.json or --wav FILE.wav");
    }
    if let Some(f) = args.tone {
        corti_model::fe::check_frequency(f).context("--tone")?;
        return Ok(Drive::Tone(f));
    }
    if args.click {
        let s = Stimulus::click(args.level, 0.0);
        s.validate().context("--level")?;
        return Ok(Drive::Other(format!("click {} dB SPL", args.level), s));
    }
    if let Some(path) = &args.stimulus {
        let text = corti_io::file::read_text(path).with_context(|| format!("reading --stimulus {}", path.display()))?;
        let s: Stimulus =
            serde_json::from_str(&text).with_context(|| format!("parsing --stimulus {}", path.display()))?;
        s.validate().with_context(|| format!("checking --stimulus {}", path.display()))?;
        return Ok(Drive::Other(format!("stimulus {}", path.display()), s));
    }
    match &args.wav {
        Some(p) => Ok(Drive::Wav(p.clone())),
        None => bail!("--time-domain: no stimulus"),
    }
}

/// The highest frequency the step must resolve: the tone's, or a chirp's end, or a two-tone's
/// upper tone.
fn resolve_hz(d: &Drive) -> Option<f64> {
    match d {
        Drive::Tone(f) => Some(*f),
        Drive::Other(_, Stimulus::Tone { frequency_hz, .. }) => Some(*frequency_hz),
        Drive::Other(_, Stimulus::TwoTone { frequency_hz, .. }) => Some(frequency_hz[0].max(frequency_hz[1])),
        Drive::Other(_, Stimulus::Chirp { start_hz, end_hz, .. }) => Some(start_hz.max(*end_hz)),
        _ => None,
    }
}

/// Stapes accelerations of a WAV file's first `steps` samples at the model's rate (central
/// differences of its stapes velocity), m/s².
fn wav_acceleration(path: &Path, gain_db: f64, dt_s: f64, steps: usize) -> Result<Vec<f64>> {
    use corti_io::source::SoundSource;
    use corti_model::sound::PlaybackSpec;
    let source = SoundSource::Wav(path.to_path_buf());
    let spec = PlaybackSpec { duration_s: (steps + 1) as f64 * dt_s, gain_db, ..Default::default() };
    let playback = source.playback(0, 1.0 / dt_s, &spec).with_context(|| format!("--wav {}", path.display()))?;
    let n = (playback.samples() as usize).min(steps + 2);
    let mut v = vec![0.0; steps + 2];
    playback.render_velocity_into(0, &mut v[..n]);
    Ok((1..=steps).map(|k| (v[k + 1] - v[k - 1]) / (2.0 * dt_s)).collect())
}

/// The checked run settings of `args` for the stimulus `d`: the snapshot times (s) and the
/// time stepping.
fn settings(args: &FeArgs, d: &Drive) -> Result<(Vec<f64>, TransientParams)> {
    if !(args.t_end > 0.0 && args.t_end <= MAX_T_END_S) {
        bail!("--t-end {}: out of range: > 0 and <= {MAX_T_END_S} s", args.t_end);
    }
    let snapshots = args.snapshots.clone().unwrap_or_else(|| vec![0.1 * args.t_end, 0.5 * args.t_end, args.t_end]);
    if let Some(&t) = snapshots.iter().find(|&&t| !(0.0..=args.t_end).contains(&t)) {
        bail!("--snapshots {t}: out of range: each in 0..={} s (--t-end)", args.t_end);
    }
    if !(args.max_steady > 0.0 && args.max_steady <= MAX_T_END_S) {
        bail!("--max-steady {}: out of range: > 0 and <= {MAX_T_END_S} s", args.max_steady);
    }
    if matches!(d, Drive::Tone(_)) && !(args.onset >= 0.0 && args.onset <= args.max_steady.max(args.t_end)) {
        bail!("--onset {}: out of range: >= 0 and <= the run (--t-end, --max-steady)", args.onset);
    }
    // 10 µs, or 50 steps per period of the highest frequency the stimulus names.
    let dt_s = args.dt.unwrap_or_else(|| resolve_hz(d).map_or(1e-5, |f| 1e-5_f64.min(1.0 / (50.0 * f))));
    let damping = match args.damping {
        TimeDampingArg::ConstantQ => TimeDamping::ConstantQ,
        TimeDampingArg::Viscous => TimeDamping::EquivalentViscous,
        TimeDampingArg::None => TimeDamping::Undamped,
    };
    let tp = TransientParams { dt_s, spectral_radius: args.spectral_radius, damping };
    tp.validate().context("--dt / --spectral-radius")?;
    if let Some(f) = resolve_hz(d) {
        tp.check_resolves(f).context("--dt")?;
    }
    Ok((snapshots, tp))
}

/// Refuses a run whose record of the BM (every step, `nodes` nodes) would not fit: more than
/// [`MAX_RECORD_BYTES`] or half the memory available.
fn check_record_fits(args: &FeArgs, tone: bool, dt_s: f64, steps: usize, nodes: usize) -> Result<()> {
    let record_bytes = (steps as u64 + 1) * nodes as u64 * 8;
    let limit = crate::fe::available_bytes().map_or(MAX_RECORD_BYTES, |free| (free / 2).min(MAX_RECORD_BYTES));
    if record_bytes > limit {
        bail!(
            "--t-end {} s{} at --dt {dt_s} s records {:.0} MB of the BM ({} steps × {nodes} nodes), more than {:.0} MB; \
             shorten it, take a longer --dt or a smaller --nx",
            args.t_end,
            if tone { format!(" (a tone: up to --max-steady {} s)", args.max_steady) } else { String::new() },
            record_bytes as f64 / 1e6,
            steps + 1,
            limit as f64 / 1e6
        );
    }
    Ok(())
}

/// A tone's steady state read from its run: the envelope over the last four periods, its
/// peak (place m, |W| m), and its largest difference from the frequency-domain envelope `fd`
/// relative to that one's peak.
struct Steady {
    envelope: Vec<f64>,
    peak: Option<(f64, f64)>,
    rel_error: Option<f64>,
}

fn steady_state(rec: &Record, f: f64, fd: Option<&FeResponse>) -> Steady {
    let span = ((4.0 / f) / rec.dt_s).round() as usize;
    let envelope = rec.envelope(f, rec.steps + 1 - span.min(rec.steps), rec.steps + 1);
    let peak = wave::peak_place_m(&rec.bm_x_m, &envelope);
    let rel_error = fd.map(|r| {
        envelope.iter().zip(&r.bm_displacement_m).map(|(a, b)| (a - b.norm()).abs()).fold(0.0, f64::max)
            / r.peak_displacement_m
    });
    Steady { envelope, peak, rel_error }
}

/// Each snapshot's largest |W| (and where) and largest |p|.
fn snapshot_rows(rec: &Record) -> Vec<SnapshotRow> {
    rec.snapshots
        .iter()
        .map(|s| {
            let k = (0..s.bm.len()).fold(0, |b, i| if s.bm[i].abs() > s.bm[b].abs() { i } else { b });
            SnapshotRow {
                t_s: s.t_s,
                bm_peak_place_m: rec.bm_x_m[k],
                bm_max_abs_m: s.bm[k].abs(),
                pressure_max_abs_pa: s.sv.iter().chain(&s.st).fold(0.0, |m: f64, p| m.max(p.abs())),
            }
        })
        .collect()
}

/// `corti fe --time-domain`.
pub fn run(args: &FeArgs) -> Result<()> {
    let params = crate::fe::fe_params(args.config.as_deref())?;
    let d = drive(args)?;
    let (snapshots, tp) = settings(args, &d)?;
    let (dt_s, damping) = (tp.dt_s, tp.damping);
    let tone = match d {
        Drive::Tone(f) => Some(f),
        _ => None,
    };
    let mesh = MeshParams { nx: args.nx, ny: args.ny, grading: args.grading };
    crate::fe::check_memory(&params, &mesh, 1)?;
    let us = params.stapes_displacement_m;
    let eta = params.loss_factor;
    let model = FeModel::new(params, mesh, Ordering::NestedDissection).context("building the FE model")?;
    let law = BmLaw::of(&model, damping).context("--damping")?;
    // The frequency domain first: it refuses a mesh too coarse for the tone.
    let (fd, hyst, fd_solve_s) = match tone {
        Some(f) => {
            let t0 = Instant::now();
            let hyst = model.solve(f).context("the frequency-domain solve (K(1 + iη))")?;
            let fd_solve_s = t0.elapsed().as_secs_f64();
            let fd = match damping {
                TimeDamping::Undamped => None,
                _ => Some(model.solve_law(f, &law, us).context("the frequency-domain solve (the same damping)")?),
            };
            (fd, Some(hyst), Some(fd_solve_s))
        }
        None => (None, None, None),
    };
    let t0 = Instant::now();
    let mut transient = Transient::new(&model, tp).context("the time-domain model")?;
    let factor_s = t0.elapsed().as_secs_f64();
    let end_steps = (args.t_end / dt_s).round() as usize;
    let max_steps = if tone.is_some() { ((args.max_steady / dt_s).round() as usize).max(end_steps) } else { end_steps };
    check_record_fits(args, tone.is_some(), dt_s, max_steps, model.mesh().nx + 1)?;
    let acceleration = match &d {
        Drive::Tone(f) => wave::tone_acceleration(*f, us, args.onset, dt_s, max_steps)?,
        Drive::Other(_, s) => wave::stimulus_acceleration(s, dt_s, max_steps)?,
        Drive::Wav(p) => wav_acceleration(p, args.gain_db, dt_s, max_steps)?,
    };
    let mut steady_rule = tone.map(|f| wave::steady(f, 2.0, 1e-3, 0.0));
    let t1 = Instant::now();
    let rec = wave::run(&mut transient, acceleration, &snapshots, |r: &Record| {
        r.steps >= end_steps && steady_rule.as_mut().is_none_or(|rule| rule(r))
    })
    .context("stepping")?;
    let run_s = t1.elapsed().as_secs_f64();
    let per_step_s = run_s / rec.steps.max(1) as f64;
    let m = model.mesh();
    let greenwood = &model.params().greenwood;
    let on_map = |x: f64| (0.0..=greenwood.length_m).contains(&x).then_some(x);
    let steady = tone.map(|f| steady_state(&rec, f, fd.as_ref()));
    let steady_peak = steady.as_ref().and_then(|s| s.peak);
    let report = Report {
        stimulus: match &d {
            Drive::Tone(f) => format!("tone {f} Hz"),
            Drive::Other(name, _) => name.clone(),
            Drive::Wav(p) => format!("wav {}", p.display()),
        },
        frequency_hz: tone,
        stapes_displacement_m: tone.map(|_| us),
        dt_s,
        spectral_radius: args.spectral_radius,
        damping,
        t_end_s: args.t_end,
        simulated_s: rec.steps as f64 * dt_s,
        steady: tone.map(|_| rec.steps < max_steps),
        steady_peak_place_m: steady_peak.map(|p| p.0),
        steady_peak_displacement_m: steady_peak.map(|p| p.1),
        frequency_domain_peak_place_m: fd.as_ref().map(|r| r.peak_place_m),
        frequency_domain_peak_displacement_m: fd.as_ref().map(|r| r.peak_displacement_m),
        steady_envelope_rel_error: steady.as_ref().and_then(|s| s.rel_error),
        steady_peak_rel_error: match (steady_peak, &fd) {
            (Some((_, p)), Some(r)) => Some((p / r.peak_displacement_m - 1.0).abs()),
            _ => None,
        },
        hysteretic_peak_place_m: hyst.as_ref().map(|r| r.peak_place_m),
        hysteretic_peak_displacement_m: hyst.as_ref().map(|r| r.peak_displacement_m),
        greenwood_place_m: tone.and_then(|f| on_map(greenwood.place_m(f))),
        peak_place_over_time: peak_over_time(&rec, tone),
        snapshots: snapshot_rows(&rec),
        damping_departure: match damping {
            TimeDamping::Undamped => Vec::new(),
            _ => departure(&model, &law, eta, args.threads),
        },
        mesh: MeshRow { nx: m.nx, ny: m.ny, grading: args.grading },
        cost: Cost {
            steps: rec.steps,
            unknowns: m.unknowns(),
            factor_entries: transient.factor_entries(),
            factor_s,
            per_step_s,
            simulated_ms_per_wall_s: if run_s > 0.0 { rec.steps as f64 * dt_s * 1e3 / run_s } else { f64::INFINITY },
            frequency_domain_solve_s: fd_solve_s,
        },
    };
    if let Some(dir) = &args.plots {
        let steady_env = steady.as_ref().map(|s| s.envelope.as_slice());
        plots(&model, &rec, &report, fd.as_ref(), hyst.as_ref(), steady_env, dir)?;
    }
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        print_report(&report);
    }
    Ok(())
}

/// The peak place every period of a tone (its envelope over that period), or every 0.5 ms
/// (the largest |W| in the window) for other stimuli.
fn peak_over_time(rec: &Record, tone: Option<f64>) -> Vec<PlaceAt> {
    let span = match tone {
        Some(f) => ((1.0 / f) / rec.dt_s).round().max(1.0) as usize,
        None => ((0.5e-3 / rec.dt_s).round() as usize).max(1),
    };
    (0..rec.steps / span)
        .filter_map(|k| {
            let (from, to) = (1 + k * span, 1 + (k + 1) * span);
            let env = match tone {
                Some(f) => rec.envelope(f, from, to),
                None => (0..rec.nodes()).map(|i| (from..to).map(|n| rec.row(n)[i].abs()).fold(0.0, f64::max)).collect(),
            };
            let (place_m, displacement_m) = wave::peak_place_m(&rec.bm_x_m, &env)?;
            Some(PlaceAt { t_s: (to - 1) as f64 * rec.dt_s, place_m, displacement_m })
        })
        .filter(|p| p.displacement_m > 0.0)
        .collect()
}

/// The time domain's damping `law` against `K(1 + iη)` in the frequency domain at
/// [`DEPARTURE_HZ`].
fn departure(model: &FeModel, law: &BmLaw, eta: f64, threads: Option<usize>) -> Vec<Departure> {
    let us = model.params().stapes_displacement_m;
    let hyst = model.sweep(&DEPARTURE_HZ, crate::fe::threads(threads));
    let (m, s) = (model.mesh(), model.system());
    DEPARTURE_HZ
        .iter()
        .zip(hyst)
        .map(|(&f, h)| {
            let both = h.and_then(|h| Ok((model.solve_law(f, law, us)?, h)));
            match both {
                Ok((v, h)) => {
                    // The loss factor of the law at the hysteretic peak's node.
                    let i = ((h.peak_place_m / m.dx_m()).round() as usize).clamp(1, m.nx - 1);
                    let dof = m.bm_dof(i);
                    let kb = s.bm_stiffness(dof);
                    let k = law.stiffness(dof, kb, eta, 2.0 * std::f64::consts::PI * f);
                    Departure {
                        frequency_hz: f,
                        hysteretic_peak_place_m: Some(h.peak_place_m),
                        equivalent_peak_place_m: Some(v.peak_place_m),
                        place_shift_m: Some(v.peak_place_m - h.peak_place_m),
                        amplitude_ratio: Some(v.peak_displacement_m / h.peak_displacement_m),
                        loss_factor_at_peak: Some(k.im / k.re),
                        error: None,
                    }
                }
                Err(e) => Departure {
                    frequency_hz: f,
                    hysteretic_peak_place_m: None,
                    equivalent_peak_place_m: None,
                    place_shift_m: None,
                    amplitude_ratio: None,
                    loss_factor_at_peak: None,
                    error: Some(e.to_string()),
                },
            }
        })
        .collect()
}

fn print_report(r: &Report) {
    let c = &r.cost;
    println!(
        "FE box model in time: {} × {} elements, {} unknowns; {}; dt {:.3e} s, spectral radius {}, damping {:?}",
        r.mesh.nx, r.mesh.ny, c.unknowns, r.stimulus, r.dt_s, r.spectral_radius, r.damping
    );
    println!(
        "{} steps ({:.1} ms simulated): factorisation {:.3} s ({} entries), {:.3} ms per step, {:.2} simulated ms per wall s{}",
        c.steps,
        r.simulated_s * 1e3,
        c.factor_s,
        c.factor_entries,
        c.per_step_s * 1e3,
        c.simulated_ms_per_wall_s,
        c.frequency_domain_solve_s.map_or(String::new(), |s| format!("; one frequency-domain solve {s:.3} s"))
    );
    let mm = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{:.3} mm", x * 1e3));
    if let Some(f) = r.frequency_hz {
        println!(
            "{f} Hz: steady {} at {}, frequency domain (same damping) {}, K(1 + iη) {}, Greenwood {}; envelope error {}",
            r.steady.map_or("-", |s| if s { "yes" } else { "NOT REACHED" }),
            mm(r.steady_peak_place_m),
            mm(r.frequency_domain_peak_place_m),
            mm(r.hysteretic_peak_place_m),
            mm(r.greenwood_place_m),
            r.steady_envelope_rel_error.map_or("-".to_string(), |e| format!("{:.3} %", e * 100.0))
        );
    }
    for s in &r.snapshots {
        println!(
            "t = {:>6.2} ms: |W| max {:.3e} m at {:.3} mm, |p| max {:.3e} Pa",
            s.t_s * 1e3,
            s.bm_max_abs_m,
            s.bm_peak_place_m * 1e3,
            s.pressure_max_abs_pa
        );
    }
    println!("{:?} damping against K(1 + iη) (frequency domain):", r.damping);
    for d in &r.damping_departure {
        match (&d.error, d.place_shift_m, d.amplitude_ratio, d.loss_factor_at_peak) {
            (None, Some(s), Some(a), Some(l)) => println!(
                "{:>7.0} Hz: peak moves {:+.3} mm, |W| peak × {:.3}, loss factor at the peak {:.3}",
                d.frequency_hz,
                s * 1e3,
                a,
                l
            ),
            (e, ..) => println!("{:>7.0} Hz: {}", d.frequency_hz, e.clone().unwrap_or_default()),
        }
    }
}

/// Fig. 4 (pressure over both chambers and the BM at each snapshot), the BM over place and
/// time, and a tone's steady envelope against the frequency domain.
fn plots(
    model: &FeModel,
    rec: &Record,
    report: &Report,
    fd: Option<&FeResponse>,
    hyst: Option<&FeResponse>,
    steady_env: Option<&[f64]>,
    dir: &Path,
) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let m = model.mesh();
    let (rows, cols) = (m.ny + 1, m.nx_total + 1);
    let h_mm = m.y_m[rows - 1] * 1e3;
    let length_mm = model.params().length_m * 1e3;
    let p_max = rec.snapshots.iter().flat_map(|s| s.sv.iter().chain(&s.st)).fold(0.0f64, |a, p| a.max(p.abs()));
    let w_max = rec.snapshots.iter().flat_map(|s| &s.bm).fold(0.0f64, |a, w| a.max(w.abs()));
    let (p_max, w_max) = (p_max.max(1e-300), w_max.max(1e-300));
    let panels: Vec<(Surface, LinePlot)> = rec
        .snapshots
        .iter()
        .map(|s| {
            let mut values = Vec::with_capacity(2 * rows);
            for j in (0..rows).rev() {
                values.push((0..cols).map(|i| s.st[i * rows + j] / p_max).collect::<Vec<f64>>());
            }
            for j in 0..rows {
                values.push((0..cols).map(|i| s.sv[i * rows + j] / p_max).collect::<Vec<f64>>());
            }
            let surface = Surface {
                title: format!("t = {:.2} ms: pressure (ST below, SV above; ±{p_max:.3e} Pa)", s.t_s * 1e3),
                x_label: "x (mm)".into(),
                y_label: "y (mm)".into(),
                x_range: (0.0, m.x_m[cols - 1] * 1e3),
                y_range: (-h_mm, h_mm),
                values,
                value_label: "p / max |p|".into(),
            };
            let line = LinePlot {
                title: format!("t = {:.2} ms: BM displacement", s.t_s * 1e3),
                x_label: "distance from the stapes x (mm)".into(),
                y_label: "W (nm)".into(),
                x_range: (0.0, length_mm),
                y_range: (-1.05 * w_max * 1e9, 1.05 * w_max * 1e9),
                curves: vec![Curve {
                    label: report.stimulus.clone(),
                    points: rec.bm_x_m.iter().zip(&s.bm).map(|(x, w)| (x * 1e3, w * 1e9)).collect(),
                    thin: false,
                }],
                markers: report.greenwood_place_m.map(|g| vec![(g * 1e3, "Greenwood".to_string())]).unwrap_or_default(),
            };
            (surface, line)
        })
        .collect();
    if !panels.is_empty() {
        figures::surface_and_line_rows(&dir.join("fig4_travelling_wave.png"), 1500, 330, &panels)?;
    }
    // Place × time: W / max |W|, at most 1200 columns and 350 rows.
    let stride_t = (rec.steps / 1200).max(1);
    let stride_x = (rec.nodes() / 350).max(1);
    let all_max = rec.bm_displacement_m.iter().fold(0.0f64, |a, w| a.max(w.abs())).max(1e-300);
    let node_ids: Vec<usize> = (0..rec.nodes()).step_by(stride_x).collect();
    let values: Vec<Vec<f64>> = node_ids
        .iter()
        .map(|&i| (0..=rec.steps).step_by(stride_t).map(|n| rec.row(n)[i] / all_max).collect())
        .collect();
    let gw = &model.params().greenwood;
    figures::heatmaps(
        &dir.join("fe_place_time.png"),
        1300,
        560,
        &[Heatmap {
            title: format!("BM displacement W / max |W| ({}; max {all_max:.3e} m)", report.stimulus),
            t_range_s: (0.0, rec.steps as f64 * rec.dt_s),
            rows_mm: node_ids.iter().map(|&i| rec.bm_x_m[i] * 1e3).collect(),
            values,
            value_range: (-1.0, 1.0),
            value_label: "W / max |W|".into(),
            cf_ticks: crate::pictures::cf_ticks(gw, model.params().length_m),
        }],
    )?;
    if let (Some(env), Some(h)) = (steady_env, hyst) {
        let nm = |v: &[f64]| rec.bm_x_m.iter().zip(v).map(|(x, w)| (x * 1e3, w * 1e9)).collect::<Vec<_>>();
        let mut curves = vec![Curve {
            label: format!("time domain, steady ({:.1} ms)", report.simulated_s * 1e3),
            points: nm(env),
            thin: false,
        }];
        if let Some(fd) = fd {
            let e: Vec<f64> = fd.bm_displacement_m.iter().map(|z| z.norm()).collect();
            curves.push(Curve {
                label: format!("frequency domain, same ({:?}) damping", report.damping),
                points: nm(&e),
                thin: true,
            });
        }
        let e: Vec<f64> = h.bm_displacement_m.iter().map(|z| z.norm()).collect();
        curves.push(Curve { label: "frequency domain, K(1 + iη)".into(), points: nm(&e), thin: true });
        let top = curves.iter().flat_map(|c| c.points.iter().map(|p| p.1)).fold(0.0, f64::max);
        figures::line_plot(
            &dir.join("fe_steady_envelope.png"),
            (1100, 600),
            &LinePlot {
                title: format!("{}: steady BM envelope, time domain against frequency domain", report.stimulus),
                x_label: "distance from the stapes x (mm)".into(),
                y_label: "|W| (nm)".into(),
                x_range: (0.0, length_mm),
                y_range: (0.0, 1.05 * top),
                curves,
                markers: report.greenwood_place_m.map(|g| vec![(g * 1e3, "Greenwood".to_string())]).unwrap_or_default(),
            },
        )?;
    }
    Ok(())
}
