"""ROS 2 interface types for the Cyclone DDS peers (IDL names as the rmw layer maps them) and
the ROS default QoS (reliable, volatile, keep last 10)."""

from dataclasses import dataclass

from cyclonedds.core import Policy, Qos
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float32, float64, int32, int64, sequence, uint8, uint16, uint32, uint64
from cyclonedds.util import duration

ROS_DEFAULT = Qos(
    Policy.Reliability.Reliable(duration(milliseconds=100)),
    Policy.Durability.Volatile,
    Policy.History.KeepLast(10),
)

# What audio drivers publish with (sensor data): best effort, keep last 10.
BEST_EFFORT = Qos(
    Policy.Reliability.BestEffort,
    Policy.Durability.Volatile,
    Policy.History.KeepLast(10),
)

# What an rclpy subscriber of a 1 kHz topic asks for: the default QoS with a deeper history
# (`qos_profile = 1000`), so that bursts are not overwritten before they are read.
ROS_DEFAULT_DEEP = Qos(
    Policy.Reliability.Reliable(duration(milliseconds=100)),
    Policy.Durability.Volatile,
    Policy.History.KeepLast(1000),
)


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class StapesMotion(IdlStruct, typename="corti_msgs::msg::dds_::StapesMotion_"):
    header: Header
    stream_id: uint32
    first_sample_index: uint64
    sample_rate: float64
    quantity: uint8
    end_of_stream: bool
    samples: sequence[float64]


@dataclass
class CharacteristicPlace(IdlStruct, typename="corti_msgs::msg::dds_::CharacteristicPlace_"):
    header: Header
    stream_id: uint32
    window: float64
    peak_index: uint32
    peak_position: float32
    peak_value: float32
    characteristic_frequency: float32
    stimulus_frequency: float32
    place_error: float32
    secondary_position: sequence[float32]
    secondary_value: sequence[float32]
    secondary_frequency: sequence[float32]


@dataclass
class AudioData(IdlStruct, typename="audio_common_msgs::msg::dds_::AudioData_"):
    data: sequence[uint8]


@dataclass
class AudioInfo(IdlStruct, typename="audio_common_msgs::msg::dds_::AudioInfo_"):
    channels: uint8
    sample_rate: uint32
    sample_format: str
    bitrate: uint32
    coding_format: str


@dataclass
class AudioDataStamped(IdlStruct, typename="audio_common_msgs::msg::dds_::AudioDataStamped_"):
    header: Header
    audio: AudioData


@dataclass
class KeyValue(IdlStruct, typename="diagnostic_msgs::msg::dds_::KeyValue_"):
    key: str
    value: str


@dataclass
class DiagnosticStatus(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticStatus_"):
    level: uint8
    name: str
    message: str
    hardware_id: str
    values: sequence[KeyValue]


@dataclass
class DiagnosticArray(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticArray_"):
    header: Header
    status: sequence[DiagnosticStatus]


@dataclass
class NeuralDrive(IdlStruct, typename="corti_msgs::msg::dds_::NeuralDrive_"):
    header: Header
    stream_id: uint32
    frame_period: float64
    characteristic_frequency: sequence[float32]
    rate: sequence[float32]
    rate_msr: sequence[float32]
    rate_lsr: sequence[float32]


@dataclass
class NeuralSpikes(IdlStruct, typename="corti_msgs::msg::dds_::NeuralSpikes_"):
    header: Header
    stream_id: uint32
    frame_period: float64
    fibres_per_type: uint16
    characteristic_frequency: sequence[float32]
    channel: sequence[uint16]
    fibre_type: sequence[uint8]
    fibre: sequence[uint16]
    time: sequence[float32]


@dataclass
class CochleaStatus(IdlStruct, typename="corti_msgs::msg::dds_::CochleaStatus_"):
    header: Header
    stream_id: uint32
    step_index: uint64
    sim_time: float64
    real_time_factor: float64
    samples_rejected: uint64
    gaps_detected: uint64
    samples_lost: uint64
    state: str


@dataclass
class StimulusSpec(IdlStruct, typename="corti_msgs::msg::dds_::StimulusSpec_"):
    kind: uint8
    frequency: float64
    frequency2: float64
    level_db_spl: float64
    level2_db_spl: float64
    phase: float64
    duration: float64
    ramp_duration: float64
    delay: float64
    uri: str
    bag_topic: str
    start_offset: float64
    gain_db: float64
    loop: bool


@dataclass
class OtoacousticEmission(IdlStruct, typename="corti_msgs::msg::dds_::OtoacousticEmission_"):
    header: Header
    stream_id: uint32
    first_sample_index: uint64
    sample_rate: float64
    pressure: sequence[float64]


@dataclass
class DpoaeResult(IdlStruct, typename="corti_msgs::msg::dds_::DpoaeResult_"):
    header: Header
    stream_id: uint32
    f1: float64
    f2: float64
    fdp: float64
    l1_db: float64
    l2_db: float64
    l1_measured_db: float64
    l2_measured_db: float64
    ldp_db: float64
    phase_rad: float64
    noise_floor_db: float64
    snr_db: float64
    present: bool
    steady: bool
    l_2f2_f1_db: float64
    l_3f1_2f2_db: float64
    level_ref: str


@dataclass
class PlayRequest(IdlStruct, typename="corti_msgs::srv::dds_::PlayStimulus_Request_"):
    stimulus: StimulusSpec


@dataclass
class PlayResponse(IdlStruct, typename="corti_msgs::srv::dds_::PlayStimulus_Response_"):
    accepted: bool
    message: str
    stream_id: uint32


@dataclass
class ParameterValue(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterValue_"):
    type: uint8
    bool_value: bool
    integer_value: int64
    double_value: float64
    string_value: str
    byte_array_value: sequence[uint8]
    bool_array_value: sequence[bool]
    integer_array_value: sequence[int64]
    double_array_value: sequence[float64]
    string_array_value: sequence[str]


@dataclass
class Parameter(IdlStruct, typename="rcl_interfaces::msg::dds_::Parameter_"):
    name: str
    value: ParameterValue


@dataclass
class GetRequest(IdlStruct, typename="rcl_interfaces::srv::dds_::GetParameters_Request_"):
    names: sequence[str]


@dataclass
class GetResponse(IdlStruct, typename="rcl_interfaces::srv::dds_::GetParameters_Response_"):
    values: sequence[ParameterValue]


@dataclass
class SetResult(IdlStruct, typename="rcl_interfaces::msg::dds_::SetParametersResult_"):
    successful: bool
    reason: str


@dataclass
class SetRequest(IdlStruct, typename="rcl_interfaces::srv::dds_::SetParameters_Request_"):
    parameters: sequence[Parameter]


@dataclass
class SetResponse(IdlStruct, typename="rcl_interfaces::srv::dds_::SetParameters_Response_"):
    results: sequence[SetResult]


@dataclass
class Log(IdlStruct, typename="rcl_interfaces::msg::dds_::Log_"):
    stamp: Time
    level: uint8
    name: str
    msg: str
    file: str
    function: str
    line: uint32
