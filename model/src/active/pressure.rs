//! The fluid: a 1-D Poisson equation for the trans-partition pressure `p = p_SV - p_ST`,
//!
//! ```text
//! d/dx (A dp/dx) = -rho w u_r'                 flow driven by the reticular lamina
//! A dp/dx(0)     = -rho Ast a_st               stapes (Neumann)
//! dp/dx(L)       = -(rho / (A Mh)) p(L)        helicotrema (Robin)
//! ```
//!
//! Eliminating `u_r' = (-p - F)/m - a_o` gives, cell-centred with `beta_i = rho w_i / m_i`,
//!
//! ```text
//! (A/dx²)(p_{i-1} - 2 p_i + p_{i+1}) - beta_i p_i = beta_i F_i + rho w_i a_o,i + s_i
//! ```
//!
//! with the boundary rows closing the stencil (stapes flux `s_0 = -rho Ast a_st / dx` in row 0,
//! the Robin face `-(A/dx) lam / (1 + lam dx / 2) p_{N-1}`, `lam = rho / (A Mh)`, in row N-1).
//! The matrix is constant, symmetric and strictly diagonally dominant, so it is solved by the
//! Thomas recurrence without pivoting, its factors computed once.

use super::lanes::{Lane, Simd};
use super::params::ActiveParams;
use super::segments::Segments;

/// A tridiagonal matrix: `sub[i]` = `T[i][i-1]` (`sub[0]` unused), `diag[i]`, `sup[i]` =
/// `T[i][i+1]` (`sup[N-1]` unused).
#[derive(Debug, Clone, PartialEq)]
pub struct Tridiagonal {
    /// Sub-diagonal, `sub[0]` is unused (0).
    pub sub: Vec<f64>,
    /// Main diagonal.
    pub diag: Vec<f64>,
    /// Super-diagonal, `sup[N-1]` is unused (0).
    pub sup: Vec<f64>,
}

impl Tridiagonal {
    /// The pressure operator of the active model (units 1/m² · m² = Pa → Pa/m² · m²… all rows in
    /// kg/(m³ s²) per pascal): `(A/dx²)` off the diagonal, `-2A/dx² - beta_i` on it, with the
    /// stapes and helicotrema rows.
    pub fn pressure(p: &ActiveParams, seg: &Segments) -> Self {
        let n = seg.len();
        let dx = p.dx_m();
        let c = p.scala_area_m2 / (dx * dx);
        let lam = p.fluid_density_kg_per_m3 / (p.scala_area_m2 * p.helicotrema_mass_kg_per_m4);
        let robin = p.scala_area_m2 / dx * lam / (1.0 + lam * dx / 2.0);
        let mut sub = vec![c; n];
        let mut sup = vec![c; n];
        sub[0] = 0.0;
        sup[n - 1] = 0.0;
        let diag = (0..n)
            .map(|i| {
                let beta = p.fluid_density_kg_per_m3 * seg.width_m[i] / seg.m[i];
                let neighbours = if i == 0 || i == n - 1 { c } else { 2.0 * c };
                let helicotrema = if i == n - 1 { robin } else { 0.0 };
                -neighbours - helicotrema - beta
            })
            .collect();
        Self { sub, diag, sup }
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.diag.len()
    }

    /// True if the matrix has no rows.
    pub fn is_empty(&self) -> bool {
        self.diag.is_empty()
    }

    /// `y = T x`.
    pub fn mul(&self, x: &[f64], y: &mut [f64]) {
        let n = self.len();
        for i in 0..n {
            let mut v = self.diag[i] * x[i];
            if i > 0 {
                v += self.sub[i] * x[i - 1];
            }
            if i + 1 < n {
                v += self.sup[i] * x[i + 1];
            }
            y[i] = v;
        }
    }
}

/// Precomputed Thomas factors of a tridiagonal matrix `T = L U` (no pivoting; valid for the
/// diagonally dominant pressure matrices of this model).
///
/// Forward: `z_0 = r_0`, `z_i = r_i - l_i z_{i-1}`; back: `x_{N-1} = z_{N-1} / u_{N-1}`,
/// `x_i = z_i / u_i - (c_i / u_i) x_{i+1}`. Each recurrence is one fused multiply-add a row.
#[derive(Debug, Clone, PartialEq)]
pub struct Thomas {
    /// `l_i = sub_i / u_{i-1}` (`l_0 = 0`).
    pub(crate) l: Vec<f64>,
    /// `1 / u_i`, the inverse pivots.
    pub(crate) inv_u: Vec<f64>,
    /// `sup_i / u_i`.
    pub(crate) c_over_u: Vec<f64>,
}

impl Thomas {
    /// Factors `t`. Returns `None` if a pivot is zero or not finite.
    pub fn new(t: &Tridiagonal) -> Option<Self> {
        let n = t.len();
        let mut l = vec![0.0; n];
        let mut inv_u = vec![0.0; n];
        let mut c_over_u = vec![0.0; n];
        let mut u_prev = 0.0;
        for i in 0..n {
            let u = if i == 0 {
                t.diag[0]
            } else {
                l[i] = t.sub[i] / u_prev;
                t.diag[i] - l[i] * t.sup[i - 1]
            };
            if !(u.is_finite() && u != 0.0) {
                return None;
            }
            inv_u[i] = 1.0 / u;
            c_over_u[i] = t.sup[i] / u;
            u_prev = u;
        }
        Some(Self { l, inv_u, c_over_u })
    }

    /// Order of the factored matrix.
    pub fn len(&self) -> usize {
        self.l.len()
    }

    /// True for an empty matrix.
    pub fn is_empty(&self) -> bool {
        self.l.is_empty()
    }

    /// Solves `T x = r` in place (`r` becomes `x`).
    #[inline(always)]
    pub fn solve_in_place(&self, r: &mut [f64]) {
        let n = r.len();
        let (l, inv_u, cu) = (&self.l[..n], &self.inv_u[..n], &self.c_over_u[..n]);
        let mut z = r[0];
        for i in 1..n {
            z = (-l[i]).mul_add(z, r[i]);
            r[i] = z;
        }
        let mut x = r[n - 1] * inv_u[n - 1];
        r[n - 1] = x;
        for i in (0..n - 1).rev() {
            x = (-cu[i]).mul_add(x, r[i] * inv_u[i]);
            r[i] = x;
        }
    }
}

// The same Thomas factors, arranged for the fused sweeps of the integrators: both directions,
// in lane groups, with each recurrence as a parallel scan.

/// A first-order recurrence `x_k = a_k + b_k x_{k-1}` over the rows of a group, in the order of
/// a pass, as a `log2(W)`-step parallel scan (Hillis–Steele: step `j` adds
/// `b_k b_{k-1} … b_{k-2^j+1} x_{k-2^j}`) plus one fused multiply-add with the value carried in
/// from the previous group: `x = scan(a) + beta x_prev`. Only that last FMA (and a broadcast)
/// lies on the serial chain, so a group of rows costs one FMA latency.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Scan<S: Simd = Lane> {
    /// Step `j`'s weights: the product of `b` over the `2^j` rows ending at row k where row k
    /// has that many predecessors in the group, else 0.
    steps: S::Steps,
    /// `b_k b_{k-1} … b_first`: the weight of the carried-in value.
    beta: S,
}

impl<S: Simd> Scan<S> {
    /// The scan of coefficients `b` (`W` values in lane order), run base → apex if `down`.
    pub(crate) fn new(b: &[f64], down: bool) -> Self {
        let w = S::W;
        let ord: Vec<usize> = if down { (0..w).collect() } else { (0..w).rev().collect() };
        let mut steps = vec![vec![0.0; w]; S::LOG2_W];
        let mut beta = vec![0.0; w];
        let mut prod = 1.0;
        for (j, &k) in ord.iter().enumerate() {
            prod *= b[k];
            beta[k] = prod;
            for (step, weights) in steps.iter_mut().enumerate().take(S::LOG2_W) {
                let span = 1 << step;
                if j >= span {
                    weights[k] = ord[j + 1 - span..=j].iter().map(|&i| b[i]).product();
                }
            }
        }
        let mut grouped = S::Steps::default();
        for (g, v) in grouped.as_mut().iter_mut().zip(&steps) {
            *g = S::from_f64s(v);
        }
        Self { steps: grouped, beta: S::from_f64s(&beta) }
    }

    /// `x` for inputs `a` and the carried-in `prev`.
    #[inline(always)]
    pub(crate) fn run<const DOWN: bool>(&self, a: &S, prev: f64) -> S {
        let mut x = *a;
        for (j, weights) in self.steps.as_ref().iter().enumerate() {
            x = weights.fma(x.shift::<DOWN>(1 << j), x);
        }
        self.beta.fma(S::splat(prev), x)
    }

    /// The value to carry into the next group.
    #[inline(always)]
    pub(crate) fn last<const DOWN: bool>(x: &S) -> f64 {
        x.edge::<DOWN>()
    }
}

/// The Thomas data one pass direction needs for one group of rows (padding rows are
/// identity rows).
///
/// LU: eliminate base → apex `z_i = r_i - l_i z_{i-1}`, substitute apex → base
/// `p_i = z_i / u_i - (sup_i / u_i) p_{i+1}`. UL: eliminate apex → base
/// `z_i = r_i - l'_i z_{i+1}`, substitute base → apex `p_i = z_i / u'_i - (sub_i / u'_i) p_{i-1}`.
/// A base → apex pass substitutes with UL and eliminates the next step with LU; an apex → base
/// pass substitutes with LU and eliminates with UL. The stapes source of row 0 enters the
/// substitution as `(z_i + s_0 zeta_i) / u_i`, `zeta` being the eliminated unit vector `e_0`.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct DirGroup<S: Simd = Lane> {
    /// The substitution recurrence.
    pub substitute: Scan<S>,
    /// `1 / u_i`.
    pub inv: S,
    /// The eliminated unit source of row 0.
    pub zeta: S,
    /// The next elimination's recurrence.
    pub eliminate: Scan<S>,
}

/// The Thomas data of the base → apex passes and of the apex → base passes.
pub(crate) type Chains<S> = (Vec<DirGroup<S>>, Vec<DirGroup<S>>);

/// The data of the base → apex passes and of the apex → base passes, in groups of `S`, for
/// `t` padded to `padded` rows (a multiple of `S::W`). `None` on a zero pivot.
pub(crate) fn chains<S: Simd>(t: &Tridiagonal, padded: usize) -> Option<Chains<S>> {
    let n = t.len();
    let mut sub = vec![0.0; padded];
    let mut sup = vec![0.0; padded];
    let mut diag = vec![1.0; padded];
    sub[1..n].copy_from_slice(&t.sub[1..n]);
    sup[..n - 1].copy_from_slice(&t.sup[..n - 1]);
    diag[..n].copy_from_slice(&t.diag);
    let good = |u: f64| u.is_finite() && u != 0.0;
    let zeros = || vec![0.0; padded];
    let (mut lu_l, mut lu_c, mut lu_inv, mut lu_zeta) = (zeros(), zeros(), zeros(), zeros());
    let (mut ul_l, mut ul_c, mut ul_inv, mut ul_zeta) = (zeros(), zeros(), zeros(), zeros());
    ul_zeta[0] = 1.0;
    // LU, top-down.
    let (mut u_prev, mut zeta) = (1.0, 1.0);
    for i in 0..padded {
        let l = if i == 0 { 0.0 } else { sub[i] / u_prev };
        let u = diag[i] - if i == 0 { 0.0 } else { l * sup[i - 1] };
        if !good(u) {
            return None;
        }
        zeta *= if i == 0 { 1.0 } else { -l };
        if zeta.abs() < S::TINY {
            zeta = 0.0;
        }
        (lu_l[i], lu_inv[i], lu_c[i], lu_zeta[i]) = (l, 1.0 / u, sup[i] / u, zeta);
        u_prev = u;
    }
    // UL, bottom-up.
    let mut u_next = 1.0;
    for i in (0..padded).rev() {
        let last = i + 1 == padded;
        let l = if last { 0.0 } else { sup[i] / u_next };
        let u = diag[i] - if last { 0.0 } else { l * sub[i + 1] };
        if !good(u) {
            return None;
        }
        (ul_l[i], ul_inv[i], ul_c[i]) = (l, 1.0 / u, sub[i] / u);
        u_next = u;
    }
    let w = S::W;
    let rows = |v: &[f64], g: usize| v[g * w..(g + 1) * w].to_vec();
    let neg = |v: &[f64], g: usize| -> Vec<f64> { rows(v, g).iter().map(|x| -x).collect() };
    let down = (0..padded / w)
        .map(|g| DirGroup {
            substitute: Scan::new(&neg(&ul_c, g), true),
            inv: S::from_f64s(&rows(&ul_inv, g)),
            zeta: S::from_f64s(&rows(&ul_zeta, g)),
            eliminate: Scan::new(&neg(&lu_l, g), true),
        })
        .collect();
    let up = (0..padded / w)
        .map(|g| DirGroup {
            substitute: Scan::new(&neg(&lu_c, g), false),
            inv: S::from_f64s(&rows(&lu_inv, g)),
            zeta: S::from_f64s(&rows(&lu_zeta, g)),
            eliminate: Scan::new(&neg(&ul_l, g), false),
        })
        .collect();
    Some((down, up))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pressure_matrix_checkpoints() {
        // The spec's checkpoints are for Liu & Neely's helicotrema (Mh = 5e6 kg/m⁴).
        let p = ActiveParams::liu_neely_2010();
        let t = Tridiagonal::pressure(&p, &Segments::new(&p));
        assert!((t.sup[0] - 400.0).abs() < 1e-9);
        assert!((t.diag[0] + 483.509).abs() < 5e-3, "{}", t.diag[0]);
        assert!((t.diag[349] + 834.137).abs() < 5e-3, "{}", t.diag[349]);
        assert!((t.diag[699] + 411.585).abs() < 5e-3, "{}", t.diag[699]);
        assert!((p.fluid_density_kg_per_m3 * p.stapes_area_m2 / p.dx_m() - 64.0).abs() < 1e-9);
    }

    #[test]
    fn thomas_solves_against_the_product() {
        let p = ActiveParams::default();
        let t = Tridiagonal::pressure(&p, &Segments::new(&p));
        let f = Thomas::new(&t).unwrap();
        let x: Vec<f64> = (0..t.len()).map(|i| ((i * 37 % 101) as f64 - 50.0) * 1e-3).collect();
        let mut r = vec![0.0; t.len()];
        t.mul(&x, &mut r);
        f.solve_in_place(&mut r);
        let err = x.iter().zip(&r).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(err < 1e-13, "max error {err}");
    }
}
