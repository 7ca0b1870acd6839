//! The checked read of one file, which can pause between top-level records.

use std::fs::File;
use std::io::{BufReader, Read};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use super::error::map_mcap_error;
use super::pump::{Pump, PumpError};
use super::records::State;
use super::{Item, ReadOptions, ReadSummary};
use crate::RecordingError;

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
    pub fn open(path: &Path, options: &ReadOptions) -> Result<Self, RecordingError> {
        let file = scenario::files::open_input(path).map_err(|cause| RecordingError::Io {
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
    ) -> Result<ReadSummary, RecordingError> {
        match self.read_until(&mut FnVisitor(on_item))? {
            Progress::End(summary) => Ok(summary),
            // FnVisitor never pauses.
            Progress::Paused => Err(RecordingError::Corrupt {
                path: self.path.clone(),
                read_up_to: self.pump.fed,
                detail: "the read paused without being asked to".into(),
            }),
        }
    }

    /// Reads records into `visitor` until it asks to pause or the file ends. After an error
    /// or the end, every further call returns an error.
    pub fn read_until(&mut self, visitor: &mut impl Visitor) -> Result<Progress, RecordingError> {
        let path = &self.path;
        if self.ended {
            return Err(RecordingError::Corrupt {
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
            Ok::<_, RecordingError>(if stopped || visitor.pause() {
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
                    PumpError::Source(cause) => RecordingError::Io {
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
            return Err(RecordingError::Truncated {
                path: path.clone(),
                read_up_to: self.pump.fed,
            });
        }
        if self.options.check_statistics {
            state
                .check_statistics()
                .map_err(|detail| RecordingError::Statistics {
                    path: path.clone(),
                    detail,
                })?;
        }
        Ok(Progress::End(summary))
    }
}
