//! Parameters of the active model, their defaults (Liu & Neely 2009 table, as the spec of this
//! project fixes them) and their valid ranges.

use serde::{Deserialize, Serialize};

use crate::check::{check, positive, OutOfRange};
use crate::fe::reduce::{FeSegments, SegmentsError};
use crate::greenwood::Greenwood;

/// A quantity that varies along the cochlea, log-quadratic in the shifted place
/// `s = (x - delta) / L`: `ln v(s) = a + b s + c s²`, through the values at the base (`s = 0`),
/// the middle (`s = 0.5`) and the apex (`s = 1`). Basal of `s = 0` the parabola is extrapolated.
/// The map is smooth: abrupt inhomogeneities reflect waves and destabilise the active model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogQuadratic {
    /// Value at the base, `s = 0`.
    pub base: f64,
    /// Value at the middle, `s = 0.5`.
    pub middle: f64,
    /// Value at the apex, `s = 1`.
    pub apex: f64,
}

impl LogQuadratic {
    /// A map through `base`, `middle` and `apex`.
    pub const fn new(base: f64, middle: f64, apex: f64) -> Self {
        Self { base, middle, apex }
    }

    /// `v(s) = exp(a + b s + c s²)` with `a = ln v_b`, `b = 4 ln v_m - 3 ln v_b - ln v_a`,
    /// `c = 2 ln v_a - 4 ln v_m + 2 ln v_b`.
    pub fn at(&self, s: f64) -> f64 {
        let (lb, lm, la) = (self.base.ln(), self.middle.ln(), self.apex.ln());
        let b = 4.0 * lm - 3.0 * lb - la;
        let c = 2.0 * la - 4.0 * lm + 2.0 * lb;
        (lb + b * s + c * s * s).exp()
    }
}

/// One knot of the OHC gain map of a hearing loss: the factor `gain` (0–1) that multiplies
/// the OHC gain `g(x)` at `place_m` (m from the stapes).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainKnot {
    /// Place, m from the stapes.
    pub place_m: f64,
    /// Factor on the OHC gain there: 1 normal, 0 no OHC amplification.
    pub gain: f64,
}

/// The factor on the OHC gain at `x_m` of the map through `knots` (places increasing):
/// Fritsch–Carlson monotone cubic (PCHIP) interpolation in place, so the map is smooth (C¹),
/// never overshoots its knots (it stays in 0–1) and has no wiggles that would reflect waves;
/// held at the end knots' values beyond them. No knots: 1 (the normal ear).
pub fn ohc_gain_at(knots: &[GainKnot], x_m: f64) -> f64 {
    let (Some(first), Some(last)) = (knots.first(), knots.last()) else { return 1.0 };
    if x_m <= first.place_m {
        return first.gain;
    }
    if x_m >= last.place_m {
        return last.gain;
    }
    let n = knots.len();
    let h = |k: usize| knots[k + 1].place_m - knots[k].place_m;
    let slope = |k: usize| (knots[k + 1].gain - knots[k].gain) / h(k);
    // The derivative at knot k: one-sided at the ends, the weighted harmonic mean of the
    // neighbouring secants inside (zero where they differ in sign: a local extremum).
    let derivative = |k: usize| -> f64 {
        if n == 2 {
            return slope(0);
        }
        if k == 0 || k == n - 1 {
            let (d0, d1, h0, h1) = if k == 0 {
                (slope(0), slope(1), h(0), h(1))
            } else {
                (slope(n - 2), slope(n - 3), h(n - 2), h(n - 3))
            };
            let d = ((2.0 * h0 + h1) * d0 - h0 * d1) / (h0 + h1);
            if d.signum() != d0.signum() {
                return 0.0;
            }
            if d0.signum() != d1.signum() && d.abs() > 3.0 * d0.abs() {
                return 3.0 * d0;
            }
            return d;
        }
        let (d0, d1) = (slope(k - 1), slope(k));
        if d0 * d1 <= 0.0 {
            return 0.0;
        }
        let (w1, w2) = (2.0 * h(k) + h(k - 1), h(k) + 2.0 * h(k - 1));
        (w1 + w2) / (w1 / d0 + w2 / d1)
    };
    let k = knots.partition_point(|g| g.place_m <= x_m).saturating_sub(1).min(n - 2);
    let (a, b) = (knots[k], knots[k + 1]);
    let hk = b.place_m - a.place_m;
    let t = (x_m - a.place_m) / hk;
    let (t2, t3) = (t * t, t * t * t);
    let v = (2.0 * t3 - 3.0 * t2 + 1.0) * a.gain
        + (t3 - 2.0 * t2 + t) * hk * derivative(k)
        + (-2.0 * t3 + 3.0 * t2) * b.gain
        + (t3 - t2) * hk * derivative(k + 1);
    v.clamp(0.0, 1.0)
}

/// How the stapes drives the model: the kind of quantity in the input samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum StapesInput {
    /// Stapes displacement in metres. Differentiated twice by backward differences
    /// (a one-sample delay; magnitude error `(ω dt)² / 12`).
    Displacement,
    /// Stapes velocity in m/s (the level map is a velocity map). Differentiated by a backward
    /// difference, which is second-order accurate at the half sample: a delay of `dt / 2` and a
    /// magnitude error `(ω dt)² / 24` (0.016 % at 1 kHz, 1.6 % at 10 kHz for dt = 10 µs).
    #[default]
    Velocity,
    /// Stapes acceleration in m/s², used as it is (exact).
    Acceleration,
}

/// Mechanoelectrical transduction of the outer hair cells.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Met {
    /// Boltzmann MET current `I(z) = Imax [sig(y0 + z / Is) - p0]`: compressive, level dependent.
    #[default]
    Boltzmann,
    /// The small-signal MET `I(z) = z`: the linear active model.
    Linear,
    /// MET current off (`g = 0`): the passive cochlea. The piezoelectric coupling stays.
    /// Spelt `off`; `passive`, the older spelling, is still read.
    #[serde(alias = "passive")]
    Off,
}

impl Met {
    /// The name as configuration files spell it: `boltzmann`, `linear` or `off`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Boltzmann => "boltzmann",
            Self::Linear => "linear",
            Self::Off => "off",
        }
    }
}

/// Time integrator of the active model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Classical fourth-order Runge–Kutta: four pressure solves a step; the reference.
    Rk4,
    /// Trapezoidal rule (A-stable) for the linear part, the Boltzmann remainder explicit by
    /// second-order Adams–Bashforth (IMEX, "CNAB2"): one pressure solve a step; the fast default.
    #[default]
    Trapezoidal,
    /// Forward Euler: only a negative control (it diverges at dt = 10 µs).
    ForwardEuler,
}

impl Integrator {
    /// The name as configuration files spell it: `rk4`, `trapezoidal` or `forward_euler`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Rk4 => "rk4",
            Self::Trapezoidal => "trapezoidal",
            Self::ForwardEuler => "forward_euler",
        }
    }
}

/// The number type the trapezoidal kernel computes in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Precision {
    /// f64 throughout, eight segments a group (one AVX-512 register, or two AVX2 halves): the
    /// model as specified (the default).
    #[default]
    F64,
    /// The opt-in single-precision kernel: state, coefficients and pressure solve in f32,
    /// sixteen segments a group (one AVX-512 register, or two AVX2 halves), the Boltzmann remainder in a form without the
    /// cancellation of its large terms (`met::remainder_f32`). Trapezoidal integrator only.
    /// It matches the f64 model within 0.5 % in amplitude and 0.02 mm in place from 0 to
    /// 100 dB SPL (the model tests check this).
    F32,
}

impl Precision {
    /// The name as configuration files spell it: `f64` or `f32`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::F64 => "f64",
            Self::F32 => "f32",
        }
    }
}

/// How many threads step one cochlea.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Threads {
    /// The caller's thread alone (the default).
    #[default]
    One,
    /// The caller's thread steps the base half of the segments and a worker thread the
    /// apex half, the pressure solve partitioned exactly between them, one exchange a
    /// step. Trapezoidal integrator only; the results equal one thread's to rounding. It
    /// pays where the two threads have a core each.
    Two,
}

impl Threads {
    /// The number of threads.
    pub fn count(self) -> usize {
        match self {
            Self::One => 1,
            Self::Two => 2,
        }
    }

    /// `1` or `2` threads; `None` otherwise.
    pub fn from_count(n: i64) -> Option<Self> {
        match n {
            1 => Some(Self::One),
            2 => Some(Self::Two),
            _ => None,
        }
    }
}

/// How the stapes meets the cochlear fluid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Stapes {
    /// The stapes loaded by the middle ear (the default): `m v' + r v = 2 r v_in - Ast p(0)`,
    /// with `r = R_me Ast²` and `m = M_me Ast²`. A wave travelling back from the cochlea is
    /// absorbed (its reflection is `(Z_me - Z_c) / (Z_me + Z_c)`, small when the middle ear's
    /// resistance matches the cochlear input impedance `Z_c`), and the stapes velocity is the
    /// input `v_in` whenever the cochlea presents `R_me`.
    #[default]
    MiddleEar,
    /// A rigid piston that moves exactly as the input says (Liu & Neely's boundary): it
    /// reflects every wave that comes back from the cochlea, which lets the nonlinear model
    /// self-oscillate (see the model's spec).
    Rigid,
    /// A reciprocal two-port between a sealed ear canal and the cochlea ([`TwoPort`]): a
    /// Talmadge-type oval-window oscillator driven through the ossicles' gain `G_me` by the
    /// ear-canal pressure, `σ (x_s'' + γ x_s') + K_ow x_s = G_me p_ec - p(0)`, with the canal a
    /// closed cavity, `p_ec = p_src - K_ec G_me Ast x_s`. The input is the probe's source
    /// pressure `p_src = v_in / (1e-4 (m/s)/Pa)`; the emission is what `p(0)` sends back
    /// into `p_ec`.
    TwoPort,
}

/// Air density in the ear canal, kg/m³.
pub const AIR_DENSITY_KG_PER_M3: f64 = 1.2;
/// Speed of sound in the ear canal, m/s.
pub const AIR_SOUND_SPEED_M_PER_S: f64 = 343.0;

/// The middle ear and ear canal of [`Stapes::TwoPort`], per unit footplate area (SI).
///
/// The default oval window is *matched*: its resistance `σ γ = 6e4 Pa·s/m` is the real part
/// of this cochlea's input impedance near 1 kHz (1.9e10 Pa·s/m³ times `Ast`), with the
/// resonance (1.59 kHz) of the Talmadge et al. (1998) lineage of models. [`TwoPort::talmadge`]
/// is that lineage's own set (`σ = 2 kg/m²`, `γ = 5e3 1/s`, `K_ow = 2e8 N/m³`, ossicular
/// gain 21.4), whose small resistance reflects 70–90 % of a retrograde wave at the stapes
/// between 0.5 and 4 kHz: with it the nonlinear cochlea's response to a tone of 10–50 dB SPL
/// there is not steady (the README's middle-ear section has the figures). The ear canal is a
/// sealed cavity of 1 cm³, a typical residual volume behind a probe.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TwoPort {
    /// `σ`, the oval window's mass per unit area, kg/m² (default 1; > 0).
    pub oval_window_mass_kg_per_m2: f64,
    /// `γ`, its damping rate, 1/s (default 6e4; > 0).
    pub oval_window_damping_per_s: f64,
    /// `K_ow`, its stiffness per unit area, N/m³ (default 1e8; >= 0).
    pub oval_window_stiffness_n_per_m3: f64,
    /// `G_me`, the ossicles' pressure-to-force gain (dimensionless; > 0 and <= 1000), or none
    /// (the default): normalised so that the forward transfer `|v_s / p_ec|` at 1 kHz is the
    /// flat middle ear's 1e-4 (m/s)/Pa (12.0 with the default cochlea and oval window, 7.07
    /// with Talmadge's oval window, whose own value is 21.4).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ossicular_gain: Option<f64>,
    /// `V_ec`, the sealed ear canal's volume, m³ (default 1e-6; > 0 and <= 1e-4). Its
    /// stiffness is `K_ec = ρ_air c² / V_ec` (1.41e11 Pa/m³ at 1 cm³).
    pub ear_canal_volume_m3: f64,
}

impl Default for TwoPort {
    fn default() -> Self {
        Self {
            oval_window_mass_kg_per_m2: 1.0,
            oval_window_damping_per_s: 6.0e4,
            oval_window_stiffness_n_per_m3: 1.0e8,
            ossicular_gain: None,
            ear_canal_volume_m3: 1.0e-6,
        }
    }
}

impl TwoPort {
    /// Talmadge's un-normalised ossicular gain.
    pub const TALMADGE_GAIN: f64 = 21.4;

    /// The Talmadge-lineage oval window (`σ = 2 kg/m²`, `γ = 5e3 1/s`, `K_ow = 2e8 N/m³`)
    /// with the ossicular gain normalised (`None`) or Talmadge's 21.4.
    pub fn talmadge(ossicular_gain: Option<f64>) -> Self {
        Self {
            oval_window_mass_kg_per_m2: 2.0,
            oval_window_damping_per_s: 5.0e3,
            oval_window_stiffness_n_per_m3: 2.0e8,
            ossicular_gain,
            ear_canal_volume_m3: 1.0e-6,
        }
    }

    /// `K_ec = ρ_air c² / V_ec`, the ear canal's stiffness, Pa/m³ (pressure per volume).
    pub fn ear_canal_stiffness_pa_per_m3(&self) -> f64 {
        AIR_DENSITY_KG_PER_M3 * AIR_SOUND_SPEED_M_PER_S * AIR_SOUND_SPEED_M_PER_S / self.ear_canal_volume_m3
    }

    /// `Z_me = σ γ + jω σ + K_ow / (jω)`, the oval window's own impedance per unit area,
    /// Pa·s/m, at `omega` rad/s, as (real, imaginary).
    pub fn oval_window_impedance(&self, omega: f64) -> (f64, f64) {
        let s = self.oval_window_mass_kg_per_m2;
        (s * self.oval_window_damping_per_s, omega * s - self.oval_window_stiffness_n_per_m3 / omega)
    }

    fn validate(&self) -> Result<(), OutOfRange> {
        let positive = |name: &'static str, v: f64| check(name, v, v > 0.0 && v.is_finite(), "> 0");
        positive("two_port.oval_window_mass_kg_per_m2", self.oval_window_mass_kg_per_m2)?;
        positive("two_port.oval_window_damping_per_s", self.oval_window_damping_per_s)?;
        let k = self.oval_window_stiffness_n_per_m3;
        check("two_port.oval_window_stiffness_n_per_m3", k, k >= 0.0 && k.is_finite(), ">= 0")?;
        if let Some(g) = self.ossicular_gain {
            check("two_port.ossicular_gain", g, g > 0.0 && g <= 1000.0, "> 0 and <= 1000")?;
        }
        let v = self.ear_canal_volume_m3;
        check("two_port.ear_canal_volume_m3", v, v > 0.0 && v <= 1e-4, "> 0 and <= 1e-4 m³")
    }
}

/// The helicotrema's resistance as the last fluid row sees it: with the half cell to the
/// wall, `dp/dx(L) = -lam (p_{N-1} - Rh U) / (1 + lam dx / 2)`, so the row's right-hand side
/// gains `source_per_flow · U` for the volume velocity `U` (m³/s) through the helicotrema.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Helicotrema {
    /// Weight of `U` in the right-hand side of fluid row N-1 (`-Rh` times the Robin face
    /// coefficient), Pa/m² per m³/s.
    pub source_per_flow: f64,
    /// The effective resistance of the last face, `Rh - A R_f Mh / rho`, Pa·s/m³.
    pub resistance_pa_s_per_m3: f64,
}

/// The stapes and middle ear in mechanical units:
/// `m v' = f v_in - r v - k x - Ast p(0)` with `x' = v`, the stapes acceleration `a_st = v'`
/// driving fluid row 0. The resistive load has `k = 0` and `f = 2 r`; the two-port has
/// `m = σ Ast`, `r = σ γ Ast`, `k = (K_ow + G_me² Ast K_ec) Ast` and `f = G_me Ast / 1e-4`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StapesLoad {
    /// `m`, kg.
    pub mass_kg: f64,
    /// `r`, N·s/m.
    pub resistance_n_s_per_m: f64,
    /// `k`, N/m (0 for the resistive load: its displacement is then not a state).
    pub stiffness_n_per_m: f64,
    /// `f`, the force on the stapes per unit input velocity, N·s/m.
    pub drive_n_s_per_m: f64,
    /// `Ast`, m².
    pub area_m2: f64,
    /// The sealed ear canal of the two-port, if there is one.
    pub ear_canal: Option<EarCanal>,
}

/// The ear-canal pressure of the two-port, `p_ec = s v_in - c x_s` (Pa).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EarCanal {
    /// `s = 1 / (1e-4 (m/s)/Pa)`, the probe's source pressure per unit input velocity, Pa·s/m.
    pub source_pa_s_per_m: f64,
    /// `c = K_ec G_me Ast`, the canal's pressure per unit stapes displacement, Pa/m.
    pub pressure_per_displacement_pa_per_m: f64,
    /// `G_me`, the ossicular gain in use.
    pub ossicular_gain: f64,
}

impl StapesLoad {
    /// `z = r + jω m + k / (jω)`, the load's mechanical impedance at `omega` rad/s, N·s/m,
    /// as (real, imaginary).
    pub fn impedance(&self, omega: f64) -> (f64, f64) {
        (self.resistance_n_s_per_m, omega * self.mass_kg - self.stiffness_n_per_m / omega)
    }
}

/// Parameters of the active electromechanical cochlea (after Liu & Neely 2010).
///
/// SI units throughout. Every field's default is the value of the project's model spec; the
/// valid range is what [`ActiveParams::validate`] enforces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActiveParams {
    /// `N`, the number of segments (default 700; 8 to 20 000). With the default maps the
    /// active model needs about 400 or more (dx ≤ 90 µm): coarser grids have growing basal
    /// modes, which [`Cochlea::stability`](super::Cochlea::stability) reports. The passive model
    /// is stable on any grid.
    pub segments: usize,
    /// `dt`, the time step in seconds (default 1e-5; > 0 and ≤ 1e-3).
    pub dt_s: f64,
    /// `L`, the length of the basilar membrane in metres (default 0.035; > 0 and ≤ 1).
    pub length_m: f64,
    /// `rho`, the fluid density in kg/m³ (default 1000; > 0).
    pub fluid_density_kg_per_m3: f64,
    /// `A`, the effective scala area `1 / A = 1 / A_SV + 1 / A_ST` in m² (default 1.0e-6; > 0).
    pub scala_area_m2: f64,
    /// `Ast`, the stapes footplate area in m² (default 3.2e-6; > 0).
    pub stapes_area_m2: f64,
    /// `Mh`, the acoustic mass of the helicotrema in kg/m⁴ (default 1.0e6, a short opening of
    /// about 0.4 mm²; Liu & Neely's 5e6 leaves the slowest apical mode too slow to ring down by
    /// 80 dB in 150 ms whatever `Rh`; > 0).
    pub helicotrema_mass_kg_per_m4: f64,
    /// `R_f`, the viscous resistance of the perilymph to the (differential) flow along the
    /// scalae, per unit length, Pa·s/m⁴: `dp/dx = -(rho / A) U' - R_f U` (default 5.0e10, the
    /// Stokes boundary-layer resistance of two human-sized scalae near 25 Hz, where it damps
    /// the slow apical fluid modes; about 1 % of the fluid's inertia at 1 kHz; >= 0).
    pub fluid_resistance_pa_s_per_m4: f64,
    /// `Rh`, the acoustic (viscous) resistance of the helicotrema in Pa·s/m³: `p(L) = Mh U' +
    /// Rh U` for the volume velocity `U` through it (default 2.5e8, about twice the viscous
    /// resistance of a short opening of 0.4 mm², and with the default `Mh` the best damping of
    /// the slowest apical mode, −80 1/s; >= 0).
    pub helicotrema_resistance_pa_s_per_m3: f64,
    /// BM width `w(x) = w0 + w1 x / L` in metres at the base (default 1.0e-4; > 0).
    pub bm_width_base_m: f64,
    /// BM width increase from base to apex, `w1`, in metres (default 4.0e-4; ≥ 0).
    pub bm_width_increase_m: f64,
    /// `delta`, the place shift in metres of all maps (default 2.1e-3; 0 ≤ delta < L / 2).
    pub place_shift_m: f64,
    /// The Greenwood map that tunes the BM stiffness: `k = m (2π f_GW(x - delta))²`.
    pub greenwood: Greenwood,
    /// `m`, effective partition mass per area in kg/m² (default 4 × (3.8e-4, 2.8e-3, 2.1e-2)).
    pub bm_mass_kg_per_m2: LogQuadratic,
    /// `r`, BM resistance per area in Pa·s/m (default 15, 32, 86).
    pub bm_resistance_pa_s_per_m: LogQuadratic,
    /// `M`, OHC load mass per cell in kg (default 2.8e-11, 5.0e-10, 2.8e-8).
    pub ohc_mass_kg: LogQuadratic,
    /// `K`, OHC load (short-circuit) stiffness per cell in N/m (default 0.2, 0.011, 7.6e-4).
    pub ohc_stiffness_n_per_m: LogQuadratic,
    /// `R`, OHC load resistance per cell in N·s/m (default 9.4e-7, 9.2e-7, 2.7e-6).
    pub ohc_resistance_n_s_per_m: LogQuadratic,
    /// `G`, basolateral conductance in siemens (default 91e-9, 51e-9, 33e-9).
    pub ohc_conductance_s: LogQuadratic,
    /// `C`, basolateral capacitance in farads (default 14e-12, 32e-12, 79e-12).
    pub ohc_capacitance_f: LogQuadratic,
    /// `Cg`, motor (gating) capacitance in farads (default 18e-12, 33e-12, 70e-12).
    pub motor_capacitance_f: LogQuadratic,
    /// `alpha_d`, MET displacement sensitivity in A/m (default 1.6e-3, 6.2e-4, 2.0e-4).
    pub met_displacement_a_per_m: LogQuadratic,
    /// `alpha_v`, MET velocity sensitivity in A·s/m (default 4.4e-6, 1.8e-6, 6.8e-7).
    pub met_velocity_a_s_per_m: LogQuadratic,
    /// `Imax`, MET saturation current in amperes (default 670e-12, 320e-12, 83e-12).
    pub met_saturation_a: LogQuadratic,
    /// `Td`, piezoelectric force per volt in N/V (default 3.0e-7; > 0).
    pub piezo_n_per_v: f64,
    /// `p0`, resting open probability of the MET channels (default 0.5; 0 < p0 < 1).
    /// Values other than 0.5 give even-order distortion.
    pub met_resting_open_probability: f64,
    /// Length in metres of the raised-cosine roll-off of the OHC gain `g(x)` to zero at the apex
    /// (default 3e-3; 0 ≤ taper ≤ L).
    pub gain_taper_m: f64,
    /// Uniform scale of the OHC gain `g(x)` (default 1; 0 ≤ scale ≤ 2).
    pub gain_scale: f64,
    /// A hearing loss of the outer hair cells: knots of a factor (0–1) on the OHC gain `g(x)`
    /// along the cochlea, interpolated smoothly in place ([`ohc_gain_at`]); empty (the
    /// default) is the normal ear. [`crate::hearing_loss`] fits them to an audiogram.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub ohc_gain_knots: Vec<GainKnot>,
    /// The stapes boundary: loaded by the middle ear (default) or rigid.
    pub stapes: Stapes,
    /// `R_me`, the acoustic resistance of the middle ear as the stapes sees it, Pa·s/m³
    /// (default 2.0e10, matched to the cochlear input impedance near 1 kHz, which is
    /// 1.9e10–2.0e10 in this model and about 2e10 in human temporal bones; > 0).
    pub middle_ear_resistance_pa_s_per_m3: f64,
    /// `M_me`, the acoustic mass of the stapes and the middle ear as the stapes sees it,
    /// kg/m⁴ (default 1.0e5, i.e. `m = M_me Ast²` ≈ 1.0 mg, small enough that the load stays
    /// resistive, `ω m < r / 4`, up to 8 kHz; > 0).
    pub middle_ear_mass_kg_per_m4: f64,
    /// The oval window, ossicles and sealed ear canal of [`Stapes::TwoPort`] (unused by the
    /// other boundaries).
    pub two_port: TwoPort,
    /// BM mechanics per segment from the FE box model (`corti fe --export`), or none (default).
    /// When set, `m = m_bm + m_nf`, `k` and `r` come from it instead of the maps above, and the
    /// fluid is that of the box: see [`ActiveParams::with_fe_segments`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fe_segments: Option<FeSegments>,
}

impl Default for ActiveParams {
    fn default() -> Self {
        Self {
            segments: 700,
            dt_s: 1e-5,
            length_m: 0.035,
            fluid_density_kg_per_m3: 1000.0,
            scala_area_m2: 1.0e-6,
            stapes_area_m2: 3.2e-6,
            helicotrema_mass_kg_per_m4: 1.0e6,
            helicotrema_resistance_pa_s_per_m3: 2.5e8,
            fluid_resistance_pa_s_per_m4: 5.0e10,
            bm_width_base_m: 1.0e-4,
            bm_width_increase_m: 4.0e-4,
            place_shift_m: 2.1e-3,
            greenwood: Greenwood::HUMAN,
            bm_mass_kg_per_m2: LogQuadratic::new(4.0 * 3.8e-4, 4.0 * 2.8e-3, 4.0 * 2.1e-2),
            bm_resistance_pa_s_per_m: LogQuadratic::new(15.0, 32.0, 86.0),
            ohc_mass_kg: LogQuadratic::new(2.8e-11, 5.0e-10, 2.8e-8),
            ohc_stiffness_n_per_m: LogQuadratic::new(0.2, 0.011, 7.6e-4),
            ohc_resistance_n_s_per_m: LogQuadratic::new(9.4e-7, 9.2e-7, 2.7e-6),
            ohc_conductance_s: LogQuadratic::new(91e-9, 51e-9, 33e-9),
            ohc_capacitance_f: LogQuadratic::new(14e-12, 32e-12, 79e-12),
            motor_capacitance_f: LogQuadratic::new(18e-12, 33e-12, 70e-12),
            met_displacement_a_per_m: LogQuadratic::new(1.6e-3, 6.2e-4, 2.0e-4),
            met_velocity_a_s_per_m: LogQuadratic::new(4.4e-6, 1.8e-6, 6.8e-7),
            met_saturation_a: LogQuadratic::new(670e-12, 320e-12, 83e-12),
            piezo_n_per_v: 3.0e-7,
            met_resting_open_probability: 0.5,
            gain_taper_m: 3e-3,
            gain_scale: 1.0,
            ohc_gain_knots: Vec::new(),
            stapes: Stapes::MiddleEar,
            middle_ear_resistance_pa_s_per_m3: 2.0e10,
            middle_ear_mass_kg_per_m4: 1.0e5,
            two_port: TwoPort::default(),
            fe_segments: None,
        }
    }
}

/// A parameter outside its valid range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// The FE-derived segment set is malformed.
    #[error("fe_segments: {0}")]
    FeSegments(#[from] SegmentsError),
    /// A number outside its bound (or not finite); the field as in the parameter file
    /// (`bm_mass_kg_per_m2.apex`).
    #[error("parameter {0}")]
    OutOfRange(#[from] OutOfRange),
}

fn positive_map(fields: [&'static str; 3], map: &LogQuadratic) -> Result<(), ParamError> {
    positive(fields[0], map.base)?;
    positive(fields[1], map.middle)?;
    Ok(positive(fields[2], map.apex)?)
}

macro_rules! lq_fields {
    ($name:literal) => {
        [concat!($name, ".base"), concat!($name, ".middle"), concat!($name, ".apex")]
    };
}

impl ActiveParams {
    /// Liu & Neely's (2010) boundaries and fluid with the default maps: a rigid stapes, an
    /// inviscid fluid and a helicotrema of mass only. The self-oscillating model of earlier
    /// versions (the same as `{"stapes": "rigid", "helicotrema_mass_kg_per_m4": 5e6,
    /// "helicotrema_resistance_pa_s_per_m3": 0, "fluid_resistance_pa_s_per_m4": 0}` in a
    /// configuration file's `params`).
    pub fn liu_neely_2010() -> Self {
        Self {
            stapes: Stapes::Rigid,
            helicotrema_mass_kg_per_m4: 5e6,
            helicotrema_resistance_pa_s_per_m3: 0.0,
            fluid_resistance_pa_s_per_m4: 0.0,
            ..Self::default()
        }
    }

    /// Checks every field against its documented range; the error names field, value and bound.
    pub fn validate(&self) -> Result<(), ParamError> {
        let n = self.segments as f64;
        check("segments", n, (8..=20_000).contains(&self.segments), "an integer in 8..=20000")?;
        // Below 1e-8 s (100 MHz) a second of sound is beyond 1e8 steps: hours, for nothing
        // the model resolves.
        check("dt_s", self.dt_s, (1e-8..=1e-3).contains(&self.dt_s), "in 1e-8..=1e-3 s")?;
        check("length_m", self.length_m, self.length_m > 0.0 && self.length_m <= 1.0, "> 0 and <= 1 m")?;
        positive("fluid_density_kg_per_m3", self.fluid_density_kg_per_m3)?;
        positive("scala_area_m2", self.scala_area_m2)?;
        positive("stapes_area_m2", self.stapes_area_m2)?;
        positive("helicotrema_mass_kg_per_m4", self.helicotrema_mass_kg_per_m4)?;
        let rh = self.helicotrema_resistance_pa_s_per_m3;
        check("helicotrema_resistance_pa_s_per_m3", rh, rh >= 0.0, "finite and >= 0")?;
        let rf = self.fluid_resistance_pa_s_per_m4;
        check("fluid_resistance_pa_s_per_m4", rf, rf >= 0.0, "finite and >= 0")?;
        positive("bm_width_base_m", self.bm_width_base_m)?;
        check("bm_width_increase_m", self.bm_width_increase_m, self.bm_width_increase_m >= 0.0, "finite and >= 0")?;
        check(
            "place_shift_m",
            self.place_shift_m,
            self.place_shift_m >= 0.0 && self.place_shift_m < 0.5 * self.length_m,
            ">= 0 and < length_m / 2",
        )?;
        positive("greenwood.scale_hz", self.greenwood.scale_hz)?;
        positive("greenwood.slope", self.greenwood.slope)?;
        check(
            "greenwood.offset",
            self.greenwood.offset,
            self.greenwood.offset < 1.0,
            "finite and < 1 (so f > 0 at the apex)",
        )?;
        check(
            "greenwood.length_m",
            self.greenwood.length_m,
            (self.greenwood.length_m - self.length_m).abs() <= 1e-12 * self.length_m,
            "equal to length_m",
        )?;
        positive_map(lq_fields!("bm_mass_kg_per_m2"), &self.bm_mass_kg_per_m2)?;
        positive_map(lq_fields!("bm_resistance_pa_s_per_m"), &self.bm_resistance_pa_s_per_m)?;
        positive_map(lq_fields!("ohc_mass_kg"), &self.ohc_mass_kg)?;
        positive_map(lq_fields!("ohc_stiffness_n_per_m"), &self.ohc_stiffness_n_per_m)?;
        positive_map(lq_fields!("ohc_resistance_n_s_per_m"), &self.ohc_resistance_n_s_per_m)?;
        positive_map(lq_fields!("ohc_conductance_s"), &self.ohc_conductance_s)?;
        positive_map(lq_fields!("ohc_capacitance_f"), &self.ohc_capacitance_f)?;
        positive_map(lq_fields!("motor_capacitance_f"), &self.motor_capacitance_f)?;
        positive_map(lq_fields!("met_displacement_a_per_m"), &self.met_displacement_a_per_m)?;
        positive_map(lq_fields!("met_velocity_a_s_per_m"), &self.met_velocity_a_s_per_m)?;
        positive_map(lq_fields!("met_saturation_a"), &self.met_saturation_a)?;
        positive("piezo_n_per_v", self.piezo_n_per_v)?;
        let p0 = self.met_resting_open_probability;
        check("met_resting_open_probability", p0, p0 > 0.0 && p0 < 1.0, "> 0 and < 1")?;
        check(
            "gain_taper_m",
            self.gain_taper_m,
            self.gain_taper_m >= 0.0 && self.gain_taper_m <= self.length_m,
            ">= 0 and <= length_m",
        )?;
        check("gain_scale", self.gain_scale, (0.0..=2.0).contains(&self.gain_scale), ">= 0 and <= 2")?;
        check("ohc_gain_knots", self.ohc_gain_knots.len() as f64, self.ohc_gain_knots.len() <= 64, "at most 64 knots")?;
        let mut previous = f64::NEG_INFINITY;
        for (k, knot) in self.ohc_gain_knots.iter().enumerate() {
            let (x, g) = (knot.place_m, knot.gain);
            if !(x.is_finite() && x > previous && (0.0..=self.length_m).contains(&x)) {
                return Err(OutOfRange::new(
                    format!("ohc_gain_knots[{k}].place_m"),
                    x,
                    "in 0..=length_m and above the previous knot's",
                )
                .into());
            }
            if !(0.0..=1.0).contains(&g) {
                return Err(OutOfRange::new(format!("ohc_gain_knots[{k}].gain"), g, "in 0..=1").into());
            }
            previous = x;
        }
        positive("middle_ear_resistance_pa_s_per_m3", self.middle_ear_resistance_pa_s_per_m3)?;
        positive("middle_ear_mass_kg_per_m4", self.middle_ear_mass_kg_per_m4)?;
        self.two_port.validate()?;
        if let Some(fe) = &self.fe_segments {
            fe.validate()?;
            let n = fe.segments.len() as f64;
            check("segments", self.segments as f64, self.segments as f64 == n, "equal to the number of fe_segments")?;
            let l = fe.length_m;
            check("length_m", self.length_m, (self.length_m - l).abs() <= 1e-12 * l, "equal to fe_segments.length_m")?;
        }
        Ok(())
    }

    /// These parameters with the BM mechanics of an FE-derived set and the fluid of its box, per
    /// unit depth: BM width 1 m, effective scala area `H/2`, stapes area `H` (the SV end wall),
    /// helicotrema mass `ρ ℓ / A` (so that `p'(L) = -p(L)/ℓ`), and the set's length, density
    /// and segment count.
    ///
    /// With a calibrated set ([`FeSegments::active`], what `corti fe --export` writes) the
    /// micromechanics follow the rule of [`fe_maps`](super::fe_maps), and the boundaries are
    /// the calibration's: the stapes loaded by its `R_me` with the same `M_me / R_me` as here,
    /// and its fluid and helicotrema losses.
    ///
    /// A bare set (no calibration) keeps the OHC and MET maps at the FE cells' places, a rigid
    /// stapes and an inviscid fluid: with the reference set the linearised active model is
    /// then unstable for `gain_scale` ≥ 0.85 (check with
    /// [`Cochlea::stability`](super::Cochlea::stability)).
    pub fn with_fe_segments(mut self, set: FeSegments) -> Self {
        let h = set.chamber_height_m;
        let me_time_s = self.middle_ear_mass_kg_per_m4 / self.middle_ear_resistance_pa_s_per_m3;
        self.segments = set.segments.len();
        self.length_m = set.length_m;
        self.greenwood.length_m = set.length_m;
        self.fluid_density_kg_per_m3 = set.fluid_density_kg_per_m3;
        self.scala_area_m2 = 0.5 * h;
        self.stapes_area_m2 = h;
        self.bm_width_base_m = 1.0;
        self.bm_width_increase_m = 0.0;
        match &set.active {
            Some(cal) => {
                self.stapes = Stapes::MiddleEar;
                self.middle_ear_resistance_pa_s_per_m3 = cal.middle_ear_resistance_pa_s_per_m3;
                self.middle_ear_mass_kg_per_m4 = me_time_s * cal.middle_ear_resistance_pa_s_per_m3;
                self.fluid_resistance_pa_s_per_m4 = cal.fluid_resistance_pa_s_per_m4;
                self.helicotrema_mass_kg_per_m4 = cal.helicotrema_mass_kg_per_m4;
                self.helicotrema_resistance_pa_s_per_m3 = cal.helicotrema_resistance_pa_s_per_m3;
            }
            None => {
                self.stapes = Stapes::Rigid;
                self.helicotrema_mass_kg_per_m4 =
                    set.fluid_density_kg_per_m3 * set.helicotrema_length_m / self.scala_area_m2;
                self.helicotrema_resistance_pa_s_per_m3 = 0.0;
                self.fluid_resistance_pa_s_per_m4 = 0.0;
            }
        }
        self.fe_segments = Some(set);
        self
    }

    /// The middle-ear load of the stapes in mechanical units, or `None` for a rigid stapes.
    /// `ossicular_gain` is the two-port's `G_me` (used by [`Stapes::TwoPort`] only; the
    /// cochlea resolves a normalised gain before it calls this).
    pub fn stapes_load(&self, ossicular_gain: f64) -> Option<StapesLoad> {
        let ast = self.stapes_area_m2;
        match self.stapes {
            Stapes::Rigid => None,
            Stapes::MiddleEar => {
                let a2 = ast * ast;
                let r = self.middle_ear_resistance_pa_s_per_m3 * a2;
                Some(StapesLoad {
                    mass_kg: self.middle_ear_mass_kg_per_m4 * a2,
                    resistance_n_s_per_m: r,
                    stiffness_n_per_m: 0.0,
                    drive_n_s_per_m: 2.0 * r,
                    area_m2: ast,
                    ear_canal: None,
                })
            }
            Stapes::TwoPort => {
                let tp = &self.two_port;
                let g = ossicular_gain;
                let k_ec = tp.ear_canal_stiffness_pa_per_m3();
                let source = 1.0 / crate::stimulus::STAPES_VELOCITY_PER_PA;
                Some(StapesLoad {
                    mass_kg: tp.oval_window_mass_kg_per_m2 * ast,
                    resistance_n_s_per_m: tp.oval_window_mass_kg_per_m2 * tp.oval_window_damping_per_s * ast,
                    stiffness_n_per_m: (tp.oval_window_stiffness_n_per_m3 + g * g * ast * k_ec) * ast,
                    drive_n_s_per_m: g * ast * source,
                    area_m2: ast,
                    ear_canal: Some(EarCanal {
                        source_pa_s_per_m: source,
                        pressure_per_displacement_pa_per_m: k_ec * g * ast,
                        ossicular_gain: g,
                    }),
                })
            }
        }
    }

    /// The helicotrema's resistance in the fluid's last row, or `None` when it has none.
    /// The fluid's viscous resistance enters the last face too (`dp/dx(L) = -(rho / A) U' -
    /// R_f U` with `Mh U' = p(L) - Rh U`), as the effective resistance `Rh - A R_f Mh / rho`.
    pub fn helicotrema(&self) -> Option<Helicotrema> {
        let rf = self.fluid_resistance_pa_s_per_m4;
        let rh = self.helicotrema_resistance_pa_s_per_m3
            - self.scala_area_m2 * rf * self.helicotrema_mass_kg_per_m4 / self.fluid_density_kg_per_m3;
        if self.helicotrema_resistance_pa_s_per_m3 <= 0.0 && rf <= 0.0 {
            return None;
        }
        let (a, dx) = (self.scala_area_m2, self.dx_m());
        let lam = self.fluid_density_kg_per_m3 / (a * self.helicotrema_mass_kg_per_m4);
        let robin = a / dx * lam / (1.0 + lam * dx / 2.0);
        Some(Helicotrema { source_per_flow: -robin * rh, resistance_pa_s_per_m3: rh })
    }

    /// `-A R_f Ast / dx`: the viscous term of the stapes face in fluid row 0 per unit stapes
    /// velocity (`A dp/dx(0) = -rho Ast a_st - A R_f Ast v_st`).
    pub fn stapes_viscous_source(&self) -> f64 {
        -self.scala_area_m2 * self.fluid_resistance_pa_s_per_m4 * self.stapes_area_m2 / self.dx_m()
    }

    /// `dx = L / N`, the segment length in metres.
    pub fn dx_m(&self) -> f64 {
        self.length_m / self.segments as f64
    }
}
