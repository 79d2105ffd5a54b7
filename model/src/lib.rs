//! # corti_model
//!
//! The numerics of Corti, a simulation of the human auditory periphery: pure functions and
//! plain structs, no ROS, no async, no I/O, no clock.
//!
//! - [`active`]: the active electromechanical cochlea (Liu & Neely 2010) in the time and
//!   frequency domains.
//! - [`greenwood`]: Greenwood's frequency–place map.
//! - [`stimulus`]: tones, two-tone complexes, clicks, chirps and seeded noise as stapes motion,
//!   and the level conversions dB SPL ↔ Pa ↔ stapes velocity.
//! - [`sound`]: recorded sound (Pa) resampled to the model rate, cut, looped, gated, as
//!   stapes velocity.
//! - [`analysis`]: steady-state amplitudes of simulated profiles.
//! - [`cochleagram`]: the envelope of a response over place and time, for any sound.
//! - [`place`]: the peak of a profile along the cochlea and its characteristic frequency.
//! - [`ear`]: the ear's composition, ear-canal pressure → middle ear → cochlea → neural drive.
//! - [`hearing_loss`]: an audiogram's loss split into the OHCs' part (a smooth map of their gain
//!   along the cochlea, fitted to the model's own thresholds) and the IHCs' (the neural drive).
//! - [`oae`]: distortion-product otoacoustic emissions in the ear-canal pressure of the two-port
//!   middle ear, and click-evoked ones ([`oae::teoae`]).
//! - [`check`]: the range errors every parameter type shares.
//!
//! SI units throughout (metres, seconds, pascals, volts); names carry the unit where a number
//! could be misread.

pub mod active;
pub mod analysis;
pub mod check;
pub mod cochleagram;
pub mod ear;
pub mod fe;
pub mod greenwood;
pub mod hearing_loss;
pub mod neural;
pub mod oae;
pub mod place;
pub mod sound;
pub mod stimulus;
