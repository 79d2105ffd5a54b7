//! Tests of the active cochlea against independent truths: Greenwood's map, the published
//! behaviour of the Liu & Neely model (the reference figures of the project's model spec), the
//! model's own frequency-domain solution and eigenvalues, and bad input.

mod model {
    pub mod common;
    mod determinism;
    mod errors;
    mod frequency_domain;
    mod integrators;
    mod level;
    mod place;
    mod stability;
}
