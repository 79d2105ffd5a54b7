//! # corti_nodes
//!
//! The edge of Corti: the `corti` command line (simulation, figures, benchmarks) around the
//! numerics of [`corti_model`]. ROS 2 and iceoryx2 transport will live here too; the model
//! crate stays free of I/O.
//!
//! - [`simulate`]: `corti simulate`, one tone through the active cochlea, or the paper's
//!   Fig. 5.
//! - [`bench`]: `corti bench active`, section-samples per second of the integrators.
//! - [`figures`]: PNG figures with axes, units and legends.

pub mod bench;
pub mod cli;
pub mod cpu_time;
pub mod fe;
pub mod figures;
pub mod simulate;
