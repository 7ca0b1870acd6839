//! Recordings: what the rig writes to MCAP, and how to read it back, save it and compare it.
//!
//! One JSON message per sample and channel, each channel with a `jsonschema` schema, all from
//! one table ([`channels::CHANNELS`]). Log times are logical (`tick × period`), so two lockstep
//! runs of one scenario give the same messages; clock facts live only on `/rig/timing`. Floats
//! are written by `serde_json` in their shortest round-trip form and read back with
//! `float_roundtrip`, so every recorded `f64` comes back bit for bit; non-finite values are
//! refused, never written.
//!
//! Every schema is one that Foxglove-compatible viewers accept (one JSON type per field, units in
//! the descriptions, no integer beyond 2^53), and [`scene`] adds the 3D scene and the log on
//! Foxglove's well-known schemas, at the scenario's `viewer.rate` on logical time.
//!
//! Recordings are read only through [`stream`], a checked, bounded, streaming reader on mcap's
//! `sans_io::LinearReader`: checksums verified, allocations bounded, never the whole file in
//! memory. [`recover`] rewrites a file whose writer stopped early (killed, disk full) from its
//! intact chunks. [`compare`] decides whether two message streams are the same, for replay and
//! for comparing recordings, and [`diff`] writes where two recordings differ as a recording.
//!
//! This crate is the format and the file tools only: it opens no bus service and runs no
//! process (the recorder process is `hilrig-recorder`). It links `bus` for the wire types its
//! records are made from, and the controller only for the laws' declarations of their
//! diagnostic fields.

pub mod cat;
pub mod channels;
pub mod compare;
pub mod diff;
mod error;
pub mod messages;
pub mod migrate;
pub mod output;
pub mod reader;
pub mod records;
pub mod recover;
pub mod ros1;
pub mod scene;
pub mod stream;
pub mod writer;

pub use compare::{ChannelComparison, Tolerance};
pub use error::RecordingError;
pub use messages::Messages;
pub use reader::{ChannelMessages, Recording};
pub use records::{CommandRecord, DiagnosticsRecord, EventRecord, StateRecord, TimingRecord};
pub use writer::RecordingWriter;

/// Format of the recordings this build writes, in the `rig` metadata record.
///
/// `/2`: every field has one JSON type (`applied_command` is -1 before the first command, no
/// `null`), `/rig/timing` holds offsets from the first state instead of clock readings beyond
/// 2^53, and the 3D scene and log channels on Foxglove's well-known schemas.
pub const FORMAT: &str = "hilrig-recording/2";
/// Format `/3`: as `/2`, but `/plant/state`, `/controller/command` and
/// `/controller/diagnostics` hold each sample's bytes as they were on the bus, a ROS 1 message
/// with a `ros1msg` schema made from the wire type ([`ros1`]); written on request
/// ([`channels::Format::Raw`]).
pub const FORMAT_RAW: &str = "hilrig-recording/3";
/// Formats this build can read.
pub const READABLE_FORMATS: [&str; 2] = [FORMAT, FORMAT_RAW];
/// Formats of earlier builds: refused with the advice to record again.
pub const OLD_FORMATS: [&str; 1] = ["hilrig-recording/1"];

/// Name of the attachment holding the scenario as run.
pub const CONFIG_ATTACHMENT: &str = "config.toml";
/// Name of the metadata record describing the run.
pub const METADATA_NAME: &str = "rig";
