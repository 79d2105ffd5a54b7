//! Helpers: run a tone through a configured cochlea and read the steady-state profile.

use corti_model::active::{ActiveParams, Cochlea, CochleaConfig, Integrator, Met, StapesInput};
use corti_model::analysis::{tone_response, ToneResponse};
use corti_model::stimulus::Stimulus;

/// The spec's protocol: 25 ms tones with a 2.5 ms raised-cosine onset, amplitude over whole
/// cycles of the last ~5 ms.
pub const DURATION_S: f64 = 0.025;
pub const WINDOW_S: f64 = 0.005;

pub fn config(met: Met, integrator: Integrator) -> CochleaConfig {
    CochleaConfig { met, integrator, input: StapesInput::Acceleration, ..Default::default() }
}

/// Liu & Neely's boundaries (rigid stapes, inviscid fluid): the model the spec's reference
/// figures were measured on.
pub fn liu_neely(mut config: CochleaConfig) -> CochleaConfig {
    config.params =
        ActiveParams { segments: config.params.segments, dt_s: config.params.dt_s, ..ActiveParams::liu_neely_2010() };
    config
}

pub fn run(config: CochleaConfig, frequency_hz: f64, level_db_spl: f64) -> ToneResponse {
    let mut c = Cochlea::new(config).expect("valid configuration");
    tone_response(&mut c, &Stimulus::tone(frequency_hz, level_db_spl, DURATION_S), frequency_hz, DURATION_S, WINDOW_S)
        .expect("tone runs")
}

/// Active (Boltzmann, trapezoidal) response.
pub fn active(frequency_hz: f64, level_db_spl: f64) -> ToneResponse {
    run(config(Met::Boltzmann, Integrator::Trapezoidal), frequency_hz, level_db_spl)
}

pub fn db(ratio: f64) -> f64 {
    20.0 * ratio.log10()
}
