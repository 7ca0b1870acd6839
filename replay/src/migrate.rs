//! `rig migrate OLD -o NEW`: a format-2 recording rewritten in format 3
//! ([`recording::migrate`]), and the proof that nothing changed. After writing, OLD and NEW are
//! compared on every channel either declares, bit for bit and with their log times
//! ([`compare::compare_recordings`], as `rig compare`), and both are replayed through the
//! controller in this process (as `rig replay --in-process`): the two replays must make the
//! same messages on every channel they compare, with the same verdicts. Any difference is an
//! error naming the channel, and NEW is then removed (an existing file replaced with `--force`
//! is left as it was: NEW is written beside it and takes its name only once proved).

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use recording::channels;
use recording::compare::{self, ChannelComparison, Tolerance};
use recording::migrate::Written;
use recording::output::Output;
use recording::{Recording, RecordingError};
use runtime::RuntimeError;

use crate::{
    CONTROLLER_TOPICS, ReplayError, Result, answered_states, load, rerecord, rerecord_answers,
};

/// What `rig migrate` was asked for.
#[derive(Debug, Clone)]
pub struct Request {
    /// The format-2 recording.
    pub old: PathBuf,
    /// The format-3 recording to write.
    pub output: PathBuf,
    /// Replace an existing output (only once the new one is proved).
    pub force: bool,
}

/// What a migration wrote and proved.
#[derive(Debug, Clone)]
pub struct Migration {
    pub written: Written,
    /// Sizes of OLD and NEW [bytes].
    pub sizes: (u64, u64),
    /// States replayed through the controller, in each file.
    pub replayed: usize,
    /// Whether the replays (the same for both) pass against their recordings.
    pub replays_pass: bool,
}

impl Migration {
    /// The one-line summary `rig migrate` prints.
    pub fn summary(&self, request: &Request) -> String {
        let (a, b) = self.sizes;
        format!(
            "rig migrate: {} -> {}: {} channels, {} messages, identical on every channel; {} states replay identically from both ({}); {a} bytes -> {b} bytes ({:.2}x)",
            request.old.display(),
            request.output.display(),
            self.written.channels,
            self.written.messages,
            self.replayed,
            if self.replays_pass {
                "each as recorded"
            } else {
                "each differing from its recording in the same way"
            },
            b as f64 / a.max(1) as f64
        )
    }
}

/// Migrates `request.old` to `request.output` and proves the two the same; NEW is kept only
/// then.
pub fn migrate(request: &Request) -> Result<Migration> {
    let old = Recording::open(&request.old)?;
    if old.metadata.get("format").map(String::as_str) == Some(recording::FORMAT_RAW) {
        return Err(ReplayError::AlreadyMigrated {
            path: old.path.clone(),
        });
    }
    let (mut output, file) =
        Output::create(&request.output, request.force).map_err(|e| match e {
            RecordingError::Exists { .. }
            | RecordingError::Directory { .. }
            | RecordingError::NotRegular { .. }
            | RecordingError::Create { .. } => {
                ReplayError::Runtime(RuntimeError::BadInput(e.to_string()))
            }
            e => e.into(),
        })?;
    let written = output.on_disk().to_path_buf();
    let result = write_and_prove(&old, file, &written, &request.output);
    match result {
        Ok(mut migration) => {
            output.start().map_err(|cause| RecordingError::Replace {
                path: request.output.clone(),
                cause,
            })?;
            migration.sizes.0 = size(&request.old);
            migration.sizes.1 = size(&request.output);
            Ok(migration)
        }
        Err(e) => {
            output.abandon();
            Err(e)
        }
    }
}

fn size(path: &Path) -> u64 {
    std::fs::metadata(path).map_or(0, |m| m.len())
}

/// Writes `old` in format 3 to `file`, at `new` on disk (the output, or the file beside an
/// output it is to replace, which errors name as `output`), and proves the two the same.
fn write_and_prove(old: &Recording, file: File, new: &Path, output: &Path) -> Result<Migration> {
    let (_, written) = recording::migrate::write(old, BufWriter::new(file), new)?;
    let a = Recording::open_only(&old.path, &[])?;
    let b = Recording::open_only(new, &[])?;
    if b.metadata.get("format").map(String::as_str) != Some(recording::FORMAT_RAW) {
        return Err(differs(
            output,
            "the `rig` metadata",
            "does not name format 3".into(),
        ));
    }
    if b.config != a.config {
        return Err(differs(
            output,
            "config.toml",
            "is not the old attachment".into(),
        ));
    }
    let mut names: Vec<String> = a
        .declared
        .keys()
        .chain(b.declared.keys())
        .cloned()
        .collect();
    names.sort();
    names.dedup();
    for r in compare::compare_recordings(&a, &b, &names, Tolerance::EXACT)? {
        if !r.is_identical() {
            return Err(differs(output, &r.channel, r.summary("OLD", "NEW")));
        }
    }
    let (old_replay, old_results, replayed) = replay_in_process(&old.path)?;
    let (new_replay, new_results, _) = replay_in_process(new)?;
    for ((name, old_messages), (_, new_messages)) in old_replay.iter().zip(&new_replay) {
        if old_messages != new_messages {
            return Err(differs(
                output,
                name,
                "the replays of OLD and NEW make different messages".into(),
            ));
        }
    }
    for (a, b) in old_results.iter().zip(&new_results) {
        if a != b {
            return Err(differs(
                output,
                &a.channel,
                format!(
                    "the replays compare differently: {} / {}",
                    a.summary("OLD", "its replay"),
                    b.summary("NEW", "its replay")
                ),
            ));
        }
    }
    Ok(Migration {
        written,
        sizes: (0, 0),
        replayed,
        replays_pass: old_results.iter().all(ChannelComparison::passes),
    })
}

fn differs(new: &Path, channel: &str, what: String) -> ReplayError {
    ReplayError::Migration {
        path: new.to_path_buf(),
        channel: channel.to_string(),
        what,
    }
}

/// The controller replay of the recording at `path` in this process (`rig replay
/// --in-process`, without its printing): what it recorded, and its comparison with the
/// recording, and the number of states replayed.
/// The replay's messages of every compared channel as JSON records (a format-3 replay makes
/// raw samples: they are read as the records they hold, as every tool reads them).
type Replayed = Vec<(&'static str, Vec<Vec<u8>>)>;

fn replay_in_process(path: &Path) -> Result<(Replayed, Vec<ChannelComparison>, usize)> {
    let input = load(path, &[channels::COMMAND, channels::DIAGNOSTICS])?;
    let recorded =
        [channels::COMMAND, channels::DIAGNOSTICS].map(|c| input.recording.messages(c).len());
    let wire = answered_states(&input.states, recorded);
    let mut controller = controller::Controller::new(&input.scenario);
    let answers: Vec<_> = wire.iter().map(|s| controller.step(s)).collect();
    let (ours, results) =
        rerecord_answers(&input, &answers, recorded, wire.len(), Tolerance::EXACT)?;
    let cx = channels::Context::new(&input.scenario);
    let mut replayed = Vec::new();
    for name in rerecord::compared(&CONTROLLER_TOPICS) {
        let raw = channels::channel(name).filter(|_| input.recording.raw.contains(name));
        let mut messages = Vec::with_capacity(ours.of(name).len());
        for m in ours.of(name) {
            match raw {
                Some(c) => {
                    let mut json = Vec::new();
                    match c.record_of_raw(m, &cx, &mut json) {
                        Some(r) => r?,
                        // Not one sample: kept as it is, so that it differs.
                        None => json.clone_from(m),
                    }
                    messages.push(json);
                }
                None => messages.push(m.clone()),
            }
        }
        replayed.push((name, messages));
    }
    Ok((replayed, results, wire.len()))
}
