//! The contract between the rig's processes.
//!
//! Everything two processes must agree on lives here and nowhere else: the `#[repr(C)]`
//! zero-copy wire types (with a layout version in their type names, so peers of different
//! builds refuse each other instead of misreading memory), the topic names under a per-rig
//! namespace with their quality of service, the scenario schema, and the tick clock and wait
//! strategies the process loops use.
//!
//! This crate never integrates physics or computes control: it only describes and moves data.

pub mod clock;
pub mod ports;
pub mod process;
pub mod scenario;
pub mod topics;
pub mod wire;

pub use scenario::{ConfigError, Scenario};
pub use topics::Namespace;
pub use wire::{CommandV1, DiagnosticsV1, PlantStateV1};

/// Version of the rig, recorded in every recording's metadata.
pub const RIG_VERSION: &str = env!("CARGO_PKG_VERSION");

/// Exit code for an error that ends a binary: 2 for bad input (a scenario or argument that
/// does not validate), 1 for everything else.
pub fn exit_code(e: &anyhow::Error) -> std::process::ExitCode {
    let bad_input = e.chain().any(|err| {
        matches!(
            err.downcast_ref::<process::StartError>(),
            Some(process::StartError::Config(_) | process::StartError::Namespace(_))
        ) || err.is::<ConfigError>()
            || err.is::<topics::NamespaceError>()
    });
    if bad_input {
        std::process::ExitCode::from(2)
    } else {
        std::process::ExitCode::FAILURE
    }
}
