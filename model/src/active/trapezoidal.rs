//! The fast integrator: trapezoidal rule for the linear part, Adams–Bashforth 2 for the
//! Boltzmann remainder (IMEX "CNAB2").
//!
//! Per segment, with `P = (I - h/2 A)⁻¹`:
//!
//! ```text
//! q_{n+1} = P (I + h/2 A) q_n + h/2 P b (p_n + p_{n+1}) + h P e_V (3/2 n_n - 1/2 n_{n-1})
//! ```
//!
//! Writing `q_{n+1} = y + (h/2) P b p_{n+1}` and substituting into the fluid rows
//! `T p = ell · q + s` gives one constant tridiagonal system
//! `(T - diag(ell · (h/2) P b)) p_{n+1} = ell · y + s_{n+1}`, factored once. A step is two
//! vectorised sweeps over the segments around one Thomas solve.

use faer::linalg::solvers::DenseSolveCore;
use faer::prelude::*;
use faer::traits::pulp::Arch;

use super::micromechanics::{Local, STATES, U_R, V};
use super::pressure::{Thomas, Tridiagonal};
use super::{remainder, Coefficients, ModelError, State, DIVERGED_PRESSURE_PA};

pub(crate) struct Trapezoidal {
    /// `P (I + h/2 A)`, row-major: `m[r][c][i]`.
    m: [[Vec<f64>; STATES]; STATES],
    /// `(h/2) P b`.
    pb: [Vec<f64>; STATES],
    /// `h P e_V`.
    pc: [Vec<f64>; STATES],
    /// Fluid row `ell`.
    ell: [Vec<f64>; STATES],
    /// Factors of `T - diag(ell · pb)`.
    thomas: Thomas,
    /// Right-hand side, then pressure, scratch (N).
    rhs: Vec<f64>,
    arch: Arch,
}

impl Trapezoidal {
    pub(crate) fn new(locals: &[Local], t: &Tridiagonal, h: f64) -> Result<Self, ModelError> {
        let n = locals.len();
        let zeros = || std::array::from_fn::<Vec<f64>, STATES, _>(|_| vec![0.0; n]);
        let mut m: [[Vec<f64>; STATES]; STATES] = std::array::from_fn(|_| zeros());
        let (mut pb, mut pc, mut ell) = (zeros(), zeros(), zeros());
        let mut modified = t.clone();
        for (i, l) in locals.iter().enumerate() {
            let lhs = Mat::<f64>::from_fn(STATES, STATES, |r, c| f64::from(u8::from(r == c)) - 0.5 * h * l.a[r][c]);
            let rhs = Mat::<f64>::from_fn(STATES, STATES, |r, c| f64::from(u8::from(r == c)) + 0.5 * h * l.a[r][c]);
            let p_inv = lhs.partial_piv_lu().inverse();
            if !p_inv.col_iter().all(|c| c.iter().all(|x| x.is_finite())) {
                return Err(ModelError::SingularUpdate { segment: i, dt_s: h });
            }
            let update = &p_inv * &rhs;
            let mut ell_pb = 0.0;
            for r in 0..STATES {
                for c in 0..STATES {
                    m[r][c][i] = update[(r, c)];
                }
                pb[r][i] = 0.5 * h * p_inv[(r, U_R)] * l.b[U_R];
                pc[r][i] = h * p_inv[(r, V)];
                ell[r][i] = l.ell[r];
                ell_pb += l.ell[r] * pb[r][i];
            }
            modified.diag[i] -= ell_pb;
        }
        let thomas = Thomas::new(&modified).ok_or(ModelError::SingularPressure)?;
        Ok(Self { m, pb, pc, ell, thomas, rhs: vec![0.0; n], arch: Arch::new() })
    }

    /// One step; `source0` is the stapes term `s_0` of fluid row 0 at the new time (Pa/m²).
    /// Returns false if the new pressure is not finite or beyond [`DIVERGED_PRESSURE_PA`].
    pub(crate) fn step(
        &mut self,
        st: &mut State,
        coef: &Coefficients,
        boltzmann: bool,
        source0: f64,
        out: [&mut [f64]; 5],
    ) -> bool {
        let first = st.steps == 0;
        let Self { m, pb, pc, ell, thomas, rhs, arch } = self;
        arch.dispatch(
            #[inline(always)]
            || {
                explicit_sweep(m, pb, pc, ell, st, boltzmann, first, rhs);
                rhs[0] += source0;
                let ok = thomas.solve_in_place_bounded(rhs, DIVERGED_PRESSURE_PA);
                implicit_sweep(pb, rhs, st, coef, boltzmann, out);
                ok
            },
        )
    }
}

/// `y = P(I + h/2 A) q_n + (h/2) P b p_n + h P e_V n*` into the state, and `rhs = ell · y`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn explicit_sweep(
    m: &[[Vec<f64>; STATES]; STATES],
    pb: &[Vec<f64>; STATES],
    pc: &[Vec<f64>; STATES],
    ell: &[Vec<f64>; STATES],
    st: &mut State,
    boltzmann: bool,
    first: bool,
    rhs: &mut [f64],
) {
    let n = rhs.len();
    let m: [[&[f64]; STATES]; STATES] = std::array::from_fn(|r| std::array::from_fn(|c| &m[r][c][..n]));
    let pb: [&[f64]; STATES] = std::array::from_fn(|r| &pb[r][..n]);
    let pc: [&[f64]; STATES] = std::array::from_fn(|r| &pc[r][..n]);
    let ell: [&[f64]; STATES] = std::array::from_fn(|r| &ell[r][..n]);
    let State { q, p, nl, nl_prev, .. } = st;
    let [q0, q1, q2, q3, q4] = q;
    let (q0, q1, q2, q3, q4) = (&mut q0[..n], &mut q1[..n], &mut q2[..n], &mut q3[..n], &mut q4[..n]);
    let (p, nl, nl_prev) = (&p[..n], &nl[..n], &nl_prev[..n]);
    let (w_now, w_prev) = if !boltzmann {
        (0.0, 0.0)
    } else if first {
        (1.0, 0.0)
    } else {
        (1.5, -0.5)
    };
    for i in 0..n {
        let x = [q0[i], q1[i], q2[i], q3[i], q4[i]];
        let nstar = w_now * nl[i] + w_prev * nl_prev[i];
        let mut y = [0.0; STATES];
        for r in 0..STATES {
            let mut acc = pb[r][i].mul_add(p[i], pc[r][i] * nstar);
            for c in 0..STATES {
                acc = m[r][c][i].mul_add(x[c], acc);
            }
            y[r] = acc;
        }
        let mut b = 0.0;
        for r in 0..STATES {
            b = ell[r][i].mul_add(y[r], b);
        }
        rhs[i] = b;
        q0[i] = y[0];
        q1[i] = y[1];
        q2[i] = y[2];
        q3[i] = y[3];
        q4[i] = y[4];
    }
}

/// `q_{n+1} = y + (h/2) P b p_{n+1}`, the new remainder, and the output row.
#[inline(always)]
fn implicit_sweep(
    pb: &[Vec<f64>; STATES],
    p_new: &[f64],
    st: &mut State,
    coef: &Coefficients,
    boltzmann: bool,
    out: [&mut [f64]; 5],
) {
    let n = p_new.len();
    let pb: [&[f64]; STATES] = std::array::from_fn(|r| &pb[r][..n]);
    let State { q, p, nl, nl_prev, .. } = st;
    let [q0, q1, q2, q3, q4] = q;
    let (q0, q1, q2, q3, q4) = (&mut q0[..n], &mut q1[..n], &mut q2[..n], &mut q3[..n], &mut q4[..n]);
    let (p, nl, nl_prev) = (&mut p[..n], &mut nl[..n], &mut nl_prev[..n]);
    let [o_xr, o_xb, o_ur, o_v, o_p] = out;
    let (o_xr, o_xb, o_ur, o_v, o_p) = (&mut o_xr[..n], &mut o_xb[..n], &mut o_ur[..n], &mut o_v[..n], &mut o_p[..n]);
    for i in 0..n {
        let pn = p_new[i];
        let xr = pb[0][i].mul_add(pn, q0[i]);
        let ur = pb[1][i].mul_add(pn, q1[i]);
        let xo = pb[2][i].mul_add(pn, q2[i]);
        let uo = pb[3][i].mul_add(pn, q3[i]);
        let v = pb[4][i].mul_add(pn, q4[i]);
        q0[i] = xr;
        q1[i] = ur;
        q2[i] = xo;
        q3[i] = uo;
        q4[i] = v;
        p[i] = pn;
        o_xr[i] = xr;
        o_xb[i] = xr + xo;
        o_ur[i] = ur;
        o_v[i] = v;
        o_p[i] = pn;
    }
    if boltzmann {
        for i in 0..n {
            nl_prev[i] = nl[i];
            nl[i] = remainder(coef, i, q0[i], q1[i]);
        }
    }
}
