//! Mesh convergence, residual and linearity, and the sparse solve against a dense one.

use corti_model::fe::{FeParams, MeshParams};
use faer::prelude::*;
use faer::{c64, Mat};

use super::common::{model, sweep, MESH_40K};

const FIVE: [f64; 5] = [200.0, 500.0, 1000.0, 2000.0, 5000.0];

#[test]
fn halving_the_element_size_moves_peaks_by_at_most_50_um() {
    let coarse = sweep(&model(FeParams::default(), MESH_40K), &FIVE);
    let fine_mesh = MeshParams { nx: 2 * MESH_40K.nx, ny: 2 * MESH_40K.ny, grading: 1.0 };
    let fine = sweep(&model(FeParams::default(), fine_mesh), &FIVE);
    for (c, f) in coarse.iter().zip(&fine) {
        let shift = (c.peak_place_m - f.peak_place_m).abs();
        let amp = (c.peak_displacement_m / f.peak_displacement_m - 1.0).abs();
        assert!(shift <= 0.05e-3, "{} Hz: peak moved {:.1} µm", c.frequency_hz, shift * 1e6);
        assert!(amp <= 0.01, "{} Hz: |W|max changed {:.2} %", c.frequency_hz, amp * 100.0);
        assert!(f.solve.relative_residual <= 1e-9 && c.solve.relative_residual <= 1e-9);
    }
}

#[test]
fn graded_mesh_agrees_with_the_uniform_one() {
    let uniform = sweep(&model(FeParams::default(), MESH_40K), &[1000.0]);
    let graded = sweep(&model(FeParams::default(), MeshParams { nx: 500, ny: 20, grading: 4.0 }), &[1000.0]);
    let shift = (uniform[0].peak_place_m - graded[0].peak_place_m).abs();
    assert!(shift <= 0.05e-3, "graded mesh moved the peak {:.1} µm", shift * 1e6);
    assert!((uniform[0].peak_displacement_m / graded[0].peak_displacement_m - 1.0).abs() <= 0.01);
}

#[test]
fn doubling_the_stapes_displacement_doubles_the_response() {
    let one = model(FeParams::default(), MESH_40K).solve(1000.0).unwrap();
    let two = model(FeParams { stapes_displacement_m: 2e-9, ..FeParams::default() }, MESH_40K).solve(1000.0).unwrap();
    let scale = one.bm_displacement_m.iter().map(|z| z.norm()).fold(0.0, f64::max);
    for (a, b) in one.bm_displacement_m.iter().zip(&two.bm_displacement_m) {
        assert!((*b - *a * 2.0).norm() <= 1e-9 * 2.0 * scale);
    }
    assert!((two.w_max_over_us / one.w_max_over_us - 1.0).abs() < 1e-9);
}

/// The real-equivalent LDLᵀ against faer's dense complex LU of the same (unscaled) matrix.
#[test]
fn sparse_solve_equals_a_dense_lu() {
    let m = model(FeParams::default(), MeshParams { nx: 80, ny: 3, grading: 2.0 });
    let f = 2000.0;
    let s = m.system();
    let mut values = vec![c64::new(0.0, 0.0); s.nnz()];
    s.values_into(2.0 * std::f64::consts::PI * f, &mut values);
    let n = s.n;
    let mut a = Mat::<c64>::zeros(n, n);
    for j in 0..n {
        for k in s.col_ptr[j]..s.col_ptr[j + 1] {
            a[(s.row_idx[k], j)] = values[k];
        }
    }
    let b = s.rhs(m.params().stapes_displacement_m);
    let rhs = Mat::<c64>::from_fn(n, 1, |i, _| b[i]);
    let dense = a.partial_piv_lu().solve(&rhs);
    let r = m.solve(f).unwrap();
    let mesh = m.mesh();
    let scale = (0..n).map(|i| dense[(i, 0)].norm()).fold(0.0, f64::max);
    for i in 1..mesh.nx {
        let d = dense[(mesh.bm_dof(i), 0)];
        assert!((r.bm_displacement_m[i] - d).norm() <= 1e-10 * scale, "W at node {i}");
    }
}
