//! Rewriting a format-2 recording in format 3 ([`crate::FORMAT_RAW`]): the half of
//! `rig migrate` that writes (the replay crate's `migrate` proves, by comparing and replaying,
//! that nothing changed).
//!
//! The new file keeps the old one's `config.toml` attachment and `rig` metadata as they are,
//! but for `format`. The channels of [`crate::channels::Raw`] samples get their wire samples
//! back from their JSON records: states and commands by `to_wire`, diagnostics by
//! [`DiagnosticsRecord::to_wire`]. Every other channel (`/rig/timing`, the events, the log, `/tf`,
//! the scenes) is copied message for message. Every message keeps its log time, and they are
//! written in log-time order, channel by channel within a log time.
//!
//! The samples' wall-clock fields come back from `/rig/timing`, which holds them as offsets from
//! the publication of the run's first state: a state's `published_ns` and `scheduled_ns`, a
//! command's `state_published_ns`, `state_scheduled_ns`, `state_received_ns` and
//! `published_ns`. What cannot come back: the clock readings themselves (where the run's first
//! state was on the monotonic clock), so the restored readings count from a base chosen to keep
//! every one of them non-negative (0 when no offset is negative); and any clock field of a tick
//! that `/rig/timing` has no record of (a state nobody answered), which stays 0. The clock
//! fields are never compared, and a format-3 reader leaves them out of the records.
//!
//! The old recording is held in memory whole while it is rewritten (as a replay holds it), not
//! streamed: a migration takes memory of the order of the old file's messages, uncompressed.

use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::path::Path;

use bus::wire::{CommandV3, PlantStateV2};
use serde::de::DeserializeOwned;

use crate::channels::{self, CHANNELS, Format, Sample};
use crate::reader::Recording;
use crate::records::{CommandRecord, DiagnosticsRecord, StateRecord, TimingRecord};
use crate::{RecordingError, RecordingWriter};

/// What a migration wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Written {
    /// Channels declared.
    pub channels: usize,
    /// Messages written, over every channel.
    pub messages: u64,
}

/// The clock offsets of each tick, from `/rig/timing`, and the base they are restored from.
struct Clock {
    by_tick: BTreeMap<u64, TimingRecord>,
    base: i64,
}

impl Clock {
    fn of(recording: &Recording) -> Result<Self, RecordingError> {
        let by_tick: BTreeMap<u64, TimingRecord> = recording
            .timing()?
            .into_iter()
            .map(|t| (t.tick, t))
            .collect();
        let lowest = by_tick
            .values()
            .flat_map(|t| {
                [
                    t.state_published_ns,
                    t.state_published_ns - t.period_error_ns,
                    t.command_published_ns,
                    t.command_published_ns - t.controller_ns,
                ]
            })
            .min()
            .unwrap_or(0);
        Ok(Self {
            by_tick,
            base: lowest.min(0).saturating_neg(),
        })
    }

    /// A reading `offset` after the first state's publication.
    fn at(&self, offset: i64) -> u64 {
        u64::try_from(self.base.saturating_add(offset)).unwrap_or(0)
    }

    fn state(&self, s: &mut PlantStateV2) {
        if let Some(t) = self.by_tick.get(&s.tick) {
            s.published_ns = self.at(t.state_published_ns);
            s.scheduled_ns = self.at(t.state_published_ns - t.period_error_ns);
        }
    }

    fn command(&self, c: &mut CommandV3) {
        if let Some(t) = self.by_tick.get(&c.tick) {
            c.state_published_ns = self.at(t.state_published_ns);
            c.state_scheduled_ns = self.at(t.state_published_ns - t.period_error_ns);
            c.published_ns = self.at(t.command_published_ns);
            c.state_received_ns = self.at(t.command_published_ns - t.controller_ns);
        }
    }
}

/// The wire sample of the JSON record `data` of the raw channel `name`, its clock restored.
fn sample_of(name: &str, data: &[u8], clock: &Clock) -> Result<Sample, String> {
    fn parse<T: DeserializeOwned>(data: &[u8]) -> Result<T, String> {
        serde_json::from_slice(data).map_err(|e| e.to_string())
    }
    Ok(match name {
        channels::STATE => {
            let mut s = parse::<StateRecord>(data)?.to_wire();
            clock.state(&mut s);
            Sample::State(s)
        }
        channels::COMMAND => {
            let mut c = parse::<CommandRecord>(data)?.to_wire();
            clock.command(&mut c);
            Sample::Command(c)
        }
        channels::DIAGNOSTICS => Sample::Diagnostics(parse::<DiagnosticsRecord>(data)?.to_wire()?),
        _ => return Err(format!("{name} holds no samples of the bus")),
    })
}

/// Writes `old` (read whole with [`Recording::open`], in format 2) to `out` in format 3;
/// `path` names the output in errors. A channel of `old` that is not in [`CHANNELS`] (one of
/// another build) is an error: the new file could not hold it.
pub fn write<W: Write + Seek>(
    old: &Recording,
    out: W,
    path: &Path,
) -> Result<(W, Written), RecordingError> {
    if let Some(other) = old.declared.keys().find(|c| channels::index(c).is_none()) {
        return Err(RecordingError::UnknownChannel {
            channel: other.clone(),
            known: CHANNELS.map(|c| c.name).join(", "),
        });
    }
    let scenario = old.scenario()?;
    let mut metadata = old.metadata.clone();
    metadata.insert("format".into(), Format::Raw.name().into());
    let mut writer = RecordingWriter::copying(
        out,
        path,
        &scenario,
        old.config.clone(),
        metadata,
        Format::Raw,
    )?;
    let clock = Clock::of(old)?;
    // Every message as (log time, channel, index in its channel): log-time order, channel by
    // channel within a log time, each channel in file order.
    let mut order: Vec<(u64, usize, usize)> = CHANNELS
        .iter()
        .enumerate()
        .flat_map(|(c, channel)| {
            old.messages(channel.name)
                .iter()
                .enumerate()
                .map(move |(i, m)| (m.log_time, c, i))
        })
        .collect();
    order.sort_unstable();
    for &(log_time, c, i) in &order {
        let channel = &CHANNELS[c];
        let data = &old.messages(channel.name)[i].data;
        if channel.raw.is_none() {
            writer.copy(c, log_time, data)?;
            continue;
        }
        let sample =
            sample_of(channel.name, data, &clock).map_err(|detail| RecordingError::BadMessage {
                path: old.path.clone(),
                channel: channel.name.to_string(),
                index: i,
                detail,
            })?;
        writer.copy(c, log_time, sample.bytes())?;
    }
    let out = writer.finish()?;
    Ok((
        out,
        Written {
            channels: CHANNELS.len(),
            messages: order.len() as u64,
        },
    ))
}
