// The wire types. Not a module of its own: bus/build.rs copies this file to OUT_DIR with each
// `type_name` completed by the hash of the type's layout, and `wire.rs` includes the copy.
// Change a field, and the name changes with it: peers of the old build get `IncompatibleTypes`.
// Bump the version in the name too when a change is deliberate, so that a human sees it.
// (`ZeroCopySend` and zerocopy's derives, which check that no padding exists, come from
// `wire.rs`'s imports.) A type with a `tick: u64` field is a
// `wire::Sample` (the script implements it) and must implement `Default`.

/// The plant's state at tick `k` (the cycle counter), published at `t_k = k * period`.
///
/// `q`, `qd` are the true state at `t_k`; `qdd`, `force`, `disturbance` describe the interval
/// `[t_(k-1), t_k)` that led to it (all zero for `k = 0`). The `*_measured` fields are what the
/// drive reports and the controller uses: equal to the true values unless the scenario's
/// sensors quantise, add noise or delay. The drive words are per axis.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, IntoBytes, FromBytes, Immutable, KnownLayout)]
#[repr(C)]
#[type_name("hilrig::PlantStateV2")]
pub struct PlantStateV2 {
    pub tick: u64,
    /// Generalised coordinates: wheel angle [rad], radial position [m].
    pub q: [f64; 2],
    /// Their rates [rad/s, m/s].
    pub qd: [f64; 2],
    /// Acceleration realised over the previous interval [rad/s², m/s²].
    pub qdd: [f64; 2],
    /// Generalised force actually applied over the previous interval, after the drive [N m, N].
    pub force: [f64; 2],
    /// External disturbance applied over the previous interval [N m, N].
    pub disturbance: [f64; 2],
    /// Position the drive reports [rad, m].
    pub q_measured: [f64; 2],
    /// Velocity the drive reports [rad/s, m/s].
    pub qd_measured: [f64; 2],
    /// Acceleration the drive reports; 0 with [`status::NO_ACCELERATION`] [rad/s², m/s²].
    pub qdd_measured: [f64; 2],
    /// Tick of the command applied over the previous interval ([`NO_COMMAND`] if none).
    pub applied_command: u64,
    /// Commands that missed their deadline so far (the last command was held instead).
    pub missed_commands: u64,
    /// Commands that arrived after their deadline so far (discarded).
    pub late_commands: u64,
    /// When this state was published [ns, monotonic clock]; never part of deterministic channels.
    pub published_ns: u64,
    /// When this state was scheduled for [ns, monotonic clock] (realtime); equal to
    /// `published_ns` in lockstep.
    pub scheduled_ns: u64,
    /// [`status`] bits.
    pub status: u32,
    /// The watchdog's count: consecutive cycles without a command, up to this state.
    pub watchdog: u32,
    /// CiA 402 statusword per axis ([`crate::cia402::statusword`]).
    pub statusword: [u16; 2],
    /// CiA 402 error code per axis, 0 when none ([`crate::cia402::error_code`]).
    pub error_code: [u16; 2],
    /// The drive state per axis ([`crate::cia402::DriveState`] as `u8`).
    pub drive_state: [u8; 2],
    pub reserved: [u8; 6],
}

/// The controller's command for tick `k`: the force to apply over `[t_k, t_(k+1))` and the
/// CiA 402 controlword per axis, with the timing of the exchange that produced it.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, IntoBytes, FromBytes, Immutable, KnownLayout)]
#[repr(C)]
#[type_name("hilrig::CommandV3")]
pub struct CommandV3 {
    pub tick: u64,
    /// Generalised force (the target torque of CST mode) [N m, N].
    pub force: [f64; 2],
    /// State `k`'s `published_ns`, copied [ns, monotonic clock].
    pub state_published_ns: u64,
    /// State `k`'s `scheduled_ns`, copied [ns, monotonic clock].
    pub state_scheduled_ns: u64,
    /// When the controller received state `k` [ns, monotonic clock].
    pub state_received_ns: u64,
    /// When this command was published [ns, monotonic clock].
    pub published_ns: u64,
    /// CiA 402 controlword per axis ([`crate::cia402::controlword`]).
    pub controlword: [u16; 2],
    pub reserved: [u16; 2],
}

/// Slots for a law's own diagnostic values in [`DiagnosticsV2::law_values`].
pub const LAW_VALUES: usize = 16;

/// What the controller computed at tick `k`, for recording and inspection.
///
/// The common part is the same for every law. `law_values` holds the law's own values in the
/// order its declaration lists them, and `flags` its flag bits; [`DiagnosticsV2::law`] says
/// which law wrote them.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, IntoBytes, FromBytes, Immutable, KnownLayout)]
#[repr(C)]
#[type_name("hilrig::DiagnosticsV2")]
pub struct DiagnosticsV2 {
    pub tick: u64,
    /// Nominal trajectory at `t_k` [rad, m].
    pub q_nominal: [f64; 2],
    pub qd_nominal: [f64; 2],
    pub qdd_nominal: [f64; 2],
    /// The PD-type kinematic prescription `a_des` [rad/s², m/s²].
    pub qdd_desired: [f64; 2],
    /// Tracking error `e = q - q_nominal` of the state answered [rad, m].
    pub error: [f64; 2],
    /// The law's own values, as its declaration lists them; unused slots are zero.
    pub law_values: [f64; LAW_VALUES],
    /// Which law wrote this (its registry id).
    pub law: u32,
    /// The law's flag bits, as its declaration lists them.
    pub flags: u32,
}

/// A process's sign of life, published a few times a second by every process of a rig on
/// `rig/<namespace>/<role>/heartbeat`, whose single publisher is also the role's claim on the
/// namespace.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, IntoBytes, FromBytes, Immutable, KnownLayout)]
#[repr(C)]
#[type_name("hilrig::HeartbeatV1")]
pub struct HeartbeatV1 {
    /// Counts the heartbeats of this process.
    pub sequence: u64,
    /// The newest tick the process has handled ([`NO_COMMAND`] before the first).
    pub tick: u64,
    /// When it was sent [ns, monotonic clock].
    pub sent_ns: u64,
    /// [`crate::ScenarioV1::hash`] of the scenario the process runs.
    pub scenario_hash: u64,
    pub pid: u32,
    /// [`heartbeat`] bits.
    pub flags: u32,
}

/// Room for a scenario's TOML in [`ScenarioV1`].
pub const SCENARIO_TEXT: usize = 16384;

/// The scenario a process runs, published once on `rig/<namespace>/<role>/scenario` (history 1),
/// so that a peer with another one can name the first key that differs.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, IntoBytes, FromBytes, Immutable, KnownLayout)]
#[repr(C)]
#[type_name("hilrig::ScenarioV1")]
pub struct ScenarioV1 {
    pub hash: u64,
    /// Bytes of `text` used; a longer scenario is cut (then only the hash is compared).
    pub len: u32,
    pub reserved: u32,
    pub text: [u8; SCENARIO_TEXT],
}

// The cyclic topics, each with its wire type: one line per topic (`crate::topics`).
cyclic_topics! {
    /// The plant's state, plant → controller, recorder.
    PLANT_STATE: PlantStateV2 = "plant/state" as State;
    /// The controller's command, controller → plant, recorder.
    COMMAND: CommandV3 = "controller/command" as Command;
    /// What the controller computed, controller → recorder.
    DIAGNOSTICS: DiagnosticsV2 = "controller/diagnostics" as Diagnostics;
}
