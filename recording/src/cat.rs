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
use std::path::{Path, PathBuf};

use serde::de::IgnoredAny;

use crate::reader::{ChannelMessages, Message, Recording};
use crate::{RecordingError, channels};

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

/// Writes the messages of `topics` of the recording at `path` to `out`, one JSON line each,
/// and returns how many. Each channel is streamed from the file ([`ChannelMessages`]), so
/// memory holds a chunk per channel whatever the file's size. A damaged file or a message that
/// is not JSON is the reading's error; a failed write is [`RecordingError::WriteIo`] (a closed
/// pipe: `BrokenPipe`, which a command takes for the reader having seen enough).
pub fn write_lines(
    path: &Path,
    topics: &[String],
    out: &mut dyn Write,
) -> Result<u64, RecordingError> {
    let rank = |topic: &str| channels::index(topic).unwrap_or(channels::CHANNELS.len());
    let mut chosen: Vec<&String> = topics.iter().collect();
    chosen.sort_by_key(|t| (rank(t), t.as_str()));
    chosen.dedup();
    let mut streams = Vec::with_capacity(chosen.len());
    for topic in &chosen {
        streams.push(ChannelMessages::open(path, topic)?);
    }
    let mut heads: Vec<Option<Message>> = Vec::with_capacity(streams.len());
    for s in &mut streams {
        heads.push(s.next().transpose()?);
    }
    let names: Vec<String> = chosen
        .iter()
        .map(|t| serde_json::to_string(t).unwrap_or_default())
        .collect();
    let mut index = vec![0usize; chosen.len()];
    let mut written = 0;
    // The earliest head; within a log time, the first channel of the table.
    while let Some(c) = (0..heads.len())
        .filter_map(|c| heads[c].as_ref().map(|m| (m.log_time, c)))
        .min()
        .map(|(_, c)| c)
    {
        let m = heads[c]
            .take()
            .unwrap_or_else(|| unreachable!("chosen among the heads"));
        if let Err(e) = serde_json::from_slice::<IgnoredAny>(&m.data) {
            return Err(RecordingError::BadMessage {
                path: path.to_path_buf(),
                channel: chosen[c].clone(),
                index: index[c],
                detail: format!("not JSON: {e}"),
            });
        }
        let line = write!(
            out,
            "{{\"topic\":{},\"log_time\":{},\"message\":",
            names[c], m.log_time
        )
        .and_then(|()| out.write_all(&m.data))
        .and_then(|()| out.write_all(b"}\n"));
        line.map_err(|cause| written_error(m.log_time, cause))?;
        written += 1;
        index[c] += 1;
        heads[c] = streams[c].next().transpose()?;
    }
    out.flush().map_err(|cause| written_error(0, cause))?;
    Ok(written)
}

/// The error of a failed write to the output (stdout).
fn written_error(log_time: u64, cause: io::Error) -> RecordingError {
    RecordingError::WriteIo {
        path: PathBuf::from("<stdout>"),
        tick: log_time,
        cause,
    }
}
