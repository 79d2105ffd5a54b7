//! The structured grid of both chambers and the helicotrema gap, and its degrees of freedom.
//!
//! Columns `i = 0..=nx_total` at `x_i` (uniform `dx = L / nx` along the BM, then the gap `g`
//! in elements of about the same length); rows `j = 0..=ny` at `y_j` in each chamber, scala
//! vestibuli (SV) at `+y_j`, scala tympani (ST) at `-y_j`, with heights growing geometrically
//! away from the BM. The BM is the slit `0 < x < L` on `y = 0`: there the two chambers have
//! their own `y = 0` nodes; from `x = L` on they share them (the helicotrema). Round window:
//! every ST node on `x = 0` is fixed at `p = 0` and has no unknown. BM: one displacement
//! unknown per interior node `0 < x_i < L` (`W = 0` at both ends).

use super::params::{FeParams, MeshParams};

/// A chamber of the box.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Chamber {
    /// Scala vestibuli, `y > 0`, driven by the stapes at `x = 0`.
    Vestibuli,
    /// Scala tympani, `y < 0`, closed by the round window (`p = 0`) at `x = 0`.
    Tympani,
}

/// Sentinel for "no unknown here" (a Dirichlet node or a BM end).
pub const NONE: usize = usize::MAX;

/// The grid and its numbering of the complex unknowns: BM displacements first (`0..nb`), then
/// the free pressure nodes.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    /// Node abscissae `x_i`, m, `i = 0..=nx_total`.
    pub x_m: Vec<f64>,
    /// Node ordinates `y_j ≥ 0`, m, `j = 0..=ny` (SV at `+y_j`, ST at `-y_j`).
    pub y_m: Vec<f64>,
    /// Elements along the BM.
    pub nx: usize,
    /// Elements along the whole box (BM and gap).
    pub nx_total: usize,
    /// Elements across each chamber.
    pub ny: usize,
    /// Unknown of SV node `(i, j)` at `sv[i * (ny + 1) + j]`.
    sv: Vec<usize>,
    /// Unknown of ST node `(i, j)` (or [`NONE`] on the round window); shared nodes point at SV's.
    st: Vec<usize>,
    /// Unknown of the BM displacement at column `i` (or [`NONE`] at the ends and in the gap).
    bm: Vec<usize>,
    /// Number of BM unknowns.
    pub bm_unknowns: usize,
    /// Number of pressure unknowns.
    pub pressure_unknowns: usize,
    /// Grid coordinates of every unknown: `(column i, slot s)` with the slots stacked across the
    /// box, ST top to bottom, the BM, then SV (for the nested-dissection ordering).
    pub(crate) coords: Vec<(u32, u32)>,
}

impl Mesh {
    /// Builds the grid; `fe` and `mesh` must be valid.
    pub fn new(fe: &FeParams, mesh: &MeshParams) -> Self {
        let (nx, ny) = (mesh.nx, mesh.ny);
        let dx = fe.length_m / nx as f64;
        let n_gap = ((fe.helicotrema_gap_m / dx).round() as usize).max(1);
        let dx_gap = fe.helicotrema_gap_m / n_gap as f64;
        let nx_total = nx + n_gap;
        let x_m: Vec<f64> = (0..=nx_total)
            .map(|i| if i <= nx { i as f64 * dx } else { fe.length_m + (i - nx) as f64 * dx_gap })
            .collect();
        // Heights h_j = h0 r^j with r^(ny-1) = grading and sum h_j = H.
        let r = if ny > 1 { mesh.grading.powf(1.0 / (ny - 1) as f64) } else { 1.0 };
        let weights: Vec<f64> = (0..ny).map(|j| r.powi(j as i32)).collect();
        let total: f64 = weights.iter().sum();
        let mut y_m = Vec::with_capacity(ny + 1);
        y_m.push(0.0);
        let mut y = 0.0;
        for w in &weights {
            y += fe.chamber_height_m * w / total;
            y_m.push(y);
        }
        y_m[ny] = fe.chamber_height_m;

        let rows = ny + 1;
        let mut sv = vec![NONE; (nx_total + 1) * rows];
        let mut st = vec![NONE; (nx_total + 1) * rows];
        let mut bm = vec![NONE; nx_total + 1];
        let mut coords = Vec::new();
        // BM unknowns first, then pressures column by column (a banded natural order).
        for (i, b) in bm.iter_mut().enumerate().take(nx).skip(1) {
            *b = coords.len();
            coords.push((i as u32, (ny + 1) as u32));
        }
        let bm_unknowns = coords.len();
        for i in 0..=nx_total {
            for j in (0..=ny).rev() {
                let own = i > 0 && (j > 0 || i < nx);
                if own {
                    st[i * rows + j] = coords.len();
                    coords.push((i as u32, (ny - j) as u32));
                }
            }
            for j in 0..=ny {
                sv[i * rows + j] = coords.len();
                coords.push((i as u32, (ny + 2 + j) as u32));
            }
            if i >= nx {
                st[i * rows] = sv[i * rows];
            }
        }
        let pressure_unknowns = coords.len() - bm_unknowns;
        Self { x_m, y_m, nx, nx_total, ny, sv, st, bm, bm_unknowns, pressure_unknowns, coords }
    }

    /// Total number of complex unknowns (BM and pressure).
    pub fn unknowns(&self) -> usize {
        self.bm_unknowns + self.pressure_unknowns
    }

    /// The unknown of pressure node `(i, j)` of `chamber`, or [`NONE`] where `p = 0`.
    pub fn pressure_dof(&self, chamber: Chamber, i: usize, j: usize) -> usize {
        let k = i * (self.ny + 1) + j;
        match chamber {
            Chamber::Vestibuli => self.sv[k],
            Chamber::Tympani => self.st[k],
        }
    }

    /// The BM unknown at column `i`, or [`NONE`] at the fixed ends and in the gap.
    pub fn bm_dof(&self, i: usize) -> usize {
        self.bm[i]
    }

    /// BM element length `dx = L / nx`, m.
    pub fn dx_m(&self) -> f64 {
        self.x_m[1] - self.x_m[0]
    }

    /// Height of the element row next to the BM, m.
    pub fn dy_min_m(&self) -> f64 {
        self.y_m[1]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The memory estimate counts the unknowns the mesh really has, and reserves at least what
    /// the assembly reserves (40 triplets per unknown).
    #[test]
    fn the_memory_estimate_counts_the_real_unknowns() {
        let fe = FeParams::default();
        for (nx, ny, grading) in [(70, 4, 3.0), (500, 40, 1.0), (1200, 25, 8.0)] {
            let mp = MeshParams { nx, ny, grading };
            let m = Mesh::new(&fe, &mp);
            let e = crate::fe::MemoryEstimate::of(&fe, &mp);
            let real = m.unknowns() as f64;
            assert!((e.unknowns as f64 - real).abs() <= 0.01 * real + 2.0 * (ny as f64 + 1.0), "{e:?} vs {real}");
            let triplets = 40 * m.unknowns() * std::mem::size_of::<(usize, usize, [f64; crate::fe::assemble::PARTS])>();
            assert!(e.assembly_bytes as usize >= triplets, "{e:?}");
            assert_eq!(e.total_bytes(2), e.assembly_bytes + 2 * e.factor_bytes);
        }
    }

    #[test]
    fn numbering_covers_every_free_node_once() {
        let fe = FeParams::default();
        let m = Mesh::new(&fe, &MeshParams { nx: 70, ny: 4, grading: 3.0 });
        // Gap of 0.5 mm at dx = 0.5 mm: one element.
        assert_eq!(m.nx_total, 71);
        assert_eq!(m.bm_unknowns, 69);
        let rows = 5;
        // SV: all nodes; ST: all but x = 0, minus the shared y = 0 nodes from x = L on.
        let expected = 72 * rows + 71 * rows - 2;
        assert_eq!(m.pressure_unknowns, expected);
        let mut seen = vec![false; m.unknowns()];
        for i in 0..=m.nx_total {
            for j in 0..=4 {
                for c in [Chamber::Vestibuli, Chamber::Tympani] {
                    let d = m.pressure_dof(c, i, j);
                    if d != NONE {
                        assert!(d >= m.bm_unknowns);
                        seen[d] = true;
                    }
                }
            }
            if m.bm_dof(i) != NONE {
                seen[m.bm_dof(i)] = true;
            }
        }
        assert!(seen.iter().all(|&s| s));
        assert_eq!(m.pressure_dof(Chamber::Tympani, 0, 2), NONE);
        assert_eq!(m.pressure_dof(Chamber::Tympani, 70, 0), m.pressure_dof(Chamber::Vestibuli, 70, 0));
        assert_ne!(m.pressure_dof(Chamber::Tympani, 69, 0), m.pressure_dof(Chamber::Vestibuli, 69, 0));
        // Graded: heights grow by 3 from the BM to the wall and add up to H.
        let h0 = m.y_m[1] - m.y_m[0];
        let h3 = m.y_m[4] - m.y_m[3];
        assert!((h3 / h0 - 3.0).abs() < 1e-9);
        assert!((m.y_m[4] - 1e-3).abs() < 1e-15);
    }
}
