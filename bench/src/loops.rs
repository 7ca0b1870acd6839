//! Heap allocations per tick in each process loop: the loops the binaries run
//! (`plant::emulator::run`, `controller::process::run`, `recorder::process::run` with the
//! real MCAP writer), each in a thread of this process, over the real iceoryx2 transport on a
//! namespace of their own, counted by [`crate::alloc::Counting`].
//!
//! Each loop's publishers and the recorder's writer are wrapped: the wrapper reads the thread's
//! count around every `publish` (what iceoryx2 allocates inside it) and at the ticks that open
//! and close the steady-state window, so the report separates what the rig allocates from what
//! iceoryx2 allocates per published sample.

use std::cell::RefCell;
use std::rc::Rc;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use bus::wire::heartbeat;
use bus::{BusError, Namespace, RigNode, Role};
use controller::Controller;
use recorder::assemble::{Assembler, Sink};
use recording::RecordingError;
use recording::channels::Format;
use recording::channels::Sample;
use recording::writer::RecordingWriter;
use runtime::peers::{PeerEvent, Peers, Watch};
use runtime::{Clock, MonotonicClock, Publish};
use scenario::{Mode, Scenario};
use serde::{Deserialize, Serialize};

use crate::BenchError;
use crate::alloc::{self, Allocs};
use crate::roundtrip::TempDir;

/// How long a blocked lockstep publish waits for a stuck subscriber.
const STALL: Duration = Duration::from_secs(10);

/// One loop's steady state.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LoopAllocations {
    pub process: String,
    /// Ticks in the window.
    pub ticks: u64,
    /// What the rig's own code allocated in the window (everything but iceoryx2's publish of
    /// the loop's samples and the heartbeats).
    pub rig: u64,
    pub rig_per_tick: f64,
    /// Samples published in the window.
    pub publishes: u64,
    /// What iceoryx2 allocated inside those publishes.
    pub iceoryx2: u64,
    pub iceoryx2_per_publish: f64,
    pub iceoryx2_bytes_per_publish: f64,
    /// What the heartbeats (one iceoryx2 publish every 100 ms) allocated in the window, and
    /// per second of it.
    pub heartbeat: u64,
    pub heartbeat_per_s: f64,
    /// What the recorder's writer allocated in the window (the MCAP library: a new message
    /// index per channel and chunk), and per tick.
    pub writer: u64,
    pub writer_per_tick: f64,
}

/// What one thread counted.
#[derive(Debug, Default)]
struct Tally {
    window: (u64, u64),
    start: Option<(Allocs, std::time::Instant)>,
    end: Option<(Allocs, std::time::Instant)>,
    inside: Allocs,
    publishes: u64,
    heartbeat: Allocs,
    /// Inside the recorder's writer: JSON encoding (which allocates nothing: see
    /// tests/tests/alloc.rs) and the MCAP library's chunks and message indexes.
    writer: Allocs,
}

impl Tally {
    fn new(window: (u64, u64)) -> Rc<RefCell<Self>> {
        Rc::new(RefCell::new(Self {
            window,
            ..Self::default()
        }))
    }

    /// Marks tick `tick` (before its first publish or record).
    fn mark(&mut self, tick: u64) {
        if tick == self.window.0 && self.start.is_none() {
            self.start = Some((alloc::now(), std::time::Instant::now()));
        }
        if tick == self.window.1 && self.end.is_none() {
            self.end = Some((alloc::now(), std::time::Instant::now()));
        }
    }

    fn in_window(&self, tick: u64) -> bool {
        (self.window.0..self.window.1).contains(&tick)
    }

    fn result(&self, process: &str) -> Result<LoopAllocations, BenchError> {
        let (Some((start, t0)), Some((end, t1))) = (self.start, self.end) else {
            return Err(BenchError::Failed(format!(
                "{process}: the run ended before the window closed"
            )));
        };
        let ticks = self.window.1 - self.window.0;
        let rig = (end - start)
            .count
            .saturating_sub(self.inside.count + self.heartbeat.count + self.writer.count);
        let per = |x: u64, n: u64| if n == 0 { 0.0 } else { x as f64 / n as f64 };
        let seconds = (t1 - t0).as_secs_f64();
        Ok(LoopAllocations {
            process: process.to_string(),
            ticks,
            rig,
            rig_per_tick: per(rig, ticks),
            publishes: self.publishes,
            iceoryx2: self.inside.count,
            iceoryx2_per_publish: per(self.inside.count, self.publishes),
            iceoryx2_bytes_per_publish: per(self.inside.bytes, self.publishes),
            heartbeat: self.heartbeat.count,
            writer: self.writer.count,
            writer_per_tick: per(self.writer.count, ticks),
            heartbeat_per_s: if seconds > 0.0 {
                self.heartbeat.count as f64 / seconds
            } else {
                0.0
            },
        })
    }
}

/// A publisher that counts the thread's allocations inside each publish.
struct Counted<P> {
    inner: P,
    tally: Rc<RefCell<Tally>>,
}

impl<T: bus::wire::Sample, P: Publish<T>> Publish<T> for Counted<P> {
    fn publish(&mut self, sample: &T) -> Result<(), BusError> {
        let tick = sample.tick();
        self.tally.borrow_mut().mark(tick);
        let before = alloc::now();
        let result = self.inner.publish(sample);
        self.count(tick, before);
        result
    }

    fn publish_first(&mut self, sample: &T, expected: usize) -> Result<(), BusError> {
        let tick = sample.tick();
        self.tally.borrow_mut().mark(tick);
        let before = alloc::now();
        let result = self.inner.publish_first(sample, expected);
        self.count(tick, before);
        result
    }

    fn subscribers(&self) -> usize {
        self.inner.subscribers()
    }
}

impl<P> Counted<P> {
    fn count(&self, tick: u64, before: Allocs) {
        let inside = alloc::now() - before;
        let mut t = self.tally.borrow_mut();
        if t.in_window(tick) {
            t.inside += inside;
            t.publishes += 1;
        }
    }
}

/// The process's heartbeats ([`Peers`]): what their polls allocate inside the window (one
/// iceoryx2 publish per beat, ten a second) is counted apart from the rig's per-tick code.
struct Beating<'a> {
    inner: &'a mut Peers,
    tally: Rc<RefCell<Tally>>,
}

impl Watch for Beating<'_> {
    fn poll(&mut self, now_ns: u64, tick: u64) -> Result<Option<PeerEvent>, BusError> {
        let before = alloc::now();
        let result = self.inner.poll(now_ns, tick);
        let inside = alloc::now() - before;
        let mut t = self.tally.borrow_mut();
        if t.start.is_some() && t.end.is_none() {
            t.heartbeat += inside;
        }
        result
    }
    fn raise(&mut self, flags: u32) {
        self.inner.raise(flags)
    }
    fn is_lost(&self, role: Role) -> bool {
        self.inner.is_lost(role)
    }
    fn is_ready(&self, role: Role) -> bool {
        self.inner.is_ready(role)
    }
    fn losses(&self) -> Vec<runtime::peers::LostPeer> {
        self.inner.losses()
    }
    fn timeout_ns(&self) -> u64 {
        self.inner.timeout_ns()
    }
    fn settle(&mut self, now_ns: u64) {
        self.inner.settle(now_ns)
    }
}

/// The recorder's writer, marking the window at the states.
struct Marked<'a, W: std::io::Write + std::io::Seek> {
    writer: &'a mut RecordingWriter<W>,
    tally: Rc<RefCell<Tally>>,
}

impl<W: std::io::Write + std::io::Seek> Sink for Marked<'_, W> {
    fn sample(&mut self, sample: &Sample) -> Result<(), RecordingError> {
        if let Sample::State(s) = sample {
            self.tally.borrow_mut().mark(s.tick);
        }
        let before = alloc::now();
        let result = self.writer.write_sample(sample);
        let inside = alloc::now() - before;
        let mut t = self.tally.borrow_mut();
        if t.start.is_some() && t.end.is_none() {
            t.writer += inside;
        }
        result
    }

    fn event(&mut self, tick: u64, kind: &str, detail: String) -> Result<(), RecordingError> {
        self.writer.write_event(tick, kind, detail)
    }
}

/// The bench's scenario, run for `seconds` in lockstep.
pub fn scenario(seconds: f64) -> Result<Scenario, BenchError> {
    let mut s = Scenario::from_toml(crate::SCENARIO, "<embedded rfpt-disturbed.toml>")?;
    s.mode = Mode::Lockstep;
    s.duration = seconds;
    s.validate("seconds")?;
    Ok(s)
}

/// The counted ticks of a run of `scenario`: the first fifth (start-up) and the last ten ticks
/// (the end) left out.
pub fn window(scenario: &Scenario) -> (u64, u64) {
    let ticks = scenario.ticks();
    (ticks / 5, ticks.saturating_sub(10))
}

/// [`measure`] in `rig-bench-helper loops`, the binary whose allocator counts.
pub fn counted_by_helper(seconds: f64, format: Format) -> Result<Vec<LoopAllocations>, BenchError> {
    let out = std::process::Command::new(crate::helper_binary()?)
        .arg("loops")
        .arg(seconds.to_string())
        .arg(format!("--format={format}"))
        .stdin(std::process::Stdio::null())
        .output()
        .map_err(|e| BenchError::io("running rig-bench-helper loops", e))?;
    if !out.status.success() {
        return Err(BenchError::Failed(format!(
            "rig-bench-helper loops failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    serde_json::from_slice(&out.stdout)
        .map_err(|e| BenchError::Failed(format!("rig-bench-helper loops printed no counts: {e}")))
}

/// Runs the three loops on `scenario` (lockstep) and counts ticks `window.0..window.1`.
pub fn measure(
    scenario: &Scenario,
    window: (u64, u64),
    format: Format,
) -> Result<Vec<LoopAllocations>, BenchError> {
    if !alloc::installed() {
        return Err(BenchError::Failed(
            "the counting allocator is not this binary's global allocator".into(),
        ));
    }
    let mut scenario = scenario.clone();
    scenario.mode = Mode::Lockstep;
    if window.0 >= window.1 || scenario.ticks() <= window.1 {
        return Err(BenchError::Failed(format!(
            "a run of {} ticks has no window of ticks {} to {} to count",
            scenario.ticks(),
            window.0,
            window.1
        )));
    }
    let namespace = crate::fresh_namespace("alloc")?;
    let dir = TempDir::new("alloc")?;
    let stop = Arc::new(AtomicBool::new(false));
    std::thread::scope(|scope| {
        let recorder = {
            let (ns, s, stop) = (&namespace, &scenario, stop.clone());
            let path = dir.0.join("alloc.mcap");
            scope.spawn(move || guarded(&stop, || record(ns, s, window, &path, &stop, format)))
        };
        let controller = {
            let (ns, s, stop) = (&namespace, &scenario, stop.clone());
            scope.spawn(move || guarded(&stop, || control(ns, s, window, &stop)))
        };
        let plant = {
            let (ns, s, stop) = (&namespace, &scenario, stop.clone());
            scope.spawn(move || guarded(&stop, || emulate(ns, s, window, &stop)))
        };
        let join = |h: std::thread::ScopedJoinHandle<'_, Result<LoopAllocations, BenchError>>| {
            h.join()
                .unwrap_or_else(|_| Err(BenchError::Failed("a loop panicked".into())))
        };
        Ok(vec![join(plant)?, join(controller)?, join(recorder)?])
    })
}

/// Runs `f`; a failure raises `stop`, so the other loops end too.
fn guarded<T>(
    stop: &AtomicBool,
    f: impl FnOnce() -> Result<T, BenchError>,
) -> Result<T, BenchError> {
    let r = f();
    if r.is_err() {
        stop.store(true, Ordering::Relaxed);
    }
    r
}

fn wait(stop: &AtomicBool, what: &str, mut ready: impl FnMut() -> bool) -> Result<(), BenchError> {
    let started = std::time::Instant::now();
    while !ready() {
        if stop.load(Ordering::Relaxed) || started.elapsed() > Duration::from_secs(30) {
            return Err(BenchError::Failed(format!("{what} never connected")));
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(())
}

/// The node and heartbeats of one role, as `ProcessArgs::start` makes them.
fn join(ns: &Namespace, role: Role, scenario: &Scenario) -> Result<(RigNode, Peers), BenchError> {
    let node = RigNode::new(ns, role.name(), runtime::process::qos(scenario.mode))?;
    let peers = Peers::join(
        &node,
        role,
        scenario,
        (runtime::peers::DEFAULT_PEER_TIMEOUT * 1e9) as u64,
    )?;
    Ok((node, peers))
}

/// Polls the heartbeats until both peers are present and `ready` holds (as
/// `Process::wait_for_peers` does): a peer first heard during the run would be a `joined`
/// event, whose words the window would count as the rig's allocations.
fn wait_peers(
    stop: &AtomicBool,
    what: &str,
    peers: &mut Peers,
    mut ready: impl FnMut(&Peers) -> bool,
) -> Result<(), BenchError> {
    let clock = MonotonicClock;
    wait(stop, what, || {
        while let Ok(Some(_)) = peers.poll(clock.now_ns(), bus::wire::NO_COMMAND) {}
        peers.all_present() && ready(peers)
    })
}

fn emulate(
    ns: &Namespace,
    scenario: &Scenario,
    window: (u64, u64),
    stop: &Arc<AtomicBool>,
) -> Result<LoopAllocations, BenchError> {
    let (node, mut peers) = join(ns, Role::Plant, scenario)?;
    let mut ports = plant::emulator::BusPorts::open(&node, scenario, stop.clone(), STALL)?;
    peers.raise(heartbeat::READY);
    wait_peers(stop, "the plant's peers", &mut peers, |p| {
        ports.peers_ready(p)
    })?;
    let tally = Tally::new(window);
    let mut counted = plant::emulator::Ports {
        states: Counted {
            inner: &mut ports.states,
            tally: tally.clone(),
        },
        commands: &mut ports.commands,
    };
    let mut beating = Beating {
        inner: &mut peers,
        tally: tally.clone(),
    };
    plant::emulator::run(
        scenario,
        &mut counted,
        &mut beating,
        &mut MonotonicClock,
        &|| stop.load(Ordering::Relaxed),
    )
    .map_err(|e| BenchError::Failed(format!("the plant loop: {e}")))?;
    peers.raise(heartbeat::FINISHED);
    let _ = peers.poll(MonotonicClock.now_ns(), bus::wire::NO_COMMAND);
    tally.borrow().result("rig-plant")
}

fn control(
    ns: &Namespace,
    scenario: &Scenario,
    window: (u64, u64),
    stop: &Arc<AtomicBool>,
) -> Result<LoopAllocations, BenchError> {
    let (node, mut peers) = join(ns, Role::Controller, scenario)?;
    let mut ports = controller::process::BusPorts::open(&node, scenario, stop.clone(), STALL)?;
    peers.raise(heartbeat::READY);
    wait_peers(stop, "the controller's peers", &mut peers, |_| {
        ports.peers_ready()
    })?;
    let tally = Tally::new(window);
    let mut counted = controller::process::Ports {
        states: &mut ports.states,
        commands: Counted {
            inner: &mut ports.commands,
            tally: tally.clone(),
        },
        diagnostics: Counted {
            inner: &mut ports.diagnostics,
            tally: tally.clone(),
        },
    };
    let mut beating = Beating {
        inner: &mut peers,
        tally: tally.clone(),
    };
    let mut law = Controller::new(scenario);
    controller::process::run(
        scenario,
        &mut law,
        &mut counted,
        &mut beating,
        &mut MonotonicClock,
        &|| stop.load(Ordering::Relaxed),
    )
    .map_err(|e| BenchError::Failed(format!("the controller loop: {e}")))?;
    peers.raise(heartbeat::FINISHED);
    let _ = peers.poll(MonotonicClock.now_ns(), bus::wire::NO_COMMAND);
    tally.borrow().result("rig-controller")
}

fn record(
    ns: &Namespace,
    scenario: &Scenario,
    window: (u64, u64),
    path: &std::path::Path,
    stop: &Arc<AtomicBool>,
    format: Format,
) -> Result<LoopAllocations, BenchError> {
    let (node, mut peers) = join(ns, Role::Recorder, scenario)?;
    let topics = recorder::process::open(&node)?;
    wait_peers(stop, "the recorder's publishers", &mut peers, |_| {
        recorder::process::publishers_ready(&topics)
    })?;
    let mut sources = recorder::process::subscribe(topics, node.qos().recorder_buffer())?;
    peers.raise(heartbeat::READY);
    let file = std::fs::File::create(path).map_err(|e| BenchError::io("the recording", e))?;
    let mut writer = RecordingWriter::in_format(
        std::io::BufWriter::new(file),
        path,
        scenario,
        &Default::default(),
        format,
    )
    .map_err(|e| BenchError::Failed(e.to_string()))?;
    let mut assembler = Assembler::new();
    let tally = Tally::new(window);
    let mut sink = Marked {
        writer: &mut writer,
        tally: tally.clone(),
    };
    let mut beating = Beating {
        inner: &mut peers,
        tally: tally.clone(),
    };
    recorder::process::run(
        &mut sources,
        &mut assembler,
        &mut sink,
        &mut beating,
        &mut MonotonicClock,
        recorder::process::Options::default(),
        &|| stop.load(Ordering::Relaxed),
        &mut |_| {},
    )
    .map_err(|e| BenchError::Failed(format!("the recorder loop: {e}")))?;
    let result = tally.borrow().result(match format {
        Format::Json => "rig-recorder",
        Format::Raw => "rig-recorder (format 3)",
    });
    assembler
        .finish("completed", &mut writer)
        .and_then(|_| writer.finish().map(drop))
        .map_err(|e| BenchError::Failed(e.to_string()))?;
    peers.raise(heartbeat::FINISHED);
    let _ = peers.poll(MonotonicClock.now_ns(), bus::wire::NO_COMMAND);
    result
}
