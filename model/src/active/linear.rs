//! The linearised model (small-signal MET `I(z) = z`, or MET off) as one state-space system,
//!
//! ```text
//! x' = A x + b_st a_st,     A = blockdiag(A_i) + B T⁻¹ L
//! ```
//!
//! with `x` the `5N` segment states (segment-major: `x[5 i + s]`), `B` the pressure input
//! `-1/m_i` of each `u_r` row, `L` the fluid rows `ell_i` and `T` the pressure operator of
//! [`super::pressure`]. Its eigenvalues decide stability; `(jω I - A)⁻¹ b_st` is the
//! frequency response, solved here segment by segment: each segment's
//! `q_i = (jω I - A_i)⁻¹ b p_i` turns the fluid rows into one complex tridiagonal system
//! `(T - diag(ell_i · h_i)) p = s`, factored by faer's sparse LU.

use faer::prelude::*;
use faer::sparse::{SparseColMat, Triplet};
use faer::{c64, Mat};

use super::micromechanics::{STATES, U_R, V, XI_O, XI_R};
use super::pressure::Thomas;
use super::{Cochlea, CochleaConfig, ModelError};

/// Errors of the linear analyses.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinearError {
    /// The eigenvalue iteration did not converge.
    #[error("the eigenvalue solver did not converge for the {size}×{size} state matrix")]
    NoConvergence {
        /// Order of the matrix.
        size: usize,
    },
    /// The frequency is not finite and positive.
    #[error("frequency_hz = {value} is out of range: it must be finite and > 0")]
    BadFrequency {
        /// The value given.
        value: f64,
    },
    /// A segment or the pressure system is singular at this frequency.
    #[error("the frequency-domain system is singular at {frequency_hz} Hz")]
    Singular {
        /// The frequency in hertz.
        frequency_hz: f64,
    },
    /// The MET slopes given are not one finite number per segment.
    #[error("met_slope: {len} values given for {segments} segments (one finite slope each)")]
    BadSlopes {
        /// Values given.
        len: usize,
        /// Segments of the model.
        segments: usize,
    },
    /// The model could not be built.
    #[error(transparent)]
    Model(#[from] ModelError),
}

/// Complex amplitudes (phasors, `x(t) = Re(X e^{jωt})`) of every segment at one frequency.
#[derive(Debug, Clone, PartialEq)]
pub struct FrequencyResponse {
    /// Frequency in hertz.
    pub frequency_hz: f64,
    /// RL displacement, m.
    pub rl_displacement_m: Vec<c64>,
    /// BM displacement, m.
    pub bm_displacement_m: Vec<c64>,
    /// RL velocity, m/s.
    pub rl_velocity_m_per_s: Vec<c64>,
    /// OHC potential, V.
    pub ohc_potential_v: Vec<c64>,
    /// Pressure, Pa.
    pub pressure_pa: Vec<c64>,
    /// Stapes velocity, m/s.
    pub stapes_velocity_m_per_s: c64,
    /// Ear-canal pressure, Pa: the source pressure `v_in / 1e-4` minus, with the two-port, the
    /// canal's compression `K_ec G_me Ast x_s` (what [`Frames::ear_canal_pressure`](super::Frames::ear_canal_pressure) holds).
    pub ear_canal_pressure_pa: c64,
}

/// What the eigenvalues of the linearised model say.
#[derive(Debug, Clone, PartialEq)]
pub struct Stability {
    /// Largest real part of all eigenvalues, 1/s (negative: asymptotically stable).
    pub max_real_part_per_s: f64,
    /// Imaginary part of that eigenvalue over 2π, Hz.
    pub frequency_of_max_hz: f64,
    /// Eigenvalues with a non-negative real part.
    pub unstable_modes: usize,
    /// Largest `|λ|`, 1/s (the stiffest mode; `|λ| dt` bounds explicit steps).
    pub max_modulus_per_s: f64,
    /// Order of the state matrix (`5N`).
    pub order: usize,
}

impl Stability {
    /// True if every eigenvalue has a negative real part.
    pub fn is_stable(&self) -> bool {
        self.unstable_modes == 0
    }
}

impl Cochlea {
    /// `t⁻¹`, dense (N×N), column by column with the Thomas factors.
    fn pressure_inverse(&self, t: &super::pressure::Tridiagonal) -> Result<Mat<f64>, LinearError> {
        let n = t.len();
        let f = Thomas::new(t).ok_or(ModelError::SingularPressure)?;
        let mut inv = Mat::<f64>::zeros(n, n);
        let mut col = vec![0.0; n];
        for j in 0..n {
            col.iter_mut().for_each(|x| *x = 0.0);
            col[j] = 1.0;
            f.solve_in_place(&mut col);
            for (i, x) in col.iter().enumerate() {
                inv[(i, j)] = *x;
            }
        }
        Ok(inv)
    }

    /// The linearised state matrix `A` and its input column `b`. The Boltzmann MET is replaced
    /// by its small-signal slope; a model with the MET off stays passive.
    ///
    /// With a rigid stapes `A` is 5N × 5N (segment-major `x[5 i + s]`) and `b` is per unit
    /// stapes acceleration (m/s²). With the middle-ear load the stapes velocity `v` is state
    /// `5N` (and, with the two-port's stiffness, its displacement `x` state `5N + 1`),
    /// `m v' = f v_in - r v - k x - Ast p(0)`, and `b` is per unit input velocity `v_in`
    /// (m/s): the fluid sees `a_st = v'`, whose `p(0)` part moves onto the diagonal of row 0.
    /// The viscous terms of the perilymph are included, except the rigid stapes's own
    /// `-R_f Ast v_in / dx` in row 0, a term of the input's integral that `b` cannot carry
    /// (the eigenvalues do not depend on it).
    pub fn state_space(&self) -> Result<(Mat<f64>, Vec<f64>), LinearError> {
        let locals = self.locals();
        let n = locals.len();
        let p = &self.config().params;
        let source = -p.fluid_density_kg_per_m3 * p.stapes_area_m2 / p.dx_m();
        let stapes = self.stapes_load().copied();
        let stiff = stapes.map_or(0.0, |s| s.stiffness_n_per_m);
        let tinv = match &stapes {
            None => self.pressure_inverse(self.pressure_matrix())?,
            Some(s) => {
                let mut t = self.pressure_matrix().clone();
                t.diag[0] += source * s.area_m2 / s.mass_kg;
                self.pressure_inverse(&t)?
            }
        };
        let helicotrema = p.helicotrema();
        let order = STATES * n + usize::from(stapes.is_some()) + usize::from(stiff != 0.0);
        // With a helicotrema resistance the last fluid row's right-hand side holds
        // `source_per_flow · U`, `U = Ast v + Σ w_j u_r,j dx` (v = v_in when rigid).
        let dx = p.dx_m();
        let widths = &self.segment_table().width_m;
        let mut a = Mat::<f64>::zeros(order, order);
        for (i, l) in locals.iter().enumerate() {
            for r in 0..STATES {
                for c in 0..STATES {
                    a[(STATES * i + r, STATES * i + c)] = l.a[r][c];
                }
            }
        }
        let mut b_st = vec![0.0; order];
        // p = T⁻¹ (L x + e_0 s_0): the stapes term per unit of the input (rigid: a_st) and,
        // loaded, per unit stapes velocity (`-source r / m`).
        let viscous = p.stapes_viscous_source();
        let (s_input, s_v, s_x) = match &stapes {
            None => (source, 0.0, 0.0),
            Some(s) => (
                source * s.drive_n_s_per_m / s.mass_kg,
                viscous - source * s.resistance_n_s_per_m / s.mass_kg,
                -source * s.stiffness_n_per_m / s.mass_kg,
            ),
        };
        let (vs, xs) = (STATES * n, STATES * n + 1);
        let add_pressure_row = |a: &mut Mat<f64>, b: &mut [f64], row: usize, i: usize, weight: f64| {
            for (j, lj) in locals.iter().enumerate() {
                let g = weight * tinv[(i, j)];
                for c in 0..STATES {
                    a[(row, STATES * j + c)] += g * lj.ell[c];
                }
            }
            b[row] += weight * tinv[(i, 0)] * s_input;
            if stapes.is_some() {
                a[(row, vs)] += weight * tinv[(i, 0)] * s_v;
            }
            if stiff != 0.0 {
                a[(row, xs)] += weight * tinv[(i, 0)] * s_x;
            }
            if let Some(hel) = &helicotrema {
                let g = weight * tinv[(i, n - 1)] * hel.source_per_flow;
                for (j, w) in widths.iter().enumerate() {
                    a[(row, STATES * j + U_R)] += g * w * dx;
                }
                if stapes.is_some() {
                    a[(row, vs)] += g * p.stapes_area_m2;
                }
            }
        };
        for (i, li) in locals.iter().enumerate() {
            add_pressure_row(&mut a, &mut b_st, STATES * i + U_R, i, li.b[U_R]);
        }
        if let Some(s) = &stapes {
            // v' = (f v_in - r v - k x - Ast p_0) / m, x' = v.
            a[(vs, vs)] -= s.resistance_n_s_per_m / s.mass_kg;
            b_st[vs] += s.drive_n_s_per_m / s.mass_kg;
            add_pressure_row(&mut a, &mut b_st, vs, 0, -s.area_m2 / s.mass_kg);
            if stiff != 0.0 {
                a[(vs, xs)] -= stiff / s.mass_kg;
                a[(xs, vs)] = 1.0;
            }
        }
        Ok((a, b_st))
    }

    /// Eigenvalues of the linearised state matrix, and the summary of [`Stability`].
    ///
    /// A dense nonsymmetric eigenvalue problem of order `5N` (about 15 s at N = 700 on one
    /// core). The matrix is balanced first (its entries span some twenty decades, which
    /// otherwise costs the eigenvalues their accuracy).
    pub fn stability(&self) -> Result<(Stability, Vec<c64>), LinearError> {
        let (mut a, _) = self.state_space()?;
        balance(&mut a);
        let order = a.nrows();
        let eig = a.eigenvalues().map_err(|_| LinearError::NoConvergence { size: order })?;
        let mut worst = c64::new(f64::NEG_INFINITY, 0.0);
        let mut unstable = 0;
        let mut max_mod = 0.0f64;
        for e in &eig {
            if e.re > worst.re {
                worst = *e;
            }
            if e.re >= 0.0 || e.re.is_nan() {
                unstable += 1;
            }
            max_mod = max_mod.max((e.re * e.re + e.im * e.im).sqrt());
        }
        let s = Stability {
            max_real_part_per_s: worst.re,
            frequency_of_max_hz: worst.im.abs() / (2.0 * std::f64::consts::PI),
            unstable_modes: unstable,
            max_modulus_per_s: max_mod,
            order,
        };
        Ok((s, eig))
    }

    /// The steady-state response of the linearised model to an input acceleration
    /// `a(t) = Re(A e^{jωt})` of complex amplitude `accel_amplitude` (m/s²): the stapes
    /// acceleration itself for a rigid stapes, the input `v_in' ` driving the middle-ear load
    /// otherwise.
    pub fn frequency_response(
        &self,
        frequency_hz: f64,
        accel_amplitude: c64,
    ) -> Result<FrequencyResponse, LinearError> {
        let sys = PhasorSystem::new(self, frequency_hz, None)?;
        let n = sys.h.len();
        let jw = sys.jw;
        let mut rhs = Mat::<c64>::zeros(n, 1);
        rhs[(0, 0)] = accel_amplitude * sys.v_per_input * sys.s_per_v;
        rhs[(n - 1, 0)] += sys.last_rhs_per_input * accel_amplitude;
        let p = sys.lu.solve(&rhs);
        let p0 = p[(0, 0)];
        let v_st = sys.v_per_input * accel_amplitude + sys.v_per_p0 * p0;
        let source_pa = accel_amplitude / jw / crate::stimulus::STAPES_VELOCITY_PER_PA;
        let ear_canal = match self.stapes_load().and_then(|s| s.ear_canal) {
            Some(e) => source_pa - v_st / jw * e.pressure_per_displacement_pa_per_m,
            None => source_pa,
        };
        let mut out = FrequencyResponse {
            stapes_velocity_m_per_s: v_st,
            ear_canal_pressure_pa: ear_canal,
            frequency_hz,
            rl_displacement_m: Vec::with_capacity(n),
            bm_displacement_m: Vec::with_capacity(n),
            rl_velocity_m_per_s: Vec::with_capacity(n),
            ohc_potential_v: Vec::with_capacity(n),
            pressure_pa: Vec::with_capacity(n),
        };
        for (i, hi) in sys.h.iter().enumerate() {
            let pi = p[(i, 0)];
            if !(pi.re.is_finite() && pi.im.is_finite()) {
                return Err(LinearError::Singular { frequency_hz });
            }
            out.rl_displacement_m.push(hi[XI_R] * pi);
            out.bm_displacement_m.push((hi[XI_R] + hi[XI_O]) * pi);
            out.rl_velocity_m_per_s.push(hi[U_R] * pi);
            out.ohc_potential_v.push(hi[V] * pi);
            out.pressure_pa.push(pi);
        }
        Ok(out)
    }

    /// The linearised model's answer at the stapes to a MET current injected in each segment:
    /// element `i` is the stapes velocity (m/s) per ampere of complex amplitude of a current
    /// `ΔI_i(t) = Re(ΔI e^{jωt})` added to segment `i`'s MET current (the term `g ΔI / (C +
    /// Cg)` of its `V'`), with no input at the stapes. The middle ear's own load answers with
    /// the cochlea; with the two-port's ear canal the probe records `p_ec = -c v / (jω)` of it
    /// (`c` = [`super::params::EarCanal::pressure_per_displacement_pa_per_m`]).
    ///
    /// This is the Green's function of the emission: the nonlinear model is the linearised one
    /// driven by the Boltzmann remainder `n_i = I(z_i) - z_i` of every segment, so a
    /// distortion product at the stapes is exactly `Σ_i G_i N_i(f_dp)`, `N_i` the remainder's
    /// complex amplitude at `f_dp` (the linearised model's superposition; see
    /// [`crate::oae::source_profile`]). One transposed solve of the fluid system gives every
    /// `G_i` at once (`p(0) = yᵀ r` with `Mᵀ y = e_0`).
    ///
    /// `met_slope`, if given, linearises each segment's MET about a working point instead of
    /// rest: `I(z) ≈ s_i z` (`s_i` dimensionless, 1 at rest; one per segment). The split
    /// `I(z) = s_i z + (I(z) - s_i z)` is exact for any `s_i`, so the model is then this
    /// linearisation driven by `I(z) - s_i z`; with `s_i` the mean slope under the primaries,
    /// `G_i` is the path a distortion product actually takes (its amplification suppressed where
    /// the primaries saturate the MET).
    pub fn met_current_to_stapes(&self, frequency_hz: f64, met_slope: Option<&[f64]>) -> Result<Vec<c64>, LinearError> {
        if let Some(s) = met_slope {
            if s.len() != self.segments() || s.iter().any(|x| !x.is_finite()) {
                return Err(LinearError::BadSlopes { len: s.len(), segments: self.segments() });
            }
        }
        let sys = PhasorSystem::new(self, frequency_hz, met_slope)?;
        let n = sys.h.len();
        let jw = sys.jw;
        let zero = c64::new(0.0, 0.0);
        let mut e0 = Mat::<c64>::zeros(n, 1);
        e0[(0, 0)] = c64::new(1.0, 0.0);
        let y = sys.lu.solve_transpose(&e0);
        let helicotrema = self.config().params.helicotrema();
        let widths = &self.segment_table().width_m;
        let dx = self.config().params.dx_m();
        let y_last = y[(n - 1, 0)];
        let mut out = Vec::with_capacity(n);
        for (i, l) in self.locals().iter().enumerate() {
            let l = &sloped(l, met_slope.map(|s| s[i]));
            // g_i = (jω I - A_i)⁻¹ e_V met_gain: the segment's states per ampere.
            let g = local_solve(l, jw, |r| if r == V { l.met_gain } else { 0.0 })
                .ok_or(LinearError::Singular { frequency_hz })?;
            // Its fluid row `ell · g` on the right of row i; with a helicotrema resistance the
            // RL velocity's flow also on the right of the last row.
            let mut r: c64 = (0..STATES).map(|c| g[c] * l.ell[c]).sum();
            let mut total = y[(i, 0)] * r;
            if let Some(hel) = &helicotrema {
                r = g[U_R] * (hel.source_per_flow * widths[i] * dx);
                total += y_last * r;
            }
            let v = sys.v_per_p0 * total;
            if !(v.re.is_finite() && v.im.is_finite()) {
                return Err(LinearError::Singular { frequency_hz });
            }
            out.push(if sys.v_per_p0 == zero { zero } else { v });
        }
        Ok(out)
    }
}

/// Segment `l` with its small-signal MET scaled by `slope` (`I'(z) = slope`), or as it is.
fn sloped(l: &super::micromechanics::Local, slope: Option<f64>) -> super::micromechanics::Local {
    let mut l = *l;
    if let Some(s) = slope {
        l.a[V][XI_R] *= s;
        l.a[V][U_R] *= s;
    }
    l
}

/// `(jω I - A_i)⁻¹ f` for segment `l` and the input column `f(r)`, or `None` if singular.
fn local_solve(l: &super::micromechanics::Local, jw: c64, f: impl Fn(usize) -> f64) -> Option<[c64; STATES]> {
    let m = Mat::<c64>::from_fn(STATES, STATES, |r, c| {
        let d = if r == c { jw } else { c64::new(0.0, 0.0) };
        d - c64::new(l.a[r][c], 0.0)
    });
    let rhs = Mat::<c64>::from_fn(STATES, 1, |r, _| c64::new(f(r), 0.0));
    let x = m.partial_piv_lu().solve(&rhs);
    let hi: [c64; STATES] = std::array::from_fn(|r| x[(r, 0)]);
    hi.iter().all(|z| z.re.is_finite() && z.im.is_finite()).then_some(hi)
}

/// The linearised model at one frequency with the segments eliminated: each segment's
/// `q_i = h_i p_i`, `h_i = (jω I - A_i)⁻¹ b_i`, turns the fluid rows into one complex
/// tridiagonal system `M p = r` (with a dense last row when the helicotrema is resistive),
/// factored by faer's sparse LU.
struct PhasorSystem {
    jw: c64,
    /// `h_i`, the segment states per pascal.
    h: Vec<[c64; STATES]>,
    lu: faer::sparse::linalg::solvers::Lu<usize, c64>,
    /// The stapes velocity per unit input acceleration (rigid: `1 / (jω)`).
    v_per_input: c64,
    /// The stapes velocity per pascal of `p(0)` (0 when rigid).
    v_per_p0: c64,
    /// Row 0's source per unit stapes velocity.
    s_per_v: c64,
    /// The last row's right-hand side per unit input acceleration (the helicotrema's flow).
    last_rhs_per_input: c64,
}

impl PhasorSystem {
    /// The system at `frequency_hz`, each segment's small-signal MET scaled by `met_slope[i]`
    /// if given (see [`Cochlea::met_current_to_stapes`]).
    fn new(cochlea: &Cochlea, frequency_hz: f64, met_slope: Option<&[f64]>) -> Result<Self, LinearError> {
        if !(frequency_hz.is_finite() && frequency_hz > 0.0) {
            return Err(LinearError::BadFrequency { value: frequency_hz });
        }
        let omega = 2.0 * std::f64::consts::PI * frequency_hz;
        let jw = c64::new(0.0, omega);
        let locals = cochlea.locals();
        let n = locals.len();
        let singular = LinearError::Singular { frequency_hz };
        let mut h = Vec::with_capacity(n);
        for (i, l) in locals.iter().enumerate() {
            let l = sloped(l, met_slope.map(|s| s[i]));
            h.push(local_solve(&l, jw, |r| l.b[r]).ok_or(singular.clone())?);
        }
        let t = cochlea.pressure_matrix();
        let p_par = &cochlea.config().params;
        let source = -p_par.fluid_density_kg_per_m3 * p_par.stapes_area_m2 / p_par.dx_m();
        // The stapes velocity per unit input acceleration and per pascal of p(0): rigid,
        // v = a / (jω); loaded, v = (f a / (jω) - Ast p_0) / z with z = r + jω m + k / (jω).
        // Row 0's source is `source a_st + viscous v = (source jω + viscous) v`.
        let zero = c64::new(0.0, 0.0);
        let (v_per_input, v_per_p0) = match cochlea.stapes_load() {
            None => (c64::new(1.0, 0.0) / jw, zero),
            Some(s) => {
                let (re, im) = s.impedance(omega);
                let z = c64::new(re, im);
                (c64::new(s.drive_n_s_per_m, 0.0) / (jw * z), c64::new(-s.area_m2, 0.0) / z)
            }
        };
        let s_per_v = jw * source + p_par.stapes_viscous_source();
        // With a helicotrema resistance, row N-1 holds `-source_per_flow · U` on the left,
        // `U = Ast v + Σ w_j u_r,j dx`: a dense last row (and a term of the input on the right).
        let mut last_row = vec![zero; n];
        let mut last_rhs_per_input = zero;
        if let Some(hel) = p_par.helicotrema() {
            let spf = c64::new(hel.source_per_flow, 0.0);
            let widths = &cochlea.segment_table().width_m;
            for (j, (hj, w)) in h.iter().zip(widths).enumerate() {
                last_row[j] -= spf * hj[U_R] * (w * p_par.dx_m());
            }
            last_row[0] -= spf * v_per_p0 * p_par.stapes_area_m2;
            last_rhs_per_input = spf * v_per_input * p_par.stapes_area_m2;
        }
        let mut triplets = Vec::with_capacity(4 * n);
        for i in 0..n {
            let ell_h: c64 = (0..STATES).map(|c| h[i][c] * locals[i].ell[c]).sum();
            let stapes = if i == 0 { s_per_v * v_per_p0 } else { zero };
            let diag = c64::new(t.diag[i], 0.0) - ell_h - stapes;
            if i + 1 == n {
                last_row[i] += diag;
                if i > 0 {
                    last_row[i - 1] += c64::new(t.sub[i], 0.0);
                }
                for (j, &v) in last_row.iter().enumerate() {
                    if v != zero {
                        triplets.push(Triplet::new(i, j, v));
                    }
                }
                continue;
            }
            triplets.push(Triplet::new(i, i, diag));
            if i > 0 {
                triplets.push(Triplet::new(i, i - 1, c64::new(t.sub[i], 0.0)));
            }
            triplets.push(Triplet::new(i, i + 1, c64::new(t.sup[i], 0.0)));
        }
        let sys = SparseColMat::<usize, c64>::try_new_from_triplets(n, n, &triplets).map_err(|_| singular.clone())?;
        let lu = sys.sp_lu().map_err(|_| singular)?;
        Ok(Self { jw, h, lu, v_per_input, v_per_p0, s_per_v, last_rhs_per_input })
    }
}

/// The cochlear input impedance `Z_c = p(0) / (A_st v_st)` at `frequency_hz`, Pa·s/m³
/// (acoustic: base pressure per volume velocity of the stapes), of the linearised model of
/// `config` (its MET linearised, or off) with the stapes moved rigidly, so that the cochlea
/// alone answers (the middle ear's own load removed).
pub fn input_impedance(config: &CochleaConfig, frequency_hz: f64) -> Result<c64, LinearError> {
    let mut c = config.clone();
    c.params.stapes = super::params::Stapes::Rigid;
    c.threads = super::params::Threads::One;
    c.met = match c.met {
        super::params::Met::Off => super::params::Met::Off,
        _ => super::params::Met::Linear,
    };
    let cochlea = Cochlea::new(c)?;
    let r = cochlea.frequency_response(frequency_hz, c64::new(1.0, 0.0))?;
    // A unit input acceleration moves a rigid stapes at v = 1 / (jω).
    let v = c64::new(0.0, -1.0 / (2.0 * std::f64::consts::PI * frequency_hz));
    Ok(r.pressure_pa[0] / (v * cochlea.config().params.stapes_area_m2))
}

/// Balances `a` in place by a diagonal similarity `D⁻¹ A D` with powers of two (Parlett &
/// Reinsch 1969, as in EISPACK `balanc`): row and column norms are made comparable, which
/// leaves the eigenvalues exactly as they were and makes them far better conditioned.
pub fn balance(a: &mut Mat<f64>) {
    const RADIX: f64 = 2.0;
    let n = a.nrows();
    loop {
        let mut converged = true;
        for i in 0..n {
            let (mut c, mut r) = (0.0, 0.0);
            for j in 0..n {
                if j != i {
                    c += a[(j, i)].abs();
                    r += a[(i, j)].abs();
                }
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let s = c + r;
            let mut f = 1.0;
            let mut g = r / RADIX;
            while c < g {
                f *= RADIX;
                c *= RADIX * RADIX;
            }
            g = r * RADIX;
            while c >= g {
                f /= RADIX;
                c /= RADIX * RADIX;
            }
            if (c + r) / f < 0.95 * s {
                converged = false;
                for j in 0..n {
                    a[(i, j)] /= f;
                    a[(j, i)] *= f;
                }
            }
        }
        if converged {
            break;
        }
    }
}
