//! A diff recording: what a comparison found, as an MCAP file a Foxglove-compatible viewer opens.
//!
//! For each compared channel `/c` it holds the recorded messages under `/recorded/c`, the
//! replayed (or second recording's) under `/replayed/c`, and `/diff/c`: per pair of messages,
//! `replayed - recorded` of every numeric field (floats as floats, integers as integers), with
//! `tick` and `t` kept as they are so the difference can be plotted on the run's time. Strings
//! and booleans have no difference and are left out of `/diff/c`. `/diff/events` has one
//! event, at the first differing tick, saying what differs there.
//!
//! The file starts [`LEAD`] ticks before the first difference, so that a viewer, which opens a
//! file at its start, opens just before it. Log times are logical (`tick × period`), as in the
//! rig's recordings. The schemas are the channels' own, and for `/diff/c` the same with the
//! non-numeric fields and the numeric bounds taken out: one JSON type per field, as the viewers
//! require.

use std::collections::BTreeMap;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;

use mcap::records::{MessageHeader, Metadata};
use serde_json::{Map, Value};

use crate::RecordingError;
use crate::output::Output;
use crate::records::{EventRecord, json_schema};

/// Ticks of each channel before the first difference that the diff recording keeps.
pub const LEAD: u64 = 100;
/// Channel of the event at the first difference.
pub const EVENTS: &str = "/diff/events";
/// Name of the metadata record: the two sides and the first difference.
pub const METADATA_NAME: &str = "rig-diff";

/// One compared channel: its name, schema and both sides' messages (JSON, in tick order).
#[derive(Debug)]
pub struct DiffChannel<'a> {
    pub name: &'a str,
    pub schema: Vec<u8>,
    pub recorded: Vec<&'a [u8]>,
    pub replayed: Vec<&'a [u8]>,
}

/// Where the two sides first differ.
#[derive(Debug, Clone, PartialEq)]
pub struct FirstDifference {
    pub tick: u64,
    /// What differs there, e.g. `/plant/state force[0]: recorded 1.0 vs replayed 1.5`.
    pub detail: String,
}

/// The field-wise difference `replayed - recorded` of two messages: numbers only, `tick` and
/// `t` as recorded; `None` where nothing numeric is left.
pub fn difference(recorded: &Value, replayed: &Value) -> Option<Value> {
    match (recorded, replayed) {
        (Value::Object(a), Value::Object(b)) => {
            let mut out = Map::new();
            for (key, va) in a {
                let d = if key == "tick" || key == "t" {
                    Some(va.clone())
                } else {
                    b.get(key).and_then(|vb| difference(va, vb))
                };
                if let Some(d) = d {
                    out.insert(key.clone(), d);
                }
            }
            (!out.is_empty()).then_some(Value::Object(out))
        }
        (Value::Array(a), Value::Array(b)) if a.len() == b.len() => {
            let items: Option<Vec<Value>> =
                a.iter().zip(b).map(|(x, y)| difference(x, y)).collect();
            items.map(Value::Array)
        }
        (Value::Number(a), Value::Number(b)) if a.is_f64() || b.is_f64() => {
            let d = b.as_f64()? - a.as_f64()?;
            serde_json::Number::from_f64(d).map(Value::Number)
        }
        (Value::Number(a), Value::Number(b)) => {
            let wide = |n: &serde_json::Number| {
                n.as_i64()
                    .map(i128::from)
                    .or_else(|| n.as_u64().map(i128::from))
            };
            let d = wide(b)? - wide(a)?;
            Some(Value::from(
                d.clamp(i128::from(i64::MIN), i128::from(i64::MAX)) as i64,
            ))
        }
        _ => None,
    }
}

/// The schema of `/diff/c` from the schema of `/c`: the numeric fields (and the objects and
/// arrays holding them), without bounds or formats, described as differences.
pub fn difference_schema(schema: &Value) -> Option<Value> {
    fn field(s: &Value, top: bool) -> Option<Value> {
        let mut out = Map::new();
        let kind = s.get("type").and_then(Value::as_str)?;
        match kind {
            "object" => {
                let mut properties = Map::new();
                for (k, v) in s.get("properties")?.as_object()? {
                    let kept = if top && (k == "tick" || k == "t") {
                        Some(v.clone())
                    } else {
                        field(v, false)
                    };
                    if let Some(kept) = kept {
                        properties.insert(k.clone(), kept);
                    }
                }
                if properties.is_empty() {
                    return None;
                }
                out.insert("properties".into(), Value::Object(properties));
            }
            "array" => {
                out.insert("items".into(), field(s.get("items")?, false)?);
            }
            "number" | "integer" => {}
            _ => return None,
        }
        out.insert("type".into(), Value::from(kind));
        if let Some(d) = s.get("description").and_then(Value::as_str) {
            out.insert(
                "description".into(),
                Value::from(format!("replayed - recorded: {d}")),
            );
        }
        Some(Value::Object(out))
    }
    let mut out = field(schema, true)?;
    if let Some(obj) = out.as_object_mut() {
        for key in ["$schema", "title"] {
            if let Some(v) = schema.get(key) {
                let v = match (key, v.as_str()) {
                    ("title", Some(t)) => Value::from(format!("{t}.Difference")),
                    _ => v.clone(),
                };
                obj.insert(key.into(), v);
            }
        }
    }
    Some(out)
}

/// The message's `tick`, if it has one.
fn tick_of(v: &Value) -> Option<u64> {
    v.get("tick").and_then(Value::as_u64)
}

/// Writes the diff recording of `channels` to `path` (replacing a file there only if
/// `replace`); `period` makes log times of ticks. Returns the messages written.
pub fn write(
    path: &Path,
    replace: bool,
    scenario: &scenario::Scenario,
    sides: (&str, &str),
    channels: &[DiffChannel<'_>],
    first: Option<&FirstDifference>,
) -> Result<u64, RecordingError> {
    let (mut output, file) = Output::create(path, replace)?;
    let result = write_to(
        BufWriter::new(file),
        output.on_disk(),
        scenario,
        sides,
        channels,
        first,
    );
    match result {
        Ok(n) => {
            output.start().map_err(|cause| RecordingError::Replace {
                path: path.to_path_buf(),
                cause,
            })?;
            Ok(n)
        }
        Err(e) => {
            output.abandon();
            Err(e)
        }
    }
}

/// The diff's `rig` metadata record: which two recordings, and where they first differ.
fn diff_metadata(sides: (&str, &str), first: Option<&FirstDifference>) -> Metadata {
    let mut metadata = BTreeMap::from([
        ("recorded".to_string(), sides.0.to_string()),
        ("replayed".to_string(), sides.1.to_string()),
        ("version".to_string(), bus::RIG_VERSION.to_string()),
    ]);
    if let Some(f) = first {
        metadata.insert("first_tick".into(), f.tick.to_string());
        metadata.insert("first_difference".into(), f.detail.clone());
    }
    Metadata {
        name: METADATA_NAME.to_string(),
        metadata,
    }
}

/// The three channels of one compared channel in the diff.
struct Ids {
    recorded: u16,
    replayed: u16,
    diff: u16,
}

/// Declares `/recorded`, `/replayed` and `/diff` of every channel, and the events channel.
fn declare_channels<W: Write + Seek>(
    writer: &mut mcap::Writer<W>,
    path: &Path,
    channels: &[DiffChannel<'_>],
) -> Result<(Vec<Ids>, u16), RecordingError> {
    let mcap_err = |cause| RecordingError::of(path, 0, cause);
    let json_err = |channel: &str, e: serde_json::Error| RecordingError::Json {
        path: path.to_path_buf(),
        channel: channel.to_string(),
        index: 0,
        detail: e.to_string(),
    };
    let mut ids = Vec::with_capacity(channels.len());
    for c in channels {
        let schema: Value = serde_json::from_slice(&c.schema).map_err(|e| json_err(c.name, e))?;
        let name = schema
            .get("title")
            .and_then(Value::as_str)
            .unwrap_or("hilrig.Message")
            .to_string();
        let plain = writer
            .add_schema(&name, "jsonschema", &c.schema)
            .map_err(mcap_err)?;
        let diff_schema = difference_schema(&schema).unwrap_or(Value::Object(Map::new()));
        let diff = writer
            .add_schema(
                &format!("{name}.Difference"),
                "jsonschema",
                &serde_json::to_vec(&diff_schema).map_err(|e| json_err(c.name, e))?,
            )
            .map_err(mcap_err)?;
        let none = BTreeMap::new();
        ids.push(Ids {
            recorded: writer
                .add_channel(plain, &format!("/recorded{}", c.name), "json", &none)
                .map_err(mcap_err)?,
            replayed: writer
                .add_channel(plain, &format!("/replayed{}", c.name), "json", &none)
                .map_err(mcap_err)?,
            diff: writer
                .add_channel(diff, &format!("/diff{}", c.name), "json", &none)
                .map_err(mcap_err)?,
        });
    }
    let events_schema = writer
        .add_schema("hilrig.Event", "jsonschema", &json_schema::<EventRecord>())
        .map_err(mcap_err)?;
    let events = writer
        .add_channel(events_schema, EVENTS, "json", &BTreeMap::new())
        .map_err(mcap_err)?;
    Ok((ids, events))
}

fn write_to<W: Write + Seek>(
    out: W,
    path: &Path,
    scenario: &scenario::Scenario,
    sides: (&str, &str),
    channels: &[DiffChannel<'_>],
    first: Option<&FirstDifference>,
) -> Result<u64, RecordingError> {
    let mcap_err = |cause| RecordingError::of(path, 0, cause);
    let json_err = |channel: &str, index: usize, e: serde_json::Error| RecordingError::Json {
        path: path.to_path_buf(),
        channel: channel.to_string(),
        index,
        detail: e.to_string(),
    };
    // Attachment and metadata before the channels: after them they would close a chunk that
    // holds no message, which older viewers refuse.
    let mut writer = crate::writer::start(out, scenario).map_err(mcap_err)?;
    writer
        .write_metadata(&diff_metadata(sides, first))
        .map_err(mcap_err)?;
    let from = first.map_or(0, |f| f.tick.saturating_sub(LEAD));
    let log_time = |tick: u64| (tick as f64 * scenario.period * 1e9).round() as u64;
    let mut written = 0u64;
    let mut sequence = BTreeMap::<u16, u32>::new();
    let mut put = |writer: &mut mcap::Writer<W>, id: u16, tick: u64, data: &[u8]| {
        let seq = sequence.entry(id).or_default();
        let header = MessageHeader {
            channel_id: id,
            sequence: *seq,
            log_time: log_time(tick),
            publish_time: log_time(tick),
        };
        *seq += 1;
        written += 1;
        writer.write_to_known_channel(&header, data)
    };
    // Declare every channel first, then write tick by tick so that chunks hold a span of time.
    let (ids, events) = declare_channels(&mut writer, path, channels)?;
    let longest = channels
        .iter()
        .map(|c| c.recorded.len().max(c.replayed.len()))
        .max()
        .unwrap_or(0);
    let mut event_written = first.is_none();
    for i in 0..longest {
        for (c, id) in channels.iter().zip(&ids) {
            let parse = |side: &[&[u8]]| -> Result<Option<Value>, RecordingError> {
                side.get(i)
                    .map(|m| serde_json::from_slice::<Value>(m).map_err(|e| json_err(c.name, i, e)))
                    .transpose()
            };
            let (a, b) = (parse(&c.recorded)?, parse(&c.replayed)?);
            let Some(tick) = a
                .as_ref()
                .and_then(tick_of)
                .or(b.as_ref().and_then(tick_of))
            else {
                continue;
            };
            if tick < from {
                continue;
            }
            if !event_written && tick >= first.map_or(0, |f| f.tick) {
                let f = first.expect("an event is due only with a first difference");
                let event = EventRecord {
                    tick: f.tick,
                    t: f.tick as f64 * scenario.period,
                    kind: "first-difference".into(),
                    detail: f.detail.clone(),
                };
                let data = serde_json::to_vec(&event).map_err(|e| json_err(EVENTS, 0, e))?;
                put(&mut writer, events, f.tick, &data).map_err(mcap_err)?;
                event_written = true;
            }
            if let Some(m) = c.recorded.get(i) {
                put(&mut writer, id.recorded, tick, m).map_err(mcap_err)?;
            }
            if let Some(m) = c.replayed.get(i) {
                put(&mut writer, id.replayed, tick, m).map_err(mcap_err)?;
            }
            if let (Some(a), Some(b)) = (&a, &b)
                && let Some(d) = difference(a, b)
            {
                let data = serde_json::to_vec(&d).map_err(|e| json_err(c.name, i, e))?;
                put(&mut writer, id.diff, tick, &data).map_err(mcap_err)?;
            }
        }
    }
    writer.finish().map_err(mcap_err)?;
    let mut out = writer.into_inner();
    out.flush().map_err(|e| mcap_err(mcap::McapError::Io(e)))?;
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn differences_are_field_wise_and_numeric_only() {
        let a = json!({"tick": 7, "t": 0.007, "q": [1.0, 2.0], "status": 1, "drive_state": ["fault", "fault"], "on": true});
        let b = json!({"tick": 7, "t": 0.007, "q": [1.5, 2.0], "status": 17, "drive_state": ["fault", "x"], "on": false});
        assert_eq!(
            difference(&a, &b).unwrap(),
            json!({"tick": 7, "t": 0.007, "q": [0.5, 0.0], "status": 16})
        );
    }

    #[test]
    fn the_difference_schema_keeps_numeric_fields_without_bounds() {
        let s = json!({
            "$schema": "x", "title": "hilrig.PlantState", "type": "object",
            "required": ["tick"],
            "properties": {
                "tick": {"type": "integer", "minimum": 0, "description": "Tick [ticks]."},
                "q": {"type": "array", "items": {"type": "number"}, "description": "q [rad]."},
                "applied_command": {"type": "integer", "minimum": -1, "format": "int64", "description": "c [ticks]."},
                "drive_state": {"type": "array", "items": {"type": "string"}}
            }
        });
        let d = difference_schema(&s).unwrap();
        assert_eq!(d["title"], "hilrig.PlantState.Difference");
        assert_eq!(d["properties"]["tick"], s["properties"]["tick"]);
        assert_eq!(
            d["properties"]["applied_command"],
            json!({"type": "integer", "description": "replayed - recorded: c [ticks]."})
        );
        assert!(d["properties"].get("drive_state").is_none());
        assert!(d.get("required").is_none());
    }
}
