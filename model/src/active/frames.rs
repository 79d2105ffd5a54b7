//! The caller-owned buffer that [`Cochlea::step_block`](super::Cochlea::step_block) fills.

/// Per-step output of the active model, row-major: row `j` holds the `N` segments of the frame
/// after step `j` of the block. Allocate it once and reuse it; stepping never allocates.
#[derive(Debug, Clone, PartialEq)]
pub struct Frames {
    segments: usize,
    capacity: usize,
    len: usize,
    /// `xi_r`, reticular-lamina displacement in metres.
    pub rl_displacement_m: Vec<f64>,
    /// `xi_b = xi_r + xi_o`, basilar-membrane displacement in metres.
    pub bm_displacement_m: Vec<f64>,
    /// `u_r`, reticular-lamina velocity in m/s.
    pub rl_velocity_m_per_s: Vec<f64>,
    /// `V`, OHC receptor potential in volts (relative to rest).
    pub ohc_potential_v: Vec<f64>,
    /// `p = p_SV - p_ST`, trans-partition pressure in pascals.
    pub pressure_pa: Vec<f64>,
}

impl Frames {
    /// A buffer for up to `capacity` steps of a `segments`-segment model.
    pub fn new(segments: usize, capacity: usize) -> Self {
        let n = segments * capacity;
        Self {
            segments,
            capacity,
            len: 0,
            rl_displacement_m: vec![0.0; n],
            bm_displacement_m: vec![0.0; n],
            rl_velocity_m_per_s: vec![0.0; n],
            ohc_potential_v: vec![0.0; n],
            pressure_pa: vec![0.0; n],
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

    fn row(v: &[f64], n: usize, j: usize) -> &[f64] {
        &v[j * n..(j + 1) * n]
    }

    /// RL displacement (m) of frame `j`. Panics if `j >= capacity()`.
    pub fn rl_displacement(&self, j: usize) -> &[f64] {
        Self::row(&self.rl_displacement_m, self.segments, j)
    }

    /// BM displacement (m) of frame `j`.
    pub fn bm_displacement(&self, j: usize) -> &[f64] {
        Self::row(&self.bm_displacement_m, self.segments, j)
    }

    /// RL velocity (m/s) of frame `j`.
    pub fn rl_velocity(&self, j: usize) -> &[f64] {
        Self::row(&self.rl_velocity_m_per_s, self.segments, j)
    }

    /// OHC potential (V) of frame `j`.
    pub fn ohc_potential(&self, j: usize) -> &[f64] {
        Self::row(&self.ohc_potential_v, self.segments, j)
    }

    /// Pressure (Pa) of frame `j`.
    pub fn pressure(&self, j: usize) -> &[f64] {
        Self::row(&self.pressure_pa, self.segments, j)
    }

    /// Mutable rows `j` of the five outputs, for the integrators.
    pub(crate) fn rows_mut(&mut self, j: usize) -> [&mut [f64]; 5] {
        let n = self.segments;
        let r = j * n..(j + 1) * n;
        [
            &mut self.rl_displacement_m[r.clone()],
            &mut self.bm_displacement_m[r.clone()],
            &mut self.rl_velocity_m_per_s[r.clone()],
            &mut self.ohc_potential_v[r.clone()],
            &mut self.pressure_pa[r],
        ]
    }
}
