//! The one error type of the crate, [`RuntimeError`]: why a process could not start or find
//! its peers, and the refusals of what the user gave that the rig's tools report (exit code 2,
//! [`crate::exit`]).

use bus::{BusError, Role};
use scenario::ScenarioError;

use crate::peers::{Loss, LostPeer};

#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    #[error(transparent)]
    Config(#[from] ScenarioError),
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error("interrupted while waiting for {waiting_for}")]
    Interrupted { waiting_for: String },
    #[error("--{flag} {given}: must be a positive number of seconds")]
    BadTimeout { flag: &'static str, given: f64 },
    #[error(
        "{peer} (pid {pid}) runs another scenario: first difference at `{key}`: {mine} here vs {theirs} there; start all three with the same scenario"
    )]
    Mismatch {
        peer: Role,
        pid: u32,
        key: String,
        mine: String,
        theirs: String,
    },
    #[error("{0}")]
    PeerLost(LostPeer),
    #[error("{waiting_for} {what} on namespace `{namespace}` within {seconds} s")]
    PeersMissing {
        waiting_for: String,
        /// `did not appear`, or how far the peers got.
        what: &'static str,
        namespace: String,
        seconds: f64,
    },
    /// An error in what the user gave (a file, a flag, a key), not in the run: exit code 2.
    /// Tools wrap their own refusals in it; scenario and namespace errors count as bad input
    /// already.
    #[error("{0}")]
    BadInput(String),
}

impl RuntimeError {
    /// Whether the error is in what the user gave: a scenario, namespace, timeout or flag that
    /// cannot be used, a peer on another scenario, a peer that refused this one's.
    pub fn is_bad_input(&self) -> bool {
        match self {
            RuntimeError::Config(_)
            | RuntimeError::BadTimeout { .. }
            | RuntimeError::Mismatch { .. }
            | RuntimeError::BadInput(_) => true,
            RuntimeError::PeerLost(l) => l.loss == Loss::Refused,
            RuntimeError::Bus(e) => e.is_bad_input(),
            RuntimeError::Interrupted { .. } | RuntimeError::PeersMissing { .. } => false,
        }
    }
}
