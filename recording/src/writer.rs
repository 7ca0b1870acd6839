//! Writing a recording: one JSON channel per row of [`CHANNELS`], the scenario attached, and
//! optionally the same messages to a [`Mirror`] (the live view) at the viewer's rate.
//!
//! A recording survives its writer: the open chunk is closed and flushed to the file at every
//! second of logical time (and whenever it holds [`CHUNK_SIZE`]), so a recorder that is killed,
//! or runs out of disk, leaves a file whose complete chunks [`crate::recover`] saves, losing at
//! most the last second.
//!
//! What a recording keeps in memory grows with its chunks, and only with them: the summary at
//! the end of the file holds a chunk index per chunk (so that a viewer can seek without reading
//! the whole file), and mcap's writer keeps those indexes until [`RecordingWriter::finish`]
//! writes them. A chunk index takes about 140 bytes in the file (the offsets of the chunk's
//! message indexes, 10 bytes per channel in it, and 80 bytes of times, offsets and sizes) and
//! about 300 in memory (the index, its map of message-index offsets, the compression's name).
//! [`CHUNK_SIZE`] is large enough that at the rig's rates the per-second flush is what closes a
//! chunk: one chunk per second of logical time, about 1 MB of memory per hour of recording at
//! any rate up to [`CHUNK_SIZE`] bytes per second (the default scenario writes 1.7 MB/s). The first write error is kept and reported in plain words; the
//! writer refuses everything after it, as mcap's own writer does.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, BufWriter, Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

use mcap::McapError;
use mcap::records::{MessageHeader, Metadata};
use scenario::Scenario;

use crate::RecordingError;
use crate::channels::{self, CHANNELS, Context, Format, Input, Rate, Sample, Source};
use crate::output::Output;
use crate::records::EventRecord;
use crate::{CONFIG_ATTACHMENT, METADATA_NAME};

/// The recorder closes and flushes its chunk at least this often, in logical time [ns].
pub const FLUSH_EVERY_NS: u64 = 1_000_000_000;
/// The recorder closes its chunk once it holds this much (uncompressed) [bytes]: more than a
/// second of the default scenario (1.7 MB), so that chunks, and the chunk indexes kept for the
/// summary, come once per second of logical time; small enough that a chunk of a faster
/// scenario (the period goes down to 1 µs) stays a few MB in memory until it is written.
pub const CHUNK_SIZE: u64 = 4 * 1024 * 1024;

impl RecordingError {
    /// The error of a failed MCAP write, in plain words where the cause is known.
    pub fn of(path: &Path, tick: u64, cause: McapError) -> Self {
        let path = path.to_path_buf();
        match cause {
            McapError::Io(io) => match full(&io) {
                Some(what) => RecordingError::Full { path, tick, what },
                None => RecordingError::WriteIo {
                    path,
                    tick,
                    cause: io,
                },
            },
            cause => RecordingError::Mcap { path, tick, cause },
        }
    }

    /// Whether the storage filled up (the disk, the quota or the file size limit).
    pub fn is_full(&self) -> bool {
        matches!(self, RecordingError::Full { .. })
    }
}

/// What a full storage is called, if `e` says the storage is full.
fn full(e: &io::Error) -> Option<&'static str> {
    full_kind(e.kind())
}

/// [`full`] by the error's kind.
fn full_kind(kind: io::ErrorKind) -> Option<&'static str> {
    match kind {
        io::ErrorKind::StorageFull => Some("no space left on the device"),
        io::ErrorKind::QuotaExceeded => Some("the disk quota is exhausted"),
        io::ErrorKind::FileTooLarge => Some("the file has reached the largest size allowed"),
        _ => None,
    }
}

/// Where the recorded messages go besides the file: the live view.
pub trait Mirror {
    /// A message of the channel `CHANNELS[channel]` with its log time [ns].
    fn message(&mut self, channel: usize, log_time: u64, data: &[u8]);
}

/// The file under the MCAP writer, noting the kind of its first failed write or seek: mcap
/// wraps an I/O error of a message's header in an error of its own, whose kind is `Other`, and
/// a full disk would then be reported as an unknown write error.
struct Noting<W> {
    inner: W,
    first_error: Arc<OnceLock<io::ErrorKind>>,
}

impl<W> Noting<W> {
    fn note<T>(&self, result: io::Result<T>) -> io::Result<T> {
        if let Err(e) = &result {
            let _ = self.first_error.set(e.kind());
        }
        result
    }
}

impl<W: Write> Write for Noting<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let result = self.inner.write(buf);
        self.note(result)
    }

    fn flush(&mut self) -> io::Result<()> {
        let result = self.inner.flush();
        self.note(result)
    }
}

impl<W: Seek> Seek for Noting<W> {
    fn seek(&mut self, pos: io::SeekFrom) -> io::Result<u64> {
        let result = self.inner.seek(pos);
        self.note(result)
    }
}

/// An MCAP file being written.
pub struct RecordingWriter<W: Write + Seek> {
    writer: mcap::Writer<Noting<W>>,
    /// The kind of the file's first I/O error, which [`Noting`] keeps.
    first_error: Arc<OnceLock<io::ErrorKind>>,
    path: PathBuf,
    /// Per row of [`CHANNELS`]: its MCAP channel id and the next sequence number.
    channel_ids: Vec<u16>,
    sequences: Vec<u32>,
    context: Context,
    buffer: Vec<u8>,
    /// Gets every event and, of the other channels, the ticks a viewer channel takes.
    mirror: Option<Box<dyn Mirror>>,
    /// The open chunk is closed once every per-tick channel has written up to this log time
    /// [ns].
    next_flush_ns: u64,
    /// Per row of [`CHANNELS`]: the log time of the tick after its last message, for the
    /// channels with a message per sample of a topic (state, command, diagnostics, timing);
    /// `None` for the others. They arrive a few ticks apart (commands lead states), and a chunk
    /// closed on the first of them would leave the others' last ticks of the second for the
    /// next chunk.
    next_ns: [Option<u64>; CHANNELS.len()],
    /// A message went into the open chunk (a chunk without one must never be closed).
    chunk_has_message: bool,
    last_tick: u64,
    /// The first write error; every later write is refused with it.
    failed: bool,
}

impl<W: Write + Seek> core::fmt::Debug for RecordingWriter<W> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("RecordingWriter")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

impl RecordingWriter<BufWriter<File>> {
    /// Creates `path`, which must not exist, and writes the header, config, metadata and
    /// channels (the recorder itself goes through [`Output`] to honour `--force`).
    pub fn create(
        path: &Path,
        scenario: &Scenario,
        extra: &BTreeMap<String, String>,
    ) -> Result<Self, RecordingError> {
        let (_, file) = Output::create(path, false)?;
        Self::new(BufWriter::new(file), path, scenario, extra)
    }
}

/// The MCAP writer options of every file the rig writes: zstd chunks of [`CHUNK_SIZE`],
/// compressed in the writing thread. The `mcap` crate's default, one compression thread per
/// core, makes the compressed bytes depend on the machine's cores and costs its threads'
/// hand-offs; in a lockstep run the plant and the controller need both cores anyway.
pub fn write_options() -> mcap::WriteOptions {
    mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_level(COMPRESSION_LEVEL)
        .compression_threads(0)
        .chunk_size(Some(CHUNK_SIZE))
}

/// zstd's level of the chunks.
const COMPRESSION_LEVEL: u32 = 1;

/// An MCAP writer of the rig's options (zstd chunks of [`CHUNK_SIZE`]) on `out`, with the
/// scenario attached: the start of a recording and of a diff recording.
pub(crate) fn start<W: Write + Seek>(
    out: W,
    scenario: &Scenario,
) -> Result<mcap::Writer<W>, McapError> {
    start_with(out, scenario.to_toml())
}

/// [`start`] with the scenario attached as `config`, its text as given.
fn start_with<W: Write + Seek>(out: W, config: String) -> Result<mcap::Writer<W>, McapError> {
    let options = write_options()
        .library(format!("hilrig {}", bus::RIG_VERSION))
        .profile("");
    let mut writer = mcap::Writer::with_options(out, options)?;
    writer.attach(&mcap::Attachment {
        log_time: 0,
        create_time: 0,
        name: CONFIG_ATTACHMENT.to_string(),
        media_type: "application/toml".to_string(),
        data: config.into_bytes().into(),
    })?;
    Ok(writer)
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
    ) -> Result<Self, RecordingError> {
        Self::in_format(out, path, scenario, extra, Format::default())
    }

    /// [`RecordingWriter::new`] in `format`.
    pub fn in_format(
        out: W,
        path: &Path,
        scenario: &Scenario,
        extra: &BTreeMap<String, String>,
        format: Format,
    ) -> Result<Self, RecordingError> {
        let mut metadata = BTreeMap::from([
            ("format".to_string(), format.name().to_string()),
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
        Self::copying(out, path, scenario, scenario.to_toml(), metadata, format)
    }

    /// A recording of `scenario` in `format` whose `config.toml` attachment is `config` and
    /// whose `rig` metadata is `metadata`, both exactly as given (a migration keeps an older
    /// recording's).
    pub fn copying(
        out: W,
        path: &Path,
        scenario: &Scenario,
        config: String,
        metadata: BTreeMap<String, String>,
        format: Format,
    ) -> Result<Self, RecordingError> {
        let path = path.to_path_buf();
        let first_error = Arc::new(OnceLock::new());
        let out = Noting {
            inner: out,
            first_error: first_error.clone(),
        };
        let err = |cause| RecordingError::of(&path, 0, cause);
        let mut writer = start_with(out, config).map_err(err)?;
        writer
            .write_metadata(&Metadata {
                name: METADATA_NAME.to_string(),
                metadata,
            })
            .map_err(err)?;
        let mut channel_ids = Vec::with_capacity(CHANNELS.len());
        for c in &CHANNELS {
            let declared = c.declared(format);
            let schema_id = writer
                .add_schema(
                    declared.schema_name,
                    declared.schema_encoding,
                    &c.schema_in(format, scenario),
                )
                .map_err(err)?;
            channel_ids.push(
                writer
                    .add_channel(
                        schema_id,
                        c.name,
                        declared.message_encoding,
                        &BTreeMap::new(),
                    )
                    .map_err(err)?,
            );
        }
        Ok(Self {
            writer,
            first_error,
            path,
            sequences: vec![0; channel_ids.len()],
            channel_ids,
            context: Context::new(scenario).in_format(format),
            buffer: Vec::with_capacity(4096),
            mirror: None,
            next_flush_ns: FLUSH_EVERY_NS,
            next_ns: CHANNELS.map(|c| {
                (c.rate == Rate::Every && matches!(c.source, Source::Topic(_))).then_some(0)
            }),
            chunk_has_message: false,
            last_tick: 0,
            failed: false,
        })
    }

    /// Sends the messages to `mirror` too: every event, and of the other channels those of the
    /// ticks a [`Rate::Viewer`] channel takes (`viewer.rate`).
    pub fn mirror(&mut self, mirror: Box<dyn Mirror>) {
        self.mirror = Some(mirror);
    }

    fn fail(&mut self, tick: u64, cause: McapError) -> RecordingError {
        self.failed = true;
        let refused = matches!(cause, McapError::AttemptedWriteAfterFailure);
        let error = RecordingError::of(&self.path, tick, cause);
        match self.first_error.get().copied().and_then(full_kind) {
            Some(what) if !error.is_full() && !refused => RecordingError::Full {
                path: self.path.clone(),
                tick,
                what,
            },
            _ => error,
        }
    }

    fn write(
        &mut self,
        channel: usize,
        tick: u64,
        live: bool,
        message: &[u8],
    ) -> Result<(), RecordingError> {
        self.write_at(channel, tick, self.context.log_time(tick), live, message)
    }

    /// Writes `message` as it is to the channel `CHANNELS[channel]` at `log_time` [ns]: a
    /// message copied from another recording (its tick, for closing chunks each second, is
    /// the one of its log time). Nothing goes to the mirror.
    pub fn copy(
        &mut self,
        channel: usize,
        log_time: u64,
        message: &[u8],
    ) -> Result<(), RecordingError> {
        let tick = (log_time as f64 / (self.context.period * 1e9)).round() as u64;
        self.write_at(channel, tick, log_time, false, message)
    }

    fn write_at(
        &mut self,
        channel: usize,
        tick: u64,
        log_time: u64,
        live: bool,
        message: &[u8],
    ) -> Result<(), RecordingError> {
        if self.failed {
            return Err(self.fail(tick, McapError::AttemptedWriteAfterFailure));
        }
        let header = MessageHeader {
            channel_id: self.channel_ids[channel],
            sequence: self.sequences[channel],
            log_time,
            publish_time: log_time,
        };
        self.sequences[channel] = self.sequences[channel].wrapping_add(1);
        self.writer
            .write_to_known_channel(&header, message)
            .map_err(|e| self.fail(tick, e))?;
        self.chunk_has_message = true;
        self.last_tick = self.last_tick.max(tick);
        if live && let Some(mirror) = &mut self.mirror {
            mirror.message(channel, log_time, message);
        }
        if let Some(next) = &mut self.next_ns[channel] {
            *next = self.context.log_time(tick + 1);
        }
        let tracked = || self.next_ns.iter().flatten().copied();
        let (slowest, fastest) = (tracked().min().unwrap_or(0), tracked().max().unwrap_or(0));
        // Once every per-tick channel has written the last tick of a second, that second is
        // complete: end its chunk and hand it to the file, so that a killed recorder or a full
        // disk loses at most the second after it. A channel a second behind the others (a
        // silent controller) is not waited for.
        let complete = slowest >= self.next_flush_ns;
        if complete || fastest >= self.next_flush_ns + FLUSH_EVERY_NS {
            if self.chunk_has_message {
                self.writer.flush().map_err(|e| self.fail(tick, e))?;
                self.chunk_has_message = false;
            }
            self.next_flush_ns = if complete {
                (slowest / FLUSH_EVERY_NS + 1) * FLUSH_EVERY_NS
            } else {
                fastest / FLUSH_EVERY_NS * FLUSH_EVERY_NS
            };
        }
        Ok(())
    }

    /// Writes the message of every channel `sample` feeds. A value JSON cannot hold leaves
    /// that channel's message out; the others are written, and the first such value is the
    /// error.
    pub fn write_sample(&mut self, sample: &Sample) -> Result<(), RecordingError> {
        self.context.observe(sample);
        let live = self.context.takes(Rate::Viewer, sample.tick());
        self.write_input(Input::Sample(sample), live)
    }

    pub fn write_event(
        &mut self,
        tick: u64,
        kind: &str,
        detail: impl Into<String>,
    ) -> Result<(), RecordingError> {
        let event = EventRecord::new(tick, self.context.period, kind, detail);
        self.write_input(Input::Event(&event), true)
    }

    fn write_input(&mut self, input: Input<'_>, live: bool) -> Result<(), RecordingError> {
        let tick = match input {
            Input::Sample(s) => s.tick(),
            Input::Event(e) => e.tick,
        };
        // The buffer is lent to the encoding while the messages are written from it.
        let mut buffer = std::mem::take(&mut self.buffer);
        let context = self.context;
        let result = channels::encode(input, &context, &mut buffer, |i, message| {
            self.write(i, tick, live, message)
        });
        self.buffer = buffer;
        result
    }

    /// Messages written to the channel called `name` so far.
    pub fn count(&self, name: &str) -> u32 {
        crate::channels::index(name).map_or(0, |i| self.sequences[i])
    }

    /// Writes the summary and footer. Must be called: dropping the writer loses its error.
    pub fn finish(mut self) -> Result<W, RecordingError> {
        let tick = self.last_tick;
        if self.failed {
            return Err(self.fail(tick, McapError::AttemptedWriteAfterFailure));
        }
        self.writer.finish().map_err(|e| self.fail(tick, e))?;
        let mut out = self.writer.into_inner().inner;
        out.flush()
            .map_err(|e| RecordingError::of(&self.path, tick, McapError::Io(e)))?;
        Ok(out)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::wire::{CommandV3, DiagnosticsV2, PlantStateV2};
    use std::io::Cursor;

    /// Messages per chunk of an MCAP file, in file order.
    fn messages_per_chunk(bytes: &[u8]) -> Vec<usize> {
        let mut counts = Vec::new();
        for record in mcap::read::LinearReader::new(bytes).unwrap() {
            if let mcap::records::Record::Chunk { header, data } = record.unwrap() {
                let n = mcap::read::ChunkReader::new(header, &data)
                    .unwrap()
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
            let state = PlantStateV2 {
                tick,
                ..PlantStateV2::ZERO
            };
            w.write_sample(&Sample::State(state)).unwrap();
            w.write_sample(&Sample::Command(CommandV3::at(tick, [1.0, 2.0])))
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

    /// A file of `capacity` bytes whose writes past it fail as `ulimit -f` makes them (EFBIG).
    struct Limited {
        file: Cursor<Vec<u8>>,
        capacity: u64,
    }

    impl Write for Limited {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            let room = self.capacity.saturating_sub(self.file.position()) as usize;
            if room == 0 {
                return Err(io::Error::from_raw_os_error(27));
            }
            self.file.write(&buf[..buf.len().min(room)])
        }

        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    impl Seek for Limited {
        fn seek(&mut self, pos: io::SeekFrom) -> io::Result<u64> {
            self.file.seek(pos)
        }
    }

    /// However the file's limit meets the writes (a chunk's compressed bytes, a message's
    /// header inside mcap, the summary), the error says the file has reached its largest
    /// size, with the `rig recover` advice.
    #[test]
    fn a_file_at_its_size_limit_is_named_full_wherever_the_write_fails() {
        let scenario = Scenario::default();
        for capacity in (2_000..200_000).step_by(997) {
            let mut w = RecordingWriter::new(
                Limited {
                    file: Cursor::new(Vec::new()),
                    capacity,
                },
                Path::new("limited.mcap"),
                &scenario,
                &BTreeMap::new(),
            )
            .unwrap();
            let failed = (0..10_000u64)
                .find_map(|tick| {
                    let state = PlantStateV2 {
                        tick,
                        q: [tick as f64 * 1e-3, 0.1 / (tick + 1) as f64],
                        ..PlantStateV2::ZERO
                    };
                    w.write_sample(&Sample::State(state)).err()
                })
                .or_else(|| w.finish().err());
            let e = failed.unwrap_or_else(|| panic!("{capacity} bytes held everything"));
            assert!(e.is_full(), "{capacity} bytes: {e}");
            assert!(
                e.to_string()
                    .contains("the file has reached the largest size allowed"),
                "{e}"
            );
        }
    }

    /// The chunk indexes that the writer keeps for the summary grow by one per second of logical
    /// time, not with the bytes written: ten seconds of the default scenario's 1 kHz channels,
    /// with values of full precision as a real run has them (1.7 MB a second), make at most one
    /// chunk a second.
    #[test]
    fn chunks_come_once_per_second_of_logical_time() {
        let scenario = Scenario::default();
        let mut w = RecordingWriter::new(
            Cursor::new(Vec::new()),
            Path::new("mem.mcap"),
            &scenario,
            &BTreeMap::new(),
        )
        .unwrap();
        let seconds = 10;
        let ticks = seconds * 1000;
        let v = |tick: u64, k: f64| libm::sin(tick as f64 * 1.0e-3 * k) * 0.123_456_789_012_345_6;
        let mut t_ns = 1_000_000_000_000u64;
        for tick in 0..ticks {
            let x = [v(tick, 1.0), v(tick, 1.7)];
            let state = PlantStateV2 {
                tick,
                q: x,
                qd: [v(tick, 2.1), v(tick, 2.9)],
                qdd: [v(tick, 3.3), v(tick, 3.7)],
                force: [v(tick, 4.1), v(tick, 4.3)],
                published_ns: t_ns,
                scheduled_ns: t_ns - 13_457,
                ..PlantStateV2::ZERO
            };
            w.write_sample(&Sample::State(state)).unwrap();
            let mut command = CommandV3::at(tick, [v(tick, 5.1), v(tick, 5.3)]);
            command.state_published_ns = t_ns;
            command.state_scheduled_ns = t_ns - 13_457;
            command.published_ns = t_ns + 21_311;
            w.write_sample(&Sample::Command(command)).unwrap();
            w.write_sample(&Sample::Diagnostics(DiagnosticsV2 {
                tick,
                q_nominal: [v(tick, 6.1), v(tick, 6.7)],
                error: [v(tick, 7.1), v(tick, 7.9)],
                law_values: core::array::from_fn(|i| v(tick, 8.0 + i as f64)),
                law: scenario.controller.law as u32,
                ..DiagnosticsV2::ZERO
            }))
            .unwrap();
            t_ns += 1_000_000 + tick % 7 * 1_311;
        }
        let bytes = w.finish().unwrap().into_inner();
        let chunks = messages_per_chunk(&bytes);
        let messages: usize = chunks.iter().sum();
        assert!(messages >= 4 * ticks as usize, "{messages} messages");
        assert!(
            chunks.len() <= seconds as usize + 1,
            "{} chunks for {seconds} s: {chunks:?}",
            chunks.len()
        );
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
            let state = PlantStateV2 {
                tick,
                ..PlantStateV2::ZERO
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
