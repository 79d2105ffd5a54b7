# Default parameters of the three Corti nodes (ROS 2 layout). `corti launch` embeds this file;
# pass your own with --params-file (later files and -p values win; a node's key beats /**).
/**:
  ros__parameters:
    use_sim_time: false

cochlea:
  ros__parameters:
    segments: 700            # active-model segments
    dt_s: 1.0e-5             # s; the stimulus sample rate must be 1 / dt_s
    met: boltzmann           # boltzmann | linear | off (passive)
    integrator: trapezoidal  # trapezoidal | rk4
    precision: f64           # f64 | f32 (trapezoidal only; about twice as fast, within 1e-4 of f64)
    threads: 1               # 1 | 2: two threads step one cochlea (trapezoidal; pays when both have a core)
    profile_rate_hz: 100.0   # cochlea/profile rate, Hz
    status_rate_hz: 100.0    # cochlea/status rate, Hz (the stimulus paces on it)
    max_block_samples: 100000
    fe_params: ""            # an FE-derived set, e.g. params/fe_human_700.json
    frames: true             # full-rate frames on iceoryx2
    publish_clock: false     # /clock from solver time (with every profile)
    stream_timeout_s: 1.0    # s without StapesMotion that end a running stream (0 = never)
    max_backlog_s: 0.06      # behind a real-time source, keep the newest 0.06 s and shed the rest (0 = never)
    audiogram: ""            # a hearing loss, HZ:DB pairs in dB HL, e.g. "250:10,1000:20,4000:60" ("" = normal; fitted at start-up, 6-10 s)
    middle_ear: resistive    # resistive (default), two_port (reciprocal, with a sealed ear canal: publishes otoacoustic_emission and dpoae) or talmadge

stimulus:
  ros__parameters:
    pace: realtime           # realtime | as_fast_as_possible
    sample_rate_hz: 100000.0
    block_samples: 100       # 1 ms blocks
    credit_s: 0.05           # as_fast_as_possible: how far ahead of the cochlea, s (below its max_backlog_s)
    seed: 1
    audio_channel: 0         # channel of multi-channel sound (WAV, bags, audio_in)
    audio_in_sample_rate_hz: 16000  # stimulus/audio_in (ros-drivers AudioDataStamped)
    audio_in_format: S16LE   # S16LE | S32LE | F32LE
    audio_in_channels: 1
    audio_in_gain_db: 0.0
    sound_roots: []          # absolute folders (or files) stimulus/play may read sound files from; empty: none

readout:
  ros__parameters:
    window_s: 0.01           # s per characteristic-place estimate
    peak_threshold_db: -20.0 # secondary peaks within this of the largest
    neural_source: auto      # auto | frames (iceoryx2) | profile (cochlea/profile)
    neural_channels: 100     # channels evenly spaced in place
    frame_rate_hz: 1000.0    # neural_drive frames per simulated second
    use_frames: true         # read the cochlea's iceoryx2 frames when local
    spike_fibres: 0          # fibres per channel and type on neural_spikes (0: no spikes)
    spike_seed: 1            # seed of the spike trains
    cochleagram_rate_hz: 20.0    # cochleagram (sensor_msgs/Image) pictures per simulated second (0 = off)
    cochleagram_span_s: 3.0      # s of simulated time across a picture
    cochleagram_range_db: 60.0   # dB below the picture's largest value that it draws
    cochleagram_rows: 350        # rows (place, base at the top)
    cochleagram_encoding: rgb8   # rgb8 (viridis) | mono16
