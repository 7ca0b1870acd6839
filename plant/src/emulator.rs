//! The plant's tick loop: the rig's clock.
//!
//! Lockstep: publish state k, wait for command k, integrate. Realtime: publish state k on its
//! absolute deadline (sleep, then spin), wait for command k until half a period (by default)
//! after that deadline, else the drives hold the last command and the plant counts a **miss**;
//! a command that arrives after its deadline is discarded and counted as **late**. How the plant
//! waits is the scenario's `realtime.wait`: poll (`spin`), block on the controller's event
//! (`event`), or poll for `realtime.spin` and then block (`hybrid`). Physics never waits for
//! the controller in realtime. Each state names the command applied over the interval that led
//! to it, so a recording replays exactly whatever the timing was.
//!
//! Tick 0 goes out only when both peers are ready and subscribed, and `send` must reach both
//! (the start handshake, [`BusPorts::peers_ready`] and [`Publish::publish_first`]).
//!
//! The peers ([`Watch`]) are read once per tick: a stop request from any process ends the run
//! at the next tick (FINAL | STOPPED). A lost recorder, or a controller that froze or gave up,
//! ends it at once (FINAL | ABORTED). A controller that died is, in realtime, given the peer
//! timeout to be replaced: meanwhile the drives' watchdog faults them, and a new
//! `rig-controller` that joins resets the fault and enables them again. In lockstep, where
//! nothing can replace it mid-tick, a lost controller ends the run with an error.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use bus::ports::{STALL_LIMIT, STOP_GRACE};
use bus::wire::heartbeat;
use bus::wire::{CommandV3, PlantStateV2, status};
use bus::{BusError, RigNode, Role};
use runtime::{
    Clock, Inbox, LostPeer, MonotonicClock, Outbox, Pause, PeerEvent, Process, Publish,
    RuntimeError, Subscribe, TickSchedule, Watch,
};
use scenario::{Mode, Scenario, WaitStrategy};

use crate::Machine;

/// Why the loop stopped before its final state.
#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    #[error(
        "received command {received} while waiting for command {waiting_for}: is a second controller running?"
    )]
    CommandFromTheFuture { received: u64, waiting_for: u64 },
    #[error("no command for tick {tick} after {seconds:.1} s: is rig-controller running?")]
    NoCommand { tick: u64, seconds: f64 },
    #[error("{} (noticed at tick {tick}); the run ended without a final state", lost_list(.lost))]
    PeersLost { lost: Vec<LostPeer>, tick: u64 },
    #[error(
        "rig-recorder took no state for {seconds} s (stopped, hung or starved of CPU?): the lockstep run ends at tick {tick}"
    )]
    RecorderStalled { tick: u64, seconds: u64 },
    #[error("publishing state {tick}: {cause}")]
    Publish { tick: u64, cause: BusError },
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The start handshake failed (the scenario refused, the peers missing, interrupted).
    #[error(transparent)]
    Start(#[from] RuntimeError),
}

fn lost_list(lost: &[LostPeer]) -> String {
    let mut out = String::new();
    for (i, l) in lost.iter().enumerate() {
        if i > 0 {
            out += "; ";
        }
        out += &l.to_string();
    }
    if out.is_empty() {
        out = "a peer was lost".into();
    }
    out
}

/// The loop's inputs and outputs.
#[derive(Debug)]
pub struct Ports<S, C> {
    pub states: S,
    pub commands: C,
}

/// The plant's iceoryx2 ports.
pub type BusPorts = Ports<Outbox<PlantStateV2>, Inbox<CommandV3>>;

impl BusPorts {
    /// Opens the plant's topics; `stop` ends a blocked lockstep publish, which also gives up
    /// after `stall_limit` or when the stuck subscriber's process died. With an event wait
    /// strategy in realtime, the state is notified and the command waited for on events.
    pub fn open(
        node: &RigNode,
        scenario: &Scenario,
        stop: Arc<AtomicBool>,
        stall_limit: std::time::Duration,
    ) -> Result<Self, BusError> {
        let states = node.topic(bus::PLANT_STATE)?;
        let commands = node.topic(bus::COMMAND)?;
        let mut ports = Self {
            states: Outbox::new(states.publisher_with(stop, stall_limit)?, states),
            commands: Inbox::new(commands.subscriber(64)?, commands),
        };
        if uses_events(scenario) {
            ports.states.notifier = Some(node.event(bus::PLANT_STATE)?.notifier()?);
            ports.commands.listener = Some(node.event(bus::COMMAND)?.listener()?);
        }
        Ok(ports)
    }

    /// Whether the controller and the recorder are ready and subscribed: the plant may
    /// publish tick 0.
    pub fn peers_ready(&self, peers: &impl Watch) -> bool {
        peers.is_ready(Role::Controller)
            && peers.is_ready(Role::Recorder)
            && self.states.subscribers() >= 2
            && self.commands.publishers() >= 1
    }
}

/// Whether the processes of a run of `scenario` notify and block on events.
pub fn uses_events(scenario: &Scenario) -> bool {
    scenario.mode == Mode::Realtime && scenario.realtime.wait != WaitStrategy::Spin
}

/// What the peers' news mean for the run.
#[derive(Debug, Default)]
struct PeerWatch {
    /// A peer asked to stop.
    stop: bool,
    /// The run must end now (FINAL | ABORTED).
    abort: bool,
    /// The controller died at this time; waiting for a replacement.
    controller_lost_ns: Option<u64>,
}

impl PeerWatch {
    fn poll(
        &mut self,
        peers: &mut impl Watch,
        now_ns: u64,
        tick: u64,
        mode: Mode,
    ) -> Result<(), BusError> {
        while let Some(event) = peers.poll(now_ns, tick)? {
            match event {
                PeerEvent::Stop { role } => {
                    if !self.stop {
                        eprintln!("rig-plant: {role} asked to stop; ending the run at tick {tick}");
                    }
                    self.stop = true;
                }
                PeerEvent::Lost(l)
                    if l.role == Role::Controller
                        && l.loss == runtime::peers::Loss::Died
                        && mode == Mode::Realtime =>
                {
                    eprintln!(
                        "rig-plant: {l} (noticed at tick {tick}); the drives fault on their watchdog; waiting {:.1} s for another rig-controller",
                        peers.timeout_ns() as f64 * 1e-9
                    );
                    self.controller_lost_ns = Some(now_ns);
                }
                PeerEvent::Lost(l) => {
                    eprintln!("rig-plant: {l} (noticed at tick {tick}); ending the run");
                    self.abort = true;
                }
                PeerEvent::Joined { role, pid } => {
                    if role == Role::Controller && self.controller_lost_ns.take().is_some() {
                        eprintln!(
                            "rig-plant: {role} (pid {pid}) joined at tick {tick}; it takes over"
                        );
                    }
                }
                PeerEvent::Mismatch { role, pid, key, .. } => {
                    eprintln!(
                        "rig-plant: {role} (pid {pid}) runs another scenario (first difference at `{key}`) and is refused"
                    );
                }
                PeerEvent::Finished { .. } => {}
            }
        }
        if self
            .controller_lost_ns
            .is_some_and(|t| now_ns.saturating_sub(t) > peers.timeout_ns())
        {
            eprintln!("rig-plant: no rig-controller took over; ending the run at tick {tick}");
            self.controller_lost_ns = None;
            self.abort = true;
        }
        Ok(())
    }
}

/// What the loop publishes: the machine's states, or (`rig replay`) a recording's.
pub trait States {
    /// State 0, before the first cycle.
    fn initial_state(&mut self) -> PlantStateV2;
    /// The state after one cycle with `command` (`None`: it missed its deadline), without the
    /// bus's timestamps and late count.
    fn cycle(&mut self, command: Option<&CommandV3>) -> PlantStateV2;
}

impl States for Machine {
    fn initial_state(&mut self) -> PlantStateV2 {
        Machine::initial_state(self)
    }

    fn cycle(&mut self, command: Option<&CommandV3>) -> PlantStateV2 {
        Machine::cycle(self, command, None)
    }
}

/// The plant's whole time on the bus as `p`, publishing `states` up to `last_tick`: the start
/// handshake (the scenario agreed, the topics opened, READY raised, both peers subscribed),
/// then [`run_states`]. `None`: stopped before the run started.
pub fn serve(
    p: &mut Process,
    states: &mut impl States,
    last_tick: u64,
) -> Result<Option<PlantStateV2>, PlantError> {
    // Agree on the scenario first: the topics' quality of service depends on its mode.
    if !p.wait_for_peers(|_| true)? {
        return Ok(None);
    }
    let mut ports = BusPorts::open(&p.node, &p.scenario, p.stop.clone(), p.peer_timeout)?;
    p.peers.raise(heartbeat::READY);
    if !p.wait_for_peers(|peers| ports.peers_ready(peers))? {
        return Ok(None);
    }
    p.use_realtime_scheduling(p.scenario.realtime.plant_cpu);
    let stop = p.stop.clone();
    run_states(
        states,
        last_tick,
        &p.scenario,
        &mut ports,
        &mut p.peers,
        &mut MonotonicClock,
        &|| stop.load(std::sync::atomic::Ordering::Relaxed),
    )
    .map(Some)
}

/// Runs ticks 0..=N of the machine and returns the last state published (FINAL; FAULT if it
/// became non-finite; STOPPED if a stop was requested here or by a peer; ABORTED if a peer was
/// lost).
pub fn run<S, C, W>(
    scenario: &Scenario,
    ports: &mut Ports<S, C>,
    peers: &mut W,
    clock: &mut impl Clock,
    stop: &dyn Fn() -> bool,
) -> Result<PlantStateV2, PlantError>
where
    S: Publish<PlantStateV2>,
    C: Subscribe<CommandV3>,
    W: Watch,
{
    let mut machine = Machine::new(scenario);
    run_states(
        &mut machine,
        scenario.ticks(),
        scenario,
        ports,
        peers,
        clock,
        stop,
    )
}

/// [`run`] on any [`States`], ending at `last_tick`.
pub fn run_states<S, C, W>(
    machine: &mut impl States,
    last_tick: u64,
    scenario: &Scenario,
    ports: &mut Ports<S, C>,
    peers: &mut W,
    clock: &mut impl Clock,
    stop: &dyn Fn() -> bool,
) -> Result<PlantStateV2, PlantError>
where
    S: Publish<PlantStateV2>,
    C: Subscribe<CommandV3>,
    W: Watch,
{
    let period_ns = (scenario.period * 1e9).round() as u64;
    let spin_ns = (scenario.realtime.spin * 1e9) as u64;
    let window_ns = (period_ns as f64 * scenario.realtime.command_deadline) as u64;
    let schedule = TickSchedule::new(clock.now_ns(), period_ns);
    let mut state = machine.initial_state();
    let mut late = 0u64;
    let mut watch = PeerWatch::default();
    loop {
        let k = state.tick;
        watch.poll(peers, clock.now_ns(), k, scenario.mode)?;
        let stopping = stop() || watch.stop;
        if k >= last_tick || stopping || watch.abort || state.status & status::FAULT != 0 {
            state.status |= status::FINAL;
            if stopping && k < last_tick {
                state.status |= status::STOPPED;
            }
            if watch.abort {
                state.status |= status::ABORTED;
            }
        }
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
        let sent = if k == 0 && !state.is_final() {
            // The handshake's end: both subscribers must have tick 0.
            ports.states.publish_first(&state, 2)
        } else {
            ports.states.publish(&state)
        };
        if let Err(cause) = sent {
            // A lockstep publish gives up on a dead or stalled subscriber: the heartbeats say
            // which. In lockstep the controller is never more than one state behind (the
            // plant waits for its command), so one they do not name is the recorder.
            return Err(match who_is_lost(peers, clock, k) {
                Some(lost) => PlantError::PeersLost { lost, tick: k },
                None if matches!(cause, BusError::Undelivered) && !stop() => {
                    PlantError::RecorderStalled {
                        tick: k,
                        seconds: peers.timeout_ns() / 1_000_000_000,
                    }
                }
                None => PlantError::Publish { tick: k, cause },
            });
        }
        if state.is_final() {
            return Ok(state);
        }
        let command = match scenario.mode {
            Mode::Lockstep => Some(wait_for_command(
                &mut ports.commands,
                k,
                clock,
                stop,
                peers,
                &mut watch,
            )?),
            Mode::Realtime => command_by_deadline(
                &mut ports.commands,
                k,
                schedule.deadline(k) + window_ns,
                clock,
                &mut late,
                scenario.realtime.wait,
                spin_ns,
            )?,
        };
        state = machine.cycle(command.as_ref());
    }
}

/// The peers lost, waiting up to the peer timeout for the heartbeats to tell (sleeping).
fn who_is_lost(peers: &mut impl Watch, clock: &mut impl Clock, tick: u64) -> Option<Vec<LostPeer>> {
    let until = clock.now_ns().saturating_add(peers.timeout_ns());
    loop {
        let lost = peers.losses();
        if !lost.is_empty() {
            return Some(lost);
        }
        let now = clock.now_ns();
        peers.settle(now);
        if now >= until || peers.poll(now, tick).is_err() {
            return None;
        }
        clock.pause(Pause::Sleep(10_000_000));
    }
}

/// How long the lockstep plant waits for a command: longer than [`STALL_LIMIT`], so that a
/// controller held back by a stalled recorder gives up first, with an error naming the
/// recorder, and the plant then sees the controller go.
pub const COMMAND_WAIT_LIMIT: std::time::Duration =
    std::time::Duration::from_secs(STALL_LIMIT.as_secs() + 5);

/// Lockstep: waits for command k, however long, looking at the peers every millisecond: a
/// lost peer ends the wait with an error; a stop request (here or from a peer) is answered
/// after this tick. A controller that is alive but answers nothing for [`COMMAND_WAIT_LIMIT`]
/// is an error too.
fn wait_for_command(
    commands: &mut impl Subscribe<CommandV3>,
    k: u64,
    clock: &mut impl Clock,
    stop: &dyn Fn() -> bool,
    peers: &mut impl Watch,
    watch: &mut PeerWatch,
) -> Result<CommandV3, PlantError> {
    let mut backoff = runtime::Backoff::lockstep();
    let started = clock.now_ns();
    let mut next_look = started + 1_000_000;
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
        let now = clock.now_ns();
        if now >= next_look {
            next_look = now + 1_000_000;
            watch.poll(peers, now, k, Mode::Lockstep)?;
            if watch.abort {
                peers.settle(now);
                return Err(PlantError::PeersLost {
                    lost: peers.losses(),
                    tick: k,
                });
            }
            let waited = now - started;
            if waited > COMMAND_WAIT_LIMIT.as_nanos() as u64
                || (stop() && waited > STOP_GRACE.as_nanos() as u64)
            {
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
/// discarded. Waits as `strategy` says: polling, blocking on the controller's event, or
/// polling for `spin_ns` and then blocking.
fn command_by_deadline(
    commands: &mut impl Subscribe<CommandV3>,
    k: u64,
    deadline_ns: u64,
    clock: &mut impl Clock,
    late: &mut u64,
    strategy: WaitStrategy,
    spin_ns: u64,
) -> Result<Option<CommandV3>, PlantError> {
    let now = clock.now_ns();
    let spin_until = match strategy {
        WaitStrategy::Spin => deadline_ns,
        WaitStrategy::Event => now,
        WaitStrategy::Hybrid => now.saturating_add(spin_ns).min(deadline_ns),
    };
    loop {
        while let Some(c) = commands.take()? {
            if c.tick == k {
                return Ok(Some(c));
            }
            if c.tick < k {
                *late += 1;
            }
        }
        let now = clock.now_ns();
        if now >= deadline_ns {
            return Ok(None);
        }
        if now < spin_until {
            clock.pause(Pause::Spin);
        } else {
            commands.wait(clock, deadline_ns)?;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::cia402::{DriveState, error_code};
    use bus::wire::NO_COMMAND;
    use runtime::peers::Loss;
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
        in_flight: VecDeque<(u64, CommandV3)>,
        states: Vec<PlantStateV2>,
        alive: bool,
        last_word: u16,
    }

    /// Peers whose news come at scripted times of the simulated clock.
    struct ScriptedPeers {
        clock: SimulatedClock,
        news: VecDeque<(u64, PeerEvent)>,
        lost: Vec<LostPeer>,
        raised: u32,
    }

    impl ScriptedPeers {
        fn new(clock: &SimulatedClock, news: Vec<(u64, PeerEvent)>) -> Self {
            Self {
                clock: clock.clone(),
                news: news.into(),
                lost: Vec::new(),
                raised: 0,
            }
        }
    }

    fn lost(role: Role, loss: runtime::peers::Loss) -> PeerEvent {
        PeerEvent::Lost(LostPeer {
            role,
            pid: Some(4242),
            tick: Some(7),
            loss,
            noticed_ns: 0,
        })
    }

    impl Watch for ScriptedPeers {
        fn poll(&mut self, _: u64, _: u64) -> Result<Option<PeerEvent>, BusError> {
            let now = self.clock.now_ns();
            if self.news.front().is_some_and(|(at, _)| *at <= now) {
                let (_, e) = self.news.pop_front().unwrap();
                if let PeerEvent::Lost(l) = &e {
                    self.lost.push(*l);
                }
                return Ok(Some(e));
            }
            Ok(None)
        }
        fn raise(&mut self, flags: u32) {
            self.raised |= flags;
        }
        fn is_lost(&self, _: Role) -> bool {
            false
        }
        fn is_ready(&self, _: Role) -> bool {
            true
        }
        fn losses(&self) -> Vec<LostPeer> {
            self.lost.clone()
        }
        fn timeout_ns(&self) -> u64 {
            50_000_000
        }
    }

    struct States(Rc<RefCell<Script>>);
    struct Commands(Rc<RefCell<Script>>);

    fn force(k: u64) -> [f64; 2] {
        [k as f64, 1.0]
    }

    /// The enable sequence as a controller runs it (the plant crate cannot link the
    /// controller): reset a fault on a rising edge, then shutdown, switch on, enable.
    fn controlword(state: Option<DriveState>, last: u16) -> u16 {
        use bus::cia402::controlword as cw;
        match state {
            Some(DriveState::Fault) if last != cw::FAULT_RESET_CMD => cw::FAULT_RESET_CMD,
            Some(DriveState::SwitchOnDisabled) => cw::SHUTDOWN,
            Some(DriveState::ReadyToSwitchOn) => cw::SWITCH_ON_CMD,
            Some(DriveState::SwitchedOn | DriveState::OperationEnabled) => cw::ENABLE_OPERATION_CMD,
            _ => cw::DISABLE_VOLTAGE,
        }
    }

    impl Publish<PlantStateV2> for States {
        fn publish(&mut self, s: &PlantStateV2) -> Result<(), BusError> {
            let mut script = self.0.borrow_mut();
            script.states.push(*s);
            if let Some(latency) = (script.latency)(s.tick) {
                let due = script.clock.now_ns() + latency;
                let word = controlword(s.drive(0), script.last_word);
                script.last_word = word;
                let enabled = s.drive(0) == Some(DriveState::OperationEnabled);
                let mut c = CommandV3::at(s.tick, if enabled { force(s.tick) } else { [0.0; 2] });
                c.controlword = [word; 2];
                script.in_flight.push_back((due, c));
            }
            Ok(())
        }
        fn subscribers(&self) -> usize {
            2
        }
    }

    impl Subscribe<CommandV3> for Commands {
        fn take(&mut self) -> Result<Option<CommandV3>, BusError> {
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
    ) -> (Result<PlantStateV2, PlantError>, Vec<PlantStateV2>) {
        drive_with(s, latency, clock, sim, alive, stop, &mut runtime::Alone)
    }

    fn drive_with(
        s: &Scenario,
        latency: impl Fn(u64) -> Option<u64> + 'static,
        clock: &mut impl Clock,
        sim: SimulatedClock,
        alive: bool,
        stop: &dyn Fn() -> bool,
        peers: &mut impl Watch,
    ) -> (Result<PlantStateV2, PlantError>, Vec<PlantStateV2>) {
        let script = Rc::new(RefCell::new(Script {
            clock: sim,
            latency: Box::new(latency),
            in_flight: VecDeque::new(),
            states: Vec::new(),
            alive,
            last_word: 0,
        }));
        let mut ports = Ports {
            states: States(script.clone()),
            commands: Commands(script.clone()),
        };
        let result = run(s, &mut ports, peers, clock, stop);
        let states = std::mem::take(&mut script.borrow_mut().states);
        (result, states)
    }

    fn realtime(ticks: u64, latency: impl Fn(u64) -> Option<u64> + 'static) -> Vec<PlantStateV2> {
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
        // The watchdog (10 cycles) faulted the drives at the 10th missed cycle: state 20 is
        // the first to show it, and no torque is applied from then on.
        assert_eq!(states[19].drive(0), Some(DriveState::OperationEnabled));
        assert_eq!(
            states[19].force,
            force(9),
            "the held command, until the watchdog"
        );
        assert_eq!(states[20].drive(0), Some(DriveState::FaultReactionActive));
        assert_eq!(states[20].error_code, [error_code::WATCHDOG; 2]);
        assert_eq!((states[20].watchdog, states[20].force), (10, [0.0; 2]));
        assert_eq!(last.drive(1), Some(DriveState::Fault));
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

        // The controller's process dies after answering state 2: the peers say so while the
        // plant waits for command 3, and the error names it.
        let clock = SimulatedClock::default();
        let mut peers = ScriptedPeers::new(
            &clock,
            vec![(5_000_000, lost(Role::Controller, Loss::Died))],
        );
        let (result, _) = drive_with(
            &scenario(Mode::Lockstep, 10),
            |k| (k < 3).then_some(1_000),
            &mut clock.clone(),
            clock,
            false,
            &|| false,
            &mut peers,
        );
        match result {
            Err(e @ PlantError::PeersLost { tick: 3, .. }) => {
                let text = e.to_string();
                assert!(
                    text.starts_with("rig-controller (pid 4242) died after tick 7"),
                    "{text}"
                );
            }
            other => panic!("{other:?}"),
        }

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

    /// A stop request from a peer (Ctrl-C in the controller's or the recorder's terminal) ends
    /// the run at the plant's next tick, as a local one does.
    #[test]
    fn a_peer_stop_request_ends_the_run_at_the_next_tick() {
        let sim = SimulatedClock::starting_at(1_000_000_000);
        let mut peers = ScriptedPeers::new(
            &sim,
            vec![(
                1_000_000_000 + 20 * PERIOD_NS + 300_000,
                PeerEvent::Stop {
                    role: Role::Recorder,
                },
            )],
        );
        let (result, states) = drive_with(
            &scenario(Mode::Realtime, 100),
            |_| Some(100_000),
            &mut sim.clone(),
            sim,
            true,
            &|| false,
            &mut peers,
        );
        let last = result.unwrap();
        // Seen at the look before tick 22 (the one before tick 21 came at 20.1 ms).
        assert_eq!(last.tick, 22);
        assert_eq!(
            last.status & (status::FINAL | status::STOPPED),
            status::FINAL | status::STOPPED
        );
        assert_eq!(states.len(), 23);
    }

    /// Realtime: the controller dies after state 9; the drives fault on their watchdog; a new
    /// controller joins and answers from state 40 on: it resets the fault and enables the
    /// drives again, the run goes on to its end, and no state tick is missing.
    #[test]
    fn a_replacement_controller_takes_over_a_realtime_run() {
        let sim = SimulatedClock::starting_at(1_000_000_000);
        let t = |k: u64| 1_000_000_000 + k * PERIOD_NS + 600_000;
        let mut peers = ScriptedPeers::new(
            &sim,
            vec![
                (t(12), lost(Role::Controller, Loss::Died)),
                (
                    t(39),
                    PeerEvent::Joined {
                        role: Role::Controller,
                        pid: 5,
                    },
                ),
            ],
        );
        let (result, states) = drive_with(
            &scenario(Mode::Realtime, 100),
            |k| (!(10..40).contains(&k)).then_some(100_000),
            &mut sim.clone(),
            sim,
            true,
            &|| false,
            &mut peers,
        );
        let last = result.unwrap();
        assert_eq!(last.status & status::ABORTED, 0);
        assert_eq!(
            states.iter().map(|s| s.tick).collect::<Vec<_>>(),
            (0..=100).collect::<Vec<_>>()
        );
        assert_eq!(states[20].drive(0), Some(DriveState::FaultReactionActive));
        assert_eq!(states[20].error_code[0], error_code::WATCHDOG);
        let back = states
            .iter()
            .position(|s| s.tick > 40 && s.drive(0) == Some(DriveState::OperationEnabled))
            .unwrap();
        assert_eq!(
            back, 44,
            "reset, shutdown, switch on, enable: cycles 40..43"
        );
        assert_eq!(states[45].force, force(44));
        assert_eq!(last.missed_commands, 30);
        assert_eq!(last.drive(1), Some(DriveState::OperationEnabled));
    }

    /// Without a replacement the run ends after the peer timeout with a final aborted state;
    /// a lost recorder ends it at once.
    #[test]
    fn a_lost_controller_without_replacement_or_a_lost_recorder_aborts_the_run() {
        for (role, ends_by) in [(Role::Controller, 12 + 50 + 3), (Role::Recorder, 12 + 2)] {
            let sim = SimulatedClock::starting_at(1_000_000_000);
            let at = 1_000_000_000 + 12 * PERIOD_NS + 600_000;
            let mut peers = ScriptedPeers::new(&sim, vec![(at, lost(role, Loss::Died))]);
            let (result, states) = drive_with(
                &scenario(Mode::Realtime, 1000),
                |k| (k < 12).then_some(100_000),
                &mut sim.clone(),
                sim,
                true,
                &|| false,
                &mut peers,
            );
            let last = result.unwrap();
            assert_eq!(
                last.status & (status::FINAL | status::ABORTED),
                status::FINAL | status::ABORTED,
                "{role}"
            );
            assert!(last.tick <= ends_by, "{role}: ended at {}", last.tick);
            assert!(last.tick + 3 >= ends_by, "{role}: ended at {}", last.tick);
            assert_eq!(states.last().unwrap().tick, last.tick);
        }
    }
}
