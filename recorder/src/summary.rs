//! What the recorder tells `rig run` about the run it recorded: the numbers `rig run` prints,
//! from the recorder's own counts, so that nobody has to read the recording back for them.
//!
//! Written as one small JSON file (`rig-recorder --summary FILE`) when the recorder ends,
//! whether the recording completed or not.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::RecorderError;
use crate::assemble::Assembler;

/// The run as the recorder saw it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// The recording, by the name it was asked for.
    pub output: PathBuf,
    /// Why the recording ended (the `stop` event's words), or what failed.
    pub stop: String,
    /// Messages recorded per cyclic channel ([`recording::channels::cyclic`]), in the
    /// table's order.
    pub messages: Vec<ChannelCount>,
    /// Logical time of the last state recorded [s].
    pub logical_duration: f64,
    /// RMS of the tracking error over the recorded diagnostics [rad, m]; `None` when none
    /// was recorded.
    pub rms_error: Option<[f64; 2]>,
    /// Deadline misses and late commands, from the last state's counters.
    pub missed_commands: u64,
    pub late_commands: u64,
    /// Runs of lost ticks (`gap` events) and the samples they lost, over all topics.
    pub gaps: u64,
    pub lost_samples: u64,
    pub faults: u64,
    /// Whether a lost sample fails the run: always in lockstep, and in realtime when the
    /// scenario asks for lossless recording.
    pub lossless: bool,
}

/// Messages recorded on one channel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChannelCount {
    pub channel: String,
    pub messages: u64,
}

impl RunSummary {
    /// The summary of what `assembler` saw, with `count(channel)` messages recorded on each
    /// cyclic channel.
    pub fn of(
        assembler: &Assembler,
        output: &Path,
        stop: &str,
        count: impl Fn(&str) -> u64,
        period: f64,
        lossless: bool,
    ) -> Self {
        let last = assembler.last_state();
        Self {
            output: output.to_path_buf(),
            stop: stop.to_string(),
            messages: recording::channels::cyclic()
                .map(|channel| ChannelCount {
                    channel: channel.to_string(),
                    messages: count(channel),
                })
                .collect(),
            logical_duration: last.map_or(0.0, |s| s.tick as f64 * period),
            rms_error: assembler.rms_error(),
            missed_commands: last.map_or(0, |s| s.missed_commands),
            late_commands: last.map_or(0, |s| s.late_commands),
            gaps: assembler.gaps(),
            lost_samples: assembler.lost_samples(),
            faults: assembler.faults(),
            lossless,
        }
    }

    /// Messages recorded on `channel` (0 for one that is not cyclic).
    pub fn count(&self, channel: &str) -> u64 {
        self.messages
            .iter()
            .find(|c| c.channel == channel)
            .map_or(0, |c| c.messages)
    }

    /// The counts as words: `2001 on /plant/state, 2001 on /controller/command, ...`.
    pub fn counts(&self) -> String {
        let counts: Vec<String> = self
            .messages
            .iter()
            .map(|c| format!("{} on {}", c.messages, c.channel))
            .collect();
        counts.join(", ")
    }

    /// Whether the run lost samples it must not lose.
    pub fn lost_too_much(&self) -> bool {
        self.lossless && self.lost_samples > 0
    }

    /// Writes the summary to `path` (a temporary name, then a rename: a reader never sees
    /// half of it).
    pub fn write(&self, path: &Path) -> Result<(), RecorderError> {
        let err = |cause| RecorderError::WriteSummary {
            path: path.to_path_buf(),
            cause,
        };
        let tmp = path.with_extension("partial");
        // A struct of numbers and strings always serialises.
        let json = serde_json::to_vec_pretty(self).unwrap_or_default();
        std::fs::write(&tmp, json).map_err(err)?;
        std::fs::rename(&tmp, path).map_err(err)
    }

    pub fn read(path: &Path) -> Result<Self, RecorderError> {
        let text = std::fs::read(path).map_err(|cause| RecorderError::ReadSummary {
            path: path.to_path_buf(),
            cause,
        })?;
        serde_json::from_slice(&text).map_err(|cause| RecorderError::ParseSummary {
            path: path.to_path_buf(),
            cause,
        })
    }
}
