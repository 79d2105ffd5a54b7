//! Example values of every type, with every array non-empty and every field distinct from its
//! default: for tests (layout, wire round trips) and documentation.

use crate::msg::*;
use crate::srv::*;

/// A value with every field set.
pub trait Example {
    /// The example.
    fn example() -> Self;
}

fn header() -> Header {
    Header { stamp: Time { sec: 12, nanosec: 345_000_000 }, frame_id: "cochlea".into() }
}

impl Example for Time {
    fn example() -> Self {
        Time { sec: 7, nanosec: 250 }
    }
}

impl Example for Header {
    fn example() -> Self {
        header()
    }
}

impl Example for StapesMotion {
    fn example() -> Self {
        StapesMotion {
            header: header(),
            stream_id: 3,
            first_sample_index: 1_000_000_007,
            sample_rate: 100_000.0,
            quantity: StapesMotion::VELOCITY,
            end_of_stream: true,
            samples: vec![2e-9, -1.5e-9, 0.0, 3.25e-10],
        }
    }
}

impl Example for StimulusSpec {
    fn example() -> Self {
        StimulusSpec {
            kind: StimulusSpec::TWO_TONE,
            frequency: 1000.0,
            frequency2: 1200.0,
            level_db_spl: 60.0,
            level2_db_spl: 50.0,
            phase: 0.5,
            duration: 0.2,
            ramp_duration: 0.0025,
            delay: 0.01,
            uri: "sounds/vowel.wav".into(),
            bag_topic: "/audio".into(),
            start_offset: 1.5,
            gain_db: -6.0,
            looped: true,
        }
    }
}

impl Example for CochleaGeometry {
    fn example() -> Self {
        CochleaGeometry {
            header: header(),
            model: "liu_neely_2010".into(),
            n_segments: 3,
            length: 0.035,
            position: vec![0.0058, 0.0175, 0.0292],
            characteristic_frequency: vec![10_000.0, 1200.0, 150.0],
            bulk_service: "corti/left/frames".into(),
            audiogram: "1000:20,4000:60".into(),
            ohc_gain: vec![0.0, 0.5, 0.9],
            ihc_loss_db: vec![12.5, 0.0, 0.0],
        }
    }
}

impl Example for CochleaProfile {
    fn example() -> Self {
        CochleaProfile {
            header: header(),
            stream_id: 4,
            step_index: 2500,
            reduction: CochleaProfile::PEAK_ABS,
            window: 0.01,
            bm_displacement: vec![1e-9, 2e-9],
            rl_displacement: vec![3e-9, -4e-9],
            ohc_potential: vec![1e-3, -2e-3],
            rl_velocity_rms: vec![2e-5, 3e-5],
            rl_displacement_rms: vec![2e-9, 3e-9],
        }
    }
}

impl Example for CochleaStatus {
    fn example() -> Self {
        CochleaStatus {
            header: header(),
            stream_id: 5,
            step_index: 100_000,
            sim_time: 1.0,
            real_time_factor: 2.05,
            samples_rejected: 2,
            gaps_detected: 1,
            samples_lost: 700,
            state: "running".into(),
        }
    }
}

impl Example for CharacteristicPlace {
    fn example() -> Self {
        CharacteristicPlace {
            header: header(),
            stream_id: 6,
            window: 0.005,
            peak_index: 415,
            peak_position: 0.02079,
            peak_value: 3.06e-9,
            characteristic_frequency: 1043.5,
            stimulus_frequency: 1000.0,
            place_error: -2.02e-4,
            secondary_position: vec![0.0155, 0.0121],
            secondary_value: vec![8.1e-10, 2.5e-10],
            secondary_frequency: vec![2310.5, 3904.0],
        }
    }
}

impl Example for StimulusStream {
    fn example() -> Self {
        StimulusStream {
            header: header(),
            stream_id: 8,
            sample_rate: 100_000.0,
            samples: 6_250,
            stimulus: StimulusSpec::example(),
            continues_stream_id: 7,
            continues_from_sample: 12_345,
        }
    }
}

impl Example for NeuralDrive {
    fn example() -> Self {
        NeuralDrive {
            header: header(),
            stream_id: 7,
            frame_period: 0.001,
            characteristic_frequency: vec![250.0, 1000.0, 4000.0],
            rate: vec![12.5, 180.0, 60.0],
            rate_msr: vec![1.5, 120.0, 30.0],
            rate_lsr: vec![0.25, 90.0, 8.0],
        }
    }
}

impl Example for NeuralSpikes {
    fn example() -> Self {
        NeuralSpikes {
            header: header(),
            stream_id: 7,
            frame_period: 0.001,
            fibres_per_type: 2,
            characteristic_frequency: vec![250.0, 1000.0, 4000.0],
            channel: vec![0, 2, 2],
            fibre_type: vec![NeuralSpikes::HSR, NeuralSpikes::HSR, NeuralSpikes::LSR],
            fibre: vec![1, 0, 1],
            time: vec![1e-5, 3.2e-4, 9.9e-4],
        }
    }
}

impl Example for OtoacousticEmission {
    fn example() -> Self {
        OtoacousticEmission {
            header: header(),
            stream_id: 8,
            first_sample_index: 3000,
            sample_rate: 100_000.0,
            pressure: vec![1e-6, -2e-6, 5e-7],
        }
    }
}

impl Example for DpoaeResult {
    fn example() -> Self {
        DpoaeResult {
            header: header(),
            stream_id: 9,
            f1: 1640.0,
            f2: 2000.0,
            fdp: 1280.0,
            l1_db: 65.0,
            l2_db: 55.0,
            l1_measured_db: 64.98,
            l2_measured_db: 55.01,
            ldp_db: -3.5,
            phase_rad: 1.25,
            noise_floor_db: -101.8,
            snr_db: 98.3,
            present: true,
            steady: true,
            l_2f2_f1_db: -9.5,
            l_3f1_2f2_db: 14.4,
            level_ref: "20uPa_amplitude".into(),
        }
    }
}

impl Example for PlayStimulusRequest {
    fn example() -> Self {
        PlayStimulusRequest { stimulus: StimulusSpec::example() }
    }
}

impl Example for PlayStimulusResponse {
    fn example() -> Self {
        PlayStimulusResponse { accepted: false, message: "frequency = 40000 is out of range".into(), stream_id: 9 }
    }
}

impl Example for TriggerRequest {
    fn example() -> Self {
        TriggerRequest { structure_needs_at_least_one_member: 0 }
    }
}

impl Example for TriggerResponse {
    fn example() -> Self {
        TriggerResponse { success: true, message: "reset".into() }
    }
}
