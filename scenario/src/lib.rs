//! The scenario schema: one TOML file describes a whole run.
//!
//! Every key has a default (the paper's setting), so a scenario only states what it changes.
//! Unknown keys are errors, and every number is checked (finite, in range) before any process
//! touches shared memory. Errors are one line naming the file, the key and what is allowed.
//!
//! Each key is documented once, by the doc comment of its field here; `configs/README.md` is
//! generated from these comments ([`docs::markdown`]) and a test fails when the two drift.
//!
//! This crate only describes runs: it never touches the bus, a file other than the one it is
//! asked to read, or a clock, and it depends on no rig crate but `model` (for the parameter
//! and signal types).

pub mod docs;
pub mod files;
pub mod toml_file;

use std::path::Path;

use model::{Derivatives, axes, sum_of_sines};
pub use model::{ModelParameters, Sine};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A scenario could not be used. `Display` is the one line a user sees.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{file}: cannot read: {cause}")]
    Read { file: String, cause: std::io::Error },
    #[error(
        "{file}: larger than {limit} bytes: not a rig TOML file (scenarios and sweep files are a few KiB)"
    )]
    TooLarge { file: String, limit: u64 },
    #[error("{file}{line}: {message}")]
    Parse {
        file: String,
        /// `:LINE` when known, else empty.
        line: String,
        message: String,
    },
    #[error("{file}: key `{key}`: {message}")]
    Invalid {
        file: String,
        key: String,
        message: String,
    },
}

/// How the plant paces the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// The plant waits for command k before integrating: a run is a pure function of the config.
    #[default]
    Lockstep,
    /// The plant ticks on absolute deadlines of the monotonic clock and holds the last command
    /// on a miss.
    Realtime,
}

impl Mode {
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Lockstep => "lockstep",
            Mode::Realtime => "realtime",
        }
    }
}

/// Numerical integrator of the plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Integrator {
    /// Explicit Euler from the state at the start of the tick, as in the paper.
    #[default]
    Euler,
    /// Classical Runge-Kutta 4 with the force held constant over the tick.
    Rk4,
}

/// The control laws the controller can run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
#[repr(u32)]
pub enum LawName {
    /// PD-type kinematic prescription through the rough model (paper section 4).
    Pd = 1,
    /// Smoothed variable structure / sliding mode.
    SlidingMode = 2,
    /// Adaptive Slotine-Li.
    SlotineLi = 3,
    /// Robust Fixed Point Transformation, per coordinate.
    #[default]
    Rfpt = 4,
    /// Robust Fixed Point Transformation, norm-based MIMO variant.
    RfptNorm = 5,
}

impl LawName {
    pub const ALL: [LawName; 5] = [
        LawName::Pd,
        LawName::SlidingMode,
        LawName::SlotineLi,
        LawName::Rfpt,
        LawName::RfptNorm,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            LawName::Pd => "pd",
            LawName::SlidingMode => "sliding-mode",
            LawName::SlotineLi => "slotine-li",
            LawName::Rfpt => "rfpt",
            LawName::RfptNorm => "rfpt-norm",
        }
    }

    pub fn from_id(id: u32) -> Option<LawName> {
        Self::ALL.into_iter().find(|l| *l as u32 == id)
    }

    pub fn from_name(name: &str) -> Option<LawName> {
        Self::ALL.into_iter().find(|l| l.as_str() == name)
    }
}

/// The nominal trajectory the controller tracks (default: the rig's reference motion).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct Trajectory {
    /// Constant part per axis [rad, m].
    #[serde(default, deserialize_with = "axes::deserialize")]
    pub offset: [f64; 2],
    /// Sine terms [rad, m; rad/s; rad].
    #[serde(default)]
    pub sines: Vec<Sine>,
}

impl Default for Trajectory {
    fn default() -> Self {
        Self {
            offset: [0.0, 1.0],
            sines: vec![Sine {
                amplitude: [1.0, 0.2],
                omega: [0.5, 1.0],
                phase: [0.0, 0.0],
            }],
        }
    }
}

impl Trajectory {
    /// Nominal position, velocity and acceleration at `t` [s].
    pub fn at(&self, t: f64) -> Derivatives {
        sum_of_sines(self.offset, &self.sines, t)
    }
}

/// Kind of external disturbance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum DisturbanceKind {
    /// No disturbance at all.
    None,
    /// `offset + Σ sines`.
    #[default]
    Sines,
}

/// External disturbance force, unknown to the controllers, held constant over each tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct Disturbance {
    /// Kind of disturbance.
    #[serde(default)]
    pub kind: DisturbanceKind,
    /// Constant part per axis [N m, N].
    #[serde(default, deserialize_with = "axes::deserialize")]
    pub offset: [f64; 2],
    /// Sine terms [N m, N; rad/s; rad].
    #[serde(default)]
    pub sines: Vec<Sine>,
}

impl Default for Disturbance {
    /// The rig's default disturbance `[100 sin(2t), 30 cos(3t)]`.
    fn default() -> Self {
        Self {
            kind: DisturbanceKind::Sines,
            offset: [0.0, 0.0],
            sines: vec![Sine {
                amplitude: [100.0, 30.0],
                omega: [2.0, 3.0],
                phase: [0.0, core::f64::consts::FRAC_PI_2],
            }],
        }
    }
}

impl Disturbance {
    pub const NONE: Disturbance = Disturbance {
        kind: DisturbanceKind::None,
        offset: [0.0, 0.0],
        sines: Vec::new(),
    };

    pub fn is_none(&self) -> bool {
        self.kind == DisturbanceKind::None
    }

    /// Disturbance force at `t` [s].
    pub fn at(&self, t: f64) -> [f64; 2] {
        match self.kind {
            DisturbanceKind::None => [0.0; 2],
            DisturbanceKind::Sines => sum_of_sines(self.offset, &self.sines, t).value,
        }
    }
}

/// The emulated plant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct PlantConfig {
    /// Numerical integrator of the plant.
    #[serde(default)]
    pub integrator: Integrator,
    /// Symmetric limit on the applied generalised force per axis [N m, N]; absent: none.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "axes::option"
    )]
    pub force_limit: Option<[f64; 2]>,
    /// Exact parameters of the emulated mechanics.
    #[serde(default = "exact")]
    pub parameters: ModelParameters,
    /// State at t = 0.
    #[serde(default)]
    pub initial: InitialState,
}

fn exact() -> ModelParameters {
    ModelParameters::EXACT
}
fn rough() -> ModelParameters {
    ModelParameters::ROUGH
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            integrator: Integrator::Euler,
            force_limit: None,
            parameters: ModelParameters::EXACT,
            initial: InitialState::default(),
        }
    }
}

/// Initial state of the plant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct InitialState {
    /// [rad, m]
    #[serde(deserialize_with = "axes::deserialize")]
    pub q: [f64; 2],
    /// [rad/s, m/s]
    #[serde(default, deserialize_with = "axes::deserialize")]
    pub qd: [f64; 2],
}

impl Default for InitialState {
    fn default() -> Self {
        Self {
            q: [0.0, 1.0],
            qd: [0.0, 0.0],
        }
    }
}

/// VS/SM parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct SlidingModeParameters {
    /// Width w of the smoothed sign `tanh(S/w)` [rad/s, m/s].
    pub width: f64,
    /// Relaxation gain K of `S' = -K tanh(S/w)` [rad/s², m/s²].
    pub gain: f64,
}

/// Slotine-Li parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct SlotineLiParameters {
    /// Damping gain K_D on the sliding surface [N m s, N s/m].
    pub kd: f64,
    /// Γ of the Lyapunov function (Γ = gamma I); the adaptation gain is Γ⁻¹.
    pub gamma: f64,
}

/// RFPT parameters (both variants).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RfptParameters {
    /// A [s²/rad, s²/m]: scales the response error inside tanh.
    pub a: f64,
    /// B [1]: size of the deformation, 0 < |B| ≤ 1.
    pub b: f64,
    /// K [rad/s², m/s²]: the false fixed point sits at r = -K.
    pub k: f64,
    /// Cycles at start-up with `r = a_des`, before there is a response to learn from.
    #[serde(default = "default_startup_cycles")]
    pub startup_cycles: u32,
    /// rfpt-norm only: below this |h| the deformation is not updated [rad/s², m/s²].
    #[serde(default = "default_epsilon")]
    pub epsilon: f64,
}

fn default_startup_cycles() -> u32 {
    10
}
fn default_epsilon() -> f64 {
    1e-9
}

/// The controller, its law and the model it believes in. Each law reads only its own table;
/// the others may be left out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct ControllerConfig {
    /// The control law.
    #[serde(default)]
    pub law: LawName,
    /// Λ of the error relaxation [1/s].
    #[serde(default = "default_lambda")]
    pub lambda: f64,
    /// The rough model the controller believes in.
    #[serde(default = "rough")]
    pub model: ModelParameters,
    #[serde(default = "default_sliding_mode")]
    pub sliding_mode: SlidingModeParameters,
    #[serde(default = "default_slotine_li")]
    pub slotine_li: SlotineLiParameters,
    #[serde(default = "default_rfpt")]
    pub rfpt: RfptParameters,
}

fn default_lambda() -> f64 {
    30.0
}
fn default_sliding_mode() -> SlidingModeParameters {
    SlidingModeParameters {
        width: 0.1,
        gain: 800.0,
    }
}
fn default_slotine_li() -> SlotineLiParameters {
    SlotineLiParameters {
        kd: 200.0,
        gamma: 0.05,
    }
}
fn default_rfpt() -> RfptParameters {
    RfptParameters {
        a: 1e-3,
        b: 0.8,
        k: -2000.0,
        startup_cycles: default_startup_cycles(),
        epsilon: default_epsilon(),
    }
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            law: LawName::default(),
            lambda: default_lambda(),
            model: ModelParameters::ROUGH,
            sliding_mode: default_sliding_mode(),
            slotine_li: default_slotine_li(),
            rfpt: default_rfpt(),
        }
    }
}

/// What a command beyond `plant.force-limit` does to the drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum OverLimit {
    /// The drive clamps it to the limit (as a drive's max torque does) and sets the saturated bit.
    #[default]
    Saturate,
    /// The drive refuses it: fault 0x8612 (reference limit), the command is not applied.
    Fault,
}

/// The drive's fault reaction (CiA 402 fault reaction option code, simplified).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum FaultReaction {
    /// Torque off at once: the axis coasts.
    #[default]
    ZeroTorque,
    /// A braking torque `-brake-gain * qd`, limited by `plant.force-limit`, for `reaction-time`.
    Brake,
}

/// The emulated drives: one CiA 402 state machine per axis, with the sync manager's watchdog.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct DriveConfig {
    /// Whether the drives start in `switch-on-disabled`, so that the controller must run the
    /// CiA 402 enable sequence first (three cycles without torque); false: they start in
    /// `operation-enabled`, as if enabled before tick 0 (the paper's setting).
    #[serde(default)]
    pub enable_sequence: bool,
    /// The watchdog: after this long without a command (consecutive missed cycles, rounded to
    /// ticks, at least one) the drives fault (0x8130) and stay faulted until a fault reset and
    /// a new enable sequence [s]. Only realtime runs can miss a command.
    #[serde(default = "default_watchdog")]
    pub watchdog: f64,
    /// What a command beyond `plant.force-limit` does.
    #[serde(default)]
    pub over_limit: OverLimit,
    /// The fault reaction, also used for a quick stop.
    #[serde(default)]
    pub fault_reaction: FaultReaction,
    /// Gain of the braking torque of `fault-reaction = "brake"` [N m s/rad, N s/m].
    #[serde(default = "default_brake_gain")]
    pub brake_gain: [f64; 2],
    /// How long the fault reaction (and a quick stop) lasts before the drive is in `fault`
    /// (`switch-on-disabled` after a quick stop) [s]; with `zero-torque` one cycle.
    #[serde(default = "default_reaction_time")]
    pub reaction_time: f64,
}

fn default_watchdog() -> f64 {
    0.010
}
fn default_brake_gain() -> [f64; 2] {
    [500.0, 50.0]
}
fn default_reaction_time() -> f64 {
    0.05
}

impl Default for DriveConfig {
    fn default() -> Self {
        Self {
            enable_sequence: false,
            watchdog: default_watchdog(),
            over_limit: OverLimit::Saturate,
            fault_reaction: FaultReaction::ZeroTorque,
            brake_gain: default_brake_gain(),
            reaction_time: default_reaction_time(),
        }
    }
}

/// How the drive measures the velocity it reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum VelocitySource {
    /// The plant's velocity (plus `velocity-noise`).
    #[default]
    Exact,
    /// The difference of two consecutive measured positions over one period, as a drive
    /// computes it from its encoder.
    EncoderDifference,
}

/// What the controller sees of the plant: encoders, noise, a transport delay. All off by
/// default; deterministic when on (the noise is seeded). The recording keeps both the true
/// state and what the controller saw.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct SensorConfig {
    /// Encoder resolution per axis: positions are rounded to whole counts [counts/rad,
    /// counts/m]; absent: exact positions.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub encoder_resolution: Option<[f64; 2]>,
    /// How the reported velocity is measured.
    #[serde(default)]
    pub velocity: VelocitySource,
    /// Standard deviation of Gaussian noise on the measured position, before quantisation
    /// [rad, m]; 0: none.
    #[serde(default)]
    pub position_noise: [f64; 2],
    /// Standard deviation of Gaussian noise on the reported velocity (`velocity = "exact"`)
    /// [rad/s, m/s]; 0: none.
    #[serde(default)]
    pub velocity_noise: [f64; 2],
    /// Seed of the noise generator: the same seed gives the same noise.
    #[serde(default)]
    pub seed: u32,
    /// Transport delay: state k carries the measurement of tick k - delay (of tick 0 before
    /// that) [ticks].
    #[serde(default)]
    pub delay: u32,
    /// Whether the drive reports the realised acceleration. false: it reports positions and
    /// velocities only, and the controller estimates the acceleration from the difference of
    /// two reported velocities.
    #[serde(default = "yes")]
    pub acceleration: bool,
}

/// Longest transport delay a scenario may ask for [ticks]; the sensors keep this many
/// measurements in a ring allocated before the loop.
pub const MAX_DELAY: u32 = 64;

fn yes() -> bool {
    true
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            encoder_resolution: None,
            velocity: VelocitySource::Exact,
            position_noise: [0.0; 2],
            velocity_noise: [0.0; 2],
            seed: 0,
            delay: 0,
            acceleration: true,
        }
    }
}

impl SensorConfig {
    /// Whether the controller sees exactly the plant's state.
    pub fn is_ideal(&self) -> bool {
        *self == Self::default()
    }
}

/// How the realtime loops wait for their input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum WaitStrategy {
    /// Poll the subscriber in a busy loop (costs a core per waiting process).
    Spin,
    /// Block on an iceoryx2 event the peer notifies after each publish.
    Event,
    /// Spin for `spin` seconds, then block on the event.
    #[default]
    Hybrid,
}

impl WaitStrategy {
    pub const ALL: [WaitStrategy; 3] = [
        WaitStrategy::Spin,
        WaitStrategy::Event,
        WaitStrategy::Hybrid,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            WaitStrategy::Spin => "spin",
            WaitStrategy::Event => "event",
            WaitStrategy::Hybrid => "hybrid",
        }
    }
}

/// Pacing in `mode = "realtime"` (ignored in lockstep).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RealtimeConfig {
    /// How long after publishing state k the plant waits for command k, as a fraction of the
    /// period. Later commands are discarded and the last one is held.
    #[serde(default = "default_deadline")]
    pub command_deadline: f64,
    /// How long before each deadline the loops stop sleeping and spin [s].
    #[serde(default = "default_spin")]
    pub spin: f64,
    /// `SCHED_FIFO` priority (1-99) of the plant and controller loops; 0 keeps normal
    /// scheduling. Without the permission to raise it, the processes warn and go on.
    #[serde(default = "default_priority")]
    pub priority: u8,
    /// How the plant waits for a command and the controller for a state.
    #[serde(default)]
    pub wait: WaitStrategy,
    /// CPU the plant's loop is pinned to; absent: not pinned. Where not permitted the plant
    /// warns and goes on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant_cpu: Option<u16>,
    /// CPU the controller's loop is pinned to; absent: not pinned.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller_cpu: Option<u16>,
    /// Lock the plant's and controller's memory (`mlockall`) so that no page fault delays a
    /// tick; where not permitted they warn and go on.
    #[serde(default = "yes")]
    pub lock_memory: bool,
}

fn default_priority() -> u8 {
    50
}

fn default_deadline() -> f64 {
    0.5
}
fn default_spin() -> f64 {
    200e-6
}

impl Default for RealtimeConfig {
    fn default() -> Self {
        Self {
            command_deadline: default_deadline(),
            spin: default_spin(),
            priority: default_priority(),
            wait: WaitStrategy::default(),
            plant_cpu: None,
            controller_cpu: None,
            lock_memory: true,
        }
    }
}

/// What the rig sends to viewers (Foxglove, Lichtblick): the 3D scene channels of every
/// recording and the live view.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct ViewerConfig {
    /// Rate of the 3D scene channels (`/tf`, `/scene`, `/scene/nominal`) and of every channel
    /// the live view serves [Hz]: a message every round(1 / (rate · period)) ticks, on logical
    /// time, so recordings stay deterministic; at most one per tick.
    #[serde(default = "default_viewer_rate")]
    pub rate: f64,
}

fn default_viewer_rate() -> f64 {
    50.0
}

impl Default for ViewerConfig {
    fn default() -> Self {
        Self {
            rate: default_viewer_rate(),
        }
    }
}

impl ViewerConfig {
    /// Ticks between two viewer messages for a run with this `period` [s]: at least 1.
    pub fn every(&self, period: f64) -> u64 {
        ((1.0 / (self.rate * period)).round() as u64).max(1)
    }
}

/// What the recording must hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RecordingConfig {
    /// Whether a recording that lost samples fails the run (exit code 1 from `rig-recorder`
    /// and `rig run`). In lockstep nothing can be lost (the bus holds the plant back until the
    /// recorder has taken its samples), and a loss there fails the run whatever this says. In
    /// realtime a recorder that falls more than 4096 samples behind loses the oldest: they are
    /// counted, recorded as `gap` events on `/rig/events` and printed by `rig run`, and fail the
    /// run only when this is true.
    #[serde(default)]
    pub lossless: bool,
}

/// A whole run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct Scenario {
    /// Short name, shown in reports.
    #[serde(default)]
    pub name: String,
    /// One sentence on what the scenario is for.
    #[serde(default)]
    pub description: String,
    /// Tick period [s].
    #[serde(default = "default_period")]
    pub period: f64,
    /// Run length [s]; the run has `duration / period` ticks after tick 0.
    #[serde(default = "default_duration")]
    pub duration: f64,
    /// How the plant paces the run.
    #[serde(default)]
    pub mode: Mode,
    #[serde(default)]
    pub plant: PlantConfig,
    #[serde(default)]
    pub trajectory: Trajectory,
    #[serde(default)]
    pub disturbance: Disturbance,
    #[serde(default)]
    pub controller: ControllerConfig,
    #[serde(default)]
    pub realtime: RealtimeConfig,
    #[serde(default)]
    pub drive: DriveConfig,
    #[serde(default)]
    pub sensors: SensorConfig,
    #[serde(default)]
    pub recording: RecordingConfig,
    #[serde(default)]
    pub viewer: ViewerConfig,
}

fn default_period() -> f64 {
    1e-3
}
fn default_duration() -> f64 {
    10.0
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            name: String::new(),
            description: String::new(),
            period: default_period(),
            duration: default_duration(),
            mode: Mode::default(),
            plant: PlantConfig::default(),
            trajectory: Trajectory::default(),
            disturbance: Disturbance::default(),
            controller: ControllerConfig::default(),
            realtime: RealtimeConfig::default(),
            drive: DriveConfig::default(),
            sensors: SensorConfig::default(),
            recording: RecordingConfig::default(),
            viewer: ViewerConfig::default(),
        }
    }
}

/// Longest run a scenario may ask for, in ticks (about 11.6 days at 1 ms).
pub const MAX_TICKS: u64 = 1_000_000_000;

/// Largest amplitude of a nominal trajectory's sine [rad, m]: a million radians or metres is
/// far beyond any motion the rig models, and keeps every nominal value, and the controller's
/// arithmetic on it, finite.
pub const MAX_TRAJECTORY_AMPLITUDE: f64 = 1e6;

impl Scenario {
    /// Reads and validates a scenario file (through [`toml_file::read`]: a regular file of at
    /// most [`toml_file::MAX_TOML_BYTES`], in UTF-8).
    pub fn load(path: &Path) -> Result<Scenario, ConfigError> {
        Self::from_toml(&toml_file::read(path)?, &path.display().to_string())
    }

    /// Parses and validates scenario text; `file` names it in errors.
    pub fn from_toml(text: &str, file: &str) -> Result<Scenario, ConfigError> {
        let scenario: Scenario = toml_file::parse(text, file)?;
        scenario.validate(file)?;
        Ok(scenario)
    }

    /// The scenario as TOML, exactly as it would be read back.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scenario always serialises")
    }

    /// Number of ticks after tick 0: the run publishes states 0..=ticks.
    pub fn ticks(&self) -> u64 {
        (self.duration / self.period).round() as u64
    }

    /// The watchdog in cycles: at least one.
    pub fn watchdog_ticks(&self) -> u32 {
        ((self.drive.watchdog / self.period).round() as u32).max(1)
    }

    /// Ticks of the fault reaction (and of a quick stop): at least one.
    pub fn reaction_ticks(&self) -> u32 {
        match self.drive.fault_reaction {
            FaultReaction::ZeroTorque => 1,
            FaultReaction::Brake => {
                ((self.drive.reaction_time / self.period).round() as u32).max(1)
            }
        }
    }

    /// A hash of the scenario as run (FNV-1a of its canonical TOML): two processes agree on a
    /// scenario when their hashes are equal.
    pub fn hash(&self) -> u64 {
        fnv1a(self.to_toml().as_bytes())
    }

    /// The first key, in the schema's order, whose value differs from `other`'s:
    /// `(key, mine, theirs)` with the values as TOML.
    pub fn first_difference(&self, other: &Scenario) -> Option<(String, String, String)> {
        let a = toml::Value::try_from(self).ok()?;
        let b = toml::Value::try_from(other).ok()?;
        first_difference("", &a, &b)
    }

    /// Whether a lost sample fails the run: always in lockstep, in realtime when asked for.
    pub fn lossless_recording(&self) -> bool {
        self.mode == Mode::Lockstep || self.recording.lossless
    }

    /// Logical time of tick `k` [s].
    pub fn time_of(&self, tick: u64) -> f64 {
        tick as f64 * self.period
    }

    /// Checks every number; the first problem found is returned.
    pub fn validate(&self, file: &str) -> Result<(), ConfigError> {
        let mut v = Validator::new(file);
        self.check(&mut v);
        v.first.map_or(Ok(()), Err)
    }

    /// What each key allows, as the validator checks it: `(key, rule)` in check order, with
    /// array indices written `[n]`. The documentation shows these, so it cannot disagree with
    /// the checks.
    pub fn rules() -> Vec<(String, String)> {
        let mut s = Scenario::default();
        // Optional parts are checked only when present: make them present.
        s.plant.force_limit = Some([1.0, 1.0]);
        s.sensors.encoder_resolution = Some([1.0, 1.0]);
        s.realtime.plant_cpu = Some(0);
        s.trajectory.sines = Trajectory::default().sines;
        let mut v = Validator::new("");
        s.check(&mut v);
        let mut rules: Vec<(String, String)> = Vec::new();
        for (key, rule) in v.rules {
            if !rules.iter().any(|(k, r)| *k == key && *r == rule) {
                rules.push((key, rule));
            }
        }
        rules
    }

    fn check(&self, v: &mut Validator) {
        v.range("period", self.period, 1e-6, 1.0, "1e-6 to 1");
        v.positive("duration", self.duration);
        v.rule("duration", &format!("at most {MAX_TICKS} ticks"));
        if self.period > 0.0 && (self.duration / self.period).round() > MAX_TICKS as f64 {
            v.fail("duration", format!("asks for more than {MAX_TICKS} ticks"));
        }
        v.parameters("plant.parameters", &self.plant.parameters);
        v.parameters("controller.model", &self.controller.model);
        if let Some(limit) = self.plant.force_limit {
            for (i, x) in limit.iter().enumerate() {
                v.positive(&format!("plant.force-limit[{i}]"), *x);
            }
        }
        for (name, xs) in [
            ("plant.initial.q", self.plant.initial.q),
            ("plant.initial.qd", self.plant.initial.qd),
            ("trajectory.offset", self.trajectory.offset),
            ("disturbance.offset", self.disturbance.offset),
        ] {
            for (i, x) in xs.iter().enumerate() {
                v.finite(&format!("{name}[{i}]"), *x);
            }
        }
        v.sines("trajectory.sines", &self.trajectory.sines);
        v.trajectory(&self.trajectory.sines, self.period);
        v.sines("disturbance.sines", &self.disturbance.sines);
        let c = &self.controller;
        v.positive("controller.lambda", c.lambda);
        v.positive("controller.sliding-mode.width", c.sliding_mode.width);
        v.positive("controller.sliding-mode.gain", c.sliding_mode.gain);
        v.positive("controller.slotine-li.kd", c.slotine_li.kd);
        v.positive("controller.slotine-li.gamma", c.slotine_li.gamma);
        v.rfpt(c, &self.plant.parameters, self.plant.initial.q[1]);
        v.range(
            "realtime.command-deadline",
            self.realtime.command_deadline,
            0.01,
            0.99,
            "a fraction of the period from 0.01 to 0.99",
        );
        v.range(
            "realtime.spin",
            self.realtime.spin,
            0.0,
            self.period,
            "seconds from 0 to one period",
        );
        for (key, cpu) in [
            ("realtime.plant-cpu", self.realtime.plant_cpu),
            ("realtime.controller-cpu", self.realtime.controller_cpu),
        ] {
            v.rule(key, "a CPU number from 0 to 1023");
            if let Some(cpu) = cpu
                && cpu > 1023
            {
                v.fail(
                    key,
                    format!("is {cpu}; allowed: a CPU number from 0 to 1023"),
                );
            }
        }
        let d = &self.drive;
        v.range(
            "drive.watchdog",
            d.watchdog,
            1e-6,
            10.0,
            "seconds from 1e-6 to 10 (rounded to ticks, at least one)",
        );
        for (i, g) in d.brake_gain.iter().enumerate() {
            v.range(&format!("drive.brake-gain[{i}]"), *g, 0.0, 1e9, ">= 0");
        }
        v.range(
            "drive.reaction-time",
            d.reaction_time,
            0.0,
            10.0,
            "seconds from 0 to 10",
        );
        let s = &self.sensors;
        if let Some(res) = s.encoder_resolution {
            for (i, r) in res.iter().enumerate() {
                v.range(
                    &format!("sensors.encoder-resolution[{i}]"),
                    *r,
                    1e-3,
                    1e12,
                    "counts per unit from 1e-3 to 1e12",
                );
            }
        }
        for (name, xs) in [
            ("sensors.position-noise", s.position_noise),
            ("sensors.velocity-noise", s.velocity_noise),
        ] {
            for (i, x) in xs.iter().enumerate() {
                v.range(&format!("{name}[{i}]"), *x, 0.0, 1e6, ">= 0");
            }
        }
        v.rule("sensors.delay", &format!("0 to {MAX_DELAY} ticks"));
        if s.delay > MAX_DELAY {
            v.fail(
                "sensors.delay",
                format!("is {}; allowed: 0 to {MAX_DELAY} ticks", s.delay),
            );
        }
        v.positive("viewer.rate", self.viewer.rate);
        v.rule("viewer.rate", "above 1 / period: one message per tick");
        v.rule("realtime.priority", "0 (normal scheduling) to 99");
        if self.realtime.priority > 99 {
            v.fail(
                "realtime.priority",
                format!(
                    "is {}; allowed: 0 (normal scheduling) to 99",
                    self.realtime.priority
                ),
            );
        }
    }
}

/// FNV-1a, 64 bit: a stable hash without a dependency.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

fn first_difference(
    prefix: &str,
    a: &toml::Value,
    b: &toml::Value,
) -> Option<(String, String, String)> {
    use toml::Value;
    let show = |v: Option<&Value>| v.map_or("(absent)".to_string(), |v| v.to_string());
    match (a, b) {
        (Value::Table(ta), Value::Table(tb)) => {
            let mut keys: Vec<&String> = ta.keys().collect();
            keys.extend(tb.keys().filter(|k| !ta.contains_key(*k)));
            for k in keys {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                match (ta.get(k), tb.get(k)) {
                    (Some(x), Some(y)) => {
                        if let Some(d) = first_difference(&key, x, y) {
                            return Some(d);
                        }
                    }
                    (x, y) => return Some((key, show(x), show(y))),
                }
            }
            None
        }
        _ if a == b => None,
        _ => Some((prefix.to_string(), a.to_string(), b.to_string())),
    }
}

/// Checks values key by key: keeps the first failure (one line naming the file and the key)
/// and every rule checked, for the documentation. Sweep files use it too.
#[derive(Debug)]
pub struct Validator<'a> {
    file: &'a str,
    /// The first failure.
    pub first: Option<ConfigError>,
    /// Every rule checked, `(key, rule)`, for the documentation.
    pub rules: Vec<(String, String)>,
}

impl<'a> Validator<'a> {
    pub fn new(file: &'a str) -> Self {
        Self {
            file,
            first: None,
            rules: Vec::new(),
        }
    }

    /// Notes what `key` allows; indices become `[n]` so one rule covers an array.
    pub fn rule(&mut self, key: &str, rule: &str) {
        let mut general = String::with_capacity(key.len());
        let mut in_index = false;
        for c in key.chars() {
            match c {
                '[' => {
                    in_index = true;
                    general.push_str("[n]");
                }
                ']' => in_index = false,
                _ if !in_index => general.push(c),
                _ => {}
            }
        }
        // A per-axis array's own key has no `[n]` suffix in the documentation.
        let general = general
            .strip_suffix("[n]")
            .map_or(general.clone(), str::to_string);
        self.rules.push((general, rule.to_string()));
    }

    pub fn fail(&mut self, key: &str, message: String) {
        if self.first.is_none() {
            self.first = Some(ConfigError::Invalid {
                file: self.file.to_string(),
                key: key.to_string(),
                message,
            });
        }
    }

    pub fn finite(&mut self, key: &str, x: f64) -> bool {
        self.rule(key, "finite");
        self.is_finite(key, x)
    }

    fn is_finite(&mut self, key: &str, x: f64) -> bool {
        if !x.is_finite() {
            self.fail(key, format!("is {x}; must be a finite number"));
            return false;
        }
        true
    }

    pub fn positive(&mut self, key: &str, x: f64) {
        self.rule(key, "> 0");
        if self.is_finite(key, x) && x <= 0.0 {
            self.fail(key, format!("is {x}; must be greater than 0"));
        }
    }

    pub fn non_negative(&mut self, key: &str, x: f64) {
        self.rule(key, ">= 0");
        if self.is_finite(key, x) && x < 0.0 {
            self.fail(key, format!("is {x}; must be 0 or more"));
        }
    }

    pub fn range(&mut self, key: &str, x: f64, lo: f64, hi: f64, allowed: &str) {
        self.rule(key, allowed);
        if self.is_finite(key, x) && !(lo..=hi).contains(&x) {
            self.fail(key, format!("is {x}; allowed: {allowed}"));
        }
    }

    fn parameters(&mut self, prefix: &str, p: &ModelParameters) {
        self.positive(&format!("{prefix}.inertia"), p.inertia);
        self.positive(&format!("{prefix}.mass"), p.mass);
        self.positive(&format!("{prefix}.spring-stiffness"), p.spring_stiffness);
        self.finite(
            &format!("{prefix}.spring-rest-length"),
            p.spring_rest_length,
        );
        self.finite(&format!("{prefix}.gravity"), p.gravity);
    }

    fn sines(&mut self, prefix: &str, sines: &[Sine]) {
        for (n, s) in sines.iter().enumerate() {
            for i in 0..2 {
                self.finite(&format!("{prefix}[{n}].amplitude[{i}]"), s.amplitude[i]);
                self.finite(&format!("{prefix}[{n}].omega[{i}]"), s.omega[i]);
                self.finite(&format!("{prefix}[{n}].phase[{i}]"), s.phase[i]);
            }
        }
    }

    /// A nominal trajectory the controller can track: amplitudes up to
    /// [`MAX_TRAJECTORY_AMPLITUDE`], and frequencies up to half the tick rate (`π / period`),
    /// above which the ticks see an alias of the sine, not the sine.
    fn trajectory(&mut self, sines: &[Sine], period: f64) {
        let nyquist = core::f64::consts::PI / period;
        for (n, s) in sines.iter().enumerate() {
            for i in 0..2 {
                self.range(
                    &format!("trajectory.sines[{n}].amplitude[{i}]"),
                    s.amplitude[i],
                    -MAX_TRAJECTORY_AMPLITUDE,
                    MAX_TRAJECTORY_AMPLITUDE,
                    &format!("from -{MAX_TRAJECTORY_AMPLITUDE:e} to {MAX_TRAJECTORY_AMPLITUDE:e}"),
                );
                let key = format!("trajectory.sines[{n}].omega[{i}]");
                self.rule(&key, "|omega| at most π / period (half the tick rate)");
                if s.omega[i].is_finite() && period > 0.0 && s.omega[i].abs() > nyquist {
                    self.fail(
                        &key,
                        format!(
                            "is {}; allowed: |omega| at most π / period = {nyquist} rad/s (half the tick rate)",
                            s.omega[i]
                        ),
                    );
                }
            }
        }
    }

    /// RFPT contracts near its proper fixed point only if `-2 < K A B f' < 0`, with
    /// `f' = H⁻¹ H^` the plant's response to the deformed acceleration (control.md).
    fn rfpt(&mut self, c: &ControllerConfig, exact: &ModelParameters, q2: f64) {
        let p = &c.rfpt;
        self.finite("controller.rfpt.a", p.a);
        self.finite("controller.rfpt.k", p.k);
        self.positive("controller.rfpt.epsilon", p.epsilon);
        self.rule("controller.rfpt.a", "not 0");
        self.rule("controller.rfpt.b", "0 < |B| <= 1");
        self.rule(
            "controller.rfpt.k",
            "not 0; for rfpt and rfpt-norm, -2 < K A B f' < 0 on both axes, with f' = H⁻¹ H^ of the exact and rough models at the initial q2",
        );
        if self.finite("controller.rfpt.b", p.b) && (p.b == 0.0 || p.b.abs() > 1.0) {
            self.fail(
                "controller.rfpt.b",
                format!(
                    "is {}; must satisfy 0 < |B| <= 1 (B = 0 never deforms)",
                    p.b
                ),
            );
        }
        if p.a == 0.0 {
            self.fail(
                "controller.rfpt.a",
                "is 0; the map would never deform".into(),
            );
        }
        if p.k == 0.0 {
            self.fail(
                "controller.rfpt.k",
                "is 0; the false fixed point -K would coincide with rest".into(),
            );
        }
        if !matches!(c.law, LawName::Rfpt | LawName::RfptNorm) || self.first.is_some() {
            return;
        }
        let rough = &c.model;
        let slope = [
            (rough.inertia + rough.mass * q2 * q2) / (exact.inertia + exact.mass * q2 * q2),
            rough.mass / exact.mass,
        ];
        for (axis, f) in slope.iter().enumerate() {
            let gain = p.k * p.a * p.b * f;
            if !(-2.0 < gain && gain < 0.0) {
                self.fail(
                    "controller.rfpt.k",
                    format!(
                        "K A B f' = {gain:.4} on axis {} (f' = {f:.4} from the exact and rough models); \
                         the map contracts only for -2 < K A B f' < 0: choose K with the sign opposite to A B and |K A B f'| < 2",
                        axis + 1
                    ),
                );
                return;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_file_is_the_paper_default() {
        let s = Scenario::from_toml("", "empty.toml").unwrap();
        assert_eq!(s, Scenario::default());
        assert_eq!(s.ticks(), 10_000);
    }

    #[test]
    fn round_trips_through_toml_exactly() {
        let mut s = Scenario {
            period: 0.1 + 0.2, // not representable in few digits
            ..Scenario::default()
        };
        s.disturbance.sines[0].phase[1] = core::f64::consts::FRAC_PI_2;
        let back = Scenario::from_toml(&s.to_toml(), "rt.toml").unwrap();
        assert_eq!(back, s);
    }

    fn err(text: &str) -> String {
        Scenario::from_toml(text, "x.toml").unwrap_err().to_string()
    }

    #[test]
    fn unknown_key_names_file_and_key() {
        let e = err("[plant]\nmas = 3\n");
        assert!(e.starts_with("x.toml:2:"), "{e}");
        assert!(e.contains("mas"), "{e}");
        assert!(!e.contains('\n'));
    }

    #[test]
    fn wrong_type_names_the_key() {
        let e = err("[controller]\nlambda = \"fast\"\n");
        assert!(e.contains("controller.lambda"), "{e}");
    }

    #[test]
    fn negative_mass_and_nan_are_rejected() {
        let e = err(
            "[plant.parameters]\ninertia = 50\nmass = -5\nspring-stiffness = 50\nspring-rest-length = 1\ngravity = 9.81\n",
        );
        assert!(
            e.contains("plant.parameters.mass") && e.contains("greater than 0"),
            "{e}"
        );
        let e = err("period = nan\n");
        assert!(e.contains("`period`") && e.contains("finite"), "{e}");
        let e = err("period = -0.001\n");
        assert!(e.contains("`period`"), "{e}");
    }

    /// Per-axis arrays have exactly two elements; a longer one was silently cut to two.
    #[test]
    fn per_axis_arrays_of_another_length_are_refused_naming_the_key() {
        for (text, key) in [
            ("[plant.initial]\nq = [0.0, 1.0, 2.0]\n", "plant.initial.q"),
            (
                "[plant.initial]\nq = [0.0, 1.0]\nqd = [0.0]\n",
                "plant.initial.qd",
            ),
            (
                "[plant]\nforce-limit = [1.0, 2.0, 3.0]\n",
                "plant.force-limit",
            ),
            ("[trajectory]\noffset = [0, 1, 2]\n", "trajectory.offset"),
            (
                "[disturbance]\nsines = [{ amplitude = [1, 2, 3], omega = [1, 1] }]\n",
                "disturbance.sines[0].amplitude",
            ),
        ] {
            let e = err(text);
            assert!(
                e.contains(&format!("`{key}`")) && e.contains("an array of 2 numbers"),
                "{text}: {e}"
            );
            assert!(!e.contains('\n'), "{e}");
        }
    }

    #[test]
    fn a_missing_value_is_named_as_such() {
        let e = err("[controller]\nlambda =\n");
        assert_eq!(
            e,
            "x.toml:2: key `controller.lambda` has no value after `=`"
        );
        let e = err("duration =   # seconds\n");
        assert!(e.contains("key `duration` has no value"), "{e}");
    }

    #[test]
    fn an_oversized_file_or_a_device_is_refused_without_reading_it_whole() {
        let e = Scenario::load(Path::new("/dev/zero"))
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "/dev/zero: cannot read: is a character device, not a regular file"
        );
        let dir = std::env::temp_dir().join(format!("hilrig-scenario-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let big = dir.join("big.toml");
        std::fs::write(&big, "# padding\n".repeat(120_000)).unwrap();
        let e = Scenario::load(&big).unwrap_err().to_string();
        assert!(e.contains("big.toml: larger than"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn an_absurd_trajectory_is_refused_naming_the_key() {
        let sine = |a: &str, w: &str| {
            format!("[trajectory]\nsines = [{{ amplitude = [0.5, {a}], omega = [1.0, {w}] }}]\n")
        };
        let e = err(&sine("-2.5e150", "1.0"));
        assert!(
            e.contains("trajectory.sines[0].amplitude[1]") && e.contains("1e6"),
            "{e}"
        );
        // 1 ms ticks: up to π / 0.001 = 3141.6 rad/s.
        let e = err(&sine("0.1", "-4000"));
        assert!(
            e.contains("trajectory.sines[0].omega[1]") && e.contains("half the tick rate"),
            "{e}"
        );
        Scenario::from_toml(&sine("1e6", "3141"), "x.toml").unwrap();
        // A disturbance is a force, of any finite size.
        Scenario::from_toml(
            "[disturbance]\nsines = [{ amplitude = [1e200, 0], omega = [1, 1] }]\n",
            "x.toml",
        )
        .unwrap();
    }

    #[test]
    fn realtime_priority_is_a_posix_priority() {
        let e = err("[realtime]\npriority = 120\n");
        assert!(e.contains("realtime.priority") && e.contains("99"), "{e}");
    }

    #[test]
    fn viewer_rate_is_whole_ticks_of_logical_time() {
        let s = Scenario::default();
        assert_eq!(s.viewer.every(s.period), 20, "50 Hz at 1 ms");
        let s = Scenario::from_toml("period = 0.003\n[viewer]\nrate = 50.0\n", "x").unwrap();
        assert_eq!(s.viewer.every(s.period), 7, "round(6.67)");
        let s = Scenario::from_toml("period = 0.01\n[viewer]\nrate = 100.0\n", "x").unwrap();
        assert_eq!(s.viewer.every(s.period), 1);
        let s = Scenario::from_toml("period = 0.01\n[viewer]\nrate = 500.0\n", "x").unwrap();
        assert_eq!(s.viewer.every(s.period), 1, "at most one per tick");
        let e = err("[viewer]\nrate = 0.0\n");
        assert!(e.contains("viewer.rate"), "{e}");
    }

    #[test]
    fn unknown_law_lists_the_known_ones() {
        let e = err("[controller]\nlaw = \"lqr\"\n");
        for law in LawName::ALL {
            assert!(e.contains(law.as_str()), "{e}");
        }
    }

    #[test]
    fn rfpt_with_expanding_k_is_rejected() {
        let e = err("[controller.rfpt]\na = 1e-3\nb = 0.8\nk = 2000\n");
        assert!(
            e.contains("controller.rfpt.k") && e.contains("contracts"),
            "{e}"
        );
        let e = err("[controller.rfpt]\na = 1e-3\nb = 0\nk = -2000\n");
        assert!(e.contains("controller.rfpt.b"), "{e}");
        // The same K is fine for a law that does not use it.
        Scenario::from_toml(
            "[controller]\nlaw = \"pd\"\n[controller.rfpt]\na = 1e-3\nb = 0.8\nk = 2000\n",
            "x",
        )
        .unwrap();
    }

    #[test]
    fn the_first_differing_key_is_named() {
        let a = Scenario::default();
        let mut b = a.clone();
        assert_eq!(a.first_difference(&b), None);
        assert_eq!(a.hash(), b.hash());
        b.controller.law = LawName::Pd;
        b.realtime.priority = 3;
        assert_ne!(a.hash(), b.hash());
        let (key, mine, theirs) = a.first_difference(&b).unwrap();
        assert_eq!(key, "controller.law");
        assert_eq!((mine.as_str(), theirs.as_str()), ("\"rfpt\"", "\"pd\""));
        let mut c = a.clone();
        c.plant.force_limit = Some([1.0, 2.0]);
        assert_eq!(a.first_difference(&c).unwrap().0, "plant.force-limit");
    }

    #[test]
    fn drive_and_sensor_keys_are_checked() {
        let e = err("[drive]\nwatchdog = 0\n");
        assert!(e.contains("drive.watchdog"), "{e}");
        let e = err("[sensors]\ndelay = 65\n");
        assert!(e.contains("sensors.delay") && e.contains("64"), "{e}");
        let e = err("[sensors]\nposition-noise = [-1.0, 0.0]\n");
        assert!(e.contains("sensors.position-noise[0]"), "{e}");
        let s = Scenario::from_toml("[drive]\nwatchdog = 0.0104\n", "x").unwrap();
        assert_eq!(s.watchdog_ticks(), 10);
        assert!(Scenario::default().sensors.is_ideal());
    }

    #[test]
    fn sines_have_the_right_derivatives() {
        let s = Trajectory::default();
        let (t, h) = (1.3, 1e-5);
        let d = s.at(t);
        let (a, b) = (s.at(t - h), s.at(t + h));
        for i in 0..2 {
            assert!(((b.value[i] - a.value[i]) / (2.0 * h) - d.rate[i]).abs() < 1e-8);
            assert!(((b.rate[i] - a.rate[i]) / (2.0 * h) - d.acceleration[i]).abs() < 1e-8);
        }
    }
}
