//! A sensorineural hearing loss from an audiogram: the outer hair cells' part as a smooth
//! reduction of the OHC gain along the cochlea, the rest as inner-hair-cell / neural loss.
//!
//! **Threshold.** The model's threshold of a tone at `f` is the level (dB SPL, peak amplitude
//! `20 µPa · 10^(L/20)` as everywhere in Corti) at which the largest steady-state BM
//! displacement anywhere along the cochlea reaches the **criterion**: the largest BM
//! displacement that a 1 kHz tone at 0 dB SPL gives in the normal ear of the same
//! configuration (1.76e-9 m with the defaults). A loss of `L` dB HL at `f` is a threshold
//! `L` dB above the normal ear's at `f`.
//!
//! **Outer hair cells.** The OHC gain `g(x)` of every segment is multiplied by a factor
//! `γ(x) ∈ [0, 1]`, a monotone cubic (PCHIP) through knots in place, flat beyond the end
//! knots ([`crate::active::ohc_gain_at`]). The knots are the frequencies of a grid
//! ([`grid_hz`]: the audiogram's points and the octaves from 125 Hz to 16 kHz, or to a
//! quarter of the sampling rate, no two more than a third of an octave apart; the audiogram
//! is interpolated linearly in log frequency between its points and held flat beyond them),
//! each [`AMPLIFYING_OFFSET_M`] basal of where
//! the normal ear's response to its frequency peaks, where the gain matters most for it. The
//! knots' values are fitted on the nonlinear model in the time domain: a tone at each grid
//! frequency at the level of its wanted threshold should give the criterion; each miss (dB)
//! moves its knot by `0.7 · miss / active gain`, smoothed over neighbouring knots (1/4,
//! 1/2, 1/4, so knots cannot trade gain against each other), until every miss is below
//! [`FIT_TOLERANCE_DB`] or the knot is at 0. Starting value and step rest on a measured
//! rule: lowering `γ` uniformly raises the threshold by about `(1 − γ)` times the active
//! gain. The active gain (the passive ear's threshold above the normal one) is the largest
//! loss the OHCs can account for: 17 dB at 125 Hz, 41 dB at 1 kHz, 51 dB at 4 kHz and 43 dB
//! at 8 kHz with the defaults.
//!
//! **Inner hair cells.** What the OHCs cannot account for at a grid frequency
//! (`loss − OHC shift`) is taken as inner-hair-cell / neural loss: the neural stage
//! attenuates the IHC's drive (the RL velocity) by that many dB at the channel whose place
//! is the tone's peak (linear in place between grid points, flat beyond), which moves every
//! fibre's rate-level function up by the same amount ([`HearingLoss::ihc_gain_at_place`],
//! [`crate::neural::Fibres::set_input_gains`]).
//!
//! The fit takes 6–10 s on two cores (22–24 grid frequencies; about 15 tones each).

use std::fmt;

use crate::active::{ohc_gain_at, Cochlea, CochleaConfig, GainKnot, Met, ModelError, Threads};
use crate::analysis::{tone_response, AnalysisError};
use crate::check::OutOfRange;
use crate::stimulus::Stimulus;

/// Audiogram frequencies the model accepts, Hz (the clinical 125 Hz to the extended 16 kHz).
pub const FREQUENCY_RANGE_HZ: (f64, f64) = (125.0, 16_000.0);
/// Losses the model accepts, dB HL.
pub const LOSS_RANGE_DB: (f64, f64) = (0.0, 120.0);
/// Most points of an audiogram.
pub const MAX_POINTS: usize = 16;
/// How far basal of a tone's peak its threshold depends most on the OHC gain, m: a 2 mm wide
/// dip of the gain to zero raises the threshold most (18–28 dB at 0.5, 1 and 4 kHz) when it is
/// centred 1.5 mm basal of the peak, where the wave is amplified on its way; at the peak
/// itself the dip raises it 5–20 dB, 2 mm apical of it not at all. The knot of each frequency
/// sits there.
pub const AMPLIFYING_OFFSET_M: f64 = 1.5e-3;
/// The largest spacing of the fit's grid, octaves.
pub const GRID_OCTAVES: f64 = 1.0 / 3.0;
/// The fit's tolerance on the threshold shift, dB.
pub const FIT_TOLERANCE_DB: f64 = 0.5;

/// Why an audiogram could not be read or fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HearingLossError {
    /// The text is not `HZ:DB,HZ:DB,…`.
    #[error("audiogram `{text}`: {reason} (expected pairs of frequency in Hz and loss in dB HL, e.g. 250:10,1000:20,4000:60)")]
    Parse {
        /// The text given.
        text: String,
        /// What is wrong.
        reason: String,
    },
    /// A frequency or loss out of range, or the frequencies not increasing.
    #[error("audiogram {0}")]
    OutOfRange(#[from] OutOfRange),
    /// The model could not be built.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A tone could not be run.
    #[error(transparent)]
    Analysis(#[from] AnalysisError),
}

/// One point of an audiogram.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AudiogramPoint {
    /// Frequency, Hz.
    pub frequency_hz: f64,
    /// Hearing loss, dB HL (the threshold's rise above the normal ear's).
    pub loss_db_hl: f64,
}

/// An audiogram: losses at increasing frequencies, interpolated linearly in log frequency
/// between its points and held flat beyond them.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Audiogram {
    points: Vec<AudiogramPoint>,
}

impl Audiogram {
    /// An audiogram of `points`: 1 to [`MAX_POINTS`], frequencies strictly increasing in
    /// [`FREQUENCY_RANGE_HZ`], losses in [`LOSS_RANGE_DB`].
    pub fn new(points: Vec<AudiogramPoint>) -> Result<Self, HearingLossError> {
        let n = points.len() as f64;
        if points.is_empty() || points.len() > MAX_POINTS {
            return Err(OutOfRange::new("points", n, "1 to 16 points").into());
        }
        let (f_lo, f_hi) = FREQUENCY_RANGE_HZ;
        let mut previous = 0.0;
        for (k, p) in points.iter().enumerate() {
            let f = p.frequency_hz;
            if !(f.is_finite() && (f_lo..=f_hi).contains(&f)) {
                return Err(OutOfRange::new(format!("points[{k}].frequency_hz"), f, "in 125..=16000 Hz").into());
            }
            if f <= previous {
                return Err(OutOfRange::new(
                    format!("points[{k}].frequency_hz"),
                    f,
                    "above the previous point's frequency (increasing order, each frequency once)",
                )
                .into());
            }
            let l = p.loss_db_hl;
            if !(l.is_finite() && (LOSS_RANGE_DB.0..=LOSS_RANGE_DB.1).contains(&l)) {
                return Err(OutOfRange::new(format!("points[{k}].loss_db_hl"), l, "in 0..=120 dB HL").into());
            }
            previous = f;
        }
        Ok(Self { points })
    }

    /// Reads `HZ:DB,HZ:DB,…` (e.g. `250:10,1000:20,4000:60`; spaces allowed).
    pub fn parse(text: &str) -> Result<Self, HearingLossError> {
        let bad = |reason: String| HearingLossError::Parse { text: text.to_string(), reason };
        let mut points = Vec::new();
        for (k, pair) in text.split(',').enumerate() {
            let pair = pair.trim();
            let Some((f, l)) = pair.split_once(':') else {
                return Err(bad(format!("point {k} `{pair}` has no `:`")));
            };
            let number = |s: &str, what: &str| {
                s.trim().parse::<f64>().map_err(|_| bad(format!("point {k}: {what} `{}` is not a number", s.trim())))
            };
            points.push(AudiogramPoint { frequency_hz: number(f, "frequency")?, loss_db_hl: number(l, "loss")? });
        }
        Self::new(points)
    }

    /// The points, by increasing frequency.
    pub fn points(&self) -> &[AudiogramPoint] {
        &self.points
    }

    /// True when every loss is 0 dB HL: the normal ear.
    pub fn is_normal(&self) -> bool {
        self.points.iter().all(|p| p.loss_db_hl == 0.0)
    }

    /// The loss at `frequency_hz`, dB HL: linear in log frequency between points, flat
    /// beyond the first and last.
    pub fn loss_db_at(&self, frequency_hz: f64) -> f64 {
        interpolate(
            &self.points.iter().map(|p| (p.frequency_hz.ln(), p.loss_db_hl)).collect::<Vec<_>>(),
            frequency_hz.ln(),
        )
    }
}

impl fmt::Display for Audiogram {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (k, p) in self.points.iter().enumerate() {
            if k > 0 {
                f.write_str(",")?;
            }
            write!(f, "{}:{}", p.frequency_hz, p.loss_db_hl)?;
        }
        Ok(())
    }
}

/// Linear interpolation through `(x, y)` points with increasing `x`, flat beyond the ends.
fn interpolate(points: &[(f64, f64)], x: f64) -> f64 {
    let (Some(&(x0, y0)), Some(&(xn, yn))) = (points.first(), points.last()) else { return 0.0 };
    if x <= x0 {
        return y0;
    }
    if x >= xn {
        return yn;
    }
    let k = points.partition_point(|p| p.0 <= x).clamp(1, points.len() - 1);
    let ((xa, ya), (xb, yb)) = (points[k - 1], points[k]);
    ya + (yb - ya) * (x - xa) / (xb - xa)
}

/// How the loss at one frequency of the fit's grid is split.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LossSplit {
    /// Frequency, Hz.
    pub frequency_hz: f64,
    /// A point of the audiogram (else a point of the grid between or beyond them).
    pub on_audiogram: bool,
    /// The audiogram's loss there (interpolated between its points), dB HL.
    pub loss_db_hl: f64,
    /// Where the normal ear's response to this frequency peaks at its threshold, m from the
    /// stapes: the place whose channel the IHC part applies to.
    pub peak_place_m: f64,
    /// The OHC gain map's knot for this frequency, [`AMPLIFYING_OFFSET_M`] basal of the
    /// peak, m from the stapes.
    pub place_m: f64,
    /// The fitted factor on the OHC gain at that place, a knot of the map (1 normal, 0 none).
    pub ohc_gain: f64,
    /// The threshold shift the reduced OHC gain gives there, measured on the nonlinear
    /// model, dB.
    pub ohc_db: f64,
    /// The rest, taken as inner-hair-cell / neural loss: `max(0, loss − ohc_db)`, dB.
    pub ihc_db: f64,
    /// The normal ear's threshold at this frequency, dB SPL.
    pub normal_threshold_db_spl: f64,
}

/// A fitted hearing loss.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HearingLoss {
    /// The audiogram fitted.
    pub audiogram: Audiogram,
    /// The threshold criterion: the largest BM displacement of a 1 kHz tone at 0 dB SPL in
    /// the normal ear, m.
    pub criterion_m: f64,
    /// Per frequency of the fit's grid ([`grid_hz`]), how its loss is split.
    pub split: Vec<LossSplit>,
}

impl HearingLoss {
    /// Fits `audiogram` to the cochlea of `config` (its parameters, MET and kernel; any
    /// `ohc_gain_knots` it has are replaced). A normal audiogram (all 0 dB HL) gives no knots,
    /// the normal ear exactly. With the MET off the OHCs give no gain and the whole loss is
    /// the IHCs'.
    pub fn fit(config: &CochleaConfig, audiogram: &Audiogram) -> Result<Self, HearingLossError> {
        let mut normal = config.clone();
        normal.params.ohc_gain_knots.clear();
        normal.threads = Threads::One;
        // Tones up to a quarter of the sampling rate (16 kHz at the default 10 µs step).
        let top_hz = (0.25 / config.params.dt_s).min(FREQUENCY_RANGE_HZ.1);
        if let Some((k, p)) = audiogram.points().iter().enumerate().find(|(_, p)| p.frequency_hz > top_hz) {
            return Err(OutOfRange::new(
                format!("points[{k}].frequency_hz"),
                p.frequency_hz,
                "at most a quarter of the model's sampling rate (1 / (4 dt_s))",
            )
            .into());
        }
        let grid = grid_hz(audiogram, top_hz);
        let losses: Vec<f64> = grid.iter().map(|&f| audiogram.loss_db_at(f)).collect();
        let mut cochlea = Cochlea::new(normal.clone())?;
        let criterion_m = largest_bm(&mut cochlea, 1000.0, 0.0)?.0;
        // The normal thresholds, and where each tone peaks: the knots' places.
        let normal_at = each_frequency(&normal, &grid, |c, k| {
            let level = threshold_db_spl(c, grid[k], criterion_m, 0.0)?;
            Ok((level, largest_bm(c, grid[k], level)?.1))
        })?;
        let normal_threshold: Vec<f64> = normal_at.iter().map(|t| t.0).collect();
        let peaks: Vec<f64> = normal_at.iter().map(|t| t.1).collect();
        let places: Vec<f64> = normal_at.iter().map(|t| (t.1 - AMPLIFYING_OFFSET_M).max(0.0)).collect();
        // Higher frequencies peak nearer the stapes. Two knots at one place (frequencies too
        // close for the segments) would not be a map.
        for k in 1..places.len() {
            if places[k] >= places[k - 1] {
                return Err(OutOfRange::new(
                    "segments",
                    config.params.segments as f64,
                    "enough for each third of an octave of the fit's grid to peak at a segment of its own",
                )
                .into());
            }
        }
        let mut gains = vec![1.0; grid.len()];
        let mut shifts = vec![0.0; grid.len()];
        if !audiogram.is_normal() && normal.met != Met::Off {
            // The active gain: the passive ear's threshold above the normal one (the passive
            // model is linear, so one tone finds it).
            let passive = CochleaConfig { met: Met::Off, ..normal.clone() };
            let active_gain_db = each_frequency(&passive, &grid, |c, k| {
                let a = largest_bm(c, grid[k], normal_threshold[k])?.0;
                Ok(20.0 * (criterion_m / a).log10())
            })?;
            // Removing a fraction `1 - γ` of the OHC gain uniformly raises the threshold by
            // about that fraction of the active gain (within 0.03 of it from γ = 0 to 1 at
            // 1 and 4 kHz), so `1 - loss / gain` starts each knot, and the same slope turns a
            // miss into a step (smaller than the knot's own effect, which its neighbours
            // share: the iteration converges without trading gain between knots).
            for k in 0..grid.len() {
                gains[k] = (1.0 - losses[k] / active_gain_db[k].max(1.0)).clamp(0.0, 1.0);
            }
            for _ in 0..12 {
                let impaired = with_knots(&normal, &places, &gains);
                // At the level of the wanted threshold the response should be the criterion:
                // a response too small (a miss > 0) means too much loss.
                let misses = each_frequency(&impaired, &grid, |c, k| {
                    let a = largest_bm(c, grid[k], normal_threshold[k] + losses[k])?.0;
                    Ok(20.0 * (criterion_m / a).log10())
                })?;
                // Each knot's step, as a fraction of its active gain; a knot held at a bound
                // by a miss that pushes it outwards takes no step.
                let n = grid.len();
                let mut step = vec![0.0; n];
                let mut worst: f64 = 0.0;
                for k in 0..n {
                    let stuck = (gains[k] <= 0.0 && misses[k] < 0.0) || (gains[k] >= 1.0 && misses[k] > 0.0);
                    if !stuck {
                        worst = worst.max(misses[k].abs());
                        step[k] = misses[k] / active_gain_db[k].max(1.0);
                    }
                }
                // The steps smoothed over neighbouring knots (weights 1/4, 1/2, 1/4): a
                // tone's threshold depends on the gain over half an octave or more of
                // place, so knots alternating high and low would trade against each other
                // and meet the knots' thresholds with wild ones between them.
                for k in 0..n {
                    let (l, r) = (step[k.saturating_sub(1)], step[(k + 1).min(n - 1)]);
                    gains[k] = (gains[k] + 0.7 * (0.25 * l + 0.5 * step[k] + 0.25 * r)).clamp(0.0, 1.0);
                }
                if worst <= FIT_TOLERANCE_DB {
                    break;
                }
            }
            let impaired = with_knots(&normal, &places, &gains);
            shifts = each_frequency(&impaired, &grid, |c, k| {
                Ok(threshold_db_spl(c, grid[k], criterion_m, normal_threshold[k] + losses[k])? - normal_threshold[k])
            })?;
        }
        let split = grid
            .iter()
            .enumerate()
            .map(|(k, &f)| LossSplit {
                frequency_hz: f,
                on_audiogram: audiogram.points().iter().any(|p| p.frequency_hz == f),
                loss_db_hl: losses[k],
                peak_place_m: peaks[k],
                place_m: places[k],
                ohc_gain: gains[k],
                ohc_db: shifts[k],
                ihc_db: (losses[k] - shifts[k]).max(0.0),
                normal_threshold_db_spl: normal_threshold[k],
            })
            .collect();
        Ok(Self { audiogram: audiogram.clone(), criterion_m, split })
    }

    /// The OHC gain map's knots (none for a normal audiogram).
    pub fn knots(&self) -> Vec<GainKnot> {
        if self.split.iter().all(|s| s.ohc_gain == 1.0) {
            return Vec::new();
        }
        let (places, gains): (Vec<f64>, Vec<f64>) = self.split.iter().map(|s| (s.place_m, s.ohc_gain)).unzip();
        knots_at(&places, &gains)
    }

    /// `config` with this loss's OHC gain map.
    pub fn apply(&self, config: &CochleaConfig) -> CochleaConfig {
        let mut c = config.clone();
        c.params.ohc_gain_knots = self.knots();
        c
    }

    /// The inner-hair-cell / neural loss of the channel at `x_m` (m from the stapes), dB:
    /// linear in place between the grid's peak places, flat beyond.
    pub fn ihc_loss_db_at_place(&self, x_m: f64) -> f64 {
        interpolate(&self.split.iter().rev().map(|s| (s.peak_place_m, s.ihc_db)).collect::<Vec<_>>(), x_m)
    }

    /// The factor on the IHC's drive at `x_m`: `10^(-ihc_db / 20)`.
    pub fn ihc_gain_at_place(&self, x_m: f64) -> f64 {
        10f64.powf(-self.ihc_loss_db_at_place(x_m) / 20.0)
    }

    /// The OHC gain factor at `x_m` (the fitted map).
    pub fn ohc_gain_at_place(&self, x_m: f64) -> f64 {
        ohc_gain_at(&self.knots(), x_m)
    }

    /// The largest `|loss − (ohc_db + ihc_db)|` over the points, dB: how far the split misses
    /// the audiogram (0 where the OHCs account for less than the loss, by construction).
    pub fn residual_db(&self) -> f64 {
        self.split.iter().map(|s| (s.loss_db_hl - s.ohc_db - s.ihc_db).abs()).fold(0.0, f64::max)
    }
}

/// `config` with knots at `places` (decreasing, as the audiogram's frequencies increase) of
/// `gains`.
fn with_knots(config: &CochleaConfig, places: &[f64], gains: &[f64]) -> CochleaConfig {
    let mut c = config.clone();
    c.params.ohc_gain_knots = knots_at(places, gains);
    c
}

/// The knots of `gains` at `places` (decreasing, as the grid's frequencies increase), in
/// increasing place as the map wants them.
fn knots_at(places: &[f64], gains: &[f64]) -> Vec<GainKnot> {
    places.iter().zip(gains).rev().map(|(&place_m, &gain)| GainKnot { place_m, gain }).collect()
}

/// The frequencies of the fit, Hz: the knots' (the audiogram's points and the octaves from
/// 125 Hz up to `top_hz`), with points between them so that no two neighbours are more than
/// [`GRID_OCTAVES`] apart. The OHC shift is measured at each, and the IHC part is what the
/// audiogram asks beyond it.
pub fn grid_hz(audiogram: &Audiogram, top_hz: f64) -> Vec<f64> {
    let anchors = anchors_hz(audiogram, top_hz);
    let mut grid = vec![anchors[0]];
    for w in anchors.windows(2) {
        let octaves = (w[1] / w[0]).log2();
        let parts = (octaves / GRID_OCTAVES - 1e-9).ceil().max(1.0) as usize;
        for j in 1..parts {
            grid.push(w[0] * 2f64.powf(octaves * j as f64 / parts as f64));
        }
        grid.push(w[1]);
    }
    grid
}

/// The knots' frequencies, Hz: the audiogram's points, and the octaves 125 Hz · 2^k up to
/// 16 kHz that are more than 0.3 octave from every point (so that the map is fitted over
/// the whole cochlea, with the audiogram held flat beyond its ends, and no two knots are
/// close enough to trade gain against each other).
fn anchors_hz(audiogram: &Audiogram, top_hz: f64) -> Vec<f64> {
    let (lo, hi) = FREQUENCY_RANGE_HZ;
    let points: Vec<f64> = audiogram.points().iter().map(|p| p.frequency_hz).collect();
    let mut anchors = points.clone();
    let octaves = (hi / lo).log2().round() as i32;
    for k in 0..=octaves {
        let f = lo * 2f64.powi(k);
        if f <= top_hz && points.iter().all(|&p| (f / p).log2().abs() > 0.3) {
            anchors.push(f);
        }
    }
    anchors.sort_by(f64::total_cmp);
    anchors
}

/// `f(cochlea, k)` for every `k` of `grid`, on a cochlea of `config`: on two threads (each
/// with a cochlea of its own) where the machine has two cores, as the tones are independent.
fn each_frequency<T: Send>(
    config: &CochleaConfig,
    grid: &[f64],
    f: impl Fn(&mut Cochlea, usize) -> Result<T, HearingLossError> + Sync,
) -> Result<Vec<T>, HearingLossError> {
    let two = std::thread::available_parallelism().is_ok_and(|n| n.get() >= 2) && grid.len() > 1;
    let run = |ks: std::ops::Range<usize>| -> Result<Vec<T>, HearingLossError> {
        let mut c = Cochlea::new(config.clone())?;
        ks.map(|k| f(&mut c, k)).collect()
    };
    if !two {
        return run(0..grid.len());
    }
    // The low frequencies take longest (longer tones): split the work, not the count.
    let half = grid.len() / 3;
    let (low, high) = std::thread::scope(|s| {
        let low = s.spawn(|| run(0..half));
        let high = run(half..grid.len());
        (low.join(), high)
    });
    let mut out = match low {
        Ok(r) => r?,
        Err(_) => return Err(ModelError::Thread { reason: "a threshold thread panicked".into() }.into()),
    };
    out.extend(high?);
    Ok(out)
}

/// The steady-state tone protocol of the thresholds: a 2.5 ms raised-cosine onset, the
/// response over whole cycles of the last `max(5 ms, 2 periods)` of `30 ms + 6 periods`.
fn protocol(frequency_hz: f64) -> (f64, f64) {
    let period = 1.0 / frequency_hz;
    (0.03 + 6.0 * period, (2.0 * period).max(0.005))
}

/// The largest steady-state BM displacement anywhere along `cochlea` of a tone (m), and the
/// place of that peak (m from the stapes).
pub fn largest_bm(cochlea: &mut Cochlea, frequency_hz: f64, level_db_spl: f64) -> Result<(f64, f64), HearingLossError> {
    let (duration_s, window_s) = protocol(frequency_hz);
    let r = tone_response(
        cochlea,
        &Stimulus::tone(frequency_hz, level_db_spl, duration_s),
        frequency_hz,
        duration_s,
        window_s,
    )?;
    let (i, a) =
        r.bm_displacement_m.iter().copied().enumerate().fold((0, 0.0), |b, (i, a)| if a > b.1 { (i, a) } else { b });
    Ok((a, cochlea.segment_table().x_m[i]))
}

/// The model's threshold at `frequency_hz`, dB SPL: the level whose largest steady-state BM
/// displacement is `criterion_m`, found from `guess_db_spl` by secant steps on the level
/// (within 0.05 dB; the growth near threshold is 0.5–1 dB/dB).
pub fn threshold_db_spl(
    cochlea: &mut Cochlea,
    frequency_hz: f64,
    criterion_m: f64,
    guess_db_spl: f64,
) -> Result<f64, HearingLossError> {
    let mut level = guess_db_spl.clamp(-40.0, 160.0);
    let mut previous: Option<(f64, f64)> = None;
    for _ in 0..10 {
        let a = largest_bm(cochlea, frequency_hz, level)?.0;
        let miss_db = 20.0 * (criterion_m / a).log10();
        if miss_db.abs() < 0.05 || !miss_db.is_finite() {
            break;
        }
        let slope = match previous {
            Some((l0, a0)) if (level - l0).abs() > 1e-3 => (20.0 * (a / a0).log10() / (level - l0)).clamp(0.2, 1.2),
            _ => 1.0,
        };
        previous = Some((level, a));
        level = (level + miss_db / slope).clamp(-40.0, 160.0);
    }
    Ok(level)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn audiograms_parse_and_name_what_is_wrong() {
        let a = Audiogram::parse("250:10, 1000:20,4000:60").unwrap();
        assert_eq!(a.points().len(), 3);
        assert_eq!(a.to_string(), "250:10,1000:20,4000:60");
        assert!((a.loss_db_at(500.0) - 15.0).abs() < 1e-9, "half-way in log frequency");
        assert_eq!(a.loss_db_at(100.0), 10.0);
        assert_eq!(a.loss_db_at(8000.0), 60.0);
        assert!(!a.is_normal());
        assert!(Audiogram::parse("500:0,2000:0").unwrap().is_normal());
        for (text, needle) in [
            ("1000", "no `:`"),
            ("1000:x", "loss `x` is not a number"),
            ("", "no `:`"),
            ("1000:20,500:10", "points[1].frequency_hz"),
            ("1000:20,1000:10", "points[1].frequency_hz"),
            ("50:20", "in 125..=16000 Hz"),
            ("1000:-5", "in 0..=120 dB HL"),
            ("1000:nan", "points[0].loss_db_hl"),
            ("1000:200", "points[0].loss_db_hl"),
        ] {
            let e = Audiogram::parse(text).unwrap_err().to_string();
            assert!(e.contains(needle), "{text}: {e}");
        }
        let many = (0..17).map(|k| format!("{}:10", 200 + 100 * k)).collect::<Vec<_>>().join(",");
        assert!(Audiogram::parse(&many).unwrap_err().to_string().contains("1 to 16 points"));
    }

    #[test]
    fn points_beyond_a_quarter_of_the_sampling_rate_are_refused() {
        let mut c = CochleaConfig::default();
        c.params.dt_s = 1e-4;
        let e = HearingLoss::fit(&c, &Audiogram::parse("1000:10,4000:20").unwrap()).unwrap_err().to_string();
        assert!(e.contains("points[1].frequency_hz") && e.contains("quarter"), "{e}");
        let grid = grid_hz(&Audiogram::parse("1000:10").unwrap(), 2500.0);
        assert!(grid.iter().all(|&f| f <= 2500.0) && grid.contains(&1000.0) && grid[0] == 125.0, "{grid:?}");
        assert!(grid.windows(2).all(|w| (w[1] / w[0]).log2() <= GRID_OCTAVES + 1e-9), "{grid:?}");
    }

    #[test]
    fn the_gain_map_is_monotone_between_knots_and_flat_beyond() {
        let knots = [
            GainKnot { place_m: 0.005, gain: 0.1 },
            GainKnot { place_m: 0.012, gain: 0.2 },
            GainKnot { place_m: 0.02, gain: 0.9 },
            GainKnot { place_m: 0.028, gain: 1.0 },
        ];
        assert_eq!(ohc_gain_at(&knots, 0.0), 0.1);
        assert_eq!(ohc_gain_at(&knots, 0.035), 1.0);
        for k in &knots {
            assert!((ohc_gain_at(&knots, k.place_m) - k.gain).abs() < 1e-12);
        }
        let mut last = 0.0;
        for i in 0..=700 {
            let g = ohc_gain_at(&knots, i as f64 * 0.035 / 700.0);
            assert!(g >= last - 1e-15 && (0.0..=1.0).contains(&g), "monotone data, monotone map: {g} after {last}");
            last = g;
        }
        assert_eq!(ohc_gain_at(&[], 0.01), 1.0);
    }
}
