//! The topic table: every topic the suite speaks, with its message type, the QoS its
//! publisher offers, whether it is latched, who publishes it and whether `corti record`
//! records it. The nodes create their publishers and subscriptions from these rows, the
//! recorder records the rows marked `recorded`, and the tests check the README and the
//! interface package against [`ALL`]. Adding a topic is one row here, its message type in
//! `msg.rs` and `corti_msgs/msg/`, and the node that publishes it.

use std::marker::PhantomData;

use crate::diagnostics::{AudioDataStamped, AudioInfo, Clock, DiagnosticArray, Image};
use crate::msg::*;
use crate::names::{self, RosType};
use crate::qos::{self, Durability, History, Qos};

/// Who publishes a topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Publisher {
    /// `corti_stimulus`.
    Stimulus,
    /// `corti_cochlea`.
    Cochlea,
    /// `corti_readout`.
    Readout,
    /// Every node (`/diagnostics`).
    EveryNode,
    /// A driver or clock outside the suite (`stimulus/audio_in`, `/clock` with sim time).
    Outside,
    /// `corti record` only (decimated frames written into the bag, never on DDS).
    Recorder,
}

/// One row of the table, without its type parameter (for listing and tests).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Row {
    /// Name, relative to the node's namespace unless it starts with `/`.
    pub name: &'static str,
    /// The ROS 2 type, e.g. `corti_msgs/msg/StapesMotion`.
    pub ros_type: (&'static str, &'static str),
    /// The QoS the publisher offers and subscribers ask for.
    pub qos: Qos,
    /// Who publishes it.
    pub publisher: Publisher,
    /// `corti record` records it.
    pub recorded: bool,
}

impl Row {
    /// Transient local: late joiners get the last sample.
    pub fn latched(&self) -> bool {
        self.qos.durability == Durability::TransientLocal
    }

    /// `package/msg/Name`.
    pub fn ros_type_name(&self) -> String {
        format!("{}/msg/{}", self.ros_type.0, self.ros_type.1)
    }
}

/// A topic of message type `T`.
#[derive(Debug)]
pub struct Topic<T> {
    /// The row.
    pub row: Row,
    ty: PhantomData<fn() -> T>,
}

impl<T> Clone for Topic<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Topic<T> {}

impl<T: RosType> Topic<T> {
    const fn new(name: &'static str, qos: Qos, publisher: Publisher, recorded: bool) -> Self {
        Self { row: Row { name, ros_type: (T::PACKAGE, T::NAME), qos, publisher, recorded }, ty: PhantomData }
    }

    /// The name (relative unless it starts with `/`).
    pub fn name(&self) -> &'static str {
        self.row.name
    }

    /// The QoS of its publisher and default subscribers.
    pub fn qos(&self) -> Qos {
        self.row.qos
    }

    /// The QoS of a subscriber that must not lose samples while it is busy (the recorder, the
    /// launcher): the topic's own, kept 1000 deep unless latched.
    pub fn deep_qos(&self) -> Qos {
        if self.row.latched() {
            self.row.qos
        } else {
            Qos { history: History::KeepLast(1000), ..self.row.qos }
        }
    }
}

/// `stapes_motion`: 1 ms blocks of stapes velocity, stimulus → cochlea.
pub const STAPES_MOTION: Topic<StapesMotion> =
    Topic::new(names::STAPES_MOTION, qos::STAPES_MOTION, Publisher::Stimulus, false);
/// `stimulus/stream`: the stream and what is playing, latched, at every new stream.
pub const STIMULUS_STREAM: Topic<StimulusStream> =
    Topic::new(names::STIMULUS_STREAM, qos::LATCHED, Publisher::Stimulus, true);
/// `stimulus/audio_in`: live audio from a driver.
pub const AUDIO_IN: Topic<AudioDataStamped> = Topic::new(names::AUDIO_IN, qos::FOREIGN_DATA, Publisher::Outside, false);
/// `stimulus/audio_info`: the format of `stimulus/audio_in`.
pub const AUDIO_INFO: Topic<AudioInfo> = Topic::new(names::AUDIO_INFO, qos::ROS_DEFAULT, Publisher::Outside, false);
/// `cochlea/geometry`: places and characteristic frequencies of the segments, latched.
pub const COCHLEA_GEOMETRY: Topic<CochleaGeometry> =
    Topic::new(names::COCHLEA_GEOMETRY, qos::LATCHED, Publisher::Cochlea, false);
/// `cochlea/status`: state, steps, pacing, 100 Hz.
pub const COCHLEA_STATUS: Topic<CochleaStatus> =
    Topic::new(names::COCHLEA_STATUS, qos::ROS_DEFAULT, Publisher::Cochlea, true);
/// `cochlea/profile`: 10 ms peak profiles along the cochlea.
pub const COCHLEA_PROFILE: Topic<CochleaProfile> =
    Topic::new(names::COCHLEA_PROFILE, qos::ROS_DEFAULT, Publisher::Cochlea, true);
/// `cochlea/frames_decimated`: in bags only, the iceoryx2 frames every N-th step.
pub const COCHLEA_FRAMES_DECIMATED: Topic<CochleaProfile> =
    Topic::new(names::COCHLEA_FRAMES_DECIMATED, qos::ROS_DEFAULT, Publisher::Recorder, false);
/// `characteristic_place`: the place estimate per window.
pub const CHARACTERISTIC_PLACE: Topic<CharacteristicPlace> =
    Topic::new(names::CHARACTERISTIC_PLACE, qos::ROS_DEFAULT, Publisher::Readout, true);
/// `neural_drive`: 1 kHz frames of the neural channels.
pub const NEURAL_DRIVE: Topic<NeuralDrive> = Topic::new(names::NEURAL_DRIVE, qos::DEEP, Publisher::Readout, true);
/// `neural_spikes`: the spikes of each `neural_drive` frame, when `spike_fibres` > 0.
pub const NEURAL_SPIKES: Topic<NeuralSpikes> = Topic::new(names::NEURAL_SPIKES, qos::DEEP, Publisher::Readout, true);
/// `cochleagram`: the live cochleagram (`sensor_msgs/Image`, place × time), recorded when
/// asked (`corti record --cochleagram`).
pub const COCHLEAGRAM: Topic<Image> = Topic::new(names::COCHLEAGRAM, qos::IMAGE, Publisher::Readout, false);
/// `otoacoustic_emission`: the ear-canal pressure at the probe, one message per profile
/// window, when the cochlea has the two-port middle ear.
pub const OTOACOUSTIC_EMISSION: Topic<OtoacousticEmission> =
    Topic::new(names::OTOACOUSTIC_EMISSION, qos::DEEP, Publisher::Cochlea, true);
/// `dpoae`: a DPOAE result at the end of each two-tone stream (two-port middle ear).
pub const DPOAE: Topic<DpoaeResult> = Topic::new(names::DPOAE, qos::DEEP, Publisher::Cochlea, true);
/// `/clock`: simulated time from the cochlea (`publish_clock`), or a clock outside.
pub const CLOCK: Topic<Clock> = Topic::new(names::CLOCK, qos::ROS_DEFAULT, Publisher::Cochlea, false);
/// `/diagnostics`: counters of every node.
pub const DIAGNOSTICS: Topic<DiagnosticArray> =
    Topic::new(names::DIAGNOSTICS, qos::ROS_DEFAULT, Publisher::EveryNode, false);

/// Every topic.
pub const ALL: [Row; 16] = [
    STAPES_MOTION.row,
    STIMULUS_STREAM.row,
    AUDIO_IN.row,
    AUDIO_INFO.row,
    COCHLEA_GEOMETRY.row,
    COCHLEA_STATUS.row,
    COCHLEA_PROFILE.row,
    COCHLEA_FRAMES_DECIMATED.row,
    CHARACTERISTIC_PLACE.row,
    NEURAL_DRIVE.row,
    NEURAL_SPIKES.row,
    COCHLEAGRAM.row,
    OTOACOUSTIC_EMISSION.row,
    DPOAE.row,
    CLOCK.row,
    DIAGNOSTICS.row,
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_latched_means_transient_local() {
        let mut names: Vec<&str> = ALL.iter().map(|r| r.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), ALL.len());
        let latched: Vec<&str> = ALL.iter().filter(|r| r.latched()).map(|r| r.name).collect();
        assert_eq!(latched, [names::STIMULUS_STREAM, names::COCHLEA_GEOMETRY]);
        assert_eq!(STAPES_MOTION.row.ros_type_name(), "corti_msgs/msg/StapesMotion");
        assert_eq!(DIAGNOSTICS.row.ros_type_name(), "diagnostic_msgs/msg/DiagnosticArray");
        assert_eq!(COCHLEA_PROFILE.deep_qos().history, History::KeepLast(1000));
        assert_eq!(STIMULUS_STREAM.deep_qos(), qos::LATCHED);
    }
}
