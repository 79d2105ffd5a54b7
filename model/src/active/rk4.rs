//! Explicit integrators of the full nonlinear model: classical RK4 (the reference) and forward
//! Euler (a negative control). Each stage evaluates `q' = f(q, p)` with the pressure of the
//! fluid rows `T p = ell · q + s_0(a_st)`.
//!
//! Like the trapezoidal kernel, every solve is split into its two Thomas recurrences and fused
//! into sweeps over the segments that alternate direction: a sweep substitutes one stage's
//! pressure, evaluates that stage's derivative, forms the next stage's state and eliminates
//! its fluid rows. RK4 takes five sweeps a step (the first needs no substitution, the pressure
//! at the step's start being known; the fifth only substitutes the new pressure), i.e. four
//! pressure solves. The elimination of each group runs one group behind its derivative, so the
//! derivative's latency (the Boltzmann remainder) overlaps with the next group's work.

use faer::traits::pulp::Arch;

use super::frames::Sample;
use super::lanes::{self, array, fma, put, Lane, SegmentGroup, StateGroup, W};
use super::micromechanics::{STATES, U_O, U_R, V, XI_O, XI_R};
use super::params::{Integrator, StapesLoad};
use super::pressure::{chains, DirGroup, Scan, Tridiagonal};
use super::{ModelError, State, DIVERGED_PRESSURE_PA};

/// Per group: the current stage's state, the weighted sum of the stage derivatives, the
/// stage pressure and the pending (eliminated) fluid row.
#[derive(Debug, Clone, Copy, Default)]
struct StageGroup {
    tmp: [Lane; STATES],
    acc: [Lane; STATES],
    z: Lane,
}

/// What a sweep does.
mod stage {
    /// RK4 stage 1: derivative at the state and its known pressure; no substitution.
    pub const FIRST: u8 = 0;
    /// RK4 stages 2 and 3.
    pub const MIDDLE: u8 = 1;
    /// RK4 stage 4 and the new state.
    pub const LAST: u8 = 2;
    /// Only the new pressure (substitution), stored and written out with the new state.
    pub const PRESSURE: u8 = 3;
    /// Forward Euler: derivative at the state, new state.
    pub const EULER: u8 = 4;
}

pub(crate) struct Explicit {
    coef: Vec<SegmentGroup>,
    /// Thomas data of the base → apex and apex → base sweeps for the pressure matrix `T`.
    down: Vec<DirGroup>,
    up: Vec<DirGroup>,
    stages: Vec<StageGroup>,
    method: Integrator,
    arch: Arch,
}

impl Explicit {
    pub(crate) fn new(coef: Vec<SegmentGroup>, t: &Tridiagonal, method: Integrator) -> Result<Self, ModelError> {
        let n = t.len();
        let (down, up) = chains(t, lanes::padded(n)).ok_or(ModelError::SingularPressure)?;
        Ok(Self { stages: vec![StageGroup::default(); lanes::groups(n)], coef, down, up, method, arch: Arch::new() })
    }

    /// One step to the input at the new time (`drive`). With a rigid stapes its acceleration
    /// is interpolated linearly over the step; with the middle-ear load (`stapes`) the stapes
    /// velocity is one more state (and with the two-port's stiffness its displacement too),
    /// `m v' = f v_in - r v - k x - Ast p(0)`, `x' = v`, integrated by the same
    /// method, and each stage's `p(0)` (from the loaded matrix, whose row 0 holds the `p(0)`
    /// part of the stapes acceleration) gives that stage's stapes acceleration. The state's
    /// pressure must belong to its state and its stapes acceleration (true at rest and after
    /// every step).
    pub(crate) fn step<T: Sample>(
        &mut self,
        st: &mut State,
        boltzmann: bool,
        drive: &Drive,
        stapes: Option<&StapesLoad>,
        out: [&mut [T]; 5],
    ) -> bool {
        let Self { coef, down, up, stages, method, arch } = self;
        let Drive { source, viscous, a_next, v_prev, v_next, h } = *drive;
        let k = Kernel { coef, down, up, h, flow: st.helicotrema_u };
        let method = *method;
        let (groups, a_st) = (&mut st.groups, st.a_st);
        let p0 = groups[0].p[0];
        let (w, x) = (st.stapes_v, st.stapes_x);
        // The stapes: (m, r, k, f, Ast); `deriv` is v', `src` the part of s_0 = source · a
        // without p(0).
        let v_mid = 0.5 * (v_prev + v_next);
        let (m, r, stiff, f, ast) = stapes.map_or((1.0, 0.0, 0.0, 0.0, 0.0), |s| {
            (s.mass_kg, s.resistance_n_s_per_m, s.stiffness_n_per_m, s.drive_n_s_per_m, s.area_m2)
        });
        let deriv = |vin: f64, w: f64, x: f64, p0: f64| (f * vin - r * w - stiff * x - ast * p0) / m;
        let src = |vin: f64, w: f64, x: f64| (source * (f * vin - r * w - stiff * x) / m) + viscous * w;
        let (mut w_new, mut x_new) = (w, x);
        let (ok, p_new) = arch.dispatch(
            #[inline(always)]
            || {
                if stapes.is_none() {
                    let s_mid = (source * 0.5).mul_add(a_st + a_next, viscous * v_mid);
                    let s_next = source.mul_add(a_next, viscous * v_next);
                    let rigid = |sweep: usize, _: f64| if sweep < 3 { s_mid } else { s_next };
                    return match (method, boltzmann) {
                        (Integrator::ForwardEuler, true) => k.euler::<T, true>(groups, stages, out, |_, _| s_next),
                        (Integrator::ForwardEuler, false) => k.euler::<T, false>(groups, stages, out, |_, _| s_next),
                        (_, true) => k.rk4::<T, true>(groups, stages, out, rigid),
                        (_, false) => k.rk4::<T, false>(groups, stages, out, rigid),
                    };
                }
                if method == Integrator::ForwardEuler {
                    w_new = h.mul_add(deriv(v_prev, w, x, p0), w);
                    x_new = h.mul_add(w, x);
                    let s_next = src(v_next, w_new, x_new);
                    return match boltzmann {
                        true => k.euler::<T, true>(groups, stages, out, |_, _| s_next),
                        false => k.euler::<T, false>(groups, stages, out, |_, _| s_next),
                    };
                }
                // RK4 stages of the stapes velocity and displacement, fed by each sweep's p(0).
                let k1 = deriv(v_prev, w, x, p0);
                let (mut w_stage, mut acc) = ((0.5 * h).mul_add(k1, w), k1);
                let (mut x_stage, mut acc_x) = ((0.5 * h).mul_add(w, x), w);
                let mut loaded = |sweep: usize, p0_stage: f64| -> f64 {
                    match sweep {
                        1 => src(v_mid, w_stage, x_stage),
                        2 => {
                            let k2 = deriv(v_mid, w_stage, x_stage, p0_stage);
                            acc += 2.0 * k2;
                            acc_x += 2.0 * w_stage;
                            x_stage = (0.5 * h).mul_add(w_stage, x);
                            w_stage = (0.5 * h).mul_add(k2, w);
                            src(v_mid, w_stage, x_stage)
                        }
                        3 => {
                            let k3 = deriv(v_mid, w_stage, x_stage, p0_stage);
                            acc += 2.0 * k3;
                            acc_x += 2.0 * w_stage;
                            x_stage = h.mul_add(w_stage, x);
                            w_stage = h.mul_add(k3, w);
                            src(v_next, w_stage, x_stage)
                        }
                        _ => {
                            let k4 = deriv(v_next, w_stage, x_stage, p0_stage);
                            w_new = (h / 6.0).mul_add(acc + k4, w);
                            x_new = (h / 6.0).mul_add(acc_x + w_stage, x);
                            src(v_next, w_new, x_new)
                        }
                    }
                };
                match boltzmann {
                    true => k.rk4::<T, true>(groups, stages, out, &mut loaded),
                    false => k.rk4::<T, false>(groups, stages, out, &mut loaded),
                }
            },
        );
        match stapes {
            Some(s) => {
                st.stapes_v = w_new;
                if s.stiffness_n_per_m != 0.0 {
                    st.stapes_x = x_new;
                }
                st.a_st = deriv(v_next, w_new, st.stapes_x, p_new);
            }
            None => {
                st.stapes_v = v_next;
                st.a_st = a_next;
            }
        }
        ok
    }
}

/// The input of one step: the stapes source weight `source = -rho Ast / dx` (Pa/m² per
/// m/s²) and its viscous counterpart, the input acceleration at the new time (m/s²), the input velocity at the old and
/// the new time (m/s) and the step (s).
pub(crate) struct Drive {
    pub(crate) source: f64,
    /// `-A R_f Ast / dx`: the viscous term of row 0 per unit stapes velocity.
    pub(crate) viscous: f64,
    pub(crate) a_next: f64,
    pub(crate) v_prev: f64,
    pub(crate) v_next: f64,
    pub(crate) h: f64,
}

/// The data of one step.
struct Kernel<'a> {
    coef: &'a [SegmentGroup],
    down: &'a [DirGroup],
    up: &'a [DirGroup],
    h: f64,
    /// The helicotrema flow at the step's start, m³/s (held over the step's stages).
    flow: f64,
}

impl<'a> Kernel<'a> {
    #[inline(always)]
    fn sweep(&self, dir: &'a [DirGroup], c: f64, weight: f64, s0: f64) -> Sweep<'a> {
        Sweep { coef: self.coef, dir, c, weight, s0, flow: self.flow }
    }

    /// The five sweeps of an RK4 step. `s0(k, p0)` gives the stapes source of sweep `k`
    /// (1–4: the sweeps that substitute a pressure) from the base pressure `p0` that sweep
    /// `k - 1` substituted (unused for `k = 1`). Returns whether every pressure was sane and
    /// the new base pressure.
    #[inline(always)]
    fn rk4<T: Sample, const B: bool>(
        &self,
        groups: &mut [StateGroup],
        stages: &mut [StageGroup],
        out: [&mut [T]; 5],
        mut s0: impl FnMut(usize, f64) -> f64,
    ) -> (bool, f64) {
        let mut none: [&mut [T]; 5] = [&mut [], &mut [], &mut [], &mut [], &mut []];
        let (h, down, up) = (self.h, self.down, self.up);
        self.sweep(down, 0.5 * h, 1.0, 0.0).run::<T, true, B, { stage::FIRST }>(groups, stages, &mut none);
        let (ok2, p2) =
            self.sweep(up, 0.5 * h, 2.0, s0(1, 0.0)).run::<T, false, B, { stage::MIDDLE }>(groups, stages, &mut none);
        let (ok3, p3) =
            self.sweep(down, h, 2.0, s0(2, p2)).run::<T, true, B, { stage::MIDDLE }>(groups, stages, &mut none);
        let (ok4, p4) =
            self.sweep(up, h / 6.0, 1.0, s0(3, p3)).run::<T, false, B, { stage::LAST }>(groups, stages, &mut none);
        let mut out = out;
        let (ok5, p5) =
            self.sweep(down, 0.0, 0.0, s0(4, p4)).run::<T, true, false, { stage::PRESSURE }>(groups, stages, &mut out);
        (ok2 && ok3 && ok4 && ok5, p5)
    }

    /// Forward Euler: two sweeps; `s0` as for [`Kernel::rk4`] (sweep 1 only).
    #[inline(always)]
    fn euler<T: Sample, const B: bool>(
        &self,
        groups: &mut [StateGroup],
        stages: &mut [StageGroup],
        out: [&mut [T]; 5],
        mut s0: impl FnMut(usize, f64) -> f64,
    ) -> (bool, f64) {
        let mut none: [&mut [T]; 5] = [&mut [], &mut [], &mut [], &mut [], &mut []];
        self.sweep(self.down, self.h, 0.0, 0.0).run::<T, true, B, { stage::EULER }>(groups, stages, &mut none);
        let mut out = out;
        self.sweep(self.up, 0.0, 0.0, s0(1, 0.0)).run::<T, false, false, { stage::PRESSURE }>(groups, stages, &mut out)
    }
}

/// One sweep: `c` is the coefficient of the next stage state `q + c k` (or of the new state),
/// `weight` the weight of this stage's derivative in the sum, `s0` the stapes source term of
/// the pressure being substituted (Pa/m²), `h` the step (s).
struct Sweep<'a> {
    coef: &'a [SegmentGroup],
    dir: &'a [DirGroup],
    c: f64,
    weight: f64,
    s0: f64,
    flow: f64,
}

/// The state derivative `f(x, p)` of one group.
#[inline(always)]
fn derivative<const B: bool>(c: &SegmentGroup, x: &[Lane; STATES], p: &Lane) -> [Lane; STATES] {
    let [xr, ur, xo, uo, v] = x;
    let d_uo: Lane =
        array!(W, |l| c.uo_row[2][l].mul_add(v[l], -(c.uo_row[0][l].mul_add(xo[l], c.uo_row[1][l] * uo[l]))));
    let mut d_ur: Lane = array!(W, |l| -c.inv_m[l] * p[l]);
    for (row, xs) in c.ur_row.iter().zip(x) {
        d_ur = fma(row, xs, &d_ur);
    }
    let mut d_v: Lane = array!(W, |l| c.v_row[0][l] * xr[l]);
    d_v = fma(&c.v_row[1], ur, &d_v);
    d_v = fma(&c.v_row[2], uo, &d_v);
    d_v = fma(&c.v_row[3], v, &d_v);
    if B {
        let nl = c.met.remainder(xr, ur);
        d_v = array!(W, |l| d_v[l] + nl[l]);
    }
    let mut d = [[0.0; W]; STATES];
    d[XI_R] = *ur;
    d[U_R] = d_ur;
    d[XI_O] = *uo;
    d[U_O] = d_uo;
    d[V] = d_v;
    d
}

/// `ell · x`, plus the helicotrema flow's term.
#[inline(always)]
fn fluid_row(c: &SegmentGroup, x: &[Lane; STATES], flow: f64) -> Lane {
    let e01 = fma(&c.ell[1], &x[1], &array!(W, |l| c.ell[0][l] * x[0][l]));
    let e23 = fma(&c.ell[3], &x[3], &array!(W, |l| c.ell[2][l] * x[2][l]));
    let e4 = fma(&c.apex, &[flow; W], &array!(W, |l| e01[l] + e23[l]));
    fma(&c.ell[4], &x[4], &e4)
}

/// A group whose fluid row is computed (in `z`) but not yet eliminated.
struct Behind<'a> {
    d: &'a DirGroup,
    g: &'a mut StageGroup,
}

/// What a sweep carries from group to group.
#[derive(Default)]
struct Carry {
    p: f64,
    z: f64,
    abs_sum: Lane,
    /// The substituted pressure of segment 0, Pa.
    p_base: f64,
}

impl Sweep<'_> {
    /// One sweep, base → apex if `TOP_DOWN`; `B`: Boltzmann MET; `STAGE`: see [`stage`].
    /// Returns false if a substituted pressure is not finite or beyond the bound, and the
    /// substituted pressure of segment 0 (Pa; 0 if the sweep substitutes none).
    #[inline(always)]
    fn run<T: Sample, const TOP_DOWN: bool, const B: bool, const STAGE: u8>(
        &self,
        groups: &mut [StateGroup],
        stages: &mut [StageGroup],
        out: &mut [&mut [T]; 5],
    ) -> (bool, f64) {
        let mut carry = Carry::default();
        let mut behind: Option<Behind<'_>> = None;
        let items = self.coef.iter().zip(self.dir).zip(groups.iter_mut()).zip(stages.iter_mut()).enumerate();
        if TOP_DOWN {
            for (g, (((c, d), s), sg)) in items {
                self.group::<T, TOP_DOWN, B, STAGE>(g, c, d, s, sg, out, &mut carry, &mut behind);
            }
        } else {
            for (g, (((c, d), s), sg)) in items.rev() {
                self.group::<T, TOP_DOWN, B, STAGE>(g, c, d, s, sg, out, &mut carry, &mut behind);
            }
        }
        if let Some(b) = behind {
            b.eliminate::<TOP_DOWN>(&mut carry.z);
        }
        let total: f64 = carry.abs_sum.iter().sum();
        (total < DIVERGED_PRESSURE_PA, carry.p_base)
    }

    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn group<'g, T: Sample, const TOP_DOWN: bool, const B: bool, const STAGE: u8>(
        &self,
        g: usize,
        c: &SegmentGroup,
        d: &'g DirGroup,
        s: &mut StateGroup,
        sg: &'g mut StageGroup,
        out: &mut [&mut [T]; 5],
        carry: &mut Carry,
        behind: &mut Option<Behind<'g>>,
    ) {
        let pn = if STAGE == stage::FIRST || STAGE == stage::EULER {
            s.p
        } else {
            let a: Lane = array!(W, |k| self.s0.mul_add(d.zeta[k], sg.z[k]) * d.inv[k]);
            let pn = d.substitute.run::<TOP_DOWN>(&a, carry.p);
            carry.p = Scan::last::<TOP_DOWN>(&pn);
            carry.abs_sum = array!(W, |l| carry.abs_sum[l] + pn[l].abs());
            if g == 0 {
                carry.p_base = pn[0];
            }
            pn
        };
        let cc = [self.c; W];
        let r = match STAGE {
            stage::PRESSURE => {
                s.p = pn;
                let q = &s.q;
                let r = g * W..(g + 1) * W;
                let [o_xr, o_xb, o_ur, o_v, o_p] = out;
                put(&mut o_xr[r.clone()], &q[XI_R]);
                put(&mut o_xb[r.clone()], &array!(W, |l| q[XI_R][l] + q[XI_O][l]));
                put(&mut o_ur[r.clone()], &q[U_R]);
                put(&mut o_v[r.clone()], &q[V]);
                put(&mut o_p[r], &pn);
                return;
            }
            stage::FIRST => {
                let k = derivative::<B>(c, &s.q, &pn);
                sg.acc = k;
                sg.tmp = array!(STATES, |i| fma(&cc, &k[i], &s.q[i]));
                fluid_row(c, &sg.tmp, self.flow)
            }
            stage::MIDDLE => {
                let k = derivative::<B>(c, &sg.tmp, &pn);
                let w = [self.weight; W];
                sg.acc = array!(STATES, |i| fma(&w, &k[i], &sg.acc[i]));
                sg.tmp = array!(STATES, |i| fma(&cc, &k[i], &s.q[i]));
                fluid_row(c, &sg.tmp, self.flow)
            }
            stage::LAST => {
                let k = derivative::<B>(c, &sg.tmp, &pn);
                s.q = array!(STATES, |i| array!(W, |l| self.c.mul_add(sg.acc[i][l] + k[i][l], s.q[i][l])));
                fluid_row(c, &s.q, self.flow)
            }
            _ => {
                let k = derivative::<B>(c, &s.q, &pn);
                s.q = array!(STATES, |i| fma(&cc, &k[i], &s.q[i]));
                fluid_row(c, &s.q, self.flow)
            }
        };
        sg.z = r;
        if let Some(prev) = behind.replace(Behind { d, g: sg }) {
            prev.eliminate::<TOP_DOWN>(&mut carry.z);
        }
    }
}

impl Behind<'_> {
    #[inline(always)]
    fn eliminate<const TOP_DOWN: bool>(self, z_prev: &mut f64) {
        self.g.z = self.d.eliminate.run::<TOP_DOWN>(&self.g.z, *z_prev);
        *z_prev = Scan::last::<TOP_DOWN>(&self.g.z);
    }
}
