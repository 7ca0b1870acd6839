//! The checks beyond the crate's: the Statistics record against what was read, and every
//! record's length prefixes before the crate parses it.

use mcap::records::op;

use super::records::State;

impl State {
    /// Compares the Statistics record, if any, with what the read counted.
    pub(super) fn check_statistics(&self) -> Result<(), String> {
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
pub(super) fn precheck(opcode: u8, body: &[u8]) -> Result<(), String> {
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
