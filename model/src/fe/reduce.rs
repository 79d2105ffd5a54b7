//! From the 2-D box to the 1-D active model.
//!
//! A 1-D long-wave fluid lacks the 2-D near-field mass: with the same `k`, `m`, `η` a 1-D model
//! peaks millimetres apical of the FE. The missing mass is taken from the FE itself:
//!
//! 1. condense the incompressible fluid onto the BM: `M_fl = ρ Cᵀ H⁻¹ C` (kg per unit depth;
//!    `(Z_b - ω² M_fl) W = f` is the BM equation with the fluid eliminated);
//! 2. subtract the 1-D long-wave matrix on the same nodes, `M_1d = (2ρ/H) Rᵀ K⁻¹ R` with `K`
//!    the 1-D Laplacian (`p'(0) = 0` at the stapes) and `R` the 1-D trace mass. At the
//!    helicotrema the 1-D pressure obeys `p'(L) = -p(L)/ℓ`: the Green's function of that is the
//!    one with `p(L) = 0` plus the constant `ℓ`, so `ℓ` is read off the FE as the far-field
//!    offset `(M_fl - M_1d)_ij / ((2ρ/H) dx²)` between nodes more than `6H` apart;
//! 3. the near-field mass per area is the local row sum of the difference,
//!    `m_nf(x_i) = Σ_{|x_j - x_i| ≤ 3H} (M_fl - M_1d)_ij / dx` (≈ 2ρH/3 for a deep chamber).
//!
//! The FE place map (peak place of a log-spaced sweep) is inverted to give each active-model
//! segment its characteristic frequency, and hysteretic damping becomes the viscous
//! `r = η k / (2π CF)` (hysteretic damping is not causal in time). [`FeSegments`] is the
//! exported set; [`FeSegments::long_wave_response`] is the passive 1-D frequency-domain model
//! built from it, whose peaks must land on the FE's.

use faer::prelude::*;
use faer::sparse::{SparseColMat, Triplet};
use faer::{c64, Mat, Side};
use serde::{Deserialize, Serialize};

use super::params::OutOfRange;
use super::params::{FeParams, MeshParams};
use super::{FeError, FeModel};

/// The schema tag of an exported segment set.
/// Version 2: the `active` block moves the resonance map (`resonance_shift`) and the partition
/// is the BM's own mass (version 1's calibration put the near-field mass on it).
pub const SCHEMA: &str = "corti.fe_segments/2";

/// Where an exported set came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// Program and version that wrote it.
    pub generator: String,
    /// The box model's parameters.
    pub fe: FeParams,
    /// The mesh the FE was solved on.
    pub mesh: MeshParams,
    /// Frequencies of the place-map sweep, Hz.
    pub sweep_hz: Vec<f64>,
    /// FE peak place of each sweep frequency, m.
    pub sweep_peak_place_m: Vec<f64>,
}

/// One active-model segment's mechanics, from the FE.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeSegment {
    /// Cell centre, m from the base.
    pub x_m: f64,
    /// Cell length, m.
    pub dx_m: f64,
    /// Characteristic frequency from the FE place map, Hz.
    pub cf_hz: f64,
    /// BM stiffness per area, N/m³.
    pub k_n_per_m3: f64,
    /// BM mass per area, kg/m².
    pub m_bm_kg_per_m2: f64,
    /// Near-field fluid mass per area, kg/m².
    pub m_nf_kg_per_m2: f64,
    /// Hysteretic loss factor.
    pub eta: f64,
    /// Equivalent viscous resistance `η k / (2π CF)`, Pa·s/m.
    pub r_pa_s_per_m: f64,
}

/// One knot of the MET profile along the cochlea: the factor on the MET sensitivity, relative
/// to the 1 kHz one, that gives the segments of characteristic frequency `frequency_hz` the
/// default model's active gain at that frequency. Between knots it is interpolated linearly in
/// `ln f` and `ln ψ`; outside the knots the end knot's factor holds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationKnot {
    /// The knot's frequency, Hz (the segments' `cf_hz` are interpolated against it).
    pub frequency_hz: f64,
    /// The factor on `alpha_d`, `alpha_v` here, relative to [`ActiveCalibration::met_sensitivity_scale`].
    pub met_sensitivity_rel: f64,
    /// The default model's active gain at this frequency (the target), dB.
    pub target_gain_db: f64,
    /// The calibrated set's active gain at this frequency, dB.
    pub gain_db: f64,
}

/// The relative MET sensitivity of `profile` at `frequency_hz` (1 for an empty profile).
pub fn profile_at(profile: &[CalibrationKnot], frequency_hz: f64) -> f64 {
    let (Some(first), Some(last)) = (profile.first(), profile.last()) else {
        return 1.0;
    };
    if frequency_hz <= first.frequency_hz {
        return first.met_sensitivity_rel;
    }
    if frequency_hz >= last.frequency_hz {
        return last.met_sensitivity_rel;
    }
    let j = profile.partition_point(|k| k.frequency_hz <= frequency_hz).clamp(1, profile.len() - 1);
    let (a, b) = (&profile[j - 1], &profile[j]);
    let t = (frequency_hz / a.frequency_hz).ln() / (b.frequency_hz / a.frequency_hz).ln();
    (a.met_sensitivity_rel.ln() + t * (b.met_sensitivity_rel.ln() - a.met_sensitivity_rel.ln())).exp()
}

/// One knot of the resonance shift: the active segment at `place_m` resonates at the FE's
/// characteristic frequency of the place `place_m + shift_m`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShiftKnot {
    /// Place along the BM, m from the base.
    pub place_m: f64,
    /// Shift, m (negative: the segment resonates at the frequency of a more basal FE place).
    pub shift_m: f64,
}

/// The shift of `knots` at `x_m`, m: linear between knots, the end knots' values beyond them,
/// 0 for no knots.
pub fn shift_at(knots: &[ShiftKnot], x_m: f64) -> f64 {
    let (Some(first), Some(last)) = (knots.first(), knots.last()) else {
        return 0.0;
    };
    if x_m <= first.place_m {
        return first.shift_m;
    }
    if x_m >= last.place_m {
        return last.shift_m;
    }
    let j = knots.partition_point(|k| k.place_m <= x_m).clamp(1, knots.len() - 1);
    let (a, b) = (&knots[j - 1], &knots[j]);
    a.shift_m + (x_m - a.place_m) / (b.place_m - a.place_m) * (b.shift_m - a.shift_m)
}

/// How the active model runs on an exported set, calibrated by
/// [`active::fe_maps::calibrate`](crate::active::fe_maps::calibrate) (`corti fe --export` writes it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActiveCalibration {
    /// `R_me`, the middle-ear resistance that the stapes sees, matched to the box's cochlear
    /// input impedance `|Z_c|` at 1 kHz (per unit depth), Pa·s/m³.
    pub middle_ear_resistance_pa_s_per_m3: f64,
    /// `R_f`, the viscous resistance of the flow along the chambers, Pa·s/m⁴.
    pub fluid_resistance_pa_s_per_m4: f64,
    /// `Mh`, the helicotrema's acoustic mass, kg/m⁴ (per unit depth).
    pub helicotrema_mass_kg_per_m4: f64,
    /// `Rh`, the helicotrema's resistance, Pa·s/m³ (per unit depth).
    pub helicotrema_resistance_pa_s_per_m3: f64,
    /// `ψ`, the factor on both MET sensitivities `alpha_d`, `alpha_v`, chosen so that the
    /// linearised model has the default model's active gain at 1 kHz.
    pub met_sensitivity_scale: f64,
    /// `χ`, the factor on `Imax`: the MET saturates at the same sound level as in the default
    /// model (the small-signal MET current at the 1 kHz peak per pascal, over the default's).
    pub met_saturation_scale: f64,
    /// The default model's active gain at 1 kHz that `ψ` reproduces, dB.
    pub target_gain_db: f64,
    /// The calibrated set's active gain at 1 kHz (linearised, peak over passive peak), dB.
    pub gain_1khz_db: f64,
    /// The largest real part of the calibrated linearised model's eigenvalues, 1/s (< 0).
    pub max_real_part_per_s: f64,
    /// The MET factors along the cochlea, relative to the 1 kHz ones, by characteristic
    /// frequency (increasing). Empty: the same factors everywhere.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub profile: Vec<CalibrationKnot>,
    /// Where each active segment takes its resonance from the FE's place map (increasing
    /// places): chosen so that the linearised active model's peaks land on the FE's peaks.
    #[serde(default)]
    pub resonance_shift: Vec<ShiftKnot>,
}

/// The exported FE-derived parameter set of the active model (per unit depth of the box).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeSegments {
    /// Must be [`SCHEMA`].
    pub schema: String,
    /// How it was made.
    pub provenance: Provenance,
    /// BM length, m.
    pub length_m: f64,
    /// Height of each chamber, m: the 1-D fluid has the effective area `H/2` per unit depth.
    pub chamber_height_m: f64,
    /// Fluid density, kg/m³.
    pub fluid_density_kg_per_m3: f64,
    /// `ℓ` of the helicotrema's Robin condition `p'(L) = -p(L) / ℓ`, m (from the condensed FE).
    pub helicotrema_length_m: f64,
    /// The segments, base to apex.
    pub segments: Vec<FeSegment>,
    /// The calibration of the active model on this set, or none (a bare FE reduction: the
    /// active model then keeps a rigid stapes and unscaled maps, and is unstable at gain 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub active: Option<ActiveCalibration>,
}

/// A malformed or inconsistent exported set.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SegmentsError {
    /// The schema tag is not [`SCHEMA`].
    #[error("schema is `{found}`, expected `{SCHEMA}` (sets of another version: export them again with `corti fe --export`)")]
    Schema {
        /// The tag found.
        found: String,
    },
    /// A value out of range.
    #[error(transparent)]
    OutOfRange(#[from] OutOfRange),
}

fn bad(field: String, value: f64, bound: &'static str) -> SegmentsError {
    SegmentsError::OutOfRange(OutOfRange::new(field, value, bound))
}

impl FeSegments {
    /// Checks the schema tag and every value (finite, positive, ordered, covering `L`).
    pub fn validate(&self) -> Result<(), SegmentsError> {
        if self.schema != SCHEMA {
            return Err(SegmentsError::Schema { found: self.schema.clone() });
        }
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(bad(name.into(), v, "finite and > 0"))
            }
        };
        pos("length_m", self.length_m)?;
        pos("chamber_height_m", self.chamber_height_m)?;
        pos("fluid_density_kg_per_m3", self.fluid_density_kg_per_m3)?;
        pos("helicotrema_length_m", self.helicotrema_length_m)?;
        let n = self.segments.len();
        if !(8..=20_000).contains(&n) {
            return Err(bad("segments.len()".into(), n as f64, "in 8..=20000"));
        }
        let mut covered = 0.0;
        let mut last_x = f64::NEG_INFINITY;
        for (i, s) in self.segments.iter().enumerate() {
            let f = |name: &str| format!("segments[{i}].{name}");
            pos(&f("dx_m"), s.dx_m)?;
            pos(&f("cf_hz"), s.cf_hz)?;
            pos(&f("k_n_per_m3"), s.k_n_per_m3)?;
            pos(&f("m_bm_kg_per_m2"), s.m_bm_kg_per_m2)?;
            pos(&f("eta"), s.eta)?;
            pos(&f("r_pa_s_per_m"), s.r_pa_s_per_m)?;
            if !(s.m_nf_kg_per_m2.is_finite() && s.m_nf_kg_per_m2 >= 0.0) {
                return Err(bad(f("m_nf_kg_per_m2"), s.m_nf_kg_per_m2, "finite and >= 0"));
            }
            if !(s.x_m.is_finite() && s.x_m > last_x && s.x_m > 0.0 && s.x_m < self.length_m) {
                return Err(bad(f("x_m"), s.x_m, "increasing, inside (0, length_m)"));
            }
            last_x = s.x_m;
            covered += s.dx_m;
        }
        if (covered - self.length_m).abs() > 1e-9 * self.length_m {
            return Err(bad("sum of segments[].dx_m".into(), covered, "equal to length_m"));
        }
        if let Some(c) = &self.active {
            pos("active.middle_ear_resistance_pa_s_per_m3", c.middle_ear_resistance_pa_s_per_m3)?;
            pos("active.met_sensitivity_scale", c.met_sensitivity_scale)?;
            pos("active.fluid_resistance_pa_s_per_m4", c.fluid_resistance_pa_s_per_m4)?;
            pos("active.helicotrema_mass_kg_per_m4", c.helicotrema_mass_kg_per_m4)?;
            pos("active.helicotrema_resistance_pa_s_per_m3", c.helicotrema_resistance_pa_s_per_m3)?;
            pos("active.met_saturation_scale", c.met_saturation_scale)?;
            for (name, v) in [
                ("active.target_gain_db", c.target_gain_db),
                ("active.gain_1khz_db", c.gain_1khz_db),
                ("active.max_real_part_per_s", c.max_real_part_per_s),
            ] {
                if !v.is_finite() {
                    return Err(bad(name.into(), v, "finite"));
                }
            }
            let mut last_x = f64::NEG_INFINITY;
            for (j, k) in c.resonance_shift.iter().enumerate() {
                let f = |name: &str| format!("active.resonance_shift[{j}].{name}");
                if !(k.place_m.is_finite() && k.place_m > last_x) {
                    return Err(bad(f("place_m"), k.place_m, "finite and increasing"));
                }
                last_x = k.place_m;
                if !(k.shift_m.is_finite() && k.shift_m.abs() < 0.5 * self.length_m) {
                    return Err(bad(f("shift_m"), k.shift_m, "finite, |shift| < length_m / 2"));
                }
            }
            let mut last_f = 0.0;
            for (j, k) in c.profile.iter().enumerate() {
                let f = |name: &str| format!("active.profile[{j}].{name}");
                if !(k.frequency_hz.is_finite() && k.frequency_hz > last_f) {
                    return Err(bad(f("frequency_hz"), k.frequency_hz, "finite, > 0 and increasing"));
                }
                last_f = k.frequency_hz;
                pos(&f("met_sensitivity_rel"), k.met_sensitivity_rel)?;
                for (name, v) in [("target_gain_db", k.target_gain_db), ("gain_db", k.gain_db)] {
                    if !v.is_finite() {
                        return Err(bad(f(name), v, "finite"));
                    }
                }
            }
        }
        Ok(())
    }

    /// The passive 1-D long-wave model of this set at `frequency_hz`, cell-centred as the active
    /// model: `(H/2) p'' = ρω² W`, `Z W = -p` with `Z = k(1 + iη) - ω²(m_bm + m_nf)`,
    /// `p'(0) = 2ρω² Us` (stapes piston over the SV wall), `p'(L) = -p(L)/ℓ`. Returns the BM
    /// displacement per segment for `us_m` of stapes displacement (m).
    pub fn long_wave_response(&self, frequency_hz: f64, us_m: f64) -> Result<Vec<c64>, FeError> {
        super::check_frequency(frequency_hz)?;
        let n = self.segments.len();
        let w2 = (2.0 * std::f64::consts::PI * frequency_hz).powi(2);
        let a = 0.5 * self.chamber_height_m;
        let rho = self.fluid_density_kg_per_m3;
        let z: Vec<c64> = self
            .segments
            .iter()
            .map(|s| c64::new(s.k_n_per_m3 - w2 * (s.m_bm_kg_per_m2 + s.m_nf_kg_per_m2), s.eta * s.k_n_per_m3))
            .collect();
        // Rows: (A/dx²)(p_{i-1} - 2p_i + p_{i+1}) + (ρω²/Z_i) p_i = 0 with ghost cells for the BCs.
        let mut t = Vec::with_capacity(3 * n);
        let mut rhs = Mat::<c64>::zeros(n, 1);
        for (i, (seg, &zi)) in self.segments.iter().zip(&z).enumerate() {
            let dx = seg.dx_m;
            let c = a / (dx * dx);
            let mut diag = c64::new(rho * w2, 0.0) / zi;
            if i > 0 {
                t.push(Triplet::new(i, i - 1, c64::new(c, 0.0)));
                diag -= c;
            } else {
                // A p'(0) = A · 2ρω²Us: flux into cell 0 through its basal face.
                rhs[(0, 0)] = c64::new(-a * 2.0 * rho * w2 * us_m / dx, 0.0);
            }
            if i + 1 < n {
                t.push(Triplet::new(i, i + 1, c64::new(c, 0.0)));
                diag -= c;
            } else {
                // Robin at the face x = L, half a cell away: p'(L) = -p(L)/ℓ.
                let lam = 1.0 / self.helicotrema_length_m;
                diag -= a / dx * lam / (1.0 + lam * dx / 2.0);
            }
            t.push(Triplet::new(i, i, diag));
        }
        let sing =
            || FeError::Solve { frequency_hz, source: super::SolveError::Singular { relative_residual: f64::NAN } };
        let m = SparseColMat::<usize, c64>::try_new_from_triplets(n, n, &t).map_err(|_| sing())?;
        let p = m.sp_lu().map_err(|_| sing())?.solve(&rhs);
        let w: Vec<c64> = (0..n).map(|i| -p[(i, 0)] / z[i]).collect();
        if w.iter().any(|v| !(v.re.is_finite() && v.im.is_finite())) {
            return Err(sing());
        }
        Ok(w)
    }

    /// Peak place (parabolic refinement) of [`long_wave_response`](Self::long_wave_response), m.
    pub fn long_wave_peak_m(&self, frequency_hz: f64) -> Result<f64, FeError> {
        let w = self.long_wave_response(frequency_hz, 1e-9)?;
        let x: Vec<f64> = self.segments.iter().map(|s| s.x_m).collect();
        let amp: Vec<f64> = w.iter().map(|z| z.norm()).collect();
        Ok(crate::place::peak(&x, &amp).map_or(f64::NAN, |p| p.place_m))
    }
}

/// The condensed fluid of the box on its BM nodes.
#[derive(Debug, Clone)]
pub struct FluidMass {
    /// `M_fl = ρ Cᵀ H⁻¹ C` (nb × nb, kg per unit depth): the incompressible 2-D fluid.
    pub m_fl: Mat<f64>,
    /// `M_1d`, the 1-D long-wave fluid with the helicotrema's Robin length below.
    pub m_1d: Mat<f64>,
    /// `ℓ` of `p'(L) = -p(L)/ℓ`, m: the far-field offset of the FE from the 1-D with `p(L) = 0`.
    pub helicotrema_length_m: f64,
}

/// Condenses the incompressible fluid onto the BM and builds the matching 1-D matrix.
pub fn fluid_mass(model: &FeModel) -> Result<FluidMass, FeError> {
    let mesh = model.mesh();
    let p = model.params();
    let nb = mesh.bm_unknowns;
    let np = mesh.pressure_unknowns;
    let (h, c) = model.system().fluid_parts(nb);
    let sing =
        || FeError::Solve { frequency_hz: 0.0, source: super::SolveError::Singular { relative_residual: f64::NAN } };
    let h: Vec<Triplet<usize, usize, f64>> = h.into_iter().map(|(r, c, v)| Triplet::new(r, c, v)).collect();
    let hm = SparseColMat::<usize, f64>::try_new_from_triplets(np, np, &h).map_err(|_| sing())?;
    let llt = hm.sp_cholesky(Side::Lower).map_err(|_| sing())?;
    let mut cd = Mat::<f64>::zeros(np, nb);
    for &(r, col, v) in &c {
        cd[(r, col)] += v;
    }
    let mut x = cd.clone();
    llt.solve_in_place(x.as_mut());
    let rho = p.fluid_density_kg_per_m3;
    let m_fl = (cd.transpose() * &x) * rho;
    // 1-D: nodes 0..=nx along the BM, p free at 0 (Neumann), p = 0 at nx; W at 1..nx-1.
    let nx = mesh.nx;
    let dx = mesh.dx_m();
    let mut k = Vec::new();
    for e in 0..nx {
        for (a, b, v) in [(0, 0, 1.0), (0, 1, -1.0), (1, 0, -1.0), (1, 1, 1.0)] {
            let (i, j) = (e + a, e + b);
            if i < nx && j < nx {
                k.push(Triplet::new(i, j, v / dx));
            }
        }
    }
    let km = SparseColMat::<usize, f64>::try_new_from_triplets(nx, nx, &k).map_err(|_| sing())?;
    let kl = km.sp_cholesky(Side::Lower).map_err(|_| sing())?;
    let mut r = Mat::<f64>::zeros(nx, nb);
    for w in 0..nb {
        let node = w + 1;
        r[(node, w)] += 2.0 * dx / 3.0;
        r[(node - 1, w)] += dx / 6.0;
        if node + 1 < nx {
            r[(node + 1, w)] += dx / 6.0;
        }
    }
    let mut y = r.clone();
    kl.solve_in_place(y.as_mut());
    let scale = 2.0 * rho / p.chamber_height_m;
    let mut m_1d = (r.transpose() * &y) * scale;
    // Helicotrema length: the median far-field offset between the FE and the Dirichlet 1-D.
    let reach = ((6.0 * p.chamber_height_m / dx).ceil() as usize).max(1);
    let mut offsets = Vec::new();
    let step = (nb / 100).max(1);
    for i in (reach..nb.saturating_sub(reach)).step_by(step) {
        for j in (i + reach..nb.saturating_sub(reach)).step_by(step) {
            offsets.push((m_fl[(i, j)] - m_1d[(i, j)]) / (scale * dx * dx));
        }
    }
    offsets.sort_by(f64::total_cmp);
    let ell = offsets.get(offsets.len() / 2).copied().unwrap_or(0.0).max(0.0);
    for j in 0..nb {
        for i in 0..nb {
            m_1d[(i, j)] += scale * ell * dx * dx;
        }
    }
    Ok(FluidMass { m_fl, m_1d, helicotrema_length_m: ell })
}

/// `m_nf(x_i)` at the interior BM nodes, kg/m² (the row sums of `M_fl - M_1d` over
/// `|x_j - x_i| ≤ 3H`, divided by `dx`), and the helicotrema length `ℓ`, m.
pub fn near_field_mass(model: &FeModel) -> Result<(Vec<f64>, f64), FeError> {
    let FluidMass { m_fl, m_1d, helicotrema_length_m } = fluid_mass(model)?;
    let nb = m_fl.nrows();
    let dx = model.mesh().dx_m();
    let reach = (3.0 * model.params().chamber_height_m / dx).round() as usize;
    let m_nf = (0..nb)
        .map(|i| {
            let (lo, hi) = (i.saturating_sub(reach), (i + reach).min(nb - 1));
            (lo..=hi).map(|j| m_fl[(i, j)] - m_1d[(i, j)]).sum::<f64>() / dx
        })
        .collect();
    Ok((m_nf, helicotrema_length_m))
}

/// Log-spaced frequencies, `count` of them from `lo_hz` to `hi_hz`.
pub fn log_sweep(lo_hz: f64, hi_hz: f64, count: usize) -> Vec<f64> {
    let n = count.max(2);
    (0..n).map(|i| lo_hz * (hi_hz / lo_hz).powf(i as f64 / (n - 1) as f64)).collect()
}

/// Builds the exported set for `segments` active-model cells from `model`, with a place-map
/// sweep over `sweep_hz` solved on `threads` threads (at least two frequencies, whose peaks
/// must be strictly ordered). `generator` names the program.
pub fn export(
    model: &FeModel,
    segments: usize,
    sweep_hz: &[f64],
    threads: usize,
    generator: &str,
) -> Result<FeSegments, FeError> {
    let p = model.params();
    let mesh = model.mesh();
    let mut places = Vec::with_capacity(sweep_hz.len());
    for r in model.sweep(sweep_hz, threads) {
        let r = r?;
        places.push((r.frequency_hz, r.peak_place_m));
    }
    // Ascending in place (descending in frequency).
    places.sort_by(|a, b| a.1.total_cmp(&b.1));
    let (m_nf_nodes, ell) = near_field_mass(model)?;
    let ell = if ell > 0.0 { ell } else { 0.5 * p.helicotrema_gap_m };
    // m_nf at interior nodes x_1..x_{nx-1}; interpolate linearly, constant beyond.
    let node_x: Vec<f64> = (1..mesh.nx).map(|i| mesh.x_m[i]).collect();
    let interp = |xs: &[f64], ys: &[f64], x: f64| -> f64 {
        if x <= xs[0] {
            return ys[0];
        }
        if x >= xs[xs.len() - 1] {
            return ys[ys.len() - 1];
        }
        let k = xs.partition_point(|&v| v < x);
        let t = (x - xs[k - 1]) / (xs[k] - xs[k - 1]);
        ys[k - 1] + t * (ys[k] - ys[k - 1])
    };
    // Inverse place map: log f linear in x between sweep points; beyond the sweep, the ratio to
    // Greenwood's map at the last point is kept.
    let px: Vec<f64> = places.iter().map(|q| q.1).collect();
    let log_cf = log_cf_map(p.greenwood, places.clone());
    let dx = p.length_m / segments as f64;
    let segs = (0..segments)
        .map(|i| {
            let x = (i as f64 + 0.5) * dx;
            let k = p.stiffness.at(&p.greenwood, x);
            let cf = log_cf(x).exp();
            FeSegment {
                x_m: x,
                dx_m: dx,
                cf_hz: cf,
                k_n_per_m3: k,
                m_bm_kg_per_m2: p.bm_mass_kg_per_m2,
                m_nf_kg_per_m2: interp(&node_x, &m_nf_nodes, x).max(0.0),
                eta: p.loss_factor,
                r_pa_s_per_m: p.loss_factor * k / (2.0 * std::f64::consts::PI * cf),
            }
        })
        .collect();
    Ok(FeSegments {
        schema: SCHEMA.into(),
        provenance: Provenance {
            generator: generator.into(),
            fe: p.clone(),
            mesh: *model.mesh_params(),
            sweep_hz: places.iter().map(|q| q.0).collect(),
            sweep_peak_place_m: px.clone(),
        },
        length_m: p.length_m,
        chamber_height_m: p.chamber_height_m,
        fluid_density_kg_per_m3: p.fluid_density_kg_per_m3,
        helicotrema_length_m: ell,
        segments: segs,
        active: None,
    })
}

/// Rejects a calibration sweep shorter than `min`.
fn need_frequencies(freqs: &[f64], min: usize, bound: &'static str) -> Result<(), FeError> {
    if freqs.len() < min {
        return Err(FeError::OutOfRange(super::OutOfRange::new("freqs", freqs.len() as f64, bound)));
    }
    Ok(())
}

/// One pass of the stiffness refit: where the FE puts the peak of `f` at `x_n`, the stiffness
/// there is scaled by `(f_GW(x_n) / f)^2.11` (a BM place scales as `√k`, the fluid loading adds
/// the rest of the exponent), and the power law `k = kC f_GW^kβ` is refitted to those points by
/// least squares in `log k`, `log f_GW`. Returns the refitted coefficient and exponent.
fn refit_pass(model: &FeModel, freqs: &[f64], threads: usize) -> Result<(f64, f64), FeError> {
    let p = model.params();
    let mut pts = Vec::with_capacity(freqs.len());
    for r in model.sweep(freqs, threads) {
        let r = r?;
        let x = r.peak_place_m;
        let target = p.greenwood.frequency_hz(x);
        let k = p.stiffness.at(&p.greenwood, x) * (target / r.frequency_hz).powf(2.11);
        pts.push((target.ln(), k.ln()));
    }
    let n = pts.len() as f64;
    let mx = pts.iter().map(|q| q.0).sum::<f64>() / n;
    let my = pts.iter().map(|q| q.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|q| (q.0 - mx).powi(2)).sum();
    let slope = pts.iter().map(|q| (q.0 - mx) * (q.1 - my)).sum::<f64>() / sxx;
    Ok(((my - slope * mx).exp(), slope))
}

/// Refits the Greenwood power law of the BM stiffness so that the FE peaks of `freqs` land on
/// Greenwood's map (for other chamber heights, masses or loss factors than the reference set):
/// `passes` rounds of [`refit_pass`] on `mesh`. Returns the parameters with the refitted
/// `Stiffness::GreenwoodPowerLaw`.
pub fn calibrate_power_law(
    params: &FeParams,
    mesh: MeshParams,
    freqs: &[f64],
    passes: usize,
    threads: usize,
) -> Result<FeParams, FeError> {
    need_frequencies(freqs, 2, "at least 2 frequencies")?;
    let mut p = params.clone();
    if !matches!(p.stiffness, super::Stiffness::GreenwoodPowerLaw { .. }) {
        p.stiffness = FeParams::default().stiffness;
    }
    for _ in 0..passes {
        let model = FeModel::new(p.clone(), mesh, super::Ordering::NestedDissection)?;
        let (coefficient, exponent) = refit_pass(&model, freqs, threads)?;
        p.stiffness = super::Stiffness::GreenwoodPowerLaw { coefficient, exponent };
    }
    Ok(p)
}

/// `k ∝ CF^2.11` along the FE's place map: the exponent of the stiffness updates.
const PLACE_EXPONENT: f64 = 2.11;
/// Under-relaxation of the point-wise update (the basal peaks respond to stiffness over a few
/// millimetres, so full steps overshoot there).
const RELAXATION: f64 = 0.7;

/// The FE's own place map from a sweep: `ln CF(x)`, linear in `x` between the sweep's peaks and
/// keeping the ratio to Greenwood's map beyond them. `places` are `(frequency_hz, peak_m)`.
fn log_cf_map(greenwood: crate::greenwood::Greenwood, mut places: Vec<(f64, f64)>) -> impl Fn(f64) -> f64 {
    places.sort_by(|a, b| a.1.total_cmp(&b.1));
    let px: Vec<f64> = places.iter().map(|q| q.1).collect();
    let pf: Vec<f64> = places.iter().map(|q| q.0.ln()).collect();
    move |x: f64| {
        let gw = |x: f64| greenwood.frequency_hz(x).ln();
        let n = px.len();
        if n < 2 || x <= px[0] {
            return gw(x) + pf[0] - gw(px[0]);
        }
        if x >= px[n - 1] {
            return gw(x) + pf[n - 1] - gw(px[n - 1]);
        }
        let k = px.partition_point(|&v| v < x);
        pf[k - 1] + (x - px[k - 1]) / (px[k] - px[k - 1]) * (pf[k] - pf[k - 1])
    }
}

/// Calibrates the BM stiffness so that the FE place map is Greenwood's, beyond what a power
/// law can fit. Each pass solves `freqs` and measures the place error as a frequency ratio at
/// each peak, `c_n = ln(f_GW(x_n) / f_n)`; a smooth correction `c(x)` (least-squares cubic in
/// `x / L` through the `c_n`, constant outside the swept places) scales the stiffness,
/// `k ← k · exp(2.11 · 0.7 · c(x))`, on a table of `points` places. A smooth correction keeps
/// `k(x)` free of the ripples that a point-wise one leaves, which flatten the basal peaks.
/// Starts from `params`' stiffness; returns the parameters with a `Stiffness::Table`.
pub fn calibrate_stiffness_table(
    params: &FeParams,
    mesh: MeshParams,
    freqs: &[f64],
    passes: usize,
    points: usize,
    threads: usize,
) -> Result<FeParams, FeError> {
    need_frequencies(freqs, 4, "at least 4 frequencies")?;
    let mut p = params.clone();
    let n = points.max(2);
    let x_m: Vec<f64> = (0..n).map(|i| p.length_m * i as f64 / (n - 1) as f64).collect();
    for _ in 0..passes {
        let model = FeModel::new(p.clone(), mesh, super::Ordering::NestedDissection)?;
        let mut places = Vec::with_capacity(freqs.len());
        for r in model.sweep(freqs, threads) {
            let r = r?;
            places.push((r.frequency_hz, r.peak_place_m));
        }
        let correction = smooth_correction(&p, &places);
        let k: Vec<f64> = x_m
            .iter()
            .map(|&x| p.stiffness.at(&p.greenwood, x) * (PLACE_EXPONENT * RELAXATION * correction(x)).exp())
            .collect();
        p.stiffness = super::Stiffness::Table { x_m: x_m.clone(), n_per_m3: k };
    }
    Ok(p)
}

/// The least-squares cubic in `s = x / L` through `ln(f_GW(x_n) / f_n)` at the peaks, held
/// constant outside the peaks' range.
fn smooth_correction(p: &FeParams, places: &[(f64, f64)]) -> impl Fn(f64) -> f64 {
    const DEGREE: usize = 3;
    let l = p.length_m;
    let rows: Vec<(f64, f64)> = places.iter().map(|&(f, x)| (x / l, (p.greenwood.frequency_hz(x) / f).ln())).collect();
    let (lo, hi) = rows.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), r| (a.min(r.0), b.max(r.0)));
    let mut a = Mat::<f64>::zeros(rows.len(), DEGREE + 1);
    let mut y = Mat::<f64>::zeros(rows.len(), 1);
    for (i, &(s, c)) in rows.iter().enumerate() {
        for d in 0..=DEGREE {
            a[(i, d)] = s.powi(d as i32);
        }
        y[(i, 0)] = c;
    }
    let coef = a.qr().solve_lstsq(&y);
    let coef: Vec<f64> = (0..=DEGREE).map(|d| coef[(d, 0)]).collect();
    move |x: f64| {
        let s = (x / l).clamp(lo, hi);
        coef.iter().rev().fold(0.0, |acc, c| acc * s + c)
    }
}
