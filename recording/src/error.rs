//! The one error type of the crate, [`RecordingError`]: what can be wrong with reading a
//! recording (the file, its MCAP, its contents), writing one, recovering one, comparing two
//! and writing their diff. Each message names the file and says what is wrong.

use std::io;
use std::path::PathBuf;

use mcap::McapError;

use crate::stream::{ACCEPT_MISSING_CRC_FLAG, Checksum};
use crate::{CONFIG_ATTACHMENT, METADATA_NAME};

/// Everything that can go wrong with a recording. Where a file was being read, `read_up_to` is
/// how many bytes of it had been read when the problem showed (the problem lies at or before
/// it).
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    // Reading: the file is missing, not MCAP, cut off, damaged (a checksum failed) or malformed.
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
    // Reading: the file is MCAP but not a recording this build reads.
    #[error(
        "{path}: no `{CONFIG_ATTACHMENT}` attachment: not a recording of this rig, or written by a tool that dropped it"
    )]
    MissingConfig { path: PathBuf },
    #[error("{path}: no `{METADATA_NAME}` metadata record: not a recording of this rig")]
    MissingMetadata { path: PathBuf },
    #[error(
        "{path}: recording format `{found}` is too old for this build (it reads {known}): record it again from its scenario (its `{CONFIG_ATTACHMENT}` attachment) with `rig run`"
    )]
    OldFormat {
        path: PathBuf,
        found: String,
        known: String,
    },
    #[error("{path}: recording format `{found}` is not one this build reads ({known})")]
    UnknownFormat {
        path: PathBuf,
        found: String,
        known: String,
    },
    #[error(
        "{path}: channel `{channel}` has schema {found}, expected `{expected}` ({expected_encoding})"
    )]
    UnknownSchema {
        path: PathBuf,
        channel: String,
        /// The schema's name and encodings, as found.
        found: String,
        expected: &'static str,
        expected_encoding: &'static str,
    },
    #[error("{path}: channel `{channel}` message {index}: {detail}")]
    BadMessage {
        path: PathBuf,
        channel: String,
        index: usize,
        detail: String,
    },
    #[error("{path}: embedded config: {detail}")]
    BadConfig { path: PathBuf, detail: String },
    #[error("{path}: channel `{channel}` has a gap: tick {after} is followed by tick {next}")]
    Gap {
        path: PathBuf,
        channel: String,
        after: u64,
        next: u64,
    },
    // Creating the output file.
    #[error("{path}: the file exists; a recording never replaces a file unless asked to (--force)")]
    Exists { path: PathBuf },
    #[error("{path}: is a directory, not a recording")]
    Directory { path: PathBuf },
    #[error("{path}: {cause}; a recording replaces nothing but a regular file, even with --force")]
    NotRegular { path: PathBuf, cause: io::Error },
    #[error("{path}: cannot create: {cause}")]
    Create { path: PathBuf, cause: io::Error },
    // Writing a recording.
    /// The disk (or the quota, or the file size limit) is full: the file holds every chunk
    /// completed before.
    #[error(
        "{path}: {what}: recording stopped at tick {tick}. The file keeps every chunk completed \
         before that; `rig recover {path} -o FIXED.mcap` (to a disk with free space) makes it a \
         complete recording"
    )]
    Full {
        path: PathBuf,
        tick: u64,
        what: &'static str,
    },
    #[error("{path}: writing failed at tick {tick}: {cause}")]
    WriteIo {
        path: PathBuf,
        tick: u64,
        cause: io::Error,
    },
    #[error("{path}: MCAP write failed at tick {tick}: {cause}")]
    Mcap {
        path: PathBuf,
        tick: u64,
        cause: McapError,
    },
    #[error("{path}: cannot put the new recording in place of the old one: {cause}")]
    Replace { path: PathBuf, cause: io::Error },
    /// A value that JSON cannot carry exactly (NaN or infinity) was about to be recorded.
    #[error("{channel} tick {tick}: field `{field}` is {value}, which a recording cannot hold")]
    NonFinite {
        channel: &'static str,
        tick: u64,
        field: &'static str,
        value: f64,
    },
    // Writing a diff recording.
    #[error("{path}: channel `{channel}` message {index} is not JSON: {detail}")]
    Json {
        path: PathBuf,
        channel: String,
        index: usize,
        detail: String,
    },
    // Comparing: a comparison could not be made.
    #[error("tolerance {given}: must be a finite number from 0 to 1")]
    BadTolerance { given: f64 },
    #[error("{side}: channel `{channel}` message {index} is not valid JSON: {detail}")]
    InvalidJson {
        side: String,
        channel: String,
        index: usize,
        detail: String,
    },
    #[error("channel `{channel}` is in neither recording (they have: {known})")]
    UnknownChannel { channel: String, known: String },
    // Recovering a damaged recording.
    #[error("{path}: cannot open the damaged recording: {cause}")]
    Open { path: PathBuf, cause: io::Error },
    #[error("{path}: cannot create the recovered file (it must not exist yet): {cause}")]
    CreateRecovered { path: PathBuf, cause: io::Error },
    #[error(
        "{path}: the disk is full: the recovered file could not be written; free some space or write it to another disk"
    )]
    DiskFull { path: PathBuf },
    #[error("{path}: writing the recovered file failed: {cause}")]
    WriteRecovered { path: PathBuf, cause: McapError },
    #[error("{path}: nothing could be recovered: {cause}")]
    Nothing {
        path: PathBuf,
        cause: Box<RecordingError>,
    },
}

impl RecordingError {
    /// Whether the error is in what the user gave (exit code 2 in the rig's commands): a file
    /// that is no readable recording of this rig (missing, damaged, another format), a
    /// comparison that cannot be made, a damaged file that cannot be opened or saves nothing,
    /// a recovered file that cannot be created. Writing errors (the output exists, the disk is
    /// full) are not.
    pub fn is_bad_input(&self) -> bool {
        use RecordingError::*;
        match self {
            Io { .. }
            | NotMcap { .. }
            | Truncated { .. }
            | Checksum { .. }
            | TooLarge { .. }
            | Unfinished { .. }
            | MissingCrc { .. }
            | Corrupt { .. }
            | Statistics { .. }
            | MissingConfig { .. }
            | MissingMetadata { .. }
            | OldFormat { .. }
            | UnknownFormat { .. }
            | UnknownSchema { .. }
            | BadMessage { .. }
            | BadConfig { .. }
            | Gap { .. }
            | BadTolerance { .. }
            | InvalidJson { .. }
            | UnknownChannel { .. }
            | Open { .. }
            | CreateRecovered { .. }
            | Nothing { .. } => true,
            Exists { .. }
            | Directory { .. }
            | NotRegular { .. }
            | Create { .. }
            | Full { .. }
            | WriteIo { .. }
            | Mcap { .. }
            | Replace { .. }
            | NonFinite { .. }
            | Json { .. }
            | DiskFull { .. }
            | WriteRecovered { .. } => false,
        }
    }
}
