//! What every rig process does the same way: its command line, its start-up and its exit.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use bus::wire::heartbeat;
use bus::{Namespace, Qos, RigNode, Role};
use scenario::{Mode, Scenario};

use crate::RuntimeError;
use crate::clock::{Clock, MonotonicClock};
use crate::peer_thread::PeerThread;
use crate::peers::{DEFAULT_PEER_TIMEOUT, PeerEvent, Watch};

/// The arguments every process takes.
#[derive(Debug, Clone, clap::Args)]
pub struct ProcessArgs {
    /// Scenario file (TOML), the same for all three processes.
    #[arg(long)]
    pub config: PathBuf,
    /// Namespace of the rig's topics (`rig/<namespace>/...`).
    #[arg(long, default_value = "default")]
    pub namespace: String,
    /// Give up if the peers have not appeared after this many seconds
    /// (default: wait until interrupted).
    #[arg(long, value_name = "SECONDS", value_parser = crate::cli::seconds, allow_hyphen_values = true)]
    pub start_timeout: Option<f64>,
    /// A peer that died or stopped responding ends the run after this many seconds (default
    /// 3): its heartbeat is this overdue, or (realtime) no replacement controller joined within
    /// it. Given, it also bounds the wait for peers to appear unless `--start-timeout` is given.
    #[arg(long, value_name = "SECONDS", value_parser = crate::cli::seconds, allow_hyphen_values = true)]
    pub peer_timeout: Option<f64>,
}

/// The bus's quality of service for a run in `mode`.
pub fn qos(mode: Mode) -> Qos {
    match mode {
        Mode::Lockstep => Qos::Lockstep,
        Mode::Realtime => Qos::Realtime,
    }
}

/// A started process: its scenario, its node on the bus, its peers and its stop flag.
#[derive(Debug)]
pub struct Process {
    pub name: &'static str,
    pub role: Role,
    pub scenario: Scenario,
    pub namespace: Namespace,
    pub node: RigNode,
    /// This process's heartbeat and its view of the other two, kept by a thread of its own.
    pub peers: PeerThread,
    /// Raised by Ctrl-C (SIGINT), SIGTERM or SIGHUP.
    pub stop: Arc<AtomicBool>,
    pub peer_timeout: Duration,
    pub start_timeout: Option<Duration>,
    /// When the current wait for peers began [ns, monotonic clock], and when the next
    /// "waiting for" notice is due [ns after it].
    waiting: Option<(u64, u64)>,
}

fn seconds(flag: &'static str, given: f64) -> Result<Duration, RuntimeError> {
    if given.is_finite() && given > 0.0 && given < 1e9 {
        Ok(Duration::from_secs_f64(given))
    } else {
        Err(RuntimeError::BadTimeout { flag, given })
    }
}

impl ProcessArgs {
    /// Validates the scenario, namespace and timeouts before touching shared memory, then joins
    /// the bus as `role`: claims the role on the namespace and starts beating.
    pub fn start(&self, role: Role) -> Result<Process, RuntimeError> {
        self.start_with(role, crate::signals::stop_flag())
    }

    /// As [`ProcessArgs::start`], with a stop flag of the caller's instead of the one the stop
    /// signals raise: a library inside another program (the C API, Python) leaves that
    /// program's signals alone.
    pub fn start_with(&self, role: Role, stop: Arc<AtomicBool>) -> Result<Process, RuntimeError> {
        let scenario = Scenario::load(&self.config)?;
        let namespace = Namespace::new(&self.namespace)?;
        let peer_timeout = seconds(
            "peer-timeout",
            self.peer_timeout.unwrap_or(DEFAULT_PEER_TIMEOUT),
        )?;
        let start_timeout = self
            .start_timeout
            .or(self.peer_timeout)
            .map(|t| seconds("start-timeout", t))
            .transpose()?;
        let node = RigNode::new(&namespace, role.name(), qos(scenario.mode))?;
        let peers = PeerThread::join(&namespace, role, &scenario, peer_timeout.as_nanos() as u64)?;
        Ok(Process {
            name: role.name(),
            role,
            scenario,
            namespace,
            node,
            peers,
            stop,
            peer_timeout,
            start_timeout,
            waiting: None,
        })
    }
}

impl Process {
    /// What the start handshake still waits for: the peers that have not appeared with this
    /// scenario, else those that appeared but are not ready, else both peers' ports; with what
    /// is missing of them.
    pub fn waiting_for(&self) -> (String, &'static str) {
        let hash = self.scenario.hash();
        let peers = self.role.peers();
        let missing: Vec<Role> = peers
            .into_iter()
            .filter(|r| {
                self.peers.is_lost(*r)
                    || self.peers.last(*r).is_none_or(|h| h.scenario_hash != hash)
            })
            .collect();
        let names = |roles: &[Role]| {
            roles
                .iter()
                .map(|r| r.name())
                .collect::<Vec<_>>()
                .join(" and ")
        };
        if !missing.is_empty() {
            return (names(&missing), "did not appear");
        }
        let unready: Vec<Role> = peers
            .into_iter()
            .filter(|r| !self.peers.is_ready(*r))
            .collect();
        if unready.is_empty() {
            (names(&peers), "appeared, but their ports did not open")
        } else {
            (names(&unready), "appeared, but did not get ready")
        }
    }

    /// The start handshake's first half: waits until both peers beat with this scenario and
    /// `ready(peers)` holds, sleeping between looks (never spinning). A peer with another
    /// scenario is refused (both sides say which key differs). `Ok(false)` when interrupted
    /// first, which is a clean exit. Messages name only what is still missing
    /// ([`Process::waiting_for`]).
    ///
    /// Call it with `|_| true` before opening the run's topics: their quality of service
    /// depends on the scenario's `mode`, and a peer of the other mode must be refused as a
    /// scenario that differs at `mode`, not fail on the first topic it opens.
    pub fn wait_for_peers(
        &mut self,
        ready: impl FnMut(&PeerThread) -> bool,
    ) -> Result<bool, RuntimeError> {
        let waited = self.wait_for_peers_until(ready, None)?;
        Ok(waited.unwrap_or_else(|| unreachable!("no deadline was given")))
    }

    /// [`Process::wait_for_peers`] that also returns, with `None`, once the monotonic clock
    /// reaches `until_ns`; the next call goes on with the same wait (the start timeout and the
    /// notices count from the first).
    pub fn wait_for_peers_until(
        &mut self,
        mut ready: impl FnMut(&PeerThread) -> bool,
        until_ns: Option<u64>,
    ) -> Result<Option<bool>, RuntimeError> {
        let clock = MonotonicClock;
        let (start, _) = *self.waiting.get_or_insert((clock.now_ns(), 1_000_000_000));
        loop {
            let now = clock.now_ns();
            while let Some(event) = self.peers.poll(now, bus::wire::NO_COMMAND)? {
                match event {
                    PeerEvent::Mismatch {
                        role,
                        pid,
                        key,
                        mine,
                        theirs,
                    } => {
                        self.peers.leave(heartbeat::REFUSED);
                        self.until_refused_back();
                        return Err(RuntimeError::Mismatch {
                            peer: role,
                            pid,
                            key,
                            mine,
                            theirs,
                        });
                    }
                    PeerEvent::Lost(lost) if lost.loss == crate::peers::Loss::Refused => {
                        return Err(RuntimeError::PeerLost(lost));
                    }
                    _ => {}
                }
            }
            if self.peers.all_present() && ready(&self.peers) {
                self.waiting = None;
                return Ok(Some(true));
            }
            if self.stopping() {
                eprintln!("{}: interrupted before the run started", self.name);
                // The peers take it as a stop request of the run that did not start.
                self.leave(heartbeat::STOP | heartbeat::FINISHED);
                self.waiting = None;
                return Ok(Some(false));
            }
            let waited = Duration::from_nanos(now - start);
            if let Some(limit) = self.start_timeout
                && waited > limit
            {
                let (waiting_for, what) = self.waiting_for();
                return Err(RuntimeError::PeersMissing {
                    waiting_for,
                    what,
                    namespace: self.namespace.to_string(),
                    seconds: limit.as_secs_f64(),
                });
            }
            if let Some((_, next_notice)) = self.waiting
                && waited.as_nanos() as u64 > next_notice
            {
                eprintln!(
                    "{}: waiting for {} on namespace `{}` ...",
                    self.name,
                    self.waiting_for().0,
                    self.namespace
                );
                self.waiting = Some((start, next_notice + 10_000_000_000));
            }
            if until_ns.is_some_and(|u| now >= u) {
                return Ok(None);
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// After refusing a peer's scenario: keeps beating (and publishing this scenario) until
    /// every peer that beats has refused too or is gone, at most the peer timeout, so that
    /// each can name the key that differs instead of finding this process gone. Every peer,
    /// not only the one refused: a third that runs this scenario refuses `peer` too, and needs this
    /// process's refusal and that peer's scenario to name the same key.
    fn until_refused_back(&mut self) {
        let clock = MonotonicClock;
        let until = clock
            .now_ns()
            .saturating_add(self.peer_timeout.as_nanos() as u64);
        while clock.now_ns() < until {
            let pending = self.peers.me().peers().into_iter().any(|role| {
                !self.peers.is_lost(role)
                    && self
                        .peers
                        .last(role)
                        .is_some_and(|h| h.flags & heartbeat::REFUSED == 0)
            });
            if !pending {
                return;
            }
            while let Ok(Some(_)) = self.peers.poll(clock.now_ns(), bus::wire::NO_COMMAND) {}
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// In realtime mode: locks memory, pins the thread to its CPU and moves it to
    /// `SCHED_FIFO`, as the scenario asks; warns and goes on where not permitted.
    pub fn use_realtime_scheduling(&self, cpu: Option<u16>) {
        let rt = &self.scenario.realtime;
        if self.scenario.mode != Mode::Realtime {
            return;
        }
        if rt.lock_memory
            && let Err(e) = crate::sched::lock_memory()
        {
            eprintln!(
                "{}: cannot lock memory ({e}); page faults may delay ticks",
                self.name
            );
        }
        if let Some(cpu) = cpu
            && let Err(e) = crate::sched::pin_to_cpu(cpu.into())
        {
            eprintln!("{}: cannot pin to CPU {cpu} ({e}); not pinned", self.name);
        }
        let priority = rt.priority;
        if priority == 0 {
            return;
        }
        if let Err(e) = crate::sched::use_realtime_scheduling(priority) {
            eprintln!(
                "{}: cannot use SCHED_FIFO priority {priority} ({e}); normal scheduling, expect more deadline misses",
                self.name
            );
        }
    }

    pub fn stopping(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }

    /// Says goodbye: the last heartbeat, `FINISHED` after a clean end, `ABORTED` after a lost
    /// peer, so that the peers know this process left on purpose.
    pub fn leave(&mut self, flags: u32) {
        self.peers.leave(flags);
    }
}
