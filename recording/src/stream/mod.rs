//! Checked, bounded, streaming reading of an MCAP file with `mcap` 0.26's own
//! [`mcap::sans_io::LinearReader`]: the one way this crate reads recordings.
//!
//! * **Streaming:** the file is read through a [`BufReader`] in pieces of at most
//!   [`ReadOptions::piece_size`] bytes; it is never loaded whole.
//! * **Bounded:** no record, compressed chunk or decompressed chunk larger than
//!   [`ReadOptions::record_length_limit`] is buffered (the crate's `record_length_limit`), and
//!   every length-prefixed string inside a record is checked against the record's size before
//!   the crate parses it (its parser, binrw, reserves a string's claimed length up front).
//! * **Checked:** each chunk's CRC is verified *before* any of its records is handed out
//!   (`prevalidate_chunk_crcs`), the data-section CRC at the Data End record, the
//!   summary-section CRC at the Footer, each attachment's CRC, the end magic and that nothing
//!   follows it; the chunk header's time range against its messages, where each record kind may
//!   appear, schema/channel links and redefinitions, and the Statistics record against what was
//!   read. With [`ReadOptions::require_crcs`] a file whose writer left a CRC out (stored 0) is
//!   refused, so every byte of an accepted file was covered by a checksum.
//!
//! Two `LinearReader`s do the work: the top-level one yields chunk records whole (so their
//! headers can be checked, and a writer's unfinished placeholder chunk recognised), a second one
//! reads the records inside each chunk.
//!
//! Records reach the caller as borrowed [`Item`]s, in file order, data-section records only
//! (the summary's repeated schemas and channels are checked, not handed out again). They reach
//! it *before* the end-of-file checks run: a caller that must not act on a file that turns out
//! to be corrupt keeps what it was given until the read returns `Ok`. [`Reader`] can pause after
//! any top-level record, so a caller can pull messages one chunk at a time.
//!
//! Nothing here panics on bad input and nothing unwraps file data. Measured in
//! `notes/mcap-0.26-findings.md`: every one of 2 000 single-bit flips in a golden is refused,
//! where the crate's `MessageStream` accepted 1 055 with changed messages.

use std::collections::BTreeMap;
use std::io::Read;
use std::ops::ControlFlow;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use mcap::sans_io::LinearReaderOptions;

mod checks;
mod chunk;
mod error;
mod pump;
mod reader;
mod records;

use crate::RecordingError;
pub use error::Checksum;
pub(crate) use error::map_mcap_error;
pub(crate) use pump::{Pump, PumpError};
pub use reader::{Progress, Reader, Visitor};
pub(crate) use records::State;

/// The rig's chunks are at most 4 MiB uncompressed (recordings of older builds 256 KiB) and its attachments a few KiB: 64 MiB leaves a wide
/// margin and still bounds what a corrupt length can make the reader buffer.
pub const DEFAULT_RECORD_LENGTH_LIMIT: usize = 64 * 1024 * 1024;
/// Bytes asked of the `BufReader` per read.
pub const DEFAULT_PIECE_SIZE: usize = 64 * 1024;

/// Whether this process reads files whose writer left CRCs out (`rig --accept-missing-crc`).
static ACCEPT_MISSING_CRCS: AtomicBool = AtomicBool::new(false);

/// From now on, the process reads recordings whose writer stored a CRC as 0 (the MCAP
/// specification's "not available", which Python's `mcap` writer leaves in the data-section
/// CRC): [`ReadOptions::default`] no longer requires CRCs. The CRCs that are there are still
/// checked. The tools' `--accept-missing-crc` flag calls this once, before reading anything.
pub fn accept_missing_crcs() {
    ACCEPT_MISSING_CRCS.store(true, Ordering::Relaxed);
}

/// The flag that reads such files anyway, as the refusal names it.
pub const ACCEPT_MISSING_CRC_FLAG: &str = "--accept-missing-crc";

/// How strictly and with how much memory a recording is read.
#[derive(Debug, Clone)]
pub struct ReadOptions {
    /// Largest record, compressed chunk or decompressed chunk the reader will buffer.
    pub record_length_limit: usize,
    /// Bytes read from the file per request (a request asking for less reads less).
    pub piece_size: usize,
    /// Refuse a file whose Data End or Footer carries CRC 0 ("not computed"): with both present,
    /// every byte of the file is covered by a checksum. Off for files from foreign writers.
    pub require_crcs: bool,
    /// Check the data-section CRC (at the Data End record, i.e. after all messages were handed
    /// out). Chunk CRCs are always checked, before a chunk's records are handed out. Off only
    /// to measure what the chunk CRCs alone catch.
    pub validate_data_section_crc: bool,
    /// Compare the Statistics record with the counts actually read.
    pub check_statistics: bool,
}

impl Default for ReadOptions {
    fn default() -> Self {
        Self {
            record_length_limit: DEFAULT_RECORD_LENGTH_LIMIT,
            piece_size: DEFAULT_PIECE_SIZE,
            require_crcs: !ACCEPT_MISSING_CRCS.load(Ordering::Relaxed),
            validate_data_section_crc: true,
            check_statistics: true,
        }
    }
}

impl ReadOptions {
    /// The crate-level options this module uses: everything the crate can check, checked.
    pub fn linear_reader_options(&self) -> LinearReaderOptions {
        LinearReaderOptions::default()
            .with_skip_start_magic(false)
            .with_skip_end_magic(false)
            .with_check_finishes_after_end_magic(true)
            // Chunks come out whole so that their headers can be checked; `State` reads their
            // records with a second reader that validates each chunk's CRC first.
            .with_emit_chunks(true)
            .with_validate_data_section_crc(self.validate_data_section_crc)
            .with_validate_summary_section_crc(true)
            .with_record_length_limit(self.record_length_limit)
    }
}

/// One data-section record, borrowed from the reader's buffers for the duration of the callback.
#[derive(Debug)]
pub enum Item<'a> {
    Header {
        profile: &'a str,
        library: &'a str,
    },
    Schema {
        id: u16,
        name: &'a str,
        encoding: &'a str,
        data: &'a [u8],
    },
    Channel {
        id: u16,
        schema_id: u16,
        topic: &'a str,
        message_encoding: &'a str,
        metadata: &'a BTreeMap<String, String>,
    },
    Message {
        channel_id: u16,
        /// The topic of the channel, which the reader has already checked was declared.
        topic: &'a str,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        data: &'a [u8],
    },
    Attachment {
        name: &'a str,
        media_type: &'a str,
        log_time: u64,
        create_time: u64,
        data: &'a [u8],
    },
    Metadata {
        name: &'a str,
        metadata: &'a BTreeMap<String, String>,
    },
}

/// What a complete read found.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ReadSummary {
    /// Messages per channel id.
    pub messages: BTreeMap<u16, u64>,
    pub attachments: u32,
    pub metadata: u32,
    pub chunks: u32,
    /// Chunks that hold no message (viewers on `@mcap/core` < 2.1.7 refuse them).
    pub chunks_without_messages: u32,
    /// Bytes read from the file.
    pub bytes_read: u64,
    /// The callback asked to stop: the end-of-file checks did not run.
    pub stopped_early: bool,
}

/// Reads `path` start to end, checking everything (see the module docs), and hands each
/// data-section record to `on_item`. Returning [`ControlFlow::Break`] stops the read early
/// (`Ok` with [`ReadSummary::stopped_early`] set).
pub fn read_stream(
    path: &Path,
    options: &ReadOptions,
    on_item: impl FnMut(Item<'_>) -> ControlFlow<()>,
) -> Result<ReadSummary, RecordingError> {
    Reader::open(path, options)?.read_to_end(on_item)
}

/// [`read_stream`] on any byte source; `path` only names it in errors.
pub fn read_from(
    source: impl Read,
    path: &Path,
    options: &ReadOptions,
    on_item: impl FnMut(Item<'_>) -> ControlFlow<()>,
) -> Result<ReadSummary, RecordingError> {
    Reader::new(source, path, options).read_to_end(on_item)
}
