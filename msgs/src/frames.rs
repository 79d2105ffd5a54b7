//! The header of a full-rate frame on iceoryx2 shared memory (`corti/<ns>/frames`): which
//! stream, which steps and what shape the `[f32]` payload has. It travels as the iceoryx2 user
//! header `[u64; FrameHeader::WORDS]` in the order of the fields below.
//!
//! ```text
//! payload = for each step s: rl_displacement[0..segments] (m), rl_velocity[0..segments] (m/s)
//! ```

/// Outputs per step in a frame: RL displacement (m), then RL velocity (m/s).
pub const OUTPUTS: usize = 2;

/// The typed user header of one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FrameHeader {
    /// Frame counter of the publisher, from 0; a gap means frames were lost.
    pub sequence: u64,
    /// The stimulus stream the steps belong to.
    pub stream_id: u64,
    /// Step index (within the stream) of the frame's first step.
    pub first_step: u64,
    /// Segments per output.
    pub segments: u64,
    /// Steps in the frame.
    pub steps: u64,
    /// The model's time step, ns.
    pub dt_ns: u64,
}

/// A header that does not describe its payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// The payload length is not `steps × OUTPUTS × segments`.
    #[error("frame {sequence}: payload of {found} values, header says {steps} steps × {OUTPUTS} outputs × {segments} segments")]
    Length {
        /// The frame's sequence number.
        sequence: u64,
        /// Values in the payload.
        found: usize,
        /// Steps in the header.
        steps: u64,
        /// Segments in the header.
        segments: u64,
    },
}

impl FrameHeader {
    /// Words of the header on the wire.
    pub const WORDS: usize = 6;

    /// The header as it travels: `[sequence, stream_id, first_step, segments, steps, dt_ns]`.
    pub fn to_words(&self) -> [u64; Self::WORDS] {
        [self.sequence, self.stream_id, self.first_step, self.segments, self.steps, self.dt_ns]
    }

    /// The header from its words.
    pub fn from_words(w: [u64; Self::WORDS]) -> Self {
        let [sequence, stream_id, first_step, segments, steps, dt_ns] = w;
        Self { sequence, stream_id, first_step, segments, steps, dt_ns }
    }

    /// `steps × OUTPUTS × segments`, the payload length this header describes (`None` if it
    /// overflows).
    pub fn payload_len(&self) -> Option<usize> {
        let n = self.steps.checked_mul(OUTPUTS as u64)?.checked_mul(self.segments)?;
        usize::try_from(n).ok()
    }

    /// Checks that a payload of `len` values is what the header describes.
    pub fn check(&self, len: usize) -> Result<(), FrameError> {
        if self.payload_len() == Some(len) {
            Ok(())
        } else {
            Err(FrameError::Length { sequence: self.sequence, found: len, steps: self.steps, segments: self.segments })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn words_keep_the_field_order() {
        let h = FrameHeader { sequence: 1, stream_id: 2, first_step: 3, segments: 4, steps: 5, dt_ns: 6 };
        assert_eq!(h.to_words(), [1, 2, 3, 4, 5, 6]);
        assert_eq!(FrameHeader::from_words(h.to_words()), h);
    }

    #[test]
    fn a_payload_that_does_not_match_is_named() {
        let h = FrameHeader { sequence: 9, segments: 700, steps: 100, ..Default::default() };
        assert_eq!(h.payload_len(), Some(140_000));
        assert!(h.check(140_000).is_ok());
        let e = h.check(139_999).unwrap_err();
        assert!(e.to_string().contains("frame 9") && e.to_string().contains("139999"), "{e}");
        let huge = FrameHeader { segments: u64::MAX, steps: 2, ..Default::default() };
        assert_eq!(huge.payload_len(), None);
        assert!(huge.check(0).is_err());
    }
}
