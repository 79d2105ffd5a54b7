//! The live cochleagram the readout publishes on `cochleagram` (`sensor_msgs/Image`): a
//! scrolling picture of the cochlea's response, place down (the base at the top row, the apex
//! at the bottom), simulated time across (the newest column at the right).
//!
//! Each `cochlea/profile` window (10 ms at the default 100 Hz) is one column: per row the
//! largest |xi_r| (m) of the segments the row covers. A picture holds the last
//! `cochleagram_span_s` of columns, in dB re its own largest value (at least
//! [`FLOOR_M`], so that silence stays dark), clipped at `cochleagram_range_db` below it, and
//! is published every `1 / cochleagram_rate_hz` of simulated time: `rgb8` through the viridis
//! colour map, or `mono16` (0 at the bottom of the range, 65535 at the top).

use std::collections::VecDeque;

use corti_wire::diagnostics::Image;
use corti_wire::msg::{Header, Time};
use serde::Deserialize;

/// The reference below which a picture is not brightened: a displacement far below what a
/// 0 dB SPL tone gives at its place (about 1e-9 m), m.
pub const FLOOR_M: f64 = 1e-12;

/// The picture's pixel format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Encoding {
    /// 8-bit red, green, blue through the viridis colour map (what viewers show as it is).
    #[default]
    Rgb8,
    /// 16-bit grey, little-endian: the dB value scaled to 0–65535.
    Mono16,
}

impl Encoding {
    /// The `sensor_msgs/image_encodings` name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Rgb8 => "rgb8",
            Self::Mono16 => "mono16",
        }
    }

    fn bytes_per_pixel(self) -> usize {
        match self {
            Self::Rgb8 => 3,
            Self::Mono16 => 2,
        }
    }
}

/// What the picture shows and how often.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Pictures per simulated second (0: none).
    pub rate_hz: f64,
    /// Simulated seconds across a picture.
    pub span_s: f64,
    /// dB below the picture's largest value that are drawn.
    pub range_db: f64,
    /// Rows (place); at most the segments.
    pub rows: usize,
    /// Pixel format.
    pub encoding: Encoding,
}

/// The scrolling picture.
#[derive(Debug, Clone)]
pub struct LiveCochleagram {
    settings: Settings,
    /// The window of the columns, s (a new window length starts the picture again).
    window_s: f64,
    /// Per column, per row: the largest |xi_r| in dB re 1 m.
    columns: VecDeque<Vec<f32>>,
    /// Simulated time since the last picture, s.
    since_s: f64,
}

impl LiveCochleagram {
    /// An empty picture.
    pub fn new(settings: Settings) -> Self {
        Self { settings, window_s: 0.0, columns: VecDeque::new(), since_s: 0.0 }
    }

    /// The columns a picture holds at `window_s` per column.
    fn width(&self) -> usize {
        ((self.settings.span_s / self.window_s).round() as usize).clamp(2, 6000)
    }

    /// One profile window of `window_s` seconds: its per-segment largest |xi_r| (m). Returns
    /// the picture when one is due, stamped `stamp`.
    pub fn push(&mut self, rl_peak_m: &[f32], window_s: f64, stamp: Time) -> Option<Image> {
        if self.settings.rate_hz <= 0.0 || rl_peak_m.is_empty() || !(window_s > 0.0 && window_s.is_finite()) {
            return None;
        }
        if (window_s / self.window_s - 1.0).abs() > 1e-6 {
            self.window_s = window_s;
            self.columns.clear();
            self.since_s = 0.0;
        }
        let n = rl_peak_m.len();
        let rows = self.settings.rows.clamp(1, n);
        // Each row's value in dB re 1 m, once per column (a picture then only shifts them).
        let column = (0..rows)
            .map(|r| {
                let (a, b) = (r * n / rows, ((r + 1) * n / rows).max(r * n / rows + 1));
                let v = rl_peak_m[a..b].iter().fold(0.0f32, |m, v| if v.is_finite() { m.max(v.abs()) } else { m });
                20.0 * v.max(f32::MIN_POSITIVE).log10()
            })
            .collect();
        if self.columns.front().is_some_and(|c: &Vec<f32>| c.len() != rows) {
            self.columns.clear();
        }
        self.columns.push_back(column);
        while self.columns.len() > self.width() {
            self.columns.pop_front();
        }
        self.since_s += window_s;
        if self.since_s + 1e-9 < 1.0 / self.settings.rate_hz {
            return None;
        }
        self.since_s = 0.0;
        Some(self.picture(stamp, rows))
    }

    /// The picture of the columns held, the oldest at the left (dark where none is yet).
    fn picture(&self, stamp: Time, rows: usize) -> Image {
        let width = self.width();
        let floor_db = 20.0 * (FLOOR_M as f32).log10();
        let top_db = self.columns.iter().flatten().fold(floor_db, |m, &v| m.max(v));
        let range = self.settings.range_db;
        let bpp = self.settings.encoding.bytes_per_pixel();
        let step = width * bpp;
        let mut data = vec![0u8; rows * step];
        let blank = width - self.columns.len();
        for (j, column) in self.columns.iter().enumerate() {
            for (r, &v) in column.iter().enumerate() {
                let t = ((f64::from(v - top_db) + range) / range).clamp(0.0, 1.0);
                let at = r * step + (blank + j) * bpp;
                match self.settings.encoding {
                    Encoding::Rgb8 => data[at..at + 3].copy_from_slice(&viridis(t)),
                    Encoding::Mono16 => data[at..at + 2].copy_from_slice(&((t * 65535.0).round() as u16).to_le_bytes()),
                }
            }
        }
        if self.settings.encoding == Encoding::Rgb8 {
            // Columns not yet filled show the colour of the bottom of the range.
            let dark = viridis(0.0);
            for r in 0..rows {
                for j in 0..blank {
                    let at = r * step + j * 3;
                    data[at..at + 3].copy_from_slice(&dark);
                }
            }
        }
        Image {
            header: Header { stamp, frame_id: "cochlea".into() },
            height: rows as u32,
            width: width as u32,
            encoding: self.settings.encoding.as_str().into(),
            is_bigendian: 0,
            step: step as u32,
            data,
        }
    }
}

/// The viridis colour map at `t` in 0–1 (dark blue to yellow), by linear interpolation
/// between nine of its colours.
pub fn viridis(t: f64) -> [u8; 3] {
    const STOPS: [[f64; 3]; 9] = [
        [68.0, 1.0, 84.0],
        [71.0, 44.0, 122.0],
        [59.0, 81.0, 139.0],
        [44.0, 113.0, 142.0],
        [33.0, 144.0, 141.0],
        [39.0, 173.0, 129.0],
        [92.0, 200.0, 99.0],
        [170.0, 220.0, 50.0],
        [253.0, 231.0, 37.0],
    ];
    let x = t.clamp(0.0, 1.0) * (STOPS.len() - 1) as f64;
    let k = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - k as f64;
    std::array::from_fn(|c| (STOPS[k][c] + f * (STOPS[k + 1][c] - STOPS[k][c])).round() as u8)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings(encoding: Encoding) -> Settings {
        Settings { rate_hz: 20.0, span_s: 0.5, range_db: 60.0, rows: 100, encoding }
    }

    /// A profile with a peak at segment `peak` of 700, 1e-9 m, falling 20 dB per 50 segments.
    fn profile(peak: usize) -> Vec<f32> {
        (0..700).map(|i| 1e-9 * 10f32.powf(-(i as f32 - peak as f32).abs() / 50.0)).collect()
    }

    #[test]
    fn pictures_scroll_at_their_rate_with_the_peak_in_its_row() {
        let mut c = LiveCochleagram::new(settings(Encoding::Mono16));
        let mut pictures = Vec::new();
        for k in 0..100u64 {
            let peak = if k < 50 { 210 } else { 490 };
            if let Some(p) = c.push(&profile(peak), 0.01, Time::from_seconds(0.01 * k as f64)) {
                pictures.push(p);
            }
        }
        // 1 s of 10 ms windows at 20 pictures per simulated second.
        assert_eq!(pictures.len(), 20);
        let last = pictures.last().unwrap();
        assert_eq!((last.height, last.width, last.encoding.as_str(), last.step), (100, 50, "mono16", 100));
        assert_eq!(last.data.len(), 100 * 100);
        let px =
            |p: &Image, r: usize, j: usize| u16::from_le_bytes([p.data[r * 100 + 2 * j], p.data[r * 100 + 2 * j + 1]]);
        // The newest column's brightest row is the peak's: segment 490 of 700, row 70.
        let brightest = (0..100).max_by_key(|&r| px(last, r, 49)).unwrap();
        assert_eq!(brightest, 70);
        assert_eq!(px(last, 70, 49), 65535);
        // A row shows the largest of its 7 segments: row 63 (segments 441–447) is 43 segments
        // from the peak, 20 · 43 / 50 = 17.2 dB of the 60 dB range down.
        let v = f64::from(px(last, 63, 49)) / 65535.0;
        assert!((v - (1.0 - 17.2 / 60.0)).abs() < 1e-4, "{v}");
        // The first picture has columns only at its right: the left is dark.
        assert_eq!(px(&pictures[0], 30, 0), 0);
        assert!(px(&pictures[0], 30, 49) > 60000);
    }

    #[test]
    fn rgb_pictures_use_viridis_and_silence_stays_dark() {
        let mut c = LiveCochleagram::new(Settings { rate_hz: 100.0, ..settings(Encoding::Rgb8) });
        let p = c.push(&vec![1e-15; 700], 0.01, Time::default()).unwrap();
        assert_eq!((p.encoding.as_str(), p.step), ("rgb8", 150));
        assert!(p.data.chunks(3).all(|px| px == viridis(0.0)), "below the floor: the bottom colour");
        let p = c.push(&profile(350), 0.01, Time::default()).unwrap();
        let at = 50 * 150 + 49 * 3;
        assert_eq!(&p.data[at..at + 3], &viridis(1.0));
        assert_eq!(viridis(0.0), [68, 1, 84]);
        assert_eq!(viridis(1.0), [253, 231, 37]);
        // Off, or a malformed window: nothing.
        let mut off = LiveCochleagram::new(Settings { rate_hz: 0.0, ..settings(Encoding::Rgb8) });
        assert!(off.push(&profile(1), 0.01, Time::default()).is_none());
        assert!(c.push(&profile(1), f64::NAN, Time::default()).is_none());
        assert!(c.push(&[], 0.01, Time::default()).is_none());
    }
}
