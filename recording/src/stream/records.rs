//! Record handling: links channels to schemas, counts, and enforces where each kind of record
//! may appear.

use std::collections::{BTreeMap, HashSet};
use std::ops::ControlFlow;
use std::path::Path;

use mcap::McapError;
use mcap::read::ChannelAccumulator;
use mcap::records::{
    AttachmentHeader, Channel, DataEnd, Footer, Header, MessageHeader, Metadata, Record,
    SchemaHeader, Statistics, op,
};

use super::checks::precheck;
use super::chunk::ChunkTally;
use super::{Checksum, Item, ReadOptions};
use crate::RecordingError;

/// A problem found while handling one record (turned into a [`RecordingError`] with the path).
#[derive(Debug)]
pub(crate) enum RecordError {
    Mcap(McapError),
    Structure(String),
    MissingCrc(Checksum),
}

impl RecordError {
    pub(crate) fn into_read_error(self, path: &Path, read_up_to: u64) -> RecordingError {
        match self {
            RecordError::Mcap(e) => RecordingError::from_mcap(path, read_up_to, e),
            RecordError::Structure(detail) => RecordingError::Corrupt {
                path: path.to_path_buf(),
                read_up_to,
                detail,
            },
            RecordError::MissingCrc(what) => RecordingError::MissingCrc {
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

/// The record-level state of one read: links channels to schemas, counts, and enforces where
/// each kind of record may appear.
pub(crate) struct State {
    pub(super) channels: ChannelAccumulator<'static>,
    pub(super) schema_ids: HashSet<u16>,
    pub(super) chunk: ChunkTally,
    pub(crate) messages: BTreeMap<u16, u64>,
    pub(crate) attachments: u32,
    pub(crate) metadata: u32,
    pub(crate) chunks: u32,
    pub(crate) chunks_without_messages: u32,
    pub(super) statistics: Option<mcap::records::Statistics>,
    pub(crate) saw_data_end: bool,
    pub(crate) saw_footer: bool,
    pub(super) require_crcs: bool,
    pub(super) record_length_limit: usize,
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

    /// Handles one record, top-level or (`in_chunk`) inside a chunk: checks where it appears,
    /// parses it and hands the caller what it carries.
    pub(super) fn handle(
        &mut self,
        opcode: u8,
        body: &[u8],
        in_chunk: bool,
        on_item: &mut impl FnMut(Item<'_>) -> ControlFlow<()>,
    ) -> Result<ControlFlow<()>, RecordError> {
        if self.saw_footer {
            return Err(RecordError::Structure("a record after the footer".into()));
        }
        if skipped(opcode, in_chunk)? {
            return Ok(ControlFlow::Continue(()));
        }
        precheck(opcode, body).map_err(RecordError::Structure)?;
        match mcap::parse_record(opcode, body)? {
            Record::Header(h) => self.header_record(&h, in_chunk, on_item),
            Record::Schema { header, data } => self.schema_record(header, &data, on_item),
            Record::Channel(c) => self.channel_record(c, on_item),
            Record::Message { header, data } => {
                self.message_record(&header, &data, in_chunk, on_item)
            }
            Record::Attachment {
                header, data, crc, ..
            } => self.attachment_record(&header, &data, crc, in_chunk, on_item),
            Record::Metadata(m) => self.metadata_record(&m, in_chunk, on_item),
            Record::DataEnd(d) => self.data_end_record(&d, in_chunk),
            Record::Statistics(s) => self.statistics_record(s),
            Record::Footer(f) => self.footer_record(&f),
            // Unknown public opcodes are skipped, as the specification asks.
            _ => Ok(ControlFlow::Continue(())),
        }
    }

    fn header_record(
        &mut self,
        h: &Header,
        in_chunk: bool,
        on_item: &mut impl FnMut(Item<'_>) -> ControlFlow<()>,
    ) -> Result<ControlFlow<()>, RecordError> {
        if self.saw_data_end {
            return Err(misplaced("header", in_chunk));
        }
        Ok(on_item(Item::Header {
            profile: &h.profile,
            library: &h.library,
        }))
    }

    fn schema_record(
        &mut self,
        header: SchemaHeader,
        data: &[u8],
        on_item: &mut impl FnMut(Item<'_>) -> ControlFlow<()>,
    ) -> Result<ControlFlow<()>, RecordError> {
        let (id, name, encoding) = (header.id, header.name.clone(), header.encoding.clone());
        // Rejects id 0 and a redefinition that differs (the summary repeats schemas).
        self.channels.add_schema_from_slice(header, data)?;
        self.schema_ids.insert(id);
        if self.saw_data_end {
            return Ok(ControlFlow::Continue(()));
        }
        Ok(on_item(Item::Schema {
            id,
            name: &name,
            encoding: &encoding,
            data,
        }))
    }

    fn channel_record(
        &mut self,
        c: Channel,
        on_item: &mut impl FnMut(Item<'_>) -> ControlFlow<()>,
    ) -> Result<ControlFlow<()>, RecordError> {
        // Rejects an unknown schema and a redefinition that differs.
        self.channels.add_channel(c.clone())?;
        if self.saw_data_end {
            return Ok(ControlFlow::Continue(()));
        }
        Ok(on_item(Item::Channel {
            id: c.id,
            schema_id: c.schema_id,
            topic: &c.topic,
            message_encoding: &c.message_encoding,
            metadata: &c.metadata,
        }))
    }

    fn message_record(
        &mut self,
        header: &MessageHeader,
        data: &[u8],
        in_chunk: bool,
        on_item: &mut impl FnMut(Item<'_>) -> ControlFlow<()>,
    ) -> Result<ControlFlow<()>, RecordError> {
        if self.saw_data_end {
            return Err(misplaced("message", in_chunk));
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
        Ok(on_item(Item::Message {
            channel_id: header.channel_id,
            topic: &channel.topic,
            sequence: header.sequence,
            log_time: header.log_time,
            publish_time: header.publish_time,
            data,
        }))
    }

    fn attachment_record(
        &mut self,
        header: &AttachmentHeader,
        data: &[u8],
        crc: u32,
        in_chunk: bool,
        on_item: &mut impl FnMut(Item<'_>) -> ControlFlow<()>,
    ) -> Result<ControlFlow<()>, RecordError> {
        if self.saw_data_end {
            return Err(misplaced("attachment", in_chunk));
        }
        // The crate's parser has already checked a non-zero CRC.
        if crc == 0 && self.require_crcs {
            return Err(RecordError::MissingCrc(Checksum::Attachment));
        }
        self.attachments += 1;
        Ok(on_item(Item::Attachment {
            name: &header.name,
            media_type: &header.media_type,
            log_time: header.log_time,
            create_time: header.create_time,
            data,
        }))
    }

    fn metadata_record(
        &mut self,
        m: &Metadata,
        in_chunk: bool,
        on_item: &mut impl FnMut(Item<'_>) -> ControlFlow<()>,
    ) -> Result<ControlFlow<()>, RecordError> {
        if self.saw_data_end {
            return Err(misplaced("metadata", in_chunk));
        }
        self.metadata += 1;
        Ok(on_item(Item::Metadata {
            name: &m.name,
            metadata: &m.metadata,
        }))
    }

    fn data_end_record(
        &mut self,
        d: &DataEnd,
        in_chunk: bool,
    ) -> Result<ControlFlow<()>, RecordError> {
        if self.saw_data_end {
            return Err(misplaced("second data end", in_chunk));
        }
        // The crate has already compared a non-zero CRC with the bytes read.
        if d.data_section_crc == 0 && self.require_crcs {
            return Err(RecordError::MissingCrc(Checksum::DataSection));
        }
        self.saw_data_end = true;
        Ok(ControlFlow::Continue(()))
    }

    fn statistics_record(&mut self, s: Statistics) -> Result<ControlFlow<()>, RecordError> {
        if !self.saw_data_end || self.statistics.is_some() {
            return Err(RecordError::Structure(
                "a statistics record outside the summary, or two of them".into(),
            ));
        }
        self.statistics = Some(s);
        Ok(ControlFlow::Continue(()))
    }

    fn footer_record(&mut self, f: &Footer) -> Result<ControlFlow<()>, RecordError> {
        if !self.saw_data_end {
            return Err(RecordError::Structure(
                "a footer without a data end record before it".into(),
            ));
        }
        if f.summary_crc == 0 && self.require_crcs {
            return Err(RecordError::MissingCrc(Checksum::SummarySection));
        }
        self.saw_footer = true;
        Ok(ControlFlow::Continue(()))
    }
}

/// Whether the record with `opcode` is skipped unparsed; an error if a chunk may not hold it.
fn skipped(opcode: u8, in_chunk: bool) -> Result<bool, RecordError> {
    match opcode {
        // Chunks hold schemas, channels and messages only.
        op::SCHEMA | op::CHANNEL | op::MESSAGE => Ok(false),
        o if o >= 0x80 => Ok(true), // private records
        _ if in_chunk => Err(misplaced(&format!("{opcode:#04x}"), in_chunk)),
        // Records that carry nothing the caller needs are not parsed: the data-section and
        // summary CRCs cover them, and leaving their parsers out shrinks what bad input
        // can reach.
        op::MESSAGE_INDEX
        | op::CHUNK_INDEX
        | op::ATTACHMENT_INDEX
        | op::METADATA_INDEX
        | op::SUMMARY_OFFSET => Ok(true),
        _ => Ok(false),
    }
}

/// A record where it may not be: inside a chunk, or after the data end record.
fn misplaced(what: &str, in_chunk: bool) -> RecordError {
    RecordError::Structure(if in_chunk {
        format!("a {what} record inside a chunk")
    } else {
        format!("a {what} record after the data end record")
    })
}
