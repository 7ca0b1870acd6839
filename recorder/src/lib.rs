//! Recordings: what the rig writes to MCAP and how to read it back.
//!
//! One JSON message per sample and channel, each channel with a `jsonschema` schema generated
//! from the record types in [`schema`], so Foxglove and any JSON Schema validator can check
//! them. Log times are logical (`tick × period`), so two lockstep runs of one scenario give the
//! same messages; wall-clock facts live only on `/rig/timing`. Floats are written by
//! `serde_json` in their shortest round-trip form and read back with `float_roundtrip`, so
//! every recorded `f64` comes back bit for bit; non-finite values are refused, never written.
//!
//! [`compare`] decides whether two message streams are the same, for replay and for comparing
//! recordings. The `rig-recorder` process owns the bus; this library only encodes, writes,
//! reads and compares.

pub mod compare;
pub mod reader;
pub mod schema;
pub mod writer;

pub use compare::{ChannelComparison, CompareError, Tolerance};
pub use reader::{ReadError, Recording};
pub use schema::{CommandRecord, DiagnosticsRecord, EventRecord, StateRecord, TimingRecord};
pub use writer::{RecordingWriter, WriteError};

/// Format of the recordings this build writes, in the `rig` metadata record.
pub const FORMAT: &str = "hilrig-recording/1";
/// Formats this build can read.
pub const READABLE_FORMATS: [&str; 1] = [FORMAT];

/// MCAP channel names.
pub mod channels {
    pub const STATE: &str = "/plant/state";
    pub const COMMAND: &str = "/controller/command";
    pub const DIAGNOSTICS: &str = "/controller/diagnostics";
    pub const TIMING: &str = "/rig/timing";
    pub const EVENTS: &str = "/rig/events";
    pub const ALL: [&str; 5] = [STATE, COMMAND, DIAGNOSTICS, TIMING, EVENTS];
    /// Channels that depend on the wall clock and differ between otherwise identical runs.
    pub const WALL_CLOCK: [&str; 1] = [TIMING];
}

/// Name of the attachment holding the scenario as run.
pub const CONFIG_ATTACHMENT: &str = "config.toml";
/// Name of the metadata record describing the run.
pub const METADATA_NAME: &str = "rig";
