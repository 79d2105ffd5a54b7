//! Greenwood's frequency–place map.
//!
//! `f(x) = A (10^(a (L - x) / L) - k)` Hz, with `x` in metres from the base and `L` the length of
//! the basilar membrane (Greenwood 1990, "A cochlear frequency-position function for several
//! species — 29 years later", J. Acoust. Soc. Am. 87, 2592). For the human cochlea
//! `A = 165.4 Hz`, `a = 2.1`, `k = 0.88` and `L = 35 mm`; other species use their own
//! `(A, a, k, L)`.

use serde::{Deserialize, Serialize};

/// A Greenwood map `f(x) = A (10^(a (L - x) / L) - k)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Greenwood {
    /// `A`, the frequency scale in hertz (human 165.4 Hz).
    pub scale_hz: f64,
    /// `a`, the slope in decades over the whole length (human 2.1).
    pub slope: f64,
    /// `k`, the integration constant (human 0.88).
    pub offset: f64,
    /// `L`, the basilar-membrane length in metres (human 0.035 m).
    pub length_m: f64,
}

impl Greenwood {
    /// The human map over 35 mm (Greenwood 1990).
    pub const HUMAN: Self = Self { scale_hz: 165.4, slope: 2.1, offset: 0.88, length_m: 0.035 };

    /// The characteristic frequency in hertz at `x_m` metres from the base.
    ///
    /// Defined for any real `x_m` (the active model evaluates it basal of the stapes, at
    /// `x - delta < 0`).
    pub fn frequency_hz(&self, x_m: f64) -> f64 {
        self.scale_hz * (10f64.powf(self.slope * (self.length_m - x_m) / self.length_m) - self.offset)
    }

    /// The place in metres from the base whose characteristic frequency is `freq_hz`:
    /// `x = L - (L / a) log10(f / A + k)`.
    ///
    /// Returns NaN for frequencies at or below `-A k` (outside the map's domain).
    pub fn place_m(&self, freq_hz: f64) -> f64 {
        self.length_m - self.length_m / self.slope * (freq_hz / self.scale_hz + self.offset).log10()
    }
}

impl Default for Greenwood {
    fn default() -> Self {
        Self::HUMAN
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Other species through their (A, a, k, L): Greenwood's cat map (A = 456 Hz, a = 2.1,
    /// k = 0.8, L = 25 mm) runs from 57 kHz at the base to 91 Hz at the apex.
    #[test]
    fn other_species_use_their_constants() {
        let cat = Greenwood { scale_hz: 456.0, slope: 2.1, offset: 0.8, length_m: 0.025 };
        assert!((cat.frequency_hz(0.0) - 456.0 * (10f64.powf(2.1) - 0.8)).abs() < 1e-9);
        assert!((cat.frequency_hz(0.025) - 91.2).abs() < 1e-9);
        let x = cat.place_m(10_000.0);
        assert!((cat.frequency_hz(x) - 10_000.0).abs() < 1e-8);
        assert!(x > 0.0 && x < 0.025);
        // A tenth of the length per 0.21 decade, everywhere (the map is exponential plus an offset).
        let d = cat.frequency_hz(0.010) + 456.0 * 0.8;
        let e = cat.frequency_hz(0.0125) + 456.0 * 0.8;
        assert!((d / e - 10f64.powf(0.21)).abs() < 1e-12);
    }

    #[test]
    fn human_map_end_points_and_inverse() {
        let g = Greenwood::HUMAN;
        // Base: 165.4 (10^2.1 - 0.88) = 20 677 Hz; apex: 165.4 (1 - 0.88) = 19.8 Hz.
        assert!((g.frequency_hz(0.0) - 20_677.0).abs() < 1.0);
        assert!((g.frequency_hz(0.035) - 19.848).abs() < 1e-3);
        for f in [50.0, 500.0, 1000.0, 2000.0, 8000.0, 16000.0] {
            let x = g.place_m(f);
            assert!((g.frequency_hz(x) - f).abs() < 1e-9 * f, "f = {f}");
        }
        // 1 kHz: x = L - (L/a) log10(1000/165.4 + 0.88) = 20.992 mm from the base.
        let x1k = g.place_m(1000.0);
        assert!((x1k - 0.020992).abs() < 1e-6, "x(1 kHz) = {x1k}");
    }
}
