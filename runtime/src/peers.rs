//! Peers that know about each other: every process of a rig publishes a heartbeat a few times
//! a second and reads its two peers' heartbeats. From them it learns, without spinning and
//! without touching the hot path of a tick:
//!
//! * who is there, with which pid, and whether it is ready for tick 0;
//! * a stop request from any process (Ctrl-C or SIGTERM in any terminal);
//! * the scenario each runs: a heartbeat carries the scenario's hash, and on a difference the
//!   peer's published scenario names the first differing key;
//! * liveness: a heartbeat overdue by [`SUSPECT_NS`] triggers a check of the peer's node (a
//!   SIGKILLed process's node is dead at once, although iceoryx2 keeps its ports registered);
//!   a peer whose node is still alive but whose heartbeat is overdue by the peer timeout has
//!   frozen (SIGSTOP) or hung.
//!
//! A heartbeat publish allocates once inside iceoryx2 0.10 (an `Rc` per sample); at
//! [`BEAT_NS`] that is ten allocations a second, off the per-tick path. Reading heartbeats does
//! not allocate. The node check scans the system's nodes (a fraction of a millisecond) and
//! runs only for an overdue peer.

use core::fmt;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use bus::ports::{Owner, RigPublisher, RigSubscriber, RigTopic};
use bus::wire::{HeartbeatV1, NO_COMMAND, ScenarioV1, heartbeat};
use bus::{BusError, RigNode, Role};
use scenario::Scenario;

/// How often a process publishes its heartbeat [ns].
pub const BEAT_NS: u64 = 100_000_000;
/// A heartbeat this overdue makes the process check whether the peer's node died [ns].
pub const SUSPECT_NS: u64 = 3 * BEAT_NS;
/// Default of `--peer-timeout` [s].
pub const DEFAULT_PEER_TIMEOUT: f64 = 3.0;

/// How a peer was lost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Loss {
    /// Its process is gone (killed, crashed) without saying goodbye.
    Died,
    /// Its node is alive, but no heartbeat came for this long: frozen or hung [ns].
    Silent { ns: u64 },
    /// It gave up on the run because this peer of its was lost.
    Aborted { cause: Option<Role> },
    /// It refused to run (another scenario).
    Refused,
}

/// A lost peer, for the messages: which, its pid, the last tick it reported, how.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LostPeer {
    pub role: Role,
    pub pid: Option<u32>,
    /// The newest tick it reported handling (`None` before its first).
    pub tick: Option<u64>,
    pub loss: Loss,
    /// When it was noticed [ns, monotonic clock].
    pub noticed_ns: u64,
}

impl fmt::Display for LostPeer {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.role)?;
        if let Some(pid) = self.pid {
            write!(f, " (pid {pid})")?;
        }
        match self.loss {
            Loss::Died => write!(f, " died")?,
            Loss::Silent { ns } => write!(
                f,
                " stopped responding (no heartbeat for {:.1} s)",
                ns as f64 * 1e-9
            )?,
            Loss::Aborted { cause: None } => write!(f, " gave up")?,
            Loss::Aborted { cause: Some(c) } => write!(f, " gave up ({c} was lost)")?,
            Loss::Refused => write!(f, " refused the scenario")?,
        }
        match self.tick {
            Some(t) => write!(f, " after tick {t}"),
            None => write!(f, " before the first tick"),
        }
    }
}

/// What a process learns about its peers, one piece at a time.
#[derive(Debug, Clone, PartialEq)]
pub enum PeerEvent {
    /// A peer appeared (again: a replacement after a loss).
    Joined {
        role: Role,
        pid: u32,
    },
    /// A peer asked to stop the run.
    Stop {
        role: Role,
    },
    /// A peer finished its part and left.
    Finished {
        role: Role,
    },
    Lost(LostPeer),
    /// A peer runs another scenario: the first key that differs, with both values.
    Mismatch {
        role: Role,
        pid: u32,
        key: String,
        mine: String,
        theirs: String,
    },
}

/// Peers as a process loop sees them; tests use [`Alone`] or their own scripts.
pub trait Watch {
    /// Publishes this process's heartbeat when due (at once after [`Watch::raise`]) and
    /// returns the next news of its peers, if any. Call it once per tick or per wake-up.
    fn poll(&mut self, now_ns: u64, tick: u64) -> Result<Option<PeerEvent>, BusError>;
    /// Sets heartbeat flags ([`bus::wire::heartbeat`]); published at the next poll.
    fn raise(&mut self, flags: u32);
    /// Whether `role` is known lost (and not replaced since).
    fn is_lost(&self, role: Role) -> bool;
    /// Whether `role` has said it is ready for tick 0.
    fn is_ready(&self, role: Role) -> bool;
    /// Every peer lost during the run, earliest first, except that a peer another one gave up
    /// over comes before it: the first is the cause.
    fn losses(&self) -> Vec<LostPeer>;
    /// The peer timeout [ns].
    fn timeout_ns(&self) -> u64;
    /// Checks at once whether any peer whose heartbeat is overdue has died, so that the
    /// losses name every peer that is gone (call before reporting a loss).
    fn settle(&mut self, now_ns: u64) {
        let _ = now_ns;
    }
}

/// No peers at all: nothing ever happens (loop tests that are not about peers).
#[derive(Debug, Default, Clone, Copy)]
pub struct Alone;

impl Watch for Alone {
    fn poll(&mut self, _: u64, _: u64) -> Result<Option<PeerEvent>, BusError> {
        Ok(None)
    }
    fn raise(&mut self, _: u32) {}
    fn is_lost(&self, _: Role) -> bool {
        false
    }
    fn is_ready(&self, _: Role) -> bool {
        true
    }
    fn losses(&self) -> Vec<LostPeer> {
        Vec::new()
    }
    fn timeout_ns(&self) -> u64 {
        (DEFAULT_PEER_TIMEOUT * 1e9) as u64
    }
}

impl<W: Watch + ?Sized> Watch for &mut W {
    fn poll(&mut self, now_ns: u64, tick: u64) -> Result<Option<PeerEvent>, BusError> {
        (**self).poll(now_ns, tick)
    }
    fn raise(&mut self, flags: u32) {
        (**self).raise(flags)
    }
    fn is_lost(&self, role: Role) -> bool {
        (**self).is_lost(role)
    }
    fn is_ready(&self, role: Role) -> bool {
        (**self).is_ready(role)
    }
    fn losses(&self) -> Vec<LostPeer> {
        (**self).losses()
    }
    fn timeout_ns(&self) -> u64 {
        (**self).timeout_ns()
    }
    fn settle(&mut self, now_ns: u64) {
        (**self).settle(now_ns)
    }
}

#[derive(Debug)]
struct Peer {
    role: Role,
    heartbeats: RigSubscriber<HeartbeatV1>,
    topic: RigTopic<HeartbeatV1>,
    scenario: Option<RigSubscriber<ScenarioV1>>,
    scenario_topic: RigTopic<ScenarioV1>,
    last: Option<HeartbeatV1>,
    last_ns: u64,
    checked_ns: u64,
    lost: Option<LostPeer>,
    finished: bool,
    stop_seen: bool,
    mismatch: bool,
    /// Its joining was reported.
    announced: bool,
}

/// This process's heartbeat and its view of its two peers, over iceoryx2.
#[derive(Debug)]
pub struct Peers {
    me: Role,
    hash: u64,
    pid: u32,
    timeout_ns: u64,
    scenario: Scenario,
    beat: RigPublisher<HeartbeatV1>,
    blob: RigPublisher<ScenarioV1>,
    flags: u32,
    published_flags: Option<u32>,
    sequence: u64,
    /// The newest tick reported by this process's loop.
    tick: u64,
    next_beat_ns: u64,
    peers: [Peer; 2],
    losses: Vec<LostPeer>,
}

impl Peers {
    /// Claims `me` on the namespace (a second process of the same role is refused with
    /// [`BusError::RoleTaken`]), publishes the scenario and subscribes to the peers.
    pub fn join(
        node: &RigNode,
        me: Role,
        scenario: &Scenario,
        timeout_ns: u64,
    ) -> Result<Self, BusError> {
        let own = node.heartbeat(me)?;
        let never = Arc::new(AtomicBool::new(false));
        let beat = own.publisher(never.clone()).map_err(|e| match e {
            BusError::NamespaceInUse { namespace, .. } => BusError::RoleTaken {
                namespace,
                role: me,
                pid: last_pid(&own),
            },
            e => e,
        })?;
        let blob = node.scenario(me)?.publisher(never)?;
        let toml = scenario.to_toml();
        let hash = scenario.hash();
        bus::ports::publish(&blob, ScenarioV1::new(hash, &toml))?;
        let peer = |role: Role| -> Result<Peer, BusError> {
            let topic = node.heartbeat(role)?;
            Ok(Peer {
                role,
                heartbeats: topic.subscriber(4)?,
                topic,
                scenario: None,
                scenario_topic: node.scenario(role)?,
                last: None,
                last_ns: 0,
                checked_ns: 0,
                lost: None,
                finished: false,
                stop_seen: false,
                mismatch: false,
                announced: false,
            })
        };
        let [a, b] = me.peers();
        Ok(Self {
            me,
            hash,
            pid: std::process::id(),
            timeout_ns,
            scenario: scenario.clone(),
            beat,
            blob,
            flags: 0,
            published_flags: None,
            sequence: 0,
            tick: NO_COMMAND,
            next_beat_ns: 0,
            peers: [peer(a)?, peer(b)?],
            losses: Vec::with_capacity(4),
        })
    }

    pub fn me(&self) -> Role {
        self.me
    }

    /// How many peers were lost so far ([`Watch::losses`] without the copy).
    pub fn loss_count(&self) -> usize {
        self.losses.len()
    }

    /// The peer's last heartbeat, if any.
    pub fn last(&self, role: Role) -> Option<&HeartbeatV1> {
        self.peers.iter().find(|p| p.role == role)?.last.as_ref()
    }

    /// Whether both peers have been seen running this scenario.
    pub fn all_present(&self) -> bool {
        self.peers
            .iter()
            .all(|p| p.last.is_some_and(|h| h.scenario_hash == self.hash) && p.lost.is_none())
    }

    fn lose(&mut self, i: usize, loss: Loss, now_ns: u64) -> PeerEvent {
        let p = &mut self.peers[i];
        let lost = LostPeer {
            role: p.role,
            pid: p.last.map(|h| h.pid),
            tick: p
                .last
                .and_then(|h| (h.tick != NO_COMMAND).then_some(h.tick)),
            loss,
            noticed_ns: now_ns,
        };
        p.lost = Some(lost);
        record_loss(&mut self.losses, lost);
        PeerEvent::Lost(lost)
    }

    fn receive(&mut self, i: usize, now_ns: u64) -> Result<Option<PeerEvent>, BusError> {
        while let Some(h) = bus::ports::take(&self.peers[i].heartbeats)? {
            let p = &mut self.peers[i];
            let replaced = p.last.is_some_and(|l| l.pid != h.pid);
            if replaced && p.lost.is_none() && !p.finished {
                // A replacement claimed the role before the old one was found dead: the old
                // process is gone (its single slot was freed). Report that first.
                let event = self.lose(i, Loss::Died, now_ns);
                let p = &mut self.peers[i];
                p.last = Some(h);
                p.last_ns = now_ns;
                p.lost = None;
                p.finished = false;
                p.stop_seen = false;
                p.mismatch = false;
                p.scenario = None;
                p.announced = false;
                return Ok(Some(event));
            }
            if p.last.is_none_or(|l| l.pid != h.pid) {
                // A new process in this role (the first, or a replacement).
                p.lost = None;
                p.finished = false;
                p.stop_seen = false;
                p.mismatch = false;
                p.scenario = None;
                p.announced = false;
            }
            p.last = Some(h);
            p.last_ns = now_ns;
        }
        let hash = self.hash;
        let p = &mut self.peers[i];
        let Some(h) = p.last else { return Ok(None) };
        if !p.announced {
            p.announced = true;
            return Ok(Some(PeerEvent::Joined {
                role: p.role,
                pid: h.pid,
            }));
        }
        if h.flags & heartbeat::STOP != 0 && !p.stop_seen {
            p.stop_seen = true;
            return Ok(Some(PeerEvent::Stop { role: p.role }));
        }
        if h.flags & heartbeat::FINISHED != 0 && !p.finished {
            p.finished = true;
            return Ok(Some(PeerEvent::Finished { role: p.role }));
        }
        // A refusal over another scenario: name the key first (compare), if it can be. That
        // is the peer's own scenario, or, when it runs mine, the third one's: whichever of
        // us two read the third's scenario first refuses, and the other names the same key
        // (the third may not have been heard yet: it is why a peer on mine refuses).
        let refused = h.flags & heartbeat::REFUSED != 0;
        let third_differs = {
            let other = &self.peers[1 - i];
            other.lost.is_none()
                && !other.mismatch
                && other.last.is_none_or(|o| o.scenario_hash != hash)
        };
        let p = &mut self.peers[i];
        let refused_over_scenario =
            refused && ((h.scenario_hash != hash && !p.mismatch) || third_differs);
        if h.flags & (heartbeat::ABORTED | heartbeat::REFUSED) != 0
            && p.lost.is_none()
            && !refused_over_scenario
        {
            let loss = if h.flags & heartbeat::REFUSED != 0 {
                Loss::Refused
            } else {
                let cause = Role::ALL
                    .into_iter()
                    .enumerate()
                    .find(|(i, _)| h.flags & (heartbeat::CAUSE << i) != 0)
                    .map(|(_, r)| r);
                Loss::Aborted { cause }
            };
            return Ok(Some(self.lose(i, loss, now_ns)));
        }
        Ok(None)
    }

    /// A peer that runs another scenario: its published scenario names the key.
    fn compare(&mut self, i: usize) -> Result<Option<PeerEvent>, BusError> {
        let p = &mut self.peers[i];
        let Some(h) = p.last else { return Ok(None) };
        if h.scenario_hash == self.hash || p.mismatch {
            return Ok(None);
        }
        if p.scenario.is_none() {
            p.scenario = Some(p.scenario_topic.subscriber(4)?);
        }
        let Some(sub) = &p.scenario else {
            return Ok(None);
        };
        let mut newest = None;
        while let Some(s) = bus::ports::take(sub)? {
            newest = Some(s);
        }
        let Some(theirs) = newest.filter(|s| s.hash == h.scenario_hash) else {
            return Ok(None); // not delivered yet: its publisher connects at its next beat
        };
        p.mismatch = true;
        let (key, mine, theirs) = theirs
            .toml()
            .and_then(|t| Scenario::from_toml(t, p.role.name()).ok())
            .and_then(|t| self.scenario.first_difference(&t))
            .unwrap_or_else(|| {
                (
                    "(the scenario hash)".into(),
                    format!("{:016x}", self.hash),
                    format!("{:016x}", h.scenario_hash),
                )
            });
        Ok(Some(PeerEvent::Mismatch {
            role: p.role,
            pid: h.pid,
            key,
            mine,
            theirs,
        }))
    }

    fn check(&mut self, i: usize, now_ns: u64) -> Option<PeerEvent> {
        let p = &mut self.peers[i];
        if p.last.is_none() || p.lost.is_some() || p.finished {
            return None;
        }
        let silent = now_ns.saturating_sub(p.last_ns);
        if silent > SUSPECT_NS && now_ns.saturating_sub(p.checked_ns) > SUSPECT_NS {
            p.checked_ns = now_ns;
            match p.topic.owner() {
                Owner::Alive => {}
                Owner::Dead | Owner::None => {
                    // Free its slot so that a replacement can claim the role.
                    p.topic.cleanup_dead();
                    p.scenario_topic.cleanup_dead();
                    let refused = p.last.is_some_and(|h| h.flags & heartbeat::REFUSED != 0);
                    let loss = if refused { Loss::Refused } else { Loss::Died };
                    return Some(self.lose(i, loss, now_ns));
                }
            }
        }
        if silent > self.timeout_ns {
            return Some(self.lose(i, Loss::Silent { ns: silent }, now_ns));
        }
        None
    }

    fn beat(&mut self, now_ns: u64, tick: u64) -> Result<(), BusError> {
        // The first tick is told at once: a lockstep run passes thousands of ticks in a beat's
        // time, and a peer lost before its next beat would be named as lost before its first.
        let first = self.tick == NO_COMMAND && tick != NO_COMMAND;
        if tick != NO_COMMAND {
            self.tick = tick;
        }
        let tick = self.tick;
        if now_ns < self.next_beat_ns && self.published_flags == Some(self.flags) && !first {
            return Ok(());
        }
        self.sequence += 1;
        bus::ports::publish(
            &self.beat,
            HeartbeatV1 {
                sequence: self.sequence,
                tick,
                sent_ns: now_ns,
                scenario_hash: self.hash,
                pid: self.pid,
                flags: self.flags,
            },
        )?;
        // Delivers the scenario (history) to peers that subscribed since.
        bus::ports::connect(&self.blob)?;
        self.published_flags = Some(self.flags);
        self.next_beat_ns = now_ns.saturating_add(BEAT_NS);
        Ok(())
    }
}

impl Watch for Peers {
    fn poll(&mut self, now_ns: u64, tick: u64) -> Result<Option<PeerEvent>, BusError> {
        self.beat(now_ns, tick)?;
        // The peer silent the longest first: when two are lost at once (one froze and held
        // the other back), the first named is the cause.
        let order = if self.peers[1].last.is_some()
            && (self.peers[0].last.is_none() || self.peers[1].last_ns < self.peers[0].last_ns)
        {
            [1, 0]
        } else {
            [0, 1]
        };
        for i in order {
            if let Some(e) = self.receive(i, now_ns)? {
                return Ok(Some(e));
            }
            if let Some(e) = self.compare(i)? {
                return Ok(Some(e));
            }
            if let Some(e) = self.check(i, now_ns) {
                return Ok(Some(e));
            }
        }
        Ok(None)
    }

    fn raise(&mut self, flags: u32) {
        if flags & heartbeat::ABORTED != 0
            && let Some(first) = self.losses.first()
            && let Some(i) = Role::ALL.iter().position(|r| *r == first.role)
        {
            self.flags |= heartbeat::CAUSE << i;
        }
        self.flags |= flags;
    }

    fn settle(&mut self, now_ns: u64) {
        for i in 0..2 {
            let p = &mut self.peers[i];
            if p.last.is_some()
                && p.lost.is_none()
                && !p.finished
                && now_ns.saturating_sub(p.last_ns) > BEAT_NS + BEAT_NS / 2
                && matches!(p.topic.owner(), Owner::Dead | Owner::None)
            {
                p.topic.cleanup_dead();
                let _ = self.lose(i, Loss::Died, now_ns);
            }
        }
    }

    fn is_lost(&self, role: Role) -> bool {
        self.peers
            .iter()
            .any(|p| p.role == role && p.lost.is_some())
    }

    fn is_ready(&self, role: Role) -> bool {
        self.peers.iter().any(|p| {
            p.role == role
                && p.lost.is_none()
                && p.last.is_some_and(|h| h.flags & heartbeat::READY != 0)
        })
    }

    fn losses(&self) -> Vec<LostPeer> {
        self.losses.clone()
    }

    fn timeout_ns(&self) -> u64 {
        self.timeout_ns
    }
}

/// Adds a loss to those of the run, earliest last, but before a peer's that gave up over this
/// one: both peers may lose a frozen third within a poll of each other, and whichever noticed
/// it first says goodbye naming it, so its goodbye can come before the loss it names.
fn record_loss(losses: &mut Vec<LostPeer>, lost: LostPeer) {
    let at = losses
        .iter()
        .position(|l| matches!(l.loss, Loss::Aborted { cause: Some(c) } if c == lost.role))
        .unwrap_or(losses.len());
    losses.insert(at, lost);
}

/// The pid in the last heartbeat of a role, to name the process holding it.
fn last_pid(topic: &RigTopic<HeartbeatV1>) -> Option<u32> {
    let sub = topic.subscriber(4).ok()?;
    // History reaches a new subscriber when the publisher next beats: wait up to two beats.
    for _ in 0..25 {
        if let Ok(Some(h)) = bus::ports::take(&sub) {
            return Some(h.pid);
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::monotonic_ns;
    use bus::{Namespace, Qos};

    fn lost(role: Role, loss: Loss, noticed_ns: u64) -> LostPeer {
        LostPeer {
            role,
            pid: Some(7),
            tick: Some(5154),
            loss,
            noticed_ns,
        }
    }

    #[test]
    fn a_peer_another_gave_up_over_is_named_first_whenever_it_was_noticed() {
        let recorder = lost(Role::Recorder, Loss::Silent { ns: 2_000_000_000 }, 2);
        let plant = lost(
            Role::Plant,
            Loss::Aborted {
                cause: Some(Role::Recorder),
            },
            1,
        );
        // The plant's goodbye came first, then this process lost the recorder itself.
        let mut losses = Vec::new();
        record_loss(&mut losses, plant);
        record_loss(&mut losses, recorder);
        assert_eq!(losses, vec![recorder, plant]);
        let text: Vec<String> = losses.iter().map(|l| l.to_string()).collect();
        assert!(
            text.join("; ")
                .starts_with("rig-recorder (pid 7) stopped responding"),
            "{text:?}"
        );
        // Otherwise the earliest first.
        let controller = lost(Role::Controller, Loss::Died, 3);
        let mut losses = Vec::new();
        record_loss(&mut losses, recorder);
        record_loss(&mut losses, controller);
        assert_eq!(losses, vec![recorder, controller]);
        let mut losses = Vec::new();
        record_loss(&mut losses, plant);
        record_loss(&mut losses, controller);
        assert_eq!(losses, vec![plant, controller]);
    }

    fn node(ns: &Namespace, name: &str) -> RigNode {
        RigNode::new(ns, name, Qos::Lockstep).unwrap()
    }

    fn namespace(tag: &str) -> Namespace {
        Namespace::new(&format!("t-peers-{tag}-{}", std::process::id())).unwrap()
    }

    /// Polls `p` until `f` accepts an event, at most `limit` polls of 10 ms.
    fn until(
        p: &mut Peers,
        others: &mut [&mut Peers],
        limit: u32,
        f: impl Fn(&PeerEvent) -> bool,
    ) -> PeerEvent {
        for _ in 0..limit {
            for o in others.iter_mut() {
                while o.poll(monotonic_ns(), 0).unwrap().is_some() {}
            }
            while let Some(e) = p.poll(monotonic_ns(), 7).unwrap() {
                if f(&e) {
                    return e;
                }
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        panic!("no such event within {limit} polls");
    }

    #[test]
    fn peers_see_each_other_stop_requests_and_a_frozen_peer() {
        let ns = namespace("see");
        let s = Scenario::default();
        let (n1, n2, n3) = (node(&ns, "a"), node(&ns, "b"), node(&ns, "c"));
        let mut plant = Peers::join(&n1, Role::Plant, &s, 400_000_000).unwrap();
        let mut controller = Peers::join(&n2, Role::Controller, &s, 400_000_000).unwrap();
        let mut recorder = Peers::join(&n3, Role::Recorder, &s, 400_000_000).unwrap();
        let e = until(
            &mut plant,
            &mut [&mut controller, &mut recorder],
            100,
            |e| {
                matches!(
                    e,
                    PeerEvent::Joined {
                        role: Role::Recorder,
                        ..
                    }
                )
            },
        );
        assert_eq!(
            e,
            PeerEvent::Joined {
                role: Role::Recorder,
                pid: std::process::id()
            }
        );
        assert!(plant.all_present());
        recorder.raise(heartbeat::STOP | heartbeat::READY);
        until(
            &mut plant,
            &mut [&mut controller, &mut recorder],
            100,
            |e| {
                *e == PeerEvent::Stop {
                    role: Role::Recorder,
                }
            },
        );
        assert!(plant.is_ready(Role::Recorder) && !plant.is_ready(Role::Controller));
        // The controller stops beating (frozen): its node is alive, so only the timeout
        // tells, and the message says so.
        let e = until(&mut plant, &mut [&mut recorder], 200, |e| {
            matches!(e, PeerEvent::Lost(_))
        });
        let PeerEvent::Lost(lost) = e else {
            unreachable!()
        };
        assert_eq!(lost.role, Role::Controller);
        assert!(matches!(lost.loss, Loss::Silent { ns } if ns > 400_000_000));
        let text = lost.to_string();
        assert!(
            text.starts_with("rig-controller (pid ") && text.contains("stopped responding"),
            "{text}"
        );
        assert!(plant.is_lost(Role::Controller));
    }

    #[test]
    fn a_second_process_of_a_role_is_refused_naming_the_first() {
        let ns = namespace("role");
        let s = Scenario::default();
        let (n1, n2) = (node(&ns, "a"), node(&ns, "b"));
        let mut first = Peers::join(&n1, Role::Recorder, &s, 1_000_000_000).unwrap();
        first.poll(monotonic_ns(), 0).unwrap();
        // The first keeps beating from another thread-free loop: beat once more meanwhile.
        let e = Peers::join(&n2, Role::Recorder, &s, 1_000_000_000).unwrap_err();
        let text = e.to_string();
        assert!(matches!(e, BusError::RoleTaken { .. }), "{text}");
        assert!(
            text.contains("already has a rig-recorder") && text.contains(ns.as_str()),
            "{text}"
        );
    }

    #[test]
    fn another_scenario_is_named_by_its_first_differing_key() {
        let ns = namespace("agree");
        let mut other = Scenario::default();
        other.controller.law = scenario::LawName::Pd;
        let (n1, n2) = (node(&ns, "a"), node(&ns, "b"));
        let mut plant = Peers::join(&n1, Role::Plant, &Scenario::default(), 1_000_000_000).unwrap();
        let mut controller = Peers::join(&n2, Role::Controller, &other, 1_000_000_000).unwrap();
        let e = until(&mut controller, &mut [&mut plant], 100, |e| {
            matches!(e, PeerEvent::Mismatch { .. })
        });
        let PeerEvent::Mismatch {
            role,
            key,
            mine,
            theirs,
            ..
        } = e
        else {
            unreachable!()
        };
        assert_eq!(role, Role::Plant);
        assert_eq!(key, "controller.law");
        assert_eq!((mine.as_str(), theirs.as_str()), ("\"pd\"", "\"rfpt\""));
        assert!(!controller.all_present());
    }
}
