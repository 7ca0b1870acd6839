//! Round trips state -> command -> back between two processes, with the rig's wire types:
//! over iceoryx2 with each way the rig's loops wait, and over UDP loopback and a Unix datagram
//! socket pair, what a home-made rig (or DDS) would use.
//!
//! The bench process plays the plant: it publishes state k and waits for command k. A peer
//! process (`rig-bench-helper peer`) plays the controller: it waits for a state and answers it
//! at once. Both sides wait the same way. The first round trip is repeated every 10 ms until it
//! comes back (connections settle), then `warmup` round trips are left out of the statistics.

use std::net::UdpSocket;
use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use bus::ports::{self, RigPublisher, RigSubscriber};
use bus::wire::{Sample, status};
use bus::{Namespace, Qos, RigNode, Topic};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use runtime::clock::monotonic_ns;
use runtime::{Backoff, MonotonicClock};
use serde::Serialize;

use crate::stats::Percentiles;
use crate::{BenchError, Command as WireCommand, State, iceoryx, raw};

/// How a waiting side looks for its input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wait {
    /// Poll in a busy loop: a core per waiting process.
    Spin,
    /// Block on an event the sender notifies after each sample.
    Event,
    /// Spin for [`HYBRID_SPIN`], then block on the event.
    Hybrid,
    /// The rig's lockstep wait: spin, yield, then sleep with growing naps
    /// ([`runtime::Backoff::lockstep`]).
    Backoff,
}

/// How long the hybrid wait spins before it blocks: the realtime loops' default spin.
pub const HYBRID_SPIN: Duration = Duration::from_micros(200);

/// What carries the samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    Iceoryx(Wait),
    /// UDP on 127.0.0.1; `poll`: non-blocking busy-poll, else a blocking `recv`.
    Udp {
        poll: bool,
    },
    /// A Unix datagram socket pair.
    Unix {
        poll: bool,
    },
}

impl Transport {
    /// Every transport, in the table's order.
    pub const ALL: [Transport; 8] = [
        Transport::Iceoryx(Wait::Spin),
        Transport::Iceoryx(Wait::Event),
        Transport::Iceoryx(Wait::Hybrid),
        Transport::Iceoryx(Wait::Backoff),
        Transport::Udp { poll: true },
        Transport::Udp { poll: false },
        Transport::Unix { poll: true },
        Transport::Unix { poll: false },
    ];

    /// Its name in the table, the JSON and the helper's command line.
    pub fn key(self) -> &'static str {
        match self {
            Transport::Iceoryx(Wait::Spin) => "iceoryx2-spin",
            Transport::Iceoryx(Wait::Event) => "iceoryx2-event",
            Transport::Iceoryx(Wait::Hybrid) => "iceoryx2-hybrid",
            Transport::Iceoryx(Wait::Backoff) => "iceoryx2-backoff",
            Transport::Udp { poll: true } => "udp-poll",
            Transport::Udp { poll: false } => "udp-block",
            Transport::Unix { poll: true } => "unix-poll",
            Transport::Unix { poll: false } => "unix-block",
        }
    }

    pub fn from_key(key: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.key() == key)
    }

    /// What it is, in words.
    pub fn describe(self) -> &'static str {
        match self {
            Transport::Iceoryx(Wait::Spin) => "iceoryx2, both sides busy-poll",
            Transport::Iceoryx(Wait::Event) => "iceoryx2, block on an event",
            Transport::Iceoryx(Wait::Hybrid) => "iceoryx2, spin 200 µs then block",
            Transport::Iceoryx(Wait::Backoff) => "iceoryx2, lockstep backoff",
            Transport::Udp { poll: true } => "UDP loopback, busy-poll",
            Transport::Udp { poll: false } => "UDP loopback, blocking recv",
            Transport::Unix { poll: true } => "Unix datagram, busy-poll",
            Transport::Unix { poll: false } => "Unix datagram, blocking recv",
        }
    }

    /// The iceoryx2 wait this transport is compared with: the same way of waiting.
    pub fn baseline(self) -> Transport {
        match self {
            Transport::Udp { poll: true } | Transport::Unix { poll: true } => {
                Transport::Iceoryx(Wait::Spin)
            }
            Transport::Udp { poll: false } | Transport::Unix { poll: false } => {
                Transport::Iceoryx(Wait::Event)
            }
            t => t,
        }
    }
}

/// One transport's round trips.
#[derive(Debug, Clone, Serialize)]
pub struct RoundTrip {
    pub transport: &'static str,
    pub description: &'static str,
    pub latency: Percentiles,
    /// The 1-minute load average when it started.
    pub load: f64,
}

/// How many round trips to time, after how many left out.
#[derive(Debug, Clone, Copy)]
pub struct Counts {
    pub round_trips: usize,
    pub warmup: usize,
}

/// A side gives up when its input has not come for this long.
const GIVE_UP_NS: u64 = 5_000_000_000;

/// One end of a link: sends `Out`, receives `In`.
trait Link<Out, In> {
    fn send(&mut self, value: &Out) -> Result<(), BenchError>;
    /// The next `In`, waiting the link's way for at most `timeout_ns`.
    fn recv(&mut self, timeout_ns: u64) -> Result<Option<In>, BenchError>;
}

/// Times `counts` round trips over `transport` against a peer process.
pub fn measure(transport: Transport, counts: Counts) -> Result<RoundTrip, BenchError> {
    let load = crate::machine::load()[0];
    let rendezvous = Rendezvous::new(transport)?;
    let mut peer = spawn_peer(transport, &rendezvous.arg())?;
    let result = match transport {
        Transport::Iceoryx(wait) => {
            let link =
                IoxLink::<State, WireCommand>::client(&rendezvous.namespace, wait, &mut peer)?;
            client(link, counts)
        }
        Transport::Udp { poll } => client(SocketLink::udp_client(&rendezvous, poll)?, counts),
        Transport::Unix { poll } => client(SocketLink::unix_client(&rendezvous, poll)?, counts),
    };
    let status = wait_for(&mut peer, Duration::from_secs(5));
    let mut latency = result?;
    match status {
        Some(s) if s.success() => {}
        other => {
            return Err(BenchError::Failed(format!(
                "the round-trip peer ({}) ended badly: {other:?}",
                transport.key()
            )));
        }
    }
    Ok(RoundTrip {
        transport: transport.key(),
        description: transport.describe(),
        latency: Percentiles::of_ns(&mut latency),
        load,
    })
}

/// The plant's side: round trips, then a final state that ends the peer.
fn client(mut link: impl Link<State, WireCommand>, counts: Counts) -> Result<Vec<i64>, BenchError> {
    let mut state = State {
        tick: 0,
        ..State::ZERO
    };
    // The first round trip, repeated until it comes back: connections settle meanwhile.
    let started = monotonic_ns();
    loop {
        link.send(&state)?;
        if link.recv(10_000_000)?.is_some_and(|c| c.tick == 0) {
            break;
        }
        if monotonic_ns() - started > GIVE_UP_NS {
            return Err(BenchError::Failed(
                "the round-trip peer never answered".into(),
            ));
        }
    }
    let total = counts.warmup + counts.round_trips;
    let mut latency = Vec::with_capacity(counts.round_trips);
    for k in 1..=total as u64 {
        state.tick = k;
        state.q[0] = k as f64;
        let t0 = monotonic_ns();
        link.send(&state)?;
        loop {
            match link.recv(GIVE_UP_NS)? {
                Some(c) if c.tick == k => break,
                // A late answer to a repeated first state.
                Some(_) => continue,
                None => {
                    return Err(BenchError::Failed(format!(
                        "no answer to state {k} within 5 s"
                    )));
                }
            }
        }
        let t1 = monotonic_ns();
        if k as usize > counts.warmup {
            latency.push((t1 - t0) as i64);
        }
    }
    state.tick = total as u64 + 1;
    state.status = status::FINAL;
    link.send(&state)?;
    Ok(latency)
}

/// The controller's side: answers every state at once, until the final one.
pub fn peer(transport_key: &str, rendezvous: &str) -> Result<(), BenchError> {
    let transport = Transport::from_key(transport_key)
        .ok_or_else(|| BenchError::Failed(format!("unknown transport `{transport_key}`")))?;
    match transport {
        Transport::Iceoryx(wait) => {
            let namespace = Namespace::new(rendezvous)?;
            answer(IoxLink::<WireCommand, State>::peer(&namespace, wait)?)
        }
        Transport::Udp { poll } => answer(SocketLink::udp_peer(rendezvous, poll)?),
        Transport::Unix { poll } => answer(SocketLink::unix_peer(Path::new(rendezvous), poll)?),
    }
}

fn answer(mut link: impl Link<WireCommand, State>) -> Result<(), BenchError> {
    loop {
        let Some(s) = link.recv(GIVE_UP_NS)? else {
            return Err(BenchError::Failed("no state for 5 s".into()));
        };
        let sent = link.send(&WireCommand::at(s.tick, [s.q[0], 1.0]));
        if s.is_final() {
            // The client may be gone already: nobody waits for this answer.
            return Ok(());
        }
        sent?;
    }
}

fn spawn_peer(transport: Transport, rendezvous: &str) -> Result<Child, BenchError> {
    Command::new(crate::helper_binary()?)
        .args(["peer", transport.key(), rendezvous])
        .stdin(Stdio::null())
        .spawn()
        .map_err(|e| BenchError::io("starting the round-trip peer", e))
}

/// Waits up to `grace` for `child`, then kills it; its status if it ended by itself.
pub(crate) fn wait_for(child: &mut Child, grace: Duration) -> Option<std::process::ExitStatus> {
    let until = monotonic_ns() + grace.as_nanos() as u64;
    loop {
        if let Ok(Some(s)) = child.try_wait() {
            return Some(s);
        }
        if monotonic_ns() > until {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Where the two sides find each other: a namespace, a UDP port or a socket folder.
struct Rendezvous {
    namespace: Namespace,
    udp: Option<UdpSocket>,
    dir: Option<TempDir>,
}

impl Rendezvous {
    fn new(transport: Transport) -> Result<Self, BenchError> {
        let namespace = crate::fresh_namespace("rt")?;
        let mut r = Self {
            namespace,
            udp: None,
            dir: None,
        };
        match transport {
            Transport::Iceoryx(_) => {}
            Transport::Udp { .. } => {
                r.udp = Some(
                    UdpSocket::bind("127.0.0.1:0")
                        .map_err(|e| BenchError::io("binding a UDP socket", e))?,
                );
            }
            Transport::Unix { .. } => r.dir = Some(TempDir::new("rt")?),
        }
        Ok(r)
    }

    fn arg(&self) -> String {
        if let Some(u) = &self.udp {
            return u.local_addr().map(|a| a.to_string()).unwrap_or_default();
        }
        if let Some(d) = &self.dir {
            return d.0.display().to_string();
        }
        self.namespace.to_string()
    }
}

/// A folder of this process, removed when dropped.
#[derive(Debug)]
pub struct TempDir(pub PathBuf);

impl TempDir {
    pub fn new(tag: &str) -> Result<Self, BenchError> {
        static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir =
            std::env::temp_dir().join(format!("hilrig-bench-{tag}-{}-{n}", std::process::id()));
        std::fs::create_dir_all(&dir).map_err(|e| BenchError::io("creating a temp folder", e))?;
        Ok(Self(dir))
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// How a receiving side waits.
struct Waiter {
    wait: Wait,
    listener: Option<Listener<ipc::Service>>,
    backoff: Backoff,
}

impl Waiter {
    fn until<T>(
        &mut self,
        timeout_ns: u64,
        mut take: impl FnMut() -> Result<Option<T>, BenchError>,
    ) -> Result<Option<T>, BenchError> {
        let start = monotonic_ns();
        self.backoff.reset();
        loop {
            if let Some(v) = take()? {
                return Ok(Some(v));
            }
            let waited = monotonic_ns() - start;
            if waited > timeout_ns {
                return Ok(None);
            }
            let block = match self.wait {
                Wait::Spin => false,
                Wait::Hybrid => waited > HYBRID_SPIN.as_nanos() as u64,
                Wait::Event => true,
                Wait::Backoff => {
                    self.backoff.snooze(&mut MonotonicClock);
                    continue;
                }
            };
            match (&self.listener, block) {
                (Some(l), true) => {
                    let left = Duration::from_nanos((timeout_ns - waited).min(100_000_000));
                    l.timed_wait(|_| {}, left)
                        .map_err(|e| iceoryx("waiting on an event", e))?;
                }
                _ => core::hint::spin_loop(),
            }
        }
    }
}

/// iceoryx2 through the rig's own ports (`bus::ports`), plus an event per direction for the
/// waits that block.
struct IoxLink<Out: Sample, In: Sample> {
    publisher: RigPublisher<Out>,
    subscriber: RigSubscriber<In>,
    notifier: Option<Notifier<ipc::Service>>,
    waiter: Waiter,
    _node: RigNode,
    _events: Option<Node<ipc::Service>>,
}

fn blocks(wait: Wait) -> bool {
    matches!(wait, Wait::Event | Wait::Hybrid)
}

/// The event services of a round-trip namespace: `to` is the direction's topic.
fn event(
    node: &Node<ipc::Service>,
    namespace: &Namespace,
    to: impl Into<bus::TopicName>,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, BenchError> {
    let name = format!("{}/event", namespace.service(to));
    let service = ServiceName::new(&name).map_err(|e| iceoryx(&name, e))?;
    node.service_builder(&service)
        .event()
        .open_or_create()
        .map_err(|e| iceoryx(&name, e))
}

impl<Out: Sample, In: Sample> IoxLink<Out, In> {
    fn open(
        namespace: &Namespace,
        role: &str,
        wait: Wait,
        out_topic: Topic<Out>,
        in_topic: Topic<In>,
        mut peer_alive: impl FnMut() -> bool,
    ) -> Result<Self, BenchError> {
        let node = RigNode::new(namespace, role, Qos::Realtime)?;
        let outgoing = node.topic(out_topic)?;
        let incoming = node.topic(in_topic)?;
        let publisher = outgoing.publisher(Arc::new(AtomicBool::new(false)))?;
        let (events, notifier, listener) = if blocks(wait) {
            let events = NodeBuilder::new()
                .signal_handling_mode(SignalHandlingMode::Disabled)
                .create::<ipc::Service>()
                .map_err(|e| iceoryx("creating an iceoryx2 node", e))?;
            let out_ev = event(&events, namespace, out_topic)?;
            let in_ev = event(&events, namespace, in_topic)?;
            let notifier = out_ev
                .notifier_builder()
                .create()
                .map_err(|e| iceoryx("creating a notifier", e))?;
            let listener = in_ev
                .listener_builder()
                .create()
                .map_err(|e| iceoryx("creating a listener", e))?;
            (Some(events), Some(notifier), Some(listener))
        } else {
            (None, None, None)
        };
        // Subscribe once the other side publishes: connected from its first sample on.
        let started = monotonic_ns();
        while incoming.publishers() == 0 {
            if !peer_alive() || monotonic_ns() - started > GIVE_UP_NS {
                return Err(BenchError::Failed(format!(
                    "no publisher on `{}`",
                    incoming.service()
                )));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        let subscriber = incoming.subscriber(64)?;
        ports::connect(&publisher)?;
        Ok(Self {
            publisher,
            subscriber,
            notifier,
            waiter: Waiter {
                wait,
                listener,
                backoff: Backoff::lockstep(),
            },
            _node: node,
            _events: events,
        })
    }
}

impl IoxLink<State, WireCommand> {
    fn client(namespace: &Namespace, wait: Wait, peer: &mut Child) -> Result<Self, BenchError> {
        Self::open(
            namespace,
            "bench-plant",
            wait,
            bus::PLANT_STATE,
            bus::COMMAND,
            || matches!(peer.try_wait(), Ok(None)),
        )
    }
}

impl IoxLink<WireCommand, State> {
    fn peer(namespace: &Namespace, wait: Wait) -> Result<Self, BenchError> {
        Self::open(
            namespace,
            "bench-controller",
            wait,
            bus::COMMAND,
            bus::PLANT_STATE,
            || true,
        )
    }
}

impl<Out: Sample, In: Sample> Link<Out, In> for IoxLink<Out, In> {
    fn send(&mut self, value: &Out) -> Result<(), BenchError> {
        ports::publish(&self.publisher, *value)?;
        if let Some(n) = &self.notifier {
            n.notify().map_err(|e| iceoryx("notifying", e))?;
        }
        Ok(())
    }

    fn recv(&mut self, timeout_ns: u64) -> Result<Option<In>, BenchError> {
        let subscriber = &self.subscriber;
        self.waiter
            .until(timeout_ns, || Ok(ports::take(subscriber)?))
    }
}

enum Socket {
    Udp(UdpSocket),
    Unix(UnixDatagram),
}

/// A datagram socket carrying the samples' bytes.
struct SocketLink<Out, In> {
    socket: Socket,
    poll: bool,
    buf: [u8; 512],
    _types: core::marker::PhantomData<fn(Out) -> In>,
}

impl<Out: Sample, In: Sample> SocketLink<Out, In> {
    fn new(socket: Socket, poll: bool) -> Result<Self, BenchError> {
        let err = |e| BenchError::io("setting up a socket", e);
        match &socket {
            Socket::Udp(s) => {
                s.set_nonblocking(poll).map_err(err)?;
                s.set_read_timeout(Some(Duration::from_millis(100)))
                    .map_err(err)?;
            }
            Socket::Unix(s) => {
                s.set_nonblocking(poll).map_err(err)?;
                s.set_read_timeout(Some(Duration::from_millis(100)))
                    .map_err(err)?;
            }
        }
        Ok(Self {
            socket,
            poll,
            buf: [0; 512],
            _types: core::marker::PhantomData,
        })
    }
}

const HELLO: &[u8] = b"hello";

impl SocketLink<State, WireCommand> {
    fn udp_client(r: &Rendezvous, poll: bool) -> Result<Self, BenchError> {
        let socket = r
            .udp
            .as_ref()
            .and_then(|s| s.try_clone().ok())
            .ok_or_else(|| BenchError::Failed("no UDP socket".into()))?;
        socket
            .set_read_timeout(Some(Duration::from_secs(5)))
            .map_err(|e| BenchError::io("UDP", e))?;
        let mut hello = [0u8; 16];
        let (_, from) = socket
            .recv_from(&mut hello)
            .map_err(|e| BenchError::io("waiting for the UDP peer", e))?;
        socket
            .connect(from)
            .map_err(|e| BenchError::io("UDP connect", e))?;
        Self::new(Socket::Udp(socket), poll)
    }

    fn unix_client(r: &Rendezvous, poll: bool) -> Result<Self, BenchError> {
        let dir = &r
            .dir
            .as_ref()
            .ok_or_else(|| BenchError::Failed("no folder".into()))?
            .0;
        let socket = UnixDatagram::bind(dir.join("plant.sock"))
            .map_err(|e| BenchError::io("binding a Unix socket", e))?;
        socket
            .set_read_timeout(Some(Duration::from_secs(5)))
            .map_err(|e| BenchError::io("Unix socket", e))?;
        let mut hello = [0u8; 16];
        socket
            .recv(&mut hello)
            .map_err(|e| BenchError::io("waiting for the Unix-socket peer", e))?;
        socket
            .connect(dir.join("controller.sock"))
            .map_err(|e| BenchError::io("Unix connect", e))?;
        Self::new(Socket::Unix(socket), poll)
    }
}

impl SocketLink<WireCommand, State> {
    fn udp_peer(client: &str, poll: bool) -> Result<Self, BenchError> {
        let socket =
            UdpSocket::bind("127.0.0.1:0").map_err(|e| BenchError::io("binding UDP", e))?;
        socket
            .connect(client)
            .map_err(|e| BenchError::io("UDP connect", e))?;
        socket
            .send(HELLO)
            .map_err(|e| BenchError::io("UDP hello", e))?;
        Self::new(Socket::Udp(socket), poll)
    }

    fn unix_peer(dir: &Path, poll: bool) -> Result<Self, BenchError> {
        let socket = UnixDatagram::bind(dir.join("controller.sock"))
            .map_err(|e| BenchError::io("binding a Unix socket", e))?;
        // The client binds first; retry while it is not there yet.
        let started = monotonic_ns();
        while socket.connect(dir.join("plant.sock")).is_err() {
            if monotonic_ns() - started > GIVE_UP_NS {
                return Err(BenchError::Failed(
                    "the Unix-socket client never bound".into(),
                ));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        socket
            .send(HELLO)
            .map_err(|e| BenchError::io("Unix hello", e))?;
        Self::new(Socket::Unix(socket), poll)
    }
}

impl<Out: Sample, In: Sample> Link<Out, In> for SocketLink<Out, In> {
    fn send(&mut self, value: &Out) -> Result<(), BenchError> {
        let bytes = raw::bytes_of(value);
        let sent = match &self.socket {
            Socket::Udp(s) => s.send(bytes),
            Socket::Unix(s) => s.send(bytes),
        };
        sent.map(drop).map_err(|e| BenchError::io("sending", e))
    }

    fn recv(&mut self, timeout_ns: u64) -> Result<Option<In>, BenchError> {
        let start = monotonic_ns();
        loop {
            let got = match &self.socket {
                Socket::Udp(s) => s.recv(&mut self.buf),
                Socket::Unix(s) => s.recv(&mut self.buf),
            };
            match got {
                Ok(n) => {
                    if let Some(v) = raw::from_bytes::<In>(&self.buf[..n]) {
                        return Ok(Some(v));
                    }
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    if self.poll {
                        core::hint::spin_loop();
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(BenchError::io("receiving", e)),
            }
            if monotonic_ns() - start > timeout_ns {
                return Ok(None);
            }
        }
    }
}
