//! The travelling wave in time: a run of the time-domain box model ([`Transient`]) recorded on
//! the BM, and what is read from it — the envelope at a frequency, the steady state, the
//! peak place over time, the arrival at a place.
//!
//! The envelope at angular frequency `ω` over a window is the least-squares fit
//! `W(x, t) ≈ a(x) cos ωt + b(x) sin ωt`, amplitude `√(a² + b²)` (exact for a steady sinusoid
//! on any window, whole periods or not).

use super::transient::{Derivative, Field, Transient, TransientError};

/// A recorded run: the BM displacement at every step and the whole field at chosen times.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    /// Time step, s.
    pub dt_s: f64,
    /// BM node positions, m (`0..=nx`).
    pub bm_x_m: Vec<f64>,
    /// BM displacement, m, row `n` at `t = n dt` (`n = 0` at rest): `[n * nodes + i]`.
    pub bm_displacement_m: Vec<f64>,
    /// The whole field (displacement and pressure) at the snapshot times.
    pub snapshots: Vec<Field>,
    /// Steps taken.
    pub steps: usize,
}

impl Record {
    /// BM nodes per row.
    pub fn nodes(&self) -> usize {
        self.bm_x_m.len()
    }

    /// The BM at step `n`.
    pub fn row(&self, n: usize) -> &[f64] {
        let k = self.nodes();
        &self.bm_displacement_m[n * k..(n + 1) * k]
    }

    /// Envelope at `frequency_hz` over steps `from..to` (least squares, see the module), m.
    pub fn envelope(&self, frequency_hz: f64, from: usize, to: usize) -> Vec<f64> {
        let w = 2.0 * std::f64::consts::PI * frequency_hz;
        let (mut cc, mut ss, mut cs) = (0.0, 0.0, 0.0);
        let k = self.nodes();
        let (mut yc, mut ys) = (vec![0.0; k], vec![0.0; k]);
        for n in from..to {
            let (s, c) = (w * n as f64 * self.dt_s).sin_cos();
            cc += c * c;
            ss += s * s;
            cs += c * s;
            for (i, &y) in self.row(n).iter().enumerate() {
                yc[i] += y * c;
                ys[i] += y * s;
            }
        }
        let det = cc * ss - cs * cs;
        (0..k)
            .map(|i| {
                let a = (yc[i] * ss - ys[i] * cs) / det;
                let b = (ys[i] * cc - yc[i] * cs) / det;
                a.hypot(b)
            })
            .collect()
    }
}

/// Runs `transient` from its current state through the stapes accelerations `acceleration`
/// (m/s², one per step: `acceleration[n]` at `t = (n + 1) h` from now) and records the BM at
/// every step and the field at each of `snapshots_s` (s, from the start of the run; rounded to
/// the nearest step). `stop` is asked after every step with the record so far and may end the
/// run early (a steady state reached).
pub fn run(
    transient: &mut Transient<'_>,
    acceleration: impl IntoIterator<Item = f64>,
    snapshots_s: &[f64],
    mut stop: impl FnMut(&Record) -> bool,
) -> Result<Record, TransientError> {
    let m = transient.model().mesh();
    let nodes = m.nx + 1;
    let dt_s = transient.params().dt_s;
    let mut rec = Record {
        dt_s,
        bm_x_m: m.x_m[..nodes].to_vec(),
        bm_displacement_m: Vec::new(),
        snapshots: Vec::new(),
        steps: 0,
    };
    let mut row = vec![0.0; nodes];
    transient.bm_into(Derivative::Value, &mut row);
    rec.bm_displacement_m.extend_from_slice(&row);
    let snap_steps: Vec<usize> = snapshots_s.iter().map(|&t| (t / dt_s).round().max(0.0) as usize).collect();
    let take_snapshots = |rec: &mut Record, t: &Transient<'_>| {
        let n = rec.steps;
        for _ in snap_steps.iter().filter(|&&s| s == n) {
            rec.snapshots.push(t.field(Derivative::Value));
        }
    };
    take_snapshots(&mut rec, transient);
    for a in acceleration {
        transient.step(a)?;
        rec.steps += 1;
        transient.bm_into(Derivative::Value, &mut row);
        rec.bm_displacement_m.extend_from_slice(&row);
        take_snapshots(&mut rec, transient);
        if stop(&rec) {
            break;
        }
    }
    Ok(rec)
}

/// A stop rule for [`run`]: the envelope at `frequency_hz` over the last `periods` periods
/// differs from the one `periods` before by less than `tolerance` of its peak (checked every
/// `periods` periods, not before `min_s`).
pub fn steady(frequency_hz: f64, periods: f64, tolerance: f64, min_s: f64) -> impl FnMut(&Record) -> bool {
    let mut previous: Option<Vec<f64>> = None;
    let mut next_check = 0usize;
    move |rec: &Record| {
        let span = ((periods / frequency_hz) / rec.dt_s).round().max(2.0) as usize;
        if next_check == 0 {
            next_check = span.max((min_s / rec.dt_s).ceil() as usize);
        }
        if rec.steps < next_check {
            return false;
        }
        next_check = rec.steps + span;
        let now = rec.envelope(frequency_hz, rec.steps + 1 - span, rec.steps + 1);
        let done = previous.as_ref().is_some_and(|p| {
            let peak = now.iter().copied().fold(0.0, f64::max);
            peak > 0.0 && now.iter().zip(p).all(|(a, b)| (a - b).abs() <= tolerance * peak)
        });
        previous = Some(now);
        done
    }
}

/// The place of the envelope's maximum, refined by a parabola, m (`None` for a flat BM).
pub fn peak_place_m(x_m: &[f64], envelope: &[f64]) -> Option<(f64, f64)> {
    crate::place::peak(x_m, envelope).map(|p| (p.place_m, p.value))
}

/// The stimulus of a tone run: a stapes displacement `Us w(t) sin ωt` (m), `w` a raised-cosine
/// onset of `onset_s`, as the stapes accelerations of `steps` steps of `dt_s` (m/s²,
/// `[n]` at `t = (n + 1) dt`). Made by the stimulus module from the velocity
/// `ω Us w(t) cos ωt` (a tone of phase π/2), so the displacement has no mean to ring the apex.
pub fn tone_acceleration(
    frequency_hz: f64,
    us_m: f64,
    onset_s: f64,
    dt_s: f64,
    steps: usize,
) -> Result<Vec<f64>, crate::stimulus::StimulusError> {
    use crate::stimulus::{stapes_velocity_to_db_spl, Gate, Stimulus};
    let v = 2.0 * std::f64::consts::PI * frequency_hz * us_m;
    let duration_s = (steps + 1) as f64 * dt_s;
    let tone = Stimulus::Tone {
        frequency_hz,
        level_db_spl: stapes_velocity_to_db_spl(v),
        phase_rad: std::f64::consts::FRAC_PI_2,
        gate: Gate { duration_s, onset_s: onset_s.min(duration_s), offset_s: 0.0 },
    };
    stimulus_acceleration(&tone, dt_s, steps)
}

/// Any stimulus of the stimulus module as the stapes accelerations of `steps` steps (m/s²,
/// `[n]` at `t = (n + 1) dt`).
pub fn stimulus_acceleration(
    stimulus: &crate::stimulus::Stimulus,
    dt_s: f64,
    steps: usize,
) -> Result<Vec<f64>, crate::stimulus::StimulusError> {
    let mut out = vec![0.0; steps];
    stimulus.render_into(crate::active::StapesInput::Acceleration, dt_s, 1, &mut out)?;
    Ok(out)
}
