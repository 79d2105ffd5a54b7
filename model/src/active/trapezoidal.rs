//! The fast integrator: trapezoidal rule for the linear part, Adams–Bashforth 2 for the
//! Boltzmann remainder (IMEX "CNAB2").
//!
//! Per segment, with `P = (I - h/2 A)⁻¹` (so that `P (I + h/2 A) = 2P - I`):
//!
//! ```text
//! q_{n+1} = (2P - I) q_n + h/2 P b (p_n + p_{n+1}) + h P e_V (3/2 n_n - 1/2 n_{n-1})
//!         = y + (h/2) P b p_{n+1},     y = P v - q_n,
//! v = 2 q_n + (h/2) b p_n + h e_V n*   (b = -e_ur / m)
//! ```
//!
//! and substituting `q_{n+1}` into the fluid rows
//! `T p = ell · q + s` gives one constant tridiagonal system
//! `(T - diag(ell · (h/2) P b)) p_{n+1} = ell · y + s_{n+1}`, factored once.
//!
//! A step is one fused sweep over the segments: the back-substitution of this step's solve,
//! the local update, the next step's explicit part and the next step's elimination, in one
//! pass. The next elimination runs in the direction of the pass, so passes alternate between
//! the `LU` factors (eliminate base → apex, substitute apex → base) and the `UL` factors
//! (eliminate apex → base, substitute base → apex). The two recurrences are independent chains
//! that the CPU overlaps with the vector work of the segments.
//!
//! The kernel is generic over its lane group ([`Simd`]): eight f64 (the model's precision) or
//! sixteen f32 (the opt-in single-precision kernel: state, coefficients and both recurrences in
//! f32, the Boltzmann remainder in a cancellation-free form). `y` is formed in increment form,
//! `y = v/2 + [(v/2 - q) + (2P - 2I) v/2]`, so that rounding the coefficients (to f32 in
//! the single kernel) perturbs the step's change, not the state it is added to.

use faer::linalg::solvers::DenseSolveCore;
use faer::prelude::*;
use faer::traits::pulp::Arch;

use super::frames::Sample;
use super::lanes::{groups_of, Simd, StateGroup};
use super::micromechanics::{Local, STATES, U_O, U_R, V, XI_O, XI_R};
use super::pressure::{chains, DirGroup, Scan, Tridiagonal};
use super::{ModelError, DIVERGED_PRESSURE_PA};

/// The rows of `P` the update needs: the velocities and the potential. The displacement rows
/// follow from `xi' = u` exactly: the trapezoidal rule gives `xi_{n+1} = xi_n + h/2 (u_n +
/// u_{n+1})`.
const DYNAMIC: [usize; 3] = [U_R, U_O, V];

/// The trapezoidal update of one group of segments.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct UpdateGroup<S: Simd> {
    /// Rows `DYNAMIC` of `D = 2P - 2I`, `P = (I - h/2 A)⁻¹`: `d2[k][c]`.
    d2: [[S; STATES]; 3],
    /// Column `u_r` of those rows of `P` times `-h / (2 m)`: the new pressure's weight.
    pb: [S; 3],
    /// `-h / (4 m)`: the pressure's weight in `v_ur / 2`.
    hb2: S,
    /// Fluid row `ell`.
    ell: [S; STATES],
    /// The Boltzmann remainder.
    pub(super) met: S::Met,
    /// `w_i dx` (m²): the weights of the RL velocities in the volume velocity through the
    /// helicotrema.
    pub(super) flow: S,
}

impl<S: Simd> UpdateGroup<S> {
    /// The explicit part `y` (`P v - q` in the velocity and potential rows,
    /// `v = 2q + hb p e_ur + h n* e_V`; `xi + h/2 (u + y_u)` in the displacement rows) and its
    /// fluid row `ell · y`. `h2 = h / 2`; `nstar_h2` is `(h/2) n*`.
    ///
    /// In increment form, with `w = v / 2` and `D = 2P - 2I` (of order `h A`):
    /// `y = w + [(w - q) + D w]`. The bracket is the step's change, small against `q`, so the
    /// rounding of `D` (f32: 6e-8 of `h A`, not of 1) barely moves the model's eigenvalues.
    #[inline(always)]
    pub(super) fn explicit(&self, x: &[S; STATES], p: S, nstar_h2: S, h2: S) -> ([S; STATES], S) {
        let mut w = *x;
        w[U_R] = self.hb2.fma(p, w[U_R]);
        w[V] = w[V].add(nstar_h2);
        // w - q: exactly the pressure and remainder terms, zero in the u_o row.
        let own = [self.hb2.mul(p), S::default(), nstar_h2];
        // Pairwise sums: short dependency chains (this sits on the path to the recurrence).
        let mut y = [S::default(); STATES];
        for (k, &r) in DYNAMIC.iter().enumerate() {
            let dk = &self.d2[k];
            let a = dk[0].fma(w[0], own[k]);
            let b = dk[2].fma(w[2], dk[1].mul(w[1]));
            let c = dk[4].fma(w[4], dk[3].mul(w[3]));
            y[r] = w[r].add(a.add(b).add(c));
        }
        y[XI_R] = h2.fma(x[U_R].add(y[U_R]), x[XI_R]);
        y[XI_O] = h2.fma(x[U_O].add(y[U_O]), x[XI_O]);
        let e01 = self.ell[1].fma(y[1], self.ell[0].mul(y[0]));
        let e23 = self.ell[3].fma(y[3], self.ell[2].mul(y[2]));
        let r = self.ell[4].fma(y[4], e01.add(e23));
        (y, r)
    }

    /// `q_{n+1} = y + (h/2) P b p_{n+1}`: `hb P[r][ur] p` in the velocity and potential rows,
    /// `h/2` times the velocity's in the displacement rows.
    #[inline(always)]
    pub(super) fn implicit(&self, y: &[S; STATES], p: S, h2: S) -> [S; STATES] {
        let mut q = [S::default(); STATES];
        let mut d = [S::default(); 3];
        for (k, &r) in DYNAMIC.iter().enumerate() {
            d[k] = self.pb[k].mul(p);
            q[r] = y[r].add(d[k]);
        }
        q[XI_R] = h2.fma(d[0], y[XI_R]);
        q[XI_O] = h2.fma(d[1], y[XI_O]);
        q
    }
}

/// The explicit part `y` of the pending step of one group and its eliminated fluid row `z`.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct PendingGroup<S: Simd> {
    pub(super) y: [S; STATES],
    pub(super) z: S,
}

/// Which factorisation the pending right-hand side was eliminated with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Pending {
    /// Nothing pending: the next step starts from the state alone.
    None,
    /// Eliminated base → apex (LU): the next pass runs apex → base.
    Down,
    /// Eliminated apex → base (UL): the next pass runs base → apex.
    Up,
}

/// What a step needs of the model's state besides the segments' groups.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Clock {
    /// Steps taken since rest.
    pub steps: u64,
    /// The helicotrema flow of the current time, m³/s (the next right-hand side's).
    pub flow: f64,
    /// The flow one step earlier, m³/s (what the pending right-hand side used).
    pub flow_prev: f64,
}

/// The trapezoidal kernel with groups of `S`: `[f64; 8]` (the model's precision) or
/// `[f32; 16]` (the opt-in single-precision kernel).
pub(crate) struct Trapezoidal<S: Simd> {
    update: Vec<UpdateGroup<S>>,
    /// Thomas data of the base → apex and the apex → base passes.
    down: Vec<DirGroup<S>>,
    up: Vec<DirGroup<S>>,
    pending_groups: Vec<PendingGroup<S>>,
    pending: Pending,
    /// `h`, s.
    h: f64,
    /// Weight of the helicotrema flow in the last fluid row, and that row's index.
    apex_weight: f64,
    apex_row: usize,
    arch: Arch,
}

impl<S: Simd> Trapezoidal<S> {
    /// `apex_weight`: the weight of the helicotrema flow in the last fluid row (0: none);
    /// `flow_weights`: `w_i dx` per segment (m²), the RL velocities' weights in that flow.
    pub(crate) fn new(
        locals: &[Local],
        t: &Tridiagonal,
        h: f64,
        apex_weight: f64,
        flow_weights: &[f64],
    ) -> Result<Self, ModelError> {
        let n = locals.len();
        let np = groups_of::<S>(n) * S::W;
        let (update, modified) = update_groups::<S>(locals, t, h, flow_weights)?;
        let (down, up) = chains::<S>(&modified, np).ok_or(ModelError::SingularPressure)?;
        Ok(Self {
            update,
            down,
            up,
            pending_groups: vec![PendingGroup::default(); np / S::W],
            pending: Pending::None,
            h,
            apex_weight,
            apex_row: n - 1,
            arch: Arch::new(),
        })
    }

    /// Bytes one step's sweep moves between the core and its caches: each group's update
    /// coefficients and one direction's Thomas data read once, its pressure and remainder
    /// and its pending step read and written, and `5 · W` output values of `out_bytes` each
    /// written.
    pub(crate) fn bytes_per_step(&self, out_bytes: usize) -> usize {
        // Inside a block a step stores only the state's first cache line (`p`, `nl`).
        let per_group = std::mem::size_of::<UpdateGroup<S>>()
            + std::mem::size_of::<DirGroup<S>>()
            + 2 * (2 * std::mem::size_of::<S>())
            + 2 * std::mem::size_of::<PendingGroup<S>>()
            + 5 * S::W * out_bytes;
        self.update.len() * per_group
    }

    /// Forgets the pending step (after the state was replaced).
    pub(crate) fn invalidate(&mut self) {
        self.pending = Pending::None;
    }

    /// One step of `groups` (the segments' state in this kernel's groups); `source0` is the
    /// stapes term `s_0` of fluid row 0 at the new time (Pa/m²). Returns the RL's part of the
    /// volume velocity through the helicotrema at the new time, `Σ w_i dx u_r,i` (m³/s), or
    /// `None` if the new pressure is not finite or beyond [`DIVERGED_PRESSURE_PA`].
    ///
    /// The pressure and the Boltzmann remainder of `groups` are always brought up to date.
    /// The rest of the state (`q`, `nstar_h2`) only if `keep`: within a block the next step
    /// continues from the pending step, so only the block's last step needs to store it, and
    /// the others save a write (and its read for ownership) of six of a group's eight values.
    pub(crate) fn step<T: Sample>(
        &mut self,
        groups: &mut [StateGroup<S>],
        clock: Clock,
        boltzmann: bool,
        source0: f64,
        keep: bool,
        out: [&mut [T]; 5],
    ) -> Option<f64> {
        let Self { update, down, up, pending_groups, pending, h, apex_weight, apex_row, arch } = self;
        let h = *h;
        let apex = Apex { weight: *apex_weight, group: *apex_row / S::W, lane: *apex_row % S::W };
        arch.dispatch(
            #[inline(always)]
            || {
                if *pending == Pending::None {
                    let first = clock.steps == 0;
                    if clock.steps.is_multiple_of(2) {
                        prepare::<S, true>(
                            update,
                            down,
                            groups,
                            boltzmann,
                            first,
                            h,
                            apex.term(clock.flow_prev),
                            pending_groups,
                        );
                        *pending = Pending::Down;
                    } else {
                        prepare::<S, false>(
                            update,
                            up,
                            groups,
                            boltzmann,
                            first,
                            h,
                            apex.term(clock.flow_prev),
                            pending_groups,
                        );
                        *pending = Pending::Up;
                    }
                }
                let was_down = *pending == Pending::Down;
                *pending = if was_down { Pending::Up } else { Pending::Down };
                let (dir, top_down) = if was_down { (&up[..], false) } else { (&down[..], true) };
                let pass = Pass { update, dir, source0, h, apex: apex.term(clock.flow) };
                let (g, p) = (groups, pending_groups);
                match (top_down, boltzmann, keep) {
                    (true, true, true) => pass.run::<T, true, true, true>(g, p, out),
                    (true, true, false) => pass.run::<T, true, true, false>(g, p, out),
                    (true, false, true) => pass.run::<T, true, false, true>(g, p, out),
                    (true, false, false) => pass.run::<T, true, false, false>(g, p, out),
                    (false, true, true) => pass.run::<T, false, true, true>(g, p, out),
                    (false, true, false) => pass.run::<T, false, true, false>(g, p, out),
                    (false, false, true) => pass.run::<T, false, false, true>(g, p, out),
                    (false, false, false) => pass.run::<T, false, false, false>(g, p, out),
                }
            },
        )
    }
}

/// Each group's trapezoidal update (`D = 2P - 2I`, `(h/2) P b`, the fluid row, the
/// Boltzmann constants and the flow weights) and the constant pressure matrix of the implicit
/// step, `T - diag(ell · (h/2) P b)`.
pub(super) fn update_groups<S: Simd>(
    locals: &[Local],
    t: &Tridiagonal,
    h: f64,
    flow_weights: &[f64],
) -> Result<(Vec<UpdateGroup<S>>, Tridiagonal), ModelError> {
    let n = locals.len();
    let w = S::W;
    let groups = groups_of::<S>(n);
    let np = groups * w;
    let mets = S::mets(locals);
    let mut modified = t.clone();
    let eye = |r: usize, c: usize| f64::from(u8::from(r == c));
    // Per coefficient, its padded column of segment values (f64), grouped at the end.
    let mut d2 = vec![vec![vec![0.0; np]; STATES]; 3];
    let mut pbs = vec![vec![0.0; np]; 3];
    let mut hb2 = vec![0.0; np];
    let mut ell = vec![vec![0.0; np]; STATES];
    let mut flow = vec![0.0; np];
    for (f, &w) in flow.iter_mut().zip(flow_weights) {
        *f = w;
    }
    for (i, l) in locals.iter().enumerate() {
        let lhs = Mat::<f64>::from_fn(STATES, STATES, |r, c| eye(r, c) - 0.5 * h * l.a[r][c]);
        let p_inv = lhs.partial_piv_lu().inverse();
        if !p_inv.col_iter().all(|c| c.iter().all(|x| x.is_finite())) {
            return Err(ModelError::SingularUpdate { segment: i, dt_s: h });
        }
        let hb = 0.5 * h * l.b[U_R];
        hb2[i] = 0.5 * hb;
        // (h/2) P b, with the displacement rows from the trapezoidal identity.
        let mut pb = [0.0; STATES];
        for (row, &r) in DYNAMIC.iter().enumerate() {
            for c in 0..STATES {
                d2[row][c][i] = 2.0 * p_inv[(r, c)] - 2.0 * eye(r, c);
            }
            pb[r] = hb * p_inv[(r, U_R)];
            pbs[row][i] = pb[r];
        }
        pb[XI_R] = 0.5 * h * pb[U_R];
        pb[XI_O] = 0.5 * h * pb[U_O];
        let mut ell_pb = 0.0;
        for ((column, &e), b) in ell.iter_mut().zip(&l.ell).zip(&pb) {
            column[i] = e;
            ell_pb += e * b;
        }
        modified.diag[i] -= ell_pb;
    }
    let lanes = |v: &[f64], g: usize| S::from_f64s(&v[g * w..(g + 1) * w]);
    let update = (0..groups)
        .map(|g| UpdateGroup {
            d2: [0, 1, 2].map(|k| [0, 1, 2, 3, 4].map(|c| lanes(&d2[k][c], g))),
            pb: [0, 1, 2].map(|k| lanes(&pbs[k], g)),
            hb2: lanes(&hb2, g),
            ell: [0, 1, 2, 3, 4].map(|c| lanes(&ell[c], g)),
            met: mets[g],
            flow: lanes(&flow, g),
        })
        .collect();
    Ok((update, modified))
}

/// Where the helicotrema flow enters the fluid rows: one lane of one group.
#[derive(Debug, Clone, Copy)]
pub(super) struct Apex {
    pub(super) weight: f64,
    pub(super) group: usize,
    pub(super) lane: usize,
}

impl Apex {
    /// The term `weight · flow` of the last fluid row, at its group and lane.
    pub(super) fn term(&self, flow: f64) -> ApexTerm {
        ApexTerm { value: self.weight * flow, group: self.group, lane: self.lane }
    }
}

/// The helicotrema term of one right-hand side.
#[derive(Debug, Clone, Copy)]
pub(super) struct ApexTerm {
    value: f64,
    group: usize,
    lane: usize,
}

impl ApexTerm {
    /// Adds the term to the fluid row `r` of group `g`.
    #[inline(always)]
    pub(super) fn add<S: Simd>(&self, g: usize, r: S) -> S {
        if g == self.group && self.value != 0.0 {
            let mut e = [0.0; 16]; // the widest group
            e[self.lane] = self.value;
            r.add(S::from_f64s(&e[..S::W]))
        } else {
            r
        }
    }
}

/// The explicit part and the elimination from the state alone (first step, or after a reset
/// or restore). It eliminates in the direction an uninterrupted run would have used at this
/// step count (LU after an even number of steps), so that a restored state continues
/// bit-identically. `apex` holds the flow an uninterrupted run would have used for this step
/// (one step behind).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn prepare<S: Simd, const TOP_DOWN: bool>(
    update: &[UpdateGroup<S>],
    dir: &[DirGroup<S>],
    groups: &[StateGroup<S>],
    boltzmann: bool,
    first: bool,
    h: f64,
    apex: ApexTerm,
    pending: &mut [PendingGroup<S>],
) {
    // The first step has no history: n* = n_0 (first-order); later ones use the stored AB2
    // extrapolation, so a restored state continues exactly.
    let mut z_prev = 0.0;
    let mut one = |g: usize| {
        let s = &groups[g];
        let nstar_h2 = match (boltzmann, first) {
            (false, _) => S::default(),
            (true, true) => S::splat(0.5 * h).mul(s.nl),
            (true, false) => s.nstar_h2,
        };
        let (y, r) = update[g].explicit(&s.q, s.p, nstar_h2, S::splat(0.5 * h));
        let pg = &mut pending[g];
        pg.y = y;
        pg.z = dir[g].eliminate.run::<TOP_DOWN>(&apex.add(g, r), z_prev);
        z_prev = Scan::last::<TOP_DOWN>(&pg.z);
    };
    let n = update.len();
    for j in 0..n {
        one(if TOP_DOWN { j } else { n - 1 - j });
    }
}

/// Writes a group's five outputs (RL displacement, BM displacement `xi_r + xi_o`, RL velocity,
/// OHC potential, pressure) from its new state `x` and pressure `p` into `rows[..][at]`.
#[inline(always)]
pub(super) fn put_outputs<S: Simd, T: Sample>(
    x: &[S; STATES],
    p: S,
    rows: &mut [&mut [T]; 5],
    at: std::ops::Range<usize>,
) {
    let [o_xr, o_xb, o_ur, o_v, o_p] = rows;
    x[XI_R].put(&mut o_xr[at.clone()]);
    x[XI_R].add(x[XI_O]).put(&mut o_xb[at.clone()]);
    x[U_R].put(&mut o_ur[at.clone()]);
    x[V].put(&mut o_v[at.clone()]);
    p.put(&mut o_p[at]);
}

/// One fused pass: finish the pending step and prepare the next.
struct Pass<'a, S: Simd> {
    update: &'a [UpdateGroup<S>],
    dir: &'a [DirGroup<S>],
    source0: f64,
    h: f64,
    /// The helicotrema flow's term for the next step's right-hand side.
    apex: ApexTerm,
}

/// What a pass carries from group to group: the last pressure and eliminated value, the
/// running sum of `|p|` (the divergence check) and that of the helicotrema flow (f64 lanes:
/// the RL's volume velocities cancel along the wave).
struct Carry<S: Simd> {
    p: f64,
    z: f64,
    abs_sum: S,
    flow: S::Wide,
}

impl<S: Simd> Pass<'_, S> {
    /// `TOP_DOWN`: base → apex; otherwise apex → base.
    ///
    /// The next step's explicit part of a group runs one group behind its update (software
    /// pipelining): the Boltzmann remainder's latency then overlaps with the next group's
    /// update instead of holding up the elimination chain. Two groups behind was slower for
    /// both kernels (`corti bench active`, alternating runs: eight f64 lanes 5–10 % on Zen 3
    /// and 15–20 % on Zen 5; sixteen f32 lanes about 15 % on Zen 5).
    /// `KEEP`: store the whole new state in `groups`, not only `p` and `nl`.
    ///
    /// The groups are visited by index, every array indexed by the same `g`: one index
    /// register serves the coefficients, the state, the pending step and the five output
    /// rows, where iterators zipped over nine slices would step (and spill) nine pointers.
    #[inline(always)]
    fn run<T: Sample, const TOP_DOWN: bool, const BOLTZMANN: bool, const KEEP: bool>(
        &self,
        groups: &mut [StateGroup<S>],
        pending: &mut [PendingGroup<S>],
        out: [&mut [T]; 5],
    ) -> Option<f64> {
        let n = self.update.len();
        let w = S::W;
        let [o_xr, o_xb, o_ur, o_v, o_p] = out;
        let (groups, pending, dir) = (&mut groups[..n], &mut pending[..n], &self.dir[..n]);
        let mut rows =
            [&mut o_xr[..n * w], &mut o_xb[..n * w], &mut o_ur[..n * w], &mut o_v[..n * w], &mut o_p[..n * w]];
        let mut carry = Carry { p: 0.0, z: 0.0, abs_sum: S::default(), flow: S::Wide::default() };
        // The group updated but not yet prepared.
        let mut behind: Option<Behind<S>> = None;
        for j in 0..n {
            let g = if TOP_DOWN { j } else { n - 1 - j };
            let new = self.update_group::<T, TOP_DOWN, BOLTZMANN, KEEP>(g, dir, groups, pending, &mut rows, &mut carry);
            if let Some(prev) = behind.replace(new) {
                self.next_step::<TOP_DOWN, BOLTZMANN>(prev, dir, pending, &mut carry);
            }
        }
        if let Some(prev) = behind {
            self.next_step::<TOP_DOWN, BOLTZMANN>(prev, dir, pending, &mut carry);
        }
        // A sum of magnitudes: NaN and infinity stick, and any |p| beyond the bound shows.
        (carry.abs_sum.total() < DIVERGED_PRESSURE_PA).then(|| S::wide_total(carry.flow))
    }

    /// The pending step of group `g`: back-substitution, local update, output, remainder.
    /// Returns what the group's next step needs (the new `q`, the pressure and `nstar_h2`,
    /// stored in the state only if `KEEP`).
    #[inline(always)]
    fn update_group<T: Sample, const TOP_DOWN: bool, const BOLTZMANN: bool, const KEEP: bool>(
        &self,
        g: usize,
        dir: &[DirGroup<S>],
        groups: &mut [StateGroup<S>],
        pending: &[PendingGroup<S>],
        rows: &mut [&mut [T]; 5],
        carry: &mut Carry<S>,
    ) -> Behind<S> {
        let (u, d, s, pg) = (&self.update[g], &dir[g], &mut groups[g], &pending[g]);
        let a = S::splat(self.source0).fma(d.zeta, pg.z).mul(d.inv);
        let pn = d.substitute.run::<TOP_DOWN>(&a, carry.p);
        carry.p = Scan::last::<TOP_DOWN>(&pn);
        carry.abs_sum = carry.abs_sum.add(pn.abs());
        let x = u.implicit(&pg.y, pn, S::splat(0.5 * self.h));
        carry.flow = x[U_R].accumulate(u.flow, carry.flow);
        if KEEP {
            s.q = x;
        }
        s.p = pn;
        put_outputs(&x, pn, rows, g * S::W..(g + 1) * S::W);
        let nstar_h2 = if BOLTZMANN {
            let now = S::remainder(&u.met, x[XI_R], x[U_R]);
            let (w_now, w_prev) = (S::splat(0.75 * self.h), S::splat(-0.25 * self.h));
            let nstar_h2 = w_now.fma(now, w_prev.mul(s.nl));
            s.nl = now;
            if KEEP {
                s.nstar_h2 = nstar_h2;
            }
            nstar_h2
        } else {
            S::default()
        };
        Behind { p: pn, q: x, nstar_h2, g }
    }

    /// The next step's explicit part and elimination of group `b.g`, whose update is done.
    #[inline(always)]
    fn next_step<const TOP_DOWN: bool, const BOLTZMANN: bool>(
        &self,
        b: Behind<S>,
        dir: &[DirGroup<S>],
        pending: &mut [PendingGroup<S>],
        carry: &mut Carry<S>,
    ) {
        let Behind { p, q, nstar_h2, g } = b;
        let (u, d, pg) = (&self.update[g], &dir[g], &mut pending[g]);
        let nstar_h2 = if BOLTZMANN { nstar_h2 } else { S::default() };
        let (y, r) = u.explicit(&q, p, nstar_h2, S::splat(0.5 * self.h));
        pg.y = y;
        pg.z = d.eliminate.run::<TOP_DOWN>(&self.apex.add(g, r), carry.z);
        carry.z = Scan::last::<TOP_DOWN>(&pg.z);
    }
}

/// A group behind in a pass: updated, its next step not yet prepared.
struct Behind<S: Simd> {
    /// Its new pressure (Pa), state and extrapolated remainder (held here, not re-read from
    /// the state, which a step inside a block does not store).
    p: S,
    q: [S; STATES],
    nstar_h2: S,
    /// Its index.
    g: usize,
}
