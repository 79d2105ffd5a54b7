//! The active electromechanical cochlea of Liu & Neely (2010), "Distortion product emissions
//! from a cochlear model with nonlinear mechanoelectrical transduction in outer hair cells",
//! J. Acoust. Soc. Am. 127(4), 2420–2432, with the parameters of Liu & Neely (2009).
//!
//! A 1-D long-wave fluid couples `N` micromechanical segments; each segment carries an outer
//! hair cell whose piezoelectric motor is driven by its MET current:
//!
//! ```text
//! xi_b = xi_r + xi_o                          BM = reticular lamina (RL) + OHC displacement
//! m xi_b'' + r xi_b' + k xi_b = -p            BM per unit area, p = p_SV - p_ST in Pa
//! M xi_o'' + R xi_o' + K xi_o = Td V          OHC and its load, per cell (piezo d-form)
//! (C + Cg) V' = g I(alpha_d xi_r + alpha_v u_r) - G V - Td u_o     membrane (volts)
//! d/dx (A dp/dx) = -rho w u_r'                fluid, with stapes and helicotrema boundaries
//! ```
//!
//! [`micromechanics`] holds the segment equations, [`pressure`] the fluid, [`met`] the
//! Boltzmann MET, [`linear`] the linearised state matrix, its eigenvalues and a frequency-domain
//! solve. [`Cochlea`] integrates the model in time with RK4 (reference) or the trapezoidal
//! rule with the Boltzmann remainder explicit (IMEX, the fast default).
//!
//! # Example
//! ```
//! use corti_model::active::{Cochlea, CochleaConfig, Frames};
//! let mut cochlea = Cochlea::new(CochleaConfig::default())?;
//! let input = vec![0.0; 100]; // stapes velocity, m/s, one sample per 10 µs step
//! let mut frames = Frames::new(cochlea.segments(), input.len());
//! cochlea.step_block(&input, &mut frames)?;
//! assert_eq!(frames.len(), 100);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod fe_maps;
pub mod frames;
mod lanes;
pub mod linear;
pub mod met;
pub mod micromechanics;
pub mod params;
pub mod pressure;
mod rk4;
pub mod segments;
mod split;
mod trapezoidal;

use serde::{Deserialize, Serialize};

pub use frames::{Frames, Output, Sample, WindowEnvelope};
pub use params::{
    ohc_gain_at, ActiveParams, EarCanal, GainKnot, Helicotrema, Integrator, LogQuadratic, Met, ParamError, Precision,
    Stapes, StapesInput, StapesLoad, Threads, TwoPort,
};

use micromechanics::Local;
use pressure::Tridiagonal;
use segments::Segments;

/// The instruction set the kernels are dispatched to on this CPU (chosen at run time):
/// `avx512` (x86-64-v4: a group of eight f64 or sixteen f32 segments is one 512-bit register), `avx2+fma`
/// (x86-64-v3: two 256-bit halves), or `portable` (the compiler's code for the build
/// target; on x86-64 without AVX2 and FMA every `mul_add` is a correctly rounded software
/// call). The results are the same in each: the groups have the same width everywhere.
pub fn instruction_set() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        use faer::traits::pulp::Arch;
        match Arch::new() {
            Arch::V4(_) => "avx512",
            Arch::V3(_) => "avx2+fma",
            _ => "portable",
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        "portable"
    }
}

/// A pressure magnitude (Pa) no physical stimulus reaches in the cochlea: beyond it the
/// integration is declared diverged.
pub const DIVERGED_PRESSURE_PA: f64 = 1e9;

/// State values below this magnitude are set to zero every [`FLUSH_INTERVAL_STEPS`] steps, so
/// that decaying tails never reach subnormal numbers (which are slow on most CPUs).
pub const FLUSH_BELOW: f64 = 1e-250;
/// Steps between two flushes of tiny state values.
pub const FLUSH_INTERVAL_STEPS: u64 = 256;
/// The single-precision kernel's [`FLUSH_BELOW`]: below f32's resolution (6e-8) of any value
/// a 0 dB SPL stimulus gives at its place (about 1e-13 m, 1e-9 m/s, 1e-4 Pa, 1e-7 V), and far
/// enough above f32's smallest normal number (1.2e-38) that products with the smallest
/// coefficients (3e-14) stay normal while a tail decays between two flushes.
pub const FLUSH_BELOW_F32: f32 = 1e-18;

/// Everything that selects a model: parameters, MET, integrator and input quantity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct CochleaConfig {
    /// Physical and numerical parameters.
    pub params: ActiveParams,
    /// MET current: Boltzmann (default), linear or off (passive).
    pub met: Met,
    /// Time integrator: trapezoidal/IMEX (default) or RK4.
    pub integrator: Integrator,
    /// What the input samples are: stapes displacement, velocity (default) or acceleration.
    pub input: StapesInput,
    /// The trapezoidal kernel's number type: f64 (default) or the opt-in f32.
    pub precision: Precision,
    /// Threads that step the model: one (default) or two (trapezoidal only).
    pub threads: Threads,
}

/// Errors of [`Cochlea::new`] and [`Cochlea::restore`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// A parameter is out of range.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// The pressure matrix has a zero pivot (cannot happen for valid parameters).
    #[error("the pressure matrix is singular at these parameters")]
    SingularPressure,
    /// The trapezoidal update of segment `segment` is singular at this time step.
    #[error("the trapezoidal update of segment {segment} is singular at dt_s = {dt_s}")]
    SingularUpdate {
        /// Segment index from the base.
        segment: usize,
        /// The time step in seconds.
        dt_s: f64,
    },
    /// The single-precision kernel exists for the trapezoidal integrator only.
    #[error("precision f32 needs integrator trapezoidal (got {integrator})")]
    PrecisionNeedsTrapezoidal {
        /// The configured integrator.
        integrator: &'static str,
    },
    /// Two threads need the trapezoidal integrator.
    #[error("threads 2 needs integrator trapezoidal (got {integrator})")]
    ThreadsNeedTrapezoidal {
        /// The configured integrator.
        integrator: &'static str,
    },
    /// Too few segments to give each of two threads a group of its own.
    #[error("threads 2 needs more segments than one SIMD lane group (got {segments})")]
    TooFewSegmentsToSplit {
        /// Segments of the model.
        segments: usize,
    },
    /// The worker thread could not be started.
    #[error("the cochlea's worker thread could not be started: {reason}")]
    Thread {
        /// What the system said.
        reason: String,
    },
    /// The two-port's ossicular gain could not be normalised (the cochlea's linear
    /// frequency solve failed at 1 kHz).
    #[error("two_port.ossicular_gain: the normalisation to 1e-4 (m/s)/Pa at 1 kHz failed: {reason}")]
    Normalisation {
        /// What the solve said.
        reason: String,
    },
    /// A saved state does not fit this model.
    #[error("saved state has {found} segments, the model has {expected}")]
    StateMismatch {
        /// Segments of the model.
        expected: usize,
        /// Segments of the state.
        found: usize,
    },
}

/// Errors of [`Cochlea::step_block`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// An input sample is NaN or infinite. Nothing was stepped: the state is as before.
    #[error("input sample {index} of the block is {value}: stapes input must be finite")]
    NonFiniteInput {
        /// Index of the first bad sample in the block.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// The output buffer cannot hold the block. Nothing was stepped.
    #[error(
        "output buffer holds {capacity} frames of {segments} segments; the block needs {needed} frames of {expected}"
    )]
    OutputTooSmall {
        /// Frames the block needs.
        needed: usize,
        /// Frames the buffer holds.
        capacity: usize,
        /// Segments of the model.
        expected: usize,
        /// Segments per frame of the buffer.
        segments: usize,
    },
    /// The worker thread of a two-thread model stopped (a bug). The model has been reset to
    /// rest; the frames of this block are not valid.
    #[error("the cochlea's worker thread stopped; the model was reset to rest")]
    WorkerLost,
    /// The solution grew without bound (unstable parameters or time step). The model has been
    /// reset to rest; the frames of this block are not valid.
    #[error("the model diverged at step {step} of the block (|p| > {DIVERGED_PRESSURE_PA} Pa or not finite); it was reset to rest")]
    Diverged {
        /// Step index within the block.
        step: usize,
    },
}

/// The complete dynamic state of a [`Cochlea`]: save it with [`Cochlea::state`] and put it
/// back with [`Cochlea::restore`] (for instance between independent streams).
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// Number of segments (the groups are padded beyond it with segments at rest).
    pub(crate) segments: usize,
    /// The segments' dynamic values, in groups of lanes.
    pub(crate) groups: Vec<lanes::StateGroup>,
    /// Last two raw input samples (for the differentiators).
    pub(crate) input_hist: [f64; 2],
    /// Stapes acceleration at the current time, m/s².
    pub(crate) a_st: f64,
    /// Stapes velocity at the current time, m/s (with the middle-ear load; 0 when rigid).
    pub(crate) stapes_v: f64,
    /// Stapes displacement at the current time, m (a state of the two-port only; 0 otherwise).
    pub(crate) stapes_x: f64,
    /// Input velocity `v_in` at the current time, m/s (the input integrated or differentiated).
    pub(crate) v_in: f64,
    /// Volume velocity through the helicotrema, m³/s (0 without its resistance).
    pub(crate) helicotrema_u: f64,
    /// Its value one step earlier, m³/s: what the trapezoidal kernel's pending step used.
    pub(crate) helicotrema_u_prev: f64,
    /// Steps taken since rest.
    pub(crate) steps: u64,
}

impl State {
    /// At rest.
    fn rest(n: usize) -> Self {
        Self {
            segments: n,
            groups: vec![lanes::StateGroup::default(); lanes::groups(n)],
            input_hist: [0.0; 2],
            a_st: 0.0,
            stapes_v: 0.0,
            stapes_x: 0.0,
            v_in: 0.0,
            helicotrema_u: 0.0,
            helicotrema_u_prev: 0.0,
            steps: 0,
        }
    }

    /// Back to rest in place.
    fn set_rest(&mut self) {
        self.groups.fill(lanes::StateGroup::default());
        self.input_hist = [0.0; 2];
        self.a_st = 0.0;
        self.stapes_v = 0.0;
        self.stapes_x = 0.0;
        self.v_in = 0.0;
        self.helicotrema_u = 0.0;
        self.helicotrema_u_prev = 0.0;
        self.steps = 0;
    }

    /// Steps taken since rest.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    fn component(&self, f: impl Fn(&lanes::StateGroup) -> &lanes::Lane) -> Vec<f64> {
        self.groups.iter().flat_map(|g| *f(g)).take(self.segments).collect()
    }

    /// RL displacement `xi_r` of every segment, m.
    pub fn rl_displacement_m(&self) -> Vec<f64> {
        self.component(|g| &g.q[micromechanics::XI_R])
    }

    /// OHC potential `V` of every segment, V.
    pub fn ohc_potential_v(&self) -> Vec<f64> {
        self.component(|g| &g.q[micromechanics::V])
    }

    /// Stapes velocity, m/s (the input velocity itself for a rigid stapes).
    pub fn stapes_velocity_m_per_s(&self) -> f64 {
        self.stapes_v
    }

    /// Stapes displacement, m (the two-port's; 0 for the other boundaries).
    pub fn stapes_displacement_m(&self) -> f64 {
        self.stapes_x
    }

    /// Pressure of every segment, Pa.
    pub fn pressure_pa(&self) -> Vec<f64> {
        self.component(|g| &g.p)
    }

    /// True if every value is finite and the pressure is below [`DIVERGED_PRESSURE_PA`].
    fn is_sane(&self) -> bool {
        self.groups.iter().all(|g| {
            g.q.iter().flatten().all(|x| x.is_finite())
                && g.p.iter().all(|x| x.abs() < DIVERGED_PRESSURE_PA)
                && g.nl.iter().all(|x| x.is_finite())
        })
    }

    /// Sets values below [`FLUSH_BELOW`] to zero.
    fn flush_tiny(&mut self) {
        for g in &mut self.groups {
            for x in g.q.iter_mut().chain([&mut g.p, &mut g.nl, &mut g.nstar_h2]).flatten() {
                if x.abs() < FLUSH_BELOW {
                    *x = 0.0;
                }
            }
        }
    }
}

enum Kernel {
    Trapezoidal(trapezoidal::Trapezoidal<lanes::Lane>),
    /// The single-precision kernel and its own copy of the segments' state (the model's
    /// [`State`] is brought up to date at the end of every block).
    Single(Box<Single>),
    /// The trapezoidal kernel on two threads, f64 or f32; it holds its own copy of the
    /// state (stored into the model's at the end of every block).
    Split(Box<split::Split<lanes::Lane>>),
    Split32(Box<split::Split<lanes::Lane32>>),
    Explicit(rk4::Explicit),
}

impl Kernel {
    /// One trapezoidal step (of either precision, on one thread or two) of the segments
    /// `groups` (the f64 state; the single-precision and two-thread kernels step their own
    /// copy) into row `j` of `out`, storing the whole state if `keep`
    /// ([`trapezoidal::Trapezoidal::step`]). Returns the RL's part of the helicotrema flow
    /// (m³/s; a two-thread kernel's base half's part, the rest comes at the block's end), or
    /// `None` on divergence; the explicit kernels are stepped elsewhere and report divergence
    /// here.
    #[allow(clippy::too_many_arguments)]
    fn trapezoidal_step<T: Sample>(
        &mut self,
        groups: &mut [lanes::StateGroup],
        clock: trapezoidal::Clock,
        boltzmann: bool,
        source0: f64,
        keep: bool,
        out: &mut Frames<T>,
        j: usize,
    ) -> Result<Option<f64>, split::WorkerLost> {
        Ok(match self {
            Kernel::Trapezoidal(t) => t.step(groups, clock, boltzmann, source0, keep, out.rows_mut(j)),
            Kernel::Single(single) => {
                single.kernel.step(&mut single.groups, clock, boltzmann, source0, keep, out.rows_mut(j))
            }
            Kernel::Split(s) => s.step(j, boltzmann, keep, source0, clock.flow)?,
            Kernel::Split32(s) => s.step(j, boltzmann, keep, source0, clock.flow)?,
            Kernel::Explicit(_) => None,
        })
    }

    /// Starts a block of a two-thread kernel (nothing for the others).
    fn begin_block<T: Sample>(
        &mut self,
        out: &mut Frames<T>,
        len: usize,
        boltzmann: bool,
        st: &State,
    ) -> Result<(), split::WorkerLost> {
        match self {
            Kernel::Split(s) => s.begin_block(out, len, boltzmann, st.steps, st.helicotrema_u_prev),
            Kernel::Split32(s) => s.begin_block(out, len, boltzmann, st.steps, st.helicotrema_u_prev),
            _ => Ok(()),
        }
    }

    /// Sets tiny values of the state to zero: the model's, or the kernel's own copy.
    fn flush_tiny(&mut self, st: &mut State) {
        match self {
            Kernel::Single(single) => single.flush_tiny(),
            Kernel::Split(s) => s.flush_tiny(),
            Kernel::Split32(s) => s.flush_tiny(),
            _ => st.flush_tiny(),
        }
    }

    /// Stores the kernel's own copy of the state, if it keeps one, into the model's.
    fn store(&self, st: &mut State) {
        match self {
            Kernel::Single(single) => single.store(st),
            Kernel::Split(s) => s.store(st),
            Kernel::Split32(s) => s.store(st),
            _ => {}
        }
    }

    /// The unwinding guard of a two-thread kernel's block (none for the others).
    fn block_guard(&self) -> Option<split::BlockGuard> {
        match self {
            Kernel::Split(s) => s.guard(),
            Kernel::Split32(s) => s.guard(),
            _ => None,
        }
    }

    /// Ends a block of a two-thread kernel: the apex half's RL flow of the last step and the
    /// helicotrema flow that step used, `Ok(None)` if the apex half diverged (`Ok(Some)` of
    /// nothing for the other kernels). `abort`: the block stopped early.
    fn end_block(&mut self, abort: bool) -> Result<Option<Option<(f64, f64)>>, split::WorkerLost> {
        match self {
            Kernel::Split(s) => s.end_block(abort).map(Some),
            Kernel::Split32(s) => s.end_block(abort).map(Some),
            _ => Ok(Some(None)),
        }
    }

    /// The pressure of the first segment, Pa.
    fn base_pressure(&self, groups: &[lanes::StateGroup]) -> f64 {
        match self {
            Kernel::Single(single) => single.groups.first().map_or(0.0, |g| f64::from(g.p[0])),
            Kernel::Split(s) => s.base_pressure(),
            Kernel::Split32(s) => s.base_pressure(),
            _ => groups.first().map_or(0.0, |g| g.p[0]),
        }
    }
}

struct Single {
    kernel: trapezoidal::Trapezoidal<lanes::Lane32>,
    groups: Vec<lanes::StateGroup<lanes::Lane32>>,
}

impl Single {
    /// Copies the f64 state into the f32 groups (rounding).
    fn load(&mut self, st: &State) {
        for (i, g) in self.groups.iter_mut().enumerate() {
            for l in 0..<lanes::Lane32 as lanes::Simd>::W {
                let seg = <lanes::Lane32 as lanes::Simd>::W * i + l;
                let Some(src) = st.groups.get(seg / lanes::W) else { continue };
                let k = seg % lanes::W;
                for c in 0..micromechanics::STATES {
                    g.q[c][l] = src.q[c][k] as f32;
                }
                g.p[l] = src.p[k] as f32;
                g.nl[l] = src.nl[k] as f32;
                g.nstar_h2[l] = src.nstar_h2[k] as f32;
            }
        }
    }

    /// Copies the f32 groups into the f64 state (exactly).
    fn store(&self, st: &mut State) {
        for (i, g) in self.groups.iter().enumerate() {
            for l in 0..<lanes::Lane32 as lanes::Simd>::W {
                let seg = <lanes::Lane32 as lanes::Simd>::W * i + l;
                let Some(dst) = st.groups.get_mut(seg / lanes::W) else { continue };
                let k = seg % lanes::W;
                for c in 0..micromechanics::STATES {
                    dst.q[c][k] = f64::from(g.q[c][l]);
                }
                dst.p[k] = f64::from(g.p[l]);
                dst.nl[k] = f64::from(g.nl[l]);
                dst.nstar_h2[k] = f64::from(g.nstar_h2[l]);
            }
        }
    }

    /// Sets values below [`FLUSH_BELOW_F32`] to zero.
    fn flush_tiny(&mut self) {
        for g in &mut self.groups {
            for x in g.q.iter_mut().chain([&mut g.p, &mut g.nl, &mut g.nstar_h2]).flatten() {
                if x.abs() < FLUSH_BELOW_F32 {
                    *x = 0.0;
                }
            }
        }
    }
}

/// The active cochlea, ready to step.
pub struct Cochlea {
    config: CochleaConfig,
    segments: Segments,
    locals: Vec<Local>,
    pressure: Tridiagonal,
    kernel: Kernel,
    state: State,
    /// `-rho Ast / dx`: the stapes source of fluid row 0 per unit stapes acceleration.
    stapes_source: f64,
    /// The middle-ear load of the stapes, if it is not rigid.
    stapes: Option<StapesLoad>,
    /// The helicotrema's resistance, if it has one.
    helicotrema: Option<Helicotrema>,
    /// `w_i dx` per lane (m²; 0 in the padding): the RL's volume velocity weights.
    flow_weights: Vec<lanes::Lane>,
    /// `-A R_f Ast / dx`, the viscous term of fluid row 0 per unit stapes velocity.
    viscous_source: f64,
}

impl std::fmt::Debug for Cochlea {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Cochlea").field("config", &self.config).field("steps", &self.state.steps).finish()
    }
}

impl Cochlea {
    /// Validates the configuration and precomputes everything the steps need.
    pub fn new(config: CochleaConfig) -> Result<Self, ModelError> {
        let p = &config.params;
        p.validate()?;
        let segments = Segments::new(p);
        let locals = Local::all(p, &segments, config.met);
        let pressure = Tridiagonal::pressure(p, &segments);
        let stapes_source = -p.fluid_density_kg_per_m3 * p.stapes_area_m2 / p.dx_m();
        let viscous_source = p.stapes_viscous_source();
        let stapes = p.stapes_load(ossicular_gain(&config)?);
        let helicotrema = p.helicotrema();
        let apex_weight = helicotrema.map_or(0.0, |h| h.source_per_flow);
        // With the middle-ear load the stapes acceleration depends on p(0) at the same time
        // (`a = c0 + c1 p(0)`), which moves `-s c1` onto the diagonal of fluid row 0.
        let loaded = |c1: f64| {
            let mut t = pressure.clone();
            t.diag[0] -= stapes_source * c1;
            t
        };
        let flow_weight = |i: usize| segments.width_m.get(i).map_or(0.0, |w| w * p.dx_m());
        let kernel = match config.integrator {
            Integrator::Trapezoidal => {
                let t = match stapes {
                    Some(s) => {
                        // s_0 = source a + viscous v, both affine in p(0).
                        let (c1, d1) = stapes_trapezoidal(&s, p.dt_s);
                        let mut t = loaded(c1);
                        t.diag[0] -= viscous_source * d1;
                        t
                    }
                    None => pressure.clone(),
                };
                let weights: Vec<f64> = (0..segments.len()).map(flow_weight).collect();
                match (config.precision, config.threads) {
                    (Precision::F64, Threads::Two) => {
                        Kernel::Split(Box::new(split::Split::new(&locals, &t, p.dt_s, apex_weight, &weights)?))
                    }
                    (Precision::F32, Threads::Two) => {
                        Kernel::Split32(Box::new(split::Split::new(&locals, &t, p.dt_s, apex_weight, &weights)?))
                    }
                    (Precision::F64, Threads::One) => {
                        Kernel::Trapezoidal(trapezoidal::Trapezoidal::new(&locals, &t, p.dt_s, apex_weight, &weights)?)
                    }
                    (Precision::F32, Threads::One) => {
                        let kernel = trapezoidal::Trapezoidal::new(&locals, &t, p.dt_s, apex_weight, &weights)?;
                        let groups = lanes::groups_of::<lanes::Lane32>(segments.len());
                        Kernel::Single(Box::new(Single { kernel, groups: vec![lanes::StateGroup::default(); groups] }))
                    }
                }
            }
            Integrator::Rk4 | Integrator::ForwardEuler => {
                if config.precision == Precision::F32 {
                    return Err(ModelError::PrecisionNeedsTrapezoidal { integrator: config.integrator.as_str() });
                }
                if config.threads == Threads::Two {
                    return Err(ModelError::ThreadsNeedTrapezoidal { integrator: config.integrator.as_str() });
                }
                let t = match stapes {
                    Some(s) => loaded(-s.area_m2 / s.mass_kg),
                    None => pressure.clone(),
                };
                Kernel::Explicit(rk4::Explicit::new(
                    lanes::SegmentGroup::all(&locals, apex_weight),
                    &t,
                    config.integrator,
                )?)
            }
        };
        let state = State::rest(segments.len());
        let flow_weights = (0..lanes::groups(segments.len()))
            .map(|g| std::array::from_fn(|l| flow_weight(g * lanes::W + l)))
            .collect();
        Ok(Self {
            config,
            segments,
            locals,
            pressure,
            kernel,
            state,
            stapes_source,
            stapes,
            helicotrema,
            flow_weights,
            viscous_source,
        })
    }

    /// The configuration this model was built with.
    pub fn config(&self) -> &CochleaConfig {
        &self.config
    }

    /// Number of segments `N`.
    pub fn segments(&self) -> usize {
        self.segments.len()
    }

    /// Per-segment parameters (place `x_m` of each cell centre, maps).
    pub fn segment_table(&self) -> &Segments {
        &self.segments
    }

    /// Each segment's linear system.
    pub fn locals(&self) -> &[Local] {
        &self.locals
    }

    /// The pressure operator.
    pub fn pressure_matrix(&self) -> &Tridiagonal {
        &self.pressure
    }

    /// Time step in seconds.
    pub fn dt_s(&self) -> f64 {
        self.config.params.dt_s
    }

    /// Bytes one trapezoidal step inside a block moves through the caches into frames of `T`
    /// (coefficients, pressure and remainder, the pending step and the outputs), or `None`
    /// for the explicit integrators. At N = 700 this is about 0.34 MB in f64 and 0.19 MB in
    /// f32: more than an L1 cache holds, so
    /// every step streams it from L2, and that bandwidth can bind before the FMA chains do
    /// (`corti bench active` prints the rate).
    pub fn streamed_bytes_per_step<T: Sample>(&self) -> Option<usize> {
        let out = std::mem::size_of::<T>();
        match &self.kernel {
            Kernel::Trapezoidal(k) => Some(k.bytes_per_step(out)),
            Kernel::Single(s) => Some(s.kernel.bytes_per_step(out)),
            Kernel::Split(s) => Some(s.bytes_per_step(out)),
            Kernel::Split32(s) => Some(s.bytes_per_step(out)),
            Kernel::Explicit(_) => None,
        }
    }

    /// The current state (clone it to save it).
    pub fn state(&self) -> &State {
        &self.state
    }

    /// Puts back a saved state (of a model with the same configuration). Allocates nothing.
    pub fn restore(&mut self, state: &State) -> Result<(), ModelError> {
        let n = self.segments();
        if state.segments != n {
            return Err(ModelError::StateMismatch { expected: n, found: state.segments });
        }
        // Field by field: a derived `clone_from` would allocate.
        self.state.groups.copy_from_slice(&state.groups);
        self.state.input_hist = state.input_hist;
        self.state.a_st = state.a_st;
        self.state.stapes_v = state.stapes_v;
        self.state.stapes_x = state.stapes_x;
        self.state.v_in = state.v_in;
        self.state.helicotrema_u = state.helicotrema_u;
        self.state.helicotrema_u_prev = state.helicotrema_u_prev;
        self.state.steps = state.steps;
        self.invalidate_caches();
        Ok(())
    }

    /// Returns the model to rest (zero state, zero input history). Allocates nothing.
    pub fn reset(&mut self) {
        self.state.set_rest();
        self.invalidate_caches();
    }

    fn invalidate_caches(&mut self) {
        match &mut self.kernel {
            Kernel::Explicit(_) => {}
            Kernel::Trapezoidal(t) => t.invalidate(),
            Kernel::Single(single) => {
                single.kernel.invalidate();
                single.load(&self.state);
            }
            Kernel::Split(s) => s.load(&self.state),
            Kernel::Split32(s) => s.load(&self.state),
        }
    }

    /// The stapes load the model steps with (`None` for a rigid stapes), the two-port's
    /// ossicular gain resolved.
    pub fn stapes_load(&self) -> Option<&StapesLoad> {
        self.stapes.as_ref()
    }

    /// The ear-canal pressure at the current time, Pa: with the two-port
    /// `p_ec = p_src - K_ec G_me Ast x_s` (the source pressure `p_src = v_in / 1e-4` and what
    /// the cochlea sends back), otherwise the source pressure alone (no reverse path).
    pub fn ear_canal_pressure_pa(&self) -> f64 {
        let source = self.state.v_in / crate::stimulus::STAPES_VELOCITY_PER_PA;
        match self.stapes.and_then(|s| s.ear_canal) {
            Some(e) => e.pressure_per_displacement_pa_per_m.mul_add(-self.state.stapes_x, source),
            None => source,
        }
    }

    /// The volume velocity through the helicotrema, m³/s, from volume conservation: what the
    /// stapes pushes in and the reticular lamina does not take up,
    /// `U = Ast v_st + Σ w_i u_r,i dx` (the fluid is driven by the RL).
    ///
    /// `rl` is the sum's RL part if a trapezoidal kernel computed it in its step; the
    /// explicit kernels' is summed here from the state.
    fn helicotrema_flow(&self, rl: Option<f64>) -> f64 {
        let rl = rl.unwrap_or_else(|| {
            // Unfused: outside the kernels' SIMD dispatch `mul_add` is a library call.
            let mut acc = [0.0; lanes::W];
            for (g, w) in self.state.groups.iter().zip(&self.flow_weights) {
                for l in 0..lanes::W {
                    acc[l] += w[l] * g.q[micromechanics::U_R][l];
                }
            }
            acc.iter().sum::<f64>()
        });
        self.config.params.stapes_area_m2.mul_add(self.state.stapes_v, rl)
    }

    /// Converts one raw input sample to the input velocity (m/s) and acceleration (m/s²),
    /// and shifts the history. The velocity of an acceleration input is its trapezoidal
    /// integral.
    #[inline]
    fn input_motion(&mut self, sample: f64) -> (f64, f64) {
        let h = self.config.params.dt_s;
        let [u1, u2] = self.state.input_hist;
        let (v, a) = match self.config.input {
            StapesInput::Acceleration => ((0.5 * h).mul_add(u1 + sample, self.state.v_in), sample),
            StapesInput::Velocity => (sample, (sample - u1) / h),
            StapesInput::Displacement => ((sample - u1) / h, (sample - 2.0 * u1 + u2) / (h * h)),
        };
        self.state.input_hist = [sample, u1];
        (v, a)
    }

    /// Steps the model once per input sample and writes frame `j` (the state after sample `j`)
    /// into row `j` of `out`. Input samples are stapes displacement (m), velocity (m/s) or
    /// acceleration (m/s²) as the configuration says, one per `dt_s`.
    ///
    /// `out` may hold f64 ([`Frames::new`]) or f32 ([`Frames::new_f32`]) values. Allocates
    /// nothing. Bad input leaves the state untouched; divergence resets the model.
    pub fn step_block<T: Sample>(&mut self, input: &[f64], out: &mut Frames<T>) -> Result<(), StepError> {
        out.set_len(0);
        if let Some((index, &value)) = input.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(StepError::NonFiniteInput { index, value });
        }
        let n = self.segments();
        if out.capacity() < input.len() || out.segments() != n {
            return Err(StepError::OutputTooSmall {
                needed: input.len(),
                capacity: out.capacity(),
                expected: n,
                segments: out.segments(),
            });
        }
        let boltzmann = self.config.met == Met::Boltzmann;
        let last = input.len().saturating_sub(1);
        if self.kernel.begin_block(out, input.len(), boltzmann, &self.state).is_err() {
            self.reset();
            return Err(StepError::WorkerLost);
        }
        // Stops the worker should anything below panic: it must not write into frames freed
        // by the unwinding.
        let _guard = self.kernel.block_guard();
        // Why the block stopped early, if it did.
        let mut stopped = None;
        for (j, &sample) in input.iter().enumerate() {
            // The trapezoidal kernels store the whole state at the block's last step only.
            match self.step_one(j, sample, j == last, boltzmann, out) {
                Ok(true) => {}
                Ok(false) => {
                    stopped = Some(StepError::Diverged { step: j });
                    break;
                }
                Err(split::WorkerLost) => {
                    stopped = Some(StepError::WorkerLost);
                    break;
                }
            }
            if self.state.steps.is_multiple_of(FLUSH_INTERVAL_STEPS) {
                self.kernel.flush_tiny(&mut self.state);
            }
        }
        if let Some(e) = self.end_block(stopped, last) {
            self.reset();
            return Err(e);
        }
        self.kernel.store(&mut self.state);
        if !self.state.is_sane() {
            self.reset();
            return Err(StepError::Diverged { step: input.len().saturating_sub(1) });
        }
        out.set_len(input.len());
        Ok(())
    }

    /// Step `j` of a block, sample `sample`, into row `j` of `out` (the whole state stored if
    /// `keep`): the input's motion, the stapes, the kernel and the helicotrema flow.
    /// `Ok(false)` if the step diverged.
    #[inline]
    fn step_one<T: Sample>(
        &mut self,
        j: usize,
        sample: f64,
        keep: bool,
        boltzmann: bool,
        out: &mut Frames<T>,
    ) -> Result<bool, split::WorkerLost> {
        let h = self.config.params.dt_s;
        let v_prev = self.state.v_in;
        let (v_next, a_in) = self.input_motion(sample);
        self.state.v_in = v_next;
        let clock = trapezoidal::Clock {
            steps: self.state.steps,
            flow: self.state.helicotrema_u,
            flow_prev: self.state.helicotrema_u_prev,
        };
        let groups = &mut self.state.groups;
        // Whether the step stayed finite, and the RL's helicotrema flow if the kernel
        // summed it.
        let (ok, rl) = match (&mut self.kernel, &self.stapes) {
            (Kernel::Explicit(e), stapes) => {
                let drive = rk4::Drive {
                    source: self.stapes_source,
                    viscous: self.viscous_source,
                    a_next: a_in,
                    v_prev,
                    v_next,
                    h,
                };
                (Ok(e.step(&mut self.state, boltzmann, &drive, stapes.as_ref(), out.rows_mut(j))), None)
            }
            (kernel, None) => {
                let s0 = self.stapes_source.mul_add(a_in, self.viscous_source * v_next);
                let rl = kernel.trapezoidal_step(groups, clock, boltzmann, s0, keep, out, j);
                self.state.a_st = a_in;
                self.state.stapes_v = v_next;
                (rl.map(|r| r.is_some()), rl.ok().flatten())
            }
            (kernel, Some(s)) => {
                // The trapezoidal rule for `m v' = f v_in - r v - k x - Ast p0`, `x' = v`:
                // v_{n+1} = d0 + d1 p0_{n+1} and a_{n+1} = c0 + c1 p0_{n+1}.
                let (c1, d1) = stapes_trapezoidal(s, h);
                let (m, r, k, f, ast) =
                    (s.mass_kg, s.resistance_n_s_per_m, s.stiffness_n_per_m, s.drive_n_s_per_m, s.area_m2);
                let (v0, x0) = (self.state.stapes_v, self.state.stapes_x);
                let quarter_hhk = 0.25 * h * h * k;
                let p0 = kernel.base_pressure(groups);
                let forcing = 0.5 * h * (f * (v_prev + v_next) - 2.0 * k * x0 - ast * p0);
                let d0 = ((m - 0.5 * h * r - quarter_hhk) * v0 + forcing) / (m + 0.5 * h * r + quarter_hhk);
                let c0 = (f * v_next - (r + 0.5 * h * k) * d0 - k * (0.5 * h).mul_add(v0, x0)) / m;
                let s0 = self.stapes_source.mul_add(c0, self.viscous_source * d0);
                let rl = kernel.trapezoidal_step(groups, clock, boltzmann, s0, keep, out, j);
                let p0 = kernel.base_pressure(groups);
                let v1 = d0 + d1 * p0;
                if k != 0.0 {
                    self.state.stapes_x = (0.5 * h).mul_add(v0 + v1, x0);
                }
                self.state.stapes_v = v1;
                self.state.a_st = c0 + c1 * p0;
                (rl.map(|r| r.is_some()), rl.ok().flatten())
            }
        };
        out.set_stapes(j, self.state.stapes_v, self.ear_canal_pressure_pa());
        if self.helicotrema.is_some() {
            self.state.helicotrema_u_prev = self.state.helicotrema_u;
            self.state.helicotrema_u = self.helicotrema_flow(rl);
        }
        self.state.steps += 1;
        ok
    }

    /// A two-thread kernel's end of the block (nothing for the others): waits for the apex
    /// half and brings the helicotrema flows up to date with its part. Returns why the block
    /// failed: `stopped` (the base half's reason, if it stopped early), the worker's loss, or
    /// the apex half's divergence at step `last`.
    fn end_block(&mut self, stopped: Option<StepError>, last: usize) -> Option<StepError> {
        match self.kernel.end_block(stopped.is_some()) {
            Err(split::WorkerLost) => Some(StepError::WorkerLost),
            Ok(None) => stopped.or(Some(StepError::Diverged { step: last })),
            Ok(Some(Some((rl, flow)))) if stopped.is_none() => {
                if self.helicotrema.is_some() {
                    self.state.helicotrema_u_prev = flow;
                    self.state.helicotrema_u += rl;
                }
                None
            }
            Ok(Some(_)) => stopped,
        }
    }
}

/// The trapezoidal rule for the loaded stapes (`m v' = f v_in - r v - k x - Ast p0`):
/// `c1`, the weight of the new `p(0)` in the new stapes acceleration,
/// `(-(r + h k / 2) d1 - Ast) / m` (m/s² per Pa), and `d1`, its weight in the new stapes
/// velocity, `-h Ast / (2 (m + h r / 2 + h² k / 4))` (m/s per Pa).
fn stapes_trapezoidal(s: &StapesLoad, h: f64) -> (f64, f64) {
    let (m, r, k, ast) = (s.mass_kg, s.resistance_n_s_per_m, s.stiffness_n_per_m, s.area_m2);
    let d1 = -0.5 * h * ast / (m + 0.5 * h * r + 0.25 * h * h * k);
    let c1 = (-(r + 0.5 * h * k) * d1 - ast) / m;
    (c1, d1)
}

/// `G_me` of the configuration's two-port: its own value, or normalised so that the forward
/// transfer `|v_s / p_ec| = G_me / |Z_me + Z_c|` at 1 kHz is 1e-4 (m/s)/Pa, with `Z_c` the
/// cochlea's linearised input impedance (per unit area). 0 for the other boundaries.
fn ossicular_gain(config: &CochleaConfig) -> Result<f64, ModelError> {
    let p = &config.params;
    if p.stapes != Stapes::TwoPort {
        return Ok(0.0);
    }
    if let Some(g) = p.two_port.ossicular_gain {
        return Ok(g);
    }
    let f = NORMALISATION_FREQUENCY_HZ;
    let omega = 2.0 * std::f64::consts::PI * f;
    let zc = linear::input_impedance(config, f).map_err(|e| ModelError::Normalisation { reason: e.to_string() })?
        * p.stapes_area_m2;
    let (re, im) = p.two_port.oval_window_impedance(omega);
    Ok(crate::stimulus::STAPES_VELOCITY_PER_PA * ((re + zc.re).powi(2) + (im + zc.im).powi(2)).sqrt())
}

/// Where the two-port's forward transfer is normalised to the flat middle ear's, Hz.
pub const NORMALISATION_FREQUENCY_HZ: f64 = 1000.0;

#[cfg(test)]
mod tests {
    use super::*;

    /// Decaying tails never reach subnormal numbers: values below `FLUSH_BELOW` are set to zero
    /// every `FLUSH_INTERVAL_STEPS` steps.
    #[test]
    fn tiny_values_are_flushed_before_they_become_subnormal() {
        for integrator in [Integrator::Trapezoidal, Integrator::Rk4] {
            let mut c = Cochlea::new(CochleaConfig { integrator, ..Default::default() }).unwrap();
            let mut s = c.state().clone();
            for g in &mut s.groups {
                g.q = [[1e-260; lanes::W]; 5];
            }
            c.restore(&s).unwrap();
            let mut frames = Frames::new(c.segments(), FLUSH_INTERVAL_STEPS as usize);
            c.step_block(&vec![0.0; FLUSH_INTERVAL_STEPS as usize], &mut frames).unwrap();
            let all =
                c.state().groups.iter().flat_map(|g| g.q.iter().chain([&g.p, &g.nl, &g.nstar_h2]).flatten().copied());
            for x in all {
                assert!(x == 0.0 || x.abs() >= FLUSH_BELOW, "{integrator:?}: {x:e} survived the flush");
                assert!(!x.is_subnormal());
            }
        }
    }

    /// The trapezoidal kernels sum the RL's part of the helicotrema flow inside their sweep
    /// (in the sweep's alternating order); it must equal `Ast v_st + Σ w_i dx u_r,i` summed
    /// afresh from the state the block leaves, to rounding of the sum (f64) or of the f32
    /// kernel's weights (6e-8), relative to the sum of the terms' magnitudes.
    #[test]
    fn the_helicotrema_flow_summed_in_the_sweep_is_the_states() {
        let input =
            crate::stimulus::Stimulus::tone(300.0, 80.0, 0.02).render(StapesInput::Velocity, 1e-5, 2001).unwrap();
        for (precision, tol) in [(Precision::F64, 1e-13), (Precision::F32, 1e-6)] {
            let cfg = CochleaConfig { precision, input: StapesInput::Velocity, ..Default::default() };
            let mut c = Cochlea::new(cfg).unwrap();
            assert!(c.helicotrema.is_some(), "the default model has a helicotrema");
            let mut frames = Frames::new(c.segments(), 2001);
            c.step_block(&input, &mut frames).unwrap();
            let fresh = c.helicotrema_flow(None);
            let scale: f64 = c.config.params.stapes_area_m2 * c.state.stapes_v.abs()
                + c.state
                    .groups
                    .iter()
                    .zip(&c.flow_weights)
                    .map(|(g, w)| (0..lanes::W).map(|l| (w[l] * g.q[micromechanics::U_R][l]).abs()).sum::<f64>())
                    .sum::<f64>();
            assert!(scale > 0.0);
            let err = (c.state.helicotrema_u - fresh).abs() / scale;
            assert!(err < tol, "{precision:?}: swept {} vs fresh {fresh}: {err:e} of {scale:e}", c.state.helicotrema_u);
        }
    }

    /// The same for the single-precision kernel, with its own bound [`FLUSH_BELOW_F32`].
    #[test]
    fn single_precision_tails_are_flushed_before_they_become_subnormal() {
        let cfg = CochleaConfig { precision: Precision::F32, ..Default::default() };
        let mut c = Cochlea::new(cfg).unwrap();
        let mut s = c.state().clone();
        for g in &mut s.groups {
            g.q = [[1e-22; lanes::W]; 5];
        }
        c.restore(&s).unwrap();
        let mut frames = Frames::new_f32(c.segments(), FLUSH_INTERVAL_STEPS as usize);
        c.step_block(&vec![0.0; FLUSH_INTERVAL_STEPS as usize], &mut frames).unwrap();
        let all = c.state().groups.iter().flat_map(|g| g.q.iter().chain([&g.p, &g.nl, &g.nstar_h2]).flatten().copied());
        let mut zeros = 0;
        for x in all {
            let single = x as f32;
            assert!(single == 0.0 || single.abs() >= FLUSH_BELOW_F32, "{x:e} survived the flush");
            assert!(!single.is_subnormal());
            zeros += usize::from(x == 0.0);
        }
        assert!(zeros > 0);
    }
}
