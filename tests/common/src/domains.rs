//! The `ROS_DOMAIN_ID` of every DDS test. Under `scripts/test.sh` all tests share one network
//! namespace, and they run in parallel: each needs its own domain so that its nodes never
//! discover another test's. Add a test's domain here (the test below keeps them distinct and
//! in the range ROS 2 accepts on Linux, 0–101).

/// `tones_through_the_play_service_land_on_greenwood`.
pub const PLAY_TONES: u16 = 21;
/// `two_namespaces_stay_independent`.
pub const TWO_NAMESPACES: u16 = 22;
/// `separate_node_processes_with_ros_args`.
pub const SEPARATE_PROCESSES: u16 = 23;
/// `bad_parameters_name_the_key` (the nodes exit before they speak DDS, if they are right).
pub const BAD_PARAMETERS: u16 = 24;
/// `a_cyclone_dds_peer_drives_the_cochlea`.
pub const CYCLONE_PEER: u16 = 25;
/// `parameters_are_read_and_set_over_the_ros_services`.
pub const PARAMETER_SERVICES: u16 = 27;
/// `neural_drive_from_iceoryx2_frames_peaks_at_the_place`.
pub const NEURAL_FROM_FRAMES: u16 = 28;
/// `a_wav_file_through_the_play_service_lands_on_greenwood`.
pub const WAV_PLAY: u16 = 29;
/// `neural_drive_from_profiles_when_frames_are_not_used`.
pub const NEURAL_FROM_PROFILES: u16 = 30;
/// `the_stimulus_paces_by_the_cochleas_clock_under_sim_time`.
pub const SIM_TIME: u16 = 31;
/// `a_bag_made_from_a_wav_replays_to_the_same_place`.
pub const BAG_REPLAY: u16 = 32;
/// `corti_record_writes_a_bag_that_rosbags_reads`.
pub const RECORD: u16 = 33;
/// `live_audio_in_drives_the_cochlea`.
pub const LIVE_AUDIO: u16 = 34;
/// `a_restarted_cochlea_gets_a_new_stream_and_the_tone_goes_on`.
pub const COCHLEA_RESTART: u16 = 35;
/// `a_vanished_stimulus_ends_the_stream_after_the_timeout`.
pub const STIMULUS_VANISHES: u16 = 36;
/// `a_restarted_readout_rejoins_and_the_cochlea_never_waits`.
pub const READOUT_RESTART: u16 = 37;
/// `two_hosts_over_a_veth_pair`.
pub const TWO_HOSTS: u16 = 38;
/// `a_full_disk_stops_the_recording_with_a_readable_bag`.
pub const FULL_DISK: u16 = 39;
/// `live_audio_follows_the_audio_info_topic`.
pub const LIVE_AUDIO_INFO: u16 = 40;
/// `moderate_levels_land_near_greenwood`, one per level (20, 30, 40 dB SPL).
pub const MODERATE_LEVELS: [u16; 3] = [41, 42, 43];

/// `a_stalled_cochlea_continues_the_stream`.
pub const COCHLEA_STALL: u16 = 44;
/// `a_flood_is_shed_counted_and_memory_stays_flat`.
pub const FLOOD: u16 = 45;

/// `a_small_dev_shm_limits_the_frames_and_never_crashes`.
pub const SMALL_SHM: u16 = 46;
/// `stimulus/play` opens files under `sound_roots` only.
pub const SOUND_ROOTS: u16 = 47;
/// `dds_security_admits_the_keystore_and_refuses_the_rest`.
pub const SROS2: u16 = 48;

/// `a_hearing_loss_quiets_the_auditory_nerve_at_the_place`.
pub const HEARING_LOSS: u16 = 49;

/// `a_dp_gram_is_measured_over_dds`.
pub const DPOAE: u16 = 50;

/// A domain id the nodes must refuse (above ROS 2's range).
pub const INVALID: u16 = 999;

/// Every domain above that a test runs nodes in.
pub const ALL: [u16; 29] = [
    PLAY_TONES,
    BAD_PARAMETERS,
    TWO_NAMESPACES,
    SEPARATE_PROCESSES,
    CYCLONE_PEER,
    PARAMETER_SERVICES,
    NEURAL_FROM_FRAMES,
    WAV_PLAY,
    NEURAL_FROM_PROFILES,
    SIM_TIME,
    BAG_REPLAY,
    RECORD,
    LIVE_AUDIO,
    COCHLEA_RESTART,
    STIMULUS_VANISHES,
    READOUT_RESTART,
    TWO_HOSTS,
    FULL_DISK,
    LIVE_AUDIO_INFO,
    MODERATE_LEVELS[0],
    MODERATE_LEVELS[1],
    MODERATE_LEVELS[2],
    COCHLEA_STALL,
    FLOOD,
    SMALL_SHM,
    SOUND_ROOTS,
    SROS2,
    HEARING_LOSS,
    DPOAE,
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_test_has_its_own_valid_domain() {
        let mut d = ALL.to_vec();
        d.sort_unstable();
        d.dedup();
        assert_eq!(d.len(), ALL.len(), "two tests share a domain");
        assert!(ALL.iter().all(|&id| id <= 101), "ROS 2 domain ids on Linux are 0-101");
        const { assert!(INVALID > 232) };
    }
}
