//! What can be wrong with a recording, as the reader reports it.

use std::io;
use std::path::{Path, PathBuf};

use mcap::McapError;
use mcap::records::op;

use super::ACCEPT_MISSING_CRC_FLAG;

/// Which checksum failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Checksum {
    Chunk,
    DataSection,
    SummarySection,
    Attachment,
}

impl std::fmt::Display for Checksum {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Checksum::Chunk => "chunk",
            Checksum::DataSection => "data section",
            Checksum::SummarySection => "summary section",
            Checksum::Attachment => "attachment",
        })
    }
}

/// Everything that can be wrong with reading a recording. `read_up_to` is how many bytes of the
/// file had been read when the problem showed (the problem lies at or before it).
#[derive(Debug, thiserror::Error)]
pub enum StreamError {
    #[error("{path}: cannot read: {cause}")]
    Io { path: PathBuf, cause: io::Error },
    #[error("{path}: not an MCAP file (no MCAP magic at the start)")]
    NotMcap { path: PathBuf },
    #[error(
        "{path}: the file ends inside a record after {read_up_to} bytes: it was cut off \
         (recorder killed, disk full or copy incomplete?); `rig recover` can save its complete chunks"
    )]
    Truncated { path: PathBuf, read_up_to: u64 },
    #[error(
        "{path}: {what} checksum mismatch (stored {saved:08x}, computed {calculated:08x}) \
         within the first {read_up_to} bytes: the file is damaged"
    )]
    Checksum {
        path: PathBuf,
        what: Checksum,
        saved: u32,
        calculated: u32,
        read_up_to: u64,
    },
    #[error(
        "{path}: {what} within the first {read_up_to} bytes exceeds the reader's limit of {limit} bytes: the file is damaged or not a recording of this rig"
    )]
    TooLarge {
        path: PathBuf,
        what: String,
        limit: usize,
        read_up_to: u64,
    },
    #[error(
        "{path}: the file ends in a chunk its writer never finished, after {read_up_to} bytes \
         (the recorder was killed or the disk filled up); `rig recover` can save the chunks before it"
    )]
    Unfinished { path: PathBuf, read_up_to: u64 },
    #[error(
        "{path}: the writer stored no {what} CRC (0, MCAP's \"not available\"), so the file cannot be verified; to read it without that CRC on purpose, pass {ACCEPT_MISSING_CRC_FLAG}"
    )]
    MissingCrc { path: PathBuf, what: Checksum },
    #[error("{path}: corrupt MCAP within the first {read_up_to} bytes: {detail}")]
    Corrupt {
        path: PathBuf,
        read_up_to: u64,
        detail: String,
    },
    #[error("{path}: the Statistics record disagrees with the file's contents: {detail}")]
    Statistics { path: PathBuf, detail: String },
}

impl StreamError {
    pub(super) fn from_mcap(path: &Path, read_up_to: u64, err: McapError) -> Self {
        let path = path.to_path_buf();
        match err {
            McapError::BadMagic if read_up_to <= mcap::MAGIC.len() as u64 => {
                StreamError::NotMcap { path }
            }
            // Not even the magic: an empty file, or a few bytes of something else.
            McapError::UnexpectedEof if read_up_to < mcap::MAGIC.len() as u64 => {
                StreamError::NotMcap { path }
            }
            McapError::UnexpectedEof => StreamError::Truncated { path, read_up_to },
            McapError::BadChunkCrc { saved, calculated } => StreamError::Checksum {
                path,
                what: Checksum::Chunk,
                saved,
                calculated,
                read_up_to,
            },
            McapError::BadDataCrc { saved, calculated } => StreamError::Checksum {
                path,
                what: Checksum::DataSection,
                saved,
                calculated,
                read_up_to,
            },
            McapError::BadSummaryCrc { saved, calculated } => StreamError::Checksum {
                path,
                what: Checksum::SummarySection,
                saved,
                calculated,
                read_up_to,
            },
            McapError::BadAttachmentCrc { saved, calculated } => StreamError::Checksum {
                path,
                what: Checksum::Attachment,
                saved,
                calculated,
                read_up_to,
            },
            // The writer puts a placeholder header with length u64::MAX in front of each chunk
            // and fills it in when the chunk ends: seen here, the writer stopped mid-chunk.
            McapError::RecordTooLarge {
                opcode: op::CHUNK,
                len: u64::MAX,
            } => StreamError::Unfinished { path, read_up_to },
            McapError::RecordTooLarge { opcode, len } => StreamError::TooLarge {
                path,
                what: format!("a record (opcode {opcode:#04x}) of {len} bytes"),
                limit: usize::MAX,
                read_up_to,
            },
            McapError::ChunkTooLarge(len) => StreamError::TooLarge {
                path,
                what: format!("a chunk of {len} bytes"),
                limit: usize::MAX,
                read_up_to,
            },
            other => StreamError::Corrupt {
                path,
                read_up_to,
                detail: other.to_string(),
            },
        }
    }

    pub(super) fn with_limit(mut self, limit: usize) -> Self {
        if let StreamError::TooLarge { limit: l, .. } = &mut self {
            *l = limit;
        }
        self
    }

    /// A short machine-friendly name of the error's kind (used in reports and tests).
    pub fn kind(&self) -> &'static str {
        match self {
            StreamError::Io { .. } => "io",
            StreamError::NotMcap { .. } => "not-mcap",
            StreamError::Truncated { .. } => "truncated",
            StreamError::Unfinished { .. } => "unfinished-chunk",
            StreamError::Checksum { what, .. } => match what {
                Checksum::Chunk => "crc-chunk",
                Checksum::DataSection => "crc-data",
                Checksum::SummarySection => "crc-summary",
                Checksum::Attachment => "crc-attachment",
            },
            StreamError::TooLarge { .. } => "too-large",
            StreamError::MissingCrc { .. } => "missing-crc",
            StreamError::Corrupt { .. } => "corrupt",
            StreamError::Statistics { .. } => "statistics",
        }
    }
}

/// Turns an error of the crate's reader into a [`StreamError`].
pub(crate) fn map_mcap_error(
    path: &Path,
    read_up_to: u64,
    err: McapError,
    limit: usize,
) -> StreamError {
    StreamError::from_mcap(path, read_up_to, err).with_limit(limit)
}
