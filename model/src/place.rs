//! The characteristic place: where along the cochlea a stimulus lands.
//!
//! Per window of steps, the envelope of every segment, `E_i = max |xi_r,i|` (or the RMS); the
//! peak is the argmax, refined by the parabola through `log E` at it and its two neighbours
//! (a Gaussian fitted to three points); its characteristic frequency is Greenwood's at that
//! place. Secondary peaks are the other local maxima within `threshold_db` of the largest,
//! largest first (two tones, broadband input).

use crate::greenwood::Greenwood;

/// How the envelope is taken over a window.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Envelope {
    /// Largest magnitude (default).
    #[default]
    PeakAbs,
    /// Root mean square.
    Rms,
}

/// A peak of a profile along the cochlea: the one peak type of the crate (the place
/// estimate, the tone analysis and the FE response all use it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// Segment (or node) of the largest sample.
    pub index: usize,
    /// Refined place, m from the base.
    pub place_m: f64,
    /// Profile at the refined place (same unit as the input, m for `xi_r`).
    pub value: f64,
}

impl Peak {
    /// The local maximum `e[i]` of a positive profile sampled at `x_m` (increasing, uniform or
    /// not), refined by [`log_parabola`].
    pub fn at(e: &[f64], x_m: &[f64], i: usize) -> Self {
        let (place_m, value) = log_parabola(e, x_m, i);
        Self { index: i, place_m, value }
    }

    /// Greenwood's frequency at the refined place, Hz.
    pub fn characteristic_frequency_hz(&self, greenwood: &Greenwood) -> f64 {
        greenwood.frequency_hz(self.place_m)
    }
}

/// The place estimate of one window.
#[derive(Debug, Clone, PartialEq)]
pub struct Place {
    /// The largest peak.
    pub peak: Peak,
    /// Other local maxima within the threshold, largest first.
    pub secondary: Vec<Peak>,
}

/// The largest finite sample of `e` over the places `x_m`, refined by [`log_parabola`];
/// `None` if the profile is empty, of another length than `x_m`, or has no positive finite
/// sample.
pub fn peak(x_m: &[f64], e: &[f64]) -> Option<Peak> {
    if e.is_empty() || x_m.len() != e.len() {
        return None;
    }
    // The first of equal maxima; NaN and infinite samples are passed over.
    let k = (0..e.len()).filter(|&i| e[i].is_finite()).fold(None, |b: Option<usize>, i| match b {
        Some(b) if e[b] >= e[i] => Some(b),
        _ => Some(i),
    })?;
    (e[k] > 0.0).then(|| Peak::at(e, x_m, k))
}

/// Peaks of an envelope `e` sampled at places `x_m`: the largest ([`peak`]) and the other
/// local maxima within `threshold_db` of it; `None` if all zero or not finite.
pub fn locate(e: &[f64], x_m: &[f64], threshold_db: f64) -> Option<Place> {
    let n = e.len().min(x_m.len());
    let top = peak(&x_m[..n], &e[..n])?;
    let floor = e[top.index] * 10f64.powf(threshold_db.min(0.0) / 20.0);
    let mut secondary: Vec<Peak> = (1..n.saturating_sub(1))
        .filter(|&i| i != top.index && e[i] >= floor && e[i] > e[i - 1] && e[i] >= e[i + 1])
        .map(|i| Peak::at(&e[..n], &x_m[..n], i))
        .collect();
    secondary.sort_by(|a, b| b.value.total_cmp(&a.value));
    Some(Place { peak: top, secondary })
}

/// The place (m) and value of a local maximum `e[i]` of a positive profile sampled at the
/// increasing places `x_m`, refined by the parabola through `ln e` at `i` and its two
/// neighbours (exact for a Gaussian; the vertex is kept between the midpoints of the two
/// neighbouring intervals). At either end, or next to a zero, the sample itself.
pub fn log_parabola(e: &[f64], x_m: &[f64], i: usize) -> (f64, f64) {
    let n = e.len().min(x_m.len());
    if !(i > 0 && i + 1 < n && e[i - 1] > 0.0 && e[i + 1] > 0.0 && e[i] > 0.0) {
        return (x_m[i], e[i]);
    }
    let (x0, x1, x2) = (x_m[i - 1], x_m[i], x_m[i + 1]);
    let (l0, l1, l2) = (e[i - 1].ln(), e[i].ln(), e[i + 1].ln());
    // Divided differences of the parabola through (x, ln e).
    let d01 = (l1 - l0) / (x1 - x0);
    let d12 = (l2 - l1) / (x2 - x1);
    let a = (d12 - d01) / (x2 - x0);
    if a.is_nan() || a >= 0.0 {
        return (x1, e[i]);
    }
    let xp = (0.5 * (x0 + x1 - d01 / a)).clamp(0.5 * (x0 + x1), 0.5 * (x1 + x2));
    (xp, (l0 + d01 * (xp - x0) + a * (xp - x0) * (xp - x1)).exp())
}

/// Accumulates the envelope of a window of steps, segment by segment.
#[derive(Debug, Clone)]
pub struct WindowEnvelope {
    mode: Envelope,
    acc: Vec<f64>,
    steps: usize,
}

impl WindowEnvelope {
    /// For `segments` segments.
    pub fn new(segments: usize, mode: Envelope) -> Self {
        Self { mode, acc: vec![0.0; segments], steps: 0 }
    }

    /// Adds one step's values (one per segment; extra values are ignored).
    pub fn push<T: Copy + Into<f64>>(&mut self, values: &[T]) {
        match self.mode {
            Envelope::PeakAbs => {
                for (a, &v) in self.acc.iter_mut().zip(values) {
                    *a = a.max(v.into().abs());
                }
            }
            Envelope::Rms => {
                for (a, &v) in self.acc.iter_mut().zip(values) {
                    let v: f64 = v.into();
                    *a += v * v;
                }
            }
        }
        self.steps += 1;
    }

    /// Steps accumulated so far.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// The envelope so far, and a reset for the next window.
    pub fn take(&mut self) -> Vec<f64> {
        let steps = self.steps.max(1) as f64;
        let out = match self.mode {
            Envelope::PeakAbs => self.acc.clone(),
            Envelope::Rms => self.acc.iter().map(|s| (s / steps).sqrt()).collect(),
        };
        self.acc.iter_mut().for_each(|a| *a = 0.0);
        self.steps = 0;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A Gaussian envelope is located exactly by the log-parabola, between grid points.
    #[test]
    fn a_gaussian_peak_is_found_between_segments() {
        let dx = 50e-6;
        let x: Vec<f64> = (0..700).map(|i| (i as f64 + 0.5) * dx).collect();
        let centre = 0.020_812_3;
        let e: Vec<f64> = x.iter().map(|&x| 3e-9 * (-((x - centre) / 1.2e-3).powi(2)).exp()).collect();
        let p = locate(&e, &x, -20.0).unwrap();
        assert!((p.peak.place_m - centre).abs() < 1e-9, "{}", p.peak.place_m);
        assert!((p.peak.value / 3e-9 - 1.0).abs() < 1e-9);
        assert!(p.secondary.is_empty());
        assert!(
            (p.peak.characteristic_frequency_hz(&Greenwood::HUMAN) - Greenwood::HUMAN.frequency_hz(centre)).abs()
                < 1e-9
        );
    }

    /// On a graded (non-uniform) grid too, as the FE meshes may be; an empty, all-zero or
    /// mismatched profile has no peak.
    #[test]
    fn a_gaussian_peak_is_found_on_a_graded_grid() {
        let x: Vec<f64> = (0..100).map(|i| 1e-4 * (i as f64 + 0.004 * (i * i) as f64)).collect();
        let a: Vec<f64> = x.iter().map(|x| 2.0 * (-(x - 8.337e-3f64).powi(2) / 1e-6).exp()).collect();
        let p = peak(&x, &a).unwrap();
        assert!((p.place_m - 8.337e-3).abs() < 1e-12, "{}", p.place_m);
        assert!((p.value - 2.0).abs() < 1e-12);
        assert!(peak(&x, &vec![0.0; 100]).is_none());
        assert!(peak(&x[..3], &a).is_none());
        assert!(peak(&[], &[]).is_none());
    }

    #[test]
    fn secondary_peaks_above_the_threshold_come_largest_first() {
        let x: Vec<f64> = (0..400).map(|i| i as f64 * 1e-4).collect();
        let bump = |c: f64, a: f64, x: f64| a * (-((x - c) / 1e-3).powi(2)).exp();
        let e: Vec<f64> =
            x.iter().map(|&x| bump(0.01, 1.0, x) + bump(0.02, 0.3, x) + bump(0.03, 0.05, x) + 1e-6).collect();
        let p = locate(&e, &x, -20.0).unwrap();
        assert!((p.peak.place_m - 0.01).abs() < 2e-5);
        assert_eq!(p.secondary.len(), 1, "{:?}", p.secondary);
        assert!((p.secondary[0].place_m - 0.02).abs() < 2e-5);
        let wide = locate(&e, &x, -30.0).unwrap();
        assert_eq!(wide.secondary.len(), 2);
        assert!(locate(&[0.0; 5], &x[..5], -20.0).is_none());
        assert!(locate(&[f64::NAN; 5], &x[..5], -20.0).is_none());
    }

    #[test]
    fn window_envelopes() {
        let mut w = WindowEnvelope::new(2, Envelope::Rms);
        for s in 0..4 {
            let v = if s % 2 == 0 { 1.0f32 } else { -1.0 };
            w.push(&[v, 0.5 * v]);
        }
        let e = w.take();
        assert!((e[0] - 1.0).abs() < 1e-12 && (e[1] - 0.5).abs() < 1e-12);
        assert_eq!(w.steps(), 0);
        let mut p = WindowEnvelope::new(2, Envelope::PeakAbs);
        p.push(&[0.1f64, -3.0]);
        p.push(&[-0.2f64, 1.0]);
        assert_eq!(p.take(), vec![0.2, 3.0]);
    }
}
