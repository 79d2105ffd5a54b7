//! One loader for recorded sound: a WAV file or the audio topic of a rosbag2 bag, read as
//! pressure (Pa) and made into a [`Playback`] at the model's rate. The `corti` command, the
//! stimulus node and the launcher all load sound through [`SoundSource`].
//!
//! A WAV file is decoded only from `start_offset_s` for `duration_s` (the reader seeks); a
//! bag's topic is read whole and cut by the playback.

use std::path::{Path, PathBuf};

use corti_model::sound::{Playback, PlaybackSpec, Sound, SoundError};

use crate::audio::{self, AudioError};
use crate::bag::{self, BagError};

/// Why a sound could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// The WAV file.
    #[error(transparent)]
    Wav(#[from] AudioError),
    /// The bag.
    #[error(transparent)]
    Bag(#[from] BagError),
    /// The sound read, but its playback settings do not fit it.
    #[error("{}: {source}", path.display())]
    Playback {
        /// The file or bag.
        path: PathBuf,
        /// What is wrong.
        source: SoundError,
    },
}

/// A recorded sound on disk.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SoundSource {
    /// A WAV file.
    Wav(PathBuf),
    /// A rosbag2 bag (folder or file) and its topic (`None` or empty: the first audio topic).
    Bag {
        /// The bag.
        path: PathBuf,
        /// The topic.
        topic: Option<String>,
    },
}

impl SoundSource {
    /// The file or bag.
    pub fn path(&self) -> &Path {
        match self {
            Self::Wav(p) | Self::Bag { path: p, .. } => p,
        }
    }

    /// The command-line option that names this kind of source (`--wav`, `--bag`).
    pub fn flag(&self) -> &'static str {
        match self {
            Self::Wav(_) => "--wav",
            Self::Bag { .. } => "--bag",
        }
    }

    /// Channel `channel` of the sound, and the playback settings left to apply to it (a WAV
    /// file is already cut at `spec.start_offset_s`).
    pub fn read(&self, channel: usize, spec: &PlaybackSpec) -> Result<(Sound, PlaybackSpec), SourceError> {
        match self {
            Self::Wav(path) => {
                let sound = audio::read_wav(path, channel, spec.start_offset_s, spec.duration_s)?;
                Ok((sound, PlaybackSpec { start_offset_s: 0.0, ..*spec }))
            }
            Self::Bag { path, topic } => Ok((bag::read_sound(path, topic.as_deref(), channel)?, *spec)),
        }
    }

    /// The playback of channel `channel` at `model_rate_hz` with `spec` (cut, gain, loop,
    /// ramps).
    pub fn playback(&self, channel: usize, model_rate_hz: f64, spec: &PlaybackSpec) -> Result<Playback, SourceError> {
        let (sound, rest) = self.read(channel, spec)?;
        Playback::new(&sound, model_rate_hz, &rest)
            .map_err(|source| SourceError::Playback { path: self.path().to_path_buf(), source })
    }

    /// The length of the whole sound, s (a WAV file's header; a bag's topic is read).
    pub fn duration_s(&self) -> Result<f64, SourceError> {
        match self {
            Self::Wav(path) => Ok(audio::wav_duration_s(path)?),
            Self::Bag { path, topic } => Ok(bag::read_sound(path, topic.as_deref(), 0)?.duration_s()),
        }
    }
}
