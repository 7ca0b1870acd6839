//! The pump: drives the sans-io reader from a byte source in bounded pieces.

use std::io::{self, Read};
use std::ops::ControlFlow;

use mcap::McapError;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use super::ReadOptions;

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
