//! Typed, validated parameters of the box model and its mesh.

use serde::{Deserialize, Serialize};

use crate::greenwood::Greenwood;

/// BM stiffness per unit area along the cochlea, `k(x)` in N/m³ (Pa per metre of displacement).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum Stiffness {
    /// `k(x) = coefficient · f_GW(x)^exponent` with `f_GW` in hertz (the calibrated human map:
    /// 16.719 and 2.11421, which puts the FE peaks on Greenwood with the default fluid).
    GreenwoodPowerLaw {
        /// `kC`, N/m³ per Hz^exponent.
        coefficient: f64,
        /// `kβ`, dimensionless.
        exponent: f64,
    },
    /// The same `k` everywhere, N/m³ (the dispersion check).
    Uniform {
        /// `k`, N/m³.
        n_per_m3: f64,
    },
    /// A table `k(x_i)`, interpolated linearly in `log k` (held constant beyond its ends), as
    /// [`calibrate_stiffness_table`](super::reduce::calibrate_stiffness_table) makes it.
    Table {
        /// Places, m from the base, strictly increasing (at least 2).
        x_m: Vec<f64>,
        /// `k(x_i)`, N/m³.
        n_per_m3: Vec<f64>,
    },
}

impl Stiffness {
    /// `k(x)` in N/m³ at `x_m` metres from the base.
    pub fn at(&self, greenwood: &Greenwood, x_m: f64) -> f64 {
        match self {
            Self::GreenwoodPowerLaw { coefficient, exponent } => {
                coefficient * greenwood.frequency_hz(x_m).powf(*exponent)
            }
            Self::Uniform { n_per_m3 } => *n_per_m3,
            Self::Table { x_m: xs, n_per_m3: ks } => {
                let n = xs.len().min(ks.len());
                if n == 0 {
                    return f64::NAN;
                }
                if x_m <= xs[0] {
                    return ks[0];
                }
                if x_m >= xs[n - 1] {
                    return ks[n - 1];
                }
                let k = xs[..n].partition_point(|&v| v < x_m).clamp(1, n - 1);
                let t = (x_m - xs[k - 1]) / (xs[k] - xs[k - 1]);
                (ks[k - 1].ln() * (1.0 - t) + ks[k].ln() * t).exp()
            }
        }
    }
}

/// The physical box: geometry, fluid and BM (SI units; defaults are the human reference set).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FeParams {
    /// `L`, BM length in metres (default 0.035; > 0 and ≤ 1).
    pub length_m: f64,
    /// `H`, height of each chamber in metres (default 1.0e-3; > 0 and ≤ L).
    pub chamber_height_m: f64,
    /// `g`, length of the helicotrema gap beyond the BM in metres (default 0.5e-3; > 0 and ≤ L).
    pub helicotrema_gap_m: f64,
    /// `ρ`, fluid density in kg/m³ (default 1000; > 0).
    pub fluid_density_kg_per_m3: f64,
    /// `c`, speed of sound in the fluid in m/s (default 1500; > 0).
    pub sound_speed_m_per_s: f64,
    /// `m`, BM mass per unit area in kg/m² (default 0.05; > 0).
    pub bm_mass_kg_per_m2: f64,
    /// `η`, the hysteretic loss factor of the BM stiffness `k (1 + iη)` (default 0.2; > 0 and ≤ 2).
    pub loss_factor: f64,
    /// `k(x)`, BM stiffness per unit area (default: the calibrated Greenwood power law).
    pub stiffness: Stiffness,
    /// The place map that tunes `k(x)` and that peaks are compared with (default human).
    pub greenwood: Greenwood,
    /// `Us`, stapes (piston) displacement amplitude in metres (default 1e-9; > 0). The model is
    /// linear, so every response scales with it.
    pub stapes_displacement_m: f64,
}

impl Default for FeParams {
    fn default() -> Self {
        Self {
            length_m: 0.035,
            chamber_height_m: 1.0e-3,
            helicotrema_gap_m: 0.5e-3,
            fluid_density_kg_per_m3: 1000.0,
            sound_speed_m_per_s: 1500.0,
            bm_mass_kg_per_m2: 0.05,
            loss_factor: 0.2,
            stiffness: Stiffness::GreenwoodPowerLaw { coefficient: 16.719, exponent: 2.11421 },
            greenwood: Greenwood::HUMAN,
            stapes_displacement_m: 1e-9,
        }
    }
}

/// The structured grid: `nx` elements along the BM, `ny` across each chamber.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MeshParams {
    /// Elements along the BM, `0 < x < L` (default 500; 4 to 20 000). The helicotrema gap gets
    /// elements of about the same length.
    pub nx: usize,
    /// Elements across each chamber (default 40; 1 to 1000).
    pub ny: usize,
    /// Ratio of the element height at the outer wall to the one at the BM (default 1, uniform;
    /// 1 to 100). Heights grow geometrically away from the BM, where the near field is.
    pub grading: f64,
}

impl Default for MeshParams {
    fn default() -> Self {
        Self { nx: 500, ny: 40, grading: 1.0 }
    }
}

/// Highest frequency the solver accepts, Hz.
pub const MAX_FREQUENCY_HZ: f64 = 30_000.0;

pub use crate::check::OutOfRange;
use crate::check::{check, positive};

impl FeParams {
    /// Checks every field; the error names the field, its value and the bound.
    pub fn validate(&self) -> Result<(), OutOfRange> {
        let l = self.length_m;
        check("length_m", l, l > 0.0 && l <= 1.0, "> 0 and <= 1 m")?;
        let h = self.chamber_height_m;
        check("chamber_height_m", h, h > 0.0 && h <= l, "> 0 and <= length_m")?;
        let g = self.helicotrema_gap_m;
        check("helicotrema_gap_m", g, g > 0.0 && g <= l, "> 0 and <= length_m")?;
        positive("fluid_density_kg_per_m3", self.fluid_density_kg_per_m3)?;
        positive("sound_speed_m_per_s", self.sound_speed_m_per_s)?;
        positive("bm_mass_kg_per_m2", self.bm_mass_kg_per_m2)?;
        let eta = self.loss_factor;
        check("loss_factor", eta, eta > 0.0 && eta <= 2.0, "> 0 and <= 2")?;
        match &self.stiffness {
            Stiffness::GreenwoodPowerLaw { coefficient, exponent } => {
                positive("stiffness.coefficient", *coefficient)?;
                check("stiffness.exponent", *exponent, (0.0..=4.0).contains(exponent), ">= 0 and <= 4")?;
            }
            Stiffness::Uniform { n_per_m3 } => positive("stiffness.n_per_m3", *n_per_m3)?,
            Stiffness::Table { x_m, n_per_m3 } => {
                check("stiffness.x_m.len()", x_m.len() as f64, x_m.len() >= 2, ">= 2")?;
                check(
                    "stiffness.n_per_m3.len()",
                    n_per_m3.len() as f64,
                    n_per_m3.len() == x_m.len(),
                    "equal to stiffness.x_m.len()",
                )?;
                for w in x_m.windows(2) {
                    check("stiffness.x_m", w[1], w[1] > w[0], "strictly increasing")?;
                }
                for &k in n_per_m3 {
                    positive("stiffness.n_per_m3", k)?;
                }
            }
        }
        positive("greenwood.scale_hz", self.greenwood.scale_hz)?;
        positive("greenwood.slope", self.greenwood.slope)?;
        check("greenwood.offset", self.greenwood.offset, self.greenwood.offset < 1.0, "finite and < 1")?;
        check(
            "greenwood.length_m",
            self.greenwood.length_m,
            (self.greenwood.length_m - l).abs() <= 1e-12 * l,
            "equal to length_m",
        )?;
        positive("stapes_displacement_m", self.stapes_displacement_m)?;
        Ok(())
    }
}

impl MeshParams {
    /// Checks the grid sizes and grading.
    pub fn validate(&self) -> Result<(), OutOfRange> {
        check("nx", self.nx as f64, (4..=20_000).contains(&self.nx), "an integer in 4..=20000")?;
        check("ny", self.ny as f64, (1..=1000).contains(&self.ny), "an integer in 1..=1000")?;
        check("grading", self.grading, (1.0..=100.0).contains(&self.grading), ">= 1 and <= 100")?;
        Ok(())
    }
}

/// Validates a frequency in hertz: finite, > 0 and ≤ [`MAX_FREQUENCY_HZ`].
pub fn check_frequency(frequency_hz: f64) -> Result<(), OutOfRange> {
    check("frequency_hz", frequency_hz, frequency_hz > 0.0 && frequency_hz <= MAX_FREQUENCY_HZ, "> 0 and <= 30000 Hz")
}
