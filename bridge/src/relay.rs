//! The two halves of a bridge: samples of local publishers put on zenoh ([`Outbound`]), and
//! samples from zenoh published locally ([`Inbound`]). iceoryx2 ports stay on the thread that
//! made them, so each half runs on a thread of its own with its own node.

use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use bus::cia402::error_code;
use bus::ports::{self, RigNotifier, RigPublisher, RigSubscriber};
use bus::wire::{CommandV3, PlantStateV2, Sample};
use runtime::clock::monotonic_ns;
use zenoh::Wait;
use zenoh::pubsub::Publisher;
use zenoh::qos::{CongestionControl, Priority};

use crate::BridgeError;
use crate::raw::{bytes_of, from_bytes};
use crate::stages::{Point, Stages};

/// What the plant's side learns about the link from the samples it relays: when each command
/// came back after its state, and whether the drives' watchdog faulted.
#[derive(Debug)]
pub struct LinkStats {
    /// State-to-command latency of every command relayed, as the plant's host measures it:
    /// arrival of command k here minus publication of state k (one clock) [ns].
    pub latencies: Mutex<Vec<u64>>,
    /// When the last command arrived less than `stale_ns` after its state [ns, monotonic
    /// clock]; 0 before the first. Older ones (held up by an outage) do not count as arriving.
    pub last_command_ns: AtomicU64,
    /// The command deadline after the state [ns].
    pub deadline_ns: u64,
    /// A command this long after its state is stale: the drives' watchdog [ns].
    pub stale_ns: u64,
}

impl LinkStats {
    pub fn new(deadline_ns: u64, stale_ns: u64) -> Self {
        Self {
            latencies: Mutex::new(Vec::with_capacity(1 << 16)),
            last_command_ns: AtomicU64::new(0),
            deadline_ns,
            stale_ns,
        }
    }

    fn command(&self, c: &CommandV3, now_ns: u64) {
        if now_ns.saturating_sub(c.state_published_ns) < self.stale_ns {
            self.last_command_ns.store(now_ns, Ordering::Relaxed);
        }
        if c.state_published_ns != 0
            && now_ns >= c.state_published_ns
            && let Ok(mut l) = self.latencies.lock()
        {
            l.push(now_ns - c.state_published_ns);
        }
    }

    /// p50, p99, max [ns] and how many commands came later than the deadline.
    pub fn summary(&self) -> Option<Summary> {
        let mut l = self.latencies.lock().ok()?.clone();
        if l.is_empty() {
            return None;
        }
        l.sort_unstable();
        let at = |q: f64| l[((l.len() - 1) as f64 * q).round() as usize];
        Some(Summary {
            commands: l.len(),
            p50_ns: at(0.5),
            p99_ns: at(0.99),
            max_ns: l[l.len() - 1],
            late: l.iter().filter(|x| **x > self.deadline_ns).count(),
            deadline_ns: self.deadline_ns,
        })
    }
}

/// The link's figures at the end of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Summary {
    pub commands: usize,
    pub p50_ns: u64,
    pub p99_ns: u64,
    pub max_ns: u64,
    /// Commands that arrived later than the deadline.
    pub late: usize,
    pub deadline_ns: u64,
}

impl core::fmt::Display for Summary {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let us = |ns: u64| ns as f64 * 1e-3;
        write!(
            f,
            "{} commands, state to command p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs; {} later than the {:.0} µs deadline",
            self.commands,
            us(self.p50_ns),
            us(self.p99_ns),
            us(self.max_ns),
            self.late,
            us(self.deadline_ns)
        )
    }
}

/// A local publisher's samples, put on zenoh.
pub trait Outbound {
    /// Relays every sample that arrived; returns how many.
    fn pump(&mut self, now_ns: u64) -> Result<usize, BridgeError>;
}

/// Checks each relayed plant state for a watchdog fault while commands still arrive: the link
/// is too slow, not cut.
pub type Inspect<T> = Box<dyn FnMut(&T, u64) -> Result<(), BridgeError>>;

pub struct Out<T: Sample> {
    pub key: String,
    /// The first stand-in relays; the others only make room (each stands in for one remote
    /// subscribing process, whose count the local publisher waits for).
    pub stand_ins: Vec<RigSubscriber<T>>,
    pub publisher: Publisher<'static>,
    /// Put the last sample again this often [ns] (a role's scenario, published once, must reach
    /// a bridge that connects later); 0: never.
    pub repeat_ns: u64,
    pub last: Option<(T, u64)>,
    pub inspect: Option<Inspect<T>>,
    pub timing: Option<Timing<T>>,
}

/// Stamps a relayed sample before and after a hop ([`Stages`]).
#[derive(Debug)]
pub struct Timing<T> {
    pub stages: Arc<Stages>,
    /// The publication of the tick's state, from the sample [ns].
    pub origin: fn(&T) -> u64,
    pub before: Point,
    pub after: Point,
}

impl<T> Timing<T> {
    fn stamp(&self, point: Point, sample: &T, now_ns: u64) {
        self.stages.stamp(point, (self.origin)(sample), now_ns);
    }
}

/// The timing of the state on its way out of the plant's host (`out`) or into the
/// controller's.
pub fn state_timing(stages: &Arc<Stages>, out: bool) -> Timing<PlantStateV2> {
    let points = if out {
        (Point::StateTaken, Point::StatePut)
    } else {
        (Point::StateArrived, Point::StatePublished)
    };
    timing(stages, |s| s.published_ns, points)
}

/// The timing of the command on its way out of the controller's host (`out`) or into the
/// plant's.
pub fn command_timing(stages: &Arc<Stages>, out: bool) -> Timing<CommandV3> {
    let points = if out {
        (Point::CommandTaken, Point::CommandPut)
    } else {
        (Point::CommandArrived, Point::CommandPublished)
    };
    timing(stages, |c| c.state_published_ns, points)
}

fn timing<T>(
    stages: &Arc<Stages>,
    origin: fn(&T) -> u64,
    (before, after): (Point, Point),
) -> Timing<T> {
    Timing {
        stages: stages.clone(),
        origin,
        before,
        after,
    }
}

impl<T: Sample> core::fmt::Debug for Out<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Out").field("key", &self.key).finish()
    }
}

impl<T: Sample> Out<T> {
    /// With `timing` stamped around each put.
    pub fn timed(mut self, timing: Option<Timing<T>>) -> Self {
        self.timing = timing;
        self
    }

    fn put(&self, sample: &T) -> Result<(), BridgeError> {
        self.publisher
            .put(bytes_of(sample).to_vec())
            .attachment(T::WIRE_NAME)
            .wait()
            .map_err(|e| BridgeError::Put {
                key: self.key.clone(),
                detail: crate::link::one_line(&e.to_string()),
            })
    }
}

impl<T: Sample> Outbound for Out<T> {
    fn pump(&mut self, now_ns: u64) -> Result<usize, BridgeError> {
        let mut n = 0;
        let (first, others) = self.stand_ins.split_at(1);
        while let Some(sample) = ports::take(&first[0])? {
            if let Some(t) = &self.timing {
                t.stamp(t.before, &sample, monotonic_ns());
            }
            if let Some(inspect) = &mut self.inspect {
                inspect(&sample, now_ns)?;
            }
            self.put(&sample)?;
            if let Some(t) = &self.timing {
                t.stamp(t.after, &sample, monotonic_ns());
            }
            self.last = Some((sample, now_ns));
            n += 1;
        }
        for other in others {
            while ports::take(other)?.is_some() {}
        }
        if self.repeat_ns > 0
            && let Some((sample, at)) = self.last
            && now_ns.saturating_sub(at) >= self.repeat_ns
        {
            self.put(&sample)?;
            self.last = Some((sample, now_ns));
        }
        Ok(n)
    }
}

/// A remote publisher's samples, published locally.
/// Called with each sample an [`In`] delivers and the time it arrived [ns].
pub type Seen<T> = Box<dyn Fn(&T, u64) + Send>;

pub trait Inbound {
    fn deliver(&mut self, bytes: &[u8], wire_name: &str, now_ns: u64) -> Result<(), BridgeError>;
}

pub struct In<T: Sample> {
    pub key: String,
    pub publisher: RigPublisher<T>,
    /// The topic's event, for local peers that block on it.
    pub notifier: Option<RigNotifier>,
    pub seen: Option<Seen<T>>,
    pub timing: Option<Timing<T>>,
}

impl<T: Sample> core::fmt::Debug for In<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("In").field("key", &self.key).finish()
    }
}

impl<T: Sample> Inbound for In<T> {
    fn deliver(&mut self, bytes: &[u8], wire_name: &str, now_ns: u64) -> Result<(), BridgeError> {
        if wire_name != T::WIRE_NAME {
            return Err(BridgeError::Incompatible {
                key: self.key.clone(),
                theirs: wire_name.to_string(),
                ours: T::WIRE_NAME,
            });
        }
        let sample = from_bytes::<T>(bytes).ok_or_else(|| BridgeError::Incompatible {
            key: self.key.clone(),
            theirs: format!("{wire_name} of {} bytes", bytes.len()),
            ours: T::WIRE_NAME,
        })?;
        if let Some(seen) = &self.seen {
            seen(&sample, now_ns);
        }
        if let Some(t) = &self.timing {
            t.stamp(t.before, &sample, now_ns);
        }
        ports::publish(&self.publisher, sample)?;
        if let Some(n) = &self.notifier {
            ports::notify(n)?;
        }
        if let Some(t) = &self.timing {
            t.stamp(t.after, &sample, monotonic_ns());
        }
        Ok(())
    }
}

/// The zenoh publisher of a key: express (no batching), and for the cyclic topics of a
/// realtime run, dropped rather than queued when the link is congested.
pub fn zenoh_publisher(
    session: &zenoh::Session,
    key: &str,
    cyclic: bool,
    realtime: bool,
) -> Result<Publisher<'static>, BridgeError> {
    session
        .declare_publisher(key.to_string())
        .express(true)
        .priority(if cyclic {
            Priority::RealTime
        } else {
            Priority::DataHigh
        })
        .congestion_control(if cyclic && realtime {
            CongestionControl::Drop
        } else {
            CongestionControl::Block
        })
        .wait()
        .map_err(|e| BridgeError::Put {
            key: key.to_string(),
            detail: crate::link::one_line(&e.to_string()),
        })
}

/// Records each arriving command's latency, and when the controller received the state and
/// published the command.
pub fn on_command(stats: Arc<LinkStats>, stages: Arc<Stages>) -> Seen<CommandV3> {
    Box::new(move |c, now| {
        stats.command(c, now);
        stages.stamp(
            Point::ControllerReceived,
            c.state_published_ns,
            c.state_received_ns,
        );
        stages.stamp(
            Point::ControllerPublished,
            c.state_published_ns,
            c.published_ns,
        );
    })
}

/// Fails the bridge when a relayed state shows the watchdog fault of drives whose commands
/// still arrive: a fresh command comes in after the fault, within the watchdog's time. The link
/// is too slow for the deadline. A cut link, or a controller that is gone (killed, or about to
/// be replaced), sends nothing after the fault, and is left to the peers' timeout.
///
/// The judgement waits for a command after the fault rather than looking back at the last
/// one: the fault comes a watchdog's time of ticks after the last command applied, and a last
/// command that came late, or ticks caught up late, put that less than a watchdog's time of
/// wall clock after its arrival.
pub fn watch_states(
    stats: Arc<LinkStats>,
    link: String,
    watchdog_ns: u64,
    failed: Arc<AtomicBool>,
) -> Inspect<PlantStateV2> {
    let mut faulted = false;
    // The fault being judged: when it was relayed [ns], and the state that showed it.
    let mut pending: Option<(u64, PlantStateV2)> = None;
    Box::new(move |s: &PlantStateV2, now_ns| {
        let fault = s.error_code.contains(&error_code::WATCHDOG);
        let rising = fault && !faulted;
        faulted = fault;
        // A state relayed a watchdog's time after its publication was held up by the link
        // itself (down, then back: the put waited): not a link too slow for the deadline.
        let fresh = now_ns.saturating_sub(s.published_ns) < watchdog_ns;
        if rising && fresh {
            pending = Some((now_ns, *s));
        }
        let Some((seen_ns, state)) = pending else {
            return Ok(());
        };
        if stats.last_command_ns.load(Ordering::Relaxed) > seen_ns {
            failed.store(true, Ordering::Relaxed);
            return Err(BridgeError::TooSlow {
                link: link.clone(),
                tick: state.tick,
                missed: state.missed_commands,
                late: state.late_commands,
                summary: stats.summary(),
            });
        }
        if now_ns.saturating_sub(seen_ns) >= watchdog_ns {
            pending = None;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;
    /// The drives' watchdog of a 1 kHz run: 10 cycles.
    const WATCHDOG_NS: u64 = 10 * MS;
    const HOP_NS: u64 = 30_000;

    /// The plant's side of a 1 kHz run: the states it relays, the watchdog fault from
    /// `fault_tick` on, and the commands that come back.
    struct Side {
        stats: Arc<LinkStats>,
        watch: Inspect<PlantStateV2>,
        fault_tick: u64,
    }

    /// State k's deadline: 1 s + k ms.
    fn tick_ns(k: u64) -> u64 {
        1_000 * MS + k * MS
    }

    impl Side {
        fn new(fault_tick: u64) -> Self {
            let stats = Arc::new(LinkStats::new(MS, WATCHDOG_NS));
            let watch = watch_states(
                stats.clone(),
                "tcp/10.77.0.1:7447".into(),
                WATCHDOG_NS,
                Arc::new(AtomicBool::new(false)),
            );
            Self {
                stats,
                watch,
                fault_tick,
            }
        }

        /// State `k`, published at `published_ns` and relayed `relayed_after` later.
        fn state_at(
            &mut self,
            k: u64,
            published_ns: u64,
            relayed_after: u64,
        ) -> Result<(), BridgeError> {
            let mut s = PlantStateV2 {
                tick: k,
                published_ns,
                ..Default::default()
            };
            if k >= self.fault_tick {
                s.error_code = [error_code::WATCHDOG; 2];
            }
            (self.watch)(&s, published_ns + relayed_after)
        }

        /// State `k`, published on time and relayed at once.
        fn state(&mut self, k: u64) -> Result<(), BridgeError> {
            self.state_at(k, tick_ns(k), HOP_NS)
        }

        /// The command answering state `k` arrives `after` its deadline.
        fn command(&self, k: u64, after: u64) {
            let c = CommandV3 {
                tick: k,
                state_published_ns: tick_ns(k),
                ..Default::default()
            };
            self.stats.command(&c, tick_ns(k) + after);
        }
    }

    #[test]
    fn a_controller_killed_before_the_plant_catches_up_is_not_a_link_too_slow() {
        // The last command answers state 99 and is applied at tick 100. The plant then stalls
        // (a loaded machine) and runs ticks 101 to 111 back to back from 5 ms on, to meet its
        // absolute deadlines: the watchdog's 10 missed cycles fault the drives at tick 110,
        // 6 ms after that command arrived. Nothing comes after the fault: the controller is
        // gone.
        let mut side = Side::new(110);
        for k in 0..101 {
            side.state(k).unwrap();
            if k < 100 {
                side.command(k, 200_000);
            }
        }
        for k in 101..112 {
            side.state_at(k, tick_ns(105) + (k - 101) * 10_000, HOP_NS)
                .unwrap();
        }
        for k in 112..200 {
            side.state(k).unwrap();
        }
    }

    #[test]
    fn a_watchdog_fault_while_commands_still_arrive_is_a_link_too_slow() {
        // Every command comes 3 ms after its state: each misses its cycle, the watchdog
        // faults at tick 10, and the commands keep coming.
        let mut side = Side::new(10);
        let mut failed_at = None;
        for k in 0..40 {
            if k >= 3 {
                side.command(k - 3, 3 * MS);
            }
            if let Err(e) = side.state(k) {
                failed_at = Some((k, e.to_string()));
                break;
            }
        }
        let (k, e) = failed_at.expect("the slow link was not judged");
        assert!(
            (10..20).contains(&k),
            "judged at the state of tick {k}, not within the watchdog's time of the fault: {e}"
        );
        assert!(
            e.starts_with(
                "link tcp/10.77.0.1:7447 too slow: the drives' watchdog faulted at tick 10 "
            ),
            "{e}"
        );
    }

    #[test]
    fn commands_of_a_controller_that_takes_over_later_are_not_judged() {
        // The controller is killed after state 49; a new one answers from state 3000 on,
        // while the drives are still faulted.
        let mut side = Side::new(60);
        for k in 0..50 {
            side.state(k).unwrap();
            side.command(k, 200_000);
        }
        for k in 50..4000 {
            side.state(k).unwrap();
            if k >= 3000 {
                side.command(k, 200_000);
            }
        }
    }

    #[test]
    fn states_held_up_by_the_link_are_not_judged() {
        // The link is down from tick 10: the faulted states are relayed 0.5 s after their
        // publication (the put waited), and the commands of the states before the outage
        // come after them.
        let mut side = Side::new(10);
        for k in 0..10 {
            side.state(k).unwrap();
        }
        for k in 10..20 {
            side.state_at(k, tick_ns(k), 500 * MS).unwrap();
            side.command(k - 10, 9 * MS);
        }
    }
}
