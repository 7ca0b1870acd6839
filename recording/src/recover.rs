//! Recovering a recording whose writer stopped early (killed, crashed, disk full): everything
//! before the first damage is copied into a new, complete, indexed MCAP file.
//!
//! The damaged file is read with the same checked, bounded reader as [`crate::stream`] (the
//! crate's `sans_io::LinearReader`), start to end, until the first error: a cut-off record, the
//! writer's unfinished placeholder chunk, a checksum mismatch, anything else. Every record
//! before that point is kept: each complete chunk whose CRC matched (a chunk's records are handed
//! out only after its CRC was checked), and the records outside chunks (schemas, channels,
//! attachments, metadata, unchunked messages). They are written with the crate's
//! [`mcap::Writer`], which adds message indexes, chunk indexes and the summary.
//!
//! The recovered messages are therefore an exact prefix, in file order, of what the writer wrote.
//! Schema and channel ids, sequence numbers and both timestamps are kept.
//!
//! The output never holds a chunk without messages (viewers on `@mcap/core` < 2.1.7 refuse
//! those): schemas and channels are registered with the writer only right before a message, so
//! they always share a chunk with one. A channel that no recovered message uses is left out,
//! unless a chunk with a message is still open at the end.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, BufReader, BufWriter};
use std::ops::ControlFlow;
use std::path::Path;

use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, McapError, WriteOptions, Writer};

use crate::RecordingError;
use crate::stream::{self, Item, Pump, ReadOptions, State};

/// What a recovery saved.
#[derive(Debug)]
pub struct RecoverReport {
    /// Messages saved per topic.
    pub messages: BTreeMap<String, u64>,
    /// The largest log time among the saved messages.
    pub last_log_time: Option<u64>,
    pub attachments: u32,
    pub metadata: u32,
    /// Complete chunks read from the damaged file.
    pub chunks: u32,
    /// Bytes of the damaged file read before reading stopped.
    pub bytes_read: u64,
    /// Why reading stopped before the end; `None` when the input was a complete, valid file.
    pub stopped_by: Option<RecordingError>,
    /// Channels that no saved message uses and that could not be written without a chunk of
    /// their own (topics).
    pub channels_left_out: Vec<String>,
}

impl RecoverReport {
    pub fn total_messages(&self) -> u64 {
        self.messages.values().sum()
    }

    /// Ticks saved completely: the smallest message count among `topics` (for the rig, the
    /// per-tick channels such as `/plant/state`, `/controller/command`).
    pub fn complete_ticks(&self, topics: &[&str]) -> u64 {
        topics
            .iter()
            .map(|t| self.messages.get(*t).copied().unwrap_or(0))
            .min()
            .unwrap_or(0)
    }
}

/// True when an MCAP write failed because the disk (or quota) is full.
pub fn is_storage_full(e: &McapError) -> bool {
    match e {
        McapError::Io(io) => matches!(
            io.kind(),
            io::ErrorKind::StorageFull | io::ErrorKind::QuotaExceeded | io::ErrorKind::FileTooLarge
        ),
        _ => false,
    }
}

/// Recovers `damaged` into `fixed` (which must not exist) with the rig's writer options
/// ([`crate::writer::write_options`]).
pub fn recover(damaged: &Path, fixed: &Path) -> Result<RecoverReport, RecordingError> {
    recover_with(damaged, fixed, crate::writer::write_options())
}

/// Recovers `damaged` into `fixed` (which must not exist), writing with `options` (its library
/// string is replaced by the damaged file's, marked as recovered).
pub fn recover_with(
    damaged: &Path,
    fixed: &Path,
    options: WriteOptions,
) -> Result<RecoverReport, RecordingError> {
    let result = recover_inner(damaged, fixed, options);
    if let Err(e) = &result {
        // Never leave a half-written output behind (it was created by this call).
        if !matches!(
            e,
            RecordingError::Open { .. } | RecordingError::CreateRecovered { .. }
        ) {
            let _ = std::fs::remove_file(fixed);
        }
    }
    result
}

fn recover_inner(
    damaged: &Path,
    fixed: &Path,
    options: WriteOptions,
) -> Result<RecoverReport, RecordingError> {
    let input = scenario::files::open_input(damaged).map_err(|cause| RecordingError::Open {
        path: damaged.to_path_buf(),
        cause,
    })?;
    let output = File::create_new(fixed).map_err(|cause| RecordingError::CreateRecovered {
        path: fixed.to_path_buf(),
        cause,
    })?;
    let write_err = |cause: McapError| {
        if is_storage_full(&cause) {
            RecordingError::DiskFull {
                path: fixed.to_path_buf(),
            }
        } else {
            RecordingError::WriteRecovered {
                path: fixed.to_path_buf(),
                cause,
            }
        }
    };

    // Recovery reads like the checked reader, except that CRCs a foreign writer left out are
    // tolerated (such chunks are read unchecked) and the counts in a summary are not compared.
    let read_options = ReadOptions {
        require_crcs: false,
        check_statistics: false,
        ..ReadOptions::default()
    };
    let mut pump = Pump::new(BufReader::new(input), &read_options);
    let mut state = State::new(&read_options);
    let mut sink = Sink::new(options, output);
    let outcome = pump.run(|opcode, body, read_up_to| {
        state
            .record(opcode, body, &mut |item| sink.item(item))
            .map_err(|e| e.into_read_error(damaged, read_up_to))
    });
    if let Some(e) = sink.failed.take() {
        return Err(write_err(e));
    }
    let stopped_by = why_reading_stopped(outcome, &state, pump.fed, damaged, &read_options);
    if sink.writer.is_none() {
        // Not even a header: nothing to write.
        return Err(RecordingError::Nothing {
            path: damaged.to_path_buf(),
            cause: Box::new(stopped_by.unwrap_or(RecordingError::Truncated {
                path: damaged.to_path_buf(),
                read_up_to: pump.fed,
            })),
        });
    }
    // A damaged file whose damage comes before its first message: a copy would hold no
    // message, which is no recording of the run.
    if sink.messages.is_empty()
        && let Some(cause) = stopped_by
    {
        return Err(RecordingError::Nothing {
            path: damaged.to_path_buf(),
            cause: Box::new(cause),
        });
    }
    let channels_left_out = sink.finish_file().map_err(write_err)?;
    Ok(RecoverReport {
        messages: sink.messages,
        last_log_time: sink.last_log_time,
        attachments: state.attachments,
        metadata: state.metadata,
        chunks: state.chunks,
        bytes_read: pump.fed,
        stopped_by,
        channels_left_out,
    })
}

/// Why reading the damaged file stopped before its footer, or `None` if it did not.
fn why_reading_stopped(
    outcome: Result<ControlFlow<()>, stream::PumpError<RecordingError>>,
    state: &State,
    read_up_to: u64,
    damaged: &Path,
    read_options: &ReadOptions,
) -> Option<RecordingError> {
    match outcome {
        Ok(_) if state.saw_footer => None,
        Ok(_) => Some(RecordingError::Truncated {
            path: damaged.to_path_buf(),
            read_up_to,
        }),
        Err(stream::PumpError::Source(cause)) => Some(RecordingError::Io {
            path: damaged.to_path_buf(),
            cause,
        }),
        Err(stream::PumpError::Mcap(e)) => Some(stream::map_mcap_error(
            damaged,
            read_up_to,
            e,
            read_options.record_length_limit,
        )),
        Err(stream::PumpError::Handler(e)) => Some(e),
    }
}

struct PendingSchema {
    name: String,
    encoding: String,
    data: Vec<u8>,
}

struct PendingChannel {
    id: u16,
    schema_id: u16,
    topic: String,
    message_encoding: String,
    metadata: BTreeMap<String, String>,
}

/// Writes what the reader hands out into the recovered file.
struct Sink {
    options: Option<WriteOptions>,
    out: Option<BufWriter<File>>,
    writer: Option<Writer<BufWriter<File>>>,
    pending_schemas: BTreeMap<u16, PendingSchema>,
    pending_channels: Vec<PendingChannel>,
    /// A chunk holding a message is open (the last write was a message).
    last_was_message: bool,
    failed: Option<McapError>,
    topics: BTreeMap<u16, String>,
    messages: BTreeMap<String, u64>,
    last_log_time: Option<u64>,
}

impl Sink {
    fn new(options: WriteOptions, output: File) -> Self {
        Sink {
            options: Some(options),
            out: Some(BufWriter::new(output)),
            writer: None,
            pending_schemas: BTreeMap::new(),
            pending_channels: Vec::new(),
            last_was_message: false,
            failed: None,
            topics: BTreeMap::new(),
            messages: BTreeMap::new(),
            last_log_time: None,
        }
    }

    /// Declares what is left, ends the copy and makes it durable; the channels left out.
    fn finish_file(&mut self) -> Result<Vec<String>, McapError> {
        let channels_left_out = self.finish_channels()?;
        let Some(mut writer) = self.writer.take() else {
            return Err(McapError::AttemptedWriteAfterFailure);
        };
        writer.finish()?;
        let file = writer
            .into_inner()
            .into_inner()
            .map_err(|e| McapError::Io(e.into_error()))?;
        file.sync_all().map_err(McapError::Io)?;
        Ok(channels_left_out)
    }

    fn item(&mut self, item: Item<'_>) -> ControlFlow<()> {
        match self.write(item) {
            Ok(()) => ControlFlow::Continue(()),
            Err(e) => {
                self.failed = Some(e);
                ControlFlow::Break(())
            }
        }
    }

    /// The writer, created on first use (with the damaged file's library string if its header
    /// came first).
    fn writer(&mut self, library: Option<&str>) -> Result<&mut Writer<BufWriter<File>>, McapError> {
        if self.writer.is_none() {
            let (Some(options), Some(out)) = (self.options.take(), self.out.take()) else {
                return Err(McapError::AttemptedWriteAfterFailure);
            };
            let library = match library {
                Some(l) if !l.is_empty() => format!("{l} (recovered)"),
                _ => "recovered".to_string(),
            };
            self.writer = Some(Writer::with_options(out, options.library(library))?);
        }
        match self.writer.as_mut() {
            Some(w) => Ok(w),
            None => Err(McapError::AttemptedWriteAfterFailure),
        }
    }

    fn write(&mut self, item: Item<'_>) -> Result<(), McapError> {
        match item {
            Item::Header { library, .. } => {
                self.writer(Some(library))?;
            }
            Item::Schema {
                id,
                name,
                encoding,
                data,
            } => {
                self.writer(None)?;
                self.pending_schemas.insert(
                    id,
                    PendingSchema {
                        name: name.to_string(),
                        encoding: encoding.to_string(),
                        data: data.to_vec(),
                    },
                );
            }
            Item::Channel {
                id,
                schema_id,
                topic,
                message_encoding,
                metadata,
            } => {
                self.writer(None)?;
                self.topics.insert(id, topic.to_string());
                self.pending_channels.push(PendingChannel {
                    id,
                    schema_id,
                    topic: topic.to_string(),
                    message_encoding: message_encoding.to_string(),
                    metadata: metadata.clone(),
                });
            }
            Item::Message {
                channel_id,
                topic,
                sequence,
                log_time,
                publish_time,
                data,
            } => {
                // Schemas and channels go into the chunk that this message opens or continues.
                self.register_pending()?;
                self.writer(None)?.write_to_known_channel(
                    &MessageHeader {
                        channel_id,
                        sequence,
                        log_time,
                        publish_time,
                    },
                    data,
                )?;
                self.last_was_message = true;
                *self.messages.entry(topic.to_string()).or_insert(0) += 1;
                self.last_log_time = Some(self.last_log_time.map_or(log_time, |t| t.max(log_time)));
            }
            Item::Attachment {
                name,
                media_type,
                log_time,
                create_time,
                data,
            } => {
                // Ends the open chunk, which holds a message if there is one.
                self.writer(None)?.attach(&Attachment {
                    log_time,
                    create_time,
                    name: name.to_string(),
                    media_type: media_type.to_string(),
                    data: std::borrow::Cow::Borrowed(data),
                })?;
                self.last_was_message = false;
            }
            Item::Metadata { name, metadata } => {
                self.writer(None)?.write_metadata(&Metadata {
                    name: name.to_string(),
                    metadata: metadata.clone(),
                })?;
                self.last_was_message = false;
            }
        }
        Ok(())
    }

    /// Registers every pending schema and channel with the writer.
    fn register_pending(&mut self) -> Result<(), McapError> {
        if self.pending_schemas.is_empty() && self.pending_channels.is_empty() {
            return Ok(());
        }
        let schemas = std::mem::take(&mut self.pending_schemas);
        let channels = std::mem::take(&mut self.pending_channels);
        let writer = self.writer(None)?;
        for (id, s) in schemas {
            writer.add_schema_with_id(id, &s.name, &s.encoding, &s.data)?;
        }
        for c in channels {
            writer.add_channel_with_id(
                c.id,
                c.schema_id,
                &c.topic,
                &c.message_encoding,
                &c.metadata,
            )?;
        }
        Ok(())
    }

    /// At the end: channels no message used are written only into a chunk that already holds
    /// a message; otherwise they are left out (their topics are returned).
    fn finish_channels(&mut self) -> Result<Vec<String>, McapError> {
        if self.pending_channels.is_empty() {
            return Ok(Vec::new());
        }
        if self.last_was_message {
            self.register_pending()?;
            return Ok(Vec::new());
        }
        Ok(std::mem::take(&mut self.pending_channels)
            .into_iter()
            .map(|c| c.topic)
            .collect())
    }
}
