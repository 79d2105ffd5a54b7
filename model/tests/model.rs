//! Tests of the active cochlea against independent truths: Greenwood's map, the published
//! behaviour of the Liu & Neely model (the reference figures of the project's model spec), the
//! model's own frequency-domain solution and eigenvalues, and bad input.

// Test helpers outside #[test] functions may panic on failure too.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod model {
    mod cochleagram;
    pub mod common;
    mod config;
    mod determinism;
    mod distortion;
    mod ear;
    mod errors;
    mod frequency_domain;
    mod hearing_loss;
    mod integrators;
    mod level;
    mod middle_ear;
    mod neural;
    mod oae;
    mod place;
    mod precision;
    mod self_oscillation;
    mod sound;
    mod speech;
    mod stability;
    mod teoae;
    mod threads;
}
