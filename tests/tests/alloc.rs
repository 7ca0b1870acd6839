//! Nothing is allocated per tick by the rig's own code: the machine (drives, mechanics,
//! sensors), every control law, and the plant's tick loop on the simulated clock. Counted
//! with a counting global allocator.
//!
//! The bus itself is left out on purpose: iceoryx2 0.10 allocates one `Rc` (48 bytes) per
//! published sample inside `loan_uninit`, whatever the API used, so each process makes one
//! allocation per publish (the plant one per tick, the controller two) and ten a second for
//! its heartbeat; receiving allocates nothing. That cannot be avoided through 0.10's public API.

// A counting allocator implements `GlobalAlloc`, an unsafe trait; it only forwards to the
// system allocator.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use bus::BusError;
use bus::wire::{CommandV3, PlantStateV2};
use controller::Controller;
use plant::Machine;
use plant::emulator::{self, Ports};
use runtime::{Publish, SimulatedClock, Subscribe};
use scenario::{LawName, Mode, Scenario};

struct Counting;

thread_local! {
    /// Allocations by this thread (tests run in parallel threads).
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: forwards every call unchanged to the system allocator.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static A: Counting = Counting;

fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

fn sensors_on(s: &mut Scenario) {
    s.sensors.encoder_resolution = Some([1e4, 1e4]);
    s.sensors.position_noise = [1e-5, 1e-5];
    s.sensors.velocity_noise = [1e-4, 1e-4];
    s.sensors.delay = 5;
    s.sensors.acceleration = false;
}

/// Allocations of `ticks` closed-loop cycles after a warm-up of 20.
fn closed_loop(s: &Scenario, ticks: u64) -> u64 {
    let mut machine = Machine::new(s);
    let mut controller = Controller::new(s);
    let mut state = machine.initial_state();
    for _ in 0..20 {
        let (c, _) = controller.step(&state);
        state = machine.cycle(Some(&c), None);
    }
    let before = allocations();
    for _ in 0..ticks {
        let (c, _) = controller.step(&state);
        state = machine.cycle(Some(&c), None);
    }
    allocations() - before
}

#[test]
fn the_machine_and_every_law_allocate_nothing_per_tick() {
    for law in LawName::ALL {
        for sensors in [false, true] {
            let mut s = Scenario::default();
            s.controller.law = law;
            if sensors {
                sensors_on(&mut s);
            }
            assert_eq!(
                closed_loop(&s, 2000),
                0,
                "{} sensors {sensors}",
                law.as_str()
            );
        }
    }
}

/// The plant's loop over transports that allocate nothing: a state out, the command back at
/// once, in one slot.
struct Loop {
    slot: Option<CommandV3>,
}
struct Out<'a>(&'a std::cell::RefCell<Loop>);
struct In<'a>(&'a std::cell::RefCell<Loop>);

impl Publish<PlantStateV2> for Out<'_> {
    fn publish(&mut self, s: &PlantStateV2) -> Result<(), BusError> {
        self.0.borrow_mut().slot = Some(CommandV3::enabled(s.tick, [1.0, -1.0]));
        Ok(())
    }
    fn subscribers(&self) -> usize {
        2
    }
}

impl Subscribe<CommandV3> for In<'_> {
    fn take(&mut self) -> Result<Option<CommandV3>, BusError> {
        Ok(self.0.borrow_mut().slot.take())
    }
    fn publishers(&self) -> usize {
        1
    }
}

fn plant_loop(ticks: u64, mode: Mode) -> u64 {
    let mut s = Scenario::default();
    s.mode = mode;
    s.duration = ticks as f64 * s.period;
    sensors_on(&mut s);
    let cell = std::cell::RefCell::new(Loop { slot: None });
    let mut ports = Ports {
        states: Out(&cell),
        commands: In(&cell),
    };
    let mut clock = SimulatedClock::starting_at(1_000_000_000);
    let before = allocations();
    emulator::run(&s, &mut ports, &mut runtime::Alone, &mut clock, &|| false).unwrap();
    allocations() - before
}

/// The loop allocates only when it starts (the machine, the sensor ring): a run ten times
/// longer allocates exactly as often.
#[test]
fn the_plant_loop_allocates_nothing_per_tick() {
    for mode in [Mode::Lockstep, Mode::Realtime] {
        let (short, long) = (plant_loop(100, mode), plant_loop(1000, mode));
        assert_eq!(
            short, long,
            "{mode:?}: {short} allocations for 100 ticks, {long} for 1000"
        );
    }
}

/// The recorder's JSON encoding of every channel into its reused buffer allocates nothing
/// (what the MCAP library allocates per chunk, for its message indexes, is its own).
#[test]
fn encoding_every_channel_allocates_nothing() {
    use recording::channels::{CHANNELS, Context, Input, Sample};
    for law in LawName::ALL {
        let mut s = Scenario::default();
        s.controller.law = law;
        s.duration = 0.5;
        sensors_on(&mut s);
        let mut t = sweep::closed_loop::Trace::default();
        sweep::closed_loop::run(&s, &mut t);
        let mut cx = Context::new(&s);
        cx.origin_ns = Some(0);
        let mut buffer = Vec::with_capacity(4096);
        let samples: Vec<Sample> = (0..t.states.len())
            .flat_map(|k| {
                [
                    Sample::State(t.states[k]),
                    Sample::Command(t.commands[k]),
                    Sample::Diagnostics(t.diagnostics[k]),
                ]
            })
            .collect();
        for c in &CHANNELS {
            let before = allocations();
            let mut written = 0;
            for sample in &samples {
                if (c.encode)(Input::Sample(sample), &cx, &mut buffer).unwrap() {
                    written += 1;
                }
            }
            assert_eq!(
                allocations() - before,
                0,
                "{} on {}: {written} messages",
                law.as_str(),
                c.name
            );
        }
    }
}
