//! Configurations are typed serde structs: complete, partial (defaults fill in) and rejected
//! when a key is unknown.

use corti_model::active::{ActiveParams, CochleaConfig, Integrator, Met, StapesInput};

#[test]
fn partial_configurations_take_the_defaults() {
    let c: CochleaConfig = serde_json::from_str(
        r#"{"met": "linear", "integrator": "rk4", "input": "acceleration",
            "params": {"segments": 500, "bm_resistance_pa_s_per_m": {"base": 20, "middle": 32, "apex": 86}}}"#,
    )
    .unwrap();
    assert_eq!(c.met, Met::Linear);
    assert_eq!(c.integrator, Integrator::Rk4);
    assert_eq!(c.input, StapesInput::Acceleration);
    assert_eq!(c.params.segments, 500);
    assert_eq!(c.params.bm_resistance_pa_s_per_m.base, 20.0);
    assert_eq!(c.params.dt_s, ActiveParams::default().dt_s);
    // Round trip.
    let text = serde_json::to_string(&c).unwrap();
    assert_eq!(serde_json::from_str::<CochleaConfig>(&text).unwrap(), c);
}

#[test]
fn unknown_keys_are_rejected_by_name() {
    for (text, key) in [
        (r#"{"params": {"segmnts": 500}}"#, "segmnts"),
        (r#"{"mets": "linear"}"#, "mets"),
        (r#"{"params": {"ohc_mass_kg": {"base": 1, "middle": 1, "apex": 1, "tip": 2}}}"#, "tip"),
    ] {
        let e = serde_json::from_str::<CochleaConfig>(text).unwrap_err().to_string();
        assert!(e.contains(key), "{e}");
    }
    let e = serde_json::from_str::<CochleaConfig>(r#"{"integrator": "euler2"}"#).unwrap_err().to_string();
    assert!(e.contains("euler2"), "{e}");
}
