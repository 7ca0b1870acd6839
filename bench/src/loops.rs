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

use bus::{BusError, Namespace, RigNode};
use controller::Controller;
use recorder::assemble::{Assembler, Sink};
use recorder::channels::Sample;
use recorder::writer::{RecordingWriter, WriteError};
use runtime::{MonotonicClock, Publish};
use scenario::{Mode, Scenario};
use serde::Serialize;

use crate::BenchError;
use crate::alloc::{self, Allocs};
use crate::roundtrip::TempDir;

/// One loop's steady state.
#[derive(Debug, Clone, Serialize)]
pub struct LoopAllocations {
    pub process: &'static str,
    /// Ticks in the window.
    pub ticks: u64,
    /// What the rig's own code allocated in the window (everything but iceoryx2's publish).
    pub rig: u64,
    pub rig_per_tick: f64,
    /// Samples published in the window.
    pub publishes: u64,
    /// What iceoryx2 allocated inside those publishes.
    pub iceoryx2: u64,
    pub iceoryx2_per_publish: f64,
    pub iceoryx2_bytes_per_publish: f64,
}

/// What one thread counted.
#[derive(Debug, Default)]
struct Tally {
    window: (u64, u64),
    start: Option<Allocs>,
    end: Option<Allocs>,
    inside: Allocs,
    publishes: u64,
}

impl Tally {
    /// Marks tick `tick` (before its first publish or record).
    fn mark(&mut self, tick: u64) {
        let now = alloc::now();
        if tick == self.window.0 && self.start.is_none() {
            self.start = Some(now);
        }
        if tick == self.window.1 && self.end.is_none() {
            self.end = Some(now);
        }
    }

    fn in_window(&self, tick: u64) -> bool {
        (self.window.0..self.window.1).contains(&tick)
    }

    fn result(&self, process: &'static str) -> Result<LoopAllocations, BenchError> {
        let (Some(start), Some(end)) = (self.start, self.end) else {
            return Err(BenchError::Failed(format!(
                "{process}: the run ended before the window closed"
            )));
        };
        let ticks = self.window.1 - self.window.0;
        let rig = (end - start).count - self.inside.count;
        let per = |x: u64, n: u64| if n == 0 { 0.0 } else { x as f64 / n as f64 };
        Ok(LoopAllocations {
            process,
            ticks,
            rig,
            rig_per_tick: per(rig, ticks),
            publishes: self.publishes,
            iceoryx2: self.inside.count,
            iceoryx2_per_publish: per(self.inside.count, self.publishes),
            iceoryx2_bytes_per_publish: per(self.inside.bytes, self.publishes),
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
        let inside = alloc::now() - before;
        let mut t = self.tally.borrow_mut();
        if t.in_window(tick) {
            t.inside += inside;
            t.publishes += 1;
        }
        result
    }

    fn subscribers(&self) -> usize {
        self.inner.subscribers()
    }
}

/// The recorder's writer, marking the window at the states.
struct Marked<'a, W: std::io::Write + std::io::Seek> {
    writer: &'a mut RecordingWriter<W>,
    tally: Tally,
}

impl<W: std::io::Write + std::io::Seek> Sink for Marked<'_, W> {
    fn sample(&mut self, sample: &Sample) -> Result<(), WriteError> {
        if let Sample::State(s) = sample {
            self.tally.mark(s.tick);
        }
        self.writer.write_sample(sample)
    }

    fn event(&mut self, tick: u64, kind: &str, detail: String) -> Result<(), WriteError> {
        self.writer.write_event(tick, kind, detail)
    }
}

/// Runs the three loops on `scenario` (lockstep) and counts ticks `window.0..window.1`.
pub fn measure(
    scenario: &Scenario,
    window: (u64, u64),
) -> Result<Vec<LoopAllocations>, BenchError> {
    if !alloc::installed() {
        return Err(BenchError::Failed(
            "the counting allocator is not this binary's global allocator".into(),
        ));
    }
    let mut scenario = scenario.clone();
    scenario.mode = Mode::Lockstep;
    if scenario.ticks() <= window.1 {
        return Err(BenchError::Failed(
            "the run is shorter than the window".into(),
        ));
    }
    let namespace = crate::fresh_namespace("alloc")?;
    let dir = TempDir::new("alloc")?;
    let stop = Arc::new(AtomicBool::new(false));
    std::thread::scope(|scope| {
        let recorder = {
            let (ns, s, stop) = (&namespace, &scenario, stop.clone());
            let path = dir.0.join("alloc.mcap");
            scope.spawn(move || guarded(&stop, || record(ns, s, window, &path, &stop)))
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

fn emulate(
    ns: &Namespace,
    scenario: &Scenario,
    window: (u64, u64),
    stop: &Arc<AtomicBool>,
) -> Result<LoopAllocations, BenchError> {
    let node = RigNode::new(ns, "rig-plant", bus::Qos::Lockstep)?;
    let mut ports = plant::emulator::BusPorts::open(&node, stop.clone())?;
    wait(stop, "the plant's peers", || ports.peers_ready())?;
    ports.connect(&mut MonotonicClock)?;
    let tally = Rc::new(RefCell::new(Tally {
        window,
        ..Tally::default()
    }));
    let mut counted = plant::emulator::Ports {
        states: Counted {
            inner: &mut ports.states,
            tally: tally.clone(),
        },
        commands: &mut ports.commands,
    };
    plant::emulator::run(scenario, &mut counted, &mut MonotonicClock, &|| {
        stop.load(Ordering::Relaxed)
    })
    .map_err(|e| BenchError::Failed(format!("the plant loop: {e}")))?;
    tally.borrow().result("rig-plant")
}

fn control(
    ns: &Namespace,
    scenario: &Scenario,
    window: (u64, u64),
    stop: &Arc<AtomicBool>,
) -> Result<LoopAllocations, BenchError> {
    let node = RigNode::new(ns, "rig-controller", bus::Qos::Lockstep)?;
    let mut ports = controller::process::BusPorts::open(&node, stop.clone())?;
    wait(stop, "the controller's peers", || ports.peers_ready())?;
    let tally = Rc::new(RefCell::new(Tally {
        window,
        ..Tally::default()
    }));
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
    let mut law = Controller::new(scenario);
    controller::process::run(
        scenario,
        &mut law,
        &mut counted,
        &mut MonotonicClock,
        &|| stop.load(Ordering::Relaxed),
    )
    .map_err(|e| BenchError::Failed(format!("the controller loop: {e}")))?;
    let result = tally.borrow().result("rig-controller");
    result
}

fn record(
    ns: &Namespace,
    scenario: &Scenario,
    window: (u64, u64),
    path: &std::path::Path,
    stop: &Arc<AtomicBool>,
) -> Result<LoopAllocations, BenchError> {
    let node = RigNode::new(ns, "rig-recorder", bus::Qos::Lockstep)?;
    let topics = recorder::process::open(&node)?;
    wait(stop, "the recorder's publishers", || {
        recorder::process::publishers_ready(&topics)
    })?;
    let mut sources = recorder::process::subscribe(topics, node.qos().recorder_buffer())?;
    let mut writer = RecordingWriter::create(path, scenario, &Default::default())
        .map_err(|e| BenchError::Failed(e.to_string()))?;
    let mut assembler = Assembler::new();
    let mut sink = Marked {
        writer: &mut writer,
        tally: Tally {
            window,
            ..Tally::default()
        },
    };
    recorder::process::run(
        &mut sources,
        &mut assembler,
        &mut sink,
        &mut MonotonicClock,
        recorder::process::Options::default(),
        &|| stop.load(Ordering::Relaxed),
        &mut |_| {},
    )
    .map_err(|e| BenchError::Failed(format!("the recorder loop: {e}")))?;
    let result = sink.tally.result("rig-recorder");
    assembler
        .finish("completed", &mut writer)
        .and_then(|_| writer.finish().map(drop))
        .map_err(|e| BenchError::Failed(e.to_string()))?;
    result
}
