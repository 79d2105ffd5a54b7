//! Quality of service of every topic, as plain data (the transport maps it to DDS).
//!
//! Publishers are reliable, so that every subscriber matches and bags replay reliably;
//! subscriptions to data from outside (live audio) are best effort.

/// Delivery guarantee.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reliability {
    /// Resend until acknowledged.
    Reliable,
    /// Send once.
    BestEffort,
}

/// Whether late joiners get earlier samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Durability {
    /// Only samples published after joining.
    Volatile,
    /// The last `depth` samples too ("latched").
    TransientLocal,
}

/// How many samples are kept.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum History {
    /// The last `n`.
    KeepLast(u32),
    /// All (bounded by resources).
    KeepAll,
}

/// A QoS profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Reliability.
    pub reliability: Reliability,
    /// Durability.
    pub durability: Durability,
    /// History.
    pub history: History,
}

/// The ROS 2 default: reliable, volatile, keep last 10.
pub const ROS_DEFAULT: Qos =
    Qos { reliability: Reliability::Reliable, durability: Durability::Volatile, history: History::KeepLast(10) };
/// `neural_drive` (1 kHz) and the subscribers that must not lose its frames: reliable, keep
/// last 1000 (one second). With the default depth of 10, a reader that stalls for 10 ms
/// loses frames.
pub const DEEP: Qos = Qos { history: History::KeepLast(1000), ..ROS_DEFAULT };
/// `cochleagram` images: reliable, keep last 2 (a slow viewer skips to the newest picture
/// instead of queueing old ones).
pub const IMAGE: Qos = Qos { history: History::KeepLast(2), ..ROS_DEFAULT };
/// `stapes_motion`: reliable, keep last 200 (200 ms of 1 ms blocks).
pub const STAPES_MOTION: Qos = Qos { history: History::KeepLast(200), ..ROS_DEFAULT };
/// Latched topics (`cochlea/geometry`): reliable, transient local, depth 1.
pub const LATCHED: Qos =
    Qos { reliability: Reliability::Reliable, durability: Durability::TransientLocal, history: History::KeepLast(1) };
/// Data from outside (`stimulus/audio_in`): best effort, keep last 50.
pub const FOREIGN_DATA: Qos =
    Qos { reliability: Reliability::BestEffort, durability: Durability::Volatile, history: History::KeepLast(50) };
