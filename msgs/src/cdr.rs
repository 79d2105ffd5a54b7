//! The CDR payload of a message: a 4-byte encapsulation header, then the CDR body.
//!
//! rosbag2 stores exactly this, and DDS sends it as the serialized payload. The header is
//! `00 01 00 00` for little-endian CDR (what this module writes) and `00 00 00 00` for
//! big-endian; both are read.

use serde::de::DeserializeOwned;
use serde::Serialize;

/// Encapsulation header of little-endian plain CDR.
pub const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// Encapsulation header of big-endian plain CDR.
pub const CDR_BE: [u8; 4] = [0x00, 0x00, 0x00, 0x00];

/// Why a payload could not be encoded or decoded.
#[derive(Debug, thiserror::Error)]
pub enum CdrError {
    /// Shorter than the encapsulation header.
    #[error("CDR payload of {0} bytes is shorter than its 4-byte header")]
    Truncated(usize),
    /// An encapsulation this crate does not read (XCDR2, parameter lists, ...).
    #[error("unsupported CDR encapsulation {0:02x?} (only plain CDR, little or big endian)")]
    Encapsulation([u8; 4]),
    /// The body does not match the type.
    #[error("CDR body: {0}")]
    Body(String),
}

/// Encodes `value` as a little-endian CDR payload (header and body).
pub fn encode<T: Serialize>(value: &T) -> Result<Vec<u8>, CdrError> {
    let body = cdr_encoding::to_vec::<T, byteorder::LittleEndian>(value).map_err(|e| CdrError::Body(e.to_string()))?;
    let mut out = Vec::with_capacity(4 + body.len());
    out.extend_from_slice(&CDR_LE);
    out.extend_from_slice(&body);
    Ok(out)
}

/// Decodes a CDR payload (header and body) into `T`.
pub fn decode<T: DeserializeOwned>(payload: &[u8]) -> Result<T, CdrError> {
    let Some((head, body)) = payload.split_first_chunk::<4>() else { return Err(CdrError::Truncated(payload.len())) };
    let result = match *head {
        CDR_LE => cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(body),
        CDR_BE => cdr_encoding::from_bytes::<T, byteorder::BigEndian>(body),
        other => return Err(CdrError::Encapsulation(other)),
    };
    result.map(|(v, _)| v).map_err(|e| CdrError::Body(e.to_string()))
}
