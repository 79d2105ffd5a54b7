//! The ear's composition: ear-canal pressure → middle ear → cochlea → neural drive.
//!
//! Each stage is split as in CARFAC: **params** (what a user sets and a file holds),
//! **coeffs** (what is derived from them once: gains, matrices, decay factors) and **state**
//! (what a step changes). [`Ear`] owns one of each stage and steps them in order, a block of
//! samples at a time, without allocating once its buffers are sized.
//!
//! | stage | params | coeffs | state |
//! |---|---|---|---|
//! | middle ear | [`MiddleEarParams`] | [`MiddleEarCoeffs`] | none (the flat middle ear has no memory) |
//! | cochlea | [`CochleaConfig`] ([`ActiveParams`](crate::active::ActiveParams)) | segments, per-segment systems and the pressure matrix inside [`Cochlea`] | [`active::State`](crate::active::State) |
//! | neural | [`NeuralParams`] | the derived constants inside [`NeuralDrive`] | IHC potential and adaptation per channel |
//!
//! The middle ear is flat today: stapes velocity `v_st = G p_ec` with `G = 1e-4 (m/s)/Pa`
//! ([`STAPES_VELOCITY_PER_PA`]), the map the stimuli and recorded sounds use to turn a level
//! or a pressure into stapes motion. The middle ear's *load* on the stapes as the cochlea sees
//! it is the cochlea's stapes boundary: the resistive load (`Stapes::MiddleEar`, a resistance
//! and a mass, the default) or the reciprocal two-port with a sealed ear canal
//! (`Stapes::TwoPort`), whose states are stepped with the fluid because the base pressure at
//! the new time enters them; its ear-canal pressure (the stimulus and the emission) comes out
//! per step in [`Frames::ear_canal_pressure`](crate::active::Frames::ear_canal_pressure).

use crate::active::{Cochlea, CochleaConfig, Frames, ModelError, Sample, StapesInput, StepError};
use crate::check::{check, OutOfRange};
use crate::neural::{NeuralDrive, NeuralError, NeuralParams};
use crate::stimulus::STAPES_VELOCITY_PER_PA;

/// How ear-canal pressure becomes stapes motion.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum MiddleEarParams {
    /// Stapes velocity proportional to ear-canal pressure at every frequency.
    Flat {
        /// `G`, stapes velocity per ear-canal pressure, (m/s)/Pa (default 1e-4).
        velocity_per_pa: f64,
    },
}

impl Default for MiddleEarParams {
    fn default() -> Self {
        Self::Flat { velocity_per_pa: STAPES_VELOCITY_PER_PA }
    }
}

impl MiddleEarParams {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), OutOfRange> {
        match *self {
            Self::Flat { velocity_per_pa } => check(
                "middle_ear.velocity_per_pa",
                velocity_per_pa,
                velocity_per_pa > 0.0 && velocity_per_pa <= 1.0,
                "> 0 and <= 1 (m/s)/Pa",
            ),
        }
    }

    /// The coefficients of a checked parameter set.
    pub fn coeffs(&self) -> Result<MiddleEarCoeffs, OutOfRange> {
        self.validate()?;
        Ok(match *self {
            Self::Flat { velocity_per_pa } => MiddleEarCoeffs::Flat { velocity_per_pa },
        })
    }
}

/// What the middle ear computes with, derived once from [`MiddleEarParams`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MiddleEarCoeffs {
    /// `v_st = G p_ec`.
    Flat {
        /// `G`, (m/s)/Pa.
        velocity_per_pa: f64,
    },
}

/// The middle ear: its coefficients (and, for a model with dynamics, its state).
#[derive(Debug, Clone, PartialEq)]
pub struct MiddleEar {
    coeffs: MiddleEarCoeffs,
}

impl MiddleEar {
    /// The middle ear of `params`.
    pub fn new(params: &MiddleEarParams) -> Result<Self, OutOfRange> {
        Ok(Self { coeffs: params.coeffs()? })
    }

    /// Stapes velocity (m/s) for each sample of ear-canal pressure (Pa); `velocity_m_per_s`
    /// must be as long as `pressure_pa`.
    pub fn process(&mut self, pressure_pa: &[f64], velocity_m_per_s: &mut [f64]) {
        match self.coeffs {
            MiddleEarCoeffs::Flat { velocity_per_pa } => {
                for (v, &p) in velocity_m_per_s.iter_mut().zip(pressure_pa) {
                    *v = velocity_per_pa * p;
                }
            }
        }
    }

    /// Back to rest (the flat middle ear has no state).
    pub fn reset(&mut self) {}
}

/// Everything an [`Ear`] is built from.
#[derive(Debug, Clone, PartialEq)]
pub struct EarParams {
    /// Ear-canal pressure → stapes motion.
    pub middle_ear: MiddleEarParams,
    /// The active cochlea (its `input` is set to stapes velocity: the middle ear's output).
    pub cochlea: CochleaConfig,
    /// The inner hair cell and synapse of each neural channel.
    pub neural: NeuralParams,
    /// Neural channels, evenly spaced in place (so log-spaced in CF); 1 to the segment count.
    pub neural_channels: usize,
}

impl Default for EarParams {
    fn default() -> Self {
        Self {
            middle_ear: MiddleEarParams::default(),
            cochlea: CochleaConfig::default(),
            neural: NeuralParams::default(),
            neural_channels: 100,
        }
    }
}

/// Why an ear could not be built or stepped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EarError {
    /// A middle-ear parameter, or the channel count.
    #[error("parameter {0}")]
    Param(#[from] OutOfRange),
    /// The cochlea's parameters.
    #[error(transparent)]
    Cochlea(#[from] ModelError),
    /// The neural stage's parameters.
    #[error(transparent)]
    Neural(#[from] NeuralError),
    /// A step of the cochlea failed (bad input, a too small frame buffer, divergence).
    #[error(transparent)]
    Step(#[from] StepError),
    /// The rate buffer cannot hold the block. Nothing was stepped.
    #[error("rates holds {len} values; the block needs {needed} ({steps} steps × {channels} channels)")]
    RatesTooSmall {
        /// Values the buffer holds.
        len: usize,
        /// Values the block needs.
        needed: usize,
        /// Steps of the block.
        steps: usize,
        /// Neural channels.
        channels: usize,
    },
}

/// The auditory periphery, from ear-canal pressure to neural drive.
#[derive(Debug)]
pub struct Ear {
    middle_ear: MiddleEar,
    cochlea: Cochlea,
    neural: NeuralDrive,
    /// Stapes velocity of the block, m/s.
    velocity: Vec<f64>,
    /// RL velocity of one frame as f64, m/s.
    rl_velocity: Vec<f64>,
}

impl Ear {
    /// Builds every stage (checking every parameter).
    pub fn new(params: EarParams) -> Result<Self, EarError> {
        let middle_ear = MiddleEar::new(&params.middle_ear)?;
        let mut config = params.cochlea;
        config.input = StapesInput::Velocity;
        let cochlea = Cochlea::new(config)?;
        let n = cochlea.segments();
        if !(1..=n).contains(&params.neural_channels) {
            return Err(EarError::Param(OutOfRange::new(
                "neural_channels",
                params.neural_channels as f64,
                format!("an integer in 1..={n} (the segment count)"),
            )));
        }
        let channels = NeuralDrive::evenly_spaced(n, params.neural_channels);
        let neural = NeuralDrive::new(params.neural, channels, cochlea.dt_s())?;
        Ok(Self { middle_ear, cochlea, neural, velocity: Vec::new(), rl_velocity: vec![0.0; n] })
    }

    /// The cochlea (its segment table, time step and state).
    pub fn cochlea(&self) -> &Cochlea {
        &self.cochlea
    }

    /// The segments of the neural channels, base first.
    pub fn channels(&self) -> &[usize] {
        self.neural.channels()
    }

    /// Steps the ear once per sample of ear-canal pressure (Pa, one per `dt_s`): the middle
    /// ear, the cochlea (frame `j` of `frames` is the state after sample `j`) and the neural
    /// drive (row `j` of `rates_per_s`, one value per channel, spikes/s). Allocates only when
    /// a block is longer than every block before. On an error nothing is stepped, except
    /// that a diverging cochlea resets itself.
    pub fn step_block<T: Sample + Into<f64>>(
        &mut self,
        pressure_pa: &[f64],
        frames: &mut Frames<T>,
        rates_per_s: &mut [f64],
    ) -> Result<(), EarError> {
        let (steps, channels) = (pressure_pa.len(), self.neural.channels().len());
        if rates_per_s.len() < steps * channels {
            return Err(EarError::RatesTooSmall { len: rates_per_s.len(), needed: steps * channels, steps, channels });
        }
        if self.velocity.len() < steps {
            self.velocity.resize(steps, 0.0);
        }
        let velocity = &mut self.velocity[..steps];
        self.middle_ear.process(pressure_pa, velocity);
        self.cochlea.step_block(velocity, frames)?;
        for (j, row) in rates_per_s.chunks_exact_mut(channels).take(steps).enumerate() {
            for (u, &v) in self.rl_velocity.iter_mut().zip(frames.rl_velocity(j)) {
                *u = v.into();
            }
            row.copy_from_slice(self.neural.step(&self.rl_velocity));
        }
        Ok(())
    }

    /// Every stage back to rest.
    pub fn reset(&mut self) {
        self.middle_ear.reset();
        self.cochlea.reset();
        self.neural.reset();
    }
}
