//! The recorder's loop: drain every topic, assemble, write, until the run is complete, the
//! peers are gone, or a stop request has drained for a while; and [`linger`], which keeps the
//! live view up after the recording ([`crate::session`] is the process around the loop).
//!
//! Lossless in lockstep: the bus holds the plant (and the controller) back while the recorder's
//! buffer is full, however long the recorder is descheduled, up to the bus's stall limit, past
//! which the plant stops the run with an error naming the recorder. In realtime a recorder that
//! falls behind loses the oldest samples, which [`Assembler`] counts and records as `gap`
//! events. Every record is made from one sample as it arrives: nothing waits for another
//! topic's sample of the same tick, so nothing is ever written half assembled.

use bus::Qos;
use bus::wire::{heartbeat, status};
use bus::{BusError, RigNode, Role};
use runtime::{Backoff, Clock, Pause, PeerEvent, Watch};

use crate::RecorderError;
use crate::assemble::{Assembler, Sink};
use crate::sources::{self, OpenTopic, SampleSource};

/// After a stop request, or once the peers are gone, the recorder drains this long, then
/// finishes [ns].
pub const LINGER_NS: u64 = 500_000_000;

/// In lockstep, the recorder's wait once it has taken every queued sample [ns]: a nap, not a
/// spin. The plant waits while the recorder's buffer is full, so a nap loses nothing, and on two
/// cores a recorder that polls takes the core that the plant or the controller needs next: the
/// lockstep round trip is the run's pace. What queued meanwhile (about 50 ticks at 100 000 ticks
/// a second, far below [`bus::ports::LOCKSTEP_RECORDER_BUFFER`]) is taken in one pass.
pub const LOCKSTEP_NAP_NS: u64 = 500_000;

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
    /// The plant died or stopped responding: no more states will come.
    PlantLost,
}

impl Outcome {
    /// The `stop` event's words.
    pub fn reason(self) -> &'static str {
        match self {
            Outcome::Completed => "completed",
            Outcome::Interrupted => "interrupted",
            Outcome::NoPeers => "no state arrived from rig-plant within the peer timeout",
            Outcome::PeersGone => "the plant and controller went away before the final tick",
            Outcome::PlantLost => "rig-plant was lost before the final tick",
        }
    }
}

/// Every topic the recorder reads, opened on the bus, in [`bus::topics::ALL`] order.
pub fn open(node: &RigNode) -> Result<Vec<Box<dyn OpenTopic>>, BusError> {
    sources::open_all(node)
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
///
/// `buffer` is [`bus::Qos::recorder_buffer`]: in lockstep it bounds how far the plant runs
/// ahead of what is recorded, in realtime how long the recorder may stall before it loses
/// samples.
pub fn subscribe(
    topics: Vec<Box<dyn OpenTopic>>,
    buffer: usize,
) -> Result<Vec<Box<dyn SampleSource>>, BusError> {
    let mut sources: Vec<Box<dyn SampleSource>> = Vec::with_capacity(topics.len());
    for topic in topics.into_iter().rev() {
        sources.push(topic.subscribe(buffer)?);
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
    /// Once the queues are empty, sleep this long instead of backing off from a spin
    /// ([`LOCKSTEP_NAP_NS`] in lockstep, see [`Options::for_qos`]).
    pub nap_ns: Option<u64>,
}

impl Options {
    /// The options of a run of `qos`: a recorder in lockstep naps ([`LOCKSTEP_NAP_NS`]); in
    /// realtime it backs off as every poll loop does, to keep the live view and the heartbeat's
    /// tick close to the plant.
    pub fn for_qos(qos: Qos) -> Self {
        Self {
            nap_ns: (qos == Qos::Lockstep).then_some(LOCKSTEP_NAP_NS),
            ..Self::default()
        }
    }
}

/// Records until the run ends; the `stop` event is the caller's to write (with
/// [`Assembler::finish`]) once it knows what else to say.
///
/// The peers are read every few milliseconds: what happens to them becomes a `peer` event; a
/// lost plant ends the recording (nothing more will come); a lost controller does not (the
/// plant decides: a replacement may take over, or the plant ends the run). A stop request here
/// is passed on to the plant, which ends the run at its next tick.
#[allow(clippy::too_many_arguments)]
pub fn run(
    sources: &mut [Box<dyn SampleSource>],
    assembler: &mut Assembler,
    sink: &mut impl Sink,
    peers: &mut impl Watch,
    clock: &mut impl Clock,
    options: Options,
    stop: &dyn Fn() -> bool,
    progress: &mut dyn FnMut(&Assembler),
) -> Result<Outcome, RecorderError> {
    let mut backoff = Backoff::with_max_sleep(std::time::Duration::from_micros(500));
    let mut idle_since = clock.now_ns();
    let mut next_progress = options.progress_every_ns.map(|e| clock.now_ns() + e);
    let mut polls = 0u64;
    let mut next_look = 0u64;
    let mut stop_passed = false;
    let mut plant_left = false;
    let mut plant_stopped = false;
    loop {
        let now = clock.now_ns();
        if now >= next_look {
            next_look = now + 5_000_000;
            if stop() && !stop_passed {
                stop_passed = true;
                peers.raise(heartbeat::STOP);
            }
            let tick = assembler.last_state().map_or(0, |s| s.tick);
            while let Some(event) = peers.poll(now, tick)? {
                match &event {
                    PeerEvent::Finished { role: Role::Plant } => plant_left = true,
                    PeerEvent::Stop { role: Role::Plant } => plant_stopped = true,
                    _ => {}
                }
                tell(&event, tick, sink)?;
                if matches!(&event, PeerEvent::Lost(l) if l.role == Role::Plant) {
                    // Name every peer that is gone, not only the plant.
                    peers.settle(now);
                    // What the plant sent before it went (its final, aborted state among it)
                    // is still queued: a recorder that fell behind must not drop it.
                    drain(sources, assembler, sink)?;
                    return Ok(Outcome::PlantLost);
                }
            }
        }
        let got = drain_up_to(sources, assembler, sink, PASS)?;
        if assembler.complete() {
            if let Some(last) = assembler.last_state()
                && last.status & status::ABORTED != 0
            {
                hear_the_plant_out(peers, clock, sink, last.tick)?;
            }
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
            if stop() || (plant_left && plant_stopped) {
                return Ok(Outcome::Interrupted);
            }
            if plant_left {
                return Ok(Outcome::PeersGone);
            }
            let seen_any = assembler.last_state().is_some();
            if !seen_any && options.peer_timeout_ns.is_some_and(|t| idle > t) {
                return Ok(Outcome::NoPeers);
            }
            if seen_any && sources.iter().all(|s| s.publishers() == 0) {
                return Ok(Outcome::PeersGone);
            }
        }
        match options.nap_ns {
            Some(ns) => clock.pause(Pause::Sleep(ns)),
            None => backoff.snooze(clock),
        }
    }
}

/// A `peer` event and a line for what happened to a peer, if it is news for the recording.
fn tell(event: &PeerEvent, tick: u64, sink: &mut impl Sink) -> Result<(), RecorderError> {
    let detail = match event {
        PeerEvent::Lost(l) => l.to_string(),
        PeerEvent::Joined { role, pid } if tick > 0 => format!("{role} (pid {pid}) joined"),
        PeerEvent::Stop { role } => format!("{role} asked to stop the run"),
        _ => return Ok(()),
    };
    eprintln!("rig-recorder: {detail} (at tick {tick})");
    sink.event(tick, "peer", detail)?;
    Ok(())
}

/// After the plant's final, aborted state: its goodbye, which says which peer it lost, so that
/// the recording and the recorder's error name the cause even when the plant noticed the loss
/// first (a controller across a cut link falls silent for both at once; whoever times out first
/// decides). Waits [`LINGER_NS`] at most: a plant that leaves says goodbye at once.
fn hear_the_plant_out(
    peers: &mut impl Watch,
    clock: &mut impl Clock,
    sink: &mut impl Sink,
    tick: u64,
) -> Result<(), RecorderError> {
    let until = clock.now_ns().saturating_add(LINGER_NS);
    loop {
        let now = clock.now_ns();
        // Read before the news: a loss is known no later than its event is queued.
        let lost = peers.is_lost(Role::Plant);
        while let Some(event) = peers.poll(now, tick)? {
            tell(&event, tick, sink)?;
            if matches!(&event, PeerEvent::Finished { role: Role::Plant }) {
                return Ok(());
            }
        }
        if lost || now >= until {
            return Ok(());
        }
        clock.pause(Pause::Sleep(5_000_000));
    }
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

/// Takes every queued sample of every source into the assembler; true when there was any.
fn drain(
    sources: &mut [Box<dyn SampleSource>],
    assembler: &mut Assembler,
    sink: &mut impl Sink,
) -> Result<bool, RecorderError> {
    drain_up_to(sources, assembler, sink, usize::MAX)
}

/// Samples of one source taken per pass of the loop at most: a plant in lockstep refills what
/// the recorder takes, so a pass without a bound could last the whole run, and the recorder
/// would neither tell its tick in its heartbeat nor look at its peers.
const PASS: usize = 64;

/// [`drain`], at most `most` samples of each source.
fn drain_up_to(
    sources: &mut [Box<dyn SampleSource>],
    assembler: &mut Assembler,
    sink: &mut impl Sink,
    most: usize,
) -> Result<bool, RecorderError> {
    let mut got = false;
    for source in sources.iter_mut() {
        for _ in 0..most {
            let Some(sample) = source.take()? else {
                break;
            };
            assembler.sample(&sample, sink)?;
            got = true;
        }
    }
    Ok(got)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sources::Typed;
    use bus::wire::status;
    use recording::RecordingError;
    use recording::channels::Sample;
    use runtime::memory::{Publisher, Topic as MemoryTopic};
    use runtime::{Publish, SimulatedClock};

    #[derive(Default)]
    struct Kept {
        samples: Vec<Sample>,
        events: Vec<(u64, String)>,
    }

    impl Sink for Kept {
        fn sample(&mut self, s: &Sample) -> Result<(), RecordingError> {
            self.samples.push(*s);
            Ok(())
        }
        fn event(&mut self, tick: u64, kind: &str, _: String) -> Result<(), RecordingError> {
            self.events.push((tick, kind.to_string()));
            Ok(())
        }
    }

    /// In-memory topics, one per bus topic, with a recorder's sources on them.
    struct Rig {
        publishers: Vec<(bus::TopicName, Publisher<Sample>)>,
        sources: Vec<Box<dyn SampleSource>>,
    }

    /// Every source holds `capacity` samples.
    fn rig(capacity: usize) -> Rig {
        let mut rig = Rig {
            publishers: Vec::new(),
            sources: Vec::new(),
        };
        for topic in bus::topics::ALL {
            let t = MemoryTopic::<Sample>::new();
            rig.sources
                .push(Box::new(Typed::new(t.subscriber(capacity))));
            rig.publishers.push((topic, t.publisher()));
        }
        rig
    }

    /// Every topic's sample of tick `k`; the state is final at `last`.
    fn tick(rig: &mut Rig, k: u64, last: u64) {
        for (topic, publisher) in &mut rig.publishers {
            let mut sample = Sample::at_tick(*topic, k).unwrap();
            if let Sample::State(s) = &mut sample
                && k == last
            {
                s.status = status::FINAL;
            }
            publisher.publish(&sample).unwrap();
        }
    }

    const TOPICS: usize = bus::topics::ALL.len();

    fn record(rig: &mut Rig, options: Options, stop: bool) -> (Outcome, Kept, SimulatedClock) {
        let mut kept = Kept::default();
        let mut assembler = Assembler::new();
        let mut clock = SimulatedClock::default();
        let outcome = run(
            &mut rig.sources,
            &mut assembler,
            &mut kept,
            &mut runtime::Alone,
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
        assert_eq!(kept.samples.len(), 21 * TOPICS);
        assert_eq!(kept.events, [(0, "start".into()), (20, "stop".into())]);
    }

    /// A lockstep recorder waits for samples by napping, never by spinning or yielding, and
    /// still takes every sample; a realtime one backs off from a spin.
    #[test]
    fn a_lockstep_recorder_naps_between_passes_and_records_everything() {
        struct Pauses(SimulatedClock, Vec<Pause>);
        impl Clock for Pauses {
            fn now_ns(&self) -> u64 {
                self.0.now_ns()
            }
            fn pause(&mut self, pause: Pause) {
                self.1.push(pause);
                self.0.pause(pause);
            }
        }
        for (qos, naps) in [(Qos::Lockstep, true), (Qos::Realtime, false)] {
            let mut r = rig(64);
            for k in 0..10 {
                tick(&mut r, k, u64::MAX);
            }
            r.publishers.clear();
            let mut clock = Pauses(SimulatedClock::default(), Vec::new());
            let mut kept = Kept::default();
            let mut assembler = Assembler::new();
            let options = Options {
                peer_timeout_ns: Some(20_000_000),
                ..Options::for_qos(qos)
            };
            let outcome = run(
                &mut r.sources,
                &mut assembler,
                &mut kept,
                &mut runtime::Alone,
                &mut clock,
                options,
                &|| false,
                &mut |_| {},
            )
            .unwrap();
            // States came, then the publishers went: the recorder waits until it lingered, and
            // keeps every sample it was given.
            assert_eq!(kept.samples.len(), 10 * TOPICS, "{qos:?}");
            assert_eq!(outcome, Outcome::PeersGone, "{qos:?}");
            let nap = Pause::Sleep(LOCKSTEP_NAP_NS);
            assert!(!clock.1.is_empty());
            assert_eq!(
                clock.1.iter().all(|p| *p == nap),
                naps,
                "{qos:?}: {:?}",
                &clock.1[..clock.1.len().min(4)]
            );
        }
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
        assert_eq!(gaps, vec![13; TOPICS], "each topic lost ticks 0..12");
        assert_eq!(kept.samples.len(), 8 * TOPICS);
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
            publishers,
            mut sources,
        } = r;
        drop(publishers);
        let mut kept = Kept::default();
        let mut clock = SimulatedClock::default();
        let outcome = run(
            &mut sources,
            &mut Assembler::new(),
            &mut kept,
            &mut runtime::Alone,
            &mut clock,
            Options::default(),
            &|| false,
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(outcome, Outcome::PeersGone);
        assert_eq!(kept.samples.len(), 5 * TOPICS);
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

    /// A plant that gives up at `ns`: its goodbye names the lost controller.
    struct GoodbyeAt {
        ns: u64,
        said: bool,
    }
    impl Watch for GoodbyeAt {
        fn poll(&mut self, now_ns: u64, _: u64) -> Result<Option<PeerEvent>, BusError> {
            if self.said || now_ns < self.ns {
                return Ok(None);
            }
            self.said = true;
            Ok(Some(PeerEvent::Lost(runtime::LostPeer {
                role: Role::Plant,
                pid: Some(7),
                tick: Some(5),
                loss: runtime::peers::Loss::Aborted {
                    cause: Some(Role::Controller),
                },
                noticed_ns: now_ns,
            })))
        }
        fn raise(&mut self, _: u32) {}
        fn is_lost(&self, role: Role) -> bool {
            self.said && role == Role::Plant
        }
        fn is_ready(&self, _: Role) -> bool {
            true
        }
        fn losses(&self) -> Vec<runtime::LostPeer> {
            Vec::new()
        }
        fn timeout_ns(&self) -> u64 {
            1_000_000_000
        }
    }

    /// A plant that gives up announces it after its last samples: the recorder, however far
    /// behind, records every one of them before it ends the recording.
    #[test]
    fn samples_queued_when_the_plant_is_lost_are_recorded() {
        let mut r = rig(64);
        for k in 0..10 {
            tick(&mut r, k, 100);
        }
        let mut kept = Kept::default();
        let outcome = run(
            &mut r.sources,
            &mut Assembler::new(),
            &mut kept,
            &mut GoodbyeAt { ns: 0, said: false },
            &mut SimulatedClock::default(),
            Options::default(),
            &|| false,
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(outcome, Outcome::PlantLost);
        assert_eq!(kept.samples.len(), 10 * TOPICS);
    }

    /// The plant ends the run with an aborted state and says why in its goodbye, which comes
    /// after that state: the recorder waits for it (at most [`LINGER_NS`]), so that the
    /// recording names the cause; a goodbye that never comes does not hold it longer.
    #[test]
    fn after_an_aborted_final_state_the_recorder_hears_the_plant_out() {
        for (goodbye_ns, heard) in [(40_000_000, true), (u64::MAX, false)] {
            let mut r = rig(64);
            for k in 0..5 {
                tick(&mut r, k, 100);
            }
            let mut aborted = Sample::at_tick(bus::PLANT_STATE.name(), 5).unwrap();
            if let Sample::State(s) = &mut aborted {
                s.status = status::FINAL | status::ABORTED;
            }
            r.publishers[0].1.publish(&aborted).unwrap();
            let mut kept = Kept::default();
            let mut clock = SimulatedClock::default();
            let mut watch = GoodbyeAt {
                ns: goodbye_ns,
                said: false,
            };
            let outcome = run(
                &mut r.sources,
                &mut Assembler::new(),
                &mut kept,
                &mut watch,
                &mut clock,
                Options::default(),
                &|| false,
                &mut |_| {},
            )
            .unwrap();
            assert_eq!(outcome, Outcome::Completed);
            let peer = kept.events.iter().find(|(_, kind)| kind == "peer");
            assert_eq!(peer.is_some(), heard, "{:?}", kept.events);
            if heard {
                assert_eq!(peer.unwrap().0, 5);
                assert!(clock.now_ns() < LINGER_NS, "{}", clock.now_ns());
            } else {
                assert!(clock.now_ns() >= LINGER_NS, "{}", clock.now_ns());
            }
        }
    }
}
