//! Chunk handling: each chunk's records read with a reader of their own, its CRC checked before
//! any of them is handed out, and its header's time range checked against its messages.

use std::ops::ControlFlow;

use mcap::McapError;
use mcap::records::{Record, op};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use super::Checksum;
use super::Item;
use super::checks::precheck;
use super::records::{RecordError, State};

/// Per-chunk bookkeeping.
#[derive(Default)]
pub(super) struct ChunkTally {
    pub(super) messages: u64,
    pub(super) bounds: Option<(u64, u64)>,
}

impl State {
    /// Handles a chunk record and every record inside it.
    pub(super) fn chunk_record(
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
}
