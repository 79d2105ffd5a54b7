//! Shared meshes and helpers.

use corti_model::fe::{FeModel, FeParams, FeResponse, MeshParams, Ordering};

/// About 10k pressure unknowns.
pub const MESH_10K: MeshParams = MeshParams { nx: 250, ny: 20, grading: 1.0 };
/// About 40k pressure unknowns.
pub const MESH_40K: MeshParams = MeshParams { nx: 500, ny: 40, grading: 1.0 };

pub fn model(params: FeParams, mesh: MeshParams) -> FeModel {
    FeModel::new(params, mesh, Ordering::NestedDissection).expect("valid model")
}

pub fn sweep(model: &FeModel, freqs: &[f64]) -> Vec<FeResponse> {
    model.sweep(freqs, 2).into_iter().map(|r| r.expect("solves")).collect()
}

/// Trapezoid rule of `f(x_i)` on the nodes `x`.
pub fn trapezoid(x: &[f64], f: impl Fn(usize) -> f64) -> f64 {
    (1..x.len()).map(|i| 0.5 * (f(i - 1) + f(i)) * (x[i] - x[i - 1])).sum()
}
