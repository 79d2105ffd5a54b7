//! Tests of the finite-element box model against independent truths: the analytic 2-D
//! dispersion relation, Greenwood's map, mesh convergence, a dense solve, conservation of fluid
//! volume at the round window and the helicotrema, and bad input; and in the time domain
//! (`transient`).

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod fe {
    pub mod common;
    mod convergence;
    mod dispersion;
    mod errors;
    mod fields;
    mod place;
    mod reduce;
    mod transient;
}
