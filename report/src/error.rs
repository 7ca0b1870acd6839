//! The one error type of the crate, [`ReportError`]: a recording that cannot be read or
//! reported, and a report or figure that cannot be written.

use std::path::PathBuf;

use recording::RecordingError;

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error(transparent)]
    Recording(#[from] RecordingError),
    #[error("{path}: the recording holds no plant state")]
    NoState { path: PathBuf },
    #[error("{path}: diagnostics of tick {tick} lack `{field}`, which the {law} law declares")]
    MissingDiagnostic {
        path: PathBuf,
        tick: u64,
        field: &'static str,
        law: &'static str,
    },
    #[error("{path}: no plant state has controller diagnostics of the same tick")]
    Unpaired { path: PathBuf },
    /// A folder or file of the report that cannot be written.
    #[error("{what}: {cause}")]
    Io { what: String, cause: std::io::Error },
    #[error("drawing {path}: {cause}")]
    Draw { path: PathBuf, cause: String },
    #[error("the embedded DejaVu Sans font does not load")]
    Fonts,
}

impl ReportError {
    pub(crate) fn io(what: String, cause: std::io::Error) -> Self {
        ReportError::Io { what, cause }
    }

    /// Whether the error is in what the user gave (exit code 2): a file that is no readable
    /// recording ([`RecordingError::is_bad_input`]).
    pub fn is_bad_input(&self) -> bool {
        matches!(self, ReportError::Recording(e) if e.is_bad_input())
    }
}
