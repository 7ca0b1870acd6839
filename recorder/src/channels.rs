//! The recording's channels: one table, from which the writer, the reader, the comparison, the
//! validator and the documentation all take their channels.
//!
//! Each channel's messages come from one topic's samples, one message per sample, or from the
//! recorder itself (`/rig/events`). A new channel fed by a new topic is a wire type and a topic
//! in `bus`, its producer, a [`Sample`] variant with its `subscribe` arm below, and its row and
//! record here.

use bus::ports::RigTopic;
use bus::wire::{CommandV3, DiagnosticsV2, PlantStateV2, Sample as _};
use bus::{BusError, RigNode, Topic};
use runtime::{Inbox, Subscribe};
use serde::Serialize;

use crate::records::{
    self, CommandRecord, DiagnosticsJson, EventRecord, NonFinite, StateRecord, TimingRecord,
};

pub const STATE: &str = StateRecord::CHANNEL;
pub const COMMAND: &str = CommandRecord::CHANNEL;
pub const DIAGNOSTICS: &str = DiagnosticsJson::CHANNEL;
pub const TIMING: &str = TimingRecord::CHANNEL;
pub const EVENTS: &str = EventRecord::CHANNEL;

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
    /// One message per sample of this topic.
    Topic(Topic),
    /// Written by the recorder.
    Recorder,
}

/// One channel of a recording.
#[derive(Debug)]
pub struct Channel {
    pub name: &'static str,
    pub schema_name: &'static str,
    pub source: Source,
    pub time_base: TimeBase,
    /// What its messages hold, for the documentation.
    pub description: &'static str,
    /// The channel's JSON schema for a run of `scenario`.
    pub schema: fn(&scenario::Scenario) -> Vec<u8>,
    /// The message of this channel for `sample`, into `out`; `Ok(false)` if the sample feeds
    /// another channel.
    pub encode: fn(&Sample, &Context, &mut Vec<u8>) -> Result<bool, NonFinite>,
}

/// What encoding needs beyond the sample.
#[derive(Debug, Clone, Copy)]
pub struct Context {
    /// Tick period [s], for the logical time `t`.
    pub period: f64,
}

/// Every channel, in the order they are declared in a recording.
pub const CHANNELS: [Channel; 5] = [
    Channel {
        name: StateRecord::CHANNEL,
        schema_name: "hilrig.PlantState",
        source: Source::Topic(Topic::PlantState),
        time_base: TimeBase::Logical,
        description: "`tick` (the cycle counter), `t` [s], the true `q`, `qd`, `qdd`, `force`, `disturbance` as `[axis1, axis2]`, applied command, miss counters, status bits, what the controller saw (`q_measured`, `qd_measured`, `qdd_measured`), the watchdog count, and per axis the CiA 402 `statusword`, `error_code` and `drive_state`",
        schema: |_| records::json_schema::<StateRecord>(),
        encode: |s, cx, out| match s {
            Sample::State(s) => json(&StateRecord::from_wire(s, cx.period)?, out),
            _ => Ok(false),
        },
    },
    Channel {
        name: CommandRecord::CHANNEL,
        schema_name: "hilrig.Command",
        source: Source::Topic(Topic::Command),
        time_base: TimeBase::Logical,
        description: "`tick`, `t`, `force`, the CiA 402 `controlword` per axis",
        schema: |_| records::json_schema::<CommandRecord>(),
        encode: |s, cx, out| match s {
            Sample::Command(c) => json(&CommandRecord::from_wire(c, cx.period)?, out),
            _ => Ok(false),
        },
    },
    Channel {
        name: DiagnosticsJson::CHANNEL,
        schema_name: "hilrig.Diagnostics",
        source: Source::Topic(Topic::Diagnostics),
        time_base: TimeBase::Logical,
        description: "nominal `q`, `qd`, `qdd`, the PD-type `qdd_desired`, `error`, and the fields the run's law declares (below)",
        schema: |s| records::diagnostics_schema(Some(controller::laws::spec(s.controller.law))),
        encode: |s, cx, out| match s {
            Sample::Diagnostics(d) => json(&DiagnosticsJson::new(d, cx.period)?, out),
            _ => Ok(false),
        },
    },
    Channel {
        name: TimingRecord::CHANNEL,
        schema_name: "hilrig.Timing",
        source: Source::Topic(Topic::Command),
        time_base: TimeBase::WallClock,
        description: "the clock's facts of each exchange: publish times, period error, state-to-command latency, controller time",
        schema: |_| records::json_schema::<TimingRecord>(),
        encode: |s, cx, out| match s {
            Sample::Command(c) => json(&TimingRecord::from_wire(c, cx.period), out),
            _ => Ok(false),
        },
    },
    Channel {
        name: EventRecord::CHANNEL,
        schema_name: "hilrig.Event",
        source: Source::Recorder,
        time_base: TimeBase::Logical,
        description: "`start`, `stop`, `deadline-miss`, `late-command`, `gap`, `fault`, `drive` (state changes), `drive-fault` (error code and reason), `peer` (died, froze, joined, left)",
        schema: |_| records::json_schema::<EventRecord>(),
        encode: |_, _, _| Ok(false),
    },
];

fn json<T: Serialize>(record: &T, out: &mut Vec<u8>) -> Result<bool, NonFinite> {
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
        .filter(|c| matches!(c.source, Source::Topic(_)) && c.time_base == TimeBase::Logical)
        .map(|c| c.name)
}

/// The channels as a markdown table, for the README.
pub fn markdown() -> String {
    let mut out =
        String::from("| channel | schema | from | time | what |\n|---|---|---|---|---|\n");
    for c in &CHANNELS {
        let source = match c.source {
            Source::Topic(t) => format!("`rig/<namespace>/{}`", t.suffix()),
            Source::Recorder => "the recorder".to_string(),
        };
        let time = match c.time_base {
            TimeBase::Logical => "logical",
            TimeBase::WallClock => "clock (not compared)",
        };
        out += &format!(
            "| `{}` | `{}` | {source} | {time} | {} |\n",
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

/// One sample of any topic the recorder subscribes to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Sample {
    State(PlantStateV2),
    Command(CommandV3),
    Diagnostics(DiagnosticsV2),
}

impl Sample {
    pub fn topic(&self) -> Topic {
        match self {
            Sample::State(_) => Topic::PlantState,
            Sample::Command(_) => Topic::Command,
            Sample::Diagnostics(_) => Topic::Diagnostics,
        }
    }

    pub fn tick(&self) -> u64 {
        match self {
            Sample::State(s) => s.tick(),
            Sample::Command(c) => c.tick(),
            Sample::Diagnostics(d) => d.tick(),
        }
    }
}

impl Sample {
    /// A sample of `topic` for `tick` with every other field zero (the plant's with no
    /// command applied yet): what tests feed the recorder, one per topic.
    pub fn zero(topic: Topic, tick: u64) -> Sample {
        match topic {
            Topic::PlantState => Sample::State(PlantStateV2 {
                tick,
                ..PlantStateV2::ZERO
            }),
            Topic::Command => Sample::Command(CommandV3::at(tick, [0.0; 2])),
            Topic::Diagnostics => Sample::Diagnostics(DiagnosticsV2 {
                tick,
                ..DiagnosticsV2::ZERO
            }),
        }
    }
}

impl From<PlantStateV2> for Sample {
    fn from(s: PlantStateV2) -> Self {
        Sample::State(s)
    }
}
impl From<CommandV3> for Sample {
    fn from(c: CommandV3) -> Self {
        Sample::Command(c)
    }
}
impl From<DiagnosticsV2> for Sample {
    fn from(d: DiagnosticsV2) -> Self {
        Sample::Diagnostics(d)
    }
}

/// A topic the recorder reads, whatever its wire type.
pub trait SampleSource {
    fn take(&mut self) -> Result<Option<Sample>, BusError>;
    fn publishers(&self) -> usize;
}

/// Any [`Subscribe`] of a wire type `T` the recorder knows is a source.
#[derive(Debug)]
pub struct Typed<T, S> {
    inner: S,
    _samples: core::marker::PhantomData<fn() -> T>,
}

impl<T, S: Subscribe<T>> Typed<T, S> {
    pub fn new(inner: S) -> Self {
        Self {
            inner,
            _samples: core::marker::PhantomData,
        }
    }
}

impl<T: Into<Sample>, S: Subscribe<T>> SampleSource for Typed<T, S> {
    fn take(&mut self) -> Result<Option<Sample>, BusError> {
        Ok(self.inner.take()?.map(Into::into))
    }

    fn publishers(&self) -> usize {
        self.inner.publishers()
    }
}

/// A topic the recorder has opened but not yet subscribed to.
pub trait OpenTopic {
    fn publishers(&self) -> usize;
    /// Subscribes with room for `buffer` samples.
    fn subscribe(self: Box<Self>, buffer: usize) -> Result<Box<dyn SampleSource>, BusError>;
}

impl<T: bus::wire::Sample + Into<Sample>> OpenTopic for RigTopic<T> {
    fn publishers(&self) -> usize {
        RigTopic::publishers(self)
    }

    fn subscribe(self: Box<Self>, buffer: usize) -> Result<Box<dyn SampleSource>, BusError> {
        Ok(Box::new(Typed::new(Inbox::new(
            self.subscriber(buffer)?,
            *self,
        ))))
    }
}

/// Opens `topic` on the bus with its wire type.
pub fn open(node: &RigNode, topic: Topic) -> Result<Box<dyn OpenTopic>, BusError> {
    Ok(match topic {
        Topic::PlantState => Box::new(node.topic::<PlantStateV2>(topic)?),
        Topic::Command => Box::new(node.topic::<CommandV3>(topic)?),
        Topic::Diagnostics => Box::new(node.topic::<DiagnosticsV2>(topic)?),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_topic_feeds_a_channel_and_names_are_unique() {
        for topic in Topic::ALL {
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
    }
}
