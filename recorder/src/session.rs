//! One recording from start to end, as `rig-recorder` makes it: create the output without
//! destroying anything ([`recording::output`]), wait for the peers, record until the run ends
//! ([`crate::process::run`]), finish the file and tell `rig run` how it went
//! ([`crate::summary`]); with `--live`, serve the channels to Foxglove meanwhile
//! ([`crate::live`]) and, if asked, a while after.
//!
//! A write error (a full disk) stops the recording at once: the file keeps every chunk
//! completed before it (one per second of logical time at least), which `rig recover` makes a
//! complete recording, and the error says so in plain words.

use std::collections::BTreeMap;
use std::io::{BufWriter, Seek, Write};
use std::net::SocketAddr;
use std::path::PathBuf;

use bus::wire::heartbeat;
use runtime::{LostPeer, MonotonicClock, Process, Watch};

use crate::assemble::{Assembler, Sink};
use crate::error::RecorderError;
use crate::live::LiveView;
use crate::process::{self, Options, Outcome};
use crate::sources::OpenTopic;
use crate::summary::RunSummary;
use recording::RecordingError;
use recording::channels::Format;
use recording::channels::Sample;
use recording::output::Output;
use recording::writer::RecordingWriter;

/// What to record and where.
#[derive(Debug, Clone)]
pub struct Request {
    pub output: PathBuf,
    /// Replace an existing output once the run has started.
    pub force: bool,
    /// Where to write the run's summary for `rig run`.
    pub summary: Option<PathBuf>,
    /// Print progress every 2 s.
    pub progress: bool,
    /// Serve the live view here.
    pub live: Option<SocketAddr>,
    /// Once the recording is finished, keep serving the live view this long, or until a stop
    /// request [ns].
    pub live_linger_ns: u64,
    /// The recording's format.
    pub format: Format,
}

/// A finished recording.
#[derive(Debug)]
pub struct Recorded {
    pub outcome: Outcome,
    pub summary: RunSummary,
    namespace: String,
    lockstep: bool,
    last_tick: u64,
    /// Peers lost during the run, as this recorder saw them.
    lost: Vec<LostPeer>,
    /// The plant ended the run because a peer was lost (its final state says ABORTED).
    aborted: bool,
}

impl Recorded {
    /// The recorder's last line.
    pub fn line(&self) -> String {
        let s = &self.summary;
        format!(
            "{}: recorded {}, {} gaps ({} samples lost), {} faults -> {}",
            s.stop,
            s.counts(),
            s.gaps,
            s.lost_samples,
            s.faults,
            s.output.display()
        )
    }

    /// Whether the run recorded what it had to: every tick, from peers that were there.
    pub fn verdict(&self) -> Result<(), RecorderError> {
        let s = &self.summary;
        if s.lost_too_much() {
            return Err(RecorderError::Lossy {
                path: s.output.clone(),
                lost: s.lost_samples,
                gaps: s.gaps,
                why: if self.lockstep {
                    "lockstep never loses one: report this as a bug"
                } else {
                    "the scenario sets `recording.lossless`"
                },
            });
        }
        // A controller lost and replaced is no error: the run went on.
        if self.aborted || (!self.lost.is_empty() && self.outcome == Outcome::PlantLost) {
            let mut lost: Vec<String> = self.lost.iter().map(|l| l.to_string()).collect();
            if lost.is_empty() {
                // Its goodbye never came: the final state is all there is to go by.
                lost.push("rig-plant ended the run early (its final state is aborted)".into());
            }
            return Err(RecorderError::PeersLost {
                last_tick: self.last_tick,
                lost: lost.join("; "),
            });
        }
        match self.outcome {
            Outcome::NoPeers => Err(RecorderError::NoPeers {
                namespace: self.namespace.clone(),
            }),
            Outcome::PeersGone | Outcome::PlantLost => Err(RecorderError::Incomplete {
                last_tick: self.last_tick,
            }),
            Outcome::Completed | Outcome::Interrupted => Ok(()),
        }
    }
}

/// Writes into the recording, and puts it in place of the file it replaces at the first state:
/// the run has started.
struct Starting<'a, W: Write + Seek> {
    writer: &'a mut RecordingWriter<W>,
    output: &'a mut Output,
    started: bool,
}

impl<W: Write + Seek> Sink for Starting<'_, W> {
    fn sample(&mut self, sample: &Sample) -> Result<(), RecordingError> {
        if !self.started && matches!(sample, Sample::State(_)) {
            self.output
                .start()
                .map_err(|cause| RecordingError::Replace {
                    path: self.output.path().to_path_buf(),
                    cause,
                })?;
            self.started = true;
        }
        self.writer.write_sample(sample)
    }

    fn event(&mut self, tick: u64, kind: &str, detail: String) -> Result<(), RecordingError> {
        self.writer.write_event(tick, kind, detail)
    }
}

/// No run started: the file created is removed, an existing output kept.
fn abandoned(output: &mut Output) {
    let replaced = output.replaces();
    if output.abandon() && replaced {
        eprintln!(
            "rig-recorder: no run started; {} is left as it was",
            output.path().display()
        );
    }
}

/// The live view, if asked for, mirroring `writer`.
fn start_live<W: Write + Seek>(
    request: &Request,
    p: &Process,
    writer: &mut RecordingWriter<W>,
) -> Result<Option<LiveView>, RecorderError> {
    let Some(addr) = request.live else {
        return Ok(None);
    };
    let name = format!("hilrig {} ({})", p.scenario.name, p.namespace);
    let view = LiveView::start(addr, &p.scenario, &name, request.format)?;
    eprintln!(
        "rig-recorder: live view on {} (foxglove.sdk.v1)",
        view.url()
    );
    writer.mirror(view.mirror());
    Ok(Some(view))
}

/// The recorder's goodbye: ABORTED only when a lost peer kept the run from its end. A
/// controller lost and replaced is no reason: the run went on, and a peer still reading
/// heartbeats (the replacement, answering the final state) would take ABORTED for a recorder
/// that gave up on it.
fn goodbye(outcome: Outcome, aborted: bool, lost: &[LostPeer]) -> u32 {
    let ended_well = matches!(outcome, Outcome::Completed | Outcome::Interrupted) && !aborted;
    if lost.is_empty() || ended_well {
        heartbeat::FINISHED
    } else {
        heartbeat::ABORTED
    }
}

/// Tells the peers how the recorder leaves (`flags`, from [`goodbye`]), then keeps the live
/// view up as asked.
fn leave(p: &mut Process, flags: u32, live: Option<LiveView>, request: &Request) {
    p.leave(flags);
    if let Some(view) = live {
        if request.live_linger_ns > 0 && !p.stopping() {
            eprintln!(
                "rig-recorder: recording finished; the live view stays on {} for {} s (Ctrl-C ends it)",
                view.url(),
                request.live_linger_ns as f64 / 1e9
            );
            process::linger(&mut MonotonicClock, request.live_linger_ns, &|| {
                p.stopping()
            });
        }
        view.stop();
    }
}

/// The recording's output, abandoned when dropped unless kept: every early return of
/// [`record`] removes a file no run started in and leaves an output it was to replace as it was.
struct Abandoning {
    output: Output,
    keep: bool,
}

impl std::ops::Deref for Abandoning {
    type Target = Output;
    fn deref(&self) -> &Output {
        &self.output
    }
}

impl Drop for Abandoning {
    fn drop(&mut self) {
        if !self.keep {
            abandoned(&mut self.output);
        }
    }
}

/// Records one run of `p`'s scenario on its namespace.
pub fn record(p: &mut Process, request: &Request) -> Result<Recorded, RecorderError> {
    let (output, file) = Output::create(&request.output, request.force)?;
    let mut output = Abandoning {
        output,
        keep: false,
    };
    let mut writer = RecordingWriter::in_format(
        BufWriter::new(file),
        output.path(),
        &p.scenario,
        &run_metadata(p),
        request.format,
    )?;
    let live = start_live(request, p, &mut writer)?;
    let mut assembler = Assembler::new();
    // Interrupted while waiting, the recording says so and holds no sample (a file it was to
    // replace is kept). Peers that never came: no recording at all.
    let (outcome, started) = match wait_for_topics(p)? {
        Some(topics) => record_run(
            p,
            request,
            topics,
            &mut assembler,
            &mut writer,
            &mut output.output,
        )?,
        None => (Outcome::Interrupted, false),
    };
    let stop = assembler.finish(outcome.reason(), &mut writer)?;
    let summary = summarise(&assembler, &writer, request, &p.scenario, &stop);
    writer.finish()?;
    // A run that never started leaves the output it was to replace as it was.
    output.keep = started || !output.output.replaces();
    if let Some(path) = &request.summary {
        summary.write(path)?;
    }
    let lost = p.peers.losses();
    let aborted = assembler
        .last_state()
        .is_some_and(|s| s.status & bus::wire::status::ABORTED != 0);
    leave(p, goodbye(outcome, aborted, &lost), live, request);
    Ok(Recorded {
        outcome,
        summary,
        namespace: p.namespace.to_string(),
        lockstep: p.scenario.mode == scenario::Mode::Lockstep,
        last_tick: assembler.last_state().map_or(0, |s| s.tick),
        lost,
        aborted,
    })
}

/// The recording's metadata beyond the scenario: the namespace and when the run began.
fn run_metadata(p: &Process) -> BTreeMap<String, String> {
    // The wall clock only as metadata: schedules and timestamps are CLOCK_MONOTONIC.
    BTreeMap::from([
        ("namespace".to_string(), p.namespace.to_string()),
        (
            "wall-clock-start".to_string(),
            runtime::clock::wall_clock_utc(),
        ),
    ])
}

/// The run's summary so far, `stop` saying how it ended.
fn summarise<W: Write + Seek>(
    assembler: &Assembler,
    writer: &RecordingWriter<W>,
    request: &Request,
    scenario: &scenario::Scenario,
    stop: &str,
) -> RunSummary {
    RunSummary::of(
        assembler,
        &request.output,
        stop,
        |c| u64::from(writer.count(c)),
        scenario.period,
        scenario.lossless_recording(),
    )
}

/// Every topic, opened once every publisher exists; `None`: interrupted while waiting.
pub fn wait_for_topics(p: &mut Process) -> Result<Option<Vec<Box<dyn OpenTopic>>>, RecorderError> {
    // Agree on the scenario before opening the topics (their quality of service depends on
    // its mode), then wait for every publisher.
    if !p.wait_for_peers(|_| true)? {
        return Ok(None);
    }
    let topics = process::open(&p.node)?;
    let ready = p.wait_for_peers(|_| process::publishers_ready(&topics))?;
    Ok(ready.then_some(topics))
}

/// Subscribes to `topics`, tells the peers the recorder is ready and records until the run
/// ends: how it ended, and whether it started (a state arrived, so `output` is in place).
fn record_run<W: Write + Seek>(
    p: &mut Process,
    request: &Request,
    topics: Vec<Box<dyn OpenTopic>>,
    assembler: &mut Assembler,
    writer: &mut RecordingWriter<W>,
    output: &mut Output,
) -> Result<(Outcome, bool), RecorderError> {
    let ticks = p.scenario.ticks();
    let mut sink = Starting {
        writer,
        output,
        started: false,
    };
    let progress = |a: &Assembler| {
        if let Some(s) = a.last_state() {
            eprintln!(
                "rig-recorder: tick {}/{ticks}, deadline misses {}, gaps {}",
                s.tick,
                s.missed_commands,
                a.gaps()
            );
        }
    };
    let every = request.progress.then_some(2_000_000_000);
    let result = receive(p, topics, assembler, &mut sink, every, progress);
    let started = sink.started;
    match result {
        Ok(outcome) => Ok((outcome, started)),
        Err(e) => {
            // The file keeps its complete chunks; nothing more can be written to it.
            if let Some(path) = &request.summary {
                summarise(assembler, sink.writer, request, &p.scenario, &e.to_string())
                    .write(path)?;
            }
            Err(e)
        }
    }
}

/// Subscribes to `topics`, tells the peers the recorder is ready and feeds what comes into
/// `assembler` and `sink` until the run ends ([`process::run`]), reporting `progress` every
/// `progress_every_ns` if given: the recorder's part of a run, whatever becomes of the records.
pub fn receive(
    p: &mut Process,
    topics: Vec<Box<dyn OpenTopic>>,
    assembler: &mut Assembler,
    sink: &mut impl Sink,
    progress_every_ns: Option<u64>,
    mut progress: impl FnMut(&Assembler),
) -> Result<Outcome, RecorderError> {
    let mut sources = process::subscribe(topics, p.node.qos().recorder_buffer())?;
    p.peers.raise(heartbeat::READY);
    let options = Options {
        peer_timeout_ns: p.start_timeout.map(|t| t.as_nanos() as u64),
        progress_every_ns,
        ..Options::for_qos(p.node.qos())
    };
    let stop = p.stop.clone();
    process::run(
        &mut sources,
        assembler,
        sink,
        &mut p.peers,
        &mut MonotonicClock,
        options,
        &|| stop.load(std::sync::atomic::Ordering::Relaxed),
        &mut progress,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::Role;
    use runtime::peers::Loss;

    fn lost(role: Role, loss: Loss) -> LostPeer {
        LostPeer {
            role,
            pid: Some(7),
            tick: Some(999),
            loss,
            noticed_ns: 1,
        }
    }

    #[test]
    fn a_run_that_went_on_past_a_lost_controller_is_left_as_finished() {
        let died = [lost(Role::Controller, Loss::Died)];
        assert_eq!(
            goodbye(Outcome::Completed, false, &died),
            heartbeat::FINISHED
        );
        assert_eq!(
            goodbye(Outcome::Interrupted, false, &died),
            heartbeat::FINISHED
        );
        assert_eq!(goodbye(Outcome::Completed, false, &[]), heartbeat::FINISHED);
    }

    #[test]
    fn a_run_a_lost_peer_cut_short_is_left_as_aborted() {
        let died = [lost(Role::Controller, Loss::Died)];
        // The plant ended the run over the loss: its final state says so.
        assert_eq!(goodbye(Outcome::Completed, true, &died), heartbeat::ABORTED);
        let plant = [lost(Role::Plant, Loss::Silent { ns: 3_000_000_000 })];
        assert_eq!(
            goodbye(Outcome::PlantLost, false, &plant),
            heartbeat::ABORTED
        );
        assert_eq!(
            goodbye(Outcome::PeersGone, false, &died),
            heartbeat::ABORTED
        );
    }
}
