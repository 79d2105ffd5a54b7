//! # corti (the command line)
//!
//! The `corti` command: offline runs of the models and their figures, with the nodes
//! ([`corti_ros`]) and the benchmarks ([`corti_bench`]) behind subcommands.
//!
//! - [`cli`]: the arguments of every subcommand.
//! - [`simulate`]: `corti simulate` (a tone, a WAV file or a bag through the active cochlea,
//!   or the paper's Fig. 5) and `corti stability`.
//! - [`levels`]: `corti levels`, the characteristic place against level.
//! - [`neural`]: `corti neural`, the three fibre types of a tone's CF channel against level.
//! - [`dpoae`]: `corti dpoae`, distortion-product otoacoustic emissions.
//! - [`teoae`]: `corti teoae`, click-evoked otoacoustic emissions.
//! - [`fe`]: `corti fe`, the finite-element box model and its export for the active model.
//! - [`fe_time`]: `corti fe --time-domain`, the box model's travelling wave in time (Fig. 4).
//! - [`pictures`]: cochleagrams and neurograms of any run of `corti simulate`.
//! - [`figures`]: PNG figures with axes, units and legends.

pub mod cli;
pub mod dpoae;
pub mod fe;
pub mod fe_time;
pub mod figures;
pub mod levels;
pub mod neural;
pub mod pictures;
pub mod simulate;
pub mod teoae;
