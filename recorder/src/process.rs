//! The recorder's loop: drain every topic, assemble, write, until the run is complete, the
//! peers are gone, or a stop request has drained for a while; and [`record`], the whole
//! `rig-recorder` process around it (the file, the live view, the summary).
//!
//! Lossless in lockstep (the bus applies backpressure to the plant); in realtime a recorder
//! that falls behind loses the oldest samples, which [`Assembler`] records as `gap` events.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::PathBuf;

use bus::{BusError, Namespace, RigNode, Topic};
use runtime::{Backoff, Clock, MonotonicClock, Pause, Process, StartError};

use crate::assemble::{Assembler, Sink};
use crate::channels::{self, COMMAND, DIAGNOSTICS, OpenTopic, STATE, SampleSource};
use crate::live::{LiveError, LiveView};
use crate::writer::{RecordingWriter, WriteError};

/// After a stop request, or once the peers are gone, the recorder drains this long, then
/// finishes [ns].
pub const LINGER_NS: u64 = 500_000_000;

/// How the recording ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// The final state and every answer to it are recorded.
    Completed,
    /// A stop request, then nothing for [`LINGER_NS`].
    Interrupted,
    /// No state arrived within the peer timeout.
    NoPeers,
    /// The peers went away before the final tick.
    PeersGone,
}

impl Outcome {
    /// The `stop` event's words.
    pub fn reason(self) -> &'static str {
        match self {
            Outcome::Completed => "completed",
            Outcome::Interrupted => "interrupted",
            Outcome::NoPeers => "no state arrived from rig-plant within the peer timeout",
            Outcome::PeersGone => "the plant and controller went away before the final tick",
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum RecorderError {
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error(transparent)]
    Write(#[from] WriteError),
    #[error(transparent)]
    Start(#[from] StartError),
    #[error(transparent)]
    Live(#[from] LiveError),
    #[error("{} on namespace `{namespace}`", Outcome::NoPeers.reason())]
    NoPeers { namespace: Namespace },
    #[error("the recording is incomplete: it ends at tick {last_tick}, {}", Outcome::PeersGone.reason())]
    Incomplete { last_tick: u64 },
}

/// Every topic the recorder reads, opened on the bus, in [`Topic::ALL`] order.
pub fn open(node: &RigNode) -> Result<Vec<Box<dyn OpenTopic>>, BusError> {
    Topic::ALL
        .iter()
        .map(|t| channels::open(node, *t))
        .collect()
}

/// Whether every topic has its publisher.
pub fn publishers_ready(topics: &[Box<dyn OpenTopic>]) -> bool {
    topics.iter().all(|t| t.publishers() >= 1)
}

/// Subscribes to every topic, the plant's state last: the plant starts once it sees that
/// subscriber, and by then the others exist.
///
/// Subscribe only once every publisher exists: a subscriber made earlier connects to a
/// publisher only on a receive after it appeared, and nothing waits for the recorder, so a
/// short lockstep run could end before the recorder first looked.
pub fn subscribe(topics: Vec<Box<dyn OpenTopic>>) -> Result<Vec<Box<dyn SampleSource>>, BusError> {
    let mut sources: Vec<Box<dyn SampleSource>> = Vec::with_capacity(topics.len());
    for topic in topics.into_iter().rev() {
        sources.push(topic.subscribe(bus::ports::MAX_BUFFER)?);
    }
    sources.reverse();
    Ok(sources)
}

/// Options of the loop.
#[derive(Debug, Clone, Copy, Default)]
pub struct Options {
    /// Give up when no state has arrived after this long [ns].
    pub peer_timeout_ns: Option<u64>,
    /// Report progress this often [ns].
    pub progress_every_ns: Option<u64>,
}

/// Records until the run ends; the `stop` event is the caller's to write (with
/// [`Assembler::finish`]) once it knows what else to say.
pub fn run(
    sources: &mut [Box<dyn SampleSource>],
    assembler: &mut Assembler,
    sink: &mut impl Sink,
    clock: &mut impl Clock,
    options: Options,
    stop: &dyn Fn() -> bool,
    progress: &mut dyn FnMut(&Assembler),
) -> Result<Outcome, RecorderError> {
    let mut backoff = Backoff::with_max_sleep(std::time::Duration::from_micros(500));
    let mut idle_since = clock.now_ns();
    let mut next_progress = options.progress_every_ns.map(|e| clock.now_ns() + e);
    let mut polls = 0u64;
    loop {
        let mut got = false;
        for source in sources.iter_mut() {
            while let Some(sample) = source.take()? {
                assembler.sample(&sample, sink)?;
                got = true;
            }
        }
        if assembler.complete() {
            return Ok(Outcome::Completed);
        }
        let now = clock.now_ns();
        if got {
            backoff.reset();
            idle_since = now;
            if let (Some(at), Some(every)) = (next_progress, options.progress_every_ns)
                && now >= at
            {
                progress(assembler);
                next_progress = Some(at + every);
            }
            continue;
        }
        polls += 1;
        let idle = now.saturating_sub(idle_since);
        if polls.is_multiple_of(64) && idle > LINGER_NS {
            if stop() {
                return Ok(Outcome::Interrupted);
            }
            let seen_any = assembler.last_state().is_some();
            if !seen_any && options.peer_timeout_ns.is_some_and(|t| idle > t) {
                return Ok(Outcome::NoPeers);
            }
            if seen_any && sources.iter().all(|s| s.publishers() == 0) {
                return Ok(Outcome::PeersGone);
            }
        }
        backoff.snooze(clock);
    }
}

/// What `rig-recorder` is asked to do beyond its process arguments.
#[derive(Debug, Clone)]
pub struct RecordOptions {
    /// The recording to write (replaced if it exists).
    pub output: PathBuf,
    /// Serve the live view here.
    pub live: Option<SocketAddr>,
    /// Once the recording is finished, keep serving the live view this long, or until a stop
    /// request [ns].
    pub live_linger_ns: u64,
}

/// A finished recording.
#[derive(Debug, Clone)]
pub struct Recorded {
    pub outcome: Outcome,
    /// Messages of `/plant/state`, `/controller/command`, `/controller/diagnostics`.
    pub counts: [u32; 3],
    pub gaps: u64,
    pub faults: u64,
    pub last_tick: u64,
    pub namespace: Namespace,
    pub output: PathBuf,
}

impl Recorded {
    /// The recorder's last line.
    pub fn summary(&self) -> String {
        let [states, commands, diagnostics] = self.counts;
        format!(
            "{}: {states} states, {commands} commands, {diagnostics} diagnostics, {} gaps, {} faults -> {}",
            self.outcome.reason(),
            self.gaps,
            self.faults,
            self.output.display()
        )
    }

    /// A run without peers, or one they left early, is an error once its file is finished.
    pub fn check(&self) -> Result<(), RecorderError> {
        match self.outcome {
            Outcome::NoPeers => Err(RecorderError::NoPeers {
                namespace: self.namespace.clone(),
            }),
            Outcome::PeersGone => Err(RecorderError::Incomplete {
                last_tick: self.last_tick,
            }),
            Outcome::Completed | Outcome::Interrupted => Ok(()),
        }
    }
}

/// The whole recorder process: opens the topics, creates the file, starts the live view, waits
/// for the peers, records until the run ends, finishes the file and lingers for live viewers.
/// `say` gets the lines for the user (progress only when `progress_every_ns` is given).
pub fn record(
    p: &Process,
    options: &RecordOptions,
    progress_every_ns: Option<u64>,
    say: &mut dyn FnMut(&str),
) -> Result<Recorded, RecorderError> {
    let topics = open(&p.node)?;
    let extra = BTreeMap::from([("namespace".to_string(), p.namespace.to_string())]);
    let mut writer = RecordingWriter::create(&options.output, &p.scenario, &extra)?;
    let live = match options.live {
        Some(addr) => {
            let name = format!("hilrig {} ({})", p.scenario.name, p.namespace);
            let view = LiveView::start(addr, &p.scenario, &name)?;
            say(&format!("live view on {} (foxglove.sdk.v1)", view.url()));
            writer.mirror(view.mirror());
            Some(view)
        }
        None => None,
    };
    // Interrupted while waiting, the loop below ends the recording cleanly.
    p.wait_for_peers("rig-plant and rig-controller", || publishers_ready(&topics))?;
    let mut sources = subscribe(topics)?;
    let options_loop = Options {
        peer_timeout_ns: p.peer_timeout.map(|t| t.as_nanos() as u64),
        progress_every_ns,
    };
    let ticks = p.scenario.ticks();
    let mut assembler = Assembler::new();
    let outcome = run(
        &mut sources,
        &mut assembler,
        &mut writer,
        &mut MonotonicClock,
        options_loop,
        &|| p.stopping(),
        &mut |a| {
            if let Some(s) = a.last_state() {
                say(&format!(
                    "tick {}/{ticks}, deadline misses {}, gaps {}",
                    s.tick,
                    s.missed_commands,
                    a.gaps()
                ));
            }
        },
    )?;
    assembler.finish(outcome.reason(), &mut writer)?;
    let counts = [STATE, COMMAND, DIAGNOSTICS].map(|c| writer.count(c));
    writer.finish()?;
    if let Some(view) = live {
        if options.live_linger_ns > 0 && !p.stopping() {
            say(&format!(
                "recording finished; the live view stays on {} for {} s (Ctrl-C ends it)",
                view.url(),
                options.live_linger_ns as f64 / 1e9
            ));
            linger(&mut MonotonicClock, options.live_linger_ns, &|| {
                p.stopping()
            });
        }
        view.stop();
    }
    Ok(Recorded {
        outcome,
        counts,
        gaps: assembler.gaps(),
        faults: assembler.faults(),
        last_tick: assembler.last_state().map_or(0, |s| s.tick),
        namespace: p.namespace.clone(),
        output: options.output.clone(),
    })
}

/// Waits `ns`, or until `stop` holds, looking at it every 50 ms at most.
pub fn linger(clock: &mut impl Clock, ns: u64, stop: &dyn Fn() -> bool) {
    let until = clock.now_ns().saturating_add(ns);
    while !stop() {
        let now = clock.now_ns();
        if now >= until {
            return;
        }
        clock.pause(Pause::Sleep((until - now).min(50_000_000)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::channels::{Sample, Typed};
    use bus::wire::{CommandV2, DiagnosticsV2, PlantStateV1, status};
    use runtime::memory::{Publisher, Topic as MemoryTopic};
    use runtime::{Publish, SimulatedClock};

    #[derive(Default)]
    struct Kept {
        samples: Vec<Sample>,
        events: Vec<(u64, String)>,
    }

    impl Sink for Kept {
        fn sample(&mut self, s: &Sample) -> Result<(), WriteError> {
            self.samples.push(*s);
            Ok(())
        }
        fn event(&mut self, tick: u64, kind: &str, _: String) -> Result<(), WriteError> {
            self.events.push((tick, kind.to_string()));
            Ok(())
        }
    }

    struct Rig {
        states: Publisher<PlantStateV1>,
        commands: Publisher<CommandV2>,
        diagnostics: Publisher<DiagnosticsV2>,
        sources: Vec<Box<dyn SampleSource>>,
    }

    /// In-memory topics with a recorder's sources on them, each holding `capacity` samples.
    fn rig(capacity: usize) -> Rig {
        let (s, c, d) = (MemoryTopic::new(), MemoryTopic::new(), MemoryTopic::new());
        let sources: Vec<Box<dyn SampleSource>> = vec![
            Box::new(Typed::new(s.subscriber(capacity))),
            Box::new(Typed::new(c.subscriber(capacity))),
            Box::new(Typed::new(d.subscriber(capacity))),
        ];
        Rig {
            states: s.publisher(),
            commands: c.publisher(),
            diagnostics: d.publisher(),
            sources,
        }
    }

    fn tick(rig: &mut Rig, k: u64, last: u64) {
        let status = if k == last { status::FINAL } else { 0 };
        rig.states
            .publish(&PlantStateV1 {
                tick: k,
                status,
                ..PlantStateV1::ZERO
            })
            .unwrap();
        rig.commands.publish(&CommandV2::at(k, [0.0; 2])).unwrap();
        rig.diagnostics
            .publish(&DiagnosticsV2 {
                tick: k,
                ..DiagnosticsV2::ZERO
            })
            .unwrap();
    }

    fn record(rig: &mut Rig, options: Options, stop: bool) -> (Outcome, Kept, SimulatedClock) {
        let mut kept = Kept::default();
        let mut assembler = Assembler::new();
        let mut clock = SimulatedClock::default();
        let outcome = run(
            &mut rig.sources,
            &mut assembler,
            &mut kept,
            &mut clock,
            options,
            &|| stop,
            &mut |_| {},
        )
        .unwrap();
        assembler.finish(outcome.reason(), &mut kept).unwrap();
        (outcome, kept, clock)
    }

    #[test]
    fn linger_waits_its_time_or_until_stopped() {
        let mut clock = SimulatedClock::default();
        linger(&mut clock, 2_000_000_000, &|| false);
        assert!(clock.now_ns() >= 2_000_000_000 && clock.now_ns() < 2_050_000_000);
        let at = clock.now_ns();
        linger(&mut clock, 2_000_000_000, &|| true);
        assert_eq!(clock.now_ns(), at);
    }

    #[test]
    fn a_complete_run_records_every_sample_and_ends_completed() {
        let mut r = rig(64);
        for k in 0..=20 {
            tick(&mut r, k, 20);
        }
        let (outcome, kept, _) = record(&mut r, Options::default(), false);
        assert_eq!(outcome, Outcome::Completed);
        assert_eq!(kept.samples.len(), 63);
        assert_eq!(kept.events, [(0, "start".into()), (20, "stop".into())]);
    }

    /// A realtime recorder that fell behind loses the oldest samples of a full subscriber:
    /// they are `gap` events, and the run still completes.
    #[test]
    fn samples_lost_by_a_full_subscriber_are_gaps() {
        let mut r = rig(8);
        for k in 0..=20 {
            tick(&mut r, k, 20);
        }
        let (outcome, kept, _) = record(&mut r, Options::default(), false);
        assert_eq!(outcome, Outcome::Completed);
        let gaps: Vec<u64> = kept
            .events
            .iter()
            .filter(|e| e.1 == "gap")
            .map(|e| e.0)
            .collect();
        assert_eq!(gaps, [13, 13, 13], "each topic lost ticks 0..12");
        assert_eq!(kept.samples.len(), 3 * 8);
    }

    /// Peers that stop before the final tick end the recording after the linger time; with
    /// no state at all the peer timeout does; a stop request ends it as interrupted.
    #[test]
    fn vanished_peers_a_peer_timeout_and_a_stop_request() {
        let mut r = rig(64);
        for k in 0..5 {
            tick(&mut r, k, 100);
        }
        let Rig {
            states,
            commands,
            diagnostics,
            mut sources,
        } = r;
        drop((states, commands, diagnostics));
        let mut kept = Kept::default();
        let mut clock = SimulatedClock::default();
        let outcome = run(
            &mut sources,
            &mut Assembler::new(),
            &mut kept,
            &mut clock,
            Options::default(),
            &|| false,
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(outcome, Outcome::PeersGone);
        assert_eq!(kept.samples.len(), 15);
        assert!(clock.now_ns() > LINGER_NS);

        let mut r = rig(64);
        let options = Options {
            peer_timeout_ns: Some(2_000_000_000),
            ..Options::default()
        };
        let (outcome, _, clock) = record(&mut r, options, false);
        assert_eq!(outcome, Outcome::NoPeers);
        assert!(clock.now_ns() > 2_000_000_000);

        let mut r = rig(64);
        tick(&mut r, 0, 100);
        let (outcome, kept, _) = record(&mut r, Options::default(), true);
        assert_eq!(outcome, Outcome::Interrupted);
        assert_eq!(kept.events.last().unwrap().1, "stop");
    }
}
