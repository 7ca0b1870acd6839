//! The controller's loop: answer every plant state with a command and the law's diagnostics,
//! in tick order. All timing is the plant's: the loop waits for the next state and answers it
//! as fast as it can. In realtime it waits as the scenario's `realtime.wait` says: `spin`
//! sleeps until shortly before the next state is due and polls; `event` blocks on the plant's
//! event; `hybrid` sleeps until shortly before, polls for a short window, then blocks.
//!
//! A controller may join a realtime run that is under way (a restarted controller taking
//! over): its first state may be any tick, and the drives it finds faulted by their watchdog
//! are reset and enabled again by [`Controller::step`].
//!
//! Its peers ([`Watch`]) are read about once a millisecond while waiting: a lost plant ends
//! the loop with an error; a lost recorder is reported at the end (the plant ends the run). A
//! stop request here is passed on to the plant, which ends the run at its next tick.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use bus::wire::{CommandV3, DiagnosticsV2, PlantStateV2, heartbeat};
use bus::{BusError, RigNode, Role};
use runtime::{
    Backoff, Clock, Inbox, LostPeer, Outbox, Pause, PeerEvent, Publish, Subscribe, Watch,
};
use scenario::{Mode, Scenario, WaitStrategy};

use crate::Controller;

/// How long the loop waits for a state after a stop request, or after the plant finished,
/// before it concludes the run is over [ns].
pub const LINGER_NS: u64 = 1_000_000_000;

/// Why the controller stopped early: its start ([`crate::session`]) or its loop.
#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    #[error(transparent)]
    Start(#[from] runtime::RuntimeError),
    #[error("expected state {expected}, received state {received}: samples were lost")]
    Lost { expected: u64, received: u64 },
    #[error("rig-plant went away after tick {after} without a final state")]
    PlantGone { after: u64 },
    #[error("{0}; no more states will come")]
    PlantLost(LostPeer),
    #[error(
        "rig-recorder took no {what} for {seconds} s (stopped, hung or starved of CPU?): the lockstep run ends at tick {tick}"
    )]
    RecorderStalled {
        what: &'static str,
        tick: u64,
        seconds: u64,
    },
    #[error("publishing {what} {tick}: {cause}")]
    Publish {
        what: &'static str,
        tick: u64,
        cause: BusError,
    },
    #[error("no state to answer: wait for the next state first")]
    NoState,
    #[error(transparent)]
    Bus(#[from] BusError),
}

/// How the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// The final state was answered; `aborted` when the plant ended the run because a peer
    /// was lost.
    Completed { ticks: u64, aborted: bool },
    /// A stop request and no state for a while.
    Interrupted { answered: u64 },
}

/// The loop's inputs and outputs.
#[derive(Debug)]
pub struct Ports<S, C, D> {
    pub states: S,
    pub commands: C,
    pub diagnostics: D,
}

/// The controller's iceoryx2 ports.
pub type BusPorts = Ports<Inbox<PlantStateV2>, Outbox<CommandV3>, Outbox<DiagnosticsV2>>;

impl BusPorts {
    /// Opens the controller's topics; `stop` ends a blocked lockstep publish, which also gives
    /// up after `stall_limit` or when the stuck subscriber's process died.
    pub fn open(
        node: &RigNode,
        scenario: &Scenario,
        stop: Arc<AtomicBool>,
        stall_limit: std::time::Duration,
    ) -> Result<Self, BusError> {
        let states = node.topic(bus::PLANT_STATE)?;
        let commands = node.topic(bus::COMMAND)?;
        let diagnostics = node.topic(bus::DIAGNOSTICS)?;
        let mut ports = Self {
            // A full buffer: a controller descheduled for a while catches up instead of
            // losing states.
            states: Inbox::new(states.subscriber(bus::ports::MAX_BUFFER)?, states),
            commands: Outbox::new(
                commands.publisher_with(stop.clone(), stall_limit)?,
                commands,
            ),
            diagnostics: Outbox::new(diagnostics.publisher_with(stop, stall_limit)?, diagnostics),
        };
        if scenario.mode == Mode::Realtime && scenario.realtime.wait != WaitStrategy::Spin {
            ports.states.listener = Some(node.event(bus::PLANT_STATE)?.listener()?);
            ports.commands.notifier = Some(node.event(bus::COMMAND)?.notifier()?);
        }
        Ok(ports)
    }

    /// Whether the plant and the recorder subscribe to what the controller publishes.
    pub fn peers_ready(&self) -> bool {
        self.commands.subscribers() >= 2 && self.diagnostics.subscribers() >= 1
    }
}

/// Polls the peers (sleeping) until one is known lost, at most the peer timeout.
fn wait_for_a_loss(peers: &mut impl Watch, clock: &mut impl Clock, tick: u64) {
    let until = clock.now_ns().saturating_add(peers.timeout_ns());
    while peers.losses().is_empty() && clock.now_ns() < until {
        let now = clock.now_ns();
        peers.settle(now);
        if peers.poll(now, tick).is_err() {
            return;
        }
        clock.pause(Pause::Sleep(10_000_000));
    }
}

/// Answers states until the final one (or a stop request, or the plant's end).
pub fn run<S, C, D, W>(
    scenario: &Scenario,
    controller: &mut Controller,
    ports: &mut Ports<S, C, D>,
    peers: &mut W,
    clock: &mut impl Clock,
    stop: &dyn Fn() -> bool,
) -> Result<Outcome, ControllerError>
where
    S: Subscribe<PlantStateV2>,
    C: Publish<CommandV3>,
    D: Publish<DiagnosticsV2>,
    W: Watch,
{
    let mut answering = Answering::new(scenario, peers, clock);
    loop {
        match answering.next(ports, peers, clock, stop, None)? {
            Next::State(state) => {
                let (command, diagnostics) = controller.step(&state);
                if let Some(outcome) =
                    answering.answer(command, diagnostics, ports, peers, clock, stop)?
                {
                    return Ok(outcome);
                }
            }
            Next::Done(outcome) => return Ok(outcome),
            Next::Timeout => {}
        }
    }
}

/// What [`Answering::next`] found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Next {
    /// The next state, to answer with [`Answering::answer`] before waiting again.
    State(PlantStateV2),
    /// The run is over without another state to answer.
    Done(Outcome),
    /// The deadline passed first.
    Timeout,
}

/// The answering loop between two calls: [`run`] is `next`, the law, `answer`, in turn; a
/// controller outside the rig (`hilrig-ffi`) makes the same calls with its own law between.
#[derive(Debug)]
pub struct Answering {
    mode: Mode,
    strategy: WaitStrategy,
    backoff: Backoff,
    period_ns: u64,
    spin_ns: u64,
    stall_seconds: u64,
    expected: Option<u64>,
    idle_since: u64,
    next_look: u64,
    next_due: Option<u64>,
    stop_passed: bool,
    plant_finished: bool,
    plant_stopped: bool,
    /// The state [`Answering::next`] returned and when it was received, until answered.
    pending: Option<(PlantStateV2, u64)>,
}

impl Answering {
    pub fn new(scenario: &Scenario, peers: &impl Watch, clock: &impl Clock) -> Self {
        Self {
            mode: scenario.mode,
            strategy: scenario.realtime.wait,
            backoff: Backoff::lockstep(),
            period_ns: (scenario.period * 1e9) as u64,
            spin_ns: (scenario.realtime.spin * 1e9) as u64,
            // The lockstep publishers give up after the peer timeout (`BusPorts::open`).
            stall_seconds: peers.timeout_ns() / 1_000_000_000,
            expected: None,
            idle_since: clock.now_ns(),
            next_look: 0,
            next_due: None,
            stop_passed: false,
            plant_finished: false,
            plant_stopped: false,
            pending: None,
        }
    }

    /// The state [`Answering::next`] returned that awaits its answer.
    pub fn pending(&self) -> Option<&PlantStateV2> {
        self.pending.as_ref().map(|(s, _)| s)
    }

    /// Waits for the next state, as the scenario's mode and wait strategy say, until
    /// `until_ns` on `clock` if given, reading the peers about once a millisecond.
    pub fn next<S, C, D, W>(
        &mut self,
        ports: &mut Ports<S, C, D>,
        peers: &mut W,
        clock: &mut impl Clock,
        stop: &dyn Fn() -> bool,
        until_ns: Option<u64>,
    ) -> Result<Next, ControllerError>
    where
        S: Subscribe<PlantStateV2>,
        W: Watch,
    {
        loop {
            if let Some(state) = self.receive(&mut ports.states, clock)? {
                return Ok(Next::State(state));
            }
            let now = clock.now_ns();
            if now >= self.next_look {
                self.next_look = now + 1_000_000;
                self.pass_on_stop(stop, peers);
                self.read_peers(now, peers)?;
                if let Some(done) = self.ended(now, stop, ports.states.publishers())? {
                    return Ok(done);
                }
            }
            if until_ns.is_some_and(|u| now >= u) {
                return Ok(Next::Timeout);
            }
            self.wait(now, &mut ports.states, clock, until_ns)?;
        }
    }

    /// The next state if one has come, checked to be the one expected: in lockstep every tick
    /// in turn from 0, in realtime any (lost states are the plant's to count).
    fn receive(
        &mut self,
        states: &mut impl Subscribe<PlantStateV2>,
        clock: &impl Clock,
    ) -> Result<Option<PlantStateV2>, ControllerError> {
        let Some(state) = states.take()? else {
            return Ok(None);
        };
        let received = clock.now_ns();
        let first_ok = self.mode == Mode::Realtime || state.tick == 0;
        match self.expected {
            Some(e) if state.tick != e && self.mode == Mode::Lockstep => {
                return Err(ControllerError::Lost {
                    expected: e,
                    received: state.tick,
                });
            }
            None if !first_ok => {
                return Err(ControllerError::Lost {
                    expected: 0,
                    received: state.tick,
                });
            }
            _ => {}
        }
        self.pending = Some((state, received));
        Ok(Some(state))
    }

    /// Tells the peers once that this controller was asked to stop.
    fn pass_on_stop(&mut self, stop: &dyn Fn() -> bool, peers: &mut impl Watch) {
        if stop() && !self.stop_passed {
            self.stop_passed = true;
            peers.raise(heartbeat::STOP);
        }
    }

    /// Reads what the peers said: a lost plant ends the run, a lost recorder is reported, the
    /// plant's STOP and FINISHED are noted.
    fn read_peers(&mut self, now: u64, peers: &mut impl Watch) -> Result<(), ControllerError> {
        let tick = self
            .expected
            .map_or(bus::wire::NO_COMMAND, |e| e.saturating_sub(1));
        while let Some(event) = peers.poll(now, tick)? {
            match event {
                PeerEvent::Lost(l) if l.role == Role::Plant => {
                    peers.settle(now);
                    return Err(ControllerError::PlantLost(l));
                }
                PeerEvent::Lost(l) => eprintln!("rig-controller: {l}"),
                PeerEvent::Finished { role: Role::Plant } => self.plant_finished = true,
                PeerEvent::Stop { role: Role::Plant } => self.plant_stopped = true,
                _ => {}
            }
        }
        Ok(())
    }

    /// Whether the run is over without another state, after [`LINGER_NS`] without one: asked
    /// to stop, or the plant stopped and finished (interrupted); the plant finished or its
    /// publisher gone without stopping (an error).
    fn ended(
        &self,
        now: u64,
        stop: &dyn Fn() -> bool,
        state_publishers: usize,
    ) -> Result<Option<Next>, ControllerError> {
        if now.saturating_sub(self.idle_since) <= LINGER_NS {
            return Ok(None);
        }
        if stop() || (self.plant_finished && self.plant_stopped) {
            return Ok(Some(Next::Done(Outcome::Interrupted {
                answered: self.expected.unwrap_or(0),
            })));
        }
        if self.plant_finished || (state_publishers == 0 && self.expected.is_some()) {
            return Err(ControllerError::PlantGone {
                after: self.expected.unwrap_or(1).saturating_sub(1),
            });
        }
        Ok(None)
    }

    /// Waits a little for the next state as the mode and the wait strategy say, never past
    /// `until_ns`: lockstep backs off; realtime with `event` (or before the first state)
    /// blocks on the state event for up to 1 ms; `spin` and `hybrid` sleep until shortly
    /// before the state is due, then spin (`spin`: a whole period, `hybrid`: `realtime.spin`)
    /// and then block on the event.
    fn wait(
        &mut self,
        now: u64,
        states: &mut impl Subscribe<PlantStateV2>,
        clock: &mut impl Clock,
        until_ns: Option<u64>,
    ) -> Result<(), ControllerError> {
        let wake = |t: u64| until_ns.map_or(t, |u| t.min(u));
        let due = match (self.mode, self.strategy, self.next_due) {
            (Mode::Lockstep, _, _) => {
                self.backoff.snooze(clock);
                return Ok(());
            }
            (Mode::Realtime, WaitStrategy::Event, _) | (Mode::Realtime, _, None) => {
                return Ok(states.wait(clock, wake(now + 1_000_000))?);
            }
            (Mode::Realtime, _, Some(due)) => due,
        };
        let spin_ns = self.spin_ns;
        let window_end = match self.strategy {
            WaitStrategy::Spin => due.saturating_add(self.period_ns),
            _ => due.saturating_add(spin_ns),
        };
        if now + spin_ns < due {
            // Time-triggered: sleep until shortly before the state is due.
            clock.sleep_until(wake(due - spin_ns), 0);
        } else if now < window_end {
            clock.pause(Pause::Spin);
        } else {
            states.wait(clock, wake(now + 1_000_000))?;
        }
        Ok(())
    }

    /// Publishes the answer to the state [`Answering::next`] returned last, with the
    /// exchange's timing; `Some` once that state was the final one.
    pub fn answer<S, C, D, W>(
        &mut self,
        mut command: CommandV3,
        diagnostics: DiagnosticsV2,
        ports: &mut Ports<S, C, D>,
        peers: &mut W,
        clock: &mut impl Clock,
        stop: &dyn Fn() -> bool,
    ) -> Result<Option<Outcome>, ControllerError>
    where
        C: Publish<CommandV3>,
        D: Publish<DiagnosticsV2>,
        W: Watch,
    {
        let Some((state, received)) = self.pending.take() else {
            return Err(ControllerError::NoState);
        };
        command.state_published_ns = state.published_ns;
        command.state_scheduled_ns = state.scheduled_ns;
        command.state_received_ns = received;
        command.published_ns = clock.now_ns();
        let stall_seconds = self.stall_seconds;
        let publish_error = |what| {
            move |cause| match cause {
                // The plant takes every command at once in lockstep (it waits for it): a
                // subscriber that holds the controller back is the recorder.
                BusError::Undelivered if !stop() => ControllerError::RecorderStalled {
                    what,
                    tick: state.tick,
                    seconds: stall_seconds,
                },
                cause => ControllerError::Publish {
                    what,
                    tick: state.tick,
                    cause,
                },
            }
        };
        let sent = ports
            .commands
            .publish(&command)
            .map_err(publish_error("command"))
            .and_then(|()| {
                ports
                    .diagnostics
                    .publish(&diagnostics)
                    .map_err(publish_error("diagnostics"))
            });
        if let Err(e) = sent {
            // A lockstep publish gives up on a dead or stalled subscriber: let the
            // heartbeats tell which, so that the error names it.
            wait_for_a_loss(peers, clock, state.tick);
            return Err(e);
        }
        if state.is_final() {
            let aborted = state.status & bus::wire::status::ABORTED != 0;
            if aborted {
                // Learn which peer the plant lost, to name it.
                wait_for_a_loss(peers, clock, state.tick);
            }
            return Ok(Some(Outcome::Completed {
                ticks: state.tick + 1,
                aborted,
            }));
        }
        self.expected = Some(state.tick + 1);
        self.next_due = Some(state.scheduled_ns.saturating_add(self.period_ns));
        self.backoff.reset();
        self.idle_since = clock.now_ns();
        Ok(None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::wire::status;
    use runtime::SimulatedClock;
    use runtime::memory::Topic;

    fn state(tick: u64, status: u32) -> PlantStateV2 {
        PlantStateV2 {
            tick,
            q: [0.0, 1.0],
            q_measured: [0.0, 1.0],
            drive_state: [bus::cia402::DriveState::OperationEnabled as u8; 2],
            published_ns: 1_000 + tick,
            scheduled_ns: 900 + tick,
            status,
            ..PlantStateV2::ZERO
        }
    }

    fn setup() -> (
        Topic<PlantStateV2>,
        Topic<CommandV3>,
        Topic<DiagnosticsV2>,
        Scenario,
    ) {
        (
            Topic::new(),
            Topic::new(),
            Topic::new(),
            Scenario::default(),
        )
    }

    #[test]
    fn answers_every_state_in_order_with_the_exchange_timing() {
        let (states, commands, diagnostics, scenario) = setup();
        let mut ports = Ports {
            states: states.subscriber(16),
            commands: commands.publisher(),
            diagnostics: diagnostics.publisher(),
        };
        let mut plant = states.publisher();
        let (mut got_c, mut got_d) = (commands.subscriber(16), diagnostics.subscriber(16));
        for k in 0..3 {
            plant
                .publish(&state(k, if k == 2 { status::FINAL } else { 0 }))
                .unwrap();
        }
        let mut clock = SimulatedClock::starting_at(5_000);
        let mut controller = Controller::new(&scenario);
        let outcome = run(
            &scenario,
            &mut controller,
            &mut ports,
            &mut runtime::Alone,
            &mut clock,
            &|| false,
        )
        .unwrap();
        assert_eq!(
            outcome,
            Outcome::Completed {
                ticks: 3,
                aborted: false
            }
        );
        let mut reference = Controller::new(&scenario);
        for k in 0..3 {
            let c = got_c.take().unwrap().unwrap();
            let d = got_d.take().unwrap().unwrap();
            let (rc, rd) = reference.step(&state(k, 0));
            assert_eq!((c.tick, c.force, d), (k, rc.force, rd));
            assert_ne!(c.force, [0.0; 2], "the law ran: the drives are enabled");
            assert_eq!(
                c.controlword,
                [bus::cia402::controlword::ENABLE_OPERATION_CMD; 2]
            );
            assert_eq!(
                (c.state_published_ns, c.state_scheduled_ns),
                (1_000 + k, 900 + k)
            );
            assert!(c.published_ns >= c.state_received_ns && c.state_received_ns >= 5_000);
        }
    }

    #[test]
    fn a_lost_state_in_lockstep_is_an_error() {
        let (states, commands, diagnostics, scenario) = setup();
        let mut ports = Ports {
            states: states.subscriber(16),
            commands: commands.publisher(),
            diagnostics: diagnostics.publisher(),
        };
        let mut plant = states.publisher();
        plant.publish(&state(0, 0)).unwrap();
        plant.publish(&state(2, 0)).unwrap();
        let mut controller = Controller::new(&scenario);
        let e = run(
            &scenario,
            &mut controller,
            &mut ports,
            &mut runtime::Alone,
            &mut SimulatedClock::default(),
            &|| false,
        )
        .unwrap_err();
        assert!(
            matches!(
                e,
                ControllerError::Lost {
                    expected: 1,
                    received: 2
                }
            ),
            "{e}"
        );
    }

    /// A plant that stops publishing without a final state ends the loop with an error after
    /// the linger time, on the simulated clock; a stop request ends it cleanly.
    #[test]
    fn a_vanished_plant_is_an_error_and_a_stop_request_is_not() {
        for stop_requested in [false, true] {
            let (states, commands, diagnostics, scenario) = setup();
            let mut ports = Ports {
                states: states.subscriber(16),
                commands: commands.publisher(),
                diagnostics: diagnostics.publisher(),
            };
            let mut plant = states.publisher();
            plant.publish(&state(0, 0)).unwrap();
            plant.publish(&state(1, 0)).unwrap();
            drop(plant);
            let mut controller = Controller::new(&scenario);
            let mut clock = SimulatedClock::default();
            let result = run(
                &scenario,
                &mut controller,
                &mut ports,
                &mut runtime::Alone,
                &mut clock,
                &|| stop_requested,
            );
            if stop_requested {
                assert_eq!(result.unwrap(), Outcome::Interrupted { answered: 2 });
            } else {
                assert!(matches!(
                    result,
                    Err(ControllerError::PlantGone { after: 1 })
                ));
            }
            assert!(
                clock.now_ns() > LINGER_NS,
                "it waited the linger time first"
            );
        }
    }

    /// Only after the linger time without a state does the run end: interrupted when the
    /// plant said STOP and FINISHED, an error when it only finished.
    #[test]
    fn a_plant_that_finished_ends_the_run_after_the_linger_as_it_said() {
        let scenario = Scenario::default();
        let clock = SimulatedClock::default();
        let mut answering = Answering::new(&scenario, &runtime::Alone, &clock);
        answering.expected = Some(5);
        answering.plant_finished = true;
        let idle = clock.now_ns() + LINGER_NS;
        let never = || false;
        assert_eq!(answering.ended(idle, &never, 1).unwrap(), None);
        assert!(matches!(
            answering.ended(idle + 1, &never, 1),
            Err(ControllerError::PlantGone { after: 4 })
        ));
        answering.plant_stopped = true;
        assert_eq!(
            answering.ended(idle + 1, &never, 1).unwrap(),
            Some(Next::Done(Outcome::Interrupted { answered: 5 }))
        );
    }

    /// A clock that notes every absolute wait asked of it: when, until when, and when it
    /// returned.
    struct Noted {
        clock: SimulatedClock,
        waits: Vec<(u64, u64, u64)>,
    }

    impl Clock for Noted {
        fn now_ns(&self) -> u64 {
            self.clock.now_ns()
        }
        fn pause(&mut self, pause: Pause) {
            self.clock.pause(pause)
        }
        fn sleep_until(&mut self, at_ns: u64, spin_ns: u64) -> u64 {
            let asked = self.clock.now_ns();
            let late = self.clock.sleep_until(at_ns, spin_ns);
            self.waits.push((asked, at_ns, self.clock.now_ns()));
            late
        }
    }

    /// In realtime the loop sleeps until shortly before the next state is due, on the clock:
    /// the first wait after answering state 0 is one absolute sleep, asked before and ending
    /// exactly at the next state's due time minus the spin window.
    #[test]
    fn realtime_sleeps_until_the_next_state_is_due() {
        let (states, commands, diagnostics, mut scenario) = setup();
        scenario.mode = Mode::Realtime;
        let mut ports = Ports {
            states: states.subscriber(16),
            commands: commands.publisher(),
            diagnostics: diagnostics.publisher(),
        };
        let mut plant = states.publisher();
        plant.publish(&state(0, 0)).unwrap();
        let mut controller = Controller::new(&scenario);
        let mut clock = Noted {
            clock: SimulatedClock::default(),
            waits: Vec::new(),
        };
        let _ = run(
            &scenario,
            &mut controller,
            &mut ports,
            &mut runtime::Alone,
            &mut clock,
            &|| true,
        );
        // State 0 was scheduled at 900 ns; the next is due 1 ms later, minus the spin.
        let wake = 900 + 1_000_000 - (scenario.realtime.spin * 1e9) as u64;
        let &(asked, until, woke) = clock.waits.first().expect("the loop slept until a time");
        assert_eq!(until, wake, "{:?}", clock.waits);
        assert!(asked < wake, "asked at {asked} ns");
        assert_eq!(woke, wake, "{:?}", clock.waits);
    }
}
