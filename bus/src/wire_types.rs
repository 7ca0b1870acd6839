// The wire types. Not a module of its own: bus/build.rs copies this file to OUT_DIR with each
// `type_name` completed by the hash of the type's layout, and `wire.rs` includes the copy.
// Change a field, and the name changes with it: peers of the old build get `IncompatibleTypes`.
// Bump the version in the name too when a change is deliberate, so that a human sees it.
// (`ZeroCopySend` comes from `wire.rs`'s imports.)

/// The plant's state at tick `k`, published at `t_k = k * period`.
///
/// `q`, `qd` are the state at `t_k`; `qdd`, `force`, `disturbance` describe the interval
/// `[t_(k-1), t_k)` that led to it (all zero for `k = 0`).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("hilrig::PlantStateV1")]
pub struct PlantStateV1 {
    pub tick: u64,
    /// Generalised coordinates: wheel angle [rad], radial position [m].
    pub q: [f64; 2],
    /// Their rates [rad/s, m/s].
    pub qd: [f64; 2],
    /// Acceleration realised over the previous interval [rad/s², m/s²].
    pub qdd: [f64; 2],
    /// Generalised force actually applied over the previous interval, after saturation [N m, N].
    pub force: [f64; 2],
    /// External disturbance applied over the previous interval [N m, N].
    pub disturbance: [f64; 2],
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
    /// Reserved for a CiA 402 statusword and drive state.
    pub statusword: u16,
    pub reserved: u16,
}

/// The controller's command for tick `k`: the force to apply over `[t_k, t_(k+1))`, with the
/// timing of the exchange that produced it.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("hilrig::CommandV2")]
pub struct CommandV2 {
    pub tick: u64,
    /// Generalised force [N m, N].
    pub force: [f64; 2],
    /// State `k`'s `published_ns`, copied [ns, monotonic clock].
    pub state_published_ns: u64,
    /// State `k`'s `scheduled_ns`, copied [ns, monotonic clock].
    pub state_scheduled_ns: u64,
    /// When the controller received state `k` [ns, monotonic clock].
    pub state_received_ns: u64,
    /// When this command was published [ns, monotonic clock].
    pub published_ns: u64,
    /// Reserved for a CiA 402 controlword.
    pub controlword: u16,
    pub reserved: [u16; 3],
}

/// Slots for a law's own diagnostic values in [`DiagnosticsV2::law_values`].
pub const LAW_VALUES: usize = 16;

/// What the controller computed at tick `k`, for recording and inspection.
///
/// The common part is the same for every law. `law_values` holds the law's own values in the
/// order its declaration lists them, and `flags` its flag bits; [`DiagnosticsV2::law`] says
/// which law wrote them.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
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
