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

    /// The place of `freq_hz` when it lies on the cochlea (`0..=length_m`), else `None`: a
    /// frequency above the base's characteristic frequency ([`Self::base_cf_hz`], 20.7 kHz on
    /// the human map) or below the apex's (20 Hz) has no place, and callers say so instead of
    /// reporting a place outside the cochlea.
    pub fn place_on_cochlea_m(&self, freq_hz: f64) -> Option<f64> {
        let x = self.place_m(freq_hz);
        (0.0..=self.length_m).contains(&x).then_some(x)
    }

    /// The characteristic frequency of the base (`x = 0`), Hz: the highest frequency with a
    /// place.
    pub fn base_cf_hz(&self) -> f64 {
        self.frequency_hz(0.0)
    }

    /// The characteristic frequency of the apex (`x = length_m`), Hz: the lowest frequency
    /// with a place.
    pub fn apex_cf_hz(&self) -> f64 {
        self.frequency_hz(self.length_m)
    }

    /// Why `freq_hz` has no place, in words (for a frequency [`Self::place_on_cochlea_m`]
    /// refuses).
    pub fn outside_words(&self, freq_hz: f64) -> String {
        if freq_hz > self.base_cf_hz() {
            format!(
                "{freq_hz} Hz is above the base's characteristic frequency ({:.0} Hz): outside the cochlea",
                self.base_cf_hz()
            )
        } else {
            format!(
                "{freq_hz} Hz is below the apex's characteristic frequency ({:.1} Hz): outside the cochlea",
                self.apex_cf_hz()
            )
        }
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

    /// The map's ends: 20.7 kHz at the base and 20 Hz at the apex (Greenwood 1990, human);
    /// beyond them there is no place.
    #[test]
    fn frequencies_beyond_the_ends_have_no_place() {
        let g = Greenwood::HUMAN;
        assert!((g.base_cf_hz() - 165.4 * (10f64.powf(2.1) - 0.88)).abs() < 1e-9);
        assert!((g.apex_cf_hz() - 165.4 * 0.12).abs() < 1e-9);
        assert_eq!(g.place_on_cochlea_m(g.base_cf_hz() * 1.01), None);
        assert_eq!(g.place_on_cochlea_m(g.apex_cf_hz() * 0.99), None);
        assert_eq!(g.place_on_cochlea_m(1e9), None);
        let x = g.place_on_cochlea_m(1000.0).unwrap();
        assert!((x - g.place_m(1000.0)).abs() < 1e-15 && x > 0.0 && x < 0.035);
        assert!(g.outside_words(30_000.0).contains("above the base"));
        assert!(g.outside_words(10.0).contains("below the apex"));
    }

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
