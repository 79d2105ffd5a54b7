//! The box model in the time domain: the strongly coupled Eq. (6) stepped by generalised-α.
//!
//! Per unit depth, with `u = [W; p]` (BM displacements, then the free pressures):
//!
//! ```text
//! M_b Ẅ + B Ẇ + K_b W + Cᵀ p = 0             BM, lumped (the frequency-domain row, iω → d/dt)
//! Q p̈ + H p − ρ C Ẅ = ρ q a_s(t)             fluid: the acoustic wave equation (c finite)
//! ```
//!
//! i.e. `M ü + B u̇ + K u = f` with `M = [M_b 0; −ρC Q]`, `K = [K_b Cᵀ; 0 H]` (neither
//! symmetric) and `a_s` the stapes acceleration (m/s²), the piston moving along +x.
//!
//! **The scheme** is generalised-α (Chung & Hulbert 1993) with spectral radius at infinity
//! `ρ∞ ∈ [0, 1]`: `α_m = (2ρ∞ − 1)/(ρ∞ + 1)`, `α_f = ρ∞/(ρ∞ + 1)`, `γ = ½ − α_m + α_f`,
//! `β = ¼ (1 − α_m + α_f)²`, the equation enforced at `t_{n+1−α}`. It is second order and
//! unconditionally stable for every such `ρ∞`; the amplification of a mode tends to `ρ∞` as
//! `ωh → ∞`. `ρ∞ = 1` (the default) is Newmark's average acceleration, the trapezoidal rule: no
//! numerical damping, and for a linear system without damping it conserves the discrete energy
//! exactly ([`Transient::energy_j_per_m`]).
//!
//! **One factorisation.** The effective matrix `c_m M + c_b B + c_k K`
//! (`c_m = (1 − α_m)/(β h²)`, `c_b = (1 − α_f) γ/(β h)`, `c_k = 1 − α_f`) with its BM rows divided
//! by `c_k` and its fluid rows by `−ρ c_m` is the real symmetric quasi-definite
//!
//! ```text
//! [ K_b + (c_m/c_k) M_b + (c_b/c_k) B     Cᵀ                    ]
//! [ C                                     −(Q + (c_k/c_m) H)/ρ  ]
//! ```
//!
//! — the frequency-domain matrix at `ω² = −c_m/c_k`. It is equilibrated, ordered by the same
//! nested dissection as the frequency-domain solve, factorised once by a simplicial `LDLᵀ`
//! (quasi-definite matrices have one for every ordering) and solved once per step.
//!
//! **Damping.** The hysteretic `K(1 + iη)` has no causal time-domain form. The BM gets instead
//! ([`TimeDamping`]) either a causal constant-Q body ([`ConstantQ`], the default: generalised
//! Maxwell elements with the loss factor η over 50 Hz–20 kHz and the stiffness `k(x)` at each
//! place's CF; each element's memory state is stepped by the trapezoidal rule and its implicit
//! part joins the BM diagonal of the one factor), or the viscous `b(x) = η k(x) / ω_CF(x)`,
//! `ω_CF = 2π f_Greenwood(x)`: the same loss at each place's characteristic frequency,
//! `ωb/k = η f/f_CF` elsewhere ([`equivalent_damping`]). The frequency-domain model solves the
//! same law with [`FeModel::solve_law`] ([`BmLaw`]).

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LdltRef, LltRef, SymbolicCholesky, SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};
use serde::{Deserialize, Serialize};

use super::assemble::{C, H, KB, MB, Q};
use super::mesh::{Chamber, NONE};
use super::params::OutOfRange;
use super::solve::{SolveError, MAX_RESIDUAL};
use super::FeModel;
use crate::check::check;

/// Fewest time steps per period of the highest stimulus frequency.
pub const MIN_STEPS_PER_PERIOD: f64 = 20.0;

/// The BM damping of the time-domain model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TimeDamping {
    /// A causal constant-Q BM (default, [`ConstantQ`]): the loss factor η at every frequency
    /// of the band, the stiffness `k(x)` exactly at each place's CF.
    ConstantQ,
    /// `b(x) = η k(x) / ω_CF(x)`: the hysteretic loss at each place's CF, `η f / f_CF` elsewhere.
    EquivalentViscous,
    /// None (the fluid has none either): the discrete energy is conserved.
    Undamped,
}

/// The time stepping.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TransientParams {
    /// Time step `h`, s (default 1e-5; > 0 and ≤ 1e-3).
    pub dt_s: f64,
    /// Generalised-α's spectral radius at infinity `ρ∞` (default 1: average acceleration, no
    /// numerical damping; 0 damps the highest modes in one step; 0 ≤ ρ∞ ≤ 1).
    pub spectral_radius: f64,
    /// The BM damping.
    pub damping: TimeDamping,
}

impl Default for TransientParams {
    fn default() -> Self {
        Self { dt_s: 1e-5, spectral_radius: 1.0, damping: TimeDamping::ConstantQ }
    }
}

/// Errors of the time-domain model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TransientError {
    /// A parameter outside its bound.
    #[error(transparent)]
    OutOfRange(#[from] OutOfRange),
    /// A spectral radius for which generalised-α is not unconditionally stable.
    #[error(
        "spectral_radius = {value}: generalised-α is unconditionally stable only for 0 <= spectral_radius <= 1 \
         (1: average acceleration)"
    )]
    Unstable {
        /// The value given.
        value: f64,
    },
    /// The step does not resolve the stimulus.
    #[error(
        "dt_s = {dt_s} s is too long for {frequency_hz} Hz: at least {MIN_STEPS_PER_PERIOD} steps per period \
         need dt_s <= {max_dt_s:.3e} s"
    )]
    StepTooLong {
        /// The step, s.
        dt_s: f64,
        /// The stimulus frequency, Hz.
        frequency_hz: f64,
        /// The longest step that resolves it, s.
        max_dt_s: f64,
    },
    /// A loss factor the constant-Q body cannot fit.
    #[error(
        "loss_factor = {loss_factor}: the constant-Q BM misses it by {:.1} % in 50..=20000 Hz (at most 1 %); \
         use damping equivalent_viscous or a loss factor up to about 0.5", worst * 100.0
    )]
    ConstantQ {
        /// η.
        loss_factor: f64,
        /// The largest relative miss found.
        worst: f64,
    },
    /// The stapes acceleration is NaN or infinite.
    #[error("stapes acceleration at step {step} is {value} m/s²: not finite")]
    NotFinite {
        /// The step.
        step: u64,
        /// The value.
        value: f64,
    },
    /// The effective matrix could not be factorised accurately.
    #[error("the effective matrix: {0}")]
    Solve(#[from] SolveError),
}

impl TransientParams {
    /// Checks the step and the spectral radius.
    pub fn validate(&self) -> Result<(), TransientError> {
        check("dt_s", self.dt_s, self.dt_s > 0.0 && self.dt_s <= 1e-3, "> 0 and <= 1e-3 s")?;
        let r = self.spectral_radius;
        if !(0.0..=1.0).contains(&r) {
            return Err(TransientError::Unstable { value: r });
        }
        Ok(())
    }

    /// Checks that the step resolves `frequency_hz` ([`MIN_STEPS_PER_PERIOD`] per period).
    pub fn check_resolves(&self, frequency_hz: f64) -> Result<(), TransientError> {
        let max_dt_s = 1.0 / (MIN_STEPS_PER_PERIOD * frequency_hz);
        if self.dt_s > max_dt_s * (1.0 + 1e-12) {
            return Err(TransientError::StepTooLong { dt_s: self.dt_s, frequency_hz, max_dt_s });
        }
        Ok(())
    }

    /// `(α_m, α_f, β, γ)` of the spectral radius.
    pub fn coefficients(&self) -> (f64, f64, f64, f64) {
        let r = self.spectral_radius;
        let am = (2.0 * r - 1.0) / (r + 1.0);
        let af = r / (r + 1.0);
        let gamma = 0.5 - am + af;
        let beta = 0.25 * (1.0 - am + af).powi(2);
        (am, af, beta, gamma)
    }
}

/// The viscous BM damping per BM unknown, N·s/m per unit depth: `b_i = η k(x_i) dx / ω_CF(x_i)`.
pub fn equivalent_damping(model: &FeModel) -> Vec<f64> {
    let (p, m, s) = (model.params(), model.mesh(), model.system());
    let mut b = vec![0.0; m.bm_unknowns];
    for i in 1..m.nx {
        let d = m.bm_dof(i);
        let kb = s.bm_stiffness(d);
        b[d] = p.loss_factor * kb / (2.0 * std::f64::consts::PI * p.greenwood.frequency_hz(m.x_m[i]));
    }
    b
}

/// Lower and upper relaxation frequencies of [`ConstantQ`], Hz.
pub const CONSTANT_Q_RELAXATION_HZ: (f64, f64) = (5.0, 100_000.0);
/// Maxwell elements of [`ConstantQ`].
pub const CONSTANT_Q_ELEMENTS: usize = 12;
/// Largest relative miss of the loss factor that [`ConstantQ::fit`] accepts in its band.
pub const CONSTANT_Q_TOLERANCE: f64 = 0.01;
/// The band over which [`ConstantQ`] is fitted to a constant loss factor, Hz.
pub const CONSTANT_Q_BAND_HZ: (f64, f64) = (50.0, 20_000.0);

/// A causal constant-Q stiffness: a generalised Maxwell body, per unit of the elastic
/// stiffness `k₀`,
/// `K(ω)/k₀ = 1 + Σ_l a_l iω / (iω + ω_l)` — a spring `a_l k₀` in series with a dashpot
/// `a_l k₀ / ω_l` per element, in parallel with `k₀`, so each element has a memory state
/// `ζ̇_l = ω_l (W − ζ_l)` and force `a_l k₀ (W − ζ_l)`. The `ω_l` are log-spaced over
/// [`CONSTANT_Q_RELAXATION_HZ`] and the `a_l ≥ 0` (every element passive) fitted by least
/// squares so that `Im K / Re K = η` over [`CONSTANT_Q_BAND_HZ`]. Causality (Kramers–Kronig) then makes
/// `Re K` grow with frequency, by about `(2η/π) ln` of the frequency ratio; the BM's `k₀(x)` is
/// set so that `Re K = k(x)` at the place's CF, where the hysteretic model has it.
#[derive(Debug, Clone, PartialEq)]
pub struct ConstantQ {
    /// `ω_l / 2π`, Hz.
    pub relaxation_hz: Vec<f64>,
    /// `a_l`.
    pub weights: Vec<f64>,
}

impl ConstantQ {
    /// The fit for loss factor `eta`; refused where it misses `eta` by more than
    /// [`CONSTANT_Q_TOLERANCE`] anywhere in the band (loss factors above about 0.5).
    pub fn fit(eta: f64) -> Result<Self, TransientError> {
        use faer::prelude::*;
        let (lo, hi) = CONSTANT_Q_RELAXATION_HZ;
        let n = CONSTANT_Q_ELEMENTS;
        let relaxation_hz: Vec<f64> = (0..n).map(|l| lo * (hi / lo).powf(l as f64 / (n - 1) as f64)).collect();
        let (b_lo, b_hi) = CONSTANT_Q_BAND_HZ;
        let rows = 80;
        // Im K − η Re K = Σ a_l (ω ω_l − η ω²)/(ω² + ω_l²) − η = 0 at every ω of the band.
        let a = faer::Mat::<f64>::from_fn(rows, n, |r, l| {
            let f = b_lo * (b_hi / b_lo).powf(r as f64 / (rows - 1) as f64);
            let (w, wl) = (f, relaxation_hz[l]);
            (w * wl - eta * w * w) / (w * w + wl * wl)
        });
        let b = faer::Mat::<f64>::from_fn(rows, 1, |_, _| eta);
        // Non-negative weights (each element passive, so the body is): refit without the
        // elements a fit made negative until none is.
        let mut active: Vec<usize> = (0..n).collect();
        let mut weights = vec![0.0; n];
        while !active.is_empty() {
            let sub = faer::Mat::<f64>::from_fn(rows, active.len(), |r, c| a[(r, active[c])]);
            let x = sub.qr().solve_lstsq(&b);
            if (0..active.len()).all(|c| x[(c, 0)] >= 0.0) {
                for (c, &l) in active.iter().enumerate() {
                    weights[l] = x[(c, 0)];
                }
                break;
            }
            active = (0..active.len()).filter(|&c| x[(c, 0)] >= 0.0).map(|c| active[c]).collect();
        }
        let body = Self { relaxation_hz, weights };
        let worst = (0..rows)
            .map(|r| {
                let f = b_lo * (b_hi / b_lo).powf(r as f64 / (rows - 1) as f64);
                let z = body.factor(2.0 * std::f64::consts::PI * f);
                (z.im / z.re / eta - 1.0).abs()
            })
            .fold(0.0, f64::max);
        if worst.is_nan() || worst > CONSTANT_Q_TOLERANCE {
            return Err(TransientError::ConstantQ { loss_factor: eta, worst });
        }
        Ok(body)
    }

    /// `K(ω)/k₀` at angular frequency `omega` (rad/s).
    pub fn factor(&self, omega: f64) -> faer::c64 {
        let one = faer::c64::new(1.0, 0.0);
        self.relaxation_hz.iter().zip(&self.weights).fold(one, |acc, (&f, &a)| {
            let wl = 2.0 * std::f64::consts::PI * f;
            acc + faer::c64::new(0.0, omega) * a / faer::c64::new(wl, omega)
        })
    }
}

/// The BM's law in the frequency domain, per BM unknown (N/m per unit depth).
#[derive(Debug, Clone, PartialEq)]
pub enum BmLaw {
    /// `k (1 + iη)`.
    Hysteretic,
    /// `k + iω b_i`.
    Viscous(Vec<f64>),
    /// `k₀_i K(ω)/k₀` of a [`ConstantQ`] body.
    ConstantQ {
        /// The body.
        body: ConstantQ,
        /// `k₀` per BM unknown.
        k0: Vec<f64>,
    },
    /// `k`.
    Elastic,
}

impl BmLaw {
    /// The law of `damping` on `model`.
    pub fn of(model: &FeModel, damping: TimeDamping) -> Result<Self, TransientError> {
        Ok(match damping {
            TimeDamping::EquivalentViscous => Self::Viscous(equivalent_damping(model)),
            TimeDamping::Undamped => Self::Elastic,
            TimeDamping::ConstantQ => {
                let (p, m, s) = (model.params(), model.mesh(), model.system());
                let body = ConstantQ::fit(p.loss_factor)?;
                let mut k0 = vec![0.0; m.bm_unknowns];
                for i in 1..m.nx {
                    let d = m.bm_dof(i);
                    let w_cf = 2.0 * std::f64::consts::PI * p.greenwood.frequency_hz(m.x_m[i]);
                    k0[d] = s.bm_stiffness(d) / body.factor(w_cf).re;
                }
                Self::ConstantQ { body, k0 }
            }
        })
    }

    /// The complex stiffness of BM unknown `i` whose elastic `kb` is `kb`, at `omega`.
    pub fn stiffness(&self, i: usize, kb: f64, eta: f64, omega: f64) -> faer::c64 {
        match self {
            Self::Hysteretic => faer::c64::new(kb, eta * kb),
            Self::Viscous(b) => faer::c64::new(kb, omega * b[i]),
            Self::ConstantQ { body, k0 } => body.factor(omega) * k0[i],
            Self::Elastic => faer::c64::new(kb, 0.0),
        }
    }
}

/// Which time derivative of the state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Derivative {
    /// `W` (m) and `p` (Pa).
    Value,
    /// `Ẇ` (m/s) and `ṗ` (Pa/s).
    First,
    /// `Ẅ` (m/s²) and `p̈` (Pa/s²).
    Second,
}

/// A field of the whole box at one time, on the nodes (the layout of
/// [`FeResponse`](super::FeResponse)).
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    /// Time, s.
    pub t_s: f64,
    /// BM displacement (or its derivative) at `x_i`, `i = 0..=nx`, positive toward SV.
    pub bm: Vec<f64>,
    /// SV pressure (or its derivative) at node `(i, j)`, at `[i * (ny + 1) + j]`.
    pub sv: Vec<f64>,
    /// ST pressure (or its derivative), 0 on the round window.
    pub st: Vec<f64>,
}

/// One Maxwell element of one BM unknown.
#[derive(Debug, Clone, Copy)]
struct Maxwell {
    spring: f64,
    g: f64,
    zeta: f64,
    force: f64,
}

/// The equilibrated effective matrix's `LDLᵀ` factor and the buffer of its solves.
struct EffectiveFactor {
    symbolic: SymbolicCholesky<usize>,
    l_values: Vec<f64>,
    buffer: MemBuffer,
}

impl EffectiveFactor {
    /// Orders `s_vals` (the symmetric matrix on `sys`'s pattern, already equilibrated by
    /// `equilibration`) by `mesh`'s nested dissection, factorises it by a simplicial `LDLᵀ`
    /// and checks the factor on one right-hand side: the relative residual must stay below
    /// [`MAX_RESIDUAL`].
    fn new(
        sys: &super::System,
        mesh: &super::Mesh,
        s_vals: &[f64],
        equilibration: &[f64],
    ) -> Result<Self, TransientError> {
        let n = sys.n;
        let (lcp, lri, src) = lower(&sys.col_ptr, &sys.row_idx);
        let mut lvals = Vec::with_capacity(src.len());
        for j in 0..n {
            for &k in &src[lcp[j]..lcp[j + 1]] {
                lvals.push(s_vals[k] * equilibration[sys.row_idx[k]] * equilibration[j]);
            }
        }
        let order = super::order::nested_dissection(&sys.col_ptr, &sys.row_idx, &mesh.coords);
        let mut inv = vec![0usize; n];
        for (k, &v) in order.iter().enumerate() {
            inv[v] = k;
        }
        let pattern = SymbolicSparseColMatRef::new_checked(n, n, &lcp, None, &lri);
        let perm = faer::perm::PermRef::new_checked(&order, &inv, n);
        let symbolic = factorize_symbolic_cholesky(
            pattern,
            Side::Lower,
            SymmetricOrdering::Custom(perm),
            CholeskySymbolicParams {
                // One right-hand side per step: the simplicial factor has less fill than the
                // supernodal one (1.46M against 2.04M entries at 42k unknowns) and its solve
                // took 7.1 ms per step against 11.1 (23 against 45 ms at 165k).
                supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SIMPLICIAL,
                ..Default::default()
            },
        )
        .map_err(|e| SolveError::Symbolic(format!("{e:?}")))?;
        let req = StackReq::any_of(&[
            symbolic.factorize_numeric_ldlt_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]);
        let mut buffer = MemBuffer::new(req);
        let mut l_values = vec![0.0; symbolic.len_val()];
        symbolic
            .factorize_numeric_ldlt(
                &mut l_values,
                SparseColMatRef::new(pattern, &lvals),
                Side::Lower,
                Default::default(),
                Par::Seq,
                MemStack::new(&mut buffer),
                Default::default(),
            )
            .map_err(|_| SolveError::Singular { relative_residual: f64::NAN })?;
        let mut factor = Self { symbolic, l_values, buffer };
        // The check: `‖Â ŷ − b̂‖ / ‖b̂‖` for one right-hand side, `Â` from its lower triangle.
        let b: Vec<f64> = (0..n).map(|i| 1.0 + (i % 7) as f64 * 0.1).collect();
        let mut y = b.clone();
        factor.solve_in_place(&mut y);
        let mut r = b.clone();
        for j in 0..n {
            for k in lcp[j]..lcp[j + 1] {
                let i = lri[k];
                r[i] -= lvals[k] * y[j];
                if i != j {
                    r[j] -= lvals[k] * y[i];
                }
            }
        }
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let rel = norm(&r) / norm(&b);
        if rel.is_nan() || rel > MAX_RESIDUAL {
            return Err(SolveError::Singular { relative_residual: rel }.into());
        }
        Ok(factor)
    }

    /// `x ← Â⁻¹ x`. No allocation.
    fn solve_in_place(&mut self, x: &mut [f64]) {
        let n = x.len();
        let f = LdltRef::new(&self.symbolic, &self.l_values);
        let rhs = MatMut::from_column_major_slice_mut(x, n, 1);
        f.solve_in_place_with_conj(Conj::No, rhs, Par::Seq, MemStack::new(&mut self.buffer));
    }
}

/// The constant-Q BM's Maxwell elements for step `h`, per BM unknown and element
/// (`[i * L + l]`), and per BM unknown its elastic stiffness (`k₀`, or `k dx` for the other
/// laws) and what the elements add to the effective diagonal: the trapezoidal rule's
/// `s (1 − g)`, as an element's force at the new step is
/// `s ((1 − g) W_{n+1} − (1 − 2g) ζ_n − g W_n)`.
fn maxwell_elements(law: &BmLaw, sys: &super::System, nb: usize, h: f64) -> (Vec<Maxwell>, Vec<f64>, Vec<f64>) {
    let mut maxwell = Vec::new();
    let mut bm_stiffness: Vec<f64> = (0..nb).map(|i| sys.bm_stiffness(i)).collect();
    let mut maxwell_diag = vec![0.0; nb];
    if let BmLaw::ConstantQ { body, k0 } = law {
        for i in 0..nb {
            bm_stiffness[i] = k0[i];
            for (&f, &a) in body.relaxation_hz.iter().zip(&body.weights).filter(|(_, &a)| a > 0.0) {
                let half = std::f64::consts::PI * f * h;
                let g = half / (1.0 + half);
                let spring = a * k0[i];
                maxwell.push(Maxwell { spring, g, zeta: 0.0, force: 0.0 });
                maxwell_diag[i] += spring * (1.0 - g);
            }
        }
    }
    (maxwell, bm_stiffness, maxwell_diag)
}

/// `H`'s Cholesky factor over the pressure unknowns (for the fluid's kinetic energy).
struct FluidStiffness {
    symbolic: SymbolicCholesky<usize>,
    values: Vec<f64>,
}

/// The time-domain model of one [`FeModel`]: the factorised effective matrix and the state.
pub struct Transient<'m> {
    model: &'m FeModel,
    params: TransientParams,
    /// `(α_m, α_f, β, γ)`.
    alpha_m: f64,
    alpha_f: f64,
    beta: f64,
    gamma: f64,
    /// `M` and `K` entries on the system's pattern (both triangles).
    m_vals: Vec<f64>,
    k_vals: Vec<f64>,
    /// BM damping per BM unknown, N·s/m.
    damping: Vec<f64>,
    /// The constant-Q BM's Maxwell elements, per BM unknown and element (`[i * L + l]`):
    /// spring `s` (N/m), trapezoidal `g = (ω_l h/2)/(1 + ω_l h/2)`, memory `ζ` (m), force (N).
    maxwell: Vec<Maxwell>,
    /// Row scale × equilibration of every unknown: the solve's right-hand side is `rhs_scale ∘ r`.
    rhs_scale: Vec<f64>,
    /// Equilibration `E`: the unknown is `E ∘ y`.
    equilibration: Vec<f64>,
    factor: EffectiveFactor,
    u: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    rhs: Vec<f64>,
    mv: Vec<f64>,
    /// Stapes acceleration at the current time, m/s².
    stapes_acceleration: f64,
    steps: u64,
    fluid: Option<FluidStiffness>,
}

impl std::fmt::Debug for Transient<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Transient").field("params", &self.params).field("steps", &self.steps).finish()
    }
}

/// The lower triangle of a symmetric pattern: `(col_ptr, row_idx, source entry)`.
fn lower(col_ptr: &[usize], row_idx: &[usize]) -> (Vec<usize>, Vec<usize>, Vec<usize>) {
    let n = col_ptr.len() - 1;
    let (mut cp, mut ri, mut src) = (vec![0usize; 1], Vec::new(), Vec::new());
    for j in 0..n {
        for (k, &i) in row_idx.iter().enumerate().take(col_ptr[j + 1]).skip(col_ptr[j]) {
            if i >= j {
                ri.push(i);
                src.push(k);
            }
        }
        cp.push(ri.len());
    }
    (cp, ri, src)
}

impl<'m> Transient<'m> {
    /// Builds the effective matrix of `model` for `params` and factorises it; the state is at
    /// rest at `t = 0`.
    pub fn new(model: &'m FeModel, params: TransientParams) -> Result<Self, TransientError> {
        params.validate()?;
        let (sys, mesh) = (model.system(), model.mesh());
        let (n, nb) = (sys.n, mesh.bm_unknowns);
        let rho = sys.rho;
        let (alpha_m, alpha_f, beta, gamma) = params.coefficients();
        let h = params.dt_s;
        let c_m = (1.0 - alpha_m) / (beta * h * h);
        let c_b = (1.0 - alpha_f) * gamma / (beta * h);
        let c_k = 1.0 - alpha_f;
        let law = BmLaw::of(model, params.damping)?;
        let damping = match &law {
            BmLaw::Viscous(b) => b.clone(),
            _ => vec![0.0; nb],
        };
        let (maxwell, bm_stiffness, maxwell_diag) = maxwell_elements(&law, sys, nb, h);
        // M and K per entry (row r, column j).
        let (mut m_vals, mut k_vals) = (vec![0.0; sys.nnz()], vec![0.0; sys.nnz()]);
        let mut s_vals = vec![0.0; sys.nnz()];
        for j in 0..n {
            for k in sys.col_ptr[j]..sys.col_ptr[j + 1] {
                let r = sys.row_idx[k];
                let p = &sys.parts[k];
                let (m, kk) = match (r < nb, j < nb) {
                    (true, true) if r == j => (p[MB], bm_stiffness[r]),
                    (true, true) => (p[MB], p[KB]),
                    (true, false) => (0.0, p[C]),
                    (false, true) => (-rho * p[C], 0.0),
                    (false, false) => (p[Q], p[H]),
                };
                m_vals[k] = m;
                k_vals[k] = kk;
                // The symmetric scaled effective matrix.
                s_vals[k] = if r < nb {
                    let (b, extra) = if r == j { (damping[r], maxwell_diag[r]) } else { (0.0, 0.0) };
                    (c_m * m + c_b * b + c_k * kk) / c_k + extra
                } else {
                    -(c_m * m + c_k * kk) / (rho * c_m)
                };
            }
        }
        let row_scale: Vec<f64> = (0..n).map(|r| if r < nb { 1.0 / c_k } else { -1.0 / (rho * c_m) }).collect();
        // Equilibration E = |diag S|^(-1/2).
        let mut equilibration = Vec::with_capacity(n);
        for (index, &d) in sys.diag.iter().enumerate() {
            let a = if d == NONE { 0.0 } else { s_vals[d].abs() };
            if !(a.is_finite() && a > 0.0) {
                return Err(SolveError::BadDiagonal { index, value: a }.into());
            }
            equilibration.push(1.0 / a.sqrt());
        }
        let factor = EffectiveFactor::new(sys, mesh, &s_vals, &equilibration)?;
        let rhs_scale = row_scale.iter().zip(&equilibration).map(|(r, e)| r * e).collect();
        Ok(Self {
            model,
            params,
            alpha_m,
            alpha_f,
            beta,
            gamma,
            m_vals,
            k_vals,
            damping,
            maxwell,
            rhs_scale,
            equilibration,
            factor,
            u: vec![0.0; n],
            v: vec![0.0; n],
            a: vec![0.0; n],
            rhs: vec![0.0; n],
            mv: vec![0.0; n],
            stapes_acceleration: 0.0,
            steps: 0,
            fluid: None,
        })
    }

    /// The model stepped.
    pub fn model(&self) -> &FeModel {
        self.model
    }

    /// The time stepping.
    pub fn params(&self) -> &TransientParams {
        &self.params
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        self.steps as f64 * self.params.dt_s
    }

    /// Entries of the effective matrix's factor.
    pub fn factor_entries(&self) -> usize {
        self.factor.l_values.len()
    }

    /// The BM damping per BM unknown, N·s/m per unit depth.
    pub fn damping_n_s_per_m(&self) -> &[f64] {
        &self.damping
    }

    /// Advances one step to `t + h`, where the stapes acceleration is
    /// `stapes_acceleration_m_per_s2`. No allocation.
    pub fn step(&mut self, stapes_acceleration_m_per_s2: f64) -> Result<(), TransientError> {
        if !stapes_acceleration_m_per_s2.is_finite() {
            return Err(TransientError::NotFinite { step: self.steps + 1, value: stapes_acceleration_m_per_s2 });
        }
        let sys = self.model.system();
        let nb = self.model.mesh().bm_unknowns;
        let (h, am, af, beta, gamma) = (self.params.dt_s, self.alpha_m, self.alpha_f, self.beta, self.gamma);
        let c_m = (1.0 - am) / (beta * h * h);
        let cma = (1.0 - am) * (0.5 / beta - 1.0) - am;
        let (cbu, cbv, cba) = (
            (1.0 - af) * gamma / (beta * h),
            -(af + (1.0 - af) * (1.0 - gamma / beta)),
            -(1.0 - af) * h * (1.0 - 0.5 * gamma / beta),
        );
        for i in 0..self.u.len() {
            self.mv[i] = c_m * (self.u[i] + h * self.v[i]) + cma * self.a[i];
            self.rhs[i] = 0.0;
        }
        for j in 0..sys.n {
            let (mj, uj) = (self.mv[j], af * self.u[j]);
            for k in sys.col_ptr[j]..sys.col_ptr[j + 1] {
                self.rhs[sys.row_idx[k]] += self.m_vals[k] * mj - self.k_vals[k] * uj;
            }
        }
        for i in 0..nb {
            self.rhs[i] += self.damping[i] * (cbu * self.u[i] + cbv * self.v[i] + cba * self.a[i]);
        }
        // The Maxwell forces at t_{n+1−α_f}: (1 − α_f) times their known part, α_f times now.
        let per = self.maxwell.len() / nb.max(1);
        for (k, e) in self.maxwell.iter().enumerate() {
            let i = k / per.max(1);
            let known = -e.spring * ((1.0 - 2.0 * e.g) * e.zeta + e.g * self.u[i]);
            self.rhs[i] -= (1.0 - af) * known + af * e.force;
        }
        let a_mix = (1.0 - af) * stapes_acceleration_m_per_s2 + af * self.stapes_acceleration;
        let rho = sys.rho;
        for (r, &q) in self.rhs.iter_mut().zip(&sys.stapes_load) {
            *r += rho * q * a_mix;
        }
        for (r, &s) in self.rhs.iter_mut().zip(&self.rhs_scale) {
            *r *= s;
        }
        let mut x = std::mem::take(&mut self.rhs);
        self.factor.solve_in_place(&mut x);
        let per = self.maxwell.len() / nb.max(1);
        for (k, e) in self.maxwell.iter_mut().enumerate() {
            let i = k / per.max(1);
            let w_new = self.equilibration[i] * x[i];
            e.zeta = (1.0 - 2.0 * e.g) * e.zeta + e.g * (self.u[i] + w_new);
            e.force = e.spring * (w_new - e.zeta);
        }
        for (i, &xi) in x.iter().enumerate() {
            let u_new = self.equilibration[i] * xi;
            let a_new = (u_new - self.u[i] - h * self.v[i]) / (beta * h * h) - (0.5 / beta - 1.0) * self.a[i];
            self.v[i] += h * ((1.0 - gamma) * self.a[i] + gamma * a_new);
            self.a[i] = a_new;
            self.u[i] = u_new;
        }
        self.rhs = x;
        self.stapes_acceleration = stapes_acceleration_m_per_s2;
        self.steps += 1;
        Ok(())
    }

    /// The state (or one of its derivatives) as unknowns `[W; p]`.
    pub fn state(&self, which: Derivative) -> &[f64] {
        match which {
            Derivative::Value => &self.u,
            Derivative::First => &self.v,
            Derivative::Second => &self.a,
        }
    }

    /// BM displacement (or derivative) on the nodes `x_i`, `i = 0..=nx` (0 at the fixed ends).
    pub fn bm_into(&self, which: Derivative, out: &mut [f64]) {
        let m = self.model.mesh();
        let s = self.state(which);
        for (i, o) in out.iter_mut().enumerate().take(m.nx + 1) {
            let d = m.bm_dof(i);
            *o = if d == NONE { 0.0 } else { s[d] };
        }
    }

    /// The whole field now.
    pub fn field(&self, which: Derivative) -> Field {
        let m = self.model.mesh();
        let s = self.state(which);
        let at = |d: usize| if d == NONE { 0.0 } else { s[d] };
        let mut bm = vec![0.0; m.nx + 1];
        self.bm_into(which, &mut bm);
        let rows = m.ny + 1;
        let mut sv = vec![0.0; (m.nx_total + 1) * rows];
        let mut st = vec![0.0; (m.nx_total + 1) * rows];
        for i in 0..=m.nx_total {
            for j in 0..rows {
                sv[i * rows + j] = at(m.pressure_dof(Chamber::Vestibuli, i, j));
                st[i * rows + j] = at(m.pressure_dof(Chamber::Tympani, i, j));
            }
        }
        Field { t_s: self.time_s(), bm, sv, st }
    }

    /// The discrete energy per unit depth, J/m:
    /// `½ẆᵀM_bẆ + ½WᵀK_bW + pᵀQp/(2ρ) + gᵀH⁻¹g/(2ρ)`, `g = Qṗ − ρCẆ` (the fluid's kinetic
    /// energy `½ρ|v|²`, as `ρ v̇ = −∇p`), plus the constant-Q BM's springs `Σ ½ s (W − ζ)²`
    /// (`K_b` then its elastic part `k₀`). Constant without damping and stimulus (the average
    /// acceleration scheme conserves it exactly). The first call factorises `H`.
    pub fn energy_j_per_m(&mut self) -> Result<f64, TransientError> {
        let sys = self.model.system();
        let nb = self.model.mesh().bm_unknowns;
        let np = sys.n - nb;
        if self.fluid.is_none() {
            self.fluid = Some(fluid_stiffness(sys, nb)?);
        }
        let rho = sys.rho;
        let (u, v) = (&self.u, &self.v);
        let mut e = 0.0;
        let mut g = vec![0.0; np];
        let mut qp = 0.0;
        for j in 0..sys.n {
            for k in sys.col_ptr[j]..sys.col_ptr[j + 1] {
                let r = sys.row_idx[k];
                let p = &sys.parts[k];
                match (r < nb, j < nb) {
                    (true, true) => e += 0.5 * (p[MB] * v[r] * v[j] + self.k_vals[k] * u[r] * u[j]),
                    (false, true) => g[r - nb] -= rho * p[C] * v[j],
                    (false, false) => {
                        g[r - nb] += p[Q] * v[j];
                        qp += p[Q] * u[r] * u[j];
                    }
                    (true, false) => {}
                }
            }
        }
        e += qp / (2.0 * rho);
        let mut x = g.clone();
        if let Some(f) = &self.fluid {
            let req = f.symbolic.solve_in_place_scratch::<f64>(1, Par::Seq);
            let mut buf = MemBuffer::new(req);
            LltRef::new(&f.symbolic, &f.values).solve_in_place_with_conj(
                Conj::No,
                MatMut::from_column_major_slice_mut(&mut x, np, 1),
                Par::Seq,
                MemStack::new(&mut buf),
            );
        }
        e += g.iter().zip(&x).map(|(a, b)| a * b).sum::<f64>() / (2.0 * rho);
        // The constant-Q BM's Maxwell springs: ½ s (W − ζ)² = F² / 2s.
        e += self.maxwell.iter().map(|m| 0.5 * m.force * m.force / m.spring).sum::<f64>();
        Ok(e)
    }
}

/// `H` over the pressure unknowns, factorised by Cholesky (it is positive definite: the round
/// window holds `p = 0`).
fn fluid_stiffness(sys: &super::System, nb: usize) -> Result<FluidStiffness, TransientError> {
    let n = sys.n;
    let np = n - nb;
    let (mut cp, mut ri, mut vals) = (vec![0usize], Vec::new(), Vec::new());
    for j in nb..n {
        for k in sys.col_ptr[j]..sys.col_ptr[j + 1] {
            let r = sys.row_idx[k];
            if r >= j && sys.parts[k][H] != 0.0 {
                ri.push(r - nb);
                vals.push(sys.parts[k][H]);
            }
        }
        cp.push(ri.len());
    }
    let pattern = SymbolicSparseColMatRef::new_checked(np, np, &cp, None, &ri);
    let symbolic = factorize_symbolic_cholesky(pattern, Side::Lower, SymmetricOrdering::Amd, Default::default())
        .map_err(|e| SolveError::Symbolic(format!("{e:?}")))?;
    let mut values = vec![0.0; symbolic.len_val()];
    let req = symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default());
    let mut buf = MemBuffer::new(req);
    symbolic
        .factorize_numeric_llt(
            &mut values,
            SparseColMatRef::new(pattern, &vals),
            Side::Lower,
            Default::default(),
            Par::Seq,
            MemStack::new(&mut buf),
            Default::default(),
        )
        .map_err(|_| SolveError::Singular { relative_residual: f64::NAN })?;
    Ok(FluidStiffness { symbolic, values })
}
