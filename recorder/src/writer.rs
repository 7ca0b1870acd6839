//! Writing a recording: one JSON channel per row of [`CHANNELS`], the scenario attached, and
//! optionally the same messages to a [`Mirror`] (the live view) at the viewer's rate.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use scenario::Scenario;

use crate::channels::{CHANNELS, Context, Input, Rate, Sample, Source};
use crate::records::{EventRecord, NonFinite};
use crate::{CONFIG_ATTACHMENT, FORMAT, METADATA_NAME};

#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    #[error("{path}: cannot create: {cause}")]
    Create {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("{path}: MCAP write failed: {cause}")]
    Mcap {
        path: PathBuf,
        cause: mcap::McapError,
    },
    #[error(transparent)]
    NonFinite(#[from] NonFinite),
}

/// Where the recorded messages go besides the file: the live view.
pub trait Mirror {
    /// A message of the channel `CHANNELS[channel]` with its log time [ns].
    fn message(&mut self, channel: usize, log_time: u64, data: &[u8]);
}

/// An MCAP file being written.
pub struct RecordingWriter<W: Write + Seek> {
    writer: mcap::Writer<W>,
    path: PathBuf,
    /// Per row of [`CHANNELS`]: its MCAP channel id and the next sequence number.
    channel_ids: Vec<u16>,
    sequences: Vec<u32>,
    context: Context,
    buffer: Vec<u8>,
    /// Gets every event and, of the other channels, the ticks a viewer channel takes.
    mirror: Option<Box<dyn Mirror>>,
}

impl<W: Write + Seek> core::fmt::Debug for RecordingWriter<W> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("RecordingWriter")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

impl RecordingWriter<BufWriter<File>> {
    /// Creates `path` (replacing it) and writes the header, config, metadata and channels.
    pub fn create(
        path: &Path,
        scenario: &Scenario,
        extra: &BTreeMap<String, String>,
    ) -> Result<Self, WriteError> {
        let file = File::create(path).map_err(|cause| WriteError::Create {
            path: path.to_path_buf(),
            cause,
        })?;
        Self::new(BufWriter::new(file), path, scenario, extra)
    }
}

impl<W: Write + Seek> RecordingWriter<W> {
    /// Starts a recording on `out`; `extra` goes into the `rig` metadata record.
    ///
    /// The attachment and the metadata come first: written after the channels, they would
    /// close a chunk that holds no message, which older viewers refuse.
    pub fn new(
        out: W,
        path: &Path,
        scenario: &Scenario,
        extra: &BTreeMap<String, String>,
    ) -> Result<Self, WriteError> {
        let path = path.to_path_buf();
        let err = |cause| WriteError::Mcap {
            path: path.clone(),
            cause,
        };
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(256 * 1024))
            .library(format!("hilrig {}", bus::RIG_VERSION))
            .profile("");
        let mut writer = mcap::Writer::with_options(out, options).map_err(err)?;
        writer
            .attach(&mcap::Attachment {
                log_time: 0,
                create_time: 0,
                name: CONFIG_ATTACHMENT.to_string(),
                media_type: "application/toml".to_string(),
                data: scenario.to_toml().into_bytes().into(),
            })
            .map_err(err)?;
        let mut metadata = BTreeMap::from([
            ("format".to_string(), FORMAT.to_string()),
            ("version".to_string(), bus::RIG_VERSION.to_string()),
            (
                "law".to_string(),
                scenario.controller.law.as_str().to_string(),
            ),
            ("mode".to_string(), scenario.mode.as_str().to_string()),
            ("scenario".to_string(), scenario.name.clone()),
            ("period".to_string(), scenario.period.to_string()),
        ]);
        metadata.extend(extra.iter().map(|(k, v)| (k.clone(), v.clone())));
        writer
            .write_metadata(&Metadata {
                name: METADATA_NAME.to_string(),
                metadata,
            })
            .map_err(err)?;
        let mut channel_ids = Vec::with_capacity(CHANNELS.len());
        for c in &CHANNELS {
            let schema_id = writer
                .add_schema(c.schema_name, "jsonschema", &(c.schema)(scenario))
                .map_err(err)?;
            channel_ids.push(
                writer
                    .add_channel(schema_id, c.name, "json", &BTreeMap::new())
                    .map_err(err)?,
            );
        }
        Ok(Self {
            writer,
            path,
            sequences: vec![0; channel_ids.len()],
            channel_ids,
            context: Context::new(scenario),
            buffer: Vec::with_capacity(4096),
            mirror: None,
        })
    }

    /// Sends the messages to `mirror` too: every event, and of the other channels those of the
    /// ticks a [`Rate::Viewer`] channel takes (`viewer.rate`).
    pub fn mirror(&mut self, mirror: Box<dyn Mirror>) {
        self.mirror = Some(mirror);
    }

    fn write(&mut self, channel: usize, tick: u64, live: bool) -> Result<(), WriteError> {
        let log_time = self.context.log_time(tick);
        let header = MessageHeader {
            channel_id: self.channel_ids[channel],
            sequence: self.sequences[channel],
            log_time,
            publish_time: log_time,
        };
        self.sequences[channel] = self.sequences[channel].wrapping_add(1);
        self.writer
            .write_to_known_channel(&header, &self.buffer)
            .map_err(|cause| WriteError::Mcap {
                path: self.path.clone(),
                cause,
            })?;
        if live && let Some(mirror) = &mut self.mirror {
            mirror.message(channel, log_time, &self.buffer);
        }
        Ok(())
    }

    /// Writes the message of every channel `sample` feeds. A value JSON cannot hold leaves
    /// that channel's message out; the others are written, and the first such value is the
    /// error.
    pub fn write_sample(&mut self, sample: &Sample) -> Result<(), WriteError> {
        self.context.observe(sample);
        let tick = sample.tick();
        let live = self.context.takes(Rate::Viewer, tick);
        let mut refused = None;
        for (i, c) in CHANNELS.iter().enumerate() {
            if c.source != Source::Topic(sample.topic()) || !self.context.takes(c.rate, tick) {
                continue;
            }
            match (c.encode)(Input::Sample(sample), &self.context, &mut self.buffer) {
                Ok(true) => self.write(i, tick, live)?,
                Ok(false) => {}
                Err(e) => refused = refused.or(Some(e)),
            }
        }
        refused.map_or(Ok(()), |e| Err(e.into()))
    }

    pub fn write_event(
        &mut self,
        tick: u64,
        kind: &str,
        detail: impl Into<String>,
    ) -> Result<(), WriteError> {
        let event = EventRecord {
            tick,
            t: tick as f64 * self.context.period,
            kind: kind.to_string(),
            detail: detail.into(),
        };
        for (i, c) in CHANNELS.iter().enumerate() {
            if c.source == Source::Recorder
                && (c.encode)(Input::Event(&event), &self.context, &mut self.buffer)?
            {
                self.write(i, tick, true)?;
            }
        }
        Ok(())
    }

    /// Messages written to the channel called `name` so far.
    pub fn count(&self, name: &str) -> u32 {
        crate::channels::index(name).map_or(0, |i| self.sequences[i])
    }

    /// Writes the summary and footer. Must be called: dropping the writer loses its error.
    pub fn finish(mut self) -> Result<W, WriteError> {
        self.writer.finish().map_err(|cause| WriteError::Mcap {
            path: self.path.clone(),
            cause,
        })?;
        Ok(self.writer.into_inner())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::wire::{CommandV2, DiagnosticsV2, PlantStateV1};
    use std::io::Cursor;

    /// Messages per chunk of an MCAP file, in file order.
    fn messages_per_chunk(bytes: &[u8]) -> Vec<usize> {
        let mut counts = Vec::new();
        for record in mcap::read::LinearReader::new(bytes).unwrap() {
            if let mcap::records::Record::Chunk { header, data } = record.unwrap() {
                let plain =
                    zstd::bulk::decompress(&data, header.uncompressed_size as usize).unwrap();
                let n = mcap::read::LinearReader::sans_magic(&plain)
                    .filter(|r| matches!(r, Ok(mcap::records::Record::Message { .. })))
                    .count();
                counts.push(n);
            }
        }
        counts
    }

    fn recording(ticks: u64) -> Vec<u8> {
        let scenario = Scenario::default();
        let mut w = RecordingWriter::new(
            Cursor::new(Vec::new()),
            Path::new("mem.mcap"),
            &scenario,
            &BTreeMap::new(),
        )
        .unwrap();
        for tick in 0..ticks {
            let state = PlantStateV1 {
                tick,
                ..PlantStateV1::ZERO
            };
            w.write_sample(&Sample::State(state)).unwrap();
            w.write_sample(&Sample::Command(CommandV2::at(tick, [1.0, 2.0])))
                .unwrap();
            w.write_sample(&Sample::Diagnostics(DiagnosticsV2 {
                tick,
                law: scenario.controller.law as u32,
                ..DiagnosticsV2::ZERO
            }))
            .unwrap();
        }
        w.write_event(ticks.saturating_sub(1), "stop", "interrupted")
            .unwrap();
        w.finish().unwrap().into_inner()
    }

    /// `@mcap/core` before 2.1.7 (Lichtblick 1.10, older Foxglove) refuses a chunk without
    /// messages: the schemas and channels share the first chunk with the first messages, even
    /// in a recording interrupted before its first state (its only message is the `stop` event).
    #[test]
    fn no_chunk_is_without_messages() {
        assert_eq!(
            messages_per_chunk(&recording(0)),
            [2],
            "stop in /rig/events and /rig/log"
        );
        let chunks = messages_per_chunk(&recording(3000));
        assert!(chunks.len() > 2, "{chunks:?}");
        assert!(chunks.iter().all(|&n| n > 0), "{chunks:?}");
    }

    /// Every event goes to the mirror, samples only on the viewer's ticks: the 1 kHz channels
    /// thinned to the 3D channels' rate.
    #[test]
    fn the_mirror_gets_the_viewer_ticks_and_every_event() {
        #[derive(Clone, Default)]
        struct Seen(std::rc::Rc<std::cell::RefCell<Vec<(usize, u64)>>>);
        impl Mirror for Seen {
            fn message(&mut self, channel: usize, log_time: u64, _: &[u8]) {
                self.0.borrow_mut().push((channel, log_time));
            }
        }
        let scenario = Scenario::default();
        let mut w = RecordingWriter::new(
            Cursor::new(Vec::new()),
            Path::new("mem.mcap"),
            &scenario,
            &BTreeMap::new(),
        )
        .unwrap();
        let seen = Seen::default();
        w.mirror(Box::new(seen.clone()));
        w.write_event(0, "start", "first state received").unwrap();
        for tick in 0..=40 {
            let state = PlantStateV1 {
                tick,
                ..PlantStateV1::ZERO
            };
            w.write_sample(&Sample::State(state)).unwrap();
        }
        let seen = seen.0.borrow();
        let index = |name| crate::channels::index(name).unwrap();
        let of = |name| -> Vec<u64> {
            seen.iter()
                .filter(|(c, _)| *c == index(name))
                .map(|(_, t)| *t)
                .collect()
        };
        let viewer_ticks = [0, 20_000_000, 40_000_000];
        assert_eq!(of(crate::channels::STATE), viewer_ticks);
        assert_eq!(of(crate::channels::TRANSFORMS), viewer_ticks);
        assert_eq!(of(crate::channels::SCENE), viewer_ticks);
        assert_eq!(of(crate::channels::EVENTS), [0]);
        assert_eq!(of(crate::channels::LOG), [0]);
        assert_eq!(
            w.count(crate::channels::STATE),
            41,
            "the file gets every state"
        );
        assert_eq!(w.count(crate::channels::SCENE), 3);
    }
}
