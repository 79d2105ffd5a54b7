//! The finite-element box model of the uncoiled cochlea, in the frequency domain and in time
//! ([`transient`]).
//!
//! A 2-D box per unit depth: scala vestibuli (SV, `0 < y < H`) and scala tympani (ST,
//! `-H < y < 0`), separated by the basilar membrane (BM) on `y = 0`, `0 < x < L`, and joined by
//! the helicotrema gap `L < x < L + g`. Time convention `exp(+iωt)`.
//!
//! ```text
//! ∇²p + (ω/c)² p = 0                          fluid (Helmholtz), both chambers
//! ∂p/∂n = -ρ aₙ                               Euler on every wall (n the outward fluid normal)
//!   stapes (SV, x = 0): ∂p/∂n = ρ a_s,  a_s = -ω² Us    piston, displacement Us along +x
//!   BM, SV side: ∂p/∂n = -ρω² W;  ST side: ∂p/∂n = +ρω² W   (W positive into SV)
//!   round window (ST, x = 0): p = 0;  other walls rigid
//! (k(x)(1 + iη) - ω² m) W = p_ST - p_SV        point-reacting BM, per unit area, W(0) = W(L) = 0
//! ```
//!
//! - [`params`]: the typed parameters ([`FeParams`], [`MeshParams`]).
//! - [`mesh`]: the structured bilinear grid, graded toward the BM, and its unknowns.
//! - [`assemble`]: `H`, `Q`, the traces `C = R_v - R_t`, the lumped BM and the stapes load.
//! - [`solve`]: equilibrated real-equivalent `LDLᵀ` with one symbolic factorisation per mesh.
//! - [`transient`]: the same system in the time domain (generalised-α, one real `LDLᵀ`).
//! - [`wave`]: a recorded time-domain run and its envelope, steady state and peak place.
//! - [`FeModel`]: one model, solved at one frequency ([`FeModel::solve`]) or a sweep in
//!   parallel ([`FeModel::sweep`]), each giving an [`FeResponse`].
//! - [`reduce`]: the FE results carried into the 1-D active model (condensed fluid mass,
//!   near-field mass, place map, export).

pub mod assemble;
pub mod mesh;
mod order;
pub mod params;
pub mod reduce;
pub mod solve;
pub mod transient;
pub mod wave;

/// Complex double (re-exported for callers of the FE model).
pub use faer::c64;

pub use assemble::System;
pub use mesh::{Chamber, Mesh};
pub use params::{check_frequency, FeParams, MeshParams, OutOfRange, Stiffness, MAX_FREQUENCY_HZ};
pub use solve::{Factorisation, Ordering, SolveError, SolveInfo, Solver, Workspace};
pub use transient::{Derivative, TimeDamping, Transient, TransientError, TransientParams};

/// Fewest elements per wavelength that a solution may have; coarser meshes are rejected. The
/// wavelength is `2π / κ` with `κ = max|dW/dx| / max|W|` over the BM, which is `|κ|` for a
/// travelling wave `A e^{-iκx}` near its peak; across the chamber the near field decays over
/// the same `1/κ`, so the first element row is checked against it too.
pub const MIN_ELEMENTS_PER_WAVELENGTH: f64 = 6.0;

/// Errors of the box model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FeError {
    /// A parameter or frequency outside its bound.
    #[error(transparent)]
    OutOfRange(#[from] OutOfRange),
    /// The mesh does not resolve the wave at this frequency.
    #[error(
        "the mesh is too coarse at {frequency_hz} Hz: {elements_per_wavelength:.1} elements per wavelength along {direction} \
         (at least {MIN_ELEMENTS_PER_WAVELENGTH}); refine `{field}` (now {value})"
    )]
    MeshTooCoarse {
        /// The frequency, Hz.
        frequency_hz: f64,
        /// `x` (along the BM) or `y` (across, next to the BM).
        direction: &'static str,
        /// The mesh field to refine (`nx`, or `ny` / `grading` across).
        field: &'static str,
        /// Its current value.
        value: f64,
        /// Elements per local wavelength found.
        elements_per_wavelength: f64,
    },
    /// The factorisation failed or gave no accurate solution.
    #[error("at {frequency_hz} Hz: {source}")]
    Solve {
        /// The frequency, Hz.
        frequency_hz: f64,
        /// What went wrong.
        source: SolveError,
    },
}

/// The solution at one frequency (phasors `x(t) = Re(X e^{iωt})`, SI units).
#[derive(Debug, Clone, PartialEq)]
pub struct FeResponse {
    /// Frequency, Hz.
    pub frequency_hz: f64,
    /// BM node positions `x_i`, m, `i = 0..=nx` (both fixed ends included).
    pub bm_x_m: Vec<f64>,
    /// BM displacement `W(x_i)`, m (positive toward SV; 0 at the ends).
    pub bm_displacement_m: Vec<c64>,
    /// BM velocity `iω W`, m/s.
    pub bm_velocity_m_per_s: Vec<c64>,
    /// SV pressure at node `(i, j)`, Pa, at `[i * (ny + 1) + j]`.
    pub pressure_sv_pa: Vec<c64>,
    /// ST pressure at node `(i, j)`, Pa (0 on the round window).
    pub pressure_st_pa: Vec<c64>,
    /// Node abscissae of the whole box, m.
    pub x_m: Vec<f64>,
    /// Node ordinates `y_j ≥ 0` of each chamber, m (ST at `-y_j`).
    pub y_m: Vec<f64>,
    /// Place of the |W| maximum, refined by a parabola through the three nodes around it, m.
    pub peak_place_m: f64,
    /// `|W|` at the peak (parabola), m.
    pub peak_displacement_m: f64,
    /// `|W|max / Us`.
    pub w_max_over_us: f64,
    /// Width of the peak at -3 dB (`|W| ≥ |W|max / √2`), m.
    pub peak_width_m: f64,
    /// Greenwood's place of this frequency, m.
    pub greenwood_place_m: f64,
    /// Elements per wavelength along x, `2π / (κ dx)` with `κ = max|dW/dx| / max|W|`.
    pub elements_per_wavelength: f64,
    /// Solver counts (residual, refinements, factorisation).
    pub solve: SolveInfo,
}

/// A mesh, its assembled system and its symbolic factorisation, ready for any frequency.
#[derive(Debug)]
pub struct FeModel {
    params: FeParams,
    mesh_params: MeshParams,
    mesh: Mesh,
    system: System,
    solver: Solver,
}

/// What a model of a mesh will need in memory, estimated from the mesh size alone (nothing
/// is allocated), in bytes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MemoryEstimate {
    /// Unknowns (pressure nodes of both chambers and BM nodes), about.
    pub unknowns: u64,
    /// Assembly: the triplets (40 per unknown, reserved at once) and the compressed matrix.
    pub assembly_bytes: u64,
    /// One complex factor, a lower bound: `n log2 n` entries of 16 bytes (nested dissection
    /// of a 2-D grid fills at least that much; measured fill is a few times more).
    pub factor_bytes: u64,
}

impl MemoryEstimate {
    /// The estimate for `mesh` (valid parameters).
    pub fn of(params: &FeParams, mesh: &MeshParams) -> Self {
        let dx = params.length_m / mesh.nx as f64;
        let gap = ((params.helicotrema_gap_m / dx).round() as u64).max(1);
        let (nx, ny) = (mesh.nx as u64, mesh.ny as u64);
        let unknowns = 2 * (nx + gap + 1) * (ny + 1) + nx;
        let triplet = (2 * std::mem::size_of::<usize>() + 8 * assemble::PARTS) as u64;
        let assembly_bytes = unknowns * (40 * triplet + 10 * (8 + 8 * assemble::PARTS as u64));
        let factor_bytes = 16 * unknowns * (unknowns.max(2) as f64).log2().ceil() as u64;
        Self { unknowns, assembly_bytes, factor_bytes }
    }

    /// Assembly plus `factors` factors (one per solver thread), bytes.
    pub fn total_bytes(&self, factors: usize) -> u64 {
        self.assembly_bytes + self.factor_bytes * factors.max(1) as u64
    }
}

impl FeModel {
    /// Validates the parameters, builds the mesh, assembles and orders the system and
    /// factorises it symbolically.
    pub fn new(params: FeParams, mesh_params: MeshParams, ordering: Ordering) -> Result<Self, FeError> {
        params.validate()?;
        mesh_params.validate()?;
        let mesh = Mesh::new(&params, &mesh_params);
        let system = System::new(&params, &mesh);
        let solver = Solver::new(&system.col_ptr, &system.row_idx, &mesh.coords, ordering)
            .map_err(|source| FeError::Solve { frequency_hz: 0.0, source })?;
        Ok(Self { params, mesh_params, mesh, system, solver })
    }

    /// The physical parameters.
    pub fn params(&self) -> &FeParams {
        &self.params
    }

    /// The mesh parameters.
    pub fn mesh_params(&self) -> &MeshParams {
        &self.mesh_params
    }

    /// The grid.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// The assembled system.
    pub fn system(&self) -> &System {
        &self.system
    }

    /// The ordered, symbolically factorised solver.
    pub fn solver(&self) -> &Solver {
        &self.solver
    }

    /// Complex unknowns (BM displacements and pressures).
    pub fn unknowns(&self) -> usize {
        self.mesh.unknowns()
    }

    /// Solves at `frequency_hz` with the buffers of `ws` (reused across calls).
    pub fn solve_with(&self, frequency_hz: f64, ws: &mut Workspace) -> Result<FeResponse, FeError> {
        check_frequency(frequency_hz)?;
        let omega = 2.0 * std::f64::consts::PI * frequency_hz;
        let mut values = vec![c64::new(0.0, 0.0); self.system.nnz()];
        self.system.values_into(omega, &mut values);
        let b = self.system.rhs(self.params.stapes_displacement_m);
        let (x, info) = self.solver.solve(&values, &b, ws).map_err(|source| FeError::Solve { frequency_hz, source })?;
        self.response(frequency_hz, &x, info)
    }

    /// Solves at `frequency_hz` with the viscous BM damping `damping` (N·s/m per unit depth,
    /// per BM unknown, e.g. [`transient::equivalent_damping`]) in place of `K(1 + iη)`, for
    /// stapes displacement `us_m` (m): the steady state of the time-domain model.
    pub fn solve_viscous(&self, frequency_hz: f64, damping: &[f64], us_m: f64) -> Result<FeResponse, FeError> {
        self.solve_law(frequency_hz, &transient::BmLaw::Viscous(damping.to_vec()), us_m)
    }

    /// Solves at `frequency_hz` with the BM law `law` (that of a time-domain damping:
    /// [`transient::BmLaw::of`]) for stapes displacement `us_m` (m).
    pub fn solve_law(&self, frequency_hz: f64, law: &transient::BmLaw, us_m: f64) -> Result<FeResponse, FeError> {
        check_frequency(frequency_hz)?;
        let omega = 2.0 * std::f64::consts::PI * frequency_hz;
        let mut values = vec![c64::new(0.0, 0.0); self.system.nnz()];
        self.system.values_law_into(omega, law, self.mesh.bm_unknowns, &mut values);
        let b = self.system.rhs(us_m);
        let (x, info) = self
            .solver
            .solve(&values, &b, &mut Workspace::default())
            .map_err(|source| FeError::Solve { frequency_hz, source })?;
        let mut r = self.response(frequency_hz, &x, info)?;
        r.w_max_over_us = r.peak_displacement_m / us_m;
        Ok(r)
    }

    /// Solves at one frequency.
    pub fn solve(&self, frequency_hz: f64) -> Result<FeResponse, FeError> {
        self.solve_with(frequency_hz, &mut Workspace::default())
    }

    /// Solves every frequency, `threads` at a time (each thread one factorisation after
    /// another: parallel across frequencies, sequential within one). Results in input order.
    pub fn sweep(&self, frequencies_hz: &[f64], threads: usize) -> Vec<Result<FeResponse, FeError>> {
        let threads = threads.clamp(1, frequencies_hz.len().max(1));
        let next = std::sync::atomic::AtomicUsize::new(0);
        let mut out: Vec<Option<Result<FeResponse, FeError>>> = (0..frequencies_hz.len()).map(|_| None).collect();
        let results = std::sync::Mutex::new(&mut out);
        std::thread::scope(|s| {
            for _ in 0..threads {
                s.spawn(|| {
                    let mut ws = Workspace::default();
                    loop {
                        let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        let Some(&f) = frequencies_hz.get(k) else { break };
                        let r = self.solve_with(f, &mut ws);
                        if let Ok(mut guard) = results.lock() {
                            guard[k] = Some(r);
                        }
                    }
                });
            }
        });
        out.into_iter()
            .zip(frequencies_hz)
            .map(|(r, &f)| {
                r.unwrap_or(Err(FeError::Solve {
                    frequency_hz: f,
                    source: SolveError::Symbolic("a worker thread stopped".into()),
                }))
            })
            .collect()
    }

    fn response(&self, frequency_hz: f64, x: &[c64], solve: SolveInfo) -> Result<FeResponse, FeError> {
        let m = &self.mesh;
        let omega = 2.0 * std::f64::consts::PI * frequency_hz;
        let zero = c64::new(0.0, 0.0);
        let at = |d: usize| if d == mesh::NONE { zero } else { x[d] };
        let bm_x_m = m.x_m[..=m.nx].to_vec();
        let w: Vec<c64> = (0..=m.nx).map(|i| at(m.bm_dof(i))).collect();
        let rows = m.ny + 1;
        let mut sv = vec![zero; (m.nx_total + 1) * rows];
        let mut st = vec![zero; (m.nx_total + 1) * rows];
        for i in 0..=m.nx_total {
            for j in 0..rows {
                sv[i * rows + j] = at(m.pressure_dof(Chamber::Vestibuli, i, j));
                st[i * rows + j] = at(m.pressure_dof(Chamber::Tympani, i, j));
            }
        }
        let amp: Vec<f64> = w.iter().map(|z| z.norm()).collect();
        let (peak_place_m, peak_displacement_m) =
            crate::place::peak(&bm_x_m, &amp).map_or((bm_x_m[0], 0.0), |p| (p.place_m, p.value));
        let peak_width_m = width_at(&bm_x_m, &amp, peak_displacement_m / std::f64::consts::SQRT_2);
        // Wavenumber scale of the wave: max |dW/dx| / max |W| (a wave `A e^{-iκx}` gives |κ|).
        let dx = m.dx_m();
        let slope_max = w.windows(2).map(|p| (p[1] - p[0]).norm() / dx).fold(0.0, f64::max);
        let amp_max = amp.iter().copied().fold(0.0, f64::max);
        let kappa_max = if amp_max > 0.0 { slope_max / amp_max } else { 0.0 };
        let per_wavelength =
            |h: f64| if kappa_max > 0.0 { 2.0 * std::f64::consts::PI / (kappa_max * h) } else { f64::INFINITY };
        let elements_per_wavelength = per_wavelength(dx);
        // Along the BM, and across it in the first element row (the near field's 1/κ).
        for (direction, field, value, per) in
            [("x", "nx", m.nx, elements_per_wavelength), ("y", "ny", m.ny, per_wavelength(m.dy_min_m()))]
        {
            if per < MIN_ELEMENTS_PER_WAVELENGTH {
                return Err(FeError::MeshTooCoarse {
                    frequency_hz,
                    direction,
                    field,
                    value: value as f64,
                    elements_per_wavelength: per,
                });
            }
        }
        let us = self.params.stapes_displacement_m;
        Ok(FeResponse {
            frequency_hz,
            bm_velocity_m_per_s: w.iter().map(|&z| z * c64::new(0.0, omega)).collect(),
            bm_displacement_m: w,
            bm_x_m,
            pressure_sv_pa: sv,
            pressure_st_pa: st,
            x_m: m.x_m.clone(),
            y_m: m.y_m.clone(),
            peak_place_m,
            peak_displacement_m,
            w_max_over_us: peak_displacement_m / us,
            peak_width_m,
            greenwood_place_m: self.params.greenwood.place_m(frequency_hz),
            elements_per_wavelength,
            solve,
        })
    }
}

/// Length of the interval around the maximum where `y ≥ level` (linear interpolation at both
/// crossings), m.
pub fn width_at(x: &[f64], y: &[f64], level: f64) -> f64 {
    let k = y.iter().enumerate().fold(0, |best, (i, &v)| if v > y[best] { i } else { best });
    let cross = |i: usize, j: usize| x[i] + (level - y[i]) / (y[j] - y[i]) * (x[j] - x[i]);
    let mut lo = x[0];
    for i in (0..k).rev() {
        if y[i] < level {
            lo = cross(i, i + 1);
            break;
        }
    }
    let mut hi = x[x.len() - 1];
    if let Some(i) = (k + 1..y.len()).find(|&i| y[i] < level) {
        hi = cross(i - 1, i);
    }
    hi - lo
}
