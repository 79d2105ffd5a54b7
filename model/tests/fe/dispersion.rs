//! The coupling's sign and factor, through the wavenumber of the travelling wave on a uniform
//! BM: `κ = i d(ln W)/dx` fitted over 8–20 mm against the root of the 2-D dispersion relation
//! `k(1 + iη) - ω² m = 2ρω² coth(κ_y H) / κ_y`, `κ_y = √(κ² - (ω/c)²)`.

use corti_model::fe::{FeParams, MeshParams, Stiffness};
use faer::c64;

use super::common::{model, MESH_10K, MESH_40K};

fn coth(z: c64) -> c64 {
    let e = (z * 2.0).exp();
    (e + 1.0) / (e - 1.0)
}

/// Newton's method on `D(κ) = Z - 2ρω² coth(κ_y H)/κ_y` from the short-wave guess.
fn analytic_root(p: &FeParams, k: f64, f: f64) -> c64 {
    let w = 2.0 * std::f64::consts::PI * f;
    let z = c64::new(k, k * p.loss_factor) - c64::new(w * w * p.bm_mass_kg_per_m2, 0.0);
    let rho = p.fluid_density_kg_per_m3;
    let kc2 = (w / p.sound_speed_m_per_s).powi(2);
    let h = p.chamber_height_m;
    let d = |kappa: c64| {
        let ky = (kappa * kappa - kc2).sqrt();
        z - coth(ky * h) * (2.0 * rho * w * w) / ky
    };
    // Short waves: Z = 2ρω²/κ.
    let mut kappa = c64::new(2.0 * rho * w * w, 0.0) / z;
    for _ in 0..60 {
        let step = kappa * 1e-7;
        let deriv = (d(kappa + step) - d(kappa - step)) / (step * 2.0);
        let delta = d(kappa) / deriv;
        kappa -= delta;
        if delta.norm() < 1e-13 * kappa.norm() {
            break;
        }
    }
    kappa
}

/// Least-squares slope of `ln W` (unwrapped phase) over `[a, b]`: `κ = i · slope`.
fn fitted_wavenumber(x: &[f64], w: &[c64], a: f64, b: f64) -> c64 {
    let mut pts = Vec::new();
    let mut phase_prev: Option<f64> = None;
    let mut unwrap = 0.0;
    for (xi, wi) in x.iter().zip(w) {
        if *xi < a || *xi > b {
            continue;
        }
        let mut ph = wi.arg();
        if let Some(prev) = phase_prev {
            while ph + unwrap - prev > std::f64::consts::PI {
                unwrap -= 2.0 * std::f64::consts::PI;
            }
            while ph + unwrap - prev < -std::f64::consts::PI {
                unwrap += 2.0 * std::f64::consts::PI;
            }
        }
        ph += unwrap;
        phase_prev = Some(ph);
        pts.push((*xi, wi.norm().ln(), ph));
    }
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let slope = |f: fn(&(f64, f64, f64)) -> f64| {
        let my = pts.iter().map(f).sum::<f64>() / n;
        pts.iter().map(|p| (p.0 - mx) * (f(p) - my)).sum::<f64>() / sxx
    };
    let s = c64::new(slope(|p| p.1), slope(|p| p.2));
    c64::new(0.0, 1.0) * s
}

fn check(mesh: MeshParams, tolerance: f64) {
    let params = FeParams { stiffness: Stiffness::Uniform { n_per_m3: 1e8 }, ..FeParams::default() };
    let truth = analytic_root(&params, 1e8, 1000.0);
    // The spec's value of the root, to its four digits.
    assert!((truth - c64::new(1011.2, -132.9)).norm() < 0.5, "analytic root {truth}");
    let r = model(params, mesh).solve(1000.0).unwrap();
    let kappa = fitted_wavenumber(&r.bm_x_m, &r.bm_displacement_m, 8e-3, 20e-3);
    let err = (kappa - truth).norm() / truth.norm();
    assert!(
        err <= tolerance,
        "κ = {kappa} /m against {truth} /m: {:.3} % (allowed {} %)",
        100.0 * err,
        100.0 * tolerance
    );
    // A flipped coupling sign gives a growing or backward wave; a missing ω² factor gives no wave.
    assert!(kappa.re > 0.0 && kappa.im < 0.0);
}

#[test]
fn wavenumber_matches_the_analytic_root_on_10k_dofs() {
    check(MESH_10K, 0.015);
}

#[test]
fn wavenumber_matches_the_analytic_root_on_40k_dofs() {
    check(MESH_40K, 0.01);
}
