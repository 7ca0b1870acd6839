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

use std::collections::{BTreeMap, HashSet};
use std::fs::File;
use std::io::{self, BufReader, Read};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use mcap::McapError;
use mcap::read::ChannelAccumulator;
use mcap::records::{Record, op};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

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
    fn from_mcap(path: &Path, read_up_to: u64, err: McapError) -> Self {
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

    fn with_limit(mut self, limit: usize) -> Self {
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
) -> Result<ReadSummary, StreamError> {
    Reader::open(path, options)?.read_to_end(on_item)
}

/// [`read_stream`] on any byte source; `path` only names it in errors.
pub fn read_from(
    source: impl Read,
    path: &Path,
    options: &ReadOptions,
    on_item: impl FnMut(Item<'_>) -> ControlFlow<()>,
) -> Result<ReadSummary, StreamError> {
    Reader::new(source, path, options).read_to_end(on_item)
}

/// Where a [`Reader`] is after [`Reader::read_until`].
#[derive(Debug)]
pub enum Progress {
    /// The visitor asked to pause after a whole top-level record; call again to go on.
    Paused,
    /// The file ended and every end-of-file check passed (or the visitor stopped the read).
    End(ReadSummary),
}

/// What a [`Reader`] hands its records to.
pub trait Visitor {
    /// One data-section record; [`ControlFlow::Break`] ends the read early.
    fn item(&mut self, item: Item<'_>) -> ControlFlow<()>;
    /// Asked after each top-level record (a chunk counts as one): whether to pause there.
    fn pause(&self) -> bool {
        false
    }
}

struct FnVisitor<F>(F);

impl<F: FnMut(Item<'_>) -> ControlFlow<()>> Visitor for FnVisitor<F> {
    fn item(&mut self, item: Item<'_>) -> ControlFlow<()> {
        (self.0)(item)
    }
}

/// A checked read of one file that can pause between records, so that a caller can pull what
/// it needs a chunk at a time.
pub struct Reader<R> {
    path: PathBuf,
    options: ReadOptions,
    pump: Pump<R>,
    state: State,
    ended: bool,
}

impl<R> std::fmt::Debug for Reader<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Reader")
            .field("path", &self.path)
            .field("bytes_read", &self.pump.fed)
            .finish_non_exhaustive()
    }
}

impl Reader<BufReader<File>> {
    /// Opens `path` for a checked read; only a regular file is opened
    /// ([`scenario::files::open_input`]).
    pub fn open(path: &Path, options: &ReadOptions) -> Result<Self, StreamError> {
        let file = scenario::files::open_input(path).map_err(|cause| StreamError::Io {
            path: path.to_path_buf(),
            cause,
        })?;
        Ok(Self::new(BufReader::new(file), path, options))
    }
}

impl<R: Read> Reader<R> {
    /// A checked read of `source`; `path` only names it in errors.
    pub fn new(source: R, path: &Path, options: &ReadOptions) -> Self {
        Self {
            path: path.to_path_buf(),
            options: options.clone(),
            pump: Pump::new(source, options),
            state: State::new(options),
            ended: false,
        }
    }

    /// Reads to the end, handing every record to `on_item`.
    pub fn read_to_end(
        &mut self,
        on_item: impl FnMut(Item<'_>) -> ControlFlow<()>,
    ) -> Result<ReadSummary, StreamError> {
        match self.read_until(&mut FnVisitor(on_item))? {
            Progress::End(summary) => Ok(summary),
            // FnVisitor never pauses.
            Progress::Paused => Err(StreamError::Corrupt {
                path: self.path.clone(),
                read_up_to: self.pump.fed,
                detail: "the read paused without being asked to".into(),
            }),
        }
    }

    /// Reads records into `visitor` until it asks to pause or the file ends. After an error
    /// or the end, every further call returns an error.
    pub fn read_until(&mut self, visitor: &mut impl Visitor) -> Result<Progress, StreamError> {
        let path = &self.path;
        if self.ended {
            return Err(StreamError::Corrupt {
                path: path.clone(),
                read_up_to: self.pump.fed,
                detail: "read past the end of the checked read".into(),
            });
        }
        let limit = self.options.record_length_limit;
        let state = &mut self.state;
        let mut stopped = false;
        let outcome = self.pump.run(|opcode, body, read_up_to| {
            let flow = state
                .record(opcode, body, &mut |item| visitor.item(item))
                .map_err(|e| e.into_read_error(path, read_up_to))?;
            stopped = flow.is_break();
            Ok::<_, StreamError>(if stopped || visitor.pause() {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            })
        });
        let end = match outcome {
            Ok(ControlFlow::Continue(())) => false,
            Ok(ControlFlow::Break(())) if !stopped => return Ok(Progress::Paused),
            Ok(ControlFlow::Break(())) => true,
            Err(e) => {
                self.ended = true;
                return Err(match e {
                    PumpError::Source(cause) => StreamError::Io {
                        path: path.clone(),
                        cause,
                    },
                    PumpError::Mcap(err) => map_mcap_error(path, self.pump.fed, err, limit),
                    PumpError::Handler(err) => err.with_limit(limit),
                });
            }
        };
        self.ended = true;
        let summary = ReadSummary {
            messages: state.messages.clone(),
            attachments: state.attachments,
            metadata: state.metadata,
            chunks: state.chunks,
            chunks_without_messages: state.chunks_without_messages,
            bytes_read: self.pump.fed,
            stopped_early: end,
        };
        if end {
            return Ok(Progress::End(summary));
        }
        if !state.saw_data_end || !state.saw_footer {
            // The crate requires the end magic, so this means a footer-less file that still
            // ended with the magic: treat it as cut off.
            return Err(StreamError::Truncated {
                path: path.clone(),
                read_up_to: self.pump.fed,
            });
        }
        if self.options.check_statistics {
            state
                .check_statistics()
                .map_err(|detail| StreamError::Statistics {
                    path: path.clone(),
                    detail,
                })?;
        }
        Ok(Progress::End(summary))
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

// ---------------------------------------------------------------------------------------------
// The pump: drives the sans-io reader from a byte source in bounded pieces.

pub(crate) enum PumpError<E> {
    /// Reading the source failed.
    Source(io::Error),
    /// The crate's reader rejected the bytes.
    Mcap(McapError),
    /// The record handler rejected a record.
    Handler(E),
}

pub(crate) struct Pump<R> {
    source: R,
    reader: LinearReader,
    piece_size: usize,
    /// Bytes handed to the reader so far.
    pub(crate) fed: u64,
}

impl<R: Read> Pump<R> {
    pub(crate) fn new(source: R, options: &ReadOptions) -> Self {
        Self::with_linear_options(source, options.linear_reader_options(), options.piece_size)
    }

    pub(crate) fn with_linear_options(
        source: R,
        options: LinearReaderOptions,
        piece_size: usize,
    ) -> Self {
        Self {
            source,
            reader: LinearReader::new_with_options(options),
            piece_size: piece_size.max(1),
            fed: 0,
        }
    }

    /// Feeds the reader until the file ends (`Ok(Continue)`), the handler breaks (`Ok(Break)`)
    /// or something fails. The handler gets (opcode, record body, bytes read so far).
    pub(crate) fn run<E>(
        &mut self,
        mut handler: impl FnMut(u8, &[u8], u64) -> Result<ControlFlow<()>, E>,
    ) -> Result<ControlFlow<()>, PumpError<E>> {
        loop {
            let event = match self.reader.next_event() {
                None => return Ok(ControlFlow::Continue(())),
                Some(Err(err)) => return Err(PumpError::Mcap(err)),
                Some(Ok(event)) => event,
            };
            match event {
                LinearReadEvent::ReadRequest(need) => {
                    let want = need.clamp(1, self.piece_size);
                    let buf = self.reader.insert(want);
                    let n = loop {
                        match self.source.read(buf) {
                            Ok(n) => break n,
                            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                            Err(e) => return Err(PumpError::Source(e)),
                        }
                    };
                    // n <= want is guaranteed by `Read`; 0 tells the reader the file ended.
                    self.reader.notify_read(n.min(want));
                    self.fed += n as u64;
                }
                LinearReadEvent::Record { opcode, data } => {
                    match handler(opcode, data, self.fed).map_err(PumpError::Handler)? {
                        ControlFlow::Continue(()) => {}
                        ControlFlow::Break(()) => return Ok(ControlFlow::Break(())),
                    }
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Record handling.

/// A problem found while handling one record (turned into a [`StreamError`] with the path).
#[derive(Debug)]
pub(crate) enum RecordError {
    Mcap(McapError),
    Structure(String),
    MissingCrc(Checksum),
}

impl RecordError {
    pub(crate) fn into_read_error(self, path: &Path, read_up_to: u64) -> StreamError {
        match self {
            RecordError::Mcap(e) => StreamError::from_mcap(path, read_up_to, e),
            RecordError::Structure(detail) => StreamError::Corrupt {
                path: path.to_path_buf(),
                read_up_to,
                detail,
            },
            RecordError::MissingCrc(what) => StreamError::MissingCrc {
                path: path.to_path_buf(),
                what,
            },
        }
    }
}

impl From<McapError> for RecordError {
    fn from(e: McapError) -> Self {
        RecordError::Mcap(e)
    }
}

/// Per-chunk bookkeeping.
#[derive(Default)]
struct ChunkTally {
    messages: u64,
    bounds: Option<(u64, u64)>,
}

/// The record-level state of one read: links channels to schemas, counts, and enforces where
/// each kind of record may appear.
pub(crate) struct State {
    channels: ChannelAccumulator<'static>,
    schema_ids: HashSet<u16>,
    chunk: ChunkTally,
    pub(crate) messages: BTreeMap<u16, u64>,
    pub(crate) attachments: u32,
    pub(crate) metadata: u32,
    pub(crate) chunks: u32,
    pub(crate) chunks_without_messages: u32,
    statistics: Option<mcap::records::Statistics>,
    pub(crate) saw_data_end: bool,
    pub(crate) saw_footer: bool,
    require_crcs: bool,
    record_length_limit: usize,
}

impl State {
    pub(crate) fn new(options: &ReadOptions) -> Self {
        Self {
            channels: ChannelAccumulator::default(),
            schema_ids: HashSet::new(),
            chunk: ChunkTally::default(),
            messages: BTreeMap::new(),
            attachments: 0,
            metadata: 0,
            chunks: 0,
            chunks_without_messages: 0,
            statistics: None,
            saw_data_end: false,
            saw_footer: false,
            require_crcs: options.require_crcs,
            record_length_limit: options.record_length_limit,
        }
    }

    /// Handles one top-level record.
    pub(crate) fn record(
        &mut self,
        opcode: u8,
        body: &[u8],
        on_item: &mut impl FnMut(Item<'_>) -> ControlFlow<()>,
    ) -> Result<ControlFlow<()>, RecordError> {
        if opcode == op::CHUNK {
            return self.chunk_record(body, on_item);
        }
        self.handle(opcode, body, false, on_item)
    }

    fn chunk_record(
        &mut self,
        body: &[u8],
        on_item: &mut impl FnMut(Item<'_>) -> ControlFlow<()>,
    ) -> Result<ControlFlow<()>, RecordError> {
        if self.saw_data_end {
            return Err(RecordError::Structure(
                "a chunk after the data end record".into(),
            ));
        }
        precheck(op::CHUNK, body).map_err(RecordError::Structure)?;
        let header = match mcap::parse_record(op::CHUNK, body)? {
            Record::Chunk { header, .. } => header,
            _ => {
                return Err(RecordError::Structure(
                    "chunk record did not parse as one".into(),
                ));
            }
        };
        if header.uncompressed_crc == 0 && self.require_crcs {
            return Err(RecordError::MissingCrc(Checksum::Chunk));
        }
        self.chunks += 1;
        self.chunk = ChunkTally::default();
        // A fresh reader per chunk sees the chunk record exactly as it is in the file, then the
        // end of its input: it ends cleanly only if the chunk's records fill the chunk exactly
        // (a record claiming more than is left is an error, not a read into the next chunk).
        // It decompresses the whole chunk and checks its CRC before yielding a record.
        let mut inner = LinearReader::new_with_options(
            LinearReaderOptions::default()
                .with_skip_start_magic(true)
                .with_skip_end_magic(true)
                .with_emit_chunks(false)
                .with_validate_chunk_crcs(true)
                .with_prevalidate_chunk_crcs(true)
                .with_record_length_limit(self.record_length_limit),
        );
        let len = u64::try_from(body.len())
            .map_err(|_| RecordError::Structure("chunk longer than u64".into()))?;
        let mut prefix = [0u8; 9];
        prefix[0] = op::CHUNK;
        prefix[1..].copy_from_slice(&len.to_le_bytes());
        let pieces: [&[u8]; 2] = [&prefix, body];
        let (mut piece, mut offset) = (0usize, 0usize);
        loop {
            let event = match inner.next_event() {
                None => break,
                Some(Err(McapError::UnexpectedEof)) => {
                    return Err(RecordError::Structure(
                        "a record inside a chunk runs past the chunk's end".into(),
                    ));
                }
                Some(Err(e)) => return Err(e.into()),
                Some(Ok(event)) => event,
            };
            match event {
                LinearReadEvent::ReadRequest(need) => {
                    while piece < pieces.len() && offset == pieces[piece].len() {
                        piece += 1;
                        offset = 0;
                    }
                    let Some(src) = pieces.get(piece) else {
                        // Everything was fed: tell the reader its input ended.
                        inner.notify_read(0);
                        continue;
                    };
                    let n = need.clamp(1, src.len() - offset);
                    inner.insert(n).copy_from_slice(&src[offset..offset + n]);
                    inner.notify_read(n);
                    offset += n;
                }
                LinearReadEvent::Record { opcode, data } => {
                    if self.handle(opcode, data, true, on_item)?.is_break() {
                        return Ok(ControlFlow::Break(()));
                    }
                }
            }
        }
        match self.chunk.bounds {
            None => self.chunks_without_messages += 1,
            Some((start, end)) => {
                if (start, end) != (header.message_start_time, header.message_end_time) {
                    return Err(RecordError::Structure(format!(
                        "chunk header says its messages span {}..{} ns, they span {start}..{end} ns",
                        header.message_start_time, header.message_end_time
                    )));
                }
            }
        }
        Ok(ControlFlow::Continue(()))
    }

    fn handle(
        &mut self,
        opcode: u8,
        body: &[u8],
        in_chunk: bool,
        on_item: &mut impl FnMut(Item<'_>) -> ControlFlow<()>,
    ) -> Result<ControlFlow<()>, RecordError> {
        if self.saw_footer {
            return Err(RecordError::Structure("a record after the footer".into()));
        }
        let past_data_end = self.saw_data_end;
        let misplaced = |what: &str| {
            Err(RecordError::Structure(if in_chunk {
                format!("a {what} record inside a chunk")
            } else {
                format!("a {what} record after the data end record")
            }))
        };
        match opcode {
            // Chunks hold schemas, channels and messages only.
            op::SCHEMA | op::CHANNEL | op::MESSAGE => {}
            o if o >= 0x80 => return Ok(ControlFlow::Continue(())), // private records
            _ if in_chunk => return misplaced(&format!("{opcode:#04x}")),
            // Records that carry nothing the caller needs are not parsed: the data-section and
            // summary CRCs cover them, and leaving their parsers out shrinks what bad input
            // can reach.
            op::MESSAGE_INDEX
            | op::CHUNK_INDEX
            | op::ATTACHMENT_INDEX
            | op::METADATA_INDEX
            | op::SUMMARY_OFFSET => return Ok(ControlFlow::Continue(())),
            _ => {}
        }
        precheck(opcode, body).map_err(RecordError::Structure)?;
        let record = mcap::parse_record(opcode, body)?;
        let flow = match record {
            Record::Header(h) => {
                if past_data_end {
                    return misplaced("header");
                }
                on_item(Item::Header {
                    profile: &h.profile,
                    library: &h.library,
                })
            }
            Record::Schema { header, data } => {
                let (id, name, encoding) =
                    (header.id, header.name.clone(), header.encoding.clone());
                // Rejects id 0 and a redefinition that differs (the summary repeats schemas).
                self.channels.add_schema_from_slice(header, &data)?;
                self.schema_ids.insert(id);
                if past_data_end {
                    ControlFlow::Continue(())
                } else {
                    on_item(Item::Schema {
                        id,
                        name: &name,
                        encoding: &encoding,
                        data: &data,
                    })
                }
            }
            Record::Channel(c) => {
                // Rejects an unknown schema and a redefinition that differs.
                self.channels.add_channel(c.clone())?;
                if past_data_end {
                    ControlFlow::Continue(())
                } else {
                    on_item(Item::Channel {
                        id: c.id,
                        schema_id: c.schema_id,
                        topic: &c.topic,
                        message_encoding: &c.message_encoding,
                        metadata: &c.metadata,
                    })
                }
            }
            Record::Message { header, data } => {
                if past_data_end {
                    return misplaced("message");
                }
                let Some(channel) = self.channels.get(header.channel_id) else {
                    return Err(RecordError::Mcap(McapError::UnknownChannel(
                        header.sequence,
                        header.channel_id,
                    )));
                };
                *self.messages.entry(header.channel_id).or_insert(0) += 1;
                if in_chunk {
                    self.chunk.messages += 1;
                    let t = header.log_time;
                    self.chunk.bounds = Some(match self.chunk.bounds {
                        None => (t, t),
                        Some((s, e)) => (s.min(t), e.max(t)),
                    });
                }
                on_item(Item::Message {
                    channel_id: header.channel_id,
                    topic: &channel.topic,
                    sequence: header.sequence,
                    log_time: header.log_time,
                    publish_time: header.publish_time,
                    data: &data,
                })
            }
            Record::Attachment {
                header, data, crc, ..
            } => {
                if past_data_end {
                    return misplaced("attachment");
                }
                // The crate's parser has already checked a non-zero CRC.
                if crc == 0 && self.require_crcs {
                    return Err(RecordError::MissingCrc(Checksum::Attachment));
                }
                self.attachments += 1;
                on_item(Item::Attachment {
                    name: &header.name,
                    media_type: &header.media_type,
                    log_time: header.log_time,
                    create_time: header.create_time,
                    data: &data,
                })
            }
            Record::Metadata(m) => {
                if past_data_end {
                    return misplaced("metadata");
                }
                self.metadata += 1;
                on_item(Item::Metadata {
                    name: &m.name,
                    metadata: &m.metadata,
                })
            }
            Record::DataEnd(d) => {
                if past_data_end {
                    return misplaced("second data end");
                }
                // The crate has already compared a non-zero CRC with the bytes read.
                if d.data_section_crc == 0 && self.require_crcs {
                    return Err(RecordError::MissingCrc(Checksum::DataSection));
                }
                self.saw_data_end = true;
                ControlFlow::Continue(())
            }
            Record::Statistics(s) => {
                if !past_data_end || self.statistics.is_some() {
                    return Err(RecordError::Structure(
                        "a statistics record outside the summary, or two of them".into(),
                    ));
                }
                self.statistics = Some(s);
                ControlFlow::Continue(())
            }
            Record::Footer(f) => {
                if !past_data_end {
                    return Err(RecordError::Structure(
                        "a footer without a data end record before it".into(),
                    ));
                }
                if f.summary_crc == 0 && self.require_crcs {
                    return Err(RecordError::MissingCrc(Checksum::SummarySection));
                }
                self.saw_footer = true;
                ControlFlow::Continue(())
            }
            // Unknown public opcodes are skipped, as the specification asks.
            _ => ControlFlow::Continue(()),
        };
        Ok(flow)
    }

    fn check_statistics(&self) -> Result<(), String> {
        let Some(s) = &self.statistics else {
            return Ok(());
        };
        let total: u64 = self.messages.values().sum();
        if s.message_count != total {
            return Err(format!(
                "it counts {} messages, the file holds {total}",
                s.message_count
            ));
        }
        for (id, &count) in &s.channel_message_counts {
            let read = self.messages.get(id).copied().unwrap_or(0);
            if read != count {
                return Err(format!(
                    "it counts {count} messages on channel {id}, the file holds {read}"
                ));
            }
        }
        if let Some((id, read)) = self
            .messages
            .iter()
            .find(|(id, _)| !s.channel_message_counts.contains_key(id))
            .filter(|_| !s.channel_message_counts.is_empty())
        {
            return Err(format!(
                "it omits channel {id}, which holds {read} messages"
            ));
        }
        if s.attachment_count != self.attachments || s.metadata_count != self.metadata {
            return Err(format!(
                "it counts {} attachments and {} metadata records, the file holds {} and {}",
                s.attachment_count, s.metadata_count, self.attachments, self.metadata
            ));
        }
        if s.chunk_count != self.chunks {
            return Err(format!(
                "it counts {} chunks, the file holds {}",
                s.chunk_count, self.chunks
            ));
        }
        if usize::from(s.schema_count) != self.schema_ids.len() {
            return Err(format!(
                "it counts {} schemas, the file declares {}",
                s.schema_count,
                self.schema_ids.len()
            ));
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Structural pre-check: every length prefix must fit in the record before the crate parses it.

struct Walk<'a> {
    rest: &'a [u8],
    what: &'static str,
}

impl<'a> Walk<'a> {
    fn new(body: &'a [u8], what: &'static str) -> Self {
        Self { rest: body, what }
    }

    fn short(&self, field: &str) -> String {
        format!("{} record too short for its {field}", self.what)
    }

    fn take(&mut self, n: usize, field: &str) -> Result<&'a [u8], String> {
        if self.rest.len() < n {
            return Err(self.short(field));
        }
        let (head, tail) = self.rest.split_at(n);
        self.rest = tail;
        Ok(head)
    }

    fn u32(&mut self, field: &str) -> Result<u32, String> {
        let b = self.take(4, field)?;
        let mut a = [0u8; 4];
        a.copy_from_slice(b);
        Ok(u32::from_le_bytes(a))
    }

    fn u64(&mut self, field: &str) -> Result<u64, String> {
        let b = self.take(8, field)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }

    /// A u32 length and that many bytes.
    fn prefixed(&mut self, field: &str) -> Result<&'a [u8], String> {
        let len = self.u32(field)?;
        let len = usize::try_from(len).map_err(|_| self.short(field))?;
        if len > self.rest.len() {
            return Err(format!(
                "{} record: {field} claims {len} bytes, {} remain",
                self.what,
                self.rest.len()
            ));
        }
        self.take(len, field)
    }

    /// A string→string map: u32 byte length, then (string, string) pairs filling it exactly.
    fn string_map(&mut self, field: &str) -> Result<(), String> {
        let bytes = self.prefixed(field)?;
        let mut inner = Walk::new(bytes, self.what);
        while !inner.rest.is_empty() {
            inner.prefixed(field)?;
            inner.prefixed(field)?;
        }
        Ok(())
    }
}

/// Checks the length prefixes of the records the reader parses.
fn precheck(opcode: u8, body: &[u8]) -> Result<(), String> {
    match opcode {
        op::HEADER => {
            let mut w = Walk::new(body, "header");
            w.prefixed("profile")?;
            w.prefixed("library")?;
        }
        op::SCHEMA => {
            let mut w = Walk::new(body, "schema");
            w.take(2, "id")?;
            w.prefixed("name")?;
            w.prefixed("encoding")?;
            w.prefixed("data")?;
        }
        op::CHANNEL => {
            let mut w = Walk::new(body, "channel");
            w.take(4, "ids")?;
            w.prefixed("topic")?;
            w.prefixed("message encoding")?;
            w.string_map("metadata")?;
        }
        op::MESSAGE => {
            Walk::new(body, "message").take(2 + 4 + 8 + 8, "header")?;
        }
        op::CHUNK => {
            let mut w = Walk::new(body, "chunk");
            w.take(8 + 8 + 8 + 4, "header")?;
            w.prefixed("compression")?;
            w.take(8, "compressed size")?;
        }
        op::ATTACHMENT => {
            let mut w = Walk::new(body, "attachment");
            w.take(16, "times")?;
            w.prefixed("name")?;
            w.prefixed("media type")?;
            let len = w.u64("data length")?;
            let len = usize::try_from(len).map_err(|_| w.short("data"))?;
            w.take(len, "data")?;
            w.take(4, "crc")?;
        }
        op::METADATA => {
            let mut w = Walk::new(body, "metadata");
            w.prefixed("name")?;
            w.string_map("metadata")?;
        }
        _ => {}
    }
    Ok(())
}
