//! `corti fe` and `corti bench fe`: the finite-element box model on the command line.

use std::path::Path;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use serde::Serialize;

use corti_model::fe::reduce;
use corti_model::fe::{c64, FeModel, FeParams, FeResponse, MeshParams, Ordering};

use crate::cli::{CalibrateArg, FeArgs};
use crate::figures::{self, Curve, LinePlot, Surface};

pub(crate) fn threads(requested: Option<usize>) -> usize {
    requested.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1)
}

/// A Greenwood place if it lies on the cochlea (`0..=length_m` of the model's map), else
/// `None`: a frequency above the base's characteristic frequency has no place, and is not
/// reported as a negative one.
fn on_map(model: &FeModel, place_m: f64) -> Option<f64> {
    (0.0..=model.params().greenwood.length_m).contains(&place_m).then_some(place_m)
}

/// One row of `corti fe --json`.
#[derive(Debug, Serialize)]
struct ResultRow {
    frequency_hz: f64,
    peak_place_m: f64,
    /// Null when the frequency has no place on the map (above the base's CF).
    greenwood_place_m: Option<f64>,
    place_error_m: Option<f64>,
    w_max_over_us: f64,
    peak_width_m: f64,
    relative_residual: f64,
    refinements: usize,
    factorisation: corti_model::fe::Factorisation,
    condition_lower_bound: f64,
    elements_per_wavelength: f64,
}

#[derive(Debug, Serialize)]
struct MeshInfo {
    nx: usize,
    ny: usize,
    grading: f64,
    nx_total: usize,
    unknowns: usize,
    pressure_dofs: usize,
    bm_dofs: usize,
    factor_entries: usize,
}

#[derive(Debug, Serialize)]
struct FeReport {
    mesh: MeshInfo,
    stiffness: corti_model::fe::Stiffness,
    threads: usize,
    wall_s: f64,
    results: Vec<ResultRow>,
    export: Option<String>,
}

pub(crate) fn fe_params(config: Option<&Path>) -> Result<FeParams> {
    let Some(path) = config else { return Ok(FeParams::default()) };
    let text = corti_io::file::read_text(path).with_context(|| format!("reading --config {}", path.display()))?;
    let p: FeParams = serde_json::from_str(&text).with_context(|| format!("parsing --config {}", path.display()))?;
    p.validate().with_context(|| format!("checking --config {}", path.display()))?;
    Ok(p)
}

/// Memory this machine can give now, bytes (`MemAvailable` of `/proc/meminfo`), if known.
pub(crate) fn available_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Refuses a mesh whose model would not fit in the memory available, before anything of it
/// is allocated (an allocation failure aborts the process without a word).
pub(crate) fn check_memory(params: &FeParams, mesh: &MeshParams, threads: usize) -> Result<()> {
    mesh.validate().context("the mesh")?;
    let e = corti_model::fe::MemoryEstimate::of(params, mesh);
    let need = e.total_bytes(threads);
    let gb = |b: u64| b as f64 / 1e9;
    if let Some(free) = available_bytes() {
        if need > free {
            bail!(
                "--nx {} --ny {}: the FE model needs at least {:.1} GB ({} unknowns: assembly {:.1} GB, {threads} factor(s) of at least {:.1} GB each), more than the {:.1} GB available; use a coarser mesh or fewer --threads",
                mesh.nx,
                mesh.ny,
                gb(need),
                e.unknowns,
                gb(e.assembly_bytes),
                gb(e.factor_bytes),
                gb(free)
            );
        }
    }
    Ok(())
}

/// `corti fe`.
pub fn run(args: &FeArgs) -> Result<()> {
    if args.time_domain {
        return crate::fe_time::run(args);
    }
    let params = fe_params(args.config.as_deref())?;
    if args.freqs.is_empty() {
        bail!("--freqs: give at least one frequency");
    }
    for &f in &args.freqs {
        corti_model::fe::check_frequency(f).context("--freqs")?;
    }
    let mesh = MeshParams { nx: args.nx, ny: args.ny, grading: args.grading };
    let t0 = Instant::now();
    let n_threads = threads(args.threads);
    check_memory(&params, &mesh, n_threads)?;
    let params = match args.calibrate {
        None => params,
        Some(CalibrateArg::PowerLaw) => {
            let five = [200.0, 500.0, 1000.0, 2000.0, 5000.0];
            reduce::calibrate_power_law(&params, mesh, &five, args.calibration_passes, n_threads)
                .context("calibrating")?
        }
        Some(CalibrateArg::Table) => {
            let sweep = reduce::log_sweep(100.0, 10_000.0, 20);
            reduce::calibrate_stiffness_table(&params, mesh, &sweep, args.calibration_passes, 141, n_threads)
                .context("calibrating")?
        }
    };
    let stiffness = params.stiffness.clone();
    let model = FeModel::new(params, mesh, Ordering::NestedDissection).context("building the FE model")?;
    let mut results = Vec::with_capacity(args.freqs.len());
    for r in model.sweep(&args.freqs, n_threads) {
        results.push(r?);
    }
    let wall_s = t0.elapsed().as_secs_f64();
    if let Some(dir) = &args.plots {
        plots(&model, &results, dir)?;
    }
    let export = match &args.export {
        Some(path) => {
            let sweep = reduce::log_sweep(100.0, 16_000.0, 24);
            let generator = format!("corti {} (corti fe --nx {} --ny {})", env!("CARGO_PKG_VERSION"), args.nx, args.ny);
            let set = reduce::export(&model, args.segments, &sweep, n_threads, &generator).context("exporting")?;
            set.validate().context("checking the export")?;
            // The active model's calibration on this set (stapes load, MET scales; checked stable).
            let set = corti_model::active::fe_maps::calibrate(&set, &corti_model::active::ActiveParams::default())
                .context("calibrating the active model on the export")?;
            let text = serde_json::to_string_pretty(&set)?;
            std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))?;
            Some(path.display().to_string())
        }
        None => None,
    };
    let m = model.mesh();
    let report = FeReport {
        stiffness,
        mesh: MeshInfo {
            nx: m.nx,
            ny: m.ny,
            grading: args.grading,
            nx_total: m.nx_total,
            unknowns: m.unknowns(),
            pressure_dofs: m.pressure_unknowns,
            bm_dofs: m.bm_unknowns,
            factor_entries: model.solver().factor_entries(),
        },
        threads: n_threads,
        wall_s,
        results: results
            .iter()
            .map(|r| ResultRow {
                frequency_hz: r.frequency_hz,
                peak_place_m: r.peak_place_m,
                greenwood_place_m: on_map(&model, r.greenwood_place_m),
                place_error_m: on_map(&model, r.greenwood_place_m).map(|g| r.peak_place_m - g),
                w_max_over_us: r.w_max_over_us,
                peak_width_m: r.peak_width_m,
                relative_residual: r.solve.relative_residual,
                refinements: r.solve.refinements,
                factorisation: r.solve.factorisation,
                condition_lower_bound: r.solve.condition_lower_bound,
                elements_per_wavelength: r.elements_per_wavelength,
            })
            .collect(),
        export,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_table(&report);
    }
    Ok(())
}

/// The plain-text form of `corti fe`: the mesh, then one line per frequency.
fn print_table(report: &FeReport) {
    let (mi, n_threads, wall_s) = (&report.mesh, report.threads, report.wall_s);
    println!(
        "FE box model: {} × {} elements (+{} in the helicotrema gap), {} unknowns ({} pressure, {} BM); {} threads, {:.2} s",
        mi.nx,
        mi.ny,
        mi.nx_total - mi.nx,
        mi.unknowns,
        mi.pressure_dofs,
        mi.bm_dofs,
        n_threads,
        wall_s
    );
    println!(
        "{:>9}  {:>9}  {:>9}  {:>8}  {:>7}  {:>8}  {:>9}",
        "f (Hz)", "peak (mm)", "GW (mm)", "Δ (mm)", "|W|/Us", "-3dB (mm)", "residual"
    );
    let mm = |v: Option<f64>, signed: bool| match (v, signed) {
        (Some(x), false) => format!("{:.3}", x * 1e3),
        (Some(x), true) => format!("{:+.3}", x * 1e3),
        (None, _) => "outside".to_string(),
    };
    for r in &report.results {
        println!(
            "{:>9.1}  {:>9.3}  {:>9}  {:>8}  {:>7.3}  {:>8.3}  {:>9.1e}",
            r.frequency_hz,
            r.peak_place_m * 1e3,
            mm(r.greenwood_place_m, false),
            mm(r.place_error_m, true),
            r.w_max_over_us,
            r.peak_width_m * 1e3,
            r.relative_residual
        );
    }
    if let Some(path) = &report.export {
        println!("exported the active-model parameter set to {path}");
    }
}

/// Figs. 1–3: normalised |W| of every frequency; displacement and velocity at 1 kHz (or the
/// frequency nearest it); real and imaginary pressure over both chambers at that frequency.
fn plots(model: &FeModel, results: &[FeResponse], dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let length_mm = model.params().length_m * 1e3;
    let curves = results
        .iter()
        .map(|r| {
            let max = r.bm_displacement_m.iter().map(|z| z.norm()).fold(0.0, f64::max).max(1e-300);
            Curve {
                label: format!("{} Hz", r.frequency_hz),
                points: r.bm_x_m.iter().zip(&r.bm_displacement_m).map(|(x, w)| (x * 1e3, w.norm() / max)).collect(),
                thin: false,
            }
        })
        .collect();
    let markers = results
        .iter()
        .filter_map(|r| Some((on_map(model, r.greenwood_place_m)? * 1e3, format!("Greenwood {} Hz", r.frequency_hz))))
        .collect();
    figures::line_plot(
        &dir.join("fig1_bm_envelopes.png"),
        (1100, 650),
        &LinePlot {
            title: "Fig. 1: normalised BM displacement |W| / max |W| (FE box model)".into(),
            x_label: "distance from the stapes x (mm)".into(),
            y_label: "|W| / max |W|".into(),
            x_range: (0.0, length_mm),
            y_range: (0.0, 1.05),
            curves,
            markers,
        },
    )?;
    let Some(r) =
        results.iter().min_by(|a, b| (a.frequency_hz - 1000.0).abs().total_cmp(&(b.frequency_hz - 1000.0).abs()))
    else {
        return Ok(());
    };
    let panel = |name: &str, unit: &str, scale: f64, v: &[c64]| {
        let pts = |f: &dyn Fn(&c64) -> f64| r.bm_x_m.iter().zip(v).map(|(x, z)| (x * 1e3, f(z) * scale)).collect();
        let max = v.iter().map(|z| z.norm()).fold(0.0, f64::max) * scale;
        LinePlot {
            title: format!(
                "Fig. 2: BM {name} at {} Hz (Us = {} nm)",
                r.frequency_hz,
                model.params().stapes_displacement_m * 1e9
            ),
            x_label: "distance from the stapes x (mm)".into(),
            y_label: format!("{name} ({unit})"),
            x_range: (0.0, length_mm),
            y_range: (-1.05 * max, 1.05 * max),
            curves: vec![
                Curve { label: "real part (t = 0)".into(), points: pts(&|z| z.re), thin: false },
                Curve { label: "imaginary part".into(), points: pts(&|z| z.im), thin: true },
                Curve { label: "envelope |·|".into(), points: pts(&|z| z.norm()), thin: false },
            ],
            markers: vec![(r.peak_place_m * 1e3, "peak".into())],
        }
    };
    figures::two_line_plots(
        &dir.join("fig2_bm_displacement_velocity.png"),
        (1100, 900),
        &panel("displacement", "nm", 1e9, &r.bm_displacement_m),
        &panel("velocity", "µm/s", 1e6, &r.bm_velocity_m_per_s),
    )?;
    // Pressure over both chambers: rows from y = -H (ST) to y = +H (SV), columns along x.
    let rows = r.y_m.len();
    let cols = r.x_m.len();
    let h_mm = r.y_m[rows - 1] * 1e3;
    let field = |part: &dyn Fn(c64) -> f64| {
        let mut v = Vec::with_capacity(2 * rows);
        for j in (0..rows).rev() {
            v.push((0..cols).map(|i| part(r.pressure_st_pa[i * rows + j])).collect::<Vec<f64>>());
        }
        for j in 0..rows {
            v.push((0..cols).map(|i| part(r.pressure_sv_pa[i * rows + j])).collect::<Vec<f64>>());
        }
        v
    };
    let re = field(&|z| z.re);
    let im = field(&|z| z.im);
    let max = re.iter().chain(&im).flatten().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
    let norm = |v: Vec<Vec<f64>>| v.into_iter().map(|row| row.into_iter().map(|x| x / max).collect()).collect();
    let surface = |name: &str, values| Surface {
        title: format!(
            "Fig. 3: {name} part of the pressure at {} Hz (ST below, SV above; ±{max:.3e} Pa)",
            r.frequency_hz
        ),
        x_label: "x (mm)".into(),
        y_label: "y (mm)".into(),
        x_range: (0.0, r.x_m[cols - 1] * 1e3),
        y_range: (-h_mm, h_mm),
        values,
        value_label: "p / max |p|".into(),
    };
    figures::two_surfaces(
        &dir.join("fig3_pressure.png"),
        (1200, 800),
        &surface("real", norm(re)),
        &surface("imaginary", norm(im)),
    )?;
    Ok(())
}
