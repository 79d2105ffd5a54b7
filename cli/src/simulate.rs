//! `corti simulate`: one tone, a WAV file or a bag through the active cochlea (with its
//! cochleagram and neurogram if asked), or the paper's Fig. 5.

use std::io::Write;
use std::path::Path;

use anyhow::{bail, Context, Result};
use serde::Serialize;

use corti_model::active::{Cochlea, CochleaConfig, Met, StapesInput, Threads};
use corti_model::analysis::{tone_response, ToneResponse};
use corti_model::hearing_loss::{Audiogram, HearingLoss};
use corti_model::stimulus::{db_spl_to_stapes_velocity, Stimulus, STAPES_VELOCITY_PER_PA};

use crate::cli::{IntegratorArg, ModelArgs, SimulateArgs};
use crate::figures::{line_and_surface, line_plot, Curve, LinePlot, Surface};
use corti_bench::cpu_time::CpuTimer;

/// Analysis window: whole cycles of the last ~5 ms.
const WINDOW_S: f64 = 5e-3;

/// The model configuration of the shared model options (or of `--config`). Tones drive the
/// stapes with their exact acceleration unless the file says otherwise.
pub fn model_config(m: &ModelArgs) -> Result<CochleaConfig> {
    if let Some(path) = &m.config {
        let text = corti_io::file::read_text(path).with_context(|| format!("reading --config {}", path.display()))?;
        let value: serde_json::Value =
            serde_json::from_str(&text).with_context(|| format!("parsing --config {}", path.display()))?;
        let names_input = value.get("input").is_some();
        let mut c: CochleaConfig =
            serde_json::from_value(value).with_context(|| format!("parsing --config {}", path.display()))?;
        if !names_input {
            c.input = StapesInput::Acceleration;
        }
        if let Some(fe) = &m.fe_params {
            c.params = c.params.with_fe_segments(corti_io::fe_params::read_segments(fe)?);
        }
        c.params.validate().with_context(|| format!("checking --config {}", path.display()))?;
        return Ok(c);
    }
    let mut c = CochleaConfig {
        met: if m.passive {
            Met::Off
        } else if m.linear {
            Met::Linear
        } else {
            Met::Boltzmann
        },
        integrator: m.integrator.unwrap_or(IntegratorArg::Trapezoidal).into(),
        precision: m.precision.into(),
        threads: Threads::from_count(i64::from(m.threads)).unwrap_or_default(),
        input: StapesInput::Acceleration,
        ..Default::default()
    };
    c.params.segments = m.segments;
    c.params.dt_s = m.dt;
    if let Some(fe) = &m.fe_params {
        c.params = c.params.with_fe_segments(corti_io::fe_params::read_segments(fe)?);
        c.params.validate().with_context(|| format!("checking --fe-params {}", fe.display()))?;
    }
    Ok(c)
}

/// `config` with the hearing loss of `--audiogram` fitted to it (and the fit), or as it is.
fn with_hearing_loss(args: &SimulateArgs, config: CochleaConfig) -> Result<(CochleaConfig, Option<HearingLoss>)> {
    let Some(text) = &args.audiogram else { return Ok((config, None)) };
    let audiogram = Audiogram::parse(text).context("--audiogram")?;
    config.params.validate().context("the model")?;
    let loss = HearingLoss::fit(&config, &audiogram).context("fitting --audiogram to the model")?;
    Ok((loss.apply(&config), Some(loss)))
}

/// The split of a hearing loss, one line per frequency of the fit's grid (`*` marks the
/// audiogram's own points).
fn print_hearing_loss(out: &mut impl Write, loss: &HearingLoss) -> Result<()> {
    writeln!(
        out,
        "Hearing loss {} (threshold: the largest BM displacement reaching {:.3e} m, a 1 kHz tone at 0 dB SPL in the normal ear):",
        loss.audiogram, loss.criterion_m
    )?;
    writeln!(out, "       Hz   loss dB HL   OHC dB   IHC dB   OHC gain   normal threshold dB SPL")?;
    for s in &loss.split {
        writeln!(
            out,
            "{} {:7.0}   {:10.1}   {:6.1}   {:6.1}   {:8.3}   {:8.1}",
            if s.on_audiogram { '*' } else { ' ' },
            s.frequency_hz,
            s.loss_db_hl,
            s.ohc_db,
            s.ihc_db,
            s.ohc_gain,
            s.normal_threshold_db_spl
        )?;
    }
    if let Some(worst) =
        loss.split.iter().max_by(|a, b| (a.ohc_db - a.loss_db_hl).total_cmp(&(b.ohc_db - b.loss_db_hl)))
    {
        let over = worst.ohc_db - worst.loss_db_hl;
        if over > 1.0 {
            writeln!(
                out,
                "  the OHC shift exceeds the loss by {over:.1} dB at {:.0} Hz: the audiogram is steeper there than the smooth OHC map can follow",
                worst.frequency_hz
            )?;
        }
    }
    Ok(())
}

/// What `corti simulate --json` prints.
#[derive(Debug, Serialize)]
pub struct Summary {
    /// Tone frequency, Hz.
    pub frequency_hz: f64,
    /// Tone level (amplitude), dB SPL.
    pub level_db_spl: f64,
    /// Stapes velocity amplitude, m/s.
    pub stapes_velocity_m_per_s: f64,
    /// Interpolated place of the |xi_r| peak, m from the base.
    pub peak_place_m: f64,
    /// Greenwood's place of the tone frequency, m from the base (null when it lies outside the
    /// cochlea: a frequency above the base's characteristic frequency).
    pub greenwood_place_m: Option<f64>,
    /// `peak_place_m - greenwood_place_m`, m (negative: basal of Greenwood; null without a
    /// Greenwood place).
    pub place_error_m: Option<f64>,
    /// Peak |xi_r| amplitude, m.
    pub peak_amplitude_m: f64,
    /// Peak |xi_b| amplitude, m.
    pub bm_peak_amplitude_m: f64,
    /// Segments N.
    pub segments: usize,
    /// Time step, s.
    pub dt_s: f64,
    /// `rk4` or `trapezoidal`.
    pub integrator: &'static str,
    /// Number type of the trapezoidal kernel: `f64` or `f32`.
    pub precision: &'static str,
    /// Threads that stepped the model: 1 or 2.
    pub threads: usize,
    /// `boltzmann`, `linear` or `passive`.
    pub met: &'static str,
    /// Tone duration, s.
    pub duration_s: f64,
    /// Analysis window, s.
    pub window_s: f64,
    /// Steps simulated.
    pub steps: usize,
    /// CPU (or wall) seconds of the simulation.
    pub compute_s: f64,
    /// The files written (`--cochleagram`, `--neurogram`, `--save`), in that order.
    pub files_written: Vec<String>,
    /// The audiogram applied (`--audiogram`, as `HZ:DB,…`), null for the normal ear.
    pub audiogram: Option<String>,
    /// The fitted hearing loss, null without `--audiogram`: the threshold criterion
    /// (`criterion_m`) and per frequency of the fit's grid (`split`) the loss (dB HL), the
    /// model's threshold shift from the reduced OHC gain (`ohc_db`, the threshold shift
    /// measured on the model), the rest as IHC loss (`ihc_db`), the OHC gain factor, and the
    /// normal threshold (dB SPL).
    pub hearing_loss: Option<HearingLoss>,
    /// Sounds only (null for tones): the start of the 10 ms window with the largest |xi_r|
    /// anywhere, s from the sound's start.
    pub loudest_window_start_s: Option<f64>,
    /// Sounds only: the place of that window's peak, m from the base (the place a listener's
    /// sound has at its loudest, where the last window may be silence).
    pub loudest_peak_place_m: Option<f64>,
    /// Sounds only: the last window's peak |xi_r| against the loudest window's, dB (≤ 0).
    pub last_window_re_loudest_db: Option<f64>,
}

/// Most model steps one `corti simulate` takes: 2e7 (200 s of sound at the default 10 µs, a
/// few minutes of computing), so that a tiny `dt` cannot ask for hours.
const MAX_STEPS: f64 = 2e7;

/// Refuses a run of `duration_s` at `dt_s` beyond [`MAX_STEPS`], naming both.
fn check_steps(duration_s: f64, dt_s: f64) -> Result<()> {
    let steps = (duration_s / dt_s).ceil();
    if steps > MAX_STEPS {
        bail!(
            "{duration_s} s at dt_s = {dt_s:e} s is {steps:e} steps: at most 2e7 per run (shorten --duration or raise dt_s)"
        );
    }
    Ok(())
}

/// Runs the tone of `args`; returns the summary and the response.
pub fn run_tone(args: &SimulateArgs) -> Result<(Summary, ToneResponse, Cochlea)> {
    let Some(f) = args.tone else { bail!("--tone is required (or --wav FILE, or --figure 5)") };
    let duration = args.duration.unwrap_or(0.025);
    let (cfg, loss) = with_hearing_loss(args, model_config(&args.model)?)?;
    // The model's own bounds first: the tone's bound below is measured in its dt.
    cfg.params.validate().context("the model")?;
    let nyquist = 0.5 / cfg.params.dt_s;
    if !(f.is_finite() && f > 0.0 && f < nyquist) {
        bail!("--tone {f} is out of range: it must be > 0 and < {nyquist} Hz (half the sampling rate 1/dt)");
    }
    if !(duration.is_finite() && duration > 0.0 && duration <= 60.0) {
        bail!("--duration {} is out of range: it must be > 0 and <= 60 s", duration);
    }
    check_steps(duration, cfg.params.dt_s)?;
    if !(args.level_db_spl.is_finite() && args.level_db_spl <= 160.0) {
        bail!("--level-db-spl {} is out of range: it must be finite and <= 160 dB SPL", args.level_db_spl);
    }
    let mut cochlea = Cochlea::new(cfg.clone()).context("building the model")?;
    let stimulus = Stimulus::tone(f, args.level_db_spl, duration);
    let timer = CpuTimer::start();
    let r = tone_response(&mut cochlea, &stimulus, f, duration, WINDOW_S).context("simulating the tone")?;
    let (compute_s, _) = timer.elapsed_s();
    let Some(peak) = r.peak else { bail!("the response has no peak (all zero?)") };
    let gw = cfg.params.greenwood.place_on_cochlea_m(f);
    if gw.is_none() {
        eprintln!("warning: {}; the place error is not defined", cfg.params.greenwood.outside_words(f));
    }
    let bm_peak = r.bm_displacement_m.iter().cloned().fold(0.0, f64::max);
    let summary = Summary {
        frequency_hz: f,
        level_db_spl: args.level_db_spl,
        stapes_velocity_m_per_s: db_spl_to_stapes_velocity(args.level_db_spl),
        peak_place_m: peak.place_m,
        greenwood_place_m: gw,
        place_error_m: gw.map(|g| peak.place_m - g),
        peak_amplitude_m: peak.value,
        bm_peak_amplitude_m: bm_peak,
        segments: cochlea.segments(),
        dt_s: cochlea.dt_s(),
        integrator: cfg.integrator.as_str(),
        precision: cfg.precision.as_str(),
        threads: cfg.threads.count(),
        met: cfg.met.as_str(),
        duration_s: duration,
        window_s: r.window_steps as f64 * cochlea.dt_s(),
        steps: (duration / cochlea.dt_s()).round() as usize,
        compute_s,
        files_written: Vec::new(),
        audiogram: loss.as_ref().map(|l| l.audiogram.to_string()),
        hearing_loss: loss,
        loudest_window_start_s: None,
        loudest_peak_place_m: None,
        last_window_re_loudest_db: None,
    };
    Ok((summary, r, cochlea))
}

/// Largest |xi_r| window of a sound: the readout's window (10 ms, the default `window_s`).
const SOUND_WINDOW_S: f64 = 0.01;

/// A sound file (WAV or bag) through the active cochlea, summarised with the keys of the tone run:
/// `frequency_hz` is the sound's dominant frequency (power spectrum of what was played),
/// `level_db_spl` the level of its peak pressure, and the place is that of the largest |xi_r|
/// over the last 10 ms window, located as the readout does ([`corti_model::place::locate`]).
pub fn run_sound(args: &SimulateArgs, path: &Path) -> Result<(Summary, corti_model::sound::Playback, CochleaConfig)> {
    use corti_io::source::SoundSource;
    use corti_model::place::{locate, Envelope, WindowEnvelope};
    use corti_model::sound::{dominant_frequency_hz, PlaybackSpec};
    let (mut cfg, loss) = with_hearing_loss(args, model_config(&args.model)?)?;
    cfg.input = StapesInput::Velocity;
    let duration = args.duration.unwrap_or(0.0);
    let source = match args.bag {
        Some(_) => SoundSource::Bag { path: path.to_path_buf(), topic: args.bag_topic.clone() },
        None => SoundSource::Wav(path.to_path_buf()),
    };
    let spec = PlaybackSpec {
        start_offset_s: args.start_offset,
        duration_s: duration,
        gain_db: args.gain_db,
        ..Default::default()
    };
    let rate = 1.0 / cfg.params.dt_s;
    let playback = source.playback(args.channel, rate, &spec).with_context(|| source.flag())?;
    let n = playback.samples() as usize;
    if n as f64 / rate > 600.0 {
        bail!("{} {}: {} s is out of range: at most 600 s", source.flag(), path.display(), n as f64 / rate);
    }
    check_steps(n as f64 / rate, cfg.params.dt_s)?;
    let mut cochlea = Cochlea::new(cfg.clone()).context("building the model")?;
    let segments = cochlea.segments();
    let mut frames = corti_model::active::Frames::new(segments, 1000);
    let window_steps = ((SOUND_WINDOW_S * rate).round() as usize).min(n).max(1);
    let mut rl = WindowEnvelope::new(segments, Envelope::PeakAbs);
    let mut bm = WindowEnvelope::new(segments, Envelope::PeakAbs);
    // Every window from the start, for the loudest one: (its start step, its largest |xi_r|,
    // its envelope).
    let top = |e: &[f64]| e.iter().copied().fold(0.0, f64::max);
    let mut window = WindowEnvelope::new(segments, Envelope::PeakAbs);
    let mut loudest: Option<(usize, f64, Vec<f64>)> = None;
    let mut keep_if_loudest = |start_step: usize, e: Vec<f64>| {
        let t = top(&e);
        if loudest.as_ref().is_none_or(|(_, l, _)| t > *l) {
            loudest = Some((start_step, t, e));
        }
    };
    let mut block = vec![0.0; 1000];
    let timer = CpuTimer::start();
    let mut start = 0usize;
    while start < n {
        let len = 1000.min(n - start);
        playback.render_velocity_into(start as u64, &mut block[..len]);
        cochlea.step_block(&block[..len], &mut frames).context("simulating the sound")?;
        for j in 0..len {
            if start + j >= n - window_steps {
                rl.push(frames.rl_displacement(j));
                bm.push(frames.bm_displacement(j));
            }
            window.push(frames.rl_displacement(j));
            if window.steps() == window_steps {
                keep_if_loudest(start + j + 1 - window_steps, window.take());
            }
        }
        start += len;
    }
    let (compute_s, _) = timer.elapsed_s();
    if window.steps() > 0 {
        let steps = window.steps();
        keep_if_loudest(n - steps, window.take());
    }
    let gw = cfg.params.greenwood;
    let x = cochlea.segment_table().x_m.clone();
    let envelope = rl.take();
    let (loudest_start, loudest_place, last_re_loudest) = match &loudest {
        Some((at, t, e)) => (
            Some(*at as f64 / rate),
            locate(e, &x, -20.0).map(|p| p.peak.place_m),
            (*t > 0.0).then(|| 20.0 * (top(&envelope) / t).max(1e-300).log10()),
        ),
        None => (None, None, None),
    };
    let Some(found) = locate(&envelope, &x, -20.0) else { bail!("the response has no peak (silence?)") };
    let clip = playback.clip_velocity_m_per_s();
    let f = dominant_frequency_hz(clip, rate).unwrap_or(f64::NAN);
    let peak_v = clip.iter().fold(0.0f64, |m, v| m.max(f64::from(v.abs())));
    let greenwood_place_m = gw.place_on_cochlea_m(f);
    let summary = Summary {
        frequency_hz: f,
        level_db_spl: corti_model::stimulus::stapes_velocity_to_db_spl(peak_v),
        stapes_velocity_m_per_s: peak_v,
        peak_place_m: found.peak.place_m,
        greenwood_place_m,
        place_error_m: greenwood_place_m.map(|g| found.peak.place_m - g),
        peak_amplitude_m: found.peak.value,
        bm_peak_amplitude_m: bm.take().into_iter().fold(0.0, f64::max),
        segments,
        dt_s: cochlea.dt_s(),
        integrator: cfg.integrator.as_str(),
        precision: cfg.precision.as_str(),
        threads: cfg.threads.count(),
        met: cfg.met.as_str(),
        duration_s: n as f64 / rate,
        window_s: window_steps as f64 / rate,
        steps: n,
        compute_s,
        files_written: Vec::new(),
        audiogram: loss.as_ref().map(|l| l.audiogram.to_string()),
        hearing_loss: loss,
        loudest_window_start_s: loudest_start,
        loudest_peak_place_m: loudest_place,
        last_window_re_loudest_db: last_re_loudest,
    };
    Ok((summary, playback, cfg))
}

/// The pictures `args` asks for (none: an empty request).
fn picture_request(args: &SimulateArgs, what: String, loss: Option<&HearingLoss>) -> crate::pictures::Request {
    let what = match loss {
        Some(l) => format!("{what}, hearing loss {} dB HL", l.audiogram),
        None => what,
    };
    crate::pictures::Request {
        hearing_loss: loss.cloned(),
        cochleagram: args.cochleagram.clone(),
        neurogram: args.neurogram.clone(),
        envelope: args.envelope,
        dynamic_range_db: args.dynamic_range_db,
        what,
        save: args.save.clone(),
    }
}

/// Draws the pictures of `req` (if any) for the run of `config`; returns the files written.
fn pictures(
    req: &crate::pictures::Request,
    config: &CochleaConfig,
    steps: usize,
    fill: impl FnMut(u64, &mut [f64]) -> Result<()>,
    input_pa: impl FnOnce() -> Result<Vec<f32>>,
) -> Result<Vec<String>> {
    if req.is_empty() {
        return Ok(Vec::new());
    }
    let files = crate::pictures::draw(req, config, steps, fill, input_pa)?;
    Ok(files.iter().map(|p| p.display().to_string()).collect())
}

/// Stapes velocities (m/s) as the pressures (Pa) that play them through the flat middle ear.
fn pascals(velocity: &[f64]) -> Vec<f32> {
    velocity.iter().map(|v| (v / STAPES_VELOCITY_PER_PA) as f32).collect()
}

/// `corti simulate`.
pub fn simulate(args: &SimulateArgs) -> Result<()> {
    if let Some(n) = args.figure {
        if n != 5 {
            bail!("--figure {n} is not available: only 5 (Liu & Neely 2010, Fig. 5)");
        }
        return figure5(&args.model, &args.out);
    }
    picture_request(args, String::new(), None).validate()?;
    match args.wav.as_ref().or(args.bag.as_ref()) {
        Some(path) => simulate_sound(args, path),
        None => simulate_tone(args),
    }
}

/// A WAV file or a bag: its summary, pictures and arrays.
fn simulate_sound(args: &SimulateArgs, path: &Path) -> Result<()> {
    let (mut s, playback, cfg) = run_sound(args, path)?;
    let name = path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned());
    let played = || {
        let mut v = vec![0.0; s.steps];
        playback.render_velocity_into(0, &mut v);
        Ok(pascals(&v))
    };
    let fill = |start, block: &mut [f64]| {
        playback.render_velocity_into(start, block);
        Ok(())
    };
    s.files_written = pictures(&picture_request(args, name, s.hearing_loss.as_ref()), &cfg, s.steps, fill, played)?;
    if args.json {
        println!("{}", serde_json::to_string(&s)?);
        return Ok(());
    }
    println!(
        "{}: dominant frequency {:.1} Hz, peak {:.3} dB SPL; place {:.3} mm ({}) over the last {:.0} ms",
        path.display(),
        s.frequency_hz,
        s.level_db_spl,
        s.peak_place_m * 1e3,
        match (s.greenwood_place_m, s.place_error_m) {
            (Some(g), Some(e)) => format!("Greenwood {:.3} mm, error {:+.3} mm", g * 1e3, e * 1e3),
            _ => "no Greenwood place: the frequency lies outside the cochlea".to_string(),
        },
        s.window_s * 1e3
    );
    if let (Some(db), Some(at), Some(place)) =
        (s.last_window_re_loudest_db, s.loudest_window_start_s, s.loudest_peak_place_m)
    {
        if db < -20.0 {
            println!(
                "  the last {:.0} ms are {:.0} dB below the loudest; at its loudest ({:.3}–{:.3} s) the place is {:.3} mm (CF {:.0} Hz)",
                s.window_s * 1e3,
                -db,
                at,
                at + s.window_s,
                place * 1e3,
                cfg.params.greenwood.frequency_hz(place)
            );
        }
    }
    if let Some(loss) = &s.hearing_loss {
        print_hearing_loss(&mut std::io::stdout().lock(), loss)?;
    }
    for f in &s.files_written {
        println!("wrote {f}");
    }
    Ok(())
}

/// A tone: its summary, profile figure and CSV, pictures and arrays.
fn simulate_tone(args: &SimulateArgs) -> Result<()> {
    let (mut s, r, cochlea) = run_tone(args)?;
    let req =
        picture_request(args, format!("{} Hz at {} dB SPL", s.frequency_hz, s.level_db_spl), s.hearing_loss.as_ref());
    let config = cochlea.config().clone();
    let stimulus = Stimulus::tone(s.frequency_hz, s.level_db_spl, s.duration_s);
    // As the tone run renders it: block sample k is the input at step start + k + 1.
    let played = || {
        let mut v = vec![0.0; s.steps];
        stimulus.render_into(StapesInput::Velocity, config.params.dt_s, 1, &mut v).context("the tone")?;
        Ok(pascals(&v))
    };
    let fill = |start, block: &mut [f64]| {
        stimulus.render_into(config.input, config.params.dt_s, start + 1, block).context("the tone")
    };
    s.files_written = pictures(&req, &config, s.steps, fill, played)?;
    if let Some(path) = &args.csv {
        write_csv(path, &cochlea, &r)?;
    }
    if let Some(path) = &args.plot {
        plot_profile(path, &s, &cochlea, &r)?;
    }
    if args.json {
        println!("{}", serde_json::to_string(&s)?);
        return Ok(());
    }
    print_tone(&s, &cochlea)
}

/// The plain-text summary of a tone run.
fn print_tone(s: &Summary, cochlea: &Cochlea) -> Result<()> {
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "Active cochlea (after Liu & Neely 2010): {} segments, dt = {} µs, {} integrator ({}, {} thread{}), {} MET, {} stapes",
        s.segments,
        s.dt_s * 1e6,
        s.integrator,
        s.precision,
        s.threads,
        if s.threads == 1 { "" } else { "s" },
        s.met,
        match cochlea.config().params.stapes {
            corti_model::active::Stapes::MiddleEar => "middle-ear loaded",
            corti_model::active::Stapes::Rigid => "rigid",
            corti_model::active::Stapes::TwoPort => "two-port middle ear and sealed ear canal",
        }
    )?;
    writeln!(
        out,
        "Tone: {} Hz at {} dB SPL (stapes velocity {:.3e} m/s), {} ms; amplitude over the last {:.2} ms",
        s.frequency_hz,
        s.level_db_spl,
        s.stapes_velocity_m_per_s,
        s.duration_s * 1e3,
        s.window_s * 1e3
    )?;
    writeln!(out, "Peak |xi_r|:      {:.4e} m at {:.3} mm from the base", s.peak_amplitude_m, s.peak_place_m * 1e3)?;
    match (s.greenwood_place_m, s.place_error_m) {
        (Some(g), Some(e)) => writeln!(out, "Greenwood place:  {:.3} mm (peak error {:+.3} mm)", g * 1e3, e * 1e3)?,
        _ => writeln!(
            out,
            "Greenwood place:  none ({})",
            cochlea.config().params.greenwood.outside_words(s.frequency_hz)
        )?,
    }
    writeln!(out, "Peak |xi_b|:      {:.4e} m", s.bm_peak_amplitude_m)?;
    let rate = (s.segments * s.steps) as f64 / s.compute_s.max(1e-9);
    writeln!(out, "Computed {} steps in {:.3} s ({:.2e} section-samples/s)", s.steps, s.compute_s, rate)?;
    if let Some(loss) = &s.hearing_loss {
        print_hearing_loss(&mut out, loss)?;
    }
    for f in &s.files_written {
        writeln!(out, "wrote {f}")?;
    }
    Ok(())
}

fn write_csv(path: &Path, cochlea: &Cochlea, r: &ToneResponse) -> Result<()> {
    let mut text = String::from("x_m,rl_amplitude_m,bm_amplitude_m,rl_phase_rad,rl_snapshot_m\n");
    for (i, x) in cochlea.segment_table().x_m.iter().enumerate() {
        let (re, im) = r.rl_phasor_m[i];
        text.push_str(&format!(
            "{x:.6e},{:.6e},{:.6e},{:.6},{:.6e}\n",
            r.rl_displacement_m[i],
            r.bm_displacement_m[i],
            im.atan2(re),
            r.rl_snapshot_m[i]
        ));
    }
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

fn db_profile(x_m: &[f64], a: &[f64], reference: f64) -> Vec<(f64, f64)> {
    x_m.iter().zip(a).map(|(x, v)| (x * 1e3, (20.0 * (v / reference).log10()).max(-80.0))).collect()
}

fn plot_profile(path: &Path, s: &Summary, cochlea: &Cochlea, r: &ToneResponse) -> Result<()> {
    let x = &cochlea.segment_table().x_m;
    let reference = s.peak_amplitude_m;
    let plot = LinePlot {
        title: format!("{} Hz, {} dB SPL: amplitude along the cochlea ({} MET)", s.frequency_hz, s.level_db_spl, s.met),
        x_label: "place from the base (mm)".into(),
        y_label: format!("amplitude (dB re {:.3e} m)", reference),
        x_range: (0.0, cochlea.config().params.length_m * 1e3),
        y_range: (-80.0, 5.0),
        curves: vec![
            Curve {
                label: "|xi_r| reticular lamina".into(),
                points: db_profile(x, &r.rl_displacement_m, reference),
                thin: false,
            },
            Curve {
                label: "|xi_b| basilar membrane".into(),
                points: db_profile(x, &r.bm_displacement_m, reference),
                thin: true,
            },
        ],
        markers: s
            .greenwood_place_m
            .map(|g| (g * 1e3, format!("Greenwood place {:.2} mm", g * 1e3)))
            .into_iter()
            .collect(),
    };
    line_plot(path, (1000, 620), &plot)
}

/// Liu & Neely (2010) Fig. 5: left, the RL displacement along the cochlea after 25 ms for
/// 500 Hz, 1 kHz and 2 kHz at 0 dB, each normalised to its largest magnitude (with the
/// normalised envelope); right, the RL displacement over the last 700 steps of 10 µs of the
/// 2 kHz tone, normalised. Writes `fig5.png`, `fig5_left.csv` and `fig5_right.csv` into `out`.
pub fn figure5(model: &ModelArgs, out: &Path) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let cfg = model_config(model)?;
    let duration = 0.025;
    let mut curves = Vec::new();
    let mut left_csv = String::from("frequency_hz,x_m,rl_snapshot_normalised,rl_envelope_normalised\n");
    let mut x_mm = Vec::new();
    for f in [500.0, 1000.0, 2000.0] {
        let mut c = Cochlea::new(cfg.clone())?;
        x_mm = c.segment_table().x_m.iter().map(|x| x * 1e3).collect();
        let r = tone_response(&mut c, &Stimulus::tone(f, 0.0, duration), f, duration, WINDOW_S)?;
        let norm = r.rl_snapshot_m.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(f64::MIN_POSITIVE);
        let env_norm = r.rl_displacement_m.iter().cloned().fold(0.0f64, f64::max).max(f64::MIN_POSITIVE);
        let label = if f < 1000.0 { format!("{f} Hz") } else { format!("{} kHz", f / 1000.0) };
        curves.push(Curve {
            label: format!("{label}: xi_r at 25 ms"),
            points: x_mm.iter().zip(&r.rl_snapshot_m).map(|(x, v)| (*x, v / norm)).collect(),
            thin: false,
        });
        for (i, x) in c.segment_table().x_m.iter().enumerate() {
            left_csv.push_str(&format!(
                "{f},{x:.6e},{:.6e},{:.6e}\n",
                r.rl_snapshot_m[i] / norm,
                r.rl_displacement_m[i] / env_norm
            ));
        }
    }
    std::fs::write(out.join("fig5_left.csv"), left_csv)?;
    // Right: the surface of the 2 kHz tone's last 700 steps.
    let mut c = Cochlea::new(cfg.clone())?;
    let n = c.segments();
    let dt = c.dt_s();
    let steps = (duration / dt).round() as usize;
    let keep = 700.min(steps);
    let input = Stimulus::tone(2000.0, 0.0, duration).render(StapesInput::Acceleration, dt, steps + 1)?;
    let mut frames = corti_model::active::Frames::new(n, 100);
    let mut rows: Vec<Vec<f64>> = Vec::with_capacity(keep);
    for (b, block) in input[1..].chunks(100).enumerate() {
        c.step_block(block, &mut frames)?;
        for j in 0..block.len() {
            if b * 100 + j >= steps - keep {
                rows.push(frames.rl_displacement(j).to_vec());
            }
        }
    }
    let peak = rows.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs())).max(f64::MIN_POSITIVE);
    let values: Vec<Vec<f64>> = rows.iter().map(|r| r.iter().map(|v| v / peak).collect()).collect();
    let mut right_csv = String::from("t_s,x_m,rl_displacement_m\n");
    for (k, row) in rows.iter().enumerate() {
        let t = (steps - keep + k + 1) as f64 * dt;
        for (x, v) in c.segment_table().x_m.iter().zip(row).step_by(5) {
            right_csv.push_str(&format!("{t:.6e},{x:.6e},{v:.6e}\n"));
        }
    }
    std::fs::write(out.join("fig5_right.csv"), right_csv)?;
    let t0 = (steps - keep + 1) as f64 * dt * 1e3;
    let left = LinePlot {
        title: "RL displacement after 25 ms, 0 dB SPL".into(),
        x_label: "place from the base (mm)".into(),
        y_label: "xi_r / max |xi_r|".into(),
        x_range: (0.0, x_mm.last().copied().unwrap_or(35.0) + 0.025),
        y_range: (-1.1, 1.6),
        curves,
        markers: Vec::new(),
    };
    let right = Surface {
        title: format!("RL displacement, 2 kHz, last {keep} steps of {} µs", dt * 1e6),
        x_label: "place from the base (mm)".into(),
        y_label: "time (ms)".into(),
        x_range: (x_mm[0], x_mm[n - 1]),
        y_range: (t0, steps as f64 * dt * 1e3),
        values,
        value_label: format!("xi_r / {:.2e} m", peak),
    };
    let path = out.join("fig5.png");
    line_and_surface(&path, (1800, 680), &left, &right)?;
    println!("wrote {}, fig5_left.csv, fig5_right.csv", path.display());
    Ok(())
}

/// What `corti stability --json` prints.
#[derive(Debug, Serialize)]
pub struct StabilitySummary {
    /// True if all eigenvalues have negative real part.
    pub stable: bool,
    /// Largest real part, 1/s.
    pub max_real_part_per_s: f64,
    /// Frequency of that mode, Hz.
    pub frequency_of_max_hz: f64,
    /// Eigenvalues with real part >= 0.
    pub unstable_modes: usize,
    /// `|λ|max dt`: the stiffest mode against the time step.
    pub max_modulus_times_dt: f64,
    /// Order of the state matrix.
    pub order: usize,
}

/// `corti stability`: eigenvalues of the linearised model.
pub fn stability(args: &crate::cli::StabilityArgs) -> Result<()> {
    let mut cfg = model_config(&args.model)?;
    if cfg.met == Met::Boltzmann {
        cfg.met = Met::Linear;
    }
    let cochlea = Cochlea::new(cfg)?;
    let (s, _) = cochlea.stability()?;
    let summary = StabilitySummary {
        stable: s.is_stable(),
        max_real_part_per_s: s.max_real_part_per_s,
        frequency_of_max_hz: s.frequency_of_max_hz,
        unstable_modes: s.unstable_modes,
        max_modulus_times_dt: s.max_modulus_per_s * cochlea.dt_s(),
        order: s.order,
    };
    let mut out = std::io::stdout().lock();
    if args.json {
        writeln!(out, "{}", serde_json::to_string(&summary)?)?;
    } else {
        writeln!(
            out,
            "{}: largest real part {:.3} 1/s (mode at {:.1} Hz), {} unstable of {} modes, |λ|max·dt = {:.3}",
            if summary.stable { "stable" } else { "UNSTABLE" },
            summary.max_real_part_per_s,
            summary.frequency_of_max_hz,
            summary.unstable_modes,
            summary.order,
            summary.max_modulus_times_dt
        )?;
    }
    Ok(())
}
