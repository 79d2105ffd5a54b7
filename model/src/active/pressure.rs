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

impl Thomas {
    /// Order of the factored matrix.
    pub fn len(&self) -> usize {
        self.l.len()
    }

    /// True for an empty matrix.
    pub fn is_empty(&self) -> bool {
        self.l.is_empty()
    }

    /// Solves `T x = r` in place and reports whether every `|x_i| < bound` (false for NaN).
    /// The check rides along the back-substitution, off its critical path.
    #[inline(always)]
    pub fn solve_in_place_bounded(&self, r: &mut [f64], bound: f64) -> bool {
        let n = r.len();
        let (l, inv_u, cu) = (&self.l[..n], &self.inv_u[..n], &self.c_over_u[..n]);
        let mut z = r[0];
        for i in 1..n {
            z = (-l[i]).mul_add(z, r[i]);
            r[i] = z;
        }
        let mut x = r[n - 1] * inv_u[n - 1];
        r[n - 1] = x;
        let mut ok = x.abs() < bound;
        for i in (0..n - 1).rev() {
            x = (-cu[i]).mul_add(x, r[i] * inv_u[i]);
            r[i] = x;
            ok &= x.abs() < bound;
        }
        ok
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pressure_matrix_checkpoints() {
        let p = ActiveParams::default();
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
