//! Wire types: the cyclic process data exchanged every tick.
//!
//! Each type is plain old data (`#[repr(C)]`, scalars and fixed arrays only) so iceoryx2 can
//! share it without copying. The `type_name` carries the layout version: change a field, bump
//! the version, and a peer of the old build gets `IncompatibleTypes` naming the type.
//! Fields are ordered so that no implicit padding exists; reserved fields leave room for the
//! drive-bus words (CiA 402 controlword/statusword) and counters that come next.

use iceoryx2::prelude::ZeroCopySend;

/// Marks "no command" where a command tick is expected (e.g. before the first command).
pub const NO_COMMAND: u64 = u64::MAX;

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

    /// Names of the bits, in bit order, for recordings and reports.
    pub const NAMES: [(u32, &str); 5] = [
        (FINAL, "final"),
        (STOPPED, "stopped"),
        (HELD, "held"),
        (FAULT, "fault"),
        (SATURATED, "saturated"),
    ];
}

/// Bits of [`DiagnosticsV1::flags`].
pub mod diagnostics_flags {
    /// RFPT: the deformed acceleration is nearer the false fixed point `-K` than the desired
    /// acceleration, i.e. the iteration has left its basin of attraction.
    pub const BASIN_LEFT: u32 = 1 << 0;
    /// RFPT: still in the start-up cycles where `r = a_des`.
    pub const STARTUP: u32 = 1 << 1;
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
    /// Wall clock at publication [ns since the Unix epoch]; never part of deterministic channels.
    pub published_ns: u64,
    /// Wall clock deadline this state was scheduled for [ns since the Unix epoch] (realtime),
    /// equal to `published_ns` in lockstep.
    pub scheduled_ns: u64,
    /// [`status`] bits.
    pub status: u32,
    /// Reserved for a CiA 402 statusword and drive state.
    pub statusword: u16,
    pub reserved: u16,
}

/// The controller's command for tick `k`: the force to apply over `[t_k, t_(k+1))`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("hilrig::CommandV1")]
pub struct CommandV1 {
    pub tick: u64,
    /// Generalised force [N m, N].
    pub force: [f64; 2],
    /// Wall clock when the controller received state `k` [ns since the Unix epoch].
    pub state_received_ns: u64,
    /// Wall clock at publication [ns since the Unix epoch].
    pub published_ns: u64,
    /// Reserved for a CiA 402 controlword.
    pub controlword: u16,
    pub reserved: [u16; 3],
}

/// What the controller computed at tick `k`, for recording and inspection.
///
/// Fields a law does not use stay zero; [`DiagnosticsV1::law`] tells which law wrote them.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("hilrig::DiagnosticsV1")]
pub struct DiagnosticsV1 {
    pub tick: u64,
    pub q_nominal: [f64; 2],
    pub qd_nominal: [f64; 2],
    pub qdd_nominal: [f64; 2],
    /// The PD-type kinematic prescription `a_des`.
    pub qdd_desired: [f64; 2],
    /// Sliding surface `S = e' + Λ e` (VS/SM, Slotine-Li).
    pub sliding_surface: [f64; 2],
    /// RFPT deformed desired acceleration `r`.
    pub qdd_deformed: [f64; 2],
    /// RFPT observed response `f_prev` the iteration used.
    pub response: [f64; 2],
    /// RFPT estimate of the map's derivative `G'` per axis (contracts while |G'| < 1).
    pub contraction: [f64; 2],
    /// Slotine-Li parameter estimate `p^ = [Θ, m, m g, k, k r0]`.
    pub parameter_estimate: [f64; 5],
    /// Slotine-Li Lyapunov function `V`.
    pub lyapunov: f64,
    /// Which law wrote this ([`crate::scenario::LawName`] as `u32`).
    pub law: u32,
    /// [`diagnostics_flags`] bits.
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

impl DiagnosticsV1 {
    pub const ZERO: Self = Self {
        tick: 0,
        q_nominal: [0.0; 2],
        qd_nominal: [0.0; 2],
        qdd_nominal: [0.0; 2],
        qdd_desired: [0.0; 2],
        sliding_surface: [0.0; 2],
        qdd_deformed: [0.0; 2],
        response: [0.0; 2],
        contraction: [0.0; 2],
        parameter_estimate: [0.0; 5],
        lyapunov: 0.0,
        law: 0,
        flags: 0,
    };
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::size_of;

    // The layout is the contract: a change here must come with a new version in the type name.
    #[test]
    fn layouts_have_no_implicit_padding() {
        assert_eq!(size_of::<PlantStateV1>(), 8 + 10 * 8 + 5 * 8 + 4 + 2 + 2);
        assert_eq!(size_of::<CommandV1>(), 8 + 2 * 8 + 2 * 8 + 2 + 6);
        assert_eq!(size_of::<DiagnosticsV1>(), 8 + 16 * 8 + 5 * 8 + 8 + 4 + 4);
    }
}
