//! Wire types: the cyclic process data exchanged every tick.
//!
//! Each type is plain old data (`#[repr(C)]`, scalars and fixed arrays only) so iceoryx2 can
//! share it without copying. Its iceoryx2 type name is its name with the layout version
//! (`hilrig::PlantStateV2`) and a hash of the layout computed at build time (`bus/build.rs`):
//! field names, types, offsets and sizes. Any layout change, even one that keeps the size,
//! changes the name, and a peer of the old build gets `IncompatibleTypes` naming the type.
//! Fields are ordered so that no implicit padding exists. The drive words are CiA 402's
//! ([`crate::cia402`]).
//!
//! Every sample is complete on its own: a recorder turns each one into its records without
//! waiting for another topic's sample of the same tick. Timestamps are `CLOCK_MONOTONIC` in ns,
//! which all processes of one machine share.

use iceoryx2::prelude::ZeroCopySend;
use zerocopy::{FromBytes, Immutable, IntoBytes, KnownLayout};

/// A type that travels on the bus: its iceoryx2 type name, layout hash included, and its
/// fields as laid out in memory.
pub trait Wire {
    /// `hilrig::<Name><Version>@<layout hash>`, as iceoryx2 compares it.
    const WIRE_NAME: &'static str;
    /// Every field in memory order, without padding between them (zerocopy's derives check
    /// that), as `bus/build.rs` laid them out and the compiler confirmed.
    const FIELDS: &'static [WireField];
}

/// The scalar type of a wire field: those that a ROS message has too.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scalar {
    U8,
    U16,
    U32,
    U64,
    I8,
    I16,
    I32,
    I64,
    F32,
    F64,
    Bool,
}

impl Scalar {
    /// Its size [bytes].
    pub const fn size(self) -> usize {
        match self {
            Scalar::U8 | Scalar::I8 | Scalar::Bool => 1,
            Scalar::U16 | Scalar::I16 => 2,
            Scalar::U32 | Scalar::I32 | Scalar::F32 => 4,
            Scalar::U64 | Scalar::I64 | Scalar::F64 => 8,
        }
    }
}

/// One field of a wire type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WireField {
    pub name: &'static str,
    pub scalar: Scalar,
    /// The length of a fixed array; `None` for a scalar.
    pub len: Option<usize>,
    /// Its offset in the struct [bytes].
    pub offset: usize,
}

impl WireField {
    /// The bytes it takes in the struct.
    pub const fn range(&self) -> core::ops::Range<usize> {
        let n = match self.len {
            Some(n) => n,
            None => 1,
        };
        self.offset..self.offset + n * self.scalar.size()
    }
}

/// The field of `T` called `name`.
pub fn field<T: Wire>(name: &str) -> Option<&'static WireField> {
    T::FIELDS.iter().find(|f| f.name == name)
}

/// The bytes of a wire sample, as they are on the bus.
pub fn bytes_of<T: IntoBytes + Immutable>(value: &T) -> &[u8] {
    value.as_bytes()
}

/// A wire sample from its bytes; `None` for a wrong size. Needs no alignment (a copy).
pub fn from_bytes<T: FromBytes>(bytes: &[u8]) -> Option<T> {
    T::read_from_bytes(bytes).ok()
}

/// Marks "no command" where a command tick is expected (e.g. before the first command).
pub const NO_COMMAND: u64 = u64::MAX;

/// A wire type and the tick it belongs to. `bus/build.rs` implements it for every wire type
/// with a `tick: u64` field.
pub trait Sample:
    core::fmt::Debug + Copy + ZeroCopySend + Wire + IntoBytes + FromBytes + Immutable + 'static
{
    fn tick(&self) -> u64;
    /// The sample for `tick` with every other field as `Default` has it.
    fn at_tick(tick: u64) -> Self;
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
    /// Every bit with its name, for the recordings' schemas.
    pub const NAMES: [(&str, u32); 7] = [
        ("final", FINAL),
        ("stopped", STOPPED),
        ("held", HELD),
        ("fault", FAULT),
        ("saturated", SATURATED),
        ("no_acceleration", NO_ACCELERATION),
        ("aborted", ABORTED),
    ];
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

include!(concat!(env!("OUT_DIR"), "/wire_types.rs"));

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

impl Default for PlantStateV2 {
    fn default() -> Self {
        Self::ZERO
    }
}

impl Sample for ScenarioV1 {
    fn tick(&self) -> u64 {
        0
    }

    fn at_tick(_: u64) -> Self {
        Self::new(0, "")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::{align_of, size_of};

    /// The fields' description covers every byte of the type, in order, once: what a schema made
    /// from it describes is the sample's memory exactly.
    fn tiles<T: Wire + IntoBytes + Immutable>(value: &T) {
        let mut next = 0;
        for f in T::FIELDS {
            assert_eq!(
                f.offset,
                next,
                "{}: {} does not follow on",
                T::WIRE_NAME,
                f.name
            );
            next = f.range().end;
        }
        assert_eq!(next, size_of::<T>(), "{}", T::WIRE_NAME);
        assert_eq!(bytes_of(value).len(), next);
    }

    #[test]
    fn fields_tile_each_wire_type_and_read_back_its_values() {
        tiles(&PlantStateV2::ZERO);
        tiles(&CommandV3::default());
        tiles(&DiagnosticsV2::default());
        tiles(&HeartbeatV1::default());
        tiles(&ScenarioV1::new(1, "mode = 1"));
        let s = PlantStateV2 {
            tick: 42,
            qd: [0.25, -3.5],
            drive_state: [3, 8],
            ..PlantStateV2::ZERO
        };
        let bytes = bytes_of(&s);
        let at = |name: &str| &bytes[field::<PlantStateV2>(name).unwrap().range()];
        assert_eq!(at("tick"), 42u64.to_le_bytes());
        assert_eq!(at("qd")[8..], (-3.5f64).to_le_bytes());
        assert_eq!(at("drive_state"), [3, 8]);
        assert_eq!(from_bytes::<PlantStateV2>(bytes), Some(s));
    }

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
        // The layout hash is part of every type name.
        for name in [
            PlantStateV2::WIRE_NAME,
            CommandV3::WIRE_NAME,
            DiagnosticsV2::WIRE_NAME,
            HeartbeatV1::WIRE_NAME,
            ScenarioV1::WIRE_NAME,
        ] {
            assert!(name.starts_with("hilrig::") && name.contains('@'), "{name}");
        }
        assert_eq!(
            size_of::<DiagnosticsV2>(),
            8 + 10 * 8 + LAW_VALUES * 8 + 4 + 4
        );
        assert_eq!(align_of::<DiagnosticsV2>(), 8);
    }
}
