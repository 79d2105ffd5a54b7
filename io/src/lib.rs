//! # corti_io
//!
//! The file formats at Corti's edge, as plain functions with typed errors that name the file:
//!
//! - [`audio`]: WAV files (PCM 8–32 bit, float 32) in, as pressure for [`corti_model::sound`],
//!   and raw PCM sample formats.
//! - [`bag`]: rosbag2 bags (MCAP, sqlite3) in: audio and stapes-motion topics as pressure.
//! - [`fe_params`]: the FE-derived parameter sets that `corti fe --export` writes.
//! - [`file`]: regular files only, read whole only up to a size cap (every file named from
//!   outside goes through it).
//! - [`source`]: one loader of recorded sound (WAV or bag) into a playback.
//!
//! No ROS, no async: the command line, the stimulus node and the launcher all load sound
//! through [`source::SoundSource`].

pub mod audio;
pub mod bag;
pub mod fe_params;
pub mod file;
pub mod source;
