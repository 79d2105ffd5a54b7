//! # corti_bench
//!
//! Benchmarks that print figures (never timed unit tests), each behind a `corti bench`
//! subcommand:
//!
//! - [`active`]: `corti bench active`, section-samples per second of the integrators.
//! - [`ears`]: `corti bench active --ears N`, several ears stepped together on few cores.
//! - [`fe`]: `corti bench fe`, the FE box model's factorisation and solves.
//! - [`neural`]: `corti bench neural`, the auditory-nerve stage (100 channels × 3 fibre types).
//! - [`pipeline`]: `corti bench pipeline` and `corti bench frames`, the node suite over DDS and
//!   the iceoryx2 frames.
//! - [`soak`]: `corti bench soak`, running nodes under noise for minutes.
//! - [`cpu_time`]: CPU time of the calling thread, for the figures above.

pub mod active;
pub mod cpu_time;
pub mod ears;
pub mod fe;
pub mod fma;
pub mod neural;
pub mod pipeline;
pub mod soak;
