//! Comparing two streams of recorded JSON messages, field by field.
//!
//! This is the one place where "identical" is decided, for `rig replay` (recorded against
//! replayed) and `rig compare` (one recording against another). Messages are paired by their
//! position in the stream. Byte-equal messages are identical without parsing: the writer emits
//! every `f64` in its shortest round-trip form, so equal values give equal bytes. Otherwise both
//! are parsed (with `float_roundtrip`, so every float is the recorded one, and `preserve_order`,
//! so "the first field that differs" is the first in the record) and walked together.
//!
//! Floats are compared bit for bit by default (`-0.0` differs from `0.0`). With a relative
//! tolerance a float pair is accepted when `|a - b| <= tol * max(|a|, |b|)`: relative because
//! the recorded quantities span ten orders of magnitude (errors of 1e-5 rad, forces of 1e3 N),
//! so no single absolute bound fits them all. Integers (ticks, counters, status bits),
//! strings, booleans and the shape of a message (keys, array lengths) must always match exactly.

use std::fmt::Write as _;

use serde_json::Value;

use std::path::{Path, PathBuf};

use crate::channels::{Sample, Source};
use crate::reader::ChannelMessages;

mod raw;
use crate::{Recording, RecordingError, channels};
pub use raw::{compare_raw, compare_raw_per_field, records_of_raw};

/// How close two floats must be to count as the same.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    relative: f64,
}

impl Tolerance {
    /// Bit-identical floats.
    pub const EXACT: Tolerance = Tolerance { relative: 0.0 };

    /// Accept relative deviations up to `relative` (0 = bit-identical).
    pub fn relative(relative: f64) -> Result<Self, RecordingError> {
        if !relative.is_finite() || !(0.0..=1.0).contains(&relative) {
            return Err(RecordingError::BadTolerance { given: relative });
        }
        Ok(Self { relative })
    }

    pub fn value(&self) -> f64 {
        self.relative
    }

    pub fn is_exact(&self) -> bool {
        self.relative == 0.0
    }

    fn accepts(&self, a: f64, b: f64) -> bool {
        if self.is_exact() {
            return a.to_bits() == b.to_bits();
        }
        (a - b).abs() <= self.relative * a.abs().max(b.abs())
    }
}

/// Where and how two messages first differ beyond the tolerance.
#[derive(Debug, Clone, PartialEq)]
pub struct Divergence {
    /// Position of the message in both streams.
    pub index: usize,
    /// The message's `tick` (from side A, else side B), if it has one.
    pub tick: Option<u64>,
    /// Path of the field, e.g. `force[0]` or `parameter_estimate[3]`; empty for the message.
    pub field: String,
    /// The value on each side, as JSON (or `<missing>`).
    pub a: String,
    pub b: String,
}

/// The largest deviation of one kind seen between two float fields.
#[derive(Debug, Clone, PartialEq)]
pub struct Deviation {
    pub value: f64,
    pub tick: Option<u64>,
    pub field: String,
}

/// The comparison of one channel.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelComparison {
    pub channel: String,
    /// Messages on each side.
    pub len_a: usize,
    pub len_b: usize,
    /// Messages (of the common prefix) that are not byte-identical.
    pub differing: usize,
    /// Messages that differ beyond the tolerance.
    pub beyond_tolerance: usize,
    /// The first message that differs beyond the tolerance.
    pub first: Option<Divergence>,
    /// Largest `|a - b|` and largest `|a - b| / max(|a|, |b|)` over all float fields.
    pub largest_absolute: Option<Deviation>,
    pub largest_relative: Option<Deviation>,
    pub tolerance: Tolerance,
}

impl ChannelComparison {
    /// `len_a` and `len_b` messages on `channel`, none of them differing (yet).
    pub(crate) fn identical(
        channel: &str,
        len_a: usize,
        len_b: usize,
        tolerance: Tolerance,
    ) -> ChannelComparison {
        ChannelComparison {
            channel: channel.to_string(),
            len_a,
            len_b,
            differing: 0,
            beyond_tolerance: 0,
            first: None,
            largest_absolute: None,
            largest_relative: None,
            tolerance,
        }
    }

    /// Same number of messages, each byte for byte the same.
    pub fn is_identical(&self) -> bool {
        self.len_a == self.len_b && self.differing == 0
    }

    /// Identical, or every difference within the tolerance.
    pub fn passes(&self) -> bool {
        self.len_a == self.len_b && self.beyond_tolerance == 0
    }

    /// The one line `rig replay` and `rig compare` print; `a` and `b` name the two sides.
    pub fn summary(&self, a: &str, b: &str) -> String {
        let mut line = format!("{}: ", self.channel);
        if self.is_identical() {
            let _ = write!(line, "identical ({} messages)", self.len_a);
            return line;
        }
        if self.passes() {
            let _ = write!(
                line,
                "within tolerance {:e} ({} messages, {} not bit-identical)",
                self.tolerance.value(),
                self.len_a,
                self.differing
            );
        } else {
            line.push_str("DIFFERS");
            if let Some(d) = &self.first {
                let at = d
                    .tick
                    .map_or(format!("message {}", d.index), |t| format!("tick {t}"));
                let field = if d.field.is_empty() {
                    "the message".to_string()
                } else {
                    format!("`{}`", d.field)
                };
                let _ = write!(line, " from {at}, {field}: {a} {} vs {b} {}", d.a, d.b);
                let _ = write!(
                    line,
                    "; {} of {} messages differ",
                    self.beyond_tolerance,
                    self.len_a.min(self.len_b)
                );
                if !self.tolerance.is_exact() {
                    let _ = write!(line, " beyond tolerance {:e}", self.tolerance.value());
                }
            }
            if self.len_a != self.len_b {
                let sep = if self.first.is_some() { ";" } else { "" };
                let _ = write!(
                    line,
                    "{sep} {a} has {} messages, {b} has {}",
                    self.len_a, self.len_b
                );
            }
        }
        for (name, d) in [
            ("abs", &self.largest_absolute),
            ("rel", &self.largest_relative),
        ] {
            if let Some(d) = d {
                let at = d.tick.map_or(String::new(), |t| format!("tick {t} "));
                let _ = write!(
                    line,
                    "; largest {name} deviation {:.3e} ({at}`{}`)",
                    d.value, d.field
                );
            }
        }
        line
    }
}

/// Compares two message streams of `channel`; `sides` name them in errors.
pub fn compare_messages(
    channel: &str,
    sides: (&str, &str),
    a: impl IntoIterator<Item = impl AsRef<[u8]>>,
    b: impl IntoIterator<Item = impl AsRef<[u8]>>,
    tolerance: Tolerance,
) -> Result<ChannelComparison, RecordingError> {
    compare_messages_per_field(channel, sides, a, b, tolerance, &[])
}

/// [`compare_messages`] with tolerances of their own for some fields: `fields` pairs a field
/// (`qdd`, `force[1]`, `law.theta`) with the tolerance of it and of everything inside it; the
/// longest that matches a float's path wins, `tolerance` holds for the others.
pub fn compare_messages_per_field(
    channel: &str,
    sides: (&str, &str),
    a: impl IntoIterator<Item = impl AsRef<[u8]>>,
    b: impl IntoIterator<Item = impl AsRef<[u8]>>,
    tolerance: Tolerance,
    fields: &[(String, Tolerance)],
) -> Result<ChannelComparison, RecordingError> {
    compare_timed(
        channel,
        sides,
        a.into_iter().map(|m| (None, m)),
        b.into_iter().map(|m| (None, m)),
        tolerance,
        fields,
    )
}

/// Compares `ours` with `recorded`, messages of `recording`'s channel `name`, both in the
/// recording's format (a replay makes what it reads): byte for byte outside the clock's fields
/// where the recording holds the channel's samples raw ([`compare_raw_per_field`]), as JSON
/// records otherwise ([`compare_messages_per_field`]). `fields` as the latter takes them.
#[allow(clippy::too_many_arguments)]
pub fn compare_as_recorded(
    recording: &Recording,
    name: &str,
    sides: (&str, &str),
    recorded: &[&[u8]],
    ours: &[&[u8]],
    tolerance: Tolerance,
    fields: &[(String, Tolerance)],
    cx: &channels::Context,
) -> Result<ChannelComparison, RecordingError> {
    match channels::channel(name) {
        Some(c) if recording.raw.contains(name) => {
            compare_raw_per_field(c, sides, recorded, ours, tolerance, fields, cx)
        }
        _ => compare_messages_per_field(name, sides, recorded, ours, tolerance, fields),
    }
}

/// The field a differing MCAP log time is reported as.
pub const LOG_TIME: &str = "log_time";

/// Compares two streams of `(log time, message)` of `channel`: with a log time on both sides
/// (two recordings), the times must be equal too, exactly (they are integers of ns); a message
/// at another time differs at [`LOG_TIME`], before any field of it. `fields` as in
/// [`compare_messages_per_field`].
pub fn compare_timed(
    channel: &str,
    sides: (&str, &str),
    a: impl IntoIterator<Item = (Option<u64>, impl AsRef<[u8]>)>,
    b: impl IntoIterator<Item = (Option<u64>, impl AsRef<[u8]>)>,
    tolerance: Tolerance,
    fields: &[(String, Tolerance)],
) -> Result<ChannelComparison, RecordingError> {
    let mut out = ChannelComparison::identical(channel, 0, 0, tolerance);
    let (mut a, mut b) = (a.into_iter(), b.into_iter());
    let parse = |side: &str, index: usize, bytes: &[u8]| {
        serde_json::from_slice::<Value>(bytes).map_err(|e| RecordingError::InvalidJson {
            side: side.to_string(),
            channel: channel.to_string(),
            index,
            detail: e.to_string(),
        })
    };
    loop {
        let (x, y) = match (a.next(), b.next()) {
            (Some(x), Some(y)) => (x, y),
            (Some(_), None) => {
                out.len_a += 1 + a.count();
                break;
            }
            (None, Some(_)) => {
                out.len_b += 1 + b.count();
                break;
            }
            (None, None) => break,
        };
        let ((time_x, x), (time_y, y)) = (x, y);
        let (x, y) = (x.as_ref(), y.as_ref());
        let index = out.len_a;
        out.len_a += 1;
        out.len_b += 1;
        if x == y && time_x == time_y {
            continue;
        }
        out.differing += 1;
        let (vx, vy) = (parse(sides.0, index, x)?, parse(sides.1, index, y)?);
        let tick = tick_of(&vx).or_else(|| tick_of(&vy));
        let mut walk = Walk {
            tolerance,
            fields,
            tick,
            path: String::new(),
            first: None,
            out: &mut out,
        };
        if let (Some(tx), Some(ty)) = (time_x, time_y)
            && tx != ty
        {
            walk.path.push_str(LOG_TIME);
            walk.mismatch(tx.to_string(), ty.to_string());
            walk.path.clear();
        }
        walk.value(&vx, &vy);
        if let Some((field, va, vb)) = walk.first {
            out.beyond_tolerance += 1;
            if out.first.is_none() {
                out.first = Some(Divergence {
                    index,
                    tick,
                    field,
                    a: va,
                    b: vb,
                });
            }
        }
    }
    Ok(out)
}

/// The message's `tick`, if it has one.
fn tick_of(v: &Value) -> Option<u64> {
    v.get("tick").and_then(Value::as_u64)
}

/// A float, and not an integer: JSON keeps the difference (`1.0` against `1`).
fn float_of(v: &Value) -> Option<f64> {
    match v {
        Value::Number(n) if n.is_f64() => n.as_f64(),
        _ => None,
    }
}

/// Walks two JSON values together, recording deviations and the first unacceptable one.
struct Walk<'o> {
    tolerance: Tolerance,
    fields: &'o [(String, Tolerance)],
    tick: Option<u64>,
    path: String,
    first: Option<(String, String, String)>,
    out: &'o mut ChannelComparison,
}

const MISSING: &str = "<missing>";

impl Walk<'_> {
    fn mismatch(&mut self, a: String, b: String) {
        if self.first.is_none() {
            self.first = Some((self.path.clone(), a, b));
        }
    }

    /// The tolerance of the field at `path`: the longest of `fields` that is it or holds it.
    fn tolerance_here(&self) -> Tolerance {
        let holds = |f: &str| {
            self.path.strip_prefix(f).is_some_and(|rest| {
                rest.is_empty() || rest.starts_with('.') || rest.starts_with('[')
            })
        };
        self.fields
            .iter()
            .filter(|(f, _)| holds(f))
            .max_by_key(|(f, _)| f.len())
            .map_or(self.tolerance, |(_, t)| *t)
    }

    fn enter(&mut self, key: &str) -> usize {
        let len = self.path.len();
        if !self.path.is_empty() {
            self.path.push('.');
        }
        self.path.push_str(key);
        len
    }

    fn value(&mut self, a: &Value, b: &Value) {
        if let (Some(fa), Some(fb)) = (float_of(a), float_of(b)) {
            if fa.to_bits() == fb.to_bits() {
                return;
            }
            self.deviation(fa, fb);
            if !self.tolerance_here().accepts(fa, fb) {
                self.mismatch(format!("{fa:?}"), format!("{fb:?}"));
            }
            return;
        }
        match (a, b) {
            (Value::Object(x), Value::Object(y)) => {
                for (key, va) in x {
                    let len = self.enter(key);
                    match y.get(key) {
                        Some(vb) => self.value(va, vb),
                        None => self.mismatch(va.to_string(), MISSING.into()),
                    }
                    self.path.truncate(len);
                }
                for (key, vb) in y {
                    if !x.contains_key(key) {
                        let len = self.enter(key);
                        self.mismatch(MISSING.into(), vb.to_string());
                        self.path.truncate(len);
                    }
                }
            }
            (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
                for (i, (va, vb)) in x.iter().zip(y).enumerate() {
                    let len = self.path.len();
                    let _ = write!(self.path, "[{i}]");
                    self.value(va, vb);
                    self.path.truncate(len);
                }
            }
            (x, y) if x == y && float_of(x).is_none() && float_of(y).is_none() => {}
            (x, y) => self.mismatch(x.to_string(), y.to_string()),
        }
    }

    fn deviation(&mut self, a: f64, b: f64) {
        let abs = (a - b).abs();
        let scale = a.abs().max(b.abs());
        let rel = if scale > 0.0 { abs / scale } else { 0.0 };
        for (value, slot) in [
            (abs, &mut self.out.largest_absolute),
            (rel, &mut self.out.largest_relative),
        ] {
            if slot.as_ref().is_none_or(|d| value > d.value) {
                *slot = Some(Deviation {
                    value,
                    tick: self.tick,
                    field: self.path.clone(),
                });
            }
        }
    }
}

/// Channels compared by default: every channel both recordings declare, but the wall clock's.
///
/// A channel is declared (with its schema) when a recording starts, whether or not messages
/// follow, so a channel one recording lacks entirely was added (or removed) between the two
/// builds that made them: it cannot be compared and is listed by [`undeclared_channels`]
/// instead. A declared channel with fewer messages is a difference.
pub fn default_channels(a: &Recording, b: &Recording) -> Vec<String> {
    a.declared
        .keys()
        .filter(|c| b.declared.contains_key(*c))
        .filter(|c| !channels::wall_clock().any(|w| w == *c))
        .cloned()
        .collect()
}

/// Channels only one recording declares, as `(channel, the side that has it, its messages)`.
pub fn undeclared_channels<'r>(a: &'r Recording, b: &'r Recording) -> Vec<(&'r str, char, u64)> {
    let only = |x: &'r Recording, y: &Recording, side: char| {
        x.declared
            .iter()
            .filter(|(c, _)| !y.declared.contains_key(*c))
            .map(move |(c, n)| (c.as_str(), side, *n))
            .collect::<Vec<_>>()
    };
    let mut out = only(a, b, 'A');
    out.extend(only(b, a, 'B'));
    out
}

/// The tick of a recorded message.
fn tick_in(data: &[u8]) -> Result<u64, serde_json::Error> {
    // The recorder writes `tick` first: read its digits without scanning the rest.
    if let Some(rest) = data.strip_prefix(b"{\"tick\":") {
        let digits = rest.iter().take_while(|b| b.is_ascii_digit()).count();
        if (1..=19).contains(&digits)
            && matches!(rest.get(digits), Some(b',' | b'}'))
            && (digits == 1 || rest[0] != b'0')
            && let Ok(tick) = std::str::from_utf8(&rest[..digits]).unwrap_or("x").parse()
        {
            return Ok(tick);
        }
    }
    #[derive(serde::Deserialize)]
    struct Tick {
        tick: u64,
    }
    serde_json::from_slice::<Tick>(data).map(|t| t.tick)
}

/// Checks that the tick-carrying channels among `names` have no gaps, in the kept messages.
pub fn check_ticks(rec: &Recording, names: &[String]) -> Result<(), RecordingError> {
    for name in names {
        if !channels::cyclic().any(|c| c == name) {
            continue;
        }
        // A raw sample's tick is its wire type's `tick` field.
        let topic = match channels::channel(name).map(|c| c.source) {
            Some(Source::Topic(t)) if rec.raw.contains(name) => Some(t),
            _ => None,
        };
        let ticks = rec
            .messages(name)
            .iter()
            .enumerate()
            .map(|(index, m)| {
                let bad = |detail| rec.bad_message(name, index, detail);
                match topic {
                    Some(t) => Sample::from_bytes(t, &m.data)
                        .map(|s| s.tick())
                        .ok_or_else(|| bad(format!("{} bytes are not one sample", m.data.len()))),
                    None => tick_in(&m.data).map_err(|e| bad(e.to_string())),
                }
            })
            .collect::<Result<Vec<u64>, RecordingError>>()?;
        rec.check_contiguous(name, ticks)?;
    }
    Ok(())
}

/// One channel's message bytes, streamed from its file; the first problem (a damaged file, a
/// gap in the ticks of a cyclic channel) ends the stream and is kept for [`Checked::finish`].
struct Checked {
    messages: ChannelMessages,
    path: PathBuf,
    channel: String,
    cyclic: bool,
    next_tick: u64,
    index: usize,
    error: Option<RecordingError>,
}

impl Checked {
    fn open(path: &Path, channel: &str) -> Result<Self, RecordingError> {
        Ok(Self {
            messages: ChannelMessages::open(path, channel)?,
            path: path.to_path_buf(),
            channel: channel.to_string(),
            cyclic: channels::cyclic().any(|c| c == channel),
            next_tick: 0,
            index: 0,
            error: None,
        })
    }

    /// Reads what is left (so that the file's end-of-file checks run) and returns the first
    /// problem met.
    fn finish(mut self) -> Result<(), RecordingError> {
        while self.next().is_some() {}
        self.error.map_or(Ok(()), Err)
    }
}

impl Iterator for Checked {
    /// A message's log time and bytes.
    type Item = (Option<u64>, Vec<u8>);

    fn next(&mut self) -> Option<Self::Item> {
        if self.error.is_some() {
            return None;
        }
        let m = match self.messages.next()? {
            Ok(m) => m,
            Err(e) => {
                self.error = Some(e);
                return None;
            }
        };
        if self.cyclic {
            let fail = match tick_in(&m.data) {
                Err(e) => Some(RecordingError::BadMessage {
                    path: self.path.clone(),
                    channel: self.channel.clone(),
                    index: self.index,
                    detail: e.to_string(),
                }),
                Ok(tick) if tick != self.next_tick => Some(RecordingError::Gap {
                    path: self.path.clone(),
                    channel: self.channel.clone(),
                    after: self.next_tick.saturating_sub(1),
                    next: tick,
                }),
                Ok(tick) => {
                    self.next_tick = tick + 1;
                    None
                }
            };
            if let Some(e) = fail {
                self.error = Some(e);
                return None;
            }
        }
        self.index += 1;
        Some((Some(m.log_time), m.data))
    }
}

/// Compares `names` (each declared by at least one of the two) between two recordings, each
/// message's bytes and its MCAP log time ([`compare_timed`]). Each
/// channel is streamed from both files at once, so memory holds a chunk of each whatever the
/// recordings' size; `a` and `b` need not keep any messages ([`Recording::open_only`] with
/// `&[]`). A damaged file or a gap in a cyclic channel is an error, never a difference.
pub fn compare_recordings(
    a: &Recording,
    b: &Recording,
    names: &[String],
    tolerance: Tolerance,
) -> Result<Vec<ChannelComparison>, RecordingError> {
    for name in names {
        if !a.declared.contains_key(name) && !b.declared.contains_key(name) {
            let mut all: Vec<String> = a
                .declared
                .keys()
                .chain(b.declared.keys())
                .cloned()
                .collect();
            all.sort();
            all.dedup();
            return Err(RecordingError::UnknownChannel {
                channel: name.clone(),
                known: all.join(", "),
            });
        }
    }
    let (sa, sb) = (a.path.display().to_string(), b.path.display().to_string());
    let mut results = Vec::with_capacity(names.len());
    for name in names {
        let (mut ma, mut mb) = (Checked::open(&a.path, name)?, Checked::open(&b.path, name)?);
        let result = compare_timed(name, (&sa, &sb), &mut ma, &mut mb, tolerance, &[]);
        ma.finish()?;
        mb.finish()?;
        results.push(result?);
    }
    Ok(results)
}

/// The first difference between two recordings' scenarios, if any (as `field: a vs b`).
/// Informational: two scenarios may differ in name or mode and still produce the same messages.
pub fn scenario_difference(a: &Recording, b: &Recording) -> Result<Option<String>, RecordingError> {
    if a.config == b.config {
        return Ok(None);
    }
    let (sa, sb) = (a.scenario()?, b.scenario()?);
    if sa == sb {
        // The same scenario written by another version (a key added with its default).
        return Ok(None);
    }
    let to_json = |s: &scenario::Scenario| serde_json::to_vec(s).unwrap_or_default();
    let (ja, jb) = (to_json(&sa), to_json(&sb));
    let c = compare_messages(
        "scenario",
        ("a", "b"),
        [ja.as_slice()],
        [jb.as_slice()],
        Tolerance::EXACT,
    )?;
    Ok(Some(match c.first {
        Some(d) => format!("`{}`: {} vs {}", d.field, d.a, d.b),
        None => "a value JSON does not show".to_string(),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn cmp(a: &[&str], b: &[&str], tol: f64) -> ChannelComparison {
        compare_messages(
            "/x",
            ("A", "B"),
            a.iter().map(|s| s.as_bytes()),
            b.iter().map(|s| s.as_bytes()),
            Tolerance::relative(tol).unwrap(),
        )
        .unwrap()
    }

    #[test]
    fn identical_streams() {
        let m = [
            r#"{"tick":0,"force":[1.0,2.0]}"#,
            r#"{"tick":1,"force":[1.5,2.0]}"#,
        ];
        let c = cmp(&m, &m, 0.0);
        assert!(c.is_identical() && c.passes());
        assert_eq!(c.summary("A", "B"), "/x: identical (2 messages)");
    }

    #[test]
    fn first_divergence_names_tick_field_and_values() {
        let a = [
            r#"{"tick":0,"force":[1.0,2.0]}"#,
            r#"{"tick":1,"force":[1.5,2.0]}"#,
            r#"{"tick":2,"force":[1.0,-4.0]}"#,
        ];
        let b = [
            r#"{"tick":0,"force":[1.0,2.0]}"#,
            r#"{"tick":1,"force":[1.5,2.5]}"#,
            r#"{"tick":2,"force":[1.0,4.0]}"#,
        ];
        let c = cmp(&a, &b, 0.0);
        assert!(!c.passes());
        let d = c.first.clone().unwrap();
        assert_eq!(
            (
                d.index,
                d.tick,
                d.field.as_str(),
                d.a.as_str(),
                d.b.as_str()
            ),
            (1, Some(1), "force[1]", "2.0", "2.5")
        );
        assert_eq!(c.beyond_tolerance, 2);
        let abs = c.largest_absolute.clone().unwrap();
        assert_eq!(
            (abs.value, abs.tick, abs.field.as_str()),
            (8.0, Some(2), "force[1]")
        );
        let rel = c.largest_relative.clone().unwrap();
        assert_eq!((rel.value, rel.tick), (2.0, Some(2)));
        let line = c.summary("recorded", "replayed");
        assert!(line.starts_with("/x: DIFFERS from tick 1, `force[1]`: recorded 2.0 vs replayed 2.5; 2 of 3 messages differ"), "{line}");
        assert!(
            line.contains("largest abs deviation 8.000e0 (tick 2 `force[1]`)"),
            "{line}"
        );
    }

    #[test]
    fn tolerance_accepts_small_relative_deviations_only_for_floats() {
        let a = [r#"{"tick":0,"x":[1000.0]}"#];
        let b = [r#"{"tick":0,"x":[1000.000001]}"#];
        assert!(!cmp(&a, &b, 0.0).passes());
        let c = cmp(&a, &b, 1e-6);
        assert!(c.passes() && !c.is_identical());
        assert!(
            c.summary("A", "B").contains("within tolerance 1e-6"),
            "{}",
            c.summary("A", "B")
        );
        // Integers, strings and booleans never get a tolerance.
        assert!(!cmp(&[r#"{"tick":1000}"#], &[r#"{"tick":1001}"#], 0.5).passes());
        assert!(!cmp(&[r#"{"law":"pd"}"#], &[r#"{"law":"rfpt"}"#], 0.5).passes());
        assert!(!cmp(&[r#"{"b":true}"#], &[r#"{"b":false}"#], 0.5).passes());
    }

    #[test]
    fn a_field_tolerance_holds_for_that_field_only() {
        let a = [r#"{"tick":0,"qdd":[1.0,2.0],"force":[3.0]}"#];
        let b = [r#"{"tick":0,"qdd":[1.001,2.0],"force":[3.001]}"#];
        let per_field = |fields: &[(&str, f64)]| {
            let fields: Vec<(String, Tolerance)> = fields
                .iter()
                .map(|(f, t)| (f.to_string(), Tolerance::relative(*t).unwrap()))
                .collect();
            compare_messages_per_field(
                "/x",
                ("A", "B"),
                a.iter().map(|s| s.as_bytes()),
                b.iter().map(|s| s.as_bytes()),
                Tolerance::EXACT,
                &fields,
            )
            .unwrap()
        };
        let c = per_field(&[("qdd", 1e-2)]);
        assert_eq!(c.first.unwrap().field, "force[0]");
        assert!(per_field(&[("qdd", 1e-2), ("force", 1e-2)]).passes());
        // The longest match wins; `q` does not hold `qdd`.
        let c = per_field(&[("qdd", 1e-2), ("qdd[0]", 0.0), ("force", 1e-2)]);
        assert_eq!(c.first.unwrap().field, "qdd[0]");
        assert!(!per_field(&[("q", 1e-2), ("force", 1e-2)]).passes());
    }

    #[test]
    fn signed_zero_is_not_bit_identical() {
        let c = cmp(&[r#"{"x":0.0}"#], &[r#"{"x":-0.0}"#], 0.0);
        assert!(!c.passes());
        assert_eq!(c.largest_absolute.unwrap().value, 0.0);
        assert!(cmp(&[r#"{"x":0.0}"#], &[r#"{"x":-0.0}"#], 1e-12).passes());
    }

    #[test]
    fn shape_differences_are_reported() {
        let c = cmp(&[r#"{"tick":3,"a":1.0}"#], &[r#"{"tick":3,"b":1.0}"#], 0.1);
        let d = c.first.unwrap();
        assert_eq!((d.field.as_str(), d.b.as_str()), ("a", MISSING));
        let c = cmp(&[r#"{"x":[1.0,2.0]}"#], &[r#"{"x":[1.0]}"#], 0.1);
        assert_eq!(c.first.unwrap().field, "x");
    }

    #[test]
    fn a_message_at_another_log_time_differs_there_whatever_the_tolerance() {
        let m = [r#"{"tick":0,"x":1.0}"#, r#"{"tick":1,"x":2.0}"#];
        let timed = |times: [u64; 2]| times.map(Some).into_iter().zip(m);
        let c = compare_timed(
            "/x",
            ("A", "B"),
            timed([0, 10]),
            timed([0, 10]),
            Tolerance::EXACT,
            &[],
        )
        .unwrap();
        assert!(c.is_identical());
        let tolerant = Tolerance::relative(0.5).unwrap();
        let c = compare_timed(
            "/x",
            ("A", "B"),
            timed([0, 10]),
            timed([0, 7_000_000_010]),
            tolerant,
            &[],
        )
        .unwrap();
        assert!(!c.passes());
        let line = c.summary("A", "B");
        assert!(
            line.starts_with(
                "/x: DIFFERS from tick 1, `log_time`: A 10 vs B 7000000010; 1 of 2 messages differ"
            ),
            "{line}"
        );
    }

    #[test]
    fn different_lengths_never_pass() {
        let m = [r#"{"tick":0}"#, r#"{"tick":1}"#];
        let c = cmp(&m, &m[..1], 0.0);
        assert!(!c.passes() && c.first.is_none());
        assert_eq!((c.len_a, c.len_b), (2, 1));
        assert!(
            c.summary("A", "B")
                .ends_with("DIFFERS A has 2 messages, B has 1"),
            "{}",
            c.summary("A", "B")
        );
    }

    #[test]
    fn invalid_json_is_an_error_naming_the_side() {
        let e = compare_messages(
            "/x",
            ("A", "B"),
            [b"{}".as_slice()],
            [b"{".as_slice()],
            Tolerance::EXACT,
        )
        .unwrap_err();
        assert!(
            e.to_string().starts_with("B: channel `/x` message 0"),
            "{e}"
        );
    }

    #[test]
    fn bad_tolerances_are_refused() {
        for t in [-1e-9, f64::NAN, f64::INFINITY, 2.0] {
            assert!(Tolerance::relative(t).is_err(), "{t}");
        }
    }

    proptest! {
        /// A float changed anywhere in a stream is found at its tick and field, with its
        /// deviation.
        #[test]
        fn a_changed_float_is_found(xs in proptest::collection::vec(-1e6f64..1e6, 2..40), at in 0usize..1000, delta in 1e-9f64..1.0) {
            let stream: Vec<String> = xs.iter().enumerate().map(|(k, x)| {
                serde_json::json!({"tick": k as u64, "v": [x, -x]}).to_string()
            }).collect();
            let at = at % xs.len();
            let changed_value = xs[at] + delta * xs[at].abs().max(1.0);
            prop_assume!(changed_value != xs[at]);
            let mut other = stream.clone();
            other[at] = serde_json::json!({"tick": at as u64, "v": [changed_value, -xs[at]]}).to_string();
            let a: Vec<&[u8]> = stream.iter().map(|s| s.as_bytes()).collect();
            let b: Vec<&[u8]> = other.iter().map(|s| s.as_bytes()).collect();
            let c = compare_messages("/p", ("A", "B"), a, b, Tolerance::EXACT).unwrap();
            let d = c.first.clone().unwrap();
            prop_assert_eq!((d.tick, d.field.as_str()), (Some(at as u64), "v[0]"));
            prop_assert_eq!(c.largest_absolute.unwrap().value, (changed_value - xs[at]).abs());
        }
    }
}
