//! The active model on the FE box's mechanics: which micromechanics each FE segment gets, and
//! the calibration that `corti fe --export` writes with the set.
//!
//! The FE partition is heavy: `m = m_bm + m_nf` ≈ 0.72 kg/m² per unit depth, two thirds of it
//! the near-field fluid, against 1.5e-3–8.4e-2 kg/m² in Liu & Neely's maps, and its fluid
//! coupling `rho w / (A m)` is ten times weaker. The OHC, MET and membrane maps were tuned for
//! the light partition. The rule, per FE segment `i` with stiffness `k_i` and mass `m_i`:
//!
//! 1. **The OHC feedback as a function of frequency over the BM resonance.** Every OHC, MET
//!    and membrane parameter is taken from the default map at the place `s_i` where the
//!    default BM has the same resonance, `f_GW(s_i L) = sqrt(k_i / m_i) / 2π`
//!    ([`resonance_s`]). The OHC's transfer `xi_o / xi_r` does not depend on the BM's mass, so
//!    it is then the default's at every `f / f_res`.
//! 2. **The damping ratio kept where the default map is more damped.** `r_i = max(r_FE,
//!    2 ζ(s_i) sqrt(k_i m_i))` with the default maps' `ζ(s) = r(s) / (2 m(s) ω_res(s))`
//!    ([`damping_ratio`]): 0.03 at the base to 1.2 at the apex against the FE's constant
//!    `η/2 · f_res/CF` ≈ 0.12. Basal of about 17 mm the FE's loss stands; apically the
//!    default's larger damping removes the slow apical modes that grow with the FE's `η` alone
//!    (at 110–125 Hz, 10–20 1/s).
//! 3. **The MET sensitivity scaled by one factor `ψ`** on `alpha_d` and `alpha_v`: the wave on
//!    the heavy partition has about a third as many wavelengths in its amplifying region, so
//!    the same OHC gives about 22 dB instead of 45. `ψ` is found by bisection so that the
//!    linearised model has the default model's gain at 1 kHz, measured the same way (peak
//!    `|xi_r|`, active over passive).
//! 4. **The saturation at the same sound level**: `Imax` scaled by `χ`, the small-signal MET
//!    current at the 1 kHz peak per pascal over the default model's.
//! 5. **The boundaries of the default model** in the box's units: a middle-ear load on the
//!    stapes matched to the box's cochlear input impedance `|Z_c(1 kHz)|` (measured with a
//!    rigid stapes), the same `M_me / R_me`, and the default fluid's loss rates `R_f A / rho`
//!    and `Rh / Mh`. See [`ActiveParams::with_fe_segments`].

use faer::c64;

use super::linear::LinearError;
use super::params::{ActiveParams, Met, Stapes};
use super::{Cochlea, CochleaConfig, ModelError};
use crate::fe::reduce::{ActiveCalibration, FeSegments};

/// The calibration frequency, Hz.
pub const CALIBRATION_HZ: f64 = 1000.0;

/// The shifted place `s = x_GW(f_res) / L` at which the default maps have the BM resonance
/// `f_res = sqrt(k / m) / 2π` of a segment with stiffness `k` (N/m³) and mass `m` (kg/m²).
/// Below 0 for resonances above the map's base frequency (the maps extrapolate).
pub fn resonance_s(p: &ActiveParams, k: f64, m: f64) -> f64 {
    let f = (k / m).sqrt() / (2.0 * std::f64::consts::PI);
    p.greenwood.place_m(f) / p.length_m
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
    /// No MET sensitivity up to the largest tried reaches the target gain.
    #[error("the active gain at 1 kHz stays at {gain_db:.1} dB (target {target_db:.1} dB) up to a MET sensitivity scale of {scale}")]
    GainNotReached {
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

/// Of the linearised model at `CALIBRATION_HZ` for a unit input acceleration: the peak
/// `|xi_r|` (m), the small-signal MET current over `Imax` there, and `p(0)` (Pa).
fn peak(params: &ActiveParams, met: Met) -> Result<(f64, f64, c64), CalibrationError> {
    let c = Cochlea::new(CochleaConfig { params: params.clone(), met, ..Default::default() })?;
    let r = c.frequency_response(CALIBRATION_HZ, c64::new(1.0, 0.0))?;
    let amp: Vec<f64> = r.rl_displacement_m.iter().map(|z| z.norm()).collect();
    let top = crate::place::peak(&c.segment_table().x_m, &amp).map_or(0.0, |p| p.value);
    let i = amp.iter().enumerate().fold(0, |b, (i, &a)| if a > amp[b] { i } else { b });
    let t = c.segment_table();
    // The small-signal MET current z = alpha_d xi_r + alpha_v u_r at the peak, A.
    let z = r.rl_displacement_m[i] * t.alpha_d[i] + r.rl_velocity_m_per_s[i] * t.alpha_v[i];
    Ok((top, z.norm() / t.imax_a[i], r.pressure_pa[0]))
}

fn gain_db(params: &ActiveParams) -> Result<f64, CalibrationError> {
    let (a, ..) = peak(params, Met::Linear)?;
    let (p, ..) = peak(params, Met::Off)?;
    Ok(20.0 * (a / p).log10())
}

/// Calibrates the active model on `set` (see the module doc): `base` supplies the maps (the
/// default parameters, normally), whose own 1 kHz gain is the target. Returns the set with
/// [`FeSegments::active`] filled in. About 40 linear solves and one eigenvalue problem of
/// order `5N + 1` (a few seconds at N = 700).
pub fn calibrate(set: &FeSegments, base: &ActiveParams) -> Result<FeSegments, CalibrationError> {
    let default = ActiveParams { fe_segments: None, ..base.clone() };
    let (active_default, z_default, _) = peak(&default, Met::Linear)?;
    let (passive_default, ..) = peak(&default, Met::Off)?;
    let target_db = 20.0 * (active_default / passive_default).log10();
    // 1. The cochlear input impedance of the box at 1 kHz with a rigid stapes, passive.
    let mut cal = ActiveCalibration {
        middle_ear_resistance_pa_s_per_m3: 1.0,
        met_sensitivity_scale: 1.0,
        met_saturation_scale: 1.0,
        target_gain_db: target_db,
        gain_1khz_db: 0.0,
        max_real_part_per_s: 0.0,
    };
    let with = |cal: ActiveCalibration| {
        let mut s = set.clone();
        s.active = Some(cal);
        base.clone().with_fe_segments(s)
    };
    let mut rigid = with(cal);
    rigid.stapes = Stapes::Rigid;
    let (_, _, p0) = peak(&rigid, Met::Off)?;
    // Rigid stapes: v = a / (jω) for the unit input acceleration; Z_c = p(0) / (Ast v).
    let v = c64::new(0.0, -1.0 / (2.0 * std::f64::consts::PI * CALIBRATION_HZ));
    cal.middle_ear_resistance_pa_s_per_m3 = (p0 / (v * rigid.stapes_area_m2)).norm();
    // 2. ψ: grow geometrically until the gain passes the target, then bisect in log ψ.
    let gain_at = |psi: f64| -> Result<f64, CalibrationError> {
        gain_db(&with(ActiveCalibration { met_sensitivity_scale: psi, ..cal }))
    };
    let (mut lo, mut hi) = (0.25, 0.25);
    let mut g = gain_at(hi)?;
    while g < target_db {
        lo = hi;
        hi *= 1.25;
        if hi > 16.0 {
            return Err(CalibrationError::GainNotReached { gain_db: g, target_db, scale: lo });
        }
        g = gain_at(hi)?;
    }
    for _ in 0..30 {
        let mid = (lo * hi).sqrt();
        if gain_at(mid)? < target_db {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    cal.met_sensitivity_scale = (lo * hi).sqrt();
    cal.gain_1khz_db = gain_at(cal.met_sensitivity_scale)?;
    // 3. χ: the same MET current per pascal, relative to Imax, at the 1 kHz peak as in the
    //    default model.
    let (_, z_fe, _) = peak(&with(cal), Met::Linear)?;
    cal.met_saturation_scale = z_fe / z_default;
    // 4. Stability of the calibrated linearised model.
    let c = Cochlea::new(CochleaConfig { params: with(cal), met: Met::Linear, ..Default::default() })?;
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
