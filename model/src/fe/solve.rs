//! The numeric solve: symmetric diagonal equilibration, the real-equivalent symmetric
//! indefinite form, one ordering and symbolic factorisation per pattern and one numeric
//! factorisation per frequency, with a residual check and iterative refinement.
//!
//! A complex-symmetric `A = B + iC` (not Hermitian: faer's complex `LDLᴴ` would be wrong for
//! it) is solved through the real symmetric matrix with 2 × 2 blocks per unknown
//!
//! ```text
//! [ B  C ] [ x ]   [ f ]
//! [ C -B ] [-y ] = [ g ]      for (B + iC)(x + iy) = f + ig,
//! ```
//!
//! factorised as `LDLᵀ` without pivoting (faer's supernodal kernel). The equilibrated residual
//! `‖D(b - A x)‖ / ‖D b‖` is checked in complex arithmetic on the original matrix; if `LDLᵀ`
//! meets a zero pivot or its refined residual stays large, the pivoted intranodal `LBLᵀ` of the
//! same symbolic structure is tried, and a matrix neither can solve is reported as singular.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymbolicCholesky, SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{c64, Conj, Mat, Par, Side};

/// Refined residual the solver aims for.
const TARGET_RESIDUAL: f64 = 1e-13;
/// Refined residual above which a solve counts as failed.
pub const MAX_RESIDUAL: f64 = 1e-8;
/// Largest `‖Â‖∞ ‖x̂‖∞ / ‖b̂‖∞` (a lower bound of the equilibrated condition number) accepted.
pub const MAX_CONDITION: f64 = 1e13;
/// Refinement steps at most.
const REFINEMENTS: usize = 4;

/// The fill-reducing ordering.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Ordering {
    /// Geometric nested dissection of the structured grid (default).
    NestedDissection,
    /// faer's approximate minimum degree.
    Amd,
}

/// Which factorisation produced a solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Factorisation {
    /// `LDLᵀ` without pivoting.
    Ldlt,
    /// Bunch–Kaufman `LBLᵀ`, pivoting inside supernodes.
    Lblt,
}

/// Why a solve failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolveError {
    /// A diagonal entry is zero or not finite, so the system cannot be equilibrated.
    #[error("diagonal entry {index} is {value}: the matrix is singular or not finite")]
    BadDiagonal {
        /// The unknown.
        index: usize,
        /// Its modulus.
        value: f64,
    },
    /// The solution grew so much that the matrix is numerically singular.
    #[error("the matrix is numerically singular: condition number at least {condition:e} (at most {MAX_CONDITION:e})")]
    IllConditioned {
        /// `‖Â‖∞ ‖x̂‖∞ / ‖b̂‖∞`, a lower bound of the condition number.
        condition: f64,
    },
    /// Neither factorisation reached a small residual.
    #[error("the matrix is singular or too ill-conditioned: relative residual {relative_residual:e} after refinement (at most {MAX_RESIDUAL:e})")]
    Singular {
        /// The best equilibrated relative residual reached (may be NaN).
        relative_residual: f64,
    },
    /// faer could not build the symbolic factorisation (memory, index overflow).
    #[error("symbolic factorisation failed: {0}")]
    Symbolic(String),
}

/// The pattern, its ordering and symbolic factorisation: built once, used for every frequency.
#[derive(Debug)]
pub struct Solver {
    n: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    diag: Vec<usize>,
    /// Real-equivalent lower pattern.
    re_col_ptr: Vec<usize>,
    re_row_idx: Vec<usize>,
    /// For every complex entry `k` in the lower triangle, positions in the real values of
    /// `(B, C)` in column `2j` and `(C, -B)` in column `2j + 1` (NONE-free for off-diagonals;
    /// diagonal entries have no `(2j, 2j + 1)` position).
    map: Vec<(usize, [usize; 4])>,
    symbolic: SymbolicCholesky<usize>,
}

/// Counts of one solve.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SolveInfo {
    /// Equilibrated relative residual `‖D(b - A x)‖₂ / ‖D b‖₂`.
    pub relative_residual: f64,
    /// Refinement steps taken.
    pub refinements: usize,
    /// `‖Â‖∞ ‖x̂‖∞ / ‖b̂‖∞` of the equilibrated system: a lower bound of its condition number.
    pub condition_lower_bound: f64,
    /// The factorisation used.
    pub factorisation: Factorisation,
}

/// Per-thread buffers of the numeric phase.
#[derive(Default)]
pub struct Workspace {
    values: Vec<c64>,
    re_values: Vec<f64>,
    l_values: Vec<f64>,
    subdiag: Vec<f64>,
    perm_fwd: Vec<usize>,
    perm_inv: Vec<usize>,
    scale: Vec<f64>,
    buffer: Option<MemBuffer>,
}

impl std::fmt::Debug for Workspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Workspace").field("factor_entries", &self.l_values.len()).finish()
    }
}

const NONE: usize = usize::MAX;

impl Solver {
    /// Orders and factorises symbolically the symmetric pattern (`col_ptr`, `row_idx`, both
    /// triangles). `coords` are the grid positions for nested dissection.
    pub fn new(
        col_ptr: &[usize],
        row_idx: &[usize],
        coords: &[(u32, u32)],
        ordering: Ordering,
    ) -> Result<Self, SolveError> {
        let n = col_ptr.len() - 1;
        let diag = (0..n)
            .map(|c| row_idx[col_ptr[c]..col_ptr[c + 1]].binary_search(&c).map_or(NONE, |k| col_ptr[c] + k))
            .collect::<Vec<_>>();
        let mut re_col_ptr = vec![0usize; 2 * n + 1];
        let mut re_row_idx = Vec::new();
        let mut map = Vec::new();
        for j in 0..n {
            let lower = (col_ptr[j]..col_ptr[j + 1]).filter(|&k| row_idx[k] >= j);
            // Column 2j.
            let start_even = re_row_idx.len();
            for k in lower.clone() {
                let i = row_idx[k];
                re_row_idx.push(2 * i);
                re_row_idx.push(2 * i + 1);
            }
            re_col_ptr[2 * j + 1] = re_row_idx.len();
            // Column 2j + 1.
            let start_odd = re_row_idx.len();
            for k in lower.clone() {
                let i = row_idx[k];
                if i > j {
                    re_row_idx.push(2 * i);
                }
                re_row_idx.push(2 * i + 1);
            }
            re_col_ptr[2 * j + 2] = re_row_idx.len();
            let (mut e, mut o) = (start_even, start_odd);
            for k in lower {
                let i = row_idx[k];
                if i > j {
                    map.push((k, [e, e + 1, o, o + 1]));
                    o += 2;
                } else {
                    map.push((k, [e, e + 1, NONE, o]));
                    o += 1;
                }
                e += 2;
            }
        }
        let pattern = SymbolicSparseColMatRef::new_checked(2 * n, 2 * n, &re_col_ptr, None, &re_row_idx);
        let perm = match ordering {
            Ordering::NestedDissection => {
                let order = super::order::nested_dissection(col_ptr, row_idx, coords);
                let fwd: Vec<usize> = order.iter().flat_map(|&v| [2 * v, 2 * v + 1]).collect();
                let mut inv = vec![0usize; 2 * n];
                for (k, &v) in fwd.iter().enumerate() {
                    inv[v] = k;
                }
                Some((fwd, inv))
            }
            Ordering::Amd => None,
        };
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
            ..Default::default()
        };
        let symbolic = match &perm {
            Some((fwd, inv)) => {
                let p = faer::perm::PermRef::new_checked(fwd, inv, 2 * n);
                factorize_symbolic_cholesky(pattern, Side::Lower, SymmetricOrdering::Custom(p), params)
            }
            None => factorize_symbolic_cholesky(pattern, Side::Lower, SymmetricOrdering::Amd, params),
        }
        .map_err(|e| SolveError::Symbolic(format!("{e:?}")))?;
        Ok(Self {
            n,
            col_ptr: col_ptr.to_vec(),
            row_idx: row_idx.to_vec(),
            diag,
            re_col_ptr,
            re_row_idx,
            map,
            symbolic,
        })
    }

    /// Order of the complex system.
    pub fn order(&self) -> usize {
        self.n
    }

    /// Stored entries of the real-equivalent factor `L` (its memory is 8 bytes each).
    pub fn factor_entries(&self) -> usize {
        self.symbolic.len_val()
    }

    /// Only the numeric phase: equilibrates `values`, forms the real-equivalent matrix and
    /// factorises it by `LDLᵀ` into `ws` (for benchmarks; [`solve`](Self::solve) does this and
    /// more).
    pub fn factorize_ldlt(&self, values: &[c64], ws: &mut Workspace) -> Result<(), SolveError> {
        self.prepare(values, ws)?;
        let n2 = 2 * self.n;
        let a = SparseColMatRef::new(
            SymbolicSparseColMatRef::new_checked(n2, n2, &self.re_col_ptr, None, &self.re_row_idx),
            &ws.re_values,
        );
        ws.l_values.clear();
        ws.l_values.resize(self.symbolic.len_val(), 0.0);
        let req = self.symbolic.factorize_numeric_ldlt_scratch::<f64>(Par::Seq, Default::default());
        if ws.buffer.as_ref().is_none_or(|b| b.len() < req.unaligned_bytes_required()) {
            ws.buffer = Some(MemBuffer::new(req));
        }
        let Some(buffer) = ws.buffer.as_mut() else { return Err(SolveError::Singular { relative_residual: f64::NAN }) };
        self.symbolic
            .factorize_numeric_ldlt(
                &mut ws.l_values,
                a,
                Side::Lower,
                Default::default(),
                Par::Seq,
                MemStack::new(buffer),
                Default::default(),
            )
            .map(|_| ())
            .map_err(|_| SolveError::Singular { relative_residual: f64::NAN })
    }

    /// Equilibration and the real-equivalent values.
    fn prepare(&self, values: &[c64], ws: &mut Workspace) -> Result<(), SolveError> {
        let n = self.n;
        // Equilibration D = |diag A|^(-1/2).
        ws.scale.clear();
        for (index, &d) in self.diag.iter().enumerate() {
            let a = if d == NONE { 0.0 } else { values[d].norm() };
            if !(a.is_finite() && a > 0.0) {
                return Err(SolveError::BadDiagonal { index, value: a });
            }
            ws.scale.push(1.0 / a.sqrt());
        }
        ws.values.clear();
        for j in 0..n {
            let (start, end) = (self.col_ptr[j], self.col_ptr[j + 1]);
            for (&i, &v) in self.row_idx[start..end].iter().zip(&values[start..end]) {
                ws.values.push(v * (ws.scale[i] * ws.scale[j]));
            }
        }
        ws.re_values.clear();
        ws.re_values.resize(self.re_row_idx.len(), 0.0);
        for &(k, [e, e1, o, o1]) in &self.map {
            let v = ws.values[k];
            ws.re_values[e] = v.re;
            ws.re_values[e1] = v.im;
            if o != NONE {
                ws.re_values[o] = v.im;
            }
            ws.re_values[o1] = -v.re;
        }
        Ok(())
    }

    /// Solves `A x = b` for the complex-symmetric `A` given by its entry `values` (on the
    /// pattern, both triangles). Returns `x` and the solve's counts.
    pub fn solve(&self, values: &[c64], b: &[c64], ws: &mut Workspace) -> Result<(Vec<c64>, SolveInfo), SolveError> {
        let n = self.n;
        self.prepare(values, ws)?;
        let rhs: Vec<c64> = b.iter().zip(&ws.scale).map(|(&b, &d)| b * d).collect();
        let rhs_norm = norm2(&rhs);
        if rhs_norm == 0.0 {
            let info = SolveInfo {
                relative_residual: 0.0,
                refinements: 0,
                factorisation: Factorisation::Ldlt,
                condition_lower_bound: 1.0,
            };
            return Ok((vec![c64::new(0.0, 0.0); n], info));
        }
        let mut best: Option<(Vec<c64>, SolveInfo)> = None;
        for kind in [Factorisation::Ldlt, Factorisation::Lblt] {
            if let Some((x, info)) = self.factor_and_solve(kind, &rhs, rhs_norm, ws) {
                let good = info.relative_residual <= MAX_RESIDUAL;
                if best.as_ref().is_none_or(|(_, b)| info.relative_residual < b.relative_residual) {
                    best = Some((x, info));
                }
                if good {
                    break;
                }
            }
        }
        if let Some((y, info)) = &mut best {
            let mut row_sums = vec![0.0; n];
            for j in 0..n {
                for k in self.col_ptr[j]..self.col_ptr[j + 1] {
                    row_sums[self.row_idx[k]] += ws.values[k].norm();
                }
            }
            let a_norm = row_sums.iter().copied().fold(0.0, f64::max);
            let x_norm = y.iter().map(|z| z.norm()).fold(0.0, f64::max);
            let b_norm = rhs.iter().map(|z| z.norm()).fold(0.0, f64::max);
            info.condition_lower_bound = a_norm * x_norm / b_norm;
            if info.condition_lower_bound.is_nan() || info.condition_lower_bound > MAX_CONDITION {
                return Err(SolveError::IllConditioned { condition: info.condition_lower_bound });
            }
        }
        match best {
            Some((y, info)) if info.relative_residual <= MAX_RESIDUAL => {
                let x = y.iter().zip(&ws.scale).map(|(&y, &d)| y * d).collect();
                Ok((x, info))
            }
            Some((_, info)) => Err(SolveError::Singular { relative_residual: info.relative_residual }),
            None => Err(SolveError::Singular { relative_residual: f64::NAN }),
        }
    }

    fn factor_and_solve(
        &self,
        kind: Factorisation,
        rhs: &[c64],
        rhs_norm: f64,
        ws: &mut Workspace,
    ) -> Option<(Vec<c64>, SolveInfo)> {
        let n = self.n;
        let n2 = 2 * n;
        let a = SparseColMatRef::new(
            SymbolicSparseColMatRef::new_checked(n2, n2, &self.re_col_ptr, None, &self.re_row_idx),
            &ws.re_values,
        );
        ws.l_values.clear();
        ws.l_values.resize(self.symbolic.len_val(), 0.0);
        let par = Par::Seq;
        let req = StackReq::any_of(&[
            self.symbolic.factorize_numeric_ldlt_scratch::<f64>(par, Default::default()),
            self.symbolic.factorize_numeric_intranode_lblt_scratch::<f64>(par, Default::default()),
            self.symbolic.solve_in_place_scratch::<f64>(1, par),
        ]);
        if ws.buffer.as_ref().is_none_or(|b| b.len() < req.unaligned_bytes_required()) {
            ws.buffer = Some(MemBuffer::new(req));
        }
        let stack = MemStack::new(ws.buffer.as_mut()?);
        let mut x = Mat::<f64>::zeros(n2, 1);
        let mut y = vec![c64::new(0.0, 0.0); n];
        let mut r = rhs.to_vec();
        let values = &ws.values;
        let residual = |y: &[c64], r: &mut [c64]| {
            r.copy_from_slice(rhs);
            for (j, &yj) in y.iter().enumerate() {
                for k in self.col_ptr[j]..self.col_ptr[j + 1] {
                    r[self.row_idx[k]] -= values[k] * yj;
                }
            }
        };
        let mut info = SolveInfo {
            relative_residual: f64::INFINITY,
            refinements: 0,
            factorisation: kind,
            condition_lower_bound: 0.0,
        };
        macro_rules! refine_with {
            ($f:expr) => {{
                for step in 0..=REFINEMENTS {
                    for i in 0..n {
                        x[(2 * i, 0)] = r[i].re;
                        x[(2 * i + 1, 0)] = r[i].im;
                    }
                    $f.solve_in_place_with_conj(Conj::No, x.as_mut(), par, &mut *stack);
                    for i in 0..n {
                        y[i] += c64::new(x[(2 * i, 0)], -x[(2 * i + 1, 0)]);
                    }
                    residual(&y, &mut r);
                    let rel = norm2(&r) / rhs_norm;
                    if !rel.is_finite() {
                        return None;
                    }
                    info.refinements = step;
                    let improved = rel < 0.5 * info.relative_residual;
                    info.relative_residual = info.relative_residual.min(rel);
                    if rel <= TARGET_RESIDUAL || !improved {
                        break;
                    }
                }
            }};
        }
        match kind {
            Factorisation::Ldlt => {
                let f = self
                    .symbolic
                    .factorize_numeric_ldlt(
                        &mut ws.l_values,
                        a,
                        Side::Lower,
                        Default::default(),
                        par,
                        &mut *stack,
                        Default::default(),
                    )
                    .ok()?;
                refine_with!(f);
            }
            Factorisation::Lblt => {
                ws.subdiag.clear();
                ws.subdiag.resize(n2, 0.0);
                ws.perm_fwd.clear();
                ws.perm_fwd.resize(n2, 0);
                ws.perm_inv.clear();
                ws.perm_inv.resize(n2, 0);
                let f = self.symbolic.factorize_numeric_intranode_lblt(
                    &mut ws.l_values,
                    &mut ws.subdiag,
                    &mut ws.perm_fwd,
                    &mut ws.perm_inv,
                    a,
                    Side::Lower,
                    par,
                    &mut *stack,
                    Default::default(),
                );
                refine_with!(f);
            }
        }
        Some((y, info))
    }
}

fn norm2(v: &[c64]) -> f64 {
    v.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt()
}
