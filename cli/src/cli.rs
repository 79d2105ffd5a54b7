//! Command-line arguments of `corti`.

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

use corti_model::active::{Integrator, Precision};

pub use corti_bench::active::BenchArgs;
pub use corti_bench::fe::BenchFeArgs;
pub use corti_bench::neural::BenchNeuralArgs;
pub use corti_bench::pipeline::{BenchFramesArgs, BenchPipelineArgs};
pub use corti_bench::soak::BenchSoakArgs;
pub use corti_ros::launch::LaunchArgs;
pub use corti_ros::record::RecordArgs;

/// Corti: a simulation of the human auditory periphery (active cochlea after Liu & Neely 2010).
#[derive(Debug, Parser)]
#[command(name = "corti", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// `corti` subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a tone through the active cochlea and report the peak place, or draw Fig. 5.
    Simulate(SimulateArgs),
    /// Measure the speed of the model.
    Bench {
        /// What to measure.
        #[command(subcommand)]
        what: BenchCommand,
    },
    /// Eigenvalues of the linearised model: is it stable?
    Stability(StabilityArgs),
    /// The characteristic place against level: tones at each frequency and level, the place
    /// as the readout finds it (largest 10 ms envelope), against Greenwood's.
    Levels(LevelsArgs),
    /// The finite-element box model: peak places, figures, and the export for the active model.
    Fe(FeArgs),
    /// Start the stimulus, cochlea and readout nodes (ROS 2, DDS) and play a demo sequence of
    /// tones, printing each characteristic place against Greenwood's.
    Launch(LaunchArgs),
    /// Record the outputs of running nodes (places, neural drive, profiles, status, streams)
    /// into a new rosbag2 MCAP bag that `ros2 bag play`, Foxglove and rosbags open.
    Record(RecordArgs),
    /// Auditory-nerve fibres (high, medium and low spontaneous rate) of the channel whose CF is
    /// a tone: spontaneous, onset and adapted rates and phase locking against level.
    Neural(NeuralArgs),
    /// Distortion-product otoacoustic emissions in the sealed ear canal of the two-port middle
    /// ear: one point, a DP-gram (`--f2 FROM:TO:1/4oct`) or an I/O function (`--l2 FROM:TO:STEP`).
    Dpoae(DpoaeArgs),
    /// Click-evoked (transient-evoked) otoacoustic emissions in the sealed ear canal of the
    /// two-port middle ear: one click level, or an I/O function (`--level FROM:TO:STEP`).
    Teoae(TeoaeArgs),
    /// DDS-Security (SROS2) keystores without a ROS install: `create-keystore DIR`, then
    /// `create-enclave DIR /NAME` for each enclave. The nodes use it with
    /// `ROS_SECURITY_ENABLE=true ROS_SECURITY_KEYSTORE=DIR` and `--ros-args --enclave /NAME`
    /// (or `ROS_SECURITY_ENCLAVE_OVERRIDE=/NAME`); `ROS_SECURITY_STRATEGY=Enforce` refuses to
    /// run without it.
    Security {
        /// What to make.
        #[command(subcommand)]
        what: SecurityCommand,
    },
}

/// `corti dpoae`.
#[derive(Debug, Clone, Args)]
pub struct DpoaeArgs {
    /// Model options (the middle ear is the two-port of `--middle-ear`).
    #[command(flatten)]
    pub model: ModelArgs,
    /// `f2`, Hz, or a DP-gram `FROM:TO:1/Noct` (e.g. `1000:6000:1/4oct`, 11 points), or a
    /// comma-separated list. Put on a 20 Hz grid (with the default window).
    #[arg(long, default_value = "2000")]
    pub f2: String,
    /// `f2 / f1` wanted.
    #[arg(long, default_value_t = 1.22, allow_negative_numbers = true)]
    pub ratio: f64,
    /// `L1`, dB re 20 µPa amplitude in the ear canal (ignored with `--scissors`).
    #[arg(long, default_value_t = 65.0, allow_negative_numbers = true)]
    pub l1: f64,
    /// `L2`, dB re 20 µPa amplitude, or an I/O function `FROM:TO:STEP` or a list.
    #[arg(long, default_value = "55", allow_hyphen_values = true)]
    pub l2: String,
    /// The scissors paradigm: `L1 = 0.4 L2 + 39` (Kummer et al. 1998).
    #[arg(long)]
    pub scissors: bool,
    /// The middle ear: `two-port` (matched oval window, the forward gain normalised to 1e-4
    /// (m/s)/Pa at 1 kHz), `talmadge` (Talmadge's oval window, normalised), `talmadge-21.4`
    /// (Talmadge's oval window and ossicular gain, +9.6 dB).
    #[arg(long, value_enum, default_value = "two-port")]
    pub middle_ear: MiddleEarArg,
    /// Stimulus duration, s.
    #[arg(long, default_value_t = 0.2, allow_negative_numbers = true)]
    pub duration: f64,
    /// The analysed end of it, s.
    #[arg(long, default_value_t = 0.1, allow_negative_numbers = true)]
    pub window: f64,
    /// One JSON object per point (one line each).
    #[arg(long)]
    pub json: bool,
    /// Write the DP-gram or the I/O function (with `--sources`: the source profile) as a PNG.
    #[arg(long, value_name = "FILE.png")]
    pub plot: Option<PathBuf>,
    /// Where the emission comes from (one point only): each segment's share of 2f1−f2,
    /// 3f1−2f2, 4f1−3f2 and 2f2−f1 in the ear canal, their sum against the recording, and how
    /// much of it cancels ([`corti_model::oae::source_profile`]).
    #[arg(long)]
    pub sources: bool,
    /// What `--sources` linearises the MET about: `working-point` (each segment's mean slope
    /// under the primaries) or `rest`.
    #[arg(long, value_enum, default_value = "working-point")]
    pub linearise: LineariseArg,
}

/// `corti teoae`.
#[derive(Debug, Clone, Args)]
pub struct TeoaeArgs {
    /// Model options (the middle ear is the two-port of `--middle-ear`).
    #[command(flatten)]
    pub model: ModelArgs,
    /// The click's peak-equivalent level in the ear canal, dB peSPL (the rms level of the tone
    /// of equal peak-to-peak pressure), or an I/O function `FROM:TO:STEP` or a list.
    #[arg(long, default_value = "80", allow_hyphen_values = true)]
    pub level: String,
    /// `nonlinear`: clicks of +1, +1, +1 and −3, whose mean cancels the click and everything
    /// linear in it; `linear`: four equal clicks (the response to one, the click included).
    #[arg(long, value_enum, default_value = "nonlinear")]
    pub mode: ClickModeArg,
    /// The middle ear (as `corti dpoae --middle-ear`).
    #[arg(long, value_enum, default_value = "two-port")]
    pub middle_ear: MiddleEarArg,
    /// One click per frame, s (0.02: 50 clicks/s).
    #[arg(long, default_value_t = 0.02, allow_negative_numbers = true)]
    pub frame: f64,
    /// Where the analysed part of a frame starts after the click, s.
    #[arg(long, default_value_t = 0.0025, allow_negative_numbers = true)]
    pub window_start: f64,
    /// One JSON object per level (one line each).
    #[arg(long)]
    pub json: bool,
    /// Write the response (one level) or the I/O function (several) as a PNG.
    #[arg(long, value_name = "FILE.png")]
    pub plot: Option<PathBuf>,
}

/// The click weights of `corti teoae`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ClickModeArg {
    /// +1, +1, +1, −3.
    Nonlinear,
    /// Four equal clicks.
    Linear,
}

/// The linearisation of `corti dpoae --sources`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LineariseArg {
    /// Each segment's mean MET slope under the primaries.
    WorkingPoint,
    /// The small-signal MET at rest.
    Rest,
}

/// The two-port middle ear of `corti dpoae`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MiddleEarArg {
    /// The matched oval window (the default of `two_port`).
    TwoPort,
    /// Talmadge's oval window, the ossicular gain normalised.
    Talmadge,
    /// Talmadge's oval window and ossicular gain 21.4.
    #[value(name = "talmadge-21.4")]
    Talmadge214,
}

/// `corti neural`.
#[derive(Debug, Clone, Args)]
pub struct NeuralArgs {
    /// Model options.
    #[command(flatten)]
    pub model: ModelArgs,
    /// The tone's frequency, Hz (the channel is the segment at its Greenwood place).
    #[arg(long, allow_negative_numbers = true)]
    pub tone: f64,
    /// Levels, dB SPL: `FROM:TO:STEP` or a comma-separated list.
    #[arg(long, default_value = "0:90:5", allow_hyphen_values = true)]
    pub levels: String,
    /// Tone duration, s (each tone from rest, followed by 0.1 s of silence).
    #[arg(long, default_value_t = 0.1, allow_negative_numbers = true)]
    pub duration: f64,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Write the rate-level functions, the PSTHs of the highest level and the vector strength
    /// against level as PNG files into this folder.
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
}

/// `corti security …`
#[derive(Debug, Subcommand)]
pub enum SecurityCommand {
    /// A new keystore: one certificate authority (P-256) for identities and permissions, and
    /// SROS2's default governance (authenticated participants only, data encrypted).
    #[command(alias = "create_keystore")]
    CreateKeystore {
        /// The keystore folder (created; refused if it holds an authority already).
        dir: PathBuf,
    },
    /// A new enclave in a keystore: its key, a certificate `CN=NAME` signed by the authority,
    /// and signed permissions.
    #[command(alias = "create_enclave")]
    CreateEnclave {
        /// The keystore folder.
        dir: PathBuf,
        /// The enclave's absolute name (`/corti`, `/corti/cochlea`).
        name: String,
        /// DDS topic name patterns it may publish and subscribe, comma-separated: `rt/` + the
        /// ROS topic (`rt/left/characteristic_place`), `rq/`…`Request` and `rr/`…`Reply` for
        /// services, `*` and `?` as wildcards. The topics every ROS node needs (the graph,
        /// `rosout`, `parameter_events`, parameter services) are added to any list but `*`.
        #[arg(long, value_delimiter = ',', default_value = "*")]
        topics: Vec<String>,
    },
}

/// `corti levels`.
#[derive(Debug, Clone, Args)]
pub struct LevelsArgs {
    /// Model options.
    #[command(flatten)]
    pub model: ModelArgs,
    /// Tone frequencies, Hz.
    #[arg(long, value_delimiter = ',', default_value = "500,1000,2000,4000", allow_negative_numbers = true)]
    pub freqs: Vec<f64>,
    /// Levels, dB SPL.
    #[arg(long, value_delimiter = ',', default_value = "0,10,20,30,40,50,60,70,80", allow_negative_numbers = true)]
    pub levels: Vec<f64>,
    /// Tone duration, s (the place is that of the last 10 ms window).
    #[arg(long, default_value_t = 0.3, allow_negative_numbers = true)]
    pub duration: f64,
    /// Also run Liu & Neely's boundaries (rigid stapes, inviscid fluid), in a second panel.
    #[arg(long)]
    pub compare_liu_neely: bool,
    /// Also run the FE-derived model of this parameter set (`corti fe --export`), in a second
    /// panel.
    #[arg(long, value_name = "FILE.json")]
    pub compare_fe: Option<PathBuf>,
    /// Draw the places against level as a PNG.
    #[arg(long, value_name = "FILE.png")]
    pub plot: Option<PathBuf>,
    /// Print one JSON object per tone.
    #[arg(long)]
    pub json: bool,
}

/// `corti fe`.
#[derive(Debug, Clone, Args)]
pub struct FeArgs {
    /// Frequencies in hertz, comma-separated (each > 0 and <= 30000).
    #[arg(
        long,
        value_name = "HZ,HZ,...",
        value_delimiter = ',',
        default_value = "200,500,1000,2000,5000",
        allow_negative_numbers = true
    )]
    pub freqs: Vec<f64>,
    /// Elements along the BM (4 to 20000).
    #[arg(long, default_value_t = 500)]
    pub nx: usize,
    /// Elements across each chamber (1 to 1000).
    #[arg(long, default_value_t = 40)]
    pub ny: usize,
    /// Ratio of the element height at the wall to the one at the BM (1 = uniform).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub grading: f64,
    /// A JSON file of box parameters (`{"chamber_height_m": 1e-3, ...}`; missing keys take the
    /// human defaults, unknown keys are errors).
    #[arg(long, value_name = "FILE.json")]
    pub config: Option<PathBuf>,
    /// Threads for the frequencies (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Write Figs. 1–3 of the paper as PNG files into this folder.
    #[arg(long, value_name = "DIR")]
    pub plots: Option<PathBuf>,
    /// Write the FE-derived parameter set of the active model to this JSON file, with the
    /// active model's calibration on it (stapes load, MET scales; refused if unstable).
    #[arg(long, value_name = "FILE.json")]
    pub export: Option<PathBuf>,
    /// Segments of the exported set.
    #[arg(long, default_value_t = 700)]
    pub segments: usize,
    /// Refit the BM stiffness to Greenwood's map before solving (on this mesh): `power-law`
    /// (`k = kC f_GW^kβ` through 200, 500, 1000, 2000, 5000 Hz) or `table` (a smooth correction
    /// from 20 frequencies, 100 Hz to 10 kHz).
    #[arg(long, value_enum)]
    pub calibrate: Option<CalibrateArg>,
    /// Passes of the calibration.
    #[arg(long, default_value_t = 3)]
    pub calibration_passes: usize,
    /// Solve in the time domain (the compressible fluid's wave equation, generalised-α): the
    /// travelling wave of `--tone`, `--click`, `--stimulus` or `--wav` at `--snapshots` (the
    /// paper's Fig. 4 with `--plots`), and for a tone its steady state against the frequency
    /// domain with the same damping.
    #[arg(long)]
    pub time_domain: bool,
    /// Time domain: a tone of this frequency (Hz), stapes displacement `Us` of `--config`
    /// (default 1 nm), raised-cosine onset `--onset`.
    #[arg(long, value_name = "HZ")]
    pub tone: Option<f64>,
    /// Time domain: a 100 µs condensation click at 0 s, of level `--level`.
    #[arg(long)]
    pub click: bool,
    /// Time domain: any stimulus of the stimulus module as JSON (`{"chirp": {...}}`, `{"noise":
    /// {...}}`, `{"two_tone": {...}}`, with the fields of `corti_model::stimulus::Stimulus`).
    #[arg(long, value_name = "FILE.json")]
    pub stimulus: Option<PathBuf>,
    /// Time domain: a WAV file (full scale 1 Pa, `--gain-db`), its first `--t-end` seconds.
    #[arg(long, value_name = "FILE.wav")]
    pub wav: Option<PathBuf>,
    /// Time domain: gain of the WAV file, dB.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub gain_db: f64,
    /// Time domain: level of the click, dB SPL peak-equivalent.
    #[arg(long, default_value_t = 80.0, allow_negative_numbers = true)]
    pub level: f64,
    /// Time domain: simulated time, s (a tone runs on past it until its envelope is steady).
    #[arg(long, default_value_t = 0.01, allow_negative_numbers = true)]
    pub t_end: f64,
    /// Time domain: times of the field snapshots, s (each in 0..=t_end; default a tenth, half
    /// and all of `--t-end`: 1, 5 and 10 ms as in the paper's Fig. 4).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub snapshots: Option<Vec<f64>>,
    /// Time domain: step, s (default 10 µs, or 50 steps per period of the stimulus's highest
    /// frequency above 2 kHz: a tone's, a chirp's end, the upper of two tones).
    #[arg(long, allow_negative_numbers = true)]
    pub dt: Option<f64>,
    /// Time domain: generalised-α's spectral radius at infinity (1: average acceleration, no
    /// numerical damping; 0..=1).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub spectral_radius: f64,
    /// Time domain: the BM's causal damping: `constant-q` (a generalised Maxwell body with the
    /// loss factor η from 50 Hz to 20 kHz, the stiffness exact at each place's CF), `viscous`
    /// (`η k / ω_CF`) or `none` (the discrete energy is then conserved).
    #[arg(long, value_enum, default_value_t = TimeDampingArg::ConstantQ)]
    pub damping: TimeDampingArg,
    /// Time domain: the tone's raised-cosine onset, s.
    #[arg(long, default_value_t = 2.5e-3, allow_negative_numbers = true)]
    pub onset: f64,
    /// Time domain: the longest a tone runs to reach its steady state (at least `--t-end`), s.
    #[arg(long, default_value_t = 0.3, allow_negative_numbers = true)]
    pub max_steady: f64,
}

/// `corti fe --time-domain --damping`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TimeDampingArg {
    /// A causal constant-Q body.
    ConstantQ,
    /// `b = η k / ω_CF`.
    Viscous,
    /// None.
    None,
}

/// `corti fe --calibrate`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CalibrateArg {
    /// Refit the two constants of the power law.
    PowerLaw,
    /// A tabulated stiffness with a smooth correction.
    Table,
}

/// `corti bench …`
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// The active model: both integrators, linear and Boltzmann MET, a tone and a click.
    Active(BenchArgs),
    /// The auditory-nerve stage: 100 channels of each fibre type, against real time.
    Neural(BenchNeuralArgs),
    /// The FE box model: assembly, ordering, factorisation and solve at three mesh sizes, and a
    /// 64-frequency sweep on all cores.
    Fe(BenchFeArgs),
    /// The node suite over DDS (run it in a private network namespace: `scripts/bench.sh`):
    /// end-to-end real-time factor, stapes → characteristic-place latency p50/p99.
    Pipeline(BenchPipelineArgs),
    /// iceoryx2 full-rate frames: delivered frames and bytes per second, drops.
    Frames(BenchFramesArgs),
    /// A soak of running nodes (`scripts/soak.sh` starts them in a private network namespace):
    /// noise through the three nodes for `--minutes`, a line a minute with each node's memory,
    /// the windows, gaps and latency.
    Soak(BenchSoakArgs),
}

/// The integrator names on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum IntegratorArg {
    /// Classical fourth-order Runge–Kutta (the reference).
    Rk4,
    /// Trapezoidal rule with the Boltzmann remainder by Adams–Bashforth 2 (the fast default).
    Trapezoidal,
}

impl From<IntegratorArg> for Integrator {
    fn from(a: IntegratorArg) -> Self {
        match a {
            IntegratorArg::Rk4 => Integrator::Rk4,
            IntegratorArg::Trapezoidal => Integrator::Trapezoidal,
        }
    }
}

/// `--precision`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PrecisionArg {
    /// f64 throughout (the model as specified).
    F64,
    /// The single-precision trapezoidal kernel (eight segments a SIMD group; within 1e-4 of
    /// f64, about twice as fast).
    F32,
}

impl From<PrecisionArg> for Precision {
    fn from(a: PrecisionArg) -> Self {
        match a {
            PrecisionArg::F64 => Precision::F64,
            PrecisionArg::F32 => Precision::F32,
        }
    }
}

/// Options shared by everything that builds a model.
#[derive(Debug, Clone, Args)]
pub struct ModelArgs {
    /// A JSON model configuration (`{"params": {...}, "met": "boltzmann", "integrator":
    /// "trapezoidal", "input": "acceleration"}`; missing keys take their defaults, unknown keys
    /// are errors). Replaces the other model options.
    #[arg(long, value_name = "FILE.json", conflicts_with_all = ["passive", "linear", "integrator", "precision", "threads", "segments", "dt"])]
    pub config: Option<PathBuf>,
    /// MET current off: the passive cochlea.
    #[arg(long, conflicts_with = "linear")]
    pub passive: bool,
    /// Small-signal (linear) MET instead of the Boltzmann.
    #[arg(long)]
    pub linear: bool,
    /// Time integrator (default trapezoidal; `corti dpoae`: rk4, whose emissions are converged
    /// at 10 µs where the trapezoidal rule's are within about 3 dB).
    #[arg(long, value_enum)]
    pub integrator: Option<IntegratorArg>,
    /// Number type of the trapezoidal kernel.
    #[arg(long, value_enum, default_value = "f64")]
    pub precision: PrecisionArg,
    /// Threads that step the model: 1, or 2 (the segments split between this thread and a
    /// worker, the pressure solve partitioned exactly; trapezoidal only).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2))]
    pub threads: u8,
    /// Number of segments N (8 to 20000).
    #[arg(long, default_value_t = 700)]
    pub segments: usize,
    /// Time step in seconds (> 0, <= 1e-3).
    #[arg(long, default_value_t = 1e-5, allow_negative_numbers = true)]
    pub dt: f64,
    /// An FE-derived BM parameter set (`corti fe --export`): the BM mechanics and fluid of the
    /// box replace the default maps (and, with a calibrated set, the OHC maps follow them);
    /// its segment count replaces `--segments`.
    #[arg(long, value_name = "FILE.json")]
    pub fe_params: Option<PathBuf>,
}

/// `corti simulate`.
#[derive(Debug, Clone, Args)]
pub struct SimulateArgs {
    /// Tone frequency in hertz.
    #[arg(long, value_name = "HZ", required_unless_present_any = ["figure", "wav", "bag"], allow_negative_numbers = true)]
    pub tone: Option<f64>,
    /// A hearing loss: the audiogram as pairs of frequency (Hz, 125–16000) and loss (dB HL,
    /// 0–120), e.g. `250:10,1000:20,4000:60`. The OHC gain along the cochlea is fitted so that
    /// the model's own threshold shifts match it (6–10 s); what the OHCs cannot account for is
    /// applied as inner-hair-cell loss in the neural drive. The split is printed (and in
    /// `--json`: `audiogram`, `hearing_loss`).
    #[arg(long, value_name = "HZ:DB,…")]
    pub audiogram: Option<String>,
    /// Play a WAV file instead (full scale = 1 Pa; see `--gain-db`, `--channel`,
    /// `--start-offset`; `--duration` 0 or absent: the whole file).
    #[arg(long, value_name = "FILE.wav", conflicts_with_all = ["tone", "figure", "bag"])]
    pub wav: Option<PathBuf>,
    /// Play the sound of a rosbag2 bag instead (a folder with metadata.yaml, or a .mcap or
    /// .db3 file; audio_common_msgs audio or corti_msgs StapesMotion).
    #[arg(long, value_name = "PATH", conflicts_with_all = ["tone", "figure"])]
    pub bag: Option<PathBuf>,
    /// Topic of `--bag` (default: the first audio topic).
    #[arg(long, value_name = "TOPIC", requires = "bag")]
    pub bag_topic: Option<String>,
    /// Gain of `--wav`, dB.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub gain_db: f64,
    /// Channel of `--wav` (0 = first).
    #[arg(long, default_value_t = 0)]
    pub channel: usize,
    /// Where to start in `--wav`, s.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub start_offset: f64,
    /// Tone level in dB SPL (amplitude; stapes velocity 2 nm/s at 0 dB).
    #[arg(long, value_name = "DB", default_value_t = 0.0, allow_negative_numbers = true)]
    pub level_db_spl: f64,
    /// Tone duration in seconds (default 0.025; 2.5 ms raised-cosine onset; amplitude over the
    /// last ~5 ms). With `--wav`: how much of the file (default: all of it).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Model options.
    #[command(flatten)]
    pub model: ModelArgs,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Write a PNG of the amplitude profile along the cochlea (tones only).
    #[arg(long, value_name = "FILE.png", conflicts_with_all = ["wav", "bag"])]
    pub plot: Option<PathBuf>,
    /// Write the profile as CSV (tones only).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["wav", "bag"])]
    pub csv: Option<PathBuf>,
    /// Draw a cochleagram of the run (tone, WAV or bag): the envelope of every segment over
    /// time, dB re its maximum, place and CF on the vertical axis.
    #[arg(long, value_name = "FILE.png")]
    pub cochleagram: Option<PathBuf>,
    /// Draw a neurogram of the run: the mean rate of the readout's 100 channels, one panel
    /// per fibre type (high, medium, low spontaneous rate), spikes/s.
    #[arg(long, value_name = "FILE.png")]
    pub neurogram: Option<PathBuf>,
    /// The displacement the cochleagram shows: `rl` (reticular lamina) or `bm` (basilar
    /// membrane).
    #[arg(long, value_enum, default_value = "rl")]
    pub envelope: crate::pictures::Envelope,
    /// Save the run's arrays as NumPy's .npz: time, place and CF axes, the RL and BM
    /// envelopes, the three fibre types' rates and the sound played (units in the names).
    #[arg(long, value_name = "FILE.npz")]
    pub save: Option<PathBuf>,
    /// The cochleagram's colour range below its maximum, dB (10 to 200).
    #[arg(long, value_name = "DB", default_value_t = 60.0, allow_negative_numbers = true)]
    pub dynamic_range_db: f64,
    /// Draw a figure of Liu & Neely (2010) instead (only 5).
    #[arg(long, value_name = "N", conflicts_with = "tone")]
    pub figure: Option<u32>,
    /// Output folder of `--figure`.
    #[arg(long, value_name = "DIR", default_value = "out")]
    pub out: PathBuf,
}

/// `corti stability`.
#[derive(Debug, Clone, Args)]
pub struct StabilityArgs {
    /// Model options.
    #[command(flatten)]
    pub model: ModelArgs,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}
