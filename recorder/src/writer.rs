//! Writing a recording. Used by the `rig-recorder` process; usable in-process by tools.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use bus::Scenario;
use bus::wire::{CommandV1, DiagnosticsV1, PlantStateV1};
use mcap::records::{MessageHeader, Metadata};
use serde::Serialize;

use crate::schema::{
    self, CommandRecord, DiagnosticsRecord, EventRecord, NonFinite, StateRecord, TimingRecord,
};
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

const STATE: usize = 0;
const COMMAND: usize = 1;
const DIAGNOSTICS: usize = 2;
const TIMING: usize = 3;
const EVENTS: usize = 4;

/// An MCAP file being written: one JSON channel per record type, the scenario attached.
pub struct RecordingWriter<W: Write + Seek> {
    writer: mcap::Writer<W>,
    path: PathBuf,
    channel_ids: [u16; 5],
    sequences: [u32; 5],
    period: f64,
    buffer: Vec<u8>,
}

impl<W: Write + Seek> core::fmt::Debug for RecordingWriter<W> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("RecordingWriter")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

impl RecordingWriter<BufWriter<File>> {
    /// Creates `path` (replacing it) and writes the header, schemas, config and metadata.
    pub fn create(
        path: &Path,
        scenario: &Scenario,
        mode_note: &BTreeMap<String, String>,
    ) -> Result<Self, WriteError> {
        let file = File::create(path).map_err(|cause| WriteError::Create {
            path: path.to_path_buf(),
            cause,
        })?;
        Self::new(BufWriter::new(file), path, scenario, mode_note)
    }
}

impl<W: Write + Seek> RecordingWriter<W> {
    /// Starts a recording on `out`; `extra` goes into the `rig` metadata record.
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
        let schemas = schema::channel_schemas();
        let mut channel_ids = [0u16; 5];
        for (i, (topic, name, data)) in schemas.iter().enumerate() {
            let schema_id = writer.add_schema(name, "jsonschema", data).map_err(err)?;
            channel_ids[i] = writer
                .add_channel(schema_id, topic, "json", &BTreeMap::new())
                .map_err(err)?;
        }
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
        Ok(Self {
            writer,
            path,
            channel_ids,
            sequences: [0; 5],
            period: scenario.period,
            buffer: Vec::with_capacity(1024),
        })
    }

    fn write<T: Serialize>(
        &mut self,
        channel: usize,
        tick: u64,
        record: &T,
    ) -> Result<(), WriteError> {
        self.buffer.clear();
        serde_json::to_writer(&mut self.buffer, record).expect("records serialise");
        let log_time = (tick as f64 * self.period * 1e9).round() as u64;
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
            })
    }

    pub fn write_state(&mut self, s: &PlantStateV1) -> Result<(), WriteError> {
        let r = StateRecord::from_wire(s, self.period)?;
        self.write(STATE, s.tick, &r)
    }

    pub fn write_command(&mut self, c: &CommandV1) -> Result<(), WriteError> {
        let r = CommandRecord::from_wire(c, self.period)?;
        self.write(COMMAND, c.tick, &r)
    }

    /// `q` is the state the diagnostics answered (for the recorded tracking error).
    pub fn write_diagnostics(
        &mut self,
        d: &DiagnosticsV1,
        q: Option<[f64; 2]>,
    ) -> Result<(), WriteError> {
        let r = DiagnosticsRecord::from_wire(d, q, self.period)?;
        self.write(DIAGNOSTICS, d.tick, &r)
    }

    pub fn write_timing(&mut self, r: &TimingRecord) -> Result<(), WriteError> {
        self.write(TIMING, r.tick, r)
    }

    pub fn write_event(
        &mut self,
        tick: u64,
        kind: &str,
        detail: impl Into<String>,
    ) -> Result<(), WriteError> {
        let r = EventRecord {
            tick,
            t: tick as f64 * self.period,
            kind: kind.to_string(),
            detail: detail.into(),
        };
        self.write(EVENTS, tick, &r)
    }

    /// Messages written per channel, in [`channels::ALL`] order.
    pub fn counts(&self) -> [u32; 5] {
        self.sequences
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
