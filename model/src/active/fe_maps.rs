//! The active model on the FE box's mechanics: which micromechanics each FE segment gets, and
//! the calibration that `corti fe --export` writes with the set.
//!
//! The FE's reduced partition is heavy: `m_bm + m_nf` ≈ 0.72 kg/m² per unit depth, of which
//! the BM is 0.05 and the near-field fluid mass `m_nf` ≈ 2ρH/3 the rest. `m_nf` is the
//! long-wave limit of a fluid loading that depends on the wavenumber κ,
//! `2ρ/κ · (coth κH − 1/(κH))`: near the FE's passive peak (κH ≈ 2) that is 0.81 of the limit,
//! near the amplified peak (κH ≈ 5) 0.48. With it on the BM the fluid coupling
//! `rho w / (A m)` is ten times weaker than in Liu & Neely's maps, the amplified wave about
//! three times longer, the MET needs three times the sensitivity for the same gain, and the
//! nonlinear model self-oscillated at the apex from 0 dB SPL (schema 1 of the export; see
//! `docs/active-model.md`). The rule, per segment `i` at `x_i`:
//!
//! 1. **The BM's own mass**: `m_i = m_bm` (the FE's). The near-field mass is left to the fluid;
//!    what it did for the places (the 1-D model without it peaks 3 mm apical of the FE) the
//!    resonance shift does.
//! 2. **The resonance from the FE's place map, shifted**: `f_i = CF_FE(x_i + s(x_i))`,
//!    `k_i = m_i (2π f_i)²` ([`resonance_hz`]). The shift `s(x)` is calibrated so that the
//!    linearised active model's peaks land on the FE's own peaks at its sweep frequencies
//!    (about −2 mm: the default model's own resonance lies 2.1 mm apical of its place).
//! 3. **The OHC feedback as a function of frequency over the BM resonance**: every OHC, MET
//!    and membrane parameter comes from the default map at the place `s_i` where the default
//!    BM has the same resonance, `f_GW(s_i L) = f_i`.
//! 4. **The damping ratio kept where the default map is more damped**: `ζ_i = max(ζ_FE,
//!    ζ_default(s_i))`, `r_i = 2 ζ_i m_i 2π f_i`, with the FE's `ζ_FE = r_FE / (2 sqrt(k (m_bm +
//!    m_nf)))` ≈ `η/2 · f_res/CF` ≈ 0.1 and the default maps' `ζ(s) = r(s) / (2 m(s) ω_res(s))`
//!    ([`damping_ratio`]; 0.03 at the base to 1.2 at the apex).
//! 5. **The MET sensitivity** scaled by `ψ` on `alpha_d` and `alpha_v` for the default model's
//!    gain at 1 kHz, and below 1 kHz by a profile ([`PROFILE_HZ`]) for the default's gains at
//!    125, 250 and 500 Hz (the unscaled apex has 6–8 dB more, and its slow modes decay more
//!    slowly).
//! 6. **The saturation at the same sound level**: `Imax` scaled by `χ`, the small-signal MET
//!    current at the 1 kHz peak per pascal over the default model's.
//! 7. **The boundaries**: a middle-ear load on the stapes matched to the box's cochlear input
//!    impedance `|Z_c(1 kHz)|` (measured with a rigid stapes), the default's `M_me / R_me`, and
//!    fluid and helicotrema losses chosen for the slowest modes ([`FLUID_LOSS_RATE_PER_S`],
//!    [`HELICOTREMA_MASS_FACTOR`], [`HELICOTREMA_RATE_PER_S`]). See
//!    [`ActiveParams::with_fe_segments`].

use faer::c64;

use super::linear::LinearError;
use super::params::{ActiveParams, Met};
use super::{Cochlea, CochleaConfig, ModelError};
use crate::fe::reduce::{shift_at, ActiveCalibration, CalibrationKnot, FeSegments, ShiftKnot};

/// The calibration frequency, Hz.
pub const CALIBRATION_HZ: f64 = 1000.0;

/// The FE place map's characteristic frequency at `x_m`, Hz: the segments' `cf_hz`,
/// interpolated linearly in `ln f` between cell centres and extrapolated with the end slopes.
pub fn fe_cf_hz(set: &FeSegments, x_m: f64) -> f64 {
    let s = &set.segments;
    let n = s.len();
    let j = s.partition_point(|seg| seg.x_m <= x_m).clamp(1, n - 1);
    let (a, b) = (&s[j - 1], &s[j]);
    let t = (x_m - a.x_m) / (b.x_m - a.x_m);
    (a.cf_hz.ln() + t * (b.cf_hz.ln() - a.cf_hz.ln())).exp()
}

/// The resonance of the active segment at `x_m` on a calibrated set, Hz: the FE's
/// characteristic frequency at `x_m + shift(x_m)`.
pub fn resonance_hz(set: &FeSegments, cal: &ActiveCalibration, x_m: f64) -> f64 {
    fe_cf_hz(set, x_m + crate::fe::reduce::shift_at(&cal.resonance_shift, x_m))
}

/// The damping ratio of the default maps at the shifted place `s`:
/// `ζ = r(s) / (2 m(s) · 2π f_GW(s L))`.
pub fn damping_ratio(p: &ActiveParams, s: f64) -> f64 {
    let w = 2.0 * std::f64::consts::PI * p.greenwood.frequency_hz(s * p.length_m);
    p.bm_resistance_pa_s_per_m.at(s) / (2.0 * p.bm_mass_kg_per_m2.at(s) * w)
}

/// Why a set could not be calibrated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    /// The model could not be built from the set.
    #[error("building the active model: {0}")]
    Model(#[from] ModelError),
    /// A linear solve failed.
    #[error("linear analysis: {0}")]
    Linear(#[from] LinearError),
    /// No MET sensitivity in the range tried reaches the target gain.
    #[error("the active gain at {frequency_hz} Hz stays at {gain_db:.1} dB (target {target_db:.1} dB) with a MET sensitivity scale of {scale}")]
    GainNotReached {
        /// Where, Hz.
        frequency_hz: f64,
        /// The gain reached, dB.
        gain_db: f64,
        /// The target, dB.
        target_db: f64,
        /// The largest scale tried.
        scale: f64,
    },
    /// The calibrated linearised model has a growing mode.
    #[error("the calibrated model is unstable: an eigenvalue with real part {max_real_part_per_s:.3} 1/s at {frequency_hz:.1} Hz")]
    Unstable {
        /// The largest real part, 1/s.
        max_real_part_per_s: f64,
        /// Its frequency, Hz.
        frequency_hz: f64,
    },
}

/// Of the linearised model at `frequency_hz` for a unit input acceleration: the peak `|xi_r|`
/// (m), the small-signal MET current over `Imax` there, and `p(0)` (Pa).
fn peak(params: &ActiveParams, met: Met, frequency_hz: f64) -> Result<(f64, f64, c64), CalibrationError> {
    let c = Cochlea::new(CochleaConfig { params: params.clone(), met, ..Default::default() })?;
    let r = c.frequency_response(frequency_hz, c64::new(1.0, 0.0))?;
    let amp: Vec<f64> = r.rl_displacement_m.iter().map(|z| z.norm()).collect();
    let top = crate::place::peak(&c.segment_table().x_m, &amp).map_or(0.0, |p| p.value);
    let i = amp.iter().enumerate().fold(0, |b, (i, &a)| if a > amp[b] { i } else { b });
    let t = c.segment_table();
    // The small-signal MET current z = alpha_d xi_r + alpha_v u_r at the peak, A.
    let z = r.rl_displacement_m[i] * t.alpha_d[i] + r.rl_velocity_m_per_s[i] * t.alpha_v[i];
    Ok((top, z.norm() / t.imax_a[i], r.pressure_pa[0]))
}

/// The knots of the apical MET profile, Hz: below 1 kHz the MET sensitivity is lowered so
/// that the gain at each knot is the default model's (the last knot, 1 kHz, stays at 1).
pub const PROFILE_HZ: [f64; 4] = [125.0, 250.0, 500.0, 1000.0];

/// `R_f A / rho` of the FE-derived model, 1/s (the default model's is 50 1/s).
///
/// The box's fluid (1 mm chambers per unit depth) on the BM's own mass has apical fluid modes
/// below 100 Hz that the default model's loss rates (50 and 250 1/s) leave at −33 1/s; with
/// these three values the slowest mode of the reference set is −70 1/s, as fast as 80 dB in
/// 150 ms needs (61.4 1/s). Chosen by a scan of the linearised model's eigenvalues
/// (`docs/active-model.md`), not measured.
pub const FLUID_LOSS_RATE_PER_S: f64 = 75.0;
/// `Mh` over the FE's helicotrema, `rho ℓ / A` (ℓ from the condensed FE, 0.57 mm for the
/// reference set): a short opening, nearly an orifice.
pub const HELICOTREMA_MASS_FACTOR: f64 = 0.1;
/// `Rh / Mh` of the FE-derived model, 1/s (the default model's is 250 1/s).
pub const HELICOTREMA_RATE_PER_S: f64 = 1000.0;

/// Rounds of the resonance-shift iteration: the first moves the peaks by up to 2 mm, the
/// third by under 0.05 mm.
const SHIFT_ROUNDS: usize = 4;

/// The set with `cal` as its calibration, in `base`'s maps.
fn with(set: &FeSegments, base: &ActiveParams, cal: &ActiveCalibration) -> ActiveParams {
    let mut s = set.clone();
    s.active = Some(cal.clone());
    base.clone().with_fe_segments(s)
}

/// `|Z_c|` at 1 kHz, the passive cochlear input impedance with a rigid stapes, Pa·s/m³.
fn input_impedance(set: &FeSegments, base: &ActiveParams, cal: &ActiveCalibration) -> Result<f64, CalibrationError> {
    let config = CochleaConfig { params: with(set, base, cal), met: Met::Off, ..Default::default() };
    Ok(super::linear::input_impedance(&config, CALIBRATION_HZ)?.norm())
}

/// The active gain at `frequency_hz` (peak `|xi_r|`, linearised over passive), dB.
fn gain_db(params: &ActiveParams, frequency_hz: f64) -> Result<f64, CalibrationError> {
    let (a, ..) = peak(params, Met::Linear, frequency_hz)?;
    let (p, ..) = peak(params, Met::Off, frequency_hz)?;
    Ok(20.0 * (a / p).log10())
}

/// `ψ` such that the gain at 1 kHz is `target_db`: grown geometrically until the gain passes
/// the target, then bisected in `ln ψ`.
fn sensitivity_for(
    set: &FeSegments,
    base: &ActiveParams,
    cal: &ActiveCalibration,
    target_db: f64,
) -> Result<f64, CalibrationError> {
    let (passive, ..) = peak(&with(set, base, cal), Met::Off, CALIBRATION_HZ)?;
    let gain_at = |psi: f64| -> Result<f64, CalibrationError> {
        let params = with(set, base, &ActiveCalibration { met_sensitivity_scale: psi, ..cal.clone() });
        Ok(20.0 * (peak(&params, Met::Linear, CALIBRATION_HZ)?.0 / passive).log10())
    };
    let (mut lo, mut hi) = (0.0625, 0.0625);
    let mut g = gain_at(hi)?;
    while g < target_db {
        lo = hi;
        hi *= 1.25;
        if hi > 16.0 {
            return Err(CalibrationError::GainNotReached {
                frequency_hz: CALIBRATION_HZ,
                gain_db: g,
                target_db,
                scale: lo,
            });
        }
        g = gain_at(hi)?;
    }
    for _ in 0..20 {
        let mid = (lo * hi).sqrt();
        if gain_at(mid)? < target_db {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok((lo * hi).sqrt())
}

/// The resonance shift that puts the linearised active model's peaks on the FE's: at each
/// FE sweep frequency the active peak lies `δ = x_active - x_FE` from the FE's peak, and the
/// shift at `x_FE` becomes `δ + s(x_FE + δ)` (the segment at `x_FE` takes the resonance of the
/// one at `x_active`). Returns the new knots and the largest `|δ|`, m.
fn next_shift(
    set: &FeSegments,
    params: &ActiveParams,
    cal: &ActiveCalibration,
) -> Result<(Vec<ShiftKnot>, f64), CalibrationError> {
    let c = Cochlea::new(CochleaConfig { params: params.clone(), met: Met::Linear, ..Default::default() })?;
    let x = &c.segment_table().x_m;
    let (lo, hi) = (x[0] + 0.5e-3, set.length_m - 2e-3);
    let mut knots: Vec<ShiftKnot> = Vec::new();
    let mut worst = 0.0f64;
    let sweep = set.provenance.sweep_hz.iter().zip(&set.provenance.sweep_peak_place_m);
    for (&f, &x_fe) in sweep.filter(|(_, &x)| x > lo && x < hi) {
        let r = c.frequency_response(f, c64::new(1.0, 0.0))?;
        let amp: Vec<f64> = r.rl_displacement_m.iter().map(|z| z.norm()).collect();
        let Some(p) = crate::place::peak(x, &amp) else { continue };
        let d = p.place_m - x_fe;
        worst = worst.max(d.abs());
        knots.push(ShiftKnot { place_m: x_fe, shift_m: d + shift_at(&cal.resonance_shift, p.place_m) });
    }
    knots.sort_by(|a, b| a.place_m.total_cmp(&b.place_m));
    knots.dedup_by(|a, b| a.place_m <= b.place_m);
    Ok((knots, worst))
}

/// The apical MET profile: each knot below 1 kHz gets the relative sensitivity that gives the
/// default model's gain at its frequency (bisection in `ln ψ` with the others held, from
/// 500 Hz apical and over again: a knot's factor reaches the next knot's frequency too).
fn apical_profile(
    set: &FeSegments,
    base: &ActiveParams,
    cal: &ActiveCalibration,
    targets: &[f64],
) -> Result<Vec<CalibrationKnot>, CalibrationError> {
    let mut cal = cal.clone();
    let old = std::mem::take(&mut cal.profile);
    for (j, (&f, &target_gain_db)) in PROFILE_HZ.iter().zip(targets).enumerate() {
        cal.profile.push(CalibrationKnot {
            frequency_hz: f,
            met_sensitivity_rel: old.get(j).map_or(1.0, |k| k.met_sensitivity_rel),
            target_gain_db,
            gain_db: 0.0,
        });
    }
    let last = PROFILE_HZ.len() - 1;
    let mut passive = Vec::with_capacity(PROFILE_HZ.len());
    for &f in &PROFILE_HZ {
        passive.push(peak(&with(set, base, &cal), Met::Off, f)?.0);
    }
    let gain_at = |cal: &ActiveCalibration, j: usize| -> Result<f64, CalibrationError> {
        Ok(20.0 * (peak(&with(set, base, cal), Met::Linear, PROFILE_HZ[j])?.0 / passive[j]).log10())
    };
    for _ in 0..2 {
        for j in (0..last).rev() {
            let target = cal.profile[j].target_gain_db;
            let (mut lo, mut hi) = (1.0f64 / 64.0, 4.0f64);
            for _ in 0..16 {
                cal.profile[j].met_sensitivity_rel = (lo * hi).sqrt();
                if gain_at(&cal, j)? < target {
                    lo = cal.profile[j].met_sensitivity_rel;
                } else {
                    hi = cal.profile[j].met_sensitivity_rel;
                }
            }
            cal.profile[j].met_sensitivity_rel = (lo * hi).sqrt();
        }
    }
    for j in 0..PROFILE_HZ.len() {
        cal.profile[j].gain_db = gain_at(&cal, j)?;
    }
    Ok(cal.profile)
}

/// Calibrates the active model on `set` (see the module doc): `base` supplies the maps (the
/// default parameters, normally), whose own gain at 1 kHz is the target. Returns the set
/// with [`FeSegments::active`] filled in. A few hundred linear solves and one eigenvalue
/// problem of order `5N + 1` (tens of seconds at N = 700).
pub fn calibrate(set: &FeSegments, base: &ActiveParams) -> Result<FeSegments, CalibrationError> {
    let default = ActiveParams { fe_segments: None, ..base.clone() };
    let target_db = gain_db(&default, CALIBRATION_HZ)?;
    let (_, z_default, _) = peak(&default, Met::Linear, CALIBRATION_HZ)?;
    // Start from the default's own offset of resonance from place.
    let area_m2 = 0.5 * set.chamber_height_m;
    let rho = set.fluid_density_kg_per_m3;
    let helicotrema_mass_kg_per_m4 = HELICOTREMA_MASS_FACTOR * rho * set.helicotrema_length_m / area_m2;
    let mut cal = ActiveCalibration {
        middle_ear_resistance_pa_s_per_m3: 1.0,
        fluid_resistance_pa_s_per_m4: FLUID_LOSS_RATE_PER_S * rho / area_m2,
        helicotrema_mass_kg_per_m4,
        helicotrema_resistance_pa_s_per_m3: HELICOTREMA_RATE_PER_S * helicotrema_mass_kg_per_m4,
        met_sensitivity_scale: 1.0,
        met_saturation_scale: 1.0,
        target_gain_db: target_db,
        gain_1khz_db: 0.0,
        max_real_part_per_s: 0.0,
        profile: Vec::new(),
        resonance_shift: vec![ShiftKnot { place_m: 0.5 * set.length_m, shift_m: -base.place_shift_m }],
    };
    // The boundaries, the MET sensitivity and the resonance shift depend on one another:
    // a few rounds of each in turn.
    let targets: Vec<f64> = PROFILE_HZ.iter().map(|&f| gain_db(&default, f)).collect::<Result<_, _>>()?;
    for round in 0..SHIFT_ROUNDS {
        cal.middle_ear_resistance_pa_s_per_m3 = input_impedance(set, base, &cal)?;
        cal.met_sensitivity_scale = sensitivity_for(set, base, &cal, target_db)?;
        if round > 0 {
            cal.profile = apical_profile(set, base, &cal, &targets)?;
            cal.met_sensitivity_scale = sensitivity_for(set, base, &cal, target_db)?;
        }
        let (knots, _) = next_shift(set, &with(set, base, &cal), &cal)?;
        cal.resonance_shift = knots;
    }
    cal.middle_ear_resistance_pa_s_per_m3 = input_impedance(set, base, &cal)?;
    cal.met_sensitivity_scale = sensitivity_for(set, base, &cal, target_db)?;
    cal.profile = apical_profile(set, base, &cal, &targets)?;
    cal.gain_1khz_db = gain_db(&with(set, base, &cal), CALIBRATION_HZ)?;
    // χ: the same MET current per pascal, relative to Imax, at the 1 kHz peak as in the
    // default model.
    let (_, z_fe, _) = peak(&with(set, base, &cal), Met::Linear, CALIBRATION_HZ)?;
    cal.met_saturation_scale = z_fe / z_default;
    // Stability of the calibrated linearised model.
    let c = Cochlea::new(CochleaConfig { params: with(set, base, &cal), met: Met::Linear, ..Default::default() })?;
    let (s, _) = c.stability()?;
    cal.max_real_part_per_s = s.max_real_part_per_s;
    if s.unstable_modes > 0 {
        return Err(CalibrationError::Unstable {
            max_real_part_per_s: s.max_real_part_per_s,
            frequency_hz: s.frequency_of_max_hz,
        });
    }
    let mut out = set.clone();
    out.active = Some(cal);
    Ok(out)
}
