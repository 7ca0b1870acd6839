//! Wire types: the cyclic process data exchanged every tick.
//!
//! Each type is plain old data (`#[repr(C)]`, scalars and fixed arrays only) so iceoryx2 can
//! share it without copying. The `type_name` carries the layout version: change a field, bump
//! the version, and a peer of the old build gets `IncompatibleTypes` naming the type.
//! Fields are ordered so that no implicit padding exists. The drive words are CiA 402's
//! ([`crate::cia402`]).
//!
//! Every sample is complete on its own: a recorder turns each one into its records without
//! waiting for another topic's sample of the same tick. Timestamps are `CLOCK_MONOTONIC` in ns,
//! which all processes of one machine share.

use iceoryx2::prelude::ZeroCopySend;

/// Marks "no command" where a command tick is expected (e.g. before the first command).
pub const NO_COMMAND: u64 = u64::MAX;

/// A wire type and the tick it belongs to.
pub trait Sample: core::fmt::Debug + Copy + ZeroCopySend + 'static {
    fn tick(&self) -> u64;
}

/// Bits of [`PlantStateV2::status`].
pub mod status {
    /// This is the last state of the run; peers finish after answering it.
    pub const FINAL: u32 = 1 << 0;
    /// The run was stopped early (Ctrl-C or a peer's request).
    pub const STOPPED: u32 = 1 << 1;
    /// The command for the previous interval missed its deadline: the last one was held.
    pub const HELD: u32 = 1 << 2;
    /// The plant faulted (non-finite state); the run ends with this state.
    pub const FAULT: u32 = 1 << 3;
    /// The applied force was limited by the configured force limit on at least one axis.
    pub const SATURATED: u32 = 1 << 4;
    /// The drive reports no acceleration (`sensors.acceleration = false`): `qdd_measured` is 0.
    pub const NO_ACCELERATION: u32 = 1 << 5;
    /// The run was ended by the plant because a peer died or stopped responding.
    pub const ABORTED: u32 = 1 << 6;
}

/// The plant's state at tick `k` (the cycle counter), published at `t_k = k * period`.
///
/// `q`, `qd` are the true state at `t_k`; `qdd`, `force`, `disturbance` describe the interval
/// `[t_(k-1), t_k)` that led to it (all zero for `k = 0`). The `*_measured` fields are what the
/// drive reports and the controller uses: equal to the true values unless the scenario's
/// sensors quantise, add noise or delay. The drive words are per axis.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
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
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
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

/// Bits of [`HeartbeatV1::flags`].
pub mod heartbeat {
    /// The process has opened its topics and is ready for tick 0.
    pub const READY: u32 = 1 << 0;
    /// The process was asked to stop (Ctrl-C or SIGTERM): the plant ends the run at the next tick.
    pub const STOP: u32 = 1 << 1;
    /// The process has finished its part of the run and is leaving.
    pub const FINISHED: u32 = 1 << 2;
    /// The process refuses to run with its peers (another scenario); it is leaving.
    pub const REFUSED: u32 = 1 << 3;
    /// The process gave up on the run (a peer died or stopped responding); it is leaving.
    pub const ABORTED: u32 = 1 << 4;
    /// With ABORTED: the peer whose loss made it give up, `CAUSE << role index`
    /// (plant 0, controller 1, recorder 2).
    pub const CAUSE: u32 = 1 << 8;
    pub const CAUSES: u32 = 0b111 << 8;
}

/// A process's sign of life, published a few times a second by every process of a rig on
/// `rig/<namespace>/<role>/heartbeat`, whose single publisher is also the role's claim on the
/// namespace.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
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
pub const SCENARIO_TEXT: usize = 16 * 1024;

/// The scenario a process runs, published once on `rig/<namespace>/<role>/scenario` (history 1),
/// so that a peer with another one can name the first key that differs.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("hilrig::ScenarioV1")]
pub struct ScenarioV1 {
    pub hash: u64,
    /// Bytes of `text` used; a longer scenario is cut (then only the hash is compared).
    pub len: u32,
    pub reserved: u32,
    pub text: [u8; SCENARIO_TEXT],
}

impl ScenarioV1 {
    /// The scenario `toml` with its hash.
    pub fn new(hash: u64, toml: &str) -> Self {
        let mut text = [0u8; SCENARIO_TEXT];
        let n = toml.len().min(SCENARIO_TEXT);
        text[..n].copy_from_slice(&toml.as_bytes()[..n]);
        Self {
            hash,
            len: if n == toml.len() { n as u32 } else { 0 },
            reserved: 0,
            text,
        }
    }

    /// The TOML, if it fitted.
    pub fn toml(&self) -> Option<&str> {
        let n = self.len as usize;
        if n == 0 || n > SCENARIO_TEXT {
            return None;
        }
        core::str::from_utf8(&self.text[..n]).ok()
    }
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

impl PlantStateV2 {
    /// A state with every field zero, the starting point the plant fills in.
    pub const ZERO: Self = Self {
        tick: 0,
        q: [0.0; 2],
        qd: [0.0; 2],
        qdd: [0.0; 2],
        force: [0.0; 2],
        disturbance: [0.0; 2],
        q_measured: [0.0; 2],
        qd_measured: [0.0; 2],
        qdd_measured: [0.0; 2],
        applied_command: NO_COMMAND,
        missed_commands: 0,
        late_commands: 0,
        published_ns: 0,
        scheduled_ns: 0,
        status: 0,
        watchdog: 0,
        statusword: [0; 2],
        error_code: [0; 2],
        drive_state: [0; 2],
        reserved: [0; 6],
    };

    pub fn is_final(&self) -> bool {
        self.status & status::FINAL != 0
    }

    /// The drive state of `axis`, decoded.
    pub fn drive(&self, axis: usize) -> Option<crate::cia402::DriveState> {
        crate::cia402::DriveState::from_u8(*self.drive_state.get(axis)?)
    }
}

impl CommandV3 {
    /// The command for tick `tick` with every other field zero: no controlword bit set.
    pub const fn at(tick: u64, force: [f64; 2]) -> Self {
        Self {
            tick,
            force,
            state_published_ns: 0,
            state_scheduled_ns: 0,
            state_received_ns: 0,
            published_ns: 0,
            controlword: [0; 2],
            reserved: [0; 2],
        }
    }

    /// The command for tick `tick` that keeps both drives operation-enabled.
    pub const fn enabled(tick: u64, force: [f64; 2]) -> Self {
        let mut c = Self::at(tick, force);
        c.controlword = [crate::cia402::controlword::ENABLE_OPERATION_CMD; 2];
        c
    }
}

impl DiagnosticsV2 {
    pub const ZERO: Self = Self {
        tick: 0,
        q_nominal: [0.0; 2],
        qd_nominal: [0.0; 2],
        qdd_nominal: [0.0; 2],
        qdd_desired: [0.0; 2],
        error: [0.0; 2],
        law_values: [0.0; LAW_VALUES],
        law: 0,
        flags: 0,
    };
}

impl Sample for PlantStateV2 {
    fn tick(&self) -> u64 {
        self.tick
    }
}

impl Sample for CommandV3 {
    fn tick(&self) -> u64 {
        self.tick
    }
}

impl Sample for DiagnosticsV2 {
    fn tick(&self) -> u64 {
        self.tick
    }
}

impl Sample for HeartbeatV1 {
    fn tick(&self) -> u64 {
        self.tick
    }
}

impl Sample for ScenarioV1 {
    fn tick(&self) -> u64 {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::{align_of, size_of};

    // The layout is the contract: a change here must come with a new version in the type name.
    // The sizes are the sums of the fields' sizes, so no padding hides between them.
    #[test]
    fn layouts_have_no_implicit_padding() {
        assert_eq!(
            size_of::<PlantStateV2>(),
            8 + 16 * 8 + 5 * 8 + 4 + 4 + 4 + 4 + 2 + 6
        );
        assert_eq!(size_of::<CommandV3>(), 8 + 2 * 8 + 4 * 8 + 4 + 4);
        assert_eq!(size_of::<HeartbeatV1>(), 4 * 8 + 4 + 4);
        assert_eq!(size_of::<ScenarioV1>(), 8 + 4 + 4 + SCENARIO_TEXT);
        assert_eq!(
            size_of::<DiagnosticsV2>(),
            8 + 10 * 8 + LAW_VALUES * 8 + 4 + 4
        );
        assert_eq!(align_of::<DiagnosticsV2>(), 8);
    }
}
