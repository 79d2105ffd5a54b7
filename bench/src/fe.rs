//! `corti bench fe`: the FE box model's assembly, ordering, factorisation and solve at three
//! mesh sizes, a frequency sweep on all cores, and the time domain's factorisation and cost per
//! step on the same meshes against one frequency-domain solve.

use std::time::Instant;

use anyhow::Result;
use clap::Args;
use serde::Serialize;

use corti_model::fe::reduce;
use corti_model::fe::transient::{Transient, TransientParams};
use corti_model::fe::wave;
use corti_model::fe::{c64, FeModel, FeParams, Mesh, MeshParams, Ordering, Solver, System, Workspace};

/// `corti bench fe`.
#[derive(Debug, Clone, Args)]
pub struct BenchFeArgs {
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Repetitions of each factorisation (the fastest counts).
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    /// Skip the largest (≈170k-unknown) mesh.
    #[arg(long)]
    pub quick: bool,
}

#[derive(Debug, Serialize)]
struct BenchMesh {
    nx: usize,
    ny: usize,
    unknowns: usize,
    pressure_dofs: usize,
    factor_entries: usize,
    assembly_s: f64,
    ordering_symbolic_s: f64,
    amd_factor_entries: usize,
    numeric_factorisation_s: f64,
    amd_numeric_factorisation_s: f64,
    solve_per_frequency_s: f64,
    /// Time domain: the effective matrix's one factorisation (assembly, ordering, `LDLᵀ`), s.
    time_domain_factor_s: f64,
    /// Its factor's entries.
    time_domain_factor_entries: usize,
    /// Wall time per step (one solve and the right-hand side), mean over the steps of a 1 kHz
    /// tone's onset, s.
    time_domain_per_step_s: f64,
    /// Simulated milliseconds per wall second at 10 µs steps.
    time_domain_simulated_ms_per_wall_s: f64,
    /// Steps that cost as much as one frequency-domain solve.
    time_domain_steps_per_frequency_solve: f64,
}

#[derive(Debug, Serialize)]
struct BenchReport {
    frequency_hz: f64,
    meshes: Vec<BenchMesh>,
    factorisation_growth_exponent: f64,
    sweep_frequencies: usize,
    sweep_unknowns: usize,
    sweep_threads: usize,
    sweep_wall_s: f64,
}

/// The time domain on `model` (default stepping): its one factorisation (s), the factor's
/// entries, and the wall time per step (s) over the onset of an `f` Hz tone.
fn time_domain(model: &FeModel, f: f64) -> Result<(f64, usize, f64)> {
    let t = Instant::now();
    let tp = TransientParams::default();
    let mut transient = Transient::new(model, tp)?;
    let factor_s = t.elapsed().as_secs_f64();
    let steps = if model.unknowns() > 100_000 { 100 } else { 300 };
    let acc = wave::tone_acceleration(f, model.params().stapes_displacement_m, 2.5e-3, tp.dt_s, steps)?;
    let t = Instant::now();
    for a in acc {
        transient.step(a)?;
    }
    Ok((factor_s, transient.factor_entries(), t.elapsed().as_secs_f64() / steps as f64))
}

fn fastest(repeat: usize, mut f: impl FnMut() -> Result<()>) -> Result<f64> {
    let mut best = f64::INFINITY;
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        f()?;
        best = best.min(t.elapsed().as_secs_f64());
    }
    Ok(best)
}

/// `corti bench fe`: wall-clock seconds on one thread per factorisation (the fastest of
/// `--repeat`), and the sweep's wall time on all cores.
pub fn bench(args: &BenchFeArgs) -> Result<()> {
    let f = 1000.0;
    let omega = 2.0 * std::f64::consts::PI * f;
    let params = FeParams::default();
    let mut sizes = vec![(250, 20), (500, 40)];
    if !args.quick {
        sizes.push((2000, 40));
    }
    let mut meshes = Vec::new();
    for (nx, ny) in sizes {
        let mp = MeshParams { nx, ny, grading: 1.0 };
        let t = Instant::now();
        let mesh = Mesh::new(&params, &mp);
        let system = System::new(&params, &mesh);
        let assembly_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let model = FeModel::new(params.clone(), mp, Ordering::NestedDissection)?;
        let ordering_symbolic_s = (t.elapsed().as_secs_f64() - assembly_s).max(0.0);
        let mut values = vec![c64::new(0.0, 0.0); system.nnz()];
        system.values_into(omega, &mut values);
        let mut ws = Workspace::default();
        let numeric = fastest(args.repeat, || Ok(model.solver().factorize_ldlt(&values, &mut ws)?))?;
        let amd = Solver::new(&system.col_ptr, &system.row_idx, &[], Ordering::Amd)?;
        let mut ws_amd = Workspace::default();
        let amd_numeric = fastest(args.repeat, || Ok(amd.factorize_ldlt(&values, &mut ws_amd)?))?;
        let solve = fastest(args.repeat, || {
            model.solve_with(f, &mut ws)?;
            Ok(())
        })?;
        let (time_domain_factor_s, factor_entries, per_step) = time_domain(&model, f)?;
        let tp = TransientParams::default();
        meshes.push(BenchMesh {
            time_domain_factor_s,
            time_domain_factor_entries: factor_entries,
            time_domain_per_step_s: per_step,
            time_domain_simulated_ms_per_wall_s: tp.dt_s * 1e3 / per_step,
            time_domain_steps_per_frequency_solve: solve / per_step,
            nx,
            ny,
            unknowns: mesh.unknowns(),
            pressure_dofs: mesh.pressure_unknowns,
            factor_entries: model.solver().factor_entries(),
            assembly_s,
            ordering_symbolic_s,
            amd_factor_entries: amd.factor_entries(),
            numeric_factorisation_s: numeric,
            amd_numeric_factorisation_s: amd_numeric,
            solve_per_frequency_s: solve,
        });
    }
    // Growth exponent: least-squares slope of log time over log unknowns.
    let pts: Vec<(f64, f64)> =
        meshes.iter().map(|m| ((m.unknowns as f64).ln(), m.numeric_factorisation_s.ln())).collect();
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / pts.len() as f64;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / pts.len() as f64;
    let growth =
        pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>() / pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
    // The 64-frequency sweep on the 40k mesh, all cores.
    let sweep_model = FeModel::new(params, MeshParams { nx: 500, ny: 40, grading: 1.0 }, Ordering::NestedDissection)?;
    let freqs = reduce::log_sweep(200.0, 10_000.0, 64);
    let n_threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let t = Instant::now();
    for r in sweep_model.sweep(&freqs, n_threads) {
        r?;
    }
    let sweep_wall_s = t.elapsed().as_secs_f64();
    let report = BenchReport {
        frequency_hz: f,
        meshes,
        factorisation_growth_exponent: growth,
        sweep_frequencies: freqs.len(),
        sweep_unknowns: sweep_model.unknowns(),
        sweep_threads: n_threads,
        sweep_wall_s,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    println!("FE box model at {f} Hz, one thread, fastest of {} (wall-clock seconds)", args.repeat.max(1));
    println!(
        "{:>10}  {:>9}  {:>8}  {:>9}  {:>11}  {:>9}  {:>11}  {:>9}",
        "mesh", "unknowns", "assembly", "ND+symb.", "L entries", "LDLᵀ (ND)", "L (AMD)", "LDLᵀ(AMD)"
    );
    for m in &report.meshes {
        println!(
            "{:>10}  {:>9}  {:>8.3}  {:>9.3}  {:>11}  {:>9.3}  {:>11}  {:>9.3}   solve+refine {:.3}",
            format!("{}×{}", m.nx, m.ny),
            m.unknowns,
            m.assembly_s,
            m.ordering_symbolic_s,
            m.factor_entries,
            m.numeric_factorisation_s,
            m.amd_factor_entries,
            m.amd_numeric_factorisation_s,
            m.solve_per_frequency_s
        );
    }
    println!("factorisation time grows as unknowns^{:.2}", report.factorisation_growth_exponent);
    println!("time domain (10 µs steps, one real LDLᵀ, one solve per step):");
    for m in &report.meshes {
        println!(
            "{:>10}  {:>9}  factor {:.3} s ({} entries), {:.3} ms per step, {:.2} simulated ms per wall s, one frequency-domain solve = {:.0} steps",
            format!("{}×{}", m.nx, m.ny),
            m.unknowns,
            m.time_domain_factor_s,
            m.time_domain_factor_entries,
            m.time_domain_per_step_s * 1e3,
            m.time_domain_simulated_ms_per_wall_s,
            m.time_domain_steps_per_frequency_solve
        );
    }
    println!(
        "sweep: {} frequencies on {} unknowns, {} threads: {:.2} s",
        report.sweep_frequencies, report.sweep_unknowns, report.sweep_threads, report.sweep_wall_s
    );
    Ok(())
}
