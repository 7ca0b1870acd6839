//! `rig cat`: a recording's messages as JSON lines, for `jq` and other line tools, now that a
//! format-3 file holds samples as bytes rather than text.
//!
//! One line per message, in log-time order across the channels chosen (within one log time, in
//! the order of [`channels::CHANNELS`], then by name for a channel of another build; each
//! channel in file order): `{"topic":"/plant/state","log_time":1000000,"message":{...}}`, with
//! `log_time` in ns and `message` the channel's JSON record. A raw message of format 3 is the
//! record the reader makes of it, the same as format 2 holds, so field and drive-state names
//! are there either way.

use std::io::{self, Write};

use serde::de::IgnoredAny;

use crate::channels;
use crate::reader::Recording;

/// The channels `asked` for (all that `recording` declares if none), each checked to be one
/// it declares: the error says which is not, in words.
pub fn topics(recording: &Recording, asked: &[String]) -> Result<Vec<String>, String> {
    if asked.is_empty() {
        return Ok(recording.declared.keys().cloned().collect());
    }
    for topic in asked {
        if !recording.declared.contains_key(topic) {
            let known: Vec<&str> = recording.declared.keys().map(String::as_str).collect();
            return Err(format!(
                "{}: no channel `{topic}` (it has: {})",
                recording.path.display(),
                known.join(", ")
            ));
        }
    }
    Ok(asked.to_vec())
}

/// Writes the messages of `topics` (kept by `recording`) to `out`, one JSON line each, and
/// returns how many. A message that is not JSON is an error of kind `InvalidData`; a closed
/// pipe is the writer's `BrokenPipe`, which a command treats as the reader having seen enough.
pub fn write_lines(
    recording: &Recording,
    topics: &[String],
    out: &mut dyn Write,
) -> io::Result<u64> {
    let rank = |topic: &str| channels::index(topic).unwrap_or(channels::CHANNELS.len());
    let mut chosen: Vec<&String> = topics.iter().collect();
    chosen.sort_by_key(|t| (rank(t), t.as_str()));
    chosen.dedup();
    let mut order: Vec<(u64, usize, usize)> = chosen
        .iter()
        .enumerate()
        .flat_map(|(c, topic)| {
            recording
                .messages(topic)
                .iter()
                .enumerate()
                .map(move |(i, m)| (m.log_time, c, i))
        })
        .collect();
    order.sort_unstable();
    let names: Vec<String> = chosen
        .iter()
        .map(|t| serde_json::to_string(t).unwrap_or_default())
        .collect();
    for &(log_time, c, i) in &order {
        let data = &recording.messages(chosen[c])[i].data;
        if let Err(e) = serde_json::from_slice::<IgnoredAny>(data) {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!(
                    "{}: channel `{}` message {i} is not JSON: {e}",
                    recording.path.display(),
                    chosen[c]
                ),
            ));
        }
        write!(
            out,
            "{{\"topic\":{},\"log_time\":{log_time},\"message\":",
            names[c]
        )?;
        out.write_all(data)?;
        out.write_all(b"}\n")?;
    }
    out.flush()?;
    Ok(order.len() as u64)
}
