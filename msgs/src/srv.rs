//! Services: `corti_msgs/srv/PlayStimulus` and `std_srvs/srv/Trigger`.

use serde::{Deserialize, Serialize};

use crate::msg::StimulusSpec;

/// Request of `corti_msgs/srv/PlayStimulus`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PlayStimulusRequest {
    /// What to play.
    pub stimulus: StimulusSpec,
}

/// Response of `corti_msgs/srv/PlayStimulus`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PlayStimulusResponse {
    /// Whether the stimulus was accepted.
    pub accepted: bool,
    /// Why not (field and bound), or what will play.
    pub message: String,
    /// The new stream, 0 if rejected.
    pub stream_id: u32,
}

/// Request of `std_srvs/srv/Trigger`. ROS 2 gives empty structures one `uint8` member.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TriggerRequest {
    /// Always 0.
    pub structure_needs_at_least_one_member: u8,
}

/// Response of `std_srvs/srv/Trigger`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TriggerResponse {
    /// Whether it worked.
    pub success: bool,
    /// What happened.
    pub message: String,
}
