//! Assembly of the coupled system from closed-form element matrices.
//!
//! Per bilinear rectangle `hx × hy` the fluid matrices are tensor products of the 1-D linear
//! element's `K1(h) = [[1, -1], [-1, 1]] / h` and `M1(h) = (h / 6) [[2, 1], [1, 2]]`:
//! `H_e = K1(hx) ⊗ M1(hy) + M1(hx) ⊗ K1(hy)` (`∫∇N·∇N`) and `Q_e = M1(hx) ⊗ M1(hy) / c²`.
//! The BM traces `R_ij = ∫ N_i^p N_j^W dx` are `M1(dx)` per BM element, `C = R_v - R_t`; the BM
//! matrices are lumped, `K_b = diag(k(x_i) dx)`, `M_b = diag(m dx)`; the stapes load is
//! `q_i = ∫_{x=0, SV} N_i dy`.
//!
//! The system for the unknowns `[W; P]` at angular frequency `ω`, with the fluid rows divided by
//! `ρω²` so that it is complex symmetric:
//!
//! ```text
//! [ K_b (1 + iη) - ω² M_b      Cᵀ                  ] [W]   [  0    ]
//! [ C                          (H - ω² Q) / (ρω²)  ] [P] = [ -Us q ]
//! ```
//!
//! (`ρ a_s q / (ρω²) = -Us q` with `a_s = -ω² Us`.) Entries are kept per part so that the
//! values at any frequency are one pass over the pattern.

use faer::c64;

use super::mesh::{Chamber, Mesh, NONE};
use super::params::FeParams;

/// A sparse matrix as `(row, col, value)` entries.
pub type Entries = Vec<(usize, usize, f64)>;

/// The parts of every stored entry (`kb, mb, c, h, q`): the value at `ω` is
/// `kb (1 + iη) - ω² mb + c + h / (ρω²) - q / ρ`.
pub(crate) const PARTS: usize = 5;
pub(crate) const KB: usize = 0;
pub(crate) const MB: usize = 1;
pub(crate) const C: usize = 2;
pub(crate) const H: usize = 3;
pub(crate) const Q: usize = 4;

/// The assembled matrices on one symmetric compressed-column pattern (both triangles stored).
#[derive(Debug, Clone, PartialEq)]
pub struct System {
    /// Order of the complex system (BM and pressure unknowns).
    pub n: usize,
    /// Column starts, `n + 1`.
    pub col_ptr: Vec<usize>,
    /// Row of every entry, ascending within a column.
    pub row_idx: Vec<usize>,
    /// `[kb, mb, c, h, q]` of every entry (N/m², kg/m², m, 1, s²/m² per unit depth).
    pub(crate) parts: Vec<[f64; PARTS]>,
    /// `q`, the stapes load per pressure unknown (m per unit depth; 0 for BM unknowns).
    pub stapes_load: Vec<f64>,
    /// Position of each diagonal entry in `row_idx`.
    pub diag: Vec<usize>,
    /// `ρ`, kg/m³.
    pub(crate) rho: f64,
    /// `η`.
    pub(crate) eta: f64,
}

/// Dense 2 × 2 matrices of the 1-D linear element.
fn k1(h: f64) -> [[f64; 2]; 2] {
    [[1.0 / h, -1.0 / h], [-1.0 / h, 1.0 / h]]
}

fn m1(h: f64) -> [[f64; 2]; 2] {
    [[h / 3.0, h / 6.0], [h / 6.0, h / 3.0]]
}

struct Builder {
    entries: Vec<(usize, usize, [f64; PARTS])>,
}

impl Builder {
    fn add(&mut self, row: usize, col: usize, part: usize, value: f64) {
        if row == NONE || col == NONE {
            return;
        }
        let mut v = [0.0; PARTS];
        v[part] = value;
        self.entries.push((col, row, v));
    }

    fn finish(mut self, n: usize) -> (Vec<usize>, Vec<usize>, Vec<[f64; PARTS]>) {
        self.entries.sort_unstable_by_key(|&(c, r, _)| (c, r));
        let mut col_ptr = vec![0usize; n + 1];
        let mut row_idx = Vec::with_capacity(self.entries.len() / 3);
        let mut parts: Vec<[f64; PARTS]> = Vec::with_capacity(self.entries.len() / 3);
        let mut last = (NONE, NONE);
        for (c, r, v) in self.entries {
            if (c, r) == last {
                if let Some(p) = parts.last_mut() {
                    for (a, b) in p.iter_mut().zip(v) {
                        *a += b;
                    }
                }
            } else {
                row_idx.push(r);
                parts.push(v);
                col_ptr[c + 1] += 1;
                last = (c, r);
            }
        }
        for c in 0..n {
            col_ptr[c + 1] += col_ptr[c];
        }
        (col_ptr, row_idx, parts)
    }
}

impl System {
    /// Assembles `mesh` with the physics of `fe` (both valid).
    pub fn new(fe: &FeParams, mesh: &Mesh) -> Self {
        let n = mesh.unknowns();
        let mut b = Builder { entries: Vec::with_capacity(40 * n) };
        let inv_c2 = 1.0 / (fe.sound_speed_m_per_s * fe.sound_speed_m_per_s);
        // Fluid elements of both chambers.
        for chamber in [Chamber::Vestibuli, Chamber::Tympani] {
            for i in 0..mesh.nx_total {
                let hx = mesh.x_m[i + 1] - mesh.x_m[i];
                let (kx, mx) = (k1(hx), m1(hx));
                for j in 0..mesh.ny {
                    let hy = mesh.y_m[j + 1] - mesh.y_m[j];
                    let (ky, my) = (k1(hy), m1(hy));
                    let dof = |a: usize, c: usize| mesh.pressure_dof(chamber, i + a, j + c);
                    for (a, c) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                        for (d, e) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                            let (r, col) = (dof(a, c), dof(d, e));
                            b.add(r, col, H, kx[a][d] * my[c][e] + mx[a][d] * ky[c][e]);
                            b.add(r, col, Q, inv_c2 * mx[a][d] * my[c][e]);
                        }
                    }
                }
            }
        }
        // BM: lumped stiffness and mass, consistent traces.
        let dx = mesh.dx_m();
        for i in 1..mesh.nx {
            let w = mesh.bm_dof(i);
            b.add(w, w, KB, fe.stiffness.at(&fe.greenwood, mesh.x_m[i]) * dx);
            b.add(w, w, MB, fe.bm_mass_kg_per_m2 * dx);
        }
        let r = m1(dx);
        for i in 0..mesh.nx {
            for (a, r_a) in r.iter().enumerate() {
                let sv = mesh.pressure_dof(Chamber::Vestibuli, i + a, 0);
                let st = mesh.pressure_dof(Chamber::Tympani, i + a, 0);
                for (c, r_ac) in r_a.iter().enumerate() {
                    let w = mesh.bm_dof(i + c);
                    for (p, sign) in [(sv, 1.0), (st, -1.0)] {
                        b.add(p, w, C, sign * r_ac);
                        b.add(w, p, C, sign * r_ac);
                    }
                }
            }
        }
        let (col_ptr, row_idx, parts) = b.finish(n);
        let diag = (0..n)
            .map(|c| {
                let rows = &row_idx[col_ptr[c]..col_ptr[c + 1]];
                rows.binary_search(&c).map_or(NONE, |k| col_ptr[c] + k)
            })
            .collect();
        let mut stapes_load = vec![0.0; n];
        for j in 0..=mesh.ny {
            let below = if j > 0 { mesh.y_m[j] - mesh.y_m[j - 1] } else { 0.0 };
            let above = if j < mesh.ny { mesh.y_m[j + 1] - mesh.y_m[j] } else { 0.0 };
            stapes_load[mesh.pressure_dof(Chamber::Vestibuli, 0, j)] += 0.5 * (below + above);
        }
        Self { n, col_ptr, row_idx, parts, stapes_load, diag, rho: fe.fluid_density_kg_per_m3, eta: fe.loss_factor }
    }

    /// Number of stored entries (both triangles).
    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }

    /// The scaled complex-symmetric matrix at angular frequency `omega` (rad/s), entry by entry.
    pub fn values_into(&self, omega: f64, out: &mut [c64]) {
        let w2 = omega * omega;
        let (h_scale, q_scale) = (1.0 / (self.rho * w2), -1.0 / self.rho);
        for (o, p) in out.iter_mut().zip(&self.parts) {
            let re = p[KB] - w2 * p[MB] + p[C] + h_scale * p[H] + q_scale * p[Q];
            *o = c64::new(re, self.eta * p[KB]);
        }
    }

    /// The elastic BM stiffness `k(x_i) dx` of BM unknown `i`, N/m per unit depth.
    pub fn bm_stiffness(&self, i: usize) -> f64 {
        self.parts[self.diag[i]][KB]
    }

    /// The same matrix with the BM law `law` in place of `K_b (1 + iη)` on the BM diagonal
    /// (`bm_unknowns` of them): `law.stiffness(i, …) − ω² m_i`.
    pub fn values_law_into(&self, omega: f64, law: &super::transient::BmLaw, bm_unknowns: usize, out: &mut [c64]) {
        self.values_into(omega, out);
        for i in 0..bm_unknowns {
            let k = self.diag[i];
            let p = &self.parts[k];
            out[k] = law.stiffness(i, p[KB], self.eta, omega) - c64::new(omega * omega * p[MB], 0.0);
        }
    }

    /// The right-hand side `[0; -Us q]` for stapes displacement `us_m`.
    pub fn rhs(&self, us_m: f64) -> Vec<c64> {
        self.stapes_load.iter().map(|&q| c64::new(-us_m * q, 0.0)).collect()
    }

    /// The physical fluid stiffness `H` (`∫∇N·∇N`, dimensionless per unit depth) and coupling
    /// `C` (m), as `(row, col, value)` lists; `H` over pressure unknowns, `C` with pressure rows
    /// and BM columns. Used by the condensation to the 1-D model.
    pub fn fluid_parts(&self, bm_unknowns: usize) -> (Entries, Entries) {
        let mut h = Vec::new();
        let mut c = Vec::new();
        for col in 0..self.n {
            for k in self.col_ptr[col]..self.col_ptr[col + 1] {
                let row = self.row_idx[k];
                let p = &self.parts[k];
                if row >= bm_unknowns && col >= bm_unknowns && p[H] != 0.0 {
                    h.push((row - bm_unknowns, col - bm_unknowns, p[H]));
                }
                if row >= bm_unknowns && col < bm_unknowns && p[C] != 0.0 {
                    c.push((row - bm_unknowns, col, p[C]));
                }
            }
        }
        (h, c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::params::MeshParams;

    /// `H` annihilates constants (rows of a Laplacian sum to zero away from the round window)
    /// and `Q` integrates `1/c²` over the box.
    #[test]
    fn element_matrices_are_consistent() {
        let fe = FeParams::default();
        let mesh = Mesh::new(&fe, &MeshParams { nx: 35, ny: 3, grading: 2.0 });
        let s = System::new(&fe, &mesh);
        let nb = mesh.bm_unknowns;
        let mut row_h = vec![0.0; s.n];
        let mut q_total = 0.0;
        for col in 0..s.n {
            for k in s.col_ptr[col]..s.col_ptr[col + 1] {
                row_h[s.row_idx[k]] += s.parts[k][H];
                q_total += s.parts[k][Q];
            }
        }
        // Rows of nodes not next to the round window sum to zero.
        let far = mesh.pressure_dof(Chamber::Vestibuli, 10, 2);
        assert!(row_h[far].abs() < 1e-12);
        let st_far = mesh.pressure_dof(Chamber::Tympani, 10, 2);
        assert!(row_h[st_far].abs() < 1e-12);
        // Q summed over the free nodes: the box area minus the round-window column's share.
        let area = 2.0 * 1e-3 * (0.035 + 0.5e-3);
        let c2 = 1500.0f64 * 1500.0;
        assert!(q_total * c2 < area && q_total * c2 > 0.95 * area, "{}", q_total * c2);
        // Stapes load integrates to H; C columns sum to zero (SV and ST traces cancel) except
        // next to the round window, whose ST node has no unknown.
        let q: f64 = s.stapes_load.iter().sum();
        assert!((q - 1e-3).abs() < 1e-15);
        let mut col_c = vec![0.0; nb];
        for (col, cc) in col_c.iter_mut().enumerate() {
            for k in s.col_ptr[col]..s.col_ptr[col + 1] {
                *cc += s.parts[k][C];
            }
        }
        assert!(col_c[1..].iter().all(|c| c.abs() < 1e-15));
        assert!(col_c[0] > 0.0);
        assert!(s.diag.iter().all(|&d| d != NONE));
    }
}
