//! Wire types: the cyclic process data exchanged every tick.
//!
//! Each type is plain old data (`#[repr(C)]`, scalars and fixed arrays only) so iceoryx2 can
//! share it without copying. Its iceoryx2 type name is its name with the layout version
//! (`hilrig::PlantStateV1`) and a hash of the layout computed at build time (`bus/build.rs`):
//! field names, types, offsets and sizes. Any layout change, even one that keeps the size,
//! changes the name, and a peer of the old build gets `IncompatibleTypes` naming the type.
//! Fields are ordered so that no implicit padding exists; reserved fields leave room for the
//! drive-bus words (CiA 402 controlword/statusword) and counters that come next.
//!
//! Every sample is complete on its own: a recorder turns each one into its records without
//! waiting for another topic's sample of the same tick. Timestamps are `CLOCK_MONOTONIC` in ns,
//! which all processes of one machine share.

use iceoryx2::prelude::ZeroCopySend;

/// A type that travels on the bus: its iceoryx2 type name, layout hash included.
pub trait Wire {
    /// `hilrig::<Name><Version>@<layout hash>`, as iceoryx2 compares it.
    const WIRE_NAME: &'static str;
}

/// Marks "no command" where a command tick is expected (e.g. before the first command).
pub const NO_COMMAND: u64 = u64::MAX;

/// A wire type and the tick it belongs to.
pub trait Sample: core::fmt::Debug + Copy + ZeroCopySend + Wire + 'static {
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

include!(concat!(env!("OUT_DIR"), "/wire_types.rs"));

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
