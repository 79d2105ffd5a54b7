//! Names: topics and services (relative, resolved under the node's namespace), and the ROS 2
//! and DDS names of every type.

/// `stapes_motion`: stimulus → cochlea.
pub const STAPES_MOTION: &str = "stapes_motion";
/// `stimulus/audio_in`: live audio into the stimulus node.
pub const AUDIO_IN: &str = "stimulus/audio_in";
/// Topic name: the format of `stimulus/audio_in` (ros-drivers AudioInfo), when the driver
/// publishes one; it overrides the `audio_in_*` parameters.
pub const AUDIO_INFO: &str = "stimulus/audio_info";
/// `cochlea/geometry` (latched).
pub const COCHLEA_GEOMETRY: &str = "cochlea/geometry";
/// `cochlea/status`.
pub const COCHLEA_STATUS: &str = "cochlea/status";
/// `cochlea/profile`.
pub const COCHLEA_PROFILE: &str = "cochlea/profile";
/// Topic name, in recordings only (`corti record --frames-every N`): iceoryx2 frames
/// decimated to every N-th step, as `CochleaProfile` SNAPSHOTs of the RL displacement.
pub const COCHLEA_FRAMES_DECIMATED: &str = "cochlea/frames_decimated";
/// `characteristic_place`.
pub const CHARACTERISTIC_PLACE: &str = "characteristic_place";
/// `neural_drive`.
pub const NEURAL_DRIVE: &str = "neural_drive";
/// `stimulus/play` (`PlayStimulus`).
pub const PLAY: &str = "stimulus/play";
/// `stimulus/stop` (`std_srvs/srv/Trigger`).
pub const STOP: &str = "stimulus/stop";
/// `cochlea/reset` (`std_srvs/srv/Trigger`).
pub const RESET: &str = "cochlea/reset";
/// `StimulusStream`, latched, from the stimulus node at each new stream.
pub const STIMULUS_STREAM: &str = "stimulus/stream";
/// Simulated time (absolute), from the cochlea when `publish_clock` is set.
pub const CLOCK: &str = "/clock";
/// The standard diagnostics topic (absolute).
pub const DIAGNOSTICS: &str = "/diagnostics";
/// Spike trains of the readout's fibres (`spike_fibres` > 0).
pub const NEURAL_SPIKES: &str = "neural_spikes";
/// The readout's live cochleagram, `sensor_msgs/Image`.
pub const COCHLEAGRAM: &str = "cochleagram";
/// The ear-canal pressure (two-port middle ear).
pub const OTOACOUSTIC_EMISSION: &str = "otoacoustic_emission";
/// DPOAE results.
pub const DPOAE: &str = "dpoae";
/// `NeuralDrive.header.frame_id` when the drive ran on the full-rate iceoryx2 frames.
pub const NEURAL_FROM_FRAMES: &str = "iceoryx2";
/// `NeuralDrive.header.frame_id` when the drive was rebuilt from `cochlea/profile`.
pub const NEURAL_FROM_PROFILE: &str = "cochlea/profile";

/// A ROS 2 interface type: its package, kind (`msg` or `srv`) and name.
pub trait RosType {
    /// Package, e.g. `corti_msgs`.
    const PACKAGE: &'static str;
    /// `msg` or `srv`.
    const KIND: &'static str;
    /// Type name, e.g. `StapesMotion` (`PlayStimulus_Request` for a service request).
    const NAME: &'static str;

    /// `corti_msgs/msg/StapesMotion`, as `ros2 topic` and rosbag2 name it.
    fn ros_name() -> String {
        format!("{}/{}/{}", Self::PACKAGE, Self::KIND, Self::NAME)
    }

    /// `corti_msgs::msg::dds_::StapesMotion_`, the DDS type name.
    fn dds_name() -> String {
        format!("{}::{}::dds_::{}_", Self::PACKAGE, Self::KIND, Self::NAME)
    }
}

macro_rules! ros_type {
    ($t:ty, $pkg:literal, $kind:literal, $name:literal) => {
        impl RosType for $t {
            const PACKAGE: &'static str = $pkg;
            const KIND: &'static str = $kind;
            const NAME: &'static str = $name;
        }
        #[cfg(feature = "ros2")]
        impl ros2_client::Message for $t {}
    };
}

use crate::diagnostics::*;
use crate::msg::*;
use crate::srv::*;

ros_type!(DiagnosticArray, "diagnostic_msgs", "msg", "DiagnosticArray");
ros_type!(DiagnosticStatus, "diagnostic_msgs", "msg", "DiagnosticStatus");
ros_type!(KeyValue, "diagnostic_msgs", "msg", "KeyValue");
ros_type!(Clock, "rosgraph_msgs", "msg", "Clock");
ros_type!(AudioData, "audio_common_msgs", "msg", "AudioData");
ros_type!(AudioDataStamped, "audio_common_msgs", "msg", "AudioDataStamped");
ros_type!(AudioInfo, "audio_common_msgs", "msg", "AudioInfo");
ros_type!(Image, "sensor_msgs", "msg", "Image");

ros_type!(Time, "builtin_interfaces", "msg", "Time");
ros_type!(Header, "std_msgs", "msg", "Header");
ros_type!(StapesMotion, "corti_msgs", "msg", "StapesMotion");
ros_type!(StimulusSpec, "corti_msgs", "msg", "StimulusSpec");
ros_type!(CochleaGeometry, "corti_msgs", "msg", "CochleaGeometry");
ros_type!(CochleaProfile, "corti_msgs", "msg", "CochleaProfile");
ros_type!(CochleaStatus, "corti_msgs", "msg", "CochleaStatus");
ros_type!(CharacteristicPlace, "corti_msgs", "msg", "CharacteristicPlace");
ros_type!(StimulusStream, "corti_msgs", "msg", "StimulusStream");
ros_type!(NeuralDrive, "corti_msgs", "msg", "NeuralDrive");
ros_type!(NeuralSpikes, "corti_msgs", "msg", "NeuralSpikes");
ros_type!(OtoacousticEmission, "corti_msgs", "msg", "OtoacousticEmission");
ros_type!(DpoaeResult, "corti_msgs", "msg", "DpoaeResult");
ros_type!(PlayStimulusRequest, "corti_msgs", "srv", "PlayStimulus_Request");
ros_type!(PlayStimulusResponse, "corti_msgs", "srv", "PlayStimulus_Response");
ros_type!(TriggerRequest, "std_srvs", "srv", "Trigger_Request");
ros_type!(TriggerResponse, "std_srvs", "srv", "Trigger_Response");

/// The DDS topic of a fully qualified ROS topic: `/left/stapes_motion` → `rt/left/stapes_motion`.
pub fn dds_topic(fully_qualified: &str) -> String {
    format!("rt{fully_qualified}")
}

/// The `.msg` text of `T` as rosbag2 and MCAP embed it (`ros2msg`): its own definition, then
/// each type it uses after a line of `=` and `MSG: pkg/Type`. None for types outside
/// `corti_msgs`.
pub fn ros2msg_definition<T: RosType>() -> Option<String> {
    const RULE: &str = "================================================================================";
    let own = match T::NAME {
        "StapesMotion" => include_str!("../ros/corti_msgs/msg/StapesMotion.msg"),
        "StimulusSpec" => include_str!("../ros/corti_msgs/msg/StimulusSpec.msg"),
        "StimulusStream" => include_str!("../ros/corti_msgs/msg/StimulusStream.msg"),
        "CochleaGeometry" => include_str!("../ros/corti_msgs/msg/CochleaGeometry.msg"),
        "CochleaProfile" => include_str!("../ros/corti_msgs/msg/CochleaProfile.msg"),
        "CochleaStatus" => include_str!("../ros/corti_msgs/msg/CochleaStatus.msg"),
        "CharacteristicPlace" => include_str!("../ros/corti_msgs/msg/CharacteristicPlace.msg"),
        "NeuralDrive" => include_str!("../ros/corti_msgs/msg/NeuralDrive.msg"),
        "NeuralSpikes" => include_str!("../ros/corti_msgs/msg/NeuralSpikes.msg"),
        "OtoacousticEmission" => include_str!("../ros/corti_msgs/msg/OtoacousticEmission.msg"),
        "DpoaeResult" => include_str!("../ros/corti_msgs/msg/DpoaeResult.msg"),
        // sensor_msgs/Image, field for field.
        "Image" if T::PACKAGE == "sensor_msgs" => {
            "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n"
        }
        _ => return None,
    };
    if T::PACKAGE != "corti_msgs" && T::PACKAGE != "sensor_msgs" {
        return None;
    }
    let mut text = own.trim_end().to_string();
    if T::NAME == "StimulusStream" {
        text.push_str(&format!(
            "\n{RULE}\nMSG: corti_msgs/StimulusSpec\n{}",
            include_str!("../ros/corti_msgs/msg/StimulusSpec.msg").trim_end()
        ));
    }
    if own.contains("std_msgs/Header") {
        text.push_str(&format!("\n{RULE}\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id"));
        text.push_str(&format!("\n{RULE}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec"));
    }
    text.push('\n');
    Some(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn type_names_follow_the_ros2_mapping() {
        assert_eq!(StapesMotion::ros_name(), "corti_msgs/msg/StapesMotion");
        assert_eq!(StapesMotion::dds_name(), "corti_msgs::msg::dds_::StapesMotion_");
        assert_eq!(Header::dds_name(), "std_msgs::msg::dds_::Header_");
        assert_eq!(PlayStimulusRequest::dds_name(), "corti_msgs::srv::dds_::PlayStimulus_Request_");
        assert_eq!(dds_topic("/left/stapes_motion"), "rt/left/stapes_motion");
    }

    #[test]
    fn embedded_definitions_decode_the_bytes_we_write() {
        use crate::dynamic::{Schema, Value};
        use crate::example::Example;
        fn check<T: RosType + Example + serde::Serialize>() {
            let text = ros2msg_definition::<T>().unwrap();
            let schema = Schema::parse(&T::ros_name(), &text).unwrap();
            let v = schema.decode(&crate::cdr::encode(&T::example()).unwrap()).unwrap();
            assert!(matches!(v, Value::Struct(ref f) if !f.is_empty()), "{}", T::ros_name());
        }
        check::<StapesMotion>();
        check::<StimulusStream>();
        check::<CochleaGeometry>();
        check::<CochleaProfile>();
        check::<CochleaStatus>();
        check::<CharacteristicPlace>();
        check::<NeuralDrive>();
        check::<NeuralSpikes>();
        check::<OtoacousticEmission>();
        assert!(ros2msg_definition::<Header>().is_none());
    }
}
