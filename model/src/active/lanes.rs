//! Segments in groups of [`W`] lanes ("array of structures of arrays"), so that one pointer
//! reaches every coefficient of a group and each arithmetic line of the kernels becomes one
//! SIMD instruction. Vectors of segment values are padded to a multiple of `W` with zeros.
//!
//! [`Simd`] abstracts the group over its number type: eight f64 ([`Lane`], the model's own
//! precision: one 512-bit register with AVX-512, two 256-bit halves with AVX2) or sixteen f32
//! ([`Lane32`], the opt-in single-precision kernel: likewise one 512-bit register or two
//! 256-bit halves). The width is the same on every CPU, so the results do not depend on the
//! instruction set.

use super::micromechanics::{Local, STATES, U_O, U_R, V, XI_O, XI_R};

/// Lanes per f64 group: eight f64 fill one AVX-512 register. Measured with `corti bench
/// active` (docs/active-model.md, "Eight f64 lanes with AVX-512"): on a Zen 5 core with
/// AVX-512 the Boltzmann step is 1.28–1.36× faster than with four lanes; where a group is two
/// AVX2 halves it is 0–20 % slower than four lanes were (the same core without AVX-512; on a
/// Zen 3 core the same within the noise).
pub(crate) const W: usize = 8;

/// `W` segment values.
pub(crate) type Lane = [f64; W];

/// `[e(0), e(1), …, e(n-1)]` as a plain loop. Unlike `std::array::from_fn` (whose closure is
/// not always inlined) it stays inside the SIMD-dispatched kernels, so every `mul_add` there
/// compiles to one FMA instruction.
macro_rules! array {
    ($n:expr, |$i:ident| $e:expr) => {{
        let mut out = [Default::default(); $n];
        for $i in 0..$n {
            out[$i] = $e;
        }
        out
    }};
}
pub(crate) use array;

/// Groups needed for `n` segments.
pub(crate) fn groups(n: usize) -> usize {
    n.div_ceil(W)
}

/// `n` rounded up to whole groups.
pub(crate) fn padded(n: usize) -> usize {
    groups(n) * W
}

/// Writes a lane group into an output row chunk of `W` values, converting.
#[inline(always)]
pub(crate) fn put<T: super::frames::Sample>(out: &mut [T], x: &Lane) {
    for (o, v) in out.iter_mut().zip(x) {
        *o = T::from_f64(*v);
    }
}

/// `a * b + c` lane by lane (fused).
#[inline(always)]
pub(crate) fn fma(a: &Lane, b: &Lane, c: &Lane) -> Lane {
    array!(W, |l| a[l].mul_add(b[l], c[l]))
}

/// Sixteen f32 segment values: the group of the single-precision kernel. Measured with the
/// fused pass that visits groups by index (docs/active-model.md, "Sixteen f32 lanes"): on a
/// Zen 5 core with AVX-512 the Boltzmann step is about 1.25× faster than with eight lanes
/// in a 256-bit register; with AVX2 (two halves) it is as fast as eight.
pub(crate) type Lane32 = [f32; 16];

/// A group of segment values in one SIMD register, as the trapezoidal kernel needs it. Every
/// method is a few lane-by-lane operations that compile to single instructions inside the
/// kernels' SIMD dispatch.
pub(crate) trait Simd: Copy + Default + PartialEq + std::fmt::Debug + Send + Sync + 'static {
    /// Lanes per group.
    const W: usize;
    /// `log2(W)`: the steps of a parallel scan over a group.
    const LOG2_W: usize;
    /// Magnitudes below this are stored as zero (they would be subnormal, which is slow, or
    /// are negligible against every value they meet).
    const TINY: f64;
    /// State values below this magnitude are flushed to zero every
    /// [`FLUSH_INTERVAL_STEPS`](super::FLUSH_INTERVAL_STEPS) steps.
    const FLUSH: f64;
    /// The Boltzmann constants of one group.
    type Met: Copy + Default + std::fmt::Debug + Send + Sync;
    /// The `LOG2_W` weight groups of a parallel scan over a group.
    type Steps: Copy + Default + std::fmt::Debug + Send + Sync + AsRef<[Self]> + AsMut<[Self]>;
    /// `W` f64 values: a running sum over groups kept in f64 in both kernels (the
    /// helicotrema flow's: the RL's volume velocities cancel along the wave).
    type Wide: Copy + Default + std::fmt::Debug + Send + Sync;
    /// All lanes `x`.
    fn splat(x: f64) -> Self;
    /// The group of the first `W` values of `v` (rounded to the lane type; tiny ones zero).
    fn from_f64s(v: &[f64]) -> Self;
    /// `self + b`.
    fn add(self, b: Self) -> Self;
    /// `self * b`.
    fn mul(self, b: Self) -> Self;
    /// `self * b + c`, fused.
    fn fma(self, b: Self, c: Self) -> Self;
    /// `|self|`.
    fn abs(self) -> Self;
    /// Lanes moved `by` places in the order of a pass (towards the higher lanes if `DOWN`),
    /// zeros shifted in.
    fn shift<const DOWN: bool>(self, by: usize) -> Self;
    /// The last lane in the order of a pass (the highest if `DOWN`), as f64.
    fn edge<const DOWN: bool>(self) -> f64;
    /// Sum of the lanes, f64.
    fn total(self) -> f64;
    /// Lane `l` as f64.
    fn lane(&self, l: usize) -> f64;
    /// Sets lane `l` to `v` (rounded to the lane type).
    fn set_lane(&mut self, l: usize, v: f64);
    /// Writes the lanes into `W` output values.
    fn put<T: super::frames::Sample>(self, out: &mut [T]);
    /// `acc + w · self`, lane by lane in f64, fused (exact products in both kernels).
    fn accumulate(self, w: Self, acc: Self::Wide) -> Self::Wide;
    /// Sum of the lanes of `acc`.
    fn wide_total(acc: Self::Wide) -> f64;
    /// The Boltzmann constants of `locals` in groups (padding lanes zero).
    fn mets(locals: &[Local]) -> Vec<Self::Met>;
    /// The Boltzmann remainder `g/Ct (I(z) - z)` (V/s) of the RL displacement `xi_r` (m) and
    /// velocity `u_r` (m/s).
    fn remainder(met: &Self::Met, xi_r: Self, u_r: Self) -> Self;
}

macro_rules! simd_ops {
    ($t:ty, $w:expr) => {
        #[inline(always)]
        fn splat(x: f64) -> Self {
            [x as $t; $w]
        }
        fn from_f64s(v: &[f64]) -> Self {
            array!($w, |l| if v[l].abs() < Self::TINY { 0.0 } else { v[l] as $t })
        }
        #[inline(always)]
        fn add(self, b: Self) -> Self {
            array!($w, |l| self[l] + b[l])
        }
        #[inline(always)]
        fn mul(self, b: Self) -> Self {
            array!($w, |l| self[l] * b[l])
        }
        #[inline(always)]
        fn fma(self, b: Self, c: Self) -> Self {
            array!($w, |l| self[l].mul_add(b[l], c[l]))
        }
        #[inline(always)]
        fn abs(self) -> Self {
            array!($w, |l| self[l].abs())
        }
        #[inline(always)]
        fn shift<const DOWN: bool>(self, by: usize) -> Self {
            if DOWN {
                array!($w, |l| if l >= by { self[l - by] } else { 0.0 })
            } else {
                array!($w, |l| if l + by < $w { self[l + by] } else { 0.0 })
            }
        }
        #[inline(always)]
        fn edge<const DOWN: bool>(self) -> f64 {
            f64::from(if DOWN { self[$w - 1] } else { self[0] })
        }
        #[inline(always)]
        fn lane(&self, l: usize) -> f64 {
            f64::from(self[l])
        }
        #[inline(always)]
        fn set_lane(&mut self, l: usize, v: f64) {
            self[l] = v as $t;
        }
        #[inline(always)]
        fn total(self) -> f64 {
            self.iter().map(|&x| f64::from(x)).sum()
        }
        #[inline(always)]
        fn put<T: super::frames::Sample>(self, out: &mut [T]) {
            for (o, v) in out.iter_mut().zip(self) {
                *o = T::from_f64(f64::from(v));
            }
        }
        #[inline(always)]
        fn accumulate(self, w: Self, acc: [f64; $w]) -> [f64; $w] {
            array!($w, |l| f64::from(w[l]).mul_add(f64::from(self[l]), acc[l]))
        }
        #[inline(always)]
        fn wide_total(acc: [f64; $w]) -> f64 {
            acc.iter().sum()
        }
    };
}

impl Simd for Lane {
    const W: usize = 8;
    const LOG2_W: usize = 3;
    const TINY: f64 = 1e-280;
    const FLUSH: f64 = super::FLUSH_BELOW;
    type Met = MetGroup;
    type Steps = [Self; 3];
    type Wide = [f64; 8];
    simd_ops!(f64, 8);
    fn mets(locals: &[Local]) -> Vec<MetGroup> {
        MetGroup::all(locals)
    }
    #[inline(always)]
    fn remainder(met: &MetGroup, xi_r: Self, u_r: Self) -> Self {
        met.remainder(&xi_r, &u_r)
    }
}

/// The Boltzmann of one single-precision group, written so that f32 suffices: the remainder
/// `g/Ct (I - z) = G2 · ((I - z) / Is)(d)` (V/s) of the deflection `d = z / Is = a1 xi_r +
/// a2 u_r`, the bracket computed without cancellation by [`super::met::remainder_f32`].
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct MetGroup32 {
    /// `alpha_d / Is` (1/m) and `alpha_v / Is` (s/m).
    pub a1: Lane32,
    pub a2: Lane32,
    /// `p0` and `1/2 - p0`.
    pub p0: Lane32,
    pub half_minus_p0: Lane32,
    /// `G2 = g Is / Ct` (V/s).
    pub g2: Lane32,
}

impl Simd for Lane32 {
    const W: usize = 16;
    const LOG2_W: usize = 4;
    const TINY: f64 = 1e-30;
    const FLUSH: f64 = super::FLUSH_BELOW_F32 as f64;
    type Met = MetGroup32;
    type Steps = [Self; 4];
    type Wide = [f64; 16];
    simd_ops!(f32, 16);
    fn mets(locals: &[Local]) -> Vec<MetGroup32> {
        let mut out = vec![MetGroup32::default(); groups_of::<Self>(locals.len())];
        for (i, l) in locals.iter().enumerate() {
            let (g, k) = (&mut out[i / Self::W], i % Self::W);
            let b = &l.boltzmann;
            g.a1[k] = (l.alpha_d * b.inv_is) as f32;
            g.a2[k] = (l.alpha_v * b.inv_is) as f32;
            g.p0[k] = b.p0 as f32;
            g.half_minus_p0[k] = (0.5 - b.p0) as f32;
            g.g2[k] = (l.met_gain / b.inv_is) as f32;
        }
        out
    }
    #[inline(always)]
    fn remainder(met: &MetGroup32, xi_r: Self, u_r: Self) -> Self {
        array!(16, |l| {
            let d = met.a1[l].mul_add(xi_r[l], met.a2[l] * u_r[l]);
            met.g2[l] * super::met::remainder_f32(d, met.p0[l], met.half_minus_p0[l])
        })
    }
}

/// Groups of `S` needed for `n` segments.
pub(crate) fn groups_of<S: Simd>(n: usize) -> usize {
    n.div_ceil(S::W)
}

/// The dynamic values of one group of segments. `p` and `nl` come first: they are what a
/// trapezoidal step inside a block stores, and in f64 they share one 64-byte cache line.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(C)]
pub(crate) struct StateGroup<S: Simd = Lane> {
    /// Pressure, Pa.
    pub p: S,
    /// Boltzmann remainder `n = g (I(z) - z) / (C + Cg)` (V/s) now.
    pub nl: S,
    /// `q = (xi_r m, u_r m/s, xi_o m, u_o m/s, V volts)`.
    pub q: [S; STATES],
    /// The trapezoidal kernel's extrapolated remainder for the next step,
    /// `(h/2) (3/2 n_n - 1/2 n_{n-1})` (V); zero at rest.
    pub nstar_h2: S,
}

/// The Boltzmann remainder of one group in folded constants:
/// `y = a1 xi_r + a2 u_r + y0` (the Boltzmann argument, `a1 = alpha_d / Is`,
/// `a2 = alpha_v / Is`) and `n = g/Ct (I(z) - z) = G1 sig(y) - G2 y + G3` (V/s) with
/// `G1 = g Imax / Ct`, `G2 = g Is / Ct`, `G3 = g (Is y0 - Imax p0) / Ct`.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct MetGroup {
    pub a1: Lane,
    pub a2: Lane,
    pub y0: Lane,
    pub g1: Lane,
    pub g2: Lane,
    pub g3: Lane,
}

impl MetGroup {
    /// Groups of `locals` (padding lanes are zero: no remainder).
    pub fn all(locals: &[Local]) -> Vec<Self> {
        let mut out = vec![Self::default(); groups(locals.len())];
        for (i, l) in locals.iter().enumerate() {
            let (g, k) = (&mut out[i / W], i % W);
            let b = &l.boltzmann;
            let is = 1.0 / b.inv_is;
            g.a1[k] = l.alpha_d * b.inv_is;
            g.a2[k] = l.alpha_v * b.inv_is;
            g.y0[k] = b.y0;
            g.g1[k] = l.met_gain * b.imax_a;
            g.g2[k] = l.met_gain * is;
            g.g3[k] = l.met_gain * (is * b.y0 - b.imax_a * b.p0);
        }
        out
    }

    /// The remainder `g/Ct (I(z) - z)` in V/s.
    #[inline(always)]
    pub fn remainder(&self, xi_r: &Lane, u_r: &Lane) -> Lane {
        let mut out = [0.0; W];
        for l in 0..W {
            // No clamp needed: `exp` clamps its argument, so sig saturates cleanly at 0 or 1.
            let y = self.a1[l].mul_add(xi_r[l], self.a2[l].mul_add(u_r[l], self.y0[l]));
            let sig = 1.0 / (1.0 + super::met::exp(-y));
            out[l] = self.g1[l].mul_add(sig, (-self.g2[l]).mul_add(y, self.g3[l]));
        }
        out
    }
}

/// The coefficients of one group of segments for the explicit integrators.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct SegmentGroup {
    /// Fluid row `ell`: `ell · q = beta F + rho w a_o`.
    pub ell: [Lane; STATES],
    /// Row `u_r'` of `A`.
    pub ur_row: [Lane; STATES],
    /// `K/M`, `R/M`, `Td/M` (row `u_o'`).
    pub uo_row: [Lane; 3],
    /// `g alpha_d / Ct`, `g alpha_v / Ct`, `-Td / Ct`, `-G / Ct` (row `V'`).
    pub v_row: [Lane; 4],
    /// `1 / m`.
    pub inv_m: Lane,
    /// Weight of the helicotrema flow in the fluid row (only the last segment's is non-zero).
    pub apex: Lane,
    /// The Boltzmann remainder.
    pub met: MetGroup,
}

impl SegmentGroup {
    /// Groups of `locals`, with the helicotrema flow's weight `apex_weight` in the last fluid
    /// row; padding lanes are all zero (and stay at rest).
    pub fn all(locals: &[Local], apex_weight: f64) -> Vec<Self> {
        let mut out = vec![Self::default(); groups(locals.len())];
        if let Some(last) = locals.len().checked_sub(1) {
            out[last / W].apex[last % W] = apex_weight;
        }
        for (i, l) in locals.iter().enumerate() {
            let (g, k) = (&mut out[i / W], i % W);
            for c in 0..STATES {
                g.ell[c][k] = l.ell[c];
                g.ur_row[c][k] = l.a[U_R][c];
            }
            g.uo_row[0][k] = -l.a[U_O][XI_O];
            g.uo_row[1][k] = -l.a[U_O][U_O];
            g.uo_row[2][k] = l.a[U_O][V];
            g.v_row[0][k] = l.a[V][XI_R];
            g.v_row[1][k] = l.a[V][U_R];
            g.v_row[2][k] = l.a[V][U_O];
            g.v_row[3][k] = l.a[V][V];
            g.inv_m[k] = -l.b[U_R];
        }
        for (g, m) in out.iter_mut().zip(MetGroup::all(locals)) {
            g.met = m;
        }
        out
    }
}
