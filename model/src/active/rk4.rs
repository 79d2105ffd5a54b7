//! Explicit integrators of the full nonlinear model: classical RK4 (the reference) and forward
//! Euler (a negative control). Each stage evaluates `q' = f(q, a_st)`: the fluid rows
//! `T p = ell · q + s_0(a_st)` are solved for `p` (one Thomas solve), then the segment
//! equations give `q'`. The derivative at the end of a step is kept for the next step's first
//! stage and gives the output pressure.

use faer::traits::pulp::Arch;

use super::lanes::{self, array, fma, Lane, SegmentGroup, StateGroup, W};
use super::micromechanics::STATES;
use super::params::Integrator;
use super::pressure::Thomas;
use super::{State, DIVERGED_PRESSURE_PA};

/// Segment states (or their derivatives) in lane groups.
type Block = Vec<[Lane; STATES]>;

pub(crate) struct Explicit {
    thomas: Thomas,
    method: Integrator,
    /// Stage derivatives k1..k4.
    k: [Block; 4],
    /// Stage state.
    tmp: Block,
    /// Pressure of the last evaluation (lane groups).
    p: Vec<Lane>,
    /// `k[0]` holds f(q_n, a_n) of the current state.
    k1_valid: bool,
    arch: Arch,
}

impl Explicit {
    pub(crate) fn new(thomas: Thomas, n: usize, method: Integrator) -> Self {
        let g = lanes::groups(n);
        let block = || vec![[[0.0; W]; STATES]; g];
        Self {
            thomas,
            method,
            k: [block(), block(), block(), block()],
            tmp: block(),
            p: vec![[0.0; W]; g],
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
        coef: &[SegmentGroup],
        boltzmann: bool,
        source: f64,
        a_next: f64,
        h: f64,
        out: [&mut [f64]; 5],
    ) -> bool {
        let Self { thomas, method, k, tmp, p, k1_valid, arch } = self;
        let method = *method;
        let a_now = st.a_st;
        let groups = &mut st.groups;
        arch.dispatch(
            #[inline(always)]
            || {
                let mut ok = true;
                let [k1, k2, k3, k4] = k;
                if !*k1_valid {
                    load_state(tmp, groups);
                    ok &= deriv(coef, thomas, tmp, source * a_now, boltzmann, k1, p);
                }
                match method {
                    Integrator::ForwardEuler => {
                        for (s, d) in groups.iter_mut().zip(k1.iter()) {
                            for (q, dq) in s.q.iter_mut().zip(d) {
                                *q = fma(&[h; W], dq, q);
                            }
                        }
                    }
                    _ => {
                        let a_mid = 0.5 * (a_now + a_next);
                        combine(tmp, groups, 0.5 * h, k1);
                        ok &= deriv(coef, thomas, tmp, source * a_mid, boltzmann, k2, p);
                        combine(tmp, groups, 0.5 * h, k2);
                        ok &= deriv(coef, thomas, tmp, source * a_mid, boltzmann, k3, p);
                        combine(tmp, groups, h, k3);
                        ok &= deriv(coef, thomas, tmp, source * a_next, boltzmann, k4, p);
                        for ((s, ((d1, d2), d3)), d4) in
                            groups.iter_mut().zip(k1.iter().zip(k2.iter()).zip(k3.iter())).zip(k4.iter())
                        {
                            for r in 0..STATES {
                                s.q[r] = array!(W, |l| (h / 6.0)
                                    .mul_add(d1[r][l] + 2.0 * (d2[r][l] + d3[r][l]) + d4[r][l], s.q[r][l]));
                            }
                        }
                    }
                }
                load_state(tmp, groups);
                ok &= deriv(coef, thomas, tmp, source * a_next, boltzmann, k1, p);
                *k1_valid = true;
                let [o_xr, o_xb, o_ur, o_v, o_p] = out;
                let rows = o_xr
                    .chunks_exact_mut(W)
                    .zip(o_xb.chunks_exact_mut(W))
                    .zip(o_ur.chunks_exact_mut(W))
                    .zip(o_v.chunks_exact_mut(W))
                    .zip(o_p.chunks_exact_mut(W));
                for ((s, pg), ((((a, b), c), d), e)) in groups.iter_mut().zip(p.iter()).zip(rows) {
                    s.p = *pg;
                    a.copy_from_slice(&s.q[0]);
                    b.copy_from_slice(&array!(W, |l| s.q[0][l] + s.q[2][l]));
                    c.copy_from_slice(&s.q[1]);
                    d.copy_from_slice(&s.q[4]);
                    e.copy_from_slice(pg);
                }
                ok
            },
        )
    }
}

/// `tmp = q`.
#[inline(always)]
fn load_state(tmp: &mut Block, groups: &[StateGroup]) {
    for (t, s) in tmp.iter_mut().zip(groups) {
        *t = s.q;
    }
}

/// `tmp = q + c k`.
#[inline(always)]
fn combine(tmp: &mut Block, groups: &[StateGroup], c: f64, k: &Block) {
    for ((t, s), d) in tmp.iter_mut().zip(groups).zip(k) {
        for r in 0..STATES {
            t[r] = fma(&[c; W], &d[r], &s.q[r]);
        }
    }
}

/// `dq = f(q)` with the pressure `p` of the fluid rows; `source0` is `s_0` (Pa/m²).
#[inline(always)]
fn deriv(
    coef: &[SegmentGroup],
    thomas: &Thomas,
    q: &Block,
    source0: f64,
    boltzmann: bool,
    dq: &mut Block,
    p: &mut [Lane],
) -> bool {
    for ((c, x), pg) in coef.iter().zip(q).zip(p.iter_mut()) {
        let mut b = [0.0; W];
        for (ell, xs) in c.ell.iter().zip(x) {
            b = fma(ell, xs, &b);
        }
        *pg = b;
    }
    let n = thomas.len();
    let flat = p.as_flattened_mut();
    flat[0] += source0;
    let ok = thomas.solve_in_place_bounded(&mut flat[..n], DIVERGED_PRESSURE_PA);
    for (((c, x), pg), d) in coef.iter().zip(q).zip(p.iter()).zip(dq.iter_mut()) {
        let [xr, ur, xo, uo, v] = x;
        let d_uo: Lane =
            array!(W, |l| c.uo_row[2][l].mul_add(v[l], -(c.uo_row[0][l].mul_add(xo[l], c.uo_row[1][l] * uo[l]))));
        let mut d_ur: Lane = array!(W, |l| -c.inv_m[l] * pg[l]);
        for (row, xs) in c.ur_row.iter().zip(x) {
            d_ur = fma(row, xs, &d_ur);
        }
        let mut d_v: Lane = array!(W, |l| c.v_row[0][l] * xr[l]);
        d_v = fma(&c.v_row[1], ur, &d_v);
        d_v = fma(&c.v_row[2], uo, &d_v);
        d_v = fma(&c.v_row[3], v, &d_v);
        if boltzmann {
            let nl = c.met.remainder(xr, ur);
            d_v = array!(W, |l| d_v[l] + nl[l]);
        }
        *d = [*ur, d_ur, *uo, d_uo, d_v];
    }
    ok
}
