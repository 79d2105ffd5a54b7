//! One cochlea on two threads: the trapezoidal kernel with its segments split at the middle
//! group, the base half stepped on the caller's thread and the apex half on a worker thread
//! of its own.
//!
//! The pressure solve is partitioned exactly, not approximated (a "twisted", burn-at-both-ends
//! factorisation of the constant tridiagonal system `T' p = r` of the implicit step). With the
//! halves meeting between rows `m - 1` and `m`:
//!
//! ```text
//! base half:  eliminates rows 0 → m-1 with the LU factors of T' (for these rows they do not
//!             depend on the rows beyond), so that  p_{m-1} = a - c p_m,
//!             a = (z_{m-1} + s_0 ζ_{m-1}) / u_{m-1},   c = T'_{m-1,m} / u_{m-1}
//! apex half:  eliminates rows N-1 → m with the UL factors, so that  p_m = b - d p_{m-1},
//!             b = z'_m / u'_m,   d = T'_{m,m-1} / u'_m
//! interface:  p_{m-1} = (a - c b) / (1 - c d),   p_m = b - d p_{m-1}
//! ```
//!
//! (`ζ` is the LU-eliminated unit source of row 0, the stapes, which only the base half
//! has.) A step is then, on each thread: publish `a` or `b` (one cache line), read the other,
//! solve the 2×2 interface, and make two passes over its half: outward from the interface,
//! the back-substitution with each group's local update, outputs, Boltzmann remainder and
//! the next step's explicit part; inward, the next step's elimination, which ends in the next
//! `a` or `b`. One exchange a step, no barrier beyond it.
//!
//! The helicotrema flow `U = Ast v_st + Σ w_i u_r,i dx` enters the last fluid row, which the
//! apex half eliminates first. As in the one-thread kernel, the step from `n` to `n + 1` uses
//! `U_n`: the base half sends its part (`Ast v_st` and its RL sum of the step before) with `a`,
//! and the apex half adds its own. The apex half's sum of `|p|` (the divergence check) travels
//! back with `b` and so is seen one step late.
//!
//! The results equal the one-thread kernel's to rounding (the pressures of an exact solve in
//! another order); the model tests hold them to it.

use std::any::TypeId;
use std::ops::Range;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;

use faer::traits::pulp::Arch;

use super::frames::{Frames, Sample};
use super::lanes::{self, groups_of, Simd, StateGroup};
use super::micromechanics::{Local, STATES, U_R, XI_R};
use super::pressure::{chains, DirGroup, Scan, Tridiagonal};
use super::trapezoidal::{put_outputs, update_groups, Apex, ApexTerm, PendingGroup, UpdateGroup};
use super::{ModelError, State, DIVERGED_PRESSURE_PA, FLUSH_INTERVAL_STEPS};

/// Spins on a mailbox before yielding the core (the other thread may share it), where the
/// process may run on two CPUs or more; with one, every wait yields at once.
const SPINS_BEFORE_YIELD: u32 = 1 << 12;
/// How long the worker spins for the next block before it parks: blocks that follow each
/// other at once start without a wake-up, and a real-time stream (a block a millisecond)
/// does not keep a core busy between its blocks.
const SPIN_BEFORE_PARK: std::time::Duration = std::time::Duration::from_micros(100);
/// A sequence number no step reaches: the base half's "stop the block".
const ABORT: u64 = u64::MAX;

/// What a split step can fail with besides divergence.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct WorkerLost;

/// One half's segments: its coefficients, its state (in the kernel's lane type) and its
/// pending step.
struct Half<S: Simd> {
    update: Vec<UpdateGroup<S>>,
    /// The substitution (outward) and elimination (inward) data of each group.
    dir: Vec<DirGroup<S>>,
    pending: Vec<PendingGroup<S>>,
    groups: Vec<StateGroup<S>>,
    /// Index of its first group in the cochlea.
    first: usize,
    /// Its segments in the cochlea.
    segments: Range<usize>,
    /// Its RL part of the helicotrema flow after its last step (m³/s) and that step's sum of
    /// `|p|` (Pa).
    rl: f64,
    abs: f64,
    arch: Arch,
}

impl<S: Simd> Half<S> {
    /// The explicit part and elimination of the pending step from the state alone (the first
    /// step after a reset or restore), eliminating towards the interface (`TOP_DOWN` for the
    /// base half). `first`: the model's very first step (no Boltzmann history yet).
    #[inline(always)]
    fn prepare<const TOP_DOWN: bool>(&mut self, boltzmann: bool, first: bool, h: f64, apex: ApexTerm) {
        let h2 = S::splat(0.5 * h);
        for ((u, s), pg) in self.update.iter().zip(&self.groups).zip(self.pending.iter_mut()) {
            let nstar_h2 = match (boltzmann, first) {
                (false, _) => S::default(),
                (true, true) => h2.mul(s.nl),
                (true, false) => s.nstar_h2,
            };
            let (y, r) = u.explicit(&s.q, s.p, nstar_h2, h2);
            pg.y = y;
            pg.z = r;
        }
        self.eliminate::<TOP_DOWN>(apex);
    }

    /// The inward pass: the pending right-hand sides (held in `z`) eliminated towards the
    /// interface, `apex` added to the last fluid row.
    #[inline(always)]
    fn eliminate<const TOP_DOWN: bool>(&mut self, apex: ApexTerm) {
        let n = self.dir.len();
        let mut carry = 0.0;
        for j in 0..n {
            let g = if TOP_DOWN { j } else { n - 1 - j };
            let (d, pg) = (&self.dir[g], &mut self.pending[g]);
            pg.z = d.eliminate.run::<TOP_DOWN>(&apex.add(self.first + g, pg.z), carry);
            carry = Scan::last::<TOP_DOWN>(&pg.z);
        }
    }

    /// The outward pass from the interface (`TOP_DOWN` for the apex half): the pending step's
    /// back-substitution from the neighbour's interface pressure `p_in` (Pa), each group's
    /// update, outputs and remainder, and the next step's explicit part (its fluid row left
    /// in `z` for [`Self::eliminate`]). Stores the half's RL flow and `|p|` sum.
    #[inline(always)]
    fn substitute<T: Sample, const TOP_DOWN: bool, const BOLTZMANN: bool, const KEEP: bool>(
        &mut self,
        source0: f64,
        p_in: f64,
        h: f64,
        out: [&mut [T]; 5],
    ) {
        let w = S::W;
        let h2 = S::splat(0.5 * h);
        let (w_now, w_prev) = (S::splat(0.75 * h), S::splat(-0.25 * h));
        let s0 = S::splat(source0);
        let mut p_carry = p_in;
        let mut abs_sum = S::default();
        let mut flow = S::Wide::default();
        let mut out = out;
        let n = self.update.len();
        for j in 0..n {
            let g = if TOP_DOWN { j } else { n - 1 - j };
            let (u, d, s, pg) = (&self.update[g], &self.dir[g], &mut self.groups[g], &mut self.pending[g]);
            let rows = g * w..(g + 1) * w;
            let rhs = s0.fma(d.zeta, pg.z).mul(d.inv);
            let pn = d.substitute.run::<TOP_DOWN>(&rhs, p_carry);
            p_carry = Scan::last::<TOP_DOWN>(&pn);
            abs_sum = abs_sum.add(pn.abs());
            let x = u.implicit(&pg.y, pn, h2);
            flow = x[U_R].accumulate(u.flow, flow);
            s.p = pn;
            put_outputs(&x, pn, &mut out, rows);
            let nstar_h2 = if BOLTZMANN {
                let now = S::remainder(&u.met, x[XI_R], x[U_R]);
                let nstar_h2 = w_now.fma(now, w_prev.mul(s.nl));
                s.nl = now;
                nstar_h2
            } else {
                S::default()
            };
            if KEEP {
                s.q = x;
                s.nstar_h2 = nstar_h2;
            }
            let (y, r) = u.explicit(&x, pn, nstar_h2, h2);
            pg.y = y;
            pg.z = r;
        }
        self.rl = S::wide_total(flow);
        self.abs = abs_sum.total();
    }

    /// Its segments' state from the model's (rounded to the lane type).
    fn load(&mut self, st: &State) {
        let base = self.first * S::W;
        for seg in self.segments.clone() {
            let (Some(src), Some(dst)) = (st.groups.get(seg / lanes::W), self.groups.get_mut((seg - base) / S::W))
            else {
                continue;
            };
            let (k, l) = (seg % lanes::W, seg % S::W);
            for c in 0..STATES {
                dst.q[c].set_lane(l, src.q[c][k]);
            }
            dst.p.set_lane(l, src.p[k]);
            dst.nl.set_lane(l, src.nl[k]);
            dst.nstar_h2.set_lane(l, src.nstar_h2[k]);
        }
    }

    /// Its segments' state into the model's (exactly).
    fn store(&self, st: &mut State) {
        let base = self.first * S::W;
        for seg in self.segments.clone() {
            let (Some(dst), Some(src)) = (st.groups.get_mut(seg / lanes::W), self.groups.get((seg - base) / S::W))
            else {
                continue;
            };
            let (k, l) = (seg % lanes::W, seg % S::W);
            for c in 0..STATES {
                dst.q[c][k] = src.q[c].lane(l);
            }
            dst.p[k] = src.p.lane(l);
            dst.nl[k] = src.nl.lane(l);
            dst.nstar_h2[k] = src.nstar_h2.lane(l);
        }
    }

    /// Sets values below `S::FLUSH` to zero.
    fn flush_tiny(&mut self) {
        for g in &mut self.groups {
            for x in g.q.iter_mut().chain([&mut g.p, &mut g.nl, &mut g.nstar_h2]) {
                for l in 0..S::W {
                    if x.lane(l).abs() < S::FLUSH {
                        x.set_lane(l, 0.0);
                    }
                }
            }
        }
    }
}

/// One direction of the exchange: a sequence number and three values, on cache lines of its
/// own so that the two threads' lines do not share.
///
/// The values of step `k` go to slot `k mod 2`. A writer posts `k + 1` only after it has read
/// the reader's post `k`, which the reader makes after it has read the writer's `k - 1`; so a
/// writer is at most one post ahead of its reader and never overwrites a slot still unread.
#[repr(align(128))]
#[derive(Default)]
struct Mailbox {
    seq: AtomicU64,
    slots: [[AtomicU64; 3]; 2],
}

impl Mailbox {
    /// Posts `values` as number `seq`.
    fn post(&self, seq: u64, values: [f64; 3]) {
        for (a, v) in self.slots[(seq % 2) as usize].iter().zip(values) {
            a.store(v.to_bits(), Ordering::Relaxed);
        }
        self.seq.store(seq, Ordering::Release);
    }

    /// Waits until number `seq` (or the one after it) is posted and returns the values of
    /// `seq`, or `None` on [`ABORT`] or when `gone()` says the other side will never post.
    /// Spins, yielding the core now and then.
    fn wait(&self, seq: u64, spins_before_yield: u32, gone: impl Fn() -> bool) -> Option<[f64; 3]> {
        let mut spins = 0u32;
        loop {
            let posted = self.seq.load(Ordering::Acquire);
            if posted == ABORT {
                return None;
            }
            if posted >= seq {
                let slot = &self.slots[(seq % 2) as usize];
                return Some(slot.each_ref().map(|a| f64::from_bits(a.load(Ordering::Relaxed))));
            }
            spins += 1;
            if spins.is_multiple_of(spins_before_yield) {
                if gone() {
                    return None;
                }
                std::thread::yield_now();
            } else {
                std::hint::spin_loop();
            }
        }
    }
}

/// A block's frame buffer as the two threads write it: row `j` of output `k` at
/// `ptr[k] + j · stride`, each thread only in its own half's segments.
#[derive(Debug, Clone, Copy)]
struct Rows<T> {
    ptr: [*mut T; 5],
    stride: usize,
    capacity: usize,
}

// SAFETY: the pointers are used only between `Split::begin_block` and the end of that block,
// while the caller's `&mut Frames` is borrowed by `Cochlea::step_block`, and each thread forms
// slices of its own half's segments only (see `Rows::part`).
#[allow(unsafe_code)]
unsafe impl<T: Send> Send for Rows<T> {}

impl<T: Sample> Rows<T> {
    /// Segments `range` of row `j` of the five outputs (bounds checked).
    ///
    /// # Safety
    ///
    /// The frames must be alive and not otherwise borrowed while the slices live, and no other
    /// live slice may cover any of these values. Each half asks only for its own segments,
    /// which do not overlap the other's, each row once, and the block ends (the worker done)
    /// before `Cochlea::step_block` returns and the frames can be borrowed again.
    #[allow(unsafe_code)]
    unsafe fn part<'a>(self, j: usize, range: &Range<usize>) -> [&'a mut [T]; 5] {
        assert!(j < self.capacity && range.start <= range.end && range.end <= self.stride, "frame row out of range");
        let start = j * self.stride + range.start;
        let len = range.end - range.start;
        // SAFETY: in bounds (checked above; each output holds `stride · capacity` values), and
        // exclusive by the caller's contract.
        self.ptr.map(|p| unsafe { std::slice::from_raw_parts_mut(p.add(start), len) })
    }
}

/// A block's frames in either number type (the worker is not generic over it).
#[derive(Debug, Clone, Copy)]
enum AnyRows {
    F64(Rows<f64>),
    F32(Rows<f32>),
}

impl AnyRows {
    /// `frames` if `T` is f64 or f32 (the frame types the model supports).
    fn of<T: Sample>(frames: &mut Frames<T>) -> Option<Self> {
        fn cast<T, U>(p: [*mut T; 5]) -> [*mut U; 5] {
            p.map(<*mut T>::cast)
        }
        let (ptr, stride, capacity) = frames.raw_parts();
        if TypeId::of::<T>() == TypeId::of::<f64>() {
            Some(Self::F64(Rows { ptr: cast(ptr), stride, capacity }))
        } else if TypeId::of::<T>() == TypeId::of::<f32>() {
            Some(Self::F32(Rows { ptr: cast(ptr), stride, capacity }))
        } else {
            None
        }
    }
}

/// One block for the worker.
#[derive(Debug, Clone, Copy)]
struct Job {
    /// The block's number (the worker reports it done under it).
    block: u64,
    /// Steps in the block.
    len: usize,
    boltzmann: bool,
    /// Start from the state alone (`Some(U)`: the helicotrema flow the pending step would
    /// have used, m³/s), and whether this is the model's first step.
    fresh: Option<f64>,
    first: bool,
    /// Steps since rest at the block's start.
    steps: u64,
    rows: AnyRows,
}

/// What the two threads share.
struct Shared<S: Simd> {
    /// Base → apex: `a`, the base half's part of the helicotrema flow (or the whole flow at a
    /// block's first step), unused.
    to_apex: Mailbox,
    /// Apex → base: `b`, the apex half's RL flow and `|p|` sum of its previous step.
    to_base: Mailbox,
    /// The worker's end of a block (`seq` = the block's number): its RL flow, `|p|` sum and
    /// the helicotrema flow of its last step.
    done: Mailbox,
    job: Mutex<Option<Job>>,
    /// Blocks posted (the worker spins on it before parking).
    posted: AtomicU64,
    apex: Mutex<Half<S>>,
    shutdown: AtomicBool,
    /// Spins before a wait yields the CPU.
    spins: u32,
}

impl<S: Simd> Shared<S> {
    fn apex(&self) -> MutexGuard<'_, Half<S>> {
        self.apex.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// The interface of the two halves: `c`, `d` and `1 / (1 - c d)`.
#[derive(Debug, Clone, Copy)]
struct Interface {
    c: f64,
    d: f64,
    inv_det: f64,
}

impl Interface {
    /// `p_{m-1}` from the two halves' `a` and `b`.
    #[inline(always)]
    fn base_side(&self, a: f64, b: f64) -> f64 {
        (-self.c).mul_add(b, a) * self.inv_det
    }
}

/// The constants the worker needs besides its half.
#[derive(Debug, Clone, Copy)]
struct Constants {
    iface: Interface,
    h: f64,
    apex: Apex,
}

/// The trapezoidal kernel on two threads (see the module's documentation).
pub(crate) struct Split<S: Simd> {
    base: Half<S>,
    shared: Arc<Shared<S>>,
    worker: Option<JoinHandle<()>>,
    constants: Constants,
    /// The block being stepped, if any: its number, rows and whether it started fresh.
    block: Option<(u64, AnyRows)>,
    blocks: u64,
    fresh: bool,
}

impl<S: Simd> Split<S> {
    /// The kernel for `locals` and the pressure matrix `t` (as [`super::trapezoidal::Trapezoidal::new`]),
    /// with the worker thread started.
    pub(crate) fn new(
        locals: &[Local],
        t: &Tridiagonal,
        h: f64,
        apex_weight: f64,
        flow_weights: &[f64],
    ) -> Result<Self, ModelError> {
        let n = locals.len();
        let groups = groups_of::<S>(n);
        let np = groups * S::W;
        // The base half's thread also runs the caller's per-step work (the input, the stapes,
        // the flows), so it gets slightly fewer groups: with an even split the worker waited
        // in about a tenth of its profile samples, the caller in a thirtieth.
        let split = (groups * 12 / 25).max(1);
        // The halves meet at a group boundary; the apex half holds the helicotrema row.
        let m = split * S::W;
        if m >= n {
            return Err(ModelError::TooFewSegmentsToSplit { segments: n });
        }
        let (update, modified) = update_groups::<S>(locals, t, h, flow_weights)?;
        let (down, up) = chains::<S>(&modified, np).ok_or(ModelError::SingularPressure)?;
        // The base half substitutes with LU (apex → base) and eliminates with LU (base →
        // apex); the apex half substitutes with UL (base → apex) and eliminates with UL.
        let base_dir = (0..split).map(|g| DirGroup { eliminate: down[g].eliminate, ..up[g] }).collect::<Vec<_>>();
        let apex_dir = (split..groups)
            .map(|g| DirGroup { eliminate: up[g].eliminate, zeta: S::default(), ..down[g] })
            .collect::<Vec<_>>();
        let iface = interface(&modified, m).ok_or(ModelError::SingularPressure)?;
        let half = |first: usize, update: Vec<UpdateGroup<S>>, dir: Vec<DirGroup<S>>, segments: Range<usize>| {
            let len = update.len();
            Half {
                update,
                dir,
                pending: vec![PendingGroup::default(); len],
                groups: vec![StateGroup::default(); len],
                first,
                segments,
                rl: 0.0,
                abs: 0.0,
                arch: Arch::new(),
            }
        };
        let mut update = update;
        let apex_update = update.split_off(split);
        let base = half(0, update, base_dir, 0..m);
        let apex_half = half(split, apex_update, apex_dir, m..n);
        let constants =
            Constants { iface, h, apex: Apex { weight: apex_weight, group: (n - 1) / S::W, lane: (n - 1) % S::W } };
        let shared = Arc::new(Shared {
            to_apex: Mailbox::default(),
            to_base: Mailbox::default(),
            done: Mailbox::default(),
            job: Mutex::new(None),
            posted: AtomicU64::new(0),
            apex: Mutex::new(apex_half),
            shutdown: AtomicBool::new(false),
            spins: match std::thread::available_parallelism() {
                Ok(n) if n.get() >= 2 => SPINS_BEFORE_YIELD,
                _ => 1,
            },
        });
        let theirs = Arc::clone(&shared);
        let worker = std::thread::Builder::new()
            .name("cochlea-apex".into())
            .spawn(move || work(&theirs, constants))
            .map_err(|e| ModelError::Thread { reason: e.to_string() })?;
        Ok(Self { base, shared, worker: Some(worker), constants, block: None, blocks: 0, fresh: true })
    }

    /// Bytes one step moves through the caches on each thread (as the one-thread kernel's,
    /// for half the groups, plus the inward pass's second read and write of the pending
    /// fluid rows).
    pub(crate) fn bytes_per_step(&self, out_bytes: usize) -> usize {
        let per_group = std::mem::size_of::<UpdateGroup<S>>()
            + std::mem::size_of::<DirGroup<S>>()
            + 2 * (2 * std::mem::size_of::<S>())
            + 2 * std::mem::size_of::<PendingGroup<S>>()
            + 2 * std::mem::size_of::<S>()
            + 5 * S::W * out_bytes;
        self.base.update.len() * per_group
    }

    /// Loads the model's state into both halves; the next block starts from it alone.
    pub(crate) fn load(&mut self, st: &State) {
        self.base.load(st);
        self.shared.apex().load(st);
        self.fresh = true;
    }

    /// Stores both halves' state into the model's (between blocks).
    pub(crate) fn store(&self, st: &mut State) {
        self.base.store(st);
        self.shared.apex().store(st);
    }

    /// Sets tiny values of the base half to zero (the worker flushes its own at the same
    /// steps).
    pub(crate) fn flush_tiny(&mut self) {
        self.base.flush_tiny();
    }

    /// The pressure of the first segment, Pa.
    pub(crate) fn base_pressure(&self) -> f64 {
        self.base.groups.first().map_or(0.0, |g| g.p.lane(0))
    }

    fn worker_gone(&self) -> bool {
        self.worker.as_ref().is_none_or(JoinHandle::is_finished)
    }

    /// Starts a block of `len` steps into `frames` on the worker. `steps`: steps since rest;
    /// `flow_prev`: the helicotrema flow one step before the current time (m³/s), which a
    /// fresh start needs. `Err` if the worker is gone or `T` is not f64 or f32.
    pub(crate) fn begin_block<T: Sample>(
        &mut self,
        frames: &mut Frames<T>,
        len: usize,
        boltzmann: bool,
        steps: u64,
        flow_prev: f64,
    ) -> Result<(), WorkerLost> {
        let rows = AnyRows::of(frames).ok_or(WorkerLost)?;
        if self.worker_gone() {
            return Err(WorkerLost);
        }
        self.blocks += 1;
        let fresh = self.fresh.then_some(flow_prev);
        // The worker is idle (the last block ended with its `done`): reset the step numbers.
        self.shared.to_apex.seq.store(0, Ordering::Relaxed);
        self.shared.to_base.seq.store(0, Ordering::Relaxed);
        let job = Job { block: self.blocks, len, boltzmann, fresh, first: steps == 0, steps, rows };
        *self.shared.job.lock().unwrap_or_else(PoisonError::into_inner) = Some(job);
        self.shared.posted.store(self.blocks, Ordering::Release);
        if let Some(w) = &self.worker {
            w.thread().unpark();
        }
        if self.fresh {
            let first = steps == 0;
            let apex = self.constants.apex.term(0.0);
            let (h, base) = (self.constants.h, &mut self.base);
            base.arch.dispatch(
                #[inline(always)]
                || base.prepare::<true>(boltzmann, first, h, apex),
            );
            self.fresh = false;
        }
        self.block = Some((self.blocks, rows));
        Ok(())
    }

    /// Step `j` of the block (the base half, with the exchange): `source0` is the stapes term
    /// of fluid row 0 at the new time (Pa/m²), `flow` the helicotrema flow the step uses as
    /// the caller knows it (m³/s: exact at a block's first step, else the stapes' part plus
    /// the base half's RL part that this function returned the step before). Returns the base
    /// half's RL part of the new flow (m³/s), `Ok(None)` if the new pressure diverged (the
    /// apex half's is seen a step late, or at the block's end).
    pub(crate) fn step(
        &mut self,
        j: usize,
        boltzmann: bool,
        keep: bool,
        source0: f64,
        flow: f64,
    ) -> Result<Option<f64>, WorkerLost> {
        let Some((_, rows)) = self.block else { return Err(WorkerLost) };
        let seq = j as u64 + 1;
        let Constants { iface, h, .. } = self.constants;
        let range = self.base.segments.start..self.base.groups.len() * S::W;
        // a = (z_{m-1} + s0 ζ_{m-1}) / u_{m-1}: the last lane of the last group.
        let a = {
            let (Some(pg), Some(d)) = (self.base.pending.last(), self.base.dir.last()) else { return Err(WorkerLost) };
            let l = S::W - 1;
            source0.mul_add(d.zeta.lane(l), pg.z.lane(l)) * d.inv.lane(l)
        };
        self.shared.to_apex.post(seq, [a, flow, 0.0]);
        let worker = self.worker.as_ref();
        let gone = || worker.is_none_or(JoinHandle::is_finished);
        let Some([b, _, apex_abs]) = self.shared.to_base.wait(seq, self.shared.spins, gone) else {
            return Err(WorkerLost);
        };
        if apex_abs.is_nan() || apex_abs >= DIVERGED_PRESSURE_PA {
            return Ok(None);
        }
        let p_m = (-iface.d).mul_add(iface.base_side(a, b), b);
        let none = self.constants.apex.term(0.0);
        let base = &mut self.base;
        // SAFETY (of `part`): the base half's segments of row `j`, once; the worker writes only
        // the apex half's, and the block ends before the frames are borrowed again.
        #[allow(unsafe_code)]
        let ok = match rows {
            AnyRows::F64(r) => base.step_base(boltzmann, keep, source0, p_m, h, none, unsafe { r.part(j, &range) }),
            AnyRows::F32(r) => base.step_base(boltzmann, keep, source0, p_m, h, none, unsafe { r.part(j, &range) }),
        };
        Ok(ok.then_some(base.rl))
    }

    /// Ends the block: waits for the worker, then returns its last step's RL flow (m³/s) and
    /// the helicotrema flow that step used, or `Ok(None)` if the apex half diverged. `abort`:
    /// the base half stopped early (the worker stops at its next exchange).
    pub(crate) fn end_block(&mut self, abort: bool) -> Result<Option<(f64, f64)>, WorkerLost> {
        let Some((block, _)) = self.block.take() else { return Ok(Some((0.0, 0.0))) };
        if abort {
            self.shared.to_apex.seq.store(ABORT, Ordering::Release);
            self.fresh = true;
        }
        let worker = self.worker.as_ref();
        let gone = || worker.is_none_or(JoinHandle::is_finished);
        let Some([rl, abs, flow]) = self.shared.done.wait(block, self.shared.spins, gone) else {
            return Err(WorkerLost);
        };
        Ok((abs < DIVERGED_PRESSURE_PA).then_some((rl, flow)))
    }
}

impl<S: Simd> Half<S> {
    /// One step of the base half after the exchange: outward (apex → base) with `p_m`, then
    /// the next elimination inward. False if its pressure diverged.
    #[allow(clippy::too_many_arguments)]
    fn step_base<T: Sample>(
        &mut self,
        boltzmann: bool,
        keep: bool,
        source0: f64,
        p_m: f64,
        h: f64,
        none: ApexTerm,
        out: [&mut [T]; 5],
    ) -> bool {
        let arch = self.arch;
        arch.dispatch(
            #[inline(always)]
            || {
                match (boltzmann, keep) {
                    (true, true) => self.substitute::<T, false, true, true>(source0, p_m, h, out),
                    (true, false) => self.substitute::<T, false, true, false>(source0, p_m, h, out),
                    (false, true) => self.substitute::<T, false, false, true>(source0, p_m, h, out),
                    (false, false) => self.substitute::<T, false, false, false>(source0, p_m, h, out),
                }
                self.eliminate::<true>(none);
            },
        );
        self.abs < DIVERGED_PRESSURE_PA
    }

    /// One step of the apex half after the exchange: outward (base → apex) with `p_{m-1}`,
    /// then the next elimination inward with the helicotrema term `apex`.
    fn step_apex<T: Sample>(
        &mut self,
        boltzmann: bool,
        keep: bool,
        p_m1: f64,
        h: f64,
        apex: ApexTerm,
        out: [&mut [T]; 5],
    ) {
        let arch = self.arch;
        arch.dispatch(
            #[inline(always)]
            || {
                match (boltzmann, keep) {
                    (true, true) => self.substitute::<T, true, true, true>(0.0, p_m1, h, out),
                    (true, false) => self.substitute::<T, true, true, false>(0.0, p_m1, h, out),
                    (false, true) => self.substitute::<T, true, false, true>(0.0, p_m1, h, out),
                    (false, false) => self.substitute::<T, true, false, false>(0.0, p_m1, h, out),
                }
                self.eliminate::<false>(apex);
            },
        );
    }
}

/// Ends a block if the caller unwinds in the middle of it (a bug, not an input): the worker is
/// told to stop and waited for (at most a second), so that it writes no frame the caller's
/// unwinding may free. Does nothing otherwise.
pub(crate) struct BlockGuard {
    shared: Arc<dyn Abort>,
    block: u64,
}

/// A block that can be stopped from outside the kernel.
trait Abort: Send + Sync {
    /// Tells the worker to stop block `block` and waits (at most `limit`) until it has.
    fn abort_and_wait(&self, block: u64, limit: std::time::Duration);
}

impl<S: Simd> Abort for Shared<S> {
    fn abort_and_wait(&self, block: u64, limit: std::time::Duration) {
        self.to_apex.seq.store(ABORT, Ordering::Release);
        let start = std::time::Instant::now();
        let _ = self.done.wait(block, self.spins, || start.elapsed() > limit);
    }
}

impl Drop for BlockGuard {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.shared.abort_and_wait(self.block, std::time::Duration::from_secs(1));
        }
    }
}

impl<S: Simd> Split<S> {
    /// The guard of the block being stepped (see [`BlockGuard`]).
    pub(crate) fn guard(&self) -> Option<BlockGuard> {
        let (block, _) = self.block?;
        let shared: Arc<dyn Abort> = self.shared.clone();
        Some(BlockGuard { shared, block })
    }
}

impl<S: Simd> Drop for Split<S> {
    fn drop(&mut self) {
        if self.block.is_some() {
            let _ = self.end_block(true);
        }
        self.shared.shutdown.store(true, Ordering::Release);
        if let Some(w) = self.worker.take() {
            w.thread().unpark();
            let _ = w.join();
        }
    }
}

/// The worker: waits for blocks and steps the apex half through them.
fn work<S: Simd>(shared: &Shared<S>, k: Constants) {
    let mut seen = 0;
    loop {
        let idle = std::time::Instant::now();
        let mut spins = 0u32;
        while shared.posted.load(Ordering::Acquire) == seen {
            if shared.shutdown.load(Ordering::Acquire) {
                return;
            }
            spins = spins.wrapping_add(1);
            if !spins.is_multiple_of(256) || idle.elapsed() < SPIN_BEFORE_PARK {
                std::hint::spin_loop();
            } else {
                std::thread::park_timeout(std::time::Duration::from_millis(50));
            }
        }
        seen = shared.posted.load(Ordering::Acquire);
        let Some(job) = shared.job.lock().unwrap_or_else(PoisonError::into_inner).take() else { continue };
        let mut half = shared.apex();
        let (rl, abs, flow) = match job.rows {
            AnyRows::F64(rows) => run_block(&mut half, &job, rows, shared, k),
            AnyRows::F32(rows) => run_block(&mut half, &job, rows, shared, k),
        };
        drop(half);
        shared.done.post(job.block, [rl, abs, flow]);
    }
}

/// The apex half through one block; returns its last RL flow, `|p|` sum and the helicotrema
/// flow its last step used.
fn run_block<S: Simd, T: Sample>(
    half: &mut Half<S>,
    job: &Job,
    rows: Rows<T>,
    shared: &Shared<S>,
    k: Constants,
) -> (f64, f64, f64) {
    let range = half.segments.start..(half.first + half.groups.len()) * S::W;
    let mut flow = 0.0;
    if let Some(prev) = job.fresh {
        let (arch, apex) = (half.arch, k.apex.term(prev));
        arch.dispatch(
            #[inline(always)]
            || half.prepare::<false>(job.boltzmann, job.first, k.h, apex),
        );
        half.rl = 0.0;
        half.abs = 0.0;
    }
    for j in 0..job.len {
        let seq = j as u64 + 1;
        // b = z'_m / u'_m: the first lane of the first group.
        let b = match (half.pending.first(), half.dir.first()) {
            (Some(pg), Some(d)) => pg.z.lane(0) * d.inv.lane(0),
            _ => f64::NAN,
        };
        shared.to_base.post(seq, [b, half.rl, half.abs]);
        let gone = || shared.shutdown.load(Ordering::Acquire);
        let Some([a, base_flow, _]) = shared.to_apex.wait(seq, shared.spins, gone) else { break };
        // At a block's first step the caller's flow is the whole; later it lacks this half's.
        flow = if j == 0 { base_flow } else { base_flow + half.rl };
        let p_m1 = k.iface.base_side(a, b);
        let keep = j + 1 == job.len;
        // SAFETY (of `part`): the apex half's segments of row `j`, once; the caller writes only
        // the base half's and waits for this block's end before it lends the frames again.
        #[allow(unsafe_code)]
        let out = unsafe { rows.part(j, &range) };
        half.step_apex(job.boltzmann, keep, p_m1, k.h, k.apex.term(flow), out);
        if (job.steps + j as u64 + 1).is_multiple_of(FLUSH_INTERVAL_STEPS) {
            half.flush_tiny();
        }
    }
    (half.rl, half.abs, flow)
}

/// The interface constants of the halves meeting between rows `m - 1` and `m` of `t`:
/// `c = T_{m-1,m} / u_{m-1}` with the LU pivots (base → apex), `d = T_{m,m-1} / u'_m` with
/// the UL pivots (apex → base). `None` on a zero pivot or `1 - c d = 0`.
fn interface(t: &Tridiagonal, m: usize) -> Option<Interface> {
    let n = t.len();
    let mut u = t.diag[0];
    for i in 1..m {
        u = t.diag[i] - t.sub[i] / u * t.sup[i - 1];
    }
    let c = t.sup[m - 1] / u;
    let mut v = t.diag[n - 1];
    for i in (m..n - 1).rev() {
        v = t.diag[i] - t.sup[i] / v * t.sub[i + 1];
    }
    let d = t.sub[m] / v;
    let inv_det = 1.0 / (1.0 - c * d);
    (c.is_finite() && d.is_finite() && inv_det.is_finite()).then_some(Interface { c, d, inv_det })
}
