//! Mutation fuzzing of what arrives from the network or a bag (`corti_testkit::fuzz`): the CDR
//! decoder of every message type, and the dynamic decoder with the schemas it is given and
//! with mutated schemas. Each must return, error or not, and never panic.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use corti_testkit::fuzz;
use corti_wire::cdr;
use corti_wire::diagnostics::{AudioData, AudioDataStamped, AudioInfo, DiagnosticArray, DiagnosticStatus, KeyValue};
use corti_wire::dynamic::Schema;
use corti_wire::example::Example;
use corti_wire::msg::{
    CharacteristicPlace, CochleaGeometry, CochleaProfile, CochleaStatus, NeuralDrive, NeuralSpikes, StapesMotion,
    StimulusSpec, StimulusStream,
};
use corti_wire::names::{ros2msg_definition, RosType};
use corti_wire::srv::{PlayStimulusRequest, PlayStimulusResponse};

/// Mutations of `T`'s example through `T`'s decoder.
fn typed<T: serde::Serialize + serde::de::DeserializeOwned>(name: &str, value: T) {
    let seeds = vec![cdr::encode(&value).unwrap()];
    fuzz::run(name, &seeds, fuzz::cases(3000), |b| {
        let _ = cdr::decode::<T>(b);
    });
}

#[test]
fn the_cdr_decoders_never_panic() {
    typed("cdr StapesMotion", StapesMotion::example());
    typed("cdr StimulusSpec", StimulusSpec::example());
    typed("cdr StimulusStream", StimulusStream::example());
    typed("cdr CochleaGeometry", CochleaGeometry::example());
    typed("cdr CochleaProfile", CochleaProfile::example());
    typed("cdr CochleaStatus", CochleaStatus::example());
    typed("cdr CharacteristicPlace", CharacteristicPlace::example());
    typed("cdr NeuralDrive", NeuralDrive::example());
    typed("cdr NeuralSpikes", NeuralSpikes::example());
    typed("cdr PlayStimulusRequest", PlayStimulusRequest::example());
    typed("cdr PlayStimulusResponse", PlayStimulusResponse::example());
    typed(
        "cdr AudioDataStamped",
        AudioDataStamped { audio: AudioData { data: vec![1, 2, 3, 4, 5, 6] }, ..Default::default() },
    );
    typed(
        "cdr AudioInfo",
        AudioInfo { channels: 2, sample_rate: 16_000, sample_format: "S16LE".into(), ..Default::default() },
    );
    typed(
        "cdr DiagnosticArray",
        DiagnosticArray {
            status: vec![DiagnosticStatus {
                name: "cochlea".into(),
                values: vec![KeyValue { key: "gaps".into(), value: "0".into() }],
                ..Default::default()
            }],
            ..Default::default()
        },
    );
}

/// The dynamic decoder with the schema a bag would carry for `T`, on mutated payloads; and
/// mutated schemas on the true payload.
fn dynamic<T: Example + serde::Serialize + RosType>(name: &str) {
    let schema_text = ros2msg_definition::<T>().unwrap();
    let root = format!("{}/msg/{}", T::PACKAGE, T::NAME);
    let payload = cdr::encode(&T::example()).unwrap();
    let schema = Schema::parse(&root, &schema_text).unwrap();
    schema.decode(&payload).unwrap();
    fuzz::run(&format!("dynamic {name}"), std::slice::from_ref(&payload), fuzz::cases(3000), |b| {
        let _ = schema.decode(b);
    });
    fuzz::run(&format!("schema {name}"), &[schema_text.into_bytes()], fuzz::cases(1500), |b| {
        let text = String::from_utf8_lossy(b);
        if let Ok(s) = Schema::parse(&root, &text) {
            let _ = s.decode(&payload);
        }
    });
}

#[test]
fn the_dynamic_decoder_never_panics() {
    dynamic::<StapesMotion>("StapesMotion");
    dynamic::<StimulusStream>("StimulusStream");
    dynamic::<CochleaProfile>("CochleaProfile");
    dynamic::<NeuralDrive>("NeuralDrive");
    dynamic::<NeuralSpikes>("NeuralSpikes");
}
