//! Reading the recording while the recorder writes it.

use std::fs::File;
use std::io::{self, Read};
use std::ops::ControlFlow;
use std::os::unix::fs::FileExt;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use recording::stream::{ReadOptions, Reader};

use super::*;
use crate::BenchError;

/// A recording that is still being written, read only as far as its records are complete: the
/// chunk the writer has open (whose header says length `u64::MAX` until it is closed) and a
/// record cut by the end of the file wait until they are complete. Once `done` is set (the
/// writer has closed the file), everything is read to the end.
#[derive(Debug)]
pub struct Tail {
    file: File,
    done: Arc<AtomicBool>,
    /// Next byte handed out, the end of the complete records, where the scan goes on.
    at: u64,
    complete: u64,
    scan: u64,
    poll: Duration,
}

const MAGIC_LEN: u64 = 8;

impl Tail {
    pub fn new(file: File, done: Arc<AtomicBool>) -> Self {
        Self {
            file,
            done,
            at: 0,
            complete: 0,
            scan: 0,
            poll: Duration::from_millis(100),
        }
    }

    /// Bytes known to be final so far.
    pub fn complete(&self) -> u64 {
        self.complete
    }

    /// Moves [`Self::complete`] over the records now complete; whether it moved.
    pub fn scan(&mut self) -> io::Result<bool> {
        let len = self.file.metadata()?.len();
        let before = self.complete;
        if self.scan == 0 {
            if len < MAGIC_LEN {
                return Ok(false);
            }
            self.scan = MAGIC_LEN;
            self.complete = MAGIC_LEN;
        }
        let mut head = [0u8; 9];
        while self.scan + 9 <= len {
            self.file.read_exact_at(&mut head, self.scan)?;
            let length = u64::from_le_bytes(head[1..].try_into().expect("8 bytes"));
            if head[0] == mcap::records::op::CHUNK && length == u64::MAX {
                break;
            }
            match (self.scan + 9).checked_add(length) {
                Some(end) if end <= len => {
                    self.scan = end;
                    self.complete = end;
                }
                _ => break,
            }
        }
        Ok(self.complete > before)
    }
}

impl Read for Tail {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        loop {
            if self.at < self.complete {
                let n = buf.len().min((self.complete - self.at) as usize);
                let got = self.file.read_at(&mut buf[..n], self.at)?;
                self.at += got as u64;
                return Ok(got);
            }
            // Read before the length: a writer done by then has written everything.
            if self.done.load(Ordering::Acquire) {
                let len = self.file.metadata()?.len();
                if len > self.complete {
                    self.complete = len;
                    continue;
                }
                return Ok(0);
            }
            if !self.scan()? {
                std::thread::sleep(self.poll);
            }
        }
    }
}

/// Reads `path` through a [`Tail`] into [`Windows`], sending each window as it completes.
pub fn watch(
    path: &Path,
    done: Arc<AtomicBool>,
    windows: &mut Windows,
    send: &mut dyn FnMut(Window),
) -> Result<(), BenchError> {
    let file = File::open(path).map_err(|e| BenchError::io(&path.display().to_string(), e))?;
    let mut reader = Reader::new(Tail::new(file, done), path, &ReadOptions::default());
    let mut bad = None;
    let read = reader.read_to_end(|item| match windows.item(item) {
        Ok(ws) => {
            ws.into_iter().for_each(&mut *send);
            ControlFlow::Continue(())
        }
        Err(e) => {
            bad = Some(e);
            ControlFlow::Break(())
        }
    });
    if let Some(e) = bad {
        return Err(BenchError::Failed(format!(
            "{}: a message that is not the rig's: {e}",
            path.display()
        )));
    }
    read.map_err(|e| BenchError::Failed(e.to_string()))?;
    windows.finish().into_iter().for_each(send);
    Ok(())
}
