//! The caller-owned buffer that [`Cochlea::step_block`](super::Cochlea::step_block) fills.

/// The five per-step outputs of the active model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Output {
    /// `xi_r`, reticular-lamina displacement, m.
    RlDisplacement,
    /// `xi_b = xi_r + xi_o`, basilar-membrane displacement, m.
    BmDisplacement,
    /// `u_r`, reticular-lamina velocity, m/s.
    RlVelocity,
    /// `V`, OHC receptor potential (relative to rest), V.
    OhcPotential,
    /// `p = p_SV - p_ST`, trans-partition pressure, Pa.
    Pressure,
}

impl Output {
    /// All outputs, in storage order.
    pub const ALL: [Output; 5] =
        [Output::RlDisplacement, Output::BmDisplacement, Output::RlVelocity, Output::OhcPotential, Output::Pressure];
}

/// The number type of a frame buffer: `f64` (the model's own precision) or `f32` (half the
/// memory traffic; the type of the bulk frames the nodes publish).
pub trait Sample: Copy + Default + PartialEq + std::fmt::Debug + Send + Sync + 'static {
    /// Converts a model value (rounding to nearest for `f32`).
    fn from_f64(x: f64) -> Self;
    /// Converts a value of the single-precision kernel (exactly).
    fn from_f32(x: f32) -> Self;
}

impl Sample for f64 {
    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn from_f32(x: f32) -> Self {
        f64::from(x)
    }
}

impl Sample for f32 {
    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn from_f32(x: f32) -> Self {
        x
    }
}

/// Per-step output of the active model: frame `j` holds the `N` segments of each output after
/// step `j` of the block. Allocate it once and reuse it; stepping never allocates.
///
/// Rows are stored with a stride padded to the model's SIMD lane groups; the accessors return
/// exactly `N` values. `Frames` (f64) is the default; `Frames<f32>` halves the memory traffic.
#[derive(Debug, Clone, PartialEq)]
pub struct Frames<T: Sample = f64> {
    segments: usize,
    stride: usize,
    capacity: usize,
    len: usize,
    data: [Vec<T>; 5],
    /// Per frame: the stapes velocity (m/s) and the ear-canal pressure (Pa).
    stapes: Vec<[f64; 2]>,
}

impl Frames<f64> {
    /// An f64 buffer for up to `capacity` steps of a `segments`-segment model.
    pub fn new(segments: usize, capacity: usize) -> Self {
        Self::with_capacity(segments, capacity)
    }
}

impl Frames<f32> {
    /// An f32 buffer for up to `capacity` steps of a `segments`-segment model.
    pub fn new_f32(segments: usize, capacity: usize) -> Self {
        Self::with_capacity(segments, capacity)
    }
}

impl<T: Sample> Frames<T> {
    /// A buffer for up to `capacity` steps of a `segments`-segment model.
    pub fn with_capacity(segments: usize, capacity: usize) -> Self {
        // Whole groups of either kernel's lane count (8 f64 or 16 f32): a multiple of both.
        let widest = super::lanes::W.max(<super::lanes::Lane32 as super::lanes::Simd>::W);
        let stride = segments.div_ceil(widest) * widest;
        Self {
            segments,
            stride,
            capacity,
            len: 0,
            data: std::array::from_fn(|_| vec![T::default(); stride * capacity]),
            stapes: vec![[0.0; 2]; capacity],
        }
    }

    /// Segments per frame.
    pub fn segments(&self) -> usize {
        self.segments
    }

    /// Frames the buffer can hold.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Frames written by the last block (0 after an error).
    pub fn len(&self) -> usize {
        self.len
    }

    /// True if the last block wrote nothing.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub(crate) fn set_len(&mut self, len: usize) {
        self.len = len.min(self.capacity);
    }

    /// Output `which` of frame `j` (`N` values). Panics if `j >= capacity()`.
    pub fn get(&self, which: Output, j: usize) -> &[T] {
        let start = j * self.stride;
        &self.data[which as usize][start..start + self.segments]
    }

    /// RL displacement (m) of frame `j`.
    pub fn rl_displacement(&self, j: usize) -> &[T] {
        self.get(Output::RlDisplacement, j)
    }

    /// BM displacement (m) of frame `j`.
    pub fn bm_displacement(&self, j: usize) -> &[T] {
        self.get(Output::BmDisplacement, j)
    }

    /// RL velocity (m/s) of frame `j`.
    pub fn rl_velocity(&self, j: usize) -> &[T] {
        self.get(Output::RlVelocity, j)
    }

    /// OHC potential (V) of frame `j`.
    pub fn ohc_potential(&self, j: usize) -> &[T] {
        self.get(Output::OhcPotential, j)
    }

    /// Pressure (Pa) of frame `j`.
    pub fn pressure(&self, j: usize) -> &[T] {
        self.get(Output::Pressure, j)
    }

    /// Stapes velocity (m/s) after step `j`. Panics if `j >= capacity()`.
    pub fn stapes_velocity(&self, j: usize) -> f64 {
        self.stapes[j][0]
    }

    /// Ear-canal pressure (Pa) after step `j`: with the two-port middle ear the probe's
    /// source pressure plus the cochlea's emission, `p_src - K_ec G_me Ast x_s`; with the
    /// other boundaries the source pressure `v_in / 1e-4` alone. Panics if `j >= capacity()`.
    pub fn ear_canal_pressure(&self, j: usize) -> f64 {
        self.stapes[j][1]
    }

    pub(crate) fn set_stapes(&mut self, j: usize, velocity_m_per_s: f64, ear_canal_pa: f64) {
        if let Some(s) = self.stapes.get_mut(j) {
            *s = [velocity_m_per_s, ear_canal_pa];
        }
    }

    /// The five outputs' storage (row `j` of output `k` starts at `ptr[k] + j · stride`),
    /// the stride and the capacity in frames: for the split kernel, whose two threads write
    /// disjoint segment ranges of the same rows.
    pub(crate) fn raw_parts(&mut self) -> ([*mut T; 5], usize, usize) {
        let [a, b, c, d, e] = &mut self.data;
        ([a.as_mut_ptr(), b.as_mut_ptr(), c.as_mut_ptr(), d.as_mut_ptr(), e.as_mut_ptr()], self.stride, self.capacity)
    }

    /// The padded rows `j` of the five outputs, for the integrators.
    pub(crate) fn rows_mut(&mut self, j: usize) -> [&mut [T]; 5] {
        let r = j * self.stride..(j + 1) * self.stride;
        let [a, b, c, d, e] = &mut self.data;
        [&mut a[r.clone()], &mut b[r.clone()], &mut c[r.clone()], &mut d[r.clone()], &mut e[r]]
    }
}

/// Per segment, over a window of steps of single-precision frames: the largest `|xi_r|` (m),
/// `|xi_b|` (m) and `|V|` (V), and the sums of `u_r²` (m²/s²) and `xi_r²` (m²), in f64 (the
/// squares of the smallest f32 values are below f32's range). What the cochlea node's
/// `cochlea/profile` publishes; one fused, SIMD-dispatched pass over each step's rows.
#[derive(Debug, Clone)]
pub struct WindowEnvelope {
    /// `max |xi_r|`, m.
    pub rl_peak_m: Vec<f32>,
    /// `max |xi_b|`, m.
    pub bm_peak_m: Vec<f32>,
    /// `max |V|`, V.
    pub ohc_peak_v: Vec<f32>,
    /// `Σ u_r²`, m²/s².
    pub rl_velocity_sq: Vec<f64>,
    /// `Σ xi_r²`, m².
    pub rl_displacement_sq: Vec<f64>,
    arch: faer::traits::pulp::Arch,
}

impl WindowEnvelope {
    /// An empty window of `segments` segments.
    pub fn new(segments: usize) -> Self {
        Self {
            rl_peak_m: vec![0.0; segments],
            bm_peak_m: vec![0.0; segments],
            ohc_peak_v: vec![0.0; segments],
            rl_velocity_sq: vec![0.0; segments],
            rl_displacement_sq: vec![0.0; segments],
            arch: faer::traits::pulp::Arch::new(),
        }
    }

    /// Empties the window.
    pub fn clear(&mut self) {
        for e in [&mut self.rl_peak_m, &mut self.bm_peak_m, &mut self.ohc_peak_v] {
            e.fill(0.0);
        }
        self.rl_velocity_sq.fill(0.0);
        self.rl_displacement_sq.fill(0.0);
    }

    /// Adds frames `steps` of `frames` (whose segments must be this window's; extra segments
    /// are ignored, missing ones leave their values as they are).
    pub fn add(&mut self, frames: &Frames<f32>, steps: std::ops::Range<usize>) {
        let Self { rl_peak_m, bm_peak_m, ohc_peak_v, rl_velocity_sq, rl_displacement_sq, arch } = self;
        arch.dispatch(
            #[inline(always)]
            || {
                for j in steps {
                    let (xr, xb) = (frames.rl_displacement(j), frames.bm_displacement(j));
                    let (u, v) = (frames.rl_velocity(j), frames.ohc_potential(j));
                    let rows = rl_peak_m
                        .iter_mut()
                        .zip(bm_peak_m.iter_mut())
                        .zip(ohc_peak_v.iter_mut())
                        .zip(rl_velocity_sq.iter_mut().zip(rl_displacement_sq.iter_mut()))
                        .zip(xr.iter().zip(xb).zip(u.iter().zip(v)));
                    for ((((pr, pb), pv), (su, sx)), ((&xr, &xb), (&u, &v))) in rows {
                        *pr = pr.max(xr.abs());
                        *pb = pb.max(xb.abs());
                        *pv = pv.max(v.abs());
                        let (u, x) = (f64::from(u), f64::from(xr));
                        *su += u * u;
                        *sx += x * x;
                    }
                }
            },
        );
    }

    /// `sqrt(Σ / steps)` of one of the sums, as f32.
    pub fn rms(sum: &[f64], steps: u64) -> Vec<f32> {
        let k = 1.0 / steps.max(1) as f64;
        sum.iter().map(|s| (s * k).sqrt() as f32).collect()
    }
}
