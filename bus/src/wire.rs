//! Wire types: the cyclic process data exchanged every tick.
//!
//! Each type is plain old data (`#[repr(C)]`, scalars and fixed arrays only) so iceoryx2 can
//! share it without copying. The `type_name` carries the layout version: change a field, bump
//! the version, and a peer of the old build gets `IncompatibleTypes` naming the type.
//! Fields are ordered so that no implicit padding exists; reserved fields leave room for the
//! drive-bus words (CiA 402 controlword/statusword) and counters that come next.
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

/// Bits of [`PlantStateV1::status`].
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
}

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

impl PlantStateV1 {
    /// A state with every field zero, the starting point the plant fills in.
    pub const ZERO: Self = Self {
        tick: 0,
        q: [0.0; 2],
        qd: [0.0; 2],
        qdd: [0.0; 2],
        force: [0.0; 2],
        disturbance: [0.0; 2],
        applied_command: NO_COMMAND,
        missed_commands: 0,
        late_commands: 0,
        published_ns: 0,
        scheduled_ns: 0,
        status: 0,
        statusword: 0,
        reserved: 0,
    };

    pub fn is_final(&self) -> bool {
        self.status & status::FINAL != 0
    }
}

impl CommandV2 {
    /// The command for tick `tick` with every other field zero.
    pub const fn at(tick: u64, force: [f64; 2]) -> Self {
        Self {
            tick,
            force,
            state_published_ns: 0,
            state_scheduled_ns: 0,
            state_received_ns: 0,
            published_ns: 0,
            controlword: 0,
            reserved: [0; 3],
        }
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

impl Sample for PlantStateV1 {
    fn tick(&self) -> u64 {
        self.tick
    }
}

impl Sample for CommandV2 {
    fn tick(&self) -> u64 {
        self.tick
    }
}

impl Sample for DiagnosticsV2 {
    fn tick(&self) -> u64 {
        self.tick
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
        assert_eq!(size_of::<PlantStateV1>(), 8 + 10 * 8 + 5 * 8 + 4 + 2 + 2);
        assert_eq!(size_of::<CommandV2>(), 8 + 2 * 8 + 4 * 8 + 2 + 6);
        assert_eq!(
            size_of::<DiagnosticsV2>(),
            8 + 10 * 8 + LAW_VALUES * 8 + 4 + 4
        );
        assert_eq!(align_of::<DiagnosticsV2>(), 8);
    }
}
