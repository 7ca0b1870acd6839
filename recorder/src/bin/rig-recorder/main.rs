//! `rig-recorder`: writes every sample of a rig to MCAP.
//!
//! Lossless in lockstep (the bus applies backpressure to the plant); in realtime a recorder
//! that falls behind loses the oldest samples, which it detects from the tick counters and
//! records as `gap` events. The file is finished (summary and footer) on every normal end and
//! on Ctrl-C.

use std::collections::{BTreeMap, VecDeque};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use anyhow::Context;
use bus::clock::Backoff;
use bus::ports::{self, MAX_BUFFER};
use bus::process::{self, ProcessArgs};
use bus::topics::Topic;
use bus::wire::{CommandV1, DiagnosticsV1, PlantStateV1, status};
use clap::Parser;
use recorder::{RecordingWriter, TimingRecord, WriteError};

/// The recorder of the rig: writes every state, command and diagnostics sample to MCAP,
/// with the scenario embedded.
#[derive(Debug, Parser)]
#[command(version, about, long_about = None)]
struct Args {
    #[command(flatten)]
    process: ProcessArgs,
    /// Recording to write (replaced if it exists).
    #[arg(long, short)]
    output: PathBuf,
}

fn main() -> ExitCode {
    process::exit("rig-recorder", run())
}

/// After Ctrl-C, or once the peers are gone, the recorder drains for this long, then finishes.
const LINGER: Duration = Duration::from_millis(500);
/// How many recent states are kept to pair with their command and diagnostics.
const RING: usize = MAX_BUFFER;

#[derive(Clone, Copy)]
struct Seen {
    tick: u64,
    q: [f64; 2],
    published_ns: u64,
    scheduled_ns: u64,
    missed: u64,
    late: u64,
}

enum Pending {
    Command(CommandV1),
    Diagnostics(DiagnosticsV1),
}

impl Pending {
    fn tick(&self) -> u64 {
        match self {
            Pending::Command(c) => c.tick,
            Pending::Diagnostics(d) => d.tick,
        }
    }
}

struct Recorder {
    writer: RecordingWriter<std::io::BufWriter<std::fs::File>>,
    ring: Vec<Option<Seen>>,
    /// Next expected tick per topic (state, command, diagnostics), for gap detection.
    expected: [u64; 3],
    gaps: u64,
    faults: u64,
    last_state: Option<PlantStateV1>,
    final_tick: Option<u64>,
    answered: [Option<u64>; 2],
    period_s: f64,
}

impl Recorder {
    fn seen(&self, tick: u64) -> Option<Seen> {
        self.ring[(tick % RING as u64) as usize].filter(|s| s.tick == tick)
    }

    fn check_gap(&mut self, topic: usize, tick: u64) -> Result<(), WriteError> {
        let expected = self.expected[topic];
        if tick > expected {
            self.gaps += 1;
            let name = Topic::ALL[topic].channel();
            self.writer.write_event(
                tick,
                "gap",
                format!(
                    "{name}: ticks {expected}..{} were lost before recording",
                    tick - 1
                ),
            )?;
        }
        self.expected[topic] = self.expected[topic].max(tick + 1);
        Ok(())
    }

    /// Non-finite values are refused by the writer; they become a `fault` event instead.
    fn guard(&mut self, tick: u64, r: Result<(), WriteError>) -> Result<(), WriteError> {
        match r {
            Err(WriteError::NonFinite(e)) => {
                self.faults += 1;
                self.writer.write_event(tick, "fault", e.to_string())
            }
            other => other,
        }
    }

    fn state(&mut self, s: PlantStateV1) -> Result<(), WriteError> {
        self.check_gap(0, s.tick)?;
        if s.tick == 0 {
            self.writer
                .write_event(0, "start", "first state received")?;
        }
        if let Some(prev) = self.last_state {
            if s.missed_commands > prev.missed_commands {
                let detail = format!(
                    "command {} missed its deadline; the plant held command {}",
                    s.tick - 1,
                    if s.applied_command == bus::wire::NO_COMMAND {
                        "none".to_string()
                    } else {
                        s.applied_command.to_string()
                    }
                );
                self.writer.write_event(s.tick, "deadline-miss", detail)?;
            }
            if s.late_commands > prev.late_commands {
                let n = s.late_commands - prev.late_commands;
                self.writer.write_event(
                    s.tick,
                    "late-command",
                    format!("{n} command(s) arrived after their deadline and were discarded"),
                )?;
            }
        }
        if s.status & status::FAULT != 0 {
            self.faults += 1;
            self.writer
                .write_event(s.tick, "fault", "the plant's state became non-finite")?;
        }
        let r = self.writer.write_state(&s);
        self.guard(s.tick, r)?;
        self.ring[(s.tick % RING as u64) as usize] = Some(Seen {
            tick: s.tick,
            q: s.q,
            published_ns: s.published_ns,
            scheduled_ns: s.scheduled_ns,
            missed: s.missed_commands,
            late: s.late_commands,
        });
        if s.is_final() {
            self.final_tick = Some(s.tick);
        }
        self.last_state = Some(s);
        Ok(())
    }

    fn pending(&mut self, p: &Pending) -> Result<(), WriteError> {
        let seen = self.seen(p.tick());
        match p {
            Pending::Command(c) => {
                self.check_gap(1, c.tick)?;
                let r = self.writer.write_command(c);
                self.guard(c.tick, r)?;
                if let Some(s) = seen {
                    self.writer.write_timing(&TimingRecord {
                        tick: c.tick,
                        t: c.tick as f64 * self.period_s,
                        state_published_ns: s.published_ns,
                        period_error_ns: s.published_ns as i64 - s.scheduled_ns as i64,
                        command_published_ns: c.published_ns,
                        state_to_command_ns: c.published_ns as i64 - s.published_ns as i64,
                        controller_ns: c.published_ns as i64 - c.state_received_ns as i64,
                        missed_commands: s.missed,
                        late_commands: s.late,
                    })?;
                }
                self.answered[0] = Some(c.tick);
            }
            Pending::Diagnostics(d) => {
                self.check_gap(2, d.tick)?;
                let r = self.writer.write_diagnostics(d, seen.map(|s| s.q));
                self.guard(d.tick, r)?;
                self.answered[1] = Some(d.tick);
            }
        }
        Ok(())
    }

    fn complete(&self) -> bool {
        self.final_tick
            .is_some_and(|f| self.answered.iter().all(|a| a.is_some_and(|t| t >= f)))
    }
}

fn run() -> anyhow::Result<()> {
    let args = Args::parse();
    let p = args.process.start("rig-recorder")?;
    let (scenario, namespace, stop) = (&p.scenario, &p.namespace, &p.stop);
    let states = p.node.topic::<PlantStateV1>(Topic::PlantState)?;
    let commands = p.node.topic::<CommandV1>(Topic::Command)?;
    let diagnostics = p.node.topic::<DiagnosticsV1>(Topic::Diagnostics)?;
    let extra = BTreeMap::from([("namespace".to_string(), namespace.to_string())]);
    let writer = RecordingWriter::create(&args.output, scenario, &extra)?;
    // Subscribe only once every publisher exists (they are made before their processes wait).
    // A subscriber made earlier connects to a publisher only on a receive after it appeared,
    // and nothing waits for the recorder: a short lockstep run could end, its publishers taking
    // the undelivered samples with them, before the recorder first looked. Interrupted here,
    // the loop below ends the recording.
    p.wait_for_peers("rig-plant and rig-controller", || {
        states.publishers() >= 1 && commands.publishers() >= 1 && diagnostics.publishers() >= 1
    })?;
    // The state subscriber comes last: the plant starts once it sees it, and by then the
    // command and diagnostics subscribers exist too.
    let diagnostics_sub = diagnostics.subscriber(MAX_BUFFER)?;
    let commands_sub = commands.subscriber(MAX_BUFFER)?;
    let states_sub = states.subscriber(MAX_BUFFER)?;
    let mut rec = Recorder {
        writer,
        ring: vec![None; RING],
        expected: [0; 3],
        gaps: 0,
        faults: 0,
        last_state: None,
        final_tick: None,
        answered: [None; 2],
        period_s: scenario.period,
    };
    let mut pending: VecDeque<Pending> = VecDeque::new();
    let mut backoff = Backoff::with_max_sleep(Duration::from_micros(500));
    let mut idle_since = Instant::now();
    let mut polls = 0u64;
    // Status on a terminal only: logs and tests get just the final line.
    let mut progress = std::io::stderr().is_terminal().then(|| Progress {
        next: Instant::now() + PROGRESS_EVERY,
    });
    let reason = loop {
        let mut got = false;
        while let Some(s) = ports::take(&states_sub)? {
            rec.state(s)?;
            got = true;
        }
        while let Some(c) = ports::take(&commands_sub)? {
            pending.push_back(Pending::Command(c));
            got = true;
        }
        while let Some(d) = ports::take(&diagnostics_sub)? {
            pending.push_back(Pending::Diagnostics(d));
            got = true;
        }
        // Answers are written once their state is (or can no longer be) recorded.
        let newest_state = rec.last_state.map(|s| s.tick);
        while let Some(p) = pending.front() {
            if newest_state.is_none_or(|n| p.tick() > n) && !got_stuck(idle_since) {
                break;
            }
            let p = pending.pop_front().expect("front exists");
            rec.pending(&p)?;
        }
        if rec.complete() {
            break "completed";
        }
        if got {
            backoff.reset();
            idle_since = Instant::now();
            if let Some(p) = progress.as_mut() {
                p.tick(&rec, scenario.ticks());
            }
            continue;
        }
        polls += 1;
        if polls.is_multiple_of(64) && idle_since.elapsed() > LINGER {
            if stop.load(Ordering::Relaxed) {
                break "interrupted";
            }
            let seen_any = rec.last_state.is_some();
            if !seen_any && p.peer_timeout.is_some_and(|t| idle_since.elapsed() > t) {
                break NO_PEERS;
            }
            if seen_any && states.publishers() == 0 && commands.publishers() == 0 {
                break PEERS_GONE;
            }
        }
        backoff.snooze();
    };
    for p in pending.drain(..) {
        rec.pending(&p)?;
    }
    let last_tick = rec.last_state.map_or(0, |s| s.tick);
    let detail = match rec.last_state {
        Some(s) if s.status & status::STOPPED != 0 => "stopped early by request".to_string(),
        _ => reason.to_string(),
    };
    rec.writer.write_event(last_tick, "stop", detail)?;
    let counts = rec.writer.counts();
    rec.writer
        .finish()
        .with_context(|| format!("finishing {}", args.output.display()))?;
    eprintln!(
        "rig-recorder: {reason}: {} states, {} commands, {} diagnostics, {} gaps, {} faults -> {}",
        counts[0],
        counts[1],
        counts[2],
        rec.gaps,
        rec.faults,
        args.output.display()
    );
    if reason == NO_PEERS {
        anyhow::bail!("{reason} on namespace `{namespace}`");
    }
    if reason == PEERS_GONE {
        anyhow::bail!("the recording is incomplete: it ends at tick {last_tick}, {reason}");
    }
    Ok(())
}

const PROGRESS_EVERY: Duration = Duration::from_secs(2);

/// A status line every few seconds of a long run.
struct Progress {
    next: Instant,
}

impl Progress {
    fn tick(&mut self, rec: &Recorder, ticks: u64) {
        if Instant::now() < self.next {
            return;
        }
        self.next += PROGRESS_EVERY;
        if let Some(s) = rec.last_state {
            eprintln!(
                "rig-recorder: tick {}/{ticks} (t = {:.1} s), deadline misses {}, gaps {}",
                s.tick,
                s.tick as f64 * rec.period_s,
                s.missed_commands,
                rec.gaps
            );
        }
    }
}

const PEERS_GONE: &str = "the plant and controller went away before the final tick";
const NO_PEERS: &str = "no state arrived from rig-plant within the peer timeout";

/// Answers whose state never arrives (lost in realtime) are written after a short wait.
fn got_stuck(idle_since: Instant) -> bool {
    idle_since.elapsed() > LINGER / 2
}
