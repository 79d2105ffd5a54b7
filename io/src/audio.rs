//! Sound files in: WAV (PCM 8, 16, 24, 32 bit and float 32, any channel count) read with
//! `hound` into one channel of pressure (Pa) for [`corti_model::sound`].
//!
//! Scale: integer samples are read as a fraction of full scale, and full scale is 1 Pa
//! (94 dB SPL peak); float samples are pascals. `gain_db` in the playback sets any other
//! calibration.

use std::io::{Read, Seek};
use std::path::{Path, PathBuf};

use corti_model::check::OutOfRange;
use corti_model::sound::{Sound, SoundError};

/// Why a sound file cannot be played.
#[derive(Debug, thiserror::Error)]
pub enum AudioError {
    /// Not a regular file (a FIFO, a device, a folder), or it cannot be opened.
    #[error(transparent)]
    File(#[from] crate::file::FileError),
    /// The file cannot be opened.
    #[error("cannot open {path}: {why}")]
    Open {
        /// The file.
        path: PathBuf,
        /// The reason.
        why: std::io::Error,
    },
    /// Another format than WAV.
    #[error("{path} is {format}, which is not supported: only WAV (PCM 8–32 bit or float 32) is read; convert it first, e.g. `ffmpeg -i {path} out.wav`")]
    NotWav {
        /// The file.
        path: PathBuf,
        /// What it looks like.
        format: &'static str,
    },
    /// A malformed or unsupported WAV file.
    #[error("{path} is not a readable WAV file: {why}")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// hound's words.
        why: String,
    },
    /// The data ends before the header says.
    #[error("{path} is truncated: the header promises {promised} frames, the data ends after {found}")]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Frames in the header.
        promised: u64,
        /// Frames read.
        found: u64,
    },
    /// A channel the file does not have.
    #[error("audio_channel = {channel} is out of range: {path} has {channels} channel(s), so it must be 0..={last}")]
    Channel {
        /// The file.
        path: PathBuf,
        /// Asked for.
        channel: usize,
        /// In the file.
        channels: u16,
        /// Highest index.
        last: u16,
    },
    /// The samples or the rate are unusable for the model.
    #[error("{path}: {why}")]
    Sound {
        /// The file.
        path: PathBuf,
        /// The reason.
        why: SoundError,
    },
}

/// What the first bytes of a file say it is, when it is a known non-WAV audio format.
fn sniff(head: &[u8]) -> Option<&'static str> {
    match head {
        [b'I', b'D', b'3', ..] => Some("an MP3 file (ID3 tag)"),
        [0xFF, b, ..] if b & 0xE0 == 0xE0 => Some("an MP3/AAC stream"),
        [b'f', b'L', b'a', b'C', ..] => Some("a FLAC file"),
        [b'O', b'g', b'g', b'S', ..] => Some("an Ogg (Vorbis/Opus) file"),
        [_, _, _, _, b'f', b't', b'y', b'p', ..] => Some("an MP4/M4A file"),
        [b'F', b'O', b'R', b'M', ..] => Some("an AIFF file"),
        _ => None,
    }
}

/// Opens the WAV file at `path` with hound, after refusing other formats by name.
fn open_wav(path: &Path) -> Result<hound::WavReader<std::io::BufReader<std::fs::File>>, AudioError> {
    let open = |e| AudioError::Open { path: path.to_path_buf(), why: e };
    let mut head = [0u8; 12];
    let (mut f, _) = crate::file::open_regular(path)?;
    let got = f.read(&mut head).map_err(open)?;
    if let Some(format) = sniff(&head[..got]) {
        return Err(AudioError::NotWav { path: path.to_path_buf(), format });
    }
    f.rewind().map_err(open)?;
    hound::WavReader::new(std::io::BufReader::new(f))
        .map_err(|e| AudioError::Malformed { path: path.to_path_buf(), why: e.to_string() })
}

/// The duration of the WAV file at `path`, s, from its header (nothing is decoded).
pub fn wav_duration_s(path: &Path) -> Result<f64, AudioError> {
    let r = open_wav(path)?;
    Ok(f64::from(r.duration()) / f64::from(r.spec().sample_rate.max(1)))
}

/// Reads channel `channel` of the WAV file at `path`, from `start_offset_s` for `duration_s`
/// (0: to the end), as pressure in Pa. Only that part is decoded.
pub fn read_wav(path: &Path, channel: usize, start_offset_s: f64, duration_s: f64) -> Result<Sound, AudioError> {
    let mut reader = open_wav(path)?;
    let spec = reader.spec();
    let channels = spec.channels.max(1);
    if channel >= channels as usize {
        return Err(AudioError::Channel { path: path.to_path_buf(), channel, channels, last: channels - 1 });
    }
    let rate = spec.sample_rate;
    let frames = u64::from(reader.duration());
    let sound_err = |why| AudioError::Sound { path: path.to_path_buf(), why };
    // The rate first: every length below is measured in it (a rate of 0 made them infinite).
    Sound::new(rate, Vec::new()).map_err(sound_err)?;
    if !(start_offset_s.is_finite() && start_offset_s >= 0.0) {
        return Err(sound_err(OutOfRange::new("start_offset", start_offset_s, ">= 0 s").into()));
    }
    let first = (start_offset_s * f64::from(rate)).round() as u64;
    if first >= frames {
        return Err(sound_err(SoundError::Empty { start_offset_s, length_s: frames as f64 / f64::from(rate.max(1)) }));
    }
    let wanted = if duration_s > 0.0 { (duration_s * f64::from(rate)).ceil() as u64 } else { u64::MAX };
    let take = wanted.min(frames - first);
    let limit = corti_model::sound::MAX_CLIP_S * f64::from(rate);
    if take as f64 > limit {
        let bound = format!("at most {} s of a file at a time", corti_model::sound::MAX_CLIP_S);
        return Err(sound_err(OutOfRange::new("duration", take as f64 / f64::from(rate), bound).into()));
    }
    // `first` fits in u32: it is below `frames`, which came from a u32.
    reader.seek(first as u32).map_err(|e| AudioError::Malformed { path: path.to_path_buf(), why: e.to_string() })?;
    let mut out = Vec::with_capacity(take as usize);
    let values = (take as usize) * channels as usize;
    let truncated = |read: usize| AudioError::Truncated {
        path: path.to_path_buf(),
        promised: frames,
        found: first + (read / channels as usize) as u64,
    };
    let mut keep = |i: usize, v: f32| {
        if i % channels as usize == channel {
            out.push(v);
        }
    };
    match (spec.sample_format, spec.bits_per_sample) {
        (hound::SampleFormat::Float, 32) => {
            for (i, s) in reader.samples::<f32>().take(values).enumerate() {
                keep(i, s.map_err(|_| truncated(i))?);
            }
        }
        (hound::SampleFormat::Int, bits @ 8..=32) => {
            let full_scale = 2f32.powi(i32::from(bits) - 1);
            for (i, s) in reader.samples::<i32>().take(values).enumerate() {
                keep(i, s.map_err(|_| truncated(i))? as f32 / full_scale);
            }
        }
        (format, bits) => {
            return Err(AudioError::Malformed {
                path: path.to_path_buf(),
                why: format!("{bits}-bit {format:?} samples are not supported"),
            })
        }
    }
    if (out.len() as u64) < take {
        return Err(AudioError::Truncated {
            path: path.to_path_buf(),
            promised: frames,
            found: first + out.len() as u64,
        });
    }
    Sound::new(rate, out).map_err(sound_err)
}

/// A raw PCM sample format, as ROS audio messages name it (`audio_common_msgs` AudioInfo
/// `sample_format`): little-endian, interleaved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
pub enum PcmFormat {
    /// 16-bit signed integers, full scale 1 Pa.
    #[default]
    #[serde(rename = "S16LE", alias = "s16le")]
    S16le,
    /// 32-bit signed integers, full scale 1 Pa.
    #[serde(rename = "S32LE", alias = "s32le")]
    S32le,
    /// 32-bit floats, in Pa.
    #[serde(rename = "F32LE", alias = "f32le")]
    F32le,
}

impl PcmFormat {
    /// The format named `name` (any case), or `None` for another format.
    pub fn parse(name: &str) -> Option<Self> {
        match name.to_ascii_uppercase().as_str() {
            "S16LE" => Some(Self::S16le),
            "S32LE" => Some(Self::S32le),
            "F32LE" => Some(Self::F32le),
            _ => None,
        }
    }

    /// `S16LE`, `S32LE` or `F32LE`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::S16le => "S16LE",
            Self::S32le => "S32LE",
            Self::F32le => "F32LE",
        }
    }

    /// Bytes per sample.
    pub fn width(self) -> usize {
        match self {
            Self::S16le => 2,
            Self::S32le | Self::F32le => 4,
        }
    }

    /// One sample (`width` bytes) as pressure, Pa: integers as fractions of full scale = 1 Pa,
    /// floats as they are.
    fn decode(self, s: &[u8]) -> f32 {
        match self {
            Self::S16le => f32::from(i16::from_le_bytes([s[0], s[1]])) / 32768.0,
            Self::S32le => (f64::from(i32::from_le_bytes([s[0], s[1], s[2], s[3]])) / 2_147_483_648.0) as f32,
            Self::F32le => f32::from_le_bytes([s[0], s[1], s[2], s[3]]),
        }
    }
}

impl std::fmt::Display for PcmFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Channel `channel` of interleaved raw PCM `data` (`channels` per frame) as pressure, Pa
/// (see [`PcmFormat::decode`]), appended to `out`. Trailing bytes of an incomplete frame are
/// ignored.
pub fn push_pcm(data: &[u8], format: PcmFormat, channels: usize, channel: usize, out: &mut Vec<f32>) {
    let width = format.width();
    let frame = width * channels.max(1);
    for f in data.chunks_exact(frame) {
        let Some(s) = f.get(channel * width..channel * width + width) else { return };
        out.push(format.decode(s));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each format by name (any case), its width, and full scale: -1 Pa at the most negative
    /// integer, floats as they are; the chosen channel of interleaved frames only.
    #[test]
    fn pcm_formats_decode_their_full_scale() {
        assert_eq!(PcmFormat::parse("s16le"), Some(PcmFormat::S16le));
        assert_eq!(PcmFormat::parse("F32LE"), Some(PcmFormat::F32le));
        assert_eq!(PcmFormat::parse("U8"), None);
        assert_eq!((PcmFormat::S16le.width(), PcmFormat::S32le.width(), PcmFormat::F32le.width()), (2, 4, 4));
        let mut out = Vec::new();
        let stereo: Vec<u8> = [i16::MIN, 7, i16::MAX / 2, 9].iter().flat_map(|v| v.to_le_bytes()).collect();
        push_pcm(&stereo, PcmFormat::S16le, 2, 0, &mut out);
        assert_eq!(out, vec![-1.0, (f32::from(i16::MAX / 2)) / 32768.0]);
        out.clear();
        push_pcm(&i32::MIN.to_le_bytes(), PcmFormat::S32le, 1, 0, &mut out);
        push_pcm(&0.25f32.to_le_bytes(), PcmFormat::F32le, 1, 0, &mut out);
        assert_eq!(out, vec![-1.0, 0.25]);
    }
}
