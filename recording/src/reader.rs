//! Reading a recording back: the embedded scenario, the run's metadata and the messages a tool
//! needs, through the crate's checked, bounded, streaming reader ([`crate::stream`]).
//!
//! A file is never loaded whole: [`Recording::open_only`] keeps the messages of the channels
//! asked for and only counts the others, and [`ChannelMessages`] hands out one channel's
//! messages a chunk at a time. Every read verifies the chunk, data-section, summary and
//! attachment checksums, so a damaged file is a [`RecordingError`] (exit code 2 in the tools),
//! never a recording that compares as different. Anything wrong names the file and what is
//! wrong; corrupt or truncated input never panics (a property test feeds it garbage).

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::fs::File;
use std::io::{BufReader, Read};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use scenario::Scenario;
use serde::de::DeserializeOwned;

use crate::RecordingError;
use crate::channels::{Channel, Context, Format};
use crate::records::{CommandRecord, DiagnosticsRecord, EventRecord, StateRecord, TimingRecord};
use crate::stream::{Item, Progress, ReadOptions, Reader, Visitor};
use crate::{CONFIG_ATTACHMENT, METADATA_NAME, OLD_FORMATS, READABLE_FORMATS, channels};

/// One recorded message, undecoded.
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    pub log_time: u64,
    pub data: Vec<u8>,
}

/// Channels with at least this many messages are decoded on every core.
const PARALLEL_FROM: usize = 4096;

/// A recording's scenario, metadata and channels, with the messages of the channels kept.
#[derive(Debug, Clone)]
pub struct Recording {
    pub path: PathBuf,
    /// The scenario as run, exactly as attached.
    pub config: String,
    /// The `rig` metadata record (format, version, law, mode, ...).
    pub metadata: BTreeMap<String, String>,
    /// Every channel the file declares, with its number of messages.
    pub declared: BTreeMap<String, u64>,
    /// Messages per channel topic, in file order: every channel for [`Recording::open`], the
    /// channels asked for for [`Recording::open_only`].
    pub channels: BTreeMap<String, Vec<Message>>,
    /// The kept channels whose messages are raw samples ([`Recording::open_raw`] of format 3);
    /// every other channel's messages are JSON records.
    pub raw: BTreeSet<String>,
}

/// The format a recording's metadata names (format 2 if it names none: refused later).
fn format_of(metadata: Option<&BTreeMap<String, String>>) -> Format {
    metadata
        .and_then(|m| m.get("format"))
        .and_then(|f| Format::from_name(f))
        .unwrap_or_default()
}

/// What reading needs to turn a raw message into its JSON record: the period, for `t`.
fn reading_context(metadata: Option<&BTreeMap<String, String>>) -> Context {
    let period = metadata
        .and_then(|m| m.get("period"))
        .and_then(|p| p.parse::<f64>().ok())
        .unwrap_or(0.0);
    Context {
        period,
        viewer_every: 1,
        origin_ns: None,
        format: Format::Json,
    }
}

/// Raw messages (format 3) as their JSON records, so that every tool reads one shape.
#[derive(Debug, Default)]
struct Records {
    /// The channels whose messages are raw samples.
    raw: BTreeMap<String, &'static Channel>,
    cx: Option<Context>,
    buffer: Vec<u8>,
    /// Keep raw messages as they are.
    keep_raw: bool,
}

impl Records {
    /// Takes note of a channel declared in a recording of `format`.
    fn declare(&mut self, topic: &str, format: Format) {
        if let Some(c) = channels::channel(topic)
            && c.is_raw(format)
        {
            self.raw.insert(topic.to_string(), c);
        }
    }

    /// `data` as the channel's JSON message.
    fn message(
        &mut self,
        topic: &str,
        data: &[u8],
        metadata: Option<&BTreeMap<String, String>>,
    ) -> Result<Vec<u8>, String> {
        let Some(c) = self.raw.get(topic).filter(|_| !self.keep_raw) else {
            return Ok(data.to_vec());
        };
        let cx = self.cx.get_or_insert_with(|| reading_context(metadata));
        match c.record_of_raw(data, cx, &mut self.buffer) {
            Some(Ok(())) => Ok(self.buffer.clone()),
            Some(Err(e)) => Err(e.to_string()),
            None => Err(format!(
                "{} bytes are not a sample of `{}`",
                data.len(),
                c.name
            )),
        }
    }
}

/// Collects a recording's header records, and the messages of the channels it keeps.
struct Collect<'a> {
    path: &'a Path,
    keep: Option<&'a [&'a str]>,
    schemas: BTreeMap<u16, (String, String)>,
    config: Option<String>,
    metadata: Option<BTreeMap<String, String>>,
    declared: BTreeMap<String, u64>,
    channels: BTreeMap<String, Vec<Message>>,
    records: Records,
    error: Option<RecordingError>,
}

impl Collect<'_> {
    fn keeps(&self, topic: &str) -> bool {
        self.keep.is_none_or(|k| k.contains(&topic))
    }

    fn fail(&mut self, e: RecordingError) -> ControlFlow<()> {
        self.error = Some(e);
        ControlFlow::Break(())
    }
}

impl Visitor for Collect<'_> {
    fn item(&mut self, item: Item<'_>) -> ControlFlow<()> {
        match item {
            Item::Schema {
                id, name, encoding, ..
            } => {
                self.schemas
                    .insert(id, (name.to_string(), encoding.to_string()));
            }
            Item::Channel {
                schema_id,
                topic,
                message_encoding,
                ..
            } => {
                let (schema, encoding) = self.schemas.get(&schema_id).cloned().unwrap_or_default();
                let format = format_of(self.metadata.as_ref());
                if let Some(c) = channels::channel(topic) {
                    let expected = c.declared(format);
                    if schema != expected.schema_name
                        || encoding != expected.schema_encoding
                        || message_encoding != expected.message_encoding
                    {
                        return self.fail(RecordingError::UnknownSchema {
                            path: self.path.to_path_buf(),
                            channel: topic.to_string(),
                            found: format!("`{schema}` ({encoding}/{message_encoding})"),
                            expected: expected.schema_name,
                            expected_encoding: expected.message_encoding,
                        });
                    }
                    self.records.declare(topic, format);
                }
                self.declared.entry(topic.to_string()).or_insert(0);
                if self.keeps(topic) {
                    self.channels.entry(topic.to_string()).or_default();
                }
            }
            Item::Message {
                topic,
                log_time,
                data,
                ..
            } => {
                // Looked up before inserting: a key made per message would be an allocation
                // per message.
                let at = match self.declared.get_mut(topic) {
                    Some(n) => {
                        *n += 1;
                        *n as usize - 1
                    }
                    None => {
                        self.declared.insert(topic.to_string(), 1);
                        0
                    }
                };
                if self.keeps(topic) {
                    let data = match self.records.message(topic, data, self.metadata.as_ref()) {
                        Ok(d) => d,
                        Err(detail) => {
                            return self.fail(RecordingError::BadMessage {
                                path: self.path.to_path_buf(),
                                channel: topic.to_string(),
                                index: at,
                                detail,
                            });
                        }
                    };
                    let message = Message { log_time, data };
                    match self.channels.get_mut(topic) {
                        Some(kept) => kept.push(message),
                        None => {
                            self.channels.insert(topic.to_string(), vec![message]);
                        }
                    }
                }
            }
            Item::Attachment { name, data, .. } if name == CONFIG_ATTACHMENT => {
                self.config = Some(String::from_utf8_lossy(data).into_owned());
            }
            Item::Metadata { name, metadata } if name == METADATA_NAME => {
                self.metadata = Some(metadata.clone());
            }
            _ => {}
        }
        ControlFlow::Continue(())
    }
}

impl Recording {
    /// Reads a whole recording, every channel's messages kept (for tests and small files;
    /// tools keep only what they need with [`Recording::open_only`]).
    pub fn open(path: &Path) -> Result<Self, RecordingError> {
        Self::read(
            Reader::open(path, &ReadOptions::default())?,
            path,
            None,
            false,
        )
    }

    /// [`Recording::open`], but the raw samples of format 3 are kept as they are ([`Self::raw`]
    /// names their channels): what replay compares byte for byte.
    pub fn open_raw(path: &Path) -> Result<Self, RecordingError> {
        Self::read(
            Reader::open(path, &ReadOptions::default())?,
            path,
            None,
            true,
        )
    }

    /// Reads and checks a whole recording, keeping only the messages of `channels` (none for
    /// `&[]`: the scenario, the metadata and the channels' message counts).
    pub fn open_only(path: &Path, channels: &[&str]) -> Result<Self, RecordingError> {
        Self::read(
            Reader::open(path, &ReadOptions::default())?,
            path,
            Some(channels),
            false,
        )
    }

    /// A recording held in memory (tests); `path` names it in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, RecordingError> {
        Self::read(
            Reader::new(bytes, path, &ReadOptions::default()),
            path,
            None,
            false,
        )
    }

    fn read<R: Read>(
        mut reader: Reader<R>,
        path: &Path,
        keep: Option<&[&str]>,
        keep_raw: bool,
    ) -> Result<Self, RecordingError> {
        let mut collect = Collect {
            path,
            keep,
            schemas: BTreeMap::new(),
            config: None,
            metadata: None,
            declared: BTreeMap::new(),
            channels: BTreeMap::new(),
            records: Records {
                keep_raw,
                ..Records::default()
            },
            error: None,
        };
        let result = reader.read_until(&mut collect);
        if let Some(e) = collect.error {
            return Err(e);
        }
        result?;
        let path = path.to_path_buf();
        let metadata = collect
            .metadata
            .ok_or_else(|| RecordingError::MissingMetadata { path: path.clone() })?;
        let format = metadata.get("format").cloned().unwrap_or_default();
        if OLD_FORMATS.contains(&format.as_str()) {
            return Err(RecordingError::OldFormat {
                path,
                found: format,
                known: READABLE_FORMATS.join(", "),
            });
        }
        if !READABLE_FORMATS.contains(&format.as_str()) {
            return Err(RecordingError::UnknownFormat {
                path,
                found: format,
                known: READABLE_FORMATS.join(", "),
            });
        }
        let config = collect
            .config
            .ok_or_else(|| RecordingError::MissingConfig { path: path.clone() })?;
        let raw = if keep_raw {
            let kept = |t: &&String| collect.channels.contains_key(*t);
            collect.records.raw.keys().filter(kept).cloned().collect()
        } else {
            BTreeSet::new()
        };
        Ok(Self {
            path,
            config,
            metadata,
            declared: collect.declared,
            channels: collect.channels,
            raw,
        })
    }

    /// The scenario the recording was made with.
    pub fn scenario(&self) -> Result<Scenario, RecordingError> {
        Scenario::from_toml(&self.config, CONFIG_ATTACHMENT).map_err(|e| {
            RecordingError::BadConfig {
                path: self.path.clone(),
                detail: e.to_string(),
            }
        })
    }

    /// The format of the kept messages: [`Format::Raw`] if raw samples were kept.
    pub fn kept_format(&self) -> Format {
        if self.raw.is_empty() {
            Format::Json
        } else {
            Format::Raw
        }
    }

    /// The kept messages of `channel` (none for a channel that was not kept).
    pub fn messages(&self, channel: &str) -> &[Message] {
        self.channels.get(channel).map_or(&[], Vec::as_slice)
    }

    /// Decodes every message of a channel.
    ///
    /// Long channels are decoded in parallel, one contiguous share of the messages per core;
    /// the result is in message order and the first bad message (by index) is the error.
    pub fn decode<T: DeserializeOwned + Send>(
        &self,
        channel: &str,
    ) -> Result<Vec<T>, RecordingError> {
        let messages = self.messages(channel);
        let raw = self
            .raw
            .contains(channel)
            .then(|| channels::channel(channel))
            .flatten();
        let cx = reading_context(Some(&self.metadata));
        let decode = |offset: usize, share: &[Message]| -> Result<Vec<T>, RecordingError> {
            let mut buffer = Vec::new();
            share
                .iter()
                .enumerate()
                .map(|(i, m)| {
                    let bad = |detail| self.bad_message(channel, offset + i, detail);
                    let json = match raw {
                        Some(c) => {
                            match c.record_of_raw(&m.data, &cx, &mut buffer) {
                                Some(r) => r.map_err(|e| bad(e.to_string()))?,
                                None => {
                                    return Err(bad(format!(
                                        "{} bytes are not a sample of `{channel}`",
                                        m.data.len()
                                    )));
                                }
                            }
                            buffer.as_slice()
                        }
                        None => m.data.as_slice(),
                    };
                    serde_json::from_slice(json).map_err(|e| bad(e.to_string()))
                })
                .collect()
        };
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        if threads < 2 || messages.len() < PARALLEL_FROM {
            return decode(0, messages);
        }
        let share = messages.len().div_ceil(threads);
        let parts: Vec<Result<Vec<T>, RecordingError>> = std::thread::scope(|scope| {
            let handles: Vec<_> = messages
                .chunks(share)
                .enumerate()
                .map(|(k, part)| scope.spawn(move || decode(k * share, part)))
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
                .collect()
        });
        let mut out = Vec::with_capacity(messages.len());
        for part in parts {
            out.extend(part?);
        }
        Ok(out)
    }

    pub fn states(&self) -> Result<Vec<StateRecord>, RecordingError> {
        if self.raw.contains(channels::STATE) {
            let period = reading_context(Some(&self.metadata)).period;
            return self.records_of_samples(channels::STATE, |b| {
                bus::wire::from_bytes::<bus::PlantStateV2>(b)
                    .map(|s| StateRecord::from_wire(&s, period))
            });
        }
        self.decode(channels::STATE)
    }
    pub fn commands(&self) -> Result<Vec<CommandRecord>, RecordingError> {
        if self.raw.contains(channels::COMMAND) {
            let period = reading_context(Some(&self.metadata)).period;
            return self.records_of_samples(channels::COMMAND, |b| {
                bus::wire::from_bytes::<bus::CommandV3>(b)
                    .map(|c| CommandRecord::from_wire(&c, period))
            });
        }
        self.decode(channels::COMMAND)
    }

    /// Message `index` of `channel` cannot be read: `detail` says why.
    pub(crate) fn bad_message(
        &self,
        channel: &str,
        index: usize,
        detail: String,
    ) -> RecordingError {
        RecordingError::BadMessage {
            path: self.path.clone(),
            channel: channel.to_string(),
            index,
            detail,
        }
    }

    /// The records of a channel whose raw samples were kept (format 3), each made from its
    /// wire sample (`record`; `None` for bytes of the wrong size) as the recorder makes it: a
    /// copy and the record's checks, without the JSON that [`Recording::decode`] goes through.
    fn records_of_samples<T>(
        &self,
        channel: &str,
        record: impl Fn(&[u8]) -> Option<Result<T, RecordingError>>,
    ) -> Result<Vec<T>, RecordingError> {
        self.messages(channel)
            .iter()
            .enumerate()
            .map(|(index, m)| {
                let bad = |detail| self.bad_message(channel, index, detail);
                match record(&m.data) {
                    Some(r) => r.map_err(|e| bad(e.to_string())),
                    None => Err(bad(format!(
                        "{} bytes are not a sample of `{channel}`",
                        m.data.len()
                    ))),
                }
            })
            .collect()
    }
    pub fn diagnostics(&self) -> Result<Vec<DiagnosticsRecord>, RecordingError> {
        self.decode(channels::DIAGNOSTICS)
    }
    pub fn timing(&self) -> Result<Vec<TimingRecord>, RecordingError> {
        self.decode(channels::TIMING)
    }
    pub fn events(&self) -> Result<Vec<EventRecord>, RecordingError> {
        self.decode(channels::EVENTS)
    }

    /// Checks that a channel's ticks run 0, 1, 2, ... without a gap.
    pub fn check_contiguous(
        &self,
        channel: &str,
        ticks: impl IntoIterator<Item = u64>,
    ) -> Result<(), RecordingError> {
        let mut prev: Option<u64> = None;
        for tick in ticks {
            let expected = prev.map_or(0, |p| p + 1);
            if tick != expected {
                return Err(RecordingError::Gap {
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

/// The messages of one channel of a recording, read a chunk at a time: memory holds at most one
/// chunk's messages, whatever the file's size. The file is checked as it is read; the last item
/// is the error of a damaged file, and a file is only known to be good once the iterator has
/// ended without one.
#[derive(Debug)]
pub struct ChannelMessages {
    reader: Reader<BufReader<File>>,
    channel: String,
    queue: VecDeque<Result<Message, RecordingError>>,
    metadata: Option<BTreeMap<String, String>>,
    records: Records,
    path: PathBuf,
    /// Messages of the channel read so far.
    index: usize,
    done: bool,
}

struct Pull<'a> {
    path: &'a Path,
    channel: &'a str,
    queue: &'a mut VecDeque<Result<Message, RecordingError>>,
    metadata: &'a mut Option<BTreeMap<String, String>>,
    records: &'a mut Records,
    index: &'a mut usize,
}

impl Visitor for Pull<'_> {
    fn item(&mut self, item: Item<'_>) -> ControlFlow<()> {
        match item {
            Item::Metadata { name, metadata } if name == METADATA_NAME => {
                *self.metadata = Some(metadata.clone());
            }
            Item::Channel { topic, .. } if topic == self.channel => {
                self.records
                    .declare(topic, format_of(self.metadata.as_ref()));
            }
            Item::Message {
                topic,
                log_time,
                data,
                ..
            } if topic == self.channel => {
                let message = self
                    .records
                    .message(topic, data, self.metadata.as_ref())
                    .map(|data| Message { log_time, data })
                    .map_err(|detail| RecordingError::BadMessage {
                        path: self.path.to_path_buf(),
                        channel: topic.to_string(),
                        index: *self.index,
                        detail,
                    });
                *self.index += 1;
                self.queue.push_back(message);
            }
            _ => {}
        }
        ControlFlow::Continue(())
    }

    fn pause(&self) -> bool {
        !self.queue.is_empty()
    }
}

impl ChannelMessages {
    pub fn open(path: &Path, channel: &str) -> Result<Self, RecordingError> {
        Ok(Self {
            reader: Reader::open(path, &ReadOptions::default())?,
            channel: channel.to_string(),
            queue: VecDeque::new(),
            metadata: None,
            records: Records::default(),
            path: path.to_path_buf(),
            index: 0,
            done: false,
        })
    }
}

impl Iterator for ChannelMessages {
    type Item = Result<Message, RecordingError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(m) = self.queue.pop_front() {
                if m.is_err() {
                    self.done = true;
                    self.queue.clear();
                }
                return Some(m);
            }
            if self.done {
                return None;
            }
            let mut pull = Pull {
                path: &self.path,
                channel: &self.channel,
                queue: &mut self.queue,
                metadata: &mut self.metadata,
                records: &mut self.records,
                index: &mut self.index,
            };
            match self.reader.read_until(&mut pull) {
                Ok(Progress::Paused) => {}
                Ok(Progress::End(_)) => self.done = true,
                Err(e) => {
                    self.done = true;
                    self.queue.clear();
                    return Some(Err(e));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::RecordingWriter;
    use crate::channels::Sample;
    use crate::compare::Tolerance;
    use bus::wire::{CommandV3, DiagnosticsV2, PlantStateV2};
    use proptest::prelude::*;
    use std::io::Cursor;

    fn sample_recording() -> Vec<u8> {
        recording_in(Format::Json)
    }

    fn recording_in(format: Format) -> Vec<u8> {
        let scenario = Scenario::default();
        let mut w = RecordingWriter::in_format(
            Cursor::new(Vec::new()),
            Path::new("mem.mcap"),
            &scenario,
            &BTreeMap::new(),
            format,
        )
        .unwrap();
        for tick in 0..50 {
            let s = PlantStateV2 {
                tick,
                q: [tick as f64 * 0.1, 1.0 / 3.0],
                drive_state: [4, 7],
                published_ns: 1_000_000 * tick + 17 * (format as u64),
                ..PlantStateV2::ZERO
            };
            w.write_sample(&Sample::State(s)).unwrap();
            w.write_sample(&Sample::Command(CommandV3::at(tick, [1.0, -2.5e-7])))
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

    /// Format 3 holds the samples' bytes; read back, its channels are the JSON records format 2
    /// holds, message for message, and the two compare identical on every deterministic channel.
    #[test]
    fn raw_samples_read_back_as_the_records_of_format_2() {
        let dir = tempfile::tempdir().unwrap();
        let write = |name: &str, format| {
            let path = dir.path().join(name);
            std::fs::write(&path, recording_in(format)).unwrap();
            Recording::open(&path).unwrap()
        };
        let (json, raw) = (write("2.mcap", Format::Json), write("3.mcap", Format::Raw));
        assert_eq!(raw.metadata["format"], crate::FORMAT_RAW);
        for c in channels::CHANNELS.iter().filter(|c| c.raw.is_some()) {
            assert_eq!(json.messages(c.name), raw.messages(c.name), "{}", c.name);
        }
        assert_eq!(json.states().unwrap(), raw.states().unwrap());
        assert_eq!(raw.states().unwrap()[2].drive_state[1], "fault");
        let names = crate::compare::default_channels(&json, &raw);
        assert!(names.iter().any(|n| n == channels::STATE), "{names:?}");
        for c in crate::compare::compare_recordings(&json, &raw, &names, Tolerance::EXACT).unwrap()
        {
            assert!(c.is_identical(), "{c:?}");
        }
        let streamed: Vec<Message> = ChannelMessages::open(&raw.path, channels::STATE)
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(streamed, json.messages(channels::STATE));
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
        assert!(matches!(e, RecordingError::NotMcap { .. }), "{e}");
        let bytes = sample_recording();
        let e = Recording::from_bytes(&bytes[..bytes.len() / 2], Path::new("x")).unwrap_err();
        assert!(
            matches!(
                e,
                RecordingError::Truncated { .. } | RecordingError::Unfinished { .. }
            ),
            "{e}"
        );
    }

    /// Every single-bit flip of a small recording is refused: the chunk, data-section, summary
    /// and attachment CRCs cover every byte.
    #[test]
    fn every_single_bit_flip_is_refused() {
        let bytes = sample_recording();
        let mut flipped = bytes.clone();
        let mut refused = 0;
        for pos in (0..bytes.len()).step_by(3) {
            let bit = pos % 8;
            flipped[pos] ^= 1 << bit;
            let r = Recording::from_bytes(&flipped, Path::new("flip.mcap"));
            assert!(r.is_err(), "flip of bit {bit} at byte {pos} accepted");
            refused += 1;
            flipped[pos] ^= 1 << bit;
        }
        assert!(refused > 1000, "{refused}");
    }

    /// One channel at a time, a chunk at a time, the same messages as the whole read.
    #[test]
    fn channel_messages_stream_what_open_keeps() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.mcap");
        std::fs::write(&path, sample_recording()).unwrap();
        let whole = Recording::open(&path).unwrap();
        for c in channels::CHANNELS.iter().map(|c| c.name) {
            let streamed: Vec<Message> = ChannelMessages::open(&path, c)
                .unwrap()
                .collect::<Result<_, _>>()
                .unwrap();
            assert_eq!(streamed, whole.messages(c), "{c}");
        }
        let header = Recording::open_only(&path, &[]).unwrap();
        assert!(header.channels.is_empty());
        assert_eq!(header.declared[channels::STATE], 50);
        assert_eq!(header.declared.len(), channels::CHANNELS.len());
        let states = Recording::open_only(&path, &[channels::STATE]).unwrap();
        assert_eq!(states.messages(channels::STATE).len(), 50);
        assert!(states.messages(channels::COMMAND).is_empty());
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
