//! Reading a recording back: every message, the embedded scenario and the run's metadata.
//!
//! Anything wrong with the file is a [`ReadError`] that names the file and what is wrong;
//! corrupt or truncated input never panics (a property test feeds it garbage).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use scenario::Scenario;
use serde::de::DeserializeOwned;

use crate::records::{CommandRecord, DiagnosticsRecord, EventRecord, StateRecord, TimingRecord};
use crate::{CONFIG_ATTACHMENT, METADATA_NAME, OLD_FORMATS, READABLE_FORMATS, channels};

#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("{path}: cannot read: {cause}")]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("{path}: not an MCAP file (no MCAP magic at the start)")]
    NotMcap { path: PathBuf },
    #[error("{path}: corrupt or truncated MCAP: {detail}")]
    Corrupt { path: PathBuf, detail: String },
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
        "{path}: channel `{channel}` has schema `{schema}` ({encoding}), expected `{expected}` (json)"
    )]
    UnknownSchema {
        path: PathBuf,
        channel: String,
        schema: String,
        encoding: String,
        expected: &'static str,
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
}

/// One recorded message, undecoded.
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    pub log_time: u64,
    pub data: Vec<u8>,
}

/// A whole recording in memory.
#[derive(Debug, Clone)]
pub struct Recording {
    pub path: PathBuf,
    /// The scenario as run, exactly as attached.
    pub config: String,
    /// The `rig` metadata record (format, version, law, mode, ...).
    pub metadata: BTreeMap<String, String>,
    /// Messages per channel topic, in file order.
    pub channels: BTreeMap<String, Vec<Message>>,
}

/// Largest chunk this reader decompresses.
const MAX_CHUNK_BYTES: u64 = 256 * 1024 * 1024;

fn expected_schema(channel: &str) -> Option<&'static str> {
    channels::channel(channel).map(|c| c.schema_name)
}

impl Recording {
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        let bytes = std::fs::read(path).map_err(|cause| ReadError::Io {
            path: path.to_path_buf(),
            cause,
        })?;
        Self::from_bytes(&bytes, path)
    }

    /// Parses a recording held in memory; `path` names it in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, ReadError> {
        let path = path.to_path_buf();
        if !bytes.starts_with(mcap::MAGIC) {
            return Err(ReadError::NotMcap { path });
        }
        let corrupt = |e: mcap::McapError| ReadError::Corrupt {
            path: path.clone(),
            detail: e.to_string(),
        };
        let mut schemas: BTreeMap<u16, (String, String)> = BTreeMap::new();
        let mut topics: BTreeMap<u16, String> = BTreeMap::new();
        let mut config = None;
        let mut metadata = None;
        let mut channels: BTreeMap<String, Vec<Message>> = BTreeMap::new();
        let mut footer = false;
        let mut records = Vec::new();
        for record in mcap::read::LinearReader::new(bytes).map_err(corrupt)? {
            match record.map_err(corrupt)? {
                mcap::records::Record::Chunk { header, data } => {
                    // A corrupt header could ask for any size: bound it before decompressing.
                    if header.uncompressed_size > MAX_CHUNK_BYTES
                        || header.uncompressed_size > 1024 * header.compressed_size.max(1) + 4096
                    {
                        return Err(ReadError::Corrupt {
                            path,
                            detail: format!(
                                "chunk claims {} bytes uncompressed",
                                header.uncompressed_size
                            ),
                        });
                    }
                    // Decompress here, then parse with a reader bounded by the chunk's size:
                    // a corrupt record length inside a chunk must not allocate without bound.
                    let plain = match header.compression.as_str() {
                        "" => data.into_owned(),
                        "zstd" => zstd::bulk::decompress(&data, header.uncompressed_size as usize)
                            .map_err(|e| ReadError::Corrupt {
                                path: path.clone(),
                                detail: format!("chunk does not decompress: {e}"),
                            })?,
                        other => {
                            return Err(ReadError::Corrupt {
                                path,
                                detail: format!(
                                    "chunk compression `{other}` is not one the rig writes"
                                ),
                            });
                        }
                    };
                    for inner in mcap::read::LinearReader::sans_magic(&plain) {
                        records.push(inner.map_err(corrupt)?.into_owned());
                    }
                }
                other => records.push(other.into_owned()),
            }
        }
        for record in records {
            match record {
                mcap::records::Record::Schema { header, .. } => {
                    schemas.insert(header.id, (header.name, header.encoding));
                }
                mcap::records::Record::Channel(c) => {
                    let (schema, encoding) = schemas.get(&c.schema_id).cloned().unwrap_or_default();
                    if let Some(expected) = expected_schema(&c.topic)
                        && (schema != expected
                            || encoding != "jsonschema"
                            || c.message_encoding != "json")
                    {
                        return Err(ReadError::UnknownSchema {
                            path,
                            channel: c.topic,
                            schema,
                            encoding: format!("{encoding}/{}", c.message_encoding),
                            expected,
                        });
                    }
                    topics.insert(c.id, c.topic.clone());
                    channels.entry(c.topic).or_default();
                }
                mcap::records::Record::Message { header, data } => {
                    let Some(topic) = topics.get(&header.channel_id) else {
                        return Err(ReadError::Corrupt {
                            path,
                            detail: format!("message on undeclared channel {}", header.channel_id),
                        });
                    };
                    channels.entry(topic.clone()).or_default().push(Message {
                        log_time: header.log_time,
                        data: data.into_owned(),
                    });
                }
                mcap::records::Record::Attachment { header, data, .. }
                    if header.name == CONFIG_ATTACHMENT =>
                {
                    config = Some(String::from_utf8_lossy(&data).into_owned());
                }
                mcap::records::Record::Metadata(m) if m.name == METADATA_NAME => {
                    metadata = Some(m.metadata)
                }
                mcap::records::Record::Footer(_) => footer = true,
                _ => {}
            }
        }
        if !footer {
            return Err(ReadError::Corrupt {
                path,
                detail: "no footer: the file ends early (was the recorder killed?)".into(),
            });
        }
        let metadata = metadata.ok_or_else(|| ReadError::MissingMetadata { path: path.clone() })?;
        let format = metadata.get("format").cloned().unwrap_or_default();
        if OLD_FORMATS.contains(&format.as_str()) {
            return Err(ReadError::OldFormat {
                path,
                found: format,
                known: READABLE_FORMATS.join(", "),
            });
        }
        if !READABLE_FORMATS.contains(&format.as_str()) {
            return Err(ReadError::UnknownFormat {
                path,
                found: format,
                known: READABLE_FORMATS.join(", "),
            });
        }
        let config = config.ok_or_else(|| ReadError::MissingConfig { path: path.clone() })?;
        Ok(Self {
            path,
            config,
            metadata,
            channels,
        })
    }

    /// The scenario the recording was made with.
    pub fn scenario(&self) -> Result<Scenario, ReadError> {
        Scenario::from_toml(&self.config, CONFIG_ATTACHMENT).map_err(|e| ReadError::BadConfig {
            path: self.path.clone(),
            detail: e.to_string(),
        })
    }

    pub fn messages(&self, channel: &str) -> &[Message] {
        self.channels.get(channel).map_or(&[], Vec::as_slice)
    }

    /// Decodes every message of a channel.
    pub fn decode<T: DeserializeOwned>(&self, channel: &str) -> Result<Vec<T>, ReadError> {
        self.messages(channel)
            .iter()
            .enumerate()
            .map(|(index, m)| {
                serde_json::from_slice(&m.data).map_err(|e| ReadError::BadMessage {
                    path: self.path.clone(),
                    channel: channel.to_string(),
                    index,
                    detail: e.to_string(),
                })
            })
            .collect()
    }

    pub fn states(&self) -> Result<Vec<StateRecord>, ReadError> {
        self.decode(channels::STATE)
    }
    pub fn commands(&self) -> Result<Vec<CommandRecord>, ReadError> {
        self.decode(channels::COMMAND)
    }
    pub fn diagnostics(&self) -> Result<Vec<DiagnosticsRecord>, ReadError> {
        self.decode(channels::DIAGNOSTICS)
    }
    pub fn timing(&self) -> Result<Vec<TimingRecord>, ReadError> {
        self.decode(channels::TIMING)
    }
    pub fn events(&self) -> Result<Vec<EventRecord>, ReadError> {
        self.decode(channels::EVENTS)
    }

    /// Checks that a channel's ticks run 0, 1, 2, ... without a gap.
    pub fn check_contiguous(
        &self,
        channel: &str,
        ticks: impl IntoIterator<Item = u64>,
    ) -> Result<(), ReadError> {
        let mut prev: Option<u64> = None;
        for tick in ticks {
            let expected = prev.map_or(0, |p| p + 1);
            if tick != expected {
                return Err(ReadError::Gap {
                    path: self.path.clone(),
                    channel: channel.to_string(),
                    after: prev.unwrap_or(0),
                    next: tick,
                });
            }
            prev = Some(tick);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::RecordingWriter;
    use crate::channels::Sample;
    use bus::wire::{CommandV2, DiagnosticsV2, PlantStateV1};
    use proptest::prelude::*;
    use std::io::Cursor;

    fn sample_recording() -> Vec<u8> {
        let scenario = Scenario::default();
        let mut w = RecordingWriter::new(
            Cursor::new(Vec::new()),
            Path::new("mem.mcap"),
            &scenario,
            &BTreeMap::new(),
        )
        .unwrap();
        for tick in 0..50 {
            let s = PlantStateV1 {
                tick,
                q: [tick as f64 * 0.1, 1.0 / 3.0],
                ..PlantStateV1::ZERO
            };
            w.write_sample(&Sample::State(s)).unwrap();
            w.write_sample(&Sample::Command(CommandV2::at(tick, [1.0, -2.5e-7])))
                .unwrap();
            w.write_sample(&Sample::Diagnostics(DiagnosticsV2 {
                tick,
                law: 4,
                ..DiagnosticsV2::ZERO
            }))
            .unwrap();
        }
        w.write_event(49, "stop", "completed").unwrap();
        w.finish().unwrap().into_inner()
    }

    #[test]
    fn reads_back_what_was_written() {
        let bytes = sample_recording();
        let r = Recording::from_bytes(&bytes, Path::new("mem.mcap")).unwrap();
        assert_eq!(r.scenario().unwrap(), Scenario::default());
        let states = r.states().unwrap();
        assert_eq!(states.len(), 50);
        assert_eq!(states[49].q[1].to_bits(), (1.0f64 / 3.0).to_bits());
        assert_eq!(r.commands().unwrap()[3].force[1], -2.5e-7);
        assert_eq!(r.diagnostics().unwrap()[0].law, "rfpt");
        assert_eq!(r.metadata["format"], crate::FORMAT);
        r.check_contiguous(channels::STATE, states.iter().map(|s| s.tick))
            .unwrap();
        assert!(r.check_contiguous(channels::STATE, [0, 1, 3]).is_err());
    }

    #[test]
    fn rejects_non_mcap_and_truncated_files() {
        let e = Recording::from_bytes(b"hello world", Path::new("x")).unwrap_err();
        assert!(matches!(e, ReadError::NotMcap { .. }), "{e}");
        let bytes = sample_recording();
        let e = Recording::from_bytes(&bytes[..bytes.len() / 2], Path::new("x")).unwrap_err();
        assert!(matches!(e, ReadError::Corrupt { .. }), "{e}");
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]
        /// Truncated or corrupted recordings give an error, never a panic.
        #[test]
        fn corrupt_input_never_panics(cut in 0usize..100_000, flips in proptest::collection::vec((0usize..100_000, any::<u8>()), 0..8)) {
            let mut bytes = sample_recording();
            for (at, byte) in flips {
                let n = bytes.len();
                bytes[at % n] ^= byte;
            }
            bytes.truncate(cut % (bytes.len() + 1));
            if let Ok(r) = Recording::from_bytes(&bytes, Path::new("fuzz.mcap")) {
                let _ = r.scenario();
                let _ = r.states();
                let _ = r.diagnostics();
            }
        }
    }
}
