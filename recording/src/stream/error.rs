//! What can be wrong with a recording, as the reader reports it: the reader's errors of
//! [`RecordingError`], and which checksum failed.

use std::path::Path;

use mcap::McapError;
use mcap::records::op;

use crate::RecordingError;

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

impl RecordingError {
    pub(super) fn from_mcap(path: &Path, read_up_to: u64, err: McapError) -> Self {
        let path = path.to_path_buf();
        match err {
            McapError::BadMagic if read_up_to <= mcap::MAGIC.len() as u64 => {
                RecordingError::NotMcap { path }
            }
            // Not even the magic: an empty file, or a few bytes of something else.
            McapError::UnexpectedEof if read_up_to < mcap::MAGIC.len() as u64 => {
                RecordingError::NotMcap { path }
            }
            McapError::UnexpectedEof => RecordingError::Truncated { path, read_up_to },
            McapError::BadChunkCrc { saved, calculated } => RecordingError::Checksum {
                path,
                what: Checksum::Chunk,
                saved,
                calculated,
                read_up_to,
            },
            McapError::BadDataCrc { saved, calculated } => RecordingError::Checksum {
                path,
                what: Checksum::DataSection,
                saved,
                calculated,
                read_up_to,
            },
            McapError::BadSummaryCrc { saved, calculated } => RecordingError::Checksum {
                path,
                what: Checksum::SummarySection,
                saved,
                calculated,
                read_up_to,
            },
            McapError::BadAttachmentCrc { saved, calculated } => RecordingError::Checksum {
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
            } => RecordingError::Unfinished { path, read_up_to },
            McapError::RecordTooLarge { opcode, len } => RecordingError::TooLarge {
                path,
                what: format!("a record (opcode {opcode:#04x}) of {len} bytes"),
                limit: usize::MAX,
                read_up_to,
            },
            McapError::ChunkTooLarge(len) => RecordingError::TooLarge {
                path,
                what: format!("a chunk of {len} bytes"),
                limit: usize::MAX,
                read_up_to,
            },
            other => RecordingError::Corrupt {
                path,
                read_up_to,
                detail: other.to_string(),
            },
        }
    }

    pub(super) fn with_limit(mut self, limit: usize) -> Self {
        if let RecordingError::TooLarge { limit: l, .. } = &mut self {
            *l = limit;
        }
        self
    }

    /// A short machine-friendly name of the kind of a reader's error (used in reports and
    /// tests): what is wrong with the file; `None` for the other errors.
    pub fn kind(&self) -> Option<&'static str> {
        Some(match self {
            RecordingError::Io { .. } => "io",
            RecordingError::NotMcap { .. } => "not-mcap",
            RecordingError::Truncated { .. } => "truncated",
            RecordingError::Unfinished { .. } => "unfinished-chunk",
            RecordingError::Checksum { what, .. } => match what {
                Checksum::Chunk => "crc-chunk",
                Checksum::DataSection => "crc-data",
                Checksum::SummarySection => "crc-summary",
                Checksum::Attachment => "crc-attachment",
            },
            RecordingError::TooLarge { .. } => "too-large",
            RecordingError::MissingCrc { .. } => "missing-crc",
            RecordingError::Corrupt { .. } => "corrupt",
            RecordingError::Statistics { .. } => "statistics",
            _ => return None,
        })
    }
}

/// Turns an error of the crate's reader into a [`RecordingError`].
pub(crate) fn map_mcap_error(
    path: &Path,
    read_up_to: u64,
    err: McapError,
    limit: usize,
) -> RecordingError {
    RecordingError::from_mcap(path, read_up_to, err).with_limit(limit)
}
