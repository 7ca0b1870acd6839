//! The controller's loop: answer every plant state with a command and the law's diagnostics,
//! in tick order. All timing is the plant's: the loop waits for the next state and answers it
//! as fast as it can; in realtime it sleeps until shortly before the next state is due.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use bus::wire::{CommandV2, DiagnosticsV2, PlantStateV1};
use bus::{BusError, RigNode, Topic};
use runtime::{Backoff, Clock, Inbox, Outbox, Publish, Subscribe};
use scenario::{Mode, Scenario};

use crate::Controller;

/// How long the loop waits for a state after a stop request, or after the plant went away,
/// before it concludes the run is over [ns].
pub const LINGER_NS: u64 = 1_000_000_000;

/// Why the loop stopped early.
#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    #[error("expected state {expected}, received state {received}: samples were lost")]
    Lost { expected: u64, received: u64 },
    #[error("rig-plant went away after tick {after} without a final state")]
    PlantGone { after: u64 },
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
    #[error(transparent)]
    Bus(#[from] BusError),
}

/// How the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// The final state was answered.
    Completed { ticks: u64 },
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
pub type BusPorts = Ports<Inbox<PlantStateV1>, Outbox<CommandV2>, Outbox<DiagnosticsV2>>;

impl BusPorts {
    /// Opens the controller's topics; `stop` ends a blocked lockstep publish.
    pub fn open(node: &RigNode, stop: Arc<AtomicBool>) -> Result<Self, BusError> {
        let states = node.topic::<PlantStateV1>(Topic::PlantState)?;
        let commands = node.topic::<CommandV2>(Topic::Command)?;
        let diagnostics = node.topic::<DiagnosticsV2>(Topic::Diagnostics)?;
        Ok(Self {
            // A full buffer: a controller descheduled for a while catches up instead of
            // losing states.
            states: Inbox {
                subscriber: states.subscriber(bus::ports::MAX_BUFFER)?,
                topic: states,
            },
            commands: Outbox {
                publisher: commands.publisher(stop.clone())?,
                topic: commands,
            },
            diagnostics: Outbox {
                publisher: diagnostics.publisher(stop)?,
                topic: diagnostics,
            },
        })
    }

    /// Whether the plant and the recorder subscribe to what the controller publishes.
    pub fn peers_ready(&self) -> bool {
        self.commands.subscribers() >= 2 && self.diagnostics.subscribers() >= 1
    }
}

/// Answers states until the final one (or a stop request, or the plant's end).
pub fn run<S, C, D>(
    scenario: &Scenario,
    controller: &mut Controller,
    ports: &mut Ports<S, C, D>,
    clock: &mut impl Clock,
    stop: &dyn Fn() -> bool,
) -> Result<Outcome, ControllerError>
where
    S: Subscribe<PlantStateV1>,
    C: Publish<CommandV2>,
    D: Publish<DiagnosticsV2>,
{
    let mut backoff = match scenario.mode {
        Mode::Lockstep => Backoff::lockstep(),
        Mode::Realtime => Backoff::realtime(),
    };
    let period_ns = (scenario.period * 1e9) as u64;
    let spin_ns = (scenario.realtime.spin * 1e9) as u64;
    let mut expected = 0u64;
    let mut idle_since = clock.now_ns();
    let mut polls = 0u64;
    loop {
        if let Some(state) = ports.states.take()? {
            let received = clock.now_ns();
            if state.tick != expected && scenario.mode == Mode::Lockstep {
                return Err(ControllerError::Lost {
                    expected,
                    received: state.tick,
                });
            }
            let (mut command, diagnostics) = controller.step(&state);
            command.state_published_ns = state.published_ns;
            command.state_scheduled_ns = state.scheduled_ns;
            command.state_received_ns = received;
            command.published_ns = clock.now_ns();
            let publish_error = |what| {
                move |cause| match cause {
                    // The plant takes every command at once in lockstep (it waits for it): a
                    // subscriber that holds the controller back is the recorder.
                    BusError::Undelivered if !stop() => ControllerError::RecorderStalled {
                        what,
                        tick: state.tick,
                        seconds: bus::ports::STALL_LIMIT.as_secs(),
                    },
                    cause => ControllerError::Publish {
                        what,
                        tick: state.tick,
                        cause,
                    },
                }
            };
            ports
                .commands
                .publish(&command)
                .map_err(publish_error("command"))?;
            ports
                .diagnostics
                .publish(&diagnostics)
                .map_err(publish_error("diagnostics"))?;
            if state.is_final() {
                return Ok(Outcome::Completed {
                    ticks: state.tick + 1,
                });
            }
            expected = state.tick + 1;
            backoff.reset();
            idle_since = clock.now_ns();
            if scenario.mode == Mode::Realtime {
                // Time-triggered: the next state is due one period after this one was
                // scheduled. Sleep until shortly before, then poll.
                let due = state.scheduled_ns.saturating_add(period_ns);
                clock.sleep_until(due.saturating_sub(spin_ns), 0);
            }
            continue;
        }
        polls += 1;
        if polls.is_multiple_of(256) && clock.now_ns().saturating_sub(idle_since) > LINGER_NS {
            if stop() {
                return Ok(Outcome::Interrupted { answered: expected });
            }
            if ports.states.publishers() == 0 && expected > 0 {
                return Err(ControllerError::PlantGone {
                    after: expected - 1,
                });
            }
        }
        backoff.snooze(clock);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::wire::status;
    use runtime::SimulatedClock;
    use runtime::memory::Topic;

    fn state(tick: u64, status: u32) -> PlantStateV1 {
        PlantStateV1 {
            tick,
            q: [0.0, 1.0],
            published_ns: 1_000 + tick,
            scheduled_ns: 900 + tick,
            status,
            ..PlantStateV1::ZERO
        }
    }

    fn setup() -> (
        Topic<PlantStateV1>,
        Topic<CommandV2>,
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
        let outcome = run(&scenario, &mut controller, &mut ports, &mut clock, &|| {
            false
        })
        .unwrap();
        assert_eq!(outcome, Outcome::Completed { ticks: 3 });
        let mut reference = Controller::new(&scenario);
        for k in 0..3 {
            let c = got_c.take().unwrap().unwrap();
            let d = got_d.take().unwrap().unwrap();
            let (rc, rd) = reference.step(&state(k, 0));
            assert_eq!((c.tick, c.force, d), (k, rc.force, rd));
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
            let result = run(&scenario, &mut controller, &mut ports, &mut clock, &|| {
                stop_requested
            });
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

    /// In realtime the loop sleeps until shortly before the next state is due, on the clock.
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
        let mut clock = SimulatedClock::default();
        let _ = run(&scenario, &mut controller, &mut ports, &mut clock, &|| true);
        // State 0 was scheduled at 900 ns; the next is due 1 ms later, minus the spin.
        let woke = 900 + 1_000_000 - (scenario.realtime.spin * 1e9) as u64;
        assert!(clock.now_ns() >= woke, "{}", clock.now_ns());
    }
}
