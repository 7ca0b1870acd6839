//! The one error type of the crate, [`ReplayError`]: a recording that cannot be replayed, and
//! a replay or rerun that failed on the way.

use std::path::PathBuf;
use std::process::ExitStatus;

use bus::BusError;
use launch::LaunchError;
use recording::RecordingError;
use runtime::RuntimeError;

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// Bad input of the command line or the suite file ([`RuntimeError::BadInput`]), among
    /// others.
    #[error(transparent)]
    Runtime(#[from] RuntimeError),
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error(transparent)]
    Launch(#[from] LaunchError),
    #[error(transparent)]
    Io(#[from] std::io::Error),
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// A file or folder that cannot be read or written, or a process that cannot be started.
    #[error("{what}: {cause}")]
    File { what: String, cause: std::io::Error },
    #[error("{path}: no messages on {channel}: nothing to replay")]
    NoStates {
        path: PathBuf,
        channel: &'static str,
    },
    #[error(
        "{path}: state {tick} says command {applied} was applied, but {channel} has no command {applied}"
    )]
    MissingCommand {
        path: PathBuf,
        tick: u64,
        applied: u64,
        channel: &'static str,
    },
    #[error("rig-controller failed ({status}) after answering every state")]
    ControllerFailed { status: ExitStatus },
    /// A rerun through the rig that a stop signal cut short.
    #[error("interrupted")]
    RerunInterrupted,
    #[error("the rerun through the rig failed: {0}")]
    RerunFailed(String),
    #[error("rig-controller exited ({status}) {what}")]
    ControllerEnded { status: ExitStatus, what: String },
    #[error("rig-controller ended {what}")]
    ControllerLeft { what: String },
    #[error("interrupted while replaying through rig-controller")]
    Interrupted,
    #[error("the replay's plant: {0}")]
    Plant(#[from] plant::emulator::PlantError),
    #[error(transparent)]
    Recorder(#[from] recorder::RecorderError),
    #[error(
        "{path}: already format `{}`: nothing to migrate",
        recording::FORMAT_RAW
    )]
    AlreadyMigrated { path: PathBuf },
    /// A migrated recording that is not the same as the old one.
    #[error("{path}: the migration changed {channel}, so it is not kept: {what}")]
    Migration {
        path: PathBuf,
        channel: String,
        what: String,
    },
    #[error(
        "rig-controller answered state {tick} with command {command} and diagnostics {diagnostics}"
    )]
    Misanswered {
        tick: u64,
        command: u64,
        diagnostics: u64,
    },
}

impl ReplayError {
    pub(crate) fn file(what: String, cause: std::io::Error) -> Self {
        ReplayError::File { what, cause }
    }

    /// Whether the error is in what the user gave (exit code 2): a recording that cannot be
    /// read, a flag, a suite file or a namespace that cannot be used (each inner type's
    /// `is_bad_input`).
    pub fn is_bad_input(&self) -> bool {
        match self {
            ReplayError::Recording(e) => e.is_bad_input(),
            ReplayError::Runtime(e) => e.is_bad_input(),
            ReplayError::Bus(e) => e.is_bad_input(),
            ReplayError::Launch(e) => e.is_bad_input(),
            ReplayError::AlreadyMigrated { .. } => true,
            _ => false,
        }
    }
}
