//! [`Peers`] in a thread of their own, so that a process beats and watches its peers however
//! long its main loop is held back: a lockstep publish blocked by a full subscriber (a frozen
//! recorder holds the plant and the controller back), a slow write, a long wake-up. Were the
//! heartbeats published from the main loop, a process held back by a frozen peer would fall
//! silent with it, and the others could not tell which of the two stopped.
//!
//! The thread owns its own iceoryx2 node and the [`Peers`] (iceoryx2 ports stay in the thread
//! that made them) and looks at the peers every [`LOOK_NS`]; the main loop reads what it
//! learnt through [`PeerThread`], a [`Watch`]: polling it is an atomic load and, when there is
//! news, a lock. A process that is stopped (SIGSTOP) or killed stops its thread too, so those
//! are still seen; a main loop that hangs by itself is not (the lockstep stall limits bound
//! that wait).

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::Duration;

use bus::wire::{HeartbeatV1, NO_COMMAND};
use bus::{BusError, Namespace, Qos, RigNode, Role};
use scenario::Scenario;

use crate::clock::monotonic_ns;
use crate::peers::{LostPeer, PeerEvent, Peers, Watch};

/// How often the thread reads the peers' heartbeats and publishes its own when due [ns].
pub const LOOK_NS: u64 = 5_000_000;

/// How long [`PeerThread::leave`] and [`Watch::settle`] wait for the thread at most.
const ANSWER_WAIT: Duration = Duration::from_secs(1);

/// What the thread knows, for the main loop.
#[derive(Debug, Default)]
struct View {
    events: VecDeque<PeerEvent>,
    /// A bus error in the thread, for the next poll.
    error: Option<BusError>,
    /// Flags raised by the main loop, and how many times.
    flags: u32,
    raised: u64,
    /// The number of raises the thread has published.
    published: u64,
    settle_asked: u64,
    settled: u64,
    /// The two peers (in [`Role::peers`] order): lost, ready, their last heartbeat.
    lost: [bool; 2],
    ready: [bool; 2],
    last: [Option<HeartbeatV1>; 2],
    all_present: bool,
    losses: Vec<LostPeer>,
    quit: bool,
}

#[derive(Debug, Default)]
struct Shared {
    view: Mutex<View>,
    /// Wakes the thread (a raise, a settle, the end) and the main loop (an answer).
    changed: Condvar,
    news: AtomicBool,
    tick: AtomicU64,
}

impl Shared {
    fn view(&self) -> MutexGuard<'_, View> {
        // A panic in the other thread leaves the view as it was: still usable.
        self.view.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// This process's heartbeat and its view of its two peers, kept by a thread of its own.
#[derive(Debug)]
pub struct PeerThread {
    me: Role,
    peers: [Role; 2],
    timeout_ns: u64,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl PeerThread {
    /// Claims `me` on `namespace` as [`Peers::join`] does, from a new thread that then beats
    /// and watches until this is dropped.
    pub fn join(
        namespace: &Namespace,
        me: Role,
        scenario: &Scenario,
        timeout_ns: u64,
    ) -> Result<Self, BusError> {
        let shared = Arc::new(Shared {
            tick: AtomicU64::new(NO_COMMAND),
            ..Shared::default()
        });
        let (joined, result) = std::sync::mpsc::sync_channel(1);
        let (namespace, scenario) = (namespace.clone(), scenario.clone());
        let inner = shared.clone();
        let thread = std::thread::Builder::new()
            .name(format!("{}-peers", me.name()))
            .spawn(move || {
                let peers = RigNode::new(&namespace, me.name(), Qos::Realtime).and_then(|node| {
                    Peers::join(&node, me, &scenario, timeout_ns).map(|p| (node, p))
                });
                match peers {
                    Ok((_node, peers)) => {
                        let _ = joined.send(Ok(()));
                        keep(peers, &inner);
                    }
                    Err(e) => {
                        let _ = joined.send(Err(e));
                    }
                }
            })
            .map_err(|e| BusError::Iceoryx {
                what: "cannot start the heartbeat thread".into(),
                detail: e.to_string(),
            })?;
        let gone = || BusError::Iceoryx {
            what: "the heartbeat thread".into(),
            detail: "ended before it joined".into(),
        };
        result.recv().map_err(|_| gone())??;
        Ok(Self {
            me,
            peers: me.peers(),
            timeout_ns,
            shared,
            thread: Some(thread),
        })
    }

    pub fn me(&self) -> Role {
        self.me
    }

    /// Whether both peers have been seen running this scenario.
    pub fn all_present(&self) -> bool {
        self.shared.view().all_present
    }

    /// The peer's last heartbeat, if any.
    pub fn last(&self, role: Role) -> Option<HeartbeatV1> {
        let i = self.peers.iter().position(|r| *r == role)?;
        self.shared.view().last[i]
    }

    /// Raises `flags` and waits (up to a second) until a heartbeat with them went out: the
    /// last word of a process before it exits.
    pub fn leave(&mut self, flags: u32) {
        self.raise(flags);
        let mut view = self.shared.view();
        let asked = view.raised;
        while view.published < asked {
            let (next, timeout) = self
                .shared
                .changed
                .wait_timeout(view, ANSWER_WAIT)
                .unwrap_or_else(|p| p.into_inner());
            view = next;
            if timeout.timed_out() {
                return;
            }
        }
    }

    fn index(&self, role: Role) -> Option<usize> {
        self.peers.iter().position(|r| *r == role)
    }
}

impl Watch for PeerThread {
    fn poll(&mut self, _now_ns: u64, tick: u64) -> Result<Option<PeerEvent>, BusError> {
        if tick != NO_COMMAND {
            self.shared.tick.store(tick, Ordering::Relaxed);
        }
        if !self.shared.news.load(Ordering::Acquire) {
            return Ok(None);
        }
        let mut view = self.shared.view();
        if let Some(e) = view.error.take() {
            return Err(e);
        }
        let event = view.events.pop_front();
        if view.events.is_empty() {
            self.shared.news.store(false, Ordering::Release);
        }
        Ok(event)
    }

    fn raise(&mut self, flags: u32) {
        let mut view = self.shared.view();
        view.flags |= flags;
        view.raised += 1;
        self.shared.changed.notify_all();
    }

    fn is_lost(&self, role: Role) -> bool {
        self.index(role).is_some_and(|i| self.shared.view().lost[i])
    }

    fn is_ready(&self, role: Role) -> bool {
        self.index(role)
            .is_some_and(|i| self.shared.view().ready[i])
    }

    fn losses(&self) -> Vec<LostPeer> {
        self.shared.view().losses.clone()
    }

    fn timeout_ns(&self) -> u64 {
        self.timeout_ns
    }

    /// Asks the thread to check at once whether an overdue peer died, and waits (up to a
    /// second) for it.
    fn settle(&mut self, _now_ns: u64) {
        let mut view = self.shared.view();
        view.settle_asked += 1;
        let asked = view.settle_asked;
        self.shared.changed.notify_all();
        while view.settled < asked {
            let (next, timeout) = self
                .shared
                .changed
                .wait_timeout(view, ANSWER_WAIT)
                .unwrap_or_else(|p| p.into_inner());
            view = next;
            if timeout.timed_out() {
                return;
            }
        }
    }
}

impl Drop for PeerThread {
    fn drop(&mut self) {
        self.shared.view().quit = true;
        self.shared.changed.notify_all();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The thread's loop: beat, read the peers, tell the main loop, sleep until the next look or
/// until woken.
fn keep(mut peers: Peers, shared: &Shared) {
    let roles = peers.me().peers();
    let mut flags = 0u32;
    let mut settled = 0u64;
    loop {
        let (raise, raised, settle, quit) = {
            let view = shared.view();
            (
                view.flags & !flags,
                view.raised,
                view.settle_asked,
                view.quit,
            )
        };
        if raise != 0 {
            peers.raise(raise);
            flags |= raise;
        }
        let now = monotonic_ns();
        let mut events = Vec::new();
        let mut error = None;
        let tick = shared.tick.load(Ordering::Relaxed);
        loop {
            match peers.poll(now, tick) {
                Ok(Some(e)) => events.push(e),
                Ok(None) => break,
                Err(e) => {
                    error = Some(e);
                    break;
                }
            }
        }
        if settle != settled {
            peers.settle(now);
            settled = settle;
        }
        {
            let mut view = shared.view();
            let news = !events.is_empty() || error.is_some();
            view.events.extend(events);
            if error.is_some() {
                view.error = error;
            }
            view.published = raised;
            view.settled = settle;
            for (i, role) in roles.into_iter().enumerate() {
                view.lost[i] = peers.is_lost(role);
                view.ready[i] = peers.is_ready(role);
                view.last[i] = peers.last(role).copied();
            }
            view.all_present = peers.all_present();
            if view.losses.len() != peers.loss_count() {
                view.losses = peers.losses();
            }
            if news {
                shared.news.store(true, Ordering::Release);
            }
            shared.changed.notify_all();
            if quit {
                return;
            }
            let woken = view.flags & !flags != 0 || view.settle_asked != settled || view.quit;
            if !woken {
                let _ = shared
                    .changed
                    .wait_timeout(view, Duration::from_nanos(LOOK_NS));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::peers::Loss;
    use bus::wire::heartbeat;

    fn namespace(tag: &str) -> Namespace {
        Namespace::new(&format!("t-thread-{tag}-{}", std::process::id())).unwrap()
    }

    /// Polls `peers` every 10 ms until `f` accepts an event, at most `limit` times.
    fn until(peers: &mut Peers, limit: u32, f: impl Fn(&PeerEvent) -> bool) -> Option<PeerEvent> {
        for _ in 0..limit {
            while let Some(e) = peers.poll(monotonic_ns(), 0).unwrap() {
                if f(&e) {
                    return Some(e);
                }
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        None
    }

    /// A process whose main loop never polls for three peer timeouts (held back on the bus)
    /// still beats: its peers do not lose it. Its flags reach them, its last word too, and it
    /// tells its own loop of a peer that stopped.
    #[test]
    fn a_process_held_back_keeps_beating() {
        let ns = namespace("held");
        let s = Scenario::default();
        let timeout = 300_000_000;
        let mut plant = PeerThread::join(&ns, Role::Plant, &s, timeout).unwrap();
        let node = RigNode::new(&ns, "c", Qos::Lockstep).unwrap();
        let mut controller = Peers::join(&node, Role::Controller, &s, timeout).unwrap();
        let recorder_node = RigNode::new(&ns, "r", Qos::Lockstep).unwrap();
        let mut recorder = Peers::join(&recorder_node, Role::Recorder, &s, timeout).unwrap();
        let joined = until(&mut controller, 200, |e| {
            matches!(
                e,
                PeerEvent::Joined {
                    role: Role::Plant,
                    ..
                }
            )
        });
        assert!(joined.is_some());
        plant.raise(heartbeat::READY);
        // Three timeouts without a poll of the plant's loop; the recorder stays quiet after
        // its first beats.
        let _ = recorder.poll(monotonic_ns(), 0);
        let lost = until(
            &mut controller,
            90,
            |e| matches!(e, PeerEvent::Lost(l) if l.role == Role::Plant),
        );
        assert_eq!(
            lost, None,
            "the plant was lost while its loop was held back"
        );
        assert!(controller.is_ready(Role::Plant));
        // Its own loop learns that the recorder fell silent.
        let mut heard = None;
        for _ in 0..200 {
            if let Some(e) = plant.poll(monotonic_ns(), 5).unwrap() {
                heard = Some(e);
                if matches!(heard, Some(PeerEvent::Lost(_))) {
                    break;
                }
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let Some(PeerEvent::Lost(l)) = heard else {
            panic!("no loss heard: {heard:?}")
        };
        assert_eq!(l.role, Role::Recorder);
        assert!(matches!(l.loss, Loss::Silent { .. }), "{l}");
        assert!(plant.is_lost(Role::Recorder) && !plant.is_lost(Role::Controller));
        assert_eq!(plant.losses(), vec![l]);
        plant.leave(heartbeat::FINISHED);
        let finished = until(&mut controller, 100, |e| {
            *e == PeerEvent::Finished { role: Role::Plant }
        });
        assert!(finished.is_some());
        assert_eq!(controller.last(Role::Plant).unwrap().tick, 5);
    }
}
