//! The one error type of the recorder, [`RecorderError`]: the bus, the run's start, the
//! recording, the live view, the run's summary, and a run that ended without a complete
//! recording.

use std::net::SocketAddr;
use std::path::PathBuf;

use bus::BusError;
use recording::RecordingError;
use runtime::RuntimeError;

#[derive(Debug, thiserror::Error)]
pub enum RecorderError {
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error(transparent)]
    Start(#[from] RuntimeError),
    /// The output cannot be created, or writing the recording failed.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    #[error("{path}: cannot write the run's summary: {cause}")]
    WriteSummary {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("{path}: cannot read the run's summary: {cause}")]
    ReadSummary {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("{path}: not a run summary: {cause}")]
    ParseSummary {
        path: PathBuf,
        cause: serde_json::Error,
    },
    #[error("live view on {addr}: cannot start the Foxglove WebSocket server: {cause}")]
    LiveStart {
        addr: SocketAddr,
        cause: foxglove::FoxgloveError,
    },
    #[error("live view: cannot create channel `{channel}`: {cause}")]
    LiveChannel {
        channel: &'static str,
        cause: foxglove::FoxgloveError,
    },
    #[error("no state arrived from rig-plant within the peer timeout on namespace `{namespace}`")]
    NoPeers { namespace: String },
    #[error(
        "the recording is incomplete: it ends at tick {last_tick}, the plant and controller went away before the final tick"
    )]
    Incomplete { last_tick: u64 },
    #[error("the recording ends at tick {last_tick}: {lost}")]
    PeersLost { last_tick: u64, lost: String },
    #[error(
        "{path}: {lost} samples were lost in {gaps} gaps, and this run must record every sample ({why})"
    )]
    Lossy {
        path: PathBuf,
        lost: u64,
        gaps: u64,
        why: &'static str,
    },
}

impl RecorderError {
    /// The error for a binary: an output that must not or cannot be written (it exists, is not
    /// a regular file, its folder is missing) is bad input (exit code 2).
    pub fn into_error(self) -> anyhow::Error {
        match self {
            RecorderError::Recording(
                e @ (RecordingError::Exists { .. }
                | RecordingError::Directory { .. }
                | RecordingError::NotRegular { .. }
                | RecordingError::Create { .. }),
            ) => RuntimeError::BadInput(e.to_string()).into(),
            RecorderError::Start(e) => e.into(),
            e => e.into(),
        }
    }
}
