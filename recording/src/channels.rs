//! The recording's channels: one table, from which the writer, the reader, the comparison, the
//! live view, the validator and the documentation all take their channels.
//!
//! Each channel's messages come from one topic's samples or from the recorder's events
//! (`/rig/events`, and the same events as `/rig/log`). A channel has one message per sample or
//! per event ([`Rate::Every`]), or one every [`Context::viewer_every`] ticks of its topic
//! ([`Rate::Viewer`]: the 3D scene, at the scenario's `viewer.rate`).
//!
//! A new channel fed by a new topic is five files: the wire type and its line in
//! `cyclic_topics!` (`bus/src/wire_types.rs`; the topic constant, [`Sample`]'s variant and the
//! recorder's subscription follow from that line), its producer publishing it (e.g. a port of
//! `controller::process::Ports`, and the same port counted in `bench/src/loops.rs`), its record
//! (`records.rs`) and its row here. The README's channel table and `tests/channels.json` (the
//! Python checks' cyclic channels) are then regenerated with
//! `HILRIG_BLESS=1 cargo test -p hilrig-tests --test docs`, and that test fails until they are.

use bus::{PLANT_STATE, TopicName};
use serde::Serialize;

use crate::RecordingError;
use crate::records::{
    self, CommandRecord, DiagnosticsJson, EventRecord, StateRecord, TimingRecord,
};
use crate::scene;

pub const STATE: &str = StateRecord::CHANNEL;
pub const COMMAND: &str = CommandRecord::CHANNEL;
pub const DIAGNOSTICS: &str = DiagnosticsJson::CHANNEL;
pub const TIMING: &str = TimingRecord::CHANNEL;
pub const EVENTS: &str = EventRecord::CHANNEL;
pub const LOG: &str = "/rig/log";
pub const TRANSFORMS: &str = "/tf";
pub const SCENE: &str = "/scene";
pub const SCENE_NOMINAL: &str = "/scene/nominal";

/// Whether a channel's messages are a pure function of the scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeBase {
    /// Logical time only: two lockstep runs give identical messages.
    Logical,
    /// The machine's clock: differs between runs by nature; never compared by default.
    WallClock,
}

/// Where a channel's messages come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// This topic's samples.
    Topic(TopicName),
    /// The recorder's events (start, stop, misses, gaps, faults).
    Recorder,
}

/// How many of its source's samples a channel records.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rate {
    /// One message per sample (or event).
    Every,
    /// One message for the ticks that are multiples of [`Context::viewer_every`]: a viewer's rate
    /// on logical time.
    Viewer,
}

/// One channel of a recording.
#[derive(Debug)]
pub struct Channel {
    pub name: &'static str,
    pub schema_name: &'static str,
    pub source: Source,
    pub rate: Rate,
    pub time_base: TimeBase,
    /// What its messages hold, for the documentation.
    pub description: &'static str,
    /// The channel's JSON schema for a run of `scenario`.
    pub schema: fn(&scenario::Scenario) -> Vec<u8>,
    /// The message of this channel for `input`, into `out`; `Ok(false)` if the input feeds
    /// another channel.
    pub encode: fn(Input<'_>, &Context, &mut Vec<u8>) -> Result<bool, RecordingError>,
    /// In format 3, a channel of one message per sample holds the samples themselves.
    pub raw: Option<Raw>,
}

/// A channel that holds, in format 3, its topic's samples exactly as they were on the bus: a
/// ROS 1 message of the wire type's fields ([`crate::ros1`]).
#[derive(Debug)]
pub struct Raw {
    pub schema_name: &'static str,
    /// Its `ros1msg` schema for a run of `scenario`.
    pub schema: fn(&scenario::Scenario) -> String,
    /// The sample's fields that hold the machine's clock: never compared (the JSON record,
    /// which comparison and replay read, leaves them out).
    pub wall_clock: &'static [&'static str],
}

/// The recording formats this build writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Format {
    /// One JSON message per sample and channel ([`crate::FORMAT`]).
    #[default]
    Json,
    /// The samples of the [`Raw`] channels as they were on the bus ([`crate::FORMAT_RAW`]).
    Raw,
}

impl Format {
    /// The name in the `rig` metadata record.
    pub fn name(self) -> &'static str {
        match self {
            Format::Json => crate::FORMAT,
            Format::Raw => crate::FORMAT_RAW,
        }
    }

    /// The format called `name` (the metadata's, or `2` / `3` on a command line).
    pub fn from_name(name: &str) -> Option<Format> {
        match name {
            crate::FORMAT | "2" => Some(Format::Json),
            crate::FORMAT_RAW | "3" => Some(Format::Raw),
            _ => None,
        }
    }

    /// `--format` on a command line (a clap value parser): `2` or `3`, or a metadata name.
    pub fn from_arg(s: &str) -> Result<Format, String> {
        Format::from_name(s).ok_or_else(|| format!("`{s}` is not a recording format: 2 or 3"))
    }
}

/// The format's number, as `--format` takes it.
impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Format::Json => "2",
            Format::Raw => "3",
        })
    }
}

/// How a channel is declared in a recording of `format`.
#[derive(Debug, Clone, PartialEq)]
pub struct Declared {
    pub schema_name: &'static str,
    pub schema_encoding: &'static str,
    pub message_encoding: &'static str,
}

impl Channel {
    /// Whether its messages in `format` are the samples' own bytes.
    pub fn is_raw(&self, format: Format) -> bool {
        format == Format::Raw && self.raw.is_some()
    }

    /// Its schema's name and encoding, and its messages' encoding, in `format`.
    pub fn declared(&self, format: Format) -> Declared {
        match (&self.raw, format) {
            (Some(raw), Format::Raw) => Declared {
                schema_name: raw.schema_name,
                schema_encoding: "ros1msg",
                message_encoding: "ros1",
            },
            _ => Declared {
                schema_name: self.schema_name,
                schema_encoding: "jsonschema",
                message_encoding: "json",
            },
        }
    }

    /// Its schema in `format` for a run of `scenario`.
    pub fn schema_in(&self, format: Format, scenario: &scenario::Scenario) -> Vec<u8> {
        match (&self.raw, format) {
            (Some(raw), Format::Raw) => (raw.schema)(scenario).into_bytes(),
            _ => (self.schema)(scenario),
        }
    }

    /// The bytes of a raw sample of this channel that hold the machine's clock
    /// ([`Raw::wall_clock`]).
    pub fn wall_clock_bytes(&self) -> Vec<core::ops::Range<usize>> {
        let (Some(raw), Source::Topic(topic)) = (&self.raw, self.source) else {
            return Vec::new();
        };
        let Some((_, fields)) = Sample::fields(topic) else {
            return Vec::new();
        };
        fields
            .iter()
            .filter(|f| raw.wall_clock.contains(&f.name))
            .map(|f| f.range())
            .collect()
    }

    /// The JSON record of a raw message of this channel (format 3): what comparison, replay
    /// and `rig cat` read, the same as format 2 holds. `None` if it is not a sample of the
    /// channel's topic.
    pub fn record_of_raw(
        &self,
        data: &[u8],
        cx: &Context,
        out: &mut Vec<u8>,
    ) -> Option<Result<(), RecordingError>> {
        let Source::Topic(topic) = self.source else {
            return None;
        };
        let sample = Sample::from_bytes(topic, data)?;
        match (self.encode)(Input::Sample(&sample), cx, out) {
            Ok(true) => Some(Ok(())),
            Ok(false) => None,
            Err(e) => Some(Err(e)),
        }
    }
}

/// What a channel's message is made of.
#[derive(Debug, Clone, Copy)]
pub enum Input<'a> {
    Sample(&'a Sample),
    Event(&'a EventRecord),
}

/// What encoding needs beyond the sample.
#[derive(Debug, Clone, Copy)]
pub struct Context {
    /// Tick period [s], for the logical time `t`.
    pub period: f64,
    /// Ticks between two messages of a [`Rate::Viewer`] channel (and of the live view).
    pub viewer_every: u64,
    /// Publication time of the first state the recorder received, from which `/rig/timing`
    /// counts [ns, monotonic clock]; set by [`Context::observe`].
    pub origin_ns: Option<u64>,
    /// The format the messages are written in.
    pub format: Format,
}

impl Context {
    pub fn new(scenario: &scenario::Scenario) -> Self {
        Self {
            period: scenario.period,
            viewer_every: scenario.viewer.every(scenario.period),
            origin_ns: None,
            format: Format::Json,
        }
    }

    /// The same, for messages in `format`.
    pub fn in_format(self, format: Format) -> Self {
        Self { format, ..self }
    }

    /// Takes the timing origin from the first sample that carries a state's publication time.
    pub fn observe(&mut self, sample: &Sample) {
        if self.origin_ns.is_none() {
            self.origin_ns = match sample {
                Sample::State(s) => Some(s.published_ns),
                Sample::Command(c) => Some(c.state_published_ns),
                _ => None,
            };
        }
    }

    /// Logical time of `tick` [ns]: every channel's log time.
    pub fn log_time(&self, tick: u64) -> u64 {
        (tick as f64 * self.period * 1e9).round() as u64
    }

    /// Whether a channel at `rate` has a message for `tick`.
    pub fn takes(&self, rate: Rate, tick: u64) -> bool {
        rate == Rate::Every || tick.is_multiple_of(self.viewer_every)
    }
}

/// The schemas of Foxglove's well-known messages, as vendored from `@foxglove/schemas`
/// (recorded through [`records::compact_json`]).
const FRAME_TRANSFORMS_SCHEMA: &[u8] = include_bytes!("../schemas/foxglove/FrameTransforms.json");
const SCENE_UPDATE_SCHEMA: &[u8] = include_bytes!("../schemas/foxglove/SceneUpdate.json");
const LOG_SCHEMA: &[u8] = include_bytes!("../schemas/foxglove/Log.json");

/// Every channel, in the order they are declared in a recording.
pub const CHANNELS: [Channel; 9] = [
    Channel {
        name: StateRecord::CHANNEL,
        schema_name: "hilrig.PlantState",
        source: Source::Topic(PLANT_STATE.name()),
        rate: Rate::Every,
        time_base: TimeBase::Logical,
        description: "`tick` (the cycle counter), `t` [s], the true `q`, `qd`, `qdd`, `force`, `disturbance` as `[axis1, axis2]`, `applied_command` (-1 before the first), miss counters, status bits, what the controller saw (`q_measured`, `qd_measured`, `qdd_measured`), the watchdog count, and per axis the CiA 402 `statusword`, `error_code` and `drive_state`",
        schema: |_| records::json_schema::<StateRecord>(),
        encode: |i, cx, out| match i {
            Input::Sample(Sample::State(s)) => json(&StateRecord::from_wire(s, cx.period)?, out),
            _ => Ok(false),
        },
        raw: Some(Raw {
            schema_name: "hilrig/PlantStateV2",
            schema: |_| crate::ros1::plant_state(),
            wall_clock: &["published_ns", "scheduled_ns"],
        }),
    },
    Channel {
        name: CommandRecord::CHANNEL,
        schema_name: "hilrig.Command",
        source: Source::Topic(bus::COMMAND.name()),
        rate: Rate::Every,
        time_base: TimeBase::Logical,
        description: "`tick`, `t`, `force`, the CiA 402 `controlword` per axis",
        schema: |_| records::json_schema::<CommandRecord>(),
        encode: |i, cx, out| match i {
            Input::Sample(Sample::Command(c)) => {
                json(&CommandRecord::from_wire(c, cx.period)?, out)
            }
            _ => Ok(false),
        },
        raw: Some(Raw {
            schema_name: "hilrig/CommandV3",
            schema: |_| {
                crate::ros1::plain(
                    "hilrig CommandV3: the controller's command, as published on the bus",
                    <bus::CommandV3 as bus::wire::Wire>::FIELDS,
                )
            },
            wall_clock: &[
                "state_published_ns",
                "state_scheduled_ns",
                "state_received_ns",
                "published_ns",
            ],
        }),
    },
    Channel {
        name: DiagnosticsJson::CHANNEL,
        schema_name: "hilrig.Diagnostics",
        source: Source::Topic(bus::DIAGNOSTICS.name()),
        rate: Rate::Every,
        time_base: TimeBase::Logical,
        description: "nominal `q`, `qd`, `qdd`, the PD-type `qdd_desired`, `error`, and the fields the run's law declares (below)",
        schema: |s| records::diagnostics_schema(Some(controller::laws::spec(s.controller.law))),
        encode: |i, cx, out| match i {
            Input::Sample(Sample::Diagnostics(d)) => {
                json(&DiagnosticsJson::new(d, cx.period)?, out)
            }
            _ => Ok(false),
        },
        raw: Some(Raw {
            schema_name: "hilrig/DiagnosticsV2",
            schema: |s| crate::ros1::diagnostics(controller::laws::spec(s.controller.law)),
            wall_clock: &[],
        }),
    },
    Channel {
        name: TimingRecord::CHANNEL,
        schema_name: "hilrig.Timing",
        source: Source::Topic(bus::COMMAND.name()),
        rate: Rate::Every,
        time_base: TimeBase::WallClock,
        description: "the clock's facts of each exchange: publish times (from the first state's), period error, state-to-command latency, controller time [ns]",
        schema: |_| records::json_schema::<TimingRecord>(),
        encode: |i, cx, out| match i {
            Input::Sample(Sample::Command(c)) => {
                let origin = cx.origin_ns.unwrap_or(c.state_published_ns);
                json(&TimingRecord::from_wire(c, cx.period, origin), out)
            }
            _ => Ok(false),
        },
        raw: None,
    },
    Channel {
        name: EventRecord::CHANNEL,
        schema_name: "hilrig.Event",
        source: Source::Recorder,
        rate: Rate::Every,
        time_base: TimeBase::Logical,
        description: "`start`, `stop`, `deadline-miss`, `late-command`, `gap`, `fault`, `drive` (state changes), `drive-fault` (error code and reason), `peer` (died, froze, joined, left)",
        schema: |_| records::json_schema::<EventRecord>(),
        encode: |i, _, out| match i {
            Input::Event(e) => json(e, out),
            _ => Ok(false),
        },
        raw: None,
    },
    Channel {
        name: LOG,
        schema_name: "foxglove.Log",
        source: Source::Recorder,
        rate: Rate::Every,
        time_base: TimeBase::Logical,
        description: "the events of `/rig/events` for Foxglove's Log panel (`foxglove.Log`)",
        schema: |_| records::compact_json(LOG_SCHEMA),
        encode: |i, cx, out| match i {
            Input::Event(e) => json(&scene::log(e, cx.log_time(e.tick)), out),
            _ => Ok(false),
        },
        raw: None,
    },
    Channel {
        name: TRANSFORMS,
        schema_name: "foxglove.FrameTransforms",
        source: Source::Topic(PLANT_STATE.name()),
        rate: Rate::Viewer,
        time_base: TimeBase::Logical,
        description: "frames `world` → `wheel` (rotated by q1) → `mass` (q2 along the spoke) for the 3D panel, at `viewer.rate`",
        schema: |_| records::compact_json(FRAME_TRANSFORMS_SCHEMA),
        encode: |i, cx, out| match i {
            Input::Sample(Sample::State(s)) => json(&scene::frames(s, cx.log_time(s.tick)), out),
            _ => Ok(false),
        },
        raw: None,
    },
    Channel {
        name: SCENE,
        schema_name: "foxglove.SceneUpdate",
        source: Source::Topic(PLANT_STATE.name()),
        rate: Rate::Viewer,
        time_base: TimeBase::Logical,
        description: "the wheel with its mark, the spoke, the spring and the mass in those frames, at `viewer.rate`",
        schema: |_| records::compact_json(SCENE_UPDATE_SCHEMA),
        encode: |i, cx, out| match i {
            Input::Sample(Sample::State(s)) => json(&scene::rig(s, cx.log_time(s.tick)), out),
            _ => Ok(false),
        },
        raw: None,
    },
    Channel {
        name: SCENE_NOMINAL,
        schema_name: "foxglove.SceneUpdate",
        source: Source::Topic(bus::DIAGNOSTICS.name()),
        rate: Rate::Viewer,
        time_base: TimeBase::Logical,
        description: "a translucent ghost of the nominal position `q_nominal`, at `viewer.rate`",
        schema: |_| records::compact_json(SCENE_UPDATE_SCHEMA),
        encode: |i, cx, out| match i {
            Input::Sample(Sample::Diagnostics(d)) => {
                json(&scene::nominal(d, cx.log_time(d.tick)), out)
            }
            _ => Ok(false),
        },
        raw: None,
    },
];

/// Encodes `input` into every channel it feeds at its tick, calling `each` with the channel's
/// index in [`CHANNELS`] and its message (in `buffer`): the one encoding of the writer and of
/// [`crate::messages::Messages`]. A value JSON cannot hold leaves that channel's message out;
/// the others are encoded, and the first such value is the error.
pub fn encode<E: From<RecordingError>>(
    input: Input<'_>,
    cx: &Context,
    buffer: &mut Vec<u8>,
    mut each: impl FnMut(usize, &[u8]) -> Result<(), E>,
) -> Result<(), E> {
    let (source, tick) = match input {
        Input::Sample(s) => (Source::Topic(s.topic()), s.tick()),
        Input::Event(e) => (Source::Recorder, e.tick),
    };
    let mut refused = None;
    for (i, c) in CHANNELS.iter().enumerate() {
        if c.source != source || !cx.takes(c.rate, tick) {
            continue;
        }
        if let (true, Input::Sample(sample)) = (c.is_raw(cx.format), input) {
            // The sample as it was on the bus, copied once more: into the chunk.
            each(i, sample.bytes())?;
            continue;
        }
        match (c.encode)(input, cx, buffer) {
            Ok(true) => each(i, buffer)?,
            Ok(false) => {}
            Err(e) => refused = refused.or(Some(e)),
        }
    }
    refused.map_or(Ok(()), |e| Err(e.into()))
}

fn json<T: Serialize>(record: &T, out: &mut Vec<u8>) -> Result<bool, RecordingError> {
    out.clear();
    // Records hold only numbers, strings and arrays: serialising into memory cannot fail.
    serde_json::to_writer(&mut *out, record).unwrap_or_default();
    Ok(true)
}

/// The channel called `name`.
pub fn channel(name: &str) -> Option<&'static Channel> {
    CHANNELS.iter().find(|c| c.name == name)
}

/// Index of the channel called `name` in [`CHANNELS`].
pub fn index(name: &str) -> Option<usize> {
    CHANNELS.iter().position(|c| c.name == name)
}

/// Names of the channels that depend on the machine's clock.
pub fn wall_clock() -> impl Iterator<Item = &'static str> {
    CHANNELS
        .iter()
        .filter(|c| c.time_base == TimeBase::WallClock)
        .map(|c| c.name)
}

/// Names of the channels with one message per tick of their topic (their ticks have no gaps).
pub fn cyclic() -> impl Iterator<Item = &'static str> {
    CHANNELS
        .iter()
        .filter(|c| {
            matches!(c.source, Source::Topic(_))
                && c.rate == Rate::Every
                && c.time_base == TimeBase::Logical
        })
        .map(|c| c.name)
}

/// The channels as JSON, for checks outside Rust (`tests/channels.json`, which
/// `tests/validate_mcap.py` reads): each channel's name, schema name, source topic (or
/// `null` for the recorder's events), rate, time base, and whether it is [`cyclic`].
pub fn json_table() -> String {
    let cyclic: Vec<&str> = cyclic().collect();
    let rows: Vec<serde_json::Value> = CHANNELS
        .iter()
        .map(|c| {
            serde_json::json!({
                "name": c.name,
                "schema": c.schema_name,
                "topic": match c.source {
                    Source::Topic(t) => Some(t.suffix()),
                    Source::Recorder => None,
                },
                "rate": match c.rate {
                    Rate::Every => "every",
                    Rate::Viewer => "viewer",
                },
                "time": match c.time_base {
                    TimeBase::Logical => "logical",
                    TimeBase::WallClock => "clock",
                },
                "cyclic": cyclic.contains(&c.name),
            })
        })
        .collect();
    let mut out =
        serde_json::to_string_pretty(&serde_json::json!({ "channels": rows })).unwrap_or_default();
    out.push('\n');
    out
}

/// The channels as a markdown table, for the README.
pub fn markdown() -> String {
    let mut out = String::from(
        "| channel | schema | format 3 | from | time | what |\n|---|---|---|---|---|---|\n",
    );
    for c in &CHANNELS {
        let source = match c.source {
            Source::Topic(t) => format!("`rig/<namespace>/{}`", t.suffix()),
            Source::Recorder => "the recorder".to_string(),
        };
        let time = match c.time_base {
            TimeBase::Logical => "logical",
            TimeBase::WallClock => "clock (not compared)",
        };
        let raw = match &c.raw {
            Some(r) if r.wall_clock.is_empty() => {
                format!("the sample as on the bus: `{}` (`ros1msg`)", r.schema_name)
            }
            Some(r) => format!(
                "the sample as on the bus: `{}` (`ros1msg`); clock fields (not compared): {}",
                r.schema_name,
                r.wall_clock
                    .iter()
                    .map(|f| format!("`{f}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            None => "as format 2".to_string(),
        };
        out += &format!(
            "| `{}` | `{}` | {raw} | {source} | {time} | {} |\n",
            c.name, c.schema_name, c.description
        );
    }
    out +=
        "\nThe fields each law adds to `/controller/diagnostics` (`controller::laws::LAWS`):\n\n";
    out += "| law | field | what |\n|---|---|---|\n";
    for spec in controller::laws::LAWS {
        if spec.diagnostics.is_empty() {
            out += &format!("| `{}` | | none |\n", spec.name.as_str());
        }
        for f in spec.diagnostics {
            out += &format!(
                "| `{}` | `{}` | {} |\n",
                spec.name.as_str(),
                f.name,
                f.description.replace('|', "\\|")
            );
        }
    }
    out
}

/// One sample of any cyclic topic (the bus's own sum of its topics' wire types).
pub use bus::AnySample as Sample;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_topic_feeds_a_channel_and_names_are_unique() {
        for topic in bus::topics::ALL {
            assert!(
                CHANNELS.iter().any(|c| c.source == Source::Topic(topic)),
                "{topic:?}"
            );
        }
        let mut names: Vec<&str> = CHANNELS.iter().map(|c| c.name).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), CHANNELS.len());
        assert_eq!(wall_clock().collect::<Vec<_>>(), ["/rig/timing"]);
        // Every topic has one cyclic channel, whose messages the checks count per tick.
        for topic in bus::topics::ALL {
            let of_topic =
                cyclic().filter(|name| channel(name).unwrap().source == Source::Topic(topic));
            assert_eq!(of_topic.count(), 1, "{topic}");
        }
        assert!(
            [STATE, COMMAND, DIAGNOSTICS]
                .iter()
                .all(|c| cyclic().any(|x| x == *c))
        );
    }

    /// What Foxglove's and Lichtblick's `parseJsonSchema` accept, or they drop the channel: one
    /// string `type` per field, nested through `properties` and `items`, no `null`, no type list,
    /// no `$ref`/`anyOf`/`allOf`, and `oneOf` only as a numeric enum (as in `foxglove.Log`).
    /// Numbers and arrays of numbers of the rig's own schemas name their unit in brackets.
    fn check_field(path: &str, field: &serde_json::Value, ours: bool, problems: &mut Vec<String>) {
        for key in ["$ref", "anyOf", "allOf"] {
            if field.get(key).is_some() {
                problems.push(format!("{path}: `{key}`"));
            }
        }
        if let Some(cases) = field.get("oneOf") {
            let numeric = cases.as_array().is_some_and(|cs| {
                cs.iter()
                    .all(|c| c.get("const").is_some_and(|v| v.is_u64()))
            });
            if !numeric {
                problems.push(format!("{path}: `oneOf` that is not a numeric enum"));
            }
            return;
        }
        let description = field["description"].as_str().unwrap_or_default();
        match field.get("type").and_then(|t| t.as_str()) {
            Some("object") => {
                for (k, v) in field["properties"].as_object().into_iter().flatten() {
                    check_field(&format!("{path}.{k}"), v, ours, problems);
                }
            }
            Some("array") => {
                let items = &field["items"];
                if items.get("type").and_then(|t| t.as_str()) == Some("array") {
                    problems.push(format!("{path}: an array of arrays"));
                }
                if ours
                    && (items["type"] == "number" || items["type"] == "integer")
                    && !description.contains('[')
                {
                    problems.push(format!("{path}: no unit in `{description}`"));
                }
                check_field(&format!("{path}[]"), items, false, problems);
            }
            Some("number" | "integer") if ours && !description.contains('[') => {
                problems.push(format!("{path}: no unit in `{description}`"));
            }
            Some("integer") if ours && !exact_in_javascript(path, field) => {
                problems.push(format!(
                    "{path}: an integer that may exceed 2^53 (format {:?})",
                    field.get("format")
                ));
            }
            Some("number" | "integer" | "boolean" | "string") => {}
            other => problems.push(format!("{path}: type {other:?}")),
        }
        if ours && description.is_empty() && !path.ends_with("[]") {
            problems.push(format!("{path}: no description"));
        }
    }

    /// The 64-bit integers of the rig's records, each bounded far below 2^53, beyond which a
    /// JavaScript viewer rounds: ticks and tick counts stay below `scenario::MAX_TICKS`, and
    /// `/rig/timing` holds offsets from the run's first state, not clock readings.
    const BOUNDED_64_BIT: [&str; 10] = [
        " tick",
        " applied_command",
        " missed_commands",
        " late_commands",
        " state_published_ns",
        " period_error_ns",
        " command_published_ns",
        " state_to_command_ns",
        " controller_ns",
        ".tick",
    ];

    /// Whether every value of an integer field is exact as a JavaScript number: 8 to 32 bits
    /// wide, or a maximum at most 2^53, or one of [`BOUNDED_64_BIT`].
    fn exact_in_javascript(path: &str, field: &serde_json::Value) -> bool {
        let narrow = matches!(
            field.get("format").and_then(|f| f.as_str()),
            Some("uint8" | "int8" | "uint16" | "int16" | "uint32" | "int32")
        );
        let bounded = field
            .get("maximum")
            .and_then(|m| m.as_f64())
            .is_some_and(|m| m <= 9_007_199_254_740_992.0);
        narrow || bounded || BOUNDED_64_BIT.iter().any(|f| path.ends_with(f))
    }

    #[test]
    fn every_schema_is_one_a_viewer_accepts_with_units() {
        let mut problems = Vec::new();
        for law in scenario::LawName::ALL {
            let mut s = scenario::Scenario::default();
            s.controller.law = law;
            for c in &CHANNELS {
                let schema: serde_json::Value = serde_json::from_slice(&(c.schema)(&s)).unwrap();
                assert_eq!(schema["type"], "object", "{}", c.name);
                assert_eq!(schema["title"], c.schema_name, "{}", c.name);
                let ours = c.schema_name.starts_with("hilrig.");
                for (k, v) in schema["properties"].as_object().unwrap() {
                    check_field(&format!("{} {}", c.name, k), v, ours, &mut problems);
                }
            }
        }
        problems.dedup();
        assert!(problems.is_empty(), "{problems:#?}");
    }

    /// The checks above find what they are for.
    #[test]
    fn the_schema_check_finds_type_lists_refs_and_missing_units() {
        let mut problems = Vec::new();
        let bad = serde_json::json!({
            "a": {"type": ["integer", "null"], "description": "x [1]"},
            "b": {"$ref": "#/$defs/B"},
            "c": {"type": "number", "description": "no unit"},
            "d": {"type": "integer", "format": "uint64", "description": "since 1970 [ns]"},
        });
        for (k, v) in bad.as_object().unwrap() {
            check_field(k, v, true, &mut problems);
        }
        for field in [
            "a: type None",
            "b: `$ref`",
            "c: no unit",
            "d: an integer that may exceed 2^53",
        ] {
            assert!(
                problems.iter().any(|p| p == field || p.starts_with(field)),
                "{field}: {problems:#?}"
            );
        }
    }

    /// The Foxglove schemas go into recordings compact, as the same JSON as vendored.
    #[test]
    fn foxglove_schemas_are_recorded_as_vendored() {
        for vendored in [LOG_SCHEMA, FRAME_TRANSFORMS_SCHEMA, SCENE_UPDATE_SCHEMA] {
            let recorded = records::compact_json(vendored);
            assert!(recorded.len() * 2 < vendored.len() + 1024);
            let a: serde_json::Value = serde_json::from_slice(vendored).unwrap();
            let b: serde_json::Value = serde_json::from_slice(&recorded).unwrap();
            assert_eq!(a, b);
        }
    }

    /// The 3D channels are a viewer's rate on logical time: every `viewer_every`-th tick.
    #[test]
    fn viewer_channels_take_whole_ticks() {
        let cx = Context::new(&scenario::Scenario::default());
        assert_eq!(cx.viewer_every, 20);
        let taken: Vec<u64> = (0..=100).filter(|&k| cx.takes(Rate::Viewer, k)).collect();
        assert_eq!(taken, [0, 20, 40, 60, 80, 100]);
        assert!((0..=100).all(|k| cx.takes(Rate::Every, k)));
        assert_eq!(cx.log_time(1500), 1_500_000_000);
    }
}
