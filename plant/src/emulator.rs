//! The plant's tick loop: the rig's clock.
//!
//! Lockstep: publish state k, wait for command k, integrate. Realtime: publish state k on its
//! absolute deadline (sleep, then spin), wait for command k until half a period (by default)
//! after that deadline, else hold the last command and count a **miss**; a command that
//! arrives after its deadline is discarded and counted as **late**. Physics never waits for
//! the controller in realtime. Each state names the command applied over the interval that led
//! to it, so a recording replays exactly whatever the timing was.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use bus::ports::STALL_LIMIT;
use bus::wire::{CommandV2, NO_COMMAND, PlantStateV1, status};
use bus::{BusError, RigNode, Topic};
use runtime::{Backoff, Clock, Inbox, Outbox, Publish, Subscribe, TickSchedule};
use scenario::{Mode, Scenario};

use crate::Plant;

/// Why the loop stopped before its final state.
#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    #[error(
        "received command {received} while waiting for command {waiting_for}: is a second controller running?"
    )]
    CommandFromTheFuture { received: u64, waiting_for: u64 },
    #[error("rig-controller went away before answering state {tick}")]
    ControllerGone { tick: u64 },
    #[error("no command for tick {tick} after {seconds:.1} s: is rig-controller running?")]
    NoCommand { tick: u64, seconds: f64 },
    #[error(
        "rig-recorder took no state for {seconds} s (stopped, hung or starved of CPU?): the lockstep run ends at tick {tick}"
    )]
    RecorderStalled { tick: u64, seconds: u64 },
    #[error("publishing state {tick}: {cause}")]
    Publish { tick: u64, cause: BusError },
    #[error(transparent)]
    Bus(#[from] BusError),
}

/// The loop's inputs and outputs.
#[derive(Debug)]
pub struct Ports<S, C> {
    pub states: S,
    pub commands: C,
}

/// The plant's iceoryx2 ports.
pub type BusPorts = Ports<Outbox<PlantStateV1>, Inbox<CommandV2>>;

/// How long the plant lets new connections settle before tick 0 [ns].
///
/// iceoryx2 0.10 connects lazily; a subscriber whose connection is still being set up while the
/// first sample goes out can miss it (seen about once in 600 short lockstep runs). A sample
/// lost anyway shows up as a `gap` in the recording.
pub const SETTLE_NS: u64 = 20_000_000;

impl BusPorts {
    /// Opens the plant's topics; `stop` ends a blocked lockstep publish.
    pub fn open(node: &RigNode, stop: Arc<AtomicBool>) -> Result<Self, BusError> {
        let states = node.topic::<PlantStateV1>(Topic::PlantState)?;
        let commands = node.topic::<CommandV2>(Topic::Command)?;
        Ok(Self {
            states: Outbox {
                publisher: states.publisher(stop)?,
                topic: states,
            },
            commands: Inbox {
                subscriber: commands.subscriber(64)?,
                topic: commands,
            },
        })
    }

    /// Whether the controller and the recorder are there.
    pub fn peers_ready(&self) -> bool {
        self.states.subscribers() >= 2 && self.commands.publishers() >= 1
    }

    /// Connects the state publisher to its subscribers before tick 0.
    pub fn connect(&self, clock: &mut impl Clock) -> Result<(), BusError> {
        bus::ports::connect(&self.states.publisher)?;
        let until = clock.now_ns() + SETTLE_NS;
        clock.sleep_until(until, 0);
        bus::ports::connect(&self.states.publisher)
    }
}

/// The command currently applied, kept when a new one misses its deadline.
#[derive(Debug, Clone, Copy)]
struct Held {
    force: [f64; 2],
    tick: u64,
}

/// Runs ticks 0..=N and returns the last state published (FINAL; FAULT if it became
/// non-finite; STOPPED if `stop` was raised first).
pub fn run<S, C>(
    scenario: &Scenario,
    ports: &mut Ports<S, C>,
    clock: &mut impl Clock,
    stop: &dyn Fn() -> bool,
) -> Result<PlantStateV1, PlantError>
where
    S: Publish<PlantStateV1>,
    C: Subscribe<CommandV2>,
{
    let mut plant = Plant::new(scenario);
    let last_tick = scenario.ticks();
    let period_ns = (scenario.period * 1e9).round() as u64;
    let spin_ns = (scenario.realtime.spin * 1e9) as u64;
    let window_ns = (period_ns as f64 * scenario.realtime.command_deadline) as u64;
    let schedule = TickSchedule::new(clock.now_ns(), period_ns);
    let mut state = plant.initial_state();
    let mut held = Held {
        force: [0.0; 2],
        tick: NO_COMMAND,
    };
    let (mut missed, mut late) = (0u64, 0u64);
    loop {
        let k = state.tick;
        let stopping = stop();
        if k >= last_tick || stopping || state.status & status::FAULT != 0 {
            state.status |= status::FINAL;
            if stopping && k < last_tick {
                state.status |= status::STOPPED;
            }
        }
        state.missed_commands = missed;
        state.late_commands = late;
        match scenario.mode {
            Mode::Lockstep => {
                state.published_ns = clock.now_ns();
                state.scheduled_ns = state.published_ns;
            }
            Mode::Realtime => {
                clock.sleep_until(schedule.deadline(k), spin_ns);
                state.published_ns = clock.now_ns();
                state.scheduled_ns = schedule.deadline(k);
            }
        }
        ports.states.publish(&state).map_err(|cause| match cause {
            // In lockstep the controller is never more than one state behind (the plant waits
            // for its command), so a subscriber that holds the plant back is the recorder.
            BusError::Undelivered if !stop() => PlantError::RecorderStalled {
                tick: k,
                seconds: STALL_LIMIT.as_secs(),
            },
            cause => PlantError::Publish { tick: k, cause },
        })?;
        if state.is_final() {
            return Ok(state);
        }
        let command = match scenario.mode {
            Mode::Lockstep => Some(wait_for_command(&mut ports.commands, k, clock, stop)?),
            Mode::Realtime => command_by_deadline(
                &mut ports.commands,
                k,
                schedule.deadline(k) + window_ns,
                clock,
                &mut late,
            )?,
        };
        let mut flags = 0;
        if let Some(c) = command {
            held = Held {
                force: c.force,
                tick: c.tick,
            };
        } else {
            missed += 1;
            flags |= status::HELD;
        }
        let step = plant.step(held.force);
        state = plant.state_after(&step, held.tick);
        state.status |= flags;
    }
}

/// How long the lockstep plant waits for a command: longer than [`STALL_LIMIT`], so that a
/// controller held back by a stalled recorder gives up first, with an error naming the
/// recorder, and the plant then sees the controller go.
pub const COMMAND_WAIT_LIMIT: std::time::Duration =
    std::time::Duration::from_secs(STALL_LIMIT.as_secs() + 5);

/// Lockstep: waits for command k, however long, unless the controller went away, stalled past
/// [`COMMAND_WAIT_LIMIT`], or a stop request has waited 2 s.
fn wait_for_command(
    commands: &mut impl Subscribe<CommandV2>,
    k: u64,
    clock: &mut impl Clock,
    stop: &dyn Fn() -> bool,
) -> Result<CommandV2, PlantError> {
    let mut backoff = Backoff::lockstep();
    let started = clock.now_ns();
    let mut polls = 0u64;
    loop {
        while let Some(c) = commands.take()? {
            if c.tick == k {
                return Ok(c);
            }
            if c.tick > k {
                return Err(PlantError::CommandFromTheFuture {
                    received: c.tick,
                    waiting_for: k,
                });
            }
        }
        polls += 1;
        if polls.is_multiple_of(256) {
            if commands.publishers() == 0 {
                return Err(PlantError::ControllerGone { tick: k });
            }
            let waited = clock.now_ns() - started;
            if waited > COMMAND_WAIT_LIMIT.as_nanos() as u64 || (stop() && waited > 2_000_000_000) {
                return Err(PlantError::NoCommand {
                    tick: k,
                    seconds: waited as f64 * 1e-9,
                });
            }
        }
        backoff.snooze(clock);
    }
}

/// Realtime: takes command k if it arrives before `deadline_ns`; older commands are late and
/// discarded.
fn command_by_deadline(
    commands: &mut impl Subscribe<CommandV2>,
    k: u64,
    deadline_ns: u64,
    clock: &mut impl Clock,
    late: &mut u64,
) -> Result<Option<CommandV2>, PlantError> {
    let mut backoff = Backoff::realtime();
    loop {
        while let Some(c) = commands.take()? {
            if c.tick == k {
                return Ok(Some(c));
            }
            if c.tick < k {
                *late += 1;
            }
        }
        if clock.now_ns() >= deadline_ns {
            return Ok(None);
        }
        backoff.snooze(clock);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use runtime::{Pause, SimulatedClock};
    use std::cell::RefCell;
    use std::collections::VecDeque;
    use std::rc::Rc;

    const PERIOD_NS: u64 = 1_000_000;

    /// A scripted controller: answers state k with force `[k, 1]` after `latency(k)` ns of
    /// simulated time, or never (`None`).
    struct Script {
        clock: SimulatedClock,
        latency: Box<dyn Fn(u64) -> Option<u64>>,
        in_flight: VecDeque<(u64, CommandV2)>,
        states: Vec<PlantStateV1>,
        alive: bool,
    }

    struct States(Rc<RefCell<Script>>);
    struct Commands(Rc<RefCell<Script>>);

    fn force(k: u64) -> [f64; 2] {
        [k as f64, 1.0]
    }

    impl Publish<PlantStateV1> for States {
        fn publish(&mut self, s: &PlantStateV1) -> Result<(), BusError> {
            let mut script = self.0.borrow_mut();
            script.states.push(*s);
            if let Some(latency) = (script.latency)(s.tick) {
                let due = script.clock.now_ns() + latency;
                script
                    .in_flight
                    .push_back((due, CommandV2::at(s.tick, force(s.tick))));
            }
            Ok(())
        }
        fn subscribers(&self) -> usize {
            2
        }
    }

    impl Subscribe<CommandV2> for Commands {
        fn take(&mut self) -> Result<Option<CommandV2>, BusError> {
            let mut script = self.0.borrow_mut();
            let now = script.clock.now_ns();
            match script.in_flight.front() {
                Some((due, _)) if *due <= now => Ok(script.in_flight.pop_front().map(|(_, c)| c)),
                _ => Ok(None),
            }
        }
        fn publishers(&self) -> usize {
            usize::from(self.0.borrow().alive)
        }
    }

    fn scenario(mode: Mode, ticks: u64) -> Scenario {
        let mut s = Scenario::default();
        s.mode = mode;
        s.duration = ticks as f64 * s.period;
        s
    }

    /// Runs the loop against the script on a simulated clock starting at 1 s; returns the
    /// result, every state published, and the clock.
    fn drive(
        s: &Scenario,
        latency: impl Fn(u64) -> Option<u64> + 'static,
        clock: &mut impl Clock,
        sim: SimulatedClock,
        alive: bool,
        stop: &dyn Fn() -> bool,
    ) -> (Result<PlantStateV1, PlantError>, Vec<PlantStateV1>) {
        let script = Rc::new(RefCell::new(Script {
            clock: sim,
            latency: Box::new(latency),
            in_flight: VecDeque::new(),
            states: Vec::new(),
            alive,
        }));
        let mut ports = Ports {
            states: States(script.clone()),
            commands: Commands(script.clone()),
        };
        let result = run(s, &mut ports, clock, stop);
        let states = std::mem::take(&mut script.borrow_mut().states);
        (result, states)
    }

    fn realtime(ticks: u64, latency: impl Fn(u64) -> Option<u64> + 'static) -> Vec<PlantStateV1> {
        let clock = SimulatedClock::starting_at(1_000_000_000);
        let (result, states) = drive(
            &scenario(Mode::Realtime, ticks),
            latency,
            &mut clock.clone(),
            clock,
            true,
            &|| false,
        );
        result.unwrap();
        states
    }

    #[test]
    fn realtime_on_time_is_lockstep_and_keeps_an_absolute_schedule() {
        let states = realtime(50, |_| Some(100_000));
        let clock = SimulatedClock::default();
        let (result, lockstep) = drive(
            &scenario(Mode::Lockstep, 50),
            |_| Some(100_000),
            &mut clock.clone(),
            clock,
            true,
            &|| false,
        );
        assert!(result.unwrap().is_final());
        assert_eq!(states.len(), 51);
        for (k, (rt, ls)) in states.iter().zip(&lockstep).enumerate() {
            let k = k as u64;
            assert_eq!((rt.q, rt.qd, rt.force), (ls.q, ls.qd, ls.force), "tick {k}");
            assert_eq!(rt.scheduled_ns, 1_000_000_000 + k * PERIOD_NS);
            assert_eq!(
                rt.published_ns, rt.scheduled_ns,
                "the simulated clock wakes on time"
            );
            assert_eq!((rt.missed_commands, rt.late_commands), (0, 0));
            assert_eq!(rt.applied_command, k.checked_sub(1).unwrap_or(NO_COMMAND));
        }
    }

    /// Command 5 arrives 0.7 ms after state 5, past the 0.5 ms window: the plant holds command
    /// 4 over interval 5 (state 6 says so), counts a miss, and counts command 5 as late when it
    /// turns up while the plant waits for command 6.
    #[test]
    fn a_command_past_its_deadline_is_held_missed_and_then_late() {
        let states = realtime(20, |k| Some(if k == 5 { 700_000 } else { 100_000 }));
        let s6 = states[6];
        assert_ne!(s6.status & status::HELD, 0);
        assert_eq!((s6.applied_command, s6.missed_commands), (4, 1));
        assert_eq!(s6.force, force(4), "the held command's force was applied");
        assert_eq!(states[6].late_commands, 0);
        assert_eq!(
            states[7].late_commands, 1,
            "command 5 arrived during tick 6"
        );
        assert_eq!(states[7].applied_command, 6);
        assert_eq!(states[7].status & status::HELD, 0);
        assert_eq!(states[20].missed_commands, 1);
    }

    /// A controller that stops answering leaves the plant ticking on time with the last command
    /// held, one miss per tick.
    #[test]
    fn a_silent_controller_is_a_miss_every_tick_and_the_plant_keeps_time() {
        let states = realtime(30, |k| (k < 10).then_some(100_000));
        let last = states.last().unwrap();
        assert!(last.is_final());
        assert_eq!(last.missed_commands, 20);
        assert_eq!(last.applied_command, 9);
        assert_eq!(last.scheduled_ns, 1_000_000_000 + 30 * PERIOD_NS);
    }

    /// A clock whose wake-ups are late by a scripted amount: the plant descheduled.
    struct LateWakeups {
        inner: SimulatedClock,
        late: Vec<u64>,
        sleeps: usize,
    }

    impl Clock for LateWakeups {
        fn now_ns(&self) -> u64 {
            self.inner.now_ns()
        }
        fn pause(&mut self, pause: Pause) {
            self.inner.pause(pause)
        }
        fn sleep_until(&mut self, at_ns: u64, spin_ns: u64) -> u64 {
            let n = self.sleeps;
            self.sleeps += 1;
            self.inner.sleep_until(at_ns, spin_ns);
            self.inner.advance(self.late.get(n).copied().unwrap_or(0));
            self.inner.now_ns() - at_ns
        }
    }

    /// The plant wakes 1.5 ms late for tick 3: state 3 shows the period error, its command
    /// misses, and tick 4 is still scheduled on the absolute grid (no drift).
    #[test]
    fn a_late_wake_up_is_a_period_error_without_drift() {
        let sim = SimulatedClock::starting_at(1_000_000_000);
        let mut late = vec![0; 64];
        late[3] = 1_500_000;
        let mut clock = LateWakeups {
            inner: sim.clone(),
            late,
            sleeps: 0,
        };
        let (result, states) = drive(
            &scenario(Mode::Realtime, 10),
            |_| Some(100_000),
            &mut clock,
            sim,
            true,
            &|| false,
        );
        result.unwrap();
        let s3 = states[3];
        assert_eq!(s3.published_ns - s3.scheduled_ns, 1_500_000);
        // Its command came 0.1 ms after publication, within 0.5 ms of publication but past
        // 0.5 ms after the scheduled time: a miss.
        assert_eq!(states[4].missed_commands, 1);
        assert_eq!(states[4].scheduled_ns, 1_000_000_000 + 4 * PERIOD_NS);
        assert_eq!(states[5].published_ns, states[5].scheduled_ns);
    }

    #[test]
    fn lockstep_waits_for_a_slow_controller_and_fails_on_a_vanished_or_silent_one() {
        // A slow controller (5 ms per answer) changes nothing in lockstep.
        let clock = SimulatedClock::default();
        let (result, states) = drive(
            &scenario(Mode::Lockstep, 10),
            |_| Some(5_000_000),
            &mut clock.clone(),
            clock,
            true,
            &|| false,
        );
        assert!(result.unwrap().is_final());
        assert!(states.iter().all(|s| s.missed_commands == 0));

        let clock = SimulatedClock::default();
        let (result, _) = drive(
            &scenario(Mode::Lockstep, 10),
            |k| (k < 3).then_some(1_000),
            &mut clock.clone(),
            clock,
            false,
            &|| false,
        );
        assert!(matches!(
            result,
            Err(PlantError::ControllerGone { tick: 3 })
        ));

        let clock = SimulatedClock::default();
        let (result, _) = drive(
            &scenario(Mode::Lockstep, 10),
            |k| (k < 3).then_some(1_000),
            &mut clock.clone(),
            clock.clone(),
            true,
            &|| false,
        );
        match result {
            Err(PlantError::NoCommand { tick: 3, seconds }) => assert!(seconds > 10.0),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_stop_request_ends_the_run_with_a_final_stopped_state() {
        let clock = SimulatedClock::default();
        let stop_after = clock.clone();
        let (result, states) = drive(
            &scenario(Mode::Lockstep, 1000),
            |_| Some(1_000),
            &mut clock.clone(),
            clock,
            true,
            &move || stop_after.now_ns() > 50_000,
        );
        let last = result.unwrap();
        assert_eq!(
            last.status & (status::FINAL | status::STOPPED),
            status::FINAL | status::STOPPED
        );
        assert!(states.len() < 1001);
        assert_eq!(states.last().unwrap().tick, last.tick);
    }
}
