//! The one error type of the crate, [`LaunchError`]: what the run's scenario, namespace,
//! processes and output refused, a run that failed, and the files around it.

use std::path::PathBuf;

use bus::{BusError, Namespace};
use recorder::RecorderError;
use report::ReportError;
use runtime::RuntimeError;
use scenario::ScenarioError;

#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    #[error(transparent)]
    Config(#[from] ScenarioError),
    #[error(transparent)]
    Bus(#[from] BusError),
    /// Bad input of the command line ([`RuntimeError::BadInput`]), among others.
    #[error(transparent)]
    Runtime(#[from] RuntimeError),
    #[error(transparent)]
    Recorder(#[from] RecorderError),
    #[error(transparent)]
    Report(#[from] ReportError),
    /// A process binary that cannot be found, or the processes that cannot be watched.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// A file or folder that cannot be read or written, or a process that cannot be started.
    #[error("{what}: {cause}")]
    File { what: String, cause: std::io::Error },
    /// A run that failed: what its processes said.
    #[error("{0}")]
    Failed(String),
    #[error(
        "namespace `{namespace}` is already in use by another rig; stop it or pick another --namespace"
    )]
    NamespaceInUse { namespace: Namespace },
    #[error("{path}: no scenario (*.toml) in this folder")]
    NoScenario { path: PathBuf },
    #[error(
        "{path}: the file name must be ASCII letters, digits, `-` or `_` (it names the run's namespace)"
    )]
    BadFileName { path: PathBuf },
    #[error("{path}: {recorded} of {expected} ticks recorded; the run did not complete")]
    Incomplete {
        path: PathBuf,
        recorded: usize,
        expected: usize,
    },
}

impl LaunchError {
    pub(crate) fn file(what: String, cause: std::io::Error) -> Self {
        LaunchError::File { what, cause }
    }

    /// Whether the error is in what the user gave (exit code 2): the scenario, the namespace,
    /// a flag or the output ([`RuntimeError::is_bad_input`] and the like), a recording that
    /// cannot be read ([`ReportError::is_bad_input`]).
    pub fn is_bad_input(&self) -> bool {
        match self {
            LaunchError::Config(_) => true,
            LaunchError::Bus(e) => e.is_bad_input(),
            LaunchError::Runtime(e) => e.is_bad_input(),
            LaunchError::Report(e) => e.is_bad_input(),
            _ => false,
        }
    }
}
