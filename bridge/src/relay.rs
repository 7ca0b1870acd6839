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
/// still arrive (the last one less than the watchdog's time ago): the link is too slow for the
/// deadline. A cut link (no command at all, or states held up by the link) is left to the
/// peers' timeout.
pub fn watch_states(
    stats: Arc<LinkStats>,
    link: String,
    watchdog_ns: u64,
    failed: Arc<AtomicBool>,
) -> Inspect<PlantStateV2> {
    let mut faulted = false;
    Box::new(move |s: &PlantStateV2, now_ns| {
        let fault = s.error_code.contains(&error_code::WATCHDOG);
        let rising = fault && !faulted;
        faulted = fault;
        let last = stats.last_command_ns.load(Ordering::Relaxed);
        // A state relayed a watchdog's time after its publication was held up by the link
        // itself (down, then back: the put waited): not a link too slow for the deadline.
        let fresh = now_ns.saturating_sub(s.published_ns) < watchdog_ns;
        if rising && fresh && last != 0 && now_ns.saturating_sub(last) < watchdog_ns {
            failed.store(true, Ordering::Relaxed);
            return Err(BridgeError::TooSlow {
                link: link.clone(),
                tick: s.tick,
                missed: s.missed_commands,
                late: s.late_commands,
                summary: stats.summary(),
            });
        }
        Ok(())
    })
}
