//! The contract between the rig's processes, and nothing else.
//!
//! Everything two processes must agree on lives here: the `#[repr(C)]` zero-copy wire types
//! (with a layout version in their type names, so peers of different builds refuse each other
//! instead of misreading memory), the topic names under a per-rig namespace, and the quality of
//! service each kind of run needs on them.
//!
//! This crate never computes (no physics, no control, no trajectories) and never parses a
//! command line or a scenario: it describes and moves samples. It depends on iceoryx2 and on
//! nothing of the rig's.

pub mod cia402;
pub mod ports;
#[macro_use]
pub mod topics;
pub mod wire;

pub use ports::{BusError, Qos, RigNode};
pub use topics::{AnySample, Namespace, Role, Topic, TopicName};
pub use wire::topic::*;
pub use wire::{CommandV3, DiagnosticsV2, HeartbeatV1, PlantStateV2, ScenarioV1};

/// Version of the rig, recorded in every recording's metadata.
pub const RIG_VERSION: &str = env!("CARGO_PKG_VERSION");
