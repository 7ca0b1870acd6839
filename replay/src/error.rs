//! The one error type of the crate, [`ReplayError`]: a recording that cannot be replayed, and
//! a replay or rerun that failed on the way.

use std::path::PathBuf;
use std::process::ExitStatus;

use bus::BusError;
use launch::LaunchError;
use recording::RecordingError;
use runtime::{LostPeer, RuntimeError};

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
    #[error("publishing state {tick}: {cause}")]
    Publish { tick: u64, cause: BusError },
    #[error("rig-controller exited ({status}) before {before}")]
    ControllerExited { status: ExitStatus, before: String },
    #[error("rig-controller did not connect within 30 s")]
    NotConnected,
    #[error("rig-controller failed ({status}) after answering every state")]
    ControllerFailed { status: ExitStatus },
    #[error("{0}")]
    ControllerLost(LostPeer),
    #[error("rig-controller did not answer state {tick} within {seconds} s")]
    NoAnswer { tick: u64, seconds: u64 },
    #[error("rig-controller answered state {tick} with {what} {answered}")]
    WrongAnswer {
        tick: u64,
        what: String,
        answered: u64,
    },
    /// A rerun through the rig that a stop signal cut short.
    #[error("interrupted")]
    RerunInterrupted,
    #[error("the rerun through the rig failed: {0}")]
    RerunFailed(String),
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
            _ => false,
        }
    }
}
