//! The fields: volume conservation through the round window and the helicotrema (which tests
//! the boundary conditions and every coupling sign at once), and the pressure's structure.
//!
//! Per unit depth, with `ξ = ∇p / (ρω²)` the fluid displacement (Euler, `a = -ω² ξ`):
//! - SV: the stapes (in by `Us`) and the BM (into SV by `W`) take `Us H + ∫W dx` of its space;
//!   the fluid leaves through the helicotrema, `V_h = -∫_gap ξ_y dx`, or is compressed,
//!   `∫_SV p / (ρc²) dA`: `Us H + ∫W dx = V_h + C_SV`;
//! - ST: its space grows by `∫W dx` and the round window's outward `V_rw = -∫_RW ξ_x dy`; the
//!   fluid comes through the helicotrema less its compression: `∫W dx + V_rw = V_h - C_ST`.

use corti_model::fe::{FeParams, FeResponse, MeshParams};
use faer::c64;

use super::common::{model, sweep, trapezoid};

const MESH: MeshParams = MeshParams { nx: 1000, ny: 40, grading: 1.0 };

struct Balance {
    stapes: f64,
    sv_residual: c64,
    st_residual: c64,
}

fn balance(r: &FeResponse, p: &FeParams) -> Balance {
    let (rows, ny) = (r.y_m.len(), r.y_m.len() - 1);
    let w2 = (2.0 * std::f64::consts::PI * r.frequency_hz).powi(2);
    let rho = p.fluid_density_kg_per_m3;
    let sv = |i: usize, j: usize| r.pressure_sv_pa[i * rows + j];
    let st = |i: usize, j: usize| r.pressure_st_pa[i * rows + j];
    let integrate_c =
        |x: &[f64], f: &dyn Fn(usize) -> c64| c64::new(trapezoid(x, |i| f(i).re), trapezoid(x, |i| f(i).im));
    // Second-order one-sided derivatives at a wall (uniform spacing h next to it).
    let d1 = |p0: c64, p1: c64, p2: c64, h: f64| (p0 * -3.0 + p1 * 4.0 - p2) / (2.0 * h);
    let bm_volume = integrate_c(&r.bm_x_m, &|i| r.bm_displacement_m[i]);
    let nx = r.bm_x_m.len() - 1;
    let gap_x = &r.x_m[nx..];
    let dy = r.y_m[1];
    // V_h = -∫ ξ_y dx at y = 0 (SV side, ξ_y = ∂p/∂y / ρω²).
    let v_h = -integrate_c(gap_x, &|k| d1(sv(nx + k, 0), sv(nx + k, 1), sv(nx + k, 2), dy)) / (rho * w2);
    // V_rw = -∫ ξ_x dy at x = 0 in ST.
    let dx = r.x_m[1];
    let v_rw = -integrate_c(&r.y_m, &|j| d1(st(0, j), st(1, j), st(2, j), dx)) / (rho * w2);
    let c2 = p.sound_speed_m_per_s.powi(2);
    let area_integral = |pf: &dyn Fn(usize, usize) -> c64| {
        let col = |i: usize| integrate_c(&r.y_m, &|j| pf(i, j));
        integrate_c(&r.x_m, &col)
    };
    let comp_sv = area_integral(&sv) / (rho * c2);
    let comp_st = area_integral(&st) / (rho * c2);
    let stapes = p.stapes_displacement_m * p.chamber_height_m;
    let _ = ny;
    Balance {
        stapes,
        sv_residual: c64::new(stapes, 0.0) + bm_volume - v_h - comp_sv,
        st_residual: bm_volume + v_rw - v_h + comp_st,
    }
}

#[test]
fn fluid_volume_is_conserved_through_round_window_and_helicotrema() {
    let p = FeParams::default();
    let m = model(p.clone(), MESH);
    for r in sweep(&m, &[200.0, 1000.0, 4000.0]) {
        let b = balance(&r, &p);
        assert!(
            b.sv_residual.norm() <= 0.005 * b.stapes,
            "{} Hz: SV volume off by {:.3} %",
            r.frequency_hz,
            100.0 * b.sv_residual.norm() / b.stapes
        );
        assert!(
            b.st_residual.norm() <= 0.005 * b.stapes,
            "{} Hz: ST volume off by {:.3} %",
            r.frequency_hz,
            100.0 * b.st_residual.norm() / b.stapes
        );
        // Round window: no unknown, exactly zero; helicotrema: one pressure for both chambers.
        let rows = r.y_m.len();
        assert!((0..rows).all(|j| r.pressure_st_pa[j] == c64::new(0.0, 0.0)));
        let nx = r.bm_x_m.len() - 1;
        for i in nx..r.x_m.len() {
            assert_eq!(r.pressure_sv_pa[i * rows], r.pressure_st_pa[i * rows]);
        }
    }
}

/// Near the CF place the trans-partition pressure is a near field (antisymmetric across the
/// BM, decaying away from it); the common-mode pressure is nearly uniform across the chamber.
#[test]
fn pressure_has_antisymmetric_lobes_on_a_uniform_common_mode() {
    let m = model(FeParams::default(), MESH);
    let r = m.solve(2000.0).unwrap();
    let rows = r.y_m.len();
    let i = r.x_m.iter().position(|&x| x >= r.peak_place_m).unwrap();
    let sv = |j: usize| r.pressure_sv_pa[i * rows + j];
    let st = |j: usize| r.pressure_st_pa[i * rows + j];
    let anti = |j: usize| (sv(j) - st(j)) * 0.5;
    let common = |j: usize| (sv(j) + st(j)) * 0.5;
    let ny = rows - 1;
    assert!(
        anti(0).norm() > 3.0 * anti(ny).norm(),
        "near field: {} at the BM, {} at the wall",
        anti(0).norm(),
        anti(ny).norm()
    );
    // Common mode: the same across the chamber to 1 %, and larger than the lobes it carries.
    let c0 = common(0);
    assert!((0..rows).all(|j| (common(j) - c0).norm() <= 0.01 * c0.norm()));
    assert!(c0.norm() > anti(0).norm());
    // Basal of the peak the wave is long: the antisymmetric pressure is nearly uniform across
    // the chamber there, so the lobes are a feature of the CF region.
    let base = r.x_m.iter().position(|&x| x >= 2e-3).unwrap();
    let anti_at = |i: usize, j: usize| (r.pressure_sv_pa[i * rows + j] - r.pressure_st_pa[i * rows + j]).norm();
    assert!(anti_at(base, 0) < 1.3 * anti_at(base, ny), "{} {}", anti_at(base, 0), anti_at(base, ny));
    // Velocity is iωW.
    let w = 2.0 * std::f64::consts::PI * 2000.0;
    for (v, d) in r.bm_velocity_m_per_s.iter().zip(&r.bm_displacement_m) {
        assert!((*v - *d * c64::new(0.0, w)).norm() <= 1e-12 * v.norm().max(1e-30));
    }
}
