//! Explicit integrators of the full nonlinear model: classical RK4 (the reference) and forward
//! Euler (a negative control). Each stage evaluates `q' = f(q, a_st)`: the fluid rows
//! `T p = ell · q + s_0(a_st)` are solved for `p` (one Thomas solve), then the segment
//! equations give `q'`. The derivative at the end of a step is kept for the next step's first
//! stage and gives the output pressure.

use faer::traits::pulp::Arch;

use super::micromechanics::STATES;
use super::params::Integrator;
use super::pressure::Thomas;
use super::{remainder, Coefficients, State, DIVERGED_PRESSURE_PA};

type Block = [Vec<f64>; STATES];

pub(crate) struct Explicit {
    thomas: Thomas,
    method: Integrator,
    /// Stage derivatives k1..k4.
    k: [Block; 4],
    /// Stage state.
    tmp: Block,
    /// Pressure of the last evaluation.
    p: Vec<f64>,
    /// `k[0]` holds f(q_n, a_n) of the current state.
    k1_valid: bool,
    arch: Arch,
}

fn block(n: usize) -> Block {
    std::array::from_fn(|_| vec![0.0; n])
}

impl Explicit {
    pub(crate) fn new(thomas: Thomas, n: usize, method: Integrator) -> Self {
        Self {
            thomas,
            method,
            k: std::array::from_fn(|_| block(n)),
            tmp: block(n),
            p: vec![0.0; n],
            k1_valid: false,
            arch: Arch::new(),
        }
    }

    pub(crate) fn invalidate(&mut self) {
        self.k1_valid = false;
    }

    /// One step to the new stapes acceleration `a_next` (m/s²); `source` is `-rho Ast / dx`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn step(
        &mut self,
        st: &mut State,
        coef: &Coefficients,
        boltzmann: bool,
        source: f64,
        a_next: f64,
        h: f64,
        out: [&mut [f64]; 5],
    ) -> bool {
        let Self { thomas, method, k, tmp, p, k1_valid, arch } = self;
        let method = *method;
        arch.dispatch(
            #[inline(always)]
            || {
                let mut ok = true;
                let [k1, k2, k3, k4] = k;
                if !*k1_valid {
                    ok &= deriv(coef, thomas, &st.q, source * st.a_st, boltzmann, k1, p);
                }
                match method {
                    Integrator::ForwardEuler => axpy(&mut st.q, h, k1),
                    _ => {
                        let a_mid = 0.5 * (st.a_st + a_next);
                        combine(tmp, &st.q, 0.5 * h, k1);
                        ok &= deriv(coef, thomas, tmp, source * a_mid, boltzmann, k2, p);
                        combine(tmp, &st.q, 0.5 * h, k2);
                        ok &= deriv(coef, thomas, tmp, source * a_mid, boltzmann, k3, p);
                        combine(tmp, &st.q, h, k3);
                        ok &= deriv(coef, thomas, tmp, source * a_next, boltzmann, k4, p);
                        for s in 0..STATES {
                            let n = st.q[s].len();
                            let (q, d1, d2, d3, d4) =
                                (&mut st.q[s][..n], &k1[s][..n], &k2[s][..n], &k3[s][..n], &k4[s][..n]);
                            for i in 0..n {
                                q[i] += h / 6.0 * (d1[i] + 2.0 * (d2[i] + d3[i]) + d4[i]);
                            }
                        }
                    }
                }
                ok &= deriv(coef, thomas, &st.q, source * a_next, boltzmann, k1, p);
                *k1_valid = true;
                st.p.copy_from_slice(p);
                let [o_xr, o_xb, o_ur, o_v, o_p] = out;
                o_xr.copy_from_slice(&st.q[0]);
                for ((xb, xr), xo) in o_xb.iter_mut().zip(&st.q[0]).zip(&st.q[2]) {
                    *xb = xr + xo;
                }
                o_ur.copy_from_slice(&st.q[1]);
                o_v.copy_from_slice(&st.q[4]);
                o_p.copy_from_slice(p);
                ok
            },
        )
    }
}

/// `tmp = q + c k`.
#[inline(always)]
fn combine(tmp: &mut Block, q: &Block, c: f64, k: &Block) {
    for s in 0..STATES {
        for ((t, x), d) in tmp[s].iter_mut().zip(&q[s]).zip(&k[s]) {
            *t = c.mul_add(*d, *x);
        }
    }
}

/// `q += c k`.
#[inline(always)]
fn axpy(q: &mut Block, c: f64, k: &Block) {
    for s in 0..STATES {
        for (x, d) in q[s].iter_mut().zip(&k[s]) {
            *x = c.mul_add(*d, *x);
        }
    }
}

/// `dq = f(q)` with the pressure `p` of the fluid rows; `source0` is `s_0` (Pa/m²).
#[inline(always)]
fn deriv(
    coef: &Coefficients,
    thomas: &Thomas,
    q: &Block,
    source0: f64,
    boltzmann: bool,
    dq: &mut Block,
    p: &mut [f64],
) -> bool {
    let n = p.len();
    let [xr, ur, xo, uo, v] = q;
    let (xr, ur, xo, uo, v) = (&xr[..n], &ur[..n], &xo[..n], &uo[..n], &v[..n]);
    let ell: [&[f64]; STATES] = std::array::from_fn(|r| &coef.ell[r][..n]);
    for i in 0..n {
        let mut b = ell[0][i] * xr[i];
        b = ell[1][i].mul_add(ur[i], b);
        b = ell[2][i].mul_add(xo[i], b);
        b = ell[3][i].mul_add(uo[i], b);
        b = ell[4][i].mul_add(v[i], b);
        p[i] = b;
    }
    p[0] += source0;
    let ok = thomas.solve_in_place_bounded(p, DIVERGED_PRESSURE_PA);
    let ur_row: [&[f64]; STATES] = std::array::from_fn(|r| &coef.ur_row[r][..n]);
    let [ko, ro, to] = &coef.uo_row;
    let (ko, ro, to) = (&ko[..n], &ro[..n], &to[..n]);
    let [vd, vv, vo, vg] = &coef.v_row;
    let (vd, vv, vo, vg) = (&vd[..n], &vv[..n], &vo[..n], &vg[..n]);
    let inv_m = &coef.inv_m[..n];
    let [d_xr, d_ur, d_xo, d_uo, d_v] = dq;
    let (d_xr, d_ur, d_xo, d_uo, d_v) = (&mut d_xr[..n], &mut d_ur[..n], &mut d_xo[..n], &mut d_uo[..n], &mut d_v[..n]);
    for i in 0..n {
        d_xr[i] = ur[i];
        d_xo[i] = uo[i];
        d_uo[i] = to[i].mul_add(v[i], -(ko[i].mul_add(xo[i], ro[i] * uo[i])));
        let mut a = (-inv_m[i]) * p[i];
        a = ur_row[0][i].mul_add(xr[i], a);
        a = ur_row[1][i].mul_add(ur[i], a);
        a = ur_row[2][i].mul_add(xo[i], a);
        a = ur_row[3][i].mul_add(uo[i], a);
        a = ur_row[4][i].mul_add(v[i], a);
        d_ur[i] = a;
        let mut dv = vd[i] * xr[i];
        dv = vv[i].mul_add(ur[i], dv);
        dv = vo[i].mul_add(uo[i], dv);
        dv = vg[i].mul_add(v[i], dv);
        d_v[i] = dv;
    }
    if boltzmann {
        for i in 0..n {
            d_v[i] += remainder(coef, i, xr[i], ur[i]);
        }
    }
    ok
}
